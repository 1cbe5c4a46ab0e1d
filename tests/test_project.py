"""Project hygiene: the README's commands and CI agree, the code is ruff clean, the demo runs."""

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from typer.testing import CliRunner

from navlab.cli import app

ROOT = Path(__file__).resolve().parents[1]


def readme_commands() -> list[str]:
    text = (ROOT / "README.md").read_text()
    quick = text.split("## Quick start", 1)[1].split("\n## ", 1)[0]
    return re.findall(r"```bash\n(.*?)\n```", quick, flags=re.S)


def test_readme_has_exactly_two_setup_commands_and_ci_runs_the_test_one():
    cmds = readme_commands()
    assert len(cmds) == 2, cmds
    assert all("\n" not in c for c in cmds)
    demo, tests = cmds
    assert "navlab demo" in demo and "pip install" in demo
    assert "pytest" in tests and "pip install" in tests
    ci = (ROOT / ".ci" / "run").read_text().splitlines()
    assert tests in ci, "'.ci/run' must run the README's test command verbatim"


@pytest.mark.skipif(shutil.which("ruff") is None, reason="ruff not installed")
def test_ruff_clean():
    res = subprocess.run(
        ["ruff", "check", "src", "tests", "benchmarks"], cwd=ROOT, capture_output=True, text=True
    )
    assert res.returncode == 0, res.stdout + res.stderr


def test_demo_runs_the_whole_chain(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    res = CliRunner().invoke(app, ["demo"])
    assert res.exit_code == 0, res.output
    assert "n-vector" in res.output and "actual error vs predicted σ" in res.output
    out = tmp_path / "navlab-demo"
    for name in ("demo_auv.h5", "demo_auv_result.h5", "demo_auv_smoother.csv",
                 "demo_auv_smoother.kml", "report/index.html", "report/summary.json"):
        assert (out / name).stat().st_size > 0, name


_CACHE_PROBE = """
import navlab, numba, numpy as np
from navlab._geodesy_kernels import p2n_array
p2n_array(np.array([[6378137.0, 0.0, 0.0]]), 6378137.0, 1 / 298.257223563)
print(numba.config.CACHE_DIR)
print(navlab.numba_cache_dir())
"""


def test_numba_cache_lives_outside_the_source_tree(tmp_path):
    """navlab sets NUMBA_CACHE_DIR (if unset) before numba is imported: the compiled kernels go
    to the user cache folder, never beside the sources; a given NUMBA_CACHE_DIR is kept."""
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    env.update(XDG_CACHE_HOME=str(tmp_path / "xdg"), HOME=str(tmp_path / "home"),
               LOCALAPPDATA=str(tmp_path / "local"))
    out = subprocess.run([sys.executable, "-c", _CACHE_PROBE], env=env, capture_output=True,
                         text=True, check=True).stdout.split()
    cache, default = Path(out[0]), Path(out[1])
    assert cache == default and default.parts[-2:] == ("navlab", "numba")
    assert tmp_path in cache.parents and ROOT not in cache.parents
    assert list(cache.rglob("*.nbi")), "no numba index written to the user cache"
    env["NUMBA_CACHE_DIR"] = str(tmp_path / "given")
    out = subprocess.run([sys.executable, "-c", _CACHE_PROBE], env=env, capture_output=True,
                         text=True, check=True).stdout.split()
    assert Path(out[0]) == tmp_path / "given" and list((tmp_path / "given").rglob("*.nbi"))


def test_demo_knows_when_the_kernels_are_not_compiled_yet(tmp_path, monkeypatch):
    """The demo says a first run compiles (``kernels_compiled`` False) with an empty cache and
    not once the propagation kernel's index is there."""
    from navlab.demo import kernels_compiled

    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))
    assert not kernels_compiled()
    sub = tmp_path / "processing_abc"
    sub.mkdir()
    (sub / "_kernels.propagate_interval-479.py312.nbi").write_bytes(b"")
    assert kernels_compiled()
