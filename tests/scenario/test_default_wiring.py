"""The default wiring adapts to the FMUs a scenario names: a ship FMU with roll and pitch only
(a user's own, or one built before heave) leaves the crane's heave at 0 instead of failing,
and the positioner's missing hoist_length input is left out; everything else is wired."""

from __future__ import annotations

from orchestrator.scenario.ports import ComponentPorts, KnownPorts
from orchestrator.scenario.reader import _connections
from orchestrator.signals import HEAVE, IMU, SHIP_MOTION
from orchestrator.system import DEFAULT_WIRING


def ports(ship_outputs: set[str], controller_inputs: set[str]) -> KnownPorts:
    controller_outputs = {f"tension_cmd_{j}" for j in range(1, 5)}
    return KnownPorts(
        ship=ComponentPorts("ShipMotion", frozenset(), frozenset(ship_outputs)),
        controller=ComponentPorts(
            "MtapsController", frozenset(controller_inputs), frozenset(controller_outputs)
        ),
    )


CONTROLLER_INPUTS = {t.partition(".")[2] for _, t in DEFAULT_WIRING if t.startswith("controller.")}


def wired(ship_outputs: set[str], controller_inputs: set[str]) -> tuple[set[str], list[str]]:
    problems: list[str] = []
    conns = _connections([], problems, ports(ship_outputs, controller_inputs), taglines=True)
    return {f"{c.source}->{c.target}" for c in conns}, problems


def test_a_ship_with_heave_drives_the_crane_heave():
    conns, problems = wired(set(SHIP_MOTION), CONTROLLER_INPUTS)
    assert problems == []
    assert {f"ship.{h}->crane.{h}" for h in HEAVE} <= conns
    assert len(conns) == len(DEFAULT_WIRING)


def test_a_roll_pitch_only_ship_leaves_heave_unconnected_and_the_rest_wired():
    roll_pitch = set(SHIP_MOTION) - set(HEAVE)
    conns, problems = wired(roll_pitch, CONTROLLER_INPUTS)
    assert problems == []
    assert not any(c.startswith(f"ship.{h}->") for c in conns for h in HEAVE)
    assert {f"ship.{s}->crane.{s}" for s in roll_pitch} <= conns
    assert {f"ship.{s}->controller.{s}" for s in IMU} <= conns
    assert len(conns) == len(DEFAULT_WIRING) - len(HEAVE)


def test_an_explicit_heave_connection_to_a_ship_without_it_is_still_an_error():
    problems: list[str] = []
    roll_pitch = set(SHIP_MOTION) - set(HEAVE)
    items = [{"source": "ship.heave", "target": "crane.heave"}]
    _connections(items, problems, ports(roll_pitch, CONTROLLER_INPUTS), taglines=True)
    assert len(problems) == 1 and "ship.heave" in problems[0]


def test_the_positioner_lacks_hoist_length_and_that_link_is_left_out():
    conns, problems = wired(set(SHIP_MOTION), CONTROLLER_INPUTS - {"hoist_length"})
    assert problems == []
    assert "crane.hoist_length->controller.hoist_length" not in conns
