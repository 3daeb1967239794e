"""The multivariable (p × p) loop, docs/mimo.md.

Cross-checked against independent references: a plain NumPy loop
(``reference_loop_mimo.py``) sample for sample, the SISO estimator for ``p = 1`` bit for
bit, a textbook NumPy RLS for ``p = 2``, frequency responses of the state space a model
was built from, the closed form of Johansson's zero condition, and the minimum-variance
level ``Σe_ii`` of cheap control on a true-order ARX plant.
"""

from __future__ import annotations

import numpy as np
import pytest
import reference_loop_mimo as ref

import lqgltr
from lqgltr import _mimo_model, mimo
from lqgltr import quadtank as qt

NONE = np.zeros((0, 2, 2))


def _theta(A, B, form, Ts):
    if form != "shift":
        A, B, _ = mimo.mimo_shift_to_delta(A, B, None, Ts)
    return _mimo_model._join_theta(A, B, NONE[:, :A.shape[1], :A.shape[1]])


# ---------------------------------------------------------------- the NumPy reference loop

@pytest.mark.parametrize("point", ["P-", "P+"])
@pytest.mark.parametrize("form, rho", [("shift", 0.0), ("delta", 0.0), ("shift", 0.01), ("delta", 0.01),
                                       ("continuous", 1e-2)])
def test_engine_equals_numpy_loop_sample_for_sample(point, form, rho):
    Ts = 5.0
    plant = qt.arx_plant(point, Ts=Ts)
    N = 100 if form == "continuous" else 300  # the SciPy reference is slow for the CAREs
    e = 0.1 * np.random.default_rng(11).standard_normal((N, 2))
    theta0 = _theta(0.9 * plant.A, 1.2 * plant.B, form, Ts)
    r = lqgltr.simulate(plant, form=form, N=N, rho=rho, noise=e, warmup=0, theta0=theta0)
    y, u, th = ref.run(plant.A, plant.B, e, form, Ts, rho=rho, theta0=theta0)
    scale = max(1.0, np.max(np.abs(u)))
    np.testing.assert_allclose(r.y, y, rtol=0, atol=1e-8 * scale)
    np.testing.assert_allclose(r.u, u, rtol=0, atol=1e-8 * scale)
    np.testing.assert_allclose(r.theta, th, rtol=0, atol=1e-9 * max(1.0, np.max(np.abs(th))))
    assert r.y.shape == (N, 2) and r.u.shape == (N, 2) and r.var.shape == (2,)


# ---------------------------------------------------------------- the estimator

@pytest.mark.parametrize("method, nc", [("rls", 0), ("rplr", 1), ("rpem", 2)])
@pytest.mark.parametrize("form", ["shift", "delta"])
def test_p1_scalar_updates_equal_the_channel_path_bit_for_bit(method, nc, form):
    # update() of one channel is the scalar fast path; run() goes through the p-channel
    # update (Estimator::update_channels) at p = 1: the same numbers, bit for bit
    rng = np.random.default_rng(5)
    Ts = 0.3 if form == "delta" else None
    for trial in range(8):
        na, nb = rng.integers(1, 4, size=2)
        lam = [1.0, 0.98][trial % 2]
        kw = dict(method=method, form=form, Ts=Ts, forgetting=lam, P0=50.0)
        scalar, batch = lqgltr.Estimator(na, nb, nc, **kw), lqgltr.Estimator(na, nb, nc, **kw, p=1)
        N = 400
        u = np.where(np.arange(N) % 150 < 100, rng.standard_normal(N), 0.0)
        y = np.zeros(N)
        for t in range(N):
            y[t] = 0.7 * (y[t - 1] if t else 0.0) + 0.5 * (u[t - 1] if t else 0.0) + 0.1 * rng.standard_normal()
        hist = np.array([(scalar.update(y[t], u[t - 1] if t else 0.0), scalar.theta)[1] for t in range(N)])
        assert hist.tobytes() == batch.run(y, u).tobytes()
        assert scalar.theta.tobytes() == batch.theta.tobytes() and scalar.P.tobytes() == batch.P.tobytes()


def test_two_output_estimator_equals_textbook_rls_and_finds_the_plant():
    plant = qt.arx_plant("P-", Ts=5.0)
    N = 2000
    rng = np.random.default_rng(3)
    u = rng.standard_normal((N, 2))
    e = 0.1 * rng.standard_normal((N, 2))
    y = np.zeros((N, 2))
    for t in range(N):
        y[t] = e[t] + sum(-plant.A[k] @ y[t - k - 1] + plant.B[k] @ u[t - k - 1] for k in range(2) if t - k - 1 >= 0)
    est = lqgltr.Estimator(2, 2, forgetting=0.999, p=2)
    hist = est.run(y, u)
    theta, P = np.zeros((8, 2)), 100.0 * np.eye(8)
    for t in range(N):
        _, phi = ref.shift_regression(y, np.vstack([u]), t, 2)
        Pphi = P @ phi
        K = Pphi / (0.999 + phi @ Pphi)
        theta = theta + np.outer(K, y[t] - theta.T @ phi)
        P = (P - np.outer(K, Pphi)) / 0.999
    np.testing.assert_allclose(hist[-1], theta, rtol=0, atol=1e-9)
    np.testing.assert_allclose(est.P, P, rtol=1e-8, atol=1e-12)
    m = est.model(Ts=5.0)
    np.testing.assert_allclose(m.A, plant.A, atol=0.05)  # slow poles (0.81 … 0.95): A is the slowest to settle
    np.testing.assert_allclose(m.B, plant.B, atol=0.01)


# ---------------------------------------------------------------- models

def test_from_state_space_has_the_frequency_response_of_the_state_space():
    w = np.logspace(-3, np.log10(np.pi / 5.0), 25)
    sc = qt.linearized("P-")
    sd = sc.to_discrete(5.0)
    for structure, order in (("observability", 2), ("scalar", 4)):
        m = mimo.MimoARMAX.from_state_space(sc, Ts=5.0, structure=structure)
        assert m.n == order and m.p == 2
        np.testing.assert_allclose(m.freqresp(w), sd.freqresp(w), rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(m.innovation_form().freqresp(w), sd.freqresp(w), rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(m.delta_form().freqresp(w), sd.freqresp(w), rtol=1e-8, atol=1e-12)
    # an innovation model: C(q) reproduces the e → y response
    rng = np.random.default_rng(1)
    K = 0.1 * rng.standard_normal((4, 2))
    dk = lqgltr.DiscreteStateSpace(sd.F, sd.G, sd.H, Ts=5.0, K=K)
    m = mimo.MimoARMAX.from_state_space(dk, noise="innovation")
    z = np.exp(1j * w * 5.0)
    A, _, C = m.polynomials()
    zi = z[:, None, None, None] ** -np.arange(A.shape[0])[None, :, None, None]
    noise_tf = np.linalg.solve((zi * A[None]).sum(1), (zi * C[None]).sum(1))
    np.testing.assert_allclose(noise_tf, dk.innovation_model().freqresp(w), rtol=1e-9, atol=1e-12)


def test_matrix_delta_map_is_the_scalar_map_entry_by_entry_and_inverts():
    rng = np.random.default_rng(2)
    A, B, C = rng.standard_normal((2, 2, 2)) * 0.3, rng.standard_normal((2, 2, 2)), rng.standard_normal((1, 2, 2)) * 0.2
    al, be, ga = mimo.mimo_shift_to_delta(A, B, C, 0.4)
    for r in range(2):
        for c in range(2):
            if r == c:
                a_s, b_s, g_s = lqgltr.shift_to_delta(A[:, r, c], B[:, r, c], C[:, r, c], 0.4)
                np.testing.assert_allclose(al[:, r, c], a_s, rtol=1e-14)
                np.testing.assert_allclose(ga[:, r, c], g_s, rtol=1e-14)
            else:  # an off-diagonal entry has no leading qⁿ: Ts⁻ⁿ Σ A_k,rc (1 + Ts γ)ⁿ⁻ᵏ
                g = 0.37
                lhs = sum(A[k, r, c] * (1 + 0.4 * g) ** (1 - k) for k in range(2)) / 0.16
                assert abs(lhs - np.polyval(np.r_[0.0, al[:, r, c]], g)) < 1e-12
            beta = lqgltr.shift_to_delta(A[:, 0, 0], B[:, r, c], (), 0.4)[1]
            np.testing.assert_allclose(be[:, r, c], beta, rtol=1e-14)
    A2, B2, C2 = mimo.mimo_delta_to_shift(al, be, ga, 0.4)
    np.testing.assert_allclose(A2, A, atol=1e-12)
    np.testing.assert_allclose(B2, B, atol=1e-12)
    np.testing.assert_allclose(C2[:1], C, atol=1e-12)
    m = mimo.MimoARMAX(A, B, C, Ts=0.4)
    m2 = mimo.MimoARMAX.from_delta(*m.delta_parameters(), Ts=0.4)
    np.testing.assert_allclose(m2.A, A, atol=1e-12)


def test_innovation_form_is_block_observer_canonical():
    m = qt.arx_plant("P-", Ts=5.0)
    s = m.innovation_form()
    A, B = m.A, m.B
    np.testing.assert_array_equal(s.F[:2, :2], -A[0])
    np.testing.assert_array_equal(s.F[2:, :2], -A[1])
    np.testing.assert_array_equal(s.F[:2, 2:], np.eye(2))
    np.testing.assert_array_equal(s.G, np.vstack(B))
    np.testing.assert_array_equal(s.K, -np.vstack(A))  # kp = c - a with C = I
    np.testing.assert_array_equal(s.H, np.eye(2, 4))
    # its poles are the roots of det(z² A(z⁻¹)) and its zeros those of det(B1 z + B2)
    z = s.zeros()
    for zz in z:
        assert abs(np.linalg.det(B[0] * zz + B[1])) < 1e-12
    for pz in s.poles():
        assert abs(np.linalg.det(pz**2 * np.eye(2) + A[0] * pz + A[1])) < 1e-12


# ---------------------------------------------------------------- the benchmark

@pytest.mark.parametrize("point, mp", [("P-", True), ("P+", False)])
def test_quadruple_tank_zeros(point, mp):
    zc = qt.zeros_closed_form(point)
    np.testing.assert_allclose(np.sort(qt.linearized(point).zeros().real), zc, rtol=1e-10)
    g1, g2 = qt.OPERATING_POINTS[point]["gamma"]
    assert (g1 + g2 > 1) == mp  # Johansson: minimum phase iff 1 < γ1 + γ2 ≤ 2
    assert np.all(zc < 0) == mp and np.sum(zc > 0) == (0 if mp else 1)
    expected = {"P-": (-0.058, -0.017), "P+": (-0.056, 0.013)}[point]
    np.testing.assert_allclose(zc, expected, atol=6e-4)
    Tr = {"P-": (62.7, 90.3, 23.9, 30.0), "P+": (63.2, 91.4, 39.0, 56.1)}[point]
    np.testing.assert_allclose(qt.time_constants(point), Tr, atol=0.05)
    d = qt.arx_plant(point, Ts=5.0)
    assert d.is_minimum_phase() == mp
    assert d.is_stable()


def test_cheap_control_settles_at_the_minimum_variance_level_on_p_minus():
    plant = qt.arx_plant("P-", Ts=5.0, sigma2=0.01)
    for form in ("shift", "delta"):
        mc = lqgltr.monte_carlo(plant, seeds=range(24), N=1500, form=form)
        assert mc.var.shape == (24, 2)
        assert not mc.diverged.any()
        np.testing.assert_array_less(mc.var_median, 1.1 * 0.01)
        np.testing.assert_array_less(0.9 * 0.01, mc.var_median)
    mc = lqgltr.monte_carlo(plant, seeds=range(12), N=1500, form="continuous", rho=1e-2, warmup=40)
    assert not mc.diverged.any()
    np.testing.assert_array_less(mc.var_median, 2.0 * 0.01)


@pytest.mark.parametrize("method", ["rplr", "rpem"])
@pytest.mark.parametrize("form", ["shift", "delta"])
def test_armax_loop_with_rplr_rpem_settles_at_the_minimum_variance_level(method, form):
    # a 2 × 2 ARMAX plant with coloured noise (C ≠ I), delay 1: under minimum-variance
    # control y = e, so each channel's variance tends to its Σe entry (0.01)
    A = np.array([[[-0.5, 0.1], [0.0, -0.4]]])
    B = np.array([[[1.0, 0.2], [0.1, 0.8]]])
    C = np.array([[[0.5, 0.0], [0.1, 0.3]]])
    plant = mimo.MimoARMAX(A, B, C, Sigma=0.01, Ts=1.0)
    mc = lqgltr.monte_carlo(plant, seeds=range(6), N=3000, form=form, order=1, method=method, nc=1)
    assert not mc.diverged.any() and mc.var.shape == (6, 2)
    np.testing.assert_array_less(mc.var_median, 1.1 * 0.01)
    np.testing.assert_array_less(0.9 * 0.01, mc.var_median)
    if form == "shift":
        # the extended-least-squares estimates find A, B and C; common-regressor RLS with the
        # same A, B orders (the check's control) is biased by the coloured noise
        truth = _mimo_model._join_theta(A, B, C)
        err = [np.abs(lqgltr.simulate(plant, form="shift", N=3000, order=1, method=m, nc=nc, seed=s,
                                      trajectories=False)
                      .theta_final[:4 if m == "rls" else 6] - truth[:4 if m == "rls" else 6]).max()
               for m, nc in [(method, 1), ("rls", 0)] for s in range(4)]
        assert np.median(err[:4]) < 0.12 < 0.15 < np.median(err[4:])


def test_safeguard_keeps_the_loop_stable_on_p_plus():
    plant = qt.arx_plant("P+", Ts=5.0, sigma2=0.01)
    for form in ("shift", "delta"):
        mc = lqgltr.monte_carlo(plant, seeds=range(16), N=1500, form=form)
        assert not mc.diverged.any()
        assert np.all(mc.seed_safeguards["unstable_zero"] > 1000)  # nearly every sample: LQ fallback
        assert np.all(np.isfinite(mc.var)) and np.max(mc.var) < 50.0
    # the cheap-control gain without the safeguard: the plant's zero at 1.066 is cancelled
    r = lqgltr.simulate(plant, form="shift", N=400, nmp_rho=0.0, seed=0)
    assert r.safeguards["unstable_zero"] > 0


# ---------------------------------------------------------------- the public entry points

def test_simulate_monte_carlo_and_controller_dispatch_to_the_mimo_loop():
    plant = qt.arx_plant("P-", Ts=5.0)
    r = lqgltr.simulate(plant, form="delta", N=200, seed=3)
    assert isinstance(r, lqgltr.SimulationResult) and r.p == 2
    assert r.y.shape == (200, 2) and r.u.shape == (200, 2) and r.theta.shape == (200, 8, 2)
    assert r.control_gain.shape == (2, 4) and r.filter_gain.shape == (4, 2)
    mc = lqgltr.monte_carlo(plant, seeds=[3, 4], N=200, form="delta", threads=1)
    mc2 = lqgltr.monte_carlo(plant, seeds=[3, 4], N=200, form="delta", threads=2)
    np.testing.assert_array_equal(mc.var, mc2.var)
    np.testing.assert_array_equal(mc.var[0], r.var)
    # the controller for a plant of one's own, stepped by hand, is the simulate loop
    e = 0.1 * np.random.default_rng(0).standard_normal((120, 2))
    r = lqgltr.simulate(plant, form="shift", N=120, noise=e, seed=7)
    ctl = lqgltr.AdaptiveController("shift", 5.0, 2, p=2, seed=7)
    assert isinstance(ctl, lqgltr.AdaptiveController) and ctl.p == 2
    y_hist, u_hist = np.zeros((120, 2)), np.zeros((120, 2))
    for t in range(120):
        yt = e[t] + sum(-plant.A[k] @ y_hist[t - k - 1] + plant.B[k] @ u_hist[t - k - 1] for k in range(2) if t > k)
        y_hist[t] = yt
        u_hist[t] = ctl.step(yt)
    np.testing.assert_allclose(y_hist, r.y, rtol=0, atol=1e-12 * max(1, np.abs(r.y).max()))
    np.testing.assert_allclose(u_hist, r.u, rtol=0, atol=1e-12 * max(1, np.abs(r.u).max()))
    assert ctl.safeguards == r.safeguards
    # a continuous state-space plant is sampled by ZOH, white measurement noise
    rs = lqgltr.simulate(qt.linearized("P-"), Ts=5.0, form="shift", N=100, sigma2=0.01)
    assert rs.y.shape == (100, 2)


def test_seed_gives_the_same_noise_stream_as_the_siso_loop_for_p1():
    siso = lqgltr.ARMAX([-0.5], [1.0], sigma2=0.1, Ts=1.0)
    multi = mimo.MimoARMAX([[[-0.5]]], [[[1.0]]], Sigma=0.1, Ts=1.0)
    r1 = lqgltr.simulate(siso, form="shift", N=50, order=1, seed=4, estimate=False, theta0=[0.0, 0.0])
    r2 = lqgltr.simulate(multi, form="shift", N=50, order=1, seed=4, estimate=False, theta0=np.zeros((2, 1)))
    np.testing.assert_array_equal(r1.y, r2.y[:, 0])


@pytest.mark.parametrize("form, rho", [("shift", 0.0), ("delta", 0.0)])
def test_p1_adaptive_loop_is_the_siso_loop_bit_for_bit(form, rho):
    # the whole loop (estimation, redesign, safeguards, filter and control law) for a 1 × 1
    # plant gives the SISO loop's trajectories, whose numbers tests/test_golden.py pins
    # (the LQ gain, ρ > 0, and the continuous design come from the matrix DARE / CAREs,
    # the SISO loop's second-order model from the closed-form n = 2 kernel: equal to
    # rounding, below)
    siso = lqgltr.ARMAX([-1.2, 0.44], [1.0, 0.5], sigma2=0.1, Ts=1.0)
    multi = mimo.MimoARMAX([[[-1.2]], [[0.44]]], [[[1.0]], [[0.5]]], Sigma=0.1, Ts=1.0)
    r1 = lqgltr.simulate(siso, form=form, N=1000, order=2, rho=rho, seed=4)
    r2 = lqgltr.simulate(multi, form=form, N=1000, order=2, rho=rho, seed=4)
    assert isinstance(r2, lqgltr.SimulationResult) and r2.y.shape == (1000, 1)
    assert r1.y.tobytes() == np.ascontiguousarray(r2.y[:, 0]).tobytes()
    assert r1.u.tobytes() == np.ascontiguousarray(r2.u[:, 0]).tobytes()
    assert r1.safeguards == r2.safeguards


@pytest.mark.parametrize("form", ["shift", "delta", "continuous"])
def test_p1_lq_loop_is_the_siso_loop_to_rounding(form):
    siso = lqgltr.ARMAX([-1.2, 0.44], [1.0, 0.5], sigma2=0.1, Ts=1.0)
    multi = mimo.MimoARMAX([[[-1.2]], [[0.44]]], [[[1.0]], [[0.5]]], Sigma=0.1, Ts=1.0)
    r1 = lqgltr.simulate(siso, form=form, N=1000, order=2, rho=0.01, seed=4)
    r2 = lqgltr.simulate(multi, form=form, N=1000, order=2, rho=0.01, seed=4)
    scale = max(1.0, np.max(np.abs(r1.u)))
    np.testing.assert_allclose(r2.u[:, 0], r1.u, rtol=0, atol=1e-11 * scale)
    np.testing.assert_allclose(r2.y[:, 0], r1.y, rtol=0, atol=1e-11 * scale)
    assert r1.safeguards == r2.safeguards


# ---------------------------------------------------------------- recovery

def test_recovery_of_a_minimum_phase_model_is_perfect_with_cheap_control():
    m = qt.arx_plant("P-", Ts=5.0)
    w = np.logspace(-3, np.log10(np.pi / 5), 60)
    for form in ("shift", "delta"):
        res = mimo.recovery_of_model(m, w, form=form)
        assert res.sv_phi.shape == (60, 2)
        assert res.max_ratio < 1e-8 and res.closed_loop_stable
    rc = mimo.recovery_of_model(m, w, form="continuous", rho=1e-6)
    assert rc.closed_loop_stable and rc.max_ratio < 0.2
    with pytest.warns(lqgltr.NonMinimumPhaseWarning):
        rn = mimo.recovery_of_model(qt.arx_plant("P+", Ts=5.0), w, form="shift", rho=0.0)
    assert not rn.closed_loop_stable  # cheap control cancels the unstable zero
    with pytest.warns(lqgltr.NonMinimumPhaseWarning):
        rl = mimo.recovery_of_model(qt.arx_plant("P+", Ts=5.0), w, form="shift")  # the loop's LQ fallback
    assert rl.rho == lqgltr.config.DEFAULTS.nmp_rho and rl.closed_loop_stable and rl.max_ratio > 0.1


def test_design_for_the_estimated_model_stabilises_the_plant_and_recovers():
    # closed-loop identification under minimum-variance control does not make θ̂ converge
    # to the plant's parameters (the low-frequency gain is not excited), but the design
    # for θ̂ must recover its own target and stabilise the true plant (self-tuning)
    plant = qt.arx_plant("P-", Ts=5.0)
    w = np.logspace(-3, np.log10(np.pi / 5), 40)
    for form in ("shift", "delta"):
        r = lqgltr.simulate(plant, form=form, N=3000, seed=2)
        m = r.model()
        assert m.is_minimum_phase()
        res = mimo.recovery_of_model(m, w, form=form)
        assert res.max_ratio < 1e-8 and res.closed_loop_stable
        true_loop = lqgltr.feedback_loop(plant.innovation_form().to_form(form), res.comp)
        assert true_loop.is_stable()


def test_readme_multivariable_example_runs():
    import pathlib
    import re

    text = (pathlib.Path(__file__).resolve().parents[1] / "README.md").read_text(encoding="utf-8")
    code = re.search(r"## Multivariable plants\n.*?```python\n(.*?)```", text, re.S).group(1)
    ns: dict = {"lqgltr": lqgltr}
    exec(compile(code, "README.md", "exec"), ns)
    assert np.all(np.abs(ns["r"].var - 0.01) < 0.003)


def _minimum_phase_plant(p, seed):
    # a random minimum-phase p × p ARX plant of order 2 at Ts = 0.5: poles near
    # -0.53 ± 0.37j on each channel, det B(z) = det B1 · Π (z - z_i), z_i in (-0.7, 0.7)
    rng = np.random.default_rng(seed)
    pole = -0.53 + 0.37j
    A = np.stack([-2 * pole.real * np.eye(p) + 0.05 * rng.standard_normal((p, p)), abs(pole) ** 2 * np.eye(p)])
    B1 = np.eye(p) + 0.3 * rng.standard_normal((p, p))
    Z = np.diag(rng.uniform(-0.7, 0.7, p))
    return mimo.MimoARMAX(A, np.stack([B1, -B1 @ Z]), None, 0.01 * np.eye(p), 0.5)


@pytest.mark.parametrize("p", [2, 3])
def test_continuous_loop_does_not_diverge_on_minimum_phase_plants(p):
    # At Ts = 0.5 the CARE design (32)-(36) of these plants often fails the sampled-loop
    # test, the true model's too, so unstable_loop refuses designs for most of the run; a
    # held design that no longer stabilises the current model gives way to the checked LQ
    # fallback (docs/conventions.md, "Safeguards"). Holding whatever the first, badly
    # determined estimates gave diverged in 4 of these 12 runs for p = 2 and 6 for p = 3.
    refused = 0
    for seed in range(12):
        plant = _minimum_phase_plant(p, seed)
        assert plant.is_minimum_phase() and plant.is_stable()
        r = lqgltr.simulate(plant, form="continuous", N=1000, seed=seed, rho=1e-2)  # DivergenceError fails
        assert np.all(r.var < 1.0), (seed, r.var, r.safeguards)
        refused += r.safeguards["unstable_loop"]
    assert refused > 1000  # the case in question: long runs of refused designs


def test_a_held_design_that_fails_the_current_model_gives_way_to_the_lq_fallback():
    # the rule itself, with fixed estimates: a design accepted for one model is held when
    # the next model's CARE design fails the sampled-loop test; it does not stabilise that
    # model, so the LQ compensator of the model takes its place (the reference loop's
    # construction, tests/reference_loop_mimo.py)
    Ts, rho = 0.5, 1e-2

    def theta(seed):
        al, be, _ = _minimum_phase_plant(2, seed).delta_parameters()
        return _mimo_model._join_theta(np.asarray(al), np.asarray(be), NONE)

    ctl = lqgltr.AdaptiveController(form="continuous", Ts=Ts, rho=rho, estimate=False, warmup=0, theta0=theta(2), p=2)
    ctl.step(np.zeros(2))
    assert ctl.has_design and ctl.safeguards["unstable_loop"] == 0
    held = ctl.control_gain
    current = theta(0)
    ctl.set_theta(current)
    ctl.step(np.zeros(2))
    assert ctl.safeguards["unstable_loop"] == 1
    Tt = current.T
    F = ref.companion(np.array([Tt[:, 2 * k:2 * k + 2] for k in range(2)]))
    G = np.concatenate([Tt[:, 4 + 2 * k:6 + 2 * k] for k in range(2)])
    cbin = np.concatenate([np.eye(2) * 2 / Ts, np.eye(2) / Ts**2])
    Kp = cbin - np.concatenate([Tt[:, 2 * k:2 * k + 2] for k in range(2)])
    H = np.eye(2, 4)
    fb = ref.lq_compensator(F, G, Kp, H, rho, Ts, "zoh-direct")
    assert ref.sampled_loop_stable(F, G, H, fb, Ts, "zoh-direct")
    np.testing.assert_allclose(ctl.control_gain, fb[2], rtol=1e-8, atol=1e-10)
    assert not np.allclose(ctl.control_gain, held)


def test_one_result_type_for_every_plant_size():
    plant = qt.arx_plant("P-", Ts=5.0)
    r = lqgltr.simulate(plant, form="delta", N=200, seed=3)
    one = lqgltr.simulate(lqgltr.ARMAX([-1.2, 0.44], [1.0, 0.5], Ts=1.0), N=200, seed=3)
    assert type(r) is type(one) is lqgltr.SimulationResult and (r.p, one.p) == (2, 1)
    assert r.var.shape == (2,) and isinstance(one.var, float)
    assert "p=2" in repr(r) and "p=" not in repr(one) and len(repr(r)) < 400
    assert isinstance(r.model(), mimo.MimoARMAX) and isinstance(one.model(), lqgltr.ARMAX)
    mc = lqgltr.monte_carlo(plant, seeds=range(5), N=200, form="delta")
    assert type(mc) is lqgltr.MonteCarloResult and mc.p == 2 and mc.var.shape == (5, 2)
    np.testing.assert_array_equal(mc.var_median, np.median(mc.var, axis=0))
    q1, q3 = np.percentile(mc.var, [25, 75], axis=0)
    np.testing.assert_allclose(mc.var_iqr, q3 - q1, rtol=1e-12)
    # diverged runs (+inf) per channel: an infinite median, never NaN
    var = np.array([[1.0, np.inf], [2.0, np.inf], [np.inf, 3.0]])
    hand = lqgltr.MonteCarloResult(seeds=np.arange(3), var=var, ms=var, ms_u=var, safeguards={},
                                   diverged=np.array([True, True, True]), diverged_at=np.array([5, 6, 7]),
                                   window=(1, 10), N=10, p=2)
    assert hand.var_median.tolist() == [2.0, np.inf] and hand.var_iqr[1] == np.inf
    assert "p=2" in repr(hand)


def test_one_controller_class_for_every_plant_size():
    one, two = lqgltr.AdaptiveController("shift", 5.0, 2), lqgltr.AdaptiveController("shift", 5.0, 2, p=2, seed=1)
    assert type(one) is type(two) is lqgltr.AdaptiveController and (one.p, two.p) == (1, 2)
    assert isinstance(one.step(0.1), float) and two.step([0.1, 0.0]).shape == (2,)
    assert two.theta.shape == (8, 2) and "(p=2, " in repr(two) and "(p=" not in repr(one)
    # a number as the set point of every channel is the same step as p equal values
    a, b = two.copy(), two.copy()
    for y in np.random.default_rng(3).normal(0.0, 0.1, (30, 2)):
        assert a.step(y, r=0.5).tobytes() == b.step(y, r=[0.5, 0.5]).tobytes()
    assert a.tracking and b.tracking
    with pytest.raises(lqgltr.InvalidParameterError):
        lqgltr.AdaptiveController("shift", 5.0, 2, max_cond=10.0)  # one channel has no cond(HG)
    with pytest.raises(lqgltr.ShapeError):
        lqgltr.AdaptiveController("shift", 5.0, 2, p=2, theta0=np.zeros(8))
    with pytest.raises(lqgltr.ShapeError):
        two.set_theta(np.zeros(8))
    two.set_theta(np.full((8, 2), 0.1))
    np.testing.assert_array_equal(two.theta, np.full((8, 2), 0.1))


_ONE = lqgltr.ARMAX.from_continuous([1, 5], [1, 6, 11, 6], Ts=0.5, sigma2=0.1)
_ONE_ARMA = lqgltr.ARMAX([-1.2, 0.5], [0.3, 0.2], [0.4], sigma2=0.05, Ts=0.5)


def _as_1x1(plant):
    """The single-channel ARMAX plant as a 1 × 1 multivariable one (the p × p path)."""
    col = lambda v: np.asarray(v, dtype=float).reshape(-1, 1, 1)  # noqa: E731
    C = col(plant.c) if len(plant.c) else None
    return lqgltr.MimoARMAX(col(plant.a), col(plant.b), C, Sigma=[[plant.sigma2]], Ts=plant.Ts)


@pytest.mark.parametrize("form", ["shift", "delta", "continuous"])
@pytest.mark.parametrize("case", [
    dict(),
    dict(rho=1e-2),
    dict(controller="predictor"),
    dict(r=np.r_[np.zeros(100), np.ones(200)], load=0.2, offset=True),
    dict(r=0.5, u_max=2.0),
    dict(plant=_ONE_ARMA, nc=1, method="rplr"),
    dict(order=3, warmup=30, excitation=0.5),
])
def test_one_channel_through_the_multivariable_path_is_the_single_channel_loop(form, case):
    # p = 1 through the p × p path (a 1 × 1 MimoARMAX) gives the single-channel loop's
    # numbers bit for bit: one controller, one policy
    case = dict(case)
    if form == "continuous" and case.get("controller") == "predictor":
        pytest.skip("the predictor law is the shift and delta forms' (16)")
    if form == "continuous":
        case.setdefault("rho", 1e-3)
    plant = case.pop("plant", _ONE)
    a = lqgltr.simulate(plant, form=form, N=300, seed=5, **case)
    b = lqgltr.simulate(_as_1x1(plant), form=form, N=300, seed=5, **case)
    assert b.p == 1 and a.p == 1
    for name in ("y", "u"):
        assert np.array_equal(np.ravel(getattr(a, name)), np.ravel(getattr(b, name))), name
    assert np.array_equal(np.reshape(a.theta, (a.theta.shape[0], -1)), np.reshape(b.theta, (b.theta.shape[0], -1)))
    for name in ("var", "ms", "ms_u"):
        assert np.ravel(getattr(a, name))[0] == np.ravel(getattr(b, name))[0], name
    assert a.safeguards == b.safeguards


@pytest.mark.parametrize("lanes", ["1", "4", "auto"])
@pytest.mark.parametrize("form", ["shift", "delta"])
def test_one_channel_monte_carlo_through_the_multivariable_path_is_the_single_channel_one(form, lanes, monkeypatch):
    # the single-channel plant runs in SIMD lanes where the CPU has them, the 1 × 1
    # multivariable plant on the scalar engine: the same numbers, seed by seed
    monkeypatch.setenv("LQGLTR_LANES", lanes)
    seeds = range(6)
    a = lqgltr.monte_carlo(_ONE, seeds, N=400, form=form)
    b = lqgltr.monte_carlo(_as_1x1(_ONE), seeds, N=400, form=form)
    assert b.var.shape == (6, 1) and a.var.shape == (6,)
    for name in ("var", "ms", "ms_u"):
        assert np.array_equal(getattr(a, name), np.ravel(getattr(b, name))), name
    assert a.safeguards == b.safeguards
    assert np.array_equal(a.diverged_at, b.diverged_at)


# ---------------------------------------------------------------- the hybrid simulation, p × p

def _hybrid_plant():
    """A 2 × 2 continuous plant of 4 states, coupled through B (strictly proper)."""
    A = np.array([[0.0, 1.0, 0.0, 0.0], [-2.0, -3.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0], [0.0, 0.0, -1.0, -2.0]])
    B = np.array([[0.0, 0.0], [1.0, 0.3], [0.0, 0.0], [0.2, 1.0]])
    C = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0]])
    return lqgltr.StateSpace(A, B, C)


def test_hybrid_simulation_of_a_2x2_loop_equals_the_exact_discretisation_of_the_coupled_loop():
    # estimation off: plant and the block compensator (31) form one LTI system over each
    # sample, z' = Mc z + Nc e[t]; its exact discretisation (SciPy expm) must match the
    # engine's Runge-Kutta integration. The model's continuous realisation is the block
    # observer-canonical form of the delta parameters: Am = [[-α1, I], [-α2, 0]],
    # Bm = [β1; β2], Cm = [I 0]; Kc from the CARE (32)-(33), Kf from (35)-(36).
    import scipy.linalg

    from lqgltr import ltr

    Ts, rho, p = 0.2, 1e-2, 2
    plant = _hybrid_plant()
    A, B, C = plant.A, plant.B, plant.C
    alpha = np.array([[[2.5, 0.1], [0.0, 1.8]], [[1.5, 0.0], [0.1, 0.9]]])
    beta = np.array([[[0.1, 0.0], [0.0, 0.1]], [[1.0, 0.3], [0.2, 1.0]]])  # zeros of det(β1 s + β2) at s < 0
    I2, Z2 = np.eye(2), np.zeros((2, 2))
    Am = np.block([[-alpha[0], I2], [-alpha[1], Z2]])
    Bm = np.vstack([beta[0], beta[1]])
    Cm = np.hstack([I2, Z2])
    # γ − α: C = I is q² I in delta form, γ1 = 2/Ts I, γ2 = 1/Ts² I (the scalar map (42) entry by entry)
    k = np.vstack([2 / Ts * I2 - alpha[0], I2 / Ts**2 - alpha[1]])
    Kc = ltr.lq_gain(Am, Bm, Cm, rho, form="continuous").Kc
    Kf = ltr.continuous_filter_gain(Am, Cm, k @ k.T, mu=1.0).Kf
    n, nn = A.shape[0], Am.shape[0]
    Mc = np.block([[A, B @ Kc], [Kf @ C, Am + Bm @ Kc - Kf @ Cm]])
    Nc = np.vstack([np.zeros((n, p)), Kf])
    m = n + nn
    aug = np.zeros((m + p, m + p))
    aug[:m, :m] = Mc * Ts
    aug[:m, m:] = Nc * Ts
    E = scipy.linalg.expm(aug)
    Phi, Gam = E[:m, :m], E[:m, m:]
    N = 120
    e = np.random.default_rng(7).normal(0, 0.3, (N, p))
    z = np.zeros(m)
    y_ref, u_ref = np.zeros((N, p)), np.zeros((N, p))
    for t in range(N):
        y_ref[t] = C @ z[:n] + e[t]
        u_ref[t] = Kc @ z[n:]
        z = Phi @ z + Gam @ e[t]
    theta0 = _mimo_model._join_theta(alpha, beta, NONE)
    r = lqgltr.simulate(plant, Ts=Ts, form="continuous", continuous_impl="hybrid", substeps=50, N=N, noise=e,
                        estimate=False, theta0=theta0, warmup=0, rho=rho)
    assert r.y.shape == (N, p) and r.u.shape == (N, p)
    assert not any(r.safeguards.values()), r.safeguards
    np.testing.assert_allclose(r.control_gain, Kc, rtol=1e-7, atol=1e-9 * np.abs(Kc).max())
    np.testing.assert_allclose(r.filter_gain, Kf, rtol=1e-7, atol=1e-9 * np.abs(Kf).max())
    np.testing.assert_allclose(r.y, y_ref, atol=1e-8)
    np.testing.assert_allclose(r.u, u_ref, atol=1e-7 * max(1, np.abs(u_ref).max()))
    assert np.abs(u_ref).max() > 0.1  # the compensator acted


def test_hybrid_adaptive_2x2_run_converges_in_substeps_and_refuses_bad_use():
    plant = _hybrid_plant()
    kw = dict(Ts=0.5, form="continuous", continuous_impl="hybrid", seed=3, N=200, rho=1e-2)
    r10 = lqgltr.simulate(plant, substeps=10, **kw)
    r40 = lqgltr.simulate(plant, substeps=40, **kw)
    assert r40.y.shape == (200, 2) and np.all(np.isfinite(r40.y)) and np.all(np.isfinite(r40.theta))
    np.testing.assert_allclose(r10.y, r40.y, atol=1e-4)
    assert np.all(r40.var < 10.0)
    # the sampled continuous loop and the hybrid one see the same plant: comparable variance
    z = lqgltr.simulate(plant, Ts=0.5, form="continuous", seed=3, N=200, rho=1e-2)
    assert np.all(r40.var < 10 * z.var + 0.1)
    with pytest.raises(lqgltr.InvalidParameterError):
        lqgltr.simulate(plant, r=[1.0, 0.0], **kw)
    with pytest.raises(lqgltr.InvalidParameterError):
        lqgltr.simulate(plant, substeps=0, **kw)
    with pytest.raises(lqgltr.InvalidParameterError):
        lqgltr.simulate(plant.to_discrete(0.5), **kw)  # a discrete plant
    with pytest.raises(lqgltr.InvalidParameterError):
        lqgltr.monte_carlo(plant, seeds=range(2), **{k: v for k, v in kw.items() if k != "seed"})


@pytest.mark.parametrize("channels", [1, 2])
def test_hybrid_simulation_refuses_a_set_point_and_a_sampled_plant_in_the_same_words_for_one_channel_and_p(channels):
    plant = lqgltr.StateSpace([[-1.0]], [[1.0]], [[1.0]]) if channels == 1 else _hybrid_plant()
    kw = dict(Ts=0.5, form="continuous", continuous_impl="hybrid", N=20)
    with pytest.raises(lqgltr.InvalidParameterError, match=r"^the hybrid simulation runs the paper's regulator: "
                       r"no set point r, no load \(use the sampled continuous_impl='zoh-direct'\)$"):
        lqgltr.simulate(plant, r=[1.0] * channels if channels > 1 else 1.0, **kw)
    with pytest.raises(lqgltr.InvalidParameterError, match=r"^continuous_impl='hybrid' simulates the plant in "
                       r"continuous time: pass an lqgltr.StateSpace plant$"):
        lqgltr.simulate(plant.to_discrete(0.5), **kw)
