"""Time lqgltr.dare/care against SciPy on the same problems, in one run.

    python benches/compare_riccati.py

Prints per-call medians and the SciPy/lqgltr ratio. Python-level timings
include argument conversion; the criterion bench (benches/riccati.rs) gives
the core's own times.
"""

import timeit

import numpy as np
import scipy.linalg as sl

import lqgltr


def problem(n, continuous, seed=1):
    rng = np.random.default_rng(seed)
    a = rng.standard_normal((n, n)) / np.sqrt(n)
    a = a - 0.5 * np.eye(n) if continuous else 1.05 * a / max(abs(np.linalg.eigvals(a)))
    return a, rng.standard_normal((n, 1)), np.eye(n), 0.1 * np.eye(1)


def median_time(fn, number):
    return float(np.median(timeit.repeat(fn, number=number, repeat=7))) / number


def main():
    print(f"{'case':<18}{'lqgltr':>12}{'lqgltr warm':>14}{'scipy':>12}{'ratio':>9}{'ratio warm':>12}")
    for kind in ["dare", "care"]:
        ours = lqgltr.dare if kind == "dare" else lqgltr.care
        ref = sl.solve_discrete_are if kind == "dare" else sl.solve_continuous_are
        for n in [2, 4, 8, 32]:
            a, b, q, r = problem(n, kind == "care")
            x0 = ours(a, b, q, r)
            a2 = a * 1.001
            xo, xr = ours(a2, b, q, r), ref(a2, b, q, r)
            if not np.allclose(xo, xr, rtol=1e-9):
                print(f"  {kind} n={n}: solutions differ, rel {np.linalg.norm(xo - xr) / np.linalg.norm(xr):.1e}")
            number = 2000 if n <= 8 else 100
            t_ours = median_time(lambda: ours(a2, b, q, r), number)
            t_warm = median_time(lambda: ours(a2, b, q, r, x0=x0), number)
            t_ref = median_time(lambda: ref(a2, b, q, r), max(number // 10, 20))
            print(
                f"{kind} n={n:<12}{t_ours * 1e6:>10.2f}us{t_warm * 1e6:>12.2f}us{t_ref * 1e6:>10.2f}us"
                f"{t_ref / t_ours:>8.1f}x{t_ref / t_warm:>11.1f}x"
            )


if __name__ == "__main__":
    main()
