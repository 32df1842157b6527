"""Subdivision: which surface a mesh's contact is solved on (:func:`_read_subdivision`).

USD meshes are subdivision surfaces unless ``subdivisionScheme`` says ``none`` (its fallback is
``catmullClark``), so what a renderer shows is the limit surface of the cage. For
``catmullClark`` and ``loop`` meshes the engine solves contact on samples of the limit surface
(the limit points of the once-refined mesh) and turns the dent into the cage displacement that
gives it (``src/subdivision.rs``), with the mesh's ``interpolateBoundary`` and its creases and
corners. ``none`` and ``bilinear`` meshes are
solved on the cage, as they are drawn.

Semi-sharp creases and corners (sharpness between 0 and 10, USD's infinitely sharp) are taken
as sharp from sharpness 1 (``_engine`` ``SHARP``) and as smooth below it; a warning says so.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pxr import UsdGeom

from skintouch.stage.authored import _STATIC_TIME, _Warn

_INFINITELY_SHARP = 10.0
"""USD's sharpness of an infinitely sharp crease or corner."""


@dataclass(frozen=True)
class _Subdivision:
    """A mesh's subdivision surface, as the engine takes it (``Scene.add_mesh(subdivision=)``)."""

    scheme: str  # catmullClark | loop
    interpolate_boundary: str  # none | edgeOnly | edgeAndCorner
    crease_indices: np.ndarray  # int32
    crease_lengths: np.ndarray  # int32
    crease_sharpnesses: np.ndarray  # float32
    corner_indices: np.ndarray  # int32
    corner_sharpnesses: np.ndarray  # float32

    def engine_args(self) -> tuple:
        """As ``Scene.add_mesh(subdivision=...)`` takes it."""
        return (
            self.scheme,
            self.interpolate_boundary,
            self.crease_indices,
            self.crease_lengths,
            self.crease_sharpnesses,
            self.corner_indices,
            self.corner_sharpnesses,
        )

    def describe(self) -> str:
        """How the summary names the rule: ``limit surface (catmullClark, edgeAndCorner)``."""
        return f"limit surface ({self.scheme}, {self.interpolate_boundary})"


def _array(attr, dtype) -> np.ndarray:
    return np.asarray(attr.Get(_STATIC_TIME) or [], dtype=dtype)


def _read_subdivision(mesh: UsdGeom.Mesh, warn: _Warn) -> _Subdivision | None:
    """The mesh's subdivision surface, or None when it is drawn as its cage (``none``,
    ``bilinear``). Unknown schemes are the engine's to reject (it names the attribute)."""
    scheme = str(mesh.GetSubdivisionSchemeAttr().Get(_STATIC_TIME))
    if scheme in (UsdGeom.Tokens.none, UsdGeom.Tokens.bilinear):
        return None
    subdivision = _Subdivision(
        scheme=scheme,
        interpolate_boundary=str(mesh.GetInterpolateBoundaryAttr().Get(_STATIC_TIME)),
        crease_indices=_array(mesh.GetCreaseIndicesAttr(), np.int32),
        crease_lengths=_array(mesh.GetCreaseLengthsAttr(), np.int32),
        crease_sharpnesses=_array(mesh.GetCreaseSharpnessesAttr(), np.float32),
        corner_indices=_array(mesh.GetCornerIndicesAttr(), np.int32),
        corner_sharpnesses=_array(mesh.GetCornerSharpnessesAttr(), np.float32),
    )
    sharpness = np.concatenate([subdivision.crease_sharpnesses, subdivision.corner_sharpnesses])
    semi = (sharpness > 0.0) & (sharpness < _INFINITELY_SHARP)
    if semi.any():
        warn(
            f"{mesh.GetPath()}: {int(semi.sum())} semi-sharp crease or corner sharpness"
            f" values (between 0 and {_INFINITELY_SHARP:g}) are taken as infinitely sharp from 1"
            " and as smooth below 1 where skintouch places the limit surface"
        )
    return subdivision
