"""Mesh topology: the faces and point count of a Mesh prim, checked (:func:`_read_topology`),
its winding (:func:`_check_winding`: a closed mesh must not wind inward, flipped faces warn),
and the shape and finiteness of its points at any time (:func:`_check_points`).

Errors are :class:`~skintouch.errors.GeometryError` naming the prim and the fix.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pxr import Sdf, Usd, UsdGeom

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
    """Read and check a mesh's faces and point count (GeometryError naming the prim)."""
    path = mesh.GetPath()
    counts = np.asarray(mesh.GetFaceVertexCountsAttr().Get(_STATIC_TIME) or [], dtype=np.int64)
    indices = np.asarray(mesh.GetFaceVertexIndicesAttr().Get(_STATIC_TIME) or [], dtype=np.int64)
    points = mesh.GetPointsAttr().Get(_STATIC_TIME)
    num_points = 0 if points is None else len(points)
    if num_points == 0 or counts.size == 0:
        raise GeometryError(
            f"{path}: the mesh is empty ({num_points} points, {counts.size} faces); "
            "author points, faceVertexCounts and faceVertexIndices"
        )
    if np.any(counts < 3) or int(counts.sum()) != indices.size:
        raise GeometryError(
            f"{path}: faceVertexCounts (sum {int(counts.sum())}, smallest {int(counts.min())}) "
            f"does not match faceVertexIndices ({indices.size} entries); every face needs "
            "at least 3 vertices and the counts must sum to the number of indices"
        )
    if indices.min() < 0 or indices.max() >= num_points:
        raise GeometryError(
            f"{path}: faceVertexIndices has values in [{int(indices.min())}, "
            f"{int(indices.max())}] but the mesh has {num_points} points; "
            f"indices must be in [0, {num_points - 1}]"
        )
    _check_points(path, np.asarray(points, dtype=np.float32), num_points, _STATIC_TIME)
    orientation = mesh.GetOrientationAttr().Get(_STATIC_TIME)
    return _Topology(
        face_vertex_counts=counts.astype(np.int32),
        face_vertex_indices=indices.astype(np.int32),
        num_points=num_points,
        left_handed=orientation == UsdGeom.Tokens.leftHanded,
    )


def _check_winding(mesh: UsdGeom.Mesh, topology: _Topology, warn: _Warn) -> None:
    """GeometryError for a closed mesh whose faces wind inward (its normals point in, so every
    contact would push the skin the wrong way); a warning for faces wound against their
    neighbours (an edge both faces run the same way)."""
    counts = topology.face_vertex_counts.astype(np.int64)
    indices = topology.face_vertex_indices.astype(np.int64)
    n = topology.num_points
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    face = np.repeat(np.arange(counts.size), counts)
    position = np.arange(indices.size)
    ends = starts[face] + counts[face]
    following = indices[np.where(position + 1 < ends, position + 1, starts[face])]
    directed, uses = np.unique(indices * n + following, return_counts=True)
    against = int((uses > 1).sum())
    path = mesh.GetPath()
    if against:
        warn(
            f"{path}: {against} edge{'s are' if against > 1 else ' is'} shared by faces wound the"
            " same way round (some faces are flipped against their neighbours); skin there can be"
            " pushed the wrong way by a contact, so fix the winding"
        )
        return
    low, high = np.minimum(directed // n, directed % n), np.maximum(directed // n, directed % n)
    _, sides = np.unique(low * n + high, return_counts=True)
    if not np.all(sides == 2):
        return  # open: no inside to check
    points = np.asarray(mesh.GetPointsAttr().Get(_STATIC_TIME), dtype=np.float64)
    corner = position - starts[face]
    fan = (corner >= 1) & (corner <= counts[face] - 2)
    a, b, c = points[indices[starts[face[fan]]]], points[indices[fan]], points[following[fan]]
    volume = float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum()) / 6.0
    if topology.left_handed:
        volume = -volume
    if volume < 0.0:
        orientation = "leftHanded" if topology.left_handed else "rightHanded"
        other = "rightHanded" if topology.left_handed else "leftHanded"
        raise GeometryError(
            f'{path}: it is closed but its faces wind inward for orientation = "{orientation}"'
            f" (its normals point in, so contacts would push it the wrong way); set orientation"
            f' to "{other}" or reverse its faces'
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
