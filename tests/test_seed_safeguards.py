"""monte_carlo reports the safeguard counts of every seed, not only their sum."""

import numpy as np

import lqgltr
from lqgltr.paper import paper_plant


def test_seed_safeguards_sum_to_the_totals_and_follow_the_seeds():
    plant = paper_plant(0.5)
    mc = lqgltr.monte_carlo(plant, seeds=range(40), form="shift", N=300)
    assert set(mc.seed_safeguards) == set(mc.safeguards)
    for name, per_seed in mc.seed_safeguards.items():
        assert per_seed.shape == (40,) and per_seed.dtype == np.uint64
        assert int(per_seed.sum()) == mc.safeguards[name]
    # per seed, as simulate counts them, in the order of the seeds
    for i in (0, 17, 39):
        r = lqgltr.simulate(plant, form="shift", N=300, seed=i, trajectories=False)
        assert {k: int(v[i]) for k, v in mc.seed_safeguards.items()} == r.safeguards
    sub = lqgltr.monte_carlo(plant, seeds=[17, 0], form="shift", N=300)
    for name, per_seed in sub.seed_safeguards.items():
        np.testing.assert_array_equal(per_seed, mc.seed_safeguards[name][[17, 0]])
