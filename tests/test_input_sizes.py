"""Sizes and seed specifications are checked before any work: a study that cannot fit,
a seed count beyond what one call runs, a seeds dict with a float, a string or a bool in
it, are refused at once with a typed error (never a MemoryError after minutes, never
silently coerced)."""

from __future__ import annotations

import time

import numpy as np
import pytest

import lqgltr
import lqgltr.adaptive
import lqgltr.quadtank
from lqgltr import _study
from lqgltr.errors import InvalidParameterError, SweepSpecError
from lqgltr.paper import paper_plant

PLANT = paper_plant(0.5)


class _HugeLen:
    """An iterable that claims more entries than sys.maxsize."""

    def __iter__(self):
        return iter(range(3))

    def __len__(self):
        return 2**70


@pytest.mark.parametrize("seeds", [range(10**12), range(2**64), range(0, 2**70, 3), np.arange(lqgltr.adaptive.MAX_SEEDS + 1)])
def test_monte_carlo_counts_the_seeds_before_building_them(seeds):
    t0 = time.perf_counter()
    with pytest.raises(InvalidParameterError, match="more than one monte_carlo call runs"):
        lqgltr.monte_carlo(PLANT, seeds=seeds, N=10)
    assert time.perf_counter() - t0 < 5.0  # refused, not run or built


def test_monte_carlo_refuses_a_len_beyond_sys_maxsize_and_an_endless_iterator():
    with pytest.raises(InvalidParameterError, match="more than one monte_carlo call runs"):
        lqgltr.monte_carlo(PLANT, seeds=_HugeLen(), N=10)
    with pytest.raises(InvalidParameterError, match="more than"):
        lqgltr.monte_carlo(PLANT, seeds=iter(range(lqgltr.adaptive.MAX_SEEDS + 5)), N=10)


def test_multivariable_monte_carlo_counts_its_seeds_the_same_way():
    plant = lqgltr.quadtank.arx_plant("P-", Ts=5.0, sigma2=0.01)
    with pytest.raises(InvalidParameterError, match="more than one monte_carlo call runs"):
        lqgltr.monte_carlo(plant, seeds=range(10**12), N=10)


@pytest.mark.parametrize("seeds", [2**63, 10**12, _study.MAX_ROWS + 1, range(10**12), {"stop": 10**12}])
def test_sweep_refuses_more_rows_than_a_study_holds(seeds):
    t0 = time.perf_counter()
    with pytest.raises(SweepSpecError, match="134217728|more than a study holds"):
        lqgltr.sweep(PLANT, {"form": ["shift"]}, seeds=seeds, N=20, progress=False)
    assert time.perf_counter() - t0 < 5.0


def test_sweep_counts_the_grid_before_building_it():
    t0 = time.perf_counter()
    with pytest.raises(SweepSpecError, match="rows, more than a study holds"):
        lqgltr.sweep(PLANT, {"N": list(range(20, 10**4 + 20)), "rho": [0.0] * 10**4}, seeds=10, progress=False)
    assert time.perf_counter() - t0 < 5.0


@pytest.mark.parametrize("seeds, match", [
    ({"stop": 5.7}, "must be an integer, got float"),
    ({"stop": "5"}, "must be an integer, got str"),
    ({"stop": True}, "must be an integer, got bool"),
    ({"stop": float("nan")}, "must be an integer"),
    ({"stop": float("inf")}, "must be an integer"),
    ({"start": 1, "stop": 5, "step": 0}, "must not be 0"),
    ({"start": 0.5, "stop": 5}, "must be an integer"),
    (0, "between 1 and"),
    ({"stop": 0}, "empty"),
])
def test_seeds_dicts_are_not_coerced(seeds, match):
    with pytest.raises(SweepSpecError, match=match):
        lqgltr.sweep(PLANT, {"form": ["shift"]}, seeds=seeds, N=20, progress=False)


def test_a_seeds_dict_and_a_descending_range_run_the_seeds_they_name():
    df = lqgltr.sweep(PLANT, {"form": ["shift"]}, seeds={"start": 2, "stop": 11, "step": 4}, N=30, progress=False)
    assert df["seed"].tolist() == [2, 6, 10]
    df = lqgltr.sweep(PLANT, {"form": ["shift"]}, seeds=range(5, 0, -2), N=30, progress=False)
    assert df["seed"].tolist() == [5, 3, 1]
