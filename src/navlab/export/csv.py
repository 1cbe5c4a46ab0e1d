"""CSV export of one solution of an estimator result: the fixed header :data:`CSV_HEADER`.

Units in the column names (degrees, metres, m/s); positions and velocities of the body origin
or of a stream's sensor point (its lever arm ``p_BS_B``), σ always those of the body origin.
"""

from __future__ import annotations

import io
from pathlib import Path
from typing import Any

import numpy as np

from navlab.errors import InputError
from navlab.export._point import point_track
from navlab.outputs import atomic_write_text

__all__ = ["CSV_HEADER", "export_csv"]

CSV_HEADER = ("time_s,lat_deg,lon_deg,height_m,vel_n_mps,vel_e_mps,vel_d_mps,roll_deg,pitch_deg,"
              "yaw_deg,sd_north_m,sd_east_m,sd_down_m,sd_vel_n_mps,sd_vel_e_mps,sd_vel_d_mps,"
              "sd_roll_deg,sd_pitch_deg,sd_yaw_deg")


def export_csv(result: Any, path: str | Path, solution: str = "filter",
               point: str = "imu") -> Path:
    """Write one solution of ``result`` (a :class:`~navlab.processing.result.Result`) as CSV
    with exactly :data:`CSV_HEADER`.

    ``point``: ``"imu"`` (the body origin, where the IMU is) or the name of a stream whose
    lever arm ``p_BS_B`` gives the point (position ``p_EB_E + R_EB p_BS_B``, velocity
    ``v_EB_N + R_NB (ω_EB_B × p_BS_B)``). The σ columns are those of the body origin."""
    sol = result.solution(solution)
    lever = None
    if point != "imu":
        if point not in result.lever_arms:
            raise InputError(f"point {point!r} is neither 'imu' nor a stream with a lever arm; "
                             f"streams: {', '.join(sorted(result.lever_arms)) or 'none'}")
        lever = result.lever_arms[point]
    trk = point_track(sol, lever)
    d = np.rad2deg
    cols = np.column_stack([sol.t, d(trk.lat), d(trk.lon), trk.height, trk.v_ES_N,
                            d(sol.roll), d(sol.pitch), d(sol.yaw), sol.sigma_p_EB_N,
                            sol.sigma_v_EB_N, d(sol.sigma_rpy)])
    fmt = ["%.6f", "%.10f", "%.10f", "%.4f"] + ["%.5f"] * 3 + ["%.6f"] * 3 + ["%.5g"] * 9
    buf = io.StringIO()
    np.savetxt(buf, cols, delimiter=",", header=CSV_HEADER, comments="", fmt=fmt)
    return atomic_write_text(Path(path), buf.getvalue())
