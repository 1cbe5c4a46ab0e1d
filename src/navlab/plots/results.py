"""Plots of an estimator result in NavLab colours: black truth, blue measurements, green filter,
red smoother (magenta is kept for the free-inertial solution).

Every function takes a :class:`~navlab.estimation.result.Result` (or errors computed by
:mod:`navlab.report.errors`), draws one figure, saves it as PNG when ``path`` is given and
returns the path (or the open figure). Horizontal positions are north/east metres from the first
filter sample (exact, :func:`navlab.nvector.delta`); angles are shown in degrees. Lines with more
than ``MAX_LINE_POINTS`` samples are drawn decimated (plots only; statistics use every sample);
rejected measurements are always all marked.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from navlab import nvector as nv
from navlab.plots.style import COLORS, new_figure, save
from navlab.rotations import R2zyx

MAX_LINE_POINTS = 20000
_POSITION_FIELDS = ("p_ES_E",)
_COMP_STYLES = ("-", "--", ":")
REJECTED_COLOR = "tab:orange"


def _dec(n: int) -> slice:
    return slice(None, None, max(1, int(np.ceil(n / MAX_LINE_POINTS))))


def _done(fig, path):
    if path is None:
        return fig
    save(fig, path)
    return Path(path)


def _solutions(result) -> list[tuple[str, Any]]:
    out = [("filter", result.filter)]
    if result.smoother is not None:
        out.append(("smoother", result.smoother))
    return out


def _origin(result) -> tuple[np.ndarray, float]:
    return np.asarray(result.filter.n_EB_E)[0], float(np.reshape(result.filter.z_EB, -1)[0])


def _ned(origin, n_E, z) -> np.ndarray:
    return nv.delta(origin[0], n_E, origin[1], np.reshape(z, -1)).p_AB_N


def plot_track(result, truth=None, streams: Mapping[str, Any] | None = None, path=None):
    """Horizontal track (north vs east [m]): truth, position measurements, filter, smoother."""
    fig, ax = new_figure(title="Horizontal track", sharex=False, size=(8.0, 7.0))
    ax = ax[0]
    origin = _origin(result)
    if truth is not None:
        ned = _ned(origin, truth.n_EB_E, truth.z_EB)
        s = _dec(len(ned))
        ax.plot(ned[s, 1], ned[s, 0], color=COLORS["truth"], lw=1.2, label="truth")
    for name, st in (streams or {}).items():
        f = next((f for f in _POSITION_FIELDS if f in st.fields), None)
        if f is None:
            continue
        p = np.asarray(st.fields[f], dtype=float)
        p = p[np.all(np.isfinite(p), axis=1)]
        if p.size == 0:
            continue
        n_m, z_m = nv.p_EB_E2n_EB_E(p)
        m = _ned(origin, n_m, z_m)
        ax.plot(m[:, 1], m[:, 0], ".", ms=2.5, color=COLORS["measurement"], label=name)
    for which, sol in _solutions(result):
        ned = _ned(origin, sol.n_EB_E, sol.z_EB)
        s = _dec(len(ned))
        ax.plot(ned[s, 1], ned[s, 0], color=COLORS[which], lw=1.0, label=which)
    ax.plot(0.0, 0.0, "o", color=COLORS["filter"], mfc="none", label="start")
    ax.set_xlabel("east [m]")
    ax.set_ylabel("north [m]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    return _done(fig, path)


def _three(title: str, ylabels, series, path, xlabel="time [s]"):
    """Three stacked axes; ``series`` = [(label, colour, t, Y (M,3), style)]."""
    fig, axes = new_figure(3, 1, title=title, size=(10.0, 8.0))
    for label, color, t, Y, style in series:
        s = _dec(len(t))
        for i in range(3):
            axes[i].plot(t[s], Y[s, i], style, color=color, lw=1.0, ms=2, label=label)
    for i in range(3):
        axes[i].set_ylabel(ylabels[i])
        axes[i].grid(True, alpha=0.3)
    axes[0].legend(loc="best", fontsize=8)
    axes[-1].set_xlabel(xlabel)
    return _done(fig, path)


def plot_position(result, truth=None, path=None):
    """North, east [m] from the start and height [m] vs time."""
    origin = _origin(result)
    series = []
    if truth is not None:
        ned = _ned(origin, truth.n_EB_E, truth.z_EB)
        series.append(("truth", COLORS["truth"], np.asarray(truth.t),
                       np.column_stack([ned[:, 0], ned[:, 1], -np.reshape(truth.z_EB, -1)]),
                       "-"))
    for which, sol in _solutions(result):
        ned = _ned(origin, sol.n_EB_E, sol.z_EB)
        series.append((which, COLORS[which], np.asarray(sol.t),
                       np.column_stack([ned[:, 0], ned[:, 1], np.reshape(sol.height, -1)]), "-"))
    return _three("Position", ("north [m]", "east [m]", "height [m]"), series, path)


def plot_velocity(result, truth=None, path=None):
    """Velocity north, east, down [m/s] vs time."""
    series = []
    if truth is not None:
        series.append(("truth", COLORS["truth"], np.asarray(truth.t),
                       np.asarray(truth.v_EB_N), "-"))
    for which, sol in _solutions(result):
        series.append((which, COLORS[which], np.asarray(sol.t), np.asarray(sol.v_EB_N), "-"))
    return _three("Velocity", ("v north [m/s]", "v east [m/s]", "v down [m/s]"), series, path)


def plot_attitude(result, truth=None, path=None):
    """Roll, pitch, yaw [deg] vs time."""
    series = []
    if truth is not None:
        yaw, pitch, roll = R2zyx(np.asarray(truth.R_NB))
        series.append(("truth", COLORS["truth"], np.asarray(truth.t),
                       np.rad2deg(np.column_stack([roll, pitch, yaw])), "-"))
    for which, sol in _solutions(result):
        rpy = np.column_stack([np.reshape(sol.roll, -1), np.reshape(sol.pitch, -1),
                               np.reshape(sol.yaw, -1)])
        series.append((which, COLORS[which], np.asarray(sol.t), np.rad2deg(rpy), "-"))
    return _three("Attitude", ("roll [deg]", "pitch [deg]", "yaw [deg]"), series, path)


def plot_sigma(result, path=None):
    """σ of position N/E/D [m], velocity [m/s] and attitude [deg]: filter green, smoother red;
    components solid, dashed, dotted."""
    fig, axes = new_figure(3, 1, title="Estimated standard deviations", size=(10.0, 8.0))
    names = (("sigma_p_EB_N", 1.0, "position σ [m]", ("N", "E", "D")),
             ("sigma_v_EB_N", 1.0, "velocity σ [m/s]", ("N", "E", "D")),
             ("sigma_rpy", 180.0 / np.pi, "attitude σ [deg]", ("roll", "pitch", "yaw")))
    for which, sol in _solutions(result):
        t = np.asarray(sol.t)
        s = _dec(t.size)
        for ax, (k, scale, _, comps) in zip(axes, names, strict=True):
            Y = np.asarray(getattr(sol, k)) * scale
            for i in range(3):
                ax.plot(t[s], Y[s, i], _COMP_STYLES[i], color=COLORS[which], lw=1.0,
                        label=f"{which} {comps[i]}")
    for ax, (_, _, lab, _) in zip(axes, names, strict=True):
        ax.set_ylabel(lab)
        ax.set_yscale("log")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(loc="best", fontsize=7, ncol=2)
    axes[-1].set_xlabel("time [s]")
    return _done(fig, path)


def plot_sensor_errors(result, block: str, truth_series=None, truth_field: str | None = None,
                       components: list[str] | None = None, path=None):
    """Estimates of one sensor-error block with ±σ bands (filter green, smoother red) and the
    true error (black) when ``truth_series``/``truth_field`` are given. SI units of the block."""
    est = np.asarray(result.filter.sensors[block], dtype=float)
    est = est.reshape(est.shape[0], -1)
    nc = est.shape[1]
    comps = components or result.blocks.get(block) or [f"{block}[{i}]" for i in range(nc)]
    fig, axes = new_figure(nc, 1, title=f"Sensor error: {block}",
                           size=(10.0, max(3.0, 2.4 * nc)))
    for which, sol in _solutions(result):
        if block not in sol.sensors:
            continue
        t = np.asarray(sol.t)
        x = np.asarray(sol.sensors[block], dtype=float).reshape(t.size, -1)
        sg = np.asarray(sol.sigma_sensors[block], dtype=float).reshape(t.size, -1)
        s = _dec(t.size)
        for i in range(nc):
            axes[i].plot(t[s], x[s, i], color=COLORS[which], lw=1.0, label=which)
            axes[i].plot(t[s], x[s, i] + sg[s, i], "--", color=COLORS[which], lw=0.6,
                         label=f"{which} ±σ")
            axes[i].plot(t[s], x[s, i] - sg[s, i], "--", color=COLORS[which], lw=0.6)
    if truth_series is not None and truth_field is not None:
        tt = np.asarray(truth_series.t)
        y = np.asarray(truth_series[truth_field], dtype=float).reshape(tt.size, -1)
        s = _dec(tt.size)
        for i in range(min(nc, y.shape[1])):
            axes[i].plot(tt[s], y[s, i], color=COLORS["truth"], lw=1.0, label="truth")
    for i in range(nc):
        axes[i].set_ylabel(str(comps[i]) if i < len(comps) else f"[{i}]")
        axes[i].grid(True, alpha=0.3)
    axes[0].legend(loc="best", fontsize=7, ncol=3)
    axes[-1].set_xlabel("time [s]")
    return _done(fig, path)


def plot_innovations(result, stream: str, path=None):
    """Innovations of one stream per component (blue), the filter's ±3√S_ii envelope (green),
    rejected measurements marked with orange crosses."""
    d = result.innovations[stream]
    t = np.asarray(d["t"], dtype=float)
    e = np.asarray(d["innovation"], dtype=float).reshape(t.size, -1)
    m = e.shape[1]
    S = np.asarray(d["S"], dtype=float).reshape(t.size, m, m)
    sd = np.sqrt(np.maximum(np.diagonal(S, axis1=1, axis2=2), 0.0))
    acc = np.asarray(d["accepted"]).astype(bool).reshape(-1)
    fig, axes = new_figure(m, 1, title=f"Innovations: {stream} ({int((~acc).sum())} rejected)",
                           size=(10.0, max(3.0, 2.4 * m)))
    s = _dec(t.size)
    order = np.argsort(t, kind="stable")
    for i in range(m):
        ax = axes[i]
        a = acc & np.isfinite(e[:, i])
        ax.plot(t[a][s], e[a, i][s], ".", ms=2.5, color=COLORS["measurement"],
                label="innovation")
        ax.plot(t[order][s], 3 * sd[order, i][s], "-", color=COLORS["filter"], lw=0.8,
                label="±3σ (from S)")
        ax.plot(t[order][s], -3 * sd[order, i][s], "-", color=COLORS["filter"], lw=0.8)
        r = ~acc & np.isfinite(e[:, i])
        if r.any():
            # keep the envelope readable: the axis spans ±6σ (or the accepted innovations);
            # rejected values beyond it are drawn at the edge as triangles
            lim = 6 * np.nanmax(sd[:, i]) if np.any(np.isfinite(sd[:, i])) else np.nan
            big = np.nanmax(np.abs(e[a, i])) if a.any() else 0.0
            L = max(lim, 1.2 * big) if np.isfinite(lim) and lim > 0 else np.inf
            inside = r & (np.abs(e[:, i]) <= 0.95 * L)
            out = r & ~inside
            if inside.any():
                ax.plot(t[inside], e[inside, i], "x", ms=7, mew=1.5, color=REJECTED_COLOR,
                        label="rejected")
            for sign, mk in ((1.0, "^"), (-1.0, "v")):
                o = out & (np.sign(e[:, i]) == sign)
                if o.any():
                    ax.plot(t[o], np.full(int(o.sum()), sign * 0.95 * L), mk, ms=7,
                            color=REJECTED_COLOR, label="rejected (off scale)")
            if np.isfinite(L):
                ax.set_ylim(-L, L)
        ax.set_ylabel(f"component {i}")
        ax.grid(True, alpha=0.3)
    axes[0].legend(loc="best", fontsize=7, ncol=3)
    axes[-1].set_xlabel("time [s]")
    return _done(fig, path)


def plot_errors(errors: Mapping[str, Any], quantity: str = "position", path=None):
    """Errors (estimate − truth) with ±σ envelopes, filter green, smoother red.
    ``quantity``: ``"position"`` (N/E/D [m]), ``"velocity"`` ([m/s]) or ``"attitude"``
    (roll/pitch/yaw [deg]). ``errors``: solution name → :class:`NavErrors`."""
    spec = {"position": ("dp_N", "sigma_p", 1.0, ("north [m]", "east [m]", "down [m]")),
            "velocity": ("dv_N", "sigma_v", 1.0, ("v north [m/s]", "v east [m/s]",
                                                  "v down [m/s]")),
            "attitude": ("drpy", "sigma_rpy", 180.0 / np.pi, ("roll [deg]", "pitch [deg]",
                                                               "yaw [deg]"))}
    if quantity not in spec:
        raise ValueError(f"quantity must be one of {sorted(spec)}, got {quantity!r}")
    ek, sk, scale, labels = spec[quantity]
    ref = next(iter(errors.values())).reference if errors else "truth"
    fig, axes = new_figure(3, 1, title=f"{quantity.capitalize()} error vs {ref} with ±σ",
                           size=(10.0, 8.0))
    for which, err in errors.items():
        E, Sg = getattr(err, ek), getattr(err, sk)
        if E is None or E.size == 0:
            continue
        t = err.t
        s = _dec(t.size)
        c = COLORS.get(which, COLORS["filter"])
        for i in range(3):
            axes[i].plot(t[s], scale * E[s, i], color=c, lw=1.0, label=f"{which} error")
            axes[i].plot(t[s], scale * Sg[s, i], "--", color=c, lw=0.7, label=f"{which} ±σ")
            axes[i].plot(t[s], -scale * Sg[s, i], "--", color=c, lw=0.7)
    for i in range(3):
        axes[i].set_ylabel(labels[i])
        axes[i].axhline(0.0, color=COLORS["truth"], lw=0.5)
        axes[i].grid(True, alpha=0.3)
    axes[0].legend(loc="best", fontsize=7, ncol=2)
    axes[-1].set_xlabel("time [s]")
    return _done(fig, path)
