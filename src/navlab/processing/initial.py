"""The filter's initial state (:class:`FilterInit`) from the ``init`` configuration section:
given values, coarse alignment on a static window, the truth (simulations), or ``auto`` —
navlab's own alignment from the first IMU sample (levelling on the static start, heading by
gyrocompassing, a compass/GNSS-heading stream or the first steady GNSS course carried back
through the gyros; ``docs/drive_0708.md``). Also :func:`imu_arrays`, the validated IMU
increments every stage of the estimator reads."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from navlab import nvector as nv
from navlab.data.errors import DatasetError
from navlab.earth import OMEGA_IE, WGS84, normal_gravity
from navlab.estimation.blocks import ErrorState
from navlab.ins import Compensation, NavState, coarse_alignment
from navlab.processing.config import ConfigError, InitConfig
from navlab.rotations import skew, zyx2R
from navlab.sensors.imu import ImuErrorModel
from navlab.units import from_si

Array = NDArray[np.float64]

__all__ = [
    "FilterInit",
    "alignment_summary",
    "imu_arrays",
    "init_from_config",
    "pos_jacobian_NED",
    "rotate_increments",
    "truth_nav",
]


def pos_jacobian_NED(R_EL: Array, z_EB: Array, ellipsoid=WGS84, R_NL: Array | None = None
                     ) -> Array:
    """``∂(δp_N, δp_E, δp_D)/∂(δθ_x, δθ_y, δz)`` [m/rad, m/rad, 1] (..., 3, 3).

    The ``pos`` error block is the small rotation ``δθ`` (in L) of the n-vector plus the depth
    error; a rotation ``ω`` (in N) moves the position by ``[−ω_y (M+h), ω_x (N+h), δz]``.
    ``R_NL``: the wander-azimuth rotation when the caller has it (else from ``R_EL``)."""
    R_EL = np.asarray(R_EL, dtype=float)
    n = -R_EL[..., :, 2]
    lat = nv.n_E2lat_lon(n)[0]
    h = -np.asarray(z_EB, dtype=float)
    M = ellipsoid.meridian_radius(lat) + h
    N = ellipsoid.transverse_radius(lat) + h
    if R_NL is None:
        R_NL = np.swapaxes(nv.n_E2R_EN(n), -1, -2) @ R_EL
    J = np.zeros((*np.shape(h), 3, 3))
    # δθ_N = R_NL δθ_L (horizontal; R_NL is a rotation about down)
    J[..., 0, :2] = -M[..., None] * R_NL[..., 1, :2]
    J[..., 1, :2] = N[..., None] * R_NL[..., 0, :2]
    J[..., 2, 2] = 1.0
    return J


@dataclass
class FilterInit:
    """Initial navigation state and its uncertainty.

    ``nav``: the initial :class:`~navlab.ins.NavState` (its ``t`` is the start time);
    ``sigma_pos_N`` N-E-D [m], ``sigma_vel_N`` [m/s], ``sigma_att_N`` [rad] (tilt about north,
    tilt about east, heading); ``P_att`` optionally the full attitude covariance in N [rad²];
    ``comp``: initial IMU compensation (default zero); ``P_align`` optionally the joint
    covariance (9, 9) of ``[δψ (N), δb_g (B), δb_a (B)]`` from an alignment
    (:attr:`navlab.ins.Alignment.P`): it replaces the ``att``, ``gyro_bias`` and ``accel_bias``
    blocks of the initial covariance and their cross-covariances (:meth:`P0`); ``P_nav``
    optionally the joint covariance (6, 6) of ``[δv (N), δψ (N)]`` (a moving start: a velocity
    measured in B turns with the heading error), replacing the ``vel`` and ``att`` blocks
    after ``P_align``."""

    nav: NavState
    sigma_pos_N: Array
    sigma_vel_N: Array
    sigma_att_N: Array
    comp: Compensation = field(default_factory=Compensation)
    P_att: Array | None = None
    P_align: Array | None = None
    P_nav: Array | None = None
    info: dict[str, Any] = field(default_factory=dict)
    """How the state was found (alignment window, heading source, …), for the result/report."""

    def P0(self, layout: ErrorState) -> Array:
        """The initial covariance for ``layout``: its block-diagonal ``P0`` with the alignment's
        joint block (attitude rotated N → L) when ``P_align`` is given; blocks the layout
        does not have are dropped (marginalised)."""
        P = layout.P0()
        if self.P_align is not None:
            P = self._joint(P, layout, self.P_align, ("att", "gyro_bias", "accel_bias"))
        if self.P_nav is not None:
            P = self._joint(P, layout, self.P_nav, ("vel", "att"))
        return P

    def _joint(self, P: Array, layout: ErrorState, A: Array, names: tuple[str, ...]) -> Array:
        """``P`` with the blocks ``names`` (3 each; ``att`` and ``vel`` given in N) and their
        cross-covariances replaced by the joint ``A``."""
        A = np.asarray(A, dtype=float)
        k = 3 * len(names)
        if A.shape != (k, k) or not np.all(np.isfinite(A)):
            raise ValueError(f"FilterInit.{'P_nav' if names[0] == 'vel' else 'P_align'}: "
                             f"expected a finite ({k}, {k}) matrix, got {A.shape}")
        R_LN = self.nav.R_NL.T
        parts = [(nm, i, R_LN if nm in ("att", "vel") else np.eye(3))
                 for i, nm in enumerate(names) if nm in layout]
        for na, ia, Ta in parts:
            for nb, ib, Tb in parts:
                P[layout.slice(na), layout.slice(nb)] = \
                    Ta @ A[3 * ia:3 * ia + 3, 3 * ib:3 * ib + 3] @ Tb.T
        return 0.5 * (P + P.T)

    def block_P0(self) -> dict[str, Array]:
        """Initial covariances of the ``pos``, ``vel``, ``att`` blocks (in the L conventions)."""
        R_NL = self.nav.R_NL
        J = pos_jacobian_NED(self.nav.R_EL, self.nav.z_EB)
        Ji = np.linalg.inv(J)
        out = {}
        for name, sig in (("pos", self.sigma_pos_N), ("vel", self.sigma_vel_N),
                          ("att", self.sigma_att_N)):
            s = np.broadcast_to(np.asarray(sig, dtype=float), (3,))
            if not np.all(np.isfinite(s)) or np.any(s < 0):
                raise ValueError(f"FilterInit: sigma of {name!r} must be finite and >= 0, "
                                 f"got {s}")
            D = np.diag(s**2)
            if name == "att" and self.P_att is not None:
                D = np.asarray(self.P_att, dtype=float)
            out[name] = Ji @ D @ Ji.T if name == "pos" else R_NL.T @ D @ R_NL
            out[name] = 0.5 * (out[name] + out[name].T)
        return out


def truth_nav(truth: Any, t0: float) -> NavState:
    """The true navigation state at ``t0`` [s] (``init.mode: truth``); a ConfigError when
    there is no truth or no truth sample at ``t0``."""
    if truth is None:
        raise ConfigError("init.mode: 'truth' needs a dataset with truth")
    i = int(np.searchsorted(np.asarray(truth.t), t0 - 1e-9))
    if i >= len(truth.t) or abs(float(truth.t[i]) - t0) > 1e-6:
        raise ConfigError(f"init.mode 'truth': the truth has no sample at t0 = {t0} s")
    R_EL = np.asarray(truth.R_EL[i])
    return NavState(t0, R_EL, float(truth.z_EB[i]), R_EL.T @ np.asarray(truth.v_EB_E[i]),
                    np.asarray(truth.R_LB[i]))


def init_from_config(cfg: InitConfig, imu_stream: Any, imu_model: ImuErrorModel,
                     truth: Any = None, streams: Mapping[str, Any] | None = None,
                     filter_streams: Any = None, bank: Any = None) -> FilterInit:
    """:class:`FilterInit` from the ``init`` section: given values, coarse alignment on the
    first ``alignment_duration`` of IMU data, ``auto`` (static start, heading by gyrocompassing or
    GNSS course, position from GNSS; needs the aiding ``streams`` by name), or the truth at
    the start (simulations). ``filter_streams``: the names of the streams the filter processes
    (``None``: all of ``streams``), so ``auto`` does not count their information twice.
    ``bank``: the :class:`~navlab.processing.inmotion.FilterBank` (the filter's own models) the
    in-motion alignment of a moving start runs; without it a moving start needs ``init.yaw``."""
    t, dt, dth, dv = imu_arrays(imu_stream)
    if cfg.t0 is not None and not t[0] - dt[0] - 1e-9 <= cfg.t0 <= t[-1]:
        raise ConfigError(f"init.t0: {cfg.t0:g} s is outside the IMU record "
                          f"[{t[0] - dt[0]:g}, {t[-1]:g}] s")
    if cfg.mode == "auto":
        return _auto_init(cfg, t, dt, dth, dv, imu_model, streams, filter_streams, bank)
    t_start = float(t[0] - dt[0]) if cfg.t0 is None else float(cfg.t0)
    s_pos, s_vel = np.array(cfg.sigma_pos), np.array(cfg.sigma_vel)
    s_att = np.array(cfg.sigma_att)
    if cfg.mode == "truth":
        return FilterInit(truth_nav(truth, t_start), s_pos, s_vel, s_att, info={"mode": "truth"})
    lat, lon = cfg.lat, cfg.lon
    if cfg.mode == "given":
        if cfg.yaw is None:
            raise ConfigError("init.yaw: required with init.mode 'given'")
        nav = NavState.from_lat_lon(t_start, lat, lon, cfg.height, v_EB_N=cfg.v_EB_N,
                                    roll=cfg.roll, pitch=cfg.pitch,
                                    yaw=cfg.yaw,
                                    wander_azimuth=cfg.wander_azimuth)
        return FilterInit(nav, s_pos, s_vel, s_att, info={"mode": "given"})
    # alignment
    sel = _window(t, dt, t_start, t_start + cfg.alignment_duration)
    if sel.sum() < 2:
        raise ConfigError(f"init.alignment_duration: fewer than 2 IMU samples in the window "
                          f"[{t_start}, {t_start + cfg.alignment_duration}] s")
    if (cfg.yaw is None) != (cfg.sigma_yaw is None):
        raise ConfigError("init.yaw, init.sigma_yaw: give both or neither with "
                          "init.mode 'alignment'")
    try:
        al = coarse_alignment(dt[sel], dth[sel], dv[sel], lat, cfg.height,
                              gyro_bias_sigma=imu_model.gyro_bias_sigma,
                              accel_bias_sigma=imu_model.accel_bias_sigma,
                              gyro_arw=imu_model.gyro_arw, accel_vrw=imu_model.accel_vrw,
                              gyro_bias_q=imu_model.gyro_bias_q,
                              accel_bias_q=imu_model.accel_bias_q,
                              accel_scale_sigma=imu_model.accel_scale_sigma,
                              accel_mis_sigma=imu_model.accel_mis_sigma,
                              yaw=cfg.yaw, sigma_yaw=cfg.sigma_yaw)
    except ValueError as exc:  # the window's data do not allow an alignment
        raise ConfigError(f"init.mode 'alignment' (init.alignment_duration = "
                          f"{cfg.alignment_duration:g} s "
                          f"from t = {t_start:g} s): {exc}") from None
    t_al = float(t[sel][-1])
    nav = al.nav_state(t_al, lat, lon, cfg.height, cfg.wander_azimuth)
    # the filter starts after the window: the alignment's joint posterior (attitude, biases
    # and their correlations) and bias estimates are its prior — nothing is counted twice
    return FilterInit(nav, s_pos, s_vel, np.sqrt(np.diag(al.P_att)), comp=al.compensation(),
                      P_att=al.P_att, P_align=al.P,
                      info={"mode": "alignment", "window_s": [float(t[sel][0] - dt[sel][0]),
                                                              t_al],
                            "heading_source": "gyrocompass" if al.heading_from_gyros
                            else "given"})


def _window(t: Array, dt: Array, t0: float, t1: float) -> NDArray[np.bool_]:
    """The IMU samples of the window ``[t0, t1]`` [s]: those whose interval's middle is in it
    (a window of ``k`` intervals holds ``k`` samples although the stamps jitter)."""
    mid = t - 0.5 * dt
    return (mid >= t0) & (mid <= t1)


def _init_stream(streams: Mapping[str, Any] | None, name: str | None, kind: str | tuple,
                 key: str) -> Any:
    """The stream ``name`` (of ``kind``) or, with ``name`` None, the one stream of that kind."""
    streams = {} if streams is None else streams
    kinds = (kind,) if isinstance(kind, str) else tuple(kind)
    want = " or ".join(repr(k) for k in kinds)
    if name is not None:
        if name not in streams:
            raise ConfigError(f"init.{key}: no stream {name!r} among {sorted(streams)}")
        if getattr(streams[name], "kind", None) not in kinds:
            raise ConfigError(f"init.{key}: stream {name!r} is of kind "
                              f"{getattr(streams[name], 'kind', None)!r}, expected {want}")
        return streams[name]
    found = [s for s in streams.values() if getattr(s, "kind", None) in kinds]
    if len(found) > 1:
        raise ConfigError(f"init.{key}: several streams of kind {want} "
                          f"({sorted(s.name for s in found)}); name one")
    return found[0] if found else None


def _valid_rows(stream: Any, field_name: str) -> tuple[Array, Array, Array]:
    """``t, value (K, 3), cov (K, 3, 3)`` of the usable samples of a 3-vector stream, by the
    filter's own rules (:func:`~navlab.estimation.models.base.stream_samples`: quality ≥ 1,
    finite value and σ/covariance; a negative variance is an error naming the sample)."""
    from navlab.estimation.models.base import stream_samples

    smp = stream_samples(stream, field_name, 3)
    t = np.asarray(stream.t, dtype=float)
    return t[smp.valid], smp.z[smp.valid], smp.R[smp.valid]


#: aiding kinds whose samples say the vehicle moves: (field, components, speed lower bound)
def _speed_norm(z: Array) -> Array:
    return np.linalg.norm(z, axis=1)


def _beam_speed(z: Array) -> Array:
    # radial beam velocities r = B v with unit beam vectors: |v| ≥ |r| / σ_max(B) ≥ |r| / 2
    # for 4 beams (σ_max² ≤ trace BᵀB = 4)
    return np.linalg.norm(z, axis=1) / 2.0


SPEED_KINDS: dict[str, tuple[str, int, Any]] = {
    "dvl_bottom_track": ("v_ES_S", 3, _speed_norm),
    "dvl_water_track": ("v_WS_S", 3, _speed_norm),
    "dvl_beams": ("v_beam", 4, _beam_speed),
    "odometer": ("speed", 1, _speed_norm),
}


def _stream_speed(stream: Any, field_name: str, m: int, fn: Any) -> tuple[Array, Array, Array]:
    """``t``, speed (lower bound) [m/s] and its σ [m/s] of the valid samples of a speed
    stream (σ 0 when the stream gives none)."""
    from navlab.estimation.models.base import stream_samples

    has_sigma = getattr(stream, "sigma", None) is not None or \
        getattr(stream, "cov", None) is not None
    smp = stream_samples(stream, field_name, m, None if has_sigma else np.zeros(m))
    ts = np.asarray(stream.t, dtype=float)[smp.valid]
    z, R = smp.z[smp.valid], smp.R[smp.valid]
    sig = np.sqrt(np.max(np.diagonal(R, axis1=1, axis2=2), axis=1))
    return ts, fn(z), sig


def _static_end(cfg: InitConfig, t: Array, dt: Array, dth: Array, dv: Array,
                imu: ImuErrorModel, streams: Mapping[str, Any] | None, t_s: float,
                lat: float, h: float, R_EN0: Array) -> tuple[float, str]:
    """End [s] of the static window from ``t_s`` and why it ends there: at most
    ``init.alignment_duration``; earlier where any evidence of motion starts — a speed
    stream (DVL bottom/water track, DVL beams, odometer: speed ≥ ``static_max_speed`` and 4σ;
    GNSS velocity: horizontal speed likewise), a ``vehicle_control`` stream reporting
    propulsion (``|prop_rate|`` ≥ ``static_max_prop_rate``) or the IMU itself (1 s block
    means: ``|ω̄|`` off the Earth rate, or ``ω̄`` changing from the first block, by more than
    ``static_max_rate`` and 5σ of the gyro noise and bias; ``|f̄|`` off gravity or ``f̄``
    changing by more than ``static_max_accel`` and 5σ) — 0.5 s before the last still
    sample of a stream, the start of the moving IMU block. A vehicle in steady straight
    motion looks static to an IMU: only a speed stream can tell."""
    tol = 1e-6
    t_e = t_s + cfg.alignment_duration
    why = f"init.alignment_duration = {cfg.alignment_duration} s"
    for s in (streams or {}).values():
        kind = getattr(s, "kind", None)
        if kind == "gnss_velocity":
            tv, vE, CvE = _valid_rows(s, "v_ES_E")
            vN = np.einsum("ij,kj->ki", R_EN0.T, vE)
            CN = np.einsum("ij,kjl,lm->kim", R_EN0.T, CvE, R_EN0)
            speed = np.hypot(vN[:, 0], vN[:, 1])
            sig = np.sqrt(np.linalg.eigvalsh(CN[:, :2, :2])[:, -1])
            what = f"the horizontal GNSS speed of {s.name!r}"
        elif kind in SPEED_KINDS:
            tv, speed, sig = _stream_speed(s, *SPEED_KINDS[kind])
            what = f"the speed of {s.name!r} ({kind})"
        elif kind == "vehicle_control":  # propulsion: |propeller rate| [rev/s]
            tv, speed, sig = _stream_speed(s, "prop_rate", 1, _speed_norm)
        else:
            continue
        if kind == "vehicle_control":
            thr, unit, crit = cfg.static_max_prop_rate, "rev/s", "init.static_max_prop_rate"
            what = f"the propeller rate of {s.name!r} (vehicle_control)"
        else:
            thr, unit, crit = np.maximum(cfg.static_max_speed, 4 * sig), "m/s", \
                "init.static_max_speed and 4σ"
        moving = (tv >= t_s - tol) & (speed >= thr)
        if not moving.any():
            continue
        k = int(np.argmax(moving))
        if tv[k] - 1e-9 < t_e:  # 0.5 s before the last slow epoch: motion starts earlier
            before = tv[(tv < tv[k]) & (tv >= t_s - tol)]
            t_e = float(before[-1]) - 0.5 if before.size else t_s
            why = f"{what} reaches {speed[k]:.2f} {unit} (≥ {crit}) at t = {tv[k]:.3f} s"
    # the IMU: 1 s blocks of the window
    i0 = int(np.searchsorted(t - dt, t_s - 1e-9))
    i1 = int(np.searchsorted(t, t_e + 1e-9, side="right"))
    if i1 > i0:
        Tb = 1.0
        blk = np.floor((t[i0:i1] - dt[i0:i1] - t_s) / Tb + 1e-9).astype(np.int64)
        nb = int(blk[-1]) + 1
        T = np.bincount(blk, dt[i0:i1], nb)
        ok = T > 0
        w = np.stack([np.bincount(blk, dth[i0:i1, j], nb) for j in range(3)], 1)[ok] / \
            T[ok, None]
        f = np.stack([np.bincount(blk, dv[i0:i1, j], nb) for j in range(3)], 1)[ok] / \
            T[ok, None]
        t_blk = t_s + Tb * np.flatnonzero(ok)
        Tk = T[ok]
        g = float(normal_gravity(lat, h))
        sw = np.hypot(imu.gyro_bias_sigma, imu.gyro_arw / np.sqrt(Tk))
        sf = np.hypot(imu.accel_bias_sigma, imu.accel_vrw / np.sqrt(Tk)) + \
            imu.accel_scale_sigma * g
        dw = np.sqrt(2.0) * imu.gyro_arw / np.sqrt(np.minimum(Tk, Tk[0]))
        df = np.sqrt(2.0) * imu.accel_vrw / np.sqrt(np.minimum(Tk, Tk[0]))
        bad = ((np.abs(np.linalg.norm(w, axis=1) - OMEGA_IE) >
                np.maximum(cfg.static_max_rate, 5 * sw))
               | (np.linalg.norm(w - w[0], axis=1) > np.maximum(cfg.static_max_rate, 5 * dw))
               | (np.abs(np.linalg.norm(f, axis=1) - g) > np.maximum(cfg.static_max_accel,
                                                                     5 * sf))
               | (np.linalg.norm(f - f[0], axis=1) > np.maximum(cfg.static_max_accel, 5 * df)))
        if bad.any():
            k = int(np.argmax(bad))
            t_e = float(t_blk[k])
            why = (f"the IMU moves in the 1 s block from t = {t_blk[k]:.3f} s (|ω̄| = "
                   f"{np.rad2deg(np.linalg.norm(w[k])):.4f} °/s, |f̄| = "
                   f"{np.linalg.norm(f[k]):.4f} m/s²; init.static_max_rate, "
                   "init.static_max_accel)")
    return t_e, why


def _auto_init(cfg: InitConfig, t: Array, dt: Array, dth: Array, dv: Array,
               imu: ImuErrorModel, streams: Mapping[str, Any] | None,
               filter_streams: Any = None, bank: Any = None) -> FilterInit:
    """``init.mode: auto`` — see :class:`~navlab.processing.config.InitConfig` and
    docs/drive_0708.md ("Alignment from the first IMU sample"). ``filter_streams``: names of
    the streams the filter itself processes (``None``: all of ``streams``)."""
    from navlab.ins.alignment import course_heading, heading_back_to
    from navlab.rotations import R2zyx, zyx2R

    tol = 1e-6
    t_s = float(t[0] - dt[0]) if cfg.t0 is None else float(cfg.t0)
    gpos = _init_stream(streams, cfg.gnss_position_stream, "gnss_position",
                        "gnss_position_stream")
    gvel = _init_stream(streams, cfg.gnss_velocity_stream, "gnss_velocity",
                        "gnss_velocity_stream")
    hstr = _init_stream(streams, cfg.heading_stream, ("compass", "gnss_heading"),
                        "heading_stream")
    fs = set(streams or {}) if filter_streams is None else set(filter_streams)
    given_pos = "lat" in cfg.model_fields_set or "lon" in cfg.model_fields_set
    if given_pos:
        lat, lon, h = cfg.lat, cfg.lon, cfg.height
    elif gpos is None:
        raise ConfigError("init.mode 'auto': no init.lat/lon and no gnss_position stream "
                          "to take the initial position from")
    else:
        tp, pE, CpE = _valid_rows(gpos, "p_ES_E")
        if not np.any(tp >= t_s - 1.0):
            raise ConfigError(f"init.mode 'auto': stream {gpos.name!r} has no valid position "
                              f"after t = {t_s:.3f} s; give init.lat/lon/height")
        n_A, z_A = nv.p_EB_E2n_EB_E(pE[np.argmax(tp >= t_s - 1.0)])
        lat, lon = (float(a) for a in nv.n_E2lat_lon(n_A))
        h = float(-z_A)
    R_EN0 = nv.n_E2R_EN(nv.lat_lon2n_E(lat, lon))
    # ---- the static window: from t_s until any stream (speed of a DVL, odometer or GNSS
    # velocity; the IMU's own rates and specific force) first says the vehicle moves
    t_e, why = _static_end(cfg, t, dt, dth, dv, imu, streams, t_s, lat, h, R_EN0)
    tv = np.zeros(0)
    if gvel is not None:
        tv, vE, CvE = _valid_rows(gvel, "v_ES_E")
        vN0 = np.einsum("ij,kj->ki", R_EN0.T, vE)
    sel = _window(t, dt, t_s, t_e)
    T_w = float(dt[sel].sum())
    # the window holds whole IMU intervals (time stamps jitter): one as long as
    # static_min_duration passes
    if T_w < cfg.static_min_duration - 0.5 * float(np.median(dt)):
        if cfg.heading in ("auto", "given") and (cfg.yaw is not None or bank is not None):
            return _moving_start(cfg, (t, dt, dth, dv), imu, streams, t_s, why,
                                 None if given_pos else gpos, bank)
        raise ConfigError(
            f"init.mode 'auto': no static start: static for {T_w:.2f} s from t = {t_s:.3f} s "
            f"({why}; init.static_min_duration = {cfg.static_min_duration} s), and nothing "
            "gives the heading of a moving start: set init.yaw and init.sigma_yaw"
            + ("" if cfg.heading in ("auto", "given") else
               f" with init.heading 'given' or 'auto' (it is {cfg.heading!r})"))
    t_e = float(t[sel][-1])
    if not given_pos:
        near = np.flatnonzero((tp >= t_s - 1.0) & (tp <= t_e + tol))
        if near.size == 0:
            raise ConfigError(f"init.mode 'auto': stream {gpos.name!r} has no valid position in "
                              f"the static window [{t_s - 1.0:.3f}, {t_e:.3f}] s; give "
                              "init.lat/lon/height")
        j = int(near[np.argmin(np.abs(tp[near] - t_s))])
        n_A, z_A = nv.p_EB_E2n_EB_E(pE[j])
        lat, lon = (float(a) for a in nv.n_E2lat_lon(n_A))
        h = float(-z_A)
    common = {"gyro_bias_sigma": imu.gyro_bias_sigma, "accel_bias_sigma": imu.accel_bias_sigma,
              "gyro_arw": imu.gyro_arw, "accel_vrw": imu.accel_vrw,
              "gyro_bias_q": imu.gyro_bias_q, "accel_bias_q": imu.accel_bias_q,
              "accel_scale_sigma": imu.accel_scale_sigma, "accel_mis_sigma": imu.accel_mis_sigma}
    W = (dt[sel], dth[sel], dv[sel], lat, h)
    info: dict[str, Any] = {"mode": "auto", "window_s": [t_s, t_e], "window_end": why}
    # ---- heading: gyrocompassing; else the better of a heading stream and the GNSS course
    # carried back through the gyros; else given
    al, cross_D, src, cands = None, 0.0, cfg.heading, []
    if src == "auto" and cfg.yaw is not None:  # a typed heading comes first
        src = "given"
    if src in ("auto", "gyrocompass"):
        try:
            al = coarse_alignment(*W, max_sigma_yaw=cfg.max_sigma_yaw, **common)
            src = "gyrocompass"
        except ValueError as exc:
            if src == "gyrocompass" or "max_sigma_yaw" not in str(exc):
                raise ConfigError(f"init (mode 'auto'): {exc}") from None
            info["gyrocompass"] = str(exc)
    if al is None and src in ("auto", "gnss_course") and gvel is not None and tv.size:
        al0 = coarse_alignment(*W, yaw=0.0, sigma_yaw=np.pi, **common)
        R_EN = R_EN0
        vN = vN0
        sp = np.hypot(vN[:, 0], vN[:, 1])
        chi = np.arctan2(vN[:, 1], vN[:, 0])
        r_D = al0.R_NB[2]
        rate_D = (dth @ r_D) / dt  # levelled yaw rate [rad/s] of every IMU sample
        k_c = None
        for k in np.flatnonzero((tv > t_e) & (sp >= cfg.course_min_speed)):
            a = tv[k] - cfg.course_steady_duration
            w = (tv >= a - tol) & (tv <= tv[k] + tol)
            rows = (t > a) & (t <= tv[k])
            turn = abs(float(np.angle(np.exp(1j * (chi[k] - chi[w][0])))))
            if a >= t_e and np.all(sp[w] >= cfg.course_min_speed) and (
                    not rows.any() or abs(float(np.mean(rate_D[rows]))) <=
                    cfg.course_max_rate) and turn <= cfg.course_max_rate * \
                    max(cfg.course_steady_duration, 0.25):
                k_c = int(k)
                break
        if k_c is None:
            if src == "gnss_course":
                raise ConfigError(f"init.heading 'gnss_course': stream {gvel.name!r} never "
                                  f"reaches init.course_min_speed = "
                                  f"{cfg.course_min_speed} m/s with a steady course after "
                                  f"the static start (ends {t_e:.3f} s)")
            info["gnss_course"] = "never moving fast and steadily enough"
        else:
            t_c = float(tv[k_c])
            i_c = min(int(np.searchsorted(t, t_c - tol)), t.size - 1)
            om_c = dth[i_c] / dt[i_c] - al0.bias_g
            C_N = R_EN.T @ CvE[k_c] @ R_EN
            course, s_course = course_heading(vN[k_c], C_N, om_c,
                                              zyx2R(chi[k_c], al0.pitch, al0.roll),
                                              np.asarray(getattr(gvel, "p_BS_B", np.zeros(3))),
                                              cfg.sigma_slip)
            rows = (t > t_s + tol) & (t <= t_c + tol)
            D = t_c - t_e  # noise after the window is not in the bias estimate
            al_c = al0
            for _ in range(2):
                nav0 = al_c.nav_state(t_s, lat, lon, h)
                psi0 = heading_back_to(nav0, al_c.compensation(), dt[rows], dth[rows],
                                       dv[rows], course)
                var_bD = float(r_D @ al_c.P[3:6, 3:6] @ r_D)
                s_psi0 = float(np.sqrt(s_course**2 + D**2 * var_bD + imu.gyro_arw**2 * D))
                al_c = coarse_alignment(*W, yaw=psi0, sigma_yaw=s_psi0, **common)
            cands.append((s_psi0, "gnss_course", al_c, D * var_bD, gvel.name in fs,
                          {"course_t_s": t_c, "course_deg": float(np.rad2deg(course)),
                           "sigma_course_deg": float(np.rad2deg(s_course)),
                           "speed_mps": float(sp[k_c])}))
    if al is None and src in ("auto", "heading_stream") and hstr is not None:
        from navlab.estimation.models.base import stream_samples

        smp = stream_samples(hstr, "heading", 1)
        inw = np.flatnonzero((np.asarray(hstr.t) >= t_s - tol) & (np.asarray(hstr.t) <= t_e)
                             & smp.valid)
        got = [(smp.z[i], smp.R[i]) for i in inw]
        if not got:
            if src == "heading_stream":
                raise ConfigError(f"init.heading 'heading_stream': stream {hstr.name!r} has no "
                                  f"valid heading in the static window [{t_s:.3f}, {t_e:.3f}] s")
            info["heading_stream"] = f"no valid {hstr.name!r} sample in the static window"
        else:
            # circular mean; σ of one sample (heading errors are correlated in time: no √n)
            hd = float(np.angle(np.mean(np.exp(1j * np.array([g[0][0] for g in got])))))
            s_h = float(np.sqrt(np.median([g[1][0, 0] for g in got]))) \
                if cfg.heading_stream_sigma is None else cfg.heading_stream_sigma
            al0 = coarse_alignment(*W, yaw=0.0, sigma_yaw=np.pi, **common)
            R_BS = np.asarray(getattr(hstr, "R_BS", np.eye(3)), dtype=float)
            # the stream gives the yaw of R_NS = R_NB R_BS; a turn Δ about down adds Δ to it
            psi = hd - float(R2zyx(zyx2R(0.0, al0.pitch, al0.roll) @ R_BS)[0])
            al_h = coarse_alignment(*W, yaw=(psi + np.pi) % (2 * np.pi) - np.pi, sigma_yaw=s_h,
                                    **common)
            cands.append((s_h, "heading_stream", al_h, 0.0, hstr.name in fs,
                          {"heading_stream": hstr.name, "n_heading_samples": len(got)}))
    reobserved = src == "gyrocompass"
    if al is None and cands:
        _, src, al, cross_D, reobserved, extra = min(cands, key=lambda c: c[0])
        info.update(extra)
    if al is None and cfg.yaw is not None and src in ("auto", "given"):
        reobserved = False
        if cfg.sigma_yaw is None:
            raise ConfigError("init.sigma_yaw: required with init.yaw in mode 'auto'")
        # the typed heading is the prior the window's gyros refine; the filter sees the
        # window again, so its σ stays the typed one (below)
        al = coarse_alignment(*W, yaw=cfg.yaw, sigma_yaw=cfg.sigma_yaw,
                              **common)
        src = "given"
    if al is None:
        raise ConfigError(
             "init.mode 'auto': no heading — the gyros cannot find north "
             f"({info.get('gyrocompass', 'not tried')}), the GNSS course is unavailable "
             f"({info.get('gnss_course', 'no gnss_velocity stream')}), no heading stream "
             f"({info.get('heading_stream', 'none')}), and init.yaw/sigma_yaw are not "
             "given")
    info["heading_source"] = src
    R_NB = al.R_NB
    if not given_pos:  # body origin = antenna − R_EN R_NB p_BA_B
        p_EB_E = pE[j] - nv.n_E2R_EN(n_A) @ R_NB @ np.asarray(gpos.p_BS_B, dtype=float)
        n_B, z_B = nv.p_EB_E2n_EB_E(p_EB_E)
        lat, lon = (float(a) for a in nv.n_E2lat_lon(n_B))
        h = float(-z_B)
        R_EN_B = nv.n_E2R_EN(n_B)
        s_pos = np.sqrt(np.clip(np.diag(R_EN_B.T @ CpE[j] @ R_EN_B), 0.0, None))
        info["position_from"] = {"stream": gpos.name, "t_s": float(tp[j])}
    else:
        s_pos = np.array(cfg.sigma_pos)
    nav = al.nav_state(t_s, lat, lon, h, cfg.wander_azimuth)
    # The filter runs through the window again with its aiding data, so what it can see there
    # itself (tilt ↔ accelerometer bias, horizontal gyro biases, the gyrocompass heading) starts
    # from the priors — the alignment only gives the linearisation point. What it cannot see
    # while static is handed over: the vertical gyro bias (the window's mean rate) and a course
    # heading with its correlation to that bias (ψ0 = course − ∫(ω − b̂) dt).
    P = np.zeros((9, 9))
    P[0, 0] = P[1, 1] = al.sigma_tilt**2
    r_D = R_NB[2]
    var_bD = float(r_D @ al.P[3:6, 3:6] @ r_D)
    R_BN = R_NB.T
    P[3:6, 3:6] = R_BN @ np.diag([imu.gyro_bias_sigma**2] * 2 + [var_bD]) @ R_NB
    P[6:, 6:] = np.diag(al.accel_bias_prior_var)
    # a heading the filter re-observes itself (gyrocompassing through ZUPTs, a heading or GNSS
    # velocity stream it processes) starts from 3σ, so it is not counted twice
    P[2, 2] = (3.0 * al.sigma_yaw) ** 2 if reobserved else al.sigma_yaw**2
    if src == "given":
        P[2, 2] = float(cfg.sigma_yaw) ** 2
    P[2, 3:6] = P[3:6, 2] = cross_D * r_D
    info["sigma_yaw_deg"] = float(np.rad2deg(np.sqrt(P[2, 2])))
    return FilterInit(nav, s_pos, np.array(cfg.sigma_vel), np.sqrt(np.diag(P[:3, :3])),
                      comp=al.compensation(), P_att=P[:3, :3], P_align=P, info=info)


def _velocity_source(cfg: InitConfig, streams: Mapping[str, Any] | None, t_s: float,
                     L: float) -> tuple[str, Any, Array, Array, Array]:
    """The velocity source of a moving start: ``(kind, stream, t, value, cov)`` of the valid
    samples in ``[t_s, t_s + L]`` — a DVL bottom track (``v_ES_S``, sensor axes; of several,
    the first by name) or else a GNSS velocity (``v_ES_E``)."""
    dvls = sorted((n for n, s in (streams or {}).items()
                   if getattr(s, "kind", None) == "dvl_bottom_track"))
    dvl = streams[dvls[0]] if dvls else None  # several: the first by name
    for kind, s, fld in (("dvl", dvl, "v_ES_S"),
                         ("gnss", _init_stream(streams, cfg.gnss_velocity_stream,
                                               "gnss_velocity", "gnss_velocity_stream"),
                          "v_ES_E")):
        if s is None:
            continue
        tv, z, C = _valid_rows(s, fld)
        keep = (tv >= t_s - 1e-6) & (tv <= t_s + L + 1e-6)
        if keep.sum() >= 2:
            return kind, s, tv[keep], z[keep], C[keep]
    raise ConfigError(
        f"init.mode 'auto': a moving start needs its initial velocity from a DVL bottom track "
        f"or a GNSS velocity stream with 2 valid samples in the first {L:g} s (none among "
        f"{sorted(streams or {})}): give init.mode 'given' with init.v_EB_N")


def _rate_at(t: Array, dt: Array, dth: Array, tk: Array) -> Array:
    """The IMU's ``ω_IB_B`` [rad/s] of the increments holding the times ``tk`` (K, 3)."""
    i = np.clip(np.searchsorted(t, tk - 1e-9), 0, t.size - 1)
    return dth[i] / dt[i, None]


def _moving_start(cfg: InitConfig, imu_arr: tuple, imu: ImuErrorModel,
                  streams: Mapping[str, Any] | None, t_s: float, why: str, gpos: Any,
                  bank: Any) -> FilterInit:
    """:class:`FilterInit` at ``t_s`` of a vehicle moving from the start
    (:mod:`navlab.processing.inmotion`); ``why``: what showed the motion; ``gpos``: the GNSS
    position stream for the position (``None``: ``init.lat``/``lon``/``height``); ``bank``: a
    :class:`~navlab.processing.inmotion.FilterBank` of the filter's own models (``None``: a
    typed ``init.yaw`` is required)."""
    t, dt, dth, dv = imu_arr
    L = max(float(cfg.static_min_duration), 5.0)  # the levelling window [s]
    kind, vs, tk, z, C = _velocity_source(cfg, streams, t_s, L)
    # position (the body origin: a GNSS fix is corrected per heading below)
    if gpos is None:
        lat, lon, h = cfg.lat, cfg.lon, cfg.height
        fix = None
    else:
        tp, pE, CpE = _valid_rows(gpos, "p_ES_E")
        near = np.flatnonzero((tp >= t_s - 1.0) & (tp <= t_s + L))
        if near.size == 0:
            raise ConfigError(f"init.mode 'auto': stream {gpos.name!r} has no valid position "
                              f"in [{t_s - 1.0:.3f}, {t_s + L:.3f}] s; give init.lat/lon/height")
        j = int(near[0])
        fix = (pE[j], CpE[j], float(tp[j]))
        n_A, z_A = nv.p_EB_E2n_EB_E(pE[j])
        lat, lon = (float(a) for a in nv.n_E2lat_lon(n_A))
        h = float(-z_A)
    g = float(normal_gravity(lat, h))
    R_EN = nv.n_E2R_EN(nv.lat_lon2n_E(lat, lon))
    om = _rate_at(t, dt, dth, tk)
    floor = float(cfg.static_max_accel)  # unmodelled acceleration [m/s²] (levelling, velocity)
    # the velocity in B (DVL: v_EB_B = R_BS v_ES_S − ω × p_BS_B) or N (GNSS)
    if kind == "dvl":
        R_BS = np.asarray(getattr(vs, "R_BS", np.eye(3)), dtype=float)
        l_B = np.asarray(getattr(vs, "p_BS_B", np.zeros(3)), dtype=float)
        v_B = z @ R_BS.T - np.cross(om, l_B)
        a_B = np.mean(np.cross(om, v_B), axis=0) + (v_B[-1] - v_B[0]) / (tk[-1] - tk[0])
        C_B = R_BS @ C[0] @ R_BS.T + np.eye(3) * ((0.01 * np.linalg.norm(v_B[0])) ** 2
                                                  + (floor * (tk[0] - t_s)) ** 2)
    else:
        v_N0 = R_EN.T @ z[0]
        a_B = np.zeros(3)
        C_N0 = R_EN.T @ C[0] @ R_EN + np.eye(3) * (floor * (tk[0] - t_s)) ** 2
    # levelling on the first L seconds with the vehicle's acceleration removed
    sel = (t - dt >= t_s - 1e-9) & (t <= t_s + L + 1e-9)
    f = dv[sel].sum(axis=0) / dt[sel].sum() - a_B
    roll = float(np.arctan2(-f[1], -f[2]))
    pitch = float(np.arctan2(f[0], np.hypot(f[1], f[2])))
    # the acceleration's error: the velocity noise of the difference over the DVL span and the
    # neglected Coriolis term 2Ω|v| (DVL); a GNSS velocity cannot be turned into B without the
    # heading, so its whole horizontal acceleration goes into the σ
    span = float(tk[-1] - tk[0])
    sv = float(np.sqrt(np.max(np.diagonal(C, axis1=1, axis2=2))))
    if kind == "dvl":
        extra = np.sqrt(2.0) * sv / span + 2.0 * OMEGA_IE * float(np.linalg.norm(v_B[0]))
    else:
        extra = np.sqrt(2.0) * sv / span + float(np.linalg.norm(z[-1] - z[0])) / span
    s_tilt = float(np.sqrt(imu.accel_bias_sigma**2 + imu.accel_vrw**2 / L + extra**2) / g)
    info: dict[str, Any] = {"mode": "auto", "start": "moving", "window_end": why,
                            "window_s": [t_s, t_s], "velocity_from": vs.name,
                            "level_window_s": [t_s, t_s + L]}

    def member(yaw: float, s_yaw: float) -> FilterInit:
        R_NB = zyx2R(yaw, pitch, roll)
        if kind == "dvl":
            v_N = R_NB @ v_B[0]
            Cv = R_NB @ C_B @ R_NB.T
        else:
            v_N, Cv = v_N0, C_N0
        la, lo, hh = lat, lon, h
        s_pos = np.array(cfg.sigma_pos)
        if fix is not None:  # body origin = antenna − R_EN R_NB p_BA_B
            p_EB_E = fix[0] - R_EN @ R_NB @ np.asarray(gpos.p_BS_B, dtype=float)
            n_B, z_B = nv.p_EB_E2n_EB_E(p_EB_E)
            la, lo = (float(a) for a in nv.n_E2lat_lon(n_B))
            hh = float(-z_B)
            s_pos = np.sqrt(np.clip(np.diag(R_EN.T @ fix[1] @ R_EN), 0.0, None))
        nav = NavState.from_lat_lon(t_s, la, lo, hh, v_EB_N=v_N, roll=roll, pitch=pitch,
                                    yaw=yaw, wander_azimuth=cfg.wander_azimuth)
        P = np.zeros((9, 9))
        P[0, 0] = P[1, 1] = s_tilt**2
        P[2, 2] = s_yaw**2
        P[3:6, 3:6] = np.eye(3) * imu.gyro_bias_sigma**2
        P[6:, 6:] = np.eye(3) * (imu.accel_bias_sigma**2 + (imu.accel_scale_sigma * g) ** 2)
        Pn = np.zeros((6, 6))  # [δv, δψ] in N: a DVL velocity turns with the heading error
        Pn[3:, 3:] = P[:3, :3]
        Sv = -skew(v_N) if kind == "dvl" else np.zeros((3, 3))
        Pn[:3, 3:] = Sv @ P[:3, :3]
        Pn[3:, :3] = Pn[:3, 3:].T
        Pn[:3, :3] = Sv @ P[:3, :3] @ Sv.T + Cv
        return FilterInit(nav, s_pos, np.sqrt(np.diag(Pn[:3, :3])),
                          np.sqrt(np.diag(P[:3, :3])), P_att=P[:3, :3], P_align=P, P_nav=Pn,
                          info=dict(info))

    if cfg.yaw is not None:
        if cfg.sigma_yaw is None:
            raise ConfigError("init.sigma_yaw: required with init.yaw in mode 'auto'")
        ini = member(float(cfg.yaw), float(cfg.sigma_yaw))
        ini.info.update(heading_source="given",
                        sigma_yaw_deg=float(np.rad2deg(cfg.sigma_yaw)))
        return ini
    if not cfg.in_motion or bank is None or not bank.aided:
        reason = ("init.in_motion is off" if not cfg.in_motion else
                  "no velocity-aiding stream (DVL, GNSS velocity, odometer) among the filter's "
                  "streams" if bank is not None else "no filter models given")
        raise ConfigError(
            f"init.mode 'auto': the vehicle moves from the start ({why}) and nothing gives "
            f"the heading ({reason}): set init.yaw and init.sigma_yaw")
    refine = list(cfg.in_motion_refine)
    t_end = t_s + float(cfg.in_motion_duration)
    stages, centre, width = [], 0.0, 2.0 * np.pi
    for n in [int(cfg.in_motion_hypotheses)] + [int(m) for m in refine if m > 1]:
        # n members spaced `step` over `width`; member i: "the heading is in its cell", a
        # uniform over the cell moment-matched, σ = step/√12
        step = width / n
        yaws = [float(np.angle(np.exp(1j * (centre + step * (i - (n - 1) / 2 if width <
                                                               2 * np.pi else i)))))
                for i in range(n)]
        s_yaw = step / np.sqrt(12.0)
        members = [member(y, s_yaw) for y in yaws]
        ll = bank(members, t_end)
        w = np.exp(ll - ll.max())
        k = int(np.argmax(ll))
        stages.append({"yaw_deg": [float(np.rad2deg(y)) for y in yaws],
                       "sigma_yaw_deg": float(np.rad2deg(s_yaw)),
                       "log_likelihood": [float(x) for x in ll],
                       "weight": [float(x) for x in w / w.sum()], "chosen": k})
        # the refinement covers `in_motion_refine_span` of the winner's cells (the truth
        # may lie just beyond the winner's own cell)
        centre, width = yaws[k], step * float(cfg.in_motion_refine_span)
    ini = members[k]
    ini.info.update(heading_source="in_motion", sigma_yaw_deg=stages[-1]["sigma_yaw_deg"],
                    in_motion={"duration_s": float(cfg.in_motion_duration), "stages": stages})
    return ini


def alignment_summary(init: FilterInit) -> dict[str, Any]:
    """What the initialisation found, as plain data (the result's ``meta['alignment']`` and the
    report): ``init.info`` (``mode``, ``window_s``, ``heading_source``, …; ``mode`` ``given``
    when empty), the initial ``t_s``, ``roll_deg``/``pitch_deg``/``yaw_deg`` of ``R_NB``,
    their σ ``sigma_att_deg`` (N frame), ``sigma_pos_m``, ``sigma_vel_mps`` (N-E-D) and the
    bias estimates ``gyro_bias_dph`` [°/h] and ``accel_bias_mg`` [mg] (sensor axes)."""
    rpy = [float(np.rad2deg(a)) for a in init.nav.roll_pitch_yaw]
    out: dict[str, Any] = {"mode": "given", **init.info}
    out.update({"t_s": float(init.nav.t), "roll_deg": rpy[0], "pitch_deg": rpy[1],
                "yaw_deg": rpy[2],
                "sigma_att_deg": np.rad2deg(np.asarray(init.sigma_att_N, dtype=float)),
                "sigma_pos_m": np.asarray(init.sigma_pos_N, dtype=float),
                "sigma_vel_mps": np.broadcast_to(np.asarray(init.sigma_vel_N, dtype=float),
                                                 (3,)).copy(),
                "gyro_bias_dph": from_si(np.asarray(init.comp.bias_g, dtype=float), "deg/h"),
                "accel_bias_mg": from_si(np.asarray(init.comp.bias_a, dtype=float), "mg")})
    return out


def lever_arm_velocity_N(imu: Any, t_v: float, R_NB: Array, R_EN: Array,
                         p_BS_B: Array) -> Array:
    """``R_NB (ω_EB_B × p_BS_B)`` [m/s, N]: how much faster than the body origin a sensor point
    ``p_BS_B`` [m, B] moves, so ``v_EB_N = v_ES_N − R_NB (ω_EB_B × p_BS_B)``. The body rate
    ``ω_EB_B = ω_IB_B − R_BN ω_IE_N`` is the ``imu`` increment's holding ``t_v`` [s] (its
    ``R_BS`` applied); ``R_EN`` the local level frame at the position (Earth rate)."""
    l_B = np.asarray(p_BS_B, dtype=float)
    if not np.any(l_B != 0):
        return np.zeros(3)
    ti, dti, dth, _ = imu_arrays(imu)
    k = min(int(np.searchsorted(ti, float(t_v) - 1e-9)), ti.size - 1)
    R_NB = np.asarray(R_NB, dtype=float)
    w_IE_N = np.asarray(R_EN, dtype=float).T @ np.array([0.0, 0.0, OMEGA_IE])
    w_EB_B = dth[k] / dti[k] - R_NB.T @ w_IE_N
    return R_NB @ np.cross(w_EB_B, l_B)


def rotate_increments(R_BS: Array, x: Array) -> Array:
    """``x_B = R_BS x_S`` of increments ``x`` (..., 3) in explicit products and sums of a
    fixed order — not a matrix product, whose summation order (BLAS, FMA) depends on the
    number of rows — so one sample (the streaming filter) and a whole record (the batch
    filter) get the same bits."""
    x = np.asarray(x, dtype=float)
    R = np.asarray(R_BS, dtype=float)
    return (x[..., 0, None] * R[:, 0] + x[..., 1, None] * R[:, 1]) + x[..., 2, None] * R[:, 2]


def imu_arrays(imu: Any) -> tuple[Array, Array, Array, Array]:
    """``t, dt, dtheta, dv`` of an IMU stream (``navlab.data.Stream`` of kind ``imu`` or any
    object with ``t, dt, dtheta, dv``), increments rotated to B with the stream's ``R_BS``."""
    fields = getattr(imu, "fields", None)
    if fields is not None:
        try:
            dt, dth, dv = fields["dt"], fields["dtheta"], fields["dv"]
        except KeyError as e:
            raise DatasetError(f"IMU stream {getattr(imu, 'name', '?')!r}: missing field "
                               f"{e.args[0]!r}") from None
    else:
        dt, dth, dv = imu.dt, imu.dtheta, imu.dv
    t = np.asarray(imu.t, dtype=float)
    dt = np.broadcast_to(np.asarray(dt, dtype=float), t.shape).copy()
    dth = np.asarray(dth, dtype=float)
    dv = np.asarray(dv, dtype=float)
    R_BS = getattr(imu, "R_BS", None)
    if R_BS is not None and not np.allclose(R_BS, np.eye(3), rtol=0, atol=1e-15):
        R_BS = np.asarray(R_BS, dtype=float)
        dth, dv = rotate_increments(R_BS, dth), rotate_increments(R_BS, dv)
    if t.ndim != 1 or t.size < 1:
        raise DatasetError("IMU stream: t must be (N,) with N >= 1")
    for name, a in (("dtheta", dth), ("dv", dv)):
        if a.shape != (t.size, 3):
            raise DatasetError(f"IMU stream field {name!r}: expected shape ({t.size}, 3), got "
                               f"{a.shape}")
        bad = ~np.isfinite(a).all(axis=1)
        if bad.any():
            raise DatasetError(f"IMU stream field {name!r}: non-finite value in row "
                               f"{int(np.argmax(bad))}")
    if np.any(~(dt > 0)):
        i = int(np.argmax(~(dt > 0)))
        raise DatasetError(f"IMU stream field 'dt': must be positive, row {i} has {dt[i]}")
    if t.size > 1 and np.any(np.diff(t) <= 0):
        raise DatasetError(f"IMU stream t: not increasing at row "
                           f"{int(np.argmax(np.diff(t) <= 0)) + 1}")
    if t.size > 1:  # the intervals (t − dt, t] must tile the time axis: no gaps, no overlaps
        gap = (t[1:] - dt[1:]) - t[:-1]
        bad = np.abs(gap) > 1e-6 * dt[1:] + 1e-9 * np.maximum(1.0, np.abs(t[1:]))
        if bad.any():
            i = int(np.argmax(bad)) + 1
            raise DatasetError(f"IMU stream t/dt: row {i} covers ({t[i] - dt[i]:.9g}, {t[i]:.9g}] "
                               f"but the previous sample ended at {t[i - 1]:.9g} (gap/overlap of "
                               f"{gap[i - 1]:.3g} s); the navigation cannot cross IMU gaps")
    return t, dt, np.ascontiguousarray(dth), np.ascontiguousarray(dv)
