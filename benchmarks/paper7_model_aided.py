"""Paper VII's headline in simulation: during a DVL (and position-fix) dropout, the INS aided
by the AUV's kinetic model and the estimated sea current against the free INS.

    python benchmarks/paper7_model_aided.py                       # shipped case, seed 7
    python benchmarks/paper7_model_aided.py --seeds 1 2 3 4 5     # over more seeds
    python benchmarks/paper7_model_aided.py --cases shipped paper paper_steady

Cases (:data:`CASES`): the shipped ``auv_model_aided`` scenario (3 lines of 1 km, DVL bottom
track and USBL out for 10 minutes, 900–1500 s: the issue's acceptance case) and Paper VII's
case 1 (§5.0.1: no DVL, USBL fixes at the topside rate, then 30 minutes without them; 6
lines), the latter also with a steadier current. Each is processed twice with the shipped
configuration: as shipped (the vehicle model on) and with the ``control`` stream disabled
(free inertial navigation through the gap, the paper's "traditional INS"). Figures: the
forward filter's horizontal error (the paper's real-time solution) — its growth (maximum in
the gap − value at its start) and maximum in the gap, its value and σ at the gap's end.
Writes ``docs/figures/paper7_dropout.png`` (the first seed of each case).
"""

from __future__ import annotations

import argparse
import copy
import time
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from navlab.processing.config import parse_config, read_config_data, shipped_configs
from navlab.processing.pipeline import run_estimator
from navlab.report.errors import truth_errors
from navlab.sim.run import simulate
from navlab.sim.scenario import parse_scenario, shipped_scenarios

ROOT = Path(__file__).resolve().parents[1]
FIGURE = ROOT / "docs" / "figures" / "paper7_dropout.png"


#: the cases: name → (description, scenario changes)
CASES = {
    "shipped": "the shipped scenario: DVL and USBL out for 10 min (900–1500 s)",
    "paper": "Paper VII case 1: no DVL at all, USBL at 1/3 Hz, then 30 min without it "
             "(1500–3300 s)",
    "paper_steady": "as 'paper' with a steadier current (random walk 1e-4 m/s/√s instead of "
                    "5e-4)",
    "shipped_constant": "attribution, not an acceptance case: the shipped case with a constant "
                        "current (no walk, in the scenario and the filter) — the thesis's "
                        "condition for drift-free water-relative aiding ('assuming that the sea "
                        "current is relatively constant')",
}


TITLES = {"shipped": "DVL + USBL out 10 min", "paper": "no DVL, USBL out 30 min",
          "paper_steady": "no DVL, USBL out 30 min, steadier current",
          "shipped_constant": "DVL + USBL out 10 min, constant current"}


def scenario_data(case: str = "shipped", seed: int | None = None) -> tuple[dict, tuple]:
    """The case's scenario as a mapping (:data:`CASES`) and its gap [s]."""
    d = yaml.safe_load(shipped_scenarios()["auv_model_aided"].read_text())
    gap = (900.0, 1500.0)
    if case.startswith("paper"):
        gap = (1500.0, 3300.0)
        d["trajectory"]["pattern"]["n_lines"] = 6
        del d["sensors"]["dvl"]
        d["sensors"]["usbl"]["times"]["dropouts"] = [[f"{gap[0]} s", f"{gap[1]} s"]]
    if case == "paper_steady":
        d["trajectory"]["pattern"]["current_psd"] = 1e-4
    if case == "shipped_constant":
        d["trajectory"]["pattern"]["current_psd"] = 0.0
    if seed is not None:
        d["seed"] = int(seed)
    return d, gap


def config(model: bool, case: str = "shipped") -> Any:
    """The shipped configuration, with the vehicle model on or off, without the DVL where the
    case has none, and the current's walk of the case."""
    c = copy.deepcopy(read_config_data(shipped_configs()["auv_model_aided"]))
    c.pop("dataset")
    c["streams"]["control"]["enabled"] = bool(model)
    if case.startswith("paper"):
        c["streams"]["dvl"]["enabled"] = False
    if case == "paper_steady":
        c["streams"]["control"]["options"]["current_psd"] = [1e-4, 1e-4, 0.0]
    if case == "shipped_constant":
        c["streams"]["control"]["options"]["current_psd"] = [0.0, 0.0, 0.0]
    c["filter"] = {**c["filter"], "smoother": False}
    return parse_config(c, f"auv_model_aided {case}" + ("" if model else " (free INS)"))


def run_case(case: str, seed: int | None) -> dict[str, Any]:
    data, gap = scenario_data(case, seed)
    ds = simulate(parse_scenario(data, "auv_model_aided")).dataset
    out: dict[str, Any] = {"gap": gap, "seed": data["seed"], "case": case}
    for model in (True, False):
        res = run_estimator(config(model, case), dataset=ds)
        e = truth_errors(res.filter, ds.truth)
        h = np.hypot(e.dp_N[:, 0], e.dp_N[:, 1])
        s = np.hypot(e.sigma_p[:, 0], e.sigma_p[:, 1])
        inside = (e.t >= gap[0]) & (e.t <= gap[1])
        k0, k_end = (int(k) for k in np.nonzero(inside)[0][[0, -1]])
        key = "model" if model else "free"
        out[key] = {"t": e.t, "h": h, "sigma": s, "max": float(h[inside].max()),
                    "growth": float(h[inside].max() - h[k0]),
                    "end": float(h[k_end]), "sigma_end": float(s[k_end]),
                    "sigma_start": float(s[k0]),
                    "rms_before": float(np.sqrt(np.mean(h[e.t < gap[0]] ** 2)))}
        if model:
            ig = res.meta.get("integrity", {}).get("control")
            out["integrity_flags"] = int(np.sum(ig["flag"])) if ig else 0
    out["ratio"] = out["free"]["growth"] / out["model"]["growth"]
    return out


def plot(cases: list[dict[str, Any]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(cases), figsize=(5.5 * len(cases), 3.6), squeeze=False)
    for ax, c in zip(axes[0], cases, strict=True):
        for key, colour, label in (("free", "magenta", "free INS"),
                                   ("model", "green", "vehicle-model aided")):
            r = c[key]
            ax.semilogy(r["t"] / 60, np.maximum(r["h"], 1e-3), color=colour, label=label)
            ax.semilogy(r["t"] / 60, r["sigma"], color=colour, ls="--", lw=0.8)
        ax.axvspan(c["gap"][0] / 60, c["gap"][1] / 60, color="0.9")
        ax.set_xlabel("time [min]")
        ax.set_ylabel("horizontal error [m] (dashed: filter σ)")
        ax.set_title(f"{TITLES[c['case']]}: max {c['free']['max']:.0f} m vs "
                     f"{c['model']['max']:.1f} m", fontsize=10)
        ax.legend(loc="upper left", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=80)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="*", default=None)
    ap.add_argument("--cases", nargs="*", default=["shipped"], choices=list(CASES))
    ap.add_argument("--no-plot", action="store_true")
    a = ap.parse_args()
    figs = []
    for case in a.cases:
        for seed in a.seeds or [None]:
            t0 = time.process_time()
            c = run_case(case, seed)
            f, m = c["free"], c["model"]
            print(f"{case} (gap {c['gap'][0]:.0f}-{c['gap'][1]:.0f} s) seed {c['seed']}: "
                  f"horizontal error growth in the gap free INS {f['growth']:.1f} m, "
                  f"model-aided {m['growth']:.2f} m (ratio {c['ratio']:.1f}); max "
                  f"{f['max']:.1f} / {m['max']:.2f} m; at the gap's end {f['end']:.1f} / "
                  f"{m['end']:.2f} m, σ {f['sigma_end']:.1f} / {m['sigma_end']:.2f} m "
                  f"(at its start {f['sigma_start']:.2f} / {m['sigma_start']:.2f} m); RMS "
                  f"before {f['rms_before']:.2f} / {m['rms_before']:.2f} m; integrity flags "
                  f"{c['integrity_flags']} ({time.process_time() - t0:.0f} s CPU)", flush=True)
            if seed == (a.seeds or [None])[0]:
                figs.append(c)
    if not a.no_plot:
        plot(figs, FIGURE)
        print(f"wrote {FIGURE} ({FIGURE.stat().st_size // 1024} kB)")


if __name__ == "__main__":
    main()
