"""ECEF → geodetic and ``delta`` for 10⁶ points: navlab vs the ``nvector`` package."""

from __future__ import annotations

import numpy as np
import nvector as ref_nv

from harness import Row, compare
from navlab import nvector as nv

N = 1_000_000


def _points(seed: int = 0):
    rng = np.random.default_rng(seed)
    lat = rng.uniform(-np.pi / 2, np.pi / 2, N)
    lon = rng.uniform(-np.pi, np.pi, N)
    h = rng.uniform(-11e3, 1e5, N)
    return lat, lon, h


def run() -> list[Row]:
    R_Ee = ref_nv.E_rotation("e")  # z to the North Pole, as navlab
    lat, lon, h = _points()
    n_E = nv.lat_lon2n_E(lat, lon)
    p_E = nv.n_EB_E2p_EB_E(n_E, -h)
    p_T = np.ascontiguousarray(p_E.T)  # the package wants (3, N)

    n1, z1 = nv.p_EB_E2n_EB_E(p_E)
    n2, z2 = ref_nv.p_EB_E2n_EB_E(p_T, R_Ee=R_Ee)
    err_nl = np.max(np.linalg.norm(nv.n_EB_E2p_EB_E(n1, z1) - p_E, axis=-1))
    err_ref = np.max(np.linalg.norm(nv.n_EB_E2p_EB_E(n2.T, z2.ravel()) - p_E, axis=-1))
    rows = [
        compare(
            "p_EB_E2n_EB_E, 1e6 points",
            lambda: nv.p_EB_E2n_EB_E(p_E),
            "nvector.p_EB_E2n_EB_E",
            lambda: ref_nv.p_EB_E2n_EB_E(p_T, R_Ee=R_Ee),
            repeat=3,
            max_err_navlab_m=f"{err_nl:.1e}",
            max_err_nvector_m=f"{err_ref:.1e}",
        )
    ]

    n_B = nv.lat_lon2n_E(lat[::-1], lon[::-1])
    n_A_T, n_B_T = np.ascontiguousarray(n_E.T), np.ascontiguousarray(n_B.T)
    d1 = nv.delta(n_E, n_B, 0.0, 0.0).p_AB_N
    d2 = ref_nv.n_EA_E_and_n_EB_E2p_AB_N(n_A_T, n_B_T, 0.0, 0.0, R_Ee=R_Ee).T
    rows.append(
        compare(
            "delta (p_AB_N), 1e6 pairs",
            lambda: nv.delta(n_E, n_B, 0.0, 0.0),
            "nvector.n_EA_E_and_n_EB_E2p_AB_N",
            lambda: ref_nv.n_EA_E_and_n_EB_E2p_AB_N(n_A_T, n_B_T, 0.0, 0.0, R_Ee=R_Ee),
            repeat=3,
            max_diff_m=f"{np.max(np.abs(d1 - d2)):.1e}",
        )
    )
    return rows
