"""Time-varying plants (lqgltr.PlantSchedule) through simulate and monte_carlo.

The references are independent of the core: the plant's difference equation (37) written
here in NumPy with the coefficients the schedule states, stepped against an
AdaptiveController; the keyframe plants' own coefficients; NumPy's polynomial roots for
the drift's stability; the minimum-variance level σe² of a minimum-phase ARX plant with
one sample of delay.
"""

import pickle

import numpy as np
import pytest

import lqgltr
from lqgltr import mimo
from lqgltr.paper import paper_plant

TS = 0.5


def other_plant(sigma2=0.1):
    # (s + 2) / ((s + 1.5)(s² + 2 s + 2)): another zero and complex, damped poles
    return lqgltr.ARMAX.from_continuous([1, 2], np.polymul([1, 1.5], [1, 2.0, 2.0]), Ts=TS, sigma2=sigma2)


def switched(t_switch=200, **kw):
    return lqgltr.PlantSchedule([(0, paper_plant(TS)), (t_switch, other_plant())], **kw)


def armax_by_hand(ctl, rows, orders, e, load=None):
    """The ARMAX plant (37) with the coefficients ``rows[t]`` producing ``y[t]``, in the
    core's order of operations, driven by ``ctl.step``."""
    na, nb, nc = orders
    N = len(e)
    y, u = np.zeros(N), np.zeros(N)
    for t in range(N):
        a, b, c = rows[t, :na], rows[t, na:na + nb], rows[t, na + nb:]
        yt = e[t]
        for i in range(na):
            if t - 1 - i >= 0:
                yt -= a[i] * y[t - 1 - i]
        for i in range(nb):
            if t - 1 - i >= 0:
                yt += b[i] * u[t - 1 - i]
        for i in range(nc):
            if t - 1 - i >= 0:
                yt += c[i] * e[t - 1 - i]
        y[t] = yt
        u[t] = ctl.step(yt)
    return y, u


@pytest.mark.parametrize("form", ["shift", "delta", "continuous"])
@pytest.mark.parametrize("kind", ["step", "linear", "drift"])
def test_a_scheduled_plant_through_simulate_is_the_schedule_stepped_by_hand(form, kind):
    kw = dict(step={}, linear=dict(interpolation="linear"), drift=dict(drift=2e-3, drift_seed=5))[kind]
    sched = switched(150, **kw)
    N = 400
    e = np.random.default_rng(3).normal(0.0, np.sqrt(0.1), N)
    sim = lqgltr.simulate(sched, form=form, N=N, noise=e, seed=11, forgetting=0.99)
    rows = sched.coefficients(np.arange(1, N + 1))
    ctl = lqgltr.AdaptiveController(form=form, Ts=TS, seed=11, forgetting=0.99)
    y, u = armax_by_hand(ctl, rows, sched.orders, e)
    assert y.tobytes() == sim.y.tobytes()
    assert u.tobytes() == sim.u.tobytes()
    assert ctl.safeguards == sim.safeguards


def test_the_schedule_states_each_keyframe_plant_and_the_path_is_recorded():
    a, b = paper_plant(TS), other_plant()
    sched = switched(200)
    rows = sched.coefficients(np.arange(1, 401))
    np.testing.assert_array_equal(rows[:199], np.tile(np.r_[a.a, a.b], (199, 1)))  # t = 1 … 199
    np.testing.assert_array_equal(rows[199:], np.tile(np.r_[b.a, b.b], (201, 1)))  # t = 200 …
    r = lqgltr.simulate(sched, form="shift", order=3, N=400, decimate=7)
    np.testing.assert_array_equal(r.plant_theta, rows[r.t - 1])
    assert r.theta.shape == r.plant_theta.shape
    # a fixed plant records none
    assert lqgltr.simulate(a, N=20).plant_theta is None
    # linear: halfway between the keyframes at the midpoint, each keyframe at its time
    lin = lqgltr.PlantSchedule([(0, a), (100, b)], interpolation="linear")
    rows = lin.coefficients([50, 100, 150])
    np.testing.assert_allclose(rows[0], 0.5 * (np.r_[a.a, a.b] + np.r_[b.a, b.b]), rtol=0, atol=1e-15)
    np.testing.assert_array_equal(rows[1], np.r_[b.a, b.b])
    np.testing.assert_array_equal(rows[2], np.r_[b.a, b.b])
    mid = lin.plant_at(50)
    assert isinstance(mid, lqgltr.ARMAX) and mid.sigma2 == a.sigma2 and mid.Ts == TS


def test_plants_of_different_orders_are_padded_with_zeros():
    low = lqgltr.ARMAX([-0.5], [1.0], [0.4], sigma2=0.2, Ts=1.0)
    high = lqgltr.ARMAX([-0.9, 0.2], [1.0, 0.3, 0.1], sigma2=0.2, Ts=1.0)
    sched = lqgltr.PlantSchedule([(0, low), (10, high)])
    assert sched.orders == (2, 3, 1) and sched.n_coefficients == 6
    np.testing.assert_array_equal(sched.coefficients([1])[0], [-0.5, 0.0, 1.0, 0.0, 0.0, 0.4])
    np.testing.assert_array_equal(sched.coefficients([10])[0], [-0.9, 0.2, 1.0, 0.3, 0.1, 0.0])
    N = 60
    e = np.random.default_rng(0).normal(0.0, np.sqrt(0.2), N)
    sim = lqgltr.simulate(sched, form="shift", N=N, noise=e, seed=2, order=2, method="rplr", nc=1)
    ctl = lqgltr.AdaptiveController(form="shift", Ts=1.0, seed=2, order=2, method="rplr", nc=1)
    y, u = armax_by_hand(ctl, sched.coefficients(np.arange(1, N + 1)), sched.orders, e)
    assert y.tobytes() == sim.y.tobytes() and u.tobytes() == sim.u.tobytes()


def test_after_a_switch_the_loop_with_forgetting_returns_near_the_minimum_variance():
    # σe² is the minimum variance of a minimum-phase ARX plant with one sample of delay
    a, b = paper_plant(TS), other_plant()
    assert a.is_minimum_phase() and b.is_minimum_phase()
    sched = lqgltr.PlantSchedule([(0, a), (3000, b)])
    mc = lqgltr.monte_carlo(sched, seeds=8, N=6000, window=(4001, 6000), form="delta", forgetting=0.99)
    assert not mc.diverged.any()
    assert np.median(mc.var) < 1.2 * 0.1
    before = lqgltr.monte_carlo(sched, seeds=8, N=3000, window=(2001, 3000), form="delta", forgetting=0.99)
    assert np.median(before.var) < 1.2 * 0.1
    # a switch to a plant of four times the gain: the loop without forgetting (λ = 1)
    # re-converges more slowly, and has the larger burst after the switch
    big = lqgltr.ARMAX.from_continuous([4, 8], np.polymul([1, 1.5], [1, 2.0, 2.0]), Ts=TS, sigma2=0.1)
    sched = lqgltr.PlantSchedule([(0, a), (3000, big)])
    runs = {lam: [lqgltr.monte_carlo(sched, seeds=8, N=6000, window=w, form="delta", forgetting=lam)
                  for w in ((3001, 3500), (4001, 6000))] for lam in (0.99, 1.0)}
    burst, settled = ({lam: np.median(runs[lam][k].var) for lam in runs} for k in (0, 1))
    assert settled[0.99] < 1.2 * 0.1 and settled[0.99] < settled[1.0]
    assert burst[0.99] < burst[1.0]


def test_monte_carlo_of_a_schedule_is_simulate_seed_by_seed():
    sched = switched(100, drift=1e-3, drift_seed=2)
    mc = lqgltr.monte_carlo(sched, seeds=[4, 5, 6], N=300, form="delta", threads=2)
    for k, s in enumerate([4, 5, 6]):
        r = lqgltr.simulate(sched, form="delta", N=300, seed=s)
        assert mc.var[k] == r.var and mc.ms_u[k] == r.ms_u
    mc1 = lqgltr.monte_carlo(sched, seeds=[4, 5, 6], N=300, form="delta", threads=1)
    np.testing.assert_array_equal(mc.var, mc1.var)


@pytest.mark.parametrize("p", [1, 2])
def test_drift_keeps_the_plant_stable_and_minimum_phase_when_asked(p):
    if p == 1:
        plant = lqgltr.ARMAX([-1.5, 0.7], [1.0, 0.5], sigma2=0.1, Ts=1.0)
    else:
        plant = mimo.MimoARMAX([[[-0.5, 0.1], [0.0, -0.4]]], [[[1.0, 0.2], [0.1, 1.0]], [[0.3, 0.0], [0.0, 0.2]]],
                               Sigma=0.1, Ts=1.0)
    sched = lqgltr.PlantSchedule(plant, drift=0.02, drift_seed=3, keep_minimum_phase=True)
    N = 20000
    rows = sched.coefficients(np.arange(1, N + 1))
    moved = np.any(np.diff(rows, axis=0) != 0, axis=1).mean()
    assert 0.2 < moved < 1.0  # the walk moves, and some steps were refused
    for t in range(0, N, 97):
        pl = sched.plant_at(t + 1)
        assert np.all(np.abs(pl.poles()) < 1.0), t
        assert np.all(np.abs(pl.zeros()) < 1.0), t
    # the same seed, the same path; another seed, another path
    def path(seed):
        return lqgltr.PlantSchedule(plant, drift=0.02, drift_seed=seed, keep_minimum_phase=True).coefficients(
            np.arange(1, N + 1))

    np.testing.assert_array_equal(rows, path(3))
    assert not np.array_equal(rows, path(4))
    # without the checks the same walk leaves the stable set
    free = lqgltr.PlantSchedule(plant, drift=0.02, drift_seed=3, keep_stable=False)
    ends = free.plant_at(N)
    assert np.max(np.abs(ends.poles())) > 1.0


def test_a_2x2_switched_plant_through_simulate_is_the_switch_stepped_by_hand():
    A1 = np.array([[[-0.5, 0.1], [0.0, -0.4]]])
    A2 = np.array([[[-0.7, 0.0], [0.2, -0.3]]])
    B1 = np.array([[[1.0, 0.2], [0.1, 1.0]]])
    B2 = np.array([[[0.8, -0.1], [0.0, 1.2]]])
    pa, pb = mimo.MimoARMAX(A1, B1, Sigma=0.1, Ts=1.0), mimo.MimoARMAX(A2, B2, Sigma=0.1, Ts=1.0)
    sched = lqgltr.PlantSchedule([(0, pa), (60, pb)])
    assert sched.p == 2
    N = 150
    e = np.random.default_rng(1).normal(0.0, np.sqrt(0.1), (N, 2))
    sim = lqgltr.simulate(sched, form="shift", order=1, N=N, noise=e, seed=7)
    assert sim.y.shape == (N, 2) and sim.plant_theta.shape == (N, 4, 2)
    ctl = lqgltr.AdaptiveController("shift", 1.0, 1, p=2, seed=7)
    y, u = np.zeros((N, 2)), np.zeros((N, 2))
    for t in range(N):
        A, B = (A1[0], B1[0]) if t + 1 < 60 else (A2[0], B2[0])
        y[t] = e[t] + (-A @ y[t - 1] + B @ u[t - 1] if t else 0.0)
        u[t] = ctl.step(y[t])
    np.testing.assert_allclose(y, sim.y, rtol=0, atol=1e-12 * max(1.0, np.abs(y).max()))
    np.testing.assert_allclose(u, sim.u, rtol=0, atol=1e-12 * max(1.0, np.abs(u).max()))
    # the recorded Θ of the true plant: column i the model of output i, [A1 | B1] blocks
    th = sim.plant_theta
    np.testing.assert_array_equal(th[0], np.vstack([A1[0].T, B1[0].T]))
    np.testing.assert_array_equal(th[-1], np.vstack([A2[0].T, B2[0].T]))
    # without trajectories: no rows, in the same layout
    quiet = lqgltr.simulate(sched, form="shift", order=1, N=N, noise=e, seed=7, trajectories=False)
    assert quiet.plant_theta.shape == (0, 4, 2) and quiet.var.tobytes() == sim.var.tobytes()


def test_a_schedule_pickles_and_states_itself():
    sched = switched(100, interpolation="linear", drift=1e-3, drift_seed=9)
    back = pickle.loads(pickle.dumps(sched))
    assert back == sched
    np.testing.assert_array_equal(back.coefficients([1, 50, 300]), sched.coefficients([1, 50, 300]))
    assert "PlantSchedule(p=1, times=[0, 100]" in repr(sched)
    assert sched.Ts == TS and sched.sigma2 == 0.1 and sched.shape == (1, 1)


@pytest.mark.parametrize("make, exc, match", [
    (lambda: lqgltr.PlantSchedule([(1, paper_plant(TS))]), lqgltr.InvalidParameterError, "t = 0"),
    (lambda: lqgltr.PlantSchedule([(0, paper_plant(TS)), (0, other_plant())]), lqgltr.InvalidParameterError,
     "increase"),
    (lambda: lqgltr.PlantSchedule([(0, paper_plant(TS)), (5.0, other_plant())]), lqgltr.InvalidParameterError,
     "integer"),
    (lambda: lqgltr.PlantSchedule([(0, paper_plant(TS)), (-5, other_plant())]), lqgltr.InvalidParameterError,
     "t"),
    (lambda: lqgltr.PlantSchedule([]), lqgltr.InvalidParameterError, "at least one"),
    (lambda: lqgltr.PlantSchedule("plant"), lqgltr.InvalidParameterError, "sequence"),
    (lambda: lqgltr.PlantSchedule([paper_plant(TS)]), lqgltr.InvalidParameterError, "pair"),
    (lambda: lqgltr.PlantSchedule([(0, paper_plant(TS)), (9, other_plant(0.2))]), lqgltr.InvalidParameterError,
     "noise variance"),
    (lambda: lqgltr.PlantSchedule([(0, paper_plant(TS)), (9, paper_plant(0.2))]), lqgltr.InvalidParameterError,
     "sampling periods"),
    (lambda: lqgltr.PlantSchedule([(0, paper_plant(TS)), (9, paper_plant(TS).innovation_form())]),
     lqgltr.InvalidParameterError, "ARMAX"),
    (lambda: lqgltr.PlantSchedule([(0, paper_plant(TS)), (9, mimo.MimoARMAX([[[0.5]]], [[[1.0]]]))]),
     lqgltr.InvalidParameterError, "mix"),
    (lambda: switched(interpolation="cubic"), lqgltr.InvalidParameterError, "interpolation"),
    (lambda: switched(drift=-1.0), lqgltr.InvalidParameterError, "drift"),
    (lambda: switched(drift=float("nan")), lqgltr.NonFiniteError, "drift"),
    (lambda: switched(drift_seed=-1), lqgltr.InvalidParameterError, "drift_seed"),
    (lambda: switched(keep_stable="yes"), lqgltr.InvalidParameterError, "keep_stable"),
    (lambda: switched().coefficients([0]), lqgltr.InvalidParameterError, "1-based"),
    (lambda: switched().coefficients([5, 3]), lqgltr.InvalidParameterError, "non-decreasing"),
    (lambda: switched().coefficients([1.5]), lqgltr.InvalidParameterError, "integer"),
    (lambda: lqgltr.simulate(switched(), N=10, continuous_impl="hybrid", form="continuous"),
     lqgltr.InvalidParameterError, "continuous"),
])
def test_bad_schedules_are_typed_errors(make, exc, match):
    with pytest.raises(exc, match=match):
        make()


def test_a_sweep_over_switch_times_is_monte_carlo_per_schedule(tmp_path):
    plants = {f"switch at {t}": switched(t) for t in (100, 250)}
    df = lqgltr.sweep(plants, {"form": ["shift", "delta"]}, seeds=3, N=400, progress=False, out=tmp_path / "s")
    assert len(df) == 2 * 2 * 3
    for name, sched in plants.items():
        for form in ("shift", "delta"):
            rows = df[(df["plant"] == name) & (df["form"] == form)].sort_values("seed")
            mc = lqgltr.monte_carlo(sched, seeds=3, N=400, form=form)
            np.testing.assert_array_equal(rows["var"].to_numpy(), mc.var)
    # the study on disk rebuilds the schedules: running it again reads it back
    again = lqgltr.sweep(plants, {"form": ["shift", "delta"]}, seeds=3, N=400, progress=False, out=tmp_path / "s")
    np.testing.assert_array_equal(np.sort(again["var"].to_numpy()), np.sort(df["var"].to_numpy()))
    with pytest.raises(lqgltr.errors.SweepSpecError):
        lqgltr.sweep(lqgltr.PlantSchedule(mimo.MimoARMAX([[[0.5]]], [[[1.0]]], Ts=1.0)), {}, seeds=1, N=50,
                     progress=False)


@pytest.mark.parametrize("p", [1, 2])
def test_the_stepper_around_a_controller_is_simulate(p):
    if p == 1:
        sched = switched(120, interpolation="linear", drift=1e-3, drift_seed=3)
        kw = dict(form="delta")
        ctl = lqgltr.AdaptiveController(form="delta", Ts=TS, seed=5)
    else:
        pa = mimo.MimoARMAX([[[-0.5, 0.1], [0.0, -0.4]]], [[[1.0, 0.2], [0.1, 1.0]]], Sigma=0.1, Ts=1.0)
        pb = mimo.MimoARMAX([[[-0.7, 0.0], [0.2, -0.3]]], [[[0.8, -0.1], [0.0, 1.2]]], Sigma=0.1, Ts=1.0)
        sched = lqgltr.PlantSchedule([(0, pa), (60, pb)], drift=1e-3)
        kw = dict(form="shift", order=1)
        ctl = lqgltr.AdaptiveController("shift", 1.0, 1, p=2, seed=5)
    N = 3000  # more than one block of the path
    e = np.random.default_rng(4).normal(0.0, np.sqrt(0.1), (N, p) if p > 1 else N)
    sim = lqgltr.simulate(sched, N=N, noise=e, seed=5, **kw)
    plant = sched.stepper()
    y = np.array([0.0])
    ys, us = [], []
    for t in range(N):
        y = plant.output(e[t])
        u = ctl.step(y)
        plant.push_input(u)
        ys.append(y)
        us.append(u)
    assert plant.t == N
    assert np.asarray(ys).tobytes() == sim.y.tobytes()
    assert np.asarray(us).tobytes() == sim.u.tobytes()
    plant.output(e[0])
    with pytest.raises(lqgltr.InvalidParameterError, match="push_input"):
        plant.output(e[0])
    plant.push_input(np.zeros(p) if p > 1 else 0.0)
    with pytest.raises(lqgltr.InvalidParameterError, match="output"):
        plant.push_input(np.zeros(p) if p > 1 else 0.0)
    if p > 1:
        plant.output(e[0])
        with pytest.raises(lqgltr.ShapeError):
            plant.push_input(np.zeros(p + 1))
