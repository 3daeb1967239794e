"""Robustness over seeds: the disk margin alone (lqgltr.disk_margin), the per-seed margin
summary of monte_carlo and sweep, their figures, the recovery report as a figure, and
the warnings of AdaptiveController.step.

The references: lqgltr.loop_margins (the full margins), the telemetry rows of
lqgltr.simulate for the same seed, and python-control's closed-loop poles and
disk_margins of the recorded compensator with the plant's transfer function written
out by hand.
"""

import logging
import math
import re

import control
import matplotlib
import numpy as np
import pytest

import lqgltr
from lqgltr import ARMAX
from lqgltr.mimo import MimoARMAX
from lqgltr.paper import paper_plant

matplotlib.use("Agg")

TS = 0.5
MATS = ("F", "G", "A", "B", "C", "D", "Kp")


def _late(result):
    """The telemetry rows after the warm-up that hold a design."""
    tel = result.telemetry
    return tel[(tel["t"] > result.config.warmup) & tel["has_design"]]


def _random_loop(rng, tb):
    """A random plant and compensator of the time base ``tb`` (stable or not)."""
    n, nk = rng.integers(1, 4), rng.integers(1, 3)
    if tb == "continuous":
        G = lqgltr.StateSpace(rng.normal(size=(n, n)) - 1.5 * np.eye(n), rng.normal(size=(n, 1)),
                              rng.normal(size=(1, n)))
        K = lqgltr.StateSpace(rng.normal(size=(nk, nk)) - 2.0 * np.eye(nk), rng.normal(size=(nk, 1)),
                              rng.normal(size=(1, nk)), rng.normal(size=(1, 1)))
        return G, K
    F = 0.6 * rng.normal(size=(n, n)) / math.sqrt(n)
    Ak = 0.5 * rng.normal(size=(nk, nk)) / math.sqrt(nk)
    G = lqgltr.DiscreteStateSpace(F, rng.normal(size=(n, 1)), rng.normal(size=(1, n)), Ts=TS)
    K = lqgltr.DiscreteStateSpace(Ak, rng.normal(size=(nk, 1)), rng.normal(size=(1, nk)),
                                  rng.normal(size=(1, 1)), Ts=TS)
    if tb == "delta":
        G, K = G.to_delta(), K.to_delta()
    return G, K


# ---------------------------------------------------------------- the disk margin alone

@pytest.mark.parametrize("tb", ["shift", "delta", "continuous"])
def test_disk_margin_is_loop_margins_disk_margin_on_random_loops(tb):
    rng = np.random.default_rng({"shift": 1, "delta": 2, "continuous": 3}[tb])
    unstable = 0
    for _ in range(40):
        G, K = _random_loop(rng, tb)
        for at in ("input", "output"):
            m = lqgltr.loop_margins(G, K, at=at)
            a = lqgltr.disk_margin(G, K, at=at)
            assert a == m.disk_margin[0]
            unstable += not m.stable
            assert (a == 0.0) == (not m.stable)
    assert 0 < unstable < 80  # both kinds of loop were drawn


def test_disk_margin_of_a_two_channel_loop_is_the_multiloop_margin():
    # Doyle's spinning satellite with K = I: α = 2/(a + √(a² + 1)) for a = 10
    a = 10.0
    G = lqgltr.StateSpace([[0.0, a], [-a, 0.0]], np.eye(2), [[1.0, a], [-a, 1.0]])
    K = lqgltr.StateSpace(-np.eye(1), np.zeros((1, 2)), np.zeros((2, 1)), np.eye(2))
    alpha = lqgltr.disk_margin(G, K)
    assert alpha == pytest.approx(2.0 / (a + math.sqrt(a * a + 1.0)), rel=1e-6)
    assert alpha == lqgltr.loop_margins(G, K).multiloop_disk_margin


def test_disk_margin_of_an_integrator_loop_is_the_closed_form():
    # L = k/s: S − T = (s − k)/(s + k), |S − T| = 1 on the axis, so α = 2
    G = lqgltr.StateSpace([[0.0]], [[1.0]], [[1.0]])
    for k in (0.5, 2.0, 30.0):
        K = lqgltr.StateSpace([[-1.0]], [[0.0]], [[0.0]], [[k]])
        assert lqgltr.disk_margin(G, K) == pytest.approx(2.0, rel=1e-12)


def test_disk_margin_takes_loop_margins_bad_arguments():
    G = lqgltr.StateSpace([[0.0]], [[1.0]], [[1.0]])
    with pytest.raises(lqgltr.InvalidParameterError):
        lqgltr.disk_margin(G, G, at="middle")
    with pytest.raises(lqgltr.InvalidParameterError):
        lqgltr.disk_margin(G, lqgltr.DiscreteStateSpace([[0.5]], [[1.0]], [[1.0]], Ts=0.1))


# ---------------------------------------------------------------- monte_carlo's summary

@pytest.mark.parametrize("kw", [
    dict(form="shift"), dict(form="delta", forgetting=0.99), dict(form="shift", rho=0.05),
    dict(form="delta", controller="predictor"), dict(form="continuous", rho=1e-2)])
def test_the_summary_per_seed_is_that_of_simulates_telemetry(kw):
    plant = paper_plant(TS)
    seeds = [0, 3, 11]
    mc = lqgltr.monte_carlo(plant, seeds=seeds, N=400, telemetry=25, margin_threshold=0.4, progress=False, **kw)
    assert mc.margin_threshold == 0.4
    for i, s in enumerate(seeds):
        r = lqgltr.simulate(plant, N=400, seed=s, telemetry=25, trajectories=False, **kw)
        assert mc.var[i] == r.var
        late = _late(r)
        assert mc.min_disk_margin[i] == late["disk_margin"].min()
        assert mc.share_below_margin[i] == np.mean(late["disk_margin"].to_numpy() < 0.4)


def test_the_summary_of_a_two_channel_plant_is_the_multiloop_margin():
    A1 = np.array([[[-0.5, 0.1], [0.0, -0.4]]])
    B1 = np.array([[[1.0, 0.2], [0.1, 0.8]]])
    plant = MimoARMAX(A1, B1, Sigma=0.1, Ts=TS)
    mc = lqgltr.monte_carlo(plant, seeds=[1, 2], N=600, order=1, telemetry=50, progress=False)
    for i, s in enumerate((1, 2)):
        late = _late(lqgltr.simulate(plant, N=600, order=1, seed=s, telemetry=50))
        assert mc.min_disk_margin[i] == late["disk_margin"].min() > 0.3
    df = mc.to_pandas()
    assert len(df) == 4 and (df["min_disk_margin"].to_numpy() == np.repeat(mc.min_disk_margin, 2)).all()


def test_the_summary_follows_a_scheduled_plant():
    a = paper_plant(TS)
    sched = lqgltr.PlantSchedule([(0, a), (300, ARMAX(a.a, 3.0 * np.asarray(a.b), sigma2=a.sigma2, Ts=TS))])
    mc = lqgltr.monte_carlo(sched, seeds=[0, 1], N=600, telemetry=20, progress=False)
    for i in range(2):
        late = _late(lqgltr.simulate(sched, N=600, seed=i, telemetry=20))
        assert mc.min_disk_margin[i] == late["disk_margin"].min()


def test_a_zero_minimum_is_a_frozen_loop_that_python_control_finds_unstable():
    """α = 0 at a row exactly when the closed loop of the plant's transfer function and
    the recorded compensator has a pole on or outside the unit circle; the positive
    margins are at most python-control's gridded disk margins and close to them."""
    plant = paper_plant(TS)
    G = control.tf(np.r_[0.0, plant.b], np.r_[1.0, plant.a], TS)
    omega = np.linspace(1e-4, np.pi / TS, 4000)
    seen_zero = seen_positive = 0
    for seed in (0, 2, 4):
        r = lqgltr.simulate(plant, form="delta", N=600, forgetting=0.99, telemetry=20, seed=seed,
                            trajectories=False)
        raw, tel = r._telemetry, r.telemetry
        for k in np.flatnonzero(raw["has_design"] & (raw["t"] > r.config.warmup)):
            Kss = control.ss(raw["A"][k], raw["B"][k], raw["C"][k], raw["D"][k], TS)  # u = C ξ + D y
            cl = control.feedback(control.ss(G), Kss, sign=+1)
            unstable = np.max(np.abs(cl.poles())) >= 1.0
            alpha = tel["disk_margin"][k]
            assert (alpha == 0.0) == unstable, (seed, raw["t"][k])
            if unstable:
                seen_zero += 1
            elif k % 3 == 0:  # python-control's gridded margin is slow: every third row
                dm = control.disk_margins(-Kss * G, omega)[0]
                assert alpha <= dm * (1 + 1e-9) and alpha == pytest.approx(dm, rel=1e-3)
                seen_positive += 1
        mc = lqgltr.monte_carlo(plant, seeds=[seed], form="delta", N=600, forgetting=0.99, telemetry=20,
                                progress=False)
        assert mc.min_disk_margin[0] == _late(r)["disk_margin"].min()
    assert seen_zero > 0 and seen_positive > 0


def test_the_summary_does_not_depend_on_the_threads():
    plant = paper_plant(TS)
    one = lqgltr.monte_carlo(plant, seeds=6, N=300, telemetry=30, threads=1, progress=False)
    two = lqgltr.monte_carlo(plant, seeds=6, N=300, telemetry=30, threads=2, progress=False)
    assert (one.min_disk_margin == two.min_disk_margin).all()
    assert (one.share_below_margin == two.share_below_margin).all()
    plain = lqgltr.monte_carlo(plant, seeds=6, N=300)
    assert (plain.var == one.var).all()  # the scalar engine with telemetry: the same runs
    assert plain.min_disk_margin is None and "min_disk_margin" not in plain.to_pandas()
    assert "min disk margin median" in repr(one) and "min disk margin" not in repr(plain)


def test_a_result_built_by_hand_shows_its_margins_only_with_a_threshold():
    mc = lqgltr.monte_carlo(paper_plant(TS), seeds=2, N=300, telemetry=30, progress=False)
    import dataclasses

    assert "min disk margin" not in repr(dataclasses.replace(mc, margin_threshold=None))
    assert "min disk margin" in repr(mc)


def test_a_run_without_a_design_after_the_warm_up_has_no_summary():
    plant = paper_plant(TS)
    mc = lqgltr.monte_carlo(plant, seeds=2, N=300, warmup=295, telemetry=7, progress=False)  # rows up to t = 294
    assert np.isnan(mc.min_disk_margin).all() and np.isnan(mc.share_below_margin).all()
    assert "no disk margins after the warm-up" in repr(mc)


@pytest.mark.parametrize("kw", [
    dict(telemetry=0), dict(telemetry=-5), dict(telemetry=True), dict(telemetry=2.5), dict(telemetry="10"),
    dict(margin_threshold=0.5), dict(telemetry=10, margin_threshold=0.0), dict(telemetry=10, margin_threshold=-1),
    dict(telemetry=10, margin_threshold=float("nan")), dict(telemetry=10, margin_threshold=float("inf")),
    dict(telemetry=10, margin_threshold="0.5"), dict(telemetry=10, margin_threshold=True)])
def test_bad_margin_arguments_are_typed_errors(kw):
    with pytest.raises(lqgltr.InvalidParameterError):
        lqgltr.monte_carlo(paper_plant(TS), seeds=2, N=100, **kw)


def test_too_many_telemetry_rows_are_refused_before_anything_runs():
    with pytest.raises(lqgltr.InvalidParameterError, match="more than"):
        lqgltr.monte_carlo(paper_plant(TS), seeds=range(100_000), N=10_000, telemetry=1)


def test_hybrid_monte_carlo_telemetry_is_refused():
    sys = lqgltr.StateSpace([[-1.0]], [[1.0]], [[1.0]])
    with pytest.raises(lqgltr.InvalidParameterError, match="monte_carlo runs the sampled designs"):
        lqgltr.monte_carlo(sys, seeds=2, N=100, Ts=0.1, form="continuous", rho=1e-2, continuous_impl="hybrid",
                           telemetry=10)


# ---------------------------------------------------------------- sweep

def test_a_sweep_with_telemetry_has_the_summary_columns(tmp_path):
    grid = [{"form": "shift", "telemetry": 25}, {"form": "delta", "telemetry": 25, "margin_threshold": 0.3},
            {"form": "delta"}]
    df = lqgltr.sweep(paper_plant(TS), grid, seeds=3, N=300, progress=False, out=tmp_path / "s")
    for i, p in enumerate(grid):
        rows = df.iloc[3 * i:3 * i + 3]
        if "telemetry" not in p:
            assert rows["min_disk_margin"].isna().all() and rows["share_below_margin"].isna().all()
            continue
        mc = lqgltr.monte_carlo(paper_plant(TS), seeds=3, N=300, progress=False, **p)
        assert (rows["min_disk_margin"].to_numpy() == mc.min_disk_margin).all()
        assert (rows["share_below_margin"].to_numpy() == mc.share_below_margin).all()
    assert lqgltr.load_sweep(tmp_path / "s").equals(df)
    s = lqgltr.summarize(df, value="min_disk_margin")
    assert list(s["n"]) == [3, 3, 3] and np.isnan(s["median"].iloc[2])
    assert s["median"].iloc[0] == np.median(df["min_disk_margin"].iloc[:3])
    plain = lqgltr.sweep(paper_plant(TS), {"form": ["shift"]}, seeds=2, N=300, progress=False)
    assert "min_disk_margin" not in plain.columns
    # a fixed threshold applies where there is telemetry; the other points have no margins
    mixed = lqgltr.sweep(paper_plant(TS), {"telemetry": [None, 25]}, seeds=2, N=300, margin_threshold=0.3,
                         progress=False)
    assert mixed["min_disk_margin"].iloc[:2].isna().all()
    mc = lqgltr.monte_carlo(paper_plant(TS), seeds=2, N=300, telemetry=25, margin_threshold=0.3, progress=False)
    assert (mixed["share_below_margin"].iloc[2:].to_numpy() == mc.share_below_margin).all()
    s = lqgltr.summarize(mixed, value="min_disk_margin")
    assert np.isnan(s["median"].iloc[0]) and np.isnan(s["iqr"].iloc[0]) and np.isfinite(s["median"].iloc[1])


def test_a_sweep_refuses_bad_telemetry_before_it_runs():
    with pytest.raises(lqgltr.errors.SweepSpecError):
        lqgltr.sweep(paper_plant(TS), {"telemetry": [10, 0]}, seeds=2, N=300, progress=False)
    with pytest.raises(lqgltr.errors.SweepSpecError):
        lqgltr.sweep(paper_plant(TS), {"form": ["shift"]}, seeds=2, N=300, margin_threshold=0.5, progress=False)


# ---------------------------------------------------------------- the figures

def test_the_distribution_figure_of_a_monte_carlo_result_and_of_a_sweep():
    mc = lqgltr.monte_carlo(paper_plant(TS), seeds=6, N=300, telemetry=30, progress=False)
    ax = lqgltr.plots.plot_disk_margins(mc, title="t")
    (line,) = ax.get_lines()[:1]
    x = np.sort(mc.min_disk_margin)
    assert np.allclose(line.get_xdata()[1:], x) and np.allclose(line.get_ydata()[-1], 1.0)
    assert "below 0.5" in ax.get_legend().get_texts()[0].get_text()
    df = lqgltr.sweep(paper_plant(TS), {"form": ["shift", "delta"]}, seeds=4, N=300, telemetry=30, progress=False)
    ax = lqgltr.plots.plot_disk_margins(df, by="form", threshold=0.2)
    texts = [t.get_text() for t in ax.get_legend().get_texts()]
    assert len(texts) == 2 and "shift" in texts[0] and "delta" in texts[1]
    assert all("below 0.2" in t for t in texts)


def test_the_distribution_figure_refuses_what_has_no_margins():
    with pytest.raises(lqgltr.InvalidParameterError, match="telemetry"):
        lqgltr.plots.plot_disk_margins(lqgltr.monte_carlo(paper_plant(TS), seeds=2, N=100))
    mc = lqgltr.monte_carlo(paper_plant(TS), seeds=2, N=300, telemetry=30, progress=False)
    with pytest.raises(lqgltr.InvalidParameterError, match="by"):
        lqgltr.plots.plot_disk_margins(mc, by="form")
    with pytest.raises(lqgltr.InvalidParameterError):
        lqgltr.plots.plot_disk_margins(mc, threshold=-1.0)
    with pytest.raises(lqgltr.InvalidParameterError):
        lqgltr.plots.plot_disk_margins([0.1, 0.2])


def test_the_recovery_report_figure_draws_the_reports_own_curves():
    arx = paper_plant(TS).innovation_form()
    sys = lqgltr.DiscreteStateSpace(arx.F, arx.G, arx.H, Ts=TS)
    report = lqgltr.LQGProblem(sys, rho=1e-3, Sw=np.eye(3), Sv=[[0.1]]).recovery_report()
    rec = report.recovery
    assert np.array_equal(rec.omega, report.omega)
    assert np.max(rec.sv_delta[:, 0]) == report.max_error  # the report's numbers are these curves'
    ax = lqgltr.plots.plot_recovery_report(report, title="report")
    lines = ax.get_lines()
    assert np.allclose(lines[0].get_ydata(), 20 * np.log10(rec.sv_phi[:, 0]))
    text = "\n".join(t.get_text() for t in ax.texts)
    assert f"{report.achieved_margins.disk_margin[0]:.4g}" in text
    assert f"{report.target_margins.disk_margin[0]:.4g}" in text
    with pytest.raises(lqgltr.InvalidParameterError, match="RecoveryReport"):
        lqgltr.plots.plot_recovery_report(rec)
    import dataclasses

    bare = dataclasses.replace(report, recovery=None)  # a report built by hand
    assert "LTR recovery report" in str(bare)
    with pytest.raises(lqgltr.InvalidParameterError, match="recovery=None"):
        lqgltr.plots.plot_recovery_report(bare)


# ---------------------------------------------------------------- the controller's warnings

WARN_EVERY = 1000
LINE = re.compile(r"safeguard (\w+) fired after the warm-up at t = (\d+) \(value [^)]*\)"
                  r"(?:; (\d+) more since its last warning)?")


def _drive(ctl, plant, n, seed):
    """Run ``ctl`` against an ARX plant for ``n`` samples; the firings per kind and sample
    from the change of the safeguard counts after each step."""
    rng = np.random.default_rng(seed)
    a, b = np.asarray(plant.a), np.asarray(plant.b)
    ys, us = np.zeros(a.size), np.zeros(b.size)
    y = 0.0
    before = dict(ctl.safeguards)
    firings = []
    for t in range(1, n + 1):
        u = ctl.step(y)
        now = ctl.safeguards
        for k, v in now.items():
            firings.extend([(k, t)] * (v - before[k]))
        before = dict(now)
        us = np.r_[u, us[:-1]]
        y = float(-a @ ys + b @ us + rng.normal(0.0, math.sqrt(plant.sigma2)))
        ys = np.r_[y, ys[:-1]]
    return firings


def _expected_lines(firings, warmup):
    """The rate limit written out: the first late firing of a kind, then the first one at
    least WARN_EVERY samples after the kind's last line, with the firings in between."""
    last, since, lines = {}, {}, []
    for kind, t in firings:
        if t <= warmup:
            continue
        since[kind] = since.get(kind, 0) + 1
        if kind not in last or t >= last[kind] + WARN_EVERY:
            lines.append((kind, t, since[kind]))
            last[kind], since[kind] = t, 0
    return lines


@pytest.mark.parametrize("form, seed", [("shift", 0), ("delta", 1), ("shift", 5)])
def test_step_warns_of_late_safeguards_at_the_rate_limit(caplog, form, seed):
    plant = paper_plant(TS)
    ctl = lqgltr.AdaptiveController(form=form, Ts=TS, order=2, seed=seed, forgetting=0.98)
    with caplog.at_level(logging.WARNING, logger="lqgltr"):
        firings = _drive(ctl, plant, 4000, seed)
    got = []
    for rec in caplog.records:
        assert rec.name == "lqgltr" and rec.levelno == logging.WARNING
        m = LINE.fullmatch(rec.getMessage())
        assert m, rec.getMessage()
        got.append((m.group(1), int(m.group(2)), 1 + int(m.group(3) or 0)))
    expected = _expected_lines(firings, ctl.config.warmup)
    assert got == expected
    late = [f for f in firings if f[1] > ctl.config.warmup]
    assert expected and len(got) < len(late)  # it fired after the warm-up, and some firings were held back


def test_a_state_restored_before_every_step_keeps_the_rate_limit(caplog):
    """python-control's wrapper (to_control) restores the state before each step: the
    warnings are those of the plain loop."""
    plant = paper_plant(TS)
    lines = []
    for restore in (False, True):
        ctl = lqgltr.AdaptiveController(form="shift", Ts=TS, order=2, seed=0, forgetting=0.98)
        if restore:
            step = ctl.step

            def restoring(y, step=step, ctl=ctl):
                ctl.set_state(ctl.get_state())
                return step(y)

            ctl.step = restoring
        caplog.clear()
        with caplog.at_level(logging.WARNING, logger="lqgltr"):
            _drive(ctl, plant, 3000, 0)
        lines.append([r.getMessage() for r in caplog.records])
    assert lines[0] == lines[1] and len(lines[0]) >= 2


def test_step_is_silent_without_late_firings(caplog):
    plant = paper_plant(TS)
    th = list(plant.a) + list(plant.b)
    ctl = lqgltr.AdaptiveController(form="shift", Ts=TS, order=3, estimate=False, theta0=th, warmup=0)
    with caplog.at_level(logging.WARNING, logger="lqgltr"):
        firings = _drive(ctl, plant, 500, 0)
    assert not firings and not caplog.records


def test_the_warnings_print_nothing_unless_logging_is_configured():
    """In a fresh interpreter (no pytest log capture): the loop fires after the warm-up,
    and nothing reaches stderr, as the package adds only a NullHandler."""
    import subprocess
    import sys

    code = ("import numpy as np, lqgltr\n"
            "from lqgltr.paper import paper_plant\n"
            "P = paper_plant(0.5); a, b = np.asarray(P.a), np.asarray(P.b)\n"
            "ctl = lqgltr.AdaptiveController(form='shift', Ts=0.5, order=2, seed=0, forgetting=0.98)\n"
            "rng = np.random.default_rng(0); ys = np.zeros(3); us = np.zeros(3); y = 0.0\n"
            "for t in range(2000):\n"
            "    us = np.r_[ctl.step(y), us[:-1]]\n"
            "    y = float(-a @ ys + b @ us + rng.normal(0, 0.3)); ys = np.r_[y, ys[:-1]]\n"
            "print(int((ctl.events['warmup'] == False).sum()))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert int(out.stdout.strip()) > 0 and out.stderr == ""


def test_a_restored_state_starts_the_rate_limit_afresh(caplog):
    plant = paper_plant(TS)
    ctl = lqgltr.AdaptiveController(form="shift", Ts=TS, order=2, seed=0)
    with caplog.at_level(logging.WARNING, logger="lqgltr"):
        _drive(ctl, plant, 300, 0)
        first = len(caplog.records)
        fresh = lqgltr.AdaptiveController(form="shift", Ts=TS, order=2, seed=0)
        state = fresh.get_state()
        ctl.set_state(state)  # back to t = 0: the next late firings are warned of again
        caplog.clear()
        _drive(ctl, plant, 300, 0)
    assert first > 0 and len(caplog.records) == first
