"""Algebraic Riccati equations and stationary Kalman gains.

The solvers run in the Rust core (structure-preserving doubling, Newton
refinement when the doubling result is not at roundoff level, a stability
certificate for every answer); ``method="scipy"`` wraps :mod:`scipy.linalg`
as the reference.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, Optional, Union, overload

import numpy as np
import scipy.linalg
from numpy.typing import ArrayLike

from . import _core
from ._validate import _as_matrix, _finite_result, _positive_scalar
from .errors import (
    ConvergenceError,
    InvalidParameterError,
    NonFiniteError,
    NoStabilizingSolutionError,
    ShapeError,
    SingularMatrixError,
)

__all__ = ["dare", "care", "kalman_gains", "kalman_gains_continuous", "KalmanGains", "RiccatiInfo"]


@dataclass(frozen=True)
class RiccatiInfo:
    """Diagnostics of a Riccati solve.

    Attributes
    ----------
    residual : float
        Relative residual (defined in the Notes of :func:`dare` / :func:`care`).
    iterations : int or None
        Doubling steps plus Newton steps (``None`` for ``method="scipy"``).
    method : str
        ``"native"`` or ``"scipy"``.
    """

    residual: float
    iterations: Optional[int]
    method: str


# Products of up to four data entries appear in the Riccati recursions (aᵀXa with
# X ~ q/(1 - a²), bᵀXb / r, ...): beyond these magnitudes they leave float64.
_BIG, _SMALL = 1e64, 1e-64


def _scale_note(**mats):
    """A hint for a failed solve whose data are extreme in magnitude ("" if they are not)."""
    big = small = None
    for name, m in mats.items():
        if m is None:
            continue
        v = np.abs(np.asarray(m, dtype=float))
        v = v[np.isfinite(v) & (v > 0)]
        if v.size == 0:
            continue
        if v.max() > _BIG and (big is None or v.max() > big[1]):
            big = (name, float(v.max()))
        if v.min() < _SMALL and (small is None or v.min() < small[1]):
            small = (name, float(v.min()))
    parts = []
    if big:
        parts.append(f"{big[0]} has an entry of magnitude {big[1]:.3g}")
    if small:
        parts.append(f"{small[0]} has a nonzero entry of magnitude {small[1]:.3g}")
    if not parts:
        return ""
    return (
        "; note: " + " and ".join(parts) + ", so the intermediate products of the solver "
        "overflow or underflow float64 — the data may be solvable after scaling (e.g. divide "
        "q and r by a common factor, or change the state units)"
    )


def _with_scale_note(exc, **mats):
    note = _scale_note(**mats)
    if not note:
        return exc
    return type(exc)(str(exc) + note)


def _prepare(a, b, q, r, x0, s=None, e=None):
    """float64 2-D arrays of the arguments (conversion only: the native solver checks
    shapes and values, naming the arguments as here)."""
    a = _as_matrix(a, "a", vector_as=None)
    b = _as_matrix(b, "b", vector_as="column")
    q = _as_matrix(q, "q", vector_as=None)
    r = _as_matrix(r, "r", vector_as=None)
    if x0 is not None:
        x0 = _as_matrix(x0, "x0", vector_as=None)
    if s is not None:
        s = _as_matrix(s, "s", vector_as="column")
    if e is not None:
        e = _as_matrix(e, "e", vector_as=None)
    return a, b, q, r, x0, s, e


def _check_shapes(a, b, q, r, s=None, e=None):
    # method="scipy" only: for the native method the Rust core checks the shapes
    n = a.shape[0]
    if a.shape != (n, n) or n == 0:
        raise ShapeError(f"a must be square and non-empty, got shape {a.shape}")
    if b.shape[0] != n or b.shape[1] == 0:
        raise ShapeError(f"b must have shape ({n}, m) with m >= 1, got {b.shape}")
    m = b.shape[1]
    if q.shape != (n, n):
        raise ShapeError(f"q must have shape ({n}, {n}), got {q.shape}")
    if r.shape != (m, m):
        raise ShapeError(f"r must have shape ({m}, {m}), got {r.shape}")
    if s is not None and s.shape != (n, m):
        raise ShapeError(f"s must have shape ({n}, {m}), got {s.shape}")
    if e is not None and e.shape != (n, n):
        raise ShapeError(f"e must have shape ({n}, {n}), got {e.shape}")


def _check_sym_pd(q, r, need_pd=True):
    # method="scipy" only: for the native method the Rust core checks the same
    for name, m in (("q", q), ("r", r)):
        if np.linalg.norm(m - m.T) > 100 * np.finfo(float).eps * np.linalg.norm(m):
            raise InvalidParameterError(f"{name} is not symmetric")
    if not need_pd:
        # the DARE takes a singular R (R + BᵀXB is what must be invertible), not an indefinite one
        lam = np.linalg.eigvalsh((r + r.T) / 2)
        if np.any(lam < -1e3 * np.finfo(float).eps * np.linalg.norm(r)):
            raise InvalidParameterError(
                "r is not positive semidefinite (a DARE needs R ≥ 0; R may be singular)")
        return
    try:
        np.linalg.cholesky((r + r.T) / 2)
    except np.linalg.LinAlgError:
        raise InvalidParameterError("r is not positive definite") from None


def _terms(a, b, s, e):
    n, m = b.shape
    return (np.zeros((n, m)) if s is None else s), (np.eye(n) if e is None else e)


def _dare_residual(a, b, q, r, x, s=None, e=None):
    """Relative residual of the (general) DARE (Notes of :func:`dare`)."""
    s, e = _terms(a, b, s, e)
    axa = a.T @ x @ a
    exe = e.T @ x @ e
    w = b.T @ x @ a + s.T
    term = w.T @ np.linalg.solve(r + b.T @ x @ b, w)
    res = axa - exe - term + q
    den = sum(np.linalg.norm(t) for t in (q, axa, exe, term))
    return float(np.linalg.norm(res) / den) if den > 0 else float(np.linalg.norm(res))


def _care_residual(a, b, q, r, x, s=None, e=None):
    """Relative residual of the (general) CARE (Notes of :func:`care`)."""
    # XGX = FᵀF with F = L⁻¹(BᵀXE + Sᵀ), R = LLᵀ: accurate also for ill-conditioned R
    # (forming R⁻¹BᵀX loses cond(R)·ε, the factor only cond(L)·ε)
    s, e = _terms(a, b, s, e)
    exa = e.T @ x @ a
    lower = np.linalg.cholesky((r + r.T) / 2)
    f = scipy.linalg.solve_triangular(lower, b.T @ x @ e + s.T, lower=True)
    xgx = f.T @ f
    res = exa.T + exa - xgx + q
    den = np.linalg.norm(q) + 2 * np.linalg.norm(exa) + np.linalg.norm(xgx)
    return float(np.linalg.norm(res) / den) if den > 0 else float(np.linalg.norm(res))


def _closed_loop_margin(kind, a, b, r, x, s=None, e=None):
    """Stability margin of the closed loop ``E⁻¹(A − BK)`` of ``x``: ``1 − max|λ|``
    (DARE) or ``−max Re λ`` (CARE), against the tolerance the native solver uses
    (``8ε‖E⁻¹(A − BK)‖_F``)."""
    s, e = _terms(a, b, s, e)
    if kind == "dare":
        k = np.linalg.solve(r + b.T @ x @ b, b.T @ x @ a + s.T)
    else:
        k = np.linalg.solve(r, b.T @ x @ e + s.T)
    ac = np.linalg.solve(e, a - b @ k)
    lam = np.linalg.eigvals(ac)
    tol = 8 * np.finfo(float).eps * max(float(np.linalg.norm(ac)), 1.0 if kind == "dare" else 0.0)
    margin = 1 - np.max(np.abs(lam)) if kind == "dare" else -np.max(lam.real)
    return float(margin), float(tol)


# The residual above which method="scipy" refuses SciPy's answer: the native solver's
# acceptance threshold.
_ACCEPT = 1e-8


def _check_scipy_answer(kind, a, b, q, r, x, s, e):
    """The checks the native solver makes of its own answer, applied to SciPy's X:
    finite, residual <= 1e-8, ``R + BᵀXB`` nonsingular (DARE), closed loop stabilising.
    Returns the relative residual; raises the native solver's typed errors."""
    if not np.all(np.isfinite(x)):
        raise NoStabilizingSolutionError("scipy returned a non-finite solution")
    try:
        resid = _dare_residual if kind == "dare" else _care_residual
        residual = resid(a, b, q, r, x, s, e)
        margin, tol = _closed_loop_margin(kind, a, b, r, x, s, e)
    except np.linalg.LinAlgError as exc:
        raise NoStabilizingSolutionError(f"scipy's solution cannot be checked: {exc}") from None
    if not np.isfinite(residual) or not margin > tol:
        where = "unit circle" if kind == "dare" else "imaginary axis"
        raise NoStabilizingSolutionError(
            f"scipy returned a solution that is not stabilising (closed-loop eigenvalue within "
            f"{-margin if margin < 0 else margin:.3g} of the {where}, or beyond it)")
    if residual > _ACCEPT:
        raise ConvergenceError(
            f"scipy returned a solution with relative residual {residual:.3e} (> {_ACCEPT:.0e})")
    return residual


_F64 = np.dtype(np.float64)


def _is_f64_matrix(x):
    # passed to the core as is: it checks shapes, finiteness, symmetry, r > 0
    return type(x) is np.ndarray and x.dtype == _F64 and x.ndim == 2


def _solve(kind, a, b, q, r, method, x0, return_info, s=None, e=None):
    """The solver of :func:`dare` (``kind="dare"``) and :func:`care` (``kind="care"``)."""
    if method != "native" and x0 is not None:
        raise InvalidParameterError("x0 is only supported by method='native'")
    iterations: Optional[int]
    if method == "native":
        fn = _core.dare if kind == "dare" else _core.care
        if not (
            _is_f64_matrix(a) and _is_f64_matrix(b) and _is_f64_matrix(q) and _is_f64_matrix(r)
            and (x0 is None or _is_f64_matrix(x0)) and s is None and e is None
        ):
            a, b, q, r, x0, s, e = _prepare(a, b, q, r, x0, s, e)
        try:
            if s is None and e is None:
                x, residual, iterations = fn(a, b, q, r, x0)
            else:
                x, residual, iterations = fn(a, b, q, r, x0, s, e)
        except (NoStabilizingSolutionError, ConvergenceError) as exc:
            raise _with_scale_note(exc, a=a, b=b, q=q, r=r, s=s, e=e) from None
        if return_info:
            return x, RiccatiInfo(residual=residual, iterations=iterations, method=method)
        return x
    a, b, q, r, x0, s, e = _prepare(a, b, q, r, x0, s, e)
    if method == "scipy":
        _check_shapes(a, b, q, r, s, e)
        _check_sym_pd(q, r, need_pd=kind == "care")
        solver = scipy.linalg.solve_discrete_are if kind == "dare" else scipy.linalg.solve_continuous_are
        try:
            with np.errstate(all="ignore"):
                x = solver(a, b, q, r, e=e, s=s)
        except ValueError as exc:  # SciPy's argument checks (e.g. "r is numerically singular")
            if isinstance(exc, np.linalg.LinAlgError):
                raise NoStabilizingSolutionError(f"scipy: {exc}") from None
            raise InvalidParameterError(f"scipy: {exc}") from None
        except np.linalg.LinAlgError as exc:
            raise NoStabilizingSolutionError(f"scipy: {exc}") from None
        with np.errstate(all="ignore"):
            residual = _check_scipy_answer(kind, a, b, q, r, x, s, e)
        iterations = None
    else:
        raise InvalidParameterError(f"method must be 'native' or 'scipy', got {method!r}")
    if return_info:
        return x, RiccatiInfo(residual=residual, iterations=iterations, method=method)
    return x


@overload
def dare(
    a: ArrayLike, b: ArrayLike, q: ArrayLike, r: ArrayLike, method: str = ..., *,
    s: Optional[ArrayLike] = ..., e: Optional[ArrayLike] = ..., x0: Optional[ArrayLike] = ...,
    return_info: Literal[False] = ...,
) -> np.ndarray: ...
@overload
def dare(
    a: ArrayLike, b: ArrayLike, q: ArrayLike, r: ArrayLike, method: str = ..., *,
    s: Optional[ArrayLike] = ..., e: Optional[ArrayLike] = ..., x0: Optional[ArrayLike] = ...,
    return_info: Literal[True],
) -> tuple[np.ndarray, RiccatiInfo]: ...
@overload
def dare(
    a: ArrayLike, b: ArrayLike, q: ArrayLike, r: ArrayLike, method: str = ..., *,
    s: Optional[ArrayLike] = ..., e: Optional[ArrayLike] = ..., x0: Optional[ArrayLike] = ...,
    return_info: bool = ...,
) -> Union[np.ndarray, tuple[np.ndarray, RiccatiInfo]]: ...
def dare(
    a: ArrayLike, b: ArrayLike, q: ArrayLike, r: ArrayLike, method: str = "native", *,
    s: Optional[ArrayLike] = None, e: Optional[ArrayLike] = None, x0: Optional[ArrayLike] = None,
    return_info: bool = False,
) -> Union[np.ndarray, tuple[np.ndarray, RiccatiInfo]]:
    r"""Solve the discrete-time algebraic Riccati equation (DARE).

    .. math:: A^T X A - X - A^T X B (R + B^T X B)^{-1} B^T X A + Q = 0

    Same argument order and meaning as :func:`scipy.linalg.solve_discrete_are`.
    The Kalman equation (5) is this DARE for ``(F.T, H.T, Sw, Sv)``.

    Parameters
    ----------
    a : (N, N) array_like
        State matrix.
    b : (N, M) array_like
        Input matrix; a 1-D array of length N is taken as a single input column.
    q : (N, N) array_like
        Symmetric state weight (a scalar for N = 1).
    r : (M, M) array_like
        Symmetric positive semidefinite input weight (a scalar for M = 1). A
        singular ``r`` (``r = 0``: the cheap-control limit) is accepted when
        ``R + BᵀXB`` is nonsingular at the solution.
    method : {"native", "scipy"}, optional
        ``"native"`` (default): the Rust solver. ``"scipy"``: the reference
        :func:`scipy.linalg.solve_discrete_are`, whose answer is checked like the
        native one (residual, closed loop) and refused with the same typed errors.
    s : (N, M) array_like, optional
        Cross term (SciPy's ``s``): the equation becomes
        ``AᵀXA - EᵀXE - (AᵀXB + S)(R + BᵀXB)⁻¹(BᵀXA + Sᵀ) + Q = 0``, the gain
        ``K = (R + BᵀXB)⁻¹(BᵀXA + Sᵀ)``.
    e : (N, N) array_like, optional
        Nonsingular descriptor matrix (SciPy's ``e``); the closed loop is the
        pencil ``A - BK - λE``.
    x0 : (N, N) array_like, optional
        Warm start (native only): Newton from ``x0`` if it stabilises the new
        data, otherwise a cold solve.
    return_info : bool, optional
        Also return a :class:`RiccatiInfo` (relative residual, iterations).

    Returns
    -------
    x : (N, N) ndarray
        The stabilising solution: ``ρ(A - B K) < 1`` with
        ``K = (R + BᵀXB)⁻¹BᵀXA``.
    info : RiccatiInfo
        Only if ``return_info`` is true.

    Raises
    ------
    ShapeError
        Shapes do not fit together.
    NonFiniteError
        An argument holds NaN or infinity.
    InvalidParameterError
        ``q`` or ``r`` is not symmetric, ``r`` is not positive semidefinite (or
        singular with ``B`` rank deficient on its null space), ``e`` is singular,
        an argument is complex, or ``method`` is unknown.
    NoStabilizingSolutionError
        No stabilising solution (eigenvalues of the symplectic pencil on or
        near the unit circle, ``(A, B)`` not stabilisable), or a solution that
        overflows float64 (the message says so).
    ConvergenceError
        Newton refinement stalled above relative residual 1e-8 (or, with
        ``method="scipy"``, SciPy's answer has a residual above 1e-8), or the
        residual cannot be evaluated that accurately in float64 (``R + BᵀXB``
        too ill-conditioned at the answer: ``κ₁ ε`` above 1e-6 of the terms; or,
        with ``e``, the rounding of the products with ``X`` above 1e-6 of them).

    Notes
    -----
    **Which method solves what** (native). Small single-input data
    (``N ≤ 4``, ``M = 1``, ``r > 0``, no ``s``/``e``) and the adaptive loop's
    designs: doubling (SDA) and Newton with direct Kronecker solves, below.
    Everything else, and any of those whose doubling answer is not at a
    relative residual of 1e-13: the general path of ``rust/src/riccati/general.rs``
    — the data are reduced to the standard form (``E⁻¹A``, ``E⁻¹B``; a singular
    ``R`` shifted by ``X = Z + ρI``, which gives ``R + ρBᵀB > 0``; the cross term
    eliminated), a start is taken from SDA, from SDA on ``Q + δI``, or from the
    matrix sign function of the Cayley image of the symplectic pencil, in that
    order, and Newton (Hewer) on the *original* data (``s``, ``e``, singular
    ``R``) finishes, its Stein equations solved by Bartels–Stewart on the real
    Schur form of ``E⁻¹(A - BK)``, whose eigenvalues must be inside the unit disk
    by more than ``8ε‖·‖_F``. Data so extreme that every start fails are solved
    once more with ``q, r, s`` scaled by a power of two. ``RiccatiInfo.residual``
    is the relative residual below (with ``E`` and ``S``:
    ``‖Res‖_F / (‖Q‖_F + ‖AᵀXA‖_F + ‖EᵀXE‖_F + ‖(AᵀXB+S)(R+BᵀXB)⁻¹(BᵀXA+Sᵀ)‖_F)``);
    with ``e`` it is at least the rounding bound of its float64 evaluation, so that a
    residual that rounds to 0 is not reported as 0).

    The fast path writes the DARE in the symplectic form
    :math:`X = A^TX(I + GX)^{-1}A + Q`, :math:`G = BR^{-1}B^T` (from the
    Cholesky factor of :math:`R`), and runs the structure-preserving doubling
    algorithm (SDA) [1]_ from :math:`A_0 = A, G_0 = G, H_0 = Q`:

    .. math::

        W_k = I + G_kH_k,\quad A_{k+1} = A_kW_k^{-1}A_k,\quad
        G_{k+1} = G_k + A_kW_k^{-1}G_kA_k^T,\quad
        H_{k+1} = H_k + A_k^TH_kW_k^{-1}A_k .

    :math:`H_k \to X` and :math:`A_k \to 0` quadratically; :math:`A_k \to 0`
    certifies that :math:`X` is the stabilising solution. Doubling stops when
    :math:`\|A_k\|_F \le 10^{-9}`, or when :math:`H` no longer moves and
    :math:`\|A_k\|_F \le 10^{-6}`. Overflow of :math:`A_k`, or 53 doublings
    without :math:`A_k \to 0` (pencil eigenvalues within about ten roundoffs
    of the unit circle), raise :class:`NoStabilizingSolutionError`.

    Newton (Hewer) refinement [2]_ follows only when SDA's relative residual
    is above :math:`4N\varepsilon`: :math:`X \leftarrow X + \Delta` with
    :math:`\Delta = A_c^T\Delta A_c + \mathrm{Res}(X)`,
    :math:`A_c = A - BK`. It stops when the residual is at most
    :math:`4N\varepsilon` and the last correction was below
    :math:`10^{-8}\|X\|_F`, or when the residual stagnates at its roundoff
    floor. The Stein equations are solved directly (packed symmetric
    Kronecker system) for :math:`N \le 4`, by squared Smith doubling
    otherwise; the closed loop of every iterate is checked by the Jury
    conditions for :math:`N \le 3`, and Smith doubling proves
    :math:`\rho(A_c) < 1` for a start that is not yet certified
    (:math:`\|A_c^{2^k}\|_F < 1`). With ``x0``, Newton starts from ``x0`` if
    it is proved stabilising and falls back to the cold solve otherwise.
    When SDA returns a non-stabilising solution (``Q`` zero on an unstable
    mode), SDA runs on :math:`Q + \delta I` and Newton on the original data
    finishes from there.

    The reported relative residual is

    .. math:: \frac{\|\mathrm{Res}(X)\|_F}{\|Q\|_F + \|A^TXA\|_F + \|X\|_F +
              \|A^TXB(R+B^TXB)^{-1}B^TXA\|_F}

    References
    ----------
    .. [1] E. K.-W. Chu, H.-Y. Fan, W.-W. Lin, "A structure-preserving doubling
       algorithm for discrete-time algebraic Riccati equations", Linear Algebra
       Appl. 396 (2005) 55-80.
    .. [2] G. A. Hewer, "An iterative technique for the computation of the
       steady state gains for the discrete optimal regulator", IEEE Trans.
       Automat. Control 16 (1971) 382-384.

    Examples
    --------
    >>> import numpy as np, lqgltr
    >>> x = lqgltr.dare([[2.0]], [[1.0]], [[1.0]], [[1.0]])
    >>> bool(np.isclose(x[0, 0], 2 + np.sqrt(5)))
    True
    """
    return _solve("dare", a, b, q, r, method, x0, return_info, s=s, e=e)


@overload
def care(
    a: ArrayLike, b: ArrayLike, q: ArrayLike, r: ArrayLike, method: str = ..., *,
    s: Optional[ArrayLike] = ..., e: Optional[ArrayLike] = ..., x0: Optional[ArrayLike] = ...,
    return_info: Literal[False] = ...,
) -> np.ndarray: ...
@overload
def care(
    a: ArrayLike, b: ArrayLike, q: ArrayLike, r: ArrayLike, method: str = ..., *,
    s: Optional[ArrayLike] = ..., e: Optional[ArrayLike] = ..., x0: Optional[ArrayLike] = ...,
    return_info: Literal[True],
) -> tuple[np.ndarray, RiccatiInfo]: ...
@overload
def care(
    a: ArrayLike, b: ArrayLike, q: ArrayLike, r: ArrayLike, method: str = ..., *,
    s: Optional[ArrayLike] = ..., e: Optional[ArrayLike] = ..., x0: Optional[ArrayLike] = ...,
    return_info: bool = ...,
) -> Union[np.ndarray, tuple[np.ndarray, RiccatiInfo]]: ...
def care(
    a: ArrayLike, b: ArrayLike, q: ArrayLike, r: ArrayLike, method: str = "native", *,
    s: Optional[ArrayLike] = None, e: Optional[ArrayLike] = None, x0: Optional[ArrayLike] = None,
    return_info: bool = False,
) -> Union[np.ndarray, tuple[np.ndarray, RiccatiInfo]]:
    r"""Solve the continuous-time algebraic Riccati equation (CARE).

    .. math:: A^T X + X A - X B R^{-1} B^T X + Q = 0

    Same argument order and meaning as :func:`scipy.linalg.solve_continuous_are`;
    the control and filter Riccati equations (32), (35) are of this form.

    Parameters
    ----------
    a : (N, N) array_like
        State matrix.
    b : (N, M) array_like
        Input matrix; a 1-D array of length N is taken as a single input column.
    q : (N, N) array_like
        Symmetric state weight (a scalar for N = 1).
    r : (M, M) array_like
        Symmetric positive definite input weight (a scalar for M = 1).
    method : {"native", "scipy"}, optional
        ``"native"`` (default): the Rust solver; ``"scipy"``: the reference
        :func:`scipy.linalg.solve_continuous_are`, checked as in :func:`dare`.
    s : (N, M) array_like, optional
        Cross term (SciPy's ``s``):
        ``AᵀXE + EᵀXA - (EᵀXB + S)R⁻¹(BᵀXE + Sᵀ) + Q = 0``,
        ``K = R⁻¹(BᵀXE + Sᵀ)``.
    e : (N, N) array_like, optional
        Nonsingular descriptor matrix (SciPy's ``e``).
    x0 : (N, N) array_like, optional
        Warm start (native only): Newton (Kleinman) from ``x0`` if
        ``A - B R⁻¹ Bᵀ x0`` is Hurwitz, otherwise a cold solve.
    return_info : bool, optional
        Also return a :class:`RiccatiInfo`.

    Returns
    -------
    x : (N, N) ndarray
        The stabilising solution: ``A - B R⁻¹ Bᵀ X`` is Hurwitz.
    info : RiccatiInfo
        Only if ``return_info`` is true.

    Raises
    ------
    ShapeError, NonFiniteError, InvalidParameterError
        As for :func:`dare`; also ``r`` numerically singular (smallest singular
        value below ``ε‖R‖₁``, SciPy's criterion): ``R⁻¹`` is not determined.
    NoStabilizingSolutionError
        No stabilising solution (Hamiltonian eigenvalues on or near the
        imaginary axis, ``(A, B)`` not stabilisable).
    ConvergenceError
        Newton refinement stalled above relative residual 1e-8, or the residual
        cannot be evaluated that accurately in float64 (``R`` too ill-conditioned, or
        ``E`` so nearly singular that the products with the huge ``X`` lose the
        residual: the rounding bound of ``RiccatiInfo.residual`` above 1e-6).

    Notes
    -----
    **Which method solves what** (native): as in :func:`dare` — the fast path
    below for small single-input data and the loop's designs, the general path
    otherwise (reduction of ``E`` and ``S``, starts from SDA after the Cayley
    transform, SDA on ``Q + δI`` or the matrix sign function of the Hamiltonian,
    then Newton–Kleinman on the original data with Bartels–Stewart Lyapunov
    solves and a Schur-form stability check: every eigenvalue of
    ``E⁻¹(A - BK)`` left of ``-8ε‖·‖_F``). ``r`` must be positive definite.
    Data so extreme that every start fails (``r = 1e-320``) are solved once
    more with ``q, r, s`` scaled by a power of two.

    The fast path maps the Hamiltonian to a symplectic pencil by the
    Cayley transform :math:`\lambda \mapsto (\lambda+\gamma)/(\lambda-\gamma)`,
    :math:`\gamma = 1.01\sqrt{\|A\|_F^2 + \|G\|_F\|Q\|_F}`, which sends the open
    left half plane into the unit disk:

    .. math::

        A_\gamma = A - \gamma I,\quad W = A_\gamma^T + QA_\gamma^{-1}G,\quad
        A_0 = I + 2\gamma W^{-T},\quad G_0 = 2\gamma A_\gamma^{-1}GW^{-1},\quad
        H_0 = 2\gamma W^{-1}QA_\gamma^{-1},

    and solves it by SDA with the stopping rules of :func:`dare`.
    Newton (Kleinman) refinement [1]_ follows when SDA's relative residual is
    above :math:`4N\varepsilon`: :math:`X \leftarrow X + \Delta`,
    :math:`A_c^T\Delta + \Delta A_c + \mathrm{Res}(X) = 0`,
    :math:`A_c = A - GX`, with the stopping rules of :func:`dare`. The
    Lyapunov equations are solved directly (packed Kronecker system) for
    :math:`N \le 4`; otherwise they are mapped to Stein form by
    :math:`A_d = (A_c - pI)^{-1}(A_c + pI)`, :math:`p = \|A_c\|_F/\sqrt{N}`,
    and solved by squared Smith doubling, which proves :math:`A_c` Hurwitz.
    For :math:`N \le 3` the Routh–Hurwitz conditions check every iterate.
    :math:`XGX` and :math:`GX` are formed from :math:`F = L^{-1}B^TX`,
    :math:`R = LL^T` (:math:`XGX = F^TF`), never from an explicit :math:`G`,
    which keeps the residual accurate on badly scaled data. Warm start and
    the fallback for degenerate ``q`` are as in :func:`dare`. Relative
    residual:

    .. math:: \frac{\|\mathrm{Res}(X)\|_F}{\|Q\|_F + 2\|A^TX\|_F + \|XGX\|_F}

    For ill-conditioned ``r`` (condition number about 1e8 and above) this
    residual cannot be evaluated in double precision to better than about
    1e-10, for any solver's :math:`X`.

    References
    ----------
    .. [1] D. L. Kleinman, "On an iterative technique for Riccati equation
       computations", IEEE Trans. Automat. Control 13 (1968) 114-115.
    .. [2] E. K.-W. Chu, H.-Y. Fan, W.-W. Lin, "A structure-preserving doubling
       algorithm for discrete-time algebraic Riccati equations", Linear Algebra
       Appl. 396 (2005) 55-80.

    Examples
    --------
    >>> import numpy as np, lqgltr
    >>> x = lqgltr.care([[1.0]], [[1.0]], [[1.0]], [[1.0]])
    >>> bool(np.isclose(x[0, 0], 1 + np.sqrt(2)))
    True
    """
    return _solve("care", a, b, q, r, method, x0, return_info, s=s, e=e)


@dataclass(frozen=True)
class KalmanGains:
    """Stationary Kalman gains in the scaling of one formulation.

    The result of :func:`kalman_gains`, :func:`kalman_gains_continuous`,
    :func:`lqgltr.discrete_filter_gains`, :func:`lqgltr.continuous_filter_gain` and
    :attr:`lqgltr.LQGProblem.filter_gains`.

    Attributes
    ----------
    Kp : (N, P) ndarray
        Predictor gain in the scaling of ``form``: ``Kp`` (4) (shift), ``Kpδ = Kp/Ts``
        (delta), or the continuous gain ``K`` (predictor and filter coincide).
    Kf : (N, P) ndarray
        Filter gain in the scaling of ``form``: ``Kf`` (8) (``Kp = F Kf``),
        ``Kfδ = Kf/Ts`` (``Kpδ = (I + Ts Fδ) Kfδ``), or ``K_f^c`` (36).
    P : (N, N) ndarray or None
        Stabilising solution of the Riccati equation (5) (the one-step prediction error
        covariance), or ``P_μ`` of (35); ``None`` when the gains were given, not designed.
    S : (P, P) ndarray or None
        Innovation covariance ``H P Hᵀ + Sv`` (discrete) or the measurement-noise
        intensity ``V`` (continuous); ``None`` when the gains were given.
    Kp_delta, Kf_delta : (N, P) ndarray or None
        Delta-form gains ``Kp/Ts``, ``Kf/Ts`` of (21)-(22): set by :func:`kalman_gains`
        when ``Ts`` is given, and for ``form="delta"`` (then they are ``Kp``, ``Kf``).
    F_delta : (N, N) ndarray or None
        ``Fδ = (F - I)/Ts``, set with ``Kp_delta``; ``Kp_delta = (I + Ts F_delta) Kf_delta``.
    Ts : float or None
        The sampling period of the delta form.
    form : {"shift", "delta", "continuous"}
        The formulation whose scaling ``Kp`` and ``Kf`` are in.
    """

    Kp: np.ndarray
    Kf: np.ndarray
    P: Optional[np.ndarray]
    S: Optional[np.ndarray] = None
    Kp_delta: Optional[np.ndarray] = None
    Kf_delta: Optional[np.ndarray] = None
    F_delta: Optional[np.ndarray] = None
    Ts: Optional[float] = None
    form: str = "shift"


def kalman_gains(
    F: ArrayLike, H: ArrayLike, Sw: ArrayLike, Sv: ArrayLike, Ts: Optional[float] = None, *,
    Swv: Optional[ArrayLike] = None,
) -> KalmanGains:
    r"""Stationary Kalman predictor and filter gains.

    Model: ``x[t+1] = F x[t] + G u[t] + w[t]``, ``y[t] = H x[t] + v[t]``,
    ``E wwᵀ = Sw``, ``E vvᵀ = Sv``, ``E wvᵀ = Swv`` (default 0).

    Parameters
    ----------
    F : (N, N) array_like
        State matrix (may be singular).
    H : (P, N) array_like
        Output matrix; a 1-D array of length N is one output row.
    Sw : (N, N) array_like
        Process noise covariance (symmetric).
    Sv : (P, P) array_like
        Measurement noise covariance (symmetric positive semidefinite; a scalar
        for P = 1). A singular ``Sv`` (noise-free outputs) is accepted when the
        innovation covariance ``HPHᵀ + Sv`` is positive definite.
    Ts : float, optional
        Sampling period; when given, the delta-form gains are returned too.
    Swv : (N, P) array_like, optional
        Cross covariance ``E w vᵀ`` of correlated process and measurement noise
        (python-control's ``NN`` of ``dlqe``); a 1-D array of length N for P = 1.

    Returns
    -------
    KalmanGains
        ``form="shift"``: ``.Kp``, ``.Kf``, ``.P``, ``.S`` and, with ``Ts``,
        ``.Kp_delta``, ``.Kf_delta``, ``.F_delta``.

    Raises
    ------
    ShapeError, NonFiniteError
        Bad shapes or values; ``NonFiniteError`` also when ``Ts`` is so small that
        the delta-form gains ``Kp/Ts`` overflow float64.
    InvalidParameterError
        ``Sw``/``Sv`` not symmetric, ``Sv`` not positive semidefinite, or
        ``Ts <= 0`` / non-finite.
    NoStabilizingSolutionError
        (5) has no stabilising solution (``(F, H)`` not detectable, ...).

    Notes
    -----
    ``P`` solves (5)
    ``P = FPFᵀ + Sw - (FPHᵀ + Swv)(HPHᵀ + Sv)⁻¹(HPFᵀ + Swvᵀ)``, computed as the
    dual DARE ``dare(F.T, H.T, Sw, Sv, s=Swv)``. Then ``S = HPHᵀ + Sv``,
    ``Kp = (F P Hᵀ + Swv) S⁻¹`` (4) and ``Kf = P Hᵀ S⁻¹`` (8), so
    ``Kp = F Kf + Swv S⁻¹`` (``Kp = F Kf`` without cross covariance); ``Kf`` is
    never formed as ``F⁻¹ Kp``. Delta form (21)-(22): ``Kf_delta = Kf/Ts``,
    ``Kp_delta = Kp/Ts``, ``F_delta = (F - I)/Ts``.
    """
    F = _as_matrix(F, "F", vector_as=None)
    H = _as_matrix(H, "H", vector_as="row")
    Sw = _as_matrix(Sw, "Sw", vector_as=None)
    Sv = _as_matrix(Sv, "Sv", vector_as=None)
    if Ts is not None:
        Ts = _positive_scalar("Ts", Ts)
    if Swv is None:
        try:
            Kp, Kf, P, S = _core.kalman_gains(F, H, Sw, Sv)
        except (NoStabilizingSolutionError, ConvergenceError) as exc:
            raise _with_scale_note(exc, F=F, H=H, Sw=Sw, Sv=Sv) from None
    else:
        Swv = _as_matrix(Swv, "Swv", vector_as="column")
        if F.ndim == 2 and H.ndim == 2 and Swv.shape != (F.shape[0], H.shape[0]):
            raise ShapeError(f"Swv must have shape ({F.shape[0]}, {H.shape[0]}), got {Swv.shape}")
        if H.shape[1] != F.shape[0]:
            raise ShapeError(f"H must have {F.shape[0]} columns, got shape {H.shape}")
        P = dare(F.T, H.T, Sw, Sv, s=Swv)
        S = H @ P @ H.T + Sv
        S = (S + S.T) / 2
        try:
            lower = np.linalg.cholesky(S)
        except np.linalg.LinAlgError:
            raise SingularMatrixError("innovation covariance HPHᵀ + Sv is not positive definite") from None
        Kf = scipy.linalg.cho_solve((lower, True), H @ P).T  # (8)
        Kp = scipy.linalg.cho_solve((lower, True), H @ P @ F.T + Swv.T).T  # (4)
    if Ts is None:
        return KalmanGains(Kp=Kp, Kf=Kf, P=P, S=S)
    n = F.shape[0]
    why = f"Ts = {Ts:g} is too small for the delta-form gains Kp/Ts"
    with np.errstate(over="ignore", invalid="ignore"):
        kpd, kfd, fd = Kp / Ts, Kf / Ts, (F - np.eye(n)) / Ts
    return KalmanGains(
        Kp=Kp, Kf=Kf, P=P, S=S,
        Kp_delta=_finite_result("Kp_delta", kpd, why), Kf_delta=_finite_result("Kf_delta", kfd, why),
        F_delta=_finite_result("F_delta", fd, why), Ts=Ts,
    )


def kalman_gains_continuous(
    A: ArrayLike, C: ArrayLike, W: ArrayLike, V: ArrayLike, *, N: Optional[ArrayLike] = None
) -> KalmanGains:
    r"""Stationary continuous-time Kalman(-Bucy) gain.

    Model: ``ẋ = A x + B u + w``, ``y = C x + v`` with white noise intensities
    ``E w wᵀ = W δ``, ``E v vᵀ = V δ``, ``E w vᵀ = N δ`` (python-control's
    ``lqe(A, I, C, W, V, N)``).

    Parameters
    ----------
    A : (N, N) array_like
    C : (P, N) array_like
        A 1-D array of length N is one output row.
    W : (N, N) array_like
        Process noise intensity (symmetric).
    V : (P, P) array_like
        Measurement noise intensity (symmetric positive definite; a scalar for P = 1).
    N : (N, P) array_like, optional
        Cross intensity (default 0).

    Returns
    -------
    KalmanGains
        ``form="continuous"``: ``Kp = Kf = K = (P Cᵀ + N) V⁻¹`` (in continuous time
        predictor and filter coincide), ``P`` the stabilising solution of
        ``A P + P Aᵀ - (P Cᵀ + N) V⁻¹ (C P + Nᵀ) + W = 0``, and ``S = V``.

    Raises
    ------
    ShapeError, NonFiniteError, InvalidParameterError
        As for :func:`care`.
    NoStabilizingSolutionError
        ``(A, C)`` not detectable, or no stabilising solution.

    Notes
    -----
    The dual CARE ``care(A.T, C.T, W, V, s=N)``; the paper's (35)-(36)
    (:func:`lqgltr.continuous_filter_gain`) is the case ``V = μ I``, ``N = 0``.
    """
    A = _as_matrix(A, "A", vector_as=None)
    C = _as_matrix(C, "C", vector_as="row")
    W = _as_matrix(W, "W", vector_as=None)
    V = _as_matrix(V, "V", vector_as=None)
    if N is not None:
        N = _as_matrix(N, "N", vector_as="column")
    if C.shape[1] != A.shape[0]:
        raise ShapeError(f"C must have {A.shape[0]} columns, got shape {C.shape}")
    P = care(A.T, C.T, W, V, s=N)
    rhs = C @ P + (0 if N is None else N.T)
    K = np.linalg.solve(V, rhs).T
    if not np.all(np.isfinite(K)):
        raise NonFiniteError("the Kalman gain (P Cᵀ + N) V⁻¹ overflows float64")
    return KalmanGains(Kp=K, Kf=K, P=P, S=V, form="continuous")
