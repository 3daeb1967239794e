"""The certainty-equivalence adaptive LQG/LTR loop (paper section 6; ``docs/conventions.md``).

One sample of the loop (all of it in Rust, no Python inside):

1. the plant produces ``y[t]``;
2. the estimator (RLS; RPLR/RPEM for ARMAX) updates ``θ̂`` from data before ``t``, in
   shift form or in the delta form (42);
3. ``θ̂`` is mapped to the innovation-form model (38)-(40) and the controller is
   redesigned: the cheap-control LTR gain (12) / (24) for ``rho = 0``, or a Riccati
   solve warm-started from the previous sample (DARE for shift/delta, CARE (32)-(33) and
   (35)-(36) for the continuous formulation);
4. the filter runs and ``u[t] = Kc x̂[t|t]`` (eq. (11)/(20)); the continuous compensator
   (31) runs at the sampling rate through its exact ZOH discretisation,
   ``x̂[t+1] = Φ x̂[t] + Γ y[t]``, ``u[t] = Kc x̂[t]``;
5. streaming statistics are accumulated.

Sign convention (``docs/conventions.md``): ``u = Kc x̂`` with the minus sign inside ``Kc``.

The loop's settings are one value, :class:`lqgltr.LoopConfig` (:mod:`lqgltr.config`),
whose defaults are the Rust core's (``lqgltr.config.DEFAULTS``). For what the paper
leaves open they are ``theta0 = 0``, ``P0 = 100 I``, forgetting factor 1 and
``warmup = 10`` samples of a unit-variance probing input before the controller is
switched on (without it ``b̂`` cannot leave ``θ0 = 0``); the variance window is
``t = N//3 + 1 … N`` (``101 … 300`` for the paper's ``N = 300``).

Safeguards (counted in ``result.safeguards``; a refused design keeps the last good one,
and ``u = 0`` is applied before any design exists):

``small_hg``
    ``|b̂1|`` (shift units; ``Ts |β̂1|`` in delta form) below ``hg_min``: the
    cheap-control gain would blow up.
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
``saturated``
    ``|u| > u_max``: clipped; the plant and the estimator see the clipped value.
``nonfinite_control``
    ``u`` not finite: ``u = 0`` is applied and the filter state reset.
``unstable_loop``
    (continuous formulation) the compensator, as it runs at the sampling rate, does not
    stabilise the delta model it was designed from (closed-loop characteristic
    polynomial not Schur stable): the design is refused and the last good one held.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Iterable, Optional, Sequence, Union

import numpy as np

from . import _core
from .config import DEFAULTS, LoopConfig
from .errors import DivergenceError, InvalidParameterError, ShapeError
from ._validate import _index, _real, _real_array
from ._validate import _nonneg_scalar as _nonneg
from .lti import DiscreteStateSpace, StateSpace
from .timebase import TimeBase

__all__ = [
    "AdaptiveController",
    "LoopConfig",
    "MonteCarloResult",
    "SimulationResult",
    "monte_carlo",
    "simulate",
]

MAX_ORDER = _core.LOOP_MAX_ORDER
MAX_THREADS = _core.MAX_THREADS
_LOOP_FIELDS = tuple(LoopConfig.__dataclass_fields__)


def _plant_ts(plant: Any) -> Optional[float]:
    """The sampling period the plant carries (``None`` for a continuous plant)."""
    if isinstance(plant, StateSpace):
        return None
    if isinstance(plant, DiscreteStateSpace):
        return plant.to_shift().Ts
    return getattr(plant, "Ts", None)


def _plant_arg(plant: Any, Ts: float, sigma2: Optional[float] = None) -> tuple[dict, float]:
    """(plant description for the core, noise standard deviation).

    ARMAX plants carry their noise variance; for state-space plants it is the
    ``sigma2`` argument (default 0.1). A continuous :class:`~lqgltr.StateSpace` is
    discretised by ZOH at ``Ts``.
    """
    def _sigma(v, default):
        return float(np.sqrt(_nonneg("sigma2", default if v is None else v)))

    if isinstance(plant, (StateSpace, DiscreteStateSpace)):
        if plant.ninputs != 1 or plant.noutputs != 1:
            raise ShapeError(f"the adaptive loop drives SISO plants; this one is {plant.noutputs}x{plant.ninputs}")
        if np.any(plant.D != 0):
            raise InvalidParameterError("the plant must be strictly proper (D = 0): the loop measures y[t] before u[t]")
        if isinstance(plant, StateSpace):
            dss = plant.to_discrete(Ts, form="shift")  # ZOH; K has no ZOH counterpart
            K = None
        else:
            dss = plant.to_shift()
            K = dss.K
        n = dss.nstates
        k = np.zeros(n) if K is None else np.asarray(K, dtype=float).reshape(n)
        d = dict(kind="statespace", F=[float(v) for v in np.asarray(dss.F).ravel()],
                 G=[float(v) for v in np.asarray(dss.G).ravel()], H=[float(v) for v in np.asarray(dss.H).ravel()],
                 K=[float(v) for v in k])
        return d, _sigma(sigma2, 0.1)
    if all(hasattr(plant, k) for k in ("a", "b", "sigma2")):
        d = dict(kind="armax", a=_real_array("plant.a", plant.a, ndim=1).tolist(),
                 b=_real_array("plant.b", plant.b, ndim=1).tolist(),
                 c=_real_array("plant.c", getattr(plant, "c", ()), ndim=1).tolist())
        return d, _sigma(sigma2, plant.sigma2)
    raise InvalidParameterError(
        "plant must be an lqgltr.ARMAX (or have attributes a, b, c, sigma2), an lqgltr.DiscreteStateSpace "
        f"or an lqgltr.StateSpace, got {type(plant).__name__}"
    )


def _check_plant(plant: Any) -> None:
    if not (isinstance(plant, (StateSpace, DiscreteStateSpace)) or all(hasattr(plant, k) for k in ("a", "b", "sigma2"))):
        _plant_arg(plant, 1.0)  # raises the typed error


def _resolve_ts(Ts: Optional[float], form: Any, plant_ts: Optional[float]) -> Optional[float]:
    """The sampling period of the run: ``Ts``, the time base's, or the plant's, which
    must agree (converted only; the core checks ``Ts > 0``)."""
    tb_ts = getattr(form, "Ts", None) if isinstance(form, TimeBase) else None
    given = [("Ts", None if Ts is None else _real("Ts", Ts)), ("the time base's Ts", tb_ts)]
    given = [(what, v) for what, v in given if v is not None]
    if not given:
        if plant_ts is None:
            raise InvalidParameterError("Ts is required: the plant does not carry a sampling period")
        return _real("plant Ts", plant_ts)
    what, ts = given[0]
    for other, v in given[1:]:
        if v != ts:
            raise InvalidParameterError(f"{what} = {ts} contradicts {other} = {v}")
    if plant_ts is not None and not np.isclose(ts, float(plant_ts), rtol=1e-12, atol=0):
        raise InvalidParameterError(
            f"Ts = {ts} differs from the plant's sampling period {plant_ts}; discretise the plant at Ts"
        )
    return ts


def _window(window: Optional[tuple[int, int]], N: int) -> tuple[int, int]:
    if window is None:
        return (N // 3 + 1, N)
    if not isinstance(window, (tuple, list)) or len(window) != 2:
        raise InvalidParameterError(f"window must be a pair (start, end) of integer sample indices, got {window!r}")
    return (_index("window[0]", window[0]), _index("window[1]", window[1]))


@dataclass(frozen=True)
class SimulationResult:
    """Outcome of :func:`simulate`.

    Attributes
    ----------
    t : (K,) ndarray of int
        1-based sample index of each recorded sample (``K = 0`` without trajectories).
    y, u : (K,) ndarray
        Output and applied control at the recorded samples.
    theta : (K, n_params) ndarray
        Estimate after the update at each recorded sample, ordered
        ``a1..an, b1..bn, c1..c_nc`` (delta form: ``α, β`` of (42) and the ``c``
        counterpart).
    var : float
        Variance of ``y`` over ``window`` (``t`` 1-based, inclusive).
    ms, ms_u : float
        Mean square of ``y`` and of ``u`` over the whole run.
    safeguards : dict
        How often each safeguard acted (see :mod:`lqgltr.adaptive`).
    theta_final : (n_params,) ndarray
    control_gain : (n,) ndarray
        Final ``Kc`` (``u = Kc x̂``).
    filter_gain : (n,) ndarray
        Final predictor gain ``kp`` (shift), ``kpδ`` (delta) or ``Kf`` of (36) (continuous).
    """

    t: np.ndarray
    y: np.ndarray
    u: np.ndarray
    theta: np.ndarray
    var: float
    ms: float
    ms_u: float
    safeguards: dict
    theta_final: np.ndarray
    control_gain: np.ndarray
    filter_gain: np.ndarray
    window: tuple
    N: int
    config: LoopConfig = field(repr=False)


def simulate(
    plant: Any,
    form: Union[str, TimeBase] = DEFAULTS.form,
    Ts: Optional[float] = None,
    N: int = 300,
    order: int = DEFAULTS.order,
    rho: Optional[float] = None,
    seed: int = 0,
    noise: Optional[np.ndarray] = None,
    theta0: Optional[Sequence[float]] = DEFAULTS.theta0,
    P0: float = DEFAULTS.P0,
    forgetting: float = DEFAULTS.forgetting,
    *,
    method: str = DEFAULTS.method,
    nc: int = DEFAULTS.nc,
    mu: float = DEFAULTS.mu,
    window: Optional[tuple[int, int]] = None,
    trajectories: bool = True,
    decimate: int = 1,
    u_max: Optional[float] = DEFAULTS.u_max,
    hg_min: float = DEFAULTS.hg_min,
    warmup: int = DEFAULTS.warmup,
    excitation: float = DEFAULTS.excitation,
    estimate: bool = DEFAULTS.estimate,
    continuous_impl: str = DEFAULTS.continuous_impl,
    nmp_rho: float = DEFAULTS.nmp_rho,
    sigma2: Optional[float] = None,
    substeps: int = 20,
) -> SimulationResult:
    """Simulate the adaptive LQG/LTR loop on ``plant`` for ``t = 1 … N``.

    Parameters
    ----------
    plant : lqgltr.ARMAX, lqgltr.DiscreteStateSpace or lqgltr.StateSpace
        The true system: an ARMAX model (37) (shift-form polynomials, its own noise
        variance); a discrete SISO state space ``x[t+1] = F x + G u + K e``,
        ``y = H x + e`` (delta form is converted; ``K = 0`` when absent); or a continuous
        SISO state space, discretised by ZOH at ``Ts`` with white measurement noise ``e``.
    form : {"shift", "delta", "continuous"} or lqgltr.TimeBase
        Formulation of estimator and design (sections 3-6 of the paper); a
        :class:`~lqgltr.TimeBase` may carry ``Ts`` as well.
    Ts : float, optional
        Sampling period; defaults to the time base's or ``plant.Ts`` and must agree
        with both.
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
        Forgetting factor ``λ ∈ (0, 1]``.
    method : {"rls", "rplr", "rpem"}
        Estimator; RPLR/RPEM estimate ARMAX models with ``nc > 0``.
    nc : int
        Order of the estimated noise polynomial ``C``.
    mu : float
        Measurement-noise intensity in the continuous filter CARE (35).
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

    The loop's settings (``form`` … ``nmp_rho``) are those of :class:`LoopConfig`, whose
    defaults the signature shows; ``simulate(plant, **cfg.to_dict())`` runs a
    :class:`LoopConfig` ``cfg``.

    Returns
    -------
    SimulationResult
        ``.config`` is the run's :class:`LoopConfig`.

    Raises
    ------
    lqgltr.InvalidParameterError, lqgltr.ShapeError, lqgltr.NonFiniteError
        Bad arguments (unknown form, ``N <= 0``, window outside the run, wrong noise
        length, ...).
    KeyboardInterrupt
        Ctrl-C during the run (checked every 65 536 samples); the partial run is discarded.
    """
    _check_plant(plant)
    ts = _resolve_ts(Ts, form, _plant_ts(plant))
    cfg = LoopConfig(form=form, Ts=ts, order=order, nc=nc, method=method, rho=rho, mu=mu, forgetting=forgetting,
                     P0=P0, theta0=theta0, estimate=estimate, hg_min=hg_min, nmp_rho=nmp_rho, u_max=u_max,
                     warmup=warmup, excitation=excitation, continuous_impl=continuous_impl)
    N = _index("N", N)
    win = _window(window, N)
    decimate = _index("decimate", decimate)
    seed = _index("seed", seed)
    e = None if noise is None else _real_array("noise", noise, ndim=1)
    if cfg.continuous_impl == "hybrid":
        if not isinstance(plant, StateSpace):
            raise InvalidParameterError(
                "continuous_impl='hybrid' simulates the plant in continuous time: pass an lqgltr.StateSpace plant"
            )
        if plant.ninputs != 1 or plant.noutputs != 1 or np.any(plant.D != 0):
            raise ShapeError("the hybrid simulation needs a strictly proper SISO plant")
        sigma = float(np.sqrt(_nonneg("sigma2", 0.1 if sigma2 is None else sigma2)))
        hp = dict(A=[float(v) for v in np.asarray(plant.A).ravel()], B=[float(v) for v in np.asarray(plant.B).ravel()],
                  C=[float(v) for v in np.asarray(plant.C).ravel()])
        r = _core.simulate_hybrid(hp, cfg, N, sigma, seed, e, win, bool(trajectories), decimate,
                                  _index("substeps", substeps))
    else:
        pd, sigma = _plant_arg(plant, cfg.Ts, sigma2)
        r = _core.simulate(pd, cfg, N, sigma, seed, e, win, bool(trajectories), decimate)
    result = SimulationResult(
        t=np.asarray(r["t"], dtype=np.int64),
        y=r["y"],
        u=r["u"],
        theta=r["theta"],
        var=float(r["var"]),
        ms=float(r["ms"]),
        ms_u=float(r["ms_u"]),
        safeguards=dict(r["safeguards"]),
        theta_final=r["final_theta"],
        control_gain=r["control_gain"],
        filter_gain=r["filter_gain"],
        window=win,
        N=N,
        config=cfg,
    )
    if r["diverged_at"] is not None:
        t = int(r["diverged_at"])
        raise DivergenceError(
            f"the closed loop diverged: |y| exceeded 1e100 at sample t = {t} of {N} "
            f"(safeguards so far: {result.safeguards}); the run up to t - 1 is in .result",
            t=t, result=result)
    return result


@dataclass(frozen=True)
class MonteCarloResult:
    """Outcome of :func:`monte_carlo`: per-seed arrays in the order of ``seeds``.

    Attributes
    ----------
    seeds : (S,) ndarray of int
    var : (S,) ndarray
        Variance of ``y`` over ``window`` for each seed.
    ms : (S,) ndarray
        Mean square of ``y`` over the whole run for each seed.
    ms_u : (S,) ndarray
        Mean square of ``u`` over the whole run.
    safeguards : dict
        Safeguard counts summed over the seeds.
    diverged : (S,) ndarray of bool
        Runs stopped because ``|y|`` exceeded 1e100; their ``var``, ``ms``, ``ms_u``
        are ``+inf`` (never NaN).
    diverged_at : (S,) ndarray of int
        The sample at which each diverged run stopped (0 for the others).
    seed_safeguards : dict
        Safeguard counts per seed: name → ``(S,)`` ndarray of uint64 (the names of
        ``safeguards``, which is their sum).
    """

    seeds: np.ndarray
    var: np.ndarray
    ms: np.ndarray
    ms_u: np.ndarray
    safeguards: dict
    diverged: np.ndarray
    diverged_at: np.ndarray
    window: tuple
    N: int
    seed_safeguards: dict = field(default_factory=dict)

    @staticmethod
    def _summary(x: np.ndarray) -> tuple[float, float]:
        q1, med, q3 = np.percentile(x, [25, 50, 75])
        return float(med), float(q3 - q1)

    @property
    def var_median(self) -> float:
        return self._summary(self.var)[0]

    @property
    def var_iqr(self) -> float:
        return self._summary(self.var)[1]

    @property
    def ms_median(self) -> float:
        return self._summary(self.ms)[0]

    @property
    def ms_iqr(self) -> float:
        return self._summary(self.ms)[1]


def _monte_carlo_args(plant: Any, seeds: Iterable[int], window: Optional[tuple[int, int]], N: int,
                      threads: Optional[int], kwargs: dict) -> tuple:
    """The arguments of ``_core.monte_carlo`` from those of :func:`monte_carlo`:
    ``(plant, config, N, sigma, window, seeds, threads)``, converted and named here;
    their meaning is checked by the core (``_core.check_monte_carlo``)."""
    kwargs = dict(kwargs)
    for bad in ("noise", "trajectories", "decimate", "seed", "substeps"):
        if bad in kwargs:
            raise InvalidParameterError(f"monte_carlo does not take {bad!r}")
    Ts = kwargs.pop("Ts", None)
    sigma2 = kwargs.pop("sigma2", None)
    unknown = set(kwargs) - set(_LOOP_FIELDS)
    if unknown:
        raise TypeError(f"monte_carlo() got unexpected keyword arguments {sorted(unknown)}")
    _check_plant(plant)
    form = kwargs.pop("form", DEFAULTS.form)
    cfg = LoopConfig(form=form, Ts=_resolve_ts(Ts, form, _plant_ts(plant)), **kwargs)
    pd, sigma = _plant_arg(plant, cfg.Ts, sigma2)
    N = _index("N", N)
    win = _window(window, N)
    if isinstance(seeds, (str, bytes)) or not isinstance(seeds, Iterable):
        raise InvalidParameterError(f"seeds must be an iterable of non-negative integers, got {seeds!r}")
    seed_list = [_index("seeds[i]", s) for s in seeds]
    if threads is not None:
        threads = _index("threads", threads)
    return pd, cfg, N, sigma, win, seed_list, threads


def monte_carlo(
    plant: Any,
    seeds: Iterable[int] = range(200),
    window: Optional[tuple[int, int]] = None,
    *,
    N: int = 300,
    threads: Optional[int] = None,
    **kwargs: Any,
) -> MonteCarloResult:
    """Run :func:`simulate` for every seed, in parallel over all cores.

    Each seed's run depends on the seed alone, so the result is identical for any
    ``threads``. Keyword arguments are those of :func:`simulate`: the fields of
    :class:`LoopConfig` (``form``, ``order``, ``rho``, ``theta0``, ``P0``,
    ``forgetting``, ...), ``Ts`` and ``sigma2`` (not ``noise``). Every argument is
    checked before any thread starts.

    Parameters
    ----------
    plant : lqgltr.ARMAX
    seeds : iterable of int
        Non-negative seeds.
    window : (int, int), optional
        1-based inclusive sample range of the variance; default ``(N//3 + 1, N)``.
    N : int
        Samples per run.
    threads : int, optional
        Worker threads (default: all cores).

    Returns
    -------
    MonteCarloResult

    Raises
    ------
    KeyboardInterrupt
        Ctrl-C; every worker stops within 65 536 samples and nothing is returned.

    Notes
    -----
    The shift and delta formulations with cheap control (``rho=0``) and RLS on an ARX
    model of order up to 4 run several seeds per thread in SIMD lanes (8 with AVX-512,
    4 with AVX2, chosen at run time); the results are bit for bit those of one seed at
    a time. For testing and benchmarking, the environment variable ``LQGLTR_LANES``
    (``auto``, ``1`` for the scalar engine, ``4``, ``8``) overrides the choice
    (``BENCHMARKS.md``, "Monte Carlo in SIMD lanes").
    """
    args = _monte_carlo_args(plant, seeds, window, N, threads, kwargs)
    pd, cfg, N, sigma, win, seed_list, threads = args
    r = _core.monte_carlo(pd, cfg, N, sigma, win, seed_list, threads)
    return MonteCarloResult(
        seeds=np.asarray(seed_list, dtype=np.int64),
        var=r["var"],
        ms=r["ms"],
        ms_u=r["ms_u"],
        safeguards=dict(r["safeguards"]),
        diverged=np.asarray(r["diverged_at"], dtype=np.int64) > 0,
        diverged_at=np.asarray(r["diverged_at"], dtype=np.int64),
        window=win,
        N=N,
        seed_safeguards={k: np.asarray(v, dtype=np.uint64) for k, v in r["seed_safeguards"].items()},
    )


class AdaptiveController(_core._AdaptiveController):
    """The adaptive LQG/LTR controller for a plant of your own: ``u = ctl.step(y)``.

    Each call performs one full sample (estimator update, redesign, filter, control
    law) in Rust. Call ``step`` with ``y[t]``; the value it returns is taken as the
    ``u[t]`` applied to the plant (the next call's regressor uses it).

    Parameters
    ----------
    form : {"shift", "delta", "continuous"} or lqgltr.TimeBase
    Ts : float
        Sampling period (default ``DEFAULTS.Ts``, or the time base's).
    order, nc, method, rho, mu, forgetting, P0, theta0, estimate, hg_min, u_max, warmup, excitation, continuous_impl, nmp_rho
        As in :func:`simulate` and :class:`LoopConfig`
        (:meth:`AdaptiveController.from_config` takes a :class:`LoopConfig`).
    seed : int
        Seeds the warm-up probing input.

    Attributes
    ----------
    config : LoopConfig
    theta : ndarray
        Current estimate.
    control_gain, filter_gain : ndarray
        Gains of the current design.
    has_design : bool
    safeguards : dict

    Examples
    --------
    >>> import lqgltr
    >>> ctl = lqgltr.AdaptiveController(form="shift", Ts=0.5, order=2)
    >>> u = ctl.step(0.1)
    """

    def __new__(
        cls,
        form: Union[str, TimeBase] = DEFAULTS.form,
        Ts: float = DEFAULTS.Ts,
        order: int = DEFAULTS.order,
        *,
        nc: int = DEFAULTS.nc,
        method: str = DEFAULTS.method,
        rho: Optional[float] = None,
        mu: float = DEFAULTS.mu,
        forgetting: float = DEFAULTS.forgetting,
        P0: float = DEFAULTS.P0,
        theta0: Optional[Sequence[float]] = DEFAULTS.theta0,
        estimate: bool = DEFAULTS.estimate,
        hg_min: float = DEFAULTS.hg_min,
        u_max: Optional[float] = DEFAULTS.u_max,
        warmup: int = DEFAULTS.warmup,
        excitation: float = DEFAULTS.excitation,
        continuous_impl: str = DEFAULTS.continuous_impl,
        nmp_rho: float = DEFAULTS.nmp_rho,
        seed: int = 0,
    ):
        if Ts is None:
            raise InvalidParameterError("Ts must be a real number, got None")
        if Ts is DEFAULTS.Ts and isinstance(form, TimeBase) and form.Ts is not None:
            Ts = None  # not given: the time base's
        cfg = LoopConfig(form=form, Ts=Ts, order=order, nc=nc, method=method, rho=rho, mu=mu, forgetting=forgetting,
                         P0=P0, theta0=theta0, estimate=estimate, hg_min=hg_min, nmp_rho=nmp_rho, u_max=u_max,
                         warmup=warmup, excitation=excitation, continuous_impl=continuous_impl)
        return cls.from_config(cfg, seed=seed)

    @classmethod
    def from_config(cls, config: LoopConfig, seed: int = 0) -> "AdaptiveController":
        """The controller for a :class:`LoopConfig` (``seed`` seeds the probing input)."""
        if not isinstance(config, LoopConfig):
            raise InvalidParameterError(f"config must be an lqgltr.LoopConfig, got {type(config).__name__}")
        self = super().__new__(cls, config, _index("seed", seed))
        self._config = config
        return self

    @property
    def config(self) -> LoopConfig:
        """The controller's :class:`LoopConfig`."""
        return self._config

    def set_theta(self, theta: Sequence[float]) -> None:
        """Replace the current estimate (``(2*order + nc,)``, finite; the estimator's
        parametrisation)."""
        super().set_theta(_real_array("theta", theta, ndim=1).tolist())

    def _inject_theta(self, theta: Sequence[float]) -> None:
        """Fault injection for tests: the next redesign sees ``theta`` (NaN allowed)."""
        super()._inject_theta(_real_array("theta", theta, ndim=1).tolist())
