"""lqgltr — adaptive LQG control with loop transfer recovery.

Shift (``z``), delta (``γ``) and continuous-time (``s``) formulations, Kalman
predictor and filter, cheap-control LTR gains, on-line ARX/ARMAX estimation and
the certainty-equivalence adaptive loop, with a Rust core.
"""

from __future__ import annotations

from . import _core
from .errors import (
    ConvergenceError,
    InputError,
    InvalidParameterError,
    LqgltrError,
    NoStabilizingSolutionError,
    NonFiniteError,
    RiccatiError,
    ShapeError,
    SingularMatrixError,
)
from .estimate import Estimator, delta_to_shift, estimate, shift_to_delta

__version__ = _core.__version__

__all__ = [
    "ConvergenceError",
    "Estimator",
    "InputError",
    "InvalidParameterError",
    "LqgltrError",
    "NoStabilizingSolutionError",
    "NonFiniteError",
    "RiccatiError",
    "ShapeError",
    "SingularMatrixError",
    "delta_to_shift",
    "estimate",
    "shift_to_delta",
    "__version__",
]
