"""Loop transfer recovery analysis of a model of your own, with the σ-plot, and the
recovery report of one LQG design (its margins beside the target's, as a figure too).

Copy this file and change A, B, C (continuous model) and TS. Run:  python examples/ltr_own_model.py [--out DIR]
"""

import argparse
import os

import numpy as np

import lqgltr
from lqgltr import ltr

# a 2-state minimum-phase model: G(s) = (s + 3) / ((s + 1)(s + 2))
A = np.array([[-3.0, 1.0], [-2.0, 0.0]])
B = np.array([[1.0], [3.0]])
C = np.array([[1.0, 0.0]])
TS = 0.1
W = B @ B.T            # process-noise intensity of the target filter loop (L = Bᵀ)
V = np.array([[1e-3]])  # measurement-noise intensity


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--out", default=".", help="where to write ltr_own_model.png and ltr_own_model_report.png")
    args = ap.parse_args(argv)

    sys_c = lqgltr.StateSpace(A, B, C)
    sys_d = sys_c.to_discrete(TS)                     # ZOH, shift form
    print("continuous zeros:", sys_c.zeros(), " discrete zeros:", np.round(sys_d.zeros(), 4))

    omega = np.logspace(-2, np.log10(np.pi / TS), 400)
    # discrete target loop: Kalman filter with Σw = Ts·W, Σv = V/Ts (eqs (4), (5), (8))
    gains = lqgltr.kalman_gains(sys_d.F, sys_d.H, TS * W, V / TS)
    res_f = ltr.recovery(sys_d.F, sys_d.G, sys_d.H, gains.Kf, omega, form="shift", Ts=TS)      # (12)
    res_p = ltr.recovery(sys_d.F, sys_d.G, sys_d.H, gains.Kf, omega, form="shift", Ts=TS, controller="predictor")
    kf_c = ltr.continuous_filter_gain(A, C, W, mu=V.item()).Kf                              # (35)-(36)
    res_c = ltr.recovery(A, B, C, kf_c, omega, form="continuous", rho=1e-6)                 # (32)-(33)
    for name, r in (("shift, filter (12)", res_f), ("shift, predictor (16)", res_p), ("continuous, ρ = 1e-6", res_c)):
        print(f"{name:24s} max σ̄(Δ)/σ̄(Φ) = {r.max_ratio:.3e}   closed loop stable: {r.closed_loop_stable}")

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 5))
    ax.semilogx(omega, 20 * np.log10(res_f.sv_phi[:, 0]), "k", lw=2, label="target Φ")
    for name, r, st in (("G·K filter (12)", res_f, "--"), ("G·K predictor (16)", res_p, ":"),
                        ("G·K continuous", res_c, "-.")):
        ax.semilogx(omega, 20 * np.log10(r.sv_loop[:, 0]), st, label=name)
    ax.set_xlabel("ω [rad/s]")
    ax.set_ylabel("singular value [dB]")
    ax.set_title(f"σ-plot, Ts = {TS} s")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    fig.tight_layout()
    path = os.path.join(args.out, "ltr_own_model.png")
    fig.savefig(path, dpi=100)
    print("wrote", path)

    # one design, ρ = 1e-3: how far G·K is from Φ and what that does to the margins
    report = lqgltr.LQGProblem(sys_d, rho=1e-3, Sw=TS * W, Sv=V / TS).recovery_report()
    print(report)
    ax = lqgltr.plots.plot_recovery_report(report, title=f"recovery report, shift, Ts = {TS} s, ρ = 1e-3")
    path = os.path.join(args.out, "ltr_own_model_report.png")
    ax.figure.savefig(path, dpi=100, bbox_inches="tight")
    print("wrote", path)
    return res_f, res_p, res_c


if __name__ == "__main__":
    main()
