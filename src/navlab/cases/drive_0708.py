"""The real drive ``drive_0708`` (consumer MEMS IMU + RTK GNSS): preparation and scoring.

Data and geometry: ``/work/shared/data/drive_0708/README.md``; notes: ``docs/drive_0708.md``.

* :func:`prepare` — the dataset: IMU (sensor frame S, mounting ``R_BS = R_SBᵀ`` recorded, time
  offset :data:`IMU_TIME_OFFSET` applied), GNSS antenna position ``gnss`` (lever arm
  ``p_BA_B``) with the samples inside the outages removed and kept aside as
  ``gnss_withheld``, GNSS velocity.
* :func:`load_config` — ``configs/drive_0708.yaml`` with the initial position and velocity
  taken from the GNSS epoch at ``init.t0`` (as the README's peers were started), or
  ``configs/drive_0708_align.yaml`` (:data:`ALIGN_CONFIG_PATH`): from the first IMU sample
  with navlab's own alignment.
* :data:`NHC_CONFIG_PATH` — from the first IMU sample with the car's non-holonomic
  constraints (stream ``nhc``, :func:`nhc_stream`) and the IMU–GNSS time offset estimated by
  the filter (``streams.gnss.time_offset``); :func:`estimated_time_offset` reads it back as
  the IMU offset. It replaces the hand likelihood scan (docs/drive_0708.md), which stays only
  as an independent check in ``tests/test_drive_0708.py``.
* :func:`score` — the peers' table: horizontal antenna error against the RTK-fixed reference
  from ``T0`` on: RMS over all epochs, RMS and max inside the outages after ``T0``.
"""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any

import numpy as np
import yaml

import navlab.io as nio
import navlab.nvector as nv
import navlab.preproc as npp
from navlab.data import Dataset, Stream
from navlab.processing.config import ConfigError, EstimatorConfig, parse_config, read_config_data
from navlab.processing.initial import lever_arm_velocity_N
from navlab.report.errors import reference_errors
from navlab.rotations import zyx2R
from navlab.units import parse_quantity

__all__ = [
    "ALIGN_CONFIG_PATH",
    "CONFIG_PATH",
    "ESTIMATED_IMU_TIME_OFFSET",
    "IMU_TIME_OFFSET",
    "NHC_CONFIG_PATH",
    "NHC_RATE",
    "NHC_SIGMA",
    "P_BA_B",
    "R_SB",
    "T0",
    "data_dir",
    "estimate",
    "estimated_time_offset",
    "initial_state",
    "load_config",
    "nhc_stream",
    "prepare",
    "read_outages",
    "read_reference",
    "score",
    "zupt_stream",
]

#: body orientation relative to the sensor frame (README): R_SB = zyx2R(185.35°, −6.79°, 180°)
R_SB = zyx2R(np.deg2rad(185.35), np.deg2rad(-6.79), np.deg2rad(180.0))
#: lever arm IMU (body origin) → GNSS antenna, in B [m]
P_BA_B = np.array([0.0, -0.05, 0.0])
#: true time = IMU tag + offset [s]: the README's value, used by its peers — the default, so that
#: the scores compare with the peer table
IMU_TIME_OFFSET = -0.125
#: navlab's estimate of the offset: the GNSS innovation likelihood of the all-GNSS run peaks at
#: −0.21 ± 0.02 s (docs/drive_0708.md, "Time offset"), here to the 0.1 s its uncertainty allows;
#: with the README's value 1.7 % of the fixes are outliers and the one-click verdict is RED
ESTIMATED_IMU_TIME_OFFSET = -0.20
#: scoring / initialisation epoch [s of GPS week] (first epoch moving > 3 m/s, steady course)
T0 = 243315.499
CONFIG_PATH = Path(__file__).resolve().parents[1] / "configs" / "drive_0708.yaml"
#: the same, started at the first IMU sample with navlab's own alignment (``init.mode: auto``)
ALIGN_CONFIG_PATH = CONFIG_PATH.with_name("drive_0708_align.yaml")
#: with the non-holonomic constraints and the estimated time offset (``init.mode: auto``)
NHC_CONFIG_PATH = CONFIG_PATH.with_name("drive_0708_nhc.yaml")
#: NHC pseudo-measurements: rate [Hz] and σ (lateral, vertical) [m/s] (docs/drive_0708.md)
NHC_RATE, NHC_SIGMA = 5.0, 0.045
#: GNSS speed gate of the ZUPTs [m/s] (GNSS velocity σ ≈ 0.06 m/s)
ZUPT_MAX_SPEED = 0.2
_TOL = 1e-6  # s, time comparisons of the 4 Hz GNSS epochs


def data_dir() -> Path:
    """``<repo>/../shared/data/drive_0708`` (resolved): the data stay outside the checkout."""
    return (Path(__file__).resolve().parents[3] / ".." / "shared" / "data" / "drive_0708"
            ).resolve()


def _root(root: str | Path | None) -> Path:
    r = data_dir() if root is None else Path(root)
    if not r.is_dir():
        raise FileNotFoundError(f"drive_0708 data folder not found: {r}")
    return r


def read_outages(root: str | Path | None = None) -> np.ndarray:
    """The simulated outages ``[start, end)`` (K, 2) [s of week] from ``outages.csv``."""
    return npp.read_windows(_root(root) / "outages.csv")


def in_outages(t: Any, outages: np.ndarray) -> np.ndarray:
    """Boolean mask: ``t`` inside any ``[start, end)`` (with a 1 µs tolerance on the edges)."""
    return npp.in_windows(t, outages, _TOL)


def prepare(root: str | Path | None = None, *, remove_outages: bool = True,
            time_offset: float = IMU_TIME_OFFSET, nhc: bool = False) -> Dataset:
    """The drive as a :class:`~navlab.data.Dataset`: streams ``imu``, ``gnss`` (outages
    removed), ``gnss_withheld`` (the removed samples, for scoring only), ``gnss_velocity``
    (outages removed) and ``gnss_status``. Nothing is rotated: the IMU keeps S-frame
    increments with ``R_BS = R_SBᵀ`` recorded, so the estimator forms ``f_IB_B = R_SBᵀ f_IS_S``.
    ``remove_outages=False``: all GNSS kept (the peers' "with all GNSS" row). ``time_offset``
    [s]: true IMU time = tag + offset (default the README's; :data:`ESTIMATED_IMU_TIME_OFFSET`
    is navlab's estimate). Also a ``zupt`` stream (:func:`zupt_stream`), used only if the
    configuration enables it, and with ``nhc`` a ``nhc`` stream (:func:`nhc_stream`; for
    :data:`NHC_CONFIG_PATH`)."""
    r = _root(root)
    imu = nio.read_text(r / "imu_raw_sensor_frame.csv", "drive_0708_imu")["imu"]
    imu, _ = npp.shift_time(imu, time_offset)
    imu, _ = npp.set_mounting(imu, R_BS=R_SB.T)
    pos = nio.read_pos(r / "original" / "gnss_1934_sf.pos")
    outages = read_outages(r)
    streams: dict[str, Stream] = {"imu": imu}
    for name in ("gnss", "gnss_velocity"):
        s, _ = npp.set_mounting(pos[name], p_BS_B=P_BA_B)
        out = in_outages(s.t, outages) if remove_outages else np.zeros(s.n, dtype=bool)
        kept = s.rows(~out)
        kept.params["outages_removed"] = int(out.sum())
        streams[name] = kept
        if name == "gnss":
            withheld = s.rows(out)
            withheld.name = "gnss_withheld"
            streams["gnss_withheld"] = withheld.check()
    streams["gnss_status"] = pos["gnss_status"]
    streams["zupt"] = zupt_stream(imu, streams["gnss_velocity"])
    if nhc:
        streams["nhc"] = nhc_stream(imu)
    return Dataset(streams=streams, meta={"case": "drive_0708", "outages": outages,
                                          "imu_time_offset_s": time_offset})


def zupt_stream(imu: Stream, gnss_velocity: Stream, *, static_s: float = 30.0,
                max_speed: float = ZUPT_MAX_SPEED, max_gap: float = 0.5,
                sigma_v: float = 0.02) -> Stream:
    """ZUPTs at 10 Hz from ``detect_static`` (noise levels measured on the first ``static_s``
    seconds, where the car is parked; ``factor`` 1.5, runs ≥ 2 s, gaps ≤ 1 s merged), gated by
    the GNSS speed: a sample is kept if the nearest *available* GNSS velocity (withheld outage
    samples are never used) within ``max_gap`` [s] has speed < ``max_speed`` [m/s]; where no
    GNSS velocity lies within ``max_gap`` (an outage) the IMU evidence alone decides.
    The number of samples dropped by the gate is in ``params['gated_out']``."""
    t0 = float(imu.t[0])
    _, z, rep = npp.detect_static(imu, reference=(t0, t0 + static_s), factor=1.5,
                                  merge_gap=1.0, sigma_v=sigma_v)
    tg = np.asarray(gnss_velocity.t, dtype=float)
    speed = np.linalg.norm(np.asarray(gnss_velocity.fields["v_ES_E"], dtype=float), axis=1)
    j = np.clip(np.searchsorted(tg, z.t), 1, tg.size - 1)
    j = np.where(np.abs(tg[j - 1] - z.t) <= np.abs(tg[j] - z.t), j - 1, j)
    near = np.abs(tg[j] - z.t) <= max_gap
    keep = ~near | (speed[j] < max_speed)
    out = z.rows(keep)
    out.params.update({"gated_out": int((~keep).sum()), "max_speed_mps": max_speed,
                       "intervals": rep.intervals})
    return out


def static_intervals(imu: Stream, static_s: float = 30.0) -> np.ndarray:
    """The static intervals (K, 2) [s] of ``detect_static`` with :func:`zupt_stream`'s
    settings (noise measured on the parked first ``static_s`` seconds)."""
    t0 = float(imu.t[0])
    _, _, rep = npp.detect_static(imu, reference=(t0, t0 + static_s), factor=1.5,
                                  merge_gap=1.0)
    return np.asarray(rep.intervals, dtype=float).reshape(-1, 2)


def nhc_stream(imu: Stream, *, rate: float = NHC_RATE, sigma: float = NHC_SIGMA) -> Stream:
    """Non-holonomic pseudo-measurements on the IMU time axis at ``rate`` [Hz], σ ``sigma``
    [m/s], while moving (outside :func:`static_intervals`), at B (the estimator's blocks find
    the vehicle point and frame) — what one-click's ``preproc.nhc`` makes from the same
    settings (``configs/oneclick_drive_0708_nhc.yaml``)."""
    from navlab.sensors.nhc import nhc_stream as make

    moving = ~npp.in_windows(imu.t, static_intervals(imu))
    return make(imu, rate=rate, moving=moving, sigma=(sigma, sigma))


def estimated_time_offset(result: Any, block: str = "gnss.time_offset", which: str = "smoother",
                          applied: float = IMU_TIME_OFFSET, t0: float = T0
                          ) -> dict[str, float]:
    """The IMU time offset (true time = IMU tag + offset, the convention of
    :data:`IMU_TIME_OFFSET`) that the filter's GNSS time-offset state ``block`` implies:
    ``applied − Δ̂`` (the GNSS stamp t is at t + Δ on the IMU clock shifted by ``applied``).
    Returns ``offset`` (time mean over the rows after ``t0``: the constant a likelihood scan
    finds), ``sigma`` (its σ at the end), ``start``/``end`` (at the first/last row) and, with a
    clock rate, ``rate`` [s/s]."""
    sol = result.solution(which)
    x = np.asarray(sol.sensors[block], dtype=float)
    s = np.asarray(sol.sigma_sensors[block], dtype=float)
    d = x[:, 0].copy()
    out: dict[str, float] = {}
    if x.shape[1] > 1:
        t_ref = float(result.meta["time_offset_ref"][block])
        d += x[:, 1] * (sol.t - t_ref)
        out["rate"] = float(x[-1, 1])
    keep = sol.t > t0
    out.update(offset=float(applied - d[keep].mean()), sigma=float(s[-1, 0]),
               start=float(applied - d[0]), end=float(applied - d[-1]))
    return out


def _sample_at(stream: Stream, t: float) -> int:
    i = int(np.argmin(np.abs(np.asarray(stream.t) - t)))
    if abs(float(stream.t[i]) - t) > _TOL:
        raise ValueError(f"stream {stream.name!r} has no sample at t = {t} s")
    return i


def initial_state(ds: Dataset, t0: float, roll: float, pitch: float, yaw: float
                  ) -> dict[str, Any]:
    """``init`` entries ``lat, lon, height, v_EB_N`` (SI) of the body origin from the
    GNSS antenna position and velocity at ``t0``; attitude (roll, pitch, yaw [rad]) moves the
    antenna back by the lever arm: ``p_EB_E = p_EA_E − R_EN R_NB p_BA_B``, and the velocity
    ``v_EB_N = R_ENᵀ v_EA_E − R_NB (ω_EB_B × p_BA_B)`` with the body rate of the IMU increment
    holding the velocity's time (as the one-click ``initial_position``)."""
    g, gv = ds.streams["gnss"], ds.streams["gnss_velocity"]
    i, j = _sample_at(g, t0), _sample_at(gv, t0)
    p_EA_E = np.asarray(g.fields["p_ES_E"][i], dtype=float)
    n_EA_E, _ = nv.p_EB_E2n_EB_E(p_EA_E)
    R_EN = nv.n_E2R_EN(n_EA_E)
    p_EB_E = p_EA_E - R_EN @ zyx2R(yaw, pitch, roll) @ np.asarray(g.p_BS_B, dtype=float)
    n_EB_E, z_EB = nv.p_EB_E2n_EB_E(p_EB_E)
    lat, lon = nv.n_E2lat_lon(n_EB_E)
    R_EN = nv.n_E2R_EN(n_EB_E)
    v_EB_N = R_EN.T @ np.asarray(gv.fields["v_ES_E"][j], dtype=float) - lever_arm_velocity_N(
        ds.streams["imu"], float(gv.t[j]), zyx2R(yaw, pitch, roll), R_EN, gv.p_BS_B)
    return {"lat": float(lat), "lon": float(lon), "height": float(-z_EB),
            "v_EB_N": [float(v) for v in v_EB_N]}


def load_config(ds: Dataset, path: str | Path = CONFIG_PATH, **overrides: Any
                ) -> tuple[EstimatorConfig, str]:
    """The configuration at ``path`` with the initial position/velocity from the GNSS epoch at
    ``init.t0`` (as the peers; a file with ``init.mode: auto``, e.g. :data:`ALIGN_CONFIG_PATH`,
    is used as it is: navlab aligns itself from the first IMU sample). A file with
    ``extends: <file>`` takes that file's top-level sections and replaces those it gives.
    ``overrides``: top-level sections merged over the file's (dicts merge one level deep),
    e.g. ``streams={"gnss_velocity": {"enabled": True}}``."""
    data = read_config_data(path)
    for k, v in overrides.items():
        if isinstance(v, dict) and isinstance(data.get(k), dict):
            data[k] = copy.deepcopy(data[k])
            for kk, vv in v.items():
                if isinstance(vv, dict) and isinstance(data[k].get(kk), dict):
                    data[k][kk] = {**data[k][kk], **vv}
                else:
                    data[k][kk] = vv
        else:
            data[k] = v
    ini = data.get("init", {})
    if ini.get("mode") == "auto":  # navlab's own alignment: nothing to fill in
        return parse_config(data, str(path)), yaml.safe_dump(data, sort_keys=False)
    if ini.get("t0") is None:
        raise ValueError(f"{path}: init.t0 is required (the GNSS epoch to start from)")

    def q(key: str, dim: str, default: Any = None) -> float:
        if ini.get(key, default) is None:
            raise ConfigError(f"{path}: init.{key} is required (with the GNSS epoch init.t0)")
        try:
            return parse_quantity(ini.get(key, default), dim, where=f"init.{key}")
        except ValueError as exc:
            raise ConfigError(f"{path}: {exc}") from None

    ini.update(initial_state(ds, q("t0", "time"), q("roll", "angle", 0.0),
                             q("pitch", "angle", 0.0), q("yaw", "angle")))
    data["init"] = ini
    return parse_config(data, str(path)), yaml.safe_dump(data, sort_keys=False)


def estimate(ds: Dataset, cfg: EstimatorConfig, text: str = "") -> Any:
    """Filter + smoother on the prepared dataset; the :class:`~navlab.processing.result.Result`."""
    from navlab.processing.pipeline import run_estimator

    return run_estimator(cfg, text, dataset=ds)


def read_reference(root: str | Path | None = None) -> Stream:
    """The RTK-fixed antenna positions of ``reference_rtk_fix.csv`` as a ``gnss_position``
    stream (``p_ES_E`` ECEF [m], lever arm ``P_BA_B``)."""
    path = _root(root) / "reference_rtk_fix.csv"
    a = np.loadtxt(path, delimiter=",", comments="#", ndmin=2)
    if a.shape[1] != 7 or not np.all(np.isfinite(a)):
        raise ValueError(f"{path}: expected 7 finite columns sow,lat,lon,h,vn,ve,vd")
    n_E = nv.lat_lon2n_E(np.deg2rad(a[:, 1]), np.deg2rad(a[:, 2]))
    p = nv.n_EB_E2p_EB_E(n_E, depth=-a[:, 3])
    return Stream("reference", "gnss_position", a[:, 0], {"p_ES_E": p},
                  sigma=np.full((len(a), 3), 0.01), p_BS_B=P_BA_B.copy(),
                  params={"source": str(path)})


def score(result: Any, root: str | Path | None = None, t0: float = T0) -> dict[str, Any]:
    """The README's peer table for ``result``'s filter and smoother: horizontal error [m] of the
    antenna against the RTK-fixed reference at its epochs ``t > t0`` (the start epoch itself
    is the initial state; 1 968 epochs, as the README's peers): ``rms_all``, and inside
    the outages (``rms_outage``, ``max_outage``), the RMS of the normalised N and E errors e/σ
    in the outages (``z_rms_outage``, the solution's σ at the body origin), and the counts.
    A result without a smoother gives only ``"filter"``."""
    r = _root(root)
    ref = read_reference(r)
    outages = read_outages(r)
    out: dict[str, Any] = {}
    t_ref = np.asarray(ref.t)
    n_expected = int(np.sum(t_ref > t0 + _TOL))
    for which in ("filter", "smoother"):
        if which == "smoother" and result.smoother is None:
            continue
        sol = result.solution(which)
        e = reference_errors(sol, ref)
        keep = e.t > t0 + _TOL
        t, dp = e.t[keep], e.dp_N[keep]
        if t.size != n_expected:
            raise ValueError(f"score: the {which} solution covers {t.size} of the "
                             f"{n_expected} reference epochs from t0 = {t0}")
        h = np.hypot(dp[:, 0], dp[:, 1])
        m = in_outages(t, outages)
        zn = dp[:, :2] / np.asarray(e.sigma_p, dtype=float)[keep, :2]
        out[which] = {"rms_all": float(np.sqrt(np.mean(h**2))),
                      "rms_outage": float(np.sqrt(np.mean(h[m] ** 2))) if m.any() else np.nan,
                      "max_outage": float(h[m].max()) if m.any() else np.nan,
                      "z_rms_outage": float(np.sqrt(np.mean(zn[m] ** 2))) if m.any() else np.nan,
                      "n_epochs": int(t.size), "n_outage": int(m.sum()),
                      "n_outages": int(sum(np.any((t >= a - _TOL) & (t < b - _TOL))
                                           for a, b in outages))}
    return out
