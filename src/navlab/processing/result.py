"""The estimator result: filtered and smoothed navigation, σ, sensor errors, innovations.

:func:`make_result` turns a :class:`~navlab.processing.loop.FilterRun` (and its
:class:`~navlab.processing.smoothing.SmoothedRun`) into a :class:`Result` of plain arrays:
per solution (``filter``, ``smoother``) the time series at the output samples of ``t`` [s],
``lat``/``lon`` [rad], ``height`` [m], ``n_EB_E``, ``z_EB`` [m], ``v_EB_N`` [m/s],
``roll``/``pitch``/``yaw`` [rad] (z-y-x Euler angles of ``R_NB``), ``omega_IB_B`` [rad/s],
their σ (position N-E-D [m], velocity N-E-D [m/s], Euler angles [rad] from the attitude-error
covariance), and every sensor-error block with its σ. Innovations per stream (``t``,
``innovation``, ``S``, ``nis``, ``accepted``, ``threshold``, ``inflation``, ``nis_gate``), the
rejected measurements, the configuration text and the dataset's SHA-256 complete it;
``meta['readmissions']`` holds the gate's re-admissions as a table (:func:`readmission_table`,
:attr:`Result.readmissions`), ``meta['alignment']`` what the initialisation found.

:meth:`Result.write`/:meth:`Result.read` use the navlab HDF5 container (``kind="result"``,
series ``filter``, ``smoother``, ``innovations/<stream>``, ``rejected``); the CSV export of a
solution is :func:`navlab.export.csv.export_csv`.
"""

from __future__ import annotations

import hashlib
import math
import re
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from navlab import nvector as nv
from navlab.data import Dataset, FormatError, Provenance, Series, read_dataset, write_dataset
from navlab.errors import InputError
from navlab.estimation.gating import Readmission
from navlab.rotations import R2zyx, rot_z, zyx2R

Array = NDArray[np.float64]

__all__ = [
    "Result",
    "Solution",
    "dataset_hash",
    "euler_jacobian",
    "make_result",
    "readmission_records",
    "readmission_table",
    "solution_from_arrays",
]


_NAV_ARRAYS = ("n_EB_E", "z_EB", "lat", "lon", "height", "v_EB_N", "roll", "pitch", "yaw",
               "omega_IB_B", "sigma_p_EB_N", "sigma_v_EB_N", "sigma_rpy")


def dataset_hash(path: str | Path) -> str:
    """SHA-256 (hex) of the dataset file's bytes."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def euler_jacobian(roll: Array, pitch: Array, yaw: Array) -> Array:
    """``E`` (..., 3, 3) with ``ε_N = E [δroll, δpitch, δyaw]`` for a small rotation ``ε_N``
    applied on the left, ``R_NB,true = exp(S(ε_N)) R_NB`` (``R_NB = zyx2R(yaw, pitch, roll)``).
    Singular at pitch = ±90°."""
    del roll
    cy, sy = np.cos(yaw), np.sin(yaw)
    cp, sp = np.cos(pitch), np.sin(pitch)
    E = np.zeros((*np.shape(yaw), 3, 3))
    E[..., 0, 0], E[..., 1, 0], E[..., 2, 0] = cy * cp, sy * cp, -sp
    E[..., 0, 1], E[..., 1, 1] = -sy, cy
    E[..., 2, 2] = 1.0
    return E


@dataclass
class Solution:
    """One navigation solution (filter or smoother) at the output samples (M)."""

    t: Array
    n_EB_E: Array
    z_EB: Array
    lat: Array
    lon: Array
    height: Array
    v_EB_N: Array
    roll: Array
    pitch: Array
    yaw: Array
    omega_IB_B: Array
    sigma_p_EB_N: Array
    """σ of the position error north, east, down [m] (M, 3)."""
    sigma_v_EB_N: Array
    sigma_rpy: Array
    """σ of roll, pitch, yaw [rad] (M, 3)."""
    sensors: dict[str, Array] = field(default_factory=dict)
    sigma_sensors: dict[str, Array] = field(default_factory=dict)

    def __len__(self) -> int:
        return int(self.t.size)

    @property
    def R_NB(self) -> Array:
        return zyx2R(self.yaw, self.pitch, self.roll)

    @property
    def p_EB_E(self) -> Array:
        return nv.n_EB_E2p_EB_E(self.n_EB_E, self.z_EB)


def solution_from_arrays(t: Array, nav: dict[str, Array], P: Array | Mapping[str, Array],
                         layout: Any, est: dict[str, Array], omega_IB_B: Array,
                         rows: int = 65536) -> Solution:
    """A :class:`Solution` from navigation arrays (``R_EL``, ``z_EB``, ``v_EB_L``, ``R_LB``),
    the error-state covariance in the layout's conventions — full ``P`` (M, n, n) or the
    compact rows of :func:`~navlab.estimation.storage.cov_blocks` (``var`` (M, n) and the 3×3
    ``pos``, ``vel``, ``att`` blocks; ``FilterRun.out_cov``) —, the sensor-error estimates
    ``est`` (block → (M, nb)) and the compensated rates. Computed in blocks of ``rows`` rows
    (bounded temporaries)."""
    from navlab.estimation.storage import cov_blocks
    from navlab.processing.initial import pos_jacobian_NED

    R_EL = np.asarray(nav["R_EL"])
    z = np.asarray(nav["z_EB"])
    M = R_EL.shape[0]
    if not isinstance(P, Mapping):
        P = cov_blocks(P, {nm: layout.slice(nm) for nm in ("pos", "vel", "att")})
    for key in ("var", "pos", "vel", "att"):
        if key not in P:
            raise KeyError(f"solution_from_arrays: covariance rows need {key!r}; got "
                           f"{sorted(P)}")
        if len(P[key]) != M:
            raise ValueError(f"solution_from_arrays: covariance {key!r} has {len(P[key])} "
                             f"rows, the navigation {M}")

    def sig(C: Array) -> Array:
        return np.sqrt(np.maximum(np.diagonal(C, axis1=-2, axis2=-1), 0.0))

    n_E, v_N, s_p, s_v, s_a = (np.empty((M, 3)) for _ in range(5))
    lat, lon, roll, pitch, yaw = (np.empty(M) for _ in range(5))
    for a in range(0, M, max(int(rows), 1)):
        r = slice(a, min(a + max(int(rows), 1), M))
        n_E[r], lat[r], lon[r], v_N[r], roll[r], pitch[r], yaw[r], R_NL = nav_solution_arrays(
            R_EL[r], nav["v_EB_L"][r], nav["R_LB"][r])
        R_LN = np.swapaxes(R_NL, -1, -2)
        J = pos_jacobian_NED(R_EL[r], z[r], R_NL=R_NL)
        s_p[r] = sig(J @ P["pos"][r] @ np.swapaxes(J, -1, -2))
        s_v[r] = sig(R_NL @ P["vel"][r] @ R_LN)
        Ei = np.linalg.inv(euler_jacobian(roll[r], pitch[r], yaw[r]))
        s_a[r] = sig(Ei @ (R_NL @ P["att"][r] @ R_LN) @ np.swapaxes(Ei, -1, -2))
    sensors = {nm: np.asarray(v, dtype=float) for nm, v in est.items()}
    var = np.asarray(P["var"])
    sig_s = {nm: np.sqrt(np.maximum(var[:, layout.slice(nm)], 0.0)) for nm in est}
    return Solution(np.asarray(t, dtype=float), n_E, z, lat, lon, -z, v_N, roll, pitch, yaw,
                    np.asarray(omega_IB_B, dtype=float), s_p, s_v, s_a, sensors, sig_s)


@dataclass
class Result:
    """Estimator output: ``filter`` and (optional) ``smoother`` :class:`Solution`,
    ``innovations[stream]`` (``t`` (K,), ``innovation`` (K,m), ``S`` (K,m,m), ``nis``,
    ``accepted``, ``threshold`` (K,), NaN = no gate, ``inflation`` λ and ``nis_gate`` of
    re-admitted samples: 1 and NaN otherwise), ``rejected`` (``t``, ``stream``, ``nis``),
    ``lever_arms`` (stream → p_BS_B [m]), ``blocks`` (block → component names),
    ``config_text``, ``dataset_hash`` and free-form ``meta``."""

    filter: Solution
    smoother: Solution | None = None
    innovations: dict[str, dict[str, Array]] = field(default_factory=dict)
    rejected: dict[str, Any] = field(default_factory=dict)
    lever_arms: dict[str, Array] = field(default_factory=dict)
    blocks: dict[str, list[str]] = field(default_factory=dict)
    config_text: str = ""
    dataset_hash: str = ""
    meta: dict[str, Any] = field(default_factory=dict)

    @property
    def readmissions(self) -> list[Readmission]:
        """The gate's re-admissions (``meta['readmissions']``) as records."""
        return readmission_records(self.meta.get("readmissions"))

    def on_clock(self, block: str) -> Result:
        """This result with its solutions put on the clock of a stream whose time offset
        ``block`` (``"<stream>.time_offset"``, :mod:`navlab.estimation.models.time_offset`)
        was estimated: a row at ``t`` on the IMU clock is at ``t − Δ̂(t)`` on the stream's;
        with a clock rate (block ``[Δ₀, r]``) ``Δ̂(t) = Δ̂₀ + r̂ (t − t_ref)``, ``t_ref`` from
        ``meta['time_offset_ref']``. The smoother uses its own estimate per row, the filter
        its estimate at its last row (what the forward pass knows at its end; its running
        estimate jumps at the first fixes in motion by more than the row spacing, which would
        put rows out of time order). Innovations keep their stamps (the stream's clock
        already)."""
        import dataclasses

        if block not in self.filter.sensors:
            raise InputError(f"clock: {block!r} is not an estimated block of this result; "
                             f"blocks: {', '.join(self.filter.sensors) or 'none'}")

        def shift(sol: Solution | None, last: bool) -> Solution | None:
            if sol is None:
                return None
            x = np.asarray(sol.sensors[block], dtype=float)
            if last:
                x = np.broadcast_to(x[-1], x.shape)
            d = x[:, 0]
            if x.shape[1] > 1:
                t_ref = float((self.meta.get("time_offset_ref") or {}).get(block, np.nan))
                if not np.isfinite(t_ref):
                    raise InputError(f"clock: {block!r} has a clock rate but the result "
                                     "lacks its t_ref (meta['time_offset_ref'])")
                d = d + x[:, 1] * (sol.t - t_ref)
            t = sol.t - d
            if t.size > 1 and not np.all(np.diff(t) > 0):
                raise InputError(f"clock: {block!r} changes faster than time itself; the "
                                 "re-timed solution would not be in time order")
            return dataclasses.replace(sol, t=t)

        return dataclasses.replace(self, filter=shift(self.filter, True),
                                   smoother=shift(self.smoother, False),
                                   meta={**self.meta, "clock": block})

    def to_dataframe(self, solution: str = "smoother", *, gps_week: int | None = None) -> Any:
        """One solution as a ``pandas.DataFrame``: the CSV export's columns and units, then the
        sensor-error blocks (``<block>.<component>``, σ ``sd_<block>.<component>``, SI), units
        in ``df.attrs['units']``; indexed by GPS time (GPST ``datetime64``) when the GPS week
        is known (``gps_week``, else ``meta['gps_week']``; :func:`navlab.processing.tables.
        gps_week` reads it from a dataset), else by ``time_s``. Needs pandas
        (``navlab[tables]``). See :mod:`navlab.processing.tables`."""
        from navlab.processing.tables import to_dataframe

        return to_dataframe(self, solution, gps_week)

    def to_xarray(self, solution: str = "smoother", *, gps_week: int | None = None) -> Any:
        """One solution as an ``xarray.Dataset`` on ``time`` (GPST ``datetime64`` when the GPS
        week is known, as :meth:`to_dataframe`, else seconds), vectors on labelled dimensions
        (``ned``, ``rpy``, ``xyz``, ``<block>_component``), units in each variable's
        ``attrs``. Needs xarray (``navlab[tables]``). See :mod:`navlab.processing.tables`."""
        from navlab.processing.tables import to_xarray

        return to_xarray(self, solution, gps_week)

    def solution(self, which: str = "filter", point: Any = None) -> Solution:
        """``"filter"`` or ``"smoother"``; ``point``: ``None``/``"imu"`` the body origin (the
        IMU), else a point fixed in the body — a name of :attr:`lever_arms` (a stream's sensor
        point, ``"reference"`` for ``outputs.reference_point``) or a lever arm ``p_BR_B`` [m]:
        its position ``p_EB_E + R_EB p_BR_B`` and velocity ``v_EB_N + R_NB (ω_EB_B × p_BR_B)``
        (:func:`navlab.export.point_track`); attitude, rates and σ stay the body origin's."""
        if which == "filter":
            sol = self.filter
        elif which == "smoother":
            if self.smoother is None:
                raise InputError("this result has no smoother solution (filter.smoother: false)")
            sol = self.smoother
        else:
            raise InputError(f"solution must be 'filter' or 'smoother', got {which!r}")
        if point is None or (isinstance(point, str) and point == "imu"):
            return sol
        if isinstance(point, str):
            if point not in self.lever_arms:
                raise InputError(f"point {point!r} is neither 'imu' nor a point of the result "
                                 f"({', '.join(self.lever_arms)})")
            point = self.lever_arms[point]
        from dataclasses import replace

        from navlab.export._point import point_track

        tr = point_track(sol, point)
        n = np.reshape(nv.lat_lon2n_E(tr.lat, tr.lon), (-1, 3))
        return replace(sol, n_EB_E=n, z_EB=-tr.height, lat=tr.lat, lon=tr.lon,
                       height=tr.height, v_EB_N=tr.v_ES_N)

    # ------------------------------------------------------------------ HDF5
    def _series(self, sol: Solution, name: str) -> Series:
        from navlab.processing.nominal import INS_UNITS

        arrays = {k: getattr(sol, k) for k in _NAV_ARRAYS}
        units = {"sigma_rpy": "rad"}
        keys = {}
        for nm, v in sol.sensors.items():
            key = _key(nm)
            keys[key] = nm
            arrays[f"x_{key}"] = v
            arrays[f"sd_{key}"] = sol.sigma_sensors[nm]
            u = INS_UNITS.get(nm, "SI")
            units[f"x_{key}"] = units[f"sd_{key}"] = u
        return Series(sol.t, arrays, units=units, attrs={"sensor_blocks": list(keys.values()),
                                                         "sensor_keys": list(keys)}, name=name)

    def to_dataset(self) -> Dataset:
        """The result as a navlab :class:`~navlab.data.Dataset` (``kind="result"``)."""
        series: dict[str, Any] = {"filter": self._series(self.filter, "filter")}
        if self.smoother is not None:
            series["smoother"] = self._series(self.smoother, "smoother")
        inn = {}
        for stream, d in self.innovations.items():
            th = np.asarray(d["threshold"], dtype=float)
            K = th.size
            inn[_key(stream)] = Series(
                d["t"], {"innovation": d["innovation"], "S": d["S"], "nis": d["nis"],
                         "accepted": np.asarray(d["accepted"], dtype=np.int8), "threshold": th,
                         "inflation": np.asarray(d.get("inflation", np.ones(K)), dtype=float),
                         "nis_gate": np.asarray(d.get("nis_gate", np.full(K, np.nan)),
                                                dtype=float)},
                units={"innovation": "SI", "S": "SI", "nis": "1", "accepted": "1",
                       "threshold": "1", "inflation": "1", "nis_gate": "1"},
                attrs={"stream": stream}, allow_nan=True, name=f"innovations/{stream}")
        if inn:
            series["innovations"] = inn
        meta = {"dataset_sha256": self.dataset_hash,
                "lever_arms": {_key(k): np.asarray(v, dtype=float)
                               for k, v in self.lever_arms.items()},
                "lever_arm_names": list(self.lever_arms),
                "blocks": {_key(k): list(v) for k, v in self.blocks.items()},
                "block_names": list(self.blocks),
                "rejected_t": np.asarray(self.rejected.get("t", []), dtype=float),
                "rejected_stream": list(self.rejected.get("stream", [])),
                "rejected_nis": np.asarray(self.rejected.get("nis", []), dtype=float),
                "extra": self.meta}
        return Dataset(kind="result", series=series, meta=meta,
                       provenance=Provenance(config_text=self.config_text))

    def write(self, path: str | Path, **kw: Any) -> Path:
        """Write atomically to ``path`` (navlab HDF5, ``kind="result"``)."""
        return write_dataset(path, self.to_dataset(), **kw)

    @classmethod
    def read(cls, path: str | Path) -> Result:
        """Read a result file written by :meth:`write`."""
        ds = read_dataset(path)
        if ds.kind != "result":
            raise FormatError(f"is a {ds.kind!r} file, not an estimator result (from navlab "
                              "process or oneclick)", file=path)
        if "filter" not in ds.series:
            raise FormatError("result file has no 'filter' series", file=path)
        meta = ds.meta

        def sol(s: Series) -> Solution:
            blocks = list(s.attrs.get("sensor_blocks", []))
            keys = list(s.attrs.get("sensor_keys", []))
            return Solution(s.t, *(s.arrays[k] for k in _NAV_ARRAYS),
                            sensors={b: s.arrays[f"x_{k}"] for b, k in zip(blocks, keys,
                                                                           strict=True)},
                            sigma_sensors={b: s.arrays[f"sd_{k}"] for b, k in
                                           zip(blocks, keys, strict=True)})

        inn = {}
        for s in (ds.series.get("innovations") or {}).values():
            K = s.t.size  # files before re-admission columns: ordinary updates
            inn[s.attrs["stream"]] = {"t": s.t, "innovation": s.arrays["innovation"],
                                      "S": s.arrays["S"], "nis": s.arrays["nis"],
                                      "accepted": s.arrays["accepted"].astype(bool),
                                      "threshold": s.arrays["threshold"],
                                      "inflation": s.arrays.get("inflation", np.ones(K)),
                                      "nis_gate": s.arrays.get("nis_gate", np.full(K, np.nan))}
        la_names = list(meta.get("lever_arm_names", []))
        la = {nm: np.asarray(meta["lever_arms"][_key(nm)], dtype=float) for nm in la_names}
        bl_names = list(meta.get("block_names", []))
        blocks = {nm: list(meta["blocks"][_key(nm)]) for nm in bl_names}
        rej = {"t": np.atleast_1d(np.asarray(meta.get("rejected_t", []), dtype=float)),
               "stream": list(meta.get("rejected_stream", [])),
               "nis": np.atleast_1d(np.asarray(meta.get("rejected_nis", []), dtype=float))}
        return cls(sol(ds.series["filter"]),
                   sol(ds.series["smoother"]) if "smoother" in ds.series else None, inn, rej, la,
                   blocks, ds.provenance.config_text, str(meta.get("dataset_sha256", "")),
                   dict(meta.get("extra", {}) or {}))


def nav_solution_arrays(R_EL: Array, v_EB_L: Array, R_LB: Array) -> tuple[Array, ...]:
    """The navigation part of a solution (:func:`solution_from_arrays`) from navigation arrays
    (M rows): ``n_E`` (M, 3), ``lat``, ``lon`` [rad], ``v_EB_N`` (M, 3) [m/s], ``roll``,
    ``pitch``, ``yaw`` [rad] and ``R_NL`` (M, 3, 3).

    The wander azimuth α (``R_NL = rot_z(α)``, as :func:`wander_R_NL`) from the components of
    L's x-axis along east ∝ z_E × n and north = east × down (unnormalised: α needs their
    ratio only); at a pole north along the meridian of longitude 0 (as
    :func:`navlab.nvector.n_E2R_EN`). Few array operations: a one-row call (the streaming
    filter's rows) stays cheap."""
    n0, n1, n2 = -R_EL[:, 0, 2], -R_EL[:, 1, 2], -R_EL[:, 2, 2]
    x0, x1, x2 = R_EL[:, 0, 0], R_EL[:, 1, 0], R_EL[:, 2, 0]
    hor = np.hypot(n0, n1)
    lat, lon = np.arctan2(n2, hor), np.arctan2(n1, n0)
    pole = hor == 0.0
    east = np.where(pole, x1, n0 * x1 - n1 * x0)
    north = np.where(pole, -n2 * x0, hor * hor * x2 - n2 * (n0 * x0 + n1 * x1))
    R_NL = rot_z(np.arctan2(east, north))
    v_N = np.einsum("kij,kj->ki", R_NL, v_EB_L)
    yaw, pitch, roll = R2zyx(R_NL @ R_LB)
    return -R_EL[:, :, 2], lat, lon, v_N, roll, pitch, yaw, R_NL


def nav_solution_row(nav: Array) -> tuple[float, ...]:
    """One row of :func:`nav_solution_arrays` with scalar arithmetic where it gives the same
    bits (a few µs: the streaming filter's rows written at each IMU sample): from a
    navigation vector ``nav`` (``[R_EL (9), z_EB, v_EB_L (3), R_LB (9)]``, row-major) the
    ``(lat, lon, height, v_N, v_E, v_D, roll, pitch, yaw)`` [rad, m, m/s]. The same formulas
    and operation order (``R_NL = rot_z(α)``: its exact zeros drop out of the products; the
    hypotenuse numpy's; ``R_NL @ R_LB`` numpy's product), so the values equal the array
    version's to the last bits (bit for bit where numpy's sin/cos/atan2 are libm's; numpy's
    SIMD versions, e.g. SVML on AVX-512 CPUs, may differ by an ulp)."""
    r = nav.tolist()
    n0, n1, n2 = -r[2], -r[5], -r[8]
    x0, x1, x2 = r[0], r[3], r[6]
    hor = float(_hypot(n0, n1))
    lat, lon = math.atan2(n2, hor), math.atan2(n1, n0)
    if hor == 0.0:
        east, north = x1, -n2 * x0
    else:
        east, north = n0 * x1 - n1 * x0, hor * hor * x2 - n2 * (n0 * x0 + n1 * x1)
    alpha = math.atan2(east, north)
    c, s = math.cos(alpha), math.sin(alpha)
    v0, v1, v2 = r[10], r[11], r[12]
    M = (np.array(((c, -s, 0.0), (s, c, 0.0), (0.0, 0.0, 1.0)))[None]
         @ nav[13:22].reshape(1, 3, 3))[0].tolist()
    cos_y = float(_hypot(M[0][0], M[1][0]))
    pitch = math.atan2(-M[2][0], cos_y)
    if cos_y <= _LOCK:
        yaw, roll = math.atan2(-M[0][1], M[1][1]), 0.0
    else:
        yaw, roll = math.atan2(M[1][0], M[0][0]), math.atan2(M[2][1], M[2][2])
    return lat, lon, -r[9], c * v0 - s * v1, s * v0 + c * v1, v2, roll, pitch, yaw


_LOCK = 1e3 * float(np.finfo(float).eps)  # (R2zyx's gimbal-lock threshold)
_hypot = np.hypot  # (the C library's: math.hypot rounds differently)


def wander_R_NL(R_EL: Array) -> Array:
    """``R_NL`` (M, 3, 3) of navigation arrays ``R_EL`` (M, 3, 3): ``rot_z`` of the wander
    azimuth."""
    n = -np.asarray(R_EL)[..., :, 2]
    R_NL = np.swapaxes(nv.n_E2R_EN(n), -1, -2) @ np.asarray(R_EL)
    return rot_z(np.arctan2(R_NL[..., 1, 0], R_NL[..., 0, 0]))


def _key(name: str) -> str:
    """A block/stream name as an HDF5-safe key."""
    return re.sub(r"[^A-Za-z0-9_]", "_", name)


_READMISSION_COLUMNS = ("t", "stream", "reason", "inflation", "nis_gate", "n_rejected",
                        "R_factor")


def readmission_table(readmissions: Iterable[Readmission]) -> dict[str, Any]:
    """Re-admission records as the result's ``meta['readmissions']``: one column per field
    (``t`` [s], ``stream``, ``reason``, ``inflation`` λ, ``nis_gate``, ``n_rejected``,
    ``R_factor``), one row per re-admission."""
    rows = list(readmissions)
    return {"t": np.array([r.t for r in rows], dtype=float),
            "stream": [r.stream for r in rows], "reason": [r.reason for r in rows],
            "inflation": np.array([r.inflation for r in rows], dtype=float),
            "nis_gate": np.array([r.nis_gate for r in rows], dtype=float),
            "n_rejected": np.array([r.n_rejected for r in rows], dtype=np.int64),
            "R_factor": np.array([r.R_factor for r in rows], dtype=float)}


def readmission_records(table: Mapping[str, Any] | None) -> list[Readmission]:
    """The records of :func:`readmission_table` (``Q`` is not stored: ``None``)."""
    if not table:
        return []
    t = np.atleast_1d(np.asarray(table["t"], dtype=float))
    cols = {k: list(np.atleast_1d(table[k])) if t.size else [] for k in _READMISSION_COLUMNS}
    return [Readmission(float(cols["t"][i]), str(cols["stream"][i]), str(cols["reason"][i]),
                        float(cols["inflation"][i]), float(cols["nis_gate"][i]),
                        int(cols["n_rejected"][i]), None, float(cols["R_factor"][i]))
            for i in range(t.size)]


def _integrity(models: Any, inn: Mapping[str, Any]) -> dict[str, Any]:
    """The windowed NIS test (:func:`navlab.estimation.integrity.window_nis`) of every stream
    whose model asks for one (``model.integrity = {"window": s, "prob": p}``, e.g. the AUV
    vehicle model, ``{"window": s, "prob": p, "against": kinds, "coverage": s}``), on its
    innovations (the gate's rejections are evidence too) at the samples ``covered`` by an
    innovation of a stream of the ``against`` kinds within ``coverage`` seconds and without a
    gap of that stream in the window before (the other velocity aiding, steady: without it the
    test has nothing to disagree with, and its re-acquisition after a gap is the filter
    re-converging, not a fault): per sample ``t``,
    ``window_nis``, ``threshold``, ``flag``, ``covered``."""
    from navlab.estimation.consistency import live_dof
    from navlab.estimation.integrity import window_nis

    out: dict[str, Any] = {}
    for m in models:
        cfg = getattr(m, "integrity", None)
        if not cfg or m.name not in inn:
            continue
        d = inn[m.name]
        t = np.asarray(d["t"], dtype=float)
        ref = [np.asarray(inn[o.name]["t"], dtype=float) for o in models
               if o is not m and o.name in inn and set(o.kinds) & set(cfg["against"])]
        rt = np.sort(np.concatenate(ref)) if ref else np.zeros(0)
        covered = np.zeros(t.size, dtype=bool)
        if rt.size:
            # steady aiding only: the other stream's last sample at most `coverage` ago, and no
            # gap of it (longer than `coverage`) in the window before (its start and its
            # re-acquisition after a gap are the filter re-converging, not a fault)
            i = np.searchsorted(rt, t, side="right") - 1
            since = np.where(i >= 0, t - rt[np.maximum(i, 0)], np.inf)
            ends = np.concatenate([rt[:1], rt[1:][np.diff(rt) > cfg["coverage"]]])
            j = np.searchsorted(ends, t, side="right") - 1
            start = np.where(j >= 0, ends[np.maximum(j, 0)], np.inf)
            covered = (since <= cfg["coverage"]) & (t - start >= cfg["window"])
        dof = int(np.max(live_dof(d))) if len(t) else int(m.size)
        w = window_nis(t, d["nis"], dof, cfg["window"], cfg["prob"], covered)
        out[_key(m.name)] = {"t": w["t"], "window_nis": w["window_nis"],
                             "threshold": w["threshold"],
                             "flag": (w["flag"] & covered).astype(np.int8),
                             "covered": covered.astype(np.int8),
                             "window_s": float(cfg["window"]), "prob": float(cfg["prob"])}
    return out


def make_result(run: Any, smoothed: Any = None, *, config_text: str = "",
                dataset_hash: str = "") -> Result:
    """A :class:`Result` from a ``FilterRun`` and optionally its ``SmoothedRun``."""
    lay = run.layout
    filt = solution_from_arrays(run.out_t, run.out_nav, run.out_cov, lay, run.out_est,
                                run.out_omega_IB_B)
    smo = None
    if smoothed is not None:
        smo = solution_from_arrays(run.out_t, smoothed.out_nav, smoothed.out_cov, lay,
                                   smoothed.out_est, run.out_omega_IB_B)
    inn = {}
    for name in sorted({r.name for r in run.kf.records}):
        d = run.kf.innovations(name)
        recs = [r for r in run.kf.records if r.name == name]
        d["threshold"] = np.array([np.nan if r.threshold is None else r.threshold
                                   for r in recs])
        inn[name] = d
    rej = run.kf.rejected
    rejected = {"t": np.array([r.t for r in rej]), "stream": [r.name for r in rej],
                "nis": np.array([r.nis for r in rej])}
    blocks = {b.name: list(b.components) for b in lay.blocks}
    meta = {"skipped": {k: {kk.replace(" ", "_").replace("(", "").replace(")", ""): vv
                            for kk, vv in v.items()} for k, v in run.skipped.items()},
            **{k: float(v) for k, v in run.timing.items()}}
    meta["readmissions"] = readmission_table(run.readmissions)
    integrity = _integrity(getattr(run, "models", ()), inn)
    if integrity:
        meta["integrity"] = integrity
    if getattr(run, "alignment", None):
        meta["alignment"] = dict(run.alignment)
    if smoothed is not None:
        meta.update({k: float(v) for k, v in smoothed.timing.items()})
    return Result(filt, smo, inn, rejected, dict(run.lever_arms), blocks, config_text,
                  dataset_hash, meta)
