"""The wall-clock table of the loop, the Riccati kernels and the scaling in one run
(BENCHMARKS.md, "Wall-clock table"): every figure measured in the same invocation on
the same machine, so that the ratios between rows mean something even when the machine is shared.

    python benches/wallclock_table.py                  # Python level + criterion, est. 6-10 min
    python benches/wallclock_table.py --skip-cargo     # the Python-level rows only, ~10 s

Rows (the paper's plant, section 7, at Ts = 0.5, 2nd-order ARX model, RLS, defaults):

- Monte Carlo on 2 threads, shift / delta cheap control and continuous ρ = 1e-3:
  `lqgltr.monte_carlo`, 3000-sample runs, M samples/s (best of `--repeat` calls; the
  lane engine where the CPU has it, as a user gets it);
- one sample, shift / delta cheap control, shift LQ ρ = 1e-2, continuous ρ = 1e-3:
  `lqgltr.simulate(trajectories=False)` per sample, and the criterion figure of
  `benches/adaptive.rs` (`adaptive_sample/*`, 20 000-sample iterations, per sample);
- warm DARE / CARE, n = 2: criterion `benches/riccati_small.rs`, the generic solver and
  the closed-form kernel (`*_n2_warm_generic`, `*_n2_warm_kernel`);
- `lqgltr.simulate` against the plain NumPy/SciPy loop (`tests/reference_loop.py`, the
  loop the tests check the engine against sample for sample) in the same process;
- the scaling figures: criterion `benches/scaling.rs` (ns per sample against model
  order 1-8; Monte Carlo throughput against threads 1, 2 and lanes 1, 4, 8).

Prints Markdown tables. The numbers are of one run on one machine: report them with the
load (`uptime`) at the time.
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, os.path.join(ROOT, "tests"))
sys.path.insert(0, HERE)

from compare_loop import best  # noqa: E402  (the best-of-n timer of the Python comparison)

UNITS = {"ps": 1e-12, "ns": 1e-9, "µs": 1e-6, "us": 1e-6, "ms": 1e-3, "s": 1.0}
TIME = re.compile(r"time:\s+\[\S+ \S+ (\S+) (\S+) \S+ \S+\]")


def criterion(bench: str, args: list[str]) -> dict[str, float]:
    """Run one criterion bench; the median time per iteration (s) by benchmark id."""
    cmd = ["cargo", "bench", "--bench", bench, "--", *args]
    print(f"$ {' '.join(cmd)}", file=sys.stderr, flush=True)
    proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
    if proc.returncode != 0:
        sys.stderr.write(proc.stderr[-4000:])
        sys.exit(f"wallclock_table: `{' '.join(cmd)}` failed")
    out: dict[str, float] = {}
    name = None
    for line in proc.stdout.splitlines():
        if line and not line[0].isspace() and not line.startswith(("Benchmarking", "Found", "Warning")):
            name = line.split()[0]
        m = TIME.search(line)
        if m and name is not None:
            out[name] = float(m.group(1)) * UNITS[m.group(2)]
            name = None
    return out


def python_rows(repeat: int) -> list[tuple[str, str]]:
    import reference_loop as ref

    import lqgltr
    from lqgltr.paper import paper_plant

    plant = paper_plant(0.5)
    rows = []
    for form, rho, seeds in (("shift", 0.0, 2000), ("delta", 0.0, 2000), ("continuous", 1e-3, 200)):
        n = 3000
        t = best(lambda: lqgltr.monte_carlo(plant, seeds=range(seeds), N=n, form=form, threads=2, rho=rho), repeat)
        rows.append((f"Monte Carlo, {form}, {'cheap control' if rho == 0 else f'ρ = {rho:g}'}, 2 threads",
                     f"{seeds * n / t / 1e6:.1f} M samples/s"))
    per = {}
    for name, form, rho, n in (("shift", "shift", 0.0, 2_000_000), ("delta", "delta", 0.0, 2_000_000),
                               ("shift LQ ρ = 1e-2", "shift", 1e-2, 400_000),
                               ("continuous ρ = 1e-3", "continuous", 1e-3, 200_000)):
        t = best(lambda: lqgltr.simulate(plant, form=form, N=n, rho=rho, seed=1, trajectories=False), repeat) / n
        per[name] = t
        rows.append((f"one sample, {name} (`simulate`)", f"{t * 1e9:.0f} ns"))
    # the NumPy/SciPy loop a user would write, in the same process (benches/compare_loop.py)
    theta0 = {"shift": [-1.5, 0.5, 0.1, 0.05]}
    al, be, _ = lqgltr.shift_to_delta([-1.5, 0.5], [0.1, 0.05], (), 0.5)
    theta0["continuous"] = list(np.r_[al, be])
    for form, rho, n_ref, n in (("shift", 0.0, 3000, 2_000_000), ("continuous", 1e-3, 300, 200_000)):
        e = np.random.default_rng(0).normal(0, np.sqrt(0.1), n_ref)
        t_ref = best(lambda: ref.run(plant.a, plant.b, e, form, 0.5, theta0=theta0[form], rho=rho), 1) / n_ref
        t_rs = best(lambda: lqgltr.simulate(plant, form=form, N=n, rho=rho, seed=1, trajectories=False,
                                            theta0=theta0[form], warmup=0), repeat) / n
        rows.append((f"`simulate` against the NumPy/SciPy loop, {form}",
                     f"{t_ref / t_rs:.0f}× ({t_ref * 1e6:.1f} µs / {t_rs * 1e9:.0f} ns per sample)"))
    return rows


def cargo_rows() -> tuple[list[tuple[str, str]], list[tuple[str, str]]]:
    rows = []
    a = criterion("adaptive", ["adaptive_sample", "--warm-up-time", "1", "--measurement-time", "5"])
    for key, label in (("shift", "shift"), ("delta", "delta"), ("shift_lq", "shift LQ ρ = 1e-2"),
                       ("continuous", "continuous ρ = 1e-3")):
        t = a.get(f"adaptive_sample/{key}/20000")
        rows.append((f"one sample, {label} (criterion)", "missing" if t is None else f"{t / 20000 * 1e9:.0f} ns"))
    r = criterion("riccati_small", ["n2_warm", "--warm-up-time", "1", "--measurement-time", "3"])
    for eq in ("dare", "care"):
        g, k = r.get(f"{eq}_n2_warm_generic"), r.get(f"{eq}_n2_warm_kernel")
        fmt = lambda v: "missing" if v is None else f"{v * 1e9:.0f} ns"  # noqa: E731
        rows.append((f"warm {eq.upper()}, n = 2: generic / kernel (criterion)", f"{fmt(g)} / {fmt(k)}"))
    s = criterion("scaling", ["--warm-up-time", "1", "--measurement-time", "3"])
    scaling = []
    for name, t in sorted(s.items()):
        if name.startswith("sample_vs_order/"):
            scaling.append((name, f"{t / 20000 * 1e9:.0f} ns per sample"))
        elif name.startswith("monte_carlo_64x3000/"):
            scaling.append((name, f"{64 * 3000 / t / 1e6:.1f} M samples/s"))
    return rows, scaling


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--skip-cargo", action="store_true", help="only the Python-level rows")
    args = ap.parse_args()
    load0 = os.getloadavg()[0]
    rows = python_rows(args.repeat)
    scaling = []
    if not args.skip_cargo:
        more, scaling = cargo_rows()
        rows += more
    print(f"load average {load0:.2f} at the start, {os.getloadavg()[0]:.2f} at the end\n")
    print("| figure | this run |\n|---|---|")
    for k, v in rows:
        print(f"| {k} | {v} |")
    if scaling:
        print("\n| scaling (benches/scaling.rs) | this run |\n|---|---|")
        for k, v in scaling:
            print(f"| {k} | {v} |")


if __name__ == "__main__":
    main()
