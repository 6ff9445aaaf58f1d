"""A scenario made ready for a bound (periodic or clairvoyant): the what-ifs of `mtaps bound
--set` applied, its bands, the angles its average runs over, and the checks both bounds make on
their inputs (one BoundError line each)."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from orchestrator.signals import ANGLES, TAGLINES

ANGLE_INDEX = {a: k for k, a in enumerate(ANGLES)}


class BoundError(ValueError):
    """A bound that cannot be computed as asked (bad key or value, not periodic, ...)."""


#: --set keys that change the ship (the Scenario's ShipMotion parameters), besides `ship.preset`
SHIP_SET_KEYS = {
    "ship.roll_amplitude_deg": ("roll_amplitude", math.pi / 180.0),
    "ship.roll_period": ("roll_period", 1.0),
    "ship.roll_phase_deg": ("roll_phase", math.pi / 180.0),
    "ship.pitch_amplitude_deg": ("pitch_amplitude", math.pi / 180.0),
    "ship.pitch_period": ("pitch_period", 1.0),
    "ship.pitch_phase_deg": ("pitch_phase", math.pi / 180.0),
}

BAND_SET_KEYS = {f"{k}_{j}" for k in ("F_s", "delta") for j in TAGLINES} | {"band_scale"}

#: the largest seed ShipMotion takes (its `seed` is an FMI Integer)
MAX_SEED = 2**31 - 1


def case_angles(payload: str) -> tuple[str, ...]:
    """The angles a case's average runs over (as the paper's tables): hook and beam with a
    slender beam, the hook alone with a regular payload."""
    return tuple(ANGLE_INDEX) if payload == "sbp" else ("theta1", "psi1")


def _number(key: str, value: Any) -> float:
    if isinstance(value, bool):
        raise BoundError(f"--set {key}: must be a number, got {value!r}")
    try:
        out = float(value)
    except (TypeError, ValueError):
        raise BoundError(f"--set {key}: must be a number, got {value!r}") from None
    if not math.isfinite(out):
        raise BoundError(f"--set {key}: must be finite, got {value!r}")
    return out


def _preset_ship(sc: Any, overrides: Mapping[str, Any]) -> dict[str, float]:
    """The scenario's ship, or the preset `ship.preset` names."""
    from orchestrator.system import SHIP_PRESETS

    if "ship.preset" not in overrides:
        return dict(sc.ship)
    preset = overrides["ship.preset"]
    if preset not in SHIP_PRESETS:
        raise BoundError(
            f"--set ship.preset: must be one of {sorted(SHIP_PRESETS)}, got {preset!r}"
        )
    return dict(SHIP_PRESETS[preset])


def _seed_value(key: str, value: Any) -> int:
    """An irregular sea's seed what-if: an integer in [0, MAX_SEED]."""
    v = _number(key, value)
    if v != int(v) or not 0 <= v <= MAX_SEED:
        raise BoundError(f"--set {key}: must be an integer in [0, {MAX_SEED}], got {value!r}")
    return int(v)


def _ship_overrides(
    sc: Any, overrides: Mapping[str, Any]
) -> tuple[dict[str, float], dict[str, Any] | None]:
    """The ship's what-ifs: (ShipMotion parameters, the irregular sea as stated or None).
    ship.preset replaces the whole ship with a regular preset; then, or in a regular sea,
    ship.<roll|pitch>_<amplitude_deg|period|phase_deg> change it; in an irregular sea
    ship.seed draws another realisation. A key of the other kind of sea is refused."""
    ship = _preset_ship(sc, overrides)
    sea = None if "ship.preset" in overrides else (dict(sc.sea) if sc.sea else None)
    kind = "irregular ([ship] spectrum)" if sea is not None else "regular"
    for key, value in overrides.items():
        if key == "ship.preset" or not key.startswith("ship."):
            continue
        if key == "ship.seed":
            if sea is None:
                raise BoundError(f"--set {key}: only for an irregular sea; this sea is regular")
            ship["seed"] = sea["seed"] = _seed_value(key, value)
        elif key in SHIP_SET_KEYS:
            if sea is not None:
                raise BoundError(
                    f"--set {key}: a regular-sea key, but this sea is {kind}: use ship.seed, "
                    "or ship.preset for a regular sea"
                )
            name, v = _ship_value(key, value)
            ship[name] = v
        else:
            known = ", ".join(["ship.preset", "ship.seed", *sorted(SHIP_SET_KEYS)])
            raise BoundError(f"--set {key}: unknown ship key (known: {known})")
    return ship, sea


def _ship_value(key: str, value: Any) -> tuple[str, float]:
    """A ship what-if (SHIP_SET_KEYS) as (ShipMotion parameter, SI value)."""
    name, factor = SHIP_SET_KEYS[key]
    v = _number(key, value)
    if name.endswith("period") and not v > 0:
        raise BoundError(f"--set {key}: must be > 0, got {value!r}")
    return name, v * factor


def _band_value(key: str, value: Any) -> float:
    """A band what-if (BAND_SET_KEYS): a number >= 0."""
    v = _number(key, value)
    if v < 0:
        raise BoundError(f"--set {key}: must be >= 0, got {value!r}")
    return v


def _leaf(key: str, leaves: list[str]) -> str:
    """The crane parameter a what-if key names: dotted, or a unique leaf name."""
    name = key.removeprefix("plant.")
    matches = [p for p in leaves if p == name or p.rsplit(".", 1)[-1] == name]
    if len(matches) != 1:
        import difflib

        near = difflib.get_close_matches(name, leaves + sorted(BAND_SET_KEYS), n=1)
        hint = (
            f"ambiguous, use one of {matches}"
            if matches
            else f"unknown key{f' (did you mean {near[0]!r}?)' if near else ''}"
        )
        raise BoundError(f"--set {key}: {hint}")
    return matches[0]


def _plant_value(key: str, value: Any, base: Any, leaves: list[str]) -> tuple[str, Any]:
    """A crane-parameter what-if as (dotted path, value of the parameter's type)."""
    path = _leaf(key, leaves)
    current: Any = base
    for part in path.split("."):
        current = getattr(current, part)
    if isinstance(current, str):
        return path, str(value)
    if isinstance(current, bool) or isinstance(current, int):
        v = _number(key, value)
        if v != int(v):
            raise BoundError(f"--set {key}: must be an integer, got {value!r}")
        return path, int(v)
    if isinstance(current, tuple):
        raise BoundError(f"--set {key}: a vector parameter cannot be set here")
    return path, _number(key, value)


def apply_overrides(sc: Any, overrides: Mapping[str, Any]) -> tuple[Any, dict[str, float], float]:
    """The scenario with the what-ifs applied: (scenario, controller band overrides, band
    scale). Keys: the ship's (_ship_overrides); F_s_j, delta_j, band_scale; anything else is
    a crane parameter (exudyn_model.params.override: dotted, e.g. hook.tagline_drop, or a
    unique leaf name, e.g. tagline_drop)."""
    from exudyn_model.params import leaf_paths, override
    from orchestrator.system import plant_params

    plant = dict(sc.plant_overrides)
    bands: dict[str, float] = {}
    band_scale = 1.0
    base = plant_params(sc)
    leaves = list(leaf_paths(base))
    ship, sea = _ship_overrides(sc, overrides)
    for key, value in overrides.items():
        if key.startswith("ship."):
            continue
        if key == "band_scale":
            band_scale = _band_value(key, value)
        elif key in BAND_SET_KEYS:
            bands[key] = _band_value(key, value)
        else:
            path, v = _plant_value(key, value, base, leaves)
            plant[path] = v
    try:
        override(base, {k: v for k, v in plant.items() if k not in sc.plant_overrides})
        new = dataclasses.replace(sc, ship=ship, sea=sea, plant_overrides=plant)
        plant_params(new)
    except (KeyError, ValueError, TypeError) as exc:
        raise BoundError(f"--set: {exc}") from None
    return new, bands, band_scale


def load_for_bound(
    scenario: Any, overrides: Mapping[str, Any], fmu_dir: str | Path
) -> tuple[Any, dict[str, float], float]:
    """The Scenario (read if a file) with the what-ifs applied, either sea: (scenario, band
    overrides, band scale) as apply_overrides gives them."""
    from orchestrator.scenario.reader import ScenarioError, load_scenario

    if isinstance(scenario, str | Path):
        try:
            scenario = load_scenario(scenario, fmu_dir)
        except ScenarioError as exc:
            raise BoundError(str(exc)) from None
    return apply_overrides(scenario, overrides)


def scenario_bands(
    p: Any, sc: Any, bands: Mapping[str, float], band_scale: float
) -> tuple[np.ndarray, np.ndarray]:
    """F_s and delta (4 each, N): the controller's defaults, the scenario's and the what-ifs'
    values, delta times band_scale."""
    from orchestrator.system import controller_params

    cp = controller_params(p, {**sc.controller_params, **bands})
    F_s = np.array([cp[f"F_s_{j}"] for j in TAGLINES])
    delta = band_scale * np.array([cp[f"delta_{j}"] for j in TAGLINES])
    return F_s, delta


def reference_scale(reference: Mapping[str, float], angles: Sequence[str]) -> np.ndarray:
    """The angles' reference amplitudes (the objective's units), refused unless all > 0."""
    scale = np.array([float(reference[a]) for a in angles])
    if not np.all(scale > 0):
        raise BoundError(f"uncontrolled amplitudes must be > 0 for {list(angles)}, got {scale}")
    return scale


def check_band_widths(delta: Any) -> None:
    """The band half-widths, refused unless finite and >= 0."""
    delta = np.asarray(delta, float)
    if np.any(delta < 0) or not np.all(np.isfinite(delta)):
        raise BoundError(f"band half-widths must be finite and >= 0, got {delta.tolist()}")


def check_max_offset(max_offset_deg: float | None) -> None:
    """The positioning requirement, refused unless None or finite and >= 0."""
    X = max_offset_deg
    if X is not None and not (math.isfinite(X) and X >= 0):
        raise BoundError(f"max_offset_deg must be finite and >= 0, got {X!r}")
