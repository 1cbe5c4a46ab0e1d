"""The INS/Kalman filter loop and the smoothing of navigation (NavLab, Gade 2018 Paper IV §3).

:func:`run_filter` integrates the strapdown navigation equations (:func:`navlab.ins.propagate`,
compiled) at IMU rate in chunks between measurement epochs and propagates the error-state
covariance once per chunk: Φ and Q_d come from ``F`` and ``Q`` at the chunk's
:class:`~navlab.ins.strapdown.Accumulated` means (Van Loan by default), chunks longer than
``max_interval_s`` are split and their transitions accumulated. Measurements of all aiding
streams are merged in time order; a measurement between two IMU samples splits that IMU
increment proportionally (constant rate within the sample), so the navigation state is exactly at
the measurement time. Each measurement is linearised by its model, gated and processed; after
the epoch's updates all estimated errors are fed back (:func:`navlab.ins.apply_correction`, the
models' ``apply_feedback``) with the reset Jacobian :func:`navlab.ins.reset_jacobian`.

Every epoch stores what the smoother needs (:class:`~navlab.estimation.storage.EpochStorage`)
plus the pre-reset nominal navigation state; every output sample (IMU rate or
``output_rate_hz``) stores the filtered navigation and its covariance; its partial transition
``Φ(t, t_k)``, ``Q_d(t, t_k)`` from the last epoch is rebuilt when needed from the (F, Q) of its
sub-chunk (:class:`~navlab.estimation.storage.TransitionSegments`). :func:`smooth` runs the
RTS smoother on the epochs and gives the smoothed navigation at the output samples with
:func:`~navlab.estimation.smoother.interpolate` (exact partial transitions). Derivations and
choices: ``docs/estimator.md``.
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray
from threadpoolctl import threadpool_limits

from navlab import nvector as nv
from navlab.estimation.blocks import ErrorState, StateBlock, random_constant
from navlab.estimation.config import ConfigError, EstimatorConfig, FilterConfig
from navlab.estimation.discretize import accumulate, discretize
from navlab.estimation.gating import GateMonitor
from navlab.estimation.initial import (
    FilterInit,
    alignment_summary,
    imu_arrays,
    init_from_config,
    pos_jacobian_NED,
)
from navlab.estimation.kalman import KalmanFilter
from navlab.estimation.models.base import NavContext
from navlab.estimation.smoother import interpolate, rts_smooth
from navlab.estimation.storage import TransitionSegments, cov_blocks, propagated_cov_blocks
from navlab.ins import (
    F_ins,
    NavState,
    Q_state,
    apply_correction,
    integrate,
    propagate,
    reset_jacobian,
)
from navlab.ins.error_model import InsFQ
from navlab.ins.strapdown import MISALIGNMENT_INDEX, misalignment_angles
from navlab.rotations import rot_z, rotvec2R
from navlab.sensors.imu import ImuErrorModel

Array = NDArray[np.float64]

__all__ = [
    "FilterInit",
    "FilterRun",
    "SmoothedRun",
    "build_layout",
    "correct_arrays",
    "init_from_config",
    "nav_state_at",
    "pos_jacobian_NED",
    "prepare_run",
    "run_estimator",
    "run_filter",
    "smooth",
]

INS_BLOCKS = ("pos", "vel", "att", "gyro_bias", "accel_bias", "gyro_scale", "accel_scale",
              "gyro_misalignment", "accel_misalignment")
_MIS_COMPONENTS = tuple(f"{'xyz'[i]}{'xyz'[j]}" for i, j in MISALIGNMENT_INDEX)
NAV_KEYS = ("R_EL", "z_EB", "v_EB_L", "R_LB")


# --------------------------------------------------------------------------- layout


def build_layout(init: FilterInit, imu: ImuErrorModel, models: Sequence[Any]) -> ErrorState:
    """Error-state layout: INS blocks (``pos``, ``vel``, ``att``, the IMU bias blocks whose σ
    or driving noise is non-zero, optional scale factors) followed by every model's blocks.

    F and Q of the INS blocks come from :func:`navlab.ins.F_ins` / :func:`navlab.ins.Q_state`
    through ``F_terms``/``Q_terms`` (the blocks themselves have zero F, Q)."""
    P0 = init.block_P0()
    blocks: list[StateBlock] = []
    for name in ("pos", "vel", "att"):
        b = random_constant(name, ("x", "y", "z"), 0.0)
        blocks.append(StateBlock(name, b.components, P0[name], b.F, b.Q))
    for name, sig, q in (("gyro_bias", imu.gyro_bias_sigma, imu.gyro_bias_q),
                         ("accel_bias", imu.accel_bias_sigma, imu.accel_bias_q)):
        if sig > 0 or q > 0:
            blocks.append(random_constant(name, ("x", "y", "z"), sig))
    if imu.scale_factors:
        for name, sig in (("gyro_scale", imu.gyro_scale_sigma),
                          ("accel_scale", imu.accel_scale_sigma)):
            if sig <= 0:
                raise ConfigError(f"imu.scale_factors: the spec's {name} σ is 0")
            blocks.append(random_constant(name, ("x", "y", "z"), sig))
    if imu.misalignment:
        for name, sig in (("gyro_misalignment", imu.gyro_mis_sigma),
                          ("accel_misalignment", imu.accel_mis_sigma)):
            if sig <= 0:
                raise ConfigError(f"imu.misalignment: the spec's {name} σ is 0")
            blocks.append(random_constant(name, _MIS_COMPONENTS, sig))
    for m in models:
        for b in m.blocks():
            if b.name in INS_BLOCKS:
                raise ValueError(f"model {m.name!r}: block name {b.name!r} is reserved for the "
                                 "INS")
            blocks.append(b)
    tau_g = imu.gyro_bias_tau if imu.gyro_bias_model == "gauss_markov" else None
    tau_a = imu.accel_bias_tau if imu.accel_bias_model == "gauss_markov" else None

    def F_terms(ctx: NavContext) -> dict:
        return F_ins(ctx.nav, comp=ctx.comp, mean=ctx.mean, scale_factors=imu.scale_factors,
                     misalignment=imu.misalignment,
                     gyro_bias_tau=tau_g, accel_bias_tau=tau_a)

    def Q_terms(ctx: NavContext) -> dict:
        Qs = Q_state(ctx.nav, ctx.comp, gyro_arw=imu.gyro_arw, accel_vrw=imu.accel_vrw,
                     gyro_bias_rw=imu.gyro_bias_q, accel_bias_rw=imu.accel_bias_q, mean=ctx.mean)
        # R q² Rᵀ is symmetric only to rounding; the layout checks symmetry element-wise
        return {k: (0.5 * (v + v.T) if k[0] == k[1] else v) for k, v in Qs.items()}

    return ErrorState(blocks, F_terms=F_terms, Q_terms=Q_terms, ignore_absent=True)


# --------------------------------------------------------------------------- IMU data


class _ImuCursor:
    """Hands out IMU increments over ``(t_cur, T]``, splitting samples at arbitrary times."""

    def __init__(self, t: Array, dt: Array, dth: Array, dv: Array, t0: float,
                 out_idx: Array) -> None:
        self.t, self.dt, self.dth, self.dv = t, dt, dth, dv
        self.start = t - dt
        self.tol = 1e-6 * float(np.min(dt))
        self.t_cur = float(t0)
        self.is_out = np.zeros(t.size, dtype=bool)
        self.is_out[out_idx] = True

    def take(self, T: float) -> tuple[Array, Array, Array, Array, Array]:
        """Rows covering ``(t_cur, T]``: ``t_end, dt, dtheta, dv, output_flag``."""
        tol = self.tol
        lo = int(np.searchsorted(self.t, self.t_cur + tol, side="right"))
        hi = int(np.searchsorted(self.t, T - tol, side="left"))  # sample containing/ending T
        hi = min(hi, self.t.size - 1)
        idx = np.arange(lo, hi + 1)
        if idx.size == 0 or T <= self.t_cur + tol:
            self.t_cur = max(self.t_cur, T)
            return (np.zeros(0), np.zeros(0), np.zeros((0, 3)), np.zeros((0, 3)),
                    np.zeros(0, dtype=bool))
        a = np.maximum(self.start[idx], self.t_cur)
        b = np.minimum(self.t[idx], T)
        b = np.where(np.abs(b - self.t[idx]) <= tol, self.t[idx], b)
        full_end = b == self.t[idx]
        seg = b - a
        keep = seg > tol
        idx, a, b, seg, full_end = idx[keep], a[keep], b[keep], seg[keep], full_end[keep]
        frac = seg / self.dt[idx]
        self.t_cur = float(b[-1]) if b.size else max(self.t_cur, T)
        if abs(self.t_cur - T) <= tol:
            self.t_cur = T
        return (b, seg, self.dth[idx] * frac[:, None], self.dv[idx] * frac[:, None],
                self.is_out[idx] & full_end)


# --------------------------------------------------------------------------- run


@dataclass
class FilterRun:
    """Everything the filter produced.

    Epochs (N; a drift re-admission adds a zero-length one, :mod:`~navlab.estimation.gating`):
    ``epoch_t``; ``epoch_nav`` the pre-reset nominal navigation arrays
    (``R_EL`` (N,3,3), ``z_EB`` (N,), ``v_EB_L`` (N,3), ``R_LB`` (N,3,3)) the smoother's
    ``dx`` refers to; ``epoch_est_pre``/``epoch_est_post`` the nominal sensor-error estimates
    per block before/after the reset (IMU blocks: the compensation; model blocks: the sum of
    their feedback). Outputs (M): ``out_t``, ``out_k`` (epoch of each sample's last reset),
    ``out_nav`` (filtered navigation arrays), ``out_omega_IB_B`` [rad/s] (compensated),
    ``out_cov`` the compact filter covariance per row (:func:`~navlab.estimation.storage.
    cov_blocks`: ``var`` (M, n) and the 3×3 blocks ``pos``, ``vel``, ``att``), ``out_est``
    filtered sensor-error estimates per block. Neither the full covariance nor the partial
    transitions from epoch ``out_k`` are stored per row: ``out_c`` is each row's segment in
    ``segments`` (−1: the row is at the epoch, Φ = I, Q_d = 0), :meth:`out_transitions`
    rebuilds them exactly (``out_Phi``, ``out_Qd``: all rows) and :meth:`out_P_rows` the full
    covariance ``Φ G_k P⁺_k G_kᵀ Φᵀ + Q_d`` from the epoch store (``out_P``: all rows).
    ``skipped``: per stream, samples not processed and why; ``kf`` the filter (its
    ``records`` are the innovations, ``rejected`` the gated ones).
    """

    layout: ErrorState
    kf: KalmanFilter
    models: list
    epoch_t: Array
    epoch_nav: dict[str, Array]
    epoch_est_pre: dict[str, Array]
    epoch_est_post: dict[str, Array]
    out_t: Array
    out_k: Array
    out_nav: dict[str, Array]
    out_omega_IB_B: Array
    out_cov: dict[str, Array]
    out_est: dict[str, Array]
    skipped: dict[str, dict[str, int]]
    lever_arms: dict[str, Array]
    imu_model: ImuErrorModel
    out_c: Array
    segments: TransitionSegments
    timing: dict[str, float] = field(default_factory=dict)
    _cache: dict = field(default_factory=dict, repr=False, compare=False)
    alignment: dict = field(default_factory=dict)
    """What the initialisation found (:func:`~navlab.estimation.initial.alignment_summary`)."""
    readmissions: list = field(default_factory=list)
    """Rejected samples re-admitted by the gate's fault detection (``FilterConfig.gate_confirm``,
    ``gate_recovery_s``): :class:`~navlab.estimation.gating.Readmission` records (t, stream,
    reason ``trend``/``trend step``/``timeout``/``timeout step``, inflation λ, rejected NIS,
    run length)."""

    @property
    def storage(self):
        return self.kf.storage

    @property
    def sensor_blocks(self) -> tuple[str, ...]:
        """Names of the non-navigation blocks (IMU errors and model blocks)."""
        return tuple(n for n in self.layout.names if n not in ("pos", "vel", "att"))

    def row_blocks(self, rows: int = 4096) -> list[tuple[int, int]]:
        """``[(lo, hi), …]`` covering the output rows in blocks of about ``rows``, never
        splitting the rows of one segment (their transitions are rebuilt together)."""
        M = self.out_t.size
        cuts = [0]
        while cuts[-1] < M:
            hi = min(cuts[-1] + max(int(rows), 1), M)
            c = self.out_c
            while hi < M and c[hi] >= 0 and c[hi] == c[hi - 1]:
                hi += 1
            cuts.append(hi)
        return list(itertools.pairwise(cuts))

    def out_transitions(self, lo: int = 0, hi: int | None = None) -> tuple[Array, Array]:
        """Partial transitions ``Φ(t, t_k)``, ``Q_d(t, t_k)`` (m, n, n) of output rows
        ``lo:hi`` from the post-reset error at their epoch ``out_k`` (rebuilt)."""
        hi = self.out_t.size if hi is None else hi
        n = self.layout.n
        c = self.out_c[lo:hi]
        Phi = np.broadcast_to(np.eye(n), (c.size, n, n)).copy()
        Qd = np.zeros((c.size, n, n))
        if "inner" not in self._cache:  # rows between epochs and their (non-decreasing) segments
            inner = np.flatnonzero(self.out_c >= 0)
            self._cache["inner"] = (inner, self.out_c[inner])
        inner, cs = self._cache["inner"]
        for j in np.unique(c[c >= 0]):
            sel = inner[np.searchsorted(cs, j, "left"):np.searchsorted(cs, j, "right")]
            P_j, Q_j = self.segments.rebuild(int(j), self.out_t[sel])  # all rows of segment j
            keep = (sel >= lo) & (sel < hi)
            Phi[sel[keep] - lo], Qd[sel[keep] - lo] = P_j[keep], Q_j[keep]
        return Phi, Qd

    def out_P_rows(self, lo: int = 0, hi: int | None = None) -> Array:
        """Filter covariance (m, n, n) of output rows ``lo:hi``, rebuilt: the post-reset
        covariance ``G_k P⁺_k G_kᵀ`` of each row's epoch (from the storage) propagated by the
        row's partial transition, as the filter computed it."""
        hi = self.out_t.size if hi is None else hi
        n = self.layout.n
        if hi <= lo:
            return np.zeros((0, n, n))
        Phi, Qd = self.out_transitions(lo, hi)
        k = self.out_k[lo:hi]
        k0, k1 = int(k.min()), int(k.max()) + 1
        G = self.storage.G_range(k0, k1)
        Pr = G @ self.storage.read("P_post", k0, k1) @ np.swapaxes(G, -1, -2)
        Pr = 0.5 * (Pr + np.swapaxes(Pr, -1, -2))[k - k0]
        P = Phi @ Pr @ np.swapaxes(Phi, -1, -2) + Qd
        return 0.5 * (P + np.swapaxes(P, -1, -2))

    @property
    def out_P(self) -> Array:
        """Filter covariance of all output rows (M, n, n), rebuilt on each access (memory
        M·n²·8 bytes; long runs: :meth:`out_P_rows` in :meth:`row_blocks`, or ``out_cov``)."""
        return self.out_P_rows()

    @property
    def out_Phi(self) -> Array:
        """Partial transitions of all output rows (M, n, n) (rebuilt; memory M·n²·8 bytes)."""
        return self.out_transitions()[0]

    @property
    def out_Qd(self) -> Array:
        """Partial noise covariances of all output rows (M, n, n) (rebuilt)."""
        return self.out_transitions()[1]


class _Recorder:
    """Rows collected as lists of arrays; ``cat`` joins (and releases) one key."""

    def __init__(self) -> None:
        self.rows: dict[str, list] = {}

    def add(self, **kw: Any) -> None:
        for k, v in kw.items():
            self.rows.setdefault(k, []).append(v)

    def cat(self, key: str, shape: tuple[int, ...]) -> Array:
        parts = self.rows.pop(key, [])
        out = np.concatenate(parts, axis=0) if parts else np.zeros((0, *shape))
        parts.clear()
        return out


def _split_est(est: Array, names: Sequence[str], sizes: Sequence[int]) -> dict[str, Array]:
    """``{block: (M, nb)}`` from the concatenated sensor-error rows (M, Σ nb)."""
    edges = np.cumsum([0, *sizes])
    return {nm: est[:, a:b].copy() for nm, a, b in zip(names, edges[:-1], edges[1:],
                                                     strict=True)}


def _nav_row(nav: NavState) -> dict[str, Array]:
    return {"R_EL": nav.R_EL[None].copy(), "z_EB": np.array([nav.z_EB]),
            "v_EB_L": nav.v_EB_L[None].copy(), "R_LB": nav.R_LB[None].copy()}


def _ins_fq(layout: ErrorState, imu: ImuErrorModel) -> InsFQ:
    """The compiled equivalent of :func:`build_layout`'s ``F_terms``/``Q_terms`` (same
    options); :func:`_check_fast_FQ` verifies the equality once per run."""
    return InsFQ({nm: layout.slice(nm).start for nm in INS_BLOCKS if nm in layout},
                 scale_factors=imu.scale_factors, misalignment=imu.misalignment,
                 gyro_bias_tau=imu.gyro_bias_tau if imu.gyro_bias_model == "gauss_markov"
                 else None,
                 accel_bias_tau=imu.accel_bias_tau if imu.accel_bias_model == "gauss_markov"
                 else None, gyro_arw=imu.gyro_arw, accel_vrw=imu.accel_vrw,
                 gyro_bias_rw=imu.gyro_bias_q, accel_bias_rw=imu.accel_bias_q)


def _check_fast_FQ(layout: ErrorState, ctx: NavContext, F: Array, Q: Array) -> None:
    """Raise if the compiled ``(F, Q)`` differ from the layout's generic assembly at ``ctx``
    (beyond rounding) — so the two can never drift apart silently."""
    F0, Q0 = layout.F(ctx), layout.Q(ctx)
    for what, A, B in (("F", F, F0), ("Q", Q, Q0)):
        scale = max(float(np.abs(B).max()), 1e-300)
        err = float(np.abs(A - B).max())
        if err > 1e-12 * scale:
            i, j = np.unravel_index(int(np.argmax(np.abs(A - B))), A.shape)
            raise RuntimeError(f"compiled INS {what} differs from the layout's {what} terms by "
                               f"{err:.3g} at {layout.labels[i]}/{layout.labels[j]} (compiled "
                               f"{A[i, j]:.6g}, generic {B[i, j]:.6g})")


def _rates(nav: NavState) -> tuple[Array, Array]:
    if nav.prev_dt > 0:
        return nav.prev_dtheta / nav.prev_dt, nav.prev_dv / nav.prev_dt
    return np.zeros(3), np.zeros(3)


def run_filter(imu_stream: Any, aiding_streams: Mapping[str, Any] | Sequence[Any],
               models: Sequence[Any], init: FilterInit,
               config: EstimatorConfig | FilterConfig | None = None,
               imu_model: ImuErrorModel | None = None,
               progress: Any = None) -> FilterRun:
    """Run the INS/Kalman filter over the whole record.

    ``imu_stream``: IMU increments (stream of kind ``imu``); ``aiding_streams``: streams by name
    (or a list); ``models``: one :class:`~navlab.estimation.models.base.MeasurementModel` per
    stream to use (``model.name`` = stream name); ``init``: :class:`FilterInit`; ``config``: an
    :class:`EstimatorConfig` (its ``filter`` and ``imu`` sections are used) or a
    :class:`FilterConfig` together with ``imu_model``.
    """
    import time

    tic = time.perf_counter()
    if config is None:
        config = FilterConfig()
    if isinstance(config, EstimatorConfig):
        fcfg = config.filter
        imu_model = config.imu.error_model() if imu_model is None else imu_model
    else:
        fcfg = config
    if imu_model is None:
        raise ValueError("run_filter: give imu_model (or an EstimatorConfig with an imu section)")
    if not isinstance(aiding_streams, Mapping):
        aiding_streams = {s.name: s for s in aiding_streams}
    models = list(models)
    names = [m.name for m in models]
    if len(set(names)) != len(names):
        raise ValueError(f"run_filter: two models consume the same stream ({names})")
    for m in models:
        if m.name not in aiding_streams:
            raise KeyError(f"run_filter: model for stream {m.name!r}, but there is no such "
                           f"stream; streams are {sorted(aiding_streams)}")
    t_imu, dt_imu, dth_imu, dv_imu = imu_arrays(imu_stream)
    t0 = float(init.nav.t)
    t_last = float(t_imu[-1])
    if not (t_imu[0] - dt_imu[0] - 1e-9 <= t0 < t_last):
        raise ValueError(f"run_filter: initial time {t0} s is outside the IMU record "
                         f"[{t_imu[0] - dt_imu[0]}, {t_last}] s")
    # output samples: every IMU sample or every k-th one
    every = 1
    if fcfg.output_rate_hz is not None:
        every = max(1, round(1.0 / (fcfg.output_rate_hz * float(np.median(dt_imu)))))
    out_idx = np.flatnonzero((np.arange(t_imu.size) % every == every - 1) & (t_imu > t0))
    cur = _ImuCursor(t_imu, dt_imu, dth_imu, dv_imu, t0, out_idx)

    layout = build_layout(init, imu_model, models)
    n = layout.n
    kf = KalmanFilter(layout, t0=t0, P0=init.P0(layout),  # init: alignment cross-covariances
                      gate_prob=fcfg.gate_prob)
    nav = init.nav.copy()
    comp = init.comp.copy()
    model_blocks = {m.name: [b.name for b in m.blocks()] for m in models}
    est_names = [nm for nm in layout.names if nm not in ("pos", "vel", "att")]
    comp_attr = {"gyro_bias": "bias_g", "accel_bias": "bias_a", "gyro_scale": "scale_g",
                 "accel_scale": "scale_a"}
    mis_attr = {"gyro_misalignment": "mis_g", "accel_misalignment": "mis_a"}
    est = {nm: (getattr(comp, comp_attr[nm]).copy() if nm in comp_attr
                else misalignment_angles(getattr(comp, mis_attr[nm])) if nm in mis_attr
                else np.zeros(layout.block(nm).n)) for nm in est_names}
    gm_decay = {nm: tau for nm, model, tau in
                (("gyro_bias", imu_model.gyro_bias_model, imu_model.gyro_bias_tau),
                 ("accel_bias", imu_model.accel_bias_model, imu_model.accel_bias_tau))
                if model == "gauss_markov" and nm in layout}

    # ---- merged measurement schedule
    skipped: dict[str, dict[str, int]] = {m.name: {} for m in models}
    ev_t, ev_m, ev_i = [], [], []
    for j, m in enumerate(models):
        ts = np.asarray(aiding_streams[m.name].t, dtype=float)
        ok = (ts >= t0 - 1e-9) & (ts <= t_last + 1e-9)
        if (~ok).any():
            skipped[m.name]["outside the IMU record or before the start"] = int((~ok).sum())
        idx = np.flatnonzero(ok)
        ev_t.append(ts[idx])
        ev_m.append(np.full(idx.size, j))
        ev_i.append(idx)
    ev_t_a = np.concatenate(ev_t) if ev_t else np.zeros(0)
    ev_m_a = np.concatenate(ev_m).astype(int) if ev_m else np.zeros(0, int)
    ev_i_a = np.concatenate(ev_i).astype(int) if ev_i else np.zeros(0, int)
    order = np.lexsort((ev_i_a, ev_m_a, ev_t_a))
    ev_t_a, ev_m_a, ev_i_a = ev_t_a[order], ev_m_a[order], ev_i_a[order]
    tol = cur.tol
    # group measurements closer than tol into one epoch
    if ev_t_a.size:
        new = np.concatenate([[True], np.diff(ev_t_a) > tol])
        gid = np.cumsum(new) - 1
        g_t = ev_t_a[new]
    else:
        gid = np.zeros(0, int)
        g_t = np.zeros(0)
    g_start = np.searchsorted(gid, np.arange(g_t.size))
    g_stop = np.append(g_start[1:], gid.size)

    rec_e = _Recorder()
    rec_o = _Recorder()
    # sub-chunks holding output rows between epochs: their (F, Q) rebuild the rows' partial
    # transitions on demand (FilterRun.out_transitions) instead of storing n×n per row
    chunks = TransitionSegments(n, fcfg.discretization, fcfg.series_order)
    ins_fq = _ins_fq(layout, imu_model)
    fq_checked = [False]

    state = {"nav": nav, "comp": comp}
    nav_sl = {nm: layout.slice(nm) for nm in ("pos", "vel", "att")}

    def record_output(nav_rows: dict[str, Array], omega: Array, Phi: Array, Qd: Array,
                      t_rows: Array, chunk: int = -1) -> None:
        """Rows at ``t_rows`` whose partial transition from the current epoch's reset is
        ``Φ, Q_d`` (``chunk``: their sub-chunk in ``chunks``; −1: rows at the epoch itself,
        ``Φ = I``, ``Q_d = 0``)."""
        Pr = kf.P  # post-reset covariance of the current epoch
        m = t_rows.size
        if chunk < 0:  # at the epoch: Φ = I, Q_d = 0
            cov = {k_: np.broadcast_to(v, (m, *v.shape[1:])) for k_, v in
                   cov_blocks(0.5 * (Pr + Pr.T)[None], nav_sl).items()}
        else:  # only the σ and 3×3 blocks are kept (FilterRun.out_P_rows rebuilds P)
            cov = propagated_cov_blocks(Phi, Pr, Qd, nav_sl)
        e = np.concatenate([est[nm] for nm in est_names]) if est_names else np.zeros(0)
        rec_o.add(t=t_rows, k=np.full(m, kf.epoch), c=np.full(m, chunk), omega=omega,
                  est=np.broadcast_to(e, (m, e.size)), **nav_rows,
                  **{f"cov.{k_}": v for k_, v in cov.items()})

    def propagate_to(T: float, epoch_at_T: bool) -> tuple[Array, Array, list]:
        """Navigation and (Φ, Q_d) from the current time to T; records outputs before T and
        returns the deferred output at T (when T is an epoch)."""
        t_end, seg, dth, dv, is_out = cur.take(T)
        Phi_acc, Qd_acc = np.eye(n), np.zeros((n, n))
        deferred: list = []
        chunks.begin_interval()
        if t_end.size == 0:
            return Phi_acc, Qd_acc, deferred
        start = t_end - seg
        sub = np.floor((start - start[0]) / fcfg.max_interval_s + 1e-9).astype(int)
        bounds = np.flatnonzero(np.diff(np.concatenate([[-1], sub, [sub[-1] + 1]])))
        pending: list = []  # this interval's sub-chunks, kept if a later one has output rows
        for a, b in itertools.pairwise(bounds):
            nav0, comp0 = state["nav"], state["comp"]
            chunk = (None, seg[a:b], dth[a:b], dv[a:b])
            nav1, mean = propagate(nav0, chunk, comp0, validated=True)  # imu_arrays checked
            nav1.t = float(t_end[b - 1])
            Tsub = float(seg[a:b].sum())
            ctx = NavContext(nav1.t, nav1, comp0, mean.omega_IB_B, mean.f_IB_B, mean, Tsub)
            F, Q = layout.F_Q(ctx, ins_fq)
            if not fq_checked[0]:  # the compiled INS terms must equal the layout's F/Q terms
                _check_fast_FQ(layout, ctx, F, Q)
                fq_checked[0] = True
            Phi_s, Qd_s = discretize(F, Q, Tsub, fcfg.discretization, fcfg.series_order)
            pending.append((F, Q, Tsub, float(start[a])))
            outs = np.flatnonzero(is_out[a:b])
            if epoch_at_T and outs.size and b == t_end.size and outs[-1] == b - a - 1 \
                    and abs(t_end[-1] - T) <= tol:
                deferred = [True]
                outs = outs[:-1]
            if outs.size:
                last = int(outs[-1]) + 1
                sol = integrate(nav0, None, seg[a:a + last], dth[a:a + last], dv[a:a + last],
                                bias_g=comp0.bias_g, bias_a=comp0.bias_a, scale_g=comp0.scale_g,
                                scale_a=comp0.scale_a, mis_g=comp0.mis_g, mis_a=comp0.mis_a)
                cid = chunks.extend(pending)
                pending = []
                i_rows = a + outs
                Phi_t, Qd_t = chunks.rows(cid, t_end[i_rows], Phi_acc, Qd_acc)
                rows = {"R_EL": sol.R_EL[outs], "z_EB": sol.z_EB[outs],
                        "v_EB_L": sol.v_EB_L[outs], "R_LB": sol.R_LB[outs]}
                # compensated rate of each output row (its own increment)
                om = comp0.compensate(seg[i_rows], dth[i_rows], dv[i_rows])[0] / seg[
                    i_rows, None]
                record_output(rows, om, Phi_t, Qd_t, t_end[i_rows], cid)
            Phi_acc, Qd_acc = accumulate(Phi_acc, Qd_acc, Phi_s, Qd_s)
            state["nav"] = nav1
            for nm, tau in gm_decay.items():  # nominal of a GM bias follows its mean
                attr = comp_attr[nm]
                c = state["comp"]
                setattr(c, attr, getattr(c, attr) * np.exp(-Tsub / tau))
                est[nm] = getattr(c, attr).copy()
        state["nav"].t = float(T)
        return Phi_acc, Qd_acc, deferred

    # fault detection and exclusion around the gate (navlab.estimation.gating): wild points
    # and bursts stay rejected; a run of rejections that agree with each other (the filter,
    # not the sensor, is wrong), or one lasting gate_recovery_s, is re-admitted: a step as
    # process noise of the epoch, a drift with R/λ and then D in a zero-length epoch
    monitor = GateMonitor(confirm=fcfg.gate_confirm, recovery_s=fcfg.gate_recovery_s,
                          prob=fcfg.gate_prob if fcfg.gate_prob is not None else 0.9999)

    def do_updates(g: int) -> None:
        nv_, cp_ = state["nav"], state["comp"]
        om, fb = _rates(nv_)
        ctx = NavContext(float(g_t[g]), nv_, cp_, om, fb)
        for e in range(g_start[g], g_stop[g]):
            m = models[ev_m_a[e]]
            i = int(ev_i_a[e])
            stream = aiding_streams[m.name]
            lin = m.linearize(ctx, stream, i)
            if lin is None:
                key = "invalid (model returned None)"
                skipped[m.name][key] = skipped[m.name].get(key, 0) + 1
                continue
            epoch = kf.epoch
            try:
                if fcfg.iekf_iterations > 1:
                    rec = _iterated_update(kf, m, ctx, stream, i, lin, fcfg.iekf_iterations,
                                           readmit=monitor.screen)
                else:
                    rec = kf.update(m.name, lin.residual, lin.H, lin.R, readmit=monitor.screen)
            except (ValueError, np.linalg.LinAlgError) as exc:
                raise type(exc)(f"stream {m.name!r} sample {i} (t = {g_t[g]} s): {exc}") from None
            monitor.observe(m.name, rec.accepted)
            if kf.epoch != epoch:  # a drift re-admission closed the epoch (no feedback in it)
                sync_estimates(kf.t)
                rec_e.add(t=np.array([kf.t]), **_nav_row(nv_),
                          **{f"{w}.{nm}": est[nm][None].copy() for nm in est_names
                             for w in ("pre", "post")})

    est_models = [m for m in models if hasattr(m, "estimates")]

    def sync_estimates(t: float) -> None:
        """Models that keep their own nominal (e.g. a decaying Gauss–Markov DVL error) report
        it; the others' estimates are the sum of their feedback corrections."""
        for m in est_models:
            for b, v in m.estimates(t).items():
                if b in est:
                    est[b] = np.asarray(v, dtype=float).copy()

    def finish_epoch(deferred: list) -> None:
        nv_ = state["nav"]
        sync_estimates(kf.t)
        rec_e.add(t=np.array([kf.t]), **_nav_row(nv_),
                  **{f"pre.{nm}": est[nm][None].copy() for nm in est_names})
        x = kf.x
        if np.any(x != 0):
            out = kf.take_feedback(G=lambda d: reset_jacobian(
                {k: d[k] for k in ("pos", "att") if k in d}))
            ins = {k: v for k, v in out.items() if k in INS_BLOCKS}
            state["nav"], state["comp"] = apply_correction(nv_, state["comp"], ins)
            for m in models:
                mine = {b: out[b] for b in model_blocks[m.name]}
                if mine:
                    m.apply_feedback(mine)
            for nm in est_names:
                est[nm] = est[nm] + out[nm]
            sync_estimates(kf.t)
        rec_e.add(**{f"post.{nm}": est[nm][None].copy() for nm in est_names})
        if deferred:
            om, _ = _rates(state["nav"])
            record_output(_nav_row(state["nav"]), om[None], np.eye(n)[None],
                          np.zeros((1, n, n)), np.array([kf.t]))

    # ---- the loop
    gi = 0
    if g_t.size and g_t[0] <= t0 + tol:
        do_updates(0)
        gi = 1
    finish_epoch([])
    report_every = max(1, g_t.size // 200)
    for g in range(gi, g_t.size):
        if progress is not None and g % report_every == 0:
            progress(g / g_t.size)
        Phi, Qd, deferred = propagate_to(float(g_t[g]), True)
        kf.predict(Phi, Qd, float(g_t[g]))
        do_updates(g)
        finish_epoch(deferred)
    if t_last > state["nav"].t + tol:
        propagate_to(t_last, False)
    kf.finish()

    N3 = (3,)
    est_sizes = [layout.block(nm).n for nm in est_names]
    out_nav = {"R_EL": rec_o.cat("R_EL", (3, 3)), "z_EB": rec_o.cat("z_EB", ()),
               "v_EB_L": rec_o.cat("v_EB_L", N3), "R_LB": rec_o.cat("R_LB", (3, 3))}
    epoch_nav = {"R_EL": rec_e.cat("R_EL", (3, 3)), "z_EB": rec_e.cat("z_EB", ()),
                 "v_EB_L": rec_e.cat("v_EB_L", N3), "R_LB": rec_e.cat("R_LB", (3, 3))}
    lever = {nm: np.asarray(getattr(s, "p_BS_B", np.zeros(3)), dtype=float)
             for nm, s in aiding_streams.items()}
    return FilterRun(
        layout=layout, kf=kf, models=models, epoch_t=rec_e.cat("t", ()), epoch_nav=epoch_nav,
        epoch_est_pre={nm: rec_e.cat(f"pre.{nm}", (layout.block(nm).n,)) for nm in est_names},
        epoch_est_post={nm: rec_e.cat(f"post.{nm}", (layout.block(nm).n,)) for nm in est_names},
        out_t=rec_o.cat("t", ()), out_k=rec_o.cat("k", ()).astype(int), out_nav=out_nav,
        out_omega_IB_B=rec_o.cat("omega", N3),
        out_cov={"var": rec_o.cat("cov.var", (n,)),
                 **{nm: rec_o.cat(f"cov.{nm}", (3, 3)) for nm in nav_sl}},
        out_est=_split_est(rec_o.cat("est", (sum(est_sizes),)), est_names, est_sizes),
        out_c=rec_o.cat("c", ()).astype(int), segments=chunks,
        skipped={k: v for k, v in skipped.items() if v}, lever_arms=lever, imu_model=imu_model,
        timing={"filter_s": time.perf_counter() - tic},
        readmissions=list(monitor.readmissions), alignment=alignment_summary(init))


def _iterated_update(kf: KalmanFilter, m: Any, ctx: NavContext, stream: Any, i: int, lin: Any,
                     iterations: int, gate: bool | float | None = None,
                     readmit: Any = None) -> Any:
    """Iterated update: the INS blocks enter ``h`` non-linearly (the model re-linearised at the
    corrected navigation state), the model's own blocks linearly (the model keeps their
    estimates)."""
    lay = kf.layout
    ins = [nm for nm in lay.names if nm in INS_BLOCKS]
    z_raw = np.asarray(m.predict(ctx), dtype=float) + np.asarray(lin.residual, dtype=float)

    def ctx_at(x: Array) -> NavContext:
        d = {nm: x[lay.slice(nm)] for nm in ins}
        nav_c, comp_c = apply_correction(ctx.nav, ctx.comp, d)
        return NavContext(ctx.t, nav_c, comp_c, ctx.omega_IB_B, ctx.f_IB_B)

    own = [nm for nm in lin.H if nm not in INS_BLOCKS]

    angles = list(getattr(m, "angle_components", ()))

    def h(x: Array) -> Array:
        y = np.asarray(m.predict(ctx_at(x)), dtype=float)
        for nm in own:
            y = y + np.asarray(lin.H[nm]) @ x[lay.slice(nm)]
        if angles:  # keep z − h(x) of angles in (−π, π]: predict h next to z
            d = z_raw[angles] - y[angles]
            y[angles] = z_raw[angles] - (d - 2.0 * np.pi * np.round(d / (2.0 * np.pi)))
        return y

    def jac(x: Array) -> Any:
        li = m.linearize(ctx_at(x), stream, i)
        return li.H if li is not None else lin.H

    return kf.update(m.name, z_raw, lin.H, lin.R, h=h, jac=jac, iterations=iterations,
                     gate=gate, readmit=readmit)


# --------------------------------------------------------------------------- smoothing


def correct_arrays(nav: Mapping[str, Array], dx: Mapping[str, Array]) -> dict[str, Array]:
    """Vectorised :func:`navlab.ins.apply_correction` of the navigation blocks: arrays
    ``R_EL`` (M,3,3), ``z_EB`` (M,), ``v_EB_L`` (M,3), ``R_LB`` (M,3,3) corrected by ``dx``
    blocks ``pos``, ``vel``, ``att`` (M,3) each."""
    p = np.asarray(dx["pos"], dtype=float)
    dth = p.copy()
    dth[:, 2] = 0.0
    R_EL0 = np.asarray(nav["R_EL"])
    R_EL = R_EL0 @ rotvec2R(dth)
    v_E = np.einsum("kij,kj->ki", R_EL0, np.asarray(nav["v_EB_L"]) + dx["vel"])
    R_EB = R_EL0 @ rotvec2R(np.asarray(dx["att"], dtype=float)) @ np.asarray(nav["R_LB"])
    R_LE = np.swapaxes(R_EL, -1, -2)
    return {"R_EL": R_EL, "z_EB": np.asarray(nav["z_EB"]) + p[:, 2],
            "v_EB_L": np.einsum("kij,kj->ki", R_LE, v_E), "R_LB": R_LE @ R_EB}


@dataclass
class SmoothedRun:
    """Smoothed navigation and sensor errors.

    At the epochs: ``epoch_nav`` (arrays as :class:`FilterRun`), ``epoch_P`` (N, n, n),
    ``epoch_est`` per sensor block. At the output samples: ``out_nav``, ``out_cov`` (compact
    covariance as ``FilterRun.out_cov``: ``var`` (M, n), 3×3 ``pos``, ``vel``, ``att``),
    ``out_est``; the full covariance is rebuilt on demand (:meth:`out_P_rows`, ``out_P``).
    ``result`` is the :class:`~navlab.estimation.smoother.SmootherResult`."""

    result: Any
    epoch_nav: dict[str, Array]
    epoch_P: Array
    epoch_est: dict[str, Array]
    out_nav: dict[str, Array]
    out_cov: dict[str, Array]
    out_est: dict[str, Array]
    timing: dict[str, float] = field(default_factory=dict)
    run: Any = field(default=None, repr=False, compare=False)
    """The :class:`FilterRun` smoothed (for :meth:`out_P_rows`)."""

    def out_P_rows(self, lo: int = 0, hi: int | None = None) -> Array:
        """Smoothed covariance (m, n, n) of output rows ``lo:hi`` (rebuilt, as ``smooth``)."""
        if self.run is None:
            raise ValueError("SmoothedRun.out_P_rows: no FilterRun attached (run=None)")
        hi = self.run.out_t.size if hi is None else hi
        if hi <= lo:
            n = self.run.layout.n
            return np.zeros((0, n, n))
        return _smoothed_rows(self.run, self.result, lo, hi, cov=True)[1]

    @property
    def out_P(self) -> Array:
        """Smoothed covariance of all output rows (M, n, n), rebuilt on each access (memory
        M·n²·8 bytes; long runs: :meth:`out_P_rows` or ``out_cov``)."""
        if self.run is None:
            raise ValueError("SmoothedRun.out_P: no FilterRun attached (run=None)")
        parts = [self.out_P_rows(lo, hi) for lo, hi in self.run.row_blocks(2048)]
        n = self.run.layout.n
        return np.concatenate(parts, axis=0) if parts else np.zeros((0, n, n))


def _smoothed_rows(run: FilterRun, res: Any, lo: int, hi: int,
                   cov: bool) -> tuple[Array, Array | None]:
    """Smoothed error ``δx_s(t)`` (m, n) of output rows ``lo:hi``, relative to each row's
    filtered nominal, and with ``cov`` its covariance (m, n, n)."""
    st = run.storage
    N = len(st)
    n = run.layout.n
    k = run.out_k[lo:hi]
    c = run.out_c[lo:hi]
    m = hi - lo
    dx = np.empty((m, n))
    P = np.empty((m, n, n)) if cov else None
    # rows at their epoch (Φ = I, Q_d = 0): the interpolation reduces exactly to the smoothed
    # post-reset epoch, δx = G_k (δx_s(k) − u_k), P = G_k P_s(k) G_kᵀ
    at = np.flatnonzero(c < 0)
    if at.size:
        kb = k[at]
        dx[at] = res.dx_reset[kb]
        if P is not None:
            G = st.G_range(int(kb.min()), int(kb.max()) + 1)[kb - int(kb.min())]
            Pa = G @ res.P[kb] @ np.swapaxes(G, -1, -2)
            P[at] = 0.5 * (Pa + np.swapaxes(Pa, -1, -2))
    # rows between epochs: their transitions are rebuilt for this block only
    inner = np.flatnonzero(c >= 0)
    if inner.size:
        a, b = int(inner[0]), int(inner[-1]) + 1
        Phi_tk, Qd_tk = run.out_transitions(lo + a, lo + b)
        kb = k[a:b]
        kn = np.minimum(kb + 1, N - 1)
        k0 = int(kn.min())
        Phi_n = st.read("Phi", k0, int(kn.max()) + 1)[kn - k0]
        Phi_k1t = Phi_n @ np.linalg.inv(Phi_tk)
        d, Pi = interpolate(res, st, kb, Phi_tk, Qd_tk, Phi_k1t=Phi_k1t, cov=cov)
        dx[a:b] = d
        if P is not None:
            P[a:b] = Pi
    return dx, P


def smooth(run: FilterRun, block: int = 2048) -> SmoothedRun:
    """RTS smoothing of ``run``: the smoothed total state at the epochs
    (``nom_k ⊕ δx_s(k)``, pre-reset nominal) and at every output sample
    (``nom(t) ⊕ δx_s(t)`` with the exact interpolation of ``smoother.interpolate``), in blocks
    of about ``block`` rows; per row only the compact covariance (``out_cov``) is kept."""
    import time

    tic = time.perf_counter()
    lay = run.layout
    st = run.storage
    res = rts_smooth(st, lay, keep_cov=True, block=block)

    def blocks_of(dx: Array) -> dict[str, Array]:
        return {nm: dx[:, lay.slice(nm)] for nm in lay.names}

    dxe = blocks_of(res.dx)
    epoch_nav = correct_arrays(run.epoch_nav, dxe)
    epoch_est = {nm: run.epoch_est_pre[nm] + dxe[nm] for nm in run.epoch_est_pre}
    M = run.out_t.size
    n = lay.n
    nav_sl = {nm: lay.slice(nm) for nm in ("pos", "vel", "att")}
    out_cov = {"var": np.empty((M, n)), **{nm: np.empty((M, 3, 3)) for nm in nav_sl}}
    if M:  # row blocks: the n×n covariances and the corrections are per block only
        out_nav = {k_: np.empty_like(v) for k_, v in run.out_nav.items()}
        out_est = {nm: np.empty_like(v) for nm, v in run.out_est.items()}
        for lo, hi in run.row_blocks(block):
            dxb, Pb = _smoothed_rows(run, res, lo, hi, cov=True)
            for key, v in cov_blocks(Pb, nav_sl).items():
                out_cov[key][lo:hi] = v
            dxo_b = blocks_of(dxb)
            for key, v in correct_arrays({k_: v[lo:hi] for k_, v in run.out_nav.items()},
                                         dxo_b).items():
                out_nav[key][lo:hi] = v
            kb = run.out_k[lo:hi]
            for nm in out_est:
                out_est[nm][lo:hi] = run.epoch_est_post[nm][kb] + dxo_b[nm]
    else:
        out_nav = {k_: v[:0] for k_, v in run.out_nav.items()}
        out_est = {nm: v[:0] for nm, v in run.out_est.items()}
    return SmoothedRun(res, epoch_nav, res.P, epoch_est, out_nav, out_cov, out_est,
                       {"smoother_s": time.perf_counter() - tic}, run=run)


def nav_state_at(arrays: Mapping[str, Array], i: int, t: float = 0.0) -> NavState:
    """Row ``i`` of navigation arrays as a :class:`~navlab.ins.NavState`."""
    return NavState(t, arrays["R_EL"][i], float(arrays["z_EB"][i]), arrays["v_EB_L"][i],
                    arrays["R_LB"][i])


def wander_R_NL(R_EL: Array) -> Array:
    """``R_NL`` of navigation arrays (M,3,3)."""
    n = -np.asarray(R_EL)[..., :, 2]
    R_NL = np.swapaxes(nv.n_E2R_EN(n), -1, -2) @ np.asarray(R_EL)
    wa = np.arctan2(R_NL[..., 1, 0], R_NL[..., 0, 0])
    return rot_z(wa)


# --------------------------------------------------------------------------- pipeline


def prepare_run(config: EstimatorConfig, dataset: Any) -> tuple[Any, dict, list, FilterInit,
                                                                  ImuErrorModel]:
    """What :func:`run_filter` needs from a configuration and a loaded dataset: the IMU stream,
    the enabled aiding streams by name, their models (from the registry), the initial state
    and the IMU error model. Errors name the configuration key."""
    from navlab.estimation.models import configured_model

    streams = dataset.streams
    if config.imu.stream not in streams:
        raise ConfigError(f"imu.stream: no stream {config.imu.stream!r} in the dataset; "
                          f"streams are {sorted(streams)}")
    imu_model = config.imu.error_model()
    imu = streams[config.imu.stream]
    if imu.kind != "imu":
        raise ConfigError(f"imu.stream: stream {imu.name!r} has kind {imu.kind!r}, not 'imu'")
    models, used = [], {}
    for name, sc in config.streams.items():
        if not sc.enabled:
            continue
        if name not in streams:
            raise ConfigError(f"streams.{name}: no such stream in the dataset; streams are "
                              f"{sorted(streams)}")
        models.append(configured_model(sc.model, streams[name], sc.options, f"streams.{name}"))
        used[name] = streams[name]
    init = init_from_config(config.init, imu, imu_model, dataset.truth,  # init: the streams
                            streams={n: streams[n] for n in config.streams if n in streams},
                            filter_streams=list(used))
    return imu, used, models, init, imu_model


def run_estimator(config: EstimatorConfig, config_text: str = "", *, base_dir: Any = None,
                  dataset: Any = None, progress: Any = None) -> Any:
    """The whole pipeline from a configuration: read the dataset, build the models from the
    registry, initialise, filter, smooth, write the outputs; returns the
    :class:`~navlab.estimation.result.Result`. Relative paths are relative to ``base_dir``.
    ``dataset``: an already loaded :class:`~navlab.data.Dataset` (then ``config.dataset`` only
    names it for the hash, if the file exists). ``progress(stage, fraction)`` is called
    as the work proceeds (``stage`` ∈ filter, smoother, done)."""
    from pathlib import Path

    from navlab.data import read_dataset
    from navlab.estimation.result import dataset_hash, export_csv, make_result

    base = Path(base_dir) if base_dir is not None else Path(".")
    path = None if config.dataset is None else base / config.dataset
    if dataset is None:
        if path is None:
            raise ConfigError("dataset: no dataset path in the configuration")
        dataset = read_dataset(path)
    if getattr(dataset, "kind", "dataset") != "dataset":
        raise ConfigError(f"dataset: {path or 'the dataset'} is a {dataset.kind!r} file (an "
                          "estimator result?), not a dataset; give the dataset it came from")
    out = config.outputs
    if out.csv and out.csv_point != "imu" and out.csv_point not in config.streams:
        raise ConfigError(f"outputs.csv_point: {out.csv_point!r} is neither 'imu' nor one of "
                          f"the streams ({', '.join(config.streams)})")
    imu, used, models, init, imu_model = prepare_run(config, dataset)

    def stage(name: str, frac: float) -> None:
        if progress is not None:
            progress(name, frac)

    # The per-epoch linear algebra is on small matrices (n ≈ 15–40): multi-threaded BLAS only
    # adds overhead there, and on a loaded machine it was measured 3.6× slower. One thread.
    with threadpool_limits(limits=1, user_api="blas"):
        run = run_filter(imu, used, models, init, config, imu_model=imu_model,
                         progress=lambda f: stage("filter", f))
        stage("smoother", 0.0)
        sm = smooth(run) if config.filter.smoother else None
    stage("done", 1.0)
    h = dataset_hash(path) if path is not None and path.is_file() else ""
    res = make_result(run, sm, config_text=config_text, dataset_hash=h)
    if out.result:
        res.write(base / out.result)
    if out.csv:
        export_csv(res, base / out.csv, solution=out.csv_solution if sm is not None else "filter",
                   point=out.csv_point)
    return res
