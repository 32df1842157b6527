"""The normals the override layer writes, when the input authors normals.

:func:`output_normals` gives, per mesh and frame, the input's own normals posed to world space
(:meth:`skintouch.stage.ElasticMesh.normals_world`) in the input's own interpolation, with
only those the dent reaches turned:

- vertex and faceVarying normals: each normal whose point is among the engine's
  ``normal_vertices`` is turned by the rotation that takes that point's vertex normal of the
  input points to its vertex normal of the dented points (``_engine.turn_normals``). Every
  face-vertex of a point turns the same way, so the angle between the two sides of a hard
  edge is kept, and every normal whose point the dent does not reach is the input's, bit for
  bit.
- uniform normals: each face with a dented point is turned by the rotation that takes its
  face normal (Newell's, of its corners) at the input points to the one at the dented points.

Which normals were turned is returned with them, so that the layer can keep the input's own
values everywhere else (:meth:`skintouch.layer.OverrideLayer.add_frame`). When the input's
normals cannot be read at a frame (a count that does not match the topology there), the
engine's area-weighted vertex normals of the dented points are written instead, spread to
the layout (a face-vertex takes its point's, a face the mean of its corners').
"""

from __future__ import annotations

import numpy as np
from pxr import UsdGeom

from skintouch import _engine
from skintouch.stage import ElasticMesh
from skintouch.stage.posing import _NormalsLayout

__all__ = ["face_normals", "output_normals"]


def output_normals(
    scene: _engine.Scene,
    index: int,
    mesh: ElasticMesh,
    time_code: float,
    step: _engine.MeshStep,
    points_world: np.ndarray,
) -> tuple[np.ndarray, np.ndarray | None] | None:
    """Normals for the layer, world space, float32 (``mesh.normals_count``, 3), and the
    indices of those that may differ from the input's posed normals (None: any may); None
    when the input authors no normals. ``points_world``: the input's posed points (N, 3) at
    ``time_code``, which ``step`` dented; ``index``: the mesh's index in ``scene``."""
    layout = mesh.normals_layout
    if mesh.normals_attr is None or layout is None:
        return None
    authored = mesh.normals_world(time_code)
    if authored is None:
        return _spread(scene.vertex_normals(index, step.points_world), layout), None
    if layout.interpolation == UsdGeom.Tokens.uniform:
        return _turn_faces(authored, layout, step, points_world)
    changed = step.normal_vertices
    if len(changed) == 0:
        return authored, np.zeros(0, np.int64)
    if layout.interpolation == UsdGeom.Tokens.vertex:
        elements, at = changed.astype(np.int64), np.arange(len(changed))
    else:  # faceVarying: every face-vertex of a changed point
        elements = np.flatnonzero(np.isin(layout.point_of, changed))
        at = np.searchsorted(changed, layout.point_of[elements])
    turned = authored.copy()
    turned[elements] = _engine.turn_normals(
        np.ascontiguousarray(authored[elements]),
        np.ascontiguousarray(step.input_normals_world[at]),
        np.ascontiguousarray(step.normals_world[at]),
    )
    return turned, elements


def _turn_faces(
    authored: np.ndarray,
    layout: _NormalsLayout,
    step: _engine.MeshStep,
    points_world: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Uniform normals: each face with a dented point turned as its face normal turns."""
    assert layout.face_starts is not None
    displaced = step.displaced_vertices
    if len(displaced) == 0:
        return authored, np.zeros(0, np.int64)
    hit = np.zeros(len(points_world), np.int32)
    hit[displaced] = 1
    faces = np.flatnonzero(np.add.reduceat(hit[layout.point_of], layout.face_starts) > 0)
    turned = authored.copy()
    turned[faces] = _engine.turn_normals(
        np.ascontiguousarray(authored[faces]),
        face_normals(points_world, layout, faces),
        face_normals(step.points_world, layout, faces),
    )
    return turned, faces


def face_normals(points: np.ndarray, layout: _NormalsLayout, faces: np.ndarray) -> np.ndarray:
    """Unit face normals (Newell's: the sum of the cross products of each edge's ends, taken
    from the face's first corner) of ``faces`` of a uniform ``layout`` at ``points`` (N, 3),
    float32 (len(faces), 3), wound as the faces are; zero for a degenerate face."""
    assert layout.face_starts is not None
    counts = np.diff(np.append(layout.face_starts, len(layout.point_of)))[faces]
    if len(faces) == 0:
        return np.zeros((0, 3), np.float32)
    starts = layout.face_starts[faces]
    offsets = np.cumsum(counts) - counts  # where each face starts among the selected corners
    first = np.repeat(starts, counts)
    k = np.arange(int(counts.sum())) - np.repeat(offsets, counts)
    corner = first + k
    following = first + (k + 1) % np.repeat(counts, counts)
    p = points.astype(np.float64)
    origin = p[layout.point_of[first]]
    edges = np.cross(p[layout.point_of[corner]] - origin, p[layout.point_of[following]] - origin)
    normals = np.add.reduceat(edges, offsets, axis=0)
    length = np.linalg.norm(normals, axis=1, keepdims=True)
    unit = np.divide(normals, length, out=np.zeros_like(normals), where=length > 0.0)
    return unit.astype(np.float32)


def _spread(vertex_normals: np.ndarray, layout: _NormalsLayout) -> np.ndarray:
    """Per-point normals (N, 3) in ``layout``: a face-vertex takes its point's, a face the
    normalized mean of its corners'."""
    if layout.interpolation == UsdGeom.Tokens.vertex:
        return vertex_normals
    at_corners = vertex_normals[layout.point_of].astype(np.float64)
    if layout.face_starts is None:
        return at_corners.astype(np.float32)
    summed = np.add.reduceat(at_corners, layout.face_starts, axis=0)
    length = np.linalg.norm(summed, axis=1, keepdims=True)
    unit = np.divide(summed, length, out=np.zeros_like(summed), where=length > 0.0)
    return unit.astype(np.float32)
