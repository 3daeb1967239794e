"""A plain NumPy/SciPy version of the adaptive loop, written from the paper's
equations independently of the Rust engine. Used by the tests (sample-for-sample
cross-check) and by ``benches/compare_loop.py`` (the speed baseline).

Only what the cross-check needs: ARX plant, RLS, shift / delta / continuous
formulations, cheap control (rho = 0) or LQ (rho > 0), no warm-up probing
(``warmup = 0`` in the engine), the "hold last good design" safeguard for
``|b1|`` below ``hg_min`` and for estimated zeros outside the stability region
(or, shift and delta, outside the disc with diameter ``[-ringing_limit, 1]``),
and in the continuous formulation for the sampled loop not stabilising its model, with
the held design checked against the current model and, when it fails, a detuned design
of the current model as the fallback (the LQ gain of ``max(rho, nmp_rho)`` in shift
and delta form, the discrete LQ compensator in the continuous form), else the open loop
(``docs/conventions.md``, "Safeguards"; the rule of ``reference_loop_mimo.py``); the filter-based (11)/(20) or
the predictor-based (16) control law; a set point, a load disturbance at the plant
input and the estimated offset term (``docs/tracking.md``), written here in absolute
coordinates — the filter carries the constant as a known input and the law regulates
towards the steady state found by solving the model's static equations with
``numpy.linalg.solve`` (the engine works in deviation coordinates and back-substitutes).
The Riccati equations are SciPy's solutions refined by Newton steps (``care``,
``dare``).
"""

from __future__ import annotations

from math import comb

import numpy as np
import scipy.linalg as sl


def shift_regressor(y, u, t, n, offset=False):
    """phi for y[t]: [-y[t-1..t-n], u[t-1..t-n]] (and 1 for the offset) with data
    before 0 taken as zero."""
    g = lambda v, i: v[i] if i >= 0 else 0.0  # noqa: E731
    return np.array([-g(y, t - i) for i in range(1, n + 1)] + [g(u, t - i) for i in range(1, n + 1)]
                    + [1.0] * offset)


def delta_k(v, t, n, k, ts):
    """δ^k v at t-n: sum_j binom(k, j) (-1)^(k-j) v[t-n+j] / ts^k."""
    g = lambda i: v[i] if i >= 0 else 0.0  # noqa: E731
    return sum(comb(k, j) * (-1) ** (k - j) * g(t - n + j) for j in range(k + 1)) / ts**k


def delta_regression(y, u, t, n, ts, offset=False):
    """(42) generalised: regressand δⁿy[t-n], regressor [-δ^{n-1}y, ..., -y, δ^{n-1}u, ..., u] at t-n
    (and 1 for the offset)."""
    z = delta_k(y, t, n, n, ts)
    lags = range(n - 1, -1, -1)
    phi = [-delta_k(y, t, n, k, ts) for k in lags] + [delta_k(u, t, n, k, ts) for k in lags]
    return z, np.array(phi + [1.0] * offset)


def rls(theta, P, phi, z, lam):
    eps = z - phi @ theta
    Pphi = P @ phi
    k = Pphi / (lam + phi @ Pphi)
    theta = theta + k * eps
    P = (P - np.outer(k, Pphi)) / lam
    return theta, 0.5 * (P + P.T)


def steady_state(F, g, dhat, r, delta):
    """(x_ss, u_ss) of the model with the constant ``dhat`` entering the last state:
    ``x = F x + g u + e_n d`` (shift) or ``0 = Fδ x + gδ u + e_n dδ`` (delta /
    continuous), ``x[0] = r``; by a linear solve."""
    n = F.shape[0]
    M = np.zeros((n + 1, n + 1))
    M[:n, :n] = F if delta else F - np.eye(n)
    M[:n, n] = g
    M[n, 0] = 1.0
    rhs = np.zeros(n + 1)
    rhs[n - 1] = -dhat
    rhs[n] = r
    sol = np.linalg.solve(M, rhs)
    return sol[:n], sol[n]


def care(A, B, Q, R):
    """The stabilising solution of the CARE ``AᵀX + XA − XBR⁻¹BᵀX + Q = 0``: SciPy's
    Schur-based solution refined by two Newton (Kleinman) steps on its residual, so that
    it is accurate to roundoff (the loop's early transients amplify a design's error)."""
    X = sl.solve_continuous_are(A, B, Q, R)

    def residual(X):
        return A.T @ X + X @ A - X @ B @ np.linalg.solve(R, B.T @ X) + Q

    for _ in range(2):
        Acl = A - B @ np.linalg.solve(R, B.T @ X)
        E = sl.solve_continuous_lyapunov(Acl.T, -residual(X))
        if not np.all(np.isfinite(E)):
            break
        X = X + 0.5 * (E + E.T)
    return X


def dare(A, B, Q, R):
    """The stabilising solution of the DARE ``X = AᵀXA − AᵀXB(R + BᵀXB)⁻¹BᵀXA + Q``:
    SciPy's solution refined by two Newton (Hewer) steps on its residual, as :func:`care`."""
    X = sl.solve_discrete_are(A, B, Q, R)

    def gain(X):
        return np.linalg.solve(R + B.T @ X @ B, B.T @ X @ A)

    def residual(X):
        return A.T @ X @ A - X - A.T @ X @ B @ gain(X) + Q

    for _ in range(2):
        Acl = A - B @ gain(X)
        E = sl.solve_discrete_lyapunov(Acl.T, residual(X))
        if not np.all(np.isfinite(E)):
            break
        X = X + 0.5 * (E + E.T)
    return X


def sampled_loop_stable(A, be, comp, ts, continuous_impl):
    """The delta model (A, be, h = e1) in shift units, F = I + Ts A, g = Ts be, with the
    compensator comp = (Φ, Γ, Kc) as it runs: is the closed loop Schur stable?"""
    Phi, Gam, Kc = comp
    n = len(be)
    C = np.zeros((1, n))
    C[0, 0] = 1
    Fm, Gm = np.eye(n) + ts * A, ts * be.reshape(n, 1)
    if continuous_impl == "zoh":
        Ux, Uc = np.zeros((1, 1)), Kc.reshape(1, n)
    else:
        Ux, Uc = (Kc @ Gam).reshape(1, 1), (Kc @ Phi).reshape(1, n)
    Mcl = np.block([[Fm + Gm @ Ux @ C, Gm @ Uc], [Gam.reshape(n, 1) @ C, Phi]])
    return bool(np.max(np.abs(np.linalg.eigvals(Mcl))) < 1)


def law_loop_stable(fcol, be, law, form, ts, controller):
    """The model (fcol, be, h = e1) in shift units with the shift or delta law
    law = (fcol, g, kp, L, …) in feedback, as the law runs: m = F x̂[t|t] (filter) or
    F x̂[t|t-1] (predictor), u = L m: is the closed loop Schur stable?"""
    n = len(be)
    s = 1.0 if form == "shift" else ts

    def shift_matrix(fc):
        Fc = np.zeros((n, n))
        Fc[:, 0] = fc
        Fc[: n - 1, 1:] += np.eye(n - 1)
        return Fc if form == "shift" else np.eye(n) + ts * Fc

    fcol_d, g_d, kp_d, L = law[:4]
    H = np.eye(n)[:1]
    Fm, Gm = shift_matrix(fcol), s * be.reshape(n, 1)
    Fl, Gl, Kl = shift_matrix(fcol_d), s * g_d.reshape(n, 1), s * kp_d.reshape(n, 1)
    L = np.asarray(L).reshape(1, n)
    # m, and the law's own next state, on the closed loop's state (x, x̂[t|t-1])
    innovation = np.hstack([Kl @ H, -Kl @ H])
    if controller == "filter":
        m = np.hstack([np.zeros((n, n)), Fl]) + innovation
        xi_next = m + Gl @ L @ m
    else:
        m = np.hstack([np.zeros((n, n)), Fl])
        xi_next = m + innovation + Gl @ L @ m
    x_next = np.hstack([Fm, np.zeros((n, n))]) + Gm @ L @ m
    Mcl = np.vstack([x_next, xi_next])
    return bool(np.max(np.abs(np.linalg.eigvals(Mcl))) < 1)


def keeps_gain_margin(fcol, be, law, form, ts, controller, margin=1.02):
    """Is the loop of ``law_loop_stable`` stable with the model's input gain ``be``
    scaled by ``1/margin`` and by ``margin``? (The gain margin the detuned designs must
    keep, ``docs/conventions.md``, "Safeguards".)"""
    return all(law_loop_stable(fcol, s * be, law, form, ts, controller) for s in (1 / margin, margin))


def lq_row(fcol, be, rho, form, ts):
    """The LQ gain L on m = F x̂[t|t] of the model in shift units: the DARE with
    Q = e1 e1ᵀ, R = ρ."""
    n = len(be)
    Fc = np.zeros((n, n))
    Fc[:, 0] = fcol
    Fc[: n - 1, 1:] += np.eye(n - 1)
    Fs = Fc if form == "shift" else np.eye(n) + ts * Fc
    Gs = (be if form == "shift" else ts * be).reshape(n, 1)
    Q = np.zeros((n, n))
    Q[0, 0] = 1
    X = dare(Fs, Gs, Q, np.array([[rho]]))
    return -(X @ Gs).ravel() / (rho + (Gs.T @ X @ Gs).item())


def lq_compensator(A, be, kp, rho, ts, continuous_impl):
    """The fallback: the DARE gain of the shift-unit delta model (Q = hᵀh, R = ρ) with
    its predictor gain Ts kp as the compensator (Φ, Γ, Kc) — the filter (21)-(22), (24)
    read after the update, the predictor law (16) read before (None when the DARE fails
    or an entry is not finite)."""
    n = len(be)
    C = np.zeros((1, n))
    C[0, 0] = 1
    Fm, Gm, Kp = np.eye(n) + ts * A, ts * be.reshape(n, 1), ts * kp.reshape(n, 1)
    R = np.array([[rho]])
    try:
        X = dare(Fm, Gm, C.T @ C, R)
    except (np.linalg.LinAlgError, ValueError):
        return None
    L = -np.linalg.solve(R + Gm.T @ X @ Gm, Gm.T @ X)
    if continuous_impl == "zoh":
        Kc = L @ Fm
        Phi = Fm + Gm @ Kc - Kp @ C
    else:
        Kc = L
        Phi = (Fm - Kp @ C) @ (np.eye(n) + Gm @ L)
    comp = (Phi, Kp.ravel(), Kc.ravel())
    return comp if all(np.all(np.isfinite(v)) for v in comp) else None


def run(a, b, noise, form, ts, n=2, rho=0.0, theta0=None, P0=100.0, lam=1.0, hg_min=1e-4, mu=1.0,
        continuous_impl="zoh-direct", nmp_rho=1e-4, controller="filter", offset=False, r=None, load=None,
        counts=None, ringing_limit=0.9):
    """Closed loop on the ARX plant A(q⁻¹)y = B(q⁻¹)u + e (+ the load at its input);
    returns (y, u, theta_hist). ``r``, ``load``: arrays of N samples or None. ``counts``:
    a dict that gets ``"fallback"``, the samples in which the fallback took the design's
    place, and ``"open_loop"``, those in which the loop was opened."""
    if counts is not None:
        counts["fallback"] = 0
        counts["open_loop"] = 0
        counts["fragile_design"] = 0
    N = len(noise)
    track = offset or r is not None
    r = np.zeros(N) if r is None else np.asarray(r, dtype=float)
    load = np.zeros(N) if load is None else np.asarray(load, dtype=float)
    npar = 2 * n + offset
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
                yt += bi * (u[t - i] + load[t - i])
        y[t] = yt
        # estimator
        if form == "shift":
            phi = shift_regressor(y, u, t, n, offset)
            theta, P = rls(theta, P, phi, yt, lam)
        else:
            z, phi = delta_regression(y, u, t, n, ts, offset)
            theta, P = rls(theta, P, phi, z, lam)
        th[t] = theta
        # design
        al, be = theta[:n], theta[n:2 * n]
        dhat = theta[2 * n] if offset else 0.0
        fcol = -al
        kp = -al if form == "shift" else cbin - al
        hg = be[0] if form == "shift" else ts * be[0]
        ok = abs(hg) >= hg_min
        if ok and track:
            B1 = np.sum(be) if form == "shift" else ts**n * be[-1]  # B(1) in shift units
            ok = abs(B1) >= hg_min
        rho_t = rho
        detuned = False
        if ok and rho == 0:
            zeros = np.roots(be)  # zeros of b1 z^(n-1) + ... (shift) or of β(γ)
            zz = zeros if form == "shift" else 1 + ts * zeros
            inside = bool(np.all(np.abs(zz) < 1))
            if form in ("shift", "delta"):
                # cancel only inside the disc with diameter [-ringing_limit, 1]
                centre, radius = (1 - ringing_limit) / 2, (1 + ringing_limit) / 2
                inside = inside and bool(np.all(np.abs(zz - centre) < radius))
            if not inside:
                ok = nmp_rho > 0
                rho_t = nmp_rho  # fallback LQ design that does not cancel the zero
                detuned = True
        F = np.zeros((n, n))
        F[:, 0] = fcol
        F[: n - 1, 1:] += np.eye(n - 1)
        accepted = False
        if ok and form in ("shift", "delta"):
            if rho_t == 0:
                L = np.zeros(n)
                L[0] = -1.0 / hg
            else:
                L = lq_row(fcol, be, rho_t, form, ts)
            cand = (fcol, be, kp, L, dhat)
            # the LQ gain in place of cheap control must keep a gain margin on its model
            if detuned and not keeps_gain_margin(fcol, be, cand, form, ts, controller):
                if counts is not None:
                    counts["fragile_design"] += 1
            else:
                design = cand
                accepted = True
        elif ok:
            A = F
            B = be.reshape(n, 1)
            C = np.zeros((1, n))
            C[0, 0] = 1
            k = kp.reshape(n, 1)
            try:
                Pc = care(A, B, C.T @ C, np.array([[rho]]))
                Pf = care(A.T, C.T, k @ k.T, np.array([[mu]]))
            except (np.linalg.LinAlgError, ValueError):
                Pc = None
            if Pc is not None:
                Kc = -(B.T @ Pc).ravel() / rho  # (33)
                Kf = (Pf @ C.T).ravel() / mu  # (36)
                Acl = A + np.outer(be, Kc) - np.outer(Kf, C[0])
                aug = np.zeros((n + 1, n + 1))
                aug[:n, :n] = Acl * ts
                aug[:n, n] = Kf * ts
                E = sl.expm(aug)
                Phi_c, Gam_c = E[:n, :n], E[:n, n]
                # the sampled compensator must stabilise the model it was designed from
                # (else refused)
                if sampled_loop_stable(A, be, (Phi_c, Gam_c, Kc), ts, continuous_impl):
                    design = ("continuous", Phi_c, Gam_c, Kc, A, be, Kf, dhat)
                    accepted = True
        if not accepted and have:
            # a held design must stabilise the current model; else a detuned design of
            # the current model (shift / delta: the LQ gain of max(ρ, nmp_rho); continuous:
            # the discrete LQ compensator), once its own loop is stable; else the open
            # loop (docs/conventions.md, "Safeguards")
            fb = None
            if form in ("shift", "delta"):
                held_ok = law_loop_stable(fcol, be, design, form, ts, controller)
                rho_fb = max(rho, nmp_rho)
                if not held_ok and rho_fb > 0:
                    cand = (fcol, be, kp, lq_row(fcol, be, rho_fb, form, ts), dhat)
                    if law_loop_stable(fcol, be, cand, form, ts, controller) and keeps_gain_margin(
                            fcol, be, cand, form, ts, controller):
                        fb = cand
            else:
                held_ok = sampled_loop_stable(F, be, design[1:4], ts, continuous_impl)
                comp = None if held_ok else lq_compensator(F, be, kp, rho, ts, continuous_impl)
                # ... whose loop keeps the gain margin of the detuned designs too
                if comp is not None and all(sampled_loop_stable(F, s * be, comp, ts, continuous_impl)
                                            for s in (1.0, 1 / 1.02, 1.02)):
                    fb = ("lq",) + comp + (F, be, dhat)
            if fb is not None:
                design = fb
                if counts is not None:
                    counts["fallback"] += 1
            elif not held_ok:
                have = False
                x = np.zeros(n)
                if counts is not None:
                    counts["open_loop"] += 1
        if accepted:
            have = True
        # filter and control, in absolute coordinates: the offset enters the last state
        # as a known input, the law regulates towards (x_ss, u_ss) (zero without a set
        # point and without the offset term)
        en = np.zeros(n)
        en[-1] = 1.0
        if not have:
            ut = 0.0
        elif form in ("shift", "delta"):
            fcol_d, g_d, kp_d, L, d_d = design
            Fm = np.zeros((n, n))
            Fm[:, 0] = fcol_d
            Fm[: n - 1, 1:] += np.eye(n - 1)
            xss, uss = steady_state(Fm, g_d, d_d, r[t], form == "delta") if track else (np.zeros(n), 0.0)
            Fshift = Fm if form == "shift" else np.eye(n) + ts * Fm
            ytil = yt - x[0]
            fx = fcol_d * x[0] + np.append(x[1:], 0.0)
            if controller == "filter":
                m = fx + kp_d * ytil if form == "shift" else x + ts * (fx + kp_d * ytil)  # F x̂[t|t]
                ut = uss + L @ (m - Fshift @ xss)  # (11), (20)
                x = m + g_d * ut + d_d * en if form == "shift" else m + ts * (g_d * ut + d_d * en)
            else:
                m = fx if form == "shift" else x + ts * fx  # F x̂[t|t-1]
                ut = uss + L @ (m - Fshift @ xss)  # (16)
                if form == "shift":
                    x = m + kp_d * ytil + g_d * ut + d_d * en  # (3)
                else:
                    x = m + ts * (kp_d * ytil + g_d * ut + d_d * en)  # (22)
        elif design[0] == "lq":
            # the fallback runs as the discrete compensator it is, on the deviations from
            # the current model's steady state
            _, Phi, Gam, Kc, A_d, B_d, d_d = design
            xss, uss = steady_state(A_d, B_d, d_d, r[t], True) if track else (np.zeros(n), 0.0)
            xd, yd = x - xss, yt - r[t]
            if continuous_impl == "zoh":
                ut = uss + Kc @ xd
                x = Phi @ xd + Gam * yd + xss
            else:
                xd = Phi @ xd + Gam * yd
                ut = uss + Kc @ xd
                x = xd + xss
        else:
            _, Phi, Gam, Kc, A_d, B_d, Kf_d, d_d = design
            xss, uss = steady_state(A_d, B_d, d_d, r[t], True) if track else (np.zeros(n), 0.0)
            # x̂' = (A + B Kc − Kf C) x̂ + Kf y + w, w = B (u_ss − Kc x_ss) + e_n d: exact ZOH
            w = B_d * (uss - Kc @ xss) + d_d * en
            aug = np.zeros((n + 2, n + 2))
            aug[:n, :n] = (A_d + np.outer(B_d, Kc) - np.outer(Kf_d, np.eye(n)[0])) * ts
            aug[:n, n] = Kf_d * ts
            aug[:n, n + 1] = w * ts
            E = sl.expm(aug)
            x_next = E[:n, :n] @ x + E[:n, n] * yt + E[:n, n + 1]
            if continuous_impl == "zoh":
                ut = uss + Kc @ (x - xss)  # strictly proper sampled compensator
                x = x_next
            else:
                x = x_next
                ut = uss + Kc @ (x - xss)  # output read after the update
        u[t] = ut
    return y, u, th
