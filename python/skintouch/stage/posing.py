"""Posing: where a mesh's points and normals are at a time code, in world space.

- Matrices (:func:`_matrix`, :func:`_transform_points`, :func:`_local_to_world`): float64
  (4, 4) in USD's row-vector convention (a point ``p`` maps to ``[p, 1] @ M``), as
  ``numpy.asarray(Gf.Matrix4d)`` gives them.
- UsdSkel skinning, by usd-core itself (:class:`_Skinning`, found for every skinning target of
  every SkelRoot's bindings by :func:`_skinning_by_path`, instance proxies included): joints
  skin a mesh's points, or a primitive's transform when its influences are constant.
- :class:`_MeshPoints`: a Mesh prim's points at a time, posed as ``UsdSkel.BakeSkinning``
  poses them when bound (blend shapes, :mod:`~skintouch.stage.blend_shapes`, then joints),
  else rigid, checked each time they are read; its normals posed the same way (rigid: the
  inverse transpose; skinned: ``UsdSkel.SkinNormals``, as ``UsdSkel.BakeSkinning`` skins them:
  :func:`_skin_normals`).
- The input's own authored normals in their own layout, one per point, per face-vertex or per
  face (:class:`_NormalsLayout`, :func:`_authored_normals`, :func:`_normals_attr_name`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pxr import Gf, Sdf, Usd, UsdGeom, UsdSkel, Vt

from skintouch import _engine
from skintouch.errors import GeometryError
from skintouch.stage.authored import _PER_POINT_INTERPOLATIONS, _STATIC_TIME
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
        self._influences: tuple[np.ndarray, np.ndarray] | None = None

    def influences(self, time: Usd.TimeCode) -> tuple[np.ndarray, np.ndarray] | None:
        """The joint indices and weights at ``time`` as numpy (flat, k per point), read once
        when they are not animated; None when UsdSkel cannot read them."""
        if self._influences is not None:
            return self._influences
        values = self.skinning_query.ComputeJointInfluences(time)
        if values is None:
            return None
        indices, weights = (np.asarray(a) for a in values)
        animated = any(
            primvar and primvar.ValueMightBeTimeVarying()
            for primvar in (
                self.skinning_query.GetJointIndicesPrimvar(),
                self.skinning_query.GetJointWeightsPrimvar(),
            )
        )
        if not animated:
            self._influences = (indices, weights)
        return indices, weights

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
        self, time: Usd.TimeCode, normals_local: np.ndarray, layout: _NormalsLayout
    ) -> np.ndarray:
        """Posed unit normals at ``time`` in world space, float32 (M, 3), from ``normals_local``
        (the mesh's own space, laid out as ``layout`` says: one per point, face-vertex or
        face). Zero normals stay zero.

        Rigid meshes: the inverse transpose of the local-to-world. Skinned meshes: usd-core's
        own ``UsdSkel.SkinNormals``, with the geomBindTransform's and each joint's skinning
        transform's inverse transpose and the mesh's influences, exactly as
        ``UsdSkel.BakeSkinning`` skins normals (so a non-uniform joint scale turns them as it
        turns the surface), then the skeleton's local-to-world inverse transpose.
        """
        if self._skinning is None:
            linear = _local_to_world(self._mesh, time)[:3, :3]
            normals = normals_local.astype(np.float64) @ np.linalg.inv(linear).T
        else:
            normals = _skin_normals(
                self._mesh.GetPath(), self._skinning, normals_local, layout, time
            )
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


# --- normals --------------------------------------------------------------------------------


@dataclass(frozen=True)
class _NormalsLayout:
    """How a mesh's normals are laid out, in the input and in the override layer.

    ``interpolation``: ``"vertex"`` (one per point: the input's vertex, varying or constant
    normals, or normals that cannot be read per element, which the layer replaces by computed
    ones), ``"faceVarying"`` (one per face-vertex) or ``"uniform"`` (one per face).
    ``point_of``: int (M,), the point each normal belongs to (faceVarying: faceVertexIndices);
    for uniform, the points of each face in face-vertex order. ``face_starts``: for uniform,
    where each face starts in ``point_of``; else None.
    """

    interpolation: str
    point_of: np.ndarray
    face_starts: np.ndarray | None = None

    @property
    def count(self) -> int:
        """M, the number of normals in a sample."""
        if self.face_starts is not None:
            return len(self.face_starts)
        return len(self.point_of)

    @staticmethod
    def of(interpolation: str, topology: _Topology) -> _NormalsLayout:
        indices = topology.face_vertex_indices
        if interpolation == UsdGeom.Tokens.faceVarying:
            return _NormalsLayout(interpolation, indices)
        if interpolation == UsdGeom.Tokens.uniform:
            starts = np.concatenate([[0], np.cumsum(topology.face_vertex_counts)[:-1]])
            return _NormalsLayout(interpolation, indices, starts.astype(np.int64))
        return _NormalsLayout(UsdGeom.Tokens.vertex, np.arange(topology.num_points, dtype=np.int64))


def _read_normals(
    mesh: UsdGeom.Mesh, attr_name: str, time: Usd.TimeCode
) -> tuple[np.ndarray, str] | None:
    """The input's normals at ``time`` as authored (flattened when indexed), float32 (M, 3),
    and their interpolation; None when there is no value."""
    if attr_name == "primvars:normals":
        primvar = UsdGeom.PrimvarsAPI(mesh).GetPrimvar("normals")
        value, interpolation = primvar.ComputeFlattened(time), primvar.GetInterpolation()
    else:
        value, interpolation = mesh.GetNormalsAttr().Get(time), mesh.GetNormalsInterpolation()
    if value is None:
        return None
    return np.asarray(value, dtype=np.float32).reshape(-1, 3), str(interpolation)


def _normals_layout(mesh: UsdGeom.Mesh, attr_name: str, topology: _Topology) -> _NormalsLayout:
    """The layout the override layer writes the mesh's normals in: the input's own
    faceVarying or uniform interpolation when its normals have one value per face-vertex
    or per face (at the static time), else one per point."""
    read = _read_normals(mesh, attr_name, _STATIC_TIME)
    if read is not None:
        values, interpolation = read
        layout = _NormalsLayout.of(interpolation, topology)
        if layout.interpolation != UsdGeom.Tokens.vertex and len(values) == layout.count:
            return layout
    return _NormalsLayout.of(UsdGeom.Tokens.vertex, topology)


def _authored_normals(
    mesh: UsdGeom.Mesh, attr_name: str, layout: _NormalsLayout, time: Usd.TimeCode
) -> np.ndarray | None:
    """The input's normals at ``time`` in ``layout``, mesh-local, float32 (M, 3), as
    authored (not normalized: bit for bit what the input holds, constant normals repeated per
    point), or None when they cannot be read that way (a count that does not match, an
    interpolation that changes over time, a value that is not finite)."""
    read = _read_normals(mesh, attr_name, time)
    if read is None:
        return None
    normals, interpolation = read
    if layout.interpolation == UsdGeom.Tokens.vertex:
        if interpolation == UsdGeom.Tokens.constant and len(normals) == 1:
            normals = np.repeat(normals, layout.count, axis=0)
        elif interpolation not in _PER_POINT_INTERPOLATIONS:
            return None
    elif interpolation != layout.interpolation:
        return None
    if len(normals) != layout.count or not np.all(np.isfinite(normals)):
        return None
    return normals


def _skin_normals(
    path: Sdf.Path,
    skinning: _Skinning,
    normals_local: np.ndarray,
    layout: _NormalsLayout,
    time: Usd.TimeCode,
) -> np.ndarray:
    """``normals_local`` skinned by UsdSkel at ``time``, world space, float64, not unit.

    ``UsdSkel.SkinNormals`` with the inverse transposes of the geomBindTransform and of each
    joint's skinning transform (as ``UsdSkel.BakeSkinning`` does): each normal takes the
    influences of its point. A uniform normal is skinned at each corner of its face and the
    corners' results summed (LBS is linear in the weights: the face's mean influence).
    """
    query, skel_query = skinning.skinning_query, skinning.skel_query
    xforms = skel_query.ComputeSkinningTransforms(time)
    mapper = query.GetJointMapper()
    if xforms is not None and mapper is not None and not mapper.IsIdentity():
        xforms = mapper.RemapTransforms(xforms, Vt.Matrix4dArray())
    influences = skinning.influences(time)
    if xforms is None or influences is None:
        raise GeometryError(
            f"{path}: UsdSkel could not skin the mesh's normals at time {time}; check its "
            "skel:jointIndices/skel:jointWeights against the skeleton's joints"
        )
    joint_indices, joint_weights = influences
    k = query.GetNumInfluencesPerComponent()
    per_point_indices = joint_indices.reshape(-1, k)
    per_point_weights = joint_weights.reshape(-1, k)
    uniform = layout.face_starts is not None
    if uniform:
        values = np.repeat(
            normals_local, np.diff(np.append(layout.face_starts, len(layout.point_of))), axis=0
        )
    else:
        values = normals_local
    if len(per_point_indices) == 1:  # rigidly deformed: one set of influences for the prim
        rows = np.zeros(len(values), dtype=np.int64)
    else:
        rows = layout.point_of
    linear = np.asarray(xforms, dtype=np.float64).reshape(-1, 4, 4)[:, :3, :3]
    joints = np.linalg.inv(linear).transpose(0, 2, 1)
    bind = np.asarray(query.GetGeomBindTransform(time), dtype=np.float64)[:3, :3]
    skinned = Vt.Vec3fArray.FromNumpy(np.ascontiguousarray(values, dtype=np.float32))
    ok = UsdSkel.SkinNormals(
        query.GetSkinningMethod(),
        Gf.Matrix3d(*np.linalg.inv(bind).T.ravel()),
        Vt.Matrix3dArray.FromNumpy(np.ascontiguousarray(joints)),
        Vt.IntArray.FromNumpy(np.ascontiguousarray(per_point_indices[rows].ravel(), np.int32)),
        Vt.FloatArray.FromNumpy(np.ascontiguousarray(per_point_weights[rows].ravel(), np.float32)),
        k,
        skinned,
    )
    if not ok:
        raise GeometryError(
            f"{path}: UsdSkel could not skin the mesh's normals at time {time}; check its "
            "skel:jointIndices/skel:jointWeights against the skeleton's joints"
        )
    normals = np.asarray(skinned, dtype=np.float64)
    if uniform:
        normals = np.add.reduceat(normals, layout.face_starts, axis=0)
    skeleton = _local_to_world(skinning.skeleton_prim, time)[:3, :3]
    return normals @ np.linalg.inv(skeleton).T


def _normals_attr_name(mesh: UsdGeom.Mesh) -> str | None:
    """``"primvars:normals"`` or ``"normals"`` if the input authors normals (the primvar wins)."""
    primvar = UsdGeom.PrimvarsAPI(mesh).GetPrimvar("normals")
    if primvar and primvar.HasAuthoredValue():
        return "primvars:normals"
    if mesh.GetNormalsAttr().HasAuthoredValue():
        return "normals"
    return None
