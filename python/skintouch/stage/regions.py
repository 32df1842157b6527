"""Region labels: what bounds the spread of a dent besides ``skintouch:regionRadius``, one
int32 label per point for ``skintouch:regionMode`` (:func:`_compute_region_labels`):

- ``geodesic``: nothing (all zeros);
- ``joint``: the skin joint that dominates each point (:func:`_joint_labels`); a mesh with no
  joint influences (unskinned, or blend shapes only) gets a warning and all zeros;
- ``subset``: the ``GeomSubset`` of family :data:`REGION_SUBSET_FAMILY` that holds it
  (:func:`_subset_labels`).

The engine keeps a dent's spread within the label of its contact vertex.
"""

from __future__ import annotations

import numpy as np
from pxr import Sdf, UsdGeom

from skintouch.errors import GeometryError, SchemaError
from skintouch.stage.authored import _STATIC_TIME, _Warn
from skintouch.stage.parameters import _ATTR_REGION_MODE, ElasticParams
from skintouch.stage.posing import _Skinning
from skintouch.stage.topology import _Topology

REGION_SUBSET_FAMILY = "skintouch:region"


def _joint_labels(path: Sdf.Path, skinning: _Skinning, num_points: int) -> np.ndarray:
    """The dominant joint (index in the mesh's joint order) of each point, int32 (N,)."""
    query = skinning.skinning_query
    influences = query.ComputeJointInfluences(_STATIC_TIME)
    if not influences:
        raise GeometryError(f"{path}: cannot read skel:jointIndices/skel:jointWeights")
    joint_indices, joint_weights = influences
    per_component = query.GetNumInfluencesPerComponent()
    indices = np.asarray(joint_indices, dtype=np.int64).reshape(-1, per_component)
    weights = np.asarray(joint_weights, dtype=np.float64).reshape(-1, per_component)
    dominant = np.take_along_axis(indices, weights.argmax(axis=1)[:, None], axis=1)[:, 0]
    if query.IsRigidlyDeformed():  # constant interpolation: one set for the whole mesh
        return np.full(num_points, dominant[0], dtype=np.int32)
    if dominant.size != num_points:
        raise GeometryError(
            f"{path}: skel:jointIndices has {dominant.size} entries of {per_component} "
            f"influences, but the mesh has {num_points} points"
        )
    return dominant.astype(np.int32)


def _subset_labels(mesh: UsdGeom.Mesh, topology: _Topology, warn: _Warn) -> np.ndarray:
    """Label k + 1 for points of faces in the k-th ``skintouch:region`` face subset, int32 (N,).

    Subsets are taken in the mesh's child order. A point on the border of several subsets
    gets the lowest label among them; points in no subset get 0.
    """
    path = mesh.GetPath()
    labels = np.zeros(topology.num_points, dtype=np.int32)
    subsets = UsdGeom.Subset.GetGeomSubsets(
        UsdGeom.Imageable(mesh), UsdGeom.Tokens.face, REGION_SUBSET_FAMILY
    )
    if not subsets:
        warn(
            f"{path}: {_ATTR_REGION_MODE} is 'subset' but the mesh has no face GeomSubset of "
            f"family '{REGION_SUBSET_FAMILY}'; the spread is bounded by the radius only"
        )
        return labels
    num_faces = topology.face_vertex_counts.size
    face_of_face_vertex = np.repeat(np.arange(num_faces), topology.face_vertex_counts)
    # Lowest label wins: assign the last subset first so earlier ones overwrite shared points.
    for label in range(len(subsets), 0, -1):
        subset = subsets[label - 1]
        faces = np.asarray(subset.GetIndicesAttr().Get(_STATIC_TIME) or [], dtype=np.int64)
        if faces.size and (faces.min() < 0 or faces.max() >= num_faces):
            raise SchemaError(
                f"{subset.GetPath()}: indices must be face indices in [0, {num_faces - 1}] "
                f"of {path}; found values in [{int(faces.min())}, {int(faces.max())}]"
            )
        in_subset = np.isin(face_of_face_vertex, faces)
        labels[topology.face_vertex_indices[in_subset]] = label
    return labels


def _compute_region_labels(
    mesh: UsdGeom.Mesh,
    topology: _Topology,
    params: ElasticParams,
    skinning: _Skinning | None,
    warn: _Warn,
) -> np.ndarray:
    """Region label per point, int32 (N,), for ``params.region_mode`` (see ElasticMesh)."""
    path = mesh.GetPath()
    if params.region_mode == "joint":
        if skinning is not None and skinning.has_joints:
            return _joint_labels(path, skinning, topology.num_points)
        why = "is not skinned" if skinning is None else "has no joint influences"
        warn(
            f"{path}: {_ATTR_REGION_MODE} is 'joint' but the mesh {why}; the spread is bounded "
            "by the radius only (author skel:jointIndices and skel:jointWeights, or use "
            "'geodesic' or 'subset')"
        )
    elif params.region_mode == "subset":
        return _subset_labels(mesh, topology, warn)
    return np.zeros(topology.num_points, dtype=np.int32)
