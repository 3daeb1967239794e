"""Adaptive LQG/LTR on a 2 × 2 plant: the quadruple-tank process (docs/mimo.md).

Johansson's quadruple tank (IEEE TCST 8(3), 2000; numbers in lqgltr.quadtank) at its
minimum-phase operating point P- and its non-minimum-phase point P+, linearised, sampled
by ZOH at TS and written as a 2nd-order 2 × 2 ARX plant A(q⁻¹) y = B(q⁻¹) u + e with
Σe = SIGMA2 · I. The loop estimates a 2 × 2 model of order 2 on line (common-regressor
RLS) and controls the plant in the shift, delta and continuous formulations. Printed:
the variance of each output against the minimum-variance level SIGMA2 (P-), and the
safeguard counts and max |y| (P+). Written: the trajectories, and the recovery plots
(singular values of the target Φ and of the loop G·K) for the model estimated in each
formulation.

Run:  python examples/mimo_quadruple_tank.py [--out DIR] [--seeds N]
"""

import argparse
import os
import warnings

import numpy as np

import lqgltr
from lqgltr import mimo, quadtank

TS = 5.0          # sampling period [s]; the tanks' time constants are 24 … 90 s
SIGMA2 = 0.01     # variance of each channel's equation noise e[t] [V²]
N = 1500
# 40 samples of probing input (5 per regressor entry, d = 8) before the controller acts:
# with the default 10 the first designs come from a badly determined 16-parameter
# estimate and some runs start with large transients. The continuous design (32)-(36)
# needs rho > 0.
WARMUP = 40
FORMS = (("shift", dict(rho=0.0)), ("delta", dict(rho=0.0)), ("continuous", dict(rho=1e-2)))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--out", default=".", help="where to write the figures")
    ap.add_argument("--seeds", type=int, default=100)
    args = ap.parse_args(argv)

    out = {}
    for point in ("P-", "P+"):
        plant = quadtank.arx_plant(point, Ts=TS, sigma2=SIGMA2)
        print(f"{point}: transmission zeros (continuous) {np.round(quadtank.zeros_closed_form(point), 4)} rad/s, "
              f"sampled {np.round(plant.zeros(), 4)}, minimum phase: {plant.is_minimum_phase()}")
        for form, kw in FORMS:
            r = lqgltr.simulate(plant, form=form, N=N, seed=0, warmup=WARMUP, **kw)
            mc = lqgltr.monte_carlo(plant, seeds=range(args.seeds), N=N, form=form, warmup=WARMUP, **kw)
            sg = {k: v for k, v in mc.safeguards.items() if v}
            q90 = np.percentile(mc.var, 90, axis=0)
            print(f"  {form:10s} seed 0: var y = {np.array2string(r.var, precision=4)}, "
                  f"max |y| after the warm-up {np.max(np.abs(r.y[WARMUP:])):.3g}; "
                  f"{args.seeds} seeds: median var {np.array2string(mc.var_median, precision=4)} "
                  f"(q90 {np.array2string(q90, precision=3)}; MV level {SIGMA2}), diverged {int(mc.diverged.sum())}, "
                  f"safeguards {sg}")
            out[(point, form)] = (r, mc)

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    # trajectories of one run per formulation at P-
    fig, axes = plt.subplots(3, 2, sharex=True, figsize=(10, 7))
    for row, (form, _) in enumerate(FORMS):
        r = out[("P-", form)][0]
        t = r.t * TS / 60.0
        for i in range(2):  # one colour per channel, named in the legends
            axes[row, 0].plot(t, r.y[:, i], lw=0.7, color=f"C{i}", label=f"y{i + 1}: level of tank {i + 1}")
            # u is held over each sample: a staircase
            axes[row, 1].step(t, r.u[:, i], where="post", lw=0.7, color=f"C{i}", label=f"u{i + 1}: pump {i + 1}")
        axes[row, 0].set_ylabel(f"{form}\ny [V]")
        axes[row, 1].set_ylabel("u [V]")
    axes[0, 0].set_title("outputs (levels of tanks 1, 2)")
    axes[0, 1].set_title("inputs (pump voltages)")
    axes[0, 0].legend(fontsize=8, loc="upper right", ncol=2)
    axes[0, 1].legend(fontsize=8, loc="upper right", ncol=2)
    for ax in axes[-1]:
        ax.set_xlabel("time [min]")
    fig.suptitle("quadruple tank P-: adaptive LQG/LTR, 2 × 2 model estimated on line", fontsize=10)
    fig.tight_layout()
    path = os.path.join(args.out, "mimo_quadruple_tank.png")
    fig.savefig(path, dpi=100)
    print("wrote", path)

    # recovery plots for the estimated models (σ of Φ and of G·K)
    omega = np.geomspace(1e-3, np.pi / TS, 300)
    fig, axes = plt.subplots(2, 3, figsize=(13, 7), sharex=True)
    recoveries = {}
    for col, (form, kw) in enumerate(FORMS):
        for row, point in enumerate(("P-", "P+")):
            model = out[(point, form)][0].model(sigma2=SIGMA2)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", lqgltr.NonMinimumPhaseWarning)
                # the loop's choice: cheap control, or the LQ fallback for a non-minimum-phase estimate
                rho = kw["rho"] if form == "continuous" else None
                res = mimo.recovery_of_model(model, omega, form=form, rho=rho)
            recoveries[(point, form)] = res
            ax = axes[row, col]
            db = lambda x: 20 * np.log10(np.maximum(x, 1e-300))  # noqa: E731
            ax.semilogx(omega, db(res.sv_phi), "k", lw=2)
            ax.semilogx(omega, db(res.sv_loop), "--", color="tab:orange")
            ax.plot([], [], "k", lw=2, label="σ(Φ), target")
            ax.plot([], [], "--", color="tab:orange", label="σ(G·K)")
            stab = "stable" if res.closed_loop_stable else "UNSTABLE"
            ax.set_title(f"{point}, {form}: max σ̄(Δ)/σ̄(Φ) = {res.max_ratio:.1e}, loop {stab}", fontsize=8.5)
            ax.grid(True, which="both", alpha=0.3)
            ax.legend(fontsize=7)
            if col == 0:
                ax.set_ylabel("singular value [dB]")
            if row == 1:
                ax.set_xlabel("ω [rad/s]")
    fig.suptitle("loop transfer recovery for the models estimated by the adaptive loop", fontsize=10)
    fig.tight_layout()
    path = os.path.join(args.out, "mimo_quadruple_tank_recovery.png")
    fig.savefig(path, dpi=100)
    print("wrote", path)
    for (point, form), res in recoveries.items():
        print(f"  recovery {point} {form:10s} max σ̄(Δ)/σ̄(Φ) = {res.max_ratio:.2e}  "
              f"closed loop stable: {res.closed_loop_stable}")
    return out, recoveries


if __name__ == "__main__":
    main()
