"""How the adaptive loop comes back after its plant switches: the switch measures of
:func:`lqgltr.monte_carlo` and of a :class:`lqgltr.SimulationResult`
(``docs/time_varying.md``, "Switch measures").

For a :class:`lqgltr.PlantSchedule` that switches (``interpolation="step"``, no drift) at
the keyframe times ``t_1 < … < t_K``, segment ``k`` is the samples
``t_k ≤ t < t_{k+1}`` (1-based ``t``; ``t_{K+1} = N + 1``). With ``e = y − r`` and
``m[t] = ‖e[t]‖²/p``:

- ``peak_after_switch`` — the largest ``|e_i[t]|`` in segment ``k``;
- ``recovery_time`` — a settling time: the samples from ``t_k`` to the end of the last
  window of ``window`` samples inside segment ``k`` whose mean of ``m`` exceeds
  ``(1 + band)`` times the minimum variance of the segment's plant (for these delay-free
  plants, the mean of the noise variances ``σe²``), so that from then on every window is
  within the band; 0 when none exceeds it, NaN when the segment ends out of the band (a
  segment shorter than ``window`` is refused). The defaults, ``band = 1`` (twice the minimum variance)
  over ``window = 100`` samples, sit seven standard deviations of a 100-sample mean
  square above a loop at the minimum variance, so noise alone does not count as a
  departure; a narrower band needs a longer window;
- ``b1_error`` — ``‖B̂1 − B1‖_F / ‖B1‖_F`` after the segment's last sample: the estimated
  first Markov parameter (in shift units; the ``HG`` the cheap-control gain (12) divides
  by) against the segment's plant. It measures identification, which the closed loop
  does not always provide: the regulator's cheap-control law of an exact-order ARX model,
  ``u = B̂1⁻¹ Â1 y`` for order 1, makes the regressor collinear, so that only the law is
  identified and ``b1_error`` stays large while the variance is at its minimum. A moving
  set point, probing or a model of another order than the plant's excites ``B1``.

The band of ``recovery_time`` refers to the regulator's minimum variance; with a set
point that moves, the tracking error also carries each step's unavoidable transient.

A run that diverges in a segment (or at its first sample) has ``peak_after_switch = inf``
there and NaN for the rest of that segment's measures and for every later segment.
:func:`lqgltr.monte_carlo` computes the measures in the core, per seed;
:func:`switch_measures` computes them from a recorded run in NumPy.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Optional, Union, cast

import numpy as np

from ._validate import _index, _nonneg_scalar, _positive_scalar
from .errors import InvalidParameterError

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd

__all__ = ["SwitchMeasures", "switch_measures"]


@dataclass(frozen=True)
class SwitchMeasures:
    """The settings of the switch measures (module docs).

    Parameters
    ----------
    band : float
        ``recovery_time`` is the time after which every window is within ``(1 + band)``
        times the minimum variance; ``band ≥ 0`` (default 1: twice the minimum variance).
    window : int
        The samples of that window, ``≥ 1`` (default 100).

    Raises
    ------
    InvalidParameterError, NonFiniteError
        For a band below 0, NaN or infinite, a window below 1 or not an integer.
    """

    band: float = 1.0
    window: int = 100

    def __post_init__(self) -> None:
        band = _nonneg_scalar("band", self.band)
        window = _index("window", self.window)
        if window < 1:
            raise InvalidParameterError(f"window must be at least 1 sample, got {window}")
        object.__setattr__(self, "band", band)
        object.__setattr__(self, "window", window)


def _settings(measures: Union[bool, SwitchMeasures, None]) -> Optional[SwitchMeasures]:
    if measures is None or measures is False:
        return None
    if measures is True:
        return SwitchMeasures()
    if isinstance(measures, SwitchMeasures):
        return measures
    raise InvalidParameterError(
        f"switch_measures must be True, False or an lqgltr.SwitchMeasures, got {type(measures).__name__}")


def _segments(plant: Any) -> tuple[list[int], list[np.ndarray]]:
    """The switch times and the true ``B1`` (``(p, p)``, shift units) after each switch of
    a schedule that switches."""
    from .schedule import PlantSchedule

    if not isinstance(plant, PlantSchedule):
        raise InvalidParameterError("switch measures need a plant that switches: an lqgltr.PlantSchedule, "
                                    f"got {type(plant).__name__}")
    if plant.interpolation != "step" or plant.drift:
        raise InvalidParameterError("switch measures need a schedule that switches (interpolation='step', no drift)")
    keys = plant.keyframes
    if len(keys) < 2:
        raise InvalidParameterError("switch measures need a schedule with at least two keyframes")
    times = [int(t) for t, _ in keys[1:]]
    b1 = [np.atleast_2d(np.asarray(pl.B[0] if hasattr(pl, "B") else pl.b[0], dtype=float)) for _, pl in keys[1:]]
    if any(not np.any(b) for b in b1):
        raise InvalidParameterError("switch measures need a nonzero B1 after every switch (b1_error is relative to it)")
    return times, b1


def _check_segments(times: list[int], N: int, window: int) -> None:
    """Every switch within the run, and every segment at least one window long (else its
    recovery could not be measured, and would read as never)."""
    if times[0] < 2 or times[-1] > N:
        raise InvalidParameterError(f"switch measures need every switch within the run's samples 2 … N = {N}, "
                                    f"got switches at {times}")
    lengths = np.diff(times + [N + 1])
    k = int(np.argmin(lengths))
    if lengths[k] < window:
        raise InvalidParameterError(
            f"the switch measures' window ({window} samples) is longer than the segment from t = {times[k]} "
            f"({int(lengths[k])} samples): choose a shorter window, or a longer run")


def _core_spec(plant: Any, measures: SwitchMeasures, sigma: Any, N: int) -> dict:
    """The core's description of the measures of runs of ``N`` samples with the noise
    covariance ``sigma`` (``p²`` numbers)."""
    times, b1 = _segments(plant)
    p = b1[0].shape[0]
    level = float(np.mean(np.diag(np.asarray(sigma, dtype=float).reshape(p, p))))
    _check_segments(times, N, measures.window)
    return {"starts": times, "levels": [level] * len(times), "b1": np.concatenate([b.ravel() for b in b1]).tolist(),
            "band": measures.band, "width": measures.window}


def switch_measures(result: Any, *, band: float = 1.0, window: int = 100,
                    level: Optional[float] = None) -> pd.DataFrame:
    """The switch measures of one run of :func:`lqgltr.simulate` on a
    :class:`~lqgltr.PlantSchedule` that switches (module docs), computed in NumPy from
    its trajectories.

    Parameters
    ----------
    result : SimulationResult
        A run with ``trajectories=True`` and ``decimate=1``.
    band, window
        As in :class:`SwitchMeasures`.
    level : float, optional
        The minimum variance of the plants after the switches; default the mean of the
        schedule's noise variances (pass the run's own when ``simulate`` was given
        ``sigma2``).

    Returns
    -------
    pandas.DataFrame
        One row per switch: ``t`` (the switch's first sample), ``peak_after_switch``,
        ``recovery_time`` (samples) and ``b1_error``.

    Raises
    ------
    InvalidParameterError
        The run's plant does not switch, or the run did not record every sample.
    """
    import pandas as pd

    m = SwitchMeasures(band, window)
    times, b1 = _segments(result._plant)
    p, N = result.p, result.N
    _check_segments(times, N, m.window)
    t = np.asarray(result.t)
    if t.size == 0 or not np.array_equal(t, np.arange(1, t.size + 1)):
        raise InvalidParameterError("switch measures need a run that recorded every sample "
                                    "(trajectories=True, decimate=1)")
    y = np.asarray(result.y, dtype=float).reshape(t.size, p)
    r = np.zeros_like(y) if result.r is None else np.asarray(result.r, dtype=float).reshape(-1, p)[: t.size]
    e = y - r
    msq = np.mean(e * e, axis=1)
    if level is None:
        level = float(np.mean(np.diag(np.atleast_2d(np.asarray(result._plant.sigma2, dtype=float)))))
    else:
        level = _positive_scalar("level", level)
    cfg = result.config
    scale = float(cast(float, cfg.Ts)) if cfg.form in ("delta", "continuous") else 1.0
    theta = np.asarray(result.theta, dtype=float).reshape(t.size, -1, p)  # (K, d, p): column i is output i
    rows = []
    ends = times[1:] + [N + 1]
    for k, (lo, hi) in enumerate(zip(times, ends)):
        lo0, hi0 = lo - 1, hi - 1  # 0-based [lo0, hi0)
        row = {"t": lo, "peak_after_switch": np.nan, "recovery_time": np.nan, "b1_error": np.nan}
        if lo0 == t.size and t.size < N:
            row["peak_after_switch"] = np.inf  # diverged at the segment's first sample
        if lo0 < t.size:
            end = min(hi0, t.size)
            seg = msq[lo0:end]
            row["peak_after_switch"] = float(np.abs(e[lo0:end]).max()) if end == hi0 else np.inf
            if end == hi0 and seg.size >= m.window:
                sums = np.array([seg[s:s + m.window].sum() for s in range(seg.size - m.window + 1)])
                out = np.nonzero(~(sums <= (1 + m.band) * level * m.window))[0]
                if out.size == 0:
                    row["recovery_time"] = 0.0
                elif out[-1] < sums.size - 1:
                    row["recovery_time"] = float(out[-1] + m.window)
            if end == hi0:
                est = scale * theta[end - 1, cfg.order * p: cfg.order * p + p, :].T  # B̂1[i, j] = Θ[na p + j, i]
                row["b1_error"] = float(np.linalg.norm(est - b1[k]) / np.linalg.norm(b1[k]))
        rows.append(row)
    return pd.DataFrame(rows)
