"""Posing on real third-party content, against usd-core's own evaluation (never our code).

- Pixar's ``tests/real/openusd/blendshapes.usda`` (blend shapes with inbetweens, no joints):
  :class:`~skintouch.stage.ElasticMesh` points against ``UsdSkel.BakeSkinning`` of a separate
  in-memory stage and against the asset's own ``GroundTruth`` mesh, at every frame; and the
  composed stage (input + our layer) equal to the bake wherever the dent is not.
- The generic hand ``tests/real/generic_hand/left_curl.usda`` with a blend shape (and an
  inbetween) added in a wrapper layer, and with its joints given as a ``skel:joints`` subset in
  another order: against ``BakeSkinning`` at every frame.
- Colliders: a skinned (with a blend shape) mesh, a skinned Cube, a point-animated mesh under an
  animated transform and meshes inside instances: the engine's inputs (``frame_inputs``)
  against ``BakeSkinning`` or ``ComputePointsAtTime`` and ``ComputeLocalToWorldTransform``; end
  to end, the dent is the posed collider's, not the authored one's.
- An elastic mesh inside an instance, end to end: that instance is dented in the composed stage,
  the other one is not.

Wrapper layers are built in ``tmp_path`` and reference the assets by absolute path: the assets
are never edited. ``BakeSkinning`` runs on an in-memory stage that sublayers the shot (it writes
into that stage's anonymous root layer), never on a file.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from pxr import Gf, Sdf, Usd, UsdGeom, UsdPhysics, UsdSkel, Vt

import skintouch
from conftest import StageBuilder, _box_mesh
from skintouch.pipeline import frame_inputs
from skintouch.stage import Shot
from skintouch.validate import check

REAL = Path(__file__).parent / "real"
BLENDSHAPES = REAL / "openusd" / "blendshapes.usda"
HAND = REAL / "generic_hand" / "left_curl.usda"


# --- usd-core's own evaluation ----------------------------------------------------------------


def _to_world(points: object, prim: Usd.Prim, time: float) -> np.ndarray:
    """``points`` (prim-local) through usd-core's local-to-world of ``prim`` at ``time``."""
    matrix = np.array(UsdGeom.Imageable(prim).ComputeLocalToWorldTransform(time))
    return np.asarray(points, np.float64) @ matrix[:3, :3] + matrix[3, :3]


def _usd_world_points(prim: Usd.Prim, time: float) -> np.ndarray:
    """A PointBased prim's points at ``time`` in world space, as usd-core composes them."""
    points = UsdGeom.PointBased(prim).ComputePointsAtTime(Usd.TimeCode(time), Usd.TimeCode(time))
    return _to_world(points, prim, time)


def _baked(path: Path) -> Usd.Stage:
    """A separate in-memory stage over the shot at ``path`` with ``UsdSkel.BakeSkinning`` run on
    every SkelRoot over the stage's time range (into the in-memory root layer)."""
    shot_layer = Sdf.Layer.FindOrOpen(str(path))
    stage = Usd.Stage.CreateInMemory()
    root_layer = stage.GetRootLayer()
    root_layer.subLayerPaths = [str(path)]
    # The shot's timing, so that its samples compose as in the shot itself.
    root_layer.timeCodesPerSecond = shot_layer.timeCodesPerSecond
    root_layer.startTimeCode, root_layer.endTimeCode = (
        shot_layer.startTimeCode,
        shot_layer.endTimeCode,
    )
    interval = Gf.Interval(stage.GetStartTimeCode(), stage.GetEndTimeCode())
    assert interval.size > 0
    roots = [UsdSkel.Root(p) for p in stage.Traverse() if p.IsA(UsdSkel.Root)]
    assert roots
    for root in roots:
        assert UsdSkel.BakeSkinning(root, interval)
    return stage


def _wrapper(folder: Path, name: str, asset: Path, *, up_axis: str, end: float) -> Usd.Stage:
    """A new shot file that sublayers ``asset`` (by absolute path), with its metadata."""
    stage = Usd.Stage.CreateNew(str(folder / name))
    stage.GetRootLayer().subLayerPaths = [str(asset)]
    stage.SetTimeCodesPerSecond(24.0)
    stage.SetFramesPerSecond(24.0)
    stage.SetStartTimeCode(1.0)
    stage.SetEndTimeCode(end)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    UsdGeom.SetStageUpAxis(stage, up_axis)
    return stage


def _frames(shot: Shot) -> list[float]:
    return shot.frame_time_codes()


# --- (a) Pixar's blend shapes -------------------------------------------------------------------


def _blendshape_shot(folder: Path) -> Path:
    """blendshapes.usda with SkinTouchElasticAPI on /TestPlane/Mesh (frames 1-131)."""
    stage = _wrapper(folder, "plane.usda", BLENDSHAPES, up_axis="Z", end=131.0)
    StageBuilder.apply_elastic(stage.OverridePrim("/TestPlane/Mesh"))
    stage.SetDefaultPrim(stage.GetPrimAtPath("/TestPlane"))
    return StageBuilder.save(stage)


def test_pixar_blend_shapes_match_bake_skinning_and_ground_truth(tmp_path: Path) -> None:
    path = _blendshape_shot(tmp_path)
    shot = Shot(path)
    (mesh,) = shot.elastic_meshes
    assert mesh.skinned
    assert not [w for w in shot.warnings if "blend shape" in w]
    baked = _baked(path)
    plane, truth = baked.GetPrimAtPath("/TestPlane/Mesh"), baked.GetPrimAtPath("/GroundTruth/Mesh")
    worst_bake = worst_truth = moved = 0.0
    for t in _frames(shot):
        ours = mesh.points_world(t).astype(np.float64)
        worst_bake = max(worst_bake, np.abs(ours - _usd_world_points(plane, t)).max())
        worst_truth = max(worst_truth, np.abs(ours - _usd_world_points(truth, t)).max())
        rest = _to_world(mesh.authored_points(t), shot.stage.GetPrimAtPath(mesh.path), t)
        moved = max(moved, np.abs(ours - rest).max())
    assert moved > 10.0  # the blend shapes move the plane by up to 39 units
    assert worst_bake <= 1e-5  # float precision of coordinates up to 44
    assert worst_truth <= 1e-3  # the asset's own ground truth (2.3e-4 from the bake)
    assert [p.message for p in check(path) if p.severity == "error"] == []


def test_composed_blend_shape_mesh_is_the_bake_plus_only_the_dent(
    tmp_path: Path, builder: StageBuilder
) -> None:
    """A sphere presses the plane at frames 2-4 where no blend shape moves it (x = 4), then
    leaves: the composed stage (input + layer) is the bake at every frame but there."""
    path = _blendshape_shot(tmp_path)
    stage = Usd.Stage.Open(str(path))
    sphere = UsdGeom.Sphere.Define(stage, "/Ball")
    sphere.CreateRadiusAttr(0.5)
    UsdPhysics.CollisionAPI.Apply(sphere.GetPrim())
    builder.animate_translate(
        sphere, {1: (4, 2, 0), 2: (4, 0.8, 0), 3: (4, 0.3, 0), 4: (4, 0.8, 0), 5: (4, 100, 0)}
    )
    stage.GetRootLayer().Save()
    output = tmp_path / "touch.usda"
    summary = skintouch.simulate(path, output, frames=(1, 60))
    assert summary.touched_meshes == ("/TestPlane/Mesh",)
    composed = Usd.Stage.CreateInMemory()
    composed.GetRootLayer().subLayerPaths = [str(output), str(path)]
    baked = _baked(path)  # the prims below live as long as their stage
    bake = baked.GetPrimAtPath("/TestPlane/Mesh")
    mesh = composed.GetPrimAtPath("/TestPlane/Mesh")
    diff = {
        t: np.abs(_usd_world_points(mesh, t) - _usd_world_points(bake, t)).max(axis=1)
        for t in range(1, 61)
    }
    assert diff[3].max() > 0.15  # the dent (the sphere is 0.2 below the plane)
    assert diff[3].max() < 0.25
    for t in [1, *range(30, 61)]:  # before the press, and long after it recovered
        assert diff[t].max() <= 1e-5, t


# --- (b, c) the hand: blend shapes over joints, joint subsets ------------------------------------


def _hand_shot(folder: Path, *, blend_shape: bool, joint_subset: bool) -> Path:
    """left_curl.usda with SkinTouchElasticAPI on /Hand/Geom, and in the wrapper layer:

    - ``blend_shape``: a BlendShape "swell" moving the points of the palm side out by 1 cm from
      the hand's centre, with an inbetween at weight 0.5 of only 0.2 of it, driven by the curl
      animation from 0 to 1.5 (so the inbetween and the extrapolation both matter);
    - ``joint_subset``: ``skel:joints`` on the mesh, the joints it uses in reverse order, with
      ``skel:jointIndices`` remapped to it (the same skinning, spelled as a subset).
    """
    name = f"hand_{int(blend_shape)}{int(joint_subset)}.usda"
    stage = _wrapper(folder, name, HAND, up_axis="Y", end=48.0)
    stage.SetDefaultPrim(stage.GetPrimAtPath("/Hand"))
    geom = stage.GetPrimAtPath("/Hand/Geom")
    StageBuilder.apply_elastic(geom)
    binding = UsdSkel.BindingAPI(geom)
    if blend_shape:
        rest = np.asarray(UsdGeom.Mesh(geom).GetPointsAttr().Get(), np.float64)
        centre = rest.mean(axis=0)
        indices = np.flatnonzero(rest[:, 2] > centre[2])
        away = rest[indices] - centre
        full = 0.01 * away / np.linalg.norm(away, axis=1, keepdims=True)
        shape = UsdSkel.BlendShape.Define(stage, "/Hand/Geom/Swell")
        shape.CreateOffsetsAttr(Vt.Vec3fArray.FromNumpy(full.astype(np.float32)))
        shape.CreatePointIndicesAttr(Vt.IntArray([int(i) for i in indices]))
        inbetween = shape.CreateInbetween("half")
        inbetween.SetWeight(0.5)
        inbetween.SetOffsets(Vt.Vec3fArray.FromNumpy((0.2 * full).astype(np.float32)))
        binding.CreateBlendShapesAttr(["swell"])
        binding.CreateBlendShapeTargetsRel().SetTargets([shape.GetPath()])
        anim = UsdSkel.Animation(stage.GetPrimAtPath("/Hand/Skel/Curl"))
        anim.CreateBlendShapesAttr(["swell"])
        weights = anim.CreateBlendShapeWeightsAttr()
        for t in range(1, 49):
            weights.Set(Vt.FloatArray([1.5 * (t - 1) / 47]), t)
    if joint_subset:
        skeleton_joints = list(
            UsdSkel.Skeleton(stage.GetPrimAtPath("/Hand/Skel")).GetJointsAttr().Get()
        )
        primvar = binding.GetJointIndicesPrimvar()
        old = np.asarray(primvar.Get(), np.int64)
        used = sorted(set(old.tolist()), reverse=True)
        new_index = {joint: k for k, joint in enumerate(used)}
        binding.CreateJointsAttr([skeleton_joints[j] for j in used])
        remapped = np.array([new_index[j] for j in old.tolist()], np.int32)
        assert np.any(remapped != old)  # the subset is spelled differently
        primvar.Set(Vt.IntArray(remapped.tolist()))
    return StageBuilder.save(stage)


@pytest.mark.parametrize(
    ("blend_shape", "joint_subset"), [(True, False), (False, True), (True, True)]
)
def test_hand_posed_as_bake_skinning(tmp_path: Path, blend_shape: bool, joint_subset: bool) -> None:
    path = _hand_shot(tmp_path, blend_shape=blend_shape, joint_subset=joint_subset)
    shot = Shot(path)
    (mesh,) = shot.elastic_meshes
    baked, shipped = _baked(path), _baked(HAND)  # the prims below live as long as these
    bake = baked.GetPrimAtPath("/Hand/Geom")
    plain = shipped.GetPrimAtPath("/Hand/Geom")  # the asset as shipped: joints only
    worst = swell = 0.0
    for t in _frames(shot):
        ours = mesh.points_world(t).astype(np.float64)
        worst = max(worst, np.abs(ours - _usd_world_points(bake, t)).max())
        swell = max(swell, np.abs(ours - _usd_world_points(plain, t)).max())
    assert worst <= 2e-6  # float precision on a 0.2-unit hand
    if blend_shape:
        # Weight 1.5 at the last frame, extrapolated along the last segment (the inbetween at
        # 0.5 holds 0.2 of the shape, 1.0 all of it): 0.2 + 2 x 0.8 = 1.8 cm (1.5 without it).
        assert 0.0175 < swell < 0.0185
    else:
        assert swell <= 2e-6  # the subset skins exactly as the skeleton's order does


# --- (d) colliders posed as USD poses them ----------------------------------------------------


def _prop_rig(stage: Usd.Stage, builder: StageBuilder, kind: str) -> Usd.Prim:
    """A SkelRoot /Prop at x = 1 whose joint ``root/prop`` scales a 2-unit collider to 0.2 and
    lowers it from z = 0.5 to z = 0.05 over frames 1-5: a box mesh (vertex influences, and a
    blend shape "sag" that moves its bottom face down 0.5 authored units, weight 0 to 1), or a
    Cube (constant influences: UsdSkel skins its transform)."""
    root = UsdSkel.Root.Define(stage, "/Prop")
    root.AddTranslateOp().Set(Gf.Vec3d(1.0, 0.0, 0.0))
    skeleton = UsdSkel.Skeleton.Define(stage, "/Prop/Skel")
    joints = ["root", "root/prop"]
    skeleton.CreateJointsAttr(joints)
    identity = Vt.Matrix4dArray([Gf.Matrix4d(1), Gf.Matrix4d(1)])
    skeleton.CreateBindTransformsAttr(identity)
    skeleton.CreateRestTransformsAttr(identity)
    anim = UsdSkel.Animation.Define(stage, "/Prop/Skel/Lower")
    anim.CreateJointsAttr(joints)
    anim.CreateRotationsAttr(Vt.QuatfArray([Gf.Quatf(1), Gf.Quatf(1)]))
    anim.CreateScalesAttr(Vt.Vec3hArray([Gf.Vec3h(1, 1, 1), Gf.Vec3h(0.1, 0.1, 0.1)]))
    translations = anim.CreateTranslationsAttr()
    for t in range(1, 6):
        z = 0.5 + (0.05 - 0.5) * (t - 1) / 4
        translations.Set(Vt.Vec3fArray([Gf.Vec3f(0, 0, 0), Gf.Vec3f(0, 0, z)]), t)
    UsdSkel.BindingAPI.Apply(skeleton.GetPrim()).CreateAnimationSourceRel().SetTargets(
        [anim.GetPath()]
    )
    if kind == "cube":
        cube = UsdGeom.Cube.Define(stage, "/Prop/Cube")
        cube.CreateSizeAttr(2.0)
        prim = cube.GetPrim()
        binding = UsdSkel.BindingAPI.Apply(prim)
        binding.CreateJointIndicesPrimvar(True, 1).Set(Vt.IntArray([1]))
        binding.CreateJointWeightsPrimvar(True, 1).Set(Vt.FloatArray([1.0]))
    else:
        prim = _box_mesh(stage, "/Prop/Box", 1.0).GetPrim()
        binding = UsdSkel.BindingAPI.Apply(prim)
        binding.CreateJointIndicesPrimvar(False, 1).Set(Vt.IntArray([1] * 8))
        binding.CreateJointWeightsPrimvar(False, 1).Set(Vt.FloatArray([1.0] * 8))
        sag = UsdSkel.BlendShape.Define(stage, "/Prop/Box/Sag")
        sag.CreateOffsetsAttr(Vt.Vec3fArray([Gf.Vec3f(0, 0, -0.5)] * 4))
        sag.CreatePointIndicesAttr(Vt.IntArray([0, 1, 2, 3]))  # the z = -1 face
        binding.CreateBlendShapesAttr(["sag"])
        binding.CreateBlendShapeTargetsRel().SetTargets([sag.GetPath()])
        anim.CreateBlendShapesAttr(["sag"])
        weights = anim.CreateBlendShapeWeightsAttr()
        for t in range(1, 6):
            weights.Set(Vt.FloatArray([(t - 1) / 4]), t)
    binding.CreateSkeletonRel().SetTargets([skeleton.GetPath()])
    UsdPhysics.CollisionAPI.Apply(prim)
    return prim


@pytest.mark.parametrize(
    ("kind", "depth"),
    [
        ("mesh", 0.10),  # bottom at 0.05 - 0.1 - 0.05 (the blend shape, scaled) = -0.1
        ("cube", 0.05),  # bottom at 0.05 - 0.1 = -0.05; authored, it would be at 0.05 - 1
    ],
)
def test_skinned_collider_is_used_at_its_skinned_pose(
    builder: StageBuilder, kind: str, depth: float
) -> None:
    """The issue's bug: a skinned collider read at its authored pose (a 2-unit cube instead of
    a 0.2 one). The engine's inputs equal the bake, and the dent is the posed size's."""
    stage = builder.new_stage()
    builder.grid_mesh(stage, "/World/Skin", cols=24, rows=24, length=2.0, width=2.0)
    collider_prim = _prop_rig(stage, builder, kind)
    path = builder.save(stage)
    shot = Shot(path)
    (collider,) = shot.colliders
    assert collider.path == collider_prim.GetPath() and collider.skinned
    assert not shot.warnings
    baked = _baked(path)  # the prim below lives as long as its stage
    bake = baked.GetPrimAtPath(collider.path)
    for t in _frames(shot):
        _, poses, points = frame_inputs(shot, t)
        if kind == "mesh":
            ours = _to_world_rows(points[0], poses[0])
            expected = _usd_world_points(bake, t)
        else:  # the cube's eight corners, through the pose the engine takes
            corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)])
            ours = _to_world_rows(corners, poses[0])
            expected = _to_world(corners, bake, t)
        np.testing.assert_allclose(ours, expected, atol=1e-6)
    assert np.ptp(ours[:, 0]) == pytest.approx(0.2, abs=1e-3)  # not the authored 2
    summary = skintouch.simulate(path, builder.folder / "touch.usda")
    assert summary.max_depth == pytest.approx(depth, abs=0.01)


def _to_world_rows(points: np.ndarray, matrix: np.ndarray) -> np.ndarray:
    return np.asarray(points, np.float64) @ matrix[:3, :3] + matrix[3, :3]


def _instanced_pebbles(stage: Usd.Stage, builder: StageBuilder) -> None:
    """A prototype (under the class /_Protos, never found itself) holding a box mesh collider
    of half size 0.1, and two instances of it: /World/PebbleA lowered into the skin at x = 0.5
    (bottom 0.08 below it at frame 5), /World/PebbleB far above it."""
    stage.CreateClassPrim("/_Protos")
    UsdGeom.Xform.Define(stage, "/_Protos/Pebble")
    box = _box_mesh(stage, "/_Protos/Pebble/Box", 0.1)
    UsdPhysics.CollisionAPI.Apply(box.GetPrim())
    for name, frames in (
        ("PebbleA", {1: (0.5, 0.0, 0.5), 5: (0.5, 0.0, 0.02)}),
        ("PebbleB", {1: (1.5, 0.0, 5.0), 5: (1.5, 0.0, 4.0)}),
    ):
        pebble = UsdGeom.Xform.Define(stage, f"/World/{name}")
        pebble.GetPrim().GetReferences().AddInternalReference("/_Protos/Pebble")
        pebble.GetPrim().SetInstanceable(True)
        builder.animate_translate(pebble, frames)


def test_point_animated_and_instanced_colliders_are_posed_as_usd_composes_them(
    builder: StageBuilder,
) -> None:
    stage = builder.new_stage()
    builder.grid_mesh(stage, "/World/Skin", cols=24, rows=24, length=2.0, width=2.0)
    # A box that grows by its points, under a parent that moves.
    mover = UsdGeom.Xform.Define(stage, "/World/Mover")
    builder.animate_translate(mover, {1: (1.5, 0.0, 3.0), 5: (1.5, 0.5, 2.0)})
    grower = _box_mesh(stage, "/World/Mover/Grower", 0.1)
    UsdPhysics.CollisionAPI.Apply(grower.GetPrim())
    rest = np.asarray(grower.GetPointsAttr().Get(), np.float32)
    for t in range(1, 6):
        grower.GetPointsAttr().Set(Vt.Vec3fArray.FromNumpy(rest * (1.0 + 0.5 * (t - 1))), t)
    _instanced_pebbles(stage, builder)
    path = builder.save(stage)
    shot = Shot(path)
    names = [str(c.path) for c in shot.colliders]
    assert names == ["/World/Mover/Grower", "/World/PebbleA/Box", "/World/PebbleB/Box"]
    moved = 0.0
    for t in _frames(shot):
        _, poses, points = frame_inputs(shot, t)
        for k, collider in enumerate(shot.colliders):
            prim = shot.stage.GetPrimAtPath(collider.path)
            ours = _to_world_rows(points[k], poses[k])
            np.testing.assert_allclose(ours, _usd_world_points(prim, t), atol=1e-6)
            moved = max(moved, np.abs(ours - _to_world_rows(points[k], np.eye(4))).max())
    assert moved > 1.0
    assert shot.stage.GetPrimAtPath("/World/PebbleA/Box").IsInstanceProxy()
    summary = skintouch.simulate(path, builder.folder / "touch.usda")
    assert summary.max_depth == pytest.approx(0.08, abs=0.01)  # PebbleA's bottom


# --- (e) an elastic mesh inside an instance ---------------------------------------------------


def test_elastic_mesh_inside_an_instance_is_dented_in_that_instance_only(
    builder: StageBuilder,
) -> None:
    stage = builder.new_stage()
    stage.CreateClassPrim("/_Protos")
    UsdGeom.Xform.Define(stage, "/_Protos/Patch")
    builder.grid_mesh(stage, "/_Protos/Patch/Skin", cols=16, rows=16, length=1.0, width=1.0)
    for name, offset in (("A", (0.0, 0.0, 0.0)), ("B", (0.0, 2.0, 0.0))):
        patch = UsdGeom.Xform.Define(stage, f"/World/{name}")
        patch.GetPrim().GetReferences().AddInternalReference("/_Protos/Patch")
        patch.GetPrim().SetInstanceable(True)
        patch.AddTranslateOp().Set(Gf.Vec3d(*offset))
    builder.collider(
        stage, "/World/Ball", "sphere", translations={1: (0.5, 0.0, 0.5), 5: (0.5, 0.0, 0.1)}
    )
    path = builder.save(stage)
    before = path.read_bytes()
    shot = Shot(path)
    assert [(str(m.path), m.instance_roots) for m in shot.elastic_meshes] == [
        ("/World/A/Skin", (Sdf.Path("/World/A"),)),
        ("/World/B/Skin", (Sdf.Path("/World/B"),)),
    ]
    output = builder.folder / "touch.usda"
    summary = skintouch.simulate(path, output)
    assert path.read_bytes() == before
    assert summary.touched_meshes == ("/World/A/Skin",)
    assert any("/World/A" in w and "instanceable = false" in w for w in summary.warnings)
    composed = Usd.Stage.CreateInMemory()
    composed.GetRootLayer().subLayerPaths = [str(output), str(path)]
    assert not composed.GetPrimAtPath("/World/A").IsInstance()
    assert composed.GetPrimAtPath("/World/B").IsInstance()
    for t in _frames(shot):
        a_in = _usd_world_points(shot.stage.GetPrimAtPath("/World/A/Skin"), t)
        a_out = _usd_world_points(composed.GetPrimAtPath("/World/A/Skin"), t)
        b_in = _usd_world_points(shot.stage.GetPrimAtPath("/World/B/Skin"), t)
        b_out = _usd_world_points(composed.GetPrimAtPath("/World/B/Skin"), t)
        assert np.array_equal(b_out, b_in), t
        if t == 5:  # the ball (radius 0.2) is 0.1 below the skin there
            assert np.abs(a_out - a_in).max() == pytest.approx(0.1, abs=0.01)


def test_blend_shape_point_index_out_of_range_names_the_blend_shape(tmp_path: Path) -> None:
    """Bad input (an over in the wrapper, the asset untouched): a GeometryError naming the
    BlendShape prim and its attribute, when the shot is opened."""
    path = _blendshape_shot(tmp_path)
    stage = Usd.Stage.Open(str(path))
    indices = stage.GetPrimAtPath("/TestPlane/Mesh/targetB").GetAttribute("pointIndices")
    values = list(indices.Get())
    values[3] = 121  # the plane has 121 points
    indices.Set(Vt.IntArray(values))
    stage.GetRootLayer().Save()
    with pytest.raises(skintouch.GeometryError, match=r"/TestPlane/Mesh/targetB: pointIndices"):
        Shot(path)


def test_joint_regions_on_a_blend_shape_only_mesh_warn_and_fall_back(tmp_path: Path) -> None:
    """regionMode 'joint' on the Pixar plane (no joint influences): a warning naming the prim and
    the attribute, and the radius alone bounds the spread (it was an internal error)."""
    path = _blendshape_shot(tmp_path)
    stage = Usd.Stage.Open(str(path))
    stage.GetPrimAtPath("/TestPlane/Mesh").CreateAttribute(
        "skintouch:regionMode", Sdf.ValueTypeNames.Token, variability=Sdf.VariabilityUniform
    ).Set("joint")
    stage.GetRootLayer().Save()
    shot = Shot(path)
    assert any(
        w.startswith("/TestPlane/Mesh: skintouch:regionMode is 'joint'") and "no joint" in w
        for w in shot.warnings
    )
    assert not shot.elastic_meshes[0].region_labels.any()
