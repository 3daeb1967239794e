"""The progress bars count what a user asked for: the sweep's bar counts runs (grid points
× seeds), not chunks, and so does ``reproduce``'s, which is full when the last run is done
rather than waiting on the figures drawn after it."""

from __future__ import annotations

import os

import pytest
import tqdm.auto

import lqgltr
from lqgltr import paper
from lqgltr.paper import paper_plant


class _RecordedBar(tqdm.auto.tqdm):
    """tqdm as the package uses it, keeping every bar made for the test to read."""

    made: list = []

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        _RecordedBar.made.append(self)


@pytest.fixture
def bars(monkeypatch):
    _RecordedBar.made = []
    monkeypatch.setattr(tqdm.auto, "tqdm", _RecordedBar)
    return _RecordedBar.made


def test_the_sweep_bar_counts_runs_not_chunks(bars):
    lqgltr.sweep(paper_plant(0.5), {"form": ["shift", "delta"]}, seeds=30, N=60, chunk=10, progress=True)
    (bar,) = bars
    assert (bar.total, bar.n, bar.unit) == (60, 60, "run")  # 2 points × 30 seeds, in 6 chunks


def test_a_resumed_sweep_bar_starts_at_the_runs_already_written(bars, tmp_path):
    out = tmp_path / "study"
    lqgltr.sweep(paper_plant(0.5), {"form": ["shift", "delta"]}, seeds=30, N=60, chunk=10, out=out, progress=False)
    parts = sorted(os.listdir(out / "parts"))
    for name in parts[-2:]:  # two chunks of 10 runs to do again
        os.remove(out / "parts" / name)
    lqgltr.sweep(paper_plant(0.5), {"form": ["shift", "delta"]}, seeds=30, N=60, chunk=10, out=out, progress=True)
    (bar,) = bars
    assert (bar.initial, bar.total, bar.n) == (40, 60, 60)


def test_the_sweep_callback_still_counts_chunks():
    calls = []
    lqgltr.sweep(paper_plant(0.5), {"form": ["shift"]}, seeds=30, N=60, chunk=10,
                 progress=lambda d, t: calls.append((d, t)))
    assert calls == [(1, 3), (2, 3), (3, 3)]


def test_the_reproduce_bar_counts_runs_and_is_full_before_the_figures(bars, tmp_path, monkeypatch):
    seen_at_figures = []
    draw = paper._plot_distributions

    def recording_draw(*args, **kwargs):
        seen_at_figures.append((bars[0].n, bars[0].total))
        return draw(*args, **kwargs)

    monkeypatch.setattr(paper, "_plot_distributions", recording_draw)
    seeds, sens_seeds = 3, 2
    # figure_workers=0: the figures drawn in this process, where the recording stand-in is
    paper.reproduce(out=str(tmp_path), seeds=seeds, sensitivity_seeds=sens_seeds, ltr_figures=False, progress=True,
                    figure_workers=0, fast_sampling_seeds=1, robustness_seeds=1)
    # every Monte Carlo run: the 6 cases; each sensitivity variation on the cases it
    # applies to (the continuous compensator's options to the 2 continuous cases, the
    # predictor law and ringing_limit to the 4 others); the default row again on its own
    # seeds; the fast-sampling study's seed per rate and formulation
    variations = [(name, overrides) for name, _, overrides, _ in paper.SENSITIVITY if name != "default"]
    per_variation = [2 if "continuous_impl" in o else 4 if ("controller" in o or "ringing_limit" in o) else 6
                     for _, o in variations]
    expected = seeds * 6 + sens_seeds * sum(per_variation) + sens_seeds * 6 + 1 * 5 * 3 + 1 * 6
    assert bars[0].total == expected and bars[0].unit == "run"
    assert seen_at_figures == [(expected, expected)]
