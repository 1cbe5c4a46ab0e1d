"""Plots of a simulation: truth (black) and measurements (blue).

Works on any truth object with ``t``, ``n_EB_E``, ``z_EB``, ``R_NB``, ``v_EB_N`` arrays and on
streams with ``t`` and ``fields`` (``navlab.data.Stream``). Horizontal positions are shown as
north/east metres from the first truth point (exact, via :func:`navlab.nvector.delta`); time in
seconds from the first truth sample; yaw unwrapped; lines broken at gaps and decimated by
min/max envelopes (:mod:`navlab.plots.lines`); sensor errors in datasheet units.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from navlab import nvector as nv
from navlab.plots.lines import line_xy, time_axis, unwrap_angle
from navlab.plots.quantities import pretty_unit
from navlab.plots.style import COLORS, new_figure, save
from navlab.rotations import R2zyx

# the stream fields that hold an ECEF position of the measured point (gnss_position, usbl)
_POSITION_FIELDS = ("p_ES_E",)
_STYLES = ("-", "--", ":")
_AXES3 = ("x", "y", "z")


def _north_east_down(n_E0, z0, n_E, z):
    return nv.delta(n_E0, n_E, z0, z).p_AB_N


def _position_streams(streams: Mapping[str, Any]):
    for name, s in streams.items():
        f = next((f for f in _POSITION_FIELDS if f in s.fields), None)
        if f is not None:
            yield name, s, np.asarray(s.fields[f])


def plot_track(truth, streams: Mapping[str, Any] | None = None, path=None):
    """Horizontal track: north vs east [m] from the start, with position measurements."""
    fig, ax = new_figure(title="Horizontal track", sharex=False, size=(8.0, 7.0),
                         pyplot=path is None)
    ax = ax[0]
    n0, z0 = truth.n_EB_E[0], truth.z_EB[0]
    ned = _north_east_down(n0, z0, truth.n_EB_E, truth.z_EB)
    e, n = line_xy(ned[:, 1], ned[:, 0])
    ax.plot(e, n, color=COLORS["truth"], lw=1.2, label="truth")
    for name, _s, p in _position_streams(streams or {}):
        ok = np.all(np.isfinite(p), axis=1)
        n_m, z_m = nv.p_EB_E2n_EB_E(p[ok])
        m = _north_east_down(n0, z0, n_m, z_m)
        ax.plot(m[:, 1], m[:, 0], ".", ms=2, color=COLORS["measurement"], label=name)
    ax.plot(ned[0, 1], ned[0, 0], "o", color=COLORS["truth"], mfc="none", label="start")
    ax.set_xlabel("east [m]")
    ax.set_ylabel("north [m]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    return _done(fig, path)


def plot_attitude_velocity(truth, streams: Mapping[str, Any] | None = None, path=None):
    """Roll, pitch, yaw (unwrapped) [°], NED velocity [m/s] and height [m] of the truth vs
    time, with depth measurements as −depth."""
    fig, axes = new_figure(3, 1, title="Truth: attitude, velocity, height", size=(10.0, 9.0),
                           pyplot=path is None)
    time = time_axis(float(truth.t[0]), streams)
    t = time(truth.t)
    yaw, pitch, roll = R2zyx(truth.R_NB)
    for label, v, ls in (("roll", roll, "-"), ("pitch", pitch, "--"),
                         ("yaw (unwrapped)", unwrap_angle(yaw), ":")):
        axes[0].plot(*line_xy(t, np.rad2deg(v)), ls, color=COLORS["truth"], label=label)
    axes[0].set_ylabel("attitude [°]")
    for i, (label, ls) in enumerate((("north", "-"), ("east", "--"), ("down", ":"))):
        axes[1].plot(*line_xy(t, truth.v_EB_N[:, i]), ls, color=COLORS["truth"],
                     label=f"v {label}")
    axes[1].set_ylabel("velocity [m/s]")
    axes[2].plot(*line_xy(t, -np.reshape(truth.z_EB, -1)), color=COLORS["truth"],
                 label="height (truth)")
    for name, s in (streams or {}).items():
        if "depth" in s.fields:
            axes[2].plot(time(s.t), -np.asarray(s.fields["depth"]), ".", ms=2,
                         color=COLORS["measurement"], label=f"−{name}")
    axes[2].set_ylabel("height [m]")
    axes[2].set_xlabel(time.label)
    for ax in axes:
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper right", fontsize=8)
    return _done(fig, path)


def _error_panels(sensor_errors: Mapping[str, Any], streams: Mapping[str, Any] | None):
    """(t, values, axis label, component names) of each plotted true error."""
    from navlab import units

    panels = []
    for name, series in sensor_errors.items():
        arrays = series.arrays
        if "gyro_bias" in arrays or "accel_bias" in arrays:  # the IMU
            for key, what, unit in (("gyro_bias", "gyro bias", "deg/h"),
                                    ("accel_bias", "accel bias", "ug")):
                if key in arrays:
                    panels.append((series.t, units.from_si(np.asarray(arrays[key]), unit),
                                   f"{name}: {what} [{pretty_unit(unit)}]", _AXES3))
            continue
        for key, v in arrays.items():  # the measured − true error of the stream's output fields
            if streams is None or (name in streams and key in streams[name].fields):
                unit = series.units.get(key, "")
                v = np.asarray(v, dtype=float)
                if unit == "rad":
                    v, unit = np.rad2deg(v), "deg"
                comps = _AXES3 if v.ndim > 1 and v.shape[1] == 3 else ()
                frame = "E" if key.endswith("_E") else ("S" if key.endswith("_S") else "")
                comps = tuple(f"{frame} {c}".strip() for c in comps)
                panels.append((series.t, v, f"{name}: {key} error [{pretty_unit(unit)}]",
                               comps))
    return panels


def plot_sensor_errors(
    sensor_errors: Mapping[str, Any],
    streams: Mapping[str, Any] | None = None,
    path=None,
    title: str = "True sensor errors",
):
    """True sensor errors vs time: IMU biases (°/h, µg) and each aiding stream's total error
    (measured − true of its output fields), components solid/dashed/dotted.

    ``sensor_errors``: stream name → series with ``t``, ``arrays`` and ``units``
    (``navlab.data.Series``); ``streams`` tells which arrays are output fields (default: all).
    """
    panels = _error_panels(sensor_errors, streams)
    if not panels:
        return None
    fig, axes = new_figure(
        len(panels), 1, title=title, size=(10.0, 2.2 * len(panels) + 1), sharex=False,
        pyplot=path is None,
    )
    t0 = min(float(np.asarray(p[0])[0]) for p in panels if len(p[0]))
    time = time_axis(t0, streams)
    for ax, (t, v, label, comps) in zip(axes, panels, strict=True):
        v = v[:, None] if v.ndim == 1 else v.reshape(v.shape[0], -1)
        for j in range(v.shape[1]):
            ax.plot(*line_xy(time(t), v[:, j]), color=COLORS["truth"], ls=_STYLES[j % 3],
                    lw=0.8, label=comps[j] if j < len(comps) else None)
        ax.set_ylabel(label, fontsize=8)
        ax.grid(True, alpha=0.3)
        if v.shape[1] > 1 and comps:
            ax.legend(loc="upper right", fontsize=7)
        ax.set_xlabel(time.label, fontsize=8)
    return _done(fig, path)


def _done(fig, path):
    if path is None:
        return fig
    save(fig, path)
    return Path(path)


def save_simulation_plots(
    truth, streams: Mapping[str, Any], outdir, sensor_errors: Mapping[str, Any] | None = None
) -> list[Path]:
    """Write the standard simulation plots as PNG files into ``outdir``; returns their paths."""
    out = Path(outdir)
    out.mkdir(parents=True, exist_ok=True)
    paths = [
        plot_track(truth, streams, out / "track.png"),
        plot_attitude_velocity(truth, streams, out / "truth.png"),
    ]
    if sensor_errors:
        p = plot_sensor_errors(sensor_errors, streams, out / "sensor_errors.png")
        if p is not None:
            paths.append(p)
    return paths
