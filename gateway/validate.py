"""Pre-deployment validation of a controller FMU: `mtaps validate` (design.md section 9).

Says whether a controller FMU is fit for the rig a rig file describes (by default the paper's
rig, gateway/data/paper_rig.toml, where every threshold is given with its reason):

- static: FMI validation (fmpy and fmutool), the interface of fmus/controller/variables.toml
  (names, causality, type, units), every fmi2* function exported, sources inside the FMU;
- closed loop on the Exudyn rig model, each case with and without control: swing reduction,
  every commanded and measured tension inside its band, no slack tagline;
- robustness: sensor noise, sensor delay, a stuck sensor and a NaN burst;
- determinism (two runs bit-identical) and timing (p99 and worst-case step time over 1e5
  steps), with the commands of those steps checked against the bands (open loop).

Simulations run in worker processes, so an FMU that crashes takes down a worker, not the
validation. The verdict goes to report.md, report.json, PNG figures and the validation record
(gateway.record) the gateway checks before it loads an FMU. SI units inside; degrees only in
the report.
"""

from __future__ import annotations

import ctypes
import dataclasses
import gc
import json
import math
import multiprocessing
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
import tomllib
import zipfile
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import Future, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from gateway.record import RECORD_NAME, CheckResult, Record, make_record, write_record

if TYPE_CHECKING:
    from orchestrator.scenario import Scenario

DATA_DIR = Path(__file__).resolve().parent / "data"
DEFAULT_RIG = DATA_DIR / "paper_rig.toml"
N_TAGLINES = 4
ANGLES = ("theta1", "psi1", "theta2", "psi2")
RATES = tuple(f"{a}_dot" for a in ANGLES)
TENSIONS = tuple(f"tension_meas_{j}" for j in range(1, N_TAGLINES + 1))
#: crane outputs the controller reads (the signals a sensor stage acts on)
SENSED = (*ANGLES, *RATES, *TENSIONS, "hoist_length")
#: every check, in the order it is reported
CHECKS = (
    "fmi_validation",
    "fmutool_check",
    "interface",
    "exports",
    "sources",
    "swing_reduction",
    "tension_bands",
    "no_slack",
    "robust_noise",
    "robust_delay",
    "robust_dropout",
    "robust_nan_burst",
    "determinism",
    "timing",
    "open_loop_bands",
)
REPORT_FILES = ("report.md", "report.json")


class ValidationInputError(ValueError):
    """The FMU file or the rig file cannot be used at all (exit 2, not a failed check)."""


# ---- the rig file --------------------------------------------------------------------------------


@dataclass(frozen=True)
class Case:
    """One closed-loop case: a ship motion preset and a plant (suspension, payload)."""

    condition: str
    suspension: str
    payload: str
    angles: tuple[str, ...]
    paper_average_reduction: float | None = None

    @property
    def label(self) -> str:
        return f"{self.condition.removeprefix('rig_')}/{self.payload}"

    @property
    def slug(self) -> str:
        return self.label.replace("/", "_")


@dataclass(frozen=True)
class Disturbance:
    """Some sensed signals faulted from start_s for duration_s (a dropout or a NaN burst)."""

    signals: tuple[str, ...]
    start_s: float
    duration_s: float


@dataclass(frozen=True)
class Rig:
    path: Path
    name: str
    step_s: float
    stop_s: float
    window_s: float
    cases: tuple[Case, ...]
    mode: str
    controller_params: dict[str, float]
    F_s: tuple[float, ...]
    delta: tuple[float, ...]
    band_tolerance: float  # N
    min_tension: float  # N
    min_average_reduction: float
    min_angle_reduction: float
    max_swing_ratio: float
    recovery_s: float  # a disturbance's swing is judged from this long after it ends
    noise_seed: int
    noise: dict[str, dict[str, float]]  # "angle" / "rate" / "tension" -> SensorSpec fields
    delays_steps: tuple[int, ...]
    fault_latency_steps: int
    dropout: Disturbance
    nan_burst: Disturbance
    determinism_case: int
    timing_steps: int
    timing_seed: int
    recheck_steps: int
    recheck_repeats: int
    p99_budget_s: float
    max_budget_s: float

    def band(self, j: int) -> tuple[float, float]:
        """[F_s - delta, F_s + delta] of tagline j (0-based), N."""
        return self.F_s[j] - self.delta[j], self.F_s[j] + self.delta[j]

    def band_params(self) -> dict[str, float]:
        out = {f"F_s_{j + 1}": f for j, f in enumerate(self.F_s)}
        out.update({f"delta_{j + 1}": d for j, d in enumerate(self.delta)})
        return out


class _Fields:
    """Typed reads from one table of the rig file; problems are collected, never raised."""

    def __init__(self, table: Any, where: str, problems: list[str], allowed: set[str]) -> None:
        self.where = where
        self.problems = problems
        if not isinstance(table, dict):
            problems.append(f"[{where}]: must be a table")
            table = {}
        self.table = table
        for key in table:
            if key not in allowed:
                problems.append(
                    f"[{where}].{key}: unknown key (known: {', '.join(sorted(allowed))})"
                )

    def _get(self, key: str, default: Any) -> Any:
        if key not in self.table and default is None:
            self.problems.append(f"[{self.where}].{key}: required")
        return self.table.get(key, default)

    def number(
        self,
        key: str,
        default: float | None = None,
        lo: float | None = None,
        positive: bool = False,
    ) -> float:
        value = self._get(key, default)
        if (
            isinstance(value, bool)
            or not isinstance(value, int | float)
            or not math.isfinite(value)
        ):
            if key in self.table or default is not None:
                self.problems.append(
                    f"[{self.where}].{key}: must be a finite number, got {value!r}"
                )
            return math.nan
        if (positive and not value > 0) or (lo is not None and value < lo):
            bound = "> 0" if positive else f">= {lo}"
            self.problems.append(f"[{self.where}].{key}: must be {bound}, got {value}")
        return float(value)

    def integer(self, key: str, default: int | None = None, lo: int = 0) -> int:
        value = self._get(key, default)
        if isinstance(value, bool) or not isinstance(value, int) or value < lo:
            if key in self.table or default is not None:
                self.problems.append(f"[{self.where}].{key}: must be an integer >= {lo}")
            return lo
        return value

    def string(self, key: str, default: str | None = None, choices: Sequence[str] = ()) -> str:
        value = self._get(key, default)
        if not isinstance(value, str) or (choices and value not in choices):
            if key in self.table or default is not None:
                hint = f" (one of {', '.join(choices)})" if choices else ""
                self.problems.append(f"[{self.where}].{key}: bad value {value!r}{hint}")
            return ""
        return value

    def items(self, key: str, kind: type, n: int | None = None) -> tuple:
        value = self._get(key, None)
        types = (int, float) if kind is float else (kind,)
        ok = isinstance(value, list) and all(
            isinstance(v, types) and not isinstance(v, bool) for v in value
        )
        if ok and kind is float:
            ok = all(math.isfinite(v) for v in value)
        if not ok or (n is not None and len(value) != n) or not value:
            if key in self.table:
                size = f"{n} " if n else ""
                self.problems.append(
                    f"[{self.where}].{key}: must be a list of {size}{kind.__name__}"
                )
            return ()
        return tuple(float(v) if kind is float else v for v in value)


def load_rig(path: Path | str) -> Rig:
    """Read and check a rig file; ValidationInputError lists every problem, naming the key."""
    path = Path(path)
    if not path.is_file():
        raise ValidationInputError(f"rig file {path} not found")
    try:
        raw = tomllib.loads(path.read_text())
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ValidationInputError(f"rig file {path}: not valid TOML: {exc}") from None
    problems: list[str] = []
    try:
        rig = _parse_rig(raw, path, problems)
    except (TypeError, AttributeError, KeyError, ValueError) as exc:  # a table of the wrong shape
        problems.append(f"malformed ({type(exc).__name__}: {exc})")
    if problems:
        raise ValidationInputError(f"rig file {path}:\n  " + "\n  ".join(problems))
    return rig


def _parse_rig(raw: dict, path: Path, problems: list[str]) -> Rig:
    top = _Fields(
        raw,
        "",
        problems,
        {"name", "description", "run", "cases", "controller", "bands", "swing"}
        | {"robustness", "determinism", "timing"},
    )
    run = _Fields(raw.get("run"), "run", problems, {"step_s", "stop_s", "window_s"})
    step, stop = run.number("step_s", positive=True), run.number("stop_s", positive=True)
    window = run.number("window_s", positive=True)
    if step > 0 and stop > 0 and abs(stop / step - round(stop / step)) > 1e-6:
        problems.append(f"[run].stop_s: {stop} s is not a whole number of {step} s steps")
    if window > stop:
        problems.append(f"[run].window_s: {window} s is longer than the run ({stop} s)")
    cases = _parse_cases(raw.get("cases"), problems)
    ctrl = _Fields(raw.get("controller"), "controller", problems, {"mode", "params"})
    mode = ctrl.string("mode", "tension_law", ("tension_law", "nftsmc"))
    cparams = _parse_params(ctrl.table.get("params", {}), problems)
    bands = _Fields(
        raw.get("bands"), "bands", problems, {"F_s", "delta", "tolerance_N"} | {"min_tension_N"}
    )
    F_s, delta = bands.items("F_s", float, N_TAGLINES), bands.items("delta", float, N_TAGLINES)
    if F_s and delta and any(d < 0 or d > f for f, d in zip(F_s, delta, strict=True)):
        problems.append("[bands]: every delta must be in [0, F_s] (no band below zero tension)")
    swing = _Fields(
        raw.get("swing"), "swing", problems, {"min_average_reduction", "min_angle_reduction"}
    )
    rob = _Fields(
        raw.get("robustness"),
        "robustness",
        problems,
        {"max_swing_ratio", "recovery_s", "noise_seed", "delays_steps", "fault_latency_steps"}
        | {"noise", "dropout", "nan_burst"},
    )
    delays = rob.items("delays_steps", int)
    if any(d < 1 for d in delays):
        problems.append("[robustness].delays_steps: delays must be >= 1 step")
    det = _Fields(raw.get("determinism"), "determinism", problems, {"case"})
    det_case = det.integer("case", 0)
    if cases and det_case >= len(cases):
        problems.append(f"[determinism].case: {det_case} but there are {len(cases)} cases")
    timing = _Fields(
        raw.get("timing"),
        "timing",
        problems,
        {"steps", "seed", "recheck_steps", "recheck_repeats", "p99_budget_s", "max_budget_s"},
    )
    rig = Rig(
        path=path.resolve(),
        name=top.string("name", path.stem),
        step_s=step,
        stop_s=stop,
        window_s=window,
        cases=cases,
        mode=mode,
        controller_params=cparams,
        F_s=F_s,
        delta=delta,
        band_tolerance=bands.number("tolerance_N", 0.0, lo=0.0),
        min_tension=bands.number("min_tension_N", 0.0, lo=0.0),
        min_average_reduction=swing.number("min_average_reduction"),
        min_angle_reduction=swing.number("min_angle_reduction", 0.0),
        max_swing_ratio=rob.number("max_swing_ratio", 1.0, positive=True),
        recovery_s=rob.number("recovery_s", 0.0, lo=0.0),
        noise_seed=rob.integer("noise_seed", 0),
        noise=_parse_noise(rob.table.get("noise", {}), problems),
        delays_steps=delays,
        fault_latency_steps=rob.integer("fault_latency_steps", 0),
        dropout=_parse_disturbance(rob.table.get("dropout"), "robustness.dropout", problems),
        nan_burst=_parse_disturbance(rob.table.get("nan_burst"), "robustness.nan_burst", problems),
        determinism_case=det_case,
        timing_steps=timing.integer("steps", 100_000, lo=100),
        timing_seed=timing.integer("seed", 0),
        recheck_steps=timing.integer("recheck_steps", 100, lo=1),
        recheck_repeats=timing.integer("recheck_repeats", 5, lo=1),
        p99_budget_s=timing.number("p99_budget_s", positive=True),
        max_budget_s=timing.number("max_budget_s", positive=True),
    )
    for d, where in ((rig.dropout, "dropout"), (rig.nan_burst, "nan_burst")):
        if d.start_s + d.duration_s + rig.recovery_s >= stop:
            problems.append(
                f"[robustness.{where}]: must end recovery_s ({rig.recovery_s} s) before the "
                f"run does ({stop} s)"
            )
    return rig


def _parse_cases(items: Any, problems: list[str]) -> tuple[Case, ...]:
    from exudyn_model.params import PAYLOADS, SUSPENSIONS
    from orchestrator.scenario import SHIP_PRESETS

    if not isinstance(items, list) or not items:
        problems.append("[[cases]]: at least one case is required")
        return ()
    cases = []
    keys = {"condition", "suspension", "payload", "angles", "paper_average_reduction"}
    for n, item in enumerate(items, 1):
        f = _Fields(item, f"cases #{n}", problems, keys)
        angles = f.items("angles", str)
        if any(a not in ANGLES for a in angles):
            problems.append(f"[cases #{n}].angles: each one of {', '.join(ANGLES)}")
        paper = f.table.get("paper_average_reduction")
        cases.append(
            Case(
                condition=f.string("condition", None, tuple(SHIP_PRESETS)),
                suspension=f.string("suspension", None, SUSPENSIONS),
                payload=f.string("payload", None, tuple(p for p in PAYLOADS if p != "none")),
                angles=angles,
                paper_average_reduction=None
                if paper is None
                else f.number("paper_average_reduction"),
            )
        )
    return tuple(cases)


def _parse_params(table: Any, problems: list[str]) -> dict[str, float]:
    if not isinstance(table, dict):
        problems.append("[controller.params]: must be a table")
        return {}
    out = {}
    for key, value in table.items():
        if (
            isinstance(value, bool)
            or not isinstance(value, int | float)
            or not math.isfinite(value)
        ):
            problems.append(f"[controller.params].{key}: must be a finite number, got {value!r}")
        else:
            out[key] = float(value)
    return out


def _parse_noise(table: Any, problems: list[str]) -> dict[str, dict[str, float]]:
    groups = _Fields(table, "robustness.noise", problems, {"angle", "rate", "tension"})
    out = {}
    for group, value in groups.table.items():
        f = _Fields(
            value, f"robustness.noise.{group}", problems, {"noise_std", "quantization", "bias"}
        )
        out[group] = {k: f.number(k, lo=0.0 if k != "bias" else None) for k in f.table}
    return out


def _parse_disturbance(table: Any, where: str, problems: list[str]) -> Disturbance:
    f = _Fields(table, where, problems, {"signals", "start_s", "duration_s"})
    signals = f.items("signals", str)
    if any(s not in SENSED for s in signals):
        problems.append(f"[{where}].signals: each one of {', '.join(SENSED)}")
    return Disturbance(
        signals=signals,
        start_s=f.number("start_s", lo=0.0),
        duration_s=f.number("duration_s", positive=True),
    )


def check_fmu_file(path: Path | str) -> Path:
    """The FMU file exists and is an FMU (a zip with a modelDescription.xml)."""
    path = Path(path)
    if not path.is_file():
        raise ValidationInputError(f"FMU file {path} not found")
    try:
        with zipfile.ZipFile(path) as zf:
            zf.getinfo("modelDescription.xml")
    except (zipfile.BadZipFile, OSError):
        raise ValidationInputError(f"{path} is not an FMU (not a zip archive)") from None
    except KeyError:
        raise ValidationInputError(f"{path} is not an FMU (no modelDescription.xml)") from None
    return path


# ---- static checks -------------------------------------------------------------------------------


def _result(name: str, problems: Sequence[str], ok_detail: str, **measured: Any) -> CheckResult:
    """A check that passes when it found no problem; the detail names the first problems."""
    if problems:
        more = f" (+{len(problems) - 3} more)" if len(problems) > 3 else ""
        detail = "; ".join(problems[:3]) + more
    else:
        detail = ok_detail
    return CheckResult(name, not problems, detail, {"problems": list(problems), **measured})


def check_fmi_validation(fmu: Path) -> CheckResult:
    """fmpy's static validation of modelDescription.xml (schema, names, structure, units)."""
    from fmpy.validation import validate_fmu

    problems = validate_fmu(str(fmu))
    return _result("fmi_validation", problems, "fmpy.validation: no problem")


def fmutool_path() -> Path | None:
    """fmutool (fmu-manipulation-toolbox) next to this Python, or on PATH."""
    local = Path(sys.executable).parent / "fmutool"
    if local.is_file():
        return local
    found = shutil.which("fmutool")
    return Path(found) if found else None


def check_fmutool(fmu: Path) -> CheckResult:
    """`fmutool -input FMU -check`: generic conformity and semantic checks against FMI 2.0."""
    tool = fmutool_path()
    if tool is None:
        return _result(
            "fmutool_check", ["fmutool not found (pip install fmu-manipulation-toolbox)"], ""
        )
    proc = subprocess.run(
        [str(tool), "-input", str(fmu), "-check"], capture_output=True, text=True, timeout=300
    )
    out = proc.stdout + proc.stderr
    problems = [
        line.split("|", 1)[-1].strip()
        for line in out.splitlines()
        if re.search(r"\b(ERROR|CRITICAL)\b", line)
    ]
    if proc.returncode != 0 and not problems:
        problems.append(f"fmutool exited with status {proc.returncode}")
    for needed in ("compliant with FMI-2.0", "No semantic error"):
        if needed not in out and not problems:
            problems.append(f"fmutool did not report '{needed}'")
    return _result("fmutool_check", problems, "compliant with FMI-2.0, no semantic error")


def required_variables() -> list:
    """The controller interface from fmus/controller/variables.toml: every input and output,
    and every parameter the orchestrator or the rig sets (so it cannot drift from the spec)."""
    from exudyn_model.configs import CONFIGS
    from fmus.build import FMUS_DIR
    from fmus.spec import load_spec
    from orchestrator.run import default_controller_params

    spec = load_spec(FMUS_DIR / "controller" / "variables.toml")
    set_by_us = set(default_controller_params(CONFIGS["rig"]())) | {"mode"}
    return [
        v
        for v in spec.variables
        if v.causality in ("input", "output")
        or (v.causality == "parameter" and v.name in set_by_us)
    ]


def check_interface(fmu: Path) -> CheckResult:
    """FMI 2.0 Co-Simulation, and each required variable with its causality, type and unit."""
    from fmpy import read_model_description

    try:
        md = read_model_description(str(fmu))
    except Exception as exc:  # any unreadable description is the same finding
        return _result("interface", [f"modelDescription.xml unreadable: {exc}"], "")
    problems = []
    if md.fmiVersion != "2.0":
        problems.append(f"fmiVersion is {md.fmiVersion!r}, not '2.0'")
    if md.coSimulation is None:
        problems.append("no Co-Simulation interface")
    have = {v.name: v for v in md.modelVariables}
    required = required_variables()
    for var in required:
        got = have.get(var.name)
        if got is None:
            problems.append(f"{var.name}: missing ({var.causality} {var.type})")
            continue
        for what, want, found in (
            ("causality", var.causality, got.causality),
            ("type", var.type, got.type),
            ("unit", var.unit or "", got.unit or ""),
        ):
            if want != found:
                problems.append(f"{var.name}: {what} {found!r}, expected {want!r}")
    return _result(
        "interface", problems, f"{len(required)} required variables present", required=len(required)
    )


def fmi2_functions() -> list[str]:
    """Every function of the FMI 2.0 standard, read from the standard header we build with."""
    from fmus.build import COMMON_DIR

    header = (COMMON_DIR / "fmi2" / "fmi2Functions.h").read_text()
    return re.findall(r"FMI2_Export\s+fmi2\w+TYPE\s+(fmi2\w+)\s*;", header)


def _binary_name() -> str:
    return {"linux": "linux64", "darwin": "darwin64", "win32": "win64"}.get(sys.platform, "")


def check_exports(fmu: Path) -> CheckResult:
    """The platform binary loads with every symbol resolved (RTLD_NOW) and exports every
    fmi2* function of the standard (dlsym), and reports FMI version 2.0."""
    from fmpy import read_model_description

    md = read_model_description(str(fmu))
    ident = md.coSimulation.modelIdentifier if md.coSimulation else md.modelName
    ext = {"linux": ".so", "darwin": ".dylib", "win32": ".dll"}.get(sys.platform, ".so")
    member = f"binaries/{_binary_name()}/{ident}{ext}"
    wanted = fmi2_functions()
    with tempfile.TemporaryDirectory(prefix="mtaps-validate-") as tmp:
        try:
            with zipfile.ZipFile(fmu) as zf:
                zf.extract(member, tmp)
        except KeyError:
            return _result("exports", [f"no binary {member} for this platform"], "")
        try:
            lib = ctypes.CDLL(str(Path(tmp) / member), mode=os.RTLD_NOW | os.RTLD_LOCAL)
        except OSError as exc:
            return _result("exports", [f"{member} does not load: {exc}"], "")
        missing = [name for name in wanted if not hasattr(lib, name)]
        version = ""
        if not missing:
            lib.fmi2GetVersion.restype = ctypes.c_char_p
            version = (lib.fmi2GetVersion() or b"").decode()
    problems = [f"{name} not exported" for name in missing]
    if not missing and version != "2.0":
        problems.append(f"fmi2GetVersion() returns {version!r}, not '2.0'")
    return _result(
        "exports", problems, f"all {len(wanted)} fmi2* functions exported", functions=len(wanted)
    )


def check_sources(fmu: Path) -> CheckResult:
    """The C sources listed in modelDescription.xml travel inside the FMU (sources/)."""
    from fmpy import read_model_description

    md = read_model_description(str(fmu))
    listed = [
        src
        for config in md.buildConfigurations
        for file_set in config.sourceFileSets
        for src in file_set.sourceFiles
    ]
    with zipfile.ZipFile(fmu) as zf:
        names = set(zf.namelist())
    problems = [
        f"sources/{src} listed but not in the FMU"
        for src in listed
        if f"sources/{src}" not in names
    ]
    if not listed:
        problems.append("modelDescription.xml lists no source files")
    return _result("sources", problems, f"{len(listed)} source files inside", files=listed)


# ---- simulation runs -----------------------------------------------------------------------------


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


def build_scenario(spec: RunSpec, rig: Rig, fmu: Path, fmu_dir: Path) -> Scenario:
    """The run as a scenario dict, through parse_scenario with the FMU under test."""
    from orchestrator.scenario import parse_scenario
    from orchestrator.sensors import SensorSpec

    case = spec.case
    raw: dict[str, Any] = {
        "name": spec.key,
        "description": f"mtaps validate: {case.label}",
        "time": {"stop": rig.stop_s, "step": rig.step_s},
        "evaluation": {"window_s": rig.window_s},
        "plant": {"config": "rig", "payload": case.payload, "suspension": case.suspension},
        "ship": {"preset": case.condition},
        "controller": {
            "mode": rig.mode if spec.controlled else "off",
            "fmu": str(Path(fmu).resolve()),
            "params": {**rig.band_params(), **rig.controller_params},
        },
        "sensors": {"seed": rig.noise_seed, **spec.sensors},
        "events": list(spec.events),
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
    from orchestrator.run import Recorder, build_master

    t0 = time.perf_counter()
    try:
        sc = build_scenario(spec, rig, fmu, fmu_dir)
    except ValueError as exc:  # ScenarioError: the FMU lacks what the scenario needs
        return RunOutcome(spec.key, None, f"scenario rejected: {exc}")
    recorder = Recorder(sc.n_steps)
    error = None
    master = None
    try:
        master, params = build_master(sc, [recorder])
        master.initialize(params)
        for _ in range(sc.n_steps):
            master.step()
    except Exception as exc:  # any failure of the FMU under test is a finding, not a crash
        error = f"{type(exc).__name__}: {exc}"
    finally:
        if master is not None:
            try:
                master.terminate()
            except Exception:  # already failed: the first error is the one to report
                pass
    series = recorder.series() if recorder.rows else None
    return RunOutcome(spec.key, series, error, time.perf_counter() - t0)


def _sensor_table(rig: Rig, delay_steps: int = 0, noise: bool = False) -> dict[str, dict]:
    """[sensors] entries for every sensed signal: the rig's noise, a delay, or both."""
    out = {}
    for name in SENSED:
        group = "tension" if name in TENSIONS else "rate" if name in RATES else "angle"
        entry = dict(rig.noise.get(group, {})) if noise and name != "hoist_length" else {}
        if delay_steps:
            entry["delay_s"] = delay_steps * rig.step_s
        if entry:
            out[name] = entry
    return out


def run_specs(rig: Rig) -> list[RunSpec]:
    """Every simulation the validation needs: per case off and on, the robustness runs, and
    the repeat of one run for the determinism check."""
    specs = []
    burst = rig.nan_burst
    nan_events = tuple(
        {
            "time": burst.start_s,
            "until": burst.start_s + burst.duration_s,
            "target": f"controller.{name}",
            "kind": "input",
            "value": math.nan,
        }
        for name in burst.signals
    )
    for case in rig.cases:
        c = case.slug
        specs += [RunSpec(f"{c}/off", case, False), RunSpec(f"{c}/on", case, True)]
        specs.append(RunSpec(f"{c}/noise", case, True, _sensor_table(rig, noise=True)))
        specs += [
            RunSpec(f"{c}/delay_{n}", case, True, _sensor_table(rig, delay_steps=n))
            for n in rig.delays_steps
        ]
        specs.append(RunSpec(f"{c}/dropout", case, True, dropout=rig.dropout))
        specs.append(RunSpec(f"{c}/nan_burst", case, True, events=nan_events))
    first = rig.cases[rig.determinism_case]
    specs.append(RunSpec("determinism/repeat", first, True, _sensor_table(rig, noise=True)))
    return specs


def _worker_context() -> multiprocessing.context.BaseContext:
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
    with ProcessPoolExecutor(max_workers=workers, mp_context=_worker_context()) as pool:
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
        off, on = runs[f"{case.slug}/off"], runs[f"{case.slug}/on"]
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
            "reduction": {a: round(r, 4) for a, r in red.items()},
            "average_reduction": round(float(np.mean(list(red.values()))), 4),
            "paper_average_reduction": case.paper_average_reduction,
        }
    avgs = ", ".join(f"{k} {v['average_reduction']:.0%}" for k, v in measured.items())
    return _result(
        "swing_reduction",
        problems,
        f"average reduction {avgs} (>= {rig.min_average_reduction:.0%})",
        cases=measured,
        min_average_reduction=rig.min_average_reduction,
    )


def _controlled(rig: Rig, runs: Mapping[str, RunOutcome]) -> list[tuple[Case, RunOutcome]]:
    return [(case, runs[f"{case.slug}/on"]) for case in rig.cases]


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
    return _result(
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
    return _result(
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
    transient while it recovers is measured and reported (`transient_swing_ratio`), not
    gated. Noise and delay last the whole run, so they are judged over the usual window."""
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
        figures["transient_swing_ratio"] = round(
            _swing_ratio(
                amplitudes(run.series, case.angles, rig.window_s),
                amplitudes(off.series, case.angles, rig.window_s),
            ),
            4,
        )
    return problems, figures


def check_robust(
    name: str, suffixes: Sequence[str], rig: Rig, runs: Mapping[str, RunOutcome], what: str
) -> CheckResult:
    problems, measured = [], {}
    for case in rig.cases:
        off = runs[f"{case.slug}/off"]
        for suffix in suffixes:
            run = runs[f"{case.slug}/{suffix}"]
            disturbance = {"dropout": rig.dropout, "nan_burst": rig.nan_burst}.get(suffix)
            found, figures = robust_problems(
                case, run, off, rig, burst=suffix == "nan_burst", disturbance=disturbance
            )
            tag = case.label if len(suffixes) == 1 else f"{case.label} {suffix}"
            problems += [f"{tag}: {p}" for p in found]
            measured[tag] = figures
    worst = max((f.get("max_swing_ratio", math.nan) for f in measured.values()), default=math.nan)
    return _result(
        name,
        problems,
        f"{what}: stable (swing <= {worst:.2f} x uncontrolled), bands held",
        runs=measured,
    )


def check_determinism(a: RunOutcome, b: RunOutcome) -> CheckResult:
    """Two runs of the same scenario: every recorded array bit-identical."""
    if not a.ok or not b.ok:
        bad = a if not a.ok else b
        return _result("determinism", [f"{bad.key} failed: {bad.error}"], "")
    problems = []
    if set(a.series) != set(b.series):
        problems.append("the runs recorded different signals")
    differ = [
        k for k in sorted(set(a.series) & set(b.series)) if not _same_bits(a.series[k], b.series[k])
    ]
    if differ:
        problems.append(f"{len(differ)} signals differ, e.g. {', '.join(differ[:3])}")
    n = len(a.series["time"])
    return _result(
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


# ---- timing and open-loop bands ------------------------------------------------------------------


def timing_inputs(names: Sequence[str], steps: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Varied inputs for the timing loop: credible rig values (angles +-0.5 rad, rates +-3
    rad/s, tensions 0-60 N, hoist 0.8-1.6 m), and every 50th step one input NaN or +-inf.
    Returns the inputs (steps x inputs) and which steps carry a non-finite input."""
    rng = np.random.default_rng(seed)
    lo = np.array([_input_range(n)[0] for n in names])
    hi = np.array([_input_range(n)[1] for n in names])
    x = lo + (hi - lo) * rng.random((steps, len(names)))
    bad = np.zeros(steps, dtype=bool)
    bad[25::50] = True
    rows = np.nonzero(bad)[0]
    cols = rng.integers(0, len(names), rows.size)
    x[rows, cols] = rng.choice([math.nan, math.inf, -math.inf], rows.size)
    return x, bad


def _input_range(name: str) -> tuple[float, float]:
    if name in ANGLES:
        return -0.5, 0.5
    if name in RATES:
        return -3.0, 3.0
    if name in TENSIONS:
        return 0.0, 60.0
    if name == "hoist_length":
        return 0.8, 1.6
    return 0.0, 0.0  # an input we do not know: hold it at zero


def measure_steps(fmu: Path, params: Mapping[str, float], rig: Rig) -> dict[str, np.ndarray]:
    """Step the FMU alone rig.timing_steps times through FmuComponent's cached ctypes path
    (set inputs, fmi2DoStep, get outputs), timing each step (wall clock and thread CPU time)
    and keeping its commands and fault output. Inputs are written outside the timed part.

    Then the slowest rig.recheck_steps inputs are stepped rig.recheck_repeats times more and
    each keeps its fastest time: an input that is slow in the FMU is slow every time, while a
    preemption of the host rarely hits the same input twice. The worst of those is the
    repeatable worst case."""
    from orchestrator.fmu import FmuComponent

    comp = FmuComponent(fmu, "controller")
    comp.setup(0.0, params)
    try:
        names = list(comp.inputs)
        x, bad = timing_inputs(names, rig.timing_steps, rig.timing_seed)
        ins, outs = comp.input_buffers(), comp.output_buffers()
        targets = [ins[n] for n in names]
        cmd_bufs = [outs[f"tension_cmd_{j}"] for j in range(1, N_TAGLINES + 1)]
        fault_buf, fault_i = outs["fault"]
        n, h = rig.timing_steps, rig.step_s
        wall, cpu = np.empty(n, dtype=np.int64), np.empty(n, dtype=np.int64)
        cmd, fault = np.empty((n, N_TAGLINES)), np.empty(n, dtype=np.int64)
        gc_was_on = gc.isenabled()
        gc.disable()  # a collection is the host's pause, not the FMU's
        try:
            for k in range(n):
                wall[k], cpu[k] = _timed_step(comp, targets, x[k].tolist(), k * h, h)
                cmd[k] = [buf[i] for buf, i in cmd_bufs]
                fault[k] = fault_buf[fault_i]
            slowest = np.argsort(wall)[-rig.recheck_steps :]
            recheck = np.array(
                [
                    min(
                        _timed_step(comp, targets, x[k].tolist(), (n + r) * h, h)[0]
                        for r in range(rig.recheck_repeats)
                    )
                    for k in slowest
                ],
                dtype=np.int64,
            )
        finally:
            if gc_was_on:
                gc.enable()
    finally:
        comp.terminate()
    return {
        "wall_ns": wall,
        "cpu_ns": cpu,
        "recheck_wall_ns": recheck,
        "cmd": cmd,
        "fault": fault,
        "bad": bad,
    }


def _timed_step(
    comp: Any, targets: Sequence[tuple[Any, int]], values: Sequence[float], t: float, h: float
) -> tuple[int, int]:
    """Write the inputs, then time one do_step: (wall ns, thread CPU ns)."""
    for (buf, i), value in zip(targets, values, strict=True):
        buf[i] = value
    c0, t0 = time.thread_time_ns(), time.perf_counter_ns()
    comp.do_step(t, h)
    t1, c1 = time.perf_counter_ns(), time.thread_time_ns()
    return t1 - t0, c1 - c0


def timing_params(rig: Rig) -> dict[str, float]:
    """The parameters the closed-loop runs give the FMU (first case's plant)."""
    from exudyn_model.configs import CONFIGS
    from orchestrator.run import default_controller_params
    from orchestrator.scenario import CONTROLLER_MODES

    case = rig.cases[0]
    params = default_controller_params(CONFIGS["rig"](case.suspension, case.payload))
    params.update(rig.band_params())
    params.update(rig.controller_params)
    params["mode"] = CONTROLLER_MODES[rig.mode]
    return params


def timed_steps(fmu: Path, rig: Rig) -> dict[str, Any]:
    """measure_steps in a worker process (an FMU that crashes cannot take validate down)."""
    with ProcessPoolExecutor(max_workers=1, mp_context=_worker_context()) as pool:
        try:
            return pool.submit(measure_steps, fmu, timing_params(rig), rig).result()
        except BrokenProcessPool:
            return {"error": "the timing process crashed (in the FMU?)"}
        except Exception as exc:  # the FMU failed to load or step
            return {"error": f"{type(exc).__name__}: {exc}"}


def check_timing(steps: Mapping[str, Any], rig: Rig) -> CheckResult:
    """p99 and repeatable worst-case wall-clock step time against the rig's loop budget."""
    if "error" in steps:
        return _result("timing", [steps["error"]], "")
    wall, cpu = steps["wall_ns"] * 1e-9, steps["cpu_ns"] * 1e-9
    worst = float(np.max(steps["recheck_wall_ns"])) * 1e-9
    figures = {
        "steps": int(wall.size),
        "wall_median_s": float(np.median(wall)),
        "wall_p99_s": float(np.percentile(wall, 99)),
        "wall_p99_99_s": float(np.percentile(wall, 99.99)),
        "wall_max_s": float(wall.max()),
        "cpu_p99_s": float(np.percentile(cpu, 99)),
        "cpu_max_s": float(cpu.max()),
        "worst_case_s": worst,
        "rechecked_steps": int(np.size(steps["recheck_wall_ns"])),
        "p99_budget_s": rig.p99_budget_s,
        "max_budget_s": rig.max_budget_s,
    }
    problems = []
    if not figures["wall_p99_s"] <= rig.p99_budget_s:
        problems.append(f"p99 {_us(figures['wall_p99_s'])} > budget {_us(rig.p99_budget_s)}")
    if not worst <= rig.max_budget_s:
        problems.append(f"worst case {_us(worst)} > budget {_us(rig.max_budget_s)}")
    detail = (
        f"p99 {_us(figures['wall_p99_s'])} (<= {_us(rig.p99_budget_s)}), worst case "
        f"{_us(worst)} (<= {_us(rig.max_budget_s)}; single-sample max {_us(figures['wall_max_s'])}"
        f" wall, {_us(figures['cpu_max_s'])} CPU) over {wall.size} steps"
    )
    return _result("timing", problems, detail, **figures)


def check_open_loop_bands(steps: Mapping[str, Any], rig: Rig) -> CheckResult:
    """The timing steps' commands: inside the bands for every input; at the pretensions with
    fault = 1 for a non-finite input; fault = 0 for credible ones (design.md section 5)."""
    if "error" in steps:
        return _result("open_loop_bands", [steps["error"]], "")
    cmd, fault, bad = steps["cmd"], steps["fault"], steps["bad"]
    lo = np.array([rig.band(j)[0] for j in range(N_TAGLINES)]) - rig.band_tolerance
    hi = np.array([rig.band(j)[1] for j in range(N_TAGLINES)]) + rig.band_tolerance
    problems = []
    outside = ~((cmd >= lo) & (cmd <= hi))
    for j in range(N_TAGLINES):
        n = int(np.count_nonzero(outside[:, j]))
        if n:
            col = cmd[:, j]
            problems.append(
                f"tension_cmd_{j + 1} outside its band at {n} steps "
                f"({np.nanmin(col):.2f}..{np.nanmax(col):.2f} N)"
            )
    pretension = np.array(rig.F_s)
    not_safe = bad & ~np.all(np.abs(cmd - pretension) <= rig.band_tolerance, axis=1)
    if np.any(fault[bad] != 1):
        problems.append(
            f"fault not raised for {int(np.count_nonzero(fault[bad] != 1))} non-finite inputs"
        )
    if np.any(not_safe):
        problems.append(
            f"pretensions not commanded for {int(np.count_nonzero(not_safe))} non-finite inputs"
        )
    if np.any(fault[~bad] != 0):
        problems.append(
            f"fault raised for {int(np.count_nonzero(fault[~bad] != 0))} credible inputs"
        )
    return _result(
        "open_loop_bands",
        problems,
        f"{cmd.shape[0]} varied inputs ({int(bad.sum())} non-finite): commands in band, "
        "fault and pretensions on non-finite inputs",
        steps=int(cmd.shape[0]),
        non_finite_steps=int(bad.sum()),
    )


def _us(seconds: float) -> str:
    return f"{seconds * 1e6:.1f} us"


# ---- the whole validation ------------------------------------------------------------------------


@dataclass
class Validation:
    """Everything one `mtaps validate` found: the checks, the record, where the report is."""

    fmu: Path
    rig: Rig
    checks: list[CheckResult]
    record: Record
    out_dir: Path
    files: list[Path] = field(default_factory=list)
    wall_s: float = 0.0

    @property
    def passed(self) -> bool:
        return self.record.passed


def static_checks(fmu: Path) -> list[Callable[[], CheckResult]]:
    return [
        lambda: check_fmi_validation(fmu),
        lambda: check_fmutool(fmu),
        lambda: check_interface(fmu),
        lambda: check_exports(fmu),
        lambda: check_sources(fmu),
    ]


def dynamic_checks(rig: Rig, runs: Mapping[str, RunOutcome]) -> list[Callable[[], CheckResult]]:
    delays = [f"delay_{n}" for n in rig.delays_steps]
    c0 = rig.cases[rig.determinism_case].slug
    return [
        lambda: check_swing_reduction(rig, runs),
        lambda: check_tension_bands(rig, runs),
        lambda: check_no_slack(rig, runs),
        lambda: check_robust("robust_noise", ["noise"], rig, runs, "sensor noise"),
        lambda: check_robust("robust_delay", delays, rig, runs, f"delays {rig.delays_steps} steps"),
        lambda: check_robust("robust_dropout", ["dropout"], rig, runs, "stuck sensor"),
        lambda: check_robust(
            "robust_nan_burst", ["nan_burst"], rig, runs, "NaN burst, fault raised and cleared"
        ),
        lambda: check_determinism(runs[f"{c0}/noise"], runs["determinism/repeat"]),
    ]


def guarded(name: str, make: Callable[[], CheckResult]) -> CheckResult:
    """A static check that cannot crash validate: an FMU that breaks the check fails it."""
    try:
        return make()
    except Exception as exc:  # a malformed FMU can break fmpy or zipfile in many ways
        return _result(name, [f"check could not run: {type(exc).__name__}: {exc}"], "")


def not_run(names: Sequence[str], reason: str) -> list[CheckResult]:
    return [CheckResult(n, False, f"not run: {reason}") for n in names]


def validate(
    fmu: Path | str,
    rig: Rig,
    out_dir: Path | str,
    fmu_dir: Path | str = "build/fmus",
    workers: int = 2,
    say: Callable[[str], None] = print,
) -> Validation:
    """Run every check on `fmu` against `rig`, write the report and the record into out_dir."""
    t_start = time.perf_counter()
    fmu, out_dir, fmu_dir = Path(fmu).resolve(), Path(out_dir), Path(fmu_dir).resolve()
    checks: list[CheckResult] = []

    def done(result: CheckResult) -> None:
        result = dataclasses.replace(result, measured=_json_safe(result.measured))
        checks.append(result)
        say(progress_line(len(checks), result))

    for name, make in zip(CHECKS, static_checks(fmu), strict=False):
        done(guarded(name, make))
    drivable = all(c.passed for c in checks if c.name in ("interface", "exports"))
    runs: dict[str, RunOutcome] = {}
    if drivable:
        specs = run_specs(rig)
        say(f"      simulating {len(specs)} runs of {rig.stop_s:g} s on {workers} worker(s) ...")
        t0 = time.perf_counter()
        runs = run_all(specs, rig, fmu, fmu_dir, workers)
        say(f"      {len(specs)} runs in {time.perf_counter() - t0:.1f} s")
        for make in dynamic_checks(rig, runs):
            done(make())
        say(f"      timing {rig.timing_steps} steps ...")
        steps = timed_steps(fmu, rig)
        done(check_timing(steps, rig))
        done(check_open_loop_bands(steps, rig))
    else:
        for result in not_run(
            CHECKS[len(checks) :], "the FMU cannot be driven (interface/exports)"
        ):
            done(result)
    out_dir.mkdir(parents=True, exist_ok=True)
    record = make_record(fmu, checks, rig.path)
    v = Validation(fmu, rig, checks, record, out_dir)
    v.files.append(write_record(record, out_dir / RECORD_NAME))
    v.files += write_plots(rig, runs, out_dir)
    v.files += [out_dir / name for name in REPORT_FILES]
    v.wall_s = time.perf_counter() - t_start
    write_reports(v)
    return v


# ---- report --------------------------------------------------------------------------------------


def progress_line(n: int, result: CheckResult) -> str:
    mark = "PASS" if result.passed else "FAIL"
    return f"[{n:2d}/{len(CHECKS)}] {result.name:<17s} {mark}  {result.detail}"


def verdict_table(checks: Sequence[CheckResult]) -> str:
    """Markdown table of every check: name, PASS/FAIL, the one-line detail."""
    lines = ["| check | result | detail |", "| --- | --- | --- |"]
    for c in checks:
        detail = c.detail.replace("|", "\\|")
        lines.append(f"| {c.name} | {'PASS' if c.passed else '**FAIL**'} | {detail} |")
    return "\n".join(lines)


def reduction_table(check: CheckResult) -> str:
    """Per case and angle: amplitude without and with control, reduction, the paper's claim."""
    lines = [
        "| case | angle | without / deg | with / deg | reduction | case average | paper average |",
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]
    for label, c in check.measured.get("cases", {}).items():
        paper, avg = _fmt(c["paper_average_reduction"], ".1%"), _fmt(c["average_reduction"], ".1%")
        for a, r in c["reduction"].items():
            off, on = _fmt(c["amplitude_off_deg"][a], ".3f"), _fmt(c["amplitude_on_deg"][a], ".3f")
            lines.append(f"| {label} | {a} | {off} | {on} | {_fmt(r, '.1%')} | {avg} | {paper} |")
    return "\n".join(lines)


def tension_table(check: CheckResult, rig: Rig) -> str:
    lines = [
        "| case | tagline | band / N | commanded / N | measured / N |",
        "| --- | --- | --- | --- | --- |",
    ]
    for label, e in check.measured.get("cases", {}).items():
        for j in range(N_TAGLINES):
            lo, hi = rig.band(j)
            cmd = f"{_fmt(e['cmd_min'][j], '.2f')} .. {_fmt(e['cmd_max'][j], '.2f')}"
            meas = f"{_fmt(e['meas_min'][j], '.2f')} .. {_fmt(e['meas_max'][j], '.2f')}"
            lines.append(f"| {label} | {j + 1} | {lo:g} .. {hi:g} | {cmd} | {meas} |")
    return "\n".join(lines)


def robust_table(checks: Sequence[CheckResult]) -> str:
    lines = [
        "| check | run | max swing / uncontrolled | fault samples |",
        "| --- | --- | --- | --- |",
    ]
    for c in checks:
        for tag, f in c.measured.get("runs", {}).items():
            if f:
                ratio = _fmt(f["max_swing_ratio"], ".3f")
                lines.append(f"| {c.name} | {tag} | {ratio} | {f['fault_samples']} |")
    return "\n".join(lines)


def _fmt(value: float | None, spec: str) -> str:
    """A figure for a table; '-' where there is none (NaN became null in the record)."""
    return "-" if value is None or value != value else format(value, spec)


def report_markdown(v: Validation) -> str:
    rec, rig = v.record, v.rig
    by_name = {c.name: c for c in v.checks}
    verdict = "PASS" if v.passed else "FAIL"
    parts = [
        f"# Controller FMU validation: {verdict}",
        "",
        f"- FMU: `{rec.fmu}` (sha256 `{rec.fmu_sha256}`)",
        f"- rig file: `{rec.rig_file}` ({rig.name}, sha256 `{rec.rig_sha256[:16]}…`)",
        f"- created {rec.created_utc}, mtaps {rec.mtaps_version}, {v.wall_s:.0f} s",
        f"- failed: {', '.join(rec.failed_checks) or 'none'}",
        "",
        "## Verdict",
        "",
        verdict_table(v.checks),
    ]
    if "swing_reduction" in by_name and by_name["swing_reduction"].measured.get("cases"):
        parts += [
            "",
            "## Swing without and with control",
            "",
            f"Amplitude = half peak-to-peak over the last {rig.window_s:g} s of {rig.stop_s:g} s. "
            f"Gate: case average >= {rig.min_average_reduction:.0%}, every angle >= "
            f"{rig.min_angle_reduction:.0%}. The paper's figure is reported, not gated "
            "(see the rig file).",
            "",
            reduction_table(by_name["swing_reduction"]),
        ]
    if "tension_bands" in by_name and by_name["tension_bands"].measured.get("cases"):
        parts += [
            "",
            "## Tensions (controlled runs)",
            "",
            tension_table(by_name["tension_bands"], rig),
        ]
    robust = [by_name[n] for n in CHECKS if n.startswith("robust_") and n in by_name]
    if any(c.measured.get("runs") for c in robust):
        parts += ["", "## Robustness", "", robust_table(robust)]
    if "timing" in by_name and "wall_p99_s" in by_name["timing"].measured:
        t = by_name["timing"].measured
        parts += [
            "",
            "## Timing",
            "",
            f"{t['steps']} steps: wall median {_us(t['wall_median_s'])}, p99 "
            f"{_us(t['wall_p99_s'])}, p99.99 {_us(t['wall_p99_99_s'])}, "
            f"max {_us(t['wall_max_s'])}; "
            f"CPU p99 {_us(t['cpu_p99_s'])}, max {_us(t['cpu_max_s'])}. Repeatable worst case "
            f"(the {t['rechecked_steps']} slowest inputs re-timed, fastest of the repeats kept): "
            f"{_us(t['worst_case_s'])}. Budget: p99 {_us(t['p99_budget_s'])}, worst case "
            f"{_us(t['max_budget_s'])}.",
        ]
    plots = [f for f in v.files if f.suffix == ".png"]
    if plots:
        parts += ["", "## Figures", ""] + [f"![{p.stem}]({p.name})" for p in plots]
    failed = [c for c in v.checks if not c.passed]
    if failed:
        parts += ["", "## Problems", ""]
        for c in failed:
            parts.append(f"- **{c.name}**")
            parts += [f"  - {p}" for p in c.measured.get("problems", [c.detail])]
    return "\n".join(parts) + "\n"


def _json_safe(value: Any) -> Any:
    """NaN/inf become null, numpy scalars plain numbers (strict JSON)."""
    if isinstance(value, dict):
        return {str(k): _json_safe(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_json_safe(v) for v in value]
    if hasattr(value, "item"):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def report_json(v: Validation) -> dict:
    rec = v.record
    return _json_safe(
        {
            "format": "mtaps-validation-report/1",
            "verdict": rec.verdict,
            "failed_checks": rec.failed_checks,
            "fmu": rec.fmu,
            "fmu_sha256": rec.fmu_sha256,
            "rig_file": rec.rig_file,
            "rig_sha256": rec.rig_sha256,
            "created_utc": rec.created_utc,
            "mtaps_version": rec.mtaps_version,
            "wall_s": round(v.wall_s, 2),
            "checks": [dataclasses.asdict(c) for c in v.checks],
            "files": [f.name for f in v.files],
        }
    )


def write_reports(v: Validation) -> None:
    """report.md and report.json into the output directory."""
    md, js = (v.out_dir / name for name in REPORT_FILES)
    md.write_text(report_markdown(v))
    js.write_text(json.dumps(report_json(v), indent=2, allow_nan=False) + "\n")


# ---- figures -------------------------------------------------------------------------------------


def write_plots(rig: Rig, runs: Mapping[str, RunOutcome], out_dir: Path) -> list[Path]:
    """Per case: swing angles without/with control, and tensions with their bands."""
    from orchestrator.plots import plot_angles

    files = []
    for case in rig.cases:
        off, on = runs.get(f"{case.slug}/off"), runs.get(f"{case.slug}/on")
        series = {
            label: r.series
            for label, r in (("without control", off), ("with control", on))
            if r is not None and r.series is not None
        }
        if series:
            path = out_dir / f"angles_{case.slug}.png"
            files.append(plot_angles(series, path, f"{case.label}: swing without / with control"))
        if on is not None and on.series is not None:
            files.append(
                plot_tensions(on.series, rig, out_dir / f"tensions_{case.slug}.png", case.label)
            )
    return files


def plot_tensions(series: Mapping[str, np.ndarray], rig: Rig, path: Path, title: str) -> Path:
    """One panel per tagline: commanded and measured tension, the band and the slack limit."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 2, figsize=(11, 6.5), sharex=True)
    t = series["time"]
    for j, ax in enumerate(axes.flat):
        lo, hi = rig.band(j)
        ax.plot(t, series[f"controller.tension_cmd_{j + 1}"], lw=0.9, label="commanded")
        ax.plot(t, series[f"crane.tension_meas_{j + 1}"], lw=0.9, label="measured")
        ax.axhspan(lo, hi, color="green", alpha=0.08, label="band F_s ± delta")
        for y in (lo, hi):
            ax.axhline(y, color="green", lw=0.8, ls="--")
        ax.axhline(rig.min_tension, color="red", lw=0.8, ls=":", label="slack limit")
        ax.set_title(f"tagline {j + 1}")
        ax.set_ylabel("N")
        ax.grid(alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("time / s")
    axes[0, 0].legend(loc="upper right", fontsize=8)
    fig.suptitle(f"{title}: tagline tensions")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
