"""The results of the adaptive loop for every plant size: :class:`SimulationResult` of
:func:`lqgltr.simulate` and :class:`MonteCarloResult` of :func:`lqgltr.monte_carlo`.

One type per concept: a single-channel run keeps 1-D ``y``, ``u`` and scalar statistics;
a ``p × p`` run (``p > 1``, ``docs/mimo.md``) has ``(K, p)`` trajectories, ``(d, p)``
estimates and statistics per channel.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import TYPE_CHECKING, Any, Optional, Union, cast

import numpy as np

from . import _core
from .armax import ARMAX
from .config import LoopConfig
from .switches import SwitchMeasures

if TYPE_CHECKING:  # pandas is imported by to_pandas: `import lqgltr` stays light
    import pandas as pd

__all__ = ["MonteCarloResult", "SimulationResult"]

#: A statistic of one run: a float for one channel, a ``(p,)`` array for ``p`` channels.
Statistic = Union[float, np.ndarray]


def _head(name: str, p: int, safeguards: dict) -> tuple[str, str]:
    """The start of a result's ``repr`` (``"SimulationResult(p=2, "``) and its safeguards
    that acted."""
    events = {k: v for k, v in safeguards.items() if v}
    return f"{name}({'' if p == 1 else f'p={p}, '}", f"safeguards={events or 'none'})"


def _timebase(config: Optional[LoopConfig]) -> str:
    """The formulation and sampling period for a ``repr``: ``"delta form, Ts=0.5, "``."""
    return "" if config is None else f"{config.form} form, Ts={config.Ts:g}, "


def _shown(v: Any) -> str:
    """A statistic for a ``repr``: ``0.1`` or ``[0.1, 0.2]``."""
    a = np.asarray(v, dtype=float)
    return f"{float(a):.6g}" if a.ndim == 0 else "[" + ", ".join(f"{x:.6g}" for x in a.ravel()) + "]"


def parameter_names(config: Optional[LoopConfig], p: int, d: int) -> list[str]:
    """The names of the ``d`` estimated parameters of one channel's column of ``θ̂``, as
    :meth:`SimulationResult.to_pandas` names its columns: ``a1 … an, b1 … bn, c1 … c_nc``
    in shift form, ``alpha1 …, beta1 …, gamma1 …`` in the delta parametrisation (42)
    (which the continuous formulation estimates too), then ``d`` for the offset term.
    For ``p`` channels each lag is a ``p``-block: ``a1_0 … a1_{p-1}`` is row ``i`` of
    ``A1`` in the column of output ``i``. ``theta0 … theta{d-1}`` when ``config`` does not
    describe ``d`` parameters (a result built by hand)."""
    if config is not None:
        a, b, c = ("a", "b", "c") if config.form == "shift" else ("alpha", "beta", "gamma")
        n, nc = config.order, config.nc
        names = [f"{x}{k}" + ("" if p == 1 else f"_{m}")
                 for x, lags in ((a, n), (b, n), (c, nc)) for k in range(1, lags + 1) for m in range(p)]
        if config.offset:
            names.append("d")
        if len(names) == d:
            return names
    return [f"theta{j}" for j in range(d)]


def _set_point_at(r: Any, t: np.ndarray, constant_ndim: int) -> Optional[np.ndarray]:
    """The set point at the recorded samples ``t`` (1-based), as the core was given it:
    ``None`` for none or a constant 0 (the regulator); a constant (of ``constant_ndim``
    dimensions: 0 for one channel's number, 1 for ``p`` values) repeated; the ``N``
    samples (``(N,)`` or ``(N, p)``) at ``t``."""
    if r is None:
        return None
    v = np.asarray(r, dtype=float)
    if v.ndim == constant_ndim:
        if not np.any(v):
            return None
        return np.array(np.broadcast_to(v, (t.size,) + v.shape))
    return np.array(v[np.asarray(t, dtype=np.int64) - 1])


@dataclass(frozen=True)
class SimulationResult:
    """Outcome of :func:`lqgltr.simulate`, for one channel or ``p``.

    Attributes
    ----------
    t : (K,) ndarray of int
        1-based sample index of each recorded sample (``K = 0`` without trajectories).
    y, u : (K,) ndarray, or (K, p) for p > 1
        Output and applied control at the recorded samples.
    r : (K,) ndarray, or (K, p) for p > 1, or None
        The set point at the recorded samples; ``None`` for the regulator (no set
        point, or a constant 0).
    theta : (K, n_params) ndarray, or (K, d, p) for p > 1
        Estimate after the update at each recorded sample, ordered
        ``a1..an, b1..bn, c1..c_nc`` (delta form: ``α, β`` of (42) and the ``c``
        counterpart; ``p`` channels: ``Θ``, column ``i`` the model of output ``i``,
        ``docs/mimo.md``).
    var : float, or (p,) ndarray
        Variance of ``y`` over ``window`` (``t`` 1-based, inclusive); with a set point,
        of the tracking error ``y − r``.
    mean : float, or (p,) ndarray
        Mean of ``y`` (``y − r`` with a set point) over ``window``.
    ms, ms_u : float, or (p,) ndarray
        Mean square of ``y`` (``y − r`` with a set point) and of ``u`` over the whole
        run.
    safeguards : dict
        How often each safeguard acted (see :mod:`lqgltr.adaptive`).
    theta_final : (n_params,) ndarray, or (d, p)
    control_gain : (n,) ndarray, or (p, n p)
        Final ``Kc`` (``u = Kc x̂``).
    filter_gain : (n,) ndarray, or (n p, p)
        Final predictor gain ``kp`` (shift), ``kpδ`` (delta) or ``Kf`` of (36) (continuous).
    window : tuple
    N : int
    config : LoopConfig
        The run's configuration.
    p : int
        The number of channels.
    max_cond : float or None
        The bound on ``cond(HĜ)`` of a ``p × p`` run (``None`` for one channel).
    plant_theta : (K, n_params) ndarray, or (K, d, p), or None
        A :class:`~lqgltr.PlantSchedule` plant: its true coefficients at the recorded
        samples, in the layout of a shift-form ``theta`` of the plant's orders
        (:meth:`lqgltr.PlantSchedule.theta_at`); ``None`` for a fixed plant.
    events : pandas.DataFrame
        One row per safeguard firing and alarm (:mod:`lqgltr.telemetry`).
    event_counts : pandas.DataFrame
        Events per kind in the warm-up and after it.
    events_dropped : int
        Events beyond ``max_events``, counted in ``safeguards`` but not kept.
    telemetry : pandas.DataFrame or None
        The margins of the frozen loop over time, of a run with ``telemetry=k``.
    """

    t: np.ndarray
    y: np.ndarray
    u: np.ndarray
    theta: np.ndarray
    var: Statistic
    ms: Statistic
    ms_u: Statistic
    safeguards: dict
    theta_final: np.ndarray
    control_gain: np.ndarray
    filter_gain: np.ndarray
    window: tuple
    N: int
    config: LoopConfig = field(repr=False)
    mean: Statistic = float("nan")
    p: int = 1
    max_cond: Optional[float] = None
    r: Optional[np.ndarray] = None
    plant_theta: Optional[np.ndarray] = None
    events_dropped: int = 0
    # the core's event columns, telemetry arrays and the true plant (for the margins)
    _events: Optional[dict] = field(default=None, repr=False, compare=False)
    _telemetry: Optional[dict] = field(default=None, repr=False, compare=False)
    _plant: Any = field(default=None, repr=False, compare=False)

    @cached_property
    def events(self) -> pd.DataFrame:
        """Every safeguard firing and alarm of the run, in order (up to ``max_events``):
        columns ``t`` (1-based sample), ``time`` (seconds), ``kind`` (the safeguard
        count's name, or ``burst`` / ``covariance_windup``), ``value`` (what triggered
        it, :mod:`lqgltr.telemetry`) and ``warmup`` (``t ≤ warmup``).

        Examples
        --------
        >>> import lqgltr
        >>> from lqgltr.paper import paper_plant
        >>> r = lqgltr.simulate(paper_plant(0.5), form="shift", N=600, u_max=0.5)
        >>> int((r.events["kind"] == "saturated").sum()) == r.safeguards["saturated"]
        True
        """
        from .telemetry import events_frame

        raw = self._events if self._events is not None else {"t": [], "kind": [], "value": []}
        return events_frame(raw, float(cast(float, self.config.Ts)), self.config.warmup)

    @property
    def event_counts(self) -> pd.DataFrame:
        """Events per kind (every kind, one row each): columns ``warmup``, ``after`` (the
        warm-up's and the rest's) and ``total``; the safeguard rows' totals are
        ``safeguards`` unless ``events_dropped > 0``."""
        from .telemetry import event_counts

        return event_counts(self.events)

    @cached_property
    def telemetry(self) -> Optional[pd.DataFrame]:
        """The frozen loop every ``k`` samples of a run with ``telemetry=k`` (``None``
        otherwise; computed on first access, a progress bar on a terminal).

        Columns: ``t``, ``time``, ``has_design`` (without a design ``u = 0`` and the
        margins are NaN); the margins of the current compensator with the true plant —
        ``stable`` (the closed loop), ``gain_margin_db``, ``phase_margin`` (degrees; the
        worst channel's for ``p > 1``), ``disk_margin`` (``α``; the multiloop ``α`` for
        ``p > 1``) — and the same with the design's model (``model_…``, what the
        controller believes); ``recovery_error``, ``max_ω σ̄(G·K − Φ)`` of the design's
        model against its filter loop (the continuous design's own, in ``s``, in the
        continuous formulation); ``trace_P``, ``cond_P`` of the
        estimator's covariance; ``excitation``, ``λmin(P⁻¹)`` per sample of the
        estimator's memory ``min(t, 1/(1 − λ))``; ``eps``, ``‖ε[t]‖``
        (:mod:`lqgltr.telemetry`). A run of the hybrid simulation has the margins of the
        continuous loop it runs: the continuous plant with the continuous compensator.
        """
        if self._telemetry is None:
            return None
        from .telemetry import telemetry_frame

        return telemetry_frame(self._telemetry, self._plant, float(cast(float, self.config.Ts)),
                               hybrid=self.config.continuous_impl == "hybrid")

    def to_pandas(self) -> pd.DataFrame:
        """The recorded trajectories as a tidy :class:`pandas.DataFrame`, one row per
        recorded sample (per sample and channel for ``p > 1``).

        Columns: ``t`` (the 1-based sample index, as the attribute ``t``), ``time``
        (``t · Ts``, in seconds), ``channel`` (``p > 1`` only: ``0 … p-1``, the column of
        ``y`` and ``u``), ``y``, ``u``, ``r`` (with a set point only), then the estimate
        after the update at that sample, one column per parameter (``a1``, ``a2``,
        ``b1``, …; see :func:`lqgltr.results.parameter_names`). Without trajectories
        (``trajectories=False``) the frame has these columns and no rows.

        Examples
        --------
        >>> import lqgltr
        >>> from lqgltr.paper import paper_plant
        >>> df = lqgltr.simulate(paper_plant(0.5), form="shift", N=300).to_pandas()
        >>> list(df.columns)
        ['t', 'time', 'y', 'u', 'a1', 'a2', 'b1', 'b2']
        >>> float(df["time"].iloc[-1])
        150.0
        """
        import pandas as pd

        p = self.p
        t = np.asarray(self.t, dtype=np.int64)
        K = t.size
        time = t * float(cast(float, self.config.Ts))
        theta = np.asarray(self.theta, dtype=float)
        d = theta.shape[1] if theta.ndim >= 2 else 0  # (K, d), or (K, d, p)
        cols: dict[str, Any] = {}
        if p == 1:
            cols["t"], cols["time"] = t, time
            theta = theta.reshape(K, d)
        else:  # long format: (t, channel) pairs, channels fastest, as y[k, i] is stored
            cols["t"], cols["time"], cols["channel"] = np.repeat(t, p), np.repeat(time, p), np.tile(np.arange(p), K)
            theta = np.transpose(theta.reshape(K, d, p), (0, 2, 1)).reshape(K * p, d)
        for name, v in (("y", self.y), ("u", self.u), ("r", self.r)):
            if v is not None:
                cols[name] = np.asarray(v, dtype=float).reshape(-1)
        for j, name in enumerate(parameter_names(self.config, p, theta.shape[1])):
            cols[name] = theta[:, j]
        return pd.DataFrame(cols)

    def model(self, sigma2: Any = 0.1) -> Any:
        """The final estimate as a shift-form model (a delta estimate, also the
        continuous form's, mapped back by (42) as the estimator does), with the run's
        dead time as its ``delay``; the offset term, if any, is not part of it.

        Parameters
        ----------
        sigma2 : float, or (p, p) array_like for p > 1
            Innovation variance (the covariance ``Σe`` for ``p`` channels; a scalar
            ``σ²`` is ``σ² I``).

        Returns
        -------
        lqgltr.ARMAX, or lqgltr.mimo.MimoARMAX for a run of the ``p × p`` loop (``p > 1``,
        or a ``p = 1`` plant given as a ``MimoARMAX``)
        """
        c = self.config
        n, nc = c.order, c.nc
        if np.ndim(self.theta_final) == 1:  # a single-channel run
            th = np.asarray(self.theta_final, dtype=float)
            a, b, cc = th[:n], th[n:2 * n], th[2 * n:2 * n + nc]
            if c.form != "shift":
                a, b, cc = _core.delta_to_shift(a, b, cc, cast(float, c.Ts))
            return ARMAX(a, b, cc, sigma2, Ts=c.Ts, delay=c.delay or 0)
        from ._mimo_model import MimoARMAX, _split_theta

        p = self.p
        A, B, C = _split_theta(self.theta_final, p, n, n, nc)
        if c.form != "shift":
            fa, fb, fc = _core.mimo_delta_to_shift(A.ravel().tolist(), B.ravel().tolist(), C.ravel().tolist(), p,
                                                   cast(float, c.Ts))
            A, B, C = (np.asarray(v, dtype=float).reshape(k, p, p) for v, k in ((fa, n), (fb, n), (fc, nc)))
        return MimoARMAX(A, B, C if nc else None, Sigma=sigma2, Ts=c.Ts, delay=c.delay or 0)

    def __repr__(self) -> str:
        # what the result holds, not its arrays (`y`, `u`, `theta` are attributes)
        head, tail = _head("SimulationResult", self.p, self.safeguards)
        of = "" if self.r is None else " of y - r"
        return (f"{head}N={self.N}, {_timebase(self.config)}recorded={self.t.size} samples, "
                f"window={tuple(self.window)}, var{of}={_shown(self.var)}, ms={_shown(self.ms)}, "
                f"ms_u={_shown(self.ms_u)}, {tail}")


@dataclass(frozen=True)
class MonteCarloResult:
    """Outcome of :func:`lqgltr.monte_carlo`: per-seed arrays in the order of ``seeds``
    (one column per channel for ``p > 1``).

    Attributes
    ----------
    seeds : (S,) ndarray of int
        ``int64`` (``uint64`` when a seed is ``2**63`` or above).
    var : (S,) ndarray, or (S, p)
        Variance of ``y`` (``y − r`` with a set point) over ``window`` for each seed.
    ms : (S,) ndarray, or (S, p)
        Mean square of ``y`` (``y − r``) over the whole run for each seed.
    ms_u : (S,) ndarray, or (S, p)
        Mean square of ``u`` over the whole run.
    safeguards : dict
        Safeguard counts summed over the seeds.
    diverged : (S,) ndarray of bool
        Runs stopped because ``|y|`` or ``|u|`` exceeded 1e100; their ``var``, ``ms``, ``ms_u``
        are ``+inf`` (never NaN).
    diverged_at : (S,) ndarray of int
        The sample at which each diverged run stopped (0 for the others).
    seed_safeguards : dict
        Safeguard counts per seed: name → ``(S,)`` ndarray of uint64 (the names of
        ``safeguards``, which is their sum).
    config : LoopConfig
        The configuration of every run (``None`` only for a result built by hand).
    p : int
        The number of channels.
    min_disk_margin : (S,) ndarray, optional
        With ``monte_carlo(..., telemetry=k)``: each run's smallest disk margin ``α`` of
        the true plant with the controller's compensator after the warm-up (the
        multiloop ``α`` for ``p > 1``; NaN for a run without a design after the
        warm-up); ``None`` otherwise.
    share_below_margin : (S,) ndarray, optional
        The share of each run's telemetry rows after the warm-up with
        ``α < margin_threshold``.
    margin_threshold : float, optional
        The threshold of ``share_below_margin``.
    peak_after_switch, recovery_time, b1_error : (S, K) ndarray, optional
        With ``monte_carlo(..., switch_measures=...)`` on a plant that switches ``K``
        times: for each seed and switch, the largest ``|y − r|`` after it, the samples
        until the loop stays within the band of the minimum variance (the end of the
        last window out of it; NaN: the segment ends out of it) and the
        relative error of the estimated ``B1`` at the end of its segment
        (:mod:`lqgltr.switches`); ``None`` otherwise. A run that diverges has
        ``peak_after_switch = inf`` in the segment of the divergence and NaN for the
        rest of it and for every later segment.
    switch_measures : lqgltr.SwitchMeasures, optional
        Their settings.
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
    config: Optional[LoopConfig] = field(default=None, repr=False)
    p: int = 1
    min_disk_margin: Optional[np.ndarray] = field(default=None, repr=False)
    share_below_margin: Optional[np.ndarray] = field(default=None, repr=False)
    margin_threshold: Optional[float] = None
    peak_after_switch: Optional[np.ndarray] = field(default=None, repr=False)
    recovery_time: Optional[np.ndarray] = field(default=None, repr=False)
    b1_error: Optional[np.ndarray] = field(default=None, repr=False)
    switch_measures: Optional[SwitchMeasures] = None

    def to_pandas(self) -> pd.DataFrame:
        """The runs as a tidy :class:`pandas.DataFrame`, one row per seed (per seed and
        channel for ``p > 1``), with the columns of :func:`lqgltr.sweep`'s table: ``seed``,
        ``channel`` (``p > 1`` only: ``0 … p-1``, the column of ``var``), ``var``, ``ms``,
        ``ms_u``, ``diverged`` (bool), ``diverged_at`` (Int64: the sample at which the
        run diverged, missing otherwise), then one int64 column per safeguard counter
        (``seed_safeguards``; counted per run, the same on every row of a run),
        with telemetry ``min_disk_margin`` and ``share_below_margin``, and with the
        switch measures ``peak_after_switch`` (the largest over the switches),
        ``recovery_time`` (the longest; ``+inf`` if a switch never recovered) and
        ``b1_error`` (at the end of the run), each ``+inf`` for a diverged run.

        Examples
        --------
        >>> import lqgltr
        >>> from lqgltr.paper import paper_plant
        >>> df = lqgltr.monte_carlo(paper_plant(0.5), seeds=20, N=300).to_pandas()
        >>> df.shape, list(df.columns[:6])
        ((20, 18), ['seed', 'var', 'ms', 'ms_u', 'diverged', 'diverged_at'])
        """
        import pandas as pd

        p = self.p
        S = len(self.seeds)
        per_run = (lambda v: np.asarray(v)) if p == 1 else (lambda v: np.repeat(np.asarray(v), p))  # noqa: E731
        cols: dict[str, Any] = {"seed": per_run(self.seeds)}
        if p > 1:
            cols["channel"] = np.tile(np.arange(p), S)
        for name in ("var", "ms", "ms_u"):
            cols[name] = np.asarray(getattr(self, name), dtype=float).reshape(-1)
        cols["diverged"] = per_run(np.asarray(self.diverged, dtype=bool))
        at = per_run(np.asarray(self.diverged_at, dtype=np.int64))
        cols["diverged_at"] = pd.arrays.IntegerArray(at, at == 0)
        for name, counts in self.seed_safeguards.items():
            cols[name] = per_run(np.asarray(counts, dtype=np.int64))
        for name in ("min_disk_margin", "share_below_margin"):
            v = getattr(self, name)
            if v is not None:
                cols[name] = per_run(np.asarray(v, dtype=float))
        cols.update({name: per_run(v) for name, v in self._switch_summary().items()})
        return pd.DataFrame(cols)

    def _switch_summary(self) -> dict[str, np.ndarray]:
        """Each run's switch measures in one number each (``{}`` without them): the
        largest peak, the longest recovery (``+inf`` if a switch never recovered) and
        the last ``b1_error``; all three ``+inf`` for a run that diverged, as its ``var``
        is. The columns of :meth:`to_pandas` and :func:`lqgltr.sweep`."""
        if self.peak_after_switch is None or self.recovery_time is None or self.b1_error is None:
            return {}
        diverged = np.asarray(self.diverged, dtype=bool)
        rec = np.asarray(self.recovery_time, dtype=float)
        peak = np.max(np.nan_to_num(np.asarray(self.peak_after_switch, dtype=float), nan=-np.inf), axis=1)
        longest = np.where(np.isnan(rec).any(axis=1), np.inf, np.max(rec, axis=1))
        last_b1 = np.asarray(self.b1_error, dtype=float)[:, -1]
        return {"peak_after_switch": np.where(diverged, np.inf, peak),
                "recovery_time": np.where(diverged, np.inf, longest),
                "b1_error": np.where(diverged, np.inf, last_b1)}

    def __repr__(self) -> str:
        head, tail = _head("MonteCarloResult", self.p, self.safeguards)
        return (f"{head}{len(self.seeds)} seeds, N={self.N}, {_timebase(self.config)}window={tuple(self.window)}, "
                f"var median {_shown(self.var_median)} (IQR {_shown(self.var_iqr)}), "
                f"{int(np.count_nonzero(self.diverged))} diverged, {self._margins_repr()}{tail}")

    def _margins_repr(self) -> str:
        if self.min_disk_margin is None or self.share_below_margin is None or self.margin_threshold is None:
            return ""
        lo = np.asarray(self.min_disk_margin, dtype=float)
        if not np.isfinite(lo).any():
            return "no disk margins after the warm-up, "
        return (f"min disk margin median {np.nanmedian(lo):.3g}, "
                f"share below {self.margin_threshold:g} mean {np.nanmean(self.share_below_margin):.3g}, ")

    @staticmethod
    def _percentile(xs: np.ndarray, p: float) -> float:
        # numpy's linear interpolation, but +inf (a diverged run) between two +inf
        # neighbours is +inf, never inf - inf = NaN
        pos = p / 100.0 * (xs.size - 1)
        lo = int(np.floor(pos))
        hi = min(lo + 1, xs.size - 1)
        a, b = float(xs[lo]), float(xs[hi])
        if pos == lo or a == b:
            return a
        if np.isinf(b):
            return float("inf")
        return a + (b - a) * (pos - lo)

    @classmethod
    def _summary_1d(cls, x: np.ndarray) -> tuple[float, float]:
        xs = np.sort(np.asarray(x, dtype=float))
        if xs.size == 0:
            return float("nan"), float("nan")
        q1, med, q3 = (cls._percentile(xs, p) for p in (25, 50, 75))
        iqr = float("inf") if np.isinf(q3) else q3 - q1
        return float(med), float(iqr)

    @classmethod
    def _summary(cls, x: np.ndarray) -> tuple[Statistic, Statistic]:
        """(median, IQR) with numpy's default (linear) percentiles, per channel for a
        ``(S, p)`` array; diverged runs count as +inf, so the median is +inf when the
        middle runs diverged and the IQR is +inf when the upper quartile did (never NaN)."""
        x = np.asarray(x, dtype=float)
        if x.ndim == 1:
            return cls._summary_1d(x)
        per = [cls._summary_1d(x[:, i]) for i in range(x.shape[1])]
        return np.array([m for m, _ in per]), np.array([q for _, q in per])

    @property
    def var_median(self) -> Statistic:
        """Median of ``var`` over the seeds (``+inf`` when more than half diverged); per
        channel for ``p > 1``."""
        return self._summary(self.var)[0]

    @property
    def var_iqr(self) -> Statistic:
        """Interquartile range of ``var`` over the seeds (per channel for ``p > 1``)."""
        return self._summary(self.var)[1]

    @property
    def ms_median(self) -> Statistic:
        """Median of ``ms`` over the seeds (per channel for ``p > 1``)."""
        return self._summary(self.ms)[0]

    @property
    def ms_iqr(self) -> Statistic:
        """Interquartile range of ``ms`` over the seeds (per channel for ``p > 1``)."""
        return self._summary(self.ms)[1]
