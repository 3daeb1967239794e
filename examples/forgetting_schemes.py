"""The forgetting schemes of the estimator compared on a plant that switches and then goes
quiet, and on a plant that drifts through a quiet stretch (``docs/time_varying.md``, "The
schemes compared").

The paper's plant (section 7, eq. (41)) at Ts = 0.5 s switches at t = 3000 to the ZOH of
4 (s + 2) / ((s + 1.5)(s² + 2 s + 2)) (another zero, complex poles, four times the gain).
From t = 6001 to 9000 the noise is off: the loop settles at rest and nothing excites the
estimator; from t = 9001 to 12000 the noise is back. The delta-model loop (cheap control,
2nd-order ARX model, RLS) runs with five forgetting schemes over 16 seeds: λ = 1, the
constant λ = 0.99, variable forgetting (λ ≥ 0.95, Σ0 = 10), directional forgetting
(λ = 0.95) and covariance resetting (below tr P = 0.1).

Prints, per scheme, the median switch measures of ``monte_carlo(...,
switch_measures=True)`` and the median largest |y| after the quiet stretch. Writes
``forgetting_schemes.png``: the output variance over 100-sample windows and the relative
error of the estimated b1 against time (medians and quartiles over the seeds).

The drift: the paper's plant drifts as a random walk of its coefficients (σ_d = 1e-3 per
sample, kept stable and minimum phase) for the 12000 samples, with the same quiet
stretch, so that the plant moves while nothing excites the estimator. Prints, per scheme,
the runs that diverged, the median variance before the quiet stretch and after it, the
median largest |y| after it and the median error of b1 at its start, its end and the
run's end. Writes ``forgetting_schemes_drift.png``, the same two panels.

Run:  python examples/forgetting_schemes.py [--out DIR] [--seeds 16]
"""

import argparse
import os

import numpy as np

import lqgltr
from lqgltr.paper import paper_plant

TS = 0.5
N = 12000
SWITCH = 3000
QUIET = (6000, 9000)  # 0-based [start, end) of the samples without noise
MV = 0.1  # σe²
SCHEMES = {
    "λ = 1": {},
    "λ = 0.99": dict(forgetting=0.99),
    "variable, λ ≥ 0.95, Σ0 = 10": dict(forgetting=0.95, variable_forgetting=10.0),
    "directional, λ = 0.95": dict(forgetting=0.95, directional_forgetting=True),
    "reset below tr P = 0.1": dict(covariance_reset=0.1),
}


DRIFT = 1e-3  # σ_d, per sample


def drifting():
    """The paper's plant drifting as a random walk, kept stable and minimum phase."""
    return lqgltr.PlantSchedule(paper_plant(TS), drift=DRIFT, drift_seed=1, keep_minimum_phase=True)


def switched():
    """The paper's plant, switching at t = 3000 to four times its gain."""
    second = lqgltr.ARMAX.from_continuous([4, 8], np.polymul([1, 1.5], [1, 2.0, 2.0]), Ts=TS, sigma2=MV)
    return lqgltr.PlantSchedule([(0, paper_plant(TS)), (SWITCH, second)])


def noise(seed):
    """The equation noise of one run: σe² = 0.1, off in the quiet stretch."""
    e = np.random.default_rng(seed).normal(0.0, np.sqrt(MV), N)
    e[QUIET[0]:QUIET[1]] = 0.0
    return e


def windowed_variance(y, width=100):
    k = y.shape[-1] // width
    return y[..., : k * width].reshape(*y.shape[:-1], k, width).var(axis=-1)


def quiet_runs(plant, seeds, kw):
    """The whole record with the quiet stretch, run by run (simulate takes the noise): y
    and the model's b1 per run, a run that diverges kept up to its divergence and NaN
    after it, and which runs diverged."""
    ys, b1s, diverged = np.full((len(seeds), N), np.nan), np.full((len(seeds), N), np.nan), []
    for i, s in enumerate(seeds):
        try:
            r = lqgltr.simulate(plant, N=N, noise=noise(s), seed=s, form="delta", **kw)
        except lqgltr.DivergenceError as err:
            r = err.result  # the run up to the divergence
        n = len(r.y)
        diverged.append(n < N)
        # θ̂ = (α1, α2, β1, β2); by (42) the shift model's b1 is Ts β1
        ys[i, :n], b1s[i, :n] = r.y, TS * r.theta[:n, 2]
    return ys, b1s, np.array(diverged)


def quartiles(x):
    """25th, 50th and 75th percentiles over the runs (axis 0), a diverged run (NaN) as
    +inf: between two infinite order statistics a quantile is +inf, not NaN."""
    x = np.nan_to_num(x, nan=np.inf)
    with np.errstate(invalid="ignore"):  # inf - inf between two diverged runs
        q = np.percentile(x, [25, 50, 75], axis=0)
    return np.where(np.isnan(q), np.inf, q)


def figure(runs, true_b1, title, path, switch=None, ylim=(1e-2, 1e7)):
    """Windowed variance and the relative error of b̂1 against time, per scheme: the
    median and quartiles over the seeds (a diverged run counts as +inf after it)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax1, ax2) = plt.subplots(2, 1, sharex=True, figsize=(9, 7))
    tw = (np.arange(N // 100) + 0.5) * 100 * TS
    t = np.arange(1, N + 1) * TS
    for c, (name, (y, b1, _)) in zip(("C0", "C1", "C2", "C3", "C4"), runs.items()):
        q1, med, q3 = quartiles(windowed_variance(y))
        ax1.fill_between(tw, q1, q3, color=c, alpha=0.15, lw=0)
        ax1.plot(tw, med, color=c, lw=1.1, label=name)
        e1, em, e3 = quartiles(np.abs(b1 - true_b1) / np.abs(true_b1))
        ax2.fill_between(t, e1, e3, color=c, alpha=0.15, lw=0)
        ax2.plot(t, em, color=c, lw=1.0, label=name)
    for ax in (ax1, ax2):
        if switch is not None:
            ax.axvline(switch * TS, color="0.5", lw=0.8)
        ax.axvspan(QUIET[0] * TS, QUIET[1] * TS, color="0.9", lw=0)
        ax.set_yscale("log")
    ax1.set_ylim(*ylim)  # the quiet stretch's variance falls towards 0, below the axis
    ax1.axhline(MV, color="k", lw=0.8, ls="--", label="minimum variance σe²")
    ax1.set_ylabel("variance of y, 100-sample windows")
    ax1.legend(fontsize=7, ncol=2)
    ax1.set_title(title, fontsize=9)
    ax2.set_ylabel("|b̂1 − b1| / |b1|")
    ax2.set_xlabel("time [s]")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    print(f"wrote {path}")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--out", default=".", help="where to write the two figures")
    ap.add_argument("--seeds", type=int, default=16)
    args = ap.parse_args(argv)
    seeds = range(args.seeds)

    plant = switched()
    table, runs = {}, {}
    for name, kw in SCHEMES.items():
        # the switch alone, in the core: the measures per seed
        mc = lqgltr.monte_carlo(plant, seeds=seeds, N=QUIET[0], form="delta", switch_measures=True, **kw)
        y, _, diverged = runs[name] = quiet_runs(plant, seeds, kw)
        after = np.where(diverged, np.inf, np.abs(y[:, QUIET[1]:]).max(axis=1))  # a diverged run ranks last
        table[name] = (float(np.median(mc.peak_after_switch)), float(np.nanmedian(mc.recovery_time)),
                       int(np.isnan(mc.recovery_time).sum()), float(np.median(mc.b1_error)), float(np.median(after)))
    print(f"switch: medians over {args.seeds} seeds (minimum variance {MV}):")
    print(f"{'scheme':30s} {'peak after switch':>18s} {'recovery':>9s} {'never':>6s} {'b1 error':>9s} "
          f"{'max |y| after quiet':>20s}")
    for name, (peak, rec, never, b1, after) in table.items():
        print(f"{name:30s} {peak:18.4g} {rec:9.0f} {never:6d} {b1:9.3f} {after:20.4g}")
    true_b1 = plant.coefficients(np.arange(1, N + 1))[:, 3]  # columns a1 a2 a3 b1 b2 b3
    title = (f"Switch at t = {SWITCH}, no noise for t = {QUIET[0] + 1} … {QUIET[1]} (grey); "
             f"median and quartiles over {args.seeds} seeds")
    figure(runs, true_b1, title, os.path.join(args.out, "forgetting_schemes.png"), switch=SWITCH)

    plant = drifting()
    true_b1 = plant.coefficients(np.arange(1, N + 1))[:, 3]
    drift_table, runs = {}, {}
    for name, kw in SCHEMES.items():
        y, b1, diverged = runs[name] = quiet_runs(plant, seeds, kw)
        per_run = [y[:, 1000:QUIET[0]].var(axis=1), y[:, QUIET[1] + 500:].var(axis=1),
                   np.abs(y[:, QUIET[1]:]).max(axis=1)]
        err = np.nan_to_num(np.abs(b1 - true_b1) / np.abs(true_b1), nan=np.inf)
        drift_table[name] = (int(diverged.sum()),  # a diverged run ranks last
                             *(float(np.median(np.where(diverged, np.inf, x))) for x in per_run),
                             *(float(np.median(err[:, t - 1])) for t in (QUIET[0], QUIET[1], N)))
    print(f"drift (σ_d = {DRIFT:g}): {args.seeds} seeds, medians (a diverged run counts as +inf):")
    print(f"{'scheme':30s} {'diverged':>8s} {'var t=1001…6000':>16s} {'var t=9501…':>12s} {'max |y| after':>14s} "
          f"{'b1 error at 6000':>17s} {'9000':>7s} {'12000':>7s}")
    for name, (nd, v0, v1, after, e0, e1, e2) in drift_table.items():
        print(f"{name:30s} {nd:8d} {v0:16.4g} {v1:12.4g} {after:14.4g} {e0:17.3f} {e1:7.3f} {e2:7.3f}")
    title = (f"Drift σ_d = {DRIFT:g} per sample, no noise for t = {QUIET[0] + 1} … {QUIET[1]} (grey); "
             f"median and quartiles over {args.seeds} seeds")
    figure(runs, true_b1, title, os.path.join(args.out, "forgetting_schemes_drift.png"), ylim=(1e-2, 10))
    return table, drift_table


if __name__ == "__main__":
    main()
