"""navlab datasets and results: one self-describing HDF5 format for simulated and real data.

A :class:`Dataset` holds named measurement :class:`Stream` s (times, value fields, per-sample
σ/covariance, quality flags, mounting ``R_BS``, lever arm ``p_BS_B``, parameters), an optional
:class:`Truth` (with true sensor errors), metadata and :class:`Provenance`. Estimator results
use the same container with ``kind="result"`` and named :class:`Series` groups (``filter``,
``smoother``, ``innovations/<stream>``, …). See ``docs/dataset_format.md``.
"""

from navlab.data.container import (
    FORMAT_NAME,
    FORMAT_VERSION,
    Leaf,
    Node,
    atomic_h5,
    open_groups,
    read_groups,
    write_groups,
)
from navlab.data.dataset import Dataset, Provenance
from navlab.data.errors import DatasetError, FormatError, FormatVersionError
from navlab.data.fields import FieldSpec, KindSpec, default_unit_frame
from navlab.data.files import identical, open_dataset, read_dataset, write_dataset
from navlab.data.kinds import kinds, register_kind
from navlab.data.series import Series, Truth
from navlab.data.stream import Stream, repair_time
from navlab.data.summary import info_text, summary

__all__ = [
    "FORMAT_NAME",
    "FORMAT_VERSION",
    "Dataset",
    "DatasetError",
    "FieldSpec",
    "FormatError",
    "FormatVersionError",
    "KindSpec",
    "Leaf",
    "Node",
    "Provenance",
    "Series",
    "Stream",
    "Truth",
    "atomic_h5",
    "default_unit_frame",
    "identical",
    "info_text",
    "kinds",
    "open_dataset",
    "open_groups",
    "read_dataset",
    "read_groups",
    "register_kind",
    "repair_time",
    "summary",
    "write_dataset",
    "write_groups",
]
