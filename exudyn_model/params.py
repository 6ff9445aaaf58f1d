"""Parameters of the crane model: frozen dataclasses in SI units (angles in rad).

The paper gives the jib geometry (Table 1, section 5) and the rig's masses; everything else
has a documented default in configs.py. Any leaf can be overridden by name, either dotted
("hoist.EA") or, where unique, bare ("EA"), through `override`. `checked_override` is the
one check of such overrides (a scenario's [plant.params], Crane.fmu's plant_overrides and
`override` itself run it): every name known, every value of its leaf's type, finite, inside
its range, then the plant's own cross-checks (`validate`).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

SUSPENSIONS = ("hook", "aspd")
PAYLOADS = ("sbp", "regular", "none")
HOIST_MODELS = ("spring", "ancf")


@dataclass(frozen=True)
class CraneGeometry:
    """Jib geometry in the crane frame x2y2z2 (origin O2 at the jib foot, Eqs. 12-16)."""

    L_O2D: float
    L_O2E: float
    L_EF: float
    beta1: float
    L_O2H: float
    L_HM: float
    L_MN: float
    beta2: float
    L_O2K: float
    luff: float
    slew: float = 0.0
    #: O2 in the ship frame (Lx, Ly, Lz of Eq. 21), relative to the point the ship rotates about.
    base_offset: tuple[float, float, float] = (0.0, 0.0, 1.5)

    def points(self) -> dict[str, np.ndarray]:
        """Jib points D, E, F, H, S, N, K in the crane frame (same formulas as the controller)."""
        cl, sl = math.cos(self.luff), math.sin(self.luff)
        lat_x = self.L_O2H + self.L_MN * math.sin(self.beta2)
        lat_y = self.L_HM + self.L_MN * math.cos(self.beta2)
        return {
            "D": np.array([self.L_O2D * cl, 0.0, self.L_O2D * sl]),
            "E": np.array([self.L_O2E * cl, 0.0, self.L_O2E * sl]),
            "F": np.array(
                [
                    self.L_O2E * cl + self.L_EF * math.cos(self.beta1),
                    0.0,
                    self.L_O2E * sl - self.L_EF * math.sin(self.beta1),
                ]
            ),
            "H": np.array([self.L_O2H * cl, 0.0, self.L_O2H * sl]),
            "S": np.array([lat_x * cl, lat_y, lat_x * sl]),
            "N": np.array([lat_x * cl, -lat_y, lat_x * sl]),
            "K": np.array([self.L_O2K * cl, 0.0, self.L_O2K * sl]),
        }

    def anchors(self) -> list[np.ndarray]:
        """Tagline anchors in tagline order 1..4: F, S, N, K."""
        p = self.points()
        return [p["F"], p["S"], p["N"], p["K"]]


@dataclass(frozen=True)
class HookBody:
    """The body at P1: a hook (MTAS) or the ASPD (MTAPS)."""

    mass: float
    #: ASPD: half the side of the square anti-swing platform; taglines attach at its
    #: corners' midpoints toward each anchor (offset from the centre P1), hoist at its top.
    platform_half_width: float = 0.0
    #: ASPD radius of gyration (solid box approximation) for its inertia.
    radius_of_gyration: float = 0.05
    #: ASPD: how far below the hoist pin's height the four tagline attachment points sit, m
    #: (body frame: pin at (0, 0, w), attachments at (+-w, 0, w - drop), (0, +-w, w - drop)).
    #: At 0 a horizontal tagline pull passes through the pin's height, so only the taglines'
    #: vertical components times w tilt the ASPD; a drop adds the horizontal components times
    #: the drop. Bounded to [0, 2 w]: the attachments stay on the body, between the pin (top)
    #: and the clamp face (bottom, z = -w).
    tagline_drop: float = 0.0


@dataclass(frozen=True)
class Payload:
    kind: str  # "sbp" (slender beam), "regular" (compact mass at the hook), "none"
    mass: float
    #: beam length 2 L2 (CoM L2 below the hook); unused for compact payloads
    length: float = 0.0
    radius: float = 0.02

    @property
    def half_length(self) -> float:
        """L2: hook to beam centre of mass."""
        return 0.5 * self.length


@dataclass(frozen=True)
class Rope:
    """Hoist rope from D to P1: tension-only axial spring-damper (or ANCF cable elements)."""

    length: float
    EA: float
    #: axial damping ratio of the rope mode with the suspended mass
    damping_ratio: float = 0.05
    model: str = "spring"
    mass_per_length: float = 0.0
    ancf_elements: int = 8
    #: effective bending stiffness of the wire rope, N m^2 (ANCF option only)
    bending_stiffness: float = 0.0

    @property
    def stiffness(self) -> float:
        """Axial stiffness of the whole rope EA / L, N/m (the spring rope's k; the ANCF rope's
        damping follows from it too)."""
        return self.EA / self.length


@dataclass(frozen=True)
class Winch:
    """Tagline winch: tension follows the command through a first-order lag and a rate limit."""

    time_constant: float
    rate_limit: float  # N/s


@dataclass(frozen=True)
class Gripper:
    """ASPD gripper clamping the beam: stiff rotational spring-damper saturating at slip."""

    clamping_force: float  # N, Eq. 9
    friction_coefficient: float
    lever_arm: float  # m, distance between the jaws' contact lines along the beam
    stiffness: float  # N m / rad
    damping: float  # N m s / rad

    @property
    def slip_torque(self) -> float:
        """Largest bending moment the clamp holds: the jaws' friction couple mu F_c a."""
        return self.friction_coefficient * self.clamping_force * self.lever_arm


@dataclass(frozen=True)
class SolverSettings:
    #: largest inner time step of the implicit solver (the comm step is split to meet it).
    #: 10 ms (one inner step per 10 ms communication step) vs 5 ms, measured on the rig:
    #: pendulum period error 6.9e-5 vs 1.7e-5, double-pendulum frequencies 9.4e-4 vs 5.2e-4,
    #: 100 s energy drift 6.6e-5 vs 4.0e-5 of the swing energy; 1.4x faster.
    max_inner_step: float = 0.01
    #: generalized-alpha spectral radius. 1.0 (no numerical dissipation) let the undamped
    #: constraint/rope modes grow until Newton failed after ~90 s in the 3D energy test; 0.95
    #: stays stable and loses < 1e-4 of the swing energy in 100 s (tests/integration).
    spectral_radius: float = 0.95
    newton_relative_tolerance: float = 1e-8
    #: solver steps between Newton Jacobian rebuilds (modified Newton also rebuilds it by
    #: itself when convergence slows). 10 measured fastest: 73 vs 88 us per full-scale ASPD
    #: step, states equal to 1.2e-8 after 20 s. The ANCF rope always rebuilds (component.py).
    jacobian_refresh_steps: int = 10


@dataclass(frozen=True)
class CraneParams:
    name: str
    geometry: CraneGeometry
    suspension: str
    hook: HookBody
    payload: Payload
    hoist: Rope
    winch: Winch
    gripper: Gripper
    gravity: float = 9.81
    solver: SolverSettings = field(default_factory=SolverSettings)

    @property
    def hanging_mass(self) -> float:
        """Mass the hoist rope carries, kg: the hook (or ASPD) and the payload, if any."""
        return self.hook.mass + (self.payload.mass if self.payload.kind != "none" else 0.0)

    @property
    def rope_damping(self) -> float:
        """Axial damping of the hoist rope, N s/m: 2 zeta sqrt(k m), the damping ratio zeta
        of the rope mode with the hanging mass m (rope stiffness k = `Rope.stiffness`)."""
        return 2.0 * self.hoist.damping_ratio * math.sqrt(self.hoist.stiffness * self.hanging_mass)

    def __post_init__(self) -> None:
        problems = validate(self)
        if problems:
            raise ValueError(f"crane parameters '{self.name}': " + "; ".join(problems))


def validate(p: CraneParams) -> list[str]:
    """Every inconsistency at once, each naming the parameter."""
    out = []
    if p.suspension not in SUSPENSIONS:
        out.append(f"suspension must be one of {SUSPENSIONS}, not {p.suspension!r}")
    if p.payload.kind not in PAYLOADS:
        out.append(f"payload.kind must be one of {PAYLOADS}, not {p.payload.kind!r}")
    if p.hoist.model not in HOIST_MODELS:
        out.append(f"hoist.model must be one of {HOIST_MODELS}, not {p.hoist.model!r}")
    if p.payload.kind == "sbp" and not p.payload.length > 0:
        out.append("payload.length must be > 0 for a slender beam")
    for label, value in (
        ("hook.mass", p.hook.mass),
        ("hoist.length", p.hoist.length),
        ("hoist.EA", p.hoist.EA),
        ("winch.time_constant", p.winch.time_constant),
        ("winch.rate_limit", p.winch.rate_limit),
        ("gravity", p.gravity),
    ):
        if not (math.isfinite(value) and value > 0):
            out.append(f"{label} must be a finite number > 0, not {value!r}")
    if p.payload.kind != "none" and not p.payload.mass > 0:
        out.append("payload.mass must be > 0")
    if p.hoist.model == "ancf" and not p.hoist.mass_per_length > 0:
        out.append("hoist.mass_per_length must be > 0 for the ANCF rope")
    weight = p.hanging_mass * p.gravity
    if p.hoist.EA > 0 and weight >= p.hoist.EA:  # False for nan: reported above
        out.append(
            f"hoist.EA = {p.hoist.EA:g} N must exceed the hanging weight {weight:g} N "
            "((hook.mass + payload.mass) * gravity): the rope would stretch past its length"
        )
    out += _validate_aspd(p)
    return out


def _validate_aspd(p: CraneParams) -> list[str]:
    """The ASPD's tagline attachments must lie on its body: 0 <= tagline_drop <= 2 w."""
    drop, w = p.hook.tagline_drop, p.hook.platform_half_width
    if not isinstance(drop, (int, float)) or not math.isfinite(drop):
        return [f"hook.tagline_drop must be a finite number, not {drop!r}"]
    if p.suspension != "aspd":
        if drop != 0.0:
            return [
                "hook.tagline_drop applies to the ASPD only (suspension = 'aspd'); it must "
                f"be 0 for a hook, not {drop!r}"
            ]
        return []
    if not (math.isfinite(w) and w >= 0):
        return [f"hook.platform_half_width must be a finite number >= 0, not {w!r}"]
    if not 0.0 <= drop <= 2.0 * w:
        return [
            f"hook.tagline_drop must be in [0, 2 * hook.platform_half_width] = [0, {2 * w:g}] m "
            f"(the attachments stay on the ASPD, between the hoist pin and the clamp), "
            f"not {drop!r}"
        ]
    return []


def leaf_paths(obj: Any, prefix: str = "") -> dict[str, str]:
    """Map dotted leaf paths of a dataclass tree to themselves (the names `override` takes)."""
    return {path: path for path in leaf_values(obj, prefix)}


def leaf_values(obj: Any, prefix: str = "") -> dict[str, Any]:
    """Dotted leaf path -> value of a dataclass tree, in field order."""
    out: dict[str, Any] = {}
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        if dataclasses.is_dataclass(value):
            out.update(leaf_values(value, f"{prefix}{f.name}."))
        else:
            out[f"{prefix}{f.name}"] = value
    return out


# ---- the one check of an override -------------------------------------------------------------

HALF_PI = math.pi / 2
#: Leaves that must be > 0 (every plant number must be finite).
POSITIVE = {
    "hook.mass",
    "hook.radius_of_gyration",
    "payload.radius",
    "hoist.length",
    "hoist.EA",
    "winch.time_constant",
    "winch.rate_limit",
    "gripper.stiffness",
    "gravity",
    "solver.max_inner_step",
    "solver.newton_relative_tolerance",
}
#: Leaves that must be >= 0.
NON_NEGATIVE = {
    *(f"geometry.{k}" for k in ("L_O2D", "L_O2E", "L_EF", "L_O2H", "L_HM", "L_MN", "L_O2K")),
    "hook.platform_half_width",
    "hook.tagline_drop",
    "payload.mass",
    "payload.length",
    "hoist.damping_ratio",
    "hoist.mass_per_length",
    "hoist.bending_stiffness",
    "gripper.clamping_force",
    "gripper.friction_coefficient",
    "gripper.lever_arm",
    "gripper.damping",
}
#: Leaves with a closed range: the jib angles (the controller FMU's own [-pi/2, pi/2]), the
#: solver's, and the ANCF rope's element count: 8 by default; its dense Newton solve grows
#: with the cube of the count (a 10 ms rig step, measured: 8 elements 1 ms, 100 39 ms, 200
#: 190 ms, 400 580 ms; 1000 had not done 10 steps after 10 min, 900 MB; 1e5 crashed the
#: process), so 100 at most. The inner step: 10 ms by default; 1e-5 s is 1000 inner steps
#: per 10 ms step (about 25 ms), 1e-12 s ran past 60 s for one.
RANGES = {
    "geometry.beta1": (-HALF_PI, HALF_PI),
    "geometry.beta2": (-HALF_PI, HALF_PI),
    "geometry.luff": (-HALF_PI, HALF_PI),
    "geometry.slew": (-2 * math.pi, 2 * math.pi),
    "solver.spectral_radius": (0.0, 1.0),
    "solver.max_inner_step": (1e-5, 1.0),
    "hoist.ancf_elements": (1, 100),
    "solver.jacobian_refresh_steps": (1, 10000),
}
#: The largest size of any plant number: our largest is hoist.EA = 1e8 N (full scale);
#: lengths, masses and stiffnesses of 1e300 overflowed or divided by zero in the build.
MAX_MAGNITUDE = 1e12
#: The smallest value of a leaf that must be > 0: our smallest is the solver's relative
#: tolerance 1e-8; a hoist 1e-300 m long divided by zero in the build.
MIN_POSITIVE = 1e-12
#: Leaves the configuration itself chooses (configs.CONFIGS[name](suspension, payload.kind)):
#: never overridden. Each caller says where they are set instead.
CHOSEN = ("name", "suspension", "payload.kind")


@dataclass(frozen=True)
class OverrideProblem:
    """Why an override cannot be applied: `key` as the caller gave it (None: no key, the
    configuration as a whole, e.g. a payload it gives), `why` naming the leaf and its range."""

    key: str | None
    why: str


def _is_number(v: Any) -> bool:
    return not isinstance(v, bool) and isinstance(v, int | float)


def _show(lo: float, hi: float) -> str:
    return f"[{lo:g}, {hi:g}]"


def leaf_problem(path: str, value: Any, default: Any) -> str | None:
    """Why `value` cannot replace the leaf `path` (whose default is `default`), or None: the
    default's type (a list or tuple of as many finite numbers for a tuple, a whole number
    for an int), finite, at most MAX_MAGNITUDE in size, POSITIVE (and >= MIN_POSITIVE),
    NON_NEGATIVE and RANGES. The leaves of CHOSEN are the caller's to refuse."""
    if isinstance(default, str):
        if path == "hoist.model" and value not in HOIST_MODELS:
            return f"must be one of {list(HOIST_MODELS)}, got {value!r}"
        return None if isinstance(value, str) else f"must be a string, got {value!r}"
    if isinstance(default, tuple):
        ok = isinstance(value, list | tuple) and len(value) == len(default)
        if not ok or not all(_is_number(x) and math.isfinite(x) for x in value):
            return f"must be a list of {len(default)} finite numbers, got {value!r}"
        if any(abs(x) > MAX_MAGNITUDE for x in value):
            return f"{path}: every number must be at most {MAX_MAGNITUDE:g} in size"
        return None
    # each message names the leaf path too: the key may be a bare name ("EA")
    if not _is_number(value) or not math.isfinite(value):
        return f"{path} must be a finite number, got {value!r}"
    if abs(value) > MAX_MAGNITUDE:
        return f"{path} = {value!r} is larger than {MAX_MAGNITUDE:g} in size"
    if isinstance(default, int) and value != int(value):
        return f"{path} must be a whole number, got {value!r}"
    if path in POSITIVE and not value > 0:
        return f"{path} must be a finite number > 0, got {value!r}"
    if path in POSITIVE and value < MIN_POSITIVE:
        return f"{path} = {value!r} is smaller than {MIN_POSITIVE:g}"
    if path in NON_NEGATIVE and not value >= 0:
        return f"{path} must be a finite number >= 0, got {value!r}"
    if path in RANGES:
        lo, hi = RANGES[path]
        if not lo <= value <= hi:
            return f"{path} = {value!r} is outside {_show(lo, hi)}"
    return None


def _resolve(name: str, paths: list[str]) -> tuple[str | None, str]:
    """(the leaf path `name` names, '') or (None, why not): a dotted path, or a unique leaf
    name."""
    if name in paths:
        return name, ""
    matches = [p for p in paths if p.rsplit(".", 1)[-1] == name]
    if len(matches) == 1:
        return matches[0], ""
    return None, f"ambiguous, use one of {matches}" if matches else "unknown parameter"


#: what a leaf of CHOSEN gets when the caller gives no wording of its own
_CHOSEN_WHY = "chosen by the configuration (name, suspension, payload kind): not overridable"


def checked_override(
    base: CraneParams, values: Mapping[str, Any], chosen: Mapping[str, str] | None = None
) -> tuple[CraneParams | None, list[OverrideProblem]]:
    """(`base` with `values`, []) or (None, every reason it cannot be, in the order given):
    each key known (a dotted path or a unique leaf name), not a leaf of CHOSEN (`chosen`
    says why, per leaf, in the caller's words), no leaf given twice, each value as
    leaf_problem wants it; then, if all of that holds, the plant's own cross-checks
    (`validate`), each under the key it is about."""
    leaves = leaf_values(base)
    paths = list(leaves)
    out: list[OverrideProblem] = []
    given: dict[str, str] = {}  # leaf path -> the key it was given by
    for name, value in values.items():
        path, why = _resolve(name, paths)
        if path is None:
            out.append(OverrideProblem(name, why))
            continue
        if path in given:
            out.append(OverrideProblem(name, f"{path} is given twice (as {given[path]!r} too)"))
            continue
        given[path] = name
        if path in CHOSEN:
            why = (chosen or {}).get(path, _CHOSEN_WHY)
        else:
            why = leaf_problem(path, value, leaves[path]) or ""
        if why:
            out.append(OverrideProblem(name, why))
    if out:
        return None, out
    try:
        return _replace(base, {path: values[name] for path, name in given.items()}), []
    except (KeyError, ValueError, TypeError) as exc:  # the plant's own cross-checks
        return None, _by_key(str(exc), given)


def _by_key(message: str, given: dict[str, str]) -> list[OverrideProblem]:
    """CraneParams' own "crane parameters 'rig': a must ...; b must ..." as one problem per
    part, each under the key that gave the leaf it names (None if no key did, e.g. a
    payload the configuration gives)."""
    _, sep, rest = message.partition(": ")
    parts = (rest if sep and message.startswith("crane parameters") else message).split("; ")
    return [OverrideProblem(given.get(part.split(" ", 1)[0]), part) for part in parts]


def override(params: CraneParams, values: Mapping[str, Any]) -> CraneParams:
    """A copy of `params` with leaves replaced; names are dotted paths or unique leaf names.
    Checked by checked_override: KeyError for an unknown or ambiguous name, else ValueError
    naming every bad value."""
    new, problems = checked_override(params, values)
    for p in problems:
        if p.why == "unknown parameter" or p.why.startswith("ambiguous"):
            raise KeyError(f"{p.key!r}: {p.why}")
    if new is None:
        raise ValueError(
            f"crane parameters '{params.name}': "
            + "; ".join(
                p.why if p.key is None or p.key in p.why else f"{p.key}: {p.why}" for p in problems
            )
        )
    return new


def _replace(obj: Any, resolved: dict[str, Any], prefix: str = "") -> Any:
    changes = {}
    for f in dataclasses.fields(obj):
        path = f"{prefix}{f.name}"
        value = getattr(obj, f.name)
        if dataclasses.is_dataclass(value):
            sub = {k: v for k, v in resolved.items() if k.startswith(path + ".")}
            if sub:
                changes[f.name] = _replace(value, sub, path + ".")
        elif path in resolved:
            new = resolved[path]
            if isinstance(value, tuple):
                new = tuple(float(x) for x in new)
            elif isinstance(value, float):
                new = float(new)
            elif isinstance(value, int) and not isinstance(value, bool):
                new = int(new)  # a whole float (8.0) as the int the leaf holds
            changes[f.name] = new
    return dataclasses.replace(obj, **changes)
