"""Reading files of format version 1: the renames of format version 2 (``docs/dataset_format.md``).

Format version 2 names a stream's sensor point in its fields and spells the accelerometer
``accel`` everywhere:

- kinds ``dvl`` → ``dvl_bottom_track`` and ``dvl_water`` → ``dvl_water_track``;
- fields (and ``sigma_fields``, the σ/cov ``fields`` attribute and the stream's true errors):
  ``gnss_position``/``usbl`` ``p_EB_E`` → ``p_ES_E`` (antenna/transponder position),
  ``gnss_velocity`` ``v_EB_E`` → ``v_ES_E``, ``dvl`` ``v_S`` → ``v_ES_S`` (over ground),
  ``dvl_water`` ``v_S`` → ``v_WS_S`` (through the water);
- ``acc_*`` → ``accel_*``: the IMU's true errors (``acc_bias``, ``acc_scale``,
  ``acc_matrix``) and a result's error blocks (``acc_bias``, ``acc_scale``,
  ``acc_misalignment``: arrays ``x_…``/``sd_…``, ``sensor_blocks``/``sensor_keys``, the
  ``blocks`` and ``block_names`` of its meta; ``meta['alignment']['acc_bias_mg']``).

:func:`migrate` applies them to the tree of a version-1 file when it is read (in memory: the
file is not changed; writing the dataset again gives a version-2 file) and logs what it renamed
on the ``navlab.data`` logger.
"""

from __future__ import annotations

import logging
from pathlib import Path

from navlab.data.container import Leaf, Node

__all__ = ["V1_ACCEL", "V1_FIELDS", "V1_KINDS", "migrate"]

log = logging.getLogger("navlab.data")

#: format-1 kind → format-2 kind
V1_KINDS = {"dvl": "dvl_bottom_track", "dvl_water": "dvl_water_track"}
#: format-2 kind → {format-1 field: format-2 field}
V1_FIELDS = {
    "gnss_position": {"p_EB_E": "p_ES_E"},
    "gnss_velocity": {"v_EB_E": "v_ES_E"},
    "usbl": {"p_EB_E": "p_ES_E"},
    "dvl_bottom_track": {"v_S": "v_ES_S"},
    "dvl_water_track": {"v_S": "v_WS_S"},
}
#: format-1 accelerometer names (IMU true errors, result blocks) → format 2
V1_ACCEL = {"acc_bias": "accel_bias", "acc_scale": "accel_scale", "acc_matrix": "accel_matrix",
            "acc_misalignment": "accel_misalignment"}


def _renamed(d: dict, names: dict[str, str]) -> dict:
    return {names.get(k, k): v for k, v in d.items()}


def _names(values, names: dict[str, str]):
    if isinstance(values, str):
        return names.get(values, values)
    return [names.get(v, v) for v in values]


def migrate(root: Node, version: int, path: str | Path) -> Node:
    """The format-2 tree of a file of format ``version`` (1 or 2; 2 is returned unchanged)."""
    if version != 1:
        return root
    done: list[str] = []
    children = dict(root.children)
    streams = children.get("streams")
    kind_of: dict[str, str] = {}
    if isinstance(streams, Node):
        new = {}
        for name, s in streams.children.items():
            new[name] = s
            if not isinstance(s, Node):
                continue
            old_kind = s.attrs.get("kind")
            kind = V1_KINDS.get(old_kind, old_kind)
            kind_of[name] = kind
            fields = V1_FIELDS.get(kind, {})
            attrs = dict(s.attrs, kind=kind)
            if kind != old_kind:
                done.append(f"stream {name!r}: kind {old_kind!r} → {kind!r}")
            sub = dict(s.children)
            f = sub.get("fields")
            if isinstance(f, Node) and any(k in fields for k in f.children):
                done += [f"stream {name!r}: field {k!r} → {fields[k]!r}"
                         for k in f.children if k in fields]
                sub["fields"] = Node(_renamed(f.children, fields), f.attrs)
            if "sigma_fields" in attrs:
                attrs["sigma_fields"] = _names(attrs["sigma_fields"], fields)
            for key in ("sigma", "cov"):
                leaf = sub.get(key)
                if isinstance(leaf, Leaf) and "fields" in leaf.attrs:
                    sub[key] = Leaf(leaf.data, dict(leaf.attrs,
                                                    fields=_names(leaf.attrs["fields"], fields)))
            new[name] = Node(sub, attrs)
        children["streams"] = Node(new, streams.attrs)
    truth = children.get("truth")
    if isinstance(truth, Node) and isinstance(truth.children.get("sensor_errors"), Node):
        se = truth.children["sensor_errors"]
        new = {}
        for name, s in se.children.items():
            names = V1_ACCEL if kind_of.get(name) == "imu" else V1_FIELDS.get(kind_of.get(name), {})
            if isinstance(s, Node) and (set(names) & (set(s.children) | set(s.attrs))):
                done.append(f"true errors of {name!r}: "
                            + ", ".join(f"{k!r} → {v!r}" for k, v in names.items()
                                        if k in s.children or k in s.attrs))
                s = Node(_renamed(s.children, names), _renamed(s.attrs, names))
            new[name] = s
        children["truth"] = Node(dict(truth.children, sensor_errors=Node(new, se.attrs)),
                                 truth.attrs)
    keys = {f"{p}{k}": f"{p}{v}" for k, v in V1_ACCEL.items() for p in ("x_", "sd_")}
    for name in ("filter", "smoother"):
        s = children.get(name)
        if isinstance(s, Node) and s.attrs.get("navlab_type") == "series":
            attrs = dict(s.attrs)
            for a in ("sensor_blocks", "sensor_keys"):
                if a in attrs:
                    attrs[a] = _names(attrs[a], V1_ACCEL)
            if set(keys) & set(s.children):
                done.append(f"result {name!r}: blocks acc_* → accel_*")
            children[name] = Node(_renamed(s.children, keys), attrs)
    meta = children.get("meta")
    if isinstance(meta, Node) and isinstance(meta.children.get("blocks"), Node):
        mc = dict(meta.children)
        b = mc["blocks"]
        mc["blocks"] = Node(_renamed(b.children, V1_ACCEL), _renamed(b.attrs, V1_ACCEL))
        ma = dict(meta.attrs)
        if "block_names" in ma:
            ma["block_names"] = _names(ma["block_names"], V1_ACCEL)
        al = mc.get("alignment")
        if isinstance(al, Node):
            mg = {"acc_bias_mg": "accel_bias_mg"}
            mc["alignment"] = Node(_renamed(al.children, mg), _renamed(al.attrs, mg))
        children["meta"] = Node(mc, ma)
    if done:
        log.warning("file '%s' has navlab format version 1; read with the renames of format "
                    "version 2 (docs/dataset_format.md): %s", path, "; ".join(done))
    return Node(children, root.attrs)
