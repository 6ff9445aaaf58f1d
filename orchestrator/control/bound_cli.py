"""Registers `mtaps bound` (orchestrator/control/bound.py) with the `mtaps` parser."""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import Any

from orchestrator.errors import EXIT_OK, UsageError


def _parse_sets(items: list[str]) -> dict[str, str]:
    """--set KEY=VALUE items as a dict (values as given: the bound checks them)."""
    out: dict[str, str] = {}
    for item in items or []:
        key, sep, value = item.partition("=")
        if not sep or not key.strip() or not value.strip():
            raise UsageError(f"--set {item!r}: must be KEY=VALUE")
        out[key.strip()] = value.strip()
    return out


def _check_args(args: argparse.Namespace) -> None:
    """The options' own values: one UsageError line each."""
    if args.control_dt is not None and not (math.isfinite(args.control_dt) and args.control_dt > 0):
        raise UsageError(f"--control-dt must be finite and > 0, got {args.control_dt}")
    if args.out is not None and Path(args.out).exists() and not Path(args.out).is_dir():
        raise UsageError(f"--out {args.out}: exists and is not a directory")
    if args.max_offset_deg is not None and not (
        math.isfinite(args.max_offset_deg) and args.max_offset_deg >= 0
    ):
        raise UsageError(f"--max-offset-deg must be finite and >= 0, got {args.max_offset_deg}")
    if args.warmup_s is not None and not (math.isfinite(args.warmup_s) and args.warmup_s >= 0):
        raise UsageError(f"--warmup-s must be finite and >= 0, got {args.warmup_s}")


def _read(path: str, fmu_dir: str) -> Any:
    """The scenario file, read once (ScenarioError: a UsageError with its problems)."""
    from orchestrator.scenario.reader import ScenarioError, load_scenario

    try:
        return load_scenario(path, fmu_dir)
    except ScenarioError as exc:
        raise UsageError(str(exc)) from None


def _is_clairvoyant(args: argparse.Namespace, sc: Any, overrides: dict[str, str]) -> bool:
    """The clairvoyant bound for an irregular sea (unless ship.preset makes it regular) or
    with --clairvoyant; its own options are refused for the periodic one."""
    irregular = getattr(sc, "sea", None) is not None and "ship.preset" not in overrides
    clairvoyant = bool(args.clairvoyant or irregular)
    if not clairvoyant:
        for flag, value in (("--warmup-s", args.warmup_s), ("--start", args.start)):
            if value is not None:
                raise UsageError(
                    f"{flag}: only for the clairvoyant bound (an irregular sea, or "
                    "--clairvoyant); this sea is regular and gets the periodic bound"
                )
    return clairvoyant


def _compute(
    args: argparse.Namespace, sc: Any, overrides: dict[str, str], clairvoyant: bool
) -> Any:
    """The bound's result (periodic or clairvoyant), BoundError as it is."""
    if clairvoyant:
        from orchestrator.control.clairvoyant import HorizonSettings, compute_clairvoyant

        settings = HorizonSettings(
            max_offset_deg=args.max_offset_deg,
            warmup_s=args.warmup_s,
            start=args.start or "run",
            verbose=args.verbose,
            **({} if args.control_dt is None else {"control_dt": args.control_dt}),
        )
        return compute_clairvoyant(
            sc, overrides, reference=args.reference, settings=settings, fmu_dir=args.fmus
        )
    from orchestrator.control.bound import LPSettings, compute_bound

    settings = LPSettings(
        max_offset_deg=args.max_offset_deg,
        verbose=args.verbose,
        **({} if args.control_dt is None else {"control_dt": args.control_dt}),
    )
    return compute_bound(
        sc, overrides, reference=args.reference, settings=settings, fmu_dir=args.fmus
    )


def _cmd_bound(args: argparse.Namespace) -> int:
    from orchestrator.control import bound, clairvoyant_report

    overrides = _parse_sets(args.set)
    _check_args(args)
    sc = _read(args.scenario, args.fmus)
    kind = _is_clairvoyant(args, sc, overrides)
    try:
        result = _compute(args, sc, overrides, kind)
    except bound.BoundError as exc:
        text = str(exc)
        where = "" if text.startswith((args.scenario, str(sc.path))) else f"{args.scenario}: "
        raise UsageError(where + text) from None
    text = (
        result.to_json()
        if args.format == "json"
        else (clairvoyant_report if kind else bound).format_md(result)
    )
    print(text)
    if args.out is not None:
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        (out / "bound.json").write_text(result.to_json() + "\n")
        print(f"bound in {(out / 'bound.json').resolve()}", file=sys.stderr)
    return EXIT_OK


def _clairvoyant_arguments(p: argparse.ArgumentParser) -> None:
    """The clairvoyant bound's own options (refused for the periodic one)."""
    p.add_argument(
        "--clairvoyant",
        action="store_true",
        help="the clairvoyant (finite-horizon) bound also for a regular sea",
    )
    p.add_argument(
        "--warmup-s",
        type=float,
        default=None,
        metavar="S",
        help="clairvoyant: the horizon before the evaluation window (default: all of the run "
        "before it, so the LP starts where the run starts)",
    )
    p.add_argument(
        "--start",
        choices=("run", "rest", "free"),
        default=None,
        help="clairvoyant: the state at the horizon's start: the run's (its initial angles, "
        "at rest; default), at rest at the pretension equilibrium, or free (the LP's choice: "
        "a ceiling whatever came before)",
    )


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "bound",
        help="the best average reduction any controller can reach inside the tension bands",
        description=(
            "A regular sea: the periodic steady state optimum of the scenario's ship motion on "
            "the linear plant (exudyn_model/linear.py). An irregular sea (or --clairvoyant): "
            "the clairvoyant bound, the best any controller could do over the scenario's "
            "evaluation window knowing the whole realised ship record (the scenario's seed) "
            "in advance, after a warm-up. Both keep every tagline command and tension inside "
            "[F_s - delta, F_s + delta] with the winch lag and rate limit, as a linear "
            "programme (scipy HiGHS), and print per angle the uncontrolled, pretension-only "
            "and bound half peak-to-peak, the reduction, the optimum's offset and peak (the "
            "clairvoyant one also rms), and per tagline the time at a band edge. Exit 2 for "
            "an unknown key, a bad value, a regular motion that is not periodic, or an option "
            "of the other bound."
        ),
    )
    p.add_argument("scenario", help="scenario TOML file, e.g. scenarios/paper/table5_...toml")
    p.add_argument(
        "--set",
        action="append",
        metavar="KEY=VALUE",
        help="what-if, repeatable: hook.tagline_drop, hook.platform_half_width, hoist.length "
        "or any crane parameter by name; delta_1..4, F_s_1..4, band_scale; ship.preset; a "
        "regular sea: ship.roll_period, ship.roll_amplitude_deg, ... (pitch likewise); an "
        "irregular sea: ship.seed (another realisation)",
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
        default=None,
        metavar="S",
        help="spacing of the command samples (linearly interpolated), default 0.2 s; the "
        "clairvoyant bound's must be a whole number of the run's steps, at most 1 s",
    )
    p.add_argument(
        "--max-offset-deg",
        type=float,
        default=None,
        metavar="X",
        help="positioning: also hold the mean of theta1 and psi1 over the period (periodic) or "
        "the window (clairvoyant) (crane frame, operating point included) within +-X deg, as "
        "the positioning controller must (default: no constraint on the offset)",
    )
    _clairvoyant_arguments(p)
    p.add_argument("--verbose", action="store_true", help="print each LP round")
    p.add_argument(
        "--fmus", default="build/fmus", metavar="DIR", help="the built FMUs (default build/fmus)"
    )
    p.set_defaults(func=_cmd_bound, extra="sim")
