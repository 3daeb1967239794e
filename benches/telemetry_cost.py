"""What the telemetry of the adaptive loop costs (BENCHMARKS.md, "Telemetry and events").

One run, side by side on the paper's plant (41), delta form, cheap control: the core's
per-sample time with telemetry off, every 100 samples and every sample (the frozen loop,
the eigenvalues of P); and the time per row of ``result.telemetry`` (two margin
computations and the recovery error, in Python); ``lqgltr.disk_margin`` against
``lqgltr.loop_margins`` on the same frozen loops; and ``monte_carlo`` with and without
``telemetry=20`` (the per-seed disk-margin summary). Best of ``--repeat`` runs each.

Run:  python benches/telemetry_cost.py [--n 200000] [--repeat 5]
"""

import argparse
import time

import lqgltr
from lqgltr.paper import paper_plant


def best(f, repeat):
    out = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        f()
        out.append(time.perf_counter() - t0)
    return min(out)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--n", type=int, default=200_000)
    ap.add_argument("--repeat", type=int, default=5)
    a = ap.parse_args(argv)
    plant = paper_plant(0.5)

    def run(every):
        return lqgltr.simulate(plant, form="delta", N=a.n, seed=1, trajectories=False, telemetry=every)

    off = best(lambda: run(None), a.repeat)
    print(f"telemetry off          {off / a.n * 1e9:8.1f} ns per sample")
    for every in (100, 1):
        t = best(lambda: run(every), a.repeat)
        print(f"telemetry={every:<4}         {t / a.n * 1e9:8.1f} ns per sample  ({t / off:.2f}x off)")
    r = lqgltr.simulate(plant, form="delta", N=20_000, seed=1, trajectories=False, telemetry=100)
    t0 = time.perf_counter()
    rows = len(r.telemetry)
    per_row = (time.perf_counter() - t0) / rows
    print(f"result.telemetry        {per_row * 1e3:8.1f} ms per row ({rows} rows)")

    from lqgltr.telemetry import _loop_plant, frozen_systems

    raw = r._telemetry
    loops = [frozen_systems({m: raw[m][k] for m in ("F", "G", "A", "B", "C", "D", "Kp")}, 0.5)[1]
             for k in range(len(raw["t"])) if raw["has_design"][k]]
    true = _loop_plant(plant, 0.5, 0)
    full = best(lambda: [lqgltr.loop_margins(true, K) for K in loops], a.repeat) / len(loops)
    disk = best(lambda: [lqgltr.disk_margin(true, K) for K in loops], a.repeat) / len(loops)
    print(f"loop_margins            {full * 1e3:8.2f} ms per loop")
    print(f"disk_margin             {disk * 1e3:8.2f} ms per loop  ({disk / full:.2f}x loop_margins)")

    seeds, n_mc = 64, 2000

    def mc(every):
        return lqgltr.monte_carlo(plant, seeds=seeds, N=n_mc, form="delta", telemetry=every, progress=False)

    plain = best(lambda: mc(None), a.repeat)
    tele = best(lambda: mc(20), a.repeat)
    rows_mc = seeds * (n_mc // 20)
    print(f"monte_carlo {seeds} seeds x {n_mc}: off {plain:.3f} s, telemetry=20 {tele:.2f} s "
          f"({rows_mc} rows, {(tele - plain) / rows_mc * 1e3:.2f} ms per row)")


if __name__ == "__main__":
    main()
