"""``estimate`` returns the estimate history and the model of the final estimate (an
``ARMAX`` in shift form, with the record's prediction-error variance), and still reads
as the history where an array is expected."""

from __future__ import annotations

import numpy as np
import pytest

import lqgltr
from lqgltr.estimation import estimator_delta_to_shift


def _arx_record(N=3000, seed=0, sd=0.1):
    rng = np.random.default_rng(seed)
    u = rng.standard_normal(N)
    y = np.zeros(N)
    for t in range(2, N):
        y[t] = 1.5 * y[t - 1] - 0.7 * y[t - 2] + u[t - 1] + 0.5 * u[t - 2] + sd * rng.standard_normal()
    return y, u


def _residual_mean_square(a, b, c, y, u):
    """C(q⁻¹) ε = A(q⁻¹) y − B(q⁻¹) u, sample by sample, zero before the record."""
    eps = np.zeros(len(y))
    for t in range(len(y)):
        v = y[t]
        v += sum(a[k] * y[t - 1 - k] for k in range(len(a)) if t - 1 - k >= 0)
        v -= sum(b[k] * u[t - 1 - k] for k in range(len(b)) if t - 1 - k >= 0)
        v -= sum(c[k] * eps[t - 1 - k] for k in range(len(c)) if t - 1 - k >= 0)
        eps[t] = v
    return float(np.mean(eps**2))


def test_the_result_holds_the_history_and_the_final_model():
    y, u = _arx_record()
    res = lqgltr.estimate(y, u, 2, 2, Ts=0.5)
    hist = lqgltr.Estimator(2, 2).run(y, u)
    assert isinstance(res, lqgltr.EstimationResult)
    assert res.theta.tobytes() == hist.tobytes()
    np.testing.assert_array_equal(res.theta_final, hist[-1])
    m = res.model
    assert isinstance(m, lqgltr.ARMAX) and m.Ts == 0.5 and (m.na, m.nb, m.nc) == (2, 2, 0)
    np.testing.assert_array_equal(np.r_[m.a, m.b], hist[-1])
    assert m.sigma2 == pytest.approx(_residual_mean_square(m.a, m.b, [], y, u), rel=1e-9)
    assert m.sigma2 == pytest.approx(0.01, rel=0.1)  # the noise of the record, sd 0.1


def test_a_delta_estimate_gives_its_shift_form_model():
    y, u = _arx_record(seed=4)
    res = lqgltr.estimate(y, u, 2, 2, form=lqgltr.TimeBase.delta(0.5))
    a, b, _ = estimator_delta_to_shift(res.theta_final[:2], res.theta_final[2:], Ts=0.5)
    assert res.form == "delta" and res.Ts == 0.5 and res.model.Ts == 0.5
    np.testing.assert_allclose(np.r_[res.model.a, res.model.b], np.r_[a, b], rtol=1e-12, atol=1e-14)
    shift = lqgltr.estimate(y, u, 2, 2)
    np.testing.assert_allclose(np.r_[res.model.a, res.model.b], shift.theta_final, atol=0.02)


def test_an_armax_estimate_filters_the_prediction_errors_by_its_c():
    rng = np.random.default_rng(2)
    N = 3000
    u, e = rng.standard_normal(N), 0.2 * rng.standard_normal(N)
    y = np.zeros(N)
    for t in range(1, N):
        y[t] = 0.8 * y[t - 1] + u[t - 1] + e[t] + 0.5 * e[t - 1]
    res = lqgltr.estimate(y, u, 1, 1, 1, method="rpem")
    m = res.model
    assert m.nc == 1 and m.c[0] == pytest.approx(0.5, abs=0.1)
    assert m.sigma2 == pytest.approx(_residual_mean_square(m.a, m.b, m.c, y, u), rel=1e-9)
    assert m.sigma2 == pytest.approx(0.04, rel=0.1)


def test_an_unstable_c_gives_the_equation_error_variance_and_says_so():
    rng = np.random.default_rng(5)
    y, u = rng.standard_normal(30), rng.standard_normal(30)
    # a prior so tight that the estimate stays at C(q⁻¹) = 1 - 1.5 q⁻¹ (zero at 1.5)
    with pytest.warns(RuntimeWarning, match="equation error"):
        res = lqgltr.estimate(y, u, 1, 1, 1, method="rplr", theta0=[0.0, 0.0, -1.5], P0=1e-20)
    m = res.model
    assert abs(m.c[0] + 1.5) < 1e-6
    assert m.sigma2 == pytest.approx(_residual_mean_square(m.a, m.b, [], y, u), rel=1e-9)


def test_the_result_reads_as_its_history():
    y, u = _arx_record(N=500)
    res = lqgltr.estimate(y, u, 2, 2)
    np.testing.assert_array_equal(res[-1], res.theta[-1])
    np.testing.assert_array_equal(res[:, 0], res.theta[:, 0])
    assert len(res) == 500 and res.shape == (500, 4)
    np.testing.assert_array_equal(np.asarray(res), res.theta)
    assert "500 samples" in repr(res) and "\n" not in repr(res)


def test_an_empty_record_gives_the_initial_model():
    res = lqgltr.estimate(np.zeros(0), np.zeros(0), 2, 1, theta0=[-0.5, 0.1, 2.0])
    assert res.theta.shape == (0, 3)
    np.testing.assert_array_equal(res.theta_final, [-0.5, 0.1, 2.0])
    np.testing.assert_array_equal(np.r_[res.model.a, res.model.b], [-0.5, 0.1, 2.0])
    assert res.model.sigma2 == 0.0
