"""Rotations: closed-form cases, SciPy's Rotation as the independent reference, frame rules."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from scipy.spatial.transform import Rotation

from navlab.rotations import (
    R2quat,
    R2rotvec,
    R2xyz,
    R2zyx,
    orthonormalize,
    quat2R,
    quat_multiply,
    rot_x,
    rot_y,
    rot_z,
    rotvec2R,
    skew,
    unskew,
    xyz2R,
    zyx2R,
)

angle = st.floats(-np.pi, np.pi, allow_nan=False)
pitch = st.floats(-np.pi / 2, np.pi / 2, allow_nan=False)
vec3 = arrays(np.float64, 3, elements=st.floats(-10, 10, allow_nan=False))


def random_R(n, seed=1):
    return Rotation.random(n, random_state=seed).as_matrix()


def test_axis_rotations_closed_form():
    a = 0.3
    c, s = np.cos(a), np.sin(a)
    np.testing.assert_allclose(rot_z(a), [[c, -s, 0], [s, c, 0], [0, 0, 1]], atol=1e-16)
    np.testing.assert_allclose(rot_y(a), [[c, 0, s], [0, 1, 0], [-s, 0, c]], atol=1e-16)
    np.testing.assert_allclose(rot_x(a), [[1, 0, 0], [0, c, -s], [0, s, c]], atol=1e-16)
    # x_A = R_AB x_B: B rotated +90° about z; B's x-axis is A's y-axis
    np.testing.assert_allclose(rot_z(np.pi / 2) @ [1, 0, 0], [0, 1, 0], atol=1e-15)


def test_zyx_against_scipy():
    rng = np.random.default_rng(0)
    z, y, x = rng.uniform(-np.pi, np.pi, 500), rng.uniform(-1.5, 1.5, 500), rng.uniform(-3, 3, 500)
    ref = Rotation.from_euler("ZYX", np.c_[z, y, x]).as_matrix()  # intrinsic z-y'-x''
    np.testing.assert_allclose(zyx2R(z, y, x), ref, atol=1e-14)
    ref = Rotation.from_euler("XYZ", np.c_[x, y, z]).as_matrix()  # intrinsic x-y'-z''
    np.testing.assert_allclose(xyz2R(x, y, z), ref, atol=1e-14)


def test_euler_round_trips_vectorised():
    R = random_R(1000)
    np.testing.assert_allclose(zyx2R(*R2zyx(R)), R, atol=1e-13)
    np.testing.assert_allclose(xyz2R(*R2xyz(R)), R, atol=1e-13)
    # leading axes (2, 500)
    R2 = R.reshape(2, 500, 3, 3)
    z, y, x = R2zyx(R2)
    assert z.shape == (2, 500)
    np.testing.assert_allclose(zyx2R(z, y, x), R2, atol=1e-13)


@pytest.mark.parametrize("y", [np.pi / 2, -np.pi / 2])
def test_gimbal_lock_gives_valid_decomposition(y):
    R = zyx2R(0.7, y, -0.4)
    z2, y2, x2 = R2zyx(R)
    assert x2 == 0.0
    np.testing.assert_allclose(y2, y, atol=1e-12)
    np.testing.assert_allclose(zyx2R(z2, y2, x2), R, atol=1e-12)
    R = xyz2R(0.7, y, -0.4)
    x3, y3, z3 = R2xyz(R)
    assert x3 == 0.0
    np.testing.assert_allclose(xyz2R(x3, y3, z3), R, atol=1e-12)


@settings(max_examples=200, deadline=None)
@given(angle, pitch, angle)
def test_zyx_property_round_trip(z, y, x):
    R = zyx2R(z, y, x)
    np.testing.assert_allclose(zyx2R(*R2zyx(R)), R, atol=1e-12)
    # frame rules: R_AB @ R_BA = I, det = +1
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-14)
    assert np.isclose(np.linalg.det(R), 1.0)


@settings(max_examples=200, deadline=None)
@given(angle, pitch, angle, angle, pitch, angle, vec3)
def test_closest_frame_cancellation(z1, y1, x1, z2, y2, x2, v_C):
    R_AB, R_BC = zyx2R(z1, y1, x1), zyx2R(z2, y2, x2)
    R_AC = R_AB @ R_BC
    # x_A = R_AB x_B = R_AB (R_BC x_C) = R_AC x_C, and back again with the transposes
    np.testing.assert_allclose(R_AB @ (R_BC @ v_C), R_AC @ v_C, atol=1e-12)
    np.testing.assert_allclose(R_BC.T @ R_AB.T @ R_AC, np.eye(3), atol=1e-13)


def test_skew_and_unskew():
    rng = np.random.default_rng(3)
    v, u = rng.normal(size=(100, 3)), rng.normal(size=(100, 3))
    np.testing.assert_allclose(np.einsum("nij,nj->ni", skew(v), u), np.cross(v, u), atol=1e-14)
    np.testing.assert_allclose(unskew(skew(v)), v, atol=0)
    S = skew(v)
    np.testing.assert_allclose(S, -np.swapaxes(S, -1, -2), atol=0)


def test_rotvec_against_scipy_all_angles():
    rng = np.random.default_rng(4)
    axis = rng.normal(size=(2000, 3))
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    ang = np.concatenate([np.logspace(-12, 0, 1000), np.linspace(1, np.pi - 1e-9, 1000)])
    th = axis * ang[:, None]
    ref = Rotation.from_rotvec(th).as_matrix()
    np.testing.assert_allclose(rotvec2R(th), ref, atol=2e-15)
    np.testing.assert_allclose(R2rotvec(ref), th, atol=1e-13, rtol=1e-12)
    # tiny rotation: first order R = I + S(θ)
    tiny = np.array([1e-9, -2e-9, 3e-9])
    np.testing.assert_allclose(rotvec2R(tiny), np.eye(3) + skew(tiny), atol=1e-17)
    np.testing.assert_array_equal(rotvec2R(np.zeros(3)), np.eye(3))
    np.testing.assert_allclose(R2rotvec(np.eye(3)), 0.0, atol=0)


def test_rotvec_near_pi():
    th = np.array([0.0, 0.0, np.pi - 1e-12])
    np.testing.assert_allclose(R2rotvec(rotvec2R(th)), th, atol=1e-9)


def test_quaternion_against_scipy():
    R = random_R(2000, seed=7)
    q = R2quat(R)
    ref = Rotation.from_matrix(R).as_quat(scalar_first=True)
    ref *= np.sign(ref[:, :1])
    np.testing.assert_allclose(q, ref, atol=1e-14)
    np.testing.assert_allclose(quat2R(q), R, atol=1e-14)
    # 180° rotations (trace = −1) go through the non-trace branches
    for R180 in (
        rot_x(np.pi),
        rot_y(np.pi),
        rot_z(np.pi),
        rotvec2R(np.array([1, 1, 0]) / np.sqrt(2) * np.pi),
    ):
        np.testing.assert_allclose(quat2R(R2quat(R180)), R180, atol=1e-14)


def test_quaternion_product_composes_like_matrices():
    R_AB, R_BC = random_R(300, 1), random_R(300, 2)
    q_AC = quat_multiply(R2quat(R_AB), R2quat(R_BC))
    np.testing.assert_allclose(quat2R(q_AC), R_AB @ R_BC, atol=1e-14)


def test_orthonormalize():
    R = random_R(100, 9)
    rng = np.random.default_rng(9)
    drifted = R + 1e-6 * rng.normal(size=R.shape)
    Ro = orthonormalize(drifted)
    np.testing.assert_allclose(
        Ro @ np.swapaxes(Ro, -1, -2), np.broadcast_to(np.eye(3), R.shape), atol=1e-14
    )
    np.testing.assert_allclose(np.linalg.det(Ro), 1.0, atol=1e-14)
    assert np.max(np.abs(Ro - R)) < 1e-5
    # an orthonormal matrix is unchanged
    np.testing.assert_allclose(orthonormalize(R), R, atol=1e-14)
