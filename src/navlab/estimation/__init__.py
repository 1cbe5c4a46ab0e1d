"""Generic error-state estimation: named state blocks, discretisation, the (iterated) Kalman
filter with gating and feedback resets, per-epoch storage, and the RTS smoother.

Nothing here knows about a particular vehicle or sensor: models contribute ``StateBlock``s
(with ``F(nav)``, ``Q(nav)`` and named cross terms) and measurement Jacobians by block name.
See docs/smoother.md for the smoother with feedback resets.

This is the generic core. The process layer built on it — configuration, initial state, the
filter loop, smoothing, the file pipeline and the result — is :mod:`navlab.processing`; nothing
in ``navlab.estimation`` imports it, nor the simulator, reports, plots or the command line
(``tests/test_architecture.py``).
"""

from navlab.estimation.blocks import (
    ErrorState,
    StateBlock,
    gauss_markov,
    random_constant,
    random_walk,
)
from navlab.estimation.discretize import (
    TransitionAccumulator,
    accumulate,
    accumulate_steps,
    discretize,
    series,
    van_loan,
)
from navlab.estimation.kalman import KalmanFilter, UpdateRecord, joseph_update
from navlab.estimation.smoother import SmootherResult, interpolate, rts_smooth, spd_inverse
from navlab.estimation.storage import EpochStorage, pack_sym, unpack_sym

__all__ = [
    "EpochStorage",
    "ErrorState",
    "KalmanFilter",
    "SmootherResult",
    "StateBlock",
    "TransitionAccumulator",
    "UpdateRecord",
    "accumulate",
    "accumulate_steps",
    "discretize",
    "gauss_markov",
    "interpolate",
    "joseph_update",
    "pack_sym",
    "random_constant",
    "random_walk",
    "rts_smooth",
    "series",
    "spd_inverse",
    "unpack_sym",
    "van_loan",
]
