"""How robust is the adaptive loop, sample by sample? The margins of the frozen loop over
time and the safeguard events, around a switch of the plant (``docs/robustness.md``).

The paper's plant (section 7, eq. (41)) at Ts = 0.5 s until t = 1500; from then on the
same poles with B changed (b1 doubled, b2 scaled by 1.2: a higher gain and another
zero). The delta-model loop (cheap control, 2nd-order ARX model, RLS,
λ = 0.99) records its frozen loop every 10 samples (``telemetry=10``) and reports bursts
and covariance wind-up (``alarms=True``). Prints the disk margin with the true plant and
with the estimated model (the LTR target's, since cheap control recovers the Kalman
filter loop of its own model) before the switch, just after it and at the end, and the
events after the warm-up; writes ``robustness.png`` (:func:`lqgltr.plots.plot_telemetry`).

Then the same loop on the paper's plant over ``--seeds`` seeds (``monte_carlo(...,
telemetry=20)``): each run's smallest disk margin after the warm-up and its share of
rows below α = 0.5, summarised, and their distribution over the seeds in
``robustness_seeds.png`` (:func:`lqgltr.plots.plot_disk_margins`).

Run:  python examples/robustness.py [--out DIR] [--seed 1] [--seeds 16]
"""

import argparse
import os

import numpy as np

import lqgltr
from lqgltr.paper import paper_plant

TS = 0.5
N = 3000
SWITCH = 1500


def switched_plant():
    """The paper's plant, then the same poles with B scaled by 2 and its zero moved."""
    a = paper_plant(TS)
    b = np.asarray(a.b) * np.array([2.0, 1.2, 1.0])
    return lqgltr.PlantSchedule([(0, a), (SWITCH, lqgltr.ARMAX(a.a, b, sigma2=a.sigma2, Ts=TS))])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default=".", help="directory of robustness.png")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--seeds", type=int, default=16, help="seeds of the Monte Carlo part")
    args = ap.parse_args(argv)
    r = lqgltr.simulate(switched_plant(), form="delta", N=N, seed=args.seed, forgetting=0.99,
                        telemetry=10, alarms=True, trajectories=False)
    tel = r.telemetry.set_index("t")

    def span(lo, hi):
        return tel.loc[lo:hi]

    rows = [("before the switch", span(500, SWITCH - 1)), ("100 samples after", span(SWITCH, SWITCH + 100)),
            ("the last 500", span(N - 500, N))]
    print(f"{'':<20} {'α true (median, min)':>22} {'α model (median)':>17} {'tr P (median)':>14}")
    for name, part in rows:
        print(f"{name:<20} {part['disk_margin'].median():>13.3f} {part['disk_margin'].min():>8.3f} "
              f"{part['model_disk_margin'].median():>17.3f} {part['trace_P'].median():>14.3g}")
    counts = r.event_counts
    late = counts[counts["after"] > 0]["after"]
    print("events after the warm-up:", ", ".join(f"{k} {v}" for k, v in late.items()) or "none")
    fig = lqgltr.plots.plot_telemetry(r, title="paper plant (41), delta form, B changes at t = 1500")
    path = os.path.join(args.out, "robustness.png")
    fig.savefig(path, dpi=110)
    print("wrote", path)

    mc = lqgltr.monte_carlo(paper_plant(TS), seeds=args.seeds, form="delta", N=600, forgetting=0.99,
                            telemetry=20, margin_threshold=0.5)
    lo = mc.min_disk_margin
    print(f"{args.seeds} seeds: min disk margin after the warm-up median {np.nanmedian(lo):.3f} "
          f"(quartiles {np.nanpercentile(lo, 25):.3f} … {np.nanpercentile(lo, 75):.3f}); "
          f"rows below α = 0.5: {100 * np.nanmean(mc.share_below_margin):.0f} % on average")
    ax = lqgltr.plots.plot_disk_margins(mc, title=f"paper plant (41), delta form, {args.seeds} seeds")
    path = os.path.join(args.out, "robustness_seeds.png")
    ax.figure.savefig(path, dpi=110, bbox_inches="tight")
    print("wrote", path)
    return rows, r, mc


if __name__ == "__main__":
    main()
