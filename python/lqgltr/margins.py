"""Stability margins of a frozen feedback loop: classical gain and phase margins, disk
margins, loop-at-a-time and multiloop margins of ``p × p`` loops.

The loop is the package's one feedback convention (``docs/conventions.md``): the
compensator is ``u = -K y``, so the loop broken at the plant input is ``L = K G`` and at
the plant output ``L = G K``, the return difference is ``I + L`` and the sensitivity is
``S = (I + L)⁻¹``, ``T = I - S``.  The LTR target loop is the Kalman filter loop
``Φ = H(zI − F)⁻¹Kp`` (14), (19), which the loop at the plant *output* recovers
(``G·K = Φ``, (15), (25)).

Frequencies are in rad/s for every time base: ``s = jω`` (continuous), ``z = exp(jωTs)``
(shift) and ``γ = (exp(jωTs) − 1)/Ts`` (delta), with ``0 ≤ ω ≤ π/Ts`` for the discrete
forms.  A shift and a delta loop of the same system have the same margins.

Definitions
-----------
Gain margin
    ``1/|l(jω₁₈₀)|`` at a phase crossover ``ω₁₈₀`` (``l`` real and negative, ``ω = 0``
    and, for discrete loops, ``ω = π/Ts`` included); of several, the one closest to
    ``1`` (0 dB) is reported, as python-control's ``stability_margins`` does.
Phase margin
    ``(∠l(jω_c) mod 360°) − 180°`` at a gain crossover ``|l(jω_c)| = 1``; of several,
    the one smallest in magnitude.
Disk margin (skew 0, "balanced")
    ``α = 1/max_ω |S − 1/2| = 1/max_ω |(S − T)/2|``, the definition of python-control's
    ``disk_margins`` with ``skew = 0``.  The loop stays stable for every simultaneous gain
    and phase variation ``f`` in the disk ``{(1 + δα/2)/(1 − δα/2) : |δ| < 1}``: gains
    ``((1 − α/2)/(1 + α/2), (1 + α/2)/(1 − α/2))`` (all of ``(0, ∞)`` for ``α ≥ 2``) and
    phases ``±2 arctan(α/2)``.
Multiloop disk margin
    ``α = 1/max_ω μ_Δ(S − I/2)``, ``μ_Δ`` the structured singular value over diagonal
    complex perturbations ``Δ = diag(δ₁, …, δ_p)``: the same disk perturbation may act in
    every channel at once.  The upper bound of ``μ`` is ``min_D σ̄(D M D⁻¹)`` over positive
    diagonal ``D`` (exact for ``p ≤ 3``); the lower bound is ``max_U ρ(M U)`` over diagonal
    unitary ``U`` (``μ`` itself; the search is global for ``p = 2``).  The bounds on ``α``
    are reported; for ``p = 2`` they agree to the optimiser's tolerance.
Loop at a time
    Channel ``i`` broken, the others closed: ``lᵢ = 1/Sᵢᵢ − 1``, since
    ``1/(1 + lᵢ) = [(I + L)⁻¹]ᵢᵢ``.  For ``p = 1``, ``l = L``.

The crossovers are found on a frequency grid built from the poles of the open and the
closed loop and refined by :func:`scipy.optimize.brentq` on ``|l| − 1`` and ``Im l``;
the peaks of ``|S − 1/2|`` and of ``μ`` are refined by bounded scalar minimisation.  A
crossover is a sign change: a magnitude that touches 1 without crossing it is not one, and
in continuous time the limit ``ω → ∞`` of a biproper loop is not a phase crossover (the
disk margin does include ``ω = ∞``).

A loop whose closed loop is not (internally) stable has no margins: ``stable`` is
``False``, the gain and phase margins are NaN (the crossover frequencies are still
reported), and the disk margins are ``0`` (no perturbation keeps an unstable loop
stable), with the gain range ``[1, 1]`` and a phase variation of ``0°``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable, Union

import numpy as np
import scipy.optimize

from ._ltr_loop import feedback_loop
from .armax import ARMAX
from .errors import InvalidParameterError, ShapeError, SingularMatrixError
from .lti import DiscreteStateSpace, StateSpace, _evaluate
from .timebase import TimeBase

__all__ = ["LoopMargins", "loop_margins", "disk_margin", "disk_variation"]

_AT = ("input", "output")


@dataclass(frozen=True)
class LoopMargins:
    """Stability margins of a feedback loop (returned by :func:`loop_margins`).

    Every per-channel attribute is a ``(p,)`` array (loop at a time: channel ``i``
    broken, the others closed; for ``p = 1`` the loop itself).

    Attributes
    ----------
    at : {"input", "output", "loop"}
        Where the loop is broken: ``L = K G`` (plant input) or ``L = G K`` (output);
        ``"loop"`` when :func:`loop_margins` was given the loop ``L`` itself.
    timebase : TimeBase
        The plant's time base; frequencies are in rad/s.
    stable : bool
        The closed loop is internally stable.  When it is not, the margins are NaN or 0
        (module documentation).
    gain_margin, gain_margin_db : (p,) ndarray
        Gain margin as a factor and in dB (``inf`` without a phase crossover).
    phase_crossover_frequency : (p,) ndarray
        Its frequency, NaN when there is none.
    phase_margin : (p,) ndarray
        Degrees (``inf`` without a gain crossover).
    gain_crossover_frequency : (p,) ndarray
        Its frequency, NaN when there is none.
    disk_margin : (p,) ndarray
        ``α = 1/max_ω |Sᵢᵢ − 1/2|`` (skew 0).
    disk_frequency : (p,) ndarray
        Where the peak is (``inf``: approached as ``ω → ∞``, continuous loops).
    disk_gain_range : (p, 2) ndarray
        The gain factors ``[low, high]`` that the disk guarantees.
    disk_gain_margin_db : (p,) ndarray
        ``20 log₁₀ high`` (= ``−20 log₁₀ low``).
    disk_phase_margin : (p,) ndarray
        ``2 arctan(α/2)``, degrees.
    multiloop_disk_margin : float
        ``α`` of simultaneous perturbations in all channels, from the upper bound of
        ``μ`` (the guaranteed value).
    multiloop_disk_margin_bounds : (2,) ndarray
        ``[α from the upper bound of μ, α from the lower bound of μ]``: the true
        multiloop disk margin lies between them.
    multiloop_frequency : float
        Where ``μ`` peaks.
    multiloop_gain_range : (2,) ndarray
        Gains that may vary in all channels at once.
    multiloop_gain_margin_db, multiloop_phase_margin : float
        As for one channel, for the multiloop disk margin.
    """

    at: str
    timebase: TimeBase
    stable: bool
    gain_margin: np.ndarray
    gain_margin_db: np.ndarray
    phase_crossover_frequency: np.ndarray
    phase_margin: np.ndarray
    gain_crossover_frequency: np.ndarray
    disk_margin: np.ndarray
    disk_frequency: np.ndarray
    disk_gain_range: np.ndarray
    disk_gain_margin_db: np.ndarray
    disk_phase_margin: np.ndarray
    multiloop_disk_margin: float
    multiloop_disk_margin_bounds: np.ndarray
    multiloop_frequency: float
    multiloop_gain_range: np.ndarray
    multiloop_gain_margin_db: float
    multiloop_phase_margin: float

    @property
    def nchannels(self) -> int:
        """Number of loops ``p``."""
        return int(self.gain_margin.shape[0])

    def __str__(self) -> str:
        where = "of the loop" if self.at == "loop" else f"at the plant {self.at}"
        lines = [f"loop margins {where} ({self.timebase.kind}"
                 + (f", Ts = {self.timebase.Ts:g}" if self.timebase.Ts is not None else "") + ")"]
        if not self.stable:
            lines.append("  the closed loop is UNSTABLE: no margins")
        for i in range(self.nchannels):
            head = f"  channel {i + 1}: " if self.nchannels > 1 else "  "
            lines.append(
                f"{head}GM {_fmt(self.gain_margin_db[i])} dB at {_fmt(self.phase_crossover_frequency[i])} rad/s, "
                f"PM {_fmt(self.phase_margin[i])}° at {_fmt(self.gain_crossover_frequency[i])} rad/s, "
                f"disk α {_fmt(self.disk_margin[i])} (gain {_fmt(self.disk_gain_range[i, 0])}…"
                f"{_fmt(self.disk_gain_range[i, 1])}, phase ±{_fmt(self.disk_phase_margin[i])}°)"
            )
        if self.nchannels > 1:
            lo, hi = self.multiloop_disk_margin_bounds
            lines.append(
                f"  multiloop disk α {_fmt(lo)}" + ("" if np.isclose(lo, hi, rtol=1e-6) else f" … {_fmt(hi)}")
                + f" at {_fmt(self.multiloop_frequency)} rad/s (gain {_fmt(self.multiloop_gain_range[0])}…"
                f"{_fmt(self.multiloop_gain_range[1])}, phase ±{_fmt(self.multiloop_phase_margin)}°)"
            )
        return "\n".join(lines)


def _fmt(x: Any) -> str:
    x = float(x)
    if math.isnan(x):
        return "—"
    if math.isinf(x):
        return "∞" if x > 0 else "-∞"
    return f"{x:.4g}"


def disk_variation(alpha: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The gain and phase variations a (skew-0) disk margin ``α`` guarantees.

    Parameters
    ----------
    alpha : float or array_like
        Disk margins ``≥ 0``.

    Returns
    -------
    gain_range : (..., 2) ndarray
        ``[(1 − α/2)/(1 + α/2), (1 + α/2)/(1 − α/2)]``; ``[0, inf]`` for ``α ≥ 2``.
    gain_db : ndarray
        ``20 log₁₀ ((1 + α/2)/(1 − α/2))`` (``inf`` for ``α ≥ 2``).
    phase_deg : ndarray
        ``2 arctan(α/2)`` in degrees.
    """
    a = np.asarray(alpha, dtype=float) / 2.0
    with np.errstate(divide="ignore", invalid="ignore"):
        low = np.where(a < 1.0, (1.0 - a) / (1.0 + a), 0.0)
        high = np.where(a < 1.0, (1.0 + a) / (1.0 - a), np.inf)
        db = 20.0 * np.log10(high)
    phase = np.degrees(2.0 * np.arctan(a))
    return np.stack([low, high], axis=-1), db, phase


# ----------------------------------------------------------------------------
# the loop and its frequency response
# ----------------------------------------------------------------------------


def _matrices(sys: Union[StateSpace, DiscreteStateSpace]) -> tuple:
    if isinstance(sys, StateSpace):
        return sys.A, sys.B, sys.C, sys.D
    return sys.F, sys.G, sys.H, sys.D


def _series(plant: Any, comp: Any, at: str) -> tuple:
    """State space ``(A, B, C, D)`` of ``L = K G`` (input) or ``L = G K`` (output), in the
    plant's variable."""
    A, B, C, D = _matrices(plant)
    Ak, Bk, Ck, Dk = _matrices(comp)
    n, nk = A.shape[0], Ak.shape[0]
    if at == "output":  # e → K → G: x' = A x + B (Ck ξ + Dk e), ξ' = Ak ξ + Bk e
        AL = np.block([[A, B @ Ck], [np.zeros((nk, n)), Ak]])
        BL = np.vstack([B @ Dk, Bk])
        CL = np.hstack([C, D @ Ck])
        DL = D @ Dk
    else:  # e → G → K: x' = A x + B e, ξ' = Ak ξ + Bk (C x + D e)
        AL = np.block([[A, np.zeros((n, nk))], [Bk @ C, Ak]])
        BL = np.vstack([B, Bk @ D])
        CL = np.hstack([Dk @ C, Ck])
        DL = Dk @ D
    return AL, BL, CL, DL


def _as_s(lam: np.ndarray, tb: TimeBase) -> np.ndarray:
    """Eigenvalues in the object's variable as the equivalent ``s`` (finite ones only)."""
    lam = np.asarray(lam, dtype=complex)
    if tb.kind == "continuous":
        return lam
    Ts = float(tb.Ts)  # type: ignore[arg-type]
    z = lam if tb.kind == "shift" else 1.0 + Ts * lam
    z = z[np.abs(z) > 1e-300]
    return np.log(z) / Ts


def _base_grid(tb: TimeBase, lam: np.ndarray) -> tuple[np.ndarray, float]:
    """Frequencies strictly inside ``(0, ω_max)``: a log grid over the range of the
    loop's natural frequencies and points around every (lightly damped) mode."""
    s = _as_s(lam, tb)
    s = s[np.isfinite(s)]
    mags = np.abs(s)
    mags = mags[mags > 1e-12]
    discrete = tb.kind != "continuous"
    if discrete:
        wmax = math.pi / float(tb.Ts)  # type: ignore[arg-type]
        lo = min(float(mags.min()) * 1e-3, wmax * 1e-5) if mags.size else wmax * 1e-5
        hi = wmax
    else:
        wmax = math.inf
        lo = float(mags.min()) * 1e-3 if mags.size else 1e-3
        hi = float(mags.max()) * 1e3 if mags.size else 1e3
        lo, hi = min(lo, 1e-3), max(hi, 1e3)
    decades = math.log10(hi / lo)
    parts = [np.geomspace(lo, hi, max(int(150 * decades), 200))]
    if discrete:
        parts.append(np.linspace(0.0, wmax, 2001))
    offsets = np.concatenate([-np.geomspace(1e-3, 10.0, 25), np.geomspace(1e-3, 10.0, 25)])
    for si in s:
        wd, width = abs(si.imag), abs(si.real)
        width = max(width, 1e-6 * abs(si), 1e-12)
        parts.append(wd + width * offsets)
        if wd > 0:
            parts.append(abs(si) * np.geomspace(0.5, 2.0, 41))
    w = np.unique(np.concatenate(parts))
    w = w[(w > 0.0) & (w < (wmax if discrete else hi * 1.0000001))]
    return w, wmax


class _Loop:
    """Frequency response of ``L`` and of ``S = (I + L)⁻¹`` at arbitrary frequencies, with
    the channel functions.  ``S`` is evaluated from its own realisation
    ``(A − B E C, B E, −E C, E)``, ``E = (I + D)⁻¹``, whose poles are the closed loop's:
    no cancellation of large numbers near the open-loop poles on the axis."""

    def __init__(self, AL: np.ndarray, BL: np.ndarray, CL: np.ndarray, DL: np.ndarray, tb: TimeBase) -> None:
        self.mats = (AL, BL, CL, DL)
        self.tb = tb
        self.p = DL.shape[0]
        E = np.linalg.inv(np.eye(self.p) + DL)
        self.smats = (AL - BL @ E @ CL, BL @ E, -E @ CL, E)

    def _eval(self, mats: tuple, w: np.ndarray, at_pole: complex) -> np.ndarray:
        w = np.atleast_1d(np.asarray(w, dtype=float))
        out = np.empty((w.size, self.p, self.p), dtype=complex)
        fin = np.isfinite(w)
        out[~fin] = mats[3]  # ω → ∞ (continuous): the feedthrough
        if fin.any():
            pts = self.tb.points(w[fin])
            try:
                out[fin] = _evaluate(mats[0], mats[1], mats[2], mats[3], pts)
            except SingularMatrixError:  # a pole on the axis at one of the points
                vals = []
                for x in pts:
                    try:
                        vals.append(_evaluate(mats[0], mats[1], mats[2], mats[3], np.array([x]))[0])
                    except SingularMatrixError:
                        vals.append(np.full((self.p, self.p), at_pole))
                out[fin] = np.array(vals)
        return out

    def L(self, w: np.ndarray) -> np.ndarray:
        """(N, p, p); at a pole on the axis the entries are infinite."""
        return self._eval(self.mats, w, complex(np.inf, 0.0))

    def S(self, w: np.ndarray) -> np.ndarray:
        """(N, p, p) sensitivity ``(I + L)⁻¹`` (NaN at a closed-loop pole on the axis)."""
        return self._eval(self.smats, w, complex(np.nan, np.nan))

    def channels(self, w: np.ndarray) -> np.ndarray:
        """(N, p): ``lᵢ = 1/Sᵢᵢ − 1`` (``L`` itself for p = 1)."""
        if self.p == 1:
            return self.L(w)[:, 0, :]
        S = self.S(w)
        d = np.diagonal(S, axis1=1, axis2=2)
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(d == 0, np.inf, 1.0 / d - 1.0)


# ----------------------------------------------------------------------------
# crossovers and peaks
# ----------------------------------------------------------------------------


def _roots(f: Callable[[float], float], w: np.ndarray, v: np.ndarray) -> list[float]:
    """Zeros of ``f`` on the grid ``w`` (values ``v``): exact grid zeros and a
    :func:`scipy.optimize.brentq` root in every bracket with a sign change."""
    out = [float(x) for x in w[v == 0.0]]
    ok = np.isfinite(v)
    sgn = np.sign(v)
    idx = np.nonzero(ok[:-1] & ok[1:] & (sgn[:-1] * sgn[1:] < 0))[0]
    for k in idx:
        out.append(scipy.optimize.brentq(f, w[k], w[k + 1], xtol=1e-15 * max(1.0, w[k]), rtol=1e-15, maxiter=200))
    return out


def _channel_fn(loop: _Loop, i: int) -> Callable[[float], complex]:
    return lambda x: complex(loop.channels(np.array([x]))[0, i])


def _crossings(loop: _Loop, i: int, w: np.ndarray, li: np.ndarray, wmax: float) -> tuple[float, float, float, float]:
    """``(gm, w_pc, pm, w_gc)`` of channel ``i`` (python-control's choice among several)."""
    fn = _channel_fn(loop, i)
    with np.errstate(all="ignore"):
        gc = _roots(lambda x: abs(fn(x)) - 1.0, w, np.abs(li) - 1.0)
        raw_pc = _roots(lambda x: fn(x).imag, w, li.imag)
    pc = []
    for x in raw_pc:
        v = fn(x)
        if np.isfinite(v) and v.real < 0 and abs(v.imag) <= 1e-7 * abs(v):  # not a pole passing through
            pc.append(x)
    ends = [0.0] + ([wmax] if math.isfinite(wmax) else [])
    for x in ends:  # the real axis at ω = 0 (and z = −1)
        v = fn(x)
        if np.isfinite(v) and v.real < 0:
            pc.append(x)
    gm, wpc = math.inf, math.nan
    if pc:
        pcv = np.array(pc)
        with np.errstate(divide="ignore"):
            g = 1.0 / np.abs(np.array([fn(x) for x in pcv]))
        k = int(np.argmin(np.abs(np.log(g))))
        gm, wpc = float(g[k]), float(pcv[k])
    pm, wgc = math.inf, math.nan
    if gc:
        gcv = np.array(gc)
        ph = np.remainder(np.degrees(np.angle(np.array([fn(x) for x in gcv]))), 360.0) - 180.0
        k = int(np.argmin(np.abs(ph)))
        pm, wgc = float(ph[k]), float(gcv[k])
    return gm, wpc, pm, wgc


def _peak(w: np.ndarray, v: np.ndarray, fscalar: Callable[[float], float]) -> tuple[float, float]:
    """Maximum of ``fscalar`` near the grid maximum of its values ``v`` on ``w``: ``(value, ω)``."""
    k = int(np.argmax(v))
    best, wbest = float(v[k]), float(w[k])
    finite = np.isfinite(w)
    if finite[k] and 0 < k < w.size - 1 and np.isfinite(w[k + 1]):
        lo, hi = float(w[k - 1]), float(w[k + 1])
        res = scipy.optimize.minimize_scalar(lambda x: -fscalar(x), bounds=(lo, hi), method="bounded",
                                             options={"xatol": 1e-12 * max(1.0, hi)})
        if -res.fun > best:
            best, wbest = float(-res.fun), float(res.x)
    return best, wbest


# ----------------------------------------------------------------------------
# the structured singular value over diagonal complex perturbations
# ----------------------------------------------------------------------------


def _mu_upper_2x2(M: np.ndarray) -> np.ndarray:
    """``min_D σ̄(D M D⁻¹)`` of each ``(2, 2)`` slice of ``M`` (``(N, 2, 2)``), in closed
    form: with ``D = diag(d, 1)`` the determinant is fixed and ``σ̄² = (t + √(t² − 4|det|²))/2``
    grows with ``t = |m₁₁|² + |m₂₂|² + d²|m₁₂|² + |m₂₁|²/d²``, least at ``d² = |m₂₁|/|m₁₂|``:
    ``t = |m₁₁|² + |m₂₂|² + 2|m₁₂||m₂₁|``."""
    a, b, c, e = M[:, 0, 0], M[:, 0, 1], M[:, 1, 0], M[:, 1, 1]
    t = np.abs(a) ** 2 + np.abs(e) ** 2 + 2.0 * np.abs(b) * np.abs(c)
    det2 = np.abs(a * e - b * c) ** 2
    return np.sqrt(0.5 * (t + np.sqrt(np.maximum(t * t - 4.0 * det2, 0.0))))


def _mu_upper(M: np.ndarray) -> float:
    """``min_D σ̄(D M D⁻¹)`` over positive diagonal ``D`` (convex in ``log D``)."""
    p = M.shape[0]
    if p == 1:
        return float(abs(M[0, 0]))
    if p == 2:
        return float(_mu_upper_2x2(M[None])[0])

    def f(x: np.ndarray) -> float:
        d = np.exp(np.concatenate([[0.0], x]))
        return float(np.linalg.norm(d[:, None] * M / d[None, :], 2))

    # start from the Osborne-like balance of |M|
    A = np.abs(M) + 1e-300
    x0 = 0.5 * np.log(A.sum(axis=0) / A.sum(axis=1))
    x0 = x0[1:] - x0[0]
    res = scipy.optimize.minimize(f, x0, method="Nelder-Mead", options={"xatol": 1e-10, "fatol": 1e-13,
                                                                        "maxiter": 4000 * p})
    return min(float(res.fun), f(np.zeros(p - 1)))


def _mu_lower(M: np.ndarray) -> float:
    """``max_U ρ(M U)`` over diagonal unitary ``U`` (a lower bound of ``μ``; ``μ`` itself
    at the global maximum): a grid over each phase, then bounded refinement."""
    p = M.shape[0]
    if p == 1:
        return float(abs(M[0, 0]))

    def rho(th: np.ndarray) -> float:
        u = np.exp(1j * np.concatenate([[0.0], th]))
        return float(np.max(np.abs(np.linalg.eigvals(M * u[None, :]))))

    th = np.zeros(p - 1)
    grid = np.linspace(0.0, 2 * math.pi, 73)[:-1]
    best = rho(th)
    step = grid[1] - grid[0]
    for _sweep in range(1 if p == 2 else 4):
        for j in range(p - 1):
            vals = []
            for g in grid:
                t = th.copy()
                t[j] = g
                vals.append(rho(t))
            k = int(np.argmax(vals))
            c = grid[k]

            def fj(x: float, j: int = j) -> float:
                t = th.copy()
                t[j] = x
                return -rho(t)

            res = scipy.optimize.minimize_scalar(fj, bounds=(c - step, c + step), method="bounded",
                                                 options={"xatol": 1e-12})
            if -res.fun >= max(vals):
                th[j] = float(res.x)
            else:
                th[j] = c
            best = max(best, rho(th))
    return best


# ----------------------------------------------------------------------------
# the public function
# ----------------------------------------------------------------------------


def _as_lti(name: str, sys: Any) -> Union[StateSpace, DiscreteStateSpace]:
    from . import _external
    from .interop import as_model

    if _external.foreign_kind(sys):
        sys = as_model(sys)
    from ._mimo_model import MimoARMAX

    if isinstance(sys, (ARMAX, MimoARMAX)):
        sys = sys.innovation_form()  # (38)-(39), u → y
    if not isinstance(sys, (StateSpace, DiscreteStateSpace)):
        raise InvalidParameterError(
            f"{name} must be an lqgltr StateSpace, DiscreteStateSpace or ARMAX (or a python-control / "
            f"scipy.signal system), got {type(sys).__module__}.{type(sys).__name__}"
        )
    return sys


def loop_margins(plant: Any, compensator: Any = None, *, at: str = "input") -> LoopMargins:
    """Gain, phase and disk margins of the loop of ``plant`` and ``u = -K y``.

    Parameters
    ----------
    plant : StateSpace, DiscreteStateSpace, ARMAX or lqgltr.mimo.MimoARMAX
        ``G`` (``p`` outputs, ``m`` inputs); an ARMAX model is taken in its innovation
        form (38)-(39), a python-control or scipy.signal system is converted first.
    compensator : StateSpace or DiscreteStateSpace, optional
        ``K`` (``p`` inputs, ``m`` outputs) in the negative-feedback convention
        ``u = -K y`` of :func:`lqgltr.compensator` (``docs/conventions.md``), of the same
        time base (a discrete one is converted to the plant's form).  Without it,
        ``plant`` is the (square) loop transfer function ``L`` itself, closed by
        ``I + L`` — for instance the Kalman filter loop ``Φ`` (14)/(19).
    at : {"input", "output"}
        Break the loop at the plant input (``L = K G``, ``m × m``) or at the plant output
        (``L = G K``, ``p × p``; the loop that LTR shapes into ``Φ``, (15)/(25)).
        Without ``compensator`` the result's ``at`` is ``"loop"``.

    Returns
    -------
    LoopMargins
        Loop-at-a-time margins per channel and the multiloop disk margin (module
        documentation for the definitions; NaN or 0 margins for an unstable closed loop).

    Raises
    ------
    InvalidParameterError
        ``at`` unknown; not an lqgltr state space; time bases or sampling periods differ.
    ShapeError
        The compensator does not map the plant's outputs to its inputs, or a loop
        without compensator is not square.
    SingularMatrixError
        ``I + D_K D`` (or ``I + D_L``) is singular: an ill-posed loop.

    Examples
    --------
    >>> import lqgltr
    >>> G = lqgltr.StateSpace([[0.0]], [[1.0]], [[1.0]])                # 1/s
    >>> K = lqgltr.StateSpace([[-1.0]], [[0.0]], [[0.0]], [[2.0]])      # K = 2: L = 2/s
    >>> m = lqgltr.loop_margins(G, K)
    >>> float(m.phase_margin[0]), float(m.gain_crossover_frequency[0])
    (90.0, 2.0)
    >>> bool(abs(m.disk_margin[0] - 2.0) < 1e-12), float(m.gain_margin[0])
    (True, inf)
    """
    return _margins(*_frozen(plant, compensator, at))


def _frozen(plant: Any, compensator: Any, at: str) -> tuple[_Loop, np.ndarray, np.ndarray, bool, str]:
    """The loop of :func:`loop_margins` (its checks), its open- and closed-loop poles,
    whether it is stable and where it is broken."""
    if not isinstance(at, str) or at not in _AT:
        raise InvalidParameterError(f"at must be 'input' or 'output', got {at!r}")
    plant = _as_lti("plant", plant)
    tb = plant.timebase
    if compensator is None:
        AL, BL, CL, DL = _matrices(plant)
        if DL.shape[0] != DL.shape[1]:
            raise ShapeError(f"a loop transfer function must be square, got {DL.shape[0]} x {DL.shape[1]}")
        try:
            E = np.linalg.inv(np.eye(DL.shape[0]) + DL)
        except np.linalg.LinAlgError:
            raise SingularMatrixError("I + D_L is singular: the feedback loop is ill-posed") from None
        Acl = AL - BL @ E @ CL
        at = "loop"
    else:
        compensator = _as_lti("compensator", compensator)
        cl = feedback_loop(plant, compensator)  # checks time bases, shapes, well-posedness
        if isinstance(compensator, DiscreteStateSpace):
            compensator = compensator.to_form(plant.timebase)
        AL, BL, CL, DL = _series(plant, compensator, at)
        Acl = _matrices(cl)[0]
    closed = np.linalg.eigvals(Acl)
    stable = bool(np.all(tb.inside(closed)))
    return _Loop(AL, BL, CL, DL, tb), np.linalg.eigvals(AL), closed, stable, at


def disk_margin(plant: Any, compensator: Any = None, *, at: str = "input") -> float:
    """The disk margin ``α`` of :func:`loop_margins` alone, without the crossovers:
    ``disk_margin[0]`` for one channel, ``multiloop_disk_margin`` for ``p > 1``
    (0 for an unstable closed loop).  The same numbers, in about half the time.

    Parameters
    ----------
    plant, compensator, at
        As in :func:`loop_margins`.

    Returns
    -------
    float

    Examples
    --------
    >>> import lqgltr
    >>> G = lqgltr.StateSpace([[0.0]], [[1.0]], [[1.0]])                # 1/s
    >>> K = lqgltr.StateSpace([[-1.0]], [[0.0]], [[0.0]], [[2.0]])      # K = 2
    >>> bool(abs(lqgltr.disk_margin(G, K) - 2.0) < 1e-12)
    True
    """
    loop, open_poles, closed_poles, stable, _ = _frozen(plant, compensator, at)
    if not stable:
        return 0.0
    w, wmax = _loop_grid(loop, open_poles, closed_poles)
    alpha, _, ml, _, _ = _disk(loop, w, wmax)
    return float(alpha[0] if loop.p == 1 else ml)


def _loop_grid(loop: _Loop, open_poles: np.ndarray, closed_poles: np.ndarray) -> tuple[np.ndarray, float]:
    """The frequencies of a loop's margins: :func:`_base_grid` of its poles, :func:`_extend`-ed."""
    w, wmax = _base_grid(loop.tb, np.concatenate([open_poles, closed_poles]))
    return _extend(loop, w, loop.tb), wmax


def _disk(loop: _Loop, w: np.ndarray, wmax: float) -> tuple[np.ndarray, np.ndarray, float, float, float]:
    """Disk margins of a stable loop: ``(α, ω_α)`` per channel from the peaks of
    ``|S_ii − 1/2|`` over ``[0, ω_max]`` (``ω = ∞`` for continuous loops) and the multiloop
    ``(α from the μ upper bound, α from the lower bound, ω)``."""
    p = loop.p
    wd = np.concatenate([[0.0], w, [wmax]])
    Sd = loop.S(wd)
    alpha = np.empty(p)
    walpha = np.empty(p)
    for i in range(p):
        vi = np.abs(Sd[:, i, i] - 0.5)

        def fs(x: float, i: int = i) -> float:
            return float(abs(loop.S(np.array([x]))[0, i, i] - 0.5))

        peak, wpk = _peak(wd, vi, fs)
        alpha[i] = 1.0 / peak if peak > 0 else math.inf
        walpha[i] = wpk
    ml, mu, wml = _multiloop(loop, wd, Sd) if p > 1 else (alpha[0], alpha[0], walpha[0])
    return alpha, walpha, ml, mu, wml


def _margins(loop: _Loop, open_poles: np.ndarray, closed_poles: np.ndarray, stable: bool, at: str) -> LoopMargins:
    tb, p = loop.tb, loop.p
    w, wmax = _loop_grid(loop, open_poles, closed_poles)
    li = loop.channels(w)  # (N, p)

    gm = np.empty(p)
    wpc = np.empty(p)
    pm = np.empty(p)
    wgc = np.empty(p)
    for i in range(p):
        gm[i], wpc[i], pm[i], wgc[i] = _crossings(loop, i, w, li[:, i], wmax)

    if stable:
        alpha, walpha, ml, mu, wml = _disk(loop, w, wmax)
    else:  # no margins (module documentation); the crossover frequencies are still reported
        gm[:] = math.nan
        pm[:] = math.nan
        alpha = np.zeros(p)
        walpha = np.full(p, math.nan)
        ml, mu, wml = 0.0, 0.0, math.nan
    with np.errstate(divide="ignore"):
        gm_db = 20.0 * np.log10(gm)
    rng, rng_db, ph = disk_variation(alpha)
    mrng, mrng_db, mph = disk_variation(ml)
    return LoopMargins(
        at=at, timebase=tb, stable=stable, gain_margin=gm, gain_margin_db=gm_db,
        phase_crossover_frequency=wpc, phase_margin=pm, gain_crossover_frequency=wgc,
        disk_margin=alpha, disk_frequency=walpha, disk_gain_range=rng, disk_gain_margin_db=rng_db,
        disk_phase_margin=ph, multiloop_disk_margin=float(ml),
        multiloop_disk_margin_bounds=np.array([ml, mu], dtype=float), multiloop_frequency=float(wml),
        multiloop_gain_range=mrng, multiloop_gain_margin_db=float(mrng_db), multiloop_phase_margin=float(mph),
    )


def _extend(loop: _Loop, w: np.ndarray, tb: TimeBase) -> np.ndarray:
    """Extend the grid beyond its ends where a gain crossover lies on the asymptote of
    ``|lᵢ|`` (its log-log slope at the end of the grid)."""
    ends = [(float(w[0]), 2.0 * float(w[0]), -1)]
    if tb.kind == "continuous":
        ends.append((float(w[-1]), 0.5 * float(w[-1]), +1))
    extra = []
    for a, b, direction in ends:
        la, lb = np.abs(loop.channels(np.array([a, b])))
        for ya, yb in zip(la, lb):
            if not (np.isfinite(ya) and np.isfinite(yb) and ya > 0 and yb > 0):
                continue
            r = (math.log(ya) - math.log(yb)) / (math.log(a) - math.log(b))
            if abs(r) < 0.1:  # a flat asymptote: no crossover on it
                continue
            log_target = math.log(a) - math.log(ya) / r
            if abs(log_target) > 600.0:
                continue
            target = math.exp(log_target)
            if (direction < 0 and target < a) or (direction > 0 and target > a):
                lo, hi = sorted((a, target * (10.0 if direction > 0 else 0.1)))
                lo = max(lo, 1e-300)
                hi = min(hi, 1e300)
                if hi > lo:
                    extra.append(np.geomspace(lo, hi, 200))
    if extra:
        w = np.unique(np.concatenate([w] + extra))
    return w


def _multiloop(loop: _Loop, w: np.ndarray, S: np.ndarray) -> tuple[float, float, float]:
    """``(α from μ upper bound, α from μ lower bound, ω)`` of ``M = S − I/2``."""
    I = np.eye(loop.p)
    M = S - 0.5 * I
    if loop.p == 2:
        ub = _mu_upper_2x2(M)
        kbest = int(np.argmax(ub))
        best = float(ub[kbest])
    else:
        sv = np.linalg.norm(M, ord=2, axis=(1, 2))  # σ̄ ≥ μ: order and prune
        order = np.argsort(-sv, kind="stable")
        best, kbest = -1.0, int(order[0])
        for k in order:
            if sv[k] <= best:
                break
            u = _mu_upper(M[k])
            if u > best:
                best, kbest = u, int(k)
    wbest = float(w[kbest])
    if np.isfinite(wbest) and 0 < kbest < w.size - 1 and np.isfinite(w[kbest + 1]):
        lo, hi = float(w[kbest - 1]), float(w[kbest + 1])
        res = scipy.optimize.minimize_scalar(lambda x: -_mu_upper(loop.S(np.array([x]))[0] - 0.5 * I),
                                             bounds=(lo, hi), method="bounded",
                                             options={"xatol": 1e-12 * max(1.0, hi)})
        if -res.fun > best:
            best, wbest = float(-res.fun), float(res.x)
    Mb = loop.S(np.array([wbest]))[0] - 0.5 * I
    lower = min(_mu_lower(Mb), best)
    a_lo = 1.0 / best if best > 0 else math.inf
    a_hi = 1.0 / lower if lower > 0 else math.inf
    return a_lo, a_hi, wbest
