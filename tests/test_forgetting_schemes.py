"""Directional forgetting (Kulhavý), covariance resetting and the trace bound in the loop's
estimator and configuration.

The references are written here in NumPy in covariance form:

- directional forgetting, ``P̄ = P + (1−λ)/(λ ψᵀPψ) · PψψᵀP`` (cut so that
  ``tr P̄ ≤ max_trace``), then the update ``K = P̄ψ/(1 + ψᵀP̄ψ)``, ``P = P̄ − KψᵀP̄``;
  its information form is ``P⁻¹ ← P⁻¹ − (1−λ) ψψᵀ/(ψᵀPψ) + ψψᵀ``;
- covariance resetting, the textbook RLS with ``P ← P0`` whenever an update leaves
  ``tr P`` below the threshold.

The core updates U-D factors, so the estimates agree to rounding.
"""

import pickle

import numpy as np
import pytest

import lqgltr
from lqgltr import estimation as est_mod
from lqgltr.paper import paper_plant

TS = 0.5


def regressor(y, u, t, n):
    return np.array([-y[t - k] if t - k >= 0 else 0.0 for k in range(1, n + 1)]
                    + [u[t - k] if t - k >= 0 else 0.0 for k in range(1, n + 1)])


def rls_directional(y, u, n, lam, P0=100.0, max_trace=None):
    """Shift-form ARX RLS of order n with directional forgetting; θ after each sample, the
    largest tr P̄ and the number of samples whose forgetting the trace bound cut."""
    d = 2 * n
    theta, P = np.zeros(d), P0 * np.eye(d)
    bound = 1e4 * np.trace(P) if max_trace is None else max_trace
    out, top, cut = np.empty((len(y), d)), 0.0, 0
    for t in range(len(y)):
        psi = regressor(y, u, t, n)
        eps = y[t] - psi @ theta
        a = P @ psi
        q = psi @ a
        if q > 0:
            c = (1.0 - lam) / (lam * q)
            limit = max(0.0, (bound - np.trace(P)) / (a @ a))
            cut += limit < c
            P = P + min(c, limit) * np.outer(a, a)
        top = max(top, np.trace(P))
        k = P @ psi / (1.0 + psi @ P @ psi)
        theta = theta + k * eps
        P = P - np.outer(k, psi @ P)
        out[t] = theta
    return out, top, cut


def rls_reset(y, u, n, below, lam=1.0, P0=100.0):
    """Shift-form ARX RLS of order n, factor λ, with P reset to P0 I when tr P < below."""
    d = 2 * n
    theta, P = np.zeros(d), P0 * np.eye(d)
    out, resets = np.empty((len(y), d)), 0
    for t in range(len(y)):
        psi = regressor(y, u, t, n)
        eps = y[t] - psi @ theta
        k = P @ psi / (lam + psi @ P @ psi)
        theta = theta + k * eps
        P = (P - np.outer(k, psi @ P)) / lam
        if np.trace(P) < below:
            P, resets = P0 * np.eye(d), resets + 1
        out[t] = theta
    return out, resets


def arx_record(n_samples, seed, hold_from=None):
    """An excited ARX record (a1 = -1.2, a2 = 0.5, b1 = 1, b2 = 0.4); from `hold_from` on the
    input is held at 1 and the noise is off: the regressor settles to one constant direction."""
    rng = np.random.default_rng(seed)
    u = rng.normal(size=n_samples)
    e = rng.normal(0.0, 0.3, n_samples)
    if hold_from is not None:
        u[hold_from:], e[hold_from:] = 1.0, 0.0
    y = np.zeros(n_samples)
    for t in range(n_samples):
        y[t] = e[t] + (1.2 * y[t - 1] - 0.5 * y[t - 2] + u[t - 1] + 0.4 * u[t - 2] if t >= 2 else 0.0)
    return y, u


def run_estimator(est, y, u):
    return est.run(y, u, [0.0])


@pytest.mark.parametrize("lam", [0.9, 0.98, 0.995])
def test_directional_forgetting_is_the_covariance_form_recursion(lam):
    r = lqgltr.simulate(paper_plant(TS), form="shift", N=1500, seed=4, forgetting=lam, directional_forgetting=True)
    ref, _, _ = rls_directional(r.y, r.u, 2, lam)
    np.testing.assert_allclose(r.theta, ref, rtol=1e-7, atol=1e-9)
    # the constant factor of the same λ gives other estimates
    const = lqgltr.simulate(paper_plant(TS), form="shift", N=1500, seed=4, forgetting=lam)
    assert np.abs(const.theta - r.theta).max() > 1e-4


def test_directional_forgetting_with_the_trace_bound_active_is_the_reference():
    y, u = arx_record(3000, 2, hold_from=1000)
    est = lqgltr.Estimator(2, 2, forgetting=0.5, directional_forgetting=True, P0=1.0, max_trace=4.5)
    got = run_estimator(est, y, u)
    ref, top, cut = rls_directional(y, u, 2, 0.5, P0=1.0, max_trace=4.5)
    np.testing.assert_allclose(got, ref, rtol=1e-7, atol=1e-9)
    assert cut >= 1 and top <= 4.5 * (1 + 1e-12)  # the bound did cut, and held


def test_one_step_is_the_information_form_of_directional_forgetting():
    # P⁻¹ after one update = P0⁻¹ − (1−λ) ψψᵀ/(ψᵀP0ψ) + ψψᵀ, for a full prior matrix
    rng = np.random.default_rng(5)
    for _ in range(20):
        L = rng.normal(size=(4, 4))
        P0 = L @ L.T + 0.5 * np.eye(4)
        lam = rng.uniform(0.5, 0.999)
        est = lqgltr.Estimator(2, 2, forgetting=lam, directional_forgetting=True, P0=P0)
        y2, u2 = rng.normal(size=2), rng.normal(size=3)
        # two samples of history, then the sample whose regressor is ψ
        est.update(y2[0], u2[0])
        est.update(y2[1], u2[1])
        P = est.P
        psi = np.array([-y2[1], -y2[0], u2[2], u2[1]])
        est.update(rng.normal(), u2[2])
        R = np.linalg.inv(P) - (1 - lam) * np.outer(psi, psi) / (psi @ P @ psi) + np.outer(psi, psi)
        np.testing.assert_allclose(est.P, np.linalg.inv(R), rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("method, nc", [("rls", 0), ("rplr", 1)])
def test_directional_forgetting_in_delta_form_is_the_shift_form_through_the_map(method, nc):
    # the delta regression is an affine map of the shift one, φ_δ = M φ; directional
    # forgetting, P⁻¹ − (1−λ) ψψᵀ/(ψᵀPψ), transforms with it
    na = nb = 2
    Ts, d = 0.1, na + nb + nc
    y, u = arx_record(2000, 7)
    to_delta, to_shift = est_mod.estimator_shift_to_delta, est_mod.estimator_delta_to_shift
    flat = lambda th: np.r_[tuple(to_delta(th[:na], th[na:na + nb], th[na + nb:], Ts=Ts))]  # noqa: E731
    w = flat(np.zeros(d))
    J = np.column_stack([flat(np.eye(d)[i]) - w for i in range(d)])
    P0 = 10.0 * np.eye(d)
    kw = dict(method=method, forgetting=0.97, directional_forgetting=True)
    hs = lqgltr.Estimator(na, nb, nc, P0=P0, **kw).run(y, u, [0.0])
    ed = lqgltr.Estimator(na, nb, nc, form="delta", Ts=Ts, P0=Ts ** (2 * na) * J @ P0 @ J.T, theta0=w, **kw)
    hd = ed.run(y, u, [0.0])
    mapped = np.array([np.r_[tuple(to_shift(r[:na], r[na:na + nb], r[na + nb:], Ts=Ts))] for r in hd])
    assert np.max(np.abs(mapped - hs)) <= 1e-7 * max(1.0, np.abs(hs).max())


@pytest.mark.parametrize("lam, below", [(1.0, 1.0), (1.0, 0.05), (0.999, 0.5)])
def test_covariance_resetting_is_the_reference_recursion(lam, below):
    y, u = arx_record(4000, 3)
    est = lqgltr.Estimator(2, 2, forgetting=lam, covariance_reset=below)
    got = run_estimator(est, y, u)
    ref, resets = rls_reset(y, u, 2, below, lam=lam)
    np.testing.assert_allclose(got, ref, rtol=1e-7, atol=1e-9)
    assert est.n_resets == resets and resets >= 1
    assert est.covariance_reset == below


def test_covariance_resetting_keeps_the_gain_alive_after_a_change():
    # the parameters change at t = 3000; without forgetting, RLS barely moves; with
    # resetting, P0 comes back whenever tr P is small and the estimate follows
    rng = np.random.default_rng(9)
    N = 6000
    u, e = rng.normal(size=N), rng.normal(0.0, 0.1, N)
    y = np.zeros(N)
    for t in range(2, N):
        b1 = 1.0 if t < 3000 else 2.0
        y[t] = 1.2 * y[t - 1] - 0.5 * y[t - 2] + b1 * u[t - 1] + 0.4 * u[t - 2] + e[t]
    plain = run_estimator(lqgltr.Estimator(2, 2), y, u)
    reset = run_estimator(lqgltr.Estimator(2, 2, covariance_reset=0.01), y, u)
    assert abs(reset[-1, 2] - 2.0) < 0.02 < abs(plain[-1, 2] - 2.0)


def rls_bounded(y, u, n, lam, max_trace, P0=100.0):
    """Shift-form ARX RLS with the factor λ_eff = min(1, max(λ, tr P / max_trace))."""
    d = 2 * n
    theta, P = np.zeros(d), P0 * np.eye(d)
    out = np.empty((len(y), d))
    for t in range(len(y)):
        psi = regressor(y, u, t, n)
        eps = y[t] - psi @ theta
        le = min(1.0, max(lam, np.trace(P) / max_trace))
        k = P @ psi / (le + psi @ P @ psi)
        theta = theta + k * eps
        P = (P - np.outer(k, psi @ P)) / le
        out[t] = theta
    return out


def test_the_loop_takes_the_trace_bound_it_is_given():
    # noise off after t = 300: nothing excites the loop, a constant factor of 0.9 winds P
    # up to the bound within a few hundred samples
    e = np.random.default_rng(1).normal(0.0, np.sqrt(0.1), 1500)
    e[300:] = 0.0
    kw = dict(form="shift", N=1500, noise=e, seed=1, forgetting=0.9)
    r = lqgltr.simulate(paper_plant(TS), max_trace=20.0, **kw)
    np.testing.assert_allclose(r.theta, rls_bounded(r.y, r.u, 2, 0.9, 20.0), rtol=1e-7, atol=1e-9)
    default = lqgltr.simulate(paper_plant(TS), **kw)
    np.testing.assert_allclose(default.theta, rls_bounded(default.y, default.u, 2, 0.9, 4e6), rtol=1e-7, atol=1e-9)
    assert lqgltr.AdaptiveController(Ts=TS, max_trace=20.0).config.max_trace == 20.0


@pytest.mark.parametrize("form", ["shift", "delta", "continuous"])
@pytest.mark.parametrize("scheme", [dict(forgetting=0.97, directional_forgetting=True),
                                    dict(covariance_reset=1.0),
                                    dict(forgetting=0.95, max_trace=50.0)])
def test_the_schemes_through_controller_monte_carlo_and_pickling_are_simulate(form, scheme):
    plant = paper_plant(TS)
    kw = dict(form=form, **scheme)
    e = np.random.default_rng(0).normal(0.0, np.sqrt(0.1), 400)
    sim = lqgltr.simulate(plant, N=400, noise=e, seed=2, **kw)
    ctl = lqgltr.AdaptiveController(Ts=TS, seed=2, **kw)
    for name, value in scheme.items():
        assert getattr(ctl.config, name) == value
    stepped = lqgltr.PlantSchedule(plant).stepper()
    for v in e:
        stepped.push_input(ctl.step(stepped.output(v)))
    assert ctl.theta.tobytes() == sim.theta_final.tobytes()
    # Monte Carlo (for shift and delta the lane engine hands these to the scalar engine)
    mc = lqgltr.monte_carlo(plant, seeds=[2, 3], N=400, **kw)
    assert mc.var[0] == lqgltr.simulate(plant, N=400, seed=2, **kw).var
    twin = pickle.loads(pickle.dumps(ctl))
    assert twin.config == ctl.config and twin.step(0.3) == ctl.step(0.3)
    copy = ctl.copy()
    assert copy.step(-0.2) == ctl.step(-0.2)


def test_the_estimator_keeps_its_schemes_through_pickling():
    y, u = arx_record(500, 1)
    for kw in [dict(forgetting=0.95, directional_forgetting=True), dict(covariance_reset=2.0)]:
        est = lqgltr.Estimator(2, 2, **kw)
        est.run(y[:300], u[:300], [0.0])
        twin = pickle.loads(pickle.dumps(est))
        assert twin.directional_forgetting == est.directional_forgetting
        assert twin.covariance_reset == est.covariance_reset and twin.n_resets == est.n_resets
        a = est.run(y[300:], u[300:], [u[299]])
        b = twin.run(y[300:], u[300:], [u[299]])
        assert a.tobytes() == b.tobytes()


def test_off_is_the_constant_factor_bit_for_bit():
    plant = paper_plant(TS)
    for form in ["shift", "delta"]:
        base = lqgltr.simulate(plant, form=form, N=800, seed=1, forgetting=0.97)
        off = lqgltr.simulate(plant, form=form, N=800, seed=1, forgetting=0.97, directional_forgetting=False,
                              covariance_reset=0.0, max_trace=None)
        assert off.y.tobytes() == base.y.tobytes()


@pytest.mark.parametrize("kw, exc, match", [
    (dict(directional_forgetting=True), lqgltr.InvalidParameterError, "below 1"),
    (dict(directional_forgetting=True, forgetting=0.9, variable_forgetting=5.0), lqgltr.InvalidParameterError,
     "choose one"),
    (dict(directional_forgetting=1, forgetting=0.9), lqgltr.InvalidParameterError, "True or False"),
    (dict(directional_forgetting="yes", forgetting=0.9), lqgltr.InvalidParameterError, "True or False"),
    (dict(covariance_reset=-1.0), lqgltr.InvalidParameterError, "covariance_reset"),
    (dict(covariance_reset=float("nan")), lqgltr.NonFiniteError, "covariance_reset"),
    (dict(covariance_reset=float("inf")), lqgltr.NonFiniteError, "covariance_reset"),
    (dict(covariance_reset=400.0), lqgltr.InvalidParameterError, "below tr P0"),
    (dict(covariance_reset=1e6), lqgltr.InvalidParameterError, "below tr P0"),
    (dict(covariance_reset="1"), lqgltr.InvalidParameterError, "covariance_reset"),
    (dict(max_trace=0.0), lqgltr.InvalidParameterError, "max_trace"),
    (dict(max_trace=-5.0), lqgltr.InvalidParameterError, "max_trace"),
    (dict(max_trace=float("nan")), lqgltr.NonFiniteError, "max_trace"),
    (dict(max_trace=float("inf")), lqgltr.NonFiniteError, "max_trace"),
    (dict(max_trace=True), lqgltr.InvalidParameterError, "max_trace"),
])
def test_bad_scheme_settings_are_typed_errors(kw, exc, match):
    with pytest.raises(exc, match=match):
        lqgltr.LoopConfig(Ts=TS, **kw)
    with pytest.raises(exc):
        lqgltr.simulate(paper_plant(TS), N=10, **kw)
    with pytest.raises(exc):
        lqgltr.AdaptiveController(Ts=TS, **kw)
    est_kw = {k: v for k, v in kw.items() if k != "variable_forgetting" or "directional_forgetting" in kw}
    with pytest.raises(exc):
        lqgltr.Estimator(2, 2, **est_kw)


def test_in_a_stretch_of_poor_excitation_the_schemes_do_not_wind_up():
    # excited for 2000 samples, then 10⁶ samples with the input held at 1 and no noise: the
    # regressor settles to one direction. A constant factor forgets the other directions
    # and winds P up to the trace bound; directional forgetting forgets along the
    # regressor only; resetting without forgetting never lets P grow past P0.
    n1, n2 = 2000, 10**6
    y, u = arx_record(n1 + n2, 0, hold_from=n1)
    traces = {}
    schemes = {
        "constant": dict(forgetting=0.99),
        "directional": dict(forgetting=0.99, directional_forgetting=True),
        "directional 0.9": dict(forgetting=0.9, directional_forgetting=True),
        "reset": dict(covariance_reset=0.01),
        "reset + constant": dict(forgetting=0.999, covariance_reset=0.01),
    }
    for name, kw in schemes.items():
        est = lqgltr.Estimator(2, 2, **kw)
        est.run(y[:n1], u[:n1], [0.0])
        before = np.trace(est.P)
        theta = est.run(y[n1:], u[n1:], [u[n1 - 1]])
        traces[name] = (before, np.trace(est.P), np.abs(theta).max())
        assert np.all(np.isfinite(theta)) and np.isfinite(est.P).all()
    assert traces["constant"][1] > 1e4 * traces["constant"][0]  # the wind-up
    for name in ["directional", "directional 0.9"]:
        before, after, _ = traces[name]
        assert after < 1e2 * max(before, 1.0), (name, traces[name])
    for name in ["reset"]:
        assert traces[name][1] <= 400.0  # at most tr P0
    # the estimates stay at the plant's: the regressor carries no news, nothing drifts
    for name, (_, _, peak) in traces.items():
        assert peak < 10.0, (name, peak)


@pytest.mark.parametrize("form", ["shift", "delta"])
def test_the_loop_stays_bounded_over_a_million_samples_of_poor_excitation(form):
    # the paper's plant in closed loop, noise off for t = 5001 … 995 000: the loop settles
    # at rest and nothing excites the estimator; then the noise resumes. A constant factor
    # winds P up in the quiet stretch and the loop bursts when the noise comes back;
    # with directional forgetting and resetting the last 5000 samples are at the minimum
    # variance σe² = 0.1 again (variable forgetting is held to boundedness only: its
    # largest |y| is 4.5 / 5.4 on this record).
    N = 10**6
    e = np.random.default_rng(11).normal(0.0, np.sqrt(0.1), N)
    e[5000:N - 5000] = 0.0
    peaks = {}
    for name, scheme in {"constant": dict(forgetting=0.99),
                         "directional": dict(forgetting=0.99, directional_forgetting=True),
                         "reset": dict(covariance_reset=0.01),
                         "variable": dict(forgetting=0.99, variable_forgetting=10.0)}.items():
        r = lqgltr.simulate(paper_plant(TS), form=form, N=N, noise=e, seed=11, window=(N - 4999, N), **scheme)
        assert np.isfinite(r.var) and np.all(np.isfinite(r.y)), name
        peaks[name] = np.abs(r.y).max()
        assert peaks[name] < 10.0, (name, peaks[name])
        if name in ("directional", "reset"):
            assert r.var < 0.12 and peaks[name] < 2.0, (name, r.var, peaks[name])
    assert peaks["constant"] > 2 * peaks["directional"]


def test_in_a_loop_at_rest_tr_p_stays_finite_and_within_the_bound():
    # noise off from t = 1001: the regressor fades to zero along one direction. Directional
    # forgetting winds P up along it (what it forgets does not shrink with ψ) until the
    # trace bound holds it or the regressor underflows to 0 (ψᵀPψ = 0: nothing is
    # forgotten), with finite factors throughout (the rank-one step's c reaches ~1e300
    # there); variable forgetting and resetting keep tr P where it was.
    N = 8000
    e = np.random.default_rng(3).normal(0.0, np.sqrt(0.1), N)
    e[1000:] = 0.0
    plant = paper_plant(TS)
    for name, scheme in {"directional": dict(forgetting=0.99, directional_forgetting=True),
                         "directional 0.9": dict(forgetting=0.9, directional_forgetting=True),
                         "variable": dict(forgetting=0.95, variable_forgetting=10.0),
                         "reset": dict(covariance_reset=0.1)}.items():
        r = lqgltr.simulate(plant, form="delta", N=N, noise=e, seed=3, telemetry=100, **scheme)
        tr = r.telemetry["trace_P"].to_numpy()
        bound = r.config.max_trace if r.config.max_trace is not None else 1e4 * 4 * 100.0
        assert np.all(np.isfinite(tr)) and np.all(tr <= bound * (1 + 1e-9)), (name, tr)
        at_rest = tr[20:]  # from t = 2000 on
        if name.startswith("directional"):
            assert at_rest.max() > 1e3 * tr[9], (name, tr[9], at_rest.max())  # the wind-up
        else:
            assert at_rest.max() < 10 * max(tr[9], 1.0), (name, tr[9], at_rest.max())


def test_the_configuration_and_the_estimator_agree_on_tr_p0():
    # tr P0 of seven entries 0.1 is 0.7 as the estimator sums it (0.1 * 7 is 0.7000000000000001):
    # a threshold of 0.7 is refused at once, not only when the loop starts
    kw = dict(Ts=TS, order=3, nc=1, method="rplr", P0=0.1)
    with pytest.raises(lqgltr.InvalidParameterError, match="below tr P0"):
        lqgltr.LoopConfig(covariance_reset=0.7, **kw)
    ok = lqgltr.LoopConfig(covariance_reset=0.6999999999999999, **kw)
    assert lqgltr.AdaptiveController(config=ok).config.covariance_reset == 0.6999999999999999
