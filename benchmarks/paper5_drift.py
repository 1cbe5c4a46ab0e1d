"""Paper V (Jalving, Gade, Hagen & Vestgård 2004) §2.2.2–2.2.3 by covariance analysis: the
position error drift of a DVL-aided INS (1 nmi/h IMU, 1200 kHz DVL "±0.2 % o.s. ± 1 mm/s",
45° latitude, 2 m/s) without position fixes, on a straight line and on a lawn-mower pattern
with 1 km lines — Table 3: along/across track 0.11 % / 0.03 % of the distance travelled on the
straight line, 0.01 % / 0.001 % on the lawn mower; "along track position error drift was in
the order of 8 m/hour while cross track position error drift was in the order of 2.5 m/hour".

    python benchmarks/paper5_drift.py            # both cases: docs/paper5.md's table and figure

No Monte Carlo: :func:`navlab.planning.covariance.covariance_analysis` gives the filter's σ
along the noise-free truth. The sensor budget (docs/paper5.md): the shipped ``paper4_dvl_gap``
scenario's 1 nmi/h IMU (preset ``navigation``: gyro bias 0.005°/h, accelerometer 30 µg, Paper V
Table 1) and its DVL's 0.2 % scale factor and 1 mm/s bias per axis as first-order Gauss–Markov
processes (τ 30 min — Paper V: "the actual scale factor error is modeled as a first order
Markov process"; τ not published) with 5 mm/s white noise, without the Paper VI misalignment
(Paper V's budget has none); position fixes (1 m) for the first 500 s — "the Kalman filter
compensates for a scale factor error estimated when position measurements were available" —
then none for an hour. The estimator models exactly these processes. ``tests/test_paper5.py``
runs :func:`drift` (slow tier).
"""

from __future__ import annotations

import argparse
import copy
import json
import time
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from navlab.processing.config import parse_config, read_config_data, shipped_configs
from navlab.sim.scenario import parse_scenario, shipped_scenarios

#: Paper V Table 3 [% of distance travelled] and §2.2.2 [m/h]
PAPER = {"straight": {"along": 0.11, "across": 0.03},
         "lawnmower": {"along": 0.01, "across": 0.001},
         "straight_m_per_h": {"along": 8.0, "across": 2.5}}
FIX_S, GAP_S, SPEED = 500.0, 3600.0, 2.0
FIGURE = Path(__file__).resolve().parents[1] / "docs" / "figures" / "paper5_drift.png"


def scenario(case: str, *, gap_s: float = GAP_S, imu_rate: str = "20 Hz",
             line_length: str = "1 km", spacing: str = "100 m",
             dvl: dict[str, str] | None = None) -> Any:
    """The drift scenario ``case`` (``straight`` or ``lawnmower``): east at 2 m/s at 45° N,
    fixes for the first :data:`FIX_S`, then ``gap_s`` without; the lawn mower starts after the
    fixes (lines east/west, ``line_length``, ``spacing``, turn radius spacing/2)."""
    d = copy.deepcopy(yaml.safe_load(shipped_scenarios()["paper4_dvl_gap"].read_text()))
    d["name"] = f"paper5_{case}"
    d["imu"]["rate"] = imu_rate  # noise-free: the navigation along the truth is exact at 20 Hz
    e = d["sensors"]["dvl"]["errors"]
    for k in ("misalignment_sigma", "misalignment_tau"):
        e.pop(k, None)
    e.update(dvl or {})
    end = FIX_S + gap_s
    if case == "straight":
        d["trajectory"]["segments"] = [{"duration": f"{end:g} s"}]
    elif case == "lawnmower":
        L = float(line_length.split()[0]) * (1000.0 if line_length.endswith("km") else 1.0)
        sp = float(spacing.split()[0])
        per_line = L / SPEED + np.pi * sp / 2 / SPEED
        n = int(np.ceil(gap_s / per_line)) + 1
        d["trajectory"]["segments"] = [
            {"duration": f"{FIX_S:g} s"},
            {"pattern": "lawnmower", "line_length": line_length, "spacing": spacing,
             "n_lines": n, "speed": f"{SPEED:g} m/s", "turn_radius": f"{sp / 2:g} m"}]
    else:
        raise ValueError(f"case must be 'straight' or 'lawnmower', got {case!r}")
    d["sensors"]["position"]["times"]["dropouts"] = [[f"{FIX_S + 0.5:g} s", "1e6 s"]]
    return parse_scenario(d, d["name"])


def config(dvl: dict[str, str] | None = None, imu: dict[str, float] | None = None) -> Any:
    """The shipped paper4_dvl_gap estimator without the DVL misalignment states (the scenario
    has none), output every 10 s; ``dvl``: the scenario's changed DVL errors (``scale_tau``,
    ``bias_tau`` are copied into the model's options; a changed white ``sigma`` reaches the
    filter through the stream's σ); ``imu``: the estimator's navigation-preset figures changed,
    ``{"gyro.white": 0.0, …}`` in the preset's units (a sensitivity: covariance analysis
    follows the filter's model only)."""
    d = read_config_data(shipped_configs()["paper4_dvl_gap"])
    d.pop("dataset", None)
    if imu:
        from navlab.sensors.imu import PRESETS

        spec = {tri: dict(v) for tri, v in PRESETS["navigation"].items()}
        for key, val in imu.items():
            tri, fld = key.split(".", 1)
            spec[tri][fld] = float(val)
        d["imu"]["spec"] = {"name": "navigation, changed", **spec}
    opts = d["streams"]["dvl"]["options"]
    for k in ("misalignment_sigma", "misalignment_tau"):
        opts.pop(k, None)
    opts.update({k: v for k, v in (dvl or {}).items() if k in ("scale_tau", "bias_tau")})
    return parse_config(d, "paper5 drift")


def drift(case: str, **kw: Any) -> dict[str, Any]:
    """Filter σ along and across track [m] and as % of the distance travelled, ``gap_s``
    after the last fix (along = east, the lines' direction; across = north)."""
    from navlab.planning.covariance import covariance_analysis

    gap_s = kw.get("gap_s", GAP_S)
    tic = time.perf_counter()
    imu = kw.pop("imu", None)
    ca = covariance_analysis(scenario(case, **kw), config(kw.get("dvl"), imu), smoother=False)
    t = ca.t
    i0 = int(np.argmin(np.abs(t - FIX_S)))
    i1 = int(np.argmin(np.abs(t - (FIX_S + gap_s))))
    along, across = ca.filter[i1, 1], ca.filter[i1, 0]
    dist = SPEED * (t[i1] - t[i0])
    return {"case": case, "t_fix_s": float(t[i0]), "t_end_s": float(t[i1]),
            "distance_m": float(dist),
            "sigma_along_m": float(along), "sigma_across_m": float(across),
            "sigma_along_at_fix_m": float(ca.filter[i0, 1]),
            "sigma_across_at_fix_m": float(ca.filter[i0, 0]),
            "along_pct": float(100 * along / dist), "across_pct": float(100 * across / dist),
            "along_m_per_h": float(along * 3600.0 / (t[i1] - t[i0])),
            "across_m_per_h": float(across * 3600.0 / (t[i1] - t[i0])),
            "seconds": time.perf_counter() - tic, "sigma_t": t.tolist(),
            "sigma_north": ca.filter[:, 0].tolist(), "sigma_east": ca.filter[:, 1].tolist()}


def plot(results: dict[str, dict[str, Any]], path: Path = FIGURE) -> None:
    """Filter σ along (east) and across (north) track against the distance travelled since the
    last fix, for each case, with Paper V's Table 3 drift lines."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 2, figsize=(9, 3.6), sharey=False)
    for j, (key, lab) in enumerate((("sigma_east", "along track"),
                                    ("sigma_north", "across track"))):
        for case, r in results.items():
            t = np.asarray(r["sigma_t"])
            use = t >= r["t_fix_s"] - 1e-6
            d = SPEED * (t[use] - r["t_fix_s"]) / 1000.0
            line, = ax[j].plot(d, np.asarray(r[key])[use], label=f"{case} (navlab)")
            pct = PAPER[case]["along" if j == 0 else "across"]
            ax[j].plot(d, 10.0 * pct * d, ls="--", color=line.get_color(),
                       label=f"{case}: Paper V {pct} %")
        ax[j].set_title(lab)
        ax[j].set_xlabel("distance since the last fix [km]")
        ax[j].grid(alpha=0.3)
    ax[0].set_ylabel("filter σ [m]")
    ax[1].legend(fontsize=7)
    fig.suptitle("DVL-aided INS drift, 1 nmi/h IMU, 0.2 % + 1 mm/s DVL, 45° N")
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", default=None)
    ap.add_argument("--cases", nargs="*", default=["straight", "lawnmower"])
    ap.add_argument("--dvl", nargs="*", default=[], metavar="KEY=VALUE",
                    help="DVL errors changed, e.g. sigma='1 mm/s' scale_tau='6 h'")
    ap.add_argument("--imu", nargs="*", default=[], metavar="TRIAD.FIELD=VALUE",
                    help="the estimator's IMU figures changed (preset units), e.g. gyro.white=0")
    a = ap.parse_args()
    dvl = dict(x.split("=", 1) for x in a.dvl)
    imu = dict(x.split("=", 1) for x in a.imu)
    out = {}
    for case in a.cases:
        r = drift(case, dvl=dvl, imu=imu)
        out[case] = r
        p = PAPER[case]
        print(f"{case:10} along {r['sigma_along_m']:.2f} m = {r['along_pct']:.4f} % "
              f"(paper {p['along']} %), across {r['sigma_across_m']:.2f} m = "
              f"{r['across_pct']:.4f} % (paper {p['across']} %) after "
              f"{r['distance_m'] / 1000:.1f} km; {r['along_m_per_h']:.2f} / "
              f"{r['across_m_per_h']:.2f} m/h; {r['seconds']:.0f} s")
    if not dvl and not imu and set(out) == set(PAPER) - {"straight_m_per_h"}:
        plot(out)
        print(f"wrote {FIGURE}")
    if a.json:
        with open(a.json, "w") as f:
            json.dump(out, f, indent=1)


if __name__ == "__main__":
    main()
