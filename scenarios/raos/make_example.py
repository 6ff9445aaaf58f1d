"""Write example_crane_vessel.csv: ShipMotion's parametric default RAO tabulated.

The default RAO (fmus/ship_motion/model.c, parametric_rao; its constants are ShipMotion's
start values in fmus/ship_motion/variables.toml, named in the file's header) is the
Froude-Krylov quasi-static response of a box-shaped waterplane -- heave follows the wave
elevation averaged over the waterplane, pitch and roll its mean slopes along x1 and y1 --
through a 1-DOF oscillator per DOF. This script evaluates the same formulas, in Python, at
12 headings (every 30 deg) and 64 frequencies (dense around the lightly damped roll
resonance), and writes them in the raos.csv format of orchestrator/scenario/raos.py.
tests/integration/test_irregular_run.py checks that ShipMotion driven by this table moves as
it does with its default RAO.

Run from the repository root after changing the default RAO:
`python scenarios/raos/make_example.py` (deterministic: the same sources give the same file).
"""

from __future__ import annotations

import cmath
import math
from pathlib import Path

HERE = Path(__file__).resolve().parent
REPO = HERE.parents[1]
G = 9.80665  # as model.c
HEADINGS_DEG = tuple(range(0, 360, 30))


def frequencies() -> list[float]:
    """64 frequencies 0.15-2.94 rad/s (wave periods 42-2.1 s; a sea of Tp >= 6.41 s is
    covered, orchestrator.scenario.checks.RAO_BAND): 0.05 rad/s steps to 0.35, 0.01 around
    the roll resonance (0.40-0.58 rad/s; its half-power width is 2 x 0.05 x 0.48 rad/s), 0.06
    above (the waterplane's sin(u)/u factors oscillate in w there). 64 is ShipMotion's limit;
    coarser steps to reach shorter seas cost more accuracy than they gain (measured: 0.015
    and 0.07 rad/s steps to 3.75 rad/s double the heave error in bow-quartering seas)."""
    out = [round(0.15 + 0.05 * i, 4) for i in range(5)]  # 0.15 .. 0.35
    out += [round(0.40 + 0.01 * i, 4) for i in range(19)]  # 0.40 .. 0.58
    out += [round(0.60 + 0.06 * i, 4) for i in range(40)]  # 0.60 .. 2.94
    return out


def _oscillator(w: float, period: float, zeta: float) -> complex:
    r = w * period / (2.0 * math.pi)
    return 1.0 / complex(1.0 - r * r, 2.0 * zeta * r)


def _mean(u: float) -> float:
    return 1.0 - u * u / 6.0 if abs(u) < 1e-4 else math.sin(u) / u


def _slope(u: float) -> float:
    return 1.0 - u * u / 10.0 if abs(u) < 1e-2 else 3.0 * (math.sin(u) - u * math.cos(u)) / u**3


def default_rao(w: float, heading: float, p: dict[str, float]) -> tuple[complex, complex, complex]:
    """(roll rad/m, pitch rad/m, heave m/m) transfer functions of ShipMotion's default RAO at
    wave frequency `w` (rad/s) and heading (rad, DNV: pi head seas), as model.c computes them."""
    k = w * w / G
    cb, sb = math.cos(heading), math.sin(heading)
    ul, ub = 0.5 * k * p["rao_length"] * cb, 0.5 * k * p["rao_beam"] * sb
    roll = complex(0.0, -k * sb * _mean(ul) * _slope(ub))
    pitch = complex(0.0, k * cb * _slope(ul) * _mean(ub))
    heave = complex(_mean(ul) * _mean(ub), 0.0)
    return (
        roll * _oscillator(w, p["rao_roll_period"], p["rao_roll_damping"]),
        pitch * _oscillator(w, p["rao_pitch_period"], p["rao_pitch_damping"]),
        heave * _oscillator(w, p["rao_heave_period"], p["rao_heave_damping"]),
    )


def defaults() -> dict[str, float]:
    """ShipMotion's default-RAO constants: its start values."""
    from fmus.spec import load_spec

    spec = load_spec(REPO / "fmus" / "ship_motion" / "variables.toml")
    return {v.name: float(v.start) for v in spec.variables if v.name.startswith("rao_")}


HEADER = """\
# Example raos.csv (orchestrator/scenario/raos.py describes the format): ShipMotion's parametric
# default RAO tabulated by scenarios/raos/make_example.py.
# A {rao_length:g} m x {rao_beam:g} m crane vessel: roll natural period {rao_roll_period:g} s at \
{rao_roll_damping:g} of critical damping,
# pitch {rao_pitch_period:g} s at {rao_pitch_damping:g}, heave {rao_heave_period:g} s at \
{rao_heave_damping:g} (Froude-Krylov quasi-static response of
# the waterplane through a 1-DOF oscillator per DOF; fmus/ship_motion/model.c).
# Not a hydrodynamic analysis of a real hull: replace it with your vessel's RAOs from WAMIT,
# ShipX, OrcaFlex or model tests.
# Headings: DNV convention, the direction the waves travel from the bow towards port
# (180 = head seas, 90 = beam seas from starboard, 0 = following seas).
# amplitude_deg_per_m: roll and pitch in deg per m of wave amplitude, heave in m/m.
# phase_deg: the motion's lead on the wave elevation at the ship's origin.
frequency_rad_s,dof,heading_deg,amplitude_deg_per_m,phase_deg
"""


def table_text() -> str:
    p = defaults()
    lines = [HEADER.format(**p)]
    for h in HEADINGS_DEG:
        for w in frequencies():
            rao = default_rao(w, math.radians(h), p)
            for dof, z in zip(("roll", "pitch", "heave"), rao, strict=True):
                amp = abs(z) if dof == "heave" else math.degrees(abs(z))
                phase = math.degrees(cmath.phase(z)) if abs(z) > 0 else 0.0
                lines.append(f"{w:.4f},{dof},{h},{amp:.6g},{phase:.4f}\n")
    return "".join(lines)


def main() -> None:
    out = HERE / "example_crane_vessel.csv"
    out.write_text(table_text())
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
