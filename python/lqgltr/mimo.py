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
* :func:`simulate`, :func:`monte_carlo`, :class:`lqgltr.AdaptiveController` with ``p=`` — the adaptive
  loop in the shift, delta and continuous formulations; ``lqgltr.simulate``,
  ``lqgltr.monte_carlo`` and ``lqgltr.AdaptiveController(p=...)`` come here for a
  multivariable plant;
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

from typing import Any, Iterable, Optional

import numpy as np
import numpy.typing as npt

from . import _core
from ._mimo_model import (
    DEFAULT_MAX_COND,
    MAX_CHANNELS,
    MimoARMAX,
    _sigma,
    mimo_delta_to_shift,
    mimo_shift_to_delta,
)
from ._validate import (
    _evaluated,
    _index,
    _real,
    _real_array,
    _seed_values,
    _window,
)
from .config import DEFAULTS, FIELDS, LoopConfig, controller_config, given, run_config
from .errors import DivergenceError, InvalidParameterError, ShapeError
from .lti import DiscreteStateSpace, StateSpace, _hybrid_plant, _plant_ts
from .ltr import RecoveryResult, continuous_filter_gain, recovery
from .noise import NoisyPlant
from .results import MonteCarloResult, SimulationResult, _set_point_at

__all__ = [
    "MAX_CHANNELS",
    "MimoARMAX",
    "is_mimo",
    "mimo_delta_to_shift",
    "mimo_shift_to_delta",
    "recovery_of_model",
]

# ----------------------------------------------------------------------------
# the loop
# ----------------------------------------------------------------------------


def is_mimo(plant: Any) -> bool:
    """Does ``plant`` go to the multivariable loop?  A :class:`MimoARMAX`, or a state
    space that is not ``1 × 1`` (a non-square one is refused there with a ShapeError)."""
    if isinstance(plant, MimoARMAX):
        return True
    if isinstance(plant, (StateSpace, DiscreteStateSpace, NoisyPlant)):
        return plant.shape != (1, 1)
    return False


def _plant_arg(plant: Any, Ts: Any, sigma2: Any) -> tuple[dict, Any, Any]:
    """(plant description for the core, noise covariance ``Σe`` as a flat list, p)."""
    if isinstance(plant, MimoARMAX):
        S = plant.Sigma if sigma2 is None else _sigma("sigma2", sigma2, plant.p)
        return plant._core_plant(), S.ravel().tolist(), plant.p
    if isinstance(plant, NoisyPlant):  # sampled exactly at Ts, in innovation form
        plant, sigma2 = plant._sampled(Ts, sigma2)
    if isinstance(plant, (StateSpace, DiscreteStateSpace)):
        if plant.ninputs != plant.noutputs:
            raise ShapeError(
                f"the adaptive loop drives square plants (p inputs and p outputs); this one is "
                f"{plant.noutputs}x{plant.ninputs}"
            )
        if np.any(plant.D != 0):
            raise InvalidParameterError("the plant must be strictly proper (D = 0): the loop measures y[t] before u[t]")
        if isinstance(plant, StateSpace):
            dss, K = plant.to_discrete(Ts, form="shift"), None
        else:
            dss = plant.to_shift()
            K = dss.K
        n, p = dss.nstates, dss.noutputs
        K = np.zeros((n, p)) if K is None else np.asarray(K, dtype=float).reshape(n, p)
        S = _sigma("sigma2", 0.1 if sigma2 is None else sigma2, p)
        d = dict(n=n, p=p, F=dss.F.ravel().tolist(), G=dss.G.ravel().tolist(), H=dss.H.ravel().tolist(),
                 K=K.ravel().tolist())
        return d, S.ravel().tolist(), p
    raise InvalidParameterError(
        "a multivariable plant must be an lqgltr.mimo.MimoARMAX, DiscreteStateSpace or StateSpace, "
        f"got {type(plant).__name__}"
    )


def _theta0(theta0: Any, p: int, cfg: LoopConfig) -> Optional[np.ndarray]:
    if theta0 is None:
        return None
    th = _real_array("theta0", theta0, ndim=2)
    d = p * (2 * cfg.order + cfg.nc) + int(cfg.offset)
    if th.shape != (d, p):
        raise ShapeError(f"theta0 must have shape (d, p) = ({d}, {p}) with d = p (2 order + nc) (+ 1 with the "
                         f"offset term), got {th.shape}")
    return th


def _channels(name: str, v: Any, N: int, p: int) -> Optional[np.ndarray]:
    """A set point or load disturbance of the ``p × p`` loop for the core: ``None``, ``p``
    values (the same at every sample) or an ``(N, p)`` array — from a number (every
    channel), ``p`` values, ``N × p`` values (for ``p = 1`` also ``N``), or a callable of the 1-based sample index
    ``t`` returning a number or ``p`` values, evaluated at ``t = 1 … N``. NaN and the
    divergence bound are checked by the core."""
    if v is None:
        return None
    if callable(v):
        out = np.empty((N, p))
        for t, val in enumerate(_evaluated(name, v, N), start=1):
            row = _real_array(f"{name}({t})", val)
            if row.ndim == 0:  # a number: every channel
                out[t - 1] = float(row)
            elif row.shape == (p,):
                out[t - 1] = row
            else:
                raise ShapeError(f"{name}(t) must return a number or p = {p} values, got shape {row.shape} at t = {t}")
        return out
    a = _real_array(name, v)
    if a.ndim == 0:
        return np.full(p, float(a))
    if a.shape == (p,):
        return a
    if a.shape == (N, p):
        return np.ascontiguousarray(a)
    if p == 1 and a.shape == (N,):  # one channel: N samples, as the single-channel loop takes them
        return np.ascontiguousarray(a.reshape(N, 1))
    raise ShapeError(f"{name} must be a number, p = {p} values or an (N, p) = ({N}, {p}) array, got shape {a.shape}")


def _max_cond(v: Any) -> float:
    return DEFAULT_MAX_COND if v is None else _real("max_cond", v)


def _config(config: Optional[LoopConfig], settings: dict, plant: Any = None) -> LoopConfig:
    """The :class:`LoopConfig` of a run on ``plant`` (:func:`lqgltr.config.run_config`) or,
    without a plant, of a controller (:func:`lqgltr.config.controller_config`): the
    settings given, replacing ``config``'s. The ``p × p`` loop takes its initial estimate
    as its own ``(d, p)`` argument ``theta0``."""
    settings = {k: v for k, v in settings.items() if k not in ("theta0", "r", "load")}
    cfg = controller_config(config, settings) if plant is None else run_config(config, settings, _plant_ts(plant))
    if cfg.theta0 is not None:
        raise InvalidParameterError(
            f"config: the multivariable loop (p > 1) takes theta0 of shape (d, p) as its own argument; got "
            f"config.theta0={cfg.theta0!r}"
        )
    return cfg


def _simulate(plant: Any, *, config: Optional[LoopConfig] = None, N: int = 300, seed: int = 0,
              noise: Optional[np.ndarray] = None, theta0: Optional[np.ndarray] = None,
              window: Optional[tuple[int, int]] = None, trajectories: bool = True, decimate: int = 1,
              sigma2: Optional[Any] = None, substeps: int = 20, max_cond: Optional[float] = None, r: Any = None,
              load: Any = None, **settings: Any) -> SimulationResult:
    """:func:`lqgltr.simulate` on a ``p × p`` plant (its arguments, read for ``p``
    channels; ``settings``: the :class:`LoopConfig` fields given)."""
    cfg = _config(config, settings, plant)
    pd, S, p = _plant_arg(plant, cfg.Ts, sigma2)
    th0 = _theta0(theta0, p, cfg)
    mc = _max_cond(max_cond)
    N = _index("N", N)
    win = _window(window, N)
    e = None
    if noise is not None:
        e = _real_array("noise", noise)
        if e.ndim == 1 and p == 1:
            e = e.reshape(-1, 1)
        if e.ndim != 2:
            raise ShapeError(f"noise must have shape (N, p) = ({N}, {p}), got {e.shape}")
    ref = _channels("r", r, N, p)
    if cfg.continuous_impl == "hybrid":
        set_point = any(v is not None and np.any(v) for v in (ref, _channels("load", load, N, p)))
        hp = {"p": p, **_hybrid_plant(plant, set_point)}
        out = _core.simulate(hp, cfg, N, S, _index("seed", seed), e, win, bool(trajectories),
                             _index("decimate", decimate), theta0=th0, max_cond=mc,
                             substeps=_index("substeps", substeps))
    else:
        out = _core.simulate(pd, cfg, N, S, _index("seed", seed), e, win, bool(trajectories),
                             _index("decimate", decimate), ref, _channels("load", load, N, p), th0, mc)
    t = np.asarray(out["t"], dtype=np.int64)
    result = SimulationResult(
        t=t, y=out["y"], u=out["u"], theta=out["theta"], var=out["var"],
        mean=np.asarray(out["window_mean"], dtype=float), ms=out["ms"], ms_u=out["ms_u"],
        safeguards=dict(out["safeguards"]), theta_final=out["final_theta"], control_gain=out["control_gain"],
        filter_gain=out["filter_gain"], window=win, N=N, p=p, max_cond=mc, config=cfg,
        r=_set_point_at(ref, t, constant_ndim=1))
    if out["diverged_at"] is not None:
        raise DivergenceError.of_run(int(out["diverged_at"]), N, result)
    return result


def _monte_carlo(plant: Any, seeds: Iterable[int] = range(200), window: Optional[tuple[int, int]] = None, *,
                 N: int = 300, threads: Optional[int] = None, config: Optional[LoopConfig] = None,
                 **kwargs: Any) -> MonteCarloResult:
    """:func:`lqgltr.monte_carlo` on a ``p × p`` plant (its keywords, read for ``p``
    channels)."""
    kwargs = dict(kwargs)
    for bad in ("noise", "trajectories", "decimate", "seed", "substeps"):
        if bad in kwargs:
            raise InvalidParameterError(f"monte_carlo does not take {bad!r}")
    sigma2 = kwargs.pop("sigma2", None)
    theta0 = kwargs.pop("theta0", None)
    ref, ld = kwargs.pop("r", None), kwargs.pop("load", None)
    mc = _max_cond(kwargs.pop("max_cond", None))
    unknown = set(kwargs) - set(FIELDS)
    if unknown:
        raise TypeError(f"monte_carlo() got unexpected keyword arguments {sorted(unknown)}")
    cfg = _config(config, given(kwargs), plant)
    pd, S, p = _plant_arg(plant, cfg.Ts, sigma2)
    th0 = _theta0(theta0, p, cfg)
    N = _index("N", N)
    win = _window(window, N)
    seed_list = _seed_values(seeds)
    if threads is not None:
        threads = _index("threads", threads)
    runs: _core._Runs = {"plant": pd, "config": cfg, "theta0": th0, "max_cond": mc, "n": N, "sigma": S,
                         "window": win, "r": _channels("r", ref, N, p), "load": _channels("load", ld, N, p)}
    r = _core.monte_carlo(runs, seed_list, threads)
    da = np.asarray(r["diverged_at"], dtype=np.int64)
    return MonteCarloResult(
        # int64, or uint64 when a seed is 2**63 or above (as lqgltr.monte_carlo)
        seeds=np.asarray(seed_list, dtype=np.int64 if max(seed_list) < 2**63 else np.uint64),
        var=r["var"], ms=r["ms"], ms_u=r["ms_u"],
        safeguards=dict(r["safeguards"]), diverged=da > 0, diverged_at=da, window=win, N=N, p=p,
        seed_safeguards={k: np.asarray(v, dtype=np.uint64) for k, v in r["seed_safeguards"].items()}, config=cfg)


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
