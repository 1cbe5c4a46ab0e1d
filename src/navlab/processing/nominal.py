"""The one nominal state of the INS filter and its ⊕.

The filter estimates the *error* of a nominal state; everything nominal lives in one float
vector ``nom``: the navigation state (``R_EL``, ``z_EB``, ``v_EB_L``, ``R_LB``), the IMU
compensation (biases, scale factors, misalignment angles) and the nominal of every other
error-state block (a DVL scale factor, a compass bias, the ocean current, …). Each block of the
:class:`~navlab.estimation.blocks.ErrorState` says how an error applies to its nominal (its
``oplus``), and the INS blocks are fixed: ``pos``/``vel``/``att`` correct the navigation
exactly (:func:`navlab.ins.apply_correction`), the IMU blocks add to the compensation.
:meth:`NominalLayout.oplus` is the only ⊕ in the estimator: feedback, smoothing, iterated
updates and Jacobian tests all use it. Gauss–Markov blocks (``tau``) let their nominal decay
like the process mean (compiled, :func:`navlab.processing._kernels.decay`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from navlab.estimation.blocks import ErrorState
from navlab.ins import Compensation, NavState
from navlab.ins.strapdown import misalignment_angles, misalignment_from_angles

from . import _kernels as K

Array = NDArray[np.float64]

__all__ = ["INS_BLOCKS", "INS_UNITS", "NAV_BLOCKS", "NominalLayout"]

NAV_BLOCKS = ("pos", "vel", "att")
#: the INS blocks and where they act: navigation ops, or the IMU part of the nominal
_INS = {"pos": (K.OP_POS, -1), "vel": (K.OP_VEL, -1), "att": (K.OP_ATT, -1),
        "gyro_bias": (K.OP_ADD, K.IMU_BG), "accel_bias": (K.OP_ADD, K.IMU_BA),
        "gyro_scale": (K.OP_ADD, K.IMU_SG), "accel_scale": (K.OP_ADD, K.IMU_SA),
        "gyro_misalignment": (K.OP_ADD, K.IMU_MG), "accel_misalignment": (K.OP_ADD, K.IMU_MA)}
INS_BLOCKS = tuple(_INS)
#: SI units of the IMU blocks' components (a model block's unit is its model's, "SI")
INS_UNITS = {"gyro_bias": "rad/s", "accel_bias": "m/s^2", "gyro_scale": "1", "accel_scale": "1",
             "gyro_misalignment": "rad", "accel_misalignment": "rad"}


@dataclass
class NominalLayout:
    """Where the nominal of every block of ``layout`` lives in ``nom`` and how ⊕ acts.

    ``tab`` (nblocks, 4): ``[x offset, size, op, nominal offset]`` (the compiled ⊕'s table);
    ``offset[name]`` the nominal offset of a block; ``size`` the length of ``nom``;
    ``est_names`` the non-navigation blocks (the sensor-error estimates recorded per row) and
    ``est_tab`` their ``[size, op, offset]``; ``dec_idx``/``dec_rate`` and
    ``rot_off``/``rot_rate`` the Gauss–Markov mean decay of additive components and rotation
    blocks; ``nav_off`` the x offsets of ``pos``, ``vel``, ``att`` (−1 = absent)."""

    layout: ErrorState
    tab: NDArray[np.int64]
    offset: dict[str, int]
    size: int
    est_names: tuple[str, ...]
    est_tab: NDArray[np.int64]
    dec_idx: NDArray[np.int64]
    dec_rate: Array
    rot_off: NDArray[np.int64]
    rot_rate: Array
    nav_off: NDArray[np.int64]

    @classmethod
    def build(cls, layout: ErrorState, imu_decay: Mapping[str, float] | None = None,
              extra: Sequence[Any] = ()) -> NominalLayout:
        """The nominal layout of ``layout``. ``imu_decay``: Gauss–Markov τ [s] of the IMU bias
        blocks (``{"gyro_bias": τ}``; their mean decays like a model block's ``tau``).
        ``extra``: nominals the models read that are not estimated
        (:class:`~navlab.estimation.models.base.Nominal`: fixed values after the blocks')."""
        imu_decay = dict(imu_decay or {})
        rows, offset = [], {}
        nxt = K.BASE_SIZE
        dec_idx, dec_rate, rot_off, rot_rate = [], [], [], []
        for b in layout.blocks:
            xo = layout.slice(b.name).start
            if b.name in _INS:
                op, o = _INS[b.name]
                tau = imu_decay.get(b.name)
                if tau is not None:
                    dec_idx += list(range(o, o + b.n))
                    dec_rate += [1.0 / float(tau)] * b.n
            else:
                op = K.OP_ROT if b.oplus == "rotation" else K.OP_ADD
                o = nxt
                nxt += 9 if op == K.OP_ROT else b.n
                if b.tau is not None:
                    if op == K.OP_ROT:
                        rot_off.append(o)
                        rot_rate.append(1.0 / float(b.tau[0]))
                    else:
                        dec_idx += list(range(o, o + b.n))
                        dec_rate += list(1.0 / np.asarray(b.tau, dtype=float))
            offset[b.name] = o
            rows.append((xo, b.n, op, o))
        for q in extra:
            if q.name in offset:
                continue
            offset[q.name] = nxt
            nxt += 9 if q.oplus == "rotation" else int(np.size(q.value0))
        est = [b for b in layout.blocks if b.name not in NAV_BLOCKS]
        nav_off = np.array([layout.slice(nm).start if nm in layout else -1
                            for nm in NAV_BLOCKS], dtype=np.int64)
        return cls(layout, np.array(rows, dtype=np.int64).reshape(-1, 4), offset, nxt,
                   tuple(b.name for b in est),
                   np.array([(b.n, K.OP_ROT if b.oplus == "rotation" else K.OP_ADD,
                              offset[b.name]) for b in est], dtype=np.int64).reshape(-1, 3),
                   np.array(dec_idx, dtype=np.int64), np.array(dec_rate, dtype=float),
                   np.array(rot_off, dtype=np.int64), np.array(rot_rate, dtype=float), nav_off)

    # --- building and reading the vector ---------------------------------------------------
    def initial(self, nav: NavState, comp: Compensation) -> Array:
        """The nominal vector at the start: ``nav``, ``comp`` and every block's ``nominal0``."""
        nom = np.zeros(self.size)
        self.set_nav(nom, nav)
        nom[K.IMU_BG:K.IMU_BG + 3] = comp.bias_g
        nom[K.IMU_BA:K.IMU_BA + 3] = comp.bias_a
        nom[K.IMU_SG:K.IMU_SG + 3] = comp.scale_g
        nom[K.IMU_SA:K.IMU_SA + 3] = comp.scale_a
        nom[K.IMU_MG:K.IMU_MG + 6] = misalignment_angles(comp.mis_g)
        nom[K.IMU_MA:K.IMU_MA + 6] = misalignment_angles(comp.mis_a)
        for b in self.layout.blocks:
            if b.name not in _INS:
                o = self.offset[b.name]
                x0 = np.asarray(b.nominal0, dtype=float).ravel()
                nom[o:o + x0.size] = x0
        return nom

    @staticmethod
    def set_nav(nom: Array, nav: NavState) -> None:
        """Write the navigation part of ``nom`` from ``nav``."""
        nom[K.NAV_R_EL:K.NAV_R_EL + 9] = np.asarray(nav.R_EL).ravel()
        nom[K.NAV_Z] = nav.z_EB
        nom[K.NAV_V:K.NAV_V + 3] = nav.v_EB_L
        nom[K.NAV_R_LB:K.NAV_R_LB + 9] = np.asarray(nav.R_LB).ravel()

    @staticmethod
    def nav_arrays(nom: Array) -> dict[str, Array]:
        """``R_EL`` (..., 3, 3), ``z_EB`` (...), ``v_EB_L`` (..., 3), ``R_LB`` (..., 3, 3) of
        one nominal vector or rows (..., ≥ 22) (views)."""
        nom = np.asarray(nom)
        lead = nom.shape[:-1]
        return {"R_EL": nom[..., K.NAV_R_EL:K.NAV_R_EL + 9].reshape(*lead, 3, 3),
                "z_EB": nom[..., K.NAV_Z],
                "v_EB_L": nom[..., K.NAV_V:K.NAV_V + 3],
                "R_LB": nom[..., K.NAV_R_LB:K.NAV_R_LB + 9].reshape(*lead, 3, 3)}

    @staticmethod
    def nav_state(nom: Array, t: float = 0.0, prev: Array | None = None) -> NavState:
        """The navigation part of ``nom`` as a :class:`~navlab.ins.NavState` (``prev``: the
        coning memory ``[Δθ (3), Δv (3), Δt]``)."""
        a = NominalLayout.nav_arrays(nom)
        p = np.zeros(7) if prev is None else np.asarray(prev, dtype=float)
        return NavState._trusted(float(t), a["R_EL"].copy(), float(a["z_EB"]),
                                 a["v_EB_L"].copy(), a["R_LB"].copy(), p[0:3].copy(),
                                 p[3:6].copy(), float(p[6]))

    @staticmethod
    def compensation(nom: Array) -> Compensation:
        """The IMU part of ``nom`` as a :class:`~navlab.ins.Compensation`."""
        return Compensation._checked(
            nom[K.IMU_BG:K.IMU_BG + 3].copy(), nom[K.IMU_BA:K.IMU_BA + 3].copy(),
            nom[K.IMU_SG:K.IMU_SG + 3].copy(), nom[K.IMU_SA:K.IMU_SA + 3].copy(),
            misalignment_from_angles(nom[K.IMU_MG:K.IMU_MG + 6]),
            misalignment_from_angles(nom[K.IMU_MA:K.IMU_MA + 6]))

    def value(self, nom: Array, name: str) -> Array:
        """The nominal of block ``name`` (additive: (n,); rotation: (3, 3)) — a copy."""
        b = self.layout.block(name)
        o = self.offset[name]
        if b.name in NAV_BLOCKS:
            raise ValueError(f"block {name!r} is navigation: use nav_state()")
        if b.oplus == "rotation":
            return np.asarray(nom[o:o + 9]).reshape(3, 3).copy()
        return np.asarray(nom[o:o + b.n]).copy()

    def estimates(self, nom: Array) -> dict[str, Array]:
        """Sensor-error estimates of the non-navigation blocks (rotations as rotation
        vectors), by block."""
        out = np.empty(int(self.est_tab[:, 0].sum()) if len(self.est_tab) else 0)
        K.estimates(np.ascontiguousarray(nom), self.est_tab, out)
        return self.split_estimates(out[None])

    def split_estimates(self, rows: Array) -> dict[str, Array]:
        """``{block: (M, nb)}`` from concatenated estimate rows (M, Σ nb)."""
        edges = np.cumsum([0, *self.est_tab[:, 0]]) if len(self.est_tab) else [0]
        return {nm: rows[:, a:b].copy() for nm, a, b in
                zip(self.est_names, edges[:-1], edges[1:], strict=True)}

    # --- ⊕ -----------------------------------------------------------------------------
    def oplus(self, nom: Array, dx: Array | Mapping[str, Any]) -> Array:
        """``nom ⊕ δx`` (a new vector): ``dx`` the full error vector (n,) or blocks by name
        (missing blocks zero)."""
        out = np.array(nom, dtype=float)
        if isinstance(dx, Mapping):
            dx = self.layout.join(dx)
        K.oplus(out, np.ascontiguousarray(dx, dtype=float), self.tab)
        return out

    def oplus_rows(self, nom_rows: Array, dx_rows: Array) -> Array:
        """Row-wise ``nom ⊕ δx`` of (M, size) and (M, n) (new array)."""
        out = np.array(nom_rows, dtype=float)
        K.oplus_rows(out, np.ascontiguousarray(dx_rows, dtype=float), self.tab)
        return out

    def reset_matrix(self, dx: Array) -> Array:
        """Reset Jacobian ``G`` (n, n) of the feedback ``dx`` (:func:`navlab.ins.reset_jacobian`
        on the navigation blocks, identity elsewhere)."""
        G = np.empty((self.layout.n, self.layout.n))
        K.reset_matrix(np.ascontiguousarray(dx, dtype=float), *(int(o) for o in self.nav_off),
                       G)
        return G
