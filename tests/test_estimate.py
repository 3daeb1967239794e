"""Tests of lqgltr.estimate: RLS / RPLR / RPEM in shift and delta (42) form.

The reference is a plain NumPy implementation of the textbook recursions written
below (full covariance matrix, binomial-weighted delta differences, np.roots for
the stability of C), independent of the Rust code (U-D factors, difference tables,
Schur-Cohn test).
"""

from __future__ import annotations

from math import comb

import numpy as np
import pytest
from scipy.signal import lfilter

import lqgltr
import lqgltr.estimation as est_mod  # the estimator's parametrisation maps (c differs from models')
from lqgltr.errors import InvalidParameterError, NonFiniteError, ShapeError

A_TRUE = np.array([-1.5, 0.7])
B_TRUE = np.array([1.0, 0.5])
C_TRUE = np.array([0.5])


# --------------------------------------------------------------------------- reference


def ref_delta_to_shift_c(gamma, Ts):
    """c from gamma: Cbar(q) = sum_k gamma_k ((q - 1)/Ts)^(nc-k), via np.poly1d."""
    nc = len(gamma)
    p = np.poly1d([0.0])
    for k, g in enumerate(gamma, start=1):
        p = p + g * np.poly1d([1.0 / Ts, -1.0 / Ts]) ** (nc - k)
    coeffs = np.zeros(nc)
    cc = p.coeffs[::-1]  # ascending
    for i in range(min(nc, len(cc))):
        coeffs[nc - 1 - i] = cc[i]
    return coeffs


def ref_shift_to_delta(a, b, c, Ts):
    """Substitution q = 1 + Ts g with np.poly1d, divided by Ts^na (docs/conventions.md)."""
    na = len(a)
    g = np.poly1d([Ts, 1.0])

    def subst(coeffs_desc):
        n = len(coeffs_desc)
        p = np.poly1d([0.0])
        for i, cf in enumerate(coeffs_desc):
            p = p + cf * g ** (n - 1 - i)
        out = np.zeros(n)
        asc = p.coeffs[::-1]
        for i in range(min(n, len(asc))):
            out[n - 1 - i] = asc[i]
        return out

    alpha = subst(np.r_[1.0, a])[1:] / Ts**na
    beta = subst(np.asarray(b, float)) / Ts**na
    gamma = subst(np.asarray(c, float))
    return alpha, beta, gamma


def delta_diff(x, t0, p, Ts):
    """delta^p x[t0] = Ts^-p sum_i binom(p, i) (-1)^(p-i) x[t0 + i]; x[<0] = 0."""
    s = 0.0
    for i in range(p + 1):
        k = t0 + i
        s += comb(p, i) * (-1) ** (p - i) * (x[k] if k >= 0 else 0.0)
    return s / Ts**p


def ref_estimate(y, u, na, nb, nc, method, form, Ts, lam, P0, theta0, max_trace=None):
    """Textbook RLS / RPLR / RPEM with forgetting, the same conventions as lqgltr."""
    N = len(y)
    d = na + nb + nc
    P = np.array(P0, float) * (np.eye(d) if np.ndim(P0) == 0 else 1.0)
    th = np.array(theta0, float) if theta0 is not None else np.zeros(d)
    if max_trace is None:
        max_trace = 1e4 * np.trace(P)
    ebar = np.zeros(N)
    psis = np.zeros((N, d))
    hist = np.zeros((N, d))

    def lag(x, t, j):
        return x[t - j] if t - j >= 0 else 0.0

    def c_of(theta):
        g = theta[na + nb :]
        return g.copy() if form == "shift" else ref_delta_to_shift_c(g, Ts)

    def stable(c):
        return nc == 0 or np.max(np.abs(np.roots(np.r_[1.0, c]))) < 0.99

    for t in range(N):
        if form == "shift":
            z = y[t]
            phi = np.r_[
                [-lag(y, t, j) for j in range(1, na + 1)],
                [lag(u, t, j) for j in range(1, nb + 1)],
                [lag(ebar, t, j) for j in range(1, nc + 1)],
            ]
        else:
            z = delta_diff(y, t - na, na, Ts)  # eq. (42): delta^na y[t-na]
            phi = np.r_[
                [-delta_diff(y, t - na, na - k, Ts) for k in range(1, na + 1)],
                [delta_diff(u, t - nb, nb - k, Ts) for k in range(1, nb + 1)],
                [delta_diff(ebar, t - nc, nc - k, Ts) for k in range(1, nc + 1)],
            ]
        eps = z - phi @ th
        if method == "rpem" and nc > 0:
            c = c_of(th)
            psi = phi - sum(c[j - 1] * (psis[t - j] if t - j >= 0 else 0.0) for j in range(1, nc + 1))
        else:
            psi = phi
        lam_eff = min(1.0, max(lam, np.trace(P) / max_trace)) if lam < 1 else 1.0
        Pphi = P @ psi
        den = lam_eff + psi @ Pphi
        K = Pphi / den
        new = th + K * eps
        P = (P - np.outer(K, Pphi)) / lam_eff
        # symmetrise: without it the antisymmetric rounding error grows like lam^-t
        P = 0.5 * (P + P.T)
        if method == "rpem" and nc > 0 and not stable(c_of(new)):
            step = K * eps
            for _ in range(10):
                step = step / 2
                new = th + step
                if stable(c_of(new)):
                    break
            else:
                new = th
        th = new
        ebar[t] = z - phi @ th
        psis[t] = psi
        hist[t] = th
    return hist, P


# --------------------------------------------------------------------------- data


def simulate(N, seed, c=(), sigma=0.1, u=None):
    rng = np.random.default_rng(seed)
    if u is None:
        u = rng.standard_normal(N)
    e = sigma * rng.standard_normal(N)
    v = lfilter(np.r_[1.0, c], [1.0], e)
    y = lfilter(np.r_[0.0, B_TRUE], np.r_[1.0, A_TRUE], u) + lfilter([1.0], np.r_[1.0, A_TRUE], v)
    return y, u, e


def regressors(y, u, e, na, nb, nc):
    N = len(y)
    Phi = np.zeros((N, na + nb + nc))
    for j in range(1, na + 1):
        Phi[j:, j - 1] = -y[:-j]
    for j in range(1, nb + 1):
        Phi[j:, na + j - 1] = u[:-j]
    for j in range(1, nc + 1):
        Phi[j:, na + nb + j - 1] = e[:-j]
    return Phi


def scale(h):
    return max(1.0, np.max(np.abs(h)))


# --------------------------------------------------------------------------- (a) reference


CASES = [
    ("rls", 2, 2, 0, 1.0),
    ("rls", 3, 1, 0, 0.98),
    ("rls", 1, 3, 0, 0.95),
    ("rplr", 2, 2, 1, 1.0),
    ("rplr", 2, 1, 2, 0.99),
    ("rpem", 2, 2, 1, 1.0),
    ("rpem", 1, 2, 2, 0.99),
]


@pytest.mark.parametrize("form,Ts", [("shift", None), ("delta", 0.1)])
@pytest.mark.parametrize("method,na,nb,nc,lam", CASES)
def test_matches_numpy_reference(method, na, nb, nc, lam, form, Ts):
    y, u, _ = simulate(400, seed=1, c=C_TRUE)
    rng = np.random.default_rng(5)
    d = na + nb + nc
    M = rng.standard_normal((d, d))
    P0 = 10.0 * np.eye(d) + M @ M.T
    theta0 = 0.1 * rng.standard_normal(d)
    got = lqgltr.estimate(y, u, na, nb, nc, method=method, form=form, Ts=Ts, forgetting=lam, P0=P0, theta0=theta0).theta
    ref, Pref = ref_estimate(y, u, na, nb, nc, method, form, Ts, lam, P0, theta0)
    assert got.shape == (400, d)
    assert np.max(np.abs(got - ref)) <= 1e-10 * scale(ref)
    # the streaming object gives the same history and the same P
    est = lqgltr.Estimator(na, nb, nc, method=method, form=form, Ts=Ts, forgetting=lam, P0=P0, theta0=theta0)
    up = 0.0
    rows = []
    for t in range(len(y)):
        est.update(y[t], up)
        up = u[t]
        rows.append(est.theta)
    assert np.max(np.abs(np.array(rows) - ref)) <= 1e-10 * scale(ref)
    assert np.max(np.abs(est.P - Pref)) <= 1e-9 * scale(Pref)


def test_trace_bound_matches_reference_and_holds():
    # weak excitation (a pure sinusoid, then nothing) and strong forgetting: the bound acts
    N = 3000
    u = np.sin(0.3 * np.arange(N))
    u[1500:] = 0.0
    y, u, _ = simulate(N, seed=2, u=u, sigma=0.01)
    got = lqgltr.estimate(y, u, 2, 2, forgetting=0.9, P0=1.0, max_trace=50.0).theta
    ref, Pref = ref_estimate(y, u, 2, 2, 0, "rls", "shift", None, 0.9, 1.0, None, max_trace=50.0)
    assert np.max(np.abs(got - ref)) <= 1e-10 * scale(ref)
    est = lqgltr.Estimator(2, 2, forgetting=0.9, P0=1.0, max_trace=50.0)
    up = 0.0
    for t in range(N):
        est.update(y[t], up)
        up = u[t]
    P = est.P
    assert np.trace(P) <= 50.0 * (1 + 1e-12)
    assert np.trace(P) > 25.0  # the bound is active, not vacuous
    assert np.min(np.linalg.eigvalsh(P)) > 0
    assert np.allclose(P, Pref, rtol=1e-8, atol=1e-10)


# --------------------------------------------------------------------------- (b) convergence


def test_rls_converges_within_standard_errors():
    N, sigma = 5000, 0.1
    y, u, e = simulate(N, seed=3, sigma=sigma)
    Phi = regressors(y, u, e, 2, 2, 0)
    se = sigma * np.sqrt(np.diag(np.linalg.inv(Phi.T @ Phi)))  # sigma^2 (Phi^T Phi)^-1
    true = np.r_[A_TRUE, B_TRUE]
    for form, Ts in [("shift", None), ("delta", 0.1)]:
        h = lqgltr.estimate(y, u, 2, 2, form=form, Ts=Ts).theta
        th = h[-1]
        if form == "delta":
            a, b, _ = est_mod.estimator_delta_to_shift(th[:2], th[2:], [], Ts=Ts)
            th = np.r_[a, b]
        assert np.all(np.abs(th - true) <= 4.5 * se), (form, (th - true) / se)
        assert np.max(se) < 0.01  # the test is informative


@pytest.mark.parametrize("method", ["rplr", "rpem"])
def test_armax_converges_within_standard_errors(method):
    N, sigma = 20000, 0.1
    y, u, e = simulate(N, seed=4, c=C_TRUE, sigma=sigma)
    # PEM asymptotic covariance sigma^2 (Psi^T Psi)^-1 with Psi = Phi0 / C(q^-1)
    Phi0 = regressors(y, u, e, 2, 2, 1)
    Psi = lfilter([1.0], np.r_[1.0, C_TRUE], Phi0, axis=0)
    se = sigma * np.sqrt(np.diag(np.linalg.inv(Psi.T @ Psi)))
    true = np.r_[A_TRUE, B_TRUE, C_TRUE]
    h = lqgltr.estimate(y, u, 2, 2, 1, method=method).theta
    k = 5.0 if method == "rpem" else 6.0  # RPLR is not asymptotically efficient
    assert np.all(np.abs(h[-1] - true) <= k * se), (h[-1] - true) / se
    assert np.max(se) < 0.02


# --------------------------------------------------------------------------- (c) delta <-> shift


def jacobian_s2d(na, nb, nc, Ts):
    """The affine shift -> delta map's linear part, from the reference mapping."""
    d = na + nb + nc

    def f(th):
        return np.r_[ref_shift_to_delta(th[:na], th[na : na + nb], th[na + nb :], Ts)]

    f0 = f(np.zeros(d))
    return np.column_stack([f(np.eye(d)[i]) - f0 for i in range(d)])


def test_mapping_closed_form_and_reference():
    a, b, Ts = np.array([-1.19754, 0.44055]), np.array([0.097714, 0.06925]), 0.5
    al, be, ga = est_mod.estimator_shift_to_delta(a, b, Ts=Ts)
    assert np.allclose(al, [(2 + a[0]) / Ts, (1 + a[0] + a[1]) / Ts**2], rtol=1e-14)
    assert np.allclose(be, [b[0] / Ts, (b[0] + b[1]) / Ts**2], rtol=1e-14)
    assert ga.size == 0
    rng = np.random.default_rng(0)
    for na, nb, nc in [(1, 1, 0), (3, 2, 1), (2, 4, 3), (5, 5, 5)]:
        a, b, c = rng.standard_normal(na), rng.standard_normal(nb), rng.standard_normal(nc)
        got = est_mod.estimator_shift_to_delta(a, b, c, Ts=0.2)
        ref = ref_shift_to_delta(a, b, c, 0.2)
        for g, r in zip(got, ref):
            assert np.allclose(g, r, rtol=1e-12, atol=1e-12)
        back = est_mod.estimator_delta_to_shift(*got, Ts=0.2)
        for g, r in zip(back, (a, b, c)):
            assert np.allclose(g, r, rtol=1e-10, atol=1e-12)
        assert np.allclose(ref_delta_to_shift_c(got[2], 0.2), c, atol=1e-12)


def test_delta_pole_polynomial_is_substitution():
    # A_delta(g) = Ts^-na A(1 + Ts g): its roots are (z_i - 1)/Ts for the shift roots z_i
    a, Ts = np.array([-1.2, 0.5, -0.06]), 0.05
    al, _, _ = est_mod.estimator_shift_to_delta(a, [1.0], Ts=Ts)
    zs = np.sort_complex(np.roots(np.r_[1.0, a]))
    gs = np.sort_complex(np.roots(np.r_[1.0, al]))
    assert np.allclose(gs, np.sort_complex((zs - 1) / Ts), rtol=1e-9)


@pytest.mark.parametrize("method,nc", [("rls", 0), ("rplr", 1), ("rpem", 1)])
def test_delta_equals_shift_with_consistent_prior(method, nc):
    na, nb, Ts = 2, 2, 0.1
    d = na + nb + nc
    y, u, _ = simulate(2000, seed=6, c=C_TRUE)
    rng = np.random.default_rng(1)
    th0 = 0.1 * rng.standard_normal(d)
    P0 = 10.0 * np.eye(d)
    hs = lqgltr.estimate(y, u, na, nb, nc, method=method, P0=P0, theta0=th0, forgetting=0.995).theta
    J = jacobian_s2d(na, nb, nc, Ts)
    # theta_d = J theta_s + w, eps_d = Ts^-na eps  =>  P_d0 = Ts^(2 na) J P0 J^T
    P0d = Ts ** (2 * na) * J @ P0 @ J.T
    th0d = np.r_[ref_shift_to_delta(th0[:na], th0[na : na + nb], th0[na + nb :], Ts)]
    hd = lqgltr.estimate(
        y, u, na, nb, nc, method=method, form="delta", Ts=Ts, P0=P0d, theta0=th0d, forgetting=0.995
    ).theta
    to_shift = est_mod.estimator_delta_to_shift
    mapped = np.array([np.r_[to_shift(r[:na], r[na : na + nb], r[na + nb :], Ts=Ts)] for r in hd])
    assert np.max(np.abs(mapped - hs)) <= 1e-8 * scale(hs)
    # shift_polynomials of a delta estimator gives the same mapping
    est = lqgltr.Estimator(na, nb, nc, method=method, form="delta", Ts=Ts, P0=P0d, theta0=th0d, forgetting=0.995)
    up = 0.0
    for t in range(len(y)):
        est.update(y[t], up)
        up = u[t]
    a, b, c = est.shift_polynomials()
    assert np.max(np.abs(np.r_[a, b, c] - hs[-1])) <= 1e-8 * scale(hs)


def test_delta_and_shift_agree_asymptotically_with_plain_prior():
    N, sigma, Ts = 20000, 0.1, 0.1
    y, u, e = simulate(N, seed=7, sigma=sigma)
    Phi = regressors(y, u, e, 2, 2, 0)
    se = sigma * np.sqrt(np.diag(np.linalg.inv(Phi.T @ Phi)))
    hs = lqgltr.estimate(y, u, 2, 2).theta
    hd = lqgltr.estimate(y, u, 2, 2, form="delta", Ts=Ts).theta
    a, b, _ = est_mod.estimator_delta_to_shift(hd[-1, :2], hd[-1, 2:], Ts=Ts)
    assert np.all(np.abs(np.r_[a, b] - hs[-1]) <= 0.1 * se)
    # early on the two priors make a visible difference
    a, b, _ = est_mod.estimator_delta_to_shift(hd[5, :2], hd[5, 2:], Ts=Ts)
    assert np.max(np.abs(np.r_[a, b] - hs[5])) > 0.1 * np.max(se)


# --------------------------------------------------------------------------- streaming details


def test_residual_and_nonfinite_sample():
    est = lqgltr.Estimator(1, 1, P0=100.0, theta0=[0.5, 2.0])
    # first sample (u[-1] = 0): regressor [-y[-1], u[-1]] = 0 -> residual is y itself
    assert est.update(3.0, 0.0) == 3.0
    th = est.theta
    # second sample, u[0] = 7: phi = [-y[0], u[0]] = [-3, 7], theta before = th
    r = est.update(1.0, 7.0)
    assert r == pytest.approx(1.0 - (th @ np.array([-3.0, 7.0])), rel=1e-14)
    th, P = est.theta, est.P
    assert np.isnan(est.update(float("nan"), 1.0))
    assert np.isnan(est.update(1.0, float("inf")))
    assert est.n_skipped == 2
    assert np.array_equal(est.theta, th) and np.array_equal(est.P, P)


def test_delta_residual_units():
    Ts = 0.1
    est = lqgltr.Estimator(2, 2, form="delta", Ts=Ts)
    # zero estimate: residual is the regressand delta^2 y[t-2] = (y0 - 2*0 + 0)/Ts^2
    assert est.update(2.0, 0.0) == pytest.approx(2.0 / Ts**2)


def test_empty_record():
    h = lqgltr.estimate(np.zeros(0), np.zeros(0), 2, 2)
    assert h.theta.shape == (0, 4)
    np.testing.assert_array_equal(h.model.a, [0.0, 0.0])  # theta0: no sample moved it


# --------------------------------------------------------------------------- (d) bad input


@pytest.mark.parametrize(
    "kwargs,exc",
    [
        (dict(u=np.zeros(9)), ShapeError),
        (dict(y=np.r_[np.zeros(9), np.nan]), NonFiniteError),
        (dict(u=np.r_[np.inf, np.zeros(9)]), NonFiniteError),
        (dict(forgetting=0.0), InvalidParameterError),
        (dict(forgetting=1.01), InvalidParameterError),
        (dict(forgetting=-0.5), InvalidParameterError),
        (dict(forgetting=np.nan), NonFiniteError),
        (dict(na=0), InvalidParameterError),
        (dict(nb=0), InvalidParameterError),
        (dict(na=-1), InvalidParameterError),
        (dict(na=2.5), InvalidParameterError),
        (dict(form="delta"), InvalidParameterError),
        (dict(form="delta", Ts=-0.1), InvalidParameterError),
        (dict(form="delta", Ts=0.0), InvalidParameterError),
        (dict(form="gamma", Ts=0.1), InvalidParameterError),
        (dict(method="lms"), InvalidParameterError),
        (dict(nc=1), InvalidParameterError),  # RLS cannot take an ARMAX order
        (dict(P0=-1.0), InvalidParameterError),
        (dict(P0=np.eye(3)), ShapeError),
        (dict(P0=np.diag([1.0, 1.0, -1.0, 1.0])), InvalidParameterError),
        (dict(P0=np.triu(np.ones((4, 4)))), InvalidParameterError),
        (dict(theta0=np.zeros(3)), ShapeError),
        (dict(theta0=[0, 0, np.nan, 0]), NonFiniteError),
        (dict(method="rpem", nc=1, theta0=[0, 0, 0, 0, 1.5]), InvalidParameterError),
        (dict(y=np.zeros((10, 1))), ShapeError),
        (dict(max_trace=0.0), InvalidParameterError),
    ],
)
def test_bad_input_raises_typed_errors(kwargs, exc):
    args = dict(y=np.zeros(10), u=np.zeros(10), na=2, nb=2)
    args.update(kwargs)
    with pytest.raises(exc):
        lqgltr.estimate(**args)
    if "y" not in kwargs and "u" not in kwargs:
        with pytest.raises(exc):
            args.pop("y"), args.pop("u")
            lqgltr.Estimator(**args)


def test_mapping_bad_input():
    with pytest.raises(InvalidParameterError):
        est_mod.estimator_shift_to_delta([0.1], [1.0], Ts=-1.0)
    with pytest.raises(NonFiniteError):
        est_mod.estimator_delta_to_shift([np.nan], [1.0], Ts=0.1)
    est = lqgltr.Estimator(1, 1)
    with pytest.raises(ShapeError):
        est.set_theta(np.zeros(3))


def test_update_accepts_real_scalars_of_any_type_and_refuses_others():
    # the same sample as int, numpy scalars and a 0-d array gives the float result
    ref = lqgltr.Estimator(2, 2)
    est = lqgltr.Estimator(2, 2)
    samples = [(1, 0.5), (np.float32(0.25), np.int64(2)), (np.array(-1.5), 3), (0.75, np.float64(1.0))]
    for y, up in samples:
        assert est.update(y, up) == ref.update(float(y), float(up))
    np.testing.assert_array_equal(est.theta, ref.theta)
    th = est.theta.copy()
    for bad in ("1.0", None, True, np.bool_(False), 1j, np.complex128(1.0), np.array([1.0]),
                np.array(1j), 10**400):
        with pytest.raises(InvalidParameterError):
            est.update(bad, 1.0)
        with pytest.raises(InvalidParameterError):
            est.update(1.0, bad)
    np.testing.assert_array_equal(est.theta, th)  # refused calls change nothing
    assert est.n_skipped == 0


def test_set_theta_accepts_array_like_and_orders_are_capped():
    est = lqgltr.Estimator(1, 1)
    est.set_theta([0.1, 0.2])
    np.testing.assert_array_equal(est.theta, [0.1, 0.2])
    with pytest.raises(InvalidParameterError):
        est.set_theta([0.1, 0.2j])
    with pytest.raises(ShapeError):
        est.set_theta([[0.1, 0.2]])
    assert lqgltr.Estimator(est_mod.MAX_ORDER, 1).theta.size == est_mod.MAX_ORDER + 1
    with pytest.raises(InvalidParameterError):
        lqgltr.Estimator(est_mod.MAX_ORDER + 1, 1)


def test_estimator_maps_are_not_the_model_conversion():
    a, b, c = [0.3, -0.2], [1.0, 0.4], [0.5]
    new = est_mod.estimator_shift_to_delta(a, b, c, Ts=0.2)
    for x, y in zip(est_mod.estimator_delta_to_shift(*new, Ts=0.2), (a, b, c)):
        np.testing.assert_allclose(x, y, rtol=1e-12)
    assert {"estimator_shift_to_delta", "estimator_delta_to_shift"} <= set(est_mod.__all__)
    # the model conversion lives in lqgltr.armax only: no second name here to confuse it with
    assert not hasattr(est_mod, "shift_to_delta") and not hasattr(est_mod, "delta_to_shift")
    # the estimator's map is not the model conversion: C is not padded to the order of A
    _, _, gamma = new
    _, _, gamma_model = lqgltr.shift_to_delta(a, b, c, Ts=0.2)
    assert gamma.shape == (1,) and gamma_model.shape == (2,)


def test_time_base_as_form():
    rng = np.random.default_rng(4)
    y, u = rng.standard_normal(200), rng.standard_normal(200)
    by_name = lqgltr.estimate(y, u, 2, 2, form="delta", Ts=0.5).theta
    by_tb = lqgltr.estimate(y, u, 2, 2, form=lqgltr.TimeBase.delta(0.5)).theta
    np.testing.assert_array_equal(by_name, by_tb)
    np.testing.assert_array_equal(lqgltr.Estimator(1, 1, form=lqgltr.TimeBase.shift()).theta, [0.0, 0.0])
    same = lqgltr.Estimator(1, 1, form=lqgltr.TimeBase.delta(0.5), Ts=0.5)
    assert same.theta.shape == (2,)
    with pytest.raises(InvalidParameterError, match="contradicts"):
        lqgltr.Estimator(1, 1, form=lqgltr.TimeBase.delta(0.5), Ts=0.2)
    with pytest.raises(InvalidParameterError):
        lqgltr.Estimator(1, 1, form=lqgltr.TimeBase.continuous(0.5))
    with pytest.raises(InvalidParameterError, match="form"):
        lqgltr.Estimator(1, 1, form=3)


def test_checks_happen_once_in_the_core_with_the_argument_names():
    # Python converts; the core names what it refuses
    with pytest.raises(NonFiniteError, match="P0"):
        lqgltr.Estimator(1, 1, P0=float("nan"))
    with pytest.raises(InvalidParameterError, match="P0"):
        lqgltr.Estimator(1, 1, P0=0.0)
    with pytest.raises(NonFiniteError, match="Ts"):
        lqgltr.Estimator(1, 1, form="delta", Ts=float("inf"))
    with pytest.raises(InvalidParameterError, match="forgetting"):
        lqgltr.Estimator(1, 1, forgetting=1.5)
    with pytest.raises(NonFiniteError, match="max_trace"):
        lqgltr.Estimator(1, 1, max_trace=float("nan"))
    with pytest.raises(InvalidParameterError, match="method"):
        lqgltr.Estimator(1, 1, method=None)
    with pytest.raises(InvalidParameterError, match="nb"):
        lqgltr.Estimator(1, 10**6)
    with pytest.raises(ShapeError, match="y and u"):
        lqgltr.estimate(np.zeros(5), np.zeros(4), 1, 1)
    with pytest.raises(NonFiniteError):
        lqgltr.estimate(np.r_[np.zeros(4), np.nan], np.zeros(5), 1, 1)
    # a 1×1 matrix is a matrix (of the wrong size), not a scalar
    with pytest.raises(ShapeError, match="P0"):
        lqgltr.Estimator(1, 1, P0=[[5.0]])
    assert est_mod.MAX_ORDER == lqgltr._core.ESTIMATOR_MAX_ORDER


# --------------------------------------------------------------------------------------
# an outlier above the data limit is dropped as if it never came; it never locks the
# estimator (one outlier used to stay in the data history and make every later update
# overflow and be dropped)
# --------------------------------------------------------------------------------------


def _limit_formula(d, trace_bound, Ts, k):
    """sqrt(float_max / (d · trace bound)) / max(1, 2/Ts)**k, written independently."""
    gain = max(1.0, 2.0 / Ts) ** k if k else 1.0
    return np.sqrt(np.finfo(float).max / (d * trace_bound)) / gain


@pytest.mark.parametrize("form, Ts", [("shift", None), ("delta", 0.5), ("delta", 0.05)])
@pytest.mark.parametrize("na, nb, nc, P0", [(2, 2, 0, 100.0), (3, 1, 1, 10.0), (1, 3, 2, 1e4)])
def test_data_limit_is_the_documented_bound(form, Ts, na, nb, nc, P0):
    method = "rls" if nc == 0 else "rplr"
    est = lqgltr.Estimator(na, nb, nc, method=method, form=form, Ts=Ts, P0=P0)
    d = na + nb + nc
    k = 0 if form == "shift" else max(na, nb, nc)
    want = _limit_formula(d, 1e4 * d * P0, 1.0 if Ts is None else Ts, k)
    assert est.data_limit == pytest.approx(want, rel=1e-14)
    # a tighter trace bound allows larger data; one below tr P0 leaves tr P0 the bound
    for max_trace, bound in ((10.0 * d * P0, 10.0 * d * P0), (0.1 * d * P0, d * P0)):
        est = lqgltr.Estimator(na, nb, nc, method=method, form=form, Ts=Ts, P0=P0, max_trace=max_trace)
        assert est.data_limit == pytest.approx(_limit_formula(d, bound, 1.0 if Ts is None else Ts, k), rel=1e-14)


def _calls(seed, n, scale=1.0):
    rng = np.random.default_rng(seed)
    return [(scale * float(y), scale * float(u)) for y, u in rng.standard_normal((n, 2))]


@pytest.mark.parametrize("method, nc", [("rls", 0), ("rplr", 1), ("rpem", 1)])
@pytest.mark.parametrize("form, Ts", [("shift", None), ("delta", 0.5), ("delta", 0.02)])
@pytest.mark.parametrize("where, which", [(5, "y"), (60, "y"), (60, "u")])
def test_outlier_above_the_data_limit_is_dropped_as_if_it_never_came(method, nc, form, Ts, where, which):
    calls = _calls(7, 150)
    a = lqgltr.Estimator(2, 2, nc, method=method, form=form, Ts=Ts)
    b = lqgltr.Estimator(2, 2, nc, method=method, form=form, Ts=Ts)
    lim = a.data_limit
    for big in (np.nextafter(lim, np.inf), 1e200, -1e308):
        a = lqgltr.Estimator(2, 2, nc, method=method, form=form, Ts=Ts)
        for t, (y, u) in enumerate(calls):
            if t == where:
                out = a.update(big, u) if which == "y" else a.update(y, big)
                assert np.isnan(out)
            a.update(y, u)
        b = lqgltr.Estimator(2, 2, nc, method=method, form=form, Ts=Ts)
        for y, u in calls:
            b.update(y, u)
        assert (a.n_skipped, a.n_overflowed, b.n_skipped) == (1, 1, 0)
        assert np.array_equal(a.theta, b.theta) and np.array_equal(a.P, b.P)


def test_an_outlier_below_the_limit_is_taken_and_later_samples_are_not_dropped():
    calls = _calls(8, 200)
    est = lqgltr.Estimator(2, 2)
    for t, (y, u) in enumerate(calls):
        est.update(0.5 * est.data_limit if t == 50 else y, u)
    # taken: the estimate moved by orders of magnitude, but no later update overflowed
    assert est.n_skipped == 0
    assert np.all(np.isfinite(est.theta))


def test_multivariable_outlier_above_the_data_limit_is_dropped_as_if_it_never_came():

    rng = np.random.default_rng(9)
    Y, U = rng.standard_normal((120, 2)), rng.standard_normal((120, 2))
    for form, Ts in (("shift", None), ("delta", 0.5)):
        a = lqgltr.Estimator(2, 2, form=form, Ts=Ts, p=2)
        b = lqgltr.Estimator(2, 2, form=form, Ts=Ts, p=2)
        for t in range(120):
            if t == 40:
                a.update([Y[t, 0], 1e200], U[t])
                a.update(Y[t], [np.nextafter(a.data_limit, np.inf), 0.0])
            a.update(Y[t], U[t])
            b.update(Y[t], U[t])
        assert (a.n_skipped, b.n_skipped) == (2, 0)
        assert np.array_equal(a.theta, b.theta) and np.array_equal(a.P, b.P)
        want = _limit_formula(8, 1e4 * 8 * 100.0, 1.0 if Ts is None else Ts, 0 if Ts is None else 2)
        assert a.data_limit == pytest.approx(want, rel=1e-14)


@pytest.mark.parametrize("form", ["shift", "delta", "continuous"])
def test_a_controller_treats_a_measurement_above_the_data_limit_as_no_measurement(form):
    # the controller given 1e200 once behaves exactly as one given NaN there (u = 0, state
    # reset, the estimator unchanged): never the 1e200 carried for hundreds of samples
    rng = np.random.default_rng(3)
    ys = 0.3 * rng.standard_normal(300)
    kw = dict(form=form, Ts=0.5, rho=1e-2 if form == "continuous" else 0.0)
    a, b = lqgltr.AdaptiveController(**kw), lqgltr.AdaptiveController(**kw)
    ua = [a.step(1e200 if t == 120 else y) for t, y in enumerate(ys)]
    ub = [b.step(float("nan") if t == 120 else y) for t, y in enumerate(ys)]
    assert ua[120] == 0.0
    assert ua == ub
    assert np.max(np.abs(ua)) < 1e6


def test_a_multivariable_controller_treats_a_measurement_above_the_data_limit_as_no_measurement():

    rng = np.random.default_rng(4)
    Y = 0.3 * rng.standard_normal((300, 2))
    a, b = lqgltr.AdaptiveController(p=2, form="shift", Ts=5.0), lqgltr.AdaptiveController(p=2, form="shift", Ts=5.0)
    ua = np.array([a.step([1e200, Y[t, 1]] if t == 120 else Y[t]) for t in range(300)])
    ub = np.array([b.step([np.nan, Y[t, 1]] if t == 120 else Y[t]) for t in range(300)])
    assert np.array_equal(ua, ub)
    assert np.all(ua[120] == 0.0) and np.max(np.abs(ua)) < 1e6


# ---------------------------------------------------------------- one estimator for every p

def test_p_channel_estimator_takes_sequences_and_refuses_bad_samples_with_typed_errors():
    est = lqgltr.Estimator(2, 2, p=2)
    for y, u in [([0.1, -0.2], [0.3, 0.0]), ((0.2, 0.1), (0.0, 0.1)), (np.array([0.0, 0.3]), np.array([0.1, 0.1]))]:
        eps = est.update(y, u)
        assert isinstance(eps, np.ndarray) and eps.shape == (2,)
    before = est.theta
    with pytest.raises(lqgltr.InvalidParameterError):
        est.update(["a", "b"], [0.0, 0.0])
    with pytest.raises(lqgltr.ShapeError):
        est.update([0.1, 0.2, 0.3], [0.0, 0.0])
    with pytest.raises(lqgltr.ShapeError):
        est.update(0.1, [0.0, 0.0])
    np.testing.assert_array_equal(est.theta, before)  # a refused sample leaves it unchanged
    # one channel stays scalar in and out
    one = lqgltr.Estimator(2, 2)
    assert isinstance(one.update(0.1, 0.2), float) and one.theta.shape == (4,)
    with pytest.raises(lqgltr.InvalidParameterError):
        one.update([0.1], [0.2])
    with pytest.raises(lqgltr.InvalidParameterError):
        lqgltr.Estimator(2, 2, p=0)
    with pytest.raises(lqgltr.InvalidParameterError):
        lqgltr.Estimator(2, 2, p=17)


def test_run_equals_estimate_and_model_is_the_shift_form_estimate():
    rng = np.random.default_rng(8)
    N = 300
    u = rng.standard_normal(N)
    y = np.zeros(N)
    for t in range(2, N):
        y[t] = 1.2 * y[t - 1] - 0.44 * y[t - 2] + 0.1 * u[t - 1] + 0.07 * u[t - 2] + 0.05 * rng.standard_normal()
    kw = dict(form="delta", Ts=0.5, forgetting=0.99)
    hist = lqgltr.Estimator(2, 2, **kw).run(y, u)
    assert hist.tobytes() == lqgltr.estimate(y, u, 2, 2, **kw).theta.tobytes()
    est = lqgltr.Estimator(2, 2, **kw)
    est.run(y, u)
    m = est.model(0.2, Ts=0.5)
    a, b, _ = est.shift_polynomials()
    assert isinstance(m, lqgltr.ARMAX) and m.sigma2 == 0.2 and m.Ts == 0.5
    np.testing.assert_array_equal(m.a, a)
    np.testing.assert_allclose(m.a, [-1.2, 0.44], atol=0.05)  # the plant, found
    # two channels: (d, p) estimates, a MimoARMAX model, theta round trip
    e2 = lqgltr.Estimator(1, 1, p=2, theta0=np.arange(8.0).reshape(4, 2))
    np.testing.assert_array_equal(e2.theta, np.arange(8.0).reshape(4, 2))
    e2.set_theta(np.ones((4, 2)))
    np.testing.assert_array_equal(e2.theta, np.ones((4, 2)))
    with pytest.raises(lqgltr.ShapeError):
        e2.set_theta(np.ones(8))
    mm = e2.model(np.eye(2) * 0.1, Ts=1.0)
    assert isinstance(mm, lqgltr.MimoARMAX) and mm.p == 2
    np.testing.assert_array_equal(mm.A[0], np.ones((2, 2)))  # A1 = Θᵀ's first block
    assert e2.run(np.zeros((5, 2)), np.zeros((5, 2))).shape == (5, 4, 2)
