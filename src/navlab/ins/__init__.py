"""Strapdown inertial navigation: navigation equations, INS error model, coarse alignment.

See ``docs/navigation_equations.md`` for the algorithm, the error-state conventions and their
derivation.
"""

from .alignment import Alignment, coarse_alignment
from .error_model import (
    BLOCK_SIZES,
    F_ins,
    G_ins,
    Q_ins,
    Q_state,
    apply_correction,
    assemble,
    nav_error,
    reset_jacobian,
)
from .strapdown import Accumulated, Compensation, NavSolution, NavState, integrate, propagate

__all__ = [
    "BLOCK_SIZES",
    "Accumulated",
    "Alignment",
    "Compensation",
    "F_ins",
    "G_ins",
    "NavSolution",
    "NavState",
    "Q_ins",
    "Q_state",
    "apply_correction",
    "assemble",
    "coarse_alignment",
    "integrate",
    "nav_error",
    "propagate",
    "reset_jacobian",
]
