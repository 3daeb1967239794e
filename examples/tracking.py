"""Set-point tracking with offset rejection on the paper's plant (``docs/tracking.md``).

The paper's plant (section 7) at Ts = 0.5 s, a 2nd-order ARX model estimated by RLS
with the offset term (``offset=True``), in each formulation. The set point steps
0 → 1 at t = 100 and 1 → -0.5 at t = 2000; an unmeasured load of 0.5 enters at the
plant input from t = 400. The same delta-model loop without the offset term is run for
contrast. Prints the mean tracking error (± its batch-means standard error) over the
last 1000 samples of each set-point level and writes ``tracking.png``.

Run:  python examples/tracking.py [--out DIR]
"""

import argparse
import os

import numpy as np

import lqgltr
from lqgltr.paper import paper_plant

TS = 0.5
N = 4000


def set_point(t):
    """r[t] for the 1-based sample t."""
    return 0.0 if t <= 100 else (1.0 if t <= 2000 else -0.5)


def load(t):
    """The load disturbance at the plant input."""
    return 0.5 if t > 400 else 0.0


def mean_and_se(err, batches=10):
    """Mean and batch-means standard error of a stretch of the tracking error."""
    m = err[: err.size // batches * batches].reshape(batches, -1).mean(axis=1)
    return float(err.mean()), float(m.std(ddof=1) / np.sqrt(batches))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--out", default=".", help="where to write tracking.png")
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args(argv)

    plant = paper_plant(TS)
    t = np.arange(1, N + 1)
    r = np.array([set_point(k) for k in t])
    runs = {}
    for label, form, offset in (("shift", "shift", True), ("delta", "delta", True),
                                ("continuous", "continuous", True), ("delta, no offset term", "delta", False)):
        runs[label] = lqgltr.simulate(plant, form=form, N=N, seed=args.seed, r=set_point, load=load, offset=offset)
    errors = {}
    for label, res in runs.items():
        errors[label] = []
        for lo, hi in ((1001, 2000), (3001, 4000)):
            m, se = mean_and_se(res.y[lo - 1:hi] - r[lo - 1:hi])
            errors[label].append((m, se))
        text = ", ".join(f"r = {r[lo - 1]:+.1f}: {m:+.4f} ± {se:.4f}"
                         for (lo, _), (m, se) in zip(((1001, 2000), (3001, 4000)), errors[label]))
        print(f"{label:22s} mean error over the last 1000 samples of each set point: {text}")

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax1, ax2, ax3) = plt.subplots(3, 1, sharex=True, figsize=(9, 8))
    time = t * TS
    sm = lambda v: np.convolve(v, np.ones(50) / 50, mode="same")  # noqa: E731 (50-sample moving average)
    ax1.plot(time, runs["delta"].y, color="0.75", lw=0.5, label="y (delta, offset term)")
    for label, c in (("shift", "C0"), ("delta", "C1"), ("continuous", "C2"), ("delta, no offset term", "C3")):
        ax1.plot(time, sm(runs[label].y), color=c, lw=1.2, label=f"y, 50-sample mean: {label}")
    ax1.step(time, r, where="post", color="k", lw=1.0, label="set point r")
    ax1.set_ylabel("output")
    ax1.set_ylim(-2.5, 2.0)
    ax1.legend(fontsize=7, ncol=2, loc="lower left")
    ax1.set_title("Paper's plant, Ts = 0.5 s: set-point steps and a load step of 0.5 at t = 400", fontsize=10)
    ax2.plot(time, sm(runs["delta"].u), color="C1", lw=1.0, label="u, 50-sample mean (delta, offset term)")
    ax2.plot(time, sm(runs["delta, no offset term"].u), color="C3", lw=1.0, label="u, 50-sample mean (no offset term)")
    ax2.axhline(0, color="0.6", lw=0.5)
    ax2.set_ylabel("control")
    ax2.legend(fontsize=7)
    d = runs["delta"].theta[:, -1] * TS**2  # the offset in shift units, d = Ts² d_δ
    ax3.plot(time, d, color="C1", label="estimated offset d̂ (delta model, shift units)")
    B1 = np.sum(plant.b)
    ax3.axhline(0.5 * B1, color="k", ls="--", lw=0.8, label=f"B(1) · load = {0.5 * B1:.3f}")
    ax3.set_ylabel("offset")
    ax3.set_xlabel("time t·Ts [s]")
    ax3.legend(fontsize=7)
    for ax in (ax1, ax2, ax3):
        ax.grid(alpha=0.3)
    fig.tight_layout()
    path = os.path.join(args.out, "tracking.png")
    fig.savefig(path, dpi=100)
    plt.close(fig)
    print("wrote", path)
    return runs, errors


if __name__ == "__main__":
    main()
