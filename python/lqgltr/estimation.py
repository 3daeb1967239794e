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
:func:`shift_to_delta`): ``A_d(g) = Ts**-na A(1 + Ts g)``,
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
RPEM filters the gradient by ``1/C(q^-1)`` and halves a step (up to 10 times, then drops
it) that would put a zero of ``C`` outside ``|z| < 0.99``.
"""

from __future__ import annotations

import numpy as np

from . import _core
from .errors import InvalidParameterError, ShapeError
from ._validate import _as_float_array, _finite_result, _order, _positive_scalar

__all__ = ["Estimator", "estimate", "shift_to_delta", "delta_to_shift"]

_METHODS = ("rls", "rplr", "rpem")
_FORMS = ("shift", "delta")


# orders above this are refused: the covariance alone would be (3 000)² floats, and the
# per-sample cost O(d²); no model of the paper's kind needs more
MAX_ORDER = 1000


def _choice(v, name, choices):
    if not isinstance(v, str) or v not in choices:
        raise InvalidParameterError(f"{name} must be one of {choices}, got {v!r}")
    return v


def _prepare(na, nb, nc, method, form, Ts, forgetting, P0, theta0, max_trace):
    na = _order("na", na, maximum=MAX_ORDER)
    nb = _order("nb", nb, maximum=MAX_ORDER)
    nc = _order("nc", nc, maximum=MAX_ORDER)
    if na == 0 or nb == 0:
        raise InvalidParameterError(f"na and nb must be at least 1, got na={na}, nb={nb}")
    method = _choice(method, "method", _METHODS)
    form = _choice(form, "form", _FORMS)
    if Ts is not None:
        Ts = _positive_scalar("Ts", Ts)
    if form == "delta" and Ts is None:
        raise InvalidParameterError("form='delta' needs the sampling period Ts")
    forgetting = _positive_scalar("forgetting", forgetting)
    if forgetting > 1.0:
        raise InvalidParameterError(f"forgetting factor must be in (0, 1], got {forgetting}")
    d = na + nb + nc
    if np.ndim(P0) == 0:
        P = _positive_scalar("P0", P0) * np.eye(d)
    else:
        P = _as_float_array("P0", P0)
        if P.shape != (d, d):
            raise ShapeError(f"P0 must be a scalar or a ({d}, {d}) matrix, got shape {P.shape}")
    if theta0 is None:
        th = np.zeros(d)
    else:
        th = _as_float_array("theta0", theta0).ravel()
        if th.shape != (d,):
            raise ShapeError(f"theta0 must have length {d}, got shape {np.shape(theta0)}")
    if max_trace is not None:
        max_trace = _positive_scalar("max_trace", max_trace)
    return (na, nb, nc, method, form, Ts, forgetting, np.ascontiguousarray(P), th, max_trace)


def _vector(x, name):
    a = _as_float_array(name, x)
    if a.ndim != 1:
        raise ShapeError(f"{name} must be one-dimensional, got shape {a.shape}")
    return np.ascontiguousarray(a)


class Estimator(_core.Estimator):
    """Streaming ARX / ARMAX estimator, updated sample by sample.

    ``Estimator(na, nb, nc=0, *, method="rls", form="shift", Ts=None, forgetting=1.0,
    P0=100.0, theta0=None, max_trace=None)``

    Parameters
    ----------
    na, nb : int
        Orders of ``A`` and ``B`` (both ``>= 1``, at most :data:`MAX_ORDER` = 1000).
    nc : int, optional
        Order of ``C`` (ARMAX, at most 1000); must be 0 for ``method="rls"``.
    method : {"rls", "rplr", "rpem"}
        Recursive least squares, pseudo-linear regression (extended least squares) or
        prediction error method (gradient filtered by ``1/C(q^-1)``).
    form : {"shift", "delta"}
        Parametrisation: ``(a, b, c)`` of (37) or ``(alpha, beta, gamma)`` of (42).
    Ts : float, optional
        Sampling period, required for ``form="delta"``.
    forgetting : float
        Forgetting factor ``lambda`` in (0, 1].
    P0 : float or (d, d) array_like
        Initial covariance (scalar times identity, or a symmetric positive definite
        matrix), ``d = na + nb + nc``, in the form's parametrisation.
    theta0 : (d,) array_like, optional
        Initial estimates (default zeros), in the form's parametrisation.
    max_trace : float, optional
        Bound on ``tr P`` against wind-up (default ``1e4 tr P0``).

    Attributes
    ----------
    theta : (d,) ndarray
        Current estimate (a copy).
    P : (d, d) ndarray
        Current covariance ``U D U^T``.
    n_skipped : int
        Samples dropped because ``y`` or ``u_prev`` was not finite.
    n_projected : int
        RPEM steps shrunk or dropped to keep ``C`` stable.

    Notes
    -----
    ``update(y, u_prev) -> float`` takes ``y[t]`` and ``u[t-1]`` and returns the
    prediction error ``z[t] - phi[t] @ theta[t-1]`` (delta form: in ``Ts**-na`` units).
    It is a direct call into Rust (well under 1 us).  A non-finite ``y`` or ``u_prev``
    returns NaN and leaves the estimator unchanged (the sample is dropped and counted);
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
        na,
        nb,
        nc=0,
        *,
        method="rls",
        form="shift",
        Ts=None,
        forgetting=1.0,
        P0=100.0,
        theta0=None,
        max_trace=None,
    ):
        args = _prepare(na, nb, nc, method, form, Ts, forgetting, P0, theta0, max_trace)
        return super().__new__(cls, *args)

    def set_theta(self, theta):
        """Replace the estimate.

        Parameters
        ----------
        theta : (d,) array_like
            New estimate in the form's parametrisation (finite, real).

        Raises
        ------
        ShapeError, NonFiniteError, InvalidParameterError
            Wrong length or not 1-D, NaN/inf, complex or non-numeric entries.
        """
        th = _as_float_array("theta", theta)
        if th.ndim != 1:
            raise ShapeError(f"theta must be one-dimensional, got shape {th.shape}")
        super().set_theta(th)


def estimate(
    y,
    u,
    na,
    nb,
    nc=0,
    method="rls",
    form="shift",
    Ts=None,
    forgetting=1.0,
    P0=100.0,
    theta0=None,
    max_trace=None,
):
    """Run an on-line estimator over a record and return the estimate history.

    Parameters
    ----------
    y, u : (N,) array_like
        Output and input records. Sample ``t`` regresses ``y[t]`` on data before
        ``t`` (``y[t-1], ..., u[t-1], ...``); data before the first sample are zero.
    na, nb, nc, method, form, Ts, forgetting, P0, theta0, max_trace
        As for :class:`Estimator`.

    Returns
    -------
    theta : (N, na + nb + nc) ndarray
        Row ``t`` is the estimate after sample ``t``, ordered ``a1..a_na, b1..b_nb,
        c1..c_nc`` (delta form: ``alpha, beta, gamma`` of (42), see the module
        docstring).

    Raises
    ------
    ShapeError
        ``y`` and ``u`` differ in length or are not 1-D; ``P0``/``theta0`` size.
    NonFiniteError
        NaN or infinity in the data, ``P0`` or ``theta0``.
    InvalidParameterError
        Zero orders or orders above ``MAX_ORDER`` (1000), ``nc > 0`` with RLS, ``forgetting`` outside (0, 1], ``Ts <= 0``,
        ``form="delta"`` without ``Ts``, ``P0`` not positive definite.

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
    >>> np.round(lqgltr.estimate(y, u, 2, 2)[-1], 1)
    array([-1.5,  0.7,  1. ,  0.5])
    """
    args = _prepare(na, nb, nc, method, form, Ts, forgetting, P0, theta0, max_trace)
    y = _vector(y, "y")
    u = _vector(u, "u")
    if y.shape != u.shape:
        raise ShapeError(f"y and u must have the same length, got {y.size} and {u.size}")
    return _core.estimate_batch(y, u, *args)


def _poly(x, name):
    return np.ascontiguousarray(_as_float_array(name, x).ravel())


def _finite_polys(names, polys, Ts):
    why = f"the powers of Ts = {Ts:g} in the map are not representable"
    return tuple(_finite_result(n, p, why) for n, p in zip(names, polys))


def shift_to_delta(a, b, c=(), *, Ts):
    """Map shift parameters ``(a, b, c)`` of (37) to the delta parameters of (42).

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
    Ts = _positive_scalar("Ts", Ts)
    out = _core.shift_to_delta(_poly(a, "a"), _poly(b, "b"), _poly(c, "c"), Ts)
    return _finite_polys(("alpha", "beta", "gamma"), out, Ts)


def delta_to_shift(alpha, beta, gamma=(), *, Ts):
    """Inverse of :func:`shift_to_delta`: ``(alpha, beta, gamma)`` to ``(a, b, c)``.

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
