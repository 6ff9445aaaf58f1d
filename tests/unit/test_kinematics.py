"""exudyn_model.kinematics against hand-computed cases: the frame conventions of design.md
section 4 (ship Rx(roll) Ry(pitch), crane Rx(roll) Ry(pitch) Rz(slew), Eq. 10 swing angles),
small-angle limits, rates by finite differences, and the per-step float form against the
numpy form."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from exudyn_model import kinematics as kin

C30, S30 = math.sqrt(3.0) / 2.0, 0.5
ANGLES = [(0.3, -0.2, 0.7), (-1.1, 0.4, 1.5707963267948966), (0.0, 0.0, 0.0), (2.5, -1.2, -3.0)]


def skew_vee(s: np.ndarray) -> np.ndarray:
    """The vector w of a (nearly) skew matrix s = [w]x."""
    return 0.5 * np.array([s[2, 1] - s[1, 2], s[0, 2] - s[2, 0], s[1, 0] - s[0, 1]])


def test_roll_only_turns_y_toward_z():
    """Roll 30 deg about x: the ship's +y (port side, say) rises toward +z."""
    r = math.radians(30.0)
    expected = np.array([[1.0, 0.0, 0.0], [0.0, C30, -S30], [0.0, S30, C30]])
    np.testing.assert_allclose(kin.ship_attitude(r, 0.0), expected, atol=1e-15)
    np.testing.assert_allclose(kin.crane_attitude(r, 0.0, 0.0), expected, atol=1e-15)
    np.testing.assert_allclose(kin.ship_attitude(r, 0.0) @ [0, 1, 0], [0, C30, S30], atol=1e-15)


def test_pitch_only_turns_x_toward_minus_z():
    """Pitch 30 deg about y: the bow (+x) dips toward -z."""
    p = math.radians(30.0)
    expected = np.array([[C30, 0.0, S30], [0.0, 1.0, 0.0], [-S30, 0.0, C30]])
    np.testing.assert_allclose(kin.ship_attitude(0.0, p), expected, atol=1e-15)
    np.testing.assert_allclose(kin.ship_attitude(0.0, p) @ [1, 0, 0], [C30, 0, -S30], atol=1e-15)


def test_slew_only_turns_x_toward_y():
    s = math.radians(30.0)
    expected = np.array([[C30, -S30, 0.0], [S30, C30, 0.0], [0.0, 0.0, 1.0]])
    np.testing.assert_allclose(kin.crane_attitude(0.0, 0.0, s), expected, atol=1e-15)


def test_composition_order_rx_ry_rz():
    """Roll = pitch = slew = 90 deg, by hand: Rz takes crane x to y, Ry leaves y, Rx takes y
    to z, so crane x -> world z; crane y -> -x -> +z -> -y; crane z -> z -> x -> x.
    (The other order Rz Ry Rx would take crane x to -z.)"""
    q = math.pi / 2.0
    expected = np.array([[0.0, 0.0, 1.0], [0.0, -1.0, 0.0], [1.0, 0.0, 0.0]])  # columns
    att = kin.crane_attitude(q, q, q)
    np.testing.assert_allclose(att, expected, atol=1e-15)
    other = kin.rot_z(q) @ kin.rot_y(q) @ kin.rot_x(q)
    np.testing.assert_allclose(other @ [1, 0, 0], [0, 0, -1], atol=1e-15)
    assert not np.allclose(att, other)


@pytest.mark.parametrize(("roll", "pitch", "slew"), ANGLES)
def test_crane_attitude_is_intrinsic_xyz(roll, pitch, slew):
    """Rx(roll) Ry(pitch) Rz(slew) = the intrinsic x-y-z (Tait-Bryan) sequence."""
    att = kin.crane_attitude(roll, pitch, slew)
    ref = Rotation.from_euler("XYZ", [roll, pitch, slew]).as_matrix()
    np.testing.assert_allclose(att, ref, atol=1e-15)
    np.testing.assert_allclose(att @ att.T, np.eye(3), atol=1e-15)
    assert np.linalg.det(att) == pytest.approx(1.0, abs=1e-15)


def test_small_angle_limit():
    """For small roll e1 and pitch e2 (slew 0): A = I + [e]x + O(e^2), e = (e1, e2, 0)."""
    for eps in (1e-3, 1e-5):
        e = np.array([0.7 * eps, -0.4 * eps, 0.0])
        att = kin.crane_attitude(e[0], e[1], 0.0)
        lin = np.eye(3) + np.array([[0, -e[2], e[1]], [e[2], 0, -e[0]], [-e[1], e[0], 0]])
        assert np.max(np.abs(att - lin)) < eps * eps
    # Eq. 10 for small angles: [theta, -psi, -1]
    for eps in (1e-3, 1e-5):
        v = kin.swing_vector(2 * eps, -eps)
        np.testing.assert_allclose(v, [2 * eps, eps, -1.0], atol=3 * eps * eps)


def test_swing_vector_signs_and_inverse():
    """theta > 0 swings toward +x2 (F), psi > 0 toward -y2 (N); swing_angles and
    angles_and_rates invert swing_vector."""
    assert kin.swing_vector(0.0, 0.0) == pytest.approx([0.0, 0.0, -1.0])
    assert kin.swing_vector(0.2, 0.0)[0] > 0
    assert kin.swing_vector(0.0, 0.2)[1] < 0
    np.testing.assert_allclose(kin.swing_vector(math.radians(30), 0.0), [S30, 0, -C30], atol=1e-15)
    for theta, psi in [(0.3, -0.2), (-1.0, 0.6), (0.0, 0.0), (1.2, 1.0)]:
        v = kin.swing_vector(theta, psi)
        assert np.linalg.norm(v) == pytest.approx(1.0, abs=1e-15)
        assert kin.swing_angles(3.0 * v) == pytest.approx((theta, psi), abs=1e-14)
        assert kin.angles_and_rates(list(2.0 * v), [0.0, 0.0, 0.0])[:2] == pytest.approx(
            (theta, psi), abs=1e-14
        )


def test_angle_rates_by_finite_differences():
    rel = np.array([0.3, -0.2, -1.1])
    rel_dot = np.array([0.05, 0.4, -0.07])
    h = 1e-6
    _, _, theta_dot, psi_dot = kin.angles_and_rates(list(rel), list(rel_dot))
    plus = kin.angles_and_rates(list(rel + h * rel_dot), [0.0] * 3)
    minus = kin.angles_and_rates(list(rel - h * rel_dot), [0.0] * 3)
    assert theta_dot == pytest.approx((plus[0] - minus[0]) / (2 * h), rel=1e-8)
    assert psi_dot == pytest.approx((plus[1] - minus[1]) / (2 * h), rel=1e-8)


def test_ship_angular_velocity_by_finite_differences():
    """[w]x = dA/dt A^T for A(t) = Rx(roll(t)) Ry(pitch(t)); roll only: w = (roll', 0, 0)."""
    r0, p0, rd, pd = 0.3, -0.2, 0.05, -0.08
    h = 1e-6
    d_att = (
        kin.ship_attitude(r0 + h * rd, p0 + h * pd) - kin.ship_attitude(r0 - h * rd, p0 - h * pd)
    ) / (2 * h)
    w_fd = skew_vee(d_att @ kin.ship_attitude(r0, p0).T)
    np.testing.assert_allclose(kin.ship_angular_velocity(r0, rd, pd), w_fd, atol=1e-10)
    np.testing.assert_allclose(kin.ship_angular_velocity(r0, rd, 0.0), [rd, 0, 0], atol=0)
    # pitch only, no roll: about y
    np.testing.assert_allclose(kin.ship_angular_velocity(0.0, 0.0, pd), [0, pd, 0], atol=0)


def test_rxyz_by_finite_differences_and_round_trip():
    a = np.array([0.3, -0.5, 1.2])
    a_t = np.array([0.1, -0.2, 0.3])
    rot, omega = kin.rxyz(list(a), list(a_t))
    ref = kin.rot_x(a[0]) @ kin.rot_y(a[1]) @ kin.rot_z(a[2])
    np.testing.assert_allclose(rot, ref, atol=1e-15)
    h = 1e-6
    d_rot = (
        np.array(kin.rxyz(list(a + h * a_t), [0.0] * 3)[0])
        - np.array(kin.rxyz(list(a - h * a_t), [0.0] * 3)[0])
    ) / (2 * h)
    np.testing.assert_allclose(omega, skew_vee(d_rot @ ref.T), atol=1e-10)
    assert kin.rxyz_angles(ref) == pytest.approx(list(a), abs=1e-14)
    assert kin.rxyz_rates(list(a), np.array(omega)) == pytest.approx(list(a_t), abs=1e-14)


@pytest.mark.parametrize(("roll", "pitch", "slew"), ANGLES)
def test_float_form_matches_numpy_form(roll, pitch, slew):
    """The per-step plain-float ship_frame against the build-time numpy matrices."""
    rd, pd = 0.07, -0.03
    ship, att, omega = kin.ship_frame(roll, pitch, rd, pd, (math.cos(slew), math.sin(slew)))
    np.testing.assert_allclose(ship, kin.ship_attitude(roll, pitch), atol=1e-15)
    np.testing.assert_allclose(att, kin.crane_attitude(roll, pitch, slew), atol=1e-15)
    np.testing.assert_allclose(omega, kin.ship_angular_velocity(roll, rd, pd), atol=1e-15)


def test_vector_helpers():
    a, b = [1.0, 2.0, 3.0], [-4.0, 0.5, 2.0]
    m = [[1.0, 2.0, 3.0], [4.0, 5.0, 6.0], [7.0, 8.0, 10.0]]
    assert kin.add(a, b) == [-3.0, 2.5, 5.0]
    assert kin.sub(a, b) == [5.0, 1.5, 1.0]
    np.testing.assert_array_equal(kin.cross(a, b), np.cross(a, b))
    np.testing.assert_allclose(kin.mat_vec(m, a), np.array(m) @ a)
    np.testing.assert_allclose(kin.mat_t_vec(m, a), np.array(m).T @ a)
