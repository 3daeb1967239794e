"""Results as data: ``to_pandas()`` of a simulation and of a Monte Carlo study, tidy
frames with the sample index, the time in seconds and, for ``p × p`` runs, the channel as
a column; the Monte Carlo frame has the columns of the sweep's table."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

import lqgltr
from lqgltr import quadtank
from lqgltr.paper import paper_plant


def test_a_simulation_as_a_frame_has_the_sample_the_time_in_seconds_the_signals_and_the_estimates():
    r = lqgltr.simulate(paper_plant(0.5), form="shift", N=120, seed=2)
    df = r.to_pandas()
    assert list(df.columns) == ["t", "time", "y", "u", "a1", "a2", "b1", "b2"]
    assert len(df) == 120
    np.testing.assert_array_equal(df["t"], np.arange(1, 121))
    np.testing.assert_allclose(df["time"], 0.5 * np.arange(1, 121), rtol=0, atol=1e-12)
    np.testing.assert_array_equal(df["y"], r.y)
    np.testing.assert_array_equal(df["u"], r.u)
    np.testing.assert_array_equal(df[["a1", "a2", "b1", "b2"]].to_numpy(), r.theta)
    assert df["t"].dtype == np.int64 and df["time"].dtype == np.float64


def test_the_delta_estimate_and_the_offset_term_are_named_as_estimated():
    r = lqgltr.simulate(paper_plant(0.2), form="delta", N=50, offset=True, decimate=7)
    df = r.to_pandas()
    assert list(df.columns) == ["t", "time", "y", "u", "alpha1", "alpha2", "beta1", "beta2", "d"]
    np.testing.assert_array_equal(df["t"], [1, 8, 15, 22, 29, 36, 43, 50])
    np.testing.assert_allclose(df["time"], 0.2 * np.array([1, 8, 15, 22, 29, 36, 43, 50]), rtol=1e-15)
    np.testing.assert_array_equal(df["d"], r.theta[:, -1])


@pytest.mark.parametrize("r_given", [1.5, np.linspace(0.0, 1.0, 60), lambda t: 1.0 if t > 30 else -1.0])
def test_a_set_point_is_a_column_and_an_attribute(r_given):
    res = lqgltr.simulate(paper_plant(0.5), form="shift", N=60, r=r_given, decimate=3)
    full = np.array([r_given(t) for t in range(1, 61)]) if callable(r_given) else np.broadcast_to(r_given, 60)
    want = full[np.arange(0, 60, 3)]
    np.testing.assert_array_equal(res.r, want)
    np.testing.assert_array_equal(res.to_pandas()["r"], want)


def test_the_regulator_has_no_set_point_column():
    for kw in ({}, {"r": 0.0}, {"r": None}):
        res = lqgltr.simulate(paper_plant(0.5), N=30, **kw)
        assert res.r is None and "r" not in res.to_pandas().columns


def test_a_run_without_trajectories_is_a_frame_with_the_columns_and_no_rows():
    df = lqgltr.simulate(paper_plant(0.5), form="shift", N=40, trajectories=False).to_pandas()
    assert list(df.columns) == ["t", "time", "y", "u", "a1", "a2", "b1", "b2"] and len(df) == 0


def test_a_p_by_p_run_is_long_with_a_channel_column():
    plant = quadtank.arx_plant("P-", Ts=5.0, sigma2=0.01)
    res = lqgltr.simulate(plant, form="shift", N=81, seed=1, warmup=40, r=[1.0, -0.5], decimate=2)
    df = res.to_pandas()
    K, p = res.t.size, 2
    assert len(df) == K * p
    assert list(df.columns[:6]) == ["t", "time", "channel", "y", "u", "r"]
    for k in (0, 7, K - 1):
        for i in range(p):
            row = df[(df["t"] == res.t[k]) & (df["channel"] == i)]
            assert len(row) == 1
            assert row["time"].item() == pytest.approx(5.0 * res.t[k])
            assert row["y"].item() == res.y[k, i] and row["u"].item() == res.u[k, i]
            assert row["r"].item() == [1.0, -0.5][i]
            # the estimated column of output i: row i of A1, A2, B1, B2
            np.testing.assert_array_equal(row[["a1_0", "a1_1", "a2_0", "a2_1", "b1_0", "b1_1", "b2_0", "b2_1"]]
                                          .to_numpy().ravel(), res.theta[k, :, i])
    # the names say which entry: a1_j of channel i is A1[i, j] of the model (the last
    # recorded sample is the last sample, t = 81)
    assert res.t[-1] == 81
    last = df[df["t"] == 81]
    np.testing.assert_array_equal(last[["a1_0", "a1_1"]].to_numpy(), res.model().A[0])


def test_a_monte_carlo_frame_is_one_row_per_seed_with_the_sweeps_columns():
    plant = paper_plant(0.5)
    mc = lqgltr.monte_carlo(plant, seeds=[3, 1, 4, 1, 5], N=80, form="shift")
    df = mc.to_pandas()
    assert df["seed"].tolist() == [3, 1, 4, 1, 5]
    np.testing.assert_array_equal(df["var"], mc.var)
    np.testing.assert_array_equal(df["ms_u"], mc.ms_u)
    assert df["diverged_at"].dtype == "Int64" and df["diverged_at"].isna().all()
    for name, counts in mc.seed_safeguards.items():
        np.testing.assert_array_equal(df[name], counts)
    table = lqgltr.sweep(plant, {"form": ["shift"]}, seeds=[3, 1, 4, 1, 5], N=80, progress=False)
    pd.testing.assert_frame_equal(df, table.drop(columns="form"))


def test_a_diverged_run_has_its_sample_in_the_frame():
    plant = lqgltr.ARMAX([-2.0], [1.0], Ts=0.5)  # unstable, and the fixed zero estimate never acts
    mc = lqgltr.monte_carlo(plant, seeds=3, N=3000, order=1, estimate=False)
    df = mc.to_pandas()
    assert df["diverged"].all()
    np.testing.assert_array_equal(df["diverged_at"].to_numpy(dtype=np.int64), mc.diverged_at)


def test_a_p_by_p_monte_carlo_frame_is_long_with_a_channel_column():
    plant = quadtank.arx_plant("P-", Ts=5.0, sigma2=0.01)
    mc = lqgltr.monte_carlo(plant, seeds=4, N=100, warmup=40)
    df = mc.to_pandas()
    assert len(df) == 8 and df["channel"].tolist() == [0, 1] * 4 and df["seed"].tolist() == [0, 0, 1, 1, 2, 2, 3, 3]
    np.testing.assert_array_equal(df["var"].to_numpy().reshape(4, 2), mc.var)
    np.testing.assert_array_equal(df["unstable_zero"].to_numpy()[::2], mc.seed_safeguards["unstable_zero"])


def test_the_sweep_is_already_a_frame_one_row_per_run():
    plant = paper_plant(0.5)
    table = lqgltr.sweep(plant, {"form": ["shift", "delta"]}, seeds=4, N=60, progress=False)
    assert isinstance(table, pd.DataFrame) and len(table) == 8
    parts = [lqgltr.monte_carlo(plant, seeds=4, N=60, form=f).to_pandas().assign(form=f) for f in ("shift", "delta")]
    both = pd.concat(parts, ignore_index=True)[list(table.columns)]
    pd.testing.assert_frame_equal(both, table, check_dtype=False)


def test_the_reprs_say_what_a_result_holds_without_its_arrays():
    res = lqgltr.simulate(paper_plant(0.2), form="shift", N=3000, r=0.5)
    text = repr(res)
    assert text.startswith("SimulationResult(N=3000, shift form, Ts=0.2, recorded=3000 samples")
    assert "var of y - r=" in text and len(text) < 300 and "\n" not in text
    assert "var of y - r" not in repr(lqgltr.simulate(paper_plant(0.2), N=50))
    mc = lqgltr.monte_carlo(paper_plant(0.5), seeds=500, N=60, form="delta")
    text = repr(mc)
    assert text.startswith("MonteCarloResult(500 seeds, N=60, delta form, Ts=0.5, ") and len(text) < 300
