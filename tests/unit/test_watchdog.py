"""The gateway's watchdog decision (gateway.watchdog.Watchdog) on its own: heartbeat, input
checks, the safe state, the recovering cycles, the hand-back ramp and the overrun bit."""

from __future__ import annotations

import math

import pytest

from gateway.regmap import Register
from gateway.watchdog import FAULT_BITS, OutputSpec, Watchdog, describe_fault

B = FAULT_BITS
H = 0.01  # a 100 Hz gateway
F_S, DELTA = 30.0, 15.0
INPUTS = [
    Register("theta1", 2, min=-0.5, max=0.5),
    Register("tension_meas_1", 4, min=-5.0, max=200.0),
]
SPECS = [
    OutputSpec(Register("tension_cmd_1", 102), F_S - DELTA, F_S + DELTA, F_S),
    OutputSpec(Register("tension_cmd_2", 104), 13.0, 37.0, 25.0),
]
GOOD = {"theta1": 0.1, "tension_meas_1": 30.0}


def out(c1: float, c2: float, fault: float = 0.0) -> dict[str, float]:
    return {"tension_cmd_1": c1, "tension_cmd_2": c2, "fault": fault}


class Clock:
    """Drives a watchdog cycle by cycle, with the PLC heartbeat moving every cycle."""

    def __init__(self, wd: Watchdog) -> None:
        self.wd, self.k, self.beat = wd, 0, 0

    def cycle(
        self,
        values: dict[str, float] | None = GOOD,
        fmu: dict[str, float] | None = None,
        beat_moves: bool = True,
        extra: int = 0,
        fmu_ok: bool = True,
        overrun: bool = False,
    ) -> tuple[int, list[float]]:
        self.k += 1
        if beat_moves:
            self.beat += 1
        t = self.k * H
        bits = self.wd.check(t, values, None if values is None else self.beat, fmu_ok, extra)
        stepped = fmu if fmu is not None else out(40.0, 20.0)
        return self.wd.decide(t, bits, stepped if bits == 0 else None, overrun)


def healthy_run(clock: Clock, n: int, fmu: dict[str, float] | None = None) -> list:
    return [clock.cycle(fmu=fmu) for _ in range(n)]


def watchdog(handback_s: float = 0.1, recover: int = 3) -> Watchdog:
    return Watchdog(INPUTS, SPECS, heartbeat_timeout=0.05, recover_cycles=recover,
                    handback_s=handback_s)  # fmt: skip


def test_start_is_stale_until_the_heartbeat_moves_then_recovers():
    wd = watchdog(handback_s=0.0)
    clock = Clock(wd)
    bits, cmds = clock.cycle()
    assert bits & B["heartbeat_stale"] and cmds == [F_S, 25.0]  # never seen it move
    bits, _ = clock.cycle()  # it moved: healthy, first of the recovering cycles
    assert bits == B["recovering"]
    assert [clock.cycle()[0] for _ in range(2)] == [B["recovering"]] * 2
    assert clock.cycle() == (0, [40.0, 20.0])  # no ramp: the FMU's commands at once


def test_heartbeat_stale_after_its_timeout_and_a_new_connection_must_see_it_move():
    wd = watchdog()
    clock = Clock(wd)
    healthy_run(clock, 20)
    stale = [clock.cycle(beat_moves=False)[0] for _ in range(8)]
    # unchanged for 50 ms: cycles 1-5 still within the timeout, stale from the 6th on
    assert [bool(b & B["heartbeat_stale"]) for b in stale] == [False] * 5 + [True] * 3
    assert all(b == 0 or b == B["heartbeat_stale"] for b in stale)
    healthy_run(clock, 20)
    wd.new_connection()
    bits, _ = clock.cycle(beat_moves=True)  # first value on the new connection: not a move
    assert bits == 0
    stale = [clock.cycle(beat_moves=False)[0] for _ in range(6)]
    assert stale[-1] & B["heartbeat_stale"]


@pytest.mark.parametrize(
    ("values", "bit"),
    [
        ({"theta1": 0.6, "tension_meas_1": 30.0}, "input_out_of_range"),
        ({"theta1": 0.1, "tension_meas_1": -6.0}, "input_out_of_range"),
        ({"theta1": math.nan, "tension_meas_1": 30.0}, "non_finite_input"),
        ({"theta1": 0.1, "tension_meas_1": math.inf}, "non_finite_input"),
        ({"theta1": 0.1}, "non_finite_input"),  # a missing input is no measurement
        (None, "read_failed"),
    ],
)
def test_bad_reading_gives_the_safe_state_in_the_same_cycle(values, bit):
    wd = watchdog()
    clock = Clock(wd)
    healthy_run(clock, 30)
    bits, cmds = clock.cycle(values=values)
    assert bits == B[bit]
    assert cmds == [F_S, 25.0]


def test_recovering_cycles_are_counted_and_restart_on_a_new_fault():
    wd = watchdog(handback_s=0.0, recover=3)
    clock = Clock(wd)
    healthy_run(clock, 10)
    assert clock.cycle(values=None)[0] == B["read_failed"]
    seq = [clock.cycle()[0] for _ in range(2)]
    assert seq == [B["recovering"]] * 2
    assert clock.cycle(values=None)[0] == B["read_failed"]  # a new fault: count again
    seq = [clock.cycle() for _ in range(4)]
    assert [b for b, _ in seq] == [B["recovering"]] * 3 + [0]
    assert all(c == [F_S, 25.0] for _, c in seq[:3]) and seq[3][1] == [40.0, 20.0]


@pytest.mark.parametrize(
    ("bit", "kw"),
    [
        ("write_failed", {"extra": B["write_failed"]}),
        ("fmu_error", {"fmu_ok": False}),
    ],
)
def test_loop_reported_faults_give_the_safe_state(bit, kw):
    wd = watchdog()
    clock = Clock(wd)
    healthy_run(clock, 30)
    bits, cmds = clock.cycle(**kw)
    assert bits == B[bit] and cmds == [F_S, 25.0]
    assert clock.cycle()[0] == B["recovering"]


def test_fmu_outputs_checked():
    wd = watchdog()
    clock = Clock(wd)
    healthy_run(clock, 30)
    assert clock.cycle(fmu=out(math.nan, 20.0)) == (B["non_finite_output"], [F_S, 25.0])
    healthy_run(clock, 30)
    assert clock.cycle(fmu=out(40.0, 20.0, fault=1.0)) == (B["fmu_fault"], [F_S, 25.0])
    healthy_run(clock, 30)
    bits = wd.check(1.0e3, GOOD, 10**6, True)  # a step that failed: no outputs
    assert wd.decide(1.0e3, bits, None) == (B["fmu_error"], [F_S, 25.0])


def test_hand_back_ramps_from_the_safe_value_to_the_law_within_the_bands():
    """After a read failure: 3 recovering cycles at F_s, then a linear ramp over 0.1 s (10
    cycles) to the FMU's commands, with fault 0; commands beyond the band are clamped first,
    so every ramp value stays in the band."""
    wd = watchdog(handback_s=0.1)
    clock = Clock(wd)
    healthy_run(clock, 30)
    clock.cycle(values=None)
    law = out(60.0, 13.5)  # cmd 1 beyond F_s + delta = 45: clamped to 45
    seq = healthy_run(clock, 3 + 12, fmu=law)
    assert [b for b, _ in seq[:3]] == [B["recovering"]] * 3
    ramp = [c for b, c in seq[3:]]
    assert all(b == 0 for b, _ in seq[3:])
    c1 = [c[0] for c in ramp]
    c2 = [c[1] for c in ramp]
    # w = 1/10, 2/10, ... from the last safe cycle; then the law (clamped)
    assert c1[:10] == pytest.approx([F_S + (45.0 - F_S) * i / 10 for i in range(1, 11)])
    assert c2[:10] == pytest.approx([25.0 + (13.5 - 25.0) * i / 10 for i in range(1, 11)])
    assert c1[10:] == [45.0, 45.0] and c2[10:] == [13.5, 13.5]
    assert all(SPECS[0].lo <= v <= SPECS[0].hi for v in c1)
    assert all(SPECS[1].lo <= v <= SPECS[1].hi for v in c2)
    steps = [abs(b - a) for a, b in zip([F_S, *c1], c1, strict=False)]
    assert max(steps) == pytest.approx((45.0 - F_S) / 10)  # no jump larger than one ramp step
    assert wd.handbacks == 2  # the start, and this episode
    assert wd.weight == 1.0


def test_fault_during_the_ramp_gives_the_safe_state_and_a_new_ramp_from_it():
    wd = watchdog(handback_s=0.1)
    clock = Clock(wd)
    healthy_run(clock, 30)
    clock.cycle(values=None)
    healthy_run(clock, 3 + 4)  # recovering, then 4 ramp cycles
    assert 0.0 < wd.weight < 1.0
    assert clock.cycle(extra=B["write_failed"]) == (B["write_failed"], [F_S, 25.0])
    seq = healthy_run(clock, 4)
    assert [b for b, _ in seq] == [B["recovering"]] * 3 + [0]
    assert seq[3][1] == pytest.approx([F_S + 0.1 * (40.0 - F_S), 25.0 + 0.1 * (20.0 - 25.0)])


def test_no_second_ramp_after_the_fmus_own_fault():
    """The FMU's own fault output: the FMU commands F_s and ramps back to its law itself, so
    the gateway hands back without a ramp of its own; any gateway-side fault in the same
    episode brings the ramp back."""
    wd = watchdog(handback_s=0.1)
    clock = Clock(wd)
    healthy_run(clock, 30)
    n = wd.handbacks
    clock.cycle(fmu=out(40.0, 20.0, fault=1.0))
    seq = healthy_run(clock, 4, fmu=out(31.0, 24.0))  # the FMU's own ramp, near F_s
    assert [b for b, _ in seq] == [B["recovering"]] * 3 + [0]
    assert seq[3][1] == [31.0, 24.0] and wd.handbacks == n
    clock.cycle(fmu=out(40.0, 20.0, fault=1.0))
    clock.cycle(values=None)
    seq = healthy_run(clock, 4)
    assert wd.handbacks == n + 1 and seq[3][1] != [40.0, 20.0]


def test_overrun_is_a_warning_bit_that_commands_nothing():
    """The overrun bit is written with the cycle's commands: the FMU still steps (an overrun
    passed to `check` as an extra bit is ignored there), the commands are the FMU's (or the
    safe state's, if there is also a fault), no recovering cycles or hand-back follow."""
    from gateway.watchdog import WARNINGS

    wd = watchdog(handback_s=0.1)
    clock = Clock(wd)
    healthy_run(clock, 30)
    n = wd.handbacks
    assert wd.check(1.0, GOOD, 10**6, True, extra=B["overrun"]) == 0
    assert clock.cycle(overrun=True) == (B["overrun"], [40.0, 20.0])
    assert clock.cycle() == (0, [40.0, 20.0]) and wd.handbacks == n
    bits, cmds = clock.cycle(values=None, overrun=True)
    assert bits == B["read_failed"] | B["overrun"] and cmds == [F_S, 25.0]
    assert bits & ~WARNINGS and WARNINGS == B["overrun"]


def test_describe_overrun():
    assert describe_fault(B["overrun"] | B["read_failed"]) == "read_failed+overrun"
    # the fault register (uint16, or int16 at most 0x7FFF) holds every bit
    assert sum(FAULT_BITS.values()) <= 0x7FFF


def test_negative_handback_refused():
    with pytest.raises(ValueError, match="handback_s"):
        watchdog(handback_s=-1.0)


def test_a_healthy_out_of_band_command_is_clamped_and_counted():
    """The gateway's own clamp, with no fault: an FMU commanding beyond its band (one whose
    own clamp is broken) is written at the band edge and counted; commands inside pass as they
    are. Only the clamp stands between such an FMU and the winch."""
    wd = watchdog(handback_s=0.0)
    clock = Clock(wd)
    healthy_run(clock, 30)  # past the start-up hand-back
    before = wd.clamped
    assert clock.cycle(fmu=out(40.0, 20.0)) == (0, [40.0, 20.0])  # in band: as commanded
    assert wd.clamped == before
    assert clock.cycle(fmu=out(1000.0, -50.0)) == (0, [F_S + DELTA, 13.0])  # both edges
    assert clock.cycle(fmu=out(-1.0e9, 37.0)) == (0, [F_S - DELTA, 37.0])  # the edge itself
    assert wd.clamped == before + 3


def test_describe_healthy_and_a_single_bit():
    assert describe_fault(0) == "healthy"
    assert describe_fault(B["fmu_fault"]) == "fmu_fault"


def test_defaults_hold_three_cycles_then_ramp_over_two_seconds():
    """Watchdog's defaults (LoopConfig's too): 3 recovering cycles, a 2 s hand-back ramp; a
    fresh watchdog has counted nothing."""
    wd = Watchdog(INPUTS, SPECS, heartbeat_timeout=0.05)
    assert (wd.clamped, wd.handbacks, wd.weight) == (0, 0, 0.0)  # nothing of the FMU's yet
    clock = Clock(wd)
    healthy_run(clock, 30)  # start-up ramp under way
    clock.cycle(values=None)
    seq = healthy_run(clock, 5)
    assert [b for b, _ in seq] == [B["recovering"]] * 3 + [0, 0]
    # w = 1/200, 2/200 of the way from F_s to 40 N: a 2 s ramp at 100 Hz
    assert [c[0] for _, c in seq[3:]] == pytest.approx([F_S + 10.0 / 200, F_S + 20.0 / 200])
    assert wd.clamped == 0


def test_the_start_is_a_hand_back_from_the_safe_state():
    """With no heartbeat watch (timeout infinite) the first cycle is healthy: it still starts
    with `recover_cycles` in the safe state, then the ramp from F_s; with recover_cycles = 0
    the ramp starts at the first commanding cycle itself (weight 0 there, the safe command)."""
    wd = Watchdog(INPUTS, SPECS, heartbeat_timeout=math.inf, recover_cycles=2, handback_s=0.0)
    clock = Clock(wd)
    seq = healthy_run(clock, 3)
    assert seq == [(B["recovering"], [F_S, 25.0])] * 2 + [(0, [40.0, 20.0])]
    wd = Watchdog(INPUTS, SPECS, heartbeat_timeout=math.inf, recover_cycles=0, handback_s=0.1)
    clock = Clock(wd)
    seq = healthy_run(clock, 3)
    assert [b for b, _ in seq] == [0, 0, 0]
    assert [c[0] for _, c in seq] == pytest.approx([F_S, F_S + 1.0, F_S + 2.0])
    assert wd.handbacks == 1


def test_a_reconnect_is_no_heartbeat():
    """After new_connection the first heartbeat value read is not a move: a PLC whose counter
    stands still across the reconnect goes stale when it would have without it."""
    wd = watchdog()
    clock = Clock(wd)
    healthy_run(clock, 20)
    wd.new_connection()
    stale = [clock.cycle(beat_moves=False)[0] for _ in range(6)]
    assert [bool(b & B["heartbeat_stale"]) for b in stale] == [False] * 5 + [True]


def test_heartbeat_stale_only_after_more_than_its_timeout():
    """Unchanged for exactly the timeout is not stale yet (binary-exact times)."""
    wd = Watchdog(INPUTS, SPECS, heartbeat_timeout=0.5)
    wd.check(0.5, GOOD, 1, True)
    wd.check(1.0, GOOD, 2, True)  # the move, at 1.0
    assert wd.check(1.5, GOOD, 2, True) == 0
    assert wd.check(1.75, GOOD, 2, True) == B["heartbeat_stale"]


def test_a_read_missing_either_half_failed():
    wd = watchdog()
    Clock(wd).cycle()
    assert wd.check(1.0, None, 7, True) == B["read_failed"]
    assert wd.check(1.0, GOOD, None, True) == B["read_failed"]


def test_input_at_its_range_limits_is_in_range():
    wd = watchdog()
    clock = Clock(wd)
    healthy_run(clock, 30)
    for theta1 in (-0.5, 0.5):
        assert clock.cycle(values={"theta1": theta1, "tension_meas_1": 200.0})[0] == 0
    assert clock.cycle(values={"theta1": 0.1, "tension_meas_1": -5.0})[0] == 0


@pytest.mark.parametrize(
    ("kw", "bits"),
    [
        ({"values": None, "extra": B["write_failed"]}, B["read_failed"] | B["write_failed"]),
        ({"beat_moves": False, "extra": B["write_failed"]}, "stale+write"),
        (
            {"values": {"theta1": 0.6, "tension_meas_1": math.nan}},
            B["input_out_of_range"] | B["non_finite_input"],
        ),
        (
            {"values": {"theta1": math.nan, "tension_meas_1": 1.0e3}},
            B["input_out_of_range"] | B["non_finite_input"],
        ),
        ({"values": None, "fmu_ok": False}, B["read_failed"] | B["fmu_error"]),
    ],
)
def test_every_fault_of_a_cycle_is_reported_together(kw, bits):
    """Several faults in one cycle: every one of their bits, none hiding another."""
    wd = watchdog()
    clock = Clock(wd)
    healthy_run(clock, 30)
    if bits == "stale+write":
        for _ in range(5):
            clock.cycle(beat_moves=False)
        bits = B["heartbeat_stale"] | B["write_failed"]
    got, cmds = clock.cycle(**kw)
    assert got == bits, describe_fault(got)
    assert cmds == [F_S, 25.0]


def test_fmu_outputs_checked_together_and_by_name():
    """An FMU fault with a non-finite command raises both bits; a command the FMU did not
    return is non-finite; an FMU with no fault output at all is healthy."""
    wd = watchdog(handback_s=0.0)
    clock = Clock(wd)
    healthy_run(clock, 30)
    both = B["fmu_fault"] | B["non_finite_output"]
    assert clock.cycle(fmu=out(math.inf, 20.0, fault=1.0)) == (both, [F_S, 25.0])
    healthy_run(clock, 5)
    assert clock.cycle(fmu={"tension_cmd_1": 40.0, "fault": 0.0}) == (
        B["non_finite_output"],
        [F_S, 25.0],
    )
    healthy_run(clock, 5)
    assert clock.cycle(fmu={"tension_cmd_1": 40.0, "tension_cmd_2": 20.0}) == (0, [40.0, 20.0])


def test_an_episode_ramps_if_any_of_its_faults_was_the_gateways():
    """A read failure then the FMU's own fault in the same episode: the gateway-side cause
    still brings the hand-back ramp (the episode's causes add up, the last does not decide)."""
    wd = watchdog(handback_s=0.1)
    clock = Clock(wd)
    healthy_run(clock, 30)
    n = wd.handbacks
    clock.cycle(values=None)
    clock.cycle(fmu=out(40.0, 20.0, fault=1.0))
    seq = healthy_run(clock, 4)
    assert wd.handbacks == n + 1
    assert seq[3][1] == pytest.approx([F_S + 0.1 * (40.0 - F_S), 25.0 + 0.1 * (20.0 - 25.0)])


def test_weight_is_zero_while_the_safe_state_holds():
    """`weight` (the log's handback column): 0 in a fault and the recovering cycles that
    follow, even when the fault cuts a ramp short."""
    wd = watchdog(handback_s=0.1)
    clock = Clock(wd)
    healthy_run(clock, 30)
    clock.cycle(values=None)
    healthy_run(clock, 3 + 4)
    assert 0.0 < wd.weight < 1.0
    clock.cycle(values=None)
    assert wd.weight == 0.0
    clock.cycle()
    assert wd.weight == 0.0
