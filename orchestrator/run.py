"""Run one scenario: build the components, step them, write the results.

Results (design.md section 7): timeseries.csv (time plus every signal), metrics.json,
manifest.json (scenario hash, git commit, FMU sha256, package versions), PNG plots on
request. Any failure stops the run cleanly (a StepError, an FmuError, any exception out of a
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
import math
import platform
import subprocess
import sys
from collections.abc import Mapping
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path

import numpy as np

from exudyn_model.component import ExudynCrane
from exudyn_model.configs import CONFIGS
from exudyn_model.params import CraneParams, override
from orchestrator.component import StepError
from orchestrator.fmu import FmuComponent, FmuError
from orchestrator.master import EventError, Master, SetupError
from orchestrator.metrics import compute_metrics
from orchestrator.scenario import CONTROLLER_MODES, POSITIONING, Check, Scenario
from orchestrator.sensors import SensorChannel

REPO = Path(__file__).resolve().parents[1]


def plant_params(sc: Scenario) -> CraneParams:
    return override(CONFIGS[sc.plant_config](sc.suspension, sc.payload), sc.plant_overrides)


#: Gain design rule (issue 5): the swing angle below which the tension law stops saturating.
LINEAR_SWING_RAD = math.radians(0.5)


def design_gains(delta_min: float, hoist_length: float, gravity: float) -> tuple[float, float]:
    """K and B of Eq. 51 by one stated rule, never fitted to the paper's controlled rows:
    the most damping the Eq. 52 bands allow.

    A tagline can add at most delta (its band's half width) to its pretension, so the largest
    power the law can draw out of the swing is delta times the swing speed: a pure damper that
    is saturated at every swing larger than LINEAR_SWING_RAD (0.5 deg) at the hoist pendulum's
    frequency omega_n = sqrt(g / L1). Hence B = delta_min / (omega_n * 0.5 deg) and K = 0: a
    stiffness term spends band authority on the tagline geometry's static offset and on the
    quasi-static forced angle instead of dissipating energy (exploratory runs on the rig,
    scenarios/README.md: K > 0 raised theta1 at every B tried)."""
    omega_n = math.sqrt(gravity / hoist_length)
    return 0.0, delta_min / (omega_n * LINEAR_SWING_RAD)


def _apply_gain_rule(params: dict[str, float], p: CraneParams) -> None:
    """Set K and B by design_gains for the narrowest band in `params`."""
    delta_min = min(params[f"delta_{j}"] for j in range(1, 5))
    params["K"], params["B"] = design_gains(delta_min, p.hoist.length, p.gravity)


def default_controller_params(p: CraneParams) -> dict[str, float]:
    """Controller parameters that follow from the plant: geometry, masses, tension bands,
    and gains by `design_gains`.

    The rig uses the paper's calibrated bands (F_s 30/25/25/30 N, delta 15/12/12/15 N,
    section 5) whatever it carries. They are about 0.19 and 0.16 of the rig's 157 N hanging
    weight (ASPD + beam); the full-scale crane keeps those ratios (the paper gives none)."""
    g = p.geometry
    payload = p.payload.mass if p.payload.kind != "none" else 0.0
    weight = (p.hook.mass + payload) * p.gravity
    rig_weight = 16.0 * 9.81
    ratio = 1.0 if p.name == "rig" else weight / rig_weight
    out = {
        "L_O2D": g.L_O2D,
        "L_O2E": g.L_O2E,
        "L_EF": g.L_EF,
        "beta1": g.beta1,
        "L_O2H": g.L_O2H,
        "L_HM": g.L_HM,
        "L_MN": g.L_MN,
        "beta2": g.beta2,
        "L_O2K": g.L_O2K,
        "luff": g.luff,
        "g": p.gravity,
        "m1": p.hook.mass + (payload if p.payload.kind == "regular" else 0.0),
        "m2": payload if p.payload.kind == "sbp" else 0.0,
        "L2": p.payload.half_length if p.payload.kind == "sbp" else 0.0,
        "hoist_length_max": max(500.0, 2 * p.hoist.length),
    }
    for j, (fs, dl) in enumerate(((30.0, 15.0), (25.0, 12.0), (25.0, 12.0), (30.0, 15.0)), 1):
        out[f"F_s_{j}"] = fs * ratio
        out[f"delta_{j}"] = dl * ratio
    _apply_gain_rule(out, p)
    out["tension_meas_max"] = max(1e6, 10 * out["F_s_1"])
    out["tension_meas_min"] = -10.0 * ratio
    return out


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


def controller_params(p: CraneParams, overrides: Mapping[str, float]) -> dict[str, float]:
    """The defaults with a scenario's overrides; unless K or B is set explicitly, the gain
    rule is applied again to the bands in force (a scenario that narrows a band gets the
    damping that band allows, not the default band's)."""
    out = default_controller_params(p) | dict(overrides)
    if "K" not in overrides and "B" not in overrides:
        _apply_gain_rule(out, p)
    return out


def build_master(sc: Scenario, observers: list) -> tuple[Master, dict[str, dict[str, float]]]:
    p = plant_params(sc)
    ship = FmuComponent(sc.ship_fmu, "ship")
    controller = FmuComponent(sc.controller_fmu, "controller")
    crane = ExudynCrane(p, "crane")
    # Every controller FMU gets the plant's bands and fault thresholds; the positioner has
    # none of MtapsController's geometry, masses or gains (its design is in its parameters).
    cparams = {
        k: v
        for k, v in controller_params(p, sc.controller_params).items()
        if k in controller.parameters
    }
    if sc.controller_mode != POSITIONING:
        cparams["mode"] = CONTROLLER_MODES[sc.controller_mode]
    pretension = [cparams[f"F_s_{j}"] for j in range(1, 5)]
    crane_setup = {"taglines": 1 if sc.taglines else 0, **sc.initial}
    crane_setup.update({f"tension_0_{j}": pretension[j - 1] for j in range(1, 5)})
    sensors = [SensorChannel(f"crane.{name}", spec, sc.seed) for name, spec in sc.sensors.items()]
    master = Master(
        [ship, crane, controller],
        sc.connections,
        sc.step,
        algorithm=sc.algorithm,
        events=sc.events,
        observers=observers,
        sensors=sensors,
    )
    params = {"ship": sc.ship, "crane": crane_setup, "controller": cparams}
    return master, params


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
) -> RunResult:
    """Run `sc` (optionally only to `stop` s) and write its results into `out_dir`."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    stop = sc.stop if stop is None else min(stop, sc.stop)
    n_steps = round(stop / sc.step)
    recorder = Recorder(n_steps)
    bar = Progress(stop, sc.name, progress)
    result = RunResult(out_dir=out_dir, metrics=None)
    master: Master | None = None
    try:
        try:
            master, params = build_master(sc, [recorder, bar])
        except FmuError:  # already one line naming the FMU and the cause
            raise
        except Exception as exc:  # e.g. the plant refusing its parameters
            raise SetupError("crane", 0.0, f"{type(exc).__name__}: {exc}") from exc
        master.initialize(params)
        for _ in range(n_steps):
            master.step()
    except (SetupError, EventError, FmuError) as exc:  # the scenario's values were refused
        result.error, result.error_kind = exc, "input"
    except StepError as exc:  # the simulation failed during a step
        result.error, result.error_kind = exc, "run"
    except KeyboardInterrupt:
        t = master.time if master is not None else 0.0
        result.error = RunError(f"run: interrupted at t = {t:.6g} s")
        result.error_kind = "interrupted"
    except Exception as exc:  # a failure outside any component (should not happen)
        t = master.time if master is not None else 0.0
        result.error = RunError(f"master: at t = {t:.6g} s: {type(exc).__name__}: {exc}")
        result.error_kind = "run"
    finally:
        bar.close()
        if master is not None:
            result.steps_done = master.k
            result.time_reached = master.time
            result.fmu_sha256 = _loaded_sha256(master)
        recorder.write_csv(out_dir / "timeseries.csv")
        if master is not None:
            try:
                master.terminate()
            except Exception:  # a component that failed may not terminate cleanly
                pass
        _write_manifest(sc, out_dir, result)
    if result.error is None and recorder.rows > 1:
        series = recorder.series()
        result.metrics = compute_metrics(
            series, sc.window_s, sc.band_deg, slew=plant_params(sc).geometry.slew
        )
        (out_dir / "metrics.json").write_text(json.dumps(result.metrics, indent=2, allow_nan=True))
        result.failed_checks = evaluate_checks(result.metrics, sc.checks)
        if plot:
            from orchestrator.plots import plot_run

            plot_run(series, out_dir, sc.name, sc.window_s)
    return result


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


def _write_manifest(sc: Scenario, out_dir: Path, result: RunResult) -> None:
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
    }
    (out_dir / "manifest.json").write_text(json.dumps(manifest, indent=2))
