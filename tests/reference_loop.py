"""A plain NumPy/SciPy version of the adaptive loop, written from the paper's
equations independently of the Rust engine. Used by the tests (sample-for-sample
cross-check) and by ``benches/compare_loop.py`` (the speed baseline).

Only what the cross-check needs: ARX plant, RLS, shift / delta / continuous
formulations, cheap control (rho = 0) or LQ (rho > 0), no warm-up probing
(``warmup = 0`` in the engine), the "hold last good design" safeguard for
``|b1|`` below ``hg_min`` and for estimated zeros outside the stability region.
"""

from __future__ import annotations

from math import comb

import numpy as np
import scipy.linalg as sl


def shift_regressor(y, u, t, n):
    """phi for y[t]: [-y[t-1..t-n], u[t-1..t-n]] with data before 0 taken as zero."""
    g = lambda v, i: v[i] if i >= 0 else 0.0  # noqa: E731
    return np.array([-g(y, t - i) for i in range(1, n + 1)] + [g(u, t - i) for i in range(1, n + 1)])


def delta_k(v, t, n, k, ts):
    """δ^k v at t-n: sum_j binom(k, j) (-1)^(k-j) v[t-n+j] / ts^k."""
    g = lambda i: v[i] if i >= 0 else 0.0  # noqa: E731
    return sum(comb(k, j) * (-1) ** (k - j) * g(t - n + j) for j in range(k + 1)) / ts**k


def delta_regression(y, u, t, n, ts):
    """(42) generalised: regressand δⁿy[t-n], regressor [-δ^{n-1}y, ..., -y, δ^{n-1}u, ..., u] at t-n."""
    z = delta_k(y, t, n, n, ts)
    phi = [-delta_k(y, t, n, k, ts) for k in range(n - 1, -1, -1)] + [delta_k(u, t, n, k, ts) for k in range(n - 1, -1, -1)]
    return z, np.array(phi)


def rls(theta, P, phi, z, lam):
    eps = z - phi @ theta
    Pphi = P @ phi
    k = Pphi / (lam + phi @ Pphi)
    theta = theta + k * eps
    P = (P - np.outer(k, Pphi)) / lam
    return theta, 0.5 * (P + P.T)


def run(a, b, noise, form, ts, n=2, rho=0.0, theta0=None, P0=100.0, lam=1.0, hg_min=1e-4, mu=1.0,
        continuous_impl="zoh-direct", nmp_rho=1e-4):
    """Closed loop on the ARX plant A(q⁻¹)y = B(q⁻¹)u + e; returns (y, u, theta_hist)."""
    N = len(noise)
    npar = 2 * n
    theta = np.zeros(npar) if theta0 is None else np.array(theta0, dtype=float)
    P = P0 * np.eye(npar)
    y = np.zeros(N)
    u = np.zeros(N)
    th = np.zeros((N, npar))
    x = np.zeros(n)
    have = False
    design = None
    cbin = np.array([comb(n, i) / ts**i for i in range(1, n + 1)])
    for t in range(N):
        # plant (37) with c = 0
        yt = noise[t]
        for i, ai in enumerate(a, start=1):
            if t - i >= 0:
                yt -= ai * y[t - i]
        for i, bi in enumerate(b, start=1):
            if t - i >= 0:
                yt += bi * u[t - i]
        y[t] = yt
        # estimator
        if form == "shift":
            phi = shift_regressor(y, u, t, n)
            theta, P = rls(theta, P, phi, yt, lam)
        else:
            z, phi = delta_regression(y, u, t, n, ts)
            theta, P = rls(theta, P, phi, z, lam)
        th[t] = theta
        # design
        al, be = theta[:n], theta[n:]
        fcol = -al
        kp = -al if form == "shift" else cbin - al
        hg = be[0] if form == "shift" else ts * be[0]
        ok = abs(hg) >= hg_min
        rho_t = rho
        if ok and rho == 0:
            zeros = np.roots(be)  # zeros of b1 z^(n-1) + ... (shift) or of β(γ)
            if form == "shift":
                inside = bool(np.all(np.abs(zeros) < 1))
            else:
                inside = bool(np.all(np.abs(1 + ts * zeros) < 1))
            if not inside:
                ok = nmp_rho > 0
                rho_t = nmp_rho  # fallback LQ design that does not cancel the zero
        if ok:
            F = np.zeros((n, n))
            F[:, 0] = fcol
            F[: n - 1, 1:] += np.eye(n - 1)
            if form in ("shift", "delta"):
                if rho_t == 0:
                    L = np.zeros(n)
                    L[0] = -1.0 / hg
                else:
                    Fs = F if form == "shift" else np.eye(n) + ts * F
                    Gs = (be if form == "shift" else ts * be).reshape(n, 1)
                    Q = np.zeros((n, n))
                    Q[0, 0] = 1
                    X = sl.solve_discrete_are(Fs, Gs, Q, np.array([[rho_t]]))
                    L = -(X @ Gs).ravel() / (rho_t + (Gs.T @ X @ Gs).item())
                design = (fcol, be, kp, L)
            else:
                Pc = None
                A = F
                B = be.reshape(n, 1)
                C = np.zeros((1, n))
                C[0, 0] = 1
                k = kp.reshape(n, 1)
                try:
                    Pc = sl.solve_continuous_are(A, B, C.T @ C, np.array([[rho]]))
                    Pf = sl.solve_continuous_are(A.T, C.T, k @ k.T, np.array([[mu]]))
                except (np.linalg.LinAlgError, ValueError):
                    Pc = Pf = None
            if form == "continuous" and Pc is not None:
                Kc = -(B.T @ Pc).ravel() / rho  # (33)
                Kf = (Pf @ C.T).ravel() / mu  # (36)
                Acl = A + np.outer(be, Kc) - np.outer(Kf, C[0])
                aug = np.zeros((n + 1, n + 1))
                aug[:n, :n] = Acl * ts
                aug[:n, n] = Kf * ts
                E = sl.expm(aug)
                Phi_c, Gam_c = E[:n, :n], E[:n, n]
                # the sampled compensator must stabilise the model it was designed from:
                # model x+ = (I + Ts A) x + Ts B u, y = C x; compensator as it runs
                Fm, Gm = np.eye(n) + ts * A, ts * B
                if continuous_impl == "zoh":
                    Ux, Uc = np.zeros((1, 1)), Kc.reshape(1, n)
                else:
                    Ux, Uc = (Kc @ Gam_c).reshape(1, 1), (Kc @ Phi_c).reshape(1, n)
                Mcl = np.block([[Fm + Gm @ Ux @ C, Gm @ Uc], [Gam_c.reshape(n, 1) @ C, Phi_c]])
                if np.max(np.abs(np.linalg.eigvals(Mcl))) < 1:
                    design = (Phi_c, Gam_c, Kc)
                else:
                    Pc = None  # refused: hold the last good design
            if form != "continuous" or Pc is not None:
                have = True
        # filter and control
        if not have:
            ut = 0.0
        elif form in ("shift", "delta"):
            fcol_d, g_d, kp_d, L = design
            ytil = yt - x[0]
            fx = fcol_d * x[0] + np.append(x[1:], 0.0)
            m = fx + kp_d * ytil if form == "shift" else x + ts * (fx + kp_d * ytil)
            ut = L @ m
            x = m + (g_d if form == "shift" else ts * g_d) * ut
        else:
            Phi, Gam, Kc = design
            if continuous_impl == "zoh":
                ut = Kc @ x  # strictly proper sampled compensator
                x = Phi @ x + Gam * yt
            else:
                x = Phi @ x + Gam * yt
                ut = Kc @ x  # output read after the update
        u[t] = ut
    return y, u, th
