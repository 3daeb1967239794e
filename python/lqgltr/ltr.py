"""Loop transfer recovery: gains, compensators and frequency-domain analysis.

Sections 3-5 of the paper, in the three formulations of the package
(shift ``z``, delta ``γ = (z-1)/Ts``, continuous ``s``), for SISO and square
MIMO systems.

Sign conventions (``docs/conventions.md``, used everywhere below)
------------------------------------------------------------------------
* The control law is the paper's ``u = Kc x̂`` with the minus sign inside
  ``Kc`` (eq. (11), (12), (33)).
* Compensators are returned in the **negative-feedback** convention
  ``u = -K y``, so that recovery reads ``G·K = Φ`` and the loop transfer
  function broken at the plant output is ``G·K``.
* Every compensator is derived from the recursions, not transcribed from the
  paper's (13), (17), (26), (31), which have sign slips:

  - filter-based, shift, from (7) + (11):
    ``K(z) = -z Kc [zI - (I - Kf H)(F + G Kc)]⁻¹ Kf``;
  - predictor-based, shift, from (3) + (16):
    ``K(z) = -Kc [zI - F - G Kc + Kp H]⁻¹ Kp``;
  - filter-based, delta, from (20)-(23):
    ``K(γ) = -(1 + Ts γ) Kc [γI - Mδ]⁻¹ Kfδ`` with
    ``Mδ = Fδ + Gδ Kc - Kfδ H (I + Ts (Fδ + Gδ Kc))``;
  - predictor-based, delta, from (22):
    ``K(γ) = -Kc [γI - Fδ - Gδ Kc + Kpδ H]⁻¹ Kpδ``;
  - continuous, from ``x̂' = A x̂ + B u + Kf (y - C x̂)``, ``u = Kc x̂``:
    ``K(s) = -Kc [sI - A - B Kc + Kf C]⁻¹ Kf`` (the paper's (31) with the
    signs of ``B Kc`` and ``Kf C`` as they follow from the recursion).

* Filter gains: ``Kp`` (4), ``Kf`` (8), ``Kp = F Kf``; delta scaling
  ``Kfδ = Kf/Ts``, ``Kpδ = Kp/Ts = (I + Ts Fδ) Kfδ``.  The return ratio of the
  filter is ``Φ(z) = H (zI - F)⁻¹ Kp`` (14), ``Φ(γ) = H (γI - Fδ)⁻¹ Kpδ`` (19)
  (the same function of frequency) and ``Φ(s) = C (sI - A)⁻¹ Kf``.

With the cheap-control gain (12) (equivalently (24)) ``H (F + G Kc) = 0``, so
the coupling term ``Kf H (F + G Kc)`` vanishes and the filter-based loop
recovers ``Φ`` exactly (Maciejowski 1985): ``Δ = G·K - Φ = 0`` (15), (25).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from typing import Any, NamedTuple, Optional, Union, cast

import numpy as np
from numpy.typing import ArrayLike

from . import _external
from ._validate import (
    _as_float_array,
    _input_matrix,
    _nonneg_scalar,
    _omega,
    _output_matrix,
    _positive_scalar,
    _square,
)
from .armax import ARMAX
from .errors import (
    InvalidParameterError,
    NonMinimumPhaseWarning,
    ShapeError,
    SingularMatrixError,
)
from .lti import DiscreteStateSpace, StateSpace, zoh
from .riccati import KalmanGains, care, dare, kalman_gains, kalman_gains_continuous
from .timebase import FORMS, TimeBase

__all__ = [
    "LQGProblem",
    "LQGain",
    "RecoveryResult",
    "ConvergenceStudy",
    "ltr_gain",
    "lq_gain",
    "discrete_filter_gains",
    "continuous_filter_gain",
    "compensator",
    "feedback_loop",
    "recovery",
    "recovery_for",
    "delta_convergence",
]

_CONTROLLERS = ("filter", "predictor")


# ----------------------------------------------------------------------------
# Riccati back-ends: the package's Rust solvers (lqgltr.riccati)
# ----------------------------------------------------------------------------


def _dare(a, b, q, r):
    """Stabilising solution of ``X = aᵀXa - aᵀXb (r + bᵀXb)⁻¹ bᵀXa + q`` (Rust SDA + Newton)."""
    return dare(a, b, q, r)


def _care(a, b, q, r):
    """Stabilising solution of ``aᵀX + Xa - Xb r⁻¹ bᵀX + q = 0`` (Rust SDA + Newton)."""
    return care(a, b, q, r)


def _delta_gains(Kp, Kf, P, S, F_delta, Ts):
    """The :class:`~lqgltr.KalmanGains` of the delta form: ``Kp``, ``Kf`` already delta-scaled."""
    return KalmanGains(Kp=Kp, Kf=Kf, P=P, S=S, Kp_delta=Kp, Kf_delta=Kf, F_delta=F_delta, Ts=Ts, form="delta")


# ----------------------------------------------------------------------------
# validation
# ----------------------------------------------------------------------------


_MODELS = (StateSpace, DiscreteStateSpace, ARMAX)


def _parse(fname, args, nmats, form, Ts, *, allowed=FORMS, default="shift", need_Ts=False):
    """The one adapter between the two spellings of the LTR functions.

    ``fname(sys, *rest)`` reads the matrices and the time base from a model object
    (an :class:`~lqgltr.ARMAX` model is taken in its innovation form (38)-(39));
    ``fname(F, G, H, *rest, form=..., Ts=...)`` (or ``(F, H, ...)`` for the filter
    gains) builds the time base from ``form`` and ``Ts``.  Returns
    ``(timebase, matrices, rest)``; ``need_Ts``: a discrete time base must carry ``Ts``.
    """
    if args and _external.foreign_kind(args[0]):  # python-control / scipy.signal: converted here
        from .interop import as_model

        args = (as_model(args[0]),) + tuple(args[1:])
    if args and isinstance(args[0], _MODELS):
        sys: Any = args[0]
        if form is not None or Ts is not None:
            raise InvalidParameterError(
                f"{fname}: the form and Ts are read from the model object; do not pass "
                "form= or Ts= with it"
            )
        if isinstance(sys, ARMAX):
            sys = sys.innovation_form()
        tb = sys.timebase
        if tb.kind not in allowed:
            raise InvalidParameterError(f"{fname} is defined for form {allowed}, got a {tb.kind} model")
        mats: tuple = (sys.A, sys.B, sys.C) if tb.kind == "continuous" else (sys.F, sys.G, sys.H)
        if nmats == 2:
            mats = (mats[0], mats[2])
        return tb, mats, args[1:]
    if len(args) < nmats:
        what = "(F, G, H)" if nmats == 3 else "(F, H)"
        raise TypeError(f"{fname}() takes a model object or the matrices {what}, got {len(args)} argument(s)")
    tb = TimeBase.parse(default if form is None else form, Ts, allowed=allowed)
    if need_Ts and tb.is_discrete:
        tb.need_Ts(f"{fname} in {tb.kind} form")
    return tb, args[:nmats], args[nmats:]


def _rest(fname, rest, names, given):
    """Positional arguments after the model/matrices, merged with their keywords."""
    if len(rest) > len(names):
        raise TypeError(f"{fname}() got {len(rest) - len(names)} positional argument(s) too many")
    out = dict(given)
    for name, v in zip(names, rest):
        if out.get(name) is not None:
            raise TypeError(f"{fname}() got multiple values for argument {name!r}")
        out[name] = v
    return out


def _controller(controller):
    if controller not in _CONTROLLERS:
        raise InvalidParameterError(
            f"controller must be 'filter' or 'predictor', got {controller!r}"
        )
    return controller


def _plant(F, G, H, form):
    """Validate ``(F, G, H)`` of a square plant; names follow the form."""
    names = ("A", "B", "C") if form == "continuous" else ("F", "G", "H")
    F = _square(names[0], F)
    n = F.shape[0]
    G = _input_matrix(names[1], G, n)
    H = _output_matrix(names[2], H, n)
    if H.shape[0] != G.shape[1]:
        raise ShapeError(
            f"LTR needs a square plant (as many outputs as inputs): {names[2]} has "
            f"{H.shape[0]} row(s), {names[1]} has {G.shape[1]} column(s)"
        )
    return F, G, H


def _filter_gain_matrix(name, K, n, p):
    K = _as_float_array(name, K)
    if K.ndim == 1:
        K = K.reshape(-1, 1)
    if K.shape != (n, p):
        raise ShapeError(f"{name} must have shape (n, p) = ({n}, {p}), got {np.shape(K)}")
    return K


def _control_gain_matrix(name, K, m, n):
    K = _as_float_array(name, K)
    if K.ndim == 1:
        K = K.reshape(1, -1)
    if K.shape != (m, n):
        raise ShapeError(f"{name} must have shape (m, n) = ({m}, {n}), got {np.shape(K)}")
    return K


def _system(F, G, H, tb, D=None):
    if tb.kind == "continuous":
        return StateSpace(F, G, H, D)
    return DiscreteStateSpace(F, G, H, D, form=tb)


def _shift_matrix(F, tb):
    """``F`` of the shift form: ``F`` itself, or ``I + Ts Fδ``."""
    if tb.kind == "delta":
        return np.eye(F.shape[0]) + tb.Ts * F
    return F


# ----------------------------------------------------------------------------
# gains
# ----------------------------------------------------------------------------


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


# ----------------------------------------------------------------------------
# compensators
# ----------------------------------------------------------------------------


def compensator(*args: Any, Kc: Optional[ArrayLike] = None, Kf: Optional[ArrayLike] = None,
                form: Optional[Union[str, TimeBase]] = None, Ts: Optional[float] = None,
                controller: str = "filter") -> Union[StateSpace, DiscreteStateSpace]:
    """LQG compensator ``u = -K y`` derived from the filter recursions.

    ``compensator(sys, Kc, Kf, *, controller="filter")`` — ``sys`` a model object;
    ``compensator(F, G, H, Kc, Kf, *, form="shift", Ts=None, controller="filter")``.

    Parameters
    ----------
    F, G, H : array_like
        Plant ``(F, G, H)``, ``(Fδ, Gδ, H)`` or ``(A, B, C)``.
    Kc : (m, n) array_like
        Gain of ``u = Kc x̂``.
    Kf : (n, p) array_like
        Filter gain of the form: ``Kf`` (8), ``Kfδ`` or ``K_f^c`` (36).  The
        predictor gain is formed from it (``Kp = F Kf``,
        ``Kpδ = (I + Ts Fδ) Kfδ``).
    form : {"shift", "delta", "continuous"}
    Ts : float
        Required for the discrete forms.
    controller : {"filter", "predictor"}
        ``u = Kc x̂[t|t]`` ((11), (20)) or ``u = Kc x̂[t|t-1]`` (16).  The
        continuous formulation has one observer and accepts "filter" only.

    Returns
    -------
    DiscreteStateSpace or StateSpace
        ``K`` in the form's own matrices.  Realisations (state ``ξ``):

        * shift, filter: ``ξ = (I - Kf H) x̂[t|t-1] = x̂[t|t] - Kf y[t]``,
          ``M = (I - Kf H)(F + G Kc)``: ``(M, M Kf, -Kc, -Kc Kf)`` — not
          strictly proper;
        * shift, predictor: ``(F + G Kc - Kp H, Kp, -Kc, 0)``;
        * delta, filter: ``ξ = x̂[t|t] - Ts Kfδ y[t]``,
          ``Mδ = Fδ + Gδ Kc - Kfδ H (I + Ts (Fδ + Gδ Kc))``:
          ``(Mδ, (I + Ts Mδ) Kfδ, -Kc, -Ts Kc Kfδ)``;
        * delta, predictor: ``(Fδ + Gδ Kc - Kpδ H, Kpδ, -Kc, 0)``;
        * continuous: ``(A + B Kc - Kf C, Kf, -Kc, 0)``.
    """
    tb, (F, G, H), rest = _parse("compensator", args, 3, form, Ts, need_Ts=True)
    kw = _rest("compensator", rest, ("Kc", "Kf"), {"Kc": Kc, "Kf": Kf})
    Kc, Kf, form, Ts = kw["Kc"], kw["Kf"], tb.kind, tb.Ts
    controller = _controller(controller)
    names = ("A", "B", "C") if form == "continuous" else ("F", "G", "H")
    F = _square(names[0], F)
    n = F.shape[0]
    G = _input_matrix(names[1], G, n)
    H = _output_matrix(names[2], H, n)
    m, p = G.shape[1], H.shape[0]
    Kc = _control_gain_matrix("Kc", Kc, m, n)
    Kf = _filter_gain_matrix("Kf", Kf, n, p)
    I = np.eye(n)
    if form == "continuous":
        if controller != "filter":
            raise InvalidParameterError(
                "the continuous formulation has a single observer; controller must be 'filter'"
            )
        return StateSpace(F + G @ Kc - Kf @ H, Kf, -Kc)  # eq. (31), signs from the recursion
    if form == "shift":
        if controller == "filter":
            M = (I - Kf @ H) @ (F + G @ Kc)  # eq. (7) with (11)
            return DiscreteStateSpace(M, M @ Kf, -Kc, -Kc @ Kf, Ts=Ts, form="shift")
        Kp = F @ Kf  # eq. (4)
        return DiscreteStateSpace(F + G @ Kc - Kp @ H, Kp, -Kc, Ts=Ts, form="shift")  # (3)+(16)
    # delta
    if controller == "filter":
        Fc = F + G @ Kc
        Md = Fc - Kf @ H @ (I + Ts * Fc)  # eq. (21)-(23) with (20)
        return DiscreteStateSpace(
            Md, (I + Ts * Md) @ Kf, -Kc, -Ts * Kc @ Kf, Ts=Ts, form="delta"
        )
    Kp = (I + Ts * F) @ Kf  # after (22): Kpδ = (I + Ts Fδ) Kfδ
    return DiscreteStateSpace(F + G @ Kc - Kp @ H, Kp, -Kc, Ts=Ts, form="delta")  # eq. (22)


def _mats(sys):
    if isinstance(sys, StateSpace):
        return sys.A, sys.B, sys.C, sys.D
    return sys.F, sys.G, sys.H, sys.D


def feedback_loop(plant: Union[StateSpace, DiscreteStateSpace],
                  comp: Union[StateSpace, DiscreteStateSpace]) -> Union[StateSpace, DiscreteStateSpace]:
    """Closed loop of ``plant`` and the compensator ``u = r - K y``.

    Parameters
    ----------
    plant : StateSpace or DiscreteStateSpace
        ``(n, m)`` inputs ``u``, outputs ``y`` (``p``).
    comp : StateSpace or DiscreteStateSpace
        ``K`` with ``p`` inputs and ``m`` outputs, of the same time base (a
        discrete ``comp`` is converted to the plant's form).

    Returns
    -------
    StateSpace or DiscreteStateSpace
        ``r → y`` with state ``(x, ξ)``; its :meth:`~StateSpace.poles` are the
        closed-loop poles of the interconnection (in the plant's variable),
        :meth:`~StateSpace.is_stable` tells internal stability.

    Raises
    ------
    InvalidParameterError
        Time bases or sampling periods differ.
    ShapeError
        Dimensions do not fit.
    SingularMatrixError
        ``I + D_K D`` is singular (ill-posed algebraic loop).
    """
    if isinstance(plant, StateSpace) != isinstance(comp, StateSpace) or not isinstance(
        plant, (StateSpace, DiscreteStateSpace)
    ) or not isinstance(comp, (StateSpace, DiscreteStateSpace)):
        raise InvalidParameterError(
            "plant and compensator must both be StateSpace or both DiscreteStateSpace"
        )
    if isinstance(plant, DiscreteStateSpace) and isinstance(comp, DiscreteStateSpace):  # both, as checked above
        if not math.isclose(plant.Ts, comp.Ts, rel_tol=1e-12):
            raise InvalidParameterError(
                f"sampling periods differ: plant Ts={plant.Ts}, compensator Ts={comp.Ts}"
            )
        comp = comp.to_form(plant.form)
    F, G, H, Dp = _mats(plant)
    Ak, Bk, Ck, Dk = _mats(comp)
    m, p = G.shape[1], H.shape[0]
    if Bk.shape[1] != p or Ck.shape[0] != m:
        raise ShapeError(
            f"compensator must map the plant's {p} output(s) to its {m} input(s), got "
            f"{Bk.shape[1]} input(s) and {Ck.shape[0]} output(s)"
        )
    Iu = np.eye(m) + Dk @ Dp
    try:
        E = np.linalg.inv(Iu)
    except np.linalg.LinAlgError:
        raise SingularMatrixError("I + D_K D is singular: the feedback loop is ill-posed") from None
    # u = E (r - Ck ξ - Dk H x), y = H x + Dp u
    Acl = np.block(
        [
            [F - G @ E @ Dk @ H, -G @ E @ Ck],
            [Bk @ (H - Dp @ E @ Dk @ H), Ak - Bk @ Dp @ E @ Ck],
        ]
    )
    Bcl = np.vstack([G @ E, Bk @ Dp @ E])
    Ccl = np.hstack([H - Dp @ E @ Dk @ H, -Dp @ E @ Ck])
    Dcl = Dp @ E
    if isinstance(plant, StateSpace):
        return StateSpace(Acl, Bcl, Ccl, Dcl)
    return DiscreteStateSpace(Acl, Bcl, Ccl, Dcl, Ts=plant.Ts, form=plant.form)


# ----------------------------------------------------------------------------
# frequency-domain analysis
# ----------------------------------------------------------------------------


def _sv(X):
    """Singular values of each (p, p) slice, descending: (N, p)."""
    return np.linalg.svd(X, compute_uv=False)


@dataclass(frozen=True)
class RecoveryResult:
    """Frequency-domain LTR analysis on a grid (returned by :func:`recovery`).

    Attributes
    ----------
    omega : (N,) ndarray
        Angular frequencies, rad/s.
    form, controller : str
    rho : float
        ``0`` for the cheap-control gain (12)/(24).
    Ts : float or None
    Kc : (m, n) ndarray
        Control gain used (``u = Kc x̂``).
    Kf, Kp : (n, p) ndarray
        Filter and predictor gains in the form's scaling.
    plant, comp : StateSpace or DiscreteStateSpace
        ``G`` and the compensator ``K`` (``u = -K y``).
    closed_loop : StateSpace or DiscreteStateSpace
        :func:`feedback_loop` of ``plant`` and ``comp``.
    G, K : (N, p, p) complex ndarray
        Frequency responses of plant and compensator.
    phi, loop, delta : (N, p, p) complex ndarray
        ``Φ``, ``G·K`` and ``Δ = G·K - Φ`` ((15), (25)).
    sv_phi, sv_loop, sv_delta : (N, p) ndarray
        Singular values, descending.
    ratio : (N,) ndarray
        ``σ̄(Δ)/σ̄(Φ)`` per frequency.
    minimum_phase : bool
        All plant zeros inside the stability region.
    closed_loop_stable : bool
        Internal stability of the interconnection.
    """

    omega: np.ndarray
    form: str
    controller: str
    rho: float
    Ts: Optional[float]
    Kc: np.ndarray
    Kf: np.ndarray
    Kp: np.ndarray
    plant: Union[StateSpace, DiscreteStateSpace]
    comp: Union[StateSpace, DiscreteStateSpace]
    closed_loop: Union[StateSpace, DiscreteStateSpace]
    G: np.ndarray
    K: np.ndarray
    phi: np.ndarray
    loop: np.ndarray
    delta: np.ndarray
    sv_phi: np.ndarray
    sv_loop: np.ndarray
    sv_delta: np.ndarray
    ratio: np.ndarray
    minimum_phase: bool
    closed_loop_stable: bool

    @property
    def max_ratio(self) -> float:
        """Largest ``σ̄(Δ)/σ̄(Φ)`` over the whole grid."""
        return float(np.max(self.ratio))

    def max_ratio_in(self, wmin: float, wmax: float) -> float:
        """Largest ``σ̄(Δ)/σ̄(Φ)`` over ``wmin <= ω <= wmax`` (rad/s).

        Raises
        ------
        InvalidParameterError
            If no grid point lies in the band.
        """
        sel = (self.omega >= wmin) & (self.omega <= wmax)
        if not np.any(sel):
            raise InvalidParameterError(f"no frequency of the grid lies in [{wmin}, {wmax}]")
        return float(np.max(self.ratio[sel]))

    @property
    def closed_loop_poles(self) -> np.ndarray:
        """Poles of the feedback interconnection, in the plant's variable."""
        return self.closed_loop.poles()


def recovery(*args: Any, Kf: Optional[ArrayLike] = None, omega: Optional[ArrayLike] = None,
             form: Optional[Union[str, TimeBase]] = None, Ts: Optional[float] = None, controller: str = "filter",
             rho: float = 0.0, Kc: Optional[ArrayLike] = None, warn: bool = True) -> RecoveryResult:
    """Loop transfer recovery analysis over a frequency grid.

    ``recovery(sys, Kf, omega, *, controller="filter", rho=0.0, Kc=None, warn=True)`` —
    ``sys`` a model object (an :class:`~lqgltr.ARMAX` model in its innovation form);
    ``recovery(F, G, H, Kf, omega, *, form="shift", Ts=None, ...)``.

    Computes the control gain (cheap-control (12)/(24) for ``rho = 0``, LQ
    for ``rho > 0``), the compensator (:func:`compensator`), and on the grid
    the plant ``G``, the compensator ``K``, the filter return ratio ``Φ``
    ((14), (19), ``C(sI-A)⁻¹Kf``), the loop ``G·K`` and ``Δ = G·K - Φ``
    ((15), (25)), all vectorised (one batched solve per transfer function).

    Parameters
    ----------
    F, G, H : array_like
        Square plant: shift ``(F, G, H)``, delta ``(Fδ, Gδ, H)`` or
        continuous ``(A, B, C)``; (n, n), (n, m), (m, n).
    Kf : (n, m) array_like
        Filter gain of the form: ``Kf`` (8), ``Kfδ = Kf/Ts`` or ``K_f^c`` (36).
    omega : (N,) array_like
        Angular frequencies, rad/s (finite; for discrete forms frequencies
        above ``π/Ts`` alias).
    form : {"shift", "delta", "continuous"}
    Ts : float
        Sampling period, required for the discrete forms.
    controller : {"filter", "predictor"}
        ``u = Kc x̂[t|t]`` or ``u = Kc x̂[t|t-1]`` (16) (discrete only).
    rho : float, optional
        ``0`` (default) for the cheap-control gain (discrete only), ``> 0``
        for the LQ gain (:func:`lq_gain`, ``Q = HᵀH``, ``R = ρI``).
    Kc : (m, n) array_like, optional
        Use this control gain instead (``rho`` is then only recorded).
    warn : bool, optional
        Warn (:class:`NonMinimumPhaseWarning`) for a non-minimum-phase plant.

    Returns
    -------
    RecoveryResult

    Raises
    ------
    ShapeError
        Non-square plant, inconsistent shapes, ``omega`` not 1-D.
    InvalidParameterError
        Unknown ``form``/``controller``, missing ``Ts``, ``rho < 0``,
        ``rho = 0`` in continuous time, ``controller="predictor"`` in
        continuous time.
    SingularMatrixError
        ``det(HG) = 0`` with ``rho = 0``, or a frequency at a pole.
    NoStabilizingSolutionError
        For ``rho > 0`` when the Riccati equation has no stabilising solution.
    """
    tb, (F, G, H), rest = _parse("recovery", args, 3, form, Ts, need_Ts=True)
    kw = _rest("recovery", rest, ("Kf", "omega"), {"Kf": Kf, "omega": omega})
    Kf, omega, form, Ts = kw["Kf"], kw["omega"], tb.kind, tb.Ts
    controller = _controller(controller)
    if form == "continuous" and controller != "filter":
        raise InvalidParameterError(
            "the continuous formulation has a single observer; controller must be 'filter'"
        )
    rho = _nonneg_scalar("rho", rho)
    F, G, H = _plant(F, G, H, form)
    n, m = G.shape
    Kf = _filter_gain_matrix("Kf", Kf, n, m)
    w = _omega(omega)
    if w.size == 0:
        raise ShapeError("omega must contain at least one frequency")
    plant = _system(F, G, H, tb)
    mp = plant.is_minimum_phase()
    if Kc is not None:
        Kc = _control_gain_matrix("Kc", Kc, m, n)
    elif rho == 0.0:
        if form == "continuous":
            raise InvalidParameterError(
                "rho = 0 has no finite gain in continuous time; give rho > 0 (eq. (32)-(33))"
            )
        Kc = ltr_gain(plant, warn=False)
    else:
        Kc = lq_gain(plant, rho).Kc
    if warn and not mp and controller == "filter":
        what = (
            "the cheap-control gain cancels the unstable zero(s), so Δ = 0 only formally "
            "and the loop is internally unstable"
            if rho == 0.0 and form != "continuous"
            else "Δ = G·K - Φ does not vanish as rho → 0"
        )
        _check_minimum_phase(plant, what)
    if form == "shift":
        Kp = F @ Kf  # eq. (4)
    elif form == "delta":
        Kp = (np.eye(n) + Ts * F) @ Kf  # Kpδ = (I + Ts Fδ) Kfδ
    else:
        Kp = Kf
    comp = compensator(plant, Kc, Kf, controller=controller)
    cl = feedback_loop(plant, comp)
    phi_sys = _system(F, Kp, H, tb)  # eq. (14), (19), C(sI-A)^-1 Kf
    Gw = plant.freqresp(w)
    Kw = comp.freqresp(w)
    phi = phi_sys.freqresp(w)
    loop = Gw @ Kw
    delta = loop - phi  # eq. (15), (25)
    sv_phi, sv_loop, sv_delta = _sv(phi), _sv(loop), _sv(delta)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(sv_phi[:, 0] > 0, sv_delta[:, 0] / sv_phi[:, 0], np.inf)
    return RecoveryResult(
        omega=w, form=form, controller=controller, rho=rho, Ts=Ts, Kc=Kc, Kf=Kf, Kp=Kp,
        plant=plant, comp=comp, closed_loop=cl, G=Gw, K=Kw, phi=phi, loop=loop,
        delta=delta, sv_phi=sv_phi, sv_loop=sv_loop, sv_delta=sv_delta, ratio=ratio,
        minimum_phase=bool(mp), closed_loop_stable=bool(cl.is_stable()),
    )


def recovery_for(sys: Any, Kf: ArrayLike, omega: ArrayLike, *, controller: str = "filter", rho: float = 0.0,
                 Kc: Optional[ArrayLike] = None, warn: bool = True) -> RecoveryResult:
    """:func:`recovery` for a model object (the same as ``recovery(sys, Kf, omega, ...)``).

    Parameters
    ----------
    sys : DiscreteStateSpace, StateSpace or ARMAX
        The plant; its form (shift/delta/continuous) and ``Ts`` are used.  An
        :class:`~lqgltr.ARMAX` model is taken in its innovation form
        (38)-(39) (shift).
    Kf : (n, p) array_like
        Filter gain in the plant's form.
    omega, controller, rho, Kc, warn
        As in :func:`recovery`.
    """
    if not isinstance(sys, _MODELS):
        raise InvalidParameterError(
            f"sys must be a StateSpace, DiscreteStateSpace or ARMAX, got {type(sys).__name__}"
        )
    return recovery(sys, Kf, omega, controller=controller, rho=rho, Kc=Kc, warn=warn)


# ----------------------------------------------------------------------------
# one problem object
# ----------------------------------------------------------------------------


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

    def __repr__(self) -> str:
        return f"LQGProblem({self.plant!r}, rho={self.rho!r})"


# ----------------------------------------------------------------------------
# Ts → 0
# ----------------------------------------------------------------------------


@dataclass(frozen=True)
class ConvergenceStudy:
    """Distances of the delta quantities from the continuous ones against ``Ts``.

    Every entry of ``errors`` is an ``(len(Ts),)`` array of relative
    errors (spectral / max-over-grid norms), ``rates`` the slope of
    ``log error`` against ``log Ts`` fitted by least squares on the smaller
    half of the sampling periods (the asymptotic rate).
    """

    Ts: np.ndarray
    errors: dict
    rates: dict


def delta_convergence(*args: Any, W: Optional[ArrayLike] = None, Ts_values: Optional[ArrayLike] = None,
                      V: Optional[ArrayLike] = None, rho: float = 1e-2,
                      omega: Optional[ArrayLike] = None) -> ConvergenceStudy:
    """How the delta design converges to the continuous one as ``Ts → 0``.

    ``delta_convergence(sys, W, Ts_values, ...)`` — ``sys`` a continuous
    :class:`~lqgltr.StateSpace`; ``delta_convergence(A, B, C, W, Ts_values, ...)``.

    For each ``Ts`` the plant is discretised by ZOH (:func:`~lqgltr.zoh`),
    the discrete noise is ``Σw = Ts W``, ``Σv = V/Ts``, and the following are
    compared with their continuous counterparts (relative errors):

    ``Fdelta`` ``‖Fδ - A‖/‖A‖``; ``Gdelta`` ``‖Gδ - B‖/‖B‖``;
    ``G_gamma`` ``max_ω σ̄(G(γ) - G(jω)) / max σ̄(G(jω))``;
    ``G_z`` ``max σ̄(G(z))`` at the fixed points ``z = ±j, -1`` (→ 0);
    ``X_lq`` ``‖Xδ - P_ρ‖/‖P_ρ‖`` (delta DARE vs (32));
    ``Kc_lq`` ``‖Kc - Kc^c‖/‖Kc^c‖`` (vs (33));
    ``P_kf`` ``‖P - P_μ‖/‖P_μ‖`` (vs (35)); ``Kf`` ``‖Kfδ - K_f^c‖/‖K_f^c‖``
    and ``Kp`` ``‖Kpδ - K_f^c‖/‖K_f^c‖`` (vs (36));
    ``Phi`` ``Φ(γ)`` (19) vs ``C(jωI - A)⁻¹K_f^c``;
    ``K_comp`` the delta filter compensator with the LQ gain vs (31);
    ``loop`` ``G(γ)K(γ)`` vs ``G(jω)K(jω)``.

    Parameters
    ----------
    A, B, C : array_like
        Continuous square plant.
    W : (n, n) array_like
        Process-noise intensity ``LᵀL`` of (35).
    Ts_values : (k,) array_like
        Sampling periods, ``> 0``.
    V : (p, p) array_like, optional
        Measurement-noise intensity (default ``I``, i.e. ``μ = 1``).
    rho : float, optional
        Control weight of the LQ designs, ``> 0``.
    omega : (N,) array_like, optional
        Grid for the frequency responses (default 60 points in
        ``[0.01, 0.5 π / max Ts]`` rad/s, below every Nyquist frequency).

    Returns
    -------
    ConvergenceStudy
        Where a continuous reference is zero (``A = 0``, say) the error is the
        absolute one.

    Raises
    ------
    ShapeError
        Non-square plant (``p != m``) or inconsistent shapes.
    InvalidParameterError, NonFiniteError
        Fewer than two ``Ts``, ``Ts <= 0``, ``rho <= 0``, NaN/inf input.
    NoStabilizingSolutionError
        A Riccati equation of the comparison has no stabilising solution.
    """
    _, (A, B, C), rest = _parse("delta_convergence", args, 3, None, None,
                                allowed=("continuous",), default="continuous")
    kw = _rest("delta_convergence", rest, ("W", "Ts_values"), {"W": W, "Ts_values": Ts_values})
    W, Ts_values = kw["W"], kw["Ts_values"]
    A, B, C = _plant(A, B, C, "continuous")
    n = A.shape[0]
    p = C.shape[0]
    W = _square("W", W)
    V = np.eye(p) if V is None else _square("V", V)
    if W.shape != (n, n) or V.shape != (p, p):
        raise ShapeError(f"W must be ({n}, {n}) and V ({p}, {p})")
    Ts_arr = _as_float_array("Ts_values", Ts_values).reshape(-1)
    if Ts_arr.size < 2 or np.any(Ts_arr <= 0):
        raise InvalidParameterError("Ts_values needs at least two sampling periods, all > 0")
    rho = _positive_scalar("rho", rho)
    if omega is None:
        omega = np.geomspace(0.01, 0.5 * np.pi / Ts_arr.max(), 60)
    w = _omega(omega)
    cont = StateSpace(A, B, C)
    Kcc, Xc = lq_gain(cont, rho)
    kfc = continuous_filter_gain(A, C, W, mu=1.0) if np.allclose(V, np.eye(p)) else None
    if kfc is None:
        Pc = _care(A.T, C.T, W, V)
        Kfcm = np.linalg.solve(V, C @ Pc).T
    else:
        Pc, Kfcm = kfc.P, kfc.Kf
    Gs = cont.freqresp(w)
    Phis = StateSpace(A, Kfcm, C).freqresp(w)
    Ks = compensator(A, B, C, Kcc, Kfcm, form="continuous").freqresp(w)
    Ls = Gs @ Ks
    zpts = np.array([1j, -1j, -1.0])
    keys = ("Fdelta", "Gdelta", "G_gamma", "G_z", "X_lq", "Kc_lq", "P_kf", "Kf", "Kp",
            "Phi", "K_comp", "loop")
    errs = {k: np.empty(Ts_arr.size) for k in keys}
    nrm = lambda X: np.linalg.norm(X, 2)  # noqa: E731

    def rel(err, ref):
        # relative error; absolute where the continuous quantity is zero (e.g. A = 0)
        return err / ref if ref > 0 else err

    fr = lambda X, R: rel(np.max(_sv(X - R)[:, 0]), np.max(_sv(R)[:, 0]))  # noqa: E731
    for i, Ts in enumerate(Ts_arr):
        Fs, Gsh = zoh(A, B, Ts)
        Fd, Gd = (Fs - np.eye(n)) / Ts, Gsh / Ts
        dsys = DiscreteStateSpace(Fd, Gd, C, Ts=Ts, form="delta")
        errs["Fdelta"][i] = rel(nrm(Fd - A), nrm(A))
        errs["Gdelta"][i] = rel(nrm(Gd - B), nrm(B))
        errs["G_gamma"][i] = fr(dsys.freqresp(w), Gs)
        errs["G_z"][i] = np.max(_sv(dsys.to_shift().evalfr(zpts))[:, 0])
        Kcd, Xd = lq_gain(Fd, Gd, C, rho, form="delta", Ts=Ts)
        errs["X_lq"][i] = rel(nrm(Xd - Xc), nrm(Xc))
        errs["Kc_lq"][i] = rel(nrm(Kcd - Kcc), nrm(Kcc))
        fg = discrete_filter_gains(Fd, C, Ts * W, V / Ts, form="delta", Ts=Ts)
        errs["P_kf"][i] = rel(nrm(cast(np.ndarray, fg.P) - Pc), nrm(Pc))  # a designed gain carries P
        errs["Kf"][i] = rel(nrm(fg.Kf - Kfcm), nrm(Kfcm))
        errs["Kp"][i] = rel(nrm(fg.Kp - Kfcm), nrm(Kfcm))
        errs["Phi"][i] = fr(DiscreteStateSpace(Fd, fg.Kp, C, Ts=Ts, form="delta").freqresp(w),
                            Phis)
        Kd = compensator(Fd, Gd, C, Kcd, fg.Kf, form="delta", Ts=Ts).freqresp(w)
        errs["K_comp"][i] = fr(Kd, Ks)
        errs["loop"][i] = fr(dsys.freqresp(w) @ Kd, Ls)
    # asymptotic rates: fit on the smaller half of the sampling periods (at least two)
    order = np.argsort(Ts_arr)[: max(2, (Ts_arr.size + 1) // 2)]
    lt = np.log(Ts_arr[order])
    rates = {k: float(np.polyfit(lt, np.log(np.maximum(v[order], 1e-300)), 1)[0])
             for k, v in errs.items()}
    return ConvergenceStudy(Ts_arr, errs, rates)
