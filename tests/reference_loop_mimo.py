"""A plain NumPy/SciPy version of the multivariable adaptive loop, written from the
equations (docs/mimo.md) independently of the Rust engine, for the sample-for-sample
cross-check in ``tests/test_mimo.py`` (as ``reference_loop.py`` is for the SISO loop).

Only what the cross-check needs: a p × p ARX plant, common-regressor RLS (textbook
covariance update), shift / delta / continuous formulations, cheap control (rho = 0) or
LQ (rho > 0), the filter-based (11)/(20) or the predictor-based law (16), no warm-up
probing (``warmup = 0`` in the engine), and the "hold the last good design" safeguards:
``σ_min(HG) < hg_min`` or ``cond(HG) > max_cond``, estimated transmission zeros outside
the stability region (LQ fallback with ``nmp_rho``), the sampled continuous loop not
stabilising its model; a held design checked against the current model, with a detuned
design of that model (the LQ gain of ``max(rho, nmp_rho)``, the LQ compensator in the
continuous form) or else the open loop when it fails. Set point, load and the offset term (docs/tracking.md): the law
regulates the deviation from the model's steady state for ``y = r``, found here by one
linear solve of the steady-state equations (the engine back-substitutes through the
block companion structure).
"""

from __future__ import annotations

from math import comb

import numpy as np
import scipy.linalg as sl


def _get(v, i):
    return v[i] if i >= 0 else np.zeros(v.shape[1])


def shift_regression(y, u, t, n):
    """(y[t], φ) with φ = [-y[t-1]; …; -y[t-n]; u[t-1]; …; u[t-n]]."""
    phi = [-_get(y, t - i) for i in range(1, n + 1)] + [_get(u, t - i) for i in range(1, n + 1)]
    return y[t], np.concatenate(phi)


def _delta_k(v, t, n, k, ts):
    """δ^k v at t-n (a vector): Σ_j binom(k, j) (-1)^(k-j) v[t-n+j] / ts^k."""
    return sum(comb(k, j) * (-1) ** (k - j) * _get(v, t - n + j) for j in range(k + 1)) / ts**k


def delta_regression(y, u, t, n, ts):
    """(δⁿy[t-n], [-δ^(n-1)y; …; -y; δ^(n-1)u; …; u] at t-n), channel by channel."""
    z = _delta_k(y, t, n, n, ts)
    phi = [-_delta_k(y, t, n, k, ts) for k in range(n - 1, -1, -1)] + \
          [_delta_k(u, t, n, k, ts) for k in range(n - 1, -1, -1)]
    return z, np.concatenate(phi)


def companion(blocks):
    """[[-M1, I, 0, …], …, [-Mn, 0, …]] for blocks M (n, p, p)."""
    n, p = blocks.shape[0], blocks.shape[1]
    F = np.zeros((n * p, n * p))
    for k in range(n):
        F[k * p:(k + 1) * p, :p] = -blocks[k]
        if k + 1 < n:
            F[k * p:(k + 1) * p, (k + 1) * p:(k + 2) * p] = np.eye(p)
    return F


def sampled_loop_stable(A, B, H, comp, ts, continuous_impl):
    """The delta model (A, B, H) in shift units, F = I + Ts A, G = Ts B, with the
    compensator comp = (Φ, Γ, Kc) as it runs: is the closed loop Schur stable?"""
    Phi, Gam, Kc = comp
    nn, p = B.shape
    Fm, Gm = np.eye(nn) + ts * A, ts * B
    if continuous_impl == "zoh":
        Ux, Uc = np.zeros((p, p)), Kc
    else:
        Ux, Uc = Kc @ Gam, Kc @ Phi
    Mcl = np.block([[Fm + Gm @ Ux @ H, Gm @ Uc], [Gam @ H, Phi]])
    return bool(np.max(np.abs(np.linalg.eigvals(Mcl))) < 1)


def lq_compensator(A, B, Kpd, H, rho, ts, continuous_impl):
    """The fallback: the DARE gain of the shift-unit delta model with its predictor gain
    Ts Kpδ, as the compensator (Φ, Γ, Kc) (None when the DARE fails)."""
    nn, p = B.shape
    Fm, Gm, Kp = np.eye(nn) + ts * A, ts * B, ts * Kpd
    R = rho * np.eye(p)
    try:
        X = sl.solve_discrete_are(Fm, Gm, H.T @ H, R)
    except (np.linalg.LinAlgError, ValueError):
        return None
    L = -np.linalg.solve(R + Gm.T @ X @ Gm, Gm.T @ X)
    if continuous_impl == "zoh":
        Kc = L @ Fm  # the predictor law (16)
        return Fm + Gm @ Kc - Kp @ H, Kp, Kc
    return (Fm - Kp @ H) @ (np.eye(nn) + Gm @ L), Kp, L  # the filter (21)-(22), (24)


def law_loop_stable(F, G, H, law, form, ts, controller):
    """The model (F, G, H) in shift units (``I + Ts F``, ``Ts G`` in delta form) with the
    shift or delta law ``law = (Fd, Gd, Kpd, L, …)`` in feedback, as the law runs:
    ``m = F x̂[t|t]`` (filter) or ``F x̂[t|t-1]`` (predictor), ``u = L m``: is the closed
    loop Schur stable?"""
    nn = F.shape[0]
    s = 1.0 if form == "shift" else ts
    shift = (lambda M: M) if form == "shift" else (lambda M: np.eye(nn) + ts * M)
    Fd, Gd, Kpd, L = law[:4]
    Fm, Gm = shift(F), s * G
    Fl, Gl, Kl = shift(Fd), s * Gd, s * Kpd
    Z = np.zeros((nn, nn))
    innovation = np.hstack([Kl @ H, -Kl @ H])  # Kp (y − H x̂[t|t-1]) with y = H x
    if controller == "filter":
        m = np.hstack([Z, Fl]) + innovation
        xi_next = m + Gl @ L @ m
    else:
        m = np.hstack([Z, Fl])
        xi_next = m + innovation + Gl @ L @ m
    x_next = np.hstack([Fm, Z]) + Gm @ L @ m
    return bool(np.max(np.abs(np.linalg.eigvals(np.vstack([x_next, xi_next])))) < 1)


def keeps_gain_margin(F, G, H, law, form, ts, controller, margin=1.02):
    """Is the loop of ``law_loop_stable`` stable with the model's input gain ``G``
    scaled by ``1/margin`` and by ``margin``? (The gain margin the detuned designs must
    keep, ``docs/conventions.md``, "Safeguards".)"""
    return all(law_loop_stable(F, s * G, H, law, form, ts, controller) for s in (1 / margin, margin))


def lq_gain(F, G, H, rho, form, ts):
    """The LQ gain ``L`` on ``m = F x̂[t|t]`` of the model in shift units (the DARE with
    ``Q = HᵀH``, ``R = ρ I``)."""
    nn, p = G.shape
    Fs = F if form == "shift" else np.eye(nn) + ts * F
    Gs = G if form == "shift" else ts * G
    R = rho * np.eye(p)
    X = sl.solve_discrete_are(Fs, Gs, H.T @ H, R)
    return -np.linalg.solve(R + Gs.T @ X @ Gs, Gs.T @ X)


def steady_state(F, G, dhat, r, form):
    """``(x_ss, u_ss)`` with ``H x_ss = r`` and ``x_ss = F x_ss + G u_ss + Eₙ d̂`` (shift)
    or ``0 = F x_ss + G u_ss + Eₙ d̂`` (delta, continuous: ``F`` is ``Fδ`` / ``A``)."""
    nn, p = G.shape
    E = np.zeros((nn, p))
    E[-p:] = np.eye(p)
    M = np.zeros((nn + p, nn + p))
    M[:nn, :nn] = np.eye(nn) - F if form == "shift" else F
    M[:nn, nn:] = -G if form == "shift" else G
    M[nn:, :p] = np.eye(p)
    rhs = np.concatenate([E @ dhat if form == "shift" else -E @ dhat, r])
    sol = np.linalg.solve(M, rhs)
    return sol[:nn], sol[nn:]


def run(A, B, noise, form, ts, n=2, rho=0.0, theta0=None, P0=100.0, lam=1.0, hg_min=1e-4, max_cond=1e4, mu=1.0,
        nmp_rho=1e-4, continuous_impl="zoh-direct", controller="filter", offset=False, r=None, load=None,
        ringing_limit=0.9):
    """Closed loop on the ARX plant ``y[t] = -Σ A_k y[t-k] + Σ B_k (u[t-k] + v[t-k]) + e[t]``.

    ``A``, ``B``: (na, p, p), (nb, p, p); ``noise``, the set point ``r`` and the load
    ``v`` (default zero): (N, p). Returns ``(y, u, theta)`` with ``theta`` of shape
    (N, d, p).
    """
    N, p = noise.shape
    r = np.zeros((N, p)) if r is None else np.asarray(r, dtype=float)
    load = np.zeros((N, p)) if load is None else np.asarray(load, dtype=float)
    tracking = offset or bool(np.any(r != 0))  # set-point mode for the whole run, as the engine's simulate
    d = 2 * n * p + int(offset)
    theta = np.zeros((d, p)) if theta0 is None else np.array(theta0, dtype=float)
    P = P0 * np.eye(d)
    y = np.zeros((N, p))
    u = np.zeros((N, p))
    th = np.zeros((N, d, p))
    nn = n * p
    x = np.zeros(nn)
    design = None
    H = np.eye(p, nn)
    cbin = np.concatenate([comb(n, k) / ts**k * np.eye(p) for k in range(1, n + 1)])  # Cδ of C = I
    for t in range(N):
        # plant (37), C = I, the load at its input
        yt = noise[t].copy()
        for k in range(A.shape[0]):
            if t - k - 1 >= 0:
                yt -= A[k] @ y[t - k - 1]
        for k in range(B.shape[0]):
            if t - k - 1 >= 0:
                yt += B[k] @ (u[t - k - 1] + load[t - k - 1])
        y[t] = yt
        # common-regressor RLS
        z, phi = shift_regression(y, u, t, n) if form == "shift" else delta_regression(y, u, t, n, ts)
        if offset:
            phi = np.append(phi, 1.0)  # the constant regressor of the offset term
        eps = z - theta.T @ phi
        Pphi = P @ phi
        K = Pphi / (lam + phi @ Pphi)
        theta = theta + np.outer(K, eps)
        P = (P - np.outer(K, Pphi)) / lam
        P = 0.5 * (P + P.T)
        th[t] = theta
        # design: Θᵀ = [A1 … An | B1 … Bn] (α, β in delta form)
        Tt = theta.T
        Ah = np.array([Tt[:, k * p:(k + 1) * p] for k in range(n)])
        Bh = np.array([Tt[:, nn + k * p: nn + (k + 1) * p] for k in range(n)])
        F = companion(Ah)
        G = Bh.reshape(nn, p)
        Kp = -Ah.reshape(nn, p) if form == "shift" else cbin - Ah.reshape(nn, p)
        dhat = Tt[:, -1] if offset else np.zeros(p)
        model = (F, G, dhat)
        s = 1.0 if form == "shift" else ts
        HG = s * Bh[0]

        def regular(M):
            sv = np.linalg.svd(M, compute_uv=False)
            return sv[-1] >= hg_min and sv[0] <= max_cond * sv[-1]

        ok = regular(HG)
        if ok and tracking:  # the steady state inverts B(1) (shift units)
            ok = regular(Bh.sum(axis=0) if form == "shift" else ts**n * Bh[-1])
        accepted = False
        rho_t = rho
        detuned = False
        if ok:
            # zeros of det(B1 z^(n-1) + … + Bn): eigenvalues of the companion of B1⁻¹B_k
            M = np.array([np.linalg.solve(Bh[0], Bh[k]) for k in range(1, n)]).reshape(n - 1, p, p)
            lam_z = np.linalg.eigvals(companion(M)) if n > 1 else np.zeros(0)
            if form == "shift":
                inside = bool(np.all(np.abs(lam_z) < 1))
            elif form == "delta":
                inside = bool(np.all(np.abs(1 + ts * lam_z) < 1))
            else:
                inside = bool(np.all(lam_z.real < 0))
            if form in ("shift", "delta"):
                # cancel only inside the disc with diameter [-ringing_limit, 1] of the z-plane
                zz = lam_z if form == "shift" else 1 + ts * lam_z
                centre, radius = (1 - ringing_limit) / 2, (1 + ringing_limit) / 2
                inside = inside and bool(np.all(np.abs(zz - centre) < radius))
            if not inside and rho == 0:
                ok = nmp_rho > 0
                rho_t = nmp_rho
                detuned = True
        if ok and form in ("shift", "delta"):
            L = -np.linalg.solve(HG, H) if rho_t == 0 else lq_gain(F, G, H, rho_t, form, ts)
            cand = (F, G, Kp, L, model)
            # the LQ gain in place of cheap control must keep a gain margin on its model
            if not (detuned and not keeps_gain_margin(F, G, H, cand, form, ts, controller)):
                design = cand
                accepted = True
        elif ok:
            Ac, Bc, Cc = F, G, H
            try:
                Pc = sl.solve_continuous_are(Ac, Bc, Cc.T @ Cc, rho_t * np.eye(p))
                Pf = sl.solve_continuous_are(Ac.T, Cc.T, Kp @ Kp.T, mu * np.eye(p))
            except (np.linalg.LinAlgError, ValueError):
                Pc = None
            if Pc is not None:
                Kc = -(Bc.T @ Pc) / rho_t  # (33)
                Kf = Pf @ Cc.T / mu  # (36)
                Acl = Ac + Bc @ Kc - Kf @ Cc
                aug = np.zeros((nn + p, nn + p))
                aug[:nn, :nn] = Acl * ts
                aug[:nn, nn:] = Kf * ts
                E = sl.expm(aug)
                Phi, Gam = E[:nn, :nn], E[:nn, nn:]
                if sampled_loop_stable(F, G, H, (Phi, Gam, Kc), ts, continuous_impl):
                    design = (Phi, Gam, Kc, model)
                    accepted = True
        if not accepted and design is not None:
            # a held design must stabilise the current model; else a detuned design of it
            # (shift / delta: the LQ gain of max(ρ, nmp_rho); continuous: the LQ
            # compensator), once its own loop is stable; else the open loop
            # (docs/conventions.md, "Safeguards")
            fb = None
            if form in ("shift", "delta"):
                held_ok = law_loop_stable(F, G, H, design, form, ts, controller)
                rho_fb = max(rho_t, nmp_rho)
                if not held_ok and rho_fb > 0:
                    cand = (F, G, Kp, lq_gain(F, G, H, rho_fb, form, ts), model)
                    if law_loop_stable(F, G, H, cand, form, ts, controller) and keeps_gain_margin(
                            F, G, H, cand, form, ts, controller):
                        fb = cand
            else:
                held_ok = sampled_loop_stable(F, G, H, design[:3], ts, continuous_impl)
                comp = None if held_ok else lq_compensator(F, G, Kp, H, rho_t, ts, continuous_impl)
                # ... whose loop keeps the gain margin of the detuned designs too
                if comp is not None and all(sampled_loop_stable(F, s * G, H, comp, ts, continuous_impl)
                                            for s in (1.0, 1 / 1.02, 1.02)):
                    fb = (*comp, model)
            if fb is not None:
                design = fb
            elif not held_ok:
                design = None
                x = np.zeros(nn)
        # filter and control law, on the deviations from the steady state when tracking
        if design is None:
            ut = np.zeros(p)
        else:
            Fm, Gm, dm = design[-1]
            xss, uss = steady_state(Fm, Gm, dm, r[t], form) if tracking else (np.zeros(nn), np.zeros(p))
            xd, yd = x - xss, yt - r[t]
            if form in ("shift", "delta"):
                Fd, Gd, Kpd, L, _ = design
                ytil = yd - xd[:p]
                if controller == "filter":
                    m = Fd @ xd + Kpd @ ytil if form == "shift" else xd + ts * (Fd @ xd + Kpd @ ytil)  # (6), (21)
                    ut = uss + L @ m
                    xd = m + s * Gd @ (ut - uss)  # (3), (22)
                else:
                    m = Fd @ xd if form == "shift" else xd + ts * (Fd @ xd)  # F x̂[t|t-1]
                    ut = uss + L @ m  # (16)
                    xd = m + s * (Kpd @ ytil + Gd @ (ut - uss))  # (3), (22)
            else:
                Phi, Gam, Kc, _ = design
                if continuous_impl == "zoh":
                    ut = uss + Kc @ xd
                    xd = Phi @ xd + Gam @ yd
                else:
                    xd = Phi @ xd + Gam @ yd
                    ut = uss + Kc @ xd
            x = xd + xss
        u[t] = ut
    return y, u, th
