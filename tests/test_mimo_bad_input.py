"""Bad and unusual input for the multivariable loop (docs/mimo.md), in process.

Non-square plants, mismatched ``p``, singular ``B1`` throughout, NaN: a typed error of
:mod:`lqgltr.errors` or a counted safeguard with a finite result — never a panic
(``pyo3_runtime.PanicException`` is a ``BaseException`` and would escape
``pytest.raises``), never NaN returned silently.
"""

from __future__ import annotations

import functools

import numpy as np
import pytest

import lqgltr
from lqgltr import _mimo_model, mimo
from lqgltr import quadtank as qt
from lqgltr.errors import DivergenceError, InvalidParameterError, NonFiniteError, ShapeError

SH, NF, IP = ShapeError, NonFiniteError, InvalidParameterError
QT = qt.arx_plant("P-", Ts=5.0)
I2 = np.eye(2)
A2 = np.array([[[-0.5, 0.1], [0.0, -0.4]]])
B2 = np.array([[[1.0, 0.2], [0.1, 0.8]]])

CASES = [
    # non-square plants
    ("sim-ss-2x1", lambda: lqgltr.simulate(lqgltr.StateSpace(-I2, np.ones((2, 1)), I2), Ts=1.0, N=20), SH),
    ("sim-dss-1x2",
     lambda: lqgltr.simulate(lqgltr.DiscreteStateSpace(0.5 * I2, I2, np.ones((1, 2)), Ts=1.0), N=20), SH),
    ("mc-ss-2x1", lambda: lqgltr.monte_carlo(lqgltr.StateSpace(-I2, np.ones((2, 1)), I2), Ts=1.0, N=20, seeds=[0]), SH),
    ("armax-nonsquare", lambda: mimo.MimoARMAX(np.zeros((1, 2, 3)), np.zeros((1, 2, 3))), SH),
    ("from-ss-nonsquare",
     lambda: mimo.MimoARMAX.from_state_space(lqgltr.StateSpace(-I2, np.ones((2, 1)), I2), Ts=1.0), SH),
    # mismatched p
    ("armax-A-vs-B", lambda: mimo.MimoARMAX(np.zeros((1, 3, 3)), B2), SH),
    ("armax-C-vs-B", lambda: mimo.MimoARMAX(A2, B2, np.zeros((1, 3, 3))), SH),
    ("armax-sigma-shape", lambda: mimo.MimoARMAX(A2, B2, Sigma=np.eye(3)), SH),
    ("sim-theta0-shape", lambda: lqgltr.simulate(QT, N=20, theta0=np.zeros((8, 3))), SH),
    ("sim-theta0-1d", lambda: lqgltr.simulate(QT, N=20, theta0=np.zeros(16)), SH),
    ("sim-noise-p", lambda: lqgltr.simulate(QT, N=20, noise=np.zeros((20, 3))), SH),
    ("sim-noise-N", lambda: lqgltr.simulate(QT, N=20, noise=np.zeros((19, 2))), SH),
    ("sim-noise-1d", lambda: lqgltr.simulate(QT, N=20, noise=np.zeros(40)), SH),
    ("sim-sigma2-shape", lambda: lqgltr.simulate(QT, N=20, sigma2=np.eye(3)), SH),
    ("ctl-step-length", lambda: lqgltr.AdaptiveController("shift", 1.0, 2, p=2).step([1.0, 2.0, 3.0]), SH),
    ("ctl-step-scalar", lambda: lqgltr.AdaptiveController("shift", 1.0, 2, p=2).step(1.0), SH),
    ("ctl-theta0-shape", lambda: lqgltr.AdaptiveController("shift", 1.0, 2, p=2, theta0=np.zeros((4, 2))), SH),
    ("ctl-set-theta", lambda: lqgltr.AdaptiveController("shift", 1.0, 2, p=2).set_theta(np.zeros((8, 3))), SH),
    ("est-update-length", lambda: lqgltr.Estimator(1, 1, p=2).update([1.0], [0.0, 0.0]), SH),
    ("est-P0-shape", lambda: lqgltr.Estimator(1, 1, P0=np.eye(3), p=2), SH),
    ("est-theta0-shape", lambda: lqgltr.Estimator(1, 1, theta0=np.zeros((4, 1)), p=2), SH),
    ("est-run-shape", lambda: lqgltr.Estimator(1, 1, p=2).run(np.zeros((5, 2)), np.zeros((5, 3))), SH),
    # channels and options out of range
    ("ctl-p0", lambda: lqgltr.AdaptiveController("shift", 1.0, 2, p=0), IP),
    ("ctl-p-huge", lambda: lqgltr.AdaptiveController("shift", 1.0, 2, p=mimo.MAX_CHANNELS + 1), IP),
    ("ctl-p-float", lambda: lqgltr.AdaptiveController("shift", 1.0, 2, p=2.0), IP),
    ("est-p0", lambda: lqgltr.Estimator(1, 1, p=0), IP),
    ("sim-max-cond-small", lambda: lqgltr.simulate(QT, N=20, max_cond=0.5), IP),
    ("sim-max-cond-nan", lambda: lqgltr.simulate(QT, N=20, max_cond=float("nan")), NF),
    ("sim-hybrid", lambda: lqgltr.simulate(QT, N=20, form="continuous", continuous_impl="hybrid"), IP),
    ("sim-order-too-big", lambda: lqgltr.simulate(QT, N=20, order=40), IP),
    ("sim-window", lambda: lqgltr.simulate(QT, N=20, window=(5, 30)), IP),
    ("mc-bad-kw", lambda: lqgltr.monte_carlo(QT, N=20, seeds=[0], bogus=1), TypeError),
    ("mc-noise-kw", lambda: lqgltr.monte_carlo(QT, N=20, seeds=[0], noise=np.zeros((20, 2))), IP),
    ("mc-no-seeds", lambda: lqgltr.monte_carlo(QT, N=20, seeds=[]), IP),
    ("mc-threads0", lambda: lqgltr.monte_carlo(QT, N=20, seeds=[0], threads=0), IP),
    # models
    ("armax-nan", lambda: mimo.MimoARMAX(A2 * np.nan, B2), NF),
    ("armax-B-empty", lambda: mimo.MimoARMAX(A2, np.zeros((0, 2, 2))), SH),
    ("armax-sigma-indef", lambda: mimo.MimoARMAX(A2, B2, Sigma=np.diag([1.0, -1.0])), IP),
    ("armax-sigma-asym", lambda: mimo.MimoARMAX(A2, B2, Sigma=np.array([[1.0, 0.5], [0.0, 1.0]])), IP),
    ("armax-sigma-nan", lambda: mimo.MimoARMAX(A2, B2, Sigma=float("nan")), NF),
    ("armax-Ts-neg", lambda: mimo.MimoARMAX(A2, B2, Ts=-1.0), IP),
    ("armax-str", lambda: mimo.MimoARMAX("A", B2), IP),
    ("armax-poly-lead", lambda: mimo.MimoARMAX.from_polynomials(np.zeros((2, 2, 2)), np.zeros((2, 2, 2))), IP),
    ("armax-no-Ts", lambda: mimo.MimoARMAX(A2, B2).innovation_form(), IP),
    ("from-ss-D", lambda: mimo.MimoARMAX.from_state_space(lqgltr.StateSpace(-I2, I2, I2, I2), Ts=1.0), IP),
    ("from-ss-noTs", lambda: mimo.MimoARMAX.from_state_space(lqgltr.StateSpace(-I2, I2, I2)), IP),
    ("from-ss-structure", lambda: mimo.MimoARMAX.from_state_space(qt.linearized(), Ts=1.0, structure="x"), IP),
    ("from-ss-obs-impossible",
     lambda: mimo.MimoARMAX.from_state_space(lqgltr.StateSpace(-np.eye(3), np.ones((3, 2)), np.eye(2, 3)), Ts=1.0,
                                             structure="observability"), IP),
    ("from-ss-innov-noK", lambda: mimo.MimoARMAX.from_state_space(qt.linearized(), Ts=1.0, noise="innovation"), IP),
    ("map-Ts-none", lambda: mimo.mimo_shift_to_delta(A2, B2), IP),
    ("map-Ts-zero", lambda: mimo.mimo_shift_to_delta(A2, B2, None, 0.0), IP),
    ("map-inv-shape", lambda: mimo.mimo_delta_to_shift(A2, np.zeros((2, 2, 2)), None, 1.0), SH),
    ("recovery-form", lambda: mimo.recovery_of_model(QT, [0.1], form="z"), IP),
    ("recovery-model", lambda: mimo.recovery_of_model(lqgltr.ARMAX([0.5], [1.0], Ts=1.0), [0.1]), IP),
    ("quadtank-point", lambda: qt.arx_plant("P0"), IP),
    ("quadtank-Ts", lambda: qt.arx_plant("P-", Ts=0.0), IP),
]


@pytest.mark.parametrize("name, call, exc", CASES, ids=[c[0] for c in CASES])
def test_bad_input_raises_the_typed_error(name, call, exc):
    with pytest.raises(exc):
        call()


def _finite_or_diverged(call):
    try:
        r = call()
    except DivergenceError as e:  # a typed error with the partial run
        r = e.result
    assert np.all(np.isfinite(r.y)) and np.all(np.isfinite(r.u)) and np.all(np.isfinite(r.theta))
    return r


@pytest.mark.parametrize("form", ["shift", "delta", "continuous"])
def test_singular_b1_throughout_is_counted_never_nan(form):
    # the plant's B1 is rank one, the known model's too: every design is refused (small_hg)
    Bs = np.array([[[1.0, 1.0], [1.0, 1.0]], [[0.0, 0.0], [0.0, 0.0]]])
    plant = mimo.MimoARMAX(np.concatenate([A2, 0 * A2]), Bs, Sigma=0.01, Ts=1.0)
    theta0 = _mimo_model._join_theta(np.concatenate([A2, 0 * A2]), Bs, np.zeros((0, 2, 2)))
    if form != "shift":
        al, be, _ = mimo.mimo_shift_to_delta(np.concatenate([A2, 0 * A2]), Bs, None, 1.0)
        theta0 = _mimo_model._join_theta(al, be, np.zeros((0, 2, 2)))
    r = lqgltr.simulate(plant, form=form, N=100, estimate=False, theta0=theta0)
    assert r.safeguards["small_hg"] == 100
    assert np.all(r.u[10:] == 0.0) and np.all(np.isfinite(r.y))
    # adaptive: B̂1 is estimated from data of a rank-one input path — finite or a typed error
    _finite_or_diverged(lambda: lqgltr.simulate(plant, form=form, N=400, seed=1))
    # B = 0 entirely
    z = mimo.MimoARMAX(A2, np.zeros((1, 2, 2)), Sigma=0.01, Ts=1.0)
    r = _finite_or_diverged(lambda: lqgltr.simulate(z, form=form, N=300, order=1, seed=2))
    assert r.safeguards["small_hg"] > 0


def test_nonfinite_measurements_and_estimates_are_counted():
    ctl = lqgltr.AdaptiveController("delta", 5.0, 2, p=2)
    for t in range(60):
        y = [np.nan, 0.1] if t == 30 else [0.1 * np.sin(t), 0.05 * np.cos(t)]
        u = ctl.step(y)
        assert np.all(np.isfinite(u))
    ctl._inject_theta(np.full((8, 2), np.nan))
    assert np.all(np.isfinite(ctl.step([0.1, 0.1])))
    assert ctl.safeguards["nonfinite_estimate"] == 1
    est = lqgltr.Estimator(2, 2, p=2)
    e = est.update([np.inf, 0.0], [0.0, 0.0])
    assert np.all(np.isnan(e)) and est.n_skipped == 1 and np.all(np.isfinite(est.theta))


def test_wild_plants_give_finite_results_or_a_typed_error():
    rng = np.random.default_rng(0)
    for k in range(6):
        A = rng.standard_normal((2, 2, 2)) * 0.8
        B = rng.standard_normal((2, 2, 2)) * 10 ** rng.uniform(-3, 1)
        plant = mimo.MimoARMAX(A, B, Sigma=0.1, Ts=0.5)
        for form in ("shift", "delta"):
            _finite_or_diverged(functools.partial(lqgltr.simulate, plant, form=form, N=300, seed=k, u_max=1e6))


def test_monte_carlo_seeds_at_and_above_2_63_are_kept_exactly():
    # the core's seeds are u64: 2**63 and 2**64 - 1 are valid, and come back as uint64
    r = lqgltr.monte_carlo(QT, seeds=[2**63, 2**64 - 1, 3], N=40)
    assert r.seeds.dtype == np.uint64 and int(r.seeds[0]) == 2**63 and int(r.seeds[1]) == 2**64 - 1
    one = lqgltr.simulate(QT, N=40, seed=2**63, trajectories=False)
    np.testing.assert_array_equal(r.var[0], one.var)
    assert lqgltr.monte_carlo(QT, seeds=[1, 2], N=40).seeds.dtype == np.int64


@pytest.mark.parametrize("signal", ["r", "load"])
def test_the_dispatching_functions_pass_set_point_and_load_to_the_multivariable_loop(signal):
    a = lqgltr.simulate(QT, N=40, seed=2, **{signal: 0.5})
    b = lqgltr.simulate(QT, N=40, seed=2, **{signal: [0.5, 0.5]})
    assert a.y.tobytes() == b.y.tobytes() and a.u.tobytes() == b.u.tobytes()
    assert not np.array_equal(a.u, lqgltr.simulate(QT, N=40, seed=2).u)
    m = lqgltr.monte_carlo(QT, seeds=[2], N=40, **{signal: lambda t: 0.5})
    assert m.var[0].tobytes() == a.var.tobytes()
    with pytest.raises(lqgltr.ShapeError):
        lqgltr.simulate(QT, N=10, **{signal: [0.5, 0.5, 0.5]})
    assert lqgltr.AdaptiveController("shift", 5.0, 2, p=2, offset=True).tracking


def test_divergence_before_the_window_leaves_no_nan_in_the_result():
    # a plant that blows up within a few samples: the window (N//3 + 1 …) is never reached
    plant = mimo.MimoARMAX(np.array([[[-1e60, 0.0], [0.0, -1e60]]]), np.array([[[1.0, 0.0], [0.0, 1.0]]]),
                           Sigma=0.01, Ts=1.0)
    with pytest.raises(DivergenceError) as info:
        lqgltr.simulate(plant, N=40, seed=1)
    r = info.value.result
    for v in (r.var, r.ms, r.ms_u):
        v = np.asarray(v)
        assert v.shape == (2,) and not np.isnan(v).any()
    assert np.all(np.isinf(r.var))  # no sample of the window came


# --------------------------------------------------------------------------------------
# checked before work: sizes, degenerate points, scales that leave float64
# --------------------------------------------------------------------------------------


def test_scalar_prior_builds_its_factors_directly_and_equals_the_matrix_prior():
    # P0 = v I is never formed as a d x d matrix: d = 3200 is immediate
    est = lqgltr.Estimator(800, 800, p=2)
    assert est.theta.shape == (3200, 2)
    rng = np.random.default_rng(4)
    a = lqgltr.Estimator(2, 2, nc=1, method="rplr", P0=50.0, p=2)
    b = lqgltr.Estimator(2, 2, nc=1, method="rplr", P0=50.0 * np.eye(10), p=2)
    for _ in range(120):
        y, u = rng.standard_normal(2), rng.standard_normal(2)
        a.update(y, u)
        b.update(y, u)
    assert np.array_equal(a.theta, b.theta) and np.array_equal(a.P, b.P)


@pytest.mark.parametrize("p, na, nb", [(16, 1000, 1000), (12, 1000, 1000)])
def test_a_covariance_beyond_one_gib_is_refused_before_it_is_allocated(p, na, nb):
    with pytest.raises(InvalidParameterError, match="GiB"):
        lqgltr.Estimator(na, nb, p=p)


def test_evalfr_at_zero_is_an_ordinary_point_and_bad_points_are_typed():
    plant = qt.arx_plant("P-", Ts=5.0, sigma2=0.01)
    ss = plant.innovation_form()  # H (zI - F)^-1 G, an independent evaluation
    z = np.array([0.0, 0.3 + 0.4j, -0.9])
    ref = np.array([ss.H @ np.linalg.solve(zk * np.eye(ss.F.shape[0]) - ss.F, ss.G) for zk in z])
    got = plant.evalfr(z)
    assert np.all(np.isfinite(got))
    np.testing.assert_allclose(got, ref, rtol=1e-10, atol=1e-12)
    with pytest.raises(InvalidParameterError):
        plant.evalfr("z")
    with pytest.raises(NonFiniteError):
        plant.evalfr(np.nan)
    with pytest.raises(InvalidParameterError, match="GiB"):
        plant.polynomials(n=10**9)


def test_a_pole_as_evaluation_point_is_a_typed_error():
    m = mimo.MimoARMAX(np.array([[[-0.5, 0.0], [0.0, -0.2]]]), np.array([[[1.0, 0.0], [0.0, 1.0]]]), Ts=1.0)
    with pytest.raises(lqgltr.SingularMatrixError, match="pole"):
        m.evalfr(0.5)


@pytest.mark.parametrize("Ts", [1e-300, 1e-160])
def test_delta_maps_that_leave_float64_raise_like_the_single_channel_map(Ts):
    A = np.array([[[-1.2, 0.1], [0.0, -1.1]], [[0.35, 0.0], [0.0, 0.3]]])
    B = np.array([[[0.3, 0.0], [0.1, 0.2]]])
    with pytest.raises(NonFiniteError):
        lqgltr.shift_to_delta([-1.2, 0.35], [0.3], Ts=Ts)
    with pytest.raises(NonFiniteError):
        mimo.mimo_shift_to_delta(A, B, None, Ts)
    with pytest.raises(NonFiniteError):
        mimo.mimo_delta_to_shift(A, np.concatenate([B, B]), None, Ts)
