"""Generic error-state estimation: named state blocks, discretisation, the (iterated) Kalman
filter with gating and feedback resets, per-epoch storage, and the RTS smoother.

Nothing here knows about a particular vehicle or sensor: models contribute ``StateBlock``s
(with ``F(nav)``, ``Q(nav)`` and named cross terms) and measurement Jacobians by block name.
See docs/smoother.md for the smoother with feedback resets.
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

# The pipeline on top of the core (imported lazily: it depends on navlab.ins and the models).
_PIPELINE = {
    "run_estimator": "navlab.processing.pipeline",
    "run_filter": "navlab.processing.loop",
    "smooth": "navlab.processing.smoothing",
    "Result": "navlab.processing.result",
    "export_csv": "navlab.export.csv",
    "load_config": "navlab.processing.config",
    "parse_config": "navlab.processing.config",
}


def __getattr__(name: str):
    if name in _PIPELINE:
        import importlib

        return getattr(importlib.import_module(_PIPELINE[name]), name)
    raise AttributeError(f"module 'navlab.estimation' has no attribute {name!r}")
