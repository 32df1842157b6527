"""Fingerprints of the layers skintouch writes, to show that a refactor changes no result.

``python benches/fingerprint.py --save before.txt`` builds every example scene and the bench
scenes (``benches/tradeoff.py``), simulates each at ``draft`` and ``balanced`` (and the small
ones at ``reference``), and prints one SHA-256 per layer; ``--check before.txt`` does the same
and exits 1 if any layer differs from the saved one. A fingerprint is of the layer's whole
text (``Sdf.Layer.ExportToString``) with ``customLayerData`` left out: it holds the run's
provenance (the input's path and the tool's version), which is not a result. Every point,
blend weight, extent and normal sample is compared bit for bit.

The pytest suites' own scenes are fingerprinted the same way by the suite itself:
``SKINTOUCH_FINGERPRINT=FILE make test-python`` appends one line per layer written in a test
(``tests/conftest.py``), and ``--compare BEFORE AFTER`` compares two such files (exit 1 if a
layer of a test in both differs).
"""

from __future__ import annotations

import argparse
import hashlib
import importlib.util
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path

from pxr import Sdf

import skintouch

ROOT = Path(__file__).resolve().parents[1]


def layer_fingerprint(path: Path) -> str:
    """SHA-256 of the layer's text without ``customLayerData`` (the run's provenance)."""
    layer = Sdf.Layer.OpenAsAnonymous(str(path))
    layer.customLayerData = {}
    return hashlib.sha256(layer.ExportToString().encode()).hexdigest()


def _module(path: Path):
    spec = importlib.util.spec_from_file_location(path.stem, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[path.stem] = module
    sys.path.insert(0, str(path.parent))
    spec.loader.exec_module(module)
    return module


def scenes(folder: Path, large: bool) -> dict[str, tuple[Callable[[], Path], bool]]:
    """name -> (a builder that writes the shot and returns its path, run at reference too)."""
    examples = ROOT / "examples"
    bench = _module(ROOT / "benches" / "tradeoff.py")

    def example(name: str, sub: str, **kwargs):
        def build() -> Path:
            out = folder / sub
            out.mkdir(parents=True, exist_ok=True)
            built = _module(examples / f"build_{name}.py").build(out, **kwargs)
            return built[0] if isinstance(built, tuple) else built

        return build

    found: dict[str, tuple[Callable[[], Path], bool]] = {
        "hand_press": (example("hand_press", "hand"), True),
        "hand_press_dent_only": (example("hand_press", "hand_dent", color=False), True),
        "fingertip_press": (example("fingertip_press", "fingertip"), True),
        "soft_ball_press": (example("soft_ball_press", "soft_ball"), True),
        "string_press": (example("string_press", "string"), True),
        "deep_press": (example("deep_press", "deep"), True),
    }
    for name, (key, build) in bench.scene_builders(folder).items():
        if key == "hand" or (key == "1m" and not large):
            continue  # the hand is the example's, without colour (above)
        found[f"bench {key} ({name})"] = (build, False)
    return found


def fingerprints(large: bool) -> dict[str, str]:
    result: dict[str, str] = {}
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        for name, (build, with_reference) in scenes(folder, large).items():
            shot = build()
            qualities = ["draft", "balanced"] + (["reference"] if with_reference else [])
            for quality in qualities:
                out = folder / f"{shot.stem}_{quality}.usda"
                skintouch.simulate(shot, out, quality=quality, provenance=False)
                result[f"{name} @ {quality}"] = layer_fingerprint(out)
                print(f"{result[f'{name} @ {quality}']}  {name} @ {quality}", flush=True)
    return result


def compare(before: Path, after: Path) -> int:
    """Compare two files of the pytest suites' fingerprints: 1 if a layer differs."""

    def load(path: Path) -> dict[str, list[str]]:
        found: dict[str, list[str]] = {}
        for line in path.read_text().splitlines():
            digest, where = line.split("  ", 1)
            found.setdefault(where, []).append(digest)
        return {where: sorted(digests) for where, digests in found.items()}

    a, b = load(before), load(after)
    differ = [where for where in a if where in b and a[where] != b[where]]
    for where in differ:
        print(f"DIFFERS: {where}")
    print(
        f"{sum(where in b for where in a) - len(differ)} layers identical, {len(differ)} differ;"
        f" {sum(where not in b for where in a)} only before, {sum(where not in a for where in b)}"
        " only after (tests added or removed)"
    )
    return 1 if differ else 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--large", action="store_true", help="also the 1M-vertex skin")
    group = parser.add_mutually_exclusive_group()
    group.add_argument("--save", type=Path, help="write the fingerprints to this file")
    group.add_argument("--check", type=Path, help="compare with fingerprints saved before")
    group.add_argument(
        "--compare",
        type=Path,
        nargs=2,
        metavar=("BEFORE", "AFTER"),
        help="compare two files written by SKINTOUCH_FINGERPRINT (no simulation)",
    )
    args = parser.parse_args(argv)
    if args.compare:
        return compare(*args.compare)
    now = fingerprints(args.large)
    if args.save:
        args.save.write_text("".join(f"{h}  {name}\n" for name, h in now.items()))
    if args.check:
        before = dict(reversed(line.split("  ", 1)) for line in args.check.read_text().splitlines())
        differ = [name for name, h in now.items() if before.get(name) not in (None, h)]
        missing = [name for name in now if name not in before]
        for name in differ:
            print(f"DIFFERS: {name}")
        for name in missing:
            print(f"not in {args.check}: {name}")
        print(f"{len(now) - len(differ) - len(missing)} of {len(now)} layers identical")
        return 1 if differ else 0
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
