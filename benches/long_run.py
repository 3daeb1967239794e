"""A 10⁸-sample shift-form run with streaming statistics: time and peak memory.

    python benches/long_run.py [N]
"""

import resource
import sys
import time

import lqgltr
from lqgltr.paper import paper_plant


def rss_mb():
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # Linux: kB


def main():
    N = int(float(sys.argv[1])) if len(sys.argv) > 1 else 10**8
    plant = paper_plant(0.5)
    lqgltr.simulate(plant, form="shift", N=1000, trajectories=False)  # warm up imports
    before = rss_mb()
    t0 = time.perf_counter()
    r = lqgltr.simulate(plant, form="shift", N=N, seed=0, trajectories=False, window=(N // 2, N))
    dt = time.perf_counter() - t0
    after = rss_mb()
    print(f"N = {N:.0e} shift-form samples in {dt:.1f} s ({dt / N * 1e9:.0f} ns/sample); "
          f"peak RSS {before:.0f} MB before, {after:.0f} MB after; var(y, second half) = {r.var:.5f}, "
          f"ms(y) = {r.ms:.5f}, safeguards {r.safeguards}")


if __name__ == "__main__":
    main()
