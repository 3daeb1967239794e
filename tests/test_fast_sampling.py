"""The fast-sampling study (``lqgltr.fast_sampling``, ``docs/fast_sampling.md``): its
numerical measures checked against independent computations (perturbed roots, NumPy's
SVD, SciPy's Riccati solvers, the residual of the 50-digit references), and the study's
table against the Monte Carlo runs it summarises."""

import numpy as np
import pytest
import scipy.linalg as sl

import lqgltr
from lqgltr import fast_sampling as fs
from lqgltr.errors import InvalidParameterError


@pytest.mark.parametrize("Ts", [0.5, 0.02, 0.001])
def test_pole_condition_bounds_what_a_perturbation_of_the_coefficients_does(Ts):
    # relative perturbations of size eps of every coefficient: the continuous poles move
    # by at most kappa * eps (relative), and a random one comes within a factor of it
    F = fs.plant().sample(Ts)[0].F
    n = F.shape[0]
    rng = np.random.default_rng(1)
    eps = 1e-13 if Ts < 0.01 else 1e-10
    got = fs.pole_condition(Ts)
    for form in ("shift", "delta"):
        c = np.poly(F) if form == "shift" else np.poly((F - np.eye(n)) / Ts)
        cont = (lambda r: np.log(r.astype(complex)) / Ts) if form == "shift" else (lambda r: r)
        p0 = np.sort_complex(cont(np.roots(c)))
        worst = 0.0
        for _ in range(200):
            c1 = c.copy()
            c1[1:] *= 1 + eps * rng.choice([-1.0, 1.0], n)
            p1 = np.sort_complex(cont(np.roots(c1)))
            worst = max(worst, np.max(np.abs(p1 - p0) / np.abs(p0)) / eps)
        kappa = 10 ** got[form]
        assert worst <= 1.05 * kappa, (form, worst, kappa)
        assert worst >= kappa / 20, (form, worst, kappa)
    # the shift coefficients lose digits as Ts shrinks, the delta ones do not
    if Ts == 0.001:
        assert got["shift"] > 8 and got["delta"] < 2


def test_regressor_condition_is_the_condition_of_the_scaled_regressors():
    rng = np.random.default_rng(2)
    Ts, N = 0.05, 400
    y, u = rng.normal(size=N).cumsum() * 0.1, rng.normal(size=N)
    got = fs.regressor_condition(y, u, Ts)
    # the shift regressor [-y[t-1], -y[t-2], u[t-1], u[t-2]] for t = 2 … N-1
    phi = np.column_stack([-y[1:-1], -y[:-2], u[1:-1], u[:-2]])
    phi = phi / np.linalg.norm(phi, axis=0)
    assert got["shift"] == pytest.approx(np.log10(np.linalg.cond(phi.T @ phi)), abs=1e-6)
    # the delta regressor [-δy, -y, δu, u] at t-2
    dy, du = (y[1:] - y[:-1]) / Ts, (u[1:] - u[:-1]) / Ts
    phi = np.column_stack([-dy[:N - 2], -y[:N - 2], du[:N - 2], u[:N - 2]])
    phi = phi / np.linalg.norm(phi, axis=0)
    assert got["delta"] == pytest.approx(np.log10(np.linalg.cond(phi.T @ phi)), abs=1e-6)
    # units do not matter; a collinear input does
    assert fs.regressor_condition(y, 1e3 * u, Ts) == pytest.approx(got, abs=1e-9)
    collinear = fs.regressor_condition(y, np.r_[0.0, -y[:-1]], Ts)
    assert collinear["shift"] > 14


def test_the_mpmath_references_solve_their_equations():
    import mpmath as mp

    rng = np.random.default_rng(3)
    n = 3
    A = rng.normal(size=(n, n)) * 0.5
    B = rng.normal(size=(n, 1))
    Q, R = np.eye(n), np.array([[0.1]])
    with mp.workdps(50):
        m = lambda a: mp.matrix(a.tolist())  # noqa: E731
        Xd = fs._mp_newton(m(A), m(B), m(Q), m(R), sl.solve_discrete_are(A, B, Q, R), discrete=True)
        res = m(A).T * Xd * m(A) - Xd + m(Q) - m(A).T * Xd * m(B) * mp.inverse(m(R) + m(B).T * Xd * m(B)) \
            * m(B).T * Xd * m(A)
        assert mp.mnorm(res, 1) < mp.mpf(10) ** -40
        Ac = A - 2 * np.eye(n)
        Xc = fs._mp_newton(m(Ac), m(B), m(Q), m(R), sl.solve_continuous_are(Ac, B, Q, R), discrete=False)
        res = m(Ac).T * Xc + Xc * m(Ac) + m(Q) - Xc * m(B) * mp.inverse(m(R)) * m(B).T * Xc
        assert mp.mnorm(res, 1) < mp.mpf(10) ** -40
        # SciPy's solutions agree with the references to many digits (an independent check)
        assert fs._digits(sl.solve_discrete_are(A, B, Q, R), Xd) > 10
        assert fs._digits(sl.solve_continuous_are(Ac, B, Q, R), Xc) > 10


@pytest.mark.parametrize("Ts", [0.5, 0.001])
def test_the_package_solvers_keep_their_digits_at_every_rate(Ts):
    got = fs.riccati_digits(Ts)
    assert set(got) == {"shift", "delta", "continuous"}
    for form, (digits, log_cond) in got.items():
        assert digits > 12, (form, digits)
        assert 0 < log_cond < 8


def test_the_study_summarises_its_monte_carlo_runs(tmp_path):
    rates, seeds, duration = (0.5, 0.02), 3, 60.0
    df = fs.study(rates, seeds=seeds, duration=duration, progress=False)
    assert len(df) == len(rates) * 3 and set(df["form"]) == set(fs.FORMS)
    p = fs.plant()
    for r in df.itertuples():
        N = int(round(duration / r.Ts))
        assert r.N == N
        assert r.S == p.sample(r.Ts)[1][0, 0] and r.open_loop == p.output_variance(r.Ts)[0, 0]
        mc = lqgltr.monte_carlo(p, seeds=range(seeds), Ts=r.Ts, form=r.form, N=N, window=(N // 3 + 1, N))
        assert r.var_median == np.median(mc.var) and r.var_max == np.max(mc.var)
        assert r.var_over_S == r.var_median / r.S
        assert r.ms_u_median == np.median(mc.ms_u) and r.diverged == mc.diverged.sum() == 0
        assert r.small_hg == mc.safeguards["small_hg"] / (seeds * N)
        assert r.riccati_digits == fs.riccati_digits(r.Ts)[r.form][0]
    text = fs.report_section(df, seeds=seeds)
    for Ts in rates:
        for form in fs.FORMS:
            assert f"| {Ts:g} | " in text and f"| {form} |" in text
    assert "0 of 18 runs diverged" in text
    path = tmp_path / "fs.png"
    fs.write_figure(df, str(path), dpi=40)
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize("kw, match", [({"rates": (0.5, 0.0)}, "Ts"), ({"rates": (-1.0,)}, "Ts"),
                                       ({"seeds": 0}, "seeds"), ({"duration": 0.0}, "duration"),
                                       ({"forms": ("shift", "z")}, "form")])
def test_bad_study_arguments_are_refused_before_any_run(kw, match):
    with pytest.raises(InvalidParameterError, match=match):
        fs.study(progress=False, **kw)


def test_the_loop_stays_within_a_stated_factor_of_the_least_variance():
    # the study's own settings: 5 rates x 3 forms x 8 seeds, 300 s of plant each.
    # Every form at Ts >= 0.1 within 3.5 S; delta and the continuous design within 15 S at
    # every rate (shift is not: at Ts = 1e-3 its median is above the open loop's,
    # docs/fast_sampling.md "What limits the loop at fast sampling")
    df = fs.study(seeds=8, progress=False)
    assert df["diverged"].sum() == 0
    for r in df.itertuples():
        assert r.var_over_S > 0.9, r
        if r.Ts >= 0.1:
            assert r.var_over_S < 3.5, r
        if r.form != "shift":
            assert r.var_over_S < 15, r
