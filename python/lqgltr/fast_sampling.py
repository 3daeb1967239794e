"""The paper's plant sampled ever faster: the case for the δ operator and the
continuous-time design, measured (``docs/fast_sampling.md``).

The paper (sections 1, 5 and 6) argues for the δ form and the continuous-time design at
fast sampling: the shift-form model and its Riccati equations degenerate as ``Ts → 0``
(every pole and zero crowds towards ``z = 1``, the regressor's columns become nearly
equal), the δ form keeps them apart and tends to the continuous model. Its own study
(section 7) stops at ``Ts = 0.2``. :func:`study` runs the paper's continuous plant
``(s+5)/((s+1)(s+2)(s+3))`` with a physical noise model (:class:`lqgltr.NoisyPlant`: unit
process-noise intensity at the input, a sensor of per-sample variance 0.01) at each
sampling period, in the three formulations with their defaults, and measures:

- the output variance against the least any controller achieves (the innovation
  variance ``S`` of the sampled plant) and against the open loop;
- the control effort (mean square of ``u``), divergence, the safeguards' shares;
- the numerical side: the condition number of the estimator's information matrix
  ``Σ φ φᵀ`` in shift and δ parametrisation, computed on the loop's own data, and the
  correct digits of the LQ Riccati solutions of the true sampled model — shift DARE,
  δ DARE (:func:`lqgltr.lq_gain`) and the CARE (32) of the δ model, as the continuous
  formulation solves it — against a 50-digit reference (Newton's method in ``mpmath``).

:func:`report_section` writes the findings as Markdown from the numbers;
:func:`figure` draws them. ``lqgltr reproduce`` runs all three.
"""

from __future__ import annotations

from typing import Any, Callable, Optional, Sequence

import numpy as np

__all__ = ["RATES", "FORMS", "plant", "study", "riccati_digits", "regressor_condition", "open_loop_condition",
           "pole_condition", "report_section", "figure", "write_figure"]

#: The sampling periods of the study (seconds).
RATES = (0.5, 0.1, 0.02, 0.005, 0.001)
#: The formulations, each with its defaults (cheap control for shift and δ,
#: ``ρ = 0.001`` for the continuous design).
FORMS = ("shift", "delta", "continuous")
#: The control weight of the LQ designs whose Riccati solutions are measured.
RHO = 1e-3


def plant() -> Any:
    """The paper's continuous plant ``(s+5)/((s+1)(s+2)(s+3))`` (section 7) as a
    :class:`lqgltr.NoisyPlant`: process noise of unit intensity at the input
    (``E = B``, ``W = 1``) and a sensor of per-sample variance 0.01."""
    from .lti import StateSpace
    from .noise import NoisyPlant

    P = StateSpace.from_transfer_function([1, 5], [1, 6, 11, 6])
    return NoisyPlant(P.A, P.B, P.C, W=1.0, measurement_variance=0.01)


# ------------------------------------------------------------------ the estimator's conditioning

def regressor_condition(y: np.ndarray, u: np.ndarray, Ts: float, order: int = 2) -> dict:
    """``log10`` of the condition number of the information matrix ``Σ φ φᵀ`` of an ARX
    model of ``order`` on the data ``(y, u)``, in both parametrisations.

    - shift (37): ``φ[t] = [-y[t-1] … -y[t-n], u[t-1] … u[t-n]]``;
    - δ (42): ``φ[t] = [-δⁿ⁻¹y … -y, δⁿ⁻¹u … u]`` at ``t - n``, ``δ = (q - 1)/Ts``.

    Each column is scaled to unit norm first (the condition of the correlation matrix:
    RLS does not depend on the parameters' units, and scaling removes the factors
    ``Ts⁻ᵏ`` of the δ regressor); the condition number is then ``(σ_max/σ_min)²`` of the
    stacked regressors (their singular values, so that it is not limited by forming
    ``Σ φ φᵀ`` in floating point). A least-squares problem of condition ``κ`` loses about
    ``log10 κ`` digits of ``θ̂``; on closed-loop data, a feedback law that makes ``u`` a
    fixed combination of the regressors makes ``κ`` infinite whatever the
    parametrisation.
    """
    y = np.asarray(y, dtype=float).ravel()
    u = np.asarray(u, dtype=float).ravel()
    n = int(order)
    N = y.size
    shift = np.column_stack([-y[n - i:N - i] for i in range(1, n + 1)] + [u[n - i:N - i] for i in range(1, n + 1)])

    def deltas(v: np.ndarray) -> list:
        # δ^k v at t - n for k = n-1 … 0, over t = n … N-1
        out = []
        for k in range(n - 1, -1, -1):
            d = v.copy()
            for _ in range(k):
                d = (d[1:] - d[:-1]) / Ts
            out.append(d[: N - n])
        return out

    delta = np.column_stack([-c for c in deltas(y)] + deltas(u))

    def log_cond(phi: np.ndarray) -> float:
        norms = np.linalg.norm(phi, axis=0)
        if not np.all(norms > 0):
            return float("inf")
        s = np.linalg.svd(phi / norms, compute_uv=False)
        return float(2 * (np.log10(s[0]) - np.log10(s[-1]))) if s[-1] > 0 else float("inf")

    return {"shift": log_cond(shift), "delta": log_cond(delta)}


def pole_condition(Ts: float, the_plant: Any = None) -> dict:
    """``log10`` of the relative condition number of the sampled plant's poles as
    functions of its model's coefficients, in shift and δ form: the digits of the poles
    that a relative error in the coefficients (one rounding, ``2⁻⁵³``) costs.

    - shift: the roots ``zᵢ`` of ``A(z) = zⁿ + a1 zⁿ⁻¹ + … + an`` (37), each read as its
      continuous pole ``ln zᵢ / Ts``:
      ``κᵢ = Σ_k |a_k| |zᵢ|ⁿ⁻ᵏ / (|A'(zᵢ)| |zᵢ| |ln zᵢ|)``;
    - δ: the roots ``γᵢ`` of ``Aδ(γ) = γⁿ + α1 γⁿ⁻¹ + … + αn`` (42):
      ``κᵢ = Σ_k |α_k| |γᵢ|ⁿ⁻ᵏ / (|Aδ'(γᵢ)| |γᵢ|)``;

    the largest over the poles (``a0 = α0 = 1``). The shift coefficients crowd towards
    the binomial ones of ``(z - 1)ⁿ`` as ``Ts → 0``; the δ coefficients tend to the
    continuous polynomial's.
    """
    the_plant = plant() if the_plant is None else the_plant
    F = the_plant.sample(Ts)[0].F
    n = F.shape[0]

    def worst(c: np.ndarray, roots: np.ndarray, scale: Callable[[complex], float]) -> float:
        d = np.polyder(c)
        k = [np.sum(np.abs(c[1:]) * np.abs(r) ** np.arange(n - 1, -1, -1)) / (abs(np.polyval(d, r)) * scale(r))
             for r in roots]
        return float(np.log10(max(k)))

    a = np.poly(F)
    alpha = np.poly((F - np.eye(n)) / Ts)
    return {"shift": worst(a, np.roots(a), lambda z: abs(z) * abs(np.log(z))),
            "delta": worst(alpha, np.roots(alpha), lambda g: abs(g))}


def open_loop_condition(Ts: float, duration: float = 300.0, seed: int = 0, the_plant: Any = None) -> dict:
    """:func:`regressor_condition` on open-loop data: the plant driven by a white probing
    input ``u ~ N(0, 1)`` (the warm-up's) for ``duration`` seconds, its exact sampled
    model with the innovation noise (:meth:`lqgltr.NoisyPlant.sample`)."""
    from scipy import signal

    the_plant = plant() if the_plant is None else the_plant
    sys, S = the_plant.sample(Ts)
    N = max(30, int(round(duration / Ts)))
    rng = np.random.default_rng(seed)
    u = rng.standard_normal(N)
    e = rng.standard_normal(N) * np.sqrt(S[0, 0])
    model = (sys.F, np.hstack([sys.G, sys.K]), sys.H, np.array([[0.0, 1.0]]), Ts)
    _, y, _ = signal.dlsim(model, np.column_stack([u, e]))
    return regressor_condition(np.ravel(y), u, Ts)


# ------------------------------------------------------------------ the Riccati solutions' digits

def _mp_newton(A: Any, B: Any, Q: Any, R: Any, X0: np.ndarray, discrete: bool, steps: int = 8) -> Any:
    """Newton's method (Hewer for the DARE, Kleinman for the CARE) in ``mpmath`` from the
    float64 solution ``X0``: each step solves the Stein or Lyapunov equation of the
    current closed loop by its Kronecker form."""
    import mpmath as mp

    n = A.rows
    X = mp.matrix(X0.tolist())
    for _ in range(steps):
        if discrete:
            K = -mp.inverse(R + B.T * X * B) * (B.T * X * A)
        else:
            K = -mp.inverse(R) * (B.T * X)
        Ac = A + B * K
        rhs = Q + K.T * R * K
        M = mp.zeros(n * n, n * n)
        for i in range(n):
            for j in range(n):
                for k in range(n):
                    for m in range(n):
                        # vec(Acᵀ X Ac) or vec(Acᵀ X + X Ac), row-major vec
                        if discrete:
                            v = (1 if (i == k and j == m) else 0) - Ac[k, i] * Ac[m, j]
                        else:
                            v = (Ac[k, i] if j == m else 0) + (Ac[m, j] if i == k else 0)
                            v = -v
                        M[i * n + j, k * n + m] = v
        b = mp.matrix([rhs[i, j] for i in range(n) for j in range(n)])
        x = mp.lu_solve(M, b)
        X = mp.matrix([[x[i * n + j] for j in range(n)] for i in range(n)])
        X = (X + X.T) / 2
    return X


def _digits(X: np.ndarray, ref: Any) -> float:
    """Correct significant digits of ``X`` against the reference (Frobenius norms)."""
    import mpmath as mp

    n = ref.rows
    err = mp.sqrt(sum((mp.mpf(float(X[i, j])) - ref[i, j]) ** 2 for i in range(n) for j in range(n)))
    size = mp.sqrt(sum(ref[i, j] ** 2 for i in range(n) for j in range(n)))
    if err == 0:
        return 17.0
    return float(-mp.log10(err / size))


def riccati_digits(Ts: float, rho: float = RHO, the_plant: Any = None) -> dict:
    """Correct digits and ``log10 cond`` of the LQ Riccati solutions (``Q = HᵀH``,
    ``R = ρ``) of the exactly sampled plant at ``Ts``, in the three formulations:

    - ``shift``: the DARE of ``(F, G)`` (:func:`lqgltr.dare`);
    - ``delta``: the δ DARE of ``(Fδ, Gδ) = ((F - I)/Ts, G/Ts)`` (:func:`lqgltr.lq_gain`
      with ``form="delta"``), its solution ``Xδ = Ts X``;
    - ``continuous``: the CARE (32) of the δ model ``(Fδ, Gδ)``, the equation the
      continuous formulation solves from its δ estimate (:func:`lqgltr.care`).

    Each is compared with the solution of the same equation for the same float64 data
    computed to 50 digits (Newton's method in ``mpmath`` from the float64 solution).
    """
    import mpmath as mp

    from .ltr import lq_gain
    from .riccati import care, dare

    the_plant = plant() if the_plant is None else the_plant
    sys = the_plant.sample(Ts)[0]
    F, G, H = sys.F, sys.G, sys.H
    n = F.shape[0]
    Fd, Gd = (F - np.eye(n)) / Ts, G / Ts
    Q = H.T @ H
    R = np.array([[rho]])
    out = {}
    with mp.workdps(50):
        mpm = lambda a: mp.matrix(np.asarray(a, dtype=float).tolist())  # noqa: E731
        # shift
        X = dare(F, G, Q, R)
        ref = _mp_newton(mpm(F), mpm(G), mpm(Q), mpm(R), X, discrete=True)
        out["shift"] = (_digits(X, ref), float(np.log10(np.linalg.cond(X))))
        # delta: Xδ solves the shift DARE of (I + Ts Fδ, Ts Gδ) with Ts Q, Ts R (exact data Fδ, Gδ)
        Xd = lq_gain(Fd, Gd, H, rho, form="delta", Ts=Ts).X
        ts = mp.mpf(Ts)
        Fs = mp.eye(n) + ts * mpm(Fd)
        ref = _mp_newton(Fs, ts * mpm(Gd), ts * mpm(Q), ts * mpm(R), np.asarray(Xd), discrete=True)
        out["delta"] = (_digits(np.asarray(Xd), ref), float(np.log10(np.linalg.cond(Xd))))
        # continuous: the CARE of the delta model
        Xc = care(Fd, Gd, Q, R)
        ref = _mp_newton(mpm(Fd), mpm(Gd), mpm(Q), mpm(R), Xc, discrete=False)
        out["continuous"] = (_digits(Xc, ref), float(np.log10(np.linalg.cond(Xc))))
    return out


# ------------------------------------------------------------------ the study

def study(
    rates: Sequence[float] = RATES,
    seeds: int = 8,
    duration: float = 300.0,
    forms: Sequence[str] = FORMS,
    *,
    threads: Optional[int] = None,
    progress: bool = True,
    on_run: Optional[Callable[[], None]] = None,
) -> Any:
    """Run the paper's plant (:func:`plant`) at each sampling period in each formulation.

    Parameters
    ----------
    rates : sequence of float
        Sampling periods ``Ts > 0`` (seconds).
    seeds : int
        Monte Carlo seeds ``0 … seeds-1`` per rate and formulation.
    duration : float
        Seconds of plant time per run (``N = duration / Ts`` samples); the variance is
        taken over the last two thirds.
    forms : sequence of {"shift", "delta", "continuous"}
        The formulations, each with its defaults.
    threads : int, optional
        Monte Carlo threads.
    progress : bool
        A progress bar over the runs (tqdm, on stderr).
    on_run : callable, optional
        Called after each (rate, formulation) run (for a caller's own progress).

    Returns
    -------
    pandas.DataFrame
        One row per ``(Ts, form)``: ``N``, ``S`` (innovation variance), ``open_loop``
        (open-loop variance), ``var_median``, ``var_q25``, ``var_q75``, ``var_max``,
        ``var_over_S`` (median / S), ``ms_u_median``, ``diverged`` (seeds),
        the safeguards' shares of the samples (``small_hg``, ``unstable_zero``,
        ``ringing_zero``, ``fallback``, ``open_loop_share``), ``cond_shift`` and
        ``cond_delta`` (``log10`` condition of the information matrix of seed 0's data
        in each parametrisation, :func:`regressor_condition`), ``cond_probing_shift`` and
        ``cond_probing_delta`` (the same on open-loop data, :func:`open_loop_condition`),
        ``poles_shift`` and ``poles_delta`` (:func:`pole_condition`), and
        ``riccati_digits``, ``riccati_log_cond`` (:func:`riccati_digits`, the
        formulation's own equation).

    Raises
    ------
    InvalidParameterError
        For a non-positive ``Ts``, ``seeds`` or ``duration``, or an unknown form.
    """
    import pandas as pd
    from tqdm.auto import tqdm

    from ._validate import _index, _positive_scalar
    from .adaptive import monte_carlo, simulate
    from .errors import InvalidParameterError

    rates = [_positive_scalar("Ts", t) for t in rates]
    seeds = _index("seeds", seeds)
    if seeds < 1:
        raise InvalidParameterError(f"seeds must be at least 1, got {seeds}")
    duration = _positive_scalar("duration", duration)
    forms = list(forms)
    for f in forms:
        if f not in FORMS:
            raise InvalidParameterError(f"form must be one of {FORMS}, got {f!r}")
    p = plant()
    rows = []
    bar = tqdm(total=len(rates) * len(forms), desc="fast sampling", unit="run", disable=not progress)
    for Ts in rates:
        N = max(30, int(round(duration / Ts)))
        window = (N // 3 + 1, N)
        S = float(p.sample(Ts)[1][0, 0])
        open_loop = float(p.output_variance(Ts)[0, 0])
        digits = riccati_digits(Ts, the_plant=p)
        poles = pole_condition(Ts, the_plant=p)
        probing = open_loop_condition(Ts, duration, the_plant=p)
        for form in forms:
            bar.set_postfix_str(f"Ts={Ts:g} {form}")
            mc = monte_carlo(p, seeds=range(seeds), Ts=Ts, form=form, N=N, window=window, threads=threads)
            one = simulate(p, Ts=Ts, form=form, N=N, seed=0, window=window)
            cond = regressor_condition(one.y[window[0] - 1:], one.u[window[0] - 1:], Ts)
            var = np.asarray(mc.var)
            finite = var[~np.asarray(mc.diverged)]
            share = {k: mc.safeguards[k] / (seeds * N) for k in ("small_hg", "unstable_zero", "ringing_zero",
                                                                    "fallback", "open_loop")}
            q25, med, q75 = (np.percentile(finite, [25, 50, 75]) if finite.size else (np.nan,) * 3)
            rows.append(dict(
                Ts=Ts, form=form, N=N, S=S, open_loop=open_loop,
                var_median=float(med), var_q25=float(q25), var_q75=float(q75),
                var_max=float(np.max(var)), var_over_S=float(med / S),
                ms_u_median=float(np.median(mc.ms_u)), diverged=int(np.sum(mc.diverged)),
                small_hg=share["small_hg"], unstable_zero=share["unstable_zero"],
                ringing_zero=share["ringing_zero"], fallback=share["fallback"],
                open_loop_share=share["open_loop"],
                cond_shift=cond["shift"], cond_delta=cond["delta"],
                cond_probing_shift=probing["shift"], cond_probing_delta=probing["delta"],
                poles_shift=poles["shift"], poles_delta=poles["delta"],
                riccati_digits=digits[form][0], riccati_log_cond=digits[form][1],
            ))
            bar.update(1)
            if on_run is not None:
                on_run()
    bar.close()
    return pd.DataFrame(rows)


# ------------------------------------------------------------------ the findings

def _g(x: float, nd: int = 3) -> str:
    return "–" if not np.isfinite(x) else f"{x:.{nd}g}"


def report_section(df: Any, seeds: Optional[int] = None) -> str:
    """The study's findings as Markdown (two tables and what the numbers say), written
    from ``df`` (:func:`study`)."""
    lines: list[str] = []
    w = lines.append
    rates = sorted(df["Ts"].unique(), reverse=True)
    forms = [f for f in FORMS if f in set(df["form"])]
    by = {(r.Ts, r.form): r for r in df.itertuples()}
    first = {Ts: by[(Ts, next(f for f in forms if (Ts, f) in by))] for Ts in rates}
    fast, slow = rates[-1], rates[0]
    w("The paper's continuous plant `(s+5)/((s+1)(s+2)(s+3))` with process noise of unit intensity at "
      "the input and a sensor of per-sample variance 0.01 (`lqgltr.NoisyPlant`), sampled exactly at each "
      f"`Ts` and run for the same plant time{'' if seeds is None else f' over {seeds} seeds'}; each "
      "formulation with its defaults (cheap control for shift and δ, `ρ = 0.001` for the continuous "
      "design). `S` is the innovation variance, the least output variance any controller reaches (by "
      f"cancelling every zero); the open loop's is {_g(first[slow].open_loop)} at every `Ts`.\n")
    w("| Ts | S | form | median var / S | IQR / S | max var / S | median ms(u) | diverged | small_hg | "
      "unstable / ringing zero |")
    w("|---|---|---|---|---|---|---|---|---|---|")
    for Ts in rates:
        for f in forms:
            r = by.get((Ts, f))
            if r is None:
                continue
            w(f"| {Ts:g} | {_g(r.S)} | {f} | {_g(r.var_over_S)} | {_g((r.var_q75 - r.var_q25) / r.S)} | "
              f"{_g(r.var_max / r.S)} | {_g(r.ms_u_median)} | {r.diverged} | {r.small_hg:.0%} | "
              f"{r.unstable_zero:.0%} / {r.ringing_zero:.0%} |")
    w("")
    w("The numerical side (`log10` of condition numbers; digits of 16):\n")
    w("| Ts | poles from the coefficients: shift / δ | information matrix, probing input: shift / δ | "
      "information matrix, the δ loop's data: shift / δ | Riccati digits: shift DARE / δ DARE / CARE |")
    w("|---|---|---|---|---|")
    for Ts in rates:
        r = first[Ts]
        loop = by.get((Ts, "delta"), r)
        dig = " / ".join(f"{by[(Ts, f)].riccati_digits:.1f}" for f in FORMS if (Ts, f) in by)
        w(f"| {Ts:g} | {r.poles_shift:.1f} / {r.poles_delta:.1f} | {r.cond_probing_shift:.1f} / "
          f"{r.cond_probing_delta:.1f} | {loop.cond_shift:.1f} / {loop.cond_delta:.1f} | {dig} |")
    w("")
    w("What the numbers say:\n")
    div = int(df["diverged"].sum())
    w(f"- **Divergence.** {div} of {len(df) * (seeds or 1) if seeds else 'the'} runs diverged.")
    ps = [first[t].poles_shift for t in rates]
    pd_ = [first[t].poles_delta for t in rates]
    w(f"- **The model's coefficients: where δ wins.** A rounding of the shift coefficients costs "
      f"{ps[0]:.1f} digits of the plant's poles at `Ts = {slow:g}` and {ps[-1]:.1f} at `Ts = {fast:g}`; of the "
      f"δ coefficients, {pd_[0]:.1f} and {pd_[-1]:.1f}. The shift coefficients crowd towards the binomial "
      "ones of `(z − 1)ⁿ` as `Ts → 0` and hold the dynamics in their last digits; the δ coefficients tend "
      "to the continuous polynomial's (the paper's sections 1 and 5). "
      + ("This is the paper's numerical argument, and it holds as stated." if ps[-1] > pd_[-1] + 2 else
         "At these rates the difference is small."))
    cps = [first[t].cond_probing_shift for t in rates]
    cpd = [first[t].cond_probing_delta for t in rates]
    w(f"- **The estimator's information matrix.** On open-loop data (white probing input, the sensor's "
      f"noise) its condition is 10^{min(cps):.1f}–10^{max(cps):.1f} in shift form and "
      f"10^{min(cpd):.1f}–10^{max(cpd):.1f} in δ form over the rates: the sensor noise, whose variance per "
      "sample does not shrink with `Ts`, keeps `y[t-1]` and `y[t-2]` apart, so that the regression is "
      "not the ill-conditioned one of a noise-free fast-sampled signal.")
    if "delta" in forms:
        cl = [by[(t, "delta")].cond_delta for t in rates if (t, "delta") in by]
        worst_t = [t for t in rates if (t, "delta") in by and by[(t, "delta")].cond_delta > 12]
        cls = [by[(t, "delta")].cond_shift for t in rates if (t, "delta") in by]
        text = (f"  On the δ loop's own data the condition is 10^{min(cl):.1f}–10^{max(cl):.1f} in δ "
                f"parametrisation and 10^{min(cls):.1f}–10^{max(cls):.1f} in shift parametrisation")
        if worst_t:
            text += (", and beyond 10^12 at `Ts` = " + ", ".join(f"{t:g}" for t in worst_t) + ": there "
                     "the loop holds one design for long stretches (`small_hg`), `u` is a fixed linear "
                     "function of past `y` and `u`, and the regressor is collinear in either "
                     "parametrisation — closed-loop identifiability, not rounding, limits the estimate")
        w(text + ".")
    dig = {f: [by[(t, f)].riccati_digits for t in rates if (t, f) in by] for f in FORMS}
    names = {"shift": "shift DARE", "delta": "δ DARE", "continuous": "CARE (32) of the δ model"}
    w("- **The Riccati equations.** Against a 50-digit solution of the same equation for the same data, "
      "the package's solvers keep " + ", ".join(f"{min(v):.1f}–{max(v):.1f} digits ({names[f]})"
                                                for f, v in dig.items() if v)
      + ". The δ DARE is solved in shift units (`Xδ = Ts X`), so its digits follow the shift equation's."
      + (" At these rates no formulation loses more than 4 digits of its design to its Riccati equation."
         if min(min(v) for v in dig.values() if v) >= 12 else ""))
    if "shift" in forms and "delta" in forms:
        vs = {t: by[(t, "shift")].var_over_S for t in rates if (t, "shift") in by}
        vd = {t: by[(t, "delta")].var_over_S for t in rates if (t, "delta") in by}
        better = [t for t in rates if t in vs and t in vd and vd[t] < 0.9 * vs[t]]
        worse = [t for t in rates if t in vs and t in vd and vs[t] < 0.9 * vd[t]]
        same = [t for t in rates if t in vs and t in vd and t not in better and t not in worse]
        parts = []
        for what, ts in (("δ is lower by more than 10 % at `Ts` = ", better),
                         ("shift is lower by more than 10 % at `Ts` = ", worse),
                         ("they are within 10 % at `Ts` = ", same)):
            if ts:
                parts.append(what + ", ".join(f"{t:g}" for t in ts))
        w("- **The output variance, shift against δ.** " + "; ".join(parts) + ". Cheap control gives one "
          "law for one model in either form (the gain is invariant), so the forms differ only through "
          "their estimates, and those differ through rounding and the safeguards' thresholds (`hg_min` is "
          "the same number in shift units for both). The δ form's better-conditioned coefficients do not "
          "make it consistently better here: the estimate is limited by closed-loop identifiability and "
          "by the safeguards long before rounding." if len(better) < len(vs) else "by the safeguards.")
    if "continuous" in forms:
        vc = {t: by[(t, "continuous")].var_over_S for t in rates if (t, "continuous") in by}
        uc = {t: by[(t, "continuous")].ms_u_median for t in rates if (t, "continuous") in by}
        cheap_u = [by[(t, f)].ms_u_median for t in rates for f in ("shift", "delta") if (t, f) in by]
        text = (f"- **The continuous design.** Its median variance is {_g(min(vc.values()))}–"
                f"{_g(max(vc.values()))} S over the rates, with a median mean square of `u` of "
                f"{_g(min(uc.values()))}–{_g(max(uc.values()))}")
        if cheap_u:
            text += (f", where cheap control spends {_g(min(cheap_u))}–{_g(max(cheap_u))}. It weighs `u` "
                     "(`ρ = 0.001`) and its design from the δ model does not change character with `Ts` "
                     "(the paper's section 6): the formulation whose effort stays bounded at every rate")
        best = [t for t in rates if all((t, f) in by and vc[t] <= by[(t, f)].var_over_S for f in ("shift", "delta"))]
        if best:
            text += ("; it also has the lowest median variance of the three at `Ts` = "
                     + ", ".join(f"{t:g}" for t in best))
        w(text + ".")
    if "shift" in forms:
        us = {t: by[(t, "shift")].ms_u_median for t in rates if (t, "shift") in by}
        hg = {t: by[(t, "shift")].small_hg for t in rates if (t, "shift") in by}
        w(f"- **Cheap control at fast sampling.** The shift form's median mean square of `u` is "
          f"{_g(us[slow])} at `Ts = {slow:g}` and {_g(us[fast])} at `Ts = {fast:g}`; the share of designs "
          f"refused by `|HĜ| < hg_min` goes from {hg[slow]:.0%} to {hg[fast]:.0%}. The plant's `b1` falls as "
          "`Ts²` (relative degree 2), below the absolute `hg_min = 1e-4`, and the sampling zero tends to −1 "
          "(kept uncancelled by the default `ringing_limit = 0.9`, `docs/conventions.md`).")
    return "\n".join(lines) + "\n"


def figure(df: Any, path: Optional[str] = None, dpi: float = 110) -> Any:
    """Draw the study (:func:`study`): median output variance over ``S`` with its
    interquartile range, control effort, the estimator's conditioning and the Riccati
    solutions' digits, against ``Ts``. Saved to ``path`` when given; returns the figure."""
    import matplotlib

    if path is not None:
        matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    forms = [f for f in FORMS if f in set(df["form"])]
    fig, axes = plt.subplots(2, 2, figsize=(10, 7), constrained_layout=True)
    ax = axes[0, 0]
    for f in forms:
        d = df[df["form"] == f].sort_values("Ts")
        ax.errorbar(d["Ts"], d["var_over_S"], yerr=[(d["var_median"] - d["var_q25"]) / d["S"],
                                                    (d["var_q75"] - d["var_median"]) / d["S"]],
                    marker="o", capsize=3, label=f)
    d0 = df.drop_duplicates("Ts").sort_values("Ts")
    ax.plot(d0["Ts"], d0["open_loop"] / d0["S"], "k--", label="open loop")
    ax.axhline(1.0, color="0.5", lw=0.8)
    ax.set(xscale="log", yscale="log", xlabel="Ts [s]", ylabel="median var(y) / S", title="output variance")
    ax.legend()
    ax = axes[0, 1]
    for f in forms:
        d = df[df["form"] == f].sort_values("Ts")
        ax.plot(d["Ts"], d["ms_u_median"], marker="o", label=f)
    ax.set(xscale="log", yscale="log", xlabel="Ts [s]", ylabel="median mean square of u", title="control effort")
    ax.legend()
    ax = axes[1, 0]
    d = df.drop_duplicates("Ts").sort_values("Ts")
    loop = df[df["form"] == ("delta" if "delta" in forms else forms[0])].sort_values("Ts")
    for col, style, label in (("poles_shift", "o-C0", "poles from shift coefficients"),
                              ("poles_delta", "s-C1", "poles from δ coefficients"),
                              ("cond_probing_shift", "o--C0", "Σφφᵀ, probing input, shift"),
                              ("cond_probing_delta", "s--C1", "Σφφᵀ, probing input, δ")):
        ax.plot(d["Ts"], d[col], style, label=label)
    ax.plot(loop["Ts"], loop["cond_delta"], "^:C2", label="Σφφᵀ, the loop's data, δ")
    ax.set(xscale="log", xlabel="Ts [s]", ylabel="log10 condition number",
           title="the model's coefficients and the estimator")
    ax.legend(fontsize="small")
    ax = axes[1, 1]
    for f in forms:
        d = df[df["form"] == f].sort_values("Ts")
        ax.plot(d["Ts"], d["riccati_digits"], marker="o", label={"shift": "shift DARE", "delta": "δ DARE",
                                                                 "continuous": "CARE of the δ model"}[f])
    ax.set(xscale="log", xlabel="Ts [s]", ylabel="correct digits of X", title=f"LQ Riccati solution, ρ = {RHO:g}")
    ax.legend()
    if path is not None:
        fig.savefig(path, dpi=dpi)
        plt.close(fig)
    return fig


def write_figure(df: Any, path: str, dpi: float = 110) -> None:
    """:func:`figure` saved to ``path`` (the figure closed; nothing returned, so that a
    worker process can draw it)."""
    figure(df, path, dpi=dpi)
