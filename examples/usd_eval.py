"""World-space geometry of a USD stage at a time code, as numpy arrays.

Shared by the example scripts (scene builders and the renderer). It owns nothing but
evaluation: skinned meshes go through usd-core's own UsdSkel skinning (the same skinning
skintouch's pipeline uses), every other mesh through its ``points`` and its local-to-world
transform. A mesh whose ``skel:skeleton`` is explicitly empty (what skintouch's override
layer authors on a touched mesh) is therefore read as a plain, un-skinned mesh.

Matrices follow USD's row-vector convention: a point ``p`` maps to ``[p, 1] @ M``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from pxr import Gf, Usd, UsdGeom, UsdSkel


def to_numpy_matrix(matrix: Gf.Matrix4d) -> NDArray[np.float64]:
    """A ``Gf.Matrix4d`` as a (4, 4) float64 array (row-vector convention)."""
    return np.array(matrix, dtype=np.float64).reshape(4, 4)


def transform_points(points: NDArray[np.float64], matrix: NDArray[np.float64]) -> NDArray:
    """Apply a (4, 4) row-vector affine matrix to (N, 3) points."""
    return points @ matrix[:3, :3] + matrix[3, :3]


def transform_directions(dirs: NDArray[np.float64], matrix: NDArray[np.float64]) -> NDArray:
    """Apply the linear part of a (4, 4) matrix to (N, 3) normals and renormalise.

    Normals transform by the inverse transpose; for the rigid and uniformly scaled
    transforms of the example scenes that equals the linear part up to scale.
    """
    linear = np.linalg.inv(matrix[:3, :3]).T
    out = dirs @ linear.T
    return out / np.maximum(np.linalg.norm(out, axis=1, keepdims=True), 1e-30)


def time_code(time: Usd.TimeCode | float) -> Usd.TimeCode:
    """A ``Usd.TimeCode`` from a time code or any real number (numpy scalars included)."""
    return time if isinstance(time, Usd.TimeCode) else Usd.TimeCode(float(time))


class StageEvaluator:
    """Evaluates mesh points in world space; builds one UsdSkel cache for the stage."""

    def __init__(self, stage: Usd.Stage) -> None:
        self.stage = stage
        self.skel_cache = UsdSkel.Cache()
        self._xform_cache = UsdGeom.XformCache()
        for prim in stage.Traverse():
            if prim.IsA(UsdSkel.Root):
                self.skel_cache.Populate(UsdSkel.Root(prim), Usd.PrimDefaultPredicate)

    def skinning(self, prim: Usd.Prim) -> tuple[UsdSkel.SkinningQuery, UsdSkel.Skeleton] | None:
        """The skinning query and bound skeleton of ``prim``, or None when it is not skinned."""
        query = self.skel_cache.GetSkinningQuery(prim)
        if not query or not query.HasJointInfluences():
            return None
        skeleton = UsdSkel.BindingAPI(prim).GetInheritedSkeleton()
        if not skeleton:
            return None
        return query, skeleton

    def is_skinned(self, prim: Usd.Prim) -> bool:
        """Whether ``prim`` is deformed by a skeleton on this stage."""
        return self.skinning(prim) is not None

    def local_to_world(self, prim: Usd.Prim, time: Usd.TimeCode | float) -> NDArray:
        """The prim's local-to-world matrix at ``time`` as a (4, 4) array."""
        self._xform_cache.SetTime(time_code(time))
        return to_numpy_matrix(self._xform_cache.GetLocalToWorldTransform(prim))

    def mesh_points_world(self, prim: Usd.Prim, time: Usd.TimeCode | float) -> NDArray:
        """World-space points of a Mesh at ``time``, (N, 3) float64.

        Skinned meshes: UsdSkel linear-blend skinning into skeleton space, then the
        skeleton's local-to-world. Others: ``points`` times the mesh's local-to-world.
        """
        time = time_code(time)
        points = UsdGeom.Mesh(prim).GetPointsAttr().Get(time)
        if points is None:
            raise ValueError(f"{prim.GetPath()} has no points")
        bound = self.skinning(prim)
        if bound is None:
            return transform_points(np.asarray(points, np.float64), self.local_to_world(prim, time))
        query, skeleton = bound
        skel_query = self.skel_cache.GetSkelQuery(skeleton)
        xforms = skel_query.ComputeSkinningTransforms(time)
        if not query.ComputeSkinnedPoints(xforms, points, time):
            raise RuntimeError(f"UsdSkel could not skin {prim.GetPath()} at {time}")
        skel_to_world = self.local_to_world(skeleton.GetPrim(), time)
        return transform_points(np.asarray(points, np.float64), skel_to_world)


def triangulate(mesh: UsdGeom.Mesh, time: Usd.TimeCode | float | None = None):
    """Fan-triangulate a Mesh's faces: (T, 3) int64 vertex indices and (T,) face index.

    ``time`` defaults to the default time code (topology is rarely animated).
    """
    time = Usd.TimeCode.Default() if time is None else time_code(time)
    counts = np.asarray(mesh.GetFaceVertexCountsAttr().Get(time), np.int64)
    indices = np.asarray(mesh.GetFaceVertexIndicesAttr().Get(time), np.int64)
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    n_tris = np.maximum(counts - 2, 0)
    face = np.repeat(np.arange(len(counts)), n_tris)
    # k-th triangle of a face uses corners 0, k+1, k+2 of that face
    k = np.arange(n_tris.sum()) - np.repeat(np.cumsum(n_tris) - n_tris, n_tris)
    base = starts[face]
    tris = np.stack([indices[base], indices[base + k + 1], indices[base + k + 2]], axis=1)
    if mesh.GetOrientationAttr().Get() == UsdGeom.Tokens.leftHanded:
        tris = tris[:, ::-1]
    return tris, face


def weld_map(points: NDArray[np.float64], tolerance: float = 1e-7) -> NDArray[np.int64]:
    """For each point, the index of its group of coincident points (UV seams split them)."""
    keys = np.round(points / tolerance).astype(np.int64)
    _, inverse = np.unique(keys, axis=0, return_inverse=True)
    return inverse.reshape(-1)


def vertex_normals(
    points: NDArray[np.float64], tris: NDArray[np.int64], weld: NDArray[np.int64] | None = None
) -> NDArray[np.float64]:
    """Area-weighted unit vertex normals, (N, 3); ``weld`` shares them across seams."""
    a, b, c = points[tris[:, 0]], points[tris[:, 1]], points[tris[:, 2]]
    face_n = np.cross(b - a, c - a)  # length = 2 * area
    groups = np.arange(len(points)) if weld is None else weld
    acc = np.zeros((groups.max() + 1, 3))
    for corner in range(3):
        np.add.at(acc, groups[tris[:, corner]], face_n)
    normals = acc[groups]
    return normals / np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-30)


def display_color(prim: Usd.Prim, default=(0.8, 0.8, 0.8)) -> NDArray[np.float64]:
    """The first ``primvars:displayColor`` value of a Gprim (constant colour), as (3,)."""
    primvar = UsdGeom.PrimvarsAPI(prim).GetPrimvar("displayColor")
    value = primvar.ComputeFlattened() if primvar and primvar.HasValue() else None
    if value is None or len(value) == 0:
        return np.array(default, np.float64)
    return np.asarray(value, np.float64)[0]


def stage_time_codes(stage: Usd.Stage) -> NDArray[np.float64]:
    """Every integer frame from the stage's start to end time code."""
    start, end = stage.GetStartTimeCode(), stage.GetEndTimeCode()
    return np.arange(start, end + 0.5, 1.0)
