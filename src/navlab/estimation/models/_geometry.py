"""Helpers shared by the aiding models of :mod:`navlab.estimation.models`.

* Streams: the kind check (:func:`check_kind`), the mounting ``(R_BS, p_BS_B)``
  (:func:`read_mounting`), the uncertainty check (:func:`check_uncertainty`) and one sample
  ``(z, R)`` (:func:`read_sample`); headings wrapped to (−π, π] (:func:`wrap_angle`).
* Own blocks: :func:`make_block`, :func:`take_feedback`, :func:`check_gyro_blocks`.
* Geometry of the sensor point S (lever arm ``p_BS_B``): position :func:`sensor_position` and
  velocity :func:`sensor_velocity` in E, their error-state Jacobians
  (:func:`position_jacobian`, :func:`velocity_jacobian`), the true gyro rate's Jacobian
  (:func:`omega_true_jacobian`) and the motion of the north-east-down frame with the position
  error (:func:`n_frame_jacobian`).

Error-state conventions: those of :mod:`navlab.ins.error_model` (``pos`` ``[δθ_x, δθ_y, δz]``,
``vel``, ``att`` in the estimated L, "true − estimated"). Derivations:
``docs/measurement_models.md``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from navlab import nvector as nv
from navlab.earth import OMEGA_IE, WGS84, Ellipsoid
from navlab.estimation.blocks import StateBlock, gauss_markov, random_constant, random_walk
from navlab.rotations import skew

if TYPE_CHECKING:
    from .base import NavContext

Array = NDArray[np.float64]

__all__ = [
    "GYRO_BLOCKS",
    "OMEGA_IE_E",
    "S_OMEGA_IE_E",
    "check_gyro_blocks",
    "check_kind",
    "check_uncertainty",
    "dp_dn",
    "make_block",
    "n_frame_jacobian",
    "nav_R_EN",
    "nav_R_NL",
    "omega_true_jacobian",
    "position_jacobian",
    "read_mounting",
    "read_sample",
    "sensor_position",
    "sensor_velocity",
    "take_feedback",
    "velocity_jacobian",
    "wrap_angle",
]

OMEGA_IE_E = np.array([0.0, 0.0, OMEGA_IE])
"""Earth rate ω_IE_E [rad/s]."""
S_OMEGA_IE_E = skew(OMEGA_IE_E)
"""``S(ω_IE_E)``."""

_S_E3_XY = skew([0.0, 0.0, 1.0])[:, :2]  # δn_L = e3 × [δθ_x, δθ_y, 0]
GYRO_BLOCKS = ("gyro_bias", "gyro_scale")


# ---------------------------------------------------------------------------------------------
# streams


def check_kind(stream: Any, kinds: Sequence[str], who: str) -> str:
    """The stream's name, after checking its kind is one of ``kinds``."""
    kind = getattr(stream, "kind", None)
    name = getattr(stream, "name", None)
    if kind not in kinds:
        raise ValueError(f"{who}: stream {name!r} has kind {kind!r}, expected {' or '.join(kinds)}")
    if not isinstance(name, str) or not name:
        raise ValueError(f"{who}: stream name must be non-empty text, got {name!r}")
    return name


def read_mounting(stream: Any, who: str) -> tuple[Array, Array]:
    """``(R_BS, p_BS_B)`` of a stream, validated (identity / zero when absent)."""
    R = np.eye(3) if getattr(stream, "R_BS", None) is None else np.asarray(stream.R_BS, float)
    p = np.zeros(3) if getattr(stream, "p_BS_B", None) is None else np.asarray(stream.p_BS_B,
                                                                                float)
    if R.shape != (3, 3) or not np.all(np.isfinite(R)) or np.abs(R.T @ R - np.eye(3)).max() > 1e-9 \
            or np.linalg.det(R) <= 0:
        raise ValueError(f"{who}: stream {stream.name!r}: R_BS must be a (3, 3) rotation matrix")
    if p.shape != (3,) or not np.all(np.isfinite(p)):
        raise ValueError(f"{who}: stream {stream.name!r}: p_BS_B must be 3 finite values [m]")
    return R.copy(), p.copy()


def check_uncertainty(stream: Any, k: int, sigma: ArrayLike | None, who: str) -> Array | None:
    """The σ override (k,) or ``None``; checks the stream has σ (N, k) or cov (N, k, k)."""
    if sigma is not None:
        s = np.broadcast_to(np.asarray(sigma, dtype=float), (k,)).copy()
        if not np.all(np.isfinite(s)) or np.any(s <= 0):
            raise ValueError(f"{who}: sigma override must be {k} finite values > 0, got {s}")
        return s
    n = len(stream.t)
    if getattr(stream, "cov", None) is not None:
        if np.shape(stream.cov) != (n, k, k):
            raise ValueError(f"{who}: stream {stream.name!r}: cov must have shape {(n, k, k)}, "
                             f"got {np.shape(stream.cov)}")
    elif getattr(stream, "sigma", None) is not None:
        if np.shape(stream.sigma) != (n, k):
            raise ValueError(f"{who}: stream {stream.name!r}: sigma must have shape {(n, k)}, "
                             f"got {np.shape(stream.sigma)}")
    else:
        raise ValueError(f"{who}: stream {stream.name!r} has neither sigma nor cov; give the "
                         "model a sigma override")
    return None


def read_sample(stream: Any, i: int, field: str, k: int, sigma: Array | None = None,
                min_quality: int = 1) -> tuple[Array, Array] | None:
    """``(z (k,), R (k, k))`` of sample ``i``, or ``None`` if it is invalid (quality below
    ``min_quality``, NaN value or NaN σ/covariance). A negative variance is an error; a zero
    one (a noise-free simulation) is passed on."""
    n = len(stream.t)
    if not -n <= i < n:
        raise IndexError(f"stream {stream.name!r}: sample {i} out of range (N = {n})")
    q = getattr(stream, "quality", None)
    if q is not None and int(np.asarray(q)[i]) < min_quality:
        return None
    z = np.asarray(stream.fields[field][i], dtype=float).reshape(k)
    if not np.all(np.isfinite(z)):
        return None
    if sigma is not None:
        return z, np.diag(sigma**2)
    if getattr(stream, "cov", None) is not None:
        R = np.asarray(stream.cov[i], dtype=float).reshape(k, k)
        if not np.all(np.isfinite(R)):
            return None
        if np.any(np.diag(R) < 0):
            raise ValueError(f"stream {stream.name!r}: sample {i}: negative variance in cov")
        return z, R
    s = np.asarray(stream.sigma[i], dtype=float).reshape(k)
    if not np.all(np.isfinite(s)):
        return None
    if np.any(s < 0):
        raise ValueError(f"stream {stream.name!r}: sample {i}: negative sigma {s}")
    return z, np.diag(s * s)


def wrap_angle(x: ArrayLike) -> Array:
    """Angle wrapped to (−π, π] [rad] (same rule as the simulator)."""
    x = np.asarray(x, dtype=float)
    return x - 2.0 * np.pi * np.ceil((x - np.pi) / (2.0 * np.pi))


# ---------------------------------------------------------------------------------------------
# own blocks


def make_block(name: str, components: int | Sequence[str], sigma: ArrayLike,
               psd: ArrayLike = 0.0, tau: float | None = None) -> StateBlock:
    """Random constant (``psd = 0``), random walk (root-PSD ``psd``) or first-order Gauss–Markov
    (``tau`` [s], stationary σ ``sigma``) block."""
    if tau is not None:
        return gauss_markov(name, components, sigma, tau)
    if np.any(np.asarray(psd, dtype=float) > 0):
        return random_walk(name, components, sigma, psd)
    return random_constant(name, components, sigma)


def take_feedback(dx: Mapping[str, ArrayLike], name: str, n: int) -> Array | None:
    """Block ``name`` of the feedback ``dx`` as (n,) (``None`` if absent); checks shape/values."""
    if name not in dx:
        return None
    v = np.asarray(dx[name], dtype=float).reshape(-1)
    if v.shape != (n,) or not np.all(np.isfinite(v)):
        raise ValueError(f"apply_feedback: block {name!r} must be {n} finite values, got {v}")
    return v


def check_gyro_blocks(blocks: Sequence[str], who: str) -> tuple[str, ...]:
    """``blocks`` as a tuple after checking each is one of :data:`GYRO_BLOCKS`."""
    out = tuple(blocks)
    bad = [b for b in out if b not in GYRO_BLOCKS]
    if bad:
        raise ValueError(f"{who}: gyro_blocks may contain {GYRO_BLOCKS}, got {bad}")
    return out


# ---------------------------------------------------------------------------------------------
# geometry


def dp_dn(n_E: Array, z: float, ellipsoid: Ellipsoid = WGS84) -> Array:
    """∂p_EB_E/∂n_EB_E (3, 3) [m] of ``p = ((N+h)n_x, (N+h)n_y, (N(1−e²)+h)n_z)`` at fixed depth
    (apply to tangent δn only); ``N = a/√(1 − e² n_z²)``, ``h = −z``."""
    a, e2 = ellipsoid.a, ellipsoid.e2
    nz = n_E[2]
    W2 = 1.0 - e2 * nz * nz
    Nr = a / np.sqrt(W2)
    h = -z
    J = np.diag([Nr + h, Nr + h, Nr * (1.0 - e2) + h])
    J[:, 2] += (Nr * e2 * nz / W2) * np.array([n_E[0], n_E[1], (1.0 - e2) * nz])
    return J


def sensor_position(nav: Any, p_BS_B: Array, ellipsoid: Ellipsoid = WGS84) -> Array:
    """``p_ES_E = p_EB_E + R_EB p_BS_B`` (3,) [m]."""
    return np.asarray(nav.p_EB_E(ellipsoid), dtype=float) + nav.R_EB @ p_BS_B


def position_jacobian(nav: Any, p_BS_B: Array, ellipsoid: Ellipsoid = WGS84) -> dict[str, Array]:
    """``∂p_ES_E/∂δx``: ``pos`` (3, 3) from ``δn_E = R_EL (e3 × δθ)`` and ``∂p/∂z = −n``,
    ``att`` (3, 3) ``= −S(R_EB p_BS_B) R_EL`` (``R_EB,true ≈ (I + S(R_EL δψ)) R_EB``)."""
    n = nav.n_EB_E
    Hp = np.empty((3, 3))
    Hp[:, :2] = dp_dn(n, nav.z_EB, ellipsoid) @ nav.R_EL @ _S_E3_XY
    Hp[:, 2] = -n
    return {"pos": Hp, "att": -skew(nav.R_EB @ p_BS_B) @ nav.R_EL}


def omega_true_jacobian(ctx: NavContext, gyro_blocks: Sequence[str]) -> dict[str, Array]:
    """``∂ω_IB_B,true/∂δx`` of the gyro blocks, ``ω_true = ω − (δb_g + diag(ω) δs_g)/(1 + ŝ_g)``
    (``ω`` compensated with the context's ``comp``)."""
    s = np.asarray(ctx.comp.scale_g, dtype=float)
    out = {}
    if "gyro_bias" in gyro_blocks:
        out["gyro_bias"] = -np.diag(1.0 / (1.0 + s))
    if "gyro_scale" in gyro_blocks:
        out["gyro_scale"] = -np.diag(np.asarray(ctx.omega_IB_B, dtype=float) / (1.0 + s))
    return out


def sensor_velocity(ctx: NavContext, p_BS_B: Array) -> Array:
    """``v_ES_E = v_EB_E + R_EB (ω_EB_B × p_BS_B)`` (3,) [m/s], written as
    ``v_EB_E + R_EB (ω_IB_B × l) − ω_IE_E × (R_EB l)`` (``ω_EB_B = ω_IB_B − R_BE ω_IE_E``)."""
    nav = ctx.nav
    R_EB = nav.R_EB
    w = np.asarray(ctx.omega_IB_B, dtype=float)
    return nav.R_EL @ nav.v_EB_L + R_EB @ (skew(w) @ p_BS_B) - S_OMEGA_IE_E @ (R_EB @ p_BS_B)


def velocity_jacobian(ctx: NavContext, p_BS_B: Array,
                      gyro_blocks: Sequence[str] = ()) -> dict[str, Array]:
    """``∂v_ES_E/∂δx``: ``vel`` = R_EL, ``att`` = (−S(R_EB(ω×l)) + S(ω_IE) S(R_EB l)) R_EL,
    gyro blocks ``−R_EB S(l) ∂ω/∂δx`` (no ``pos`` dependence)."""
    nav = ctx.nav
    R_EB, R_EL = nav.R_EB, nav.R_EL
    w = np.asarray(ctx.omega_IB_B, dtype=float)
    H = {"vel": R_EL.copy(),
         "att": (-skew(R_EB @ (skew(w) @ p_BS_B)) + S_OMEGA_IE_E @ skew(R_EB @ p_BS_B))
         @ R_EL}
    for b, J in omega_true_jacobian(ctx, gyro_blocks).items():
        H[b] = -R_EB @ skew(p_BS_B) @ J
    return H


def n_frame_jacobian(nav: Any, R_NL: Array | None = None) -> Array:
    """``Φ`` (3, 2): the N frame at the true position is ``R_EN exp(S(Φ [δθ_x, δθ_y]))`` to
    first order; ``Φ = T R_NL[:, :2]`` with ``T`` adding the vertical ``−tan(lat) φ_north``
    (singular at the exact poles, where N is undefined). ``R_NL``: precomputed, optional."""
    n = nav.n_EB_E
    T = np.eye(3)
    T[2, 0] = -n[2] / np.hypot(n[0], n[1])
    return T @ (nav_R_NL(nav) if R_NL is None else R_NL)[:, :2]


def nav_R_EN(nav: Any) -> Array:
    """``R_EN`` at B (:func:`navlab.nvector.n_E2R_EN` of ``n_EB_E``)."""
    return nv.n_E2R_EN(nav.n_EB_E)


def nav_R_NL(nav: Any, R_EN: Array | None = None) -> Array:
    """``R_NL = R_ENᵀ R_EL`` (equal to ``NavState.R_NL`` to rounding, one n→R_EN less)."""
    return (nav_R_EN(nav) if R_EN is None else R_EN).T @ nav.R_EL
