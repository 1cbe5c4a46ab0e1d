"""GPS time: calendar date/time (GPST) ↔ GPS week and seconds of week."""

from __future__ import annotations

import datetime as _dt
from functools import lru_cache

__all__ = ["GPS_EPOCH", "WEEK_SECONDS", "date2week_day", "datetime2week_sow", "leap_seconds"]

GPS_EPOCH = _dt.date(1980, 1, 6)
WEEK_SECONDS = 604800.0

#: (first UTC day, GPST − UTC [s]) for the leap seconds since 2006 (IERS Bulletin C)
_LEAPS = ((_dt.date(2006, 1, 1), 14), (_dt.date(2009, 1, 1), 15), (_dt.date(2012, 7, 1), 16),
          (_dt.date(2015, 7, 1), 17), (_dt.date(2017, 1, 1), 18))


@lru_cache(maxsize=4096)
def date2week_day(year: int, month: int, day: int) -> tuple[int, int]:
    """(GPS week, day of week 0 = Sunday) of a calendar date."""
    days = (_dt.date(year, month, day) - GPS_EPOCH).days
    if days < 0:
        raise ValueError(f"{year:04d}-{month:02d}-{day:02d} is before the GPS epoch 1980-01-06")
    return days // 7, days % 7


def datetime2week_sow(year: int, month: int, day: int, hour: int, minute: int,
                      second: float) -> tuple[int, float]:
    """GPS week and seconds of week of a GPST calendar time."""
    week, dow = date2week_day(year, month, day)
    return week, dow * 86400.0 + hour * 3600.0 + minute * 60.0 + second


def leap_seconds(date: _dt.date) -> int:
    """GPST − UTC [s] on a UTC date from 2006-01-01 on (table up to the 2017 leap second;
    no leap second has been announced since)."""
    if date < _LEAPS[0][0]:
        raise ValueError(f"leap seconds before 2006 are not tabulated (date {date}); "
                         "give leap_seconds explicitly")
    out = _LEAPS[0][1]
    for d, s in _LEAPS:
        if date >= d:
            out = s
    return out
