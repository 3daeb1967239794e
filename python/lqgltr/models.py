"""The model classes, by their old module name.

The state-space classes and :func:`zoh` live in :mod:`lqgltr.lti`, the ARMAX model
and the delta parametrisation (42) in :mod:`lqgltr.armax`, the argument conversion in
a private module.  This module keeps ``from lqgltr.models import ...`` working.
"""

from __future__ import annotations

from ._validate import (  # noqa: F401  (private helpers some user code imported from here)
    _as_float_array,
    _feedthrough,
    _finite_result,
    _gain,
    _input_matrix,
    _nonneg_scalar,
    _omega,
    _order,
    _output_matrix,
    _positive_scalar,
    _readonly,
    _scalar_item,
    _square,
    _tol,
    _vector,
)
from .armax import ARMAX, delta_to_shift, shift_to_delta
from .lti import DiscreteStateSpace, StateSpace, zoh

__all__ = [
    "StateSpace",
    "DiscreteStateSpace",
    "ARMAX",
    "shift_to_delta",
    "delta_to_shift",
    "zoh",
]
