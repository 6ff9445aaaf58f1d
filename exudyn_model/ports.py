"""The crane component's ports: names (from orchestrator.signals), units, descriptions.

Kept apart from component.py so that the port lists can be read without importing Exudyn
(orchestrator.system declares the system from them; the rig PC installs without Exudyn).
"""

from __future__ import annotations

from orchestrator.component import Port
from orchestrator.signals import (
    ANGLES,
    HOIST_LENGTH,
    RATES,
    SHIP_MOTION,
    TAGLINES,
    TENSIONS,
    tension_cmd,
)


def _ship_unit(name: str) -> str:
    return "rad/s2" if name.endswith("_ddot") else "rad/s" if name.endswith("_dot") else "rad"


def input_ports() -> dict[str, Port]:
    """The crane's inputs by name: the ship motion, then the four winch commands."""
    ports = [Port(n, _ship_unit(n), 0.0) for n in SHIP_MOTION]
    ports += [Port(tension_cmd(j), "N", 0.0, f"winch command of tagline {j}") for j in TAGLINES]
    return {p.name: p for p in ports}


def output_ports() -> dict[str, Port]:
    """The crane's outputs by name: angles, rates, measured tensions, hoist length, the hook
    and beam positions in the crane frame."""
    ports = [Port(a, "rad") for a in ANGLES] + [Port(r, "rad/s") for r in RATES]
    ports += [Port(t, "N") for t in TENSIONS]
    ports += [Port(HOIST_LENGTH, "m")]
    ports += [
        Port(f"hook_{c}", "m", description="hook/ASPD hoist point in the crane frame")
        for c in "xyz"
    ]
    ports += [
        Port(f"beam_{c}", "m", description="beam centre of mass in the crane frame") for c in "xyz"
    ]
    return {p.name: p for p in ports}


#: the crane's input names, in port order
CRANE_INPUTS: tuple[str, ...] = tuple(input_ports())
#: the crane's output names, in port order
CRANE_OUTPUTS: tuple[str, ...] = tuple(output_ports())
