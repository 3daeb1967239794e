"""From a continuous plant to the sampled model: accuracy against independent references,
and the same bits whatever BLAS kernel or libm variant the machine picks.

The zero-order hold, ``det(zI - F)``, the Markov-parameter numerators and the left
matrix fraction of a ``p × p`` system are computed in the Rust core in a fixed order of
operations (``rust/src/sampling.rs``).  The references here are independent of it:
mpmath's matrix exponential at 40 digits, scipy's ``expm``/``cont2discrete``, numpy's
``poly`` (eigenvalues), closed forms (first-order lag, triangular matrices, poles that
map to ``exp(p Ts)``).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

import mpmath as mp
import numpy as np
import pytest
import scipy.linalg as sl
import scipy.signal as sig

import lqgltr
from lqgltr import _core
from lqgltr.mimo import MimoARMAX

mp.mp.dps = 40


def _expm_reference(M):
    return np.array(mp.expm(mp.matrix(M.tolist())).tolist(), dtype=float)


def _augmented(A, B, Ts):
    n, m = B.shape
    M = np.zeros((n + m, n + m))
    M[:n, :n] = A
    M[:n, n:] = B
    return M * Ts


@pytest.mark.parametrize("seed", range(6))
def test_zoh_against_a_40_digit_matrix_exponential(seed):
    rng = np.random.default_rng(seed)
    for n in range(1, 7):
        for m in (1, 2):
            A = rng.standard_normal((n, n)) * rng.choice([0.1, 1.0, 5.0])
            B = rng.standard_normal((n, m))
            Ts = float(rng.choice([1e-3, 0.1, 0.5, 2.0]))
            F, G = lqgltr.zoh(A, B, Ts)
            R = _expm_reference(_augmented(A, B, Ts))
            scale = np.abs(R).max()
            assert np.abs(F - R[:n, :n]).max() <= 1e-13 * scale, (n, m, Ts)
            assert np.abs(G - R[:n, n:]).max() <= 1e-13 * scale, (n, m, Ts)
            # and scipy's expm agrees to rounding
            E = sl.expm(_augmented(A, B, Ts))
            assert np.allclose(F, E[:n, :n], rtol=1e-11, atol=1e-12 * scale)


@pytest.mark.parametrize("scale", [1.0, 1e3])
def test_zoh_of_a_badly_scaled_companion_matrix_is_accurate_entry_by_entry(scale):
    # poles over three decades: the companion matrix has entries ~1e11 (1e25 at scale 1e3)
    # while its eigenvalues are ~30; every entry of F and G must still be right to ~1e-12
    num = 7 * np.poly(-scale * np.array([5.0, 50.0]))
    den = np.poly(-scale * np.array([1.0, 10.0, 100.0, 1000.0, 2000.0, 3000.0]))
    s = lqgltr.StateSpace.from_transfer_function(num, den)
    Ts = 0.01 / scale
    F, G = lqgltr.zoh(s.A, s.B, Ts)
    R = _expm_reference(_augmented(s.A, s.B, Ts))[:6]
    got = np.c_[F, G]
    assert np.all(np.abs(got - R) <= 1e-11 * np.abs(R)), np.max(np.abs(got - R) / np.abs(R))


def test_zoh_of_a_first_order_lag_and_a_double_integrator_in_closed_form():
    a, b, Ts = 2.0, 3.0, 0.5
    F, G = lqgltr.zoh([[-a]], [[b]], Ts)
    assert F[0, 0] == pytest.approx(np.exp(-a * Ts), rel=4e-16)
    assert G[0, 0] == pytest.approx(b * (1 - np.exp(-a * Ts)) / a, rel=4e-16)
    # double integrator: F = [[1, T], [0, 1]], G = [T²/2, T]ᵀ, exactly
    F, G = lqgltr.zoh([[0.0, 1.0], [0.0, 0.0]], [[0.0], [1.0]], 0.5)
    assert F.tolist() == [[1.0, 0.5], [0.0, 1.0]]
    assert G.ravel().tolist() == [0.125, 0.5]


def test_zoh_refuses_what_float64_cannot_hold():
    with pytest.raises(lqgltr.NonFiniteError, match="exp\\(A Ts\\)"):
        lqgltr.zoh([[1000.0]], [[1.0]], 1.0)
    with pytest.raises(lqgltr.InvalidParameterError):
        lqgltr.zoh([[1.0]], [[1.0]], 0.0)
    with pytest.raises(lqgltr.ShapeError):
        lqgltr.zoh([[1.0, 0.0]], [[1.0]], 0.1)


@pytest.mark.parametrize("n", range(1, 9))
def test_charpoly_against_eigenvalues(n):
    rng = np.random.default_rng(100 + n)
    for _ in range(30):
        M = rng.standard_normal((n, n))
        c = _core.charpoly(M)
        ref = np.real(np.poly(np.linalg.eigvals(M)))
        assert c[0] == 1.0
        assert np.abs(c - ref).max() <= 1e-12 * np.abs(ref).max()


def test_charpoly_of_triangular_and_companion_matrices():
    T = np.triu(np.arange(1.0, 17.0).reshape(4, 4))  # diagonal 1, 6, 11, 16: exact
    assert _core.charpoly(T).tolist() == np.poly([1.0, 6.0, 11.0, 16.0]).tolist()
    a = np.array([0.5, -0.25, 0.125])
    F = np.zeros((3, 3))  # the observer-canonical F of (38): det(zI - F) = z³ + a1 z² + a2 z + a3
    F[:, 0] = -a
    F[0, 1] = F[1, 2] = 1.0
    np.testing.assert_allclose(_core.charpoly(F), [1.0, *a.tolist()], rtol=4 * np.finfo(float).eps, atol=0)


@pytest.mark.parametrize("seed", range(8))
def test_from_continuous_against_scipy_cont2discrete(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 6))
    poles = -rng.uniform(0.2, 5.0, n)
    zeros = -rng.uniform(0.2, 5.0, int(rng.integers(0, n)))
    num, den = rng.uniform(0.5, 2.0) * np.poly(zeros), np.poly(poles)
    Ts = float(rng.choice([0.05, 0.2, 0.5, 1.0]))
    m = lqgltr.ARMAX.from_continuous(num, den, Ts=Ts)
    numd, dend, _ = sig.cont2discrete((num, den), Ts, method="zoh")
    numd = np.squeeze(numd)
    np.testing.assert_allclose(m.a, dend[1:], rtol=1e-11, atol=1e-13)
    np.testing.assert_allclose(m.b, numd[1:], rtol=1e-9, atol=1e-13)
    # closed form: the sampled poles are exp(p Ts)
    np.testing.assert_allclose(m.a, np.poly(np.exp(poles * Ts))[1:], rtol=1e-11, atol=1e-13)


def test_from_state_space_of_the_quadruple_tank_keeps_the_transfer_matrix():
    sys_c = lqgltr.quadtank.linearized("P-")
    Ts = 5.0
    mimo = MimoARMAX.from_state_space(sys_c, Ts=Ts, structure="observability")
    d = sys_c.to_discrete(Ts)
    z = np.exp(1j * np.array([0.01, 0.1, 0.3]) * Ts)
    ref = np.array([d.H @ np.linalg.solve(zk * np.eye(4) - d.F, d.G) for zk in z])
    np.testing.assert_allclose(mimo.evalfr(z), ref, rtol=1e-9)
    scalar = MimoARMAX.from_state_space(sys_c, Ts=Ts, structure="scalar")
    np.testing.assert_allclose(scalar.evalfr(z), ref, rtol=1e-9)


def test_observability_fraction_is_refused_for_a_singular_observability_matrix():
    F = np.diag([0.5, 0.5, 0.2, 0.1])  # H F sees only the first state twice: O singular
    H = np.array([[1.0, 0.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0]])
    assert _core.observability_fraction(F, H) is None
    G = np.eye(4)[:, :2]
    sys_d = lqgltr.DiscreteStateSpace(F, G, H, Ts=1.0)
    with pytest.raises(lqgltr.InvalidParameterError, match="observability"):
        MimoARMAX.from_state_space(sys_d, structure="observability")


# --------------------------------------------------------------------------------------
# the same bits under every BLAS kernel and libm variant this machine can emulate
# --------------------------------------------------------------------------------------

_PROBE = r"""
import json, hashlib, numpy as np, lqgltr, lqgltr.paper, lqgltr.quadtank
from lqgltr.mimo import MimoARMAX
out = {}
for Ts in (0.5, 0.2, 0.05, 0.005):
    p = lqgltr.paper.paper_plant(Ts)
    out[f"paper{Ts}"] = [v.hex() for v in np.r_[p.a, p.b]]
rng = np.random.default_rng(3)
for k in range(5):
    A = rng.standard_normal((5, 5)); B = rng.standard_normal((5, 2))
    F, G = lqgltr.zoh(A, B, 0.3)
    out[f"zoh{k}"] = hashlib.sha256(F.tobytes() + G.tobytes()).hexdigest()
q = lqgltr.quadtank.arx_plant("P-", Ts=5.0, sigma2=0.01)
out["quadtank"] = hashlib.sha256(np.ascontiguousarray(q.A).tobytes() + np.ascontiguousarray(q.B).tobytes()).hexdigest()
ss = lqgltr.StateSpace.from_transfer_function([1, 5], [1, 6, 11, 6])
r = lqgltr.simulate(ss, form="continuous", Ts=0.2, N=300, seed=4)
out["simulate_ss"] = hashlib.sha256(r.y.tobytes() + r.u.tobytes()).hexdigest()
mc = lqgltr.monte_carlo(lqgltr.paper.paper_plant(0.2), form="delta", seeds=range(12), N=300)
out["mc"] = hashlib.sha256(mc.var.tobytes()).hexdigest()
r = lqgltr.simulate(q, form="delta", N=200, seed=1, warmup=40)
out["mimo"] = hashlib.sha256(r.y.tobytes() + r.u.tobytes()).hexdigest()
print(json.dumps(out, sort_keys=True))
"""

# numpy's OpenBLAS kernels (each gives other bits for scipy.linalg.expm on one machine),
# glibc's libm without its FMA/AVX2 variants (as on a CPU without FMA), the SIMD lanes
_VARIANTS = [
    {},
    {"OPENBLAS_CORETYPE": "Prescott"},
    {"OPENBLAS_CORETYPE": "Haswell"},
    {"OPENBLAS_CORETYPE": "Zen"},
    {"GLIBC_TUNABLES": "glibc.cpu.hwcaps=-AVX2,-FMA"},
    {"LQGLTR_LANES": "1"},
    {"LQGLTR_LANES": "4"},
]


def _probe(extra):
    env = {k: v for k, v in os.environ.items() if k not in ("OPENBLAS_CORETYPE", "GLIBC_TUNABLES", "LQGLTR_LANES")}
    env.update(extra)
    out = subprocess.run([sys.executable, "-c", _PROBE], env=env, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_sampled_models_and_runs_are_the_same_under_every_blas_kernel_and_libm_variant():
    ref = _probe(_VARIANTS[0])
    for extra in _VARIANTS[1:]:
        got = _probe(extra)
        diff = sorted(k for k in ref if got.get(k) != ref[k])
        assert not diff, (extra, diff)
