"""The real drive drive_0708 (548 s, 100 Hz IMU, 4 Hz RTK GNSS): the whole ``navlab process``
command — interpreter start, imports, reading the dataset, filter + smoother with the χ² gate,
25 Hz output, writing the result — as CPU seconds (user + sys of the child process, from
``os.wait4``), wall seconds and peak RSS, side by side with a baseline version of navlab.

Each code version prepares the drive with its own ``navlab.cases.drive_0708`` (``prepare``,
``load_config``) once into a temporary folder (dataset file + configuration YAML with
``dataset:`` and ``outputs:``), so a change of file format or configuration keys between the
versions does not break the comparison. The numba caches are warmed by one untimed run per
version and variant; then the two versions run alternately (order swapped each pair, so a
change of machine load hits both alike) ``NAVLAB_BENCH_REPEAT`` times (default 3). The ratio is
``baseline / navlab`` per pair; the median of the pairs is reported (and the ratio of the
fastest runs; noise only adds time). The estimator's own wall-clock split of the last run
(``filter_s``/``smoother_s`` from the result file) is noted. Variants: filter only
(``filter.smoother: false``), output at 1 Hz and at 10 Hz; and ``navlab --help``.

Baseline: ``NAVLAB_BASELINE_SRC`` (the ``src`` folder of another navlab version), by default a
temporary export (``git archive``) of :data:`BASELINE_COMMIT` from this repository's history.
The data are read in place from ``../shared/data/drive_0708`` beside the checkout; without them
the benchmark is skipped with a message.
"""

from __future__ import annotations

import io
import json
import os
import statistics
import subprocess
import sys
import tarfile
import tempfile
import textwrap
import time
from contextlib import ExitStack
from pathlib import Path

from harness import Row

#: the issue-9 baseline: main before the estimator-core rebuild
BASELINE_COMMIT = "de53b02"
REPO = Path(__file__).resolve().parents[1]
DATA = (REPO / ".." / "shared" / "data" / "drive_0708").resolve()
SRC = REPO / "src"

#: variant → filter settings merged over configs/drive_0708.yaml's (25 Hz, smoother on), in
#: the keys of this version (PREPARE renames them for a version with the older keys,
#: ``output_rate_hz``, ``init.t0_s``)
VARIANTS: dict[str, dict] = {
    "filter + smoother, 25 Hz output": {},
    "filter only, 25 Hz output": {"smoother": False},
    "filter + smoother, 1 Hz output": {"output_rate": 1.0},
    "filter + smoother, 10 Hz output": {"output_rate": 10.0},
    # the fixed cost of a run (interpreter, imports, numba cache loads, file I/O): the same
    # command on the drive's first 10 s after the start of processing (``init.t0``);
    # ``_span_s`` is consumed by PREPARE, not a filter key
    "start-up floor: first 10 s of the drive": {"_span_s": 10.0},
}

#: run by each code version (its own PYTHONPATH): dataset + one configuration per variant
PREPARE = textwrap.dedent("""
    import json, sys
    from pathlib import Path
    import numpy as np
    import yaml
    from navlab.cases import drive_0708 as d
    from navlab.data import write_dataset

    root, out, variants = Path(sys.argv[1]), Path(sys.argv[2]), json.loads(sys.argv[3])
    ds = d.prepare(root)
    write_dataset(out / "drive_0708.h5", ds)
    _, text = d.load_config(ds)
    for i, filt in enumerate(variants):
        data = yaml.safe_load(text)
        data["dataset"] = "drive_0708.h5"
        if "output_rate_hz" in data.get("filter", {}):  # a version with the older keys
            filt = {("output_rate_hz" if k == "output_rate" else k): v for k, v in filt.items()}
        span = filt.pop("_span_s", None)
        if span is not None:
            t_imu = float(np.asarray(ds.streams["imu"].t)[0])
            ini = data.get("init") or {}
            t0 = ini.get("t0", ini.get("t0_s"))  # the start of processing ("<number> s")
            t0 = t_imu if t0 is None else float(str(t0).split()[0])
            write_dataset(out / f"drive_0708_{i}.h5", ds.slice(t_imu, t0 + span))
            data["dataset"] = f"drive_0708_{i}.h5"
        data["outputs"] = {"result": "result.h5"}
        data["filter"] = {**data.get("filter", {}), **filt}
        (out / f"config_{i}.yaml").write_text(yaml.safe_dump(data, sort_keys=False))
    t = np.asarray(ds.streams["imu"].t)
    json.dump({"span_s": float(t[-1] - t[0])}, open(out / "prepared.json", "w"))
""")


def _env(src: Path) -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(src)
    # as a user's install: byte-code cached (the warm-up run writes it), not every module
    # compiled from source in every run (≈ 0.3 s of either version's start-up)
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    return env


def _navlab_command() -> list[str]:
    """The ``navlab`` console script of this interpreter's environment (the process a user
    starts), or the same entry point through ``python -c`` when it is not installed."""
    script = Path(sys.executable).with_name("navlab")
    if script.is_file():
        return [sys.executable, str(script)]
    return [sys.executable, "-c", "import sys; from navlab.cli import app; sys.exit(app())"]


def timed(cmd: list[str], env: dict[str, str], cwd: Path) -> dict[str, float]:
    """Run ``cmd``; its wall time [s], CPU time (user + sys of the child) [s] and peak RSS [MB].
    Raises with the child's stderr if it fails."""
    with tempfile.TemporaryFile() as err:
        t0 = time.perf_counter()
        p = subprocess.Popen(cmd, env=env, cwd=cwd, stdout=subprocess.DEVNULL, stderr=err)
        _, status, ru = os.wait4(p.pid, 0)
        wall = time.perf_counter() - t0
        p.returncode = os.waitstatus_to_exitcode(status)
        if p.returncode != 0:
            err.seek(0)
            raise RuntimeError(f"{' '.join(cmd)} (in {cwd}) failed with code {p.returncode}:\n"
                               f"{err.read().decode(errors='replace')[-4000:]}")
    return {"wall": wall, "cpu": ru.ru_utime + ru.ru_stime, "rss_mb": ru.ru_maxrss / 1024.0}


def baseline_src(stack: ExitStack) -> tuple[Path, str]:
    """The baseline's ``src`` folder and a label: ``NAVLAB_BASELINE_SRC``, or a temporary
    ``git archive`` export of :data:`BASELINE_COMMIT` (removed when ``stack`` closes)."""
    given = os.environ.get("NAVLAB_BASELINE_SRC")
    if given:
        return Path(given).resolve(), f"NAVLAB_BASELINE_SRC={given}"
    tmp = Path(stack.enter_context(tempfile.TemporaryDirectory(prefix="navlab_baseline_")))
    try:
        tar = subprocess.run(["git", "-C", str(REPO), "archive", "--format=tar",
                              BASELINE_COMMIT, "src"], check=True, capture_output=True).stdout
    except (OSError, subprocess.CalledProcessError) as e:
        detail = getattr(e, "stderr", b"") or b""
        raise RuntimeError(f"cannot export the baseline commit {BASELINE_COMMIT} from {REPO} "
                           f"({e}; {detail.decode(errors='replace').strip()}); set "
                           f"NAVLAB_BASELINE_SRC to a navlab src folder") from None
    with tarfile.open(fileobj=io.BytesIO(tar)) as tf:
        tf.extractall(tmp, filter="data")
    return tmp / "src", f"commit {BASELINE_COMMIT}"


#: run by each code version: the estimator's own timing of its last result file (wall [s])
STAGES = textwrap.dedent("""
    import json, sys
    from navlab.processing.result import Result
    meta = Result.read(sys.argv[1]).meta
    print(json.dumps({k: meta.get(k) for k in ("filter_s", "smoother_s")}))
""")


def stages(side_src: Path, result: Path) -> str:
    """``filter_s/smoother_s`` of a result file as its own code reads them (``n/a`` if that
    code cannot: the figure is informative only)."""
    p = subprocess.run([sys.executable, "-c", STAGES, str(result)], env=_env(side_src),
                       capture_output=True, text=True)
    if p.returncode != 0:
        return "n/a"
    m = json.loads(p.stdout)
    return "/".join("—" if m[k] is None else f"{m[k]:.2f}" for k in ("filter_s", "smoother_s"))


def _median_ratio(base: list[dict], new: list[dict], key: str) -> float:
    return statistics.median(b[key] / n[key] for b, n in zip(base, new, strict=True))


def _med(runs: list[dict], key: str) -> float:
    return statistics.median(r[key] for r in runs)


def run() -> list[Row]:
    if not (DATA / "imu_raw_sensor_frame.csv").is_file():
        print(f"bench_drive_0708: skipped — drive_0708 data not found at {DATA} "
              "(../shared/data beside the checkout)")
        return []
    repeat = int(os.environ.get("NAVLAB_BENCH_REPEAT", "3"))
    navlab = _navlab_command()
    rows: list[Row] = []
    with ExitStack() as stack:
        base, label = baseline_src(stack)
        sides = {"navlab": SRC, "baseline": base}
        work: dict[str, Path] = {}
        span = {}
        for side, src in sides.items():
            work[side] = Path(stack.enter_context(tempfile.TemporaryDirectory(
                prefix=f"drive_0708_{side}_")))
            subprocess.run([sys.executable, "-c", PREPARE, str(DATA), str(work[side]),
                            json.dumps(list(VARIANTS.values()))], check=True, env=_env(src))
            span[side] = json.loads((work[side] / "prepared.json").read_text())["span_s"]
        real = span["navlab"]

        def process(side: str, i: int) -> dict[str, float]:
            return timed([*navlab, "process", f"config_{i}.yaml", "-o", "result.h5"],
                         _env(sides[side]), work[side])

        cpu: dict[str, dict[str, float]] = {}
        for i, name in enumerate(VARIANTS):
            real_i = VARIANTS[name].get("_span_s", real)
            for side in sides:  # warm-up: numba caches of this version and variant
                process(side, i)
            runs: dict[str, list[dict]] = {side: [] for side in sides}
            for k in range(repeat):
                order = list(sides) if k % 2 == 0 else list(sides)[::-1]
                for side in order:
                    runs[side].append(process(side, i))
            n, b = runs["navlab"], runs["baseline"]
            rows.append(Row(
                f"drive_0708 navlab process, {name} (CPU)", _med(n, "cpu"), label,
                _med(b, "cpu"),
                {"cpu_ratio_pairs": f"{_median_ratio(b, n, 'cpu'):.2f}",
                 "cpu_ratio_min": f"{min(r['cpu'] for r in b) / min(r['cpu'] for r in n):.2f}",
                 "filter/smoother_s": stages(SRC, work["navlab"] / "result.h5"),
                 "baseline_filter/smoother_s": stages(base, work["baseline"] / "result.h5"),
                 "wall_s": f"{_med(n, 'wall'):.2f}",
                 "baseline_wall_s": f"{_med(b, 'wall'):.2f}",
                 "wall_ratio_pairs": f"{_median_ratio(b, n, 'wall'):.2f}",
                 "x_real_time_cpu": f"{real_i / _med(n, 'cpu'):.0f}",
                 "baseline_x_real_time_cpu": f"{real_i / _med(b, 'cpu'):.0f}",
                 "peak_rss_MB": f"{max(r['rss_mb'] for r in n):.0f}",
                 "baseline_peak_rss_MB": f"{max(r['rss_mb'] for r in b):.0f}",
                 "real_time_s": f"{real_i:.1f}", "pairs": str(repeat)}))
            cpu[name] = {"navlab": _med(n, "cpu"), "baseline": _med(b, "cpu")}
            print(rows[-1], flush=True)
        full, floor = (cpu[k] for k in (next(iter(VARIANTS)), list(VARIANTS)[-1]))
        above = {side: full[side] - floor[side] for side in sides}
        rows.append(Row("drive_0708 filter + smoother, 25 Hz: CPU above the start-up floor",
                        above["navlab"], label, above["baseline"],
                        {"ratio": f"{above['baseline'] / above['navlab']:.2f}",
                         "x_real_time_cpu": f"{real / above['navlab']:.0f}",
                         "floor_navlab_cpu_s": f"{floor['navlab']:.2f}",
                         "floor_baseline_cpu_s": f"{floor['baseline']:.2f}"}))
        print(rows[-1], flush=True)
        helps: dict[str, list[dict]] = {side: [] for side in sides}
        for _ in range(5):
            for side, src in sides.items():
                helps[side].append(timed([*navlab, "--help"], _env(src), work[side]))
        n, b = helps["navlab"], helps["baseline"]
        rows.append(Row("navlab --help (wall)", _med(n, "wall"), label, _med(b, "wall"),
                        {"cpu_s": f"{_med(n, 'cpu'):.3f}",
                         "baseline_cpu_s": f"{_med(b, 'cpu'):.3f}",
                         "wall_ratio_pairs": f"{_median_ratio(b, n, 'wall'):.2f}",
                         "runs": "5"}))
    return rows


if __name__ == "__main__":
    from harness import print_rows

    print_rows(run())
