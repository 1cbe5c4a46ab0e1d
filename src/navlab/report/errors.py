"""Errors of a navigation solution against the truth or a reference position stream.

Errors are *estimate − truth*: position in the true north-east-down frame [m] (exact, via
:func:`navlab.nvector.delta`), velocity N-E-D [m/s], roll/pitch/yaw differences wrapped to
(−π, π] [rad] — the quantities whose σ a ``Solution`` carries. The truth is interpolated to the
solution times (n-vector: Gade's linear interpolation; depth and velocity: linear; attitude:
geodesic on SO(3)); solution samples outside the truth span are left out, never extrapolated.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from navlab import nvector as nv
from navlab.export._point import point_track
from navlab.rotations import R2rotvec, R2zyx, rotvec2R, wrap_angle

Array = NDArray[np.float64]


@dataclass(frozen=True)
class NavErrors:
    """Errors at the solution rows ``rows`` (times ``t``); ``None`` where not available
    (a position-only reference has no velocity or attitude)."""

    reference: str
    rows: NDArray[np.intp]
    t: Array
    dp_N: Array
    sigma_p: Array
    dv_N: Array | None = None
    sigma_v: Array | None = None
    drpy: Array | None = None
    sigma_rpy: Array | None = None




def _bracket(t_ref: Array, t: Array) -> tuple[NDArray[np.intp], NDArray[np.intp], Array, Array]:
    """Rows of ``t`` inside ``[t_ref[0], t_ref[-1]]``, their left reference index and fraction."""
    t_ref = np.asarray(t_ref, dtype=float)
    inside = np.flatnonzero((t >= t_ref[0]) & (t <= t_ref[-1]))
    tt = t[inside]
    if t_ref.size == 1:
        return inside, np.zeros(tt.size, dtype=np.intp), np.zeros(tt.size), tt
    i0 = np.clip(np.searchsorted(t_ref, tt, side="right") - 1, 0, t_ref.size - 2)
    frac = (tt - t_ref[i0]) / (t_ref[i0 + 1] - t_ref[i0])
    return inside, i0, frac, tt


def truth_at(truth, t: Array) -> dict[str, Array]:
    """The truth's ``n_EB_E``, ``z_EB``, ``v_EB_N``, ``R_NB`` at the times ``t`` that lie inside
    its span; ``rows`` gives which entries of ``t`` those are."""
    for k in ("n_EB_E", "z_EB", "v_EB_N", "R_NB"):
        if k not in truth:
            raise KeyError(f"truth has no {k!r} array (needs n_EB_E, z_EB, v_EB_N, R_NB)")
    t = np.asarray(t, dtype=float)
    rows, i0, f, tt = _bracket(truth.t, t)
    n, z = np.asarray(truth.n_EB_E), np.asarray(truth.z_EB).reshape(-1)
    v, R = np.asarray(truth.v_EB_N), np.asarray(truth.R_NB)
    if truth.t.size == 1:
        return {"rows": rows, "t": tt, "n_EB_E": n[i0], "z_EB": z[i0], "v_EB_N": v[i0],
                "R_NB": R[i0]}
    i1 = i0 + 1
    n_t = nv.interpolate(tt, truth.t[i0], n[i0], truth.t[i1], n[i1])
    z_t = z[i0] + f * (z[i1] - z[i0])
    v_t = v[i0] + f[:, None] * (v[i1] - v[i0])
    R0 = R[i0]
    dth = R2rotvec(np.swapaxes(R0, -1, -2) @ R[i1])
    R_t = R0 @ rotvec2R(f[:, None] * dth)
    return {"rows": rows, "t": tt, "n_EB_E": n_t, "z_EB": z_t, "v_EB_N": v_t, "R_NB": R_t}


def truth_errors(sol, truth) -> NavErrors:
    """Position, velocity and attitude errors of ``sol`` against the ``truth`` Series."""
    tr = truth_at(truth, np.asarray(sol.t, dtype=float))
    r = tr["rows"]
    z_est = np.asarray(sol.z_EB).reshape(-1)[r]
    dp = nv.delta(tr["n_EB_E"], np.asarray(sol.n_EB_E)[r], tr["z_EB"], z_est).p_AB_N
    dv = np.asarray(sol.v_EB_N)[r] - tr["v_EB_N"]
    yaw, pitch, roll = R2zyx(tr["R_NB"])
    est = np.column_stack([np.reshape(sol.roll, -1)[r], np.reshape(sol.pitch, -1)[r],
                           np.reshape(sol.yaw, -1)[r]])
    da = wrap_angle(est - np.column_stack([roll, pitch, yaw]))
    return NavErrors("truth", r, tr["t"], dp, np.asarray(sol.sigma_p_EB_N)[r], dv,
                     np.asarray(sol.sigma_v_EB_N)[r], da, np.asarray(sol.sigma_rpy)[r])


def reference_errors(sol, stream, p_BS_B=None, name: str = "reference") -> NavErrors:
    """Position errors of ``sol`` (at the stream's sensor point, lever arm ``p_BS_B``, default
    the stream's own) against a position stream (``p_ES_E`` field, ECEF [m]),
    at the stream samples inside the solution span (solution interpolated linearly to them).
    ``sigma_p`` is the solution's σ (the reference's own error is not included)."""
    field = "p_ES_E" if "p_ES_E" in stream.fields else None
    if field is None:
        raise KeyError(f"reference stream {stream.name!r} has no p_ES_E field")
    lev = stream.p_BS_B if p_BS_B is None else p_BS_B
    track = point_track(sol, lev)
    p_ref = np.asarray(stream.fields[field], dtype=float)
    t_ref = np.asarray(stream.t, dtype=float)
    ok = np.all(np.isfinite(p_ref), axis=1)
    if stream.quality is not None:
        ok &= np.asarray(stream.quality) > 0
    p_ref, t_ref = p_ref[ok], t_ref[ok]
    rows, i0, f, tt = _bracket(np.asarray(sol.t, dtype=float), t_ref)
    if tt.size == 0 or np.asarray(sol.t).size < 2:
        empty = np.zeros((0, 3))
        return NavErrors(name, rows, tt, empty, empty)
    i1 = i0 + 1
    n_s = nv.lat_lon2n_E(track.lat, track.lon)
    n_i = nv.interpolate(tt, track.t[i0], n_s[i0], track.t[i1], n_s[i1])
    h_i = track.height[i0] + f * (track.height[i1] - track.height[i0])
    n_r, z_r = nv.p_EB_E2n_EB_E(p_ref[rows])
    dp = nv.delta(n_r, n_i, np.reshape(z_r, -1), -h_i).p_AB_N
    sig = np.asarray(sol.sigma_p_EB_N)
    sig_i = sig[i0] + f[:, None] * (sig[i1] - sig[i0])
    return NavErrors(name, rows, tt, dp, sig_i)
