"""The ``skintouch`` command.

::

    skintouch simulate INPUT -o OUTPUT [--frames START:END] [--root ROOT.usda] [--material]
                       [--quality draft|balanced|reference] [--iterations N] [--substeps N]
    skintouch plugin-path

Exit codes: 0 success; 2 bad usage (unknown flag, malformed ``--frames``); 3 the input cannot
be simulated (stage, schema, geometry or texture error); 4 the output cannot be written;
130 interrupted (Ctrl-C). Errors are one line on stderr; ``--verbose`` adds the details.
"""

from __future__ import annotations

import argparse
import logging
import sys
import traceback
from collections.abc import Sequence

EXIT_OK = 0
EXIT_USAGE = 2
EXIT_INPUT = 3
EXIT_OUTPUT = 4
EXIT_INTERRUPTED = 130


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="skintouch",
        description="Touch deformation for skinned meshes, as a USD pipeline stage.",
    )
    sub = parser.add_subparsers(dest="command", required=True)
    sim = sub.add_parser(
        "simulate",
        help="simulate a shot and write the override layer",
        description="Read INPUT (never modified), dent every SkinTouchElasticAPI mesh where a"
        " PhysicsCollisionAPI prim presses it, and write the override layer OUTPUT"
        " (usdc, or usda for a .usda path). Sublayer OUTPUT over INPUT to see the result.",
    )
    sim.add_argument("input", help="the shot (any USD file)")
    sim.add_argument("-o", "--output", required=True, help="the override layer to write")
    sim.add_argument(
        "--frames", metavar="START:END", help="inclusive time-code range (default: the stage's)"
    )
    sim.add_argument(
        "--root",
        metavar="ROOT.usda",
        help="also write a root layer that sublayers [OUTPUT, INPUT], to open in usdview",
    )
    sim.add_argument(
        "--quality",
        choices=("draft", "balanced", "reference"),
        default="balanced",
        help="speed-for-accuracy preset (default: balanced; see docs/benchmarks.md)",
    )
    sim.add_argument(
        "--iterations", type=int, default=None, help="advanced: relaxation sweeps per step"
    )
    sim.add_argument("--substeps", type=int, default=None, help="advanced: substeps per frame")
    sim.add_argument(
        "--material",
        action="store_true",
        help="also write and bind a render material (MaterialX mixing the three colour textures"
        " by primvars:skintouch:blend, UsdPreviewSurface on displayColor as the fallback)",
    )
    sim.add_argument(
        "--no-provenance",
        action="store_true",
        help="leave the tool version and settings out of customLayerData",
    )
    sim.add_argument("-v", "--verbose", action="store_true", help="log details and tracebacks")
    sub.add_parser(
        "plugin-path",
        help="print the folder to add to PXR_PLUGINPATH_NAME (for usdview)",
    )
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the CLI; returns the exit code (the console script exits with it)."""
    parser = _parser()
    args = parser.parse_args(argv)
    logging.basicConfig(
        level=logging.INFO if getattr(args, "verbose", False) else logging.WARNING,
        format="skintouch: %(levelname)s: %(message)s",
    )
    import skintouch
    from skintouch.simulate import parse_frames

    if args.command == "plugin-path":
        print(skintouch.plugin_path())
        return EXIT_OK

    try:
        frames = parse_frames(args.frames) if args.frames else None
    except ValueError as error:
        parser.error(str(error))
    for flag in ("iterations", "substeps"):
        value = getattr(args, flag)
        if value is not None and value < 1:
            parser.error(f"--{flag} is {value}; use at least 1")
    try:
        summary = skintouch.simulate(
            args.input,
            args.output,
            frames,
            root=args.root,
            quality=args.quality,
            iterations=args.iterations,
            substeps=args.substeps,
            provenance=not args.no_provenance,
            material=args.material,
        )
    except KeyboardInterrupt:
        print(
            "skintouch: interrupted; the input and any earlier output are untouched",
            file=sys.stderr,
        )
        return EXIT_INTERRUPTED
    except skintouch.OutputError as error:
        _report(error, args.verbose)
        return EXIT_OUTPUT
    except skintouch.SkinTouchError as error:
        _report(error, args.verbose)
        return EXIT_INPUT
    print(summary)
    return EXIT_OK


def _report(error: Exception, verbose: bool) -> None:
    print(f"skintouch: error: {error}", file=sys.stderr)
    if verbose:
        traceback.print_exception(error, file=sys.stderr)


if __name__ == "__main__":
    sys.exit(main())
