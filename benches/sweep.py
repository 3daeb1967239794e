"""A study of >= 10^4 runs: lqgltr.sweep locally against a Dask LocalCluster of two
workers, and the per-chunk overhead of both.

    python benches/sweep.py [--seeds 1000] [--N 3000] [--repeat 2] [--skip-dask]

The study is the paper's plant (section 7) over Ts x rho x form: 2 x 2 x 3 = 12 points x
``--seeds`` seeds of ``--N`` samples (default 12 000 runs of 3000 samples). Timed, one
run each:

1. bare: one ``lqgltr.monte_carlo`` call per grid point (all cores), the loop a user
   would write by hand; and the same with one thread (the work a 1-thread Dask task does);
2. local sweep, default chunks, in memory and with ``out=`` (Parquet parts);
3. LocalCluster(n_workers=2, threads_per_worker=1, processes=True), default chunks, ``out=``;
4. per-chunk overhead: a study whose runs cost nothing (N = 1) cut into one-run chunks,
   locally (without and with ``out=``) and on the cluster: wall time per chunk.

Each time is the best of ``--repeat`` calls. It checks that every sweep gives the same
table, bit for bit.
"""

from __future__ import annotations

import argparse
import os
import shutil
import tempfile
import time

import pandas as pd

import lqgltr
from lqgltr import _study_plan
from lqgltr.paper import paper_plant

GRID = {"Ts": [0.5, 0.2], "rho": [1e-3, 1e-2], "form": ["shift", "delta", "continuous"]}


REPEAT = 2


def timed(f, repeat=None):
    """(result, best wall time of ``repeat`` calls): the machine is shared and noisy."""
    best = float("inf")
    for _ in range(repeat or REPEAT):
        t0 = time.perf_counter()
        r = f()
        best = min(best, time.perf_counter() - t0)
    return r, best


def bare(seeds, N, threads):
    out = []
    for Ts in GRID["Ts"]:
        plant = paper_plant(Ts)
        for rho in GRID["rho"]:
            for form in GRID["form"]:
                out.append(lqgltr.monte_carlo(plant, seeds=seeds, N=N, form=form, rho=rho, threads=threads).var)
    return out


def overhead_study(n):
    return dict(plant=paper_plant(0.5), grid={"form": ["shift"]}, seeds=range(n), N=1, window=(1, 1), chunk=1,
                progress=False)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=1000)
    ap.add_argument("--N", type=int, default=3000)
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--skip-dask", action="store_true")
    args = ap.parse_args()
    global REPEAT
    REPEAT = args.repeat
    seeds = range(args.seeds)
    kw = dict(N=args.N)
    n_runs = 12 * args.seeds
    tmp = tempfile.mkdtemp(prefix="lqgltr-bench-")
    print(f"study: 12 points x {args.seeds} seeds = {n_runs} runs of {args.N} samples; "
          f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    lqgltr.sweep(paper_plant, GRID, range(4), progress=False, N=50)  # imports, warm caches

    _, t_bare = timed(lambda: bare(seeds, args.N, None))
    _, t_bare1 = timed(lambda: bare(seeds, args.N, 1))
    print(f"bare monte_carlo loop: {t_bare:.2f} s (all cores), {t_bare1:.2f} s (1 thread)")

    study = _study_plan._Study(paper_plant, GRID, seeds, kw, None)
    study.plan(1)
    n_local = len(study.chunks(None))
    ref, t_local = timed(lambda: lqgltr.sweep(paper_plant, GRID, seeds, progress=False, **kw))
    out = lambda name: os.path.join(tempfile.mkdtemp(dir=tmp), name)  # noqa: E731 - a fresh directory each call
    df, t_local_out = timed(lambda: lqgltr.sweep(paper_plant, GRID, seeds, out=out("local"), progress=False, **kw))
    pd.testing.assert_frame_equal(df, ref, check_exact=True)
    print(f"local sweep: {n_local} chunks (target {study.chunk_seconds:g} s of one core each); "
          f"{t_local:.2f} s in memory, {t_local_out:.2f} s with out= "
          f"(x{t_local / t_bare:.3f} / x{t_local_out / t_bare:.3f} the bare loop); "
          f"{n_runs / t_local_out:.0f} runs/s")

    m = 2000
    _, t_o = timed(lambda: lqgltr.sweep(**overhead_study(m)))
    _, t_oo = timed(lambda: lqgltr.sweep(**overhead_study(m), out=out("ovh")))
    p05 = paper_plant(0.5)
    _, t_mc = timed(lambda: [lqgltr.monte_carlo(p05, seeds=[s], N=1, window=(1, 1), form="shift")
                             for s in range(m)])
    print(f"per-chunk cost, local: {t_o / m * 1e3:.2f} ms ({t_mc / m * 1e3:.2f} ms of it the monte_carlo call), "
          f"{t_oo / m * 1e3:.2f} ms with out=")

    if not args.skip_dask:
        from distributed import Client, LocalCluster

        (cluster, client), t_start = timed(lambda: (lambda c: (c, Client(c)))(
            LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                         dashboard_address=None)), repeat=1)
        try:
            s2 = _study_plan._Study(paper_plant, GRID, seeds, kw, None)
            s2.plan(2)
            n_dist = len(s2.chunks(1))
            # local and cluster alternately, best of each: the load of the machine drifts
            t_l, t_dist = float("inf"), float("inf")
            for _ in range(REPEAT):
                _, t = timed(lambda: lqgltr.sweep(paper_plant, GRID, seeds, out=out("l"), progress=False, **kw), 1)
                t_l = min(t_l, t)
                df, t = timed(lambda: lqgltr.sweep(paper_plant, GRID, seeds, client=client, out=out("dask"),
                                                   progress=False, **kw), 1)
                t_dist = min(t_dist, t)
                pd.testing.assert_frame_equal(df, ref, check_exact=True)
            print(f"LocalCluster (2 workers x 1 thread, started in {t_start:.1f} s): {n_dist} chunks "
                  f"(target {s2.chunk_seconds:g} s); {t_dist:.2f} s with out=, against {t_l:.2f} s for the local "
                  f"sweep in the same rounds (x{t_dist / t_l:.3f}); x{t_dist / (t_bare1 / 2):.3f} the 1-thread "
                  f"bare loop / 2; {n_runs / t_dist:.0f} runs/s")
            md = 500
            _, t_do = timed(lambda: lqgltr.sweep(**overhead_study(md), client=client, out=out("dovh")))
            print(f"per-chunk cost, LocalCluster: {t_do / md * 1e3:.2f} ms of wall time per chunk "
                  f"(two workers, with out=)")
            lo, do = n_local * t_oo / m, n_dist * t_do / md
            print(f"overhead of the default chunks (chunks x per-chunk cost, against the times of the same "
                  f"rounds): local {lo:.2f} s of {t_l:.2f} s ({100 * lo / t_l:.1f} %), cluster {do:.2f} s of "
                  f"{t_dist:.2f} s ({100 * do / t_dist:.1f} %)")
        finally:
            client.close()
            cluster.close()
    shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
