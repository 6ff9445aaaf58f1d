"""Parameters of the crane model: frozen dataclasses in SI units (angles in rad).

The paper gives the jib geometry (Table 1, section 5) and the rig's masses; everything else
has a documented default in configs.py. Any leaf can be overridden by name, either dotted
("hoist.EA") or, where unique, bare ("EA"), through `override`.
"""

from __future__ import annotations

import dataclasses
import math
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
    out = {}
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        path = f"{prefix}{f.name}"
        if dataclasses.is_dataclass(value):
            out.update(leaf_paths(value, path + "."))
        else:
            out[path] = path
    return out


def override(params: CraneParams, values: dict[str, Any]) -> CraneParams:
    """A copy of `params` with leaves replaced; names are dotted paths or unique leaf names."""
    paths = list(leaf_paths(params))
    resolved: dict[str, Any] = {}
    for name, value in values.items():
        if name in paths:
            resolved[name] = value
            continue
        matches = [p for p in paths if p.rsplit(".", 1)[-1] == name]
        if len(matches) != 1:
            hint = f"ambiguous, use one of {matches}" if matches else "unknown parameter"
            raise KeyError(f"{name!r}: {hint}")
        resolved[matches[0]] = value
    return _replace(params, resolved)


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
            changes[f.name] = new
    return dataclasses.replace(obj, **changes)
