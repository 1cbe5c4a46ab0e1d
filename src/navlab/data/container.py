"""The generic navlab HDF5 container: a tree of groups and arrays with attributes.

Datasets (sensor streams) and estimator results are both written through :func:`write_groups`
and read through :func:`read_groups`/:func:`open_groups`, so they share one header, one atomic
write path, one compression policy and one set of error messages.

Header (attributes of the root group): ``format = "navlab"``, ``format_version`` (int),
``kind`` (``"dataset"`` or ``"result"``) and ``navlab_version`` of the writer.

Writes are atomic: the file is written to a hidden temporary file in the destination folder,
flushed and fsync'ed, then moved onto the final name with :func:`os.replace`. Files are
deterministic: no HDF5 object timestamps, creation order tracked, so identical content gives
byte-identical files.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import h5py
import numpy as np

import navlab
from navlab.data.errors import DatasetError, FormatError, FormatVersionError
from navlab.outputs import atomic_path

__all__ = [
    "FILE_KINDS",
    "FORMAT_NAME",
    "FORMAT_VERSION",
    "Leaf",
    "Node",
    "atomic_h5",
    "open_groups",
    "read_groups",
    "write_groups",
]

FORMAT_NAME = "navlab"
#: Incremented on any incompatible change of the on-disk layout (docs/dataset_format.md).
FORMAT_VERSION = 2
#: versions this navlab reads (older ones through navlab.data.migrate, for datasets and results)
READABLE_VERSIONS = (1, 2)
FILE_KINDS = ("dataset", "result")
_HEADER_KEYS = ("format", "format_version", "kind", "navlab_version")

#: Arrays smaller than this are stored contiguous and uncompressed.
SMALL_BYTES = 64 * 1024
#: Target size of one chunk (rows along the time axis).
CHUNK_BYTES = 1024 * 1024
COMPRESSIONS = ("gzip", "lzf", None)


@dataclass(eq=False)
class Leaf:
    """An HDF5 dataset: ``data`` (ndarray, or ``h5py.Dataset`` when opened lazily) and attrs."""

    data: Any
    attrs: dict[str, Any] = field(default_factory=dict)


@dataclass(eq=False)
class Node:
    """An HDF5 group: ``children`` (sub-groups and arrays, in order) and attributes."""

    children: dict[str, Node | Leaf] = field(default_factory=dict)
    attrs: dict[str, Any] = field(default_factory=dict)

    def __getitem__(self, key: str) -> Node | Leaf:
        return self.children[key]

    def __contains__(self, key: str) -> bool:
        return key in self.children


def as_node(tree: Node | Mapping[str, Any]) -> Node:
    """Accept the shorthand ``{"name": ndarray | dict | Leaf | Node}`` for a tree without attrs."""
    if isinstance(tree, Node):
        return tree
    if not isinstance(tree, Mapping):
        raise TypeError(f"expected a Node or a dict, got {type(tree).__name__}")
    children: dict[str, Node | Leaf] = {}
    for k, v in tree.items():
        if isinstance(v, Node | Mapping):
            children[k] = as_node(v)
        elif isinstance(v, Leaf):
            children[k] = v
        else:
            children[k] = Leaf(np.asarray(v))
    return Node(children)


# --------------------------------------------------------------------------- attributes


def encode_attr(value: Any, where: str) -> Any:
    """Value as stored in an HDF5 attribute; ``DatasetError`` naming ``where`` if unstorable."""
    if value is None:
        return h5py.Empty("f8")  # an attribute with an empty dataspace stands for None
    if isinstance(value, str):
        return value
    if isinstance(value, bool | np.bool_):
        return np.bool_(value)
    if isinstance(value, int | np.integer):
        if not -(2**63) <= int(value) < 2**63:
            raise DatasetError(f"integer {value} does not fit in int64; store it as a string",
                               field=where)
        return np.int64(value) if isinstance(value, int) else value
    if isinstance(value, float | np.floating):
        return np.float64(value) if isinstance(value, float) else value
    if isinstance(value, list | tuple):
        if value and all(isinstance(v, str) for v in value):
            return np.array(list(value), dtype=h5py.string_dtype())
        try:
            value = np.asarray(value)
        except ValueError:
            raise DatasetError("ragged lists are not storable", field=where) from None
    if isinstance(value, np.ndarray):
        if value.dtype.kind in "US" or value.dtype == object:
            if not all(isinstance(v, str | bytes) for v in value.ravel()):
                raise DatasetError("object arrays are not storable", field=where)
            return np.array([str(v) for v in value.ravel()], dtype=h5py.string_dtype()).reshape(
                value.shape
            )
        if value.dtype.kind not in "biuf":
            raise DatasetError(f"arrays of dtype {value.dtype} are not storable", field=where)
        if value.nbytes > SMALL_BYTES:
            raise DatasetError(
                f"array of {value.nbytes} bytes is too large for an attribute; "
                "store it as an array",
                field=where,
            )
        return value
    raise DatasetError(
        f"value of type {type(value).__name__} is not storable (use None, str, int, float, "
        "bool, lists of those, or numpy arrays)",
        field=where,
    )


def decode_attr(value: Any) -> Any:
    """Inverse of :func:`encode_attr`: ``bool``/``int``/``float`` for bool/int64/float64, other
    numpy scalars unchanged, ``str``, ``list[str]`` or an ndarray."""
    if isinstance(value, h5py.Empty):
        return None
    if isinstance(value, bytes):
        return value.decode("utf-8")
    if isinstance(value, np.ndarray):
        if value.dtype == object or value.dtype.kind in "SU":
            out = [v.decode("utf-8") if isinstance(v, bytes) else str(v) for v in value.ravel()]
            return out if value.ndim <= 1 else np.array(out, dtype=object).reshape(value.shape)
        return value
    if isinstance(value, np.bool_):
        return bool(value)
    if isinstance(value, np.int64):
        return int(value)
    if isinstance(value, np.float64):
        return float(value)
    return value  # other numpy scalars (float32, int16, ...) keep their type


def _check_name(name: str, where: str) -> None:
    if not isinstance(name, str) or not name or "/" in name or name in (".", ".."):
        raise DatasetError(f"invalid name {name!r} (non-empty, no '/')", field=where or None)


# --------------------------------------------------------------------------- writing


def _dataset_kwargs(arr: np.ndarray, compression: str | None, level: int) -> dict[str, Any]:
    if arr.ndim == 0 or arr.size == 0 or arr.nbytes < SMALL_BYTES:
        return {}
    row_bytes = max(1, arr.nbytes // arr.shape[0])
    rows = int(min(arr.shape[0], max(1, CHUNK_BYTES // row_bytes)))
    kw: dict[str, Any] = {"chunks": (rows, *arr.shape[1:]), "fletcher32": True}
    if compression == "gzip":
        kw.update(compression="gzip", compression_opts=level, shuffle=True)
    elif compression == "lzf":
        kw.update(compression="lzf", shuffle=True)
    return kw


def _write_attrs(obj: h5py.HLObject, attrs: Mapping[str, Any], where: str) -> None:
    for k, v in attrs.items():
        _check_name(k, where)
        enc = encode_attr(v, f"{where}@{k}")
        if isinstance(enc, np.ndarray) and enc.dtype == object:
            obj.attrs.create(k, enc, dtype=h5py.string_dtype())
        else:
            obj.attrs[k] = enc


def _write_node(
    g: h5py.Group, node: Node, where: str, compression: str | None, level: int
) -> None:
    _write_attrs(g, node.attrs, where or "/")
    for name, child in node.children.items():
        _check_name(name, where)
        path = f"{where}/{name}"
        if isinstance(child, Mapping):
            child = as_node(child)
        elif isinstance(child, np.ndarray):
            child = Leaf(child)
        if isinstance(child, Node):
            sub = g.create_group(name, track_order=True)
            _write_node(sub, child, path, compression, level)
        elif isinstance(child, Leaf):
            arr = np.asarray(child.data)
            if arr.dtype == object or arr.dtype.kind in "US":
                raise DatasetError("string/object arrays cannot be stored as data", field=path)
            d = g.create_dataset(
                name, data=arr, track_times=False, **_dataset_kwargs(arr, compression, level)
            )
            _write_attrs(d, child.attrs, path)
        else:
            raise DatasetError(f"expected Node or Leaf, got {type(child).__name__}", field=path)


@contextlib.contextmanager
def atomic_h5(path: str | Path, *, kind: str = "dataset") -> Iterator[h5py.File]:
    """Open a new navlab HDF5 file for writing; it appears under ``path`` only on success.

    Writes the header, yields the open ``h5py.File`` (for incremental writers that append to
    resizable datasets), then flushes it and moves it onto ``path`` with
    :func:`navlab.outputs.atomic_path` (fsync, ``os.replace``, permissions from the umask). On
    any exception the temporary file is removed and an existing ``path`` is left untouched; a
    hard crash (power loss, ``kill -9``) leaves the old file and a hidden temporary file that
    the next write into the folder removes.
    """
    if kind not in FILE_KINDS:
        raise ValueError(f"file kind must be one of {FILE_KINDS}, got {kind!r}")
    path = Path(path)
    folder = path.parent if str(path.parent) else Path(".")
    if not folder.is_dir():
        raise FormatError(f"folder '{folder}' does not exist", file=path)
    with atomic_path(path) as tmp, h5py.File(tmp, "w", track_order=True) as f:
        f.attrs["format"] = FORMAT_NAME
        f.attrs["format_version"] = np.int64(FORMAT_VERSION)
        f.attrs["kind"] = kind
        f.attrs["navlab_version"] = navlab.__version__
        yield f
        f.flush()


def write_groups(
    path: str | Path,
    root: Node | Mapping[str, Any],
    *,
    kind: str = "dataset",
    compression: str | None = "gzip",
    compression_level: int = 4,
) -> Path:
    """Write a tree of groups/arrays with attributes to ``path`` atomically; returns the path.

    ``root`` is a :class:`Node` (or the dict shorthand of :func:`as_node`); its attributes go on
    the root group next to the header. Arrays ≥ 64 KiB are chunked along the first (time) axis
    (≈ 1 MiB chunks), checksummed (fletcher32) and compressed (``"gzip"``, ``"lzf"`` or
    ``None``); all compression is lossless, so the round trip is bit-identical.
    """
    if compression not in COMPRESSIONS:
        raise ValueError(f"compression must be one of {COMPRESSIONS}, got {compression!r}")
    root = as_node(root)
    clash = sorted(set(root.attrs) & set(_HEADER_KEYS))
    if clash:
        raise DatasetError(f"root attributes {clash} are reserved for the header", file=path)
    with atomic_h5(path, kind=kind) as f:
        try:
            _write_node(f, root, "", compression, compression_level)
        except DatasetError as e:
            raise e.with_context(file=path) from None
    return Path(path)


# --------------------------------------------------------------------------- reading


def _open(path: Path) -> h5py.File:
    if not path.exists():
        raise FormatError("no such file", file=path)
    if path.is_dir():
        raise FormatError("is a folder, not a navlab HDF5 file", file=path)
    try:
        return h5py.File(path, "r")
    except OSError as e:
        msg = str(e)
        if "Permission denied" in msg or "errno = 13" in msg:
            raise FormatError("permission denied: cannot read the file", file=path) from None
        if "unable to lock file" in msg.lower():
            raise FormatError(
                f"the file is locked by another process (still being written?): {msg}",
                file=path,
            ) from None
        if "signature" in msg:
            raise FormatError(
                "not an HDF5 file (navlab datasets are HDF5; convert foreign logs with an "
                "importer first)",
                file=path,
            ) from None
        raise FormatError(
            f"cannot open: the HDF5 file is corrupt or truncated ({msg}); re-create or "
            "re-copy it",
            file=path,
        ) from None


def check_header(f: h5py.File, path: str | Path, kind: str | None = None) -> dict[str, Any]:
    """Validate the navlab header of an open file; returns it as a dict."""
    a = f.attrs
    try:
        fmt = decode_attr(a.get("format"))
    except OSError as e:  # pragma: no cover - corrupt attribute heap
        raise FormatError(f"cannot read the header ({e}); the file is corrupt", file=path) from None
    if fmt != FORMAT_NAME:
        raise FormatError(
            "an HDF5 file but not a navlab file (no root attribute format='navlab'); "
            "import its contents with navlab.data (Stream/Dataset) and write_dataset",
            file=path,
        )
    header = {k: decode_attr(a[k]) for k in _HEADER_KEYS if k in a}
    version = header.get("format_version")
    writer = header.get("navlab_version", "unknown")
    if version not in READABLE_VERSIONS:
        if isinstance(version, int) and version > FORMAT_VERSION:
            todo = "upgrade navlab (pip install -U navlab) to read it"
        else:
            todo = (
                f"re-create it with this navlab, or read it with navlab {writer} and write it "
                "again"
            )
        raise FormatVersionError(
            f"navlab format version {version} (written by navlab {writer}), but navlab "
            f"{navlab.__version__} reads format versions "
            f"{', '.join(map(str, READABLE_VERSIONS))}: {todo}",
            file=path,
        )
    file_kind = header.get("kind")
    if file_kind not in FILE_KINDS:
        raise FormatError(f"unknown file kind {file_kind!r}; expected one of {FILE_KINDS}",
                          file=path)
    if kind is not None and file_kind != kind:
        raise FormatError(f"is a navlab {file_kind} file, expected a {kind} file", file=path)
    return header


def _read_node(g: h5py.Group, lazy: bool, path: Path) -> Node:
    try:
        attrs = {k: decode_attr(v) for k, v in g.attrs.items() if g.name != "/" or
                 k not in _HEADER_KEYS}
        children: dict[str, Node | Leaf] = {}
        for name, obj in g.items():
            if isinstance(obj, h5py.Group):
                children[name] = _read_node(obj, lazy, path)
            else:
                data = obj if lazy else obj[()]
                children[name] = Leaf(data, {k: decode_attr(v) for k, v in obj.attrs.items()})
    except (OSError, KeyError, RuntimeError) as e:
        raise FormatError(
            f"cannot read '{g.name}': the file is corrupt ({e}); re-create or re-copy it",
            file=path,
        ) from None
    return Node(children, attrs)


@contextlib.contextmanager
def open_groups(
    path: str | Path, *, kind: str | None = None
) -> Iterator[tuple[Node, dict[str, Any]]]:
    """Open a navlab file lazily: yields ``(tree, header)`` with ``h5py.Dataset`` leaves.

    The leaves read from disk only when indexed (``leaf.data[i0:i1]``) and only while the
    context is open. Raises :class:`FormatError` naming the file for missing, non-HDF5,
    non-navlab, corrupt or wrong-version files.
    """
    path = Path(path)
    f = _open(path)
    try:
        header = check_header(f, path, kind)
        yield _read_node(f, True, path), header
    finally:
        f.close()


def read_groups(path: str | Path, *, kind: str | None = None) -> tuple[Node, dict[str, Any]]:
    """Read a whole navlab file into memory: ``(tree, header)`` with ndarray leaves."""
    path = Path(path)
    f = _open(path)
    try:
        header = check_header(f, path, kind)
        return _read_node(f, False, path), header
    finally:
        f.close()


def read_leaf(leaf: Leaf, rows: slice | None = None, *, file: str | Path | None = None) -> Any:
    """Rows of a (possibly lazy) leaf as an ndarray; corrupt data raise :class:`FormatError`."""
    data = leaf.data
    if isinstance(data, h5py.Dataset):
        try:
            return data[()] if rows is None or data.ndim == 0 else data[rows]
        except OSError as e:
            raise FormatError(
                f"cannot read '{data.name}': the file is corrupt ({e}); re-create or re-copy it",
                file=file,
            ) from None
    return data if rows is None else data[rows]
