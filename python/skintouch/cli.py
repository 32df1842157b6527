"""The ``skintouch`` command.

::

    skintouch simulate INPUT -o OUTPUT [--frames START:END] [--root ROOT.usda] [--material]
                       [--quality draft|balanced|reference] [--iterations N] [--substeps N]
                       [--substep-length FRACTION]
    skintouch check INPUT
    skintouch plugin-path

``check`` answers one question: will ``simulate`` do the right thing? It runs skintouch's
UsdValidation validators (``skintouch.validate``: K in [0, 1], radii and times finite and >= 0,
blend weights on the simplex, lengths that fall back to metres on a stage without
``metersPerUnit``) and usd-core's standard ones, then opens the shot as ``simulate`` does
(geometry, parameters, textures, the pose at every frame), without simulating or writing
anything. It prints one line per problem (the prim, the attribute, how to fix it, the
validator), and exits 3 only for what stops skintouch or makes its result wrong: its own
validators' errors, the shot failing to open, and the errors of the usd-core validators in
``skintouch.validate.ERROR_VALIDATORS`` about the prims skintouch reads. Every other usd-core
finding is a warning; it exits 0 when there is no error.

Exit codes: 0 success; 2 bad usage (unknown flag, malformed, empty or reversed ``--frames``);
3 the input cannot be simulated (stage, schema, geometry or texture error); 4 the output cannot
be written; 130 interrupted (Ctrl-C); 1 an internal error (a bug in skintouch, not in the
input). Errors are one line on stderr; ``--verbose`` adds the details. Warnings (an unsupported
collider, a texture smaller than 2x2, a mesh no collider touches) are logged to stderr and
listed in the summary; they do not fail the run.
"""

from __future__ import annotations

import argparse
import logging
import math
import sys
import traceback
from collections.abc import Sequence

EXIT_OK = 0
EXIT_INTERNAL = 1
EXIT_USAGE = 2
EXIT_INPUT = 3
EXIT_OUTPUT = 4
EXIT_INTERRUPTED = 130


def _parser() -> argparse.ArgumentParser:
    from skintouch.quality import DEFAULT_QUALITY, QUALITIES, fraction_text  # the engine's

    substep_lengths = ", ".join(
        f"{name}: {fraction_text(q.substep_length_fraction)}" for name, q in QUALITIES.items()
    )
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
        choices=tuple(QUALITIES),
        default=DEFAULT_QUALITY,
        help=f"speed-for-accuracy preset (default: {DEFAULT_QUALITY}; see docs/benchmarks.md)",
    )
    sim.add_argument(
        "--iterations", type=int, default=None, help="advanced: relaxation sweeps per step"
    )
    sim.add_argument("--substeps", type=int, default=None, help="advanced: substeps per frame")
    sim.add_argument(
        "--substep-length",
        type=float,
        default=None,
        metavar="FRACTION",
        help="advanced: add substeps so that no collider moves more than FRACTION of the region"
        f" radius in one ({substep_lengths}; 0 adds none). A sliding"
        " collider's worst-vertex error falls about in proportion to it"
        " (docs/benchmarks.md#accuracy)",
    )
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
    check = sub.add_parser(
        "check",
        help="validate a shot without simulating it",
        description="Will simulate do the right thing on INPUT? Run skintouch's validators"
        " and usd-core's standard ones, then open it as simulate does (geometry, parameters,"
        " textures). One line per problem; exit 3 only for what stops skintouch or makes its"
        " result wrong, 0 otherwise (usd-core's findings about what skintouch does not read"
        " are warnings). Nothing is written.",
    )
    check.add_argument("input", help="the shot (any USD file)")
    check.add_argument("-v", "--verbose", action="store_true", help="log details and tracebacks")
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
    from skintouch.frames import parse_frames

    if args.command == "plugin-path":
        print(skintouch.plugin_path())
        return EXIT_OK
    if args.command == "check":
        return _check(args.input, args.verbose)

    try:
        frames = parse_frames(args.frames) if args.frames is not None else None
    except ValueError as error:
        parser.error(str(error))
    if frames is not None and not all(math.isfinite(f) for f in frames):
        parser.error(f"--frames is '{args.frames}'; START and END must be finite numbers")
    for flag in ("iterations", "substeps"):
        value = getattr(args, flag)
        if value is not None and value < 1:
            parser.error(f"--{flag} is {value}; use at least 1")
    if args.substep_length is not None and not (
        math.isfinite(args.substep_length) and args.substep_length >= 0.0
    ):
        parser.error(
            f"--substep-length is {args.substep_length}; use 0 (no added substeps) or a finite"
            " fraction of the region radius, such as 0.125"
        )
    logging.getLogger("skintouch").info("simulating %s into %s", args.input, args.output)
    try:
        summary = skintouch.simulate(
            args.input,
            args.output,
            frames,
            root=args.root,
            quality=args.quality,
            iterations=args.iterations,
            substeps=args.substeps,
            substep_length_fraction=args.substep_length,
            provenance=not args.no_provenance,
            material=args.material,
        )
    except KeyboardInterrupt:
        print(
            "skintouch: interrupted; the input and any earlier output are untouched",
            file=sys.stderr,
        )
        return EXIT_INTERRUPTED
    except skintouch.InternalError as error:
        _report_bug(error, args.verbose)
        return EXIT_INTERNAL
    except skintouch.OutputError as error:
        _report(error, args.verbose)
        return EXIT_OUTPUT
    except skintouch.SkinTouchError as error:
        _report(error, args.verbose)
        return EXIT_INPUT
    except Exception as error:  # a bug, not bad input: still one line, the details on -v
        _report_bug(error, args.verbose)
        return EXIT_INTERNAL
    print(summary)
    return EXIT_OK


def _check(input: str, verbose: bool) -> int:
    from skintouch.errors import InternalError, SkinTouchError
    from skintouch.validate import check

    log = logging.getLogger("skintouch")
    level = log.level
    log.setLevel(logging.ERROR)  # the shot's warnings are printed below, once each
    try:
        problems = check(input)
    except KeyboardInterrupt:
        print("skintouch: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except InternalError as error:
        _report_bug(error, verbose)
        return EXIT_INTERNAL
    except SkinTouchError as error:
        _report(error, verbose)
        return EXIT_INPUT
    except Exception as error:
        _report_bug(error, verbose)
        return EXIT_INTERNAL
    finally:
        log.setLevel(level)
    for problem in problems:
        print(f"{problem.severity}: {problem}")
    errors = sum(p.severity == "error" for p in problems)
    warnings = sum(p.severity == "warning" for p in problems)
    if errors:
        print(
            f"{input}: {errors} error(s), {warnings} warning(s); fix the errors before simulating"
        )
        return EXIT_INPUT
    print(f"{input}: no errors, {warnings} warning(s)")
    return EXIT_OK


def _report_bug(error: Exception, verbose: bool) -> None:
    print(
        f"skintouch: internal error: {type(error).__name__}: {error}; this is a bug in"
        " skintouch, please report it with the output of --verbose",
        file=sys.stderr,
    )
    if verbose:
        traceback.print_exception(error, file=sys.stderr)


def _report(error: Exception, verbose: bool) -> None:
    print(f"skintouch: error: {error}", file=sys.stderr)
    if verbose:
        traceback.print_exception(error, file=sys.stderr)


if __name__ == "__main__":
    sys.exit(main())
