"""The true value of an estimated sensor-error block, read from a dataset's truth.

:func:`block_truth` is the one place that maps an estimator block name to what the simulator
recorded (``truth.sensor_errors[<stream>]``: per-sample arrays and constants in ``attrs``). The
stream and key come from the sensor registry (:func:`navlab.sensors.truth_key`, each kind's
``truth_keys``); the rules below complete what a single key cannot say (kept here, in
:data:`EXTRA_TERMS`, :data:`KNOWN_OFFSETS` and the IMU/current cases, until the registry
declares them):

* ``gyro_bias``, ``accel_bias``: the IMU series arrays (in S), rotated to B with the IMU
  stream's ``R_BS``;
* ``gyro_scale``, ``accel_scale``: ``diag(R_BS A R_SB) − 1`` of the attr ``gyro_matrix`` /
  ``accel_matrix`` (``A = I + S + M``, the estimator's model in B);
* ``gyro_misalignment``, ``accel_misalignment``: the six off-diagonal elements of
  ``R_BS A R_SB`` (order of :data:`navlab.ins.strapdown.MISALIGNMENT_INDEX`);
* ``<stream>.scale``: ``scale_factor`` (array: Gauss–Markov, attr: constant);
* ``<stream>.bias``: ``bias``; depth: ``bias`` − the stream's known ``params['bias']`` (the
  model subtracts it); compass, GNSS heading: ``bias`` + ``gauss_markov`` (one slowly varying
  heading error);
* ``<stream>.misalignment``: ``misalignment`` (rotation vector, the model's convention);
* ``<name>.v_EW_N``: the sea current ``params['current_N']`` of the ``dvl_water_track``
  stream;
* other kinds: the key the kind's ``truth_keys`` declares; anything else: an array or attr
  named like the block.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]

__all__ = ["EXTRA_TERMS", "KNOWN_OFFSETS", "BlockTruth", "block_truth"]

#: (kind, block suffix) → further true-error keys added to the registry's key.
EXTRA_TERMS: dict[tuple[str, str], tuple[str, ...]] = {
    ("compass", "bias"): ("gauss_markov",),
    ("gnss_heading", "bias"): ("gauss_markov",),
}
#: (kind, block suffix) → stream ``params`` key of a known part the model subtracts.
KNOWN_OFFSETS: dict[tuple[str, str], str] = {("depth", "bias"): "bias"}
_IMU = {"gyro_bias": "g", "accel_bias": "a", "gyro_scale": "g", "accel_scale": "a",
        "gyro_misalignment": "g", "accel_misalignment": "a"}
_MIS_INDEX = ((0, 1), (0, 2), (1, 0), (1, 2), (2, 0), (2, 1))


@dataclass(frozen=True)
class BlockTruth:
    """True value of a block: ``values`` (N, n_b) at ``t`` (N,), or constant (n_b,) with
    ``t = None``; SI units; ``source`` says where it was read."""

    t: Array | None
    values: Array
    source: str

    def at(self, t: Any) -> Array:
        """Values at the times ``t`` (constant repeated, a series interpolated)."""
        t = np.asarray(t, dtype=float)
        if self.t is None:
            return np.broadcast_to(self.values, (t.size, self.values.size)).copy()
        return np.column_stack([np.interp(t, self.t, self.values[:, i])
                                for i in range(self.values.shape[1])])


def _get(series: Any, key: str) -> tuple[Array | None, Array] | None:
    if key in series.arrays:
        t = np.asarray(series.t, dtype=float)
        return t, np.asarray(series.arrays[key], dtype=float).reshape(t.size, -1)
    if key in (series.attrs or {}):
        try:
            v = np.asarray(series.attrs[key], dtype=float)
        except (TypeError, ValueError):
            return None
        return None, v.reshape(-1)
    return None


def _sum(parts: list[tuple[Array | None, Array]]) -> tuple[Array | None, Array]:
    """Sum of constants and series (series must share their time axis)."""
    t = next((p[0] for p in parts if p[0] is not None), None)
    total = sum(p[1] for p in parts)
    return t, np.asarray(total, dtype=float)


def _imu_truth(block: str, sensor_errors: Mapping[str, Any], streams: Mapping[str, Any],
               kinds: Mapping[str, str]) -> BlockTruth | None:
    from navlab.sensors import truth_key

    bias = "gyro_bias" if _IMU[block] == "g" else "accel_bias"
    found = truth_key(bias, kinds)  # the IMU stream (and its bias key) from the registry
    name = found[0] if found is not None and found[0] in sensor_errors else next(
        (n for n, s in sensor_errors.items() if bias in s.arrays), None)
    if name is None:
        return None
    series = sensor_errors[name]
    R_BS = getattr(streams.get(name), "R_BS", None)
    R_BS = np.eye(3) if R_BS is None else np.asarray(R_BS, dtype=float)
    src = f"truth.sensor_errors[{name!r}]"
    if block.endswith("_bias"):
        got = _get(series, found[1] if found is not None else block)
        if got is None:
            return None
        return BlockTruth(got[0], got[1] @ R_BS.T, f"{src}.{block} (rotated to B)")
    key = "gyro_matrix" if _IMU[block] == "g" else "accel_matrix"
    got = _get(series, key)
    if got is None or got[1].size != 9:
        return None
    A = R_BS @ got[1].reshape(3, 3) @ R_BS.T
    if block.endswith("_scale"):
        return BlockTruth(None, np.diag(A) - 1.0, f"{src}.attrs[{key!r}] diagonal − 1")
    return BlockTruth(None, np.array([A[i, j] for i, j in _MIS_INDEX]),
                      f"{src}.attrs[{key!r}] off-diagonal")


def _current_truth(streams: Mapping[str, Any]) -> BlockTruth | None:
    for name, s in streams.items():
        if getattr(s, "kind", "") != "dvl_water_track":
            continue
        try:
            c = np.asarray((getattr(s, "params", None) or {}).get("current_N"), dtype=float)
        except (TypeError, ValueError):
            continue
        if c.shape == (3,) and np.isfinite(c).all():
            return BlockTruth(None, c, f"streams[{name!r}].params['current_N']")
    return None


def block_truth(block: str, dataset: Any) -> BlockTruth | None:
    """The true value of estimator block ``block`` in ``dataset`` (a ``Dataset`` with a truth),
    or ``None`` when the truth does not have it. Rules: the module docstring."""
    from navlab.sensors import truth_key

    truth = getattr(dataset, "truth", None)
    errs: Mapping[str, Any] = getattr(truth, "sensor_errors", None) or {}
    streams: Mapping[str, Any] = getattr(dataset, "streams", None) or {}
    kinds = {n: getattr(s, "kind", "") for n, s in streams.items()}
    if block in _IMU:
        return _imu_truth(block, errs, streams, kinds)
    suffix = block.rpartition(".")[2]
    if suffix == "v_EW_N":
        return _current_truth(streams)
    found = truth_key(block, kinds)
    if found is not None and found[0] in errs:
        kind = kinds[found[0]]
        keys = (found[1], *EXTRA_TERMS.get((kind, suffix), ()))
        parts = {k: g for k in keys if (g := _get(errs[found[0]], k)) is not None}
        if parts:
            t, v = _sum(list(parts.values()))
            src = " + ".join(f"truth.sensor_errors[{found[0]!r}].{k}" for k in parts)
            known = KNOWN_OFFSETS.get((kind, suffix))
            if known is not None:
                v = v - float((getattr(streams[found[0]], "params", None) or {}).get(known, 0.0))
                src += f" − params[{known!r}]"
            return BlockTruth(t, v if t is not None else v.reshape(-1), src)
    for name, series in errs.items():  # a block named like a truth array or attr
        got = _get(series, block)
        if got is not None:
            return BlockTruth(got[0], got[1], f"truth.sensor_errors[{name!r}].{block}")
    return None
