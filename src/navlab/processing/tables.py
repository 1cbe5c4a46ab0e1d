"""A result's solution as a table: :meth:`Result.to_dataframe <navlab.processing.result.Result.
to_dataframe>` (pandas) and :meth:`Result.to_xarray <navlab.processing.result.Result.to_xarray>`
(xarray), for notebooks and users' own analysis.

pandas and xarray are optional (``pip install "navlab[tables]"``) and imported only inside the
functions that need them, never when navlab is imported.

Time: a result's ``t`` is on its dataset's clock. Imported GNSS logs stamp GPS time as seconds
of the week, the week in the streams' ``params['gps_week']`` (:func:`gps_week`, continuous over
a rollover: ``t`` may pass 604 800 s); with a week the tables are indexed by GPS time
(``numpy.datetime64[ns]``, GPST, which runs ahead of UTC by the leap seconds:
:func:`navlab.io.gpstime.leap_seconds`), otherwise (a simulation) by seconds.

Columns (:func:`solution_columns`): the 19 of the CSV export, same names and units
(:data:`navlab.export.csv.CSV_HEADER`: degrees for latitude, longitude and the Euler
angles and their σ, metres, m/s), then every sensor-error block per component as
``<block>.<component>`` with its σ ``sd_<block>.<component>``, in SI (``units``).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ["gps_datetime", "gps_week", "solution_columns", "to_dataframe", "to_xarray"]

Array = NDArray[np.float64]

_NED = ("north", "east", "down")
_RPY = ("roll", "pitch", "yaw")
_GPS_EPOCH = np.datetime64("1980-01-06T00:00:00", "ns")


def gps_week(dataset: Any) -> int | None:
    """The GPS week of a :class:`~navlab.data.Dataset`'s clock: the ``params['gps_week']`` of
    its streams (the importers of GNSS logs set it), ``None`` when no stream has one (a
    simulation, a log on a receiver-independent clock). Streams that disagree are an error:
    one dataset has one clock."""
    weeks = {name: int(s.params["gps_week"]) for name, s in dataset.streams.items()
             if (s.params or {}).get("gps_week") is not None}
    if len(set(weeks.values())) > 1:
        raise ValueError("the streams have different params['gps_week'] "
                         f"({', '.join(f'{k}: {v}' for k, v in sorted(weeks.items()))}); "
                         "one dataset has one clock")
    return next(iter(weeks.values())) if weeks else None


def gps_datetime(t: Array, week: int) -> NDArray[np.datetime64]:
    """GPS time (``datetime64[ns]``, GPST) of seconds ``t`` of GPS week ``week``."""
    if int(week) < 0:
        raise ValueError(f"GPS week must be ≥ 0, got {week}")
    ns = np.round(np.asarray(t, dtype=float) * 1e9).astype(np.int64)
    return _GPS_EPOCH + np.timedelta64(7 * int(week), "D") + ns.astype("timedelta64[ns]")


def _sensor_units(block: str) -> str:
    from navlab.processing.nominal import INS_UNITS

    return INS_UNITS.get(block, "SI")


def solution_columns(sol: Any, blocks: dict[str, list[str]] | None = None
                     ) -> tuple[dict[str, Array], dict[str, str]]:
    """``(columns, units)`` of a :class:`~navlab.processing.result.Solution`: name → (M,) array
    in the documented order, name → unit. ``blocks``: block → component names (the result's
    ``blocks``; default ``0, 1, …``)."""
    d = np.rad2deg
    cols: dict[str, Array] = {"time_s": np.asarray(sol.t, dtype=float),
                              "lat_deg": d(sol.lat), "lon_deg": d(sol.lon),
                              "height_m": np.asarray(sol.height, dtype=float)}
    units = {"time_s": "s", "lat_deg": "deg", "lon_deg": "deg", "height_m": "m"}
    for i, ax in enumerate(("n", "e", "d")):
        cols[f"vel_{ax}_mps"] = sol.v_EB_N[:, i]
        units[f"vel_{ax}_mps"] = "m/s"
    for a in _RPY:
        cols[f"{a}_deg"] = d(getattr(sol, a))
        units[f"{a}_deg"] = "deg"
    for i, ax in enumerate(_NED):
        cols[f"sd_{ax}_m"] = sol.sigma_p_EB_N[:, i]
        units[f"sd_{ax}_m"] = "m"
    for i, ax in enumerate(("n", "e", "d")):
        cols[f"sd_vel_{ax}_mps"] = sol.sigma_v_EB_N[:, i]
        units[f"sd_vel_{ax}_mps"] = "m/s"
    for i, a in enumerate(_RPY):
        cols[f"sd_{a}_deg"] = d(sol.sigma_rpy[:, i])
        units[f"sd_{a}_deg"] = "deg"
    for nm, v in sol.sensors.items():
        v = np.asarray(v, dtype=float).reshape(len(sol.t), -1)
        s = np.asarray(sol.sigma_sensors[nm], dtype=float).reshape(v.shape)
        comps = _component_names(nm, v.shape[1], blocks)
        for j, c in enumerate(comps):
            cols[f"{nm}.{c}"] = v[:, j]
            cols[f"sd_{nm}.{c}"] = s[:, j]
            units[f"{nm}.{c}"] = units[f"sd_{nm}.{c}"] = _sensor_units(nm)
    return cols, units


def _component_names(block: str, n: int, blocks: dict[str, list[str]] | None) -> list[str]:
    comps = list((blocks or {}).get(block, []))
    return comps if len(comps) == n else [str(j) for j in range(n)]


def _time_index(t: Array, week: int | None) -> tuple[str, Any]:
    return ("time_s", np.asarray(t, dtype=float)) if week is None else \
        ("gps_time", gps_datetime(t, week))


def to_dataframe(result: Any, solution: str = "smoother", gps_week: int | None = None) -> Any:
    """One solution of ``result`` as a ``pandas.DataFrame`` (one row per output sample; columns
    of :func:`solution_columns`, their units in ``df.attrs['units']``), indexed by ``gps_time``
    (GPST) when the GPS week is known (``gps_week``, else ``result.meta['gps_week']``),
    else by ``time_s``."""
    import pandas as pd

    sol = result.solution(solution)
    week = gps_week if gps_week is not None else result.meta.get("gps_week")
    cols, units = solution_columns(sol, result.blocks)
    name, index = _time_index(sol.t, None if week is None else int(week))
    if name == "time_s":
        cols = {k: v for k, v in cols.items() if k != "time_s"}
    df = pd.DataFrame(cols, index=pd.Index(index, name=name))
    df.attrs.update({"units": units, "solution": solution,
                     "gps_week": None if week is None else int(week),
                     "time": "GPST" if week is not None else "seconds of the dataset's clock"})
    return df


def to_xarray(result: Any, solution: str = "smoother", gps_week: int | None = None) -> Any:
    """One solution of ``result`` as an ``xarray.Dataset`` on the dimension ``time``
    (GPST ``datetime64`` when the GPS week is known, as :func:`to_dataframe`, else seconds;
    the seconds are always the coordinate ``time_s``): ``lat``, ``lon`` [deg], ``height``
    [m], ``v_EB_N`` (time, ned) [m/s], ``euler`` (time, rpy) roll/pitch/yaw [deg] and their σ
    ``sigma_p_EB_N`` [m], ``sigma_v_EB_N`` [m/s], ``sigma_euler`` [deg], ``omega_IB_B``
    (time, xyz) [rad/s]; every sensor-error block ``<block>`` and its σ ``sd_<block>`` on
    (time, ``<block>_component``) in SI. Units in each variable's ``attrs['units']``; the
    dataset's ``attrs`` name the solution, the time base and (when known) ``gps_week``."""
    import xarray as xr

    sol = result.solution(solution)
    week = gps_week if gps_week is not None else result.meta.get("gps_week")
    week = None if week is None else int(week)
    _, tcoord = _time_index(sol.t, week)
    d = np.rad2deg

    def var(dims: tuple[str, ...], data: Any, unit: str, long: str) -> Any:
        return xr.Variable(("time", *dims), np.asarray(data, dtype=float),
                           attrs={"units": unit, "long_name": long})

    data = {
        "lat": var((), d(sol.lat), "deg", "geodetic latitude"),
        "lon": var((), d(sol.lon), "deg", "longitude"),
        "height": var((), sol.height, "m", "ellipsoidal height"),
        "v_EB_N": var(("ned",), sol.v_EB_N, "m/s", "velocity north, east, down"),
        "euler": var(("rpy",), d(np.stack([sol.roll, sol.pitch, sol.yaw], axis=-1)), "deg",
                     "roll, pitch, yaw (z-y-x Euler angles of R_NB)"),
        "sigma_p_EB_N": var(("ned",), sol.sigma_p_EB_N, "m", "σ of the position north, "
                            "east, down"),
        "sigma_v_EB_N": var(("ned",), sol.sigma_v_EB_N, "m/s", "σ of the velocity"),
        "sigma_euler": var(("rpy",), d(sol.sigma_rpy), "deg", "σ of roll, pitch, yaw"),
        "omega_IB_B": var(("xyz",), sol.omega_IB_B, "rad/s", "compensated angular rate"),
    }
    coords: dict[str, Any] = {"time": tcoord, "time_s": ("time", np.asarray(sol.t, float)),
                              "ned": list(_NED), "rpy": list(_RPY), "xyz": ["x", "y", "z"]}
    for nm, v in sol.sensors.items():
        v = np.asarray(v, dtype=float).reshape(len(sol.t), -1)
        dim = f"{nm}_component"
        coords[dim] = _component_names(nm, v.shape[1], result.blocks)
        unit = _sensor_units(nm)
        data[nm] = var((dim,), v, unit, f"sensor-error estimate {nm}")
        data[f"sd_{nm}"] = var((dim,), np.asarray(sol.sigma_sensors[nm]).reshape(v.shape),
                               unit, f"σ of {nm}")
    attrs: dict[str, Any] = {"solution": solution, "time": "seconds of the dataset's clock"}
    if week is not None:
        attrs.update({"gps_week": week, "time": "GPST"})
    return xr.Dataset(data, coords=coords, attrs=attrs)
