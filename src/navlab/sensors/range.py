"""Acoustic range, kind ``range``: two-way-travel-time range from the transducer to a
transponder.

Simulator: exact two-way travel time of a moving transducer, white noise. Model:
:class:`navlab.estimation.models.range.Range`.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from navlab import nvector as nv
from navlab.data.fields import FieldSpec
from navlab.sensors import SensorKind
from navlab.sensors.base import (
    Array,
    RngFactory,
    SensorOutput,
    SensorParams,
    check_params,
    factory,
    output,
    quantity,
    rows,
    sensor_position,
    sensor_velocity,
    stamps,
    truth_arrays,
    white,
)
from navlab.units import parse_quantity

__all__ = [
    "KIND",
    "RangeParams",
    "simulate_range",
    "two_way_travel_time",
]


@dataclass(frozen=True, kw_only=True, eq=False)
class RangeParams(SensorParams):
    """Two-way-travel-time range from the transducer S to a seabed transponder O at ``p_EO_E``.

    ``TWTT = (|p_O − p_S(t_tx)| + |p_O − p_S(t_rx)|)/c_true + turnaround`` and the measured range
    is ``c_assumed/2 · (TWTT − turnaround) + w``, w white with σ ``sigma`` [m]; ``c_true``,
    ``c_assumed`` sound speeds [m/s]; ``turnaround`` the transponder's reply delay [s];
    ``transponder_id`` its integer id."""

    name: str = "range"
    p_EO_E: Any = quantity((0.0, 0.0, 0.0), "length")
    transponder_id: int = 0
    c_true: float = quantity(1500.0, "velocity")
    c_assumed: float = quantity(1500.0, "velocity")
    turnaround: float = quantity(0.0, "time")
    sigma: float = quantity(0.1, "length")

    def _validate(self) -> None:
        self._vectors("p_EO_E")
        if not isinstance(self.transponder_id, int | np.integer) or isinstance(
            self.transponder_id, bool
        ):
            raise ValueError(
                f"{self._q('transponder_id')} must be an integer, got {self.transponder_id!r}"
            )
        self._scalars("c_true", "c_assumed", positive=True)
        self._scalars("turnaround", "sigma", nonneg=True)

    @classmethod
    def scenario_kwargs(cls, errors: Mapping[str, Any], where: str) -> dict[str, Any]:
        """As :meth:`SensorParams.scenario_kwargs`; ``transponder: [lat, lon, depth]`` (with
        units) gives ``p_EO_E``."""
        errors = dict(errors)
        if "transponder" in errors:
            w = f"{where}.transponder"
            if "p_EO_E" in errors:
                raise ValueError(f"{w}: give transponder or p_EO_E, not both")
            value = errors.pop("transponder")
            if not isinstance(value, list | tuple) or len(value) != 3:
                raise ValueError(f"{w}: expected [lat, lon, depth], got {value!r}")
            lat, lon, depth = (parse_quantity(v, d, where=w)
                               for v, d in zip(value, ("angle", "angle", "length"), strict=True))
            errors["p_EO_E"] = nv.n_EB_E2p_EB_E(nv.lat_lon2n_E(lat, lon), depth)
        return super().scenario_kwargs(errors, where)


def two_way_travel_time(
    p_ES_E: Array, v_ES_E: Array, p_EO_E: Array, c: float, turnaround: float = 0.0
) -> Array:
    """Two-way travel time (N,) [s] of a ping sent from S at ``p_ES_E`` (N,3) to O and back.

    Out: ``d1 = |p_O − p_S|``. Back: S moves with constant ``v_ES_E`` (N,3) over the travel time,
    so the return time τ solves ``|q + v τ| = c τ`` with ``q = p_S + v (d1/c + turnaround) − p_O``:
    ``(c² − v²) τ² − 2 (q·v) τ − |q|² = 0``, whose positive root (for |v| < c) is taken in the
    cancellation-free form. Returns ``d1/c + turnaround + τ``.
    """
    d1 = np.linalg.norm(p_EO_E - p_ES_E, axis=-1)
    t_out = d1 / c + turnaround
    q = p_ES_E + v_ES_E * t_out[:, None] - p_EO_E
    qv = np.einsum("ni,ni->n", q, v_ES_E)
    qq = np.einsum("ni,ni->n", q, q)
    a = c * c - np.einsum("ni,ni->n", v_ES_E, v_ES_E)
    if np.any(a <= 0):
        raise ValueError("two_way_travel_time: the transducer moves faster than sound")
    root = np.sqrt(qv * qv + a * qq)
    with np.errstate(invalid="ignore", divide="ignore"):
        tau = np.where(qv >= 0, (qv + root) / a, qq / (root - qv))
    tau = np.where(qq == 0, 0.0, tau)
    return t_out + tau


def simulate_range(
    truth: Any, params: RangeParams, rng: int | RngFactory, t_stamp: ArrayLike | None = None
) -> SensorOutput:
    """Acoustic two-way-travel-time range from S (pinging at ``truth.t``) to transponder O.

    ``range = c_assumed/2 · (TWTT − turnaround) + w`` (see :func:`two_way_travel_time`; the
    receive position uses the velocity ``v_ES_E`` at the transmit time). Kind ``range``, fields
    ``range`` [m], ``transponder_id`` (int), ``p_EO_E`` [m]; ``sigma`` (N,1).
    ``true_errors["range"]`` = measured − ``|p_EO_E − p_ES_E(t_tx)|``; ``true_errors["twtt"]``
    the true travel time [s]. Sub-stream ``white``.
    """
    who = "simulate_range"
    check_params(params, RangeParams, who)
    tr = truth_arrays(truth, ("p_EB_E", "R_EB", "v_EB_E", "omega_EB_B"), who)
    t = tr["t"]
    n = t.size
    ts = stamps(t_stamp, t, who)
    rf = factory(rng, params.name)
    p_ES_E = sensor_position(tr, params.p_BS_B)
    v_ES_E = sensor_velocity(tr, params.p_BS_B)
    twtt = two_way_travel_time(p_ES_E, v_ES_E, params.p_EO_E, params.c_true, params.turnaround)
    w = white(params.sigma, t, rf("white"), 1)[:, 0]
    rng_m = 0.5 * params.c_assumed * (twtt - params.turnaround) + w
    geo = np.linalg.norm(params.p_EO_E - p_ES_E, axis=-1)
    return output(
        params,
        "range",
        t,
        ts,
        {
            "range": rng_m,
            "transponder_id": np.full(n, int(params.transponder_id)),
            "p_EO_E": rows(params.p_EO_E, n, 3),
        },
        np.ones(n, bool),
        errors={"range": rng_m - geo, "white": w, "twtt": twtt},
        sigma=np.full((n, 1), params.sigma),
    )


KIND = SensorKind(
    "range",
    "acoustic range from the transducer to transponder `transponder_id` (p_EO_E if known)",
    required=(FieldSpec("range", nan_ok=True), FieldSpec("transponder_id", dtype="i")),
    optional=(FieldSpec("p_EO_E", (3,)),),
    measurement=("range",),
    params=RangeParams,
    simulate=simulate_range,
    model="navlab.estimation.models.range:Range",
)
