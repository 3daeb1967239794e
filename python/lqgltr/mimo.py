"""Square multivariable (MIMO) adaptive LQG/LTR — beyond the paper, within its theory.

The cheap-control gain (12) ``Kc = -(HG)⁻¹HF`` needs only a square, invertible ``HG``
and loop transfer recovery is a statement about loop singular values, so the whole
certainty-equivalence loop of :mod:`lqgltr.adaptive` carries over to ``p × p`` plants
(``docs/mimo.md`` is the full description):

* :class:`MimoARMAX` — ``A(q⁻¹) y = B(q⁻¹) u + C(q⁻¹) e`` with ``p × p`` coefficients
  (``A0 = I``), noise covariance ``Σe``; from coefficient matrices, from a discrete or
  continuous state space (ZOH), its innovation form (38)-(39) in block
  observer-canonical form and the shift ↔ delta map (42) for matrix polynomials;
* :class:`MimoEstimator` — RLS / RPLR / RPEM with a common regressor: one covariance of
  size ``d = p(na + nb + nc)`` for all outputs and a ``d × p`` parameter matrix
  (U-D factors, forgetting, trace bound), shift and delta form; for ``p = 1`` the SISO
  :class:`lqgltr.Estimator` bit for bit;
* :func:`simulate`, :func:`monte_carlo`, :class:`MimoAdaptiveController` — the adaptive
  loop in the shift, delta and continuous formulations; ``lqgltr.simulate``,
  ``lqgltr.monte_carlo`` and ``lqgltr.AdaptiveController(p=...)`` come here for a
  multivariable plant;
* :func:`recovery_of_model` — the LTR analysis (σ of ``Φ`` and ``G·K``) of a model, e.g.
  the estimate at the end of a run.

Parameter layout: the regression is ``y[t] = Θᵀ φ[t] + ε[t]`` with the lag-major regressor
``φ = [-y[t-1]; …; -y[t-na]; u[t-1]; …; u[t-nb]; ε̄[t-1]; …]`` and
``Θᵀ = [A1 … A_na | B1 … B_nb | C1 … C_nc]`` (``p × d``); arrays ``theta`` are ``Θ``,
shape ``(d, p)`` (column ``i``: the parameters of output ``i``).  In delta form the
blocks are ``α_k``, ``β_k``, ``γ_k`` (the estimator's parametrisation of (42), entry by
entry).

Safeguards are those of :mod:`lqgltr.adaptive` with one change: ``small_hg`` counts a
design refused because ``σ_min(HĜ) < hg_min`` *or* ``cond(HĜ) > max_cond`` (default
``1e4``), ``HĜ = B̂1`` (``Ts β̂1`` in delta form) — for ``p = 1`` exactly the SISO rule
``|b̂1| < hg_min``.  ``unstable_zero`` tests the transmission zeros, the roots of
``det B̂(z)``; ``saturated`` clips every channel to ``|u_i| ≤ u_max`` (one count per
sample).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Iterable, Optional, Union, cast

import numpy as np
import numpy.typing as npt
from numpy.typing import ArrayLike

from . import _core
from ._validate import (
    _as_float_array,
    _dense_guard,
    _finite_result,
    _index,
    _nonneg_scalar,
    _omega,
    _readonly,
    _real,
    _real_array,
    _seed_values,
    _tol,
    _window,
)
from .config import DEFAULTS, FIELDS, UNSET, UNSET_CONTROLLER_TS, LoopConfig, controller_config, given, run_config
from .errors import DivergenceError, InvalidParameterError, NonFiniteError, ShapeError, SingularMatrixError
from .lti import DiscreteStateSpace, StateSpace, _plant_ts
from .ltr import RecoveryResult, continuous_filter_gain, recovery
from .timebase import TimeBase

__all__ = [
    "MAX_CHANNELS",
    "MimoARMAX",
    "MimoAdaptiveController",
    "MimoEstimator",
    "MimoMonteCarloResult",
    "MimoSimulationResult",
    "is_mimo",
    "mimo_delta_to_shift",
    "mimo_shift_to_delta",
    "monte_carlo",
    "recovery_of_model",
    "simulate",
]

#: Most channels ``p`` the loop and the estimator accept.
MAX_CHANNELS = _core.MIMO_MAX_CHANNELS
#: Default bound on ``cond(HĜ)`` of the cheap-control design.
DEFAULT_MAX_COND = _core.MIMO_DEFAULT_MAX_COND


# ----------------------------------------------------------------------------
# matrix polynomials
# ----------------------------------------------------------------------------


def _coefs(name: str, x: Any, p: Optional[int] = None, *, allow_empty: bool = True) -> np.ndarray:
    """``(k, p, p)`` float64 coefficient matrices (``None`` or ``()``: none)."""
    if x is None or (isinstance(x, (tuple, list)) and len(x) == 0):
        if p is None:
            raise ShapeError(f"{name} must hold at least one p×p coefficient matrix")
        arr = np.zeros((0, p, p))
    else:
        arr = _as_float_array(name, x)
        if arr.ndim == 2 and arr.shape[0] == arr.shape[1]:
            arr = arr[None]
        if arr.ndim != 3 or arr.shape[1] != arr.shape[2]:
            raise ShapeError(f"{name} must be a (k, p, p) array of square coefficient matrices, got shape {arr.shape}")
        if p is not None and arr.shape[1] != p:
            raise ShapeError(f"{name} has {arr.shape[1]}×{arr.shape[2]} coefficients, the model is {p}×{p}")
    if arr.shape[1] == 0:
        raise ShapeError(f"{name} has 0×0 coefficient matrices")
    if not allow_empty and arr.shape[0] == 0:
        raise ShapeError(f"{name} must hold at least one coefficient matrix")
    return np.ascontiguousarray(arr)


def _pad(m: np.ndarray, n: int) -> np.ndarray:
    out = np.zeros((n,) + m.shape[1:])
    out[: m.shape[0]] = m
    return out


def _check_ts(Ts: Any) -> float:
    if Ts is None:
        raise InvalidParameterError("Ts is required for the delta parametrisation")
    return _real("Ts", Ts)


def _sigma(name: str, S: Any, p: int) -> np.ndarray:
    """A noise covariance: a scalar ``σ²`` (``σ² I``) or a ``(p, p)`` symmetric PSD matrix."""
    if np.ndim(S) == 0:
        return _nonneg_scalar(name, S) * np.eye(p)
    S = _as_float_array(name, S)
    if S.shape != (p, p):
        raise ShapeError(f"{name} must be a scalar or a ({p}, {p}) matrix, got shape {S.shape}")
    if not np.allclose(S, S.T, rtol=1e-12, atol=0):
        raise InvalidParameterError(f"{name} must be symmetric")
    if np.min(np.linalg.eigvalsh(0.5 * (S + S.T))) < -1e-12 * max(1.0, np.abs(S).max()):
        raise InvalidParameterError(f"{name} must be positive semi-definite")
    return S


def mimo_shift_to_delta(A: ArrayLike, B: ArrayLike, C: Optional[ArrayLike] = None,
                        Ts: Optional[float] = None) -> tuple[np.ndarray, ...]:
    """Shift-form matrix polynomials → delta parametrisation (42), the model conversion.

    With ``n = max(na, nb, nc)`` and every polynomial padded to ``n``, substitute
    ``q = 1 + Ts γ`` in ``A(q) = qⁿ I + A1 qⁿ⁻¹ + … + An`` (and ``C`` likewise),
    ``B(q) = B1 qⁿ⁻¹ + … + Bn``, and divide by ``Tsⁿ``: ``Aδ(γ) = γⁿ I + α1 γⁿ⁻¹ + …``,
    ``Bδ(γ) = β1 γⁿ⁻¹ + …``, ``Cδ(γ) = γⁿ I + γ1 γⁿ⁻¹ + …``.  ``q`` is a scalar, so each
    entry of the coefficient matrices maps as the scalar polynomial of
    :func:`lqgltr.shift_to_delta` does (same routine, entry by entry).

    Parameters
    ----------
    A, B, C : (k, p, p) array_like
        ``A1 …``, ``B1 …`` (at least one), ``C1 …`` (``None``: ``C = I``).
    Ts : float

    Returns
    -------
    alpha, beta, gamma : (n, p, p) ndarray each
    """
    B = _coefs("B", B, allow_empty=False)
    p = B.shape[1]
    A, C = _coefs("A", A, p), _coefs("C", C, p)
    Ts = _check_ts(Ts)
    n = max(A.shape[0], B.shape[0], C.shape[0])
    Ap, Bp, Cp = _pad(A, n), _pad(B, n), _pad(C, n)
    al, be, _ = _core.mimo_shift_to_delta(Ap.ravel().tolist(), Bp.ravel().tolist(), [], p, Ts)
    ga = _core.mimo_monic_to_delta(Cp.ravel().tolist(), p, Ts, False)
    shape = (n, p, p)
    out = tuple(np.asarray(v, dtype=float).reshape(shape) for v in (al, be, ga))
    _finite_maps(out, n, Ts)
    return out


def _finite_maps(arrays: Any, n: int, Ts: float) -> Any:
    """Raise :class:`NonFiniteError` when the map of (42) left float64 (``Ts**±n`` too large)."""
    why = f"Ts**±{n} with Ts = {Ts:g} is not representable; use a Ts nearer 1 or scale time"
    for name, v in zip(("alpha/A", "beta/B", "gamma/C"), arrays):
        _finite_result(name, v, why)


def mimo_delta_to_shift(alpha: ArrayLike, beta: ArrayLike, gamma: Optional[ArrayLike] = None,
                        Ts: Optional[float] = None) -> tuple[np.ndarray, ...]:
    """Inverse of :func:`mimo_shift_to_delta`: ``γ = (q - 1)/Ts`` entry by entry.

    Returns
    -------
    A, B, C : (n, p, p) ndarray each (``C`` zero for ``gamma=None``, i.e. ``C = I``).
    """
    alpha = _coefs("alpha", alpha, allow_empty=False)
    n, p = alpha.shape[0], alpha.shape[1]
    beta = _coefs("beta", beta, p)
    if beta.shape[0] != n:
        raise ShapeError(f"beta must have {n} coefficient matrices, like alpha, got {beta.shape[0]}")
    if gamma is not None:
        gamma = _coefs("gamma", gamma, p)
        if gamma.shape[0] != n:
            raise ShapeError(f"gamma must have {n} coefficient matrices, like alpha, got {gamma.shape[0]}")
    Ts = _check_ts(Ts)
    a, b, _ = _core.mimo_delta_to_shift(alpha.ravel().tolist(), beta.ravel().tolist(), [], p, Ts)
    c = np.zeros(n * p * p) if gamma is None else _core.mimo_monic_to_delta(gamma.ravel().tolist(), p, Ts, True)
    out = tuple(np.asarray(v, dtype=float).reshape(n, p, p) for v in (a, b, c))
    _finite_maps(out, n, Ts)
    return out


def _block_companion(M: np.ndarray) -> np.ndarray:
    """``[[-M1, I, 0, …], [-M2, 0, I, …], …, [-Mn, 0, …]]`` (``(n p, n p)``)."""
    n, p = M.shape[0], M.shape[1]
    F = np.zeros((n * p, n * p))
    for k in range(n):
        F[k * p:(k + 1) * p, :p] = -M[k]
        if k + 1 < n:
            F[k * p:(k + 1) * p, (k + 1) * p:(k + 2) * p] = np.eye(p)
    return F


def _stack(M: np.ndarray) -> np.ndarray:
    """``[M1; M2; …]`` as an ``(n p, p)`` matrix."""
    return M.reshape(-1, M.shape[2])


class MimoARMAX:
    """Multivariable ARMAX model ``A(q⁻¹) y[t] = B(q⁻¹) u[t] + C(q⁻¹) e[t]`` (37), ``p × p``.

    ``A(q⁻¹) = I + A1 q⁻¹ + … + A_na q⁻ⁿᵃ``, ``B(q⁻¹) = B1 q⁻¹ + … + B_nb q⁻ⁿᵇ``,
    ``C(q⁻¹) = I + C1 q⁻¹ + …``, ``e`` white with covariance ``Σe``; the order is
    ``n = max(na, nb, nc)`` (``docs/mimo.md``).

    Parameters
    ----------
    A : (na, p, p) array_like
        ``A1 … A_na`` (without ``A0 = I``); may be empty.
    B : (nb, p, p) array_like
        ``B1 … B_nb``, ``nb >= 1`` (strictly proper: no ``B0``).
    C : (nc, p, p) array_like, optional
        ``C1 … C_nc``; ``None`` (default): ARX.
    Sigma : float or (p, p) array_like
        ``Σe`` (a scalar means ``σ² I``), symmetric positive semi-definite; default 0.1.
    Ts : float, optional
        Sampling period, needed by the delta and state-space methods and by the loop.

    Raises
    ------
    ShapeError, NonFiniteError, InvalidParameterError
    """

    def __init__(self, A: ArrayLike, B: ArrayLike, C: Optional[ArrayLike] = None, Sigma: ArrayLike = 0.1,
                 Ts: Optional[float] = None) -> None:
        B = _coefs("B", B, allow_empty=False)
        p = B.shape[1]
        self._A, self._B, self._C = (_readonly(x) for x in (_coefs("A", A, p), B, _coefs("C", C, p)))
        self._Sigma = _readonly(_sigma("Sigma", Sigma, p))
        self._Ts = None if Ts is None else _positive_ts(Ts)

    A = property(lambda self: self._A, doc="(na, p, p) ``A1 … A_na``.")
    B = property(lambda self: self._B, doc="(nb, p, p) ``B1 … B_nb``.")
    C = property(lambda self: self._C, doc="(nc, p, p) ``C1 … C_nc``.")
    Sigma = property(lambda self: self._Sigma, doc="(p, p) noise covariance Σe.")
    Ts = property(lambda self: self._Ts, doc="Sampling period, or None.")
    p = property(lambda self: self._B.shape[1], doc="Number of channels (inputs = outputs).")
    na = property(lambda self: self._A.shape[0])
    nb = property(lambda self: self._B.shape[0])
    nc = property(lambda self: self._C.shape[0])
    timebase = property(lambda self: TimeBase.shift(self._Ts), doc="``TimeBase.shift(Ts)``.")

    @property
    def n(self) -> int:
        """Order ``max(na, nb, nc)``; the innovation form has ``n p`` states."""
        return max(self.na, self.nb, self.nc)

    def __repr__(self) -> str:
        return f"MimoARMAX(p={self.p}, na={self.na}, nb={self.nb}, nc={self.nc}, Ts={self._Ts!r})"

    def _need_Ts(self, what: str) -> float:
        if self._Ts is None:
            raise InvalidParameterError(f"{what} needs the sampling period: construct with Ts=...")
        return self._Ts

    # constructors ----------------------------------------------------------
    @classmethod
    def from_polynomials(cls, A: ArrayLike, B: ArrayLike, C: Optional[ArrayLike] = None, Sigma: ArrayLike = 0.1,
                         Ts: Optional[float] = None) -> MimoARMAX:
        """From full coefficient arrays ``(k+1, p, p)`` with ``A[0] = I``, ``B[0] = 0``,
        ``C[0] = I`` (checked exactly, nothing is normalised)."""
        A = _coefs("A", A, allow_empty=False)
        p = A.shape[1]
        B = _coefs("B", B, p, allow_empty=False)
        I = np.eye(p)
        if not np.array_equal(A[0], I):
            raise InvalidParameterError("A[0] must be the identity")
        if np.any(B[0] != 0):
            raise InvalidParameterError("B[0] must be zero (the model (37) has no direct feedthrough)")
        Cs = None
        if C is not None:
            C = _coefs("C", C, p, allow_empty=False)
            if not np.array_equal(C[0], I):
                raise InvalidParameterError("C[0] must be the identity")
            Cs = C[1:]
        return cls(A[1:], B[1:], Cs, Sigma=Sigma, Ts=Ts)

    @classmethod
    def from_delta(cls, alpha: ArrayLike, beta: ArrayLike, gamma: Optional[ArrayLike] = None,
                   Ts: Optional[float] = None, Sigma: ArrayLike = 0.1) -> MimoARMAX:
        """From the delta parametrisation (inverse of (42)), :func:`mimo_delta_to_shift`."""
        A, B, C = mimo_delta_to_shift(alpha, beta, gamma, Ts)
        return cls(A, B, None if gamma is None else C, Sigma=Sigma, Ts=Ts)

    @classmethod
    def from_state_space(cls, sys: Union[StateSpace, DiscreteStateSpace], Ts: Optional[float] = None,
                         Sigma: ArrayLike = 0.1, *, structure: str = "auto", noise: str = "arx") -> MimoARMAX:
        """A left matrix fraction ``A⁻¹B`` with the frequency response of a square state space.

        A continuous :class:`~lqgltr.StateSpace` is sampled by ZOH at ``Ts``; a
        :class:`~lqgltr.DiscreteStateSpace` is used in its shift form.  ``D`` must be 0.

        Parameters
        ----------
        sys : StateSpace or DiscreteStateSpace
            ``n`` states, ``p`` inputs and ``p`` outputs.
        Ts : float, optional
            Sampling period (required for a continuous ``sys``).
        Sigma : float or (p, p) array_like
            ``Σe`` of the result.
        structure : {"auto", "observability", "scalar"}
            ``"observability"``: ``A(q) = q^ν I + A1 q^(ν-1) + … + Aν`` of order
            ``ν = n/p`` from ``[Aν … A1] = -H F^ν O_ν⁻¹`` with the observability matrix
            ``O_ν = [H; HF; …; HF^(ν-1)]`` — the minimal left fraction when all
            observability indices equal ``ν`` (needs ``p`` to divide ``n`` and ``O_ν``
            invertible, with the 1-norm condition number ``‖O_ν‖₁ ‖O_ν⁻¹‖₁ < 1e10``; the
            generic case, e.g. the quadruple tank: ``n = 4``, ``p = 2``, ``ν = 2``).
            ``"scalar"``: ``A(q) = det(qI - F) I`` (order ``n``, always exists, not minimal
            for ``p > 1``).  ``"auto"``: ``"observability"`` when it exists, else
            ``"scalar"``.  Either way
            ``Bk = Σ_{i<k} A_i H F^(k-i-1) G`` (``A0 = I``) from the Markov parameters,
            and the transfer matrices agree exactly (up to rounding).
        noise : {"arx", "innovation", "measurement"}
            ``"arx"`` (default, as :meth:`lqgltr.ARMAX.from_continuous`): ``C = I``;
            ``"innovation"``: the noise model of ``x[t+1] = Fx + Gu + Ke``,
            ``y = Hx + e`` (``C(q) = A(q)(I + H(qI - F)⁻¹K)``, needs ``sys.K``);
            ``"measurement"``: white noise on the outputs, ``C = A``.

        Raises
        ------
        ShapeError
            Non-square system.
        InvalidParameterError
            ``D ≠ 0``, ``Ts`` missing, ``structure="observability"`` impossible,
            unknown option.
        """
        from .interop import as_model

        sys = as_model(sys)  # a python-control or scipy.signal system, converted once
        if not isinstance(sys, (StateSpace, DiscreteStateSpace)):
            raise InvalidParameterError(
                f"sys must be an lqgltr.StateSpace or DiscreteStateSpace, got {type(sys).__name__}"
            )
        if structure not in ("auto", "observability", "scalar"):
            raise InvalidParameterError(f"structure must be 'auto', 'observability' or 'scalar', got {structure!r}")
        if noise not in ("arx", "innovation", "measurement"):
            raise InvalidParameterError(f"noise must be 'arx', 'innovation' or 'measurement', got {noise!r}")
        if sys.ninputs != sys.noutputs:
            raise ShapeError(f"the system must be square (p inputs and p outputs), got {sys.noutputs}x{sys.ninputs}")
        if np.any(sys.D != 0):
            raise InvalidParameterError("the system must be strictly proper (D = 0)")
        if isinstance(sys, StateSpace):
            if Ts is None:
                raise InvalidParameterError("Ts is required to sample a continuous system")
            d = sys.to_discrete(Ts)
            K = None
        else:
            d = sys.to_shift()
            Ts = d.Ts if Ts is None else _positive_ts(Ts)
            if not np.isclose(Ts, d.Ts, rtol=1e-12, atol=0):
                raise InvalidParameterError(f"Ts = {Ts} differs from the system's sampling period {d.Ts}")
            K = d.K
        if noise == "innovation" and K is None:
            raise InvalidParameterError("noise='innovation' needs a discrete system with an innovation gain K")
        F, G, H = d.F, d.G, d.H
        nx, p = F.shape[0], H.shape[0]
        coefs = None
        if structure != "scalar" and nx % p == 0:
            frac = _core.observability_fraction(F, H)  # [Aν … A1] = -H F^ν O_ν⁻¹, and cond₁(O_ν)
            if frac is not None and frac[1] < 1e10:
                coefs = frac[0].reshape(-1, p, p)
        if coefs is None:
            if structure == "observability":
                raise InvalidParameterError(
                    "structure='observability' needs p to divide n and an invertible observability matrix O_ν"
                )
            a = _core.charpoly(F)
            coefs = np.array([a[k] * np.eye(p) for k in range(1, nx + 1)])
        acoef = np.ascontiguousarray(coefs.reshape(-1, p))

        def markov_poly(Gin: Any) -> Any:
            # M_k = Σ_{i<k} A_i H F^(k-i-1) Gin, k = 1 … n (A0 = I)
            return _core.markov_numerators(F, np.ascontiguousarray(Gin), H, acoef).reshape(-1, p, Gin.shape[1])

        B = markov_poly(G)
        if noise == "arx":
            C = None
        elif noise == "measurement":
            C = coefs
        else:
            C = coefs + markov_poly(K)
        return cls(coefs, B, C, Sigma=Sigma, Ts=Ts)

    # polynomials ---------------------------------------------------------------
    def polynomials(self, n: Optional[int] = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(A, B, C)`` as ``(n+1, p, p)`` arrays ``(I, A1, …)``, ``(0, B1, …)``, ``(I, C1, …)``."""
        n = self.n if n is None else _index("n", n)
        if n < self.n:
            raise InvalidParameterError(f"n must be >= {self.n}, got {n}")
        _dense_guard(f"{self.p}x{self.p} coefficient matrices of degree n = {n}", n + 1, self.p * self.p)
        I = np.eye(self.p)[None]
        return (np.concatenate([I, _pad(self._A, n)]), np.concatenate([0 * I, _pad(self._B, n)]),
                np.concatenate([I, _pad(self._C, n)]))

    def evalfr(self, z: ArrayLike) -> np.ndarray:
        """``A(z⁻¹)⁻¹ B(z⁻¹)`` at complex points ``z``: ``(N, p, p)``.

        Evaluated as ``Ã(z)⁻¹ B̃(z)`` with ``Ã(z) = zⁿ A(z⁻¹) = zⁿ I + A1 zⁿ⁻¹ + … + An``
        and ``B̃`` likewise (the factors ``z⁻ⁿ`` cancel), so ``z = 0`` is an ordinary point.

        Raises
        ------
        InvalidParameterError
            ``z`` not numeric.
        NonFiniteError
            NaN/inf points.
        SingularMatrixError
            A point at a pole (``Ã(z)`` singular).
        """
        try:
            z = np.atleast_1d(np.asarray(z, dtype=complex)).reshape(-1)
        except (TypeError, ValueError):
            raise InvalidParameterError(f"z must be complex numbers, got {z!r}") from None
        if not np.all(np.isfinite(z)):
            raise NonFiniteError("evaluation points must be finite")
        A, B, _ = self.polynomials()
        zp = z[:, None, None, None] ** np.arange(A.shape[0] - 1, -1, -1)[None, :, None, None]
        Az, Bz = (zp * A[None]).sum(axis=1), (zp * B[None]).sum(axis=1)
        try:
            return np.linalg.solve(Az, Bz)
        except np.linalg.LinAlgError:
            raise SingularMatrixError(
                "an evaluation point coincides with a pole (A(z^-1) is singular); the transfer matrix is infinite there"
            ) from None

    def freqresp(self, omega: ArrayLike) -> np.ndarray:
        """``A⁻¹B`` at ``z = exp(jωTs)``: ``(N, p, p)``, as :meth:`DiscreteStateSpace.freqresp`."""
        Ts = self._need_Ts("freqresp")
        return self.evalfr(np.exp(1j * _omega(omega) * Ts))

    def innovation_form(self) -> DiscreteStateSpace:
        """The innovation form (38)-(39) in block observer-canonical form (shift).

        ``x[t+1] = F x + G u + Kp e``, ``y = H x + e`` with ``n p`` states,
        ``F = [[-A1, I, 0, …], [-A2, 0, I, …], …, [-An, 0, …, 0]]``, ``G = [B1; …; Bn]``,
        ``Kp = [C1 - A1; …; Cn - An]``, ``H = [I 0 … 0]`` (for ``p = 1`` the paper's
        (38)-(39)); ``det(zI - F) = det(zⁿ A(z⁻¹))``.

        Returns
        -------
        DiscreteStateSpace
        """
        Ts = self._need_Ts("innovation_form")
        n, p = self.n, self.p
        A, B, C = _pad(self._A, n), _pad(self._B, n), _pad(self._C, n)
        H = np.eye(p, n * p)
        return DiscreteStateSpace(_block_companion(A), _stack(B), H, Ts=Ts, form="shift", K=_stack(C - A))

    def delta_parameters(self) -> tuple[np.ndarray, ...]:
        """``(alpha, beta, gamma)``, each ``(n, p, p)``: :func:`mimo_shift_to_delta`."""
        return mimo_shift_to_delta(self._A, self._B, self._C, self._need_Ts("delta_parameters"))

    def delta_form(self) -> DiscreteStateSpace:
        """The delta model in block observer-canonical form: ``Fδ`` with first block
        column ``-α``, ``Gδ = [β1; …]``, ``H = [I 0 …]``, ``Kδ = [γ1 - α1; …]``."""
        al, be, ga = self.delta_parameters()
        p, n = self.p, al.shape[0]
        return DiscreteStateSpace(_block_companion(al), _stack(be), np.eye(p, n * p), Ts=self._Ts, form="delta",
                                  K=_stack(ga - al))

    def continuous_model(self) -> StateSpace:
        """``delta_form().continuous_approximation()``: the model of the continuous design
        (32)-(36) (``Q = CᵀC``, ``LᵀL = k kᵀ``)."""
        return self.delta_form().continuous_approximation()

    def poles(self) -> np.ndarray:
        """Roots of ``det(zⁿ A(z⁻¹))`` (``n p`` of them, padded order)."""
        return self.innovation_form().poles()

    def zeros(self) -> np.ndarray:
        """Transmission zeros: roots of ``det(B1 zⁿ⁻¹ + … + Bn)`` (of the innovation form,
        so zeros at ``z = 0`` from padding and any pole-zero cancellation are included)."""
        return self.innovation_form().zeros()

    def is_stable(self, tol: float = 0.0) -> bool:
        return bool(np.all(np.abs(self.poles()) < 1.0 - _tol(tol)))

    def is_minimum_phase(self, tol: float = 0.0) -> bool:
        """All transmission zeros in ``|z| < 1 - tol``."""
        return bool(np.all(np.abs(self.zeros()) < 1.0 - _tol(tol)))

    def _core_plant(self) -> dict:
        return dict(p=self.p, a=self._A.ravel().tolist(), b=self._B.ravel().tolist(), c=self._C.ravel().tolist())


def _positive_ts(Ts: Any) -> float:
    v = _real("Ts", Ts)
    if not np.isfinite(v):
        from .errors import NonFiniteError
        raise NonFiniteError(f"Ts must be finite, got {v}")
    if v <= 0:
        raise InvalidParameterError(f"Ts must be > 0, got {v}")
    return v


# ----------------------------------------------------------------------------
# estimation
# ----------------------------------------------------------------------------


def _split_theta(theta: np.ndarray, p: int, na: int, nb: int, nc: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``Θ`` ``(d, p)`` → ``(A, B, C)`` as ``(k, p, p)`` arrays."""
    Tt = np.asarray(theta).T  # p × d
    blocks = lambda off, k: np.array([Tt[:, off + j * p: off + (j + 1) * p] for j in range(k)]).reshape(k, p, p)  # noqa: E731
    return blocks(0, na), blocks(na * p, nb), blocks((na + nb) * p, nc)


def _join_theta(A: np.ndarray, B: np.ndarray, C: np.ndarray) -> np.ndarray:
    """The inverse of :func:`_split_theta`."""
    return np.hstack([m for part in (A, B, C) for m in part]).T


class MimoEstimator(_core._MimoEstimator):
    """Common-regressor RLS / RPLR / RPEM for ``p`` outputs (``docs/mimo.md``).

    ``MimoEstimator(p, na, nb, nc=0, *, method="rls", form="shift", Ts=None,
    forgetting=1.0, P0=100.0, theta0=None, max_trace=None)``

    One covariance ``P`` (``d × d``, ``d = p(na + nb + nc)``, Bierman U-D factors) is shared
    by all outputs and ``Θ`` is ``d × p``: an update costs O(d² + dp).  Forgetting and the
    trace bound ``tr P ≤ max_trace`` (default ``1e4 tr P0``) as in
    :class:`lqgltr.Estimator`, which the ``p = 1`` case reproduces bit for bit.  RPEM
    filters every ``p``-block of the regressor by ``Ĉ⁻¹(q)`` (exact for ``Ĉ = c(q) I``) and
    keeps the zeros of ``det Ĉ(z)`` inside ``|z| < 0.99`` by halving (then dropping) a step.

    Parameters
    ----------
    p, na, nb, nc : int
    method : {"rls", "rplr", "rpem"}
    form : {"shift", "delta"} or lqgltr.TimeBase
    Ts : float
        Sampling period of the delta form.
    forgetting : float
    P0 : float or (d, d) array_like
    theta0 : (d, p) array_like, optional
    max_trace : float, optional

    Attributes
    ----------
    theta : (d, p) ndarray
    P : (d, d) ndarray
    n_skipped, n_projected : int
        Samples dropped (non-finite data, data above ``data_limit``, an overflowing
        update); RPEM steps shrunk or dropped.
    data_limit : float
        The largest ``|y_i|``, ``|u_i|`` an update takes, as
        ``lqgltr.Estimator.data_limit``: a dropped sample leaves the estimator as it
        was, and no value that would overflow a later regressor enters its history.
    """

    def __new__(cls, p: int, na: int, nb: int, nc: int = 0, *, method: str = "rls",
                form: Union[str, TimeBase] = "shift", Ts: Optional[float] = None, forgetting: float = 1.0,
                P0: Union[float, ArrayLike] = 100.0, theta0: Optional[ArrayLike] = None,
                max_trace: Optional[float] = None) -> MimoEstimator:
        p, na, nb, nc = _index("p", p), _index("na", na), _index("nb", nb), _index("nc", nc)
        if not 1 <= p <= MAX_CHANNELS:
            raise InvalidParameterError(f"p must be between 1 and {MAX_CHANNELS}, got {p}")
        if max(na, nb, nc) > _core.ESTIMATOR_MAX_ORDER:
            raise InvalidParameterError(f"orders must be <= {_core.ESTIMATOR_MAX_ORDER}")
        d = p * (na + nb + nc)
        if np.ndim(P0) == 0:
            P: Union[float, np.ndarray]
            v = _real("P0", P0)
            if not (np.isfinite(v) and v > 0):
                raise InvalidParameterError(f"P0 must be finite and > 0, got {v}")
            P = v  # P0 = v I: the core builds its factors directly, no d x d matrix
        else:
            P = _real_array("P0", P0, ndim=2)
        th = None if theta0 is None else _real_array("theta0", theta0, ndim=2)
        if th is not None and th.shape != (d, p):
            raise ShapeError(f"theta0 must have shape (d, p) = ({d}, {p}), got {th.shape}")
        return super().__new__(cls, p, na, nb, nc, method, form, None if Ts is None else _real("Ts", Ts),
                               _real("forgetting", forgetting), P, th,
                               None if max_trace is None else _real("max_trace", max_trace))

    def __reduce__(self) -> tuple:
        # pickling: a versioned blob of the complete Rust state (rust/src/state.rs, kind 2, the estimator of any p);
        # the restored estimator continues bit for bit
        return (_restore_mimo_estimator, (type(self), self._layout(), self._getstate()))

    def update(self, y: ArrayLike, u_prev: ArrayLike) -> np.ndarray:
        """One sample: ``y[t]`` and ``u[t-1]`` (length ``p``) → prediction errors ``ε[t]``."""
        return super().update(_vec("y", y, self.p), _vec("u_prev", u_prev, self.p))

    def run(self, y: ArrayLike, u: ArrayLike, u_before: Optional[ArrayLike] = None) -> np.ndarray:
        """Update over a record (``y``, ``u``: ``(N, p)``); returns ``Θ̂`` after each sample, ``(N, d, p)``."""
        y = _real_array("y", y, ndim=2)
        u = _real_array("u", u, ndim=2)
        if y.shape != u.shape or y.shape[1] != self.p:
            raise ShapeError(f"y and u must both have shape (N, {self.p}), got {y.shape} and {u.shape}")
        ub = np.zeros(self.p) if u_before is None else _vec("u_before", u_before, self.p)
        return super().run(y, u, ub.tolist())

    def set_theta(self, theta: ArrayLike) -> None:
        super().set_theta(_real_array("theta", theta, ndim=2))

    def model(self, Sigma: ArrayLike = 0.1, Ts: Optional[float] = None) -> MimoARMAX:
        """The current estimate as a shift-form :class:`MimoARMAX` (a delta estimate mapped back)."""
        A, B, C = self.shift_polynomials()
        return MimoARMAX(A, B, C if C.shape[0] else None, Sigma=Sigma, Ts=Ts)


def _vec(name: str, x: Any, p: int) -> np.ndarray:
    v = _real_array(name, x)
    if v.ndim == 0:
        v = v.reshape(1)
    if v.shape != (p,):
        raise ShapeError(f"{name} must have p = {p} entries, got shape {v.shape}")
    return v


# ----------------------------------------------------------------------------
# the loop
# ----------------------------------------------------------------------------


def is_mimo(plant: Any) -> bool:
    """Does ``plant`` go to the multivariable loop?  A :class:`MimoARMAX`, or a state
    space that is not ``1 × 1`` (a non-square one is refused there with a ShapeError)."""
    if isinstance(plant, MimoARMAX):
        return True
    if isinstance(plant, (StateSpace, DiscreteStateSpace)):
        return plant.shape != (1, 1)
    return False


def _plant_arg(plant: Any, Ts: Any, sigma2: Any) -> tuple[dict, Any, Any]:
    """(plant description for the core, noise covariance ``Σe`` as a flat list, p)."""
    if isinstance(plant, MimoARMAX):
        S = plant.Sigma if sigma2 is None else _sigma("sigma2", sigma2, plant.p)
        return plant._core_plant(), S.ravel().tolist(), plant.p
    if isinstance(plant, (StateSpace, DiscreteStateSpace)):
        if plant.ninputs != plant.noutputs:
            raise ShapeError(
                f"the adaptive loop drives square plants (p inputs and p outputs); this one is "
                f"{plant.noutputs}x{plant.ninputs}"
            )
        if np.any(plant.D != 0):
            raise InvalidParameterError("the plant must be strictly proper (D = 0): the loop measures y[t] before u[t]")
        if isinstance(plant, StateSpace):
            dss, K = plant.to_discrete(Ts, form="shift"), None
        else:
            dss = plant.to_shift()
            K = dss.K
        n, p = dss.nstates, dss.noutputs
        K = np.zeros((n, p)) if K is None else np.asarray(K, dtype=float).reshape(n, p)
        S = _sigma("sigma2", 0.1 if sigma2 is None else sigma2, p)
        d = dict(n=n, p=p, F=dss.F.ravel().tolist(), G=dss.G.ravel().tolist(), H=dss.H.ravel().tolist(),
                 K=K.ravel().tolist())
        return d, S.ravel().tolist(), p
    raise InvalidParameterError(
        "a multivariable plant must be an lqgltr.mimo.MimoARMAX, DiscreteStateSpace or StateSpace, "
        f"got {type(plant).__name__}"
    )


def _theta0(theta0: Any, p: int, cfg: LoopConfig) -> Optional[np.ndarray]:
    if theta0 is None:
        return None
    th = _real_array("theta0", theta0, ndim=2)
    d = p * (2 * cfg.order + cfg.nc) + int(cfg.offset)
    if th.shape != (d, p):
        raise ShapeError(f"theta0 must have shape (d, p) = ({d}, {p}) with d = p (2 order + nc) (+ 1 with the "
                         f"offset term), got {th.shape}")
    return th


def _channels(name: str, v: Any, N: int, p: int) -> Optional[np.ndarray]:
    """A set point or load disturbance of the ``p × p`` loop for the core: ``None``, ``p``
    values (the same at every sample) or an ``(N, p)`` array — from a number (every
    channel), ``p`` values, ``N × p`` values, or a callable of the 1-based sample index
    ``t`` returning a number or ``p`` values, evaluated at ``t = 1 … N``. NaN and the
    divergence bound are checked by the core."""
    if v is None:
        return None
    if callable(v):
        try:
            vals = [v(t) for t in range(1, N + 1)]
        except Exception as exc:  # the user's function: say which argument it was
            raise InvalidParameterError(f"{name}(t) raised {type(exc).__name__}: {exc}") from exc
        out = np.empty((N, p))
        for t, val in enumerate(vals, start=1):
            row = _real_array(f"{name}({t})", val)
            if row.ndim == 0:  # a number: every channel
                out[t - 1] = float(row)
            elif row.shape == (p,):
                out[t - 1] = row
            else:
                raise ShapeError(f"{name}(t) must return a number or p = {p} values, got shape {row.shape} at t = {t}")
        return out
    a = _real_array(name, v)
    if a.ndim == 0:
        return np.full(p, float(a))
    if a.shape == (p,):
        return a
    if a.shape == (N, p):
        return np.ascontiguousarray(a)
    raise ShapeError(f"{name} must be a number, p = {p} values or an (N, p) = ({N}, {p}) array, got shape {a.shape}")


def _max_cond(v: Any) -> float:
    return DEFAULT_MAX_COND if v is None else _real("max_cond", v)


@dataclass(frozen=True)
class MimoSimulationResult:
    """Outcome of :func:`simulate` for a ``p × p`` plant.

    Attributes
    ----------
    t : (K,) ndarray of int
        1-based sample index of each recorded sample.
    y, u : (K, p) ndarray
        Outputs and applied inputs.
    theta : (K, d, p) ndarray
        ``Θ̂`` after each recorded sample (module docs for the layout).
    var : (p,) ndarray
        Variance of each output over ``window`` (of ``y − r`` towards a set point or
        with the offset term).
    mean : (p,) ndarray
        Mean of each output (``y − r``) over ``window``.
    ms, ms_u : (p,) ndarray
        Mean squares of each output (``y − r``) / input over the run.
    safeguards : dict
    theta_final : (d, p) ndarray
    control_gain : (p, N) ndarray
        Final ``Kc`` acting on ``x̂[t|t]`` (continuous: ``Kc`` of (33)).
    filter_gain : (N, p) ndarray
        Final ``Kp`` / ``Kpδ`` / ``Kf`` (36).
    p : int
    config : LoopConfig
    max_cond : float
    """

    t: np.ndarray
    y: np.ndarray
    u: np.ndarray
    theta: np.ndarray
    var: np.ndarray
    mean: np.ndarray
    ms: np.ndarray
    ms_u: np.ndarray
    safeguards: dict
    theta_final: np.ndarray
    control_gain: np.ndarray
    filter_gain: np.ndarray
    window: tuple
    N: int
    p: int
    max_cond: float
    config: LoopConfig = field(repr=False)

    def model(self, Sigma: ArrayLike = 0.1) -> MimoARMAX:
        """The final estimate as a shift-form :class:`MimoARMAX` (delta estimates mapped
        back by the estimator's parametrisation of (42))."""
        c = self.config
        A, B, C = _split_theta(self.theta_final, self.p, c.order, c.order, c.nc)
        if c.form != "shift":
            a, b, g = _core.mimo_delta_to_shift(A.ravel().tolist(), B.ravel().tolist(), C.ravel().tolist(),
                                                self.p, cast(float, c.Ts))
            shp = lambda v, k: np.asarray(v, dtype=float).reshape(k, self.p, self.p)  # noqa: E731
            A, B, C = shp(a, c.order), shp(b, c.order), shp(g, c.nc)
        return MimoARMAX(A, B, C if c.nc else None, Sigma=Sigma, Ts=c.Ts)


def _config(config: Optional[LoopConfig], settings: dict, plant: Any = None) -> LoopConfig:
    """The :class:`LoopConfig` of a run on ``plant`` (:func:`lqgltr.config.run_config`) or,
    without a plant, of a controller (:func:`lqgltr.config.controller_config`): the
    settings given, replacing ``config``'s. The ``p × p`` loop takes its initial estimate
    as its own ``(d, p)`` argument ``theta0``."""
    settings = {k: v for k, v in settings.items() if k not in ("theta0", "r", "load")}
    cfg = controller_config(config, settings) if plant is None else run_config(config, settings, _plant_ts(plant))
    if cfg.theta0 is not None:
        raise InvalidParameterError(
            f"config: the multivariable loop (p > 1) takes theta0 of shape (d, p) as its own argument; got "
            f"config.theta0={cfg.theta0!r}"
        )
    return cfg


def simulate(
    plant: Any,
    form: Union[str, TimeBase] = UNSET.form,
    Ts: Optional[float] = UNSET.Ts,
    N: int = 300,
    order: int = UNSET.order,
    rho: Optional[float] = UNSET.rho,
    seed: int = 0,
    noise: Optional[np.ndarray] = None,
    theta0: Optional[np.ndarray] = None,
    P0: float = UNSET.P0,
    forgetting: float = UNSET.forgetting,
    *,
    config: Optional[LoopConfig] = None,
    method: str = UNSET.method,
    nc: int = UNSET.nc,
    mu: float = UNSET.mu,
    window: Optional[tuple[int, int]] = None,
    trajectories: bool = True,
    decimate: int = 1,
    u_max: Optional[float] = UNSET.u_max,
    hg_min: float = UNSET.hg_min,
    warmup: int = UNSET.warmup,
    excitation: float = UNSET.excitation,
    estimate: bool = UNSET.estimate,
    continuous_impl: str = UNSET.continuous_impl,
    nmp_rho: float = UNSET.nmp_rho,
    sigma2: Optional[Any] = None,
    substeps: int = 20,
    max_cond: Optional[float] = None,
    controller: str = UNSET.controller,
    offset: bool = UNSET.offset,
    r: Any = None,
    load: Any = None,
) -> MimoSimulationResult:
    """The adaptive LQG/LTR loop on a ``p × p`` plant for ``t = 1 … N`` (``lqgltr.simulate``
    comes here for a multivariable plant).

    The arguments are those of :func:`lqgltr.simulate` (``config`` and the settings that
    replace its fields among them), read for ``p`` channels:
    ``order`` is ``n = na = nb`` of the estimated matrix model (``n p`` states), ``theta0``
    is ``(d, p)`` (``d = p(2 order + nc)``, one more row with the offset term), ``noise``
    is ``(N, p)``, ``sigma2`` a scalar ``σ²`` (``σ² I``) or a ``(p, p)`` covariance
    overriding the plant's ``Σe`` (default ``0.1 I`` for state-space plants), ``u_max``
    clips every channel, ``controller="predictor"`` is the predictor-based law (16) on
    ``p`` channels, and ``offset=True`` estimates one constant per channel
    (``docs/tracking.md``).

    Parameters
    ----------
    plant : MimoARMAX, DiscreteStateSpace or StateSpace
        The true ``p × p`` system (a continuous one is sampled by ZOH at ``Ts`` with white
        measurement noise).
    config : LoopConfig, optional
        The loop's settings, as in :func:`lqgltr.simulate`, with ``theta0=None`` (the
        ``(d, p)`` initial estimate is the argument ``theta0``).
    max_cond : float, optional
        Bound on ``cond(HĜ)`` of the cheap-control design, and on ``cond(B̂(1))``
        towards a set point (default ``1e4``).
    r : float, (p,) or (N, p) array_like, or callable, optional
        Set point ``r[t]``: a number (every channel), ``p`` values, ``N × p`` values, or
        a function of the 1-based sample index ``t`` returning a number or ``p``
        values. The law acts on the deviation from the current model's steady state for
        ``y = r``; ``var``, ``mean`` and ``ms`` are then those of ``y − r``. Default:
        the regulator.
    load : float, (p,) or (N, p) array_like, or callable, optional
        Unmeasured load disturbance ``v[t]`` at the plant input (the plant gets
        ``u[t] + v[t]``), given like ``r``.
    substeps : int
        Unused: the hybrid simulation (``continuous_impl="hybrid"``) is SISO only.

    Returns
    -------
    MimoSimulationResult

    Raises
    ------
    ShapeError
        Non-square plant, ``theta0`` / ``noise`` of the wrong shape.
    InvalidParameterError, NonFiniteError
        As :func:`lqgltr.simulate`; ``continuous_impl="hybrid"``; a ``config`` with a
        ``theta0``; ``method="rpem"`` with the offset term.
    DivergenceError
        Some ``|y_i|`` or ``|u_i|`` exceeded 1e100 (``.result`` holds the run up to there).
    """
    del substeps
    cfg = _config(config, given(locals()), plant)
    pd, S, p = _plant_arg(plant, cfg.Ts, sigma2)
    th0 = _theta0(theta0, p, cfg)
    mc = _max_cond(max_cond)
    N = _index("N", N)
    win = _window(window, N)
    e = None
    if noise is not None:
        e = _real_array("noise", noise)
        if e.ndim == 1 and p == 1:
            e = e.reshape(-1, 1)
        if e.ndim != 2:
            raise ShapeError(f"noise must have shape (N, p) = ({N}, {p}), got {e.shape}")
    out = _core.mimo_simulate(pd, cfg, p, th0, mc, N, S, _index("seed", seed), e, win, bool(trajectories),
                              _index("decimate", decimate), _channels("r", r, N, p), _channels("load", load, N, p))
    result = MimoSimulationResult(
        t=np.asarray(out["t"], dtype=np.int64), y=out["y"], u=out["u"], theta=out["theta"], var=out["var"],
        mean=np.asarray(out["window_mean"], dtype=float), ms=out["ms"], ms_u=out["ms_u"],
        safeguards=dict(out["safeguards"]), theta_final=out["final_theta"], control_gain=out["control_gain"],
        filter_gain=out["filter_gain"], window=win, N=N, p=p, max_cond=mc, config=cfg)
    if out["diverged_at"] is not None:
        raise DivergenceError.of_run(int(out["diverged_at"]), N, result)
    return result


@dataclass(frozen=True)
class MimoMonteCarloResult:
    """Outcome of :func:`monte_carlo`: per-seed, per-channel arrays.

    Attributes
    ----------
    seeds : (S,) ndarray of int
    var, ms, ms_u : (S, p) ndarray
        ``+inf`` for diverged runs.
    safeguards : dict
        Summed over the seeds.
    seed_safeguards : dict
        name → ``(S,)`` uint64 counts.
    diverged, diverged_at : (S,) ndarray
    config : LoopConfig
        The configuration of every run.
    """

    seeds: np.ndarray
    var: np.ndarray
    ms: np.ndarray
    ms_u: np.ndarray
    safeguards: dict
    diverged: np.ndarray
    diverged_at: np.ndarray
    window: tuple
    N: int
    p: int
    seed_safeguards: dict = field(default_factory=dict)
    config: Optional[LoopConfig] = field(default=None, repr=False)

    @property
    def var_median(self) -> np.ndarray:
        """Median over the seeds of each channel's variance, ``(p,)``."""
        return np.median(self.var, axis=0)

    @property
    def var_iqr(self) -> np.ndarray:
        q1, q3 = np.percentile(self.var, [25, 75], axis=0)
        return q3 - q1


def monte_carlo(plant: Any, seeds: Iterable[int] = range(200), window: Optional[tuple[int, int]] = None, *,
                N: int = 300, threads: Optional[int] = None, config: Optional[LoopConfig] = None,
                **kwargs: Any) -> MimoMonteCarloResult:
    """:func:`simulate` for every seed, in parallel (``lqgltr.monte_carlo`` comes here for a
    multivariable plant); thread-count independent.  Keywords: those of :func:`simulate`
    (``config``, the set point ``r`` and the load ``load`` among them) except ``noise``,
    ``trajectories``, ``decimate``, ``seed``, ``substeps``; the result's ``config`` is the
    runs' :class:`LoopConfig`."""
    kwargs = dict(kwargs)
    for bad in ("noise", "trajectories", "decimate", "seed", "substeps"):
        if bad in kwargs:
            raise InvalidParameterError(f"monte_carlo does not take {bad!r}")
    sigma2 = kwargs.pop("sigma2", None)
    theta0 = kwargs.pop("theta0", None)
    ref, ld = kwargs.pop("r", None), kwargs.pop("load", None)
    mc = _max_cond(kwargs.pop("max_cond", None))
    unknown = set(kwargs) - set(FIELDS)
    if unknown:
        raise TypeError(f"monte_carlo() got unexpected keyword arguments {sorted(unknown)}")
    cfg = _config(config, given(kwargs), plant)
    pd, S, p = _plant_arg(plant, cfg.Ts, sigma2)
    th0 = _theta0(theta0, p, cfg)
    N = _index("N", N)
    win = _window(window, N)
    seed_list = _seed_values(seeds)
    if threads is not None:
        threads = _index("threads", threads)
    runs: _core._MimoRuns = {"plant": pd, "config": cfg, "p": p, "theta0": th0, "max_cond": mc, "n": N, "sigma": S,
                             "window": win, "r": _channels("r", ref, N, p), "load": _channels("load", ld, N, p)}
    r = _core.mimo_monte_carlo(runs, seed_list, threads)
    da = np.asarray(r["diverged_at"], dtype=np.int64)
    return MimoMonteCarloResult(
        # int64, or uint64 when a seed is 2**63 or above (as lqgltr.monte_carlo)
        seeds=np.asarray(seed_list, dtype=np.int64 if max(seed_list) < 2**63 else np.uint64),
        var=r["var"], ms=r["ms"], ms_u=r["ms_u"],
        safeguards=dict(r["safeguards"]), diverged=da > 0, diverged_at=da, window=win, N=N, p=p,
        seed_safeguards={k: np.asarray(v, dtype=np.uint64) for k, v in r["seed_safeguards"].items()}, config=cfg)


class MimoAdaptiveController(_core._MimoController):
    """The adaptive LQG/LTR controller for a ``p × p`` plant of your own: ``u = ctl.step(y)``.

    ``lqgltr.AdaptiveController(..., p=2)`` returns one of these.  ``step`` takes
    ``y[t]`` (length ``p``) and, optionally, the set point ``r[t]`` (length ``p``), and
    returns ``u[t]``, which it takes as applied.

    Parameters
    ----------
    p : int
        Number of channels.
    form, Ts, order, nc, method, rho, mu, forgetting, P0, estimate, controller, offset
        As in :class:`lqgltr.AdaptiveController` (``order`` per channel, ``n p`` states;
        the offset term is one constant per channel).
    config : LoopConfig, optional
        The settings; those given as keywords replace its fields (as in
        :class:`lqgltr.AdaptiveController`). Refused with a ``theta0`` (the ``(d, p)``
        initial estimate is the argument ``theta0``).
    hg_min, u_max, warmup, excitation, continuous_impl, nmp_rho
        As in :class:`lqgltr.AdaptiveController`.
    theta0 : (d, p) array_like, optional
    max_cond : float, optional
        Bound on ``cond(HĜ)`` (default ``1e4``).
    seed : int
        Seeds the warm-up probing input.

    Attributes
    ----------
    theta : (d, p) ndarray
    control_gain : (p, n p) ndarray
    filter_gain : (n p, p) ndarray
    has_design : bool
    tracking : bool
        Set-point mode: on with the offset term, or from the first step with a non-zero
        set point (designs then need a regular ``B̂(1)``).
    safeguards : dict
    config : LoopConfig
    state_size : int
        Length of ``get_state()``.
    """

    _config: LoopConfig

    def __new__(cls, p: int, form: Union[str, TimeBase] = UNSET.form, Ts: Optional[float] = UNSET_CONTROLLER_TS,
                order: int = UNSET.order, *, config: Optional[LoopConfig] = None, nc: int = UNSET.nc,
                method: str = UNSET.method, rho: Optional[float] = UNSET.rho, mu: float = UNSET.mu,
                forgetting: float = UNSET.forgetting, P0: float = UNSET.P0, theta0: Optional[ArrayLike] = None,
                estimate: bool = UNSET.estimate, hg_min: float = UNSET.hg_min, u_max: Optional[float] = UNSET.u_max,
                warmup: int = UNSET.warmup, excitation: float = UNSET.excitation,
                continuous_impl: str = UNSET.continuous_impl, nmp_rho: float = UNSET.nmp_rho,
                controller: str = UNSET.controller, offset: bool = UNSET.offset,
                max_cond: Optional[float] = None,
                seed: int = 0) -> MimoAdaptiveController:
        cfg = _config(config, given(locals()))
        p = _index("p", p)
        self = super().__new__(cls, cfg, p, _theta0(theta0, p, cfg), _max_cond(max_cond),
                               _index("seed", seed))
        self._config = cfg
        return self

    @property
    def config(self) -> LoopConfig:
        return self._config

    def step(self, y: ArrayLike, r: Optional[ArrayLike] = None) -> np.ndarray:
        """One sample: ``y[t]`` (length ``p``) in, ``u[t]`` out.

        With a set point ``r[t]`` (a number for every channel, or ``p`` values) the law
        regulates the deviation from the current model's steady state for ``y = r``
        (``docs/tracking.md``); a zero ``r`` outside set-point mode is the regulator's
        step, as in :meth:`lqgltr.AdaptiveController.step`.
        """
        rv = None
        if r is not None:
            rv = _real_array("r", r)
            rv = np.full(self.p, float(rv)) if rv.ndim == 0 else _vec("r", rv, self.p)
        return super().step(_vec("y", y, self.p), rv)

    def set_theta(self, theta: ArrayLike) -> None:
        super().set_theta(_real_array("theta", theta, ndim=2))

    def _inject_theta(self, theta: ArrayLike) -> None:
        super()._inject_theta(_real_array("theta", theta, ndim=2))

    def __reduce__(self) -> tuple:
        # pickling: the configuration, what else rebuilds a controller of it (p, θ0,
        # max_cond) and a versioned blob of the complete Rust state (rust/src/state.rs,
        # kind 3, the probing generator included); a restored controller continues bit for bit
        return (_restore_mimo_controller, (type(self), self._config, self._layout(), self._getstate()))

    def set_state(self, state: ArrayLike) -> None:
        """Continue from ``state``, a ``get_state()`` of a controller with the same
        configuration, ``p``, ``theta0`` and ``max_cond``; the controller then runs on bit
        for bit as the one the state came from.

        Raises
        ------
        lqgltr.ShapeError
            Wrong length.
        lqgltr.InvalidParameterError
            The state of another configuration, or an entry no state can hold.
        lqgltr.NonFiniteError
            NaN or infinity where a count or flag belongs, or in a value the next
            samples read.
        """
        super().set_state(np.ascontiguousarray(_real_array("state", state, ndim=1)))

    def copy(self) -> MimoAdaptiveController:
        """An independent controller in the same state (the probing generator included)."""
        return cast(MimoAdaptiveController,
                    _restore_mimo_controller(type(self), self._config, self._layout(), self._getstate()))

    def to_control(self, name: Optional[str] = None) -> Any:
        """This controller as a python-control discrete-time system (``dt = Ts``): inputs
        ``y[0] … y[p-1]``, outputs ``u[0] … u[p-1]``, state ``get_state()``.

        See :func:`lqgltr.interop.adaptive_controller_to_control`.
        """
        from . import _control_system

        return _control_system.controller_system(self, name)


def _restore_mimo_controller(cls: Any, config: LoopConfig, layout: tuple, blob: bytes) -> Any:
    """Unpickle a :class:`MimoAdaptiveController`: one of the same configuration, then its state."""
    p, theta0, max_cond = layout
    obj = _core._MimoController.__new__(cls, config, p, theta0, max_cond, 0)
    obj._config = config
    obj._setstate(bytes(blob))
    return obj


def _restore_mimo_estimator(cls: Any, layout: tuple, blob: bytes) -> Any:
    """Unpickle a :class:`MimoEstimator`: one of the same layout, then its state."""
    p, na, nb, nc, method, form, ts = layout
    obj = cls(p, na, nb, nc, method=method, form=form, Ts=ts)
    obj._setstate(bytes(blob))
    return obj


# ----------------------------------------------------------------------------
# recovery analysis of a model
# ----------------------------------------------------------------------------


def recovery_of_model(model: MimoARMAX, omega: npt.ArrayLike, form: str = "shift", *, rho: Optional[float] = None,
                      mu: float = 1.0, warn: bool = True) -> RecoveryResult:
    """The LTR analysis of a multivariable model in the loop's target: σ of ``Φ`` and ``G·K``.

    The loop's design for ``model`` (e.g. ``result.model()`` at the end of a run) as
    :func:`lqgltr.recovery` analyses it: the target filter loop is the model's own
    predictor, ``Φ(z) = H(zI - F)⁻¹Kp`` with the innovation form (38)-(39).

    * ``form="shift"``: ``recovery(innovation_form, Kf)`` with ``F Kf = Kp``
      (``Kf = [I; 0; …]`` for an ARX model; ``F⁻¹Kp`` otherwise), cheap control (12) for
      ``rho = 0``;
    * ``form="delta"``: the same realisation in delta form (``Fδ = (F - I)/Ts``,
      ``Kfδ = Kf/Ts``), (24) — the transfer functions do not depend on the coordinates;
    * ``form="continuous"``: the continuous model (``A, B, C`` of the delta form) with
      ``Kf`` of (35)-(36) for ``LᵀL = k kᵀ`` and ``μ``, LQ (32)-(33) with ``rho > 0``.

    ``rho=None`` chooses as the loop does: ``0`` (cheap control) for a minimum-phase
    model and the LQ fallback ``nmp_rho`` (``1e-4``) otherwise in the discrete forms,
    ``1e-3`` in continuous time.

    Returns
    -------
    lqgltr.RecoveryResult
        ``.sv_phi``, ``.sv_loop`` (``(N, p)``), ``.ratio``, ``.closed_loop_stable``.
    """
    if not isinstance(model, MimoARMAX):
        raise InvalidParameterError(f"model must be an lqgltr.mimo.MimoARMAX, got {type(model).__name__} (a state "
                                    "space or a python-control system: MimoARMAX.from_state_space(sys, Ts=...))")
    if form not in ("shift", "delta", "continuous"):
        raise InvalidParameterError(f"form must be 'shift', 'delta' or 'continuous', got {form!r}")
    if rho is None:
        if form == "continuous":
            rho = _core.loop_defaults("continuous")["rho"]
        else:
            rho = 0.0 if model.is_minimum_phase() else DEFAULTS.nmp_rho
    sysd = model.innovation_form()
    F, Kp = sysd.F, sysd.K
    p, nx = model.p, F.shape[0]
    if model.nc == 0:
        Kf = np.eye(nx, p)  # F [I; 0] = [-A1; …] = Kp for C = I
    else:
        Kf, *_ = np.linalg.lstsq(F, Kp, rcond=None)
        if not np.allclose(F @ Kf, Kp, rtol=1e-9, atol=1e-12 * max(1.0, np.abs(Kp).max())):
            raise InvalidParameterError(
                "F is singular and F Kf = Kp has no solution: give an ARX model or C with F invertible"
            )
    if form == "shift":
        return recovery(sysd, Kf, omega, rho=rho, warn=warn)
    if form == "delta":  # the same realisation in delta form: Fδ = (F - I)/Ts, Kfδ = Kf/Ts
        return recovery(sysd.to_delta(), Kf / model.Ts, omega, rho=rho, warn=warn)
    sysc = model.continuous_model()
    k = sysc.K
    kf = continuous_filter_gain(sysc.A, sysc.C, k @ k.T, mu=mu).Kf
    return recovery(sysc, kf, omega, rho=rho, warn=warn)
