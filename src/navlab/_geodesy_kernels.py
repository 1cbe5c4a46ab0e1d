"""Compiled (numba) point kernels for ECEF ↔ n-vector, in the default E axes (z to North Pole).

Scalar functions usable from other numba kernels (simulator, navigation equations) and array
loops behind :mod:`navlab.nvector`. Same formulas as documented there.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from navlab.earth import normal_gravity_sin2

#: WGS-84 normal gravity [m/s²] of (sin²lat, height), compiled: the same formula as
#: :func:`navlab.earth.normal_gravity`, shared by the simulator's and the INS's kernels.
normal_gravity_scalar = numba.njit(cache=True, inline="always")(normal_gravity_sin2)


@numba.njit(cache=True, inline="always")
def p2n_point(x: float, y: float, zc: float, a: float, f: float):
    """ECEF (x, y, z) [m] → (n_x, n_y, n_z, depth): Gade's exact closed form (after Vermeille)."""
    e2 = f * (2.0 - f)
    R2 = x * x + y * y
    p = R2 / (a * a)
    q = (1.0 - e2) / (a * a) * zc * zc
    r = (p + q - e2 * e2) / 6.0
    s = e2 * e2 * p * q / (4.0 * r * r * r)
    t = np.cbrt(1.0 + s + math.sqrt(s * (2.0 + s)))
    u = r * (1.0 + t + 1.0 / t)
    v = math.sqrt(u * u + e2 * e2 * q)
    w = e2 * (u + v - q) / (2.0 * v)
    k = math.sqrt(u + v + w * w) - w
    d = k * math.sqrt(R2) / (k + e2)
    hyp = math.sqrt(d * d + zc * zc)
    height = (k + e2 - 1.0) / k * hyp
    inv = 1.0 / hyp if hyp > 0.0 else 1.0
    sc = k / (k + e2) * inv
    nx, ny, nz = sc * x, sc * y, zc * inv
    nn = math.sqrt(nx * nx + ny * ny + nz * nz)
    return nx / nn, ny / nn, nz / nn, -height


@numba.njit(cache=True, inline="always")
def n2p_point(nx: float, ny: float, nz: float, depth: float, a: float, f: float):
    """(unit) n-vector and depth → ECEF (x, y, z) [m], exact."""
    b_a = 1.0 - f
    k = a / math.sqrt(nx * nx + ny * ny + (b_a * nz) ** 2)
    return k * nx - depth * nx, k * ny - depth * ny, k * b_a * b_a * nz - depth * nz


@numba.njit(cache=True)
def p2n_array(p: np.ndarray, a: float, f: float):
    """Rows of ECEF positions (M, 3) → n-vectors (M, 3) and depths (M,)."""
    m = p.shape[0]
    n = np.empty((m, 3))
    z = np.empty(m)
    for i in range(m):
        n[i, 0], n[i, 1], n[i, 2], z[i] = p2n_point(p[i, 0], p[i, 1], p[i, 2], a, f)
    return n, z


@numba.njit(cache=True)
def n2p_array(n: np.ndarray, depth: np.ndarray, a: float, f: float):
    """Rows of unit n-vectors (M, 3) and depths (M,) → ECEF positions (M, 3)."""
    m = n.shape[0]
    p = np.empty((m, 3))
    for i in range(m):
        p[i, 0], p[i, 1], p[i, 2] = n2p_point(n[i, 0], n[i, 1], n[i, 2], depth[i], a, f)
    return p


@numba.njit(cache=True, inline="always")
def ned_axes_point(nx: float, ny: float, nz: float):
    """North and east unit vectors (E axes) at unit n-vector n; down is −n.

    At the exact poles north is taken along the meridian of longitude 0 (east = +y).
    """
    ex, ey = -ny, nx  # ẑ × n
    ne = math.sqrt(ex * ex + ey * ey)
    if ne > 0.0:
        ex, ey = ex / ne, ey / ne
    else:
        ex, ey = 0.0, 1.0
    # north = east × down = −east × n
    north_x = -(ey * nz)
    north_y = ex * nz
    north_z = -(ex * ny - ey * nx)
    return north_x, north_y, north_z, ex, ey


@numba.njit(cache=True)
def delta_array(
    nA: np.ndarray, zA: np.ndarray, nB: np.ndarray, zB: np.ndarray, a: float, f: float
) -> np.ndarray:
    """p_AB_N (M, 3) for rows of unit n-vectors and depths of A and B."""
    m = nA.shape[0]
    out = np.empty((m, 3))
    for i in range(m):
        ax, ay, az_ = n2p_point(nA[i, 0], nA[i, 1], nA[i, 2], zA[i], a, f)
        bx, by, bz = n2p_point(nB[i, 0], nB[i, 1], nB[i, 2], zB[i], a, f)
        dx, dy, dz = bx - ax, by - ay, bz - az_
        nx_, ny_, nz_, ex, ey = ned_axes_point(nA[i, 0], nA[i, 1], nA[i, 2])
        out[i, 0] = nx_ * dx + ny_ * dy + nz_ * dz
        out[i, 1] = ex * dx + ey * dy
        out[i, 2] = -(nA[i, 0] * dx + nA[i, 1] * dy + nA[i, 2] * dz)
    return out
