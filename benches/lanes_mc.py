"""Monte Carlo throughput at the Python level, lane engine against the scalar engine in
one run: the paper's plant at Ts = 0.5, 2nd-order ARX model, RLS, cheap control,
3000-sample runs; M samples/s for threads 1 and 2 and lanes 1 (the scalar engine), 4
(AVX2) and 8 (AVX-512), each the best of `--repeat` calls, the configurations
interleaved in every round so that all see the same load. Also checks that every
engine returned the same arrays.

    python benches/lanes_mc.py [--seeds 400] [--repeat 3] [--forms shift,delta]
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

import lqgltr
from lqgltr import _core
from lqgltr.config import LoopConfig
from lqgltr.paper import paper_plant


def run(plant, form, seeds, threads, lanes, n, rho):
    os.environ["LQGLTR_LANES"] = str(lanes)
    t0 = time.perf_counter()
    r = lqgltr.monte_carlo(plant, seeds=seeds, N=n, form=form, threads=threads, rho=rho)
    return time.perf_counter() - t0, r


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=400)
    ap.add_argument("--N", type=int, default=3000)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--forms", default="shift,delta")
    ap.add_argument("--threads", default="1,2")
    ap.add_argument("--rho", type=float, default=0.0)
    a = ap.parse_args()
    plant = paper_plant(0.5)
    seeds = range(a.seeds)
    lanes_avail = [1] + [w for w in (4, 8) if w <= _core.lane_width(LoopConfig(form="shift", Ts=0.5))] \
        if "LQGLTR_LANES" not in os.environ else [1, 4, 8]
    os.environ.pop("LQGLTR_LANES", None)
    auto = _core.lane_width(LoopConfig(form="shift", Ts=0.5))
    lanes_avail = [1] + [w for w in (4, 8) if w <= auto]
    threads = [int(t) for t in a.threads.split(",")]
    combos = [(f, t, l) for f in a.forms.split(",") for t in threads for l in lanes_avail]
    best = {c: float("inf") for c in combos}
    ref = {}
    for _ in range(a.repeat):
        for c in combos:
            f, t, l = c
            dt, r = run(plant, f, seeds, t, l, a.N, a.rho)
            best[c] = min(best[c], dt)
            key = f
            if key not in ref:
                ref[key] = r
            else:
                q = ref[key]
                for name in ("var", "ms", "ms_u", "diverged_at"):
                    assert np.array_equal(getattr(q, name), getattr(r, name), equal_nan=True), (c, name)
                assert q.seed_safeguards.keys() == r.seed_safeguards.keys()
                for k in q.seed_safeguards:
                    assert np.array_equal(q.seed_safeguards[k], r.seed_safeguards[k]), (c, k)
    os.environ.pop("LQGLTR_LANES", None)
    total = a.seeds * a.N
    print(f"{a.seeds} seeds x {a.N} samples, rho = {a.rho}, best of {a.repeat}; "
          f"auto lanes on this CPU: {auto}; every engine returned the same arrays")
    print()
    print("| form | threads | lanes | time | M samples/s | vs scalar engine, same threads |")
    print("|---|---:|---:|---:|---:|---:|")
    for c in combos:
        f, t, l = c
        base = best[(f, t, 1)]
        print(f"| {f} | {t} | {l} | {best[c] * 1e3:.1f} ms | {total / best[c] / 1e6:.1f} | {base / best[c]:.2f}× |")


if __name__ == "__main__":
    main()
