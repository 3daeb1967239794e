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

Where each part lives
---------------------
This module is the public home of the names below; each concept has its own module:
the gains (:func:`ltr_gain`, :func:`lq_gain`, the filter gains) in
``lqgltr._ltr_gains``; the compensator and the feedback loop in
``lqgltr._ltr_loop``; the recovery analysis (:class:`RecoveryResult`,
:func:`recovery`, :func:`recovery_for`) in ``lqgltr._ltr_recovery``;
:class:`LQGProblem` in ``lqgltr._ltr_problem``; its recovery report
(:class:`RecoveryReport`) in ``lqgltr._ltr_report`` and the sweep over ``ρ``
(:func:`ltr_sweep`, :class:`LTRSweep`) in ``lqgltr._ltr_sweep``; the delta-convergence study in
``lqgltr._ltr_convergence``; and what they share (the Riccati back-ends, the
validation of the two spellings ``f(sys, ...)`` / ``f(F, G, H, ..., form=, Ts=)``) in
``lqgltr._ltr_common``.
"""

from __future__ import annotations

from ._ltr_convergence import ConvergenceStudy, delta_convergence
from ._ltr_gains import LQGain, continuous_filter_gain, discrete_filter_gains, lq_gain, ltr_gain
from ._ltr_loop import compensator, feedback_loop
from ._ltr_problem import LQGProblem
from ._ltr_recovery import RecoveryResult, recovery, recovery_for
from ._ltr_report import RecoveryReport
from ._ltr_sweep import LTRSweep, ltr_sweep

__all__ = [
    "LQGProblem",
    "LQGain",
    "RecoveryResult",
    "RecoveryReport",
    "LTRSweep",
    "ConvergenceStudy",
    "ltr_gain",
    "lq_gain",
    "discrete_filter_gains",
    "continuous_filter_gain",
    "compensator",
    "feedback_loop",
    "recovery",
    "recovery_for",
    "ltr_sweep",
    "delta_convergence",
]
