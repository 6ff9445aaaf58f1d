"""Is the NFTSMC's psi1 channel right at full scale? A defect (sign, axis or scale of its psi1
action) and physics (what the full-scale plant does with a right command) give different
answers to one experiment, so this file runs it.

At Table 3's sea state 5 the NFTSMC makes psi1 65 % worse (scenarios/known_deviations.toml),
although it acts on the hook angles directly; its sign had only been checked on the rig's point
mass (tests/fmus/test_dissipation.py, m2 = 0, commands applied at once). Here: the real chain
(ShipMotion in a calm sea, the Exudyn full-scale crane, MtapsController in NFTSMC mode), the
hook released from rest at psi1 = 3 deg, nothing else moving, for 20 s.

- With a fast winch (tension lag 5 ms instead of 0.2 s, no rate limit), the NFTSMC takes the
  psi1 swing out: half p-p over the last 5 s 0.12 deg (ASPD + beam) and 0.07 deg (a point mass
  on the hook, the controller's own model, m2 = 0) where the uncontrolled swing stays at 2.97
  and 3.00 deg. A wrong sign or axis of its psi1 action would pump or keep the swing here too,
  whatever the winch: the law's direction is right at full scale (its scale matters only
  through saturation, see below).
- With the full-scale winch (0.2 s lag, the plant's default, an assumption of ours: the paper models
  no winch), the same law pumps: psi1 grows to 5.31 deg (ASPD + beam) and 5.86 deg (point mass),
  while Eq. 51's rate feedback damps through the same winch (0.30 deg). The NFTSMC's S/N commands
  sit at F_s or F_s + delta 96 % of the time (this run; 91-99 % at sea state 5): a relay on the
  angle that arrives 0.2 s late on a swing of period 1.2 s (ASPD + beam) or 2.0 s (point mass), 46
  or 32 deg of phase, pushes with the swing. The 50 kN/s rate limit does not bind (the same
  figures without it), and a demand 100 times smaller, which saturates less, no longer pumps
  through the 0.2 s winch (1.19 and 1.87 deg from 3, exploratory). Physics of the actuator meeting
  the paper's bang-bang law, not a defect of the controller's psi1 channel.

Bites: Eq. 74's printed sign (g_ps = +cos psi1 / (m1 L1) in fmus/controller/model.c) makes the
fast-winch runs diverge (57 and 46 deg) and fails the fast-winch test.
"""

from __future__ import annotations

import copy
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from orchestrator.run import run_scenario
from orchestrator.scenario.reader import parse_scenario

REPO = Path(__file__).resolve().parents[2]
STOP_S, LAST_S = 20.0, 5.0
PSI1_0_DEG = 3.0
#: a winch that follows its command within one 10 ms step (the plant's default: 0.2 s, 50 kN/s)
FAST_WINCH = {"winch.time_constant": 0.005, "winch.rate_limit": 1.0e8}
PLANTS = {
    "aspd-sbp": {"payload": "sbp", "suspension": "aspd"},  # Table 3's: beam clamped in the ASPD
    "hook-regular": {"payload": "regular", "suspension": "hook"},  # a point mass, m2 = 0
}

_RUNS: dict[tuple, float] = {}


def _psi1_swing(plant: str, mode: str, winch: dict, fmu_dir: Path, tmp: Path) -> float:
    """Half peak-to-peak of psi1 (deg) over the last LAST_S of a calm-sea run released from
    rest at psi1 = PSI1_0_DEG; runs shared by the tests of this module."""
    key = (plant, mode, tuple(sorted(winch.items())))
    if key in _RUNS:
        return _RUNS[key]
    raw = {
        "name": "nftsmc_sign",
        "time": {"stop": STOP_S, "step": 0.01},
        "evaluation": {"window_s": LAST_S},
        "plant": {
            "config": "full_scale",
            **copy.deepcopy(PLANTS[plant]),
            "initial": {"psi1_deg": PSI1_0_DEG},
            "params": dict(winch),
        },
        "ship": {"preset": "calm"},
        "controller": {"mode": mode},
    }
    sc = parse_scenario(raw, REPO / "scenarios" / "paper" / "nftsmc_sign.toml", fmu_dir)
    out = tmp / "-".join(map(str, (plant, mode, len(winch))))
    res = run_scenario(sc, out, progress=False)
    assert res.error is None, res.error
    ts = pd.read_csv(out / "timeseries.csv")
    last = ts["time"] >= STOP_S - LAST_S - 1e-9
    psi1 = np.degrees(ts.loc[last, "crane.psi1"].to_numpy())
    _RUNS[key] = float(np.ptp(psi1) / 2)
    return _RUNS[key]


@pytest.fixture(scope="module")
def swing(fmu_dir, tmp_path_factory):
    tmp = tmp_path_factory.mktemp("nftsmc_sign")

    def get(plant: str, mode: str, winch: dict | None = None) -> float:
        return _psi1_swing(plant, mode, winch or {}, fmu_dir, tmp)

    return get


@pytest.mark.parametrize("plant", PLANTS)
def test_uncontrolled_psi1_swing_is_undamped(swing, plant):
    """The baseline: pretensions only (mode off), nothing removes the 3 deg swing."""
    assert swing(plant, "off") == pytest.approx(PSI1_0_DEG, abs=0.2)


@pytest.mark.parametrize("plant", PLANTS)
def test_nftsmc_damps_psi1_at_full_scale_when_the_winch_is_fast(swing, plant):
    """Sign, axis and scale: the NFTSMC's psi1 channel takes energy out of psi1 when the
    tensions follow its commands (measured: 0.12 and 0.07 deg, vs 2.97 and 3.00 uncontrolled)."""
    assert swing(plant, "nftsmc", FAST_WINCH) < 0.25 * swing(plant, "off")


@pytest.mark.parametrize("plant", PLANTS)
def test_the_full_scale_winch_lag_makes_the_same_nftsmc_pump_psi1(swing, plant):
    """The finding behind the Table 3 NFTSMC deviation: only the winch changed, and the swing
    grows (measured 5.31 and 5.86 deg from 3). Fails if the NFTSMC stops pumping through the
    plant's winch: then the known deviation's reason must be read again."""
    assert swing(plant, "nftsmc") > 1.5 * swing(plant, "off")


def test_rate_feedback_damps_psi1_through_the_same_winch(swing):
    """The 0.2 s winch can damp the swing: Eq. 51 (a damper on the rates, K = 0) does
    (measured 0.30 deg from 3), so what pumps is the relay on the angle, not a winch too slow
    to act."""
    assert swing("aspd-sbp", "tension_law") < 0.25 * swing("aspd-sbp", "off")
