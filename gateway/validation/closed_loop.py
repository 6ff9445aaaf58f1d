"""Closed-loop runs on the Exudyn rig model and the checks made on them: which runs the
validation needs (RunSpec), running them in worker processes (RunOutcome), and swing
reduction, tension bands, slack, robustness (noise, delay, dropout, NaN burst) and
determinism.

Kept together because the runs and the figures taken from them (amplitudes, tension
extremes, fault rows) are only meaningful to these checks; worker processes keep an FMU that
crashes from taking the validation down.
"""

from __future__ import annotations

import dataclasses
import math
import multiprocessing
import time
from collections.abc import Mapping, Sequence
from concurrent.futures import Future, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np

from gateway.record import CheckResult
from gateway.validation.results import check_result
from gateway.validation.rigfile import Case, Disturbance, Rig
from orchestrator.signals import HOIST_LENGTH, IMU, N_TAGLINES, RATES, SENSED, TENSIONS

if TYPE_CHECKING:
    from orchestrator.system import Scenario


# ---- simulation runs -----------------------------------------------------------------------------


class RunKey(NamedTuple):
    """Which simulation: a case (its slug; "determinism" for the repeat) and the kind of run
    ("off", "on", "noise", "delay_<n>", "dropout", "nan_burst", "detuned_off", "detuned_on";
    "repeat"). Its text, "case/kind", is the run's key (RunSpec.key, RunOutcome.key): the
    runs are looked up by it (run_of) and the report names them by it."""

    case: str
    kind: str

    @classmethod
    def of(cls, case: Case, kind: str) -> RunKey:
        return cls(case.slug, kind)

    def __str__(self) -> str:
        return f"{self.case}/{self.kind}"


#: the repeat of one run for the determinism check
REPEAT = RunKey("determinism", "repeat")


def run_of(runs: Mapping[str, RunOutcome], case: Case, kind: str) -> RunOutcome:
    """The case's run of that kind (KeyError: it was never made)."""
    return runs[str(RunKey.of(case, kind))]


def run_if_made(runs: Mapping[str, RunOutcome], case: Case, kind: str) -> RunOutcome | None:
    """The case's run of that kind, or None where there is none (nothing simulated)."""
    return runs.get(str(RunKey.of(case, kind)))


@dataclass
class RunOutcome:
    """One simulation: every recorded signal (None if nothing ran) and the error, if any."""

    key: str
    series: dict[str, np.ndarray] | None
    error: str | None = None
    wall_s: float = 0.0

    @property
    def ok(self) -> bool:
        return self.error is None and self.series is not None


@dataclass(frozen=True)
class RunSpec:
    """A run to make: which case, controlled or not, and its sensor stage and events."""

    key: str
    case: Case
    controlled: bool
    sensors: dict[str, dict[str, float]] = field(default_factory=dict)
    events: tuple[dict[str, Any], ...] = ()
    dropout: Disturbance | None = None
    ship: dict[str, float] = field(default_factory=dict)  # [ship] overrides of the preset

    @classmethod
    def of(cls, case: Case, kind: str, controlled: bool, **options: Any) -> RunSpec:
        """The case's run of that kind (its key: RunKey.of(case, kind))."""
        return cls(str(RunKey.of(case, kind)), case, controlled, **options)


def imu_connections(fmu: Path) -> list[dict[str, str]]:
    """[[connections]] ship.<s> -> controller.<s> for each IMU input the FMU has (the IMU:
    ShipMotion outputs wired into the controller inputs of the same name): the closed
    loop feeds the controller the measured ship motion, as the rig's IMU does."""
    from fmpy import read_model_description

    inputs = {v.name for v in read_model_description(str(fmu)).modelVariables}
    return [{"source": f"ship.{s}", "target": f"controller.{s}"} for s in IMU if s in inputs]


def run_params(rig: Rig) -> dict[str, float]:
    """[controller.params] of every run: the rig's bands and the table's parameters (the rest
    stays at the FMU's start values: for the positioner its design, as the gateway runs it)."""
    return {**rig.band_params(), **rig.controller_params}


def build_scenario(spec: RunSpec, rig: Rig, fmu: Path, fmu_dir: Path) -> Scenario:
    """The run as a scenario dict, through parse_scenario with the FMU under test."""
    from orchestrator.scenario.reader import parse_scenario
    from orchestrator.sensors import SensorSpec
    from orchestrator.system import CONTROLLED_MODES

    case = spec.case
    plant: dict[str, Any] = {
        "config": "rig",
        "payload": case.payload,
        "suspension": case.suspension,
    }
    if spec.controlled:
        mode = rig.mode
    elif rig.mode in CONTROLLED_MODES:
        mode = "off"  # MtapsController's mode 0 with the taglines detached
    else:
        # an FMU without an "off" mode runs, but the taglines are detached: its commands act
        # on nothing, so the run is the same uncontrolled baseline
        mode, plant["taglines"] = rig.mode, False
    raw: dict[str, Any] = {
        # a scenario name becomes a folder name (letters, digits, '.', '_', '-'): the run key's
        # "case/run" separator is not one of them
        "name": spec.key.replace("/", "."),
        "description": f"mtaps validate: {case.label}",
        "time": {"stop": rig.stop_s, "step": rig.step_s},
        "evaluation": {"window_s": rig.window_s},
        "plant": plant,
        "ship": {"preset": case.condition, **spec.ship},
        "controller": {
            "mode": mode,
            "fmu": str(Path(fmu).resolve()),
            "params": run_params(rig),
        },
        "sensors": {"seed": rig.noise_seed, **spec.sensors},
        "events": list(spec.events),
        "connections": imu_connections(fmu),
    }
    sc = parse_scenario(raw, rig.path, fmu_dir)
    if spec.dropout is None:
        return sc
    start = round(spec.dropout.start_s / rig.step_s)
    count = round(spec.dropout.duration_s / rig.step_s)
    sensors = dict(sc.sensors)
    for name in spec.dropout.signals:
        sensors[name] = dataclasses.replace(
            sensors.get(name, SensorSpec()), stuck_from=start, stuck_samples=count
        )
    return dataclasses.replace(sc, sensors=sensors)


def simulate(spec: RunSpec, rig: Rig, fmu: Path, fmu_dir: Path) -> RunOutcome:
    """Run one spec to the end (or to its first error); never raises for the FMU's faults."""
    from orchestrator.run import Recorder, execute
    from orchestrator.system import build_system

    t0 = time.perf_counter()
    try:
        sc = build_scenario(spec, rig, fmu, fmu_dir)
    except ValueError as exc:  # ScenarioError: the FMU lacks what the scenario needs
        return RunOutcome(spec.key, None, f"scenario rejected: {exc}")
    recorder = Recorder(sc.n_steps)
    error = None
    try:
        done = execute(build_system(sc), sc.n_steps, [recorder])
    except Exception as exc:  # any failure of the FMU under test is a finding, not a crash
        error = f"{type(exc).__name__}: {exc}"
    else:
        if isinstance(done.error, KeyboardInterrupt):
            raise done.error
        if done.error is not None:
            error = f"{type(done.error).__name__}: {done.error}"
    series = recorder.series() if recorder.rows else None
    return RunOutcome(spec.key, series, error, time.perf_counter() - t0)


def _sensor_table(rig: Rig, delay_steps: int = 0, noise: bool = False) -> dict[str, dict]:
    """[sensors] entries for every sensed signal: the rig's noise, a delay, or both."""
    out = {}
    for name in SENSED:
        group = "tension" if name in TENSIONS else "rate" if name in RATES else "angle"
        entry = dict(rig.noise.get(group, {})) if noise and name != HOIST_LENGTH else {}
        if delay_steps:
            entry["delay_s"] = delay_steps * rig.step_s
        if entry:
            out[name] = entry
    return out


def nan_burst_events(burst: Disturbance) -> tuple[dict, ...]:
    """Scenario events that set each of the burst's controller inputs to NaN for its span."""
    return tuple(
        {
            "time": burst.start_s,
            "until": burst.start_s + burst.duration_s,
            "target": f"controller.{name}",
            "kind": "input",
            "value": math.nan,
        }
        for name in burst.signals
    )


def run_specs(rig: Rig) -> list[RunSpec]:
    """Every simulation the validation needs: per case off and on, the robustness runs, and
    the repeat of one run for the determinism check."""
    specs = []
    nan_events = nan_burst_events(rig.nan_burst)
    for case in rig.cases:
        specs += [RunSpec.of(case, "off", False), RunSpec.of(case, "on", True)]
        specs.append(RunSpec.of(case, "noise", True, sensors=_sensor_table(rig, noise=True)))
        specs += [
            RunSpec.of(case, f"delay_{n}", True, sensors=_sensor_table(rig, delay_steps=n))
            for n in rig.delays_steps
        ]
        specs.append(RunSpec.of(case, "dropout", True, dropout=rig.dropout))
        specs.append(RunSpec.of(case, "nan_burst", True, events=nan_events))
    for case in detuned_cases(rig):
        ship = detuned_ship(case, rig)
        specs += [
            RunSpec.of(case, "detuned_off", False, ship=ship),
            RunSpec.of(case, "detuned_on", True, ship=ship),
        ]
    first = rig.cases[rig.determinism_case]
    specs.append(RunSpec(str(REPEAT), first, True, sensors=_sensor_table(rig, noise=True)))
    return specs


def detuned_cases(rig: Rig) -> list[Case]:
    return [rig.cases[k] for k in rig.detuned.cases] if rig.detuned else []


def detuned_ship(case: Case, rig: Rig) -> dict[str, float]:
    """[ship] overrides: the case's preset with both periods x period_factor (s)."""
    from orchestrator.system import SHIP_PRESETS

    preset = SHIP_PRESETS[case.condition]
    f = rig.detuned.period_factor
    return {k: round(preset[k] * f, 9) for k in ("roll_period", "pitch_period")}


def worker_context() -> multiprocessing.context.BaseContext:
    methods = multiprocessing.get_all_start_methods()
    return multiprocessing.get_context("fork" if "fork" in methods else "spawn")


def run_all(
    specs: Sequence[RunSpec],
    rig: Rig,
    fmu: Path,
    fmu_dir: Path,
    workers: int,
) -> dict[str, RunOutcome]:
    """Every run in worker processes; a worker killed by the FMU fails the runs it had."""
    outcomes: dict[str, RunOutcome] = {}
    with ProcessPoolExecutor(max_workers=workers, mp_context=worker_context()) as pool:
        futures: dict[str, Future] = {
            s.key: pool.submit(simulate, s, rig, fmu, fmu_dir) for s in specs
        }
        for key, fut in futures.items():
            try:
                outcomes[key] = fut.result()
            except BrokenProcessPool:
                outcomes[key] = RunOutcome(
                    key, None, "the simulation process crashed (in the FMU?)"
                )
    return outcomes


# ---- figures of one run --------------------------------------------------------------------------


def amplitudes(series: Mapping[str, np.ndarray], angles: Sequence[str], window_s: float) -> dict:
    """Swing amplitude (half peak-to-peak, rad) of each angle over the evaluation window."""
    from orchestrator.metrics import amplitude, window_mask

    w = window_mask(series["time"], window_s)
    return {a: amplitude(np.asarray(series[f"crane.{a}"])[w]) for a in angles}


def peaks(series: Mapping[str, np.ndarray], angles: Sequence[str], window_s: float) -> dict:
    """Peak |angle| (rad) of each angle over the evaluation window: what an engineer checks
    against a limit, and what half peak-to-peak does not see (a steady offset)."""
    from orchestrator.metrics import window_mask

    w = window_mask(series["time"], window_s)
    return {a: float(np.max(np.abs(np.asarray(series[f"crane.{a}"])[w]))) for a in angles}


def tension_extremes(series: Mapping[str, np.ndarray]) -> dict[str, list[float]]:
    """Smallest and largest commanded and measured tension of each tagline over the run, N."""
    cmd = [np.asarray(series[f"controller.tension_cmd_{j}"]) for j in range(1, N_TAGLINES + 1)]
    meas = [np.asarray(series[f"crane.tension_meas_{j}"]) for j in range(1, N_TAGLINES + 1)]
    return {
        "cmd_min": [float(np.nanmin(x)) for x in cmd],
        "cmd_max": [float(np.nanmax(x)) for x in cmd],
        "meas_min": [float(np.nanmin(x)) for x in meas],
        "meas_max": [float(np.nanmax(x)) for x in meas],
        "cmd_nan": [int(np.count_nonzero(~np.isfinite(x))) for x in cmd],
    }


def band_violations(series: Mapping[str, np.ndarray], rig: Rig) -> list[str]:
    """Taglines whose commanded or measured tension left its band (or was not finite)."""
    ext = tension_extremes(series)
    out = []
    tol = rig.band_tolerance
    for j in range(N_TAGLINES):
        lo, hi = rig.band(j)
        if ext["cmd_nan"][j]:
            out.append(f"tension_cmd_{j + 1} not finite at {ext['cmd_nan'][j]} samples")
        for kind in ("cmd", "meas"):
            low, high = ext[f"{kind}_min"][j], ext[f"{kind}_max"][j]
            if low < lo - tol or high > hi + tol:
                out.append(
                    f"tagline {j + 1} {'commanded' if kind == 'cmd' else 'measured'} "
                    f"{low:.2f}..{high:.2f} N outside [{lo:g}, {hi:g}] N"
                )
    return out


def slack_violations(series: Mapping[str, np.ndarray], rig: Rig) -> list[str]:
    ext = tension_extremes(series)
    return [
        f"tagline {j + 1} measured {low:.2f} N < {rig.min_tension:g} N (slack)"
        for j, low in enumerate(ext["meas_min"])
        if not low >= rig.min_tension
    ]


def swing_excess(on: Mapping[str, float], off: Mapping[str, float], ratio: float) -> list[str]:
    """Angles whose amplitude with control exceeds `ratio` x the uncontrolled one."""
    return [
        f"{a} {math.degrees(on[a]):.2f} deg > {ratio:g} x uncontrolled "
        f"{math.degrees(off[a]):.2f} deg"
        for a in on
        if not on[a] <= ratio * off[a]
    ]


def fault_rows(rig: Rig) -> tuple[int, int]:
    """Recorded rows (row i = outputs after step i-1) whose step saw the NaN burst: the event
    at t1 acts before step ceil(t1/h), its release at t2 before step ceil(t2/h)."""
    h = rig.step_s
    k1 = math.ceil(rig.nan_burst.start_s / h - 1e-9)
    k2 = math.ceil((rig.nan_burst.start_s + rig.nan_burst.duration_s) / h - 1e-9)
    return k1 + 1, k2  # first and last row with NaN inputs behind them


def fault_problems(fault: np.ndarray, rig: Rig, burst: bool) -> list[str]:
    """Without a burst fault must stay 0; with one it must be 1 for every step whose inputs
    are NaN (after the allowed latency) and 0 before and after."""
    fault = np.asarray(fault)
    if not burst:
        n = int(np.count_nonzero(fault != 0))
        return [f"fault raised at {n} samples without a sensor fault"] if n else []
    first, last = fault_rows(rig)
    lat = rig.fault_latency_steps
    h = rig.step_s
    out = []
    before, during, after = fault[:first], fault[first + lat : last + 1], fault[last + 1 + lat :]
    if np.any(before != 0):
        out.append("fault raised before the NaN burst")
    if during.size == 0 or np.any(during != 1):
        missing = int(np.count_nonzero(during != 1))
        out.append(f"fault not raised during the NaN burst ({missing} of {during.size} steps)")
    if np.any(after != 0):
        stuck = int(np.count_nonzero(after != 0))
        out.append(f"fault not cleared after the NaN burst ({stuck} samples, {stuck * h:.2f} s)")
    return out


# ---- closed-loop and robustness checks -----------------------------------------------------------


def _deg(values: Mapping[str, float]) -> dict[str, float]:
    return {k: round(math.degrees(v), 4) for k, v in values.items()}


def case_reduction(on: Mapping[str, float], off: Mapping[str, float]) -> dict[str, float]:
    """Pendulum reduction ratio 1 - on/off per angle (NaN where the uncontrolled is zero)."""
    from orchestrator.metrics import reduction_ratio

    return {a: reduction_ratio(on[a], off[a]) for a in on}


def reduction_problems(reduction: Mapping[str, float], rig: Rig) -> list[str]:
    """The threshold logic of the swing check, on one case's reduction ratios."""
    values = list(reduction.values())
    avg = float(np.mean(values)) if values else math.nan
    out = []
    if not avg >= rig.min_average_reduction:
        out.append(f"average reduction {avg:.1%} < {rig.min_average_reduction:.0%}")
    for a, r in reduction.items():
        if not r >= rig.min_angle_reduction:
            out.append(f"{a} reduction {r:.1%} < {rig.min_angle_reduction:.0%}")
    return out


def check_swing_reduction(rig: Rig, runs: Mapping[str, RunOutcome]) -> CheckResult:
    problems, measured = [], {}
    for case in rig.cases:
        off, on = run_of(runs, case, "off"), run_of(runs, case, "on")
        bad = [r for r in (off, on) if not r.ok]
        if bad:
            problems += [f"{case.label}: {r.key} failed: {r.error}" for r in bad]
            continue
        a_off = amplitudes(off.series, case.angles, rig.window_s)
        a_on = amplitudes(on.series, case.angles, rig.window_s)
        red = case_reduction(a_on, a_off)
        problems += [f"{case.label}: {p}" for p in reduction_problems(red, rig)]
        measured[case.label] = {
            "amplitude_off_deg": _deg(a_off),
            "amplitude_on_deg": _deg(a_on),
            # reported beside the half peak-to-peak it is judged on: the offset is gated by
            # mean_offset where the rig file sets a gate (the tension law's pretension offset
            # is not: gateway/data/paper_rig.toml)
            "peak_off_deg": _deg(peaks(off.series, case.angles, rig.window_s)),
            "peak_on_deg": _deg(peaks(on.series, case.angles, rig.window_s)),
            "reduction": {a: round(r, 4) for a, r in red.items()},
            "average_reduction": round(float(np.mean(list(red.values()))), 4),
            "paper_average_reduction": case.paper_average_reduction,
        }
    avgs = ", ".join(f"{k} {v['average_reduction']:.0%}" for k, v in measured.items())
    return check_result(
        "swing_reduction",
        problems,
        f"average reduction {avgs} (>= {rig.min_average_reduction:.0%})",
        cases=measured,
        min_average_reduction=rig.min_average_reduction,
    )


def _controlled(rig: Rig, runs: Mapping[str, RunOutcome]) -> list[tuple[Case, RunOutcome]]:
    return [(case, run_of(runs, case, "on")) for case in rig.cases]


def check_tension_bands(rig: Rig, runs: Mapping[str, RunOutcome]) -> CheckResult:
    problems, measured = [], {}
    for case, run in _controlled(rig, runs):
        if run.series is None:
            problems.append(f"{case.label}: no data ({run.error})")
            continue
        problems += [f"{case.label}: {p}" for p in band_violations(run.series, rig)]
        if run.error:
            problems.append(f"{case.label}: run failed: {run.error}")
        measured[case.label] = _round(tension_extremes(run.series))
    bands = ", ".join(f"[{lo:g}, {hi:g}]" for lo, hi in map(rig.band, range(N_TAGLINES)))
    return check_result(
        "tension_bands", problems, f"all commands and tensions inside {bands} N", cases=measured
    )


def check_no_slack(rig: Rig, runs: Mapping[str, RunOutcome]) -> CheckResult:
    problems, lowest = [], {}
    for case, run in _controlled(rig, runs):
        if run.series is None:
            problems.append(f"{case.label}: no data ({run.error})")
            continue
        problems += [f"{case.label}: {p}" for p in slack_violations(run.series, rig)]
        lowest[case.label] = round(min(tension_extremes(run.series)["meas_min"]), 3)
    low = min(lowest.values()) if lowest else math.nan
    return check_result(
        "no_slack",
        problems,
        f"lowest measured tension {low:.2f} N (>= {rig.min_tension:g} N)",
        lowest_measured_N=lowest,
    )


def _swing_ratio(on: Mapping[str, float], off: Mapping[str, float]) -> float:
    return max((on[a] / off[a] for a in on if off[a] > 0), default=math.nan)


def robust_problems(
    case: Case,
    run: RunOutcome,
    off: RunOutcome,
    rig: Rig,
    burst: bool,
    disturbance: Disturbance | None = None,
) -> tuple[list[str], dict]:
    """Stability, bands, slack and fault behaviour of one disturbed run.

    Stable means the loop returns to a swing no larger than max_swing_ratio x uncontrolled.
    For a disturbance with an end (dropout, NaN burst) that is judged from recovery_s after
    it ends to the end of the run, against the uncontrolled run over the same time; the
    transient while it recovers, the swing over the whole evaluation window with the
    disturbance in it (`transient_swing_ratio`), is gated at rig.max_transient_swing_ratio
    when the rig file sets one (the FMUs' bumpless transfer keeps it under 1.0), otherwise
    reported. Noise and delay last the whole run, so they are judged over the usual window."""
    if not run.ok or not off.ok:
        bad = run if not run.ok else off
        return [f"{bad.key} failed: {bad.error}"], {}
    window = rig.window_s
    if disturbance is not None:
        window = rig.stop_s - (disturbance.start_s + disturbance.duration_s + rig.recovery_s)
    a_on = amplitudes(run.series, case.angles, window)
    a_off = amplitudes(off.series, case.angles, window)
    problems = swing_excess(a_on, a_off, rig.max_swing_ratio)
    problems += band_violations(run.series, rig) + slack_violations(run.series, rig)
    problems += fault_problems(run.series["controller.fault"], rig, burst)
    figures = {
        "amplitude_deg": _deg(a_on),
        "judged_window_s": round(window, 3),
        "max_swing_ratio": round(_swing_ratio(a_on, a_off), 4),
        "fault_samples": int(np.count_nonzero(run.series["controller.fault"])),
    }
    if disturbance is not None:
        t_on = amplitudes(run.series, case.angles, rig.window_s)
        t_off = amplitudes(off.series, case.angles, rig.window_s)
        figures["transient_swing_ratio"] = round(_swing_ratio(t_on, t_off), 4)
        gate = rig.max_transient_swing_ratio
        if gate is not None:
            problems += [
                f"transient over the whole window: {p} (max_transient_swing_ratio)"
                for p in swing_excess(t_on, t_off, gate)
            ]
    return problems, figures


def check_robust(
    name: str, suffixes: Sequence[str], rig: Rig, runs: Mapping[str, RunOutcome], what: str
) -> CheckResult:
    problems, measured = [], {}
    for case in rig.cases:
        off = run_of(runs, case, "off")
        for suffix in suffixes:
            run = run_of(runs, case, suffix)
            disturbance = {"dropout": rig.dropout, "nan_burst": rig.nan_burst}.get(suffix)
            found, figures = robust_problems(
                case, run, off, rig, burst=suffix == "nan_burst", disturbance=disturbance
            )
            tag = case.label if len(suffixes) == 1 else f"{case.label} {suffix}"
            problems += [f"{tag}: {p}" for p in found]
            measured[tag] = figures
    worst = max((f.get("max_swing_ratio", math.nan) for f in measured.values()), default=math.nan)
    summary = f"{what}: stable (swing <= {worst:.2f} x uncontrolled), bands held"
    transients = [
        f["transient_swing_ratio"] for f in measured.values() if "transient_swing_ratio" in f
    ]
    gate = rig.max_transient_swing_ratio
    if transients:
        limit = f"<= {gate:g}" if gate is not None else "not gated"
        summary += f", transient <= {max(transients):.2f} x uncontrolled ({limit})"
    return check_result(
        name,
        problems,
        summary,
        runs=measured,
        max_transient_swing_ratio=gate if transients else None,
    )


def means(series: Mapping[str, np.ndarray], angles: Sequence[str], window_s: float) -> dict:
    """Plain mean of each angle over the window, rad (metrics.json's `mean`)."""
    from orchestrator.metrics import window_mask

    w = window_mask(series["time"], window_s)
    return {a: float(np.mean(np.asarray(series[f"crane.{a}"])[w])) for a in angles}


def offset_fit(t: np.ndarray, x: np.ndarray, periods: Sequence[float]) -> float:
    """The offset of a swing signal: the constant of a least-squares fit of a constant plus a
    sine and cosine at each ship period. A plain mean over a window that is not a whole
    number of every ship period carries a part of the swing (rig condition 1 over 24 s: 2.4
    pitch periods, up to 0.3 deg on theta1 uncontrolled); the fit removes it."""
    t = np.asarray(t, dtype=float) - float(t[0])
    cols = [np.ones_like(t)]
    for period in periods:
        w = 2.0 * math.pi / period
        cols += [np.cos(w * t), np.sin(w * t)]
    coef, *_ = np.linalg.lstsq(np.column_stack(cols), np.asarray(x, dtype=float), rcond=None)
    return float(coef[0])


def offsets(
    series: Mapping[str, np.ndarray], angles: Sequence[str], window_s: float, periods: Sequence
) -> dict:
    """offset_fit of each angle over the window, rad."""
    from orchestrator.metrics import window_mask

    t = np.asarray(series["time"])
    w = window_mask(t, window_s)
    return {a: offset_fit(t[w], np.asarray(series[f"crane.{a}"])[w], periods) for a in angles}


def ship_periods(case: Case, ship: Mapping[str, float] | None = None) -> tuple[float, float]:
    """Roll and pitch period of a case's sea (its preset, or the detuned overrides), s."""
    from orchestrator.system import SHIP_PRESETS

    sea = {**SHIP_PRESETS[case.condition], **(ship or {})}
    return sea["roll_period"], sea["pitch_period"]


def check_mean_offset(rig: Rig, runs: Mapping[str, RunOutcome]) -> CheckResult:
    """Positioning: the offset of theta1 and psi1 (crane frame) with control, in every
    controlled case and detuned sea, against rig.max_mean_offset. The offset is the constant
    of offset_fit over the window (the ship's harmonics removed); the plain mean is reported
    beside it. Without a gate for this controller the offsets are reported only (pass)."""
    keys = [(case, "on", "off", case.label, None) for case in rig.cases]
    keys += [
        (c, "detuned_on", "detuned_off", f"{c.label} detuned", detuned_ship(c, rig))
        for c in detuned_cases(rig)
    ]
    problems, measured = [], {}
    gate = rig.max_mean_offset
    worst = 0.0
    for case, on_kind, off_kind, tag, ship in keys:
        run, off = run_of(runs, case, on_kind), run_of(runs, case, off_kind)
        angles = [a for a in rig.offset_angles if a in case.angles]
        if not run.ok:
            problems.append(f"{tag}: {run.key} failed: {run.error}")
            continue
        periods = ship_periods(case, ship)
        o_on = offsets(run.series, angles, rig.window_s, periods)
        o_off = offsets(off.series, angles, rig.window_s, periods) if off.ok else {}
        measured[tag] = {
            "offset_on_deg": _deg(o_on),
            "offset_off_deg": _deg(o_off),
            "mean_on_deg": _deg(means(run.series, angles, rig.window_s)),
            "mean_off_deg": _deg(means(off.series, angles, rig.window_s)) if off.ok else {},
            "ship_periods_s": list(periods),
        }
        worst = max([worst, *(abs(v) for v in o_on.values())])
        if gate is not None:
            problems += [
                f"{tag}: {a} offset {math.degrees(v):+.2f} deg, |offset| > "
                f"{math.degrees(gate):.2f} deg"
                for a, v in o_on.items()
                if not abs(v) <= gate
            ]
    what = (
        f"<= {math.degrees(gate):.2f} deg"
        if gate is not None
        else f"not gated for {rig.mode}, reported"
    )
    return check_result(
        "mean_offset",
        problems,
        f"largest |offset| of {'/'.join(rig.offset_angles)} with control "
        f"{math.degrees(worst):.2f} deg ({what})",
        runs=measured,
        max_mean_offset_deg=None if gate is None else math.degrees(gate),
    )


def check_detuned(rig: Rig, runs: Mapping[str, RunOutcome]) -> CheckResult:
    """A sea the design did not see (periods x period_factor): stable (every angle at most
    max_swing_ratio x uncontrolled in the same sea), bands held, no slack, fault never raised,
    and a case average reduction of at least detuned.min_average_reduction. The loss against
    the design sea's reduction is measured and reported."""
    cases = detuned_cases(rig)
    if not cases:
        return check_result("robust_detuned_sea", [], "no detuned sea in the rig file", runs={})
    problems, measured = [], {}
    for case in cases:
        on, off = run_of(runs, case, "detuned_on"), run_of(runs, case, "detuned_off")
        tag = case.label
        found, figures = robust_problems(case, on, off, rig, burst=False)
        problems += [f"{tag}: {p}" for p in found]
        if on.ok and off.ok:
            red = case_reduction(
                amplitudes(on.series, case.angles, rig.window_s),
                amplitudes(off.series, case.angles, rig.window_s),
            )
            avg = float(np.mean(list(red.values())))
            if not avg >= rig.detuned.min_average_reduction:
                problems.append(
                    f"{tag}: average reduction {avg:.1%} < {rig.detuned.min_average_reduction:.0%}"
                )
            figures["reduction"] = {a: round(r, 4) for a, r in red.items()}
            figures["average_reduction"] = round(avg, 4)
            design = _design_reduction(case, rig, runs)
            figures["design_sea_average_reduction"] = design
            figures["loss_points"] = None if design is None else round(100 * (design - avg), 2)
        figures["ship"] = detuned_ship(case, rig)
        measured[tag] = figures
    losses = [f"{k} {v['average_reduction']:.0%}" for k, v in measured.items() if "reduction" in v]
    return check_result(
        "robust_detuned_sea",
        problems,
        f"ship periods x {rig.detuned.period_factor:g}: stable, bands held, average reduction "
        f"{', '.join(losses)} (>= {rig.detuned.min_average_reduction:.0%})",
        runs=measured,
        period_factor=rig.detuned.period_factor,
    )


def _design_reduction(case: Case, rig: Rig, runs: Mapping[str, RunOutcome]) -> float | None:
    on, off = run_if_made(runs, case, "on"), run_if_made(runs, case, "off")
    if on is None or off is None or not (on.ok and off.ok):
        return None
    red = case_reduction(
        amplitudes(on.series, case.angles, rig.window_s),
        amplitudes(off.series, case.angles, rig.window_s),
    )
    return round(float(np.mean(list(red.values()))), 4)


def check_determinism(a: RunOutcome, b: RunOutcome) -> CheckResult:
    """Two runs of the same scenario: every recorded array bit-identical."""
    if not a.ok or not b.ok:
        bad = a if not a.ok else b
        return check_result("determinism", [f"{bad.key} failed: {bad.error}"], "")
    problems = []
    if set(a.series) != set(b.series):
        problems.append("the runs recorded different signals")
    differ = [
        k for k in sorted(set(a.series) & set(b.series)) if not _same_bits(a.series[k], b.series[k])
    ]
    if differ:
        problems.append(f"{len(differ)} signals differ, e.g. {', '.join(differ[:3])}")
    n = len(a.series["time"])
    return check_result(
        "determinism",
        problems,
        f"{len(a.series)} signals x {n} samples bit-identical ({a.key} vs {b.key})",
        signals=len(a.series),
        samples=n,
        differing=differ,
    )


def _same_bits(x: np.ndarray, y: np.ndarray) -> bool:
    x, y = np.ascontiguousarray(x), np.ascontiguousarray(y)
    return x.shape == y.shape and x.dtype == y.dtype and x.tobytes() == y.tobytes()


def _round(d: Mapping[str, list[float]]) -> dict[str, list[float]]:
    return {k: [round(float(v), 4) for v in vs] for k, vs in d.items()}
