"""How robust the adaptive loop is, sample by sample: safeguard events, alarms and the
margins of the frozen loop over time (``docs/robustness.md``).

* **Events.** Every firing of a safeguard (the counts of
  ``SimulationResult.safeguards``) is also an event: the 1-based sample
  ``t``, the ``kind`` (the count's name) and the value that triggered it —
  ``small_hg``: the number compared with ``hg_min`` (``|h ĝ|``, ``σ_min(HĜ)`` for
  ``p > 1``, or ``|B̂(1)|`` towards a set point; NaN when a model behind a dead time was
  not finite); ``unstable_zero`` / ``ringing_zero``:
  the largest modulus of the estimated zeros in the ``z``-plane (continuous
  formulation: the largest real part of the zeros of ``β̂(γ)``); ``saturated``: the
  largest ``|u_i|`` before clipping (NaN in the hybrid simulation); NaN for the others.
  ``SimulationResult.events`` has them all (up to
  ``max_events``), :attr:`AdaptiveController.events
  <lqgltr.AdaptiveController.events>` the last 64.
* **Alarms** (:class:`~lqgltr.telemetry.Alarms`), events too: ``burst`` when ``|y − ȳ|`` exceeds ``k σ``
  after the warm-up (``ȳ``, ``σ`` the running mean and standard deviation over the
  variance window so far), ``covariance_windup`` when ``tr P`` grows by a factor over
  its running geometric mean — forgetting with nothing to replace what is forgotten.
* **Telemetry** (``simulate(..., telemetry=k)``): every ``k`` samples, the design the
  controller holds, frozen — its model ``(F, G, H)`` and the linear compensator
  ``u = -K y`` it applies, in shift form — and the estimator's covariance. From them
  ``SimulationResult.telemetry`` computes the
  margins with the *true* plant and with the *estimated* model
  (:func:`lqgltr.loop_margins`), the recovery error ``max_ω σ̄(G·K − Φ)`` of the
  design's own model against its Kalman filter loop ``Φ = H (zI − F)⁻¹ Kp`` (14)/(19)
  (the continuous formulation: ``Φ = H (sI − Fc)⁻¹ Kf`` (36) of its continuous
  design, :func:`recovery_error`), ``tr P``, ``cond P``, the excitation and ``‖ε‖``.

The ``lqgltr`` logger (``logging.getLogger``) gets one warning per safeguard kind
that fired after the warm-up of a :func:`~lqgltr.simulate` run (rate-limited to one
line per kind and run), and from ``AdaptiveController.step`` a warning at the first firing of a kind after the
warm-up, then at most one per kind every 1 000 samples with the number of firings in
between; the package adds only a ``logging.NullHandler``, so nothing is printed
unless the application configures logging.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Callable, Optional, Union

import numpy as np

from . import _core
from .errors import InvalidParameterError
from .lti import DiscreteStateSpace

if TYPE_CHECKING:
    import pandas as pd

__all__ = ["Alarms", "EVENT_KINDS", "MARGIN_THRESHOLD"]

log = logging.getLogger("lqgltr")

#: The event kinds: the safeguard counts' names, then the alarms' (the core's list).
EVENT_KINDS: tuple[str, ...] = tuple(_core.EVENT_KINDS)

#: The matrices of a frozen loop's telemetry row (the last four for the continuous
#: formulation only).
_FROZEN = ("F", "G", "A", "B", "C", "D", "Kp", "Fc", "Gc", "Kc", "Kf", "fallback")

#: Default cap on the events a run keeps (the counts stay exact beyond it).
MAX_EVENTS = 100_000

#: ``margin_threshold`` of :func:`lqgltr.monte_carlo` when it is not given: a disk
#: margin ``α = 0.5`` guarantees gains in ``[0.6, 1.67]`` (± 4.4 dB) and ± 28° of phase.
MARGIN_THRESHOLD = 0.5

#: Most telemetry rows (seeds × rows per run) one :func:`lqgltr.monte_carlo` call may
#: record: each row's disk margin costs a few milliseconds of Python.
MAX_MARGIN_ROWS = 250_000


@dataclass(frozen=True)
class Alarms:
    """The alarms of a run, reported as events (``0`` turns one off).

    Parameters
    ----------
    burst : float
        After the warm-up, an event ``burst`` when ``|y_i − ȳ_i| > burst · σ_i`` in some
        channel, ``ȳ_i``, ``σ_i`` the running mean and standard deviation of ``y_i``
        (of ``y − r`` towards a set point) over the variance window so far (from its 30th
        sample on). One event per burst, with the largest ``|y_i − ȳ_i| / σ_i`` of its
        first sample; the burst ends when every channel is back within the bound.
    windup : float
        After the warm-up, an event ``covariance_windup`` when ``tr P`` exceeds
        ``windup`` times its running geometric mean ``exp(m)`` (value: the ratio), with
        ``m ← m + (ln tr P − m) / min(k, 10/(1 − λ))`` at the ``k``-th sample after the
        warm-up (the mean of all of them for ``λ = 1``) and the test made before the
        update; the episode ends when the ratio falls below ``√windup``. Must be above 1.
    """

    burst: float = 6.0
    windup: float = 100.0

    def __post_init__(self) -> None:
        for name in ("burst", "windup"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)) \
                    or not math.isfinite(float(v)) or float(v) < 0:
                raise InvalidParameterError(f"Alarms.{name} must be a finite number >= 0 (0: off), got {v!r}")
        if 0 < float(self.windup) <= 1:
            raise InvalidParameterError(f"Alarms.windup must be above 1 (or 0: off), got {self.windup!r}")


def _alarm_args(alarms: Union[bool, Alarms, None]) -> tuple[float, float]:
    """``(burst, windup)`` for the core: ``True`` the defaults, ``None``/``False`` off."""
    if alarms is None or alarms is False:
        return 0.0, 0.0
    if alarms is True:
        alarms = Alarms()
    if not isinstance(alarms, Alarms):
        raise InvalidParameterError(
            f"alarms must be True, False, None or an lqgltr.Alarms, got {type(alarms).__name__}")
    return float(alarms.burst), float(alarms.windup)


def _period(name: str, v: Any, *, allow_none: bool = True) -> int:
    """``telemetry`` (``None``: off) or ``max_events``: a positive int."""
    if v is None and allow_none:
        return 0
    if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or int(v) < 1:
        raise InvalidParameterError(f"{name} must be a positive int{' (or None: off)' if allow_none else ''}, "
                                    f"got {v!r}")
    return int(v)


def events_frame(raw: dict, Ts: float, warmup: int) -> pd.DataFrame:
    """The events of ``raw`` (``t``, ``kind``, ``value`` columns from the core) as a
    DataFrame with ``t``, ``time`` (seconds), ``kind`` (categorical), ``value`` and
    ``warmup`` (``t ≤ warmup``)."""
    import pandas as pd

    t = np.asarray(raw["t"], dtype=np.int64)
    return pd.DataFrame({
        "t": t,
        "time": t * float(Ts),
        "kind": pd.Categorical(list(raw["kind"]), categories=EVENT_KINDS),
        "value": np.asarray(raw["value"], dtype=float),
        "warmup": t <= int(warmup),
    })


def event_counts(events: pd.DataFrame) -> pd.DataFrame:
    """Events per kind, split into the warm-up and after it: columns ``warmup``,
    ``after``, ``total``, one row per kind (every kind, zeros included)."""
    import pandas as pd

    w = events.groupby("kind", observed=False)["warmup"]
    warm = w.sum().astype(np.int64)
    total = w.size().astype(np.int64)
    out = pd.DataFrame({"warmup": warm, "after": total - warm, "total": total})
    out.index = out.index.astype(str)
    out.index.name = "kind"
    return out


def log_events(events: pd.DataFrame, dropped: int) -> None:
    """One warning on the ``lqgltr`` logger per kind that fired after the warm-up."""
    if not log.isEnabledFor(logging.WARNING):
        return
    late = events[~events["warmup"]]
    for kind, g in late.groupby("kind", observed=True):
        log.warning("safeguard %s fired %d times after the warm-up (first at t = %d, last at t = %d)",
                    kind, len(g), int(g["t"].iloc[0]), int(g["t"].iloc[-1]))
    if dropped:
        log.warning("%d more events were counted but not kept (max_events)", dropped)


def _threshold(v: Any) -> float:
    """``margin_threshold``: a positive finite number."""
    if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)) or not (
            math.isfinite(float(v)) and float(v) > 0.0):
        raise InvalidParameterError(f"margin_threshold must be a positive finite disk margin, got {v!r}")
    return float(v)


def _plant_rows(plant: Any, Ts: float) -> Callable[[int], Any]:
    """``t ↦`` :func:`_loop_plant` ``(plant, Ts, t)``, converted once unless the plant
    changes with ``t`` (a :class:`~lqgltr.PlantSchedule`)."""
    from .schedule import PlantSchedule

    if isinstance(plant, PlantSchedule):
        return lambda t: _loop_plant(plant, Ts, t)
    fixed = _loop_plant(plant, Ts, 0)
    return lambda t: fixed


def margin_summary(raw: dict, plant: Any, Ts: float, warmup: int, threshold: float) -> tuple[float, float]:
    """``(min α, share of α < threshold)`` of one run's telemetry: the disk margin
    (:func:`lqgltr.disk_margin`, the ``disk_margin`` column of
    ``SimulationResult.telemetry``) of the true plant with each row's compensator, over
    the rows after the warm-up (``t > warmup``) that hold a design; ``(NaN, NaN)``
    when there is none."""
    from .margins import disk_margin

    t = np.asarray(raw["t"], dtype=np.int64)
    rows = np.flatnonzero(np.asarray(raw["has_design"], dtype=bool) & (t > warmup))
    if rows.size == 0:
        return math.nan, math.nan
    true_plant = _plant_rows(plant, Ts)
    alpha = np.empty(rows.size)
    for j, k in enumerate(rows):
        fl = {name: raw[name][k] for name in _FROZEN if name in raw}
        alpha[j] = disk_margin(true_plant(int(t[k])), frozen_systems(fl, Ts)[1])
    return float(alpha.min()), float(np.mean(alpha < threshold))


def margin_summaries(rows: list, plant: Any, Ts: float, warmup: int, threshold: float,
                     progress: Optional[bool] = None) -> tuple[np.ndarray, np.ndarray]:
    """:func:`margin_summary` of every seed's telemetry ``rows``, with a progress bar
    (``None``: on a terminal)."""
    from tqdm.auto import tqdm

    out = np.empty((len(rows), 2))
    total = int(sum(np.count_nonzero(r["has_design"]) for r in rows))
    with tqdm(total=total, desc="disk margins", unit="row", leave=False,
              disable=(not progress) if progress is not None else None) as bar:
        for i, raw in enumerate(rows):
            out[i] = margin_summary(raw, plant, Ts, warmup, threshold)
            bar.update(int(np.count_nonzero(raw["has_design"])))
    return out[:, 0], out[:, 1]


def _loop_plant(plant: Any, Ts: float, t: int) -> Any:
    """The true plant's ``u → y`` that the design of sample ``t`` drives, as a
    shift-form state space."""
    from .armax import ARMAX
    from .lti import StateSpace
    from .mimo import MimoARMAX
    from .noise import NoisyPlant
    from .schedule import PlantSchedule

    if isinstance(plant, PlantSchedule):
        plant = plant.plant_at(t + 1)  # the plant the row's design drives: the one of y[t+1]
    if isinstance(plant, ARMAX) and plant.Ts is None:  # run with Ts given: the plant's period is the run's
        plant = ARMAX(plant.a, plant.b, plant.c, plant.sigma2, Ts=Ts, delay=plant.delay)
    if isinstance(plant, MimoARMAX) and plant.Ts is None:
        plant = MimoARMAX(plant.A, plant.B, plant.C if plant.nc else None, Sigma=plant.Sigma, Ts=Ts,
                          delay=plant.delay)
    if isinstance(plant, (ARMAX, MimoARMAX)):
        return plant.innovation_form()
    if isinstance(plant, NoisyPlant):
        return plant._sampled(Ts, None)[0]
    if isinstance(plant, StateSpace):
        return plant.to_discrete(Ts, form="shift")
    if isinstance(plant, DiscreteStateSpace):
        return plant.to_shift()
    raise InvalidParameterError(f"no margins for a plant of type {type(plant).__name__}")


def frozen_systems(fl: dict, Ts: float, *, continuous: bool = False) -> tuple[Any, Any]:
    """``(model, compensator)`` of a frozen loop's matrices (``u = -K y``): shift-form
    :class:`~lqgltr.DiscreteStateSpace` systems, or with ``continuous`` (a row of the
    continuous formulation, with ``Fc, Gc, Kc, Kf``) the continuous design and its
    compensator ``x̂' = (Fc + Gc Kc − Kf H) x̂ + Kf y``, ``u = Kc x̂`` (31)-(33) as
    :class:`~lqgltr.StateSpace` systems — the loop the hybrid simulation runs."""
    from .lti import StateSpace

    if continuous:
        if "Kf" not in fl:
            raise InvalidParameterError("a frozen loop of the shift or delta law has no continuous design")
        F, G, Kc, Kf = (np.asarray(fl[k], dtype=float) for k in ("Fc", "Gc", "Kc", "Kf"))
        n, p = G.shape
        H = np.eye(p, n)
        return StateSpace(F, G, H), StateSpace(F + G @ Kc - Kf @ H, Kf, -Kc, np.zeros((p, p)))
    F, G = np.asarray(fl["F"], dtype=float), np.asarray(fl["G"], dtype=float)
    n, p = G.shape
    model = DiscreteStateSpace(F, G, np.eye(p, n), Ts=Ts, form="shift")
    K = DiscreteStateSpace(np.asarray(fl["A"], dtype=float), np.asarray(fl["B"], dtype=float),
                           -np.asarray(fl["C"], dtype=float), -np.asarray(fl["D"], dtype=float), Ts=Ts, form="shift")
    return model, K


def recovery_error(fl: dict, Ts: float, n_freq: int = 128) -> float:
    """``max_ω σ̄(G·K − Φ)`` on ``n_freq`` frequencies up to Nyquist (log-spaced from
    ``π/Ts · 1e-3``): the loop of the design's own model broken at its output against
    its Kalman filter loop — ``Φ = H (zI − F)⁻¹ Kp`` (14)/(19) with the shift-form
    compensator, or, for the continuous formulation (``fl`` with ``Fc, Gc, Kc, Kf``),
    ``Φ = H (sI − Fc)⁻¹ Kf`` (36) with the continuous compensator
    ``x̂' = (Fc + Gc Kc − Kf H) x̂ + Kf y``, ``u = Kc x̂`` (31), (33), (36) at ``s = jω``;
    NaN for a row holding the continuous formulation's fallback design (the discrete LQ
    compensator, which has no continuous ``Φ``)."""
    w = np.pi / Ts * np.logspace(-3, 0, n_freq)
    if "Kf" in fl and fl.get("fallback"):
        return math.nan
    if "Kf" in fl:
        F, G, Kf, Kc = (np.asarray(fl[k], dtype=float) for k in ("Fc", "Gc", "Kf", "Kc"))
        n, p = G.shape
        H = np.eye(p, n)
        A, B, C, D = F + G @ Kc - Kf @ H, Kf, Kc, np.zeros((p, p))
        points = 1j * w
    else:
        F, G, Kf = (np.asarray(fl[k], dtype=float) for k in ("F", "G", "Kp"))
        A, B, C, D = (np.asarray(fl[k], dtype=float) for k in ("A", "B", "C", "D"))
        n, p = G.shape
        H = np.eye(p, n)
        points = np.exp(1j * w * Ts)
    worst = 0.0
    for z in points:
        R = np.linalg.solve(z * np.eye(n) - F, np.hstack([G, Kf]))
        Gz, Phi = H @ R[:, :p], H @ R[:, p:]
        Kz = -(C @ np.linalg.solve(z * np.eye(A.shape[0]) - A, B) + D)  # u = -K y
        worst = max(worst, float(np.linalg.norm(Gz @ Kz - Phi, 2)))
    return worst


def _margin_columns(m: Any) -> tuple[bool, float, float, float]:
    """``(stable, GM dB, PM °, disk α)``: the worst channel's, the multiloop α for p > 1."""
    alpha = float(m.disk_margin[0]) if m.nchannels == 1 else float(m.multiloop_disk_margin)
    return bool(m.stable), float(np.min(m.gain_margin_db)), float(np.min(m.phase_margin)), alpha


def telemetry_frame(raw: dict, plant: Any, Ts: float, *, progress: Optional[bool] = None,
                    hybrid: bool = False) -> pd.DataFrame:
    """The telemetry DataFrame of a run (module docs; ``SimulationResult.telemetry`` documents the columns);
    ``hybrid``: a run of the hybrid simulation, whose loop is the continuous plant with
    the continuous compensator (:func:`frozen_systems` with ``continuous``)."""
    import pandas as pd
    from tqdm.auto import tqdm

    from .margins import loop_margins

    t = np.asarray(raw["t"], dtype=np.int64)
    K = t.size
    nan = float("nan")
    true_plant = (lambda t: plant) if hybrid else _plant_rows(plant, Ts)
    cols: dict[str, list] = {k: [] for k in (
        "stable", "gain_margin_db", "phase_margin", "disk_margin",
        "model_stable", "model_gain_margin_db", "model_phase_margin", "model_disk_margin", "recovery_error")}
    bar = tqdm(total=K, desc="telemetry margins", unit="row", disable=(not progress) if progress is not None else None,
               leave=False)
    for k in range(K):
        if not raw["has_design"][k]:
            for c in cols.values():
                c.append(nan)
            bar.update()
            continue
        fl = {name: raw[name][k] for name in _FROZEN if name in raw}
        model, comp = frozen_systems(fl, Ts, continuous=hybrid)
        true = _margin_columns(loop_margins(true_plant(int(t[k])), comp))
        est = _margin_columns(loop_margins(model, comp))
        for name, v in zip(("stable", "gain_margin_db", "phase_margin", "disk_margin"), true):
            cols[name].append(v)
        for name, v in zip(("model_stable", "model_gain_margin_db", "model_phase_margin", "model_disk_margin"), est):
            cols[name].append(v)
        cols["recovery_error"].append(recovery_error(fl, Ts))
        bar.update()
    bar.close()
    out = pd.DataFrame({"t": t, "time": t * float(Ts), "has_design": np.asarray(raw["has_design"], dtype=bool)})
    for name, v in cols.items():
        out[name] = pd.array(v, dtype="boolean") if name.endswith("stable") else np.asarray(v, dtype=float)
    for name in ("trace_P", "cond_P", "excitation", "eps"):
        out[name] = np.asarray(raw[name], dtype=float)
    return out
