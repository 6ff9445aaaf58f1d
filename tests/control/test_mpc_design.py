"""The MPC design (orchestrator/control/mpc_*.py): the condensed QP against a plain rollout, the
prediction model's ship oscillators and integrals, the deployed design, and the CLI's refusals."""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

import numpy as np
import pytest

from orchestrator.control.mpc_design import matrices
from orchestrator.control.mpc_model import IMU_Y, OFFSET_Y, prediction_model
from orchestrator.control.mpc_qp import Weights, block_lengths, condense, cost
from tests.conftest import run_mtaps

REPO = Path(__file__).resolve().parents[2]
RIG = REPO / "scenarios" / "rig" / "condition_1_sbp_positioning.toml"
DEFAULTS = REPO / "fmus" / "mpc" / "defaults.toml"


def _small_problem(seed: int):
    rng = np.random.default_rng(seed)
    nx = 3
    a = rng.normal(size=(nx, nx)) * 0.4
    b = rng.normal(size=(nx, 4))
    cz = rng.normal(size=(2, nx))
    q = np.diag(rng.uniform(0.5, 2.0, 2))
    r = np.diag(rng.uniform(0.1, 1.0, 4))
    s = np.diag(rng.uniform(0.1, 1.0, 4))
    m = rng.normal(size=(nx, nx))
    return a, b, Weights(cz, q, r, s, m @ m.T), rng


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_condensed_qp_is_the_rollout_cost(seed: int) -> None:
    """J(U) - J(0) by stepping the model (mpc_qp.cost) equals 1/2 U'HU + (F x0 + G p)'U."""
    a, b, w, rng = _small_problem(seed)
    lengths = (1, 2, 3)
    qp = condense(a, b, w, lengths)
    assert np.allclose(qp.H, qp.H.T)
    for _ in range(5):
        x0, p = rng.normal(size=3), rng.normal(size=4)
        u = rng.normal(size=12)
        got = cost(a, b, w, lengths, x0, u, p) - cost(a, b, w, lengths, x0, np.zeros(12), p)
        want = 0.5 * u @ qp.H @ u + (qp.F @ x0 + qp.G @ p) @ u
        assert got == pytest.approx(want, rel=1e-10, abs=1e-10)


def test_block_lengths() -> None:
    assert block_lengths(10, 4) == (1, 3, 3, 3)
    assert block_lengths(11, 4) == (1, 3, 3, 4)
    lengths = block_lengths(330, 16)
    assert sum(lengths) == 330 and lengths[0] == 1 and len(lengths) == 16
    with pytest.raises(ValueError):
        block_lengths(3, 4)
    with pytest.raises(ValueError):
        block_lengths(10, 1)


@pytest.fixture(scope="module")
def rig_model():
    from exudyn_model.configs import CONFIGS
    from exudyn_model.linear import linearize

    plant = linearize(CONFIGS["rig"]("aspd", "sbp"), [30.0, 25.0, 25.0, 30.0], [15.0] * 4)
    return prediction_model(plant, (2 * math.pi / 6.0, 2 * math.pi / 10.0), 0.01)


def test_the_oscillators_predict_a_regular_sea_exactly(rig_model) -> None:
    """From the IMU's roll, pitch and rates now, the model's IMU rows give them 5 s later."""
    m = rig_model
    x = np.zeros(m.nx)
    amp, w, ph = (0.07, 0.05), m.omegas, (0.3, -1.1)
    for axis in range(2):
        x[m.i_ship + 2 * axis] = amp[axis] * math.sin(ph[axis])
        x[m.i_ship + 2 * axis + 1] = amp[axis] * w[axis] * math.cos(ph[axis])
    steps = 500
    xk = np.linalg.matrix_power(m.A, steps) @ x
    t = steps * m.h
    y = m.C @ xk
    for axis in range(2):
        angle = amp[axis] * math.sin(w[axis] * t + ph[axis])
        rate = amp[axis] * w[axis] * math.cos(w[axis] * t + ph[axis])
        assert y[IMU_Y[axis]] == pytest.approx(angle, abs=1e-12)
        assert y[IMU_Y[2 + axis]] == pytest.approx(rate, abs=1e-12)


def test_the_integrals_accumulate_the_measured_offsets(rig_model) -> None:
    m = rig_model
    x = np.zeros(m.nx)
    x[m.i_offset] = 0.01  # a measured theta1 offset of 0.01 rad, nothing else
    x1 = m.A @ x
    assert x1[m.i_int] == pytest.approx(m.h * 0.01, rel=1e-12)
    assert x1[m.i_int + 1] == 0.0
    assert (m.C @ x)[OFFSET_Y[0]] == pytest.approx(0.01)


def _same_design(a: dict, b: dict) -> None:
    """Same scalars; matrices to 1e-3 of each one's largest entry (the positioner design's
    rule, tests/integration/test_controller_design.py: the linearisation and the Riccati
    solutions move at 1e-4 with the library builds)."""
    scalars = [k for k in a if "[" not in k or k.startswith(("u0[", "y0[", "block_len["))]
    assert sorted(scalars) == sorted(
        k for k in b if "[" not in k or k.startswith(("u0[", "y0[", "block_len["))
    )
    for k in scalars:
        assert a[k] == pytest.approx(b[k], rel=1e-4, abs=1e-6), k
    ma, mb = matrices(a), matrices(b)
    for name in ("Ae", "Be", "H", "F", "G"):
        scale = max(1e-12, float(np.abs(mb[name]).max()))
        assert np.allclose(ma[name], mb[name], rtol=0, atol=1e-3 * scale), name


def test_design_reproduces_the_deployed_defaults(tmp_path: Path, fmu_dir: Path) -> None:
    res = run_mtaps(
        "design-controller", RIG, "--mpc", "--no-simulate", "--out", tmp_path, "--fmus", fmu_dir
    )
    assert res.returncode == 0, res.stderr
    new = tomllib.loads((tmp_path / "controller_params.toml").read_text())
    _same_design(new, tomllib.loads(DEFAULTS.read_text()))
    h = matrices(new)["H"]
    assert np.all(np.linalg.eigvalsh(h) > 0)
    for j in range(1, 5):
        fs, dl, u0 = new[f"F_s_{j}"], new[f"delta_{j}"], new[f"u0[{j}]"]
        assert fs - dl - 1e-9 <= u0 <= fs + dl + 1e-9
    assert new["du_max"] == pytest.approx(500.0 * 0.05)  # the rig winch: rate x time constant


@pytest.mark.parametrize(
    ("item", "needle"),
    [
        ("blocks=40", "blocks = 40"),
        ("blocks=2.5", "whole number"),
        ("rho=-1", "rho"),
        ("horizon_periods=nan", "horizon_periods"),
        ("no_such_rule=1", "expected NAME=VALUE"),
        ("target_damping=0.3", "expected NAME=VALUE"),  # a positioner rule, not an MPC one
    ],
)
def test_bad_settings_are_exit_2_with_one_line(
    item: str, needle: str, tmp_path: Path, fmu_dir: Path
) -> None:
    res = run_mtaps(
        "design-controller", RIG, "--mpc", "--set", item, "--out", tmp_path / "out",
        "--fmus", fmu_dir, "--no-simulate",
    )  # fmt: skip
    assert res.returncode == 2, res.stderr
    lines = [x for x in res.stderr.splitlines() if x.strip()]
    assert len(lines) == 1 and needle in lines[0] and "Traceback" not in res.stderr, res.stderr
    assert not (tmp_path / "out").exists()
