"""Zero-velocity update, kind ``zupt``: the pseudo-measurement ``v_EB_E = 0`` at standstill.

Simulator: emits the candidate times where the vehicle stands still. Model:
:class:`navlab.estimation.models.zupt.Zupt`. Imported logs get ZUPT streams from
:func:`navlab.preproc.detect_static`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from navlab.data.fields import FieldSpec
from navlab.sensors import SensorKind
from navlab.sensors.base import (
    RngFactory,
    SensorOutput,
    SensorParams,
    check_params,
    output,
    quantity,
    rows,
    stamps,
    truth_arrays,
)

__all__ = [
    "KIND",
    "ZuptParams",
    "simulate_zupt",
]


@dataclass(frozen=True, kw_only=True, eq=False)
class ZuptParams(SensorParams):
    """Zero-velocity pseudo-measurement ``v_EB_E = 0`` with σ ``sigma`` (3,) [m/s], emitted at
    the candidate times where ``|v_EB_E| < speed_threshold`` [m/s] and (if not ``None``)
    ``|ω_EB_B| < rate_threshold`` [rad/s]."""

    name: str = "zupt"
    sigma: Any = quantity((0.01, 0.01, 0.01), "velocity")
    speed_threshold: float = quantity(1e-3, "velocity")
    rate_threshold: float | None = quantity(1e-3, "angular_rate")

    def _validate(self) -> None:
        self._vectors("sigma", nonneg=True)
        self._scalars("speed_threshold", positive=True)
        self._scalars("rate_threshold", positive=True, optional=True)


def simulate_zupt(
    truth: Any,
    params: ZuptParams,
    rng: int | RngFactory | None = None,
    t_stamp: ArrayLike | None = None,
) -> SensorOutput:
    """Zero-velocity pseudo-measurements ``v_EB_E = 0`` at the standstill candidate times.

    A candidate time is emitted when ``|v_EB_E| < speed_threshold`` and (unless ``None``)
    ``|ω_EB_B| < rate_threshold``; other candidates give no row. Kind ``zupt``, field
    ``v_EB_E`` (zeros) [m/s]; ``sigma`` (N,3). ``true_errors["v_EB_E"]`` = −true velocity. No
    random numbers (``rng`` unused).
    """
    who = "simulate_zupt"
    check_params(params, ZuptParams, who)
    tr = truth_arrays(truth, ("v_EB_E", "omega_EB_B"), who)
    t = tr["t"]
    ts = stamps(t_stamp, t, who)
    still = np.linalg.norm(tr["v_EB_E"], axis=-1) < params.speed_threshold
    if params.rate_threshold is not None:
        still &= np.linalg.norm(tr["omega_EB_B"], axis=-1) < params.rate_threshold
    # candidates that are not standstill are never output, whatever the invalid policy
    m = int(still.sum())
    return output(
        params,
        "zupt",
        t[still],
        ts[still],
        {"v_EB_E": np.zeros((m, 3))},
        np.ones(m, bool),
        errors={"v_EB_E": -tr["v_EB_E"][still]},
        sigma=rows(params.sigma, m, 3),
    )


KIND = SensorKind(
    "zupt",
    "zero-velocity update: v_EB_E (normally all zero) at standstill epochs",
    required=(FieldSpec("v_EB_E", (3,)),),
    measurement=("v_EB_E",),
    params=ZuptParams,
    simulate=simulate_zupt,
    model="navlab.estimation.models.zupt:Zupt",
)
