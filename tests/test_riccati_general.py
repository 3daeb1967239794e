"""The general Riccati equations: cross term, descriptor, singular R, method="scipy" checks, the peers'
failures as regression tests, the cross-term Kalman and LQ gains, the continuous
Kalman gain.  References: SciPy (``solve_*_are`` with ``s=``/``e=``), python-control
(``lqr``/``dlqr`` with ``N``, ``lqe``/``dlqe``), closed forms."""

from __future__ import annotations

import numpy as np
import pytest
import riccati_peers as rp
import scipy.linalg as sl

import lqgltr
from lqgltr.errors import (
    ConvergenceError,
    InvalidParameterError,
    NonFiniteError,
    NoStabilizingSolutionError,
    ShapeError,
)
from lqgltr.riccati import _dare_residual

control = pytest.importorskip("control")

FIXED = {c["name"]: c for c in rp.scipy_cases() + rp.mequations_fixed()}


def _solve(case, method="native"):
    fn = lqgltr.dare if case["kind"] == "dare" else lqgltr.care
    kw = {k: case[k] for k in ("s", "e") if case[k] is not None}
    return fn(case["a"], case["b"], case["q"], case["r"], method=method, return_info=True, **kw)


def _scipy(case):
    fn = sl.solve_discrete_are if case["kind"] == "dare" else sl.solve_continuous_are
    return fn(case["a"], case["b"], case["q"], case["r"], e=case["e"], s=case["s"])


def _random(rng, n, m, kind, *, s=True, e=False):
    a = rng.standard_normal((n, n)) * (0.5 if kind == "dare" else 1.0)
    b = rng.standard_normal((n, m))
    c = rng.standard_normal((n, n))
    q = c @ c.T + 0.1 * np.eye(n)
    r1 = rng.standard_normal((m, m))
    r = r1 @ r1.T + np.eye(m)
    ss = 0.1 * rng.standard_normal((n, m)) if s else None
    ee = np.eye(n) + 0.2 * rng.standard_normal((n, n)) if e else None
    return dict(kind=kind, a=a, b=b, q=q, r=r, s=ss, e=ee, x_ref=None)


@pytest.mark.parametrize("kind", ["dare", "care"])
@pytest.mark.parametrize("descriptor", [False, True])
def test_cross_term_and_descriptor_match_scipy(kind, descriptor):
    rng = np.random.default_rng(12 + descriptor)
    done = 0
    for n, m in ((2, 1), (3, 2), (5, 2), (8, 3)):
        for _ in range(6):
            case = _random(rng, n, m, kind, e=descriptor)
            try:
                xs = _scipy(case)
            except (np.linalg.LinAlgError, ValueError):
                continue
            _, margin, stab = rp.closed_loop(case, xs)
            if not stab or rp.relative_residual(case, xs) > 1e-10 or margin < 1e-6:
                continue  # not a well-posed reference
            x, info = _solve(case)
            assert rp.closed_loop(case, x)[2]
            assert rp.relative_residual(case, x) <= max(10 * rp.relative_residual(case, xs), 1e-13)
            assert np.linalg.norm(x - xs) <= 1e-8 * np.linalg.norm(xs)
            assert info.residual <= 1e-13
            done += 1
    assert done >= 8


def test_cross_term_equals_the_completed_square():
    # xᵀQx + 2xᵀSu + uᵀRu with u = v - R⁻¹Sᵀx: the DARE with (A - BR⁻¹Sᵀ, Q - SR⁻¹Sᵀ), no S
    rng = np.random.default_rng(3)
    case = _random(rng, 4, 2, "dare")
    a, b, q, r, s = (case[k] for k in "abqrs")
    x = lqgltr.dare(a, b, q, r, s=s)
    ri = np.linalg.inv(r)
    x2 = lqgltr.dare(a - b @ ri @ s.T, b, q - s @ ri @ s.T, r)
    np.testing.assert_allclose(x, x2, rtol=1e-10, atol=1e-12)
    xc = lqgltr.care(a, b, q, r, s=s)
    xc2 = lqgltr.care(a - b @ ri @ s.T, b, q - s @ ri @ s.T, r)
    np.testing.assert_allclose(xc, xc2, rtol=1e-10, atol=1e-12)


def test_descriptor_equals_the_transformed_equation():
    # Y = EᵀXE solves the equation with (E⁻¹A, E⁻¹B)
    rng = np.random.default_rng(4)
    case = _random(rng, 3, 1, "care", s=False, e=True)
    a, b, q, r, e = (case[k] for k in "abqre")
    x = lqgltr.care(a, b, q, r, e=e)
    y = lqgltr.care(np.linalg.solve(e, a), np.linalg.solve(e, b), q, r)
    np.testing.assert_allclose(e.T @ x @ e, y, rtol=1e-10, atol=1e-12)


@pytest.mark.parametrize("name", ["scipy:darex03", "scipy:darex04", "darex04-with-s",
                                  "scipy:dare-gh23336", "scipy:gdare-random-s1",
                                  "scipy:gcare-random-s1", "scipy:gdare-20170120"])
def test_singular_r_and_generalized_peer_cases(name):
    case = FIXED[name]
    xs = _scipy(case)
    x, _ = _solve(case)
    assert rp.closed_loop(case, x)[2]
    assert rp.relative_residual(case, x) <= max(10 * rp.relative_residual(case, xs), 1e-13)
    if case["x_ref"] is not None:
        np.testing.assert_allclose(x, case["x_ref"], atol=1e-12)


def test_r_zero_scalar_closed_form():
    # R = 0 (cheap control): a²x - x - a²x + q = 0, so x = q, dead-beat closed loop
    for a, b, q in ((2.0, 1.0, 3.0), (0.5, -2.0, 0.1), (-1.5, 0.3, 1.0)):
        x, info = lqgltr.dare([[a]], [[b]], [[q]], [[0.0]], return_info=True)
        assert x[0, 0] == pytest.approx(q, rel=1e-14)
        assert info.residual < 1e-15


def test_r_indefinite_refused_for_dare_and_care():
    for fn in (lqgltr.dare, lqgltr.care):
        with pytest.raises(InvalidParameterError):
            fn(np.eye(2), np.eye(2), np.eye(2), np.diag([1.0, -1.0]))
    with pytest.raises(InvalidParameterError, match="positive definite"):
        lqgltr.care([[1.0]], [[1.0]], [[1.0]], [[0.0]])


def test_singular_descriptor_and_shapes_refused():
    with pytest.raises(InvalidParameterError, match="singular"):
        lqgltr.dare(np.eye(2), np.ones((2, 1)), np.eye(2), 1.0, e=np.ones((2, 2)))
    with pytest.raises(ShapeError):
        lqgltr.dare(np.eye(2), np.ones((2, 1)), np.eye(2), 1.0, s=np.ones((2, 2)))
    with pytest.raises(ShapeError):
        lqgltr.care(np.eye(2), np.ones((2, 1)), np.eye(2), 1.0, e=np.eye(3))
    with pytest.raises(NonFiniteError):
        lqgltr.care(np.eye(2), np.ones((2, 1)), np.eye(2), 1.0, s=[np.nan, 0.0])


# ------------------------------------------------ failures once reproduced, as regression tests

# draws of MatrixEquations.jl's patterns on which the doubling solver diverged or
# stopped at a residual of 1e-10 ... 5e-9 where SciPy's was below 1e-13
_Q0_CASES = [("ared(A,B,R,0)", 20, 10, 10, 0), ("arec(A,G)", 5, 3, 1, 3), ("arec(A,B,R,0)", 5, 3, 1, 3),
             ("ared(A,B,R,0)", 5, 3, 1, 4), ("ared(A,B,R,0)", 20, 10, 10, 5), ("arec(A,G)", 20, 10, 10, 15),
             ("arec(A,G)", 20, 10, 10, 16), ("ared(A,B,R,0)", 20, 10, 10, 16), ("arec(A,G)", 20, 10, 10, 17),
             ("arec(A,G)", 20, 10, 10, 19)]


@pytest.mark.parametrize("pattern, n, p, m, seed", _Q0_CASES, ids=lambda v: str(v))
def test_q_zero_peer_draws_solve_as_well_as_scipy(pattern, n, p, m, seed):
    case = rp.mequations_case(pattern, n, p, m, seed)
    xs = _scipy(case)
    x, _ = _solve(case)
    assert rp.closed_loop(case, x)[2]
    assert rp.relative_residual(case, x) <= max(10 * rp.relative_residual(case, xs), 1e-13)


@pytest.mark.parametrize("name", ["scipy:carex12", "scipy:carex17", "me:petkov98-ex2-care"])
def test_method_scipy_refuses_a_wrong_answer(name):
    # SciPy returns these with relative residuals 3e-4, 1e-7, 3e-3
    case = FIXED[name]
    with pytest.raises((ConvergenceError, NoStabilizingSolutionError)):
        _solve(case, method="scipy")
    x, info = _solve(case)  # the native solver solves them
    assert info.residual < 1e-13
    if case["x_ref"] is not None:
        assert np.linalg.norm(x - case["x_ref"]) <= 1e-12 * np.linalg.norm(case["x_ref"])


def test_method_scipy_refuses_a_non_stabilising_answer():
    # A = [[0, -1], [1, 0]], Q = 0 on the uncontrolled... SciPy returns X = 0 (closed loop on the axis)
    with pytest.raises(NoStabilizingSolutionError):
        lqgltr.care([[0.0, -1.0], [1.0, 0.0]], [[0.0], [1.0]], np.zeros((2, 2)), 1.0, method="scipy")


def test_method_scipy_takes_s_and_e_and_checks_them():
    case = FIXED["scipy:gdare-random-s1"]
    x, info = _solve(case, method="scipy")
    assert info.residual < 1e-12 and rp.closed_loop(case, x)[2]


def test_carex14_both_solvers_are_within_the_conditioning():
    # closed-loop eigenvalues -5e-13 +- i: a 50-digit Newton solution (computed once with
    # mpmath from the native X) differs from native by 7.9e-4 and from SciPy by 4.7e-4;
    # here only: both answers solve the equation to roundoff and are stabilising
    case = FIXED["scipy:carex14"]
    x, info = _solve(case)
    assert info.residual < 1e-14 and rp.closed_loop(case, x)[2]


def test_carex11_boundary_is_not_returned_as_a_converged_solution():
    # Hamiltonian eigenvalues +-i (double): no stabilising solution
    case = FIXED["scipy:carex11"]
    try:
        x, _ = _solve(case)
    except NoStabilizingSolutionError:
        return
    _, margin, _ = rp.closed_loop(case, x)
    assert margin < 1e-7  # at best a boundary solution within sqrt(eps) of the axis


def test_overflowing_solution_says_overflow():
    # X ~ 1e400: the data are fine, the answer is not representable
    with pytest.raises(NoStabilizingSolutionError, match="overflow"):
        lqgltr.dare([[1e200]], 1, 1, 1)


def test_care_with_tiny_r_is_solved_by_scaling():
    # X = sqrt(q r) = 1e-160 for a = 0; for a = -1: x = r(a + sqrt(a² + q/r)) ~ sqrt(q r)
    for a in (0.0, -1.0, 1.0):
        x = lqgltr.care([[a]], 1, 1, 1e-320)
        exact = 1e-320 * a + np.sqrt(1e-320) * np.sqrt(1 + a * a * 1e-320)
        assert x[0, 0] == pytest.approx(exact, rel=1e-12)


# ------------------------------------------------ LQ and Kalman gains with cross terms


def test_lq_gain_cross_term_matches_python_control():
    rng = np.random.default_rng(5)
    for _ in range(5):
        n, m = 4, 2
        a = rng.standard_normal((n, n))
        b = rng.standard_normal((n, m))
        c = rng.standard_normal((1, n))
        q, r = np.eye(n), np.eye(m)
        nn = 0.1 * rng.standard_normal((n, m))
        k, x, _ = control.lqr(a, b, q, r, nn)
        g = lqgltr.lq_gain(a, b, c, 1.0, form="continuous", Q=q, N=nn)
        np.testing.assert_allclose(g.Kc, -k, atol=1e-10)
        np.testing.assert_allclose(g.X, x, atol=1e-10)
        k, x, _ = control.dlqr(a / 3, b, q, r, nn)
        g = lqgltr.lq_gain(a / 3, b, c, 1.0, form="shift", Q=q, N=nn)
        np.testing.assert_allclose(g.Kc, -k, atol=1e-10)
        # the delta form gives the shift form's gain
        ts = 0.5
        # (the delta DARE scales Q, R and N by Ts)
        gd = lqgltr.lq_gain((a / 3 - np.eye(n)) / ts, b / ts, c, 1.0 / ts, form="delta", Ts=ts, Q=q / ts, N=nn / ts)
        np.testing.assert_allclose(gd.Kc, -k, atol=1e-9)


def test_kalman_cross_covariance_matches_scipy_and_closed_forms():
    rng = np.random.default_rng(6)
    n, p = 3, 2
    f = 0.5 * rng.standard_normal((n, n))
    h = rng.standard_normal((p, n))
    sw, sv = np.eye(n), np.eye(p)
    swv = 0.2 * rng.standard_normal((n, p))
    g = lqgltr.kalman_gains(f, h, sw, sv, Swv=swv)
    p_ref = sl.solve_discrete_are(f.T, h.T, sw, sv, s=swv)
    np.testing.assert_allclose(g.P, p_ref, rtol=1e-10)
    s_ref = h @ p_ref @ h.T + sv
    np.testing.assert_allclose(g.S, s_ref, rtol=1e-10)
    np.testing.assert_allclose(g.Kp, (f @ p_ref @ h.T + swv) @ np.linalg.inv(s_ref), rtol=1e-9)
    np.testing.assert_allclose(g.Kf, p_ref @ h.T @ np.linalg.inv(s_ref), rtol=1e-9)
    np.testing.assert_allclose(g.Kp, f @ g.Kf + swv @ np.linalg.inv(g.S), atol=1e-12)
    # without a cross term: python-control's dlqe
    l_ref, p_ref, _ = control.dlqe(f, np.eye(n), h, sw, sv)
    g0 = lqgltr.kalman_gains(f, h, sw, sv)
    np.testing.assert_allclose(g0.Kp, l_ref, atol=1e-12)
    g00 = lqgltr.kalman_gains(f, h, sw, sv, Swv=np.zeros((n, p)))
    np.testing.assert_allclose(g00.Kp, g0.Kp, atol=1e-12)


def test_continuous_kalman_gain_matches_python_control_and_the_paper():
    rng = np.random.default_rng(7)
    n, p = 4, 2
    a = rng.standard_normal((n, n))
    c = rng.standard_normal((p, n))
    w, v = np.eye(n), 2.0 * np.eye(p)
    l_ref, p_ref, _ = control.lqe(a, np.eye(n), c, w, v)
    g = lqgltr.kalman_gains_continuous(a, c, w, v)
    np.testing.assert_allclose(g.Kf, l_ref, atol=1e-10)
    np.testing.assert_allclose(g.P, p_ref, atol=1e-10)
    # cross intensity: SciPy's CARE with s=
    nn = 0.1 * rng.standard_normal((n, p))
    gn = lqgltr.kalman_gains_continuous(a, c, w, v, N=nn)
    p_ref = sl.solve_continuous_are(a.T, c.T, w, v, s=nn)
    np.testing.assert_allclose(gn.P, p_ref, rtol=1e-10)
    np.testing.assert_allclose(gn.Kf, (p_ref @ c.T + nn) @ np.linalg.inv(v), rtol=1e-9)
    # the paper's (35)-(36) is the case V = mu I
    fg = lqgltr.continuous_filter_gain(a, c, W=w, mu=2.0)
    np.testing.assert_allclose(fg.Kf, g.Kf, atol=1e-12)


def test_kalman_gains_tiny_ts_is_an_error_not_inf():
    f, h = np.array([[0.5]]), np.array([[1.0]])
    with pytest.raises(NonFiniteError, match="Ts"), np.errstate(over="ignore"):
        lqgltr.kalman_gains(f, h, [[1.0]], [[1.0]], Ts=5e-324)


# ------------------------------------------------ found by the property tests (rust/src/proptests.rs)


def test_care_numerically_singular_r_is_refused_as_scipy_does():
    # κ(R) = 1.5e20: R⁻¹, and so X, are not determined in float64; an X used to be returned
    # with a certified residual of 2e-14 whose exact residual (mpmath) was 2e-6
    a, b, q = [[-1.1743285224849727]], [[-2.833007575033177, 0.0]], [[0.0]]
    r = np.array([[3.3897651898771213, -184113.1497171594], [-184113.1497171594, 10000000000.27685]])
    s = [[0.0, -0.850677524748233]]
    with pytest.raises(ValueError, match="numerically singular"):
        sl.solve_continuous_are(a, b, q, r, s=np.array(s))
    for kw in ({"s": s}, {}, {"method": "scipy"}):
        with pytest.raises(InvalidParameterError, match="numerically singular"):
            lqgltr.care(a, b, q, r, **kw)
    lqgltr.care(a, b, [[1.0]], np.diag([1.0, 1e-10]))  # ill-conditioned but nonsingular: solved


def test_dare_whose_residual_float64_cannot_evaluate_is_refused():
    # a cross term of 7e8: κ(R + BᵀXB) = 1.4e15 at the answer; Newton's own residual was
    # 8e-17, NumPy's 9e-4 (SciPy's X: 9e-4 as well)
    a, b, q = np.zeros((1, 1)), np.array([[-0.03292066157510513, 0.4982923130559952]]), np.zeros((1, 1))
    r = np.array([[8.393074453022935, 9.028829776961341], [9.028829776961341, 12.101946052789444]])
    s = np.array([[-712377487.9082817, 1.0868752948954463]])
    xs = sl.solve_discrete_are(a, b, q, r, s=s)
    assert _dare_residual(a, b, q, r, xs, s) > 1e-8
    with pytest.raises(ConvergenceError, match="ill-conditioned"):
        lqgltr.dare(a, b, q, r, s=s)


# --------------------------------------------------------------------------------------
# a nearly singular E: the reported residual is never below what float64 can evaluate
# --------------------------------------------------------------------------------------


def _exact_care_residual(A, B, Q, R, E, X):
    """The relative residual of the float64 X, evaluated in 50 digits (mpmath)."""
    import mpmath as mp

    with mp.workdps(50):
        M = lambda a: mp.matrix(np.asarray(a, dtype=float).tolist())  # noqa: E731
        Xm, Em, Am, Bm, Qm, Rm = M(X), M(E), M(A), M(B), M(Q), M(R)
        exa = Em.T * Xm * Am
        w = Bm.T * Xm * Em
        xgx = w.T * mp.inverse(Rm) * w
        res = exa.T + exa - xgx + Qm
        den = mp.mnorm(Qm, "f") + 2 * mp.mnorm(exa, "f") + mp.mnorm(xgx, "f")
        return float(mp.mnorm(res, "f") / den)


@pytest.mark.parametrize("delta", [1e-12, 1e-10, 1e-8, 1e-6, 1e-3, 1.0])
def test_care_with_a_nearly_singular_e_reports_an_honest_residual_or_refuses(delta):
    A = np.array([[0.0, 1.0], [0.0, 0.0]])  # double integrator
    B = np.array([[0.0], [1.0]])
    Q, R = np.eye(2), np.eye(1)
    E = np.array([[1.0, 2.0], [2.0, 4.0 + delta]])
    try:
        X, info = lqgltr.care(A, B, Q, R, e=E, return_info=True)
    except lqgltr.ConvergenceError:
        assert delta <= 1e-10  # refused only where float64 cannot certify 1e-6
        return
    exact = _exact_care_residual(A, B, Q, R, E, X)
    # the reported residual bounds the exact one; it is no longer 0 for a wrong X
    assert info.residual > 0.0
    assert exact <= info.residual
    assert info.residual <= 1e-6
