"""Conversions to and from python-control and :mod:`scipy.signal`.

python-control is an optional dependency (``pip install lqgltr[control]``); it
is imported only when one of the ``*_control`` functions is called.

Time bases are carried over: a continuous object maps to ``dt = 0``, a
shift-form discrete object to ``dt = Ts``; a delta-form object is converted to
shift form first (python-control and scipy know only the shift operator).  An
ARMAX model maps to the transfer function ``B(q⁻¹)/A(q⁻¹)``; since both
coefficient arrays have the same length ``n + 1``, they are also the
descending-power coefficients in ``z`` that python-control and scipy use.
"""

from __future__ import annotations

import numpy as np

from .errors import InvalidParameterError, ShapeError
from .models import ARMAX, DiscreteStateSpace, StateSpace, _positive_scalar

__all__ = [
    "to_control",
    "from_control",
    "to_scipy",
    "from_scipy",
    "armax_to_control",
    "armax_from_control",
    "armax_to_scipy",
    "armax_from_scipy",
]


def _control():
    try:
        import control
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise ImportError(
            "python-control is needed for this conversion but is not installed; "
            "install it with `pip install control` (or `pip install lqgltr[control]`)"
        ) from exc
    return control


def _dt_of_control(sys, Ts):
    """Sampling period of a python-control system, or 0.0 for continuous time."""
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
        return _positive_scalar("Ts", Ts)
    dt = float(dt)
    if Ts is not None and float(Ts) != dt:
        raise InvalidParameterError(f"Ts = {Ts} disagrees with the system's dt = {dt}")
    return _positive_scalar("dt", dt)


def to_control(sys):
    """:class:`StateSpace` / :class:`DiscreteStateSpace` → ``control.StateSpace``.

    Parameters
    ----------
    sys : StateSpace or DiscreteStateSpace

    Returns
    -------
    control.StateSpace
        ``dt = 0`` for continuous, ``dt = Ts`` for discrete (delta form is
        converted to shift form first).  The innovation gain ``K`` is not
        carried (python-control has no slot for it).
    """
    ct = _control()
    if isinstance(sys, StateSpace):
        return ct.ss(sys.A, sys.B, sys.C, sys.D, 0)
    if isinstance(sys, DiscreteStateSpace):
        s = sys.to_shift()
        return ct.ss(s.F, s.G, s.H, s.D, s.Ts)
    if isinstance(sys, ARMAX):
        return armax_to_control(sys)
    raise InvalidParameterError(f"cannot convert {type(sys).__name__} to python-control")


def from_control(sys, Ts=None):
    """``control.StateSpace`` / ``control.TransferFunction`` → lqgltr state space.

    Parameters
    ----------
    sys : control.StateSpace or control.TransferFunction
    Ts : float, optional
        Needed only when ``sys.dt is True`` (discrete, period unspecified).

    Returns
    -------
    StateSpace or DiscreteStateSpace
        Continuous if ``sys.dt == 0``, otherwise shift form with ``Ts = sys.dt``.

    Raises
    ------
    InvalidParameterError
        Not a python-control LTI system, or an unspecified/contradicting period.
    ShapeError
        A system with no states.
    """
    ct = _control()
    if isinstance(sys, ct.TransferFunction):
        sys = ct.tf2ss(sys)
    if not isinstance(sys, ct.StateSpace):
        raise InvalidParameterError(
            f"expected a control.StateSpace or control.TransferFunction, got {type(sys).__name__}"
        )
    dt = _dt_of_control(sys, Ts)
    A, B, C, D = (np.asarray(x, dtype=float) for x in (sys.A, sys.B, sys.C, sys.D))
    if A.shape[0] == 0:
        raise ShapeError("the python-control system has no states (a static gain)")
    if dt == 0.0:
        return StateSpace(A, B, C, D)
    return DiscreteStateSpace(A, B, C, D, Ts=dt, form="shift")


def to_scipy(sys):
    """:class:`StateSpace` / :class:`DiscreteStateSpace` → :class:`scipy.signal.StateSpace`.

    Discrete systems get ``dt = Ts`` (delta form converted to shift first).
    """
    import scipy.signal as sig

    if isinstance(sys, StateSpace):
        return sig.StateSpace(sys.A, sys.B, sys.C, sys.D)
    if isinstance(sys, DiscreteStateSpace):
        s = sys.to_shift()
        return sig.StateSpace(s.F, s.G, s.H, s.D, dt=s.Ts)
    if isinstance(sys, ARMAX):
        return armax_to_scipy(sys)
    raise InvalidParameterError(f"cannot convert {type(sys).__name__} to scipy.signal")


def from_scipy(sys):
    """:class:`scipy.signal.lti` / :class:`~scipy.signal.dlti` (any representation) → lqgltr.

    Returns
    -------
    StateSpace or DiscreteStateSpace
        Continuous for ``lti``, shift form with ``Ts = dt`` for ``dlti``.
    """
    import scipy.signal as sig

    if not isinstance(sys, (sig.lti, sig.dlti)):
        raise InvalidParameterError(
            f"expected a scipy.signal.lti or dlti system, got {type(sys).__name__}"
        )
    ss = sys.to_ss()
    A, B, C, D = (np.asarray(x, dtype=float) for x in (ss.A, ss.B, ss.C, ss.D))
    if A.size == 0:
        raise ShapeError("the scipy system has no states (a static gain)")
    if isinstance(sys, sig.dlti):
        return DiscreteStateSpace(A, B, C, D, Ts=_positive_scalar("dt", sys.dt), form="shift")
    return StateSpace(A, B, C, D)


def _armax_from_num_den(num, den, Ts, c, sigma2, source):
    num = np.atleast_1d(np.asarray(num, dtype=float).squeeze())
    den = np.atleast_1d(np.asarray(den, dtype=float).squeeze())
    nzd = np.flatnonzero(den)
    if nzd.size == 0:
        raise InvalidParameterError(f"the {source} transfer function has a zero denominator")
    if nzd[0] != 0:
        raise InvalidParameterError(
            f"the {source} denominator's leading coefficient is zero: {den.tolist()}"
        )
    nzn = np.flatnonzero(num)
    num = num[nzn[0]:] if nzn.size else np.zeros(1)
    N = den.size - 1
    if N < 1:
        raise ShapeError(f"the {source} transfer function has degree 0 (a static gain)")
    if num.size > N:
        raise InvalidParameterError(
            f"the {source} transfer function is not strictly proper (deg num = "
            f"{num.size - 1} >= deg den = {N}); the ARMAX model (37) has no direct term b0"
        )
    num = np.concatenate([np.zeros(N + 1 - num.size), num]) / den[0]
    den = den / den[0]
    return ARMAX(den[1:], num[1:], c, sigma2=sigma2, Ts=Ts)


def armax_to_control(model):
    """:class:`ARMAX` → ``control.TransferFunction`` ``B/A`` with ``dt = Ts``.

    Raises
    ------
    InvalidParameterError
        If the model has no ``Ts``.
    """
    ct = _control()
    Ts = model._need_Ts("to_control")
    num, den = model.transfer_function()
    return ct.tf(num, den, Ts)


def armax_from_control(sys, c=(), sigma2=0.1, Ts=None):
    """Discrete SISO ``control.TransferFunction`` (or StateSpace) → :class:`ARMAX` (ARX unless ``c``).

    The denominator is normalised to be monic (a pure rescaling of ``num`` and
    ``den``); the system must be strictly proper.
    """
    ct = _control()
    if isinstance(sys, ct.StateSpace):
        sys = ct.ss2tf(sys)
    if not isinstance(sys, ct.TransferFunction):
        raise InvalidParameterError(
            f"expected a control.TransferFunction, got {type(sys).__name__}"
        )
    if sys.ninputs != 1 or sys.noutputs != 1:
        raise ShapeError(
            f"ARMAX is SISO; the system has {sys.noutputs} outputs and {sys.ninputs} inputs"
        )
    dt = _dt_of_control(sys, Ts)
    if dt == 0.0:
        raise InvalidParameterError(
            "the python-control system is continuous; use ARMAX.from_continuous(num, den, Ts)"
        )
    num = np.asarray(sys.num[0][0], dtype=float)
    den = np.asarray(sys.den[0][0], dtype=float)
    return _armax_from_num_den(num, den, dt, c, sigma2, "python-control")


def armax_to_scipy(model):
    """:class:`ARMAX` → discrete :class:`scipy.signal.TransferFunction` ``B/A``, ``dt = Ts``."""
    import scipy.signal as sig

    Ts = model._need_Ts("to_scipy")
    num, den = model.transfer_function()
    nz = np.flatnonzero(num)
    num = num[nz[0]:] if nz.size else np.zeros(1)  # same B(z)/A(z); avoids BadCoefficients
    return sig.TransferFunction(num, den, dt=Ts)


def armax_from_scipy(sys, c=(), sigma2=0.1):
    """Discrete SISO :class:`scipy.signal.dlti` → :class:`ARMAX` (strictly proper)."""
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
    return _armax_from_num_den(num, tf.den, _positive_scalar("dt", sys.dt), c, sigma2, "scipy")
