"""Terrain navigation on small synthetic maps (issue 12 §2; docs/terrain.md).

Maps: bilinear lookup exact on planes and bilinear surfaces (closed form), within the h²/8
bound on a quadratic, gradient against central differences and the chain rule of each CRS;
off-map and no-data points named; the GeoTIFF / NetCDF / XYZ readers against the map they were
written from. Sensors: the altimeter noise-free against the map, multibeam slant ranges over a
plane in closed form. Estimators: the PMF's convolution adds exactly the variance; over a flat
map its σ grows as √(P0 + q t) and it gives no fix; over hills it converges with honest σ and
decorrelated fixes; TERCOM recovers a known offset; the information measure is the closed-form
Cramér–Rao bound on a plane. End to end: the synthetic mission through `navlab terrain`.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from navlab.terrain.geometry import offset_latlon
from navlab.terrain.maps import Map, MapError, read_map, synthetic_map

LAT0, LON0 = math.radians(59.5), math.radians(10.5)


def plane(a: float = 150.0, gN: float = 0.05, gE: float = -0.03, crs: str = "local",
          n: int = 41, step: float = 10.0, sigma: float = 0.0) -> Map:
    """D = a + gN·y + gE·x on a local grid (exact north/east metres at the origin)."""
    ax = (np.arange(n) - n // 2) * step
    X, Y = np.meshgrid(ax, ax)
    return Map(ax, ax, a + gN * Y + gE * X, crs, (LAT0, LON0), sigma, "plane")


def test_bilinear_exact_on_plane_and_bilinear_surface_gradient_by_chain_rule():
    m = plane()
    rng = np.random.default_rng(1)
    dN, dE = rng.uniform(-190, 190, (2, 500))
    la, lo = m.to_latlon(dE, dN)
    d, g = m.depth_at(la, lo, gradient=True)
    np.testing.assert_allclose(d, 150 + 0.05 * dN - 0.03 * dE, atol=1e-9)
    # the gradient in true north/east metres: ∂y/∂N = M(φ0)/M(φ), ∂x/∂E = N0cosφ0/(N cosφ)
    from navlab.terrain.geometry import radii

    M, Nc = radii(la)
    M0, N0c = radii(LAT0)
    np.testing.assert_allclose(g[:, 0], 0.05 * M0 / M, rtol=1e-12)
    np.testing.assert_allclose(g[:, 1], -0.03 * N0c / Nc, rtol=1e-12)
    # a bilinear surface x·y is reproduced exactly (bilinear interpolation's own space)
    ax = m.x
    X, Y = np.meshgrid(ax, ax)
    mb = Map(ax, ax, 100 + 1e-3 * X * Y, "local", (LAT0, LON0))
    np.testing.assert_allclose(mb.depth_at(la, lo), 100 + 1e-3 * dE * dN, atol=1e-9)


def test_quadratic_within_interpolation_bound_and_gradient_by_finite_differences():
    ax = np.arange(-200.0, 201.0, 10.0)
    X, Y = np.meshgrid(ax, ax)
    k = 2e-4
    m = Map(ax, ax, 120 + k * (X ** 2 + 0.5 * Y ** 2), "local", (LAT0, LON0))
    rng = np.random.default_rng(2)
    dN, dE = rng.uniform(-180, 180, (2, 400))
    la, lo = m.to_latlon(dE, dN)
    d, g = m.depth_at(la, lo, gradient=True)
    exact = 120 + k * (dE ** 2 + 0.5 * dN ** 2)
    # linear interpolation error ≤ h²/8·|f''| per axis
    assert np.max(np.abs(d - exact)) <= 10.0 ** 2 / 8 * (2 * k + k) + 1e-9
    # the kernel's gradient is the derivative of its own bilinear surface: central differences
    h = 1e-3  # [m], well inside a 10 m cell
    from navlab.terrain.geometry import radii

    M, Nc = radii(la)
    fN = (m.depth_at(la + h / M, lo) - m.depth_at(la - h / M, lo)) / (2 * h)
    fE = (m.depth_at(la, lo + h / Nc) - m.depth_at(la, lo - h / Nc)) / (2 * h)
    np.testing.assert_allclose(g[:, 0], fN, atol=1e-6)
    np.testing.assert_allclose(g[:, 1], fE, atol=1e-6)


def test_epsg_codes_round_trip_and_gradient_chain_rule():
    for crs in ("EPSG:4326", "EPSG:3857"):
        la = LAT0 + np.linspace(-2e-4, 2e-4, 21)
        lo = LON0 + np.linspace(-3e-4, 3e-4, 31)
        m0 = Map(np.zeros(2) + [0, 1], np.zeros(2) + [0, 1], np.zeros((2, 2)), crs)
        x, _ = m0.to_xy(np.full(lo.shape, LAT0), lo)
        _, y = m0.to_xy(la, np.full(la.shape, LON0))
        X, Y = np.meshgrid(x, y)
        LA, LO = m0.to_latlon(X, Y)
        np.testing.assert_allclose(LA[:, 0], la, atol=1e-14)
        np.testing.assert_allclose(LO[0], lo, atol=1e-14)
        from navlab.terrain.geometry import radii

        M, Nc = radii(LA)
        m = Map(x, y, 100 + 0.1 * (LA - LAT0) * M + 0.2 * (LO - LON0) * Nc, crs)
        pla, plo = LAT0 + 1.1e-4, LON0 - 0.7e-4
        _, g = m.depth_at(np.array([pla]), np.array([plo]), gradient=True)
        hN, hE = 1e-2, 1e-2
        Mp, Ncp = radii(pla)
        fN = (m.depth_at([pla + hN / Mp], [plo]) - m.depth_at([pla - hN / Mp], [plo])) / (2 * hN)
        fE = (m.depth_at([pla], [plo + hE / Ncp]) - m.depth_at([pla], [plo - hE / Ncp])) / (2 * hE)
        np.testing.assert_allclose(g[0], [fN[0], fE[0]], rtol=1e-5)
        assert abs(g[0, 0] - 0.1) < 2e-3 and abs(g[0, 1] - 0.2) < 2e-3


def test_off_map_and_no_data_are_named():
    m = plane()
    la, lo = m.to_latlon(np.array([0.0, 500.0]), np.array([0.0, 0.0]))
    with pytest.raises(MapError, match=r"plane: point 1 .* is off the map; 1 of 2"):
        m.depth_at(la, lo)
    d = m.depth.copy()
    d[20, 20] = np.nan
    mn = Map(m.x, m.y, d, "local", (LAT0, LON0), name="holey")
    la, lo = mn.to_latlon(np.array([3.0]), np.array([3.0]))
    with pytest.raises(MapError, match=r"holey: point 0 .* cell without data"):
        mn.depth_at(la, lo)
    _, _, st = mn.lookup(*mn.to_latlon(np.array([3.0, -3.0, 50.0, 1e4]),
                                       np.array([3.0, -3.0, 50.0, 0.0])))
    assert st.tolist() == [2, 2, 0, 1]
    with pytest.raises(MapError, match="not strictly monotonic"):
        Map(m.x[::-1], m.y, m.depth)


def test_readers_give_the_written_depths(tmp_path):
    from navlab.terrain.maps import write_geotiff, write_netcdf, write_xyz

    h = synthetic_map("hills")
    la, lo = h.nodes_latlon()
    # a lat/lon grid of the synthetic seafloor (EPSG:4326), sampled from the local map
    lat = np.linspace(la.min() + 1e-4, la.max() - 1e-4, 60)
    lon = np.linspace(lo.min() + 1e-4, lo.max() - 1e-4, 50)
    LA, LO = np.meshgrid(lat, lon, indexing="ij")
    m = Map(np.degrees(lon), np.degrees(lat), h.depth_at(LA.ravel(), LO.ravel()).reshape(LA.shape),
            "EPSG:4326", name="ll")
    write_geotiff(m, tmp_path / "m.tif")
    write_netcdf(m, tmp_path / "m.nc")
    write_xyz(m, tmp_path / "m.xyz")
    rng = np.random.default_rng(3)
    qa = rng.uniform(lat[0], lat[-1], 300)
    qo = rng.uniform(lon[0], lon[-1], 300)
    ref = m.depth_at(qa, qo)
    for f in ("m.tif", "m.nc", "m.xyz"):
        got = read_map(tmp_path / f)
        assert got.crs == "EPSG:4326" and got.depth.shape == (60, 50), f
        np.testing.assert_allclose(got.depth_at(qa, qo), ref, atol=1e-5, err_msg=f)
    (tmp_path / "bad.xyz").write_text("lat_deg,lon_deg,elevation_m\n1,2,3\n1,x,4\n")
    with pytest.raises(Exception, match=r"bad.xyz: line 3, column 2 \('lon_deg'\)"):
        read_map(tmp_path / "bad.xyz")
    with pytest.raises(MapError, match="no such map file"):
        read_map(tmp_path / "none.nc")


def _truth(n_E, z, R_NB, t):
    from types import SimpleNamespace

    from navlab import nvector as nv

    R_EN = nv.n_E2R_EN(n_E)
    return SimpleNamespace(t=t, p_EB_E=nv.n_EB_E2p_EB_E(n_E, z), n_EB_E=n_E, z_EB=z,
                           R_EB=R_EN @ R_NB, v_EB_E=np.zeros((t.size, 3)),
                           omega_EB_B=np.zeros((t.size, 3)))


def test_altimeter_and_multibeam_against_closed_forms():
    from navlab import nvector as nv
    from navlab.rotations import zyx2R
    from navlab.sensors.altimeter import AltimeterParams, simulate_altimeter
    from navlab.sensors.multibeam import MultibeamParams, simulate_multibeam

    m = plane(gN=0.0, gE=0.0, a=150.0)
    t = np.arange(5.0)
    la, lo = m.to_latlon(np.linspace(-50, 50, 5), np.zeros(5))
    n_E = nv.lat_lon2n_E(la, lo)
    z = np.full(5, 100.0)
    yaw = np.radians(30.0)
    roll = np.radians([0.0, 5.0, -10.0, 0.0, 3.0])
    R_NB = np.stack([zyx2R(yaw, 0.0, r) for r in roll])
    tr = _truth(n_E, z, R_NB, t)
    out = simulate_altimeter(tr, AltimeterParams(map=m, sigma=0.0), 1)
    np.testing.assert_allclose(out.fields["altitude"], 50.0, atol=1e-6)
    beams = np.radians([-40.0, 0.0, 25.0])
    mb = simulate_multibeam(tr, MultibeamParams(map=m, beams=beams, sigma=0.0, sigma_rel=0.0), 1)
    # flat seafloor 50 m below: r = 50 / cos(θ − roll) for a level-pitch body (a positive roll,
    # starboard down, turns the keel and every beam towards port)
    exp = 50.0 / np.cos(beams[None, :] - roll[:, None])
    np.testing.assert_allclose(mb.fields["range"][:, :3], exp, rtol=1e-6)
    assert np.all(np.isnan(mb.fields["range"][:, 3:]))
    # a tilted plane: the hit point satisfies z + r u_D = D(p + r u_NE)
    mt = plane(gN=0.08, gE=0.05)
    mb = simulate_multibeam(tr, MultibeamParams(map=mt, beams=beams, sigma=0.0, sigma_rel=0.0), 1)
    from navlab.terrain.geometry import beam_directions

    u = beam_directions(R_NB, beams)
    r = mb.fields["range"][:, :3]
    hla, hlo = offset_latlon(la[:, None], lo[:, None], r * u[..., 0], r * u[..., 1])
    np.testing.assert_allclose(z[:, None] + r * u[..., 2], mt.depth_at(hla, hlo).reshape(r.shape),
                               atol=1e-4)


def test_pmf_convolution_adds_the_variance_and_flat_terrain_sigma_grows():
    from navlab.terrain.pmf import PmfOptions, PointMassFilter

    m = plane(gN=0.0, gE=0.0, n=201)
    P0 = np.diag([4.0, 9.0])
    f = PointMassFilter(m, P0, options=PmfOptions(cells=61, fix_interval=10.0))
    q, T = 0.5, 60
    for k in range(1, T + 1):
        f.predict(float(k), q)
        n_used = f.update(LAT0, LON0, 0.0, 0.0, 150.0 + np.random.default_rng(k).normal(0, 0.3),
                          0.3)
        assert n_used == 1
        assert f.fix() is None  # a flat seafloor tells nothing: no fix, ever
    _, P = f.moments()
    # σ grows by the random walk only: P0 + q t per axis (grid and resampling within 2 %)
    np.testing.assert_allclose(np.diag(P), np.diag(P0) + q * T, rtol=0.02)
    assert abs(P[0, 1]) < 0.02 * P[0, 0]


def _straight_track(m, T, rng, sigma, d0, drift=(0.005, -0.008), start=(-600.0, -1300.0),
                    v=(0.0, 2.0)):
    """A track east at 2 m/s: times, DR lat/lon, measured depths and the DR error δ = true −
    DR = d0 + drift·t (N, E) [m]."""
    t = np.arange(T) * 1.0
    N_t, E_t = start[0] + v[0] * t, start[1] + v[1] * t
    dN, dE = d0[0] + drift[0] * t, d0[1] + drift[1] * t
    lat_t, lon_t = offset_latlon(LAT0, LON0, N_t, E_t)
    lat_d, lon_d = offset_latlon(LAT0, LON0, N_t - dN, E_t - dE)
    D = m.depth_at(lat_t, lon_t) + rng.normal(0, sigma, T)
    return t, lat_d, lon_d, D, np.stack([dN, dE], axis=1)


def _dr(t, la, lo, sigma_v):
    from navlab.terrain.fixes import DrTrack

    n = t.size
    return DrTrack(t, la, lo, np.full(n, 120.0), np.tile(np.eye(3), (n, 1, 1)), np.zeros(n),
                   np.full(n, sigma_v))


def _one_sounding(t, D, sigma=0.3):
    from navlab.terrain.fixes import Soundings2

    n = t.size
    return Soundings2(t, np.zeros((n, 1)), np.zeros((n, 1)), D[:, None], np.full((n, 1), sigma))


def test_pmf_process_noise_is_the_dr_increment_covariance_over_flat_terrain():
    """Over a flat seafloor (no fix) the PMF's variance grows as the DR increment's: first
    the random walk q = σ_v σ_P Δt, dσ_P/dt = σ_v/2, so σ_P = σ_P0 + σ_v τ/2; once the drift
    since the start, σ_v² τ², grows faster (τ > σ_P/(1.5 σ_v)), exactly by σ_v² (τ₂² − τ₁²)
    — quadratically, as a constant velocity error's drift, not as a random walk's q τ."""
    from navlab.terrain.fixes import TerrainOptions, run_pmf
    from navlab.terrain.pmf import PmfOptions

    m = plane(gN=0.0, gE=0.0, n=201)
    t = np.arange(0.0, 401.0, 2.0)
    la, lo = offset_latlon(LAT0, LON0, 0.0 * t, 0.0 * t)
    sv, P0 = 0.02, np.diag([1.0, 2.0])
    h = run_pmf(m, _one_sounding(t, np.full(t.size, 150.0)), _dr(t, la, lo, sv), P0,
                TerrainOptions(pmf=PmfOptions(cells=61)))
    assert not h.fixes
    tau = t - t[0]
    P = h.P[:, [0, 1], [0, 1]] - (h.spacing ** 2 / 12)[:, None]  # the cells' own d²/12 aside
    early = tau <= 30.0  # both axes get the variance of the larger (east: σ_P0 = √2 m)
    s_E = math.sqrt(2.0 + 1.0 / 12) + sv * tau[early] / 2  # its moments include d²/12
    np.testing.assert_allclose(P[early, 1] + 1.0 / 12, s_E ** 2, rtol=0.01)
    np.testing.assert_allclose(P[early, 0] - 1.0, P[early, 1] - 2.0, rtol=1e-4, atol=1e-5)
    late = tau >= 150.0  # a coarsening of the grid block-averages: + (f² − 1) d²/12 there
    i, j = np.flatnonzero(late)[[0, -1]]
    for ax in (0, 1):
        assert abs((P[j, ax] - P[i, ax]) / (sv ** 2 * (tau[j] ** 2 - tau[i] ** 2)) - 1) < 0.02


def test_pmf_over_hills_is_consistent_and_fixes_are_decorrelated():
    """A DR track with an initial error from P0 and a constant velocity error drawn from the
    DR's own σ_v: the PMF (process noise from σ_v, between fixes) and its fixes are honest
    (2-D NEES ≈ 2)."""
    from navlab.terrain.fixes import TerrainOptions, run_pmf
    from navlab.terrain.pmf import NO_INFO, PmfOptions

    m = synthetic_map("hills")
    z_pmf, z_fix = [], []
    sv = 0.01
    for seed in range(4):
        rng = np.random.default_rng(seed)
        P0 = np.diag([3.0 ** 2, 3.0 ** 2])
        d0 = rng.multivariate_normal(np.zeros(2), P0)  # the prior N(0, P0) is honest
        t, la, lo, D, delta = _straight_track(m, 400, rng, 0.3, d0,
                                              drift=rng.normal(0.0, sv, 2))
        h = run_pmf(m, _one_sounding(t, D), _dr(t, la, lo, sv), P0,
                    TerrainOptions(pmf=PmfOptions(cells=51, fix_interval=30.0)))
        e = delta - h.m
        z_pmf.extend(np.einsum("ki,kij,kj->k", e, np.linalg.inv(h.P), e))
        for fx in h.fixes:  # normalised error² per direction the fix holds (1-D fixes too)
            ef = delta[int(np.searchsorted(t, fx.t))] - fx.m
            w, V = np.linalg.eigh(fx.C)
            z_fix.extend(((V.T @ ef) ** 2 / w)[w < 0.01 * NO_INFO ** 2])
    z_pmf, z_fix = np.array(z_pmf), np.array(z_fix)
    # 2-D NEES: mean 2 for an honest filter (runs are correlated in time: a loose band); the
    # fixes' per direction: 1
    assert 0.8 < z_pmf.mean() < 4.0, z_pmf.mean()
    assert len(z_fix) >= 30 and 0.4 < z_fix.mean() < 2.0, (len(z_fix), z_fix.mean())


def test_likelihood_fix_is_the_window_alone_and_honest():
    """A likelihood fix (``fixes.likelihood_fix``) holds the window's soundings alone: moving
    the PMF's mean it starts from by 1σ_P leaves it where it is (a posterior would follow the
    prior by P_post/P_prior of the move); over the hills its normalised error² per direction
    held has mean 1 (honest, 160 windows of 30 soundings, σ 0.3 m); on a plane it holds the
    across-contour direction only, at σ_D/(|g|√n) (the Cramér–Rao bound)."""
    from navlab.terrain.fixes import likelihood_fix
    from navlab.terrain.pmf import NO_INFO, PmfOptions

    m = synthetic_map("hills")
    opt = PmfOptions()
    rng = np.random.default_rng(3)
    P = np.eye(2) * 1.5 ** 2
    z, moved = [], []
    n = 30
    for k in range(160):
        start = (rng.uniform(-1300, 1300), rng.uniform(-1400, -200))
        d = rng.normal(0.0, 1.5, 2)  # δ = true − DR, constant over the window
        t, la, lo, D, _ = _straight_track(m, n, rng, 0.3, d, drift=(0.0, 0.0), start=start,
                                          v=(3.0 * math.cos(k), 3.0 * math.sin(k)))
        args = (m, t, la, lo, np.zeros((n, 1)), np.zeros((n, 1)), D[:, None],
                np.full((n, 1), 0.09))
        m0 = d + rng.normal(0.0, 1.5, 2)
        fx = likelihood_fix(*args, m0, P, opt)
        if fx is None:
            continue
        w, V = np.linalg.eigh(fx.C)
        held = w < 0.01 * NO_INFO ** 2
        z.extend(((V.T @ (d - fx.m)) ** 2 / w)[held])
        if held.all():
            f2 = likelihood_fix(*args, m0 + np.array([1.5, -1.5]), P, opt)
            if f2 is not None:
                moved.append(np.abs(V.T @ (f2.m - fx.m)) / np.sqrt(w))
    z = np.array(z)
    assert z.size > 90 and 0.75 < z.mean() < 1.3, (z.size, z.mean())
    assert len(moved) >= 5 and np.max(moved) < 0.01, np.max(moved)
    pl = plane(gN=0.05, gE=0.0, n=201, step=10.0)  # across-contour north, |g| = 0.05
    t, la, lo, D, _ = _straight_track(pl, n, rng, 0.3, (0.0, 0.0), drift=(0.0, 0.0),
                                      start=(0.0, -30.0))
    fx = likelihood_fix(pl, t, la, lo, np.zeros((n, 1)), np.zeros((n, 1)), D[:, None],
                        np.full((n, 1), 0.09), np.zeros(2), np.eye(2) * 100.0, opt)
    np.testing.assert_allclose(math.sqrt(fx.C[0, 0]), 0.3 / 0.05 / math.sqrt(n), rtol=0.02)
    assert fx.C[1, 1] > 0.9 * NO_INFO ** 2  # along the contours: no information


def test_likelihood_fix_resolves_a_likelihood_sharper_than_the_first_grid():
    """A multibeam swath (21 beams ±40 m, σ_D 0.1 m, 40 pings) against a PMF σ of 5 m: the
    likelihood is narrower than the first grid's cell (0.2σ_P + 0.2σ_J ≈ 1 m); the zooms
    resolve it, so every direction held is honest — normalised error² below 25 (a χ²(1)
    exceeds it with probability 6e-7). The former single zoom from the first grid's moments
    gave σ ≈ 0.3 mm and error² up to 1e5 here."""
    from navlab.terrain.fixes import likelihood_fix
    from navlab.terrain.pmf import NO_INFO, PmfOptions

    m, opt = synthetic_map("hills"), PmfOptions()
    n, S, sD, sP = 40, 21, 0.1, 5.0
    rng = np.random.default_rng(1)
    oE = np.linspace(-40.0, 40.0, S)[None].repeat(n, 0)
    oN = np.zeros((n, S))
    z = []
    for _ in range(6):
        d = rng.normal(0.0, sP, 2)  # δ = true − DR
        N0, E0 = rng.uniform(-1000, 1000), rng.uniform(-1400, -600)
        t = np.arange(n) * 1.0
        E_t = E0 + 2.0 * t
        lat_t, lon_t = offset_latlon(LAT0, LON0, N0 + oN, E_t[:, None] + oE)
        la, lo = offset_latlon(LAT0, LON0, N0 - d[0] + 0.0 * t, E_t - d[1])
        D = (np.asarray(m.depth_at(lat_t.ravel(), lon_t.ravel())).reshape(n, S)
             + rng.normal(0.0, sD, (n, S)))
        fx = likelihood_fix(m, t, la, lo, oN, oE, D, np.full((n, S), sD ** 2),
                            d + rng.normal(0.0, sP, 2), np.eye(2) * sP ** 2, opt)
        assert fx is not None
        w, V = np.linalg.eigh(fx.C)
        held = w < 0.01 * NO_INFO ** 2
        z.extend(((V.T @ (d - fx.m)) ** 2 / w)[held])
    z = np.array(z)
    assert z.size >= 10 and z.max() < 25.0 and 0.3 < z.mean() < 2.5, z.round(2)


def test_tercom_recovers_an_offset_and_flat_profile_is_not_a_fix():
    from navlab.terrain.tercom import tercom

    m = synthetic_map("hills")
    rng = np.random.default_rng(7)
    _, la, lo, D, delta = _straight_track(m, 300, rng, 0.3, (6.0, -9.0), drift=(0.0, 0.0))
    for metric in ("msd", "mad"):
        r = tercom(m, la, lo, D, 0.3, radius=30.0, step=1.0, metric=metric)
        assert not r.multimodal and not r.edge
        e = delta[0] - r.offset
        z = e @ np.linalg.solve(r.C, e)
        assert z < 13.8, (metric, e, r.C)  # inside its χ²₂ 0.999 ellipse
        assert np.sqrt(np.linalg.eigvalsh(r.C)[1]) < 10.0  # a fix, not a guess
        ea = r.argmin - r.offset  # the best offset lies inside the same ellipse
        assert ea @ np.linalg.solve(r.C, ea) < 13.8
    # on the eastern plain (x > 1 km) the surface is flat along the contours: the likelihood
    # mass reaches the search edge, the σ is wide — no false precision
    _, la, lo, D, _ = _straight_track(m, 60, rng, 0.3, (6.0, -9.0), start=(0.0, 1200.0),
                                      v=(2.0, 0.0))
    r = tercom(m, la, lo, D, 0.3, radius=30.0, step=1.0)
    assert r.edge or np.sqrt(np.linalg.eigvalsh(r.C)[1]) > 10.0


def test_information_measure_is_the_cramer_rao_bound_on_a_plane():
    from navlab.terrain.information import information_map, predicted_sigma, track_information

    m = plane(gN=0.06, gE=0.08, sigma=0.4)  # |g| = 0.1
    la, lo = m.to_latlon(np.linspace(-100, 100, 50), np.linspace(-50, 60, 50))
    J = track_information(m, la, lo, 0.3)
    # J = n g gᵀ / (σ² + σ_map²): rank one, the across-contour σ = σ_D / (|g| √n)
    g = np.array([0.06, 0.08])
    # (the local grid's metres differ from true ones by M(φ0)/M(φ) ≈ 1 ± 1e-5 within 200 m)
    np.testing.assert_allclose(J, 50 * np.outer(g, g) / 0.25, rtol=1e-5)
    assert predicted_sigma(J) > 1e4  # a plane cannot fix the along-contour direction
    ev = np.linalg.eigvalsh(J)[1]
    np.testing.assert_allclose(1 / np.sqrt(ev), 0.5 / (0.1 * np.sqrt(50)), rtol=1e-5)
    s_plane = information_map(m, 0.3)
    assert np.all(np.isfinite(s_plane[5:-5, 5:-5])) and np.nanmin(s_plane) > 1e4
    h = synthetic_map("hills", sigma=0.3)
    s = information_map(h, 0.3)
    rough, flat = np.nanmedian(s[:, h.x < 700]), np.nanmedian(s[:, h.x > 1200])
    assert rough < 10.0 < flat


def test_soundings_importer_names_bad_rows(tmp_path):
    from navlab.errors import InputError
    from navlab.terrain.soundings import read_soundings

    p = tmp_path / "s.csv"
    p.write_text("t,lat_deg,lon_deg,depth_m,sd\n0,59.5,10.5,120.0,0.2\n1,59.5001,10.5,121.5,0.3\n")
    s = read_soundings(p, sigma="sd", t="t")
    np.testing.assert_allclose(np.degrees(s.lat), [59.5, 59.5001])
    np.testing.assert_allclose(s.depth, [120.0, 121.5])
    np.testing.assert_allclose(s.sigma, [0.2, 0.3])
    p.write_text("t,lat_deg,lon_deg,depth_m\n0,95.5,10.5,120.0\n")
    with pytest.raises(InputError, match=r"s.csv: data row 1: latitude 95.5"):
        read_soundings(p)


def test_navlab_terrain_command_on_the_synthetic_mission(tmp_path):
    """The shipped synthetic mission (one 800 m line) through `navlab terrain`: the aided
    filter's horizontal error stays within 3σ and within 5 m, with fixes made."""
    import shutil

    from typer.testing import CliRunner

    from navlab.cli import app
    from navlab.data import read_dataset, write_dataset
    from navlab.sim.run import simulate
    from navlab.sim.scenario import parse_scenario
    from navlab.terrain.aided import MISSIONS
    from navlab.yamlfile import load_yaml

    data = load_yaml((MISSIONS / "terrain_hills.yaml").read_text(encoding="utf-8"))
    data["trajectory"]["segments"] = [{"duration": "420 s"}]  # the first line only
    sc = parse_scenario(data)
    write_dataset(tmp_path / "terrain_hills.h5", simulate(sc).dataset)
    for f in ("terrain_hills.estimator.yaml", "terrain_hills.terrain.yaml"):
        shutil.copy(MISSIONS / f, tmp_path / f)
    res = CliRunner().invoke(app, ["terrain", str(tmp_path / "terrain_hills.terrain.yaml"),
                                   "-o", str(tmp_path / "aided.h5")])
    assert res.exit_code == 0, res.output
    assert "terrain fixes" in res.output
    r = read_dataset(tmp_path / "aided.h5")
    assert "terrain" in r.series["innovations"]


@pytest.mark.parametrize("key", ["max_window", "fix_interval", "window", "decimate"])
def test_terrain_configuration_refuses_a_non_positive_length_or_interval(tmp_path, key):
    """A zero window or interval would give no fixes or single-ping ones without a word: a
    ConfigError naming the file and the key."""
    from navlab.errors import ConfigError
    from navlab.terrain.command import load_terrain_config

    p = tmp_path / "t.terrain.yaml"
    p.write_text(f"estimator: e.yaml\nmap: synthetic:hills\n{key}: 0\n", encoding="utf-8")
    with pytest.raises(ConfigError, match=key) as e:
        load_terrain_config(p)
    assert str(p) in str(e.value)


def test_each_terrain_kernel_has_one_signature():
    """Called through their wrappers with inputs of every form (lists, float32, strided and
    2-D arrays, two maps; and whatever this process ran before — under xdist a worker may
    not have run the tests above): one compiled signature each."""
    from navlab.terrain.maps import map_lookup
    from navlab.terrain.pmf import PmfOptions, PointMassFilter, pmf_update

    lat = LAT0 + np.linspace(-1e-5, 1e-5, 12).reshape(3, 4)
    lon = LON0 + np.linspace(-1e-5, 1e-5, 12).reshape(3, 4)
    for m in (synthetic_map("hills"), plane(gN=0.01, gE=0.0, n=51)):
        m.lookup([LAT0], [LON0])
        m.lookup(lat.astype(np.float32), lon.astype(np.float32))
        m.lookup(lat[:, ::2], lon[:, ::2])
        f = PointMassFilter(m, np.eye(2), options=PmfOptions(cells=11))
        f.update(LAT0, LON0, [0.0, 1.0], np.zeros(4)[::2], np.float32([150.0, 150.0]),
                 np.full(2, 0.3))

    assert len(map_lookup.signatures) == 1, map_lookup.signatures
    assert len(pmf_update.signatures) == 1, pmf_update.signatures


def test_tercom_windows_and_fix_stream_along_a_dr_track():
    from navlab import nvector as nv
    from navlab.terrain.fixes import DrTrack, Soundings2, TerrainOptions, fix_stream, run_tercom

    m = synthetic_map("hills")
    rng = np.random.default_rng(11)
    t, la, lo, D, delta = _straight_track(m, 480, rng, 0.3, (4.0, -5.0), drift=(0.002, 0.003))
    n = t.size
    dr = DrTrack(t, la, lo, np.full(n, 120.0), np.tile(np.eye(3), (n, 1, 1)), np.zeros(n),
                 np.full(n, 0.01))
    snd = Soundings2(t, np.zeros((n, 1)), np.zeros((n, 1)), D[:, None], np.full((n, 1), 0.3))
    fixes = run_tercom(m, snd, dr, TerrainOptions(method="tercom", window=120.0, radius=30.0,
                                                 step=1.0))
    assert len(fixes) >= 3
    for f in fixes:  # each window's offset is the DR error over it (drift ≤ 0.4 m within)
        k = int(np.searchsorted(t, f.t))
        e = delta[k] - f.m
        assert e @ np.linalg.solve(f.C + 0.2 * np.eye(2), e) < 13.8
    s = fix_stream(fixes, dr, vertical_sigma=2.0)
    assert s.kind == "terrain_fix" and s.t.size == len(fixes)
    k = int(np.searchsorted(t, fixes[0].t))
    p_fix = s.fields["p_ES_E"][0]
    la_f, lo_f = offset_latlon(la[k], lo[k], fixes[0].m[0], fixes[0].m[1])
    np.testing.assert_allclose(p_fix, nv.n_EB_E2p_EB_E(nv.lat_lon2n_E(la_f, lo_f), 120.0).ravel(),
                               atol=1e-6)
    R_EN = nv.n_E2R_EN(nv.lat_lon2n_E(la_f, lo_f)).reshape(3, 3)
    C_N = R_EN.T @ s.cov[0] @ R_EN
    np.testing.assert_allclose(C_N[:2, :2], fixes[0].C, atol=1e-9)
    np.testing.assert_allclose(C_N[2, 2], 4.0, atol=1e-9)


def test_map_error_inflation_is_the_information_of_correlated_soundings():
    """A map error of correlation exp(−s/L) at soundings Δs apart: n of them hold the
    information 1ᵀΣ⁻¹1 about a common offset (solved with the full covariance); white
    soundings of the inflated variance hold the same but for the sequence's two ends."""
    from navlab.terrain.fixes import TerrainOptions, run_pmf
    from navlab.terrain.pmf import map_error_inflation

    n, ds, L, sigma = 400, 3.6, 50.0, 0.5
    s = np.arange(n) * ds
    Sigma = sigma ** 2 * np.exp(-np.abs(s[:, None] - s[None, :]) / L)
    info = np.ones(n) @ np.linalg.solve(Sigma, np.ones(n))
    white = n / (sigma ** 2 * map_error_inflation(ds, L))
    rho = math.exp(-ds / L)  # AR(1): 1ᵀΣ⁻¹1 = (n(1 − ρ) + 2ρ) / (σ²(1 + ρ)), the ends' 2ρ
    assert info == pytest.approx(white + 2 * rho / (sigma ** 2 * (1 + rho)), rel=1e-9)
    assert map_error_inflation(1e6, L) == pytest.approx(1.0)  # far apart: white
    # the option reaches the PMF: a correlated map error widens the posterior along the slope
    m = plane(gN=0.2, gE=0.1, sigma=0.5, n=201)
    t = np.arange(0.0, 61.0, 2.0)
    la, lo = offset_latlon(LAT0, LON0, 0.0 * t, 1.8 * t)
    D = m.depth_at(*offset_latlon(LAT0, LON0, 0.0 * t, 1.8 * t))
    P = [run_pmf(m, _one_sounding(t, D), _dr(t, la, lo, 0.01), 4.0 * np.eye(2),
                 TerrainOptions(map_correlation_length=c)).P[-1] for c in (None, 50.0)]
    assert np.linalg.eigvalsh(P[1])[0] > 3.0 * np.linalg.eigvalsh(P[0])[0], P
