"""The checks of a scenario that need the plant or the FMUs (used by scenario/reader.py).

Everything a component would refuse later (at set-up, or at the first step) is refused here,
when the scenario is loaded, with the key and the allowed range: the plant's parameters by
leaf (type, finite, positive where physical, ranges: exudyn_model.params.checked_override, the
one check Crane.fmu's plant_overrides pass too), the controller's parameters as the FMU will
receive them (the plant-derived defaults included) against the FMU's own modelDescription
ranges and the relations its `model_check_parameters` enforces (fmus/controller/model.c,
fmus/positioner/model.c), the ship's motion against ShipMotion's ranges, scenario events
against the components' real ports and tunable parameters, the metrics a check may name, and
the run folder's name, the [[checks]] (parse_checks: `mtaps run-osp` checks an export's with
it too). orchestrator/scenario/reader.py reads the file and calls these.
"""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Any

from exudyn_model.params import CraneParams, checked_override
from orchestrator.problems import MAX_NAME_CHARS, did_you_mean, is_finite, shown_name
from orchestrator.scenario.ports import ComponentPorts, KnownPorts
from orchestrator.signals import ANGLES
from orchestrator.system import CONTROLLED_MODES, CONTROLLER_MODES, Check, controller_params

DEG = math.pi / 180.0

# ---- the run's name (it becomes a folder) ---------------------------------------------------

#: A name is one plain path component: letters, digits, '.', '_', '-', starting with a letter
#: or digit (so never '', '.', '..', an absolute path or one with separators), <= 100 chars.
NAME_RE = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]{0,99}")


def name_problem(name: str, from_stem: bool) -> str | None:
    """Why `name` cannot be a results folder, or None. Refused, never rewritten: a rewritten
    name could collide with another scenario's folder without the user knowing."""
    if NAME_RE.fullmatch(name):
        return None
    where = "name" if not from_stem else "name (taken from the file name; set `name`)"
    return (
        f"{where}: {name!r} cannot name a results folder: use 1-100 letters, digits, '.', '_' "
        "or '-', starting with a letter or digit (no '..', no '/', no absolute path, not empty)"
    )


# ---- plant parameters ----------------------------------------------------------------------

#: Leaves a scenario sets elsewhere: overriding them here would bypass that key (the one
#: check, exudyn_model.params.checked_override, says so in these words).
PLANT_ELSEWHERE = {
    "name": "set with [plant].config, not in [plant.params]",
    "suspension": "set with [plant].suspension, not in [plant.params]",
    "payload.kind": "set with [plant].payload, not in [plant.params]",
}


def plant_problems(
    base: CraneParams, overrides: dict[str, Any], problems: list[str]
) -> CraneParams | None:
    """`base` with `overrides` ([plant.params]), every bad leaf named; None if any is bad.
    The check is exudyn_model.params.checked_override, the one Crane.fmu's plant_overrides
    and every other override pass."""
    params, found = checked_override(base, overrides, PLANT_ELSEWHERE)
    for p in found:
        problems.append(
            f"[plant]: {p.why}" if p.key is None else f"[plant.params].{p.key}: {p.why}"
        )
    return params


# ---- controller parameters -----------------------------------------------------------------

#: The relations each controller FMU's model_check_parameters enforces at set-up
#: (fmus/controller/model.c, fmus/positioner/model.c): (low, high, strict, why).
RELATIONS = [
    *(
        (f"delta_{j}", f"F_s_{j}", True, f"the band F_s_{j} +- delta_{j} would reach 0 N: slack")
        for j in range(1, 5)
    ),
    ("hoist_length_min", "hoist_length_max", True, "the hoist length band would be empty"),
    ("tension_meas_min", "tension_meas_max", True, "the measured tension band would be empty"),
    ("nftsmc_beta", "nftsmc_alpha", False, "the NFTSMC needs alpha >= beta (Eq. 59)"),
]


def relation_problems(
    values: dict[str, float], origin: dict[str, str], model: str, where: str = ""
) -> list[str]:
    """Each relation the FMU enforces that `values` breaks; `origin` says where each value
    came from (the key a user would change)."""
    out = []
    for lo, hi, strict, why in RELATIONS:
        if lo not in values or hi not in values:
            continue
        a, b = values[lo], values[hi]
        if (strict and not a < b) or (not strict and not a <= b):
            op = "<" if strict else "<="
            out.append(
                f"{where}{origin.get(lo, lo)} = {a:g} and {origin.get(hi, hi)} = {b:g}: "
                f"{model} needs {lo} {op} {hi} ({why})"
            )
    return out


def range_problem(name: str, value: float, kind: str, lo: float | None, hi: float | None) -> str:
    """'' if `value` is a valid `kind` value in [lo, hi], else the reason."""
    if kind == "Integer" and value != int(value):
        return f"{name} is an Integer, got {value:g}"
    if (lo is not None and value < lo) or (hi is not None and value > hi):

        def bound(x: float) -> str:  # an Integer's bounds in full (seed: [0, 2147483647])
            return f"{int(x)}" if kind == "Integer" and x == int(x) else f"{x:g}"

        shown = f"[{'-inf' if lo is None else bound(lo)}, {'inf' if hi is None else bound(hi)}]"
        return f"{value:.10g} is outside {shown}"
    return ""


# ---- events -----------------------------------------------------------------------------------


def event_problem(
    target: str, kind: str, value: float, ports: KnownPorts
) -> tuple[str, str] | None:
    """(key, why) if an event on `target` (kind 'parameter' or 'input') setting `value`
    would fail: key 'target' if nothing can be set there, 'value' if that value cannot."""
    comp, _, name = target.partition(".")
    found = ports.component(comp)
    if found is None:
        return "target", f"unknown component '{comp}' (ship, crane, controller)"
    why = _target_problem(comp, name, kind, found)
    if why is not None:
        return "target", why
    why = _value_problem(comp, name, kind, value, found)
    return None if why is None else ("value", why)


def _target_problem(comp: str, name: str, kind: str, found: ComponentPorts) -> str | None:
    model = found.model
    if kind == "input":
        inputs = found.inputs
        if name not in inputs:
            return f"{model} has no input '{name}'{did_you_mean(name, set(inputs) or {'(none)'})}"
        return None
    params = found.parameters
    if comp == "crane" or not params:
        return f"the {comp} has no parameters an event can change (only inputs: kind = 'input')"
    if name not in params:
        return f"{model} has no parameter '{name}'{did_you_mean(name, params)}"
    tunable = found.tunable
    if name not in tunable:
        shown = ", ".join(sorted(tunable)) or "none"
        return (
            f"{model}'s {name} is a fixed parameter: it can only be set before the run "
            f"(tunable ones: {shown})"
        )
    return None


def _value_problem(
    comp: str, name: str, kind: str, value: float, found: ComponentPorts
) -> str | None:
    if kind == "input":
        if math.isinf(value):
            return f"{value} cannot be an input value (nan models a sensor fault)"
        if math.isnan(value) and comp != "controller":
            return (
                f"the {comp} refuses a non-finite input (its step would fail); nan models a "
                "sensor fault on a controller input"
            )
        return None
    if not math.isfinite(value):
        return f"a parameter must be finite, got {value}"
    kind_, lo, hi = found.ranges[name]
    why = range_problem(name, value, kind_, lo, hi)
    return f"{why} ({found.model}'s range)" if why else None


# ---- ship, controller and checks (need the FMUs' ports) ------------------------------------

#: A `mode` among the controller's parameters is refused, not honoured: [controller].mode
#: also picks the controller FMU, its default wiring and whether the taglines are attached,
#: so a second place to give it could only disagree with the first (the run used to
#: overwrite it silently with [controller].mode's value).
MODE_IN_PARAMS = (
    "{where}: the mode is set by [controller].mode = 'off' | 'tension_law' | 'nftsmc' | "
    "'positioning' | 'mpc' (it also picks the controller FMU and the wiring); remove it here"
)


def check_ship(table: dict, ship: dict[str, float], ports: KnownPorts, problems: list[str]) -> None:
    """The ship's motion parameters against ShipMotion's own modelDescription ranges; an
    irregular sea needs a ShipMotion with the irregular mode (one problem if it has none)."""
    ranges = ports.ship.ranges
    model = ports.ship.model
    if "sea" in ship and "sea" not in ranges:
        problems.append(
            f"[ship].spectrum: {model} has no irregular sea (no parameter 'sea'): use a "
            "ShipMotion.fmu built from this version (`mtaps build-fmus --out DIR`)"
        )
        return
    rao_slots = sum(1 for n in ranges if n.startswith("rao_omega["))
    if ship.get("rao_n", 0) > rao_slots:
        problems.append(
            f"[ship].raos: {ship['rao_n']} frequencies, but {model} has {rao_slots} RAO slots "
            "(rao_omega[k])"
        )
        return
    for name, value in ship.items():
        if name not in ranges:
            problems.append(f"[ship]: {model} has no parameter '{name}'")
            continue
        kind, lo, hi = ranges[name]
        why = range_problem(name, value, kind, lo, hi)
        if not why:
            continue
        if name in SEA_KEYS or name.startswith("rao_"):
            key = SEA_KEYS.get(name, "raos")
            shown = f"{name} = {value:.10g}: " if key == "raos" else ""
            if key == "heading_deg":
                why = range_problem(name, value / DEG, kind, _deg(lo), _deg(hi)) + " deg"
            problems.append(f"[ship].{key}: {shown}{why} ({model}'s range)")
            continue
        key = f"{name}_deg" if f"{name}_deg" in table else name
        if key in table and key.endswith("_deg"):
            shown = (
                f"[{'-inf' if lo is None else f'{lo / DEG:g}'}, "
                f"{'inf' if hi is None else f'{hi / DEG:g}'}] deg"
            )
            why = f"{value / DEG:g} deg is outside {shown}"
        elif key not in table:
            key = "preset"
        problems.append(f"[ship].{key}: {why} ({model}'s range)")


def _deg(x: float | None) -> float | None:
    return None if x is None else x / DEG


# ---- the irregular sea ([ship] spectrum = ...) ---------------------------------------------

#: The wave spectra a scenario may name; Pierson-Moskowitz is JONSWAP with gamma = 1.
SPECTRA = ("jonswap", "pierson_moskowitz")
#: ShipMotion's parameter -> the [ship] key that sets it (SI inside, units in the key's name)
SEA_KEYS = {
    "sea": "spectrum",
    "hs": "hs_m",
    "tp": "tp_s",
    "gamma": "gamma",
    "heading": "heading_deg",
    "seed": "seed",
    "n_components": "n_components",
}
#: [ship] keys of the regular sea, refused beside `spectrum` (its motion comes from the
#: spectrum and the RAOs; a second description of the same motion could only disagree)
REGULAR_KEYS = (
    "preset",
    "roll_amplitude_deg",
    "roll_period",
    "roll_phase_deg",
    "pitch_amplitude_deg",
    "pitch_period",
    "pitch_phase_deg",
)
#: [ship] keys of the irregular sea, refused without `spectrum`
IRREGULAR_KEYS = ("hs_m", "tp_s", "gamma", "heading_deg", "seed", "n_components", "raos")
#: the scenario's own ranges (the FMU's, checked after, may be narrower)
GAMMA_RANGE = (1.0, 10.0)
N_COMPONENTS_RANGE = (1, 1024)


def dnv_gamma(hs: float, tp: float) -> float:
    """JONSWAP peak shape parameter from Hs (m) and Tp (s) when none is given,
    DNV-RP-C205 (3.5.5.5): 5 for Tp/sqrt(Hs) <= 3.6, exp(5.75 - 1.15 Tp/sqrt(Hs)) for
    3.6 < Tp/sqrt(Hs) < 5, 1 for Tp/sqrt(Hs) >= 5 (a flat sea, Hs = 0, counts as >= 5)."""
    if hs <= 0.0:
        return 1.0
    ratio = tp / math.sqrt(hs)
    if ratio <= 3.6:
        return 5.0
    if ratio >= 5.0:
        return 1.0
    return math.exp(5.75 - 1.15 * ratio)


def rao_band(tp: float) -> tuple[float, float]:
    """The frequencies (rad/s) a raos.csv must cover for a sea of peak period `tp`: RAO_BAND
    times the peak frequency 2 pi / tp."""
    wp = 2.0 * math.pi / tp
    return RAO_BAND[0] * wp, RAO_BAND[1] * wp


#: The band a raos.csv must cover, in multiples of the peak frequency. ShipMotion draws its
#: components from 0.5-4 wp (fmus/ship_motion/model.c) and holds a table's end rows beyond
#: it. Below 0.5 wp lies nothing a sea holds (the FMU's own lower end); above 3 wp lies
#: 1.5 % of a Pierson-Moskowitz sea's variance, 1 - exp(-1.25 / 3^4), less for gamma > 1,
#: and a vessel's RAOs are small there: a table need not reach the FMU's 4 wp.
RAO_BAND = (0.5, 3.0)


def effective_controller(
    mode: str,
    plant: CraneParams,
    cparams: dict,
    file_params: dict[str, float],
    params_file: Path | None,
    merged: dict[str, float],
    ports: KnownPorts,
    problems: list[str],
) -> dict[str, float]:
    """The parameters the controller FMU will get at set-up (the plant-derived defaults, the
    params_file, [controller.params], the FMU's own defaults for the rest), checked as the FMU
    checks them: ranges, and the relations of its model_check_parameters."""
    names = ports.controller.parameters
    model = ports.controller.model
    given = {k: float(v) for k, v in merged.items() if k in names}
    derived = {k: v for k, v in controller_params(plant, given).items() if k in names}
    values = {**ports.controller.starts, **derived}
    if mode in CONTROLLER_MODES and "mode" in names:
        values["mode"] = float(CONTROLLER_MODES[mode])
    origin = {}
    for k in values:
        if k in cparams:
            origin[k] = f"[controller.params].{k}"
        elif k in file_params:
            origin[k] = f"[controller].params_file {params_file.name if params_file else ''}: {k}"
        elif k in derived:
            origin[k] = f"{k} (derived from [plant])"
        else:
            origin[k] = f"{k} ({model}'s default)"
    for k, v in derived.items():
        if k in given or k == "mode":
            continue  # given values were checked where they were given
        kind, lo, hi = ports.controller.ranges[k]
        why = range_problem(k, v, kind, lo, hi)
        if why:
            problems.append(
                f"[controller.params].{k}: {v:g} derived from [plant] is not accepted by "
                f"{model}: {why}; set [controller.params].{k} or change [plant]"
            )
    problems.extend(relation_problems(values, origin, model))
    lo, hi = values.get("hoist_length_min"), values.get("hoist_length_max")
    length = plant.hoist.length
    if mode in CONTROLLED_MODES and lo is not None and hi is not None and lo < hi:
        if not lo <= length <= hi:
            problems.append(
                f"[plant.params].hoist.length: {length:g} m is outside {model}'s hoist length "
                f"band [{lo:g}, {hi:g}] m (hoist_length_min/max): it would report a fault and "
                "hold the pretensions on every step"
            )
    return values


#: The numbers in metrics.json a check can bound (orchestrator/metrics.compute_metrics;
#: tests/scenario/test_scenario_properties.py keeps the two in step).
METRICS = {
    *(
        f"{frame}.{a}.{stat}"
        for frame in ("angles_deg", "angles_inertial_deg")
        for a in ANGLES
        for stat in ("amplitude", "mean", "max_abs", "rms")
    ),
    "projected_area_m2.hook",
    "projected_area_m2.beam",
    "stability_time_s",
}


def metric_hint(metric: str) -> str:
    import difflib

    match = difflib.get_close_matches(metric[:MAX_NAME_CHARS], sorted(METRICS), n=1)
    return f"did you mean '{match[0]}'?" if match else "e.g. 'angles_deg.theta1.amplitude'"


#: the keys of one check: [[checks]] in a scenario, "checks" in mtaps-export.json
CHECK_KEYS = ("metric", "min", "max")


def parse_checks(items: Any, problems: list[str]) -> list[Check]:
    """The checks of a scenario's [[checks]] (or the same list as JSON, as `mtaps run-osp`
    reads it from mtaps-export.json: the one checker of both): each a table of a `metric`
    of metrics.json (METRICS) and a finite `min` and/or `max` (min <= max), nothing else.
    Every problem is appended to `problems` ("[[checks]] #n: ..."), bounded whatever the
    values hold; the checks are returned as read (use them only if no problem was added)."""
    out: list[Check] = []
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
        bad = [k for k in item if k not in CHECK_KEYS]
        if bad:
            problems.append(f"{where}{shown_name(bad[0])}: unknown key")
        numeric = True
        for key, bound in (("min", lo), ("max", hi)):
            if bound is not None and not is_finite(bound):
                got = shown_name(repr(bound))
                problems.append(f"{where}{key}: must be a finite number, got {got}")
                numeric = False
        if numeric and lo is not None and hi is not None and not lo <= hi:
            problems.append(f"{where}min: {lo} is above max {hi}: the check could never pass")
        metric = item["metric"]
        if metric not in METRICS:
            problems.append(
                f"{where}metric: {shown_name(repr(metric))} is not a number in metrics.json "
                f"({metric_hint(metric)})"
            )
        out.append(Check(metric=metric, min=lo, max=hi))
    return out
