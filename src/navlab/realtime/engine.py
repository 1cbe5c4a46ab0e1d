"""The streaming estimator: :class:`StreamingFilter`, the filter of ``navlab process`` fed one
sample at a time (``docs/realtime.md``).

It runs the batch filter's own pieces (:class:`~navlab.processing.loop.FilterLoop`: the layout,
the one nominal vector, the compiled propagation :func:`~navlab.processing._kernels.
propagate_interval`, the update of each measurement) on a sliding IMU buffer, so that fed in
order it reproduces the batch filter (same epochs, same sub-chunks of at most
``filter.max_interval``, same output rows):

* an aiding sample waits until the IMU has passed its time (plus ``hold``); then the interval
  up to it is propagated, the epoch's samples are processed, the errors fed back;
* between epochs, the IMU is propagated one closed sub-chunk at a time (a sub-chunk is closed
  when a sample of the next one arrives), continuing the interval's sub-chunk grid, so the
  output rows come out at most one sub-chunk (``max_interval``) after their time;
* a sample stamped before the propagated time (a delayed or out-of-sequence measurement) is
  applied at its own time: the state is restored from the last checkpoint before it (taken
  at every epoch and at sub-chunk ends, kept for ``history`` seconds) and the IMU and aiding
  samples since are processed again (re-propagation); the re-computed output rows are
  emitted again with ``revision`` > 0;
* a fixed-lag smoother (``lag`` [s]) runs the RTS backward pass over the epochs of the last
  ``lag`` seconds after every epoch: the estimate at the epoch ``lag`` before the newest one
  equals the RTS smoother of all data up to the newest epoch (the backward pass from the end
  never needs epochs before the one it estimates).

Memory is bounded: the IMU buffer, the events, the checkpoints and the epoch records cover
``history`` (and ``lag``) seconds; solutions not drained are kept up to ``max_solutions``.
"""

from __future__ import annotations

import bisect
import copy
import json
import logging
import math
import time
from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from navlab.data import Stream
from navlab.data.kinds import get_kind
from navlab.ins._kernels import N_ACC, _orthonormalize
from navlab.ins._kernels import nav_loop as _nav_loop
from navlab.processing import _kernels as K
from navlab.processing.config import ConfigError, EstimatorConfig
from navlab.processing.initial import FilterInit, init_from_config, rotate_increments
from navlab.processing.loop import FilterLoop, _Rows, _Segments, output_every
from navlab.processing.nominal import NominalLayout

Array = NDArray[np.float64]

__all__ = ["StreamingFilter", "describe_streams", "warm_up"]

log = logging.getLogger("navlab.realtime")

_NAN = float("nan")
#: output-row parts (``early``): navigation only / the completion of one / both at once
_PART_NAV, _PART_COV, _PART_FULL = 1, 2, 0
_PART_NAMES = {_PART_NAV: "nav", _PART_COV: "cov", _PART_FULL: "full"}
_NAN3 = np.full(3, _NAN)
_F64 = np.dtype(np.float64)
#: ``solutions(urgent=True)`` leaves completions for later while fewer rows than this wait
#: (a caller that is never idle, e.g. a replay at maximum speed, still gets them all)
_URGENT_KEEP = 512
#: nav_loop's arguments in propagate_interval: coning and sculling, no depth hold, masked rows
_FLAGS = np.array([1, 1, 0], dtype=np.int64)
_HOLD_Z = np.zeros(1)
_OUT_MASKED = np.int64(-1)
#: aiding-sample keys that are not fields
_META = ("sigma", "cov", "quality")


# --------------------------------------------------------------------------- descriptions


def _template(name: str, desc: Any) -> Stream:
    """A zero-sample stream carrying kind, fields, mounting and parameters of ``desc``: a
    :class:`~navlab.data.Stream` (its samples dropped) or a mapping ``{kind, fields?, R_BS?,
    p_BS_B?, params?, sigma_fields?}`` (``fields``: names; default the kind's required and
    measurement fields)."""
    if isinstance(desc, Stream):
        return desc.rows(slice(0, 0))
    if not isinstance(desc, Mapping) or "kind" not in desc:
        raise ConfigError(f"streams: {name!r}: give a Stream or a mapping with 'kind'")
    spec = get_kind(str(desc["kind"]))
    names = desc.get("fields")
    if names is None:
        names = list(dict.fromkeys([*spec.required_names, *spec.measurement]))
    fields = {}
    for f in names:
        fs = spec.specs.get(f)
        shape = (0, *fs.shape) if fs is not None and fs.shape else (0,)
        fields[str(f)] = np.zeros(shape)
    return Stream(name, spec.name, np.zeros(0), fields=fields,
                  R_BS=None if desc.get("R_BS") is None else np.asarray(desc["R_BS"], float),
                  p_BS_B=None if desc.get("p_BS_B") is None else np.asarray(desc["p_BS_B"],
                                                                             float),
                  params=dict(desc.get("params", {})), sigma_fields=desc.get("sigma_fields"),
                  validate=False)


def describe_streams(dataset: Any) -> dict[str, Stream]:
    """The stream descriptions of a dataset (or any mapping of streams): its streams without
    samples."""
    streams = getattr(dataset, "streams", dataset)
    return {name: _template(name, s) for name, s in streams.items()}


# --------------------------------------------------------------------------- pieces


@dataclass
class _Event:
    """One aiding sample: time, model index, arrival number, its (1-row) samples."""

    t: float
    j: int
    seq: int
    name: str
    smp: Any
    raw: dict


class _ImuBuffer:
    """Sliding, contiguous IMU arrays (what :func:`propagate_interval` reads): ``t``, ``dt``,
    ``start`` = t − dt, ``dth``, ``dv`` (in B), ``out`` (an output row ends there)."""

    def __init__(self, cap: int) -> None:
        self.cap = cap
        self.t = np.empty(cap)
        self.dt = np.empty(cap)
        self.start = np.empty(cap)
        self.dth = np.empty((cap, 3))
        self.dv = np.empty((cap, 3))
        self.out = np.zeros(cap, dtype=np.bool_)
        self.count = 0
        self.absolute = 0  # samples ever appended (output-row counter)

    def views(self) -> tuple:
        c = self.count
        return (self.t[:c], self.dt[:c], self.start[:c], self.dth[:c], self.dv[:c],
                self.out[:c])

    def drop(self, k: int) -> None:
        """Forget the first ``k`` samples."""
        c = self.count
        for a in (self.t, self.dt, self.start, self.dth, self.dv, self.out):
            a[:c - k] = a[k:c]
        self.count = c - k

    def grow(self) -> None:
        new = 2 * self.cap
        for name in ("t", "dt", "start", "dth", "dv", "out"):
            old = getattr(self, name)
            arr = np.zeros((new, *old.shape[1:]), dtype=old.dtype)
            arr[:self.count] = old[:self.count]
            setattr(self, name, arr)
        self.cap = new


class _EpochRing:
    """The Kalman filter's epoch storage for a streaming run: the last epochs only (what the
    fixed-lag smoother reads), with their index."""

    path = None

    def __init__(self, n: int, keep: int) -> None:
        self.n = n
        self.items: deque = deque(maxlen=max(keep, 2))
        self.count = 0
        self.on_append: Any = None

    def append(self, t: float, Phi: Array, x_prior: Array, P_prior: Array, x_post: Array,
               P_post: Array, dx_fb: Array | None = None, G: Array | None = None) -> int:
        k = self.count
        self.items.append((k, float(t), Phi.copy(), x_prior.copy(), P_prior.copy(),
                           x_post.copy(), P_post.copy(),
                           np.zeros(self.n) if dx_fb is None else dx_fb.copy(),
                           None if G is None else G.copy()))
        self.count += 1
        if self.on_append is not None:
            self.on_append()
        return k

    def truncate(self, k: int) -> None:
        """Forget epochs ``k`` and later."""
        while self.items and self.items[-1][0] >= k:
            self.items.pop()
        self.count = k

    def flush(self) -> None:
        pass


class _Loop(FilterLoop):
    """A :class:`FilterLoop` without a recorded IMU or schedule: the streaming filter drives
    its propagation, updates and feedback."""

    def __init__(self, models: list, init: FilterInit, fcfg: Any, imu_model: Any, tol: float,
                 storage: Any, cap: int) -> None:
        self.streams = {}
        self.models = models
        self.fcfg, self.imu_model, self.init = fcfg, imu_model, init
        self.t0 = float(init.nav.t)
        self.tol = tol
        self._build(storage)
        self.skipped = {m.name: {} for m in models}
        n = self.layout.n
        n_est = int(self.nominal.est_tab[:, 0].sum()) if len(self.nominal.est_tab) else 0
        self.rows = _Rows(cap + 3, n, n_est, 0)
        self.segs = _Segments(n)
        self.tables = (np.empty((K.P_MAX + 1, n, n)), np.empty((K.P_MAX + 1, n, n)))
        self.resize(cap)
        self.t_cur = self.t0
        self.epoch_t, self.epoch_nom = [], []

    def resize(self, cap: int) -> None:
        w = cap + 3
        self.work = (np.empty(w), np.empty(w), np.empty(w), np.empty(w, dtype=np.int64),
                     np.empty(w, dtype=np.bool_))
        if self.rows.t.size < w:
            n = self.layout.n
            self.rows = _Rows(w, n, self.rows.est.shape[1], 0)


_KF_STATE = ("_x", "_P", "t", "epoch", "_Phi_in", "_x_prior", "_P_prior", "_x_post", "_P_post",
             "_u", "_G", "_stored", "gate_prob")


def _copy(v: Any) -> Any:
    return v.copy() if isinstance(v, np.ndarray) else v


# --------------------------------------------------------------------------- the filter


def _ins_only(config: EstimatorConfig) -> None:
    """The streaming filter runs the INS; ``filter.mode: no_imu`` (Paper III's dead reckoning,
    docs/no_imu.md) is for ``navlab process`` only."""
    if config.filter.mode != "ins":
        raise ConfigError(f"filter.mode: {config.filter.mode!r} is a post-processing filter "
                          "(navlab process); the streaming filter runs the INS ('ins')")


class StreamingFilter:
    """The estimator of ``navlab process`` fed sample by sample (module docstring).

    ``config``: the estimator configuration (:class:`~navlab.processing.config.
    EstimatorConfig`; its ``dataset`` and ``outputs`` are not used); ``streams``: name →
    description (a dataset's :class:`~navlab.data.Stream`, whose samples are ignored, or a
    mapping ``{kind, fields?, R_BS?, p_BS_B?, params?}``), the IMU stream of ``imu.stream``
    among them. ``init``: the initial state (default: from ``config.init`` at the first IMU
    sample — mode ``given``, or ``alignment`` on the first ``alignment_duration`` of IMU);
    ``imu_dt``: the IMU's nominal period [s] for the output rate (default: the IMU stream's
    ``params['dt']`` or ``1/params['rate']``, else its first sample's ``dt``);
    ``history`` [s]: how far back a delayed sample is still applied at its own time;
    ``hold`` [s]: wait this long (IMU time) before processing an epoch, so samples delayed by
    less need no re-propagation; ``lag`` [s]: the fixed-lag smoother's lag (``None``: off);
    ``max_solutions``: undrained solutions kept (the oldest are dropped and counted).
    """

    def __init__(self, config: EstimatorConfig, streams: Mapping[str, Any], *,
                 init: FilterInit | None = None, imu_dt: float | None = None,
                 history: float = 30.0, hold: float = 0.0, lag: float | None = None,
                 max_solutions: int = 10_000, models: list | None = None,
                 early: bool = False, defer: bool = False) -> None:
        from navlab.estimation.models import configured_model
        from navlab.processing.pipeline import _mounted

        _ins_only(config)
        self.config = config
        self.fcfg = config.filter
        if not history > 0 or hold < 0 or (lag is not None and not lag > 0):
            raise ValueError(f"StreamingFilter: need history > 0, hold >= 0, lag > 0 or None "
                             f"(got {history}, {hold}, {lag})")
        self.history, self.hold, self.lag = float(history), float(hold), lag
        specs = _mounted(config, {n: _template(n, s) for n, s in streams.items()})
        self.specs = specs
        self.imu_name = config.imu.stream
        if self.imu_name not in specs:
            raise ConfigError(f"imu.stream: no stream {self.imu_name!r} among the streams "
                              f"{sorted(specs)}")
        if specs[self.imu_name].kind != "imu":
            raise ConfigError(f"imu.stream: stream {self.imu_name!r} has kind "
                              f"{specs[self.imu_name].kind!r}, not 'imu'")
        self.imu_model = config.imu.error_model()
        if models is None:
            models = []
            for name, sc in config.streams.items():
                if not sc.enabled:
                    continue
                if name not in specs:
                    raise ConfigError(f"streams.{name}: no such stream; streams are "
                                      f"{sorted(specs)}")
                models.append(configured_model(sc.model, specs[name], sc.options,
                                               f"streams.{name}"))
        self.models = list(models)
        self.model_index = {m.name: j for j, m in enumerate(self.models)}
        R_BS = np.asarray(specs[self.imu_name].R_BS, dtype=float)
        self._R_imu = None if np.allclose(R_BS, np.eye(3), rtol=0, atol=1e-15) else R_BS
        self._imu_dt = imu_dt if imu_dt is not None else _param_dt(specs[self.imu_name])
        self._init = init
        self.max_solutions = int(max_solutions)
        names = [self.imu_name, *self.model_index]
        self.counts = {nm: {"received": 0, "used": 0} for nm in names}
        self.rejected: dict[str, dict[str, int]] = {nm: {} for nm in names}
        self.last_nis: dict[str, float] = {}
        self.last_t: dict[str, float] = {}
        self.first_t: dict[str, float] = {}
        self.latency: deque = deque(maxlen=2000)
        self._solutions: deque = deque()
        self._lagged: deque = deque()
        self.dropped_solutions = 0
        self.revisions = 0
        self.loop: _Loop | None = None
        self._pending_imu: list = []  # IMU samples before the initial state (alignment)
        self._seq = 0
        self.events: list[_Event] = []
        self._keys: list[tuple] = []
        self.next_ev = 0
        self._started = False
        self._revise_until = -math.inf
        self._emit_after = -math.inf
        self._flushing = False
        self._last_emitted = -math.inf
        self.early, self.defer = bool(early), bool(defer)
        self._pv: dict | None = None  # the navigation preview of the open sub-chunk (early)
        self._pv_last = -math.inf  # navigation-only rows emitted up to this time
        self._pv_rows: deque = deque()  # (t, revision) of those not yet completed
        #: epochs (aiding updates after the first) processed so far, re-runs included: a push
        #: that changes it carried an epoch
        self.epochs_run = 0

    # --- construction from a dataset -------------------------------------------------------
    @classmethod
    def from_dataset(cls, config: EstimatorConfig, dataset: Any, **kw: Any) -> StreamingFilter:
        """A streaming filter with the models and initial state ``navlab process`` would use
        for ``dataset`` (:func:`~navlab.processing.pipeline.prepare_run`; the initial state
        may need the whole record, e.g. ``init.mode: truth``) and the IMU's median period."""
        from navlab.processing.initial import imu_arrays
        from navlab.processing.pipeline import prepare_run

        _ins_only(config)
        imu, used, models, init, _ = prepare_run(config, dataset)
        dt = float(np.median(imu_arrays(imu)[1]))
        streams = {config.imu.stream: dataset.streams[config.imu.stream],
                   **{n: dataset.streams[n] for n in used}}
        kw.setdefault("init", init)
        kw.setdefault("imu_dt", dt)
        return cls(config, streams, models=models, **kw)

    # --- input ---------------------------------------------------------------------------
    def push(self, stream: str, t: float, values: Mapping[str, Any]) -> None:
        """One sample of ``stream`` at ``t`` [s]: the IMU (``dtheta``, ``dv`` [rad, m/s] in S,
        ``dt`` [s] optional) or an aiding stream (its fields; ``sigma``/``cov``/``quality``
        optional). Rejected samples are counted by reason (:meth:`status`)."""
        tic = time.perf_counter()
        t = float(t)
        if stream == self.imu_name:
            self._push_imu(t, values)
        elif stream in self.model_index:
            self._push_aiding(stream, t, values)
        else:
            self._reject(stream, "unknown stream")
            return
        self.latency.append(time.perf_counter() - tic)

    def _reject(self, stream: str, reason: str) -> None:
        d = self.rejected.setdefault(stream, {})
        d[reason] = d.get(reason, 0) + 1

    def _seen(self, stream: str, t: float) -> None:
        c = self.counts.get(stream)
        if c is None:
            c = self.counts[stream] = {"received": 0, "used": 0}
        c["received"] += 1
        self.first_t.setdefault(stream, t)
        last = self.last_t.get(stream)
        if last is None or t > last:
            self.last_t[stream] = t

    def _push_imu(self, t: float, values: Mapping[str, Any]) -> None:
        self._seen(self.imu_name, t)
        try:
            dth, dv = values["dtheta"], values["dv"]
            if type(dth) is not np.ndarray or dth.shape != (3,) or dth.dtype != _F64:
                dth = np.asarray(dth, dtype=float).reshape(3)
            if type(dv) is not np.ndarray or dv.shape != (3,) or dv.dtype != _F64:
                dv = np.asarray(dv, dtype=float).reshape(3)
        except (KeyError, ValueError):
            self._reject(self.imu_name, "missing or malformed dtheta/dv")
            return
        x, y = dth.tolist(), dv.tolist()
        if not math.isfinite(t + (x[0] + x[1] + x[2]) + (y[0] + y[1] + y[2])):  # NaN/inf
            self._reject(self.imu_name, "non-finite value")
            return
        last = self._imu_last()
        if last is not None:
            tol = 1e-6 * (self._imu_dt or 1e-3)
            if abs(t - last) <= tol:
                self._reject(self.imu_name, "duplicate stamp")
                return
            if t < last:
                self._reject(self.imu_name, "backwards stamp")
                return
        dt = values.get("dt")
        if dt is None:
            dt = (t - last) if last is not None else self._imu_dt
        if dt is None or not float(dt) > 0:
            self._reject(self.imu_name, "no dt for the first sample" if dt is None else
                         "non-positive dt")
            return
        dt = float(dt)
        if self._imu_dt is None:
            self._imu_dt = dt
        if self._R_imu is not None:  # (the batch filter's arithmetic: imu_arrays)
            dth = rotate_increments(self._R_imu, dth)
            dv = rotate_increments(self._R_imu, dv)
        if self.loop is None:
            self._pending_imu.append((t, dt, dth, dv))
            if not self._try_init():
                return
            return
        if t <= self.loop.t0:
            self.buf.absolute += 1  # counts for the output rows, as in the batch record
            self._reject(self.imu_name, "before the start")
            return
        self._append_imu(t, dt, dth, dv)
        self.counts[self.imu_name]["used"] += 1
        self._advance()

    def _imu_last(self) -> float | None:
        if self.loop is not None and self.buf.count:
            return float(self.buf.t[self.buf.count - 1])
        if self._pending_imu:
            return self._pending_imu[-1][0]
        return None

    def _push_aiding(self, name: str, t: float, values: Mapping[str, Any]) -> None:
        self._seen(name, t)
        if not math.isfinite(t):
            self._reject(name, "non-finite time")
            return
        ev = self._event(name, t, values)
        if ev is not None:
            self._insert(ev)

    def _event(self, name: str, t: float, values: Mapping[str, Any]) -> _Event | None:
        """The event of one aiding sample (its model's samples of it), ``None`` if malformed
        (counted)."""
        j = self.model_index[name]
        spec = self.specs[name]
        fields = {k: np.asarray(v, dtype=float if k != "transponder_id" else None)[None]
                  for k, v in values.items() if k not in _META}
        extra = {k: np.asarray(values[k])[None] for k in _META if values.get(k) is not None}
        one = replace(spec, t=np.array([t]), fields={**{k: v for k, v in spec.fields.items()
                                                        if k not in fields}, **fields},
                      sigma=extra.get("sigma"), cov=extra.get("cov"),
                      quality=extra.get("quality"), validate=False)
        try:
            smp = self.models[j].samples(one)
        except (KeyError, ValueError, IndexError) as exc:
            self._reject(name, f"malformed sample ({type(exc).__name__})")
            log.warning("stream %r sample at t = %s s: %s", name, t, exc)
            return None
        ev = _Event(t, j, self._seq, name, smp, {k: np.asarray(v) for k, v in values.items()})
        self._seq += 1
        return ev

    def _insert(self, ev: _Event) -> None:
        if self.loop is None:  # before the initial state: kept for its first epoch
            self._add_event(ev)
            return
        L = self.loop
        tol = L.tol
        if ev.t < L.t0 - 1e-9:
            self._reject(ev.name, "before the start")
            return
        i = bisect.bisect_left(self._keys, (ev.t - tol, -1, -1))
        while i < len(self.events) and self.events[i].t <= ev.t + tol:
            if self.events[i].name == ev.name:
                self._reject(ev.name, "duplicate stamp")
                return
            i += 1
        if self._started and ev.t <= L.t_cur + tol:  # delayed: re-propagate from a checkpoint
            ck = None
            for c in reversed(self.checkpoints):
                if c["after"] < ev.t - tol:
                    ck = c
                    break
            if ck is None:
                self._reject(ev.name, "late: older than the history")
                log.warning("stream %r: sample at t = %.3f s arrived too late (older than "
                            "the history of %.3f s): dropped", ev.name, ev.t, self.history)
                return
            self._add_event(ev)
            self.revisions += 1
            self._revise_until = max(self._revise_until, float(self.buf.t[self.buf.count - 1]))
            self._restore(ck)
            self._advance()
            return
        if self._started and ev.t <= self._pv_last + tol:
            # navigation rows after its time were emitted (early): its epoch revises them
            self.revisions += 1
            self._unpreview(ev.t - tol)
        self._add_event(ev)
        if self._started:
            self._advance()

    def _add_event(self, ev: _Event) -> None:
        key = (ev.t, ev.j, ev.seq)
        i = bisect.bisect(self._keys, key)
        self._keys.insert(i, key)
        self.events.insert(i, ev)
        if i < self.next_ev:
            self.next_ev += 1

    # --- initial state -----------------------------------------------------------------------
    def _imu_stream(self, rows: list) -> Stream:
        t = np.array([r[0] for r in rows])
        return Stream(self.imu_name, "imu", t, fields={
            "dt": np.array([r[1] for r in rows]), "dtheta": np.array([r[2] for r in rows]),
            "dv": np.array([r[3] for r in rows])}, validate=False)

    def _try_init(self) -> bool:
        rows = self._pending_imu
        init = self._init
        if init is None:
            cfg = self.config.init
            if cfg.mode == "alignment":
                t_start = rows[0][0] - rows[0][1] if cfg.t0 is None else float(cfg.t0)
                if rows[-1][0] < t_start + cfg.alignment_duration + 1e-9:
                    return False
            elif cfg.mode != "given":
                raise ConfigError(f"init.mode: {cfg.mode!r} needs the recorded data; give the "
                                  "streaming filter an init (StreamingFilter.from_dataset or "
                                  "init=) or use 'given' or 'alignment'")
            init = init_from_config(cfg, self._imu_stream(rows), self.imu_model)
        self._start(init)
        for r in rows:
            if r[0] > init.nav.t:
                self._append_imu(*r)
                self.counts[self.imu_name]["used"] += 1
            else:
                self.buf.absolute += 1
        self._pending_imu = []
        old = self.events
        self.events, self._keys, self.next_ev = [], [], 0
        for ev in old:
            self._insert(ev)
        self._advance()
        return True

    def _start(self, init: FilterInit) -> None:
        fcfg = self.fcfg
        dt = self._imu_dt
        self.every = output_every(fcfg, dt)
        tol = 1e-6 * dt
        cap = max(256, int(2 * (self.history + self.hold + 2 * fcfg.max_interval) / dt) + 8)
        n_keep = 4 + (0 if self.lag is None else int(self.lag / dt) + 4)
        self.buf = _ImuBuffer(cap)
        self.loop = L = _Loop(self.models, init, fcfg, self.imu_model, tol, None, cap)
        n = L.layout.n
        self.ring = _EpochRing(n, n_keep)
        self.ring.on_append = self._fixed_lag if self.lag is not None else None
        L.kf.storage = self.ring
        self.enom: deque = deque()  # (epoch index, t, pre-reset nominal) for the fixed lag
        self.checkpoints: deque = deque()
        self._new_interval()
        self.mi = float(fcfg.max_interval)

    def _append_imu(self, t: float, dt: float, dth: Array, dv: Array) -> None:
        b = self.buf
        if b.count == b.cap:
            self._trim_imu()
        c = b.count
        b.t[c], b.dt[c], b.start[c] = t, dt, t - dt
        b.dth[c], b.dv[c] = dth, dv
        k = b.absolute
        b.out[c] = (k % self.every == self.every - 1) and t > self.loop.t0
        b.absolute = k + 1
        b.count = c + 1

    def _trim_imu(self) -> None:
        b = self.buf
        keep_from = self.loop.t_cur
        if self.checkpoints:
            keep_from = min(keep_from, self.checkpoints[0]["t_cur"])
        k = int(np.searchsorted(b.t[:b.count], keep_from + self.loop.tol, side="right")) - 1
        k = max(k, 0)
        if k < b.count // 4:  # not enough to free: the history holds it all
            b.grow()
            self.loop.resize(b.cap)
            return
        b.drop(k)
        self._gi -= k
        self._boundary -= k

    # --- the engine --------------------------------------------------------------------------
    def _new_interval(self) -> None:
        n = self.loop.layout.n
        self.Phi_acc, self.Qd_acc = np.eye(n), np.zeros((n, n))
        self.P_ep = self.loop.kf._P.copy()
        self.partial_done = False
        self.t_int = self.loop.t_cur
        self.s0 = _NAN
        self._gi = -1  # last buffered sample whose sub-chunk group is known
        self._gval = -1
        self._boundary = -1  # last sample of the closed sub-chunks

    def _group(self, i: int) -> int:
        b = self.buf
        a = max(float(b.start[i]), self.t_int)
        bb = float(b.t[i])
        return math.floor(((bb - (bb - a)) - self.s0) / self.mi + 1e-9)

    def _scan(self) -> None:
        """Sub-chunk groups of the buffered samples after the propagated time."""
        b, L = self.buf, self.loop
        c = b.count
        if self._gi < 0:
            i0 = int(np.searchsorted(b.t[:c], L.t_cur + L.tol, side="right"))
            while i0 < c and float(b.t[i0]) - max(float(b.start[i0]), L.t_cur) <= L.tol:
                i0 += 1
            if i0 >= c:
                return
            if math.isnan(self.s0):
                a = max(float(b.start[i0]), L.t_cur)
                bb = float(b.t[i0])
                self.s0 = bb - (bb - a)
            self._gi, self._gval = i0, self._group(i0)
        for i in range(self._gi + 1, c):
            g = self._group(i)
            if g > self._gval:
                self._boundary, self._gval = i - 1, g
            self._gi = i

    def _advance(self) -> None:
        """Process what the buffered IMU allows: ready epochs, then closed sub-chunks."""
        L, b = self.loop, self.buf
        if b.count == 0 and not self.events:
            return
        imu_last = float(b.t[b.count - 1]) if b.count else L.t0
        tol = L.tol
        t_before = L.t_cur
        if not self._started:
            if imu_last <= L.t0 + self.hold + tol:
                return
            self._checkpoint(-math.inf, started=False)  # a late sample of the first epoch
            evs = self._take_group(L.t0 + tol, initial=True)
            rates = L._rates()
            for ev in evs:
                self._apply(ev, rates, L.t0)
            L._finish_epoch(False)
            self._after_epoch(evs)
            self._started = True
        while self.next_ev < len(self.events) and self._ready(self.events[self.next_ev].t,
                                                              imu_last):
            evs = self._take_group(None)
            self.epochs_run += 1
            T = evs[0].t
            deferred = self._call(T, True)
            L.kf.predict(self.Phi_acc, self.Qd_acc, T)
            rates = L._rates()
            for ev in evs:
                self._apply(ev, rates, T)
            L._finish_epoch(deferred)
            self._after_epoch(evs)
        if self.early:
            self._preview()
        if not self.defer or imu_last - L.t_cur > max(2.0, 4.0 * self.mi):
            self._close()
        if L.t_cur != t_before:  # something was propagated: forget what left the history
            self._trim()

    def _close(self) -> bool:
        """Propagate the closed sub-chunks (those a later IMU sample has ended) before the
        next pending epoch: their rows come out with their covariance."""
        L, b = self.loop, self.buf
        self._scan()
        if self._boundary >= 0:
            T_p = float(b.t[self._boundary])
            limit = self.events[self.next_ev].t if self.next_ev < len(self.events) else math.inf
            if T_p > L.t_cur + L.tol and T_p < limit - L.tol:
                self._call(T_p, False)
                if not self.checkpoints or L.t_cur - self.checkpoints[-1]["t_cur"] >= self.mi:
                    self._checkpoint()
                return True
        return False

    def work(self) -> bool:
        """The deferred work of a ``defer`` filter: propagate the closed sub-chunks (their
        rows' covariance, ``part`` "cov"). Returns whether there was any; call it while no
        input waits (``navlab realtime`` does), so that it never delays a sample's
        navigation row. Without calls the rows are completed at the next epoch."""
        if self.loop is None or not self._started:
            return False
        L = self.loop
        t_before = L.t_cur
        did = self._close()
        if L.t_cur != t_before:
            self._trim()
        return did

    def _preview(self) -> None:
        """``early``: the navigation state after each new IMU sample of the open sub-chunks,
        emitted at once (``part`` "nav", σ NaN). The kernel's own strapdown
        (:func:`~navlab.ins._kernels.nav_loop`) one sample at a time from the propagated
        state, with the kernel's arithmetic of the interval (samples cut at its start, the
        sub-chunk grid, at each sub-chunk end the navigation written to the nominal, its
        Gauss–Markov decay and the new compensation, the orthonormalisation every 100
        samples of a sub-chunk), so each row's navigation state is the one
        :func:`propagate_interval` computes later, bit for bit. Stops before the next pending
        aiding sample: the rows after it wait for its epoch."""
        L, b = self.loop, self.buf
        if not self._started:
            return
        c = b.count
        base = b.absolute - c  # absolute number of buffer row 0
        tol = L.tol
        limit = (self.events[self.next_ev].t - tol if self.next_ev < len(self.events)
                 else math.inf)
        pv = self._pv
        if pv is None:
            self._scan()
            i0 = int(np.searchsorted(b.t[:c], L.t_cur + tol, side="right"))
            if i0 >= c or float(b.t[i0]) >= limit:
                return
            nom = L.nom.copy()
            comp = np.empty(30)
            K.comp_array(nom, comp)
            pv = self._pv = {
                "next": base + i0, "g": None, "n": 0, "Tsub": 0.0, "nom": nom,
                "comp": comp, "prev": L.prev.copy(),
                "R_EL": nom[K.NAV_R_EL:K.NAV_R_EL + 9].reshape(3, 3).copy(),
                "z": nom[K.NAV_Z:K.NAV_Z + 1].copy(), "v": nom[K.NAV_V:K.NAV_V + 3].copy(),
                "R_LB": nom[K.NAV_R_LB:K.NAV_R_LB + 9].reshape(3, 3).copy(),
                "dts": np.empty(1), "dth": np.empty((1, 3)), "dv": np.empty((1, 3)),
                "o": (np.empty((1, 3, 3)), np.empty(1), np.empty((1, 3)), np.empty((1, 3, 3))),
                "acc": np.empty(N_ACC), "mask": np.ones(1, dtype=np.bool_),
                "tmp": (np.empty((3, 3)), np.empty((3, 3)))}
        args = pv.get("args")
        if args is None:  # the kernel's arguments (arrays updated in place): built once
            fq = L.fq
            args = pv["args"] = (pv["R_EL"], pv["z"], pv["v"], pv["R_LB"], pv["prev"],
                                 pv["dts"], pv["dth"], pv["dv"], pv["comp"], fq.a, fq.e2,
                                 fq.omega_ie, _FLAGS, _HOLD_Z, _OUT_MASKED, *pv["o"],
                                 pv["acc"], pv["mask"])
        R_EL, z, v, R_LB = pv["R_EL"], pv["z"], pv["v"], pv["R_LB"]
        dts, dth0, dv0 = pv["dts"], pv["dth"][0], pv["dv"][0]
        tb, sb, db, out = b.t, b.start, b.dt, b.out
        t_int, s0, mi = self.t_int, self.s0, self.mi
        while True:
            i = pv["next"] - base
            if i >= c:
                break
            ti = float(tb[i])
            if ti >= limit:
                break
            a = max(float(sb[i]), t_int)
            g = math.floor(((ti - (ti - a)) - s0) / mi + 1e-9)  # (as _group)
            if pv["g"] is not None and g != pv["g"]:
                self._pv_boundary(pv)
            pv["g"] = g
            pv["next"] += 1
            seg = ti - a
            if seg <= tol:  # (as the kernel's cursor: nothing of it after the cut)
                continue
            f = seg / float(db[i])
            dts[0] = seg
            np.multiply(b.dth[i], f, out=dth0)
            np.multiply(b.dv[i], f, out=dv0)
            _nav_loop(*args)
            pv["Tsub"] += seg
            n = pv["n"] = pv["n"] + 1
            if n % 100 == 0:  # nav_loop's orthonormalisation in a sub-chunk's run
                _orthonormalize(R_LB, *pv["tmp"])
                _orthonormalize(R_EL, *pv["tmp"])
            if out[i] and ti > self._pv_last and ti > self._emit_after:
                nav = np.concatenate((R_EL.ravel(), z, v, R_LB.ravel()))  # (NAV_* order)
                rev = int(ti <= self._revise_until)
                self._emit(self._solutions, (ti, nav, None, None, None, None, None, None,
                                             rev, _PART_NAV))
                self._pv_rows.append((ti, rev))
                self._pv_last = ti

    def _pv_boundary(self, pv: dict) -> None:
        """A sub-chunk of the preview ends: as the kernel, the nominal takes the navigation
        state and decays (Gauss–Markov means), the compensation follows."""
        nl, nom = self.loop.nominal, pv["nom"]
        nom[K.NAV_R_EL:K.NAV_R_EL + 9] = pv["R_EL"].ravel()
        nom[K.NAV_Z] = pv["z"][0]
        nom[K.NAV_V:K.NAV_V + 3] = pv["v"]
        nom[K.NAV_R_LB:K.NAV_R_LB + 9] = pv["R_LB"].ravel()
        K.decay(nom, pv["Tsub"], nl.dec_idx, nl.dec_rate, nl.rot_off, nl.rot_rate)
        K.comp_array(nom, pv["comp"])
        pv["n"], pv["Tsub"] = 0, 0.0

    def _unpreview(self, t: float) -> None:
        """The navigation rows emitted after ``t`` are no longer the filter's (a sample before
        them arrived): they will be emitted again, as revisions."""
        self._pv = None
        if self._pv_last > t:
            self._revise_until = max(self._revise_until, self._pv_last)
            self._pv_last = t
        while self._pv_rows and self._pv_rows[-1][0] > t:
            self._pv_rows.pop()

    def _ready(self, t: float, imu_last: float) -> bool:
        """An epoch at ``t`` is processed once the IMU has reached it (the sample ending at or
        covering ``t`` has arrived) plus ``hold``; at the end of the input once the IMU
        reaches it, as the batch filter's record."""
        if self._flushing:
            return t <= imu_last + 1e-9
        return imu_last >= t + self.hold - self.loop.tol

    def _take_group(self, upto: float | None, initial: bool = False) -> list[_Event]:
        """The next epoch's events (chained within the tolerance, as the batch schedule);
        ``initial``: the events at the initial time (up to ``upto``)."""
        ev, tol = self.events, self.loop.tol
        i = self.next_ev
        if initial:
            j = i
            while j < len(ev) and ev[j].t <= upto:
                j += 1
        else:
            j = i + 1
            while j < len(ev) and ev[j].t - ev[j - 1].t <= tol:
                j += 1
        self.next_ev = j
        return sorted(ev[i:j], key=lambda e: (e.t, e.j, e.seq))

    def _apply(self, ev: _Event, rates: Array, T: float) -> None:
        L = self.loop
        rec = L._update(L.models[ev.j], ev.smp, 0, rates, T)
        if rec is not None:
            self.last_nis[ev.name] = float(rec.nis)
            if rec.accepted:
                self.counts[ev.name]["used"] += 1
        del L.kf.records[:]

    def _after_epoch(self, evs: list[_Event]) -> None:
        L = self.loop
        self._drain_rows()
        base = L.kf.epoch - len(L.epoch_nom) + 1
        for i, (tk, nom) in enumerate(zip(L.epoch_t, L.epoch_nom, strict=True)):
            self.enom.append((base + i, tk, nom))
        L.epoch_t.clear()
        L.epoch_nom.clear()
        self._new_interval()
        self._pv = None  # the feedback moved the nominal: the preview starts again here
        self._checkpoint(evs[-1].t if evs else L.t_cur)
        self._scan()

    def _call(self, T: float, epoch_at_T: bool) -> bool:
        """One compiled propagation from the propagated time to ``T``; accumulates the
        interval's Φ, Q_d and emits the output rows."""
        L, b = self.loop, self.buf
        nl, r, s, fq = L.nominal, L.rows, L.segs, L.fq
        s.count[0] = 0
        s.reserve(int(max(T - L.t_cur, 0.0) / self.mi) + 3)
        t_new, deferred = K.propagate_interval(
            T, epoch_at_T, L.tol, self.mi, L.method, int(self.fcfg.series_order), *b.views(),
            L.t_cur, self.s0 if self.partial_done else _NAN,
            self.t_int if self.partial_done else _NAN, L.nom, L.prev, self.P_ep,
            L.F0, L.Q0, fq.off, fq.flags, fq.tau, fq.q2, fq.a, fq.e2, fq.omega_ie,
            nl.dec_idx, nl.dec_rate, nl.rot_off, nl.rot_rate, nl.est_tab, nl.nav_off,
            L.kf.epoch, *L.work, r.t, r.k, r.c, r.nav, r.omega, r.var, r.pos, r.vel, r.att,
            r.est, r.count, s.F, s.Q, s.T, s.t0, s.first, s.acc_F, s.acc_Q, s.count,
            self.Phi_acc, self.Qd_acc, *L.tables, r.Phi, r.Qd)
        L.t_cur = float(t_new)
        if not epoch_at_T:
            self.partial_done = True
        self._drain_rows()
        return bool(deferred)

    # --- output ------------------------------------------------------------------------------
    def _drain_rows(self) -> None:
        """Move the kernel's output rows to the outputs (raw: converted when drained)."""
        L = self.loop
        r = L.rows
        c = int(r.count[0])
        if c == 0:
            return
        r.count[0] = 0
        pv = self._pv_rows
        for q in range(c):
            t = float(r.t[q])
            while pv and pv[0][0] < t:  # (navigation rows superseded before completion)
                pv.popleft()
            if pv and pv[0][0] == t:  # the navigation row emitted early: now complete
                part, rev = _PART_COV, pv.popleft()[1]
            else:
                part, rev = _PART_FULL, int(t <= self._revise_until)
            if t <= self._emit_after:
                continue
            self._emit(self._solutions, (t, r.nav[q].copy(), r.var[q].copy(), r.pos[q].copy(),
                                         r.vel[q].copy(), r.att[q].copy(), r.est[q].copy(),
                                         r.omega[q].copy(), rev, part))
        self._last_emitted = max(self._last_emitted, float(r.t[c - 1]))

    def _emit(self, where: deque, row: Any) -> None:
        if len(where) >= self.max_solutions:
            where.popleft()
            self.dropped_solutions += 1
        where.append(row)

    def solutions(self, urgent: bool = False) -> list[dict]:
        """Drain the filter's navigation outputs (at ``filter.output_rate``), oldest first:
        dicts with ``t``, ``lat``, ``lon`` [rad], ``height`` [m], ``v_EB_N`` [m/s],
        ``roll``, ``pitch``, ``yaw`` [rad], ``sigma_p_EB_N`` [m], ``sigma_v_EB_N`` [m/s],
        ``sigma_rpy`` [rad] and ``revision`` (0: first output; 1: recomputed after a
        delayed sample, replacing the earlier output at the same ``t``). Converted here
        (:func:`~navlab.processing.result.solution_from_arrays`, as ``navlab process``), in
        one pass over the rows drained, so :meth:`push` stays cheap.

        ``early`` filters add ``part``: "nav" (the navigation state of a row, emitted on the
        push of its IMU sample; the σ's NaN), "cov" (the same row completed with its σ's,
        when its sub-chunk is propagated: :meth:`work` or the next epoch), "full" (a row
        complete when first emitted: an epoch's row, or rows re-propagated after a delayed
        sample). ``urgent``: leave the "cov" rows for a later call, and give a complete row
        that was not emitted before (an epoch's) as its "nav" part now and its "cov" part
        later (unless a revision is among the rows, or more than 512 rows wait: then all
        come, in order, whole), so a caller writing the navigation rows at once does not
        convert covariances first."""
        sols = self._solutions
        if not sols:
            return []
        from navlab.processing.result import nav_solution_row, solution_from_arrays

        early = self.early
        if urgent and early and len(sols) <= _URGENT_KEEP and not any(r[8] for r in sols):
            rows, keep = [], deque()  # the completions ("cov") stay for a later call
            for r in sols:
                part = r[9]
                if part == _PART_NAV:
                    rows.append(r)
                elif part == _PART_COV:
                    keep.append(r)
                else:  # complete at once (an epoch's row): the navigation now, the rest later
                    rows.append((r[0], r[1], None, None, None, None, None, None, r[8],
                                 _PART_NAV))
                    keep.append((*r[:9], _PART_COV))
            self._solutions = keep
        else:
            rows = list(sols)
            sols.clear()
        if not rows:
            return []
        out: list[dict | None] = [None] * len(rows)
        full = []
        for q, r in enumerate(rows):
            if r[9] != _PART_NAV:
                full.append(q)
                continue
            # the navigation part only (the same conversion, scalar), σ NaN (early filters)
            lat, lon, h, vn, ve, vd, roll, pitch, yaw = nav_solution_row(r[1])
            out[q] = {"t": r[0], "lat": lat, "lon": lon, "height": h,
                      "v_EB_N": np.array((vn, ve, vd)), "roll": roll, "pitch": pitch,
                      "yaw": yaw, "sigma_p_EB_N": _NAN3.copy(), "sigma_v_EB_N": _NAN3.copy(),
                      "sigma_rpy": _NAN3.copy(), "revision": r[8], "part": "nav"}
        if full:
            L = self.loop
            col = [np.array([rows[q][i] for q in full]) for i in range(8)]
            sol = solution_from_arrays(col[0], NominalLayout.nav_arrays(col[1]),
                                       {"var": col[2], "pos": col[3], "vel": col[4],
                                        "att": col[5]}, L.layout,
                                       L.nominal.split_estimates(col[6]), col[7])
            for i, q in enumerate(full):
                o = out[q] = _row(sol, i, rows[q][8])
                if early:
                    o["part"] = _PART_NAMES[rows[q][9]]
        return out  # type: ignore[return-value]

    def smoothed(self) -> list[dict]:
        """Drain the fixed-lag smoother's outputs (``lag``): the same keys as
        :meth:`solutions` at epoch times, plus ``lag`` [s] (newest epoch time − ``t``) and
        ``epoch`` (its index)."""
        if not self._lagged:
            return []
        rows = list(self._lagged)
        self._lagged.clear()
        out = []
        for t, nom, P, lag, k, rev in rows:
            row = self._solution_of(t, nom, P)
            row.update(lag=lag, epoch=k, revision=rev)
            out.append(row)
        return out

    def flush(self) -> None:
        """End of input: process the pending epochs and propagate to the last IMU sample
        (as ``navlab process`` does at the end of the record)."""
        if self.loop is None:
            return
        self._flushing = True
        try:
            self._advance()
        finally:
            self._flushing = False
        L, b = self.loop, self.buf
        if b.count and float(b.t[b.count - 1]) > L.t_cur + L.tol:
            self._call(float(b.t[b.count - 1]), False)

    def status(self) -> dict:
        """Per stream: ``received``, ``used`` (IMU: buffered; aiding: accepted by the filter),
        ``rate`` [Hz] (mean since its first sample), ``last_t``, ``age`` [s] (IMU time since
        its last sample), ``stale`` (no sample for more than 3 of its mean intervals and 1 s),
        ``last_nis``, ``rejected`` (reason → count); and ``t`` (propagated time), ``latency``
        (per push [s]: ``p50``, ``p99``, ``max`` of the last 2000), ``revisions`` (delayed
        samples applied by re-propagation), ``dropped_solutions``, ``pending`` (samples
        waiting for the IMU)."""
        imu_last = self._imu_last()
        out: dict[str, Any] = {"streams": {}}
        for nm, c in self.counts.items():
            d: dict[str, Any] = dict(c)
            t1, t0 = self.last_t.get(nm), self.first_t.get(nm)
            n = c["received"]
            d["rate"] = (n - 1) / (t1 - t0) if t1 is not None and n > 1 and t1 > t0 else _NAN
            d["last_t"] = _NAN if t1 is None else t1
            age = _NAN if t1 is None or imu_last is None else max(imu_last - t1, 0.0)
            d["age"] = age
            interval = 1.0 / d["rate"] if d["rate"] > 0 else 1.0
            d["stale"] = bool(t1 is None or age > max(3.0 * interval, 1.0))
            d["last_nis"] = self.last_nis.get(nm, _NAN)
            d["rejected"] = dict(self.rejected.get(nm, {}))
            out["streams"][nm] = d
        for nm, rej in self.rejected.items():
            if nm not in out["streams"]:
                out["streams"][nm] = {"received": 0, "used": 0, "rejected": dict(rej)}
        lat = np.array(self.latency) if self.latency else np.full(1, _NAN)
        out["latency"] = {"p50": float(np.percentile(lat, 50)),
                          "p99": float(np.percentile(lat, 99)), "max": float(lat.max())}
        out["t"] = _NAN if self.loop is None else self.loop.t_cur
        out["revisions"] = self.revisions
        out["dropped_solutions"] = self.dropped_solutions
        out["pending"] = len(self.events) - self.next_ev
        out["initialised"] = self.loop is not None
        return out

    # --- history -----------------------------------------------------------------------------
    def _checkpoint(self, last_event_t: float | None = None, started: bool = True) -> None:
        L = self.loop
        kf = L.kf
        ck = {"t_cur": L.t_cur, "nom": L.nom.copy(), "prev": L.prev.copy(),
              "kf": {k: _copy(getattr(kf, k)) for k in _KF_STATE},
              "monitor": copy.deepcopy(L.monitor._runs) if L.monitor._runs else None,
              "readmissions": len(L.monitor.readmissions),
              "skipped": {k: dict(v) for k, v in L.skipped.items()},
              "Phi_acc": self.Phi_acc.copy(), "Qd_acc": self.Qd_acc.copy(),
              "P_ep": self.P_ep.copy(),
              "partial_done": self.partial_done, "t_int": self.t_int, "s0": self.s0,
              "ring": self.ring.count, "started": started,
              "after": L.t_cur if started else -math.inf,
              "ev_t": last_event_t if last_event_t is not None else
              (self.checkpoints[-1]["ev_t"] if self.checkpoints else -math.inf)}
        self.checkpoints.append(ck)

    def _restore(self, ck: dict) -> None:
        L = self.loop
        kf = L.kf
        L.t_cur = ck["t_cur"]
        L.nom[:] = ck["nom"]
        L.prev[:] = ck["prev"]
        for k, v in ck["kf"].items():
            setattr(kf, k, _copy(v))
        L.monitor._runs = copy.deepcopy(ck["monitor"]) if ck["monitor"] else {}
        del L.monitor.readmissions[ck["readmissions"]:]
        L.skipped = {k: dict(v) for k, v in ck["skipped"].items()}
        self.Phi_acc, self.Qd_acc = ck["Phi_acc"].copy(), ck["Qd_acc"].copy()
        self.P_ep = ck["P_ep"].copy()
        self.partial_done, self.t_int, self.s0 = ck["partial_done"], ck["t_int"], ck["s0"]
        self._started = ck["started"]
        self._gi = self._gval = self._boundary = -1
        self.ring.truncate(ck["ring"])
        while self.enom and self.enom[-1][0] > kf.epoch:
            self.enom.pop()
        while self.checkpoints and self.checkpoints[-1] is not ck:
            self.checkpoints.pop()
        self.checkpoints.pop()
        if ck["started"]:  # (the first epoch's is taken again when it is re-run)
            self.checkpoints.append(ck)
        self.next_ev = bisect.bisect_right(self._keys, (ck["ev_t"], math.inf, math.inf))
        L.rows.count[0] = 0
        self._unpreview(ck["t_cur"])

    def _trim(self) -> None:
        """Forget checkpoints, events and epoch nominals older than the history."""
        L = self.loop
        horizon = L.t_cur - self.history
        cks = self.checkpoints
        while len(cks) > 1 and cks[1]["t_cur"] <= horizon:
            cks.popleft()
        t_old = cks[0]["t_cur"] if cks else L.t_cur
        k = bisect.bisect_left(self._keys, (t_old - self.history, -1, -1))
        k = min(k, self.next_ev)
        if k > 64:
            del self.events[:k]
            del self._keys[:k]
            self.next_ev -= k
        keep = self.ring.items[0][0] if self.ring.items else L.kf.epoch
        while self.enom and self.enom[0][0] < keep - 1:
            self.enom.popleft()

    # --- checkpoint files --------------------------------------------------------------------
    def save_checkpoint(self, path: str | Path) -> Path:
        """Write the state needed to continue to ``path`` (``.npz``): the oldest checkpoint of
        the history, the IMU buffer and the aiding samples since, the counters. A filter built
        with the same configuration and streams continues from it (:meth:`load_checkpoint`)
        as if uninterrupted: it re-propagates from that checkpoint, so delayed samples within
        the history are still applied at their time after a restart."""
        from navlab.outputs import atomic_path

        if self.loop is None or not self.checkpoints:
            raise RuntimeError("save_checkpoint: the filter has not started (no initial state)")
        L, b, ck = self.loop, self.buf, self.checkpoints[0]
        arrays: dict[str, Any] = {}
        meta: dict[str, Any] = {"version": 1, "t0": L.t0, "absolute": b.absolute,
                                "emitted": self._last_emitted, "revisions": self.revisions,
                                "counts": self.counts, "rejected": self.rejected,
                                "last_nis": self.last_nis, "last_t": self.last_t,
                                "first_t": self.first_t, "imu_dt": self._imu_dt,
                                "layout": list(L.layout.labels)}
        nav = L.init.nav
        for k in ("R_EL", "v_EB_L", "R_LB"):
            arrays[f"init_{k}"] = np.asarray(getattr(nav, k), dtype=float)
        meta["init_z_EB"] = float(nav.z_EB)
        for k in ("sigma_pos_N", "sigma_vel_N", "sigma_att_N"):
            arrays[f"init_{k}"] = np.asarray(getattr(L.init, k), dtype=float)
        c = b.count
        for k in ("t", "dt", "dth", "dv", "out"):
            arrays[f"imu_{k}"] = getattr(b, k)[:c]
        ckm: dict[str, Any] = {}
        for k, v in ck.items():
            if k in ("kf", "monitor", "skipped"):
                continue
            if isinstance(v, np.ndarray):
                arrays[f"ck_{k}"] = v
            else:
                ckm[k] = v
        kfm: dict[str, Any] = {}
        for k, v in ck["kf"].items():
            if isinstance(v, np.ndarray):
                arrays[f"kf_{k}"] = v
            else:
                kfm[k] = v
        runs = ck["monitor"] or {}
        meta["monitor"] = {nm: {"t": list(r.t), "nu": [np.asarray(x).tolist() for x in r.nu],
                                "R": [np.asarray(x).tolist() for x in r.R]}
                           for nm, r in runs.items()}
        meta.update(ck=ckm, kf=kfm, skipped=ck["skipped"])
        evs = []
        for ev in self.events:
            if ev.t <= ck["ev_t"]:
                continue
            for k in ev.raw:
                arrays[f"ev{len(evs)}_{k}"] = np.asarray(ev.raw[k])
            evs.append({"name": ev.name, "t": ev.t, "keys": sorted(ev.raw)})
        meta["events"] = evs
        arrays["meta"] = np.array(json.dumps(meta, default=_json_default))
        path = Path(path)
        with atomic_path(path) as tmp, open(tmp, "wb") as fh:
            np.savez(fh, **arrays)
        return path

    def load_checkpoint(self, path: str | Path) -> None:
        """Continue from a file of :meth:`save_checkpoint` (this filter: new, built with the
        same configuration and streams). Outputs up to the saved filter's last one are not
        emitted again."""
        from navlab.errors import InputError
        from navlab.estimation.gating import _Run
        from navlab.ins.strapdown import NavState

        if self.loop is not None:
            raise RuntimeError("load_checkpoint: this filter has already started")
        with np.load(Path(path), allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
        meta = json.loads(str(arrays.pop("meta")))
        if meta.get("version") != 1:
            raise InputError(f"{path}: not a navlab realtime checkpoint (version "
                             f"{meta.get('version')!r})")
        nav = NavState(float(meta["t0"]), arrays["init_R_EL"], float(meta["init_z_EB"]),
                       arrays["init_v_EB_L"], arrays["init_R_LB"])
        init = FilterInit(nav, arrays["init_sigma_pos_N"], arrays["init_sigma_vel_N"],
                          arrays["init_sigma_att_N"])
        self._imu_dt = meta["imu_dt"]
        self._start(init)
        L, b = self.loop, self.buf
        if list(L.layout.labels) != meta["layout"]:
            raise InputError(f"{path}: the checkpoint's state layout differs from this "
                             "filter's (another configuration?)")
        t = arrays["imu_t"]
        while b.cap < t.size + 1:
            b.grow()
        L.resize(b.cap)
        c = t.size
        b.t[:c], b.dt[:c], b.dth[:c], b.dv[:c] = t, arrays["imu_dt"], arrays["imu_dth"], \
            arrays["imu_dv"]
        b.start[:c] = t - arrays["imu_dt"]
        b.out[:c] = arrays["imu_out"]
        b.count, b.absolute = c, int(meta["absolute"])
        for i, e in enumerate(meta["events"]):
            raw = {k: arrays[f"ev{i}_{k}"] for k in e["keys"]}
            ev = self._event(e["name"], float(e["t"]), raw)
            if ev is not None:
                self._add_event(ev)
        ck = dict(meta["ck"])
        for k in list(arrays):
            if k.startswith("ck_"):
                ck[k[3:]] = arrays[k]
        kf = dict(meta["kf"])
        for k in list(arrays):
            if k.startswith("kf_"):
                kf[k[3:]] = arrays[k]
        ck["kf"] = kf
        runs = {}
        for nm, r in meta["monitor"].items():
            run = _Run(list(r["t"]), [np.array(x) for x in r["nu"]],
                       [np.array(x) for x in r["R"]])
            runs[nm] = run
        ck["monitor"] = runs or None
        ck["readmissions"] = 0
        ck["skipped"] = meta["skipped"]
        self.checkpoints = deque([ck])
        self._restore(ck)
        for k in ("counts", "rejected", "last_nis", "last_t", "first_t"):
            setattr(self, k, meta[k])
        self.revisions = int(meta["revisions"])
        self._emit_after = self._last_emitted = float(meta["emitted"])
        try:  # re-propagation to where the saved filter was: its outputs are not repeated
            self._advance()
        finally:
            self._emit_after = -math.inf

    # --- fixed lag ---------------------------------------------------------------------------
    def _fixed_lag(self) -> None:
        """After epoch k is stored: the RTS estimate at the last epoch j with t_j ≤ t_k − lag
        from epochs j…k (exactly the smoother of all data up to epoch k at epoch j)."""
        from navlab.estimation.smoother import rts_smooth
        from navlab.estimation.storage import EpochStorage

        items = self.ring.items
        t_k = items[-1][1]
        js = [i for i, it in enumerate(items) if it[1] <= t_k - self.lag + 1e-9]
        if not js:
            return
        a = js[-1]
        L = self.loop
        st = EpochStorage(L.layout.n, chunk=len(items) - a, memory_limit=None)
        for it in list(items)[a:]:
            st.append(it[1], it[2], it[3], it[4], it[5], it[6], it[7], it[8])
        res = rts_smooth(st, L.layout, keep_cov=True)
        k_j = items[a][0]
        noms = {k: nom for k, _, nom in self.enom}
        if k_j not in noms:
            return
        nom = L.nominal.oplus(noms[k_j], res.dx[0])
        t_j = items[a][1]
        if t_j > self._emit_after:
            self._emit(self._lagged, (t_j, nom, res.P[0], t_k - t_j, k_j,
                                      int(t_j <= self._revise_until)))

    def _solution_of(self, t: float, nom: Array, P: Array) -> dict:
        from navlab.processing.result import solution_from_arrays

        L = self.loop
        est = L.nominal.split_estimates(_estimates(L.nominal, nom)[None])
        sol = solution_from_arrays(np.array([t]), NominalLayout.nav_arrays(nom[None]),
                                   P[None], L.layout, est, np.zeros((1, 3)))
        return _row(sol, 0, 0)


def warm_up(config: EstimatorConfig, rate: float = 100.0) -> float:
    """Load the compiled kernels of the streaming path before data arrives, so the first
    samples do not wait for them: a throwaway filter with ``config``'s IMU model and filter
    settings (output at every sample), ``early`` and ``defer``, on 1.2 s of a synthetic
    static IMU at ``rate`` [Hz] and a position fix at 1 s — propagation, the
    navigation preview, closed sub-chunks with their covariance rows, the Kalman update and
    feedback, the conversions of both kinds of rows. (A kind's own measurement kernel loads at
    its first sample.) Returns the wall time it took [s]."""
    from navlab.nvector import lat_lon2n_E, n_EB_E2p_EB_E
    from navlab.processing.config import InitConfig, StreamConfig

    tic = time.perf_counter()
    lat, lon, h, dt = 1.0, 0.2, 10.0, 1.0 / rate
    cfg = config.model_copy(update={
        "dataset": None,
        "streams": {"fix": StreamConfig(model="gnss_position", options={"sigma": [1.0] * 3})},
        "init": InitConfig(mode="given", lat=lat, lon=lon, height=h, yaw=0.0),
        "filter": config.filter.model_copy(update={
            "output_rate": None, "smoother": False,
            "max_interval": min(float(config.filter.max_interval), 0.25)})})
    imu = cfg.imu.stream
    sf = StreamingFilter(cfg, {imu: {"kind": "imu"}, "fix": {"kind": "gnss_position"}},
                         imu_dt=dt, early=True, defer=True)
    w = 7.292115e-5
    dth = np.array([w * math.cos(lat), 0.0, -w * math.sin(lat)]) * dt
    dv = np.array([0.0, 0.0, -9.82 * dt])
    p = n_EB_E2p_EB_E(lat_lon2n_E(lat, lon), -h)
    n, every = round(1.2 * rate), round(rate)
    for k in range(1, n + 1):
        t = k * dt
        if k % every == 0:
            sf.push("fix", t, {"p_ES_E": p})
        sf.push(imu, t, {"dtheta": dth, "dv": dv, "dt": dt})
        sf.solutions()
        while sf.work():
            pass
        sf.solutions()
    sf.flush()
    sf.solutions()
    sf.status()
    return time.perf_counter() - tic


def _estimates(nl: NominalLayout, nom: Array) -> Array:
    out = np.empty(int(nl.est_tab[:, 0].sum()) if len(nl.est_tab) else 0)
    K.estimates(np.ascontiguousarray(nom), nl.est_tab, out)
    return out


def _row(sol: Any, q: int, revision: int) -> dict:
    return {"t": float(sol.t[q]), "lat": float(sol.lat[q]), "lon": float(sol.lon[q]),
            "height": float(sol.height[q]), "v_EB_N": sol.v_EB_N[q].copy(),
            "roll": float(sol.roll[q]), "pitch": float(sol.pitch[q]), "yaw": float(sol.yaw[q]),
            "sigma_p_EB_N": sol.sigma_p_EB_N[q].copy(),
            "sigma_v_EB_N": sol.sigma_v_EB_N[q].copy(), "sigma_rpy": sol.sigma_rpy[q].copy(),
            "revision": revision}


def _json_default(o: Any) -> Any:
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


def _param_dt(spec: Stream) -> float | None:
    p = spec.params or {}
    if p.get("dt") is not None:
        return float(p["dt"])
    if p.get("rate") is not None:
        return 1.0 / float(p["rate"])
    return None




def dataset_samples(dataset: Any, names: Any = None,
                    delays: Mapping[str, Any] | None = None) -> list[tuple[str, float, dict]]:
    """The samples of ``dataset``'s streams ``names`` (default: all) as ``(stream, t,
    values)`` in arrival order — time order, an aiding sample before an IMU sample of the
    same time; ``delays``: stream → delay [s] (a number or one per sample) added to the
    arrival time only (the stamp stays). For tests and in-memory replays."""
    streams = getattr(dataset, "streams", dataset)
    names = list(streams) if names is None else list(names)
    keys, items = [], []
    for name in names:
        s = streams[name]
        t = np.asarray(s.t, dtype=float)
        d = np.broadcast_to(np.asarray((delays or {}).get(name, 0.0), dtype=float), t.shape)
        per = {k: np.asarray(v) for k, v in s.fields.items()}
        for k in _META:
            if getattr(s, k) is not None:
                per[k] = np.asarray(getattr(s, k))
        imu = s.kind == "imu"
        for i in range(t.size):
            keys.append((float(t[i] + d[i]), 1 if imu else 0, len(keys)))
            items.append((name, float(t[i]), {k: v[i] for k, v in per.items()}))
    order = sorted(range(len(keys)), key=keys.__getitem__)
    return [items[i] for i in order]
