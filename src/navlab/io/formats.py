"""Built-in text formats (configurations of the generic importer :func:`navlab.io.read_text`).

Shipped as Python dicts (no package-data needed); ``get_format(name)`` validates one into a
:class:`~navlab.io.columns.TextFormat`. Write your own as YAML with the same keys.
"""

from __future__ import annotations

from typing import Any

from navlab.io.columns import TextFormat

__all__ = ["FORMATS", "get_format"]

FORMATS: dict[str, dict[str, Any]] = {
    # KF-GINS / awesome-gins-datasets IMU: t dθx dθy dθz dvx dvy dvz (s, rad, m/s), increments
    "kf_gins_imu": {
        "name": "imu",
        "kind": "imu",
        "description": "KF-GINS IMU text: GPS seconds of week, dtheta xyz [rad], dv xyz [m/s]",
        "delimiter": None,
        "comment": "#",
        "time": {"column": 1, "unit": "s"},
        "fields": {"dtheta": {"columns": [2, 3, 4], "unit": "rad"},
                   "dv": {"columns": [5, 6, 7], "unit": "m/s"}},
    },
    # KF-GINS GNSS position: t lat lon h σN σE σD (s, deg, deg, m, m, m, m)
    "kf_gins_gnss": {
        "name": "gnss",
        "kind": "gnss_position",
        "description": "KF-GINS GNSS text: seconds of week, lat/lon [deg], height [m], "
                       "σ north/east/down [m]",
        "delimiter": None,
        "comment": "#",
        "time": {"column": 1, "unit": "s"},
        "fields": {"lat": {"columns": [2], "unit": "deg"},
                   "lon": {"columns": [3], "unit": "deg"},
                   "height": {"columns": [4], "unit": "m"},
                   "sigma_p_ES_N": {"columns": [5, 6, 7], "unit": "m"}},
    },
    # drive_0708 convenience IMU file: '# ...' header, sow, acc xyz [m/s²], gyr xyz [rad/s]
    "drive_0708_imu": {
        "name": "imu",
        "kind": "imu",
        "description": "drive_0708 imu_raw_sensor_frame.csv: GPST seconds of week, "
                       "acc xyz [m/s^2], gyr xyz [rad/s], sensor frame, rates",
        "delimiter": ",",
        "comment": "#",
        "time": {"column": 1, "unit": "s"},
        "fields": {"f_IS_S": {"columns": [2, 3, 4], "unit": "m/s^2"},
                   "omega_IS_S": {"columns": [5, 6, 7], "unit": "rad/s"}},
        "imu_rule": "rectangular",
        "params": {"time_system": "GPST seconds of week"},
    },
}


def get_format(name: str) -> TextFormat:
    """The built-in format ``name`` (one of :data:`FORMATS`) as a validated TextFormat."""
    try:
        return TextFormat.model_validate(FORMATS[name])
    except KeyError:
        raise KeyError(f"unknown text format {name!r}; built-in formats: "
                       f"{', '.join(FORMATS)}") from None
