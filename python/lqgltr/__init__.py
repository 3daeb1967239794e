"""lqgltr — adaptive LQG control with loop transfer recovery.

Shift (``z``), delta (``γ``) and continuous-time (``s``) formulations, Kalman
predictor and filter, cheap-control LTR gains, on-line ARX/ARMAX estimation and
the certainty-equivalence adaptive loop, with a Rust core.
"""

from __future__ import annotations

from . import _core
from .riccati import KalmanGains, RiccatiInfo, care, dare, kalman_gains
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
from .models import (
    ARMAX,
    DiscreteStateSpace,
    StateSpace,
    delta_to_shift,
    shift_to_delta,
    zoh,
)

__version__ = _core.__version__

__all__ = [
    "ARMAX",
    "DiscreteStateSpace",
    "StateSpace",
    "delta_to_shift",
    "shift_to_delta",
    "zoh",
    "ConvergenceError",
    "InputError",
    "InvalidParameterError",
    "KalmanGains",
    "LqgltrError",
    "NoStabilizingSolutionError",
    "NonFiniteError",
    "RiccatiError",
    "RiccatiInfo",
    "ShapeError",
    "SingularMatrixError",
    "__version__",
    "care",
    "dare",
    "kalman_gains",
]
