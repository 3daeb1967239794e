"""On-line estimation of ARX / ARMAX models (37): RLS, RPLR and RPEM, in the
shift form and in the delta form (42).

Conventions
-----------
Shift form, eq. (37)::

    y[t] + a1 y[t-1] + ... + a_na y[t-na]
        = b1 u[t-1] + ... + b_nb u[t-nb] + e[t] + c1 e[t-1] + ... + c_nc e[t-nc]

regressed as ``y[t] = phi[t] @ theta + eps[t]`` with
``phi[t] = [-y[t-1..t-na], u[t-1..t-nb], ebar[t-1..t-nc]]`` and
``theta = [a1..a_na, b1..b_nb, c1..c_nc]``; ``ebar`` are the posterior residuals
``z[t] - phi[t] @ theta[t]``.

Delta form, eq. (42) for any order, with ``delta = (q - 1)/Ts`` and each polynomial
referred to its own order::

    delta^na y[t-na] + sum_k alpha_k delta^(na-k) y[t-na]
        = sum_k beta_k delta^(nb-k) u[t-nb] + eps_d[t] + sum_k gamma_k delta^(nc-k) ebar_d[t-nc]

so ``theta = [alpha, beta, gamma]`` and the regressand is ``delta^na y[t-na]``
(``(y[t] - 2 y[t-1] + y[t-2])/Ts**2`` for ``na = 2``).  Mapping (see
:func:`estimator_shift_to_delta`): ``A_d(g) = Ts**-na A(1 + Ts g)``,
``B_d(g) = Ts**-na B(1 + Ts g)``, ``Cbar_d(g) = Cbar(1 + Ts g)`` with
``A(q) = q**na + a1 q**(na-1) + ...``, ``B(q) = b1 q**(nb-1) + ... + b_nb`` and
``Cbar(q) = c1 q**(nc-1) + ... + c_nc``.  For ``na = nb = 2`` this is (42):
``alpha1 = (2 + a1)/Ts``, ``alpha2 = (1 + a1 + a2)/Ts**2``, ``beta1 = b1/Ts``,
``beta2 = (b1 + b2)/Ts**2``.  Any ``nb >= 1`` is allowed: the model is
``y = (1 + Ts g)**(na - nb) B_d(g)/A_d(g) u``, the delta transfer function proper when
``nb == na``.  The delta residual is ``eps_d = Ts**-na eps``.

Sample ``t`` regresses ``y[t]`` on data before ``t``; data before the first sample are
zero.  The covariance is kept as Bierman's U-D factorisation ``P = U D U^T`` (symmetric
and positive definite by construction); forgetting uses
``lambda_eff = min(1, max(lambda, tr P / max_trace))`` so that ``tr P`` never grows past
``max_trace`` (default ``1e4 tr P0``): no covariance wind-up without excitation.
RPEM filters the gradient by ``1/C(q^-1)`` and halves a step that would put a zero of
``C`` outside ``|z| < 0.99``, up to 10 times; if that is not enough, ``C`` keeps its value
and the other parameters take the full step.

Two parametrisations in delta form
----------------------------------
:func:`estimator_shift_to_delta` / :func:`estimator_delta_to_shift` map the
estimator's parameters: each polynomial with its own order (``na``, ``nb``, ``nc``),
``Cbar`` unscaled, the form in which the delta regressors of (42) are linear in the
parameters.  The model conversion :func:`lqgltr.shift_to_delta` (``lqgltr.ARMAX``)
pads ``A``, ``B``, ``C`` to one order and maps the monic ``C`` like ``A``: a different
convention (``docs/conventions.md``, "Delta parametrisation (42)").

The time base of an estimator is ``form="shift"``/``"delta"`` with ``Ts``, or an
:class:`lqgltr.TimeBase`.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import Any, Optional, Union

import numpy as np
from numpy.typing import ArrayLike

from . import _core
from ._validate import _as_float_array, _finite_result, _index, _positive_scalar, _real, _real_array
from .errors import InvalidParameterError, NonFiniteError, ShapeError
from .timebase import TimeBase

__all__ = ["Estimator", "EstimationResult", "estimate", "estimator_shift_to_delta", "estimator_delta_to_shift",
           "DelayEstimate", "estimate_delay"]


#: Orders above this are refused (the core's ``estimate::MAX_ORDER``): the covariance
#: alone would be (3 000)² floats, and the per-sample cost O(d²); no model of the
#: paper's kind needs more.
MAX_ORDER = _core.ESTIMATOR_MAX_ORDER


def _prepare(na: Any, nb: Any, nc: Any, method: str, form: Any, Ts: Any, forgetting: Any, P0: Any, theta0: Any,
             max_trace: Any, p: int = 1) -> tuple[int, int, int, str, Any, Optional[float], float, Any,
                                                  Optional[np.ndarray], Optional[float]]:
    """The core's argument types (conversion only: the core checks the orders, the
    method, the time base, ``forgetting``, ``P0``, ``theta0`` and ``max_trace``; ``p``
    channels take ``theta0`` as ``(d, p)``, passed column after column)."""
    na, nb, nc = _index("na", na), _index("nb", nb), _index("nc", nc)
    if Ts is not None:
        Ts = _real("Ts", Ts)
    forgetting = _real("forgetting", forgetting)
    P: Union[float, np.ndarray]
    if np.ndim(P0) == 0:
        P = _real("P0", P0)  # the core forms P0 I once the orders are known
    else:
        P = _real_array("P0", P0)
        if P.ndim != 2:
            raise ShapeError(f"P0 must be a scalar or a square matrix, got shape {P.shape}")
    th = None
    if theta0 is not None and p == 1:
        th = _real_array("theta0", theta0).ravel()
    elif theta0 is not None:
        th = _real_array("theta0", theta0, ndim=2)
        d = p * (na + nb + nc)
        if th.shape != (d, p):
            raise ShapeError(f"theta0 must have shape (d, p) = ({d}, {p}) with d = p (na + nb + nc), got {th.shape}")
        th = np.ascontiguousarray(th.T).ravel()  # column after column
    if max_trace is not None:
        max_trace = _real("max_trace", max_trace)
    return (na, nb, nc, method, form, Ts, forgetting, P, th, max_trace)


class Estimator(_core.Estimator):
    """Streaming ARX / ARMAX estimator of ``p`` channels, updated sample by sample.

    ``Estimator(na, nb, nc=0, *, method="rls", form="shift", Ts=None, forgetting=1.0,
    P0=100.0, theta0=None, max_trace=None, p=1)``

    One channel takes and returns numbers; ``p > 1`` channels (the matrix model (37),
    ``docs/mimo.md``) take length-``p`` ``y[t]`` and ``u[t-1]`` and estimate
    ``Θ`` (``d × p``, ``d = p(na + nb + nc)``, column ``i`` the model of output ``i``)
    with one covariance shared by all outputs (common-regressor RLS / RPLR / RPEM: an
    update costs O(d² + dp)); ``p = 1`` is the single-channel estimator by construction.
    RPEM with ``p > 1`` filters every ``p``-block of the regressor by ``Ĉ⁻¹(q)`` (exact
    for ``Ĉ = c(q) I``) and keeps the zeros of ``det Ĉ(z)`` inside ``|z| < 0.99``.

    Parameters
    ----------
    na, nb : int
        Orders of ``A`` and ``B`` (both ``>= 1``, at most :data:`~lqgltr.estimation.MAX_ORDER` = 1000).
    nc : int, optional
        Order of ``C`` (ARMAX, at most 1000); must be 0 for ``method="rls"``.
    method : {"rls", "rplr", "rpem"}
        Recursive least squares, pseudo-linear regression (extended least squares) or
        prediction error method (gradient filtered by ``1/C(q^-1)``).
    form : {"shift", "delta"} or lqgltr.TimeBase
        Parametrisation: ``(a, b, c)`` of (37) or ``(alpha, beta, gamma)`` of (42); a
        :class:`~lqgltr.TimeBase` gives its ``Ts`` too.
    Ts : float, optional
        Sampling period, required for ``form="delta"`` (must agree with a time base's).
    forgetting : float
        Forgetting factor ``lambda`` in (0, 1].
    P0 : float or (d, d) array_like
        Initial covariance (scalar times identity, or a symmetric positive definite
        matrix), ``d = na + nb + nc`` (``p (na + nb + nc)`` for ``p`` channels), in the
        form's parametrisation.
    theta0 : (d,) or, for p > 1, (d, p) array_like, optional
        Initial estimates (default zeros), in the form's parametrisation.
    max_trace : float, optional
        Bound on ``tr P`` against wind-up (default ``1e4 tr P0``).
    p : int, optional
        Number of channels (outputs = inputs), 1 to 16.
    variable_forgetting : float, optional
        ``Σ0 > 0``: variable forgetting (Fortescue, Kershenbaum and Ydstie), the factor
        ``λ(t) = max(forgetting, 1 − ‖ε‖²/(p Σ0 (1 + ψᵀPψ)))`` at each sample, with
        ``forgetting < 1`` its lower bound (:class:`lqgltr.LoopConfig`); ``0``
        (default): the constant ``forgetting``.
    directional_forgetting : bool, optional
        Directional forgetting (Kulhavý): ``forgetting`` applies to the information
        along the regressor only, ``P⁻¹ ← P⁻¹ − (1 − λ) ψψᵀ/(ψᵀPψ)`` before each update
        (``docs/time_varying.md``). Needs ``forgetting < 1``; excludes
        ``variable_forgetting``.
    covariance_reset : float, optional
        Covariance resetting: after an update that leaves ``tr P`` below this value,
        ``P`` is reset to ``P0``; ``0`` (default): off. Must be below ``tr P0``.

    Attributes
    ----------
    theta : (d,) ndarray, or (d, p) for p > 1
        Current estimate (a copy). The number of channels is ``p``, the orders
        ``orders = (na, nb, nc)``.
    P : (d, d) ndarray
        Current covariance ``U D U^T``.
    n_skipped : int
        Samples dropped: ``y`` or ``u_prev`` was not finite, or the update overflowed.
    n_overflowed : int
        Of ``n_skipped``: samples with finite data above ``data_limit``, or whose update
        overflowed float64. Such a sample is dropped like a non-finite one; scale the
        data. :func:`estimate` raises :class:`~lqgltr.errors.NonFiniteError` instead.
    data_limit : float
        The largest ``|y|``, ``|u_prev|`` an update takes: the magnitude at which a
        regressor built from such data could overflow the covariance update,
        ``sqrt(float_max / (d · max(max_trace, tr P0))) / max(1, 2/Ts)**k`` (``k`` the
        largest order in delta form, 0 in shift form; about 1e150 in shift form with the
        default ``P0``). Without it, one outlier would be taken, stay in the data
        history and make every later update overflow and be dropped.
    n_projected : int
        RPEM steps halved, or taken without their ``C`` part, to keep ``C`` stable.
    n_resets : int
        Covariance resets (``covariance_reset``).

    Notes
    -----
    ``update(y, u_prev) -> float`` takes ``y[t]`` and ``u[t-1]`` and returns the
    prediction error ``z[t] - phi[t] @ theta[t-1]`` (delta form: in ``Ts**-na`` units;
    for ``p > 1`` the ``p`` errors as an array). It is a direct call into Rust (well
    under 1 us).  A non-finite ``y`` or ``u_prev``,
    data above ``data_limit``, or an update that overflows float64 returns NaN and
    leaves the estimator
    unchanged (the sample is dropped and counted in ``n_skipped``/``n_overflowed``);
    an argument that is not a real number (``str``, ``None``, ``bool``, complex, an array
    with elements) raises :class:`~lqgltr.errors.InvalidParameterError`.
    See the module docstring for the regressors.

    Raises
    ------
    InvalidParameterError, ShapeError, NonFiniteError
        For bad orders, method, form, ``Ts``, forgetting factor, ``P0`` or ``theta0``.
    """

    __slots__ = ()

    def __new__(
        cls,
        na: int,
        nb: int,
        nc: int = 0,
        *,
        method: str = "rls",
        form: Union[str, TimeBase] = "shift",
        Ts: Optional[float] = None,
        forgetting: float = 1.0,
        P0: Union[float, ArrayLike] = 100.0,
        theta0: Optional[ArrayLike] = None,
        max_trace: Optional[float] = None,
        p: int = 1,
        variable_forgetting: float = 0.0,
        directional_forgetting: bool = False,
        covariance_reset: float = 0.0,
    ) -> Estimator:
        p = _index("p", p)
        args = _prepare(na, nb, nc, method, form, Ts, forgetting, P0, theta0, max_trace, p)
        if not isinstance(directional_forgetting, (bool, np.bool_)):
            raise InvalidParameterError("directional_forgetting must be True or False, got "
                                        f"{type(directional_forgetting).__name__} {directional_forgetting!r}")
        return super().__new__(cls, *args, p=p, variable_forgetting=_real("variable_forgetting", variable_forgetting),
                               directional_forgetting=bool(directional_forgetting),
                               covariance_reset=_real("covariance_reset", covariance_reset))

    def __reduce__(self) -> tuple:
        # pickling: a versioned blob of the complete Rust state (rust/src/state.rs); the
        # restored estimator continues bit for bit
        return (_restore_estimator, (type(self), self._layout(), self._getstate(), self.forgetting,
                                     self.variable_forgetting, self.directional_forgetting, self.covariance_reset))

    def set_theta(self, theta: ArrayLike) -> None:
        """Replace the estimate.

        Parameters
        ----------
        theta : (d,) array_like, or (d, p) for p > 1
            New estimate in the form's parametrisation (finite, real).

        Raises
        ------
        ShapeError, NonFiniteError, InvalidParameterError
            Wrong length or shape, NaN/inf, complex or non-numeric entries.
        """
        if self.p == 1:
            super().set_theta(_real_array("theta", theta, ndim=1))
            return
        th = _real_array("theta", theta, ndim=2)
        d = self.p * sum(self.orders)
        if th.shape != (d, self.p):
            raise ShapeError(f"theta must have shape (d, p) = ({d}, {self.p}), got {th.shape}")
        super().set_theta(np.ascontiguousarray(th.T).ravel())

    def run(self, y: ArrayLike, u: ArrayLike, u_before: Optional[ArrayLike] = None) -> np.ndarray:
        """Update over a record; the estimate after each sample.

        Parameters
        ----------
        y, u : (N,) array_like, or (N, p) for p > 1
            Outputs ``y[t]`` and inputs ``u[t]``: sample ``t`` regresses ``y[t]`` on
            ``u[t-1]``, ``u[t-2]`` …
        u_before : float or (p,) array_like, optional
            The input before the first sample (default 0).

        Returns
        -------
        (N, d) ndarray, or (N, d, p) for p > 1
        """
        p = self.p
        y, u = _real_array("y", y), _real_array("u", u)
        if p == 1 and y.ndim == 1:
            y, u = y.reshape(-1, 1), u.reshape(-1, 1)
        if y.ndim != 2 or y.shape != u.shape or y.shape[1] != p:
            raise ShapeError(f"y and u must both have shape (N, {p}){' or (N,)' if p == 1 else ''}, "
                             f"got {y.shape} and {u.shape}")
        ub = np.zeros(p) if u_before is None else _real_array("u_before", u_before).reshape(-1)
        if ub.shape != (p,):
            raise ShapeError(f"u_before must have p = {p} entries, got shape {ub.shape}")
        out = super().run(y, u, ub.tolist())
        return out[:, :, 0] if p == 1 else out

    def model(self, sigma2: Any = 0.1, Ts: Optional[float] = None) -> Any:
        """The current estimate as a shift-form model (a delta estimate mapped back by (42)).

        Parameters
        ----------
        sigma2 : float, or (p, p) array_like for p > 1
            The innovation variance (covariance ``Σe`` for ``p`` channels; a scalar
            ``σ²`` is ``σ² I``).
        Ts : float, optional
            The model's sampling period.

        Returns
        -------
        lqgltr.ARMAX, or lqgltr.mimo.MimoARMAX for p > 1
        """
        a, b, c = self.shift_polynomials()
        if self.p == 1:
            from .armax import ARMAX

            return ARMAX(a, b, c, sigma2, Ts=Ts)
        from .mimo import MimoARMAX

        return MimoARMAX(a, b, c if c.shape[0] else None, Sigma=sigma2, Ts=Ts)


def _restore_estimator(cls: type[Estimator], layout: tuple, blob: bytes, forgetting: float = 1.0,
                       variable_forgetting: float = 0.0, directional_forgetting: bool = False,
                       covariance_reset: float = 0.0) -> Estimator:
    """Unpickle an :class:`Estimator`: one of the same layout (the forgetting schemes beyond
    the constant factor run on the general path of the recursion), then its state."""
    p, na, nb, nc, method, form, ts = layout
    # the reset threshold only selects the path here: the state brings its own value and P0
    obj = cls(na, nb, nc, method=method, form=form, Ts=ts, p=p, forgetting=forgetting,
              variable_forgetting=variable_forgetting, directional_forgetting=directional_forgetting,
              P0=max(1.0, 2.0 * covariance_reset), covariance_reset=covariance_reset)
    obj._setstate(bytes(blob))
    return obj


@dataclass(frozen=True, eq=False)
class EstimationResult:
    """What :func:`estimate` returns: the estimate after every sample and the model of
    the last one.

    The result reads as its ``theta`` history where an array is expected:
    ``res[-1]``, ``res[:, 0]``, ``len(res)``, ``res.shape`` and ``np.asarray(res)`` are
    those of ``res.theta``.

    Attributes
    ----------
    theta : (N, na + nb + nc) ndarray
        Row ``t`` is the estimate after sample ``t``, in the estimator's
        parametrisation: ``a1..a_na, b1..b_nb, c1..c_nc`` in shift form, ``alpha, beta,
        gamma`` of (42) in delta form.
    theta_final : (na + nb + nc,) ndarray
        The estimate after the last sample (``theta0`` for an empty record).
    model : lqgltr.ARMAX
        The final estimate as a shift-form model (a delta estimate mapped back by (42)),
        with the sampling period ``Ts`` given (``None`` for a shift-form estimate without
        one) and as innovation variance ``sigma2`` the mean square of its one-step
        prediction errors over the record, ``C⁻¹(A y − B u)`` (data before the first
        sample zero; ``0.0`` for an empty record). When the estimated ``C`` has a zero on
        or outside the unit circle these errors grow without bound: ``sigma2`` is then
        the mean square of the equation error ``A y − B u``, with a ``RuntimeWarning``.
    form : str
        ``"shift"`` or ``"delta"``.
    Ts : float or None
        The sampling period given.
    """

    theta: np.ndarray
    theta_final: np.ndarray
    model: Any
    form: str
    Ts: Optional[float]

    def __array__(self, dtype: Any = None, copy: Optional[bool] = None) -> np.ndarray:
        return np.array(self.theta, dtype=dtype, copy=True if copy else None)

    def __getitem__(self, index: Any) -> Any:
        return self.theta[index]

    def __len__(self) -> int:
        return len(self.theta)

    @property
    def shape(self) -> tuple[int, ...]:
        """``theta.shape``: ``(N, na + nb + nc)``."""
        return tuple(self.theta.shape)

    def __repr__(self) -> str:
        m = self.model
        return (f"EstimationResult({self.theta.shape[0]} samples, {self.form} form, na={m.na}, nb={m.nb}, "
                f"nc={m.nc}; theta_final={np.array2string(self.theta_final, precision=4, separator=', ')}; "
                f"model=ARMAX(..., sigma2={m.sigma2:.4g}, Ts={m.Ts!r}))")


def _prediction_error_variance(a: np.ndarray, b: np.ndarray, c: np.ndarray, y: np.ndarray, u: np.ndarray) -> float:
    """The mean square of the one-step prediction errors ``C⁻¹(A y − B u)`` of the
    shift-form model ``(a, b, c)`` over the record (zero before it); that of the equation
    error ``A y − B u``, with a ``RuntimeWarning``, when ``C`` has a zero with
    ``|z| >= 1`` and the errors are not bounded."""
    from scipy.signal import lfilter

    if y.size == 0:
        return 0.0
    eq = lfilter(np.r_[1.0, a], [1.0], y) - lfilter(np.r_[0.0, b], [1.0], u)
    if c.size:
        zeros = np.roots(np.r_[1.0, c])
        if zeros.size and np.max(np.abs(zeros)) >= 1.0:
            warnings.warn(RuntimeWarning(
                f"the estimated C has a zero at |z| = {np.max(np.abs(zeros)):.4g} >= 1: its prediction errors "
                "grow without bound, so the model's sigma2 is the mean square of the equation error A y - B u"),
                stacklevel=3)
        else:
            eq = lfilter([1.0], np.r_[1.0, c], eq)
    with np.errstate(over="ignore", invalid="ignore"):
        peak = float(np.max(np.abs(eq)))
        ms = float(np.mean((eq / peak) ** 2)) * peak * peak if peak > 0 else 0.0
    return float(_finite_result("sigma2 (the mean square of the prediction errors)", ms,
                                "the data are too large for their variance; scale y and u"))


def estimate(
    y: ArrayLike,
    u: ArrayLike,
    na: int,
    nb: int,
    nc: int = 0,
    method: str = "rls",
    form: Union[str, TimeBase] = "shift",
    Ts: Optional[float] = None,
    forgetting: float = 1.0,
    P0: Union[float, ArrayLike] = 100.0,
    theta0: Optional[ArrayLike] = None,
    max_trace: Optional[float] = None,
    delay: int = 0,
) -> EstimationResult:
    """Run an on-line estimator over a record: the estimate history and the final model.

    Parameters
    ----------
    y, u : (N,) array_like
        Output and input records. Sample ``t`` regresses ``y[t]`` on data before
        ``t`` (``y[t-1], ..., u[t-1], ...``); data before the first sample are zero.
    na, nb, nc, method, form, Ts, forgetting, P0, theta0, max_trace
        As for :class:`Estimator`.
    delay : int, optional
        A known dead time of ``d`` samples (``docs/dead_time.md``): ``y[t]`` regresses
        on ``u[t-d-1], …, u[t-d-nb]`` (MATLAB's ``nk = d + 1``), and ``.model`` carries
        ``delay = d``. Default 0, the model (37).

    Returns
    -------
    EstimationResult
        ``.theta`` ``(N, na + nb + nc)``: row ``t`` is the estimate after sample ``t``,
        ordered ``a1..a_na, b1..b_nb, c1..c_nc`` (delta form: ``alpha, beta, gamma`` of
        (42), see the module docstring); ``.model``: the final estimate as an
        :class:`lqgltr.ARMAX` (shift form, ``Ts`` as given, ``sigma2`` the mean square
        of its prediction errors over the record). Indexing the result indexes
        ``.theta``.

    Raises
    ------
    ShapeError
        ``y`` and ``u`` differ in length or are not 1-D; ``P0``/``theta0`` size.
    NonFiniteError
        NaN or infinity in the data, ``P0`` or ``theta0``; data so large that the
        update overflows float64 for some sample (``|y|`` or ``|u|`` above about
        1e154), or the model's ``sigma2``, their prediction errors' mean square: scale
        them.
    InvalidParameterError
        Zero orders or orders above ``MAX_ORDER`` (1000), ``nc > 0`` with RLS,
        ``forgetting`` outside (0, 1], ``Ts <= 0``, ``form="delta"`` without ``Ts`` or
        with a ``Ts`` whose powers ``Ts^±order`` leave float64 (``|log10 Ts| · order >= 300``),
        ``P0`` not positive definite; ``delay`` not an integer in ``0 … 64``.

    Notes
    -----
    The loop runs in Rust without the GIL (Ctrl-C is checked every 2**20 samples).

    Examples
    --------
    >>> import numpy as np, lqgltr
    >>> rng = np.random.default_rng(0)
    >>> u = rng.standard_normal(2000); y = np.zeros(2000)
    >>> for t in range(2, 2000):
    ...     y[t] = 1.5*y[t-1] - 0.7*y[t-2] + u[t-1] + 0.5*u[t-2] + 0.1*rng.standard_normal()
    >>> res = lqgltr.estimate(y, u, 2, 2)
    >>> np.round(res.theta[-1], 1)
    array([-1.5,  0.7,  1. ,  0.5])
    >>> np.round(res.model.a, 1), round(res.model.sigma2, 3)
    (array([-1.5,  0.7]), 0.01)
    """
    from .armax import ARMAX, _delay_samples

    d = _delay_samples(delay)
    est = Estimator(na, nb, nc, method=method, form=form, Ts=Ts, forgetting=forgetting, P0=P0, theta0=theta0,
                    max_trace=max_trace)
    y, u = _real_array("y", y, ndim=1), _real_array("u", u, ndim=1)
    if d and y.shape == u.shape:
        # the delayed regressor: the estimator sees u[t-d] where it reads u[t]
        u = np.concatenate([np.zeros(min(d, u.size)), u[: max(u.size - d, 0)]])
    theta = est.run(y, u)
    a, b, c = est.shift_polynomials()
    *_, est_form, est_ts = est._layout()  # the form's name and Ts (a time base's; none for shift form)
    if est_ts is None and Ts is not None:  # a shift-form estimate keeps the Ts it was given
        est_ts = _real("Ts", Ts)
    sigma2 = _prediction_error_variance(np.asarray(a), np.asarray(b), np.asarray(c), y, u)
    model = est.model(sigma2, Ts=est_ts)
    if d:
        model = ARMAX(model.a, model.b, model.c, model.sigma2, Ts=model.Ts, delay=d)
    return EstimationResult(theta=theta, theta_final=est.theta, model=model, form=est_form, Ts=est_ts)


def _poly(x: ArrayLike, name: str) -> np.ndarray:
    return np.ascontiguousarray(_as_float_array(name, x).ravel())


def _finite_polys(names: tuple[str, ...], polys: tuple, Ts: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    why = f"the powers of Ts = {Ts:g} in the map are not representable"
    return tuple(_finite_result(n, p, why) for n, p in zip(names, polys))


def estimator_shift_to_delta(
    a: ArrayLike, b: ArrayLike, c: ArrayLike = (), *, Ts: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Map the estimator's shift parameters ``(a, b, c)`` of (37) to its delta
    parameters ``(alpha, beta, gamma)`` of (42).

    Each polynomial keeps its own order and ``Cbar`` is not scaled: the
    parametrisation of :class:`Estimator` in delta form, not the model conversion
    :func:`lqgltr.shift_to_delta` (see the module docstring).

    Parameters
    ----------
    a : (na,) array_like
    b : (nb,) array_like
    c : (nc,) array_like, optional
    Ts : float
        Sampling period (> 0).

    Returns
    -------
    alpha : (na,) ndarray
    beta : (nb,) ndarray
    gamma : (nc,) ndarray
        ``A_d(g) = Ts**-na A(1 + Ts g)``, ``B_d(g) = Ts**-na B(1 + Ts g)``,
        ``Cbar_d(g) = Cbar(1 + Ts g)`` (see the module docstring).
    """
    Ts = _positive_scalar("Ts", Ts)  # the core's map takes a valid Ts
    out = _core.shift_to_delta(_poly(a, "a"), _poly(b, "b"), _poly(c, "c"), Ts)
    return _finite_polys(("alpha", "beta", "gamma"), out, Ts)


def estimator_delta_to_shift(
    alpha: ArrayLike, beta: ArrayLike, gamma: ArrayLike = (), *, Ts: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Inverse of :func:`estimator_shift_to_delta`: the estimator's delta parameters
    ``(alpha, beta, gamma)`` to ``(a, b, c)``.

    Parameters
    ----------
    alpha : (na,) array_like
    beta : (nb,) array_like
    gamma : (nc,) array_like, optional
    Ts : float
        Sampling period (> 0).

    Returns
    -------
    a : (na,) ndarray
    b : (nb,) ndarray
    c : (nc,) ndarray
    """
    Ts = _positive_scalar("Ts", Ts)
    out = _core.delta_to_shift(_poly(alpha, "alpha"), _poly(beta, "beta"), _poly(gamma, "gamma"), Ts)
    return _finite_polys(("a", "b", "c"), out, Ts)



@dataclass(frozen=True)
class DelayEstimate:
    """The dead time found by :func:`estimate_delay`, with its evidence.

    Attributes
    ----------
    delay : int
        The candidate with the smallest loss: the dead time in samples beyond the one of
        (37), as :class:`~lqgltr.ARMAX` ``delay`` and the loop's ``delay`` take it.
    candidates : (K,) ndarray of int
        ``0 … max_delay``.
    loss : (K,) ndarray
        The mean squared residual of each candidate's ARX fit, over the same samples.
    order : int
        ``na = nb`` of the fits.
    """

    delay: int
    candidates: np.ndarray
    loss: np.ndarray
    order: int


def estimate_delay(y: ArrayLike, u: ArrayLike, max_delay: int, order: int = 2) -> DelayEstimate:
    """Estimate a plant's dead time from recorded data by comparing ARX fits.

    For each candidate ``d = 0 … max_delay``, the least-squares fit of
    ``A(q⁻¹) y[t] = q⁻ᵈ B(q⁻¹) u[t] + e[t]`` with ``na = nb = order``
    (``docs/dead_time.md``), every candidate fitted over the same samples
    ``t ≥ max_delay + order`` so that the losses compare; the delay is the candidate
    with the smallest mean squared residual (as MATLAB's ``delayest`` compares ARX
    fits). Every candidate has the same number of parameters, so no penalty is needed.
    The data should be informative: an open-loop experiment with an exciting input, or
    closed-loop data with a probing signal.

    Parameters
    ----------
    y, u : (N,) array_like
        Output and input samples of one channel, ``u[t]`` applied after ``y[t]`` was
        measured (the convention of :func:`lqgltr.simulate`).
    max_delay : int
        The largest candidate, ``≥ 0``.
    order : int, optional
        ``na = nb`` of the ARX fits, ``≥ 1`` (default 2).

    Returns
    -------
    DelayEstimate

    Raises
    ------
    ShapeError
        ``y``, ``u`` not 1-D of the same length, or too few samples for the fits.
    NonFiniteError
        NaN or inf samples.
    InvalidParameterError
        ``max_delay`` or ``order`` not an integer in range; an input without variation.

    Examples
    --------
    >>> import numpy as np, lqgltr
    >>> plant = lqgltr.ARMAX([-0.7], [1.0, 0.4], sigma2=0.01, delay=3)
    >>> u = np.random.default_rng(0).standard_normal(2000)
    >>> A, B, _ = plant.polynomials()
    >>> import scipy.signal
    >>> e = 0.1 * np.random.default_rng(1).standard_normal(2000)
    >>> y = scipy.signal.lfilter(B, A, u) + scipy.signal.lfilter([1.0], A, e)
    >>> lqgltr.estimate_delay(y, u, max_delay=6).delay
    3
    """
    y = _real_array("y", y, ndim=1)
    u = _real_array("u", u, ndim=1)
    if y.shape != u.shape:
        raise ShapeError(f"y and u must have the same length, got {y.size} and {u.size}")
    for name, v in (("y", y), ("u", u)):
        if not np.all(np.isfinite(v)):
            raise NonFiniteError(f"{name} has NaN or inf samples (first at index {int(np.argmin(np.isfinite(v)))})")
    max_delay = _index("max_delay", max_delay, 64)
    order = _index("order", order, 64)
    if order < 1:
        raise InvalidParameterError(f"order must be at least 1, got {order}")
    start = max_delay + order  # the first sample every candidate's regressor reaches
    rows = y.size - start
    if rows < 4 * (2 * order):
        raise ShapeError(
            f"{y.size} samples are too few for ARX fits of order {order} with delays up to {max_delay}: "
            f"need at least {start + 8 * order}")
    if not np.any(u != u[0]):
        raise InvalidParameterError("u is constant: the data carry no information on the delay")
    t = np.arange(start, y.size)
    ylags = np.column_stack([-y[t - i] for i in range(1, order + 1)])
    loss = np.empty(max_delay + 1)
    for d in range(max_delay + 1):
        # B(q⁻¹) = b1 q⁻¹ + …: the input d + j samples back, j = 1 … order
        phi = np.column_stack([ylags] + [u[t - d - j] for j in range(1, order + 1)])
        theta, *_ = np.linalg.lstsq(phi, y[t], rcond=None)
        loss[d] = float(np.mean((y[t] - phi @ theta) ** 2))
    return DelayEstimate(int(np.argmin(loss)), np.arange(max_delay + 1), loss, order)
