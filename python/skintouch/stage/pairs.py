"""Filtered pairs: which prims never collide, by the standard ``PhysicsFilteredPairsAPI``.

:func:`_filtered_paths` reads a prim's ``physics:filteredPairs`` targets; :func:`_filtered`
tells whether either of two prims names the other (or an ancestor of it, such as its rigid
body). The :class:`~skintouch.stage.Shot` uses them for collider pairs and two-body pairs.
"""

from __future__ import annotations

from pxr import Sdf, Usd

_FILTERED_PAIRS_REL = "physics:filteredPairs"


def _filtered_paths(prim: Usd.Prim) -> frozenset[Sdf.Path]:
    """Targets of ``physics:filteredPairs`` on ``prim`` (PhysicsFilteredPairsAPI), if any."""
    rel = prim.GetRelationship(_FILTERED_PAIRS_REL)
    if not rel:
        return frozenset()
    return frozenset(rel.GetForwardedTargets())


def _names(filtered: frozenset[Sdf.Path], path: Sdf.Path) -> bool:
    """Whether a filtered-pairs target is ``path`` or one of its ancestors (e.g. a body)."""
    return any(path.HasPrefix(target) for target in filtered)


def _filtered(
    a: Sdf.Path, a_filtered: frozenset[Sdf.Path], b: Sdf.Path, b_filtered: frozenset[Sdf.Path]
) -> bool:
    """Whether ``physics:filteredPairs`` on either of two prims names the other."""
    return _names(a_filtered, b) or _names(b_filtered, a)
