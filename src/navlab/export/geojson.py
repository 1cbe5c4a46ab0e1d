"""GeoJSON (RFC 7946) track of a navigation solution.

A ``FeatureCollection`` with one ``LineString`` feature whose positions are
``[longitude°, latitude°, height m]`` (RFC 7946 §4: WGS-84, height above the ellipsoid — exactly
navlab's height) and whose properties carry the per-vertex times [s] and σ north/east/down [m];
optionally ``Point`` features every ``placemark_every`` seconds.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from navlab.export._point import point_track
from navlab.export.common import check_solution, placemark_rows
from navlab.outputs import atomic_write_text

__all__ = ["geojson_dict", "write_geojson"]


def geojson_dict(sol, *, name: str = "navlab track", p_BS_B: ArrayLike | None = None,
                 placemark_every: float | None = None,
                 properties: dict[str, Any] | None = None) -> dict[str, Any]:
    """The GeoJSON object (a dict) of a ``Solution``'s track; see :func:`write_geojson`."""
    check_solution(sol, "geojson")
    tr = point_track(sol, p_BS_B)
    lon, lat = np.rad2deg(tr.lon), np.rad2deg(tr.lat)
    coords = np.column_stack([np.round(lon, 10), np.round(lat, 10), np.round(tr.height, 4)])
    sig = np.asarray(sol.sigma_p_EB_N, dtype=float)
    props: dict[str, Any] = {
        "name": name,
        "t_start_s": float(tr.t[0]),
        "t_end_s": float(tr.t[-1]),
        "samples": int(tr.t.size),
        "height_reference": "WGS-84 ellipsoid",
        "point_p_BS_B_m": [0.0, 0.0, 0.0] if p_BS_B is None else
        [float(x) for x in np.asarray(p_BS_B, dtype=float)],
        "t_s": [round(float(x), 6) for x in tr.t],
        "sigma_p_EB_N_m": np.round(sig, 4).tolist(),
    }
    props.update(properties or {})
    features: list[dict[str, Any]] = [{
        "type": "Feature",
        "geometry": {"type": "LineString", "coordinates": coords.tolist()},
        "properties": props,
    }]
    if placemark_every is not None:
        for i in placemark_rows(tr.t, placemark_every):
            features.append({
                "type": "Feature",
                "geometry": {"type": "Point", "coordinates": coords[i].tolist()},
                "properties": {"t_s": float(tr.t[i]),
                               "sigma_p_EB_N_m": np.round(sig[i], 4).tolist()},
            })
    return {"type": "FeatureCollection", "features": features}


def write_geojson(sol, path: str | Path, *, name: str = "navlab track",
                  p_BS_B: ArrayLike | None = None, placemark_every: float | None = None,
                  properties: dict[str, Any] | None = None) -> Path:
    """Write the track of ``sol`` (a ``Solution``) as GeoJSON to ``path`` (atomically).

    ``p_BS_B``: lever arm [m] in B of the exported point (default: the body origin);
    ``placemark_every``: seconds between extra ``Point`` features; ``properties``: extra
    properties of the line feature (JSON-serialisable)."""
    path = Path(path)
    try:
        obj = geojson_dict(sol, name=name, p_BS_B=p_BS_B, placemark_every=placemark_every,
                           properties=properties)
        text = json.dumps(obj, allow_nan=False, separators=(",", ":"))
    except (ValueError, TypeError) as e:
        raise ValueError(f"{path}: {e}") from None
    return atomic_write_text(path, text + "\n")
