"""Variable forgetting (Fortescue, Kershenbaum and Ydstie, 1981) in the loop's estimator.

The reference is the textbook covariance-form RLS written here in NumPy, with the factor
``λ(t) = max(λ, 1 − ε²/(Σ0 (1 + φᵀPφ)))`` and the trace bound
``λ_eff = min(1, max(λ(t), tr P / max_trace))``, run on the loop's own recorded ``y`` and
``u``: the estimate of every sample agrees to rounding (the core updates U-D factors).
"""

import numpy as np
import pytest

import lqgltr
from lqgltr.paper import paper_plant

TS = 0.5


def rls_variable_forgetting(y, u, n, lam_min, info, P0=100.0, max_trace_factor=1e4):
    """Shift-form ARX RLS of order n with variable forgetting; θ after each sample."""
    d = 2 * n
    theta, P = np.zeros(d), P0 * np.eye(d)
    max_trace = max_trace_factor * np.trace(P)
    out, lams = np.empty((len(y), d)), np.empty(len(y))
    for t in range(len(y)):
        phi = np.array([-y[t - k] if t - k >= 0 else 0.0 for k in range(1, n + 1)]
                       + [u[t - k] if t - k >= 0 else 0.0 for k in range(1, n + 1)])
        eps = y[t] - phi @ theta
        q = phi @ P @ phi
        lam = max(lam_min, 1.0 - eps * eps / (info * (1.0 + q))) if info > 0 else lam_min
        lam = min(1.0, max(lam, np.trace(P) / max_trace)) if lam_min < 1 else 1.0
        k = P @ phi / (lam + q)
        theta = theta + k * eps
        P = (P - np.outer(k, phi @ P)) / lam
        out[t], lams[t] = theta, lam
    return out, lams


@pytest.mark.parametrize("lam_min, info", [(0.95, 5.0), (0.9, 50.0), (0.98, 0.5)])
def test_the_estimate_is_the_covariance_form_recursion_with_the_variable_factor(lam_min, info):
    r = lqgltr.simulate(paper_plant(TS), form="shift", N=1500, seed=3, forgetting=lam_min, variable_forgetting=info)
    ref, lams = rls_variable_forgetting(r.y, r.u, 2, lam_min, info)
    np.testing.assert_allclose(r.theta, ref, rtol=1e-7, atol=1e-9)
    # the factor did vary, within its bounds
    assert lam_min <= lams.min() < lams.max() - 1e-3 and lams.max() <= 1.0
    # and the constant factor gives other estimates
    const = lqgltr.simulate(paper_plant(TS), form="shift", N=1500, seed=3, forgetting=lam_min)
    assert np.abs(const.theta - r.theta).max() > 1e-3


def test_a_large_information_constant_is_no_forgetting_and_zero_is_the_constant_factor():
    plant = paper_plant(TS)
    base = lqgltr.simulate(plant, form="delta", N=800, seed=1, forgetting=0.97)
    zero = lqgltr.simulate(plant, form="delta", N=800, seed=1, forgetting=0.97, variable_forgetting=0.0)
    assert zero.y.tobytes() == base.y.tobytes()
    none = lqgltr.simulate(plant, form="delta", N=800, seed=1)
    huge = lqgltr.simulate(plant, form="delta", N=800, seed=1, forgetting=0.97, variable_forgetting=1e300)
    assert huge.y.tobytes() == none.y.tobytes()  # λ(t) = 1 exactly


@pytest.mark.parametrize("form", ["shift", "delta", "continuous"])
def test_variable_forgetting_through_controller_and_monte_carlo_is_simulate(form):
    plant = paper_plant(TS)
    kw = dict(form=form, forgetting=0.95, variable_forgetting=20.0)
    e = np.random.default_rng(0).normal(0.0, np.sqrt(0.1), 400)
    sim = lqgltr.simulate(plant, N=400, noise=e, seed=2, **kw)
    ctl = lqgltr.AdaptiveController(Ts=TS, seed=2, **kw)
    assert ctl.config.variable_forgetting == 20.0
    sched = lqgltr.PlantSchedule(plant)
    stepped = sched.stepper()
    u = [stepped.push_input(ctl.step(stepped.output(v))) for v in e]
    assert len(u) == 400 and ctl.theta.tobytes() == sim.theta_final.tobytes()
    mc = lqgltr.monte_carlo(plant, seeds=[2, 3], N=400, **kw)
    assert mc.var[0] == lqgltr.simulate(plant, N=400, seed=2, **kw).var
    # pickled mid-run, the copy continues bit for bit
    import pickle

    twin = pickle.loads(pickle.dumps(ctl))
    assert twin.step(0.3) == ctl.step(0.3)


@pytest.mark.parametrize("kw, exc", [
    (dict(variable_forgetting=-1.0, forgetting=0.9), lqgltr.InvalidParameterError),
    (dict(variable_forgetting=float("nan"), forgetting=0.9), lqgltr.NonFiniteError),
    (dict(variable_forgetting=float("inf"), forgetting=0.9), lqgltr.NonFiniteError),
    (dict(variable_forgetting=10.0), lqgltr.InvalidParameterError),  # forgetting = 1: nothing to vary
    (dict(variable_forgetting="10", forgetting=0.9), lqgltr.InvalidParameterError),
    (dict(variable_forgetting=True, forgetting=0.9), lqgltr.InvalidParameterError),
])
def test_bad_variable_forgetting_is_a_typed_error(kw, exc):
    with pytest.raises(exc, match="variable_forgetting"):
        lqgltr.LoopConfig(Ts=TS, **kw)
    with pytest.raises(exc):
        lqgltr.simulate(paper_plant(TS), N=10, **kw)


def test_in_a_stretch_without_excitation_variable_forgetting_does_not_wind_up():
    # an ARX plant excited for 2000 samples, then 10⁶ samples in which nothing moves
    rng = np.random.default_rng(0)
    n1, n2 = 2000, 10**6
    u = np.r_[rng.normal(size=n1), np.zeros(n2)]
    y = np.zeros(n1 + n2)
    e = rng.normal(0.0, 0.3, n1)
    for t in range(n1):
        y[t] = e[t] + (1.2 * y[t - 1] - 0.5 * y[t - 2] + u[t - 1] + 0.4 * u[t - 2] if t >= 2 else 0.0)
    traces = {}
    for lam, info in [(1.0, 0.0), (0.99, 0.0), (0.99, 10.0), (0.95, 1.0)]:
        est = lqgltr.Estimator(2, 2, forgetting=lam, variable_forgetting=info)
        assert est.variable_forgetting == info
        est.run(y[:n1], u[:n1], [0.0])
        before = np.trace(est.P)
        est.run(y[n1:], u[n1:], [u[n1 - 1]])
        traces[lam, info] = (before, np.trace(est.P))
    # the constant factor winds P up to the trace bound (10⁴ tr P0 = 4e6) ...
    assert traces[0.99, 0.0][1] > 1e6 * traces[0.99, 0.0][0]
    # ... variable forgetting forgets only what the data bring in: P stays where it was
    for key in [(0.99, 10.0), (0.95, 1.0)]:
        before, after = traces[key]
        assert after <= before * (1 + 1e-9)
    est = lqgltr.Estimator(2, 2, forgetting=0.9, variable_forgetting=3.0)
    est.update(0.1, 0.0)
    import pickle

    twin = pickle.loads(pickle.dumps(est))
    assert twin.variable_forgetting == 3.0 and twin.update(0.2, 0.1) == est.update(0.2, 0.1)
    with pytest.raises(lqgltr.InvalidParameterError, match="below 1"):
        lqgltr.Estimator(2, 2, variable_forgetting=3.0)
