"""Magnetic (or gyro) compass, kind ``compass``: yaw of ``R_NS`` after declination correction.

Simulator: white + Gauss–Markov + random-constant bias. Model:
:class:`navlab.estimation.models.heading.Compass`. Text importer: ``heading``,
``sigma_heading``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from navlab.data.fields import FieldSpec
from navlab.rotations import R2zyx
from navlab.sensors import SensorKind
from navlab.sensors.base import (
    R_NB,
    RngFactory,
    SensorOutput,
    SensorParams,
    check_params,
    constant,
    factory,
    gauss_markov,
    output,
    quantity,
    stamps,
    truth_arrays,
    white,
    wrap_angle,
)

__all__ = [
    "KIND",
    "CompassParams",
    "simulate_compass",
]


@dataclass(frozen=True, kw_only=True, eq=False)
class CompassParams(SensorParams):
    """Magnetic compass: yaw of ``R_NS`` + white σ ``sigma`` [rad] + Gauss–Markov
    (``gm_sigma`` [rad], ``gm_tau`` [s]) + random-constant bias (``bias_sigma`` [rad], e.g. a
    declination error); wrapped to (−π, π]."""

    name: str = "compass"
    sigma: float = quantity(0.01, "angle")
    gm_sigma: float = quantity(0.0, "angle")
    gm_tau: float = quantity(600.0, "time")
    bias_sigma: float = quantity(0.0, "angle")

    def _validate(self) -> None:
        self._scalars("sigma", "bias_sigma", "gm_sigma", nonneg=True)
        self._scalars("gm_tau", positive=True)


def simulate_compass(
    truth: Any, params: CompassParams, rng: int | RngFactory, t_stamp: ArrayLike | None = None
) -> SensorOutput:
    """Magnetic heading: yaw of ``R_NS = R_NB R_BS`` + white + Gauss–Markov, wrapped (−π, π].

    Kind ``compass``, field ``heading`` [rad]; ``sigma`` (N,1) (white part). Sub-streams
    ``white``, ``gauss_markov``, ``bias``. N is the north-east-down frame at B.
    """
    who = "simulate_compass"
    check_params(params, CompassParams, who)
    tr = truth_arrays(truth, ("n_EB_E", "R_EB"), who)
    t = tr["t"]
    n = t.size
    ts = stamps(t_stamp, t, who)
    rf = factory(rng, params.name)
    yaw = R2zyx(R_NB(tr) @ params.R_BS)[0]
    w = white(params.sigma, t, rf("white"), 1)[:, 0]
    g = gauss_markov(params.gm_sigma, params.gm_tau, t, rf("gauss_markov"), 1)[:, 0]
    b = float(constant(params.bias_sigma, rf("bias"), 1)[0])
    h = wrap_angle(yaw + b + w + g)
    return output(
        params,
        "compass",
        t,
        ts,
        {"heading": h},
        np.ones(n, bool),
        errors={"heading": wrap_angle(h - yaw), "white": w, "gauss_markov": g},
        constants={"bias": np.array(b)},
        sigma=np.full((n, 1), params.sigma),
    )


KIND = SensorKind(
    "compass",
    "magnetic/gyro compass heading: yaw of R_NS (after declination correction)",
    required=(FieldSpec("heading", nan_ok=True),),
    measurement=("heading",),
    params=CompassParams,
    simulate=simulate_compass,
    model="navlab.estimation.models.heading:Compass",
    import_fields={"heading": 1, "sigma_heading": 1, "quality": 1},
    import_required=(("heading",),),
    truth_keys={"bias": "bias"},
)
