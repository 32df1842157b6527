"""Deep intersections end to end (issue 5): a ball sinking right through a thin elastic pad
dents each side by at most half the pad's thickness, and the run tells the TD where."""

from __future__ import annotations

import numpy as np
from pxr import Sdf, Usd, UsdGeom

import skintouch
from conftest import StageBuilder

THICKNESS = 0.04  # the pad: a sphere mesh of radius 0.2 flattened to 0.04 thick


def test_a_ball_through_a_thin_pad_is_held_at_half_its_thickness(builder: StageBuilder) -> None:
    stage = builder.new_stage("deep.usda")
    pad = builder.sphere_mesh(stage, "/Pad", rings=24, segments=48)
    pad.AddScaleOp().Set((1.0, THICKNESS / 0.4, 1.0))
    pad.GetPrim().GetAttribute("skintouch:regionRadius").Set(0.05)
    # Frame 1 clear above; frame 5 the ball's bottom is 0.03 below the pad's underside.
    builder.collider(stage, "/Ball", "sphere", translations={1: (0, 0.3, 0), 5: (0, 0.2 - 0.05, 0)})
    shot = builder.save(stage)
    out = builder.folder / "deep_touch.usda"
    summary = skintouch.simulate(shot, out)
    mesh = summary.meshes[0]
    assert 5.0 in mesh.frames_thickness_capped and 5.0 in mesh.frames_with_residual
    assert any("through a thin part" in w for w in summary.warnings), summary.warnings
    assert "held within half its thickness on frames" in str(summary)
    result = Sdf.Layer.FindOrOpen(str(out)).customLayerData["skintouch"]
    assert 5.0 in result["residualPenetration"]["/Pad"]["thicknessCappedFrames"]

    composed = Usd.Stage.CreateInMemory()
    composed.GetRootLayer().subLayerPaths = [str(out), str(shot)]
    geom = UsdGeom.Mesh(composed.GetPrimAtPath("/Pad"))
    to_world = np.asarray(geom.ComputeLocalToWorldTransform(5.0))
    input_stage = Usd.Stage.Open(str(shot))
    authored = UsdGeom.Mesh(input_stage.GetPrimAtPath("/Pad")).GetPointsAttr().Get(5.0)
    before = np.asarray(authored, np.float64) @ to_world[:3, :3]
    after = np.asarray(geom.GetPointsAttr().Get(5.0), np.float64) @ to_world[:3, :3]
    # Top skin stays above the middle and bottom skin below it (to 1% of the thickness: it is
    # measured on the facets): nothing comes out the far side.
    top, bottom = before[:, 1] > 1e-6, before[:, 1] < -1e-6
    tolerance = 0.01 * THICKNESS
    assert after[top, 1].min() >= -tolerance and after[bottom, 1].max() <= tolerance
    # Each side gave at most half the thickness under it (0.04 at the centre).
    half = (
        THICKNESS / 2 * np.sqrt(np.clip(1 - (before[:, 0] ** 2 + before[:, 2] ** 2) / 0.04, 0, 1))
    )
    assert (np.linalg.norm(after - before, axis=1) <= half * 1.05 + 1e-4).all()
