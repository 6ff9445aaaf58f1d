"""Registers `mtaps bound` (orchestrator/control/bound.py) with the `mtaps` parser."""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from orchestrator.errors import EXIT_OK, UsageError


def _parse_sets(items: list[str]) -> dict[str, str]:

    out: dict[str, str] = {}
    for item in items or []:
        key, sep, value = item.partition("=")
        if not sep or not key.strip() or not value.strip():
            raise UsageError(f"--set {item!r}: must be KEY=VALUE")
        out[key.strip()] = value.strip()
    return out


def _cmd_bound(args: argparse.Namespace) -> int:
    from orchestrator.control.bound import BoundError, LPSettings, compute_bound, format_md

    overrides = _parse_sets(args.set)
    if not args.control_dt > 0:
        raise UsageError(f"--control-dt must be > 0, got {args.control_dt}")
    if args.out is not None and Path(args.out).exists() and not Path(args.out).is_dir():
        raise UsageError(f"--out {args.out}: exists and is not a directory")
    if args.max_offset_deg is not None and not (
        math.isfinite(args.max_offset_deg) and args.max_offset_deg >= 0
    ):
        raise UsageError(f"--max-offset-deg must be finite and >= 0, got {args.max_offset_deg}")
    settings = LPSettings(
        control_dt=args.control_dt, max_offset_deg=args.max_offset_deg, verbose=args.verbose
    )
    try:
        result = compute_bound(
            args.scenario,
            overrides,
            reference=args.reference,
            settings=settings,
            fmu_dir=args.fmus,
        )
    except BoundError as exc:
        text = str(exc)
        where = "" if text.startswith(args.scenario) else f"{args.scenario}: "
        raise UsageError(where + text) from None
    text = result.to_json() if args.format == "json" else format_md(result)
    print(text)
    if args.out is not None:
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        (out / "bound.json").write_text(result.to_json() + "\n")
        print(f"bound in {(out / 'bound.json').resolve()}", file=sys.stderr)
    return EXIT_OK


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "bound",
        help="the best average reduction any controller can reach inside the tension bands",
        description=(
            "Solve the periodic steady state optimum of the scenario's ship motion on the linear "
            "plant (exudyn_model/linear.py) with every tagline command and tension inside "
            "[F_s - delta, F_s + delta] and the winch lag and rate limit included, as a linear "
            "programme (scipy HiGHS). Prints per angle the uncontrolled, pretension-only and "
            "bound half peak-to-peak, the reduction, the optimum's offset and peak, and per "
            "tagline the time at a band edge. Exit 2 for an unknown key, a bad value or a ship "
            "motion that is not periodic."
        ),
    )
    p.add_argument("scenario", help="scenario TOML file, e.g. scenarios/paper/table5_...toml")
    p.add_argument(
        "--set",
        action="append",
        metavar="KEY=VALUE",
        help="what-if, repeatable: hook.tagline_drop, hook.platform_half_width, hoist.length "
        "or any crane parameter by name; delta_1..4, F_s_1..4, band_scale; ship.preset, "
        "ship.roll_period, ship.roll_amplitude_deg, ... (pitch likewise)",
    )
    p.add_argument("--format", choices=("md", "json"), default="md", help="output (default md)")
    p.add_argument("--out", metavar="DIR", help="also write DIR/bound.json")
    p.add_argument(
        "--reference",
        choices=("exudyn", "linear"),
        default="exudyn",
        help="uncontrolled denominator: the Exudyn run with the taglines detached (default, "
        "as the tables) or the linear model's",
    )
    p.add_argument(
        "--control-dt",
        type=float,
        default=0.2,
        metavar="S",
        help="spacing of the command samples (linearly interpolated), default 0.2 s",
    )
    p.add_argument(
        "--max-offset-deg",
        type=float,
        default=None,
        metavar="X",
        help="positioning: also hold the mean over the period of theta1 and psi1 (crane frame, "
        "operating point included) within +-X deg, as the positioning controller must "
        "(default: no constraint on the offset)",
    )
    p.add_argument("--verbose", action="store_true", help="print each LP round")
    p.add_argument(
        "--fmus", default="build/fmus", metavar="DIR", help="the built FMUs (default build/fmus)"
    )
    p.set_defaults(func=_cmd_bound, extra="sim")
