"""Authored normals in the override layer (issue 20, item 6): hard edges stay hard.

A subdivided box with hard-edged normals (faceVarying: each face-vertex its side's normal;
uniform: one per face; indexed ``primvars:normals``) is pressed by a sphere on its top face,
near one edge. The composed normals keep the input's interpolation; away from the dent they
are the input's bit for bit, in the dent they are turned, and at the edge points the dent
reaches the two sides still meet at 90 degrees. Skinned normals are UsdSkel's own: under a
non-uniform joint scale the composed normals of the untouched frames are
``UsdSkel.BakeSkinning``'s.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from pxr import Gf, Sdf, Usd, UsdGeom, UsdSkel, Vt

import skintouch
from conftest import StageBuilder
from skintouch.stage import Shot
from test_simulate import composed, world_points

BOX = "/World/Box"
N = 12  # quads along each edge of a side
SIDES = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], float)


def box_topology(n: int = N) -> tuple[np.ndarray, list[int], list[int], np.ndarray]:
    """A closed, outward-facing unit box (x, y, z in [-0.5, 0.5]) of six n x n quad grids
    sharing the points along its edges: points, counts, indices, and each face's side."""
    lattice = np.linspace(-0.5, 0.5, n + 1)
    index: dict[tuple[int, int, int], int] = {}
    points: list[tuple[float, float, float]] = []

    def point(i: int, j: int, k: int) -> int:
        if (i, j, k) not in index:
            index[i, j, k] = len(points)
            points.append((lattice[i], lattice[j], lattice[k]))
        return index[i, j, k]

    counts, indices, sides = [], [], []
    for side, normal in enumerate(SIDES):
        axis = int(np.flatnonzero(normal)[0])
        u, v = [a for a in range(3) if a != axis]
        if np.cross(np.eye(3)[u], np.eye(3)[v]) @ normal < 0:
            u, v = v, u  # wind counter-clockwise seen from outside
        fixed = n if normal[axis] > 0 else 0
        for a in range(n):
            for b in range(n):
                quad = []
                for da, db in ((0, 0), (1, 0), (1, 1), (0, 1)):
                    ijk = [0, 0, 0]
                    ijk[axis], ijk[u], ijk[v] = fixed, a + da, b + db
                    quad.append(point(*ijk))
                counts.append(4)
                indices += quad
                sides.append(side)
    return np.array(points, np.float32), counts, indices, np.array(sides)


def box_shot(builder: StageBuilder, normals: str) -> Path:
    """The box at BOX (elastic, regionRadius 0.25), with hard-edged ``normals``:
    ``"faceVarying"``, ``"uniform"`` or ``"indexed"`` (faceVarying ``primvars:normals``, six
    values and one index per face-vertex); a sphere (r 0.2) comes down on the top face near
    its +X edge, 0.08 deep at frame 4, and leaves by frame 6."""
    stage = builder.new_stage(start=1, end=6)
    world = UsdGeom.Xform.Define(stage, "/World")
    points, counts, indices, sides = box_topology()
    mesh = UsdGeom.Mesh.Define(stage, BOX)
    mesh.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(points))
    mesh.CreateFaceVertexCountsAttr(counts)
    mesh.CreateFaceVertexIndicesAttr(indices)
    mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
    mesh.CreateExtentAttr([(-0.5,) * 3, (0.5,) * 3])
    mesh.AddTranslateOp().Set(Gf.Vec3d(0.25, 0.0, 0.0))
    side_normals = Vt.Vec3fArray.FromNumpy(SIDES.astype(np.float32))
    per_corner = np.repeat(sides, 4)
    if normals == "faceVarying":
        mesh.CreateNormalsAttr(Vt.Vec3fArray.FromNumpy(SIDES[per_corner].astype(np.float32)))
        mesh.SetNormalsInterpolation(UsdGeom.Tokens.faceVarying)
    elif normals == "uniform":
        mesh.CreateNormalsAttr(Vt.Vec3fArray.FromNumpy(SIDES[sides].astype(np.float32)))
        mesh.SetNormalsInterpolation(UsdGeom.Tokens.uniform)
    else:
        primvar = UsdGeom.PrimvarsAPI(mesh).CreatePrimvar(
            "normals", Sdf.ValueTypeNames.Normal3fArray, UsdGeom.Tokens.faceVarying
        )
        primvar.Set(side_normals)
        primvar.SetIndices(Vt.IntArray.FromNumpy(per_corner.astype(np.int32)))
    builder.apply_elastic(mesh.GetPrim())
    mesh.GetPrim().CreateAttribute("skintouch:regionRadius", Sdf.ValueTypeNames.Float).Set(0.25)
    # World: the box spans x in [-0.25, 0.75]; its top face is z = 0.5, its +X edge x = 0.75.
    builder.collider(
        stage,
        "/World/Ball",
        "sphere",
        translations={
            1: (0.62, 0.0, 0.9),
            2: (0.62, 0.0, 0.8),
            4: (0.62, 0.0, 0.62),
            6: (0.62, 0.0, 1.0),
        },
    )
    stage.SetDefaultPrim(world.GetPrim())
    return builder.save(stage)


def normals_of(stage: Usd.Stage, t: float) -> tuple[np.ndarray, str, bool]:
    """The box's normals at ``t`` as a consumer reads them: flattened values (mesh-local),
    their interpolation, and whether they are indexed."""
    mesh = UsdGeom.Mesh(stage.GetPrimAtPath(BOX))
    primvar = UsdGeom.PrimvarsAPI(mesh).GetPrimvar("normals")
    if primvar and primvar.HasAuthoredValue():
        return (
            np.asarray(primvar.ComputeFlattened(t), np.float32),
            primvar.GetInterpolation(),
            primvar.IsIndexed(),
        )
    return (
        np.asarray(mesh.GetNormalsAttr().Get(t), np.float32),
        mesh.GetNormalsInterpolation(),
        False,
    )


def angle_degrees(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    a = a / np.linalg.norm(a, axis=-1, keepdims=True)
    b = b / np.linalg.norm(b, axis=-1, keepdims=True)
    return np.degrees(np.arccos(np.clip(np.sum(a * b, axis=-1), -1.0, 1.0)))


@pytest.fixture(params=["faceVarying", "indexed"])
def face_varying(request, builder: StageBuilder, tmp_path: Path):
    shot = box_shot(builder, request.param)
    out = tmp_path / "touch.usda"
    summary = skintouch.simulate(shot, out)
    assert summary.touched_meshes == (BOX,)
    return Usd.Stage.Open(str(shot)), composed(out, shot), request.param


def test_face_varying_normals_keep_their_interpolation_and_the_input_away_from_the_dent(
    face_varying,
) -> None:
    original, result, kind = face_varying
    indices = np.asarray(UsdGeom.Mesh(original.GetPrimAtPath(BOX)).GetFaceVertexIndicesAttr().Get())
    before, _, was_indexed = normals_of(original, 4)
    after, interpolation, indexed = normals_of(result, 4)
    assert was_indexed == (kind == "indexed")
    assert (interpolation, indexed) == (UsdGeom.Tokens.faceVarying, False)
    assert after.shape == before.shape == (len(indices), 3)

    moved = np.linalg.norm(world_points(result, BOX, 4) - world_points(original, BOX, 4), axis=1)
    assert moved.max() > 0.03
    rest = world_points(original, BOX, 4)
    near = np.linalg.norm(rest[:, None] - rest[None, moved > 0.0], axis=2).min(axis=1) < 0.2
    far_corners, dented_corners = ~near[indices], (moved > 0.01)[indices]
    assert far_corners.sum() > 2000 and dented_corners.sum() > 20
    # Away from the dent: the input's values, bit for bit.
    assert np.array_equal(after[far_corners], before[far_corners])
    # In the dent: turned with it (the top's +Z leans out of the dent).
    assert np.median(angle_degrees(after[dented_corners], before[dented_corners])) > 5.0
    # The frames before the contact (the ball above the box) are the input's, everywhere.
    for t in (1, 2):
        assert np.array_equal(normals_of(result, t)[0], normals_of(original, t)[0])


def test_a_hard_edge_the_dent_reaches_stays_hard(face_varying) -> None:
    """At the points of the top's +X edge that the dent turns, the top's and the +X side's
    face-vertex normals still meet at the input's 90 degrees (the old per-point average
    put both at 45 degrees, 54.7 at a corner)."""
    original, result, _ = face_varying
    indices = np.asarray(UsdGeom.Mesh(original.GetPrimAtPath(BOX)).GetFaceVertexIndicesAttr().Get())
    before, after = normals_of(original, 4)[0], normals_of(result, 4)[0]
    local = np.asarray(UsdGeom.Mesh(original.GetPrimAtPath(BOX)).GetPointsAttr().Get())
    edge = np.flatnonzero(
        np.isclose(local[:, 0], 0.5) & np.isclose(local[:, 2], 0.5) & (np.abs(local[:, 1]) < 0.5)
    )
    checked = 0
    for point in edge:
        corners = np.flatnonzero(indices == point)
        top = corners[np.isclose(before[corners, 2], 1.0)]
        side = corners[np.isclose(before[corners, 0], 1.0)]
        assert len(top) == 2 and len(side) == 2
        if angle_degrees(after[top[0]], before[top[0]]) < 1.0:
            continue  # the dent does not turn this one
        checked += 1
        np.testing.assert_allclose(angle_degrees(after[top], after[side]), 90.0, atol=0.01)
        # Both face-vertices of one side at a point turn alike.
        np.testing.assert_allclose(after[top[0]], after[top[1]], atol=1e-6)
    assert checked >= 3


def test_uniform_normals_stay_uniform_and_turn_with_their_faces(
    builder: StageBuilder, tmp_path: Path
) -> None:
    shot = box_shot(builder, "uniform")
    out = tmp_path / "touch.usda"
    skintouch.simulate(shot, out)
    original, result = Usd.Stage.Open(str(shot)), composed(out, shot)
    before, _, _ = normals_of(original, 4)
    after, interpolation, _ = normals_of(result, 4)
    assert interpolation == UsdGeom.Tokens.uniform and after.shape == before.shape == (6 * N * N, 3)
    mesh = UsdGeom.Mesh(original.GetPrimAtPath(BOX))
    indices = np.asarray(mesh.GetFaceVertexIndicesAttr().Get()).reshape(-1, 4)
    moved = np.linalg.norm(world_points(result, BOX, 4) - world_points(original, BOX, 4), axis=1)
    dented = (moved[indices] > 0.0).any(axis=1)
    assert 3 < dented.sum() < 6 * N * N / 4
    assert np.array_equal(after[~dented], before[~dented])
    # A dented face's normal is its new face normal turned from the input's: check against
    # the composed points' own geometry (Newell) on the faces that tilted most.
    points = world_points(result, BOX, 4)
    quad = points[indices[dented]]
    newell = np.cross(quad[:, 2] - quad[:, 0], quad[:, 3] - quad[:, 1])
    np.testing.assert_allclose(angle_degrees(after[dented], newell), 0.0, atol=0.05)
    assert angle_degrees(after[dented], before[dented]).max() > 5.0


# --- skinned normals -------------------------------------------------------------------------


def stretched_rig(builder: StageBuilder, interpolation: str) -> Path:
    """The standard skinned grid (conftest), its tip joint scaled non-uniformly (y up to 3x,
    z down to 1/3 by frame 5), random unit normals of ``interpolation`` on the skin, and a
    small ball that touches the skin only at frame 5."""
    stage = builder.new_stage()
    rig = builder.skinned_grid(stage)
    scales = rig.animation.GetScalesAttr()
    for t in range(1, 6):
        s = 1.0 + 0.5 * (t - 1)
        scales.Set(Vt.Vec3hArray([Gf.Vec3h(1, 1, 1), Gf.Vec3h(1, s, 1 / s)]), t)
    mesh = rig.mesh
    count = len(mesh.GetPointsAttr().Get())
    if interpolation == UsdGeom.Tokens.faceVarying:
        count = len(mesh.GetFaceVertexIndicesAttr().Get())
    rng = np.random.default_rng(7)
    normals = rng.normal(size=(count, 3))
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    mesh.CreateNormalsAttr(Vt.Vec3fArray.FromNumpy(normals.astype(np.float32)))
    mesh.SetNormalsInterpolation(interpolation)
    path = builder.save(stage)
    # The ball: at frame 5 just inside the skin's first point (the root's end), far before.
    first = Shot(path).elastic_meshes[0].points_world(5)[0].astype(float)
    builder.collider(
        stage,
        "/Ball",
        "sphere",
        translations={
            4: (first[0], first[1], first[2] + 5.0),
            5: (first[0], first[1], first[2] + 0.19),
        },
    )
    return builder.save(stage)


def baked_world_normals(shot: Path, t: float) -> np.ndarray:
    """``UsdSkel.BakeSkinning``'s normals of the skin at ``t``, world space (baked into the
    session layer of a stage of its own: the file is not touched)."""
    stage = Usd.Stage.Open(str(shot))
    stage.SetEditTarget(stage.GetSessionLayer())
    assert UsdSkel.BakeSkinning(UsdSkel.Root(stage.GetPrimAtPath("/Rig")))
    mesh = UsdGeom.Mesh(stage.GetPrimAtPath("/Rig/Skin"))
    local = np.asarray(mesh.GetNormalsAttr().Get(t), np.float64)
    linear = np.asarray(mesh.ComputeLocalToWorldTransform(t))[:3, :3]
    world = local @ np.linalg.inv(linear).T
    return world / np.linalg.norm(world, axis=1, keepdims=True)


@pytest.mark.parametrize("interpolation", [UsdGeom.Tokens.vertex, UsdGeom.Tokens.faceVarying])
def test_skinned_normals_under_non_uniform_joint_scale_are_bake_skinnings(
    builder: StageBuilder, tmp_path: Path, interpolation: str
) -> None:
    shot = stretched_rig(builder, interpolation)
    out = tmp_path / "touch.usda"
    summary = skintouch.simulate(shot, out)
    assert summary.touched_meshes == ("/Rig/Skin",)
    result = composed(out, shot)
    mesh = UsdGeom.Mesh(result.GetPrimAtPath("/Rig/Skin"))
    assert mesh.GetNormalsInterpolation() == interpolation
    assert not UsdSkel.BindingAPI(mesh).GetSkeletonRel().GetTargets()  # un-skinned
    for t in (2, 3, 4):  # untouched frames, the tip stretched more each frame
        local = np.asarray(mesh.GetNormalsAttr().Get(t), np.float64)
        linear = np.asarray(mesh.ComputeLocalToWorldTransform(t))[:3, :3]
        ours = local @ np.linalg.inv(linear).T
        ours /= np.linalg.norm(ours, axis=1, keepdims=True)
        baked = baked_world_normals(shot, t)
        assert angle_degrees(ours, baked).max() < 1e-3
        if interpolation == UsdGeom.Tokens.vertex:
            # The forward blended matrix (what skinning points offset along the normals
            # gives) is far from it: this rig's scale tells the two apart.
            assert angle_degrees(forward_skinned_normals(shot, t), baked).max() > 10.0


def forward_skinned_normals(shot: Path, t: float) -> np.ndarray:
    """The skin's vertex normals moved as points are (the blended forward matrix), world
    space: UsdSkel skins points offset 0.01 along each normal, minus the skinned points."""
    stage = Usd.Stage.Open(str(shot))
    cache = UsdSkel.Cache()
    root = UsdSkel.Root(stage.GetPrimAtPath("/Rig"))
    cache.Populate(root, Usd.PrimDefaultPredicate)
    (binding,) = [
        b
        for b in cache.ComputeSkelBindings(root, Usd.PrimDefaultPredicate)
        if any(q.GetPrim().GetPath() == "/Rig/Skin" for q in b.GetSkinningTargets())
    ]
    query = next(q for q in binding.GetSkinningTargets() if q.GetPrim().GetPath() == "/Rig/Skin")
    xforms = cache.GetSkelQuery(binding.GetSkeleton()).ComputeSkinningTransforms(t)
    mesh = UsdGeom.Mesh(stage.GetPrimAtPath("/Rig/Skin"))
    points = np.asarray(mesh.GetPointsAttr().Get(t), np.float32)
    normals = np.asarray(mesh.GetNormalsAttr().Get(t), np.float32)
    base, tips = Vt.Vec3fArray.FromNumpy(points), Vt.Vec3fArray.FromNumpy(points + 0.01 * normals)
    assert query.ComputeSkinnedPoints(xforms, base, t) and query.ComputeSkinnedPoints(
        xforms, tips, t
    )
    skeleton = np.asarray(
        UsdGeom.Imageable(binding.GetSkeleton().GetPrim()).ComputeLocalToWorldTransform(t)
    )[:3, :3]
    return (np.asarray(tips, np.float64) - np.asarray(base, np.float64)) @ skeleton


def test_blend_shape_normal_offsets_are_named_in_a_warning(builder: StageBuilder) -> None:
    """Blend shapes pose the points exactly, but their normalOffsets are not applied to the
    layer's normals: the shot says so, naming the blend shape."""
    stage = builder.new_stage()
    rig = builder.skinned_grid(stage)
    n = len(rig.mesh.GetPointsAttr().Get())
    rig.mesh.CreateNormalsAttr(Vt.Vec3fArray([Gf.Vec3f(0, 0, 1)] * n))
    rig.mesh.SetNormalsInterpolation(UsdGeom.Tokens.vertex)
    shape = UsdSkel.BlendShape.Define(stage, f"{rig.mesh.GetPath()}/Lift")
    shape.CreateOffsetsAttr(Vt.Vec3fArray([Gf.Vec3f(0, 0, 0.1)] * n))
    binding = UsdSkel.BindingAPI(rig.mesh.GetPrim())
    binding.CreateBlendShapesAttr(["lift"])
    binding.CreateBlendShapeTargetsRel().SetTargets([shape.GetPath()])
    rig.animation.CreateBlendShapesAttr(["lift"])
    rig.animation.CreateBlendShapeWeightsAttr(Vt.FloatArray([0.5]))
    assert not any("normalOffsets" in w for w in Shot(builder.save(stage)).warnings)
    shape.CreateNormalOffsetsAttr(Vt.Vec3fArray([Gf.Vec3f(0.1, 0, 0)] * n))
    (warning,) = (w for w in Shot(builder.save(stage)).warnings if "normalOffsets" in w)
    assert str(shape.GetPath()) in warning and str(rig.mesh.GetPath()) in warning
