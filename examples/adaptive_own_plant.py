"""Adaptive LQG/LTR on a plant of your own, given as a continuous transfer function.

Copy this file and change PLANT_NUM / PLANT_DEN / TS. Run:  python examples/adaptive_own_plant.py [--out DIR]
"""

import argparse
import os

import numpy as np

import lqgltr

PLANT_NUM = [2.0, 1.0]            # G(s) = (2s + 1) / (s² + 1.2 s + 1)   (lightly damped, minimum phase)
PLANT_DEN = [1.0, 1.2, 1.0]
TS = 0.2                          # sampling period [s]
SIGMA2 = 0.05                     # variance of the equation noise e[t]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--out", default=".", help="where to write adaptive_own_plant.png")
    ap.add_argument("--seeds", type=int, default=100)
    args = ap.parse_args(argv)

    # ZOH of G(s) at TS as an ARX plant A(q⁻¹) y = B(q⁻¹) u + e  (eq. (37))
    plant = lqgltr.ARMAX.from_continuous(PLANT_NUM, PLANT_DEN, Ts=TS, sigma2=SIGMA2)
    print("plant:", plant)
    print("discrete zeros:", np.round(plant.zeros(), 4), "minimum phase:", plant.is_minimum_phase())

    # the continuous design (32)-(36) needs a larger rho here than the paper's 0.001: with
    # rho = 0.001 its bandwidth exceeds what sampling at TS supports and most runs diverge
    for form, rho in (("shift", 0.0), ("delta", 0.0), ("continuous", 0.01)):
        r = lqgltr.simulate(plant, form=form, N=600, order=2, rho=rho, seed=0)
        mc = lqgltr.monte_carlo(plant, seeds=range(args.seeds), N=600, form=form, rho=rho)
        bad = np.mean(mc.var > 10 * SIGMA2)
        print(f"{form:10s} rho={rho:<5g} seed 0: var = {r.var:.4f}   {args.seeds} seeds: median {mc.var_median:.4f} "
              f"IQR {mc.var_iqr:.4f}, {100 * bad:.0f} % of runs above 10 σe²")

    # one run, plotted
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    r = lqgltr.simulate(plant, form="delta", N=600, order=2, seed=0)
    fig, (ax1, ax2) = plt.subplots(2, 1, sharex=True, figsize=(8, 6))
    ax1.plot(r.t * TS, r.y, label="y")
    ax1.step(r.t * TS, r.u, where="post", alpha=0.6, label="u (held over each sample)")
    ax1.set_ylabel("amplitude")
    ax1.legend()
    ax1.set_title("delta-model adaptive LQG/LTR on (2s+1)/(s²+1.2s+1)")
    ax2.plot(r.t * TS, r.theta, label=["α1", "α2", "β1", "β2"])
    ax2.set_xlabel("time [s]")
    ax2.set_ylabel("estimates (42)")
    ax2.legend()
    fig.tight_layout()
    path = os.path.join(args.out, "adaptive_own_plant.png")
    fig.savefig(path, dpi=100)
    print("wrote", path)
    return r


if __name__ == "__main__":
    main()
