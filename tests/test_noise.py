"""The physical noise model (``lqgltr.NoisyPlant``): Van Loan's covariance against
quadrature and a closed form, the sampled model against the continuous one (the state
covariance does not depend on ``Ts``), the innovation form against the physical output
spectrum, the runs against the stationary variance, and the refusals."""

import numpy as np
import pytest
import scipy.integrate as si
import scipy.linalg as sl

import lqgltr
from lqgltr.errors import InvalidParameterError, NonFiniteError, ShapeError

PAPER = lqgltr.StateSpace.from_transfer_function([1, 5], [1, 6, 11, 6])


def _random_stable(rng, n):
    X = rng.normal(size=(n, n))
    return X - (np.max(np.linalg.eigvals(X).real) + rng.uniform(0.2, 2.0)) * np.eye(n)


@pytest.mark.parametrize("Ts", [0.01, 0.5, 2.0])
def test_van_loan_equals_the_integral_by_quadrature(Ts):
    rng = np.random.default_rng(int(Ts * 100))
    for n in (1, 2, 4):
        A = _random_stable(rng, n)
        E = rng.normal(size=(n, 2))
        Q = E @ E.T
        def integrand(t, A=A, Q=Q):
            return sl.expm(A * t) @ Q @ sl.expm(A * t).T

        want, _ = si.quad_vec(integrand, 0.0, Ts, epsabs=0, epsrel=1e-12)
        np.testing.assert_allclose(lqgltr.van_loan(A, Q, Ts), want, rtol=1e-9, atol=1e-14 * np.abs(want).max())


def test_van_loan_of_a_first_order_system_is_the_closed_form():
    for a, q, Ts in [(0.5, 2.0, 0.1), (3.0, 0.7, 1.0), (1e-3, 1.0, 0.01)]:
        got = lqgltr.van_loan([[-a]], [[q]], Ts)[0, 0]
        assert got == pytest.approx(q * -np.expm1(-2 * a * Ts) / (2 * a), rel=1e-12)


@pytest.mark.parametrize("Ts", [0.5, 0.1, 0.02, 0.005, 0.001])
def test_the_sampled_state_has_the_continuous_stationary_covariance(Ts):
    # P = F P Fᵀ + Qd at every Ts: the same physical noise, whatever the sampling
    plant = lqgltr.NoisyPlant(PAPER.A, PAPER.B, PAPER.C, W=1.0, E=[[0.3], [1.0], [-0.2]], measurement_variance=0.01)
    F, _ = lqgltr.zoh(plant.A, plant.B, Ts)
    P = sl.solve_discrete_lyapunov(F, plant.process_noise_covariance(Ts))
    np.testing.assert_allclose(P, plant.state_covariance(), rtol=1e-7)


def _spectrum_physical(plant, Ts, w):
    F, _ = lqgltr.zoh(plant.A, plant.B, Ts)
    z = np.exp(1j * w * Ts)
    T = plant.C @ np.linalg.inv(z * np.eye(plant.nstates) - F)
    return T @ plant.process_noise_covariance(Ts) @ T.conj().T + plant.measurement_covariance(Ts)


def _spectrum_innovation(model, S, w):
    z = np.exp(1j * w * model.Ts)
    T = model.H @ np.linalg.inv(z * np.eye(model.nstates) - model.F) @ model.K + np.eye(S.shape[0])
    return T @ S @ T.conj().T


@pytest.mark.parametrize("Ts", [0.5, 0.05, 0.002])
@pytest.mark.parametrize("meas", [{"V": 0.02}, {"measurement_variance": 0.01}])
def test_the_innovation_form_has_the_physical_output_spectrum(Ts, meas):
    plant = lqgltr.NoisyPlant(PAPER.A, PAPER.B, PAPER.C, W=2.0, **meas)
    model, S = plant.sample(Ts)
    np.testing.assert_array_equal(model.H, plant.C)
    for w in np.pi / Ts * np.array([1e-3, 0.01, 0.1, 0.5, 0.99]):
        np.testing.assert_allclose(_spectrum_innovation(model, S, w), _spectrum_physical(plant, Ts, w), rtol=1e-7)
    # the one-step prediction error is at least the measurement noise
    assert S[0, 0] >= plant.measurement_covariance(Ts)[0, 0]


def test_two_channels_have_the_physical_spectrum_too():
    rng = np.random.default_rng(7)
    A = _random_stable(rng, 4)
    B, C = rng.normal(size=(4, 2)), rng.normal(size=(2, 4))
    V = np.array([[0.03, 0.01], [0.01, 0.02]])
    plant = lqgltr.NoisyPlant(A, B, C, W=np.diag([1.0, 0.5]), V=V)
    assert plant.shape == (2, 2)
    model, S = plant.sample(0.1)
    for w in [0.1, 3.0, 30.0]:
        np.testing.assert_allclose(_spectrum_innovation(model, S, w), _spectrum_physical(plant, 0.1, w), rtol=1e-7)


def test_a_spectral_density_gives_v_over_ts_per_sample():
    plant = lqgltr.NoisyPlant(PAPER.A, PAPER.B, PAPER.C, W=1.0, V=0.02)
    for Ts in [0.5, 0.01]:
        assert plant.measurement_covariance(Ts)[0, 0] == pytest.approx(0.02 / Ts, rel=1e-15)
    fixed = lqgltr.NoisyPlant(PAPER.A, PAPER.B, PAPER.C, W=1.0, measurement_variance=0.02)
    assert fixed.measurement_covariance(0.5)[0, 0] == fixed.measurement_covariance(0.01)[0, 0] == 0.02


@pytest.mark.parametrize("Ts", [0.1, 0.02])
def test_the_open_loop_run_has_the_stationary_output_variance(Ts):
    # no design (θ̂ = 0 refused as small_hg, no probing): u = 0, the plant left alone
    plant = lqgltr.NoisyPlant(PAPER.A, PAPER.B, PAPER.C, W=1.0, measurement_variance=0.01)
    N = 400_000
    r = lqgltr.simulate(plant, Ts=Ts, N=N, form="shift", estimate=False, warmup=0, seed=3, window=(50_001, N))
    assert not np.any(r.u)
    assert r.var == pytest.approx(plant.output_variance(Ts)[0, 0], rel=0.05)


@pytest.mark.parametrize("Ts", [0.5, 0.1, 0.02, 0.005])
def test_the_adaptive_loop_runs_the_same_physical_plant_at_any_rate(Ts):
    plant = lqgltr.NoisyPlant(PAPER.A, PAPER.B, PAPER.C, W=1.0, measurement_variance=0.01)
    N = int(round(600 / Ts)) if Ts >= 0.02 else 30_000  # 600 s of the plant, or 150 s
    mc = lqgltr.monte_carlo(plant, seeds=range(8), Ts=Ts, form="delta", N=N)
    assert not mc.diverged.any()
    one = lqgltr.simulate(plant, Ts=Ts, form="delta", N=N, seed=2, trajectories=False)
    assert one.var == mc.var[2]
    if Ts >= 0.02:
        # the loop does better than the plant left alone (0.227 at every Ts); at 0.005
        # single seeds do not yet (the absolute hg_min refuses the true model there)
        assert np.median(mc.var) < plant.output_variance(Ts)[0, 0]
    if Ts >= 0.1:
        # and comes within 2.5 times the innovation variance S, the least any controller
        # achieves by cancelling every zero (the default keeps the sampling zero near -1
        # uncancelled at Ts = 0.1: tests/test_ringing_zero.py)
        S = plant.sample(Ts)[1][0, 0]
        assert 0.9 * S < np.median(mc.var) < 2.5 * S


def test_a_sweep_samples_the_plant_at_each_grid_ts():
    plant = lqgltr.NoisyPlant(PAPER.A, PAPER.B, PAPER.C, W=1.0, measurement_variance=0.01)
    df = lqgltr.sweep(plant, {"Ts": [0.5, 0.1]}, range(2), form="delta", N=600, progress=False)
    for Ts, g in df.groupby("Ts"):
        mc = lqgltr.monte_carlo(plant, seeds=range(2), Ts=Ts, form="delta", N=600)
        np.testing.assert_array_equal(g["var"].to_numpy(), mc.var)


def test_refusals_are_typed():
    A, B, C = PAPER.A, PAPER.B, PAPER.C
    with pytest.raises(InvalidParameterError, match="exactly one"):
        lqgltr.NoisyPlant(A, B, C, W=1.0)
    with pytest.raises(InvalidParameterError, match="exactly one"):
        lqgltr.NoisyPlant(A, B, C, W=1.0, V=0.1, measurement_variance=0.1)
    with pytest.raises(InvalidParameterError, match="semidefinite"):
        lqgltr.NoisyPlant(A, B, C, W=-1.0, V=0.1)
    with pytest.raises(InvalidParameterError, match="positive definite"):
        lqgltr.NoisyPlant(A, B, C, W=1.0, V=0.0)
    with pytest.raises(NonFiniteError):
        lqgltr.NoisyPlant(A, B, C, W=np.nan, V=0.1)
    with pytest.raises(ShapeError):
        lqgltr.NoisyPlant(A, B, C, W=np.eye(2), V=0.1)  # q = 1 for E = B
    with pytest.raises(ShapeError):
        lqgltr.NoisyPlant(A, B, C, W=1.0, E=np.ones((2, 1)), V=0.1)
    with pytest.raises(InvalidParameterError, match="symmetric"):
        lqgltr.NoisyPlant(A, B, C, W=[[1.0, 0.5], [0.0, 1.0]], E=np.ones((3, 2)), V=0.1)
    plant = lqgltr.NoisyPlant(A, B, C, W=1.0, V=0.1)
    with pytest.raises(InvalidParameterError, match="sigma2"):
        lqgltr.simulate(plant, Ts=0.5, N=10, sigma2=0.1)
    with pytest.raises(InvalidParameterError):
        plant.sample(0.0)
    unstable = lqgltr.NoisyPlant([[0.5]], [[1.0]], [[1.0]], W=1.0, V=0.1)
    with pytest.raises(InvalidParameterError, match="not stable"):
        unstable.state_covariance()


@pytest.mark.parametrize("rho", [1e-3, 1e-1])
def test_one_rho_means_one_continuous_design_at_every_rate(rho):
    # Q = HᵀH, R = ρ per sample weigh y² + ρ u² per unit time alike at every Ts: the LQ
    # gain of the exactly sampled plant tends to the continuous one (33), error O(Ts)
    A, B, C = PAPER.A, PAPER.B, PAPER.C
    Kc = np.asarray(lqgltr.lq_gain(A, B, C, rho, form="continuous").Kc)
    err = []
    for Ts in [0.01, 0.001]:
        F, G = lqgltr.zoh(A, B, Ts)
        Kd = np.asarray(lqgltr.lq_gain(F, G, C, rho, form="shift").Kc)
        err.append(np.linalg.norm(Kd - Kc) / np.linalg.norm(Kc))
    assert err[1] < 0.02
    assert 5 < err[0] / err[1] < 20


def test_a_two_channel_plant_runs_the_multivariable_loop_near_its_innovation_variance():
    A = np.array([[-1.0, 0.2], [0.1, -2.0]])
    plant = lqgltr.NoisyPlant(A, np.eye(2), np.eye(2), W=0.5 * np.eye(2), measurement_variance=0.01 * np.eye(2))
    S = plant.sample(0.1)[1]
    mc = lqgltr.monte_carlo(plant, seeds=range(3), Ts=0.1, N=3000, order=1, form="delta")
    assert mc.var.shape == (3, 2) and not mc.diverged.any()
    np.testing.assert_allclose(np.median(mc.var, axis=0), np.diag(S), rtol=0.15)
    one = lqgltr.simulate(plant, Ts=0.1, N=3000, order=1, form="delta", seed=1)
    assert one.y.shape == (3000, 2)
    np.testing.assert_array_equal(one.var, mc.var[1])
