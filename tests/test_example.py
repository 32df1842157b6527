"""The bundled example on the real rigged hand: what `make demo` runs, checked end to end."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from pxr import Usd, UsdGeom

import skintouch
from skintouch.stage import Shot
from test_simulate import composed, world_points
from usd_truth import usdskel_world_points

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def _load(name: str):
    spec = importlib.util.spec_from_file_location(name, EXAMPLES / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _sphere(stage: Usd.Stage, t: float) -> tuple[np.ndarray, float]:
    sphere = UsdGeom.Sphere(stage.GetPrimAtPath("/Prop"))
    m = np.asarray(sphere.ComputeLocalToWorldTransform(t))
    return m[3, :3], sphere.GetRadiusAttr().Get(t) * np.linalg.norm(m[0, :3])


@pytest.fixture(scope="module")
def demo(tmp_path_factory: pytest.TempPathFactory):
    out = tmp_path_factory.mktemp("demo")
    shot, _ = _load("build_hand_press").build(out)
    layer, root = out / "hand_press_touch.usdc", out / "hand_press_touched.usda"
    summary = skintouch.simulate(shot, layer, root=root)
    return shot, root, summary


def test_the_palm_dents_and_recovers(demo):
    _, _, summary = demo
    assert summary.touched_meshes == ("/Hand/Geom",)
    assert summary.frames_in_contact >= 15
    assert 0.004 < summary.max_depth < 0.006  # the scene presses 5 mm
    # At most 1e-4 of the scene's size (the hand is about 0.2 m) left inside.
    assert summary.max_residual_penetration <= 1e-4 * 0.2


def test_nails_never_move_skin_stays_outside_the_prop_and_far_skin_is_untouched(demo):
    shot_path, root, _ = demo
    shot = Shot(shot_path)
    mesh = shot.elastic_meshes[0]
    nails = mesh.elasticity == 0.0
    assert nails.sum() == 45  # nine vertices on each of the five nails, from the texture
    result = Usd.Stage.Open(str(root))
    radius_world = mesh.params.region_radius_world
    clearance = np.full(mesh.num_points, np.inf)  # nearest the prop's surface ever came
    moved_ever = np.zeros(mesh.num_points)
    for t in range(1, 49):
        before = mesh.points_world(t).astype(np.float64)
        after = world_points(result, "/Hand/Geom", t)
        moved = np.linalg.norm(after - before, axis=1)
        assert moved[nails].max() < 1e-6, f"a nail moved at frame {t}"
        centre, r = _sphere(result, t)
        assert np.linalg.norm(after - centre, axis=1).min() >= r - 2e-5, t
        clearance = np.minimum(clearance, np.linalg.norm(before - centre, axis=1) - r)
        moved_ever = np.maximum(moved_ever, moved)
    # Farther from every contact than the region radius (in space, so also along the surface):
    far = clearance > radius_world + 1e-3
    assert far.sum() > 1000
    assert moved_ever[far].max() < 1e-6, "skin beyond the region moved"
    assert moved_ever.max() > 0.004


def test_the_palm_blanches_flushes_and_returns(demo):
    _, root, summary = demo
    assert summary.meshes[0].frames_colored >= 30
    result = Usd.Stage.Open(str(root))
    blend = UsdGeom.PrimvarsAPI(result.GetPrimAtPath("/Hand/Geom")).GetPrimvar("skintouch:blend")
    weights = {t: np.asarray(blend.ComputeFlattened(t)) for t in (20, 31, 37, 44, 48)}
    for w in weights.values():
        assert np.abs(w.sum(axis=1) - 1.0).max() < 1e-6 and w.min() >= -1e-7
    assert weights[20][:, 1].max() == pytest.approx(1.0)  # pressed 5 mm: full contact colour
    assert weights[31][:, 1].max() == pytest.approx(1.0)  # held after release (frame 28)
    assert 0.0 < weights[37][:, 1].max() < 1.0  # fading into the surround colour
    assert weights[44][:, 1].max() == 0.0 and weights[44][:, 2].max() > 0.0  # returning
    assert weights[48][:, 0].min() == pytest.approx(1.0)  # base again by the end


def test_check_passes_the_demo_and_its_material_output(tmp_path: Path, capsys):
    """``skintouch check`` on the demo shot, and on the result composed with ``--material``:
    no errors. The MaterialX nodes usd-core cannot look up are listed as warnings."""
    from skintouch import cli

    shot, _ = _load("build_hand_press").build(tmp_path)
    assert cli.main(["check", str(shot)]) == 0
    root = tmp_path / "touched.usda"
    assert (
        cli.main(
            [
                "simulate",
                str(shot),
                "-o",
                str(tmp_path / "t.usdc"),
                "--root",
                str(root),
                "--material",
            ]
        )
        == 0
    )
    capsys.readouterr()
    assert cli.main(["check", str(root)]) == 0
    out = capsys.readouterr().out
    assert "no errors" in out and "ND_standard_surface" in out and "warning:" in out


@pytest.mark.parametrize("ball_elasticity", [1.0, 0.25])
def test_the_fingertip_and_the_soft_ball_share_the_press(tmp_path: Path, ball_elasticity: float):
    """The two-body example (``make demo-bodies``): the pad (K = 1 there) and the ball overlap
    by 6 mm; each dents by its share K_i / (K_i + K_j), and they meet where the shares do."""
    shot, rows = _load("build_soft_ball_press").build(tmp_path, ball_elasticity)
    assert max(r["max_depth_mm"] for r in rows) == pytest.approx(6.0, abs=0.01)
    root = tmp_path / "touched.usda"
    summary = skintouch.simulate(shot, tmp_path / "touch.usdc", root=root)
    assert summary.bodies == ("/Hand/Geom", "/Ball") and summary.colliders == ()
    moved = {m.path: m.max_displacement for m in summary.meshes}
    skin_share = 1.0 / (1.0 + ball_elasticity)
    # The ball's mesh is a 24-ring sphere: its faces sit up to 0.13 mm inside the analytic one.
    assert moved["/Hand/Geom"] == pytest.approx(0.006 * skin_share, abs=0.0007)
    assert moved["/Ball"] == pytest.approx(0.006 * (1.0 - skin_share), abs=0.0007)
    assert moved["/Hand/Geom"] / moved["/Ball"] == pytest.approx(1.0 / ball_elasticity, rel=0.25)
    # Both recover: by the last frame nothing is dented.
    result = Usd.Stage.Open(str(root))
    hand = Shot(shot).elastic_meshes[0]
    after = world_points(result, "/Hand/Geom", 48)
    assert np.abs(after - hand.points_world(48)).max() < 1e-6


def test_the_deep_press_example_keeps_each_side_on_its_side(tmp_path: Path):
    """``build_deep_press.py``: a ball sinks 16 mm into a 14 mm pad. Each side gives at most
    half the thickness, and the run reports the frames it could not resolve."""
    shot = _load("build_deep_press").build(tmp_path)
    root = tmp_path / "touched.usda"
    summary = skintouch.simulate(shot, tmp_path / "touch.usdc", root=root)
    pad = summary.meshes[0]
    assert pad.frames_thickness_capped and pad.frames_with_residual
    assert pad.max_displacement <= 0.5 * 0.014  # never more than half the 14 mm
    stages = [Usd.Stage.Open(str(p)) for p in (shot, root)]
    meshes = [UsdGeom.Mesh(s.GetPrimAtPath("/World/Pad")) for s in stages]
    scale = np.asarray(meshes[0].ComputeLocalToWorldTransform(1.0))[:3, :3]
    for frame in (17.0, 22.0):
        before, after = (np.asarray(m.GetPointsAttr().Get(frame), float) @ scale for m in meshes)
        # Skin above the middle stays above it and skin below stays below (to 1% of the
        # 14 mm), and the top never comes down past the bottom point under it.
        top = before[:, 1] > 0
        assert after[top, 1].min() >= -0.00014 and after[~top, 1].max() <= 0.00014, frame
        below = {
            (round(p[0] * 1e7), round(p[2] * 1e7)): k for k, p in enumerate(before) if p[1] < 0
        }
        pairs = [
            (k, below[key])
            for k, p in enumerate(before)
            if p[1] > 0 and (key := (round(p[0] * 1e7), round(p[2] * 1e7))) in below
        ]
        assert len(pairs) > 400
        assert min(after[a, 1] - after[b, 1] for a, b in pairs) > 0.0, frame
        # No dent folds over itself: every face keeps its orientation.
        counts = np.asarray(meshes[0].GetFaceVertexCountsAttr().Get())
        indices = np.asarray(meshes[0].GetFaceVertexIndicesAttr().Get())
        starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
        a, b, c = (indices[starts + k] for k in (0, 1, 2))  # a corner triangle of each face
        normal_before = np.cross(before[b] - before[a], before[c] - before[a])
        normal_after = np.cross(after[b] - after[a], after[c] - after[a])
        assert ((normal_before * normal_after).sum(axis=1) > 0).all(), frame
    # The section the docs picture shows: segments of the input and of the result.
    section = _load("render_section")
    sys.path.insert(0, str(EXAMPLES))
    from usd_eval import StageEvaluator

    for stage in stages:
        cut = section.mesh_section(
            StageEvaluator(stage), stage.GetPrimAtPath("/World/Pad"), 22.0, 0.0
        )
        assert len(cut) > 100 and np.abs(cut[..., 0]).max() <= 0.0201


def test_the_string_example_wraps_the_fingertip_under_a_string_no_vertex_touches(tmp_path: Path):
    """``build_string_press.py``: a 1 mm string 3 mm into the fingertip, between vertices."""
    example = _load("build_string_press")
    shot, rows = example.build(tmp_path)
    assert max(r["vertex_mm"] for r in rows) < 0.0, "no input vertex is ever inside the string"
    root = tmp_path / "touched.usda"
    summary = skintouch.simulate(shot, tmp_path / "touch.usdc", root=root)
    (hand,) = summary.meshes
    assert hand.frames_in_contact >= 14 and hand.frames_colored > 0
    assert 0.003 <= hand.max_depth < 0.0036
    assert hand.max_residual_penetration <= 1e-5
    stages = [Usd.Stage.Open(str(p)) for p in (shot, root)]
    string = UsdGeom.Capsule(stages[0].GetPrimAtPath("/String"))

    for frame in (17.0, 20.0, 26.0):
        m = np.asarray(string.ComputeLocalToWorldTransform(frame))
        across = m[2, :3] / np.linalg.norm(m[2, :3])
        before, after = (world_points(s, "/Hand/Geom", frame) for s in stages)
        moved = np.linalg.norm(after - before, axis=1)
        # The skin goes down under the string, 3 mm deep, and no vertex is left inside it.
        assert moved.max() > 0.0028, frame
        assert example.string_depth(after, m[3, :3], across).max() <= 1e-5, frame
    before, after = (world_points(s, "/Hand/Geom", 48.0) for s in stages)
    assert np.abs(after - before).max() < 1e-6, "recovered"


@pytest.mark.parametrize(
    "example",
    ["build_fingertip_press", "build_soft_ball_press", "build_deep_press", "build_string_press"],
)
def test_every_example_scene_passes_check(tmp_path: Path, capsys, example: str):
    """The other example scenes are clean input too (``skintouch check``: no errors)."""
    from skintouch import cli

    built = _load(example).build(tmp_path)
    shot = built[0] if isinstance(built, tuple) else built
    assert cli.main(["check", str(shot)]) == 0
    assert "no errors, 0 warning(s)" in capsys.readouterr().out


@pytest.mark.xfail(
    strict=True,
    reason="issue 21: with the hand's two shells welded (issue 20), the region spreads across "
    "the palm's border and one vertex there depends on the substep count (4 substeps a frame: "
    "8.6 % of the dent from 16; 32: 0.5 %); draft and balanced take 1-3. Presets become "
    "tolerances with a model that converges in issue 21.",
)
def test_draft_keeps_the_hands_worst_vertex_within_5_percent_of_reference(demo, tmp_path: Path):
    """The issue's bound for ``draft`` (its worst vertex under about 5 % of the largest dent of
    ``reference``) on the bundled hand. The solve's tolerance sets it there: ``draft`` to 1e-2
    left the worst vertex 7.5 % off, to 1e-3 0.19 % (docs/benchmarks.md, "A tighter draft")."""
    shot_path, _, summary = demo
    shot = Shot(shot_path)
    mesh = shot.elastic_meshes[0]
    times = [float(t) for t in range(int(summary.frames[0]), int(summary.frames[1]) + 1)]
    world = {}
    for quality in ("draft", "reference"):
        out = tmp_path / f"{quality}.usdc"
        skintouch.simulate(shot_path, out, quality=quality, provenance=False)
        stage = composed(out, shot_path)
        world[quality] = np.stack([world_points(stage, mesh.path, t) for t in times])
    rest = np.stack([mesh.points_world(Usd.TimeCode(t)) for t in times])
    dent = np.linalg.norm(world["reference"] - rest, axis=-1).max()
    assert 0.004 < dent < 0.006  # the scene presses 5 mm
    worst = np.linalg.norm(world["draft"] - world["reference"], axis=-1).max()
    assert worst < 0.05 * dent, f"draft's worst vertex is {100 * worst / dent:.2f} % of the dent"


# --- Cesium Man: a real third-party character (examples/assets/cesium_man, CC-BY 4.0, Cesium) ---

CESIUM_MESH = "/CesiumMan/Geom/Z_UP/Armature/Skeleton_torso_joint_1_3/Cesium_Man_2"


def _usdskel_world(stage: Usd.Stage, time: float) -> np.ndarray:
    """Cesium Man's points at ``time`` as usd-core's UsdSkel skins them, in world space."""
    return usdskel_world_points(stage, CESIUM_MESH, time)


@pytest.fixture(scope="module", params=["chest", "belly"])
def cesium(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory):
    """``build_cesium_press.py`` (``make demo-cesium``: the chest) and its ``--aim-height``
    press on the lower belly, across the seam round his waist, each simulated; the input
    posed by UsdSkel and the composed result (input + layer) read back at every frame."""
    example = _load("build_cesium_press")
    out = tmp_path_factory.mktemp(f"cesium_{request.param}")
    height = {"chest": example.CHEST_HEIGHT, "belly": example.BELLY_HEIGHT}[request.param]
    shot, rows = example.build(out, aim_height=height)
    root = out / "cesium_press_touched.usda"
    summary = skintouch.simulate(shot, out / "cesium_press_touch.usdc", root=root)
    stages = [Usd.Stage.Open(str(p)) for p in (shot, root)]
    frames = np.arange(1.0, 49.0)
    before = np.stack([_usdskel_world(stages[0], t) for t in frames])
    after = np.stack([world_points(stages[1], CESIUM_MESH, t) for t in frames])
    ball = UsdGeom.Sphere(stages[0].GetPrimAtPath("/Prop"))
    centres = np.stack([np.asarray(ball.ComputeLocalToWorldTransform(t))[3, :3] for t in frames])
    return SimpleNamespace(
        example=example,
        part=request.param,
        shot=stages[0],
        rows=rows,
        summary=summary,
        frames=frames,
        before=before,
        after=after,
        centres=centres,
        radius=ball.GetRadiusAttr().Get(),
    )


def test_cesium_shot_restates_the_assets_stage_metadata(cesium):
    """Stage metadata is read from the root layer only: the shot says metres, Y up, 24 fps."""
    layer = cesium.shot.GetRootLayer()
    assert layer.pseudoRoot.GetInfo("metersPerUnit") == 1.0
    assert layer.pseudoRoot.GetInfo("upAxis") == "Y"
    assert layer.timeCodesPerSecond == 24.0
    assert (layer.startTimeCode, layer.endTimeCode) == (1.0, 48.0)
    assert cesium.summary.touched_meshes == (CESIUM_MESH,)
    assert cesium.summary.meshes[0].welded_points == 935
    # The scene keeps the ball on the torso: no limb vertex is ever inside it.
    assert all(r["only_allowed"] for r in cesium.rows)
    assert max(r["max_depth_mm"] for r in cesium.rows) == pytest.approx(30.0, abs=1e-3)


def _cesium_triangles(stage: Usd.Stage) -> np.ndarray:
    """The mesh's faces (all triangles), (T, 3) point indices."""
    mesh = UsdGeom.Mesh(stage.GetPrimAtPath(CESIUM_MESH))
    assert set(np.asarray(mesh.GetFaceVertexCountsAttr().Get()).tolist()) == {3}
    return np.asarray(mesh.GetFaceVertexIndicesAttr().Get(), np.int64).reshape(-1, 3)


def test_cesium_torso_is_dented_by_the_press_and_recovers(cesium):
    """At full press (frames 16-28) the input's deepest vertex is 30 mm inside the ball. In
    the result the skin makes room: that vertex is pushed 30-35 mm (out along the ball's
    approach, which is not quite its radius) onto the ball's surface, as is every vertex the
    press moved, and no vertex is left inside the ball at any frame. It recovers by frame 48."""
    r = cesium.radius
    for k, t in enumerate(cesium.frames):
        before, after, centre = cesium.before[k], cesium.after[k], cesium.centres[k]
        assert np.linalg.norm(after - centre, axis=1).min() >= r - 2e-5, t
        if not 16 <= t <= 28:
            continue
        distance = np.linalg.norm(before - centre, axis=1)
        deepest = distance.argmin()
        assert r - distance[deepest] == pytest.approx(0.030, abs=1e-5)
        assert 0.030 <= np.linalg.norm(after[deepest] - before[deepest]) <= 0.035, t
        pressed = np.linalg.norm(after - before, axis=1) > 0.01
        assert pressed.sum() >= 2
        assert np.abs(np.linalg.norm(after[pressed] - centre, axis=1) - r).max() < 1e-4, t
    assert np.abs(cesium.after[-1] - cesium.before[-1]).max() < 1e-6, "recovered by frame 48"


def test_cesium_seam_copies_stay_together(cesium):
    """Points that coincide in the input (his UV seams) coincide in the result at every frame;
    on the belly the dent takes in the seam round his waist (three copies of one point)."""
    authored = np.asarray(
        UsdGeom.Mesh(cesium.shot.GetPrimAtPath(CESIUM_MESH)).GetPointsAttr().Get()
    )
    _, group, count = np.unique(authored, axis=0, return_inverse=True, return_counts=True)
    group = group.reshape(-1)
    copies = count[group] > 1
    assert copies.sum() == 1589
    first = np.zeros(group.max() + 1, dtype=np.int64)
    first[group[::-1]] = np.arange(len(group))[::-1]
    gap = np.linalg.norm(cesium.after - cesium.after[:, first[group]], axis=-1)
    assert gap.max() <= 1e-6, f"copies {gap.max():.3g} m apart"
    moved = np.linalg.norm(cesium.after - cesium.before, axis=-1).max(axis=0)
    if cesium.part == "belly":
        assert (copies & (moved > 0.02)).sum() >= 3, "the dent takes in the waist's seam"


def test_cesium_far_from_the_ball_equals_usdskels_skinning(cesium):
    """Every vertex farther than the region radius (6 cm, along the surface, so also in
    space) from every contact at every frame is where usd-core's UsdSkel puts it, at every
    frame of the walk. Contacts are the vertices inside the ball and, since his faces are
    longer than half the ball's width, both ends of every edge that crosses it."""
    tris = _cesium_triangles(cesium.shot)
    edges = np.unique(
        np.sort(np.concatenate([tris[:, [0, 1]], tris[:, [1, 2]], tris[:, [2, 0]]]), axis=1), axis=0
    )
    near = np.zeros(len(cesium.before[0]), dtype=bool)
    for before, centre in zip(cesium.before, cesium.centres, strict=True):
        a, b = before[edges[:, 0]], before[edges[:, 1]]
        along = np.clip(((centre - a) * (b - a)).sum(1) / ((b - a) ** 2).sum(1), 0.0, 1.0)
        crossing = np.linalg.norm(a + along[:, None] * (b - a) - centre, axis=1) < cesium.radius
        contacts = np.union1d(
            np.flatnonzero(np.linalg.norm(before - centre, axis=1) < cesium.radius),
            edges[crossing].ravel(),
        )
        if len(contacts):
            reach = np.linalg.norm(before[:, None] - before[contacts][None], axis=-1).min(1)
            near |= reach <= cesium.example.REGION_RADIUS + 0.001
    far = ~near
    assert far.sum() > 3000
    np.testing.assert_allclose(cesium.after[:, far], cesium.before[:, far], rtol=0, atol=1e-6)
    assert np.linalg.norm(cesium.after - cesium.before, axis=-1)[:, near].max() > 0.03
