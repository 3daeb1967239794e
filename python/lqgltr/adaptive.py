"""The certainty-equivalence adaptive LQG/LTR loop (paper section 6; ``docs/conventions.md``).

One sample of the loop (all of it in Rust, no Python inside):

1. the plant produces ``y[t]``;
2. the estimator (RLS; RPLR/RPEM for ARMAX) updates ``θ̂`` from data before ``t``, in
   shift form or in the delta form (42);
3. ``θ̂`` is mapped to the innovation-form model (38)-(40) and the controller is
   redesigned: the cheap-control LTR gain (12) / (24) for ``rho = 0``, or a Riccati
   solve warm-started from the previous sample (DARE for shift/delta, CARE (32)-(33) and
   (35)-(36) for the continuous formulation);
4. the filter runs and ``u[t] = Kc x̂[t|t]`` (eq. (11)/(20)), or, with
   ``controller="predictor"``, ``u[t] = Kc x̂[t|t-1]`` (eq. (16)); the continuous
   compensator (31) runs at the sampling rate through its exact ZOH discretisation,
   ``x̂[t+1] = Φ x̂[t] + Γ y[t]``, ``u[t] = Kc x̂[t]``;
5. streaming statistics are accumulated.

Set points and offsets (``docs/tracking.md``): with a reference ``r`` the law acts on
the deviation from the current model's steady state for ``y = r``,
``u = u_ss + Kc (x̂ − x_ss)``; with ``offset=True`` the model carries an estimated
constant ``d̂`` (``A y = B u + d + e``), which removes the steady-state error of a
constant load or output disturbance. ``r = 0`` without the offset term is the paper's
regulator, bit for bit.

Sign convention (``docs/conventions.md``): ``u = Kc x̂`` with the minus sign inside ``Kc``.

The loop's settings are one value, :class:`lqgltr.LoopConfig` (:mod:`lqgltr.config`),
which :func:`simulate`, :func:`monte_carlo` and :class:`AdaptiveController` take as
``config`` (a setting given as a keyword as well replaces the config's), and whose
defaults are the Rust core's (``lqgltr.config.DEFAULTS``). For what the paper
leaves open they are ``theta0 = 0``, ``P0 = 100 I``, forgetting factor 1 and
``warmup = 10`` samples of a unit-variance probing input before the controller is
switched on (without it ``b̂`` cannot leave ``θ0 = 0``); the variance window is
``t = N//3 + 1 … N`` (``101 … 300`` for the paper's ``N = 300``).

Safeguards (counted in ``result.safeguards``; a refused design keeps the last good one
while it stabilises the current model, and ``u = 0`` is applied before any design
exists):

``small_hg``
    ``|b̂1|`` (shift units; ``Ts |β̂1|`` in delta form) below ``hg_min``: the
    cheap-control gain would blow up; or, towards a set point, ``|B̂(1)|`` below it:
    the steady state would (``docs/tracking.md``).
``riccati_failed``
    a Riccati solve failed.
``nonfinite_estimate``
    ``θ̂`` not finite: the estimator restarts from the last finite estimate and ``P0``.
``unstable_zero``
    an estimated zero outside the stability region. With ``rho = 0`` the cheap-control
    gain would cancel it, so that sample's design uses the LQ gain for
    ``rho = nmp_rho`` instead (default ``1e-4``; stabilising, it does not cancel the
    zero); ``nmp_rho = 0`` refuses the design and holds the last good one. With
    ``rho > 0`` it is only counted.
``ringing_zero``
    Shift and delta: an estimated zero inside the stability region but outside the disc
    with diameter ``[-ringing_limit, 1]`` of the z-plane — a poorly damped zero near
    ``z = -1``, such as the sampling zero of a fast-sampled plant of relative degree 2.
    Cancelling it makes ``u`` ring at the Nyquist frequency; it is handled as
    ``unstable_zero`` is.
``unstable_noise_model``
    ARMAX (``nc > 0``): the estimated noise polynomial ``Ĉ`` has zeros outside the unit
    circle. The filter of the innovation form would then be unstable (its poles are
    ``Ĉ``'s zeros), so the design's filter uses ``C = 1``, the ARX one, for that sample.
``saturated``
    ``|u| > u_max``: clipped; the plant and the estimator see the clipped value.
``nonfinite_control``
    ``u`` not finite: ``u = 0`` is applied and the filter state reset.
``unstable_loop``
    (continuous formulation) the compensator, as it runs at the sampling rate, does not
    stabilise the delta model it was designed from (closed-loop characteristic
    polynomial not Schur stable): the design is refused and the last good one held.
``fallback``
    the samples in which a design was refused, the held design no longer stabilised
    the current model (the held law in feedback with it, as it runs at the sampling
    rate) and a detuned design of the current model took its place (below). A run with
    ``fallback`` in most samples ran on that design, not on the LTR design.
``fragile_design``
    shift and delta: the LQ gain of ``nmp_rho`` that took cheap control's place for an
    ``unstable_zero`` or ``ringing_zero`` stabilised its model but lost that with the
    model's ``B̂`` scaled by ``1/1.02`` or ``1.02``: refused, as the fallback below is when
    it does. Such conditionally stable loops of a wrong estimate drove stable plants to
    ``10¹⁰`` times their open-loop variance (``docs/conventions.md``, "Safeguards").
``open_loop``
    the samples in which, beyond that, no fallback design stabilised the current model
    with the gain margin of ``fragile_design`` either: the design is dropped and
    ``u = 0`` applied (the filter state cleared) until a design is accepted — a stable
    plant is left to its own dynamics rather than driven by a law its current model
    says is destabilising.

The single-channel and the multivariable loop run one safeguard policy
(``docs/conventions.md``, "Safeguards"): a refused design is held only while it still
stabilises the current model. The fallback is the LQ gain of ``max(rho, nmp_rho)`` in
the held law (shift and delta forms) or, in the continuous formulation, the
discrete-time LQ compensator of the current model (the DARE of its shift-unit form, its
own predictor gain), accepted once its own loop with that model is checked stable,
with the model's ``B̂`` scaled by ``1/1.02`` and ``1.02`` as well (the margin of
``fragile_design``; in the continuous formulation without it, early fallbacks of wrong
estimates drove stable plants sampled at ``Ts ≤ 0.005`` to ``10¹⁶``–``10³¹`` times their
open-loop variance).
"""

from __future__ import annotations

import logging
from typing import Any, Callable, Iterable, Optional, Sequence, Union, cast

import numpy as np
import numpy.typing as npt

from . import _control_system, _core
from . import _run_args as _args
from ._validate import _MAX_SEEDS, _index, _real_array, _window
from .config import UNSET, UNSET_CONTROLLER_TS, LoopConfig, given, merged
from .errors import DivergenceError, InvalidParameterError, ShapeError
from .lti import DiscreteStateSpace
from .results import MonteCarloResult, SimulationResult, _set_point_at
from .schedule import _plant_theta
from .switches import SwitchMeasures
from .telemetry import MAX_EVENTS, Alarms, _alarm_args, _period, log_events
from .timebase import TimeBase

__all__ = [
    "AdaptiveController",
    "LoopConfig",
    "MonteCarloResult",
    "SimulationResult",
    "monte_carlo",
    "simulate",
]

_log = logging.getLogger("lqgltr")

MAX_ORDER = _core.LOOP_MAX_ORDER
MAX_SEEDS = _MAX_SEEDS
MAX_THREADS = _core.MAX_THREADS


def _as_model(plant: Any) -> Any:
    """A python-control or scipy.signal system as its lqgltr model (``lqgltr.interop.as_model``)."""
    from .interop import as_model

    return as_model(plant)


def simulate(
    plant: Any,
    form: Union[str, TimeBase] = UNSET.form,
    Ts: Optional[float] = UNSET.Ts,
    N: int = 300,
    order: int = UNSET.order,
    rho: Optional[float] = UNSET.rho,
    seed: int = 0,
    noise: Optional[np.ndarray] = None,
    theta0: Optional[Sequence[float]] = UNSET.theta0,
    P0: float = UNSET.P0,
    forgetting: float = UNSET.forgetting,
    *,
    config: Optional[LoopConfig] = None,
    method: str = UNSET.method,
    nc: int = UNSET.nc,
    delay: Optional[int] = UNSET.delay,
    mu: float = UNSET.mu,
    variable_forgetting: float = UNSET.variable_forgetting,
    directional_forgetting: bool = UNSET.directional_forgetting,
    covariance_reset: float = UNSET.covariance_reset,
    max_trace: Optional[float] = UNSET.max_trace,
    window: Optional[tuple[int, int]] = None,
    trajectories: bool = True,
    decimate: int = 1,
    u_max: Optional[float] = UNSET.u_max,
    hg_min: float = UNSET.hg_min,
    warmup: int = UNSET.warmup,
    excitation: float = UNSET.excitation,
    estimate: bool = UNSET.estimate,
    continuous_impl: str = UNSET.continuous_impl,
    nmp_rho: float = UNSET.nmp_rho,
    ringing_limit: float = UNSET.ringing_limit,
    sigma2: Optional[float] = None,
    substeps: int = 20,
    controller: str = UNSET.controller,
    offset: bool = UNSET.offset,
    r: Union[float, np.ndarray, Callable[[int], float], None] = 0.0,
    load: Union[float, np.ndarray, Callable[[int], float], None] = 0.0,
    max_cond: Optional[float] = None,
    telemetry: Optional[int] = None,
    alarms: Union[bool, Alarms, None] = None,
    max_events: int = MAX_EVENTS,
) -> SimulationResult:
    """Simulate the adaptive LQG/LTR loop on ``plant`` for ``t = 1 … N``.

    The loop's settings are one :class:`LoopConfig`, ``config``; each of them (``form``
    … ``offset``, the fields of :class:`LoopConfig`) given as a keyword as well replaces
    the config's, as ``dataclasses.replace`` does (so the result is checked as a new
    :class:`LoopConfig`): ``simulate(plant, config=cfg, rho=1e-3)`` runs ``cfg`` with
    ``rho = 1e-3``, bit for bit the run ``simulate(plant, **cfg.to_dict(), rho=1e-3)``.
    Without ``config`` the keywords given and the :class:`LoopConfig` defaults (shown in
    the signature) make it.

    Parameters
    ----------
    plant : lqgltr.ARMAX, lqgltr.DiscreteStateSpace, lqgltr.StateSpace or lqgltr.PlantSchedule
        The true system: an ARMAX model (37) (shift-form polynomials, its own noise
        variance); a discrete SISO state space ``x[t+1] = F x + G u + K e``,
        ``y = H x + e`` (delta form is converted; ``K = 0`` when absent); a continuous
        SISO state space, discretised by ZOH at ``Ts`` with white measurement noise ``e``;
        or an ARMAX plant whose coefficients change with time (switching, interpolated
        or drifting, :class:`~lqgltr.PlantSchedule`, ``docs/time_varying.md``; its true
        coefficients are recorded in ``plant_theta``).
        A ``p × p`` plant (an :class:`lqgltr.mimo.MimoARMAX`, or a state space with
        ``p > 1`` inputs and outputs) runs the multivariable loop,
        ``docs/mimo.md``: the :class:`SimulationResult` then has ``y``, ``u`` of shape
        ``(N, p)``, ``theta`` ``(N, d, p)`` and statistics per channel, and the arguments
        are read for ``p`` channels: ``order`` is ``n = na = nb`` of the matrix model
        (``n p`` states), ``theta0`` is ``(d, p)`` (``d = p(2 order + nc)``, one more row
        with the offset term), ``noise`` is ``(N, p)``, ``sigma2`` a scalar ``σ²``
        (``σ² I``) or a ``(p, p)`` covariance (default ``0.1 I`` for state-space plants),
        ``u_max`` clips every channel, ``r`` and ``load`` are a number (every channel),
        ``p`` values, ``(N, p)`` or a function of ``t`` returning a number or ``p``
        values, and the offset term is one constant per channel.
    form : {"shift", "delta", "continuous"} or lqgltr.TimeBase
        Formulation of estimator and design (sections 3-6 of the paper); a
        :class:`~lqgltr.TimeBase` may carry ``Ts`` as well.
    Ts : float, optional
        Sampling period; defaults to the config's, else the time base's or ``plant.Ts``,
        and must agree with both.
    N : int
        Number of samples.
    order : int
        Model order ``n`` (``na = nb = n``); the paper uses 2 for its 3rd-order plant.
    rho : float, optional
        Control weight. ``0`` (default for shift/delta) gives the cheap-control LTR gain
        (12)/(24); ``> 0`` an LQ gain from a warm-started Riccati solve. Default 0.001
        for ``"continuous"`` (which needs ``rho > 0``).
    seed : int
        Seeds the plant noise and the warm-up probing input.
    noise : (N,) array_like, optional
        The noise sequence ``e[t]`` itself (already scaled); overrides ``seed`` for the
        plant noise so runs can be compared sample for sample.
    theta0 : (2*order + nc,) array_like, optional
        Initial estimate in the estimator's parametrisation (default zeros).
    P0 : float
        Initial covariance ``P0 I``.
    forgetting : float
        Forgetting factor ``λ ∈ (0, 1]`` (with ``variable_forgetting``, its lower bound).
    config : LoopConfig, optional
        The loop's settings; the settings given as keywords replace its fields. Its
        ``Ts`` must be the plant's, if the plant has one.
    method : {"rls", "rplr", "rpem"}
        Estimator; RPLR/RPEM estimate ARMAX models with ``nc > 0``.
    nc : int
        Order of the estimated noise polynomial ``C``.
    delay : int, optional
        Known dead time ``d`` of the plant in samples beyond the one of (37): the
        estimator regresses on ``u[t-d-1] …``, the designs carry the ``d`` delay states,
        cheap control makes the ``(d+1)``-step-ahead prediction zero
        (``docs/dead_time.md``). Default: the plant's ``delay`` (an
        :class:`~lqgltr.ARMAX` or :class:`~lqgltr.mimo.MimoARMAX` built with one), else 0.
    mu : float
        Measurement-noise intensity in the continuous filter CARE (35).
    variable_forgetting : float
        ``Σ0 > 0``: variable forgetting (Fortescue, Kershenbaum and Ydstie),
        ``λ(t) = max(forgetting, 1 − ε²/(Σ0 (1 + ψᵀPψ)))`` (:class:`LoopConfig`,
        ``docs/time_varying.md``); ``0``: the constant ``forgetting``.
    directional_forgetting : bool
        Forget only along the regressor (Kulhavý; :class:`LoopConfig`). Needs
        ``forgetting < 1``.
    covariance_reset : float
        Reset ``P`` to ``P0 I`` when ``tr P`` falls below this (``0``: off;
        :class:`LoopConfig`).
    max_trace : float, optional
        The bound on ``tr P`` of every forgetting scheme (default ``1e4 tr P0``).
    window : (int, int), optional
        1-based inclusive sample range of the variance; default ``(N//3 + 1, N)``.
    trajectories : bool
        Record ``y``, ``u``, ``θ̂`` (every ``decimate``-th sample). Statistics are always
        streamed, so ``trajectories=False`` runs in constant memory.
    u_max : float, optional
        Control saturation.
    hg_min : float
        Threshold of the ``|HĜ|`` safeguard (shift units).
    nmp_rho : float
        Control weight of the fallback LQ design used (shift/delta, ``rho = 0``) when the
        estimated zeros are outside the stability region; ``0`` holds the last design.
    ringing_limit : float
        Shift and delta with ``rho = 0``: stable zeros outside the disc with diameter
        ``[-ringing_limit, 1]`` (poorly damped, near ``z = -1``) are not cancelled
        either; they take the ``nmp_rho`` design (:class:`LoopConfig`).
    sigma2 : float, optional
        Noise variance ``σe²``: overrides an ARMAX plant's own; for state-space plants
        the default is 0.1.
    substeps : int
        Runge–Kutta steps per sampling period of the hybrid simulation.
    warmup, excitation : int, float
        Number of initial samples driven by a probing input ``N(0, excitation²)``.
    estimate : bool
        ``False`` keeps ``θ̂ = theta0`` fixed: the non-adaptive LQG/LTR controller.
    continuous_impl : {"zoh-direct", "zoh", "hybrid"}
        How the continuous compensator (31) runs at the sampling rate. ``"hybrid"``
        (continuous formulation, continuous :class:`~lqgltr.StateSpace` plant only): plant
        and compensator evolve together in continuous time, integrated by Runge–Kutta
        with ``substeps`` steps per sample, the measurement noise ``e[t]`` held over each
        interval; the estimator samples ``y[t]`` and ``u[t] = u(t Ts)`` every ``Ts``. The
        other two use the compensator's
        exact ZOH discretisation ``x̂[t+1] = Φ x̂[t] + Γ y[t]`` (``y`` held over the
        sample). ``"zoh-direct"`` (default) reads the output after the update,
        ``u[t] = Kc x̂[t+1]``, so ``y[t]`` acts at once as in the filter-based discrete
        controllers (11)/(20). ``"zoh"`` is the strictly proper sampled compensator,
        ``u[t] = Kc x̂[t]``: one more sample of delay, which with ``rho = 0.001``
        destabilises the paper's loop (closed-loop spectral radius ≈ 0.97 at
        ``Ts = 0.5`` and > 1 at ``Ts = 0.2`` with a 2nd-order fit of the plant).
    controller : {"filter", "predictor"}
        Shift and delta formulations: ``u[t] = Kc x̂[t|t]``, the filter-based
        controller (11)/(20) (default), or ``u[t] = Kc x̂[t|t-1]``, the predictor-based
        controller (16) (its delta form with (22)); the same gain ``Kc``, applied to
        the one-step prediction, so ``y[t]`` acts one sample later and the target loop
        is not recovered (section 3, ``docs/ltr.md``). ``form="continuous"`` refuses
        ``"predictor"``.
    offset : bool
        Estimate a constant offset ``d`` in the model (``A y = B u + d + e``, the last
        entry of ``θ̂``) and control through the steady state of the current estimate,
        so that a constant load or output disturbance leaves no steady-state error
        (``docs/tracking.md``).
    r : float, (N,) array_like or callable, optional
        Set point ``r[t]``: a number, ``N`` samples, or a function of the 1-based
        sample index ``t`` (called for ``t = 1 … N`` before the run). The law acts on
        the deviation from the current model's steady state for ``y = r``; ``var``,
        ``mean`` and ``ms`` are then those of ``y − r``. Default 0: the regulator.
    load : float, (N,) array_like or callable, optional
        Unmeasured load disturbance ``v[t]`` at the plant input (the plant gets
        ``u[t] + v[t]``; the estimator and ``u`` are the controller's own), given like
        ``r``. Default 0.
    max_cond : float, optional
        ``p × p`` plants: the bound on ``cond(HĜ)`` of the cheap-control design and on
        ``cond(B̂(1))`` towards a set point (default ``1e4``); refused for one channel.
    telemetry : int, optional
        Record the frozen loop (the held design and its compensator) and the
        estimator's covariance every ``telemetry`` samples; ``result.telemetry`` gives
        the margins over time (``docs/robustness.md``; in the hybrid simulation those of
        the continuous plant with the continuous compensator it runs). Off by default,
        and free when off.
    alarms : bool or lqgltr.Alarms, optional
        Report bursts and covariance wind-up as events (``True``: :class:`~lqgltr.telemetry.Alarms`'
        defaults).
    max_events : int
        Events kept in ``result.events`` (the counts stay exact beyond it).

    Returns
    -------
    SimulationResult
        ``.config`` is the run's :class:`LoopConfig` (``config`` with the keywords
        given replacing its fields).

    Raises
    ------
    lqgltr.InvalidParameterError, lqgltr.ShapeError, lqgltr.NonFiniteError
        Bad arguments (unknown form, ``N <= 0``, window outside the run, wrong noise
        length, a ``config`` that is not a :class:`LoopConfig`, ...).
    KeyboardInterrupt
        Ctrl-C during the run (checked every 65 536 samples); the partial run is discarded.
    """
    plant = _as_model(plant)  # python-control / scipy.signal systems, converted once
    run = _args._run(plant, config, given(locals()), sigma2, max_cond, hybrid=True)
    cfg, multi = run.config, run.multi
    N = _index("N", N)
    ref, ld = _args._signal("r", r, N, run), _args._signal("load", load, N, run)
    win = _window(window, N)
    decimate = _index("decimate", decimate)
    seed = _index("seed", seed)
    e = _args._noise(noise, N, run)
    every, cap = _period("telemetry", telemetry), _period("max_events", max_events, allow_none=False)
    burst, windup = _alarm_args(alarms)
    if cfg.continuous_impl == "hybrid":
        out = _core.simulate(_args._hybrid_arg(plant, run, ref, ld), cfg, N, run.sigma, seed, e, win,
                             bool(trajectories), decimate, theta0=run.theta0, max_cond=run.max_cond,
                             substeps=_index("substeps", substeps), events=cap, telemetry=every, burst=burst,
                             windup=windup)
    else:
        out = _core.simulate(cast(dict, run.plant), cfg, N, run.sigma, seed, e, win, bool(trajectories), decimate,
                             ref, ld, run.theta0, run.max_cond, events=cap, telemetry=every, burst=burst, windup=windup)
    # statistics: numbers for one channel, one per channel for p × p
    stat: Callable[[Any], Any] = (lambda v: np.asarray(v, dtype=float)) if multi else float
    t = np.asarray(out["t"], dtype=np.int64)
    result = SimulationResult(
        t=t,
        y=out["y"],
        u=out["u"],
        theta=out["theta"],
        var=stat(out["var"]),
        ms=stat(out["ms"]),
        ms_u=stat(out["ms_u"]),
        safeguards=dict(out["safeguards"]),
        theta_final=out["final_theta"],
        control_gain=out["control_gain"],
        filter_gain=out["filter_gain"],
        window=win,
        N=N,
        p=run.p,
        max_cond=run.max_cond,
        config=cfg,
        mean=stat(out["window_mean"]),
        r=_set_point_at(ref, t, constant_ndim=int(multi)),
        plant_theta=_plant_theta(plant, t),
        events_dropped=int(out["events_dropped"]),
        _events=out["events"],
        _telemetry=out.get("telemetry"),
        _plant=plant,
    )
    if _log.isEnabledFor(logging.WARNING):
        log_events(result.events, result.events_dropped)
    if out["diverged_at"] is not None:
        raise DivergenceError.of_run(int(out["diverged_at"]), N, result)
    return result


def monte_carlo(
    plant: Any,
    seeds: Iterable[int] = range(200),
    window: Optional[tuple[int, int]] = None,
    *,
    N: int = 300,
    threads: Optional[int] = None,
    config: Optional[LoopConfig] = None,
    telemetry: Optional[int] = None,
    margin_threshold: Optional[float] = None,
    progress: Optional[bool] = None,
    switch_measures: Union[bool, SwitchMeasures, None] = None,
    **kwargs: Any,
) -> MonteCarloResult:
    """Run :func:`simulate` for every seed, in parallel over all cores.

    Each seed's run depends on the seed alone, so the result is identical for any
    ``threads``. Keyword arguments are those of :func:`simulate`: ``config`` and the
    fields of :class:`LoopConfig` (``form``, ``Ts``, ``order``, ``rho``, ``theta0``,
    ``P0``, ``forgetting``, ``controller``, ``offset``, ...), which replace the config's
    as in :func:`simulate`, ``sigma2``, and the set point ``r`` and load disturbance
    ``load`` (the same in every run; not ``noise``). Every argument is checked before
    any thread starts.

    Parameters
    ----------
    plant : lqgltr.ARMAX, lqgltr.DiscreteStateSpace, lqgltr.StateSpace or lqgltr.PlantSchedule
        As in :func:`simulate`; a ``p × p`` plant runs the multivariable loop (the
        :class:`MonteCarloResult` has ``var`` of shape ``(S, p)``; ``max_cond`` as in
        :func:`simulate`).
    seeds : int or iterable of int
        Non-negative seeds (an ``int`` ``n`` means ``range(n)``, as in
        :func:`lqgltr.sweep`), at most ``lqgltr.adaptive.MAX_SEEDS`` (``2**24``) of them; a range or a
        sized collection is counted before anything is built (:func:`lqgltr.sweep` runs
        larger studies in chunks).
    window : (int, int), optional
        1-based inclusive sample range of the variance; default ``(N//3 + 1, N)``.
    N : int
        Samples per run.
    threads : int, optional
        Worker threads (default: all cores).
    config : LoopConfig, optional
        The loop's settings, as in :func:`simulate`.
    telemetry : int, optional
        Record the frozen loop every ``telemetry`` samples of every run, as
        :func:`simulate` does, and summarise each run's robustness: the result's
        ``min_disk_margin`` is the smallest disk margin ``α`` of the true plant with the
        controller's compensator over the rows after the warm-up
        (:func:`lqgltr.disk_margin`; the multiloop ``α`` for ``p > 1``; 0 for a row
        whose closed loop is unstable) and ``share_below_margin`` the share of those
        rows with ``α < margin_threshold`` (``docs/robustness.md``). The runs then take
        the scalar engine, and the margins cost a few milliseconds of Python per row
        (``BENCHMARKS.md``, "Telemetry and events"), with a progress bar on a terminal.
    margin_threshold : float, optional
        The disk margin of ``share_below_margin`` (default
        :data:`lqgltr.telemetry.MARGIN_THRESHOLD`, 0.5: ± 4.4 dB, ± 28°); only with
        ``telemetry``.
    progress : bool, optional
        Show the progress bar of the margins (default: on a terminal).
    switch_measures : bool or lqgltr.SwitchMeasures, optional
        For a :class:`~lqgltr.PlantSchedule` that switches (``interpolation="step"``, no
        drift): ``True`` (the default settings) or the settings of the measures of how
        each run comes back after each switch, computed in the core per seed
        (:mod:`lqgltr.switches`): the result's ``peak_after_switch``,
        ``recovery_time`` and ``b1_error``, ``(S, K)`` for ``K`` switches. The runs
        then take the scalar engine and record their trajectories while they run.
    **kwargs
        The other keywords of :func:`simulate`, above.

    Returns
    -------
    MonteCarloResult
        ``.config`` is the runs' :class:`LoopConfig`.

    Raises
    ------
    KeyboardInterrupt
        Ctrl-C; every worker stops within 65 536 samples and nothing is returned.

    Notes
    -----
    The shift and delta formulations with cheap control (``rho=0``) and RLS on an ARX
    model of order up to 4, on a single-channel plant (a :class:`~lqgltr.PlantSchedule`
    of one included) without a dead time (``delay=0``), run several seeds per thread in SIMD lanes (8 with AVX-512,
    4 with AVX2, chosen at run time); the results are bit for bit those of one seed at
    a time. For testing and benchmarking, the environment variable ``LQGLTR_LANES``
    (``auto``, ``1`` for the scalar engine, ``4``, ``8``) overrides the choice
    (``BENCHMARKS.md``, "Monte Carlo in SIMD lanes").
    """
    plant = _as_model(plant)  # python-control / scipy.signal systems, converted once
    args = _args._monte_carlo_args(plant, seeds, window, N, threads,
                                   dict(kwargs, telemetry=telemetry, margin_threshold=margin_threshold,
                                        switch_measures=switch_measures), config)
    r = _core.monte_carlo(args.runs, args.seeds, args.threads)
    da = np.asarray(r["diverged_at"], dtype=np.int64)
    margins: dict[str, Any] = {}
    if args.telemetry:
        from .telemetry import margin_summaries

        cfg = args.run.config
        lo, share = margin_summaries(r["telemetry"], plant, float(cast(float, cfg.Ts)), int(cfg.warmup),
                                     args.margin_threshold, progress)
        margins = {"min_disk_margin": lo, "share_below_margin": share, "margin_threshold": args.margin_threshold}
    if args.switches is not None:
        sw = r["switches"]
        margins.update(peak_after_switch=np.asarray(sw["peak"]), recovery_time=np.asarray(sw["recovery"]),
                       b1_error=np.asarray(sw["b1_error"]), switch_measures=args.switches)
    return MonteCarloResult(
        # int64, or uint64 when a seed is 2**63 or above (the core's seeds are u64)
        seeds=np.asarray(args.seeds, dtype=np.int64 if max(args.seeds, default=0) < 2**63 else np.uint64),
        var=r["var"],
        ms=r["ms"],
        ms_u=r["ms_u"],
        safeguards=dict(r["safeguards"]),
        diverged=da > 0,
        diverged_at=da,
        window=args.runs["window"],
        N=args.runs["n"],
        p=args.run.p,
        seed_safeguards={k: np.asarray(v, dtype=np.uint64) for k, v in r["seed_safeguards"].items()},
        config=args.run.config,
        **margins,
    )


class AdaptiveController(_core._AdaptiveController):
    """The adaptive LQG/LTR controller for a plant of your own, one channel or ``p``:
    ``u = ctl.step(y)``.

    ``Ts``, the plant's sampling period in seconds, has no default: pass ``Ts``, a time
    base that carries it (``form=lqgltr.TimeBase.delta(0.5)``) or a ``config``. The first
    ``warmup`` outputs (default 10) are not control but a probing input, white noise
    ``N(0, excitation²)`` with ``excitation = 1`` by default, in the units of ``u``: scale
    ``excitation`` to what the plant tolerates (``warmup=0`` with a ``theta0`` starts with
    the controller), and for a real plant set ``u_max``, the actuator's limit (default:
    unbounded). ``repr(ctl)`` states all three.

    Each call performs one full sample (estimator update, redesign, filter, control
    law) in Rust. Call ``step(y, r=0.0)`` with ``y[t]`` and the set point ``r[t]``; the
    value it returns is taken as the ``u[t]`` applied to the plant (the next call's
    regressor uses it). A nonzero ``r`` (or ``offset=True``) switches the controller
    to set-point mode for good (``docs/tracking.md``); ``step(y)`` alone is the paper's
    regulator.

    The complete state (estimate, U-D factors, filter, design, Riccati warm starts,
    probing generator, counters) is one float vector, of a length fixed by the
    configuration for the whole run: :meth:`get_state` and :meth:`set_state`;
    :meth:`to_control` wraps the controller as a python-control system whose state is
    that vector. Pickling stores the same fields as a versioned blob.

    A safeguard that fires after the warm-up is a warning on the ``lqgltr`` logger:
    at its first firing, then at most once per kind every 1 000 samples, with the
    number of firings in between (:attr:`~lqgltr.AdaptiveController.events` has the last 64; nothing is printed
    unless the application configures logging, ``docs/robustness.md``).

    The settings are one :class:`LoopConfig`, ``config``; each of them given as a
    keyword as well replaces the config's, as in :func:`simulate`
    (``AdaptiveController(config=cfg)`` is ``AdaptiveController.from_config(cfg)``).

    Parameters
    ----------
    form : {"shift", "delta", "continuous"} or lqgltr.TimeBase
    Ts : float
        Sampling period in seconds; required unless the time base ``form`` or ``config``
        carries it (:class:`~lqgltr.InvalidParameterError` otherwise).
    order, nc, method, rho, mu, forgetting, variable_forgetting, P0, theta0, estimate
        As in :func:`simulate` and :class:`LoopConfig`.
    directional_forgetting, covariance_reset, max_trace
        The estimator's forgetting schemes, as in :func:`simulate` and
        :class:`LoopConfig`.
    delay : int, optional
        Known dead time of the plant in samples beyond the one of (37) (default 0;
        ``docs/dead_time.md``): ``order`` is the delay-free model's, and the design has
        ``order + delay`` states per channel.
    u_max : float, optional
        Control saturation, recommended for a real plant (the probing input is clipped
        by it as well).
    warmup, excitation : int, float
        Samples of probing input ``N(0, excitation²)`` before the controller acts.
    hg_min, continuous_impl, nmp_rho, ringing_limit, controller, offset
        As in :func:`simulate` and :class:`LoopConfig`.
    config : LoopConfig, optional
        The settings; those given as keywords replace its fields.
    seed : int
        Seeds the warm-up probing input.
    p : int
        Number of channels: ``p > 1`` is the controller of a ``p × p`` plant
        (``docs/mimo.md``; ``order`` per channel, ``n p`` states): ``step`` takes
        length-``p`` ``y`` (and ``r``, or a number for every channel) and returns
        ``u`` of length ``p``, ``theta0`` and ``theta`` are ``(d, p)`` (``d = p(2 order
        + nc)``, one more row with the offset term), the gains ``(p, n p)`` and
        ``(n p, p)``.
    max_cond : float, optional
        ``p > 1``: the bound on ``cond(HĜ)`` of the cheap-control design and on
        ``cond(B̂(1))`` towards a set point (default ``1e4``).

    Attributes
    ----------
    config : LoopConfig
    p : int
        The number of channels.
    theta : ndarray
        Current estimate.
    control_gain, filter_gain : ndarray
        Gains of the current design.
    has_design : bool
    safeguards : dict
    tracking : bool
        In set-point mode.
    state_size : int
        Length of :meth:`get_state`.

    Examples
    --------
    >>> import lqgltr
    >>> ctl = lqgltr.AdaptiveController(form="shift", Ts=0.5, order=2)
    >>> u = ctl.step(0.1)
    """

    _config: LoopConfig
    _seed: int
    _theta0: Optional[np.ndarray]  # the (d, p) initial estimate of p > 1 channels
    _max_cond: Optional[float]

    def __new__(
        cls,
        form: Union[str, TimeBase] = UNSET.form,
        Ts: Optional[float] = UNSET_CONTROLLER_TS,
        order: int = UNSET.order,
        *,
        config: Optional[LoopConfig] = None,
        nc: int = UNSET.nc,
        delay: Optional[int] = UNSET.delay,
        method: str = UNSET.method,
        rho: Optional[float] = UNSET.rho,
        mu: float = UNSET.mu,
        forgetting: float = UNSET.forgetting,
        variable_forgetting: float = UNSET.variable_forgetting,
        directional_forgetting: bool = UNSET.directional_forgetting,
        covariance_reset: float = UNSET.covariance_reset,
        max_trace: Optional[float] = UNSET.max_trace,
        P0: float = UNSET.P0,
        theta0: Optional[Sequence[float]] = UNSET.theta0,
        estimate: bool = UNSET.estimate,
        hg_min: float = UNSET.hg_min,
        u_max: Optional[float] = UNSET.u_max,
        warmup: int = UNSET.warmup,
        excitation: float = UNSET.excitation,
        continuous_impl: str = UNSET.continuous_impl,
        nmp_rho: float = UNSET.nmp_rho,
        ringing_limit: float = UNSET.ringing_limit,
        controller: str = UNSET.controller,
        offset: bool = UNSET.offset,
        seed: int = 0,
        p: int = 1,
        max_cond: Optional[float] = None,
    ) -> AdaptiveController:
        settings = given(locals())
        multi = _index("p", p) != 1  # p channels (docs/mimo.md): theta0 is the (d, p) argument
        mc = _args._max_cond(max_cond, multi)
        cfg = _args._config(config, settings, multi=multi)
        if not multi:
            return cls.from_config(cfg, seed=seed)
        return cls.from_config(cfg, seed=seed, p=p, theta0=_args._theta0(settings.get("theta0"), p, cfg), max_cond=mc)

    @classmethod
    def from_config(cls, config: LoopConfig, seed: int = 0, *, p: int = 1, theta0: Optional[npt.ArrayLike] = None,
                    max_cond: Optional[float] = None) -> AdaptiveController:
        """The controller for a :class:`LoopConfig` (``seed`` seeds the probing input);
        for ``p > 1`` channels with the ``(d, p)`` initial estimate ``theta0`` and the
        bound ``max_cond``."""
        config = merged(config, {})  # a LoopConfig, or the typed error
        seed, p = _index("seed", seed), _index("p", p)
        th = None
        if p == 1:
            if theta0 is not None or max_cond is not None:
                raise InvalidParameterError("one channel takes theta0 in its LoopConfig and has no max_cond")
            self = super().__new__(cls, config, seed)
        else:
            config = _args._config(config, {}, multi=True)  # refuses config.theta0: p channels take (d, p)
            th = _args._theta0(theta0, p, config)
            mc = cast(float, _args._max_cond(max_cond, True))
            flat = None if th is None else np.ascontiguousarray(th.T).ravel().tolist()  # column after column
            self = super().__new__(cls, config, seed, p, flat, mc)
            max_cond = mc
        self._config, self._seed, self._theta0, self._max_cond = config, seed, th, max_cond
        return self

    @property
    def config(self) -> LoopConfig:
        """The controller's :class:`LoopConfig`."""
        return self._config

    def __repr__(self) -> str:
        c = self._config
        probe = (f"probing: the first {c.warmup} outputs are N(0, {c.excitation:g}²) noise "
                 f"(warmup={c.warmup}, excitation={c.excitation:g})" if c.warmup else "no probing (warmup=0)")
        limit = (f"u_max={c.u_max:g}" if c.u_max is not None
                 else "u_max=None (unbounded; set u_max for a real plant)")
        chans = "" if self.p == 1 else f"p={self.p}, "
        return (f"AdaptiveController({chans}form={c.form!r}, Ts={c.Ts!r}, order={c.order}, rho={c.rho!r}, "
                f"method={c.method!r}; {probe}; {limit}; {'designed' if self.has_design else 'no design yet'})")

    def _layout(self) -> dict:
        """What rebuilds a controller of this configuration besides the config and seed."""
        return {} if self.p == 1 else {"p": self.p, "theta0": self._theta0, "max_cond": self._max_cond}

    def __reduce__(self) -> tuple:
        # pickling: the configuration and a versioned blob of the complete Rust state
        # (rust/src/state.rs); a restored controller continues bit for bit
        return (_restore_controller, (type(self), self._config, self._getstate(), self._seed, self._layout()))

    def _theta_arg(self, name: str, theta: Any) -> list:
        """``theta`` for the core: ``(d,)``, or ``(d, p)`` column after column."""
        if self.p == 1:
            return _real_array(name, theta, ndim=1).tolist()
        return np.ascontiguousarray(_real_array(name, theta, ndim=2).T).ravel().tolist()

    def set_theta(self, theta: npt.ArrayLike) -> None:
        """Replace the current estimate (``(2*order + nc,)``, or ``(d, p)`` for ``p``
        channels; finite; the estimator's parametrisation)."""
        th = _real_array("theta", theta)
        if self.p > 1 and th.shape != self.theta.shape:
            raise ShapeError(f"theta must have shape {self.theta.shape}, got {th.shape}")
        super().set_theta(self._theta_arg("theta", th))

    def _inject_theta(self, theta: npt.ArrayLike) -> None:
        """Fault injection for tests: the next redesign sees ``theta`` (NaN allowed)."""
        super()._inject_theta(self._theta_arg("theta", theta))

    def set_state(self, state: npt.ArrayLike) -> None:
        """Continue from ``state``, a :meth:`get_state` of a controller with the same
        :class:`LoopConfig`; the controller then runs on bit for bit as the one the
        state came from.

        Raises
        ------
        lqgltr.ShapeError
            Wrong length.
        lqgltr.InvalidParameterError
            The state of another configuration, or an entry no state can hold.
        lqgltr.NonFiniteError
            NaN or infinity where a count or flag belongs, or in a value the next
            samples read (the filter state, the design, the estimate, …).
        """
        super().set_state(np.ascontiguousarray(_real_array("state", state, ndim=1)))

    def copy(self) -> AdaptiveController:
        """An independent controller in the same state (same configuration and seed)."""
        c = type(self).from_config(self._config, seed=self._seed, **self._layout())
        c.set_state(self.get_state())
        return c

    @property
    def events(self) -> Any:
        """The last 64 safeguard events (``t``, ``time``, ``kind``, ``value``,
        ``warmup`` columns, as ``SimulationResult.events``); a pandas DataFrame."""
        from .telemetry import events_frame

        return events_frame(self._recent_events, float(cast(float, self._config.Ts)), self._config.warmup)

    def frozen_loop(self) -> Optional[tuple[DiscreteStateSpace, DiscreteStateSpace]]:
        """The current design, frozen: ``(model, compensator)`` in shift form, the model
        ``(F, G, H)`` it was designed from and the linear compensator ``u = -K y`` it
        applies while neither changes (the set point's and offset's constants aside);
        ``None`` before the first design or with the loop open.

        ``lqgltr.loop_margins(plant, K)`` then gives the margins of the loop with a
        plant, ``lqgltr.loop_margins(model, K)`` those the controller believes in
        (``docs/robustness.md``).

        Examples
        --------
        >>> import lqgltr
        >>> ctl = lqgltr.AdaptiveController(form="shift", Ts=0.5, order=2, estimate=False,
        ...                                 theta0=[-1.2, 0.4, 0.1, 0.07], warmup=0)
        >>> _ = ctl.step(0.0)
        >>> model, K = ctl.frozen_loop()
        >>> round(float(lqgltr.loop_margins(model, K).disk_margin[0]), 4)
        0.4762
        """
        from .telemetry import frozen_systems

        fl = self._frozen_loop()
        return None if fl is None else frozen_systems(fl, float(cast(float, self._config.Ts)))

    def to_control(self, name: Optional[str] = None) -> Any:
        """This controller as a python-control discrete-time system (``dt = Ts``).

        See :func:`lqgltr.interop.adaptive_controller_to_control`.
        """
        return _control_system.controller_system(self, name)


def _restore_controller(cls: type[AdaptiveController], config: LoopConfig, blob: bytes,
                        seed: int = 0, layout: Optional[dict] = None) -> AdaptiveController:
    """Unpickle an :class:`AdaptiveController`: one of the same configuration, then its state."""
    obj = cls.from_config(config, seed=seed, **(layout or {}))
    obj._setstate(bytes(blob))
    return obj
