"""Static coarse alignment: levelling from the mean specific force, heading by analytic
gyrocompassing from the mean angular rate, with the expected accuracy (honest initial σ).

Static vehicle, body fixed to the Earth: mean ``f_IB_B = −R_BN g_N`` gives roll and pitch;
the levelled mean rate ``ω_H = Ry(pitch) Rx(roll) ω_IB_B = [Ω cosφ cosψ, −Ω cosφ sinψ, −Ω sinφ]``
gives the heading ψ. Expected errors (1σ, small-error theory, ``docs/navigation_equations.md``):

* tilt ``σ_t = √(σ_ba² + q_a²/T) / g`` (accelerometer bias σ_ba [m/s²], VRW q_a [m/s/√s]);
* heading ``σ_ψ = √((σ_bg² + q_g²/T)/(Ω cosφ)² + (tanφ · σ_t)²)`` (gyro bias σ_bg [rad/s],
  ARW q_g [rad/√s]); where this exceeds ``max_sigma_yaw`` the gyros cannot find north and
  an external heading must be given.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from navlab.earth import OMEGA_IE, normal_gravity
from navlab.rotations import rot_x, rot_y, zyx2R

from .strapdown import NavState

Array = NDArray[np.float64]

__all__ = ["Alignment", "coarse_alignment"]


@dataclass
class Alignment:
    """Result of :func:`coarse_alignment`: angles [rad] of ``R_NB`` and their expected 1σ."""

    roll: float
    pitch: float
    yaw: float
    sigma_tilt: float
    sigma_yaw: float
    heading_from_gyros: bool
    mean_f_IB_B: Array
    mean_omega_IB_B: Array
    T: float

    @property
    def R_NB(self) -> Array:
        return zyx2R(self.yaw, self.pitch, self.roll)

    @property
    def P_att(self) -> Array:
        """Covariance [rad²] of the attitude error δψ (horizontal tilts, heading) in N or L."""
        return np.diag([self.sigma_tilt**2, self.sigma_tilt**2, self.sigma_yaw**2])

    def nav_state(self, t: float, lat: float, lon: float, height: float = 0.0,
                  wander_azimuth: float = 0.0) -> NavState:
        """Static navigation state at the aligned attitude."""
        return NavState.from_lat_lon(t, lat, lon, height, roll=self.roll, pitch=self.pitch,
                                     yaw=self.yaw, wander_azimuth=wander_azimuth)


def coarse_alignment(
    dt: ArrayLike,
    dtheta: ArrayLike,
    dv: ArrayLike,
    lat: float,
    height: float = 0.0,
    *,
    gyro_bias_sigma: float = 0.0,
    acc_bias_sigma: float = 0.0,
    gyro_arw: float = 0.0,
    acc_vrw: float = 0.0,
    yaw: float | None = None,
    sigma_yaw: float | None = None,
    max_sigma_yaw: float = np.deg2rad(10.0),
    omega_ie: float = OMEGA_IE,
    static_tolerance: float = 0.05,
) -> Alignment:
    """Align from static IMU increments (``dt`` [s], ``dtheta`` [rad], ``dv`` [m/s], (N, 3)).

    ``lat`` [rad] and ``height`` [m] of the site; sensor σ in SI (biases [rad/s], [m/s²],
    ARW [rad/√s], VRW [m/s/√s]). ``yaw``/``sigma_yaw``: an external heading used when given,
    or when gyrocompassing would be worse than ``max_sigma_yaw``. Raises ``ValueError`` when
    the mean specific force differs from gravity by more than ``static_tolerance`` [m/s²] plus
    5σ (the vehicle is not static) or when no heading can be found.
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
    T = float(dt.sum())
    f = dv.sum(axis=0) / T
    w = dtheta.sum(axis=0) / T
    g = float(normal_gravity(lat, height))
    sigma_f = np.hypot(acc_bias_sigma, acc_vrw / np.sqrt(T))
    if abs(np.linalg.norm(f) - g) > static_tolerance + 5.0 * sigma_f:
        raise ValueError(f"coarse_alignment: |mean f_IB_B| = {np.linalg.norm(f):.4f} m/s² but "
                         f"gravity is {g:.4f} m/s²: the vehicle is not static")
    roll = float(np.arctan2(-f[1], -f[2]))
    pitch = float(np.arctan2(f[0], np.hypot(f[1], f[2])))
    w_H = rot_y(pitch) @ rot_x(roll) @ w
    sigma_tilt = float(sigma_f / g)
    sigma_w = np.hypot(gyro_bias_sigma, gyro_arw / np.sqrt(T))
    horiz = omega_ie * np.cos(lat)
    sy_gyro = float(np.hypot(sigma_w / horiz if horiz > 0 else np.inf,
                             np.tan(lat) * sigma_tilt))
    use_gyro = yaw is None and sy_gyro <= max_sigma_yaw
    if use_gyro:
        yaw_out, sy = float(np.arctan2(-w_H[1], w_H[0])), sy_gyro
    else:
        if yaw is None or sigma_yaw is None:
            raise ValueError(
                f"coarse_alignment: gyrocompassing σ_yaw = {np.rad2deg(sy_gyro):.3g}° exceeds "
                f"max_sigma_yaw = {np.rad2deg(max_sigma_yaw):.3g}°; give yaw and sigma_yaw"
            )
        yaw_out, sy = float(yaw), float(sigma_yaw)
    return Alignment(roll, pitch, yaw_out, sigma_tilt, sy, use_gyro, f, w, T)
