"""Registers `mtaps run-osp`: run a folder `mtaps export-osp` wrote in libcosim
(orchestrator/osp/run.py) and write what `mtaps run` writes for the same scenario.

OUT/timeseries.csv goes through orchestrator.run.Recorder and OUT/metrics.json through
orchestrator.metrics.compute_metrics with the evaluation window, band and slew angle the export
recorded in mtaps-export.json, so the files compare with `mtaps run`'s directly (the columns
are the FMUs' outputs: `mtaps run` also records the Exudyn crane's extra outputs, e.g.
crane.gripper_slip). OUT/manifest.json says the run was libcosim's (libcosimpy version, the
sha256 of every file of the folder). Exit 2 for a folder that is missing, not an export or
that libcosim cannot load, and without libcosimpy; exit 1 if a step fails (the rows so far
are written, marked partial) or a [[checks]] entry fails; 130 on Ctrl-C.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import platform
import sys
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path
from typing import TYPE_CHECKING

from orchestrator.errors import EXIT_CHECK_FAILED, EXIT_INTERRUPTED, EXIT_OK, UsageError

if TYPE_CHECKING:
    import numpy as np
    import pandas as pd

    from orchestrator.osp.run import ExportedRun
    from orchestrator.run import Recorder

#: mtaps-export.json keys run-osp reads, with their types
_INFO_KEYS = {
    "scenario_name": str,
    "scenario_sha256": str,
    "window_s": (int, float),
    "band_deg": (int, float),
    "stability_dwell_s": (int, float),
    "slew_rad": (int, float),
    "checks": list,
}


def read_export_info(folder: Path, ssp: bool) -> dict:
    """The folder's mtaps-export.json, after checking the folder is an export (one line
    UsageError naming what is missing)."""
    from orchestrator.osp.export_osp import EXPORT_INFO_FILE, OSP_FILE
    from orchestrator.osp.export_ssp import SSD_FILE

    if not folder.is_dir():
        raise UsageError(
            f"{folder}: no such folder (write one with `mtaps export-osp SCENARIO DIR`)"
        )
    for name in (OSP_FILE, SSD_FILE) if ssp else (OSP_FILE,):
        if not (folder / name).is_file():
            raise UsageError(
                f"{folder}: no {name}: not a folder `mtaps export-osp` wrote "
                "(write one with `mtaps export-osp SCENARIO DIR`)"
            )
    path = folder / EXPORT_INFO_FILE
    if not path.is_file():
        raise UsageError(
            f"{folder}: no {EXPORT_INFO_FILE} (the evaluation window and band the metrics need): "
            "export the scenario again with `mtaps export-osp`"
        )
    try:
        info = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise UsageError(f"{path}: not readable JSON ({' '.join(str(exc).split())})") from None
    if not isinstance(info, dict):
        raise UsageError(f"{path}: not an object")
    for key, kind in _INFO_KEYS.items():
        value = info.get(key)
        if not isinstance(value, kind) or isinstance(value, bool):
            raise UsageError(f"{path}: {key} missing or not a {_type_name(kind)}")
    if not (math.isfinite(info["window_s"]) and info["window_s"] > 0):
        raise UsageError(f"{path}: window_s must be > 0, got {info['window_s']}")
    return info


def _type_name(kind: type | tuple[type, ...]) -> str:
    return "number" if isinstance(kind, tuple) else {str: "string", list: "list"}[kind]


def _checks(info: dict, path: Path) -> list:
    from orchestrator.system import Check

    try:
        return [Check(c["metric"], c.get("min"), c.get("max")) for c in info["checks"]]
    except (TypeError, KeyError, AttributeError):
        raise UsageError(f"{path}: checks: each needs a metric (and min and/or max)") from None


def folder_sha256(folder: Path) -> dict[str, str]:
    """sha256 of every file in the folder, by name (what libcosim loaded)."""
    return {
        p.name: hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(folder.iterdir())
        if p.is_file()
    }


def _versions() -> dict[str, str]:
    out = {}
    for pkg in ("mtaps", "libcosimpy", "exudyn", "numpy", "pandas"):
        try:
            out[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            out[pkg] = "not installed"
    return out


def _record(frame: pd.DataFrame, n_steps: int) -> Recorder:
    """The frame in orchestrator.run.Recorder, row by row as `mtaps run` records."""
    from orchestrator.run import Recorder

    recorder = Recorder(n_steps)
    names = [c for c in frame.columns if c != "time"]
    for k, row in enumerate(frame.itertuples(index=False, name=None)):
        recorder.observe(k, row[0], dict(zip(names, row[1:], strict=True)))
    return recorder


@dataclass(frozen=True)
class _Outcome:
    """What a libcosim run gave: the rows it recorded and the error that stopped it (None if
    it ran to the end), with its kind ("run" or "interrupted"; "" for none)."""

    frame: pd.DataFrame
    error: BaseException | None
    kind: str

    @property
    def steps_done(self) -> int:
        return max(0, len(self.frame) - 1)


def _cmd_run_osp(args: argparse.Namespace) -> int:
    import importlib.util

    if importlib.util.find_spec("libcosimpy") is None:
        raise UsageError("needs libcosim (libcosimpy): pip install 'mtaps[osp]'")
    from orchestrator.osp.export_osp import EXPORT_INFO_FILE

    folder = Path(args.dir)
    info = read_export_info(folder, args.ssp)
    checks = _checks(info, folder / EXPORT_INFO_FILE)
    out = _out_folder(args, folder)
    files = folder_sha256(folder)
    run = _load(folder, args)
    name = info["scenario_name"]
    outcome = _collect(run, *_advance(run, name, args.quiet))
    out.mkdir(parents=True, exist_ok=True)
    (out / "metrics.json").unlink(missing_ok=True)  # an earlier run's: not this one's
    recorder = _record(outcome.frame, run.n_steps)
    recorder.write_csv(out / "timeseries.csv")
    manifest = _manifest(folder, args.ssp, files, info, run, outcome)
    (out / "manifest.json").write_text(json.dumps(manifest, indent=2))
    if outcome.error is not None:
        print(
            f"mtaps run-osp: {folder}: {manifest['error']}; partial results "
            f"({outcome.steps_done} steps) in {out}",
            file=sys.stderr,
        )
        return EXIT_INTERRUPTED if outcome.kind == "interrupted" else EXIT_CHECK_FAILED
    return _report(recorder.series(), info, checks, out, args.plot)


def _out_folder(args: argparse.Namespace, folder: Path) -> Path:
    """The results folder, after checking --stop and --out (UsageError if either is bad)."""
    if args.stop is not None and not (args.stop > 0 and math.isfinite(args.stop)):
        raise UsageError(f"--stop must be a finite number > 0, got {args.stop}")
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise UsageError(f"--out {out}: exists and is not a folder")
    if out.resolve() == folder.resolve():
        raise UsageError(f"--out {out}: is the exported folder; write the results elsewhere")
    return out


def _load(folder: Path, args: argparse.Namespace) -> ExportedRun:
    """The export loaded in libcosim, at least one step long (UsageError if not)."""
    from orchestrator.osp.run import ExportedRun, OspLoadError

    try:
        run = ExportedRun(folder, args.stop, args.ssp, log_level="fatal")
    except OspLoadError as exc:
        raise UsageError(" ".join(str(exc).split())) from None
    if run.n_steps < 1:
        raise UsageError(f"--stop {args.stop}: shorter than one step ({run.step_ns / 1e9} s)")
    return run


def _advance(run: ExportedRun, name: str, quiet: bool) -> tuple[BaseException | None, str]:
    """Step the run to its end with a progress bar; the error that stopped it and its kind."""
    from orchestrator.osp.run import OspRunError
    from orchestrator.run import Progress

    bar = Progress(run.n_steps * run.step_ns / 1e9, name, not quiet and sys.stderr.isatty())
    error: BaseException | None = None
    kind = ""
    try:
        while run.steps_done < run.n_steps:
            run.advance(100)
            bar.observe(run.steps_done, run.time_reached, {})
    except OspRunError as exc:
        error, kind = exc, "run"
    except KeyboardInterrupt:
        error = OspRunError(f"interrupted at t = {run.time_reached:.6g} s")
        kind = "interrupted"
    bar.close()
    return error, kind


def _collect(run: ExportedRun, error: BaseException | None, kind: str) -> _Outcome:
    """The rows libcosim recorded (none if the observer lost samples); a run that stopped
    short of its rows is an error."""
    from orchestrator.osp.run import OspRunError

    try:
        frame = run.frame()
    except OspRunError as exc:  # the observer lost samples: write none
        import pandas as pd

        frame, error, kind = pd.DataFrame({"time": []}), error or exc, kind or "run"
    if error is None and len(frame) != run.n_steps + 1:
        error, kind = (
            OspRunError(f"libcosim recorded {len(frame)} of {run.n_steps + 1} rows"),
            "run",
        )
    return _Outcome(frame, error, kind)


def _manifest(
    folder: Path, ssp: bool, files: dict[str, str], info: dict, run: ExportedRun, outcome: _Outcome
) -> dict:
    """OUT/manifest.json: that the run was libcosim's, what it loaded and how far it got."""
    from orchestrator.osp.export_osp import OSP_FILE
    from orchestrator.osp.export_ssp import SSD_FILE

    error, steps_done = outcome.error, outcome.steps_done
    return {
        "ran_in": "libcosim",
        "libcosimpy": _versions()["libcosimpy"],
        "export_folder": str(folder.resolve()),
        "loaded_from": SSD_FILE if ssp else OSP_FILE,
        "files": files,
        "scenario": info.get("scenario"),
        "scenario_name": info["scenario_name"],
        "scenario_sha256": info["scenario_sha256"],
        "paper_ref": info.get("paper_ref"),
        "python": sys.version.split()[0],
        "platform": platform.platform(),
        "packages": _versions(),
        "step_s": run.step_ns / 1e9,
        "steps_done": steps_done,
        "time_reached_s": round(steps_done * run.step_ns / 1e9, 9),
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
            "print the same summary line, so the two runs compare file by file. Exit 2 for a "
            "DIR that is missing, not an export or that libcosim cannot load, or without "
            "libcosimpy; exit 1 if a step fails (the rows so far are written, manifest.json "
            "marks them partial) or a [[checks]] entry of the scenario fails."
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
    p.add_argument("--plot", action="store_true", help="also write PNG figures")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_cmd_run_osp, extra="sim")
