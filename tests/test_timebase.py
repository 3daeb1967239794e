"""The time base as one value: TimeBase, models that carry it, the LTR functions and
LQGProblem reading form and Ts from a model, and the one shift↔delta map (42)."""

from __future__ import annotations

import dataclasses
import pickle
import warnings

import numpy as np
import pytest

import lqgltr
from lqgltr import ARMAX, DiscreteStateSpace, LQGProblem, StateSpace, TimeBase
from lqgltr.errors import InvalidParameterError, NonFiniteError

RNG = np.random.default_rng(20261215)


def _random_plant(n, m, rng, stable=0.9):
    F = rng.standard_normal((n, n))
    F *= stable / max(np.abs(np.linalg.eigvals(F)))
    G = rng.standard_normal((n, m))
    H = rng.standard_normal((m, n))
    return F, G, H


# ---------------------------------------------------------------- TimeBase
def test_timebase_constructors_and_equality():
    assert TimeBase.shift(0.5) == TimeBase("shift", 0.5)
    assert TimeBase.delta(0.2).Ts == 0.2 and TimeBase.delta(0.2).kind == "delta"
    assert TimeBase.continuous().Ts is None and not TimeBase.continuous().is_discrete
    assert TimeBase.shift().is_discrete
    assert len({TimeBase.delta(0.1), TimeBase.delta(0.1), TimeBase.shift(0.1)}) == 2
    assert str(TimeBase.delta(0.5)) == "delta"
    assert pickle.loads(pickle.dumps(TimeBase.delta(0.3))) == TimeBase.delta(0.3)
    with pytest.raises(dataclasses.FrozenInstanceError):
        TimeBase.shift(0.5).Ts = 1.0  # frozen


@pytest.mark.parametrize("kind, Ts, exc", [
    ("gamma", 0.5, InvalidParameterError), ("delta", None, InvalidParameterError),
    ("shift", 0.0, InvalidParameterError), ("shift", -1.0, InvalidParameterError),
    ("delta", float("nan"), NonFiniteError), ("shift", True, InvalidParameterError),
    (3, 0.5, InvalidParameterError), ("delta", "0.5", InvalidParameterError),
])
def test_timebase_refuses(kind, Ts, exc):
    with pytest.raises(exc):
        TimeBase(kind, Ts)


def test_timebase_parse():
    assert TimeBase.parse("delta", 0.5) == TimeBase.delta(0.5)
    assert TimeBase.parse(TimeBase.delta(0.5)) == TimeBase.delta(0.5)
    assert TimeBase.parse(TimeBase.delta(0.5), 0.5) == TimeBase.delta(0.5)
    assert TimeBase.parse(TimeBase.continuous(), 0.2) == TimeBase.continuous(0.2)
    with pytest.raises(InvalidParameterError):
        TimeBase.parse(TimeBase.delta(0.5), 0.25)  # contradiction
    with pytest.raises(InvalidParameterError):
        TimeBase.parse("continuous", allowed=("shift", "delta"))
    with pytest.raises(InvalidParameterError):
        TimeBase.parse(TimeBase.continuous(), allowed=("shift", "delta"))


def test_timebase_regions_and_points():
    w = np.array([0.0, 0.3, 2.0])
    Ts = 0.4
    np.testing.assert_allclose(TimeBase.shift(Ts).points(w), np.exp(1j * w * Ts))
    np.testing.assert_allclose(TimeBase.delta(Ts).points(w), (np.exp(1j * w * Ts) - 1) / Ts, atol=1e-15)
    np.testing.assert_allclose(TimeBase.continuous().points(w), 1j * w)
    lam = np.array([0.5, 0.99, 1.01, -1.2 + 0j])
    assert TimeBase.shift(Ts).inside(lam).tolist() == [True, True, False, False]
    # delta: z = 1 + Ts γ
    gam = (lam - 1) / Ts
    assert TimeBase.delta(Ts).inside(gam).tolist() == [True, True, False, False]
    assert TimeBase.continuous().inside([-1.0, 0.0, 1e-9, -1e-9]).tolist() == [True, False, False, True]
    assert TimeBase.shift(Ts).inside([0.95], tol=0.1).tolist() == [False]


# ---------------------------------------------------------------- models carry it
def test_models_carry_their_timebase():
    F, G, H = _random_plant(2, 1, RNG)
    d = DiscreteStateSpace(F, G, H, Ts=0.5)
    assert d.timebase == TimeBase.shift(0.5)
    assert d.to_delta().timebase == TimeBase.delta(0.5)
    assert StateSpace(F, G, H).timebase == TimeBase.continuous()
    assert ARMAX([0.5], [1.0], Ts=0.2).timebase == TimeBase.shift(0.2)
    # the time base can be given instead of form and Ts
    d2 = DiscreteStateSpace(F, G, H, form=TimeBase.delta(0.5))
    assert d2.form == "delta" and d2.Ts == 0.5
    np.testing.assert_array_equal(d2.to_shift().F, np.eye(2) + 0.5 * F)
    with pytest.raises(InvalidParameterError):
        DiscreteStateSpace(F, G, H, form=TimeBase.continuous())
    with pytest.raises(InvalidParameterError):
        DiscreteStateSpace(F, G, H, form=TimeBase.delta(0.5), Ts=0.25)
    with pytest.raises(InvalidParameterError):
        DiscreteStateSpace(F, G, H)  # no Ts at all


def test_stability_and_phase_use_the_timebase():
    # the same pole set, in z and in γ
    F = np.diag([0.5, -0.95])
    d = DiscreteStateSpace(F, [[1.0], [1.0]], [[1.0, 1.0]], Ts=0.1)
    assert d.is_stable() and d.to_delta().is_stable()
    np.testing.assert_allclose(d.freqresp([0.3, 3.0]), d.to_delta().freqresp([0.3, 3.0]), rtol=1e-12)
    F2 = np.diag([0.5, 1.05])
    d2 = DiscreteStateSpace(F2, [[1.0], [1.0]], [[1.0, 1.0]], Ts=0.1)
    assert not d2.is_stable() and not d2.to_delta().is_stable()


# ---------------------------------------------------------------- LTR functions: one adapter
@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("form", ["shift", "delta"])
def test_ltr_functions_model_equals_matrices(seed, form):
    rng = np.random.default_rng(seed)
    m = 1 + seed % 2
    F, G, H = _random_plant(3, m, rng)
    Ts = 0.3
    sys = DiscreteStateSpace(F, G, H, Ts=Ts).to_form(form)
    Fm, Gm, Hm = sys.F, sys.G, sys.H
    Sw, Sv = np.eye(3), np.eye(m)
    omega = np.geomspace(0.01, 10, 17)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", lqgltr.NonMinimumPhaseWarning)
        np.testing.assert_array_equal(lqgltr.ltr_gain(sys), lqgltr.ltr_gain(Fm, Gm, Hm, form=form, Ts=Ts))
        a = lqgltr.lq_gain(sys, 0.1)
        b = lqgltr.lq_gain(Fm, Gm, Hm, 0.1, form=form, Ts=Ts)
        c = lqgltr.lq_gain(Fm, Gm, Hm, rho=0.1, form=form, Ts=Ts)
        np.testing.assert_array_equal(a.Kc, b.Kc)
        np.testing.assert_array_equal(a.X, c.X)
        fa = lqgltr.discrete_filter_gains(sys, Sw, Sv)
        fb = lqgltr.discrete_filter_gains(Fm, Hm, Sw, Sv, form=form, Ts=Ts)
        for name in ("Kp", "Kf", "P", "S", "Kp_delta", "Kf_delta", "F_delta"):
            x, y = getattr(fa, name), getattr(fb, name)
            assert (x is None) == (y is None), name
            if x is not None:
                np.testing.assert_array_equal(x, y)
        assert (fa.form, fa.Ts) == (fb.form, fb.Ts) == (form, Ts if form == "delta" else None)
        Kc = b.Kc
        ka = lqgltr.compensator(sys, Kc, fa.Kf)
        kb = lqgltr.compensator(Fm, Gm, Hm, Kc, fa.Kf, form=form, Ts=Ts)
        np.testing.assert_array_equal(ka.F, kb.F)
        np.testing.assert_array_equal(ka.D, kb.D)
        ra = lqgltr.recovery(sys, fa.Kf, omega)
        rb = lqgltr.recovery(Fm, Gm, Hm, fa.Kf, omega, form=form, Ts=Ts)
        rc = lqgltr.recovery_for(sys, fa.Kf, omega)
        np.testing.assert_array_equal(ra.ratio, rb.ratio)
        np.testing.assert_array_equal(ra.ratio, rc.ratio)


def test_continuous_functions_take_a_statespace():
    rng = np.random.default_rng(3)
    A = rng.standard_normal((3, 3)) - 3 * np.eye(3)
    B = rng.standard_normal((3, 1))
    C = rng.standard_normal((1, 3))
    sys = StateSpace(A, B, C)
    W = B @ B.T
    np.testing.assert_array_equal(lqgltr.lq_gain(sys, 0.01).Kc, lqgltr.lq_gain(A, B, C, 0.01, form="continuous").Kc)
    fa = lqgltr.continuous_filter_gain(sys, W, 0.5)
    fb = lqgltr.continuous_filter_gain(A, C, W, mu=0.5)
    np.testing.assert_array_equal(fa.Kf, fb.Kf)
    da = lqgltr.delta_convergence(sys, W, [0.1, 0.05, 0.02])
    db = lqgltr.delta_convergence(A, B, C, W, [0.1, 0.05, 0.02])
    assert da.rates == db.rates


def test_model_spelling_refuses_form_and_Ts():
    sys = DiscreteStateSpace([[0.5]], [[1.0]], [[1.0]], Ts=0.5)
    with pytest.raises(InvalidParameterError):
        lqgltr.ltr_gain(sys, form="delta")
    with pytest.raises(InvalidParameterError):
        lqgltr.lq_gain(sys, 0.1, Ts=0.5)
    with pytest.raises(InvalidParameterError):
        lqgltr.ltr_gain(StateSpace([[-1.0]], [[1.0]], [[1.0]]))  # no cheap-control gain in s
    with pytest.raises(InvalidParameterError):
        lqgltr.discrete_filter_gains(StateSpace([[-1.0]], [[1.0]], [[1.0]]), [[1.0]], [[1.0]])
    with pytest.raises(TypeError):
        lqgltr.lq_gain(sys, 0.1, rho=0.2)
    with pytest.raises(TypeError):
        lqgltr.ltr_gain([[0.5]], [[1.0]])  # too few matrices


def test_ltr_gain_of_armax_is_its_innovation_form():
    m = ARMAX.from_continuous([1, 5], [1, 6, 11, 6], Ts=0.5)
    np.testing.assert_array_equal(lqgltr.ltr_gain(m), lqgltr.ltr_gain(m.innovation_form()))
    # eq. (12) for the observer-canonical model: Kc = -(h g)^-1 h F = -(1/b1) (first row of F)
    F = m.innovation_form().F
    np.testing.assert_allclose(lqgltr.ltr_gain(m), -F[:1] / m.b[0], rtol=1e-14)


# ---------------------------------------------------------------- LQGProblem
@pytest.mark.parametrize("form", ["shift", "delta"])
def test_lqg_problem_recovers_a_minimum_phase_plant(form):
    # minimum phase: one zero at z = 0.3
    sys = DiscreteStateSpace([[0.9, 1.0], [-0.2, 0.0]], [[1.0], [-0.3]], [[1.0, 0.0]], Ts=0.2).to_form(form)
    assert sys.is_minimum_phase()
    prob = LQGProblem(sys, Sw=np.eye(2), Sv=[[0.5]])
    g = lqgltr.discrete_filter_gains(sys, np.eye(2), [[0.5]])
    np.testing.assert_array_equal(prob.Kf, g.Kf)
    np.testing.assert_array_equal(prob.Kc, lqgltr.ltr_gain(sys))
    r = prob.recovery(np.geomspace(0.01, 15, 40))
    assert r.max_ratio < 1e-9
    assert prob.closed_loop().is_stable()
    # the predictor-based controller does not recover (remark after (17))
    assert prob.recovery(np.geomspace(0.01, 15, 40), controller="predictor").max_ratio > 1e-3


def test_lqg_problem_continuous_and_given_kf():
    A = np.array([[-1.0, 1.0], [0.0, -2.0]])
    B = np.array([[0.0], [1.0]])
    C = np.array([[1.0, 0.0]])
    sys = StateSpace(A, B, C)
    prob = LQGProblem(sys, rho=1e-6, W=B @ B.T, mu=1.0)
    fg = lqgltr.continuous_filter_gain(A, C, B @ B.T, 1.0)
    np.testing.assert_array_equal(prob.Kf, fg.Kf)
    np.testing.assert_array_equal(prob.Kc, lqgltr.lq_gain(A, B, C, 1e-6, form="continuous").Kc)
    # Athans: with ρ → 0 the continuous loop approaches Φ at low frequency
    assert prob.recovery(np.geomspace(0.01, 1.0, 20)).max_ratio < 0.05
    given = LQGProblem(sys, rho=1e-6, Kf=fg.Kf)
    assert given.filter_gains.P is None
    np.testing.assert_array_equal(given.compensator().A, prob.compensator().A)


@pytest.mark.parametrize("kw", [dict(), dict(W=np.eye(2)), dict(Sw=np.eye(2)), dict(rho=-1.0, Sw=np.eye(2), Sv=[[1.0]]),
                                dict(Q=np.eye(2), Sw=np.eye(2), Sv=[[1.0]])])
def test_lqg_problem_refuses_discrete(kw):
    sys = DiscreteStateSpace([[0.5, 1.0], [0.0, 0.2]], [[1.0], [0.5]], [[1.0, 0.0]], Ts=0.2)
    with pytest.raises(InvalidParameterError):
        LQGProblem(sys, **kw)


def test_lqg_problem_refuses_continuous():
    sys = StateSpace([[-1.0]], [[1.0]], [[1.0]])
    with pytest.raises(InvalidParameterError):
        LQGProblem(sys, W=[[1.0]])  # rho = 0
    with pytest.raises(InvalidParameterError):
        LQGProblem(sys, rho=0.1, Sw=[[1.0]], Sv=[[1.0]])
    with pytest.raises(InvalidParameterError):
        LQGProblem("plant", rho=0.1, W=[[1.0]])


# ---------------------------------------------------------------- one map (42)
def _delta_by_substitution(p, n, Ts, monic):
    """Coefficients of Ts^-n p(1 + Ts γ), p given by coefficients in descending powers of q."""
    q = np.poly1d([Ts, 1.0])  # q = 1 + Ts γ
    acc = np.poly1d([0.0])
    for k, c in enumerate(p):
        acc = acc + c * q ** (len(p) - 1 - k)
    coef = np.concatenate([np.zeros(n + 1 - acc.coeffs.size), acc.coeffs]) / Ts**n
    return coef[1:] if monic else coef[1:]


@pytest.mark.parametrize("n", [1, 2, 3, 5])
def test_shift_to_delta_is_the_substitution(n):
    rng = np.random.default_rng(n)
    a, b, c = rng.standard_normal(n), rng.standard_normal(n), rng.standard_normal(n)
    Ts = 0.37
    alpha, beta, gamma = lqgltr.shift_to_delta(a, b, c, Ts)
    np.testing.assert_allclose(alpha, _delta_by_substitution(np.r_[1.0, a], n, Ts, True), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(beta, _delta_by_substitution(np.r_[0.0, b], n, Ts, False), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(gamma, _delta_by_substitution(np.r_[1.0, c], n, Ts, True), rtol=1e-12, atol=1e-12)
    a2, b2, c2 = lqgltr.delta_to_shift(alpha, beta, gamma, Ts)
    np.testing.assert_allclose(np.r_[a2, b2, c2], np.r_[a, b, c], rtol=1e-10, atol=1e-12)


def test_shift_to_delta_closed_form_eq42():
    a1, a2, b1, b2, Ts = -1.2, 0.4, 0.1, 0.07, 0.5
    alpha, beta, gamma = lqgltr.shift_to_delta([a1, a2], [b1, b2], (), Ts)
    np.testing.assert_allclose(alpha, [(2 + a1) / Ts, (1 + a1 + a2) / Ts**2], rtol=1e-14)
    np.testing.assert_allclose(beta, [b1 / Ts, (b1 + b2) / Ts**2], rtol=1e-14)
    np.testing.assert_allclose(gamma, [2 / Ts, 1 / Ts**2], rtol=1e-14)  # C = 1 → (1 + Ts γ)²/Ts²
    m = ARMAX([a1, a2], [b1, b2], Ts=Ts)
    for x, y in zip(m.delta_parameters(), (alpha, beta, gamma)):
        np.testing.assert_array_equal(x, y)
    back = ARMAX.from_delta(alpha, beta, gamma, Ts=Ts)
    np.testing.assert_allclose(np.r_[back.a, back.b], [a1, a2, b1, b2], rtol=1e-13)


def test_shift_to_delta_overflow_is_typed():
    with pytest.raises(NonFiniteError):
        lqgltr.shift_to_delta([0.5] * 40, [1.0] * 40, (), 1e-300)


# ---------------------------------------------------------------- interop picks the class
def test_from_control_picks_the_class():
    ct = pytest.importorskip("control")
    from lqgltr import interop

    cs = ct.ss([[-1.0]], [[1.0]], [[1.0]], [[0.0]])
    ds = ct.ss([[0.5]], [[1.0]], [[1.0]], [[0.0]], 0.2)
    assert isinstance(interop.from_control(cs), StateSpace)
    assert isinstance(interop.from_control(ds), DiscreteStateSpace)
    with pytest.raises(InvalidParameterError):
        StateSpace.from_control(ds)
    with pytest.raises(InvalidParameterError):
        DiscreteStateSpace.from_control(cs)
    import scipy.signal as sig

    with pytest.raises(InvalidParameterError):
        StateSpace.from_scipy(sig.dlti([1.0], [1.0, -0.5], dt=0.1))
    with pytest.raises(InvalidParameterError):
        DiscreteStateSpace.from_scipy(sig.lti([1.0], [1.0, 1.0]))
