"""The rest of the API under bad input: each failure once reproduced is a regression
test, named after what it checks. The contract: a finite, correct result or a typed
``LqgltrError`` with a message — never a crash, a hang, a bare ``OverflowError`` /
``MemoryError``, or a silent NaN, inf or meaningless number."""

from __future__ import annotations

import subprocess
import sys
import textwrap

import numpy as np
import pytest

import lqgltr
from lqgltr.adaptive import MonteCarloResult
from lqgltr.errors import DivergenceError, InvalidParameterError, LqgltrError, NonFiniteError

PLANT = lqgltr.ARMAX.from_continuous([1, 5], [1, 6, 11, 6], Ts=0.5, sigma2=0.1)
SS = lqgltr.StateSpace.from_transfer_function([1, 5], [1, 6, 11, 6])


def _in_subprocess(code):
    """Run ``code`` in a fresh interpreter (an abort must not take pytest with it)."""
    p = subprocess.run([sys.executable, "-c", textwrap.dedent(code)], capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, (p.returncode, p.stdout, p.stderr[-2000:])
    return p.stdout


@pytest.mark.parametrize("hybrid", [False, True])
def test_simulate_N_2_64_minus_1_is_a_typed_error_up_front(hybrid):
    # the recording's size check used to wrap to 0 (abort), the hybrid run to hang
    kw = "form='continuous', Ts=0.5, continuous_impl='hybrid'" if hybrid else "form='shift'"
    plant = "lqgltr.StateSpace.from_transfer_function([1, 5], [1, 6, 11, 6])" if hybrid else \
        "lqgltr.ARMAX([-1.5, 0.7], [1.0, 0.5], sigma2=0.1, Ts=0.5)"
    out = _in_subprocess(f"""
        import lqgltr
        try:
            lqgltr.simulate({plant}, N=2**64 - 1, {kw})
        except lqgltr.InvalidParameterError as e:
            print("typed:", e)
        """)
    assert "typed:" in out and "does not fit in memory" in out


@pytest.mark.parametrize("call", [
    lambda: lqgltr.simulate(PLANT, Ts=10**400, N=10),
    lambda: lqgltr.simulate(PLANT, rho=10**400, N=10),
    lambda: lqgltr.simulate(PLANT, sigma2=10**400, N=10),
    lambda: lqgltr.simulate(PLANT, P0=10**400, N=10),
    lambda: lqgltr.ARMAX([-0.5], [1.0], sigma2=10**400),
    lambda: lqgltr.Estimator(2, 2, P0=10**400),
    lambda: lqgltr.Estimator(2, 2, forgetting=10**400),
    lambda: lqgltr.kalman_gains([[0.5]], [[1.0]], [[1.0]], [[1.0]], Ts=10**400),
    lambda: lqgltr.dare([[10**400]], [[1.0]], [[1.0]], [[1.0]]),
    lambda: lqgltr.monte_carlo(PLANT, seeds=[0], N=10, rho=10**400),
], ids=["simulate-Ts", "simulate-rho", "simulate-sigma2", "simulate-P0", "ARMAX-sigma2", "Estimator-P0",
        "Estimator-forgetting", "kalman_gains-Ts", "dare-a", "monte_carlo-rho"])
def test_python_int_too_large_for_a_float_is_a_typed_error(call):
    with pytest.raises(InvalidParameterError, match="float64|real number|finite|must be"):
        call()


def test_monte_carlo_seed_2_63_runs_and_is_kept_exactly():
    r = lqgltr.monte_carlo(PLANT, seeds=[2**63, 2**64 - 1, 3], N=50)
    assert r.seeds.dtype == np.uint64 and int(r.seeds[0]) == 2**63 and int(r.seeds[1]) == 2**64 - 1
    # the same run as a single simulation with that seed
    assert r.var[0] == lqgltr.simulate(PLANT, N=50, seed=2**63, trajectories=False).var
    with pytest.raises(InvalidParameterError):
        lqgltr.monte_carlo(PLANT, seeds=[2**64], N=50)


def test_estimator_scalar_P0_constructor_builds_the_identity_factors():
    # the documented maximum order: the constructor no longer factorises a 3000 x 3000 P0
    e = lqgltr.Estimator(1000, 1000, 1000, method="rplr")
    assert e.theta.shape == (3000,)
    # a scaled prior is exactly the matrix prior v I, update for update
    rng = np.random.default_rng(0)
    a = lqgltr.Estimator(3, 2, 1, method="rpem", P0=7.0)
    b = lqgltr.Estimator(3, 2, 1, method="rpem", P0=7.0 * np.eye(6))
    np.testing.assert_array_equal(a.P, 7.0 * np.eye(6))
    for _ in range(200):
        y, u = rng.standard_normal(2)
        assert a.update(y, u) == b.update(y, u)
    np.testing.assert_array_equal(a.theta, b.theta)
    np.testing.assert_array_equal(a.P, b.P)


def test_estimator_update_overflow_is_dropped_and_counted():
    e = lqgltr.Estimator(2, 1)
    e.update(1.0, 1.0)
    th = e.theta
    assert np.isnan(e.update(1e155, 1e155))  # y² in the covariance update overflows
    assert e.n_overflowed == 1 and e.n_skipped == 1
    assert np.isnan(e.update(1e155, 1e155))  # a second one is dropped and counted too
    assert e.n_overflowed == 2 and e.n_skipped == 2
    np.testing.assert_array_equal(e.theta, th)  # unchanged
    assert np.isnan(e.update(np.nan, 0.0)) and e.n_skipped > e.n_overflowed  # non-finite: not an overflow


def test_estimate_1e155_times_y_raises_instead_of_returning_zeros():
    rng = np.random.default_rng(0)
    u = rng.standard_normal(300)
    y = np.zeros(300)
    for t in range(2, 300):
        y[t] = 1.5 * y[t - 1] - 0.7 * y[t - 2] + u[t - 1] + 0.01 * rng.standard_normal()
    with pytest.raises(NonFiniteError, match="overflow"):
        lqgltr.estimate(1e155 * y, u, 2, 1)
    # scaled data that fit are estimated (the model is invariant to scaling y and b)
    th = lqgltr.estimate(1e100 * y, u, 2, 1).theta[-1]
    np.testing.assert_allclose(th[:2], [-1.5, 0.7], atol=0.05)


def test_estimate_delta_Ts_1e300_is_refused_not_the_initial_estimate():
    y = np.random.default_rng(1).standard_normal(50)
    with pytest.raises(InvalidParameterError, match="delta form"):
        lqgltr.estimate(y, y, 2, 1, form="delta", Ts=1e300)
    with pytest.raises(InvalidParameterError, match="delta form"):
        lqgltr.Estimator(2, 1, form="delta", Ts=1e-200)


def test_ms_u_overflow_stops_the_run_as_diverged_with_finite_statistics():
    # probing input of size 1e200: u² would overflow the mean square of u
    with pytest.raises(DivergenceError) as exc:
        lqgltr.simulate(PLANT, N=50, excitation=1e200)
    r = exc.value.result
    assert exc.value.t == 1
    for v in (r.var, r.ms, r.ms_u):
        assert not np.isnan(v)


def test_divergence_error_result_before_the_window_has_no_nan():
    plant = lqgltr.ARMAX([-2.5, 1.0], [1.0], sigma2=0.1, Ts=0.5)  # unstable, estimate off
    with pytest.raises(DivergenceError) as exc:
        lqgltr.simulate(plant, N=2000, window=(1500, 2000), estimate=False, theta0=[0.0, 0.0, 0.0, 0.0],
                        warmup=0)
    r = exc.value.result
    assert exc.value.t < 1500
    assert r.var == np.inf  # the window was never reached: +inf as for diverged runs
    assert np.isfinite(r.ms) and np.isfinite(r.ms_u)


def test_armax_polynomials_huge_n_is_a_typed_error():
    with pytest.raises(InvalidParameterError, match="entries"):
        PLANT.polynomials(n=10**15)
    with pytest.raises(InvalidParameterError, match="entries"):
        PLANT.polynomials(n=10**12)


def test_armax_order_1e6_dense_operations_are_typed_errors():
    big = lqgltr.ARMAX(np.r_[np.zeros(10**6 - 1), 0.5], [1.0], [1.0], Ts=0.5)
    for call in (big.poles, big.innovation_form):
        with pytest.raises(InvalidParameterError, match="GiB"):
            call()
    assert big.transfer_function()[0].size == 10**6 + 1  # linear-size results still work


def test_from_continuous_tiny_Ts_is_refused_not_a_zero_gain_model():
    with pytest.raises(InvalidParameterError, match="underflow"):
        lqgltr.ARMAX.from_continuous([1, 5], [1, 6, 11, 6], Ts=1e-300)
    m = lqgltr.ARMAX.from_continuous([1, 5], [1, 6, 11, 6], Ts=1e-3)
    assert np.any(m.b != 0)


@pytest.mark.parametrize("var, median, iqr", [
    ([1.0, np.inf, np.inf, 2.0], np.inf, np.inf),       # the two middle runs diverged
    ([np.inf, np.inf], np.inf, np.inf),
    ([1.0, 2.0, 3.0, np.inf], 2.5, np.inf),
    ([1.0, 2.0, 3.0, 4.0, 5.0], 3.0, 2.0),
])
def test_monte_carlo_var_median_and_iqr_never_nan(var, median, iqr):
    v = np.array(var)
    r = MonteCarloResult(seeds=np.arange(v.size), var=v, ms=v, ms_u=v, safeguards={}, diverged=np.isinf(v),
                         diverged_at=np.isinf(v).astype(np.int64), window=(1, 10), N=10)
    assert r.var_median == median and r.var_iqr == iqr
    assert r.ms_median == median
    finite = v[np.isfinite(v)]
    if finite.size == v.size:  # numpy's percentiles where they are defined
        q1, med, q3 = np.percentile(v, [25, 50, 75])
        assert (r.var_median, r.var_iqr) == (med, q3 - q1)


def test_every_error_here_is_an_lqgltr_error():
    # the typed errors above all derive from the package base class
    for cls in (InvalidParameterError, NonFiniteError, DivergenceError):
        assert issubclass(cls, LqgltrError)
