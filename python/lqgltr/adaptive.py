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

Defaults for what the paper leaves open (all are arguments): ``theta0 = 0``,
``P0 = 100 I``, forgetting factor 1, ``warmup = 10`` samples of a unit-variance probing
input before the controller is switched on (without it ``b̂`` cannot leave ``θ0 = 0``),
variance window ``t = N//3 + 1 … N`` (``101 … 300`` for the paper's ``N = 300``).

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

import numbers
from dataclasses import dataclass, field
from typing import Any, Iterable, Optional, Sequence

import numpy as np

from . import _core
from .errors import DivergenceError, InvalidParameterError, ShapeError
from ._validate import _as_float_array
from ._validate import _nonneg_scalar as _nonneg
from ._validate import _positive_scalar as _positive
from .lti import DiscreteStateSpace, StateSpace

__all__ = [
    "AdaptiveController",
    "MonteCarloResult",
    "SimulationResult",
    "monte_carlo",
    "simulate",
]

_FORMS = ("shift", "delta", "continuous")
_METHODS = ("rls", "rplr", "rpem")
_CONTINUOUS_IMPLS = ("zoh-direct", "zoh", "hybrid")
MAX_ORDER = 64  # = lqgltr._core's adaptive::MAX_ORDER
MAX_THREADS = 1024
_U64 = 2**64


def _count(name: str, v: Any, minimum: int, maximum: int = _U64 - 1) -> int:
    if isinstance(v, (bool, np.bool_)) or not isinstance(v, numbers.Integral):
        raise InvalidParameterError(f"{name} must be an integer, got {v!r}")
    v = int(v)
    if v < minimum or v > maximum:
        raise InvalidParameterError(f"{name} must be between {minimum} and {maximum}, got {v}")
    return v


def _seed(name: str, v: Any) -> int:
    return _count(name, v, 0, _U64 - 1)


def _vector(name: str, x: Any, size: Optional[int] = None) -> np.ndarray:
    """A finite real 1-D float64 array (typed errors for None, ragged, complex, str, NaN)."""
    arr = _as_float_array(name, x)
    if arr.ndim != 1:
        raise ShapeError(f"{name} must be one-dimensional, got shape {arr.shape}")
    if size is not None and arr.shape != (size,):
        raise ShapeError(f"{name} must have shape ({size},), got {arr.shape}")
    return arr


def _config(
    form: str,
    Ts: float,
    order: int,
    nc: int,
    method: str,
    rho: Optional[float],
    mu: float,
    forgetting: float,
    P0: float,
    theta0: Optional[Sequence[float]],
    estimate: bool,
    hg_min: float,
    u_max: Optional[float],
    warmup: int,
    excitation: float,
    continuous_impl: str = "zoh-direct",
    nmp_rho: float = 1e-4,
) -> dict:
    if form not in _FORMS:
        raise InvalidParameterError(f"unknown form {form!r}: expected one of {_FORMS}")
    if not isinstance(form, str) or not isinstance(method, str) or not isinstance(continuous_impl, str):
        raise InvalidParameterError("form, method and continuous_impl must be strings")
    if continuous_impl not in _CONTINUOUS_IMPLS:
        raise InvalidParameterError(
            f"unknown continuous_impl {continuous_impl!r}: expected one of {_CONTINUOUS_IMPLS}"
        )
    if method not in _METHODS:
        raise InvalidParameterError(f"unknown method {method!r}: expected one of {_METHODS}")
    order = _count("order", order, 1, MAX_ORDER)
    nc = _count("nc", nc, 0, MAX_ORDER)
    if nc > order:
        raise InvalidParameterError(f"nc = {nc} exceeds the model order {order}")
    if method == "rls" and nc > 0:
        raise InvalidParameterError("method='rls' estimates ARX models (nc = 0); use 'rplr' or 'rpem' for ARMAX")
    if rho is None:
        rho = 1e-3 if form == "continuous" else 0.0
    rho = _nonneg("rho", rho)
    if form == "continuous" and rho == 0:
        raise InvalidParameterError("the continuous formulation solves CARE (32) with R = rho and needs rho > 0")
    forgetting = _positive("forgetting", forgetting)
    if forgetting > 1:
        raise InvalidParameterError(f"forgetting factor must be in (0, 1], got {forgetting}")
    n_params = 2 * order + nc
    if theta0 is not None:
        theta0 = [float(v) for v in _vector("theta0", theta0, n_params)]
    return dict(
        form=form,
        ts=_positive("Ts", Ts),
        order=order,
        nc=nc,
        method=method,
        rho=rho,
        mu=_positive("mu", mu),
        forgetting=forgetting,
        p0=_positive("P0", P0),
        theta0=theta0,
        estimate=bool(estimate),
        hg_min=_nonneg("hg_min", hg_min),
        u_max=None if u_max is None else _positive("u_max", u_max),
        warmup=_count("warmup", warmup, 0),
        excitation=_nonneg("excitation", excitation),
        # "hybrid" is a different simulation (simulate_hybrid), not a compensator recursion
        continuous_impl="zoh-direct" if continuous_impl == "hybrid" else continuous_impl,
        nmp_rho=_nonneg("nmp_rho", nmp_rho),
    )


def _plant_dict(plant: Any, Ts: Optional[float] = None, sigma2: Optional[float] = None) -> tuple[dict, float, Optional[float]]:
    """(plant dict for the core, noise standard deviation, plant's Ts).

    ARMAX plants carry their noise variance; for state-space plants it is the
    ``sigma2`` argument (default 0.1). A continuous :class:`~lqgltr.StateSpace` is
    discretised by ZOH at ``Ts``.
    """
    def _var(v, default):
        return _nonneg("sigma2", default if v is None else v)

    if isinstance(plant, (StateSpace, DiscreteStateSpace)):
        if plant.ninputs != 1 or plant.noutputs != 1:
            raise ShapeError(f"the adaptive loop drives SISO plants; this one is {plant.noutputs}x{plant.ninputs}")
        if np.any(plant.D != 0):
            raise InvalidParameterError("the plant must be strictly proper (D = 0): the loop measures y[t] before u[t]")
        K = plant.K
        if isinstance(plant, StateSpace):
            if Ts is None:
                raise InvalidParameterError("a continuous plant needs Ts (it is discretised by ZOH at Ts)")
            dss = plant.to_discrete(_positive("Ts", Ts), form="shift")  # ZOH; K has no ZOH counterpart
            K = None
            plant_ts = float(Ts)
        else:
            dss = plant.to_shift()
            K = dss.K
            plant_ts = dss.Ts
        n = dss.nstates
        k = np.zeros(n) if K is None else np.asarray(K, dtype=float).reshape(n)
        d = dict(kind="statespace", F=[float(v) for v in np.asarray(dss.F).ravel()],
                 G=[float(v) for v in np.asarray(dss.G).ravel()], H=[float(v) for v in np.asarray(dss.H).ravel()],
                 K=[float(v) for v in k])
        return d, float(np.sqrt(_var(sigma2, 0.1))), plant_ts
    if all(hasattr(plant, k) for k in ("a", "b", "sigma2")):
        a = _vector("plant.a", plant.a)
        b = _vector("plant.b", plant.b)
        c = _vector("plant.c", getattr(plant, "c", ()))
        var = _var(sigma2, plant.sigma2)
        if b.size == 0:
            raise ShapeError("plant polynomial b must have at least one coefficient")
        d = dict(kind="armax", a=list(a), b=list(b), c=list(c))
        return d, float(np.sqrt(var)), getattr(plant, "Ts", None)
    raise InvalidParameterError(
        "plant must be an lqgltr.ARMAX (or have attributes a, b, c, sigma2), an lqgltr.DiscreteStateSpace "
        f"or an lqgltr.StateSpace, got {type(plant).__name__}"
    )


def _resolve_ts(Ts: Optional[float], plant_ts: Optional[float]) -> float:
    if Ts is None:
        if plant_ts is None:
            raise InvalidParameterError("Ts is required: the plant does not carry a sampling period")
        return _positive("plant Ts", plant_ts)
    Ts = _positive("Ts", Ts)
    if plant_ts is not None and not np.isclose(float(Ts), float(plant_ts), rtol=1e-12, atol=0):
        raise InvalidParameterError(
            f"Ts = {Ts} differs from the plant's sampling period {plant_ts}; discretise the plant at Ts"
        )
    return float(Ts)


def _window(window: Optional[tuple[int, int]], N: int) -> tuple[int, int]:
    if window is None:
        return (N // 3 + 1, N)
    if (not isinstance(window, (tuple, list)) or len(window) != 2
            or any(isinstance(w, (bool, np.bool_)) or not isinstance(w, numbers.Integral) for w in window)):
        raise InvalidParameterError(f"window must be a pair (start, end) of integer sample indices, got {window!r}")
    w0, w1 = int(window[0]), int(window[1])
    if not (1 <= w0 <= w1 <= N):
        raise InvalidParameterError(f"window ({w0}, {w1}) must satisfy 1 <= start <= end <= N = {N}")
    return (w0, w1)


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
    config: dict = field(repr=False)


def simulate(
    plant: Any,
    form: str = "delta",
    Ts: Optional[float] = None,
    N: int = 300,
    order: int = 2,
    rho: Optional[float] = None,
    seed: int = 0,
    noise: Optional[np.ndarray] = None,
    theta0: Optional[Sequence[float]] = None,
    P0: float = 100.0,
    forgetting: float = 1.0,
    *,
    method: str = "rls",
    nc: int = 0,
    mu: float = 1.0,
    window: Optional[tuple[int, int]] = None,
    trajectories: bool = True,
    decimate: int = 1,
    u_max: Optional[float] = None,
    hg_min: float = 1e-4,
    warmup: int = 10,
    excitation: float = 1.0,
    estimate: bool = True,
    continuous_impl: str = "zoh-direct",
    nmp_rho: float = 1e-4,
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
    form : {"shift", "delta", "continuous"}
        Formulation of estimator and design (sections 3-6 of the paper).
    Ts : float, optional
        Sampling period; defaults to ``plant.Ts`` and must agree with it.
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

    Returns
    -------
    SimulationResult

    Raises
    ------
    lqgltr.InvalidParameterError, lqgltr.ShapeError, lqgltr.NonFiniteError
        Bad arguments (unknown form, ``N <= 0``, window outside the run, wrong noise
        length, ...).
    KeyboardInterrupt
        Ctrl-C during the run (checked every 65 536 samples); the partial run is discarded.
    """
    pd, sigma, plant_ts = _plant_dict(plant, Ts, sigma2)
    N = _count("N", N, 1)
    ts = _resolve_ts(Ts, plant_ts)
    cfg = _config(form, ts, order, nc, method, rho, mu, forgetting, P0, theta0, estimate, hg_min, u_max, warmup,
                  excitation, continuous_impl, nmp_rho)
    win = _window(window, N)
    decimate = _count("decimate", decimate, 1)
    seed = _seed("seed", seed)
    e = None if noise is None else np.ascontiguousarray(_vector("noise", noise, N))
    if continuous_impl == "hybrid":
        if form != "continuous":
            raise InvalidParameterError("continuous_impl='hybrid' is the continuous formulation's option (form='continuous')")
        if not isinstance(plant, StateSpace):
            raise InvalidParameterError(
                "continuous_impl='hybrid' simulates the plant in continuous time: pass an lqgltr.StateSpace plant"
            )
        if plant.ninputs != 1 or plant.noutputs != 1 or np.any(plant.D != 0):
            raise ShapeError("the hybrid simulation needs a strictly proper SISO plant")
        hp = dict(A=[float(v) for v in np.asarray(plant.A).ravel()], B=[float(v) for v in np.asarray(plant.B).ravel()],
                  C=[float(v) for v in np.asarray(plant.C).ravel()])
        r = _core.simulate_hybrid(hp, cfg, N, sigma, seed, e, win, bool(trajectories), decimate,
                                  _count("substeps", substeps, 1))
    else:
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
    ``threads``. Keyword arguments are those of :func:`simulate` (``form``, ``Ts``,
    ``order``, ``rho``, ``theta0``, ``P0``, ``forgetting``, ...; not ``noise``).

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
    """
    for bad in ("noise", "trajectories", "decimate", "seed", "substeps"):
        if bad in kwargs:
            raise InvalidParameterError(f"monte_carlo does not take {bad!r}")
    if kwargs.get("continuous_impl") == "hybrid":
        raise InvalidParameterError("monte_carlo runs the sampled designs; use simulate(..., continuous_impl='hybrid') per seed")
    Ts = kwargs.pop("Ts", None)
    pd, sigma, plant_ts = _plant_dict(plant, Ts, kwargs.pop("sigma2", None))
    N = _count("N", N, 1)
    ts = _resolve_ts(Ts, plant_ts)
    args = dict(
        form="delta", order=2, nc=0, method="rls", rho=None, mu=1.0, forgetting=1.0, P0=100.0,
        theta0=None, estimate=True, hg_min=1e-4, u_max=None, warmup=10, excitation=1.0,
        continuous_impl="zoh-direct", nmp_rho=1e-4,
    )
    unknown = set(kwargs) - set(args)
    if unknown:
        raise TypeError(f"monte_carlo() got unexpected keyword arguments {sorted(unknown)}")
    args.update(kwargs)
    cfg = _config(args["form"], ts, args["order"], args["nc"], args["method"], args["rho"], args["mu"],
                  args["forgetting"], args["P0"], args["theta0"], args["estimate"], args["hg_min"],
                  args["u_max"], args["warmup"], args["excitation"], args["continuous_impl"], args["nmp_rho"])
    win = _window(window, N)
    if isinstance(seeds, (str, bytes)) or not isinstance(seeds, Iterable):
        raise InvalidParameterError(f"seeds must be an iterable of non-negative integers, got {seeds!r}")
    seed_list = [_seed("seeds[i]", s) for s in seeds]
    if not seed_list:
        raise InvalidParameterError("seeds is empty")
    if threads is not None:
        threads = _count("threads", threads, 1, MAX_THREADS)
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
    form : {"shift", "delta", "continuous"}
    Ts : float
        Sampling period.
    order, nc, method, rho, mu, forgetting, P0, theta0, estimate, hg_min, u_max, warmup, excitation, continuous_impl, nmp_rho
        As in :func:`simulate`.
    seed : int
        Seeds the warm-up probing input.

    Attributes
    ----------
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
        form: str = "delta",
        Ts: float = 1.0,
        order: int = 2,
        *,
        nc: int = 0,
        method: str = "rls",
        rho: Optional[float] = None,
        mu: float = 1.0,
        forgetting: float = 1.0,
        P0: float = 100.0,
        theta0: Optional[Sequence[float]] = None,
        estimate: bool = True,
        hg_min: float = 1e-4,
        u_max: Optional[float] = None,
        warmup: int = 10,
        excitation: float = 1.0,
        continuous_impl: str = "zoh-direct",
        nmp_rho: float = 1e-4,
        seed: int = 0,
    ):
        cfg = _config(form, Ts, order, nc, method, rho, mu, forgetting, P0, theta0, estimate, hg_min, u_max, warmup,
                      excitation, continuous_impl, nmp_rho)
        self = super().__new__(cls, cfg, _seed("seed", seed))
        self._n_params = 2 * cfg["order"] + cfg["nc"]
        return self

    def set_theta(self, theta: Sequence[float]) -> None:
        """Replace the current estimate (``(2*order + nc,)``, finite; the estimator's
        parametrisation)."""
        super().set_theta([float(v) for v in _vector("theta", theta, self._n_params)])

    def _inject_theta(self, theta: Sequence[float]) -> None:
        """Fault injection for tests: the next redesign sees ``theta`` (NaN allowed)."""
        arr = np.asarray(theta, dtype=float)
        if arr.shape != (self._n_params,):
            raise ShapeError(f"theta must have shape ({self._n_params},), got {arr.shape}")
        super()._inject_theta([float(v) for v in arr])
