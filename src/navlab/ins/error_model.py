"""INS error model: continuous-time error dynamics F, noise input G, PSDs Q, feedback and reset.

Error state (all "true − estimated", all decomposed in the *estimated* L frame; derivation and
sign conventions in ``docs/navigation_equations.md``), blocks of 3 keyed by name:

``pos``        ``[δθ_x, δθ_y, δz]``: horizontal small rotation of the position,
               ``n_true = exp(S(R_EL δθ)) n_est`` with ``δθ = [δθ_x, δθ_y, 0]`` [rad], and depth
               error ``δz = z_true − z_est`` [m]. Non-singular everywhere (no latitude).
``vel``        ``δv = R_LE v_EB_E,true − v_EB_L`` [m/s].
``att``        ``δψ``: ``R_EB,true = R_EL exp(S(δψ)) R_LB`` [rad] (Earth-referenced attitude
               error; the tilt relative to the true local level is ``δψ − δθ``).
``gyro_bias``  ``δb_g = b_g,true − b_g,est`` [rad/s];  ``accel_bias`` ``δb_a`` [m/s²].
``gyro_scale`` ``δs_g`` [-];  ``accel_scale`` ``δs_a`` [-] (optional).
``gyro_misalignment`` / ``accel_misalignment`` (6 each, optional): ``δm = m_true − m_est`` [rad] of
               the six off-diagonal elements of M (order
               :data:`~navlab.ins.strapdown.MISALIGNMENT_INDEX`, as in
               :func:`navlab.sim.errors.misalignment_matrix`).

The IMU model is ``raw = (I + S + M) true + b``; with the compensation
``(I + S + M)⁻¹(raw − b)`` the compensated rate errs by ``A⁻¹(δb + diag(ω) δs + δM ω)``.

Dynamics: ``d(δx)/dt = F δx + G w`` with white noises ``gyro_arw`` [rad/√s], ``accel_vrw``
[m/s/√s] (and ``gyro_bias_rw``, ``accel_bias_rw`` for random-walk/Gauss–Markov biases).
Blocks are plain numpy arrays in dicts keyed ``(row_block, col_block)``; absent = zero.
"""

from __future__ import annotations

from collections.abc import Sequence

import numba
import numpy as np
from numpy.typing import ArrayLike, NDArray

from navlab._geodesy_kernels import normal_gravity_scalar
from navlab.earth import OMEGA_IE, WGS84, Ellipsoid, normal_gravity_sin2
from navlab.rotations import R2rotvec, skew

from ._kernels import _rotvec2Rm1, curvature_terms
from .strapdown import (
    MISALIGNMENT_INDEX,
    Accumulated,
    Compensation,
    NavState,
    misalignment_from_angles,
)

Array = NDArray[np.float64]

BLOCK_SIZES = {"pos": 3, "vel": 3, "att": 3, "gyro_bias": 3, "accel_bias": 3, "gyro_scale": 3,
               "accel_scale": 3, "gyro_misalignment": 6, "accel_misalignment": 6}
CORE_BLOCKS = ("pos", "vel", "att")
IMU_BLOCKS = ("gyro_bias", "accel_bias")
SCALE_BLOCKS = ("gyro_scale", "accel_scale")
MISALIGNMENT_BLOCKS = ("gyro_misalignment", "accel_misalignment")
NOISES = {"gyro_arw": 3, "accel_vrw": 3, "gyro_bias_rw": 3, "accel_bias_rw": 3}

__all__ = [
    "BLOCK_SIZES",
    "CORE_BLOCKS",
    "FQ_BLOCKS",
    "IMU_BLOCKS",
    "MISALIGNMENT_BLOCKS",
    "NOISES",
    "SCALE_BLOCKS",
    "F_ins",
    "G_ins",
    "InsFQ",
    "Q_ins",
    "Q_state",
    "apply_correction",
    "assemble",
    "nav_error",
    "reset_jacobian",
]

_E3 = np.array([0.0, 0.0, 1.0])
_H = 1e-20  # complex-step size


def _skew_c(v):
    x, y, z = v
    return np.array([[0 * x, -z, y], [z, 0 * x, -x], [-y, x, 0 * x]])


def _K_L(R_EL, z, a, e2):
    """Curvature operator in L (3×3, complex-safe): ``ṅ_L = K_L v_L``, horizontal only
    (the compiled :func:`_K_row` on the third row of ``R_EL``)."""
    R_EL = np.asarray(R_EL)
    cplx = np.iscomplexobj(R_EL) or np.iscomplexobj(z)
    dtype = np.complex128 if cplx else np.float64
    r = R_EL[2].astype(dtype)
    K = np.empty((3, 3), dtype=dtype)
    _K_row(r[0], r[1], r[2], dtype(z), float(a), float(e2), K)
    return K


def _gamma(nz, h):
    """WGS-84 normal gravity (complex-safe: the same formula as the kernel)."""
    return normal_gravity_sin2(nz * nz, h)


def _dKv(R_EL, z, v, a, e2) -> Array:
    """∂(R_LE K_E(n_true, z_true) R_EL v)/∂(δθ_x, δθ_y, δz) by complex step (exact to rounding)."""
    J = np.empty((3, 3))
    for j in range(3):
        d = np.zeros(3, dtype=complex)
        dz = 0.0
        if j < 2:
            d[j] = 1j * _H
        else:
            dz = 1j * _H
        S = _skew_c(d)
        I3 = np.eye(3)
        K = _K_L(R_EL @ (I3 + S), z + dz, a, e2)
        J[:, j] = ((I3 + S) @ K @ (I3 - S) @ v).imag / _H
    return J


def _inputs(nav, f_IB_B, omega_IB_B, comp, mean):
    """Compensation, R_LB, f_IB_L and the products ``P[a, k, j]`` = mean of R_LB[a, k]·f_j
    (and ·ω_j) — the chunk means, or the instantaneous values without ``mean``."""
    comp = Compensation() if comp is None else comp
    if mean is not None:
        R = mean.R_LB
        f_L = mean.f_IB_L
        if mean.R_LB_f is not None and mean.R_LB_omega is not None:
            Pf, Pw = mean.R_LB_f, mean.R_LB_omega
        else:  # an Accumulated built by hand: the mean products are not known
            Pf = R[:, :, None] * mean.f_IB_B[None, None, :]
            Pw = R[:, :, None] * mean.omega_IB_B[None, None, :]
            Pf[:, [0, 1, 2], [0, 1, 2]] = mean.R_LB_diag_f
            Pw[:, [0, 1, 2], [0, 1, 2]] = mean.R_LB_diag_omega
    else:
        if f_IB_B is None or omega_IB_B is None:
            raise ValueError("F_ins: give f_IB_B and omega_IB_B, or mean=Accumulated")
        f_IB_B = np.asarray(f_IB_B, dtype=float)
        omega_IB_B = np.asarray(omega_IB_B, dtype=float)
        R = nav.R_LB
        f_L = R @ f_IB_B
        Pf = R[:, :, None] * f_IB_B[None, None, :]
        Pw = R[:, :, None] * omega_IB_B[None, None, :]
    return comp, R, f_L, Pf, Pw


_MI = np.array(MISALIGNMENT_INDEX)
_MI.flags.writeable = False  # as the compiled callers' global table: one kernel signature


def _imu_columns(R, P, Ainv, scale: bool, mis: bool):
    """``−R A⁻¹`` (bias), and with T[a, i, j] = mean (R A⁻¹)[a, i] x_j: ``−T[:, i, i]``
    (scale factors) and ``−T[:, i, j]`` for the misalignment pairs (i, j)."""
    out = [-R @ Ainv, None, None]
    if scale or mis:
        T = np.einsum("akj,ki->aij", P, Ainv)
        if scale:
            out[1] = -T[:, [0, 1, 2], [0, 1, 2]]
        if mis:
            out[2] = -T[:, _MI[:, 0], _MI[:, 1]]
    return out


def F_ins(
    nav: NavState,
    f_IB_B: ArrayLike | None = None,
    omega_IB_B: ArrayLike | None = None,
    comp: Compensation | None = None,
    *,
    mean: Accumulated | None = None,
    scale_factors: bool = False,
    misalignment: bool = False,
    gyro_bias_tau: float | None = None,
    accel_bias_tau: float | None = None,
    ellipsoid: Ellipsoid = WGS84,
    omega_ie: float = OMEGA_IE,
) -> dict[tuple[str, str], Array]:
    """Error dynamics blocks ``F[(row, col)]`` (3×3) at ``nav``.

    ``f_IB_B`` [m/s²], ``omega_IB_B`` [rad/s]: compensated IMU values; or ``mean`` from
    :func:`~navlab.ins.strapdown.propagate` (attitude-dependent blocks then use the means over
    the chunk). ``*_bias_tau`` [s]: first-order Gauss–Markov biases (None: random constant or
    random walk). ``scale_factors`` adds the ``gyro_scale``/``accel_scale`` columns,
    ``misalignment`` the ``gyro_misalignment``/``accel_misalignment`` columns (3×6).
    """
    comp, R, f_L, Pf, Pw = _inputs(nav, f_IB_B, omega_IB_B, comp, mean)
    a, e2 = ellipsoid.a, ellipsoid.e2
    R_EL, z, v = nav.R_EL, nav.z_EB, nav.v_EB_L
    K = _K_L(R_EL, z, a, e2)
    rho = np.cross(K @ v, _E3)
    w_ie = omega_ie * R_EL[2, :]
    # −e3 × (·): picks the horizontal δθ rate from the n-vector rate in L
    Se3 = -skew(_E3)
    F: dict[tuple[str, str], Array] = {}
    Fpv = Se3 @ K
    Fpv[2] = _E3
    Fpp = Se3 @ _dKv(R_EL, z, v, a, e2)
    Fpp[2] = [-v[1], v[0], 0.0]
    F["pos", "vel"] = Fpv
    F["pos", "pos"] = Fpp
    # gravity: δg_L = δγ e3 − γ e3 × δθ, δγ = γ_nz δn_z + γ_z δz, δn_z = [R21, −R20, 0]·δθ
    nz, h = -R_EL[2, 2], -z
    gam = _gamma(nz, h)
    g_nz = _gamma(nz + 1j * _H, h).imag / _H
    g_z = -_gamma(nz, h + 1j * _H).imag / _H
    Fvp = -gam * skew(_E3)
    Fvp[2, 0] += g_nz * R_EL[2, 1]
    Fvp[2, 1] += -g_nz * R_EL[2, 0]
    Fvp[2, 2] += g_z
    F["vel", "pos"] = Fvp
    F["vel", "vel"] = -skew(2.0 * w_ie + rho)
    F["vel", "att"] = -skew(f_L)
    F["att", "att"] = -skew(w_ie + rho)
    for row, key, P in (("vel", "accel", Pf), ("att", "gyro", Pw)):
        b, sc, mi = _imu_columns(R, P, comp.inverse(key[0]), scale_factors, misalignment)
        F[row, f"{key}_bias"] = b
        if scale_factors:
            F[row, f"{key}_scale"] = sc
        if misalignment:
            F[row, f"{key}_misalignment"] = mi
    if gyro_bias_tau is not None:
        F["gyro_bias", "gyro_bias"] = -np.eye(3) / _positive("gyro_bias_tau", gyro_bias_tau)
    if accel_bias_tau is not None:
        F["accel_bias", "accel_bias"] = -np.eye(3) / _positive("accel_bias_tau", accel_bias_tau)
    return F


def _positive(name: str, x: float) -> float:
    if not x > 0:
        raise ValueError(f"{name} must be positive, got {x}")
    return float(x)


def G_ins(
    nav: NavState, comp: Compensation | None = None, *, mean: Accumulated | None = None
) -> dict[tuple[str, str], Array]:
    """Noise input blocks ``G[(row_block, noise)]``: IMU white noise and bias driving noise."""
    comp = Compensation() if comp is None else comp
    R = nav.R_LB if mean is None else mean.R_LB
    return {
        ("vel", "accel_vrw"): -R @ comp.inverse("a"),
        ("att", "gyro_arw"): -R @ comp.inverse("g"),
        ("gyro_bias", "gyro_bias_rw"): np.eye(3),
        ("accel_bias", "accel_bias_rw"): np.eye(3),
    }


def Q_ins(
    gyro_arw: ArrayLike, accel_vrw: ArrayLike, gyro_bias_rw: ArrayLike = 0.0,
    accel_bias_rw: ArrayLike = 0.0,
) -> dict[str, Array]:
    """White-noise PSDs (3×3, diagonal) from root-PSDs in SI: ARW [rad/√s], VRW [m/s/√s],
    bias driving noise [rad/s/√s], [m/s²/√s] (for Gauss–Markov: ``√(2σ²/τ)``)."""
    out = {}
    for name, q in (("gyro_arw", gyro_arw), ("accel_vrw", accel_vrw),
                    ("gyro_bias_rw", gyro_bias_rw), ("accel_bias_rw", accel_bias_rw)):
        q = np.broadcast_to(np.asarray(q, dtype=float), (3,))
        if np.any(q < 0) or not np.all(np.isfinite(q)):
            raise ValueError(f"Q_ins: {name} must be finite and ≥ 0, got {q}")
        out[name] = np.diag(q * q)
    return out


def Q_state(
    nav: NavState,
    comp: Compensation | None = None,
    *,
    gyro_arw: ArrayLike,
    accel_vrw: ArrayLike,
    gyro_bias_rw: ArrayLike = 0.0,
    accel_bias_rw: ArrayLike = 0.0,
    mean: Accumulated | None = None,
) -> dict[tuple[str, str], Array]:
    """State-space white-noise PSD blocks ``(G Q Gᵀ)[(row, col)]`` [unit²/s], for filters that
    take a PSD per error-state block (root-PSDs in SI as in :func:`Q_ins`)."""
    G = G_ins(nav, comp, mean=mean)
    Q = Q_ins(gyro_arw, accel_vrw, gyro_bias_rw, accel_bias_rw)
    out: dict[tuple[str, str], Array] = {}
    for (r1, n1), G1 in G.items():
        for (r2, n2), G2 in G.items():
            if n1 == n2:
                out[r1, r2] = out.get((r1, r2), 0.0) + G1 @ Q[n1] @ G2.T
    return out


def assemble(
    blocks: dict[tuple[str, str], Array],
    rows: Sequence[str],
    cols: Sequence[str] | None = None,
    sizes: dict[str, int] | None = None,
) -> Array:
    """Dense matrix from named blocks for the given row (and column) block order."""
    sizes = {**BLOCK_SIZES, **NOISES, **(sizes or {})}
    cols = rows if cols is None else cols
    for name in (*rows, *cols):
        if name not in sizes:
            raise ValueError(f"assemble: unknown block {name!r}")
    ro = np.cumsum([0] + [sizes[r] for r in rows])
    co = np.cumsum([0] + [sizes[c] for c in cols])
    M = np.zeros((ro[-1], co[-1]))
    for (r, c), B in blocks.items():
        if r in rows and c in cols:
            i, j = rows.index(r), cols.index(c)
            M[ro[i]:ro[i + 1], co[j]:co[j + 1]] = B
    return M


def nav_error(true: NavState, est: NavState) -> dict[str, Array]:
    """Error ``true − est`` of the core blocks in the conventions above (exact, nonlinear)."""
    R_LE = est.R_EL.T
    n_t = R_LE @ true.n_EB_E  # true n-vector in estimated L; est's is −e3
    axis = np.cross(-_E3, n_t)
    s = np.linalg.norm(axis)
    ang = np.arctan2(s, -n_t[2])
    dth = axis * (ang / s if s > 0 else 1.0)
    dth[2] = 0.0
    dv = R_LE @ true.v_EB_E - est.v_EB_L
    dpsi = R2rotvec(R_LE @ true.R_EB @ est.R_EB.T @ est.R_EL)
    return {"pos": np.array([dth[0], dth[1], true.z_EB - est.z_EB]), "vel": dv, "att": dpsi}


def apply_correction(
    nav: NavState, comp: Compensation, dx: dict[str, ArrayLike]
) -> tuple[NavState, Compensation]:
    """Feedback: the state and compensation with the estimated error ``dx`` removed.

    Exact inverse of :func:`nav_error`: ``nav_error(apply_correction(est, c, dx)[0], est) = dx``.
    Missing blocks are zero. L moves rigidly with the position (wander azimuth kept to first
    order). Biases/scale factors: ``b ← b + δb``; misalignment: ``M ← M + M(δm)`` (all
    exact: these errors enter the sensor model additively). The rotations run compiled
    (:func:`_correct_nav`); the results are rotations by construction, so the new
    :class:`NavState` is not re-validated.
    """
    unknown = set(dx) - set(BLOCK_SIZES)
    if unknown:
        raise ValueError(f"apply_correction: unknown blocks {sorted(unknown)}")
    get = {k: np.asarray(val, dtype=float) for k, val in dx.items()}
    bad = [k for k, val in get.items() if val.shape != (BLOCK_SIZES[k],)]
    if not bad and get and not np.isfinite(np.concatenate(list(get.values()))).all():
        bad = [k for k, val in get.items() if not np.isfinite(val).all()]
    if bad:
        k = bad[0]
        raise ValueError(f"apply_correction: block {k!r} must be {BLOCK_SIZES[k]} finite "
                         f"values, got {get[k]}")
    z3 = np.zeros(3)
    R_EL = np.empty((3, 3))
    v = np.empty(3)
    R_LB = np.empty((3, 3))
    p = get.get("pos", z3)
    z = _correct_nav(nav.R_EL, float(nav.z_EB), nav.v_EB_L, nav.R_LB, p, get.get("vel", z3),
                     get.get("att", z3), R_EL, v, R_LB)
    new = NavState._trusted(nav.t, R_EL, z, v, R_LB, nav.prev_dtheta.copy(), nav.prev_dv.copy(),
                            nav.prev_dt)
    mis = {}
    for key, blk in (("g", "gyro_misalignment"), ("a", "accel_misalignment")):
        M = getattr(comp, f"mis_{key}")
        mis[key] = M + misalignment_from_angles(get[blk]) if blk in get else M.copy()
    c = Compensation._checked(comp.bias_g + get.get("gyro_bias", z3),
                              comp.bias_a + get.get("accel_bias", z3),
                              comp.scale_g + get.get("gyro_scale", z3),
                              comp.scale_a + get.get("accel_scale", z3), mis["g"], mis["a"])
    return new, c


@numba.njit(cache=True)
def _correct_nav(R_EL, z, v, R_LB, p, dvel, att, R_EL_out, v_out, R_LB_out):
    """Compiled navigation part of :func:`apply_correction`: ``R_EL ← R_EL exp(S(δθ))``,
    ``v_EB_E`` and ``R_EB = R_EL exp(S(δψ)) R_LB`` re-expressed in the new L; returns the
    new depth."""
    A = np.empty((3, 3))
    th = np.array([p[0], p[1], 0.0])
    _rotvec2Rm1(th, A)
    R_th = np.eye(3) + A
    _rotvec2Rm1(att, A)
    R_psi = np.eye(3) + A
    R_EL_out[:, :] = R_EL @ R_th
    v_E = R_EL @ (v + dvel)
    R_EB = (R_EL @ R_psi) @ R_LB
    v_out[:] = R_EL_out.T @ v_E
    R_LB_out[:, :] = R_EL_out.T @ R_EB
    return z + p[2]


@numba.njit(cache=True)
def _reset_blocks(p0, p1, psi, Rm, Ra):
    """``Rm = exp(S([−δθx, −δθy, 0]))`` and ``Ra = Rm (I + ½S(δψ))`` of :func:`reset_jacobian`."""
    A = np.empty((3, 3))
    _rotvec2Rm1(np.array([-p0, -p1, 0.0]), A)
    Rm[:, :] = np.eye(3) + A
    B = np.eye(3)
    B[0, 1] -= 0.5 * psi[2]
    B[0, 2] += 0.5 * psi[1]
    B[1, 0] += 0.5 * psi[2]
    B[1, 2] -= 0.5 * psi[0]
    B[2, 0] -= 0.5 * psi[1]
    B[2, 1] += 0.5 * psi[0]
    Ra[:, :] = Rm @ B


def reset_jacobian(dx: dict[str, ArrayLike]) -> dict[str, Array]:
    """Diagonal blocks of the reset Jacobian ``∂δx_after/∂δx_before`` for feedback ``dx``.

    ``δx_after ≈ J (δx − dx)``: ≈ I; first-order terms from the moved L frame
    (``exp(−S(δθ))``) and the rotation-vector composition of the attitude (``I + ½S(δψ)``).
    Blocks not listed are identity.
    """
    p = np.asarray(dx.get("pos", np.zeros(3)), dtype=float)
    psi = np.ascontiguousarray(dx.get("att", np.zeros(3)), dtype=float)
    Rm, Ra = np.empty((3, 3)), np.empty((3, 3))
    _reset_blocks(float(p[0]), float(p[1]), psi, Rm, Ra)
    return {"pos": np.eye(3), "vel": Rm, "att": Ra}


# --------------------------------------------------------------------------- compiled F and Q

#: order of the block offsets handed to :func:`_ins_FQ_kernel` (−1 = block not in the layout)
FQ_BLOCKS = ("pos", "vel", "att", "gyro_bias", "accel_bias", "gyro_scale", "accel_scale",
             "gyro_misalignment", "accel_misalignment")


@numba.njit(cache=True)
def _K_row(r0, r1, r2, z, a, e2, K):
    """Curvature operator ``K_L`` (3×3, real or complex) from the third row of ``R_EL``."""
    Nh, c = curvature_terms(-r2, z, a, e2)
    K[0, 0] = 1.0 / Nh + c * r0 * r0
    K[0, 1] = c * r0 * r1
    K[1, 0] = c * r1 * r0
    K[1, 1] = 1.0 / Nh + c * r1 * r1
    K[0, 2] = 0.0
    K[1, 2] = 0.0
    K[2, 0] = 0.0
    K[2, 1] = 0.0
    K[2, 2] = 0.0


@numba.njit(cache=True)
def _put_skew(M, r, c, v, sgn):
    """``M[r:r+3, c:c+3] += sgn·S(v)``."""
    M[r, c + 1] -= sgn * v[2]
    M[r, c + 2] += sgn * v[1]
    M[r + 1, c] += sgn * v[2]
    M[r + 1, c + 2] -= sgn * v[0]
    M[r + 2, c] -= sgn * v[1]
    M[r + 2, c + 1] += sgn * v[0]


@numba.njit(cache=True)
def _imu_cols(F, row, off_b, off_s, off_m, R, P, Ainv, scale, mis, mi):
    """Bias ``−R A⁻¹``, scale ``−T[:, i, i]`` and misalignment ``−T[:, i, j]`` columns with
    ``T[a, i, j] = Σ_k P[a, k, j] A⁻¹[k, i]`` (see :func:`_imu_columns`)."""
    if off_b >= 0:
        for i in range(3):
            for j in range(3):
                F[row + i, off_b + j] -= (R[i, 0] * Ainv[0, j] + R[i, 1] * Ainv[1, j]
                                          + R[i, 2] * Ainv[2, j])
    if (scale and off_s >= 0) or (mis and off_m >= 0):
        T = np.zeros((3, 3, 3))
        for a_ in range(3):
            for i in range(3):
                for j in range(3):
                    T[a_, i, j] = (P[a_, 0, j] * Ainv[0, i] + P[a_, 1, j] * Ainv[1, i]
                                   + P[a_, 2, j] * Ainv[2, i])
        if scale and off_s >= 0:
            for a_ in range(3):
                for i in range(3):
                    F[row + a_, off_s + i] -= T[a_, i, i]
        if mis and off_m >= 0:
            for a_ in range(3):
                for m in range(6):
                    F[row + a_, off_m + m] -= T[a_, mi[m, 0], mi[m, 1]]


@numba.njit(cache=True)
def _noise_block(Q, off, B, q2):
    """``Q[off:off+3, off:off+3] += B diag(q2) Bᵀ`` (exactly symmetric)."""
    for i in range(3):
        for j in range(i, 3):
            s = B[i, 0] * q2[0] * B[j, 0] + B[i, 1] * q2[1] * B[j, 1] + B[i, 2] * q2[2] * B[j, 2]
            Q[off + i, off + j] += s
            if j != i:
                Q[off + j, off + i] += s


@numba.njit(cache=True)
def _ins_FQ_kernel(R_EL, z, v, R, f_L, Pf, Pw, Ainv_g, Ainv_a, a, e2, omega_ie, off, flags,
                   tau, q2, mi, F, Q):
    """Add the INS terms of :func:`F_ins` to ``F`` and of :func:`Q_state` to ``Q`` (n, n).

    ``off`` (9,): offsets of :data:`FQ_BLOCKS`; ``flags`` = (scale_factors, misalignment);
    ``tau`` = (gyro, acc) Gauss–Markov τ (≤ 0: none); ``q2`` (4, 3): squared root-PSDs of
    gyro ARW, accel VRW, gyro and accel bias driving noise."""
    op, ov, oa = off[0], off[1], off[2]
    H = 1e-20
    r0, r1, r2 = R_EL[2, 0], R_EL[2, 1], R_EL[2, 2]
    K = np.empty((3, 3))
    _K_row(r0, r1, r2, z, a, e2, K)
    Kv = K @ v
    rho = np.array([Kv[1], -Kv[0], 0.0])  # (K v) × e3
    w_ie = omega_ie * R_EL[2, :]
    # pos ← vel: −S(e3) K, third row e3
    if op >= 0 and ov >= 0:
        for j in range(3):
            F[op, ov + j] += K[1, j]
            F[op + 1, ov + j] -= K[0, j]
        F[op + 2, ov + 2] += 1.0
    # pos ← pos: −S(e3) ∂(R_LE K R_EL v)/∂δθ by complex step; third row [−v_y, v_x, 0]
    if op >= 0:
        Kc = np.empty((3, 3), dtype=np.complex128)
        for j in range(3):
            d = np.zeros(3, dtype=np.complex128)
            dz = 0.0 + 0.0j
            if j < 2:
                d[j] = 1j * H
            else:
                dz = 1j * H
            S = np.zeros((3, 3), dtype=np.complex128)
            S[0, 1] = -d[2]
            S[0, 2] = d[1]
            S[1, 0] = d[2]
            S[1, 2] = -d[0]
            S[2, 0] = -d[1]
            S[2, 1] = d[0]
            IpS = np.eye(3).astype(np.complex128) + S
            ImS = np.eye(3).astype(np.complex128) - S
            rr = R_EL[2, :].astype(np.complex128) @ IpS
            _K_row(rr[0], rr[1], rr[2], z + dz, a, e2, Kc)
            y = IpS @ (Kc @ (ImS @ v.astype(np.complex128)))
            F[op, op + j] += y[1].imag / H
            F[op + 1, op + j] -= y[0].imag / H
        F[op + 2, op] -= v[1]
        F[op + 2, op + 1] += v[0]
    # vel ← pos: gravity, δg_L = δγ e3 − γ e3 × δθ
    nz, hgt = -r2, -z
    if ov >= 0 and op >= 0:
        gam = normal_gravity_scalar(nz * nz, hgt)
        nzc = nz + 1j * H
        g_nz = normal_gravity_scalar(nzc * nzc, hgt + 0j).imag / H
        g_z = -normal_gravity_scalar(nz * nz + 0j, hgt + 1j * H).imag / H
        F[ov, op + 1] += gam
        F[ov + 1, op] -= gam
        F[ov + 2, op] += g_nz * r1
        F[ov + 2, op + 1] -= g_nz * r0
        F[ov + 2, op + 2] += g_z
    if ov >= 0:
        _put_skew(F, ov, ov, 2.0 * w_ie + rho, -1.0)
        if oa >= 0:
            _put_skew(F, ov, oa, f_L, -1.0)
    if oa >= 0:
        _put_skew(F, oa, oa, w_ie + rho, -1.0)
    scale, mis = flags[0] != 0, flags[1] != 0
    if ov >= 0:
        _imu_cols(F, ov, off[4], off[6], off[8], R, Pf, Ainv_a, scale, mis, mi)
    if oa >= 0:
        _imu_cols(F, oa, off[3], off[5], off[7], R, Pw, Ainv_g, scale, mis, mi)
    for k in range(2):
        ob = off[3 + k]
        if tau[k] > 0 and ob >= 0:
            for i in range(3):
                F[ob + i, ob + i] -= 1.0 / tau[k]
    # Q = G Q_ins Gᵀ: vel ← −R A_a⁻¹ VRW, att ← −R A_g⁻¹ ARW, bias blocks ← their driving noise
    if ov >= 0:
        _noise_block(Q, ov, R @ Ainv_a, q2[1])
    if oa >= 0:
        _noise_block(Q, oa, R @ Ainv_g, q2[0])
    for k in range(2):
        ob = off[3 + k]
        if ob >= 0:
            for i in range(3):
                Q[ob + i, ob + i] += q2[2 + k, i]


class InsFQ:
    """Compiled :func:`F_ins` + :func:`Q_state` for one error-state layout.

    ``offsets``: ``{block: first index}`` of the INS blocks present in the layout (others are
    not estimated: their terms are skipped, like ``ErrorState(ignore_absent=True)``);
    the options are those of :func:`F_ins` and :func:`Q_state` (root-PSDs in SI).
    ``fq.add(nav, comp, mean, F, Q)`` adds the terms at the chunk means ``mean``
    (:class:`~navlab.ins.strapdown.Accumulated`) to the full ``F`` and ``Q`` (n, n) in place;
    ``fq(ctx, F, Q)`` does the same from a context (the ``ErrorState.F_Q`` hook).
    """

    def __init__(self, offsets: dict[str, int], *, scale_factors: bool = False,
                 misalignment: bool = False, gyro_bias_tau: float | None = None,
                 accel_bias_tau: float | None = None, gyro_arw: ArrayLike = 0.0,
                 accel_vrw: ArrayLike = 0.0, gyro_bias_rw: ArrayLike = 0.0,
                 accel_bias_rw: ArrayLike = 0.0, ellipsoid: Ellipsoid = WGS84,
                 omega_ie: float = OMEGA_IE) -> None:
        unknown = set(offsets) - set(FQ_BLOCKS)
        if unknown:
            raise ValueError(f"InsFQ: unknown blocks {sorted(unknown)}")
        self.off = np.array([int(offsets.get(b, -1)) for b in FQ_BLOCKS], dtype=np.int64)
        self.flags = np.array([int(scale_factors), int(misalignment)], dtype=np.int64)
        self.tau = np.array([-1.0 if t is None else _positive(nm, t) for nm, t in
                             (("gyro_bias_tau", gyro_bias_tau),
                              ("accel_bias_tau", accel_bias_tau))])
        Qn = Q_ins(gyro_arw, accel_vrw, gyro_bias_rw, accel_bias_rw)
        self.q2 = np.ascontiguousarray(np.stack([np.diag(Qn[k]) for k in NOISES]))
        self.a, self.e2, self.omega_ie = float(ellipsoid.a), float(ellipsoid.e2), float(omega_ie)

    def __call__(self, ctx, F: Array, Q: Array) -> None:
        """``ErrorState.F_Q`` hook: ``ctx`` carries ``nav``, ``comp`` and ``mean``
        (:class:`~navlab.estimation.models.base.NavContext`)."""
        self.add(ctx.nav, ctx.comp, ctx.mean, F, Q)

    def add(self, nav: NavState, comp: Compensation | None, mean: Accumulated, F: Array,
            Q: Array) -> None:
        """Add the terms at ``nav``, ``comp`` and the chunk means ``mean`` to F and Q."""
        comp = Compensation() if comp is None else comp
        _, R, f_L, Pf, Pw = _inputs(nav, None, None, comp, mean)
        _ins_FQ_kernel(nav.R_EL, float(nav.z_EB), nav.v_EB_L, np.ascontiguousarray(R),
                       np.ascontiguousarray(f_L), np.ascontiguousarray(Pf),
                       np.ascontiguousarray(Pw), comp.inverse("g"), comp.inverse("a"), self.a,
                       self.e2, self.omega_ie, self.off, self.flags, self.tau, self.q2, _MI, F,
                       Q)
