"""The switch measures of a plant that switches: ``monte_carlo(..., switch_measures=...)``
computes them in the core per seed; ``lqgltr.switch_measures`` computes them in NumPy from
a recorded run of ``simulate`` (a separate implementation of the definitions). The two
agree for every seed, form, number of channels, set point and divergence tried here."""

import numpy as np
import pytest

import lqgltr
from lqgltr.paper import paper_plant

TS = 0.5


def second_plant():
    """Another zero, complex poles and four times the gain (the worked example's switch)."""
    return lqgltr.ARMAX.from_continuous([4, 8], np.polymul([1, 1.5], [1, 2.0, 2.0]), Ts=TS, sigma2=0.1)


def switched(times=(1500,)):
    plants = [paper_plant(TS), second_plant(), paper_plant(TS)]
    return lqgltr.PlantSchedule([(0, plants[0])] + [(t, plants[k + 1]) for k, t in enumerate(times)])


def assert_same(mc, i, df):
    for col, name in [("peak_after_switch", "peak_after_switch"), ("recovery_time", "recovery_time"),
                      ("b1_error", "b1_error")]:
        got = np.asarray(getattr(mc, name))[i]
        want = df[col].to_numpy()
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=0, equal_nan=True, err_msg=name)


@pytest.mark.parametrize("form", ["shift", "delta", "continuous"])
@pytest.mark.parametrize("times", [(1500,), (1000, 2200)])
def test_the_core_measures_are_those_of_the_recorded_runs(form, times):
    plant = switched(times)
    kw = dict(N=3000, form=form, forgetting=0.99)
    seeds = [0, 1, 2, 5]
    mc = lqgltr.monte_carlo(plant, seeds=seeds, switch_measures=True, **kw)
    assert mc.peak_after_switch.shape == mc.recovery_time.shape == mc.b1_error.shape == (4, len(times))
    assert mc.switch_measures == lqgltr.SwitchMeasures()
    for i, s in enumerate(seeds):
        df = lqgltr.switch_measures(lqgltr.simulate(plant, seed=s, **kw))
        assert list(df["t"]) == list(times)
        assert_same(mc, i, df)
    # the summaries are the ones without the measures, bit for bit
    plain = lqgltr.monte_carlo(plant, seeds=seeds, **kw)
    assert mc.var.tobytes() == plain.var.tobytes() and mc.ms_u.tobytes() == plain.ms_u.tobytes()


def test_settings_and_a_set_point_and_load_are_those_of_the_recorded_runs():
    plant = switched()
    r = np.where(np.arange(3000) < 2000, 0.0, 1.0)
    kw = dict(N=3000, form="delta", forgetting=0.98, offset=True, r=r, load=0.3)
    m = lqgltr.SwitchMeasures(band=0.3, window=250)
    mc = lqgltr.monte_carlo(plant, seeds=[3, 4], switch_measures=m, **kw)
    assert mc.switch_measures == m
    for i, s in enumerate([3, 4]):
        df = lqgltr.switch_measures(lqgltr.simulate(plant, seed=s, **kw), band=0.3, window=250)
        assert_same(mc, i, df)


def test_two_channels():
    A = [np.array([[-0.9, 0.1], [0.0, -0.8]])]
    B1 = [np.array([[1.0, 0.2], [0.1, 0.8]])]
    B2 = [np.array([[2.0, 0.5], [0.2, 1.5]])]
    pa = lqgltr.MimoARMAX(A, B1, Sigma=0.1 * np.eye(2), Ts=TS)
    pb = lqgltr.MimoARMAX(A, B2, Sigma=0.1 * np.eye(2), Ts=TS)
    plant = lqgltr.PlantSchedule([(0, pa), (1200, pb)])
    kw = dict(N=2500, form="shift", order=1, forgetting=0.99)
    mc = lqgltr.monte_carlo(plant, seeds=[0, 1], switch_measures=True, **kw)
    for i in range(2):
        assert_same(mc, i, lqgltr.switch_measures(lqgltr.simulate(plant, seed=i, **kw)))
    # the regulator's cheap-control law u = B̂1⁻¹Â1 y makes the regressor collinear: the
    # loop is at the minimum variance, but B1 is not identified (the error is O(1))
    assert np.all(np.asarray(mc.var) < 0.12) and np.all(mc.b1_error > 0.5)
    # a set point that moves excites the loop, and B̂1 follows the switch
    t = np.arange(2500)
    r = np.column_stack([np.sign(np.sin(2 * np.pi * t / 50)), np.sign(np.sin(2 * np.pi * t / 70 + 1))])
    mc = lqgltr.monte_carlo(plant, seeds=[0, 1], switch_measures=True, r=r, **kw)
    for i in range(2):
        assert_same(mc, i, lqgltr.switch_measures(lqgltr.simulate(plant, seed=i, r=r, **kw)))
    assert np.all(mc.b1_error < 0.2)
    df = mc.to_pandas()
    assert {"peak_after_switch", "recovery_time", "b1_error"} <= set(df.columns) and len(df) == 4


def test_a_switch_to_the_same_plant_needs_no_recovery():
    plant = lqgltr.PlantSchedule([(0, paper_plant(TS)), (2000, paper_plant(TS))])
    mc = lqgltr.monte_carlo(plant, seeds=range(6), N=4000, form="delta", switch_measures=True)
    assert np.all(mc.recovery_time == 0)  # no 100-sample window above twice σe²
    assert np.all(mc.peak_after_switch < 3.0) and np.all(mc.b1_error < 0.1)
    # and the measures tell a hard switch from it
    hard = lqgltr.monte_carlo(switched((2000,)), seeds=range(6), N=4000, form="delta", switch_measures=True)
    assert np.median(hard.peak_after_switch) > 10 * np.median(mc.peak_after_switch)
    assert np.median(hard.recovery_time) > 50


def test_a_diverged_run_has_an_infinite_peak_and_no_recovery():
    # a fixed controller tuned for the paper's plant, on a plant of 40 times its gain
    big = lqgltr.ARMAX.from_continuous([40, 80], np.polymul([1, 1.5], [1, 2.0, 2.0]), Ts=TS, sigma2=0.1)
    plant = lqgltr.PlantSchedule([(0, paper_plant(TS)), (800, big), (1500, paper_plant(TS))])
    est = lqgltr.simulate(paper_plant(TS), N=2000, form="shift", seed=0).theta_final
    kw = dict(N=2000, form="shift", estimate=False, theta0=est)
    mc = lqgltr.monte_carlo(plant, seeds=[0], switch_measures=True, **kw)
    assert mc.diverged[0]
    assert mc.peak_after_switch[0, 0] == np.inf and np.isnan(mc.recovery_time[0, 0]) and np.isnan(mc.b1_error[0, 0])
    assert np.isnan(mc.peak_after_switch[0, 1])  # never reached
    with pytest.raises(lqgltr.DivergenceError) as err:
        lqgltr.simulate(plant, seed=0, **kw)
    assert_same(mc, 0, lqgltr.switch_measures(err.value.result))  # the run up to the divergence
    row = mc.to_pandas().iloc[0]  # a diverged run ranks last in every measure, as its var does
    assert row["peak_after_switch"] == row["recovery_time"] == row["b1_error"] == np.inf


@pytest.mark.parametrize("plant, kw, match", [
    (paper_plant(TS), {}, "PlantSchedule"),
    (lqgltr.PlantSchedule(paper_plant(TS)), {}, "two keyframes"),
    (lqgltr.PlantSchedule([(0, paper_plant(TS)), (500, second_plant())], interpolation="linear"), {}, "step"),
    (lqgltr.PlantSchedule(paper_plant(TS), drift=1e-3), {}, "step"),
    (lqgltr.PlantSchedule([(0, paper_plant(TS)), (5000, second_plant())]), {}, "N = 1000"),
    (switched(), dict(switch_measures="yes"), "switch_measures"),
    (switched(), dict(switch_measures=1), "switch_measures"),
    # a segment shorter than the window could not show a recovery: refused, not "never"
    (switched((600,)), dict(switch_measures=lqgltr.SwitchMeasures(window=500)), "from t = 600 .401 samples"),
    (switched((300, 900)), dict(switch_measures=lqgltr.SwitchMeasures(window=200)), "from t = 900 .101 samples"),
])
def test_bad_switch_measures_are_typed_errors(plant, kw, match):
    kw = dict(dict(switch_measures=True), **kw)
    with pytest.raises(lqgltr.InvalidParameterError, match=match):
        lqgltr.monte_carlo(plant, seeds=2, N=1000, **kw)


@pytest.mark.parametrize("kw, exc", [
    (dict(band=-0.1), lqgltr.InvalidParameterError),
    (dict(band=float("nan")), lqgltr.NonFiniteError),
    (dict(band=float("inf")), lqgltr.NonFiniteError),
    (dict(band="1"), lqgltr.InvalidParameterError),
    (dict(window=0), lqgltr.InvalidParameterError),
    (dict(window=2.5), lqgltr.InvalidParameterError),
    (dict(window=True), lqgltr.InvalidParameterError),
])
def test_bad_settings_are_typed_errors(kw, exc):
    with pytest.raises(exc):
        lqgltr.SwitchMeasures(**kw)


def test_switch_measures_of_a_run_need_every_sample():
    r = lqgltr.simulate(switched(), N=2000, form="delta", decimate=2)
    with pytest.raises(lqgltr.InvalidParameterError, match="every sample"):
        lqgltr.switch_measures(r)
    with pytest.raises(lqgltr.InvalidParameterError, match="PlantSchedule"):
        lqgltr.switch_measures(lqgltr.simulate(paper_plant(TS), N=200))
    with pytest.raises(lqgltr.InvalidParameterError, match="longer than the segment from t = 1500"):
        lqgltr.switch_measures(lqgltr.simulate(switched(), N=2000, form="delta"), window=502)


def test_a_run_that_diverges_at_a_switch_has_an_infinite_peak_there():
    big = lqgltr.ARMAX.from_continuous([40, 80], np.polymul([1, 1.5], [1, 2.0, 2.0]), Ts=TS, sigma2=0.1)
    est = lqgltr.simulate(paper_plant(TS), N=2000, form="shift", seed=0).theta_final
    kw = dict(N=2000, form="shift", estimate=False, theta0=est)
    first = lqgltr.PlantSchedule([(0, paper_plant(TS)), (800, big)])
    at = int(lqgltr.monte_carlo(first, seeds=[0], **kw).diverged_at[0])
    assert 800 < at < 2000
    # a "switch" to the same plant at the diverging sample changes nothing in the run
    plant = lqgltr.PlantSchedule([(0, paper_plant(TS)), (800, big), (at, big)])
    window = min(50, at - 800)  # a window the segment before the divergence holds
    mc = lqgltr.monte_carlo(plant, seeds=[0], switch_measures=lqgltr.SwitchMeasures(window=window), **kw)
    assert int(mc.diverged_at[0]) == at
    assert mc.peak_after_switch[0, 1] == np.inf and np.isnan(mc.recovery_time[0, 1])
    with pytest.raises(lqgltr.DivergenceError) as err:
        lqgltr.simulate(plant, seed=0, **kw)
    assert_same(mc, 0, lqgltr.switch_measures(err.value.result, window=window))


def test_a_switch_to_a_plant_without_b1_is_refused():
    with pytest.warns(lqgltr.ModelConventionWarning):
        no_b1 = lqgltr.ARMAX([-0.5], [0.0, 1.0], sigma2=0.1, Ts=TS)
    plant = lqgltr.PlantSchedule([(0, lqgltr.ARMAX([-0.5], [1.0, 0.0], sigma2=0.1, Ts=TS)), (300, no_b1)])
    with pytest.raises(lqgltr.InvalidParameterError, match="nonzero B1"):
        lqgltr.monte_carlo(plant, seeds=2, N=600, form="shift", switch_measures=True)
    r = lqgltr.simulate(lqgltr.PlantSchedule([(0, paper_plant(TS)), (300, paper_plant(TS))]), N=600)
    for level in (0.0, -1.0, float("nan")):
        with pytest.raises((lqgltr.InvalidParameterError, lqgltr.NonFiniteError)):
            lqgltr.switch_measures(r, level=level)


# --- the measures as columns of a sweep's table


def test_a_sweep_over_switch_times_has_the_measures_of_monte_carlo(tmp_path):
    plants = {f"t={t}": switched((t,)) for t in (800, 1600)}
    grid = {"forgetting": [1.0, 0.99]}
    df = lqgltr.sweep(plants, grid, seeds=3, N=2400, form="delta", switch_measures=True, progress=False,
                      out=tmp_path / "s")
    assert lqgltr.load_sweep(tmp_path / "s").equals(df)  # through the Parquet parts unchanged
    cols = ["peak_after_switch", "recovery_time", "b1_error"]
    assert all(df[c].dtype == np.float64 for c in cols)
    for name, plant in plants.items():
        for lam in grid["forgetting"]:
            mc = lqgltr.monte_carlo(plant, seeds=3, N=2400, form="delta", forgetting=lam, switch_measures=True)
            rows = df[(df["plant"] == name) & (df["forgetting"] == lam)]
            np.testing.assert_array_equal(rows[cols].to_numpy(), mc.to_pandas()[cols].to_numpy())
            # the summary of a run from its (S, K) arrays, recomputed here
            np.testing.assert_array_equal(rows["peak_after_switch"], mc.peak_after_switch.max(axis=1))
            np.testing.assert_array_equal(rows["b1_error"], mc.b1_error[:, -1])


def test_a_sweep_with_measures_at_some_points_has_nan_at_the_others():
    plant = switched((1000,))
    grid = [{"switch_measures": {"band": 0.5, "window": 200}}, {},
            {"switch_measures": lqgltr.SwitchMeasures(band=2.0, window=50)}, {"switch_measures": False}]
    df = lqgltr.sweep(plant, grid, seeds=2, N=2000, progress=False)
    got = df["recovery_time"].to_numpy().reshape(4, 2)
    assert np.isnan(got[1]).all() and np.isnan(got[3]).all() and np.isfinite(got[[0, 2]]).all()
    for i, sm in ((0, lqgltr.SwitchMeasures(0.5, 200)), (2, lqgltr.SwitchMeasures(2.0, 50))):
        mc = lqgltr.monte_carlo(plant, seeds=2, N=2000, switch_measures=sm)
        np.testing.assert_array_equal(got[i], mc.recovery_time.max(axis=1))
    # the runs without the measures are the same runs: var is unchanged by measuring
    np.testing.assert_array_equal(df["var"].to_numpy().reshape(4, 2)[0], df["var"].to_numpy().reshape(4, 2)[1])
    s = lqgltr.summarize(df, value="recovery_time")
    assert len(s) == 4 and np.isnan(s["median"][1]) and s["median"][0] == np.median(got[0])


def test_a_diverged_run_ranks_last_in_the_sweeps_measures():
    big = lqgltr.ARMAX.from_continuous([40, 80], np.polymul([1, 1.5], [1, 2.0, 2.0]), Ts=TS, sigma2=0.1)
    plant = lqgltr.PlantSchedule([(0, paper_plant(TS)), (800, big), (1500, paper_plant(TS))])
    est = lqgltr.simulate(paper_plant(TS), N=2000, form="shift", seed=0).theta_final
    df = lqgltr.sweep(plant, {"estimate": [False, True]}, seeds=[0], N=2000, form="shift", theta0=list(est),
                      switch_measures=True, progress=False)
    frozen = df[~df["estimate"]].iloc[0]
    assert frozen["diverged"] and frozen["peak_after_switch"] == frozen["recovery_time"] == np.inf
    s = lqgltr.summarize(df, by="estimate", value="peak_after_switch")
    assert s.set_index("estimate")["median"][False] == np.inf


@pytest.mark.parametrize("value, match", [
    ("yes", "switch_measures must be"), (1, "switch_measures must be"),
    ({"band": 1.0, "width": 10}, "'band' and 'window'"), ({"band": -1.0}, "band"), ({"window": 0}, "window"),
])
def test_bad_switch_measures_of_a_sweep_are_spec_errors(value, match):
    with pytest.raises(lqgltr.errors.SweepSpecError, match=match):
        lqgltr.sweep(switched(), {}, seeds=1, N=2000, switch_measures=value, progress=False)
    with pytest.raises(lqgltr.errors.SweepSpecError, match=match):
        lqgltr.sweep(switched(), {"switch_measures": [True, value]}, seeds=1, N=2000, progress=False)


def test_switch_measures_on_a_plant_that_does_not_switch_name_the_point():
    plants = {"switches": switched(), "fixed": paper_plant(TS)}
    with pytest.raises(lqgltr.errors.SweepSpecError, match="grid point 1 .*PlantSchedule") as err:
        lqgltr.sweep(plants, {}, seeds=1, N=2000, switch_measures=True, progress=False)
    assert err.value.index == 1
    with pytest.raises(lqgltr.errors.SweepSpecError, match="within the run's samples"):
        lqgltr.sweep(switched((1500,)), {}, seeds=1, N=1000, switch_measures=True, progress=False)
