"""The speed-for-accuracy trade, measured: ``make bench`` (or ``python benches/tradeoff.py``).

For each scene and quality preset it prints milliseconds per frame (engine only, and end to
end split into read+skin / engine / write), the error against ``reference`` (max and RMS over
every vertex and frame, as % of the largest dent) and the worst residual penetration, then
plots error against engine time (``docs/images/tradeoff.png``).

``subst`` is the most substeps a frame took (fast colliders get more than the preset's minimum).
``ref/2`` is ``reference`` with half its substep length: its error is what halving the step
still changes. A last table compares ``simulate`` end to end with the I/O floor.

Scenes: the example hand (1,360 vertices, a ball pressing the palm while the hand animates); a
100k-vertex skin with three colliders (two pressing, one sliding); a fast collider (a ball
crossing the plate several radii per frame); ``--large`` adds a 1M-vertex skin, and ``--only``
runs one scene. Timings are medians of ``--repeats`` runs in one process on this machine;
ratios within one run compare.
"""

from __future__ import annotations

import argparse
import importlib.util
import statistics
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pxr import Gf, Sdf, Usd, UsdGeom, UsdPhysics, Vt

import skintouch
from skintouch.layer import OverrideLayer
from skintouch.pipeline import frame_inputs
from skintouch.quality import QUALITIES, Quality, resolve_quality
from skintouch.scene import build_scene
from skintouch.stage import Shot

ROOT = Path(__file__).resolve().parents[1]


@dataclass
class Inputs:
    """One scene's per-frame inputs, evaluated once (so engine timings exclude USD)."""

    shot: Shot
    times: list[float]
    mesh_points: list[list[np.ndarray]]
    poses: list[np.ndarray]
    collider_points: list[list[np.ndarray | None]]
    read_seconds: float


def evaluate(shot: Shot) -> Inputs:
    times = [float(t) for t in range(int(shot.start_time_code), int(shot.end_time_code) + 1)]
    started = time.perf_counter()
    mesh_points, poses, collider_points = [], [], []
    for t in times:
        frame_points, frame_poses, frame_collider_points = frame_inputs(shot, t)
        mesh_points.append(frame_points)
        poses.append(frame_poses)
        collider_points.append(frame_collider_points)
    return Inputs(shot, times, mesh_points, poses, collider_points, time.perf_counter() - started)


#: The presets; ``reference`` with half its substep length (``ref/2``: what halving the step
#: still changes, i.e. how converged ``reference`` is); and, to separate the spring solve from
#: the substeps, ``balanced`` and the ``reference`` solver with one substep a frame and none
#: added.
_REFERENCE = QUALITIES["reference"]
VARIANTS = {name: (name, None, None) for name in QUALITIES} | {
    "ref/2": ("reference", 2 * _REFERENCE.substeps, _REFERENCE.substep_length_fraction / 2),
    "bal@1sub": ("balanced", 1, 0.0),
    "ref@1sub": ("reference", 1, 0.0),
}
ORDER = ("bal@1sub", "draft", "balanced", "ref@1sub", "reference", "ref/2")


Variant = str | tuple[str, int | None, float | None] | Quality


def solver_of(variant: Variant) -> Quality:
    """``variant``'s solver: a name in ``VARIANTS``, its (quality, substeps, substep length
    fraction), or the settings themselves."""
    if isinstance(variant, Quality):
        return variant
    quality, substeps, fraction = VARIANTS[variant] if isinstance(variant, str) else variant
    return resolve_quality(quality, substeps=substeps, substep_length_fraction=fraction)


def run(inputs: Inputs, variant: Variant) -> tuple[float, list[np.ndarray], float]:
    """Engine seconds for the whole range, the first mesh's points per frame, residual, for
    ``variant`` (``solver_of``). ``run.displaced`` keeps the first mesh's displaced vertices
    per frame, ``run.iterations`` its iterations over the range."""
    scene = build_scene(inputs.shot, solver_of(variant))
    dt = 1.0 / inputs.shot.time_codes_per_second
    frames, residual, seconds, substeps, displaced, iterations = [], 0.0, 0.0, 1, [], 0
    for points, poses, cpoints in zip(
        inputs.mesh_points, inputs.poses, inputs.collider_points, strict=True
    ):
        started = time.perf_counter()
        steps = scene.step(dt, points, poses, cpoints)
        seconds += time.perf_counter() - started
        frames.append(steps[0].points_world)
        displaced.append(steps[0].displaced_vertices)
        residual = max(residual, max(s.max_residual_penetration_world for s in steps))
        substeps = max(substeps, steps[0].substeps)
        iterations += steps[0].iterations
    run.substeps = substeps  # the most substeps a frame took, for the table
    run.iterations = iterations  # the first mesh's conjugate-gradient iterations, in all
    run.displaced = displaced
    run.seconds = seconds
    return seconds, frames, residual


def timed(inputs: Inputs, variant: Variant, repeats: int) -> tuple[float, list[np.ndarray], float]:
    """``run`` ``repeats`` times: the median engine milliseconds per frame, and the last run's
    frames and residual (``run.substeps`` and ``run.displaced`` are the last run's too)."""
    timings, frames, residual = [], [], 0.0
    for _ in range(repeats):
        seconds, frames, residual = run(inputs, variant)
        timings.append(seconds)
    return statistics.median(timings) / len(inputs.times) * 1000, frames, residual


def warm_up(inputs: Inputs, seconds: float = 0.5) -> None:
    """Run the first variant untimed for at least ``seconds`` (once at least), so that the
    table's first rows are not timed on a cold machine: on the hand, whose whole range takes
    about 5 ms, they were 1.4-1.6 x the same work timed later in the run."""
    started = time.perf_counter()
    while True:
        run(inputs, ORDER[0])
        if time.perf_counter() - started >= seconds:
            return


def largest_dent(inputs: Inputs, reference: np.ndarray) -> float:
    """The largest displacement of the first mesh in ``reference`` (frames, vertices, 3)."""
    rest = np.stack([p[0] for p in inputs.mesh_points])
    return float(np.linalg.norm(reference - rest, axis=-1).max()) or 1.0


def error_percent(
    frames: list[np.ndarray], reference: np.ndarray, dent: float
) -> tuple[float, float]:
    """Max and RMS distance to ``reference`` over every vertex and frame, % of ``dent``."""
    error = np.linalg.norm(np.stack(frames) - reference, axis=-1)
    return 100 * float(error.max()) / dent, 100 * float(np.sqrt((error**2).mean())) / dent


def write_seconds(
    inputs: Inputs, frames: list[np.ndarray], displaced: list[np.ndarray], folder: Path
) -> float:
    """Seconds to author and save the layer of these results (usdc): the same samples
    ``simulate`` writes."""
    started = time.perf_counter()
    layer = OverrideLayer(inputs.shot, provenance=None)
    mesh = inputs.shot.elastic_meshes[0]
    for t, points, moved in zip(inputs.times, frames, displaced, strict=True):
        normals = None if mesh.normals_attr is None else mesh.normals_world(t)
        layer.add_frame(mesh, t, points, normals, displaced=moved)
    layer.save(folder / "bench_touch.usdc", {mesh.path})
    return time.perf_counter() - started


def end_to_end(path: Path, folder: Path, repeats: int) -> tuple[float, float]:
    """Median seconds of ``simulate`` (balanced, usdc) and of the I/O floor: open the shot,
    read and skin every frame, and write the same samples, with no engine."""
    e2e, floor = [], []
    for _ in range(repeats):
        started = time.perf_counter()
        skintouch.simulate(path, folder / "e2e.usdc", provenance=False)
        e2e.append(time.perf_counter() - started)
        started = time.perf_counter()
        inputs = evaluate(Shot(path))
        _, frames, _ = run(inputs, "balanced")
        opened = time.perf_counter() - started
        floor.append(opened - run.seconds + write_seconds(inputs, frames, run.displaced, folder))
    return statistics.median(e2e), statistics.median(floor)


# --- scenes -------------------------------------------------------------------------------


def hand_scene(folder: Path) -> Path:
    spec = importlib.util.spec_from_file_location("bhp", ROOT / "examples" / "build_hand_press.py")
    module = importlib.util.module_from_spec(spec)
    sys.path.insert(0, str(ROOT / "examples"))
    spec.loader.exec_module(module)
    return module.build(folder, color=False)[0]


def plate_scene(
    folder: Path, name: str, cells: int, balls: dict, end: int, scheme: str = "none"
) -> Path:
    """A 1 m x 1 m plate of (cells + 1)^2 points in z = 0, pressed by spheres; its
    ``subdivisionScheme`` is ``scheme``."""
    stage = Usd.Stage.CreateNew(str(folder / name))
    stage.SetStartTimeCode(1)
    stage.SetEndTimeCode(end)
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
    # The bench measures the solver on the cage (a subdivision surface adds its limit
    # stencils before and after it: src/subdivision.rs, benches/subdivision.py).
    mesh.CreateSubdivisionSchemeAttr(scheme)
    prim = mesh.GetPrim()
    prim.SetMetadata("apiSchemas", Sdf.TokenListOp.Create(prependedItems=["SkinTouchElasticAPI"]))
    prim.CreateAttribute("skintouch:regionRadius", Sdf.ValueTypeNames.Float).Set(0.05)
    for path, (radius, keys) in balls.items():
        sphere = UsdGeom.Sphere.Define(stage, path)
        sphere.CreateRadiusAttr(radius)
        op = sphere.AddTranslateOp()
        for t, xyz in keys.items():
            op.Set(Gf.Vec3d(*xyz), t)
        UsdPhysics.CollisionAPI.Apply(sphere.GetPrim())
    stage.GetRootLayer().Save()
    return folder / name


def three_balls(r: float = 0.03, depth: float = 0.008, end: int = 12) -> dict:
    down = r - depth
    return {
        "/A": (r, {1: (-0.25, 0.0, r + 0.02), 4: (-0.25, 0.0, down), end: (-0.25, 0.0, down)}),
        "/B": (r, {1: (0.25, 0.1, r + 0.02), 4: (0.25, 0.1, down), end: (0.25, 0.1, down)}),
        "/C": (r, {1: (0.0, -0.3, down), end: (0.0, 0.3, down)}),  # slides 5 cm a frame
    }


def fast_ball(end: int = 8) -> dict:
    r = 0.03
    return {"/Fast": (r, {1: (-0.45, 0.0, r - 0.01), end: (0.45, 0.0, r - 0.01)})}


def scene_builders(folder: Path) -> dict:
    """The bench's scenes by name: (their ``--only`` key, a builder that writes the shot into
    ``folder`` and returns its path), so that only the scenes run are built."""
    return {
        "hand (1,360 v)": ("hand", lambda: hand_scene(folder)),
        "skin 100k, 3 colliders": (
            "100k",
            lambda: plate_scene(folder, "p100k.usda", 316, three_balls(), 12),
        ),
        "fast collider (100k)": (
            "fast",
            lambda: plate_scene(folder, "fast.usda", 316, fast_ball(), 8),
        ),
        "skin 1M, 3 colliders": (
            "1m",
            lambda: plate_scene(folder, "p1m.usda", 999, three_balls(), 4),
        ),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=5, help="timed runs per preset")
    parser.add_argument("--large", action="store_true", help="also the 1M-vertex skin")
    parser.add_argument("--plot", type=Path, default=ROOT / "docs" / "images" / "tradeoff.png")
    parser.add_argument(
        "--only",
        choices=("hand", "100k", "fast", "1m"),
        help="one scene only (the plot is then not written)",
    )
    args = parser.parse_args(argv)
    folder = Path(tempfile.mkdtemp(prefix="skintouch-bench-"))
    scenes = {
        name: build()
        for name, (key, build) in scene_builders(folder).items()
        if (args.only == key) or (args.only is None and (key != "1m" or args.large))
    }
    plot = {}
    header = (
        f"{'scene':<24} {'quality':<10} {'subst':>5} {'engine ms/f':>11} {'read+skin':>9}"
        f" {'write':>7} {'max err %':>9} {'rms err %':>9} {'residual':>9}"
    )
    print(header)
    print("-" * len(header))
    for name, path in scenes.items():
        inputs = evaluate(Shot(path))
        n = len(inputs.times)
        results = {}
        warm_up(inputs)
        for quality in ORDER:
            ms, frames, residual = timed(inputs, quality, args.repeats)
            results[quality] = (ms, frames, residual, run.substeps, run.displaced)
        reference = np.stack(results["reference"][1])
        dent = largest_dent(inputs, reference)
        write_ms = (
            write_seconds(inputs, results["balanced"][1], results["balanced"][4], folder) / n * 1000
        )
        read_ms = inputs.read_seconds / n * 1000
        errors = {}
        for quality, (ms, frames, residual, substeps, _) in results.items():
            max_err, rms_err = errors[quality] = error_percent(frames, reference, dent)
            print(
                f"{name:<24} {quality:<10} {substeps:>5} {ms:>11.3f} {read_ms:>9.2f}"
                f" {write_ms:>7.2f} {max_err:>9.3f} {rms_err:>9.4f} {residual:>9.1e}"
            )
        # The plot: the presets, with reference's own error estimated by what halving its
        # step changes (ref/2 against it); the one-substep rows are in the table only.
        plot[name] = [(results[q][0], *errors[q], q) for q in ("draft", "balanced")] + [
            (results["reference"][0], *errors["ref/2"], "reference")
        ]
        solve = np.linalg.norm(
            np.stack(results["bal@1sub"][1]) - np.stack(results["ref@1sub"][1]), axis=-1
        )
        print(
            f"{'':<24} largest dent {dent * 1000:.2f} mm over {n} frames; spring solve alone"
            f" (bal@1sub vs ref@1sub): max {100 * solve.max() / dent:.4f} %,"
            f" rms {100 * np.sqrt((solve**2).mean()) / dent:.5f} %"
        )
    print()
    print(
        f"{'end to end (balanced)':<24} {'simulate ms/f':>13} {'I/O floor ms/f':>14} {'ratio':>6}"
    )
    for name, path in scenes.items():
        n = len(evaluate(Shot(path)).times)
        e2e, floor = end_to_end(path, folder, args.repeats)
        print(f"{name:<24} {e2e / n * 1000:>13.2f} {floor / n * 1000:>14.2f} {e2e / floor:>6.2f}")
    if args.only is None:
        _plot(plot, args.plot)
        print(f"plot: {args.plot}")
    return 0


def _plot(data: dict, out: Path) -> None:
    """Error against engine time per scene and preset: max error on the left, RMS on the
    right. ``reference``'s error is estimated by what halving its step changes."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 4.5), dpi=120, sharex=True)
    for column, (ax, title) in enumerate(zip(axes, ("worst vertex", "RMS"), strict=True)):
        for colour, (name, points) in enumerate(data.items()):
            presets = sorted(p for p in points if p[3] != "reference")
            xs = [p[0] for p in presets]
            ys = [max(p[1 + column], 1e-4) for p in presets]
            ax.plot(xs, ys, "o-", color=f"C{colour}", label=name)
            for x, y, point in zip(xs, ys, presets, strict=True):
                # draft above, balanced below: on the hand the two can fall on one point.
                offset = (4, 3) if point[3] == "draft" else (4, -9)
                ax.annotate(point[3], (x, y), fontsize=7, xytext=offset, textcoords="offset points")
            for point in (p for p in points if p[3] == "reference"):
                x, y = point[0], max(point[1 + column], 1e-4)
                ax.plot([x], [y], "s", color=f"C{colour}", fillstyle="none")
                ax.annotate(
                    "reference (vs ref/2)",
                    (x, y),
                    fontsize=7,
                    xytext=(4, 3),
                    textcoords="offset points",
                )
        ax.axhline(1.0, color="grey", linestyle=":", linewidth=1)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("engine ms per frame (median)")
        ax.set_title(f"{title}: error vs reference, % of the largest dent", fontsize=9)
        ax.grid(True, which="both", alpha=0.3)
    # Below the plots, where no point can be under it.
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, fontsize=7, loc="lower center", ncol=len(labels), frameon=False)
    fig.suptitle("skintouch: speed for accuracy (the dotted line is 1 %)", fontsize=10)
    fig.tight_layout(rect=(0, 0.05, 1, 1))
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out)


if __name__ == "__main__":
    sys.exit(main())
