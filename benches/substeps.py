"""What finer substeps buy ``balanced`` on the sliding and fast scenes of ``tradeoff.py``.

``python benches/substeps.py`` runs ``balanced`` with 4 (its own), 8 and 16 substeps per
region radius a collider moves (``substep_length_fraction`` 0.25, 0.125, 0.0625) on the 100k
skin with three colliders and on the fast collider, and prints the most substeps a frame took,
the max and RMS error against ``reference`` (as % of the largest dent) and the engine
milliseconds per frame (median of ``--repeats`` runs).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
from pathlib import Path

import numpy as np

# The bench's scenes and runner, beside this file.
sys.path.insert(0, str(Path(__file__).resolve().parent))
import tradeoff
from skintouch.stage import Shot

FRACTIONS = (0.25, 0.125, 0.0625)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=3, help="timed runs per setting")
    args = parser.parse_args(argv)
    folder = Path(tempfile.mkdtemp(prefix="skintouch-substeps-"))
    scenes = {
        "skin 100k, 3 colliders": tradeoff.plate_scene(
            folder, "p100k.usda", 316, tradeoff.three_balls(), 12
        ),
        "fast collider (100k)": tradeoff.plate_scene(
            folder, "fast.usda", 316, tradeoff.fast_ball(), 8
        ),
    }
    header = (
        f"{'scene':<24} {'per radius':>10} {'subst':>5} {'max err %':>9} {'rms err %':>9}"
        f" {'engine ms/f':>11}"
    )
    print(header)
    print("-" * len(header))
    for name, path in scenes.items():
        inputs = tradeoff.evaluate(Shot(path))
        n = len(inputs.times)
        _, frames, _ = tradeoff.run(inputs, "reference")
        reference = np.stack(frames)
        rest = np.stack([p[0] for p in inputs.mesh_points])
        dent = float(np.linalg.norm(reference - rest, axis=-1).max()) or 1.0
        for fraction in FRACTIONS:
            variant = f"balanced@{fraction}"
            tradeoff.VARIANTS[variant] = ("balanced", None, fraction)
            timings = []
            for _ in range(args.repeats):
                seconds, frames, _ = tradeoff.run(inputs, variant)
                timings.append(seconds)
            error = np.linalg.norm(np.stack(frames) - reference, axis=-1)
            print(
                f"{name:<24} {round(1 / fraction):>10} {tradeoff.run.substeps:>5}"
                f" {100 * float(error.max()) / dent:>9.3f}"
                f" {100 * float(np.sqrt((error**2).mean())) / dent:>9.4f}"
                f" {statistics.median(timings) / n * 1000:>11.2f}"
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
