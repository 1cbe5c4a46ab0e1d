"""Plots of a simulation: truth (black) and measurements (blue).

Works on any truth object with ``t``, ``n_EB_E``, ``z_EB``, ``R_NB``, ``v_EB_N`` arrays and on
streams with ``t`` and ``fields`` (``navlab.data.Stream``). Horizontal positions are shown as
north/east metres from the first truth point (exact, via :func:`navlab.nvector.delta`).
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from navlab import nvector as nv
from navlab.plots.style import COLORS, new_figure, save
from navlab.rotations import R2zyx

# the stream field that holds an ECEF position of the measured point (gnss_position, usbl)
_POSITION_FIELD = "p_ES_E"


def _north_east_down(n_E0, z0, n_E, z):
    return nv.delta(n_E0, n_E, z0, z).p_AB_N


def _position_streams(streams: Mapping[str, Any]):
    for name, s in streams.items():
        if _POSITION_FIELD in s.fields:
            yield name, s, np.asarray(s.fields[_POSITION_FIELD])


def plot_track(truth, streams: Mapping[str, Any] | None = None, path=None):
    """Horizontal track: north vs east [m] from the start, with position measurements."""
    fig, ax = new_figure(title="Horizontal track", sharex=False, size=(8.0, 7.0))
    ax = ax[0]
    n0, z0 = truth.n_EB_E[0], truth.z_EB[0]
    ned = _north_east_down(n0, z0, truth.n_EB_E, truth.z_EB)
    ax.plot(ned[:, 1], ned[:, 0], color=COLORS["truth"], lw=1.2, label="truth")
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
    """Roll, pitch, yaw [deg], NED velocity [m/s] and height [m] of the truth vs time."""
    fig, axes = new_figure(3, 1, title="Truth: attitude, velocity, height", size=(10.0, 9.0))
    t = truth.t
    yaw, pitch, roll = R2zyx(truth.R_NB)
    for label, v, ls in (("roll", roll, "-"), ("pitch", pitch, "--"), ("yaw", yaw, ":")):
        axes[0].plot(t, np.rad2deg(v), ls, color=COLORS["truth"], label=label)
    axes[0].set_ylabel("attitude [deg]")
    for i, (label, ls) in enumerate((("north", "-"), ("east", "--"), ("down", ":"))):
        axes[1].plot(t, truth.v_EB_N[:, i], ls, color=COLORS["truth"], label=f"v {label}")
    axes[1].set_ylabel("velocity [m/s]")
    axes[2].plot(t, -truth.z_EB, color=COLORS["truth"], label="height (truth)")
    for name, s in (streams or {}).items():
        if "depth" in s.fields:
            axes[2].plot(
                s.t,
                -np.asarray(s.fields["depth"]),
                ".",
                ms=2,
                color=COLORS["measurement"],
                label=f"−{name}",
            )
    axes[2].set_ylabel("height [m]")
    axes[2].set_xlabel("time [s]")
    for ax in axes:
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize=8)
    return _done(fig, path)


def plot_sensor_errors(
    sensor_errors: Mapping[str, Any],
    streams: Mapping[str, Any] | None = None,
    path=None,
    title: str = "True sensor errors",
):
    """True sensor errors vs time: IMU biases (°/h, µg) and each aiding stream's total error
    (measured − true of its output fields).

    ``sensor_errors``: stream name → series with ``t``, ``arrays`` and ``units``
    (``navlab.data.Series``); ``streams`` tells which arrays are output fields (default: all).
    """
    panels = []
    for name, series in sensor_errors.items():
        arrays = series.arrays
        if name == "imu":
            if "gyro_bias" in arrays:
                panels.append((series.t, np.rad2deg(arrays["gyro_bias"]) * 3600, "gyro bias [°/h]"))
            if "accel_bias" in arrays:
                panels.append((series.t, arrays["accel_bias"] / 9.80665e-6, "accel bias [µg]"))
            continue
        for key, v in arrays.items():  # the measured − true error of the stream's output fields
            if streams is None or (name in streams and key in streams[name].fields):
                unit = series.units.get(key, "")
                panels.append((series.t, np.asarray(v), f"{name}: {key} error [{unit}]"))
    if not panels:
        return None
    fig, axes = new_figure(
        len(panels), 1, title=title, size=(10.0, 2.2 * len(panels) + 1), sharex=False
    )
    for ax, (t, v, label) in zip(axes, panels, strict=True):
        v = v[:, None] if v.ndim == 1 else v
        for j in range(v.shape[1]):
            ax.plot(
                t,
                v[:, j],
                color=COLORS["truth"],
                ls=("-", "--", ":")[j % 3],
                lw=0.8,
                label=f"axis {j}" if v.shape[1] > 1 else None,
            )
        ax.set_ylabel(label, fontsize=8)
        ax.grid(True, alpha=0.3)
        if v.shape[1] > 1:
            ax.legend(loc="best", fontsize=7)
    axes[-1].set_xlabel("time [s]")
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
