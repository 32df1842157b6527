"""The contact colour change on real stages: weights, timing, peaks, the baked preview."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from PIL import Image
from pxr import Sdf, Usd, UsdGeom, Vt

import skintouch
from conftest import StageBuilder, validation_errors
from layerdiff import assert_matches_baseline
from skintouch import validate
from skintouch.simulate import srgb_to_linear

BASE, CONTACT, SURROUND = (0.8, 0.6, 0.5), (0.96, 0.92, 0.72), (0.9, 0.3, 0.3)
HOLD, FADE, RETURN = 0.5, 1.0, 2.0  # seconds: whole frames at both 24 and 30 fps
N = 31  # plate points per side; spacing 1/30
CENTRE = (N // 2) * N + N // 2


def color_plate(
    builder: StageBuilder,
    name: str,
    presses: dict[str, dict[float, tuple[float, float, float]]],
    *,
    tcps: float = 24.0,
    end: float = 120,
    peak_depth: float = 0.03,
    cells: int = N - 1,
    times: tuple[float, float, float] = (HOLD, FADE, RETURN),
) -> Path:
    """A 1 x 1 plate (z = 0, centred) with SkinTouchColorAPI and solid-colour textures,
    pressed by spheres of radius 0.2 moving through the given translate keys."""
    stage = builder.new_stage(name, time_codes_per_second=tcps, start=1, end=end)
    plate = builder.grid_mesh(stage, "/Plate", cols=cells, rows=cells, length=1.0, width=1.0)
    plate.AddTranslateOp().Set((-0.5, 0.0, 0.0))
    prim = plate.GetPrim()
    prim.GetAttribute("skintouch:regionRadius").Set(0.1)
    assert prim.ApplyAPI("SkinTouchColorAPI")
    for texture, rgb in (("base", BASE), ("contact", CONTACT), ("surround", SURROUND)):
        path = builder.folder / f"{texture}.png"
        if not path.exists():
            Image.new("RGB", (8, 8), tuple(round(v * 255) for v in rgb)).save(path)
        prim.GetAttribute(f"skintouch:{texture}Texture").Set(Sdf.AssetPath(f"./{texture}.png"))
    for attribute, value in {
        "contactRadius": 0.05,
        "surroundRadius": 0.2,
        "peakDepth": peak_depth,
        "holdTime": times[0],
        "fadeTime": times[1],
        "returnTime": times[2],
    }.items():
        prim.GetAttribute(f"skintouch:{attribute}").Set(value)
    for path, keys in presses.items():
        builder.collider(stage, path, "sphere", translations=keys)
    return builder.save(stage)


def press(x: float, depth: float, start: float, hold_until: float, leave: float):
    """Translate keys of a radius-0.2 sphere: above at `start`, `depth` deep from start + 2 to
    `hold_until`, clear of the plate from `leave` on."""
    up = (x, 0.0, 0.6)
    down = (x, 0.0, 0.2 - depth)
    return {start: up, start + 2: down, hold_until: down, leave: up}


def blend_and_color(stage: Usd.Stage, t: float) -> tuple[np.ndarray, np.ndarray]:
    api = UsdGeom.PrimvarsAPI(stage.GetPrimAtPath("/Plate"))
    blend = np.asarray(api.GetPrimvar("skintouch:blend").ComputeFlattened(t))
    color = np.asarray(api.GetPrimvar("displayColor").ComputeFlattened(t))
    return blend, color


def simulate(
    shot: Path, tmp_path: Path, name: str = "touch", **options: object
) -> tuple[Usd.Stage, skintouch.Summary]:
    """Simulate and open the composed result (the root layer over the shot)."""
    out, root = tmp_path / f"{name}_out.usda", tmp_path / f"{name}_root.usda"
    summary = skintouch.simulate(shot, out, root=root, **options)
    return Usd.Stage.Open(str(root)), summary


@pytest.mark.parametrize("tcps", [24.0, 30.0])
def test_weights_at_each_stage_boundary_are_exact(builder: StageBuilder, tmp_path, tcps):
    # In contact (full depth = peakDepth) up to frame 10; clear of the plate from frame 11 on.
    shot = color_plate(
        builder, f"t{tcps:g}.usda", {"/Ball": press(0.0, 0.03, 1, 10, 11)}, tcps=tcps
    )
    # One substep a frame: the last contact is then exactly frame 10 (with substeps it is
    # part-way to frame 11, where the ball really leaves, and the timers start there).
    result, summary = simulate(shot, tmp_path, f"t{tcps:g}", substep_length_fraction=0.0)
    release = 10
    assert summary.meshes[0].frames_colored > 0
    held, _ = blend_and_color(result, release)
    np.testing.assert_allclose(held[CENTRE], [0.0, 1.0, 0.0], atol=1e-6)
    frames = lambda seconds: release + round(seconds * tcps)  # noqa: E731
    at_hold, _ = blend_and_color(result, frames(HOLD))
    np.testing.assert_allclose(at_hold, held, atol=1e-6)  # held unchanged for holdTime
    half_fade, _ = blend_and_color(result, frames(HOLD + FADE / 2))
    np.testing.assert_allclose(half_fade[CENTRE], [0.0, 0.5, 0.5], atol=1e-6)
    at_fade, _ = blend_and_color(result, frames(HOLD + FADE))
    np.testing.assert_allclose(at_fade[CENTRE], [0.0, 0.0, 1.0], atol=1e-6)
    half_return, _ = blend_and_color(result, frames(HOLD + FADE + RETURN / 2))
    np.testing.assert_allclose(half_return[CENTRE], [0.5, 0.0, 0.5], atol=1e-6)
    done, color = blend_and_color(result, frames(HOLD + FADE + RETURN))
    np.testing.assert_allclose(done, np.tile([1.0, 0.0, 0.0], (N * N, 1)), atol=1e-6)
    np.testing.assert_allclose(color, np.tile(srgb_to_linear(BASE), (N * N, 1)), atol=1 / 255)


def test_weights_stay_on_the_simplex_and_never_jump_after_release(builder, tmp_path):
    shot = color_plate(builder, "simplex.usda", {"/Ball": press(0.0, 0.02, 1, 12, 14)})
    result, _ = simulate(shot, tmp_path)
    previous = None
    for t in range(1, 121):
        blend, _ = blend_and_color(result, t)
        assert blend.min() >= -1e-7 and np.abs(blend.sum(axis=1) - 1.0).max() < 1e-6, t
        if previous is not None and t > 3:  # the onset at first contact may be instant
            assert np.abs(blend - previous).max() < 0.2, f"jump at frame {t}"
        previous = blend


def test_touching_again_during_the_fade_does_not_jump(builder, tmp_path):
    # Released after frame 10; hold ends at frame 22, the fade runs to frame 46. A second,
    # slow press starts at frame 28 (mid-fade) and reaches full depth at frame 40.
    again = {1: (0.0, 0.0, 0.6), 3: (0.0, 0.0, 0.17), 10: (0.0, 0.0, 0.17), 11: (0.0, 0.0, 0.6)}
    again |= {28: (0.0, 0.0, 0.2), 40: (0.0, 0.0, 0.17), 44: (0.0, 0.0, 0.6)}
    shot = color_plate(builder, "again.usda", {"/Ball": again})
    result, _ = simulate(shot, tmp_path)
    contact = [blend_and_color(result, t)[0][CENTRE, 1] for t in range(20, 50)]
    steps = np.abs(np.diff(contact))
    assert steps.max() < 0.12, steps.round(3)
    assert contact[40 - 20] == pytest.approx(1.0, abs=1e-6)  # the second press blanches again


def test_a_lighter_press_peaks_lower_and_each_contact_has_its_own_peak(builder, tmp_path):
    x = 8 / 30  # on a vertex, so each patch's peak is the full press depth
    presses = {"/Hard": press(-x, 0.03, 1, 10, 11), "/Light": press(x, 0.01, 1, 10, 11)}
    shot = color_plate(builder, "two.usda", presses)
    result, _ = simulate(shot, tmp_path)
    blend, _ = blend_and_color(result, 10)
    hard, light = CENTRE - 8, CENTRE + 8
    assert blend[hard, 1] == pytest.approx(1.0, abs=1e-6)
    assert blend[light, 1] == pytest.approx(1 / 3, abs=0.02)  # depth 0.01 of peakDepth 0.03


def test_far_vertices_stay_pure_base_with_the_base_colour(builder, tmp_path):
    shot = color_plate(builder, "far.usda", {"/Ball": press(0.0, 0.03, 1, 10, 11)})
    result, _ = simulate(shot, tmp_path)
    stage = result
    local = np.asarray(UsdGeom.Mesh(stage.GetPrimAtPath("/Plate")).GetPointsAttr().Get(1))
    rest = local - [0.5, 0.0, 0.0]  # the plate's translate: world space
    patch = np.sqrt(0.2**2 - 0.17**2)
    far = np.linalg.norm(rest[:, :2], axis=1) > patch + 0.2 + 1.5 / 30
    assert far.sum() > 200
    for t in (5, 10, 20, 40):
        blend, color = blend_and_color(result, t)
        np.testing.assert_array_equal(blend[far], np.tile([1.0, 0.0, 0.0], (far.sum(), 1)))
        base = np.tile(srgb_to_linear(BASE), (far.sum(), 1))
        np.testing.assert_allclose(color[far], base, atol=1 / 255)
    blend, color = blend_and_color(result, 10)
    assert blend[~far, 2].max() > 0.5  # the ring around the contact flushes
    np.testing.assert_allclose(color[CENTRE], srgb_to_linear(CONTACT), atol=1 / 255)


def test_colour_is_written_only_around_the_coloured_frames(builder, tmp_path):
    shot = color_plate(builder, "span.usda", {"/Ball": press(0.0, 0.03, 10, 20, 21)})
    out = tmp_path / "span_out.usda"
    summary = skintouch.simulate(shot, out)
    layer = Sdf.Layer.FindOrOpen(str(out))
    times = layer.ListTimeSamplesForPath("/Plate.primvars:skintouch:blend")
    colored = summary.meshes[0].frames_colored
    assert len(times) == colored + 2  # one pure-base sample on each side of the run
    assert times[0] > 10 and times[-1] < 120
    assert list(layer.ListTimeSamplesForPath("/Plate.primvars:displayColor")) == list(times)


def test_colour_layer_matches_its_baseline(builder, tmp_path):
    keys = press(0.0, 0.03, 1, 4, 5)
    shot = color_plate(
        builder, "base.usda", {"/Ball": keys}, end=12, cells=8, times=(0.05, 0.1, 0.1)
    )
    out = tmp_path / "color_touch.usda"
    skintouch.simulate(shot, out, provenance=False)
    assert_matches_baseline(out, Path(__file__).parent / "baselines" / "color_touch.usda")


def test_validators_report_no_new_errors_with_colour(builder, tmp_path):
    shot = color_plate(builder, "valid.usda", {"/Ball": press(0.0, 0.03, 1, 4, 5)}, end=24)
    result, _ = simulate(shot, tmp_path, "valid")
    before = validation_errors(Usd.Stage.Open(str(shot)))
    assert validation_errors(result) - before == set()
    # The comparison sees what it is there for: weights off the simplex in the layer are new.
    layer = Sdf.Layer.FindOrOpen(str(tmp_path / "valid_out.usda"))
    path = Sdf.Path("/Plate.primvars:skintouch:blend")
    t = layer.ListTimeSamplesForPath(path)[-1]
    doubled = np.asarray(layer.QueryTimeSample(path, t), np.float32) * 2.0
    layer.SetTimeSample(path, t, Vt.Vec3fArray.FromNumpy(doubled))
    new = validation_errors(Usd.Stage.Open(str(tmp_path / "valid_root.usda"))) - before
    assert {validator for validator, _, _ in new} == {validate.BLEND_VALIDATOR}, new


def test_material_mixes_the_textures_by_the_blend_and_falls_back_to_display_color(
    builder, tmp_path
):
    from pxr import UsdShade

    shot = color_plate(builder, "mat.usda", {"/Ball": press(0.0, 0.03, 1, 4, 5)}, end=24)
    out, root = tmp_path / "mat_out.usda", tmp_path / "mat_root.usda"
    skintouch.simulate(shot, out, root=root, material=True)
    stage = Usd.Stage.Open(str(root))
    prim = stage.GetPrimAtPath("/Plate")
    material, _ = UsdShade.MaterialBindingAPI(prim).ComputeBoundMaterial()
    assert material and material.GetPath() == Sdf.Path("/Plate/SkinTouchLooks/PlateTouch")
    preview, _, _ = material.ComputeSurfaceSource()
    assert preview.GetIdAttr().Get() == "UsdPreviewSurface"
    reader = preview.GetInput("diffuseColor").GetConnectedSources()[0][0].source
    assert UsdShade.Shader(reader.GetPrim()).GetInput("varname").Get() == "displayColor"
    surface, _, _ = material.ComputeSurfaceSource("mtlx")
    assert surface.GetIdAttr().Get() == "ND_standard_surface_surfaceshader"
    ids = {UsdShade.Shader(p).GetIdAttr().Get() for p in material.GetPrim().GetChildren()}
    assert {"ND_geompropvalue_vector3", "ND_image_color3", "ND_mix_color3"} <= ids
    files = [
        UsdShade.Shader(p).GetInput("file").Get()
        for p in material.GetPrim().GetChildren()
        if UsdShade.Shader(p).GetIdAttr().Get() == "ND_image_color3"
    ]
    assert len(files) == 3 and all(Path(f.resolvedPath).is_file() for f in files)
    # usd-core has no MaterialX node definitions, so ShaderSdrCompliance cannot know the
    # ND_* ids above: that one validator is skipped; every other one must stay quiet.
    new = validation_errors(stage) - validation_errors(Usd.Stage.Open(str(shot)))
    skipped = "usdShadeValidators:ShaderSdrCompliance"
    assert {validator for validator, _, _ in new} <= {skipped}, new
    mtlx = {p.GetPath() for p in material.GetPrim().GetChildren()}
    mtlx -= {Sdf.Path(f"{material.GetPath()}/{n}") for n in ("PreviewSurface", "DisplayColor")}
    for _, _, sites in new:  # only the MaterialX shaders, never the UsdPreviewSurface fallback
        assert all(Sdf.Path(site).GetPrimPath() in mtlx for site in sites), sites


def test_display_color_is_face_varying_when_the_uvs_are(builder, tmp_path):
    shot = color_plate(builder, "fv.usda", {"/Ball": press(0.0, 0.03, 1, 4, 5)}, end=12)
    stage = Usd.Stage.Open(str(shot))
    mesh = UsdGeom.Mesh(stage.GetPrimAtPath("/Plate"))
    primvars = UsdGeom.PrimvarsAPI(mesh)
    st = np.asarray(primvars.GetPrimvar("st").Get())
    indices = np.asarray(mesh.GetFaceVertexIndicesAttr().Get())
    primvars.RemovePrimvar("st")
    primvars.CreatePrimvar(
        "st", Sdf.ValueTypeNames.TexCoord2fArray, UsdGeom.Tokens.faceVarying
    ).Set(st[indices])
    stage.GetRootLayer().Save()
    result, _ = simulate(shot, tmp_path, "fv")
    display = UsdGeom.PrimvarsAPI(result.GetPrimAtPath("/Plate")).GetPrimvar("displayColor")
    assert display.GetInterpolation() == UsdGeom.Tokens.faceVarying
    colors = np.asarray(display.ComputeFlattened(4))
    assert colors.shape == (len(indices), 3)
    at_centre = colors[indices == CENTRE]
    contact = np.tile(srgb_to_linear(CONTACT), (len(at_centre), 1))
    np.testing.assert_allclose(at_centre, contact, atol=1 / 255)


def test_a_ball_passing_through_between_two_frames_starts_the_colour_timers(builder, tmp_path):
    # Straight through the plate between frames 2 and 3: clear of it on every frame.
    through = {1: (0.0, 0.0, 1.0), 2: (0.0, 0.0, 1.0), 3: (0.0, 0.0, -1.0)}
    shot = color_plate(builder, "through.usda", {"/Ball": through}, end=48)
    out = tmp_path / "through_out.usda"
    summary = skintouch.simulate(shot, out)
    assert summary.max_substeps > 1, "substeps for the fast ball"
    # It touched the plate in a substep, so the frame counts as one in contact.
    assert summary.frames_in_contact == 1 and summary.meshes[0].frames_in_contact == 1
    assert not any("no collider touches" in w for w in summary.warnings), summary.warnings
    layer = Sdf.Layer.FindOrOpen(str(out))
    times = list(layer.ListTimeSamplesForPath("/Plate.primvars:skintouch:blend"))
    assert times and times[0] == 2, times  # pure base before the crossing, then coloured
    stage = Usd.Stage.Open(layer)
    blend = UsdGeom.PrimvarsAPI(stage.GetPrimAtPath("/Plate")).GetPrimvar("skintouch:blend")
    after = {t: np.asarray(blend.Get(t)) for t in times if t > 2}
    hold, fade = 3 + round(HOLD * 24), 3 + round((HOLD + FADE) * 24)
    assert set(range(3, 49)) <= set(after), times  # coloured on every frame after (return: 3 s)
    for t, weights in after.items():
        if t < hold:  # held at the contact colour (from part-way to frame 3)
            assert weights[CENTRE, 1] == pytest.approx(1.0, abs=1e-6), t
        if t < fade:  # then fading from contact to surround
            assert weights[CENTRE, 1] > 0.0, t
        assert weights[CENTRE, 0] < 1.0, t  # not back to base yet
    # Without the substeps the ball is never in the plate on a frame: no colour at all.
    missed = tmp_path / "missed_out.usda"
    skintouch.simulate(shot, missed, substep_length_fraction=0.0)
    missed_layer = Sdf.Layer.FindOrOpen(str(missed))
    assert not missed_layer.ListTimeSamplesForPath("/Plate.primvars:skintouch:blend")
