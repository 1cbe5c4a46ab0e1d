"""INS error model: continuous-time error dynamics F, noise input G, PSDs Q, feedback and reset.

Error state (all "true − estimated", all decomposed in the *estimated* L frame; derivation and
sign conventions in ``docs/navigation_equations.md``), blocks of 3 keyed by name:

``pos``        ``[δθ_x, δθ_y, δz]``: horizontal small rotation of the position,
               ``n_true = exp(S(R_EL δθ)) n_est`` with ``δθ = [δθ_x, δθ_y, 0]`` [rad], and depth
               error ``δz = z_true − z_est`` [m]. Non-singular everywhere (no latitude).
``vel``        ``δv = R_LE v_EB_E,true − v_EB_L`` [m/s].
``att``        ``δψ``: ``R_EB,true = R_EL exp(S(δψ)) R_LB`` [rad] (Earth-referenced attitude
               error; the tilt relative to the true local level is ``δψ − δθ``).
``gyro_bias``  ``δb_g = b_g,true − b_g,est`` [rad/s];  ``acc_bias`` ``δb_a`` [m/s²].
``gyro_scale`` ``δs_g`` [-];  ``acc_scale`` ``δs_a`` [-] (optional).
``gyro_misalignment`` / ``acc_misalignment`` (6 each, optional): ``δm = m_true − m_est`` [rad] of
               the six off-diagonal elements of M (order
               :data:`~navlab.ins.strapdown.MISALIGNMENT_INDEX`, as in
               :func:`navlab.sim.errors.misalignment_matrix`).

The IMU model is ``raw = (I + S + M) true + b``; with the compensation
``(I + S + M)⁻¹(raw − b)`` the compensated rate errs by ``A⁻¹(δb + diag(ω) δs + δM ω)``.

Dynamics: ``d(δx)/dt = F δx + G w`` with white noises ``gyro_arw`` [rad/√s], ``acc_vrw``
[m/s/√s] (and ``gyro_bias_rw``, ``acc_bias_rw`` for random-walk/Gauss–Markov biases).
Blocks are plain numpy arrays in dicts keyed ``(row_block, col_block)``; absent = zero.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from navlab.earth import OMEGA_IE, WGS84, Ellipsoid, normal_gravity_sin2
from navlab.rotations import R2rotvec, rotvec2R, skew

from .strapdown import (
    MISALIGNMENT_INDEX,
    Accumulated,
    Compensation,
    NavState,
    misalignment_from_angles,
)

Array = NDArray[np.float64]

BLOCK_SIZES = {"pos": 3, "vel": 3, "att": 3, "gyro_bias": 3, "acc_bias": 3, "gyro_scale": 3,
               "acc_scale": 3, "gyro_misalignment": 6, "acc_misalignment": 6}
CORE_BLOCKS = ("pos", "vel", "att")
IMU_BLOCKS = ("gyro_bias", "acc_bias")
SCALE_BLOCKS = ("gyro_scale", "acc_scale")
MISALIGNMENT_BLOCKS = ("gyro_misalignment", "acc_misalignment")
NOISES = {"gyro_arw": 3, "acc_vrw": 3, "gyro_bias_rw": 3, "acc_bias_rw": 3}

__all__ = [
    "BLOCK_SIZES",
    "CORE_BLOCKS",
    "IMU_BLOCKS",
    "MISALIGNMENT_BLOCKS",
    "NOISES",
    "SCALE_BLOCKS",
    "F_ins",
    "G_ins",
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
    """Curvature operator in L (3×3, complex-safe): ``ṅ_L = K_L v_L``, horizontal only."""
    nz = -R_EL[2, 2]
    h = -z
    W2 = 1.0 - e2 * nz * nz
    W = np.sqrt(W2)
    Nh = a / W + h
    Mh = a * (1.0 - e2) / (W2 * W) + h
    c = a * e2 / (W2 * W * Mh * Nh)
    hL = np.array([R_EL[2, 0], R_EL[2, 1], 0.0 * nz])
    return np.diag([1.0, 1.0, 0.0]) / Nh + c * np.outer(hL, hL)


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
    acc_bias_tau: float | None = None,
    ellipsoid: Ellipsoid = WGS84,
    omega_ie: float = OMEGA_IE,
) -> dict[tuple[str, str], Array]:
    """Error dynamics blocks ``F[(row, col)]`` (3×3) at ``nav``.

    ``f_IB_B`` [m/s²], ``omega_IB_B`` [rad/s]: compensated IMU values; or ``mean`` from
    :func:`~navlab.ins.strapdown.propagate` (attitude-dependent blocks then use the means over
    the chunk). ``*_bias_tau`` [s]: first-order Gauss–Markov biases (None: random constant or
    random walk). ``scale_factors`` adds the ``gyro_scale``/``acc_scale`` columns,
    ``misalignment`` the ``gyro_misalignment``/``acc_misalignment`` columns (3×6).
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
    for row, key, P in (("vel", "acc", Pf), ("att", "gyro", Pw)):
        b, sc, mi = _imu_columns(R, P, comp.inverse(key[0]), scale_factors, misalignment)
        F[row, f"{key}_bias"] = b
        if scale_factors:
            F[row, f"{key}_scale"] = sc
        if misalignment:
            F[row, f"{key}_misalignment"] = mi
    if gyro_bias_tau is not None:
        F["gyro_bias", "gyro_bias"] = -np.eye(3) / _positive("gyro_bias_tau", gyro_bias_tau)
    if acc_bias_tau is not None:
        F["acc_bias", "acc_bias"] = -np.eye(3) / _positive("acc_bias_tau", acc_bias_tau)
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
        ("vel", "acc_vrw"): -R @ comp.inverse("a"),
        ("att", "gyro_arw"): -R @ comp.inverse("g"),
        ("gyro_bias", "gyro_bias_rw"): np.eye(3),
        ("acc_bias", "acc_bias_rw"): np.eye(3),
    }


def Q_ins(
    gyro_arw: ArrayLike, acc_vrw: ArrayLike, gyro_bias_rw: ArrayLike = 0.0,
    acc_bias_rw: ArrayLike = 0.0,
) -> dict[str, Array]:
    """White-noise PSDs (3×3, diagonal) from root-PSDs in SI: ARW [rad/√s], VRW [m/s/√s],
    bias driving noise [rad/s/√s], [m/s²/√s] (for Gauss–Markov: ``√(2σ²/τ)``)."""
    out = {}
    for name, q in (("gyro_arw", gyro_arw), ("acc_vrw", acc_vrw),
                    ("gyro_bias_rw", gyro_bias_rw), ("acc_bias_rw", acc_bias_rw)):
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
    acc_vrw: ArrayLike,
    gyro_bias_rw: ArrayLike = 0.0,
    acc_bias_rw: ArrayLike = 0.0,
    mean: Accumulated | None = None,
) -> dict[tuple[str, str], Array]:
    """State-space white-noise PSD blocks ``(G Q Gᵀ)[(row, col)]`` [unit²/s], for filters that
    take a PSD per error-state block (root-PSDs in SI as in :func:`Q_ins`)."""
    G = G_ins(nav, comp, mean=mean)
    Q = Q_ins(gyro_arw, acc_vrw, gyro_bias_rw, acc_bias_rw)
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
    exact: these errors enter the sensor model additively).
    """
    unknown = set(dx) - set(BLOCK_SIZES)
    if unknown:
        raise ValueError(f"apply_correction: unknown blocks {sorted(unknown)}")
    get = {k: np.asarray(dx.get(k, np.zeros(n)), dtype=float) for k, n in BLOCK_SIZES.items()}
    for k, val in get.items():
        n = BLOCK_SIZES[k]
        if val.shape != (n,) or not np.all(np.isfinite(val)):
            raise ValueError(f"apply_correction: block {k!r} must be {n} finite values, "
                             f"got {val}")
    p = get["pos"]
    R_EL = nav.R_EL @ rotvec2R([p[0], p[1], 0.0])
    v_E = nav.R_EL @ (nav.v_EB_L + get["vel"])
    R_EB = nav.R_EL @ rotvec2R(get["att"]) @ nav.R_LB
    new = NavState(nav.t, R_EL, nav.z_EB + p[2], R_EL.T @ v_E, R_EL.T @ R_EB,
                   nav.prev_dtheta.copy(), nav.prev_dv.copy(), nav.prev_dt)
    c = Compensation(comp.bias_g + get["gyro_bias"], comp.bias_a + get["acc_bias"],
                     comp.scale_g + get["gyro_scale"], comp.scale_a + get["acc_scale"],
                     comp.mis_g + misalignment_from_angles(get["gyro_misalignment"]),
                     comp.mis_a + misalignment_from_angles(get["acc_misalignment"]))
    return new, c


def reset_jacobian(dx: dict[str, ArrayLike]) -> dict[str, Array]:
    """Diagonal blocks of the reset Jacobian ``∂δx_after/∂δx_before`` for feedback ``dx``.

    ``δx_after ≈ J (δx − dx)``: ≈ I; first-order terms from the moved L frame
    (``exp(−S(δθ))``) and the rotation-vector composition of the attitude (``I + ½S(δψ)``).
    Blocks not listed are identity.
    """
    p = np.asarray(dx.get("pos", np.zeros(3)), dtype=float)
    psi = np.asarray(dx.get("att", np.zeros(3)), dtype=float)
    Rm = rotvec2R([-p[0], -p[1], 0.0])
    Jp = np.eye(3)
    return {"pos": Jp, "vel": Rm, "att": Rm @ (np.eye(3) + 0.5 * skew(psi))}
