"""NavLab's magenta curve: the navigation equations alone (free inertial), no aiding after the
start.

:func:`free_inertial` integrates the dataset's IMU increments with the compiled navigation
equations (:func:`navlab.ins.integrate`) from the filter's first output sample — its
position, velocity and attitude, and its IMU-error estimates as a constant compensation. It
shows how far the IMU alone would have drifted (the vertical channel is left free, as the
unaided equations are).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from navlab import nvector as nv
from navlab.rotations import R2zyx, zyx2R

Array = NDArray[np.float64]

__all__ = ["FreeInertial", "free_inertial"]

#: Rows kept for plotting (every k-th IMU sample).
MAX_ROWS = 20000


@dataclass
class FreeInertial:
    """The free-inertial solution: ``t`` [s], ``n_EB_E``, ``z_EB`` [m], ``v_EB_N`` [m/s],
    ``roll``, ``pitch``, ``yaw`` [rad]; ``imu`` the stream integrated."""

    t: Array
    n_EB_E: Array
    z_EB: Array
    v_EB_N: Array
    roll: Array
    pitch: Array
    yaw: Array
    imu: str

    @property
    def height(self) -> Array:
        return -self.z_EB


def _imu_stream(result: Any, dataset: Any) -> tuple[str, Any] | None:
    streams = getattr(dataset, "streams", None) or {}
    text = getattr(result, "config_text", "") or ""
    name = None
    if text:
        import yaml

        try:
            cfg = yaml.safe_load(text) or {}
            imu = cfg.get("imu") if isinstance(cfg, dict) else None
            name = imu.get("stream", "imu") if isinstance(imu, dict) else None
        except yaml.YAMLError:
            name = None
    if name in streams and streams[name].kind == "imu":
        return name, streams[name]
    imus = [(n, s) for n, s in streams.items() if s.kind == "imu"]
    return imus[0] if len(imus) == 1 else None


def free_inertial(result: Any, dataset: Any, max_rows: int = MAX_ROWS) -> FreeInertial | None:
    """The navigation equations run on the IMU record after the filter's first output sample
    (up to the first gap or non-finite sample, which they cannot cross), or ``None`` when the
    dataset has no (unambiguous) IMU stream or too few IMU samples after it. Compensation:
    the filter's ``gyro_bias``, ``accel_bias``, ``gyro_scale``, ``accel_scale`` and misalignment
    estimates at that sample (zero for absent blocks)."""
    from navlab.ins import NavState, integrate
    from navlab.ins.strapdown import misalignment_from_angles

    got = _imu_stream(result, dataset)
    if got is None:
        return None
    name, imu = got
    f = result.filter
    t0 = float(f.t[0])
    t = np.asarray(imu.t, dtype=float)
    dt = np.broadcast_to(np.asarray(imu.fields["dt"], dtype=float), t.shape)
    first = int(np.searchsorted(t - dt, t0 - 1e-9 * max(1.0, abs(t0))))
    if first >= t.size:
        return None
    # the navigation cannot cross an IMU gap or a bad sample: stop before the first one
    dth_all = np.asarray(imu.fields["dtheta"], dtype=float)
    dv_all = np.asarray(imu.fields["dv"], dtype=float)
    bad = ~(np.isfinite(dth_all).all(axis=1) & np.isfinite(dv_all).all(axis=1) & (dt > 0))
    bad[first + 1:] |= np.abs(t[first + 1:] - dt[first + 1:] - t[first:-1]) > (
        1e-6 * dt[first + 1:] + 1e-9 * np.maximum(1.0, np.abs(t[first + 1:])))
    stop = first + int(np.argmax(bad[first:])) if bad[first:].any() else t.size
    if stop - first < 2:
        return None
    sl = slice(first, stop)
    dth, dv = dth_all[sl], dv_all[sl]
    R_BS = getattr(imu, "R_BS", None)
    if R_BS is not None and not np.allclose(R_BS, np.eye(3), rtol=0, atol=1e-15):
        R_BS = np.asarray(R_BS, dtype=float)
        dth, dv = dth @ R_BS.T, dv @ R_BS.T
    n0 = np.asarray(f.n_EB_E, dtype=float)[0]
    R_NB0 = zyx2R(float(np.ravel(f.yaw)[0]), float(np.ravel(f.pitch)[0]),
                  float(np.ravel(f.roll)[0]))
    v_E0 = nv.n_E2R_EN(n0) @ np.asarray(f.v_EB_N, dtype=float)[0]
    start = float(t[first] - dt[first])
    state0 = NavState.from_n_E(start, n0, float(np.ravel(f.z_EB)[0]), v_EB_E=v_E0, R_NB=R_NB0)
    est = {k: np.asarray(v, dtype=float)[0] for k, v in f.sensors.items()}
    mis = {k: misalignment_from_angles(est[b]) for k, b in (("g", "gyro_misalignment"),
                                                            ("a", "accel_misalignment"))
           if b in est}
    every = max(1, int(np.ceil((stop - first) / max(1, int(max_rows)))))
    sol = integrate(state0, t[sl], dt[sl], np.ascontiguousarray(dth), np.ascontiguousarray(dv),
                    bias_g=est.get("gyro_bias", 0.0), bias_a=est.get("accel_bias", 0.0),
                    scale_g=est.get("gyro_scale", 0.0), scale_a=est.get("accel_scale", 0.0),
                    mis_g=mis.get("g"), mis_a=mis.get("a"), every=every)
    yaw, pitch, roll = R2zyx(sol.R_NB)
    return FreeInertial(np.asarray(sol.t, dtype=float), np.asarray(sol.n_EB_E),
                        np.asarray(sol.z_EB, dtype=float).reshape(-1), np.asarray(sol.v_EB_N),
                        roll, pitch, yaw, name)
