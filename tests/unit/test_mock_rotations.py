"""The mock's own rotation kernels and MAVLink quaternion boundary, checked against scipy (owned by neither the
app nor the mock) and against the message definition (w, x, y, z; body FRD -> local NED)."""

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from sitl_mock import rotations as R
from sitl_mock.frames import quat_from_wire, quat_to_wire

RNG = np.random.default_rng(7)
QS = [Rotation.random(random_state=i).as_quat() for i in range(20)]  # scipy: scalar last [x, y, z, w]


@pytest.mark.parametrize("q", QS)
def test_rotation_matrix_and_euler_match_scipy(q):
    np.testing.assert_allclose(R.rot_bi(q), Rotation.from_quat(q).as_matrix(), atol=1e-12)
    yaw, pitch, roll = Rotation.from_quat(q).as_euler("ZYX")  # intrinsic z-y-x = aeronautical
    np.testing.assert_allclose(R.quat_to_euler(q), [roll, pitch, yaw], atol=1e-9)
    back = R.quat_from_euler(roll, pitch, yaw)
    assert abs(abs(float(np.dot(back, q))) - 1.0) < 1e-9


@pytest.mark.parametrize("i", range(10))
def test_product_and_conjugate_match_scipy(i):
    a, b = QS[i], QS[i + 10]
    np.testing.assert_allclose(R.rot_bi(R.quat_mul(a, b)),
                               (Rotation.from_quat(a) * Rotation.from_quat(b)).as_matrix(), atol=1e-12)
    np.testing.assert_allclose(R.rot_bi(R.quat_conj(a)), R.rot_bi(a).T, atol=1e-12)


def test_axis_angle_yaw_tilt_and_cross():
    q = R.quat_from_axis_angle(np.array([0.0, 0.0, 2.0]), 0.5)
    np.testing.assert_allclose(R.rot_bi(q), Rotation.from_rotvec([0, 0, 0.5]).as_matrix(), atol=1e-12)
    np.testing.assert_allclose(R.quat_from_yaw(0.5), q, atol=1e-12)
    tilted = R.quat_from_euler(0.3, 0.0, 1.0)
    assert R.tilt_angle(tilted) == pytest.approx(0.3, abs=1e-9)
    a, b = RNG.normal(size=3), RNG.normal(size=3)
    np.testing.assert_allclose(R.cross(a, b), np.cross(a, b), atol=1e-12)
    # body x (forward) of a vehicle yawed +90 deg points east (NED y)
    np.testing.assert_allclose(R.rot_bi(R.quat_from_yaw(math.pi / 2)) @ [1.0, 0.0, 0.0], [0, 1, 0], atol=1e-12)


def test_wire_order_is_w_first_and_normalized():
    q = np.array([0.1, 0.2, 0.3, 0.9])
    assert quat_to_wire(q) == pytest.approx([0.9, 0.1, 0.2, 0.3])
    back = quat_from_wire([0.9, 0.1, 0.2, 0.3])
    np.testing.assert_allclose(back, q / np.linalg.norm(q))
    for bad in ([0, 0, 0, 0], [float("nan"), 0, 0, 1]):
        with pytest.raises(ValueError):
            quat_from_wire(bad)
