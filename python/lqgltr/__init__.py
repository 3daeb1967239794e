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
    NonMinimumPhaseWarning,
    NoStabilizingSolutionError,
    NonFiniteError,
    RiccatiError,
    ShapeError,
    SingularMatrixError,
)
from .ltr import (
    ConvergenceStudy,
    FilterGains,
    LQGain,
    RecoveryResult,
    compensator,
    continuous_filter_gain,
    delta_convergence,
    discrete_filter_gains,
    feedback_loop,
    lq_gain,
    ltr_gain,
    recovery,
    recovery_for,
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
    "ConvergenceStudy",
    "FilterGains",
    "LQGain",
    "RecoveryResult",
    "compensator",
    "continuous_filter_gain",
    "delta_convergence",
    "discrete_filter_gains",
    "feedback_loop",
    "lq_gain",
    "ltr_gain",
    "recovery",
    "recovery_for",
    "NonMinimumPhaseWarning",
    "ConvergenceError",
    "InputError",
    "InvalidParameterError",
    "LqgltrError",
    "NoStabilizingSolutionError",
    "NonFiniteError",
    "RiccatiError",
    "ShapeError",
    "SingularMatrixError",
    "__version__",
]
