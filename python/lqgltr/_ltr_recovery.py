"""Frequency-domain recovery analysis (:mod:`lqgltr.ltr`): the target loop ``Φ`` (14)/(19),
the loop ``G·K`` and the recovery error ``Δ = G·K − Φ`` (15)/(25) on a frequency grid.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Optional, Union

import numpy as np
from numpy.typing import ArrayLike

from ._ltr_common import _MODELS, _control_gain_matrix, _controller, _filter_gain_matrix, _parse, _plant, _rest, _system
from ._ltr_gains import _check_minimum_phase, lq_gain, ltr_gain
from ._ltr_loop import compensator, feedback_loop
from ._validate import _nonneg_scalar, _omega
from .errors import InvalidParameterError, ShapeError
from .lti import DiscreteStateSpace, StateSpace
from .timebase import TimeBase

__all__ = ["RecoveryResult", "recovery", "recovery_for"]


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
        (38)-(39) (shift).  A python-control or scipy.signal system is converted by
        :func:`lqgltr.interop.as_model` (continuous, or shift form with ``Ts = dt``).
    Kf : (n, p) array_like
        Filter gain in the plant's form.
    omega, controller, rho, Kc, warn
        As in :func:`recovery`.
    """
    from .interop import as_model

    sys = as_model(sys)  # a python-control or scipy.signal system, converted once
    if not isinstance(sys, _MODELS):
        raise InvalidParameterError(
            "sys must be an lqgltr StateSpace, DiscreteStateSpace or ARMAX, or a python-control / "
            f"scipy.signal system, got {type(sys).__module__}.{type(sys).__name__}"
        )
    return recovery(sys, Kf, omega, controller=controller, rho=rho, Kc=Kc, warn=warn)
