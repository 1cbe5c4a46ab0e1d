"""Terrain navigation over the real Monterey Canyon head grid (issue 12 §2 acceptance).

Reads ``../shared/data/monterey_canyon_dem`` in place (never copied) and skips when it is
absent. Default tier: the three files of the grid (GeoTIFF tiles, CF NetCDF, XYZ text) give the
same depths at the same latitude/longitude. ``slow``: the 2-hour terrain-following lawn-mower
(tactical IMU + DVL + depth + altimeter, no fix after the start) in 50 seeded runs: free
DVL-INS error at the end, terrain-aided error throughout, NEES of the aided filter, the PMF's
own NEES where the terrain is flat. The figures are written to ``$NAVLAB_TERRAIN_OUT``
(default: a temporary folder) before anything is asserted; ``docs/terrain.md`` holds them.
``$NAVLAB_TERRAIN_RUNS``: a folder keeping each finished run (a stopped study resumes there).
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
DEM = ROOT.parent / "shared" / "data" / "monterey_canyon_dem"
NC = DEM / "monterey_canyon_dem.nc"

needs_dem = pytest.mark.skipif(
    not NC.is_file(), reason=f"the Monterey grid is not here ({DEM}): real-data test skipped")


@needs_dem
def test_three_files_give_the_same_depths():
    from navlab.terrain.maps import read_map

    tif = read_map(DEM / "original", pixel_is="corner")  # the README: x = x0 + col·sx
    nc = read_map(NC)
    xyz = read_map(DEM / "monterey_canyon_dem_xyz.csv")
    assert tif.depth.shape == nc.depth.shape == xyz.depth.shape == (227, 227)
    assert tif.crs == "EPSG:3857" and nc.crs == xyz.crs == "EPSG:4326"
    # row 0 is the south edge: the deep canyon mouth is in the south-west
    la, lo = nc.nodes_latlon()
    assert la[0, 0] < la[-1, 0] and nc.depth[0, 0] > 150 and nc.depth[-1, -1] < 40
    inner = (slice(1, -1), slice(1, -1))
    d_tif = tif.depth_at(la[inner].ravel(), lo[inner].ravel())
    np.testing.assert_allclose(d_tif, nc.depth[inner].ravel(), atol=0.01)
    rng = np.random.default_rng(5)
    lat = rng.uniform(la[1, 0], la[-2, 0], 5000)
    lon = rng.uniform(lo[0, 1], lo[0, -2], 5000)
    a, b, c = tif.depth_at(lat, lon), nc.depth_at(lat, lon), xyz.depth_at(lat, lon)
    assert np.max(np.abs(a - b)) < 0.01 and np.max(np.abs(b - c)) < 0.002
    assert 13.0 < b.min() and b.max() < 224.0


def _out() -> Path:
    p = Path(os.environ.get("NAVLAB_TERRAIN_OUT", "") or
             Path(os.environ.get("TMPDIR", "/tmp")) / "navlab_terrain_monterey")
    p.mkdir(parents=True, exist_ok=True)
    return p


@needs_dem
@pytest.mark.slow
def test_monterey_two_hour_mission_monte_carlo():
    from navlab.terrain.aided import (
        MONTEREY_FOLLOW,
        flat_terrain_summary,
        monte_carlo,
        monterey_mission,
        summary,
    )
    from navlab.terrain.fixes import TerrainOptions

    sc, cfg = monterey_mission()
    runs = monte_carlo(sc, cfg, str(NC), "altimeter", TerrainOptions(decimate=2),
                       seeds=range(1000, 1050), workers=int(os.environ.get("NAVLAB_WORKERS", 1)),
                       follow=MONTEREY_FOLLOW,
                       save_dir=os.environ.get("NAVLAB_TERRAIN_RUNS") or None)
    s = summary(runs)
    s["pmf_flat"] = flat_terrain_summary(runs, sc, str(NC), MONTEREY_FOLLOW)[0]
    out = _out()
    (out / "summary.json").write_text(json.dumps(s, indent=1))
    r0 = runs[0]
    np.savez_compressed(out / "run0.npz", t=r0.t, filter=r0.err_ned["filter"],
                        free=r0.err_ned["free"], pmf_t=r0.pmf_t, pmf_err=r0.pmf_err,
                        pmf_P=r0.pmf_P, pmf_slope=r0.pmf_slope,
                        h_aided=np.stack([np.hypot(r.err_ned["filter"][:, 0],
                                                   r.err_ned["filter"][:, 1]) for r in runs]),
                        h_free=np.stack([np.hypot(r.err_ned["free"][:, 0],
                                                  r.err_ned["free"][:, 1]) for r in runs]),
                        nees=np.stack([r.nees["filter"] for r in runs]).mean(axis=0))
    print(json.dumps(s, indent=1))
    assert s["filter"]["horizontal_max"] <= 10.0
    assert min(s["filter"]["inside_fraction"]) >= 0.9
    hi = s["pmf"]["bounds_2dof"][1]
    assert s["pmf_flat"]["mean_nees_2dof_flat"] <= hi
    assert s["pmf_flat"]["median_sigma_flat"] > s["pmf_flat"]["median_sigma_rough"]
