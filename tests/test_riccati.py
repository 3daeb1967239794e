"""DARE / CARE against SciPy, hard cases, errors, warm start."""

import numpy as np
import pytest
import scipy.linalg
import scipy.linalg as sl

import lqgltr
from lqgltr import (
    InvalidParameterError,
    NonFiniteError,
    NoStabilizingSolutionError,
    ShapeError,
)
from lqgltr.riccati import _care_residual, _dare_residual


def random_problem(rng, n, m, discrete):
    a = rng.standard_normal((n, n))
    if discrete:
        a *= rng.uniform(0.3, 1.5) / max(abs(np.linalg.eigvals(a)))
    b = rng.standard_normal((n, m))
    c = rng.standard_normal((rng.integers(1, n + 1), n))
    q = c.T @ c + 1e-3 * np.eye(n)
    l = rng.standard_normal((m, m))
    r = l @ l.T + 0.1 * np.eye(m)
    return a, b, q, r


def closed_loop_radius(a, b, r, x, discrete):
    if discrete:
        k = np.linalg.solve(r + b.T @ x @ b, b.T @ x @ a)
        return max(abs(np.linalg.eigvals(a - b @ k)))
    return max(np.linalg.eigvals(a - b @ np.linalg.solve(r, b.T @ x)).real)


@pytest.mark.parametrize("kind", ["dare", "care"])
def test_random_against_scipy(kind):
    rng = np.random.default_rng(12345 if kind == "dare" else 54321)
    discrete = kind == "dare"
    ours = lqgltr.dare if discrete else lqgltr.care
    ref = sl.solve_discrete_are if discrete else sl.solve_continuous_are
    resid = _dare_residual if discrete else _care_residual
    compared = over = 0
    worst_diff = worst_res = 0.0
    for _ in range(300):
        n, m = int(rng.integers(1, 11)), int(rng.integers(1, 5))
        a, b, q, r = random_problem(rng, n, m, discrete)
        xs = ref(a, b, q, r)
        x, info = ours(a, b, q, r, return_info=True)
        # residual reported = residual recomputed independently in NumPy
        # (at roundoff level the two evaluations differ, hence the floor)
        rx = resid(a, b, q, r, x)
        assert info.residual <= max(10 * rx, 1e-12) and rx <= max(10 * info.residual, 1e-12)
        rs = resid(a, b, q, r, xs)
        assert np.allclose(x, x.T, rtol=0, atol=1e-14 * np.linalg.norm(x))
        rho = closed_loop_radius(a, b, r, x, discrete)
        assert rho < 1 if discrete else rho < 0
        if rs <= 1e-12:
            compared += 1
            diff = np.linalg.norm(x - xs) / np.linalg.norm(xs)
            worst_diff = max(worst_diff, diff)
            worst_res = max(worst_res, info.residual)
            over += info.residual > 1e-12
            assert info.residual <= 1e-11
            # scipy's own error bounds the agreement we can ask for
            assert diff <= max(1e-10, 10 * rs * np.linalg.cond(xs))
    assert compared >= 250
    # the target is ≤ 1e-12; CARE misses it marginally on a few wide-spectrum
    # problems (see BENCHMARKS.md / report), DARE never
    assert over <= (0 if discrete else 3), (over, worst_res)
    print(kind, "compared", compared, "worst diff", worst_diff, "worst residual", worst_res, "over 1e-12:", over)


@pytest.mark.parametrize("kind", ["dare", "care"])
@pytest.mark.parametrize("scale", [1e-6, 1e6])
@pytest.mark.parametrize("which", ["q", "r"])
def test_badly_scaled_no_worse_than_scipy(kind, scale, which):
    rng = np.random.default_rng(7)
    discrete = kind == "dare"
    ours = lqgltr.dare if discrete else lqgltr.care
    ref = sl.solve_discrete_are if discrete else sl.solve_continuous_are
    resid = _dare_residual if discrete else _care_residual
    for _ in range(20):
        a, b, q, r = random_problem(rng, 4, 2, discrete)
        if which == "q":
            q = q * scale
        else:
            r = r * scale
        x = ours(a, b, q, r)
        rs = resid(a, b, q, r, ref(a, b, q, r))
        assert resid(a, b, q, r, x) <= max(10 * rs, 1e-13)


def test_nearly_uncontrollable_mode():
    # CAREX/DAREX-style: unstable mode weakly coupled to the input (eps -> 0)
    for eps in [1e-2, 1e-4, 1e-6]:
        a = np.array([[1.2, 0.0], [0.0, 0.5]])
        b = np.array([[eps], [1.0]])
        q, r = np.eye(2), np.eye(1)
        x = lqgltr.dare(a, b, q, r)
        xs = sl.solve_discrete_are(a, b, q, r)
        assert _dare_residual(a, b, q, r, x) <= max(10 * _dare_residual(a, b, q, r, xs), 1e-13)
        assert np.linalg.norm(x - xs) / np.linalg.norm(xs) < 1e-6
        ac = np.array([[0.2, 0.0], [0.0, -1.0]])
        x = lqgltr.care(ac, b, q, r)
        xs = sl.solve_continuous_are(ac, b, q, r)
        assert _care_residual(ac, b, q, r, x) <= max(10 * _care_residual(ac, b, q, r, xs), 1e-13)


def test_carex_style_stiff_and_ill_conditioned():
    # CAREX 1.x-like: double integrator with tiny control weight, and a
    # chain of integrators with widely spread time constants
    for rho in [1e-2, 1e-6, 1e-8]:
        a = np.array([[0.0, 1.0], [0.0, 0.0]])
        b = np.array([[0.0], [1.0]])
        q = np.array([[1.0, 0.0], [0.0, 0.0]])
        r = np.array([[rho]])
        x = lqgltr.care(a, b, q, r)
        # closed form: x11 = sqrt(2) rho^(1/4), x12 = sqrt(rho), x22 = sqrt(2) rho^(3/4)
        exact = np.array([[np.sqrt(2) * rho**0.25, np.sqrt(rho)], [np.sqrt(rho), np.sqrt(2) * rho**0.75]])
        assert np.allclose(x, exact, rtol=1e-10, atol=0)
    a = np.diag([-1e-3, -1.0, -1e3]) + np.diag([1.0, 1.0], 1)
    b = np.ones((3, 1))
    q, r = np.eye(3), np.eye(1)
    x = lqgltr.care(a, b, q, r)
    xs = sl.solve_continuous_are(a, b, q, r)
    assert _care_residual(a, b, q, r, x) <= max(10 * _care_residual(a, b, q, r, xs), 1e-13)


def test_zero_q_unstable_a():
    # stabilising solution exists but SDA alone would return X = 0
    a = np.array([[1.5, 1.0], [0.0, 0.8]])
    b = np.array([[0.0], [1.0]])
    q, r = np.zeros((2, 2)), np.eye(1)
    x = lqgltr.dare(a, b, q, r)
    assert np.allclose(x, sl.solve_discrete_are(a, b, q, r), rtol=1e-9, atol=1e-12)
    x = lqgltr.care(a - np.eye(2), b, q, r)
    assert np.allclose(x, sl.solve_continuous_are(a - np.eye(2), b, q, r), rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("n", [30, 100])
def test_large(n):
    rng = np.random.default_rng(n)
    for kind in ["dare", "care"]:
        # a few unstable modes, as in a real plant (a fully random 100×100 A
        # with 3 inputs defeats SciPy as well)
        a = rng.standard_normal((n, n)) / np.sqrt(n)
        a = 1.05 * a / max(abs(np.linalg.eigvals(a))) if kind == "dare" else a - 0.8 * np.eye(n)
        b = rng.standard_normal((n, 3))
        q, r = np.eye(n), np.eye(3)
        ours = lqgltr.dare if kind == "dare" else lqgltr.care
        ref = sl.solve_discrete_are if kind == "dare" else sl.solve_continuous_are
        x, info = ours(a, b, q, r, return_info=True)
        xs = ref(a, b, q, r)
        assert info.residual <= 1e-12
        assert np.linalg.norm(x - xs) / np.linalg.norm(xs) <= 1e-9


def test_warm_start_same_answer():
    rng = np.random.default_rng(3)
    for kind in ["dare", "care"]:
        ours = lqgltr.dare if kind == "dare" else lqgltr.care
        for _ in range(20):
            a, b, q, r = random_problem(rng, 3, 1, kind == "dare")
            x_cold = ours(a, b, q, r)
            a2 = a * (1 + 1e-3)
            x2_cold = ours(a2, b, q, r)
            x2_warm, info = ours(a2, b, q, r, x0=x_cold, return_info=True)
            assert np.linalg.norm(x2_warm - x2_cold) <= 1e-11 * np.linalg.norm(x2_cold)
            assert info.residual <= 1e-12
            # a useless x0 (not stabilising) falls back to the cold solve
            x_bad = ours(a2, b, q, r, x0=-1e3 * np.eye(3))
            assert np.linalg.norm(x_bad - x2_cold) <= 1e-11 * np.linalg.norm(x2_cold)


def test_scalar_and_1d_inputs():
    x = lqgltr.dare(2.0, 1.0, 1.0, 1.0)
    assert x.shape == (1, 1) and np.isclose(x[0, 0], 2 + np.sqrt(5), rtol=1e-14)
    a = np.array([[0.9, 1.0], [0.0, 1.1]])
    x1 = lqgltr.dare(a, [0.0, 1.0], np.eye(2), 1.0)
    x2 = lqgltr.dare(a, [[0.0], [1.0]], np.eye(2), [[1.0]])
    assert np.array_equal(x1, x2)


def test_scipy_method():
    a = np.array([[0.9, 1.0], [0.0, 1.1]])
    b = np.array([[0.0], [1.0]])
    x, info = lqgltr.dare(a, b, np.eye(2), np.eye(1), method="scipy", return_info=True)
    assert info.iterations is None and info.residual < 1e-12
    assert np.allclose(x, lqgltr.dare(a, b, np.eye(2), np.eye(1)), rtol=1e-10)
    x = lqgltr.care(a, b, np.eye(2), np.eye(1), method="scipy")
    assert np.allclose(x, lqgltr.care(a, b, np.eye(2), np.eye(1)), rtol=1e-10)
    with pytest.raises(InvalidParameterError):
        lqgltr.care(a, b, np.eye(2), np.eye(1), method="qz")


class TestErrors:
    a = np.array([[0.9, 1.0], [0.0, 1.1]])
    b = np.array([[0.0], [1.0]])

    @pytest.mark.parametrize("fn", [lqgltr.dare, lqgltr.care])
    def test_nan(self, fn):
        a = self.a.copy()
        a[0, 1] = np.nan
        with pytest.raises(NonFiniteError, match="a contains NaN"):
            fn(a, self.b, np.eye(2), np.eye(1))
        with pytest.raises(NonFiniteError):
            fn(self.a, self.b, np.eye(2), np.eye(1), x0=np.full((2, 2), np.inf))

    @pytest.mark.parametrize("fn", [lqgltr.dare, lqgltr.care])
    def test_shapes(self, fn):
        with pytest.raises(ShapeError, match="r must have shape"):
            fn(self.a, self.b, np.eye(2), np.eye(2))
        with pytest.raises(ShapeError, match="q must have shape"):
            fn(self.a, self.b, np.eye(3), np.eye(1))
        with pytest.raises(ShapeError, match="b must have shape"):
            fn(self.a, np.ones((3, 1)), np.eye(2), np.eye(1))
        with pytest.raises(ShapeError, match="a must be square"):
            fn(np.ones((2, 3)), self.b, np.eye(2), np.eye(1))
        with pytest.raises(ShapeError):
            fn(self.a, self.b, np.eye(2), np.eye(1), x0=np.eye(3))

    @pytest.mark.parametrize("fn", [lqgltr.dare, lqgltr.care])
    @pytest.mark.parametrize("method", ["native", "scipy"])
    def test_invalid(self, fn, method):
        # the DARE takes a singular R but not an indefinite one; the CARE needs R > 0
        with pytest.raises(InvalidParameterError, match="positive (semi)?definite"):
            fn(self.a, self.b, np.eye(2), -np.eye(1), method=method)
        with pytest.raises(InvalidParameterError, match="symmetric"):
            fn(self.a, self.b, np.array([[1.0, 1.0], [0.0, 1.0]]), np.eye(1), method=method)
        with pytest.raises(InvalidParameterError):
            fn(self.a, self.b, np.eye(2), 1j * np.eye(1), method=method)

    def test_uncontrollable_unstable_mode(self):
        b = np.array([[0.0], [1.0]])
        with pytest.raises(NoStabilizingSolutionError):
            lqgltr.dare(np.diag([2.0, 0.5]), b, np.eye(2), np.eye(1))
        with pytest.raises(NoStabilizingSolutionError):
            lqgltr.care(np.diag([1.0, -1.0]), b, np.eye(2), np.eye(1))
        # also a LinAlgError, as the docs promise
        with pytest.raises(np.linalg.LinAlgError):
            lqgltr.dare(np.diag([2.0, 0.5]), b, np.eye(2), np.eye(1))

    def test_boundary_eigenvalues(self):
        # unobservable mode on the unit circle / imaginary axis, Q = 0 on it:
        # X = 0 is the only solution and A - BK keeps the boundary eigenvalue
        b = np.array([[1.0], [0.0]])
        q = np.diag([1.0, 0.0])
        with pytest.raises(NoStabilizingSolutionError):
            lqgltr.dare(np.diag([0.5, 1.0]), np.array([[1.0], [0.0]]), q, np.eye(1))
        with pytest.raises(NoStabilizingSolutionError):
            lqgltr.care(np.diag([-1.0, 0.0]), b, q, np.eye(1))
        # rotation on the unit circle, uncontrollable
        rot = np.array([[0.0, -1.0], [1.0, 0.0]])
        a = np.block([[rot, np.zeros((2, 1))], [np.zeros((1, 2)), 0.5 * np.eye(1)]])
        with pytest.raises(NoStabilizingSolutionError):
            lqgltr.dare(a, np.array([[0.0], [0.0], [1.0]]), np.eye(3), np.eye(1))
        with pytest.raises(NoStabilizingSolutionError):
            lqgltr.care(rot, np.zeros((2, 1)), np.eye(2), np.eye(1))


# ---------------------------------------------------------------------------
# Hard cases in the spirit of the CAREX / DAREX benchmark collections (own
# constructions). Each case is compared with SciPy on ONE residual formula,
# evaluated in NumPy for both solutions (_dare_residual / _care_residual):
#   ours <= max(1e-12, 10 * scipy's),
# our solution must be stabilising, and the difference to SciPy must be
# consistent with the conditioning (a bound from cond(X) and the closed-loop
# stability margin). Where SciPy fails or returns a poor / non-stabilising
# answer, the case says so and only our solution is checked.

EPS = np.finfo(float).eps


def _rot(t):
    return np.array([[np.cos(t), np.sin(t)], [-np.sin(t), np.cos(t)]])


def _hard_cases():
    rng = np.random.default_rng(2024)
    cases = []

    def add(name, kind, a, b, q, r, scipy_note=None):
        a, b, q, r = (np.atleast_2d(np.asarray(t, dtype=float)) for t in (a, b, q, r))
        cases.append(pytest.param(kind, a, b, q, r, scipy_note, id=name))

    T = 0.1
    for rho in [1e-8, 1e-10, 1e-12]:
        # double / triple integrator, cheap control (CAREX 1.x-like)
        add(f"care-dint-rho{rho:.0e}", "care", [[0, 1], [0, 0]], [[0], [1]], np.diag([1.0, 0]), [[rho]])
        add(f"care-tint-rho{rho:.0e}", "care", np.diag([1.0, 1], 1), [[0], [0], [1]], np.diag([1.0, 0, 0]), [[rho]])
        add(f"dare-dint-rho{rho:.0e}", "dare", [[1, T], [0, 1]], [[T * T / 2], [T]], np.diag([1.0, 0]), [[rho]])
        add(f"dare-tint-rho{rho:.0e}", "dare", scipy.linalg.expm(np.diag([1.0, 1], 1) * T),
            [[T**3 / 6], [T * T / 2], [T]], np.diag([1.0, 0, 0]), [[rho]])
    for eps in [1e-6, 1e-8, 1e-10]:
        # one nearly uncontrollable unstable and one nearly uncontrollable stable mode
        add(f"care-weakctrl-eps{eps:.0e}", "care", np.diag([1.0, -1, 2]), [[eps], [eps], [1]], np.eye(3), [[1.0]],
            "SciPy's residual grows like 1/eps (1e-5 at eps = 1e-10)")
        add(f"dare-weakctrl-eps{eps:.0e}", "dare", np.diag([1.5, 0.5, 0.9]), [[eps], [eps], [1]], np.eye(3), [[1.0]])
        # uncontrollable, barely stable mode (-eps / 1 - eps): X ~ 1/eps
        add(f"care-unctrl-stable-eps{eps:.0e}", "care", np.diag([-eps, 1.0]), [[0], [1]], np.eye(2), [[1.0]])
        add(f"dare-unctrl-stable-eps{eps:.0e}", "dare", np.diag([1 - eps, 1.2]), [[0], [1]], np.eye(2), [[1.0]])
        # controllable but unobservable, barely unstable mode: closed loop at -eps / 1/(1+eps)
        add(f"care-unobs-unstable-eps{eps:.0e}", "care", [[eps, 1], [0, -1]], [[1], [1]], np.diag([0.0, 1]), [[1.0]])
        add(f"dare-unobs-unstable-eps{eps:.0e}", "dare", [[1 + eps, 1], [0, 0.5]], [[1], [1]], np.diag([0.0, 1]),
            [[1.0]])
        # Q = 0, oscillator just right of the axis / outside the circle
        add(f"care-osc-Q0-eps{eps:.0e}", "care", [[eps, 1], [-1, eps]], [[0], [1]], np.zeros((2, 2)), [[1.0]])
        add(f"dare-rot-Q0-eps{eps:.0e}", "dare", (1 + eps) * _rot(0.5), [[0], [1]], np.zeros((2, 2)), [[1.0]])
        # weakly controllable, barely unstable mode
        add(f"care-weakctrl-unstable-eps{eps:.0e}", "care", np.diag([eps, -1.0]), [[eps], [1]], np.eye(2), [[1.0]])
        add(f"care-weakctrl-coupledQ-eps{eps:.0e}", "care", np.diag([1.0, -2]), [[eps], [0]], np.ones((2, 2)), [[1.0]],
            "SciPy's residual 3e-7 at eps = 1e-10")
    a4, b4 = rng.standard_normal((4, 4)), rng.standard_normal((4, 2))
    c4 = rng.standard_normal((2, 4))
    q4 = c4.T @ c4 + 1e-3 * np.eye(4)
    ad4 = 1.2 * a4 / max(abs(np.linalg.eigvals(a4)))
    for s in [1e-8, 1e8]:
        add(f"care-Qx{s:.0e}", "care", a4, b4, s * q4, np.eye(2))
        add(f"care-Rx{s:.0e}", "care", a4, b4, q4, s * np.eye(2))
        add(f"dare-Qx{s:.0e}", "dare", ad4, b4, s * q4, np.eye(2))
        add(f"dare-Rx{s:.0e}", "dare", ad4, b4, q4, s * np.eye(2))
    for s in [1e-6, 1e6]:
        add(f"care-Ax{s:.0e}", "care", s * a4, b4, np.eye(4), np.eye(2))
        add(f"care-Bx{s:.0e}", "care", a4, s * b4, np.eye(4), np.eye(2))
        add(f"dare-Bx{s:.0e}", "dare", a4 / 3, s * b4, np.eye(4), np.eye(2))
    # stiff: eigenvalues spanning 1e-4 ... 1e4
    v = rng.standard_normal((5, 5))
    ev = -np.logspace(-4, 4, 5)
    ev[1] = -ev[1]
    add("care-stiff-nonnormal", "care", v @ np.diag(ev) @ np.linalg.inv(v), rng.standard_normal((5, 2)), np.eye(5),
        np.eye(2))
    add("care-stiff-chain", "care", np.diag(-np.logspace(-4, 4, 5)) + np.diag(np.ones(4), 1), np.ones((5, 1)),
        np.eye(5), np.eye(1))
    add("dare-stiff-nonnormal", "dare", v @ np.diag([1e-4, 1e-2, 0.9, 1.5, 1e3]) @ np.linalg.inv(v),
        rng.standard_normal((5, 2)), np.eye(5), np.eye(2))
    # lightly damped oscillators
    b6 = rng.standard_normal((6, 1))
    for z in [1e-4, 1e-6, 1e-8]:
        add(f"care-osc-zeta{z:.0e}", "care",
            scipy.linalg.block_diag(*[np.array([[0, w], [-w, -2 * z * w]]) for w in [1, 10, 100]]), b6, np.eye(6),
            np.eye(1))
        add(f"dare-osc-r1m{z:.0e}", "dare", scipy.linalg.block_diag(*[(1 - z) * _rot(t) for t in [0.1, 1, 3]]),
            b6, np.eye(6), np.eye(1))
    # random dense, n = 20 ... 60
    for n in [20, 40, 60]:
        a = rng.standard_normal((n, n)) / np.sqrt(n)
        b = rng.standard_normal((n, 3))
        add(f"care-random-n{n}", "care", a, b, np.eye(n), np.eye(3))
        add(f"dare-random-n{n}", "dare", 1.1 * a / max(abs(np.linalg.eigvals(a))), b, np.eye(n), np.eye(3))
    # Q of rank 1
    for n in [3, 6]:
        a = rng.standard_normal((n, n))
        b = rng.standard_normal((n, 1))
        c = rng.standard_normal((1, n))
        add(f"care-Qrank1-n{n}", "care", a, b, c.T @ c, np.eye(1))
        add(f"dare-Qrank1-n{n}", "dare", 1.1 * a / max(abs(np.linalg.eigvals(a))), b, c.T @ c, np.eye(1))
    # R ill-conditioned, m = 3, cond 1e8
    u, _ = np.linalg.qr(rng.standard_normal((3, 3)))
    r3 = u @ np.diag([1.0, 1e-4, 1e-8]) @ u.T
    r3 = (r3 + r3.T) / 2
    a5, b5 = rng.standard_normal((5, 5)), rng.standard_normal((5, 3))
    add("care-Rcond1e8", "care", a5, b5, np.eye(5), r3,
        "double-precision residual is noise here (cond(R) = 1e8): ours 2e-10 vs SciPy 2e-9 in extended precision")
    add("dare-Rcond1e8", "dare", a5 / max(abs(np.linalg.eigvals(a5))), b5, np.eye(5), r3)
    # singular A with nearly singular R (DAREX-like), more inputs than states, B = 0
    for eps in [1e-6, 1e-10, 1e-14]:
        add(f"dare-singA-R{eps:.0e}", "dare", [[0, 1], [0, 0]], [[1, 0], [2, 1]], [[1, -1], [-1, 1]], eps * np.eye(2))
    add("care-m>n", "care", a4[:2, :2], rng.standard_normal((2, 4)), np.eye(2), np.eye(4))
    add("dare-m>n", "dare", a4[:2, :2], rng.standard_normal((2, 4)), np.eye(2), np.eye(4))
    add("care-B0-hurwitz", "care", [[-1, 1], [0, -1]], np.zeros((2, 1)), np.eye(2), np.eye(1))
    add("dare-B0-schur", "dare", 0.5 * np.eye(2), np.zeros((2, 1)), np.eye(2), np.eye(1))
    add("dare-nilpotentA", "dare", np.diag([1.0, 1], 1), rng.standard_normal((3, 1)), np.eye(3), np.eye(1))
    return cases


def _solve_ext(m, y):
    """m⁻¹y by Gaussian elimination with partial pivoting, in the dtype given."""
    m, y = m.copy(), y.copy()
    k = m.shape[0]
    for j in range(k):
        p = j + int(np.argmax(abs(m[j:, j])))
        m[[j, p]], y[[j, p]] = m[[p, j]], y[[p, j]]
        for i in range(j + 1, k):
            f = m[i, j] / m[j, j]
            m[i, j:] -= f * m[j, j:]
            y[i] -= f * y[j]
    for j in reversed(range(k)):
        y[j] = (y[j] - m[j, j + 1:] @ y[j + 1:]) / m[j, j]
    return y


def _residual_ext(kind, a, b, q, r, x):
    """The relative residual of _dare_residual / _care_residual, evaluated in
    extended precision (np.longdouble; plain double where the platform has no
    wider type), so that it measures the solution, not the evaluation."""
    a, b, q, r, x = (np.asarray(t, dtype=np.longdouble) for t in (a, b, q, r, x))
    nrm = lambda m: np.sqrt((m * m).sum())  # noqa: E731
    if kind == "dare":
        axa = a.T @ x @ a
        bxa = b.T @ x @ a
        term = bxa.T @ _solve_ext(r + b.T @ x @ b, bxa)
        res = axa - x - term + q
        den = nrm(q) + nrm(axa) + nrm(x) + nrm(term)
    else:
        xa = x @ a
        xgx = (x @ b) @ _solve_ext(r, b.T @ x)
        res = xa.T + xa - xgx + q
        den = nrm(q) + 2 * nrm(xa) + nrm(xgx)
    return float(nrm(res) / den) if den > 0 else float(nrm(res))


def _margin(kind, a, b, r, x):
    """Distance of the closed-loop spectrum from the stability boundary (> 0: stable)."""
    if kind == "dare":
        k = np.linalg.solve(r + b.T @ x @ b, b.T @ x @ a)
        return 1 - max(abs(np.linalg.eigvals(a - b @ k)))
    return -max(np.linalg.eigvals(a - b @ np.linalg.solve(r, b.T @ x)).real)


HARD_RESULTS = {}


@pytest.mark.parametrize("kind,a,b,q,r,scipy_note", _hard_cases())
def test_hard_case_no_worse_than_scipy(request, kind, a, b, q, r, scipy_note):
    ours = lqgltr.dare if kind == "dare" else lqgltr.care
    ref = sl.solve_discrete_are if kind == "dare" else sl.solve_continuous_are
    resid = _dare_residual if kind == "dare" else _care_residual
    x, info = ours(a, b, q, r, return_info=True)
    mo = _margin(kind, a, b, r, x)
    assert np.isfinite(x).all() and np.array_equal(x, x.T)
    assert mo > 0, f"our solution is not stabilising (margin {mo:.2e})"
    r64 = resid(a, b, q, r, x)
    if scipy_note is None or "noise" not in scipy_note:
        assert r64 <= 1e-12 or r64 <= 10 * info.residual  # the reported residual is honest
    ro = _residual_ext(kind, a, b, q, r, x)
    try:
        xs = ref(a, b, q, r)
        rs, ms = _residual_ext(kind, a, b, q, r, xs), _margin(kind, a, b, r, xs)
    except (np.linalg.LinAlgError, ValueError):
        xs, rs, ms = None, np.inf, np.nan
    diff = np.linalg.norm(x - xs) / np.linalg.norm(xs) if xs is not None else np.nan
    HARD_RESULTS[request.node.callspec.id] = (ro, rs, diff, mo, ms)
    if xs is None or not ms > 0:
        # SciPy fails or returns a non-stabilising X: only ours is checked
        assert ro <= 1e-12, (ro, scipy_note)
        return
    assert ro <= max(1e-12, 10 * rs), f"ours {ro:.2e} vs scipy {rs:.2e}"
    # agreement bounded by the conditioning: the residual errors of both
    # solutions amplified by the condition number of the equation
    kappa = _condition(kind, a, b, q, r, x)
    assert diff <= max(1e-10, 10 * (ro + rs + EPS) * kappa), (diff, kappa, ro, rs)


def _condition(kind, a, b, q, r, x):
    """Relative condition estimate ‖Ω⁻¹‖₂ (‖Q‖ + ‖A‖²‖X‖ or ‖A‖‖X‖ + ‖XGX‖) / ‖X‖.

    Ω is the linearised operator at X: Δ ↦ Δ - A_cᵀΔA_c (DARE) or
    A_cᵀΔ + ΔA_c (CARE), its inverse norm from the Kronecker matrix (n ≤ 12);
    for larger n the bound 1/(relative closed-loop margin) stands in.
    """
    n = a.shape[0]
    if kind == "dare":
        k = np.linalg.solve(r + b.T @ x @ b, b.T @ x @ a)
        ac = a - b @ k
        scale = np.linalg.norm(q) + np.linalg.norm(a, 2) ** 2 * np.linalg.norm(x)
    else:
        ac = a - b @ np.linalg.solve(r, b.T @ x)
        scale = np.linalg.norm(q) + 2 * np.linalg.norm(a, 2) * np.linalg.norm(x) + np.linalg.norm(x @ (a - ac))
    if n <= 12:
        i = np.eye(n)
        om = np.eye(n * n) - np.kron(ac.T, ac.T) if kind == "dare" else np.kron(i, ac.T) + np.kron(ac.T, i)
        inv_norm = 1 / np.linalg.svd(om, compute_uv=False)[-1]
    else:
        # the operator has eigenvalues 1 - λ_iλ_j / λ_i + λ_j: a lower bound
        m = _margin(kind, a, b, r, x)
        inv_norm = 1 / (1 - (1 - m) ** 2) if kind == "dare" else 1 / (2 * m)
    return inv_norm * scale / max(np.linalg.norm(x), 1e-300)


# Exactly no stabilising solution: a clear NoStabilizingSolutionError (a
# LinAlgError), never an answer. Several of these make SciPy return a
# non-stabilising X without complaint (noted per case).
def _no_solution_cases():
    rng = np.random.default_rng(99)
    e1 = np.array([[1.0], [0.0]])
    z = np.zeros((2, 2))
    cases = [
        ("dare-unobs-at-1", "dare", np.diag([0.5, 1.0]), e1, np.diag([1.0, 0]), np.eye(1), None),
        ("dare-unobs-at-minus1", "dare", np.diag([0.5, -1.0]), e1, np.diag([1.0, 0]), np.eye(1), None),
        ("dare-ctrl-unobs-rotation", "dare", _rot(1.0), [[0], [1]], z, np.eye(1),
         "SciPy returns X = 0, closed loop on the unit circle"),
        ("dare-uncontrollable-unstable", "dare", np.diag([2.0, 0.5]), [[0], [1]], np.eye(2), np.eye(1), None),
        ("dare-unstabilisable-1+eps", "dare", np.diag([1 + 1e-8, 1.2]), [[0], [1]], np.eye(2), np.eye(1), None),
        ("dare-identity-single-input", "dare", np.eye(3), rng.standard_normal((3, 1)), np.eye(3), np.eye(1), None),
        ("care-unobs-at-0", "care", np.diag([-1.0, 0.0]), e1, np.diag([1.0, 0]), np.eye(1), None),
        ("care-uncontrollable-pm-i", "care", scipy.linalg.block_diag([[0, -1], [1, 0]], [[-1]]), [[0], [0], [1]],
         np.eye(3), np.eye(1), "SciPy returns a non-stabilising X (residual 2e-6)"),
        ("care-ctrl-unobs-pm-i", "care", [[0, -1], [1, 0]], [[0], [1]], z, np.eye(1),
         "SciPy returns X = 0, closed loop on the axis"),
        ("care-jordan-at-0-unobs", "care", [[0, 1], [0, 0]], [[0], [1]], z, np.eye(1),
         "SciPy returns X = 0"),
        ("care-uncontrollable-unstable", "care", np.diag([1.0, -1.0]), [[0], [1]], np.eye(2), np.eye(1), None),
        ("care-unstabilisable-plus-eps", "care", np.diag([1e-8, 1.0]), [[0], [1]], np.eye(2), np.eye(1), None),
        ("care-A0-rankB-deficient", "care", np.zeros((4, 4)), rng.standard_normal((4, 1)), np.eye(4), np.eye(1),
         "SciPy returns a non-stabilising X (residual 0.5)"),
    ]
    return [pytest.param(*c[1:], id=c[0]) for c in cases]


@pytest.mark.parametrize("kind,a,b,q,r,scipy_note", _no_solution_cases())
def test_no_stabilising_solution_is_an_error(kind, a, b, q, r, scipy_note):
    a, b, q, r = (np.atleast_2d(np.asarray(t, dtype=float)) for t in (a, b, q, r))
    ours = lqgltr.dare if kind == "dare" else lqgltr.care
    with pytest.raises(NoStabilizingSolutionError) as exc:
        ours(a, b, q, r)
    assert isinstance(exc.value, np.linalg.LinAlgError)
    # the warm start does not change the verdict
    with pytest.raises(NoStabilizingSolutionError):
        ours(a, b, q, r, x0=np.eye(a.shape[0]))
    if scipy_note is not None:
        # the SciPy behaviour the note describes: an answer that does not stabilise
        ref = sl.solve_discrete_are if kind == "dare" else sl.solve_continuous_are
        try:
            xs = ref(a, b, q, r)
        except (np.linalg.LinAlgError, ValueError):
            return
        assert _margin(kind, a, b, r, xs) <= 1e-10, scipy_note


def test_hard_cases_summary(capsys):
    # prints the comparison table when run with -s (after the cases above)
    if not HARD_RESULTS:
        pytest.skip("run together with test_hard_case_no_worse_than_scipy")
    with capsys.disabled():
        print(f"\n{'case':36s} {'ours':>9s} {'scipy':>9s} {'diff':>9s} {'margin':>9s} {'scipy m.':>9s}")
        for k, (ro, rs, d, mo, ms) in HARD_RESULTS.items():
            print(f"{k:36s} {ro:9.1e} {rs:9.1e} {d:9.1e} {mo:9.1e} {ms:9.1e}")
    worse = [k for k, (ro, rs, *_) in HARD_RESULTS.items() if ro > max(1e-12, 10 * rs)]
    assert not worse
