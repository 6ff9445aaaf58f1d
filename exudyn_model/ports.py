"""The crane component's ports: names, units, descriptions.

Kept apart from component.py so that the port lists can be read without importing Exudyn
(orchestrator.system declares the system from them; the rig PC installs without Exudyn).
"""

from __future__ import annotations

from orchestrator.component import Port

#: ship motion the crane reads (rad, rad/s, rad/s2)
SHIP_INPUTS = ("roll", "roll_dot", "roll_ddot", "pitch", "pitch_dot", "pitch_ddot")
#: swing angles of the rope (1) and the beam (2), crane frame, Eq. 10 convention
ANGLES = ("theta1", "psi1", "theta2", "psi2")
TENSION_CMD = tuple(f"tension_cmd_{j}" for j in range(1, 5))
TENSION_MEAS = tuple(f"tension_meas_{j}" for j in range(1, 5))


def input_ports() -> dict[str, Port]:
    """The crane's inputs by name: the ship motion, then the four winch commands."""
    ports = [
        Port(n, "rad" if "dot" not in n else ("rad/s" if "ddot" not in n else "rad/s2"), 0.0)
        for n in SHIP_INPUTS
    ]
    ports += [
        Port(f"tension_cmd_{j}", "N", 0.0, f"winch command of tagline {j}") for j in range(1, 5)
    ]
    return {p.name: p for p in ports}


def output_ports() -> dict[str, Port]:
    """The crane's outputs by name: angles, rates, measured tensions, hoist length, the hook
    and beam positions in the crane frame."""
    ports = [Port(a, "rad") for a in ANGLES] + [Port(f"{a}_dot", "rad/s") for a in ANGLES]
    ports += [Port(f"tension_meas_{j}", "N") for j in range(1, 5)]
    ports += [Port("hoist_length", "m")]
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
