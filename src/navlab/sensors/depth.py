"""Pressure depth, kind ``depth``: depth of the sensor below the ellipsoid, positive down.

Simulator: scale factor, known and random-constant bias, white noise. Model:
:class:`navlab.estimation.models.depth.Depth`. Text importer: ``depth``, ``sigma_depth``,
``pressure``, ``temperature``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from navlab import nvector as nv
from navlab.data.fields import FieldSpec
from navlab.sensors import SensorKind
from navlab.sensors.base import (
    RngFactory,
    SensorOutput,
    SensorParams,
    check_params,
    constant,
    factory,
    output,
    quantity,
    sensor_position,
    stamps,
    truth_arrays,
    white,
)

__all__ = [
    "KIND",
    "DepthParams",
    "simulate_depth",
]


@dataclass(frozen=True, kw_only=True, eq=False)
class DepthParams(SensorParams):
    """Pressure depth of S: ``(1 + s) z_ES + b + w``; ``sigma`` white [m], ``bias_sigma``
    random-constant bias [m], ``bias`` known constant bias [m], ``scale_sigma``
    random-constant scale factor [1]."""

    name: str = "depth"
    sigma: float = quantity(0.05, "length")
    bias_sigma: float = quantity(0.0, "length")
    bias: float = quantity(0.0, "length")
    scale_sigma: float = quantity(0.0, "ratio")

    def _validate(self) -> None:
        self._scalars("sigma", "bias_sigma", "scale_sigma", nonneg=True)
        self._scalars("bias")


def simulate_depth(
    truth: Any, params: DepthParams, rng: int | RngFactory, t_stamp: ArrayLike | None = None
) -> SensorOutput:
    """Pressure depth of S, ``(1 + s) z_ES + bias + b + w``; ``z_ES`` is the exact n-vector depth
    of ``p_ES_E`` (≈ ``z_EB + [R_NB p_BS_B]_down``).

    Kind ``depth``, field ``depth`` [m]; ``sigma`` (N,1). Sub-streams ``white``, ``bias``,
    ``scale_factor``.
    """
    who = "simulate_depth"
    check_params(params, DepthParams, who)
    tr = truth_arrays(truth, ("p_EB_E", "R_EB"), who)
    t = tr["t"]
    n = t.size
    ts = stamps(t_stamp, t, who)
    rf = factory(rng, params.name)
    _, z_ES = nv.p_EB_E2n_EB_E(sensor_position(tr, params.p_BS_B))
    z_ES = np.asarray(z_ES, dtype=float).reshape(n)
    w = white(params.sigma, t, rf("white"), 1)[:, 0]
    b = float(constant(params.bias_sigma, rf("bias"), 1)[0])
    s = float(constant(params.scale_sigma, rf("scale_factor"), 1)[0])
    d = (1.0 + s) * z_ES + params.bias + b + w
    return output(
        params,
        "depth",
        t,
        ts,
        {"depth": d},
        np.ones(n, bool),
        errors={"depth": d - z_ES, "white": w},
        constants={"bias": np.array(params.bias + b), "scale_factor": np.array(s)},
        sigma=np.full((n, 1), params.sigma),
    )


KIND = SensorKind(
    "depth",
    "pressure depth of the sensor below the ellipsoid/sea surface, positive down",
    required=(FieldSpec("depth", nan_ok=True),),
    optional=(FieldSpec("pressure", nan_ok=True), FieldSpec("temperature")),
    measurement=("depth",),
    params=DepthParams,
    simulate=simulate_depth,
    model="navlab.estimation.models.depth:Depth",
    import_fields={"depth": 1, "sigma_depth": 1, "pressure": 1, "temperature": 1, "quality": 1},
    import_required=(("depth",),),
    truth_keys={"bias": "bias", "scale": "scale_factor"},
)
