"""The report page: one self-contained HTML file (inline CSS, no scripts, no network resources)
that shows the summary tables and the PNG plots stored beside it."""

from __future__ import annotations

import html
from typing import Any

import numpy as np

_CSS = """
body { font-family: sans-serif; margin: 2em auto; max-width: 1100px; color: #222; }
h1 { font-size: 1.6em; } h2 { font-size: 1.25em; border-bottom: 1px solid #ccc; }
table { border-collapse: collapse; margin: 0.6em 0 1.2em 0; font-size: 0.9em; }
th, td { border: 1px solid #bbb; padding: 3px 8px; text-align: right; }
th { background: #eee; } td.l, th.l { text-align: left; }
.ok { color: #070; } .bad { color: #b00; font-weight: bold; }
figure { margin: 1em 0 2em 0; } figure img { max-width: 100%; border: 1px solid #ddd; }
figcaption { font-size: 0.85em; color: #555; }
.legend span { display: inline-block; padding: 0 0.6em; font-weight: bold; }
.light { display: inline-block; font-size: 2em; font-weight: bold; padding: 0.2em 1em;
         border-radius: 0.4em; color: white; } .light.green { background: #080; }
.light.red { background: #c00; }
"""


def _e(x: Any) -> str:
    return html.escape(str(x), quote=True)


def _num(x: Any, scale: float = 1.0, fmt: str = ".4g") -> str:
    if x is None:
        return "–"
    return format(float(x) * scale, fmt)


def _table(header: list[str], rows: list[list[str]], left: int = 1) -> str:
    th = "".join(f'<th class="{"l" if i < left else ""}">{_e(h)}</th>'
                 for i, h in enumerate(header))
    body = "".join("<tr>" + "".join(f'<td class="{"l" if i < left else ""}">{c}</td>'
                                    for i, c in enumerate(r)) + "</tr>" for r in rows)
    return f"<table><thead><tr>{th}</tr></thead><tbody>{body}</tbody></table>"


def _overview(s: dict[str, Any]) -> str:
    rows = [["duration", f"{_num(s['duration_s'], fmt='.3f')} s "
                         f"({_num(s['t_start_s'], fmt='.3f')} – {_num(s['t_end_s'], fmt='.3f')})"],
            ["output samples", _e(s["output_samples"])],
            ["solutions", _e(", ".join(s["solutions"]))],
            ["streams used", _e(", ".join(s["streams"]) or "none")],
            ["sensor-error blocks", _e(", ".join(s["sensor_blocks"]) or "none")],
            ["rejected measurements", _e(s["rejected_total"]) + (
                " (" + _e(", ".join(f"{k}: {v}" for k, v in s["rejected"].items())) + ")"
                if s["rejected"] else "")]]
    if s.get("dataset_sha256"):
        rows.append(["dataset SHA-256", f"<code>{_e(s['dataset_sha256'])}</code>"])
    if s.get("dataset_matches_result") is False:
        rows.append(["dataset check", '<span class="bad">the dataset given is not the file this '
                     "result was computed from (SHA-256 differs)</span>"])
    elif s.get("dataset_matches_result"):
        rows.append(["dataset check", '<span class="ok">same file as the result\'s dataset'
                     "</span>"])
    return _table(["item", "value"], rows, left=2)


def _alignment(a: dict[str, Any]) -> str:
    """What the initialisation found (``meta['alignment']``): mode, window, heading source,
    initial attitude, σ and bias estimates, and any other finding as text."""
    def vec(key: str, fmt: str = ".3g") -> str:
        v = a.get(key)
        return "–" if v is None else ", ".join(format(float(x), fmt) for x in v)

    win = a.get("window_s")
    rows = [["mode", _e(a.get("mode", "–"))],
            ["window", "–" if not win else f"{win[0]:.3f} – {win[1]:.3f} s "
                                            f"({win[1] - win[0]:.1f} s)"],
            ["heading source", _e(a.get("heading_source", "–"))],
            ["start time", f"{_num(a.get('t_s'), fmt='.3f')} s"],
            ["roll, pitch, yaw [deg]", ", ".join(_num(a.get(k), fmt=".3f")
                                                 for k in ("roll_deg", "pitch_deg", "yaw_deg"))],
            ["σ attitude N, E, D [deg]", vec("sigma_att_deg")],
            ["σ position N, E, D [m]", vec("sigma_pos_m")],
            ["σ velocity N, E, D [m/s]", vec("sigma_vel_mps")],
            ["gyro bias x, y, z [deg/h]", vec("gyro_bias_dph")],
            ["accelerometer bias x, y, z [mg]", vec("accel_bias_mg")]]
    shown = {"mode", "window_s", "heading_source", "t_s", "roll_deg", "pitch_deg", "yaw_deg",
             "sigma_att_deg", "sigma_pos_m", "sigma_vel_mps", "gyro_bias_dph", "accel_bias_mg"}
    rows += [[_e(k.replace("_", " ")), _e(v)] for k, v in a.items() if k not in shown]
    return _table(["item", "value"], rows, left=2)


def _innovations(s: dict[str, Any]) -> str:
    rows = []
    for name, st in s["innovations"].items():
        band = st["mean_nis_95"]
        cons = st["nis_consistent"]
        cls = "ok" if cons else ("bad" if cons is False else "")
        rows.append([_e(name), _e(st["count"]), _e(st["accepted"]), _e(st["rejected"]),
                     _e(st["dof"]), f'<span class="{cls}">{_num(st["mean_nis"])}</span>',
                     "–" if band is None else f"{band[0]:.3g} – {band[1]:.3g}",
                     _num(st["fraction_inside_3sigma"], fmt=".4f")])
    if not rows:
        return "<p>No innovations recorded.</p>"
    return _table(["stream", "count", "accepted", "rejected", "dof m", "mean NIS",
                   "95 % band of mean NIS", "fraction inside ±3σ (0.9973)"], rows)


def _errors(s: dict[str, Any]) -> str:
    errs = s.get("errors") or {}
    if not errs:
        return "<p>No truth or reference: no error statistics.</p>"
    axes = [("horizontal", "m", 1.0), ("north", "m", 1.0), ("east", "m", 1.0),
            ("down", "m", 1.0), ("v_north", "m/s", 1.0), ("v_east", "m/s", 1.0),
            ("v_down", "m/s", 1.0), ("roll", "deg", 180 / np.pi), ("pitch", "deg", 180 / np.pi),
            ("yaw", "deg", 180 / np.pi)]
    rows = []
    for which, st in errs.items():
        for ax, unit, k in axes:
            if ax not in st:
                continue
            a = st[ax]
            ratio = (a["rms"] / a["mean_sigma"] if a["rms"] is not None and a["mean_sigma"]
                     else None)
            rows.append([_e(which), _e(st["reference"]), _e(f"{ax} [{unit}]"),
                         _num(a["rms"], k), _num(a["max_abs"], k), _num(a["mean_sigma"], k),
                         _num(ratio, fmt=".3g")])
    return _table(["solution", "reference", "quantity", "RMS error", "max |error|", "mean σ",
                   "RMS / mean σ"], rows, left=3)


def _verdict(v: dict[str, Any]) -> str:
    """The one-click light and its criteria (value, threshold, result), then the warnings."""
    green = bool(v.get("green"))
    light = (f'<p class="light {"green" if green else "red"}" data-verdict="{_e(v["light"])}">'
             f'{_e(v["light"])}</p>')
    rows = []
    for c in v.get("criteria", []):
        res = "pass" if c["passed"] else ("FAIL" if c["required"] else "warn")
        cls = "ok" if c["passed"] else ("bad" if c["required"] else "")
        rows.append([_e(c["name"]), _num(c["value"]), _e(c["threshold"]),
                     f'<span class="{cls}">{res}</span>',
                     "required" if c["required"] else "advisory", _e(c["detail"])])
    parts = [light, _table(["criterion", "value", "threshold", "result", "kind", "detail"],
                           rows)]
    warn = v.get("warnings") or []
    if warn:
        parts.append("<p>Warnings:</p><ul>" + "".join(
            f"<li>{_e(w['step'])}: {_e(w['stream'])}: {_e(w['message'])}</li>" for w in warn)
            + "</ul>")
    return "\n".join(parts)


def render_html(summary: dict[str, Any], figures: list[tuple[str, str, str]]) -> str:
    """The page: ``figures`` = [(section, file name, caption)] in display order."""
    title = _e(summary.get("title", "navlab result"))
    parts = ["<!DOCTYPE html>", '<html lang="en"><head><meta charset="utf-8">',
             f"<title>{title}</title>", f"<style>{_CSS}</style></head><body>",
             f"<h1>{title}</h1>",
             '<p class="legend">Colours: <span style="color:black">truth</span>'
             '<span style="color:#1f77b4">measurements</span>'
             '<span style="color:magenta">INS</span><span style="color:green">filter</span>'
             '<span style="color:red">smoother</span></p>',
             *(["<h2>One-click verdict</h2>", _verdict(summary["verdict"])]
               if summary.get("verdict") else []),
             "<h2>Summary</h2>", _overview(summary),
             *(["<h2>Initialisation</h2>", _alignment(summary["alignment"])]
               if summary.get("alignment") else []),
             "<h2>Innovation statistics</h2>", _innovations(summary),
             "<h2>Errors</h2>", _errors(summary)]
    section = None
    for sec, fname, caption in figures:
        if sec != section:
            parts.append(f"<h2>{_e(sec)}</h2>")
            section = sec
        parts.append(f'<figure><img src="{_e(fname)}" alt="{_e(caption)}" '
                     f'data-plot="{_e(fname)}"><figcaption>{_e(caption)}</figcaption></figure>')
    parts += ['<p style="font-size:0.8em;color:#777">Machine-readable: '
              '<a href="summary.json">summary.json</a></p>', "</body></html>", ""]
    return "\n".join(parts)
