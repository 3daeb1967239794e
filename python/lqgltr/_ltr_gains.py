"""The gains of LQG/LTR (:mod:`lqgltr.ltr`): the cheap-control LTR gain (12)/(24), the
LQ gain of a DARE or the CARE (32)-(33), and the filter gains: Kalman predictor (4)
and filter (8) gains of the shift and delta forms, ``Kf`` of the CARE (35)-(36).
"""

from __future__ import annotations

import warnings
from typing import Any, NamedTuple, Optional, Union

import numpy as np
from numpy.typing import ArrayLike

from ._ltr_common import _care, _dare, _delta_gains, _parse, _plant, _rest, _shift_matrix
from ._validate import _as_float_array, _input_matrix, _output_matrix, _positive_scalar, _square
from .errors import InvalidParameterError, NonMinimumPhaseWarning, ShapeError, SingularMatrixError
from .lti import DiscreteStateSpace, StateSpace
from .riccati import KalmanGains, care, dare, kalman_gains, kalman_gains_continuous
from .timebase import TimeBase

__all__ = ["LQGain", "ltr_gain", "lq_gain", "discrete_filter_gains", "continuous_filter_gain"]


class LQGain(NamedTuple):
    """LQ state-feedback gain and Riccati solution.

    Attributes
    ----------
    Kc : (m, n) ndarray
        Gain of ``u = Kc x̂`` (minus sign included).
    X : (n, n) ndarray
        Stabilising Riccati solution (``X`` of the DARE, ``Xδ`` of the delta
        DARE, ``P_ρ`` of (32)).
    """

    Kc: np.ndarray
    X: np.ndarray


def _check_minimum_phase(sys, what):
    mp = sys.is_minimum_phase()
    if not mp:
        zeros = np.asarray(sys.zeros())
        warnings.warn(
            f"the plant is non-minimum-phase (zeros {np.round(zeros, 6).tolist()} lie outside "
            f"the stability region): perfect loop transfer recovery is impossible; {what}",
            NonMinimumPhaseWarning,
            stacklevel=3,
        )
    return mp


def ltr_gain(*args: Any, form: Optional[Union[str, TimeBase]] = None, Ts: Optional[float] = None,
             warn: bool = True) -> np.ndarray:
    """Cheap-control LTR gain, eq. (12) (shift) or (24) (delta).

    ``ltr_gain(sys, *, warn=True)`` — ``sys`` a shift or delta
    :class:`~lqgltr.DiscreteStateSpace` or an :class:`~lqgltr.ARMAX` model (its
    innovation form); ``ltr_gain(F, G, H, *, form="shift", Ts=None, warn=True)``.

    ``Kc = -(H G)⁻¹ H F`` (12), and in delta form
    ``Kc = -(1/Ts) (H Gδ)⁻¹ H (I + Ts Fδ)`` (24) — algebraically the same
    gain (``docs/conventions.md``), computed here from the delta matrices as
    ``-(H Gδ)⁻¹ (H/Ts + H Fδ)``.  It is the ``ρ → 0`` limit of the LQ gain
    with ``Q = HᵀH``, ``R = ρI`` for a minimum-phase plant, and makes
    ``H (F + G Kc) = 0``.

    Parameters
    ----------
    F : (n, n) array_like
        ``F`` (shift) or ``Fδ`` (delta).
    G : (n, m) array_like
        ``G`` or ``Gδ``.
    H : (m, n) array_like
        Output matrix; the plant must be square (``p = m``).
    form : {"shift", "delta"}
    Ts : float
        Sampling period; required for ``form="delta"`` (and used for the
        minimum-phase check in shift form, default 1).
    warn : bool, optional
        Issue :class:`NonMinimumPhaseWarning` if the plant has a zero outside
        the stability region (the gain then cancels it: the loop is
        internally unstable).

    Returns
    -------
    Kc : (m, n) ndarray
        Gain of ``u = Kc x̂[t|t]`` (11), (20).

    Raises
    ------
    SingularMatrixError
        ``det(H G) = 0`` (relative to ``‖H‖ ‖G‖``), or ``H G`` so small against
        ``H F`` (``H/Ts + H Fδ``) that the gain overflows float64.
    ShapeError, NonFiniteError, InvalidParameterError
        Bad input; ``form="continuous"`` (there is no finite cheap-control
        gain in continuous time: use :func:`lq_gain` with ``ρ > 0``).
    """
    if form == "continuous" or isinstance(args[0] if args else None, StateSpace):
        raise InvalidParameterError(
            "ltr_gain is defined for form 'shift' (12) or 'delta' (24); "
            "in continuous time use lq_gain with rho > 0"
        )
    tb, (F, G, H), rest = _parse("ltr_gain", args, 3, form, Ts, allowed=("shift", "delta"))
    _rest("ltr_gain", rest, (), {})
    form = tb.kind
    Ts = tb.Ts if tb.Ts is not None else 1.0  # shift form: Ts only names the variable
    F, G, H = _plant(F, G, H, form)
    HG = H @ G
    scale = max(np.linalg.norm(H, 2) * np.linalg.norm(G, 2), np.finfo(float).tiny)
    smin = np.linalg.svd(HG, compute_uv=False).min()
    if smin <= 1e2 * np.finfo(float).eps * scale * HG.shape[0]:
        raise SingularMatrixError(
            f"H G is singular (smallest singular value {smin:.3g}, relative "
            f"{smin / scale:.3g}): the cheap-control gain (12)/(24) does not exist"
        )
    with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
        if form == "shift":
            Kc = -np.linalg.solve(HG, H @ F)  # eq. (12)
        else:
            Kc = -np.linalg.solve(HG, H / Ts + H @ F)  # eq. (24)
    if not np.all(np.isfinite(Kc)):
        rhs = "H F" if form == "shift" else f"H/Ts + H Fδ (Ts = {Ts:g}; a larger Ts may help)"
        raise SingularMatrixError(
            f"the cheap-control gain (12)/(24) overflows float64: H G (smallest singular "
            f"value {smin:.3g}) is numerically singular relative to {rhs}"
        )
    if warn:
        _check_minimum_phase(
            DiscreteStateSpace(F, G, H, Ts=Ts, form=form),
            "the cheap-control gain (12)/(24) cancels the unstable zero(s) and does not "
            "stabilise the loop; use lq_gain with rho > 0",
        )
    return Kc


def lq_gain(*args: Any, rho: Optional[float] = None, form: Optional[Union[str, TimeBase]] = None,
            Ts: Optional[float] = None, Q: Optional[ArrayLike] = None, N: Optional[ArrayLike] = None) -> LQGain:
    """LQ state-feedback gain for finite ``ρ > 0`` in one formulation.

    ``lq_gain(sys, rho, *, Q=None)`` — ``sys`` a model object (its form and ``Ts``
    are used; an :class:`~lqgltr.ARMAX` model in its innovation form);
    ``lq_gain(F, G, H, rho, *, form="shift", Ts=None, Q=None)``.

    * shift: ``X`` from the DARE with ``Q = HᵀH``, ``R = ρI``;
      ``Kc = -(R + GᵀXG)⁻¹ GᵀXF``;
    * delta: ``Xδ`` from the delta DARE
      ``0 = Qδ + FδᵀX + XFδ + Ts FδᵀXFδ - (I+TsFδ)ᵀXGδ (Rδ + Ts GδᵀXGδ)⁻¹ GδᵀX(I+TsFδ)``
      with ``Qδ = HᵀH``, ``Rδ = ρI`` (the shift DARE with ``Q = Ts Qδ``,
      ``R = Ts Rδ``, divided by ``Ts``);
      ``Kc = -(Rδ + Ts GδᵀXδGδ)⁻¹ GδᵀXδ (I + Ts Fδ)``.  The gain equals the
      shift one (an LQ gain is invariant when ``Q`` and ``R`` are scaled
      together) and ``Xδ = Ts X``; ``Xδ`` tends to ``P_ρ`` of (32) as
      ``Ts → 0``;
    * continuous: ``P_ρ`` from the CARE (32)
      ``P A + AᵀP + CᵀC - (1/ρ) P B BᵀP = 0`` and ``Kc = -(1/ρ) BᵀP`` (33).

    Parameters
    ----------
    F, G, H : array_like
        ``(F, G, H)``, ``(Fδ, Gδ, H)`` or ``(A, B, C)``; shapes (n, n),
        (n, m), (p, n).  Need not be square.
    rho : float
        Control weight ``ρ > 0``.
    form : {"shift", "delta", "continuous"}
    Ts : float, optional
        Sampling period, required for ``form="delta"``; not used by the other
        forms (validated if given).
    Q : (n, n) array_like, optional
        State weight replacing ``HᵀH`` (symmetric positive semidefinite).
    N : (n, m) array_like, optional
        Cross weight of the cost ``xᵀQx + 2xᵀNu + uᵀRu`` (python-control's ``N``
        of ``lqr``/``dlqr``); the gains above become
        ``-(R + GᵀXG)⁻¹(GᵀXF + Nᵀ)`` (shift), ``-(Rδ + Ts GδᵀXδGδ)⁻¹(GδᵀXδ(I + Ts Fδ) + Nᵀ)``
        (delta, with ``Nδ = N`` scaled like ``Q``) and ``-R⁻¹(BᵀP + Nᵀ)`` (continuous),
        with ``X`` from the Riccati equation with cross term ``s=N``.

    Returns
    -------
    LQGain
        ``(Kc, X)``.

    Raises
    ------
    InvalidParameterError
        ``ρ <= 0``, unknown ``form``, missing ``Ts``.
    NoStabilizingSolutionError
        The Riccati equation has no stabilising solution.
    """
    tb, (F, G, H), rest = _parse("lq_gain", args, 3, form, Ts)
    rho = _rest("lq_gain", rest, ("rho",), {"rho": rho})["rho"]
    form, Ts = tb.kind, tb.Ts  # Ts is used by the delta form only
    rho = _positive_scalar("rho", rho)
    names = ("A", "B", "C") if form == "continuous" else ("F", "G", "H")
    F = _square(names[0], F)
    n = F.shape[0]
    G = _input_matrix(names[1], G, n)
    H = _output_matrix(names[2], H, n)
    m = G.shape[1]
    if Q is None:
        Q = H.T @ H
    else:
        Q = _square("Q", Q)
        if Q.shape != (n, n):
            raise ShapeError(f"Q must have shape ({n}, {n}), got {Q.shape}")
    R = rho * np.eye(m)
    if N is not None:
        N = _as_float_array("N", N)
        if N.ndim == 1:
            N = N.reshape(-1, 1)
        if N.shape != (n, m):
            raise ShapeError(f"N must have shape ({n}, {m}), got {N.shape}")
    NT = 0.0 if N is None else N.T
    if form == "shift":
        X = _dare(F, G, Q, R) if N is None else dare(F, G, Q, R, s=N)
        Kc = -np.linalg.solve(R + G.T @ X @ G, G.T @ X @ F + NT)
    elif form == "delta":
        Fs = np.eye(n) + Ts * F
        # delta DARE, Xδ = Ts X
        X = _dare(Fs, Ts * G, Ts * Q, Ts * R) if N is None else dare(Fs, Ts * G, Ts * Q, Ts * R, s=Ts * N)
        Kc = -np.linalg.solve(R + Ts * G.T @ X @ G, G.T @ X @ Fs + NT)
    else:
        X = _care(F, G, Q, R) if N is None else care(F, G, Q, R, s=N)  # eq. (32)
        Kc = -(G.T @ X + NT) / rho  # eq. (33)
    return LQGain(Kc, X)


def discrete_filter_gains(*args: Any, Sw: Optional[ArrayLike] = None, Sv: Optional[ArrayLike] = None,
                          form: Optional[Union[str, TimeBase]] = None, Ts: Optional[float] = None) -> KalmanGains:
    """Stationary Kalman gains (4), (5), (8) in shift or delta scaling.

    ``discrete_filter_gains(sys, Sw, Sv)`` — ``sys`` a shift or delta model object;
    ``discrete_filter_gains(F, H, Sw, Sv, *, form="shift", Ts=None)``.

    Parameters
    ----------
    F : (n, n) array_like
        ``F`` (shift) or ``Fδ`` (delta).
    H : (p, n) array_like
    Sw : (n, n) array_like
        Covariance ``Σw`` of the discrete process noise ``w[t]`` in (1).
    Sv : (p, p) array_like
        Covariance ``Σv`` of the measurement noise ``v[t]`` (positive definite).
        For a sampled continuous model with intensities ``W`` and ``V`` the
        usual choice is ``Σw ≈ Ts W``, ``Σv = V/Ts``; then the delta gains
        below tend to the continuous ones (36) as ``Ts → 0``.
    form : {"shift", "delta"}
    Ts : float
        Required for ``form="delta"``.

    Returns
    -------
    KalmanGains
        shift: ``Kp``, ``Kf``, ``P``, ``S`` of :func:`lqgltr.kalman_gains`; delta:
        ``Kp = Kpδ = Kp/Ts``, ``Kf = Kfδ = Kf/Ts`` (with ``Kpδ = (I + Ts Fδ) Kfδ``), the
        same ``P`` and ``S``.

    Raises
    ------
    NoStabilizingSolutionError
        If the filter Riccati equation (5) has no stabilising solution.
    """
    tb, (F, H), rest = _parse("discrete_filter_gains", args, 2, form, Ts, allowed=("shift", "delta"))
    kw = _rest("discrete_filter_gains", rest, ("Sw", "Sv"), {"Sw": Sw, "Sv": Sv})
    Sw, Sv = kw["Sw"], kw["Sv"]
    form, Ts = tb.kind, tb.Ts
    F = _square("F", F)
    n = F.shape[0]
    H = _output_matrix("H", H, n)
    p = H.shape[0]
    Sw = _square("Sw", Sw)
    Sv = _square("Sv", Sv)
    if Sw.shape != (n, n) or Sv.shape != (p, p):
        raise ShapeError(f"Sw must be ({n}, {n}) and Sv ({p}, {p}); got {Sw.shape}, {Sv.shape}")
    # (4), (5), (8): P from the dual DARE, Kf = P Hᵀ S⁻¹, Kp = F Kf (Kf never F⁻¹ Kp)
    g = kalman_gains(_shift_matrix(F, tb), H, Sw, Sv)
    if form == "delta":
        return _delta_gains(g.Kp / Ts, g.Kf / Ts, g.P, g.S, F, Ts)  # (21)-(22): Kpδ = Kp/Ts, Kfδ = Kf/Ts
    return g


def continuous_filter_gain(*args: Any, W: Optional[ArrayLike] = None, mu: float = 1.0) -> KalmanGains:
    """Continuous filter gain, eq. (35)-(36).

    ``continuous_filter_gain(sys, W, mu=1.0)`` — ``sys`` a continuous
    :class:`~lqgltr.StateSpace`; ``continuous_filter_gain(A, C, W, mu=1.0)``.

    ``A P + P Aᵀ + LᵀL - (1/μ) P CᵀC P = 0`` (35) (the dual CARE) and
    ``K_f^c = (1/μ) P Cᵀ`` (36).

    Parameters
    ----------
    A : (n, n) array_like
    C : (p, n) array_like
    W : (n, n) array_like
        Process-noise intensity ``LᵀL`` (symmetric positive semidefinite);
        e.g. ``B Bᵀ`` (noise at the plant input) or ``k kᵀ`` with ``k`` the
        delta model's innovation gain (``docs/conventions.md``).
    mu : float, optional
        Measurement-noise intensity ``μ > 0`` (``μ I``), default 1.

    Returns
    -------
    KalmanGains
        ``form="continuous"``: ``Kp = Kf = K_f^c`` (in continuous time predictor and
        filter coincide), ``P = P_μ``, ``S = μ I``.
    """
    _, (A, C), rest = _parse("continuous_filter_gain", args, 2, None, None,
                             allowed=("continuous",), default="continuous")
    kw = _rest("continuous_filter_gain", rest, ("W", "mu"), {"W": W})
    W, mu = kw["W"], kw.get("mu", mu)
    A = _square("A", A)
    n = A.shape[0]
    C = _output_matrix("C", C, n)
    W = _square("W", W)
    if W.shape != (n, n):
        raise ShapeError(f"W must have shape ({n}, {n}), got {W.shape}")
    mu = _positive_scalar("mu", mu)
    # eqs. (35)-(36): the continuous Kalman gain with V = μ I, no cross intensity
    return kalman_gains_continuous(A, C, W, mu * np.eye(C.shape[0]))
