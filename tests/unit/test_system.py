"""orchestrator.system: the system's one description agrees with the ports, the FMU specs and
the components it builds; components misused before set-up fail alike."""

from __future__ import annotations

from pathlib import Path

import pytest

from exudyn_model.configs import CONFIGS
from fmus.spec import load_spec
from orchestrator import signals, system
from orchestrator.component import BufferedComponent, StepError
from orchestrator.fmu import FmuComponent

REPO = Path(__file__).resolve().parents[2]


def test_the_bands_are_the_controller_fmus_start_values():
    starts = {v.name: v.start for v in load_spec(system.CONTROLLER_SPEC).variables}
    bands = system.rig_bands()
    assert bands == ((30.0, 15.0), (25.0, 12.0), (25.0, 12.0), (30.0, 15.0))
    for j, (fs, dl) in zip(signals.TAGLINES, bands, strict=True):
        assert (starts[f"F_s_{j}"], starts[f"delta_{j}"]) == (fs, dl)
    p = system.default_controller_params(CONFIGS["rig"]())
    assert [(p[f"F_s_{j}"], p[f"delta_{j}"]) for j in signals.TAGLINES] == list(bands)


def test_the_default_wiring_uses_declared_crane_ports_and_signal_names():
    for source, target in system.DEFAULT_WIRING:
        for signal, ports in ((source, system.CRANE_OUTPUTS), (target, system.CRANE_INPUTS)):
            comp, _, port = signal.partition(".")
            assert comp in system.COMPONENTS
            if comp == "crane":
                assert port in ports, signal
    assert set(signals.SENSED) <= set(system.CRANE_OUTPUTS)
    assert set(signals.SHIP_MOTION) | set(signals.TENSION_CMDS) <= set(system.CRANE_INPUTS)
    assert set(signals.IMU) <= set(signals.SHIP_MOTION)


def test_every_mode_has_a_controller_fmu():
    assert set(system.CONTROLLER_FMUS) == set(system.MODES)
    assert system.POSITIONING in system.MODES


def test_gain_rule_is_reapplied_to_narrowed_bands_unless_k_or_b_given():
    p = CONFIGS["rig"]()
    narrowed = system.controller_params(p, {"delta_1": 5.0})
    assert (narrowed["K"], narrowed["B"]) == system.design_gains(5.0, p.hoist.length, p.gravity)
    assert system.controller_params(p, {"delta_1": 5.0, "B": 1.0})["B"] == 1.0


def test_build_system_and_execute_on_a_paper_scenario(fmu_dir: Path):
    from orchestrator.run import Recorder, execute
    from orchestrator.scenario.reader import load_scenario

    sc = load_scenario(REPO / "scenarios/paper/table2_sea_state_5_mtaps.toml", fmu_dir)
    built = system.build_system(sc)
    assert [c.name for c in built.components] == list(system.COMPONENTS)
    assert all(isinstance(c, BufferedComponent) for c in built.components)
    assert built.params["crane"]["tension_0_1"] == built.params["controller"]["F_s_1"]
    recorder = Recorder(5)
    done = execute(built, 5, [recorder])
    assert done.error is None and done.steps_done == 5 and recorder.rows == 6
    assert set(done.fmu_sha256) == {sc.ship_fmu.name, sc.controller_fmu.name}


@pytest.mark.parametrize(
    ("call", "method"),
    [
        (lambda c: c.do_step(0.0, 0.01), "do_step"),
        (lambda c: c.get_outputs(), "get_outputs"),
        (lambda c: c.input_buffers(), "input_buffers"),
        (lambda c: c.output_buffers(), "output_buffers"),
        (lambda c: c.set_parameter("roll_amplitude", 0.1), "set_parameter"),
    ],
)
def test_an_fmu_component_used_before_setup_raises_a_step_error(ship_fmu: Path, call, method):
    comp = FmuComponent(ship_fmu, "ship")
    try:
        assert isinstance(comp, BufferedComponent)
        with pytest.raises(StepError, match=f"ship: .*{method} before setup"):
            call(comp)
        comp.set_inputs({})  # inputs before set-up are allowed: they apply at set-up
    finally:
        comp.terminate()


def test_the_rig_files_bands_are_the_controllers_own():
    """The rig's bands have one home, MtapsController's variables.toml start values
    (system.rig_bands); the shipped rig file states them for the validator (an input a user
    writes for their own rig) and must not drift from them."""
    from gateway.validation.rigfile import DEFAULT_RIG, load_rig
    from orchestrator.system import rig_bands

    rig = load_rig(DEFAULT_RIG)
    assert tuple(rig.band(j) for j in range(4)) == tuple((f - d, f + d) for f, d in rig_bands())
