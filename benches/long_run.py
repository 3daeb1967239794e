"""Long runs with streaming statistics: time per sample and peak memory, at the paper's
rate and at a high rate.

    python benches/long_run.py [N]

Runs ``N`` samples (default 10⁸) of two loops, one after the other in one process:
the paper's ARX plant (41) at ``Ts = 0.5`` (shift form), and the same continuous plant
as a :class:`lqgltr.NoisyPlant` (unit-intensity input disturbance, sensor variance
0.01 per sample) at ``Ts = 1e-3`` (delta form). Both run with ``trajectories=False``,
so memory is bounded whatever ``N``; the peak RSS is printed before and after each.
"""

import resource
import sys
import time

import lqgltr
from lqgltr.paper import paper_plant


def rss_mb():
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # Linux: kB


def run(name, plant, N, **kw):
    lqgltr.simulate(plant, N=1000, trajectories=False, **kw)  # warm up imports
    before = rss_mb()
    t0 = time.perf_counter()
    r = lqgltr.simulate(plant, N=N, seed=0, trajectories=False, window=(N // 2, N), **kw)
    dt = time.perf_counter() - t0
    after = rss_mb()
    print(f"{name}: N = {N:.0e} samples in {dt:.1f} s ({dt / N * 1e9:.0f} ns/sample); "
          f"peak RSS {before:.0f} MB before, {after:.0f} MB after; var(y, second half) = {r.var:.5f}, "
          f"safeguards {dict((k, v) for k, v in r.safeguards.items() if v)}")


def main():
    N = int(float(sys.argv[1])) if len(sys.argv) > 1 else 10**8
    run("paper ARX, Ts = 0.5, shift", paper_plant(0.5), N, form="shift")
    G = lqgltr.StateSpace.from_transfer_function([1, 5], [1, 6, 11, 6])
    noisy = lqgltr.NoisyPlant(G.A, G.B, G.C, W=1.0, measurement_variance=0.01)
    run("NoisyPlant, Ts = 1e-3, delta", noisy, N, form="delta", Ts=1e-3)


if __name__ == "__main__":
    main()
