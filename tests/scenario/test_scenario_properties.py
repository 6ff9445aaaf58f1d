"""Scenario parsing on wide inputs: it either returns a Scenario or raises ScenarioError
whose every problem names a key — never another exception, never a silent acceptance of a
wrong value."""

from __future__ import annotations

import json as _json
import math
import re

import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from orchestrator.scenario.reader import ScenarioError, load_scenario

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


# Problems that legitimately name the [time] table or the other [time] key rather than the one
# changed: stop/step together fix the number of steps, so a step that does not divide stop is
# reported on [time].stop and a run with too many steps on [time] as a whole.
TIME_CROSS_CHECKS = (
    re.compile(r"^\[time\]: \S+ steps is more than the \S+ a run may record"),
    re.compile(r"^\[time\]\.stop: \S+ s is not a whole number of \S+ s steps$"),
)


def names_the_key(problem: str, table: str, key: str, value) -> bool:
    """A problem names the changed key as `[table].key` (a bare `key` substring would let
    "step" match "steps"); only a string value can make the file invalid TOML."""
    if f"[{table}].{key}" in problem:
        return True
    if isinstance(value, str) and "not valid TOML" in problem:
        return True
    return table == "time" and any(rx.match(problem) for rx in TIME_CROSS_CHECKS)


@settings(
    max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(field=st.sampled_from(FIELDS), value=VALUES)
@example(field=("time", "step"), value=3.0)  # reported on [time].stop (not a whole number)
@example(field=("time", "stop"), value=1000000)  # reported on [time] (too many steps)
@example(field=("plant", "config"), value="nope")
@example(field=("ship", "roll_period"), value=-1.0)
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
            assert names_the_key(problem, table, key, value), problem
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


POSITIONING = """
[time]
stop = 2.0
step = 0.01
[plant]
config = "rig"
[controller]
mode = "positioning"
params_file = "design.toml"
{extra}
"""

PARAM_NAMES = st.sampled_from(
    ["nx", "Ac[1,1]", "Bc[32,20]", "Cc[4,32]", "y0[16]", "u0[1]", "F_s_1", "delta_4",
     "sample_time", "Ac[33,1]", "y0[0]", "K", "mode", "hoist_length", "x[1]", "tension_cmd_1"]
)  # fmt: skip


@settings(
    max_examples=80, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(key=PARAM_NAMES, value=VALUES)
def test_any_params_file_entry_is_merged_or_named(tmp_path, fmu_dir, key, value):
    """A params_file entry is either a positioner parameter (merged as a float) or a problem
    naming the file and the key; never another exception."""
    (tmp_path / "design.toml").write_text(f'partial = true\n"{key}" = {toml_value(value)}\n')
    path = tmp_path / "p.toml"
    path.write_text(POSITIONING.format(extra=""))
    try:
        sc = load_scenario(path, fmu_dir)
    except ScenarioError as err:
        assert err.problems
        for problem in err.problems:
            named = "design.toml" in problem and (key in problem or "not valid TOML" in problem)
            assert named or "[time].step" in problem
        return
    assert sc.controller_fmu.name == "MtapsPositioner.fmu"
    assert sc.controller_params[key] == float(value)
    assert all(v == 0.0 and k.startswith(DESIGN) for k, v in others(sc.controller_params, key))
    assert key not in ("K", "mode", "hoist_length", "x[1]", "tension_cmd_1", "Ac[33,1]", "y0[0]")


DESIGN = ("y0[", "u0[", "Ac[", "Bc[", "Cc[")
N_DESIGN = 16 + 4 + 32 * 32 + 32 * 20 + 4 * 32


def others(params: dict, *keys: str) -> list[tuple[str, float]]:
    return [(k, v) for k, v in params.items() if k not in keys]


def _controller_wiring(sc) -> dict[str, str]:
    return {c.target: c.source for c in sc.connections if c.target.startswith("controller.")}


def test_positioning_uses_the_positioner_with_the_imu_wired(tmp_path, fmu_dir):
    (tmp_path / "design.toml").write_text('partial = true\n"nx" = 2\n"Cc[1,1]" = 3.0\n')
    path = tmp_path / "p.toml"
    path.write_text(POSITIONING.format(extra='[controller.params]\n"Cc[1,1]" = 4.0\n'))
    sc = load_scenario(path, fmu_dir)
    assert sc.controller_fmu == fmu_dir / "MtapsPositioner.fmu"
    assert sc.controller_params["nx"] == 2.0
    assert sc.controller_params["Cc[1,1]"] == 4.0  # explicit params win
    # a design file is a whole design: every entry it leaves out is 0, not the deployed one's
    assert len(sc.controller_params) == N_DESIGN + 1
    assert all(v == 0.0 for k, v in others(sc.controller_params, "nx", "Cc[1,1]"))
    assert sc.controller_params_file == tmp_path / "design.toml"
    wiring = _controller_wiring(sc)
    for s in ("roll", "pitch", "roll_dot", "pitch_dot"):
        assert wiring[f"controller.{s}"] == f"ship.{s}"
    assert wiring["controller.theta1"] == "crane.theta1"
    assert "controller.hoist_length" not in wiring  # the positioner has no such input
    assert len(wiring) == 16
    # MtapsController gets the same IMU wiring (unused by its modes) and the hoist length.
    path.write_text('[time]\nstop = 2.0\n[plant]\nconfig = "rig"\n')
    wiring = _controller_wiring(load_scenario(path, fmu_dir))
    assert wiring["controller.pitch_dot"] == "ship.pitch_dot"
    assert wiring["controller.hoist_length"] == "crane.hoist_length" and len(wiring) == 17


def test_params_file_changes_the_digest(tmp_path, fmu_dir):
    (tmp_path / "design.toml").write_text('partial = true\n"nx" = 2\n')
    path = tmp_path / "p.toml"
    path.write_text(POSITIONING.format(extra=""))
    first = load_scenario(path, fmu_dir).digest()
    (tmp_path / "design.toml").write_text('partial = true\n"nx" = 3\n')
    assert load_scenario(path, fmu_dir).digest() != first


@pytest.mark.parametrize(
    "design,extra,message",
    [
        (None, "", "[controller].params_file: {dir}/design.toml not found"),
        ("nx = [1\n", "", "design.toml is not valid TOML"),
        ('"K" = 1.0\n', "", "design.toml: K: MtapsPositioner has no such parameter"),
        ('"nx" = 1\n', "[controller.params]\nB = 2.0\n", "[controller.params].B: MtapsPositioner"),
        ('"sample_time" = 0.02\n', "", "[time].step: 0.01 s differs from the positioner's"),
        (
            '"nx" = 1\n',
            'fmu = "{fmus}/MtapsController.fmu"\n',
            "needs a controller FMU with a 'nx'",
        ),
    ],
)
def test_bad_positioning_scenario_names_file_and_key(tmp_path, fmu_dir, design, extra, message):
    if design is not None:
        (tmp_path / "design.toml").write_text(design)
    path = tmp_path / "p.toml"
    path.write_text(POSITIONING.format(extra=extra.format(fmus=fmu_dir)))
    with pytest.raises(ScenarioError) as err:
        load_scenario(path, fmu_dir)
    assert message.format(dir=tmp_path) in str(err.value), str(err.value)


@pytest.mark.parametrize(
    "design,message",
    [
        ('"nx" = 33\n', "design.toml: nx: 33 is outside [0, 32] (MtapsPositioner's range)"),
        ('"nx" = 1.5\n', "design.toml: nx: nx is an Integer, got 1.5 (MtapsPositioner's range)"),
        ('"F_s_1" = -1.0\n', "design.toml: F_s_1: -1 is outside [0, 1e+08] (MtapsPositioner's"),
    ],
)
def test_params_the_fmu_would_refuse_are_scenario_errors(tmp_path, fmu_dir, design, message):
    """Caught at load (exit 2, file and key named), not as an FMU set-up failure mid-run."""
    (tmp_path / "design.toml").write_text(design)
    path = tmp_path / "p.toml"
    path.write_text(POSITIONING.format(extra=""))
    with pytest.raises(ScenarioError, match=re.escape(message)):
        load_scenario(path, fmu_dir)
    path.write_text(POSITIONING.format(extra="[controller.params]\n" + design))
    with pytest.raises(
        ScenarioError, match=re.escape("[controller.params]." + design.split('"')[1] + ":")
    ):
        load_scenario(path, fmu_dir)


# ---- what the loader accepts, the components accept -----------------------------

RIG = """
[time]
stop = 1.0
step = 0.01
[plant]
config = "rig"
payload = "regular"
suspension = "hook"
[controller]
mode = "{mode}"
{extra}
"""

NUMBERS = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.floats(-200.0, 200.0),
    st.integers(-5, 5),
)
WIDE = settings(
    max_examples=120, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)


def _controller_names(fmu_dir) -> list[str]:
    from fmpy import read_model_description

    md = read_model_description(str(fmu_dir / "MtapsController.fmu"))
    return sorted(v.name for v in md.modelVariables if v.causality == "parameter")


CONTROLLER_NAMES = st.sampled_from(
    ["F_s_1", "delta_1", "F_s_2", "delta_2", "K", "B", "nftsmc_alpha", "nftsmc_beta",
     "hoist_length_min", "hoist_length_max", "tension_meas_min", "tension_meas_max",
     "angle_max", "rate_max", "m1", "g", "luff", "beta2", "L_O2D", "nftsmc_k2", "handback_s"]
)  # fmt: skip


def _set_up_controller(sc):
    """Set the controller FMU up with exactly what the run gives it (run.build_master)."""
    from orchestrator.fmu import FmuComponent
    from orchestrator.system import CONTROLLER_MODES, controller_params, plant_params

    fmu = FmuComponent(sc.controller_fmu, "controller")
    try:
        params = {
            k: v
            for k, v in controller_params(plant_params(sc), sc.controller_params).items()
            if k in fmu.parameters
        }
        params["mode"] = CONTROLLER_MODES[sc.controller_mode]
        fmu.setup(0.0, params)
    finally:
        fmu.terminate()


@WIDE
@given(
    a=CONTROLLER_NAMES,
    va=NUMBERS,
    b=CONTROLLER_NAMES,
    vb=NUMBERS,
    mode=st.sampled_from(["off", "tension_law"]),
)
def test_controller_params_the_loader_accepts_the_fmu_accepts(
    tmp_path, fmu_dir, a, va, b, vb, mode
):
    """Two controller parameters at once (so relations such as delta_j < F_s_j are hit):
    either the loader names a key, or the real FMU sets up with them."""
    params = {a: va, b: vb}
    body = "\n".join(f"{k} = {toml_value(v)}" for k, v in params.items())
    path = tmp_path / "p.toml"
    path.write_text(RIG.format(mode=mode, extra="[controller.params]\n" + body))
    try:
        sc = load_scenario(path, fmu_dir)
    except ScenarioError as err:
        for problem in err.problems:
            assert any(k in problem for k in params) or "hoist.length" in problem, problem
        return
    _set_up_controller(sc)  # raises FmuError if the FMU refuses what the loader let through


@WIDE
@given(
    key=st.sampled_from(
        ["roll_amplitude_deg", "pitch_amplitude_deg", "roll_period", "pitch_period",
         "roll_phase_deg", "pitch_phase_deg"]
    ),
    value=st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.floats(-200, 200)),
)  # fmt: skip
def test_ship_motion_the_loader_accepts_the_fmu_accepts(tmp_path, fmu_dir, key, value):
    from orchestrator.fmu import FmuComponent

    path = tmp_path / "p.toml"
    path.write_text(RIG.format(mode="off", extra=f"[ship]\n{key} = {toml_value(value)}\n"))
    try:
        sc = load_scenario(path, fmu_dir)
    except ScenarioError as err:
        assert all(f"[ship].{key}" in p for p in err.problems), err.problems
        return
    ship = FmuComponent(sc.ship_fmu, "ship")
    try:
        ship.setup(0.0, sc.ship)
    finally:
        ship.terminate()


@WIDE
@given(name=CONTROLLER_NAMES | st.sampled_from(["mode", "theta1", "nope"]), value=NUMBERS)
def test_parameter_events_the_loader_accepts_the_fmu_accepts(tmp_path, fmu_dir, name, value):
    """An event on a controller parameter: refused at load, or the running FMU takes it."""
    from orchestrator.fmu import FmuComponent

    event = f'[[events]]\ntime = 0.5\ntarget = "controller.{name}"\nvalue = {toml_value(value)}\n'
    path = tmp_path / "p.toml"
    path.write_text(RIG.format(mode="tension_law", extra=event))
    try:
        sc = load_scenario(path, fmu_dir)
    except ScenarioError as err:
        assert all("[[events]] #1: " in p for p in err.problems), err.problems
        return
    fmu = FmuComponent(sc.controller_fmu, "controller")
    try:
        fmu.setup(0.0, {})
        fmu.set_parameter(name, sc.events[0].value)
    finally:
        fmu.terminate()


PLANT_KEYS = st.sampled_from(
    ["hook.mass", "hoist.length", "hoist.EA", "hoist.damping_ratio", "payload.mass",
     "payload.radius", "winch.time_constant", "winch.rate_limit", "gravity", "geometry.luff",
     "geometry.L_O2D", "geometry.base_offset", "solver.spectral_radius",
     "solver.jacobian_refresh_steps", "hoist.model", "name", "EA", "length", "mass"]
)  # fmt: skip


@WIDE
@given(key=PLANT_KEYS, value=VALUES)
@example(key="hook.mass", value=50954)  # heavier than the rope holds: a relation names it
def test_plant_params_are_accepted_sane_or_named(tmp_path, fmu_dir, key, value):
    """A [plant.params] entry: the problem names it (itself, or a relation of the whole plant
    that it breaks, e.g. a hook heavier than the rope can hold), or the plant it gives is built
    and every number in it is finite (the Exudyn model is not built here: that is the run's)."""
    import dataclasses

    from orchestrator.system import plant_params

    path = tmp_path / "p.toml"
    path.write_text(
        RIG.format(mode="off", extra=f'[plant.params]\n"{key}" = {toml_value(value)}\n')
    )
    try:
        sc = load_scenario(path, fmu_dir)
    except ScenarioError as err:
        for problem in err.problems:
            named = f"[plant.params].{key}:" in problem or "not valid TOML" in problem
            whole = problem.startswith("[plant]: ") and key in problem  # a relation naming it
            assert named or whole or "derived from [plant]" in problem, problem
        return
    p = plant_params(sc)

    def numbers(obj):
        for f in dataclasses.fields(obj):
            v = getattr(obj, f.name)
            if dataclasses.is_dataclass(v):
                yield from numbers(v)
            elif isinstance(v, float | int) and not isinstance(v, bool):
                yield f.name, v

    assert all(math.isfinite(v) for _, v in numbers(p))
    assert p.hook.mass > 0 and p.hoist.length > 0 and p.hoist.EA > 0 and p.gravity > 0


def test_the_metrics_a_check_may_name_are_those_of_metrics_json():
    """scenario.METRICS (checked at load) is every number compute_metrics writes."""
    import numpy as np

    from orchestrator.metrics import compute_metrics
    from orchestrator.scenario.checks import METRICS

    t = np.linspace(0.0, 2.0, 201)
    series = {"time": t, "ship.roll": 0 * t, "ship.pitch": 0 * t}
    for i, a in enumerate(("theta1", "psi1", "theta2", "psi2")):
        series[f"crane.{a}"] = 0.01 * np.sin(t + i)
    for c in "xyz":
        series[f"crane.hook_{c}"] = np.cos(t)
        series[f"crane.beam_{c}"] = np.sin(t)
    for j in range(1, 5):
        series[f"crane.tension_meas_{j}"] = 30 + t
    metrics = compute_metrics(series, 1.0, 0.5)

    def leaves(d, prefix=""):
        for k, v in d.items():
            if isinstance(v, dict):
                yield from leaves(v, f"{prefix}{k}.")
            elif isinstance(v, int | float):
                yield f"{prefix}{k}"

    assert set(leaves(metrics)) == METRICS


@settings(max_examples=300, deadline=None)
@given(name=st.text(max_size=12) | st.sampled_from(["..", ".", "/", "a/../b", "/etc", "C:x"]))
def test_a_name_is_one_folder_inside_the_results_or_refused(name):
    """A scenario name becomes DIR/<name>: accepted only if that is one new folder right
    inside DIR (never DIR itself, its parent, an absolute path or a deeper one)."""
    import os
    from pathlib import Path

    from orchestrator.scenario.checks import name_problem

    problem = name_problem(name, from_stem=False)
    if problem is not None:
        assert problem.startswith("name: ")
        return
    out = Path("/results")
    target = Path(os.path.normpath(out / name))
    assert target.parent == out and target.name == name
    assert name not in ("", ".", "..") and "/" not in name and "\\" not in name


# ---- the relations the loader mirrors are the ones the FMUs enforce ------------------------

#: in-range values at which each relation's two sides can be made equal, and a value of the
#: low side that breaks it (None: both ranges meet only at the equal point)
BOUNDARY = {
    "delta_1": (20.0, 21.0), "delta_2": (20.0, 21.0), "delta_3": (20.0, 21.0),
    "delta_4": (20.0, 21.0), "hoist_length_min": (2.0, 3.0), "tension_meas_min": (0.0, None),
    "nftsmc_beta": (1.5, 1.6),
}  # fmt: skip


def _sets_up(fmu_path, params) -> bool:
    from orchestrator.fmu import FmuComponent, FmuError

    fmu = FmuComponent(fmu_path, "controller")
    try:
        fmu.setup(0.0, params)
        return True
    except FmuError:
        return False
    finally:
        fmu.terminate()


@pytest.mark.parametrize("model", ["MtapsController", "MtapsPositioner"])
def test_each_mirrored_relation_is_what_the_fmu_enforces(fmu_dir, model):
    """For every relation in orchestrator.scenario.checks.RELATIONS that the FMU has: at
    equality the FMU accepts exactly when the relation is not strict, and past it the FMU
    refuses; and the loader's relation_problems agrees with the FMU in each case."""
    from orchestrator.fmu import FmuComponent
    from orchestrator.scenario.checks import RELATIONS, relation_problems

    path = fmu_dir / f"{model}.fmu"
    names = set(FmuComponent(path, "probe").parameters)
    tried = 0
    for lo, hi, strict, _why in RELATIONS:
        if lo not in names or hi not in names:
            continue
        equal, past = BOUNDARY[lo]
        for low in (equal, past):
            if low is None:
                continue
            params = {lo: low, hi: equal}
            loader_ok = not relation_problems(params, {}, model)
            assert _sets_up(path, params) == loader_ok, (model, params)
            assert loader_ok == (low == equal and not strict), (model, params)
            tried += 1
    assert tried >= (7 if model == "MtapsController" else 5)


def test_every_relation_in_the_c_sources_is_mirrored():
    """Each comparison of two parameters in a controller FMU's model_check_parameters
    (fmus/*/model.c) has its entry in orchestrator.scenario.checks.RELATIONS."""
    from pathlib import Path

    from orchestrator.scenario.checks import RELATIONS

    mirrored = {frozenset((lo, hi)) for lo, hi, _s, _w in RELATIONS}
    root = Path(__file__).resolve().parents[2] / "fmus"
    found = set()
    for source in ("controller", "positioner"):
        text = (root / source / "model.c").read_text()
        body = text[text.index("model_check_parameters(") :]
        body = body[: body.index("\n}\n")]
        for a, b in re.findall(r"R\(VR_(\w+)\)\s*[<>]=?\s*R\(VR_(\w+)\)", body):
            found.add(frozenset((a, b)))
        if re.search(r"R\(DELTA\[j\]\)\s*>=?\s*R\(FS\[j\]\)", body):
            found |= {frozenset((f"delta_{j}", f"F_s_{j}")) for j in range(1, 5)}
    assert len(found) >= 7
    assert found <= mirrored, found - mirrored
