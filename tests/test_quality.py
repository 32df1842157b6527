"""Quality presets and determinism: the speed-for-accuracy knob, and the same bits every run."""

from __future__ import annotations

import inspect
import itertools
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from pxr import Gf, Sdf, UsdGeom

import skintouch
from conftest import StageBuilder
from skintouch import _engine
from skintouch.cli import EXIT_OK, main
from skintouch.quality import markdown_table
from skintouch.simulate import QUALITIES, build_scene, resolve_quality, step_frame
from skintouch.stage import Shot
from test_simulate import composed


def big_plate(
    builder: StageBuilder, name: str = "big.usda", cells: int = 80, region: float = 0.25
) -> Path:
    """An 81 x 81 plate (6,561 points) pressed by two balls, one of them sliding."""
    stage = builder.new_stage(name, start=1, end=8)
    plate = builder.grid_mesh(stage, "/Plate", cols=cells, rows=cells, length=1.0, width=1.0)
    plate.AddTranslateOp().Set(Gf.Vec3d(-0.5, 0.0, 0.0))
    plate.GetPrim().GetAttribute("skintouch:regionRadius").Set(region)
    builder.collider(stage, "/A", "sphere", translations={1: (-0.2, 0, 0.5), 4: (-0.2, 0, 0.16)})
    builder.collider(
        stage, "/B", "sphere", translations={1: (0.2, -0.1, 0.17), 8: (0.2, 0.2, 0.17)}
    )
    return builder.save(stage)


def test_the_engine_scenes_defaults_are_the_balanced_preset():
    """``_engine.Scene()`` with no settings is ``balanced``, read from the engine's presets (the
    binding writes no value of its own), and a setting given overrides only itself."""
    balanced = QUALITIES["balanced"]
    as_tuple = (
        balanced.iterations,
        balanced.tolerance,
        balanced.substeps,
        balanced.substep_length_fraction,
        balanced.subdivision_levels,
    )
    assert _engine.Scene().settings == as_tuple
    assert _engine.Scene(iterations=3).settings == (3, *as_tuple[1:])
    assert all(p.default is None for p in inspect.signature(_engine.Scene).parameters.values())


def test_the_docs_list_the_engines_presets():
    """``docs/benchmarks.md`` shows the presets as the engine has them (the table is rendered
    from ``_engine.quality_presets()``; paste ``skintouch.quality.markdown_table()`` there when
    a preset changes)."""
    page = (Path(__file__).parents[1] / "docs" / "benchmarks.md").read_text()
    assert markdown_table() in page


def points(out: Path, shot: Path, t: float) -> np.ndarray:
    stage = composed(out, shot)  # held: a prim does not keep its stage alive
    return np.asarray(UsdGeom.Mesh(stage.GetPrimAtPath("/Plate")).GetPointsAttr().Get(t))


def test_presets_and_overrides_resolve():
    draft, balanced, reference = (resolve_quality(q) for q in ("draft", "balanced", "reference"))
    # Each step up solves tighter, with substeps as short or shorter.
    assert draft.tolerance > balanced.tolerance > reference.tolerance
    assert draft.iterations <= balanced.iterations < reference.iterations
    assert draft.substep_length_fraction > balanced.substep_length_fraction
    assert balanced.substep_length_fraction >= reference.substep_length_fraction
    assert reference.substeps > 1
    assert resolve_quality("draft", iterations=3, substeps=2).iterations == 3
    assert resolve_quality("draft", iterations=3, substeps=2).substeps == 2
    with pytest.raises(ValueError, match="quality is 'best'"):
        resolve_quality("best")
    with pytest.raises(ValueError, match="at least 1"):
        resolve_quality(substeps=0)


def test_more_solver_work_is_closer_to_the_converged_solve(builder: StageBuilder, tmp_path):
    """At one substep a frame, the reference solver is the ground truth of the spring solve;
    balanced must be much closer to it than draft (RMS over every vertex and frame)."""
    shot = big_plate(builder)
    results = {}
    for quality in QUALITIES:
        out = tmp_path / f"{quality}.usdc"
        summary = skintouch.simulate(
            shot, out, quality=quality, substeps=1, substep_length_fraction=0.0
        )
        assert summary.max_residual_penetration <= 1e-4
        results[quality] = np.stack([points(out, shot, t) for t in range(1, 9)])
    rest = points(tmp_path / "reference.usdc", shot, 1)
    dent = np.abs(results["reference"] - rest).max()
    assert dent > 0.03
    rms = {
        q: np.sqrt(((results[q] - results["reference"]) ** 2).mean()) / dent
        for q in ("draft", "balanced")
    }
    assert rms["balanced"] < rms["draft"] and rms["balanced"] < 1e-3, rms


#: The least work at which the engine's parallel loops are split across two threads
#: (tests/common/mod.rs, ``par``, says where each lives in src/): a mesh's points from 16,385
#: (the frame's scan runs in chunks of 16,384), a substep's candidates and a frame's displaced
#: vertices from 512 (twice PAR_MIN_SPARSE), a spring system's members from 8,192 (twice
#: DOT_CHUNK, the conjugate gradients' chunks).
SPLIT_POINTS, SPLIT_SPARSE, SPLIT_MEMBERS = 16_385, 512, 8_192


def test_the_output_is_bit_identical_with_one_and_two_threads(builder: StageBuilder, tmp_path):
    """On a plate big enough that every parallel loop of the engine splits: 129 x 129 points,
    region 0.45 (the counts are checked on a replay of the shot in this process). A few
    sweeps and no added substeps keep it quick: the point is the bits, not the accuracy."""
    shot = big_plate(builder, "threads.usda", cells=128, region=0.45)
    settings = {"iterations": 8, "substep_length_fraction": 0.0}
    replay = Shot(shot)
    scene = build_scene(replay, resolve_quality(**settings))
    steps = [step_frame(scene, replay, float(t), 1 / 24)[0] for t in range(1, 9)]
    assert replay.elastic_meshes[0].num_points >= SPLIT_POINTS
    # The sliding ball presses from frame 1, the other one from frame 4: on the first frame
    # nothing recovers, so every displaced vertex is a soft region vertex, and those not in
    # contact are members of the spring system.
    first = steps[0]
    assert first.displaced_vertices.size - first.contact_vertex_count >= SPLIT_MEMBERS
    for t, step in enumerate(steps, start=1):
        assert step.candidate_count >= SPLIT_SPARSE, (t, step.candidate_count)
        assert step.displaced_vertices.size >= SPLIT_SPARSE, (t, step.displaced_vertices.size)
    layers = []
    for threads in ("1", "2", "2"):
        out = tmp_path / f"threads{threads}_{len(layers)}.usda"
        env = {**os.environ, "RAYON_NUM_THREADS": threads}
        code = (
            "import skintouch, sys;"
            f"skintouch.simulate({str(shot)!r}, {str(out)!r}, provenance=False, **{settings!r})"
        )
        subprocess.run([sys.executable, "-c", code], env=env, check=True, capture_output=True)
        layers.append(out.read_bytes())
    assert layers[0] == layers[1] == layers[2]


def fast_ball_shot(builder: StageBuilder, name: str = "fast.usda", through: float = 1.25) -> Path:
    """A plate (region radius 0.1) and a ball (r 0.2) straight through it between frames 2
    and 3, from ``through`` to ``through - 2`` in z: never touching it on a frame. From 1.25,
    it is also clear of the plate at a quarter, half and three quarters of the way, where a
    frame's contacts are sampled between substeps."""
    stage = builder.new_stage(name, start=1, end=4)
    plate = builder.grid_mesh(stage, "/Plate", cols=40, rows=40, length=1.0, width=1.0)
    plate.AddTranslateOp().Set(Gf.Vec3d(-0.5, 0.0, 0.0))
    plate.GetPrim().GetAttribute("skintouch:regionRadius").Set(0.1)
    start, end = (0, 0, through), (0, 0, through - 2.0)
    builder.collider(stage, "/Ball", "sphere", translations={1: start, 2: start, 3: end})
    return builder.save(stage)


def test_a_fast_collider_gets_substeps(builder: StageBuilder, tmp_path: Path):
    shot = fast_ball_shot(builder)
    missed = skintouch.simulate(shot, tmp_path / "missed.usdc", substep_length_fraction=0.0)
    assert missed.max_substeps == 1 and missed.touched_meshes == ()
    felt = skintouch.simulate(shot, tmp_path / "felt.usdc", quality="draft")
    assert felt.max_substeps == 100  # 2 units of motion, 0.2 x 0.1 a substep (draft)
    assert felt.touched_meshes == ("/Plate",) and felt.max_depth > 0.1
    # balanced's 1/32 x 0.1 would be 640 substeps: a frame gets 256 at most.
    assert skintouch.simulate(shot, tmp_path / "balanced.usdc").max_substeps == 256


def test_a_contact_between_substeps_is_held_and_reported(builder: StageBuilder, tmp_path: Path):
    """Without substeps, a ball through the plate half way between two frames is still felt
    there (a frame's contacts are sampled between its substeps): the plate is dented, the
    frame counts as in contact and no warning says it was never touched."""
    shot = fast_ball_shot(builder, "half_way.usda", through=1.0)
    summary = skintouch.simulate(shot, tmp_path / "touch.usdc", substep_length_fraction=0.0)
    assert summary.max_substeps == 1 and summary.touched_meshes == ("/Plate",)
    (plate,) = summary.meshes
    assert plate.frames_in_contact == 1 and plate.max_depth > 0.1, plate
    assert 0.1 < plate.max_displacement <= 0.2 + 1e-6, plate  # out of the ball, at most its radius
    assert not any("no collider touches" in w for w in summary.warnings), summary.warnings


def test_the_command_sets_how_finely_substeps_follow_a_fast_collider(
    builder: StageBuilder, tmp_path: Path, capsys
):
    """``--substep-length`` reaches the engine in place of balanced's 1/32 (which would be
    640 substeps here, more than a frame gets): 0.125, 160 substeps; 0, none added (the ball
    passes between two frames unfelt)."""
    shot = fast_ball_shot(builder)
    settings, printed = {}, {}
    for fraction in ("0.125", "0"):
        out = tmp_path / f"touch_{fraction}.usda"
        code = main(["simulate", str(shot), "-o", str(out), "--substep-length", fraction])
        assert code == EXIT_OK
        data = Sdf.Layer.FindOrOpen(str(out)).customLayerData["skintouch"]
        settings[fraction] = data["settings"]
        printed[fraction] = capsys.readouterr().out
    assert settings["0.125"]["substep_length_fraction"] == 0.125
    assert settings["0"]["substep_length_fraction"] == 0.0
    assert "up to 160 substeps a frame" in printed["0.125"]  # 2 units, 0.125 x 0.1 a substep
    assert "up to 1 substep a frame" in printed["0"]


def test_a_one_frame_tap_dents_that_frame_and_recovers_to_zero_over_recovery_time(
    builder: StageBuilder, tmp_path: Path
):
    stage = builder.new_stage("tap.usda", start=1, end=20)
    plate = builder.grid_mesh(stage, "/Plate", cols=40, rows=40, length=1.0, width=1.0)
    plate.AddTranslateOp().Set(Gf.Vec3d(-0.5, 0.0, 0.0))
    prim = plate.GetPrim()
    prim.GetAttribute("skintouch:regionRadius").Set(0.1)
    prim.GetAttribute("skintouch:recoveryTime").Set(0.25)  # 6 frames at 24 fps
    # In the plate (0.05 deep) at frame 5 only: clear of it at frames 4 and 6.
    up, down = (0.0, 0.0, 0.3), (0.0, 0.0, 0.15)
    builder.collider(stage, "/Ball", "sphere", translations={1: up, 4: up, 5: down, 6: up})
    shot = builder.save(stage)
    out = tmp_path / "tap.usdc"
    summary = skintouch.simulate(shot, out)
    rest = points(out, shot, 1)
    dent = [float(np.abs(points(out, shot, t) - rest).max()) for t in range(1, 21)]
    assert dent[:4] == [0.0] * 4, dent  # nothing before the tap
    assert dent[5 - 1] == pytest.approx(0.05, abs=1e-3), dent  # the whole press, on its frame
    # The tap ends part-way to frame 6 (substeps), so it is back 0.25 s after that, by
    # frame 11: smaller every frame until then, and exactly the input from there on (the
    # layer's last sample is the input's points, which USD then holds).
    recovering = dent[5 - 1 : 11 - 1]
    assert all(b < a for a, b in itertools.pairwise(recovering)), recovering
    assert recovering[-1] > 0.0 and dent[11 - 1 :] == [0.0] * 10, dent
    assert summary.max_substeps > 1 and summary.frames_in_contact >= 1
