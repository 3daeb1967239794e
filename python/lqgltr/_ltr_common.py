"""What the LTR functions share (:mod:`lqgltr.ltr`): the Riccati back-ends and the
validation of their arguments — the two spellings ``f(sys, ...)`` and
``f(F, G, H, ..., form=, Ts=)``, square plants, gain shapes.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from . import _external
from ._validate import _as_float_array, _input_matrix, _output_matrix, _square
from .armax import ARMAX
from .errors import InvalidParameterError, ShapeError
from .lti import DiscreteStateSpace, StateSpace
from .riccati import KalmanGains, care, dare
from .timebase import FORMS, TimeBase

_CONTROLLERS = ("filter", "predictor")


# Riccati back-ends: the package's Rust solvers (lqgltr.riccati)


def _dare(a, b, q, r):
    """Stabilising solution of ``X = aᵀXa - aᵀXb (r + bᵀXb)⁻¹ bᵀXa + q`` (Rust SDA + Newton)."""
    return dare(a, b, q, r)


def _care(a, b, q, r):
    """Stabilising solution of ``aᵀX + Xa - Xb r⁻¹ bᵀX + q = 0`` (Rust SDA + Newton)."""
    return care(a, b, q, r)


def _delta_gains(Kp, Kf, P, S, F_delta, Ts):
    """The :class:`~lqgltr.KalmanGains` of the delta form: ``Kp``, ``Kf`` already delta-scaled."""
    return KalmanGains(Kp=Kp, Kf=Kf, P=P, S=S, Kp_delta=Kp, Kf_delta=Kf, F_delta=F_delta, Ts=Ts, form="delta")


# validation


_MODELS = (StateSpace, DiscreteStateSpace, ARMAX)


def _parse(fname, args, nmats, form, Ts, *, allowed=FORMS, default="shift", need_Ts=False):
    """The one adapter between the two spellings of the LTR functions.

    ``fname(sys, *rest)`` reads the matrices and the time base from a model object
    (an :class:`~lqgltr.ARMAX` model is taken in its innovation form (38)-(39));
    ``fname(F, G, H, *rest, form=..., Ts=...)`` (or ``(F, H, ...)`` for the filter
    gains) builds the time base from ``form`` and ``Ts``.  Returns
    ``(timebase, matrices, rest)``; ``need_Ts``: a discrete time base must carry ``Ts``.
    """
    if args and _external.foreign_kind(args[0]):  # python-control / scipy.signal: converted here
        from .interop import as_model

        args = (as_model(args[0]),) + tuple(args[1:])
    if args and isinstance(args[0], _MODELS):
        sys: Any = args[0]
        if form is not None or Ts is not None:
            raise InvalidParameterError(
                f"{fname}: the form and Ts are read from the model object; do not pass "
                "form= or Ts= with it"
            )
        if isinstance(sys, ARMAX):
            sys = sys.innovation_form()
        tb = sys.timebase
        if tb.kind not in allowed:
            raise InvalidParameterError(f"{fname} is defined for form {allowed}, got a {tb.kind} model")
        mats: tuple = (sys.A, sys.B, sys.C) if tb.kind == "continuous" else (sys.F, sys.G, sys.H)
        if nmats == 2:
            mats = (mats[0], mats[2])
        return tb, mats, args[1:]
    if len(args) < nmats:
        what = "(F, G, H)" if nmats == 3 else "(F, H)"
        raise TypeError(f"{fname}() takes a model object or the matrices {what}, got {len(args)} argument(s)")
    tb = TimeBase.parse(default if form is None else form, Ts, allowed=allowed)
    if need_Ts and tb.is_discrete:
        tb.need_Ts(f"{fname} in {tb.kind} form")
    return tb, args[:nmats], args[nmats:]


def _rest(fname, rest, names, given):
    """Positional arguments after the model/matrices, merged with their keywords."""
    if len(rest) > len(names):
        raise TypeError(f"{fname}() got {len(rest) - len(names)} positional argument(s) too many")
    out = dict(given)
    for name, v in zip(names, rest):
        if out.get(name) is not None:
            raise TypeError(f"{fname}() got multiple values for argument {name!r}")
        out[name] = v
    return out


def _controller(controller):
    if controller not in _CONTROLLERS:
        raise InvalidParameterError(
            f"controller must be 'filter' or 'predictor', got {controller!r}"
        )
    return controller


def _plant(F, G, H, form):
    """Validate ``(F, G, H)`` of a square plant; names follow the form."""
    names = ("A", "B", "C") if form == "continuous" else ("F", "G", "H")
    F = _square(names[0], F)
    n = F.shape[0]
    G = _input_matrix(names[1], G, n)
    H = _output_matrix(names[2], H, n)
    if H.shape[0] != G.shape[1]:
        raise ShapeError(
            f"LTR needs a square plant (as many outputs as inputs): {names[2]} has "
            f"{H.shape[0]} row(s), {names[1]} has {G.shape[1]} column(s)"
        )
    return F, G, H


def _filter_gain_matrix(name, K, n, p):
    K = _as_float_array(name, K)
    if K.ndim == 1:
        K = K.reshape(-1, 1)
    if K.shape != (n, p):
        raise ShapeError(f"{name} must have shape (n, p) = ({n}, {p}), got {np.shape(K)}")
    return K


def _control_gain_matrix(name, K, m, n):
    K = _as_float_array(name, K)
    if K.ndim == 1:
        K = K.reshape(1, -1)
    if K.shape != (m, n):
        raise ShapeError(f"{name} must have shape (m, n) = ({m}, {n}), got {np.shape(K)}")
    return K


def _system(F, G, H, tb, D=None):
    if tb.kind == "continuous":
        return StateSpace(F, G, H, D)
    return DiscreteStateSpace(F, G, H, D, form=tb)


def _shift_matrix(F, tb):
    """``F`` of the shift form: ``F`` itself, or ``I + Ts Fδ``."""
    if tb.kind == "delta":
        return np.eye(F.shape[0]) + tb.Ts * F
    return F
