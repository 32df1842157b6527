"""Posing: where a mesh's points and normals are at a time code, in world space.

- Matrices (:func:`_matrix`, :func:`_transform_points`, :func:`_local_to_world`): float64
  (4, 4) in USD's row-vector convention (a point ``p`` maps to ``[p, 1] @ M``), as
  ``numpy.asarray(Gf.Matrix4d)`` gives them.
- UsdSkel skinning, by usd-core itself (:class:`_Skinning`, found for every skinning target of
  every SkelRoot's bindings by :func:`_skinning_by_path`, instance proxies included): joints
  skin a mesh's points, or a primitive's transform when its influences are constant.
- :class:`_MeshPoints`: a Mesh prim's points at a time, posed as ``UsdSkel.BakeSkinning``
  poses them when bound (blend shapes, :mod:`~skintouch.stage.blend_shapes`, then joints),
  else rigid, checked each time they are read; its normals posed the same way.
- The input's own authored normals, one per point (:func:`_authored_vertex_normals`,
  :func:`_normals_attr_name`).
"""

from __future__ import annotations

import numpy as np
from pxr import Sdf, Usd, UsdGeom, UsdSkel, Vt

from skintouch import _engine
from skintouch.errors import GeometryError
from skintouch.stage.authored import _PER_POINT_INTERPOLATIONS
from skintouch.stage.blend_shapes import _BlendShapes
from skintouch.stage.topology import _check_points, _Topology

_PREDICATE = Usd.TraverseInstanceProxies(Usd.PrimDefaultPredicate)
"""How the shot is traversed: the default predicate, into instances (their prims are instance
proxies, posed through the instance)."""

# --- matrices --------------------------------------------------------------------------------


def _matrix(m: object) -> np.ndarray:
    """A Gf.Matrix4d as float64 (4, 4), row-vector convention."""
    return np.array(m, dtype=np.float64).reshape(4, 4)


def _transform_points(points: np.ndarray, matrix: np.ndarray) -> np.ndarray:
    """``[p, 1] @ M`` for each row of ``points`` (N, 3), in float64."""
    p = np.asarray(points, dtype=np.float64)
    return p @ matrix[:3, :3] + matrix[3, :3]


def _local_to_world(prim: Usd.Prim, time: Usd.TimeCode) -> np.ndarray:
    """The prim's local-to-world matrix at ``time``, float64 (4, 4)."""
    return _matrix(UsdGeom.Imageable(prim).ComputeLocalToWorldTransform(time))


# --- skinning --------------------------------------------------------------------------------


class _Skinning:
    """UsdSkel skinning of one skinning target: its skinning query and its skeleton's query.

    ``has_joints``: it has joint influences (``skel:jointIndices``); without them (blend
    shapes only) joints do not move it and its own transform poses it, as in ``BakeSkinning``.
    """

    def __init__(
        self,
        cache: UsdSkel.Cache,
        skinning_query: UsdSkel.SkinningQuery,
        skel_query: UsdSkel.SkeletonQuery,
    ):
        self._cache = cache  # the queries point into it: keep it alive with them
        self.skinning_query = skinning_query
        self.skel_query = skel_query
        self.skeleton_prim = skel_query.GetSkeleton().GetPrim()
        self.has_joints = bool(skinning_query.HasJointInfluences())

    def points_world(self, path: Sdf.Path, points: Vt.Vec3fArray, time: Usd.TimeCode) -> np.ndarray:
        """Skin the mesh-local ``points`` at ``time`` by the joints (in place); world space,
        float64. Without joint influences, the mesh's own local-to-world places them."""
        if not self.has_joints:
            return _transform_points(np.asarray(points), _local_to_world(self.prim, time))
        xforms = self.skel_query.ComputeSkinningTransforms(time)
        if xforms is None or not self.skinning_query.ComputeSkinnedPoints(xforms, points, time):
            raise GeometryError(
                f"{path}: UsdSkel could not skin the mesh at time {time}; check its "
                "skel:jointIndices/skel:jointWeights against the skeleton's joints"
            )
        return _transform_points(np.asarray(points), _local_to_world(self.skeleton_prim, time))

    @property
    def prim(self) -> Usd.Prim:
        """The skinned prim."""
        return self.skinning_query.GetPrim()

    def rigid_to_world(self, path: Sdf.Path, time: Usd.TimeCode) -> np.ndarray | None:
        """A rigidly deformed prim's (constant joint influences) local-to-world at ``time`` as
        UsdSkel poses it (the skinned transform, then the skeleton's local-to-world), float64
        (4, 4); None when its joints do not move it rigidly (varying influences, or none)."""
        if not self.has_joints or not self.skinning_query.IsRigidlyDeformed():
            return None
        xforms = self.skel_query.ComputeSkinningTransforms(time)
        skinned = (
            None if xforms is None else self.skinning_query.ComputeSkinnedTransform(xforms, time)
        )
        if skinned is None:
            raise GeometryError(
                f"{path}: UsdSkel could not skin its transform at time {time}; check its "
                "skel:jointIndices/skel:jointWeights against the skeleton's joints"
            )
        return _matrix(skinned) @ _local_to_world(self.skeleton_prim, time)


def _skinning_by_path(stage: Usd.Stage) -> dict[Sdf.Path, _Skinning]:
    """Every skinning target of every SkelRoot's bindings (in instances too), keyed by prim
    path."""
    cache = UsdSkel.Cache()
    targets: dict[Sdf.Path, _Skinning] = {}
    predicate = _PREDICATE
    for prim in Usd.PrimRange.Stage(stage, predicate):
        root = UsdSkel.Root(prim)
        if not root:
            continue
        cache.Populate(root, predicate)
        for binding in cache.ComputeSkelBindings(root, predicate):
            skel_query = cache.GetSkelQuery(binding.GetSkeleton())
            for skinning_query in binding.GetSkinningTargets():
                targets[skinning_query.GetPrim().GetPath()] = _Skinning(
                    cache, skinning_query, skel_query
                )
    return targets


class _MeshPoints:
    """Point evaluation of one Mesh prim: posed as UsdSkel poses it when bound (blend shapes,
    then joints), else rigid."""

    def __init__(self, mesh: UsdGeom.Mesh, skinning: _Skinning | None, num_points: int):
        self._mesh = mesh
        self._skinning = skinning
        self._num_points = num_points
        self.blend_shapes = (
            None
            if skinning is None
            else _BlendShapes.find(skinning.skinning_query, skinning.skel_query, num_points)
        )
        # The last read, by time: a frame reads its points for the engine, its normals and the
        # layer; the attribute is read and checked once (authored, then blend-shaped).
        self._last: tuple[Usd.TimeCode, np.ndarray, np.ndarray] | None = None

    def _evaluate(self, time: Usd.TimeCode) -> tuple[np.ndarray, np.ndarray]:
        """The authored points at ``time`` (checked) and those points with the blend shapes
        applied (the same array without blend shapes), numpy, read-only."""
        if self._last is None or self._last[0] != time:
            points = self._mesh.GetPointsAttr().Get(time)
            values = (
                np.zeros((0, 3), np.float32) if points is None else np.array(points, np.float32)
            )
            _check_points(self._mesh.GetPath(), values, self._num_points, time)
            values.flags.writeable = False
            shaped = values
            if self.blend_shapes is not None:
                array = Vt.Vec3fArray.FromNumpy(values)
                self.blend_shapes.apply(array, time)
                shaped = np.array(array, np.float32)
                shaped.flags.writeable = False
            self._last = (time, values, shaped)
        return self._last[1], self._last[2]

    def _read(self, time: Usd.TimeCode) -> np.ndarray:
        """The mesh's points at ``time`` before joint skinning, mesh-local: as authored, with
        UsdSkel's blend shapes applied (numpy, read-only)."""
        return self._evaluate(time)[1]

    def authored(self, time: Usd.TimeCode) -> np.ndarray:
        """The mesh's own points at ``time`` as authored (no blend shapes, no skinning),
        mesh-local, float32 (N, 3)."""
        return self._evaluate(time)[0]

    def normals_world(
        self, time: Usd.TimeCode, normals_local: np.ndarray, points_world: np.ndarray | None
    ) -> np.ndarray:
        """Posed unit normals at ``time`` in world space, float32 (N, 3), from per-vertex
        ``normals_local`` (the mesh's own space). ``points_world``: :meth:`world` at ``time``
        when the caller has it already (it is not skinned again).

        Rigid meshes: the inverse-transpose of the local-to-world. Skinned meshes: usd-core
        skins a second set of points offset along the normals and the normals are the
        differences, i.e. the blended skinning transform applied to each normal (LBS normal
        skinning, by UsdSkel itself).
        """
        if self._skinning is None:
            linear = _local_to_world(self._mesh, time)[:3, :3]
            normals = normals_local.astype(np.float64) @ np.linalg.inv(linear).T
        else:
            values = self._read(time)
            base = self.world(time) if points_world is None else points_world
            span = float(np.linalg.norm(values.max(axis=0) - values.min(axis=0))) or 1.0
            offset = 0.01 * span
            tips = Vt.Vec3fArray.FromNumpy((values + offset * normals_local).astype(np.float32))
            tip = self._skinning.points_world(self._mesh.GetPath(), tips, time)
            normals = tip - base.astype(np.float64)
        length = np.linalg.norm(normals, axis=1, keepdims=True)
        unit = np.divide(normals, length, out=np.zeros_like(normals), where=length > 0.0)
        return unit.astype(np.float32)

    def world(self, time: Usd.TimeCode) -> np.ndarray:
        """Posed points at ``time`` in world space, float32 (N, 3)."""
        values = self._read(time)
        if self._skinning is None:
            result = _engine.transform_points(values, _local_to_world(self._mesh, time))
        else:
            # A fresh usd-core array: skinning overwrites it.
            points = Vt.Vec3fArray.FromNumpy(values)
            skinned = self._skinning.points_world(self._mesh.GetPath(), points, time)
            result = skinned.astype(np.float32)
        _check_points(self._mesh.GetPath(), result, self._num_points, time, posed=True)
        return result


# --- authored normals ------------------------------------------------------------------------


def _authored_vertex_normals(
    mesh: UsdGeom.Mesh, attr_name: str, topology: _Topology, time: Usd.TimeCode
) -> np.ndarray | None:
    """The input's normals at ``time`` as one unit normal per point (mesh-local, float64), or
    None when they cannot be read that way. faceVarying and uniform normals are averaged per
    point (their hard edges are not kept)."""
    if attr_name == "primvars:normals":
        primvar = UsdGeom.PrimvarsAPI(mesh).GetPrimvar("normals")
        value, interpolation = primvar.ComputeFlattened(time), primvar.GetInterpolation()
    else:
        value, interpolation = mesh.GetNormalsAttr().Get(time), mesh.GetNormalsInterpolation()
    if value is None:
        return None
    normals = np.asarray(value, dtype=np.float64).reshape(-1, 3)
    n, indices = topology.num_points, topology.face_vertex_indices
    if interpolation == UsdGeom.Tokens.uniform and len(normals) == len(topology.face_vertex_counts):
        normals = np.repeat(normals, topology.face_vertex_counts, axis=0)
        interpolation = UsdGeom.Tokens.faceVarying
    if interpolation == UsdGeom.Tokens.constant and len(normals) == 1:
        normals = np.repeat(normals, n, axis=0)
    elif interpolation == UsdGeom.Tokens.faceVarying and len(normals) == len(indices):
        summed = np.zeros((n, 3))
        np.add.at(summed, indices, normals)
        normals = summed
    elif interpolation not in _PER_POINT_INTERPOLATIONS or len(normals) != n:
        return None
    length = np.linalg.norm(normals, axis=1, keepdims=True)
    if not np.all(np.isfinite(normals)):
        return None
    return np.divide(normals, length, out=np.zeros_like(normals), where=length > 0.0)


def _normals_attr_name(mesh: UsdGeom.Mesh) -> str | None:
    """``"primvars:normals"`` or ``"normals"`` if the input authors normals (the primvar wins)."""
    primvar = UsdGeom.PrimvarsAPI(mesh).GetPrimvar("normals")
    if primvar and primvar.HasAuthoredValue():
        return "primvars:normals"
    if mesh.GetNormalsAttr().HasAuthoredValue():
        return "normals"
    return None
