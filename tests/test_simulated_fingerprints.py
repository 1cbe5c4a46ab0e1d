"""Simulated datasets stay bit-identical: SHA-256 of every array of every shipped scenario.

``tests/data/simulated_fingerprints.json`` holds, per scenario (the shipped ones plus
``tests/data/all_sensor_kinds.yaml``, which has every aiding-sensor kind once), the SHA-256 of
each stream's ``t``, fields, σ/cov, quality, mounting and parameters, each field's unit and
frame, and the SHA-256 of the truth and true-sensor-error arrays and attributes. A change to the
simulator or its sensors that alters one number fails here.

The reference was recorded with navlab de53b02 (before the sensor registry), in the names of
dataset format version 1; the test renames its keys with the documented format-1 → 2 migration
(:mod:`navlab.data.migrate`), so it shows both that the arrays are bit-identical and that the
migration's tables are the renames the simulator made. Regenerate the file only for a change
that is meant to change the simulated numbers, and say so in the commit message:
``python tests/test_simulated_fingerprints.py --write [ALL_SENSOR_KINDS_YAML]`` (run with the
navlab to record on ``PYTHONPATH``; it writes the format version of that navlab).
"""

from __future__ import annotations

import hashlib
import json
import sys
from pathlib import Path

import numpy as np
import pytest

from navlab.data import FORMAT_VERSION
from navlab.sim.run import simulate
from navlab.sim.scenario import load_scenario, shipped_scenarios

DATA = Path(__file__).parent / "data"
REFERENCE = DATA / "simulated_fingerprints.json"
EXTRA = {"all_sensor_kinds": DATA / "all_sensor_kinds.yaml"}


def _h(a) -> str:
    a = np.ascontiguousarray(np.asarray(a))
    head = f"{a.dtype.str}{a.shape}".encode()
    return hashlib.sha256(head + a.tobytes()).hexdigest()[:32]


def _hj(obj) -> str:
    text = json.dumps(obj, sort_keys=True, default=lambda v: np.asarray(v).tolist())
    return hashlib.sha256(text.encode()).hexdigest()[:32]


def fingerprint(ds) -> dict[str, str]:
    """``"<where>": sha256`` of every array (and the parameters) of a dataset."""
    out: dict[str, str] = {}
    for name, s in ds.streams.items():
        pre = f"streams/{name}"
        out[f"{pre}/kind"] = s.kind
        out[f"{pre}/t"] = _h(s.t)
        for f, a in s.fields.items():
            out[f"{pre}/fields/{f}"] = _h(a)
            out[f"{pre}/fields/{f}/unit"] = f"{s.units[f]} [{s.frames[f]}]"
        for key in ("sigma", "cov", "quality", "R_BS", "p_BS_B"):
            if getattr(s, key) is not None:
                out[f"{pre}/{key}"] = _h(getattr(s, key))
        out[f"{pre}/params"] = _hj(s.params)
    tr = ds.truth
    out["truth/t"] = _h(tr.t)
    for k, a in tr.arrays.items():
        out[f"truth/{k}"] = _h(a)
    for stream, se in tr.sensor_errors.items():
        pre = f"sensor_errors/{stream}"
        out[f"{pre}/t"] = _h(se.t)
        for k, a in se.arrays.items():
            out[f"{pre}/{k}"] = _h(a)
        for k, a in se.attrs.items():
            out[f"{pre}/attrs/{k}"] = _h(a)
    return out


def migrated(fp: dict[str, str], version: int) -> dict[str, str]:
    """A fingerprint of format ``version`` in the names of the present format."""
    if version == FORMAT_VERSION:
        return dict(fp)
    assert version == 1, version
    from navlab.data.migrate import V1_ACCEL, V1_FIELDS, V1_KINDS

    kinds = {k.split("/")[1]: V1_KINDS.get(v, v) for k, v in fp.items()
             if k.startswith("streams/") and k.endswith("/kind")}
    out = {}
    for key, value in fp.items():
        part = key.split("/")
        if part[0] == "streams" and part[2] == "kind":
            value = kinds[part[1]]
        elif part[0] == "streams" and part[2] == "fields":
            part[3] = V1_FIELDS.get(kinds[part[1]], {}).get(part[3], part[3])
        elif part[0] == "sensor_errors":
            names = V1_ACCEL if kinds[part[1]] == "imu" else V1_FIELDS.get(kinds[part[1]], {})
            part[-1] = names.get(part[-1], part[-1])
        out["/".join(part)] = value
    return out


def scenarios() -> dict[str, Path]:
    return {**shipped_scenarios(), **EXTRA}


def _simulate(path: Path):
    sc, text = load_scenario(path)
    return simulate(sc, text).dataset


@pytest.mark.parametrize("name", sorted(scenarios()))
def test_simulated_dataset_is_bit_identical_to_the_reference(name):
    ref = json.loads(REFERENCE.read_text())
    assert name in ref["scenarios"], f"no reference for {name!r}: regenerate {REFERENCE}"
    got = fingerprint(_simulate(scenarios()[name]))
    want = migrated(ref["scenarios"][name], ref["format_version"])
    assert sorted(got) == sorted(want), "different arrays: " + ", ".join(
        sorted(set(got) ^ set(want)))
    changed = [k for k in want if got[k] != want[k]]
    assert not changed, f"{name}: changed arrays: {', '.join(changed)}"


def test_fingerprint_sees_a_one_ulp_change():
    """The check can fail: one number moved by one ulp changes the fingerprint."""
    ds = _simulate(EXTRA["all_sensor_kinds"])
    before = fingerprint(ds)
    v = ds.streams["depth"].fields["depth"]
    v[3] = np.nextafter(v[3], np.inf)
    after = fingerprint(ds)
    assert [k for k in before if before[k] != after[k]] == ["streams/depth/fields/depth"]


if __name__ == "__main__":  # python tests/test_simulated_fingerprints.py --write [YAML]
    if sys.argv[1:2] != ["--write"]:
        sys.exit(__doc__)
    if sys.argv[2:]:
        EXTRA["all_sensor_kinds"] = Path(sys.argv[2])
    fps = {name: fingerprint(_simulate(path)) for name, path in sorted(scenarios().items())}
    import navlab

    ref = {"navlab": navlab.__version__, "format_version": FORMAT_VERSION, "scenarios": fps}
    REFERENCE.write_text(json.dumps(ref, indent=1, sort_keys=True) + "\n")
    print(f"wrote {REFERENCE} ({len(fps)} scenarios)")
