"""The ``mtaps`` command line.

Exit status (orchestrator.errors): 0 success, 1 a check failed (or, for `mtaps run`, a valid
scenario's simulation failed during a step), 2 bad input or a missing tool (one clear message,
no traceback), 130 interrupted (results so far written, marked partial).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from orchestrator.errors import (
    EXIT_CHECK_FAILED,
    EXIT_INTERRUPTED,
    EXIT_OK,
    EXIT_USAGE,
    UsageError,
)

#: The simulation extra (pyproject.toml: mtaps[sim]) by import name. The base install is the rig
#: PC's (`mtaps gateway`, `mtaps keygen`, `mtaps build-fmus`); a command whose parser sets
#: extra="sim" (run, tables, sweep, bound, design-controller, validate, rig-sim) needs these.
#: Building the parser imports none of them: every command imports its work when it runs.
SIM_MODULES = (
    "exudyn",
    "pandas",
    "matplotlib",
    "scipy",
    "control",
    "tqdm",
    "pymodbus",
    "fmu_manipulation_toolbox",
    "pythonfmu",
)


def missing_extra(extra: str | None) -> list[str]:
    """The modules of an extra ("sim") that are not installed (found without importing)."""
    import importlib.util

    if extra != "sim":
        return []
    return [m for m in SIM_MODULES if importlib.util.find_spec(m) is None]


def _cmd_build_fmus(args: argparse.Namespace) -> int:
    from fmus.build import BuildError, build_all

    out = Path(args.out)
    try:
        built = build_all(out)
        # Crane.fmu wraps the Exudyn crane (pythonfmu): it needs mtaps[sim]. The rig PC's base
        # install builds the C FMUs only and says so; with [sim] a failed build is an error.
        missing = missing_extra("sim")
        if missing:
            print(f"Crane.fmu skipped: needs mtaps[sim] ({', '.join(missing)} not installed)")
        else:
            from fmus.crane.build import build_crane_fmu

            built.append(build_crane_fmu(out))
    except BuildError as exc:
        raise UsageError(str(exc)) from exc
    for fmu in built:
        print(
            f"{fmu.name:16s} FMI {fmu.fmi_version} -> {fmu.path}  "
            f"(sha256 {fmu.sha256[:16]}…, GUID {fmu.guid})"
        )
    print(f"{len(built)} FMUs in {out.resolve()} (the FMI 3.0 builds in fmi3/)")
    return EXIT_OK


def _cmd_run(args: argparse.Namespace) -> int:
    from orchestrator.metrics import summary_line
    from orchestrator.run import run_scenario
    from orchestrator.scenario.reader import ScenarioError, load_scenario

    scenarios = []
    problems = []
    for path in args.scenario:
        try:
            scenarios.append(load_scenario(path, args.fmus))
        except ScenarioError as exc:
            problems.extend(str(exc).splitlines())
    problems.extend(_duplicate_names(scenarios) if len(scenarios) > 1 else [])
    if problems:
        raise UsageError("invalid scenario:\n  " + "\n  ".join(problems))
    if args.stop is not None and not (args.stop > 0 and args.stop < float("inf")):
        raise UsageError(f"--stop must be a finite number > 0, got {args.stop}")
    out = Path(args.out)
    status = EXIT_OK
    results = {}
    for sc in scenarios:
        target = out if len(scenarios) == 1 else out / sc.name
        res = run_scenario(
            sc,
            target,
            stop=args.stop,
            plot=args.plot,
            progress=not args.quiet and sys.stderr.isatty(),
            record_geometry=args.record_geometry,
            show=args.show,
        )
        if res.error is not None:
            print(
                f"mtaps run: {sc.path}: {res.error}; partial results ({res.steps_done} steps) "
                f"in {target}",
                file=sys.stderr,
            )
            if res.error_kind == "interrupted":
                return EXIT_INTERRUPTED
            status = max(status, EXIT_USAGE if res.setup_failed else EXIT_CHECK_FAILED)
            continue
        print(summary_line(sc.name, res.metrics))
        for failure in res.failed_checks:
            print(f"  check failed: {failure}")
        if res.failed_checks:
            status = max(status, EXIT_CHECK_FAILED)
        results[sc.name] = target
    if args.plot and len(results) > 1:
        from orchestrator.views.plots import plot_compare

        plot_compare(results, out)
    print(f"results in {out.resolve()}")
    return status


def _duplicate_names(scenarios: list) -> list[str]:
    """Scenarios of one run that would share a results folder DIR/<name> (compared without
    case, as a case-insensitive file system would)."""
    seen: dict[str, object] = {}
    out = []
    for sc in scenarios:
        first = seen.setdefault(sc.name.casefold(), sc)
        if first is not sc:
            out.append(
                f"{sc.path}: name: {sc.name!r} is also the name of {first.path}; each scenario "
                "of one run needs its own name (its results folder)"
            )
    return out


def _cmd_tables(args: argparse.Namespace) -> int:
    from orchestrator import tables
    from orchestrator.scenario.reader import ScenarioError
    from orchestrator.views.plots import plot_compare

    if args.workers < 1:
        raise UsageError(f"--workers must be >= 1, got {args.workers}")
    try:
        scenarios = tables.paper_scenarios(Path(args.scenarios), Path(args.fmus))
    except ScenarioError as exc:
        raise UsageError(f"invalid paper scenario:\n  {exc}") from exc
    if not scenarios:
        raise UsageError(f"no paper scenarios (with a [paper] table) in {args.scenarios}")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    results = tables.run_all(
        scenarios,
        out / "runs",
        args.workers,
        progress=sys.stderr.isatty(),
        scheduler=args.scheduler,
    )
    bounds = _table_bounds(scenarios, Path(args.fmus), args.workers) if args.bound else None
    table = tables.compare(scenarios, results, tables.load_paper(), bounds)
    deviations = tables.load_deviations(Path(args.scenarios).parent / "known_deviations.toml")
    text = {
        "md": lambda: tables.format_md(table, results, deviations),
        "csv": lambda: tables.format_csv(table),
        "json": lambda: tables.format_json(table),
    }[args.format]()
    print(text)
    (out / f"tables.{args.format}").write_text(text + "\n")
    by_case: dict[tuple, dict[str, Path]] = {}
    for sc in scenarios:
        if isinstance(results.get(sc.name), dict):
            key = (sc.paper["table"], sc.paper["case"])
            by_case.setdefault(key, {})[sc.paper["column"]] = out / "runs" / sc.name
    for (_number, case), dirs in by_case.items():  # Table 3 is drawn against Table 2's baseline
        if "without" not in dirs and "without" in by_case.get((2, case), {}):
            dirs["without"] = by_case[(2, case)]["without"]
    for (number, case), dirs in sorted(by_case.items()):
        if len(dirs) > 1:
            target = out / f"table{number}_{case}"
            target.mkdir(exist_ok=True)
            plot_compare(dirs, target)
    failed = [n for n, r in results.items() if isinstance(r, str)]
    return EXIT_CHECK_FAILED if failed else EXIT_OK


def _bound_of(path: str, fmu_dir: str) -> dict[str, dict[str, float]]:
    """One case's bound as table statistics per angle (runs in a worker process)."""
    from orchestrator.control.bound import LPSettings, compute_bound

    result = compute_bound(path, {}, settings=LPSettings(control_dt=0.4), fmu_dir=fmu_dir)
    return {
        a: {"amplitude": e["bound_deg"], "mean": e["mean_deg"], "max_abs": e["max_abs_deg"]}
        for a, e in result.summary["angles"].items()
    }


def _table_bounds(scenarios: list, fmu_dir: Path, workers: int) -> dict:
    """The bound (`mtaps bound`, 0.4 s command samples) of every case that has a positioning
    scenario, on that scenario's plant and bands: {(table, case): {angle: statistics}}."""
    from concurrent.futures import ProcessPoolExecutor

    from orchestrator.control.bound import BoundError

    picks = {
        (sc.paper["table"], sc.paper["case"]): str(sc.path)
        for sc in scenarios
        if sc.paper["column"] == "positioning"
    }
    out: dict = {}
    with ProcessPoolExecutor(max_workers=workers) as pool:
        futures = {key: pool.submit(_bound_of, path, str(fmu_dir)) for key, path in picks.items()}
        for key, future in sorted(futures.items()):
            try:
                out[key] = future.result()
            except BoundError as exc:  # a case without a periodic sea: no bound, say why
                print(f"mtaps tables: no bound for table {key[0]} {key[1]}: {exc}", file=sys.stderr)
    return out


def _cmd_sweep(args: argparse.Namespace) -> int:
    from orchestrator.sweep import SweepError, load_sweep, run_sweep

    if args.workers < 1:
        raise UsageError(f"--workers must be >= 1, got {args.workers}")
    try:
        sweep = load_sweep(args.sweep)
    except SweepError as exc:
        raise UsageError(f"invalid sweep:\n  {exc}") from exc
    rows = run_sweep(
        sweep,
        Path(args.out),
        Path(args.fmus),
        args.workers,
        args.scheduler,
        show_progress=sys.stderr.isatty(),
    )
    failed = [r for r in rows if r["error"]]
    for r in failed:
        params = ", ".join(
            f"{k}={v}"
            for k, v in r.items()
            if k not in ("point", "error") and "." in k and k in sweep.points[0]
        )
        print(f"point {r['point']} ({params}) failed: {r['error']}", file=sys.stderr)
    print(
        f"{len(rows) - len(failed)} of {len(rows)} points ran; table in "
        f"{Path(args.out).resolve() / 'sweep.csv'}"
    )
    return EXIT_CHECK_FAILED if failed else EXIT_OK


def _add_fmus_option(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--fmus",
        default="build/fmus",
        metavar="DIR",
        help="where the built FMUs are (default: build/fmus)",
    )


def _add_cluster_options(p: argparse.ArgumentParser) -> None:
    """--workers and --scheduler: where the runs go (sweep engine, Dask)."""
    p.add_argument(
        "--workers",
        type=int,
        default=2,
        metavar="N",
        help="LocalCluster worker processes (ignored with --scheduler)",
    )
    p.add_argument(
        "--scheduler", metavar="ADDR", help="an existing Dask scheduler, e.g. tcp://127.0.0.1:8786"
    )


def _add_build_fmus(sub: argparse._SubParsersAction) -> None:
    """`mtaps build-fmus`: build every FMU into a directory."""
    p = sub.add_parser(
        "build-fmus",
        help="build ShipMotion, MtapsController, MtapsPositioner (FMI 2.0 and 3.0) and Crane.fmu",
        description=(
            "Generate modelDescription.xml and the C value-reference header from each C FMU's "
            "variables.toml, compile the binary with fmpy.build (CMake and a C compiler, "
            "warnings as errors, libm linked) and zip the FMU with its sources inside, so any "
            "FMI tool can load or rebuild it: FMI 2.0 builds in DIR, FMI 3.0 builds of the "
            "same sources in DIR/fmi3. With mtaps[sim] installed, also Crane.fmu: the Exudyn "
            "crane as an FMI 2.0 co-simulation FMU (pythonfmu; it needs a Python 3.11 with "
            "exudyn and numpy in the host, see the README). The same sources give "
            "byte-identical FMUs."
        ),
    )
    p.add_argument(
        "--out",
        default="build/fmus",
        metavar="DIR",
        help="directory for the .fmu files (default: build/fmus)",
    )
    p.set_defaults(func=_cmd_build_fmus)


def _add_run(sub: argparse._SubParsersAction) -> None:
    """`mtaps run`: run scenarios and write their results."""
    p = sub.add_parser(
        "run",
        help="run co-simulation scenarios (ship FMU + Exudyn crane + controller FMU)",
        description=(
            "Step ShipMotion.fmu, the Exudyn crane and MtapsController.fmu together as the "
            "scenario file says, and write DIR/timeseries.csv (every signal), "
            "DIR/metrics.json (swing amplitudes, projected areas, tensions, stability time) and "
            "DIR/manifest.json (scenario hash, git commit, FMU sha256, versions). Several "
            "scenarios go to DIR/<name>/ each and, with --plot, are drawn together (e.g. "
            "without and with control). Exit 2 for an invalid scenario (nothing runs) or values "
            "a component refuses at set-up or in an event; exit 1 if a [[checks]] entry fails "
            "or the simulation fails during a step. A failed or interrupted run still writes "
            "its results so far; manifest.json marks them partial."
        ),
    )
    p.add_argument("scenario", nargs="+", help="scenario TOML file(s), e.g. scenarios/rig/...")
    p.add_argument("--out", required=True, metavar="DIR", help="results directory")
    p.add_argument("--plot", action="store_true", help="also write PNG figures")
    p.add_argument("--stop", type=float, metavar="S", help="stop after S simulated seconds")
    _add_fmus_option(p)
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument(
        "--record-geometry",
        action="store_true",
        help="also write DIR/geometry.csv (jib, rope, taglines, hook/ASPD, beam in the inertial "
        "frame, every step) for `mtaps animate`",
    )
    p.add_argument(
        "--show",
        action="store_true",
        help="watch the plant in Exudyn's renderer at real time (needs a display; without one "
        "it says so and runs on)",
    )
    p.set_defaults(func=_cmd_run, extra="sim")


def _add_tables(sub: argparse._SubParsersAction) -> None:
    """`mtaps tables`: the paper scenarios beside the paper's tables."""
    p = sub.add_parser(
        "tables",
        help="run the paper scenarios and print our tables beside the paper's",
        description=(
            "Run every scenario under scenarios/paper/ (in parallel on Dask, through the sweep "
            "engine), then "
            "print per table cell the paper's swing amplitude, ours and the difference, and "
            "per case the pendulum reduction ratios, their average and the projected-area "
            "reduction, the paper's beside ours. Writes DIR/tables.FORMAT, each run under "
            "DIR/runs/, and without-vs-with figures per case."
        ),
    )
    p.add_argument(
        "--format",
        choices=("md", "csv", "json"),
        default="md",
        help="printed and written format (default: md, Markdown tables)",
    )
    p.add_argument(
        "--out",
        default="results/tables",
        metavar="DIR",
        help="results directory (default: results/tables)",
    )
    _add_cluster_options(p)
    p.add_argument(
        "--scenarios",
        default="scenarios/paper",
        metavar="DIR",
        help="where the paper scenarios are (default: scenarios/paper)",
    )
    _add_fmus_option(p)
    p.add_argument(
        "--bound",
        action="store_true",
        help="also compute `mtaps bound` (the best average reduction any controller reaches "
        "inside the bands) for every case with a positioning scenario and show it as a "
        "column; adds about a minute per full-scale case",
    )
    p.set_defaults(func=_cmd_tables, extra="sim")


def _add_sweep(sub: argparse._SubParsersAction) -> None:
    """`mtaps sweep`: a parameter sweep on Dask."""
    p = sub.add_parser(
        "sweep",
        help="run a parameter sweep of a scenario on Dask",
        description=(
            "Vary a base scenario's parameters (a grid and/or a list of points, dotted paths "
            "such as plant.params.hoist.length or controller.mode) and run every point on a "
            "Dask cluster: a LocalCluster of worker processes by default, or an existing one "
            "with --scheduler tcp://host:port. Writes DIR/sweep.csv (parameters and metrics per "
            "point, or the error of a failed point) and DIR/sweep.png; exit 1 if a point failed."
        ),
    )
    p.add_argument("sweep", help="sweep TOML file, e.g. scenarios/sweeps/rig_hoist_length.toml")
    p.add_argument("--out", required=True, metavar="DIR", help="results directory")
    _add_cluster_options(p)
    _add_fmus_option(p)
    p.set_defaults(func=_cmd_sweep, extra="sim")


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
    _add_build_fmus(sub)
    _add_run(sub)
    _add_tables(sub)
    _add_sweep(sub)

    from gateway.commands import add_commands  # validate, gateway, rig-sim (the rig side)

    add_commands(sub)
    from orchestrator.control import bound_cli, design_cli
    from orchestrator.operability import cli as operability_cli
    from orchestrator.osp import export_cli, run_cli
    from orchestrator.views import animate_cli

    # bound, design-controller, export-osp, run-osp, operability, animate (in --help's order)
    for command in (bound_cli, design_cli, export_cli, run_cli, operability_cli, animate_cli):
        command.add_parser(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        missing = missing_extra(getattr(args, "extra", None))
        if missing:
            raise UsageError(
                f"needs the simulation parts: install mtaps[sim] ({', '.join(missing)} missing)"
            )
        return args.func(args)
    except UsageError as exc:
        print(f"mtaps {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print(f"mtaps {args.command}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except BrokenPipeError:  # output piped into `head` and the like
        sys.stderr.close()
        return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
