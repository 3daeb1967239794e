"""The adaptive loop (Rust engine) against an independent NumPy loop, closed-form
bounds and its own contracts (determinism, safeguards, typed errors)."""

from __future__ import annotations

import numpy as np
import pytest
import reference_loop as ref
import scipy.linalg

import lqgltr
from lqgltr import ARMAX

PAPER_PLANT = dict(num=[1.0, 5.0], den=[1.0, 6.0, 11.0, 6.0])


def paper_plant(Ts=0.5):
    return ARMAX.from_continuous(PAPER_PLANT["num"], PAPER_PLANT["den"], Ts=Ts, sigma2=0.1)


def arx2(Ts=0.5, sigma2=0.1):
    # a true 2nd-order minimum-phase ARX plant: poles 0.75 ± 0.37j, zero -0.5
    return ARMAX([-1.5, 0.7], [1.0, 0.5], sigma2=sigma2, Ts=Ts)


def _delta_theta(a, b, Ts):
    alpha, beta, _ = lqgltr.shift_to_delta(a, b, (), Ts)
    return list(np.r_[alpha, beta])


# ---------------------------------------------------------------- cross-check

@pytest.mark.parametrize("form", ["shift", "delta", "continuous", "continuous-zoh"])
@pytest.mark.parametrize("Ts", [0.5, 0.2])
@pytest.mark.parametrize("seed", [1, 2, 3])
def test_engine_equals_numpy_loop_sample_for_sample(form, Ts, seed):
    impl = "zoh" if form == "continuous-zoh" else "zoh-direct"
    form = form.split("-")[0]
    plant = paper_plant(Ts)
    rng = np.random.default_rng(seed)
    N = 100 if form == "continuous" else 300  # the SciPy reference is slow for CARE
    e = rng.normal(0.0, np.sqrt(0.1), N)
    a0, b0 = [-1.5, 0.5], [0.1, 0.05]
    theta0 = a0 + b0 if form == "shift" else _delta_theta(a0, b0, Ts)
    rho = 1e-3 if form == "continuous" else 0.0
    r = lqgltr.simulate(plant, form=form, N=N, noise=e, warmup=0, theta0=theta0, rho=rho, continuous_impl=impl)
    y, u, th = ref.run(plant.a, plant.b, e, form, Ts, theta0=theta0, rho=rho, continuous_impl=impl)
    if np.max(np.abs(y)) > 1e3:
        pytest.skip("this realisation diverges; sample-for-sample comparison is meaningless")
    scale = max(1.0, np.max(np.abs(u)))
    np.testing.assert_allclose(r.y, y, rtol=0, atol=1e-9 * scale)
    np.testing.assert_allclose(r.u, u, rtol=0, atol=1e-9 * scale)
    np.testing.assert_allclose(r.theta, th, rtol=0, atol=1e-9 * max(1.0, np.max(np.abs(th))))


@pytest.mark.parametrize("form", ["shift", "delta"])
def test_engine_equals_numpy_loop_with_lq_gain(form):
    plant = arx2(0.5)
    e = np.random.default_rng(7).normal(0.0, np.sqrt(0.1), 200)
    theta0 = [-1.4, 0.6, 0.8, 0.3]
    if form == "delta":
        theta0 = _delta_theta(theta0[:2], theta0[2:], 0.5)
    r = lqgltr.simulate(plant, form=form, N=200, noise=e, warmup=0, theta0=theta0, rho=0.05)
    y, u, th = ref.run(plant.a, plant.b, e, form, 0.5, theta0=theta0, rho=0.05)
    np.testing.assert_allclose(r.y, y, rtol=0, atol=1e-9)
    np.testing.assert_allclose(r.u, u, rtol=0, atol=1e-9)


@pytest.mark.parametrize("form", ["shift", "delta"])
@pytest.mark.parametrize("Ts", [0.5, 0.2])
@pytest.mark.parametrize("seed", [1, 2, 3])
def test_predictor_law_equals_numpy_loop_sample_for_sample(form, Ts, seed):
    # u[t] = Kc x̂[t|t-1] (16), shift and delta (22), against the independent NumPy loop
    plant = paper_plant(Ts)
    e = np.random.default_rng(seed).normal(0.0, np.sqrt(0.1), 300)
    a0, b0 = [-1.5, 0.5], [0.1, 0.05]
    theta0 = a0 + b0 if form == "shift" else _delta_theta(a0, b0, Ts)
    r = lqgltr.simulate(plant, form=form, N=300, noise=e, warmup=0, theta0=theta0, controller="predictor")
    y, u, th = ref.run(plant.a, plant.b, e, form, Ts, theta0=theta0, controller="predictor")
    if np.max(np.abs(y)) > 1e3:
        pytest.skip("this realisation diverges; sample-for-sample comparison is meaningless")
    scale = max(1.0, np.max(np.abs(u)))
    np.testing.assert_allclose(r.y, y, rtol=0, atol=1e-9 * scale)
    np.testing.assert_allclose(r.u, u, rtol=0, atol=1e-9 * scale)
    np.testing.assert_allclose(r.theta, th, rtol=0, atol=1e-9 * max(1.0, np.max(np.abs(th))))
    # the law differs from the filter-based one on the same noise
    f = lqgltr.simulate(plant, form=form, N=300, noise=e, warmup=0, theta0=theta0)
    assert np.max(np.abs(f.u - r.u)) > 1e-3


@pytest.mark.parametrize("form", ["shift", "delta"])
def test_predictor_law_equals_numpy_loop_with_lq_gain(form):
    plant = arx2(0.5)
    e = np.random.default_rng(8).normal(0.0, np.sqrt(0.1), 200)
    theta0 = [-1.4, 0.6, 0.8, 0.3]
    if form == "delta":
        theta0 = _delta_theta(theta0[:2], theta0[2:], 0.5)
    r = lqgltr.simulate(plant, form=form, N=200, noise=e, warmup=0, theta0=theta0, rho=0.05, controller="predictor")
    y, u, _ = ref.run(plant.a, plant.b, e, form, 0.5, theta0=theta0, rho=0.05, controller="predictor")
    np.testing.assert_allclose(r.y, y, rtol=0, atol=1e-9)
    np.testing.assert_allclose(r.u, u, rtol=0, atol=1e-9)


def test_predictor_law_is_refused_by_the_continuous_formulation():
    with pytest.raises(lqgltr.InvalidParameterError, match="predictor"):
        lqgltr.simulate(paper_plant(), form="continuous", controller="predictor", N=10)
    with pytest.raises(lqgltr.InvalidParameterError, match="controller"):
        lqgltr.LoopConfig(controller="observer")
    with pytest.raises(lqgltr.InvalidParameterError, match="controller"):
        lqgltr.AdaptiveController(form="shift", Ts=0.5, controller=None)


# ---------------------------------------------------------------- (a) minimum variance

@pytest.mark.parametrize("form", ["shift", "delta"])
def test_cheap_control_reaches_minimum_variance_on_true_order_plant(form):
    # With the true order, cheap control (12)/(24) sets the one-step prediction to zero,
    # so y[t] -> e[t]: variance sigma_e^2 (the minimum-variance bound).
    plant = arx2(0.5, sigma2=0.1)
    mc = lqgltr.monte_carlo(plant, seeds=range(60), window=(1001, 3000), N=3000, form=form)
    med = float(np.median(mc.var))
    assert abs(med - 0.1) <= 0.05 * 0.1, med
    assert np.all(np.isfinite(mc.var))


def test_paper_plant_delta_and_shift_finite_and_near_noise_level():
    plant = paper_plant(0.5)
    for form in ("shift", "delta", "continuous"):
        mc = lqgltr.monte_carlo(plant, seeds=range(40), N=300, form=form)
        assert np.all(np.isfinite(mc.var))
        # the bound sigma_e^2 = 0.1 cannot be beaten by a causal controller by much
        assert np.median(mc.var) > 0.08


# ---------------------------------------------------------------- (c) determinism

def test_same_seed_same_trajectory_and_other_seed_differs():
    plant = paper_plant()
    r1 = lqgltr.simulate(plant, form="delta", seed=11)
    r2 = lqgltr.simulate(plant, form="delta", seed=11)
    r3 = lqgltr.simulate(plant, form="delta", seed=12)
    np.testing.assert_array_equal(r1.y, r2.y)
    np.testing.assert_array_equal(r1.theta, r2.theta)
    assert not np.array_equal(r1.y, r3.y)


@pytest.mark.parametrize("form", ["shift", "delta", "continuous"])
def test_monte_carlo_is_thread_count_independent_and_matches_simulate(form):
    plant = paper_plant()
    seeds = list(range(17))
    m1 = lqgltr.monte_carlo(plant, seeds=seeds, N=300, form=form, threads=1)
    m2 = lqgltr.monte_carlo(plant, seeds=seeds, N=300, form=form, threads=2)
    np.testing.assert_array_equal(m1.var, m2.var)
    np.testing.assert_array_equal(m1.ms, m2.ms)
    for i in (0, 5, 16):
        r = lqgltr.simulate(plant, form=form, N=300, seed=seeds[i], trajectories=False)
        assert r.var == m1.var[i]
        assert r.ms == m1.ms[i]


def test_streaming_statistics_equal_recorded_trajectory():
    plant = paper_plant()
    r = lqgltr.simulate(plant, form="shift", N=500, seed=3, window=(200, 450))
    y = r.y
    assert r.var == pytest.approx(np.var(y[199:450]), rel=1e-12)
    assert r.ms == pytest.approx(np.mean(y**2), rel=1e-12)
    assert r.ms_u == pytest.approx(np.mean(r.u**2), rel=1e-12)
    rd = lqgltr.simulate(plant, form="shift", N=500, seed=3, window=(200, 450), decimate=7)
    np.testing.assert_array_equal(rd.y, y[::7])
    np.testing.assert_array_equal(rd.t, np.arange(1, 501)[::7])
    assert rd.var == r.var


def test_noise_array_equals_seeded_noise_when_same_values():
    plant = paper_plant()
    e = np.random.default_rng(5).normal(0, np.sqrt(0.1), 300)
    r1 = lqgltr.simulate(plant, form="delta", noise=e, seed=4)
    r2 = lqgltr.simulate(plant, form="delta", noise=e, seed=4)
    np.testing.assert_array_equal(r1.y, r2.y)
    # the plant really is driven by the given noise: y[0] = e[0] (nothing before t = 1)
    assert r1.y[0] == e[0]


# ---------------------------------------------------------------- (e) safeguards

def test_injected_nonfinite_estimate_triggers_safeguard_not_nan():
    ctl = lqgltr.AdaptiveController(form="shift", Ts=0.5, order=2, warmup=0, theta0=[-1.5, 0.7, 1.0, 0.5])
    plant_y = 0.3
    u = ctl.step(plant_y)
    assert np.isfinite(u) and ctl.has_design
    ctl._inject_theta([np.nan, 0.7, 1.0, 0.5])
    u = ctl.step(0.2)
    assert np.isfinite(u)
    assert ctl.safeguards["nonfinite_estimate"] >= 1
    assert np.all(np.isfinite(ctl.theta))


def test_small_hg_safeguard_holds_last_design():
    ctl = lqgltr.AdaptiveController(form="shift", Ts=0.5, order=2, warmup=0, estimate=False,
                                    theta0=[-1.5, 0.7, 1.0, 0.5])
    ctl.step(0.1)
    k_good = ctl.control_gain.copy()
    ctl._inject_theta([-1.5, 0.7, 1e-9, 0.5])
    u = ctl.step(0.1)
    assert ctl.safeguards["small_hg"] == 1
    assert np.isfinite(u)
    np.testing.assert_array_equal(ctl.control_gain, k_good)


def test_unstable_zero_refused_for_cheap_control_but_used_with_rho():
    # b = (1, 2): zero at -2, outside the unit circle
    ctl = lqgltr.AdaptiveController(form="shift", Ts=0.5, order=2, warmup=0, estimate=False,
                                    theta0=[-1.5, 0.7, 1.0, 2.0], nmp_rho=0.0)
    ctl.step(0.1)
    assert ctl.safeguards["unstable_zero"] == 1 and not ctl.has_design
    ctl2 = lqgltr.AdaptiveController(form="shift", Ts=0.5, order=2, warmup=0, estimate=False,
                                     theta0=[-1.5, 0.7, 1.0, 2.0], rho=0.1)
    ctl2.step(0.1)
    assert ctl2.safeguards["unstable_zero"] == 1 and ctl2.has_design


def test_unstable_zero_fallback_gain_is_the_stabilising_lq_gain():
    # default nmp_rho: the design switches to the LQ gain for rho = nmp_rho, which
    # must equal the DARE gain (SciPy) and stabilise the model (poles of F + G Kc inside)
    a, b = [-1.5, 0.7], [1.0, 2.0]
    ctl = lqgltr.AdaptiveController(form="shift", Ts=0.5, order=2, warmup=0, estimate=False,
                                    theta0=a + b, nmp_rho=1e-2)
    ctl.step(0.1)
    assert ctl.has_design and ctl.safeguards["unstable_zero"] == 1
    F = np.array([[1.5, 1.0], [-0.7, 0.0]])
    G = np.array([[1.0], [2.0]])
    Q = np.diag([1.0, 0.0])
    X = scipy.linalg.solve_discrete_are(F, G, Q, np.array([[1e-2]]))
    Kc = -np.linalg.solve(1e-2 + G.T @ X @ G, G.T @ X @ F).ravel()
    np.testing.assert_allclose(ctl.control_gain, Kc, rtol=1e-10)
    assert np.max(np.abs(np.linalg.eigvals(F + G @ Kc[None, :]))) < 1


def test_saturation_is_counted_and_applied():
    plant = paper_plant()
    r = lqgltr.simulate(plant, form="shift", seed=0, u_max=0.5)
    assert np.max(np.abs(r.u)) <= 0.5
    assert r.safeguards["saturated"] > 0


def test_wild_estimates_never_give_nan():
    plant = paper_plant()
    for form in ("shift", "delta", "continuous"):
        for seed in range(5):
            r = lqgltr.simulate(plant, form=form, seed=seed, theta0=[50.0, -40.0, 1e-3, 30.0], P0=1e6)
            assert np.all(np.isfinite(r.y)) and np.all(np.isfinite(r.u))
            assert np.all(np.isfinite(r.theta))


# ---------------------------------------------------------------- (f) bad arguments

@pytest.mark.parametrize(
    "kwargs, exc",
    [
        (dict(form="laplace"), lqgltr.InvalidParameterError),
        (dict(N=0), lqgltr.InvalidParameterError),
        (dict(N=-5), lqgltr.InvalidParameterError),
        (dict(N=300, window=(0, 300)), lqgltr.InvalidParameterError),
        (dict(N=300, window=(100, 301)), lqgltr.InvalidParameterError),
        (dict(N=300, window=(200, 100)), lqgltr.InvalidParameterError),
        (dict(N=300, noise=np.zeros(299)), lqgltr.ShapeError),
        (dict(N=3, noise=[0.0, np.nan, 0.0]), lqgltr.NonFiniteError),
        (dict(Ts=0.2), lqgltr.InvalidParameterError),  # disagrees with the plant's Ts
        (dict(forgetting=1.5), lqgltr.InvalidParameterError),
        (dict(forgetting=0.0), lqgltr.InvalidParameterError),
        (dict(P0=-1.0), lqgltr.InvalidParameterError),
        (dict(order=0), lqgltr.InvalidParameterError),
        (dict(theta0=[0.0, 1.0]), lqgltr.ShapeError),
        (dict(theta0=[0.0, 1.0, np.inf, 0.0]), lqgltr.NonFiniteError),
        (dict(form="continuous", rho=0.0), lqgltr.InvalidParameterError),
        (dict(rho=-1.0), lqgltr.InvalidParameterError),
        (dict(method="lms"), lqgltr.InvalidParameterError),
        (dict(method="rls", nc=1), lqgltr.InvalidParameterError),
        (dict(seed=-1), lqgltr.InvalidParameterError),
        (dict(u_max=0.0), lqgltr.InvalidParameterError),
    ],
)
def test_bad_arguments_raise_typed_errors(kwargs, exc):
    with pytest.raises(exc):
        lqgltr.simulate(paper_plant(0.5), **kwargs)


def test_bad_plant_and_value_error_family():
    with pytest.raises(ValueError):
        lqgltr.simulate(object())
    with pytest.raises(ValueError):
        lqgltr.monte_carlo(paper_plant(), seeds=[])
    with pytest.raises(ValueError):
        lqgltr.monte_carlo(paper_plant(), seeds=[1, -2])
    with pytest.raises(ValueError):
        lqgltr.monte_carlo(paper_plant(), seeds=range(3), threads=0)
    with pytest.raises(ValueError):
        lqgltr.AdaptiveController(form="shift", Ts=-1.0)


def test_plant_without_ts_needs_ts_argument():
    plant = ARMAX([-1.5, 0.7], [1.0, 0.5], sigma2=0.1)
    with pytest.raises(lqgltr.InvalidParameterError):
        lqgltr.simulate(plant)
    r = lqgltr.simulate(plant, Ts=0.5, form="shift", N=50)
    assert r.y.shape == (50,)


# ---------------------------------------------------------------- (b) equals the non-adaptive LTR controller

def _run_compensator(plant, comp_mats, e, direct_after_update=False):
    """Closed loop of the ARX plant with a discrete compensator u = -K y given as
    (Ak, Bk, Ck, Dk), written independently of the engine."""
    Ak, Bk, Ck, Dk = comp_mats
    a, b = np.asarray(plant.a), np.asarray(plant.b)
    N = len(e)
    y, u = np.zeros(N), np.zeros(N)
    xk = np.zeros(Ak.shape[0])
    for t in range(N):
        y[t] = e[t] - sum(a[i] * y[t - 1 - i] for i in range(len(a)) if t - 1 - i >= 0) + sum(
            b[i] * u[t - 1 - i] for i in range(len(b)) if t - 1 - i >= 0)
        u[t] = -(Ck @ xk + Dk @ np.atleast_1d(y[t])).item()
        xk = Ak @ xk + Bk @ np.atleast_1d(y[t])
    return y, u


@pytest.mark.parametrize("form", ["shift", "delta", "continuous", "continuous-zoh", "shift-predictor",
                                  "delta-predictor"])
def test_known_parameters_equal_the_ltr_compensator_sample_for_sample(form):
    from lqgltr import ltr

    Ts = 0.5
    plant = arx2(Ts)
    a, b = np.asarray(plant.a), np.asarray(plant.b)
    e = np.random.default_rng(3).normal(0, np.sqrt(0.1), 200)
    H = np.array([[1.0, 0.0]])
    impl = "zoh" if form == "continuous-zoh" else "zoh-direct"
    law = "predictor" if form.endswith("predictor") else "filter"
    base = form.split("-")[0]
    # the strictly proper ZOH compensator destabilises this plant for rho < ~5 (the engine
    # refuses such designs, see the next test), so that case uses rho = 10
    rho_c = 10.0 if impl == "zoh" else 1e-3
    if base == "shift":
        F = np.array([[-a[0], 1.0], [-a[1], 0.0]])
        G = b.reshape(2, 1)
        Kc = ltr.ltr_gain(F, G, H)                               # eq. (12)
        Kf = np.array([[1.0], [0.0]])                            # F Kf = kp = -a for ARX
        K = ltr.compensator(F, G, H, Kc, Kf, form="shift", Ts=Ts, controller=law)  # (7) + (11), or (3) + (16)
        theta0 = list(a) + list(b)
    else:
        alpha, beta, gamma = lqgltr.shift_to_delta(a, b, (0.0, 0.0), Ts)  # C(q) = q² in delta form
        Fd = np.array([[-alpha[0], 1.0], [-alpha[1], 0.0]])
        Gd = np.asarray(beta).reshape(2, 1)
        kd = (np.asarray(gamma) - alpha).reshape(2, 1)           # delta innovation gain
        theta0 = list(alpha) + list(beta)
        if base == "delta":
            Kc = ltr.ltr_gain(Fd, Gd, H, form="delta", Ts=Ts)      # eq. (24)
            Kfd = np.linalg.solve(np.eye(2) + Ts * Fd, kd)        # Kpδ = (I + Ts Fδ) Kfδ
            K = ltr.compensator(Fd, Gd, H, Kc, Kfd, form="delta", Ts=Ts, controller=law).to_shift()
        else:
            Kc = ltr.lq_gain(Fd, Gd, H, rho_c, form="continuous").Kc  # (32)-(33)
            Kf = ltr.continuous_filter_gain(Fd, H, kd @ kd.T, mu=1.0).Kf  # (35)-(36)
            Kcont = ltr.compensator(Fd, Gd, H, Kc, Kf, form="continuous")
            K = Kcont.to_discrete(Ts)                                   # exact ZOH
    mats = (K.F, K.G, K.H, K.D) if hasattr(K, "F") else None
    if base == "continuous" and impl == "zoh-direct":
        # u[t] = Kc x̂[t+1]: the ZOH compensator read after its update, i.e. z·K(z)
        Phi, Gam, Cz = K.F, K.G, K.H
        mats = (Phi, Gam, Cz @ Phi, Cz @ Gam)
    y_ref, u_ref = _run_compensator(plant, mats, e)
    r = lqgltr.simulate(plant, form=base, N=200, noise=e, warmup=0, estimate=False, theta0=theta0,
                        rho=rho_c if base == "continuous" else 0.0, continuous_impl=impl, controller=law)
    assert r.safeguards["unstable_loop"] == 0
    np.testing.assert_allclose(r.u, u_ref, rtol=0, atol=1e-9 * max(1, np.max(np.abs(u_ref))))
    np.testing.assert_allclose(r.y, y_ref, rtol=0, atol=1e-9 * max(1, np.max(np.abs(y_ref))))
    if law == "predictor":
        # (16) with (12): the prediction ŷ[t+1|t] = kp1 ỹ[t] is not driven to zero, so
        # y[t] = e[t] + kp1 e[t-1] with kp1 = c1 - a1 = -a1 once the filter has converged
        np.testing.assert_allclose(r.y[5:], e[5:] - a[0] * e[4:-1], atol=1e-9)
    elif base != "continuous":
        # perfect control of the true-order model: y[t] = e[t] once the filter has converged
        np.testing.assert_allclose(r.y[5:], e[5:], atol=1e-9)


@pytest.mark.parametrize("impl, rho", [("zoh", 1e-3), ("zoh", 1.0), ("zoh", 10.0), ("zoh-direct", 1e-3)])
def test_sampled_continuous_design_is_refused_iff_it_does_not_stabilise_its_model(impl, rho):
    # independent check: closed loop of the model (shift form of the delta model, which
    # is the true plant here) with the ZOH of the LTR compensator, eigenvalues by NumPy
    from lqgltr import ltr

    Ts = 0.5
    plant = arx2(Ts)
    a, b = np.asarray(plant.a), np.asarray(plant.b)
    alpha, beta, gamma = lqgltr.shift_to_delta(a, b, (0.0, 0.0), Ts)
    Fd = np.array([[-alpha[0], 1.0], [-alpha[1], 0.0]])
    Gd = np.asarray(beta).reshape(2, 1)
    H = np.array([[1.0, 0.0]])
    kd = (np.asarray(gamma) - alpha).reshape(2, 1)
    Kc = ltr.lq_gain(Fd, Gd, H, rho, form="continuous").Kc
    Kf = ltr.continuous_filter_gain(Fd, H, kd @ kd.T, mu=1.0).Kf
    K = ltr.compensator(Fd, Gd, H, Kc, Kf, form="continuous").to_discrete(Ts)  # u = -K y
    F = np.array([[-a[0], 1.0], [-a[1], 0.0]])
    G = b.reshape(2, 1)
    if impl == "zoh":
        Cu, Du = K.H, K.D
    else:
        Cu, Du = K.H @ K.F, K.H @ K.G
    Mcl = np.block([[F - G @ Du @ H, -G @ Cu], [K.G @ H, K.F]])
    stable = np.max(np.abs(np.linalg.eigvals(Mcl))) < 1
    ctl = lqgltr.AdaptiveController(form="continuous", Ts=Ts, estimate=False, warmup=0, rho=rho,
                                    theta0=list(alpha) + list(beta), continuous_impl=impl)
    ctl.step(0.1)
    assert ctl.has_design == stable
    assert ctl.safeguards["unstable_loop"] == (0 if stable else 1)


# ---------------------------------------------------------------- (d) continuous -> delta as Ts -> 0

def test_continuous_design_gains_approach_delta_design_as_ts_shrinks():
    # A fixed continuous plant 1/((s+1)(s+2)); at each Ts its delta model (42) is given
    # (estimation off). The delta LQ design (rho > 0) and the continuous CARE design
    # (32)-(33) from the same delta model must agree as Ts -> 0, at rate O(Ts).
    rho = 0.05
    errs = []
    Ts_list = [0.2, 0.1, 0.05, 0.025]
    for Ts in Ts_list:
        p = ARMAX.from_continuous([1.0], [1.0, 3.0, 2.0], Ts=Ts, sigma2=0.1)
        alpha, beta, _ = lqgltr.shift_to_delta(p.a, p.b, (), Ts)
        th = list(alpha) + list(beta)
        kd = lqgltr.AdaptiveController(form="delta", Ts=Ts, estimate=False, theta0=th, warmup=0, rho=rho)
        kc = lqgltr.AdaptiveController(form="continuous", Ts=Ts, estimate=False, theta0=th, warmup=0, rho=rho)
        kd.step(0.0)
        kc.step(0.0)
        errs.append(np.linalg.norm(kd.control_gain - kc.control_gain) / np.linalg.norm(kc.control_gain))
    errs = np.array(errs)
    assert np.all(np.diff(errs) < 0), errs
    slope = np.polyfit(np.log(Ts_list), np.log(errs), 1)[0]
    assert 0.7 < slope < 1.3, (slope, errs)


# ---------------------------------------------------------------- state-space plants

def test_state_space_plants_equal_the_armax_plant():
    # the paper's plant three ways: ARMAX by ZOH of G(s), its continuous state space
    # discretised by the loop, and the discrete innovation form with K = -a (ARX noise)
    Ts = 0.5
    arx = paper_plant(Ts)
    cont = lqgltr.StateSpace.from_transfer_function(PAPER_PLANT["num"], PAPER_PLANT["den"])
    inn = arx.innovation_form()
    e = np.random.default_rng(2).normal(0, np.sqrt(0.1), 300)
    r_arx = lqgltr.simulate(arx, form="delta", noise=e, seed=1)
    r_inn = lqgltr.simulate(inn, form="delta", noise=e, seed=1)
    np.testing.assert_allclose(r_inn.y, r_arx.y, atol=1e-9 * max(1, np.max(np.abs(r_arx.y))))
    # continuous plant with white measurement noise: the noise-free response must match the ARMAX
    r_c = lqgltr.simulate(cont, Ts=Ts, form="shift", noise=np.zeros(50), N=50, seed=1, sigma2=0.0)
    r_a = lqgltr.simulate(arx, form="shift", noise=np.zeros(50), N=50, seed=1)
    np.testing.assert_allclose(r_c.y, r_a.y, atol=1e-12)
    np.testing.assert_allclose(r_c.u, r_a.u, atol=1e-9)
    with pytest.raises(lqgltr.InvalidParameterError):
        lqgltr.simulate(cont)  # no Ts
    # a 2×2 plant runs the multivariable loop (tests/test_mimo.py); a non-square one is refused
    mimo = lqgltr.StateSpace(np.eye(2) * -1, np.eye(2), np.eye(2))
    assert lqgltr.simulate(mimo, Ts=0.5, N=20).p == 2
    with pytest.raises(lqgltr.ShapeError):
        lqgltr.simulate(lqgltr.StateSpace(np.eye(2) * -1, np.ones((2, 1)), np.eye(2)), Ts=0.5)


# ---------------------------------------------------------------- hybrid continuous simulation

def test_hybrid_simulation_equals_exact_discretisation_of_the_coupled_loop():
    # estimation off: plant and compensator (31) form one LTI system over each sample,
    # z' = Mc z + Nc e[t]; its exact discretisation (SciPy expm) must match the engine's
    # Runge-Kutta integration, to O(h^4).
    from lqgltr import ltr

    Ts, rho = 0.2, 1e-2
    cont = lqgltr.StateSpace.from_transfer_function([1.0, 5.0], [1.0, 6.0, 11.0, 6.0])
    A, B, C = np.asarray(cont.A), np.asarray(cont.B), np.asarray(cont.C)
    alpha, beta, gamma = lqgltr.shift_to_delta([-1.2, 0.4], [0.05, 0.03], (0.0, 0.0), Ts)
    Am = np.array([[-alpha[0], 1.0], [-alpha[1], 0.0]])
    Bm = np.asarray(beta).reshape(2, 1)
    Cm = np.array([[1.0, 0.0]])
    k = (np.asarray(gamma) - alpha).reshape(2, 1)
    Kc = ltr.lq_gain(Am, Bm, Cm, rho, form="continuous").Kc
    Kf = ltr.continuous_filter_gain(Am, Cm, k @ k.T, mu=1.0).Kf
    n = A.shape[0]
    Mc = np.block([[A, B @ Kc], [Kf @ C, Am + Bm @ Kc - Kf @ Cm]])
    Nc = np.vstack([np.zeros((n, 1)), Kf])
    aug = np.zeros((n + 3, n + 3))
    aug[: n + 2, : n + 2] = Mc * Ts
    aug[: n + 2, n + 2:] = Nc * Ts
    E = scipy.linalg.expm(aug)
    Phi, Gam = E[: n + 2, : n + 2], E[: n + 2, n + 2]
    e = np.random.default_rng(4).normal(0, 0.3, 150)
    z = np.zeros(n + 2)
    y_ref, u_ref = np.zeros(150), np.zeros(150)
    for t in range(150):
        y_ref[t] = C[0] @ z[:n] + e[t]
        u_ref[t] = Kc[0] @ z[n:]
        z = Phi @ z + Gam * e[t]
    th = list(alpha) + list(beta)
    r = lqgltr.simulate(cont, Ts=Ts, form="continuous", continuous_impl="hybrid", substeps=50, N=150, noise=e,
                        estimate=False, theta0=th, warmup=0, rho=rho)
    np.testing.assert_allclose(r.y, y_ref, atol=1e-9)
    np.testing.assert_allclose(r.u, u_ref, atol=1e-8 * max(1, np.max(np.abs(u_ref))))
    np.testing.assert_allclose(r.control_gain, Kc[0], rtol=1e-9)


def test_hybrid_adaptive_run_converges_in_substeps_and_refuses_bad_use():
    cont = lqgltr.StateSpace.from_transfer_function([1.0, 5.0], [1.0, 6.0, 11.0, 6.0])
    r10 = lqgltr.simulate(cont, Ts=0.5, form="continuous", continuous_impl="hybrid", substeps=10, seed=3)
    r40 = lqgltr.simulate(cont, Ts=0.5, form="continuous", continuous_impl="hybrid", substeps=40, seed=3)
    assert np.all(np.isfinite(r40.y)) and np.all(np.isfinite(r40.theta))
    np.testing.assert_allclose(r10.y, r40.y, atol=1e-5)
    with pytest.raises(lqgltr.InvalidParameterError):
        lqgltr.simulate(paper_plant(), form="continuous", continuous_impl="hybrid")  # ARMAX plant
    with pytest.raises(lqgltr.InvalidParameterError):
        lqgltr.simulate(cont, Ts=0.5, form="delta", continuous_impl="hybrid")
    with pytest.raises(lqgltr.InvalidParameterError):
        lqgltr.simulate(cont, Ts=0.5, form="continuous", continuous_impl="hybrid", substeps=0)
    with pytest.raises(lqgltr.InvalidParameterError):
        lqgltr.monte_carlo(paper_plant(), seeds=range(2), form="continuous", continuous_impl="hybrid")


# ---------------------------------------------------------------- divergence is reported, never NaN

def test_divergence_raises_with_the_partial_run_and_monte_carlo_flags_it():
    # an unstable plant with b = 0 cannot be stabilised: |y| grows like 2^t
    plant = ARMAX([-2.0], [0.0], sigma2=0.1, Ts=0.5)
    with pytest.raises(lqgltr.DivergenceError) as exc:
        lqgltr.simulate(plant, form="shift", N=2000, order=1, seed=0)
    err = exc.value
    assert isinstance(err, FloatingPointError) and isinstance(err, lqgltr.LqgltrError)
    # |y| ~ 2^t passes 1e100 after about log2(1e100) = 332 samples
    assert 300 < err.t < 400
    part = err.result
    assert part.y.shape == (err.t - 1,) and np.all(np.isfinite(part.y))
    assert np.max(np.abs(part.y)) <= 1e100
    mc = lqgltr.monte_carlo(plant, seeds=range(3), N=2000, order=1, form="shift")
    assert mc.diverged.all() and np.all(np.isposinf(mc.var)) and not np.any(np.isnan(mc.ms))
    ok = lqgltr.monte_carlo(paper_plant(), seeds=range(3), N=300, form="shift")
    assert not ok.diverged.any() and np.all(ok.diverged_at == 0)


# ---------------------------------------------------------------- the configuration

def test_loop_config_defaults_are_the_cores():
    from lqgltr import _core
    from lqgltr.config import DEFAULTS

    core = _core.loop_defaults()
    cfg = lqgltr.LoopConfig()
    assert cfg == DEFAULTS
    for name, value in core.items():
        assert getattr(cfg, name) == value, name
    assert lqgltr.LoopConfig(form="continuous").rho == _core.loop_defaults("continuous")["rho"] > 0
    assert lqgltr.LoopConfig(form="shift").rho == 0.0
    # the signatures show the same values (their defaults stand for "not given": the
    # config's value, or the default without one)
    import inspect

    from lqgltr.config import shown
    sig = inspect.signature(lqgltr.simulate).parameters
    for name in ("P0", "forgetting", "warmup", "excitation", "hg_min", "nmp_rho", "continuous_impl", "method"):
        assert shown(sig[name].default) == getattr(DEFAULTS, name), name
        assert repr(sig[name].default) == repr(getattr(DEFAULTS, name)), name
    sig = inspect.signature(lqgltr.AdaptiveController.__new__).parameters
    for name in ("form", "order", "P0", "warmup", "mu"):
        assert shown(sig[name].default) == getattr(DEFAULTS, name), name
    assert repr(sig["Ts"].default) == "<required>"  # a controller has no default sampling period


def test_loop_config_takes_a_time_base_and_checks_at_construction():
    tb = lqgltr.TimeBase.delta(0.5)
    cfg = lqgltr.LoopConfig(form=tb, order=3)
    assert (cfg.form, cfg.Ts, cfg.order, cfg.n_params) == ("delta", 0.5, 3, 6)
    assert lqgltr.LoopConfig(form=tb, Ts=0.5) == lqgltr.LoopConfig(form="delta", Ts=0.5)
    with pytest.raises(lqgltr.InvalidParameterError, match="contradicts"):
        lqgltr.LoopConfig(form=tb, Ts=0.2)
    cases = [
        (dict(form="laplace"), lqgltr.InvalidParameterError, "form"),
        (dict(form=None), lqgltr.InvalidParameterError, "form"),
        (dict(Ts=float("nan")), lqgltr.NonFiniteError, "Ts"),
        (dict(Ts=-1.0), lqgltr.InvalidParameterError, "Ts"),
        (dict(Ts="0.5"), lqgltr.InvalidParameterError, "Ts"),
        (dict(order=2.0), lqgltr.InvalidParameterError, "order"),
        (dict(order=True), lqgltr.InvalidParameterError, "order"),
        (dict(order=65), lqgltr.InvalidParameterError, "order"),
        (dict(order=-1), lqgltr.InvalidParameterError, "order"),
        (dict(P0=float("nan")), lqgltr.NonFiniteError, "P0"),
        (dict(P0=0.0), lqgltr.InvalidParameterError, "P0"),
        (dict(rho=float("inf")), lqgltr.NonFiniteError, "rho"),
        (dict(form="continuous", rho=0.0), lqgltr.InvalidParameterError, "rho"),
        (dict(forgetting=1.5), lqgltr.InvalidParameterError, "forgetting"),
        (dict(method="lms"), lqgltr.InvalidParameterError, "method"),
        (dict(method=None), lqgltr.InvalidParameterError, "method"),
        (dict(nc=1), lqgltr.InvalidParameterError, "rls"),
        (dict(theta0=[0.0, 1.0]), lqgltr.ShapeError, "theta0"),
        (dict(theta0=[0.0, 0.0, float("nan"), 0.0]), lqgltr.NonFiniteError, "theta0"),
        (dict(theta0="abcd"), lqgltr.InvalidParameterError, "theta0"),
        (dict(u_max=0.0), lqgltr.InvalidParameterError, "u_max"),
        (dict(warmup=-1), lqgltr.InvalidParameterError, "warmup"),
        (dict(continuous_impl="foh"), lqgltr.InvalidParameterError, "continuous_impl"),
        (dict(continuous_impl="hybrid"), lqgltr.InvalidParameterError, "hybrid"),
    ]
    for kwargs, exc, word in cases:
        with pytest.raises(exc, match=word):
            lqgltr.LoopConfig(**kwargs)
    assert lqgltr.LoopConfig(form="continuous", continuous_impl="hybrid").continuous_impl == "hybrid"


def test_simulation_result_carries_its_loop_config():
    plant = paper_plant()
    r = lqgltr.simulate(plant, form=lqgltr.TimeBase.shift(0.5), N=60, seed=2, P0=10.0, theta0=np.zeros(4))
    cfg = r.config
    assert isinstance(cfg, lqgltr.LoopConfig)
    assert (cfg.form, cfg.Ts, cfg.P0, cfg.theta0) == ("shift", 0.5, 10.0, (0.0, 0.0, 0.0, 0.0))
    assert cfg["P0"] == 10.0 and cfg["Ts"] == 0.5
    for key in ("bogus", "p0", "ts"):  # field names only
        with pytest.raises(KeyError):
            cfg[key]
    again = lqgltr.simulate(plant, N=60, seed=2, **cfg.to_dict())
    np.testing.assert_array_equal(again.y, r.y)
    with pytest.raises(lqgltr.InvalidParameterError, match="contradicts"):
        lqgltr.simulate(plant, form=lqgltr.TimeBase.shift(0.2), Ts=0.5, N=10)


def test_controller_from_config_equals_keyword_construction():
    cfg = lqgltr.LoopConfig(form=lqgltr.TimeBase.delta(0.5), warmup=3)
    a = lqgltr.AdaptiveController.from_config(cfg, seed=4)
    b = lqgltr.AdaptiveController(form="delta", Ts=0.5, warmup=3, seed=4)
    c = lqgltr.AdaptiveController(form=lqgltr.TimeBase.delta(0.5), warmup=3, seed=4)
    assert a.config == b.config == c.config == cfg
    for y in np.sin(np.arange(40.0)):
        ua, ub, uc = a.step(y), b.step(y), c.step(y)
        assert ua == ub == uc
    with pytest.raises(lqgltr.InvalidParameterError):
        lqgltr.AdaptiveController.from_config({"form": "delta"})


def test_monte_carlo_refuses_a_bad_config_before_running():
    with pytest.raises(lqgltr.NonFiniteError, match="P0"):
        lqgltr.monte_carlo(paper_plant(), seeds=range(2), N=50, P0=float("nan"))
    with pytest.raises(TypeError):
        lqgltr.monte_carlo(paper_plant(), seeds=range(2), N=50, bogus=1)


def test_core_stub_describes_every_export():
    import ast
    import pathlib

    from lqgltr import _core

    stub = pathlib.Path(lqgltr.__file__).parent / "_core.pyi"
    tree = ast.parse(stub.read_text(encoding="utf-8"))
    declared = set()
    for node in tree.body:
        if isinstance(node, (ast.FunctionDef, ast.ClassDef)):
            declared.add(node.name)
        elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            declared.add(node.target.id)
    exported = {n for n in dir(_core) if not n.startswith("__") or n == "__version__"}
    exported -= {"_core"}  # the module object pyo3 may leave in its namespace
    assert exported <= declared, sorted(exported - declared)
    for cls in ("Estimator", "_AdaptiveController"):
        node = next(n for n in tree.body if isinstance(n, ast.ClassDef) and n.name == cls)
        methods = {m.name for m in node.body if isinstance(m, ast.FunctionDef)}
        public = {n for n in dir(getattr(_core, cls)) if not n.startswith("__")}
        assert public <= methods, (cls, sorted(public - methods))


@pytest.mark.parametrize("form, nc, method, rho", [
    ("shift", 0, "rls", 0.0),
    ("delta", 0, "rls", 0.0),
    ("delta", 1, "rplr", 0.0),
    ("continuous", 0, "rls", 1e-3),
])
def test_result_model_is_the_final_estimate_as_a_shift_armax(form, nc, method, rho):
    from lqgltr.estimation import Estimator
    from lqgltr.paper import paper_plant

    plant = paper_plant(0.5)
    r = lqgltr.simulate(plant, form=form, N=800, seed=2, nc=nc, method=method, rho=rho)
    m = r.model(sigma2=0.2)
    assert isinstance(m, ARMAX) and m.Ts == 0.5 and m.sigma2 == 0.2
    assert (len(m.a), len(m.b), len(m.c)) == (2, 2, nc)
    # the estimator's own map from its parametrisation to the shift polynomials
    est = Estimator(2, 2, nc, method=method, form="shift" if form == "shift" else "delta", Ts=0.5)
    est.set_theta(r.theta_final)
    a, b, c = est.shift_polynomials()
    np.testing.assert_array_equal(m.a, a)
    np.testing.assert_array_equal(m.b, b)
    np.testing.assert_array_equal(m.c, c)
    # the p x p loop's result (2-D arrays) at p = 1, from the same final estimate: the
    # matrix-polynomial map
    mm = lqgltr.SimulationResult(
        t=r.t, y=r.y[:, None], u=r.u[:, None], theta=r.theta[:, :, None], var=np.array([r.var]),
        mean=np.array([r.mean]), ms=np.array([r.ms]), ms_u=np.array([r.ms_u]), safeguards=r.safeguards,
        theta_final=np.asarray(r.theta_final)[:, None], control_gain=r.control_gain[None, :],
        filter_gain=r.filter_gain[:, None], window=r.window, N=r.N, p=1, max_cond=1e4, config=r.config,
    ).model(sigma2=0.2)
    np.testing.assert_allclose(mm.A[:, 0, 0], m.a, rtol=0, atol=1e-12)
    np.testing.assert_allclose(mm.B[:, 0, 0], m.b, rtol=0, atol=1e-12)
    if form == "shift":
        np.testing.assert_array_equal(m.a, r.theta_final[:2])


def test_result_model_leaves_the_offset_term_out():
    from lqgltr.paper import paper_plant

    r = lqgltr.simulate(paper_plant(0.5), form="shift", N=400, seed=3, offset=True, load=0.5)
    assert r.theta_final.shape == (5,)
    m = r.model()
    np.testing.assert_array_equal(np.r_[m.a, m.b], r.theta_final[:4])
    assert m.c.size == 0


def _fallback_plant(seed):
    """A minimum-phase ARX plant with poles near -0.53 ± 0.37j at Ts = 0.5, whose CARE
    design often fails the sampled-loop test (the family of the test below)."""
    pole = -0.53 + 0.37j
    rng = np.random.default_rng(seed)
    z = rng.uniform(-0.7, 0.7)
    b1 = 1 + 0.3 * rng.standard_normal()
    return ARMAX([-2 * pole.real + 0.05 * rng.standard_normal(), abs(pole) ** 2], [b1, -b1 * z], [], 0.01, Ts=0.5)


def test_fallback_count_equals_the_numpy_loop():
    # the samples in which the held continuous design gave way to the LQ fallback, counted
    # by the engine and by the NumPy reference loop on the same noise
    seen = 0
    for seed in (89, 95, 96):
        plant = _fallback_plant(seed)
        e = np.random.default_rng(seed).normal(0.0, 0.1, 120)
        theta0 = _delta_theta([-1.0, 0.4], [1.0, 0.2], 0.5)
        r = lqgltr.simulate(plant, form="continuous", N=e.size, noise=e, warmup=0, theta0=theta0, rho=1e-2)
        counts: dict = {}
        y, u, _ = ref.run(plant.a, plant.b, e, "continuous", 0.5, theta0=theta0, rho=1e-2, counts=counts)
        np.testing.assert_allclose(r.y, y, rtol=0, atol=1e-9 * max(1.0, np.max(np.abs(u))))
        assert r.safeguards["fallback"] == counts["fallback"], (seed, r.safeguards, counts)
        refused = sum(r.safeguards[k] for k in ("unstable_loop", "small_hg", "riccati_failed", "unstable_zero"))
        assert r.safeguards["fallback"] <= refused  # a fallback follows a refused design
        seen += counts["fallback"]
    assert seen > 0  # the fallback did act in these runs


def test_continuous_loop_does_not_diverge_on_minimum_phase_plants():
    # the single-channel counterpart of tests/test_mimo.py's test of the same name: a
    # minimum-phase ARX plant with poles near -0.53 ± 0.37j at Ts = 0.5, whose CARE design
    # often fails the sampled-loop test. A held design that no longer stabilises the
    # current model gives way to the checked LQ fallback (docs/conventions.md,
    # "Safeguards"); holding unchecked, 5 of these 60 runs ended with var >= 1 (seeds 89,
    # 95, 96, 97, 117; four of them diverging to var > 400).
    pole = -0.53 + 0.37j
    for seed in range(60, 120):
        rng = np.random.default_rng(seed)
        z = rng.uniform(-0.7, 0.7)
        b1 = 1 + 0.3 * rng.standard_normal()
        plant = ARMAX([-2 * pole.real + 0.05 * rng.standard_normal(), abs(pole) ** 2], [b1, -b1 * z], [], 0.01, Ts=0.5)
        assert plant.is_minimum_phase() and plant.is_stable()
        r = lqgltr.simulate(plant, form="continuous", N=2000, seed=seed, rho=1e-2)  # DivergenceError fails
        assert r.var < 1.0, (seed, r.var, r.safeguards)
