"""A plant that changes: the paper's plant switching to one of four times its gain, and a
drifting plant, run by the adaptive loop with and without forgetting (``docs/time_varying.md``).

The paper's plant (section 7, eq. (41)) at Ts = 0.5 s until t = 3000; from then on the ZOH
of 4 (s + 2) / ((s + 1.5)(s² + 2 s + 2)) — another zero, complex poles and four times the
gain. The delta-model loop (cheap control, 2nd-order ARX model, RLS) runs with the
forgetting factors λ = 1, 0.995 and 0.99 over 16 seeds. Prints the median output variance
before the switch, in the 500 samples after it and once the loop has settled, against the
minimum variance σe² = 0.1, and the same for the paper's plant drifting as a random walk
(σ_d = 1e-3 per sample, kept stable and minimum phase). Writes ``time_varying.png``: the
output variance over 100-sample windows (median and quartiles over the seeds) and the
estimate of b1 — the HG the cheap-control gain (12) divides by — against the true b1.

Run:  python examples/time_varying.py [--out DIR] [--seeds 16]
"""

import argparse
import os

import numpy as np

import lqgltr
from lqgltr.paper import paper_plant

TS = 0.5
N = 6000
SWITCH = 3000
LAMBDAS = (1.0, 0.995, 0.99)
MV = 0.1  # σe²: the minimum variance of a minimum-phase ARX plant with one sample of delay


def second_plant():
    """The plant after the switch: another zero, complex poles, four times the gain."""
    return lqgltr.ARMAX.from_continuous([4, 8], np.polymul([1, 1.5], [1, 2.0, 2.0]), Ts=TS, sigma2=MV)


def windowed_variance(y, width=100):
    """The variance of ``y`` over consecutive windows of ``width`` samples, per run."""
    k = y.shape[-1] // width
    return y[..., : k * width].reshape(*y.shape[:-1], k, width).var(axis=-1)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--out", default=".", help="where to write time_varying.png")
    ap.add_argument("--seeds", type=int, default=16)
    args = ap.parse_args(argv)
    seeds = range(args.seeds)

    switched = lqgltr.PlantSchedule([(0, paper_plant(TS)), (SWITCH, second_plant())])
    drifting = lqgltr.PlantSchedule(paper_plant(TS), drift=1e-3, drift_seed=1, keep_minimum_phase=True)
    table = {}
    for name, plant in (("switch", switched), ("drift", drifting)):
        for lam in LAMBDAS:
            table[name, lam] = [
                float(np.median(lqgltr.monte_carlo(plant, seeds=seeds, N=N, window=w, form="delta",
                                                   forgetting=lam).var))
                for w in ((2001, SWITCH), (SWITCH + 1, SWITCH + 500), (4001, N))
            ]
    print(f"median output variance over {args.seeds} seeds (minimum variance {MV}):")
    print(f"{'plant':8s} {'λ':>6s} {'before t=3000':>14s} {'t=3001…3500':>13s} {'t=4001…6000':>13s}")
    for (name, lam), v in table.items():
        print(f"{name:8s} {lam:6.3f} {v[0]:14.4f} {v[1]:13.4g} {v[2]:13.4f}")

    runs = {lam: [lqgltr.simulate(switched, form="delta", N=N, seed=s, forgetting=lam) for s in seeds]
            for lam in LAMBDAS}
    # θ̂ = (α1, α2, β1, β2); by (42) the shift model's b1 is Ts β1
    model_b1 = {lam: np.array([TS * r.theta[:, 2] for r in rs]) for lam, rs in runs.items()}
    true_b1 = switched.coefficients(np.arange(1, N + 1))[:, 3]  # columns a1 a2 a3 b1 b2 b3

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax1, ax2) = plt.subplots(2, 1, sharex=True, figsize=(9, 7))
    tw = (np.arange(N // 100) + 0.5) * 100 * TS
    for c, lam in zip(("C0", "C1", "C2"), LAMBDAS):
        v = windowed_variance(np.array([r.y for r in runs[lam]]))
        q1, med, q3 = np.percentile(v, [25, 50, 75], axis=0)
        ax1.fill_between(tw, q1, q3, color=c, alpha=0.2, lw=0)
        ax1.plot(tw, med, color=c, lw=1.2, label=f"λ = {lam}: median, quartiles over {args.seeds} seeds")
        ax2.plot(np.arange(1, N + 1) * TS, np.median(model_b1[lam], axis=0), color=c, lw=1.0,
                 label=f"λ = {lam}: median of the estimate")
    ax1.axhline(MV, color="k", lw=0.8, ls="--", label="minimum variance σe²")
    ax1.axvline(SWITCH * TS, color="0.5", lw=0.8)
    ax1.set_yscale("log")
    ax1.set_ylabel("variance of y, 100-sample windows")
    ax1.legend(fontsize=7)
    ax1.set_title("Delta-model cheap control; the plant switches at t = 3000 to four times its gain", fontsize=10)
    ax2.plot(np.arange(1, N + 1) * TS, true_b1, color="k", lw=1.2, label="true b1")
    ax2.set_ylabel("b1 (HG of the gain (12))")
    ax2.set_xlabel("time [s]")
    ax2.legend(fontsize=7)
    fig.tight_layout()
    path = os.path.join(args.out, "time_varying.png")
    fig.savefig(path, dpi=100)
    plt.close(fig)
    print(f"wrote {path}")
    return table, runs


if __name__ == "__main__":
    main()
