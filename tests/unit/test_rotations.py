"""Conventions against scipy: scalar-last Hamilton quaternions, body->NED matrices, Xi, Euler angles."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from offboard.link.frames import from_mavlink_quat, to_mavlink_quat
from offboard.math import rotations as r

finite = st.floats(-1.0, 1.0, allow_nan=False)
quats = st.tuples(finite, finite, finite, finite).filter(lambda v: np.linalg.norm(v) > 0.1).map(
    lambda v: np.array(v) / np.linalg.norm(v))
vecs = st.tuples(*(st.floats(-10, 10, allow_nan=False),) * 3).map(np.array)


@given(quats)
def test_rot_bi_matches_scipy_from_quat_xyzw(q):
    np.testing.assert_allclose(r.rot_bi(q), Rotation.from_quat(q).as_matrix(), atol=1e-12)


@given(quats, quats)
def test_hamilton_product_composes_like_scipy(a, b):
    expect = (Rotation.from_quat(a) * Rotation.from_quat(b)).as_quat()
    got = r.quat_mul(a, b)
    assert np.allclose(got, expect, atol=1e-12) or np.allclose(got, -expect, atol=1e-12)
    np.testing.assert_allclose(r.rot_bi(got), r.rot_bi(a) @ r.rot_bi(b), atol=1e-12)


@given(quats)
def test_conjugate_is_inverse(q):
    np.testing.assert_allclose(r.quat_mul(q, r.quat_conj(q)), [0, 0, 0, 1], atol=1e-12)


@given(vecs, vecs)
def test_skew_is_cross(a, b):
    np.testing.assert_allclose(r.skew(a) @ b, np.cross(a, b), atol=1e-9)
    np.testing.assert_allclose(r.cross(a, b), np.cross(a, b), atol=1e-9)


@given(quats, vecs)
def test_xi_is_half_q_times_pure_omega(q, w):
    """Paper: Q_dot = 0.5 Xi(Q) Omega  ==  0.5 Q (x) [Omega; 0] with Omega in the body frame."""
    pure = np.array([w[0], w[1], w[2], 0.0])
    np.testing.assert_allclose(r.quat_derivative(q, w), 0.5 * r.quat_mul(q, pure), atol=1e-12)


@given(quats, vecs)
@settings(max_examples=50)
def test_quaternion_kinematics_match_body_rate_integration(q, w):
    """Integrating Q_dot for a short time equals applying the body-frame rotation exp(Omega dt) on the right."""
    dt = 1e-4
    q1 = r.quat_normalize(q + dt * r.quat_derivative(q, w))
    expect = (Rotation.from_quat(q) * Rotation.from_rotvec(w * dt)).as_matrix()
    np.testing.assert_allclose(r.rot_bi(q1), expect, atol=1e-6)


def test_body_frd_in_ned_world():
    """Yaw +90 deg points the nose (body x) east; pitch up points the nose above the horizon (NED z < 0)."""
    q = r.quat_from_yaw(np.pi / 2)
    np.testing.assert_allclose(r.rot_bi(q) @ [1, 0, 0], [0, 1, 0], atol=1e-12)
    q = r.quat_from_euler(0.0, 0.3, 0.0)
    nose = r.rot_bi(q) @ [1, 0, 0]
    assert nose[2] < 0


@given(quats)
def test_euler_zyx_matches_scipy(q):
    roll, pitch, yaw = r.quat_to_euler(q)
    ez, ey, ex = Rotation.from_quat(q).as_euler("ZYX")
    if abs(abs(ey) - np.pi / 2) < 1e-3:
        return  # gimbal lock: roll/yaw not unique
    diff = np.angle(np.exp(1j * (np.array([roll, pitch, yaw]) - [ex, ey, ez])))  # compare modulo 2 pi
    np.testing.assert_allclose(diff, 0.0, atol=1e-9)
    q2 = r.quat_from_euler(roll, pitch, yaw)
    np.testing.assert_allclose(r.rot_bi(q2), r.rot_bi(q), atol=1e-9)


@given(quats)
def test_quat_from_rot_round_trip(q):
    q2 = r.quat_from_rot(r.rot_bi(q))
    assert q2[3] >= 0
    np.testing.assert_allclose(r.rot_bi(q2), r.rot_bi(q), atol=1e-9)


def test_shortest_and_normalize():
    q = np.array([0.1, 0.2, 0.3, -0.9])
    assert r.quat_shortest(q)[3] > 0
    np.testing.assert_allclose(r.quat_normalize(np.zeros(4)), [0, 0, 0, 1])
    np.testing.assert_allclose(r.quat_normalize(np.array([np.nan, 0, 0, 1])), [0, 0, 0, 1])


@given(quats)
def test_mavlink_conversion_is_w_first_and_round_trips(q):
    m = to_mavlink_quat(q)
    assert m[0] == pytest.approx(q[3]) and m[1:] == pytest.approx(list(q[:3]))
    np.testing.assert_allclose(from_mavlink_quat(m), q, atol=1e-12)


def test_mavlink_identity_and_bad_quaternion():
    np.testing.assert_allclose(from_mavlink_quat([1, 0, 0, 0]), [0, 0, 0, 1])
    with pytest.raises(ValueError, match="unit quaternion"):
        from_mavlink_quat([0, 0, 0, 0])
    with pytest.raises(ValueError):
        from_mavlink_quat([float("nan"), 0, 0, 1])
