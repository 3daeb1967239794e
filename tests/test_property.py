"""Property tests over the public Python API, the multivariable loop included.

The contract, for every input Hypothesis draws (shapes, dtypes, magnitudes from 1e-300
to 1e300, NaN/inf, integer extremes, bools, ``None``, strings, arbitrary objects):

    a finite, correct result, or a typed :class:`lqgltr.LqgltrError` with a message.

"Correct" is checked independently where it is cheap: a Riccati solution against its
own equation (NumPy residual) and closed-loop eigenvalues (NumPy), Kalman gains
against their defining formulas, pickling against the uninterrupted run.

Budget: the ``ci`` profile of ``tests/conftest.py`` (60 examples per test, derandomised);
``HYPOTHESIS_PROFILE=long pytest -m property`` runs 3000 per test.
"""

from __future__ import annotations

import math
import pickle

import numpy as np
import pytest
from hypothesis import assume, given
from hypothesis import strategies as st

import lqgltr
from lqgltr.errors import DivergenceError, LqgltrError
from lqgltr.riccati import _care_residual, _dare_residual

pytestmark = pytest.mark.property

# ------------------------------------------------------------------ strategies

# magnitudes 1e-300 ... 1e300, both signs, zero, and the specials
_wide = st.one_of(
    st.floats(min_value=-10.0, max_value=10.0, allow_nan=False),
    st.builds(lambda m, e, s: s * m * 10.0**e, st.floats(1.0, 9.99), st.integers(-300, 300), st.sampled_from([-1, 1])),
    st.sampled_from([0.0, -0.0, 5e-324, 1.7e308, -1.7e308]),
)
_special = st.sampled_from([math.nan, math.inf, -math.inf])
_entry = st.one_of(_wide, _wide, _wide, _special)
_scalar_junk = st.one_of(
    _entry, st.integers(-(2**70), 2**70), st.booleans(), st.none(), st.text(max_size=3),
    st.just(object()), st.complex_numbers(max_magnitude=10, allow_nan=False),
    st.sampled_from([np.float32(1.5), np.int8(-3), np.uint64(2**63), np.bool_(True), np.array(2.0)]),
)


def _matrix(rows, cols, elements=_entry):
    return st.lists(st.lists(elements, min_size=cols, max_size=cols), min_size=rows, max_size=rows).map(
        lambda x: np.array(x, dtype=float).reshape(rows, cols))


@st.composite
def riccati_data(draw, wild=True):
    n = draw(st.integers(1, 5))
    m = draw(st.integers(1, 3))
    el = _entry if wild else st.floats(-3, 3, allow_nan=False)
    a = draw(_matrix(n, n, el))
    b = draw(_matrix(n, m, el))
    cq = draw(_matrix(n, n, el))
    cr = draw(_matrix(m, m, el))
    with np.errstate(all="ignore"):
        q = cq @ cq.T
        r = cr @ cr.T + (0 if wild else 0.1) * np.eye(m)
    s = draw(st.one_of(st.none(), _matrix(n, m, st.floats(-1, 1, allow_nan=False))))
    return a, b, q, r, s


def _typed(exc):
    assert isinstance(exc, LqgltrError), f"untyped {type(exc).__name__}: {exc}"
    assert str(exc).strip(), f"{type(exc).__name__} without a message"


def _margin(kind, a, b, r, x, s):
    """Closed-loop stability margin of ``x``: ``1 - max|λ|`` (DARE), ``-max Re λ`` (CARE)."""
    n, m = b.shape
    s = np.zeros((n, m)) if s is None else s
    with np.errstate(all="ignore"):
        if kind == "dare":
            k = np.linalg.solve(r + b.T @ x @ b, b.T @ x @ a + s.T)
            lam = np.linalg.eigvals(a - b @ k)
            return float(1 - np.max(np.abs(lam)))
        k = np.linalg.solve(r, b.T @ x + s.T)
        lam = np.linalg.eigvals(a - b @ k)
        return float(-np.max(lam.real))


def _stabilising(kind, a, b, r, x, s):
    m = _margin(kind, a, b, r, x, s)
    return bool(m > -1e-9 * max(1.0, np.abs(x).max()))


# ------------------------------------------------------------------ Riccati


@pytest.mark.parametrize("kind", ["dare", "care"])
@given(data=riccati_data())
def test_riccati_finite_and_correct_or_typed(kind, data):
    a, b, q, r, s = data
    fn = lqgltr.dare if kind == "dare" else lqgltr.care
    try:
        x, info = fn(a, b, q, r, s=s, return_info=True)
    except LqgltrError as exc:
        _typed(exc)
        return
    except Exception as exc:  # noqa: BLE001 -- the contract is what is tested
        _typed(exc)
    assert np.all(np.isfinite(x)) and x.shape == a.shape
    assert np.isfinite(info.residual) and info.residual <= 1e-8
    with np.errstate(all="ignore"):
        try:
            res = (_dare_residual if kind == "dare" else _care_residual)(a, b, q, r, x, s)
            ok = _stabilising(kind, a, b, r, x, s)
        except np.linalg.LinAlgError:
            return
    if np.isfinite(res):  # NumPy's own evaluation may overflow where the solver's does not
        assert res <= 1e-6, res
        assert ok


@pytest.mark.parametrize("kind", ["dare", "care"])
@given(data=riccati_data(wild=False))
def test_riccati_well_scaled_data_solve_like_scipy(kind, data):
    a, b, q, r, s = data
    import scipy.linalg as sl
    solver = sl.solve_discrete_are if kind == "dare" else sl.solve_continuous_are
    try:
        xs = solver(a, b, q, r, s=s)
    except (np.linalg.LinAlgError, ValueError):
        return
    res_s = (_dare_residual if kind == "dare" else _care_residual)(a, b, q, r, xs, s)
    # a problem SciPy solves to 1e-12 with a closed-loop margin of 1e-6 or more
    assume(np.isfinite(res_s) and res_s < 1e-12 and _margin(kind, a, b, r, xs, s) > 1e-6)
    fn = lqgltr.dare if kind == "dare" else lqgltr.care
    x = fn(a, b, q, r, s=s)  # must not raise
    res = (_dare_residual if kind == "dare" else _care_residual)(a, b, q, r, x, s)
    assert res <= max(10 * res_s, 1e-13)
    assert _margin(kind, a, b, r, x, s) > 0


@given(F=_matrix(2, 2), H=_matrix(1, 2), sw=_entry, sv=_entry, ts=_scalar_junk)
def test_kalman_gains_finite_or_typed(F, H, sw, sv, ts):
    try:
        g = lqgltr.kalman_gains(F, H, abs(sw) * np.eye(2), [[sv]], Ts=ts)
    except LqgltrError as exc:
        _typed(exc)
        return
    except Exception as exc:  # noqa: BLE001
        _typed(exc)
    for v in (g.Kp, g.Kf, g.P, g.S) + ((g.Kp_delta, g.Kf_delta, g.F_delta) if g.Ts is not None else ()):
        assert np.all(np.isfinite(v))
    with np.errstate(all="ignore"):
        kf = g.P @ H.T @ np.linalg.inv(g.S)
    if np.all(np.isfinite(kf)):
        np.testing.assert_allclose(g.Kf, kf, rtol=1e-6, atol=1e-12 * max(1.0, np.abs(kf).max()))


# ------------------------------------------------------------------ scalar arguments


@given(name=st.sampled_from(["Ts", "rho", "mu", "forgetting", "P0", "hg_min", "u_max", "warmup", "excitation",
                             "order", "nc", "nmp_rho", "sigma2", "N", "seed", "decimate"]),
       value=_scalar_junk)
def test_simulate_any_scalar_argument_finite_or_typed(name, value):
    plant = lqgltr.ARMAX([-1.5, 0.7], [1.0, 0.5], sigma2=0.1, Ts=0.5)
    kw = dict(N=40, form="shift")
    kw[name] = value
    try:
        r = lqgltr.simulate(plant, **kw)
    except DivergenceError as exc:
        r = exc.result
        assert not any(np.isnan(v) for v in (r.var, r.ms, r.ms_u))
        return
    except LqgltrError as exc:
        _typed(exc)
        return
    except Exception as exc:  # noqa: BLE001
        _typed(exc)
    assert all(np.isfinite(v) for v in (r.var, r.ms, r.ms_u))
    assert np.all(np.isfinite(r.y)) and np.all(np.isfinite(r.u)) and np.all(np.isfinite(r.theta))


@given(form=st.sampled_from(["shift", "delta", "continuous"]), order=st.integers(1, 4),
       ts=st.floats(1e-3, 5.0), rho=st.one_of(st.none(), st.floats(1e-6, 10.0)),
       u_max=st.one_of(st.none(), st.floats(1e-3, 10.0)), warmup=st.integers(0, 30),
       seed=st.integers(0, 2**64 - 1), stop=st.integers(1, 80))
def test_controller_pickled_at_any_sample_continues_bit_for_bit(form, order, ts, rho, u_max, warmup, seed, stop):
    if form == "continuous" and rho is None:
        rho = 1e-3
    try:
        make = lambda: lqgltr.AdaptiveController(form=form, Ts=ts, order=order, rho=rho, u_max=u_max,  # noqa: E731
                                                  warmup=warmup, seed=seed)
        ref, ctl = make(), make()
    except LqgltrError as exc:
        _typed(exc)
        return
    ys = np.random.default_rng(seed % 2**32).standard_normal(stop + 60)
    want = [ref.step(y) for y in ys]
    got = [ctl.step(y) for y in ys[:stop]]
    back = pickle.loads(pickle.dumps(ctl))
    got += [back.step(y) for y in ys[stop:]]
    assert np.array_equal(np.array(got), np.array(want), equal_nan=True)


# ------------------------------------------------------------------ estimation and models


@given(n=st.integers(1, 60), na=st.integers(1, 3), nb=st.integers(1, 3), nc=st.integers(0, 2),
       method=st.sampled_from(["rls", "rplr", "rpem"]), form=st.sampled_from(["shift", "delta"]),
       scale=_wide, ts=st.floats(1e-3, 10.0), data=st.data())
def test_estimate_finite_or_typed(n, na, nb, nc, method, form, scale, ts, data):
    y = scale * np.array(data.draw(st.lists(st.floats(-10, 10), min_size=n, max_size=n)))
    u = np.array(data.draw(st.lists(_entry, min_size=n, max_size=n)))
    try:
        th = lqgltr.estimate(y, u, na, nb, nc, method=method, form=form, Ts=ts if form == "delta" else None).theta
    except LqgltrError as exc:
        _typed(exc)
        return
    except Exception as exc:  # noqa: BLE001
        _typed(exc)
    assert th.shape == (n, na + nb + nc) and np.all(np.isfinite(th))


@given(a=st.lists(_entry, min_size=0, max_size=5), b=st.lists(_entry, min_size=0, max_size=5),
       c=st.lists(st.floats(-0.9, 0.9), max_size=2), ts=_scalar_junk, sigma2=_scalar_junk)
def test_armax_finite_or_typed(a, b, c, ts, sigma2):
    try:
        m = lqgltr.ARMAX(a, b, c, sigma2=sigma2, Ts=ts)
        outs = [m.polynomials(), m.poles(), m.freqresp([0.1, 1.0])]
        if m.Ts is not None:
            g = m.innovation_form()
            outs += [g.F, g.G, g.H]
    except LqgltrError as exc:
        _typed(exc)
        return
    except Exception as exc:  # noqa: BLE001
        _typed(exc)
    for o in outs:
        for v in (o if isinstance(o, tuple) else (o,)):
            assert np.all(np.isfinite(np.asarray(v)))


@given(num=st.lists(st.floats(-10, 10), min_size=1, max_size=3),
       den=st.lists(st.floats(-10, 10), min_size=2, max_size=4), ts=_wide)
def test_from_continuous_finite_or_typed(num, den, ts):
    try:
        m = lqgltr.ARMAX.from_continuous(num, den, Ts=ts)
    except LqgltrError as exc:
        _typed(exc)
        return
    except Exception as exc:  # noqa: BLE001
        _typed(exc)
    assert np.all(np.isfinite(m.a)) and np.all(np.isfinite(m.b)) and np.any(m.b != 0)


# ------------------------------------------------------------------ the multivariable loop


@given(a=_matrix(2, 2), b=_matrix(2, 2),
       name=st.sampled_from(["Ts", "rho", "forgetting", "P0", "hg_min", "u_max", "warmup", "excitation", "order",
                             "N", "seed", "max_cond", "sigma2"]),
       value=_scalar_junk)
def test_mimo_simulate_finite_or_typed(a, b, name, value):
    # a 2 × 2 first-order ARX plant with wild coefficients, one wild scalar argument
    kw = dict(N=40, form="shift")
    kw[name] = value
    try:
        plant = lqgltr.mimo.MimoARMAX(a[None], b[None], Sigma=0.01, Ts=1.0)
        # lqgltr.simulate dispatches here; max_cond is this function's own keyword
        r = lqgltr.simulate(plant, **kw)
    except DivergenceError as exc:
        r = exc.result
        assert not any(np.isnan(np.asarray(v)).any() for v in (r.var, r.ms, r.ms_u))
        return
    except Exception as exc:  # noqa: BLE001
        _typed(exc)
        return
    assert all(np.all(np.isfinite(v)) for v in (r.var, r.ms, r.ms_u))
    assert np.all(np.isfinite(r.y)) and np.all(np.isfinite(r.u)) and np.all(np.isfinite(r.theta))


@given(method=st.sampled_from(["rls", "rplr", "rpem"]), form=st.sampled_from(["shift", "delta"]),
       data=st.lists(st.tuples(_entry, _entry, _entry, _entry), min_size=1, max_size=30))
def test_mimo_estimator_update_is_finite_or_a_dropped_sample(method, form, data):
    # documented contract of update: the prediction errors, finite, or NaN for a sample
    # that was dropped (non-finite data, or an update that would overflow) and counted
    nc = 0 if method == "rls" else 1
    est = lqgltr.Estimator(2, 2, nc, method=method, form=form, Ts=0.5 if form == "delta" else None, p=2)
    dropped = 0
    for y1, y2, u1, u2 in data:
        try:
            e = est.update(np.array([y1, y2]), np.array([u1, u2]))
        except Exception as exc:  # noqa: BLE001
            _typed(exc)
            return
        if np.isnan(e).any():
            assert np.isnan(e).all()
            dropped += 1
        else:
            assert np.all(np.isfinite(e))
        assert np.all(np.isfinite(est.theta)) and np.all(np.isfinite(est.P))
    assert est.n_skipped == dropped


@given(
    method=st.sampled_from([("rls", 0), ("rplr", 1), ("rpem", 1)]),
    form=st.sampled_from([("shift", None), ("delta", 0.5), ("delta", 0.05)]),
    where=st.integers(0, 59),
    which=st.sampled_from(["y", "u", "both"]),
    excess=st.floats(1.0, 1e150, allow_nan=False),
    sign=st.sampled_from([1.0, -1.0]),
    seed=st.integers(0, 2**32 - 1),
)
def test_an_outlier_above_the_data_limit_leaves_the_estimator_as_if_it_never_came(method, form, where, which,
                                                                                   excess, sign, seed):
    (m, nc), (f, ts) = method, form
    rng = np.random.default_rng(seed)
    data = rng.standard_normal((60, 2))
    a = lqgltr.Estimator(2, 2, nc, method=m, form=f, Ts=ts)
    b = lqgltr.Estimator(2, 2, nc, method=m, form=f, Ts=ts)
    big = sign * min(np.nextafter(a.data_limit, np.inf) * excess, np.finfo(float).max)
    for t, (y, u) in enumerate(data):
        if t == where:
            yy, uu = (big if which in ("y", "both") else y), (big if which in ("u", "both") else u)
            assert np.isnan(a.update(yy, uu))
        a.update(y, u)
        b.update(y, u)
    assert a.n_skipped == 1 and a.n_overflowed == 1 and b.n_skipped == 0
    assert np.array_equal(a.theta, b.theta) and np.array_equal(a.P, b.P)
