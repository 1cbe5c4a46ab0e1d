"""Never destroy or half-write anything (issue 10 §1): outputs that are inputs are refused
before any work, output paths are checked before computing, every output is atomic (a SIGKILL
at any moment leaves the old file or the new one), stale temporary files are cleaned safely,
files honour the umask, and runs that would not fit in memory are refused before allocating.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
import tracemalloc
from pathlib import Path

import pytest
import yaml
from typer.testing import CliRunner

import navlab.data as nd
from navlab import memory, outputs
from navlab.cli import app
from navlab.export import export_csv, write_geojson, write_kml, write_sbet
from navlab.plots.results import plot_sigma
from navlab.sim.scenario import load_scenario, shipped_scenarios
from test_dataset import full_dataset
from test_report import synthetic_run

TESTS = Path(__file__).parent
SHIPPED_CFG = Path(__file__).parents[1] / "src/navlab/configs/mc_car_gnss.yaml"


def _no_work(*_a, **_k):
    raise AssertionError("the work started although an output path is unusable")


@pytest.fixture
def no_work(monkeypatch):
    """Every command's first real work fails the test if it is reached."""
    import navlab.demo
    import navlab.oneclick
    import navlab.oneclick.pipeline
    import navlab.processing.pipeline
    import navlab.processing.result
    import navlab.report.build
    import navlab.sim.run
    import navlab.verify.montecarlo

    for mod, name in ((navlab.sim.run, "simulate"), (navlab.processing.pipeline,
                      "run_estimator"), (navlab.oneclick, "run_oneclick"),
                      (navlab.oneclick.pipeline, "import_inputs"), (navlab.report.build, "_load"),
                      (navlab.verify.montecarlo, "monte_carlo"), (navlab.demo, "run_demo")):
        monkeypatch.setattr(mod, name, _no_work)
    monkeypatch.setattr(navlab.processing.result.Result, "read", _no_work)


def _run(args, cwd: Path | None = None, monkeypatch=None):
    if cwd is not None:
        monkeypatch.chdir(cwd)
    return CliRunner().invoke(app, [str(a) for a in args])


def _refused(res, *words):
    assert res.exit_code == 2, (res.exit_code, res.output, res.exception)
    text = " ".join(res.output.split())
    for w in words:
        assert w in text, (w, res.output)


# ------------------------------------------------------------------------ outputs that are inputs


@pytest.fixture
def process_case(tmp_path):
    """A dataset, an estimator configuration naming it, and a hard link and a symbolic link
    to the dataset."""
    ds = nd.write_dataset(tmp_path / "data.h5", full_dataset())
    cfg = tmp_path / "cfg.yaml"
    cfg.write_text("dataset: data.h5\n")
    os.link(ds, tmp_path / "hard.h5")
    (tmp_path / "link.h5").symlink_to(ds)
    (tmp_path / "sub").mkdir()
    return tmp_path, ds.read_bytes(), cfg.read_text()


@pytest.mark.parametrize("out", ["data.h5", "ABS", "hard.h5", "link.h5", "sub/../data.h5",
                                 "cfg.yaml"])
def test_process_output_naming_its_own_dataset_is_refused(process_case, out, no_work,
                                                          monkeypatch):
    """`navlab process -o` equal to, or the same file as, the dataset (relative, absolute,
    hard link, symbolic link, `..`) or the configuration: refused before any work, the input
    untouched, and the message names the input."""
    folder, before, cfg_before = process_case
    out = folder / "data.h5" if out == "ABS" else out
    res = _run(["process", "cfg.yaml", "-o", out], folder, monkeypatch)
    what = "is the configuration" if out == "cfg.yaml" else "is the dataset"
    _refused(res, "destroy the input", what, "Choose another output name")
    assert (folder / "data.h5").read_bytes() == before
    assert (folder / "cfg.yaml").read_text() == cfg_before


def test_process_outputs_result_and_csv_from_the_config_are_checked(process_case, no_work,
                                                                    monkeypatch):
    folder, before, _ = process_case
    (folder / "cfg2.yaml").write_text("dataset: data.h5\noutputs: {result: link.h5}\n")
    _refused(_run(["process", "cfg2.yaml"], folder, monkeypatch), "outputs.result",
             "destroy the input")
    (folder / "cfg3.yaml").write_text("dataset: data.h5\noutputs: {result: r.h5, csv: r.h5}\n")
    _refused(_run(["process", "cfg3.yaml"], folder, monkeypatch), "same file")
    assert (folder / "data.h5").read_bytes() == before


@pytest.fixture
def raw_logs(tmp_path):
    """Raw text logs and a one-click configuration reading them (contents never parsed: every
    refusal happens before the import)."""
    for name in ("imu.txt", "gnss.txt"):
        (tmp_path / name).write_text(f"raw {name}\n")
    return tmp_path


def _oneclick_cfg(folder: Path, outputs_cfg: dict, name: str = "oc") -> Path:
    cfg = {"name": "car", "inputs": {"imu": {"file": "imu.txt", "format": "kf_gins_imu"},
                                     "gnss": {"file": "gnss.txt", "format": "kf_gins_gnss"}},
           "estimator": {"streams": {"gnss": {"model": "gnss_position"}}},
           "outputs": {"dir": ".", **outputs_cfg}}
    path = folder / f"{name}.yaml"
    path.write_text(yaml.safe_dump(cfg))
    return path


@pytest.mark.parametrize("outputs_cfg, key", [
    ({"dataset": "imu.txt"}, "outputs.dataset"),
    ({"result": "gnss.txt"}, "outputs.result"),
    ({"dataset": None, "result": "oc.yaml"}, "outputs.result"),
])
def test_oneclick_outputs_named_after_the_raw_logs_are_refused(raw_logs, outputs_cfg, key,
                                                               no_work, monkeypatch):
    path = _oneclick_cfg(raw_logs, outputs_cfg)
    before = {p.name: p.read_bytes() for p in raw_logs.iterdir()}
    res = _run(["oneclick", path], raw_logs, monkeypatch)
    _refused(res, key, "destroy the input")
    assert {p.name: p.read_bytes() for p in raw_logs.iterdir()} == before


def test_oneclick_pipeline_refuses_before_importing(raw_logs, monkeypatch):
    """The API entry (run_oneclick) checks too: an export named after a raw log."""
    import navlab.oneclick.pipeline as pl
    from navlab.oneclick import OneClickError, load_oneclick

    monkeypatch.setattr(pl, "import_inputs", _no_work)
    (raw_logs / "car_smoother.csv").write_text("an input that happens to have that name\n")
    cfg = _oneclick_cfg(raw_logs, {})
    data = yaml.safe_load(cfg.read_text())
    data["inputs"]["gnss"]["file"] = "car_smoother.csv"
    cfg.write_text(yaml.safe_dump(data))
    oc, text = load_oneclick(cfg)
    with pytest.raises(OneClickError, match=r"inputs\.gnss\.file.*destroy the input"):
        pl.run_oneclick(oc, text, base_dir=raw_logs)
    assert (raw_logs / "car_smoother.csv").read_text().startswith("an input")


def test_oneclick_two_outputs_with_one_name_are_refused(raw_logs, no_work, monkeypatch):
    path = _oneclick_cfg(raw_logs, {"dataset": "x.h5", "result": "x.h5"})
    _refused(_run(["oneclick", path], raw_logs, monkeypatch), "same file",
             "give each output its own name")


def test_simulate_output_over_its_scenario_file_is_refused(tmp_path, no_work, monkeypatch):
    scn = tmp_path / "scn.yaml"
    scn.write_text(shipped_scenarios()["car_gnss_outages"].read_text())
    before = scn.read_bytes()
    (tmp_path / "alias.h5").symlink_to(scn)
    for out in ("scn.yaml", "alias.h5", str(scn)):
        _refused(_run(["simulate", "scn.yaml", "-o", out], tmp_path, monkeypatch),
                 "is the scenario", "destroy the input")
    assert scn.read_bytes() == before


def test_export_and_report_over_their_result_or_dataset_are_refused(tmp_path, no_work,
                                                                    monkeypatch):
    res, ds = synthetic_run()
    (tmp_path / "rep").mkdir()
    result = res.write(tmp_path / "rep" / "summary.json")  # a result with an unlucky name
    dataset = nd.write_dataset(tmp_path / "ds.h5", ds)
    before = result.read_bytes(), dataset.read_bytes()
    (tmp_path / "track.kml").symlink_to(result)
    os.link(dataset, tmp_path / "track.csv")
    _refused(_run(["export", result, "-o", tmp_path / "track.kml"]), "-o", "is the result",
             "destroy the input")
    _refused(_run(["export", tmp_path / "track.csv", "-o", tmp_path / "track.csv"]),
             "is the result")
    _refused(_run(["report", result, "-o", tmp_path / "rep"]), "summary.json", "is the result",
             "destroy the input")
    (tmp_path / "rep2").mkdir()
    os.link(dataset, tmp_path / "rep2" / "index.html")
    _refused(_run(["report", result, "--dataset", dataset, "-o", tmp_path / "rep2"]),
             "index.html", "is the --dataset")
    assert (result.read_bytes(), dataset.read_bytes()) == before


def test_check_outputs_api_same_file_forms(tmp_path):
    """The shared helper itself: equal, relative vs absolute, hard link, symbolic link and
    `..` are all one file; a different file is fine."""
    a = tmp_path / "a.txt"
    a.write_text("input")
    os.link(a, tmp_path / "hard")
    (tmp_path / "soft").symlink_to(a)
    rel = Path(os.path.relpath(a))
    (tmp_path / "x").mkdir()
    for out in (a, rel, tmp_path / "hard", tmp_path / "soft", tmp_path / "x" / ".." / "a.txt"):
        with pytest.raises(outputs.OutputPathError, match="destroy the input"):
            outputs.check_outputs(files={"-o": out}, inputs={"IN": a})
    outputs.check_outputs(files={"-o": tmp_path / "b.txt"}, inputs={"IN": a})
    with pytest.raises(outputs.OutputPathError, match=r"output folder .* is IN .*, an input"):
        outputs.check_outputs(dirs={"-o": a}, inputs={"IN": a})


# --------------------------------------------------------------------------- paths checked first


@pytest.fixture
def places(tmp_path):
    (tmp_path / "a_file").write_text("x")
    (tmp_path / "a_dir").mkdir()
    res, _ = synthetic_run()
    res.write(tmp_path / "res.h5")
    (tmp_path / "cfg.yaml").write_text("dataset: data.h5\n")
    nd.write_dataset(tmp_path / "data.h5", full_dataset())
    return tmp_path


@pytest.mark.parametrize("args, words", [
    (["simulate", "car_gnss_outages", "-o", "missing/x.h5"], ["-o", "does not exist",
                                                             "mkdir -p missing"]),
    (["simulate", "car_gnss_outages", "-o", "a_dir"], ["-o", "is a folder"]),
    (["simulate", "car_gnss_outages", "-o", "x.h5", "--plots", "a_file"], ["--plots",
                                                                           "not a folder"]),
    (["simulate", "car_gnss_outages", "-o", "x.h5", "--plots", "a_file/p"],
     ["--plots", "cannot create the folder", "is a file"]),
    (["simulate", "car_gnss_outages", "-o", "a_file/x.h5"], ["-o", "not a folder"]),
    (["process", "cfg.yaml", "-o", "missing/r.h5"], ["-o", "does not exist"]),
    (["export", "res.h5", "-o", "missing/t.csv"], ["-o", "does not exist"]),
    (["export", "res.h5", "-o", "a_dir"], ["-o", "is a folder"]),
    (["export", "res.h5", "-o", "t.txt"], ["unknown output format '.txt'"]),
    (["report", "res.h5", "-o", "a_file"], ["report folder", "not a folder"]),
    (["montecarlo", "mc_car_gnss", SHIPPED_CFG, "--plot", "missing/mc.png"],
     ["--plot", "does not exist"]),
    (["montecarlo", "mc_car_gnss", SHIPPED_CFG, "--json", "a_dir"], ["--json", "is a folder"]),
    (["demo", "--output", "a_file"], ["--output", "not a folder"]),
])
def test_output_paths_are_checked_before_computing(places, args, words, no_work, monkeypatch):
    res = _run(args, places, monkeypatch)
    _refused(res, *words)
    assert not (places / "x.h5").exists()


def test_oneclick_output_folder_under_a_file_is_refused(raw_logs, no_work, monkeypatch):
    (raw_logs / "a_file").write_text("x")
    path = _oneclick_cfg(raw_logs, {})
    _refused(_run(["oneclick", path, "-o", "a_file/out"], raw_logs, monkeypatch),
             "outputs.dir", "cannot create the folder")


def test_unwritable_folder_is_refused_before_work(tmp_path, no_work, monkeypatch):
    """An injected EACCES on the probe file (root may write anywhere, so chmod alone cannot
    test this in CI), and, when not root, a real read-only folder."""
    import tempfile

    real = tempfile.mkstemp

    def denied(*a, **k):
        if k.get("prefix", "").startswith(".navlab-probe-"):
            raise PermissionError(13, "Permission denied")
        return real(*a, **k)

    monkeypatch.setattr(tempfile, "mkstemp", denied)
    _refused(_run(["simulate", "car_gnss_outages", "-o", tmp_path / "x.h5"]),
             "cannot write into the folder", "Permission denied")
    monkeypatch.setattr(tempfile, "mkstemp", real)
    if os.geteuid() != 0:
        ro = tmp_path / "ro"
        ro.mkdir(mode=0o555)
        _refused(_run(["simulate", "car_gnss_outages", "-o", ro / "x.h5"]),
                 "cannot write into the folder")


# --------------------------------------------------------------------------- atomic outputs

_PAUSE = """
import os, signal, sys
sys.path.insert(0, {tests!r})
_calls = [0]
_real = os.fsync
def _fsync(fd):
    _calls[0] += 1
    if _calls[0] == {n}:
        with open({marker!r}, "w") as f:
            f.write(str(os.getpid()))
        signal.pause()  # until the test's SIGKILL
    _real(fd)
os.fsync = _fsync
"""


def _kill_at_fsync(tmp_path: Path, n: int, body: str) -> None:
    """Run ``body`` in a child process that stops at its ``n``-th ``os.fsync`` (inside an
    atomic write: the temporary file written, the target not yet replaced, or the previous
    file just replaced), then SIGKILL it there: deterministic, no timing guess."""
    marker = tmp_path / f"paused_{n}"
    script = _PAUSE.format(tests=str(TESTS), n=n, marker=str(marker)) + textwrap.dedent(body)
    proc = subprocess.Popen([sys.executable, "-c", script], stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 300  # only a failure bound, never waited for on success
    while not marker.exists():
        if proc.poll() is not None:
            raise AssertionError(f"the child ended before pausing: {proc.stderr.read()}")
        assert time.monotonic() < deadline, "the child never reached the pause"
        time.sleep(0.02)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert proc.returncode == -signal.SIGKILL
    proc.stderr.close()


def _visible(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())
            if not p.name.startswith(".") and p.is_file()}


def _temporaries(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name.endswith(".tmp"))


@pytest.fixture(scope="module")
def report_inputs(tmp_path_factory):
    folder = tmp_path_factory.mktemp("report_inputs")
    res, ds = synthetic_run()
    return res.write(folder / "result.h5"), nd.write_dataset(folder / "ds.h5", ds)


_PNG_END = b"IEND\xaeB`\x82"


def _complete(name: str, data: bytes) -> bool:
    """A whole file of its kind: PNG through its IEND chunk, HTML to ``</html>``, valid JSON."""
    if name.endswith(".png"):
        return data.startswith(b"\x89PNG\r\n\x1a\n") and data.endswith(_PNG_END)
    if name.endswith(".html"):
        return data.rstrip().endswith(b"</html>")
    return bool(json.loads(data))


def test_sigkill_during_the_report_leaves_old_or_new_files(tmp_path, report_inputs):
    """Kill `make_report` at its 5th fsync (two plots replaced, the third plot's temporary file
    written but not yet moved): every file is the old one or a complete new one — no 0-byte or
    partial PNG/HTML/JSON — and the temporary file is the only trace."""
    result, ds = report_inputs
    out = tmp_path / "out"
    out.mkdir()
    names = ("track.png", "position.png", "velocity.png", "attitude.png", "index.html",
             "summary.json")
    for name in names:
        (out / name).write_bytes(b"old " + name.encode())
    _kill_at_fsync(tmp_path, 5, f"""
        from navlab.report import make_report
        make_report({str(result)!r}, {str(out)!r}, dataset={str(ds)!r})
    """)
    after = _visible(out)
    replaced = sorted(k for k, v in after.items() if v != f"old {k}".encode())
    for k in replaced:
        assert _complete(k, after[k]), f"{k} is neither the old file nor a complete new one"
    assert len(replaced) == 2 and set(after) == set(names)  # what finished, no more
    assert len(_temporaries(out)) == 1
    outputs.remove_stale_temporaries(out)
    assert _temporaries(out) == []


_WRITERS = {
    "csv": lambda res, p: export_csv(res, p),
    "kml": lambda res, p: write_kml(res.solution("smoother"), p),
    "geojson": lambda res, p: write_geojson(res.solution("smoother"), p),
    "sbet": lambda res, p: write_sbet(res.solution("smoother"), p),
    "h5": lambda res, p: res.write(p),
    "png": lambda res, p: plot_sigma(res, path=p),
}


@pytest.mark.parametrize("fmt", sorted(_WRITERS))
def test_every_writer_is_atomic(tmp_path, report_inputs, fmt, monkeypatch):
    """Every exporter, the HDF5 result and the plots: a failure just before the replace (after
    the temporary file is written) leaves the old file and no temporary file."""
    from navlab.processing.result import Result

    res = Result.read(report_inputs[0])
    target = tmp_path / f"out.{fmt}"
    target.write_bytes(b"the old file")
    real = os.replace

    def crash(*a):
        raise RuntimeError("injected crash before the replace")

    monkeypatch.setattr(os, "replace", crash)
    with pytest.raises(RuntimeError, match="injected"):
        _WRITERS[fmt](res, target)
    assert target.read_bytes() == b"the old file" and _temporaries(tmp_path) == []
    monkeypatch.setattr(os, "replace", real)
    _WRITERS[fmt](res, target)
    assert target.stat().st_size > 100


def test_sigkill_during_an_export_leaves_the_old_file(tmp_path, report_inputs):
    """An exporter killed after writing its temporary file, before the replace: the old file
    is intact; the next write removes the stale temporary file and completes."""
    result, _ = report_inputs
    target = tmp_path / "track.kml"
    target.write_bytes(b"the old file")
    body = f"""
        from navlab.processing.result import Result
        from navlab.export import write_kml
        write_kml(Result.read({str(result)!r}).solution("smoother"), {str(target)!r})
    """
    _kill_at_fsync(tmp_path, 1, body)
    assert target.read_bytes() == b"the old file"
    assert len(_temporaries(tmp_path)) == 1
    exec(textwrap.dedent(body), {})
    assert _temporaries(tmp_path) == []
    assert target.read_bytes().startswith(b"<?xml")


def test_stale_temporaries_are_removed_only_when_they_are_ours(tmp_path):
    """A dead navlab process's temporary file of this host is removed; a live process's, another
    host's, another tool's, a symbolic link and a folder are never touched."""
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    host = outputs._HOST
    victim = tmp_path / "precious.txt"
    victim.write_text("user data")
    names = {
        "stale": f".x.h5.navlab-{host}-{dead.pid}-abc123.tmp",
        "mine_live": f".x.h5.navlab-{host}-{os.getpid()}-abc123.tmp",
        "parent_live": f".x.h5.navlab-{host}-{os.getppid()}-abc123.tmp",
        "other_host": f".x.h5.navlab-otherhost{host}-{dead.pid}-abc123.tmp",
        "old_format": ".x.h5.k2j3h4g5.tmp",
        "user_tmp": "notes.tmp",
    }
    for n in names.values():
        (tmp_path / n).write_text("x")
    link = tmp_path / f".y.h5.navlab-{host}-{dead.pid}-lnk.tmp"
    link.symlink_to(victim)
    folder = tmp_path / f".z.h5.navlab-{host}-{dead.pid}-dir.tmp"
    folder.mkdir()
    removed = outputs.remove_stale_temporaries(tmp_path)
    assert [p.name for p in removed] == [names["stale"]]
    for key, n in names.items():
        assert (tmp_path / n).exists() == (key != "stale"), key
    assert link.is_symlink() and folder.is_dir() and victim.read_text() == "user data"
    outputs.atomic_write_text(tmp_path / "x.h5", "new")  # a write into the folder: same rule
    assert sorted(_temporaries(tmp_path)) == sorted(
        [n for k, n in names.items() if k != "stale"] + [link.name, folder.name])


def test_write_through_a_symbolic_link_keeps_the_link(tmp_path):
    real = tmp_path / "real.csv"
    real.write_text("old")
    (tmp_path / "link.csv").symlink_to(real)
    outputs.atomic_write_text(tmp_path / "link.csv", "new")
    assert (tmp_path / "link.csv").is_symlink() and real.read_text() == "new"


# --------------------------------------------------------------------------- permissions


@pytest.mark.parametrize("umask", [0o027, 0o002])
def test_created_files_honour_the_umask(tmp_path, report_inputs, umask):
    """Every kind of output file gets 0666 & ~umask (mkstemp's 0600 never shows); a replaced
    file keeps its own mode."""
    from navlab.processing.result import Result
    from navlab.report import make_report

    result = report_inputs[0]
    res = Result.read(result)
    sol = res.solution("smoother")
    old = os.umask(umask)
    try:
        files = [nd.write_dataset(tmp_path / "d.h5", full_dataset()), res.write(tmp_path / "r.h5"),
                 export_csv(res, tmp_path / "t.csv"), write_kml(sol, tmp_path / "t.kml"),
                 write_geojson(sol, tmp_path / "t.geojson"), write_sbet(sol, tmp_path / "t.sbet"),
                 outputs.atomic_write_text(tmp_path / "verdict.json", "{}")]
        if umask == 0o027:  # the report once (it takes a while)
            rep = make_report(result, tmp_path / "report")
            files += [rep.index, rep.summary_json, *rep.plots]
        for f in files:
            assert Path(f).stat().st_mode & 0o777 == 0o666 & ~umask, f
        os.chmod(tmp_path / "t.kml", 0o600)
        write_kml(sol, tmp_path / "t.kml")
        assert (tmp_path / "t.kml").stat().st_mode & 0o777 == 0o600
    finally:
        os.umask(old)


# --------------------------------------------------------------------------- size checks


def _guard_allocation(monkeypatch):
    """Fail (instead of exhausting the machine) if the size check let the run through."""
    import navlab.sim.run
    import navlab.sim.trajectory

    monkeypatch.setattr(navlab.sim.trajectory.Trajectory, "simulate", _no_work)
    monkeypatch.setattr(navlab.sim.run, "_imu_times", _no_work)


@pytest.mark.parametrize("change, words", [
    ({"segments": [{"pattern": "static", "duration": "1e7 s"}]}, ["1e+07 s", "TB"]),
    ({"rate": "1e9 Hz"}, ["1e+09 Hz"]),
])
def test_simulate_refuses_a_scenario_that_would_not_fit(tmp_path, change, words, monkeypatch):
    """1e7 s at 100 Hz, or a 1e9 Hz IMU: an error with the estimated memory and what to
    change, against the machine's real available memory, before anything is allocated."""
    _guard_allocation(monkeypatch)
    monkeypatch.delenv(memory.ENV, raising=False)
    _, text = load_scenario("car_gnss_outages")
    data = yaml.safe_load(text)
    if "segments" in change:
        data["trajectory"]["segments"] = change["segments"]
    else:
        data["imu"]["rate"] = change["rate"]
    scn = tmp_path / "big.yaml"
    scn.write_text(yaml.safe_dump(data))
    res = _run(["simulate", scn, "-o", tmp_path / "big.h5"])
    _refused(res, "needs about", "of memory, more than the limit", "available", *words,
             "lower imu.rate", memory.ENV)
    assert not (tmp_path / "big.h5").exists()


def test_process_refuses_output_rows_that_would_not_fit(tmp_path, monkeypatch):
    """The estimator's output rows against the limit (set low with NAVLAB_MEMORY_LIMIT so the
    test does not depend on the machine): refused before the estimator runs, saying what to
    change; at 1 Hz output the same run fits."""
    import navlab.processing.pipeline

    ds = full_dataset(n_imu=20000)
    nd.write_dataset(tmp_path / "data.h5", ds)
    (tmp_path / "cfg.yaml").write_text("dataset: data.h5\nstreams: {gnss: {model: "
                                       "gnss_position}}\n")
    monkeypatch.setattr(navlab.processing.pipeline, "run_estimator", _no_work)
    monkeypatch.setenv(memory.ENV, "10 MB")
    res = _run(["process", tmp_path / "cfg.yaml", "-o", tmp_path / "r.h5"])
    _refused(res, "the estimator run", "20000 output rows", "needs about",
             f"{memory.ENV}=10 MB", "filter.output_rate")
    from navlab.processing.config import parse_config

    cfg = parse_config({"streams": {"gnss": {"model": "gnss_position"}},
                        "filter": {"output_rate": 1}})
    memory.check_estimator_memory(cfg, tmp_path / "data.h5")  # fits: no error


def test_oneclick_checks_the_estimator_size_before_running_it(raw_logs, monkeypatch):
    """The one-click pipeline refuses at its estimator step, before the estimator runs."""
    import navlab.oneclick.pipeline as pl
    import navlab.processing.pipeline
    from navlab.oneclick import OneClickError, load_oneclick

    ds = full_dataset(n_imu=20000)
    streams = {k: ds.streams[k] for k in ("imu", "gnss")}
    monkeypatch.setattr(pl, "import_inputs", lambda cfg, base: (streams, {}, []))
    monkeypatch.setattr(navlab.processing.pipeline, "run_estimator", _no_work)
    monkeypatch.setenv(memory.ENV, "10 MB")
    oc, text = load_oneclick(_oneclick_cfg(raw_logs, {"dataset": None, "report": None}))
    with pytest.raises(OneClickError, match=r"estimator: the estimator run .* needs about"):
        pl.run_oneclick(oc, text, base_dir=raw_logs)


def test_memory_limit_sources(monkeypatch):
    monkeypatch.setenv(memory.ENV, "4 GB")
    assert memory.memory_limit()[0] == 4_000_000_000
    monkeypatch.setenv(memory.ENV, "512MiB")
    assert memory.memory_limit()[0] == 512 * 2**20
    monkeypatch.setenv(memory.ENV, "off")
    assert memory.memory_limit()[0] is None
    memory.check_memory(1e30, "anything", "")  # no limit: no error
    monkeypatch.setenv(memory.ENV, "lots")
    with pytest.raises(memory.MemoryBudgetError, match="expected a size"):
        memory.memory_limit()
    monkeypatch.delenv(memory.ENV)
    if Path("/proc/meminfo").exists():
        avail = memory.available_memory()
        assert avail is not None and avail > 0
        limit, source = memory.memory_limit()
        assert limit == int(memory.LIMIT_FRACTION * avail) or "available" in source


def test_simulation_estimate_bounds_the_measured_peak():
    """The simulator's per-sample figure against the traced peak of a real run (numpy
    allocations): the estimate is not below the peak and within 3× of it."""
    from navlab.sim.run import simulate

    scn, text = load_scenario("car_gnss_outages")
    simulate(scn, text)  # compile first: numba's own memory is not the run's
    tracemalloc.start()
    try:
        res = simulate(scn, text)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    est = memory.simulation_bytes(scn, res.trajectory.duration)[0]
    assert peak <= est <= 3 * peak, (peak, est)


def test_estimator_estimate_scales_with_rows_and_states():
    """Closed form of the estimate: 24 h of 100 Hz IMU with IMU-rate output and 21 states
    (the ≈ 27 GB run of the session-2 benchmark notes) is refused on a 24 GB machine; at 1 Hz
    output it is small."""
    n_imu = 24 * 3600 * 100
    full = memory.estimator_bytes(n_imu, n_imu, 86400, 21, smoother=True)
    one_hz = memory.estimator_bytes(n_imu, 86400, 86400, 21, smoother=True)
    assert 15e9 < full < 40e9 and one_hz < 3e9
    assert memory.estimator_bytes(0, 1000, 0, 21, True) == 2 * 1000 * (600 + 32 * 21)


# --------------------------------------------------------------------------- navlab demo --output


def test_demo_output_option(tmp_path, monkeypatch):
    import navlab.demo

    seen = []
    monkeypatch.setattr(navlab.demo, "run_demo", lambda outdir: seen.append(Path(outdir)))
    monkeypatch.chdir(tmp_path)
    assert _run(["demo", "--output", "my/demo"]).exit_code == 0
    assert _run(["demo"]).exit_code == 0
    assert seen == [Path("my/demo"), Path("navlab-demo")]


def test_run_demo_checks_its_folder_first(tmp_path):
    from navlab.demo import run_demo

    (tmp_path / "f").write_text("x")
    with pytest.raises(outputs.OutputPathError, match="demo folder"):
        run_demo(outdir=tmp_path / "f")
    (tmp_path / "d").mkdir()
    (tmp_path / "d" / "demo_auv.h5").mkdir()
    with pytest.raises(outputs.OutputPathError, match="is a folder"):
        run_demo(outdir=tmp_path / "d")
