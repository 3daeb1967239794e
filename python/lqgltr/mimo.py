"""Square multivariable (MIMO) adaptive LQG/LTR — beyond the paper, within its theory.

The cheap-control gain (12) ``Kc = -(HG)⁻¹HF`` needs only a square, invertible ``HG``
and loop transfer recovery is a statement about loop singular values, so the whole
certainty-equivalence loop of :mod:`lqgltr.adaptive` carries over to ``p × p`` plants
(``docs/mimo.md`` is the full description):

* :class:`MimoARMAX` — ``A(q⁻¹) y = B(q⁻¹) u + C(q⁻¹) e`` with ``p × p`` coefficients
  (``A0 = I``), noise covariance ``Σe``; from coefficient matrices, from a discrete or
  continuous state space (ZOH), its innovation form (38)-(39) in block
  observer-canonical form and the shift ↔ delta map (42) for matrix polynomials;
* the estimator is :class:`lqgltr.Estimator` with ``p=`` — RLS / RPLR / RPEM with a
  common regressor: one covariance of size ``d = p(na + nb + nc)`` for all outputs and a
  ``d × p`` parameter matrix (U-D factors, forgetting, trace bound), shift and delta form;
* the adaptive loop in the shift, delta and continuous formulations is that of every
  plant size: :func:`lqgltr.simulate` and :func:`lqgltr.monte_carlo` read their
  arguments for ``p`` channels when :func:`is_mimo` says the plant is multivariable, and
  :class:`lqgltr.AdaptiveController` with ``p=`` is the controller of ``p`` channels;
* :func:`recovery_of_model` — the LTR analysis (σ of ``Φ`` and ``G·K``) of a model, e.g.
  the estimate at the end of a run.

Parameter layout: the regression is ``y[t] = Θᵀ φ[t] + ε[t]`` with the lag-major regressor
``φ = [-y[t-1]; …; -y[t-na]; u[t-1]; …; u[t-nb]; ε̄[t-1]; …]`` and
``Θᵀ = [A1 … A_na | B1 … B_nb | C1 … C_nc]`` (``p × d``); arrays ``theta`` are ``Θ``,
shape ``(d, p)`` (column ``i``: the parameters of output ``i``).  In delta form the
blocks are ``α_k``, ``β_k``, ``γ_k`` (the estimator's parametrisation of (42), entry by
entry).

Safeguards are those of :mod:`lqgltr.adaptive` with one change: ``small_hg`` counts a
design refused because ``σ_min(HĜ) < hg_min`` *or* ``cond(HĜ) > max_cond`` (default
``1e4``), ``HĜ = B̂1`` (``Ts β̂1`` in delta form) — for ``p = 1`` exactly the SISO rule
``|b̂1| < hg_min``.  ``unstable_zero`` tests the transmission zeros, the roots of
``det B̂(z)``; ``saturated`` clips every channel to ``|u_i| ≤ u_max`` (one count per
sample).
"""

from __future__ import annotations

from typing import Any, Optional

import numpy as np
import numpy.typing as npt

from . import _core
from ._mimo_model import (
    MAX_CHANNELS,
    MimoARMAX,
    mimo_delta_to_shift,
    mimo_shift_to_delta,
)
from .config import DEFAULTS
from .errors import InvalidParameterError
from .lti import DiscreteStateSpace, StateSpace
from .ltr import RecoveryResult, continuous_filter_gain, recovery
from .noise import NoisyPlant

__all__ = [
    "MAX_CHANNELS",
    "MimoARMAX",
    "is_mimo",
    "mimo_delta_to_shift",
    "mimo_shift_to_delta",
    "recovery_of_model",
]


def is_mimo(plant: Any) -> bool:
    """Does ``plant`` run the multivariable loop (the arguments of :func:`lqgltr.simulate`
    read for ``p`` channels, results of shape ``(N, p)``)?  A :class:`MimoARMAX`, of any
    ``p``, a :class:`~lqgltr.PlantSchedule` of them, or a state space that is not
    ``1 × 1`` (a non-square one is refused there with a ShapeError)."""
    from .schedule import PlantSchedule

    if isinstance(plant, MimoARMAX):
        return True
    if isinstance(plant, PlantSchedule):
        return plant._is_mimo_schedule()
    if isinstance(plant, (StateSpace, DiscreteStateSpace, NoisyPlant)):
        return plant.shape != (1, 1)
    return False


def recovery_of_model(model: MimoARMAX, omega: npt.ArrayLike, form: str = "shift", *, rho: Optional[float] = None,
                      mu: float = 1.0, warn: bool = True) -> RecoveryResult:
    """The LTR analysis of a multivariable model in the loop's target: σ of ``Φ`` and ``G·K``.

    The loop's design for ``model`` (e.g. ``result.model()`` at the end of a run) as
    :func:`lqgltr.recovery` analyses it: the target filter loop is the model's own
    predictor, ``Φ(z) = H(zI - F)⁻¹Kp`` with the innovation form (38)-(39).

    * ``form="shift"``: ``recovery(innovation_form, Kf)`` with ``F Kf = Kp``
      (``Kf = [I; 0; …]`` for an ARX model; ``F⁻¹Kp`` otherwise), cheap control (12) for
      ``rho = 0``;
    * ``form="delta"``: the same realisation in delta form (``Fδ = (F - I)/Ts``,
      ``Kfδ = Kf/Ts``), (24) — the transfer functions do not depend on the coordinates;
    * ``form="continuous"``: the continuous model (``A, B, C`` of the delta form) with
      ``Kf`` of (35)-(36) for ``LᵀL = k kᵀ`` and ``μ``, LQ (32)-(33) with ``rho > 0``.

    ``rho=None`` chooses as the loop does: ``0`` (cheap control) for a minimum-phase
    model and the LQ fallback ``nmp_rho`` (``1e-4``) otherwise in the discrete forms,
    ``1e-3`` in continuous time.

    Returns
    -------
    lqgltr.RecoveryResult
        ``.sv_phi``, ``.sv_loop`` (``(N, p)``), ``.ratio``, ``.closed_loop_stable``.
    """
    if not isinstance(model, MimoARMAX):
        raise InvalidParameterError(f"model must be an lqgltr.mimo.MimoARMAX, got {type(model).__name__} (a state "
                                    "space or a python-control system: MimoARMAX.from_state_space(sys, Ts=...))")
    if form not in ("shift", "delta", "continuous"):
        raise InvalidParameterError(f"form must be 'shift', 'delta' or 'continuous', got {form!r}")
    if rho is None:
        if form == "continuous":
            rho = _core.loop_defaults("continuous")["rho"]
        else:
            rho = 0.0 if model.is_minimum_phase() else DEFAULTS.nmp_rho
    sysd = model.innovation_form()
    F, Kp = sysd.F, sysd.K
    p, nx = model.p, F.shape[0]
    if model.nc == 0:
        Kf = np.eye(nx, p)  # F [I; 0] = [-A1; …] = Kp for C = I
    else:
        Kf, *_ = np.linalg.lstsq(F, Kp, rcond=None)
        if not np.allclose(F @ Kf, Kp, rtol=1e-9, atol=1e-12 * max(1.0, np.abs(Kp).max())):
            raise InvalidParameterError(
                "F is singular and F Kf = Kp has no solution: give an ARX model or C with F invertible"
            )
    if form == "shift":
        return recovery(sysd, Kf, omega, rho=rho, warn=warn)
    if form == "delta":  # the same realisation in delta form: Fδ = (F - I)/Ts, Kfδ = Kf/Ts
        return recovery(sysd.to_delta(), Kf / model.Ts, omega, rho=rho, warn=warn)
    sysc = model.continuous_model()
    k = sysc.K
    kf = continuous_filter_gain(sysc.A, sysc.C, k @ k.T, mu=mu).Kf
    return recovery(sysc, kf, omega, rho=rho, warn=warn)
