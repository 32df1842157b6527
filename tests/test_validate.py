"""``skintouch check`` answers one question: will ``simulate`` do the right thing? (issue 20)

Real stages, built in ``tmp_path`` or taken from ``tests/real``: what usd-core finds about what
skintouch does not read (a shader input typed token where Sdr says string, a sound whose file
is missing, an unauthored ``metersPerUnit`` when every length is authored) is listed as a
warning with its validator's name and does not change the exit code; what makes the result
wrong (a length that falls back to metres on a stage without ``metersPerUnit``, a skel
binding UsdSkel ignores on the elastic mesh, a sublayer that does not load, a malformed
``skintouch:region`` family) exits 3 and says how to fix it.
"""

from __future__ import annotations

import shutil
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from PIL import Image
from pxr import Gf, Sdf, Usd, UsdGeom, UsdMedia, UsdPhysics, UsdShade, UsdSkel

import skintouch
from conftest import StageBuilder
from skintouch import validate
from skintouch.cli import EXIT_INPUT, EXIT_OK
from skintouch.stage.discovery import METRE_LENGTHS
from test_errors import PLATE, Run, cli, snapshot, touch_shot

REAL = Path(__file__).resolve().parent / "real"
CESIUM_MESH = "/Shot/Geom/Z_UP/Armature/Skeleton_torso_joint_1_3/Cesium_Man_2"


def lines(run: Run, severity: str) -> list[str]:
    return [line for line in run.out.splitlines() if line.startswith(f"{severity}: ")]


# --- what skintouch does not read: warnings ---------------------------------------------------


def _token_typed_shader_input(stage: Usd.Stage) -> None:
    UsdShade.Material.Define(stage, "/World/Looks/Skin")
    reader = UsdShade.Shader.Define(stage, "/World/Looks/Skin/uvReader")
    reader.CreateIdAttr("UsdPrimvarReader_float2")
    reader.CreateInput("varname", Sdf.ValueTypeNames.Token).Set("st")


def _sound_with_a_missing_file(stage: Usd.Stage) -> None:
    sound = UsdMedia.SpatialAudio.Define(stage, "/World/Footsteps")
    sound.CreateFilePathAttr(Sdf.AssetPath("./audio/footsteps.wav"))


def _no_meters_per_unit_every_length_authored(stage: Usd.Stage) -> None:
    stage.GetRootLayer().pseudoRoot.ClearInfo(UsdGeom.Tokens.metersPerUnit)
    # touch_shot authors skintouch:regionRadius, the one length of a mesh without colour


def _reference_missing_on_a_prim_skintouch_does_not_read(stage: Usd.Stage) -> None:
    UsdGeom.Xform.Define(stage, "/World/Set").GetPrim().GetReferences().AddReference(
        "./set/lamp.usda"
    )


def _subset_family_skintouch_does_not_read(stage: Usd.Stage) -> None:
    plate = UsdGeom.Mesh(stage.GetPrimAtPath(PLATE))
    UsdGeom.Subset.CreateGeomSubset(
        plate, "half", "face", [0, 1, 2, 3], "materialBind", "partition"
    )


def _skel_binding_on_a_mesh_skintouch_does_not_read(stage: Usd.Stage) -> None:
    other = UsdGeom.Mesh.Define(stage, "/World/Prop")
    other.GetPrim().CreateAttribute("primvars:skel:jointIndices", Sdf.ValueTypeNames.IntArray)


def _sphere_collider_scaled_non_uniformly(stage: Usd.Stage) -> None:
    ball = UsdGeom.Xformable(stage.GetPrimAtPath("/World/Ball"))
    ball.AddScaleOp().Set(Gf.Vec3f(1.0, 1.0, 0.5))


WARNINGS = [
    pytest.param(
        _token_typed_shader_input,
        "usdShadeValidators:ShaderSdrCompliance",
        "Expected 'string'; got 'token'",
        id="shader-input-token-not-string",
    ),
    pytest.param(
        _sound_with_a_missing_file,
        "usdUtilsValidators:MissingReferenceValidator",
        "footsteps.wav",
        id="sound-file-missing",
    ),
    pytest.param(
        _no_meters_per_unit_every_length_authored,
        "usdGeomValidators:StageMetadataChecker",
        "metersPerUnit",
        id="no-metersPerUnit-lengths-authored",
    ),
    pytest.param(
        _reference_missing_on_a_prim_skintouch_does_not_read,
        "usdValidation:CompositionErrorTest",
        "it would miss a collider or an elastic mesh the missing layer holds",
        id="reference-missing-elsewhere",
    ),
    pytest.param(
        _subset_family_skintouch_does_not_read,
        "usdGeomValidators:SubsetFamilies",
        "'materialBind'",
        id="materialBind-family",
    ),
    pytest.param(
        _skel_binding_on_a_mesh_skintouch_does_not_read,
        "usdSkelValidators:SkelBindingApiAppliedValidator",
        "/World/Prop",
        id="skel-binding-elsewhere",
    ),
    pytest.param(
        _sphere_collider_scaled_non_uniformly,
        "usdPhysicsValidators:ColliderChecker",
        "Non-uniform scale",
        id="ellipsoid-collider",
    ),
]


@pytest.mark.parametrize(("mutation", "validator", "text"), WARNINGS)
def test_what_skintouch_does_not_read_is_a_warning(
    builder: StageBuilder,
    tmp_path: Path,
    capsys,
    mutation: Callable[[Usd.Stage], None],
    validator: str,
    text: str,
) -> None:
    """Each of these is an error to usd-core and none changes what simulate does: listed as a
    warning, with the validator's name, and check exits 0."""
    shot = touch_shot(builder, mutation)
    before = snapshot(tmp_path)
    problems = validate.check(shot)
    found = [p for p in problems if p.source == validator and text in str(p)]
    assert found, problems
    assert all(p.severity == "warning" for p in found), found

    run = cli(capsys, "check", shot)

    assert run.code == EXIT_OK, run
    assert lines(run, "error") == []
    assert any(line.endswith(f"[{validator}]") and text in line for line in lines(run, "warning"))
    assert run.out.strip().splitlines()[-1].startswith(f"{shot}: no errors, ")
    assert snapshot(tmp_path) == before


def test_without_meters_per_unit_simulate_is_what_it_is_with_metres(
    builder: StageBuilder, tmp_path: Path
) -> None:
    """The warning is honest: with every length authored, the unit changes nothing skintouch
    computes (the same shot with metersPerUnit = 1 gives the same layer samples)."""
    with_unit = touch_shot(builder)
    without = tmp_path / "no_unit.usda"
    layer = Sdf.Layer.FindOrOpen(str(with_unit))
    layer.pseudoRoot.ClearInfo(UsdGeom.Tokens.metersPerUnit)
    layer.Export(str(without))
    layer.Reload()  # leave shot.usda as it was on disk
    outputs = []
    for shot, name in ((with_unit, "a.usda"), (without, "b.usda")):
        skintouch.simulate(shot, tmp_path / name, provenance=False)
        outputs.append(Sdf.Layer.FindOrOpen(str(tmp_path / name)))
    points = Sdf.Path(PLATE).AppendProperty("points")
    times = outputs[0].ListTimeSamplesForPath(points)
    assert times and outputs[1].ListTimeSamplesForPath(points) == times
    for t in times:
        a, b = (np.asarray(o.QueryTimeSample(points, t)) for o in outputs)
        assert np.array_equal(a, b)


# --- what makes the result wrong: errors ------------------------------------------------------


def _no_meters_per_unit_region_radius_falls_back(stage: Usd.Stage) -> None:
    stage.GetRootLayer().pseudoRoot.ClearInfo(UsdGeom.Tokens.metersPerUnit)
    stage.GetPrimAtPath(PLATE).RemoveProperty("skintouch:regionRadius")


def _skel_binding_ignored_on_the_elastic_mesh(stage: Usd.Stage) -> None:
    stage.GetPrimAtPath(PLATE).CreateAttribute(
        "primvars:skel:jointIndices", Sdf.ValueTypeNames.IntArray
    )


def _sublayer_missing(stage: Usd.Stage) -> None:
    stage.GetRootLayer().subLayerPaths.append("./anim/plate_anim.usda")


def _reference_missing_on_the_elastic_mesh(stage: Usd.Stage) -> None:
    stage.GetPrimAtPath(PLATE).GetReferences().AddReference("./assets/plate.usda")


def _region_family_malformed(stage: Usd.Stage) -> None:
    plate = UsdGeom.Mesh(stage.GetPrimAtPath(PLATE))
    UsdGeom.Subset.CreateGeomSubset(
        plate, "left", "face", [0, 1, 2, 3], "skintouch:region", "partition"
    )


ERRORS = [
    pytest.param(
        _no_meters_per_unit_region_radius_falls_back,
        validate.LENGTHS_VALIDATOR,
        [PLATE, "skintouch:regionRadius", "metersPerUnit on the root layer", "shot.usda"],
        id="no-metersPerUnit-fallback",
    ),
    pytest.param(
        _skel_binding_ignored_on_the_elastic_mesh,
        "usdSkelValidators:SkelBindingApiAppliedValidator",
        [PLATE],
        id="skel-binding-on-the-skin",
    ),
    pytest.param(
        _sublayer_missing,
        "usdValidation:CompositionErrorTest",
        ["plate_anim.usda"],
        id="sublayer-missing",
    ),
    pytest.param(
        _reference_missing_on_the_elastic_mesh,
        "usdValidation:CompositionErrorTest",
        [PLATE, "plate.usda"],
        id="reference-missing-on-the-skin",
    ),
    pytest.param(
        _region_family_malformed,
        "usdGeomValidators:SubsetFamilies",
        [PLATE, "'skintouch:region'"],
        id="region-family",
    ),
]


@pytest.mark.parametrize(("mutation", "validator", "names"), ERRORS)
def test_what_makes_the_result_wrong_is_an_error(
    builder: StageBuilder,
    tmp_path: Path,
    capsys,
    mutation: Callable[[Usd.Stage], None],
    validator: str,
    names: list[str],
) -> None:
    shot = touch_shot(builder, mutation)
    before = snapshot(tmp_path)

    run = cli(capsys, "check", shot)

    assert run.code == EXIT_INPUT, run
    errors = [line for line in lines(run, "error") if line.endswith(f"[{validator}]")]
    assert len(errors) == 1, run.out
    for name in names:
        assert name in errors[0], (name, errors[0])
    assert snapshot(tmp_path) == before


def test_the_length_fallback_error_names_every_length_that_fell_back(
    builder: StageBuilder,
) -> None:
    """With colour, the contact and surround radii and the peak depth fall back too; each is
    named with what it became, and authoring them all (or metersPerUnit) clears the error."""

    def colour(stage: Usd.Stage) -> None:
        _no_meters_per_unit_region_radius_falls_back(stage)
        prim = stage.GetPrimAtPath(PLATE)
        prim.ApplyAPI(skintouch.schemas.COLOR_API)
        prim.CreateAttribute("skintouch:surroundRadius", Sdf.ValueTypeNames.Float).Set(0.3)

    stage = Usd.Stage.Open(str(touch_shot(builder, colour)))
    (problem,) = validate.validate_stage(stage, standard=False)
    assert (problem.prim, problem.source, problem.severity) == (
        PLATE,
        validate.LENGTHS_VALIDATOR,
        "error",
    )
    assert problem.message.startswith(
        "skintouch:regionRadius, skintouch:contactRadius, skintouch:peakDepth are not authored"
    )
    assert "skintouch:regionRadius 0.02 m = 2 stage units" in problem.message
    assert "skintouch:surroundRadius" not in problem.message
    for name in ("skintouch:regionRadius", "skintouch:contactRadius", "skintouch:peakDepth"):
        stage.GetPrimAtPath(PLATE).CreateAttribute(name, Sdf.ValueTypeNames.Float).Set(0.1)
    assert validate.validate_stage(stage, standard=False) == []
    stage.GetPrimAtPath(PLATE).RemoveProperty("skintouch:peakDepth")
    assert len(validate.validate_stage(stage, standard=False)) == 1
    UsdGeom.SetStageMetersPerUnit(stage, 0.01)  # centimetres, said so
    assert validate.validate_stage(stage, standard=False) == []


def test_simulate_warns_of_the_lengths_check_calls_errors(
    builder: StageBuilder, tmp_path: Path, capsys
) -> None:
    """What ``check`` calls a ``skintouch:LengthFallbacks`` error, ``simulate`` runs and says
    once, in the run's warnings and its summary: the mesh, the lengths that fell back and what
    they became, and how to fix it; the same words as check's (one source). With the lengths
    or metersPerUnit authored it says nothing of it."""

    def colour(stage: Usd.Stage) -> None:
        _no_meters_per_unit_region_radius_falls_back(stage)
        prim = stage.GetPrimAtPath(PLATE)
        prim.ApplyAPI(skintouch.schemas.COLOR_API)
        for texture in ("base", "contact", "surround"):
            Image.new("RGB", (8, 8), (200, 150, 120)).save(builder.folder / f"{texture}.png")
            prim.CreateAttribute(f"skintouch:{texture}Texture", Sdf.ValueTypeNames.Asset).Set(
                Sdf.AssetPath(f"./{texture}.png")
            )

    shot = touch_shot(builder, colour)
    (problem,) = validate.validate_stage(Usd.Stage.Open(str(shot)), standard=False)
    summary = skintouch.simulate(shot, tmp_path / "touch.usda", provenance=False)
    fallen = [w for w in summary.warnings if "metersPerUnit" in w]
    assert fallen == [f"{PLATE}: {problem.message}"]
    (warning,) = fallen
    assert warning.startswith(
        f"{PLATE}: skintouch:regionRadius, skintouch:contactRadius, skintouch:surroundRadius,"
        " skintouch:peakDepth are not authored"
    )
    assert "skintouch:regionRadius 0.02 m = 2 stage units" in warning
    assert "skintouch:surroundRadius 0.012 m = 1.2 stage units" in warning
    assert "Author metersPerUnit on the root layer" in warning
    assert warning in str(summary)
    assert cli(capsys, "simulate", shot, "-o", tmp_path / "cli.usda").code == EXIT_OK

    stage = Usd.Stage.Open(str(shot))
    names = [p.name for p in METRE_LENGTHS[skintouch.schemas.COLOR_API]]
    for name in ("skintouch:regionRadius", *names):
        stage.GetPrimAtPath(PLATE).CreateAttribute(name, Sdf.ValueTypeNames.Float).Set(0.1)
    stage.Save()
    summary = skintouch.simulate(shot, tmp_path / "authored.usda", provenance=False)
    assert not [w for w in summary.warnings if "metersPerUnit" in w]
    for name in names:
        stage.GetPrimAtPath(PLATE).RemoveProperty(name)
    UsdGeom.SetStageMetersPerUnit(stage, 0.01)  # centimetres, said so
    stage.Save()
    summary = skintouch.simulate(shot, tmp_path / "unit.usda", provenance=False)
    assert not [w for w in summary.warnings if "metersPerUnit" in w]


# --- a real asset ---------------------------------------------------------------------------


def cesium_shot(folder: Path, *, end: float = 48) -> Path:
    """A wrapper stage that references CesiumMan (tests/real/usdwg, CC-BY 4.0, Cesium) and
    applies SkinTouchElasticAPI to its mesh, as a TD would; frames 1 to ``end``."""
    shutil.copy(REAL / "usdwg" / "CesiumMan.usdz", folder / "CesiumMan.usdz")
    stage = Usd.Stage.CreateNew(str(folder / "cesium_shot.usda"))
    stage.SetStartTimeCode(1)
    stage.SetEndTimeCode(end)
    stage.SetTimeCodesPerSecond(24)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    shot = UsdGeom.Xform.Define(stage, "/Shot")
    shot.GetPrim().GetReferences().AddReference("./CesiumMan.usdz")
    stage.SetDefaultPrim(shot.GetPrim())
    stage.OverridePrim(CESIUM_MESH).ApplyAPI(skintouch.schemas.ELASTIC_API)
    stage.GetRootLayer().Save()
    return folder / "cesium_shot.usda"


def press_chest(shot: Path, t: float) -> np.ndarray:
    """Add a ball (r 4 cm) that comes in along -Z to 1 cm into the chest at frame ``t``;
    returns the chest point it presses (world space, at ``t``)."""
    points = skintouch.stage.Shot(shot).elastic_meshes[0].points_world(t)
    band = np.flatnonzero((points[:, 1] > 1.0) & (points[:, 1] < 1.2))
    chest = points[band[np.argmax(points[band, 2])]].astype(np.float64)
    stage = Usd.Stage.Open(str(shot))
    sphere = UsdGeom.Sphere.Define(stage, "/Ball")
    sphere.CreateRadiusAttr(0.04)
    UsdPhysics.CollisionAPI.Apply(sphere.GetPrim())
    op = sphere.AddTranslateOp()
    for frame, z in ((t - 2, 0.07), (t - 1, 0.05), (t, 0.03)):
        op.Set(Gf.Vec3d(*(chest + np.array([0.0, 0.0, z]))), frame)
    stage.GetRootLayer().Save()
    return chest


def test_check_passes_cesium_man_listing_its_shader_warning(tmp_path: Path, capsys) -> None:
    """CesiumMan (a real usdz from the USD working group's assets) types its primvar reader's
    ``varname`` token where Sdr says string: usd-core calls that an error, it is not read by
    skintouch, so it is a warning and check exits 0, over all 48 frames of the walk."""
    shot = cesium_shot(tmp_path)

    run = cli(capsys, "check", shot)

    assert run.code == EXIT_OK, run
    assert lines(run, "error") == []
    assert lines(run, "warning") == [
        "warning: /Shot/Materials/Cesium_Man_effect/uvReader_st: Incorrect type for"
        " /Shot/Materials/Cesium_Man_effect/uvReader_st.inputs:varname. Expected 'string';"
        " got 'token'. [usdShadeValidators:ShaderSdrCompliance]"
    ]


def test_simulate_does_the_right_thing_on_cesium_man(tmp_path: Path) -> None:
    """What check passed, simulate runs: the chest is dented under the ball, and the rest of
    the skinned body composes where UsdSkel poses it."""
    shot = cesium_shot(tmp_path, end=3)
    chest = press_chest(shot, 3)
    root = tmp_path / "root.usda"
    summary = skintouch.simulate(shot, tmp_path / "touch.usdc", root=root)
    assert summary.touched_meshes == (CESIUM_MESH,) and summary.max_depth > 0.005

    input_points = skintouch.stage.Shot(shot).elastic_meshes[0].points_world(3)
    composed = Usd.Stage.Open(str(root))
    mesh = UsdGeom.Mesh(composed.GetPrimAtPath(CESIUM_MESH))
    assert not UsdSkel.BindingAPI(mesh).GetSkeletonRel().GetTargets()  # un-skinned
    local = np.asarray(mesh.GetPointsAttr().Get(3), np.float64)
    m = np.asarray(mesh.ComputeLocalToWorldTransform(3))
    world = local @ m[:3, :3] + m[3, :3]
    moved = np.linalg.norm(world - input_points, axis=1)
    far = np.linalg.norm(input_points - chest, axis=1) > 0.2
    assert moved[far].max() < 1e-5
    assert moved[~far].max() > 0.005
