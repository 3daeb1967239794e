"""The p × p loop with the predictor-based law (16), a set point, a load and the offset
term (``docs/tracking.md``, ``docs/mimo.md``): the engine against the independent NumPy
loop (``reference_loop_mimo.py``, which finds the steady state by one linear solve), zero
steady-state error of every channel after set-point and load steps in every formulation
(and an error without the offset term, so the check can fail), the controller stepped by
hand, pickling mid-run, the signals' forms and typed errors."""

from __future__ import annotations

import pickle

import numpy as np
import pytest
import reference_loop_mimo as ref

import lqgltr
from lqgltr import _mimo_model, mimo
from lqgltr import quadtank as qt

TS = 5.0
N_LONG = 20_000
WINDOW = (10_001, N_LONG)


def _plant():
    return qt.arx_plant("P-", Ts=TS)


def _theta0(plant, form, offset):
    """A start near the plant (0.9 A, 1.2 B), in the form's parameters, a zero offset row."""
    A, B = 0.9 * plant.A, 1.2 * plant.B
    if form != "shift":
        A, B, _ = mimo.mimo_shift_to_delta(A, B, None, TS)
    th = _mimo_model._join_theta(A, B, np.zeros((0, 2, 2)))
    return np.vstack([th, np.zeros((1, 2))]) if offset else th


def _steps(N, t0, v0, t1, v1):
    """Channel 0 steps to ``v0`` after the 1-based sample ``t0``, channel 1 to ``v1`` after ``t1``."""
    s = np.zeros((N, 2))
    s[t0:, 0], s[t1:, 1] = v0, v1
    return s


def _mean_and_se(err, batches=20):
    """Per-channel mean and its standard error by batch means."""
    b = err[: len(err) // batches * batches].reshape(batches, -1, err.shape[1]).mean(axis=1)
    return err.mean(axis=0), b.std(axis=0, ddof=1) / np.sqrt(batches)


# ---------------------------------------------------------------- against the reference loop

@pytest.mark.parametrize("form, rho, controller, offset, with_r, with_load", [
    ("shift", 0.0, "filter", True, True, True),
    ("shift", 0.0, "filter", False, True, False),
    ("shift", 0.0, "predictor", False, False, False),
    ("shift", 0.0, "predictor", True, True, True),
    ("shift", 1e-2, "predictor", True, True, False),
    ("shift", 0.0, "filter", True, False, True),
    ("delta", 0.0, "filter", True, True, True),
    ("delta", 0.0, "predictor", False, True, True),
    ("delta", 1e-2, "predictor", True, True, True),
    ("delta", 1e-2, "filter", True, True, False),
    ("continuous", 1e-2, "filter", True, True, True),
    ("continuous", 1e-2, "filter", False, True, False),
])
def test_engine_equals_numpy_loop_with_set_point_and_load(form, rho, controller, offset, with_r, with_load):
    plant = _plant()
    N = 100 if form == "continuous" else 300  # the SciPy reference is slow for the CAREs
    e = 0.1 * np.random.default_rng(11).standard_normal((N, 2))
    r = _steps(N, N // 3, 1.0, N // 2, -0.5) if with_r else None
    load = _steps(N, 2 * N // 3, 0.3, N // 5, -0.2) if with_load else None
    theta0 = _theta0(plant, form, offset)
    kw = dict(form=form, rho=rho, controller=controller, offset=offset)
    res = lqgltr.simulate(plant, N=N, noise=e, warmup=0, theta0=theta0, r=r, load=load, **kw)
    y, u, th = ref.run(plant.A, plant.B, e, form, TS, rho=rho, theta0=theta0, controller=controller,
                       offset=offset, r=r, load=load)
    assert np.max(np.abs(y)) < 1e3 and np.max(np.abs(u)) > 0.1
    scale = max(1.0, np.max(np.abs(u)))
    np.testing.assert_allclose(res.y, y, rtol=0, atol=1e-8 * scale)
    np.testing.assert_allclose(res.u, u, rtol=0, atol=1e-8 * scale)
    np.testing.assert_allclose(res.theta, th, rtol=0, atol=1e-9 * max(1.0, np.max(np.abs(th))))
    assert res.theta.shape == (N, 8 + offset, 2)
    if with_r:  # the set point changes the run, and the statistics are those of y - r
        plain = lqgltr.simulate(plant, N=N, noise=e, warmup=0, theta0=theta0, load=load, **kw)
        assert not np.array_equal(plain.u, res.u)
        w0, w1 = res.window
        np.testing.assert_allclose(res.mean, np.mean((res.y - r)[w0 - 1:w1], axis=0), rtol=1e-9, atol=1e-12)


def test_the_predictor_law_is_not_the_filter_law():
    # the same data: the law (16) acts on x̂[t|t-1], one sample later than the filter's x̂[t|t]
    plant = _plant()
    e = 0.1 * np.random.default_rng(2).standard_normal((300, 2))
    th0 = _theta0(plant, "shift", False)
    runs = {c: lqgltr.simulate(plant, N=300, noise=e, warmup=0, theta0=th0, controller=c, form="shift")
            for c in ("filter", "predictor")}
    assert not np.allclose(runs["filter"].u, runs["predictor"].u)


# ---------------------------------------------------------------- zero steady-state error

@pytest.mark.parametrize("form, rho, controller", [
    ("shift", 0.0, "filter"),
    ("shift", 0.0, "predictor"),
    ("delta", 0.0, "filter"),
    ("delta", 0.0, "predictor"),
    ("shift", 1e-2, "filter"),
    ("continuous", 1e-2, "filter"),
])
def test_set_point_and_load_steps_leave_no_steady_state_error_on_any_channel(form, rho, controller):
    # r: 0 -> (1, -0.5) at t = 101, a load (0.3, -0.2) from t = 301, RLS with λ = 1
    plant = _plant()
    r = _steps(N_LONG, 100, 1.0, 100, -0.5)
    load = _steps(N_LONG, 300, 0.3, 300, -0.2)
    res = lqgltr.simulate(plant, form=form, rho=rho, controller=controller, N=N_LONG, seed=3, r=r, load=load,
                          offset=True, window=WINDOW)
    err = res.y[WINDOW[0] - 1:] - r[WINDOW[0] - 1:]
    mean, se = _mean_and_se(err)
    np.testing.assert_allclose(res.mean, mean, rtol=1e-9, atol=1e-12)  # the streamed window mean is y - r's
    assert np.all(np.abs(mean) < 4 * se), (mean, se)
    assert np.all(se < 0.01)  # the check has power: the standard error is small against the steps
    np.testing.assert_allclose(res.var, np.var(err, axis=0), rtol=1e-9)


@pytest.mark.parametrize("form", ["shift", "delta", "continuous"])
def test_without_the_offset_term_a_load_leaves_a_steady_state_error(form):
    # the regulator (r = 0) under a constant load: the model (37) has no constant, so the
    # error settles away from 0 by many standard errors; the offset term removes it
    plant = _plant()
    rho = 1e-2 if form == "continuous" else None
    runs = {off: lqgltr.simulate(plant, form=form, rho=rho, N=N_LONG, seed=5, load=[1.0, -0.6], offset=off,
                                 window=WINDOW) for off in (False, True)}
    m0, se0 = _mean_and_se(runs[False].y[WINDOW[0] - 1:])
    m1, se1 = _mean_and_se(runs[True].y[WINDOW[0] - 1:])
    assert np.max(np.abs(m0) / se0) > 10, (m0, se0)
    assert np.all(np.abs(m1) < 4 * se1), (m1, se1)


def test_monte_carlo_tracks_like_simulate_per_seed():
    plant = _plant()
    r = _steps(600, 100, 2.0, 150, 1.0)
    kw = dict(N=600, window=(301, 600), form="shift", r=r, load=[0.3, 0.0], offset=True)
    mc = lqgltr.monte_carlo(plant, seeds=range(4), **kw)
    for i in (0, 3):
        s = lqgltr.simulate(plant, seed=i, trajectories=False, **kw)
        assert mc.var[i].tobytes() == s.var.tobytes() and mc.ms[i].tobytes() == s.ms.tobytes()
    assert np.all(np.isfinite(mc.var)) and np.all(np.median(mc.var, axis=0) < 0.1)  # the error's, not y's


# ---------------------------------------------------------------- the signals and the controller

def test_signal_forms_are_the_same_run():
    plant = _plant()
    N = 200
    arr = lqgltr.simulate(plant, form="delta", N=N, seed=1, r=np.full((N, 2), 0.7), load=np.full((N, 2), 0.1))
    runs = [
        lqgltr.simulate(plant, form="delta", N=N, seed=1, r=0.7, load=0.1),
        lqgltr.simulate(plant, form="delta", N=N, seed=1, r=[0.7, 0.7], load=(0.1, 0.1)),
        lqgltr.simulate(plant, form="delta", N=N, seed=1, r=lambda t: 0.7, load=lambda t: [0.1, 0.1]),
    ]
    for other in runs:
        np.testing.assert_array_equal(arr.y, other.y)
        np.testing.assert_array_equal(arr.u, other.u)
    seen = []
    lqgltr.simulate(plant, form="delta", N=5, seed=1, r=lambda t: seen.append(t) or [0.0, 1.0])
    assert seen == [1, 2, 3, 4, 5]
    # r = 0 and no offset: the regulator, bit for bit
    base = lqgltr.simulate(plant, form="delta", N=N, seed=1)
    zero = lqgltr.simulate(plant, form="delta", N=N, seed=1, r=0.0, load=[0.0, 0.0])
    np.testing.assert_array_equal(base.y, zero.y)
    np.testing.assert_array_equal(base.u, zero.u)


@pytest.mark.parametrize("form, kw", [
    ("shift", {}),
    ("shift", {"controller": "predictor"}),
    ("delta", {"rho": 1e-2}),
    ("continuous", {"rho": 1e-2}),
])
def test_controller_step_with_set_point_equals_simulate(form, kw):
    plant = _plant()
    N = 250
    e = 0.1 * np.random.default_rng(2).standard_normal((N, 2))
    r, load = _steps(N, 80, 1.5, 100, -1.0), _steps(N, 150, -0.4, 170, 0.2)
    sim = lqgltr.simulate(plant, form=form, N=N, noise=e, seed=9, r=r, load=load, offset=True, **kw)
    ctl = lqgltr.AdaptiveController(form=form, Ts=TS, offset=True, seed=9, p=2, **kw)
    assert ctl.tracking and ctl.theta.shape == (9, 2)
    # fed the outputs of the simulated plant, the controller makes the simulation's inputs, bit for bit
    u = np.array([ctl.step(sim.y[t], r=r[t]) for t in range(N)])
    assert u.tobytes() == sim.u.tobytes()
    assert np.max(np.abs(u)) > 0.1


def test_controller_enters_set_point_mode_with_the_first_nonzero_r():
    ctl = lqgltr.AdaptiveController(form="shift", Ts=TS, p=2)
    ctl.step([0.1, 0.0])
    ctl.step([0.2, 0.1], r=[0.0, 0.0])
    ctl.step([0.2, 0.1], r=0.0)
    assert not ctl.tracking
    ctl.step([0.2, 0.1], r=[0.0, 1.0])
    assert ctl.tracking
    assert lqgltr.AdaptiveController(form="shift", Ts=TS, p=2, offset=True).theta.shape == (9, 2)


@pytest.mark.parametrize("form, kw", [("shift", {"controller": "predictor"}), ("delta", {"rho": 1e-2}),
                                      ("continuous", {"rho": 1e-2})])
def test_pickled_mid_run_in_set_point_mode_continues_bit_for_bit(form, kw):
    rng = np.random.default_rng(4)
    ctl = lqgltr.AdaptiveController(form=form, Ts=TS, p=2, offset=True, seed=2, warmup=20, **kw)
    for _ in range(60):
        ctl.step(rng.normal(0.0, 0.1, 2), r=[1.0, -1.0])
    twin = pickle.loads(pickle.dumps(ctl))
    flat = lqgltr.AdaptiveController(form=form, Ts=TS, p=2, offset=True, seed=77, warmup=20, **kw)
    flat.set_state(ctl.get_state())
    assert twin.tracking and flat.tracking
    for _ in range(60):
        y = rng.normal(0.0, 0.1, 2)
        a, b, c = ctl.step(y, r=[0.5, 0.2]), twin.step(y, r=[0.5, 0.2]), flat.step(y, r=[0.5, 0.2])
        assert a.tobytes() == b.tobytes() == c.tobytes()
    np.testing.assert_array_equal(ctl.theta, twin.theta)


# ---------------------------------------------------------------- typed errors

@pytest.mark.parametrize("kwargs, exc", [
    (dict(r=np.zeros(3)), lqgltr.ShapeError),
    (dict(r=np.zeros((300, 3))), lqgltr.ShapeError),
    (dict(r=np.zeros((299, 2))), lqgltr.ShapeError),
    (dict(r=np.zeros((2, 300))), lqgltr.ShapeError),
    (dict(load=np.full((300, 2), np.nan)), lqgltr.NonFiniteError),
    (dict(r=[1.0, float("inf")]), lqgltr.NonFiniteError),
    (dict(r="up"), lqgltr.InvalidParameterError),
    (dict(r=lambda t: 1 / 0), lqgltr.InvalidParameterError),
    (dict(r=lambda t: [1.0, 2.0, 3.0]), lqgltr.ShapeError),
    (dict(r=[0.0, 2e100]), lqgltr.InvalidParameterError),
    (dict(offset=True, method="rpem", nc=1), lqgltr.InvalidParameterError),
    (dict(offset=True, theta0=np.zeros((8, 2))), lqgltr.ShapeError),
    (dict(controller="smith"), lqgltr.InvalidParameterError),
])
def test_bad_signals_and_settings_raise_typed_errors(kwargs, exc):
    with pytest.raises(exc):
        lqgltr.simulate(_plant(), form="shift", N=300, **kwargs)


def test_bad_set_points_raise_typed_errors_elsewhere():
    with pytest.raises(lqgltr.ShapeError):
        lqgltr.monte_carlo(_plant(), seeds=range(2), N=50, r=np.zeros((50, 3)))
    with pytest.raises(lqgltr.InvalidParameterError, match="1e\\+?100"):
        lqgltr.monte_carlo(_plant(), seeds=range(2), N=50, load=[3e100, 0.0])
    ctl = lqgltr.AdaptiveController(form="shift", Ts=TS, p=2)
    with pytest.raises(lqgltr.NonFiniteError):
        ctl.step([0.1, 0.0], r=[float("nan"), 0.0])
    with pytest.raises(lqgltr.ShapeError):
        ctl.step([0.1, 0.0], r=[1.0, 2.0, 3.0])
    with pytest.raises(lqgltr.InvalidParameterError):
        ctl.step([0.1, 0.0], r="1")


def test_a_design_held_when_the_set_point_first_comes_tracks_it():
    # a controller that was a regulator enters set-point mode at t = 20 in a sample whose
    # redesign is refused (a non-finite estimate injected): the held design, accepted as a
    # regulator's, must still give the set point's steady state. The same controller in
    # set-point mode from the start (a set point of 1e-300 before t = 20) is the reference.
    plant = _plant()
    th = _mimo_model._join_theta(plant.A, plant.B, np.zeros((0, 2, 2)))
    kw = dict(form="shift", Ts=TS, order=2, p=2, estimate=False, theta0=th, warmup=0, rho=1e-2)
    late, early = lqgltr.AdaptiveController(**kw), lqgltr.AdaptiveController(**kw)
    nan = np.full((8, 2), np.nan)
    for t, y in enumerate(np.random.default_rng(1).normal(0.0, 0.1, (30, 2))):
        if t == 20:
            late._inject_theta(nan)
            early._inject_theta(nan)
        ua = late.step(y, r=[1.0, -0.5] if t >= 20 else None)
        ub = early.step(y, r=[1.0, -0.5] if t >= 20 else [1e-300, 0.0])
        np.testing.assert_allclose(ua, ub, rtol=1e-9, atol=1e-12)
    assert late.safeguards["nonfinite_estimate"] == 1 and late.tracking
