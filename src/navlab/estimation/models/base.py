"""The aiding-measurement model interface: how a sensor type plugs into the estimator.

A model turns one sample of a dataset stream into a Kalman update. It knows nothing about the
filter loop and the loop knows nothing about the sensor: adding a sensor type touches only its
own module in :mod:`navlab.estimation.models`.

Error-state conventions are those of :mod:`navlab.ins.error_model` ("true − estimated", blocks
``pos``, ``vel``, ``att``, ``gyro_bias``, ``accel_bias``, …): the Jacobian ``H[block]`` of a model
is ``∂h/∂δx_block`` where the true state is ``apply_correction(nav_est, comp_est, δx)``. A model may
contribute its own error-state blocks (e.g. ``"<stream>.scale"`` for a DVL scale factor); it keeps
their current *estimates* itself and receives their feedback through :meth:`apply_feedback`.
A model whose nominal estimates change between its updates (a decaying Gauss–Markov error) also
defines ``estimates(t) -> {block: array}``, which the filter records instead of the sum of
corrections.

:class:`ModelBase` is the skeleton the shipped models share: the constructor preamble (kind,
mounting, uncertainty) and ``predict``/``jacobian``/``linearize`` written once around a model's
``_evaluate``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._geometry import (
    check_gyro_blocks,
    check_kind,
    check_uncertainty,
    read_mounting,
    read_sample,
    wrap_angle,
)

Array = NDArray[np.float64]


@dataclass
class NavContext:
    """What a model may use at the measurement time ``t``.

    ``nav``: the :class:`navlab.ins.strapdown.NavState` (estimated, after propagation to ``t``);
    ``comp``: the current :class:`navlab.ins.strapdown.Compensation`; ``omega_IB_B`` [rad/s] and
    ``f_IB_B`` [m/s²]: the compensated IMU rates around ``t`` (for lever-arm velocity terms;
    the last compensated increment divided by its length).
    """

    t: float
    nav: object
    comp: object
    omega_IB_B: Array
    f_IB_B: Array = field(default_factory=lambda: np.zeros(3))
    mean: object = None
    """During covariance propagation: the chunk's :class:`navlab.ins.strapdown.Accumulated`
    means (``None`` at measurement time). Block ``F(nav)``/``Q(nav)`` callables receive this
    context."""
    dt: float = 0.0
    """During covariance propagation: the chunk length [s] (0 at measurement time)."""


@dataclass
class Linearization:
    """A linearised measurement: residual ``z − h(x̂)`` (m,), ``H`` by block name ((m, n_b)),
    covariance ``R`` (m, m), and an optional non-linear ``h`` for iterated updates."""

    residual: Array
    H: dict[str, Array]
    R: Array
    label: str = ""


@runtime_checkable
class MeasurementModel(Protocol):
    """One aiding-sensor type, bound to one stream."""

    name: str
    """The stream name this model consumes."""

    def blocks(self) -> list:
        """Extra :class:`navlab.estimation.blocks.StateBlock` s this sensor contributes."""
        ...

    def linearize(self, ctx: NavContext, stream, i: int) -> Linearization | None:
        """Residual, Jacobians and R for sample ``i`` of ``stream`` (``None``: skip this
        sample, e.g. NaN components or quality flags saying invalid)."""
        ...

    def predict(self, ctx: NavContext) -> Array:
        """The non-linear predicted measurement ``h(x̂)`` (used by Jacobian tests and IEKF)."""
        ...

    def apply_feedback(self, dx: dict[str, Array]) -> None:
        """Add the fed-back estimated errors of this model's own blocks to its estimates."""
        ...


class ModelBase:
    """Skeleton of a model bound to one stream: ``predict``, ``jacobian`` and ``linearize``
    defined once in terms of :meth:`_evaluate`.

    A subclass sets ``kinds`` (accepted stream kinds), ``field`` (the stream field holding
    ``z``) and ``size`` (its length m), calls ``super().__init__`` and implements
    :meth:`_evaluate`. Optional: ``mounted = False`` (no ``R_BS``/``p_BS_B``),
    ``angle_components`` (residual components wrapped to (−π, π]), the hooks
    :meth:`_measurement` and :meth:`_begin_sample`, own blocks via :meth:`blocks` and
    :meth:`apply_feedback`. A subclass overriding ``predict`` or ``jacobian`` is honoured by
    ``linearize`` (it then calls ``predict(ctx)`` and ``jacobian(ctx)``).
    """

    kinds: tuple[str, ...] = ()
    """Stream kinds this model accepts."""
    field: str = ""
    """The stream field holding the measurement ``z``."""
    size: int = 1
    """Measurement length m."""
    mounted: bool = True
    """Read the stream's mounting into ``R_BS`` (3, 3) and ``p_BS_B`` (3,) [m]."""
    angle_components: tuple[int, ...] = ()
    """Measurement components that are angles (a filter must wrap ``z − h`` of these)."""

    def __init__(self, stream: Any, *, sigma: ArrayLike | None = None, min_quality: int = 1,
                 require_field: bool = False, gyro_blocks: Any = None) -> None:
        """Checks and reads, in this order: the kind (sets ``name``), the mounting, the field
        (if ``require_field``), ``gyro_blocks`` (if given: sets ``gyro_blocks``), the
        uncertainty (``sigma`` override (size,), else the stream's σ/cov)."""
        who = type(self).__name__
        self.name = check_kind(stream, self.kinds, who)
        if self.mounted:
            self.R_BS, self.p_BS_B = read_mounting(stream, who)
        if require_field and self.field not in stream.fields:
            raise ValueError(f"{who}: stream {self.name!r} has no field {self.field!r}")
        if gyro_blocks is not None:
            self.gyro_blocks = check_gyro_blocks(gyro_blocks, who)
        self._sigma = check_uncertainty(stream, self.size, sigma, who)
        self.min_quality = int(min_quality)

    def blocks(self) -> list:
        """Own :class:`~navlab.estimation.blocks.StateBlock` s (none by default)."""
        return []

    def _evaluate(self, ctx: NavContext, jacobian: bool, stream: Any = None,
                  i: int | None = None) -> tuple[Array, dict[str, Array]]:
        """``h(x̂)`` (m,) and, if ``jacobian``, ``H`` by block ((m, n_b); else ``{}``).
        ``stream, i``: the sample, for models whose ``h`` depends on more than ``z``."""
        raise NotImplementedError(f"{type(self).__name__} does not define _evaluate")

    def _measurement(self, stream: Any, i: int) -> tuple[Array, Array] | None:
        """``(z (m,), R (m, m))`` of sample ``i``, or ``None`` if it is invalid."""
        return read_sample(stream, i, self.field, self.size, self._sigma, self.min_quality)

    def _begin_sample(self, ctx: NavContext, stream: Any, i: int) -> None:
        """Called by ``linearize`` for a valid sample before it is evaluated (no-op)."""

    def predict(self, ctx: NavContext, stream: Any = None, i: int | None = None) -> Array:
        """The non-linear prediction ``h(x̂)`` (m,) with the model's current own estimates."""
        return self._evaluate(ctx, False, stream, i)[0]

    def jacobian(self, ctx: NavContext, stream: Any = None, i: int | None = None
                 ) -> dict[str, Array]:
        """``H`` by block name ((m, n_b)) at ``ctx``."""
        return self._evaluate(ctx, True, stream, i)[1]

    def linearize(self, ctx: NavContext, stream: Any, i: int) -> Linearization | None:
        """Residual ``z − h`` (angles wrapped), ``H``, ``R`` of sample ``i`` (``None``:
        invalid sample)."""
        s = self._measurement(stream, i)
        if s is None:
            return None
        z, R = s
        self._begin_sample(ctx, stream, i)
        cls = type(self)
        if cls.predict is ModelBase.predict and cls.jacobian is ModelBase.jacobian:
            h, H = self._evaluate(ctx, True, stream, i)
        else:
            h, H = self.predict(ctx), self.jacobian(ctx)
        r = z - h
        if self.angle_components:
            a = list(self.angle_components)
            r[a] = wrap_angle(r[a])
        return Linearization(r, H, R, f"{self.name}[{i}]")

    def apply_feedback(self, dx: Mapping[str, ArrayLike]) -> None:
        """No own blocks: nothing to do."""
