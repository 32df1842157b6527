"""How the stage readers read a value: what every module of :mod:`skintouch.stage` shares.

- Values that do not vary per frame (parameters, topology, UVs) are read at
  :data:`_STATIC_TIME`: the default value if there is one, else the first time sample.
- Only authored values count (:func:`_authored_value`): the schema's fallbacks are skipped, so a
  stage read without the skintouch plugin behaves the same, and the readers apply the fallbacks
  of :mod:`skintouch.params` themselves.
- Interpolations that give one value per point (:data:`_PER_POINT_INTERPOLATIONS`).
- Warnings go through a :data:`_Warn` callback (the :class:`~skintouch.stage.Shot` collects and
  logs them).
"""

from __future__ import annotations

from collections.abc import Callable

from pxr import Usd, UsdGeom

_PER_POINT_INTERPOLATIONS = (UsdGeom.Tokens.vertex, UsdGeom.Tokens.varying)

# Values that do not vary per frame (parameters, topology, UVs) are read at the earliest time:
# the default value if there is one, else the first time sample.
_STATIC_TIME = Usd.TimeCode.EarliestTime()

_Warn = Callable[[str], None]


def _authored_value(prim: Usd.Prim, name: str) -> object | None:
    """The attribute's authored value (default or earliest sample), or None when unauthored.

    Schema fallbacks are deliberately ignored: the stage may be read without our plugin, so the
    callers apply the documented defaults themselves, and both cases behave the same.
    """
    attr = prim.GetAttribute(name)
    if not attr or not attr.HasAuthoredValue():
        return None
    return attr.Get(_STATIC_TIME)
