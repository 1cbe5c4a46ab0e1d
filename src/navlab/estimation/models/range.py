"""Acoustic two-way-travel-time range from the transducer S to a transponder O.

Measurement (the inverse of the range simulator with one sound speed c):
``r = c/2 · (TWTT − T) = (d₁ + d₂)/2``, ``d₁ = |P − O|`` out at the transmit time, ``d₂ = cτ``
back to the receive point ``Q = P + V (t₁ + τ)``, ``t₁ = d₁/c + T`` (turnaround T), with
``P = p_ES_E``, ``V = v_ES_E`` at the transmit time (constant-velocity receive position, as the
simulator). ``motion=False`` drops V: ``r = |P − O|``.

Jacobian by implicit differentiation of ``|Q − O| = cτ`` (``u₁ = (P − O)/d₁``,
``u₂ = (Q − O)/d₂``, ``κ = 1/(1 − u₂·V/c)``):
``∂r/∂P = ½[u₁ + κ(u₂ + (u₂·V/c) u₁)]``, ``∂r/∂V = ½ κ (t₁ + τ) u₂``, ``∂r/∂O = −∂r/∂P``,
chained with the sensor point's position and velocity Jacobians.

Transponder positions are known (per sample from the stream's ``p_EO_E``, or ``transponders``
{id: p_EO_E}) or estimated (``estimate_transponders``): one **shared** world-state block
``"transponder.<id>.p_EO_E"`` per transponder (x, y, z in E [m], random constant,
``δp_O = true − estimated``), seen by every range stream of that transponder.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any, ClassVar

import numba
import numpy as np
from numpy.typing import ArrayLike, NDArray

from navlab.earth import WGS84, Ellipsoid
from navlab.estimation.blocks import StateBlock

from . import _geo
from ._geometry import GYRO_BLOCKS, check_kind, column_offsets, gyro_columns, make_block
from .base import Model, Nominal, Samples

Array = NDArray[np.float64]

__all__ = ["Range", "range_kernel", "transponder_block", "twtt_range"]


def transponder_block(transponder_id: int) -> str:
    """The shared block (and nominal) name of a transponder's position."""
    return f"transponder.{int(transponder_id)}.p_EO_E"


@numba.njit(cache=True)
def twtt_range(P, V, O, c, turnaround, gP, gV):
    """Range ``(d₁ + d₂)/2`` [m] and its gradients w.r.t. ``P`` and ``V`` (written to ``gP``,
    ``gV`` (3,)); the return time solves ``|q + Vτ| = cτ``, ``q = P + V t₁ − O`` (the
    simulator's cancellation-free root)."""
    d1 = math.sqrt((P[0] - O[0]) ** 2 + (P[1] - O[1]) ** 2 + (P[2] - O[2]) ** 2)
    if d1 == 0.0:
        raise ValueError("range: transducer and transponder coincide")
    t1 = d1 / c + turnaround
    q = np.empty(3)
    for i in range(3):
        q[i] = P[i] + V[i] * t1 - O[i]
    qv = q[0] * V[0] + q[1] * V[1] + q[2] * V[2]
    qq = q[0] * q[0] + q[1] * q[1] + q[2] * q[2]
    a = c * c - (V[0] * V[0] + V[1] * V[1] + V[2] * V[2])
    if a <= 0.0:
        raise ValueError("range: the transducer moves faster than sound")
    if qq == 0.0:
        raise ValueError("range: the receive point coincides with the transponder")
    root = math.sqrt(qv * qv + a * qq)
    tau = (qv + root) / a if qv >= 0.0 else qq / (root - qv)
    Q = np.empty(3)
    for i in range(3):
        Q[i] = P[i] + V[i] * (t1 + tau)
    d2 = math.sqrt((Q[0] - O[0]) ** 2 + (Q[1] - O[1]) ** 2 + (Q[2] - O[2]) ** 2)
    u2v = 0.0
    for i in range(3):
        u2v += (Q[i] - O[i]) / d2 * V[i]
    al = u2v / c
    k = 1.0 / (1.0 - al)
    for i in range(3):
        u1 = (P[i] - O[i]) / d1
        u2 = (Q[i] - O[i]) / d2
        gP[i] = 0.5 * (u1 + k * (u2 + al * u1))
        gV[i] = 0.5 * k * (t1 + tau) * u2
    return 0.5 * c * (t1 + tau - turnaround)


@numba.njit(cache=True)
def range_kernel(nom, rates, c, ic, z, aux, h, H):
    """``h`` = the two-way-travel-time range (1,) and ``H = [∂/∂pos, ∂/∂att, (∂/∂vel), gyro
    blocks…, transponders…]``. ``c``: ``R_BS`` (9), ``p_BS_B`` (3), ellipsoid ``a``, ``f``,
    sound speed [m/s], turnaround [s], motion flag, the column offsets of gyro_bias,
    gyro_scale, gyro_misalignment, vel and of the first transponder (−1: absent); ``aux``:
    ``[slot, p_EO_E (3)]`` — ``slot ≥ 0``: the estimated transponder ``ic[slot]`` (its
    columns at ``3·slot`` after the first), else the known position in ``aux``."""
    l = c[9:12]
    P = np.empty(3)
    Hp = np.empty((3, 3))
    Ha = np.empty((3, 3))
    _geo.sensor_position(nom, l, c[12], c[13], P, Hp, Ha)
    V = np.zeros(3)
    Hv = np.zeros((3, 3))
    Hav = np.zeros((3, 3))
    Dw = np.zeros((3, 3))
    motion = c[16] > 0
    if motion:
        _geo.sensor_velocity(nom, rates[0:3], l, V, Hv, Hav, Dw)
    slot = int(aux[0])
    O = np.empty(3)
    for i in range(3):
        O[i] = nom[ic[slot] + i] if slot >= 0 else aux[1 + i]
    gP = np.empty(3)
    gV = np.empty(3)
    h[0] = twtt_range(P, V, O, c[14], c[15], gP, gV)
    for j in range(3):
        H[0, j] = gP[0] * Hp[0, j] + gP[1] * Hp[1, j] + gP[2] * Hp[2, j]
        H[0, 3 + j] = (gP[0] * Ha[0, j] + gP[1] * Ha[1, j] + gP[2] * Ha[2, j]
                       + gV[0] * Hav[0, j] + gV[1] * Hav[1, j] + gV[2] * Hav[2, j])
    if motion:
        kv = int(c[20])
        D = np.empty((1, 3))
        for j in range(3):
            H[0, kv + j] = gV[0] * Hv[0, j] + gV[1] * Hv[1, j] + gV[2] * Hv[2, j]
            D[0, j] = gV[0] * Dw[0, j] + gV[1] * Dw[1, j] + gV[2] * Dw[2, j]
        _geo.add_gyro_columns(nom, rates[0:3], D, c[17:20], H)
    if slot >= 0:
        ko = int(c[21]) + 3 * slot
        for j in range(3):
            H[0, ko + j] = -gP[j]


class Range(Model):
    """Range to a transponder (kind ``range``, fields ``range``, ``transponder_id``, optional
    ``p_EO_E``; σ (N,1)).

    ``sound_speed`` [m/s] and ``turnaround`` [s]: default the stream's ``params``
    (``c_assumed``, ``turnaround``), else 1500 m/s and 0 s. ``motion``: model the transducer's
    motion during the travel time (lever-arm velocity from the compensated gyro rate;
    ``gyro_blocks`` the IMU blocks it couples to). ``transponders``: {id: p_EO_E (3,)}
    known/initial positions (else the stream's ``p_EO_E``: per sample when known, its first
    finite row as the initial estimate); ``estimate_transponders``: estimate each position as
    the shared block ``"transponder.<id>.p_EO_E"`` with σ ``transponder_sigma`` [m] (every
    range stream of that transponder must declare it the same way and sees one state).
    """

    kinds: tuple[str, ...] = ("range",)
    option_dims: ClassVar[dict[str, str]] = {
        "transponders": "length", "transponder_sigma": "length", "sound_speed": "velocity",
        "turnaround": "time", "sigma": "length"}
    field = "range"
    kernel = range_kernel

    def __init__(self, stream: Any, *, transponders: Mapping[int, ArrayLike] | None = None,
                 estimate_transponders: bool = False, transponder_sigma: ArrayLike = 10.0,
                 sound_speed: float | None = None, turnaround: float | None = None,
                 motion: bool = True, gyro_blocks: Sequence[str] = (),
                 sigma: float | None = None, min_quality: int = 1,
                 ellipsoid: Ellipsoid = WGS84) -> None:
        who = type(self).__name__
        self.ellipsoid = ellipsoid
        self.motion = bool(motion)
        params = getattr(stream, "params", None) or {}
        self.sound_speed = float(params.get("c_assumed", 1500.0) if sound_speed is None
                                 else sound_speed)
        self.turnaround = float(params.get("turnaround", 0.0) if turnaround is None
                                else turnaround)
        self.estimate = bool(estimate_transponders)
        check_kind(stream, self.kinds, who)  # before reading its fields
        fields = stream.fields
        if "transponder_id" not in fields:
            raise ValueError(f"{who}: stream {getattr(stream, 'name', stream)!r} has no field "
                             "'transponder_id'")
        self._ids = np.asarray(fields["transponder_id"]).astype(np.int64)
        self.ids = tuple(int(k) for k in np.unique(self._ids))
        super().__init__(stream, sigma=sigma, min_quality=min_quality,
                         gyro_blocks=gyro_blocks if self.motion else ())
        if not (np.isfinite(self.sound_speed) and self.sound_speed > 0):
            raise ValueError(f"{who}: sound_speed must be > 0, got {self.sound_speed}")
        if not (np.isfinite(self.turnaround) and self.turnaround >= 0):
            raise ValueError(f"{who}: turnaround must be ≥ 0, got {self.turnaround}")
        self.positions: dict[int, Array] = {}
        for k, p in (transponders or {}).items():
            p = np.asarray(p, dtype=float)
            if p.shape != (3,) or not np.all(np.isfinite(p)):
                raise ValueError(f"{who}: transponders[{k}] must be 3 finite values [m]")
            self.positions[int(k)] = p.copy()
        has_field = "p_EO_E" in fields
        self._per_sample = not self.positions and not self.estimate and has_field
        for k in self.ids:
            if k in self.positions:
                continue
            if not has_field:
                raise ValueError(f"{who}: stream {self.name!r}: no position for transponder {k}"
                                 " (no field 'p_EO_E' and not in transponders)")
            rows = np.flatnonzero(self._ids == k)
            p = np.asarray(fields["p_EO_E"], dtype=float)[rows]
            ok = np.all(np.isfinite(p), axis=1)
            if not ok.any():
                raise ValueError(f"{who}: stream {self.name!r}: p_EO_E of transponder {k} is "
                                 f"never finite (first row {int(rows[0])})")
            self.positions[k] = p[np.argmax(ok)].copy()
        self._blocks: list[StateBlock] = []
        if self.estimate:
            for k in self.ids:
                self._blocks.append(make_block(
                    transponder_block(k), ("x", "y", "z"), transponder_sigma,
                    nominal0=self.positions[k], shared=True))

    def block_name(self, transponder_id: int) -> str:
        """The block of a transponder's position (:func:`transponder_block`)."""
        return transponder_block(transponder_id)

    def columns(self) -> list[tuple[str, int]]:
        cols = [("pos", 3), ("att", 3)]
        if self.motion:
            cols += [("vel", 3), *gyro_columns(self.gyro_blocks)]
        if self.estimate:
            cols += [(transponder_block(k), 3) for k in self.ids]
        return cols

    def nominals(self) -> list[Nominal]:
        if not self.estimate:
            return []
        return [Nominal(transponder_block(k), self.positions[k]) for k in self.ids]

    def blocks(self) -> list[StateBlock]:
        return list(self._blocks)

    def constants(self) -> Array:
        first = [transponder_block(self.ids[0])] if self.estimate and self.ids else [""]
        return np.concatenate([
            super().constants(),
            [self.ellipsoid.a, self.ellipsoid.f, self.sound_speed, self.turnaround,
             1.0 if self.motion else 0.0],
            column_offsets(self.columns(), (*GYRO_BLOCKS, "vel", *first))])

    def samples(self, stream: Any) -> Samples:
        """As :meth:`Model.samples`, with ``aux = [slot, p_EO_E]`` per sample: the estimated
        transponder's slot, or −1 and its known position (the sample's own ``p_EO_E`` when
        finite and no ``transponders`` were given, else the transponder's)."""
        s = super().samples(stream)
        ids = np.asarray(stream.fields["transponder_id"]).astype(np.int64)
        n = ids.size
        aux = np.zeros((n, 4))
        unknown = ~np.isin(ids, list(self.ids if self.estimate else self.positions))
        if unknown.any():
            i = int(np.argmax(unknown))
            raise ValueError(f"Range {self.name!r}: sample {i}: unknown transponder {ids[i]}")
        if self.estimate:
            aux[:, 0] = np.searchsorted(np.array(self.ids, dtype=np.int64), ids)
        else:
            known = np.array(sorted(self.positions), dtype=np.int64)
            table = np.array([self.positions[int(k)] for k in known]).reshape(-1, 3)
            aux[:, 0] = -1.0
            aux[:, 1:] = table[np.searchsorted(known, ids)]
            if self._per_sample:
                p = np.asarray(stream.fields["p_EO_E"], dtype=float).reshape(n, 3)
                ok = np.isfinite(p).all(axis=1)
                aux[ok, 1:] = p[ok]
        return Samples(s.z, s.R, s.valid, np.ascontiguousarray(aux))
