"""Subdivision surfaces: how close the rendered surface comes to the collider, and what it costs.

``python benches/subdivision.py`` prints two tables.

- Accuracy: the scenes of ``tests/test_subdivision.py`` (a ball pressed into a subdivided
  24-sided tube and into a coarse 6-sided arm), at each preset and solved on the cage (the mesh
  marked ``none``, then subdivided as a renderer would): how deep the limit surface sinks into
  the ball, as a share of the contact's depth, measured by the tests' independent numpy
  Catmull-Clark refinement.
- Cost: a flat quad sheet of 10k and 90k points (``--large``: also 360k) pressed by a sliding
  ball for 24 frames, ``catmullClark`` against ``none``, end to end (``simulate``), median of
  ``--repeats`` runs, at ``balanced`` and ``reference``.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from pxr import Gf, Sdf, Usd, UsdGeom, UsdPhysics, Vt

import skintouch

TESTS = Path(__file__).resolve().parents[1] / "tests"
sys.path.insert(0, str(TESTS))
import test_subdivision as scenes  # noqa: E402  (the tests' scenes and reference surface)
from conftest import StageBuilder  # noqa: E402
from test_simulate import composed  # noqa: E402

PRESSES = (("tube, 24 sides", 24, 40, 0.8, 0.15), ("coarse arm, 6 sides", 6, 12, 1.5, 0.1))


def sink_share(scheme: str, quality: str, around, along, ball_radius, depth) -> float:
    """How deep the rendered (limit) surface sinks into the ball, as a share of ``depth``."""
    builder = StageBuilder(Path(tempfile.mkdtemp()))
    shot, layer, counts, indices, centre, _ = scenes._press(
        builder, scheme, around, along, ball_radius, depth, quality
    )
    stage = composed(layer, shot)
    cage = np.asarray(UsdGeom.Mesh(stage.GetPrimAtPath("/Tube")).GetPointsAttr().Get(5.0))
    gap = np.linalg.norm(scenes.limit_surface(cage, counts, indices) - centre, axis=1)
    return float(max(0.0, -(gap - ball_radius).min()) / depth)


def sheet(folder: Path, scheme: str, cells: int) -> Path:
    """A flat quad sheet (cells x cells) with a ball sliding 1 cm deep across it."""
    stage = Usd.Stage.CreateNew(str(folder / f"sheet_{scheme}_{cells}.usda"))
    stage.SetStartTimeCode(1)
    stage.SetEndTimeCode(24)
    stage.SetTimeCodesPerSecond(24)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    UsdGeom.SetStageUpAxis(stage, "Z")
    xs, ys = np.meshgrid(np.linspace(-0.5, 0.5, cells + 1), np.linspace(-0.5, 0.5, cells + 1))
    points = np.stack([xs.ravel(), ys.ravel(), np.zeros(xs.size)], axis=1).astype(np.float32)
    i, j = np.meshgrid(np.arange(cells), np.arange(cells))
    a = (j * (cells + 1) + i).ravel()
    quads = np.stack([a, a + 1, a + cells + 2, a + cells + 1], axis=1)
    mesh = UsdGeom.Mesh.Define(stage, "/Skin")
    mesh.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(points))
    mesh.CreateFaceVertexCountsAttr(Vt.IntArray([4] * len(quads)))
    mesh.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(quads.ravel().astype(np.int32)))
    mesh.CreateSubdivisionSchemeAttr(scheme)
    prim = mesh.GetPrim()
    prim.SetMetadata("apiSchemas", Sdf.TokenListOp.Create(prependedItems=["SkinTouchElasticAPI"]))
    prim.CreateAttribute("skintouch:regionRadius", Sdf.ValueTypeNames.Float).Set(0.05)
    ball = UsdGeom.Sphere.Define(stage, "/Ball")
    ball.CreateRadiusAttr(0.05)
    UsdPhysics.CollisionAPI.Apply(ball.GetPrim())
    op = ball.AddTranslateOp()
    for t in range(1, 25):
        op.Set(Gf.Vec3d(-0.2 + 0.4 * t / 24, 0.0, 0.04), float(t))
    stage.Save()
    return folder / f"sheet_{scheme}_{cells}.usda"


def seconds(shot: Path, quality: str, repeats: int) -> float:
    """Median wall time of ``simulate`` on ``shot``."""
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        skintouch.simulate(shot, shot.with_name("out.usdc"), quality=quality, provenance=False)
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=3, help="timed runs per setting")
    parser.add_argument("--large", action="store_true", help="add a 360k-point sheet")
    args = parser.parse_args(argv)
    print("| scene | solved on the cage | draft | balanced | reference |")
    print("|---|---|---|---|---|")
    for name, *press in PRESSES:
        cage = sink_share("none", "balanced", *press)
        shares = [sink_share("catmullClark", q, *press) for q in ("draft", "balanced", "reference")]
        cells = " | ".join(f"{100 * s:.1f} %" for s in (cage, *shares))
        print(f"| {name} | {cells} |")
    print()
    print("| sheet | preset | none (s) | catmullClark (s) | ratio |")
    print("|---|---|---|---|---|")
    folder = Path(tempfile.mkdtemp())
    for cells in (100, 300) + ((600,) if args.large else ()):
        shots = {scheme: sheet(folder, scheme, cells) for scheme in ("none", "catmullClark")}
        for quality in ("balanced", "reference"):
            plain = seconds(shots["none"], quality, args.repeats)
            subdivided = seconds(shots["catmullClark"], quality, args.repeats)
            print(
                f"| {(cells + 1) ** 2:,} points | {quality} | {plain:.3f} | {subdivided:.3f}"
                f" | {subdivided / plain:.2f}x |"
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
