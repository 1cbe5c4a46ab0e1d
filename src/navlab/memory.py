"""Size checks before allocating: the memory a simulation or an estimator run will need,
estimated from the scenario or configuration and the dataset's headers, against what the
machine can give.

The limit is 80 % of the available memory — Linux ``MemAvailable`` (``/proc/meminfo``: free
memory plus what the kernel can reclaim without swapping), or the cgroup's ``memory.max`` minus
``memory.current`` when that is lower (containers), else ``sysconf(SC_AVPHYS_PAGES)``; the other
fifth is left for the rest of the system and the estimate's error. ``NAVLAB_MEMORY_LIMIT``
(``"4 GB"``, ``"512MiB"``, a number of bytes, or ``off``) replaces it. The per-sample figures
below are peak resident memory measured on this code (docs/report_and_export.md, "Safety"), so
the estimates are right to about ±30 %: enough to refuse a run that needs ten times the machine
before it allocates anything, not a promise that a run just under the limit fits.
"""

from __future__ import annotations

import math
import os
import re
from pathlib import Path
from typing import Any

from navlab.errors import InputError

__all__ = ["MemoryBudgetError", "available_memory", "check_estimator_memory", "check_memory",
           "check_simulation_memory", "estimator_bytes", "format_bytes", "memory_limit",
           "simulation_bytes"]

#: peak bytes per simulated sample (IMU or aiding): 0.99 kB measured per IMU sample on a 1 h
#: 400 Hz car (trajectory truth at every IMU time, increments, the error model, the streams)
SIM_BYTES_PER_SAMPLE = 1100
#: estimator, per IMU sample: the dataset's IMU arrays and the estimator's working copies
EST_BYTES_PER_IMU_SAMPLE = 200
#: estimator, per output row and solution (filter; smoother): fixed part and per state
EST_ROW_BYTES, EST_ROW_BYTES_PER_STATE = 600, 32
#: the epoch store keeps at most this much in memory (``EpochStorage.MEMORY_LIMIT``), then spills
EPOCH_MEMORY_CAP = 256 * 2**20
LIMIT_FRACTION = 0.8
ENV = "NAVLAB_MEMORY_LIMIT"

_UNITS = {"": 1, "b": 1, "k": 1e3, "kb": 1e3, "m": 1e6, "mb": 1e6, "g": 1e9, "gb": 1e9,
          "t": 1e12, "tb": 1e12, "kib": 2**10, "mib": 2**20, "gib": 2**30, "tib": 2**40}


class MemoryBudgetError(InputError):
    """A run that would not fit in memory; the message gives the estimate and what to change."""


def format_bytes(n: float) -> str:
    """``1.2e9`` → ``"1.2 GB"`` (decimal units)."""
    for unit, f in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if abs(n) >= f:
            return f"{n / f:.3g} {unit}"
    return f"{n:.0f} B"


def _parse_bytes(text: str) -> int | None:
    s = text.strip().lower()
    if s in ("off", "none", "0", ""):
        return None
    m = re.fullmatch(r"([0-9.]+(?:e[+-]?[0-9]+)?)\s*([a-z]*)", s)
    if m is None or m[2] not in _UNITS:
        raise MemoryBudgetError(f"{ENV}={text!r}: expected a size such as '4 GB', '512 MiB', "
                                "a number of bytes, or 'off'")
    return int(float(m[1]) * _UNITS[m[2]])


def _read_int(path: str) -> int | None:
    try:
        return int(Path(path).read_text().split()[0])
    except (OSError, ValueError, IndexError):  # absent, "max", unreadable
        return None


def available_memory() -> int | None:
    """Memory this process can still get [bytes] (module docstring), ``None`` if unknown."""
    avail = None
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                avail = int(line.split()[1]) * 1024
                break
    except (OSError, ValueError):
        pass
    if avail is None:
        try:
            avail = os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
        except (ValueError, OSError, AttributeError):
            return None
    cg_max = _read_int("/sys/fs/cgroup/memory.max")
    cg_cur = _read_int("/sys/fs/cgroup/memory.current")
    if cg_max is not None and cg_cur is not None:
        avail = min(avail, max(0, cg_max - cg_cur))
    return avail


def memory_limit() -> tuple[int | None, str]:
    """The limit [bytes] (``None``: no check) and a phrase saying where it came from."""
    env = os.environ.get(ENV)
    if env is not None:
        return _parse_bytes(env), f"{ENV}={env}"
    avail = available_memory()
    if avail is None:
        return None, "unknown available memory"
    return int(LIMIT_FRACTION * avail), (f"{LIMIT_FRACTION:.0%} of the "
                                         f"{format_bytes(avail)} available")


def check_memory(need: float, what: str, advice: str) -> None:
    """Raise :class:`MemoryBudgetError` when ``need`` bytes exceed :func:`memory_limit`;
    ``what`` says what needs it (with the figures it was estimated from), ``advice`` what to
    change."""
    limit, source = memory_limit()
    if limit is None or need <= limit:
        return
    raise MemoryBudgetError(f"{what} needs about {format_bytes(need)} of memory, more than the "
                            f"limit of {format_bytes(limit)} ({source}). {advice} (or set "
                            f"{ENV} if you know better)")


# --------------------------------------------------------------------------- simulation


def _sensor_samples(times: Any, duration: float) -> float:
    if getattr(times, "times", None) is not None:
        return float(len(times.times))
    if getattr(times, "rates", None):
        return duration * max(r for _, r in times.rates)
    return duration * float(times.rate or 0.0)


def simulation_bytes(scenario: Any, duration: float) -> tuple[float, float, float]:
    """(bytes, IMU samples, aiding samples) a simulation of ``scenario`` lasting ``duration``
    [s] needs at its peak (upper bound for piecewise rates)."""
    n_imu = duration * float(scenario.imu.rate)
    n_aid = sum(_sensor_samples(s.times, duration) for s in scenario.sensors.values())
    return SIM_BYTES_PER_SAMPLE * (n_imu + n_aid), n_imu, n_aid


def check_simulation_memory(scenario: Any, duration: float) -> None:
    """Refuse a scenario whose simulation would not fit in memory (before it allocates)."""
    need, n_imu, n_aid = simulation_bytes(scenario, duration)
    check_memory(need, f"simulating {duration:.6g} s with a {float(scenario.imu.rate):.6g} Hz "
                 f"IMU ({n_imu:.3g} IMU + {n_aid:.3g} aiding samples, ≈ "
                 f"{SIM_BYTES_PER_SAMPLE / 1e3:.2g} kB each)",
                 "Shorten the trajectory, lower imu.rate or the sensors' rates, or split the "
                 "scenario into shorter runs")


# --------------------------------------------------------------------------- estimator


def n_states_estimate(config: Any) -> int:
    """States of an estimator configuration, estimated without building the models: 15 INS
    and IMU-bias states, 6 scale factors, 12 misalignments, 3 per enabled aiding stream."""
    imu = config.imu
    n_aid = sum(1 for s in config.streams.values() if s.enabled)
    return 15 + 6 * bool(imu.scale_factors) + 12 * bool(imu.misalignment) + 3 * n_aid


def estimator_bytes(n_imu: float, n_rows: float, n_aiding: float, n_states: int,
                    smoother: bool) -> float:
    """Peak bytes of an estimator run: the IMU data, the output rows of the filter (and the
    smoother) and the in-memory part of the epoch store (one epoch per aiding sample at most)."""
    row = EST_ROW_BYTES + EST_ROW_BYTES_PER_STATE * n_states
    epoch = 8 * (2 * n_states**2 + 4 * n_states)
    return (EST_BYTES_PER_IMU_SAMPLE * n_imu + (1 + bool(smoother)) * row * n_rows
            + min(epoch * n_aiding, EPOCH_MEMORY_CAP))


def check_estimator_memory(config: Any, dataset: Any) -> None:
    """Refuse an estimator run whose output rows would not fit in memory. ``dataset``: a
    :class:`~navlab.data.Dataset` or a file (only its headers and two IMU times are read;
    ``None`` or a missing file: nothing to check, the estimator reports it)."""
    if dataset is None:
        return
    if isinstance(dataset, str | os.PathLike):
        if not Path(dataset).is_file():
            return
        from navlab.data import open_dataset

        with open_dataset(dataset) as ds:
            return check_estimator_memory(config, ds)
    streams = dataset.streams
    imu = streams.get(config.imu.stream)
    if imu is None:
        return  # the estimator names the missing stream itself
    t = imu.t
    n_imu = int(t.shape[0])
    span = float(t[n_imu - 1] - t[0]) if n_imu > 1 else 0.0
    rate = (n_imu - 1) / span if span > 0 else 0.0
    n_rows = float(n_imu)
    out_rate = config.filter.output_rate
    if out_rate is not None and rate > 0:
        n_rows = n_imu / max(1, round(rate / out_rate))
    n_aid = sum(int(streams[k].t.shape[0]) for k, s in config.streams.items()
                if s.enabled and k in streams)
    n = n_states_estimate(config)
    need = estimator_bytes(n_imu, n_rows, n_aid, n, config.filter.smoother)
    rate_txt = "every IMU sample" if out_rate is None else f"{out_rate:g} Hz"
    check_memory(need, f"the estimator run ({n_imu} IMU samples over {span:.6g} s, "
                 f"{math.ceil(n_rows)} output rows at {rate_txt}, ≈ {n} states"
                 f"{', filter and smoother' if config.filter.smoother else ''})",
                 "Set filter.output_rate lower (e.g. 1 Hz), turn filter.smoother off, or "
                 "process the data in shorter pieces")
