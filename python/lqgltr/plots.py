"""Figures of the LTR analysis and of studies (matplotlib, Agg backend).

:func:`ltr_figures` writes the pictures of section 3-5 of the paper for three
examples — the paper's nominal part ``(-s+1)/((s+1)(s+2))`` (non-minimum
phase), the full plant ``(s+5)/((s+1)(s+2)(s+3))`` of section 7 (minimum phase)
and a 2×2 example — and the ``Ts → 0`` convergence study.

Filter design used in all figures (documented in ``docs/ltr.md``): process
noise at the plant input, continuous intensities ``W = LᵀL = B Bᵀ`` and
``V = μ I`` with ``μ = MU``; the discrete filters use the sampled intensities
``Σw = Ts W``, ``Σv = V/Ts`` so that the three formulations design the same
filter in the limit ``Ts → 0``.

:func:`sweep_figures` draws a study of :func:`lqgltr.sweep`: the median variance
against each numeric axis with its IQR band, and heat maps over pairs of numeric axes.
"""

from __future__ import annotations

import os
from typing import Any, Optional, Sequence, Union

import numpy as np

from ._validate import _positive_scalar
from .errors import InvalidParameterError
from .lti import StateSpace
from .ltr import (
    ConvergenceStudy,
    RecoveryResult,
    continuous_filter_gain,
    delta_convergence,
    discrete_filter_gains,
    recovery,
)

__all__ = [
    "EXAMPLES",
    "MU",
    "plot_recovery",
    "plot_convergence",
    "recovery_panels",
    "ltr_figures",
    "MAX_DPI",
    "plot_sweep_median",
    "plot_sweep_heatmap",
    "sweep_figures",
]

MU = 1e-3
"""Measurement-noise intensity ``μ`` of the figures' filter design."""

MAX_DPI = 1200
"""Largest accepted resolution (a 10 x 7.5 inch figure at 1200 dpi is 108 Mpixel)."""


def _examples() -> dict:
    nominal = StateSpace([[-3.0, 1.0], [-2.0, 0.0]], [[-1.0], [1.0]], [[1.0, 0.0]])
    full = StateSpace.from_transfer_function([1.0, 5.0], [1.0, 6.0, 11.0, 6.0])
    mimo = StateSpace(
        np.diag([-1.0, -2.0, -3.0, -4.0]),
        [[1.0, 0.0], [0.0, 1.0], [1.0, 1.0], [0.0, 1.0]],
        [[1.0, 0.0, 1.0, 0.0], [0.0, 1.0, 0.0, 1.0]],
    )
    return {
        "nominal": (nominal, 0.5, "nominal part (−s+1)/((s+1)(s+2)), non-minimum phase"),
        "full": (full, 0.5, "full plant (s+5)/((s+1)(s+2)(s+3)), minimum phase"),
        "mimo": (mimo, 0.2, "2×2 example, minimum phase"),
    }


EXAMPLES = _examples()
"""``name → (StateSpace, Ts, description)`` of the figures."""


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    return plt


def _db(x: Any) -> np.ndarray:
    return 20.0 * np.log10(np.maximum(x, 1e-300))


def plot_recovery(result: RecoveryResult, ax: Any, title: Optional[str] = None) -> None:
    """Singular values of ``Φ`` and ``G·K`` against frequency, in dB.

    Parameters
    ----------
    result : RecoveryResult
    ax : matplotlib Axes
    title : str, optional
    """
    w = result.omega
    p = result.sv_phi.shape[1]
    for i in range(p):
        lab = "σ(Φ)" if p == 1 else f"σ{i + 1}(Φ)"
        ax.semilogx(w, _db(result.sv_phi[:, i]), color="C0", lw=2.2, alpha=0.6,
                    ls="-" if i == 0 else "-.", label=lab)
    for i in range(p):
        lab = "σ(G·K)" if p == 1 else f"σ{i + 1}(G·K)"
        ax.semilogx(w, _db(result.sv_loop[:, i]), color="C3", lw=1.2,
                    ls="--" if i == 0 else ":", label=lab)
    ax.semilogx(w, _db(result.sv_delta[:, 0]), color="0.5", lw=0.9, label="σ̄(Δ)")
    top = max(_db(result.sv_phi).max(), _db(result.sv_loop).max())
    ax.set_ylim(top - 80.0, top + 10.0)
    ax.set_xlabel("ω [rad/s]")
    ax.set_ylabel("singular value [dB]")
    ax.grid(True, which="both", alpha=0.3)
    if title:
        ax.set_title(title, fontsize=9)
    stab = "stable" if result.closed_loop_stable else "UNSTABLE"
    ax.text(0.02, 0.03, f"max σ̄(Δ)/σ̄(Φ) = {result.max_ratio:.2e}\nclosed loop {stab}",
            transform=ax.transAxes, fontsize=7.5, va="bottom",
            bbox=dict(boxstyle="round", fc="white", alpha=0.8))
    ax.legend(fontsize=7, loc="upper right")


def recovery_panels(sys: StateSpace, Ts: float, *, rho_discrete: float = 0.0, rho_continuous: float = 1e-8,
                    mu: float = MU, n_freq: int = 300) -> list[tuple[str, RecoveryResult]]:
    """The four analyses of one continuous plant: shift (12), delta (24),
    continuous (31)-(36) and the shift predictor-based controller (16).

    ``sys`` is an :class:`~lqgltr.StateSpace`, or a continuous python-control or
    scipy.signal system (converted by :func:`lqgltr.interop.as_model`).

    Returns
    -------
    list of (title, RecoveryResult)

    Raises
    ------
    InvalidParameterError
        ``sys`` is not continuous.
    """
    import warnings

    from .errors import NonMinimumPhaseWarning
    from .interop import as_model

    sys = as_model(sys)  # a python-control or scipy.signal system, converted once
    if not isinstance(sys, StateSpace):
        raise InvalidParameterError(
            "recovery_panels samples a continuous plant at Ts: pass an lqgltr.StateSpace or a continuous "
            f"python-control / scipy.signal system (lqgltr.interop.as_model), got {type(sys).__name__}"
        )

    A, B, C = sys.A, sys.B, sys.C
    p = C.shape[0]
    W = B @ B.T
    V = mu * np.eye(p)
    d = sys.to_discrete(Ts)
    dd = d.to_delta()
    fs = discrete_filter_gains(d.F, d.H, Ts * W, V / Ts)
    fd = discrete_filter_gains(dd.F, dd.H, Ts * W, V / Ts, form="delta", Ts=Ts)
    fc = continuous_filter_gain(A, C, W, mu)
    wd = np.geomspace(1e-2, np.pi / Ts, n_freq)
    wc = wd  # same band as the discrete panels (below Nyquist)
    gain = "(12)" if rho_discrete == 0 else f"LQ ρ={rho_discrete:g}"
    gaind = "(24)" if rho_discrete == 0 else f"LQ ρ={rho_discrete:g}"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", NonMinimumPhaseWarning)
        out = [
            (f"shift, filter-based, Kc {gain}",
             recovery(d.F, d.G, d.H, fs.Kf, wd, Ts=Ts, rho=rho_discrete)),
            (f"delta, filter-based, Kc {gaind}",
             recovery(dd.F, dd.G, dd.H, fd.Kf, wd, form="delta", Ts=Ts, rho=rho_discrete)),
            (f"continuous (31), CARE ρ={rho_continuous:g}",
             recovery(A, B, C, fc.Kf, wc, form="continuous", rho=rho_continuous)),
            (f"shift, predictor-based (16), Kc {gain}",
             recovery(d.F, d.G, d.H, fs.Kf, wd, Ts=Ts, rho=rho_discrete, controller="predictor")),
        ]
    return out


def plot_convergence(study: ConvergenceStudy, ax: Any, title: Optional[str] = None) -> None:
    """Relative distance of the delta quantities from the continuous ones against ``Ts``."""
    labels = {
        "G_gamma": "G(γ) vs G(jω)",
        "G_z": "σ̄ G(z) at z = ±j, −1 (→ 0)",
        "X_lq": "Xδ vs P_ρ (32)",
        "Kc_lq": "Kc vs Kc^c (33)",
        "P_kf": "P vs P_μ (35)",
        "Kf": "Kfδ vs K_f^c (36)",
        "Phi": "Φ(γ) (19) vs Φ(s)",
        "K_comp": "K(γ) vs K(s) (31)",
        "loop": "G·K, γ vs s",
    }
    for i, (k, lab) in enumerate(labels.items()):
        ax.loglog(study.Ts, study.errors[k], marker="o", ms=3, color=f"C{i}",
                  label=f"{lab}  (slope {study.rates[k]:.2f})")
    ax.set_xlabel("Ts [s]")
    ax.set_ylabel("relative error")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7, loc="lower right")
    if title:
        ax.set_title(title, fontsize=9)


def _check_output(out_dir: Any, fmt: str, dpi: Any) -> Any:
    if not isinstance(out_dir, (str, os.PathLike)) or not os.fspath(out_dir):
        raise InvalidParameterError(f"out_dir must be a non-empty path, got {out_dir!r}")
    if os.path.exists(out_dir) and not os.path.isdir(out_dir):
        raise InvalidParameterError(f"out_dir {os.fspath(out_dir)!r} exists and is not a directory")
    if not isinstance(fmt, str) or not fmt.isalnum():
        raise InvalidParameterError(f"fmt must be a file extension such as 'png', got {fmt!r}")
    dpi = _positive_scalar("dpi", dpi)
    if dpi > MAX_DPI:
        raise InvalidParameterError(f"dpi must be at most {MAX_DPI}, got {dpi:g}")
    return dpi


def ltr_figures(out_dir: Union[str, os.PathLike], *, fmt: str = "png", dpi: float = 110) -> list[str]:
    """Write the LTR figures to ``out_dir`` and return their paths.

    Parameters
    ----------
    out_dir : str or path-like
        Directory (created if missing; must not be an existing file).
    fmt : str
        Image format / file extension understood by matplotlib.
    dpi : float
        Resolution, ``0 < dpi <= MAX_DPI``.

    Returns
    -------
    list of str
        The files written.

    Raises
    ------
    InvalidParameterError, NonFiniteError
        Bad ``out_dir``, ``fmt`` or ``dpi`` (checked before any computation).

    Files: ``ltr_nominal``, ``ltr_full``, ``ltr_mimo`` (singular values of
    ``Φ`` and ``G·K`` for the shift, delta and continuous formulations and
    the predictor-based controller) and ``ltr_convergence`` (``Ts → 0``).
    The nominal plant is non-minimum phase, so its discrete panels use the
    stabilising LQ gain with ``ρ = 1e-6`` rather than the cheap-control gain
    (which would cancel the zero ≈ 1.77).
    """
    dpi = _check_output(out_dir, fmt, dpi)
    plt = _pyplot()
    os.makedirs(out_dir, exist_ok=True)
    paths = []
    for name, (sys, Ts, desc) in EXAMPLES.items():
        rho_d = 1e-6 if name == "nominal" else 0.0
        panels = recovery_panels(sys, Ts, rho_discrete=rho_d)
        fig, axes = plt.subplots(2, 2, figsize=(10, 7.5), constrained_layout=True)
        for ax, (title, res) in zip(axes.ravel(), panels):
            plot_recovery(res, ax, title)
        fig.suptitle(f"Loop transfer recovery: {desc}, Ts = {Ts} s "
                     f"(filter: W = BBᵀ, μ = {MU})", fontsize=10)
        path = os.path.join(out_dir, f"ltr_{name}.{fmt}")
        fig.savefig(path, dpi=dpi)
        plt.close(fig)
        paths.append(path)
    sys, _, _ = EXAMPLES["nominal"]
    Ts = np.geomspace(1e-3, 0.5, 10)
    study = delta_convergence(sys.A, sys.B, sys.C, sys.B @ sys.B.T, Ts,
                              V=MU * np.eye(1), rho=1e-2)
    fig, ax = plt.subplots(figsize=(8, 5.5), constrained_layout=True)
    plot_convergence(study, ax, "Delta design → continuous design as Ts → 0 "
                                "(nominal plant, ρ = 0.01, W = BBᵀ, μ = 1e-3)")
    path = os.path.join(out_dir, f"ltr_convergence.{fmt}")
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    paths.append(path)
    return paths


# ---------------------------------------------------------------------------------------
# studies (lqgltr.sweep)


def _group(frame: Any, cols: Sequence[str]) -> list:
    """(key tuple, sub-frame) in order of first appearance; one group when ``cols`` is empty."""
    if not cols:
        return [((), frame)]
    return [(k if isinstance(k, tuple) else (k,), g) for k, g in frame.groupby(cols, sort=False, dropna=False)]


def _label(cols: Sequence[str], key: Sequence) -> str:
    return ", ".join(f"{c} = {v:g}" if isinstance(v, float) else f"{c} = {v}" for c, v in zip(cols, key))


def _finite(x: Any) -> np.ndarray:
    x = np.asarray(x, dtype=float)
    return np.where(np.isfinite(x), x, np.nan)


def plot_sweep_median(summary: Any, x: str, ax: Any, line: Optional[str] = None, title: Optional[str] = None,
                      ylabel: str = "variance of y") -> None:
    """Median against the grid axis ``x`` with its IQR band, one line per value of ``line``.

    Parameters
    ----------
    summary : pandas.DataFrame
        Output of :func:`lqgltr.summarize` (columns ``median``, ``q25``, ``q75``).
    x : str
        A numeric grid column.
    ax : matplotlib Axes
    line : str, optional
        The column whose values get one line each.
    title, ylabel : str, optional

    Notes
    -----
    Points whose median is infinite (more than half the runs diverged) are left out of
    the line; a logarithmic axis is used where the values span more than a decade.
    """
    xs_all = summary[x].to_numpy(dtype=float)
    for i, (key, g) in enumerate(_group(summary, [line] if line else [])):
        g = g.sort_values(x)
        xs = g[x].to_numpy(dtype=float)
        lab = _label([line], key) if line else None
        ax.plot(xs, _finite(g["median"]), marker="o", ms=3.5, color=f"C{i % 10}", label=lab)
        ax.fill_between(xs, _finite(g["q25"]), _finite(g["q75"]), color=f"C{i % 10}", alpha=0.18, lw=0)
    pos = xs_all[np.isfinite(xs_all)]
    if pos.size and pos.min() > 0 and pos.max() / pos.min() > 10:
        ax.set_xscale("log")
    med = _finite(summary["median"])
    med = med[np.isfinite(med)]
    if med.size and med.min() > 0 and med.max() / med.min() > 10:
        ax.set_yscale("log")
    ax.set_xlabel(x)
    ax.set_ylabel(f"median {ylabel} (IQR band)")
    ax.grid(True, which="both", alpha=0.3)
    if line:
        ax.legend(fontsize=7)
    if title:
        ax.set_title(title, fontsize=9)


def plot_sweep_heatmap(summary: Any, x: str, y: str, ax: Any, title: Optional[str] = None,
                       ylabel: str = "variance of y") -> None:
    """Heat map of the median over two numeric grid axes (log colour scale when positive).

    Parameters
    ----------
    summary : pandas.DataFrame
        Output of :func:`lqgltr.summarize`, one row per ``(x, y)`` pair.
    x, y : str
        Numeric grid columns.
    ax : matplotlib Axes
    title, ylabel : str, optional

    Notes
    -----
    A cell whose median is infinite is blank and marked "div".
    """
    from matplotlib.colors import LogNorm

    xs = np.sort(summary[x].dropna().unique())
    ys = np.sort(summary[y].dropna().unique())
    Z = np.full((ys.size, xs.size), np.nan)
    for _, r in summary.iterrows():
        if r[x] in xs and r[y] in ys:
            Z[np.searchsorted(ys, r[y]), np.searchsorted(xs, r[x])] = r["median"]
    fin = Z[np.isfinite(Z)]
    norm = LogNorm(fin.min(), fin.max()) if fin.size and fin.min() > 0 and fin.max() > fin.min() else None
    im = ax.imshow(np.where(np.isfinite(Z), Z, np.nan), origin="lower", aspect="auto", cmap="viridis", norm=norm)
    for (i, j), v in np.ndenumerate(Z):
        ax.text(j, i, "div" if np.isinf(v) else ("" if np.isnan(v) else f"{v:.3g}"), ha="center", va="center",
                fontsize=7, color="w" if np.isfinite(v) else "k")
    ax.set_xticks(range(xs.size), [f"{v:g}" for v in xs])
    ax.set_yticks(range(ys.size), [f"{v:g}" for v in ys])
    ax.set_xlabel(x)
    ax.set_ylabel(y)
    ax.figure.colorbar(im, ax=ax, label=f"median {ylabel}")
    if title:
        ax.set_title(title, fontsize=9)


def _panels(plt: Any, n: int, width: float = 5.2, height: float = 3.8) -> tuple[Any, np.ndarray]:
    cols = min(n, 3)
    rows = -(-n // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(width * cols, height * rows), constrained_layout=True,
                             squeeze=False)
    for ax in axes.ravel()[n:]:
        ax.set_visible(False)
    return fig, axes.ravel()


def sweep_figures(df: Any, out_dir: Union[str, os.PathLike], *, value: str = "var", fmt: str = "png", dpi: float = 110,
                  max_panels: int = 12) -> list[str]:
    """Write the figures of a study (a table from :func:`lqgltr.sweep`) and return their paths.

    For each numeric grid axis with more than one value, ``<value>_vs_<axis>``: the
    median with its IQR band against that axis, one line per value of the other axis
    with the fewest values, one panel per combination of the remaining axes. For each
    pair of numeric axes, ``<value>_heatmap_<x>_<y>``: the median over the pair, one
    panel per combination of the other axes.

    Parameters
    ----------
    df : pandas.DataFrame
        A table from :func:`lqgltr.sweep` or :func:`lqgltr.load_sweep`.
    out_dir : str or path-like
        Directory (created if missing).
    value : {"var", "ms", "ms_u"}
        The column drawn.
    fmt : str
        Image format.
    dpi : float
        Resolution, ``0 < dpi <= MAX_DPI``.
    max_panels : int
        At most this many panels per figure (the first combinations in grid order).

    Returns
    -------
    list of str
        The files written (none when no numeric axis has more than one value).
    """
    from itertools import combinations

    from ._study import summarize

    dpi = _check_output(out_dir, fmt, dpi)
    s = summarize(df, value=value)
    grid_cols = list(s.columns[: list(s.columns).index("n")])
    axes = [c for c in grid_cols if s[c].nunique(dropna=False) > 1]
    numeric = [a for a in axes if s[a].dtype.kind in "iuf"]
    label = {"var": "variance of y", "ms": "mean square of y", "ms_u": "mean square of u"}.get(value, value)
    plt = _pyplot()
    os.makedirs(out_dir, exist_ok=True)
    paths = []
    for x in numeric:
        others = [a for a in axes if a != x]
        line = min(others, key=lambda a: s[a].nunique(dropna=False)) if others else None
        rest = [a for a in others if a != line]
        groups = _group(s, rest)[:max_panels]
        fig, panel_axes = _panels(plt, len(groups))
        for ax, (key, g) in zip(panel_axes, groups):
            plot_sweep_median(g, x, ax, line=line, title=_label(rest, key) or None, ylabel=label)
        fig.suptitle(f"median {label} against {x} (band: interquartile range over the seeds)", fontsize=10)
        path = os.path.join(out_dir, f"{value}_vs_{x}.{fmt}")
        fig.savefig(path, dpi=dpi)
        plt.close(fig)
        paths.append(path)
    for x, y in combinations(numeric, 2):
        rest = [a for a in axes if a not in (x, y)]
        groups = _group(s, rest)[:max_panels]
        fig, panel_axes = _panels(plt, len(groups), width=5.6, height=4.2)
        for ax, (key, g) in zip(panel_axes, groups):
            plot_sweep_heatmap(g, x, y, ax, title=_label(rest, key) or None, ylabel=label)
        fig.suptitle(f"median {label} over {x} × {y}", fontsize=10)
        path = os.path.join(out_dir, f"{value}_heatmap_{x}_{y}.{fmt}")
        fig.savefig(path, dpi=dpi)
        plt.close(fig)
        paths.append(path)
    return paths
