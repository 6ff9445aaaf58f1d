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
from collections.abc import Collection
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from exudyn_model.configs import CONFIGS
from exudyn_model.params import PAYLOADS, SUSPENSIONS, CraneParams
from orchestrator.files import FileRefusedError, NotTomlError, read_toml_file
from orchestrator.master import ALGORITHMS, Connection, Event
from orchestrator.metrics import DEFAULT_DWELL_S
from orchestrator.problems import Fields, did_you_mean
from orchestrator.scenario.checks import (
    GAMMA_RANGE,
    IRREGULAR_KEYS,
    MODE_IN_PARAMS,
    N_COMPONENTS_RANGE,
    RAO_BAND,
    REGULAR_KEYS,
    SPECTRA,
    check_ship,
    dnv_gamma,
    effective_controller,
    event_problem,
    name_problem,
    parse_checks,
    plant_problems,
    range_problem,
    rao_band,
    relation_problems,
)
from orchestrator.scenario.ports import KnownPorts, read_ports
from orchestrator.scenario.raos import RaoError, read_raos
from orchestrator.sensors import SensorSpec
from orchestrator.signals import ANGLES, HEAVE, TENSION_CMDS
from orchestrator.system import (
    CONTROLLER_FMUS,
    DEFAULT_WIRING,
    DESIGNED_MODES,
    MODES,
    MPC,
    POSITIONING,
    SHIP_FMU,
    SHIP_PRESETS,
    Scenario,
)

DEG = math.pi / 180.0

MAX_STOP_S = 1.0e6  # about 11.6 days of simulated time
MIN_STEP_S = 1.0e-6
MAX_STEPS = 2.0e7  # every step is recorded: ~200 MB per 10 signals at this size
#: An initial swing beyond the horizontal is no swing the plant (or the rig) can start from.
MAX_INITIAL_DEG = 90.0
#: A params_file's size and entries: our largest (scenarios/designs/) is 20 KB with 598
#: entries; a dense design of MtapsPositioner's 32 states is about 70 KB, 1822 entries (the
#: FMU has 1827 parameters).
MAX_PARAMS_FILE_BYTES = 2**20
#: A scenario file's size: our largest (scenarios/irregular/rig_jonswap_default_rao.toml) is
#: 682 bytes; 1 MiB leaves room for a whole positioner design inline in [controller.params]
#: (about 70 KB at 32 states), bulk data otherwise lives in the files a scenario names.
MAX_SCENARIO_BYTES = 2**20
MAX_PARAMS_FILE_KEYS = 10_000
#: The key of a params_file that says it is a partial positioner design on purpose.
PARTIAL_KEY = "partial"
#: What a design file gives in full (`mtaps design-controller [--mpc]` writes all of them; a
#: name counts where the FMU has it: nb, block_len, du_max are MtapsMpc's): left out, y0 and u0
#: would run as 0 (commands pinned at a band edge) and the rest as the deployed design's values.
DESIGN_ENTRIES = ("sample_time", "nx", "F_s_", "delta_", "u0[", "y0[", "nb", "block_len[", "du_max")
#: What a design file of each designed mode is called in a message.
DESIGN_KIND = {POSITIONING: "a positioner design", MPC: "an MPC design (--mpc)"}
#: The vector and matrix entries a design file leaves out that are 0, per designed mode
#: (design-controller writes only the non-zero entries).
DESIGN_ZEROS = {
    POSITIONING: ("y0[", "u0[", "Ac[", "Bc[", "Cc["),
    MPC: ("y0[", "u0[", "Ae[", "Be[", "H[", "F[", "G["),
}
#: Unknown parameter names listed per source (the rest are counted), and the most names a
#: "known:" hint lists (MtapsController's 38 are listed; MtapsPositioner's 1827 are not).
MAX_UNKNOWN_LISTED = 20
MAX_HINT_NAMES = 40


#: The most problems a ScenarioError lists; the rest are counted ("... and K more problems"),
#: so a file of any size gives a bounded message (a real scenario has a handful).
MAX_PROBLEMS = 50


class ScenarioError(ValueError):
    """A scenario that cannot run; `problems` lists every issue found, each self-contained
    (at most MAX_PROBLEMS of them, then one line counting the rest)."""

    def __init__(self, path: Path, problems: list[str]) -> None:
        self.path = Path(path)
        if len(problems) > MAX_PROBLEMS:
            more = len(problems) - MAX_PROBLEMS
            problems = [*problems[:MAX_PROBLEMS], f"... and {more} more problems"]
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
    try:
        raw = read_toml_file(path, MAX_SCENARIO_BYTES)
    except FileRefusedError as exc:
        raise ScenarioError(path, [str(exc)]) from None
    except NotTomlError as exc:
        raise ScenarioError(path, [f"not valid TOML: {_shown(str(exc), 300)}"]) from None
    return parse_scenario(raw, path, fmu_dir)


def parse_scenario(raw: dict, path: Path | str, fmu_dir: Path | str = "build/fmus") -> Scenario:
    """Validate an already-read scenario table (a sweep point is one); `path` names it in
    messages and anchors relative FMU paths. Each table is read by its own phase, in the
    order below (the order of the problems a user sees); the checks that need the FMUs run
    once their ports are read."""
    path = Path(path)
    problems: list[str] = []
    root = Fields(raw, problems)
    root.keys(TOP_KEYS)
    name, paper_ref, description = _names(root, raw, path, problems)
    stop, step = _time(root, problems)
    window, band, dwell = _evaluation(root, stop, problems)
    master = root.table("master", prefix="[master].")
    master.keys({"algorithm"})
    algorithm = master.choice("algorithm", ALGORITHMS, "jacobi")
    plant = _plant_table(root, problems)
    ship_table = root.table("ship", prefix="[ship].")
    ship, sea = _ship(ship_table, path)
    ctrl_table = root.table("controller", prefix="[controller].")
    ctrl = _controller_table(ctrl_table, path, problems)

    fmu_dir = Path(fmu_dir)
    fmus = {
        "ship": _fmu_path(ship_table, path, fmu_dir / SHIP_FMU),
        "controller": _fmu_path(ctrl_table, path, fmu_dir / CONTROLLER_FMUS[ctrl.mode]),
    }
    ports = read_ports(fmus, problems)
    effective: dict[str, float] = {}
    if ports is not None:
        _check_controller(ctrl, ports, fmus["controller"], step, problems)
    merged_params = _merged_params(ctrl, ports)
    if ports is not None:
        if sea is not None:
            _sea_defaults(ship, sea, ports.ship.starts)
        check_ship(ship_table.data, ship, ports, problems)
        if plant.params is not None and not any(p.startswith("[controller") for p in problems):
            effective = effective_controller(
                ctrl.mode, plant.params, ctrl.params, ctrl.file_params, ctrl.params_file,
                merged_params, ports, problems,
            )  # fmt: skip

    paper = _paper(raw.get("paper"), problems)
    outputs = ports.crane.outputs if ports else None
    sensors_table = root.table("sensors").data
    sensors, seed = _sensors(sensors_table, problems, step or 0.01, stop, outputs)
    events = _events(raw.get("events", []), problems, stop, ports, effective)
    checks = parse_checks(raw.get("checks", []), problems)
    connections = _connections(raw.get("connections", []), problems, ports, plant.taglines)

    if problems:
        raise ScenarioError(path, problems)
    scenario = Scenario(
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
        plant_config=plant.config,
        payload=plant.payload,
        suspension=plant.suspension,
        plant_overrides=dict(plant.overrides),
        initial=plant.initial,
        taglines=plant.taglines and ctrl.mode != "off",
        ship=ship,
        controller_mode=ctrl.mode,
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
            ctrl.file_params if ctrl.params_file is not None else None,
            sea["raos"]["sha256"] if sea and sea["raos"] else None,
        ),
        controller_params_file=ctrl.params_file,
        sea=sea,
    )
    scenario.resolved(plant.params)
    return scenario


def _names(root: Fields, raw: dict, path: Path, problems: list[str]) -> tuple[str, str, str]:
    """name (default: the file's stem; it becomes the run's folder), paper_ref, description."""
    name = root.string("name", path.stem) if "name" in raw else path.stem
    bad_name = name_problem(name, from_stem="name" not in raw)
    if bad_name:
        problems.append(bad_name)
    return name, root.string("paper_ref", ""), root.string("description", "")


def _time(root: Fields, problems: list[str]) -> tuple[float | None, float | None]:
    """[time] stop and step (s): bounded, and a whole number of steps."""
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
    return stop, step


def _evaluation(
    root: Fields, stop: float | None, problems: list[str]
) -> tuple[float | None, float | None, float | None]:
    """[evaluation] window_s (default: the whole run), band_deg, stability_dwell_s."""
    ev = root.table("evaluation", prefix="[evaluation].")
    ev.keys({"window_s", "band_deg", "stability_dwell_s"})
    window = ev.number("window_s", stop or 0.0, positive=True)
    band = ev.number("band_deg", 0.5, positive=True)
    dwell = ev.number("stability_dwell_s", DEFAULT_DWELL_S, minimum=0.0)
    if window is not None and stop is not None and window > stop:
        problems.append(f"[evaluation].window_s: {window} s is longer than the run ({stop} s)")
    if band is not None and band > 90.0:
        problems.append(f"[evaluation].band_deg: {band} deg is outside (0, 90] deg")
    return window, band, dwell


@dataclass(frozen=True)
class _PlantTable:
    """[plant] as read: the plant's choice, its overrides and initial angles (rad), whether
    the taglines are attached, and the plant it builds (None if it cannot be built)."""

    config: str
    payload: str
    suspension: str
    overrides: dict[str, Any]
    initial: dict[str, float]
    taglines: bool
    params: CraneParams | None


def _plant_table(root: Fields, problems: list[str]) -> _PlantTable:
    plant = root.table("plant", prefix="[plant].")
    plant.keys({"config", "payload", "suspension", "params", "initial", "taglines"})
    config = plant.choice("config", ["full_scale", "rig"], "full_scale")
    payload = plant.choice("payload", PAYLOADS, "sbp")
    suspension = plant.choice("suspension", SUSPENSIONS, "aspd")
    overrides = plant.table("params").data
    initial = _initial_angles(plant.table("initial", prefix="[plant.initial]."), problems)
    taglines = plant.get("taglines", True)
    if not isinstance(taglines, bool):
        problems.append(f"[plant].taglines: must be true or false, got {taglines!r}")
        taglines = True
    params = _plant(config, suspension, payload, overrides, problems)
    return _PlantTable(config, payload, suspension, overrides, initial, taglines, params)


def _initial_angles(table: Fields, problems: list[str]) -> dict[str, float]:
    """[plant.initial] <angle>_deg: the swing the run starts from, as <angle>_0 in rad."""
    allowed = {f"{a}_deg" for a in ANGLES}
    table.keys(allowed)
    initial = {}
    for k in table.data:
        if k in allowed:
            deg = table.number(k, 0.0)
            if abs(deg) > MAX_INITIAL_DEG:
                problems.append(
                    f"[plant.initial].{k}: {deg:g} deg is outside "
                    f"[-{MAX_INITIAL_DEG:g}, {MAX_INITIAL_DEG:g}] deg"
                )
            initial[f"{k[:-4]}_0"] = deg * DEG
    return initial


@dataclass(frozen=True)
class _ControllerTable:
    """[controller] as read: the mode, [controller.params] as given, and the params_file's
    values and path (None without one)."""

    mode: str
    params: dict[str, Any]
    file_params: dict[str, float]
    params_file: Path | None
    partial: bool | None = None  # the file's `partial` (None: no file read)


def _controller_table(ctrl: Fields, path: Path, problems: list[str]) -> _ControllerTable:
    ctrl.keys({"mode", "params", "fmu", "params_file"})
    mode = ctrl.choice("mode", list(MODES), "tension_law")
    cparams = ctrl.table("params").data
    for k, v in cparams.items():
        if not _finite(v):
            problems.append(f"[controller.params].{k}: must be a finite number, got {v!r}")
    file_params, params_file, partial = _params_file(ctrl, path, problems)
    return _ControllerTable(mode, cparams, file_params, params_file, partial)


def _check_controller(
    ctrl: _ControllerTable, ports: KnownPorts, fmu: Path, step: float | None, problems: list[str]
) -> None:
    """The controller's given parameters against its FMU ([controller.params] first, then the
    params_file's that [controller.params] does not override), the FMU against the mode, and
    the positioner's sample time against [time].step."""
    file_where = f"[controller].params_file: {ctrl.params_file}: "
    _check_given(ctrl.params, "[controller.params].", (), ports, problems)
    _check_given(ctrl.file_params, file_where, ctrl.params, ports, problems)
    names, model = ports.controller.parameters, ports.controller.model
    needs = "nx" if ctrl.mode in DESIGNED_MODES else "mode"
    if needs not in names:
        problems.append(
            f"[controller].mode: {ctrl.mode!r} needs a controller FMU with a '{needs}' "
            f"parameter ({CONTROLLER_FMUS[ctrl.mode]}); {fmu} ({model}) has none"
        )
    elif ctrl.mode in DESIGNED_MODES and step is not None:
        given = {**ports.controller.starts, **ctrl.file_params, **ctrl.params}
        ts = given.get("sample_time")
        if _finite(ts) and abs(float(ts) - step) > 1e-9 * step:
            problems.append(
                f"[time].step: {step} s differs from the positioner's sample_time {ts} s "
                "(its design holds for one sample time; set [time].step or use a design "
                "for this step)"
            )
    if ctrl.mode in DESIGNED_MODES and ctrl.partial is False:
        _check_whole_design(ctrl, ports, problems)


def _check_whole_design(ctrl: _ControllerTable, ports: KnownPorts, problems: list[str]) -> None:
    """A positioner design file gives every entry `mtaps design-controller` writes (or
    [controller.params] does), unless it says `partial = true`: an empty or cut file would
    otherwise run on zeros, its commands pinned at a band edge."""
    given = {**ctrl.file_params, **ctrl.params}
    needed = [
        n for n in ports.controller.ranges if n in DESIGN_ENTRIES or n.startswith(DESIGN_ENTRIES)
    ]
    missing = [n for n in needed if n not in given]
    if not missing:
        return
    shown = ", ".join(missing[:6]) + (f" and {len(missing) - 6} more" if len(missing) > 6 else "")
    problems.append(
        f"[controller].params_file: {_shown(ctrl.params_file)}: {DESIGN_KIND[ctrl.mode]} "
        f"without {shown} of the entries `mtaps design-controller` writes (left out, u0 and "
        f"y0 run as 0): give them, or write `{PARTIAL_KEY} = true` in the file"
    )


def _check_given(
    params: dict[str, Any],
    where: str,
    overridden: Collection[str],
    ports: KnownPorts,
    problems: list[str],
) -> None:
    """Each given controller parameter: not `mode`, one the FMU has, and inside its range
    (unless another source overrides it; a non-finite value has its own problem already)."""
    names, model = ports.controller.parameters, ports.controller.model
    unknown = 0
    for k, v in params.items():
        if k == "mode":
            problems.append(MODE_IN_PARAMS.format(where=f"{where}mode"))
        elif k not in names:
            unknown += 1
            if unknown <= MAX_UNKNOWN_LISTED:
                problems.append(
                    f"{where}{_shown(k)}: {model} has no such parameter{_hint(k, names, model)}"
                )
        elif _finite(v) and k not in overridden:
            _check_range(k, v, ports, f"{where}{k}", problems)
    if unknown > MAX_UNKNOWN_LISTED:
        problems.append(
            f"{where}... and {unknown - MAX_UNKNOWN_LISTED} more names {model} has no parameter of"
        )


def _hint(name: str, names: Collection[str], model: str) -> str:
    """did_you_mean's hint, but no list of more than MAX_HINT_NAMES names."""
    hint = did_you_mean(name[:200], names)
    if len(names) > MAX_HINT_NAMES and not hint.startswith(" (did you mean"):
        return f" ({model} has {len(names)} parameters, none of them close)"
    return hint


def _shown(text: str | Path | None, limit: int = 100) -> str:
    """A name, path or repr as one bounded line: as it is when printable, else its repr."""
    text = str(text)
    if not text.isprintable():
        text = repr(text)
    return text if len(text) <= limit else text[:limit] + "..."


def _merged_params(ctrl: _ControllerTable, ports: KnownPorts | None) -> dict[str, Any]:
    """The params_file's values with [controller.params] over them. A positioner's design
    file is a whole design: the vector and matrix entries it leaves out are 0, not the
    deployed design's (design-controller writes only the non-zero entries)."""
    merged = {**ctrl.file_params, **ctrl.params}  # explicit [controller.params] win
    if ctrl.mode in DESIGNED_MODES and ctrl.params_file is not None and ports is not None:
        zeros = {k: 0.0 for k in ports.controller.ranges if k.startswith(DESIGN_ZEROS[ctrl.mode])}
        merged = {**zeros, **merged}
    return merged


PAPER_COLUMNS = ("without", "mtas", "mtaps", "nftsmc", "positioning", "mpc")


def _finite(v: Any) -> bool:
    return not isinstance(v, bool) and isinstance(v, int | float) and math.isfinite(float(v))


def _check_range(
    name: str, value: float, ports: KnownPorts, where: str, problems: list[str]
) -> None:
    """A controller parameter the FMU would refuse at set-up: outside its declared range, a
    fraction for an Integer, or (the positioner's nx) more states than it has slots for."""
    ctrl = ports.controller
    kind, lo, hi = ctrl.ranges[name]
    if name == "nx" and "nx" in ctrl.ranges:
        lo, hi = 0.0, float(ctrl.state_slots)
    why = range_problem(name, float(value), kind, lo, hi)
    if why:
        problems.append(f"{where}: {why} ({ctrl.model}'s range)")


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
) -> tuple[dict[str, float], Path | None, bool | None]:
    """[controller].params_file: flat name = value pairs (e.g. `mtaps design-controller`'s
    controller_params.toml), relative to the scenario file, and its `partial` (None when no
    file was read). For the positioner it is a whole design: the y0/u0/Ac/Bc/Cc entries it
    leaves out are 0 (see parse_scenario), and one without the entries design-controller
    writes is refused unless it says `partial = true` (_check_whole_design)."""
    if "params_file" not in ctrl:
        return {}, None, None
    name = ctrl.string("params_file", "")
    if not name:
        if isinstance(ctrl.get("params_file"), str):
            problems.append("[controller].params_file: must name a file")
        return {}, None, None
    file = scenario.parent / name
    raw = _read_params_file(file, problems)
    if raw is None:
        return {}, file, None
    partial = raw.pop(PARTIAL_KEY, False)
    if not isinstance(partial, bool):
        problems.append(
            f"[controller].params_file: {_shown(file)}: {PARTIAL_KEY}: must be true or false, "
            f"got {_shown(repr(partial))}"
        )
        partial = None  # refused: no completeness check on top
    out = {}
    for k, v in raw.items():
        if not _finite(v):
            problems.append(
                f"[controller].params_file: {_shown(file)}: {_shown(k)}: must be a finite "
                f"number, got {_shown(repr(v))}"
            )
        else:
            out[k] = float(v)
    return out, file, partial


def _read_params_file(file: Path, problems: list[str]) -> dict[str, Any] | None:
    """The params_file's table: a regular file of at most MAX_PARAMS_FILE_BYTES holding at
    most MAX_PARAMS_FILE_KEYS entries (None, the problem recorded, if not)."""
    where = f"[controller].params_file: {_shown(file)}"
    try:
        raw = read_toml_file(file, MAX_PARAMS_FILE_BYTES)
    except FileRefusedError as exc:
        problems.append(f"{where} not found" if exc.missing else f"{where}: {exc}")
        return None
    except NotTomlError as exc:
        problems.append(f"{where} is not valid TOML: {_shown(str(exc), 300)}")
        return None
    if len(raw) > MAX_PARAMS_FILE_KEYS:
        problems.append(
            f"{where}: {len(raw)} entries, more than the {MAX_PARAMS_FILE_KEYS} a parameter "
            "file may hold"
        )
        return None
    return raw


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
    _refuse_regular_keys(ship, spectrum)
    hs = ship.number("hs_m", minimum=0.0)
    tp = ship.number("tp_s", positive=True)
    heading_deg = _heading_deg(ship)
    gamma, gamma_given = _gamma(ship, spectrum)
    seed = ship.integer("seed", -1, minimum=0)
    n_components = _n_components(ship)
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
        _sea_raos(ship, scenario, heading_deg, tp, out, sea)
    return out, sea


def _refuse_regular_keys(ship: Fields, spectrum: str) -> None:
    for key in REGULAR_KEYS:
        if key in ship:
            what = "a preset is a regular sea" if key == "preset" else "a regular-sea field"
            ship.add(
                key,
                f"{what}; with spectrum = {spectrum!r} the motion comes from the spectrum and "
                "the RAOs (remove it, or remove spectrum)",
            )


def _heading_deg(ship: Fields) -> float | None:
    """heading_deg in [0, 360) deg (None if missing or refused)."""
    heading_deg = ship.number("heading_deg")
    if heading_deg is not None and not 0.0 <= heading_deg < 360.0:
        ship.add(
            "heading_deg",
            f"must be in [0, 360) deg (DNV: 180 head seas, 90 beam seas), got {heading_deg:g}",
        )
        heading_deg = None
    return heading_deg


def _gamma(ship: Fields, spectrum: str) -> tuple[float | None, bool]:
    """JONSWAP's gamma as given (nan if refused; None if not given: the caller's default)
    and whether it was given."""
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
    return gamma, gamma_given


def _n_components(ship: Fields) -> int:
    """n_components (0: ShipMotion's default)."""
    n_components = ship.integer("n_components", 0, minimum=N_COMPONENTS_RANGE[0])
    if n_components > N_COMPONENTS_RANGE[1]:
        ship.add("n_components", f"must be an integer in [1, {N_COMPONENTS_RANGE[1]}], got "
                 f"{n_components}")  # fmt: skip
        n_components = 0
    return n_components


def _sea_raos(
    ship: Fields,
    scenario: Path,
    heading_deg: float | None,
    tp: float | None,
    out: dict[str, float],
    sea: dict[str, Any],
) -> None:
    """[ship].raos: read the table, record it in `sea`, and put its RAOs at the heading into
    the FMU parameters `out`, if it covers the heading and the sea's band."""
    name = ship.string("raos", "")
    if isinstance(ship.get("raos"), str) and not name:
        ship.add("raos", "must name a raos.csv file (or leave raos out: the default RAOs)")
        return
    if not name:
        return
    file = Path(os.path.normpath(scenario.parent / name))
    try:
        table = read_raos(file)
    except RaoError as exc:
        for problem in exc.problems:
            ship.add("raos", problem)
        return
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
    ports: KnownPorts | None = None,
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
        event = _event(item, f"[[events]] #{n + 1}: ", stop, ports, problems)
        if event is None:
            continue
        out.append(event)
        t, target, value, kind = event.time, event.target, event.value, event.kind
        if kind == "parameter" and target.startswith("controller."):
            changes.append((t, n, target.partition(".")[2], value))
        until = item.get("until")
        if until is not None:
            if kind != "input" or not _finite(until) or until <= item["time"]:
                problems.append(
                    f"[[events]] #{n + 1}: until: only for kind = 'input', and after time"
                )
            else:
                out.append(Event(time=float(until), target=target, value=None, kind="input"))
    if params and ports is not None:
        _event_relations(changes, params, ports.controller.model, problems)
    return out


def _event(
    item: Any, where: str, stop: float | None, ports: KnownPorts | None, problems: list[str]
) -> Event | None:
    """One [[events]] entry (its `until` aside), or None with its problem."""
    if not isinstance(item, dict):
        problems.append(f"{where}must be a table")
        return None
    for key in item:
        if key not in EVENT_KEYS:
            problems.append(f"{where}{key}: unknown key{did_you_mean(key, EVENT_KEYS)}")
    t = item.get("time")
    if isinstance(t, bool) or not isinstance(t, int | float) or not t >= 0:
        problems.append(f"{where}time: must be a number >= 0, got {t!r}")
        return None
    if stop is not None and t > stop:
        problems.append(f"{where}time: {t} s is after the end of the run ({stop} s)")
    target = item.get("target")
    kind = item.get("kind", "parameter")
    if kind not in ("parameter", "input"):
        problems.append(f"{where}kind: must be 'parameter' or 'input', got {kind!r}")
        return None
    if not isinstance(target, str) or target.count(".") != 1:
        problems.append(f"{where}target: must be 'component.name', got {target!r}")
        return None
    value = item.get("value")
    if isinstance(value, bool) or not isinstance(value, int | float):
        problems.append(
            f"{where}value: must be a number (nan allowed for a sensor fault), got {value!r}"
        )
        return None
    if ports is not None:
        found = event_problem(target, kind, float(value), ports)
        if found is not None:
            problems.append(f"{where}{found[0]}: {target} = {value}: {found[1]}")
            return None
    return Event(time=float(t), target=target, value=float(value), kind=kind)


def _event_relations(
    changes: list[tuple[float, int, str, float]],
    params: dict[str, float],
    model: str,
    problems: list[str],
) -> None:
    """The controller's parameter relations after each change (time, entry, name, value),
    in time order: a change that breaks one is named."""
    values = dict(params)
    for t, n, name, value in sorted(changes):
        values[name] = value
        origin = {name: f"{name} (set at {t:g} s)"}
        for why in relation_problems(values, origin, model):
            if name in why:
                problems.append(f"[[events]] #{n + 1}: value: {why}")


def _default_kept(source: str, target: str, ports: KnownPorts | None) -> bool:
    """A default connection the components can carry: the positioner has no hoist_length; a
    ship FMU without heave outputs (roll and pitch only, e.g. a user's own) leaves the crane's
    heave at 0. A [[connections]] entry is always checked."""
    if ports is None:
        return True
    if target.startswith("controller."):
        return target.partition(".")[2] in ports.controller.inputs
    if source.partition(".")[2] in HEAVE:
        return source.partition(".")[2] in ports.ship.outputs
    return True


def _connections(
    items: Any, problems: list[str], ports: KnownPorts | None, taglines: bool
) -> list[Connection]:
    """Default wiring with the scenario's [[connections]] applied (source "" disconnects)."""
    wiring = {
        target: source for source, target in DEFAULT_WIRING if _default_kept(source, target, ports)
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


def _check_port(signal: str, kind: str, ports: KnownPorts, problems: list[str], what: str) -> None:
    comp, _, port = signal.partition(".")
    found = ports.component(comp)
    if found is None:
        problems.append(f"{what} '{signal}': unknown component '{comp}' (ship, crane, controller)")
        return
    names = found.inputs if kind == "inputs" else found.outputs
    if port not in names:
        problems.append(
            f"{what} '{signal}': {comp} has no {kind[:-1]} '{port}'{did_you_mean(port, names)}"
        )
