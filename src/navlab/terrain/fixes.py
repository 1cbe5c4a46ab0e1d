"""Terrain fixes along a dead-reckoned track: soundings from an altimeter or multibeam stream,
the point-mass filter or TERCOM over them, and the fixes as a ``terrain_fix`` stream.

The DR track is any navigation solution sampled at times ``t`` (arrays ``lat``, ``lon`` [rad],
``z`` depth [m], ``R_NB`` (M,3,3), ``sigma_z`` [m] and ``sigma_v`` the horizontal velocity σ
[m/s] (of its largest horizontal axis), :class:`DrTrack`) — in ``navlab terrain`` the free
DVL-INS filter of the same data (:mod:`navlab.terrain.aided`). Soundings
(:func:`soundings`): an altimeter's ``D = z_S + altitude`` below the sensor point,
``z_S = z + [R_NB p_BS_B]_D``, offset ``[R_NB p_BS_B]_NE``; a multibeam beam's
``D = z_S + r u_D`` at offset ``[R_NB p_BS_B]_NE + r u_NE``, σ² = σ_sensor² (× u_D² for a
beam) + σ_z².

Process noise of the PMF: the covariance of the DR error's increment over the time the PMF
remembers. The DR position error grows by the DR velocity error, ``δ(t + T) − δ(t) ≈ δv T``
for T short beside the velocity error's correlation time (DVL bias and scale factor, heading
error: hours), so its increment over T has the covariance ``σ_v² T²`` per axis (σ_v the DR
filter's own horizontal velocity σ, its largest axis, floor ``v_floor``). A PMF of σ_P
remembers its soundings for ``T_m = σ_P / σ_v`` — the time the drift needs to move one σ_P;
older soundings are where the DR error no longer is — and the random walk that adds the
increment covariance over T_m, ``σ_v² T_m² = σ_P²``, adds ``q = σ_v σ_P Δt`` per step
(σ_P of the PMF's largest axis). A random walk's Markov prediction cannot hold a persistent
drift over longer than T_m (a smaller q would let the PMF's mean lag a constant drift by
more than its σ; a larger one forgets soundings it still may use). When no fix is made, the
drift since the last fix, ``σ_v² τ²``, outgrows that, and each step adds
``σ_v² (τ_k² − τ_{k−1}²)`` whenever that is larger — over a flat stretch of any length the
PMF's σ grows as the drift does (``docs/terrain.md``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from navlab import nvector as nv
from navlab.data import Stream

from .geometry import offset_latlon
from .maps import Map
from .pmf import NO_INFO, Fix, PmfOptions, PointMassFilter
from .tercom import tercom

#: most zooms of :func:`likelihood_fix`'s grid (one past an unresolved peak: 10× finer)
ZOOMS = 6

Array = NDArray[np.float64]

__all__ = ["DrTrack", "Soundings2", "TerrainOptions", "fix_stream", "likelihood_fix", "run_pmf",
           "run_tercom", "soundings"]


@dataclass(frozen=True)
class DrTrack:
    """A dead-reckoned track of the body origin: ``t`` (M,) [s], ``lat``, ``lon`` [rad],
    ``z`` [m], ``R_NB`` (M,3,3), ``sigma_z`` [m], ``sigma_v`` [m/s] (the largest horizontal
    axis)."""

    t: Array
    lat: Array
    lon: Array
    z: Array
    R_NB: Array
    sigma_z: Array
    sigma_v: Array

    def at(self, t: Array) -> DrTrack:
        """The track linearly interpolated to ``t`` (attitude: the nearest sample)."""
        t = np.asarray(t, dtype=float)
        k = np.clip(np.searchsorted(self.t, t), 0, self.t.size - 1)
        kp = np.clip(k - 1, 0, self.t.size - 1)
        near = np.where(np.abs(self.t[kp] - t) < np.abs(self.t[k] - t), kp, k)
        f = {n: np.interp(t, self.t, getattr(self, n))
             for n in ("lat", "lon", "z", "sigma_z", "sigma_v")}
        return DrTrack(t, f["lat"], f["lon"], f["z"], self.R_NB[near], f["sigma_z"],
                       f["sigma_v"])


@dataclass(frozen=True)
class Soundings2:
    """Soundings per epoch: ``t`` (K,), offsets ``o_N``, ``o_E`` [m] from the DR body
    position, measured seafloor ``depth`` [m] and ``sigma`` [m], each (K, S) (NaN unused)."""

    t: Array
    o_N: Array
    o_E: Array
    depth: Array
    sigma: Array


@dataclass(frozen=True)
class TerrainOptions:
    """``method`` ``pmf`` or ``tercom``; ``dr``: the DR track is the free run's RTS-smoothed
    solution (``"smoothed"``: its errors change smoothly, the soundings of a window keep their
    relative positions) or its filtered one (``"filtered"``: corrected at every update);
    ``pmf`` options; ``velocity_floor`` [m/s]: the least
    DR velocity σ of the process noise (module docstring); ``map_correlation_length`` [m]:
    the map error's correlation length along the track (its σ inflated per sounding by
    :func:`~navlab.terrain.pmf.map_error_inflation` of the distance since the previous ping;
    ``None``: white); ``vertical_sigma`` [m] of the
    fixes' depth (taken from the DR track); ``decimate``: use every n-th ping; TERCOM:
    ``window`` [s], ``radius``, ``step`` [m], ``metric``, ``max_fix_sigma`` [m]. ``fix``: how
    the PMF makes its fixes — ``"likelihood"`` (the soundings since the last fix alone,
    :func:`likelihood_fix`) or ``"decorrelated"`` (posterior minus the shadow prior,
    :meth:`~navlab.terrain.pmf.PointMassFilter.fix`); ``max_window`` [s]: the oldest sounding a
    likelihood fix uses (the DR error must stay nearly constant over its window)."""

    method: str = "pmf"
    dr: str = "smoothed"
    fix: str = "likelihood"
    max_window: float = 120.0
    pmf: PmfOptions = field(default_factory=PmfOptions)
    velocity_floor: float = 0.001
    map_correlation_length: float | None = None
    vertical_sigma: float = 1.0
    decimate: int = 1
    window: float = 120.0
    radius: float = 60.0
    step: float = 2.0
    metric: str = "msd"
    max_fix_sigma: float = 30.0

    def __post_init__(self) -> None:
        if self.method not in ("pmf", "tercom"):
            raise ValueError(f"terrain method must be 'pmf' or 'tercom', got {self.method!r}")
        if self.dr not in ("smoothed", "filtered"):
            raise ValueError(f"terrain dr must be 'smoothed' or 'filtered', got {self.dr!r}")
        if self.fix not in ("likelihood", "decorrelated"):
            raise ValueError(f"terrain fix must be 'likelihood' or 'decorrelated', got "
                             f"{self.fix!r}")
        if self.decimate < 1:
            raise ValueError(f"terrain decimate must be ≥ 1, got {self.decimate}")


def soundings(stream: Stream, dr: DrTrack, decimate: int = 1) -> Soundings2:
    """The soundings of an ``altimeter`` or ``multibeam`` stream along the DR track (module
    docstring); samples with quality 0 or outside the track's time span are left out."""
    t = np.asarray(stream.t, dtype=float)
    keep = (t >= dr.t[0]) & (t <= dr.t[-1])
    if stream.quality is not None:
        keep &= np.asarray(stream.quality) > 0
    idx = np.flatnonzero(keep)[::decimate]
    tr = dr.at(t[idx])
    lever = np.einsum("kij,j->ki", tr.R_NB, np.asarray(stream.p_BS_B, dtype=float))
    z_S = tr.z + lever[:, 2]
    sig = np.asarray(stream.sigma, dtype=float)[idx] if stream.sigma is not None else None
    if stream.kind == "altimeter":
        alt = np.asarray(stream.fields["altitude"], dtype=float)[idx]
        s_alt = sig[:, 0] if sig is not None else np.zeros(idx.size)
        return Soundings2(t[idx], lever[:, :1], lever[:, 1:2], (z_S + alt)[:, None],
                          np.sqrt(s_alt ** 2 + tr.sigma_z ** 2)[:, None])
    if stream.kind == "multibeam":
        r = np.asarray(stream.fields["range"], dtype=float)[idx]
        th = np.asarray(stream.fields["beam_angle"], dtype=float)[idx]
        u_S = np.stack([np.zeros_like(th), np.sin(th), np.cos(th)], axis=-1)
        R_NS = tr.R_NB @ np.asarray(stream.R_BS, dtype=float)
        u_N = np.einsum("kij,kbj->kbi", R_NS, u_S)
        s_r = sig if sig is not None else np.zeros_like(r)
        return Soundings2(t[idx], lever[:, :1] + r * u_N[..., 0], lever[:, 1:2] + r * u_N[..., 1],
                          z_S[:, None] + r * u_N[..., 2],
                          np.sqrt((s_r * u_N[..., 2]) ** 2 + tr.sigma_z[:, None] ** 2))
    raise ValueError(f"stream {stream.name!r}: kind {stream.kind!r} gives no soundings "
                     "(altimeter or multibeam)")


@dataclass
class PmfHistory:
    """Per epoch: ``t``, the PMF mean ``m`` (K,2) and covariance ``P`` (K,2,2) of the DR
    error, ``multimodal`` (K,), grid ``spacing`` (K,) [m]; the fixes ``fixes``."""

    t: Array
    m: Array
    P: Array
    multimodal: NDArray[np.bool_]
    spacing: Array
    fixes: list


def run_pmf(m: Map, snd: Soundings2, dr: DrTrack, P0: Array,
            opt: TerrainOptions | None = None) -> PmfHistory:
    """The point-mass filter over the soundings; ``P0`` (2,2) [m²] the DR error's prior at
    the first sounding (the DR's own horizontal covariance there). Process noise: the DR
    increment covariance over the PMF's memory (module docstring)."""
    opt = opt or TerrainOptions()
    tr = dr.at(snd.t)
    f = PointMassFilter(m, P0, t0=float(snd.t[0]), options=opt.pmf)
    K = snd.t.size
    hm, hP = np.empty((K, 2)), np.empty((K, 2, 2))
    mm, sp = np.zeros(K, bool), np.empty(K)
    fixes = []
    sv = np.maximum(np.asarray(tr.sigma_v, dtype=float), opt.velocity_floor)
    t_ref = float(snd.t[0])  # the last fix (the prior's time before the first)
    factor = np.ones(K)
    k0 = 0  # the first sounding since the last fix (likelihood fixes)
    if opt.map_correlation_length:  # along-track spacing of the pings on the DR track
        from .pmf import map_error_inflation

        ds = np.hypot(*nv.delta(nv.lat_lon2n_E(tr.lat[:-1], tr.lon[:-1]),
                                nv.lat_lon2n_E(tr.lat[1:], tr.lon[1:]))[0][:, :2].T)
        factor[1:] = map_error_inflation(ds, opt.map_correlation_length)
        factor[0] = factor[1] if K > 1 else 1.0
    for k in range(K):
        if k:
            a, b = float(snd.t[k - 1]) - t_ref, float(snd.t[k]) - t_ref
            s_P = math.sqrt(max(float(np.linalg.eigvalsh(hP[k - 1])[1]), 0.0))
            f.predict(float(snd.t[k]), max(float(sv[k]) * s_P * (b - a),
                                           float(sv[k]) ** 2 * (b * b - a * a)))
        f.update(float(tr.lat[k]), float(tr.lon[k]), snd.o_N[k], snd.o_E[k], snd.depth[k],
                 snd.sigma[k], float(factor[k]))
        hm[k], hP[k] = f.moments()
        sp[k] = f.d
        if opt.fix == "decorrelated":
            fx = f.fix()
        elif f.t - f.last_fix_t < opt.pmf.fix_interval or f.multimodal():
            fx = None
        else:
            w = slice(max(k0, int(np.searchsorted(snd.t, snd.t[k] - opt.max_window))), k + 1)
            fx = likelihood_fix(m, snd.t[w], tr.lat[w], tr.lon[w], snd.o_N[w], snd.o_E[w],
                                snd.depth[w], snd.sigma[w] ** 2 + factor[w, None] * m.sigma ** 2,
                                hm[k], hP[k], opt.pmf,
                                sigma_v=float(sv[w].mean()))
            if fx is not None:
                f.last_fix_t = f.t
                k0 = k + 1
        mm[k] = f.multimodal() if fx is None else False
        if fx is not None:
            fixes.append(fx)
            t_ref = float(snd.t[k])
    return PmfHistory(snd.t, hm, hP, mm, sp, fixes)


def likelihood_fix(m: Map, t: Array, lat: Array, lon: Array, o_N: Array, o_E: Array,
                   depth: Array, var: Array, m0: Array, P: Array, opt: PmfOptions,
                   sigma_v: float = 0.0, cells: int = 41) -> Fix | None:
    """A fix of the DR error from the soundings of one window alone — their likelihood
    ``L(δ) = Π_s N(D_s; D_map(p_s + δ), var_s)`` under a flat prior, so the PMF's earlier
    soundings are not counted again (the PMF only says where to look). Soundings at epochs
    ``t`` (K,) [s], DR body positions ``lat``, ``lon`` (K,) [rad], offsets ``o_N``, ``o_E``,
    depths and variances ``var`` (K, S) [m, m²]; the PMF's mean ``m0`` (2,) and covariance
    ``P`` (2,2) [m N, E].

    ``L`` is evaluated on a ``cells`` × ``cells`` grid in the eigen-axes of ``P`` (half-width
    4σ_P + 4σ_J per axis, σ_J from the Fisher information ``J = Σ g gᵀ/var`` at ``m0``, ``g``
    the map gradient), then on a grid zoomed to ±5σ of the first grid's moments in their
    own eigen-axes (so a sharp axis is resolved: spacing ≤ σ/4), at least ±2 spacings of
    the grid before, and again until the moments' σ spans 2 spacings on both axes (a
    likelihood narrower than the first grid's cell; ``None`` when :data:`ZOOMS` zooms do not
    resolve it); the fix is the mean and
    covariance of the normalised ``L`` there. A sounding off the map at a cell counts there as
    its worst residual (as in the PMF). A direction of the fix is kept when its σ is at most
    ``max_fix_sigma``, its information at least ``min_gain`` × the PMF's own along it, and
    ``L`` is not cut by the first grid's edge along it (≤ 1 % of the mass in the outer
    cells); the others get σ :data:`NO_INFO`. The DR error is taken constant over the
    window, the fix is at the soundings' mean time t_c, and the DR error's own change over the
    window is added to its covariance: a constant DR velocity error of σ ``sigma_v`` [m/s] per
    axis moves the DR error by ``δv (t_s − t_c)``, so along a fix direction v, whose
    information comes from the soundings at their Fisher weights ``(vᵀg_s)²/var_s``, the fix
    is of the DR error at their weighted mean time ``t_v`` and is off by ``δv·v (t_v − t_c)``:
    variance ``σ_v² (t_v − t_c)²`` added along v.
    ``None``: no direction kept."""
    ok = np.isfinite(depth) & np.isfinite(o_N) & np.isfinite(o_E) & np.isfinite(var)
    la = np.broadcast_to(np.asarray(lat, float)[:, None], np.shape(depth))[ok]
    lo = np.broadcast_to(np.asarray(lon, float)[:, None], np.shape(depth))[ok]
    tt = np.broadcast_to(np.asarray(t, float)[:, None], np.shape(depth))[ok]
    oN, oE, D, v = (np.asarray(a, float)[ok] for a in (o_N, o_E, depth, var))
    if D.size < 2:
        return None
    m0 = np.asarray(m0, float)
    Pi = np.linalg.inv(P)

    def loglik(c: Array, V: Array, h: Array) -> tuple[Array, Array]:
        u = np.linspace(-1.0, 1.0, cells)
        a, b = np.meshgrid(u * h[0], u * h[1], indexing="ij")
        dN = c[0] + V[0, 0] * a + V[0, 1] * b
        dE = c[1] + V[1, 0] * a + V[1, 1] * b
        pl, po = offset_latlon(la[:, None], lo[:, None], oN[:, None] + dN.ravel(),
                               oE[:, None] + dE.ravel())
        Dm, _, st = m.lookup(pl, po)
        r2 = ((D[:, None] - Dm.reshape(pl.shape)) ** 2 / v[:, None])
        r2 = np.where(st.reshape(pl.shape) == 0, r2, np.nan)
        worst = np.nanmax(r2, axis=1, initial=0.0)
        ll = -0.5 * np.where(np.isnan(r2), worst[:, None], r2).sum(axis=0)
        w = np.exp(ll - ll.max()).reshape(cells, cells)
        return w / w.sum(), np.stack([dN, dE], axis=-1)

    def moments(w: Array, x: Array) -> tuple[Array, Array]:
        mu = np.einsum("ij,ijk->k", w, x)
        e = x - mu
        return mu, np.einsum("ij,ijk,ijl->kl", w, e, e)

    pl, po = offset_latlon(la, lo, oN + m0[0], oE + m0[1])
    _, g, st = m.lookup(pl, po)
    if (st == 0).sum() < 2:
        return None
    J = (g[st == 0] / v[st == 0, None]).T @ g[st == 0]
    lp, Vp = np.linalg.eigh(P)
    sJ = 1.0 / np.sqrt(np.maximum(np.einsum("ji,jk,ki->i", Vp, J, Vp), 1e-12))
    h1 = 4.0 * np.sqrt(np.maximum(lp, 0.0)) + 4.0 * np.minimum(sJ, opt.max_fix_sigma)
    w1, x1 = loglik(m0, Vp, h1)
    edge = np.array([w1[[0, -1], :].sum(), w1[:, [0, -1]].sum()]) > 0.01  # per axis of Vp
    mu, C = moments(w1, x1)
    Vg, step = Vp, 2.0 * h1 / (cells - 1)  # the axes and spacings of the grid used
    for _ in range(ZOOMS):
        # zoom to ±5σ of the moments, at least ±2 of the last grid's spacings along each new
        # axis (a cell's extent along it): a likelihood narrower than a cell (one cell holds
        # the mass, its moments say σ ≈ 0) is within a spacing of that cell; then again until
        # σ spans 2 spacings on both axes
        l1, V1 = np.linalg.eigh(0.5 * (C + C.T))
        h2 = np.maximum(5.0 * np.sqrt(np.maximum(l1, 0.0)), 2.0 * np.abs(V1.T @ Vg) @ step)
        w2, x2 = loglik(mu, V1, h2)
        mu, C = moments(w2, x2)
        Vg, step = V1, 2.0 * h2 / (cells - 1)
        if np.all(np.einsum("ji,jk,ki->i", V1, C, V1) >= (2.0 * step) ** 2):
            break
    else:
        return None  # not resolved by the zooms (a likelihood sharper than 1e-6 of the grid)
    lam, V = np.linalg.eigh(0.5 * (C + C.T))
    own = np.einsum("ji,jk,ki->i", V, Pi, V)
    cut = np.abs(V.T @ Vp[:, edge]).max(axis=1) > 0.5 if edge.any() else np.zeros(2, bool)
    keep = (lam < opt.max_fix_sigma ** 2) & (1.0 / lam >= opt.min_gain * own) & ~cut
    if not keep.any():
        return None
    pl, po = offset_latlon(la, lo, oN + mu[0], oE + mu[1])
    _, g, st = m.lookup(pl, po)
    wv = np.where(st[:, None] == 0, (g @ V) ** 2 / v[:, None], 0.0)  # (S, 2) per direction
    t_v = (wv * tt[:, None]).sum(axis=0) / np.maximum(wv.sum(axis=0), 1e-300)
    drift = sigma_v ** 2 * (t_v - tt.mean()) ** 2
    C = V @ np.diag(np.where(keep, lam + drift, NO_INFO ** 2)) @ V.T
    return Fix(float(tt.mean()), mu, 0.5 * (C + C.T))


def run_tercom(m: Map, snd: Soundings2, dr: DrTrack, opt: TerrainOptions | None = None) -> list:
    """TERCOM fixes over consecutive, non-overlapping windows of ``opt.window`` [s]: each
    window's soundings at their DR positions correlated with the map (flat prior over the
    search area, so the fixes are independent); a fix at the window's last sounding, dropped
    when multimodal, at the search edge or with σ above ``max_fix_sigma``."""

    opt = opt or TerrainOptions()
    tr = dr.at(snd.t)
    out = []
    k0 = 0
    K = snd.t.size
    while k0 < K:
        k1 = int(np.searchsorted(snd.t, snd.t[k0] + opt.window))
        sl = slice(k0, k1)
        k0 = k1
        la, lo = offset_latlon(tr.lat[sl, None], tr.lon[sl, None], snd.o_N[sl], snd.o_E[sl])
        # positions relative to the window's last DR point: the fix is the DR error there
        ok = np.isfinite(snd.depth[sl])
        if ok.sum() < 3:
            continue
        res = tercom(m, la[ok], lo[ok], snd.depth[sl][ok], snd.sigma[sl][ok], radius=opt.radius,
                     step=opt.step, metric=opt.metric)
        if res.multimodal or res.edge or np.sqrt(np.linalg.eigvalsh(res.C)[1]) > opt.max_fix_sigma:
            continue
        out.append(Fix(float(snd.t[k1 - 1]), res.offset, res.C))
    return out


def fix_stream(fixes: list, dr: DrTrack, name: str = "terrain", vertical_sigma: float = 1.0,
               source: str = "") -> Stream:
    """The fixes as a ``terrain_fix`` stream: ``p_ES_E`` of DR + fix offset at the DR depth,
    covariance in E from the fix's N/E covariance and ``vertical_sigma`` [m] down."""
    if not fixes:
        raise ValueError("terrain: no fix was made (terrain too flat, multimodal or off the map)")
    t = np.array([f.t for f in fixes])
    tr = dr.at(t)
    dN = np.array([f.m[0] for f in fixes])
    dE = np.array([f.m[1] for f in fixes])
    la, lo = offset_latlon(tr.lat, tr.lon, dN, dE)
    n_E = nv.lat_lon2n_E(la, lo)
    p = nv.n_EB_E2p_EB_E(n_E, tr.z)
    R_EN = nv.n_E2R_EN(n_E)
    C = np.zeros((t.size, 3, 3))
    C[:, :2, :2] = np.array([f.C for f in fixes])
    C[:, 2, 2] = vertical_sigma ** 2
    cov = R_EN @ C @ np.swapaxes(R_EN, -1, -2)
    return Stream(name, "terrain_fix", t, {"p_ES_E": np.asarray(p, dtype=float)},
                  cov=0.5 * (cov + np.swapaxes(cov, -1, -2)),
                  quality=np.ones(t.size, dtype=np.int64),
                  params={"source": source, "fixes": int(t.size)})
