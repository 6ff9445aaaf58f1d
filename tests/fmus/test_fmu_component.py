"""FmuComponent: the orchestrator's FMU wrapper (fmpy life cycle, cached ctypes hot path)."""

from __future__ import annotations

import math

import pytest

from orchestrator.component import Component, StepError
from orchestrator.fmu import FmuComponent, FmuError


def test_is_a_component_with_the_fmus_ports(controller_fmu):
    c = FmuComponent(controller_fmu, "controller")
    assert isinstance(c, Component)
    assert "theta1" in c.inputs and c.inputs["theta1"].unit == "rad"
    assert "tension_cmd_1" in c.outputs and "fault" in c.outputs
    assert c.parameters["B"] == 480.94  # the start value of variables.toml


def test_hot_path_matches_the_law(controller_fmu):
    c = FmuComponent(controller_fmu, "controller")
    c.set_inputs({"theta1_dot": 0.2})  # before setup: kept and applied
    c.setup(0.0, {"K": 0.0, "B": 20.0})
    c.set_inputs({"hoist_length": 1.2})
    c.do_step(0.0, 0.01)
    out = c.get_outputs()
    assert out["fault"] == 0.0
    assert out["tension_cmd_1"] == 30.0 and out["tension_cmd_4"] > 30.0  # K side pulls back
    c.terminate()


def test_fmi_error_becomes_step_error_with_the_fmu_log(controller_fmu):
    c = FmuComponent(controller_fmu, "controller")
    c.setup(0.0, {})
    with pytest.raises(StepError) as err:
        c.do_step(0.0, -0.01)
    assert err.value.component == "controller"
    assert "fmi2DoStep returned error" in str(err.value)
    assert "invalid step t = 0, h = -0.01" in str(err.value)  # the FMU's own log line
    c.terminate()


def test_bad_parameter_and_missing_file_are_named(controller_fmu, tmp_path):
    c = FmuComponent(controller_fmu, "controller")
    with pytest.raises(FmuError, match="no parameter 'Kp'"):
        c.setup(0.0, {"Kp": 1.0})
    c = FmuComponent(controller_fmu, "controller")
    c.setup(0.0, {})
    with pytest.raises(FmuError, match="cannot set B = nan"):
        c.set_parameter("B", math.nan)
    c.set_parameter("B", 5.0)  # tunable while stepping
    c.terminate()
    with pytest.raises(FmuError, match="does not exist"):
        FmuComponent(tmp_path / "nope.fmu", "controller")
    bad = tmp_path / "bad.fmu"
    bad.write_bytes(b"not a zip")
    with pytest.raises(FmuError, match="not a valid FMU"):
        FmuComponent(bad, "controller")
