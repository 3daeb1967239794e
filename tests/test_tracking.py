"""Set-point tracking with offset rejection (``docs/tracking.md``): the engine against
the independent NumPy loop, zero steady-state error after a set-point step and a load
step in every formulation (and a steady-state error without the offset term, so the
check can fail), the signals' forms and typed errors."""

from __future__ import annotations

import numpy as np
import pytest
import reference_loop as ref

import lqgltr
from lqgltr.paper import paper_plant


def _delta_theta(a, b, Ts):
    alpha, beta, _ = lqgltr.shift_to_delta(a, b, (), Ts)
    return list(np.r_[alpha, beta])


def _step(N, t0, value):
    """``value`` for the 1-based samples ``t > t0``, else 0."""
    return np.where(np.arange(1, N + 1) > t0, value, 0.0)


# ---------------------------------------------------------------- against the reference loop

@pytest.mark.parametrize("form, controller, offset, with_r, with_load", [
    ("shift", "filter", True, True, True),
    ("shift", "filter", False, True, False),
    ("shift", "filter", True, False, False),
    ("shift", "predictor", True, True, True),
    ("delta", "filter", True, True, True),
    ("delta", "filter", False, True, True),
    ("delta", "predictor", True, True, True),
    ("continuous", "filter", True, True, True),
    ("continuous", "filter", False, True, False),
])
@pytest.mark.parametrize("Ts", [0.5, 0.2])
def test_engine_equals_numpy_loop_with_set_point_and_load(form, controller, offset, with_r, with_load, Ts):
    plant = paper_plant(Ts)
    N = 100 if form == "continuous" else 300
    e = np.random.default_rng(11).normal(0.0, np.sqrt(0.1), N)
    a0, b0 = [-1.5, 0.5], [0.1, 0.05]
    theta0 = (a0 + b0 if form == "shift" else _delta_theta(a0, b0, Ts)) + [0.0] * offset
    r = _step(N, 30, 1.0) if with_r else None
    load = _step(N, 60, -0.5) if with_load else None
    rho = 1e-3 if form == "continuous" else 0.0
    res = lqgltr.simulate(plant, form=form, N=N, noise=e, warmup=0, theta0=theta0, rho=rho, controller=controller,
                          offset=offset, r=0.0 if r is None else r, load=0.0 if load is None else load)
    y, u, th = ref.run(plant.a, plant.b, e, form, Ts, theta0=theta0, rho=rho, controller=controller, offset=offset,
                       r=r, load=load)
    assert np.max(np.abs(y)) < 1e3
    scale = max(1.0, np.max(np.abs(u)))
    np.testing.assert_allclose(res.y, y, rtol=0, atol=1e-9 * scale)
    np.testing.assert_allclose(res.u, u, rtol=0, atol=1e-9 * scale)
    np.testing.assert_allclose(res.theta, th, rtol=0, atol=1e-9 * max(1.0, np.max(np.abs(th))))
    if with_r:  # the set point changes the run
        plain = lqgltr.simulate(plant, form=form, N=N, noise=e, warmup=0, theta0=theta0, rho=rho,
                                controller=controller, offset=offset, load=0.0 if load is None else load)
        assert np.max(np.abs(plain.y - res.y)) > 0.1


# ---------------------------------------------------------------- zero steady-state error

N_LONG = 20_000
WINDOW = (N_LONG // 2 + 1, N_LONG)
BATCHES = 20


def _mean_and_se(err):
    """Mean of ``err`` and its standard error by batch means (``BATCHES`` batches of
    consecutive samples: the closed-loop error is correlated over a few samples, the
    batch means are not)."""
    means = err.reshape(BATCHES, -1).mean(axis=1)
    return float(err.mean()), float(means.std(ddof=1) / np.sqrt(BATCHES))


CASES = [("shift", 0.5), ("delta", 0.5), ("continuous", 0.5), ("shift", 0.2), ("delta", 0.2), ("continuous", 0.2)]


@pytest.mark.parametrize("form, Ts", CASES)
def test_set_point_step_and_load_step_leave_no_steady_state_error(form, Ts):
    # r: 0 -> 1 at t = 101, load 0 -> 0.5 at t = 301 (after the warm-up), RLS with λ = 1
    plant = paper_plant(Ts)
    r, load = _step(N_LONG, 100, 1.0), _step(N_LONG, 300, 0.5)
    res = lqgltr.simulate(plant, form=form, N=N_LONG, seed=3, r=r, load=load, offset=True, window=WINDOW)
    err = res.y[WINDOW[0] - 1:] - r[WINDOW[0] - 1:]
    mean, se = _mean_and_se(err)
    assert res.mean == pytest.approx(mean, rel=1e-9, abs=1e-12)  # the streamed window mean is y - r's
    assert abs(mean) < 4 * se, (mean, se)
    assert se < 0.02  # the check has power: the error's standard error is small against the step of 1


@pytest.mark.parametrize("form", ["shift", "delta", "continuous"])
def test_without_the_offset_term_a_load_leaves_a_steady_state_error(form):
    # the regulator (r = 0) under a constant load: the paper's model (37) has no constant,
    # so the error settles away from 0 by many standard errors; the offset term removes it
    plant = paper_plant(0.5)
    runs = {off: lqgltr.simulate(plant, form=form, N=N_LONG, seed=5, load=0.5, offset=off, window=WINDOW)
            for off in (False, True)}
    m0, se0 = _mean_and_se(runs[False].y[WINDOW[0] - 1:])
    m1, se1 = _mean_and_se(runs[True].y[WINDOW[0] - 1:])
    assert abs(m0) > 10 * se0, (m0, se0)
    assert abs(m1) < 4 * se1, (m1, se1)


def test_with_forgetting_the_offset_follows_a_late_load_step():
    # with λ = 1 the offset estimate follows a change like 1/t; λ < 1 tracks it
    plant = paper_plant(0.5)
    load = _step(N_LONG, N_LONG // 4, 0.5)
    res = lqgltr.simulate(plant, form="delta", N=N_LONG, seed=7, r=1.0, load=load, offset=True, forgetting=0.995,
                          window=WINDOW)
    mean, se = _mean_and_se(res.y[WINDOW[0] - 1:] - 1.0)
    assert abs(mean) < 4 * se, (mean, se)


def test_monte_carlo_tracks_like_simulate_per_seed():
    plant = paper_plant(0.5)
    r = _step(600, 100, 2.0)
    mc = lqgltr.monte_carlo(plant, seeds=range(6), N=600, window=(301, 600), form="shift", r=r, load=0.3,
                            offset=True)
    for i in (0, 5):
        s = lqgltr.simulate(plant, form="shift", N=600, seed=i, window=(301, 600), r=r, load=0.3, offset=True,
                            trajectories=False)
        assert mc.var[i] == s.var and mc.ms[i] == s.ms
    assert np.all(np.isfinite(mc.var)) and np.median(mc.var) < 0.2  # the error's, not y's (which holds r = 2)


# ---------------------------------------------------------------- the signals and the controller

def test_signal_forms_are_the_same_run():
    plant = paper_plant(0.5)
    N = 200
    arr = lqgltr.simulate(plant, form="delta", N=N, seed=1, r=np.full(N, 0.7), load=np.full(N, 0.1))
    sca = lqgltr.simulate(plant, form="delta", N=N, seed=1, r=0.7, load=0.1)
    fun = lqgltr.simulate(plant, form="delta", N=N, seed=1, r=lambda t: 0.7, load=lambda t: 0.1)
    for other in (sca, fun):
        np.testing.assert_array_equal(arr.y, other.y)
        np.testing.assert_array_equal(arr.u, other.u)
    # a callable gets the 1-based sample index
    seen = []
    lqgltr.simulate(plant, form="delta", N=5, seed=1, r=lambda t: seen.append(t) or 0.0)
    assert seen == [1, 2, 3, 4, 5]
    # r = 0 and no offset: the regulator, bit for bit
    base = lqgltr.simulate(plant, form="delta", N=N, seed=1)
    zero = lqgltr.simulate(plant, form="delta", N=N, seed=1, r=0.0, load=0.0)
    np.testing.assert_array_equal(base.y, zero.y)
    np.testing.assert_array_equal(base.u, zero.u)


@pytest.mark.parametrize("form", ["shift", "delta", "continuous"])
def test_controller_step_with_set_point_equals_simulate(form):
    plant = paper_plant(0.5)
    N = 250
    e = np.random.default_rng(2).normal(0.0, np.sqrt(0.1), N)
    r, load = _step(N, 80, 1.5), _step(N, 150, -0.4)
    sim = lqgltr.simulate(plant, form=form, N=N, noise=e, seed=9, r=r, load=load, offset=True)
    ctl = lqgltr.AdaptiveController(form=form, Ts=0.5, offset=True, seed=9)
    assert ctl.tracking
    a, b = np.asarray(plant.a), np.asarray(plant.b)
    y, u = np.zeros(N), np.zeros(N)
    for t in range(N):  # the ARX plant (37), written here; the load enters with the input
        yt = e[t]
        for i in range(len(a)):
            if t - 1 - i >= 0:
                yt -= a[i] * y[t - 1 - i]
        for i in range(len(b)):
            if t - 1 - i >= 0:
                yt += b[i] * (u[t - 1 - i] + load[t - 1 - i])
        y[t] = yt
        u[t] = ctl.step(yt, r=r[t])
    np.testing.assert_allclose(y, sim.y, rtol=0, atol=1e-12)
    np.testing.assert_allclose(u, sim.u, rtol=0, atol=1e-12 * max(1.0, np.max(np.abs(u))))


def test_controller_enters_set_point_mode_with_the_first_nonzero_r():
    ctl = lqgltr.AdaptiveController(form="shift", Ts=0.5)
    ctl.step(0.1)
    ctl.step(0.2, r=0.0)
    assert not ctl.tracking
    ctl.step(0.2, r=1.0)
    assert ctl.tracking
    assert len(lqgltr.AdaptiveController(form="shift", Ts=0.5, offset=True).theta) == 5


@pytest.mark.parametrize("kwargs, exc", [
    (dict(r=np.zeros(10)), lqgltr.ShapeError),
    (dict(r=np.full(300, np.nan)), lqgltr.NonFiniteError),
    (dict(load=float("inf")), lqgltr.NonFiniteError),
    (dict(r="up"), lqgltr.InvalidParameterError),
    (dict(r=True), lqgltr.InvalidParameterError),
    (dict(r=np.zeros((300, 1))), lqgltr.ShapeError),
    (dict(r=lambda t: 1 / 0), lqgltr.InvalidParameterError),
    (dict(offset="yes"), lqgltr.InvalidParameterError),
    (dict(offset=True, theta0=[0.0] * 4), lqgltr.ShapeError),
])
def test_bad_signals_raise_typed_errors(kwargs, exc):
    with pytest.raises(exc):
        lqgltr.simulate(paper_plant(0.5), form="shift", N=300, **kwargs)


def test_bad_set_points_raise_typed_errors_elsewhere():
    with pytest.raises(lqgltr.ShapeError):
        lqgltr.monte_carlo(paper_plant(0.5), seeds=range(2), N=50, r=np.zeros(3))
    ss = lqgltr.StateSpace.from_transfer_function([1, 5], [1, 6, 11, 6])
    with pytest.raises(lqgltr.InvalidParameterError, match="hybrid"):
        lqgltr.simulate(ss, form="continuous", Ts=0.5, continuous_impl="hybrid", N=20, r=1.0)
    with pytest.raises(lqgltr.InvalidParameterError, match="hybrid|regulator"):
        lqgltr.simulate(ss, form="continuous", Ts=0.5, continuous_impl="hybrid", N=20, offset=True)
    ctl = lqgltr.AdaptiveController(form="shift", Ts=0.5)
    with pytest.raises(lqgltr.NonFiniteError):
        ctl.step(0.1, r=float("nan"))
    with pytest.raises(lqgltr.InvalidParameterError):
        ctl.step(0.1, r="1")


@pytest.mark.parametrize("r", [1e308, -1e101, [0.0] * 59 + [2e100]])
def test_a_set_point_or_load_beyond_the_divergence_bound_is_refused(r):
    # tracking it would need |y| above the bound at which the loop stops as diverged,
    # and the squares of its tracking error leave float64 (ms = inf, var = 0 before)
    plant = lqgltr.ARMAX.from_continuous([1, 5], [1, 6, 11, 6], Ts=0.5)
    with pytest.raises(lqgltr.InvalidParameterError, match="1e\\+?100"):
        lqgltr.simulate(plant, N=60, r=r)
    with pytest.raises(lqgltr.InvalidParameterError, match="1e\\+?100"):
        lqgltr.monte_carlo(plant, seeds=range(2), N=60, r=r)
    with pytest.raises(lqgltr.InvalidParameterError, match="1e\\+?100"):
        lqgltr.simulate(plant, N=60, load=r)
