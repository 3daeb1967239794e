"""Tests of the model classes (lti, armax) against the paper's numbers, closed forms and scipy/numpy."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg
import scipy.signal as sig
from numpy.polynomial import Polynomial

from lqgltr import (
    ARMAX,
    DiscreteStateSpace,
    InvalidParameterError,
    NonFiniteError,
    ShapeError,
    StateSpace,
    delta_to_shift,
    shift_to_delta,
    zoh,
)

PLANT_NUM, PLANT_DEN = [1.0, 5.0], np.polymul(np.polymul([1, 1], [1, 2]), [1, 3])
NOMINAL_NUM, NOMINAL_DEN = [-1.0, 1.0], np.polymul([1, 1], [1, 2])


def assert_printed(value, printed):
    """``value`` rounds to ``printed`` at the number of decimals the paper printed."""
    for v, p in zip(np.atleast_1d(value), printed):
        decimals = len(p.split(".")[1])
        assert abs(v - float(p)) <= 0.5 * 10.0**-decimals + 1e-15, (v, p)


def random_stable(rng, n, m, p, radius=0.9):
    A = rng.standard_normal((n, n))
    A *= radius / max(abs(np.linalg.eigvals(A)))
    return A, rng.standard_normal((n, m)), rng.standard_normal((p, n)), rng.standard_normal((p, m))


def freqresp_reference(A, B, C, D, points):
    """Plain loop: C (λI - A)^-1 B + D."""
    n = A.shape[0]
    return np.array([C @ np.linalg.inv(lam * np.eye(n) - A) @ B + D for lam in points])


def assert_same_roots(x, y, atol):
    """Same multiset of complex numbers (greedy nearest matching; order-free)."""
    x = list(np.atleast_1d(np.asarray(x, dtype=complex)))
    y = list(np.atleast_1d(np.asarray(y, dtype=complex)))
    assert len(x) == len(y), (x, y)
    for v in x:
        d = [abs(v - w) for w in y]
        k = int(np.argmin(d))
        assert d[k] <= atol, (v, y)
        y.pop(k)


# ---------------------------------------------------------------------------
# the paper's example, section 7, eq. (41)
# ---------------------------------------------------------------------------


def test_zoh_of_paper_plant_reproduces_eq41():
    m = ARMAX.from_continuous(PLANT_NUM, PLANT_DEN, Ts=0.5)
    assert (m.na, m.nb, m.nc) == (3, 3, 0)
    assert_printed(m.b, ["0.097714", "0.06925", "-0.005945"])
    assert_printed(m.a, ["-1.19754", "0.44055", "-0.04979"])
    # the printed rounding in the first fraction of (41)
    assert_printed(m.a, ["-1.198", "0.4406", "-0.04979"])
    # independent closed form: the poles map to exp(p Ts)
    expected_a = np.poly(np.exp(-0.5 * np.array([1.0, 2.0, 3.0])))[1:]
    np.testing.assert_allclose(m.a, expected_a, rtol=0, atol=1e-14)
    assert m.sigma2 == 0.1 and m.Ts == 0.5


def test_zoh_of_nominal_part_and_remainder_reproduce_eq41_fractions():
    nom = ARMAX.from_continuous(NOMINAL_NUM, NOMINAL_DEN, Ts=0.5)
    assert_printed(nom.b, ["-0.1612", "0.2856"])
    assert_printed(nom.a, ["-0.9744", "0.223"])
    rest = ARMAX.from_continuous([1.0], [1.0, 3.0], Ts=0.5)
    assert_printed(rest.b, ["0.259"])
    assert_printed(rest.a, ["-0.223"])
    # ZOH is linear: the two fractions add up to the full plant (41)
    full = ARMAX.from_continuous(PLANT_NUM, PLANT_DEN, Ts=0.5)
    w = np.linspace(0.01, np.pi / 0.5, 40)
    np.testing.assert_allclose(
        nom.freqresp(w) + rest.freqresp(w), full.freqresp(w), rtol=1e-12, atol=1e-14
    )


def test_paper_nominal_state_space_zoh_matches_transfer_function_route():
    # A, B, C printed under (41)
    nominal = StateSpace([[-3.0, 1.0], [-2.0, 0.0]], [[-1.0], [1.0]], [[1.0, 0.0]])
    d = nominal.to_discrete(0.5)
    nom = ARMAX.from_continuous(NOMINAL_NUM, NOMINAL_DEN, Ts=0.5)
    w = np.linspace(0.05, 6.0, 30)
    np.testing.assert_allclose(d.freqresp(w), nom.freqresp(w), rtol=1e-12)
    np.testing.assert_allclose(nominal.zeros(), [1.0], atol=1e-12)
    assert not nominal.is_minimum_phase()
    assert nominal.is_stable()


def test_minimum_phase_flags_of_plant_and_nominal_part():
    full = ARMAX.from_continuous(PLANT_NUM, PLANT_DEN, Ts=0.5)
    z = np.sort(full.zeros())
    np.testing.assert_allclose(z, [-0.786, 0.077], atol=5e-4)
    # independent: roots of the numerator polynomial b1 q^2 + b2 q + b3
    np.testing.assert_allclose(z, np.sort(np.roots(full.b)), atol=1e-12)
    assert full.is_minimum_phase() and full.is_stable()
    assert full.innovation_form().is_minimum_phase()
    assert full.innovation_form().to_delta().is_minimum_phase()
    nom = ARMAX.from_continuous(NOMINAL_NUM, NOMINAL_DEN, Ts=0.5)
    np.testing.assert_allclose(nom.zeros(), [1.77], atol=5e-3)
    assert not nom.is_minimum_phase()
    assert not nom.innovation_form().is_minimum_phase()
    assert not nom.innovation_form().to_delta().is_minimum_phase()
    assert nom.is_stable()
    # the continuous plant: zero at s = -5, minimum phase
    c = StateSpace.from_transfer_function(PLANT_NUM, PLANT_DEN)
    np.testing.assert_allclose(c.zeros(), [-5.0], atol=1e-10)
    assert c.is_minimum_phase()


def test_from_continuous_against_scipy_cont2discrete():
    rng = np.random.default_rng(1)
    for n in range(1, 6):
        den = np.poly(-rng.uniform(0.2, 3.0, n))
        num = rng.standard_normal(n)  # degree n-1: strictly proper
        Ts = rng.uniform(0.05, 1.0)
        m = ARMAX.from_continuous(num, den, Ts)
        numd, dend, _ = sig.cont2discrete((num, den), Ts, method="zoh")
        numd = np.atleast_1d(np.squeeze(numd)) / dend[0]
        dend = dend / dend[0]
        np.testing.assert_allclose(m.a, dend[1:], rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(m.b, numd[-n:], rtol=1e-9, atol=1e-12)
        assert abs(numd[0]) < 1e-12  # no b0


def test_delta_parameters_tend_to_continuous_coefficients():
    # Ts -> 0: the delta model of the ZOH plant tends to the continuous one (section 4)
    m = ARMAX.from_continuous(PLANT_NUM, PLANT_DEN, Ts=1e-4)
    alpha, beta, _ = m.delta_parameters()
    np.testing.assert_allclose(alpha, [6.0, 11.0, 6.0], rtol=2e-3)
    np.testing.assert_allclose(beta, [0.0, 1.0, 5.0], atol=2e-3)


# ---------------------------------------------------------------------------
# ZOH and state space
# ---------------------------------------------------------------------------


def test_zoh_against_scipy_cont2discrete_mimo():
    rng = np.random.default_rng(2)
    A = rng.standard_normal((4, 4))
    B = rng.standard_normal((4, 2))
    C = rng.standard_normal((3, 4))
    D = rng.standard_normal((3, 2))
    F, G, H, Dd, dt = sig.cont2discrete((A, B, C, D), 0.3, method="zoh")
    d = StateSpace(A, B, C, D).to_discrete(0.3)
    np.testing.assert_allclose(d.F, F, rtol=1e-12, atol=1e-13)
    np.testing.assert_allclose(d.G, G, rtol=1e-12, atol=1e-13)
    np.testing.assert_array_equal(d.H, H)
    np.testing.assert_array_equal(d.D, Dd)
    assert d.Ts == 0.3 and d.form == "shift"
    Fz, Gz = zoh(A, B, 0.3)
    np.testing.assert_allclose(Fz, scipy.linalg.expm(0.3 * A), rtol=1e-12)
    dd = StateSpace(A, B, C, D).to_discrete(0.3, form="delta")
    np.testing.assert_allclose(dd.F, (F - np.eye(4)) / 0.3, rtol=1e-11, atol=1e-12)


def test_shift_delta_round_trip_random():
    rng = np.random.default_rng(3)
    for _ in range(20):
        n, m, p = rng.integers(1, 6, size=3)
        F, G, H, D = random_stable(rng, n, m, p)
        K = rng.standard_normal((n, p))
        Ts = rng.uniform(0.01, 2.0)
        s = DiscreteStateSpace(F, G, H, D, Ts=Ts, K=K)
        d = s.to_delta()
        assert d.form == "delta" and d.Ts == Ts
        # closed forms of (42), docs/conventions.md
        np.testing.assert_allclose(d.F, (F - np.eye(n)) / Ts, rtol=1e-15, atol=1e-15)
        np.testing.assert_allclose(d.G, G / Ts, rtol=1e-15)
        np.testing.assert_allclose(d.K, K / Ts, rtol=1e-15)
        np.testing.assert_array_equal(d.H, H)
        np.testing.assert_array_equal(d.D, D)
        back = d.to_shift()
        for x, y in [(back.F, F), (back.G, G), (back.K, K)]:
            np.testing.assert_allclose(x, y, rtol=0, atol=1e-12 * max(1.0, np.abs(y).max()))
        assert s.to_shift() is s and d.to_delta() is d


def test_delta_freqresp_equals_shift_freqresp():
    rng = np.random.default_rng(4)
    for Ts in (0.5, 0.01):
        F, G, H, D = random_stable(rng, 4, 2, 3)
        s = DiscreteStateSpace(F, G, H, D, Ts=Ts)
        d = s.to_delta()
        w = np.linspace(0.0, np.pi / Ts, 57)
        rs = s.freqresp(w)
        assert rs.shape == (57, 3, 2) and rs.dtype == complex
        np.testing.assert_allclose(d.freqresp(w), rs, rtol=1e-9, atol=1e-12)
        ref = freqresp_reference(F, G, H, D, np.exp(1j * w * Ts))
        np.testing.assert_allclose(rs, ref, rtol=1e-10, atol=1e-12)


def test_delta_poles_zeros_are_mapped_shift_ones():
    rng = np.random.default_rng(5)
    F, G, H, D = random_stable(rng, 5, 1, 1)
    D = np.zeros((1, 1))
    Ts = 0.2
    s = DiscreteStateSpace(F, G, H, D, Ts=Ts)
    d = s.to_delta()
    assert_same_roots(d.poles(), (s.poles() - 1) / Ts, atol=1e-10)
    assert_same_roots(d.zeros(), (s.zeros() - 1) / Ts, atol=1e-8)
    # SISO zeros against scipy's ss2tf numerator
    num, _ = sig.ss2tf(F, G, H, D)
    num = np.trim_zeros(num[0], "f")
    assert_same_roots(s.zeros(), np.roots(num), atol=1e-8)
    assert s.is_stable() and d.is_stable()
    assert s.is_minimum_phase() == bool(np.all(np.abs(np.roots(num)) < 1))
    assert d.is_minimum_phase() == s.is_minimum_phase()


def test_stability_region_boundaries():
    Ts = 0.5
    # pole at z = 1.2 → unstable in both forms; z = 0.9 stable
    for zpole, stable in [(1.2, False), (0.9, True), (-0.99, True), (-1.01, False)]:
        s = DiscreteStateSpace([[zpole]], [1.0], [1.0], Ts=Ts)
        assert s.is_stable() is stable
        assert s.to_delta().is_stable() is stable
    assert DiscreteStateSpace([[0.95]], [1.0], [1.0], Ts=Ts).is_stable(tol=0.1) is False
    assert StateSpace([[-0.1]], [1.0], [1.0]).is_stable()
    assert not StateSpace([[0.1]], [1.0], [1.0]).is_stable()
    assert not StateSpace([[0.0]], [1.0], [1.0]).is_stable()


def test_transmission_zeros_square_mimo():
    rng = np.random.default_rng(6)
    A, B, C, D = random_stable(rng, 5, 2, 2)
    # D invertible: zeros are eig(A - B D^-1 C), all n of them
    z = StateSpace(A, B, C, D).zeros()
    ref = np.linalg.eigvals(A - B @ np.linalg.solve(D, C))
    assert_same_roots(z, ref, atol=1e-9)
    # D = 0, CB invertible: n - m finite zeros, the non-zero eigenvalues of (I - B(CB)^-1 C)A
    z0 = StateSpace(A, B, C).zeros()
    assert z0.size == 3
    P = np.eye(5) - B @ np.linalg.solve(C @ B, C)
    ev = np.linalg.eigvals(P @ A)
    ev = ev[np.argsort(np.abs(ev))][2:]
    assert_same_roots(z0, ev, atol=1e-9)
    # each zero makes the Rosenbrock matrix singular
    for zz in z0:
        R = np.block([[zz * np.eye(5) - A, -B], [C, np.zeros((2, 2))]])
        s = np.linalg.svd(R, compute_uv=False)
        assert s[-1] < 1e-9 * s[0]


def test_zeros_high_relative_degree():
    # relative degree 3 and 2: no spurious finite zeros from the perturbed infinite ones
    c = StateSpace.from_transfer_function([2.0], np.poly([-1.0, -1.0, -1.0]))
    assert c.zeros().size == 0 and c.is_minimum_phase()
    c2 = StateSpace.from_transfer_function([1.0, 0.5], np.poly([-1.0, -2.0, -2.0, -3.0]))
    np.testing.assert_allclose(c2.zeros(), [-0.5], atol=1e-10)
    with pytest.raises(ShapeError, match="square"):
        StateSpace(np.eye(2), np.ones((2, 2)), np.ones((1, 2))).zeros()


def test_zeros_of_stiff_discrete_system_are_scale_invariant():
    # G(s) with poles spread over three decades, ZOH at Ts and the same system with time
    # scaled by 1000 (ZOH at Ts/1000): the discrete transfer functions differ only by a
    # gain, so the zeros must agree (the numerator coefficients span ~20 decades here)
    ref = None
    for scale in (1.0, 1e3):
        num = 7 * np.poly(-scale * np.array([5.0, 50.0]))
        den = np.poly(-scale * np.array([1.0, 10.0, 100.0, 1000.0, 2000.0, 3000.0]))
        d = StateSpace.from_transfer_function(num, den).to_discrete(0.01 / scale)
        z = d.zeros()
        assert z.size == 5 and np.all(np.isfinite(z))
        zd = d.to_delta().zeros() * d.Ts + 1.0
        assert_same_roots(zd, z, atol=1e-8)
        if ref is None:
            ref = z
        else:
            assert_same_roots(z, ref, atol=1e-8)
    # the well-conditioned zeros against scipy's ZOH numerator at a benign time scale
    num = 7 * np.poly(-1e-3 * np.array([5.0, 50.0]))
    den = np.poly(-1e-3 * np.array([1.0, 10.0, 100.0, 1000.0, 2000.0, 3000.0]))
    numd, _, _ = sig.cont2discrete((num, den), 10.0, method="zoh")
    rz = np.roots(np.trim_zeros(np.squeeze(numd), "f"))
    assert_same_roots(ref[np.abs(ref) > 1e-3], rz[np.abs(rz) > 1e-3], atol=1e-7)


def test_continuous_freqresp_against_scipy_and_loop():
    rng = np.random.default_rng(7)
    A, B, C, D = random_stable(rng, 4, 2, 3)
    A = A - 2 * np.eye(4)
    s = StateSpace(A, B, C, D)
    w = np.logspace(-2, 2, 31)
    np.testing.assert_allclose(
        s.freqresp(w), freqresp_reference(A, B, C, D, 1j * w), rtol=1e-10, atol=1e-12
    )
    num, den = PLANT_NUM, PLANT_DEN
    c = StateSpace.from_transfer_function(num, den)
    _, h = sig.freqresp((num, den), w)
    np.testing.assert_allclose(c.freqresp(w)[:, 0, 0], h, rtol=1e-12)
    # a proper (not strictly) transfer function gets D
    cp = StateSpace.from_transfer_function([2.0, 1.0, 3.0], [1.0, 3.0, 2.0])
    _, hp = sig.freqresp(([2.0, 1.0, 3.0], [1.0, 3.0, 2.0]), w)
    np.testing.assert_allclose(cp.freqresp(w)[:, 0, 0], hp, rtol=1e-12)
    assert cp.D[0, 0] == 2.0
    assert s.freqresp(1.0).shape == (1, 3, 2)


def test_discrete_freqresp_against_scipy_dfreqresp():
    m = ARMAX.from_continuous(PLANT_NUM, PLANT_DEN, Ts=0.5)
    num, den = m.transfer_function()
    w = np.linspace(0.0, np.pi, 25)  # rad/sample for scipy
    _, h = sig.dfreqresp((np.trim_zeros(num, "f"), den, 0.5), w)  # descending powers of z
    np.testing.assert_allclose(m.freqresp(w / 0.5)[:, 0, 0], h, rtol=1e-12)
    np.testing.assert_allclose(m.innovation_form().freqresp(w / 0.5)[:, 0, 0], h, rtol=1e-11)


def test_dimensions_and_vector_inputs():
    s = DiscreteStateSpace(np.eye(3) * 0.5, [1.0, 2.0, 3.0], [1.0, 0.0, 0.0], Ts=0.1)
    assert (s.nstates, s.ninputs, s.noutputs) == (3, 1, 1)
    assert s.shape == (1, 1)
    assert s.G.shape == (3, 1) and s.H.shape == (1, 3) and s.D.shape == (1, 1)
    assert s.K is None
    assert s.F.dtype == np.float64
    c = StateSpace(np.eye(2), np.ones((2, 3)), np.ones((4, 2)))
    assert (c.nstates, c.ninputs, c.noutputs) == (2, 3, 4) and c.D.shape == (4, 3)
    assert "n=2" in repr(c) and "delta" in repr(s.to_delta())


def test_arrays_are_readonly_copies():
    F = np.array([[0.5, 0.1], [0.0, 0.3]])
    s = DiscreteStateSpace(F, [[1.0], [0.0]], [[1.0, 0.0]], Ts=1.0)
    F[0, 0] = 99.0
    assert s.F[0, 0] == 0.5
    with pytest.raises(ValueError):
        s.F[0, 0] = 1.0
    a = np.array([0.1, 0.2])
    m = ARMAX(a, [1.0])
    a[0] = 5.0
    assert m.a[0] == 0.1
    with pytest.raises(ValueError):
        m.b[0] = 2.0
    s2 = DiscreteStateSpace(np.array([[1, 0], [0, 1]], dtype=np.int64), [1, 0], [0, 1], Ts=1)
    assert s2.F.dtype == np.float64


def test_continuous_approximation_and_innovation_model():
    m = ARMAX([-1.5, 0.7], [1.0, 0.5], [0.2, 0.1], Ts=0.1)
    d = m.delta_form()
    c = d.continuous_approximation()
    a1, a2 = m.a
    b1, b2 = m.b
    Ts = 0.1
    al1, al2 = (2 + a1) / Ts, (1 + a1 + a2) / Ts**2
    np.testing.assert_allclose(c.A, [[-al1, 1.0], [-al2, 0.0]], rtol=1e-13)
    np.testing.assert_allclose(c.B[:, 0], [b1 / Ts, (b1 + b2) / Ts**2], rtol=1e-13)
    np.testing.assert_array_equal(c.C, [[1.0, 0.0]])
    c1, c2 = m.c
    g1, g2 = (2 + c1) / Ts, (1 + c1 + c2) / Ts**2
    np.testing.assert_allclose(c.K[:, 0], [g1 - al1, g2 - al2], rtol=1e-12)
    cm = m.continuous_model()
    np.testing.assert_array_equal(cm.A, c.A)
    np.testing.assert_array_equal(cm.K, c.K)
    with pytest.raises(InvalidParameterError, match="innovation gain"):
        DiscreteStateSpace([[0.5]], [1.0], [1.0], Ts=1.0).innovation_model()


# ---------------------------------------------------------------------------
# delta parametrisation (42)
# ---------------------------------------------------------------------------


def test_eq42_closed_forms_n2():
    rng = np.random.default_rng(8)
    for _ in range(10):
        a1, a2, b1, b2 = rng.standard_normal(4)
        Ts = rng.uniform(0.05, 1.0)
        alpha, beta, gamma = shift_to_delta([a1, a2], [b1, b2], (), Ts)
        np.testing.assert_allclose(alpha, [(2 + a1) / Ts, (1 + a1 + a2) / Ts**2], rtol=1e-13)
        np.testing.assert_allclose(beta, [b1 / Ts, (b1 + b2) / Ts**2], rtol=1e-12, atol=1e-13)
        # C = 1 (ARX) → (1 + Ts γ)^2 / Ts^2
        np.testing.assert_allclose(gamma, [2 / Ts, 1 / Ts**2], rtol=1e-14)
        m = ARMAX([a1, a2], [b1, b2], Ts=Ts)
        np.testing.assert_allclose(m.delta_parameters()[0], alpha, rtol=0, atol=0)


def _direct_delta(coeffs_desc, n, Ts):
    """Coefficients of P(1 + Ts γ)/Ts^n by numpy polynomial composition, descending."""
    P = Polynomial(np.asarray(coeffs_desc, dtype=float)[::-1])
    Q = P(Polynomial([1.0, Ts])) / Ts**n
    out = np.zeros(n + 1)
    c = Q.coef[::-1]
    out[n + 1 - c.size:] = c
    return out


@pytest.mark.parametrize("n", [1, 2, 3, 4, 5])
def test_general_order_delta_against_polynomial_composition(n):
    rng = np.random.default_rng(10 + n)
    for _ in range(5):
        a = rng.uniform(-0.9, 0.9, n) / n
        b = rng.standard_normal(n)
        c = rng.uniform(-0.5, 0.5, n) / n
        Ts = rng.uniform(0.1, 1.0)
        alpha, beta, gamma = shift_to_delta(a, b, c, Ts)
        ra = _direct_delta(np.r_[1.0, a], n, Ts)
        rb = _direct_delta(np.r_[0.0, b], n, Ts)
        rc = _direct_delta(np.r_[1.0, c], n, Ts)
        assert ra[0] == pytest.approx(1.0) and abs(rb[0]) < 1e-12
        np.testing.assert_allclose(alpha, ra[1:], rtol=1e-11, atol=1e-11)
        np.testing.assert_allclose(beta, rb[1:], rtol=1e-11, atol=1e-11)
        np.testing.assert_allclose(gamma, rc[1:], rtol=1e-11, atol=1e-11)
        a2, b2, c2 = delta_to_shift(alpha, beta, gamma, Ts)
        np.testing.assert_allclose(a2, a, rtol=0, atol=1e-12)
        np.testing.assert_allclose(b2, b, rtol=0, atol=1e-12)
        np.testing.assert_allclose(c2, c, rtol=0, atol=1e-12)
        m = ARMAX.from_delta(alpha, beta, gamma, Ts=Ts)
        np.testing.assert_allclose(m.a, a, atol=1e-12)
        # the other direction first: random delta parameters
        al = rng.standard_normal(n)
        be = rng.standard_normal(n)
        aa, bb, cc = delta_to_shift(al, be, None, Ts)
        np.testing.assert_array_equal(cc, np.zeros(n))
        al2, be2, _ = shift_to_delta(aa, bb, (), Ts)
        np.testing.assert_allclose(al2, al, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(be2, be, rtol=1e-12, atol=1e-12)


def test_delta_padding_of_shorter_polynomials():
    # nb < na: b padded with zeros in the shift form before the substitution
    a, b = [-1.2, 0.5, -0.06], [0.3]
    alpha, beta, _ = shift_to_delta(a, b, (), 0.5)
    rb = _direct_delta([0.0, 0.3, 0.0, 0.0], 3, 0.5)
    np.testing.assert_allclose(beta, rb[1:], atol=1e-13)
    assert alpha.size == beta.size == 3


# ---------------------------------------------------------------------------
# innovation form (38)-(39)
# ---------------------------------------------------------------------------


def _random_armax(rng, na, nb, nc, Ts=0.3):
    a = np.poly(rng.uniform(-0.8, 0.8, na))[1:] if na else np.zeros(0)
    c = np.poly(rng.uniform(-0.7, 0.7, nc))[1:] if nc else np.zeros(0)
    return ARMAX(a, rng.standard_normal(nb), c, sigma2=0.2, Ts=Ts)


def test_innovation_form_structure():
    m = ARMAX([-1.2, 0.5, -0.06], [0.1, 0.2], [0.4], Ts=0.5)
    s = m.innovation_form()
    np.testing.assert_array_equal(s.F, [[1.2, 1, 0], [-0.5, 0, 1], [0.06, 0, 0]])
    np.testing.assert_array_equal(s.G[:, 0], [0.1, 0.2, 0.0])
    np.testing.assert_allclose(s.K[:, 0], [0.4 + 1.2, -0.5, 0.06], rtol=1e-15)
    np.testing.assert_array_equal(s.H, [[1.0, 0.0, 0.0]])
    np.testing.assert_array_equal(s.D, [[0.0]])
    assert s.form == "shift" and s.Ts == 0.5


@pytest.mark.parametrize("orders", [(2, 2, 0), (3, 1, 2), (1, 3, 1), (0, 2, 2), (4, 4, 4)])
def test_innovation_form_transfer_functions_equal_B_over_A_and_C_over_A(orders):
    rng = np.random.default_rng(sum(orders))
    m = _random_armax(rng, *orders)
    Ts = m.Ts
    w = np.linspace(0.0, np.pi / Ts, 33)
    zi = np.exp(-1j * w * Ts)

    def poly_qinv(coef0, coefs):  # coef0 + Σ coefs[k-1] q^-k
        return coef0 + sum(ck * zi ** (k + 1) for k, ck in enumerate(coefs))

    Aw = poly_qinv(1.0, m.a)
    Bw = poly_qinv(0.0, m.b)
    Cw = poly_qinv(1.0, m.c)
    s = m.innovation_form()
    np.testing.assert_allclose(s.freqresp(w)[:, 0, 0], Bw / Aw, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(
        s.innovation_model().freqresp(w)[:, 0, 0], Cw / Aw, rtol=1e-10, atol=1e-12
    )
    d = m.delta_form()
    np.testing.assert_allclose(d.freqresp(w)[:, 0, 0], Bw / Aw, rtol=1e-9, atol=1e-11)
    np.testing.assert_allclose(
        d.innovation_model().freqresp(w)[:, 0, 0], Cw / Aw, rtol=1e-9, atol=1e-11
    )
    np.testing.assert_allclose(m.freqresp(w)[:, 0, 0], Bw / Aw, rtol=1e-12, atol=1e-14)


@pytest.mark.parametrize("orders", [(2, 2, 0), (3, 2, 2), (1, 3, 1)])
def test_innovation_form_simulation_matches_lfilter(orders):
    rng = np.random.default_rng(100 + sum(orders))
    m = _random_armax(rng, *orders)
    T = 400
    u = rng.standard_normal(T)
    e = np.sqrt(m.sigma2) * rng.standard_normal(T)
    A, B, C = m.polynomials()
    y_ref = sig.lfilter(B, A, u) + sig.lfilter(C, A, e)
    s = m.innovation_form()
    F, g, kp, h = s.F, s.G[:, 0], s.K[:, 0], s.H[0]
    x = np.zeros(m.n)
    y = np.empty(T)
    for t in range(T):  # (38)-(39)
        y[t] = h @ x + e[t]
        x = F @ x + g * u[t] + kp * e[t]
    np.testing.assert_allclose(y, y_ref, rtol=1e-9, atol=1e-9)
    # the delta realisation, run as x[t+1] = x[t] + Ts δx[t]
    d = m.delta_form()
    Ad, bd, kd, hd, Ts = d.F, d.G[:, 0], d.K[:, 0], d.H[0], d.Ts
    x = np.zeros(m.n)
    yd = np.empty(T)
    for t in range(T):
        yd[t] = hd @ x + e[t]
        x = x + Ts * (Ad @ x + bd * u[t] + kd * e[t])
    np.testing.assert_allclose(yd, y_ref, rtol=1e-7, atol=1e-8)


def test_armax_poles_zeros_padding_and_polynomials():
    m = ARMAX([-0.5], [1.0, 0.4, 0.04])  # na = 1 < nb = 3: poles at 0 from padding
    np.testing.assert_allclose(np.sort(m.poles()), [0.0, 0.0, 0.5], atol=1e-12)
    np.testing.assert_allclose(m.zeros(), [-0.2, -0.2], atol=1e-7)
    A, B, C = m.polynomials()
    np.testing.assert_array_equal(A, [1.0, -0.5, 0.0, 0.0])
    np.testing.assert_array_equal(B, [0.0, 1.0, 0.4, 0.04])
    np.testing.assert_array_equal(C, [1.0, 0.0, 0.0, 0.0])
    assert m.polynomials(5)[0].size == 6
    num, den = m.transfer_function()
    np.testing.assert_array_equal(num, B)
    cn, cd = m.noise_transfer_function()
    np.testing.assert_array_equal(cn, C)
    assert ARMAX([], [0.0, 0.0]).zeros().size == 0
    assert not ARMAX([-1.5], [1.0]).is_stable()
    assert ARMAX([0.5], [1.0, 1.5]).is_minimum_phase() is False  # zero at -1.5


def test_from_polynomials():
    m = ARMAX.from_polynomials([1.0, -0.9, 0.2], [0.0, 0.5], [1.0, 0.3], sigma2=0.5, Ts=1.0)
    np.testing.assert_array_equal(m.a, [-0.9, 0.2])
    np.testing.assert_array_equal(m.b, [0.5])
    np.testing.assert_array_equal(m.c, [0.3])
    assert m.sigma2 == 0.5


# ---------------------------------------------------------------------------
# bad input
# ---------------------------------------------------------------------------


@pytest.mark.parametrize(
    "call, exc, match",
    [
        (lambda: StateSpace(np.ones((2, 3)), np.ones((2, 1)), np.ones((1, 2))), ShapeError, "square"),
        (lambda: StateSpace(np.zeros((0, 0)), np.ones((0, 1)), np.ones((1, 0))), ShapeError, "non-empty"),
        (lambda: StateSpace(np.eye(2), np.ones((3, 1)), np.ones((1, 2))), ShapeError, "B must"),
        (lambda: StateSpace(np.eye(2), np.ones((2, 1)), np.ones((1, 3))), ShapeError, "C must"),
        (lambda: StateSpace(np.eye(2), np.ones((2, 1)), np.ones((1, 2)), np.ones((2, 2))), ShapeError, "D must"),
        (lambda: StateSpace(np.eye(2), np.ones((2, 1)), np.ones((1, 2)), K=np.ones((3, 1))), ShapeError, "K"),
        (lambda: StateSpace([[np.nan]], [1.0], [1.0]), NonFiniteError, "A contains"),
        (lambda: StateSpace([[1.0]], [np.inf], [1.0]), NonFiniteError, "B contains"),
        (lambda: StateSpace([[1j]], [1.0], [1.0]), InvalidParameterError, "real"),
        (lambda: StateSpace([[1.0, 2.0], [3.0]], [1.0], [1.0]), ShapeError, "A"),
        (lambda: StateSpace("abc", [1.0], [1.0]), InvalidParameterError, "numeric"),
        (lambda: StateSpace(None, [1.0], [1.0]), InvalidParameterError, "None"),
        (lambda: DiscreteStateSpace([[0.5]], [1.0], [1.0], Ts=0.0), InvalidParameterError, "Ts must be > 0"),
        (lambda: DiscreteStateSpace([[0.5]], [1.0], [1.0], Ts=-1.0), InvalidParameterError, "Ts"),
        (lambda: DiscreteStateSpace([[0.5]], [1.0], [1.0], Ts=np.nan), NonFiniteError, "Ts"),
        (lambda: DiscreteStateSpace([[0.5]], [1.0], [1.0], Ts="1"), InvalidParameterError, "Ts"),
        (lambda: DiscreteStateSpace([[0.5]], [1.0], [1.0], Ts=True), InvalidParameterError, "Ts"),
        (lambda: DiscreteStateSpace([[0.5]], [1.0], [1.0], Ts=1.0, form="euler"), InvalidParameterError, "form"),
        (lambda: DiscreteStateSpace([[0.5]], [1.0], [1.0], Ts=1.0).to_form("z"), InvalidParameterError, "form"),
        (lambda: DiscreteStateSpace([[0.5]], [1.0], [1.0], Ts=1.0).freqresp(np.ones((2, 2))), ShapeError, "omega"),
        (lambda: DiscreteStateSpace([[0.5]], [1.0], [1.0], Ts=1.0).freqresp([np.nan]), NonFiniteError, "omega"),
        (lambda: DiscreteStateSpace([[0.5]], [1.0], [1.0], Ts=1.0).is_stable(tol=-1), InvalidParameterError, "tol"),
        (lambda: StateSpace([[1.0]], [1.0], [1.0]).evalfr([np.inf]), NonFiniteError, "finite"),
        (lambda: zoh(np.eye(2), np.ones((2, 1)), 0.0), InvalidParameterError, "Ts"),
        (lambda: ARMAX([0.5], []), ShapeError, "b must have at least one"),
        (lambda: ARMAX([0.5], [1.0], sigma2=-0.1), InvalidParameterError, "sigma2"),
        (lambda: ARMAX([0.5], [1.0], sigma2=np.inf), NonFiniteError, "sigma2"),
        (lambda: ARMAX([0.5], [1.0], Ts=0), InvalidParameterError, "Ts"),
        (lambda: ARMAX([np.nan], [1.0]), NonFiniteError, "a contains"),
        (lambda: ARMAX([[0.5, 0.1]], [1.0]), ShapeError, "1-D"),
        (lambda: ARMAX([0.5], [1.0]).freqresp([1.0]), InvalidParameterError, "Ts="),
        (lambda: ARMAX([0.5], [1.0]).innovation_form(), InvalidParameterError, "Ts="),
        (lambda: ARMAX([0.5], [1.0]).delta_parameters(), InvalidParameterError, "Ts="),
        (lambda: ARMAX([0.5], [1.0]).polynomials(0), InvalidParameterError, "n must"),
        (lambda: ARMAX.from_polynomials([2.0, 0.5], [0.0, 1.0]), InvalidParameterError, "A\\[0\\]"),
        (lambda: ARMAX.from_polynomials([1.0, 0.5], [0.3, 1.0]), InvalidParameterError, "B\\[0\\]"),
        (lambda: ARMAX.from_polynomials([1.0, 0.5], [0.0, 1.0], [0.5]), InvalidParameterError, "C\\[0\\]"),
        (lambda: ARMAX.from_continuous([1.0], [0.0, 1.0, 2.0], 0.5), InvalidParameterError, "den\\[0\\]"),
        (lambda: ARMAX.from_continuous([1.0, 2.0], [1.0, 2.0], 0.5), InvalidParameterError, "strictly proper"),
        (lambda: ARMAX.from_continuous([1.0, 2.0, 3.0], [1.0, 2.0], 0.5), InvalidParameterError, "proper"),
        (lambda: ARMAX.from_continuous([1.0], [1.0], 0.5), ShapeError, "degree"),
        (lambda: ARMAX.from_continuous([1.0], [1.0, 2.0], -0.5), InvalidParameterError, "Ts"),
        (lambda: ARMAX.from_continuous([], [1.0, 2.0], 0.5), ShapeError, "num"),
        (lambda: shift_to_delta([0.5], [1.0], (), None), InvalidParameterError, "Ts is required"),
        (lambda: shift_to_delta([0.5], [], (), 0.5), ShapeError, "b must"),
        (lambda: delta_to_shift([0.5, 0.1], [1.0], None, 0.5), ShapeError, "beta"),
        (lambda: delta_to_shift([0.5], [1.0], [1.0, 2.0], 0.5), ShapeError, "gamma"),
        (lambda: delta_to_shift([], [], None, 0.5), ShapeError, "alpha"),
        (lambda: delta_to_shift([0.5], [1.0], None, 0.0), InvalidParameterError, "Ts"),
    ],
)
def test_bad_input_raises_typed_errors(call, exc, match):
    with pytest.raises(exc, match=match):
        call()


def test_freqresp_at_a_pole_raises_singular():
    from lqgltr import SingularMatrixError

    integrator = StateSpace([[0.0]], [1.0], [1.0])
    with pytest.raises(SingularMatrixError, match="pole"):
        integrator.freqresp([0.0, 1.0])
    # 0-d arrays are accepted as scalars
    assert DiscreteStateSpace([[0.5]], [1.0], [1.0], Ts=np.array(0.5)).Ts == 0.5


def test_error_classes_are_value_errors():
    for exc in (ShapeError, NonFiniteError, InvalidParameterError):
        assert issubclass(exc, ValueError)


def test_overflowing_conversions_raise_nonfinite():
    with pytest.raises(NonFiniteError, match="overflow"):
        shift_to_delta([-1.5, 0.7], [1.0, 0.5], Ts=1e-200)
    with pytest.raises(NonFiniteError, match="overflow"):
        delta_to_shift([1e300, 1e300], [1.0, 1.0], Ts=1e300)
    with pytest.raises(NonFiniteError, match="overflow"):
        zoh([[1.0]], [[1.0]], 1e5)
    # just inside the range: exp(700) is finite
    F, G = zoh([[1.0]], [[1.0]], 700.0)
    assert F[0, 0] == pytest.approx(np.exp(700.0)) and G[0, 0] == pytest.approx(np.expm1(700.0))
