"""The LTR recovery report of one design (:meth:`lqgltr.LQGProblem.recovery_report`): how
far the achieved loop ``G·K`` is from the Kalman filter loop ``Φ`` (14)/(19), what that
costs in stability margins, and what blocks exact recovery.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Optional

import numpy as np
from numpy.typing import ArrayLike

from ._validate import _omega
from .errors import ShapeError
from .lti import DiscreteStateSpace, StateSpace
from .margins import LoopMargins, _base_grid, _fmt, loop_margins

if TYPE_CHECKING:
    from ._ltr_recovery import RecoveryResult

__all__ = ["RecoveryReport", "recovery_report", "default_omega"]


@dataclass(frozen=True)
class RecoveryReport:
    """How well a design recovers the Kalman filter loop (returned by
    :meth:`lqgltr.LQGProblem.recovery_report`).

    The loop compared with the target is the one broken at the plant output, ``G·K``:
    loop transfer recovery makes it equal to ``Φ`` (15)/(25).

    Attributes
    ----------
    form, controller : str
    rho : float
        ``0`` for the cheap-control gain (12)/(24).
    omega : (N,) ndarray
        The grid of the error figures, rad/s.
    max_error : float
        ``max_ω σ̄(Φ − G·K)``.
    max_error_frequency : float
    max_relative_error : float
        ``max_ω σ̄(Φ − G·K)/σ̄(Φ)`` (``ratio`` of :class:`lqgltr.RecoveryResult`).
    max_relative_error_frequency : float
    target_margins : LoopMargins
        Margins of the target loop ``Φ`` (closed by ``I + Φ``).
    achieved_margins : LoopMargins
        Margins of ``G·K`` (:func:`lqgltr.loop_margins` at the plant output).
    cond_HG : float
        Condition number of ``HG`` (``H Gδ``, ``C B``): the matrix inverted by the
        cheap-control gain (12)/(24); infinite when it is singular.
    unstable_zeros : ndarray
        The zeros of the plant ``H(zI − F)⁻¹G`` (in the plant's variable) outside the
        stability region: they block exact recovery.
    closed_loop_stable : bool
        Internal stability of the plant with the compensator.
    message : str
        One sentence on whether recovery is exact, approximate or blocked.
    recovery : RecoveryResult
        The frequency responses behind the numbers (``omega``, ``sv_phi``, ``sv_loop``,
        ``sv_delta``); :func:`lqgltr.plots.plot_recovery_report` draws them with the
        margins.
    """

    form: str
    controller: str
    rho: float
    omega: np.ndarray
    max_error: float
    max_error_frequency: float
    max_relative_error: float
    max_relative_error_frequency: float
    target_margins: LoopMargins
    achieved_margins: LoopMargins
    cond_HG: float
    unstable_zeros: np.ndarray
    closed_loop_stable: bool
    message: str
    recovery: Optional[RecoveryResult] = field(default=None, repr=False, compare=False)

    @property
    def recovery_is_possible(self) -> bool:
        """No plant zero outside the stability region (and ``HG`` invertible)."""
        return self.unstable_zeros.size == 0 and bool(np.isfinite(self.cond_HG))

    def __str__(self) -> str:
        t, a = self.target_margins, self.achieved_margins
        p = t.nchannels
        rows = [("gain margin [dB]", t.gain_margin_db, a.gain_margin_db),
                ("  at [rad/s]", t.phase_crossover_frequency, a.phase_crossover_frequency),
                ("phase margin [deg]", t.phase_margin, a.phase_margin),
                ("  at [rad/s]", t.gain_crossover_frequency, a.gain_crossover_frequency),
                ("disk margin α", t.disk_margin, a.disk_margin),
                ("disk gain margin [dB]", t.disk_gain_margin_db, a.disk_gain_margin_db),
                ("disk phase margin [deg]", t.disk_phase_margin, a.disk_phase_margin)]
        if p > 1:
            rows.append(("multiloop disk margin α", np.array([t.multiloop_disk_margin]),
                         np.array([a.multiloop_disk_margin])))
        head = (f"LTR recovery report ({self.form}, controller={self.controller}, rho={self.rho:g})\n"
                f"  max σ̄(Φ − G·K)       {_fmt(self.max_error)} at {_fmt(self.max_error_frequency)} rad/s\n"
                f"  max σ̄(Φ − G·K)/σ̄(Φ)  {_fmt(self.max_relative_error)} at "
                f"{_fmt(self.max_relative_error_frequency)} rad/s\n"
                f"  cond(HG)              {_fmt(self.cond_HG)}\n"
                f"  closed loop           {'stable' if self.closed_loop_stable else 'UNSTABLE'}\n")
        width = 26
        lines = [f"  {'margins':<{width}}{'target Φ':>14}{'achieved G·K':>16}"]
        for name, x, y in rows:
            for i in range(x.size):
                label = name if x.size == 1 else f"{name} [{i + 1}]"
                lines.append(f"  {label:<{width}}{_fmt(x[i]):>14}{_fmt(y[i]):>16}")
        return head + "\n".join(lines) + "\n  " + self.message

    def _repr_pretty_(self, printer: Any, cycle: bool) -> None:  # IPython
        printer.text("RecoveryReport(...)" if cycle else str(self))


def default_omega(sys: Any) -> np.ndarray:
    """The frequency grid of a report when none is given: log-spaced over the plant's
    natural frequencies (``1e-3`` × the slowest to ``1e3`` × the fastest, up to ``π/Ts``
    for discrete plants), 400 points, with points around each lightly damped mode."""
    A = sys.A if isinstance(sys, StateSpace) else sys.F
    w, _ = _base_grid(sys.timebase, np.linalg.eigvals(A))
    w = np.unique(np.concatenate([np.geomspace(w[0], w[-1], 400), w[:: max(1, w.size // 400)]]))
    return w


def _hg(sys: Any) -> np.ndarray:
    if isinstance(sys, StateSpace):
        return sys.C @ sys.B
    return sys.H @ sys.G


def recovery_report(prob: Any, omega: Optional[ArrayLike] = None, controller: str = "filter") -> RecoveryReport:
    """The :class:`RecoveryReport` of an :class:`lqgltr.LQGProblem` (its
    :meth:`~lqgltr.LQGProblem.recovery_report`)."""
    sys = prob.plant
    w = default_omega(sys) if omega is None else _omega(omega)
    if w.size == 0:
        raise ShapeError("omega must contain at least one frequency")
    rec = prob.recovery(w, controller=controller, warn=False)
    err = rec.sv_delta[:, 0]
    k, kr = int(np.argmax(err)), int(np.argmax(rec.ratio))
    form = prob.timebase.kind
    if isinstance(sys, StateSpace):
        phi = StateSpace(sys.A, rec.Kp, sys.C)
    else:
        phi = DiscreteStateSpace(sys.F, rec.Kp, sys.H, Ts=sys.Ts, form=sys.form)
    target = loop_margins(phi)
    achieved = loop_margins(sys, rec.comp, at="output")
    HG = _hg(sys)
    cond = float(np.linalg.cond(HG)) if np.all(np.isfinite(HG)) else float("inf")
    if not np.isfinite(cond) or cond > 1e15:
        cond = float("inf")
    z = np.asarray(sys.zeros())
    bad = z[~sys.timebase.inside(z)] if z.size else z
    region = {"shift": "|z| < 1", "delta": "|1 + Ts γ| < 1", "continuous": "Re s < 0"}[form]
    if bad.size:
        message = (f"exact recovery is blocked: the plant has zero(s) {np.round(bad, 6).tolist()} outside the "
                   f"stability region ({region}); G·K cannot equal Φ without cancelling them"
                   + (", which the cheap-control gain does, leaving the closed loop unstable"
                      if prob.rho == 0.0 and not rec.closed_loop_stable else "") + ".")
    elif not np.isfinite(cond):
        message = "exact recovery is blocked: HG is singular (relative degree above one), so (12)/(24) has no gain."
    elif controller != "filter":
        message = ("the predictor-based controller (16) does not recover Φ; the filter-based one (11)/(20) "
                   "does as rho → 0.")
    elif rec.max_ratio < 1e-8:
        message = "Φ is recovered: G·K = Φ to rounding (eqs (15)/(25))."
    else:
        message = ("the plant is minimum phase: G·K → Φ as rho → 0"
                   + (" (eq. (33), Doyle–Stein)" if form == "continuous" else " (the cheap-control gain (12)/(24) "
                                                                                "recovers Φ exactly)") + ".")
    return RecoveryReport(
        form=form, controller=controller, rho=float(prob.rho), omega=w,
        max_error=float(err[k]), max_error_frequency=float(w[k]),
        max_relative_error=float(rec.ratio[kr]), max_relative_error_frequency=float(w[kr]),
        target_margins=target, achieved_margins=achieved, cond_HG=cond, unstable_zeros=np.asarray(bad),
        closed_loop_stable=bool(rec.closed_loop_stable), message=message, recovery=rec,
    )
