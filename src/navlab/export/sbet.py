"""Applanix SBET trajectory files and their ``smrmsg`` σ companions.

SBET ("smoothed best estimate of trajectory", POSPac output read by LiDAR/survey software):
headerless records of 17 little-endian float64 (136 bytes), in this order (PDAL ``readers.sbet``,
``io/SbetCommon.hpp``; the Applanix record layout ``POS_OUTPUT_T``):

=====  ==================  ======================================================
 off    field               navlab writes
=====  ==================  ======================================================
  0     time               ``t + time_offset`` [s] (GPS seconds of week in POSPac)
  8     latitude           [rad], WGS-84
 16     longitude          [rad]
 24     altitude           ellipsoidal height [m]
 32     x_velocity         [m/s] along the wander frame x axis (α = 0: north)
 40     y_velocity         [m/s] (α = 0: east)
 48     z_velocity         [m/s] down
 56     roll               [rad]
 64     pitch              [rad]
 72     platform_heading   [rad]; true heading = platform_heading − wander_angle
 80     wander_angle       [rad] (navlab writes 0)
 88..   x/y/z_body_accel   [m/s²] kinematic acceleration in B (from the velocity)
112..   x/y/z_body_ang_rate [rad/s] ω_IB_B
=====  ==================  ======================================================

smrmsg: records of 10 little-endian float64 (80 bytes): time [s], north/east/down position RMS
[m], north/east/down velocity RMS [m/s], roll/pitch/heading RMS [arc minutes] (PDAL
``readers.smrmsg``, ``smrmsgFileDimensions``; units from the Applanix ``RMS_OUTPUT_T``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike

from navlab.export._point import point_track
from navlab.export.common import check_solution
from navlab.outputs import atomic_write_bytes
from navlab.rotations import R2zyx, rot_z, zyx2R

__all__ = [
    "SBET_DTYPE",
    "SBET_FIELDS",
    "SMRMSG_DTYPE",
    "SMRMSG_FIELDS",
    "read_sbet",
    "read_smrmsg",
    "sbet_records",
    "sbet_to_navigation",
    "smrmsg_records",
    "write_sbet",
    "write_smrmsg",
]

SBET_FIELDS = ("time", "latitude", "longitude", "altitude", "x_velocity", "y_velocity",
               "z_velocity", "roll", "pitch", "platform_heading", "wander_angle",
               "x_body_accel", "y_body_accel", "z_body_accel", "x_body_ang_rate",
               "y_body_ang_rate", "z_body_ang_rate")
SMRMSG_FIELDS = ("time", "north_position_rms", "east_position_rms", "down_position_rms",
                 "north_velocity_rms", "east_velocity_rms", "down_velocity_rms", "roll_rms",
                 "pitch_rms", "heading_rms")


def _dtype(names: tuple[str, ...]) -> np.dtype:
    return np.dtype({"names": list(names), "formats": ["<f8"] * len(names),
                     "offsets": [8 * i for i in range(len(names))], "itemsize": 8 * len(names)})


#: one SBET record: 17 × ``<f8`` at offsets 0, 8, …, 128 (136 bytes)
SBET_DTYPE = _dtype(SBET_FIELDS)
#: one smrmsg record: 10 × ``<f8`` at offsets 0, 8, …, 72 (80 bytes)
SMRMSG_DTYPE = _dtype(SMRMSG_FIELDS)

_ARCMIN = np.pi / (180.0 * 60.0)  # rad per arc minute


def _body_acceleration(t: np.ndarray, v_N: np.ndarray, R_NB: np.ndarray) -> np.ndarray:
    """``R_BN dv_EB_N/dt`` by second-order finite differences (zeros for one sample)."""
    if t.size < 2:
        return np.zeros_like(v_N)
    a_N = np.gradient(v_N, t, axis=0)
    return np.einsum("kji,kj->ki", R_NB, a_N)


def sbet_records(sol, *, p_BS_B: ArrayLike | None = None, time_offset: float = 0.0) -> np.ndarray:
    """SBET records (structured array of :data:`SBET_DTYPE`) of a ``Solution``, at the point
    with lever arm ``p_BS_B`` [m] (default: the body origin)."""
    n = check_solution(sol, "sbet")
    tr = point_track(sol, p_BS_B)
    rec = np.zeros(n, dtype=SBET_DTYPE)
    rec["time"] = tr.t + float(time_offset)
    rec["latitude"], rec["longitude"], rec["altitude"] = tr.lat, tr.lon, tr.height
    for i, k in enumerate(("x_velocity", "y_velocity", "z_velocity")):
        rec[k] = tr.v_ES_N[:, i]
    rec["roll"], rec["pitch"] = np.reshape(sol.roll, -1), np.reshape(sol.pitch, -1)
    rec["platform_heading"] = np.reshape(sol.yaw, -1)
    rec["wander_angle"] = 0.0
    a_B = _body_acceleration(tr.t, np.asarray(sol.v_EB_N, dtype=float), sol.R_NB)
    w = np.asarray(sol.omega_IB_B, dtype=float) if hasattr(sol, "omega_IB_B") else \
        np.zeros((n, 3))
    for i, ax in enumerate("xyz"):
        rec[f"{ax}_body_accel"] = a_B[:, i]
        rec[f"{ax}_body_ang_rate"] = w[:, i]
    return rec


def smrmsg_records(sol, *, time_offset: float = 0.0) -> np.ndarray:
    """smrmsg records (:data:`SMRMSG_DTYPE`) of a ``Solution``: its 1-σ values (position and
    velocity N/E/D [m, m/s], roll/pitch/yaw [arc minutes])."""
    n = check_solution(sol, "smrmsg")
    sp = np.asarray(sol.sigma_p_EB_N, dtype=float)
    sv = np.asarray(sol.sigma_v_EB_N, dtype=float)
    sa = np.asarray(sol.sigma_rpy, dtype=float) / _ARCMIN
    for nm, a in (("sigma_p_EB_N", sp), ("sigma_v_EB_N", sv), ("sigma_rpy", sa)):
        if a.shape != (n, 3):
            raise ValueError(f"smrmsg: {nm} has shape {a.shape}, expected ({n}, 3)")
        bad = np.flatnonzero(~np.all(np.isfinite(a), axis=1))
        if bad.size:
            raise ValueError(f"smrmsg: {nm} is not finite at row {bad[0]}")
    rec = np.zeros(n, dtype=SMRMSG_DTYPE)
    rec["time"] = np.asarray(sol.t, dtype=float) + float(time_offset)
    for i, ax in enumerate(("north", "east", "down")):
        rec[f"{ax}_position_rms"] = sp[:, i]
        rec[f"{ax}_velocity_rms"] = sv[:, i]
    rec["roll_rms"], rec["pitch_rms"], rec["heading_rms"] = sa[:, 0], sa[:, 1], sa[:, 2]
    return rec


def write_sbet(sol, path: str | Path, *, p_BS_B: ArrayLike | None = None,
               time_offset: float = 0.0) -> Path:
    """Write ``sol`` as an SBET file (atomically); see the module docstring for the layout."""
    path = Path(path)
    try:
        rec = sbet_records(sol, p_BS_B=p_BS_B, time_offset=time_offset)
    except ValueError as e:
        raise ValueError(f"{path}: {e}") from None
    return atomic_write_bytes(path, rec.tobytes())


def write_smrmsg(sol, path: str | Path, *, time_offset: float = 0.0) -> Path:
    """Write the σ of ``sol`` as an smrmsg file (atomically)."""
    path = Path(path)
    try:
        rec = smrmsg_records(sol, time_offset=time_offset)
    except ValueError as e:
        raise ValueError(f"{path}: {e}") from None
    return atomic_write_bytes(path, rec.tobytes())


def _read(path: str | Path, dtype: np.dtype, what: str) -> np.ndarray:
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as e:
        raise OSError(f"{path}: cannot read {what} file: {e.strerror or e}") from None
    if len(data) == 0 or len(data) % dtype.itemsize:
        raise ValueError(f"{path}: not an {what} file: size {len(data)} bytes is not a positive "
                         f"multiple of the {dtype.itemsize}-byte record")
    rec = np.frombuffer(data, dtype=dtype).copy()
    bad = np.flatnonzero(~np.all(np.isfinite(rec.view("<f8").reshape(rec.size, -1)), axis=1))
    if bad.size:
        raise ValueError(f"{path}: {what} record {bad[0]} has a non-finite value")
    return rec


def read_sbet(path: str | Path) -> np.ndarray:
    """The records of an SBET file as a structured array (:data:`SBET_DTYPE`)."""
    return _read(path, SBET_DTYPE, "SBET")


def read_smrmsg(path: str | Path) -> np.ndarray:
    """The records of an smrmsg file (:data:`SMRMSG_DTYPE`; attitude RMS in arc minutes)."""
    return _read(path, SMRMSG_DTYPE, "smrmsg")


def sbet_to_navigation(rec: np.ndarray) -> dict[str, np.ndarray]:
    """navlab quantities from SBET records: ``t``, ``lat``, ``lon``, ``height``, ``v_EB_N``
    (N,3), ``R_NB`` (N,3,3), ``roll``/``pitch``/``yaw`` (true heading). The wander frame's x axis
    is taken at azimuth −α (so that true heading = platform_heading − α, as Applanix states):
    ``v_N = Rz(−α) v_L``, ``R_NB = Rz(−α) R_LB``."""
    alpha = rec["wander_angle"]
    R_NL = rot_z(-alpha)
    v_L = np.column_stack([rec["x_velocity"], rec["y_velocity"], rec["z_velocity"]])
    R_LB = zyx2R(rec["platform_heading"], rec["pitch"], rec["roll"])
    R_NB = R_NL @ R_LB
    yaw, pitch, roll = R2zyx(R_NB)
    return {"t": rec["time"].copy(), "lat": rec["latitude"].copy(),
            "lon": rec["longitude"].copy(), "height": rec["altitude"].copy(),
            "v_EB_N": np.einsum("kij,kj->ki", R_NL, v_L), "R_NB": R_NB,
            "roll": roll, "pitch": pitch, "yaw": yaw}
