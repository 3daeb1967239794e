"""Poorly damped zeros near ``z = -1`` (``ringing_limit``, ``docs/noise.md``): cheap
control (12)/(24) cancels an estimated zero only inside the disc with diameter
``[-ringing_limit, 1]``; a stable zero beyond it takes the LQ design of ``nmp_rho``, as
an unstable one does, and is counted in ``ringing_zero``. Checked against NumPy's roots
and the NumPy reference loops sample for sample, for one channel and for 2 × 2."""

import numpy as np
import pytest
import reference_loop as ref
import reference_loop_mimo as refm

import lqgltr
from lqgltr import _mimo_model, mimo
from lqgltr.errors import InvalidParameterError, NonFiniteError

TS = 0.5


def _delta_theta(a, b, Ts):
    alpha, beta, _ = lqgltr.ARMAX(a, b, Ts=Ts).delta_parameters()
    return list(alpha) + list(beta)


def _classify(zeros_z, limit):
    """Where NumPy's roots (in z) are: 'unstable', 'ringing' or 'cancellable'."""
    if np.any(np.abs(zeros_z) >= 1):
        return "unstable"
    centre, radius = (1 - limit) / 2, (1 + limit) / 2
    return "cancellable" if np.all(np.abs(zeros_z - centre) < radius) else "ringing"


@pytest.mark.parametrize("form", ["shift", "delta"])
def test_the_first_design_classifies_the_zeros_as_numpy_roots_do(form):
    # a fixed estimate of order 3 with random zeros; one sample designs on it
    rng = np.random.default_rng(3)
    seen = set()
    for trial in range(150):
        zeros = rng.uniform(-1.3, 1.3, 2) if trial % 2 else rng.uniform(0.4, 1.2) * np.exp(
            1j * rng.uniform(0, np.pi) * np.array([1, -1]))
        b = np.real(np.poly(zeros)) * rng.uniform(0.2, 2.0)
        a = np.real(np.poly([0.5, -0.3, 0.2]))[1:]
        limit = rng.choice([0.5, 0.8, 0.95, 1.0])
        if np.any(np.abs(np.abs(zeros) - 1) < 1e-6):
            continue
        want = _classify(zeros, limit)
        theta = list(a) + list(b) if form == "shift" else _delta_theta(a, b, TS)
        ctl = lqgltr.AdaptiveController(form=form, Ts=TS, order=3, estimate=False, warmup=0,
                                        theta0=theta, ringing_limit=limit)
        ctl.step(0.1)
        sg = ctl.safeguards
        got = "unstable" if sg["unstable_zero"] else "ringing" if sg["ringing_zero"] else "cancellable"
        assert got == want, (trial, zeros, limit, sg)
        assert sg["unstable_zero"] + sg["ringing_zero"] <= 1
        seen.add(got)
    assert seen == {"unstable", "ringing", "cancellable"}


@pytest.mark.parametrize("form", ["shift", "delta"])
def test_a_ringing_zero_gets_the_lq_design_of_nmp_rho(form):
    # zero at -0.9: the same law as the LQ design of rho = nmp_rho, bit for bit
    a, b = [-1.5, 0.7], [1.0, 0.9]
    theta = a + b if form == "shift" else _delta_theta(a, b, TS)
    y = np.random.default_rng(1).normal(size=40)

    def inputs(**kw):
        ctl = lqgltr.AdaptiveController(form=form, Ts=TS, order=2, estimate=False, warmup=0,
                                        theta0=theta, **kw)
        return np.array([ctl.step(v) for v in y]), ctl.safeguards

    u_ringing, sg = inputs(ringing_limit=0.8, nmp_rho=1e-2)
    assert sg["ringing_zero"] == len(y) and sg["unstable_zero"] == 0
    u_lq, _ = inputs(rho=1e-2)
    assert u_ringing.tobytes() == u_lq.tobytes()
    # inside the disc of 0.95 the zero is cancelled: the cheap law, not the LQ one
    u_cheap, sg = inputs(ringing_limit=0.95)
    assert sg["ringing_zero"] == 0 and not np.allclose(u_cheap, u_lq)


@pytest.mark.parametrize("form", ["shift", "delta"])
@pytest.mark.parametrize("seed", [1, 2])
def test_engine_equals_numpy_loop_with_a_ringing_limit(form, seed):
    # the plant's zero at -0.85 is beyond ringing_limit = 0.7; estimates land on both sides
    plant = lqgltr.ARMAX([-1.2, 0.4], [1.0, 0.85], Ts=TS, sigma2=0.1)
    N = 300
    e = np.random.default_rng(seed).normal(0.0, np.sqrt(0.1), N)
    a0, b0 = [-1.0, 0.3], [0.8, 0.2]
    theta0 = a0 + b0 if form == "shift" else _delta_theta(a0, b0, TS)
    r = lqgltr.simulate(plant, form=form, N=N, noise=e, warmup=0, theta0=theta0, ringing_limit=0.7)
    y, u, th = ref.run(plant.a, plant.b, e, form, TS, theta0=theta0, ringing_limit=0.7)
    assert r.safeguards["ringing_zero"] > 0
    assert r.safeguards["ringing_zero"] + r.safeguards["unstable_zero"] < N  # some designs cancel
    scale = max(1.0, np.max(np.abs(u)))
    np.testing.assert_allclose(r.y, y, rtol=0, atol=1e-9 * scale)
    np.testing.assert_allclose(r.u, u, rtol=0, atol=1e-9 * scale)
    np.testing.assert_allclose(r.theta, th, rtol=0, atol=1e-9 * max(1.0, np.max(np.abs(th))))
    # the default cancels every stable zero: another loop
    r1 = lqgltr.simulate(plant, form=form, N=N, noise=e, warmup=0, theta0=theta0, ringing_limit=1.0)
    assert r1.safeguards["ringing_zero"] == 0 and not np.allclose(r1.u, r.u)


@pytest.mark.parametrize("form", ["shift", "delta"])
def test_two_channels_follow_the_same_rule(form):
    # det(B1 z + B2) with B1 = I, B2 = [[0.85, 0.1], [0, -0.3]]: zeros -0.85 and 0.3
    A = np.array([[[-1.0, 0.1], [0.0, -0.8]], [[0.3, 0.0], [0.05, 0.2]]])
    B = np.array([np.eye(2), [[0.85, 0.1], [0.0, -0.3]]])
    plant = mimo.MimoARMAX(A, B, Sigma=0.01, Ts=TS)
    N = 300
    e = 0.1 * np.random.default_rng(4).standard_normal((N, 2))
    A0, B0 = 0.9 * plant.A, 1.1 * plant.B
    if form != "shift":
        A0, B0, _ = mimo.mimo_shift_to_delta(A0, B0, None, TS)
    theta0 = _mimo_model._join_theta(A0, B0, np.zeros((0, 2, 2)))
    r = lqgltr.simulate(plant, form=form, N=N, noise=e, warmup=0, theta0=theta0, ringing_limit=0.7)
    y, u, th = refm.run(plant.A, plant.B, e, form, TS, theta0=theta0, ringing_limit=0.7)
    assert r.safeguards["ringing_zero"] > 0
    scale = max(1.0, np.max(np.abs(u)))
    np.testing.assert_allclose(r.y, y, rtol=0, atol=1e-8 * scale)
    np.testing.assert_allclose(r.u, u, rtol=0, atol=1e-8 * scale)


@pytest.mark.parametrize("bad, error", [(1.5, InvalidParameterError), (-0.1, InvalidParameterError),
                                        (float("nan"), NonFiniteError), (float("inf"), NonFiniteError)])
def test_a_ringing_limit_outside_0_1_is_refused(bad, error):
    with pytest.raises(error, match="ringing_limit"):
        lqgltr.LoopConfig(ringing_limit=bad)
    with pytest.raises(error, match="ringing_limit"):
        lqgltr.simulate(lqgltr.ARMAX([-0.5], [1.0], Ts=TS), N=10, ringing_limit=bad)


@pytest.mark.parametrize("form", ["shift", "delta"])
def test_keeping_the_sampling_zero_bounds_the_input_of_a_fast_sampled_plant(form):
    # the paper's plant (s+5)/((s+1)(s+2)(s+3)) at Ts = 0.1: its sampling zero (-0.966)
    # is cancelled with ringing_limit = 1 and u rings at the Nyquist frequency
    P = lqgltr.StateSpace.from_transfer_function([1, 5], [1, 6, 11, 6])
    plant = lqgltr.NoisyPlant(P.A, P.B, P.C, W=1.0, measurement_variance=0.01)
    Ts, N = 0.1, 6000
    zeros = plant.sample(Ts)[0].zeros()
    assert np.min(zeros.real) < -0.9 and np.all(np.abs(zeros) < 1)
    kept = lqgltr.monte_carlo(plant, seeds=range(8), Ts=Ts, form=form, N=N)
    cancelled = lqgltr.monte_carlo(plant, seeds=range(8), Ts=Ts, form=form, N=N, ringing_limit=1.0)
    assert kept.safeguards["ringing_zero"] > 0 and cancelled.safeguards["ringing_zero"] == 0
    assert np.median(cancelled.ms_u) > 50 * np.median(kept.ms_u)
    # the price in output variance is bounded: within 2.5 times the innovation variance
    S = plant.sample(Ts)[1][0, 0]
    assert np.median(kept.var) < 2.5 * S
