"""The periodic-bound LP (orchestrator/control/periodic_lp.py) on a plant whose optimum is known by
hand, in both of its forms: the state-space one (periodic_sparse.py, what `mtaps bound` runs on
the real plant) and the dense cutting planes.

The plant: two decoupled pendulums (theta1 driven by taglines 1 - 4 and the roll, psi1 by
taglines 2 - 3 and the pitch), each theta'' = -wn^2 (theta - beta (T_a - T_b) - kappa roll),
behind first-order winch lags; built as a LinearPlant-shaped set of matrices (exudyn_model/
linear.py's interface) so the LP sees exactly what the real plant gives it.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from orchestrator.control.bound import (
    BoundError,
    LPPlant,
    LPSettings,
    common_period,
    ship_harmonics,
    solve_periodic,
)
from orchestrator.control.periodic_sparse import StateSpace

WN, ZETA, TAU, BETA, KAPPA = 3.0, 0.02, 0.05, 0.01, 1.0
F_S = np.array([30.0, 25.0, 25.0, 30.0])
SHIP = {
    "roll_amplitude": math.radians(4.0),
    "roll_period": 6.0,
    "pitch_amplitude": math.radians(3.0),
    "pitch_period": 10.0,
}
FAST = LPSettings(control_dt=0.4, grid_dt=0.1)
FORMS = ("auto", "dense")  # auto: the state-space form on this plant


def _plant() -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    n = 8  # theta, theta', psi, psi', T1..T4
    A, B, E, C = np.zeros((n, n)), np.zeros((n, 4)), np.zeros((n, 6)), np.zeros((12, n))
    for i, (ta, tb, dj) in enumerate(((0, 3, 0), (1, 2, 1))):
        A[2 * i, 2 * i + 1] = 1.0
        A[2 * i + 1, 2 * i] = -(WN**2)
        A[2 * i + 1, 2 * i + 1] = -2 * ZETA * WN
        A[2 * i + 1, 4 + ta] = WN**2 * BETA
        A[2 * i + 1, 4 + tb] = -(WN**2) * BETA
        E[2 * i + 1, dj] = WN**2 * KAPPA
    for j in range(4):
        A[4 + j, 4 + j] = -1.0 / TAU
        B[4 + j, j] = 1.0 / TAU
        C[8 + j, 4 + j] = 1.0
    C[0, 0] = C[2, 0] = C[1, 2] = C[3, 2] = 1.0
    C[4, 1] = C[6, 1] = C[5, 3] = C[7, 3] = 1.0
    return A, B, E, C


def _response(omega: float) -> tuple[np.ndarray, np.ndarray]:
    A, B, E, C = _plant()
    g = C @ np.linalg.solve(1j * omega * np.eye(A.shape[0]) - A, np.column_stack([B, E]))
    return g[:, :4], g[:, 4:]


def _lp_plant(y0: np.ndarray, delta: float, rate: float | None) -> LPPlant:
    return LPPlant(
        _response, y0, F_S, F_S, [delta] * 4, rate_limit=rate, state_space=StateSpace(*_plant())
    )


def _solve(
    delta: float, settings: LPSettings = FAST, rate: float | None = 500.0, form: str = "auto"
):
    ship = ship_harmonics(SHIP)
    y0 = np.concatenate([np.zeros(8), F_S])
    opt = solve_periodic(
        _lp_plant(y0, delta, rate),
        ship,
        ["theta1", "psi1"],
        {"theta1": 1.0, "psi1": 1.0},
        settings=dataclasses.replace(settings, form=form),
    )
    assert opt.form == ("state-space" if form == "auto" else "dense")
    return opt


def _amp(x: np.ndarray) -> float:
    return 0.5 * float(np.ptp(x))


@pytest.mark.parametrize(
    ("periods", "expected"),
    [((13.0, 6.0), 78.0), ((14.0, 6.0), 42.0), ((6.0, 10.0), 30.0), ((8.0, 12.0), 24.0)],
)
def test_common_period_of_the_papers_seas(periods: tuple[float, float], expected: float) -> None:
    assert common_period(periods) == pytest.approx(expected)


def test_incommensurate_and_calm_seas_are_refused() -> None:
    with pytest.raises(BoundError, match="incommensurate"):
        common_period([6.0, 6.0 * math.sqrt(2.0)])
    with pytest.raises(BoundError, match="calm"):
        ship_harmonics({**SHIP, "roll_amplitude": 0.0, "pitch_amplitude": 0.0})


@pytest.mark.parametrize("form", FORMS)
def test_zero_band_is_the_pretension_response(form: str) -> None:
    opt = _solve(0.0, form=form)
    for a in ("theta1", "psi1"):
        assert _amp(opt.angles[a]) == pytest.approx(_amp(opt.pretension_angles[a]), rel=1e-9)
    # the pretension-only response is the plant's forced response: amplitude kappa A / (1 -
    # (w / wn)^2) at the roll frequency, for theta1 on its own
    w = 2 * math.pi / SHIP["roll_period"]
    expected = KAPPA * SHIP["roll_amplitude"] / math.hypot(1 - (w / WN) ** 2, 2 * ZETA * w / WN)
    assert _amp(opt.pretension_angles["theta1"]) == pytest.approx(expected, rel=2e-3)


@pytest.mark.parametrize("form", FORMS)
def test_a_wide_band_cancels_the_swing(form: str) -> None:
    """When the band holds the force that cancels the ship's forcing (kappa A / beta = 7 N
    between the pair, with the lag's phase), the optimum cancels the swing."""
    opt = _solve(20.0, form=form)
    assert opt.status == "optimal"
    for a in ("theta1", "psi1"):
        assert _amp(opt.angles[a]) < 1e-3 * _amp(opt.pretension_angles[a])


@pytest.mark.parametrize("form", FORMS)
def test_narrow_band_matches_the_square_wave_estimate(form: str) -> None:
    """With a narrow band the best the pair can do against a sine is about a full-band square
    wave in phase opposition: its fundamental, 4/pi * 2 beta delta, off the forced amplitude.
    That square wave is feasible, so the LP must reach at least its effect (it reaches more:
    it also flattens the peaks and uses the pendulum's resonance near the 3rd harmonic)."""
    delta = 0.5
    opt = _solve(delta, form=form)
    w = 2 * math.pi / SHIP["roll_period"]
    gain = 1.0 / (1 - (w / WN) ** 2)
    unc = _amp(opt.pretension_angles["theta1"])
    square = 4 / math.pi * 2 * BETA * delta * gain
    reached = unc - _amp(opt.angles["theta1"])
    assert reached >= 0.97 * square
    assert reached < unc


@pytest.mark.parametrize("form", FORMS)
def test_bound_grows_with_the_band_and_keeps_every_limit(form: str) -> None:
    zero_band_objective = _solve(0.0, form=form).objective
    previous = -1.0
    for delta in (0.25, 1.0, 2.0):
        opt = _solve(delta, form=form)
        assert opt.status == "optimal"
        assert opt.objective <= 1.0
        reduction = 1 - opt.objective / zero_band_objective
        assert reduction > previous
        previous = reduction
        assert np.all(np.abs(opt.command - F_S[:, None]) <= delta + 1e-9)
        assert opt.check["band_violation_N"] < 0.01 * delta
        # the grid's extremes vs a 4x finer grid's: in points of reduction (the reference is 1
        # rad here) and relative; measured 0.02 points and 1.8 % at delta = 2 N on this 0.1 s
        # grid (the state-space form; the dense form's cutting planes leave up to tol of slack)
        assert opt.check["reduction_error"] < 1e-3
        assert opt.check["amplitude_rel_error"] < 0.03
        assert opt.check["rate_max_N_s"] <= 500.0 * 1.01


@pytest.mark.parametrize("form", FORMS)
def test_rate_limit_binds_when_tight(form: str) -> None:
    """The premise first: the free optimum's winch rate (measured 10.2 N/s) is well above
    5 N/s, so a 5 N/s limit must bind; then the limited optimum rides it (measured 4.92 N/s
    on the 4x finer grid) and pays for it (objective 0.0197932 vs 0.0197928 in the state-space
    form, which adds the rate rows and solves again; 0.019720 vs 0.019716 in the dense form)."""
    free = _solve(2.0, rate=None, form=form)
    tight = _solve(2.0, rate=5.0, form=form)
    assert free.check["rate_max_N_s"] > 1.5 * 5.0
    assert 0.9 * 5.0 <= tight.check["rate_max_N_s"] <= 5.0 * 1.05
    assert tight.objective > free.objective + 1e-7
    if form == "auto":
        assert (free.rounds, tight.rounds) == (1, 2)  # the rate rows only where they bind


# ---- the positioning requirement (max_offset_deg) ------------------------------------------------
#: operating point off vertical, as the pretensions' pull leaves the rig's hook: theta1 +1.72
#: deg, psi1 -1.15 deg; the DC gain of a constant tension difference T_a - T_b is beta rad/N, so
#: centring theta1 needs T1 - T4 = -3 N on average and psi1 T2 - T3 = +2 N
Y0_OFF = np.concatenate([[0.03, -0.02], np.zeros(6), F_S])


def _solve_offset(delta: float, max_offset_deg: float | None, form: str = "auto"):
    settings = LPSettings(control_dt=0.4, grid_dt=0.1, max_offset_deg=max_offset_deg, form=form)
    return solve_periodic(
        _lp_plant(Y0_OFF, delta, 500.0),
        ship_harmonics(SHIP),
        ["theta1", "psi1"],
        {"theta1": 1.0, "psi1": 1.0},
        settings=settings,
    )


@pytest.mark.parametrize("form", FORMS)
def test_a_loose_offset_limit_changes_nothing(form: str) -> None:
    free = _solve_offset(2.0, None, form=form)
    loose = _solve_offset(2.0, 100.0, form=form)
    assert math.degrees(abs(np.mean(free.angles["theta1"]))) > 1.0  # the offset is really there
    assert loose.status == "optimal"
    assert loose.objective == pytest.approx(free.objective, rel=1e-6, abs=1e-9)


@pytest.mark.parametrize("form", FORMS)
def test_zero_offset_centres_the_means_at_a_cost(form: str) -> None:
    free = _solve_offset(2.0, None, form=form)
    centred = _solve_offset(2.0, 0.0, form=form)
    assert centred.status == "optimal"
    for a in ("theta1", "psi1"):
        assert abs(math.degrees(np.mean(centred.angles[a]))) < 1e-6
    # holding the mean uses band the swing would otherwise have: the bound is no better (the
    # LP minimises the ratio, so a larger objective is a smaller reduction)
    assert centred.objective >= free.objective - 1e-9
    # the average command difference is the one the DC gain asks for
    assert np.mean(centred.command[0] - centred.command[3]) == pytest.approx(-3.0, abs=1e-3)
    assert np.mean(centred.command[1] - centred.command[2]) == pytest.approx(2.0, abs=1e-3)


@pytest.mark.parametrize("form", FORMS)
def test_an_unreachable_offset_is_a_clear_error(form: str) -> None:
    # delta = 1 N gives T1 - T4 >= -2 N: theta1's mean cannot go below 0.03 - 0.02 rad
    with pytest.raises(BoundError, match=r"max_offset_deg=0\.1: infeasible.*theta1 \+0\.573"):
        _solve_offset(1.0, 0.1, form=form)
    with pytest.raises(BoundError, match="must be finite and >= 0"):
        _solve_offset(1.0, -1.0, form=form)


def test_the_two_forms_agree() -> None:
    """The state-space form's rows are exact where the dense form drops the harmonics above
    the grid's Nyquist frequency: on the same grid their optima agree far inside 0.1 point (the
    bound's stated accuracy), with and without a binding rate limit and an offset limit."""
    for kwargs in ({"delta": 0.5}, {"delta": 2.0}, {"delta": 2.0, "rate": 5.0}):
        new, old = _solve(**kwargs), _solve(**kwargs, form="dense")
        assert new.objective == pytest.approx(old.objective, abs=1e-4)
        assert new.check["rate_max_N_s"] <= (kwargs.get("rate") or 500.0) * 1.05
    new, old = _solve_offset(2.0, 0.0), _solve_offset(2.0, 0.0, form="dense")
    assert new.objective == pytest.approx(old.objective, abs=1e-4)
