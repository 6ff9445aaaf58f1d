"""The clairvoyant bound (orchestrator/control/clairvoyant.py, horizon*.py): its exact
discretisation, its LP on the hand-checkable plant of test_bound_lp.py (two decoupled pendulums
behind winch lags), the ship record against what `mtaps run` feeds the crane, `mtaps bound` end
to end on a short irregular sea, and the refusals (one line, exit 2)."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy.integrate import solve_ivp

from exudyn_model.linear import ship_inputs
from orchestrator.control.bound import (
    BoundError,
    LPPlant,
    apply_overrides,
    ship_harmonics,
    solve_periodic,
)
from orchestrator.control.horizon import Horizon, HorizonOptimum, HorizonPlant, HorizonSettings
from orchestrator.control.horizon_lp import solve_horizon
from orchestrator.control.horizon_maps import foh_maps, ship_response
from orchestrator.control.horizon_record import SHIP_DRIVE, ShipRecord, ship_record
from orchestrator.run import run_scenario
from orchestrator.scenario.reader import load_scenario
from tests.conftest import run_mtaps
from tests.control.test_bound_lp import F_S, FAST, SHIP, TAU, WN, _plant, _response

IRREGULAR = "scenarios/irregular/rig_jonswap_default_rao.toml"
REGULAR = "scenarios/paper/table4_condition_1_with.toml"
H = 0.01
Y0 = np.concatenate([np.zeros(8), F_S])
UNIT_REF = {"theta1": 1.0, "psi1": 1.0}


# ---- exact discretisation ---------------------------------------------------------------------


def _ode(A: np.ndarray, B: np.ndarray, u, t_end: float, x0: np.ndarray) -> np.ndarray:
    sol = solve_ivp(lambda t, x: A @ x + B @ u(t), (0, t_end), x0, rtol=1e-11, atol=1e-13)
    return sol.y[:, -1]


def test_foh_maps_integrate_an_interpolated_command_exactly() -> None:
    A, B, _, _ = _plant()
    rng = np.random.default_rng(1)
    x0, u0, u1 = rng.normal(size=8), rng.normal(size=4), rng.normal(size=4)
    dt = 0.4
    for s in (0.1, 0.25, 0.4):
        phi, g0, g1 = foh_maps(A, B, dt, s)
        expected = _ode(A, B, lambda t: u0 + (u1 - u0) * t / dt, s, x0)
        assert phi @ x0 + g0 @ u0 + g1 @ u1 == pytest.approx(expected, rel=1e-8, abs=1e-10)


def test_ship_response_integrates_the_cranes_extrapolation_exactly() -> None:
    """Each step the crane extrapolates roll and pitch to second order from the step's start
    values (and holds the accelerations): ship_response integrates exactly that."""
    A, _, E, _ = _plant()
    t = np.arange(4) * 0.2  # long steps, so the extrapolation differs from the sines
    drive = ship_inputs(t, SHIP)
    x0 = np.zeros(8)
    x = ship_response(A, E, drive, 0.2, x0)
    for k in range(3):
        r, p, rd, pd, rdd, pdd = drive[k]

        def d(s: float, r=r, p=p, rd=rd, pd=pd, rdd=rdd, pdd=pdd) -> np.ndarray:
            return np.array(
                [r + rd * s + rdd * s * s / 2, p + pd * s + pdd * s * s / 2, 0, 0, rdd, pdd]
            )

        expected = _ode(A, E, d, 0.2, x[k])
        assert x[k + 1] == pytest.approx(expected, rel=1e-8, abs=1e-12)


# ---- the LP on the hand-checkable plant ----------------------------------------------------


def _clairvoyant(
    delta: float,
    window: float,
    warmup: float,
    start: str,
    *,
    ship: dict | None = SHIP,
    x_start: np.ndarray | None = None,
    rate: float | None = 500.0,
    max_offset_deg: float | None = None,
    y0: np.ndarray = Y0,
) -> HorizonOptimum:
    """The clairvoyant optimum on the hand plant, commands 0.4 s apart, angles on a 0.1 s
    grid, the regular sea `ship` (None: calm) sampled at the run's step."""
    K = round((window + warmup) / H)
    t = np.arange(K + 1) * H
    drive = ship_inputs(t, ship) if ship else np.zeros((K + 1, 6))
    record = ShipRecord(t, drive, np.zeros(K + 1))
    settings = HorizonSettings(
        control_dt=0.4, grid_dt=0.1, start=start, max_offset_deg=max_offset_deg
    )
    hz = Horizon(H, 0, round(warmup / H), K, 40, 10)
    A, B, E, C = _plant()
    plant = HorizonPlant(A, B, E, C, y0, F_S, F_S, np.full(4, delta), TAU, rate)
    x0 = np.zeros(8) if x_start is None else x_start
    return solve_horizon(plant, record, hz, ["theta1", "psi1"], UNIT_REF, x0, settings)


def _window_amp(opt: HorizonOptimum, a: str) -> float:
    x = opt.angles[a][opt.window]
    return 0.5 * float(np.ptp(x))


def test_calm_sea_from_rest_leaves_no_swing() -> None:
    opt = _clairvoyant(0.5, 8.0, 0.0, "rest", ship=None)
    for a in ("theta1", "psi1"):
        assert opt.grid_amplitude[a] < 1e-9
        assert _window_amp(opt, a) < 1e-9


def test_a_start_up_swing_costs_only_without_a_warm_up() -> None:
    """Calm sea, theta1 starting on the vertical at the speed of a 2 deg swing: without a
    warm-up the window opens swinging (the bands cannot stop it at once: the premise, its half
    p-p stays above 0.1 deg); an 8 s warm-up lets the taglines stop it first (this plant's own
    damping alone would leave 2 e^(-zeta wn 8 s) = 1.2 deg)."""
    x_start = np.zeros(8)
    x_start[1] = math.radians(2.0) * WN
    cold = _clairvoyant(2.0, 8.0, 0.0, "run", ship=None, x_start=x_start)
    warm = _clairvoyant(2.0, 8.0, 8.0, "run", ship=None, x_start=x_start)
    assert math.degrees(cold.grid_amplitude["theta1"]) > 0.1
    assert math.degrees(_window_amp(warm, "theta1")) < 1e-6
    assert cold.objective > warm.objective + 1e-4


@pytest.mark.parametrize("delta", [0.5, 2.0])
def test_a_long_window_in_a_regular_sea_gives_the_periodic_bound(delta: float) -> None:
    """A regular sea, the window a whole common period (30 s), the start free or after a
    warm-up of one period: the clairvoyant optimum is the periodic one (measured: objectives
    0.049793 and 0.019793 against 0.049716 and 0.019716; the periodic LP's grid keeps fewer
    harmonics). A window shorter than a roll period needs to hold the swing down only there,
    so it is more optimistic (0.0100 for 2.4 s at delta 0.5)."""
    periodic = solve_periodic(
        LPPlant(_response, Y0, F_S, F_S, [delta] * 4, rate_limit=500.0),
        ship_harmonics(SHIP),
        ["theta1", "psi1"],
        UNIT_REF,
        settings=FAST,
    )
    for start, warmup in (("free", 0.0), ("rest", 30.0)):
        opt = _clairvoyant(delta, 30.0, warmup, start)
        assert opt.objective == pytest.approx(periodic.objective, rel=5e-3)
    short = _clairvoyant(delta, 2.4, 0.0, "free")
    assert short.objective < 0.8 * periodic.objective


def test_every_command_and_tension_stays_in_its_band() -> None:
    opt = _clairvoyant(0.5, 10.0, 2.0, "rest")
    assert np.all(np.abs(opt.command - F_S[:, None]) <= 0.5 + 1e-7)
    assert np.all(np.abs(opt.tension - F_S[:, None]) <= 0.5 + 1e-6)
    # the run's grid value of the optimum is at most a little worse than the LP's grid value
    for a in ("theta1", "psi1"):
        assert opt.grid_amplitude[a] <= _window_amp(opt, a) + 1e-9
        assert _window_amp(opt, a) <= 1.01 * opt.grid_amplitude[a]


def test_a_tight_rate_limit_goes_in_and_binds() -> None:
    """The premise: the free optimum changes a tension by more than 0.01 N per 10 ms step;
    then with 1 N/s the rate rows go in (a second solve) and every step keeps the limit."""
    free = _clairvoyant(2.0, 10.0, 2.0, "rest", rate=None)
    assert np.max(np.abs(np.diff(free.tension, axis=1))) > 0.02
    tight = _clairvoyant(2.0, 10.0, 2.0, "rest", rate=1.0)
    assert tight.sizes["rate_rows"] is True and tight.sizes["solves"] == 2
    gain = 1 - math.exp(-H / TAU)
    assert np.max(np.abs(tight.command - tight.tension)) * gain <= 1.0 * H * (1 + 1e-5)
    assert tight.objective > free.objective + 1e-6
    loose = _clairvoyant(2.0, 10.0, 2.0, "rest")
    assert loose.sizes["rate_rows"] is False and loose.sizes["solves"] == 1


def test_the_offset_requirement_holds_the_window_means() -> None:
    y0 = np.concatenate([[0.03, -0.02], np.zeros(6), F_S])  # the operating point off vertical
    free = _clairvoyant(2.0, 10.0, 6.0, "rest", y0=y0)
    assert abs(math.degrees(np.mean(free.angles["theta1"][free.window]))) > 1.0
    held = _clairvoyant(2.0, 10.0, 6.0, "rest", y0=y0, max_offset_deg=0.2)
    for a in ("theta1", "psi1"):
        assert abs(math.degrees(np.mean(held.angles[a][held.window]))) <= 0.2 + 1e-6
    assert held.objective >= free.objective - 1e-9
    with pytest.raises(BoundError, match=r"max_offset_deg=0\.1: infeasible"):
        _clairvoyant(0.5, 10.0, 6.0, "rest", y0=y0, max_offset_deg=0.1)


# ---- the ship record ------------------------------------------------------------------------


def test_the_ship_record_is_what_mtaps_run_feeds_the_crane(tmp_path: Path, fmu_dir: Path) -> None:
    """Sample for sample (timeseries.csv holds 17 digits): the same FMU, parameters, seed and
    clock; another seed is another sea."""
    sc = dataclasses.replace(load_scenario(IRREGULAR, fmu_dir), stop=3.0)
    res = run_scenario(sc, tmp_path, progress=False)
    assert res.error is None
    ts = pd.read_csv(tmp_path / "timeseries.csv")
    record = ship_record(sc)
    assert record.t == pytest.approx(ts["time"].to_numpy(), abs=1e-12)
    for i, name in enumerate(SHIP_DRIVE):
        assert np.array_equal(record.drive[:, i], ts[f"ship.{name}"].to_numpy()), name
    assert np.array_equal(record.heave, ts["ship.heave"].to_numpy())
    assert np.std(record.drive[:, 0]) > 1e-4  # the premise: the sea moves the ship
    other, _, _ = apply_overrides(sc, {"ship.seed": 7})
    assert other.ship["seed"] == 7 and other.sea["seed"] == 7
    assert not np.allclose(ship_record(other).drive[:, 0], record.drive[:, 0])


def test_gauss_seidel_feeds_the_crane_the_end_of_each_step(fmu_dir: Path) -> None:
    sc = dataclasses.replace(load_scenario(IRREGULAR, fmu_dir), stop=1.0)
    jacobi = ship_record(sc)
    seidel = ship_record(dataclasses.replace(sc, algorithm="gauss-seidel"))
    assert np.array_equal(seidel.drive[:-1], jacobi.drive[1:])


# ---- mtaps bound on an irregular sea, end to end ---------------------------------------------


def _short_irregular(tmp_path: Path, stop: float = 24.0, window: float = 16.0) -> Path:
    text = Path(IRREGULAR).read_text()
    text = text.replace("stop = 300.0", f"stop = {stop}").replace(
        "window_s = 240.0", f"window_s = {window}"
    )
    path = tmp_path / "short_irregular.toml"
    path.write_text(text)
    return path


def test_mtaps_bound_on_an_irregular_sea(tmp_path: Path, fmu_dir: Path) -> None:
    scenario = _short_irregular(tmp_path)
    res = run_mtaps(
        "bound", scenario, "--control-dt", "0.5", "--max-offset-deg", "0.5", "--out",
        tmp_path / "out", "--format", "json", "--fmus", fmu_dir, timeout=300,
    )  # fmt: skip
    assert res.returncode == 0, res.stderr
    data = json.loads((tmp_path / "out" / "bound.json").read_text())
    assert json.loads(res.stdout) == data
    assert data["kind"] == "clairvoyant" and data["reference"] == "exudyn"
    assert set(data["angles"]) == {"theta1", "psi1"}  # a regular payload: the hook's angles
    assert data["horizon"] == {
        "start": "run", "t_start_s": 0.0, "warmup_s": 8.0, "window_s": 16.0, "stop_s": 24.0,
    }  # fmt: skip
    assert data["sea"]["seed"] == data["ship"]["seed"] == 1
    for e in data["angles"].values():
        assert e["uncontrolled_exudyn_deg"] > 0 and e["uncontrolled_linear_deg"] > 0
        assert e["run_grid_reduction"] <= e["reduction"] + 1e-9 <= 1.0 + 1e-9
        assert e["rms_deg"] > 0
    for a in ("theta1", "psi1"):
        assert abs(data["angles"][a]["mean_deg"]) <= 0.5 + 1e-4
    lp = data["lp"]
    assert lp["status"] == "optimal" and lp["band_violation_N"] < 1e-3
    assert lp["tension_step_max_N"] <= lp["tension_step_limit_N"] * (1 + 1e-6)
    assert data["record"]["heave_rms_m_left_out"] > 0  # said, not hidden
    md = run_mtaps(
        "bound", scenario, "--control-dt", "0.5", "--reference", "linear", "--start", "free",
        "--warmup-s", "0", "--fmus", fmu_dir, timeout=300,
    )  # fmt: skip
    assert md.returncode == 0, md.stderr
    assert "### Clairvoyant bound: rig_jonswap_default_rao" in md.stdout
    assert "window 16 s after a 0 s warm-up from the free start" in md.stdout


# ---- refusals: one line, exit 2 ------------------------------------------------------------


@pytest.mark.parametrize(
    ("scenario", "args", "message"),
    [
        (REGULAR, ["--warmup-s", "5"], "--warmup-s: only for the clairvoyant bound"),
        (REGULAR, ["--start", "free"], "--start: only for the clairvoyant bound"),
        (REGULAR, ["--set", "ship.seed=3"], "ship.seed: only for an irregular sea"),
        (IRREGULAR, ["--set", "ship.roll_period=8"], "ship.roll_period: a regular-sea key"),
        (IRREGULAR, ["--set", "ship.seed=-1"], "ship.seed: must be an integer in [0, 2147483647]"),
        (IRREGULAR, ["--set", "ship.seed=1.5"], "must be an integer in [0, 2147483647]"),
        (IRREGULAR, ["--set", "ship.seed=2147483648"], "must be an integer in [0, 2147483647]"),
        (IRREGULAR, ["--set", "ship.seed=nan"], "ship.seed: must be finite"),
        (IRREGULAR, ["--set", "ship.hs=3"], "ship.hs: unknown ship key"),
        (IRREGULAR, ["--warmup-s", "61"], "warmup_s=61.0: must be in [0, 60] s"),
        (IRREGULAR, ["--warmup-s", "-1"], "--warmup-s must be finite and >= 0"),
        (IRREGULAR, ["--warmup-s", "inf"], "--warmup-s must be finite and >= 0"),
        (IRREGULAR, ["--control-dt", "0.015"], "whole multiple of the run's step 0.01 s"),
        (IRREGULAR, ["--control-dt", "2"], "control_dt=2 s: must be in [0.01, 1] s"),
        (IRREGULAR, ["--control-dt", "0.001"], "control_dt=0.001 s: must be in [0.01, 1] s"),
        (IRREGULAR, ["--control-dt", "nan"], "--control-dt must be finite and > 0"),
        (IRREGULAR, ["--control-dt", "0.01"], "30001 command samples per tagline"),
        (IRREGULAR, ["--max-offset-deg", "-1"], "--max-offset-deg must be finite and >= 0"),
    ],
)
def test_bad_input_is_one_line_exit_2(
    scenario: str, args: list[str], message: str, fmu_dir: Path
) -> None:
    res = run_mtaps("bound", scenario, *args, "--fmus", fmu_dir, timeout=120)
    assert res.returncode == 2, res.stdout + res.stderr
    lines = [line for line in res.stderr.splitlines() if line.strip()]
    assert len(lines) == 1, res.stderr
    assert message in lines[0]
    assert "Traceback" not in res.stderr


def test_a_preset_makes_an_irregular_scenario_regular(fmu_dir: Path) -> None:
    """ship.preset replaces the whole ship: the periodic bound then applies, the irregular
    sea's seed no longer does."""
    sc = load_scenario(IRREGULAR, fmu_dir)
    regular, _, _ = apply_overrides(sc, {"ship.preset": "rig_condition_1"})
    assert regular.sea is None and "seed" not in regular.ship
    with pytest.raises(BoundError, match="only for an irregular sea"):
        apply_overrides(sc, {"ship.preset": "rig_condition_1", "ship.seed": 2})


def test_the_record_follows_the_scenarios_wiring(fmu_dir: Path) -> None:
    """An unconnected ship input stays 0 for the crane, and so in the record; a crane ship
    input fed from anything but the ship is refused (the bound would not know its motion)."""
    from orchestrator.master import Connection

    sc = dataclasses.replace(load_scenario(IRREGULAR, fmu_dir), stop=1.0)
    no_pitch = [c for c in sc.connections if not c.target.startswith("crane.pitch")]
    record = ship_record(dataclasses.replace(sc, connections=no_pitch))
    assert np.all(record.drive[:, [1, 3, 5]] == 0.0) and np.any(record.drive[:, 0] != 0.0)
    other = [*no_pitch, Connection("controller.fx", "crane.pitch")]
    with pytest.raises(BoundError, match=r"crane\.pitch is fed from controller\.fx"):
        ship_record(dataclasses.replace(sc, connections=other))


def test_the_uncontrolled_reference_follows_the_wiring(fmu_dir: Path) -> None:
    """The cached Exudyn reference is keyed by the connections too: the same scenario with the
    ship's pitch unwired is another run (it was served the first one's figures)."""
    from orchestrator.control.bound import exudyn_uncontrolled_stats

    sc = dataclasses.replace(load_scenario(IRREGULAR, fmu_dir), stop=4.0, window_s=2.0)
    wired = exudyn_uncontrolled_stats(sc)
    no_pitch = [c for c in sc.connections if not c.target.startswith("crane.pitch")]
    unwired = exudyn_uncontrolled_stats(dataclasses.replace(sc, connections=no_pitch))
    assert unwired["theta1"]["amplitude"] != pytest.approx(wired["theta1"]["amplitude"], rel=1e-3)


def test_a_run_too_long_for_the_record_is_refused(tmp_path: Path, fmu_dir: Path) -> None:
    """A valid but long run (the reader takes up to 2e7 steps): refused in one line before any
    record is made, so in bounded time and memory."""
    scenario = _short_irregular(tmp_path, stop=20000.0, window=240.0)
    res = run_mtaps("bound", scenario, "--warmup-s", "0", "--fmus", fmu_dir, timeout=60)
    assert res.returncode == 2, res.stdout + res.stderr
    lines = [line for line in res.stderr.splitlines() if line.strip()]
    assert (
        len(lines) == 1
        and "is 2000000 steps; the clairvoyant bound takes at most 1000000" in (lines[0])
    )
