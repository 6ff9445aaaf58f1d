"""Scenario files (TOML, design.md section 6): load and validate into a Scenario.

Validation collects every problem at once, each naming the file and the key, so a user fixes
a scenario in one pass. The common wiring (ship -> crane -> controller -> crane) is the
default; a scenario only states what differs. Angles are given in degrees in fields named
`*_deg` and converted to SI here; everything inside is SI.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import tomllib
from pathlib import Path
from typing import Any

from exudyn_model.params import PAYLOADS, SUSPENSIONS, CraneParams
from orchestrator.master import ALGORITHMS, Connection, Event
from orchestrator.metrics import DEFAULT_DWELL_S
from orchestrator.problems import Fields, did_you_mean
from orchestrator.scenario.checks import (
    GAMMA_RANGE,
    IRREGULAR_KEYS,
    METRICS,
    MODE_IN_PARAMS,
    N_COMPONENTS_RANGE,
    RAO_BAND,
    REGULAR_KEYS,
    SPECTRA,
    check_ship,
    dnv_gamma,
    effective_controller,
    event_problem,
    metric_hint,
    name_problem,
    plant_problems,
    range_problem,
    rao_band,
    relation_problems,
)
from orchestrator.scenario.raos import RaoError, read_raos
from orchestrator.sensors import SensorSpec
from orchestrator.signals import ANGLES, HEAVE, TENSION_CMDS
from orchestrator.system import (
    CONTROLLER_FMUS,
    CRANE_INPUTS,
    CRANE_OUTPUTS,
    DEFAULT_WIRING,
    MODES,
    POSITIONING,
    SHIP_FMU,
    SHIP_PRESETS,
    Check,
    Scenario,
)

DEG = math.pi / 180.0

MAX_STOP_S = 1.0e6  # about 11.6 days of simulated time
MIN_STEP_S = 1.0e-6
MAX_STEPS = 2.0e7  # every step is recorded: ~200 MB per 10 signals at this size
#: An initial swing beyond the horizontal is no swing the plant (or the rig) can start from.
MAX_INITIAL_DEG = 90.0


class ScenarioError(ValueError):
    """A scenario that cannot run; `problems` lists every issue found, each self-contained."""

    def __init__(self, path: Path, problems: list[str]) -> None:
        self.path = Path(path)
        self.problems = problems
        super().__init__("\n".join(f"{path}: {p}" for p in problems))


# ---- loading ---------------------------------------------------------------------------------

TOP_KEYS = {
    "name",
    "paper_ref",
    "paper",
    "description",
    "time",
    "evaluation",
    "master",
    "plant",
    "ship",
    "controller",
    "sensors",
    "events",
    "checks",
    "connections",
}


def load_scenario(path: Path | str, fmu_dir: Path | str = "build/fmus") -> Scenario:
    """Read, parse and validate a scenario file; raises ScenarioError listing every problem."""
    path = Path(path)
    if not path.is_file():
        raise ScenarioError(path, ["file not found"])
    try:
        raw = tomllib.loads(path.read_text())
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ScenarioError(path, [f"not valid TOML: {exc}"]) from exc
    return parse_scenario(raw, path, fmu_dir)


def parse_scenario(raw: dict, path: Path | str, fmu_dir: Path | str = "build/fmus") -> Scenario:
    """Validate an already-read scenario table (a sweep point is one); `path` names it in
    messages and anchors relative FMU paths."""
    path = Path(path)
    problems: list[str] = []
    root = Fields(raw, problems)
    root.keys(TOP_KEYS)
    name = root.string("name", path.stem) if "name" in raw else path.stem
    bad_name = name_problem(name, from_stem="name" not in raw)
    if bad_name:
        problems.append(bad_name)
    paper_ref = root.string("paper_ref", "")
    description = root.string("description", "")

    time = root.table("time", prefix="[time].")
    time.keys({"stop", "step"})
    stop = time.number("stop", positive=True)
    step = time.number("step", 0.01, positive=True)
    if stop is not None and stop > MAX_STOP_S:
        problems.append(f"[time].stop: {stop} s is longer than the {MAX_STOP_S:g} s a run may last")
        stop = None
    if step is not None and step < MIN_STEP_S:
        problems.append(f"[time].step: {step} s is shorter than the {MIN_STEP_S:g} s minimum")
        step = None
    if stop and step and stop / step > MAX_STEPS:
        problems.append(
            f"[time]: {stop / step:.3g} steps is more than the {MAX_STEPS:g} a run "
            "may record; use a longer step or a shorter run"
        )
    elif stop and step and abs(stop / step - round(stop / step)) > 1e-6:
        problems.append(f"[time].stop: {stop} s is not a whole number of {step} s steps")

    ev = root.table("evaluation", prefix="[evaluation].")
    ev.keys({"window_s", "band_deg", "stability_dwell_s"})
    window = ev.number("window_s", stop or 0.0, positive=True)
    band = ev.number("band_deg", 0.5, positive=True)
    dwell = ev.number("stability_dwell_s", DEFAULT_DWELL_S, minimum=0.0)
    if window is not None and stop is not None and window > stop:
        problems.append(f"[evaluation].window_s: {window} s is longer than the run ({stop} s)")
    if band is not None and band > 90.0:
        problems.append(f"[evaluation].band_deg: {band} deg is outside (0, 90] deg")

    master = root.table("master", prefix="[master].")
    master.keys({"algorithm"})
    algorithm = master.choice("algorithm", ALGORITHMS, "jacobi")

    plant = root.table("plant", prefix="[plant].")
    plant.keys({"config", "payload", "suspension", "params", "initial", "taglines"})
    config = plant.choice("config", ["full_scale", "rig"], "full_scale")
    payload = plant.choice("payload", PAYLOADS, "sbp")
    suspension = plant.choice("suspension", SUSPENSIONS, "aspd")
    overrides = plant.table("params").data
    initial_raw = plant.table("initial", prefix="[plant.initial].")
    allowed_initial = {f"{a}_deg" for a in ANGLES}
    initial_raw.keys(allowed_initial)
    initial = {}
    for k in initial_raw.data:
        if k in allowed_initial:
            deg = initial_raw.number(k, 0.0)
            if abs(deg) > MAX_INITIAL_DEG:
                problems.append(
                    f"[plant.initial].{k}: {deg:g} deg is outside "
                    f"[-{MAX_INITIAL_DEG:g}, {MAX_INITIAL_DEG:g}] deg"
                )
            initial[f"{k[:-4]}_0"] = deg * DEG
    taglines_flag = plant.get("taglines", True)
    if not isinstance(taglines_flag, bool):
        problems.append(f"[plant].taglines: must be true or false, got {taglines_flag!r}")
        taglines_flag = True
    plant_p = _plant(config, suspension, payload, overrides, problems)

    ship_table = root.table("ship", prefix="[ship].")
    ship, sea = _ship(ship_table, path)

    ctrl = root.table("controller", prefix="[controller].")
    ctrl.keys({"mode", "params", "fmu", "params_file"})
    mode = ctrl.choice("mode", list(MODES), "tension_law")
    cparams = ctrl.table("params").data
    for k, v in cparams.items():
        if not _finite(v):
            problems.append(f"[controller.params].{k}: must be a finite number, got {v!r}")
    file_params, params_file = _params_file(ctrl, path, problems)

    fmu_dir = Path(fmu_dir)
    fmus = {
        "ship": _fmu_path(ship_table, path, fmu_dir / SHIP_FMU),
        "controller": _fmu_path(ctrl, path, fmu_dir / CONTROLLER_FMUS[mode]),
    }
    known_ports = _known_ports(fmus, problems)
    if known_ports is not None:
        ctrl_params = known_ports["controller.parameters"]
        model = known_ports["controller.model"]
        for k in cparams:
            if k == "mode":
                problems.append(MODE_IN_PARAMS.format(where="[controller.params].mode"))
            elif k not in ctrl_params:
                problems.append(
                    f"[controller.params].{k}: {model} has no such parameter"
                    f"{did_you_mean(k, ctrl_params)}"
                )
            elif _finite(cparams[k]):
                _check_range(k, cparams[k], known_ports, f"[controller.params].{k}", problems)
        for k in file_params:
            if k == "mode":
                where = f"[controller].params_file: {params_file}: mode"
                problems.append(MODE_IN_PARAMS.format(where=where))
            elif k not in ctrl_params:
                problems.append(
                    f"[controller].params_file: {params_file}: {k}: {model} has no such "
                    f"parameter{did_you_mean(k, ctrl_params)}"
                )
            elif k not in cparams:
                where = f"[controller].params_file: {params_file}: {k}"
                _check_range(k, file_params[k], known_ports, where, problems)
        needs = "nx" if mode == POSITIONING else "mode"
        if needs not in ctrl_params:
            problems.append(
                f"[controller].mode: {mode!r} needs a controller FMU with a '{needs}' parameter "
                f"({CONTROLLER_FMUS[mode]}); {fmus['controller']} ({model}) has none"
            )
        elif mode == POSITIONING and step is not None:
            ts = {**known_ports["controller.starts"], **file_params, **cparams}.get("sample_time")
            if _finite(ts) and abs(float(ts) - step) > 1e-9 * step:
                problems.append(
                    f"[time].step: {step} s differs from the positioner's sample_time {ts} s "
                    "(its design holds for one sample time; set [time].step or use a design "
                    "for this step)"
                )
    merged_params = {**file_params, **cparams}  # explicit [controller.params] win
    if mode == POSITIONING and params_file is not None and known_ports is not None:
        # A design file is a whole design: the vector and matrix entries it leaves out are 0,
        # not the deployed design's (design-controller writes only the non-zero entries).
        design = ("y0[", "u0[", "Ac[", "Bc[", "Cc[")
        zeros = {k: 0.0 for k in known_ports["controller.parameters"] if k.startswith(design)}
        merged_params = {**zeros, **merged_params}
    effective: dict[str, float] = {}
    if known_ports is not None:
        if sea is not None:
            _sea_defaults(ship, sea, known_ports["ship.starts"])
        check_ship(ship_table.data, ship, known_ports, problems)
        if plant_p is not None and not any(p.startswith("[controller") for p in problems):
            effective = effective_controller(
                mode, plant_p, cparams, file_params, params_file, merged_params, known_ports,
                problems,
            )  # fmt: skip

    paper = _paper(raw.get("paper"), problems)
    outputs = known_ports["crane.outputs"] if known_ports else None
    sensors_table = root.table("sensors").data
    sensors, seed = _sensors(sensors_table, problems, step or 0.01, stop, outputs)
    events = _events(raw.get("events", []), problems, stop, known_ports, effective)
    checks = _checks(raw.get("checks", []), problems)
    connections = _connections(raw.get("connections", []), problems, known_ports, taglines_flag)

    if problems:
        raise ScenarioError(path, problems)
    return Scenario(
        path=path,
        name=name,
        paper_ref=paper_ref,
        description=description,
        stop=stop,
        step=step,
        window_s=window,
        band_deg=band,
        dwell_s=dwell,
        algorithm=algorithm,
        plant_config=config,
        payload=payload,
        suspension=suspension,
        plant_overrides=dict(overrides),
        initial=initial,
        taglines=bool(taglines_flag) and mode != "off",
        ship=ship,
        controller_mode=mode,
        controller_params={k: float(v) for k, v in merged_params.items()},
        ship_fmu=fmus["ship"],
        controller_fmu=fmus["controller"],
        sensors=sensors,
        seed=seed,
        events=events,
        checks=checks,
        connections=connections,
        paper=paper,
        sha256=_digest(
            raw,
            file_params if params_file is not None else None,
            sea["raos"]["sha256"] if sea and sea["raos"] else None,
        ),
        controller_params_file=params_file,
        sea=sea,
    )


PAPER_COLUMNS = ("without", "mtas", "mtaps", "nftsmc", "positioning")


def _finite(v: Any) -> bool:
    return not isinstance(v, bool) and isinstance(v, int | float) and math.isfinite(float(v))


def _check_range(
    name: str, value: float, ports: dict[str, Any], where: str, problems: list[str]
) -> None:
    """A controller parameter the FMU would refuse at set-up: outside its declared range, a
    fraction for an Integer, or (the positioner's nx) more states than it has slots for."""
    kind, lo, hi = ports["controller.ranges"][name]
    if name == "nx" and "nx" in ports["controller.ranges"]:
        lo, hi = 0.0, float(ports["controller.state_slots"])
    why = range_problem(name, float(value), kind, lo, hi)
    if why:
        problems.append(f"{where}: {why} ({ports['controller.model']}'s range)")


def _digest(raw: dict, file_params: dict | None, raos_sha256: str | None = None) -> str:
    """sha256 of the scenario's tables, and of the content of its params_file and its
    raos.csv when it has them (a scenario with neither hashes as before)."""
    content: Any = raw
    if file_params is not None or raos_sha256 is not None:
        content = {"scenario": raw, "params_file": file_params}
        if raos_sha256 is not None:
            content["raos_sha256"] = raos_sha256
    return hashlib.sha256(json.dumps(content, sort_keys=True, default=str).encode()).hexdigest()


def _params_file(
    ctrl: Fields, scenario: Path, problems: list[str]
) -> tuple[dict[str, float], Path | None]:
    """[controller].params_file: flat name = value pairs (e.g. `mtaps design-controller`'s
    controller_params.toml), relative to the scenario file. For the positioner it is a whole
    design: the y0/u0/Ac/Bc/Cc entries it leaves out are 0 (see parse_scenario)."""
    if "params_file" not in ctrl:
        return {}, None
    name = ctrl.string("params_file", "")
    if not name:
        if isinstance(ctrl.get("params_file"), str):
            problems.append("[controller].params_file: must name a file")
        return {}, None
    file = scenario.parent / name
    if not file.is_file():
        problems.append(f"[controller].params_file: {file} not found")
        return {}, file
    try:
        raw = tomllib.loads(file.read_text())
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        problems.append(f"[controller].params_file: {file} is not valid TOML: {exc}")
        return {}, file
    out = {}
    for k, v in raw.items():
        if not _finite(v):
            problems.append(
                f"[controller].params_file: {file}: {k}: must be a finite number, got {v!r}"
            )
        else:
            out[k] = float(v)
    return out, file


def _paper(table: Any, problems: list[str]) -> dict[str, Any] | None:
    """The [paper] link of a paper-reproduction scenario to its table cells."""
    if table is None:
        return None
    if not isinstance(table, dict):
        problems.append("paper: must be a table")
        return None
    fields = Fields(table, problems, "[paper].", allowed={"table", "case", "column"})
    number = table.get("table")
    if number not in (2, 3, 4, 5):
        problems.append(f"[paper].table: must be 2, 3, 4 or 5, got {number!r}")
    case = fields.string("case", "")
    if not case:
        problems.append("[paper].case: required (a case of paper-tables.csv)")
    column = fields.choice("column", PAPER_COLUMNS, "without")
    return {"table": number, "case": case, "column": column}


def _plant(
    config: str, suspension: str, payload: str, overrides: dict, problems: list[str]
) -> CraneParams | None:
    """The plant the run will build, or None (problems named per [plant.params] key)."""
    from exudyn_model.configs import CONFIGS

    try:
        base = CONFIGS[config](suspension, payload)
    except (KeyError, ValueError, TypeError) as exc:
        problems.append(f"[plant]: {exc}")
        return None
    return plant_problems(base, overrides, problems)


def _fmu_path(table: Fields, scenario: Path, default: Path) -> Path:
    """An FMU named by the scenario (relative to the scenario file), or the built default."""
    if "fmu" not in table:
        return default
    name = table.string("fmu", "")
    return (scenario.parent / name) if name else default


#: the [ship] keys of a regular sea (the irregular ones are IRREGULAR_KEYS and "spectrum")
SHIP_KEYS = {"fmu", *REGULAR_KEYS}


def _ship(ship: Fields, scenario: Path) -> tuple[dict[str, float], dict[str, Any] | None]:
    """ShipMotion's parameters (SI) and, for an irregular sea, the sea as the scenario
    states it (for the manifest; None for a regular sea)."""
    ship.keys(SHIP_KEYS | {"spectrum", *IRREGULAR_KEYS})
    if "spectrum" in ship:
        return _irregular_sea(ship, scenario)
    for key in IRREGULAR_KEYS:
        if key in ship:
            ship.add(
                key,
                "belongs to an irregular sea: set spectrum = 'jonswap' or "
                "'pierson_moskowitz' (or remove it for a regular sea)",
            )
    return _regular_sea(ship), None


def _regular_sea(ship: Fields) -> dict[str, float]:
    """A preset with the scenario's regular-motion fields over it."""
    preset = ship.choice("preset", list(SHIP_PRESETS), "calm")
    out = dict(SHIP_PRESETS[preset])
    for key in SHIP_KEYS - {"preset", "fmu"}:
        if key in ship:
            value = ship.number(key, positive=key.endswith("period"))
            if value is not None:
                out[key.removesuffix("_deg")] = value * DEG if key.endswith("_deg") else value
    return out


def _sea_defaults(ship: dict[str, float], sea: dict[str, Any], starts: dict) -> None:
    """seed and n_components the scenario leaves out: ShipMotion's own defaults, set
    explicitly (and recorded for the manifest)."""
    for name in ("seed", "n_components"):
        if sea[name] is None and name in starts:
            ship[name] = sea[name] = int(starts[name])


def _irregular_sea(ship: Fields, scenario: Path) -> tuple[dict[str, float], dict[str, Any]]:
    """[ship] spectrum = 'jonswap' | 'pierson_moskowitz' with hs_m, tp_s, heading_deg
    (required), gamma (JONSWAP only; default DNV-RP-C205's rule), seed and n_components
    (default: ShipMotion's, filled in by _sea_defaults) and raos (a raos.csv relative to the
    scenario file; default: ShipMotion's parametric RAOs). No regular-sea key beside it."""
    spectrum = ship.choice("spectrum", SPECTRA, "jonswap")
    for key in REGULAR_KEYS:
        if key in ship:
            what = "a preset is a regular sea" if key == "preset" else "a regular-sea field"
            ship.add(
                key,
                f"{what}; with spectrum = {spectrum!r} the motion comes from the spectrum and "
                "the RAOs (remove it, or remove spectrum)",
            )
    hs = ship.number("hs_m", minimum=0.0)
    tp = ship.number("tp_s", positive=True)
    heading_deg = ship.number("heading_deg")
    if heading_deg is not None and not 0.0 <= heading_deg < 360.0:
        ship.add(
            "heading_deg",
            f"must be in [0, 360) deg (DNV: 180 head seas, 90 beam seas), got {heading_deg:g}",
        )
        heading_deg = None
    gamma_given = "gamma" in ship
    if gamma_given and spectrum == "pierson_moskowitz":
        ship.add("gamma", "Pierson-Moskowitz is JONSWAP with gamma = 1: remove gamma, or use "
                 "spectrum = 'jonswap'")  # fmt: skip
        gamma_given = False
    gamma = ship.number("gamma", math.nan) if gamma_given else None
    lo, hi = GAMMA_RANGE
    if gamma is not None and math.isfinite(gamma) and not lo <= gamma <= hi:
        ship.add("gamma", f"must be in [{lo:g}, {hi:g}], got {gamma:g}")
    if gamma is not None and not lo <= gamma <= hi:
        gamma = math.nan  # refused above: no default in its place
    seed = ship.integer("seed", -1, minimum=0)
    n_components = ship.integer("n_components", 0, minimum=N_COMPONENTS_RANGE[0])
    if n_components > N_COMPONENTS_RANGE[1]:
        ship.add("n_components", f"must be an integer in [1, {N_COMPONENTS_RANGE[1]}], got "
                 f"{n_components}")  # fmt: skip
        n_components = 0
    if hs is not None and tp is not None and gamma is None:
        gamma = 1.0 if spectrum == "pierson_moskowitz" else dnv_gamma(hs, tp)
    out: dict[str, float] = {"sea": 1}
    for name, value in (("hs", hs), ("tp", tp), ("gamma", gamma)):
        if value is not None and math.isfinite(value):
            out[name] = value
    if heading_deg is not None:
        out["heading"] = heading_deg * DEG
    if seed >= 0:
        out["seed"] = seed
    if n_components:
        out["n_components"] = n_components
    sea: dict[str, Any] = {
        "spectrum": spectrum,
        "hs_m": hs,
        "tp_s": tp,
        "gamma": gamma,
        "gamma_from": (
            "given" if gamma_given
            else "pierson_moskowitz" if spectrum == "pierson_moskowitz"
            else "DNV-RP-C205 3.5.5.5"
        ),
        "heading_deg": heading_deg,
        "seed": seed if seed >= 0 else None,
        "n_components": n_components or None,
        "raos": None,
    }  # fmt: skip
    out["rao_n"] = 0
    if "raos" in ship:
        name = ship.string("raos", "")
        if isinstance(ship.get("raos"), str) and not name:
            ship.add("raos", "must name a raos.csv file (or leave raos out: the default RAOs)")
        elif name:
            file = Path(os.path.normpath(scenario.parent / name))
            try:
                table = read_raos(file)
            except RaoError as exc:
                for problem in exc.problems:
                    ship.add("raos", problem)
            else:
                sea["raos"] = {"path": str(file), "sha256": table.sha256}
                if heading_deg is not None:
                    why = table.heading_problem(heading_deg * DEG)
                    if why:
                        ship.add("raos", why)
                    else:
                        out.update(table.fmu_parameters(heading_deg * DEG))
                if tp is not None:
                    low, high = rao_band(tp)
                    band = f"the sea's band ({RAO_BAND[0]:g}-{RAO_BAND[1]:g} x 2 pi / tp_s)"
                    why = table.coverage_problem(low, high, band)
                    if why:
                        ship.add("raos", why)
    return out, sea


SENSOR_KEYS = {
    "noise_std",
    "bias",
    "quantization",
    "noise_std_deg",
    "bias_deg",
    "quantization_deg",
    "delay_s",
}


def _sensors(
    table: dict,
    problems: list[str],
    step: float,
    stop: float | None = None,
    outputs: set[str] | None = None,
) -> tuple[dict[str, SensorSpec], int]:
    """[sensors.<crane output>]: what the controller's sensor makes of that output."""
    seed = 0
    specs = {}
    for key, value in table.items():
        if key == "seed":
            if isinstance(value, bool) or not isinstance(value, int) or value < 0:
                problems.append(f"[sensors].seed: must be a non-negative integer, got {value!r}")
            else:
                seed = value
            continue
        where = f"[sensors.{key}]."
        if not isinstance(value, dict):
            problems.append(f"[sensors].{key}: must be a table of sensor properties")
            continue
        fields = Fields(value, problems, where, allowed=SENSOR_KEYS)
        if outputs is not None and key not in outputs:
            problems.append(
                f"[sensors].{key}: the crane has no output '{key}'{did_you_mean(key, outputs)}"
            )
            continue
        is_angle = key.startswith(ANGLES)
        for k in value:
            if k.endswith("_deg") and not is_angle:
                problems.append(f"{where}{k}: '{key}' is not an angle; give it in SI without _deg")
        f = {}
        for prop in ("noise_std", "bias", "quantization"):
            if prop in value and f"{prop}_deg" in value:
                problems.append(f"{where}{prop}: give {prop} (SI) or {prop}_deg, not both")
            scale = DEG if f"{prop}_deg" in value else 1.0
            raw_key = f"{prop}_deg" if f"{prop}_deg" in value else prop
            minimum = None if prop == "bias" else 0.0  # a noise or a resolution is >= 0
            f[prop] = (fields.number(raw_key, 0.0, minimum=minimum) or 0.0) * scale
        delay = fields.number("delay_s", 0.0, minimum=0.0) or 0.0
        steps = round(delay / step)
        if stop is not None and delay >= stop:
            problems.append(
                f"{where}delay_s: {delay} s is not shorter than the run ({stop} s): the "
                "controller would never see this sensor"
            )
            steps = 0
        elif abs(steps * step - delay) > 1e-9:
            problems.append(f"{where}delay_s: {delay} s is not a whole number of {step} s steps")
        specs[key] = SensorSpec(
            noise_std=f["noise_std"],
            bias=f["bias"],
            quantization=f["quantization"],
            delay_steps=steps,
        )
    return specs, seed


EVENT_KEYS = {"time", "target", "value", "kind", "until"}


def _events(
    items: Any,
    problems: list[str],
    stop: float | None,
    ports: dict[str, Any] | None = None,
    params: dict[str, float] | None = None,
) -> list[Event]:
    """[[events]]: parameter changes and input overrides, each checked against the real
    ports and tunable parameters (and ranges) of its component when the FMUs are known;
    `params` (the controller's set-up values) also checks the FMU's relations after each
    controller parameter change, in time order."""
    out: list[Event] = []
    changes: list[tuple[float, int, str, float]] = []
    if not isinstance(items, list):
        problems.append("events: must be an array of tables ([[events]])")
        return out
    for n, item in enumerate(items):
        where = f"[[events]] #{n + 1}: "
        if not isinstance(item, dict):
            problems.append(f"{where}must be a table")
            continue
        for key in item:
            if key not in EVENT_KEYS:
                problems.append(f"{where}{key}: unknown key{did_you_mean(key, EVENT_KEYS)}")
        t = item.get("time")
        if isinstance(t, bool) or not isinstance(t, int | float) or not t >= 0:
            problems.append(f"{where}time: must be a number >= 0, got {t!r}")
            continue
        if stop is not None and t > stop:
            problems.append(f"{where}time: {t} s is after the end of the run ({stop} s)")
        target = item.get("target")
        kind = item.get("kind", "parameter")
        if kind not in ("parameter", "input"):
            problems.append(f"{where}kind: must be 'parameter' or 'input', got {kind!r}")
            continue
        if not isinstance(target, str) or target.count(".") != 1:
            problems.append(f"{where}target: must be 'component.name', got {target!r}")
            continue
        value = item.get("value")
        if isinstance(value, bool) or not isinstance(value, int | float):
            problems.append(
                f"{where}value: must be a number (nan allowed for a sensor fault), got {value!r}"
            )
            continue
        if ports is not None:
            found = event_problem(target, kind, float(value), ports)
            if found is not None:
                problems.append(f"{where}{found[0]}: {target} = {value}: {found[1]}")
                continue
        out.append(Event(time=float(t), target=target, value=float(value), kind=kind))
        if kind == "parameter" and target.startswith("controller."):
            changes.append((float(t), n, target.partition(".")[2], float(value)))
        until = item.get("until")
        if until is not None:
            if kind != "input" or not _finite(until) or until <= t:
                problems.append(f"{where}until: only for kind = 'input', and after time")
            else:
                out.append(Event(time=float(until), target=target, value=None, kind="input"))
    if params and ports is not None:
        values = dict(params)
        model = ports.get("controller.model", "controller")
        for t, n, name, value in sorted(changes):
            values[name] = value
            origin = {name: f"{name} (set at {t:g} s)"}
            for why in relation_problems(values, origin, model):
                if name in why:
                    problems.append(f"[[events]] #{n + 1}: value: {why}")
    return out


def _checks(items: Any, problems: list[str]) -> list[Check]:
    out = []
    if not isinstance(items, list):
        problems.append("checks: must be an array of tables ([[checks]])")
        return out
    for n, item in enumerate(items):
        where = f"[[checks]] #{n + 1}: "
        if not isinstance(item, dict) or not isinstance(item.get("metric"), str):
            problems.append(f"{where}needs a 'metric' (a dotted path into metrics.json)")
            continue
        lo, hi = item.get("min"), item.get("max")
        if lo is None and hi is None:
            problems.append(f"{where}needs 'min' or 'max'")
            continue
        bad = [k for k in item if k not in {"metric", "min", "max"}]
        if bad:
            problems.append(f"{where}{bad[0]}: unknown key")
        numeric = True
        for key, bound in (("min", lo), ("max", hi)):
            if bound is not None and not _finite(bound):
                problems.append(f"{where}{key}: must be a finite number, got {bound!r}")
                numeric = False
        if numeric and lo is not None and hi is not None and not lo <= hi:
            problems.append(f"{where}min: {lo} is above max {hi}: the check could never pass")
        metric = item["metric"]
        if metric not in METRICS:
            problems.append(
                f"{where}metric: {metric!r} is not a number in metrics.json ({metric_hint(metric)})"
            )
        out.append(Check(metric=metric, min=lo, max=hi))
    return out


def _known_ports(fmus: dict[str, Path], problems: list[str]) -> dict[str, Any] | None:
    """Ports of every component, read from the FMUs' model descriptions (with each FMU's
    model name and parameter start values under "<comp>.model" and "<comp>.starts"). Each
    FMU is opened through FmuArchive, the loader the run uses: an archive it would refuse
    (unsafe members, sizes, modelIdentifier) is refused here, before anything runs."""
    from orchestrator.fmu_archive import FmuArchive, FmuError

    ports: dict[str, Any] = {"crane.inputs": set(CRANE_INPUTS), "crane.outputs": set(CRANE_OUTPUTS)}
    ok = True
    for comp, f in fmus.items():
        where = "[ship].fmu" if comp == "ship" else "[controller].fmu"
        if not f.is_file():
            hint = (
                "build the FMUs: `mtaps build-fmus --out DIR`, then pass --fmus DIR"
                if f.name in (SHIP_FMU, *CONTROLLER_FMUS.values())
                else "check the path"
            )
            problems.append(f"{where}: FMU file {f} not found ({hint})")
            ok = False
            continue
        try:
            with FmuArchive.open(f, name=comp) as arc:
                md = arc.model_description
        except FmuError as exc:  # one line naming the file and the cause
            problems.append(f"{where}: {exc}")
            ok = False
            continue
        ports[f"{comp}.inputs"] = {v.name for v in md.modelVariables if v.causality == "input"}
        ports[f"{comp}.outputs"] = {v.name for v in md.modelVariables if v.causality == "output"}
        ports[f"{comp}.parameters"] = {
            v.name for v in md.modelVariables if v.causality == "parameter"
        }
        ports[f"{comp}.model"] = md.modelName
        ports[f"{comp}.tunable"] = {
            v.name
            for v in md.modelVariables
            if v.causality == "parameter" and v.variability == "tunable"
        }
        ports[f"{comp}.ranges"] = {
            v.name: (
                v.type,
                None if v.min is None else float(v.min),
                None if v.max is None else float(v.max),
            )
            for v in md.modelVariables
            if v.causality == "parameter"
        }
        ports[f"{comp}.state_slots"] = sum(
            1 for v in md.modelVariables if v.causality == "local" and v.name.startswith("x[")
        )
        ports[f"{comp}.starts"] = {
            v.name: float(v.start)
            for v in md.modelVariables
            if v.causality == "parameter" and v.start is not None
        }
    return ports if ok else None


def _default_kept(source: str, target: str, ports: dict[str, Any] | None) -> bool:
    """A default connection the components can carry: the positioner has no hoist_length; a
    ship FMU without heave outputs (roll and pitch only, e.g. a user's own) leaves the crane's
    heave at 0. A [[connections]] entry is always checked."""
    if ports is None:
        return True
    if target.startswith("controller."):
        return target.partition(".")[2] in ports["controller.inputs"]
    if source.partition(".")[2] in HEAVE:
        return source.partition(".")[2] in ports.get("ship.outputs", set())
    return True


def _connections(
    items: Any, problems: list[str], ports: dict[str, Any] | None, taglines: bool
) -> list[Connection]:
    """Default wiring with the scenario's [[connections]] applied (source "" disconnects)."""
    wiring = {
        target: source
        for source, target in DEFAULT_WIRING
        if _default_kept(source, target, ports)
    }
    if not isinstance(items, list):
        problems.append("connections: must be an array of tables ([[connections]])")
        items = []
    seen: dict[str, int] = {}
    disconnected: list[str] = []  # checked below like any target: a typo must not pass silently
    for n, item in enumerate(items):
        where = f"[[connections]] #{n + 1}: "
        if not isinstance(item, dict) or set(item) - {"source", "target"}:
            problems.append(f"{where}must have exactly 'source' and 'target'")
            continue
        target, source = item.get("target"), item.get("source", "")
        if not isinstance(target, str) or not isinstance(source, str):
            problems.append(f"{where}source and target must be strings 'component.port'")
            continue
        if target in seen:
            problems.append(
                f"{where}input '{target}' already has a driver (connection #{seen[target]})"
            )
            continue
        seen[target] = n + 1
        if source:
            wiring[target] = source
        else:
            wiring.pop(target, None)
            disconnected.append(target)
    if ports is not None:
        for target, source in wiring.items():
            _check_port(target, "inputs", ports, problems, "connection target")
            _check_port(source, "outputs", ports, problems, "connection source")
        for target in disconnected:
            _check_port(target, "inputs", ports, problems, "disconnected target")
        # Every input of the crane that matters must be driven or have a start value.
        for cmd in TENSION_CMDS:
            target = f"crane.{cmd}"
            if taglines and target not in wiring:
                problems.append(
                    f"{target}: not connected and has no start value "
                    "(connect it, or set [plant] taglines = false)"
                )
    return [Connection(source=s, target=t) for t, s in wiring.items()]


def _check_port(
    signal: str, kind: str, ports: dict[str, Any], problems: list[str], what: str
) -> None:
    comp, _, port = signal.partition(".")
    key = f"{comp}.{kind}"
    if key not in ports:
        problems.append(f"{what} '{signal}': unknown component '{comp}' (ship, crane, controller)")
    elif port not in ports[key]:
        problems.append(
            f"{what} '{signal}': {comp} has no {kind[:-1]} '{port}'{did_you_mean(port, ports[key])}"
        )
