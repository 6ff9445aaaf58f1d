"""The ``mtaps`` command line.

Exit status: 0 success, 1 a check failed, 2 bad input or a missing tool (one clear message,
no traceback).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

EXIT_OK, EXIT_CHECK_FAILED, EXIT_USAGE = 0, 1, 2


class UsageError(Exception):
    """Bad input from the user: reported in one line with exit status 2."""


def _cmd_build_fmus(args: argparse.Namespace) -> int:
    from fmus.build import BuildError, build_all

    try:
        built = build_all(Path(args.out))
    except BuildError as exc:
        raise UsageError(str(exc)) from exc
    for fmu in built:
        print(f"{fmu.name:16s} -> {fmu.path}  (sha256 {fmu.sha256[:16]}…, GUID {fmu.guid})")
    print(f"{len(built)} FMUs in {Path(args.out).resolve()}")
    return EXIT_OK


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="mtaps",
        description=(
            "Co-simulation toolkit for an offshore crane's Multi-Tagline Anti-swing And "
            "Positioning System (MTAPS): FMI 2.0 controller and ship-motion FMUs built from C, "
            "an Exudyn crane model, and an orchestrator that steps them together."
        ),
        epilog="Exit status: 0 success, 1 a check failed, 2 bad input. "
        "Run 'mtaps COMMAND --help' for each command.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True

    p = sub.add_parser(
        "build-fmus",
        help="compile MtapsController.fmu and ShipMotion.fmu from their C sources",
        description=(
            "Generate modelDescription.xml and the C value-reference header from each FMU's "
            "variables.toml, compile the binary with fmpy.build (CMake and a C compiler, "
            "warnings as errors, libm linked) and zip the FMU with its sources inside, so any "
            "FMI 2.0 tool can load or rebuild it. The same sources give byte-identical FMUs."
        ),
    )
    p.add_argument(
        "--out",
        default="build/fmus",
        metavar="DIR",
        help="directory for the .fmu files (default: build/fmus)",
    )
    p.set_defaults(func=_cmd_build_fmus)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except UsageError as exc:
        print(f"mtaps {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print(f"mtaps {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
