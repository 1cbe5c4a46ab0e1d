"""Run with navlab de53b02 (format version 1) to write tests/data/format_v1/*.h5."""
import os
import sys
from pathlib import Path

os.environ["SOURCE_DATE_EPOCH"] = "1767225600"
from navlab.data import FORMAT_VERSION, write_dataset
from navlab.estimation.ins_filter import run_estimator
from navlab.processing.config import parse_config
from navlab.sim.run import simulate
from navlab.sim.scenario import parse_scenario

assert FORMAT_VERSION == 1
out = Path(sys.argv[1])
out.mkdir(parents=True, exist_ok=True)
scn = {
    "name": "format_v1", "seed": 7,
    "trajectory": {"start": {"lat": "59.5 deg", "lon": "10.5 deg", "height": "-20 m",
                             "v_EB_B": {"value": [1.5, 0, 0], "unit": "m/s"}},
                   "segments": [{"duration": "20 s"}]},
    "imu": {"rate": "20 Hz", "preset": "tactical"},
    "truth_rate": "1 Hz",
    "sensors": {
        "gnss": {"kind": "gnss_position", "times": {"rate": "1 Hz"},
                 "lever_arm": {"value": [0, 0, -1], "unit": "m"}},
        "gnss_velocity": {"kind": "gnss_velocity", "times": {"rate": "1 Hz"}},
        "dvl": {"kind": "dvl", "times": {"rate": "1 Hz"},
                "errors": {"scale_sigma": "0.3 %", "sigma": "5 mm/s"}},
        "dvl_water": {"kind": "dvl_water", "times": {"rate": "0.5 Hz"}},
        "usbl": {"kind": "usbl", "times": {"rate": "0.2 Hz"},
                 "errors": {"ship": ["59.501 deg", "10.501 deg"]}},
    },
}
res = simulate(parse_scenario(scn))
write_dataset(out / "dataset.h5", res.dataset)
cfg = parse_config({
    "dataset": "dataset.h5",
    "imu": {"stream": "imu", "spec": "tactical", "scale_factors": True, "misalignment": True},
    "streams": {"gnss": {"model": "gnss_position"},
                "dvl": {"model": "dvl", "options": {"scale_sigma": 0.003}}},
    "init": {"mode": "truth", "sigma_pos_m": 2, "sigma_vel_mps": 0.1, "sigma_att_deg": 0.5},
    "filter": {"output_rate_hz": 1.0},
    "outputs": {"result": "result.h5"},
})
run_estimator(cfg, base_dir=out)
print("wrote", sorted(p.name for p in out.iterdir()))
