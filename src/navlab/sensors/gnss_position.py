"""GNSS antenna position, kind ``gnss_position``: the antenna position in ECEF.

Simulator: white + Gauss–Markov NED errors at the antenna, covariance of the white part.
Model: :class:`navlab.estimation.models.gnss.GnssPosition`. Text importer: geodetic
``lat``/``lon``/``height`` or ECEF ``p_ES_E``, σ in NED or E, optionally the velocity columns
(a second stream ``<name>_velocity`` of kind ``gnss_velocity``).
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
from navlab.sensors.gnss_velocity import IMPORT_VELOCITY, RENAMED_VELOCITY, import_velocity

__all__ = [
    "KIND",
    "GnssPositionParams",
    "import_position",
    "simulate_gnss_position",
]


@dataclass(frozen=True, kw_only=True, eq=False)
class GnssPositionParams(SensorParams):
    """GNSS antenna position: white NED noise σ ``sigma_N`` (3,) [m] + first-order Gauss–Markov
    (``gm_sigma_N`` (3,) [m], ``gm_tau`` [s]). The reported covariance is the white part,
    ``R_EN diag(σ²) R_NE``, with σ multiplied by ``report_factor`` (≥ 0; > 1 inflates);
    ``quality`` is the fix flag of valid samples (e.g. 1 = fix)."""

    name: str = "gnss"
    sigma_N: Any = quantity((1.0, 1.0, 2.0), "length")
    gm_sigma_N: Any = quantity((0.0, 0.0, 0.0), "length")
    gm_tau: float = quantity(300.0, "time")
    report_factor: float = quantity(1.0, "ratio")
    quality: int = 1

    def _validate(self) -> None:
        self._vectors("sigma_N", "gm_sigma_N", nonneg=True)
        self._scalars("gm_tau", positive=True)
        self._scalars("report_factor", nonneg=True)
        if not isinstance(self.quality, int | np.integer) or self.quality < 1:
            raise ValueError(f"{self._q('quality')} must be an integer ≥ 1, got {self.quality!r}")


def simulate_gnss_position(
    truth: Any, params: GnssPositionParams, rng: int | RngFactory, t_stamp: ArrayLike | None = None
) -> SensorOutput:
    """GNSS antenna position ``p_ES_E = p_EB_E + R_EB p_BS_B`` + NED errors (white + GM).

    Kind ``gnss_position``, field ``p_ES_E`` (the antenna position, ECEF) [m]; ``cov`` (N,3,3)
    in E of the white part (× ``report_factor²``). Sub-streams ``white``, ``gauss_markov``.
    """
    who = "simulate_gnss_position"
    check_params(params, GnssPositionParams, who)
    tr = truth_arrays(truth, ("p_EB_E", "R_EB"), who)
    t = tr["t"]
    ts = stamps(t_stamp, t, who)
    rf = factory(rng, params.name)
    p_ES_E = sensor_position(tr, params.p_BS_B)
    n_ES_E, _ = nv.p_EB_E2n_EB_E(p_ES_E)
    R_EN = nv.n_E2R_EN(n_ES_E)
    e_w = white(params.sigma_N, t, rf("white"), 3)
    e_gm = gauss_markov(params.gm_sigma_N, params.gm_tau, t, rf("gauss_markov"), 3)
    err_E = mv(R_EN, e_w + e_gm)
    cov = cov_N_to_E(R_EN, params.sigma_N * params.report_factor)
    return output(
        params,
        "gnss_position",
        t,
        ts,
        {"p_ES_E": p_ES_E + err_E},
        np.ones(t.size, bool),
        errors={"p_ES_E": err_E, "white_N": e_w, "gauss_markov_N": e_gm},
        cov=cov,
        quality=int(params.quality),
    )


def import_position(src: Any) -> dict[str, Any]:
    """Text-importer conversion: the position stream (and ``<name>_velocity`` when the file
    has velocity columns). ``src``: :class:`navlab.io.text.ImportSource`."""
    from navlab.io.geodetic import R_EN_from_lat_lon, cov_N2E, lat_lon_height2p_EB_E

    geo = src.has("lat") and src.has("lon")
    p_ES_E = (lat_lon_height2p_EB_E(src.get("lat"), src.get("lon"), src.get("height")) if geo
              else src.get("p_ES_E"))
    cache: dict[str, np.ndarray] = {}

    def R_EN() -> np.ndarray:
        if "R_EN" not in cache:
            cache["R_EN"] = (R_EN_from_lat_lon(src.get("lat"), src.get("lon")) if geo
                             else nv.n_E2R_EN(nv.p_EB_E2n_EB_E(p_ES_E)[0]))
        return cache["R_EN"]

    extras = {k: (src.get_int(k) if k == "n_sats" else src.get(k))
              for k in ("n_sats", "hdop", "pdop") if src.has(k)}
    sigma = cov = None
    if src.has("sigma_p_ES_N"):
        s = src.get("sigma_p_ES_N")
        cov = cov_N2E(R_EN(), np.einsum("ni,ij->nij", s**2, np.eye(3)))
    elif src.has("sigma_p_ES_E"):
        sigma = src.get("sigma_p_ES_E")
    out = {src.name: src.stream({"p_ES_E": p_ES_E, **extras}, sigma=sigma, cov=cov)}
    if src.has("v_ES_N") or src.has("v_ES_E"):
        vname = f"{src.name}_velocity"
        out[vname] = import_velocity(src, vname, R_EN)
    return out


KIND = SensorKind(
    "gnss_position",
    "GNSS antenna position p_ES_E in ECEF (antenna at lever arm p_BS_B)",
    required=(FieldSpec("p_ES_E", (3,), nan_ok=True),),
    optional=(FieldSpec("n_sats", dtype="i"), FieldSpec("hdop"), FieldSpec("pdop")),
    measurement=("p_ES_E",),
    params=GnssPositionParams,
    simulate=simulate_gnss_position,
    model="navlab.estimation.models.gnss:GnssPosition",
    import_fields={"lat": 1, "lon": 1, "height": 1, "p_ES_E": 3, "sigma_p_ES_N": 3,
                   "sigma_p_ES_E": 3, **IMPORT_VELOCITY, "hdop": 1, "pdop": 1},
    import_required=(("lat", "lon", "height"), ("p_ES_E",)),
    import_stream=import_position,
    position_fix=True,
    truth_keys={"bias": "gauss_markov_N"},  # the model's optional N-E-D error block
    renamed={"p_EB_E": "p_ES_E", "sigma_p_EB_N": "sigma_p_ES_N", "sigma_p_EB_E": "sigma_p_ES_E",
             **RENAMED_VELOCITY},
)
