"""[evaluation] stability_dwell_s: read from the scenario (default
orchestrator.metrics.DEFAULT_DWELL_S), refused when negative or not a number, and used by the
run's metrics (tests/unit/test_metrics.py checks the rule itself)."""

from __future__ import annotations

import tomllib

import pytest

from orchestrator.metrics import DEFAULT_DWELL_S
from orchestrator.scenario.reader import ScenarioError, parse_scenario

BASE = """
name = "dwell"
[time]
stop = 20.0
step = 0.01
[evaluation]
window_s = 10.0
"""


def scenario(extra: str = ""):
    return parse_scenario(tomllib.loads(BASE + extra), "dwell.toml")


def test_default_dwell_is_five_seconds():
    assert DEFAULT_DWELL_S == 5.0
    assert scenario().dwell_s == 5.0


@pytest.mark.parametrize("value", ["0", "0.0", "2.5", "30"])
def test_a_dwell_is_taken_as_given(value):
    """Zero is the bare rule (settled at the last sample counts), longer than the run is
    allowed (then no run of it can settle; a 20 s run with 30 s says never)."""
    assert scenario(f"stability_dwell_s = {value}\n").dwell_s == float(value)


@pytest.mark.parametrize(
    ("value", "problem"),
    [
        ("-0.5", "[evaluation].stability_dwell_s: must be >= 0.0, got -0.5"),
        ('"5 s"', "[evaluation].stability_dwell_s"),
        ("nan", "[evaluation].stability_dwell_s"),
    ],
)
def test_a_bad_dwell_is_a_problem_naming_the_key(value, problem):
    with pytest.raises(ScenarioError) as err:
        scenario(f"stability_dwell_s = {value}\n")
    assert any(problem in p for p in err.value.problems), err.value.problems
