"""Linear time-invariant state space: continuous, and discrete in shift or delta form.

Three time bases are used throughout the package (``docs/conventions.md``), each a
:class:`~lqgltr.TimeBase`:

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

All objects are immutable: the matrices are float64 copies marked read-only.
The ARMAX polynomials (37) are in :mod:`lqgltr.armax`; :mod:`lqgltr.interop` has the
python-control and :mod:`scipy.signal` conversions as functions.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Optional, Union

import numpy as np
import scipy.linalg
from numpy.typing import ArrayLike

from . import _core, _external
from ._validate import (
    REQUIRED,
    _check_given,
    _dense_guard,
    _feedthrough,
    _finite_result,
    _gain,
    _input_matrix,
    _omega,
    _output_matrix,
    _positive_scalar,
    _readonly,
    _required_in_signature,
    _square,
    _tol,
    _vector,
)
from .errors import InvalidParameterError, NonFiniteError, ShapeError, SingularMatrixError
from .timebase import TimeBase

__all__ = ["StateSpace", "DiscreteStateSpace", "zoh"]

_CONTINUOUS = TimeBase.continuous()


# ----------------------------------------------------------------------------
# numerical kernels
# ----------------------------------------------------------------------------


def _evaluate(A: Any, B: Any, C: Any, D: Any, points: Any) -> np.ndarray:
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


def _transmission_zeros(A: Any, B: Any, C: Any, D: Any) -> np.ndarray:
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


def _real_if_close(x: Any) -> np.ndarray:
    x = np.asarray(x, dtype=complex)
    if x.size and np.all(np.abs(x.imag) <= 1e-12 * np.maximum(1.0, np.abs(x.real))):
        return x.real.copy()
    return x


def zoh(A: ArrayLike, B: ArrayLike, Ts: float) -> tuple[np.ndarray, np.ndarray]:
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
    ``expm([[A, B], [0, 0]] Ts) = [[F, G], [0, I]]`` (Van Loan), computed in the
    Rust core by scaling and squaring with the degree-13 Padé approximant
    (Higham 2005) in a fixed order of operations, without BLAS: the result is the
    same to the last bit on every CPU (``docs/conventions.md``, "Reproducibility").
    It agrees with :func:`scipy.linalg.expm` to rounding.
    """
    A = _square("A", A)
    n = A.shape[0]
    B = _input_matrix("B", B, n)
    Ts = _positive_scalar("Ts", Ts)
    why = f"A Ts is too large (Ts = {Ts:g}, ‖A‖₁ = {np.abs(A).sum(axis=0).max():.3g})"
    try:
        F, G = _core.zoh(np.ascontiguousarray(A), np.ascontiguousarray(B), Ts)
    except NonFiniteError:
        raise NonFiniteError(f"exp(A Ts) overflows float64 (not finite): {why}") from None
    _finite_result("exp(A Ts)", F, why)
    _finite_result("the ZOH input matrix", G, why)
    return F, G


# ----------------------------------------------------------------------------
# state space
# ----------------------------------------------------------------------------


class _LTIBase:
    """Shared machinery: matrices ``(X, Y, Z, D, K)`` in the object's own variable."""

    _names = ("A", "B", "C", "D", "K")
    _mats: tuple[Any, ...]  # (X, Y, Z, D, K), read-only arrays; K may be None

    if TYPE_CHECKING:
        @property
        def timebase(self) -> TimeBase: ...

    def _init_matrices(self, A: Any, B: Any, C: Any, D: Any, K: Any) -> None:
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
    def nstates(self) -> int:
        """Number of states ``n``."""
        return self._mats[0].shape[0]

    @property
    def ninputs(self) -> int:
        """Number of inputs ``m``."""
        return self._mats[1].shape[1]

    @property
    def noutputs(self) -> int:
        """Number of outputs ``p``."""
        return self._mats[2].shape[0]

    @property
    def shape(self) -> tuple[int, int]:
        """``(p, m)``: outputs × inputs, the shape of one frequency-response matrix."""
        return (self.noutputs, self.ninputs)

    # analysis ------------------------------------------------------------
    def poles(self) -> np.ndarray:
        """Eigenvalues of the state matrix, in the object's own variable.

        Returns
        -------
        (n,) ndarray
            Real if all eigenvalues are real, otherwise complex; sorted.
        """
        return _real_if_close(np.sort_complex(np.linalg.eigvals(self._mats[0])))

    def zeros(self) -> np.ndarray:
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

    def is_stable(self, tol: float = 0.0) -> bool:
        """True if every pole lies strictly inside the stability region.

        Parameters
        ----------
        tol : float, optional
            Margin: a pole counts as inside only if it is at least ``tol`` away
            from the boundary (``|z| < 1 - tol``, ``|1 + Ts γ| < 1 - tol``,
            ``Re s < -tol``).
        """
        return bool(np.all(self.timebase.inside(np.linalg.eigvals(self._mats[0]), _tol(tol))))

    def is_minimum_phase(self, tol: float = 0.0) -> bool:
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
        return bool(np.all(self.timebase.inside(z, _tol(tol))))

    def evalfr(self, x: ArrayLike) -> np.ndarray:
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

    def freqresp(self, omega: ArrayLike) -> np.ndarray:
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
        return _evaluate(A, B, C, D, self.timebase.points(w))


def _refuse_foreign_system(cls_name: str, obj: Any) -> None:
    """A python-control or scipy.signal system given where the matrices go: the message
    names the conversion (:func:`lqgltr.interop.as_model`)."""
    kind = _external.foreign_kind(obj)
    if kind:
        raise InvalidParameterError(
            f"{cls_name}(...) takes matrices, not a {'python-control' if kind == 'control' else 'scipy.signal'} "
            "system; convert it with lqgltr.interop.as_model(sys) (a StateSpace for a continuous system, a "
            "DiscreteStateSpace in shift form with Ts = dt for a discrete one), or pass the system itself to the "
            "functions that take a plant")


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

    def __init__(self, A: ArrayLike, B: ArrayLike = REQUIRED, C: ArrayLike = REQUIRED,
                 D: Optional[ArrayLike] = None, *, K: Optional[ArrayLike] = None) -> None:
        _refuse_foreign_system("StateSpace", A)
        _check_given("StateSpace", B=B, C=C)
        self._init_matrices(A, B, C, D, K)

    A = property(lambda self: self._mats[0], doc="(n, n) state matrix.")
    B = property(lambda self: self._mats[1], doc="(n, m) input matrix.")
    C = property(lambda self: self._mats[2], doc="(p, n) output matrix.")
    D = property(lambda self: self._mats[3], doc="(p, m) feedthrough matrix.")
    K = property(lambda self: self._mats[4], doc="(n, p) noise gain, or None.")

    @property
    def timebase(self) -> TimeBase:
        """:class:`~lqgltr.TimeBase` ``continuous()``."""
        return _CONTINUOUS

    def __repr__(self) -> str:
        return f"StateSpace(n={self.nstates}, m={self.ninputs}, p={self.noutputs})"

    @classmethod
    def from_transfer_function(cls, num: ArrayLike, den: ArrayLike) -> StateSpace:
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

    def to_discrete(self, Ts: float, form: Union[str, TimeBase] = "shift") -> DiscreteStateSpace:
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
    def from_control(cls, sys: Any) -> StateSpace:
        """From a continuous ``control.StateSpace`` or ``control.TransferFunction``.

        Raises
        ------
        InvalidParameterError
            ``sys`` is discrete (use :meth:`DiscreteStateSpace.from_control`, or
            :func:`lqgltr.interop.from_control`, which picks the class by ``sys.dt``).
        """
        A, B, C, D, dt = _external.control_matrices(sys)
        if dt != 0.0:
            raise InvalidParameterError(
                f"the python-control system is discrete (dt = {dt}); use "
                "DiscreteStateSpace.from_control (or lqgltr.interop.from_control)"
            )
        return cls(A, B, C, D)

    def to_control(self) -> Any:
        """To ``control.StateSpace`` (``dt = 0``); ``K`` is not carried."""
        return _external.control_module().ss(self.A, self.B, self.C, self.D, 0)

    @classmethod
    def from_scipy(cls, sys: Any) -> StateSpace:
        """From a continuous :class:`scipy.signal.lti` system (any representation).

        Raises
        ------
        InvalidParameterError
            ``sys`` is a discrete ``dlti`` (use :meth:`DiscreteStateSpace.from_scipy`).
        """
        A, B, C, D, dt = _external.scipy_matrices(sys)
        if dt != 0.0:
            raise InvalidParameterError(
                "the scipy system is discrete (dlti); use DiscreteStateSpace.from_scipy "
                "(or lqgltr.interop.from_scipy)"
            )
        return cls(A, B, C, D)

    def to_scipy(self) -> Any:
        """To :class:`scipy.signal.StateSpace` (continuous)."""
        import scipy.signal as sig

        return sig.StateSpace(self.A, self.B, self.C, self.D)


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
        Sampling period, ``> 0`` (keyword; may be omitted when ``form`` is a
        :class:`~lqgltr.TimeBase` that carries it).
    form : {"shift", "delta"} or TimeBase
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

    def __init__(self, F: ArrayLike, G: ArrayLike = REQUIRED, H: ArrayLike = REQUIRED,
                 D: Optional[ArrayLike] = None, *, Ts: Optional[float] = None, form: Union[str, TimeBase] = "shift",
                 K: Optional[ArrayLike] = None) -> None:
        _refuse_foreign_system("DiscreteStateSpace", F)
        _check_given("DiscreteStateSpace", G=G, H=H)
        tb = TimeBase.parse(form, Ts, allowed=("shift", "delta"))
        self._tb = TimeBase(tb.kind, tb.need_Ts("a discrete state space"))
        self._init_matrices(F, G, H, D, K)

    F = property(lambda self: self._mats[0], doc="(n, n) state matrix (F or Fδ).")
    G = property(lambda self: self._mats[1], doc="(n, m) input matrix (G or Gδ).")
    H = property(lambda self: self._mats[2], doc="(p, n) output matrix.")
    D = property(lambda self: self._mats[3], doc="(p, m) feedthrough matrix.")
    K = property(lambda self: self._mats[4], doc="(n, p) innovation gain (K or Kδ), or None.")
    Ts = property(lambda self: self._tb.Ts, doc="Sampling period.")
    form = property(lambda self: self._tb.kind, doc='"shift" or "delta".')
    timebase = property(lambda self: self._tb, doc=":class:`~lqgltr.TimeBase` of the matrices.")

    def __repr__(self) -> str:
        return (
            f"DiscreteStateSpace(n={self.nstates}, m={self.ninputs}, p={self.noutputs}, "
            f"Ts={self.Ts!r}, form={self.form!r})"
        )

    # conversions -------------------------------------------------------------
    def to_delta(self) -> DiscreteStateSpace:
        """The delta form: ``Fδ = (F - I)/Ts``, ``Gδ = G/Ts``, ``Kδ = K/Ts`` (eq. (18)).

        Returns ``self`` if already in delta form.
        """
        if self._tb.kind == "delta":
            return self
        F, G, _, _, K = self._mats
        Ts = self._tb.Ts
        return self._with_form("delta", (F - np.eye(F.shape[0])) / Ts, G / Ts, None if K is None else K / Ts)

    def to_shift(self) -> DiscreteStateSpace:
        """The shift form: ``F = I + Ts Fδ``, ``G = Ts Gδ``, ``K = Ts Kδ``.

        Returns ``self`` if already in shift form.
        """
        if self._tb.kind == "shift":
            return self
        F, G, _, _, K = self._mats
        Ts = self._tb.Ts
        return self._with_form("shift", np.eye(F.shape[0]) + Ts * F, Ts * G, None if K is None else Ts * K)

    def _with_form(self, form: str, F: np.ndarray, G: np.ndarray, K: Optional[np.ndarray]) -> DiscreteStateSpace:
        """This system's ``H``, ``D`` and ``Ts`` with ``F``, ``G``, ``K`` of ``form``."""
        _, _, H, D, _ = self._mats
        return DiscreteStateSpace(F, G, H, D, Ts=self._tb.Ts, form=form, K=K)

    def to_form(self, form: Union[str, TimeBase]) -> DiscreteStateSpace:
        """:meth:`to_shift` or :meth:`to_delta` by name (or :class:`~lqgltr.TimeBase`)."""
        kind = TimeBase.parse(form, self._tb.Ts, allowed=("shift", "delta")).kind
        return self.to_shift() if kind == "shift" else self.to_delta()

    def continuous_approximation(self) -> StateSpace:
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

    def innovation_model(self) -> DiscreteStateSpace:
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
        return DiscreteStateSpace(F, K, H, np.eye(p), Ts=self._tb.Ts, form=self._tb.kind)

    # interop -----------------------------------------------------------------
    @classmethod
    def from_control(cls, sys: Any, Ts: Optional[float] = None) -> DiscreteStateSpace:
        """From a discrete ``control.StateSpace``/``TransferFunction`` (shift form).

        ``Ts`` is taken from ``sys.dt``; pass ``Ts`` if ``sys.dt`` is ``True``
        (unspecified).

        Raises
        ------
        InvalidParameterError
            ``sys`` is continuous (use :meth:`StateSpace.from_control`), or ``Ts``
            contradicts ``sys.dt``.
        """
        A, B, C, D, dt = _external.control_matrices(sys, Ts)
        if dt == 0.0:
            raise InvalidParameterError(
                "the python-control system is continuous (dt = 0); use "
                "StateSpace.from_control (or lqgltr.interop.from_control)"
            )
        return cls(A, B, C, D, Ts=dt, form="shift")

    def to_control(self) -> Any:
        """To ``control.StateSpace`` with ``dt = Ts`` (delta form is converted to shift).

        The innovation gain ``K`` is not carried (python-control has no slot for it).
        """
        s = self.to_shift()
        return _external.control_module().ss(s.F, s.G, s.H, s.D, s.Ts)

    @classmethod
    def from_scipy(cls, sys: Any) -> DiscreteStateSpace:
        """From a discrete :class:`scipy.signal.dlti` system (shift form).

        Raises
        ------
        InvalidParameterError
            ``sys`` is a continuous ``lti`` (use :meth:`StateSpace.from_scipy`).
        """
        A, B, C, D, dt = _external.scipy_matrices(sys)
        if dt == 0.0:
            raise InvalidParameterError(
                "the scipy system is continuous (lti); use StateSpace.from_scipy "
                "(or lqgltr.interop.from_scipy)"
            )
        return cls(A, B, C, D, Ts=dt, form="shift")

    def to_scipy(self) -> Any:
        """To a discrete :class:`scipy.signal.StateSpace` with ``dt = Ts`` (shift form)."""
        import scipy.signal as sig

        s = self.to_shift()
        return sig.StateSpace(s.F, s.G, s.H, s.D, dt=s.Ts)


# ----------------------------------------------------------------------------
# realisations shared with lqgltr.armax
# ----------------------------------------------------------------------------


def _plant_ts(plant: Any) -> Optional[float]:
    """The sampling period a plant carries: ``None`` for a continuous :class:`StateSpace`
    (and for an object without ``Ts``), else its ``Ts`` (a shift or delta model's
    period is the same)."""
    if isinstance(plant, StateSpace):
        return None
    return getattr(plant, "Ts", None)


def _hybrid_plant(plant: Any, set_point: bool) -> dict[str, list[float]]:
    """The continuous plant ``{A, B, C}`` (row-major lists) of the hybrid simulation
    (``continuous_impl='hybrid'``), which runs the paper's regulator on an
    :class:`StateSpace` plant in continuous time; one channel or ``p``.

    Raises
    ------
    InvalidParameterError
        ``set_point`` (a set point ``r`` or a load was given), or ``plant`` is not a
        :class:`StateSpace`.
    """
    if set_point:
        raise InvalidParameterError(
            "the hybrid simulation runs the paper's regulator: no set point r, no load (use the sampled "
            "continuous_impl='zoh-direct')"
        )
    if not isinstance(plant, StateSpace):
        raise InvalidParameterError(
            "continuous_impl='hybrid' simulates the plant in continuous time: pass an lqgltr.StateSpace plant"
        )
    return {k: np.asarray(getattr(plant, k), dtype=float).ravel().tolist() for k in "ABC"}


def _companion(a: Any) -> np.ndarray:
    """Observer-canonical state matrix: first column ``-a``, ones on the superdiagonal
    (the ``F`` of (38))."""
    n = a.size
    _dense_guard(f"the companion matrix of an order-{n} model", n, n)
    F = np.zeros((n, n))
    F[:, 0] = -a
    F[np.arange(n - 1), np.arange(1, n)] = 1.0
    return F


def _tf_coefficients(num: Any, den: Any) -> tuple[np.ndarray, np.ndarray]:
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


# B, C (G, H) have a default only so that StateSpace(sys) can name the conversion
_required_in_signature(StateSpace.__init__, "B", "C")
_required_in_signature(DiscreteStateSpace.__init__, "G", "H")
