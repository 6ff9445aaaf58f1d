"""Registers `mtaps run-osp`: run a folder `mtaps export-osp` wrote in libcosim and write
what `mtaps run` writes for the same scenario.

The folder is untrusted input: orchestrator/osp/vet.py checks it whole (files, sizes,
mtaps-export.json, the system file, the FMUs and their sha256, the initial values, the
events) and stages the checked bytes in a private folder; orchestrator/osp/isolated.py runs
them in a child process (libcosim ends its process on an FMU's error during
initialisation) whose temporary files live in that private folder, removed at the end
whatever happened.

OUT/timeseries.csv goes through orchestrator.run.Recorder and OUT/metrics.json through
orchestrator.metrics.compute_metrics with the evaluation window, band and slew angle the export
recorded in mtaps-export.json, so the files compare with `mtaps run`'s directly (the columns
are the FMUs' outputs: `mtaps run` also records the Exudyn crane's extra outputs, e.g.
crane.gripper_slip). OUT/manifest.json says the run was libcosim's (libcosimpy version, the
sha256 of every file of the folder, the FMUs swapped on purpose). Exit 2 for a folder that is
refused, that libcosim cannot load or whose system fails before its first step is done (a
value an FMU refuses), and without libcosimpy; exit 1 if a later step fails (the rows so far
are written, marked partial) or a [[checks]] entry fails; 130 on Ctrl-C.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import shutil
import sys
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from importlib import metadata
from pathlib import Path
from typing import TYPE_CHECKING

from orchestrator.errors import EXIT_CHECK_FAILED, EXIT_INTERRUPTED, EXIT_OK, UsageError
from orchestrator.fmu_archive import one_line
from orchestrator.osp.child import MAX_STALL_S, STALL_S

if TYPE_CHECKING:
    import numpy as np
    import pandas as pd

    from orchestrator.osp.isolated import ChildOutcome
    from orchestrator.osp.vet import CheckedExport
    from orchestrator.run import Recorder


def _versions() -> dict[str, str]:
    out = {}
    for pkg in ("mtaps", "libcosimpy", "exudyn", "numpy", "pandas"):
        try:
            out[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            out[pkg] = "not installed"
    return out


@contextmanager
def private_folder() -> Iterator[Path]:
    """A new folder only this user can enter (the staged export, the child's TMPDIR, its
    log and results), removed with everything in it at the end."""
    work = Path(tempfile.mkdtemp(prefix="mtaps-run-osp-"))
    try:
        os.chmod(work, 0o700)
        yield work
    finally:
        shutil.rmtree(work, ignore_errors=True)


def _cmd_run_osp(args: argparse.Namespace) -> int:
    import importlib.util

    if importlib.util.find_spec("libcosimpy") is None:
        raise UsageError("needs libcosim (libcosimpy): pip install 'mtaps[osp]'")
    from orchestrator.osp.vet import check_export, stage

    if not (math.isfinite(args.stall_s) and 0 < args.stall_s <= MAX_STALL_S):
        raise UsageError(
            f"--stall-s must be a number in (0, {MAX_STALL_S:g}] s, got {args.stall_s}"
        )
    folder = Path(args.dir)
    out = _out_folder(args, folder)
    with private_folder() as work:
        checked = check_export(folder, args.ssp, args.stop, args.allow_swapped_fmus, work)
        from orchestrator.osp.isolated import run_isolated  # numpy and pandas: after the checks

        staged = stage(checked, work / "export")
        name = checked.info["scenario_name"]
        n_steps = _n_steps(checked, args.stop)
        if n_steps < 1:
            step_s = checked.system.step_ns / 1e9
            raise UsageError(f"--stop {args.stop}: shorter than one step ({step_s} s)")
        bar = _progress(checked, n_steps, name, args.quiet)
        try:
            outcome = run_isolated(
                staged, work, args.stop, args.ssp, bar.observe, stall_s=args.stall_s
            )
        finally:
            bar.close()
        outcome = outcome.in_folder(staged, folder).complete(n_steps)
    _refuse_failed_setup(checked, outcome)
    return _write_results(args, checked, outcome, out, n_steps)


def _n_steps(checked: CheckedExport, stop: float | None) -> int:
    system = checked.system
    end = system.stop if stop is None else min(stop, system.stop)
    return round(end * 1e9 / system.step_ns)


class _Bar:
    """orchestrator.run.Progress fed with steps (the child reports steps, not seconds)."""

    def __init__(self, step_s: float, n_steps: int, name: str, enabled: bool) -> None:
        from orchestrator.run import Progress

        self.step_s = step_s
        self.bar = Progress(n_steps * step_s, name, enabled)

    def observe(self, k: int, _n_steps: int) -> None:
        self.bar.observe(k, k * self.step_s, {})

    def close(self) -> None:
        self.bar.close()


def _progress(checked: CheckedExport, n_steps: int, name: str, quiet: bool) -> _Bar:
    step_s = checked.system.step_ns / 1e9
    return _Bar(step_s, n_steps, name, not quiet and sys.stderr.isatty())


def _refuse_failed_setup(checked: CheckedExport, outcome: ChildOutcome) -> None:
    """A system libcosim could not load, or that failed before its first step was done (an
    FMU refused a value at set-up, or its process ended there): bad input, one line."""
    where = checked.folder / checked.system_name
    if outcome.kind == "load":
        raise UsageError(outcome.error or "libcosim could not load the folder")
    if outcome.kind in ("run", "crash") and outcome.steps_done == 0:
        raise UsageError(f"{where}: libcosim could not set the system up: {outcome.error}")


def _write_results(
    args: argparse.Namespace,
    checked: CheckedExport,
    outcome: ChildOutcome,
    out: Path,
    n_steps: int,
) -> int:
    """OUT/timeseries.csv, manifest.json and (for a whole run) metrics.json; the exit status."""
    try:
        out.mkdir(parents=True, exist_ok=True)
        for stale in ("metrics.json", "timeseries.csv"):  # an earlier run's: not this one's
            (out / stale).unlink(missing_ok=True)
        series = None
        if outcome.frame is not None:
            recorder = _record(outcome.frame, n_steps)
            recorder.write_csv(out / "timeseries.csv")
            series = recorder.series()
        manifest = _manifest(checked, outcome)
        (out / "manifest.json").write_text(json.dumps(manifest, indent=2))
    except OSError as exc:
        raise UsageError(
            f"--out {one_line(out)}: cannot write the results ({exc.strerror or exc})"
        ) from None
    if outcome.error is not None:
        rows = "" if outcome.frame is not None else " (the rows were lost with the process)"
        print(
            f"mtaps run-osp: {checked.folder}: {manifest['error']}; partial results "
            f"({outcome.steps_done} steps){rows} in {out}",
            file=sys.stderr,
        )
        return EXIT_INTERRUPTED if outcome.kind == "interrupted" else EXIT_CHECK_FAILED
    return _report(series or {}, checked.info, checked.checks, out, args.plot)


def _out_folder(args: argparse.Namespace, folder: Path) -> Path:
    """The results folder, after checking --stop and --out (UsageError if either is bad)."""
    if args.stop is not None and not (args.stop > 0 and math.isfinite(args.stop)):
        raise UsageError(f"--stop must be a finite number > 0, got {args.stop}")
    out = Path(args.out)
    shown = one_line(out)
    try:
        if out.exists() and not out.is_dir():
            raise UsageError(f"--out {shown}: exists and is not a folder")
        same = out.resolve() == folder.resolve()
        existing = next(p for p in (out, *out.absolute().parents) if p.exists())
    except (OSError, RuntimeError) as exc:  # RuntimeError: a symlink loop
        raise UsageError(f"--out {shown}: cannot be resolved ({exc})") from None
    if same:
        raise UsageError(f"--out {shown}: is the exported folder; write the results elsewhere")
    if not existing.is_dir() or not os.access(existing, os.W_OK | os.X_OK):
        raise UsageError(
            f"--out {shown}: {one_line(existing)} is not a folder this user can write into"
        )
    return out


def _record(frame: pd.DataFrame, n_steps: int) -> Recorder:
    """The frame in orchestrator.run.Recorder, row by row as `mtaps run` records."""
    from orchestrator.run import Recorder

    recorder = Recorder(n_steps)
    names = [c for c in frame.columns if c != "time"]
    for k, row in enumerate(frame.itertuples(index=False, name=None)):
        recorder.observe(k, row[0], dict(zip(names, row[1:], strict=True)))
    return recorder


def _manifest(checked: CheckedExport, outcome: ChildOutcome) -> dict:
    """OUT/manifest.json: that the run was libcosim's, what it loaded and how far it got."""
    info = checked.info
    step_s = checked.system.step_ns / 1e9
    error, steps_done = outcome.error, outcome.steps_done
    return {
        "ran_in": "libcosim",
        "libcosimpy": _versions()["libcosimpy"],
        "export_folder": str(checked.folder.resolve()),
        "loaded_from": checked.system_name,
        "files": checked.files,
        "loaded_files": sorted(checked.staged),
        "fmus_swapped": checked.swapped,
        "scenario": info.get("scenario"),
        "scenario_name": info["scenario_name"],
        "scenario_sha256": info["scenario_sha256"],
        "paper_ref": info.get("paper_ref"),
        "python": sys.version.split()[0],
        "platform": platform.platform(),
        "packages": _versions(),
        "step_s": step_s,
        "steps_done": steps_done,
        "time_reached_s": round(steps_done * step_s, 9),
        "completed": error is None,
        "partial": error is not None,
        "error": " ".join(str(error).split()) if error is not None else None,
        "error_kind": outcome.kind or None,
    }


def _report(series: dict[str, np.ndarray], info: dict, checks: list, out: Path, plot: bool) -> int:
    """Write OUT/metrics.json (and the figures), print the summary line and the failed
    checks; the exit status."""
    from orchestrator.metrics import compute_metrics, summary_line
    from orchestrator.run import evaluate_checks

    name = info["scenario_name"]
    metrics = compute_metrics(
        series,
        info["window_s"],
        info["band_deg"],
        slew=info["slew_rad"],
        dwell_s=info["stability_dwell_s"],
    )
    (out / "metrics.json").write_text(json.dumps(metrics, indent=2, allow_nan=True))
    if plot:
        from orchestrator.views.plots import plot_run

        plot_run(series, out, name, info["window_s"])
    print(summary_line(name, metrics))
    failed = evaluate_checks(metrics, checks)
    for failure in failed:
        print(f"  check failed: {failure}")
    print(f"results in {out.resolve()}")
    return EXIT_CHECK_FAILED if failed else EXIT_OK


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "run-osp",
        help="run a folder `mtaps export-osp` wrote in libcosim; write `mtaps run`'s files",
        description=(
            "Run DIR, a folder written by `mtaps export-osp`, in libcosim (the Open Simulation "
            "Platform's co-simulation library, through libcosimpy: pip install 'mtaps[osp]'; "
            "no cosim-cli needed) from OspSystemStructure.xml, or with --ssp from "
            "SystemStructure.ssd, with events.yml if there is one, and write what `mtaps run` "
            "writes for the same scenario: OUT/timeseries.csv (every FMU output at every "
            "step), OUT/metrics.json (computed by the same code with the evaluation window "
            "and band recorded in DIR/mtaps-export.json) and OUT/manifest.json (that it ran "
            "in libcosim, the libcosimpy version, the sha256 of every file of DIR), and "
            "print the same summary line, so the two runs compare file by file. DIR is "
            "checked as untrusted input before libcosim sees it: only the files and the XML an "
            "export writes (no DTD or entity), every FMU a plain file of DIR whose sha256 is the "
            "one mtaps-export.json recorded, every initial value within its FMU's range, the "
            "times within a scenario's bounds; libcosim runs a private copy of what was checked "
            "in a child process. Exit 2 for a DIR that is refused, that libcosim cannot load or "
            "whose system fails before its first step, or without libcosimpy; exit 1 if a "
            "later step fails (the rows so far are written, manifest.json marks them partial) "
            "or a [[checks]] entry of the scenario fails."
        ),
    )
    p.add_argument("dir", metavar="DIR", help="a folder `mtaps export-osp SCENARIO DIR` wrote")
    p.add_argument("--out", required=True, metavar="OUT", help="results directory")
    p.add_argument(
        "--stop", type=float, metavar="S", help="stop after S simulated seconds (default: EndTime)"
    )
    p.add_argument(
        "--ssp",
        action="store_true",
        help="load SystemStructure.ssd (SSP 1.0) instead of OspSystemStructure.xml",
    )
    p.add_argument(
        "--allow-swapped-fmus",
        action="store_true",
        help="run FMUs whose sha256 differs from the one mtaps-export.json recorded (you "
        "replaced them on purpose; manifest.json lists them under fmus_swapped)",
    )
    p.add_argument(
        "--stall-s",
        type=float,
        default=STALL_S,
        metavar="S",
        help=f"stop the run (exit 2 before its first step, 1 after) when libcosim reports no "
        f"progress for S seconds: it or an FMU hangs ({STALL_S:g}; a report comes every 100 "
        "steps, our slowest scenario takes under 1 s for them)",
    )
    p.add_argument("--plot", action="store_true", help="also write PNG figures")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_cmd_run_osp, extra="sim")
