"""Importers for real logs → :class:`navlab.data.Stream` objects in SI (docs/importers.md).

- :func:`read_text` — generic delimited text with a :class:`TextFormat` column map (IMU rates or
  increments, GNSS position/velocity, DVL, depth, heading); built-in formats in
  :data:`FORMATS` (``kf_gins_imu``, ``kf_gins_gnss``, ``drive_0708_imu``);
- :func:`read_pos` — RTKLIB ``.pos`` solutions with full covariance;
- :func:`read_kf_gins_imu`, :func:`read_kf_gins_gnss` — shorthands for the KF-GINS formats;
- :func:`read_timetag`, :func:`read_counter_imu` — RTKLIB ``.tag`` files and the drive_0708 raw
  counter IMU log;
- :func:`read_nmea` — NMEA GGA/RMC/HDT (needs ``pynmea2``).

Every parse error is a :class:`ParseError` naming the file, line and column.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from navlab.io.columns import FieldMap, TextFormat, TimeMap, load_format, source_fields
from navlab.io.errors import ParseError
from navlab.io.formats import FORMATS, get_format
from navlab.io.nmea import read_nmea
from navlab.io.result import ImportResult
from navlab.io.rtklib import read_pos
from navlab.io.text import ImportSource, read_text
from navlab.io.timetag import TimeTag, read_counter_imu, read_timetag

__all__ = [
    "FORMATS",
    "FieldMap",
    "ImportResult",
    "ImportSource",
    "ParseError",
    "TextFormat",
    "TimeMap",
    "TimeTag",
    "get_format",
    "load_format",
    "read_counter_imu",
    "read_kf_gins_gnss",
    "read_kf_gins_imu",
    "read_nmea",
    "read_pos",
    "read_text",
    "read_timetag",
    "source_fields",
]


def read_kf_gins_imu(path: str | Path, **kw: Any) -> ImportResult:
    """KF-GINS IMU text ``t dθx dθy dθz dvx dvy dvz`` (s, rad, m/s) → stream ``imu``."""
    return read_text(path, "kf_gins_imu", **kw)


def read_kf_gins_gnss(path: str | Path, **kw: Any) -> ImportResult:
    """KF-GINS GNSS text ``t lat lon h σN σE σD`` (s, deg, deg, m, m) → stream ``gnss``."""
    return read_text(path, "kf_gins_gnss", **kw)
