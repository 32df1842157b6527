"""Subdivision surfaces: how close the rendered surface comes to the collider, and what it costs.

``python benches/subdivision.py`` prints two tables.

- Accuracy: the scenes of ``tests/test_subdivision.py`` (a ball pressed into a subdivided
  24-sided tube and into a coarse 6-sided arm) and the bundled hand's palm press
  (``examples/build_hand_press.py``: a triangle mesh of two shells, welded) with the hand
  marked ``catmullClark``, at each preset and solved on the cage (the mesh marked ``none``,
  then subdivided as a renderer would): how deep the limit surface sinks into the ball, as a
  share of the press's depth, measured by the tests' independent numpy Catmull-Clark
  refinement.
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
from pxr import Sdf, Usd, UsdGeom

import skintouch

TESTS = Path(__file__).resolve().parents[1] / "tests"
sys.path.insert(0, str(TESTS))
sys.path.insert(0, str(Path(__file__).resolve().parent))
import test_subdivision as scenes  # noqa: E402  (the tests' scenes and reference surface)
import tradeoff  # noqa: E402  (its plate scene)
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


HAND_PRESS_DEPTH = 0.005  # m, build_hand_press.py's DEPTH_KEYS at full depth
HAND_FRAMES = (15.0, 18.0, 20.0, 24.0)  # at full depth


def hand_shot(folder: Path, scheme: str) -> Path:
    """The palm press, under a root layer that authors the hand's ``subdivisionScheme``."""
    sys.path.insert(0, str(TESTS.parent / "examples"))
    import build_hand_press

    shot, _ = build_hand_press.build(folder, color=False)
    stage = Usd.Stage.Open(str(shot))  # held: the layer handle needs its stage
    source = stage.GetRootLayer()
    root = Sdf.Layer.CreateNew(str(folder / f"hand_{scheme}.usda"))
    root.subLayerPaths = [str(shot)]
    for key in ("timeCodesPerSecond", "framesPerSecond", "startTimeCode", "endTimeCode"):
        setattr(root, key, getattr(source, key))
    for key in ("metersPerUnit", "upAxis"):
        root.pseudoRoot.SetInfo(key, source.pseudoRoot.GetInfo(key))
    spec = Sdf.CreatePrimInLayer(root, "/Hand/Geom")
    attr = Sdf.AttributeSpec(
        spec, "subdivisionScheme", Sdf.ValueTypeNames.Token, Sdf.VariabilityUniform
    )
    attr.default = scheme
    root.Save()
    return folder / f"hand_{scheme}.usda"


def hand_sink_share(scheme: str, quality: str) -> float:
    """How deep the hand's rendered surface sinks into the prop at full depth, as a share of
    the 5 mm press."""
    shot = hand_shot(Path(tempfile.mkdtemp()), scheme)
    layer = shot.with_name("touch.usdc")
    skintouch.simulate(shot, layer, quality=quality, provenance=False)
    stage = composed(layer, shot)
    mesh = UsdGeom.Mesh(stage.GetPrimAtPath("/Hand/Geom"))
    counts, indices = mesh.GetFaceVertexCountsAttr().Get(), mesh.GetFaceVertexIndicesAttr().Get()
    prop = stage.GetPrimAtPath("/Prop")
    radius = prop.GetAttribute("radius").Get()
    worst = 0.0
    for t in HAND_FRAMES:
        m = np.asarray(mesh.ComputeLocalToWorldTransform(t))
        cage = np.asarray(mesh.GetPointsAttr().Get(t), np.float64)
        surface = scenes.limit_surface(cage, list(counts), list(indices)) @ m[:3, :3] + m[3, :3]
        centre = np.asarray(UsdGeom.Xformable(prop).ComputeLocalToWorldTransform(t))[3, :3]
        worst = max(worst, -(np.linalg.norm(surface - centre, axis=1) - radius).min())
    return worst / HAND_PRESS_DEPTH


def sheet(folder: Path, scheme: str, cells: int) -> Path:
    """The trade-off bench's plate (cells x cells), ``scheme``, with a ball sliding 1 cm deep
    across it over 24 frames."""
    ball = {"/Ball": (0.05, {t: (-0.2 + 0.4 * t / 24, 0.0, 0.04) for t in range(1, 25)})}
    return tradeoff.plate_scene(folder, f"sheet_{scheme}_{cells}.usda", cells, ball, 24, scheme)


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
    cage = hand_sink_share("none", "balanced")
    shares = [hand_sink_share("catmullClark", q) for q in ("draft", "balanced", "reference")]
    cells = " | ".join(f"{100 * s:.1f} %" for s in (cage, *shares))
    print(f"| the bundled hand's palm press | {cells} |")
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
