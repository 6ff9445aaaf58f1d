"""The scenario's `*_deg` inputs become radians inside (value * pi/180): the sensor settings
of an angle output and the `[plant.initial]` angles. The literals are pi/180 times the degrees,
worked out by hand: a forgotten conversion is off by 57x, a doubled one by 1/57."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from orchestrator.scenario.reader import ScenarioError, load_scenario

BASE = """
[time]
stop = 2.0
step = 0.01
[plant]
config = "rig"
"""

DEG = math.pi / 180.0


def _load(tmp_path: Path, fmu_dir: Path, extra: str):
    path = tmp_path / "p.toml"
    path.write_text(BASE + extra)
    return load_scenario(path, fmu_dir)


def test_sensor_deg_settings_become_radians(tmp_path, fmu_dir):
    sc = _load(
        tmp_path,
        fmu_dir,
        "[sensors.theta1]\nnoise_std_deg = 0.5\nbias_deg = -0.25\nquantization_deg = 0.1\n"
        "[sensors.psi2]\nbias_deg = 1.0\n"
        "[sensors.psi1]\nnoise_std = 0.002\nbias = -0.001\n"  # SI on an angle: kept as given
        "[sensors.hook_x]\nnoise_std = 0.002\n",
    )
    th = sc.sensors["theta1"]
    assert th.noise_std == pytest.approx(0.008726646259971648, rel=1e-15, abs=0)  # 0.5 pi / 180
    assert th.bias == pytest.approx(-0.004363323129985824, rel=1e-15, abs=0)  # -0.25 pi / 180
    assert th.quantization == pytest.approx(0.0017453292519943296, rel=1e-15, abs=0)  # 0.1 pi / 180
    assert (th.noise_std, th.bias, th.quantization) == (0.5 * DEG, -0.25 * DEG, 0.1 * DEG)
    assert sc.sensors["psi2"].bias == pytest.approx(0.017453292519943295, rel=1e-15, abs=0)
    assert sc.sensors["psi2"].noise_std == 0.0 and sc.sensors["psi2"].quantization == 0.0
    psi1 = sc.sensors["psi1"]
    assert (psi1.noise_std, psi1.bias) == (0.002, -0.001)
    assert sc.sensors["hook_x"].noise_std == 0.002


def test_initial_deg_angles_become_radians(tmp_path, fmu_dir):
    sc = _load(
        tmp_path,
        fmu_dir,
        "[plant.initial]\ntheta1_deg = 2.0\npsi1_deg = -3.0\ntheta2_deg = 0.5\npsi2_deg = 90.0\n",
    )
    assert sc.initial == pytest.approx(
        {
            "theta1_0": 0.03490658503988659,  # 2 pi / 180
            "psi1_0": -0.05235987755982989,  # -3 pi / 180
            "theta2_0": 0.008726646259971648,  # 0.5 pi / 180
            "psi2_0": math.pi / 2,  # 90 deg, the limit, still accepted
        },
        rel=1e-15,
        abs=0,
    )
    assert set(sc.initial) == {"theta1_0", "psi1_0", "theta2_0", "psi2_0"}
    assert _load(tmp_path, fmu_dir, "").initial == {}  # nothing given: the FMU's own start


def test_si_and_deg_for_one_sensor_setting_is_named(tmp_path, fmu_dir):
    """`bias = 0.01` and `bias_deg = 1.0` together are two values for one setting: naming
    the conflict, rather than silently keeping the _deg one."""
    with pytest.raises(ScenarioError) as err:
        _load(tmp_path, fmu_dir, "[sensors.psi1]\nbias = 0.01\nbias_deg = 1.0\n")
    assert any(p.startswith("[sensors.psi1].bias") and "not both" in p for p in err.value.problems)
