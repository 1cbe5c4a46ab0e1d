"""KML track of a navigation solution (Google Earth, GIS tools).

One ``<Placemark>`` with a ``<LineString>`` (``<altitudeMode>absolute</altitudeMode>``,
coordinates ``lon,lat,height`` in degrees and metres), optionally a ``<Folder>`` of point
placemarks every ``placemark_every`` seconds carrying time, position and σ. KML's *absolute*
altitude is above mean sea level; navlab writes the WGS-84 ellipsoidal height (no geoid model),
so in Google Earth the track sits higher or lower by the local geoid height (|N| < 110 m).
"""

from __future__ import annotations

from pathlib import Path
from xml.sax.saxutils import escape

import numpy as np
from numpy.typing import ArrayLike

from navlab.export._point import point_track
from navlab.export.common import check_solution, placemark_rows
from navlab.outputs import atomic_write_text

__all__ = ["kml_text", "write_kml"]

_LINE_COLOR = "ff00a000"  # KML aabbggrr: opaque green (filter); smoother uses red
_COLORS = {"filter": "ff00a000", "smoother": "ff0000ff"}


def kml_text(sol, *, name: str = "navlab track", p_BS_B: ArrayLike | None = None,
             placemark_every: float | None = None, color: str | None = None,
             which: str = "filter") -> str:
    """The KML document (text) of a ``Solution``'s track; see :func:`write_kml`."""
    check_solution(sol, "kml")
    tr = point_track(sol, p_BS_B)
    lon, lat = np.rad2deg(tr.lon), np.rad2deg(tr.lat)
    coords = "\n".join(f"{x:.9f},{y:.9f},{z:.3f}" for x, y, z in zip(lon, lat, tr.height,
                                                                      strict=True))
    col = color or _COLORS.get(which, _LINE_COLOR)
    parts = [
        '<?xml version="1.0" encoding="UTF-8"?>',
        '<kml xmlns="http://www.opengis.net/kml/2.2">',
        "<Document>",
        f"<name>{escape(name)}</name>",
        f'<Style id="track"><LineStyle><color>{col}</color><width>2</width></LineStyle>'
        "</Style>",
        "<Placemark>",
        f"<name>{escape(name)}</name>",
        "<styleUrl>#track</styleUrl>",
        "<LineString>",
        "<altitudeMode>absolute</altitudeMode>",
        f"<coordinates>\n{coords}\n</coordinates>",
        "</LineString>",
        "</Placemark>",
    ]
    if placemark_every is not None:
        parts.append("<Folder><name>time marks</name>")
        for i in placemark_rows(tr.t, placemark_every):
            s = np.asarray(sol.sigma_p_EB_N)[i]
            desc = (f"t = {tr.t[i]:.3f} s; height {tr.height[i]:.3f} m; σ N/E/D "
                    f"{s[0]:.3f}/{s[1]:.3f}/{s[2]:.3f} m")
            parts += [
                "<Placemark>",
                f"<name>{tr.t[i]:.1f} s</name>",
                f"<description>{escape(desc)}</description>",
                "<Point><altitudeMode>absolute</altitudeMode>"
                f"<coordinates>{lon[i]:.9f},{lat[i]:.9f},{tr.height[i]:.3f}</coordinates>"
                "</Point>",
                "</Placemark>",
            ]
        parts.append("</Folder>")
    parts += ["</Document>", "</kml>", ""]
    return "\n".join(parts)


def write_kml(sol, path: str | Path, *, name: str = "navlab track",
              p_BS_B: ArrayLike | None = None, placemark_every: float | None = None,
              color: str | None = None, which: str = "filter") -> Path:
    """Write the track of ``sol`` (a ``Solution``) as KML to ``path`` (atomically).

    ``p_BS_B``: lever arm [m] in B of the exported point (default: the body origin).
    ``placemark_every``: seconds between point placemarks (``None``: none).
    ``color``: KML ``aabbggrr`` line colour (default green for the filter, red for the
    smoother, by ``which``)."""
    path = Path(path)
    try:
        text = kml_text(sol, name=name, p_BS_B=p_BS_B, placemark_every=placemark_every,
                        color=color, which=which)
    except ValueError as e:
        raise ValueError(f"{path}: {e}") from None
    return atomic_write_text(path, text)
