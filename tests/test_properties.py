"""Property tests at the extremes, end to end on real usd-core stages (hypothesis): frame rates
from 1 to 1000, elasticity 0 and 1, region radii 0 to beyond the mesh, presses from 1e-9 to
through the skin, colliders up to 100x the mesh a frame. The bounded profile runs in
``make test``; ``HYPOTHESIS_PROFILE=long`` runs 500 examples."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pxr import Gf, Sdf, Usd, UsdGeom

import skintouch
from conftest import StageBuilder

settings.register_profile(
    "ci", max_examples=20, deadline=None, suppress_health_check=[HealthCheck.too_slow]
)
settings.register_profile(
    "long", max_examples=500, deadline=None, suppress_health_check=[HealthCheck.too_slow]
)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))

RADIUS = 0.2  # the builder's sphere
LENGTH = 2.0  # the plate


def _shot(folder: Path, tcps: float, k: float, region: float, depth: float, speed: float) -> Path:
    builder = StageBuilder(folder)
    stage = builder.new_stage("shot.usda", time_codes_per_second=tcps, start=1, end=6)
    plate = builder.grid_mesh(stage, "/Plate", cols=12, rows=6, length=LENGTH, width=1.0)
    prim = plate.GetPrim()
    prim.GetAttribute("skintouch:elasticity").Set(k)
    prim.GetAttribute("skintouch:regionRadius").Set(region)
    prim.GetAttribute("skintouch:recoveryTime").Set(0.25)
    sphere = builder.collider(stage, "/Ball", "sphere", translations={1: (1.0, 0.0, 3.0)})
    op = UsdGeom.Xformable(sphere).GetOrderedXformOps()[0]
    for t in range(1, 7):
        z = RADIUS - depth if t <= 3 else RADIUS + 3.0  # pressed, then lifted clear
        op.Set(Gf.Vec3d(1.0 + speed * LENGTH * (t - 1), 0.0, z), t)
    return builder.save(stage)


def _points(stage: Usd.Stage, t: float) -> np.ndarray:
    return np.asarray(UsdGeom.Mesh(stage.GetPrimAtPath("/Plate")).GetPointsAttr().Get(t))


@given(
    tcps=st.sampled_from([1.0, 24.0, 1000.0]) | st.integers(1, 1000).map(float),
    k=st.sampled_from([0.0, 1.0]) | st.floats(0.0, 1.0),
    region=st.sampled_from([0.0, 1e-6, 10.0]) | st.floats(0.01, 1.0),
    depth=st.sampled_from([1e-9, 3.0]) | st.floats(1e-6, 0.3),
    speed=st.sampled_from([0.0, 100.0]) | st.floats(0.0, 1.0),
)
def test_any_press_gives_a_finite_deterministic_layer_and_rigid_skin_never_moves(
    tcps, k, region, depth, speed
):
    with tempfile.TemporaryDirectory() as folder:
        folder = Path(folder)
        shot = _shot(folder, tcps, k, region, depth, speed)
        first, second = folder / "a.usda", folder / "b.usda"
        summary = skintouch.simulate(shot, first, provenance=False)
        skintouch.simulate(shot, second, provenance=False)
        assert first.read_bytes() == second.read_bytes(), "deterministic"
        assert np.isfinite(summary.max_residual_penetration)
        root = Sdf.Layer.CreateAnonymous(".usda")
        root.subLayerPaths = [str(first), str(shot)]
        composed, original = Usd.Stage.Open(root), Usd.Stage.Open(str(shot))
        for t in range(1, 7):
            points, rest = _points(composed, t), _points(original, t)
            assert np.isfinite(points).all(), t
            moved = np.linalg.norm(points - rest, axis=1).max()
            if k == 0.0:
                assert moved == 0.0, f"K = 0 moved at frame {t}"
            # Bounded: the press, its sideways share, the ball's travel and the region.
            assert moved <= 2 * depth + region + speed * LENGTH * 5 + 2 * RADIUS + 1e-5, t
