"""Metrics on synthetic signals with known answers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from exudyn_model.crane import crane_attitude, swing_vector
from orchestrator import metrics as m


def test_sine_amplitude_rms_and_offset_is_not_swing():
    t = np.linspace(0, 60, 60001)
    x = np.radians(3.0) * np.sin(2 * np.pi * t / 6.0)
    stats = m.angle_stats_deg(x)
    assert stats["amplitude"] == pytest.approx(3.0, abs=1e-6)
    assert stats["max_abs"] == pytest.approx(3.0, abs=1e-6)
    assert stats["rms"] == pytest.approx(3.0 / math.sqrt(2), rel=1e-4)
    shifted = m.angle_stats_deg(x + math.radians(5.0))  # steady offset of 5 deg
    assert shifted["amplitude"] == pytest.approx(3.0, abs=1e-6)
    assert shifted["max_abs"] == pytest.approx(8.0, abs=1e-6)


def test_sine_plus_offset_every_statistic_exact():
    """x = 5 + 3 sin(2 pi t / 6) deg over ten whole periods (end point left out, so the
    samples cover each period uniformly): amplitude 3, mean 5, max_abs 8,
    rms about the target 0 = sqrt(5^2 + 3^2 / 2)."""
    t = np.arange(60000) * 1e-3  # 0 .. 59.999 s, 1 ms
    x = np.radians(5.0 + 3.0 * np.sin(2 * np.pi * t / 6.0))
    stats = m.angle_stats_deg(x)
    assert set(stats) == {"amplitude", "mean", "max_abs", "rms"}
    assert stats["amplitude"] == pytest.approx(3.0, abs=1e-9)
    assert stats["mean"] == pytest.approx(5.0, abs=1e-9)
    assert stats["max_abs"] == pytest.approx(8.0, abs=1e-9)
    assert stats["rms"] == pytest.approx(math.sqrt(25.0 + 4.5), abs=1e-9)
    neg = m.angle_stats_deg(-x)  # an offset to the other side: mean -5, max_abs still 8
    assert (neg["mean"], neg["max_abs"]) == pytest.approx((-5.0, 8.0), abs=1e-9)


def _plumb_in_crane_frame(roll: float, pitch: float, slew: float) -> tuple[float, float]:
    """Crane-frame Eq. 10 angles of a rope hanging plumb in the inertial frame."""
    v = crane_attitude(roll, pitch, slew).T @ np.array([0.0, 0.0, -1.0])
    return math.atan2(v[0], -v[2]), math.asin(-v[1])


def test_rolled_crane_plumb_rope_is_zero_against_a_non_tilting_vertical():
    """Crane rolled by r, rope plumb in the world. Eq. 10: swing_vector = [cos psi sin theta,
    -sin psi, -cos psi cos theta] in the crane frame, so +psi leans toward the crane's -y. The
    roll Rx(r) tips the crane's -z toward the world's +y, so a plumb rope leans toward the
    crane's -y: psi = +r, theta = 0 (slew 0). With the crane slewed by 90 deg its x is the
    world's y, and the same rope reads theta = -r, psi = 0. Inertial angles: 0 in both."""
    r = math.radians(4.0)
    for slew, expected in ((0.0, (0.0, r)), (math.pi / 2, (-r, 0.0))):
        theta_c, psi_c = _plumb_in_crane_frame(r, 0.0, slew)
        assert (theta_c, psi_c) == pytest.approx(expected, abs=1e-12)
        np.testing.assert_allclose(swing_vector(theta_c, psi_c) @ crane_attitude(r, 0, slew).T,
                                   [0.0, 0.0, -1.0], atol=1e-12)  # fmt: skip
        th, ps = m.inertial_angles(
            np.array([theta_c]), np.array([psi_c]), np.array([r]), np.array([0.0]), slew
        )
        assert (th[0], ps[0]) == pytest.approx((0.0, 0.0), abs=1e-12)


def test_pitched_crane_and_a_rope_fixed_in_the_crane_frame():
    """Pitch p tips the crane's -z toward the world's -x: a plumb rope reads theta = +p in the
    crane frame. A rope along the crane's -z (crane-frame angles 0) on a crane rolled by r
    leans toward the world's +y: inertial psi = -r; pitched by p, inertial theta = -p."""
    p, r = math.radians(3.0), math.radians(2.0)
    assert _plumb_in_crane_frame(0.0, p, 0.0) == pytest.approx((p, 0.0), abs=1e-12)
    zero = np.zeros(1)
    th, ps = m.inertial_angles(zero, zero, np.array([r]), zero, 0.0)
    assert (th[0], ps[0]) == pytest.approx((0.0, -r), abs=1e-12)
    th, ps = m.inertial_angles(zero, zero, zero, np.array([p]), 0.0)
    assert (th[0], ps[0]) == pytest.approx((-p, 0.0), abs=1e-12)
    # no ship motion: the two frames agree for any angles and any slew
    th0, ps0 = np.radians([5.0, -7.0]), np.radians([-2.0, 9.0])
    th, ps = m.inertial_angles(th0, ps0, np.zeros(2), np.zeros(2), 0.7)
    np.testing.assert_allclose(np.column_stack([th, ps]), np.column_stack([th0, ps0]), atol=1e-12)


def test_compute_metrics_reports_both_frames():
    """The ship rolls 4 deg sinusoidally. A rope that hangs plumb: in the crane frame psi1
    swings +-4 deg; against a non-tilting vertical it does not move. A beam held at a fixed
    crane-frame psi2 = 1 mrad: the other way round (two rotations about x add: inertial
    psi2 = psi2 - roll exactly). Without a beam (both beam angles 0) its inertial angles are 0."""
    t = np.arange(12001) * 0.01  # 120 s
    roll = np.radians(4.0) * np.sin(2 * np.pi * t / 6.0)  # whole periods in the window
    zero = np.zeros_like(t)
    series = {
        "time": t, "ship.roll": roll, "ship.pitch": zero,
        "crane.theta1": zero, "crane.psi1": roll.copy(),
        "crane.theta2": zero, "crane.psi2": zero,
        "crane.hook_x": zero, "crane.hook_y": zero, "crane.beam_x": zero, "crane.beam_y": zero,
        **{f"crane.tension_meas_{j}": zero + 30.0 for j in range(1, 5)},
    }  # fmt: skip
    out = m.compute_metrics(series, window_s=60.0, band_deg=0.5)
    assert list(out) == [
        "angles_deg", "angles_inertial_deg", "projected_area_m2", "tension_N", "stability_time_s"
    ]  # fmt: skip
    assert out["angles_deg"]["psi1"]["amplitude"] == pytest.approx(4.0, abs=1e-6)
    assert out["angles_deg"]["psi1"]["rms"] == pytest.approx(4.0 / math.sqrt(2), rel=1e-3)
    for a in m.ANGLES:
        for stat in ("amplitude", "mean", "max_abs", "rms"):
            assert out["angles_inertial_deg"][a][stat] == pytest.approx(0.0, abs=1e-9), (a, stat)
    series["crane.psi2"] = zero + 1e-3
    beam = m.compute_metrics(series, window_s=60.0, band_deg=0.5)["angles_inertial_deg"]["psi2"]
    assert beam["amplitude"] == pytest.approx(4.0, abs=1e-6)
    assert beam["mean"] == pytest.approx(math.degrees(1e-3), abs=1e-6)  # roll's mean is 0
    assert beam["max_abs"] == pytest.approx(4.0 + math.degrees(1e-3), abs=1e-6)


def test_square_path_area_and_degenerate_paths():
    s = np.linspace(0, 1, 101)
    x = np.concatenate([s, np.ones_like(s), 1 - s, np.zeros_like(s)]) * 2.0
    y = np.concatenate([np.zeros_like(s), s, np.ones_like(s), 1 - s]) * 2.0
    assert m.projected_area(x, y) == pytest.approx(4.0, abs=1e-12)
    theta = np.linspace(0, 2 * np.pi, 2001)
    assert m.projected_area(np.cos(theta), np.sin(theta)) == pytest.approx(np.pi, rel=1e-5)
    assert m.projected_area(s, 2 * s) == 0.0  # a straight line has no area


def test_stability_time_and_window():
    t = np.linspace(0, 20, 2001)
    decay = np.radians(10.0) * np.exp(-t / 2.0) * np.cos(2 * np.pi * t)
    st = m.stability_time(t, [decay, 0 * t], band_deg=0.5)
    # the last time |10 e^{-t/2} cos(2 pi t)| = 0.5, just after the peak at 5.5 s, is
    # t* = 5.5967 s (root of the analytic envelope); on the 10 ms grid the band holds from 5.60
    # by hand: |decay(5.59)| = 10 e^-2.795 |cos(11.18 pi)| = 0.516 deg > 0.5 (outside), and
    # |decay(5.60)| = 10 e^-2.8 |cos(11.2 pi)| = 0.492 deg (inside, and the envelope only falls
    # after that), so the answer is exactly sample 560; 5.59 or 5.61 is an off-by-one
    assert abs(np.degrees(decay[559])) > 0.5 >= abs(np.degrees(decay[560]))
    assert st == t[560] == pytest.approx(5.60, abs=1e-12)
    assert math.isnan(m.stability_time(t, [np.radians(1.0) * np.sin(t)], band_deg=0.5))
    assert m.stability_time(t, [0 * t], band_deg=0.5) == 0.0
    w = m.window_mask(t, 5.0)
    assert t[w][0] == pytest.approx(15.0)


def test_stability_time_needs_its_dwell():
    """Settled = inside the band from that time to the end AND for at least the dwell before the
    run ends (5 s by default): inside at the last sample only is not stable. On a 1 s grid over
    0..10 s, with one angle outside (2 deg against a 0.5 deg band) up to sample k:
    - k = 9: inside at t = 10 s only (0 s of dwell): never;
    - k = 5: inside from t = 6 s, 4 s before the end: never with the default 5 s, 6.0 with 4 s
      (exactly the dwell counts), never with 4.5 s;
    - k = 4: inside from t = 5 s, 5 s before the end: 5.0 with the default."""
    t = np.linspace(0.0, 10.0, 11)

    def outside_until(k: int) -> np.ndarray:
        return np.radians(np.where(np.arange(11) <= k, 2.0, 0.1))

    assert m.DEFAULT_DWELL_S == 5.0
    assert math.isnan(m.stability_time(t, [outside_until(9)], band_deg=0.5))
    assert math.isnan(m.stability_time(t, [outside_until(9)], band_deg=0.5, dwell_s=0.5))
    assert m.stability_time(t, [outside_until(9)], band_deg=0.5, dwell_s=0.0) == 10.0
    assert math.isnan(m.stability_time(t, [outside_until(5)], band_deg=0.5))
    assert m.stability_time(t, [outside_until(5)], band_deg=0.5, dwell_s=4.0) == 6.0
    assert math.isnan(m.stability_time(t, [outside_until(5)], band_deg=0.5, dwell_s=4.5))
    assert m.stability_time(t, [outside_until(4)], band_deg=0.5) == 5.0
    # a dwell of whole steps on a grid whose times carry rounding (0.1 s steps) is met
    t01 = np.arange(101) * 0.1
    a01 = np.radians(np.where(np.arange(101) <= 49, 2.0, 0.1))  # inside from 5.0 s, 5.0 s left
    assert m.stability_time(t01, [a01], band_deg=0.5) == t01[50]
    # out at the last sample is never stable, whatever the dwell
    a_out = np.radians(np.array([0.1] * 10 + [2.0]))
    assert math.isnan(m.stability_time(t, [a_out], band_deg=0.5, dwell_s=0.0))
    # every angle counts: one angle outside at sample 3 holds the time at t[4]
    b = np.zeros(11)
    b[3] = np.radians(-0.6)
    assert m.stability_time(t, [np.zeros(11), b], band_deg=0.5) == t[4] == 4.0
    # the band edge itself is inside (|a| > band is outside)
    edge = np.full(11, np.radians(0.5))
    assert m.stability_time(t, [edge], band_deg=0.5) == 0.0


def test_compute_metrics_passes_the_dwell_on():
    """compute_metrics' stability time uses the dwell it is given (a run settled 4 s before its
    end: never by default, 6.0 s with a 4 s dwell)."""
    t = np.linspace(0.0, 10.0, 11)
    theta1 = np.radians(np.where(np.arange(11) <= 5, 2.0, 0.1))
    zero = np.zeros(11)
    series = {"time": t, "crane.theta1": theta1, "crane.psi1": zero, "crane.theta2": zero}
    series |= {"crane.psi2": zero}
    series |= {f"crane.{p}": zero for p in ("hook_x", "hook_y", "beam_x", "beam_y")}
    series |= {f"crane.tension_meas_{j}": zero for j in range(1, 5)}
    assert math.isnan(m.compute_metrics(series, 5.0, 0.5)["stability_time_s"])
    assert m.compute_metrics(series, 5.0, 0.5, dwell_s=4.0)["stability_time_s"] == 6.0


def test_reduction_ratio():
    assert m.reduction_ratio(0.95, 6.52) == pytest.approx(1 - 0.95 / 6.52)
    assert math.isnan(m.reduction_ratio(1.0, 0.0))


def test_reduction_ratio_for_an_uncontrolled_value_below_one():
    """Any positive uncontrolled value is a valid reference (0.5 deg of swing is common)."""
    assert m.reduction_ratio(0.25, 0.5) == 0.5
    assert math.isnan(m.reduction_ratio(0.25, -0.5))


def _assert_cycle(hull: np.ndarray, expected: list[list[float]]) -> None:
    """`hull` is `expected` as a cycle: the same vertices in the same order, any start."""
    rows = [list(map(float, r)) for r in hull]
    assert len(rows) == len(expected), rows
    k = rows.index(expected[0]) if expected[0] in rows else -1
    assert k >= 0 and rows[k:] + rows[:k] == expected, rows


def test_convex_hull_is_counter_clockwise_without_collinear_points():
    """The documented contract: the hull's vertices counter-clockwise (from any vertex); points
    on an edge are not vertices; three points on one line give the segment's two ends."""
    tri = m.convex_hull(np.array([[0.0, 1.0], [1.0, 0.0], [0.0, 0.0]]))  # given clockwise
    _assert_cycle(tri, [[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
    line = m.convex_hull(np.array([[2.0, 2.0], [0.0, 0.0], [1.0, 1.0]]))
    _assert_cycle(line, [[0.0, 0.0], [2.0, 2.0]])
    s = np.linspace(0, 1, 5)
    x = np.concatenate([s, np.ones_like(s), 1 - s, np.zeros_like(s)]) * 2.0
    y = np.concatenate([np.zeros_like(s), s, np.ones_like(s), 1 - s]) * 2.0
    square = m.convex_hull(np.column_stack([x, y]))  # 16 distinct points, 12 on edges
    _assert_cycle(square, [[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [0.0, 2.0]])
    kite = m.convex_hull(np.array([[1.0, 1.0], [0.0, 0.0], [2.0, 0.0], [1.0, -2.0], [1.0, 0.0]]))
    _assert_cycle(kite, [[0.0, 0.0], [1.0, -2.0], [2.0, 0.0], [1.0, 1.0]])


def test_projected_area_of_a_triangle():
    """Three corners are enough for an area: 0.5 * 4 m * 3 m."""
    assert m.projected_area(np.array([0.0, 4.0, 0.0, 0.0]), np.array([0.0, 0.0, 3.0, 0.0])) == 6.0


def test_inertial_angles_hand_computed_cases():
    """Rotations about one axis, by hand from Eq. 10 (v = [cos psi sin theta, -sin psi,
    -cos psi cos theta]) and crane_attitude = Rx(roll) Ry(pitch) Rz(slew):
    - pitch p, psi = 0: Ry adds to theta: theta' = theta - p (40 - 10 = 30 deg);
    - pitch p, theta = 0, psi: x' = -sin p cos psi, z' = -cos p cos psi, y unchanged:
      theta' = -p, psi' = psi;
    - roll 60 deg, theta 45 deg, psi 0: y' = sin r cos theta, z' = -cos r cos theta:
      theta' = atan(tan 45 / cos 60) = atan 2, psi' = -asin(sin 60 cos 45) = -asin(sqrt(6)/4)."""
    d = math.radians
    one = np.ones(1)
    th, ps = m.inertial_angles(d(40.0) * one, 0 * one, 0 * one, d(10.0) * one, 0.0)
    assert (th[0], ps[0]) == pytest.approx((d(30.0), 0.0), abs=1e-12)
    th, ps = m.inertial_angles(0 * one, d(25.0) * one, 0 * one, d(10.0) * one, 0.0)
    assert (th[0], ps[0]) == pytest.approx((-d(10.0), d(25.0)), abs=1e-12)
    th, ps = m.inertial_angles(d(45.0) * one, 0 * one, d(60.0) * one, 0 * one, 0.0)
    assert (th[0], ps[0]) == pytest.approx(
        (math.atan(2.0), -math.asin(math.sqrt(6) / 4)), abs=1e-12
    )


def test_inertial_angles_of_a_sideways_rope_are_never_nan():
    """psi = +-90 deg (the rope along the crane's -+y), no ship motion: inertial psi is
    +-90 deg for every heading; rounding in the rotations must not push asin's argument past
    +-1 (at some headings it reaches 1 + 2e-16) and give NaN."""
    for deg in range(360):
        for psi in (math.pi / 2, -math.pi / 2):
            th, ps = m.inertial_angles(
                np.zeros(1), np.array([psi]), np.zeros(1), np.zeros(1), math.radians(deg)
            )
            assert ps[0] == pytest.approx(psi, abs=1e-7), (deg, psi)
            assert math.isfinite(th[0])


def _series_a() -> dict[str, np.ndarray]:
    """41 samples, 0..20 s every 0.5 s; window 10 s = samples 20..40 (t = 10..20 s).

    Hook at rest in the crane frame (theta1 = psi1 = 0), beam theta2 = 4.05 - 0.2 t deg
    (in the window 2.05 -> 0.05 deg in 0.1 deg steps), psi2 = 0; the ship pitched 1 deg, no roll
    signal at all. Hook path: a far point before the window, then the triangle (0,0), (2,0),
    (0,1); beam path in the window: the rectangle 1 m x 3 m. Tension j: 10 j N, 5 N lower at
    t = 1 s (before the window), 7 N higher at t = 15 s."""
    t = np.arange(41) * 0.5
    zero = np.zeros_like(t)
    hook_x, hook_y, beam_x, beam_y = zero.copy(), zero.copy(), zero.copy(), zero.copy()
    hook_x[3], hook_y[3] = 10.0, 10.0
    hook_x[25], hook_y[30] = 2.0, 1.0
    beam_x[22:24], beam_y[23:25] = 1.0, 3.0  # (1,0), (1,3), (0,3) and (0,0)
    series = {
        "time": t, "ship.pitch": zero + math.radians(1.0),
        "crane.theta1": zero, "crane.psi1": zero,
        "crane.theta2": np.radians(4.05 - 0.2 * t), "crane.psi2": zero,
        "crane.hook_x": hook_x, "crane.hook_y": hook_y,
        "crane.beam_x": beam_x, "crane.beam_y": beam_y,
    }  # fmt: skip
    for j in range(1, 5):
        tension = zero + 10.0 * j
        tension[2], tension[30] = 10.0 * j - 5.0, 10.0 * j + 7.0
        series[f"crane.tension_meas_{j}"] = tension
    return series


def test_compute_metrics_every_value_by_hand():
    """Every number of metrics.json for _series_a, by hand.

    Beam theta2 in the window: x_k = 2.05 - 0.1 k deg, k = 0..20: amplitude 1, mean 1.05,
    max_abs 2.05, mean x^2 = 2.05^2 - 0.41 * 10 + 0.01 * 2870 / 21. Inertially (pitch 1 deg,
    about y): theta2 - 1 deg (1.05 -> -0.95), and the hook at rest in the tilted crane frame
    leans -1 deg in the world. The beam leaves the 0.5 deg band for the last time at 17.5 s
    (0.55 deg) and is inside from 18 s (0.45 deg). Tension extremes span the whole run (a
    slack or overloaded tagline at any time counts), areas the window only."""
    out = m.compute_metrics(_series_a(), window_s=10.0, band_deg=0.5, dwell_s=2.0)  # 2 s left
    zero = {"amplitude": 0.0, "mean": 0.0, "max_abs": 0.0, "rms": 0.0}
    mean_sq = 2.05**2 - 0.41 * 10 + 0.01 * 2870 / 21
    assert out["angles_deg"] == {
        "theta1": zero, "psi1": zero, "psi2": zero,
        "theta2": pytest.approx(
            {"amplitude": 1.0, "mean": 1.05, "max_abs": 2.05, "rms": math.sqrt(mean_sq)},
            abs=1e-9,
        ),
    }  # fmt: skip
    mean_sq_inertial = 1.05**2 - 0.21 * 10 + 0.01 * 2870 / 21
    inertial = {
        "theta1": {"amplitude": 0.0, "mean": -1.0, "max_abs": 1.0, "rms": 1.0},
        "psi1": zero,
        "theta2": {
            "amplitude": 1.0, "mean": 0.05, "max_abs": 1.05, "rms": math.sqrt(mean_sq_inertial)
        },
        "psi2": zero,
    }  # fmt: skip
    assert out["angles_inertial_deg"] == {
        a: pytest.approx(v, abs=1e-9) for a, v in inertial.items()
    }
    assert out["projected_area_m2"] == {"hook": 1.0, "beam": 3.0}
    assert out["tension_N"] == {"min": [5.0, 15.0, 25.0, 35.0], "max": [17.0, 27.0, 37.0, 47.0]}
    assert out["stability_time_s"] == 18.0


def test_compute_metrics_without_a_ship_signal_is_the_crane_frame():
    """A run without a ship (no `ship.roll`, no `ship.pitch`): the crane frame is the inertial
    frame, so both sets of statistics agree (and are numbers, not NaN)."""
    series = _series_a()
    del series["ship.pitch"]
    series["crane.theta1"] = np.radians(0.1 * series["time"])
    series["crane.psi1"] = np.radians(-0.05 * series["time"])
    out = m.compute_metrics(series, window_s=10.0, band_deg=0.5)
    assert out["angles_deg"]["theta1"]["max_abs"] == pytest.approx(2.0, abs=1e-9)
    for a in m.ANGLES:
        assert out["angles_inertial_deg"][a] == pytest.approx(out["angles_deg"][a], abs=1e-9), a


def test_metrics_do_not_depend_on_the_storage_precision():
    """A series kept as float32 (a compact recording, float32 registers) gives the metrics of
    the same values in float64, and integer counts do not wrap: the statistics are computed
    in double precision whatever the input's dtype."""
    s64 = _series_a()
    s64["crane.theta1"] = np.radians(0.3 * np.sin(s64["time"]))
    s64["crane.psi1"] = np.radians(0.2 * np.cos(s64["time"]))
    s64["crane.hook_x"] = s64["crane.hook_x"] + 0.1 * np.sin(s64["time"])
    s32 = {k: v.astype(np.float32) for k, v in s64.items()}
    s64 = {k: v.astype(np.float32).astype(float) for k, v in s64.items()}  # the same values
    assert m.compute_metrics(s32, 10.0, 0.5) == m.compute_metrics(s64, 10.0, 0.5)
    th, ps, r, p = np.radians(
        np.array([[3.0, -20.0, 7.0], [1.5, 9.0, -4.0], [1.0, 4.0, -2.0], [-3.0, 0.5, 2.0]])
    ).astype(np.float32)
    got = m.inertial_angles(th, ps, r, p, 0.3)
    want = m.inertial_angles(
        th.astype(float), ps.astype(float), r.astype(float), p.astype(float), 0.3
    )
    np.testing.assert_array_equal(got, want)
    x32 = np.array([0.1, 0.3], dtype=np.float32)
    assert m.amplitude(x32) == 0.5 * (float(x32[1]) - float(x32[0]))
    assert m.amplitude(np.array([-20000, 20000], dtype=np.int16)) == 20000.0  # no int16 wrap


def test_summary_line_names_every_statistic_and_the_stability_time():
    """The line `mtaps run` prints: half p-p, peak |angle| and offset per angle (2 decimals),
    the areas (3 significant digits) and the stability time (1 decimal, or "never")."""
    stats = {
        "theta1": {"amplitude": 1.234, "max_abs": 5.678, "mean": -0.5},
        "psi1": {"amplitude": 0.1, "max_abs": 0.2, "mean": 0.0},
        "theta2": {"amplitude": 2.0, "max_abs": 3.0, "mean": 1.004},
        "psi2": {"amplitude": 0.015, "max_abs": 0.025, "mean": -0.019},
    }
    metrics = {
        "angles_deg": stats,
        "projected_area_m2": {"hook": 0.012345, "beam": 3.0},
        "stability_time_s": 12.34,
    }
    assert m.summary_line("sc", metrics) == (
        "sc: amplitude/deg theta1=1.23 psi1=0.10 theta2=2.00 psi2=0.01; "
        "peak/deg theta1=5.68 psi1=0.20 theta2=3.00 psi2=0.03; "
        "offset/deg theta1=-0.50 psi1=0.00 theta2=1.00 psi2=-0.02; "
        "area/m2 hook=0.0123 beam=3; stable after 12.3 s"
    )
    metrics["stability_time_s"] = math.nan
    assert m.summary_line("sc", metrics).endswith("; stable after never")


def test_window_includes_its_first_sample_in_a_long_run():
    """The window is the last window_s seconds including the sample at its start, also where
    1 ps is below the resolution of t (t ~ 2e4 s: a 5.5 h irregular-sea run, 1 s samples)."""
    t = np.arange(20001) * 1.0
    w = m.window_mask(t, 60.0)
    assert w.sum() == 61 and t[w][0] == 19940.0
