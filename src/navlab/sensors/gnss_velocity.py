"""GNSS antenna velocity, kind ``gnss_velocity``: the antenna's velocity relative to E, in E.

Simulator: white NED noise at the antenna. Model:
:class:`navlab.estimation.models.gnss.GnssVelocity`. Text importer: ``v_ES_E``, or ``v_ES_N``
with ``lat``/``lon``; σ in NED or E.
"""

from __future__ import annotations

from collections.abc import Callable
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
    cov_N_to_E,
    factory,
    mv,
    output,
    quantity,
    sensor_position,
    sensor_velocity,
    stamps,
    truth_arrays,
    white,
)

__all__ = [
    "IMPORT_VELOCITY",
    "KIND",
    "RENAMED_VELOCITY",
    "GnssVelocityParams",
    "import_velocity",
    "simulate_gnss_velocity",
]


@dataclass(frozen=True, kw_only=True, eq=False)
class GnssVelocityParams(SensorParams):
    """GNSS antenna velocity v_ES_E: white NED noise σ ``sigma_N`` (3,) [m/s]; the reported
    covariance is ``R_EN diag(σ²) R_NE`` with σ multiplied by ``report_factor``."""

    name: str = "gnss_velocity"
    sigma_N: Any = quantity((0.05, 0.05, 0.1), "velocity")
    report_factor: float = quantity(1.0, "ratio")

    def _validate(self) -> None:
        self._vectors("sigma_N", nonneg=True)
        self._scalars("report_factor", nonneg=True)


def simulate_gnss_velocity(
    truth: Any, params: GnssVelocityParams, rng: int | RngFactory, t_stamp: ArrayLike | None = None
) -> SensorOutput:
    """GNSS antenna velocity ``v_ES_E = v_EB_E + R_EB (ω_EB_B × p_BS_B)`` + white NED noise.

    Kind ``gnss_velocity``, field ``v_ES_E`` (the antenna's velocity, in E) [m/s]; ``cov``
    (N,3,3) in E. Sub-stream ``white``.
    """
    who = "simulate_gnss_velocity"
    check_params(params, GnssVelocityParams, who)
    tr = truth_arrays(truth, ("p_EB_E", "R_EB", "v_EB_E", "omega_EB_B"), who)
    t = tr["t"]
    ts = stamps(t_stamp, t, who)
    rf = factory(rng, params.name)
    v_ES_E = sensor_velocity(tr, params.p_BS_B)
    n_ES_E, _ = nv.p_EB_E2n_EB_E(sensor_position(tr, params.p_BS_B))
    R_EN = nv.n_E2R_EN(n_ES_E)
    e_w = white(params.sigma_N, t, rf("white"), 3)
    err_E = mv(R_EN, e_w)
    cov = cov_N_to_E(R_EN, params.sigma_N * params.report_factor)
    return output(
        params,
        "gnss_velocity",
        t,
        ts,
        {"v_ES_E": v_ES_E + err_E},
        np.ones(t.size, bool),
        errors={"v_ES_E": err_E, "white_N": e_w},
        cov=cov,
    )


#: the velocity source fields (also of a ``gnss_position`` file with velocity columns)
IMPORT_VELOCITY = {"v_ES_N": 3, "v_ES_E": 3, "sigma_v_ES_N": 3, "sigma_v_ES_E": 3,
                   "n_sats": 1, "quality": 1}

#: former source-field names (format version 1): the velocity is the antenna S's, not B's
RENAMED_VELOCITY = {"v_EB_E": "v_ES_E", "v_EB_N": "v_ES_N", "sigma_v_EB_N": "sigma_v_ES_N",
                    "sigma_v_EB_E": "sigma_v_ES_E"}


def import_velocity(src: Any, name: str, R_EN: Callable[[], np.ndarray]) -> Any:
    """The velocity stream ``name`` of a text source; ``R_EN()`` (N,3,3) rotates NED
    velocities and σ to E."""
    from navlab.io.geodetic import cov_N2E, vec_N2E

    v = vec_N2E(R_EN(), src.get("v_ES_N")) if src.has("v_ES_N") else src.get("v_ES_E")
    sigma = cov = None
    if src.has("sigma_v_ES_N"):
        s = src.get("sigma_v_ES_N")
        cov = cov_N2E(R_EN(), np.einsum("ni,ij->nij", s**2, np.eye(3)))
    elif src.has("sigma_v_ES_E"):
        sigma = src.get("sigma_v_ES_E")
    vx = {"n_sats": src.get_int("n_sats")} if src.has("n_sats") else {}
    return src.stream({"v_ES_E": v, **vx}, name=name, kind="gnss_velocity", sigma=sigma,
                      cov=cov)


def _import(src: Any) -> dict[str, Any]:
    """Text-importer conversion of a ``gnss_velocity`` file."""
    from navlab.io.geodetic import R_EN_from_lat_lon

    def R_EN() -> np.ndarray:
        return R_EN_from_lat_lon(src.get("lat"), src.get("lon"))

    return {src.name: import_velocity(src, src.name, R_EN)}


KIND = SensorKind(
    "gnss_velocity",
    "GNSS antenna velocity v_ES_E relative to E, decomposed in E",
    required=(FieldSpec("v_ES_E", (3,), nan_ok=True),),
    optional=(FieldSpec("n_sats", dtype="i"),),
    measurement=("v_ES_E",),
    params=GnssVelocityParams,
    simulate=simulate_gnss_velocity,
    model="navlab.estimation.models.gnss:GnssVelocity",
    import_fields={"lat": 1, "lon": 1, **IMPORT_VELOCITY},
    import_required=(("v_ES_E",), ("v_ES_N", "lat", "lon")),
    import_stream=_import,
    renamed=RENAMED_VELOCITY,
)
