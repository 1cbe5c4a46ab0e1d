"""Reading and writing datasets and results: the mapping between :class:`Dataset` and HDF5.

Layout (format version 1; full description in docs/dataset_format.md)::

    /                      header attrs: format, format_version, kind, navlab_version
    /meta                  free-form metadata (attrs; arrays and dicts as children)
    /provenance            attrs: config_text, seed (decimal text), created_utc, source_files,
                           command
    /streams/<name>        attrs: navlab_type="stream", kind, [sigma_fields]
        t                  (N,) float64, unit "s"
        fields/<field>     (N, ...) attrs unit, frame
        sigma | cov        (N,k) | (N,k,k), attr fields
        quality            (N,) integer
        R_BS, p_BS_B       (3,3), (3,)
        params/            free-form parameters (like /meta)
    /truth                 attrs navlab_type="series", allow_nan; t and arrays (unit, frame)
        sensor_errors/<stream>   a series per stream
    /<result group>        a series, or a collection (navlab_type="collection") of them
"""

from __future__ import annotations

import contextlib
import logging
from collections.abc import Iterable, Iterator, Mapping
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from navlab.data.container import (
    FORMAT_VERSION,
    Leaf,
    Node,
    open_groups,
    read_leaf,
    write_groups,
)
from navlab.data.dataset import RESERVED_GROUPS, Dataset, Provenance, utc_now
from navlab.data.errors import DatasetError, FormatError
from navlab.data.migrate import migrate
from navlab.data.series import Series, Truth
from navlab.data.stream import Stream, time_rows

__all__ = [
    "dataset_to_node",
    "identical",
    "open_dataset",
    "read_dataset",
    "write_dataset",
]

_SERIES_KEYS = ("navlab_type", "allow_nan")
_STREAM_KEYS = ("t", "fields", "sigma", "cov", "quality", "R_BS", "p_BS_B", "params")
log = logging.getLogger("navlab.data")


def _ignore(path: Path, where: str, names: list[str]) -> None:
    """Never drop data silently: warn about entries this format version does not know."""
    if names:
        log.warning("file '%s': ignoring %s in '%s' (not part of navlab format version %d)",
                    path, ", ".join(repr(n) for n in names), where, FORMAT_VERSION)


# --------------------------------------------------------------------------- to HDF5 tree


def params_to_node(params: Mapping[str, Any]) -> Node:
    """Free-form dict → group: scalars, text and lists of text as attrs; arrays and dicts as
    children."""
    node = Node()
    for k, v in params.items():
        if isinstance(v, Mapping):
            node.children[k] = params_to_node(v)
        elif isinstance(v, np.ndarray):
            node.children[k] = Leaf(v)
        else:
            node.attrs[k] = v
    return node


def node_to_params(node: Node, file: Path | None = None) -> dict[str, Any]:
    """Inverse of :func:`params_to_node`."""
    out: dict[str, Any] = dict(node.attrs)
    for k, c in node.children.items():
        out[k] = node_to_params(c, file) if isinstance(c, Node) else read_leaf(c, file=file)
    return out


def _series_to_node(s: Series) -> Node:
    clash = [k for k in s.attrs if k in _SERIES_KEYS]
    if clash:
        raise DatasetError(f"attrs {clash} are reserved", stream=s.name)
    nested = [k for k, v in s.attrs.items() if isinstance(v, Mapping)]
    if nested:
        raise DatasetError(f"series attrs must be flat; {nested} are dicts", stream=s.name)
    node = Node(attrs={"navlab_type": "series", "allow_nan": s.allow_nan, **s.attrs})
    node.children["t"] = Leaf(s.t, {"unit": "s"})
    for k, a in s.arrays.items():
        node.children[k] = Leaf(a, {"unit": s.units[k], "frame": s.frames[k]})
    if isinstance(s, Truth) and s.sensor_errors:
        node.children["sensor_errors"] = Node(
            {k: _series_to_node(e) for k, e in s.sensor_errors.items()}
        )
    return node


def _tree_to_node(tree: Any) -> Node:
    if isinstance(tree, Series):
        return _series_to_node(tree)
    if isinstance(tree, Node):
        if tree.attrs.get("navlab_type") in ("series", "collection", "stream"):
            raise DatasetError("a raw group may not claim navlab_type "
                               f"{tree.attrs['navlab_type']!r}")
        return tree
    return Node({k: _tree_to_node(v) for k, v in tree.items()}, {"navlab_type": "collection"})


def _stream_to_node(s: Stream) -> Node:
    attrs: dict[str, Any] = {"navlab_type": "stream", "kind": s.kind}
    if s.sigma_fields is not None:
        attrs["sigma_fields"] = list(s.sigma_fields)
    node = Node(attrs=attrs)
    node.children["t"] = Leaf(s.t, {"unit": "s"})
    node.children["fields"] = Node(
        {k: Leaf(a, {"unit": s.units[k], "frame": s.frames[k]}) for k, a in s.fields.items()}
    )
    sf = list(s.sigma_fields or ())
    if s.sigma is not None:
        node.children["sigma"] = Leaf(s.sigma, {"fields": sf})
    if s.cov is not None:
        node.children["cov"] = Leaf(s.cov, {"fields": sf})
    if s.quality is not None:
        node.children["quality"] = Leaf(s.quality)
    node.children["R_BS"] = Leaf(s.R_BS, {"unit": "1", "frame": "BS"})
    node.children["p_BS_B"] = Leaf(s.p_BS_B, {"unit": "m", "frame": "B"})
    node.children["params"] = params_to_node(s.params)
    return node


def dataset_to_node(ds: Dataset, *, created_utc: str | None = None) -> Node:
    """The HDF5 tree written for ``ds`` (``created_utc`` fills a missing creation time)."""
    p = ds.provenance
    prov: dict[str, Any] = {
        "config_text": p.config_text,
        "created_utc": p.created_utc or created_utc or "",
        "command": p.command,
    }
    if p.seed is not None:
        prov["seed"] = str(int(p.seed))
    if p.source_files:
        prov["source_files"] = list(p.source_files)
    root = Node()
    root.children["meta"] = params_to_node(ds.meta)
    root.children["provenance"] = Node(attrs=prov)
    root.children["streams"] = Node({k: _stream_to_node(s) for k, s in ds.streams.items()})
    if ds.truth is not None:
        root.children["truth"] = _series_to_node(ds.truth)
    for k, tree in ds.series.items():
        root.children[k] = _tree_to_node(tree)
    return root


def write_dataset(
    path: str | Path,
    ds: Dataset,
    *,
    compression: str | None = "gzip",
    compression_level: int = 4,
    validate: bool = True,
) -> Path:
    """Write ``ds`` to ``path`` atomically (temporary file + ``os.replace``); returns the path.

    ``validate`` re-checks every stream first (cheap next to compression). Missing
    ``provenance.created_utc`` is filled with the current UTC time — pass a fixed one for
    byte-identical files from identical content.
    """
    if validate:
        try:
            for s in ds.streams.values():
                s.check()
            if ds.truth is not None:
                ds.truth.check()
                for e in ds.truth.sensor_errors.values():
                    e.check()
            ds.check()
        except DatasetError as e:
            raise e.with_context(file=path) from None
    node = dataset_to_node(ds, created_utc=utc_now())
    return write_groups(path, node, kind=ds.kind, compression=compression,
                        compression_level=compression_level)


# --------------------------------------------------------------------------- from HDF5 tree


def _need(node: Node, key: str, what: Any, path: Path, stream: str | None = None) -> Any:
    if key not in node.children:
        raise FormatError(f"{what} has no '{key}' (not written by navlab, or damaged)",
                          file=path, stream=stream)
    return node.children[key]


def _rows_reader(t_leaf: Leaf, t0: float | None, t1: float | None, lazy: bool, path: Path):
    """(t, read(leaf)) for a time window: the rows are found by binary search on ``t``
    (reading only a few chunks of it) and only those rows of every leaf are read."""
    if lazy:
        return t_leaf.data, lambda leaf: leaf.data
    if t0 is None and t1 is None:
        return np.asarray(read_leaf(t_leaf, file=path)), lambda leaf: read_leaf(leaf, file=path)
    if np.ndim(t_leaf.data) != 1:
        raise FormatError(f"'t' has shape {np.shape(t_leaf.data)}", file=path)
    try:
        sl = time_rows(t_leaf.data, t0, t1)
    except OSError as e:
        raise FormatError(f"cannot read '{t_leaf.data.name}': the file is corrupt ({e}); "
                          "re-create or re-copy it", file=path) from None
    return np.asarray(read_leaf(t_leaf, sl, file=path)), lambda leaf: read_leaf(leaf, sl,
                                                                                 file=path)


def _series_from_node(node: Node, name: str, t0, t1, lazy: bool, path: Path,
                      validate: bool, truth: bool = False) -> Series:
    t, rd = _rows_reader(_need(node, "t", f"series '{name}'", path), t0, t1, lazy, path)
    arrays, units, frames = {}, {}, {}
    sensor_errors: dict[str, Series] = {}
    for k, c in node.children.items():
        if k == "t":
            continue
        if isinstance(c, Node):
            if truth and k == "sensor_errors":
                _ignore(path, f"/{name}/sensor_errors",
                        [sk for sk, sc in c.children.items() if not isinstance(sc, Node)])
                sensor_errors = {
                    sk: _series_from_node(sc, f"{name}/sensor_errors/{sk}", t0, t1, lazy, path,
                                          validate)
                    for sk, sc in c.children.items()
                    if isinstance(sc, Node)
                }
            else:
                _ignore(path, f"/{name}", [k])
            continue
        arrays[k] = rd(c)
        if "unit" in c.attrs:
            units[k] = c.attrs["unit"]
        if "frame" in c.attrs:
            frames[k] = c.attrs["frame"]
    attrs = {k: v for k, v in node.attrs.items() if k not in _SERIES_KEYS}
    kw = dict(t=t, arrays=arrays, units=units, frames=frames, attrs=attrs,
              allow_nan=bool(node.attrs.get("allow_nan", False)), name=name)
    if truth:
        return Truth(**kw, sensor_errors=sensor_errors, validate=validate)
    return Series(**kw, validate=validate)


def _materialize(node: Node, path: Path) -> Node:
    return Node({k: _materialize(c, path) if isinstance(c, Node)
                 else Leaf(read_leaf(c, file=path), dict(c.attrs))
                 for k, c in node.children.items()}, dict(node.attrs))


def _tree_from_node(node: Node, name: str, t0, t1, lazy, path, validate) -> Any:
    kind = node.attrs.get("navlab_type")
    if kind == "series":
        return _series_from_node(node, name, t0, t1, lazy, path, validate)
    if kind == "collection":
        for k, c in node.children.items():
            if not isinstance(c, Node):
                raise FormatError(f"collection '/{name}' holds an array '{k}'; collections "
                                  "hold only series (read it with navlab.data.read_groups)",
                                  file=path)
        return {k: _tree_from_node(c, f"{name}/{k}", t0, t1, lazy, path, validate)
                for k, c in node.children.items()}
    return node if lazy else _materialize(node, path)  # a raw group, kept as is


def _stream_from_node(name: str, node: Node, t0, t1, lazy: bool, path: Path,
                      validate: bool) -> Stream:
    if not isinstance(node, Node) or node.attrs.get("navlab_type") != "stream":
        raise FormatError("is not a navlab stream group", file=path, stream=name)
    t, rd = _rows_reader(_need(node, "t", "the stream", path, name), t0, t1, lazy, path)
    fnode = _need(node, "fields", "the stream", path, name)
    _ignore(path, f"/streams/{name}", [k for k in node.children if k not in _STREAM_KEYS])
    _ignore(path, f"/streams/{name}/fields",
            [k for k, c in fnode.children.items() if not isinstance(c, Leaf)])
    leaves = {k: c for k, c in fnode.children.items() if isinstance(c, Leaf)}
    fields = {k: rd(c) for k, c in leaves.items()}
    units = {k: c.attrs["unit"] for k, c in leaves.items() if "unit" in c.attrs}
    frames = {k: c.attrs["frame"] for k, c in leaves.items() if "frame" in c.attrs}
    opt = {k: rd(node.children[k]) if k in node.children else None
           for k in ("sigma", "cov", "quality")}
    sf = node.attrs.get("sigma_fields")
    return Stream(
        name=name,
        kind=node.attrs.get("kind", "?"),
        t=t,
        fields=fields,
        units=units,
        frames=frames,
        R_BS=read_leaf(_need(node, "R_BS", "the stream", path, name), file=path),
        p_BS_B=read_leaf(_need(node, "p_BS_B", "the stream", path, name), file=path),
        params=node_to_params(node.children["params"], path) if "params" in node else {},
        sigma_fields=None if sf is None else tuple(sf),
        validate=validate,
        **opt,
    )


def _dataset_from_node(root: Node, header: dict[str, Any], path: Path, *,
                       t0=None, t1=None, streams: Iterable[str] | None = None,
                       truth: bool = True, lazy: bool = False, validate: bool = True) -> Dataset:
    root = migrate(root, header.get("format_version"), path)
    try:
        snode = _need(root, "streams", "the file", path)
        names = list(snode.children)
        if streams is not None:
            wanted = [streams] if isinstance(streams, str) else list(streams)
            for w in wanted:
                if w not in snode.children:
                    raise DatasetError(f"no such stream; the file has: {', '.join(names)}",
                                       stream=w)
            names = wanted
        out_streams = {}
        for k in names:
            try:
                out_streams[k] = _stream_from_node(k, snode.children[k], t0, t1, lazy, path,
                                                   validate)
            except DatasetError as e:
                raise e.with_context(stream=k) from None
        tr = None
        if truth and "truth" in root:
            tr = _series_from_node(root.children["truth"], "truth", t0, t1, lazy, path,
                                   validate, truth=True)
            tr.sensor_errors = {k: v for k, v in tr.sensor_errors.items() if k in out_streams}
        pattrs = root.children["provenance"].attrs if "provenance" in root else {}
        seed = pattrs.get("seed")
        src = pattrs.get("source_files", [])
        prov = Provenance(
            config_text=pattrs.get("config_text", ""),
            seed=None if seed in (None, "") else int(seed),
            created_utc=pattrs.get("created_utc") or None,
            source_files=[src] if isinstance(src, str) else list(src),
            command=pattrs.get("command", ""),
        )
        meta = node_to_params(root.children["meta"], path) if "meta" in root else {}
        series = {k: _tree_from_node(c, k, t0, t1, lazy, path, validate)
                  for k, c in root.children.items()
                  if k not in RESERVED_GROUPS and isinstance(c, Node)}
        return Dataset(streams=out_streams, truth=tr, meta=meta, provenance=prov,
                       kind=header["kind"], series=series, header=dict(header),
                       validate=validate)
    except DatasetError as e:
        raise e.with_context(file=path) from None


def read_dataset(
    path: str | Path,
    *,
    t0: float | None = None,
    t1: float | None = None,
    streams: Iterable[str] | None = None,
    truth: bool = True,
    validate: bool = True,
) -> Dataset:
    """Read a dataset or result file into memory, optionally only the rows ``t0 <= t < t1``.

    Time windows read each time axis, locate the rows by binary search and read only those
    rows of the other arrays (chunked storage keeps this proportional to the window).
    ``streams`` selects streams by name; ``truth=False`` skips the truth group. Content is
    validated like on construction (``validate=False`` to skip). Errors name the file.
    """
    path = Path(path)
    with open_groups(path) as (root, header):
        return _dataset_from_node(root, header, path, t0=t0, t1=t1, streams=streams,
                                  truth=truth, validate=validate)


@contextlib.contextmanager
def open_dataset(path: str | Path) -> Iterator[Dataset]:
    """Open a file lazily: the dataset's per-sample arrays are read-only ``h5py.Dataset`` s
    that read from disk only when indexed (``ds.streams["imu"].fields["dv"][i0:i1]``), valid
    inside the ``with`` block. Not validated; use for summaries and partial reads."""
    path = Path(path)
    with open_groups(path) as (root, header):
        yield _dataset_from_node(root, header, path, lazy=True, validate=False)


# --------------------------------------------------------------------------- comparison


def _same_value(a: Any, b: Any) -> bool:
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray) or isinstance(a, h5py.Dataset):
        a, b = np.asarray(a), np.asarray(b)
        return a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()
    return type(a) is type(b) and a == b


def _same_node(a: Node, b: Node) -> bool:
    if list(a.attrs) != list(b.attrs) or list(a.children) != list(b.children):
        return False
    if not all(_same_value(a.attrs[k], b.attrs[k]) for k in a.attrs):
        return False
    for k, ca in a.children.items():
        cb = b.children[k]
        if type(ca) is not type(cb):
            return False
        if isinstance(ca, Node):
            if not _same_node(ca, cb):
                return False
        elif not (_same_value(ca.data, cb.data) and _same_node(Node(attrs=ca.attrs),
                                                               Node(attrs=cb.attrs))):
            return False
    return True


def identical(a: Dataset, b: Dataset) -> bool:
    """True when ``a`` and ``b`` would be written as the same file: same names in the same
    order, same dtypes, shapes and bit patterns (NaN payloads included), same metadata."""
    return _same_node(dataset_to_node(a), dataset_to_node(b))
