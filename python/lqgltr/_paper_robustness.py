"""The paper's study read for robustness (a section of ``lqgltr reproduce``,
``docs/robustness.md``): the disk margin of the frozen adaptive loop over time in each
of the six cases of section 7, with the true plant and with the estimated model,
beside the margins of the Kalman filter loops ``Φ`` that LTR recovers — the one of the
estimated 2nd-order model and the one of the true 3rd-order plant.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Callable, Optional

import numpy as np

from .errors import DivergenceError
from .lti import DiscreteStateSpace, StateSpace
from .margins import loop_margins

if TYPE_CHECKING:
    import pandas as pd

#: Samples between telemetry rows of each run.
EVERY = 10
#: A loop whose disk margin with the true plant is below this is "fragile" in the table
#: (``α = 0.2`` guarantees the gains 0.82…1.22 and phases ±11.4°).
FRAGILE = 0.2
#: A recovery error below this is exact recovery (rounding).
EXACT = 1e-8


def _filter_loop_alpha(F: np.ndarray, Kp: np.ndarray, Ts: float) -> float:
    """``α`` of the Kalman filter loop ``Φ = H (zI − F)⁻¹ Kp`` (14)/(19), shift units."""
    n, p = Kp.shape
    phi = DiscreteStateSpace(F, Kp, np.eye(p, n), Ts=Ts, form="shift")
    return float(loop_margins(phi).disk_margin[0])


def _continuous_filter_loop_alpha(Fc: np.ndarray, Kf: np.ndarray) -> float:
    """``α`` of the continuous design's filter loop ``Φ = H (sI − Fc)⁻¹ Kf`` (36)."""
    n, p = Kf.shape
    return float(loop_margins(StateSpace(Fc, Kf, np.eye(p, n))).disk_margin[0])


def true_filter_loop_alpha(plant: Any) -> float:
    """``α`` of a plant's own filter loop: its innovation form (38)-(39),
    ``Kp = c − a`` (``−a`` for the paper's ARX plant)."""
    inn = plant.innovation_form()
    return _filter_loop_alpha(inn.F, np.asarray(inn.K, dtype=float).reshape(-1, 1), float(plant.Ts))


@dataclass(frozen=True)
class Setup:
    """What the study's runs share: the plant of each ``Ts``, the run length, the
    variance window (the rows summarised are those from its start) and the loop's choices."""

    plant_of: Callable[[float], Any]
    n: int
    window: tuple[int, int]
    choices: dict


def _run(case: Any, seed: int, setup: Setup) -> Any:
    from .adaptive import simulate

    try:
        return simulate(setup.plant_of(case.Ts), form=case.form, N=setup.n, order=2, rho=case.rho, seed=seed,
                        window=setup.window, telemetry=EVERY, trajectories=False, **setup.choices)
    except DivergenceError as exc:
        return exc.result


def case_frame(case: Any, seed: int, setup: Setup) -> pd.DataFrame:
    """The telemetry of one run of ``case`` with the target column ``target_disk_margin``
    (the filter loop of the design's model; for the continuous formulation the
    continuous design's ``H (sI − Fc)⁻¹ Kf`` (36))."""
    from .telemetry import telemetry_frame

    r = _run(case, seed, setup)
    raw = r._telemetry
    tel = telemetry_frame(raw, r._plant, case.Ts, progress=False)  # the study's own bar counts runs

    def target(k: int) -> float:
        if not raw["has_design"][k]:
            return np.nan
        if case.form == "continuous":  # NaN for the fallback design, which has no continuous Φ
            return np.nan if raw["fallback"][k] else _continuous_filter_loop_alpha(raw["Fc"][k], raw["Kf"][k])
        return _filter_loop_alpha(raw["F"][k], raw["Kp"][k], case.Ts)

    return tel.assign(target_disk_margin=np.asarray([target(k) for k in range(len(raw["t"]))], dtype=float))


def study(cases: Any, seeds: int, setup: Setup,
          on_run: Optional[Callable[[], None]] = None) -> tuple[list[dict], dict]:
    """Per case: the medians over ``seeds`` runs of the margins in the variance window
    (``t ≥ 101`` in the paper's study) and seed 0's frame for the figure."""
    summary, frames = [], {}
    for case in cases:
        per_seed = []
        for seed in range(seeds):
            f = case_frame(case, seed, setup)
            if seed == 0:
                frames[case.key] = f
            a = f[f["t"] >= setup.window[0]]
            per_seed.append(dict(
                alpha=float(np.nanmedian(a["disk_margin"])) if a["disk_margin"].notna().any() else np.nan,
                alpha_min=float(np.nanmin(a["disk_margin"])) if a["disk_margin"].notna().any() else np.nan,
                alpha_model=float(np.nanmedian(a["model_disk_margin"])) if a["model_disk_margin"].notna().any()
                else np.nan,
                alpha_target=float(np.nanmedian(a["target_disk_margin"])) if a["target_disk_margin"].notna().any()
                else np.nan,
                fragile=float(np.mean(~(a["disk_margin"].fillna(0.0) >= FRAGILE))) if len(a) else np.nan,
                recovery=float(np.nanmax(a["recovery_error"])) if a["recovery_error"].notna().any() else np.nan,
                exact=float(np.mean(a["recovery_error"] < EXACT)) if case.form != "continuous" and len(a) else np.nan,
                # where recovery is exact, the model's loop is its filter loop: the two α agree
                agree=float(np.nanmax(np.abs(ex["model_disk_margin"] - ex["target_disk_margin"])))
                if len(ex := a[a["recovery_error"] < EXACT]) else np.nan,
                rows=len(a)))
            if on_run is not None:
                on_run()
        med = {k: float(np.nanmedian([s[k] for s in per_seed])) if any(np.isfinite(s[k]) for s in per_seed)
               else None for k in ("alpha", "alpha_min", "alpha_model", "alpha_target", "fragile", "recovery", "exact")}
        agree = [s["agree"] for s in per_seed if np.isfinite(s["agree"])]
        med["agree"] = float(max(agree)) if agree else None
        summary.append(dict(key=case.key, label=case.label, form=case.form, Ts=case.Ts, seeds=seeds,
                            alpha_true_filter_loop=true_filter_loop_alpha(setup.plant_of(case.Ts)), **med))
    return summary, frames


def _fmt(v: Optional[float], nd: int = 3) -> str:
    return "—" if v is None or not np.isfinite(v) else f"{v:.{nd}g}"


def report_section(summary: list[dict]) -> str:
    """The report's section: the table and what its numbers say."""
    lines = [
        f"Every {EVERY} samples of each run the design the loop holds is frozen and its disk margin `α` "
        "computed (`simulate(..., telemetry=10)`, `result.telemetry`, docs/robustness.md): with the true "
        "3rd-order plant, and with the 2nd-order model the design came from. Beside them the margins of "
        "the Kalman filter loops `Φ = H(zI − F)⁻¹Kp` (14)/(19) that LTR recovers (for the continuous "
        "design its continuous `Φ = H(sI − Fc)⁻¹Kf` (36)): the model's (the "
        "target of the design) and the true plant's (the target if the model were exact). Medians over "
        f"seeds of the run's median over the variance window (`t ≥ 101`); `min α` the median of each run's "
        f"smallest; `fragile` the share of rows with `α < {FRAGILE}` or an unstable loop with the true "
        "plant; `exact` the share of rows whose model loop recovers `Φ` to rounding (`σ̄(G·K − Φ) < 1e-8`, "
        "shift and delta), `max Δ` the largest recovery error.\n",
        "| case | seeds | α true plant | min α | α model | α of Φ (model) | α of Φ (true plant) | fragile | exact "
        "| max Δ |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for s in summary:
        lines.append(f"| {s['key']} | {s['seeds']} | {_fmt(s['alpha'])} | {_fmt(s['alpha_min'])} | "
                     f"{_fmt(s['alpha_model'])} | {_fmt(s['alpha_target'])} | {_fmt(s['alpha_true_filter_loop'])} | "
                     f"{_fmt(s['fragile'], 2)} | {_fmt(s['exact'], 2)} | {_fmt(s['recovery'], 2)} |")
    lines.append("")
    lines.append(_discussion(summary))
    lines.append("![disk margins over time](robustness.png)\n")
    return "\n".join(lines)


def _discussion(summary: list[dict]) -> str:
    out = []
    cheap = [s for s in summary if s["form"] != "continuous"]
    if cheap:
        shares = ", ".join(f"{s['key']} {_fmt(100 * (s['exact'] or 0.0), 3)} %" for s in cheap)
        agree = max((s["agree"] or 0.0) for s in cheap)
        out.append(f"- **Cheap control recovers its model's filter loop exactly** (section 3): rows with "
                   f"`σ̄(G·K − Φ) < 1e-8` — {shares} — and in them `α model` and `α of Φ (model)` agree to "
                   f"{agree:.1e}. The other rows hold the LQ design of `ρ = 1e-4` that takes cheap control's "
                   "place when the estimated zero is outside the unit circle (`unstable_zero`; accepted then, "
                   "or held since): it does not cancel that zero, and so does not recover `Φ` (`max Δ`; with "
                   "`nmp_rho=0`, no such design, every row is exact).")
        gaps = ", ".join(f"{s['key']} {_fmt(s['alpha'])} against {_fmt(s['alpha_model'])}" for s in cheap)
        out.append(f"- **With the true plant the margins are those of another loop:** {gaps} (true plant "
                   "against model). The 2nd-order model of the 3rd-order plant is not the plant, so the "
                   "recovered loop is the model's `Φ`, and the plant sees the compensator through its own "
                   "dynamics: how far the true loop's `α` is from the model's is what the undermodelling costs in "
                   "robustness.")
        tgt = ", ".join(f"Ts = {s['Ts']}: {_fmt(s['alpha_true_filter_loop'])}" for s in cheap if s["form"] == "delta")
        out.append(f"- **The true plant's own filter loop** has `α` {tgt}: the margins an exact 3rd-order "
                   "model's LTR design would recover.")
    cont = [s for s in summary if s["form"] == "continuous"]
    if cont:
        c = ", ".join(f"Ts = {s['Ts']}: {_fmt(s['alpha'])} (min {_fmt(s['alpha_min'])}, fragile "
                      f"{_fmt(s['fragile'], 2)})" for s in cont)
        t = ", ".join(f"Ts = {s['Ts']}: {_fmt(s['alpha_target'])} (max Δ {_fmt(s['recovery'], 2)})" for s in cont)
        out.append(f"- **The continuous design** (ρ = 0.001, its compensator sampled by ZOH) keeps `α` {c} "
                   f"with the true plant. Its target is the continuous filter loop `H(sI − Fc)⁻¹Kf` (36) of "
                   f"the model read in `s`, with `α` {t}; `max Δ` is the largest `max σ̄(G·K − Φ)` at "
                   "`s = jω` up to `π/Ts`. The LQ design approaches `Φ` only as `ρ → 0` (33): the larger "
                   "`max Δ`, the less the loop's margins are `Φ`'s.")
    return "\n".join(out) + "\n"


def write_figure(frames: dict, cases: Any, plant_of: Callable[[float], Any], path: str, dpi: float = 110) -> None:
    """``α`` over time for seed 0 of each case: true plant, model, the model's ``Φ``, and
    the true plant's ``Φ`` as a line."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(11.0, 6.5), layout="constrained")
    axes = fig.subplots(2, 3, sharey=True).T.ravel()
    for ax, case in zip(axes, cases):
        f = frames[case.key]
        ax.plot(f["time"], f["disk_margin"], lw=1.2, label="true plant")
        ax.plot(f["time"], f["model_disk_margin"], lw=1.0, ls="--", label="model")
        ax.plot(f["time"], f["target_disk_margin"], lw=1.0, ls=":", label="Φ of the model")
        ax.axhline(true_filter_loop_alpha(plant_of(case.Ts)), color="grey", lw=0.8, label="Φ of the true plant")
        ax.set_title(f"{case.key}", fontsize=9)
        ax.set_xlabel("time (s)")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("disk margin α")
    axes[1].set_ylabel("disk margin α")
    axes[-1].legend(fontsize=7, loc="lower right")
    fig.savefig(path, dpi=dpi)
