"""Plain-text summary of a dataset or result (what ``navlab info FILE`` prints).

Works on in-memory datasets and on lazily opened files alike: it only reads shapes, dtypes,
attributes and the first/last time of each axis, so it is fast on multi-gigabyte files.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import numpy as np
from rich.text import Text

from navlab.data.container import Leaf, Node
from navlab.data.dataset import Dataset, _series_leaves
from navlab.data.series import Series
from navlab.data.stream import Stream
from navlab.rotations import R2zyx

__all__ = ["info_text", "styled", "summary"]


def _span(t: Any) -> tuple[int, str]:
    n = int(np.shape(t)[0])
    if n == 0:
        return 0, "empty"
    t0, t1 = float(t[0]), float(t[n - 1])
    rate = f", {(n - 1) / (t1 - t0):.6g} Hz" if n > 1 and t1 > t0 else ""
    return n, f"{t0:.3f} – {t1:.3f} s ({_duration(t1 - t0)}{rate})"


def _duration(d: float) -> str:
    h, rem = divmod(d, 3600.0)
    m, s = divmod(rem, 60.0)
    return f"{int(h)}:{int(m):02d}:{s:06.3f}"


def _shape(a: Any) -> str:
    rest = tuple(np.shape(a)[1:])
    return "" if not rest else "(" + ",".join(map(str, rest)) + ")"


def _array(name: str, a: Any, unit: str | None, frame: str | None) -> str:
    dt = np.dtype(a.dtype)
    extra = "" if dt == np.float64 else f" {dt}"
    fr = f" [{frame}]" if frame else ""
    return f"{name}{_shape(a)} {unit or '?'}{fr}{extra}"


def _value(v: Any) -> str:
    if isinstance(v, np.ndarray | list) and np.size(v) > 6:
        return f"<{np.shape(v)} {np.asarray(v).dtype}>" if isinstance(v, np.ndarray) \
            else f"<{len(v)} items>"
    if isinstance(v, np.ndarray):
        return np.array2string(v, precision=6, separator=", ")
    if isinstance(v, dict):
        return "{" + ", ".join(f"{k}={_value(x)}" for k, x in v.items()) + "}"
    if isinstance(v, str) and len(v) > 60:
        return repr(v[:57] + "...")
    return repr(v) if isinstance(v, str) else str(v)


def _stream_lines(s: Stream) -> list[str]:
    n, span = _span(s.t)
    lines = [f"  {s.name} [{s.kind}]: {n} samples, {span}"]
    lines.append("      fields: " + "; ".join(
        _array(k, a, s.units.get(k), s.frames.get(k)) for k, a in s.fields.items()
    ))
    unc = []
    sf = "+".join(s.sigma_fields or ())
    if s.sigma is not None:
        unc.append(f"sigma{_shape(s.sigma)} of {sf}")
    if s.cov is not None:
        unc.append(f"cov{_shape(s.cov)} of {sf}")
    if s.quality is not None:
        unc.append(f"quality {np.dtype(s.quality.dtype)}")
    R = np.asarray(s.R_BS, dtype=float)
    if np.array_equal(R, np.eye(3)):
        mount = "R_BS = I"
    else:
        z, y, x = R2zyx(R)
        mount = f"R_BS zyx = {np.rad2deg(z):.4f}, {np.rad2deg(y):.4f}, {np.rad2deg(x):.4f} deg"
    p = np.asarray(s.p_BS_B, dtype=float)
    unc.append(f"{mount}; p_BS_B = [{p[0]:.4g}, {p[1]:.4g}, {p[2]:.4g}] m")
    lines.append("      " + "; ".join(unc))
    if s.params:
        lines.append("      params: " + ", ".join(f"{k}={_value(v)}" for k, v in s.params.items()))
    return lines


def _series_line(label: str, s: Series, indent: str = "  ") -> list[str]:
    n, span = _span(s.t)
    lines = [f"{indent}{label}: {n} samples, {span}"]
    if s.arrays:
        lines.append(f"{indent}    arrays: " + "; ".join(
            _array(k, a, s.units.get(k), s.frames.get(k)) for k, a in s.arrays.items()))
    if s.attrs:
        lines.append(f"{indent}    attrs: " + ", ".join(f"{k}={_value(v)}"
                                                        for k, v in s.attrs.items()))
    return lines


def _tree_lines(name: str, tree: Any, indent: str) -> list[str]:
    if isinstance(tree, Series):
        return _series_line(name, tree, indent)
    if isinstance(tree, Node):
        arrays = [f"{k}{np.shape(c.data)}" for k, c in tree.children.items()
                  if isinstance(c, Leaf)]
        groups = [k for k, c in tree.children.items() if isinstance(c, Node)]
        return [f"{indent}{name}: raw group; arrays: {', '.join(arrays) or '-'}; "
                f"groups: {', '.join(groups) or '-'}"]
    lines = [f"{indent}{name}/"]
    for k, v in tree.items():
        lines += _tree_lines(k, v, indent + "  ")
    return lines


def summary(ds: Dataset, path: str | Path | None = None) -> str:
    """Summary text: header, provenance, streams (kinds, counts, spans, rates, fields with
    units/frames, σ, mounting, params), truth, result series and metadata."""
    h = ds.header
    title = f"navlab {ds.kind}" + (f" '{path}'" if path is not None else "")
    lines = [title]
    if h:
        lines.append(f"  format {h.get('format')} v{h.get('format_version')}, written by navlab "
                     f"{h.get('navlab_version')}")
    p = ds.provenance
    prov = []
    if p.created_utc:
        prov.append(f"created {p.created_utc}")
    if p.seed is not None:
        prov.append(f"seed {p.seed}")
    if p.command:
        prov.append(f"command {p.command!r}")
    if prov:
        lines.append("  " + ", ".join(prov))
    if p.source_files:
        lines.append("  sources: " + ", ".join(p.source_files))
    if p.config_text:
        cfg = p.config_text.splitlines()
        lines.append(f"  config: {len(cfg)} line(s): {_value(cfg[0] if cfg else '')}")
    span = ds.time_span()
    if span is not None:
        dur = _duration(span[1] - span[0])
        lines.append(f"  time span: {span[0]:.3f} – {span[1]:.3f} s ({dur})")
    lines.append(f"streams ({len(ds.streams)}):")
    for s in ds.streams.values():
        lines += _stream_lines(s)
    if ds.truth is None:
        lines.append("truth: none")
    else:
        lines += _series_line("truth", ds.truth, "")
        for k, e in ds.truth.sensor_errors.items():
            lines += _series_line(f"sensor errors of '{k}'", e, "    ")
    if ds.series:
        n = sum(1 for _ in _series_leaves(ds.series))
        lines.append(f"series ({n}):")
        for k, tree in ds.series.items():
            lines += _tree_lines(k, tree, "  ")
    if ds.meta:
        lines.append("meta: " + ", ".join(f"{k}={_value(v)}" for k, v in ds.meta.items()))
    return "\n".join(lines)


def info_text(path: str | Path) -> str:
    """Summary of the file at ``path``, reading only headers and the ends of time axes."""
    from navlab.data.files import open_dataset

    with open_dataset(path) as ds:
        return summary(ds, path)


_STYLES = (
    (re.compile(r"^(navlab \w+)"), "bold"),
    (re.compile(r"^(streams|truth|series|meta)\b[^:]*:"), "bold"),
    (re.compile(r"^  (\S+) \[(\w+)\]:"), "bold cyan"),
    (re.compile(r"\b(\d+) samples"), "green"),
)


def styled(text: str) -> Text:
    """The summary as ``rich`` text: headings bold, stream names cyan, counts green."""
    out = Text()
    for i, line in enumerate(text.splitlines()):
        t = Text(line)
        for rx, style in _STYLES:
            for m in rx.finditer(line):
                t.stylize(style, m.start(1), m.end(1))
        if i:
            out.append("\n")
        out.append_text(t)
    return out
