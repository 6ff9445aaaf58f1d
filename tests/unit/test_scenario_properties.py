"""Scenario parsing on wide inputs: it either returns a Scenario or raises ScenarioError
whose every problem names a key — never another exception, never a silent acceptance of a
wrong value."""

from __future__ import annotations

import json as _json
import math

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from orchestrator.scenario import ScenarioError, load_scenario

VALUES = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(-(10**6), 10**6),
    st.text(max_size=8),
    st.booleans(),
    st.lists(st.integers(), max_size=3),
)


def toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, int):
        return str(v)
    if isinstance(v, str):
        return _json.dumps(v)  # a JSON string is a valid TOML basic string (mostly)
    return "[" + ", ".join(str(x) for x in v) + "]"


FIELDS = [
    ("time", "stop"),
    ("time", "step"),
    ("evaluation", "window_s"),
    ("evaluation", "band_deg"),
    ("plant", "config"),
    ("plant", "suspension"),
    ("plant", "payload"),
    ("ship", "preset"),
    ("ship", "roll_amplitude_deg"),
    ("ship", "roll_period"),
    ("controller", "mode"),
    ("master", "algorithm"),
    ("plant", "taglines"),
    ("time", "colour"),
]


@settings(
    max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(field=st.sampled_from(FIELDS), value=VALUES)
def test_any_field_value_is_accepted_or_named(tmp_path, fmu_dir, field, value):
    table, key = field
    base = {
        "time": {"stop": "2.0", "step": "0.01"},
        "plant": {"config": '"rig"'},
        "ship": {},
        "controller": {},
        "evaluation": {},
        "master": {},
    }
    base[table][key] = toml_value(value)
    text = "\n".join(
        f"[{t}]\n" + "\n".join(f"{k} = {v}" for k, v in kv.items()) for t, kv in base.items()
    )
    path = tmp_path / "p.toml"
    path.write_text(text)
    try:
        sc = load_scenario(path, fmu_dir)
    except ScenarioError as err:
        assert err.problems
        for problem in err.problems:
            assert "not valid TOML" in problem or f"{key}" in problem or "[" in problem
        return
    # accepted: then the value must be sane where it was numeric
    assert sc.stop > 0 and sc.step > 0 and sc.window_s > 0 and math.isfinite(sc.stop)
    assert all(math.isfinite(v) for v in sc.ship.values())
    assert sc.ship["roll_period"] > 0


def test_unknown_keys_in_every_table_are_named(tmp_path, fmu_dir):
    path = tmp_path / "p.toml"
    path.write_text(
        '[time]\nstop = 1.0\nwhatever = 1\n[plant]\nconfig = "rig"\nwho = 2\n'
        "[ship]\nfoo = 1\n[controller]\nbar = 2\n"
    )
    with pytest.raises(ScenarioError) as err:
        load_scenario(path, fmu_dir)
    text = str(err.value)
    for key in ("[time].whatever", "[plant].who", "[ship].foo", "[controller].bar"):
        assert key in text
