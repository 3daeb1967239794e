"""Stationary Kalman gains (4), (5), (8) and delta form (21)-(22)."""

import numpy as np
import pytest
import scipy.linalg as sl

import lqgltr
from lqgltr import InvalidParameterError, NonFiniteError, NoStabilizingSolutionError, ShapeError


def reference(F, H, Sw, Sv):
    # independent: SciPy's DARE on the dual data, gains by plain NumPy
    P = sl.solve_discrete_are(F.T, H.T, Sw, Sv)
    S = H @ P @ H.T + Sv
    Kf = P @ H.T @ np.linalg.inv(S)
    Kp = F @ P @ H.T @ np.linalg.inv(S)
    return Kp, Kf, P, S


def test_against_scipy_reference():
    rng = np.random.default_rng(11)
    for _ in range(100):
        n, p = int(rng.integers(1, 7)), int(rng.integers(1, 3))
        F = rng.standard_normal((n, n))
        F *= rng.uniform(0.2, 1.3) / max(abs(np.linalg.eigvals(F)))
        H = rng.standard_normal((p, n))
        L = rng.standard_normal((n, n))
        Sw = L @ L.T + 1e-3 * np.eye(n)
        M = rng.standard_normal((p, p))
        Sv = M @ M.T + 0.1 * np.eye(p)
        g = lqgltr.kalman_gains(F, H, Sw, Sv)
        for ours, ref in zip((g.Kp, g.Kf, g.P, g.S), reference(F, H, Sw, Sv)):
            assert np.allclose(ours, ref, rtol=1e-9, atol=1e-11 * np.linalg.norm(ref))
        # (5) holds
        P = g.P
        rhs = F @ P @ F.T + Sw - F @ P @ H.T @ np.linalg.solve(H @ P @ H.T + Sv, H @ P @ F.T)
        assert np.linalg.norm(P - rhs) <= 1e-12 * np.linalg.norm(P)


def test_singular_f():
    # F singular (a pure delay); Kf from (8), Kp = F Kf (4)
    F = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, 0.0]])
    H = np.array([[1.0, 0.0, 0.0]])
    Sw = np.diag([0.1, 0.2, 1.0])
    Sv = np.array([[0.5]])
    g = lqgltr.kalman_gains(F, H, Sw, Sv)
    Kp, Kf, P, S = reference(F, H, Sw, Sv)
    assert np.allclose(g.Kf, Kf, rtol=1e-10)
    assert np.allclose(g.Kp, F @ g.Kf, rtol=0, atol=1e-15)
    assert np.allclose(g.Kp, Kp, rtol=1e-10, atol=1e-14)


def test_delta_relations():
    F = np.array([[1.19754, 1.0], [-0.44055, 0.0]])
    H = np.array([1.0, 0.0])
    Sw = np.array([[0.1, 0.02], [0.02, 0.05]])
    g = lqgltr.kalman_gains(F, H, Sw, 0.1, Ts=0.5)
    assert np.allclose(g.Kf_delta, g.Kf / 0.5) and np.allclose(g.Kp_delta, g.Kp / 0.5)
    assert np.allclose(g.F_delta, (F - np.eye(2)) / 0.5)
    assert np.allclose(g.Kp_delta, (np.eye(2) + 0.5 * g.F_delta) @ g.Kf_delta, rtol=1e-13)
    assert g.S.shape == (1, 1) and np.isclose(g.S[0, 0], g.P[0, 0] + 0.1)
    # Ts <= 0 is an invalid value; NaN/inf are non-finite, as for every other Ts in the package
    for bad, exc in [(0.0, InvalidParameterError), (-1.0, InvalidParameterError),
                     (np.nan, NonFiniteError), (np.inf, NonFiniteError),
                     ("0.5", InvalidParameterError), (True, InvalidParameterError)]:
        with pytest.raises(exc, match="Ts"):
            lqgltr.kalman_gains(F, H, Sw, 0.1, Ts=bad)
    assert lqgltr.kalman_gains(F, H, Sw, 0.1).Kp_delta is None


def test_errors():
    F = np.diag([2.0, 0.5])
    with pytest.raises(ShapeError):
        lqgltr.kalman_gains(F, np.ones((1, 3)), np.eye(2), 1.0)
    with pytest.raises(InvalidParameterError):
        lqgltr.kalman_gains(F, [1.0, 0.0], np.eye(2), -1.0)
    # unstable mode unobservable: (F, H) not detectable
    with pytest.raises(NoStabilizingSolutionError):
        lqgltr.kalman_gains(F, [0.0, 1.0], np.eye(2), 1.0)
