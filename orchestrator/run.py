"""Run one scenario: build its system (orchestrator.system.build_system), step it
(`execute`), write the results.

`execute(system, n_steps, observers)` is the one run loop: `mtaps run` (run_scenario, and
through it the sweep, the tables and the bound's reference runs) and `mtaps validate`'s
closed-loop runs call it; `mtaps rig-sim` steps the same Master in real time itself
(gateway/virtual_rig.py), one step per deadline, with the winch commands set in between.

Results (design.md section 7): timeseries.csv (time plus every signal), metrics.json,
manifest.json (scenario hash, git commit, FMU sha256, package versions), PNG plots on
request, geometry.csv on request (`record_geometry`: what `mtaps animate` draws,
orchestrator/views/geometry.py; manifest.json's "geometry" says whether it was recorded). `show`
opens Exudyn's renderer on the plant when a display is available (exudyn_model/show.py).
Any failure stops the run cleanly (a StepError, an FmuError, any exception out of a
component, Ctrl-C): the rows recorded so far are written and manifest.json says
"completed": false, "partial": true, with steps_done, the time reached, the error (one line
naming the component, the time and the cause) and its kind:

- "input": the scenario's values were refused (a component could not be built or set up,
  an FMU refused a parameter at set-up, a scenario event was refused). `mtaps run` exits 2.
- "run": a valid scenario whose simulation failed during a step (the plant's solver did not
  converge or diverged, an FMU's doStep failed, an exception out of a component's step).
  A result about the system simulated, like a failed check: `mtaps run` exits 1.
- "interrupted": Ctrl-C; `mtaps run` exits 130.
"""

from __future__ import annotations

import hashlib
import json
import platform
import subprocess
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path

import numpy as np

from orchestrator.component import StepError
from orchestrator.fmu import FmuError
from orchestrator.master import EventError, Master, Observer, SetupError
from orchestrator.metrics import compute_metrics
from orchestrator.system import Check, Scenario, System, build_system

REPO = Path(__file__).resolve().parents[1]


class Recorder:
    """Observer: every signal at every communication point, in a preallocated array."""

    def __init__(self, n_steps: int) -> None:
        self.n_rows = n_steps + 1
        self.columns: list[str] | None = None
        self.data: np.ndarray | None = None
        self.rows = 0

    def observe(self, k: int, t: float, signals: Mapping[str, float]) -> None:
        if self.columns is None:
            self.columns = sorted(signals)
            self.data = np.full((self.n_rows, len(self.columns) + 1), np.nan)
        row = self.data[self.rows]
        row[0] = t
        for i, name in enumerate(self.columns, 1):
            row[i] = signals[name]
        self.rows += 1

    def series(self) -> dict[str, np.ndarray]:
        data = self.data[: self.rows]
        out = {"time": data[:, 0]}
        out.update({name: data[:, i] for i, name in enumerate(self.columns, 1)})
        return out

    def write_csv(self, path: Path) -> None:
        import pandas as pd

        if self.data is None:
            pd.DataFrame({"time": []}).to_csv(path, index=False)
            return
        data = self.data[: self.rows].copy()
        data[:, 0] = np.round(data[:, 0], 9)  # t0 + k h, printed as the decimal it stands for
        frame = pd.DataFrame(data, columns=["time", *self.columns])
        frame.to_csv(path, index=False, float_format="%.17g")


class Progress:
    """Observer: a tqdm progress bar in simulated seconds."""

    def __init__(self, stop: float, label: str, enabled: bool) -> None:
        from tqdm import tqdm

        self.bar = tqdm(
            total=round(stop, 6),
            unit="s",
            desc=label,
            disable=not enabled,
            bar_format="{desc}: {percentage:3.0f}%|{bar}| {n:.1f}/{total:.1f} s "
            "[{elapsed}<{remaining}, {rate_fmt}]",
            leave=False,
        )
        self.last = 0.0

    def observe(self, k: int, t: float, signals: Mapping[str, float]) -> None:
        if t - self.last >= 0.1 or k == 0:
            self.bar.update(t - self.last)
            self.last = t

    def close(self) -> None:
        self.bar.close()


@dataclass
class RunResult:
    out_dir: Path
    metrics: dict | None
    failed_checks: list[str] = field(default_factory=list)
    #: the failure that stopped the run (one line: component, time, cause), or None
    error: Exception | None = None
    steps_done: int = 0
    #: "input", "run" or "interrupted" (see the module docstring); "" when it completed
    error_kind: str = ""
    #: simulated time reached, s
    time_reached: float = 0.0
    #: the sha256 of each FMU as it was loaded (the bytes that ran), by file name
    fmu_sha256: dict[str, str] = field(default_factory=dict)

    @property
    def setup_failed(self) -> bool:
        """The scenario's values were refused (an input error: exit 2)."""
        return self.error_kind == "input"


class RunError(RuntimeError):
    """A failure outside any one component's step (building the components, Ctrl-C)."""


def build_master(sc: Scenario, observers: list) -> tuple[Master, dict[str, dict[str, float]]]:
    """The master over `sc`'s system and its set-up values (bench/cosim_step.py uses it)."""
    system = build_system(sc)
    return system.master(observers), system.params


@dataclass
class Execution:
    """How far `execute` got: steps and time reached, the FMUs' sha256 as loaded, and the
    exception that stopped it (None when it completed) with its kind ("input": the
    scenario's values were refused, "run": a step failed, "interrupted": Ctrl-C)."""

    steps_done: int = 0
    time_reached: float = 0.0
    fmu_sha256: dict[str, str] = field(default_factory=dict)
    error: BaseException | None = None
    error_kind: str = ""


def execute(system: System, n_steps: int, observers: Sequence[Observer]) -> Execution:
    """Set up `system`'s components, take `n_steps` communication steps, notify `observers`
    after set-up and each step, and terminate the components whatever happened. Never raises
    for a failure (the exception is in the result)."""
    out = Execution()
    master: Master | None = None
    try:
        master = system.master(observers)
        master.initialize(system.params)
        for _ in range(n_steps):
            master.step()
    except (SetupError, EventError, FmuError) as exc:  # the scenario's values were refused
        out.error, out.error_kind = exc, "input"
    except StepError as exc:  # the simulation failed during a step
        out.error, out.error_kind = exc, "run"
    except KeyboardInterrupt as exc:
        out.error, out.error_kind = exc, "interrupted"
    except Exception as exc:  # a failure outside any component (should not happen)
        out.error, out.error_kind = exc, "run"
    finally:
        if master is not None:
            out.steps_done = master.k
            out.time_reached = master.time
            out.fmu_sha256 = _loaded_sha256(master)
        system.terminate()
    return out


def evaluate_checks(metrics: dict, checks: list[Check]) -> list[str]:
    failed = []
    for c in checks:
        value = metrics
        for part in c.metric.split("."):
            value = value.get(part) if isinstance(value, dict) else None
        if not isinstance(value, int | float):
            failed.append(f"{c.metric}: no such metric")
            continue
        if c.min is not None and not value >= c.min:
            failed.append(f"{c.metric} = {value:.4g} < min {c.min}")
        if c.max is not None and not value <= c.max:
            failed.append(f"{c.metric} = {value:.4g} > max {c.max}")
    return failed


def run_scenario(
    sc: Scenario,
    out_dir: Path,
    stop: float | None = None,
    plot: bool = False,
    progress: bool = True,
    record_geometry: bool = False,
    show: bool = False,
) -> RunResult:
    """Run `sc` (optionally only to `stop` s) and write its results into `out_dir`;
    `record_geometry` also writes geometry.csv, `show` opens Exudyn's renderer (or says
    on stderr that there is no display, and runs on)."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    stop = sc.stop if stop is None else min(stop, sc.stop)
    n_steps = round(stop / sc.step)
    recorder = Recorder(n_steps)
    bar = Progress(stop, sc.name, progress)
    result = RunResult(out_dir=out_dir, metrics=None)
    views = _Views(record_geometry, show)
    system: System | None = None
    try:
        system = _build(sc)
    except (SetupError, FmuError) as exc:  # the scenario's values were refused
        done = Execution(error=exc, error_kind="input")
    except KeyboardInterrupt as exc:
        done = Execution(error=exc, error_kind="interrupted")
    else:
        views.attach(system, n_steps)
        done = execute(system, n_steps, [recorder, bar, *views.observers])
    views.close()
    bar.close()
    _settle(result, done, recorder)
    recorder.write_csv(out_dir / "timeseries.csv")
    geometry_entry = (
        views.write_geometry(out_dir, sc, system) if system and views.geometry else None
    )
    _write_manifest(sc, out_dir, result, geometry_entry)
    if result.error is None and recorder.rows > 1:
        _write_metrics(sc, out_dir, result, recorder, plot)
    return result


def _build(sc: Scenario) -> System:
    """The scenario's system; a failure to build it is a SetupError (the scenario's values
    were refused) unless it is an FmuError, which already names the FMU and the cause."""
    try:
        return build_system(sc)
    except FmuError:
        raise
    except Exception as exc:  # e.g. the plant refusing its parameters
        raise SetupError("crane", 0.0, f"{type(exc).__name__}: {exc}") from exc


class _Views:
    """The observers a run adds on request: the geometry recorder (geometry.csv) and
    Exudyn's renderer. Both need the Exudyn plant (one with `handles`); another crane
    component gets neither."""

    def __init__(self, record_geometry: bool, show: bool) -> None:
        self.record_geometry, self.show = record_geometry, show
        self.geometry = None
        self.observers: list = []

    def attach(self, system: System, n_steps: int) -> None:
        crane = next(
            (c for c in system.components if c.name == "crane" and hasattr(c, "handles")),
            None,
        )
        if self.record_geometry and crane is not None:
            from orchestrator.views.geometry import GeometryRecorder

            self.geometry = GeometryRecorder(crane, n_steps)
            self.observers.append(self.geometry)
        if self.show and crane is not None:
            from exudyn_model.show import RendererView

            self.observers.append(RendererView(crane, "mtaps run"))

    def close(self) -> None:
        for view in self.observers:
            if hasattr(view, "close"):
                view.close()

    def write_geometry(self, out_dir: Path, sc: Scenario, system: System) -> dict:
        """geometry.csv and its manifest entry."""
        from orchestrator.views.geometry import GEOMETRY_FILE, manifest_entry

        self.geometry.write_csv(out_dir / GEOMETRY_FILE)
        return manifest_entry(sc.plant, system.params, self.geometry.rows)


def _settle(result: RunResult, done: Execution, recorder: Recorder) -> None:
    """How far the run got, into `result`: an interrupted run reports what the CSV holds, a
    failure outside any component's step becomes a RunError naming the time."""
    result.steps_done, result.time_reached = done.steps_done, done.time_reached
    result.fmu_sha256 = done.fmu_sha256
    result.error, result.error_kind = done.error, done.error_kind
    if done.error_kind == "interrupted" and recorder.rows:
        # Ctrl-C can land between a step and its recording: report what the CSV holds
        result.steps_done = min(done.steps_done, recorder.rows - 1)
        result.time_reached = float(recorder.data[recorder.rows - 1, 0])
    if done.error_kind == "interrupted":
        result.error = RunError(f"run: interrupted at t = {result.time_reached:.6g} s")
    elif done.error_kind == "run" and not isinstance(done.error, StepError):
        t, exc = done.time_reached, done.error
        result.error = RunError(f"master: at t = {t:.6g} s: {type(exc).__name__}: {exc}")


def _write_metrics(
    sc: Scenario, out_dir: Path, result: RunResult, recorder: Recorder, plot: bool
) -> None:
    """metrics.json over the evaluation window, the scenario's checks, and the plots."""
    series = recorder.series()
    result.metrics = compute_metrics(
        series, sc.window_s, sc.band_deg, slew=sc.plant.geometry.slew, dwell_s=sc.dwell_s
    )
    (out_dir / "metrics.json").write_text(json.dumps(result.metrics, indent=2, allow_nan=True))
    result.failed_checks = evaluate_checks(result.metrics, sc.checks)
    if plot:
        from orchestrator.views.plots import plot_run

        plot_run(series, out_dir, sc.name, sc.window_s)


def _sha256(path: Path) -> str | None:
    try:
        return hashlib.sha256(path.read_bytes()).hexdigest()
    except OSError:
        return None


def _loaded_sha256(master: Master) -> dict[str, str]:
    """The sha256 of each FMU component's archive: the bytes that were loaded and ran."""
    out = {}
    for comp in master.components.values():
        arc = getattr(comp, "archive", None)
        if arc is not None:
            out[arc.path.name] = arc.sha256
    return out


def _git_commit() -> str:
    try:
        return (
            subprocess.run(
                ["git", "rev-parse", "HEAD"], capture_output=True, text=True, cwd=REPO, timeout=10
            ).stdout.strip()
            or "unknown"
        )
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def _write_manifest(
    sc: Scenario, out_dir: Path, result: RunResult, geometry: dict | None = None
) -> None:
    versions = {}
    for pkg in ("mtaps", "fmpy", "exudyn", "numpy", "pandas", "matplotlib"):
        try:
            versions[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            versions[pkg] = "not installed"
    manifest = {
        "scenario": str(sc.path),
        "scenario_name": sc.name,
        "scenario_sha256": sc.digest(),
        "paper_ref": sc.paper_ref,
        "git_commit": _git_commit(),
        "fmus": {
            f.name: result.fmu_sha256.get(f.name) or _sha256(f)
            for f in (sc.ship_fmu, sc.controller_fmu)
        },
        "controller_params_file": (
            {"path": str(sc.controller_params_file), "sha256": _sha256(sc.controller_params_file)}
            if sc.controller_params_file is not None
            else None
        ),
        # the irregular sea as stated (spectrum, Hs, Tp, gamma and its origin, heading, seed,
        # components, raos.csv path and sha256 as read); null for a regular sea
        "sea": sc.sea,
        "python": sys.version.split()[0],
        "platform": platform.platform(),
        "packages": versions,
        "step_s": sc.step,
        "steps_done": result.steps_done,
        "time_reached_s": round(result.time_reached, 9),
        "completed": result.error is None,
        "partial": result.error is not None,
        "error": " ".join(str(result.error).split()) if result.error else None,
        "error_kind": result.error_kind or None,
        # geometry.csv's description when recorded (orchestrator/views/geometry.py), else null
        "geometry": geometry,
    }
    (out_dir / "manifest.json").write_text(json.dumps(manifest, indent=2))
