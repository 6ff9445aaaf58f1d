"""The rig file of `mtaps validate`: the Rig, Case and Disturbance it describes, read and
checked by load_rig.

Kept apart from the checks so a rig file's problems are all found (and named by key) before
any check runs, and so the thresholds have one typed home (gateway/data/paper_rig.toml is the
default, with every threshold's reason).
"""

from __future__ import annotations

import dataclasses
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from gateway.validation.signals import ANGLES, N_TAGLINES, SENSED
from orchestrator.problems import RIG_FILE, Fields, is_finite
from orchestrator.system import CONTROLLED_MODES, POSITIONING

DATA_DIR = Path(__file__).resolve().parent.parent / "data"
DEFAULT_RIG = DATA_DIR / "paper_rig.toml"


class ValidationInputError(ValueError):
    """The FMU file or the rig file cannot be used at all (exit 2, not a failed check)."""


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


#: controller FMU model identifier -> the rig file's table that says how to validate it
SECTIONS = {"MtapsController": "controller", "MtapsPositioner": "positioner"}
#: the orchestrator's [controller] modes each table may name (the first is the default)
SECTION_MODES = {"controller": CONTROLLED_MODES, "positioner": (POSITIONING,)}


@dataclass(frozen=True)
class ControllerSetup:
    """How one controller FMU model is validated on this rig: the mode its closed-loop runs
    use, the parameters set into it (besides the bands), the payloads its design is for, and
    the optional mean-offset gate."""

    section: str
    mode: str
    params: dict[str, float]
    payloads: tuple[str, ...] = ()  # empty: every case
    max_mean_offset: float | None = None  # rad
    offset_angles: tuple[str, ...] = ("theta1", "psi1")


@dataclass(frozen=True)
class DetunedSea:
    """Cases re-run in a sea whose periods are period_factor x their preset's (a sea the
    controller was not designed for)."""

    cases: tuple[int, ...]  # indices into Rig.cases
    period_factor: float
    min_average_reduction: float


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
    detuned: DetunedSea | None = None
    setups: dict[str, ControllerSetup] | None = None  # section -> setup
    model: str = "MtapsController"  # the FMU model this Rig is narrowed to (for_model)
    max_mean_offset: float | None = None  # rad; None: offsets reported, not gated
    offset_angles: tuple[str, ...] = ("theta1", "psi1")
    # the swing over the whole window, the transient of a dropout or NaN burst included, at
    # most this x uncontrolled; None: measured and reported, not gated
    max_transient_swing_ratio: float | None = None

    def for_model(self, model: str) -> Rig:
        """This rig as it applies to one controller FMU model: the mode, parameters, cases and
        offset gate of its table ([controller] or [positioner]). ValidationInputError for a
        model the rig file does not know."""
        section = SECTIONS.get(model)
        if section is None:
            raise ValidationInputError(
                f"{model!r} is not a controller FMU this rig file validates "
                f"(known: {', '.join(SECTIONS)})"
            )
        setup = (self.setups or {}).get(section) or ControllerSetup(
            section, SECTION_MODES[section][0], {}
        )
        keep = [
            k for k, c in enumerate(self.cases) if not setup.payloads or c.payload in setup.payloads
        ]
        if not keep:
            raise ValidationInputError(
                f"rig file {self.path}: [{section}].payloads {list(setup.payloads)} matches no case"
            )
        remap = {old: new for new, old in enumerate(keep)}
        detuned = self.detuned
        if detuned is not None:
            detuned = dataclasses.replace(
                detuned, cases=tuple(remap[k] for k in detuned.cases if k in remap)
            )
        return dataclasses.replace(
            self,
            cases=tuple(self.cases[k] for k in keep),
            mode=setup.mode,
            controller_params=dict(setup.params),
            determinism_case=remap.get(self.determinism_case, 0),
            detuned=detuned,
            model=model,
            max_mean_offset=setup.max_mean_offset,
            offset_angles=setup.offset_angles,
        )

    def band(self, j: int) -> tuple[float, float]:
        """[F_s - delta, F_s + delta] of tagline j (0-based), N."""
        return self.F_s[j] - self.delta[j], self.F_s[j] + self.delta[j]

    def band_params(self) -> dict[str, float]:
        out = {f"F_s_{j + 1}": f for j, f in enumerate(self.F_s)}
        out.update({f"delta_{j + 1}": d for j, d in enumerate(self.delta)})
        return out


def _fields(table: Any, where: str, problems: list[str], allowed: set[str]) -> Fields:
    """Typed reads from one table of the rig file ("[where].key: ..."); problems are
    collected, never raised."""
    return Fields(table, problems, f"[{where}].", f"[{where}]", allowed, RIG_FILE)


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


#: the keys of the top level, [swing] and [timing] (the other tables': their parsers)
_TOP_KEYS = {
    "name",
    "description",
    "run",
    "cases",
    "controller",
    "positioner",
    "bands",
    "swing",
    "robustness",
    "determinism",
    "timing",
}
_SWING_KEYS = {"min_average_reduction", "min_angle_reduction"}
_TIMING_KEYS = {"steps", "seed", "recheck_steps", "recheck_repeats", "p99_budget_s", "max_budget_s"}


def _parse_rig(raw: dict, path: Path, problems: list[str]) -> Rig:
    """Every table of the rig file, in the order its problems are listed: each table's
    unknown keys and its own checks first, then the values read into the Rig."""
    top = _fields(raw, "", problems, _TOP_KEYS)
    step, stop, window = _parse_run(raw.get("run"), problems)
    cases = _parse_cases(raw.get("cases"), problems)
    setups = {
        section: _parse_setup(raw.get(section, {}), section, problems) for section in SECTION_MODES
    }
    bands, F_s, delta = _parse_bands(raw.get("bands"), problems)
    swing = _fields(raw.get("swing"), "swing", problems, _SWING_KEYS)
    rob, transient_gate, delays = _parse_robustness(raw.get("robustness"), problems)
    det_case = _parse_determinism(raw.get("determinism"), cases, problems)
    timing = _fields(raw.get("timing"), "timing", problems, _TIMING_KEYS)
    rig = Rig(
        path=path.resolve(),
        name=top.string("name", path.stem),
        step_s=step,
        stop_s=stop,
        window_s=window,
        cases=cases,
        mode=setups["controller"].mode,
        controller_params=dict(setups["controller"].params),
        F_s=F_s,
        delta=delta,
        band_tolerance=bands.number("tolerance_N", 0.0, minimum=0.0),
        min_tension=bands.number("min_tension_N", 0.0, minimum=0.0),
        min_average_reduction=swing.number("min_average_reduction"),
        min_angle_reduction=swing.number("min_angle_reduction", 0.0),
        max_swing_ratio=rob.number("max_swing_ratio", 1.0, positive=True),
        max_transient_swing_ratio=transient_gate,
        recovery_s=rob.number("recovery_s", 0.0, minimum=0.0),
        noise_seed=rob.integer("noise_seed", 0),
        noise=_parse_noise(rob.data.get("noise", {}), problems),
        delays_steps=delays,
        fault_latency_steps=rob.integer("fault_latency_steps", 0),
        dropout=_parse_disturbance(rob.data.get("dropout"), "robustness.dropout", problems),
        nan_burst=_parse_disturbance(rob.data.get("nan_burst"), "robustness.nan_burst", problems),
        determinism_case=det_case,
        timing_steps=timing.integer("steps", 100_000, minimum=100),
        timing_seed=timing.integer("seed", 0),
        recheck_steps=timing.integer("recheck_steps", 100, minimum=1),
        recheck_repeats=timing.integer("recheck_repeats", 5, minimum=1),
        p99_budget_s=timing.number("p99_budget_s", positive=True),
        max_budget_s=timing.number("max_budget_s", positive=True),
        detuned=_parse_detuned(rob.data.get("detuned_sea"), len(cases), problems),
        setups=setups,
        max_mean_offset=setups["controller"].max_mean_offset,
        offset_angles=setups["controller"].offset_angles,
    )
    _check_recovery(rig, problems)
    return rig


def _parse_run(table: Any, problems: list[str]) -> tuple[float, float, float]:
    """[run]: (step_s, stop_s, window_s), a whole number of steps, the window inside the run."""
    run = _fields(table, "run", problems, {"step_s", "stop_s", "window_s"})
    step, stop = run.number("step_s", positive=True), run.number("stop_s", positive=True)
    window = run.number("window_s", positive=True)
    if step > 0 and stop > 0 and abs(stop / step - round(stop / step)) > 1e-6:
        problems.append(f"[run].stop_s: {stop} s is not a whole number of {step} s steps")
    if window > stop:
        problems.append(f"[run].window_s: {window} s is longer than the run ({stop} s)")
    return step, stop, window


def _parse_bands(
    table: Any, problems: list[str]
) -> tuple[Fields, tuple[float, ...], tuple[float, ...]]:
    """[bands]: the table (its tolerance and slack limit are read with the rest), F_s and
    delta of each tagline, every delta in [0, F_s)."""
    bands = _fields(table, "bands", problems, {"F_s", "delta", "tolerance_N"} | {"min_tension_N"})
    F_s, delta = bands.items("F_s", float, N_TAGLINES), bands.items("delta", float, N_TAGLINES)
    if F_s and delta and any(d < 0 or d >= f for f, d in zip(F_s, delta, strict=True)):
        problems.append(
            "[bands]: every delta must be in [0, F_s) (a band reaching 0 N commands a slack "
            "tagline)"
        )
    return bands, F_s, delta


def _parse_robustness(
    table: Any, problems: list[str]
) -> tuple[Fields, float | None, tuple[int, ...]]:
    """[robustness]: the table (its other values are read with the rest), the optional
    transient gate and the delays, each at least one step."""
    rob = _fields(
        table,
        "robustness",
        problems,
        {"max_swing_ratio", "recovery_s", "noise_seed", "delays_steps", "fault_latency_steps"}
        | {"noise", "dropout", "nan_burst", "detuned_sea", "max_transient_swing_ratio"},
    )
    # optional: without it the transient of a dropout or burst is reported, not gated
    transient_gate = (
        rob.number("max_transient_swing_ratio", positive=True)
        if "max_transient_swing_ratio" in rob.data
        else None
    )
    delays = rob.items("delays_steps", int)
    if any(d < 1 for d in delays):
        problems.append("[robustness].delays_steps: delays must be >= 1 step")
    return rob, transient_gate, delays


def _parse_determinism(table: Any, cases: tuple[Case, ...], problems: list[str]) -> int:
    """[determinism].case: the index of the case run twice."""
    det = _fields(table, "determinism", problems, {"case"})
    det_case = det.integer("case", 0)
    if cases and det_case >= len(cases):
        problems.append(f"[determinism].case: {det_case} but there are {len(cases)} cases")
    return det_case


def _check_recovery(rig: Rig, problems: list[str]) -> None:
    """The dropout and the NaN burst end recovery_s before the run does."""
    for d, where in ((rig.dropout, "dropout"), (rig.nan_burst, "nan_burst")):
        if d.start_s + d.duration_s + rig.recovery_s >= rig.stop_s:
            problems.append(
                f"[robustness.{where}]: must end recovery_s ({rig.recovery_s} s) before the "
                f"run does ({rig.stop_s} s)"
            )


def _parse_cases(items: Any, problems: list[str]) -> tuple[Case, ...]:
    from exudyn_model.params import PAYLOADS, SUSPENSIONS
    from orchestrator.system import SHIP_PRESETS

    if not isinstance(items, list) or not items:
        problems.append("[[cases]]: at least one case is required")
        return ()
    cases = []
    keys = {"condition", "suspension", "payload", "angles", "paper_average_reduction"}
    for n, item in enumerate(items, 1):
        f = _fields(item, f"cases #{n}", problems, keys)
        angles = f.items("angles", str)
        if any(a not in ANGLES for a in angles):
            problems.append(f"[cases #{n}].angles: each one of {', '.join(ANGLES)}")
        paper = f.data.get("paper_average_reduction")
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


def _parse_setup(table: Any, section: str, problems: list[str]) -> ControllerSetup:
    """[controller] (MtapsController) or [positioner] (MtapsPositioner)."""
    from exudyn_model.params import PAYLOADS

    f = _fields(
        table,
        section,
        problems,
        {"mode", "params", "payloads", "max_mean_offset", "offset_angles"},
    )
    modes = SECTION_MODES[section]
    mode = f.string("mode", modes[0], modes)
    payloads = f.items("payloads", str) if "payloads" in f.data else ()
    if any(p not in PAYLOADS for p in payloads):
        problems.append(f"[{section}].payloads: each one of {', '.join(PAYLOADS)}")
    angles = f.items("offset_angles", str) if "offset_angles" in f.data else ("theta1", "psi1")
    if any(a not in ANGLES for a in angles):
        problems.append(f"[{section}].offset_angles: each one of {', '.join(ANGLES)}")
    offset = f.number("max_mean_offset", positive=True) if "max_mean_offset" in f.data else None
    return ControllerSetup(
        section=section,
        mode=mode,
        params=_parse_params(f.data.get("params", {}), f"{section}.params", problems),
        payloads=payloads,
        max_mean_offset=offset,
        offset_angles=angles,
    )


def _parse_detuned(table: Any, n_cases: int, problems: list[str]) -> DetunedSea | None:
    if table is None:
        return None
    f = _fields(
        table,
        "robustness.detuned_sea",
        problems,
        {"cases", "period_factor", "min_average_reduction"},
    )
    cases = f.items("cases", int)
    if any(not 0 <= k < n_cases for k in cases):
        problems.append(f"[robustness.detuned_sea].cases: indices into [[cases]], 0..{n_cases - 1}")
    factor = f.number("period_factor", positive=True)
    if factor == 1.0:
        problems.append("[robustness.detuned_sea].period_factor: 1.0 is the design sea itself")
    return DetunedSea(
        cases=tuple(cases),
        period_factor=factor,
        min_average_reduction=f.number("min_average_reduction", 0.0),
    )


def _parse_params(table: Any, where: str, problems: list[str]) -> dict[str, float]:
    if not isinstance(table, dict):
        problems.append(f"[{where}]: must be a table")
        return {}
    out = {}
    for key, value in table.items():
        if not is_finite(value):
            problems.append(f"[{where}].{key}: must be a finite number, got {value!r}")
        else:
            out[key] = float(value)
    return out


def _parse_noise(table: Any, problems: list[str]) -> dict[str, dict[str, float]]:
    groups = _fields(table, "robustness.noise", problems, {"angle", "rate", "tension"})
    out = {}
    for group, value in groups.data.items():
        f = _fields(
            value, f"robustness.noise.{group}", problems, {"noise_std", "quantization", "bias"}
        )
        out[group] = {k: f.number(k, minimum=0.0 if k != "bias" else None) for k in f.data}
    return out


def _parse_disturbance(table: Any, where: str, problems: list[str]) -> Disturbance:
    f = _fields(table, where, problems, {"signals", "start_s", "duration_s"})
    signals = f.items("signals", str)
    if any(s not in SENSED for s in signals):
        problems.append(f"[{where}].signals: each one of {', '.join(SENSED)}")
    return Disturbance(
        signals=signals,
        start_s=f.number("start_s", minimum=0.0),
        duration_s=f.number("duration_s", positive=True),
    )
