"""Acoustic two-way-travel-time range from the transducer S to a transponder O.

Measurement (the inverse of :func:`navlab.sensors.range.simulate_range` with one sound speed c):
``r = c/2 · (TWTT − T) = (d₁ + d₂)/2``, ``d₁ = |P − O|`` out at the transmit time, ``d₂ = cτ``
back to the receive point ``Q = P + V (t₁ + τ)``, ``t₁ = d₁/c + T`` (turnaround T), with
``P = p_ES_E``, ``V = v_ES_E`` at the transmit time (constant-velocity receive position, as the
simulator). ``motion=False`` drops V: ``r = |P − O|``.

Jacobian by implicit differentiation of ``|Q − O| = cτ`` (``u₁ = (P − O)/d₁``,
``u₂ = (Q − O)/d₂``, ``κ = 1/(1 − u₂·V/c)``):
``∂r/∂P = ½[u₁ + κ(u₂ + (u₂·V/c) u₁)]``, ``∂r/∂V = ½ κ (t₁ + τ) u₂``, ``∂r/∂O = −∂r/∂P``,
chained with the sensor point's position and velocity Jacobians.

Transponder positions are known (per sample from the stream's ``p_EO_E``, or ``transponders``
{id: p_EO_E}) or estimated (``estimate_transponders``): one block ``"<stream>.transponder<id>"``
(x, y, z in E [m], random constant, ``δp_O = true − estimated``, feedback ``p̂_O += δp_O``).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from navlab.earth import WGS84, Ellipsoid
from navlab.estimation.blocks import StateBlock, random_constant
from navlab.sensors.range import two_way_travel_time

from ._geometry import (
    check_gyro_blocks,
    position_jacobian,
    sensor_position,
    sensor_velocity,
    take_feedback,
    velocity_jacobian,
)
from .base import ModelBase, NavContext

Array = NDArray[np.float64]

__all__ = ["Range", "twtt_range"]


def twtt_range(P: Array, V: Array, O: Array, c: float, turnaround: float
               ) -> tuple[float, Array, Array]:
    """Range ``(d₁ + d₂)/2`` [m] and its gradients w.r.t. ``P`` and ``V`` (3,) (see module)."""
    P, V, O = (np.asarray(x, dtype=float) for x in (P, V, O))
    twtt = float(two_way_travel_time(P[None], V[None], O, c, turnaround)[0])
    d1 = float(np.linalg.norm(P - O))
    if d1 == 0.0:
        raise ValueError("range: transducer and transponder coincide")
    t1 = d1 / c + turnaround
    tau = twtt - t1
    Q = P + V * (t1 + tau)
    d2 = float(np.linalg.norm(Q - O))
    u1 = (P - O) / d1
    u2 = (Q - O) / d2
    a = float(u2 @ V) / c
    k = 1.0 / (1.0 - a)
    gP = 0.5 * (u1 + k * (u2 + a * u1))
    gV = 0.5 * k * (t1 + tau) * u2
    return 0.5 * c * (twtt - turnaround), gP, gV


class Range(ModelBase):
    """Range to a transponder (kind ``range``, fields ``range``, ``transponder_id``, optional
    ``p_EO_E``; σ (N,1)).

    ``sound_speed`` [m/s] and ``turnaround`` [s]: default the stream's ``params``
    (``c_assumed``, ``turnaround``), else 1500 m/s and 0 s. ``motion``: model the transducer's
    motion during the travel time (needs ``omega_IB_B`` for the lever arm; ``gyro_blocks`` the
    IMU blocks it depends on). ``transponders``: {id: p_EO_E (3,)} known/initial positions;
    ``estimate_transponders``: add a position block per id with σ ``transponder_sigma`` [m].
    """

    kinds: tuple[str, ...] = ("range",)
    field = "range"

    def __init__(self, stream: Any, *, transponders: Mapping[int, ArrayLike] | None = None,
                 estimate_transponders: bool = False, transponder_sigma: ArrayLike = 10.0,
                 sound_speed: float | None = None, turnaround: float | None = None,
                 motion: bool = True, gyro_blocks: Sequence[str] = (),
                 sigma: float | None = None, min_quality: int = 1,
                 ellipsoid: Ellipsoid = WGS84) -> None:
        super().__init__(stream, sigma=sigma, min_quality=min_quality)
        who = type(self).__name__
        self.ellipsoid = ellipsoid
        self.motion = bool(motion)
        self.gyro_blocks = check_gyro_blocks(gyro_blocks, who) if motion else ()
        params = getattr(stream, "params", None) or {}
        self.c = float(params.get("c_assumed", 1500.0) if sound_speed is None else sound_speed)
        self.turnaround = float(params.get("turnaround", 0.0) if turnaround is None
                                else turnaround)
        if not (np.isfinite(self.c) and self.c > 0):
            raise ValueError(f"{who}: sound_speed must be > 0, got {self.c}")
        if not (np.isfinite(self.turnaround) and self.turnaround >= 0):
            raise ValueError(f"{who}: turnaround must be ≥ 0, got {self.turnaround}")
        ids = np.asarray(stream.fields["transponder_id"]).astype(np.int64)
        self._ids = ids
        self.positions: dict[int, Array] = {}
        for k, p in (transponders or {}).items():
            p = np.asarray(p, dtype=float)
            if p.shape != (3,) or not np.all(np.isfinite(p)):
                raise ValueError(f"{who}: transponders[{k}] must be 3 finite values [m]")
            self.positions[int(k)] = p.copy()
        has_field = "p_EO_E" in stream.fields
        self._per_sample = not self.positions and not estimate_transponders and has_field
        for k in np.unique(ids):
            k = int(k)
            if k in self.positions:
                continue
            if not has_field:
                raise ValueError(f"{who}: stream {self.name!r}: no position for transponder {k}"
                                 " (no field 'p_EO_E' and not in transponders)")
            rows = np.flatnonzero(ids == k)
            p = np.asarray(stream.fields["p_EO_E"], dtype=float)[rows]
            ok = np.all(np.isfinite(p), axis=1)
            if not ok.any():
                raise ValueError(f"{who}: stream {self.name!r}: p_EO_E of transponder {k} is "
                                 f"never finite (first row {int(rows[0])})")
            self.positions[k] = p[np.argmax(ok)].copy()
        self.estimate = bool(estimate_transponders)
        self._last: tuple[int, Array] | None = None
        self._blocks = {}
        if self.estimate:
            for k in sorted(self.positions):
                nm = self.block_name(k)
                self._blocks[nm] = random_constant(nm, ("x", "y", "z"), transponder_sigma)

    def block_name(self, transponder_id: int) -> str:
        return f"{self.name}.transponder{int(transponder_id)}"

    def blocks(self) -> list[StateBlock]:
        return list(self._blocks.values())

    def _O(self, stream: Any, i: int | None) -> tuple[int, Array]:
        if i is None:  # the transponder of the last linearised sample, or the only one
            if self._last is not None:
                k = self._last[0]
                return k, self.positions[k] if self.estimate else self._last[1]
            if len(self.positions) != 1:
                raise ValueError(f"Range {self.name!r}: several transponders; give stream and i")
            k = next(iter(self.positions))
            return k, self.positions[k]
        k = int(np.asarray(stream.fields["transponder_id"])[i])
        if self._per_sample:
            p = np.asarray(stream.fields["p_EO_E"][i], dtype=float)
            if np.all(np.isfinite(p)):
                return k, p
        if k not in self.positions:
            raise ValueError(f"Range {self.name!r}: sample {i}: unknown transponder {k}")
        return k, self.positions[k]

    def _geometry(self, ctx: NavContext, O: Array) -> tuple[float, Array, Array]:
        P = sensor_position(ctx.nav, self.p_BS_B, self.ellipsoid)
        V = sensor_velocity(ctx, self.p_BS_B) if self.motion else np.zeros(3)
        return twtt_range(P, V, O, self.c, self.turnaround)

    def _evaluate(self, ctx: NavContext, jacobian: bool, stream: Any = None,
                  i: int | None = None) -> tuple[Array, dict[str, Array]]:
        """Range (1,) [m] to the transponder of sample ``i`` (without ``i``: that of the last
        linearised sample, else the only one) and its H."""
        k, O = self._O(stream, i)
        r, gP, gV = self._geometry(ctx, O)
        if not jacobian:
            return np.array([r]), {}
        H = {b: (gP @ J)[None, :] for b, J in position_jacobian(
            ctx.nav, self.p_BS_B, self.ellipsoid).items()}
        if self.motion:
            for b, J in velocity_jacobian(ctx, self.p_BS_B, self.gyro_blocks).items():
                H[b] = H.get(b, np.zeros((1, J.shape[1]))) + (gV @ J)[None, :]
        if self.estimate:
            H[self.block_name(k)] = -gP[None, :]
        return np.array([r]), H

    def _begin_sample(self, ctx: NavContext, stream: Any, i: int) -> None:
        """Remember the sample's transponder (for ``predict(ctx)`` without ``i``)."""
        self._last = self._O(stream, i)

    def apply_feedback(self, dx: Mapping[str, ArrayLike]) -> None:
        """``p̂_O += δp_O`` for each estimated transponder in ``dx``."""
        for k in list(self.positions):
            nm = self.block_name(k)
            if nm in self._blocks and (d := take_feedback(dx, nm, 3)) is not None:
                self.positions[k] = self.positions[k] + d
