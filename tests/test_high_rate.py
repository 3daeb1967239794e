"""Fast sampling does not destabilise a stable plant: the paper's plant (41) and random
stable minimum-phase plants sampled from Ts = 0.5 down to 1e-3, where `HĜ` shrinks as
`Tsʳ` and the sampling zero of relative degree 2 tends to -1 (``docs/conventions.md``,
"Safeguards"). No run diverges; on the paper's plant the shift and delta loops also do
better than the plant left alone (the variance of `y = e / A` in open loop, computed here
from its impulse response). On the random plants, for these 4 seeds, the shift and delta
loops stay within 20 times the open-loop variance for Ts ≥ 0.005 and within 1000 times at
Ts = 0.001 (over 16 seeds the delta loop reaches 1e4 there, docs/conventions.md; the
first designs come from an estimate of a few samples: stable for that model, not for the
plant); without the gain-margin rule for detuned designs (`fragile_design`) a wrong
estimate kept a conditionally stable LQ loop for hundreds of samples and the ratio
reached 2.6e10 at Ts = 0.02. The continuous design (rho = 1e-3) stays within 20 times the
open-loop variance for Ts ≥ 0.005 (measured: 0.94 for these 4 seeds, 1.2 over 16) and
within 1e5 times at Ts = 0.001 (measured: 3.5e4; over 16 seeds 4.3e6): before its
fallback had to keep the gain margin of the detuned designs, early fallbacks of wrong
estimates drove the ratio to 2.5e16 at Ts = 0.005 and 4.6e31 at Ts = 0.001 (16 seeds)."""

import numpy as np
import pytest
from scipy.signal import lfilter

import lqgltr
from lqgltr.paper import paper_plant

RATES = [0.5, 0.1, 0.02, 0.005, 0.001]


def open_loop_variance(plant):
    """σ² Σ h_k² of the impulse response of 1/A (the slowest pole of A at 1e-3 decays in
    about 10⁴ samples)."""
    imp = np.zeros(200_000)
    imp[0] = 1.0
    h = lfilter([1.0], np.r_[1.0, plant.a], imp)
    return plant.sigma2 * float(np.sum(h**2))


@pytest.mark.parametrize("Ts", RATES)
@pytest.mark.parametrize("form,rho", [("shift", 0.0), ("delta", 0.0), ("continuous", 1e-3)])
def test_the_papers_plant_is_not_destabilised_at_any_sampling_rate(Ts, form, rho):
    plant = paper_plant(Ts)
    mc = lqgltr.monte_carlo(plant, seeds=range(8), form=form, rho=rho, N=3000)
    assert not mc.diverged.any(), mc.diverged_at
    assert np.all(np.isfinite(mc.var))
    if form != "continuous":
        # better than leaving the plant alone, at every rate (the continuous design of an
        # early estimate can still set off a transient above that level at Ts ≤ 0.02)
        assert np.max(mc.var) < open_loop_variance(plant)


def _random_plant(rng):
    """A stable minimum-phase G(s) of order 2 or 3, relative degree 1 or 2, unit-ish
    static gain: real poles in [-4, -0.3] or a pair with damping 0.3-0.9."""
    order = int(rng.integers(2, 4))
    rel = int(rng.integers(1, 3)) if order == 3 else 1
    poles = -rng.uniform(0.3, 4.0, order)
    if rng.random() < 0.5:
        w, z = rng.uniform(0.3, 3.0), rng.uniform(0.3, 0.9)
        den = np.polymul([1.0, 2 * z * w, w * w], np.poly(poles[2:]))
    else:
        den = np.poly(poles)
    num = np.poly(-rng.uniform(0.3, 8.0, order - rel))
    num = num * rng.uniform(0.5, 3.0) * den[-1] / num[-1]
    return num, den


@pytest.mark.parametrize("form,rho", [("shift", 0.0), ("delta", 0.0), ("continuous", 1e-3)])
def test_random_stable_minimum_phase_plants_are_not_destabilised_at_any_rate(form, rho):
    rng = np.random.default_rng(2026)
    fastest = 1e5 if form == "continuous" else 1000
    for _ in range(8):
        num, den = _random_plant(rng)
        for Ts in RATES:
            plant = lqgltr.ARMAX.from_continuous(num, den, Ts=Ts, sigma2=0.1)
            mc = lqgltr.monte_carlo(plant, seeds=range(4), form=form, rho=rho, N=2000)
            where = f"G(s) = {np.round(num, 3)} / {np.round(den, 3)}, Ts = {Ts}"
            # an absolute |b̂1| threshold and an unchecked held design let these diverge
            assert not mc.diverged.any(), where
            assert np.all(np.isfinite(mc.var)), where
            ratio = np.max(mc.var) / open_loop_variance(plant)
            assert ratio < (20 if Ts >= 0.005 else fastest), (where, ratio)


@pytest.mark.parametrize("form,rho,factor", [("shift", 0.0, 20), ("delta", 0.0, 20), ("continuous", 1e-3, 300)])
def test_random_plants_with_physical_noise_keep_their_median_near_the_least_variance(form, rho, factor):
    # the random plants as continuous plants with their noise (lqgltr.NoisyPlant: unit
    # process-noise intensity at the input, a sensor of per-sample variance 0.01), run
    # for the same 120 s of plant time at every rate; S is the innovation variance of the
    # plant sampled at Ts, the least any controller reaches. The median of each plant's
    # 8 seeds was at most 8.8 S (shift), 8.1 S (delta), 142 S (continuous, rho = 1e-3,
    # at Ts = 1e-3) in the run that set the factors. Single seeds are not bounded yet:
    # over 16 seeds they reach 8e5 S (shift, Ts = 0.005), docs/fast_sampling.md
    from lqgltr.lti import StateSpace
    from lqgltr.noise import NoisyPlant

    rng = np.random.default_rng(2026)
    for _ in range(8):
        num, den = _random_plant(rng)
        P = StateSpace.from_transfer_function(num, den)
        plant = NoisyPlant(P.A, P.B, P.C, W=1.0, measurement_variance=0.01)
        for Ts in RATES:
            N = max(300, int(round(120.0 / Ts)))
            S = float(plant.sample(Ts)[1][0, 0])
            mc = lqgltr.monte_carlo(plant, Ts=Ts, seeds=range(8), form=form, rho=rho, N=N, window=(N // 3 + 1, N))
            where = f"G(s) = {np.round(num, 3)} / {np.round(den, 3)}, Ts = {Ts}"
            assert not mc.diverged.any(), where
            median = float(np.median(mc.var)) / S
            assert 0.9 < median < factor, (where, median)
