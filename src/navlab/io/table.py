"""Read a delimited numeric text table, keeping each row's line number for error messages.

Fast path: :func:`numpy.loadtxt` on the data lines. When that fails, a line-by-line scan finds
the first bad line and column and raises :class:`~navlab.io.errors.ParseError` naming them.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from navlab.io.errors import ParseError
from navlab.io.source import read_source_text

__all__ = ["Table", "read_table", "split_lines"]


@dataclass
class Table:
    """A numeric table: ``values`` (N, C) float64, ``lines`` (N,) 1-based line numbers,
    ``header`` (the header/comment lines before the data), ``names`` (column names or None)."""

    path: Path
    values: np.ndarray
    lines: np.ndarray
    header: list[str]
    names: list[str] | None = None
    repairs: list[str] = field(default_factory=list)

    @property
    def ncols(self) -> int:
        return int(self.values.shape[1])


def split_lines(text: str | list[str], comment: str | None, header_rows: int
                ) -> tuple[list[str], list[int], list[str]]:
    """Data lines, their 1-based line numbers, and the header lines (skipped rows + comments).

    The first ``header_rows`` lines are header; after them, blank lines and lines starting with
    ``comment`` are skipped (comment lines before the first data line are kept as header).
    """
    raw = text.split("\n") if isinstance(text, str) else text
    header = raw[:header_rows]
    data: list[str] = []
    nums: list[int] = []
    for i in range(header_rows, len(raw)):
        s = raw[i].strip()
        if not s:
            continue
        if comment and s.startswith(comment):
            if not data:
                header.append(raw[i])
            continue
        if comment and comment in s:
            s = s.split(comment, 1)[0].strip()
        data.append(s)
        nums.append(i + 1)
    return data, nums, header


def _tokens(s: str, delimiter: str | None) -> list[str]:
    return [x.strip() for x in s.split(delimiter)] if delimiter else s.split()


def _diagnose(path: Path, data: list[str], nums: list[int], delimiter: str | None,
              names: list[str] | None, col_offset: int = 0) -> None:
    """Raise a ParseError at the first line with a wrong column count or a non-number."""
    ncols = len(_tokens(data[0], delimiter))
    for s, ln in zip(data, nums, strict=True):
        tok = _tokens(s, delimiter)
        if len(tok) != ncols:
            raise ParseError(f"has {len(tok)} columns, expected {ncols} (as on line {nums[0]})",
                             file=path, line=ln)
        for j, x in enumerate(tok):
            try:
                float(x)
            except ValueError:
                col = f"{j + 1 + col_offset}" + (f" ({names[j]})" if names and j < len(names)
                                                 else "")
                what = "empty field" if not x else f"{x!r} is not a number"
                raise ParseError(what, file=path, line=ln, column=col) from None
    raise ParseError("cannot parse the table (no single bad line found)", file=path)


def read_table(path: str | Path, *, delimiter: str | None = ",", comment: str | None = "#",
               header_rows: int = 0, names_row: int | None = None,
               text: str | None = None) -> Table:
    """Read the numeric table in ``path`` (``delimiter=None``: any whitespace; compressed and
    odd encodings as :mod:`navlab.io.source`).

    ``names_row`` (0-based, within the header lines) gives column names, split with the same
    delimiter (a leading comment character is removed). Raises :class:`ParseError` naming the
    file and line for a missing file, no data, a wrong column count or a non-numeric value.
    """
    path = Path(path)
    repairs: list[str] = []
    if text is None:
        src = read_source_text(path)
        text, repairs = src.lines, src.repairs
    elif isinstance(text, str):
        text = text.replace("\r\n", "\n").replace("\r", "\n").split("\n")
    data, nums, header = split_lines(text, comment, header_rows)
    names = None
    if names_row is not None:
        if names_row >= len(header):
            raise ParseError(f"names_row {names_row} but only {len(header)} header line(s)",
                             file=path, line=len(header) + 1)
        h = header[names_row].strip()
        if comment and h.startswith(comment):
            h = h[len(comment):]
        names = _tokens(h, delimiter)
    if not data:
        raise ParseError("no data lines", file=path, line=len(text) + 1)
    try:
        values = np.loadtxt(data, delimiter=delimiter, dtype=np.float64, ndmin=2,
                            comments=None)
    except ValueError:
        _diagnose(path, data, nums, delimiter, names)
    ncols = values.shape[1]
    if names is not None and len(names) != ncols:
        raise ParseError(f"header names {len(names)} columns but the data have {ncols}",
                         file=path, line=names_row + 1)
    return Table(path, values, np.asarray(nums, dtype=np.int64), header, names, repairs)
