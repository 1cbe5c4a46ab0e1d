"""The result report (navlab.report, navlab.plots.results, ``navlab report``): statistics
against independent computations, the files, and a real headless-browser rendering."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest
from scipy.stats import chi2

from navlab import nvector as nv
from navlab.data import Dataset, Series, Stream, Truth, write_dataset
from navlab.errors import InputError
from navlab.processing.result import Result
from navlab.report import innovation_stats, make_report, reference_errors, truth_errors
from navlab.rotations import R2zyx
from test_export import RADIUS, SPEED, circle_truth, solution_from_truth

SIG = (1.5, 0.2, 0.004)  # σ position [m], velocity [m/s], attitude [rad] of the synthetic run
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")


def _truth_series(t) -> Truth:
    tr = circle_truth(t)
    return Truth(t, {k: tr[k] for k in ("n_EB_E", "z_EB", "v_EB_N", "R_NB", "p_EB_E")})


def _innovations(rng, K, m, sigma, n_out=0):
    t = np.sort(rng.uniform(1.0, 299.0, K))
    S = np.broadcast_to(np.diag(np.full(m, sigma**2)), (K, m, m)).copy()
    e = rng.normal(0.0, sigma, (K, m))
    e[rng.choice(K, n_out, replace=False)] += 40 * sigma  # outliers
    nis = np.einsum("ki,kij,kj->k", e, np.linalg.inv(S), e)
    th = np.full(K, chi2.ppf(0.9999, m))
    return {"t": t, "innovation": e, "S": S, "nis": nis, "accepted": nis <= th, "threshold": th}


def synthetic_run(seed=11, M=600, dt=0.5):
    """Result whose errors are N(0, σ) with the stated σ (filter) and σ/2 (smoother), with
    innovations (two streams, outliers rejected), a sensor-error block with its truth, and a
    dataset with truth at 10 Hz and a GNSS position stream."""
    rng = np.random.default_rng(seed)
    t = np.arange(M) * dt + 0.25  # off the truth grid
    sols = []
    for f in (1.0, 0.5):
        s = (SIG[0] * f, SIG[1] * f, SIG[2] * f)
        bias_true = 1e-4 + 0 * t
        est = bias_true + rng.normal(0, 2e-5 * f, M)
        sols.append(solution_from_truth(
            t, dp_N=rng.normal(0, s[0], (M, 3)), dv_N=rng.normal(0, s[1], (M, 3)),
            drpy=rng.normal(0, s[2], (M, 3)), sig=s,
            sensors={"accel_bias": np.column_stack([est, est, est])},
            sigma_sensors={"accel_bias": np.full((M, 3), 2e-5 * f)}))
    inn = {"gnss": _innovations(rng, 300, 3, 1.5, n_out=3), "depth": _innovations(rng, 200, 1,
                                                                                   0.1)}
    rej = [(inn["gnss"]["t"][i], "gnss", inn["gnss"]["nis"][i]) for i in range(300)
           if not inn["gnss"]["accepted"][i]]
    res = Result(sols[0], sols[1], inn,
                 {"t": np.array([r[0] for r in rej]), "stream": [r[1] for r in rej],
                  "nis": np.array([r[2] for r in rej])},
                 {"gnss": np.array([0.5, 0.0, -1.0])}, {"accel_bias": ["x", "y", "z"]},
                 "config: synthetic", "ab" * 32)
    tt = np.arange(0.0, 302.0, 0.1)
    truth = _truth_series(tt)
    truth.sensor_errors = {"imu": Series(tt, {"accel_bias": np.full((tt.size, 3), 1e-4)},
                                         units={"accel_bias": "m/s^2"}, name="errors.imu")}
    tg = np.arange(1.0, 300.0, 1.0)
    pg = circle_truth(tg)["p_EB_E"] + rng.normal(0, 1.0, (tg.size, 3))
    gnss = Stream("gnss", "gnss_position", tg, {"p_ES_E": pg}, sigma=np.ones((tg.size, 3)))
    imu = Stream("imu", "imu", tt[1:], {"dtheta": np.zeros((tt.size - 1, 3)),
                                        "dv": np.zeros((tt.size - 1, 3)),
                                        "dt": np.full(tt.size - 1, 0.1)})
    return res, Dataset([imu, gnss], truth=truth)


@pytest.fixture(scope="module")
def run():
    return synthetic_run()


@pytest.fixture(scope="module")
def report(run, tmp_path_factory):
    res, ds = run
    out = tmp_path_factory.mktemp("report")
    return make_report(res, out, dataset=ds, title="synthetic run")


# ------------------------------------------------------------------------------ statistics


def test_truth_errors_exact_for_known_offsets():
    """Estimate = closed-form truth + known errors at off-grid times: recovered to the
    interpolation bound v²Δt²/(8R) (position), 1e-9 (attitude, constant-rate yaw)."""
    t = np.arange(0.0, 100.0, 0.37) + 0.05
    rng = np.random.default_rng(2)
    dp = rng.normal(0, 2.0, (t.size, 3))
    dv = rng.normal(0, 0.3, (t.size, 3))
    da = rng.normal(0, 0.01, (t.size, 3))
    s = solution_from_truth(t, dp_N=dp, dv_N=dv, drpy=da)
    err = truth_errors(s, _truth_series(np.arange(0.0, 101.0, 0.1)))
    sag = SPEED**2 * 0.1**2 / (8 * RADIUS)
    np.testing.assert_allclose(err.dp_N, dp, atol=sag + 1e-6)
    vel_bound = SPEED * (SPEED / RADIUS) ** 2 * 0.1**2 / 8  # v-chord error on the circle
    np.testing.assert_allclose(err.dv_N, dv, atol=vel_bound + 1e-9)
    np.testing.assert_allclose(err.drpy, da, atol=1e-9)


def test_truth_errors_skip_outside_truth_span():
    t = np.arange(0.0, 20.0, 1.0)
    s = solution_from_truth(t)
    err = truth_errors(s, _truth_series(np.linspace(5.0, 10.0, 51)))
    np.testing.assert_array_equal(err.t, np.arange(5.0, 11.0, 1.0))


def test_summary_statistics_match_independent_values(report, run):
    res, _ = run
    s = json.loads(report.summary_json.read_text())
    assert s == json.loads(json.dumps(report.summary))
    assert s["duration_s"] == pytest.approx(res.filter.t[-1] - res.filter.t[0])
    assert s["streams"] == ["depth", "gnss"] and s["solutions"] == ["filter", "smoother"]
    g = s["innovations"]["gnss"]
    inn = res.innovations["gnss"]
    acc = inn["accepted"]
    assert g["rejected"] == int((~acc).sum()) == s["rejected"]["gnss"] == 3
    assert g["mean_nis"] == pytest.approx(inn["nis"][acc].mean(), rel=1e-12)
    assert g["fraction_inside_3sigma"] == pytest.approx(
        np.mean(np.abs(inn["innovation"][acc]) <= 4.5), rel=1e-12)
    # a consistent stream: mean NIS within its χ² band (and the band is the χ² one)
    K = int(acc.sum())
    assert g["mean_nis_95"][0] == pytest.approx(chi2.ppf(0.025, 3 * K) / K)
    assert g["nis_consistent"] is True and s["innovations"]["depth"]["dof"] == 1
    for which, f in (("filter", 1.0), ("smoother", 0.5)):
        e = s["errors"][which]
        assert e["reference"] == "truth"
        n = e["samples"]
        # RMS of N(0, σ) samples: RMS/σ within 1 ± 5/√(2n) (five standard errors)
        tol = 5 / np.sqrt(2 * n)
        for ax, sg in (("north", SIG[0]), ("down", SIG[0]), ("v_east", SIG[1]),
                       ("yaw", SIG[2])):
            assert e[ax]["rms"] / (sg * f) == pytest.approx(1.0, abs=tol), (which, ax)
            assert e[ax]["mean_sigma"] == pytest.approx(sg * f)
        assert e["horizontal"]["mean_sigma"] == pytest.approx(np.sqrt(2) * SIG[0] * f)
        # horizontal RMS of two N(0,σ) components is √2 σ
        assert e["horizontal"]["rms"] / (np.sqrt(2) * SIG[0] * f) == pytest.approx(1, abs=tol)


def test_inconsistent_stream_is_flagged():
    rng = np.random.default_rng(4)
    d = _innovations(rng, 400, 2, 1.0)
    d["S"] = d["S"] * 0.5  # overconfident S: mean NIS ≈ 2·m
    d["nis"] = np.einsum("ki,kij,kj->k", d["innovation"], np.linalg.inv(d["S"]),
                         d["innovation"])
    st = innovation_stats(d)
    assert st["nis_consistent"] is False and st["mean_nis"] > st["mean_nis_95"][1]


def test_reference_stream_errors(run):
    """Scoring against a position stream (σ 1 m noise): RMS per axis ≈ √(σ_sol² + 1)."""
    res, ds = run
    g = ds.streams["gnss"]
    g0 = Stream("gnss0", "gnss_position", g.t, {"p_ES_E": g.fields["p_ES_E"]},
                sigma=np.ones((g.t.size, 3)))
    err = reference_errors(res.smoother, g0)
    n = err.t.size
    assert n == g.t.size
    rms = np.sqrt(np.mean(err.dp_N**2, axis=0))
    expected = np.sqrt((SIG[0] * 0.5) ** 2 + 1.0)
    # solution error is interpolated between samples (variance shrinks ≤ 2×): loose bound
    assert np.all(rms < expected * (1 + 5 / np.sqrt(2 * n)))
    assert np.all(rms > 1.0 * (1 - 5 / np.sqrt(2 * n)))


# ------------------------------------------------------------------------------- the files


class _Page(HTMLParser):
    def __init__(self):
        super().__init__()
        self.imgs, self.links, self.tags = [], [], set()

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        self.tags.add(tag)
        if tag == "img":
            self.imgs.append(a.get("src"))
        for k in ("href", "src"):
            if k in a:
                self.links.append(a[k])


def test_report_files_and_page(report):
    out = report.index.parent
    page = _Page()
    page.feed(report.index.read_text())
    expected = {"track.png", "position.png", "velocity.png", "attitude.png", "sigma.png",
                "error_position.png", "error_velocity.png", "error_attitude.png",
                "sensor_accel_bias.png", "innovations_gnss.png", "innovations_depth.png"}
    assert set(page.imgs) == expected
    assert {p.name for p in report.plots} == expected
    for f in expected:
        assert (out / f).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not any(re.match(r"[a-z]+://|//", u) for u in page.links), page.links
    assert "script" not in page.tags and "link" not in page.tags
    text = report.index.read_text()
    assert "synthetic run" in text and "accel_bias" in text


def test_report_plots_are_those_of_new_figures(report, run, tmp_path, monkeypatch):
    """The report draws each layout's figures on one reused figure: every PNG is pixel for
    pixel what a new figure per plot gives (the same report with the reuse switched off)."""
    import contextlib
    import io

    from PIL import Image

    import navlab.report.build as build

    monkeypatch.setattr(build, "reused_figures", contextlib.nullcontext)
    res, ds = run
    fresh = make_report(res, tmp_path, dataset=ds, title="synthetic run")
    assert [p.name for p in fresh.plots] == [p.name for p in report.plots]
    for a, b in zip(report.plots, fresh.plots, strict=True):
        pa, pb = (np.asarray(Image.open(io.BytesIO(p.read_bytes())).convert("RGB"))
                  for p in (a, b))
        assert pa.shape == pb.shape and np.array_equal(pa, pb), a.name


def test_report_without_truth_or_smoother(run, tmp_path):
    res, _ = run
    r2 = Result(res.filter, None, {}, {}, {}, {}, "", "")
    files = make_report(r2, tmp_path)
    s = json.loads(files.summary_json.read_text())
    assert s["errors"] == {} and s["solutions"] == ["filter"] and s["streams"] == []
    assert "error_position.png" not in s["plots"]


def test_report_bad_reference_names_streams(run, tmp_path):
    res, ds = run
    with pytest.raises(InputError, match=r"reference: no stream 'usbl'.*gnss"):
        make_report(res, tmp_path, dataset=ds, reference="usbl")


def test_cli_report_from_files(run, tmp_path):
    from typer.testing import CliRunner

    from navlab.cli import app

    res, ds = run
    res.write(tmp_path / "result.h5")
    write_dataset(tmp_path / "data.h5", ds)
    r = CliRunner().invoke(app, ["report", str(tmp_path / "result.h5"), "-o",
                                 str(tmp_path / "rep"), "--dataset", str(tmp_path / "data.h5"),
                                 "--reference", "gnss"])
    assert r.exit_code == 0, r.output
    s = json.loads((tmp_path / "rep" / "summary.json").read_text())
    assert s["errors"]["filter"]["reference"] == "gnss"
    assert s["dataset_matches_result"] is False  # the synthetic result names another hash
    assert "SHA-256 differs" in (tmp_path / "rep" / "index.html").read_text()
    r = CliRunner().invoke(app, ["report", str(tmp_path / "nope.h5"), "-o", str(tmp_path)])
    assert r.exit_code != 0 and "nope.h5" in r.output


# --------------------------------------------------------------------------------- browser

_CHECK = """<script>
window.addEventListener('load', function () {
  var imgs = document.images, ok = 0;
  for (var i = 0; i < imgs.length; i++) {
    var good = imgs[i].complete && imgs[i].naturalWidth > 0;
    imgs[i].setAttribute('data-loaded', good ? 'yes' : 'no');
    if (good) ok++;
  }
  document.body.setAttribute('data-images', imgs.length + '/' + ok);
});
</script>"""


def _chromium(*args, tmp):
    cmd = [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu",
           "--disable-background-networking", "--disable-component-update", "--disable-sync",
           "--no-first-run", f"--user-data-dir={tmp}", "--virtual-time-budget=5000", *args]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=60)


@pytest.mark.skipif(CHROMIUM is None, reason="chromium is not installed (Debian: apt-get "
                    "install chromium); the browser rendering test is skipped")
def test_report_renders_in_headless_chromium(report, tmp_path):
    out = report.index.parent
    html = report.index.read_text()
    check = out / "_check.html"
    check.write_text(html.replace("</body>", _CHECK + "</body>"))
    r = _chromium("--dump-dom", check.as_uri(), tmp=tmp_path / "prof")
    check.unlink()
    assert r.returncode == 0, r.stderr[-2000:]
    n = len(report.plots)
    m = re.search(r'data-images="(\d+)/(\d+)"', r.stdout)
    assert m, r.stdout[:2000]
    assert (int(m.group(1)), int(m.group(2))) == (n, n), r.stdout.count('data-loaded="no"')
    shot = tmp_path / "shot.png"
    r = _chromium(f"--screenshot={shot}", "--window-size=1200,2400", report.index.as_uri(),
                  tmp=tmp_path / "prof2")
    assert r.returncode == 0 and shot.is_file(), r.stderr[-2000:]
    import matplotlib.image as mpimg

    img = mpimg.imread(shot)[..., :3]
    assert img.shape[0] >= 2000 and img.shape[1] >= 1100
    # non-blank: plot lines in NavLab green and red are on the page
    green = (img[..., 1] > 0.4) & (img[..., 0] < 0.2) & (img[..., 2] < 0.2)
    red = (img[..., 0] > 0.8) & (img[..., 1] < 0.2) & (img[..., 2] < 0.2)
    assert green.sum() > 500 and red.sum() > 500
    if (d := Path("/tmp/J")).is_dir():  # keep a copy for a human look
        shutil.copy(shot, d / "report_screenshot.png")


def test_plot_functions_return_figures(run):
    from navlab.plots import results as rp

    res, ds = run
    fig = rp.plot_track(res, ds.truth, ds.streams)
    assert len(fig.axes[0].lines) >= 4
    import matplotlib.pyplot as plt

    plt.close(fig)
    fig = rp.plot_attitude(res, ds.truth)
    # the truth yaw curve is the truth's own (deg, unwrapped), drawn first on the yaw axis
    yaw, _, _ = R2zyx(ds.truth.R_NB)
    np.testing.assert_allclose(fig.axes[2].lines[0].get_ydata(), np.rad2deg(np.unwrap(yaw)))
    plt.close(fig)
    with pytest.raises(ValueError, match="quantity"):
        rp.plot_errors({}, "speed")
    # every rejected measurement is marked on every component axis, on or off scale
    fig = rp.plot_innovations(res, "gnss")
    n_rej = int((~res.innovations["gnss"]["accepted"]).sum())
    for ax in fig.axes:
        marks = [ln for ln in ax.lines if ln.get_color() == rp.REJECTED_COLOR]
        assert sum(len(ln.get_xdata()) for ln in marks) == n_rej
    plt.close(fig)


# ----------------------------------------------------------------------------- end to end


def test_end_to_end_filter_run_report(tmp_path):
    """A real filter + smoother run (test_result's car/GNSS case, with one outlier at 30 s):
    the report scores it against the simulated truth; a consistent filter has RMS/mean σ of
    order one, the smoother beats the filter, and the outlier is counted as rejected."""
    from navlab.processing.result import make_result
    from test_ins_filter import _world
    from test_result import _run

    run_, sm = _run()
    res = make_result(run_, sm)
    _, tr, _ = _world("car")
    sel = np.arange(0, tr.t.size, 5)
    R_EN = nv.n_E2R_EN(tr.n_EB_E[sel])
    R_NE = np.swapaxes(R_EN, -1, -2)
    truth = Truth(tr.t[sel], {"n_EB_E": tr.n_EB_E[sel], "z_EB": tr.z_EB[sel],
                              "v_EB_N": np.einsum("kij,kj->ki", R_NE, tr.v_EB_E[sel]),
                              "R_NB": R_NE @ tr.R_EB[sel]})
    files = make_report(res, tmp_path, dataset=Dataset([], truth=truth))
    s = files.summary
    assert s["rejected"] == {"gnss": 1} and s["innovations"]["gnss"]["rejected"] == 1
    f, m = s["errors"]["filter"], s["errors"]["smoother"]
    for ax in ("north", "east", "down", "v_north", "roll", "yaw"):
        assert 0.2 < f[ax]["rms"] / f[ax]["mean_sigma"] < 3.0, (ax, f[ax])
    assert m["horizontal"]["rms"] <= f["horizontal"]["rms"]
    assert 0.95 < s["innovations"]["gnss"]["fraction_inside_3sigma"] <= 1.0
    # what the initialisation found: stored in the result, in summary.json and on the page
    al = s["alignment"]
    assert al["mode"] == res.meta["alignment"]["mode"] and len(al["sigma_pos_m"]) == 3
    assert json.loads(files.summary_json.read_text())["alignment"] == al
    page = files.index.read_text()
    assert "<h2>Initialisation</h2>" in page and "roll, pitch, yaw [deg]" in page
    assert f"{al['yaw_deg']:.3f}" in page
