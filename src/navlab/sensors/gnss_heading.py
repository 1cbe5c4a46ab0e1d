"""Multi-antenna GNSS heading, kind ``gnss_heading``: yaw of the antenna baseline (S x-axis).

Simulator: white noise (σ given, or per metre of baseline). Model:
:class:`navlab.estimation.models.gnss.GnssHeading`. Text importer: ``heading``,
``sigma_heading``, ``baseline_length``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from navlab.data.fields import FieldSpec
from navlab.sensors import SensorKind
from navlab.sensors.base import (
    R_NB,
    RngFactory,
    SensorOutput,
    SensorParams,
    check_params,
    factory,
    output,
    quantity,
    stamps,
    truth_arrays,
    white,
    wrap_angle,
)

__all__ = [
    "KIND",
    "GnssHeadingParams",
    "simulate_gnss_heading",
]


@dataclass(frozen=True, kw_only=True, eq=False)
class GnssHeadingParams(SensorParams):
    """Multi-antenna GNSS heading of the baseline (S x-axis) in N, ``baseline_length`` [m].

    White noise σ: ``sigma`` [rad], or ``sigma_angle_per_m`` [rad·m] giving
    ``σ = sigma_angle_per_m / baseline_length`` (give exactly one)."""

    name: str = "gnss_heading"
    baseline_length: float = quantity(1.0, "length")
    sigma: float | None = quantity(None, "angle")
    sigma_angle_per_m: float | None = None

    def _validate(self) -> None:
        self._scalars("baseline_length", positive=True)
        if (self.sigma is None) == (self.sigma_angle_per_m is None):
            raise ValueError(
                f"{type(self).__name__}: give exactly one of sigma and sigma_angle_per_m"
            )
        self._scalars("sigma", "sigma_angle_per_m", nonneg=True, optional=True)  # one is None

    @property
    def sigma_heading(self) -> float:
        """The white heading σ [rad]."""
        if self.sigma is not None:
            return float(self.sigma)
        return float(self.sigma_angle_per_m) / float(self.baseline_length)


def simulate_gnss_heading(
    truth: Any, params: GnssHeadingParams, rng: int | RngFactory, t_stamp: ArrayLike | None = None
) -> SensorOutput:
    """Heading of the antenna baseline (S x-axis) in N: ``atan2(x_N[1], x_N[0])`` with
    ``x_N = R_NB R_BS e_x`` (= yaw of ``R_NS``), + white noise, wrapped to (−π, π].

    Kind ``gnss_heading``, fields ``heading`` [rad], ``baseline_length`` [m]; ``sigma`` (N,1).
    Sub-stream ``white``.
    """
    who = "simulate_gnss_heading"
    check_params(params, GnssHeadingParams, who)
    tr = truth_arrays(truth, ("n_EB_E", "R_EB"), who)
    t = tr["t"]
    n = t.size
    ts = stamps(t_stamp, t, who)
    rf = factory(rng, params.name)
    x_N = (R_NB(tr) @ params.R_BS)[:, :, 0]
    hd = np.arctan2(x_N[:, 1], x_N[:, 0])
    sig = params.sigma_heading
    w = white(sig, t, rf("white"), 1)[:, 0]
    h = wrap_angle(hd + w)
    return output(
        params,
        "gnss_heading",
        t,
        ts,
        {"heading": h, "baseline_length": np.full(n, params.baseline_length)},
        np.ones(n, bool),
        errors={"heading": wrap_angle(h - hd), "white": w},
        sigma=np.full((n, 1), sig),
    )


KIND = SensorKind(
    "gnss_heading",
    "heading (yaw of R_NS) from a GNSS antenna baseline along the S x-axis",
    required=(FieldSpec("heading", nan_ok=True),),
    optional=(FieldSpec("baseline_length"),),
    measurement=("heading",),
    params=GnssHeadingParams,
    simulate=simulate_gnss_heading,
    model="navlab.estimation.models.gnss:GnssHeading",
    import_fields={"heading": 1, "sigma_heading": 1, "baseline_length": 1, "quality": 1},
    import_required=(("heading",),),
)
