"""USBL position fix, kind ``usbl``: the vehicle transponder's position in ECEF, from a ship.

Simulator: white NED noise whose σ grows with the slant range, plus Gauss–Markov. Model:
:class:`navlab.estimation.models.position_fix.PositionFix`.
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
    Array,
    RngFactory,
    SensorOutput,
    SensorParams,
    check_params,
    cov_N_to_E,
    factory,
    gauss_markov,
    mv,
    output,
    quantity,
    sensor_position,
    stamps,
    truth_arrays,
    white,
)

__all__ = [
    "KIND",
    "UsblParams",
    "simulate_usbl",
]


@dataclass(frozen=True, kw_only=True, eq=False)
class UsblParams(SensorParams):
    """USBL fix of the vehicle transponder S from a surface ship.

    ``ship``: ``(lat, lon)`` [rad] of a stationary ship, or a callable ``t (N,) -> n_EShip_E
    (N,3)``; ``ship_depth`` depth of the ship's transducer below the ellipsoid [m]. σ grows with
    the slant range r: ``σ_h = √(sigma0_h² + (k_h·r)²)`` (north and east), ``σ_v = √(sigma0_v² +
    (k_v·r)²)`` (down) [m]; white NED noise with these σ, plus an optional Gauss–Markov
    (``gm_sigma_N`` (3,) [m], ``gm_tau`` [s]). Reported covariance: ``R_EN diag(σ²) R_NE`` times
    ``report_factor²``."""

    name: str = "usbl"
    ship: Any = quantity((0.0, 0.0), "angle")
    ship_depth: float = quantity(0.0, "length")
    sigma0_h: float = quantity(0.1, "length")
    k_h: float = quantity(0.002, "ratio")
    sigma0_v: float = quantity(0.1, "length")
    k_v: float = quantity(0.002, "ratio")
    gm_sigma_N: Any = quantity((0.0, 0.0, 0.0), "length")
    gm_tau: float = quantity(60.0, "time")
    report_factor: float = quantity(1.0, "ratio")

    def _validate(self) -> None:
        if not callable(self.ship):
            a = np.asarray(self.ship, dtype=float)
            if a.shape != (2,) or not np.all(np.isfinite(a)):
                raise ValueError(
                    f"{self._q('ship')} must be (lat, lon) [rad] or a callable, got {self.ship!r}"
                )
            self._set("ship", (float(a[0]), float(a[1])))
        self._scalars("ship_depth")
        self._scalars("sigma0_h", "k_h", "sigma0_v", "k_v", "report_factor", nonneg=True)
        self._vectors("gm_sigma_N", nonneg=True)
        self._scalars("gm_tau", positive=True)

    def ship_n_E(self, t: Array) -> Array:
        """n-vector of the ship (N, 3) at times ``t``."""
        if callable(self.ship):
            n = np.asarray(self.ship(t), dtype=float)
            n = np.broadcast_to(n, (t.size, 3))
            if not np.all(np.isfinite(n)):
                raise ValueError(f"{self._q('ship')}: the callable returned non-finite n-vectors")
            return nv.unit(n)
        return np.broadcast_to(nv.lat_lon2n_E(*self.ship), (t.size, 3))


def simulate_usbl(
    truth: Any, params: UsblParams, rng: int | RngFactory, t_stamp: ArrayLike | None = None
) -> SensorOutput:
    """USBL position of the transponder S, ``p_ES_E`` + NED errors with slant-range-dependent σ.

    Kind ``usbl``, field ``p_ES_E`` (the transponder position, ECEF) [m]; ``cov`` (N,3,3) in E
    (white part, × ``report_factor²``). ``true_errors`` also holds ``slant_range`` (N,) [m].
    Sub-streams ``white``, ``gauss_markov``.
    """
    who = "simulate_usbl"
    check_params(params, UsblParams, who)
    tr = truth_arrays(truth, ("p_EB_E", "R_EB"), who)
    t = tr["t"]
    n = t.size
    ts = stamps(t_stamp, t, who)
    rf = factory(rng, params.name)
    p_ES_E = sensor_position(tr, params.p_BS_B)
    p_EShip_E = nv.n_EB_E2p_EB_E(params.ship_n_E(t), params.ship_depth)
    r = np.linalg.norm(p_ES_E - p_EShip_E, axis=-1)
    s_h = np.hypot(params.sigma0_h, params.k_h * r)
    s_v = np.hypot(params.sigma0_v, params.k_v * r)
    sig_N = np.stack([s_h, s_h, s_v], axis=-1)
    n_ES_E, _ = nv.p_EB_E2n_EB_E(p_ES_E)
    R_EN = nv.n_E2R_EN(n_ES_E)
    e_w = sig_N * white(1.0, t, rf("white"), 3)
    e_gm = gauss_markov(params.gm_sigma_N, params.gm_tau, t, rf("gauss_markov"), 3)
    err_E = mv(R_EN, e_w + e_gm)
    return output(
        params,
        "usbl",
        t,
        ts,
        {"p_ES_E": p_ES_E + err_E},
        np.ones(n, bool),
        errors={"p_ES_E": err_E, "white_N": e_w, "gauss_markov_N": e_gm, "slant_range": r},
        cov=cov_N_to_E(R_EN, sig_N * params.report_factor),
    )


KIND = SensorKind(
    "usbl",
    "USBL/LBL position fix of the vehicle transponder, p_ES_E in ECEF",
    required=(FieldSpec("p_ES_E", (3,), nan_ok=True),),
    measurement=("p_ES_E",),
    params=UsblParams,
    simulate=simulate_usbl,
    model="navlab.estimation.models.position_fix:PositionFix",
    position_fix=True,
    truth_keys={"bias": "gauss_markov_N"},  # the model's optional N-E-D error block
    renamed={"p_EB_E": "p_ES_E"},
)
