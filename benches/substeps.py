"""How far ``balanced`` is from ``reference`` at each substep length (how its preset was chosen).

``python benches/substeps.py`` runs ``balanced``'s solve (64 iterations to 1e-5) with 4, 5, 8,
16, 28 and 32 substeps per region radius a collider moves (``substep_length_fraction`` 0.25,
0.2, 0.125, 0.0625, 1/28 and 1/32; ``balanced`` takes 32, ``draft``'s own is 5) on the scenes
of ``tradeoff.py`` (``--large`` adds the 1M-vertex skin, ``--only`` runs one), and prints the
most substeps a frame took, the max and RMS error against ``reference`` (as % of the largest
dent), the engine milliseconds per frame (median of ``--repeats`` runs) and the conjugate-gradient
iterations over the range.

``--iterations``, ``--tolerance`` and ``--fractions`` replace the solve and the lengths: ``draft``
was chosen with ``--tolerance 1e-3 --fractions 0.25 0.2`` and ``--iterations 16`` or ``32``.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import tempfile
from pathlib import Path

import numpy as np

# The bench's scenes and runner, beside this file.
sys.path.insert(0, str(Path(__file__).resolve().parent))
import tradeoff
from skintouch.quality import QUALITIES
from skintouch.stage import Shot

FRACTIONS = (0.25, 0.2, 0.125, 0.0625, 1 / 28, 1 / 32)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=3, help="timed runs per setting")
    parser.add_argument("--large", action="store_true", help="add the 1M-vertex skin")
    parser.add_argument("--only", choices=("hand", "100k", "fast", "1m"), help="one scene")
    parser.add_argument("--iterations", type=int, help="the solve's iterations at most")
    parser.add_argument("--tolerance", type=float, help="the solve's tolerance")
    parser.add_argument("--fractions", type=float, nargs="+", default=FRACTIONS, help="lengths")
    args = parser.parse_args(argv)
    given = {k: v for k in ("iterations", "tolerance") if (v := getattr(args, k)) is not None}
    solve = dataclasses.replace(QUALITIES["balanced"], **given)
    folder = Path(tempfile.mkdtemp(prefix="skintouch-substeps-"))
    header = (
        f"{'scene':<24} {'per radius':>10} {'subst':>5} {'max err %':>9} {'rms err %':>9}"
        f" {'engine ms/f':>11} {'iterations':>10}"
    )
    print(f"the solve: {solve.iterations} iterations to {solve.tolerance:.0e}")
    print(header)
    print("-" * len(header))
    for name, (key, build) in tradeoff.scene_builders(folder).items():
        if (args.only or key) != key or (key == "1m" and not (args.large or args.only)):
            continue
        inputs = tradeoff.evaluate(Shot(build()))
        _, frames, _ = tradeoff.run(inputs, "reference")
        reference = np.stack(frames)
        dent = tradeoff.largest_dent(inputs, reference)
        for fraction in args.fractions:
            solver = dataclasses.replace(solve, substep_length_fraction=fraction)
            ms, frames, _ = tradeoff.timed(inputs, solver, args.repeats)
            max_err, rms_err = tradeoff.error_percent(frames, reference, dent)
            print(
                f"{name:<24} {round(1 / fraction):>10} {tradeoff.run.substeps:>5}"
                f" {max_err:>9.3f} {rms_err:>9.4f} {ms:>11.2f} {tradeoff.run.iterations:>10,}"
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
