"""Write the fixtures of the Rust loop tests (``rust/src/adaptive/testdata/*.txt``).

Each fixture is a closed-loop run of the independent NumPy loop
``tests/reference_loop.py`` (written from the paper's equations, not from the Rust
engine) driven by a given noise sequence: the plant, the loop's settings, the noise and
the resulting ``y``, ``u`` and ``θ̂`` trajectories.  ``rust/src/adaptive/tests.rs``
runs the engine on the same plant and noise and compares sample for sample, to the
tolerance ``tests/test_adaptive.py`` uses against the same reference.

The numbers are written with ``repr`` (shortest round-trip form), which Rust's
``str::parse::<f64>`` reads back exactly.  The plant polynomials come from
``lqgltr.ARMAX.from_continuous`` (a ZOH, i.e. input data); the initial delta-form
estimates from the closed form of eq. (42) for ``n = 2`` written out here.

Run from the repository root: ``python tests/make_rust_fixtures.py``.  Regenerate only
when ``reference_loop.py`` changes, and commit the files with it.
"""

from __future__ import annotations

import pathlib
import sys

import numpy as np

sys.path.insert(0, str(pathlib.Path(__file__).parent))

import reference_loop as ref  # noqa: E402

import lqgltr  # noqa: E402

OUT = pathlib.Path(__file__).resolve().parents[1] / "rust" / "src" / "adaptive" / "testdata"


def paper_plant(Ts):
    p = lqgltr.ARMAX.from_continuous([1.0, 5.0], [1.0, 6.0, 11.0, 6.0], Ts=Ts, sigma2=0.1)
    return list(map(float, p.a)), list(map(float, p.b))


ARX2 = ([-1.5, 0.7], [1.0, 0.5])  # poles 0.75 ± 0.37j, zero -0.5


def delta_theta(a, b, Ts):
    """Eq. (42) for n = 2 (``docs/conventions.md``)."""
    (a1, a2), (b1, b2) = a, b
    return [(2 + a1) / Ts, (1 + a1 + a2) / Ts**2, b1 / Ts, (b1 + b2) / Ts**2]


def case(name, plant, form, Ts, N, seed, theta0_shift, rho=0.0, continuous_impl="zoh-direct", controller="filter",
         offset=False, r_step=None, load_step=None):
    """``r_step``, ``load_step``: ``(t0, value)``, the signal is ``value`` for ``t > t0``
    (1-based), else 0."""
    a, b = plant
    e = np.random.default_rng(seed).normal(0.0, np.sqrt(0.1), N)
    th0 = list(theta0_shift) if form == "shift" else delta_theta(theta0_shift[:2], theta0_shift[2:], Ts)
    th0 = th0 + [0.0] * offset
    t = np.arange(1, N + 1)
    step = lambda s: None if s is None else np.where(t > s[0], s[1], 0.0)  # noqa: E731
    r, load = step(r_step), step(load_step)
    y, u, th = ref.run(a, b, e, form, Ts, theta0=th0, rho=rho, continuous_impl=continuous_impl,
                       controller=controller, offset=offset, r=r, load=load)
    assert np.max(np.abs(y)) < 1e3, f"{name}: this realisation diverges, pick another seed"
    fields = [
        ("form", [form]),
        ("continuous_impl", [continuous_impl]),
        ("ts", [Ts]),
        ("order", ["2"]),
        ("rho", [rho]),
        ("controller", [controller]),
        ("offset", [str(offset).lower()]),
        ("r", [] if r is None else r),
        ("load", [] if load is None else load),
        ("a", a),
        ("b", b),
        ("theta0", th0),
        ("noise", e),
        ("y", y),
        ("u", u),
        ("theta", th.ravel()),
    ]
    lines = [
        "# written by tests/make_rust_fixtures.py from tests/reference_loop.py; do not edit",
        f"# {name}: {form} formulation, Ts = {Ts}, N = {N}, noise seed {seed}, rho = {rho}",
    ]
    for key, vals in fields:
        lines.append(key + " " + " ".join(v if isinstance(v, str) else repr(float(v)) for v in vals))
    (OUT / f"{name}.txt").write_text("\n".join(lines) + "\n")
    return name


def main():
    OUT.mkdir(parents=True, exist_ok=True)
    th0 = [-1.5, 0.5, 0.1, 0.05]
    written = [
        case("shift", paper_plant(0.5), "shift", 0.5, 150, 1, th0),
        case("delta", paper_plant(0.5), "delta", 0.5, 150, 2, th0),
        case("delta_ts02", paper_plant(0.2), "delta", 0.2, 120, 3, th0),
        case("continuous", paper_plant(0.5), "continuous", 0.5, 80, 1, th0, rho=1e-3),
        case("continuous_zoh", paper_plant(0.5), "continuous", 0.5, 60, 2, th0, rho=1e-3,
             continuous_impl="zoh"),
        case("shift_lq", ARX2, "shift", 0.5, 120, 7, [-1.4, 0.6, 0.8, 0.3], rho=0.05),
        case("delta_lq", ARX2, "delta", 0.5, 120, 7, [-1.4, 0.6, 0.8, 0.3], rho=0.05),
        case("shift_predictor", paper_plant(0.5), "shift", 0.5, 150, 4, th0, controller="predictor"),
        case("delta_predictor", paper_plant(0.2), "delta", 0.2, 150, 5, th0, controller="predictor"),
        case("shift_lq_predictor", ARX2, "shift", 0.5, 120, 8, [-1.4, 0.6, 0.8, 0.3], rho=0.05,
             controller="predictor"),
        case("shift_tracking", paper_plant(0.5), "shift", 0.5, 150, 6, th0, offset=True, r_step=(40, 1.0),
             load_step=(80, 0.5)),
        case("delta_tracking", paper_plant(0.5), "delta", 0.5, 150, 7, th0, offset=True, r_step=(40, 1.0),
             load_step=(80, 0.5)),
        case("delta_predictor_tracking", paper_plant(0.5), "delta", 0.5, 150, 8, th0, controller="predictor",
             offset=True, r_step=(40, 1.0), load_step=(80, 0.5)),
        case("continuous_tracking", paper_plant(0.5), "continuous", 0.5, 80, 9, th0, rho=1e-3, offset=True,
             r_step=(20, 1.0), load_step=(50, 0.5)),
        case("shift_lq_setpoint", ARX2, "shift", 0.5, 120, 10, [-1.4, 0.6, 0.8, 0.3], rho=0.05, r_step=(30, -1.0)),
    ]
    print("wrote", ", ".join(written), "to", OUT)


if __name__ == "__main__":
    main()
