"""Cost of one streaming ``Estimator.update`` call from Python (not a test).

Run: ``python benches/estimate_python_call.py`` after ``pip install -e .``.
Prints ns per call for the bare call in a Python loop, with the loop overhead
(an empty call to a builtin of the same arity) shown for comparison.
"""

from __future__ import annotations

import timeit

import numpy as np

import lqgltr

N = 200_000


def main() -> None:
    rng = np.random.default_rng(0)
    y = rng.standard_normal(N).tolist()
    u = rng.standard_normal(N).tolist()
    for label, kw in [
        ("rls shift d=4", dict(na=2, nb=2)),
        ("rls delta d=4", dict(na=2, nb=2, form="delta", Ts=0.1)),
        ("rpem shift d=5", dict(na=2, nb=2, nc=1, method="rpem")),
    ]:
        est = lqgltr.Estimator(forgetting=0.99, **kw)
        upd = est.update

        def loop_bound():
            for a, b in zip(y, u):
                upd(a, b)

        def loop_attr():
            for a, b in zip(y, u):
                est.update(a, b)

        def loop_empty():
            for a, b in zip(y, u):
                max(a, b)

        t_b = min(timeit.repeat(loop_bound, number=1, repeat=5)) / N * 1e9
        t_a = min(timeit.repeat(loop_attr, number=1, repeat=5)) / N * 1e9
        t_e = min(timeit.repeat(loop_empty, number=1, repeat=5)) / N * 1e9
        print(f"{label}: est.update(y, u) {t_a:6.0f} ns/call; bound method {t_b:6.0f} ns/call; "
              f"loop + builtin max(a, b) {t_e:5.0f} ns")
    # batch for comparison
    ya, ua = np.asarray(y), np.asarray(u)
    t = min(timeit.repeat(lambda: lqgltr.estimate(ya, ua, 2, 2, forgetting=0.99), number=1, repeat=5))
    print(f"batch lqgltr.estimate, d=4, N={N}: {t / N * 1e9:.1f} ns/sample")


if __name__ == "__main__":
    main()
