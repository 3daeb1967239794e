"""Tests of the peer Riccati collections themselves (tests/riccati_peers.py).

Not a test of lqgltr's solvers: it checks that the cases load, are finite and
consistently shaped, that the random draws are reproducible, that the exact
solutions attached to the cases solve them, and that SciPy reproduces its own
documented results on its own cases -- so that the collection is known to be
the problems it claims to be.  benches/riccati_peers.py measures the solvers.
"""

from __future__ import annotations

import importlib.util
import pathlib

import numpy as np
import pytest
import riccati_peers as rp
import scipy.linalg as sl

from lqgltr.riccati import _care_residual, _dare_residual

SCIPY = rp.scipy_cases()
FIXED = SCIPY + rp.mequations_fixed()
BY_NAME = {c["name"]: c for c in FIXED}
RANDOM = list(rp.mequations_random(range(2)))


def _hermitian(m):
    return np.allclose(m, m.conj().T, rtol=0, atol=1e-12 * max(1.0, np.abs(m).max()))


def test_names_unique_and_counts():
    names = [c["name"] for c in FIXED + RANDOM]
    assert len(names) == len(set(names))
    kinds = {(c["group"], c["kind"]) for c in FIXED}
    assert ("scipy-carex", "care") in kinds and ("scipy-darex", "dare") in kinds
    # 20 CAREX, 4 user DARE + 15 DAREX (+2 with S), 9 generalized / special
    assert len(SCIPY) + len(rp.unavailable()) == 20 + 19 + 2 + 8
    assert len(RANDOM) == 2 * len(rp.ME_CONFIGS) * len(rp.ME_PATTERNS)


@pytest.mark.parametrize("case", FIXED + RANDOM, ids=lambda c: c["name"])
def test_case_well_formed(case):
    a, b, q, r, s, e = (case[k] for k in ("a", "b", "q", "r", "s", "e"))
    n, m = b.shape
    assert case["kind"] in ("care", "dare") and case["expect"] in ("solve", "refuse", "boundary")
    assert a.shape == (n, n) and q.shape == (n, n) and r.shape == (m, m)
    assert s is None or s.shape == (n, m)
    assert e is None or e.shape == (n, n)
    for x in (a, b, q, r, s, e, case["x_ref"]):
        assert x is None or (x.ndim == 2 and np.all(np.isfinite(x)))
    assert _hermitian(q) and _hermitian(r)
    assert isinstance(case["note"], str) and case["source"]


def test_random_draws_reproducible():
    for pat in ("ared(A,B,R,0)", "garec(A,E,B,G,R,Q,S)"):
        c1 = rp.mequations_case(pat, 20, 10, 10, 7)
        c2 = rp.mequations_case(pat, 20, 10, 10, 7)
        c3 = rp.mequations_case(pat, 20, 10, 10, 8)
        for k in ("a", "b", "q", "r", "s", "e"):
            assert (c1[k] is None and c2[k] is None) or np.array_equal(c1[k], c2[k])
        assert not np.array_equal(c1["a"], c3["a"])
    # Q = C'C with C of p < n rows, R = R1 R1' positive definite, G = BB' as an input block
    c = rp.mequations_case("arec(A,B,R,Q)", 20, 10, 10, 0)
    assert np.linalg.matrix_rank(c["q"]) == 10 and c["singular_q"]
    assert np.all(np.linalg.eigvalsh(c["r"]) > 0)
    c = rp.mequations_case("arec(A,B,G,R,Q,S)", 5, 3, 1, 0)
    assert c["b"].shape == (5, 2) and np.array_equal(c["b"][:, 0], c["b"][:, 1])
    assert np.array_equal(c["s"][:, 0], np.zeros(5))


@pytest.mark.parametrize("name", [c["name"] for c in FIXED if c["x_ref"] is not None])
def test_exact_solutions_solve_their_case(name):
    case = BY_NAME[name]
    assert rp.relative_residual(case, case["x_ref"]) < 1e-14
    _, margin, stab = rp.closed_loop(case, case["x_ref"])
    if case["expect"] == "boundary":  # CAREX #11: closed loop +-i
        assert abs(margin) < 1e-12
    else:
        assert stab, margin


def test_residual_matches_the_package_definition():
    for name in ("scipy:carex04", "scipy:carex08", "scipy:darex06", "scipy:darex13"):
        case = BY_NAME[name]
        solve = sl.solve_discrete_are if case["kind"] == "dare" else sl.solve_continuous_are
        x = solve(case["a"], case["b"], case["q"], case["r"])
        ours = (_dare_residual if case["kind"] == "dare" else _care_residual)(
            case["a"], case["b"], case["q"], case["r"], x)
        assert rp.relative_residual(case, x) == pytest.approx(ours, rel=1e-6, abs=1e-300)


def _scipy_abs_residual(case, x):
    """The residual matrix of SciPy's own tests (generalized form), max |entry|."""
    a, b, q, r = case["a"], case["b"], case["q"], case["r"]
    n, m = b.shape
    e = np.eye(n) if case["e"] is None else case["e"]
    s = np.zeros((n, m)) if case["s"] is None else case["s"]
    h = lambda z: z.conj().T  # noqa: E731
    if case["kind"] == "care":
        w = h(e) @ x @ b + s
        res = h(a) @ x @ e + h(e) @ x @ a + q - w @ np.linalg.solve(r, h(w))
    else:
        w = h(a) @ x @ b + s
        res = h(a) @ x @ a - h(e) @ x @ e + q - w @ np.linalg.solve(r + h(b) @ x @ b, h(w))
    return float(np.abs(res).max())


@pytest.mark.parametrize("name", [c["name"] for c in SCIPY
                                  if c["scipy_atol"] is not None and not c["scipy_xfail"]])
def test_scipy_reproduces_its_own_results(name):
    case = BY_NAME[name]
    solve = sl.solve_discrete_are if case["kind"] == "dare" else sl.solve_continuous_are
    kw = {k: case[k] for k in ("e", "s") if case[k] is not None}
    x = solve(case["a"], case["b"], case["q"], case["r"], **kw)
    assert _scipy_abs_residual(case, x) <= case["scipy_atol"]
    if case["x_ref"] is not None and case["expect"] == "solve":
        err = np.linalg.norm(x - case["x_ref"]) / np.linalg.norm(case["x_ref"])
        assert err < 1e-6 if name == "scipy:darex14" else err < 1e-10


def test_scipy_solves_carex1_to_its_reference():
    case = BY_NAME["scipy:carex01"]
    x = sl.solve_continuous_are(case["a"], case["b"], case["q"], case["r"])
    np.testing.assert_allclose(x, [[2, 1], [1, 2]], rtol=1e-13)


def test_must_fail_cases_fail_in_scipy():
    for name in ("scipy:care-infeasible", "me:arec-not-dichotomic", "me:arec-no-solution"):
        case = BY_NAME[name]
        assert case["expect"] == "refuse"
        with pytest.raises(np.linalg.LinAlgError):
            sl.solve_continuous_are(case["a"], case["b"], case["q"], case["r"])


def test_native_support_flags():
    assert rp.supported_by_native(BY_NAME["scipy:darex01"]) == (True, "")
    for name in ("scipy:gcare-random-s1", "scipy:dare-gh23336"):
        assert rp.supported_by_native(BY_NAME[name]) == (True, "")
    ok, why = rp.supported_by_native(BY_NAME["scipy:dare-complex-a"])
    assert not ok and "complex" in why


def test_bench_script_evaluates_a_case():
    # the record format of benches/riccati_peers.py, not the solver's verdict
    path = pathlib.Path(__file__).resolve().parent.parent / "benches" / "riccati_peers.py"
    spec = importlib.util.spec_from_file_location("bench_riccati_peers", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    for name in ("scipy:darex03", "scipy:gdare-random-s1"):
        rec = mod.evaluate(BY_NAME[name])
        assert rec["scipy"]["status"] == "ok"
        assert {"native", "pkg", "verdict"} <= set(rec)
    assert rec["native"]["status"] == "ok"
    rec = mod.evaluate(BY_NAME["scipy:dare-complex-a"])
    assert rec["native"]["status"] == "skipped"
