"""What an importer returns: the streams, the time-check report and the source."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from navlab.data import Stream

if TYPE_CHECKING:
    from navlab.preproc.timecheck import TimeReport

__all__ = ["ImportResult"]


@dataclass
class ImportResult:
    """Streams read from one file (``result["imu"]`` gives a stream by name).

    ``time`` is the time check/repair report of the file's rows; ``lines`` the 1-based source
    line of each kept row (before any rate → increment conversion); ``repairs`` what was
    repaired to read the file (encoding, skipped garbage, …; also in each stream's
    ``params['import_repairs']``).
    """

    path: Path
    streams: dict[str, Stream]
    time: TimeReport
    lines: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    repairs: list[str] = field(default_factory=list)

    def __getitem__(self, name: str) -> Stream:
        try:
            return self.streams[name]
        except KeyError:
            raise KeyError(f"{self.path}: no stream {name!r}; streams: "
                           f"{', '.join(self.streams)}") from None

    def __iter__(self) -> Iterator[str]:
        return iter(self.streams)

    def __len__(self) -> int:
        return len(self.streams)
