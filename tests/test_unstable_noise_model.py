"""An estimated noise polynomial ``Ĉ`` with zeros outside the unit circle (ARMAX,
RPLR): the filter of the innovation form (38)-(39) would have them as poles, so the
design takes the ARX filter (``C = 1``) instead (``unstable_noise_model``,
``docs/conventions.md`` "Safeguards")."""

import numpy as np
import pytest

import lqgltr
from lqgltr.estimation import estimator_shift_to_delta
from lqgltr.paper import paper_plant

TS = 0.5


@pytest.mark.parametrize("form", ["shift", "delta"])
def test_an_unstable_c_gives_the_arx_filter(form):
    # Ĉ(q) = q² - 3q + 2 (zeros 1 and 2) against Ĉ = q² (ARX), the same A and B
    a, b = [-1.2, 0.4], [1.0, 0.5]
    theta = {"unstable": a + b + [-3.0, 2.0], "arx": a + b + [0.0, 0.0], "stable": a + b + [-0.5, 0.06]}
    if form == "delta":
        # the estimator's own delta parametrisation (its C part is not the model's Cδ)
        for k, v in theta.items():
            theta[k] = list(np.concatenate(estimator_shift_to_delta(a, b, v[4:], Ts=TS)))
    y = np.random.default_rng(0).normal(size=50)

    def run(th):
        ctl = lqgltr.AdaptiveController(form=form, Ts=TS, order=2, nc=2, method="rplr", estimate=False,
                                        warmup=0, theta0=th)
        return np.array([ctl.step(v) for v in y]), ctl.safeguards

    u_bad, sg = run(theta["unstable"])
    assert sg["unstable_noise_model"] == len(y)
    u_arx, sg_arx = run(theta["arx"])
    assert sg_arx["unstable_noise_model"] == 0
    np.testing.assert_allclose(u_bad, u_arx, rtol=1e-12, atol=1e-12)
    assert np.all(np.isfinite(u_bad)) and np.max(np.abs(u_bad)) < 1e3
    # a stable Ĉ is the design's own filter: another input
    u_ok, sg_ok = run(theta["stable"])
    assert sg_ok["unstable_noise_model"] == 0 and not np.allclose(u_ok, u_arx)


@pytest.mark.parametrize("form", ["shift", "delta"])
def test_rplr_on_the_papers_plant_does_not_diverge(form):
    mc = lqgltr.monte_carlo(paper_plant(TS), seeds=range(100), N=300, form=form, order=2, nc=2, method="rplr")
    assert not mc.diverged.any()
    assert mc.safeguards["unstable_noise_model"] > 0
    assert np.median(mc.var) < 0.11  # the minimum-variance level is 0.1


@pytest.mark.parametrize("form", ["shift", "delta"])
def test_rpem_on_the_papers_plant_does_not_diverge(form):
    # RPEM keeps Ĉ stable itself (its projection). A loop made unstable by an early
    # estimate gives a Ĉ step outside the region at every sample; dropping the whole
    # step froze Â and B̂ there and the loop diverged (seed 55 in delta form, at t = 60).
    # Ĉ now keeps its value and Â, B̂ take the step.
    mc = lqgltr.monte_carlo(paper_plant(1.0), seeds=range(200), N=3000, form=form, order=2, nc=2, method="rpem")
    assert not mc.diverged.any(), np.flatnonzero(mc.diverged)
    assert np.max(mc.var) < 0.5 and np.median(mc.var) < 0.105  # the minimum-variance level is 0.1


def test_two_channels_test_det_c():
    # Ĉ(q) = I + C1 q⁻¹ with det zeros 1.5 and 0.2 against C1 = 0, the same A and B
    from lqgltr import _mimo_model

    A = np.array([[[-1.0, 0.1], [0.0, -0.8]], [[0.3, 0.0], [0.05, 0.2]]])
    B = np.array([np.eye(2), [[0.3, 0.1], [0.0, 0.2]]])
    y = 0.1 * np.random.default_rng(1).normal(size=(40, 2))

    def run(C1):
        theta = _mimo_model._join_theta(A, B, np.array([C1]))
        ctl = lqgltr.AdaptiveController(form="shift", Ts=TS, order=2, nc=1, method="rplr", estimate=False,
                                        warmup=0, theta0=theta, p=2)
        return np.array([ctl.step(v) for v in y]), ctl.safeguards

    u_bad, sg = run(np.diag([-1.5, -0.2]))
    assert sg["unstable_noise_model"] == len(y)
    u_arx, sg = run(np.zeros((2, 2)))
    assert sg["unstable_noise_model"] == 0
    np.testing.assert_allclose(u_bad, u_arx, rtol=1e-12, atol=1e-12)
    u_ok, sg = run(np.diag([-0.5, -0.2]))
    assert sg["unstable_noise_model"] == 0 and not np.allclose(u_ok, u_arx)
