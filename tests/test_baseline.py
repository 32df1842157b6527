"""The override layer of a small scene, diffed against a golden baseline with a float tolerance.

Regenerate after an intended change with ``SKINTOUCH_UPDATE_BASELINES=1 make test-python``: each
baseline that changed is rewritten and its test fails, naming it; review the diff of
``tests/baselines/`` like code, then run again without the variable.
"""

from __future__ import annotations

from pathlib import Path

import pytest
from pxr import Gf, Sdf, UsdGeom, UsdPhysics

import skintouch
from conftest import StageBuilder
from layerdiff import UPDATE_BASELINES, assert_matches_baseline, diff_layers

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
    assert_matches_baseline(out, BASELINES / "small_touch.usda")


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


def _plate_layer(path: Path, z: float) -> Path:
    """A layer with one time-sampled point array (its first point at height ``z``)."""
    layer = Sdf.Layer.CreateNew(str(path))
    prim = Sdf.CreatePrimInLayer(layer, "/Plate")
    prim.specifier = Sdf.SpecifierOver
    attr = Sdf.AttributeSpec(prim, "points", Sdf.ValueTypeNames.Point3fArray)
    layer.SetTimeSample(attr.path, 1.0, [Gf.Vec3f(0, 0, z), Gf.Vec3f(1, 0, 0)])
    layer.Save()
    return path


@pytest.mark.parametrize("update", [False, True], ids=["check", "update"])
def test_a_baseline_that_matches_passes_and_is_left_alone(tmp_path: Path, monkeypatch, update):
    actual = _plate_layer(tmp_path / "actual.usda", 1e-6)  # within the tolerance
    baseline = _plate_layer(tmp_path / "baseline.usda", 0.0)
    before = baseline.read_bytes()
    if update:
        monkeypatch.setenv(UPDATE_BASELINES, "1")
    else:
        monkeypatch.delenv(UPDATE_BASELINES, raising=False)

    assert_matches_baseline(actual, baseline)

    assert baseline.read_bytes() == before


def test_an_update_that_rewrites_a_baseline_fails_and_names_it(tmp_path: Path, monkeypatch):
    actual = _plate_layer(tmp_path / "actual.usda", 1e-3)
    baseline = _plate_layer(tmp_path / "baseline.usda", 0.0)
    monkeypatch.delenv(UPDATE_BASELINES, raising=False)
    with pytest.raises(AssertionError, match="values differ"):
        assert_matches_baseline(actual, baseline)

    monkeypatch.setenv(UPDATE_BASELINES, "1")
    with pytest.raises(pytest.fail.Exception) as failure:
        assert_matches_baseline(actual, baseline)

    message = str(failure.value)
    assert f"rewrote {baseline}" in message
    assert "review the diff and run again without SKINTOUCH_UPDATE_BASELINES" in message
    assert baseline.read_bytes() == actual.read_bytes()
    # Run again (with or without the variable): it matches now, and passes.
    assert_matches_baseline(actual, baseline)
    monkeypatch.delenv(UPDATE_BASELINES)
    assert_matches_baseline(actual, baseline)


def test_an_update_writes_a_missing_baseline_and_fails(tmp_path: Path, monkeypatch):
    actual = _plate_layer(tmp_path / "actual.usda", 0.0)
    baseline = tmp_path / "new.usda"
    monkeypatch.delenv(UPDATE_BASELINES, raising=False)
    with pytest.raises(AssertionError, match="no such baseline"):
        assert_matches_baseline(actual, baseline)

    monkeypatch.setenv(UPDATE_BASELINES, "1")
    with pytest.raises(pytest.fail.Exception, match=f"rewrote {baseline}"):
        assert_matches_baseline(actual, baseline)
    assert baseline.read_bytes() == actual.read_bytes()
