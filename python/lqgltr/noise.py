"""Continuous plants with physical noise, sampled exactly: the same plant at any ``Ts``.

The ARX plants of the paper's study carry white equation noise of a fixed variance per
sample. Sampled faster, that is ever stronger noise in continuous time: at ``Ts = 0.005``
the paper's plant (41) with ``σ² = 0.1`` per sample has an open-loop output variance of
2.7e8 against 0.43 at ``Ts = 0.5``. A :class:`NoisyPlant` states the noise where it
physically is:

- process noise ``w``, white in continuous time with intensity (spectral density) ``W``,
  entering through its own matrix ``E``: ``ẋ = A x + B u + E w``;
- measurement noise ``v`` on the sampled output, ``y[k] = C x(k Ts) + v[k]``, given as a
  spectral density ``V`` (the per-sample variance of white noise averaged over one
  period, ``V / Ts``, as an integrate-and-dump sampler sees it) or as a per-sample
  variance ``measurement_variance`` (a sensor whose noise does not depend on ``Ts``).

:meth:`NoisyPlant.sample` gives the exact discrete model at ``Ts``: the ZOH of
``(A, B)``, the per-sample process-noise covariance by Van Loan's method
(``Qd = ∫₀^Ts e^{Aτ} E W Eᵀ e^{Aᵀτ} dτ``, C. F. Van Loan, "Computing integrals involving
the matrix exponential", IEEE TAC 23(3), 1978), and from them the steady-state Kalman
predictor's innovation form (the paper's (38)-(39) for a state-space plant):
``x̂[k+1] = F x̂ + G u + K e``, ``y = H x̂ + e``, ``e ~ N(0, S)``, whose output has the
same distribution as the physical plant's in steady state. That is what
:func:`lqgltr.simulate`, :func:`lqgltr.monte_carlo` and :func:`lqgltr.sweep` run when
given a :class:`NoisyPlant`: one physical plant, any sampling period.

The state's stationary covariance (``A P + P Aᵀ + E W Eᵀ = 0``) does not depend on
``Ts``; :meth:`NoisyPlant.output_variance` adds the per-sample measurement variance.
"""

from __future__ import annotations

from typing import Any, Optional

import numpy as np
import scipy.linalg as sl
from numpy.typing import ArrayLike

from ._validate import _as_float_array, _positive_scalar
from .errors import InvalidParameterError, ShapeError
from .lti import DiscreteStateSpace, StateSpace, zoh

__all__ = ["NoisyPlant", "van_loan"]


def van_loan(A: ArrayLike, Q: ArrayLike, Ts: float) -> np.ndarray:
    """``∫₀^Ts e^{Aτ} Q e^{Aᵀτ} dτ``: the covariance that white noise of intensity ``Q``
    (``E W Eᵀ``) adds to ``ẋ = A x`` over one sampling period, by Van Loan's method (one
    matrix exponential of ``[[-A, Q], [0, Aᵀ]] Ts``; symmetrised).

    Parameters
    ----------
    A : (n, n) array_like
    Q : (n, n) array_like
        Symmetric positive semidefinite intensity.
    Ts : float
        Sampling period ``> 0``.

    Returns
    -------
    (n, n) ndarray
    """
    A = _as_float_array("A", A)
    Q = _as_float_array("Q", Q)
    n = A.shape[0] if A.ndim == 2 else -1
    if A.shape != (n, n) or Q.shape != (n, n):
        raise ShapeError(f"A and Q must be square of one size, got {A.shape} and {Q.shape}")
    Ts = _positive_scalar("Ts", Ts)
    M = np.zeros((2 * n, 2 * n))
    M[:n, :n] = -A
    M[:n, n:] = Q
    M[n:, n:] = A.T
    E = sl.expm(M * Ts)
    Fd = E[n:, n:].T  # e^{A Ts}
    Qd = Fd @ E[:n, n:]
    return 0.5 * (Qd + Qd.T)


class NoisyPlant:
    """A continuous plant with its noise: ``ẋ = A x + B u + E w``, ``y[k] = C x(kTs) + v[k]``.

    Parameters
    ----------
    A : (n, n) array_like
    B : (n, m) array_like
        Input matrix (1-D → column).
    C : (p, n) array_like
        Output matrix (1-D → row).
    W : (q, q) array_like or float
        Intensity (spectral density) of the continuous white process noise ``w``;
        symmetric positive semidefinite.
    E : (n, q) array_like, optional
        The matrix through which ``w`` enters; default ``B`` (a disturbance at the plant
        input).
    V : (p, p) array_like or float, optional
        Spectral density of the measurement noise: per-sample covariance ``V / Ts``.
    measurement_variance : (p, p) array_like or float, optional
        Per-sample covariance of the measurement noise, the same at every ``Ts``.
        Exactly one of ``V`` and ``measurement_variance`` is given; it must be positive
        definite (the innovation form needs ``S > 0``).

    Raises
    ------
    ShapeError, NonFiniteError, InvalidParameterError
        Inconsistent shapes, NaN/inf, an indefinite ``W`` or a measurement covariance
        that is not positive definite, both or neither of ``V`` and
        ``measurement_variance``.

    Examples
    --------
    The paper's plant ``(s+5)/((s+1)(s+2)(s+3))`` with a unit-intensity input
    disturbance and a sensor of per-sample variance 0.01, run at two rates:

    >>> import lqgltr
    >>> G = lqgltr.StateSpace.from_transfer_function([1, 5], [1, 6, 11, 6])
    >>> plant = lqgltr.NoisyPlant(G.A, G.B, G.C, W=1.0, measurement_variance=0.01)
    >>> slow = lqgltr.simulate(plant, Ts=0.5, N=2000, form="delta")
    >>> fast = lqgltr.simulate(plant, Ts=0.01, N=100_000, form="delta")
    """

    def __init__(self, A: ArrayLike, B: ArrayLike, C: ArrayLike, *, W: ArrayLike, E: Optional[ArrayLike] = None,
                 V: Optional[ArrayLike] = None, measurement_variance: Optional[ArrayLike] = None) -> None:
        ss = StateSpace(A, B, C)
        n, p = ss.nstates, ss.noutputs
        Em = ss.B if E is None else _as_float_array("E", E)
        if Em.ndim == 1:
            Em = Em.reshape(-1, 1)
        if Em.ndim != 2 or Em.shape[0] != n:
            raise ShapeError(f"E must have n = {n} rows, got shape {Em.shape}")
        q = Em.shape[1]
        Wm = _square("W", W, q)
        if np.min(np.linalg.eigvalsh(Wm), initial=0.0) < -1e-12 * max(1.0, float(np.abs(Wm).max())):
            raise InvalidParameterError("W must be positive semidefinite (a noise intensity)")
        if (V is None) == (measurement_variance is None):
            raise InvalidParameterError(
                "give exactly one of V (the measurement noise's spectral density, per-sample variance V/Ts) "
                "and measurement_variance (per sample, the same at every Ts)")
        name, R = ("V", V) if V is not None else ("measurement_variance", measurement_variance)
        Rm = _square(name, R, p)
        if np.min(np.linalg.eigvalsh(Rm)) <= 0:
            raise InvalidParameterError(f"{name} must be positive definite: the innovation form needs noise on "
                                        "every output")
        self._ss, self._E, self._W = ss, Em, Wm
        self._V = Rm if V is not None else None
        self._Rk = Rm if V is None else None

    A = property(lambda self: self._ss.A, doc="(n, n) state matrix.")
    B = property(lambda self: self._ss.B, doc="(n, m) input matrix.")
    C = property(lambda self: self._ss.C, doc="(p, n) output matrix.")
    E = property(lambda self: self._E, doc="(n, q) process-noise input matrix.")
    W = property(lambda self: self._W, doc="(q, q) process-noise intensity.")
    V = property(lambda self: self._V, doc="(p, p) measurement-noise spectral density, or None.")
    shape = property(lambda self: self._ss.shape, doc="``(p, m)``: outputs, inputs.")
    ninputs = property(lambda self: self._ss.ninputs, doc="Number of inputs m.")
    noutputs = property(lambda self: self._ss.noutputs, doc="Number of outputs p.")
    nstates = property(lambda self: self._ss.nstates, doc="Number of states n.")

    def __repr__(self) -> str:
        meas = "V" if self._V is not None else "measurement_variance"
        return f"NoisyPlant(n={self.nstates}, m={self.ninputs}, p={self.noutputs}, {meas})"

    @property
    def state_space(self) -> StateSpace:
        """The noise-free plant ``(A, B, C)``."""
        return self._ss

    def measurement_covariance(self, Ts: float) -> np.ndarray:
        """Per-sample covariance of ``v`` at ``Ts``: ``V / Ts``, or ``measurement_variance``."""
        Ts = _positive_scalar("Ts", Ts)
        if self._V is not None:
            return self._V / Ts
        assert self._Rk is not None  # one of the two is given (checked in __init__)
        return self._Rk.copy()

    def process_noise_covariance(self, Ts: float) -> np.ndarray:
        """Per-sample covariance of the sampled process noise at ``Ts`` (:func:`van_loan`
        of ``E W Eᵀ``)."""
        return van_loan(self.A, self._E @ self._W @ self._E.T, Ts)

    def state_covariance(self) -> np.ndarray:
        """The open-loop stationary covariance of ``x``, ``A P + P Aᵀ + E W Eᵀ = 0``
        (the same at every ``Ts``).

        Raises
        ------
        InvalidParameterError
            If ``A`` is not Hurwitz (no stationary covariance).
        """
        if not self._ss.is_stable():
            raise InvalidParameterError("the plant is not stable: its state has no stationary covariance")
        Q = self._E @ self._W @ self._E.T
        P = sl.solve_continuous_lyapunov(self.A, -Q)
        return 0.5 * (P + P.T)

    def output_variance(self, Ts: float) -> np.ndarray:
        """The open-loop stationary covariance of the sampled ``y`` at ``Ts``:
        ``C P Cᵀ`` (:meth:`state_covariance`) plus the per-sample measurement covariance."""
        return self.C @ self.state_covariance() @ self.C.T + self.measurement_covariance(Ts)

    def sample(self, Ts: float) -> tuple[DiscreteStateSpace, np.ndarray]:
        """The exact discrete model at ``Ts`` in innovation form.

        Returns
        -------
        model : DiscreteStateSpace
            Shift form ``x̂[k+1] = F x̂ + G u + K e``, ``y = H x̂ + e``: ``(F, G)`` the ZOH of
            ``(A, B)``, ``H = C``, ``K`` the steady-state Kalman predictor gain
            ``F P Hᵀ S⁻¹`` for the process-noise covariance :meth:`process_noise_covariance`
            and the measurement covariance :meth:`measurement_covariance`.
        S : (p, p) ndarray
            The innovation covariance ``H P Hᵀ + R``, ``P`` the DARE's solution.

        Raises
        ------
        InvalidParameterError
            If the DARE has no stabilising solution (``(F, H)`` not detectable).
        """
        F, G = zoh(self.A, self.B, Ts)
        H = self.C
        Qd = self.process_noise_covariance(Ts)
        R = self.measurement_covariance(Ts)
        try:
            P = sl.solve_discrete_are(F.T, H.T, Qd, R)
        except (np.linalg.LinAlgError, ValueError) as e:
            raise InvalidParameterError(f"no steady-state Kalman predictor at Ts = {Ts}: {e}") from None
        P = 0.5 * (P + P.T)
        S = H @ P @ H.T + R
        S = 0.5 * (S + S.T)
        K = F @ P @ H.T @ np.linalg.inv(S)
        return DiscreteStateSpace(F, G, H, Ts=Ts, K=K), S


    def _sampled(self, Ts: float, sigma2: Any) -> tuple[DiscreteStateSpace, np.ndarray]:
        """:meth:`sample` for a run (which takes no other noise)."""
        if sigma2 is not None:
            raise InvalidParameterError("a NoisyPlant carries its noise (W, V or measurement_variance); "
                                        "sigma2 is not taken")
        return self.sample(Ts)


def _square(name: str, v: Any, k: int) -> np.ndarray:
    """A scalar (``k = 1``, or ``v I``) or a ``(k, k)`` symmetric matrix."""
    a = _as_float_array(name, v)
    if a.ndim == 0:
        return float(a) * np.eye(k)
    if a.shape != (k, k):
        raise ShapeError(f"{name} must be a scalar or ({k}, {k}), got shape {a.shape}")
    if not np.allclose(a, a.T, rtol=1e-12, atol=0.0):
        raise InvalidParameterError(f"{name} must be symmetric")
    return 0.5 * (a + a.T)
