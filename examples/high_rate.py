"""One physical plant at five sampling rates: the adaptive loop's variance and control
effort against the least achievable (the innovation variance S) and the open loop.

The paper's plant (s+5)/((s+1)(s+2)(s+3)) as an lqgltr.NoisyPlant: a unit-intensity
white disturbance at the input and a sensor of per-sample variance 0.01, the same
plant at every Ts (docs/noise.md). Each rate runs the same stretch of time.

Run:  python examples/high_rate.py [--out DIR] [--seeds 8] [--seconds 300] [--rates 0.5,0.1,0.02,0.005,0.001]
"""

import argparse
import os

import numpy as np

import lqgltr

PLANT_NUM = [1.0, 5.0]
PLANT_DEN = [1.0, 6.0, 11.0, 6.0]
W = 1.0                     # intensity of the input disturbance
SENSOR_VARIANCE = 0.01      # per sample, at every Ts
FORMS = ("shift", "delta")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--out", default=".", help="where to write high_rate.png")
    ap.add_argument("--seeds", type=int, default=8)
    ap.add_argument("--seconds", type=float, default=300.0, help="plant time per run")
    ap.add_argument("--rates", default="0.5,0.1,0.02,0.005,0.001", help="sampling periods, comma-separated")
    args = ap.parse_args(argv)
    rates = [float(v) for v in args.rates.split(",")]

    G = lqgltr.StateSpace.from_transfer_function(PLANT_NUM, PLANT_DEN)
    plant = lqgltr.NoisyPlant(G.A, G.B, G.C, W=W, measurement_variance=SENSOR_VARIANCE)
    open_loop = plant.output_variance(rates[0])[0, 0]  # the same at every Ts

    rows = []
    print("| Ts | N | S | form | median var | IQR | max | median ms_u | small_hg |")
    print("|---|---|---|---|---|---|---|---|---|")
    for Ts in rates:
        N = int(round(args.seconds / Ts))
        S = plant.sample(Ts)[1][0, 0]
        for form in FORMS:
            mc = lqgltr.monte_carlo(plant, seeds=range(args.seeds), Ts=Ts, form=form, N=N)
            q1, med, q3 = np.quantile(mc.var, [0.25, 0.5, 0.75])
            row = dict(Ts=Ts, N=N, S=S, form=form, median=med, q1=q1, q3=q3, max=float(np.max(mc.var)),
                       ms_u=float(np.median(mc.ms_u)), small_hg=mc.safeguards["small_hg"] / (args.seeds * N),
                       diverged=int(mc.diverged.sum()))
            rows.append(row)
            print(f"| {Ts:g} | {N} | {S:.4f} | {form} | {med:.4f} | {q1:.4f}-{q3:.4f} | {row['max']:.3g} | "
                  f"{row['ms_u']:.3g} | {row['small_hg']:.0%} |")
    print(f"open-loop variance of y: {open_loop:.4f} at every Ts")

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax, bx) = plt.subplots(1, 2, figsize=(10, 4), constrained_layout=True)
    ts = np.array(rates)
    ax.loglog(ts, [plant.sample(t)[1][0, 0] for t in rates], "k-", label="S, the least achievable")
    ax.axhline(open_loop, color="0.5", ls="--", label="open loop")
    for form, marker in zip(FORMS, "os"):
        r = [x for x in rows if x["form"] == form]
        med = np.array([x["median"] for x in r])
        err = np.array([[x["median"] - x["q1"] for x in r], [x["q3"] - x["median"] for x in r]])
        ax.errorbar(ts, med, yerr=err, marker=marker, capsize=3, label=f"{form}, median and IQR")
        bx.loglog(ts, [x["ms_u"] for x in r], marker=marker, label=form)
    ax.set_xlabel("Ts [s]")
    ax.set_ylabel("variance of y")
    ax.set_title(f"cheap control, {args.seeds} seeds, {args.seconds:g} s each")
    ax.legend(fontsize=8)
    bx.set_xlabel("Ts [s]")
    bx.set_ylabel("median mean square of u")
    bx.set_title("control effort (the cancelled sampling zero)")
    bx.legend(fontsize=8)
    os.makedirs(args.out, exist_ok=True)
    fig.savefig(os.path.join(args.out, "high_rate.png"), dpi=110)
    plt.close(fig)
    return rows


if __name__ == "__main__":
    main()
