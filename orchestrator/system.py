"""What the co-simulated system is, in one place: its components and their public ports, the
default wiring between them, the ship presets, the controller modes, the controller's default
parameters (the rig's tension bands are MtapsController's variables.toml start values) and the
gain rule; `build_system(scenario)` turns a checked Scenario into the components, connections
and set-up values the master steps (`orchestrator.run.execute`).

`mtaps run`, `mtaps validate`'s closed loop, the sweep, the tables and `mtaps rig-sim` all
build their system from here; scenario/reader.py checks a scenario's names against the ports
declared here.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from functools import cache, cached_property
from pathlib import Path
from typing import Any

# the crane's public port lists (declared beside its ports; no Exudyn import)
from exudyn_model.configs import CONFIGS
from exudyn_model.params import CraneParams, override
from exudyn_model.ports import CRANE_INPUTS as CRANE_INPUTS
from exudyn_model.ports import CRANE_OUTPUTS as CRANE_OUTPUTS
from orchestrator.component import Component
from orchestrator.master import Connection, Event, Master, Observer
from orchestrator.metrics import DEFAULT_DWELL_S
from orchestrator.sensors import SensorChannel, SensorSpec
from orchestrator.signals import (
    ANGLES,
    HOIST_LENGTH,
    IMU,
    RATES,
    SHIP_MOTION,
    TAGLINES,
    TENSION_CMDS,
    TENSIONS,
)

DEG = math.pi / 180.0

# ---- components ----------------------------------------------------------------------------
#: the components of every run, in set-up (and Gauss-Seidel) order
COMPONENTS = ("ship", "crane", "controller")
#: the ship motion FMU (in the FMU directory)
SHIP_FMU = "ShipMotion.fmu"

# ---- ship presets --------------------------------------------------------------------------
#: Regular ship motion presets (paper section 4 and 5.2), SI. Roll is about x1 (theta_1x).
SHIP_PRESETS: dict[str, dict[str, float]] = {
    "calm": {
        "roll_amplitude": 0.0,
        "roll_period": 10.0,
        "pitch_amplitude": 0.0,
        "pitch_period": 10.0,
    },
    "sea_state_4": {
        "roll_amplitude": 6.0 * DEG,
        "roll_period": 13.0,
        "pitch_amplitude": 1.5 * DEG,
        "pitch_period": 6.0,
    },
    "sea_state_5": {
        "roll_amplitude": 9.0 * DEG,
        "roll_period": 14.0,
        "pitch_amplitude": 2.5 * DEG,
        "pitch_period": 6.0,
    },
    # theta_1x = 4 sin(pi t / 3) deg, theta_1y = 3 sin(pi t / 5) deg
    "rig_condition_1": {
        "roll_amplitude": 4.0 * DEG,
        "roll_period": 6.0,
        "pitch_amplitude": 3.0 * DEG,
        "pitch_period": 10.0,
    },
    # theta_1x = 6 sin(pi t / 4) deg, theta_1y = 4 sin(pi t / 6) deg
    "rig_condition_2": {
        "roll_amplitude": 6.0 * DEG,
        "roll_period": 8.0,
        "pitch_amplitude": 4.0 * DEG,
        "pitch_period": 12.0,
    },
}

# ---- controller modes ----------------------------------------------------------------------
#: MtapsController's `mode` parameter per scenario mode.
CONTROLLER_MODES = {"off": 0, "tension_law": 1, "nftsmc": 2}
#: MtapsController's modes that command the tensions (all but "off"; the first is the default)
CONTROLLED_MODES = tuple(m for m, value in CONTROLLER_MODES.items() if value != 0)
#: The scenario mode that runs MtapsPositioner.fmu as the controller component.
POSITIONING = "positioning"
#: The scenario mode that runs MtapsMpc.fmu (the model predictive positioner).
MPC = "mpc"
#: The modes whose controller is a designed state-space FMU (nx, sample_time, a design file):
#: the positioner's interface, MtapsController's parameters only where they share a name.
DESIGNED_MODES = (POSITIONING, MPC)
MODES = (*CONTROLLER_MODES, *DESIGNED_MODES)
#: The default controller FMU per mode (in the FMU directory).
CONTROLLER_FMUS = {
    **{m: "MtapsController.fmu" for m in CONTROLLER_MODES},
    POSITIONING: "MtapsPositioner.fmu",
    MPC: "MtapsMpc.fmu",
}

# ---- the default wiring --------------------------------------------------------------------
SHIP_TO_CRANE = [(f"ship.{s}", f"crane.{s}") for s in SHIP_MOTION]
#: The crane base's IMU: both controller FMUs read the ship's attitude and rates.
SHIP_TO_CONTROLLER = [(f"ship.{s}", f"controller.{s}") for s in IMU]
CRANE_TO_CONTROLLER = (
    [(f"crane.{a}", f"controller.{a}") for a in ANGLES]
    + [(f"crane.{r}", f"controller.{r}") for r in RATES]
    + [(f"crane.{m}", f"controller.{m}") for m in TENSIONS]
    + [(f"crane.{HOIST_LENGTH}", f"controller.{HOIST_LENGTH}")]
)
CONTROLLER_TO_CRANE = [(f"controller.{c}", f"crane.{c}") for c in TENSION_CMDS]
#: A default connection into a controller input that the controller FMU lacks (the
#: positioner has no hoist_length) is left out; a [[connections]] entry is always checked.
DEFAULT_WIRING = SHIP_TO_CRANE + SHIP_TO_CONTROLLER + CRANE_TO_CONTROLLER + CONTROLLER_TO_CRANE

# ---- the controller's parameters -----------------------------------------------------------
#: MtapsController's variable spec: its start values are the rig's calibrated bands.
CONTROLLER_SPEC = Path(__file__).resolve().parents[1] / "fmus" / "controller" / "variables.toml"


@cache
def rig_bands() -> tuple[tuple[float, float], ...]:
    """(F_s_j, delta_j) of each tagline on the rig: MtapsController's start values (the
    paper's calibrated bands, section 5: F_s 30/25/25/30 N, delta 15/12/12/15 N)."""
    from fmus.spec import load_spec

    starts = {v.name: v.start for v in load_spec(CONTROLLER_SPEC).variables}
    return tuple((float(starts[f"F_s_{j}"]), float(starts[f"delta_{j}"])) for j in TAGLINES)


def plant_params(sc: Scenario) -> CraneParams:
    """The plant a scenario runs: its config with the scenario's [plant.params] (built once
    per Scenario, see Scenario.plant)."""
    return sc.plant


def build_plant(config: str, suspension: str, payload: str, overrides: dict) -> CraneParams:
    """A config's plant with [plant.params] overrides (raises what CraneParams raises)."""
    return override(CONFIGS[config](suspension, payload), overrides)


#: Gain design rule: the swing angle below which the tension law stops saturating.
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


def apply_gain_rule(params: dict[str, float], p: CraneParams) -> None:
    """Set K and B by design_gains for the narrowest band in `params`."""
    delta_min = min(params[f"delta_{j}"] for j in TAGLINES)
    params["K"], params["B"] = design_gains(delta_min, p.hoist.length, p.gravity)


def default_controller_params(p: CraneParams) -> dict[str, float]:
    """Controller parameters that follow from the plant: geometry, masses, tension bands,
    and gains by `design_gains`.

    The rig uses the paper's calibrated bands (`rig_bands`, section 5) whatever it carries.
    They are about 0.19 and 0.16 of the rig's 157 N hanging weight (ASPD + beam); the
    full-scale crane keeps those ratios (the paper gives none)."""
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
    for j, (fs, dl) in zip(TAGLINES, rig_bands(), strict=True):
        out[f"F_s_{j}"] = fs * ratio
        out[f"delta_{j}"] = dl * ratio
    apply_gain_rule(out, p)
    out["tension_meas_max"] = max(1e6, 10 * out["F_s_1"])
    out["tension_meas_min"] = -10.0 * ratio
    return out


def controller_params(p: CraneParams, overrides: Mapping[str, float]) -> dict[str, float]:
    """The defaults with a scenario's overrides; unless K or B is set explicitly, the gain
    rule is applied again to the bands in force (a scenario that narrows a band gets the
    damping that band allows, not the default band's)."""
    out = default_controller_params(p) | dict(overrides)
    if "K" not in overrides and "B" not in overrides:
        apply_gain_rule(out, p)
    return out


# ---- a run's description --------------------------------------------------------------------
# What a scenario file says (orchestrator/scenario/reader.py reads and checks it into a
# Scenario): a new scenario field is a field here, its reading and checking in
# scenario/reader.py, and its use in build_system below.


@dataclass(frozen=True)
class Check:
    """A pass/fail criterion on a metric (dotted path into metrics.json)."""

    metric: str
    min: float | None = None
    max: float | None = None


@dataclass(frozen=True)
class Scenario:
    path: Path
    name: str
    paper_ref: str
    description: str
    stop: float
    step: float
    window_s: float
    band_deg: float
    algorithm: str
    plant_config: str
    payload: str
    suspension: str
    plant_overrides: dict[str, Any]
    initial: dict[str, float]  # rad
    taglines: bool
    ship: dict[str, float]  # ShipMotion FMU parameters, SI
    controller_mode: str
    controller_params: dict[str, float]
    ship_fmu: Path
    controller_fmu: Path
    sensors: dict[str, SensorSpec] = field(default_factory=dict)
    seed: int = 0
    events: list[Event] = field(default_factory=list)
    checks: list[Check] = field(default_factory=list)
    connections: list[Connection] = field(default_factory=list)
    #: where the paper reports this run: {"table": 4, "case": "...", "column": "mtaps"}
    paper: dict[str, Any] | None = None
    sha256: str = ""
    #: [controller].params_file (already merged into controller_params), for the manifest
    controller_params_file: Path | None = None
    #: the irregular sea as the scenario states it (spectrum, hs_m, tp_s, gamma and where it
    #: came from, heading_deg, seed, n_components, raos {path, sha256} or None), for the
    #: manifest; None for a regular sea. `ship` holds the FMU parameters it gives.
    sea: dict[str, Any] | None = None
    #: [evaluation] stability_dwell_s (orchestrator.metrics.DEFAULT_DWELL_S unless given)
    dwell_s: float = DEFAULT_DWELL_S

    @cached_property
    def plant(self) -> CraneParams:
        """The plant this scenario runs, built once (the reader hands over the one it
        checked: `resolved`). A `dataclasses.replace` copy builds its own."""
        return build_plant(self.plant_config, self.suspension, self.payload, self.plant_overrides)

    def resolved(self, plant: CraneParams | None) -> None:
        """Keep `plant`, the reader's check of this scenario's [plant] (the very plant
        `plant` would build), so that nothing builds it again."""
        if plant is not None:
            self.__dict__["plant"] = plant

    @property
    def n_steps(self) -> int:
        return round(self.stop / self.step)

    def digest(self) -> str:
        """sha256 of the scenario's content (canonical JSON of its tables)."""
        return self.sha256


# ---- the system ----------------------------------------------------------------------------


@dataclass
class System:
    """Components, the connections between them and each component's set-up values, with
    what the master needs to step them (step, algorithm, events, sensor stage)."""

    components: list[Component]
    connections: list[Connection]
    params: dict[str, dict[str, float]]
    step: float
    algorithm: str = "jacobi"
    events: Sequence[Event] = ()
    sensors: Sequence[SensorChannel] = field(default_factory=list)

    def master(self, observers: Sequence[Observer] = ()) -> Master:
        """A master over the components (not yet initialised)."""
        return Master(
            self.components,
            self.connections,
            self.step,
            algorithm=self.algorithm,
            events=self.events,
            observers=observers,
            sensors=self.sensors,
        )

    def terminate(self) -> None:
        """End every component (each one even if one before it fails)."""
        for comp in self.components:
            try:
                comp.terminate()
            except Exception:  # a component that failed may not terminate cleanly
                pass


def build_system(sc: Scenario) -> System:
    """The ship FMU, the Exudyn crane and the controller FMU a checked scenario runs, wired
    as it says, with their set-up values. Raises what a component raises when it is built
    (an FmuError for an FMU, the plant's own error for the crane)."""
    from exudyn_model.component import ExudynCrane
    from orchestrator.fmu import FmuComponent

    p = sc.plant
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
    if sc.controller_mode not in DESIGNED_MODES:
        cparams["mode"] = CONTROLLER_MODES[sc.controller_mode]
    pretension = [cparams[f"F_s_{j}"] for j in TAGLINES]
    crane_setup = {"taglines": 1 if sc.taglines else 0, **sc.initial}
    crane_setup.update({f"tension_0_{j}": pretension[j - 1] for j in TAGLINES})
    sensors = [SensorChannel(f"crane.{name}", spec, sc.seed) for name, spec in sc.sensors.items()]
    return System(
        components=[ship, crane, controller],
        connections=list(sc.connections),
        params={"ship": sc.ship, "crane": crane_setup, "controller": cparams},
        step=sc.step,
        algorithm=sc.algorithm,
        events=sc.events,
        sensors=sensors,
    )
