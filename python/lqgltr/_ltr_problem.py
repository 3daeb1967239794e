"""One LQG/LTR design problem, :class:`LQGProblem` (:mod:`lqgltr.ltr`): the gains,
compensator, closed loop and recovery of one model, computed once each.
"""

from __future__ import annotations

from typing import Any, Optional, Union

import numpy as np
from numpy.typing import ArrayLike

from ._ltr_common import _MODELS, _delta_gains, _filter_gain_matrix, _shift_matrix
from ._ltr_gains import continuous_filter_gain, discrete_filter_gains, lq_gain, ltr_gain
from ._ltr_loop import compensator, feedback_loop
from ._ltr_recovery import RecoveryResult, recovery
from ._ltr_report import RecoveryReport, recovery_report
from ._validate import _nonneg_scalar
from .armax import ARMAX
from .errors import InvalidParameterError
from .lti import DiscreteStateSpace, StateSpace
from .margins import LoopMargins, loop_margins
from .riccati import KalmanGains

__all__ = ["LQGProblem"]


class LQGProblem:
    """One LQG/LTR design problem from which gains, compensator, loop and recovery follow.

    ``LQGProblem(sys, *, rho=0.0, Q=None, Kf=None, Sw=None, Sv=None, W=None, mu=1.0)``

    The plant's time base (shift, delta or continuous) and ``Ts`` come from ``sys``;
    every quantity below is computed on first use and kept.

    Parameters
    ----------
    sys : DiscreteStateSpace, StateSpace or ARMAX
        The (square) plant; an :class:`~lqgltr.ARMAX` model is taken in its innovation
        form (38)-(39).
    rho : float, optional
        Control weight.  ``0`` (default) is the cheap-control gain (12)/(24) (discrete
        forms only); ``> 0`` the LQ gain of :func:`lq_gain` with ``Q = HᵀH`` (or ``Q``)
        and ``R = ρI`` — required in continuous time (32)-(33).
    Q : (n, n) array_like, optional
        State weight of the LQ design instead of ``HᵀH``.
    Kf : (n, p) array_like, optional
        The filter gain in the plant's scaling (``Kf`` (8), ``Kfδ`` or ``K_f^c`` (36)).
        Otherwise it is designed from the noise:
    Sw, Sv : array_like, optional
        Discrete forms: process and measurement noise covariances of (1)-(2), for
        :func:`discrete_filter_gains`.
    W : (n, n) array_like, optional
        Continuous form: process-noise intensity ``LᵀL`` of (35), for
        :func:`continuous_filter_gain` with ``mu``.
    mu : float, optional
        Measurement-noise intensity of (35), default 1.

    Raises
    ------
    InvalidParameterError
        Neither ``Kf`` nor the noise of the plant's form is given, or noise of the
        other form is (``W`` for a discrete plant, ``Sw``/``Sv`` for a continuous one).

    Examples
    --------
    >>> import numpy as np, lqgltr
    >>> sys = lqgltr.DiscreteStateSpace([[0.5, 1.0], [-0.2, 0.3]], [[1.0], [0.5]],
    ...                                 [[1.0, 0.0]], Ts=0.1)
    >>> prob = lqgltr.LQGProblem(sys, Sw=np.eye(2), Sv=[[1.0]])
    >>> r = prob.recovery(np.geomspace(0.01, 30, 50))
    >>> bool(r.max_ratio < 1e-8)
    True
    """

    def __init__(self, sys: Any, *, rho: float = 0.0, Q: Optional[ArrayLike] = None, Kf: Optional[ArrayLike] = None,
                 Sw: Optional[ArrayLike] = None, Sv: Optional[ArrayLike] = None, W: Optional[ArrayLike] = None,
                 mu: float = 1.0) -> None:
        from .interop import as_model

        sys = as_model(sys)  # a python-control or scipy.signal system, converted once
        if not isinstance(sys, _MODELS):
            raise InvalidParameterError(
                f"sys must be an lqgltr StateSpace, DiscreteStateSpace or ARMAX (or a python-control / "
                f"scipy.signal system), got {type(sys).__module__}.{type(sys).__name__}"
            )
        if isinstance(sys, ARMAX):
            sys = sys.innovation_form()
        self.plant = sys
        self.timebase = sys.timebase
        self.rho = _nonneg_scalar("rho", rho)
        continuous = self.timebase.kind == "continuous"
        if continuous and self.rho == 0.0:
            raise InvalidParameterError(
                "rho = 0 has no finite gain in continuous time; give rho > 0 (eq. (32)-(33))"
            )
        if Q is not None and self.rho == 0.0:
            raise InvalidParameterError("Q weights the LQ design: give rho > 0 with it")
        if Kf is None:
            if continuous and W is None or not continuous and (Sw is None or Sv is None):
                need = "W (and mu)" if continuous else "Sw and Sv"
                raise InvalidParameterError(f"give the filter gain Kf or the noise: {need}")
        if continuous and (Sw is not None or Sv is not None):
            raise InvalidParameterError("Sw and Sv are the discrete forms' noise; give W and mu")
        if not continuous and W is not None:
            raise InvalidParameterError("W is the continuous form's noise; give Sw and Sv")
        self._Q, self._Kf, self._noise = Q, Kf, (Sw, Sv, W, mu)
        self._cache: dict[str, Any] = {}

    def _get(self, key, make):
        if key not in self._cache:
            self._cache[key] = make()
        return self._cache[key]

    @property
    def Kc(self) -> np.ndarray:
        """(m, n) control gain of ``u = Kc x̂``: (12)/(24) for ``rho = 0``, else LQ/(33)."""
        def make():
            if self.rho == 0.0:
                return ltr_gain(self.plant)
            return lq_gain(self.plant, self.rho, Q=self._Q).Kc
        return self._get("Kc", make)

    @property
    def filter_gains(self) -> KalmanGains:
        """:class:`~lqgltr.KalmanGains` in the plant's scaling (``P`` and ``S`` are
        ``None`` when ``Kf`` was given)."""
        def make() -> KalmanGains:
            sys: Any = self.plant  # StateSpace (A) or DiscreteStateSpace (F)
            tb = self.timebase
            if self._Kf is not None:
                n, p = sys.nstates, sys.noutputs
                Kf = _filter_gain_matrix("Kf", self._Kf, n, p)
                F = sys.A if tb.kind == "continuous" else sys.F
                if tb.kind == "continuous":
                    return KalmanGains(Kp=Kf, Kf=Kf, P=None, form="continuous")
                Kp = _shift_matrix(F, tb) @ Kf  # (4); after (22)
                if tb.kind == "delta":
                    return _delta_gains(Kp, Kf, None, None, F, tb.Ts)
                return KalmanGains(Kp=Kp, Kf=Kf, P=None)
            Sw, Sv, W, mu = self._noise
            if tb.kind == "continuous":
                return continuous_filter_gain(sys, W, mu)
            return discrete_filter_gains(sys, Sw, Sv)
        return self._get("filter", make)

    @property
    def Kf(self) -> np.ndarray:
        """(n, p) filter gain (8) / ``Kfδ`` / (36)."""
        return self.filter_gains.Kf

    def compensator(self, controller: str = "filter") -> Union[StateSpace, DiscreteStateSpace]:
        """The compensator ``u = -K y`` (:func:`compensator`)."""
        return compensator(self.plant, self.Kc, self.Kf, controller=controller)

    def closed_loop(self, controller: str = "filter") -> Union[StateSpace, DiscreteStateSpace]:
        """:func:`feedback_loop` of the plant and :meth:`compensator`."""
        return feedback_loop(self.plant, self.compensator(controller))

    def recovery(self, omega: ArrayLike, controller: str = "filter", warn: bool = True) -> RecoveryResult:
        """:func:`recovery` on the grid ``omega`` (rad/s) with this problem's gains."""
        return recovery(self.plant, self.Kf, omega, controller=controller, rho=self.rho,
                        Kc=self.Kc, warn=warn)

    def margins(self, controller: str = "filter", at: str = "input") -> LoopMargins:
        """Stability margins of the loop of the plant and :meth:`compensator`
        (:func:`lqgltr.loop_margins`).

        Parameters
        ----------
        controller : {"filter", "predictor"}
            The compensator (11)/(20) or (16).
        at : {"input", "output"}
            Break the loop at the plant input (``K G``) or output (``G K``, the loop that
            recovers the Kalman filter loop ``Φ``, (15)/(25)).
        """
        return loop_margins(self.plant, self.compensator(controller), at=at)

    def recovery_report(self, omega: Optional[ArrayLike] = None, controller: str = "filter") -> RecoveryReport:
        """How well this design recovers the Kalman filter loop ``Φ`` (14)/(19).

        Parameters
        ----------
        omega : (N,) array_like, optional
            Grid of the error figures, rad/s; by default log-spaced over the plant's
            natural frequencies (up to ``π/Ts`` for discrete plants).
        controller : {"filter", "predictor"}

        Returns
        -------
        RecoveryReport
            ``max_ω σ̄(Φ − G·K)`` and ``max_ω σ̄(Φ − G·K)/σ̄(Φ)`` ((15)/(25)), the margins of
            ``Φ`` and of ``G·K`` side by side, ``cond(HG)``, the plant zeros outside the
            stability region that block exact recovery, and a message; ``print(report)``
            shows it as a table.
        """
        return recovery_report(self, omega, controller=controller)

    def __repr__(self) -> str:
        return f"LQGProblem({self.plant!r}, rho={self.rho!r})"
