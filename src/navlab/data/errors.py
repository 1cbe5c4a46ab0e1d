"""Errors of the dataset container: every message names file, stream, field and row when known."""

from __future__ import annotations

from pathlib import Path

from navlab.errors import InputError

__all__ = ["DatasetError", "FormatError", "FormatVersionError"]


class DatasetError(InputError):
    """Invalid dataset content; the message names the file, stream, field and row that failed.

    The parts are also available as attributes (``None`` when not applicable) so callers can
    react programmatically: ``file``, ``stream``, ``field``, ``row`` and the bare ``reason``.
    """

    def __init__(
        self,
        reason: str,
        *,
        file: str | Path | None = None,
        stream: str | None = None,
        field: str | None = None,
        row: int | None = None,
    ) -> None:
        self.reason = reason
        self.file = None if file is None else str(file)
        self.stream = stream
        self.field = field
        self.row = None if row is None else int(row)
        super().__init__(self._message())

    def _location(self) -> list[str]:
        """The parts of the message that say where: file, stream, field, row."""
        parts = [("file '{}'", self.file), ("stream '{}'", self.stream),
                 ("field '{}'", self.field), ("row {}", self.row)]
        return [fmt.format(v) for fmt, v in parts if v is not None]

    def _message(self) -> str:
        where = self._location()
        return (", ".join(where) + ": " if where else "") + self.reason

    def with_context(
        self, *, file: str | Path | None = None, stream: str | None = None
    ) -> DatasetError:
        """Copy of this error with missing ``file``/``stream`` context filled in."""
        return type(self)(
            self.reason,
            file=self.file if self.file is not None else file,
            stream=self.stream if self.stream is not None else stream,
            field=self.field,
            row=self.row,
        )


class FormatError(DatasetError):
    """The file is missing, not HDF5, not a navlab file, corrupt, or of the wrong kind."""


class FormatVersionError(FormatError):
    """The file's navlab format version is not the one this navlab reads."""
