"""The adaptive loop's configuration as one typed value, :class:`LoopConfig`.

Every setting of the certainty-equivalence loop (paper section 6;
``docs/conventions.md``, "The adaptive loop (section 6): one sample") in one frozen
dataclass.  Its defaults are the Rust core's (``Config::new``, read once through
``_core.loop_defaults``): nothing in Python restates them.  :data:`DEFAULTS` is the
default configuration. :func:`lqgltr.simulate`, :func:`lqgltr.monte_carlo`,
:func:`lqgltr.sweep` and the controllers take a configuration as ``config``; a setting
given as a keyword as well replaces the config's field (``merged``), and a setting
not given is marked by its default, ``UNSET`` (shown as the field's default).

Layers: ``LoopConfig.__post_init__`` only converts (integers through
``operator.index``, real numbers to ``float``, ``theta0`` to a tuple) and names the
arguments; what the values mean (``Ts > 0``, ``forgetting`` in ``(0, 1]``, NaN, the
length of ``theta0``, ...) is checked once, by the core (``_core.check_config``), so a
bad configuration raises its typed error (:mod:`lqgltr.errors`) at construction,
before anything runs.

The small conversion helpers here are shared by :mod:`lqgltr.adaptive` and
:mod:`lqgltr.estimation`: they turn what a user passes into the types the core takes
and leave every check of meaning to the core.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, fields
from types import SimpleNamespace
from typing import Any, Mapping, Optional, Sequence, Union

import numpy as np

from . import _core
from ._validate import _index, _real, _real_array
from .errors import InvalidParameterError
from .timebase import TimeBase, _resolve_ts

__all__ = ["LoopConfig", "DEFAULTS"]

# ---------------------------------------------------------------- the configuration

_CORE = _core.loop_defaults()


@dataclass(frozen=True)
class LoopConfig:
    """Everything that defines the adaptive controller (paper section 6).

    Parameters
    ----------
    form : {"shift", "delta", "continuous"} or lqgltr.TimeBase
        Formulation of estimator and design (sections 3-6). A :class:`~lqgltr.TimeBase`
        gives its ``kind`` and, if it has one, its ``Ts``.
    Ts : float, optional
        Sampling period ``> 0``; default the time base's, else ``DEFAULTS.Ts``.
    order : int
        Model order ``n`` (``na = nb = n``), ``1 … 64``; ``(order + delay) × p`` at most 64.
    nc : int
        Order of the estimated noise polynomial ``C`` (0: ARX), at most ``order``.
    method : {"rls", "rplr", "rpem"}
        Estimator; RPLR/RPEM for ARMAX models (``nc > 0``).
    rho : float, optional
        Control weight ``≥ 0``; ``None``: the form's default (0, cheap control (12)/(24),
        for shift and delta; 0.001 for continuous, which needs ``rho > 0``).
    mu : float
        Measurement-noise intensity ``> 0`` of the continuous filter CARE (35).
    forgetting : float
        Forgetting factor in ``(0, 1]``; with ``variable_forgetting`` the lower bound of
        the variable factor.
    variable_forgetting : float
        ``Σ0 ≥ 0``, the information constant of variable forgetting (Fortescue,
        Kershenbaum and Ydstie): at each sample the estimator forgets by
        ``λ(t) = max(forgetting, 1 − ‖ε‖²/(p Σ0 (1 + ψᵀPψ)))``, ``ε`` the prediction
        error, so that it forgets what the data bring in: little while they carry
        nothing new (no covariance wind-up in a quiet stretch), much when the plant
        changes. ``Σ0 = σ0² N0`` keeps about ``N0`` samples' worth of a noise of variance
        ``σ0²``. ``0`` (default): the constant ``forgetting``. Needs ``forgetting < 1``
        (``docs/time_varying.md``).
    P0 : float
        Initial covariance ``P0 I``, ``P0 > 0``.
    theta0 : sequence of float, optional
        Initial estimate (``2*order + nc`` values, one more with ``offset``, in the
        estimator's parametrisation); ``None``: zeros. Stored as a tuple.
    estimate : bool
        ``False`` keeps ``θ̂ = theta0``: the non-adaptive controller.
    hg_min : float
        Threshold ``≥ 0`` of the ``|HĜ|`` safeguard (shift units).
    nmp_rho : float
        Control weight ``≥ 0`` of the LQ fallback for estimated zeros outside the
        stability region (``0``: hold the last design).
    ringing_limit : float
        Shift and delta, ``0 ≤ ringing_limit ≤ 1``: cheap control cancels an estimated
        zero only inside the disc whose diameter is ``[-ringing_limit, 1]`` on the real
        axis of the z-plane (delta: of ``z = 1 + Ts γ``). A stable zero outside it —
        poorly damped, near ``z = -1``, as the sampling zero of a fast-sampled plant —
        is treated as an unstable one: the LQ gain of ``nmp_rho``, counted in
        ``ringing_zero`` (``docs/noise.md``). ``1``: every stable zero is cancelled.
    u_max : float, optional
        Control saturation ``> 0``.
    warmup : int
        Samples of probing input ``N(0, excitation²)`` before the controller acts.
    excitation : float
        Standard deviation ``≥ 0`` of the probing input.
    continuous_impl : {"zoh-direct", "zoh", "hybrid"}
        How the continuous compensator (31) runs (see :func:`lqgltr.simulate`);
        ``"hybrid"`` only with ``form="continuous"``.
    controller : {"filter", "predictor"}
        The control law of the shift and delta formulations: ``u = Kc x̂[t|t]``, the
        filter-based controller (11)/(20) (default), or ``u = Kc x̂[t|t-1]``, the
        predictor-based controller (16). The continuous formulation refuses
        ``"predictor"`` (its compensator (31) has one observer).
    offset : bool
        Estimate a constant offset ``d`` in the model, ``A(q⁻¹) y = B(q⁻¹) u + d + e``
        (the last entry of ``θ̂``), so that a constant load or output disturbance leaves
        no steady-state error (``docs/tracking.md``).
    delay : int, optional
        Known dead time ``d ≥ 0`` of the plant in samples beyond the one of (37),
        ``A(q⁻¹) y[t] = q⁻ᵈ B(q⁻¹) u[t] + C(q⁻¹) e[t]``: the estimator regresses on
        ``u[t-d-1] …``, the designs run on the model with its ``d`` delay states (order
        ``order + delay``), and cheap control makes the ``(d+1)``-step-ahead prediction
        zero (``docs/dead_time.md``). ``None`` (default): the plant's
        :attr:`~lqgltr.ARMAX.delay` in a run on a plant that carries one, else 0.
    directional_forgetting : bool
        Directional forgetting (Kulhavý): ``forgetting`` applies to the information
        along the regressor ``ψ`` only, ``P⁻¹ ← P⁻¹ − (1 − λ) ψψᵀ/(ψᵀPψ)`` before each
        update, so that directions the data do not excite keep their information and
        ``P`` does not wind up under excitation in few directions. A regressor that fades
        to zero (a loop at rest without noise) still winds ``P`` up along its direction,
        up to ``max_trace``. Needs ``forgetting < 1``; excludes ``variable_forgetting``
        (``docs/time_varying.md``).
    covariance_reset : float
        Covariance resetting: ``P`` is reset to ``P0 I`` after an update that leaves
        ``tr P`` below this value, so that the gain stays alive without forgetting;
        ``0`` (default): off. Must be below ``tr P0``. (A stand-alone
        ``lqgltr.Estimator`` counts its resets in ``n_resets``; the loop does not report
        them.)
    max_trace : float, optional
        The bound ``> 0`` on ``tr P`` that every forgetting scheme keeps (the factor is
        raised towards 1 as ``tr P`` reaches it); ``None`` (default): ``1e4 tr P0``.

    Raises
    ------
    InvalidParameterError, NonFiniteError, ShapeError
        At construction, for any value that does not convert or that the core refuses.

    Examples
    --------
    >>> import lqgltr
    >>> cfg = lqgltr.LoopConfig(form=lqgltr.TimeBase.delta(0.5), order=2)
    >>> cfg.form, cfg.Ts, cfg.rho
    ('delta', 0.5, 0.0)
    """

    form: Union[str, TimeBase] = _CORE["form"]
    Ts: Optional[float] = None
    order: int = _CORE["order"]
    nc: int = _CORE["nc"]
    method: str = _CORE["method"]
    rho: Optional[float] = None
    mu: float = _CORE["mu"]
    forgetting: float = _CORE["forgetting"]
    variable_forgetting: float = _CORE["variable_forgetting"]
    P0: float = _CORE["P0"]
    theta0: Optional[Sequence[float]] = _CORE["theta0"]  # stored as a tuple
    estimate: bool = _CORE["estimate"]
    hg_min: float = _CORE["hg_min"]
    nmp_rho: float = _CORE["nmp_rho"]
    ringing_limit: float = _CORE["ringing_limit"]
    u_max: Optional[float] = _CORE["u_max"]
    warmup: int = _CORE["warmup"]
    excitation: float = _CORE["excitation"]
    continuous_impl: str = _CORE["continuous_impl"]
    controller: str = _CORE["controller"]
    offset: bool = _CORE["offset"]
    delay: Optional[int] = _CORE["delay"]
    directional_forgetting: bool = _CORE["directional_forgetting"]
    covariance_reset: float = _CORE["covariance_reset"]
    max_trace: Optional[float] = _CORE["max_trace"]

    def __post_init__(self) -> None:
        put = lambda name, value: object.__setattr__(self, name, value)  # noqa: E731 (frozen)
        form, Ts = self.form, self.Ts
        if not isinstance(form, str) and hasattr(form, "kind"):  # a TimeBase
            tb_ts = getattr(form, "Ts", None)
            if tb_ts is not None:
                if Ts is not None and _real("Ts", Ts) != float(tb_ts):
                    raise InvalidParameterError(f"Ts = {Ts} contradicts the time base's Ts = {tb_ts}")
                Ts = tb_ts
            form = form.kind
        if not isinstance(form, str):
            raise InvalidParameterError(
                f"form must be 'shift', 'delta', 'continuous' or an lqgltr.TimeBase, got {form!r}"
            )
        put("form", form)
        put("Ts", _CORE["Ts"] if Ts is None else _real("Ts", Ts))
        for name in ("order", "nc", "warmup"):
            put(name, _index(name, getattr(self, name)))
        if self.delay is not None:
            put("delay", _index("delay", self.delay))
        # the form's own default (the core's, for this form): a bad form raises here
        put("rho", _core.loop_defaults(form)["rho"] if self.rho is None else _real("rho", self.rho))
        for name in ("mu", "forgetting", "variable_forgetting", "P0", "hg_min", "nmp_rho", "ringing_limit",
                     "excitation", "covariance_reset"):
            put(name, _real(name, getattr(self, name)))
        for name in ("u_max", "max_trace"):
            value = getattr(self, name)
            put(name, None if value is None else _real(name, value))
        if self.theta0 is not None:
            put("theta0", tuple(_real_array("theta0", self.theta0, ndim=1).tolist()))
        put("estimate", bool(self.estimate))
        if not isinstance(self.offset, (bool, np.bool_)):
            raise InvalidParameterError(
                f"offset must be True or False, got {type(self.offset).__name__} {self.offset!r}"
            )
        put("offset", bool(self.offset))
        if not isinstance(self.directional_forgetting, (bool, np.bool_)):
            raise InvalidParameterError(
                "directional_forgetting must be True or False, got "
                f"{type(self.directional_forgetting).__name__} {self.directional_forgetting!r}"
            )
        put("directional_forgetting", bool(self.directional_forgetting))
        _core.check_config(self)  # the meaning of every value, checked once, in the core

    @property
    def n_params(self) -> int:
        """Number of estimated parameters, ``2*order + nc`` (one more with ``offset``)."""
        return 2 * self.order + self.nc + int(self.offset)

    def to_dict(self) -> dict:
        """The settings as a dict (keyword arguments of :func:`lqgltr.simulate`, which
        also takes the configuration itself, ``config=``)."""
        return {f.name: getattr(self, f.name) for f in fields(self)}

    def __getitem__(self, key: str) -> Any:
        """Read-only mapping access by field name, ``cfg["P0"]``."""
        if not isinstance(key, str) or key not in self.__dataclass_fields__:
            raise KeyError(key)
        return getattr(self, key)


#: The default configuration (the core's defaults; ``rho`` for the default form).
DEFAULTS = LoopConfig()


# ---------------------------------------------------------------- a config and keywords

#: The names of the loop's settings, the fields of :class:`LoopConfig`.
FIELDS = tuple(f.name for f in fields(LoopConfig))


class _Unset:
    """The default of a loop setting's keyword in :func:`lqgltr.simulate`,
    :func:`lqgltr.monte_carlo` and the controllers: not given, so the value is the
    ``config`` argument's, or the :class:`LoopConfig` default without one. It shows as
    that default in the signature."""

    __slots__ = ("value",)

    def __init__(self, value: Any) -> None:
        self.value = value

    def __repr__(self) -> str:
        return repr(self.value)


#: ``UNSET.<field>``: the default of that setting's keyword (not given), shown as the
#: field's default.
UNSET = SimpleNamespace(**{f.name: _Unset(f.default) for f in fields(LoopConfig)})


class _RequiredTs:
    """What the controllers' ``Ts`` shows in the signature when not given: it has no
    default (a time base or a ``config`` may carry it instead)."""

    __slots__ = ()

    def __repr__(self) -> str:
        return "<required>"


#: The controllers' ``Ts`` not given: shown as ``<required>``; a time base's ``Ts`` or a
#: ``config``'s takes its place, and without either :func:`controller_config` refuses the
#: controller (``Ts=None`` given is refused too).
UNSET_CONTROLLER_TS: Any = _Unset(_RequiredTs())


def shown(default: Any) -> Any:
    """The value a keyword's default stands for: an unset setting's field default, or
    the default itself."""
    return default.value if isinstance(default, _Unset) else default


def given(values: Mapping[str, Any]) -> dict:
    """The loop settings among ``values`` (a function's keywords) that the caller gave,
    in field order."""
    return {k: values[k] for k in FIELDS if k in values and not isinstance(values[k], _Unset)}


def merged(config: Any, settings: Mapping[str, Any]) -> LoopConfig:
    """``config`` with the ``settings`` given beside it replaced, checked as a new
    :class:`LoopConfig` (``dataclasses.replace``).

    Raises
    ------
    InvalidParameterError
        ``config`` is not a :class:`LoopConfig`.
    """
    if not isinstance(config, LoopConfig):
        raise InvalidParameterError(f"config must be an lqgltr.LoopConfig, got {type(config).__name__}")
    return dataclasses.replace(config, **settings) if settings else config


def run_config(config: Optional[LoopConfig], settings: Mapping[str, Any], plant_ts: Optional[float]) -> LoopConfig:
    """The configuration of a run on a plant of sampling period ``plant_ts``.

    Without ``config``: the ``settings`` given, ``Ts`` the one given, the time base's
    or the plant's, which must agree. With it: ``config`` with the ``settings``
    replaced (:func:`merged`), whose ``Ts`` must be the plant's.
    """
    if config is None:
        settings = dict(settings)
        form = settings.pop("form", DEFAULTS.form)
        return LoopConfig(form=form, Ts=_resolve_ts(settings.pop("Ts", None), form, plant_ts), **settings)
    cfg = merged(config, settings)
    _resolve_ts(cfg.Ts, cfg.form, plant_ts)
    return cfg


def controller_config(config: Optional[LoopConfig], settings: Mapping[str, Any]) -> LoopConfig:
    """The configuration of a controller (no plant): the ``settings`` given, replacing
    those of ``config`` if there is one (:func:`merged`); ``Ts`` not given is the time
    base's or the config's, and without either the controller is refused: a controller
    has no plant whose sampling period it could take, and no default is the right one.
    ``Ts=None`` given is refused."""
    if "Ts" in settings and settings["Ts"] is None:
        raise InvalidParameterError("Ts must be a real number, got None")
    if config is None and "Ts" not in settings and getattr(settings.get("form"), "Ts", None) is None:
        raise InvalidParameterError(
            "AdaptiveController needs the sampling period of the plant it controls, in seconds, and has no "
            "default: pass Ts=... (e.g. AdaptiveController(form='delta', Ts=0.5)), a time base "
            "form=lqgltr.TimeBase.delta(Ts), or config=lqgltr.LoopConfig(Ts=...)"
        )
    return LoopConfig(**settings) if config is None else merged(config, settings)
