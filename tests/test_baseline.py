"""The override layer of a small scene, diffed against a golden baseline with a float tolerance.

Regenerate after an intended change with ``SKINTOUCH_UPDATE_BASELINES=1 make test-python`` and
review the diff of ``tests/baselines/`` like code.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path

from pxr import Gf, Sdf, UsdGeom, UsdPhysics

import skintouch
from conftest import StageBuilder
from layerdiff import diff_layers

BASELINES = Path(__file__).parent / "baselines"


def small_scene(builder: StageBuilder) -> Path:
    """A skinned 2-joint grid pressed by a cube on its bending tip, frames 1-8 (the standard
    rig of conftest, finer), so the baseline covers un-skinning, points, extent and normals."""
    stage = builder.new_stage("small.usda", start=1, end=8)
    rig = builder.skinned_grid(stage)
    rig.mesh.GetPrim().GetAttribute("skintouch:regionRadius").Set(0.5)
    rig.mesh.GetPrim().GetAttribute("skintouch:recoveryTime").Set(0.1)
    cube = UsdGeom.Cube.Define(stage, "/Press")
    cube.CreateSizeAttr(0.4)
    UsdPhysics.CollisionAPI.Apply(cube.GetPrim())
    op = cube.AddTranslateOp()
    # The skinned grid lies in z = 0.35 (skeleton 0.25 + geomBind 0.1), x from 0.5 to 2.5.
    for t, z in {1: 1.0, 3: 0.35 + 0.2 - 0.05, 5: 0.35 + 0.2 - 0.08, 7: 1.0}.items():
        op.Set(Gf.Vec3d(0.9, 0.0, z), t)
    stage.SetDefaultPrim(rig.root.GetPrim())
    return builder.save(stage)


def test_small_scene_matches_its_baseline(builder: StageBuilder, tmp_path: Path):
    shot = small_scene(builder)
    out = tmp_path / "small_touch.usda"
    summary = skintouch.simulate(shot, out, provenance=False)
    assert summary.touched_meshes == ("/Rig/Skin",)
    baseline = BASELINES / "small_touch.usda"
    if os.environ.get("SKINTOUCH_UPDATE_BASELINES"):
        shutil.copyfile(out, baseline)
    problems = diff_layers(Sdf.Layer.FindOrOpen(str(out)), Sdf.Layer.FindOrOpen(str(baseline)))
    assert problems == [], "\n".join(problems[:20])


def test_the_diff_sees_a_moved_point(builder: StageBuilder, tmp_path: Path):
    shot = small_scene(builder)
    out = tmp_path / "small_touch.usda"
    skintouch.simulate(shot, out, provenance=False)
    layer = Sdf.Layer.FindOrOpen(str(out))
    changed = Sdf.Layer.CreateAnonymous(".usda")
    changed.TransferContent(layer)
    path = Sdf.Path("/Rig/Skin.points")
    t = changed.ListTimeSamplesForPath(path)[3]
    points = list(changed.QueryTimeSample(path, t))
    points[0] = points[0] + Gf.Vec3f(0, 0, 1e-3)
    changed.SetTimeSample(path, t, points)
    assert any("values differ" in p for p in diff_layers(changed, layer))
