"""Reading python-control and :mod:`scipy.signal` systems (private).

Plain matrices and coefficient arrays out, no lqgltr model classes in: the model
modules (:mod:`lqgltr.lti`, :mod:`lqgltr.armax`) build their objects from what these
functions return, and :mod:`lqgltr.interop` dispatches to those classes, so the
imports run one way only.

python-control is an optional dependency (``pip install lqgltr[control]``); it is
imported only when a ``*_control`` conversion is called.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ._validate import _positive_scalar
from .errors import InvalidParameterError, ShapeError


def control_module():
    """``import control``, with an installation hint when it is missing."""
    try:
        import control
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise ImportError(
            "python-control is needed for this conversion but is not installed; "
            "install it with `pip install control` (or `pip install lqgltr[control]`)"
        ) from exc
    return control


def control_dt(sys, Ts):
    """Sampling period of a python-control system, or 0.0 for continuous time.

    ``Ts`` is needed only when ``sys.dt is True`` (discrete, period unspecified) and must
    agree with ``sys.dt`` otherwise.
    """
    if Ts is not None:
        Ts = _positive_scalar("Ts", Ts)  # a real number > 0: not '0.5', True, [0.5] or 10**400
    dt = sys.dt
    if dt is None or dt is False or (not isinstance(dt, bool) and dt == 0):
        if Ts is not None:
            raise InvalidParameterError(
                "Ts was given but the python-control system is continuous (dt = 0)"
            )
        return 0.0
    if dt is True:
        if Ts is None:
            raise InvalidParameterError(
                "the python-control system is discrete with an unspecified sampling "
                "period (dt=True); pass Ts=..."
            )
        return Ts
    dt = _positive_scalar("dt", dt)
    if Ts is not None and Ts != dt:
        raise InvalidParameterError(f"Ts = {Ts} disagrees with the system's dt = {dt}")
    return dt


def _control_as(sys, kind, expected):
    """``sys`` as a python-control ``StateSpace`` (``kind="ss"``) or ``TransferFunction``
    (``kind="tf"``), converted from the other of the two; anything else raises
    :class:`~lqgltr.errors.InvalidParameterError` "expected {expected}, got {type}"."""
    ct = control_module()
    if kind == "ss":
        target, other, convert = ct.StateSpace, ct.TransferFunction, ct.tf2ss
    else:
        target, other, convert = ct.TransferFunction, ct.StateSpace, ct.ss2tf
    if isinstance(sys, other):
        sys = convert(sys)
    if not isinstance(sys, target):
        raise InvalidParameterError(f"expected {expected}, got {type(sys).__name__}")
    return sys


def control_matrices(sys, Ts=None):
    """``(A, B, C, D, dt)`` of a ``control.StateSpace`` or ``control.TransferFunction``
    (``dt = 0.0`` for continuous time)."""
    sys = _control_as(sys, "ss", "a control.StateSpace or control.TransferFunction")
    dt = control_dt(sys, Ts)
    A, B, C, D = (np.asarray(x, dtype=float) for x in (sys.A, sys.B, sys.C, sys.D))
    if A.shape[0] == 0:
        raise ShapeError("the python-control system has no states (a static gain)")
    return A, B, C, D, dt


def scipy_matrices(sys):
    """``(A, B, C, D, dt)`` of a :class:`scipy.signal.lti` / ``dlti`` in any
    representation (``dt = 0.0`` for ``lti``)."""
    import scipy.signal as sig

    if not isinstance(sys, (sig.lti, sig.dlti)):
        raise InvalidParameterError(
            f"expected a scipy.signal.lti or dlti system, got {type(sys).__name__}"
        )
    ss = sys.to_ss()
    A, B, C, D = (np.asarray(x, dtype=float) for x in (ss.A, ss.B, ss.C, ss.D))
    if A.size == 0:
        raise ShapeError("the scipy system has no states (a static gain)")
    dt = _positive_scalar("dt", sys.dt) if isinstance(sys, sig.dlti) else 0.0
    return A, B, C, D, dt


def control_siso_tf(sys, Ts=None):
    """``(num, den, dt)`` of a discrete SISO python-control system (coefficients in
    descending powers of ``z``)."""
    sys = _control_as(sys, "tf", "a control.TransferFunction")
    if sys.ninputs != 1 or sys.noutputs != 1:
        raise ShapeError(
            f"ARMAX is SISO; the system has {sys.noutputs} outputs and {sys.ninputs} inputs"
        )
    dt = control_dt(sys, Ts)
    if dt == 0.0:
        raise InvalidParameterError(
            "the python-control system is continuous; use ARMAX.from_continuous(num, den, Ts)"
        )
    return np.asarray(sys.num[0][0], dtype=float), np.asarray(sys.den[0][0], dtype=float), dt


def scipy_siso_tf(sys):
    """``(num, den, dt)`` of a discrete SISO :class:`scipy.signal.dlti`."""
    import scipy.signal as sig

    if isinstance(sys, sig.lti):
        raise InvalidParameterError(
            "the scipy system is continuous; use ARMAX.from_continuous(num, den, Ts)"
        )
    if not isinstance(sys, sig.dlti):
        raise InvalidParameterError(f"expected a scipy.signal.dlti, got {type(sys).__name__}")
    tf = sys.to_tf()
    num = np.asarray(tf.num, dtype=float)
    if num.ndim > 1 and num.shape[0] != 1:
        raise ShapeError("ARMAX is SISO; the scipy system has several outputs")
    return num, np.asarray(tf.den, dtype=float), _positive_scalar("dt", sys.dt)


def foreign_kind(obj: Any) -> str:
    """``"control"`` for a python-control LTI system, ``"scipy"`` for a scipy.signal
    ``lti``/``dlti``, ``""`` otherwise (by the object's class, without importing either)."""
    for cls in type(obj).__mro__:
        mod = getattr(cls, "__module__", "") or ""
        if mod == "control" or mod.startswith("control."):
            return "control" if hasattr(obj, "dt") else ""
        if mod.startswith("scipy.signal"):
            return "scipy" if cls.__name__ in ("lti", "dlti", "LinearTimeInvariant") or hasattr(obj, "dt") else ""
    return ""

