"""The paper's simulation study (section 7), reproduced.

Plant: ``G(s) = (s+5)/((s+1)(s+2)(s+3))`` sampled by ZOH at ``Ts`` — a 3rd-order ARX
plant ``A3(q⁻¹) y = B3(q⁻¹) u + e`` with ``σe² = 0.1`` — controlled by the adaptive
LQG/LTR loop built on a 2nd-order ARX model estimated by RLS (certainty equivalence),
``t = 1 … 300``. Six cases: the continuous-time LQG/LTR design tuned by the delta model
(``ρ = 0.001``), the delta-model design, and the shift-model design, each at
``Ts = 0.5`` and ``0.2``.

:func:`reproduce` runs the study and writes figures, ``results.json`` and ``report.md``.
"""

from __future__ import annotations

import json
import os
import platform
import time
from dataclasses import dataclass
from typing import Any, Callable, Optional

import numpy as np

from .adaptive import MonteCarloResult, SimulationResult, monte_carlo, simulate
from .armax import ARMAX
from .config import DEFAULTS
from .errors import DivergenceError

__all__ = [
    "CASES",
    "PAPER_EQ41",
    "Case",
    "check_eq41",
    "paper_plant",
    "reproduce",
]

#: The plant's continuous transfer function, section 7.
PLANT_NUM = (1.0, 5.0)
PLANT_DEN = (1.0, 6.0, 11.0, 6.0)  # (s+1)(s+2)(s+3)
SIGMA2 = 0.1
N_SAMPLES = 300
WINDOW = (101, 300)

#: Eq. (41) as printed in the paper (Ts = 0.5), with the precision printed there;
#: used only to check the ZOH we compute.
PAPER_EQ41 = {
    "b": (0.097714, 0.06925, -0.005945),
    "a": (-1.19754, 0.44055, -0.04979),
}


def paper_plant(Ts: float) -> ARMAX:
    """ZOH of ``G(s) = (s+5)/((s+1)(s+2)(s+3))`` at ``Ts`` as an ARX plant (37), ``σe² = 0.1``."""
    return ARMAX.from_continuous(PLANT_NUM, PLANT_DEN, Ts=Ts, sigma2=SIGMA2)


def _printed_digits(x: float) -> int:
    s = repr(x).split(".")
    return len(s[1]) if len(s) == 2 else 0


def check_eq41() -> dict:
    """Compare the computed ZOH at ``Ts = 0.5`` with eq. (41) to its printed digits.

    Returns
    -------
    dict
        ``{"a": [...], "b": [...], "ok": bool, "max_error_in_last_digit": float}``: the
        computed coefficients and whether each rounds to the printed value (error at most
        half a unit of the last printed digit, i.e. correct rounding).
    """
    p = paper_plant(0.5)
    worst = 0.0
    ok = True
    for key, computed in (("a", p.a), ("b", p.b)):
        for c, printed in zip(computed, PAPER_EQ41[key]):
            ulp = 10.0 ** (-_printed_digits(printed))
            err = abs(c - printed) / ulp
            worst = max(worst, err)
            ok &= err <= 0.5 + 1e-9
    return {"a": [float(v) for v in p.a], "b": [float(v) for v in p.b], "ok": bool(ok),
            "max_error_in_last_digit": float(worst)}


@dataclass(frozen=True)
class Case:
    """One row of the study."""

    key: str
    label: str
    form: str
    Ts: float
    rho: float
    paper_variance: Optional[float]
    paper_figure: Optional[str]


CASES = (
    Case("continuous_Ts0.5", "continuous-time LQG/LTR tuned by the delta model, ρ = 0.001", "continuous", 0.5, 1e-3,
         0.2090, "Fig. 1"),
    Case("continuous_Ts0.2", "continuous-time LQG/LTR tuned by the delta model, ρ = 0.001", "continuous", 0.2, 1e-3,
         0.6051, "Fig. 2"),
    Case("delta_Ts0.5", "delta model, cheap-control LTR (24)", "delta", 0.5, 0.0, 0.2956, "Fig. 3"),
    Case("delta_Ts0.2", "delta model, cheap-control LTR (24)", "delta", 0.2, 0.0, 0.5584, "Fig. 4"),
    Case("shift_Ts0.5", "shift model, cheap-control LTR (12)", "shift", 0.5, 0.0, None, None),
    Case("shift_Ts0.2", "shift model, cheap-control LTR (12)", "shift", 0.2, 0.0, None, None),
)

#: The choices the paper leaves open (``docs/conventions.md``), as simulate() arguments:
#: the loop's own defaults (:class:`lqgltr.LoopConfig`), named here so the report can list them.
DEFAULT_CHOICES = {k: getattr(DEFAULTS, k) for k in ("theta0", "P0", "warmup", "excitation", "continuous_impl",
                                                      "nmp_rho")}
#: The paper's laws (12)/(24) cancel every stable zero of the estimate: the unit disc, not
#: the loop's default ``ringing_limit`` (row "ringing zeros kept" of the sensitivity table).
DEFAULT_CHOICES["ringing_limit"] = 1.0

#: The sensitivity row of the predictor-based controller (16), summarised in full in
#: ``results.json`` (``row["predictor"]``) and in the discussion.
PREDICTOR = "predictor (16)"

#: Variations for the sensitivity table: (name, description, overrides, window).
SENSITIVITY: tuple[tuple[str, str, dict[str, Any], tuple[int, int]], ...] = (
    ("default", "θ̂0 = 0, P0 = 100, 10 probing samples, window 101-300", {}, WINDOW),
    ("window 201-300", "variance over t = 201…300", {}, (201, 300)),
    ("window 51-300", "variance over t = 51…300", {}, (51, 300)),
    ("P0 = 10", "initial covariance 10 I", {"P0": 10.0}, WINDOW),
    ("P0 = 1000", "initial covariance 1000 I", {"P0": 1000.0}, WINDOW),
    ("warm-up 3", "3 probing samples", {"warmup": 3}, WINDOW),
    ("warm-up 30", "30 probing samples", {"warmup": 30}, WINDOW),
    ("probe std 0.3", "probing input N(0, 0.3²)", {"excitation": 0.3}, WINDOW),
    ("continuous: strict ZOH", "u[t] = Kc x̂[t] (one more sample of delay)", {"continuous_impl": "zoh"}, WINDOW),
    ("unstable zero: hold", "estimated zero outside the unit circle: hold the last design instead of "
     "the ρ = 1e-4 LQ fallback", {"nmp_rho": 0.0}, WINDOW),
    ("ringing zeros kept", f"a stable estimated zero outside the disc with diameter "
     f"[-{DEFAULTS.ringing_limit:g}, 1] is not cancelled (the loop's default ringing_limit; the ρ = 1e-4 LQ "
     f"design instead)", {"ringing_limit": DEFAULTS.ringing_limit}, WINDOW),
    (PREDICTOR, "u[t] = Kc x̂[t|t-1], the predictor-based controller (16) instead of the filter-based "
     "(11)/(20); shift and delta only", {"controller": "predictor"}, WINDOW),
)


def _summary(x: np.ndarray) -> tuple[float, float]:
    q1, med, q3 = np.percentile(x, [25, 50, 75])
    return float(med), float(q3 - q1)


def _applies(overrides: dict, case: Case) -> bool:
    """Whether a sensitivity variation applies to a case: the continuous compensator's
    options to the continuous formulation only, the predictor law and the zeros cheap
    control cancels (``ringing_limit``) to shift and delta."""
    if "continuous_impl" in overrides:
        return case.form == "continuous"
    if "controller" in overrides or "ringing_limit" in overrides:
        return case.form != "continuous"
    return True


def _mc_summary(mc: MonteCarloResult, paper_variance: Optional[float]) -> dict:
    """Median, IQR, 95th percentile, share of seeds at or above the paper's value."""
    vm, vi = _summary(mc.var)
    return dict(var_median=vm, var_iqr=vi, var_p95=float(np.percentile(mc.var, 95)),
                ms_u_median=_summary(mc.ms_u)[0], frac_diverged=float(np.mean(mc.diverged)),
                frac_var_at_least_paper=(None if paper_variance is None
                                         else float(np.mean(mc.var >= paper_variance))),
                seeds=int(mc.var.size), safeguards=mc.safeguards)


def _run_case(case: Case, seeds: list[int], overrides: dict, window: tuple[int, int],
              threads: Optional[int] = None) -> MonteCarloResult:
    kw = dict(DEFAULT_CHOICES)
    kw.update(overrides)
    return monte_carlo(paper_plant(case.Ts), seeds=seeds, window=window, N=N_SAMPLES, form=case.form,
                       order=2, rho=case.rho, threads=threads, **kw)


def _realisation(case: Case, seed: int, **overrides: Any) -> SimulationResult:
    """The plotted run; a diverged one is shown up to where it stopped."""
    kw = dict(DEFAULT_CHOICES)
    kw.update(overrides)
    try:
        return simulate(paper_plant(case.Ts), form=case.form, N=N_SAMPLES, order=2, rho=case.rho, seed=seed,
                        window=WINDOW, **kw)
    except DivergenceError as exc:
        return exc.result


# ------------------------------------------------------------------ figures

def _figure_dpi(dpi: Any) -> float:
    """``dpi`` checked as the figure functions of :mod:`lqgltr.plots` check it: a finite
    number in ``0 < dpi <= MAX_DPI`` (before any run)."""
    from ._validate import _positive_scalar
    from .errors import InvalidParameterError
    from .plots import MAX_DPI

    dpi = _positive_scalar("dpi", dpi)
    if dpi > MAX_DPI:
        raise InvalidParameterError(f"dpi must be at most {MAX_DPI}, got {dpi:g}")
    return dpi


def _note_beyond(ax: Any, values: np.ndarray, lim: float, what: tuple[str, str]) -> None:
    """Say on the axes how many samples lie beyond ``±lim`` (not shown) and their range;
    ``what`` names one and several of them."""
    v = np.asarray(values, dtype=float)
    fin = v[np.isfinite(v)]
    n = int(np.sum(np.abs(fin) > lim))
    if n:
        ax.text(0.01, 0.97, f"{n} {what[n > 1]} beyond ±{lim:.3g} not shown (range {fin.min():.3g} … {fin.max():.3g})",
                transform=ax.transAxes, va="top", ha="left", fontsize=8.5,
                bbox=dict(boxstyle="round", fc="white", ec="0.7", alpha=0.9))


def _symmetric_limit(ax: Any, v: np.ndarray, q: float, what: tuple[str, str]) -> None:
    """y-limits ``±1.3 × (q-th percentile of |v|)``, with a note on the samples beyond."""
    lim = np.percentile(np.abs(v), q) * 1.3 if v.size else 0
    if np.isfinite(lim) and lim > 0:
        ax.set_ylim(-lim, lim)
        _note_beyond(ax, v, lim, what)


def _plot_case(case: Case, r: Any, path: str, dpi: float = 110) -> None:
    """Write :func:`_case_figure` to ``path``."""
    _case_figure(case, r).savefig(path, dpi=dpi)


def _case_figure(case: Case, r: Any) -> Any:
    """The figure of one case's plotted run: ``y``, ``u`` (a staircase: it is held over each
    sample) and the estimates; ``r`` has ``t``, ``y``, ``u``, ``theta`` and ``var`` (a
    :class:`~lqgltr.SimulationResult` or a dict)."""
    from matplotlib.figure import Figure

    get = (lambda k: r[k]) if isinstance(r, dict) else (lambda k: getattr(r, k))
    y, u, theta = np.asarray(get("y")), np.asarray(get("u")), np.asarray(get("theta"))
    t = np.asarray(get("t")) * case.Ts
    # fixed margins (a fixed size and fixed labels): no layout engine, whose extra drawing
    # pass would cost a third of the figure's time
    fig = Figure(figsize=(8, 8))
    fig.subplots_adjust(left=0.1, right=0.975, top=0.925, bottom=0.065, hspace=0.1)
    ax1, ax_u, ax2 = fig.subplots(3, 1, sharex=True, gridspec_kw={"height_ratios": [1.2, 0.8, 1.2]})
    w0, w1 = WINDOW[0] * case.Ts, WINDOW[1] * case.Ts
    for ax in (ax1, ax_u):
        ax.axvspan(w0, w1, color="0.93", zorder=0)
    ax1.plot(t, y, lw=0.9, color="C0", label="output y")
    ax1.plot([], [], color="0.85", lw=6, label=f"variance window t = {WINDOW[0]}…{WINDOW[1]}")
    ax_u.step(t, u, where="post", lw=0.7, color="C1", label="control u (held over each sample)")
    for ax, v, what in ((ax1, y, ("sample of y", "samples of y")), (ax_u, u, ("sample of u", "samples of u"))):
        _symmetric_limit(ax, v, 99.5, what)
        ax.grid(alpha=0.3)
        ax.legend(loc="upper right", fontsize=8.5, ncol=2)
    ax1.set_ylabel("y")
    ax_u.set_ylabel("u")
    fig_ref = f" (paper {case.paper_figure})" if case.paper_figure else ""
    ax1.set_title(f"{case.label}, Ts = {case.Ts} s{fig_ref}\n"
                  f"seed 0: var(y, t = {WINDOW[0]}…{WINDOW[1]}) = {float(get('var')):.4f}", fontsize=10)
    names = (["α1", "α2", "β1", "β2"] if case.form != "shift" else ["a1", "a2", "b1", "b2"])
    for j, nm in enumerate(names):
        ax2.plot(t, theta[:, j], lw=1.0, label=nm)
    _symmetric_limit(ax2, theta, 99, ("estimate", "estimates"))
    ax2.set_ylabel("estimates, " + ("delta model (42)" if case.form != "shift" else "shift model (37)"))
    ax2.set_xlabel("time t·Ts [s]")
    ax2.legend(loc="upper right", fontsize=8.5, ncol=4)
    ax2.grid(alpha=0.3)
    return fig


#: Variances below this are drawn at it in the distribution figure (its axis is logarithmic).
_VAR_FLOOR = 1e-3


def _plot_distributions(rows: list[dict], variances: dict, path: str, dpi: float = 110) -> None:
    """Write :func:`_distribution_figure` to ``path``."""
    _distribution_figure(rows, variances).savefig(path, dpi=dpi)


def _distribution_figure(rows: list[dict], variances: dict) -> Any:
    """Box plot of each case's variances over the seeds (``variances``: key → array), with
    every seed beyond the whiskers drawn as a point and the diverged runs counted."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(9, 4.5))
    fig.subplots_adjust(left=0.08, right=0.985, top=0.885, bottom=0.14)
    ax = fig.subplots()
    data, ticks, floored = [], [], 0
    for r in rows:
        v = np.asarray(variances[r["key"]], dtype=float)
        fin = v[np.isfinite(v)]
        floored += int(np.sum(fin < _VAR_FLOOR))
        data.append(np.maximum(fin, _VAR_FLOOR))
        div = v.size - fin.size
        ticks.append(f"{r['form']}\nTs = {r['Ts']}" + (f"\n{div} diverged" if div else ""))
    ax.boxplot(data, whis=(5, 95), showfliers=True,
               flierprops=dict(marker="o", ms=2.5, mfc="0.3", mec="none", alpha=0.7))
    ax.set_xticks(range(1, len(rows) + 1), ticks, fontsize=9)
    for i, r in enumerate(rows, start=1):
        if r["paper_variance"] is not None:
            ax.plot(i, r["paper_variance"], "r*", ms=12, label="paper" if i == 1 else None)
    ax.axhline(SIGMA2, color="0.5", ls="--", lw=0.8, label="σe² = 0.1")
    ax.set_yscale("log")
    ax.set_ylabel(f"variance of y, t = {WINDOW[0]}…{WINDOW[1]}")
    n = len(np.asarray(variances[rows[0]["key"]]))
    floor_note = f"; {floored} below {_VAR_FLOOR:g} drawn at it" if floored else ""
    ax.set_title(f"Distribution over {n} seeds\nbox: quartiles, whiskers: 5th-95th percentile, "
                 f"points: every seed beyond{floor_note}", fontsize=10)
    ax.legend(fontsize=9)
    ax.grid(alpha=0.3, which="both")
    return fig


#: Largest ``figure_workers`` accepted by :func:`reproduce`.
MAX_FIGURE_WORKERS = 64


class _FigureDrawer:
    """Draws the figures of :func:`reproduce` beside its runs: in ``workers`` spawned
    processes (spawned, not forked: the parent holds the Rust thread pool), or in this
    process, one after the other, when ``workers`` is 0.

    The workers ignore Ctrl-C (SIGINT): the parent alone is interrupted, and when it
    drops the drawer the figures not yet started are cancelled (:meth:`__del__`), so an
    interrupted run ends at once, without a traceback from each worker."""

    def __init__(self, workers: int) -> None:
        self._pool: Any = None
        self._futures: list = []
        if workers > 0:
            import multiprocessing
            from concurrent.futures import ProcessPoolExecutor

            self._pool = ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn"))

    def submit(self, fn: Callable[..., Any], *args: Any, **kwargs: Any) -> None:
        if self._pool is None:
            fn(*args, **kwargs)
            return
        import signal
        import threading

        # a worker is started by the first submissions: it inherits SIGINT ignored (only
        # the main thread may change a signal's handler)
        main = threading.current_thread() is threading.main_thread()
        previous = signal.signal(signal.SIGINT, signal.SIG_IGN) if main else None
        try:
            self._futures.append(self._pool.submit(fn, *args, **kwargs))
        finally:
            if main:
                signal.signal(signal.SIGINT, previous)

    def wait(self) -> None:
        """Wait for every figure; a figure's exception is raised here."""
        for f in self._futures:
            f.result()

    def close(self, wait: bool = True) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=wait, cancel_futures=True)
            self._pool = None

    def __del__(self) -> None:
        self.close(wait=False)


# ------------------------------------------------------------------ report

def _fmt(x: Optional[float], nd: int = 4) -> str:
    if x is None:
        return "—"
    if not np.isfinite(x):
        return "∞"
    if abs(x) >= 1e4:
        return f"{x:.3g}"
    return f"{x:.{nd}f}"


def format_table(rows: list[dict]) -> str:
    """The results table (Markdown), paper's numbers beside ours."""
    head = ("| case | form | Ts | paper (figure) | var median | var IQR | ms median | ms IQR | seed-0 var |\n"
            "|---|---|---|---|---|---|---|---|---|\n")
    lines = []
    for r in rows:
        paper = "—" if r["paper_variance"] is None else f"{r['paper_variance']:.4f} ({r['paper_figure']})"
        lines.append(
            f"| {r['label']} | {r['form']} | {r['Ts']} | {paper} | {_fmt(r['var_median'])} | {_fmt(r['var_iqr'])} "
            f"| {_fmt(r['ms_median'])} | {_fmt(r['ms_iqr'])} | {_fmt(r['realisation_var'])} |"
        )
    return head + "\n".join(lines) + "\n"


def reproduce(
    out: str = "lqgltr-report",
    seeds: int = 200,
    *,
    sensitivity: bool = True,
    sensitivity_seeds: Optional[int] = None,
    ltr_figures: bool = True,
    progress: bool = True,
    threads: Optional[int] = None,
    dpi: float = 110,
    figure_workers: Optional[int] = None,
    echo: Callable[[str], None] = print,
    fast_sampling: bool = True,
    fast_sampling_seeds: int = 8,
    robustness: bool = True,
    robustness_seeds: int = 4,
) -> list[dict]:
    """Run the paper's study and write ``out/results.json``, ``out/report.md`` and figures.

    Parameters
    ----------
    out : str
        Output directory (created).
    seeds : int
        Monte Carlo seeds per case (``0 … seeds-1``); seed 0 is the plotted realisation.
    sensitivity : bool
        Also run the sensitivity table (the choices the paper leaves open).
    sensitivity_seeds : int, optional
        Seeds per sensitivity run (default ``seeds``).
    ltr_figures : bool
        Also draw the LTR pictures (singular values of Φ and G·K).
    progress : bool
        Show a progress bar (tqdm) on stderr.
    threads : int, optional
        Monte Carlo threads (default: all cores).
    dpi : float
        Resolution of every figure written (the cases, the distribution, the LTR
        pictures), ``0 < dpi <= lqgltr.plots.MAX_DPI``.
    figure_workers : int, optional
        Worker processes that draw the figures while the Monte Carlo runs go on (default:
        one core fewer than the machine has, at least 1 and at most 4: each worker costs
        an interpreter start, and on two cores a second one competes with the runs);
        ``0`` draws them in this process after each run.
        The workers are spawned, so a script that calls :func:`reproduce` needs the usual
        ``if __name__ == "__main__":`` guard of ``multiprocessing`` (the command line
        and Jupyter need nothing); with ``0`` it does not.
    fast_sampling : bool
        Also run the fast-sampling study (:func:`lqgltr.fast_sampling.study`: the paper's
        plant with a physical noise model at ``Ts = 0.5 … 0.001`` in the three
        formulations) and write its section of the report, ``fast_sampling.csv`` and
        ``fast_sampling.png``.
    fast_sampling_seeds : int
        Seeds per rate and formulation of that study.
    robustness : bool
        Also read the six cases for robustness: the disk margin of the frozen loop over
        time with the true plant and with the model, beside the margins of the Kalman
        filter loops LTR recovers (``docs/robustness.md``); a section of the report,
        ``robustness.png`` and ``row["robustness"]`` in ``results.json``.
    robustness_seeds : int
        Runs per case of that section (each computes the margins of 30 frozen loops).

    Returns
    -------
    list of dict
        The entries of ``results.json``.
    """
    from tqdm.auto import tqdm

    from ._validate import _MAX_SEEDS, _index
    from .adaptive import MAX_THREADS
    from .errors import InvalidParameterError

    # checked before any work: integers in range (a count beyond one Monte Carlo call, or
    # threads beyond the core's, would otherwise fail after the first cases ran)
    seeds = _index("seeds", seeds)
    sensitivity_seeds = None if sensitivity_seeds is None else _index("sensitivity_seeds", sensitivity_seeds)
    fast_sampling_seeds = _index("fast_sampling_seeds", fast_sampling_seeds)
    robustness_seeds = _index("robustness_seeds", robustness_seeds)
    for name, v in (("seeds", seeds), ("sensitivity_seeds", sensitivity_seeds),
                    ("fast_sampling_seeds", fast_sampling_seeds), ("robustness_seeds", robustness_seeds)):
        if v is not None and not 1 <= v <= _MAX_SEEDS:
            raise InvalidParameterError(f"{name} must be between 1 and {_MAX_SEEDS}, got {v}")
    if threads is not None:
        threads = _index("threads", threads)
        if not 1 <= threads <= MAX_THREADS:
            raise InvalidParameterError(f"threads must be between 1 and {MAX_THREADS}, got {threads}")
    dpi = _figure_dpi(dpi)
    if figure_workers is None:
        figure_workers = max(1, min(4, (os.cpu_count() or 1) - 1))
    figure_workers = _index("figure_workers", figure_workers)
    if not 0 <= figure_workers <= MAX_FIGURE_WORKERS:
        raise InvalidParameterError(f"figure_workers must be between 0 and {MAX_FIGURE_WORKERS}, got {figure_workers}")
    os.makedirs(out, exist_ok=True)
    t_start = time.perf_counter()
    seed_list = list(range(seeds))
    sens_seeds = list(range(int(sensitivity_seeds or seeds)))
    # the bar counts Monte Carlo runs (seeds), all of them: the cases, the sensitivity
    # variations that apply, and the default row again when it has seeds of its own
    n_runs = len(seed_list) * len(CASES)
    if sensitivity:
        n_runs += len(sens_seeds) * sum(_applies(overrides, case) for name, _, overrides, _ in SENSITIVITY
                                        if name != "default" for case in CASES)
        n_runs += len(sens_seeds) * len(CASES) * (len(sens_seeds) != seeds)
    if fast_sampling:
        from . import fast_sampling as fs

        n_runs += fast_sampling_seeds * len(fs.RATES) * len(fs.FORMS)
    if robustness:
        n_runs += robustness_seeds * len(CASES)
    bar = tqdm(total=n_runs, desc="lqgltr reproduce", unit="run", unit_scale=True, disable=not progress)

    from . import plots

    # the figures are drawn by worker processes while the runs go on: the LTR pictures
    # (independent of the runs) first, each case's figure once its run is done
    drawer = _FigureDrawer(figure_workers)
    ltr_files: list[str] = []
    if ltr_figures:
        for name in plots.LTR_FIGURES:
            drawer.submit(plots.write_ltr_figure, name, out, dpi=dpi)
            ltr_files.append(f"ltr_{name}.png")

    eq41 = check_eq41()
    rows: list[dict] = []
    mcs: dict = {}
    figures: dict = {}
    for case in CASES:
        bar.set_postfix_str(case.key)
        mc = _run_case(case, seed_list, {}, WINDOW, threads)
        real = _realisation(case, 0)
        fig = f"case_{case.key}.png"
        drawer.submit(_plot_case, case, dict(t=real.t, y=real.y, u=real.u, theta=real.theta, var=float(real.var)),
                      os.path.join(out, fig), dpi)
        figures[case.key] = fig
        vm, vi = _summary(mc.var)
        mm, mi = _summary(mc.ms)
        rows.append(dict(
            key=case.key, label=case.label, form=case.form, Ts=case.Ts, rho=case.rho,
            paper_variance=case.paper_variance, paper_figure=case.paper_figure,
            var_median=vm, var_iqr=vi, ms_median=mm, ms_iqr=mi,
            realisation_var=float(real.var), realisation_ms=float(real.ms),
            var_mean=float(np.mean(mc.var)), var_p95=float(np.percentile(mc.var, 95)),
            ms_u_median=_summary(mc.ms_u)[0],
            frac_var_above_1=float(np.mean(mc.var > 1.0)), frac_diverged=float(np.mean(mc.diverged)),
            frac_var_at_least_paper=(None if case.paper_variance is None
                                     else float(np.mean(mc.var >= case.paper_variance))),
            seeds=seeds, window=list(WINDOW), N=N_SAMPLES, safeguards=mc.safeguards,
            realisation_final_theta=[float(v) for v in real.theta_final],
            realisation_control_gain=[float(v) for v in real.control_gain],
            realisation_filter_gain=[float(v) for v in real.filter_gain],
            figure=fig,
        ))
        mcs[case.key] = mc
        bar.update(len(seed_list))

    sens: list[dict] = []
    if sensitivity:
        by_key = {r["key"]: r for r in rows}
        for name, desc, overrides, window in SENSITIVITY:
            row: dict[str, Any] = dict(name=name, description=desc)
            for case in CASES:
                if name == "default":
                    if len(sens_seeds) == seeds:
                        row[case.key] = _summary(mcs[case.key].var)[0]
                    else:
                        bar.set_postfix_str(f"{name}: {case.key}")
                        row[case.key] = _summary(_run_case(case, sens_seeds, {}, WINDOW, threads).var)[0]
                        bar.update(len(sens_seeds))
                    continue
                if not _applies(overrides, case):
                    row[case.key] = None
                    continue
                bar.set_postfix_str(f"{name}: {case.key}")
                mc = _run_case(case, sens_seeds, overrides, window, threads)
                row[case.key] = _summary(mc.var)[0]
                if name == PREDICTOR:
                    summ = _mc_summary(mc, case.paper_variance)
                    real = _realisation(case, 0, controller="predictor")
                    summ.update(realisation_var=float(real.var),
                                realisation_final_theta=[float(v) for v in real.theta_final])
                    by_key[case.key]["predictor"] = summ
                bar.update(len(sens_seeds))
            sens.append(row)

    fast_text = None
    if fast_sampling:
        bar.set_postfix_str("fast sampling")
        fast = fs.study(seeds=fast_sampling_seeds, threads=threads, progress=False,
                        on_run=lambda: bar.update(fast_sampling_seeds))
        fast.to_csv(os.path.join(out, "fast_sampling.csv"), index=False)
        drawer.submit(fs.write_figure, fast, os.path.join(out, "fast_sampling.png"), dpi)
        fast_text = fs.report_section(fast, seeds=fast_sampling_seeds)

    robust_text = None
    if robustness:
        from . import _paper_robustness as pr

        bar.set_postfix_str("robustness")
        setup = pr.Setup(paper_plant, N_SAMPLES, WINDOW, DEFAULT_CHOICES)
        robust, frames = pr.study(CASES, robustness_seeds, setup, on_run=lambda: bar.update(1))
        for row, summ in zip(rows, robust):
            row["robustness"] = summ
        drawer.submit(pr.write_figure, frames, CASES, paper_plant, os.path.join(out, "robustness.png"), dpi)
        robust_text = pr.report_section(robust)

    # every run is done and counted; the bar, full, names the figures still being drawn
    bar.set_postfix_str("figures")
    drawer.submit(_plot_distributions, rows, {k: mc.var for k, mc in mcs.items()},
                  os.path.join(out, "variance_distribution.png"), dpi)
    drawer.wait()
    drawer.close()
    bar.set_postfix_str("done")
    bar.close()
    elapsed = time.perf_counter() - t_start

    with open(os.path.join(out, "results.json"), "w", encoding="utf-8") as f:
        json.dump(rows, f, indent=2)
    table = format_table(rows)
    with open(os.path.join(out, "report.md"), "w", encoding="utf-8") as f:
        f.write(_report(rows, sens, eq41, ltr_files, seeds, len(sens_seeds), elapsed, fast_text, robust_text))
    echo(table)
    echo(f"eq. (41) check at Ts = 0.5: {'matches' if eq41['ok'] else 'DOES NOT match'} the printed digits")
    echo(f"wrote {os.path.join(out, 'report.md')}, results.json and {len(figures) + 1 + len(ltr_files)} figures "
         f"in {elapsed:.1f} s")
    return rows


def _report(rows: list, sens: list, eq41: Any, ltr_files: Any, seeds: Any, sens_seeds: Any, elapsed: Any,
            fast_sampling: Optional[str] = None, robustness: Optional[str] = None) -> str:
    from . import __version__

    lines: list[str] = []
    w = lines.append
    w("# lqgltr — reproduction of the paper's simulation study\n")
    w(f"lqgltr {__version__}, Python {platform.python_version()}, {platform.machine()}; "
      f"{seeds} seeds per case, {elapsed:.1f} s in all.\n")
    w("Plant: `G(s) = (s+5)/((s+1)(s+2)(s+3))` sampled by ZOH, a 3rd-order ARX plant with "
      "`σe² = 0.1`; model: 2nd-order ARX estimated by RLS; certainty-equivalence adaptive "
      "LQG/LTR, `t = 1…300` (paper section 7).\n")
    w("## Eq. (41)\n")
    w(f"ZOH at `Ts = 0.5` computed here: `b = ({', '.join(f'{v:.6g}' for v in eq41['b'])})`, "
      f"`a = ({', '.join(f'{v:.6g}' for v in eq41['a'])})`; the paper prints "
      f"`b = (0.097714, 0.06925, -0.005945)`, `a = (-1.19754, 0.44055, -0.04979)`. "
      f"{'Every coefficient rounds to the printed value' if eq41['ok'] else 'MISMATCH'} "
      f"(largest error {eq41['max_error_in_last_digit']:.2f} units of the last printed digit).\n")
    w("## Results\n")
    w(f"Variance of `y` over `t = {WINDOW[0]}…{WINDOW[1]}` and mean square of `y` over `t = 1…300`, "
      f"median and interquartile range over seeds 0…{seeds - 1}; `seed-0 var` is the plotted realisation.\n")
    w(format_table(rows))
    w("![variance distribution](variance_distribution.png)\n")
    w("## Figures\n")
    for r in rows:
        ref = f" — the paper's {r['paper_figure']}" if r["paper_figure"] else " — not in the paper"
        w(f"### {r['label']}, Ts = {r['Ts']}{ref}\n")
        w(f"Output (top), control (middle) and the parameter estimates (bottom) for seed 0; the shaded band is "
          f"the variance window. Safeguards over all seeds: {r['safeguards']}.\n")
        w(f"![{r['key']}]({r['figure']})\n")
    if ltr_files:
        w("### LTR pictures\n")
        w("Singular values of the target loop Φ and of the achieved loop G·K (see `lqgltr ltr` and docs/ltr.md).\n")
        for f in ltr_files:
            w(f"![{f}]({f})\n")
    w("## Choices the paper leaves open\n")
    w("- **Initial estimate** `θ̂0 = 0` and **`P0 = 100 I`**; forgetting factor 1 (standard RLS).\n"
      "- **First samples:** with `θ̂0 = 0` the gain `b̂1` is zero, so the first 10 samples are driven by a "
      "probing input `u ~ N(0, 1)` (seeded with the run) before the controller is switched on; without "
      "excitation `b̂` could never leave zero.\n"
      "- **Variance window** `t = 101…300` (the paper says \"in steady state\"); the mean square over the whole "
      "run is reported as well, since the transient dominates some runs.\n"
      "- **Seeds:** the paper shows one realisation; we report the median and IQR over seeds and the "
      "seed-0 realisation.\n"
      "- **Continuous compensator at the sampling rate:** the CARE (32)-(33) control gain (`Q = CᵀC`, "
      "`R = ρ = 0.001`) and the CARE (35)-(36) filter gain (`LᵀL = k kᵀ`, k the delta model's innovation "
      "gain, `μ = 1`) are computed from the delta model's observer-canonical realisation at every sample; the "
      "compensator `x̂' = (A + B Kc − Kf C) x̂ + Kf y`, `u = Kc x̂` is discretised exactly by ZOH "
      "(`x̂[t+1] = Φ x̂[t] + Γ y[t]`) and its output read after the update, `u[t] = Kc x̂[t+1]` "
      "(`continuous_impl=\"zoh-direct\"`). The strictly proper alternative `u[t] = Kc x̂[t]` adds one sample "
      "of delay (row \"continuous: strict ZOH\" below).\n"
      "- **Safeguards:** a design with `|b̂1| < 1e-4` is refused and the last good design held. When "
      "(for `ρ = 0`) the estimated zero is outside the stability region the cheap-control gain would "
      "cancel it, so that sample's design uses the LQ gain for `ρ = 1e-4` instead, which does not "
      "(row \"unstable zero: hold\" shows what holding the last design does instead). Every stable "
      "estimated zero is cancelled, as (12)/(24) do (`ringing_limit=1`; row \"ringing zeros kept\" keeps "
      "the poorly damped ones near `z = -1`, the loop's default). A continuous design "
      "whose sampled compensator does not stabilise the delta model it was designed from is refused "
      "(`unstable_loop`). Counts are in `results.json`.\n")
    if sens:
        w("## Sensitivity to those choices\n")
        w(f"Median variance over `{sens_seeds}` seeds for each variation (one change at a time from the default).\n")
        keys = [c.key for c in CASES]
        w("| variation | " + " | ".join(keys) + " |")
        w("|---|" + "---|" * len(keys))
        for s in sens:
            w(f"| {s['name']} ({s['description']}) | " + " | ".join(_fmt(s[k]) for k in keys) + " |")
        w("")
    w("## Differences from the paper\n")
    w(_discussion(rows, sens))
    if fast_sampling is not None:
        w("## Fast sampling: the case for δ and the continuous design, measured\n")
        w("The paper's study stops at `Ts = 0.2`; its argument for the δ operator and the continuous "
          "design is fast sampling. Here the same plant runs from `Ts = 0.5` down to `1e-3` "
          "(`lqgltr.fast_sampling`, docs/fast_sampling.md; `fast_sampling.csv`).\n")
        w(fast_sampling)
        w("![fast sampling](fast_sampling.png)\n")
    if robustness is not None:
        w("## Robustness of the adaptive loop: the margins LTR is for\n")
        w(robustness)
    return "\n".join(lines) + "\n"


def _continuous_poles_text(c5: dict, c2: dict) -> str:
    """Where the continuous design of the seed-0 runs puts its poles at the last sample."""
    parts = []
    for r in (c5, c2):
        th = np.asarray(r["realisation_final_theta"])
        n = th.size // 2
        A = np.zeros((n, n))
        A[:, 0] = -th[:n]
        A[: n - 1, 1:] += np.eye(n - 1)
        B = th[n:].reshape(n, 1)
        C = np.zeros((1, n))
        C[0, 0] = 1.0
        ctrl = np.linalg.eigvals(A + B @ np.asarray(r["realisation_control_gain"]).reshape(1, n))
        filt = np.linalg.eigvals(A - np.asarray(r["realisation_filter_gain"]).reshape(n, 1) @ C)
        parts.append(f"at `Ts = {r['Ts']}` the control poles (eig `A + B Kc`) have magnitude up to "
                     f"{np.max(np.abs(ctrl)):.1f} rad/s and the filter poles (eig `A − Kf C`) up to "
                     f"{np.max(np.abs(filt)):.1f} rad/s, against a Nyquist frequency "
                     f"`π/Ts` = {np.pi / r['Ts']:.1f} rad/s")
    return ("For the seed-0 runs' final estimates, " + "; ".join(parts) + ". The filter CARE (35) uses "
            "`LᵀL = k kᵀ`, and for an ARX model the delta innovation gain `k` contains `binom(n, i)/Tsⁱ`, so "
            "the filter gets faster as `Ts` shrinks: a plausible reason why `Ts = 0.2` is the worse case.")


def _predictor_text(by: dict) -> str:
    """The predictor-based reading (16) of the paper's delta-model runs, against the
    paper's variances and the filter-based form, from the numbers of this run."""
    d5, d2 = by["delta_Ts0.5"], by["delta_Ts0.2"]
    if "predictor" not in d5 or "predictor" not in d2:
        return ("**Predictor-based controller (16).** Not run (no sensitivity table): `lqgltr reproduce` "
                "with the sensitivity table compares it with the paper.")
    parts = []
    for r in (d5, d2):
        p, pv = r["predictor"], r["paper_variance"]
        gap_f, gap_p = abs(r["var_median"] - pv), abs(p["var_median"] - pv)
        parts.append(
            f"at `Ts = {r['Ts']}` the median is {p['var_median']:.3f} (IQR {p['var_iqr']:.3f}) against the "
            f"paper's {pv:.4f} and the filter form's {r['var_median']:.3f} (IQR {r['var_iqr']:.3f}): ratio to the "
            f"paper {p['var_median'] / pv:.2f} instead of {r['var_median'] / pv:.2f}, the gap "
            f"{'shrinks' if gap_p < gap_f else 'grows'} from {gap_f:.3f} to {gap_p:.3f}, and "
            f"{100 * p['frac_var_at_least_paper']:.0f} % of the seeds reach the paper's value or more "
            f"(filter form: {100 * r['frac_var_at_least_paper']:.0f} %)")
    closer = all(abs(r["predictor"]["var_median"] - r["paper_variance"]) < abs(r["var_median"] - r["paper_variance"])
                 for r in (d5, d2))
    s5, s2 = by["shift_Ts0.5"].get("predictor"), by["shift_Ts0.2"].get("predictor")
    # the delta model's shift coefficient a1 = Ts α1 - 2 (42), seed 0's final predictor-loop estimate
    a1 = [r["Ts"] * r["predictor"]["realisation_final_theta"][0] - 2.0 for r in (d5, d2)]
    pred = [SIGMA2 * (1.0 + v * v) for v in a1]
    txt = (
        "**Predictor-based controller (16).** Reading the paper's delta-model runs as the predictor-based law "
        "`u[t] = Kc x̂[t|t-1]` (same cheap-control gain (24), applied to the one-step prediction; sensitivity row "
        f"\"{PREDICTOR}\", {d5['predictor']['seeds']} seeds): " + "; ".join(parts) + ". "
        + ("This reading is closer to the paper's variances than the filter form at both sampling periods"
           if closer else "This reading is not closer to the paper's variances at both sampling periods")
        + ". With the cheap-control gain the predictor law does not drive the one-step prediction to zero but "
        "leaves `ŷ[t+1|t] = kp1 ỹ[t]` (`kp1 = −a1` in shift units for an ARX model), so with an exact model "
        "and white innovations `y[t] = e[t] − a1 e[t−1]`, a variance `σe² (1 + a1²)` (tests/test_adaptive.py "
        "checks this identity with known parameters): with the final estimates of the seed-0 predictor runs "
        f"(`a1` = {a1[0]:.3f} and {a1[1]:.3f}) that is {pred[0]:.3f} at `Ts = 0.5` and {pred[1]:.3f} at "
        f"`Ts = 0.2`, against the measured medians {d5['predictor']['var_median']:.3f} and "
        f"{d2['predictor']['var_median']:.3f}. It grows as `Ts` shrinks because `a1 → −2`, as the paper's "
        "numbers do. " + "; ".join(
            f"{'At' if r is d5 else 'at'} `Ts = {r['Ts']}` it accounts for "
            + ("the measured median (within 15 %)" if abs(v / r["predictor"]["var_median"] - 1) <= 0.15
               else f"{100 * v / r['predictor']['var_median']:.0f} % of the measured median (the 2nd-order "
                    "model of the 3rd-order plant is not exact, so the innovations are not white)")
            for r, v in ((d5, pred[0]), (d2, pred[1])))
        + ". (The paper shows that this controller does not recover the target loop, section 3.)"
    )
    if s5 and s2:
        txt += (f" The shift-model predictor loop gives {s5['var_median']:.3f} and {s2['var_median']:.3f}, the "
                "same as the delta model's (the ideal gain is the same).")
    return txt


def _discussion(rows: list, sens: list) -> str:
    """The comparison with the paper, in words, from the numbers of this run."""
    by = {r["key"]: r for r in rows}
    out = []
    for key in ("continuous_Ts0.5", "continuous_Ts0.2", "delta_Ts0.5", "delta_Ts0.2"):
        r = by[key]
        ratio = r["var_median"] / r["paper_variance"]
        out.append(f"- **{r['form']}, Ts = {r['Ts']}**: paper {r['paper_variance']:.4f}, ours "
                   f"{r['var_median']:.4f} (median; IQR {r['var_iqr']:.4f}, 95th percentile {_fmt(r['var_p95'])}, "
                   f"seed 0 {r['realisation_var']:.4f}); ratio {ratio:.2f}; "
                   f"{100 * r['frac_var_at_least_paper']:.0f} % of the seeds reach the paper's value or more.")
    d5, d2 = by["delta_Ts0.5"], by["delta_Ts0.2"]
    c5, c2 = by["continuous_Ts0.5"], by["continuous_Ts0.2"]
    s5, s2 = by["shift_Ts0.5"], by["shift_Ts0.2"]
    sens_delta = [v for row in sens if row["name"] != PREDICTOR
                  for k, v in row.items() if k.startswith("delta_") and isinstance(v, float)]
    out.append("")
    txt = (
        f"**Delta model.** Our delta-model cheap-control loop settles close to the minimum-variance level "
        f"`σe² = 0.1` (medians {d5['var_median']:.3f} and {d2['var_median']:.3f}), whereas the paper reports "
        f"0.2956 and 0.5584. A 2nd-order model fits this plant well (the neglected pole at `s = -3` is fast), "
        f"and once RLS has converged the cheap-control law (24) makes the output close to the one-step "
        f"prediction error, so a variance near 0.1 is what the equations predict."
    )
    if sens_delta:
        txt += (f" None of the interpretation choices of the filter-based loop we varied brings the median near "
                f"the paper's values (delta-model medians in those rows of the sensitivity table range from "
                f"{min(sens_delta):.3f} to {max(sens_delta):.3f}); reading the controller as the "
                f"predictor-based one does (below).")
    txt += (" The paper's numbers come from single realisations whose initial estimates, `P0`, start-up "
            "and variance window it does not state; we cannot tell which of these, or a difference in the "
            "controller's implementation, explains the gap.")
    txt += (f" The price of the low output variance is the control effort: the median mean square of `u` is "
            f"{d5['ms_u_median']:.3g} at `Ts = 0.5` and {d2['ms_u_median']:.3g} at `Ts = 0.2` (the cheap-control "
            f"law inverts the estimated zero, which the faster sampling moves towards −1, so `u` rings near the "
            f"Nyquist frequency; see the figures), against {c5['ms_u_median']:.3g} and {c2['ms_u_median']:.3g} "
            f"for the continuous design.")
    out.append(txt)
    out.append("")
    order_ok = c2["var_median"] > c5["var_median"]
    better = c5["var_median"] < d5["var_median"] and c2["var_median"] < d2["var_median"]
    out.append(
        f"**Continuous-time design.** It gives {c5['var_median']:.3f} at `Ts = 0.5` and {c2['var_median']:.3f} "
        f"at `Ts = 0.2`. "
        + ("Like the paper's, it is worse at the smaller sampling period. " if order_ok else
           "Unlike the paper's, it is not worse at the smaller sampling period. ")
        + ("Like the paper, it beats the delta design at both sampling periods." if better else
           "Unlike the paper, it does not beat the delta design here.")
        + " " + _continuous_poles_text(c5, c2)
        + " How the paper ran its continuous compensator at the sampling rate is not stated. The strictly "
        "proper ZOH variant `u[t] = Kc x̂[t]` is far worse (see the sensitivity table)."
    )
    out.append("")
    out.append(_predictor_text(by))
    out.append("")
    out.append(
        f"**Shift model** (not in the paper). Medians {s5['var_median']:.3f} and {s2['var_median']:.3f}, "
        f"against {d5['var_median']:.3f} and {d2['var_median']:.3f} for the delta model. The ideal gain is the same: "
        "eq. (24) is eq. (12) (docs/conventions.md). The two loops differ only in the estimator's parametrisation "
        "and in the numerics of the filter."
    )
    return "\n".join(out) + "\n"
