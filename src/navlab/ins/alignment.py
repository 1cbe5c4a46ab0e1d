"""Initial alignment from data: static levelling and gyrocompassing with the joint posterior of
attitude and IMU biases (:func:`coarse_alignment`), and heading from the GNSS course once
moving (:func:`course_heading`, :func:`heading_back_to`). Derivations:
``docs/drive_0708.md`` ("Alignment from the first IMU sample") and
``docs/navigation_equations.md``.

Static vehicle, body fixed to the Earth: the window means ``f̄ = R_BN(−g_N) + b_a + n_a`` and
``w̄ = R_BN ω_IE_N + b_g + n_g`` (white noise of σ ``q/√T``). The analytic solution levels from
``f̄`` and takes the heading from the levelled mean rate
``ω_H = Ry(pitch) Rx(roll) w̄ = [Ω cosφ cosψ, −Ω cosφ sinψ, −Ω sinφ]``. About it, with
``R_NB,true = exp(S δψ) R̂_NB`` (δψ in N) and the biases in N components, the residuals are
linear in ``x = [δψ, b_g,N, b_a,N]``::

    y_f = R̂_NB f̄ + g_N = δψ × g_N + b_a,N + n      (x, y: tilt + horizontal bias; z: b_a,D)
    y_w = R̂_NB w̄ − ω_N = ω_N × δψ + b_g,N + n      (y: −Ω(sinφ δψ_x + cosφ δψ_z) + b_g,E)

With diffuse attitude priors (1 rad; or the given heading with its σ) and the biases' σ as
priors, one linear Gaussian update gives the posterior mean (applied to attitude and bias
estimates) and the **joint** covariance :attr:`Alignment.P` of attitude and biases. Its
marginals are the classical formulas — tilt ``σ_t = √(σ_ba² + q_a²/T)/g``, heading
``σ_ψ = √((σ_bg² + q_g²/T)/(Ω cosφ)² + (tanφ σ_t)²)`` — and it also carries what those drop:
tilt ↔ horizontal accelerometer bias and heading ↔ east gyro bias are almost fully correlated,
and the vertical accelerometer error (``g − |f̄|``, e.g. a scale-factor error × g) and the
north/down gyro biases are measured. Handing all of it to the filter is what makes the filter
start consistent (session-2 gyrocompassing finding, docs/drive_0708.md).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from navlab.earth import OMEGA_IE, normal_gravity
from navlab.rotations import R2zyx, rot_x, rot_y, rotvec2R, skew, zyx2R

from .strapdown import Compensation, NavState, integrate

Array = NDArray[np.float64]

__all__ = ["Alignment", "coarse_alignment", "course_heading", "heading_back_to"]

_DIFFUSE = 1.0  # rad: prior σ of an attitude angle the data are to determine


@dataclass
class Alignment:
    """Result of :func:`coarse_alignment`: angles [rad] of ``R_NB``, their expected 1σ, the
    bias estimates ``bias_g`` [rad/s], ``bias_a`` [m/s²] (B axes) and ``P`` (9, 9), the joint
    covariance of ``[δψ (N), δb_g (B), δb_a (B)]`` (errors true − estimate)."""

    roll: float
    pitch: float
    yaw: float
    sigma_tilt: float
    sigma_yaw: float
    heading_from_gyros: bool
    mean_f_IB_B: Array
    mean_omega_IB_B: Array
    T: float
    bias_g: Array
    bias_a: Array
    P: Array
    accel_bias_prior_var: Array
    """Prior variance [m²/s⁴] per body axis of the accelerometer error at rest: bias plus
    the scale-factor and misalignment errors times the static specific force."""

    @property
    def R_NB(self) -> Array:
        return zyx2R(self.yaw, self.pitch, self.roll)

    @property
    def P_att(self) -> Array:
        """Covariance [rad²] of the attitude error δψ (horizontal tilts, heading) in N."""
        return self.P[:3, :3].copy()

    def compensation(self) -> Compensation:
        """The bias estimates as an IMU :class:`~navlab.ins.strapdown.Compensation`."""
        return Compensation(bias_g=self.bias_g.copy(), bias_a=self.bias_a.copy())

    def nav_state(self, t: float, lat: float, lon: float, height: float = 0.0,
                  wander_azimuth: float = 0.0) -> NavState:
        """Static navigation state at the aligned attitude."""
        return NavState.from_lat_lon(t, lat, lon, height, roll=self.roll, pitch=self.pitch,
                                     yaw=self.yaw, wander_azimuth=wander_azimuth)


def _wrap(a: float) -> float:
    return float((a + np.pi) % (2.0 * np.pi) - np.pi)


def coarse_alignment(
    dt: ArrayLike,
    dtheta: ArrayLike,
    dv: ArrayLike,
    lat: float,
    height: float = 0.0,
    *,
    gyro_bias_sigma: float = 0.0,
    accel_bias_sigma: float = 0.0,
    gyro_arw: float = 0.0,
    accel_vrw: float = 0.0,
    gyro_bias_q: float = 0.0,
    accel_bias_q: float = 0.0,
    accel_scale_sigma: float = 0.0,
    accel_mis_sigma: float = 0.0,
    yaw: float | None = None,
    sigma_yaw: float | None = None,
    max_sigma_yaw: float = np.deg2rad(10.0),
    omega_ie: float = OMEGA_IE,
    static_tolerance: float = 0.05,
) -> Alignment:
    """Align from static IMU increments (``dt`` [s], ``dtheta`` [rad], ``dv`` [m/s], (N, 3),
    body axes).

    ``lat`` [rad] and ``height`` [m] of the site; sensor σ in SI (biases [rad/s], [m/s²],
    ARW [rad/√s], VRW [m/s/√s], bias random-walk root-PSDs ``*_bias_q`` [rad/s/√s],
    [m/s²/√s]: the bias at the window's end differs from its mean by σ² = q²T/3, added to
    the bias covariance). ``accel_scale_sigma`` [-] and ``accel_mis_sigma`` [rad] (each of the six
    misalignment angles): at rest they act as a bias ``(S + M) f̄`` (a vertical
    ``s_z·g``, a horizontal ``m·g``), so they widen the accelerometer-bias prior and the tilt σ
    (the estimated "bias" then holds them). ``yaw``/``sigma_yaw``: an external heading (a
    prior, combined with the gyros' information), required when gyrocompassing would be worse
    than ``max_sigma_yaw``.
    Raises ``ValueError`` when the mean specific force differs from gravity by more than
    ``static_tolerance`` [m/s²] plus 5σ (the vehicle is not static) or when no heading can be
    found.
    """
    dtheta = np.asarray(dtheta, dtype=float)
    dv = np.asarray(dv, dtype=float)
    if dtheta.ndim != 2 or dtheta.shape[1] != 3 or dv.shape != dtheta.shape:
        raise ValueError(f"coarse_alignment: dtheta and dv must be (N, 3), got {dtheta.shape}, "
                         f"{dv.shape}")
    dt = np.broadcast_to(np.asarray(dt, dtype=float), (len(dtheta),))
    if np.any(dt <= 0) or not np.all(np.isfinite(dt)):
        raise ValueError("coarse_alignment: dt must be finite and positive")
    for name, arr in (("dtheta", dtheta), ("dv", dv)):
        if not np.all(np.isfinite(arr)):
            i = int(np.argmax(~np.isfinite(arr).all(axis=1)))
            raise ValueError(f"coarse_alignment: non-finite {name} in row {i}")
    if (yaw is None) != (sigma_yaw is None):
        raise ValueError("coarse_alignment: give both yaw and sigma_yaw, or neither")
    T = float(dt.sum())
    f = dv.sum(axis=0) / T
    w = dtheta.sum(axis=0) / T
    g = float(normal_gravity(lat, height))
    sigma_f = (np.hypot(accel_bias_sigma, accel_vrw / np.sqrt(T))
               + accel_scale_sigma * np.linalg.norm(f))
    if abs(np.linalg.norm(f) - g) > static_tolerance + 5.0 * sigma_f:
        raise ValueError(f"coarse_alignment: |mean f_IB_B| = {np.linalg.norm(f):.4f} m/s² but "
                         f"gravity is {g:.4f} m/s²: the vehicle is not static")
    roll = float(np.arctan2(-f[1], -f[2]))
    pitch = float(np.arctan2(f[0], np.hypot(f[1], f[2])))
    w_H = rot_y(pitch) @ rot_x(roll) @ w
    yaw_gyro = float(np.arctan2(-w_H[1], w_H[0]))
    yaw0 = yaw_gyro if yaw is None else float(yaw)
    R_NB0 = zyx2R(yaw0, pitch, roll)

    # linear Gaussian update of x = [δψ_N, b_g,N, b_a,N] about the analytic solution
    c, s = np.cos(lat), np.sin(lat)
    g_N = np.array([0.0, 0.0, g])
    w_N = omega_ie * np.array([c, 0.0, -s])
    y = np.concatenate([R_NB0 @ f + g_N, R_NB0 @ w - w_N])
    if yaw is not None:  # the prior heading enters as its own residual row (zero: yaw0 = yaw)
        y = np.append(y, 0.0)
    H = np.zeros((y.size, 9))
    H[:3, :3] = -skew(g_N)          # δψ × g_N
    H[:3, 6:] = np.eye(3)
    H[3:6, :3] = skew(w_N)          # ω_N × δψ
    H[3:6, 3:6] = np.eye(3)
    # noise floors for noise-free input: levelling stays with the accelerometers
    r = [max(accel_vrw**2 / T, (1e-9 * g) ** 2)] * 3 + \
        [max(gyro_arw**2 / T, (1e-6 * omega_ie) ** 2)] * 3
    if yaw is not None:
        H[6, 2] = 1.0
        r.append(float(sigma_yaw) ** 2)
    # square-root information least squares (whitened rows; bias components with σ = 0 are
    # known and dropped): stable from diffuse priors to noise-free data
    fb2 = f**2
    var_a = (accel_bias_sigma**2 + accel_scale_sigma**2 * fb2
             + accel_mis_sigma**2 * (fb2.sum() - fb2))
    # the accelerometer prior is diagonal in B; in N components it is R̂_NB diag R̂_BN
    sd_prior = np.array([_DIFFUSE] * 3 + [gyro_bias_sigma] * 3 + [0.0] * 3)
    act = np.flatnonzero(sd_prior > 0)
    sq = np.sqrt(np.asarray(r))
    w_prior = 1.0 / sd_prior[act]
    if yaw is not None:  # the given heading is the prior (its row above), not the diffuse one
        w_prior[act == 2] = 0.0
    prior_rows = [np.diag(w_prior)]
    if np.all(var_a > 0):  # b_a,N ~ N(0, R̂_NB diag(var_a) R̂_BN): rows diag(1/σ) R̂_BN b_a,N
        act = np.concatenate([act, [6, 7, 8]])
        prior_rows = [np.hstack([prior_rows[0], np.zeros((len(w_prior), 3))]),
                      np.hstack([np.zeros((3, len(w_prior))),
                                 R_NB0.T / np.sqrt(var_a)[:, None]])]
    elif np.any(var_a > 0):
        raise ValueError("coarse_alignment: the accelerometer-bias prior must be > 0 on all "
                         "axes or on none")
    A = np.vstack([H[:, act] / sq[:, None], *prior_rows])
    b = np.concatenate([y / sq, np.zeros(A.shape[0] - y.size)])
    U, sv, Vt = np.linalg.svd(A, full_matrices=False)
    x = np.zeros(9)
    x[act] = Vt.T @ ((U.T @ b) / sv)
    P_N = np.zeros((9, 9))
    P_N[np.ix_(act, act)] = (Vt.T / sv**2) @ Vt
    # apply the correction; biases to body axes (first order: R̂_BN)
    R_NB = rotvec2R(x[:3]) @ R_NB0
    yaw_c, pitch_c, roll_c = (float(a) for a in R2zyx(R_NB))
    Tm = np.zeros((9, 9))
    Tm[:3, :3] = np.eye(3)
    Tm[3:6, 3:6] = R_NB0.T
    Tm[6:, 6:] = R_NB0.T
    P = Tm @ P_N @ Tm.T
    idx = np.arange(3)
    P[3 + idx, 3 + idx] += gyro_bias_q**2 * T / 3.0
    P[6 + idx, 6 + idx] += accel_bias_q**2 * T / 3.0
    P = 0.5 * (P + P.T)
    sy = float(np.sqrt(P[2, 2]))
    use_gyro = yaw is None
    if use_gyro and not sy <= max_sigma_yaw:
        raise ValueError(
            f"coarse_alignment: gyrocompassing σ_yaw = {np.rad2deg(sy):.3g}° exceeds "
            f"max_sigma_yaw = {np.rad2deg(max_sigma_yaw):.3g}°; give yaw and sigma_yaw"
        )
    sigma_tilt = float(np.sqrt(max(P[0, 0], P[1, 1])))
    return Alignment(roll_c, pitch_c, _wrap(yaw_c), sigma_tilt, sy, use_gyro, f, w, T,
                     R_NB0.T @ x[3:6], R_NB0.T @ x[6:], P, var_a)


def course_heading(v_EA_N: ArrayLike, C_v_N: ArrayLike, omega_IB_B: ArrayLike,
                   R_NB: ArrayLike, p_BA_B: ArrayLike = (0.0, 0.0, 0.0),
                   sigma_slip: float = np.deg2rad(1.0)) -> tuple[float, float]:
    """Yaw [rad] of the body from the GNSS course and its σ [rad].

    ``v_EA_N`` the antenna velocity (N-E-D) [m/s] with covariance ``C_v_N`` (3, 3);
    ``omega_IB_B`` [rad/s] and ``R_NB`` the body rate and attitude at that time (for the lever
    arm ``p_BA_B`` [m]: ``v_EB = v_EA − R_NB(ω × l)``; Earth rate neglected, < 1e-6 m/s per m).
    The body moves along its x axis (no side-slip, a car or a ship in a straight line):
    yaw = course of the horizontal body-origin velocity; σ² = σ_cross-track²/speed² +
    ``sigma_slip``² (slip and the mounting's yaw error)."""
    v = np.asarray(v_EA_N, dtype=float) - np.asarray(R_NB, dtype=float) @ np.cross(
        np.asarray(omega_IB_B, dtype=float), np.asarray(p_BA_B, dtype=float))
    speed = float(np.hypot(v[0], v[1]))
    if not speed > 0:
        raise ValueError("course_heading: zero horizontal speed, no course")
    chi = float(np.arctan2(v[1], v[0]))
    u = np.array([-np.sin(chi), np.cos(chi), 0.0])
    var_ct = float(u @ np.asarray(C_v_N, dtype=float) @ u)
    return chi, float(np.sqrt(max(var_ct, 0.0) / speed**2 + sigma_slip**2))


def heading_back_to(nav0: NavState, comp: Compensation, dt: ArrayLike, dtheta: ArrayLike,
                    dv: ArrayLike, yaw_end: float, iterations: int = 3) -> float:
    """The yaw at ``nav0.t`` [rad] for which the strapdown attitude, integrated over the
    increments (``dt``, ``dtheta``, ``dv``, compensated by ``comp``), ends at ``yaw_end``.

    A rotation of the start about the local vertical rotates the whole attitude history about
    it (exactly for a non-rotating N; the Earth and transport rates make it a fixed point,
    reached in two or three iterations)."""
    roll, pitch, yaw0 = (float(a) for a in nav0.roll_pitch_yaw)
    wa = float(nav0.wander_azimuth)
    for _ in range(iterations):
        start = NavState.from_n_E(nav0.t, nav0.n_EB_E, float(nav0.z_EB), v_EB_E=nav0.v_EB_E,
                                  R_NB=zyx2R(yaw0, pitch, roll), wander_azimuth=wa)
        sol = integrate(start, None, dt, dtheta, dv, bias_g=comp.bias_g, bias_a=comp.bias_a,
                        scale_g=comp.scale_g, scale_a=comp.scale_a, mis_g=comp.mis_g,
                        mis_a=comp.mis_a, vertical_aid=float(nav0.z_EB))
        d = _wrap(yaw_end - float(sol.final.roll_pitch_yaw[2]))
        yaw0 = _wrap(yaw0 + d)
        if abs(d) < 1e-12:
            break
    return yaw0
