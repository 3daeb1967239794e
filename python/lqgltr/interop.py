"""Conversions to and from python-control and :mod:`scipy.signal`, as functions.

Each function picks the lqgltr class from the foreign object (continuous or discrete)
and calls that class's ``from_control`` / ``to_control`` / ``from_scipy`` /
``to_scipy``, where the conversion itself is written.  python-control is an optional
dependency (``pip install lqgltr[control]``); it is imported only when one of the
``*_control`` functions is called.

Time bases are carried over: a continuous object maps to ``dt = 0``, a
shift-form discrete object to ``dt = Ts``; a delta-form object is converted to
shift form first (python-control and scipy know only the shift operator).  An
ARMAX model maps to the transfer function ``B(q⁻¹)/A(q⁻¹)``; since both
coefficient arrays have the same length ``n + 1``, they are also the
descending-power coefficients in ``z`` that python-control and scipy use.

:func:`adaptive_controller_to_control` wraps an :class:`lqgltr.AdaptiveController` as a
discrete-time ``control.NonlinearIOSystem`` whose state vector is the controller's
complete state (:meth:`lqgltr.AdaptiveController.get_state`).
"""

from __future__ import annotations

from typing import Any, Optional, Union

from numpy.typing import ArrayLike

from . import _control_system, _external
from .armax import ARMAX
from .errors import InvalidParameterError
from .lti import DiscreteStateSpace, StateSpace

__all__ = [
    "to_control",
    "from_control",
    "to_scipy",
    "from_scipy",
    "armax_to_control",
    "armax_from_control",
    "armax_to_scipy",
    "armax_from_scipy",
    "adaptive_controller_to_control",
    "as_model",
]

_CLASSES = (StateSpace, DiscreteStateSpace, ARMAX)


def to_control(sys: Union[StateSpace, DiscreteStateSpace]) -> Any:
    """:class:`StateSpace` / :class:`DiscreteStateSpace` / :class:`ARMAX` → python-control.

    Returns
    -------
    control.StateSpace or control.TransferFunction
        ``dt = 0`` for continuous, ``dt = Ts`` for discrete (delta form is converted to
        shift form first); ``B/A`` for an ARMAX model.  The innovation gain ``K`` is not
        carried (python-control has no slot for it).
    """
    if not isinstance(sys, _CLASSES):
        raise InvalidParameterError(f"cannot convert {type(sys).__name__} to python-control")
    return sys.to_control()


def from_control(sys: Any, Ts: Optional[float] = None) -> Union[StateSpace, DiscreteStateSpace]:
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
    dt = _external.control_dt(sys, Ts) if hasattr(sys, "dt") else None
    if dt == 0.0:
        return StateSpace.from_control(sys)
    return DiscreteStateSpace.from_control(sys, Ts=Ts)


def to_scipy(sys: Union[StateSpace, DiscreteStateSpace]) -> Any:
    """:class:`StateSpace` / :class:`DiscreteStateSpace` / :class:`ARMAX` → :mod:`scipy.signal`.

    Discrete systems get ``dt = Ts`` (delta form converted to shift first).
    """
    if not isinstance(sys, _CLASSES):
        raise InvalidParameterError(f"cannot convert {type(sys).__name__} to scipy.signal")
    return sys.to_scipy()


def from_scipy(sys: Any) -> Union[StateSpace, DiscreteStateSpace]:
    """:class:`scipy.signal.lti` / :class:`~scipy.signal.dlti` (any representation) → lqgltr.

    Returns
    -------
    StateSpace or DiscreteStateSpace
        Continuous for ``lti``, shift form with ``Ts = dt`` for ``dlti``.
    """
    import scipy.signal as sig

    if isinstance(sys, sig.dlti):
        return DiscreteStateSpace.from_scipy(sys)
    return StateSpace.from_scipy(sys)


def armax_to_control(model: ARMAX) -> Any:
    """:meth:`ARMAX.to_control`: ``B/A`` as ``control.TransferFunction``, ``dt = Ts``."""
    return model.to_control()


def armax_from_control(sys: Any, c: ArrayLike = (), sigma2: float = 0.1, Ts: Optional[float] = None) -> ARMAX:
    """:meth:`ARMAX.from_control`: a discrete SISO python-control system → ARMAX."""
    return ARMAX.from_control(sys, c=c, sigma2=sigma2, Ts=Ts)


def armax_to_scipy(model: ARMAX) -> Any:
    """:meth:`ARMAX.to_scipy`: ``B/A`` as a discrete :class:`scipy.signal.TransferFunction`."""
    return model.to_scipy()


def armax_from_scipy(sys: Any, c: ArrayLike = (), sigma2: float = 0.1) -> ARMAX:
    """:meth:`ARMAX.from_scipy`: a discrete SISO :class:`scipy.signal.dlti` → ARMAX."""
    return ARMAX.from_scipy(sys, c=c, sigma2=sigma2)


def adaptive_controller_to_control(ctl: Any, name: Optional[str] = None) -> Any:
    """An :class:`lqgltr.AdaptiveController` as a python-control discrete-time system.

    The system has inputs ``y`` (the measured output) and ``r`` (the set point), output
    ``u`` and ``dt = Ts``; for the ``p × p`` controller (``AdaptiveController(..., p=2)``)
    inputs ``y[0] … y[p-1]``, ``r[0] … r[p-1]`` and outputs ``u[0] … u[p-1]``. Its state
    vector is the controller's complete state
    (:meth:`~lqgltr.AdaptiveController.get_state`: estimate, U-D factors, filter,
    design, Riccati warm starts, probing generator, counters), so one sample of the
    system is one :meth:`~lqgltr.AdaptiveController.step` and the system drops into
    ``control.interconnect`` and ``control.input_output_response``. The output depends
    on ``y`` at the same sample (the filter-based law uses ``y[t]`` at once), which
    python-control resolves, since a plant is strictly proper.

    Parameters
    ----------
    ctl : lqgltr.AdaptiveController
        The controller; its configuration is that of the system, and its state at the
        time of the call is the natural initial state (``ctl.get_state()``).
    name : str, optional
        The system's name (python-control's default otherwise).

    Returns
    -------
    control.NonlinearIOSystem
        ``nstates = ctl.state_size``. Pass ``ctl.get_state()`` as its part of ``X0``.
        The update and output functions are pure functions of ``(x, y, r)``: they load
        ``x`` into a private copy of the controller, step it, and return the next state
        or ``u`` (the last evaluation is cached, as python-control evaluates the output
        several times per sample). ``ctl`` itself is not advanced.

    Raises
    ------
    lqgltr.InvalidParameterError
        ``ctl`` is not an :class:`lqgltr.AdaptiveController` (or its ``p × p`` form).
    ImportError
        python-control is not installed (``pip install lqgltr[control]``).

    Examples
    --------
    >>> import lqgltr
    >>> ctl = lqgltr.AdaptiveController(form="shift", Ts=0.5)
    >>> from lqgltr.interop import adaptive_controller_to_control
    >>> sys = adaptive_controller_to_control(ctl, name="ctl")
    >>> sys.ninputs, sys.noutputs, sys.dt
    (2, 1, 0.5)
    """
    return _control_system.controller_system(ctl, name)


def as_model(sys: Any) -> Any:
    """A python-control or scipy.signal system as the lqgltr model it converts to
    (:func:`from_control`, :func:`from_scipy`: continuous, or shift form with ``Ts = dt``);
    anything else is returned unchanged. The package's entry points that take a plant
    (``simulate``, ``monte_carlo``, ``sweep``, ``LQGProblem``, the LTR functions of
    :mod:`lqgltr.ltr` with ``recovery_for`` and ``feedback_loop``,
    ``MimoARMAX.from_state_space``, ``plots.recovery_panels``) call this at their
    boundary, so a user's ``ct.tf(...)`` or ``ct.ss(...)`` is taken as it is.

    Raises
    ------
    InvalidParameterError
        A python-control system with ``dt=True`` (discrete, period unspecified): the
        message names ``from_control(sys, Ts=...)``, which takes the period.
    """
    kind = _external.foreign_kind(sys)
    if kind == "control":
        if sys.dt is True:  # discrete, period unspecified: no Ts reaches this conversion
            raise InvalidParameterError(
                "the python-control system is discrete with an unspecified sampling period (dt=True): convert "
                "it with lqgltr.interop.from_control(sys, Ts=...), or give it its period (dt=Ts when it is made)")
        return from_control(sys)
    if kind == "scipy":
        return from_scipy(sys)
    return sys

