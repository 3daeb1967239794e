"""Stability margins of a frozen loop (lqgltr.loop_margins): against python-control's
stability_margins and disk_margins on random loops of every time base, against closed
forms, loop-at-a-time and multiloop margins checked by perturbing the loop, the LTR
claim on the margins, and the typed errors of bad input."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

import lqgltr
from lqgltr.margins import _mu_lower, _mu_upper

control = pytest.importorskip("control")

TS = 0.1


# ----------------------------------------------------------------------------
# helpers
# ----------------------------------------------------------------------------


def static_gain(k, Ts=None, form="shift"):
    """``K = k`` as a state space (one stable hidden state: the class needs n >= 1)."""
    k = np.atleast_2d(np.asarray(k, dtype=float))
    p, m = k.shape
    if Ts is None:
        return lqgltr.StateSpace([[-1.0]], np.zeros((1, m)), np.zeros((p, 1)), k)
    return lqgltr.DiscreteStateSpace([[0.0]], np.zeros((1, m)), np.zeros((p, 1)), k, Ts=Ts).to_form(form)


def random_loop(rng, kind):
    """A random SISO plant and compensator whose closed loop is stable."""
    while True:
        n, nk = int(rng.integers(1, 4)), int(rng.integers(1, 3))
        if kind == "continuous":
            A = rng.normal(size=(n, n)) - 0.5 * np.eye(n)
            Ak = rng.normal(size=(nk, nk)) - np.eye(nk)
        else:
            A = rng.normal(size=(n, n))
            A *= rng.uniform(0.3, 1.1) / max(abs(np.linalg.eigvals(A)))
            Ak = rng.normal(size=(nk, nk))
            Ak *= rng.uniform(0.1, 0.9) / max(abs(np.linalg.eigvals(Ak)))
        B, C = rng.normal(size=(n, 1)), rng.normal(size=(1, n))
        Bk, Ck, Dk = rng.normal(size=(nk, 1)), rng.normal(size=(1, nk)), rng.normal(size=(1, 1))
        k = 10 ** rng.uniform(-1, 1)
        if kind == "continuous":
            G, K = lqgltr.StateSpace(A, B, C), lqgltr.StateSpace(Ak, Bk * k, Ck, Dk * k)
        else:
            G = lqgltr.DiscreteStateSpace(A, B, C, Ts=TS).to_form(kind)
            K = lqgltr.DiscreteStateSpace(Ak, Bk * k, Ck, Dk * k, Ts=TS).to_form(kind)
        if lqgltr.feedback_loop(G, K).is_stable():
            return G, K


def control_ss(sys):
    """python-control system of an lqgltr one (delta form through its shift form)."""
    if isinstance(sys, lqgltr.StateSpace):
        return control.ss(sys.A, sys.B, sys.C, sys.D)
    return sys.to_control()


def control_point(omega, kind):
    """The variable python-control evaluates at for ``omega`` (shift ``z`` for delta too)."""
    return 1j * omega if kind == "continuous" else np.exp(1j * omega * TS)


def rel(a, b):
    if (np.isinf(a) and np.isinf(b) and np.sign(a) == np.sign(b)) or (np.isnan(a) and np.isnan(b)):
        return 0.0
    if not (np.isfinite(a) and np.isfinite(b)):
        return math.inf
    return abs(a - b) / max(1.0, abs(b))


def _with_modes(grid, poles, kind):
    s = poles if kind == "continuous" else np.log(poles.astype(complex)) / TS
    parts = [grid] + [abs(x.imag) + abs(x.real) * np.linspace(-5, 5, 201) for x in s]
    w = np.unique(np.concatenate(parts))
    return w[(w > 0) & (w <= grid[-1])]


# worst differences seen in the comparison, per time base (printed with -s)
WORST: dict = {}


def _record(kind, what, value):
    WORST.setdefault(kind, {}).setdefault(what, 0.0)
    WORST[kind][what] = max(WORST[kind][what], value)


# ----------------------------------------------------------------------------
# against python-control: 3 x 70 random loops
# ----------------------------------------------------------------------------

N_LOOPS = 70


@pytest.mark.parametrize("kind", ["continuous", "shift", "delta"])
def test_against_python_control(kind):
    rng = np.random.default_rng({"continuous": 11, "shift": 12, "delta": 13}[kind])
    if kind == "continuous":
        grid = np.geomspace(1e-4, 1e4, 2000)
    else:
        grid = np.geomspace(1e-5 * math.pi / TS, math.pi / TS, 2000)
    end_cases = 0
    for _ in range(N_LOOPS):
        G, K = random_loop(rng, kind)
        m = lqgltr.loop_margins(G, K, at="input")
        assert m.stable
        L = control_ss(K) * control_ss(G)  # the loop at the plant input, K G
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # python-control's fallback notice
            gm, pm, _sm, wpc, wgc, _wms = control.stability_margins(L)
            gms, _pms, _sms, wpcs, _wgcs, _wmss = control.stability_margins(L, returnall=True)
        # phase margin and its crossover: python-control solves a polynomial (exact)
        for what, mine, theirs in [("phase margin", m.phase_margin[0], pm),
                                   ("gain crossover", m.gain_crossover_frequency[0], wgc)]:
            d = rel(mine, theirs)
            _record(kind, what, d)
            assert d < 1e-7, (what, mine, theirs)
        # gain margin: python-control leaves out the crossing at z = -1 (omega = pi/Ts), and
        # at omega = 0 when it falls back to its frequency grid (loops of small gain)
        wpc_mine = m.phase_crossover_frequency[0]
        ends = {0.0: 0.0 if kind == "continuous" else 1.0} if kind == "continuous" else {0.0: 1.0, math.pi / TS: -1.0}
        end = next((e for e in ends if abs(wpc_mine - e) <= 1e-12 * math.pi / TS), None)
        if end is not None and rel(m.gain_margin[0], gm) > 1e-7:
            end_cases += 1
            L_end = complex(np.squeeze(L(ends[end])))
            assert abs(L_end.imag) < 1e-9 * abs(L_end) and L_end.real < 0
            assert m.gain_margin[0] == pytest.approx(1.0 / abs(L_end), rel=1e-9)
            # it is chosen because it is nearer 0 dB than every crossing python-control finds
            assert all(abs(math.log(m.gain_margin[0])) <= abs(math.log(g)) + 1e-12 for g in np.atleast_1d(gms))
        else:
            for what, mine, theirs in [("gain margin", m.gain_margin[0], gm),
                                       ("phase crossover", m.phase_crossover_frequency[0], wpc)]:
                d = rel(mine, theirs)
                _record(kind, what, d)
                assert d < 1e-7, (what, mine, theirs, wpcs)
        # disk margin: python-control takes the worst grid point; the exact value is below it.
        # The grid: log-spaced, and dense around every closed-loop mode (python-control's poles)
        dm, dgm, dpm = control.disk_margins(L, _with_modes(grid, control.feedback(L, 1).poles(), kind))
        alpha = m.disk_margin[0]
        assert alpha <= dm * (1 + 1e-12)
        d = (dm - alpha) / dm
        _record(kind, "disk margin (grid)", d)
        assert d < 2e-3
        # ... and it is a value python-control's S takes: |S - 1/2| = 1/alpha at the peak
        w = m.disk_frequency[0]
        S = control.feedback(1, L)
        Sw = complex(np.squeeze(S(control_point(w, kind)))) if np.isfinite(w) else complex(np.squeeze(S.D))
        _record(kind, "disk peak value", abs(abs(Sw - 0.5) * alpha - 1.0))
        assert abs(Sw - 0.5) * alpha == pytest.approx(1.0, rel=1e-9)
        # the gain and phase it guarantees, python-control's formulas at the same alpha
        _, dgm_a, dpm_a = control.disk_margins(L, np.array([w if np.isfinite(w) else 1e9]), returnall=True)
        assert m.disk_gain_margin_db[0] == pytest.approx(dgm_a[0], rel=1e-6)
        assert m.disk_phase_margin[0] == pytest.approx(dpm_a[0], rel=1e-6)
    assert end_cases < N_LOOPS // 2  # most loops are compared directly
    print(f"\n{kind}: worst differences against python-control over {N_LOOPS} loops: {WORST[kind]}"
          f" ({end_cases} gain margins at ω = 0 or π/Ts checked in closed form)")


def test_delta_and_shift_loops_have_the_same_margins():
    rng = np.random.default_rng(5)
    for _ in range(10):
        G, K = random_loop(rng, "shift")
        a = lqgltr.loop_margins(G, K)
        b = lqgltr.loop_margins(G.to_delta(), K.to_delta())
        c = lqgltr.loop_margins(G.to_delta(), K)  # a shift compensator on a delta plant
        for x in (b, c):
            np.testing.assert_allclose(x.phase_margin, a.phase_margin, rtol=1e-8)
            np.testing.assert_allclose(x.gain_margin, a.gain_margin, rtol=1e-8)
            np.testing.assert_allclose(x.disk_margin, a.disk_margin, rtol=1e-8)


# ----------------------------------------------------------------------------
# closed forms
# ----------------------------------------------------------------------------


@pytest.mark.parametrize("k, a", [(3.0, 1.0), (10.0, 0.5), (0.5, 2.0)])
def test_first_order_continuous(k, a):
    m = lqgltr.loop_margins(lqgltr.StateSpace([[-a]], [[1.0]], [[1.0]]), static_gain(k))  # L = k/(s + a)
    assert m.stable and m.gain_margin[0] == math.inf and math.isnan(m.phase_crossover_frequency[0])
    if k > a:
        wc = math.sqrt(k * k - a * a)
        assert m.gain_crossover_frequency[0] == pytest.approx(wc, rel=1e-12)
        assert m.phase_margin[0] == pytest.approx(180.0 - math.degrees(math.atan(wc / a)), rel=1e-12)
    else:
        assert m.phase_margin[0] == math.inf and math.isnan(m.gain_crossover_frequency[0])
    # S - 1/2 = (s + a - k)/(2 (s + a + k)): its peak 1/2 is the value at infinity
    assert m.disk_margin[0] == pytest.approx(2.0, rel=1e-12)
    assert m.disk_frequency[0] == math.inf
    assert m.disk_phase_margin[0] == pytest.approx(90.0, rel=1e-9)


@pytest.mark.parametrize("k", [0.1, 2.0, 50.0])
def test_integrator(k):
    m = lqgltr.loop_margins(lqgltr.StateSpace([[0.0]], [[1.0]], [[1.0]]), static_gain(k))  # L = k/s
    assert m.stable
    assert m.gain_margin[0] == math.inf and m.gain_margin_db[0] == math.inf
    assert m.phase_margin[0] == pytest.approx(90.0, rel=1e-12)
    assert m.gain_crossover_frequency[0] == pytest.approx(k, rel=1e-12)
    # |S - 1/2| = |s - k| / (2 |s + k|) = 1/2 at every frequency: alpha = 2, gains (0, inf), ±90°
    assert m.disk_margin[0] == pytest.approx(2.0, rel=1e-12)
    assert m.disk_gain_range[0, 0] < 1e-6 and m.disk_gain_range[0, 1] > 1e6
    assert m.disk_phase_margin[0] == pytest.approx(90.0, rel=1e-9)


@pytest.mark.parametrize("k", [1.0, 4.0, 7.9])
def test_triple_pole(k):
    """L = k/(s + 1)³: phase -180° at ω = √3 where |L| = k/8; |L| = 1 at ω = √(k^(2/3) - 1)."""
    A = np.array([[-1.0, 1.0, 0.0], [0.0, -1.0, 1.0], [0.0, 0.0, -1.0]])
    m = lqgltr.loop_margins(lqgltr.StateSpace(A, [[0.0], [0.0], [1.0]], [[1.0, 0.0, 0.0]]), static_gain(k))
    assert m.stable
    assert m.phase_crossover_frequency[0] == pytest.approx(math.sqrt(3.0), rel=1e-12)
    assert m.gain_margin[0] == pytest.approx(8.0 / k, rel=1e-12)
    if k > 1.0:
        wc = math.sqrt(k ** (2.0 / 3.0) - 1.0)
        assert m.gain_crossover_frequency[0] == pytest.approx(wc, rel=1e-10)
        assert m.phase_margin[0] == pytest.approx(180.0 - 3.0 * math.degrees(math.atan(wc)), rel=1e-10)


@pytest.mark.parametrize("form", ["shift", "delta"])
@pytest.mark.parametrize("k, a", [(0.8, 0.5), (0.3, -0.4), (1.2, 0.9)])
def test_first_order_discrete(form, k, a):
    """L = k/(z - a): the phase crossover is z = -1 (ω = π/Ts), |z - a| = k at
    cos θ = (1 + a² - k²)/(2a), and |S - 1/2| peaks at z = 1 or z = -1."""
    G = lqgltr.DiscreteStateSpace([[a]], [[1.0]], [[1.0]], Ts=TS).to_form(form)
    m = lqgltr.loop_margins(G, static_gain(k, TS, form))
    assert m.stable == (abs(a - k) < 1)
    assert m.phase_crossover_frequency[0] == pytest.approx(math.pi / TS, rel=1e-14)
    assert m.gain_margin[0] == pytest.approx((1.0 + a) / k, rel=1e-12)
    c = (1 + a * a - k * k) / (2 * a)
    if -1 < c < 1:
        th = math.acos(c)
        assert m.gain_crossover_frequency[0] == pytest.approx(th / TS, rel=1e-10)
        pm = 180.0 - math.degrees(abs(np.angle(np.exp(1j * th) - a)))
        assert m.phase_margin[0] == pytest.approx(pm, rel=1e-10)
    peak = max(abs(1 - a - k) / (2 * abs(1 - a + k)), abs(1 + a + k) / (2 * abs(1 + a - k)))
    assert m.disk_margin[0] == pytest.approx(1.0 / peak, rel=1e-12)
    half = m.disk_margin[0] / 2
    assert m.disk_gain_range[0] == pytest.approx([(1 - half) / (1 + half), (1 + half) / (1 - half)], rel=1e-12)
    assert m.disk_phase_margin[0] == pytest.approx(math.degrees(2 * math.atan(half)), rel=1e-12)


def test_unstable_closed_loop_has_no_margins():
    A = np.array([[-1.0, 1.0, 0.0], [0.0, -1.0, 1.0], [0.0, 0.0, -1.0]])
    m = lqgltr.loop_margins(lqgltr.StateSpace(A, [[0.0], [0.0], [1.0]], [[1.0, 0.0, 0.0]]),
                            static_gain(10.0))  # 10/(s+1)³: unstable beyond k = 8
    assert not m.stable
    assert math.isnan(m.gain_margin[0]) and math.isnan(m.phase_margin[0])
    assert m.disk_margin[0] == 0.0 and m.multiloop_disk_margin == 0.0
    assert list(m.disk_gain_range[0]) == [1.0, 1.0] and m.disk_phase_margin[0] == 0.0
    assert m.phase_crossover_frequency[0] == pytest.approx(math.sqrt(3.0), rel=1e-12)  # still reported
    assert "UNSTABLE" in str(m)


def test_loop_without_compensator_is_the_loop_itself():
    A = np.array([[-1.0, 1.0, 0.0], [0.0, -1.0, 1.0], [0.0, 0.0, -1.0]])
    L = lqgltr.StateSpace(A, [[0.0], [0.0], [4.0]], [[1.0, 0.0, 0.0]])  # 4/(s+1)³
    m = lqgltr.loop_margins(L)
    assert m.gain_margin[0] == pytest.approx(2.0, rel=1e-12) and m.stable and m.at == "loop"


# ----------------------------------------------------------------------------
# p x p loops
# ----------------------------------------------------------------------------


def _two_by_two(rng, kind="continuous"):
    while True:
        n = 3
        if kind == "continuous":
            A = rng.normal(size=(n, n)) - 1.0 * np.eye(n)
        else:
            A = rng.normal(size=(n, n))
            A *= 0.8 / max(abs(np.linalg.eigvals(A)))
        B, C = rng.normal(size=(n, 2)), rng.normal(size=(2, n))
        k = rng.normal(size=(2, 2)) * 2
        G = lqgltr.StateSpace(A, B, C) if kind == "continuous" else lqgltr.DiscreteStateSpace(A, B, C, Ts=TS)
        K = static_gain(k, None if kind == "continuous" else TS)
        if lqgltr.feedback_loop(G, K).is_stable():
            return G, K


def _perturbed_input(G, f):
    """The plant with its inputs scaled by diag(f): G diag(f)."""
    if isinstance(G, lqgltr.StateSpace):
        return lqgltr.StateSpace(G.A, G.B * f, G.C, G.D * f)
    return lqgltr.DiscreteStateSpace(G.F, G.G * f, G.H, G.D * f, Ts=G.Ts, form=G.form)


def test_diagonal_loop_margins_are_the_channels():
    A = np.diag([-1.0, -2.0])
    G = lqgltr.StateSpace(A, np.eye(2), np.eye(2))  # diag(1/(s+1), 1/(s+2))
    K = static_gain(np.diag([4.0, 6.0]))
    m = lqgltr.loop_margins(G, K)
    for i, (kk, a) in enumerate([(4.0, 1.0), (6.0, 2.0)]):
        wc = math.sqrt(kk * kk - a * a)
        assert m.phase_margin[i] == pytest.approx(180.0 - math.degrees(math.atan(wc / a)), rel=1e-10)
        assert m.disk_margin[i] == pytest.approx(2.0, rel=1e-10)
    # μ of a diagonal matrix is its largest entry: the multiloop margin is the worse channel's
    assert m.multiloop_disk_margin == pytest.approx(min(m.disk_margin), rel=1e-8)
    assert m.multiloop_disk_margin_bounds[1] == pytest.approx(m.multiloop_disk_margin, rel=1e-8)


@pytest.mark.parametrize("kind", ["continuous", "shift"])
def test_loop_at_a_time_gain_margins_by_perturbation(kind):
    """Scaling input i by its gain margin puts a closed-loop pole on the boundary: just
    inside it the loop is stable, just beyond it unstable."""
    rng = np.random.default_rng(21 if kind == "continuous" else 22)
    checked = 0
    for _ in range(8):
        G, K = _two_by_two(rng, kind)
        m = lqgltr.loop_margins(G, K, at="input")
        assert m.stable
        for i in range(2):
            g = m.gain_margin[i]
            if not np.isfinite(g):
                continue
            for factor, stable in ((1 - 1e-4, True), (1 + 1e-4, False)):
                f = np.ones(2)
                f[i] = g * (factor if g > 1 else 2 - factor)  # just before / beyond the margin
                assert lqgltr.feedback_loop(_perturbed_input(G, f), K).is_stable() == stable, (i, g, factor)
            checked += 1
    assert checked >= 4


@pytest.mark.parametrize("kind", ["continuous", "shift"])
def test_multiloop_gain_range_is_safe_for_simultaneous_gains(kind):
    """Any real gains within the multiloop disk's range, in both channels at once, keep the
    loop stable; for some loop, the loop-at-a-time range is not safe simultaneously."""
    rng = np.random.default_rng(31 if kind == "continuous" else 32)
    for _ in range(6):
        G, K = _two_by_two(rng, kind)
        m = lqgltr.loop_margins(G, K, at="input")
        lo, hi = m.multiloop_gain_range
        assert m.multiloop_disk_margin <= min(m.disk_margin) * (1 + 1e-9)  # simultaneous is harder
        corners = [(lo, lo), (lo, hi), (hi, lo), (hi, hi)]
        draws = [tuple(np.exp(rng.uniform(np.log(lo), np.log(min(hi, 1e6)), 2))) for _ in range(20)]
        for f in corners + draws:
            f = np.clip(np.array(f) * (1 - 1e-6), lo * (1 + 1e-6), min(hi, 1e6) * (1 - 1e-6))
            assert lqgltr.feedback_loop(_perturbed_input(G, f), K).is_stable(), (f, lo, hi)


def test_mu_bounds_against_brute_force():
    rng = np.random.default_rng(41)
    theta = np.linspace(0, 2 * np.pi, 20001)
    logd = np.linspace(-8, 8, 20001)
    for _ in range(20):
        M = rng.normal(size=(2, 2)) + 1j * rng.normal(size=(2, 2))
        lower = max(np.max(np.abs(np.linalg.eigvals(M * np.array([1.0, np.exp(1j * t)])))) for t in theta[::20])
        upper = min(np.linalg.norm(np.diag([np.exp(x), 1.0]) @ M @ np.diag([np.exp(-x), 1.0]), 2)
                    for x in logd[::20])
        assert _mu_lower(M) >= lower * (1 - 1e-9)
        assert _mu_upper(M) <= upper * (1 + 1e-9)
        assert _mu_lower(M) == pytest.approx(_mu_upper(M), rel=1e-6)  # μ = its D-scaled bound for p = 2
    for _ in range(10):
        M = rng.normal(size=(3, 3)) + 1j * rng.normal(size=(3, 3))
        assert _mu_lower(M) <= _mu_upper(M) * (1 + 1e-9)
        assert _mu_upper(M) <= np.linalg.norm(M, 2) * (1 + 1e-12)
        assert _mu_lower(M) >= np.max(np.abs(np.linalg.eigvals(M))) * (1 - 1e-12)


def test_multiloop_bounds_agree_for_two_channels():
    rng = np.random.default_rng(51)
    for _ in range(5):
        G, K = _two_by_two(rng)
        m = lqgltr.loop_margins(G, K, at="output")
        lo, hi = m.multiloop_disk_margin_bounds
        assert lo <= hi * (1 + 1e-12)
        assert hi == pytest.approx(lo, rel=1e-5)


# ----------------------------------------------------------------------------
# the LTR claim on the margins
# ----------------------------------------------------------------------------


def _phi_margins(prob):
    """Margins of the Kalman filter loop Φ = H(zI − F)⁻¹Kp (14), (19), C(sI − A)⁻¹Kf."""
    sys, g = prob.plant, prob.filter_gains
    if isinstance(sys, lqgltr.StateSpace):
        return lqgltr.loop_margins(lqgltr.StateSpace(sys.A, g.Kf, sys.C))
    return lqgltr.loop_margins(lqgltr.DiscreteStateSpace(sys.F, g.Kp, sys.H, Ts=sys.Ts, form=sys.form))


def _gap(a, b):
    """Largest relative difference of the phase, gain and disk margins (1/GM when the
    target's gain margin is infinite, as the Kalman filter loop's is in continuous time)."""
    gm = abs(1 / a.gain_margin[0] - 1 / b.gain_margin[0]) if np.isinf(b.gain_margin[0]) \
        else rel(a.gain_margin[0], b.gain_margin[0])
    return max(rel(a.phase_margin[0], b.phase_margin[0]), gm, rel(a.disk_margin[0], b.disk_margin[0]))


@pytest.mark.parametrize("form", ["shift", "delta"])
def test_discrete_ltr_recovers_the_filter_loops_margins(form):
    from lqgltr.paper import paper_plant

    plant = paper_plant(0.5).innovation_form()  # minimum phase (zeros 0.077, -0.786 at Ts = 0.5)
    sys = lqgltr.DiscreteStateSpace(plant.F, plant.G, plant.H, Ts=0.5).to_form(form)
    assert sys.is_minimum_phase()
    Sw, Sv = np.eye(sys.nstates), [[0.1]]
    target = _phi_margins(lqgltr.LQGProblem(sys, Sw=Sw, Sv=Sv))
    assert np.isfinite(target.phase_margin[0]) and np.isfinite(target.gain_margin[0])
    gaps = [_gap(lqgltr.LQGProblem(sys, rho=r, Sw=Sw, Sv=Sv).margins(at="output"), target)
            for r in (1e-1, 1e-3, 1e-5, 1e-8)]
    assert gaps[0] > 1e-1  # a real test: with a large rho the margins differ
    assert all(b < a for a, b in zip(gaps, gaps[1:])), gaps
    assert gaps[-1] < 1e-3, gaps
    exact = lqgltr.LQGProblem(sys, Sw=Sw, Sv=Sv).margins(at="output")  # rho = 0: (12)/(24), Δ = 0
    assert _gap(exact, target) < 1e-8


def test_continuous_ltr_recovers_the_filter_loops_margins():
    # (s + 2)/((s + 1)(s + 3)(s + 4)) in observer-canonical form: minimum phase
    sys = lqgltr.StateSpace.from_transfer_function([1.0, 2.0], np.poly([-1.0, -3.0, -4.0]))
    W = sys.B @ sys.B.T * 1e3 + np.eye(3)
    target = _phi_margins(lqgltr.LQGProblem(sys, rho=1.0, W=W))
    # the Kalman filter loop: infinite gain margin, phase margin of at least 60°
    assert target.gain_margin[0] == math.inf and target.phase_margin[0] >= 60.0
    gaps = [_gap(lqgltr.LQGProblem(sys, rho=r, W=W).margins(at="output"), target)
            for r in (1e-6, 1e-8, 1e-10, 1e-12, 1e-14)]
    assert gaps[0] > 5e-2
    assert all(b < a for a, b in zip(gaps, gaps[1:])), gaps
    assert gaps[-1] < 5e-3, gaps


def test_armax_and_python_control_plants_are_accepted():
    from lqgltr.paper import paper_plant

    arx = paper_plant(0.5)
    prob = lqgltr.LQGProblem(arx, Sw=np.eye(3), Sv=[[0.1]])
    a = lqgltr.loop_margins(arx, prob.compensator(), at="output")
    b = prob.margins(at="output")
    np.testing.assert_array_equal(a.disk_margin, b.disk_margin)
    c = lqgltr.loop_margins(arx.innovation_form().to_control(), prob.compensator().to_control(), at="output")
    np.testing.assert_allclose(c.disk_margin, b.disk_margin, rtol=1e-9)
    np.testing.assert_allclose(c.phase_margin, b.phase_margin, rtol=1e-9)


def test_problem_margins_is_loop_margins_of_its_compensator():
    sys = lqgltr.DiscreteStateSpace([[0.5, 1.0], [-0.2, 0.3]], [[1.0], [0.5]], [[1.0, 0.0]], Ts=0.1)
    prob = lqgltr.LQGProblem(sys, rho=0.1, Sw=np.eye(2), Sv=[[1.0]])
    for controller in ("filter", "predictor"):
        a = prob.margins(controller=controller, at="input")
        b = lqgltr.loop_margins(sys, prob.compensator(controller), at="input")
        np.testing.assert_array_equal(a.disk_margin, b.disk_margin)
        np.testing.assert_array_equal(a.phase_margin, b.phase_margin)


# ----------------------------------------------------------------------------
# bad input
# ----------------------------------------------------------------------------


def test_bad_input_raises_typed_errors():
    G = lqgltr.StateSpace([[-1.0]], [[1.0]], [[1.0]])
    Gd = lqgltr.DiscreteStateSpace([[0.5]], [[1.0]], [[1.0]], Ts=0.1)
    K = static_gain(2.0)
    with pytest.raises(lqgltr.InvalidParameterError, match="at must be"):
        lqgltr.loop_margins(G, K, at="middle")
    with pytest.raises(lqgltr.InvalidParameterError, match="at must be"):
        lqgltr.loop_margins(G, K, at=None)
    with pytest.raises(lqgltr.InvalidParameterError, match="plant must be"):
        lqgltr.loop_margins(np.eye(1), K)
    with pytest.raises(lqgltr.InvalidParameterError, match="compensator must be"):
        lqgltr.loop_margins(G, 2.0)
    with pytest.raises(lqgltr.InvalidParameterError):
        lqgltr.loop_margins(Gd, K)  # discrete plant, continuous compensator
    with pytest.raises(lqgltr.InvalidParameterError, match="sampling periods differ"):
        lqgltr.loop_margins(Gd, static_gain(2.0, 0.2))
    with pytest.raises(lqgltr.ShapeError):
        lqgltr.loop_margins(G, static_gain(np.ones((2, 2))))
    with pytest.raises(lqgltr.ShapeError, match="square"):
        lqgltr.loop_margins(lqgltr.StateSpace([[-1.0]], [[1.0]], [[1.0], [2.0]]))
    with pytest.raises(lqgltr.SingularMatrixError):
        lqgltr.loop_margins(lqgltr.StateSpace([[-1.0]], [[1.0]], [[1.0]], [[-1.0]]))  # I + D_L = 0
    prob = lqgltr.LQGProblem(Gd, Sw=[[1.0]], Sv=[[1.0]])
    with pytest.raises(lqgltr.InvalidParameterError):
        prob.margins(at="inside")
    with pytest.raises(lqgltr.InvalidParameterError):
        prob.margins(controller="observer")
    with pytest.raises(lqgltr.LqgltrError):
        lqgltr.loop_margins("G", K)
    with pytest.raises(lqgltr.NonFiniteError):
        prob.recovery_report([1.0, np.nan])
    with pytest.raises(lqgltr.InvalidParameterError):
        prob.recovery_report(controller="observer")


# ----------------------------------------------------------------------------
# the recovery report and the sweep over rho
# ----------------------------------------------------------------------------


def _paper_sys(form="shift"):
    from lqgltr.paper import paper_plant

    p = paper_plant(0.5).innovation_form()
    return lqgltr.DiscreteStateSpace(p.F, p.G, p.H, Ts=0.5).to_form(form)


@pytest.mark.parametrize("form", ["shift", "delta"])
def test_report_of_exact_recovery(form):
    sys = _paper_sys(form)
    rep = lqgltr.LQGProblem(sys, Sw=np.eye(3), Sv=[[0.1]]).recovery_report()
    assert rep.max_error < 1e-10 and rep.max_relative_error < 1e-10
    assert rep.recovery_is_possible and rep.unstable_zeros.size == 0 and rep.closed_loop_stable
    assert "recovered" in rep.message
    assert _gap(rep.achieved_margins, rep.target_margins) < 1e-8
    assert rep.omega.max() <= math.pi / 0.5
    text = str(rep)
    assert "target Φ" in text and "achieved G·K" in text and "phase margin" in text


def test_report_error_against_python_control():
    sys = _paper_sys()
    prob = lqgltr.LQGProblem(sys, rho=1e-2, Sw=np.eye(3), Sv=[[0.1]])
    w = np.geomspace(1e-2, math.pi / 0.5, 300)
    rep = prob.recovery_report(w)
    Gc = control.ss(sys.F, sys.G, sys.H, sys.D, 0.5)
    Kc = prob.compensator().to_control()
    Phi = control.ss(sys.F, prob.filter_gains.Kp, sys.H, 0, 0.5)
    z = np.exp(1j * w * 0.5)
    d = np.abs(np.squeeze((Gc * Kc)(z)) - np.squeeze(Phi(z)))
    assert rep.max_error == pytest.approx(d.max(), rel=1e-9)
    assert rep.max_relative_error == pytest.approx((d / np.abs(np.squeeze(Phi(z)))).max(), rel=1e-9)
    assert rep.max_error > 1e-2  # rho = 1e-2 does not recover


def test_report_names_the_zero_that_blocks_recovery():
    # the paper's nominal part (-s + 1)/((s + 1)(s + 2)), sampled at Ts = 0.5
    G = lqgltr.StateSpace.from_transfer_function([-1.0, 1.0], np.poly([-1.0, -2.0])).to_discrete(0.5)
    zc = control.sample_system(control.tf([-1.0, 1.0], np.poly([-1.0, -2.0])), 0.5).zeros()
    bad = zc[np.abs(zc) > 1]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", lqgltr.NonMinimumPhaseWarning)
        rep0 = lqgltr.LQGProblem(G, Sw=np.eye(2), Sv=[[1.0]]).recovery_report()
    rep = lqgltr.LQGProblem(G, rho=1e-4, Sw=np.eye(2), Sv=[[1.0]]).recovery_report()
    for r in (rep0, rep):
        assert not r.recovery_is_possible
        np.testing.assert_allclose(np.sort(np.real(r.unstable_zeros)), np.sort(np.real(bad)), rtol=1e-9)
        assert "blocked" in r.message and "1.77" in r.message
    assert not rep0.closed_loop_stable and not rep0.achieved_margins.stable and "unstable" in rep0.message
    assert rep.closed_loop_stable and rep.max_relative_error > 0.1


def test_report_cond_hg():
    F = np.diag([0.5, 0.2])
    sys = lqgltr.DiscreteStateSpace(F, np.diag([1.0, 1e-3]), np.eye(2), Ts=1.0)
    rep = lqgltr.LQGProblem(sys, Sw=np.eye(2), Sv=np.eye(2)).recovery_report()
    assert rep.cond_HG == pytest.approx(1e3, rel=1e-12)
    assert rep.target_margins.nchannels == 2 and "multiloop" in str(rep)


def test_ltr_sweep():
    sys = _paper_sys()
    rhos = [1.0, 1e-2, 1e-4, 1e-6, 0.0]
    sw = lqgltr.ltr_sweep(sys, rhos, Sw=np.eye(3), Sv=[[0.1]])
    assert len(sw) == 5 and sw.disk_margin.shape == (5, 1) and sw.stable.all()
    for r, pm, dm in zip(rhos, sw.phase_margin[:, 0], sw.disk_margin[:, 0]):
        m = lqgltr.LQGProblem(sys, rho=r, Sw=np.eye(3), Sv=[[0.1]]).margins(at="output")
        assert pm == m.phase_margin[0] and dm == m.disk_margin[0]
    assert np.all(np.diff(sw.max_relative_error) < 0)  # minimum phase: the error falls with rho
    assert sw.max_relative_error[-1] < 1e-10
    assert sw.disk_margin[-1, 0] == pytest.approx(sw.target.disk_margin[0], rel=1e-8)
    df = sw.to_pandas()
    assert list(df["rho"]) == rhos and "disk_margin_1" in df and len(df) == 5
    with pytest.raises(lqgltr.ShapeError):
        lqgltr.ltr_sweep(sys, [], Sw=np.eye(3), Sv=[[0.1]])
    with pytest.raises(lqgltr.InvalidParameterError):
        lqgltr.ltr_sweep(sys, [1.0, -1.0], Sw=np.eye(3), Sv=[[0.1]])
    with pytest.raises(lqgltr.InvalidParameterError):
        lqgltr.ltr_sweep(sys, [1.0], Sw=np.eye(3), Sv=[[0.1]], at="middle")
    with pytest.raises(lqgltr.InvalidParameterError):
        lqgltr.ltr_sweep(sys, [1.0])  # no filter
    with pytest.raises(lqgltr.ShapeError):
        lqgltr.LQGProblem(sys, Sw=np.eye(3), Sv=[[0.1]]).recovery_report(np.ones((2, 2)))


@pytest.mark.parametrize("a", [5.0, 10.0, 20.0])
def test_spinning_satellite(a):
    """Doyle's spinning satellite, P = [[s − a², a(s + 1)], [−a(s + 1), s − a²]]/(s² + a²), with
    K = I: T = N/(s + 1) with
    N = [[1, a], [-a, 1]]. One loop broken, the other closed, is 1/s (PM 90° at ω = 1,
    infinite GM, α = 2); M = S − I/2 = (1/2 − x) I + a x J (x = 1/(1 + jω), J the rotation)
    is normal, μ = σ̄ = max|−1/2 + j(ω/2 + a)|/|1 + jω|, which peaks at ω = √(a² + 1) − a:
    α = 2/(a + √(a² + 1))."""
    G = lqgltr.StateSpace([[0.0, a], [-a, 0.0]], np.eye(2), [[1.0, a], [-a, 1.0]])
    m = lqgltr.loop_margins(G, static_gain(np.eye(2)), at="input")
    assert m.stable
    np.testing.assert_allclose(m.phase_margin, 90.0, rtol=1e-10)
    np.testing.assert_allclose(m.gain_crossover_frequency, 1.0, rtol=1e-10)
    assert np.all(np.isinf(m.gain_margin))
    np.testing.assert_allclose(m.disk_margin, 2.0, rtol=1e-9)
    alpha = 2.0 / (a + math.sqrt(a * a + 1.0))
    np.testing.assert_allclose(m.multiloop_disk_margin_bounds, alpha, rtol=1e-9)
    assert m.multiloop_frequency == pytest.approx(math.sqrt(a * a + 1.0) - a, rel=1e-5)
    h = alpha / 2  # the gains and phases a disk of that size allows in both channels at once
    assert m.multiloop_gain_range == pytest.approx([(1 - h) / (1 + h), (1 + h) / (1 - h)], rel=1e-9)
    assert m.multiloop_phase_margin == pytest.approx(math.degrees(2 * math.atan(h)), rel=1e-9)


def test_docs_example_runs():
    import pathlib
    import re

    text = (pathlib.Path(__file__).resolve().parent.parent / "docs" / "margins.md").read_text(encoding="utf-8")
    blocks = re.findall(r"```python\n(.*?)```", text, flags=re.S)
    assert blocks
    for code in blocks:
        exec(compile(code, "docs/margins.md", "exec"), {})


@pytest.mark.parametrize("kind", ["continuous", "shift"])
def test_loop_at_a_time_against_python_control(kind):
    """Channel i broken, the other closed: l_i = L_ii − L_ir (1 + L_rr)⁻¹ L_ri, built and
    measured by python-control (its frequency-response method for the discrete loops: the
    polynomial method finds spurious roots near the unit circle in the transfer function of
    this non-minimal interconnection)."""
    rng = np.random.default_rng(61 if kind == "continuous" else 62)
    compared = 0
    for _ in range(10):
        G, K = _two_by_two(rng, kind)
        for at in ("input", "output"):
            m = lqgltr.loop_margins(G, K, at=at)
            Gc, Kc = control_ss(G), control_ss(K)
            L = Kc * Gc if at == "input" else Gc * Kc
            for i in range(2):
                r = 1 - i
                li = L[i, i] - L[i, r] * control.feedback(1, L[r, r]) * L[r, i]
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    gm, pm, _sm, wpc, wgc, _wms = control.stability_margins(
                        li, method="poly" if kind == "continuous" else "frd")
                tol = 1e-6 if kind == "continuous" else 1e-3  # frd: interpolated response
                assert rel(m.phase_margin[i], pm) < tol, (at, i, m.phase_margin[i], pm)
                assert rel(m.gain_crossover_frequency[i], wgc) < tol
                if np.isfinite(m.phase_margin[i]):  # exact: python-control's l_i at the crossover
                    v = complex(np.squeeze(li(control_point(m.gain_crossover_frequency[i], kind))))
                    assert abs(v) == pytest.approx(1.0, rel=1e-9)
                    pm_exact = np.remainder(np.degrees(np.angle(v)), 360) - 180
                    assert pm_exact == pytest.approx(m.phase_margin[i], abs=1e-7)
                at_end = m.phase_crossover_frequency[i] in (0.0, math.pi / TS)
                if not at_end:
                    assert rel(m.gain_margin[i], gm) < tol, (at, i, m.gain_margin[i], gm)
                    compared += 1
    assert compared >= 10
