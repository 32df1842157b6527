"""End to end on real stages: shot → engine → layer, composed back over the shot."""

from __future__ import annotations

import hashlib
import itertools
import math
from pathlib import Path

import numpy as np
import pytest
from pxr import Gf, Sdf, Usd, UsdGeom, UsdSkel, Vt

import skintouch
from conftest import StageBuilder, validation_errors
from skintouch.simulate import build_scene, step_frame
from skintouch.stage import Shot

SPHERE_RADIUS = 0.3
#: Sphere centre height per frame over the fine plate (z = 0): it presses 0.06 deep and leaves.
PRESS = {1: 0.6, 3: SPHERE_RADIUS - 0.02, 5: SPHERE_RADIUS - 0.06, 7: SPHERE_RADIUS - 0.06, 9: 0.8}
WIDEST_PATCH = np.sqrt(SPHERE_RADIUS**2 - (SPHERE_RADIUS - 0.06) ** 2)


def press_scene(builder: StageBuilder, *, tcps: float = 24.0, name: str = "shot.usda") -> Path:
    """A fine elastic plate (z = 0, normal +Z) pressed by a sphere from above, frames 1-20;
    plus the standard skinned rig, whose elastic skin is never touched."""
    stage = builder.new_stage(name, time_codes_per_second=tcps, start=1, end=20)
    rig = builder.skinned_grid(stage)
    plate = builder.grid_mesh(stage, "/World/Plate", cols=40, rows=40, length=2.0, width=2.0)
    plate.AddTranslateOp().Set(Gf.Vec3d(-1.0, 0.0, -3.0))
    plate.GetPrim().GetAttribute("skintouch:regionRadius").Set(0.4)
    plate.GetPrim().GetAttribute("skintouch:recoveryTime").Set(0.25)
    sphere = UsdGeom.Sphere.Define(stage, "/World/Ball")
    sphere.CreateRadiusAttr(SPHERE_RADIUS)
    builder.animate_translate(sphere, {t: (0.0, 0.0, z - 3.0) for t, z in PRESS.items()})
    from pxr import UsdPhysics

    UsdPhysics.CollisionAPI.Apply(sphere.GetPrim())
    stage.SetDefaultPrim(rig.root.GetPrim())
    return builder.save(stage)


def composed(output: Path, shot: Path) -> Usd.Stage:
    root = Sdf.Layer.CreateAnonymous(".usda")
    root.subLayerPaths.append(str(output))
    root.subLayerPaths.append(str(shot))
    return Usd.Stage.Open(root)


def world_points(stage: Usd.Stage, path: str, t: float) -> np.ndarray:
    mesh = UsdGeom.Mesh(stage.GetPrimAtPath(path))
    local = np.asarray(mesh.GetPointsAttr().Get(t), dtype=np.float64)
    m = np.asarray(mesh.ComputeLocalToWorldTransform(t))
    return local @ m[:3, :3] + m[3, :3]


@pytest.fixture
def shot(builder: StageBuilder) -> Path:
    return press_scene(builder)


def test_composed_points_equal_the_engine_result_at_every_frame(shot: Path, tmp_path: Path):
    out = tmp_path / "touch.usdc"
    summary = skintouch.simulate(shot, out)
    assert summary.touched_meshes == ("/World/Plate",)
    stage = composed(out, shot)
    replay = Shot(shot)
    scene = build_scene(replay)
    plate = [m.path for m in replay.elastic_meshes].index(Sdf.Path("/World/Plate"))
    dt = 1.0 / replay.time_codes_per_second
    for t in range(1, 21):
        engine = step_frame(scene, replay, float(t), dt)[plate].points_world
        np.testing.assert_allclose(world_points(stage, "/World/Plate", t), engine, atol=2e-6)


def test_the_plate_dents_no_soft_vertex_stays_inside_and_far_vertices_do_not_move(
    shot: Path, tmp_path: Path
):
    out = tmp_path / "touch.usda"
    summary = skintouch.simulate(shot, out)
    assert summary.max_depth == pytest.approx(0.06, abs=1e-5)
    assert summary.max_residual_penetration < 1e-4 * 2.0
    stage, original = composed(out, shot), Usd.Stage.Open(str(shot))
    for t in range(1, 21):
        after = world_points(stage, "/World/Plate", t)
        before = world_points(original, "/World/Plate", t)
        centre = np.asarray(
            UsdGeom.Xformable(original.GetPrimAtPath("/World/Ball")).ComputeLocalToWorldTransform(t)
        )[3, :3]
        # Out of the ball, to the engine's surface tolerance (collider.rs `ON_SURFACE`: 1e-5 x
        # (1 + the largest coordinate, 3 here)): a vertex held on the ball's surface while it
        # presses on can end a substep's motion inside, less than that.
        assert np.all(np.linalg.norm(after - centre, axis=1) >= SPHERE_RADIUS - 4e-5), t
        # Farther than the widest contact patch plus the region radius along the (flat)
        # surface: untouched at every frame, recovery included.
        far = np.linalg.norm(before[:, :2] - centre[:2], axis=1) > WIDEST_PATCH + 0.4 + 0.051
        np.testing.assert_allclose(after[far], before[far], atol=1e-6)  # float32 round trip
    dented = world_points(stage, "/World/Plate", 6)
    assert dented[:, 2].min() == pytest.approx(-3.06, abs=1e-5)


def test_untouched_meshes_stay_skinned_and_are_not_written(shot: Path, tmp_path: Path):
    out = tmp_path / "touch.usda"
    skintouch.simulate(shot, out)
    layer = Sdf.Layer.FindOrOpen(str(out))
    assert layer.GetPrimAtPath("/Rig/Skin") is None
    assert layer.GetPrimAtPath("/Rig") is None
    stage = composed(out, shot)
    cache = UsdSkel.Cache()
    root = UsdSkel.Root(stage.GetPrimAtPath("/Rig"))
    cache.Populate(root, Usd.PrimDefaultPredicate)
    bound = {
        str(t.GetPrim().GetPath())
        for b in cache.ComputeSkelBindings(root, Usd.PrimDefaultPredicate)
        for t in b.GetSkinningTargets()
    }
    assert bound == {"/Rig/Skin"}


def test_the_input_is_byte_identical_after_a_run(shot: Path, tmp_path: Path):
    digest = hashlib.sha256(shot.read_bytes()).hexdigest()
    skintouch.simulate(shot, tmp_path / "touch.usdc", root=tmp_path / "root.usda")
    assert hashlib.sha256(shot.read_bytes()).hexdigest() == digest


@pytest.mark.parametrize("tcps", [24.0, 30.0])
def test_time_codes_per_second_round_trip_and_recovery_is_in_seconds(
    builder: StageBuilder, tmp_path: Path, tcps: float
):
    shot = press_scene(builder, tcps=tcps, name=f"shot{int(tcps)}.usda")
    out, root = tmp_path / f"touch{int(tcps)}.usda", tmp_path / f"root{int(tcps)}.usda"
    skintouch.simulate(shot, out, root=root)
    layer = Sdf.Layer.FindOrOpen(str(out))
    assert layer.timeCodesPerSecond == tcps
    assert layer.framesPerSecond == tcps
    stage, original = Usd.Stage.Open(str(root)), Usd.Stage.Open(str(shot))
    assert stage.GetTimeCodesPerSecond() == tcps
    # The sphere last touches at frame 7 (it is clear of the plate from frame 8 on); the dent
    # eases out over recoveryTime = 0.25 s whatever the frame rate, monotonically.
    moved = {
        t: np.abs(
            world_points(stage, "/World/Plate", t) - world_points(original, "/World/Plate", t)
        ).max()
        for t in range(1, 21)
    }
    assert moved[7] > 0.05
    first_recovered = min(t for t in range(8, 21) if moved[t] < 1e-6)
    assert first_recovered == 7 + math.ceil(0.25 * tcps - 1e-9)
    tail = [moved[t] for t in range(7, first_recovered + 1)]
    assert all(b < a for a, b in itertools.pairwise(tail))


def test_validators_report_no_new_errors_on_the_composed_stage(shot: Path, tmp_path: Path):
    out, root = tmp_path / "touch.usdc", tmp_path / "shot_touched.usda"
    skintouch.simulate(shot, out, root=root)
    before = validation_errors(Usd.Stage.Open(str(shot)))
    after = validation_errors(Usd.Stage.Open(str(root)))
    assert after - before == set()


@pytest.mark.parametrize("kind", ["sphere", "cube", "capsule", "cylinder", "cone", "mesh"])
def test_every_collider_kind_dents_the_plate_and_leaves_no_vertex_inside(
    builder: StageBuilder, tmp_path: Path, kind: str
):
    """Each primitive is exact (not tessellated): the plate ends outside it at every frame."""
    stage = builder.new_stage(f"{kind}.usda", start=1, end=6)
    plate = builder.grid_mesh(stage, "/Plate", cols=30, rows=30, length=1.0, width=1.0)
    plate.AddTranslateOp().Set(Gf.Vec3d(-0.5, 0.0, 0.0))
    plate.GetPrim().GetAttribute("skintouch:regionRadius").Set(0.2)
    # Every builder collider reaches at least 0.1 below its centre; sink it 0.04 into the plate.
    reach = {"sphere": 0.2, "cube": 0.15, "capsule": 0.1, "cylinder": 0.1, "cone": 0.15}
    depth_of_centre = reach.get(kind, 0.1) - 0.04
    builder.collider(
        stage, "/Prop", kind, translations={1: (0.0, 0.0, 0.5), 4: (0.0, 0.0, depth_of_centre)}
    )
    shot = builder.save(stage)
    out = tmp_path / f"{kind}_touch.usda"
    summary = skintouch.simulate(shot, out)
    assert summary.touched_meshes == ("/Plate",)
    assert summary.max_depth == pytest.approx(0.04, abs=2e-3)
    assert summary.max_residual_penetration <= 1e-4
    result = composed(out, shot)
    lowest = min(world_points(result, "/Plate", t)[:, 2].min() for t in range(1, 7))
    assert lowest == pytest.approx(-0.04, abs=2e-3)
    if kind == "cube":
        for t in range(1, 7):
            centre = np.asarray(
                UsdGeom.Xformable(result.GetPrimAtPath("/Prop")).ComputeLocalToWorldTransform(t)
            )[3, :3]
            offset = np.abs(world_points(result, "/Plate", t) - centre)
            assert not np.all(offset < 0.15 - 1e-5, axis=1).any()


def test_authored_normals_are_kept_where_nothing_moved_and_turned_in_the_dent(
    builder: StageBuilder, tmp_path: Path
):
    stage = builder.new_stage("normals.usda", start=1, end=6)
    plate = builder.grid_mesh(stage, "/Plate", cols=30, rows=30, length=1.0, width=1.0)
    plate.AddTranslateOp().Set(Gf.Vec3d(-0.5, 0.0, 0.0))
    plate.GetPrim().GetAttribute("skintouch:regionRadius").Set(0.2)
    # Authored normals that are not what a renderer would compute: tilted towards +X.
    tilted = np.tile(np.float32([0.2, 0.0, 1.0]) / np.float32(np.hypot(0.2, 1.0)), (31 * 31, 1))
    plate.CreateNormalsAttr(tilted)
    plate.SetNormalsInterpolation(UsdGeom.Tokens.vertex)
    builder.collider(stage, "/Prop", "sphere", translations={1: (0.0, 0.0, 0.5), 4: (0, 0, 0.16)})
    shot = builder.save(stage)
    out = tmp_path / "normals_touch.usda"
    skintouch.simulate(shot, out)
    result, original = composed(out, shot), Usd.Stage.Open(str(shot))
    normals = np.asarray(UsdGeom.Mesh(result.GetPrimAtPath("/Plate")).GetNormalsAttr().Get(5))
    moved = np.linalg.norm(
        world_points(result, "/Plate", 5) - world_points(original, "/Plate", 5), axis=1
    )
    # Far: neither the vertex nor any neighbour (one edge = 1/30) moved.
    rest = world_points(original, "/Plate", 5)
    gap = np.linalg.norm(rest[:, None, :] - rest[None, moved > 0.0, :], axis=2).min(axis=1)
    far = gap > 1.5 / 30
    assert far.sum() > 300 and (~far).sum() > 20
    np.testing.assert_allclose(normals[far], tilted[far], atol=1e-6)
    turned = np.degrees(np.arccos(np.clip(np.sum(normals * tilted, axis=1), -1, 1)))
    assert np.median(turned[moved > 0.02]) > 5.0  # inside the dent the normals follow it


def test_subset_region_mode_keeps_the_dent_inside_the_touched_subset(
    builder: StageBuilder, tmp_path: Path
):
    """Two face subsets split the plate at x = 0; a press at x = -0.05 with a radius that
    reaches well across the split moves nothing on the other side."""
    stage = builder.new_stage("subset.usda", start=1, end=5)
    plate = builder.grid_mesh(stage, "/Plate", cols=30, rows=30, length=1.0, width=1.0)
    plate.AddTranslateOp().Set(Gf.Vec3d(-0.5, 0.0, 0.0))
    prim = plate.GetPrim()
    prim.GetAttribute("skintouch:regionRadius").Set(0.3)
    prim.GetAttribute("skintouch:regionMode").Set("subset")
    left = [f for f in range(900) if f % 30 < 15]
    right = [f for f in range(900) if f % 30 >= 15]
    for name, faces in (("Left", left), ("Right", right)):
        UsdGeom.Subset.CreateGeomSubset(plate, name, UsdGeom.Tokens.face, faces, "skintouch:region")
    builder.collider(
        stage, "/Prop", "sphere", translations={1: (-0.12, 0.0, 0.5), 3: (-0.12, 0.0, 0.17)}
    )
    shot = builder.save(stage)
    out = tmp_path / "subset_touch.usda"
    skintouch.simulate(shot, out)
    result, original = composed(out, shot), Usd.Stage.Open(str(shot))
    before, after = world_points(original, "/Plate", 4), world_points(result, "/Plate", 4)
    moved = np.linalg.norm(after - before, axis=1)
    assert moved[before[:, 0] < -0.04].max() > 0.02
    # Points on the border belong to the left subset (the lower label); beyond it, nothing.
    np.testing.assert_allclose(after[before[:, 0] > 0.01], before[before[:, 0] > 0.01], atol=1e-6)


def test_a_mesh_collider_animated_by_its_points(builder: StageBuilder, tmp_path: Path):
    stage = builder.new_stage("points.usda", start=1, end=5)
    plate = builder.grid_mesh(stage, "/Plate", cols=30, rows=30, length=1.0, width=1.0)
    plate.AddTranslateOp().Set(Gf.Vec3d(-0.5, 0.0, 0.0))
    box = builder.collider(stage, "/Box", "mesh", translations={1: (0.0, 0.0, 0.0)})
    points = UsdGeom.Mesh(box.GetPrim()).GetPointsAttr()
    rest = np.asarray(points.Get(), dtype=np.float32)
    for t, z in {1: 0.4, 4: 0.1 - 0.03}.items():  # the box (half size 0.1) sinks 0.03 deep
        points.Set(Vt.Vec3fArray.FromNumpy(rest + np.float32([0, 0, z])), t)
    shot = builder.save(stage)
    out = tmp_path / "points_touch.usda"
    summary = skintouch.simulate(shot, out)
    assert summary.max_depth == pytest.approx(0.03, abs=1e-4)
    assert summary.max_residual_penetration <= 1e-4
    after = world_points(composed(out, shot), "/Plate", 5)
    assert after[:, 2].min() == pytest.approx(-0.03, abs=1e-4)


def test_an_unskinned_mesh_animated_by_time_sampled_points(builder: StageBuilder, tmp_path: Path):
    """The plate rises into a static sphere by its own point samples, under a moving parent."""
    stage = builder.new_stage("sampled.usda", start=1, end=6)
    parent = UsdGeom.Xform.Define(stage, "/Parent")
    builder.animate_translate(parent, {1: (0.0, 0.0, 0.0), 6: (0.3, 0.0, 0.0)})
    plate = builder.grid_mesh(stage, "/Parent/Plate", cols=30, rows=30, length=1.0, width=1.0)
    points = plate.GetPointsAttr()
    rest = np.asarray(points.Get(), dtype=np.float32) - np.float32([0.5, 0.0, 0.0])
    for t in range(1, 7):
        points.Set(Vt.Vec3fArray.FromNumpy(rest + np.float32([-0.06 * (t - 1), 0, 0.01 * t])), t)
    builder.collider(stage, "/Ball", "sphere", translations={1: (0.0, 0.0, 0.2)})  # r 0.2
    shot = builder.save(stage)
    out = tmp_path / "sampled_touch.usdc"
    summary = skintouch.simulate(shot, out)
    assert summary.touched_meshes == ("/Parent/Plate",)
    assert summary.max_depth == pytest.approx(0.06, abs=1e-3)  # z = 0.06 at frame 6
    result = composed(out, shot)
    for t in range(1, 7):
        after = world_points(result, "/Parent/Plate", t)
        assert np.linalg.norm(after - [0.0, 0.0, 0.2], axis=1).min() >= 0.2 - 2e-5


def test_a_static_mesh_gets_samples_only_where_it_is_dented(shot: Path, tmp_path: Path):
    """Nothing that equals the input is written: the plate (static points, rigid transform)
    gets samples on its dented frames and one undented frame each side, and every other frame
    resolves to the input's own points, bit for bit."""
    out = tmp_path / "touch.usdc"
    skintouch.simulate(shot, out)
    replay = Shot(shot)
    scene = build_scene(replay)
    plate = [m.path for m in replay.elastic_meshes].index(Sdf.Path("/World/Plate"))
    dt = 1.0 / replay.time_codes_per_second
    dented = [t for t in range(1, 21) if step_frame(scene, replay, float(t), dt)[plate].moved]
    assert dented and dented[0] > 2 and dented[-1] < 19, dented
    layer = Sdf.Layer.FindOrOpen(str(out))
    times = layer.ListTimeSamplesForPath("/World/Plate.points")
    assert times == [dented[0] - 1, *range(dented[0], dented[-1] + 1), dented[-1] + 1]
    stage = composed(out, shot)
    original = Usd.Stage.Open(str(shot))
    for t in [*range(1, dented[0]), *range(dented[-1] + 1, 21)]:
        got = UsdGeom.Mesh(stage.GetPrimAtPath("/World/Plate")).GetPointsAttr().Get(t)
        want = UsdGeom.Mesh(original.GetPrimAtPath("/World/Plate")).GetPointsAttr().Get(t)
        assert got == want, f"frame {t}"


def test_max_depth_caps_a_deep_press_and_the_run_reports_where(builder: StageBuilder, tmp_path):
    """A ball sunk 6 cm into a plate capped at skintouch:maxDepth 2 cm: the dent stops at
    2 cm, and the summary, the log and customLayerData name the prim, the frames and the worst
    residual penetration."""
    shot = press_scene(builder)
    stage = Usd.Stage.Open(str(shot))
    stage.GetPrimAtPath("/World/Plate").CreateAttribute(
        "skintouch:maxDepth", Sdf.ValueTypeNames.Float
    ).Set(0.02)
    stage.GetRootLayer().Save()
    out = tmp_path / "touch.usda"
    summary = skintouch.simulate(shot, out)
    plate = next(m for m in summary.meshes if m.path == "/World/Plate")
    assert plate.max_displacement <= 0.02 * (1 + 1e-5)
    assert plate.max_residual_penetration == pytest.approx(0.04, abs=0.005)
    assert 5.0 in plate.frames_with_residual and 1.0 not in plate.frames_with_residual
    warning = next(w for w in summary.warnings if w.startswith("/World/Plate: skin is left"))
    assert "skintouch:maxDepth" in warning and "mm inside a collider" in warning
    data = Sdf.Layer.FindOrOpen(str(out)).customLayerData["skintouch"]["residualPenetration"]
    assert list(data) == ["/World/Plate"]
    assert data["/World/Plate"]["worst"] == pytest.approx(plate.max_residual_penetration)
    assert list(data["/World/Plate"]["frames"]) == list(plate.frames_with_residual)
    # Without the cap the same press leaves nothing inside and reports nothing.
    uncapped = skintouch.simulate(press_scene(builder, name="free.usda"), tmp_path / "free_t.usda")
    assert all(not m.frames_with_residual for m in uncapped.meshes)
    assert "residualPenetration" not in Sdf.Layer.FindOrOpen(
        str(tmp_path / "free_t.usda")
    ).customLayerData.get("skintouch", {})


def test_a_ball_touching_a_single_sided_plate_from_behind_pushes_it_away(
    builder: StageBuilder, tmp_path: Path
):
    """The plate faces +Z; a ball comes up from below and touches it 0.02 from behind: the
    plate goes up by that much, not down through the ball (0.38 along its inverse normal)."""
    stage = builder.new_stage("behind.usda", start=1, end=12)
    plate = builder.grid_mesh(stage, "/Plate", cols=30, rows=30, length=1.0, width=1.0)
    plate.AddTranslateOp().Set(Gf.Vec3d(-0.5, 0.0, 0.0))
    plate.GetPrim().GetAttribute("skintouch:regionRadius").Set(0.2)
    plate.GetPrim().GetAttribute("skintouch:recoveryTime").Set(0.2)
    touch = (0.0, 0.0, -0.2 + 0.02)
    builder.collider(
        stage,
        "/Prop",
        "sphere",
        translations={1: (0.0, 0.0, -0.5), 4: touch, 6: touch, 7: (0, 0, -1)},
    )
    shot = builder.save(stage)
    out = tmp_path / "behind_touch.usda"
    summary = skintouch.simulate(shot, out)
    assert summary.max_depth == pytest.approx(0.02, abs=2e-3)
    assert summary.max_residual_penetration <= 1e-4
    result, original = composed(out, shot), Usd.Stage.Open(str(shot))
    moved = {
        t: world_points(result, "/Plate", t) - world_points(original, "/Plate", t)
        for t in range(1, 13)
    }
    assert moved[5][:, 2].max() == pytest.approx(0.02, abs=2e-3)
    assert all(moved[t][:, 2].min() >= -1e-6 for t in moved), "pushed into the ball"
    assert np.abs(moved[12]).max() < 1e-6, "recovered after the ball left"
