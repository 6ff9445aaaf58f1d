"""The reduced linear plant (exudyn_model/linear.py) against the Exudyn plant it stands for.

ExudynCrane is stepped directly (10 ms, 120 s) with the ShipMotion FMU's regular motion in
closed form and constant tagline commands. Checked, per angle:
- with the taglines detached: the half peak-to-peak over the last 60 s, linear time response
  (scipy lsim, same initial state) against Exudyn, within 3 %;
- with the taglines at their pretensions: the forced harmonics at the roll and the pitch
  frequency (least-squares fit over 20-120 s, the free oscillations at the linear model's own
  frequencies fitted alongside: the plant starts vertical, away from its pretension
  equilibrium, and is undamped, so it swings about that equilibrium for the whole run) against
  |frequency_response| within 3 % of the larger of the two harmonics, and the mean offset
  (the pretension equilibrium) within 0.1 deg;
- free oscillation, calm sea, taglines at pretension: the dominant frequency of theta1 against
  the nearest linear natural frequency within 1 %.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.signal import StateSpace, lsim

from exudyn_model.component import ExudynCrane
from exudyn_model.configs import full_scale, rig
from exudyn_model.linear import frequency_response, linearize, ship_inputs, ship_phasor
from exudyn_model.params import CraneParams
from orchestrator.system import SHIP_PRESETS

H, STOP = 0.01, 120.0
D_PORTS = ("roll", "pitch", "roll_dot", "pitch_dot", "roll_ddot", "pitch_ddot")
ANGLES = ("theta1", "psi1", "theta2", "psi2")
RIG_FS = [30.0, 25.0, 25.0, 30.0]
FS_SCALE = (3000.0 + 5000.0) * 9.8 / (16.0 * 9.81)  # run.default_controller_params' ratio


def run_exudyn(
    p: CraneParams, ship: dict[str, float], tensions: list[float]
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """t, d (ship inputs), crane-frame angles of ExudynCrane with constant tension commands."""
    crane = ExudynCrane(p)
    t = np.arange(0.0, STOP + H / 2, H)
    d = ship_inputs(t, ship)
    attached = any(tensions)
    cmd = {f"tension_cmd_{j}": tensions[j - 1] for j in range(1, 5)}
    crane.set_inputs({n: d[0, i] for i, n in enumerate(D_PORTS)} | cmd)
    crane.setup(
        0.0, {"taglines": int(attached)} | {f"tension_0_{j}": v for j, v in enumerate(tensions, 1)}
    )
    out = [[crane.get_outputs()[a] for a in ANGLES]]
    for k in range(t.size - 1):
        crane.set_inputs({n: d[k, i] for i, n in enumerate(D_PORTS)})
        crane.do_step(t[k], H)
        o = crane.get_outputs()
        out.append([o[a] for a in ANGLES])
    crane.terminate()
    return t, d, np.array(out)


def half_pp(y: np.ndarray, t: np.ndarray) -> np.ndarray:
    w = t >= t[-1] - 60.0 - 1e-9
    return 0.5 * (y[w].max(axis=0) - y[w].min(axis=0))


def natural_frequencies(plant) -> list[float]:
    """Distinct undamped natural frequencies (Hz) of the linear plant, > 1 mHz."""
    out: list[float] = []
    for f in sorted(np.abs(np.linalg.eigvals(plant.A).imag) / (2 * math.pi)):
        if f > 1e-3 and all(abs(f - g) > 0.01 for g in out):
            out.append(float(f))
    return out


def harmonics(t: np.ndarray, y: np.ndarray, freqs: list[float], nuisance: list[float]):
    """Least-squares amplitudes of y at `freqs` (Hz), with a constant and `nuisance` fitted too."""
    cols = [np.ones_like(t)]
    for f in [*freqs, *nuisance]:
        cols += [np.sin(2 * math.pi * f * t), np.cos(2 * math.pi * f * t)]
    c = np.linalg.lstsq(np.column_stack(cols), y, rcond=None)[0]
    return [math.hypot(c[1 + 2 * i], c[2 + 2 * i]) for i in range(len(freqs))], c[0]


CASES = {
    "rig_aspd_sbp": (rig("aspd", "sbp"), "rig_condition_1", RIG_FS),
    "rig_hook_regular": (rig("hook", "regular"), "rig_condition_2", RIG_FS),
    "full_scale_aspd_ss4": (
        full_scale("aspd", "sbp"),
        "sea_state_4",
        [f * FS_SCALE for f in RIG_FS],
    ),
}


@pytest.mark.parametrize("case", ["rig_aspd_sbp", "full_scale_aspd_ss4"])
def test_detached_half_peak_to_peak(case: str) -> None:
    """Taglines detached: the linear time response's half p-p within 3 % of Exudyn's."""
    p, preset, _ = CASES[case]
    t, d, y_exu = run_exudyn(p, SHIP_PRESETS[preset], [0.0] * 4)
    plant = linearize(p, [0.0] * 4, [1.0] * 4)
    _, y_lin, _ = lsim(StateSpace(plant.A, plant.E, plant.C[:4], np.zeros((4, 6))), d, t)
    a_exu, a_lin = half_pp(y_exu, t), half_pp(y_lin + plant.y0[:4], t)
    print(
        case,
        "half p-p deg exudyn",
        np.degrees(a_exu).round(3),
        "linear",
        np.degrees(a_lin).round(3),
    )
    assert np.all(np.abs(a_lin - a_exu) <= 0.03 * a_exu + 1e-4)


@pytest.mark.parametrize("case", list(CASES))
def test_forced_harmonics_and_offset_at_pretension(case: str) -> None:
    """Taglines at pretension: forced roll/pitch harmonics within 3 %, offsets within 0.1 deg."""
    p, preset, fs = CASES[case]
    ship = SHIP_PRESETS[preset]
    t, _, y_exu = run_exudyn(p, ship, fs)
    plant = linearize(p, fs, [1.0] * 4)
    f_r, f_p = 1.0 / ship["roll_period"], 1.0 / ship["pitch_period"]
    lin = []
    for f, a, which in ((f_r, ship["roll_amplitude"], 0), (f_p, ship["pitch_amplitude"], 1)):
        _, g_d = frequency_response(plant, 2 * math.pi * f)
        lin.append(np.abs(g_d[:4] @ ship_phasor(2 * math.pi * f)[which]) * a)
    w = t >= 20.0
    nuisance = natural_frequencies(plant)
    for i, name in enumerate(ANGLES):
        (h_r, h_p), mean = harmonics(t[w], y_exu[w, i], [f_r, f_p], nuisance)
        scale = max(h_r, h_p, lin[0][i], lin[1][i])
        print(
            f"{case} {name}: roll {math.degrees(h_r):.3f}/{math.degrees(lin[0][i]):.3f}, "
            f"pitch {math.degrees(h_p):.3f}/{math.degrees(lin[1][i]):.3f}, mean "
            f"{math.degrees(mean):.3f}/{math.degrees(plant.y0[i]):.3f} deg (exudyn/linear)"
        )
        assert abs(h_r - lin[0][i]) <= 0.03 * scale + 1e-5, name
        assert abs(h_p - lin[1][i]) <= 0.03 * scale + 1e-5, name
        assert abs(mean - plant.y0[i]) <= math.radians(0.1), name


@pytest.mark.parametrize("case", ["rig_aspd_sbp", "rig_hook_regular"])
def test_free_oscillation_frequency_and_pretension_offset(case: str) -> None:
    """Calm sea, taglines at pretension, released vertical: theta1 oscillates about the
    pretension equilibrium (on the rig ~5-6 deg toward F) at a linear natural frequency."""
    p, _, fs = CASES[case]
    _, _, y_exu = run_exudyn(p, SHIP_PRESETS["calm"], fs)
    plant = linearize(p, fs, [1.0] * 4)
    x = y_exu[:, 0] - y_exu[:, 0].mean()
    spec = np.abs(np.fft.rfft(x * np.hanning(x.size), n=16 * x.size))
    freqs = np.fft.rfftfreq(16 * x.size, H)
    f_exu = float(freqs[np.argmax(spec)])
    f_lin = min(natural_frequencies(plant), key=lambda f: abs(f - f_exu))
    mean = float(y_exu[:, 0].mean())
    print(
        f"{case}: theta1 {f_exu:.4f} Hz (exudyn) vs {f_lin:.4f} Hz (linear); offset "
        f"{math.degrees(mean):.3f} vs {math.degrees(plant.y0[0]):.3f} deg"
    )
    assert math.degrees(plant.y0[0]) > 4.0  # the pretensions pull the hook toward F
    assert abs(f_exu - f_lin) <= 0.01 * f_lin
    assert abs(mean - plant.y0[0]) <= math.radians(0.1)
