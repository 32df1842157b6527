"""The engine steps on a worker thread while ``simulate`` reads and writes USD (pipeline.py):
the same layer as a plain loop, errors from either side, and the scene read between steps."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from pxr import Gf, Sdf, Usd, UsdGeom, Vt

import skintouch
from conftest import StageBuilder
from skintouch.errors import GeometryError
from skintouch.pipeline import EnginePipeline, frame_inputs
from skintouch.simulate import build_scene, step_frame
from skintouch.stage import Shot
from test_simulate import composed, press_scene, world_points

PLATE = "/World/Plate"


def _unreadable_normals_at(shot: Path, times: tuple[float, ...]) -> None:
    """Give the plate vertex normals, all +Z, but only three of them at ``times``: they cannot
    be read per point there, so the layer gets normals computed from the dented points."""
    layer = Sdf.Layer.FindOrOpen(str(shot))
    stage = Usd.Stage.Open(layer)
    stage_mesh = UsdGeom.Mesh.Get(stage, PLATE)
    n = len(stage_mesh.GetPointsAttr().Get())
    attr = stage_mesh.CreateNormalsAttr()
    stage_mesh.SetNormalsInterpolation(UsdGeom.Tokens.vertex)
    for t in range(1, 21):
        count = 3 if t in times else n
        attr.Set(Vt.Vec3fArray([Gf.Vec3f(0, 0, 1)] * count), float(t))
    layer.Save()


def test_the_layer_is_what_a_plain_loop_over_the_engine_gives(
    builder: StageBuilder, tmp_path: Path
) -> None:
    shot = press_scene(builder)
    fallback = (4.0, 6.0, 7.0)  # in the press: the scene is read while the next step is due
    _unreadable_normals_at(shot, fallback)
    out = tmp_path / "touch.usdc"
    summary = skintouch.simulate(shot, out, provenance=False)
    assert summary.touched_meshes == ("/World/Plate",)

    stage = composed(out, shot)
    replay = Shot(shot)
    scene = build_scene(replay)
    plate = [m.path for m in replay.elastic_meshes].index(Sdf.Path(PLATE))
    dt = 1.0 / replay.time_codes_per_second
    mesh = UsdGeom.Mesh(stage.GetPrimAtPath(PLATE))
    dented = 0
    for t in range(1, 21):
        step = step_frame(scene, replay, float(t), dt)[plate]
        np.testing.assert_allclose(world_points(stage, PLATE, t), step.points_world, atol=2e-6)
        dented += step.moved
        if float(t) in fallback:
            # The plate is only translated: its local normals are the world ones (up to the
            # layer's round trip to local space).
            written = np.asarray(mesh.GetNormalsAttr().Get(float(t)), dtype=np.float32)
            expected = scene.vertex_normals(plate, step.points_world)
            np.testing.assert_allclose(written, expected, atol=1e-6)
            assert step.moved and np.abs(expected[:, 2] - 1.0).max() > 1e-3, "a dent's normals"
    assert dented >= 5


def test_an_engine_error_reaches_the_caller(builder: StageBuilder) -> None:
    shot = Shot(press_scene(builder))
    other = builder.new_stage("other.usda")
    builder.grid_mesh(other, "/World/Plate", cols=3, rows=3)
    scene = build_scene(Shot(builder.save(other)))  # one mesh; the shot has two
    seen = []
    with pytest.raises(skintouch.SkinTouchError, match="2 point arrays for 1 meshes"):
        with EnginePipeline(scene, shot, 1.0 / 24.0) as pipeline:
            for t, _, _ in pipeline.frames([1.0, 2.0, 3.0]):
                seen.append(t)
    assert seen == []


def test_a_read_error_with_a_step_in_flight_waits_for_it(builder: StageBuilder) -> None:
    path = press_scene(builder)
    clean = Shot(press_scene(builder, name="clean.usda"))
    layer = Sdf.Layer.FindOrOpen(str(path))
    stage = Usd.Stage.Open(layer)
    points = UsdGeom.Mesh.Get(stage, PLATE).GetPointsAttr()
    good = np.asarray(points.Get(), dtype=np.float32)
    bad = good.copy()
    bad[7, 0] = np.inf
    for t in range(1, 21):
        points.Set(Vt.Vec3fArray.FromNumpy(bad if t == 3 else good), float(t))
    layer.Save()
    shot = Shot(path)
    scene = build_scene(shot)
    seen = []
    with pytest.raises(GeometryError, match=r"points\[7\].*inf.*at time 3"):
        with EnginePipeline(scene, shot, 1.0 / 24.0) as pipeline:
            for t, _, _ in pipeline.frames([float(t) for t in range(1, 6)]):
                seen.append(t)
    # Frame 2 was being stepped when frame 3 could not be read: it finished, unseen, and the
    # scene goes on from it as a scene stepped through frames 1 and 2 does.
    assert seen == [1.0]
    plate = [m.path for m in shot.elastic_meshes].index(Sdf.Path(PLATE))
    fresh = build_scene(clean)
    for t in (1.0, 2.0):
        step_frame(fresh, clean, t, 1 / 24)
    after = step_frame(scene, clean, 3.0, 1 / 24)[plate]
    expected = step_frame(fresh, clean, 3.0, 1 / 24)[plate]
    assert after.moved
    np.testing.assert_array_equal(after.points_world, expected.points_world)


def test_steps_started_ahead_run_in_order_and_give_what_steps_give(builder: StageBuilder) -> None:
    shot = Shot(press_scene(builder))
    dt = 1.0 / shot.time_codes_per_second
    plate = [m.path for m in shot.elastic_meshes].index(Sdf.Path(PLATE))
    plain = build_scene(shot)
    expected = [step_frame(plain, shot, float(t), dt)[plate].points_world for t in range(1, 11)]

    scene = build_scene(shot)
    # Frames 1-6 started before any is waited for, frame 7 stepped on this thread (after
    # them), frames 8-10 started again: the same results as one step after another.
    pending = [scene.step_async(dt, *frame_inputs(shot, float(t))) for t in range(1, 7)]
    seventh = step_frame(scene, shot, 7.0, dt)
    pending += [scene.step_async(dt, *frame_inputs(shot, float(t))) for t in range(8, 11)]
    got = [p.wait()[plate].points_world for p in pending]
    got.insert(6, seventh[plate].points_world)
    assert sum(not np.array_equal(e, expected[0]) for e in expected) >= 5, "the plate dents"
    for t, (g, e) in enumerate(zip(got, expected, strict=True), start=1):
        np.testing.assert_array_equal(g, e, err_msg=f"frame {t}")
    with pytest.raises(RuntimeError, match="already taken"):
        pending[0].wait()
