"""Which points are welded (skintouch.stage.welding): copies in the rest pose that UsdSkel poses
alike, and only those. The rig is conftest's skinned grid, split at x = 1 (the points there
duplicated and used by the quads to their right): a UV seam through the bend."""

from __future__ import annotations

import numpy as np
from pxr import Gf, UsdSkel, Vt

from skintouch.stage import Shot


def _split_at_x1(rig) -> np.ndarray:
    """Split the rig's grid at x = 1 (the copies appended, with the same skin influences);
    returns the indices of the points that were copied."""
    mesh = rig.mesh
    points = np.asarray(mesh.GetPointsAttr().Get())
    seam = np.flatnonzero(np.isclose(points[:, 0], 1.0))
    copy_of = {int(i): len(points) + k for k, i in enumerate(seam)}
    counts = np.asarray(mesh.GetFaceVertexCountsAttr().Get())
    indices = np.asarray(mesh.GetFaceVertexIndicesAttr().Get()).copy()
    start = 0
    for count in counts:
        face = indices[start : start + count]
        if points[face, 0].mean() > 1.0:
            indices[start : start + count] = [copy_of.get(int(i), int(i)) for i in face]
        start += count
    mesh.GetPointsAttr().Set(Vt.Vec3fArray.FromNumpy(np.vstack([points, points[seam]])))
    mesh.GetFaceVertexIndicesAttr().Set(Vt.IntArray(indices.tolist()))
    primvar = mesh.GetPrim().GetAttribute("primvars:st")
    st = np.asarray(primvar.Get())
    primvar.Set(Vt.Vec2fArray.FromNumpy(np.vstack([st, st[seam]]).astype(np.float32)))
    for name in ("primvars:skel:jointIndices", "primvars:skel:jointWeights"):
        attr = mesh.GetPrim().GetAttribute(name)
        values = np.asarray(attr.Get()).reshape(len(points), -1)
        attr.Set(type(attr.Get())(np.vstack([values, values[seam]]).ravel().tolist()))
    return seam


def test_seam_copies_skinned_alike_are_welded(builder):
    stage = builder.new_stage()
    rig = builder.skinned_grid(stage)
    seam = _split_at_x1(rig)
    (mesh,) = Shot(builder.save(stage)).elastic_meshes
    assert mesh.welded_count == len(seam) > 0
    n = len(seam)
    assert np.array_equal(mesh.first_copy[-n:], seam)
    assert np.array_equal(mesh.first_copy[:-n], np.arange(mesh.num_points - n))


def test_copies_skinned_differently_stay_apart(builder):
    stage = builder.new_stage()
    rig = builder.skinned_grid(stage)
    seam = _split_at_x1(rig)
    weights = rig.mesh.GetPrim().GetAttribute("primvars:skel:jointWeights")
    values = np.array(weights.Get()).reshape(-1, 2)
    values[-len(seam) :] = [0.25, 0.75]  # the copies follow the tip more than the originals
    weights.Set(Vt.FloatArray(values.ravel().tolist()))
    (mesh,) = Shot(builder.save(stage)).elastic_meshes
    assert mesh.welded_count == 0 and mesh.first_copy is None


def test_copies_a_blend_shape_moves_apart_stay_apart(builder):
    stage = builder.new_stage()
    rig = builder.skinned_grid(stage)
    seam = _split_at_x1(rig)
    shape = UsdSkel.BlendShape.Define(stage, f"{rig.mesh.GetPath()}/Lift")
    n = len(np.asarray(rig.mesh.GetPointsAttr().Get()))
    shape.CreateOffsetsAttr(Vt.Vec3fArray([Gf.Vec3f(0, 0, 0.1)] * len(seam)))
    shape.CreatePointIndicesAttr(Vt.IntArray(list(range(n - len(seam), n))))  # the copies only
    binding = UsdSkel.BindingAPI(rig.mesh.GetPrim())
    binding.CreateBlendShapesAttr(["lift"])
    binding.CreateBlendShapeTargetsRel().SetTargets([shape.GetPath()])
    rig.animation.CreateBlendShapesAttr(["lift"])
    rig.animation.CreateBlendShapeWeightsAttr(Vt.FloatArray([0.5]))
    (mesh,) = Shot(builder.save(stage)).elastic_meshes
    assert mesh.welded_count == 0
    # The same shape on the originals and the copies alike keeps them welded.
    both = np.concatenate([seam, np.arange(n - len(seam), n)])
    shape.GetPointIndicesAttr().Set(Vt.IntArray(both.tolist()))
    shape.GetOffsetsAttr().Set(Vt.Vec3fArray([Gf.Vec3f(0, 0, 0.1)] * len(both)))
    (mesh,) = Shot(builder.save(stage)).elastic_meshes
    assert mesh.welded_count == len(seam)
