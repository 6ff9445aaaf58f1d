"""Closed loop: a small pendulum written here, driven by the controller FMU, loses energy.

The plant is a point mass on a rigid rope of the rig's length hanging from the jib head D,
with the four taglines pulling along their real directions at the tensions the FMU commands
(held for each 10 ms control period, as a sampled controller would). Its mechanical energy
includes the potential of the pretensions, sum F_s,j |A_j - P|, whose force is conservative;
what the law adds beyond the pretensions must take energy out, never put it in.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from tests.fmus import controller_reference as ref

P = ref.RIG_DEFAULTS
MASS, L, G = 16.0, 1.2, 9.81  # rig: 6 kg ASPD + 10 kg beam lumped at the hook
H_CTRL, N_SUB = 0.01, 5  # control period and RK4 substeps per period
D, ANCHORS = ref.anchors(P)
FS = np.array(P["F_s"])


def hook(th: float, ps: float) -> np.ndarray:
    return D + L * np.array(
        [math.cos(ps) * math.sin(th), -math.sin(ps), -math.cos(ps) * math.cos(th)]
    )


def accelerations(x: np.ndarray, tensions: np.ndarray) -> np.ndarray:
    th, ps, thd, psd = x
    r = ANCHORS - hook(th, ps)
    u = r / np.linalg.norm(r, axis=1)[:, None]
    force = tensions @ u + np.array([0.0, 0.0, -MASS * G])
    e_th = np.array([math.cos(th), 0.0, math.sin(th)])
    e_ps = np.array([-math.sin(ps) * math.sin(th), -math.cos(ps), math.sin(ps) * math.cos(th)])
    thdd = force @ e_th / (MASS * L * math.cos(ps)) + 2.0 * math.tan(ps) * thd * psd
    psdd = force @ e_ps / (MASS * L) - math.sin(ps) * math.cos(ps) * thd**2
    return np.array([thd, psd, thdd, psdd])


def energy(x: np.ndarray) -> float:
    th, ps, thd, psd = x
    p = hook(th, ps)
    kinetic = 0.5 * MASS * L**2 * (math.cos(ps) ** 2 * thd**2 + psd**2)
    return kinetic + MASS * G * p[2] + float(FS @ np.linalg.norm(ANCHORS - p, axis=1))


def simulate(
    fmu, seconds: float, x0: tuple[float, float, float, float]
) -> tuple[np.ndarray, np.ndarray]:
    x = np.array(x0, dtype=float)
    h = H_CTRL / N_SUB
    energies, states = [energy(x)], [x.copy()]
    cmd = [f"tension_cmd_{j}" for j in range(1, 5)]
    for k in range(round(seconds / H_CTRL)):
        fmu.set(theta1=x[0], psi1=x[1], theta1_dot=x[2], psi1_dot=x[3], hoist_length=L)
        tensions = np.array(fmu.get(*cmd))
        assert fmu.get("fault") == [0]
        fmu.set(**{f"tension_meas_{j + 1}": tensions[j] for j in range(4)})
        fmu.slave.doStep(k * H_CTRL, H_CTRL)
        for _ in range(N_SUB):
            k1 = accelerations(x, tensions)
            k2 = accelerations(x + 0.5 * h * k1, tensions)
            k3 = accelerations(x + 0.5 * h * k2, tensions)
            k4 = accelerations(x + h * k3, tensions)
            x = x + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        energies.append(energy(x))
        states.append(x.copy())
    return np.array(energies), np.array(states)


def swing(states: np.ndarray, window: slice) -> float:
    """Half peak-to-peak of theta1 and psi1 over a window, summed."""
    seg = states[window]
    return float(np.ptp(seg[:, 0]) / 2 + np.ptp(seg[:, 1]) / 2)


X0 = (math.radians(6.0), math.radians(4.0), 0.0, 0.0)


@pytest.fixture
def controller(controller_fmu, open_fmu):
    def make(**params: float):
        return open_fmu(controller_fmu).initialize(params)

    return make


def test_without_law_energy_is_conserved(controller):
    """Mode 0 (pretensions only) is conservative: checks the test's own integrator."""
    e, _ = simulate(controller(mode=0), 10.0, X0)
    assert np.max(np.abs(e - e[0])) < 1e-6 * abs(e[0])


@pytest.mark.parametrize("B", [5.0, 20.0, 60.0])
def test_damping_law_never_pumps_energy_in(controller, B):
    e, states = simulate(controller(mode=1, K=0.0, B=B), 20.0, X0)
    removed = e[0] - e[-1]
    assert removed > 0.0
    # Monotone up to the sample-and-hold effect at the instants the rate changes sign.
    assert np.max(np.diff(e)) < 1e-3 * removed
    assert swing(states, slice(-200, None)) < 0.5 * swing(states, slice(0, 200))


def test_stiffness_and_damping_reduce_the_swing(controller):
    e, states = simulate(controller(mode=1, K=20.0, B=20.0), 20.0, X0)
    assert swing(states, slice(-200, None)) < 0.5 * swing(states, slice(0, 200))
    assert e[-1] < e[0]


def test_nftsmc_reduces_the_swing(controller):
    _, states = simulate(controller(mode=2, m1=MASS, m2=0.0), 20.0, X0)
    assert swing(states, slice(-200, None)) < 0.5 * swing(states, slice(0, 200))


class PrintedEq51:
    """Eq. 51 exactly as printed (active tagline = pretension - K angle - B rate), in Python.

    Not our controller: it shows that this test tells a pumping law from a damping one, and
    measures the paper deviation that fmus/controller/model.c documents.
    """

    class _Slave:
        def doStep(self, t: float, h: float) -> None:
            pass

    def __init__(self, B: float) -> None:
        self.p = {**P, "K": 0.0, "B": -B}  # the printed sign is ours with the gains negated
        self.x: dict[str, float] = {}
        self.slave = self._Slave()

    def set(self, **values: float) -> None:
        self.x.update(values)

    def get(self, *names: str) -> list[float]:
        if names == ("fault",):
            return [0]
        return ref.tension_law(self.p, self.x)


def test_printed_eq51_sign_pumps_energy_in():
    e, states = simulate(PrintedEq51(B=20.0), 6.0, X0)
    assert e[-1] > e[0]
    assert swing(states, slice(-200, None)) > swing(states, slice(0, 200))
