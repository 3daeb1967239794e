"""The refusal policy (``docs/conventions.md``, "Safeguards"): a refused design is held
only while the held law still stabilises the current model; else a detuned design of
the current model (the LQ gain of ``max(rho, nmp_rho)``, the LQ compensator in the
continuous formulation) takes its place once its own loop is stable and keeps a gain
margin on that model (the margin of ``fragile_design``), else the loop opens
(``u = 0``). Checked sample by sample with a fixed estimate swapped under the
controller, the closed loops computed here with NumPy (``reference_loop``) and the
fallback's gain with SciPy's DARE and CARE."""

import numpy as np
import pytest
import scipy.linalg as sl
from reference_loop import care, law_loop_stable, lq_compensator, sampled_loop_stable

import lqgltr
from lqgltr import _core
from lqgltr.config import LoopConfig

TS = 0.5
# the design's estimate: a = (a1, a2), b = (b1, b2) of a 2nd-order shift model, zero at -0.7
THETA_DESIGN = np.array([-1.2, 0.4, 0.1, 0.07])


def _model(theta, form):
    """(fcol, be, kp) of the innovation form of a shift or delta ARX estimate."""
    al, be = theta[:2], theta[2:]
    kp = -al if form == "shift" else np.array([2 / TS, 1 / TS**2]) - al
    return -al, be, kp


def _cheap_law(theta, form):
    fcol, be, kp = _model(theta, form)
    hg = be[0] if form == "shift" else TS * be[0]
    return (fcol, be, kp, np.array([-1 / hg, 0.0]))


def _shift_matrix(theta, form):
    """The model's F in shift units (I + Ts Fδ for a delta estimate)."""
    fcol = -np.asarray(theta[:2])
    F = np.array([[fcol[0], 1.0], [fcol[1], 0.0]])
    return F if form == "shift" else np.eye(2) + TS * F


def _lq_row(theta, form, rho):
    """L on m = F x̂[t|t], from SciPy's DARE with Q = e1 e1ᵀ, R = ρ (shift units)."""
    _, be, _ = _model(theta, form)
    Fs, Gs = _shift_matrix(theta, form), (1.0 if form == "shift" else TS) * be.reshape(2, 1)
    X = sl.solve_discrete_are(Fs, Gs, np.diag([1.0, 0.0]), np.array([[rho]]))
    return -(X @ Gs).ravel() / (rho + (Gs.T @ X @ Gs).item())


def _to_form(theta_shift, form):
    """The delta-form estimate of the shift-form ARX (a, b) (same model)."""
    if form == "shift":
        return np.asarray(theta_shift, float)
    alpha, beta, _ = lqgltr.ARMAX(theta_shift[:2], theta_shift[2:], Ts=TS).delta_parameters()
    return np.concatenate([alpha, beta])


def _controller(form, controller, theta, **kw):
    ctl = lqgltr.AdaptiveController(form=form, Ts=TS, order=2, estimate=False, warmup=0,
                                    theta0=list(theta), controller=controller, **kw)
    ctl.step(0.3)  # the first sample designs on theta
    assert ctl.has_design
    return ctl


# a refused estimate (|b̂1| far below hg_min) under which the held cheap design is unstable,
# and one under which it stays stable
REFUSED_UNSTABLE = np.array([-1.6, 0.9, 1e-9, 0.3])
REFUSED_STABLE = np.array([-1.2, 0.4, 1e-9, 0.07])


@pytest.mark.parametrize("form", ["shift", "delta"])
@pytest.mark.parametrize("controller", ["filter", "predictor"])
def test_a_held_design_that_destabilises_the_current_model_gives_way_to_the_lq_fallback(form, controller):
    design, refused = _to_form(THETA_DESIGN, form), _to_form(REFUSED_UNSTABLE, form)
    fcol, be, _ = _model(refused, form)
    # the premise, computed here: the held cheap law does not stabilise the refused model
    assert not law_loop_stable(fcol, be, _cheap_law(design, form), form, TS, controller)
    ctl = _controller(form, controller, design)
    ctl.set_theta(refused)
    ctl.step(0.1)
    sg = ctl.safeguards
    assert sg["small_hg"] == 1 and sg["fallback"] == 1 and sg["open_loop"] == 0, sg
    # the design is now the LQ design of the refused model for rho = nmp_rho (default 1e-4)
    L = _lq_row(refused, form, 1e-4)
    np.testing.assert_allclose(ctl.control_gain, L @ _shift_matrix(refused, form), rtol=1e-9, atol=0)
    # and its loop with that model is stable
    law = (*_model(refused, form), L)
    assert law_loop_stable(fcol, be, law, form, TS, controller)


@pytest.mark.parametrize("form", ["shift", "delta"])
def test_without_a_fallback_the_loop_opens_and_closes_again_on_the_next_design(form):
    design, refused = _to_form(THETA_DESIGN, form), _to_form(REFUSED_UNSTABLE, form)
    ctl = _controller(form, "filter", design, nmp_rho=0.0)
    ctl.set_theta(refused)
    u = ctl.step(0.1)
    sg = ctl.safeguards
    assert sg["open_loop"] == 1 and sg["fallback"] == 0, sg
    assert u == 0.0 and not ctl.has_design
    # u = 0 while the estimate stays refused (no design to hold, nothing counted)
    assert ctl.step(-0.4) == 0.0 and ctl.safeguards["open_loop"] == 1
    # a good estimate closes the loop again with its cheap-control design
    ctl.set_theta(design)
    assert ctl.step(0.2) != 0.0 and ctl.has_design
    np.testing.assert_allclose(ctl.control_gain, _cheap_law(design, form)[3] @ _shift_matrix(design, form),
                               rtol=1e-12)


@pytest.mark.parametrize("form", ["shift", "delta"])
def test_a_held_design_that_still_stabilises_the_model_is_held(form):
    design, refused = _to_form(THETA_DESIGN, form), _to_form(REFUSED_STABLE, form)
    fcol, be, _ = _model(refused, form)
    assert law_loop_stable(fcol, be, _cheap_law(design, form), form, TS, "filter")
    ctl = _controller(form, "filter", design)
    gain = ctl.control_gain
    ctl.set_theta(refused)
    ctl.step(0.1)
    sg = ctl.safeguards
    assert sg["small_hg"] == 1 and sg["fallback"] == 0 and sg["open_loop"] == 0, sg
    assert np.array_equal(ctl.control_gain, gain)


def test_two_channels_follow_the_same_rule():
    # two decoupled copies of the single-channel case: the p x p controller must act as
    # the single-channel one does on each
    p, d = 2, 8

    def block(theta):
        th = np.zeros((d, p))
        for j in range(p):
            th[[j, 2 + j, 4 + j, 6 + j], j] = theta  # A1, A2, B1, B2 diagonal
        return th

    ctl = lqgltr.AdaptiveController(p=2, form="shift", Ts=TS, order=2, estimate=False, warmup=0,
                                    theta0=block(THETA_DESIGN))
    ctl.step([0.3, -0.2])
    assert ctl.has_design
    ctl.set_theta(block(REFUSED_UNSTABLE))
    ctl.step([0.1, 0.1])
    sg = ctl.safeguards
    assert sg["small_hg"] == 1 and sg["fallback"] == 1, sg
    L = _lq_row(REFUSED_UNSTABLE, "shift", 1e-4)
    kc1 = L @ _shift_matrix(REFUSED_UNSTABLE, "shift")
    # the decoupled LQ design: each channel's gain on its own states (states ordered by
    # block: [x1 ch1, x1 ch2, x2 ch1, x2 ch2])
    kc = np.asarray(ctl.control_gain).reshape(p, 2 * p)
    np.testing.assert_allclose(kc[0, [0, 2]], kc1, rtol=1e-8)
    np.testing.assert_allclose(kc[1, [1, 3]], kc1, rtol=1e-8)
    np.testing.assert_allclose(kc[0, [1, 3]], 0.0, atol=1e-8 * np.abs(kc1).max())


# an estimate of the kind a transient leaves behind: an unstable pole (1.170) and an
# unstable zero (1.175) that nearly cancel, a second pole at 1.012; and one with stable
# poles and an unstable zero (-1.5) whose LQ design is robust
FRAGILE = np.array([-2.18, 1.183, 0.02179, -0.0256])
ROBUST = np.array([-1.2, 0.4, 0.1, 0.15])


def _margins(theta, form, controller, rho=1e-4):
    """Is the LQ law of theta stable with the model's b scaled by 1/1.02, 1 and 1.02?"""
    fcol, be, kp = _model(theta, form)
    law = (fcol, be, kp, _lq_row(theta, form, rho))
    return [law_loop_stable(fcol, s * be, law, form, TS, controller) for s in (1 / 1.02, 1.0, 1.02)]


@pytest.mark.parametrize("form", ["shift", "delta"])
@pytest.mark.parametrize("controller", ["filter", "predictor"])
def test_a_detuned_design_without_a_gain_margin_is_refused(form, controller):
    theta = _to_form(FRAGILE, form)
    # the premise, computed here: the LQ law of nmp_rho stabilises its model, but only
    # conditionally (lost with b scaled by 1/1.02 or 1.02)
    lo, nominal, hi = _margins(theta, form, controller)
    assert nominal and not (lo and hi)
    ctl = lqgltr.AdaptiveController(form=form, Ts=TS, order=2, estimate=False, warmup=0, theta0=list(theta),
                                    controller=controller)
    u = [ctl.step(y) for y in (0.3, -0.1, 0.2)]
    sg = ctl.safeguards
    assert sg["unstable_zero"] == 3 and sg["fragile_design"] == 3, sg
    # no design was ever accepted, so there is none to hold: u = 0
    assert not ctl.has_design and u == [0.0, 0.0, 0.0]


@pytest.mark.parametrize("form", ["shift", "delta"])
def test_a_fallback_without_a_gain_margin_opens_the_loop(form):
    # a held cheap design that does not stabilise the fragile model gives way to the
    # fallback, the LQ law of that model, which lacks the margin: the loop opens
    design, fragile = _to_form(THETA_DESIGN, form), _to_form(FRAGILE, form)
    fcol, be, _ = _model(fragile, form)
    assert not law_loop_stable(fcol, be, _cheap_law(design, form), form, TS, "filter")
    ctl = _controller(form, "filter", design)
    ctl.set_theta(fragile)
    u = ctl.step(0.1)
    sg = ctl.safeguards
    # the candidate's LQ law and then the fallback (the same law) are both refused
    assert sg["fragile_design"] == 1 and sg["fallback"] == 0 and sg["open_loop"] == 1, sg
    assert u == 0.0 and not ctl.has_design


@pytest.mark.parametrize("form", ["shift", "delta"])
def test_two_channels_refuse_a_fragile_design_too(form):
    # two decoupled copies of the fragile estimate: Θ = (A1, A2, B1, B2) with diagonal blocks
    theta = _to_form(FRAGILE, form)
    blocks = [np.diag([v, v]) for v in theta]  # A1, A2, B1, B2
    theta0 = np.concatenate([np.vstack([blk[:, j] for blk in blocks]) for j in range(2)]).reshape(2, -1).T
    ctl = lqgltr.AdaptiveController(form=form, Ts=TS, order=2, estimate=False, warmup=0, theta0=theta0, p=2)
    us = [ctl.step([y, -y]) for y in (0.3, -0.1, 0.2)]
    sg = ctl.safeguards
    assert sg["unstable_zero"] == 3 and sg["fragile_design"] == 3, sg
    assert not ctl.has_design and all(np.array_equal(u, [0.0, 0.0]) for u in us)


@pytest.mark.parametrize("form", ["shift", "delta"])
def test_a_detuned_design_with_a_gain_margin_is_accepted(form):
    theta = _to_form(ROBUST, form)
    assert all(_margins(theta, form, "filter"))
    ctl = _controller(form, "filter", theta)
    sg = ctl.safeguards
    assert sg["unstable_zero"] == 1 and sg["fragile_design"] == 0, sg
    np.testing.assert_allclose(ctl.control_gain, _lq_row(theta, form, 1e-4) @ _shift_matrix(theta, form),
                               rtol=1e-9, atol=0)


@pytest.mark.parametrize("form", ["shift", "delta"])
def test_the_lanes_refuse_the_same_fragile_designs(form, monkeypatch):
    # a random stable minimum-phase plant (tests/test_high_rate.py) on which early
    # transients leave such estimates behind; each seed bit for bit the scalar engine's
    from test_high_rate import _random_plant

    rng = np.random.default_rng(2026)
    num, den = [_random_plant(rng) for _ in range(7)][6]
    plant = lqgltr.ARMAX.from_continuous(num, den, Ts=0.02, sigma2=0.1)
    monkeypatch.setenv("LQGLTR_LANES", "auto")
    if _core.lane_width(LoopConfig(form=form, Ts=0.02)) == 1:
        pytest.skip("this CPU has no SIMD lanes")
    runs = {}
    for lanes in ("1", "auto"):
        monkeypatch.setenv("LQGLTR_LANES", lanes)
        runs[lanes] = lqgltr.monte_carlo(plant, seeds=range(8), form=form, N=1500)
    a, b = runs["1"], runs["auto"]
    assert a.safeguards["fragile_design"] > 0
    assert a.safeguards == b.safeguards
    for name in ("var", "ms", "ms_u", "diverged_at"):
        assert np.array_equal(getattr(a, name), getattr(b, name), equal_nan=True), name
    assert all(np.array_equal(a.seed_safeguards[k], b.seed_safeguards[k]) for k in a.safeguards)


# the continuous formulation (delta models, rho = 1e-3): refused estimates (|Ts β̂1| far
# below hg_min) under which the held continuous design is unstable; the LQ compensator
# of the first, the fallback, stabilises it only conditionally (not with β scaled by
# 1/1.02 or 1.02), that of the second with a margin of ±10 %
CONTINUOUS_FRAGILE = np.array([-7.74, 5.01, 2e-9, 2.48])
CONTINUOUS_ROBUST = np.array([-1.92, -7.79, 2e-9, 1.97])
RHO_C = 1e-3


def _continuous_design(theta):
    """The compensator (Φ, Γ, Kc) of CARE (32)-(36) for the delta estimate theta, sampled
    with the ZOH as the loop runs it (zoh-direct), from SciPy's CAREs."""
    A, be, kp = _delta_model(theta)
    n = 2
    B, C, k = be.reshape(n, 1), np.eye(n)[:1], kp.reshape(n, 1)
    Pc = care(A, B, C.T @ C, np.array([[RHO_C]]))
    Pf = care(A.T, C.T, k @ k.T, np.array([[1.0]]))
    Kc, Kf = -(B.T @ Pc).ravel() / RHO_C, (Pf @ C.T).ravel()
    aug = np.zeros((n + 1, n + 1))
    aug[:n, :n], aug[:n, n] = (A + np.outer(be, Kc) - np.outer(Kf, C[0])) * TS, Kf * TS
    E = sl.expm(aug)
    return E[:n, :n], E[:n, n], Kc


def _delta_model(theta):
    """(A, β, kp) of the delta estimate theta in observer canonical form."""
    al, be = np.asarray(theta[:2]), np.asarray(theta[2:])
    return np.array([[-al[0], 1.0], [-al[1], 0.0]]), be, np.array([2 / TS, 1 / TS**2]) - al


@pytest.mark.parametrize("refused,margin", [(CONTINUOUS_FRAGILE, False), (CONTINUOUS_ROBUST, True)],
                         ids=["fragile", "robust"])
@pytest.mark.parametrize("p", [1, 2])
@pytest.mark.parametrize("impl", ["zoh-direct", "zoh"])
def test_the_continuous_fallback_must_keep_a_gain_margin_too(refused, margin, p, impl):
    # p = 2: two decoupled copies of the single-channel estimates, whose LQ compensator is
    # the single-channel one on each channel (the p x p kernels, the same rule).
    # The premise, computed here: the held design does not stabilise the refused model;
    # the fallback does, with or without the margin
    design = _to_form(THETA_DESIGN, "delta")
    A, be, kp = _delta_model(refused)
    assert not sampled_loop_stable(A, be, _continuous_design(design), TS, impl)
    comp = lq_compensator(A, be, kp, RHO_C, TS, impl)
    stable = lambda s: sampled_loop_stable(A, s * be, comp, TS, impl)  # noqa: E731
    assert stable(1.0) and (stable(1 / 1.02) and stable(1.02)) == margin

    def theta0(theta):
        if p == 1:
            return list(theta)
        th = np.zeros((8, 2))
        for j in range(2):
            th[[j, 2 + j, 4 + j, 6 + j], j] = theta  # A1, A2, B1, B2 diagonal
        return th

    ctl = lqgltr.AdaptiveController(p=p, form="continuous", Ts=TS, order=2, estimate=False, warmup=0,
                                    theta0=theta0(design), rho=RHO_C, continuous_impl=impl)
    ctl.step(0.3 if p == 1 else [0.3, -0.2])
    assert ctl.has_design
    ctl.set_theta(theta0(refused))
    u = ctl.step(0.1 if p == 1 else [0.1, 0.1])
    sg = ctl.safeguards
    assert sg["small_hg"] == 1 and sg["fragile_design"] == 0, sg
    assert (sg["fallback"], sg["open_loop"], ctl.has_design) == ((1, 0, True) if margin else (0, 1, False)), sg
    if not margin:
        assert np.all(np.asarray(u) == 0.0)
    elif p == 1 and impl == "zoh-direct":
        # the fallback's gain is SciPy's
        np.testing.assert_allclose(ctl.control_gain, comp[2], rtol=1e-8)
