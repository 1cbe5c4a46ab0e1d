"""Import errors: every message names the file, line (1-based, as an editor shows it) and column."""

from __future__ import annotations

from pathlib import Path

from navlab.data.errors import DatasetError

__all__ = ["ParseError", "at_line"]


class ParseError(DatasetError):
    """A foreign log file could not be read; names ``file``, ``line`` and ``column``.

    ``line`` is the 1-based line number in the file; ``column`` is a 1-based column number, a
    column name, or a navlab field (e.g. ``"3 (gyr_x → omega_IS_S[0])"``).
    """

    def __init__(
        self,
        reason: str,
        *,
        file: str | Path | None = None,
        line: int | None = None,
        column: str | int | None = None,
        stream: str | None = None,
        field: str | None = None,
        row: int | None = None,
    ) -> None:
        self.line = None if line is None else int(line)
        self.column = None if column is None else str(column)
        super().__init__(reason, file=file, stream=stream, field=field, row=row)

    def _location(self) -> list[str]:
        """Where, as an editor would find it: file, line, column, then stream and field."""
        parts = [("file '{}'", self.file), ("line {}", self.line), ("column {}", self.column),
                 ("stream '{}'", self.stream), ("field '{}'", self.field)]
        return [fmt.format(v) for fmt, v in parts if v is not None]

    def with_context(self, *, file: str | Path | None = None,
                     stream: str | None = None) -> ParseError:
        """Copy with missing ``file``/``stream`` filled in."""
        return type(self)(self.reason, file=self.file if self.file is not None else file,
                          line=self.line, column=self.column,
                          stream=self.stream if self.stream is not None else stream,
                          field=self.field, row=self.row)


def at_line(e: DatasetError, file: str | Path, lines: object) -> ParseError:
    """A stream-validation error (``row`` = sample index) as a ParseError naming the file and
    the sample's source line (``lines[row]``)."""
    line = None
    if e.row is not None:
        try:
            line = int(lines[e.row])  # type: ignore[index]
        except (IndexError, TypeError):
            line = None
    return ParseError(e.reason, file=e.file or file, line=line, stream=e.stream, field=e.field,
                      row=None if line is not None else e.row)
