"""Welding: which points of a mesh are copies of one another (:func:`_first_copies`).

glTF and FBX exports split a skin at every UV seam and hard edge, and some meshes are shells
that meet without sharing points. Points that coincide in the rest pose (the authored points)
are one vertex to the engine (``src/weld.rs``), so the copies of one place dent together and
no crack opens; the layer still gets every input point, in the input's order.

Copies are welded only if posing moves them together: for a mesh UsdSkel skins, the same
joint influences and the same offsets in every blend shape UsdSkel applies (``_pose_keys``),
so points that merely touch in the rest pose (a closed mouth, fingers modelled together) stay
apart.
"""

from __future__ import annotations

import numpy as np
from pxr import UsdGeom

from skintouch import _engine
from skintouch.stage.authored import _STATIC_TIME
from skintouch.stage.blend_shapes import _BlendShapes
from skintouch.stage.posing import _Skinning


def _influence_rows(skinning: _Skinning, num_points: int) -> np.ndarray | None:
    """Each point's joint indices and weights as one row (N, 2k), or None when every point
    has the same ones (rigidly deformed, or no joint influences)."""
    query = skinning.skinning_query
    if not query.HasJointInfluences() or query.IsRigidlyDeformed():
        return None
    influences = skinning.influences(_STATIC_TIME)
    if influences is None:
        return None
    indices, weights = (np.asarray(a, dtype=np.float64) for a in influences)
    if indices.size % num_points or weights.size != indices.size:
        return None  # the skinning query reports the mismatch when it poses the mesh
    return np.hstack([indices.reshape(num_points, -1), weights.reshape(num_points, -1)])


def _pose_keys(
    skinning: _Skinning | None, blend_shapes: _BlendShapes | None, num_points: int
) -> np.ndarray | None:
    """One int32 key per point: equal keys are posed the same way by UsdSkel (None: all
    are, the mesh is not skinned or skinned rigidly)."""
    if skinning is None:
        return None
    parts = [
        rows
        for rows in (
            _influence_rows(skinning, num_points),
            None if blend_shapes is None else blend_shapes.offset_rows(num_points),
        )
        if rows is not None
    ]
    if not parts:
        return None
    _, keys = np.unique(np.hstack(parts), axis=0, return_inverse=True)
    return keys.reshape(-1).astype(np.int32)


def _first_copies(
    mesh: UsdGeom.Mesh,
    skinning: _Skinning | None,
    blend_shapes: _BlendShapes | None,
    num_points: int,
) -> np.ndarray | None:
    """For each point the first point it is a copy of (itself if none), int32 (N,), or None
    when no two points are copies. Copies coincide in the rest pose (within
    ``_engine.WELD_SHARE`` of the mesh's size) and are posed alike (:func:`_pose_keys`)."""
    points = np.asarray(mesh.GetPointsAttr().Get(_STATIC_TIME), dtype=np.float32)
    first = _engine.coincident_points(
        str(mesh.GetPath()), points, _pose_keys(skinning, blend_shapes, num_points)
    )
    if np.array_equal(first, np.arange(num_points, dtype=np.int32)):
        return None
    return first
