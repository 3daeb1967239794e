"""Python-level comparison, one run: the Rust adaptive loop (lqgltr.simulate) against
the equivalent plain NumPy/SciPy loop (tests/reference_loop.py, which the tests check
sample for sample against the engine), per sample, on the paper's plant at Ts = 0.5 with
a 2nd-order ARX model and RLS; plus AdaptiveController.step called from Python and
Monte Carlo on 1 and 2 threads.

    python benches/compare_loop.py            # prints a Markdown table
"""

from __future__ import annotations

import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "tests"))
import reference_loop as ref  # noqa: E402

import lqgltr  # noqa: E402
from lqgltr.paper import paper_plant  # noqa: E402


def best(f, repeat=3):
    ts = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        f()
        ts.append(time.perf_counter() - t0)
    return min(ts)


def main():
    plant = paper_plant(0.5)
    rows = []
    theta0 = {"shift": [-1.5, 0.5, 0.1, 0.05]}
    a0, b0 = [-1.5, 0.5], [0.1, 0.05]
    al, be, _ = lqgltr.shift_to_delta(a0, b0, (), 0.5)
    theta0["delta"] = theta0["continuous"] = list(np.r_[al, be])
    for form, n_ref in (("shift", 3000), ("delta", 3000), ("continuous", 300)):
        rho = 1e-3 if form == "continuous" else 0.0
        e = np.random.default_rng(0).normal(0, np.sqrt(0.1), n_ref)
        t_ref = best(lambda: ref.run(plant.a, plant.b, e, form, 0.5, theta0=theta0[form], rho=rho), repeat=1) / n_ref
        N = 2_000_000 if form != "continuous" else 200_000
        t_rs = best(lambda: lqgltr.simulate(plant, form=form, N=N, rho=rho, seed=1, trajectories=False,
                                            theta0=theta0[form], warmup=0)) / N
        rows.append((form, t_ref, t_rs))
    print("| form | NumPy/SciPy loop per sample | lqgltr.simulate per sample | speed-up |")
    print("|---|---|---|---|")
    for form, t_ref, t_rs in rows:
        print(f"| {form} | {t_ref * 1e6:.1f} µs | {t_rs * 1e9:.0f} ns | {t_ref / t_rs:.0f}× |")

    # AdaptiveController.step from Python
    ctl = lqgltr.AdaptiveController(form="shift", Ts=0.5, order=2)
    ys = np.random.default_rng(1).normal(0, 0.3, 200_000).tolist()

    def loop():
        step = ctl.step
        for y in ys:
            step(y)

    def empty():
        f = max
        for y in ys:
            f(y, 0.0)

    t_step = best(loop) / len(ys)
    t_empty = best(empty) / len(ys)
    print()
    print(f"AdaptiveController.step (shift, n = 2) from a Python loop: {t_step * 1e9:.0f} ns per call "
          f"(the same loop calling the builtin max(y, 0.0): {t_empty * 1e9:.0f} ns)")

    # Monte Carlo threads
    seeds = range(400)
    for form in ("delta", "continuous"):
        t1 = best(lambda: lqgltr.monte_carlo(plant, seeds=seeds, N=300, form=form, threads=1))
        t2 = best(lambda: lqgltr.monte_carlo(plant, seeds=seeds, N=300, form=form, threads=2))
        print(f"monte_carlo {form}, 400 seeds x 300 samples: 1 thread {t1 * 1e3:.0f} ms, "
              f"2 threads {t2 * 1e3:.0f} ms, speed-up {t1 / t2:.2f}×")


if __name__ == "__main__":
    main()
