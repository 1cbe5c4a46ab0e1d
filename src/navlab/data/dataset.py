"""The dataset: named streams, optional truth, metadata and provenance (and result series)."""

from __future__ import annotations

import datetime as _dt
from collections.abc import Iterable, Mapping
from dataclasses import InitVar, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from navlab.data.checks import check_name, check_params
from navlab.data.container import FILE_KINDS, Node
from navlab.data.errors import DatasetError
from navlab.data.series import Series, Truth
from navlab.data.stream import Stream

__all__ = ["RESERVED_GROUPS", "Dataset", "Provenance", "utc_now"]

#: Root group names used by the layout; result series may not use them.
RESERVED_GROUPS = frozenset({"meta", "provenance", "streams", "truth"})


def utc_now() -> str:
    """Current UTC time as ISO 8601 text with a ``Z``, to the second."""
    return _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%dT%H:%M:%SZ")


@dataclass
class Provenance:
    """Where a dataset came from. ``created_utc`` (ISO 8601, e.g. ``2026-01-01T00:00:00Z``) is
    filled with the write time when ``None``; pass a fixed value for byte-identical files."""

    config_text: str = ""
    seed: int | None = None
    created_utc: str | None = None
    source_files: list[str] = field(default_factory=list)
    command: str = ""

    def check(self) -> Provenance:
        if not isinstance(self.config_text, str) or not isinstance(self.command, str):
            raise DatasetError("config_text and command must be text", field="provenance")
        if self.seed is not None and (isinstance(self.seed, bool) or
                                      not isinstance(self.seed, int | np.integer)):
            raise DatasetError(f"seed must be an integer or None, got {self.seed!r}",
                               field="provenance.seed")
        if self.created_utc is not None:
            try:
                _dt.datetime.fromisoformat(self.created_utc)
            except (TypeError, ValueError):
                raise DatasetError(f"created_utc {self.created_utc!r} is not ISO 8601 text",
                                   field="provenance.created_utc") from None
        if isinstance(self.source_files, str | Path) or not all(
            isinstance(s, str | Path) for s in self.source_files
        ):
            raise DatasetError("source_files must be a list of paths",
                               field="provenance.source_files")
        self.source_files = [str(s) for s in self.source_files]
        return self


SeriesTree = Series | Node | dict[str, "SeriesTree"]


@dataclass(eq=False)
class Dataset:
    """A navlab dataset (``kind="dataset"``) or estimator result (``kind="result"``).

    streams: ``{name: Stream}`` (a list of streams is accepted and keyed by name).
    truth: optional :class:`Truth`.
    meta: free-form attributes (text, numbers, arrays, nested dicts).
    provenance: :class:`Provenance`.
    series: named result groups, each a :class:`Series` or a dict of them (e.g.
        ``{"filter": Series, "smoother": Series, "innovations": {"dvl": Series}}``); a raw
        :class:`~navlab.data.container.Node` is stored as is (not time-sliced).
    header: the file header when read (format, format_version, navlab_version); not written.

    Files: :func:`navlab.data.write_dataset`, :func:`navlab.data.read_dataset`; the printed
    summary: :func:`navlab.data.summary` (this module knows no file: the file layer builds on
    it).
    """

    streams: dict[str, Stream] = field(default_factory=dict)
    truth: Truth | None = None
    meta: dict[str, Any] = field(default_factory=dict)
    provenance: Provenance = field(default_factory=Provenance)
    kind: str = "dataset"
    series: dict[str, SeriesTree] = field(default_factory=dict)
    header: dict[str, Any] = field(default_factory=dict)
    validate: InitVar[bool] = True

    def __post_init__(self, validate: bool) -> None:
        if isinstance(self.streams, Iterable) and not isinstance(self.streams, Mapping):
            streams: dict[str, Stream] = {}
            for s in self.streams:
                if s.name in streams:
                    raise DatasetError("two streams have this name", stream=s.name)
                streams[s.name] = s
            self.streams = streams
        if validate:
            self.check()

    def check(self) -> Dataset:
        """Validate the structure (streams validate themselves on construction)."""
        if self.kind not in FILE_KINDS:
            raise DatasetError(f"kind must be one of {FILE_KINDS}, got {self.kind!r}")
        for key, s in self.streams.items():
            check_name(key, "stream")
            if not isinstance(s, Stream):
                raise DatasetError(f"is a {type(s).__name__}, not a Stream", stream=key)
            if s.name != key:
                raise DatasetError(f"stored under key {key!r} but named {s.name!r}", stream=key)
        if self.truth is not None:
            if not isinstance(self.truth, Truth):
                raise DatasetError(f"truth must be a Truth, got {type(self.truth).__name__}")
            for k in self.truth.sensor_errors:
                if k not in self.streams:
                    raise DatasetError("truth.sensor_errors names a stream that does not exist",
                                       stream=k)
        self.meta = check_params(self.meta, "meta")
        if not isinstance(self.provenance, Provenance):
            raise DatasetError("provenance must be a Provenance")
        self.provenance.check()
        for k in self.series:
            check_name(k, "series")
            if k in RESERVED_GROUPS:
                raise DatasetError(f"series name {k!r} is reserved ({sorted(RESERVED_GROUPS)})")
        _check_tree(self.series, "series")
        return self

    # ------------------------------------------------------------------ operations
    def slice(self, t0: float | None = None, t1: float | None = None) -> Dataset:
        """All streams, truth (and its sensor errors) and series restricted to ``t0 <= t < t1``."""
        return Dataset(
            streams={k: s.slice(t0, t1) for k, s in self.streams.items()},
            truth=None if self.truth is None else self.truth.slice(t0, t1),
            meta=self.meta,
            provenance=self.provenance,
            kind=self.kind,
            series=_slice_tree(self.series, t0, t1),
            header=dict(self.header),
            validate=False,
        )

    def time_span(self) -> tuple[float, float] | None:
        """Earliest and latest time over streams, truth and series (``None`` if all empty)."""
        lo, hi = np.inf, -np.inf
        for t in _all_times(self):
            n = int(np.shape(t)[0])
            if n:
                lo, hi = min(lo, float(t[0])), max(hi, float(t[n - 1]))
        return None if lo > hi else (lo, hi)



def _check_tree(tree: Any, where: str) -> None:
    if isinstance(tree, Series | Node):
        return
    if not isinstance(tree, dict):
        raise DatasetError(f"{where} must be a Series or a dict of them, got "
                           f"{type(tree).__name__}")
    for k, v in tree.items():
        check_name(k, "series")
        _check_tree(v, f"{where}/{k}")


def _slice_tree(tree: Any, t0: float | None, t1: float | None) -> Any:
    if isinstance(tree, Series):
        return tree.slice(t0, t1)
    if isinstance(tree, Node):
        return tree
    return {k: _slice_tree(v, t0, t1) for k, v in tree.items()}


def _series_leaves(tree: Any) -> Iterable[Series]:
    if isinstance(tree, Series):
        yield tree
    elif isinstance(tree, dict):
        for v in tree.values():
            yield from _series_leaves(v)


def _all_times(ds: Dataset) -> Iterable[Any]:
    for s in ds.streams.values():
        yield s.t
    if ds.truth is not None:
        yield ds.truth.t
    for s in _series_leaves(ds.series):
        yield s.t
