"""``navlab demo``: the built-in demonstration — n-vector examples, then the whole chain
(simulate → process → smooth → export → report) on a shipped scenario."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
from rich.console import Console
from rich.markup import escape
from rich.table import Table

from navlab import nvector as nv
from navlab.earth import WGS72
from navlab.rotations import zyx2R


def nvector_examples() -> list[tuple[str, str]]:
    """Gade's ten n-vector examples, solved by navlab; returns (example, answer) rows."""
    r = np.deg2rad
    rows: list[tuple[str, str]] = []

    nA, nB = nv.lat_lon2n_E(r(1), r(2)), nv.lat_lon2n_E(r(4), r(5))
    d = nv.delta(nA, nB, z_EA=3, z_EB=6)
    rows.append(
        (
            "1 A and B to delta",
            f"p_AB_N = {np.array2string(d.p_AB_N, precision=8)} m, "
            f"azimuth {np.rad2deg(d.azimuth):.8f}°",
        )
    )

    n_EB_E, z_EB = nv.unit([1, 2, 3]), -400.0
    p_BC_B = np.array([3000.0, 2000.0, 100.0])
    p_BC_E = nv.n_E2R_EN(n_EB_E) @ zyx2R(r(10), r(20), r(30)) @ p_BC_B
    nC, zC = nv.n_EA_E_and_p_AB_E2n_EB_E(n_EB_E, p_BC_E, z_EB, a=WGS72.a, f=WGS72.f)
    lat, lon = np.rad2deg(nv.n_E2lat_lon(nC))
    rows.append(("2 B and delta to C (WGS-72)", f"lat {lat:.8f}°, lon {lon:.8f}°, h {-zC:.8f} m"))

    n, z = nv.p_EB_E2n_EB_E(6371e3 * np.array([0.9, -1.0, 1.1]))
    lat, lon = np.rad2deg(nv.n_E2lat_lon(n))
    rows.append(("3 ECEF to n-vector", f"lat {lat:.8f}°, lon {lon:.8f}°, h {-z:.8f} m"))

    p = nv.n_EB_E2p_EB_E(nv.lat_lon2n_E(r(1), r(2)), depth=-3.0)
    rows.append(("4 n-vector to ECEF", f"p_EB_E = {np.array2string(p, precision=8)} m"))

    nA, nB = nv.lat_lon2n_E(r(88), r(0)), nv.lat_lon2n_E(r(89), r(-170))
    rows.append(
        (
            "5 surface distance",
            f"great circle {nv.great_circle_distance(nA, nB) / 1e3:.6f} km, "
            f"Euclidean {nv.euclidean_distance(nA, nB) / 1e3:.6f} km",
        )
    )

    n = nv.interpolate(16.0, 10.0, nv.lat_lon2n_E(r(89), r(0)), 20.0, nv.lat_lon2n_E(r(89), r(180)))
    lat, lon = np.rad2deg(nv.n_E2lat_lon(n))
    rows.append(("6 interpolated position", f"lat {lat:.8f}°, lon {lon:.8f}°"))

    pts = nv.lat_lon2n_E(r([90, 60, 50]), r([0, 10, -20]))
    rows.append(
        (
            "7 mean position",
            f"n_EM_E = {np.array2string(nv.mean_horizontal_position(pts), precision=8)}",
        )
    )

    n = nv.destination(nv.lat_lon2n_E(r(80), r(-90)), r(200), 1000.0)
    lat, lon = np.rad2deg(nv.n_E2lat_lon(n))
    rows.append(("8 A and azimuth/distance to B", f"lat {lat:.8f}°, lon {lon:.8f}°"))

    pts = [nv.lat_lon2n_E(r(a), r(b)) for a, b in [(10, 20), (30, 40), (50, 60), (70, 80)]]
    lat, lon = np.rad2deg(nv.n_E2lat_lon(nv.intersection(*pts)))
    rows.append(("9 intersection of two paths", f"lat {lat:.8f}°, lon {lon:.8f}°"))

    a1, a2, b = (nv.lat_lon2n_E(r(a), r(c)) for a, c in [(0, 0), (10, 0), (1, 0.1)])
    rows.append(
        (
            "10 cross-track distance",
            f"{nv.cross_track_distance(a1, a2, b):.8f} m (great circle), "
            f"{nv.cross_track_distance(a1, a2, b, method='euclidean'):.8f} m (Euclidean)",
        )
    )
    return rows


def kernels_compiled() -> bool:
    """Whether numba's cache (``NUMBA_CACHE_DIR``) holds the filter's propagation kernel — a
    hint only (a changed source recompiles), used to say that a first run compiles."""
    import os

    cache = Path(os.environ.get("NUMBA_CACHE_DIR", ""))
    return cache.is_dir() and any(cache.rglob("*propagate_interval*.nbi"))


def run_demo(console: Console | None = None, outdir: str | Path = "navlab-demo") -> Path:
    """The whole chain on the shipped ``demo_auv`` scenario (an AUV survey with two USBL
    outages): simulate → process (filter + smoother) → export → report, then print the actual
    error against the predicted σ, all written into ``outdir``. Returns the report's path."""
    from navlab.data import write_dataset
    from navlab.export import export_csv, write_kml
    from navlab.outputs import check_outputs
    from navlab.processing.config import load_config
    from navlab.processing.pipeline import run_estimator
    from navlab.report import make_report
    from navlab.report.text import print_summary
    from navlab.sim.run import simulate
    from navlab.sim.scenario import load_scenario

    out = Path(outdir)
    check_outputs(dirs={"demo folder": out, "demo report": out / "report"},
                  files={n: out / n for n in ("demo_auv.h5", "demo_auv_result.h5",
                                              "demo_auv_smoother.csv", "demo_auv_smoother.kml")})
    console = console or Console()
    table = Table(title="navlab: Gade's ten n-vector examples")
    table.add_column("example")
    table.add_column("navlab's answer")
    for name, answer in nvector_examples():
        table.add_row(escape(name), escape(answer))
    console.print(table)

    out.mkdir(parents=True, exist_ok=True)
    tic = time.perf_counter()
    with console.status("simulating the demo_auv scenario ..."):
        scn, text = load_scenario("demo_auv")
        sim = simulate(scn, text)
        write_dataset(out / "demo_auv.h5", sim.dataset)
    console.print(escape(
        f"simulated {sim.trajectory.duration:.0f} s of {scn.description!r} → {out / 'demo_auv.h5'}"
    ))
    cfg_path = Path(__file__).resolve().parent / "configs" / "demo_auv.yaml"
    cfg, cfg_text = load_config(cfg_path)
    cfg = cfg.model_copy(
        update={
            "outputs": cfg.outputs.model_copy(update={"result": "demo_auv_result.h5", "csv": None})
        }
    )
    note = "" if kernels_compiled() else (
        " (the first run compiles navlab's kernels once: about 2 minutes)")
    with console.status(f"estimating: strapdown INS + Kalman filter + optimal smoother{note} ..."):
        result = run_estimator(cfg, cfg_text, base_dir=out)
    export_csv(result, out / "demo_auv_smoother.csv", solution="smoother")
    write_kml(result.solution("smoother"), out / "demo_auv_smoother.kml")
    with console.status("writing the report ..."):
        rep = make_report(result, out / "report", dataset=sim.dataset)
    print_summary(result, sim.dataset.truth, console=console)
    console.print(escape(
        f"done in {time.perf_counter() - tic:.1f} s. Files in {out}/: dataset, result, "
        f"CSV, KML; report: {rep.index}"
    ))
    return rep.index
