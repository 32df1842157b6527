"""Mesh topology: the faces and point count of a Mesh prim (:func:`_read_topology`) and their
winding (:func:`_check_winding`: a closed mesh must not wind inward, flipped faces warn), both
checked by the engine's own checks (``src/faces.rs``, which ``Topology`` relies on too), and the
shape and finiteness of its points at any time (:func:`_check_points`).

Errors are :class:`~skintouch.errors.GeometryError` naming the prim and the fix.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pxr import Sdf, Usd, UsdGeom

from skintouch import _engine
from skintouch.errors import GeometryError
from skintouch.stage.authored import _STATIC_TIME, _Warn


@dataclass(frozen=True)
class _Topology:
    """Validated topology of one Mesh prim."""

    face_vertex_counts: np.ndarray  # int32 (F,)
    face_vertex_indices: np.ndarray  # int32 (sum of counts,)
    num_points: int
    left_handed: bool


def _read_topology(mesh: UsdGeom.Mesh) -> _Topology:
    """Read a mesh's faces and point count, checked by the engine as it will use them
    (``_engine.check_faces``: GeometryError naming the prim, the attribute and the fix)."""
    path = mesh.GetPath()
    counts = np.asarray(mesh.GetFaceVertexCountsAttr().Get(_STATIC_TIME) or [], dtype=np.int32)
    indices = np.asarray(mesh.GetFaceVertexIndicesAttr().Get(_STATIC_TIME) or [], dtype=np.int32)
    points = mesh.GetPointsAttr().Get(_STATIC_TIME)
    num_points = 0 if points is None else len(points)
    _engine.check_faces(str(path), counts, indices, num_points)
    _check_points(path, np.asarray(points, dtype=np.float32), num_points, _STATIC_TIME)
    orientation = mesh.GetOrientationAttr().Get(_STATIC_TIME)
    return _Topology(
        face_vertex_counts=counts,
        face_vertex_indices=indices,
        num_points=num_points,
        left_handed=orientation == UsdGeom.Tokens.leftHanded,
    )


def _check_winding(mesh: UsdGeom.Mesh, topology: _Topology, warn: _Warn) -> None:
    """The engine's winding check (``_engine.check_winding``) at the mesh's own points:
    GeometryError for a closed mesh whose faces wind inward (its normals point in, so every
    contact would push the skin the wrong way); a warning for faces wound against their
    neighbours (an edge both faces run the same way)."""
    path = mesh.GetPath()
    points = np.asarray(mesh.GetPointsAttr().Get(_STATIC_TIME), dtype=np.float32)
    against = _engine.check_winding(
        str(path),
        topology.face_vertex_counts,
        topology.face_vertex_indices,
        points,
        topology.left_handed,
    )
    if against:
        warn(
            f"{path}: {against} edge{'s are' if against > 1 else ' is'} shared by faces wound the"
            " same way round (some faces are flipped against their neighbours); skin there can be"
            " pushed the wrong way by a contact, so fix the winding"
        )


def _at_time(time: object) -> str:
    """ " at time 12" for a time code; "" for the static read (default or first sample)."""
    if isinstance(time, Usd.TimeCode) and (time.IsEarliestTime() or time.IsDefault()):
        return ""
    return f" at time {time}"


def _check_points(
    path: Sdf.Path, points: np.ndarray, num_points: int, time: object, posed: bool = False
) -> None:
    """GeometryError unless ``points`` is finite with shape (num_points, 3). ``posed``: the
    points are the skinned / transformed ones (the message then blames the pose)."""
    if points.shape != (num_points, 3):
        count = len(points) if points.ndim else 0
        raise GeometryError(
            f"{path}: points has {count} entries{_at_time(time)}, but the topology needs "
            f"{num_points}; author the same number of points at every time sample"
        )
    if np.isfinite(points).all():  # one flat pass; the rows only to name the bad point
        return
    finite = np.isfinite(points).all(axis=1)
    if not finite.all():
        bad = int(np.flatnonzero(~finite)[0])
        value = ", ".join(f"{v:g}" for v in points[bad])
        if posed:
            raise GeometryError(
                f"{path}: point {bad} is ({value}) after posing{_at_time(time)}, though "
                "points is finite; check the mesh's transforms and skel:jointWeights"
            )
        raise GeometryError(
            f"{path}: points[{bad}] is ({value}){_at_time(time)} ({int((~finite).sum())} of "
            f"{num_points} points not finite); author finite positions"
        )
