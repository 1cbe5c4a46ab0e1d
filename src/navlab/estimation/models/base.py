"""The aiding-measurement model interface: how a sensor type plugs into the estimator.

A model turns one sample of a dataset stream into a Kalman update. It knows nothing about the
filter loop and the loop knows nothing about the sensor: adding a sensor type touches only its
own module in :mod:`navlab.estimation.models`.

Error-state conventions are those of :mod:`navlab.ins.error_model` ("true − estimated", blocks
``pos``, ``vel``, ``att``, ``gyro_bias``, ``acc_bias``, …): the Jacobian ``H[block]`` of a model is
``∂h/∂δx_block`` where the true state is ``apply_correction(nav_est, comp_est, δx)``. A model may
contribute its own error-state blocks (e.g. ``"<stream>.scale"`` for a DVL scale factor); it keeps
their current *estimates* itself and receives their feedback through :meth:`apply_feedback`.
A model whose nominal estimates change between its updates (a decaying Gauss–Markov error) also
defines ``estimates(t) -> {block: array}``, which the filter records instead of the sum of
corrections.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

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
