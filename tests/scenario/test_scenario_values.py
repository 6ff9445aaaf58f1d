"""What an accepted scenario becomes: the defaults a scenario leaves out, the values it states
(converted to SI), the values at each bound the loader allows, the events, checks and wiring
it builds, and its digest. Expected values are written out by hand."""

from __future__ import annotations

import hashlib
import json
import math
import shutil
import tomllib
from pathlib import Path

import pytest

from orchestrator.master import Connection, Event
from orchestrator.scenario.reader import ScenarioError, load_scenario, parse_scenario
from orchestrator.sensors import SensorSpec
from orchestrator.system import Check

REPO = Path(__file__).resolve().parents[2]
RIG = '[time]\nstop = 2.0\nstep = 0.01\n[plant]\nconfig = "rig"\n'


def load(tmp_path: Path, fmu_dir: Path, text: str, name: str = "s.toml"):
    path = tmp_path / name
    path.write_text(text)
    return load_scenario(path, fmu_dir)


def refused(tmp_path: Path, fmu_dir: Path, text: str) -> list[str]:
    with pytest.raises(ScenarioError) as err:
        load(tmp_path, fmu_dir, text)
    return err.value.problems


def test_what_a_minimal_scenario_leaves_out_is_the_documented_default(tmp_path, fmu_dir):
    sc = load(tmp_path, fmu_dir, "[time]\nstop = 3.0\n", name="minimal.toml")
    assert sc.name == "minimal"  # the file's stem
    assert sc.path == tmp_path / "minimal.toml"
    assert (sc.paper_ref, sc.description, sc.paper) == ("", "", None)
    assert (sc.stop, sc.step, sc.window_s, sc.band_deg) == (3.0, 0.01, 3.0, 0.5)
    assert sc.dwell_s == 5.0
    assert sc.algorithm == "jacobi"
    assert (sc.plant_config, sc.payload, sc.suspension) == ("full_scale", "sbp", "aspd")
    assert (sc.plant_overrides, sc.initial) == ({}, {})
    assert sc.taglines is True
    assert sc.controller_mode == "tension_law"
    assert sc.controller_params == {} and sc.controller_params_file is None
    assert sc.ship_fmu == fmu_dir / "ShipMotion.fmu"
    assert sc.controller_fmu == fmu_dir / "MtapsController.fmu"
    assert (sc.sensors, sc.seed, sc.events, sc.checks, sc.sea) == ({}, 0, [], [], None)
    # the calm preset: no motion
    assert sc.ship["roll_amplitude"] == 0.0 and sc.ship["pitch_amplitude"] == 0.0


FULL = """name = "every-table"
paper_ref = "Table 4, SS4"
description = "uses every top-level key"
[paper]
table = 4
case = "SS4"
column = "mtaps"
[time]
stop = 4.0
step = 0.02
[evaluation]
window_s = 2.0
band_deg = 1.5
[master]
algorithm = "gauss-seidel"
[plant]
config = "rig"
payload = "regular"
suspension = "hook"
taglines = true
[plant.params]
"hook.mass" = 2.5
[plant.initial]
theta1_deg = 10.0
[ship]
preset = "rig_condition_1"
roll_phase_deg = 90.0
pitch_period = 12.0
[controller]
mode = "nftsmc"
[controller.params]
K = 2
[sensors]
seed = 7
[sensors.theta1]
noise_std_deg = 2.0
delay_s = 0.06
[sensors.hook_x]
bias = -0.5
[[events]]
time = 1.0
target = "controller.K"
value = 3
[[events]]
time = 0.5
target = "crane.roll"
kind = "input"
value = 0.1
until = 1.5
[[checks]]
metric = "angles_deg.theta1.amplitude"
max = 5.0
[[checks]]
metric = "angles_deg.psi1.amplitude"
min = 0.0
max = 3
[[connections]]
source = "ship.pitch"
target = "crane.roll"
"""


def test_every_top_level_table_is_read_into_the_scenario(tmp_path, fmu_dir):
    sc = load(tmp_path, fmu_dir, FULL)
    assert sc.name == "every-table"
    assert sc.paper_ref == "Table 4, SS4" and sc.description == "uses every top-level key"
    assert sc.paper == {"table": 4, "case": "SS4", "column": "mtaps"}
    assert (sc.stop, sc.step, sc.window_s, sc.band_deg) == (4.0, 0.02, 2.0, 1.5)
    assert sc.algorithm == "gauss-seidel"
    assert (sc.plant_config, sc.payload, sc.suspension) == ("rig", "regular", "hook")
    assert sc.plant_overrides == {"hook.mass": 2.5}
    assert sc.initial == {"theta1_0": pytest.approx(0.17453292519943295, rel=1e-15)}
    assert sc.taglines is True and sc.controller_mode == "nftsmc"
    assert sc.controller_params == {"K": 2.0} and isinstance(sc.controller_params["K"], float)
    assert sc.ship["roll_phase"] == pytest.approx(math.pi / 2, rel=1e-15)
    assert sc.ship["pitch_period"] == 12.0 and "roll_phase_deg" not in sc.ship
    assert sc.ship["roll_amplitude"] == pytest.approx(4.0 * math.pi / 180, rel=1e-15)
    assert sc.seed == 7
    assert sc.sensors["theta1"] == SensorSpec(
        noise_std=pytest.approx(0.03490658503988659, rel=1e-15),  # 2 pi / 180
        bias=0.0,
        quantization=0.0,
        delay_steps=3,  # 0.06 s / 0.02 s
    )
    assert sc.sensors["hook_x"] == SensorSpec(
        noise_std=0.0, bias=-0.5, quantization=0.0, delay_steps=0
    )
    assert sc.events == [
        Event(time=1.0, target="controller.K", value=3.0, kind="parameter"),
        Event(time=0.5, target="crane.roll", value=0.1, kind="input"),
        Event(time=1.5, target="crane.roll", value=None, kind="input"),  # the override ends
    ]
    assert sc.checks == [
        Check(metric="angles_deg.theta1.amplitude", min=None, max=5.0),
        Check(metric="angles_deg.psi1.amplitude", min=0.0, max=3),
    ]
    wiring = {c.target: c.source for c in sc.connections}
    assert wiring["crane.roll"] == "ship.pitch"  # the scenario's connection wins
    assert wiring["crane.pitch"] == "ship.pitch"
    assert wiring["crane.tension_cmd_3"] == "controller.tension_cmd_3"
    assert Connection(source="ship.roll", target="crane.roll") not in sc.connections


def test_the_bounds_themselves_are_accepted(tmp_path, fmu_dir):
    """Each limit is inclusive where its message says so."""
    sc = load(tmp_path, fmu_dir, "[time]\nstop = 1000000.0\nstep = 0.05\n")  # 2e7 steps
    assert (sc.stop, sc.step) == (1.0e6, 0.05)
    sc = load(tmp_path, fmu_dir, '[time]\nstop = 20.0\nstep = 0.000001\n[plant]\nconfig = "rig"')
    assert sc.step == 1.0e-6  # the minimum step, 2e7 steps
    sc = load(tmp_path, fmu_dir, "[time]\nstop = 1.000000001\n")  # whole to 1e-7 of a step
    assert sc.stop == 1.000000001
    sc = load(tmp_path, fmu_dir, RIG + "[evaluation]\nwindow_s = 2.0\nband_deg = 90.0\n")
    assert (sc.window_s, sc.band_deg) == (2.0, 90.0)
    assert load(tmp_path, fmu_dir, RIG + "[evaluation]\nstability_dwell_s = 0\n").dwell_s == 0.0
    sc = load(tmp_path, fmu_dir, RIG + "[plant.initial]\ntheta1_deg = -90.0\n")
    assert sc.initial == {"theta1_0": -math.pi / 2}
    sc = load(tmp_path, fmu_dir, RIG + "[sensors]\nseed = 0\n[sensors.theta1]\ndelay_s = 1.99\n")
    assert sc.seed == 0 and sc.sensors["theta1"].delay_steps == 199
    sc = load(tmp_path, fmu_dir, RIG + "[ship]\nroll_amplitude_deg = 0\nroll_phase_deg = -10\n")
    assert sc.ship["roll_amplitude"] == 0.0  # an amplitude may be 0 (only periods are > 0)
    assert sc.ship["roll_phase"] == pytest.approx(-10 * math.pi / 180, rel=1e-15)
    sc = load(tmp_path, fmu_dir, RIG + "[[events]]\ntime = 2.0\ntarget = 'controller.K'\n"
              "value = 1\n")  # fmt: skip
    assert sc.events == [Event(time=2.0, target="controller.K", value=1.0, kind="parameter")]
    sc = load(tmp_path, fmu_dir, RIG + "[[checks]]\nmetric = 'angles_deg.theta1.amplitude'\n"
              "min = 1\nmax = 1\n")  # fmt: skip
    assert sc.checks == [Check(metric="angles_deg.theta1.amplitude", min=1, max=1)]


def test_taglines_follow_the_plant_flag_and_the_mode(tmp_path, fmu_dir):
    assert load(tmp_path, fmu_dir, RIG).taglines is True
    sc = load(tmp_path, fmu_dir, RIG + "[controller]\nmode = 'off'\n")
    assert sc.taglines is False and sc.controller_mode == "off"
    body = '[time]\nstop = 2.0\n[plant]\nconfig = "rig"\ntaglines = false\n'
    assert load(tmp_path, fmu_dir, body).taglines is False
    # without taglines a tension command may be left unconnected
    sc = load(tmp_path, fmu_dir, body + '[[connections]]\nsource = ""\n'
              'target = "crane.tension_cmd_1"\n')  # fmt: skip
    targets = {c.target for c in sc.connections}
    assert "crane.tension_cmd_1" not in targets and "crane.tension_cmd_2" in targets


def test_the_built_fmus_take_the_whole_default_wiring(tmp_path, fmu_dir):
    """The ports read from the built FMUs' model descriptions carry every default link (each
    controller input among them); the positioner, which has no hoist_length input, every link
    but that one."""
    from orchestrator.system import DEFAULT_WIRING

    def links(text: str) -> set[tuple[str, str]]:
        return {(c.source, c.target) for c in load(tmp_path, fmu_dir, text).connections}

    assert links(RIG) == set(DEFAULT_WIRING)
    hoist = ("crane.hoist_length", "controller.hoist_length")
    assert hoist in DEFAULT_WIRING
    assert links(RIG + '[controller]\nmode = "positioning"\n') == set(DEFAULT_WIRING) - {hoist}


def test_a_connection_with_a_target_only_disconnects_it(tmp_path, fmu_dir):
    """`source` defaults to "", a disconnection (the documented way to leave an input at its
    start value)."""
    body = '[time]\nstop = 2.0\n[plant]\nconfig = "rig"\ntaglines = false\n'
    sc = load(tmp_path, fmu_dir, body + '[[connections]]\ntarget = "crane.tension_cmd_3"\n')
    targets = {c.target for c in sc.connections}
    assert "crane.tension_cmd_3" not in targets and "crane.tension_cmd_4" in targets


def test_an_input_event_without_until_is_one_event(tmp_path, fmu_dir):
    sc = load(tmp_path, fmu_dir, RIG + "[[events]]\ntime = 0.5\ntarget = 'crane.heave'\n"
              "kind = 'input'\nvalue = -2\n")  # fmt: skip
    assert sc.events == [Event(time=0.5, target="crane.heave", value=-2.0, kind="input")]


def test_an_event_at_time_zero_is_accepted(tmp_path, fmu_dir):
    """time >= 0: a change at the start of the run is an event like any other."""
    sc = load(tmp_path, fmu_dir, RIG + "[[events]]\ntime = 0\ntarget = 'controller.K'\n"
              "value = 2.0\n")  # fmt: skip
    assert sc.events == [Event(time=0.0, target="controller.K", value=2.0, kind="parameter")]


def test_controller_parameter_events_are_checked_against_the_relations_in_time_order(
    tmp_path, fmu_dir
):
    """nftsmc_beta <= nftsmc_alpha must hold after every change, taken in time order (not the
    file's): lowering alpha at 1.5 s after beta was lowered at 0.5 s breaks it, at 1.5 s."""
    ev = "[[events]]\ntime = {t}\ntarget = 'controller.{name}'\nvalue = {v}\n"
    ok = (
        RIG
        + ev.format(t=1.5, name="nftsmc_alpha", v=1.4)
        + ev.format(t=0.5, name="nftsmc_beta", v=1.3)
    )
    assert [e.time for e in load(tmp_path, fmu_dir, ok).events] == [1.5, 0.5]
    bad = (
        RIG
        + ev.format(t=1.5, name="nftsmc_alpha", v=1.2)
        + ev.format(t=0.5, name="nftsmc_beta", v=1.3)
    )
    [problem] = refused(tmp_path, fmu_dir, bad)
    assert problem.startswith("[[events]] #1: value: ")
    assert "nftsmc_beta = 1.3" in problem and "nftsmc_alpha (set at 1.5 s) = 1.2" in problem
    assert "MtapsController" in problem
    both = (
        RIG
        + ev.format(t=0.5, name="nftsmc_alpha", v=1.2)
        + ev.format(t=1.5, name="nftsmc_beta", v=1.3)
    )
    found = refused(tmp_path, fmu_dir, both)
    assert [p.split(": value: ")[0] for p in found] == ["[[events]] #1", "[[events]] #2"]
    assert "nftsmc_alpha (set at 0.5 s) = 1.2" in found[0]
    assert "nftsmc_beta (set at 1.5 s) = 1.3" in found[1]


def test_missing_default_fmus_say_how_to_build_them(tmp_path, fmu_dir):
    path = tmp_path / "s.toml"
    path.write_text(RIG)
    none = tmp_path / "no_fmus"
    with pytest.raises(ScenarioError) as err:
        load_scenario(path, none)
    assert len(err.value.problems) == 2
    ship, ctrl = err.value.problems
    assert ship.startswith(f"[ship].fmu: FMU file {none / 'ShipMotion.fmu'} not found")
    assert ctrl.startswith(f"[controller].fmu: FMU file {none / 'MtapsController.fmu'} not found")
    assert all("mtaps build-fmus" in p for p in err.value.problems)


def test_an_fmu_named_relative_to_the_scenario_or_left_empty(tmp_path, fmu_dir):
    (tmp_path / "fmus").mkdir()
    shutil.copy(fmu_dir / "MtapsController.fmu", tmp_path / "fmus" / "mine.fmu")
    shutil.copy(fmu_dir / "ShipMotion.fmu", tmp_path / "fmus" / "boat.fmu")
    sc = load(tmp_path, fmu_dir, RIG + '[ship]\nfmu = "fmus/boat.fmu"\n'
              '[controller]\nfmu = "fmus/mine.fmu"\n')  # fmt: skip
    assert sc.controller_fmu == tmp_path / "fmus" / "mine.fmu"
    assert sc.ship_fmu == tmp_path / "fmus" / "boat.fmu"
    sc = load(tmp_path, fmu_dir, RIG + '[controller]\nfmu = ""\n')
    assert sc.controller_fmu == fmu_dir / "MtapsController.fmu"


def test_a_params_file_relative_to_the_scenario_is_merged_under_explicit_params(tmp_path, fmu_dir):
    (tmp_path / "d").mkdir()
    (tmp_path / "d" / "p.toml").write_text("K = 4\nB = 0.5\n")
    sc = load(tmp_path, fmu_dir, RIG + '[controller]\nparams_file = "d/p.toml"\n'
              "[controller.params]\nB = 0.25\n")  # fmt: skip
    assert sc.controller_params == {"K": 4.0, "B": 0.25}
    assert sc.controller_params_file == tmp_path / "d" / "p.toml"
    raw = tomllib.loads((tmp_path / "s.toml").read_text())
    content = {"scenario": raw, "params_file": {"K": 4.0, "B": 0.5}}
    digest = hashlib.sha256(json.dumps(content, sort_keys=True, default=str).encode())
    assert sc.sha256 == digest.hexdigest()


def test_a_params_file_entry_out_of_range_names_the_file_and_key(tmp_path, fmu_dir):
    (tmp_path / "p.toml").write_text("K = -2\nKx = 1\nmode = 1\n")
    found = refused(tmp_path, fmu_dir, RIG + '[controller]\nparams_file = "p.toml"\n')
    where = f"[controller].params_file: {tmp_path / 'p.toml'}: "
    assert len(found) == 3, found
    assert found[0].startswith(where + "K: -2 is outside [0, 1e+09]")
    assert found[1].startswith(where + "Kx: MtapsController has no such parameter")
    assert found[2].startswith(where + "mode") and "[controller].mode" in found[2]
    # an explicit [controller.params] value replaces the file's, and only it is checked
    found = refused(tmp_path, fmu_dir, RIG + '[controller]\nparams_file = "p.toml"\n'
                    "[controller.params]\nK = 1\n")  # fmt: skip
    assert len(found) == 2 and not any(": K:" in p for p in found), found


def test_a_params_file_value_breaking_a_relation_names_the_file(tmp_path, fmu_dir):
    """A relation the FMU enforces, broken by a params_file entry against a value derived
    from the plant: the problem names the file the user would edit."""
    (tmp_path / "p.toml").write_text("delta_1 = 1e6\n")
    found = refused(tmp_path, fmu_dir, RIG + '[controller]\nparams_file = "p.toml"\n')
    assert found == [
        "[controller].params_file p.toml: delta_1 = 1e+06 and F_s_1 (derived from [plant]) = 30: "
        "MtapsController needs delta_1 < F_s_1 (the band F_s_1 +- delta_1 would reach 0 N: slack)"
    ]


def test_the_derived_pretension_follows_the_payload_carried(tmp_path, fmu_dir):
    """At full scale the bands scale with the hanging weight (hook + payload), so the loader's
    relation check sees the payload the scenario names: with no payload, F_s_1 is the sbp's
    times m_hook / (m_hook + m_beam)."""
    from exudyn_model.configs import full_scale

    def derived_fs1(payload: str) -> float:
        text = f'[time]\nstop = 2.0\n[plant]\npayload = "{payload}"\n'
        [problem] = refused(tmp_path, fmu_dir, text + "[controller.params]\ndelta_1 = 1e8\n")
        head = "[controller.params].delta_1 = 1e+08 and F_s_1 (derived from [plant]) = "
        assert problem.startswith(head), problem
        return float(problem[len(head) :].split(":")[0])

    sbp = full_scale("aspd", "sbp")
    ratio = sbp.hook.mass / (sbp.hook.mass + sbp.payload.mass)
    # the message shows 6 digits
    assert derived_fs1("none") == pytest.approx(derived_fs1("sbp") * ratio, rel=5e-5)
    assert derived_fs1("regular") == pytest.approx(derived_fs1("sbp"), rel=5e-5)


def test_bad_params_files_name_the_file(tmp_path, fmu_dir):
    (tmp_path / "bad.toml").write_text("x = [1\n")
    (tmp_path / "inf.toml").write_text('K = inf\nB = "a"\n')
    [problem] = refused(tmp_path, fmu_dir, RIG + '[controller]\nparams_file = "bad.toml"\n')
    assert problem.startswith(f"[controller].params_file: {tmp_path / 'bad.toml'} is not valid")
    found = refused(tmp_path, fmu_dir, RIG + '[controller]\nparams_file = "inf.toml"\n')
    where = f"[controller].params_file: {tmp_path / 'inf.toml'}: "
    assert found == [where + "K: must be a finite number, got inf",
                     where + "B: must be a finite number, got 'a'"]  # fmt: skip
    [problem] = refused(tmp_path, fmu_dir, RIG + '[controller]\nparams_file = "none.toml"\n')
    assert problem == f"[controller].params_file: {tmp_path / 'none.toml'} not found"


def test_a_positioner_design_file_may_leave_sample_time_to_the_fmu(tmp_path, fmu_dir):
    """The positioner's sample_time (file, params, or the FMU's start 0.01 s) must equal
    [time].step to 1e-9 of a step."""
    base = '[time]\nstop = 2.0\nstep = {step}\n[plant]\nconfig = "rig"\n[controller]\n'
    base += 'mode = "positioning"\n'
    sc = load(tmp_path, fmu_dir, base.format(step=0.01))
    assert sc.controller_fmu == fmu_dir / "MtapsPositioner.fmu"
    sc = load(tmp_path, fmu_dir, base.format(step=0.02) + "[controller.params]\n"
              "sample_time = 0.02000000001\n")  # fmt: skip
    assert sc.step == 0.02
    [problem] = refused(tmp_path, fmu_dir, base.format(step=0.02))
    assert problem.startswith("[time].step: 0.02 s differs") and "sample_time 0.01 s" in problem


def test_the_positioner_nx_is_limited_by_its_state_slots(tmp_path, fmu_dir):
    base = RIG + '[controller]\nmode = "positioning"\n[controller.params]\nnx = {nx}\n'
    assert load(tmp_path, fmu_dir, base.format(nx=32)).controller_params["nx"] == 32.0
    assert load(tmp_path, fmu_dir, base.format(nx=0)).controller_params["nx"] == 0.0
    [problem] = refused(tmp_path, fmu_dir, base.format(nx=-1))
    assert problem.startswith("[controller.params].nx: -1 is outside [0, 32]")


def test_an_irregular_sea_at_its_bounds(tmp_path, fmu_dir):
    sea = '[ship]\nspectrum = "jonswap"\nhs_m = 0.0\ntp_s = 8.0\nheading_deg = 0.0\n'
    sc = load(tmp_path, fmu_dir, RIG + sea + "gamma = 10.0\nseed = 0\nn_components = 1024\n")
    assert sc.ship["heading"] == 0.0 and sc.ship["gamma"] == 10.0
    assert sc.ship["seed"] == 0 and sc.sea["seed"] == 0  # 0 is a seed, not "the default"
    assert sc.ship["n_components"] == 1024 and sc.ship["hs"] == 0.0
    assert sc.sea["gamma_from"] == "given" and sc.sea["heading_deg"] == 0.0
    sea = sea.replace("heading_deg = 0.0", "heading_deg = 359.5")
    sc = load(tmp_path, fmu_dir, RIG + sea + "gamma = 1.0\nn_components = 1\n")
    assert sc.ship["heading"] == pytest.approx(359.5 * math.pi / 180, rel=1e-15)
    assert sc.ship["gamma"] == 1.0 and sc.ship["n_components"] == 1
    assert sc.sea["n_components"] == 1


def test_a_default_gamma_is_the_dnv_rule_and_recorded_as_such(tmp_path, fmu_dir):
    sea = '[ship]\nspectrum = "jonswap"\nhs_m = 4.0\ntp_s = 7.0\nheading_deg = 180.0\n'
    sc = load(tmp_path, fmu_dir, RIG + sea)
    assert sc.ship["gamma"] == 5.0 and sc.sea["gamma"] == 5.0  # Tp / sqrt(Hs) = 3.5 < 3.6
    assert sc.sea["gamma_from"] == "DNV-RP-C205 3.5.5.5"
    assert sc.ship["heading"] == math.pi and sc.sea["spectrum"] == "jonswap"
    assert (sc.sea["hs_m"], sc.sea["tp_s"]) == (4.0, 7.0)


def test_a_raos_file_changes_the_digest_by_its_content(tmp_path, fmu_dir):
    src = REPO / "scenarios" / "raos" / "example_crane_vessel.csv"
    shutil.copy(src, tmp_path / "r.csv")
    text = RIG + ('[ship]\nspectrum = "jonswap"\nhs_m = 2.0\ntp_s = 6.5\nheading_deg = 135.0\n'
                  'raos = "r.csv"\n')  # fmt: skip
    sc = load(tmp_path, fmu_dir, text)
    sha = hashlib.sha256(src.read_bytes()).hexdigest()
    content = {"scenario": tomllib.loads(text), "params_file": None, "raos_sha256": sha}
    digest = hashlib.sha256(json.dumps(content, sort_keys=True, default=str).encode())
    assert sc.sha256 == digest.hexdigest()
    assert sc.sea["raos"] == {"path": str(tmp_path / "r.csv"), "sha256": sha}


def test_a_scenario_without_files_hashes_its_tables_alone(tmp_path, fmu_dir):
    sc = load(tmp_path, fmu_dir, RIG)
    expected = hashlib.sha256(json.dumps(tomllib.loads(RIG), sort_keys=True).encode())
    assert sc.sha256 == expected.hexdigest()


def test_a_name_from_the_file_stem_is_named_as_such(tmp_path, fmu_dir):
    path = tmp_path / "has space.toml"
    path.write_text(RIG)
    with pytest.raises(ScenarioError) as err:
        load_scenario(path, fmu_dir)
    [problem] = err.value.problems
    assert problem.startswith("name (taken from the file name; set `name`): 'has space'")
    path.write_text('name = "ok"\n' + RIG)
    assert load_scenario(path, fmu_dir).name == "ok"


def test_a_paper_link_names_one_of_tables_2_to_5_and_defaults_to_the_uncontrolled_column(
    tmp_path, fmu_dir
):
    for number in (2, 3, 4, 5):
        sc = load(tmp_path, fmu_dir, f"[paper]\ntable = {number}\ncase = 'SS4'\n" + RIG)
        assert sc.paper == {"table": number, "case": "SS4", "column": "without"}
    for number in (1, 6, "'2'"):
        [problem] = refused(tmp_path, fmu_dir, f"[paper]\ntable = {number}\ncase = 'x'\n" + RIG)
        assert problem.startswith("[paper].table: ") and f"got {number}" in problem


def test_the_positioner_sample_time_precedence_and_tolerance(tmp_path, fmu_dir):
    """[controller.params] wins over the params_file, which wins over the FMU's start; the
    tolerance is 1e-9 of a step."""
    (tmp_path / "d.toml").write_text("partial = true\nsample_time = 0.02\n")
    base = RIG + '[controller]\nmode = "positioning"\n'
    sc = load(tmp_path, fmu_dir, base + "[controller.params]\nnx = 1\n")
    assert sc.controller_params == {"nx": 1.0}  # no design file: nothing zeroed
    sc = load(tmp_path, fmu_dir, base + 'params_file = "d.toml"\n[controller.params]\n'
              "sample_time = 0.01\n")  # fmt: skip
    assert sc.controller_params["sample_time"] == 0.01
    [problem] = refused(tmp_path, fmu_dir, base + 'params_file = "d.toml"\n')
    assert problem.startswith("[time].step: 0.01 s differs") and "sample_time 0.02 s" in problem
    [problem] = refused(tmp_path, fmu_dir, base + "[controller.params]\nsample_time = 0.0100001\n")
    assert problem.startswith("[time].step: 0.01 s differs")


def test_a_missing_or_unreadable_file_is_one_problem_naming_it(tmp_path, fmu_dir):
    for missing, why in (
        (tmp_path / "missing.toml", "file not found"),  # nothing there
        (tmp_path, "is a folder, not a file"),  # a directory (read "file not found" before)
    ):
        with pytest.raises(ScenarioError) as err:
            load_scenario(missing, fmu_dir)
        assert (err.value.path, err.value.problems) == (missing, [why])
        assert str(err.value) == f"{missing}: {why}"
    bad = tmp_path / "bad.toml"
    bad.write_text("[time\nstop = 1\n")
    with pytest.raises(ScenarioError) as err:
        load_scenario(str(bad), fmu_dir)
    assert err.value.path == bad
    assert err.value.problems == [
        "not valid TOML: Expected ']' at the end of a table declaration (at line 1, column 6)"
    ]
    bad.write_bytes(b'name = "\xff"\n')
    with pytest.raises(ScenarioError) as err:
        load_scenario(bad, fmu_dir)
    [problem] = err.value.problems
    assert err.value.path == bad
    assert problem == "not valid TOML: not UTF-8 text (invalid start byte at byte 8)"


def test_the_default_fmu_directory_is_build_fmus_under_the_working_directory(
    tmp_path, fmu_dir, monkeypatch
):
    (tmp_path / "build").mkdir()
    (tmp_path / "build" / "fmus").symlink_to(Path(fmu_dir).resolve(), target_is_directory=True)
    path = tmp_path / "s.toml"
    path.write_text(RIG)
    monkeypatch.chdir(tmp_path)
    for sc in (load_scenario(path), parse_scenario(tomllib.loads(RIG), path)):
        assert sc.ship_fmu == Path("build/fmus/ShipMotion.fmu")
        assert sc.controller_fmu == Path("build/fmus/MtapsController.fmu")
    monkeypatch.chdir(tmp_path / "build")  # no build/fmus here
    with pytest.raises(ScenarioError) as err:
        load_scenario(path)
    assert err.value.problems[0].startswith(
        "[ship].fmu: FMU file build/fmus/ShipMotion.fmu not found (build the FMUs: "
    )


def test_a_raos_file_without_the_seas_heading_is_named_at_ship_raos(tmp_path, fmu_dir):
    lines = (REPO / "scenarios" / "raos" / "example_crane_vessel.csv").read_text().splitlines()
    rows = [line for line in lines if not line.startswith("#")]
    head_0 = [rows[0]] + [r for r in rows[1:] if r.split(",")[2] == "0"]  # heading 0 only
    (tmp_path / "one.csv").write_text("\n".join(head_0) + "\n")
    sea = '[ship]\nspectrum = "jonswap"\nhs_m = 2.0\ntp_s = 8.0\nraos = "one.csv"\n'
    assert load(tmp_path, fmu_dir, RIG + sea + "heading_deg = 0.0\n").ship["heading"] == 0.0
    [problem] = refused(tmp_path, fmu_dir, RIG + sea + "heading_deg = 90.0\n")
    assert problem == (
        f"[ship].raos: {tmp_path / 'one.csv'} has RAOs only at heading 0 deg; heading 90 deg "
        "needs RAOs there or at headings around it"
    )


def test_a_positioner_design_file_is_a_whole_design(tmp_path, fmu_dir):
    """The y0/u0/Ac/Bc/Cc entries a design file leaves out are 0, not the deployed design's
    (u0[1] deployed is 15 N)."""
    (tmp_path / "d.toml").write_text(
        'partial = true\nsample_time = 0.01\nnx = 1\n"Ac[1,1]" = -0.5\n'
    )
    text = RIG + '[controller]\nmode = "positioning"\nparams_file = "d.toml"\n'
    params = load(tmp_path, fmu_dir, text).controller_params
    counts: dict[str, int] = {}
    for k in params:
        counts[k.split("[")[0]] = counts.get(k.split("[")[0], 0) + 1
    # MtapsPositioner's slots: y0[16], u0[4], Ac[32,32], Bc[32,20], Cc[4,32]
    assert counts == {"y0": 16, "u0": 4, "Ac": 1024, "Bc": 640, "Cc": 128, "sample_time": 1,
                      "nx": 1}  # fmt: skip
    given = {"Ac[1,1]": -0.5, "sample_time": 0.01, "nx": 1.0}
    assert {k: v for k, v in params.items() if v != 0.0} == given


def test_a_design_files_left_out_entries_are_zeros_in_the_fmus_declared_order(fmu_dir):
    """A positioner design file is a whole design: the y0/u0/Ac/Bc/Cc entries it leaves out
    are 0, listed in MtapsPositioner's declared order (not a set's: that order changed with
    PYTHONHASHSEED, and with it the order of the OSP export's initial values)."""
    from fmpy import read_model_description

    sc = load_scenario(REPO / "scenarios/paper/table2_sea_state_4_positioning.toml", fmu_dir)
    md = read_model_description(str(fmu_dir / "MtapsPositioner.fmu"))
    design = ("y0[", "u0[", "Ac[", "Bc[", "Cc[")
    declared = [v.name for v in md.modelVariables if v.causality == "parameter"]
    declared = [n for n in declared if n.startswith(design)]
    given = tomllib.loads(sc.controller_params_file.read_text())
    zeros = [k for k in sc.controller_params if k.startswith(design) and k not in given]
    assert len(zeros) > 100  # the premise: most of the matrices are left out
    assert all(sc.controller_params[k] == 0.0 for k in zeros)
    assert zeros == [n for n in declared if n not in given]


def test_the_plant_checked_at_load_is_the_one_the_run_builds(fmu_dir):
    """The plant is resolved once: the reader hands the plant it checked to the Scenario
    (nothing builds it again), it is the plant the scenario's fields build, and a
    dataclasses.replace copy with other [plant.params] builds its own."""
    import dataclasses
    import pickle

    from orchestrator.system import build_plant

    sc = load_scenario(REPO / "scenarios/rig/condition_1_sbp_positioning.toml", fmu_dir)
    assert "plant" in vars(sc)
    fresh = build_plant(sc.plant_config, sc.suspension, sc.payload, sc.plant_overrides)
    assert pickle.dumps(sc.plant) == pickle.dumps(fresh)
    longer = sc.plant.hoist.length + 0.1
    copy = dataclasses.replace(sc, plant_overrides={"hoist.length": longer})
    assert "plant" not in vars(copy)
    assert copy.plant.hoist.length == longer != sc.plant.hoist.length


# ---- hostile params_files: bounded messages, regular files, whole designs ----------------------

POSITIONING = RIG + '[controller]\nmode = "positioning"\nparams_file = "d.toml"\n'
DESIGN = REPO / "scenarios/designs/table4_condition_1/controller_params.toml"


def test_unknown_params_file_names_are_listed_boundedly(tmp_path, fmu_dir):
    """2000 names the positioner does not have: 20 listed, the rest counted, and no list of
    its 1827 parameters in any of them (each listed all 1827 before: 38 MB of stderr for
    2000 keys); a near miss still gets its did-you-mean."""
    keys = "".join(f'"zz_{i}" = 1.0\n' for i in range(2000))
    (tmp_path / "d.toml").write_text("partial = true\n" + keys + '"Ac[1,1" = 1.0\n')
    found = refused(tmp_path, fmu_dir, POSITIONING)
    where = f"[controller].params_file: {tmp_path / 'd.toml'}: "
    assert len(found) == 21 and sum(map(len, found)) < 5000, (len(found), found[:2])
    assert found[0] == (
        where + "zz_0: MtapsPositioner has no such parameter (MtapsPositioner has 1827 "
        "parameters, none of them close)"
    )
    assert found[-1] == where + "... and 1981 more names MtapsPositioner has no parameter of"
    (tmp_path / "d.toml").write_text('partial = true\n"Ac[1,1" = 1.0\n')
    [problem] = refused(tmp_path, fmu_dir, POSITIONING)
    assert problem.endswith("has no such parameter (did you mean 'Ac[1,1]'?)")


def test_a_params_file_key_or_value_is_shown_on_one_bounded_line(tmp_path, fmu_dir):
    (tmp_path / "p.toml").write_text('"a\\nb" = 1.0\nlong = "' + "x" * 100_000 + '"\n')
    found = refused(tmp_path, fmu_dir, RIG + '[controller]\nparams_file = "p.toml"\n')
    assert len(found) == 2 and all("\n" not in p and len(p) < 1000 for p in found), found
    assert "'a\\nb': MtapsController has no such parameter" in found[1]
    assert found[0].endswith(": long: must be a finite number, got '" + "x" * 99 + "...")


def test_a_params_file_must_be_a_small_regular_file(tmp_path, fmu_dir):
    """A FIFO, a device, a folder, a file over 1 MiB, more than 10 000 entries, TOML nested
    past the parser's recursion: one problem each, naming the file (a FIFO and /dev/zero
    read as "not found" before, an oversized or deep file was read whole or crashed)."""
    import os

    from orchestrator.scenario.reader import MAX_PARAMS_FILE_BYTES, MAX_PARAMS_FILE_KEYS

    scenario = RIG + '[controller]\nparams_file = "{name}"\n'
    os.mkfifo(tmp_path / "fifo.toml")
    (tmp_path / "zero.toml").symlink_to("/dev/zero")
    (tmp_path / "dir.toml").mkdir()
    (tmp_path / "big.toml").write_text("K = 1.0\n" + "#" * MAX_PARAMS_FILE_BYTES + "\n")
    (tmp_path / "many.toml").write_text(
        "".join(f"k{i} = 1\n" for i in range(MAX_PARAMS_FILE_KEYS + 1))
    )
    (tmp_path / "deep.toml").write_text("K = " + "[" * 100_000 + "\n")
    expected = {
        "fifo.toml": ": not a regular file (a FIFO, socket or device is not read)",
        "zero.toml": ": not a regular file (a FIFO, socket or device is not read)",
        "dir.toml": ": is a folder, not a file",
        "big.toml": ": larger than the 1 MiB allowed",
        "many.toml": ": 10001 entries, more than the 10000 a parameter file may hold",
        "deep.toml": " is not valid TOML: nested too deeply",
    }
    for name, tail in expected.items():
        [problem] = refused(tmp_path, fmu_dir, scenario.format(name=name))
        assert problem == f"[controller].params_file: {tmp_path / name}{tail}", problem


def test_an_empty_or_cut_positioner_design_is_refused_unless_it_says_partial(tmp_path, fmu_dir):
    """An empty design file ran an all-zero design (u0 = 0: every command at its band's low
    edge) with status OK; one without some of the entries design-controller writes is
    refused naming them, unless the file says `partial = true` (then the left-out y0/u0/Ac/
    Bc/Cc are 0, as documented) or [controller.params] gives them."""
    (tmp_path / "d.toml").write_text("")
    [problem] = refused(tmp_path, fmu_dir, POSITIONING)
    assert problem == (
        f"[controller].params_file: {tmp_path / 'd.toml'}: a positioner design without F_s_1, "
        "F_s_2, F_s_3, F_s_4, delta_1, delta_2 and 24 more of the entries `mtaps "
        "design-controller` writes (left out, u0 and y0 run as 0): give them, or write "
        "`partial = true` in the file"
    )
    lines = DESIGN.read_text().splitlines()
    cut = [line for line in lines if not line.startswith(('"u0[', '"y0[16]'))]
    (tmp_path / "d.toml").write_text("\n".join(cut) + "\n")
    [problem] = refused(tmp_path, fmu_dir, POSITIONING)
    assert "a positioner design without y0[16], u0[1], u0[2], u0[3], u0[4] of the" in problem
    given = '[controller.params]\n"y0[16]" = 1.0\n' + "".join(
        f'"u0[{j}]" = 20.0\n' for j in range(1, 5)
    )
    assert load(tmp_path, fmu_dir, POSITIONING + given).controller_params["u0[4]"] == 20.0
    (tmp_path / "d.toml").write_text("partial = true\n" + "\n".join(cut) + "\n")
    sc = load(tmp_path, fmu_dir, POSITIONING)
    assert sc.controller_params["u0[1]"] == 0.0 and "partial" not in sc.controller_params
    (tmp_path / "d.toml").write_text("partial = 1\n")
    [problem] = refused(tmp_path, fmu_dir, POSITIONING)
    assert (
        problem
        == f"[controller].params_file: {tmp_path / 'd.toml'}: partial: must be true or false, got 1"
    )


def test_a_design_that_design_controller_writes_loads_unchanged(tmp_path, fmu_dir):
    """params_toml (what `mtaps design-controller` writes) of a whole design: accepted as it
    is, its values merged exactly and its digest as before (no `partial` key needed)."""
    from orchestrator.control.design import params_toml

    values = tomllib.loads(DESIGN.read_text())
    (tmp_path / "d.toml").write_text(params_toml(values, "a design"))
    sc = load(tmp_path, fmu_dir, POSITIONING)
    assert {k: sc.controller_params[k] for k in values} == {k: float(v) for k, v in values.items()}
    raw = tomllib.loads((tmp_path / "s.toml").read_text())
    content = {"scenario": raw, "params_file": {k: float(v) for k, v in values.items()}}
    digest = hashlib.sha256(json.dumps(content, sort_keys=True, default=str).encode())
    assert sc.sha256 == digest.hexdigest()
