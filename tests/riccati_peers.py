"""Riccati problems from peers' own test suites.

Two collections, as plain case records (no solver is run here):

* **SciPy's benchmark cases** -- the CARE / DARE problems of SciPy's
  ``scipy/linalg/tests/test_solvers.py`` (``TestSolveContinuousAre``,
  ``TestSolveDiscreteAre``, ``test_solve_generalized_continuous_are``,
  ``test_solve_generalized_discrete_are``, ``test_infeasible``, gh-23336),
  read at scipy/scipy commit 3dbf660a919b1479cdf30d533176053b428d08d3.
  Most are the CAREX / DAREX benchmark collections of P. Benner, A. J. Laub,
  V. Mehrmann, "A collection of benchmark examples for the numerical solution
  of algebraic Riccati equations I: continuous-time case" (TU Chemnitz-Zwickau
  SPC 95_22, 1995) and "... II: discrete-time case" (SPC 95_23, 1995), with
  their default parameters; "CAREX #k" / "DAREX #k" below is the example
  number k of those reports (the index of their ``carex.m`` / ``darex.m``
  generators, the numbering SciPy's comments use).  Exact solutions, where
  the collection gives one, are attached as ``x_ref``.  SciPy's own verdicts
  are kept: ``scipy_xfail`` is the reason string of the cases SciPy marks as
  known failures, ``scipy_atol`` the absolute residual tolerance its test
  asserts.  The five large CAREX examples (#6, #15, #18, #19, #20) and the
  user-reported generalized DARE of 2017-01-20 are data files that SciPy
  ships with its tests; they are read from the installed SciPy
  (``scipy/linalg/tests/data/*.npz``) and left out, with a note in
  :func:`unavailable`, when that SciPy does not ship its tests.

* **MatrixEquations.jl's random test patterns** -- the real-valued calls of
  ``arec`` / ``garec`` / ``ared`` / ``gared`` in ``test/test_riccati.jl`` of
  andreasvarga/MatrixEquations.jl (commit
  7a8c6116271f72ccd9b3e5b98d10f416d1ef5292), drawn the way that file draws
  them (``A = randn(n, n)``, ``E, B, C, R1 = rand(...)``, ``S = rand(n, m)/100``,
  ``Q = C'C`` with ``C`` of ``p < n`` rows -- a singular ``Q`` --,
  ``R = R1 R1'``, ``G = B B'``) but with numpy's ``default_rng(seed)``, so that
  a case is reproduced by ``(pattern, n, p, m, seed)``; its dimensions are
  ``(n, p, m) = (20, 10, 10)`` and ``(5, 3, 1)``.  Its fixed "scaling"
  examples (Petkov et al. 1998, Gudmundsson et al. 1992, a badly scaled 4 x 4
  problem) and its two must-fail calls are :func:`mequations_fixed`.

A case is a ``dict`` with the keys ``name, kind ("care" | "dare"), a, b, q, r,
s, e, note`` -- ``s`` the cross term (``n x m``) and ``e`` the descriptor
matrix, ``None`` when absent -- and the extra keys ``group, source, x_ref,
scipy_xfail, scipy_atol, expect`` and, for random cases, ``pattern, seed,
n, p, m, singular_q``.  ``expect`` is ``"solve"``, ``"refuse"`` (there is no
solution: a solver must raise) or ``"boundary"`` (a solution exists but none
is stabilising: raising, or an X flagged as not stabilising, are both right).  The equations are SciPy's:

    CARE  A'XE + E'XA - (E'XB + S) R^-1 (B'XE + S') + Q = 0
    DARE  A'XA - E'XE - (A'XB + S) (R + B'XB)^-1 (B'XA + S') + Q = 0

:func:`relative_residual` extends the package's own relative residual
(``lqgltr.riccati._dare_residual`` / ``_care_residual``) to ``S`` and ``E``;
:func:`closed_loop` gives the closed-loop eigenvalues and whether they are
stabilising.  ``benches/riccati_peers.py`` runs every case.
"""

from __future__ import annotations

import pathlib

import numpy as np
import scipy
import scipy.linalg

__all__ = [
    "SCIPY_SOURCE",
    "MEQ_SOURCE",
    "ME_CONFIGS",
    "ME_PATTERNS",
    "scipy_cases",
    "unavailable",
    "mequations_case",
    "mequations_random",
    "mequations_fixed",
    "all_cases",
    "relative_residual",
    "closed_loop",
    "supported_by_native",
]

SCIPY_SOURCE = "scipy/scipy@3dbf660a919b1479cdf30d533176053b428d08d3:scipy/linalg/tests/test_solvers.py"
MEQ_SOURCE = "andreasvarga/MatrixEquations.jl@7a8c6116271f72ccd9b3e5b98d10f416d1ef5292:test/test_riccati.jl"
CAREX = "Benner/Laub/Mehrmann 1995, CAREX"
DAREX = "Benner/Laub/Mehrmann 1995, DAREX"


def _mat(x, *, column=False):
    if x is None:
        return None
    arr = np.array(x)
    arr = arr.astype(complex if np.iscomplexobj(arr) else float)
    if arr.ndim == 0:
        arr = arr.reshape(1, 1)
    elif arr.ndim == 1:
        arr = arr.reshape(-1, 1) if column else arr.reshape(1, -1)
    return np.ascontiguousarray(arr)


def _case(name, kind, a, b, q, r, s=None, e=None, note="", *, group, source,
          x_ref=None, scipy_xfail=None, scipy_atol=None, expect="solve", **extra):
    rec = dict(
        name=name, kind=kind,
        a=_mat(a), b=_mat(b, column=True), q=_mat(q), r=_mat(r),
        s=_mat(s, column=True), e=_mat(e), note=note,
        group=group, source=source, x_ref=_mat(x_ref),
        scipy_xfail=scipy_xfail, scipy_atol=scipy_atol, expect=expect,
    )
    rec.update(extra)
    return rec


# ---------------------------------------------------------------- SciPy data

_MISSING: list[str] = []


def _scipy_data(stem):
    """Arrays of ``scipy/linalg/tests/data/<stem>_data.npz`` of the installed SciPy, or None."""
    path = pathlib.Path(scipy.__file__).parent / "linalg" / "tests" / "data" / f"{stem}_data.npz"
    if not path.is_file():
        return None
    with np.load(path) as z:
        return {k: np.array(z[k]) for k in z.files}


def unavailable():
    """Names of SciPy cases left out because the installed SciPy ships no test data."""
    scipy_cases()
    return sorted(set(_MISSING))


def _dec(d):
    """SciPy's ``assert_array_almost_equal(decimal=d)`` as an absolute tolerance."""
    return None if d is None else 1.5 * 10.0 ** (-d)


def _carex():
    """SciPy's ``TestSolveContinuousAre.cases``: CAREX #1 ... #20, default parameters."""
    out = []

    def add(k, a, b, q, r, *, dec, xfail=None, note="", x_ref=None, data=None, expect="solve"):
        name = f"scipy:carex{k:02d}"
        if data is not None:
            d = _scipy_data(data)
            if d is None:
                _MISSING.append(name)
                return
            a, b, q, r = d["A"], d["B"], d["Q"], d["R"]
        out.append(_case(name, "care", a, b, q, r, note=note, group="scipy-carex",
                         source=f"{CAREX} #{k}; {SCIPY_SOURCE} (TestSolveContinuousAre)",
                         x_ref=x_ref, scipy_xfail=xfail, scipy_atol=_dec(dec), expect=expect))

    z = np.zeros
    # CAREX #1: double integrator (Laub 1979, Ex. 1)
    add(1, [[0, 1], [0, 0]], [0, 1], np.diag([1.0, 2.0]), 1, dec=14,
        x_ref=[[2, 1], [1, 2]])
    # CAREX #2: uncontrollable-unobservable data
    add(2, [[4, 3], [-4.5, -3.5]], [1, -1], [[9, 6], [6, 4]], 1, dec=12,
        x_ref=(1 + np.sqrt(2)) * np.array([[9, 6], [6, 4]]))
    # CAREX #3: gyroscope, 4 states, 2 inputs
    add(3,
        [[0, 1, 0, 0], [0, -1.89, 0.39, -5.53], [0, -0.034, -2.98, 2.43],
         [0.034, -0.0011, -0.99, -0.21]],
        [[0, 0], [0.36, -1.6], [-0.95, -0.032], [0.03, 0]],
        [[2.313, 2.727, 0.688, 0.023], [2.727, 4.271, 1.148, 0.323],
         [0.688, 1.148, 0.313, 0.102], [0.023, 0.323, 0.102, 0.083]],
        np.eye(2), dec=13)
    # CAREX #4: binary distillation column, n = 8
    sub = np.array([0.522, 0.522, 0.522, 0.922, 0.922, 0.922, 0.922])
    sup = np.array([0.529, 0.596, 0.596, 0.718, 0.799, 0.901, 1.021])
    dia = np.array([-0.991, -1.051, -1.118, -1.548, -1.64, -1.721, -1.823, -1.943])
    q_off = np.array([[0.5, 0, 0, 0.1], [0.1, 0, 0, 0], [0, 0.5, 0, 0], [0, 0, 0, 0]])
    add(4, np.diag(dia) + np.diag(sup, 1) + np.diag(sub, -1),
        0.001 * np.array([[3.84, 4.00, 37.60, 3.08, 2.36, 2.88, 3.08, 3.00],
                          [-2.88, -3.04, -2.80, -2.32, -3.32, -3.82, -4.12, -3.96]]).T,
        np.block([[np.eye(4), q_off], [q_off.T, 0.1 * np.eye(4)]]), np.eye(2), dec=14)
    # CAREX #5: tubular ammonia reactor, n = 9, m = 3
    a5 = z((9, 9))
    a5[:5, [0, 1, 4, 8]] = [[-4.019, 5.120, -2.082, 0.870], [-0.346, 0.986, -2.340, 0.970],
                            [-7.909, 15.407, -6.450, 2.680], [-21.816, 35.606, -17.800, 7.390],
                            [-60.196, 98.188, -53.008, 20.400]]
    a5[2, 2], a5[3, 2], a5[3, 3], a5[4, 2], a5[4, 3] = -4.069, -0.339, -3.870, -7.907, 0.340
    a5[5, [4, 5, 7]] = [94.0, -147.2, 53.2]
    a5[6, [5, 6]] = [94.0, -147.2]
    a5[7, [5, 7]] = [12.8, -31.6]
    a5[8, [4, 7, 8]] = [12.8, 18.8, -31.6]
    b5 = z((9, 3))
    b5[:5, 0] = [0.010, 0.003, 0.009, 0.024, 0.068]
    b5[:5, 1] = [-0.011, -0.021, -0.059, -0.162, -0.445]
    b5[0, 2] = -0.151
    add(5, a5, b5, np.eye(9), np.eye(3), dec=11)
    # CAREX #6: J-100 jet engine, n = 30 (SciPy data file)
    add(6, None, None, None, None, dec=6, data="carex_6")
    # CAREX #7: Arnold/Laub, eps = 1e-6 (G = eps^2 e1 e1')
    eps = 1e-6
    s7 = np.sqrt(1 + eps**2)
    add(7, [[1, 0], [0, -2]], [eps, 0], np.ones((2, 2)), 1, dec=None,
        xfail="Bad residual accuracy",
        x_ref=[[(1 + s7) / eps**2, 1 / (2 + s7)], [1 / (2 + s7), (1 - eps**2 / (2 + s7) ** 2) / 4]])
    # CAREX #8: nearly singular R = [[1+eps, 1], [1, 1]]; SciPy uses eps = 1e-6
    # (the collection's default is 1e-8)
    add(8, np.diag([-0.1, -0.02]), [[0.1, 0], [0.001, 0.01]], [[100, 1000], [1000, 10000]],
        np.ones((2, 2)) + np.diag([1e-6, 0]), dec=5,
        note="R = [[1+1e-6, 1], [1, 1]] (cond 4e6)")
    # CAREX #9: A = [[0, d], [0, 0]], d = 1e6
    d9 = 1e6
    s9 = np.sqrt(1 + 2 * d9)
    add(9, [[0, d9], [0, 0]], [0, 1], np.eye(2), 1, dec=7, x_ref=[[s9 / d9, 1], [1, s9]])
    # CAREX #10: A = [[1+d, 1], [1, 1+d]], d = 1e-7; SciPy takes Q = I (the
    # collection has Q = d^2 I and an exact X), so no x_ref here
    add(10, [[1.0000001, 1], [1, 1.0000001]], np.eye(2), np.eye(2), np.eye(2), dec=14,
        note="Q = I as in SciPy (the collection has Q = d^2 I)")
    # CAREX #11: indefinite Q, d = 0
    # closed loop of the exact X: A - BB'X = [[0, -1], [1, 0]], eigenvalues +-i,
    # so no stabilising solution exists; SciPy's test checks the residual only
    add(11, [[3, 1], [4, 2]], [1, 1], [[-11, -5], [-5, -2]], 1, dec=14,
        x_ref=[[2, 1], [1, 1]], expect="boundary",
        note="Q indefinite; Hamiltonian eigenvalues +-i: X exists, none is stabilising")
    # CAREX #12: A = d V diag(1,2,3) V, V = I - (2/3) 11', d = 1e6
    v = np.eye(3) - (2 / 3) * np.ones((3, 3))
    d12 = 1e6
    x12 = [d12**2 + np.sqrt(1 + d12**4), 2 * d12**2 + np.sqrt(d12 + 4 * d12**4),
           3 * d12**2 + d12 * np.sqrt(1 + 9 * d12**2)]
    q12 = v @ np.diag([1 / d12, 1, d12]) @ v
    add(12, d12 * (v @ np.diag([1.0, 2.0, 3.0]) @ v), np.eye(3), (q12 + q12.T) / 2,
        d12 * np.eye(3), dec=None, xfail="Bad Residual Accuracy",
        x_ref=v @ np.diag(x12) @ v)
    # CAREX #13: stiff, d = 1e-6
    add(13, [[0, 0.4, 0, 0], [0, 0, 0.345, 0], [0, -0.524e6, -0.465e6, 0.262e6], [0, 0, 0, -1e6]],
        [0, 0, 0, 1e6], np.diag([1.0, 0, 1, 0]), 1, dec=9)
    # CAREX #14: eigenvalues near the imaginary axis, d = 1e-6
    d14 = 1e-6
    add(14, [[-d14, 1, 0, 0], [-1, -d14, 0, 0], [0, 0, d14, 1], [0, 0, -1, d14]],
        np.ones(4), np.ones((4, 4)), 1, dec=14)
    # CAREX #15: string of high-speed vehicles, l = 20 (n = 39; SciPy data file)
    add(15, None, None, None, None, dec=13, data="carex_15")
    # CAREX #16: circulant, n = 64; exact X from the FFT of the symbol
    n16 = 64
    a16 = np.diag(np.ones(n16 - 1), -1) - 2 * np.eye(n16) + np.diag(np.ones(n16 - 1), 1)
    a16[0, -1] = a16[-1, 0] = 1
    cv = np.cos(2 * np.pi * np.arange(n16) / n16)
    su = -2 + 2 * cv + np.sqrt(5 - 8 * cv + 4 * cv**2)
    add(16, a16, np.eye(n16), np.eye(n16), np.eye(n16), dec=14,
        x_ref=np.real(scipy.linalg.toeplitz(np.fft.fft(su) / n16)))
    # CAREX #17: shift matrix, n = 21 (only X[0, n-1] = 1 is known)
    n17 = 21
    add(17, np.diag(np.ones(n17 - 1), 1), np.eye(n17)[:, ::-1][:, :1],
        np.diag(np.eye(n17)[0]), 1, dec=None, xfail="Bad Residual Accuracy")
    # CAREX #18: heat flow (Rosen/Wang), n = 100 (SciPy data file)
    add(18, None, None, None, None, dec=12, data="carex_18")
    # CAREX #19: coupled springs, dashpots and masses, l = 30 (n = 60; data file)
    add(19, None, None, None, None, dec=None, xfail="Bad Residual Accuracy", data="carex_19")
    # CAREX #20: string of vehicles, n = 421, m = 211 (data file)
    add(20, None, None, None, None, dec=None, xfail="Bad Residual Accuracy", data="carex_20")
    return out


# SciPy's DARE tolerances: max_tol = 1.5e-min_decimal, with its two relaxations
_DARE_DEC = (12, 14, 13, 14, 13, 16, 18, 14, 14, 13, 14, 13, 13, 14, 12, 2, 4, 6, 10)
_DARE_TOL = [1.5 * 10.0 ** -d for d in _DARE_DEC]
_DARE_TOL[11], _DARE_TOL[15], _DARE_TOL[16] = 2.5e-13, 2.0e-2, 2.0e-4


def _darex():
    """SciPy's ``TestSolveDiscreteAre.cases``: four user cases, DAREX #1 ... #15."""
    out = []

    def add(j, label, a, b, q, r, *, note="", x_ref=None, source=None, s=None):
        out.append(_case(f"scipy:{label}", "dare", a, b, q, r, s=s, note=note,
                         group="scipy-darex",
                         source=(source or "") + f"{SCIPY_SOURCE} (TestSolveDiscreteAre case {j})",
                         x_ref=x_ref, scipy_atol=_DARE_TOL[j] if j is not None else None))

    # SciPy's cases 0-2: complex data (lqgltr is real-only)
    add(0, "dare-complex-a", [[2, 1 - 2j], [0, -3j]], [0, 1], np.diag([1.0, 2.0]), 1,
        note="complex A")
    add(1, "dare-complex-b", [[2, 1], [0, -1]], [-2j, 1j], np.diag([1.0, 2.0]), 1,
        note="complex B")
    add(2, "dare-complex-qr", [[3, 1], [0, -1]], [[1, 2], [1, 3]],
        [[1, 1 + 1j], [1 - 1j, 2]], [[2, -2j], [2j, 3]], note="complex Q, R")
    # SciPy case 3: gh-2251 (Trac #1732), user report
    add(3, "dare-gh2251",
        [[0.63399379, 0.54906824, 0.76253406], [0.5404729, 0.53745766, 0.08731853],
         [0.27524045, 0.84922129, 0.4681622]],
        [0.96861695, 0.05532739, 0.78934047], np.eye(3), 1)
    dx = lambda k: f"{DAREX} #{k}; "  # noqa: E731
    # DAREX #1
    add(4, "darex01", [[4, 3], [-4.5, -3.5]], [1, -1], [[9, 6], [6, 4]], 1, source=dx(1),
        x_ref=(1 + np.sqrt(5)) / 2 * np.array([[9, 6], [6, 4]]))
    # DAREX #2
    add(5, "darex02", np.diag([0.9512, 0.9048]), [[4.877, 4.877], [-1.1895, 3.569]],
        np.diag([0.005, 0.02]), np.diag([1 / 3, 3]), source=dx(2))
    # DAREX #3: R = 0 (R + B'XB > 0 at the solution), X = I
    add(6, "darex03", [[2, -1], [1, 0]], [1, 0], np.diag([0.0, 1.0]), 0, source=dx(3),
        x_ref=np.eye(2), note="R = 0")
    # DAREX #4 without its cross term S (as SciPy has it): singular R
    add(7, "darex04", [[0, 1], [0, -1]], [[1, 0], [2, 1]],
        np.array([[-4, -4], [-4, 7]]) / 11, [[9, 3], [3, 1]], source=dx(4),
        note="R = [[9, 3], [3, 1]] singular; Q indefinite; S of the collection dropped")
    # DAREX #5: X known
    add(8, "darex05", [[0, 1], [0, 0]], [0, 1], [[1, 2], [2, 4]], 1, source=dx(5),
        x_ref=[[1, 2], [2, 2 + np.sqrt(5)]])
    # DAREX #6
    a6 = 0.998 * np.eye(4)
    a6[0, 1], a6[1, 0], a6[2, 3], a6[3, 2] = 0.067, -0.067, 0.153, -0.153
    add(9, "darex06", a6, [[0.0033, 0.02], [0.1, -0.0007], [0.04, 0.0073], [-0.0028, 0.1]],
        [[1.87, 0, 0, -0.244], [0, 0.744, 0.205, 0], [0, 0.205, 0.589, 0], [-0.244, 0, 0, 1.048]],
        np.eye(2), source=dx(6))
    # DAREX #7
    add(10, "darex07",
        [[0.98475, -0.079903, 0.0009054, -0.0010765], [0.041588, 0.99899, -0.035855, 0.012684],
         [-0.54662, 0.044916, -0.32991, 0.19318], [2.6624, -0.10045, -0.92455, -0.26325]],
        [[0.0037112, 0.0007361], [-0.087051, 9.3411e-6], [-1.19844, -4.1378e-4],
         [-3.1927, 9.2535e-4]],
        0.01 * np.eye(4), np.eye(2), source=dx(7))
    # DAREX #8 (A written out as in SciPy)
    add(11, "darex08",
        [[-0.6, -2.2, -3.6, -5.400018], [1.0, 0.6, 0.8, 3.399982], [0.0, 1.0, 1.8, 3.799982],
         [0.0, 0.0, 0.0, -0.999982]],
        2 * np.eye(4) - np.triu(np.ones((4, 4))),
        [[2, 1, 3, 6], [1, 2, 2, 5], [3, 2, 6, 11], [6, 5, 11, 22]], np.eye(4), source=dx(8))
    # DAREX #9
    add(12, "darex09",
        0.01 * np.array([[95.407, 1.9643, 0.3597, 0.0673, 0.019],
                         [40.849, 41.317, 16.084, 4.4679, 1.1971],
                         [12.217, 26.326, 36.149, 15.93, 12.383],
                         [4.1118, 12.858, 27.209, 21.442, 40.976],
                         [0.1305, 0.5808, 1.875, 3.6162, 94.28]]),
        0.01 * np.array([[0.0434, 2.6606, 3.753, 3.6076, 0.4617],
                         [-0.0122, -1.0453, -5.51, -6.6, -0.9148]]).T,
        np.eye(5), np.eye(2), source=dx(9))
    # DAREX #10 without its cross term (SciPy): Q = C'C, R = I + D'D
    c10 = np.array([[1, 1, 0, 0, 0, 0], [0, 0, 0, 1, -1, 0.0]])
    b10 = np.zeros((6, 2))
    b10[2, 0] = b10[5, 1] = 1
    add(13, "darex10", np.kron(np.eye(2), np.diag([1.0, 1.0], 1)), b10, c10.T @ c10,
        np.diag([3.0, 1.0]), source=dx(10), note="S = C'D of the collection dropped")
    # DAREX #11: 9 states, Q = 50 (e1 e1' + e5 e5'); B scaled by 1e-3 as in
    # SciPy (darex.m scales it by 1e-4)
    a11 = 0.001 * np.array([
        [870.1, 135.0, 11.59, .5014, -37.22, .3484, 0, 4.242, 7.249],
        [76.55, 897.4, 12.72, 0.5504, -40.16, .3743, 0, 4.53, 7.499],
        [-127.2, 357.5, 817, 1.455, -102.8, .987, 0, 11.85, 18.72],
        [-363.5, 633.9, 74.91, 796.6, -273.5, 2.653, 0, 31.72, 48.82],
        [-960, 1645.9, -128.9, -5.597, 71.42, 7.108, 0, 84.52, 125.9],
        [-664.4, 112.96, -88.89, -3.854, 84.47, 13.6, 0, 144.3, 101.6],
        [-410.2, 693, -54.71, -2.371, 66.49, 12.49, .1063, 99.97, 69.67],
        [-179.9, 301.7, -23.93, -1.035, 60.59, 22.16, 0, 213.9, 35.54],
        [-345.1, 580.4, -45.96, -1.989, 105.6, 19.86, 0, 219.1, 215.2]])
    b11 = 0.001 * np.array([
        [4.76, 0.879, 1.482, 3.892, 10.34, 7.203, 4.454, 1.971, 3.773],
        [-0.5701, -4.773, -13.12, -35.13, -92.75, -61.59, -36.83, -15.54, -30.28],
        [-83.68, -2.73, 8.876, 24.8, 66.8, 38.34, 20.29, 6.937, 14.69]]).T
    add(14, "darex11", a11, b11, np.diag([50.0, 0, 0, 0, 50, 0, 0, 0, 0]), np.eye(3),
        source=dx(11), note="Q rank 2")
    # DAREX #12: A = [[0, d], [0, 0]], d = 1e6, X = diag(1, 1 + d^2)
    add(15, "darex12", [[0, 1e6], [0, 0]], [0, 1], np.eye(2), 1, source=dx(12),
        x_ref=np.diag([1.0, 1 + 1e12]), note="numerically least accurate example (SciPy)")
    # DAREX #13 (= Gudmundsson/Kenney/Laub 1992, Ex. 1), d = 1e6
    v = np.eye(3) - (2 / 3) * np.ones((3, 3))
    add(16, "darex13", np.array([[16, 10, -2], [10, 13, -8], [-2, -8, 7]]) / 9, np.eye(3),
        1e6 * np.eye(3), 1e6 * np.eye(3), source=dx(13),
        x_ref=1e6 * v @ np.diag([1, (1 + np.sqrt(5)) / 2, (9 + np.sqrt(85)) / 2]) @ v)
    # DAREX #14: tau = 1e8, D = K = 1, r = 0.25
    tau, dd_, kk, r14 = 1e8, 1.0, 1.0, 0.25
    alpha, beta = 1 - dd_ / tau, kk * dd_ / tau
    a14 = np.diag(np.ones(3), -1)
    a14[0, 0] = alpha
    x14 = np.eye(4)
    dl = (alpha + 1) * (alpha - 1)
    dd2 = (r14 * tau / kk / dd_) * tau / kk / dd_
    x14[0, 0] = dd2 * dl / 2 + 0.5 + np.sqrt(0.25 * (dd2 * dl + 1) ** 2 + dd2)
    add(17, "darex14", a14, [beta, 0, 0, 0], np.diag([0.0, 0, 0, 1]), r14, source=dx(14),
        x_ref=x14)
    # DAREX #15: shift matrix, n = 100, X = diag(1..n)
    n15 = 100
    add(18, "darex15", np.diag(np.ones(n15 - 1), 1), np.eye(n15)[:, ::-1][:, :1], np.eye(n15), 1,
        source=dx(15), x_ref=np.diag(np.arange(1.0, n15 + 1)))
    # DAREX #4 and #10 with the cross terms of the collection (not in SciPy's list)
    out.append(_case(
        "darex04-with-s", "dare", [[0, 1], [0, -1]], [[1, 0], [2, 1]],
        np.array([[-4, -4], [-4, 7]]) / 11, [[9, 3], [3, 1]], s=[[3, 1], [-1, 7]],
        note="DAREX #4 with its S; R singular", group="darex-with-s",
        source=f"{DAREX} #4 (darex.m), the S that SciPy's case 7 skips"))
    d10 = np.array([[1, 0], [1, 0.0]])
    out.append(_case(
        "darex10-with-s", "dare", np.kron(np.eye(2), np.diag([1.0, 1.0], 1)), b10,
        c10.T @ c10, np.eye(2) + d10.T @ d10, s=c10.T @ d10,
        note="DAREX #10 with its S = C'D", group="darex-with-s",
        source=f"{DAREX} #10 (darex.m), the S that SciPy's case 13 skips"))
    return out


def _scipy_generalized():
    """SciPy's generalized cases (E and/or S), gh-23336 and the infeasible CARE."""
    out = []
    a = [[2.769230e-01, 8.234578e-01, 9.502220e-01],
         [4.617139e-02, 6.948286e-01, 3.444608e-02],
         [9.713178e-02, 3.170995e-01, 4.387444e-01]]
    b = [[3.815585e-01, 1.868726e-01], [7.655168e-01, 4.897644e-01], [7.951999e-01, 4.455862e-01]]
    e = [[6.463130e-01, 2.760251e-01, 1.626117e-01],
         [7.093648e-01, 6.797027e-01, 1.189977e-01],
         [7.546867e-01, 6.550980e-01, 4.983641e-01]]
    for kind, fn, atol in (("care", "test_solve_generalized_continuous_are", (_dec(10),) * 2),
                           ("dare", "test_solve_generalized_discrete_are", (1.5e-11, 1.5e-11))):
        for j, (sname, s) in enumerate((("s0", np.zeros((3, 2))), ("s1", np.ones((3, 2))))):
            out.append(_case(f"scipy:g{kind}-random-{sname}", kind, a, b, np.eye(3), np.eye(2),
                             s=s, e=e, note=f"random 3x3 with E, S = {'0' if j == 0 else 'ones'}",
                             group="scipy-generalized", source=f"{SCIPY_SOURCE} ({fn} case {j})",
                             scipy_atol=atol[j]))
    d = _scipy_data("gendare_20170120")
    if d is None:
        _MISSING.append("scipy:gdare-20170120")
    else:
        out.append(_case("scipy:gdare-20170120", "dare", d["A"], d["B"], d["Q"], d["R"], s=d["S"],
                         note="user-reported under SciPy PR 6616: S given, E absent",
                         group="scipy-generalized",
                         source=f"{SCIPY_SOURCE} (test_solve_generalized_discrete_are case 2)",
                         scipy_atol=3.5e-16))
    a2 = [[-0.9, 0.25], [0, -1.1]]
    for kind in ("care", "dare"):
        out.append(_case(f"scipy:{kind}-gh23336", kind, a2, [0.23, 0.45], np.eye(2), 0.45,
                         s=[0.1, 0.2], note="S without E (gh-23336)", group="scipy-generalized",
                         source=f"{SCIPY_SOURCE} (test_with_skipped_array_argument_gh23336)"))
    # arXiv 1505.04861v1: no solution; SciPy asserts LinAlgError
    a3 = np.triu(np.ones((3, 3)))
    a3[0, 1] = -1
    out.append(_case("scipy:care-infeasible", "care", a3, [[1, 0], [1, 0], [0, 1]],
                     np.full((3, 3), -2.0) + np.diag([8, -1, -1.9]), np.diag([-10, 0.1]),
                     note="R indefinite, no solution: must be refused", group="scipy-generalized",
                     source=f"{SCIPY_SOURCE} (TestSolveDiscreteAre.test_infeasible)",
                     expect="refuse"))
    return out


def scipy_cases():
    """Every SciPy case (CAREX, DAREX, generalized), in SciPy's order."""
    _MISSING.clear()
    return _carex() + _darex() + _scipy_generalized()


# ---------------------------------------------------- MatrixEquations.jl

# (n, p, m) of test_riccati.jl's loop "for (Ty,n,p,m) in ((Float64,20,10,10), (Float64,5,3,1))"
ME_CONFIGS = ((20, 10, 10), (5, 3, 1))


def _me_draw(n, p, m, seed):
    """The real matrices of test_riccati.jl, in its order and distributions."""
    rng = np.random.default_rng(seed)
    d = {}
    d["A"] = rng.standard_normal((n, n))      # ar = randn(n, n)
    d["E"] = rng.random((n, n))               # er = rand(n, n)
    d["B"] = rng.random((n, m))               # br = rand(n, m)
    d["S"] = rng.random((n, m)) / 100         # sr = rand(n, m)/100
    c = rng.random((p, n))                    # cr = rand(p, n)
    r1 = rng.random((m, m))                   # rr1 = rand(m, m)
    d["Q"] = c.T @ c                          # Qr = cr'cr, rank p < n
    d["R"] = r1 @ r1.T                        # rr = rr1 rr1'
    d["A1"] = rng.random((2, 2))              # ar1 = rand(2, 2)
    d["B1"] = rng.random((2, 2))              # br1 = rand(2, 2)
    return d


def _g_as_b(d, n, g):
    """A term X G X with G = g I (g scalar) or G = B B' ('B') as an extra input block."""
    if g == "B":
        return d["B"], np.eye(d["B"].shape[1])
    return np.eye(n), np.eye(n) / g


def _with_g(d, n, m, g, r, s):
    """B, R, S for "- X G X - (XB + S) R^-1 (B'X + S')": G appended as inputs with no cross term."""
    bg, rg = _g_as_b(d, n, g)
    b = np.hstack([bg, d["B"]])
    rr = scipy.linalg.block_diag(rg, r)
    ss = None if s is None else np.hstack([np.zeros((n, bg.shape[1])), s])
    return b, rr, ss


def _pattern_table():
    """pattern -> (kind, builder(d, n, m) -> (a, b, q, r, s, e)).  Names are the Julia calls."""
    Z = lambda n: np.zeros((n, n))  # noqa: E731
    I = np.eye  # noqa: E741
    t = {}
    # arec(A, G, Q) forms: G = B B' is B with R = I
    t["arec(A,G,Q)"] = ("care", lambda d, n, m: (d["A"], d["B"], d["Q"], I(m), None, None))
    t["arec(A,G)"] = ("care", lambda d, n, m: (d["A"], d["B"], Z(n), I(m), None, None))
    t["arec(A,2I,I)"] = ("care", lambda d, n, m: (d["A"], I(n), I(n), I(n) / 2, None, None))
    t["arec(A,G,2I)"] = ("care", lambda d, n, m: (d["A"], d["B"], 2 * I(n), I(m), None, None))
    t["arec(A,2I,Q)"] = ("care", lambda d, n, m: (d["A"], I(n), d["Q"], I(n) / 2, None, None))
    t["arec(A',G,Q)"] = ("care", lambda d, n, m: (d["A"].T, d["B"], d["Q"], I(m), None, None))
    t["garec(A,I,1,2)"] = ("care", lambda d, n, m: (d["A"], I(n), 2 * I(n), I(n), None, None))
    # arec(A, B, R, Q[, S]) forms
    t["arec(A,B,R,Q)"] = ("care", lambda d, n, m: (d["A"], d["B"], d["Q"], d["R"], None, None))
    t["arec(A,B,I,Q)"] = ("care", lambda d, n, m: (d["A"], d["B"], d["Q"], I(m), None, None))
    t["arec(A,B,R,0)"] = ("care", lambda d, n, m: (d["A"], d["B"], Z(n), d["R"], None, None))
    t["arec(A1,B1,0,R1,0,0)"] = ("care", lambda d, n, m: (
        d["A1"], d["B1"], Z(2), np.diag([1e5, 1e-5]), None, None))
    t["arec(A,B,R,Q,S)"] = ("care", lambda d, n, m: (d["A"], d["B"], d["Q"], d["R"], d["S"], None))
    t["arec(A,B,G,R,Q,S)"] = ("care", lambda d, n, m: _gq(d, n, m, "B", d["R"], d["Q"], d["S"]))
    t["arec(A,B,2I,R,Q,S)"] = ("care", lambda d, n, m: _gq(d, n, m, 2, d["R"], d["Q"], d["S"]))
    t["arec(A,B,2I,1,3I,S)"] = ("care", lambda d, n, m: _gq(d, n, m, 2, I(m), 3 * I(n), d["S"]))
    # garec: descriptor E
    t["garec(A,E,G,Q)"] = ("care", lambda d, n, m: (d["A"], d["B"], d["Q"], I(m), None, d["E"]))
    t["garec(A,E,G)"] = ("care", lambda d, n, m: (d["A"], d["B"], Z(n), I(m), None, d["E"]))
    t["garec(A,E,G,2I)"] = ("care", lambda d, n, m: (d["A"], d["B"], 2 * I(n), I(m), None, d["E"]))
    t["garec(A,E,I,2I)"] = ("care", lambda d, n, m: (d["A"], I(n), 2 * I(n), I(n), None, d["E"]))
    t["garec(A,E,B,R,Q,S)"] = ("care", lambda d, n, m: (
        d["A"], d["B"], d["Q"], d["R"], d["S"], d["E"]))
    t["garec(A,E,B,R,2I,S)"] = ("care", lambda d, n, m: (
        d["A"], d["B"], 2 * I(n), d["R"], d["S"], d["E"]))
    t["garec(A,E,B,G,R,Q,S)"] = ("care", lambda d, n, m: _gq(d, n, m, "B", d["R"], d["Q"], d["S"], True))
    t["garec(A,E,B,1,R,Q,S)"] = ("care", lambda d, n, m: _gq(d, n, m, 1, d["R"], d["Q"], d["S"], True))
    t["garec(A,E,B,2I,R,Q,S)"] = ("care", lambda d, n, m: _gq(d, n, m, 2, d["R"], d["Q"], d["S"], True))
    t["garec(A,E,B,2,1,3I,S)"] = ("care", lambda d, n, m: _gq(d, n, m, 2, I(m), 3 * I(n), d["S"], True))
    # ared / gared
    t["ared(A,B,R,Q)"] = ("dare", lambda d, n, m: (d["A"], d["B"], d["Q"], d["R"], None, None))
    t["ared(A,B,R,0)"] = ("dare", lambda d, n, m: (d["A"], d["B"], Z(n), d["R"], None, None))
    t["ared(A,B,R,Q,S)"] = ("dare", lambda d, n, m: (d["A"], d["B"], d["Q"], d["R"], d["S"], None))
    t["ared(A,B,1,3I,S)"] = ("dare", lambda d, n, m: (d["A"], d["B"], 3 * I(n), I(m), d["S"], None))
    t["gared(A,E,B,R,Q,S)"] = ("dare", lambda d, n, m: (
        d["A"], d["B"], d["Q"], d["R"], d["S"], d["E"]))
    t["gared(A,E,B,R,0)"] = ("dare", lambda d, n, m: (d["A"], d["B"], Z(n), d["R"], None, d["E"]))
    t["gared(A,E,B,1,3I,S)"] = ("dare", lambda d, n, m: (
        d["A"], d["B"], 3 * I(n), I(m), d["S"], d["E"]))
    return t


def _gq(d, n, m, g, r, q, s, descriptor=False):
    b, rr, ss = _with_g(d, n, m, g, r, s)
    return d["A"], b, q, rr, ss, (d["E"] if descriptor else None)


ME_PATTERNS = _pattern_table()
def mequations_case(pattern, n, p, m, seed):
    """One problem of MatrixEquations.jl's ``pattern`` with dimensions (n, p, m), drawn from ``seed``."""
    kind, build = ME_PATTERNS[pattern]
    d = _me_draw(n, p, m, seed)
    a, b, q, r, s, e = build(d, n, m)
    rank = int(np.linalg.matrix_rank(q))
    nq = q.shape[0]
    qdesc = "Q = 0" if rank == 0 else f"Q rank {rank} < {nq}" if rank < nq else "Q full rank"
    if pattern.startswith("arec(A1"):
        qdesc += "; 2 x 2, cond(R) = 1e10 (drawn after the n-dimensional data)"
    return _case(f"me:{pattern}:n{n}p{p}m{m}:s{seed}", kind, a, b, q, r, s=s, e=e,
                 note=qdesc, group="me-random", source=f"{MEQ_SOURCE} ({pattern})",
                 pattern=pattern, seed=seed, n=n, p=p, m=m, singular_q=rank < nq)


def mequations_random(seeds, configs=ME_CONFIGS, patterns=None):
    """Every pattern x config x seed, as a generator (len(ME_PATTERNS) x len(configs) per seed)."""
    for seed in seeds:
        for n, p, m in configs:
            for pat in (patterns or ME_PATTERNS):
                yield mequations_case(pat, n, p, m, seed)


def mequations_fixed():
    """The fixed problems of test_riccati.jl ("Scaling ..." testsets and its must-fail calls)."""
    out = []
    src = f"{MEQ_SOURCE} (Scaling continuous-time / discrete-time Riccati equation)"
    a4 = np.array([[0.0, 0.0, -0.00135213, 0.0], [0.0, 0.0, 0.0, -0.000755718],
                   [0.0531806, 0.0, 0.0, 0.0378156], [0.0, 0.0531806, -0.0709927, 0.0]])
    b4 = np.vstack([np.eye(2), np.zeros((2, 2))])
    q4 = np.diag([0.0, 0.0, 1.17474e9, 4.14026e9])
    e4 = np.array([[0.3145695364503345, 0.28299421375349765, 0.7751430938038222, 0.3817600131380937],
                   [0.6175205621578082, 0.9791019859058574, 0.6388662440424374, 0.36327849747268603],
                   [0.13292183504367217, 0.9319918486921431, 0.15347895705946646, 0.1378470943397626],
                   [0.1411783703336893, 0.6496471027507487, 0.7764461576953698, 0.2687776918944005]])
    r4 = 100 * np.eye(2)
    out.append(_case("me:scaling4-care", "care", a4, b4, q4, r4, group="me-fixed", source=src,
                     note="badly scaled (Q ~ 4e9, A ~ 1e-3); needs scaling in MatrixEquations.jl"))
    out.append(_case("me:scaling4-gcare", "care", a4, b4, q4, r4, e=e4, group="me-fixed", source=src,
                     note="as scaling4-care with a descriptor E"))
    out.append(_case("me:scaling4-dare", "dare", a4, b4, q4, r4, group="me-fixed", source=src,
                     note="the same data as a DARE"))
    # Petkov, Christov, Konstantinov 1998, Example 2, k = 6: diagonal, exact X
    k = 6
    a5 = np.diag([10.0**k, 2 * 10.0**k, 3 * 10.0**k])
    q5 = np.diag([10.0**-k, 1, 10.0**k])
    g5 = 10.0**-k
    x5 = np.diag([(a5[i, i] + np.sqrt(a5[i, i] ** 2 + q5[i, i] * g5)) / g5 for i in range(3)])
    e5 = np.array([[0.229087, 0.569477, 0.4308], [0.187523, 0.569036, 0.342814],
                   [0.792381, 0.690077, 0.202204]])
    out.append(_case("me:petkov98-ex2-care", "care", a5, np.eye(3), q5, 10.0**k * np.eye(3),
                     group="me-fixed", source=src, x_ref=x5,
                     note="Petkov et al. 1998 Ex. 2, k = 6 (MATLAB icare's scaling fails)"))
    out.append(_case("me:petkov98-ex2-gcare", "care", a5, np.eye(3), q5, 10.0**k * np.eye(3), e=e5,
                     group="me-fixed", source=src, note="as petkov98-ex2-care with a descriptor E"))
    # Gudmundsson, Kenney, Laub 1992, Ex. 2 (modified): exact X
    out.append(_case("me:gudmundsson92-ex2-dare", "dare", [[0, 100], [0, 0]], [0, 1], 100 * np.eye(2),
                     1, group="me-fixed", source=src, x_ref=100 * np.array([[1, 0], [0, 10001]]),
                     note="Gudmundsson et al. 1992 Ex. 2 (modified); Ex. 1 is DAREX #13"))
    # the two calls test_riccati.jl requires to throw
    src2 = f"{MEQ_SOURCE} (Continuous Riccati equation: the try/catch calls)"
    out.append(_case("me:arec-not-dichotomic", "care", np.zeros((2, 2)), [1, 1], np.diag([1.0, 0]), 1,
                     group="me-fixed", source=src2, expect="refuse",
                     note="arec(zeros(2,2), [1 1;1 1], [1 0;0 0]): Hamiltonian not dichotomic"))
    out.append(_case("me:arec-no-solution", "care", np.random.default_rng(0).random((2, 2)),
                     np.zeros((2, 1)), np.zeros((2, 2)), 1, group="me-fixed", source=src2,
                     expect="refuse", note="arec(rand(2,2), 0I, 0I): B = 0, A unstable"))
    return out


def all_cases(seeds=range(3), configs=ME_CONFIGS):
    """SciPy's cases, MatrixEquations.jl's fixed cases and its random patterns for ``seeds``."""
    return scipy_cases() + mequations_fixed() + list(mequations_random(seeds, configs))


# ----------------------------------------------------------- measurement


def _ct(x):
    return x.conj().T


def _eye_or(e, n, dtype):
    return np.eye(n, dtype=dtype) if e is None else e


def _terms(case, x):
    a, b, q, r, s, e = (case[k] for k in ("a", "b", "q", "r", "s", "e"))
    n, m = b.shape
    dt = np.result_type(a, b, q, r, x)
    e = _eye_or(e, n, dt)
    s = np.zeros((n, m), dtype=dt) if s is None else s
    return a, b, q, r, s, e


def relative_residual(case, x):
    """The package's relative residual, extended to S and E (inf if it cannot be formed).

    DARE (``lqgltr.riccati._dare_residual`` for E = I, S = 0)::

        Res = A'XA - E'XE - (A'XB + S)(R + B'XB)^-1 (B'XA + S') + Q
        rel = |Res|_F / (|Q|_F + |A'XA|_F + |E'XE|_F + |(A'XB + S)(...)^-1(...)|_F)

    CARE (``_care_residual``: the quadratic term as F'F, F = L^-1 (B'XE + S'),
    R = LL', so that an ill-conditioned R costs cond(L), not cond(R))::

        Res = A'XE + E'XA - (E'XB + S) R^-1 (B'XE + S') + Q
        rel = |Res|_F / (|Q|_F + 2 |E'XA|_F + |F'F|_F)

    When R (CARE) is not positive definite the quadratic term is formed by a
    solve instead of the Cholesky factor.
    """
    x = np.asarray(x)
    if x.shape != case["q"].shape or not np.all(np.isfinite(x)):
        return float("inf")
    a, b, q, r, s, e = _terms(case, x)
    fro = np.linalg.norm
    try:
        if case["kind"] == "dare":
            axa = _ct(a) @ x @ a
            exe = _ct(e) @ x @ e
            w = _ct(b) @ x @ a + _ct(s)
            term = _ct(w) @ np.linalg.solve(r + _ct(b) @ x @ b, w)
            res = axa - exe - term + q
            den = fro(q) + fro(axa) + fro(exe) + fro(term)
        else:
            xa = _ct(e) @ x @ a
            w = _ct(b) @ x @ e + _ct(s)
            try:
                lower = np.linalg.cholesky((r + _ct(r)) / 2)
                f = scipy.linalg.solve_triangular(lower, w, lower=True)
                term = _ct(f) @ f
            except np.linalg.LinAlgError:
                term = _ct(w) @ np.linalg.solve(r, w)
            res = xa + _ct(xa) - term + q
            den = fro(q) + 2 * fro(xa) + fro(term)
    except (np.linalg.LinAlgError, ValueError):
        return float("inf")
    num = fro(res)
    if not np.isfinite(num):
        return float("inf")
    return float(num / den) if den > 0 else float(num)


def closed_loop(case, x):
    """(eigenvalues of the closed loop, margin, stabilising) for the solution ``x``.

    DARE: ``A - BK``, ``K = (R + B'XB)^-1 (B'XA + S')``, pencil with ``E``;
    margin ``1 - max |lambda|``.  CARE: ``K = R^-1 (B'XE + S')``; margin
    ``-max Re lambda``.  Stabilising when the margin is > 0 (and every
    eigenvalue finite).  ``(None, nan, False)`` when K cannot be formed.
    """
    x = np.asarray(x)
    if x.shape != case["q"].shape or not np.all(np.isfinite(x)):
        return None, float("nan"), False
    a, b, q, r, s, e = _terms(case, x)
    try:
        if case["kind"] == "dare":
            k = np.linalg.solve(r + _ct(b) @ x @ b, _ct(b) @ x @ a + _ct(s))
        else:
            k = np.linalg.solve(r, _ct(b) @ x @ e + _ct(s))
        ac = a - b @ k
        if not np.all(np.isfinite(ac)):
            return None, float("nan"), False
        lam = (np.linalg.eigvals(ac) if case["e"] is None
               else scipy.linalg.eigvals(ac, case["e"]))
    except (np.linalg.LinAlgError, ValueError):
        return None, float("nan"), False
    if not np.all(np.isfinite(lam)):
        return lam, float("nan"), False
    margin = float(1 - np.max(np.abs(lam))) if case["kind"] == "dare" else float(-np.max(lam.real))
    return lam, margin, margin > 0


def supported_by_native(case):
    """(True, "") if ``lqgltr.dare/care`` can take the case (``s=`` and ``e=`` included), else
    (False, reason): complex data, which lqgltr does not take."""
    reasons = []
    if any(np.iscomplexobj(case[k]) for k in ("a", "b", "q", "r")):
        reasons.append("complex data")
    if reasons:
        return False, "not supported by lqgltr: " + ", ".join(reasons)
    return True, ""
