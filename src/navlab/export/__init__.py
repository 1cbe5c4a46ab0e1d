"""Export a navigation solution: CSV, KML and GeoJSON tracks, Applanix SBET (+ smrmsg σ) files.

Every writer takes a :class:`~navlab.processing.result.Solution` and optionally the lever arm
``p_BS_B`` [m] of the exported point (``export_csv``: the
:class:`~navlab.processing.result.Result`, the solution's name and the stream whose sensor point
is exported); errors name the file. Details: ``docs/report_and_export.md``.
"""

from navlab.export._point import PointTrack, point_track
from navlab.export.csv import CSV_HEADER, export_csv
from navlab.export.geojson import geojson_dict, write_geojson
from navlab.export.kml import kml_text, write_kml
from navlab.export.sbet import (
    SBET_DTYPE,
    SBET_FIELDS,
    SMRMSG_DTYPE,
    SMRMSG_FIELDS,
    read_sbet,
    read_smrmsg,
    sbet_records,
    sbet_to_navigation,
    smrmsg_records,
    write_sbet,
    write_smrmsg,
)

__all__ = [
    "CSV_HEADER",
    "SBET_DTYPE",
    "SBET_FIELDS",
    "SMRMSG_DTYPE",
    "SMRMSG_FIELDS",
    "PointTrack",
    "export_csv",
    "geojson_dict",
    "kml_text",
    "point_track",
    "read_sbet",
    "read_smrmsg",
    "sbet_records",
    "sbet_to_navigation",
    "smrmsg_records",
    "write_geojson",
    "write_kml",
    "write_sbet",
    "write_smrmsg",
]
