"""Rotation matrices, Euler angles, rotation vectors and quaternions (Gade's notation).

``R_AB`` is the orientation of frame B relative to frame A: ``x_A = R_AB @ x_B`` and
``R_AC = R_AB @ R_BC``. All functions are vectorised over leading axes: vectors have a trailing
axis of length 3, matrices trailing axes ``(3, 3)``, quaternions a trailing axis of length 4 with
the scalar first, ``q_AB = [cos(θ/2), sin(θ/2)·k]`` for a rotation θ about the unit axis k.
Angles are in radians.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

Array = NDArray[np.float64]

__all__ = [
    "R2quat",
    "R2rotvec",
    "R2xyz",
    "R2zyx",
    "orthonormalize",
    "quat2R",
    "quat_multiply",
    "rot_x",
    "rot_y",
    "rot_z",
    "rotvec2R",
    "skew",
    "unskew",
    "wrap_angle",
    "xyz2R",
    "zyx2R",
]


def wrap_angle(x: ArrayLike) -> Array:
    """Angle(s) wrapped to (−π, π] [rad] — the one rule of simulator, models and report."""
    x = np.asarray(x, dtype=float)
    return x - 2.0 * np.pi * np.ceil((x - np.pi) / (2.0 * np.pi))


def skew(v: ArrayLike) -> Array:
    """Skew-symmetric ``S(v)`` with ``S(v) @ u == cross(v, u)``; shape ``(..., 3, 3)``."""
    v = np.asarray(v, dtype=float)
    S = np.zeros(v.shape[:-1] + (3, 3))
    S[..., 0, 1] = -v[..., 2]
    S[..., 0, 2] = v[..., 1]
    S[..., 1, 0] = v[..., 2]
    S[..., 1, 2] = -v[..., 0]
    S[..., 2, 0] = -v[..., 1]
    S[..., 2, 1] = v[..., 0]
    return S


def unskew(S: ArrayLike) -> Array:
    """Inverse of :func:`skew`: the vector of the skew-symmetric part of ``S``."""
    S = np.asarray(S, dtype=float)
    return 0.5 * np.stack(
        [S[..., 2, 1] - S[..., 1, 2], S[..., 0, 2] - S[..., 2, 0], S[..., 1, 0] - S[..., 0, 1]],
        axis=-1,
    )


def _axis_rotation(angle: ArrayLike, i: int, j: int) -> Array:
    """Rotation by ``angle`` about the axis k ⟂ (i, j), right-handed: ``R[i, j] = -sin``."""
    angle = np.asarray(angle, dtype=float)
    c, s = np.cos(angle), np.sin(angle)
    R = np.zeros(angle.shape + (3, 3))
    k = 3 - i - j
    R[..., k, k] = 1.0
    R[..., i, i] = c
    R[..., j, j] = c
    R[..., i, j] = -s
    R[..., j, i] = s
    return R


def rot_x(angle: ArrayLike) -> Array:
    """``R_AB`` for B rotated ``angle`` about A's x-axis."""
    return _axis_rotation(angle, 1, 2)


def rot_y(angle: ArrayLike) -> Array:
    """``R_AB`` for B rotated ``angle`` about A's y-axis."""
    return _axis_rotation(angle, 2, 0)


def rot_z(angle: ArrayLike) -> Array:
    """``R_AB`` for B rotated ``angle`` about A's z-axis."""
    return _axis_rotation(angle, 0, 1)


def zyx2R(z: ArrayLike, y: ArrayLike, x: ArrayLike) -> Array:
    """``R_AB`` from intrinsic z-y′-x″ Euler angles (yaw ``z``, pitch ``y``, roll ``x``) [rad].

    ``R_AB = Rz(z) @ Ry(y) @ Rx(x)``; with A = N (north-east-down) these are the usual
    heading, pitch and roll of body B.
    """
    z, y, x = np.broadcast_arrays(*(np.asarray(a, dtype=float) for a in (z, y, x)))
    return rot_z(z) @ rot_y(y) @ rot_x(x)


def R2zyx(R_AB: ArrayLike) -> tuple[Array, Array, Array]:
    """z-y′-x″ Euler angles ``(z, y, x)`` [rad] of ``R_AB``; inverse of :func:`zyx2R`.

    ``y`` is in [-π/2, π/2]. At gimbal lock (``|y| = π/2``) the decomposition returned has
    ``x = 0`` and reproduces ``R_AB``.
    """
    R = np.asarray(R_AB, dtype=float)
    cos_y = np.hypot(R[..., 0, 0], R[..., 1, 0])
    y = np.arctan2(-R[..., 2, 0], cos_y)
    lock = cos_y <= 1e3 * np.finfo(float).eps  # a rotation matrix has entries ≤ 1
    z = np.where(
        lock, np.arctan2(-R[..., 0, 1], R[..., 1, 1]), np.arctan2(R[..., 1, 0], R[..., 0, 0])
    )
    x = np.where(lock, 0.0, np.arctan2(R[..., 2, 1], R[..., 2, 2]))
    return z, y, x


def xyz2R(x: ArrayLike, y: ArrayLike, z: ArrayLike) -> Array:
    """``R_AB`` from intrinsic x-y′-z″ Euler angles [rad]: ``R_AB = Rx(x) @ Ry(y) @ Rz(z)``."""
    x, y, z = np.broadcast_arrays(*(np.asarray(a, dtype=float) for a in (x, y, z)))
    return rot_x(x) @ rot_y(y) @ rot_z(z)


def R2xyz(R_AB: ArrayLike) -> tuple[Array, Array, Array]:
    """x-y′-z″ Euler angles ``(x, y, z)`` [rad] of ``R_AB``; inverse of :func:`xyz2R`.

    At gimbal lock (``|y| = π/2``) the decomposition returned has ``x = 0``.
    """
    R = np.asarray(R_AB, dtype=float)
    cos_y = np.hypot(R[..., 0, 0], R[..., 0, 1])
    y = np.arctan2(R[..., 0, 2], cos_y)
    lock = cos_y <= 1e3 * np.finfo(float).eps
    x = np.where(lock, 0.0, np.arctan2(-R[..., 1, 2], R[..., 2, 2]))
    z = np.where(
        lock, np.arctan2(R[..., 1, 0], R[..., 1, 1]), np.arctan2(-R[..., 0, 1], R[..., 0, 0])
    )
    return x, y, z


def rotvec2R(theta_AB: ArrayLike) -> Array:
    """``R_AB = exp(S(θ_AB))`` from the rotation vector θ_AB (axis times angle, rad), Rodrigues.

    Accurate for all angles, including ``|θ| → 0`` (series for the coefficients).
    """
    th = np.asarray(theta_AB, dtype=float)
    a2 = np.sum(th * th, axis=-1)
    a = np.sqrt(a2)
    small = a < 1e-4
    a_safe = np.where(small, 1.0, a)
    # sin(a)/a and (1 - cos a)/a² with Taylor series where a is small
    s1 = np.where(small, 1.0 - a2 / 6.0 + a2 * a2 / 120.0, np.sin(a_safe) / a_safe)
    c1 = np.where(
        small, 0.5 - a2 / 24.0 + a2 * a2 / 720.0, 2.0 * np.sin(0.5 * a_safe) ** 2 / a_safe**2
    )
    S = skew(th)
    eye = np.broadcast_to(np.eye(3), S.shape)
    return eye + s1[..., None, None] * S + c1[..., None, None] * (S @ S)


def R2rotvec(R_AB: ArrayLike) -> Array:
    """Rotation vector θ_AB (rad, ``|θ| ≤ π``) of ``R_AB``; inverse of :func:`rotvec2R`.

    Computed through the quaternion, which is well conditioned for every angle up to π.
    """
    q = R2quat(R_AB)
    w = q[..., 0]
    v = q[..., 1:]
    vn = np.linalg.norm(v, axis=-1)
    angle = 2.0 * np.arctan2(vn, w)  # in [0, π] since w ≥ 0
    small = vn < 1e-12
    # θ = angle · v/|v|; for small angles angle/|v| → 2/w
    scale = np.where(small, 2.0 / np.where(w == 0, 1.0, w), angle / np.where(small, 1.0, vn))
    return scale[..., None] * v


def quat2R(q_AB: ArrayLike) -> Array:
    """``R_AB`` from the unit quaternion ``q_AB = [q0, q1, q2, q3]`` (scalar first).

    The quaternion is normalised first, so a slightly drifted one still gives an orthonormal R.
    """
    q = np.asarray(q_AB, dtype=float)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    R = np.empty(q.shape[:-1] + (3, 3))
    R[..., 0, 0] = 1 - 2 * (y * y + z * z)
    R[..., 0, 1] = 2 * (x * y - w * z)
    R[..., 0, 2] = 2 * (x * z + w * y)
    R[..., 1, 0] = 2 * (x * y + w * z)
    R[..., 1, 1] = 1 - 2 * (x * x + z * z)
    R[..., 1, 2] = 2 * (y * z - w * x)
    R[..., 2, 0] = 2 * (x * z - w * y)
    R[..., 2, 1] = 2 * (y * z + w * x)
    R[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return R


def R2quat(R_AB: ArrayLike) -> Array:
    """Unit quaternion ``q_AB`` (scalar first, ``q0 ≥ 0``) of ``R_AB``.

    Uses the largest of the four diagonal combinations for numerical robustness (Shepperd).
    """
    R = np.asarray(R_AB, dtype=float)
    m00, m11, m22 = R[..., 0, 0], R[..., 1, 1], R[..., 2, 2]
    tr = m00 + m11 + m22
    cand = np.stack([tr, m00, m11, m22], axis=-1)
    k = np.argmax(cand, axis=-1)
    q = np.empty(R.shape[:-2] + (4,))
    d01, s01 = R[..., 1, 0] - R[..., 0, 1], R[..., 1, 0] + R[..., 0, 1]
    d02, s02 = R[..., 0, 2] - R[..., 2, 0], R[..., 0, 2] + R[..., 2, 0]
    d12, s12 = R[..., 2, 1] - R[..., 1, 2], R[..., 2, 1] + R[..., 1, 2]
    with np.errstate(invalid="ignore", divide="ignore"):
        r0 = np.sqrt(np.maximum(1.0 + tr, 0.0))
        r1 = np.sqrt(np.maximum(1.0 + m00 - m11 - m22, 0.0))
        r2 = np.sqrt(np.maximum(1.0 - m00 + m11 - m22, 0.0))
        r3 = np.sqrt(np.maximum(1.0 - m00 - m11 + m22, 0.0))
        c0 = np.stack([0.5 * r0, 0.5 * d12 / r0, 0.5 * d02 / r0, 0.5 * d01 / r0], axis=-1)
        c1 = np.stack([0.5 * d12 / r1, 0.5 * r1, 0.5 * s01 / r1, 0.5 * s02 / r1], axis=-1)
        c2 = np.stack([0.5 * d02 / r2, 0.5 * s01 / r2, 0.5 * r2, 0.5 * s12 / r2], axis=-1)
        c3 = np.stack([0.5 * d01 / r3, 0.5 * s02 / r3, 0.5 * s12 / r3, 0.5 * r3], axis=-1)
    kk = k[..., None]
    q = np.where(kk == 0, c0, np.where(kk == 1, c1, np.where(kk == 2, c2, c3)))
    q = q * np.where(q[..., :1] < 0, -1.0, 1.0)
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def quat_multiply(q_AB: ArrayLike, q_BC: ArrayLike) -> Array:
    """Quaternion product ``q_AC = q_AB ⊗ q_BC`` (same composition rule as ``R_AB @ R_BC``)."""
    a = np.asarray(q_AB, dtype=float)
    b = np.asarray(q_BC, dtype=float)
    a0, a1, a2, a3 = (a[..., i] for i in range(4))
    b0, b1, b2, b3 = (b[..., i] for i in range(4))
    return np.stack(
        [
            a0 * b0 - a1 * b1 - a2 * b2 - a3 * b3,
            a0 * b1 + a1 * b0 + a2 * b3 - a3 * b2,
            a0 * b2 - a1 * b3 + a2 * b0 + a3 * b1,
            a0 * b3 + a1 * b2 - a2 * b1 + a3 * b0,
        ],
        axis=-1,
    )


def orthonormalize(R: ArrayLike) -> Array:
    """Nearest rotation matrix (Frobenius norm) to a drifted, nearly orthonormal ``R``.

    Polar decomposition through the SVD, ``U @ Vᵀ`` with the sign fixed so ``det = +1``.
    """
    R = np.asarray(R, dtype=float)
    U, _, Vt = np.linalg.svd(R)
    d = np.sign(np.linalg.det(U @ Vt))
    U = U.copy()
    U[..., :, 2] *= d[..., None]
    return U @ Vt
