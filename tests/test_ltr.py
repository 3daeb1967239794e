"""Tests of lqgltr.ltr: gains (12), (24), (32)-(36), compensators, recovery (15), (25).

References used: scipy.linalg Riccati solvers and signal.cont2discrete, python-control
(dlqr, lqr, ss, feedback, frequency_response, forced_response), plain NumPy
simulations of the recursions (3), (7), (21)-(23), and closed forms.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
import scipy.linalg as sl
import scipy.signal as ss

import lqgltr
from lqgltr import (
    InvalidParameterError,
    NonFiniteError,
    NonMinimumPhaseWarning,
    ShapeError,
    SingularMatrixError,
    ltr,
)

control = pytest.importorskip("control")

# the paper's nominal part (section 7): (-s+1)/((s+1)(s+2))
A_NOM = np.array([[-3.0, 1.0], [-2.0, 0.0]])
B_NOM = np.array([[-1.0], [1.0]])
C_NOM = np.array([[1.0, 0.0]])


def c2d(A, B, C, Ts):
    F, G, H, _, _ = ss.cont2discrete((A, B, C, np.zeros((C.shape[0], B.shape[1]))), Ts, "zoh")
    return F, G, H


def ref_kalman(F, H, Sw, Sv):
    P = sl.solve_discrete_are(F.T, H.T, Sw, Sv)
    Kf = P @ H.T @ np.linalg.inv(H @ P @ H.T + Sv)
    return F @ Kf, Kf, P


def random_min_phase(rng, n, m, Ts=0.3):
    """Random stable continuous plant, ZOH at Ts, kept if HG is well conditioned and all
    zeros (eigenvalues of (I - G (HG)^-1 H) F other than the m at 0) lie in |z| < 0.9."""
    while True:
        A = rng.standard_normal((n, n))
        A = A - (np.max(np.linalg.eigvals(A).real) + 0.5) * np.eye(n)
        B = rng.standard_normal((n, m))
        C = rng.standard_normal((m, n))
        F, G, H = c2d(A, B, C, Ts)
        HG = H @ G
        if np.linalg.cond(HG) > 1e3:
            continue
        Z = (np.eye(n) - G @ np.linalg.solve(HG, H)) @ F
        if np.max(np.abs(np.linalg.eigvals(Z))) < 0.9:
            return A, B, C, F, G, H


def filter_gain(F, H, rng):
    n, p = F.shape[0], H.shape[0]
    L = rng.standard_normal((n, n))
    return ref_kalman(F, H, L @ L.T + 0.1 * np.eye(n), np.eye(p))[1]


W_GRID = None


def grid(Ts, N=200):
    return np.geomspace(1e-3, np.pi / Ts, N)


# ----------------------------------------------------------------------------
# gains
# ----------------------------------------------------------------------------


def test_ltr_gain_shift_and_delta_closed_forms():
    rng = np.random.default_rng(0)
    _, _, _, F, G, H = random_min_phase(rng, 3, 1)
    Ts = 0.3
    Kc = ltr.ltr_gain(F, G, H, Ts=Ts)
    np.testing.assert_allclose(Kc, -np.linalg.inv(H @ G) @ H @ F, rtol=1e-12)  # (12)
    # H (F + G Kc) = 0: the output is dead-beat
    np.testing.assert_allclose(H @ (F + G @ Kc), 0, atol=1e-12)
    Fd, Gd = (F - np.eye(3)) / Ts, G / Ts
    Kd = ltr.ltr_gain(Fd, Gd, H, form="delta", Ts=Ts)
    ref = -(1 / Ts) * np.linalg.inv(H @ Gd) @ H @ (np.eye(3) + Ts * Fd)  # (24)
    np.testing.assert_allclose(Kd, ref, rtol=1e-10)
    np.testing.assert_allclose(Kd, Kc, rtol=1e-10)  # (24) == (12), docs/conventions.md


def test_ltr_gain_singular_HG():
    F = np.array([[0.5, 1.0], [0.0, 0.3]])
    G = np.array([[0.0], [1.0]])
    H = np.array([[1.0, 0.0]])  # HG = 0
    with pytest.raises(SingularMatrixError):
        ltr.ltr_gain(F, G, H, Ts=0.1)
    with pytest.raises(SingularMatrixError):
        ltr.recovery(F, G, H, np.ones((2, 1)), [0.1, 1.0], Ts=0.1)
    with pytest.raises(np.linalg.LinAlgError):  # part of the LinAlgError family
        ltr.ltr_gain((F - np.eye(2)) / 0.1, G / 0.1, H, form="delta", Ts=0.1)


def test_lq_gain_shift_matches_dlqr_and_delta_equivalent():
    rng = np.random.default_rng(1)
    _, _, _, F, G, H = random_min_phase(rng, 3, 2)
    Ts, rho = 0.3, 0.05
    Kc, X = ltr.lq_gain(F, G, H, rho, Ts=Ts)
    Kref, Xref, _ = control.dlqr(F, G, H.T @ H, rho * np.eye(2))
    np.testing.assert_allclose(Kc, -Kref, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(X, Xref, rtol=1e-9, atol=1e-12)
    Fd, Gd = (F - np.eye(3)) / Ts, G / Ts
    Kd, Xd = ltr.lq_gain(Fd, Gd, H, rho, form="delta", Ts=Ts)
    np.testing.assert_allclose(Kd, Kc, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(Xd, Ts * X, rtol=1e-9, atol=1e-12)
    # the delta DARE written in delta matrices
    I = np.eye(3)
    Q, R = H.T @ H, rho * np.eye(2)
    res = (Q + Fd.T @ Xd + Xd @ Fd + Ts * Fd.T @ Xd @ Fd
           - (I + Ts * Fd).T @ Xd @ Gd @ np.linalg.solve(R + Ts * Gd.T @ Xd @ Gd,
                                                        Gd.T @ Xd @ (I + Ts * Fd)))
    assert np.linalg.norm(res) <= 1e-9 * np.linalg.norm(Xd)


def test_lq_gain_tends_to_cheap_control_for_min_phase():
    rng = np.random.default_rng(2)
    _, _, _, F, G, H = random_min_phase(rng, 3, 1)
    K0 = -np.linalg.inv(H @ G) @ H @ F
    errs = [np.linalg.norm(ltr.lq_gain(F, G, H, r, Ts=0.3).Kc - K0) for r in (1e-2, 1e-4, 1e-6)]
    assert errs[0] > errs[1] > errs[2]
    assert errs[2] < 1e-3 * np.linalg.norm(K0)


def test_continuous_gains_match_scipy_and_control():
    A, B, C = A_NOM, B_NOM, C_NOM
    rho = 1e-3
    Kc, P = ltr.lq_gain(A, B, C, rho, form="continuous")
    Pref = sl.solve_continuous_are(A, B, C.T @ C, rho * np.eye(1))  # (32)
    np.testing.assert_allclose(P, Pref, rtol=1e-10)
    np.testing.assert_allclose(Kc, -(B.T @ Pref) / rho, rtol=1e-10)  # (33)
    Klqr, _, _ = control.lqr(A, B, C.T @ C, rho)
    np.testing.assert_allclose(Kc, -Klqr, rtol=1e-8)
    W, mu = B @ B.T, 0.2
    fg = ltr.continuous_filter_gain(A, C, W, mu)
    Pmu = fg.P
    res = A @ Pmu + Pmu @ A.T + W - Pmu @ C.T @ C @ Pmu / mu  # (35)
    assert np.linalg.norm(res) < 1e-12 * max(1.0, np.linalg.norm(Pmu))
    np.testing.assert_allclose(fg.Kf, Pmu @ C.T / mu, rtol=1e-12)  # (36)
    Lref, _, _ = control.lqe(A, np.eye(2), C, W, mu * np.eye(1))
    np.testing.assert_allclose(fg.Kf, Lref, rtol=1e-8)
    assert np.all(np.linalg.eigvals(A - fg.Kf @ C).real < 0)


def test_discrete_filter_gains_match_scipy():
    rng = np.random.default_rng(3)
    _, _, _, F, G, H = random_min_phase(rng, 3, 2)
    Sw, Sv = np.diag([1.0, 0.5, 0.2]), np.diag([0.3, 0.7])
    Kp_ref, Kf_ref, P_ref = ref_kalman(F, H, Sw, Sv)
    fg = ltr.discrete_filter_gains(F, H, Sw, Sv)
    np.testing.assert_allclose(fg.Kf, Kf_ref, rtol=1e-9)
    np.testing.assert_allclose(fg.Kp, Kp_ref, rtol=1e-9)
    np.testing.assert_allclose(fg.P, P_ref, rtol=1e-9)
    Ts = 0.3
    fd = ltr.discrete_filter_gains((F - np.eye(3)) / Ts, H, Sw, Sv, form="delta", Ts=Ts)
    np.testing.assert_allclose(fd.Kf, Kf_ref / Ts, rtol=1e-9)
    np.testing.assert_allclose(fd.Kp, Kp_ref / Ts, rtol=1e-9)
    np.testing.assert_allclose(fd.Kp, F @ fd.Kf, rtol=1e-9)  # Kpδ = (I + Ts Fδ) Kfδ
    # one result type: the shift gains are kalman_gains', the delta ones carry their scaling
    kg = lqgltr.kalman_gains(F, H, Sw, Sv, Ts=Ts)
    assert type(fg) is type(fd) is type(kg) is lqgltr.KalmanGains
    assert (fg.form, fd.form, fd.Ts) == ("shift", "delta", Ts)
    np.testing.assert_allclose(fd.S, kg.S, rtol=1e-9)
    np.testing.assert_allclose(fd.Kf_delta, kg.Kf_delta, rtol=1e-9)
    np.testing.assert_allclose(fd.F_delta, kg.F_delta, rtol=1e-12)


def test_singular_F_filter_gain_is_defined():
    # F singular (a pure delay state): Kf from (8), not F^-1 Kp
    F = np.array([[0.0, 1.0], [0.0, 0.0]])
    H = np.array([[1.0, 0.0]])
    fg = ltr.discrete_filter_gains(F, H, np.eye(2), np.eye(1))
    _, Kf_ref, _ = ref_kalman(F, H, np.eye(2), np.eye(1))
    np.testing.assert_allclose(fg.Kf, Kf_ref, rtol=1e-10)


# ----------------------------------------------------------------------------
# compensators: derived from the recursions
# ----------------------------------------------------------------------------


def _simulate_filter_shift(F, G, H, Kc, Kf, y):
    """u[t] = Kc x̂[t|t] with the filter (6)+(3) run on an output sequence y."""
    x_pred = np.zeros(F.shape[0])
    us = []
    for yt in y:
        x_filt = x_pred + Kf @ (yt - H @ x_pred)  # (6)
        u = Kc @ x_filt  # (11)
        us.append(u)
        x_pred = F @ x_filt + G @ u  # x̂[t+1|t]
    return np.array(us)


def _simulate_predictor_shift(F, G, H, Kc, Kp, y):
    x = np.zeros(F.shape[0])
    us = []
    for yt in y:
        u = Kc @ x  # (16)
        us.append(u)
        x = F @ x + G @ u + Kp @ (yt - H @ x)  # (3)
    return np.array(us)


def _simulate_filter_delta(Fd, Gd, H, Kc, Kfd, Ts, y):
    """(21)-(22): x̂[t|t] = x̂[t|t-1] + Ts Kfδ ỹ, δx̂[t|t-1] from x̂[t|t]."""
    x_pred = np.zeros(Fd.shape[0])
    us = []
    for yt in y:
        x_filt = x_pred + Ts * Kfd @ (yt - H @ x_pred)  # (21)
        u = Kc @ x_filt  # (20)
        us.append(u)
        x_pred = x_filt + Ts * (Fd @ x_filt + Gd @ u)  # x̂[t+1|t] = F x̂[t|t] + G u
    return np.array(us)


def _control_response(sys, y):
    c = sys.to_control() if hasattr(sys, "to_control") else sys
    t = np.arange(y.shape[0]) * c.dt
    return control.forced_response(c, t, y.T).outputs.reshape(-1, y.shape[0]).T


@pytest.mark.parametrize("m", [1, 2])
def test_compensators_reproduce_the_recursions(m):
    rng = np.random.default_rng(10 + m)
    _, _, _, F, G, H = random_min_phase(rng, 3, m)
    Ts = 0.3
    Kf = filter_gain(F, H, rng)
    Kc = rng.standard_normal((m, 3))
    y = rng.standard_normal((40, m))
    # negative-feedback convention: u = -K y
    u_ref = _simulate_filter_shift(F, G, H, Kc, Kf, y)
    u = -_control_response(ltr.compensator(F, G, H, Kc, Kf, Ts=Ts), y)
    np.testing.assert_allclose(u, u_ref, rtol=1e-9, atol=1e-9)
    u_ref = _simulate_predictor_shift(F, G, H, Kc, F @ Kf, y)
    u = -_control_response(ltr.compensator(F, G, H, Kc, Kf, Ts=Ts, controller="predictor"), y)
    np.testing.assert_allclose(u, u_ref, rtol=1e-9, atol=1e-9)
    Fd, Gd, Kfd = (F - np.eye(3)) / Ts, G / Ts, Kf / Ts
    u_ref = _simulate_filter_delta(Fd, Gd, H, Kc, Kfd, Ts, y)
    u = -_control_response(ltr.compensator(Fd, Gd, H, Kc, Kfd, form="delta", Ts=Ts), y)
    np.testing.assert_allclose(u, u_ref, rtol=1e-9, atol=1e-9)
    # delta predictor: the shift predictor compensator converted
    kd = ltr.compensator(Fd, Gd, H, Kc, Kfd, form="delta", Ts=Ts, controller="predictor")
    ks = ltr.compensator(F, G, H, Kc, Kf, Ts=Ts, controller="predictor")
    w = grid(Ts, 30)
    np.testing.assert_allclose(kd.freqresp(w), ks.freqresp(w), rtol=1e-9, atol=1e-12)


def test_filter_compensator_closed_form_and_control_freqresp():
    """K(z) = -z Kc [zI - (I - Kf H)(F + G Kc)]^-1 Kf, evaluated with numpy and with
    python-control's frequency_response of the returned object."""
    rng = np.random.default_rng(5)
    _, _, _, F, G, H = random_min_phase(rng, 3, 2)
    Ts = 0.3
    Kf = filter_gain(F, H, rng)
    Kc = ltr.lq_gain(F, G, H, 0.1, Ts=Ts).Kc
    comp = ltr.compensator(F, G, H, Kc, Kf, Ts=Ts)
    w = grid(Ts, 25)
    M = (np.eye(3) - Kf @ H) @ (F + G @ Kc)
    ref = np.array([-z * Kc @ np.linalg.solve(z * np.eye(3) - M, Kf)
                    for z in np.exp(1j * w * Ts)])
    np.testing.assert_allclose(comp.freqresp(w), ref, rtol=1e-10, atol=1e-12)
    csys = control.ss(comp.F, comp.G, comp.H, comp.D, Ts)
    fr = control.frequency_response(csys, w)
    cref = np.moveaxis(np.asarray(fr.frdata), -1, 0)
    np.testing.assert_allclose(comp.freqresp(w), cref, rtol=1e-10, atol=1e-12)
    # and the loop G K against python-control's series connection
    gsys = control.ss(F, G, H, np.zeros((2, 2)), Ts)
    lref = np.moveaxis(np.asarray(control.frequency_response(gsys * csys, w).frdata), -1, 0)
    r = ltr.recovery(F, G, H, Kf, w, Ts=Ts, Kc=Kc)
    np.testing.assert_allclose(r.loop, lref, rtol=1e-9, atol=1e-12)


def test_continuous_compensator_closed_form():
    A, B, C = A_NOM, B_NOM, C_NOM
    Kc = ltr.lq_gain(A, B, C, 0.01, form="continuous").Kc
    Kf = ltr.continuous_filter_gain(A, C, B @ B.T).Kf
    comp = ltr.compensator(A, B, C, Kc, Kf, form="continuous")
    w = np.geomspace(0.01, 100, 20)
    Acl = A + B @ Kc - Kf @ C  # from x̂' = A x̂ + B u + Kf (y - C x̂), u = Kc x̂
    ref = np.array([-Kc @ np.linalg.solve(1j * x * np.eye(2) - Acl, Kf) for x in w])
    np.testing.assert_allclose(comp.freqresp(w), ref, rtol=1e-10)


def test_feedback_loop_matches_control_feedback():
    F, G, H = c2d(A_NOM, B_NOM, C_NOM, 0.5)
    Kf = ref_kalman(F, H, 0.5 * B_NOM @ B_NOM.T, np.eye(1) / 0.5)[1]
    Kc = ltr.lq_gain(F, G, H, 1e-3, Ts=0.5).Kc
    comp = ltr.compensator(F, G, H, Kc, Kf, Ts=0.5)
    plant = lqgltr.DiscreteStateSpace(F, G, H, Ts=0.5)
    cl = ltr.feedback_loop(plant, comp)
    ref = control.feedback(control.ss(F, G, H, 0, 0.5),
                           control.ss(comp.F, comp.G, comp.H, comp.D, 0.5), sign=-1)
    np.testing.assert_allclose(np.sort_complex(cl.poles().astype(complex)),
                               np.sort_complex(ref.poles()), atol=1e-9)
    w = grid(0.5, 20)
    rr = np.moveaxis(np.asarray(control.frequency_response(ref, w).frdata), -1, 0)
    np.testing.assert_allclose(cl.freqresp(w), rr, rtol=1e-9, atol=1e-12)


# ----------------------------------------------------------------------------
# the paper's claims
# ----------------------------------------------------------------------------


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("m", [1, 2])
def test_perfect_recovery_min_phase_shift_and_delta(seed, m):
    """(15), (25): Δ = G·K - Φ = 0 with (12)/(24) for minimum-phase square plants."""
    rng = np.random.default_rng(100 * m + seed)
    n = 2 + m
    _, _, _, F, G, H = random_min_phase(rng, n, m)
    Ts = 0.3
    Kf = filter_gain(F, H, rng)
    w = grid(Ts)
    with warnings.catch_warnings():
        warnings.simplefilter("error", NonMinimumPhaseWarning)
        r = ltr.recovery(F, G, H, Kf, w, Ts=Ts)
        rd = ltr.recovery((F - np.eye(n)) / Ts, G / Ts, H, Kf / Ts, w, form="delta", Ts=Ts)
    assert r.minimum_phase and rd.minimum_phase
    assert r.max_ratio <= 1e-9
    assert rd.max_ratio <= 1e-9
    # independent: Δ from the closed forms of G, K, Φ at a few frequencies
    Kc = -np.linalg.solve(H @ G, H @ F)
    M = (np.eye(n) - Kf @ H) @ (F + G @ Kc)
    for z in np.exp(1j * w[::50] * Ts):
        R = np.linalg.inv(z * np.eye(n) - F)
        Gz, Phi = H @ R @ G, H @ R @ F @ Kf
        Kz = -z * Kc @ np.linalg.solve(z * np.eye(n) - M, Kf)
        assert np.linalg.norm(Gz @ Kz - Phi, 2) <= 1e-9 * np.linalg.norm(Phi, 2)
    np.testing.assert_allclose(rd.phi, r.phi, rtol=1e-9, atol=1e-14)  # (19) == (14)
    assert r.closed_loop_stable and rd.closed_loop_stable
    assert r.sv_phi.shape == (w.size, m) and r.delta.shape == (w.size, m, m)


@pytest.mark.parametrize("m", [1, 2])
def test_predictor_controller_does_not_recover(m):
    rng = np.random.default_rng(7 + m)
    _, _, _, F, G, H = random_min_phase(rng, 2 + m, m)
    Ts = 0.3
    Kf = filter_gain(F, H, rng)
    r = ltr.recovery(F, G, H, Kf, grid(Ts), Ts=Ts, controller="predictor")
    assert r.max_ratio > 0.05
    n = 2 + m
    rd = ltr.recovery((F - np.eye(n)) / Ts, G / Ts, H, Kf / Ts, grid(Ts), form="delta", Ts=Ts,
                      controller="predictor")
    np.testing.assert_allclose(rd.ratio, r.ratio, rtol=1e-7, atol=1e-12)


def test_non_minimum_phase_nominal_plant():
    Ts = 0.5
    F, G, H = c2d(A_NOM, B_NOM, C_NOM, Ts)
    num, den = ss.ss2tf(F, G, H, np.zeros((1, 1)))
    zero = np.roots(np.trim_zeros(num[0], "f"))
    assert zero.size == 1 and abs(zero[0] - 1.7713) < 1e-3  # section 7: ≈ 1.77
    Kf = ref_kalman(F, H, Ts * B_NOM @ B_NOM.T, np.eye(1) / Ts)[1]
    w = grid(Ts)
    with pytest.warns(NonMinimumPhaseWarning):
        Kc0 = ltr.ltr_gain(F, G, H, Ts=Ts)
    with pytest.warns(NonMinimumPhaseWarning):
        r0 = ltr.recovery(F, G, H, Kf, w, Ts=Ts)
    assert not r0.minimum_phase
    # (12) cancels the zero: Δ vanishes only formally, the loop is unstable
    cl0 = control.feedback(control.ss(F, G, H, 0, Ts),
                           control.ss(r0.comp.F, r0.comp.G, r0.comp.H, r0.comp.D, Ts))
    assert np.max(np.abs(cl0.poles())) > 1.0
    assert np.min(np.abs(np.abs(cl0.poles()) - zero[0].real)) < 1e-6
    assert not r0.closed_loop_stable
    np.testing.assert_allclose(np.linalg.eigvals(F + G @ Kc0).real.max(), zero[0].real, rtol=1e-8)
    ratios = []
    for rho in (1e-2, 1e-4, 1e-6, 1e-8):
        with pytest.warns(NonMinimumPhaseWarning):
            r = ltr.recovery(F, G, H, Kf, w, Ts=Ts, rho=rho)
        cl = control.feedback(control.ss(F, G, H, 0, Ts),
                              control.ss(r.comp.F, r.comp.G, r.comp.H, r.comp.D, Ts))
        assert np.max(np.abs(cl.poles())) < 1.0  # the LQ gain stays stabilising
        assert r.closed_loop_stable
        ratios.append(r.max_ratio)
    assert min(ratios) > 0.05  # no perfect recovery as rho -> 0
    # the delta form says the same (zero at γ = (1.77 - 1)/Ts)
    with pytest.warns(NonMinimumPhaseWarning):
        rd = ltr.recovery((F - np.eye(2)) / Ts, G / Ts, H, Kf / Ts, w, form="delta", Ts=Ts,
                          rho=1e-6)
    assert not rd.minimum_phase and rd.closed_loop_stable and rd.max_ratio > 0.05


def _athans_slope(A, B, C, rhos, band):
    Kf = ltr.continuous_filter_gain(A, C, B @ B.T).Kf
    w = np.geomspace(*band, 150)
    ratios = np.array([ltr.recovery(A, B, C, Kf, w, form="continuous", rho=r).max_ratio
                       for r in rhos])
    return ratios, np.polyfit(np.log(rhos), np.log(ratios), 1)[0]


def test_continuous_recovery_as_rho_to_zero_relative_degree_one():
    """Athans: lim_{ρ→0} G(s) K_ρ(s) = Φ(s) for a minimum-phase plant; for relative
    degree 1 the error decays like ρ^(1/2)."""
    sysc = lqgltr.StateSpace.from_transfer_function([1, 2], [1, 4, 3])  # (s+2)/((s+1)(s+3))
    rhos = np.geomspace(1e-8, 1e-4, 5)
    ratios, slope = _athans_slope(sysc.A, sysc.B, sysc.C, rhos, (0.01, 10.0))
    assert np.all(np.diff(ratios) > 0)
    assert ratios[0] < 1e-2
    assert 0.4 < slope < 0.6


def test_continuous_recovery_full_plant_relative_degree_two():
    sysc = lqgltr.StateSpace.from_transfer_function([1, 5], [1, 6, 11, 6])
    rhos = np.geomspace(1e-10, 1e-6, 5)
    ratios, slope = _athans_slope(sysc.A, sysc.B, sysc.C, rhos, (0.01, 10.0))
    assert np.all(np.diff(ratios) > 0)
    assert 0.2 < slope < 0.3  # ρ^(1/4) for relative degree 2


def test_continuous_nmp_does_not_recover():
    Kf = ltr.continuous_filter_gain(A_NOM, C_NOM, B_NOM @ B_NOM.T).Kf
    w = np.geomspace(0.01, 10, 100)
    with pytest.warns(NonMinimumPhaseWarning):
        r = ltr.recovery(A_NOM, B_NOM, C_NOM, Kf, w, form="continuous", rho=1e-8)
    assert r.max_ratio > 0.5 and r.closed_loop_stable


def test_delta_converges_to_continuous_as_Ts_to_zero():
    A, B, C = A_NOM, B_NOM, C_NOM  # CB = -1: G(z) -> 0 like Ts
    W = B @ B.T
    Ts = np.geomspace(1e-3, 1e-1, 5)
    study = ltr.delta_convergence(A, B, C, W, Ts, rho=1e-2)
    for key in ("Fdelta", "Gdelta", "G_gamma", "X_lq", "Kc_lq", "P_kf", "Kf", "Kp", "Phi",
                "K_comp", "G_z"):
        assert np.all(np.diff(study.errors[key]) > 0), key
        assert 0.8 < study.rates[key] < 1.2, (key, study.rates[key])
    assert study.errors["G_z"][0] < 1e-2
    # independent values at one Ts: scipy CARE vs scipy DARE on the delta problem
    Ts0 = Ts[0]
    F, G, H = c2d(A, B, C, Ts0)
    Pc = sl.solve_continuous_are(A, B, C.T @ C, 1e-2 * np.eye(1))
    Xd = sl.solve_discrete_are(F, G, Ts0 * C.T @ C, Ts0 * 1e-2 * np.eye(1))
    np.testing.assert_allclose(study.errors["X_lq"][0],
                               np.linalg.norm(Xd - Pc, 2) / np.linalg.norm(Pc, 2), rtol=1e-6)
    Kfc = sl.solve_continuous_are(A.T, C.T, W, np.eye(1)) @ C.T
    Kfd = ref_kalman(F, H, Ts0 * W, np.eye(1) / Ts0)[1] / Ts0
    np.testing.assert_allclose(study.errors["Kf"][0],
                               np.linalg.norm(Kfd - Kfc) / np.linalg.norm(Kfc), rtol=1e-6)


# ----------------------------------------------------------------------------
# entry points and bad input
# ----------------------------------------------------------------------------


def test_recovery_for_model_objects():
    Ts = 0.5
    d = lqgltr.StateSpace(A_NOM, B_NOM, C_NOM).to_discrete(Ts)
    full = lqgltr.ARMAX.from_continuous([1, 5], [1, 6, 11, 6], Ts=Ts)
    sysd = full.innovation_form()
    Kf = ref_kalman(sysd.F, sysd.H, np.eye(3), np.eye(1))[1]
    r1 = ltr.recovery_for(full, Kf, grid(Ts))
    r2 = ltr.recovery(sysd.F, sysd.G, sysd.H, Kf, grid(Ts), Ts=Ts)
    np.testing.assert_allclose(r1.delta, r2.delta)
    assert r1.max_ratio < 1e-9
    with pytest.warns(NonMinimumPhaseWarning):
        r3 = ltr.recovery_for(d.to_delta(), np.ones((2, 1)), grid(Ts), rho=1e-3)
    assert r3.form == "delta"
    band = r2.max_ratio_in(0.1, 1.0)
    assert band <= r2.max_ratio
    with pytest.raises(InvalidParameterError):
        r2.max_ratio_in(100.0, 200.0)
    with pytest.raises(InvalidParameterError):
        ltr.recovery_for("not a model", Kf, grid(Ts))


def test_bad_input():
    F, G, H = c2d(A_NOM, B_NOM, C_NOM, 0.5)
    Kf = np.ones((2, 1))
    w = grid(0.5, 10)
    with pytest.raises(InvalidParameterError):
        ltr.recovery(F, G, H, Kf, w)  # Ts missing
    with pytest.raises(InvalidParameterError):
        ltr.recovery(F, G, H, Kf, w, Ts=0.5, form="laplace")
    with pytest.raises(InvalidParameterError):
        ltr.recovery(F, G, H, Kf, w, Ts=0.5, controller="observer")
    with pytest.raises(InvalidParameterError):
        ltr.recovery(F, G, H, Kf, w, Ts=-1.0)
    with pytest.raises(InvalidParameterError):
        ltr.recovery(F, G, H, Kf, w, Ts=0.5, rho=-1.0)
    with pytest.raises(InvalidParameterError):
        ltr.recovery(A_NOM, B_NOM, C_NOM, Kf, w, form="continuous")  # rho = 0
    with pytest.raises(InvalidParameterError):
        ltr.recovery(A_NOM, B_NOM, C_NOM, Kf, w, form="continuous", rho=1.0, controller="predictor")
    with pytest.raises(ShapeError):
        ltr.recovery(F, np.ones((2, 2)), H, Kf, w, Ts=0.5)  # not square
    with pytest.raises(ShapeError):
        ltr.recovery(F, G, H, np.ones((3, 1)), w, Ts=0.5)
    with pytest.raises(ShapeError):
        ltr.recovery(F, G, H, Kf, np.ones((2, 2)), Ts=0.5)
    with pytest.raises(NonFiniteError):
        ltr.recovery(F, G, H, Kf, [0.1, np.nan], Ts=0.5)
    with pytest.raises(NonFiniteError):
        ltr.ltr_gain(np.full((2, 2), np.inf), G, H, Ts=0.5)
    with pytest.raises(InvalidParameterError):
        ltr.lq_gain(F, G, H, 0.0, Ts=0.5)
    with pytest.raises(InvalidParameterError):
        ltr.ltr_gain(A_NOM, B_NOM, C_NOM, form="continuous")
    with pytest.raises(InvalidParameterError):
        ltr.continuous_filter_gain(A_NOM, C_NOM, np.eye(2), mu=0.0)
    with pytest.raises(ShapeError):
        ltr.compensator(F, G, H, np.ones((2, 2)), Kf, Ts=0.5)
    with pytest.raises(InvalidParameterError):
        ltr.feedback_loop(lqgltr.StateSpace(A_NOM, B_NOM, C_NOM),
                          lqgltr.DiscreteStateSpace(F, G, H, Ts=0.5))
    with pytest.raises(InvalidParameterError):
        ltr.feedback_loop(lqgltr.DiscreteStateSpace(F, G, H, Ts=0.5),
                          lqgltr.DiscreteStateSpace(F, Kf, H, Ts=0.25))
    # an unstabilisable LQ problem: a pole at 2 not reachable from u
    with pytest.raises(lqgltr.NoStabilizingSolutionError):
        ltr.lq_gain(np.diag([2.0, 0.5]), np.array([[0.0], [1.0]]), np.array([[1.0, 1.0]]), 1.0,
                    Ts=0.1)


def test_lq_gain_shift_and_continuous_do_not_need_Ts():
    F = np.array([[0.5, 1.0], [-0.2, 0.3]])
    G = np.array([[0.0], [1.0]])
    H = np.array([[1.0, 0.0]])
    Kc, X = ltr.lq_gain(F, G, H, 0.1)
    Xs = sl.solve_discrete_are(F, G, H.T @ H, 0.1 * np.eye(1))
    np.testing.assert_allclose(X, Xs, rtol=1e-10)
    np.testing.assert_allclose(Kc, -np.linalg.solve(0.1 + G.T @ Xs @ G, G.T @ Xs @ F), rtol=1e-10)
    np.testing.assert_array_equal(ltr.lq_gain(F, G, H, 0.1, Ts=0.3).Kc, Kc)  # Ts unused in shift form
    with pytest.raises(InvalidParameterError):
        ltr.lq_gain(F, G, H, 0.1, Ts=-1.0)  # but a bad Ts is not ignored


def test_ltr_gain_overflow_is_a_singular_matrix_error():
    with pytest.raises(SingularMatrixError, match="overflows"):
        ltr.ltr_gain([[0.5]], [[1e-320]], [[1.0]])
    with pytest.raises(SingularMatrixError, match="Ts"):
        ltr.ltr_gain([[0.5, 1.0], [-0.2, 0.3]], [[1.0], [1.0]], [[1.0, 0.0]], form="delta", Ts=1e-320)


def test_delta_convergence_zero_A_reports_absolute_errors():
    # A = 0, B = C = 1: ZOH gives F = 1, G = Ts exactly, so Fδ = A and Gδ = B
    study = ltr.delta_convergence([[0.0]], [[1.0]], [[1.0]], [[1.0]], [0.1, 0.05])
    for v in study.errors.values():
        assert np.all(np.isfinite(v))
    np.testing.assert_array_equal(study.errors["Fdelta"], 0.0)
    np.testing.assert_allclose(study.errors["Gdelta"], 0.0, atol=1e-15)
    # X_lq: delta DARE (F = 1, G = Ts, Q = Ts, R = Ts rho) vs CARE P = sqrt(rho)
    for i, Ts in enumerate((0.1, 0.05)):
        Xd = sl.solve_discrete_are([[1.0]], [[Ts]], [[Ts]], [[Ts * 1e-2]])
        assert study.errors["X_lq"][i] == pytest.approx(abs(Xd[0, 0] - 0.1) / 0.1, rel=1e-8)
    with pytest.raises(ShapeError):
        ltr.delta_convergence(A_NOM, np.eye(2), C_NOM, np.eye(2), [0.1, 0.05])
