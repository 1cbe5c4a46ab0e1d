"""Simulated datasets stay bit-identical: SHA-256 of every array of every shipped scenario.

``tests/data/simulated_fingerprints.json`` holds, per scenario (the shipped ones plus
``tests/data/all_sensor_kinds.yaml``, which has every aiding-sensor kind once), the SHA-256 of
each stream's ``t``, fields, σ/cov, quality, mounting, units/frames and parameters, and of the
truth and true-sensor-error arrays and attributes. A change to the simulator or its sensors that
alters one number fails here. Regenerate the file (``python tests/test_simulated_fingerprints.py
--write``) only for a change that is meant to change the simulated numbers, and say so in the
commit message.
"""

from __future__ import annotations

import hashlib
import json
import sys
from pathlib import Path

import numpy as np
import pytest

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
        for key in ("sigma", "cov", "quality", "R_BS", "p_BS_B"):
            if getattr(s, key) is not None:
                out[f"{pre}/{key}"] = _h(getattr(s, key))
        out[f"{pre}/units"] = _hj([s.units, s.frames])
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


def scenarios() -> dict[str, Path]:
    return {**shipped_scenarios(), **EXTRA}


def _simulate(path: Path):
    sc, text = load_scenario(path)
    return simulate(sc, text).dataset


@pytest.mark.parametrize("name", sorted(scenarios()))
def test_simulated_dataset_is_bit_identical_to_the_reference(name):
    ref = json.loads(REFERENCE.read_text())
    assert name in ref, f"no reference fingerprint for scenario {name!r}: regenerate {REFERENCE}"
    got = fingerprint(_simulate(scenarios()[name]))
    want = ref[name]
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


if __name__ == "__main__":  # python tests/test_simulated_fingerprints.py --write
    if sys.argv[1:] != ["--write"]:
        sys.exit(__doc__)
    ref = {name: fingerprint(_simulate(path)) for name, path in sorted(scenarios().items())}
    REFERENCE.write_text(json.dumps(ref, indent=1, sort_keys=True) + "\n")
    print(f"wrote {REFERENCE} ({len(ref)} scenarios)")
