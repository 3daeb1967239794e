"""Linear models: continuous and discrete state space, ARMAX polynomials.

Three time bases are used throughout the package (``docs/conventions.md``):

* continuous time, ``ẋ = A x + B u``, ``y = C x + D u``, variable ``s``;
* shift form, ``x[t+1] = F x[t] + G u[t]``, ``y[t] = H x[t] + D u[t]``,
  variable ``z`` (eq. (2));
* delta form, ``δx[t] = Fδ x[t] + Gδ u[t]`` with ``δx[t] = (x[t+1] - x[t])/Ts``,
  ``Fδ = (F - I)/Ts``, ``Gδ = G/Ts``, ``H`` and ``D`` unchanged, variable
  ``γ = (z - 1)/Ts`` (section 4 of the paper).

Every state-space object may carry an innovation (noise-input) gain ``K``,
``x[t+1] = F x[t] + G u[t] + K e[t]``, ``y[t] = H x[t] + D u[t] + e[t]`` — the
form (38)-(39) of an ARMAX model.  ``K`` is converted together with ``G``
(``Kδ = K/Ts``, as ``Kpδ = Kp/Ts`` after (22)) and is *not* part of the
``u → y`` frequency response; :meth:`DiscreteStateSpace.innovation_model`
gives the ``e → y`` system.

:class:`ARMAX` holds the polynomials of eq. (37) in the backward shift
operator and converts them to the innovation form (38)-(39) and to the delta
parametrisation (42), generalised to any order.

All objects are immutable: the matrices are float64 copies marked read-only.
Conversions to and from python-control and :mod:`scipy.signal` live in
:mod:`lqgltr.interop`; the methods here delegate to it.
"""

from __future__ import annotations

import math
from numbers import Real

import numpy as np
import scipy.linalg

from ._validate import (  # noqa: F401  (re-exported for code that imported them from here)
    _as_float_array,
    _readonly,
    _square,
    _input_matrix,
    _output_matrix,
    _feedthrough,
    _gain,
    _scalar_item,
    _positive_scalar,
    _nonneg_scalar,
    _vector,
    _omega,
    _finite_result,
    _order,
    _tol,
)
from .errors import InvalidParameterError, NonFiniteError, ShapeError, SingularMatrixError

__all__ = [
    "StateSpace",
    "DiscreteStateSpace",
    "ARMAX",
    "shift_to_delta",
    "delta_to_shift",
    "zoh",
]

_FORMS = ("shift", "delta")


# ----------------------------------------------------------------------------
# numerical kernels
# ----------------------------------------------------------------------------


def _evaluate(A, B, C, D, points):
    """``C (λI - A)^-1 B + D`` for every λ in ``points``: (N, p, m) complex."""
    n = A.shape[0]
    lam = np.asarray(points, dtype=complex).reshape(-1)
    M = lam[:, None, None] * np.eye(n) - A  # (N, n, n)
    try:
        X = np.linalg.solve(M, np.broadcast_to(B.astype(complex), (lam.size,) + B.shape))
    except np.linalg.LinAlgError:
        raise SingularMatrixError(
            "an evaluation point coincides with a pole (λI - A is singular); "
            "the transfer function is infinite there"
        ) from None
    return C @ X + D


def _transmission_zeros(A, B, C, D):
    """Finite transmission zeros of a square system.

    The zeros are the finite generalised eigenvalues of the Rosenbrock pencil
    ``λ [[I, 0], [0, 0]] - [[A, B], [C, D]]``.  The QZ algorithm returns the
    infinite ones only approximately (a Jordan block at infinity of size k is
    perturbed by ``eps**(1/k)``), so the number of finite zeros is found
    separately as the degree of ``det(λN - M)``, interpolated on a circle, and
    that many eigenvalues with the largest ``|β|/|α|`` are kept.
    """
    n, m = B.shape
    p = C.shape[0]
    if p != m:
        raise ShapeError(
            f"transmission zeros are computed for square systems only; this one has "
            f"{p} output(s) and {m} input(s)"
        )
    # Zeros are invariant under state similarity and input/output scaling:
    # balance A and normalise the columns of B and rows of C, so that the
    # pencil (and the coefficients of its determinant) are well scaled.
    A, T = scipy.linalg.matrix_balance(A, permute=False, separate=False)
    B = B / T[:, None] if T.ndim == 1 else np.linalg.solve(T, B)
    C = C @ T if T.ndim == 2 else C * T[None, :]
    cs = np.linalg.norm(B, axis=0)
    rs = np.linalg.norm(C, axis=1)
    cs[cs == 0.0] = 1.0
    rs[rs == 0.0] = 1.0
    B = B / cs
    C = C / rs[:, None]
    D = D / rs[:, None] / cs
    M = np.block([[A, B], [C, D]])
    N = np.zeros_like(M)
    N[:n, :n] = np.eye(n)
    # degree of det(λN - M) (at most n) by interpolation at n+1 points
    rho = 1.0 + np.max(np.abs(np.linalg.eigvals(A)))
    k = np.arange(n + 1)
    lam = rho * np.exp(2j * np.pi * k / (n + 1))
    vals = np.array([np.linalg.det(l * N - M) for l in lam])
    # vals[k] = Σ_j c_j (ρ ω^k)^j with ω = exp(2πi/(n+1)), so the DFT returns c_j ρ^j
    cj = np.fft.fft(vals) / (n + 1)
    mag = np.abs(cj)
    if mag.max() < 1e-300:
        return np.zeros(0, dtype=complex)
    significant = np.nonzero(mag > 1e-9 * mag.max())[0]
    deg = int(significant.max())
    if deg == 0:
        return np.zeros(0, dtype=complex)
    ab = scipy.linalg.eigvals(M, N, homogeneous_eigvals=True)
    alpha, beta = ab[0], ab[1]
    finiteness = np.abs(beta) / (np.abs(alpha) + np.abs(beta))
    keep = np.argsort(-finiteness, kind="stable")[:deg]
    keep = keep[np.abs(beta[keep]) > 0.0]
    z = alpha[keep] / beta[keep]
    return np.sort_complex(z)


def _real_if_close(x):
    x = np.asarray(x, dtype=complex)
    if x.size and np.all(np.abs(x.imag) <= 1e-12 * np.maximum(1.0, np.abs(x.real))):
        return x.real.copy()
    return x


def zoh(A, B, Ts):
    """Zero-order-hold discretisation of ``ẋ = A x + B u``.

    Parameters
    ----------
    A : (n, n) array_like
    B : (n, m) array_like
    Ts : float
        Sampling period, ``> 0``.

    Returns
    -------
    F : (n, n) ndarray
        ``exp(A Ts)``.
    G : (n, m) ndarray
        ``∫_0^Ts exp(A τ) dτ B``.

    Raises
    ------
    ShapeError, NonFiniteError, InvalidParameterError
        Bad shapes, NaN/inf input, ``Ts`` not a real number ``> 0``;
        ``NonFiniteError`` also when ``exp(A Ts)`` overflows float64.

    Notes
    -----
    Both blocks come from one matrix exponential of the augmented matrix,
    ``expm([[A, B], [0, 0]] Ts) = [[F, G], [0, I]]`` (Van Loan).
    """
    A = _square("A", A)
    n = A.shape[0]
    B = _input_matrix("B", B, n)
    Ts = _positive_scalar("Ts", Ts)
    m = B.shape[1]
    Maug = np.zeros((n + m, n + m))
    Maug[:n, :n] = A
    Maug[:n, n:] = B
    with np.errstate(over="ignore", invalid="ignore"):
        E = scipy.linalg.expm(Maug * Ts)
    _finite_result("exp(A Ts)", E, f"A Ts is too large (Ts = {Ts:g}, ‖A‖ = {np.linalg.norm(A, 2):.3g})")
    return E[:n, :n].copy(), E[:n, n:].copy()


# ----------------------------------------------------------------------------
# state space
# ----------------------------------------------------------------------------


class _LTIBase:
    """Shared machinery: matrices ``(X, Y, Z, D, K)`` in the object's own variable."""

    _names = ("A", "B", "C", "D", "K")

    def _init_matrices(self, A, B, C, D, K):
        na, nb, nc, nd, nk = self._names
        A = _square(na, A)
        n = A.shape[0]
        B = _input_matrix(nb, B, n)
        C = _output_matrix(nc, C, n)
        D = _feedthrough(nd, D, C.shape[0], B.shape[1])
        K = _gain(nk, K, n, C.shape[0])
        self._mats = tuple(None if x is None else _readonly(x) for x in (A, B, C, D, K))

    # dimensions ---------------------------------------------------------
    @property
    def nstates(self):
        """Number of states ``n``."""
        return self._mats[0].shape[0]

    @property
    def ninputs(self):
        """Number of inputs ``m``."""
        return self._mats[1].shape[1]

    @property
    def noutputs(self):
        """Number of outputs ``p``."""
        return self._mats[2].shape[0]

    @property
    def shape(self):
        """``(p, m)``: outputs × inputs, the shape of one frequency-response matrix."""
        return (self.noutputs, self.ninputs)

    # analysis ------------------------------------------------------------
    def poles(self):
        """Eigenvalues of the state matrix, in the object's own variable.

        Returns
        -------
        (n,) ndarray
            Real if all eigenvalues are real, otherwise complex; sorted.
        """
        return _real_if_close(np.sort_complex(np.linalg.eigvals(self._mats[0])))

    def zeros(self):
        """Finite transmission zeros (SISO and square MIMO), in the object's variable.

        Returns
        -------
        (nz,) ndarray
            ``nz <= n``.  Empty when the transfer function has no finite zeros
            (or is identically zero).

        Raises
        ------
        ShapeError
            If the system is not square (``p != m``).
        """
        A, B, C, D, _ = self._mats
        return _real_if_close(_transmission_zeros(A, B, C, D))

    def _inside(self, lam, tol):  # pragma: no cover - overridden
        raise NotImplementedError

    def is_stable(self, tol=0.0):
        """True if every pole lies strictly inside the stability region.

        Parameters
        ----------
        tol : float, optional
            Margin: a pole counts as inside only if it is at least ``tol`` away
            from the boundary (``|z| < 1 - tol``, ``|1 + Ts γ| < 1 - tol``,
            ``Re s < -tol``).
        """
        return bool(np.all(self._inside(np.linalg.eigvals(self._mats[0]), _tol(tol))))

    def is_minimum_phase(self, tol=0.0):
        """True if every finite transmission zero lies strictly inside the stability region.

        Stability region: ``|z| < 1`` (shift), ``|1 + Ts γ| < 1`` (delta),
        ``Re s < 0`` (continuous).  A zero outside it cannot be recovered by
        the cheap-control LTR gain (eq. (12), (24), (33)), which would cancel
        it.  Poles are not examined (see :meth:`is_stable`).

        Parameters
        ----------
        tol : float, optional
            Margin as in :meth:`is_stable`.

        Raises
        ------
        ShapeError
            If the system is not square.
        """
        z = self.zeros()
        return bool(np.all(self._inside(np.asarray(z, dtype=complex), _tol(tol))))

    def _points(self, omega):  # pragma: no cover - overridden
        raise NotImplementedError

    def evalfr(self, x):
        """Transfer matrix at complex points of the object's own variable.

        Parameters
        ----------
        x : complex or (N,) array_like of complex
            Values of ``s`` (continuous), ``z`` (shift) or ``γ`` (delta).

        Returns
        -------
        (N, p, m) complex ndarray
            ``C (xI - A)^-1 B + D``.
        """
        pts = np.asarray(x, dtype=complex).reshape(-1)
        if not np.all(np.isfinite(pts)):
            raise NonFiniteError("evaluation points must be finite")
        A, B, C, D, _ = self._mats
        return _evaluate(A, B, C, D, pts)

    def freqresp(self, omega):
        """Frequency response ``u → y`` on a grid of angular frequencies.

        Parameters
        ----------
        omega : float or (N,) array_like
            Angular frequencies in rad/s.  Continuous: ``s = jω``; shift:
            ``z = exp(jωTs)``; delta: ``γ = (exp(jωTs) - 1)/Ts``.

        Returns
        -------
        (N, p, m) complex ndarray
            The transfer matrix at each frequency.
        """
        w = _omega(omega)
        A, B, C, D, _ = self._mats
        return _evaluate(A, B, C, D, self._points(w))


class StateSpace(_LTIBase):
    """Continuous-time state space ``ẋ = A x + B u (+ K e)``, ``y = C x + D u``.

    Parameters
    ----------
    A : (n, n) array_like
    B : (n, m) array_like
        A 1-D array of length ``n`` is taken as a column.
    C : (p, n) array_like
        A 1-D array of length ``n`` is taken as a row.
    D : (p, m) array_like, optional
        Zero by default; a scalar is accepted when ``p = m = 1``.
    K : (n, p) array_like, optional
        Noise-input (innovation) gain, carried through conversions; the
        continuous design of section 6 uses the delta model's ``k`` here.

    Raises
    ------
    ShapeError, NonFiniteError, InvalidParameterError
        For inconsistent shapes, NaN/inf entries, complex or non-numeric input.

    Notes
    -----
    The continuous form of section 5 of the paper, eq. (29)-(31).
    """

    _names = ("A", "B", "C", "D", "K")

    def __init__(self, A, B, C, D=None, *, K=None):
        self._init_matrices(A, B, C, D, K)

    A = property(lambda self: self._mats[0], doc="(n, n) state matrix.")
    B = property(lambda self: self._mats[1], doc="(n, m) input matrix.")
    C = property(lambda self: self._mats[2], doc="(p, n) output matrix.")
    D = property(lambda self: self._mats[3], doc="(p, m) feedthrough matrix.")
    K = property(lambda self: self._mats[4], doc="(n, p) noise gain, or None.")

    def _inside(self, lam, tol):
        return np.real(lam) < -tol

    def _points(self, omega):
        return 1j * omega

    def __repr__(self):
        return f"StateSpace(n={self.nstates}, m={self.ninputs}, p={self.noutputs})"

    @classmethod
    def from_transfer_function(cls, num, den):
        """Observer-canonical realisation of a SISO ``num(s)/den(s)``.

        Parameters
        ----------
        num : (k,) array_like
            Numerator coefficients, highest power first; leading zeros are
            allowed.  Must be proper: ``deg num <= deg den``.
        den : (n+1,) array_like
            Denominator coefficients, highest power first; ``den[0] != 0``
            and ``n >= 1``.

        Returns
        -------
        StateSpace
            ``A`` with first column ``-den[1:]/den[0]`` and ones on the
            superdiagonal, ``C = e1ᵀ`` (the structure of (38)-(39)).
        """
        num_c, den_c = _tf_coefficients(num, den)
        n = den_c.size - 1
        d0 = num_c[0]  # feedthrough (num padded to n+1)
        b = num_c[1:] - d0 * den_c[1:]
        A = _companion(den_c[1:])
        return cls(A, b.reshape(-1, 1), np.eye(1, n), [[d0]])

    def to_discrete(self, Ts, form="shift"):
        """Zero-order-hold discretisation.

        Parameters
        ----------
        Ts : float
            Sampling period, ``> 0``.
        form : {"shift", "delta"}
            Form of the result.

        Returns
        -------
        DiscreteStateSpace
            ``F = exp(A Ts)``, ``G = ∫_0^Ts exp(Aτ)dτ B``, ``H = C``, ``D``
            unchanged (see :func:`zoh`).  ``K`` is dropped, since a
            continuous noise intensity has no ZOH counterpart.
        """
        F, G = zoh(self.A, self.B, Ts)
        sys = DiscreteStateSpace(F, G, self.C, self.D, Ts=Ts, form="shift")
        return sys.to_form(form)

    # interop ---------------------------------------------------------------
    @classmethod
    def from_control(cls, sys):
        """From a continuous ``control.StateSpace`` or ``control.TransferFunction``."""
        from . import interop

        return interop.from_control(sys)

    def to_control(self):
        """To ``control.StateSpace`` (``dt = 0``)."""
        from . import interop

        return interop.to_control(self)

    @classmethod
    def from_scipy(cls, sys):
        """From a continuous :class:`scipy.signal.lti` system (any representation)."""
        from . import interop

        return interop.from_scipy(sys)

    def to_scipy(self):
        """To :class:`scipy.signal.StateSpace` (continuous)."""
        from . import interop

        return interop.to_scipy(self)


class DiscreteStateSpace(_LTIBase):
    """Discrete-time state space in shift or delta form.

    Shift form (``form="shift"``, eq. (2) with ``v`` for the paper's ``y``):
    ``x[t+1] = F x[t] + G u[t] + K e[t]``, ``y[t] = H x[t] + D u[t] + e[t]``.

    Delta form (``form="delta"``, section 4):
    ``δx[t] = F x[t] + G u[t] + K e[t]`` with ``δx[t] = (x[t+1] - x[t])/Ts``;
    here ``F, G, K`` are the delta matrices ``Fδ = (F_shift - I)/Ts``,
    ``Gδ = G_shift/Ts``, ``Kδ = K_shift/Ts``.

    Parameters
    ----------
    F : (n, n) array_like
        State matrix of the given form.
    G : (n, m) array_like
        Input matrix of the given form (1-D → column).
    H : (p, n) array_like
        Output matrix (1-D → row); the same in both forms.
    D : (p, m) array_like, optional
        Feedthrough, zero by default; the same in both forms.
    Ts : float
        Sampling period, ``> 0`` (keyword).
    form : {"shift", "delta"}
        Which form the matrices are in.
    K : (n, p) array_like, optional
        Innovation (noise-input) gain of the given form, e.g. ``kp`` of (38).

    Raises
    ------
    ShapeError, NonFiniteError, InvalidParameterError
        Inconsistent shapes, NaN/inf, ``Ts <= 0``, unknown ``form``.

    Notes
    -----
    :meth:`poles`, :meth:`zeros` and :meth:`evalfr` work in the form's own
    variable (``z`` or ``γ = (z-1)/Ts``); :meth:`freqresp` takes angular
    frequencies and gives the same values in both forms.
    """

    _names = ("F", "G", "H", "D", "K")

    def __init__(self, F, G, H, D=None, *, Ts, form="shift", K=None):
        if form not in _FORMS:
            raise InvalidParameterError(f"form must be 'shift' or 'delta', got {form!r}")
        self._Ts = _positive_scalar("Ts", Ts)
        self._form = form
        self._init_matrices(F, G, H, D, K)

    F = property(lambda self: self._mats[0], doc="(n, n) state matrix (F or Fδ).")
    G = property(lambda self: self._mats[1], doc="(n, m) input matrix (G or Gδ).")
    H = property(lambda self: self._mats[2], doc="(p, n) output matrix.")
    D = property(lambda self: self._mats[3], doc="(p, m) feedthrough matrix.")
    K = property(lambda self: self._mats[4], doc="(n, p) innovation gain (K or Kδ), or None.")
    Ts = property(lambda self: self._Ts, doc="Sampling period.")
    form = property(lambda self: self._form, doc='"shift" or "delta".')

    def __repr__(self):
        return (
            f"DiscreteStateSpace(n={self.nstates}, m={self.ninputs}, p={self.noutputs}, "
            f"Ts={self.Ts!r}, form={self.form!r})"
        )

    # conversions -------------------------------------------------------------
    def to_delta(self):
        """The delta form: ``Fδ = (F - I)/Ts``, ``Gδ = G/Ts``, ``Kδ = K/Ts`` (eq. (18)).

        Returns ``self`` if already in delta form.
        """
        if self._form == "delta":
            return self
        F, G, H, D, K = self._mats
        Ts = self._Ts
        n = F.shape[0]
        return DiscreteStateSpace(
            (F - np.eye(n)) / Ts,
            G / Ts,
            H,
            D,
            Ts=Ts,
            form="delta",
            K=None if K is None else K / Ts,
        )

    def to_shift(self):
        """The shift form: ``F = I + Ts Fδ``, ``G = Ts Gδ``, ``K = Ts Kδ``.

        Returns ``self`` if already in shift form.
        """
        if self._form == "shift":
            return self
        F, G, H, D, K = self._mats
        Ts = self._Ts
        n = F.shape[0]
        return DiscreteStateSpace(
            np.eye(n) + Ts * F,
            Ts * G,
            H,
            D,
            Ts=Ts,
            form="shift",
            K=None if K is None else Ts * K,
        )

    def to_form(self, form):
        """:meth:`to_shift` or :meth:`to_delta` by name."""
        if form == "shift":
            return self.to_shift()
        if form == "delta":
            return self.to_delta()
        raise InvalidParameterError(f"form must be 'shift' or 'delta', got {form!r}")

    def continuous_approximation(self):
        """The delta matrices read as a continuous system (the ``Ts → 0`` limit).

        Returns
        -------
        StateSpace
            ``A = Fδ``, ``B = Gδ``, ``C = H``, ``D``, ``K = Kδ``.  This is the
            model the paper's continuous-time LQG/LTR design (32)-(36) is
            tuned with (section 6, ``docs/conventions.md``); it is *not* an exact conversion.
        """
        F, G, H, D, K = self.to_delta()._mats
        return StateSpace(F, G, H, D, K=K)

    def innovation_model(self):
        """The ``e → y`` system ``(F, K, H, I)`` of the innovation form (38)-(39).

        Raises
        ------
        InvalidParameterError
            If the object has no innovation gain ``K``.
        """
        F, _, H, _, K = self._mats
        if K is None:
            raise InvalidParameterError("this system has no innovation gain K")
        p = H.shape[0]
        return DiscreteStateSpace(F, K, H, np.eye(p), Ts=self._Ts, form=self._form)

    # analysis ----------------------------------------------------------------
    def _inside(self, lam, tol):
        if self._form == "shift":
            return np.abs(lam) < 1.0 - tol
        return np.abs(1.0 + self._Ts * lam) < 1.0 - tol

    def _points(self, omega):
        z = np.exp(1j * omega * self._Ts)
        if self._form == "shift":
            return z
        # γ = (z - 1)/Ts, written with expm1 to keep accuracy at small ωTs
        return np.expm1(1j * omega * self._Ts) / self._Ts

    # interop -----------------------------------------------------------------
    @classmethod
    def from_control(cls, sys, Ts=None):
        """From a discrete ``control.StateSpace``/``TransferFunction`` (shift form).

        ``Ts`` is taken from ``sys.dt``; pass ``Ts`` if ``sys.dt`` is ``True``
        (unspecified).
        """
        from . import interop

        return interop.from_control(sys, Ts=Ts)

    def to_control(self):
        """To ``control.StateSpace`` with ``dt = Ts`` (delta form is converted to shift)."""
        from . import interop

        return interop.to_control(self)

    @classmethod
    def from_scipy(cls, sys):
        """From a discrete :class:`scipy.signal.dlti` system (shift form)."""
        from . import interop

        return interop.from_scipy(sys)

    def to_scipy(self):
        """To a discrete :class:`scipy.signal.StateSpace` with ``dt = Ts`` (shift form)."""
        from . import interop

        return interop.to_scipy(self)


# ----------------------------------------------------------------------------
# polynomials
# ----------------------------------------------------------------------------


def _companion(a):
    """Observer-canonical state matrix: first column ``-a``, ones on the superdiagonal
    (the ``F`` of (38))."""
    n = a.size
    F = np.zeros((n, n))
    F[:, 0] = -a
    F[np.arange(n - 1), np.arange(1, n)] = 1.0
    return F


def _tf_coefficients(num, den):
    """Validate a SISO proper ``num/den`` (highest power first); return monic ``den``
    and ``num`` padded on the left to the same length and scaled by ``1/den[0]``."""
    num = _vector("num", num, allow_empty=False)
    den = _vector("den", den, allow_empty=False)
    if den[0] == 0.0:
        raise InvalidParameterError(
            f"den[0] (leading coefficient) must be non-zero, got den = {den.tolist()}"
        )
    if den.size < 2:
        raise ShapeError("den must have degree >= 1 (at least two coefficients)")
    nz = np.flatnonzero(num)
    num = num[nz[0]:] if nz.size else np.zeros(1)
    if num.size > den.size:
        raise InvalidParameterError(
            f"num/den must be proper: deg num = {num.size - 1} > deg den = {den.size - 1}"
        )
    num = np.concatenate([np.zeros(den.size - num.size), num]) / den[0]
    return num, den / den[0]


def _binomial_matrix(n, Ts):
    """``M`` with ``α = M @ a_full`` for the substitution ``q = 1 + Ts γ``.

    ``a_full = (1, a1, …, an)`` are the coefficients of ``qⁿ + a1 qⁿ⁻¹ + … + an``;
    the result holds ``(1, α1, …, αn)`` of ``γⁿ + α1 γⁿ⁻¹ + … + αn``, the polynomial
    divided by ``Tsⁿ``:  ``α_j = Ts^-j Σ_{i<=j} C(n-i, n-j) a_i``.
    """
    M = np.zeros((n + 1, n + 1))
    Ts = np.float64(Ts)
    with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
        for j in range(n + 1):
            for i in range(j + 1):
                M[j, i] = np.float64(math.comb(n - i, n - j)) / Ts**j
    return M


def _binomial_matrix_inverse(n, Ts):
    """Inverse of :func:`_binomial_matrix`: ``a_i = Σ_{j<=i} (-1)^(i-j) C(n-j, n-i) Ts^j α_j``."""
    M = np.zeros((n + 1, n + 1))
    Ts = np.float64(Ts)
    with np.errstate(over="ignore", invalid="ignore"):
        for i in range(n + 1):
            for j in range(i + 1):
                M[i, j] = (-1.0) ** (i - j) * np.float64(math.comb(n - j, n - i)) * Ts**j
    return M


def _pad(x, n):
    out = np.zeros(n)
    out[: x.size] = x
    return out


def shift_to_delta(a, b, c=(), Ts=None):
    """Shift-form ARMAX polynomials → delta parametrisation, any order (eq. (42)).

    With ``n = max(na, nb, nc)`` and all polynomials padded to ``n`` with
    zeros, substitute ``q = 1 + Ts γ`` in

    ``A(q) = qⁿ + a1 qⁿ⁻¹ + … + an``, ``B(q) = b1 qⁿ⁻¹ + … + bn``,
    ``C(q) = qⁿ + c1 qⁿ⁻¹ + … + cn``

    and divide by ``Tsⁿ``, giving ``Aδ(γ) = γⁿ + α1 γⁿ⁻¹ + … + αn``,
    ``Bδ(γ) = β1 γⁿ⁻¹ + … + βn`` and ``Cδ(γ) = γⁿ + γ1 γⁿ⁻¹ + … + γn``.  For
    ``n = 2``: ``α1 = (2+a1)/Ts``, ``α2 = (1+a1+a2)/Ts²``, ``β1 = b1/Ts``,
    ``β2 = (b1+b2)/Ts²`` (eq. (42), with ``Tp = Ts``).

    Parameters
    ----------
    a : (na,) array_like
        ``a1 … a_na`` of ``A(q⁻¹) = 1 + a1 q⁻¹ + …``.
    b : (nb,) array_like
        ``b1 … b_nb`` of ``B(q⁻¹) = b1 q⁻¹ + …``; ``nb >= 1``.
    c : (nc,) array_like, optional
        ``c1 … c_nc`` of ``C(q⁻¹) = 1 + c1 q⁻¹ + …``; empty means ``C = 1``
        (ARX), whose delta counterpart is ``(1 + Ts γ)ⁿ/Tsⁿ``, not 1.
    Ts : float
        Sampling period, ``> 0``.

    Returns
    -------
    alpha, beta, gamma : (n,) ndarray each

    Raises
    ------
    ShapeError
        ``b`` empty, or an argument not 1-D.
    NonFiniteError, InvalidParameterError
        NaN/inf coefficients, ``Ts`` missing or ``<= 0``; ``NonFiniteError``
        also when the delta coefficients overflow float64 (``Ts**-n`` too large).
    """
    a = _vector("a", a)
    b = _vector("b", b)
    c = _vector("c", c)
    if b.size == 0:
        raise ShapeError("b must have at least one coefficient (b1 of B(q^-1) = b1 q^-1 + ...)")
    if Ts is None:
        raise InvalidParameterError("Ts is required for the delta parametrisation")
    Ts = _positive_scalar("Ts", Ts)
    n = max(a.size, b.size, c.size)
    M = _binomial_matrix(n, Ts)
    with np.errstate(over="ignore", invalid="ignore"):
        alpha = M @ np.concatenate([[1.0], _pad(a, n)])  # eq. (42), generalised
        beta = M @ np.concatenate([[0.0], _pad(b, n)])
        gamma = M @ np.concatenate([[1.0], _pad(c, n)])
    why = f"Ts**-{n} with Ts = {Ts:g} is not representable; use a larger Ts or scale time"
    for name, v in (("alpha", alpha), ("beta", beta), ("gamma", gamma)):
        _finite_result(name, v, why)
    return alpha[1:], beta[1:], gamma[1:]


def delta_to_shift(alpha, beta, gamma=None, Ts=None):
    """Delta parametrisation → shift-form ARMAX polynomials (inverse of (42)).

    Substitutes ``γ = (q - 1)/Ts`` in ``Tsⁿ Aδ(γ)``, ``Tsⁿ Bδ(γ)``, ``Tsⁿ Cδ(γ)``
    (see :func:`shift_to_delta`).

    Parameters
    ----------
    alpha : (n,) array_like
        ``α1 … αn`` of ``Aδ(γ) = γⁿ + α1 γⁿ⁻¹ + … + αn``, ``n >= 1``.
    beta : (n,) array_like
        ``β1 … βn`` of ``Bδ(γ) = β1 γⁿ⁻¹ + … + βn``; same length as ``alpha``
        (padding with zeros is not innocuous in the delta form, so it is not done).
    gamma : (n,) array_like or None, optional
        ``γ1 … γn`` of ``Cδ``; ``None`` means ``C(q⁻¹) = 1`` (ARX).
    Ts : float
        Sampling period, ``> 0``.

    Returns
    -------
    a, b, c : (n,) ndarray each
        ``c`` is all zeros when ``gamma`` is ``None``.

    Raises
    ------
    ShapeError
        Empty ``alpha`` or lengths that differ.
    NonFiniteError, InvalidParameterError
        NaN/inf, ``Ts`` missing or ``<= 0``; ``NonFiniteError`` also when the
        shift coefficients overflow float64.
    """
    alpha = _vector("alpha", alpha)
    beta = _vector("beta", beta)
    n = alpha.size
    if n == 0:
        raise ShapeError("alpha must have at least one coefficient")
    if beta.size != n:
        raise ShapeError(f"beta must have the same length as alpha ({n}), got {beta.size}")
    if gamma is not None:
        gamma = _vector("gamma", gamma)
        if gamma.size != n:
            raise ShapeError(f"gamma must have the same length as alpha ({n}), got {gamma.size}")
    if Ts is None:
        raise InvalidParameterError("Ts is required for the delta parametrisation")
    Ts = _positive_scalar("Ts", Ts)
    Minv = _binomial_matrix_inverse(n, Ts)
    with np.errstate(over="ignore", invalid="ignore"):
        a = Minv @ np.concatenate([[1.0], alpha])
        b = Minv @ np.concatenate([[0.0], beta])
        if gamma is None:
            c = np.zeros(n)
        else:
            c = (Minv @ np.concatenate([[1.0], gamma]))[1:]
    why = f"Ts**{n} times the coefficients (Ts = {Ts:g}) is not representable"
    for name, v in (("a", a), ("b", b), ("c", c)):
        _finite_result(name, v, why)
    return a[1:], b[1:], c


class ARMAX:
    """SISO ARMAX model (37): ``A(q⁻¹) y[t] = B(q⁻¹) u[t] + C(q⁻¹) e[t]``.

    ``A(q⁻¹) = 1 + a1 q⁻¹ + … + a_na q⁻ⁿᵃ``, ``B(q⁻¹) = b1 q⁻¹ + … + b_nb q⁻ⁿᵇ``,
    ``C(q⁻¹) = 1 + c1 q⁻¹ + … + c_nc q⁻ⁿᶜ``, ``e`` white with variance ``σe²``.
    The model order is ``n = max(na, nb, nc)``; shorter polynomials are padded
    with zeros where a common order is needed.

    Parameters
    ----------
    a : (na,) array_like
        ``a1 … a_na`` (without the leading 1); may be empty.
    b : (nb,) array_like
        ``b1 … b_nb``; ``nb >= 1``.  There is no ``b0``: the model is strictly
        proper as in (37).
    c : (nc,) array_like, optional
        ``c1 … c_nc`` (without the leading 1); empty (default) gives ARX.
    sigma2 : float, optional
        Innovation variance ``σe² >= 0`` (default 0.1, section 7).
    Ts : float or None, optional
        Sampling period ``> 0``; required by the delta conversions,
        :meth:`freqresp` and the state-space methods.

    Raises
    ------
    ShapeError
        Empty ``b`` or non-1-D coefficients.
    NonFiniteError
        NaN/inf coefficients, ``sigma2`` or ``Ts``.
    InvalidParameterError
        ``sigma2 < 0``, ``Ts <= 0``, complex or non-numeric input.

    Examples
    --------
    The plant of section 7 at ``Ts = 0.5`` (eq. (41)):

    >>> m = ARMAX.from_continuous([1, 5], [1, 6, 11, 6], Ts=0.5)
    >>> bool(m.is_minimum_phase())
    True
    """

    def __init__(self, a, b, c=(), sigma2=0.1, Ts=None):
        a = _vector("a", a)
        b = _vector("b", b)
        c = _vector("c", c)
        if b.size == 0:
            raise ShapeError(
                "b must have at least one coefficient (b1 of B(q^-1) = b1 q^-1 + ...)"
            )
        self._a, self._b, self._c = (_readonly(x) for x in (a, b, c))
        self._sigma2 = _nonneg_scalar("sigma2", sigma2)
        self._Ts = None if Ts is None else _positive_scalar("Ts", Ts)

    a = property(lambda self: self._a, doc="(na,) ``a1 … a_na``.")
    b = property(lambda self: self._b, doc="(nb,) ``b1 … b_nb``.")
    c = property(lambda self: self._c, doc="(nc,) ``c1 … c_nc``.")
    sigma2 = property(lambda self: self._sigma2, doc="Innovation variance σe².")
    Ts = property(lambda self: self._Ts, doc="Sampling period, or None.")
    na = property(lambda self: self._a.size, doc="Degree of A(q⁻¹).")
    nb = property(lambda self: self._b.size, doc="Degree of B(q⁻¹).")
    nc = property(lambda self: self._c.size, doc="Degree of C(q⁻¹).")

    @property
    def n(self):
        """Model order ``max(na, nb, nc)`` (the state dimension of (38))."""
        return max(self.na, self.nb, self.nc)

    def __repr__(self):
        return (
            f"ARMAX(a={self._a.tolist()}, b={self._b.tolist()}, c={self._c.tolist()}, "
            f"sigma2={self._sigma2!r}, Ts={self._Ts!r})"
        )

    def _need_Ts(self, what):
        if self._Ts is None:
            raise InvalidParameterError(f"{what} needs the sampling period: construct with Ts=...")
        return self._Ts

    # constructors --------------------------------------------------------
    @classmethod
    def from_polynomials(cls, A, B, C=(1.0,), sigma2=0.1, Ts=None):
        """From full coefficient arrays in ``q⁻¹`` (``A[0] = 1``, ``B[0] = 0``, ``C[0] = 1``).

        Parameters
        ----------
        A : (na+1,) array_like
            ``(1, a1, …)``; ``A[0]`` must be exactly 1.
        B : (nb+1,) array_like
            ``(0, b1, …)``; ``B[0]`` must be 0 (no direct feedthrough).
        C : (nc+1,) array_like, optional
            ``(1, c1, …)``; ``C[0]`` must be exactly 1.

        Raises
        ------
        InvalidParameterError
            A leading coefficient is not as required (nothing is normalised
            silently).
        """
        A = _vector("A", A, allow_empty=False)
        B = _vector("B", B, allow_empty=False)
        C = _vector("C", C, allow_empty=False)
        if A[0] != 1.0:
            raise InvalidParameterError(f"A[0] (leading coefficient) must be 1, got {A[0]}")
        if C[0] != 1.0:
            raise InvalidParameterError(f"C[0] (leading coefficient) must be 1, got {C[0]}")
        if B[0] != 0.0:
            raise InvalidParameterError(
                f"B[0] must be 0 (the model (37) has no direct feedthrough b0), got {B[0]}"
            )
        return cls(A[1:], B[1:], C[1:], sigma2=sigma2, Ts=Ts)

    @classmethod
    def from_delta(cls, alpha, beta, gamma=None, Ts=None, sigma2=0.1):
        """From the delta parametrisation (inverse of (42)); see :func:`delta_to_shift`."""
        a, b, c = delta_to_shift(alpha, beta, gamma, Ts)
        return cls(a, b, c, sigma2=sigma2, Ts=Ts)

    @classmethod
    def from_continuous(cls, num, den, Ts, sigma2=0.1):
        """ZOH discretisation of a continuous SISO ``num(s)/den(s)`` → ARX (``C = 1``).

        Parameters
        ----------
        num : (k,) array_like
            Numerator, highest power first; strictly proper: ``deg num < deg den``.
        den : (n+1,) array_like
            Denominator, highest power first, ``den[0] != 0``.
        Ts : float
            Sampling period, ``> 0``.
        sigma2 : float, optional
            Innovation variance.

        Returns
        -------
        ARMAX
            ``na = nb = n``.  For ``G(s) = (s+5)/((s+1)(s+2)(s+3))`` and
            ``Ts = 0.5`` this gives eq. (41).

        Notes
        -----
        ``F = exp(A Ts)`` and ``G`` from one matrix exponential (:func:`zoh`)
        of an observer-canonical realisation; ``a`` are the coefficients of
        ``det(zI - F)``, and ``b`` follow from the Markov parameters
        ``h_k = H F^(k-1) G`` through ``B(q⁻¹) = A(q⁻¹) Σ h_k q⁻ᵏ``:
        ``b_k = Σ_{i<k} a_i h_(k-i)`` (``a_0 = 1``).
        """
        num_c, den_c = _tf_coefficients(num, den)
        if num_c[0] != 0.0:
            raise InvalidParameterError(
                "num/den must be strictly proper (deg num < deg den): the ZOH of a "
                "proper transfer function has a direct term b0 that the ARMAX model "
                "(37) does not have"
            )
        sc = StateSpace.from_transfer_function(num_c, den_c)
        d = sc.to_discrete(Ts)
        F, G, H = d.F, d.G, d.H
        n = F.shape[0]
        a_full = np.real(np.poly(F))  # det(zI - F), monic
        h = np.empty(n)
        v = G[:, 0].copy()
        for k in range(n):  # h_{k+1} = H F^k G
            h[k] = H[0] @ v
            v = F @ v
        b = np.array([sum(a_full[i] * h[k - i - 1] for i in range(k)) for k in range(1, n + 1)])
        return cls(a_full[1:], b, (), sigma2=sigma2, Ts=Ts)

    # polynomials -----------------------------------------------------------
    def polynomials(self, n=None):
        """Full coefficient arrays in ``q⁻¹``, padded to degree ``n``.

        Parameters
        ----------
        n : int, optional
            Degree to pad to (default :attr:`n`); must be ``>= self.n``.

        Returns
        -------
        A, B, C : (n+1,) ndarray each
            ``(1, a1, …)``, ``(0, b1, …)``, ``(1, c1, …)``.  Read as
            descending powers of ``q`` they are ``A(q) = qⁿ A(q⁻¹)`` etc.; they
            can be passed to :func:`scipy.signal.lfilter` directly.
        """
        if n is None:
            n = self.n
        if not isinstance(n, (int, np.integer)) or isinstance(n, bool) or n < self.n:
            raise InvalidParameterError(f"n must be an integer >= {self.n}, got {n!r}")
        n = int(n)
        A = np.concatenate([[1.0], _pad(self._a, n)])
        B = np.concatenate([[0.0], _pad(self._b, n)])
        C = np.concatenate([[1.0], _pad(self._c, n)])
        return A, B, C

    def transfer_function(self):
        """``B(q⁻¹)/A(q⁻¹)`` as ``(num, den)``, coefficients in ``q⁻¹`` (equal length n+1)."""
        A, B, _ = self.polynomials()
        return B, A

    def noise_transfer_function(self):
        """``C(q⁻¹)/A(q⁻¹)`` as ``(num, den)``, coefficients in ``q⁻¹`` (equal length n+1)."""
        A, _, C = self.polynomials()
        return C, A

    def poles(self):
        """Roots of ``A(q) = qⁿ + a1 qⁿ⁻¹ + … + an`` (n of them, padded order), sorted."""
        A, _, _ = self.polynomials()
        return _real_if_close(np.sort_complex(np.roots(A)))

    def zeros(self):
        """Finite roots of ``B(q) = b1 qⁿ⁻¹ + … + bn``, sorted (``n-1`` of them if ``b1 != 0``).

        Zeros at ``q = 0`` from padding are included (they are zeros of the
        realisation (38)-(39)).  Empty if ``B`` is identically zero.
        """
        _, B, _ = self.polynomials()
        nz = np.flatnonzero(B)
        if nz.size == 0:
            return np.zeros(0)
        return _real_if_close(np.sort_complex(np.roots(B[nz[0]:])))

    def is_stable(self, tol=0.0):
        """True if every pole satisfies ``|z| < 1 - tol``."""
        return bool(np.all(np.abs(self.poles()) < 1.0 - _tol(tol)))

    def is_minimum_phase(self, tol=0.0):
        """True if every finite zero of ``B`` satisfies ``|z| < 1 - tol``.

        For the plant of section 7 at ``Ts = 0.5`` the zeros are ≈ 0.077 and
        ≈ -0.786 (minimum phase); its nominal part ``(-s+1)/((s+1)(s+2))`` has
        a zero at ≈ 1.77 (non-minimum phase).
        """
        return bool(np.all(np.abs(self.zeros()) < 1.0 - _tol(tol)))

    def freqresp(self, omega):
        """``B/A`` at ``q = exp(jωTs)``.

        Parameters
        ----------
        omega : float or (N,) array_like
            Angular frequencies in rad/s.

        Returns
        -------
        (N, 1, 1) complex ndarray
            Same layout as :meth:`DiscreteStateSpace.freqresp`.
        """
        Ts = self._need_Ts("freqresp")
        w = _omega(omega)
        A, B, _ = self.polynomials()
        zinv = np.exp(-1j * w * Ts)
        val = np.polyval(B[::-1], zinv) / np.polyval(A[::-1], zinv)
        return val.reshape(-1, 1, 1)

    # state space -------------------------------------------------------------
    def innovation_form(self):
        """Innovation state space (38)-(39), shift form.

        ``x[t+1] = F x[t] + g u[t] + kp e[t]``, ``y[t] = hᵀ x[t] + e[t]`` with
        ``F`` observer canonical (first column ``-a``, ones on the
        superdiagonal), ``g = b``, ``kp = c - a``, ``h = e1`` (the paper's
        (39) reads ``ẋ_t``; it means ``y_t``).  All polynomials padded to ``n``.

        Returns
        -------
        DiscreteStateSpace
            ``form="shift"``, ``F`` (n, n), ``G`` (n, 1), ``H`` (1, n),
            ``D = 0``, ``K = kp`` (n, 1).
        """
        Ts = self._need_Ts("innovation_form")
        n = self.n
        a = _pad(self._a, n)
        b = _pad(self._b, n)
        c = _pad(self._c, n)
        F = _companion(a)  # eq. (38)
        kp = c - a  # eq. (38): kp = (c1 - a1, …, cn - an)
        return DiscreteStateSpace(F, b, np.eye(1, n), Ts=Ts, form="shift", K=kp)

    def delta_parameters(self):
        """``(alpha, beta, gamma)`` of the delta parametrisation (42), order n.

        See :func:`shift_to_delta`.
        """
        Ts = self._need_Ts("delta_parameters")
        return shift_to_delta(self._a, self._b, self._c, Ts)

    def delta_form(self):
        """Observer-canonical realisation of the delta model in ``γ``.

        ``δx = Aδ x + Bδ u + k e``, ``y = C x + e`` with ``Aδ`` first column
        ``-α`` and ones on the superdiagonal, ``Bδ = β``, ``C = e1ᵀ`` and
        ``k = γ - α`` (the innovation gain, as ``kp = c - a`` in (38)).  For
        ``n = 2``: ``Aδ = [[-α1, 1], [-α2, 0]]``, ``Bδ = [β1, β2]ᵀ``.  Its
        :meth:`~DiscreteStateSpace.continuous_approximation` is the model of the
        continuous design (32)-(36) (``docs/conventions.md``).

        Returns
        -------
        DiscreteStateSpace
            ``form="delta"``; transfer functions equal ``B/A`` and ``C/A``.
        """
        alpha, beta, gamma = self.delta_parameters()
        n = alpha.size
        return DiscreteStateSpace(
            _companion(alpha), beta, np.eye(1, n), Ts=self._Ts, form="delta", K=gamma - alpha
        )

    def continuous_model(self):
        """The continuous-time model the paper's continuous design is tuned with.

        Shorthand for ``self.delta_form().continuous_approximation()``: the
        delta model's observer-canonical realisation in ``γ`` read as
        ``(A, B, C)`` with noise gain ``K = k`` (``docs/conventions.md``; eq. (32)-(36) use
        ``Q = CᵀC`` and ``LᵀL = k kᵀ``).

        Returns
        -------
        StateSpace
            ``A`` (n, n), ``B`` (n, 1), ``C = e1ᵀ`` (1, n), ``D = 0``, ``K`` (n, 1).
        """
        return self.delta_form().continuous_approximation()

    # interop -----------------------------------------------------------------
    @classmethod
    def from_control(cls, sys, c=(), sigma2=0.1, Ts=None):
        """From a discrete SISO ``control.TransferFunction`` (strictly proper).

        ``Ts`` defaults to ``sys.dt``.
        """
        from . import interop

        return interop.armax_from_control(sys, c=c, sigma2=sigma2, Ts=Ts)

    def to_control(self):
        """``B/A`` as ``control.TransferFunction`` with ``dt = Ts``."""
        from . import interop

        return interop.armax_to_control(self)

    @classmethod
    def from_scipy(cls, sys, c=(), sigma2=0.1):
        """From a discrete SISO :class:`scipy.signal.dlti` (strictly proper)."""
        from . import interop

        return interop.armax_from_scipy(sys, c=c, sigma2=sigma2)

    def to_scipy(self):
        """``B/A`` as :class:`scipy.signal.TransferFunction` with ``dt = Ts``."""
        from . import interop

        return interop.armax_to_scipy(self)
