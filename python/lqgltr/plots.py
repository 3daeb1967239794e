"""Figures of the LTR analysis and of studies (matplotlib).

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

The ``plot_*`` functions draw on the ``ax`` given, or on a new pyplot figure when ``ax``
is None (shown inline in Jupyter), and return the axes. Nothing here chooses the
backend; the functions that write files (:func:`ltr_figures`, :func:`sweep_figures`)
draw on :class:`matplotlib.figure.Figure` objects made without pyplot, which need no
backend and leave no figure open.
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
    "ltr_figure",
    "write_ltr_figure",
    "ltr_figures",
    "LTR_FIGURES",
    "DELTA_DEPTH_DB",
    "MAX_DPI",
    "plot_sweep_median",
    "plot_sweep_heatmap",
    "sweep_figures",
    "plot_telemetry",
    "plot_disk_margins",
    "plot_recovery_report",
    "AXIS_LABELS",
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
    """``matplotlib.pyplot`` as the user configured it: the backend is never changed here."""
    import matplotlib.pyplot as plt

    return plt


def _file_figure(**kw: Any) -> Any:
    """A figure that is only written to a file: a :class:`matplotlib.figure.Figure` made
    without pyplot, so it uses no backend, opens no window and is not kept by pyplot."""
    from matplotlib.figure import Figure

    return Figure(layout="constrained", **kw)


def _axes(ax: Any, figsize: tuple[float, float]) -> Any:
    """``ax``, or the axes of a new pyplot figure (shown inline in Jupyter) when ``ax`` is None."""
    if ax is not None:
        return ax
    _, ax = _pyplot().subplots(figsize=figsize, layout="constrained")
    return ax


def _no_minor_labels(axis: Any) -> None:
    """No labels at the minor ticks of a logarithmic axis over several decades (matplotlib
    would hide them anyway, after formatting each one: a third of the figure's time)."""
    from matplotlib.ticker import NullFormatter

    axis.set_minor_formatter(NullFormatter())


def _db(x: Any) -> np.ndarray:
    return 20.0 * np.log10(np.maximum(x, 1e-300))


#: σ̄(Δ) is drawn down to this many dB below the lowest σ(Φ) or σ(G·K); lower values
#: (an exact recovery puts σ̄(Δ) at rounding level, ≈ -300 dB) are marked at the bottom edge.
DELTA_DEPTH_DB = 60.0


def _recovery_span(result: RecoveryResult) -> tuple[float, float]:
    """The y-span (dB) of :func:`plot_recovery`: σ(Φ), σ(G·K) and σ̄(Δ) down to
    :data:`DELTA_DEPTH_DB` below the lowest of the others, padded and rounded to 5 dB."""
    curves = np.concatenate([_db(result.sv_phi).ravel(), _db(result.sv_loop).ravel()])
    lo, hi = float(np.min(curves)), float(np.max(curves))
    delta = _db(result.sv_delta[:, 0])
    shown = delta[delta >= lo - DELTA_DEPTH_DB]
    if shown.size:
        lo, hi = min(lo, float(shown.min())), max(hi, float(shown.max()))
    pad = max(3.0, 0.05 * (hi - lo))
    return 5.0 * np.floor((lo - pad) / 5.0), 5.0 * np.ceil((hi + pad) / 5.0)


def plot_recovery(result: RecoveryResult, ax: Any = None, title: Optional[str] = None, *,
                  legend: bool = True) -> Any:
    """Singular values of ``Φ`` and ``G·K`` (and ``σ̄(Δ)``) against frequency, in dB.

    The y-span is fitted to the curves; values of ``σ̄(Δ)`` more than
    :data:`DELTA_DEPTH_DB` below the lowest ``σ(Φ)`` / ``σ(G·K)`` (an exact recovery puts
    it at rounding level) are marked by ▼ at the bottom edge. The title's second line
    gives ``max σ̄(Δ)/σ̄(Φ)``, whether the closed loop is stable and, when some are
    marked, the smallest ``σ̄(Δ)``.

    Parameters
    ----------
    result : RecoveryResult
    ax : matplotlib Axes, optional
        Draw here; by default on a new pyplot figure.
    title : str, optional
    legend : bool
        Draw the legend, outside the axes on the right.

    Returns
    -------
    matplotlib.axes.Axes
        The axes drawn on.
    """
    ax = _axes(ax, (7.5, 4.5))
    w = result.omega
    p = result.sv_phi.shape[1]
    for i in range(p):
        lab = "σ(Φ), target" if p == 1 else f"σ{i + 1}(Φ), target"
        ax.semilogx(w, _db(result.sv_phi[:, i]), color="C0", lw=2.4, alpha=0.55,
                    ls="-" if i == 0 else "-.", label=lab)
    for i in range(p):
        lab = "σ(G·K)" if p == 1 else f"σ{i + 1}(G·K)"
        ax.semilogx(w, _db(result.sv_loop[:, i]), color="C3", lw=1.2,
                    ls="--" if i == 0 else ":", label=lab)
    bottom, top = _recovery_span(result)
    delta = _db(result.sv_delta[:, 0])
    below = delta < bottom
    ax.semilogx(w, np.where(below, np.nan, delta), color="0.4", lw=0.9, label="σ̄(Δ) = σ̄(G·K − Φ)")
    if below.any():
        step = max(1, int(below.sum()) // 15)
        idx = np.flatnonzero(below)[::step]
        ax.plot(w[idx], np.full(idx.size, bottom), ls="none", marker="v", ms=5, color="0.4", clip_on=False,
                label="σ̄(Δ) below the axis")
    ax.set_ylim(bottom, top)
    _no_minor_labels(ax.xaxis)
    ax.set_xlabel("ω [rad/s]")
    ax.set_ylabel("singular value [dB]")
    ax.grid(True, which="major", alpha=0.35)
    ax.grid(True, which="minor", axis="x", alpha=0.15)
    stab = "stable" if result.closed_loop_stable else "UNSTABLE"
    note = f"max σ̄(Δ)/σ̄(Φ) = {result.max_ratio:.2e}, closed loop {stab}"
    if below.any():
        smallest = float(np.min(result.sv_delta[:, 0]))
        note += f"; σ̄(Δ) ▼ down to {smallest:.1e}" if smallest > 0 else "; σ̄(Δ) ▼ down to 0 (exactly)"
    ax.set_title(f"{title}\n{note}" if title else note, fontsize=10)
    if legend:
        ax.legend(fontsize=9, loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0)
    return ax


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


def plot_convergence(study: ConvergenceStudy, ax: Any = None, title: Optional[str] = None, *,
                     legend: bool = True) -> Any:
    """Relative distance of the delta quantities from the continuous ones against ``Ts``.

    Parameters
    ----------
    study : ConvergenceStudy
    ax : matplotlib Axes, optional
        Draw here; by default on a new pyplot figure.
    title : str, optional
    legend : bool
        Draw the legend (with each quantity's fitted slope), outside the axes on the right.

    Returns
    -------
    matplotlib.axes.Axes
        The axes drawn on.
    """
    ax = _axes(ax, (10, 5.5))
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
    markers = "osD^v<>ph"
    for i, (k, lab) in enumerate(labels.items()):
        ax.loglog(study.Ts, study.errors[k], marker=markers[i], ms=4, color=f"C{i}",
                  ls=_LINESTYLES[i % len(_LINESTYLES)], label=f"{lab}  (slope {study.rates[k]:.2f})")
    _no_minor_labels(ax.xaxis)
    _no_minor_labels(ax.yaxis)
    ax.set_xlabel("Ts [s]")
    ax.set_ylabel("relative error")
    ax.grid(True, which="major", alpha=0.35)
    ax.grid(True, which="minor", alpha=0.12)
    if legend:
        ax.legend(fontsize=9, loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0)
    if title:
        ax.set_title(title, fontsize=10)
    return ax


_LINESTYLES = ("-", "--", ":", "-.")
_MARKERS = ("o", "s", "^", "D", "v", "P", "X", "<", ">")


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


#: The figures of :func:`ltr_figures`, in the order written: one per entry of
#: :data:`EXAMPLES`, then the ``Ts → 0`` convergence.
LTR_FIGURES = tuple(EXAMPLES) + ("convergence",)


def ltr_figure(name: str) -> Any:
    """One figure of :func:`ltr_figures`, not written: ``"nominal"``, ``"full"``, ``"mimo"``
    (the four recovery panels of that entry of :data:`EXAMPLES`) or ``"convergence"``.

    Returns
    -------
    matplotlib.figure.Figure
        A figure made without pyplot (``fig.savefig`` writes it; in Jupyter, the cell
        shows it when it is the cell's value).

    Raises
    ------
    InvalidParameterError
        ``name`` is not one of :data:`LTR_FIGURES`.
    """
    if name not in LTR_FIGURES:
        raise InvalidParameterError(f"name must be one of {', '.join(map(repr, LTR_FIGURES))}, got {name!r}")
    if name == "convergence":
        sys, _, _ = EXAMPLES["nominal"]
        Ts = np.geomspace(1e-3, 0.5, 10)
        study = delta_convergence(sys.A, sys.B, sys.C, sys.B @ sys.B.T, Ts, V=MU * np.eye(1), rho=1e-2)
        fig = _file_figure(figsize=(11, 5.5))
        plot_convergence(study, fig.subplots(), "Delta design → continuous design as Ts → 0 "
                                                "(nominal plant, ρ = 0.01, W = BBᵀ, μ = 1e-3)")
        return fig
    sys, Ts, desc = EXAMPLES[name]
    rho_d = 1e-6 if name == "nominal" else 0.0
    panels = recovery_panels(sys, Ts, rho_discrete=rho_d)
    # fixed margins (a fixed size, one legend on the right): no layout engine, whose
    # extra drawing pass would cost a third of the figure's time
    from matplotlib.figure import Figure

    fig = Figure(figsize=(13, 8))
    fig.subplots_adjust(left=0.055, right=0.80, bottom=0.07, top=0.885, wspace=0.2, hspace=0.42)
    axes = fig.subplots(2, 2)
    handles: dict = {}
    for ax, (title, res) in zip(axes.ravel(), panels):
        plot_recovery(res, ax, title, legend=False)
        for h, lab in zip(*ax.get_legend_handles_labels()):
            handles.setdefault(lab, h)
    fig.legend(list(handles.values()), list(handles), loc="center left", bbox_to_anchor=(0.81, 0.5), fontsize=10)
    fig.suptitle(f"Loop transfer recovery: {desc}, Ts = {Ts} s (filter: W = BBᵀ, μ = {MU})", fontsize=11)
    return fig


def write_ltr_figure(name: str, out_dir: Union[str, os.PathLike], *, fmt: str = "png", dpi: float = 110) -> str:
    """Write ``ltr_<name>.<fmt>`` (:func:`ltr_figure`) to ``out_dir`` and return its path.

    Parameters and errors as :func:`ltr_figures`; ``name`` is one of :data:`LTR_FIGURES`.
    """
    dpi = _check_output(out_dir, fmt, dpi)
    fig = ltr_figure(name)
    os.makedirs(out_dir, exist_ok=True)
    path = os.path.join(out_dir, f"ltr_{name}.{fmt}")
    fig.savefig(path, dpi=dpi)
    return path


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

    Notes
    -----
    Files: ``ltr_nominal``, ``ltr_full``, ``ltr_mimo`` (singular values of
    ``Φ`` and ``G·K`` for the shift, delta and continuous formulations and
    the predictor-based controller) and ``ltr_convergence`` (``Ts → 0``);
    :func:`ltr_figure` returns one of them as a figure instead.
    The nominal plant is non-minimum phase, so its discrete panels use the
    stabilising LQ gain with ``ρ = 1e-6`` rather than the cheap-control gain
    (which would cancel the zero ≈ 1.77).
    """
    dpi = _check_output(out_dir, fmt, dpi)
    return [write_ltr_figure(name, out_dir, fmt=fmt, dpi=dpi) for name in LTR_FIGURES]


# ---------------------------------------------------------------------------------------
# studies (lqgltr.sweep)


def _group(frame: Any, cols: Sequence[str]) -> list:
    """(key tuple, sub-frame) in order of first appearance; one group when ``cols`` is empty."""
    if not cols:
        return [((), frame)]
    return [(k if isinstance(k, tuple) else (k,), g) for k, g in frame.groupby(cols, sort=False, dropna=False)]


#: How a grid column is written on the axes: symbol and unit.
AXIS_LABELS = {"Ts": "Ts [s]", "rho": "ρ", "sigma2": "σe²", "N": "N [samples]", "warmup": "warm-up [samples]",
               "P0": "P0", "excitation": "probe std", "u_max": "u_max", "order": "model order"}


def _name(col: str) -> str:
    """The symbol of a grid column without its unit (``rho`` → ``ρ``)."""
    return AXIS_LABELS.get(col, col).split(" [")[0]


def _unit(col: str) -> str:
    """`` s`` for ``Ts [s]``: the unit of a grid column, to follow its values."""
    label = AXIS_LABELS.get(col, col)
    return " " + label.split(" [", 1)[1].rstrip("]") if " [" in label else ""


def _label(cols: Sequence[str], key: Sequence) -> str:
    return ", ".join((f"{_name(c)} = {v:g}" if isinstance(v, float) else f"{_name(c)} = {v}") + _unit(c)
                     for c, v in zip(cols, key))


def _finite(x: Any) -> np.ndarray:
    x = np.asarray(x, dtype=float)
    return np.where(np.isfinite(x), x, np.nan)


def plot_sweep_median(summary: Any, x: str, ax: Any = None, line: Optional[str] = None, title: Optional[str] = None,
                      ylabel: str = "variance of y") -> Any:
    """Median against the grid axis ``x`` with its IQR band, one line per value of ``line``.

    Parameters
    ----------
    summary : pandas.DataFrame
        Output of :func:`lqgltr.summarize` (columns ``median``, ``q25``, ``q75``).
    x : str
        A numeric grid column.
    ax : matplotlib Axes, optional
        Draw here; by default on a new pyplot figure.
    line : str, optional
        The column whose values get one line each.
    title, ylabel : str, optional

    Returns
    -------
    matplotlib.axes.Axes
        The axes drawn on.

    Notes
    -----
    Each line has its own colour, marker and line style (and the first the largest
    marker), so that lines with equal values (the shift and delta designs share the
    ideal gain) stay visible on top of each other. Points whose median is infinite (more
    than half the runs diverged) are left out of the line; a logarithmic axis is used
    where the values span more than a decade. Grid columns are written with their symbol
    and unit (:data:`AXIS_LABELS`).
    """
    ax = _axes(ax, (6, 4.2))
    xs_all = summary[x].to_numpy(dtype=float)
    for i, (key, g) in enumerate(_group(summary, [line] if line else [])):
        g = g.sort_values(x)
        xs = g[x].to_numpy(dtype=float)
        lab = _label([line], key) if line else None
        c = f"C{i % 10}"
        ax.plot(xs, _finite(g["median"]), marker=_MARKERS[i % len(_MARKERS)], ms=max(9.0 - 2.0 * i, 4.0),
                mfc="none" if i else c, mew=1.4, color=c, ls=_LINESTYLES[i % len(_LINESTYLES)], lw=1.6, label=lab)
        ax.fill_between(xs, _finite(g["q25"]), _finite(g["q75"]), color=c, alpha=0.15, lw=0)
    pos = xs_all[np.isfinite(xs_all)]
    if pos.size and pos.min() > 0 and pos.max() / pos.min() > 10:
        ax.set_xscale("log")
    med = _finite(summary["median"])
    med = med[np.isfinite(med)]
    if med.size and med.min() > 0 and med.max() / med.min() > 10:
        ax.set_yscale("log")
    ax.set_xlabel(AXIS_LABELS.get(x, x))
    ax.set_ylabel(f"median {ylabel} (band: IQR)")
    ax.grid(True, which="major", alpha=0.35)
    ax.grid(True, which="minor", alpha=0.12)
    if line:
        ax.legend(fontsize=9)
    if title:
        ax.set_title(title, fontsize=10)
    return ax


def _median_grid(summary: Any, x: str, y: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    xs = np.sort(summary[x].dropna().unique())
    ys = np.sort(summary[y].dropna().unique())
    Z = np.full((ys.size, xs.size), np.nan)
    for _, r in summary.iterrows():
        if r[x] in xs and r[y] in ys:
            Z[np.searchsorted(ys, r[y]), np.searchsorted(xs, r[x])] = r["median"]
    return xs, ys, Z


def _colour_norm(values: Any) -> Any:
    """A log colour scale over the finite values when they are all positive, else linear."""
    from matplotlib.colors import LogNorm, Normalize

    v = np.asarray(values, dtype=float)
    fin = v[np.isfinite(v)]
    if not fin.size:
        return Normalize(0.0, 1.0)
    if fin.min() > 0 and fin.max() > fin.min():
        return LogNorm(fin.min(), fin.max())
    return Normalize(fin.min(), fin.max() if fin.max() > fin.min() else fin.min() + 1.0)


def plot_sweep_heatmap(summary: Any, x: str, y: str, ax: Any = None, title: Optional[str] = None,
                       ylabel: str = "variance of y", *, norm: Any = None, colorbar: bool = True) -> Any:
    """Heat map of the median over two numeric grid axes (log colour scale when positive).

    Parameters
    ----------
    summary : pandas.DataFrame
        Output of :func:`lqgltr.summarize`, one row per ``(x, y)`` pair.
    x, y : str
        Numeric grid columns.
    ax : matplotlib Axes, optional
        Draw here; by default on a new pyplot figure.
    title, ylabel : str, optional
    norm : matplotlib.colors.Normalize, optional
        The colour scale; give the same one to every panel of a figure to compare them
        (:func:`sweep_figures` does). By default fitted to this panel's values.
    colorbar : bool
        Draw a colour bar beside these axes.

    Returns
    -------
    matplotlib.axes.Axes
        The axes drawn on; ``ax.images[0]`` is the image (for a shared colour bar).

    Notes
    -----
    Each cell is labelled with its value (9 pt, dark on light cells and light on dark
    ones); a cell whose median is infinite is blank and marked "div".
    """
    ax = _axes(ax, (6, 4.5))
    xs, ys, Z = _median_grid(summary, x, y)
    norm = _colour_norm(Z) if norm is None else norm
    cmap = "viridis"
    im = ax.imshow(np.where(np.isfinite(Z), Z, np.nan), origin="lower", aspect="auto", cmap=cmap, norm=norm)
    for (i, j), v in np.ndenumerate(Z):
        light = np.isfinite(v) and float(norm(v)) > 0.6  # the upper part of viridis is yellow-green
        ax.text(j, i, "div" if np.isinf(v) else ("" if np.isnan(v) else f"{v:.3g}"), ha="center", va="center",
                fontsize=9, color="k" if light or not np.isfinite(v) else "w")
    ax.set_xticks(range(xs.size), [f"{v:g}" for v in xs], fontsize=9)
    ax.set_yticks(range(ys.size), [f"{v:g}" for v in ys], fontsize=9)
    ax.set_xlabel(AXIS_LABELS.get(x, x))
    ax.set_ylabel(AXIS_LABELS.get(y, y))
    if colorbar:
        ax.figure.colorbar(im, ax=ax, label=f"median {ylabel}")
    if title:
        ax.set_title(title, fontsize=10)
    return ax


def _panels(n: int, width: float = 5.2, height: float = 3.8) -> tuple[Any, list]:
    """A figure of ``n`` panels: one row up to 3, else about square; the unused cells removed."""
    cols = n if n <= 3 else int(np.ceil(np.sqrt(n)))
    rows = -(-n // cols)
    fig = _file_figure(figsize=(width * cols, height * rows))
    axes = fig.subplots(rows, cols, squeeze=False).ravel()
    for ax in axes[n:]:
        ax.remove()
    return fig, list(axes[:n])


def _has_values(g: Any) -> bool:
    return bool(np.isfinite(_finite(g["median"])).any())


def sweep_figures(df: Any, out_dir: Union[str, os.PathLike], *, value: str = "var", fmt: str = "png", dpi: float = 110,
                  max_panels: int = 12) -> list[str]:
    """Write the figures of a study (a table from :func:`lqgltr.sweep`) and return their paths.

    For each numeric grid axis with more than one value, ``<value>_vs_<axis>``: the
    median with its IQR band against that axis, one line per value of the other axis
    with the fewest values, one panel per combination of the remaining axes. For each
    pair of numeric axes, ``<value>_heatmap_<x>_<y>``: the median over the pair, one
    panel per combination of the other axes, all panels on one colour scale with one
    colour bar. A panel with no finite median (every run diverged) is left out.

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
    os.makedirs(out_dir, exist_ok=True)
    paths = []
    for x in numeric:
        others = [a for a in axes if a != x]
        line = min(others, key=lambda a: s[a].nunique(dropna=False)) if others else None
        rest = [a for a in others if a != line]
        groups = [kg for kg in _group(s, rest) if _has_values(kg[1])][:max_panels]
        if not groups:
            continue
        fig, panel_axes = _panels(len(groups))
        for ax, (key, g) in zip(panel_axes, groups):
            plot_sweep_median(g, x, ax, line=line, title=_label(rest, key) or None, ylabel=label)
        fig.suptitle(f"median {label} against {_name(x)} (band: interquartile range over the seeds)", fontsize=11)
        path = os.path.join(out_dir, f"{value}_vs_{x}.{fmt}")
        fig.savefig(path, dpi=dpi)
        paths.append(path)
    for x, y in combinations(numeric, 2):
        rest = [a for a in axes if a not in (x, y)]
        groups = [kg for kg in _group(s, rest) if _has_values(kg[1])][:max_panels]
        if not groups:
            continue
        norm = _colour_norm(np.concatenate([_median_grid(g, x, y)[2].ravel() for _, g in groups]))
        fig, panel_axes = _panels(len(groups), width=5.0, height=4.2)
        for ax, (key, g) in zip(panel_axes, groups):
            plot_sweep_heatmap(g, x, y, ax, title=_label(rest, key) or None, ylabel=label, norm=norm,
                               colorbar=False)
        fig.colorbar(panel_axes[0].images[0], ax=panel_axes, label=f"median {label}")
        fig.suptitle(f"median {label} over {_name(x)} × {_name(y)} (one colour scale for every panel)",
                     fontsize=11)
        path = os.path.join(out_dir, f"{value}_heatmap_{x}_{y}.{fmt}")
        fig.savefig(path, dpi=dpi)
        paths.append(path)
    return paths


# ---------------------------------------------------------------- the adaptive loop over time

#: Marker colours of the event kinds in :func:`plot_telemetry` (the rest grey).
_EVENT_COLOURS = {"unstable_zero": "tab:red", "ringing_zero": "tab:orange", "fallback": "tab:purple",
                  "open_loop": "black", "fragile_design": "tab:green", "saturated": "tab:brown", "burst": "tab:pink",
                  "covariance_windup": "tab:olive", "small_hg": "tab:cyan"}


def plot_telemetry(result: Any, axes: Any = None, title: Optional[str] = None, *, after_warmup: bool = True) -> Any:
    """The margins of an adaptive run over time, with its safeguard events marked.

    Top: the disk margin ``α`` of the current compensator with the true plant and with
    the model it was designed from (what the controller believes), and the events as
    ticks, one row per kind. Bottom: ``tr P`` and the excitation of the estimator
    (log scale). ``result`` is a :class:`~lqgltr.SimulationResult` of a run with
    ``telemetry=k`` (``docs/robustness.md``).

    Parameters
    ----------
    result : SimulationResult
    axes : sequence of two matplotlib Axes, optional
        Where to draw (a new pyplot figure otherwise).
    title : str, optional
    after_warmup : bool
        Leave out the warm-up's rows and events.

    Returns
    -------
    matplotlib.figure.Figure
    """
    tel = getattr(result, "telemetry", None)
    if tel is None:
        raise InvalidParameterError("plot_telemetry needs the result of a run with telemetry=k")
    events = result.events
    if after_warmup:
        tel = tel[tel["t"] > result.config.warmup]
        events = events[~events["warmup"]]
    if axes is None:
        fig, axes = _pyplot().subplots(2, 1, figsize=(8.0, 5.5), sharex=True, layout="constrained",
                                       gridspec_kw={"height_ratios": [3, 2]})
    ax, ax2 = axes
    fig = ax.figure
    ax.plot(tel["time"], tel["disk_margin"], lw=1.2, label="true plant")
    ax.plot(tel["time"], tel["model_disk_margin"], lw=1.0, ls="--", label="estimated model")
    ax.set_ylabel("disk margin α")
    top = float(np.nanmax(np.r_[tel["disk_margin"], tel["model_disk_margin"], 0.1]))
    kinds = [k for k in events["kind"].cat.categories if (events["kind"] == k).any()]
    for i, kind in enumerate(kinds):
        ev = events[events["kind"] == kind]
        y = top * (1.08 + 0.06 * i)
        ax.plot(ev["time"], np.full(len(ev), y), "|", ms=7, color=_EVENT_COLOURS.get(kind, "grey"),
                label=f"{kind} ({len(ev)})")
    ax.set_ylim(0.0, top * (1.15 + 0.06 * len(kinds)))
    ax.legend(loc="lower right", fontsize=8, ncol=2)
    ax.grid(alpha=0.3)
    ax2.semilogy(tel["time"], tel["trace_P"], lw=1.0, label="tr P")
    ax2.semilogy(tel["time"], tel["excitation"], lw=1.0, label="excitation λmin(P⁻¹)/T")
    ax2.set_xlabel("time (s)")
    ax2.legend(loc="best", fontsize=8)
    ax2.grid(alpha=0.3, which="both")
    if title:
        ax.set_title(title)
    return fig


def _margin_groups(data: Any, by: Optional[Union[str, Sequence[str]]]) -> tuple[list, Optional[float]]:
    """``[(label, min α per run)]`` and the threshold of a :class:`~lqgltr.MonteCarloResult`
    or a sweep table with a ``min_disk_margin`` column."""
    from .results import MonteCarloResult

    if isinstance(data, MonteCarloResult):
        if data.min_disk_margin is None:
            raise InvalidParameterError("plot_disk_margins needs a monte_carlo result of a run with telemetry=k")
        if by is not None:
            raise InvalidParameterError("by groups the rows of a sweep's table; a MonteCarloResult is one group")
        return [("", np.asarray(data.min_disk_margin, dtype=float))], data.margin_threshold
    cols = getattr(data, "columns", None)
    if cols is None or "min_disk_margin" not in cols:
        raise InvalidParameterError(
            "plot_disk_margins needs a MonteCarloResult or a sweep table of a study with telemetry=k "
            "(a min_disk_margin column)")
    if by is None:
        by = []
    by = [by] if isinstance(by, str) else list(by)
    missing = [b for b in by if b not in cols]
    if missing:
        raise InvalidParameterError(f"by: {missing} are not columns of the table")
    groups = []
    for key, g in _group(data, by):
        groups.append((_label(by, key), g["min_disk_margin"].to_numpy(dtype=float, na_value=np.nan)))
    return groups, None


def plot_disk_margins(data: Any, ax: Any = None, title: Optional[str] = None, *,
                      by: Optional[Union[str, Sequence[str]]] = None, threshold: Optional[float] = None) -> Any:
    """The distribution over seeds of each run's minimum disk margin after the warm-up.

    One empirical distribution function per group: the share of runs whose smallest
    disk margin ``α`` (the true plant with the controller's compensator, at the telemetry
    rows after the warm-up) is at most the abscissa; a run whose frozen loop was
    unstable at some row has ``α = 0``. A dashed line marks ``threshold``; the legend
    gives each group's median and its share of runs that went below it.

    Parameters
    ----------
    data : MonteCarloResult or pandas.DataFrame
        :func:`lqgltr.monte_carlo` with ``telemetry=k``, or the table of
        :func:`lqgltr.sweep` of a study with ``telemetry`` (its ``min_disk_margin``
        column; runs without one, NaN, are left out).
    ax : matplotlib Axes, optional
    title : str, optional
    by : str or list of str, optional
        Columns of a sweep's table: one curve per group (default: one for all rows).
    threshold : float, optional
        The disk margin marked (default: the result's ``margin_threshold``, or
        :data:`lqgltr.telemetry.MARGIN_THRESHOLD`).

    Returns
    -------
    matplotlib.axes.Axes
    """
    from .telemetry import MARGIN_THRESHOLD, _threshold

    groups, own = _margin_groups(data, by)
    thr = _threshold(threshold if threshold is not None else own if own is not None else MARGIN_THRESHOLD)
    ax = _axes(ax, (7.0, 4.2))
    top = thr
    for i, (label, x) in enumerate(groups):
        x = np.sort(x[np.isfinite(x)])
        if x.size == 0:
            continue
        top = max(top, float(x[-1]))
        share = np.arange(1, x.size + 1) / x.size
        below = float(np.mean(x < thr))
        name = f"{label}: " if label else ""
        ax.step(np.r_[0.0, x], np.r_[0.0, share], where="post", color=f"C{i % 10}", lw=1.4,
                label=f"{name}median {np.median(x):.3g}, {100 * below:.0f} % below {thr:g} (n = {x.size})")
    ax.axvline(thr, color="0.3", ls="--", lw=1.0)
    ax.set_xlim(0.0, 1.05 * top)
    ax.set_ylim(0.0, 1.02)
    ax.set_xlabel("minimum disk margin α after the warm-up")
    ax.set_ylabel("share of runs ≤ α")
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right", fontsize=8)
    if title:
        ax.set_title(title)
    return ax


def plot_recovery_report(report: Any, ax: Any = None, title: Optional[str] = None) -> Any:
    """A design's recovery report as a figure: the singular values of the target loop
    ``Φ`` and of the achieved loop ``G·K`` (:func:`plot_recovery` of the report's
    ``recovery``), with the margins of both printed beside them and the report's
    verdict below.

    Parameters
    ----------
    report : RecoveryReport
        :meth:`lqgltr.LQGProblem.recovery_report`.
    ax : matplotlib Axes, optional
    title : str, optional

    Returns
    -------
    matplotlib.axes.Axes
    """
    from ._ltr_report import RecoveryReport
    from .margins import _fmt

    if not isinstance(report, RecoveryReport):
        raise InvalidParameterError(
            f"plot_recovery_report needs an lqgltr.RecoveryReport, got {type(report).__name__}")
    rec = report.recovery
    if rec is None:
        raise InvalidParameterError("this RecoveryReport has no frequency responses (recovery=None): "
                                    "LQGProblem.recovery_report() gives them")
    ax = plot_recovery(rec, ax, title, legend=False)
    t, a = report.target_margins, report.achieved_margins
    rows = [("GM [dB]", t.gain_margin_db, a.gain_margin_db), ("PM [°]", t.phase_margin, a.phase_margin),
            ("disk α", t.disk_margin, a.disk_margin)]
    if t.nchannels > 1:
        rows.append(("multiloop α", np.array([t.multiloop_disk_margin]), np.array([a.multiloop_disk_margin])))
    lines = [f"{'':<12}{'Φ':>9}{'G·K':>9}"]
    for name, x, y in rows:
        for i in range(x.size):
            lab = name if x.size == 1 else f"{name} {i + 1}"
            lines.append(f"{lab:<12}{_fmt(x[i]):>9}{_fmt(y[i]):>9}")
    lines.append(f"{'cond(HG)':<12}{_fmt(report.cond_HG):>18}")
    ax.text(1.02, 1.0, "\n".join(lines), transform=ax.transAxes, va="top", ha="left", family="monospace",
            fontsize=8)
    ax.legend(fontsize=8, loc="lower left", bbox_to_anchor=(1.02, 0.0), borderaxespad=0.0)
    ax.annotate(report.message, xy=(0.0, -0.16), xycoords="axes fraction", va="top", ha="left", fontsize=8,
                wrap=True)
    return ax
