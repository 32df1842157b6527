"""A collider thinner than the faces on a real stage: a guitar string between vertices."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from pxr import Gf, Usd, UsdGeom, UsdPhysics

import skintouch
from conftest import StageBuilder
from test_color import blend_and_color, color_plate

#: The string: a capsule along X, 0.01 thick, above the gap between the plate's rows
#: y = 0 and y = 0.1 (the plate: 1 x 1, 10 cells a side, points 0.1 apart).
RADIUS, STRING_Y = 0.005, 0.05
#: Its axis height per frame: above the plate, 0.02 below it (its underside 0.025 down,
#: deeper than it is thick), held, then gone.
HEIGHTS = {1: 0.05, 5: -0.02, 9: -0.02, 10: 0.5}


def string_plate(builder: StageBuilder) -> Path:
    """The coloured plate of test_color (10 cells) with the string pressed into it."""
    stage = Usd.Stage.Open(str(color_plate(builder, "string.usda", {}, end=100, cells=10)))
    string = UsdGeom.Capsule.Define(stage, "/String")
    string.CreateRadiusAttr(RADIUS)
    string.CreateHeightAttr(0.6)
    string.CreateAxisAttr(UsdGeom.Tokens.x)
    UsdPhysics.CollisionAPI.Apply(string.GetPrim())
    builder.animate_translate(string, {t: Gf.Vec3d(0.0, STRING_Y, z) for t, z in HEIGHTS.items()})
    stage.GetRootLayer().Save()
    return Path(stage.GetRootLayer().realPath)


def test_a_string_between_vertices_dents_the_skin_under_it_and_blanches_it(
    builder: StageBuilder, tmp_path: Path
) -> None:
    shot = string_plate(builder)
    out, root = tmp_path / "string_out.usda", tmp_path / "string_root.usda"
    summary = skintouch.simulate(shot, out, root=root)
    (plate,) = summary.meshes
    assert plate.frames_in_contact >= 5, "seen on every frame it presses"
    assert plate.max_depth == pytest.approx(0.025, abs=1e-3)
    assert plate.max_residual_penetration <= 1e-4
    result, original = Usd.Stage.Open(str(root)), Usd.Stage.Open(str(shot))

    def points(stage: Usd.Stage, t: float) -> np.ndarray:
        return np.asarray(UsdGeom.Mesh(stage.GetPrimAtPath("/Plate")).GetPointsAttr().Get(t))

    def moved(t: float) -> np.ndarray:
        return points(result, t) - points(original, t)

    rest = points(original, 1)
    x = rest[:, 0] - 0.5  # the plate's translate
    beside = (np.abs(rest[:, 1] - STRING_Y) < 0.06) & (np.abs(x) < 0.25)
    assert beside.sum() == 10
    held = moved(9)
    # The rows either side go down to the string's underside; the skin passes under it.
    np.testing.assert_allclose(held[beside, 2], -0.025, atol=1e-3)
    assert np.abs(held[:, :2]).max() < 1e-3, "pushed straight down"
    # The colour blanches where it presses and fades after.
    blend, _ = blend_and_color(result, 9)
    assert blend[beside, 1].min() > 0.5
    assert np.abs(moved(100)).max() < 1e-6, "recovered"
    assert blend_and_color(result, 100)[0][:, 0].min() == pytest.approx(1.0), "back to base"
