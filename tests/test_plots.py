"""The figures: the plot functions behave as matplotlib users expect (``ax=None`` makes a
figure, the given axes are used and returned, the backend is left alone) and the figures
the package writes say what they show (spans fitted to the data, values off the axes
marked, one colour scale per heat-map figure, ``u`` as a staircase, outliers drawn)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time

import matplotlib

matplotlib.use("Agg")  # this test process draws off screen; the package itself never chooses

import matplotlib.figure  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

import lqgltr  # noqa: E402
from lqgltr import paper, plots  # noqa: E402
from lqgltr.paper import paper_plant  # noqa: E402

# the module fixtures run a sweep and the recovery analyses: under pytest-xdist
# ("-n auto --dist loadgroup", as CI runs) one worker runs the whole module, so that
# happens once
pytestmark = pytest.mark.xdist_group("plots")

# against Ts: one line per form, one panel per ρ; against ρ: one line per Ts, one panel per form
GRID = {"Ts": [0.5, 0.2], "form": ["shift", "delta", "continuous"], "rho": [1e-3, 1e-2, 1e-1]}


@pytest.fixture(scope="module")
def study():
    return lqgltr.sweep(paper_plant, GRID, range(12), progress=False, N=300, window=(101, 300))


@pytest.fixture(scope="module")
def panels():
    """The four recovery analyses of the 2 × 2 example (shift, delta, continuous, predictor)."""
    sys_, Ts, _ = plots.EXAMPLES["mimo"]
    return plots.recovery_panels(sys_, Ts)


@pytest.fixture
def written(monkeypatch):
    """The figures the package writes, kept as they are saved."""
    figs = []
    save = matplotlib.figure.Figure.savefig

    def keep(self, *args, **kwargs):
        figs.append(self)
        return save(self, *args, **kwargs)

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", keep)
    return figs


@pytest.fixture(autouse=True)
def _close_figures():
    yield
    plt.close("all")


# --------------------------------------------------------------------------------------
# the matplotlib conventions
# --------------------------------------------------------------------------------------


def test_without_ax_each_plot_function_draws_on_a_new_figure_and_returns_its_axes(panels, study):
    s = lqgltr.summarize(study)
    before = set(plt.get_fignums())
    drawn = [
        plots.plot_recovery(panels[0][1]),
        plots.plot_sweep_median(s[s["rho"] == 1e-3], "Ts", line="form"),
        plots.plot_sweep_heatmap(s[s["form"] == "delta"], "Ts", "rho"),
    ]
    assert len(set(plt.get_fignums()) - before) == 3  # pyplot figures: shown inline in Jupyter
    for ax in drawn:
        assert isinstance(ax, matplotlib.axes.Axes) and isinstance(ax.figure, matplotlib.figure.Figure)
        assert ax.lines or ax.images
    assert len({id(ax.figure) for ax in drawn}) == 3


def test_the_given_axes_are_drawn_on_and_returned(panels, study):
    s = lqgltr.summarize(study)
    fig, axes = plt.subplots(1, 3)
    assert plots.plot_recovery(panels[0][1], axes[0]) is axes[0]
    assert plots.plot_sweep_median(s[s["rho"] == 1e-3], "Ts", axes[1], line="form") is axes[1]
    assert plots.plot_sweep_heatmap(s[s["form"] == "delta"], "Ts", "rho", axes[2], colorbar=False) is axes[2]
    assert axes[0].lines and axes[1].lines and axes[2].images
    assert len(fig.axes) == 3  # nothing drawn elsewhere (no colour bar was asked for)


def test_no_plot_function_and_no_figure_writer_changes_the_backend(tmp_path):
    code = textwrap.dedent(f"""
        import matplotlib
        matplotlib.use("svg")
        import lqgltr
        from lqgltr import plots
        from lqgltr.paper import paper_plant
        sys_, Ts, _ = plots.EXAMPLES["nominal"]
        plots.plot_recovery(plots.recovery_panels(sys_, Ts, rho_discrete=1e-6)[0][1])
        df = lqgltr.sweep(paper_plant, {{"Ts": [0.5, 0.2], "rho": [1e-3, 1e-2]}}, range(3), progress=False, N=300)
        assert plots.sweep_figures(df, {str(tmp_path)!r}, dpi=30)
        plots.write_ltr_figure("full", {str(tmp_path)!r}, dpi=30)
        assert matplotlib.get_backend() == "svg", matplotlib.get_backend()
    """)
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "ltr_full.png").stat().st_size > 5000


def test_import_lqgltr_plots_and_paper_imports_no_matplotlib():
    code = ("import sys, lqgltr, lqgltr.plots, lqgltr.paper\n"
            "assert 'matplotlib' not in sys.modules\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr


def test_the_figure_writers_leave_no_pyplot_figure_open(tmp_path, study):
    before = plt.get_fignums()
    plots.sweep_figures(study, tmp_path, dpi=30)
    plots.write_ltr_figure("nominal", tmp_path, dpi=30)
    assert plt.get_fignums() == before


# --------------------------------------------------------------------------------------
# the LTR singular-value plots
# --------------------------------------------------------------------------------------


def _db(x):
    return 20 * np.log10(x)


def test_the_singular_value_span_is_fitted_to_the_curves(panels):
    for title, res in panels:
        ax = plots.plot_recovery(res)
        lo, hi = ax.get_ylim()
        curves = np.concatenate([_db(res.sv_phi).ravel(), _db(res.sv_loop).ravel()])
        assert lo <= curves.min() and curves.max() <= hi, title  # every curve inside
        delta = _db(res.sv_delta[:, 0])
        shown = delta[delta >= lo]
        data_lo = min(curves.min(), shown.min()) if shown.size else curves.min()
        data_hi = max(curves.max(), shown.max()) if shown.size else curves.max()
        # at most a tenth of the span (and 5 dB of rounding) is empty on either side
        margin = 0.1 * (hi - lo) + 5.0
        assert data_lo - lo <= margin and hi - data_hi <= margin, (title, lo, hi, data_lo, data_hi)


def test_a_recovery_at_rounding_level_is_marked_below_the_axis(panels):
    title, res = panels[0]  # shift, filter-based: exact recovery, σ̄(Δ) ≈ 1e-16
    assert res.sv_delta.max() < 1e-12
    ax = plots.plot_recovery(res)
    lo, _ = ax.get_ylim()
    marks = [ln for ln in ax.lines if ln.get_marker() == "v"]
    assert len(marks) == 1 and np.all(marks[0].get_ydata() == lo)
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert "σ̄(Δ) below the axis" in labels
    assert f"σ̄(Δ) ▼ down to {res.sv_delta[:, 0].min():.1e}" in ax.get_title()


def test_a_recovery_exact_to_the_last_bit_says_so_rather_than_printing_zero_in_floating_point():
    sys_, Ts, _ = plots.EXAMPLES["full"]
    title, res = plots.recovery_panels(sys_, Ts)[0]  # SISO, shift, filter-based: Δ = 0 at some frequencies
    assert res.sv_delta[:, 0].min() == 0.0
    assert plots.plot_recovery(res, title=title).get_title().endswith("σ̄(Δ) ▼ down to 0 (exactly)")


def test_the_recovery_legend_is_outside_the_curves(panels):
    ax = plots.plot_recovery(panels[3][1])
    ax.figure.canvas.draw()
    legend = ax.get_legend().get_window_extent()
    assert legend.x0 >= ax.get_window_extent().x1  # to the right of the axes


def test_the_ltr_figures_have_readable_legends_outside_the_axes(tmp_path, written):
    plots.ltr_figures(tmp_path, dpi=30)
    assert len(written) == 4
    for fig in written:
        fig.canvas.draw()
        legends = fig.legends + [ax.get_legend() for ax in fig.axes if ax.get_legend()]
        assert len(legends) == 1  # one legend per figure
        box = legends[0].get_window_extent()
        assert all(box.x0 >= ax.get_window_extent().x1 for ax in fig.axes)  # right of every panel
        assert min(t.get_fontsize() for t in legends[0].get_texts()) >= 9


# --------------------------------------------------------------------------------------
# the study figures
# --------------------------------------------------------------------------------------


def test_the_sweep_lines_differ_in_marker_and_style_and_name_the_units(study, written, tmp_path):
    plots.sweep_figures(study, tmp_path, dpi=30)
    vs_ts = written[0]
    for ax in vs_ts.axes:
        lines = [ln for ln in ax.lines if ln.get_label() and not ln.get_label().startswith("_")]
        assert len(lines) == 3  # shift, delta, continuous
        assert len({ln.get_marker() for ln in lines}) == 3 and len({ln.get_linestyle() for ln in lines}) == 3
        assert ax.get_xlabel() == "Ts [s]"
        assert ax.get_title().startswith("ρ = ")
    vs_rho = written[1]
    assert {ax.get_xlabel() for ax in vs_rho.axes} == {"ρ"}
    assert [t.get_text() for t in vs_rho.axes[0].get_legend().get_texts()] == ["Ts = 0.5 s", "Ts = 0.2 s"]
    assert "rho" not in vs_rho.get_suptitle()


def test_a_panel_without_a_finite_median_is_left_out(study, written, tmp_path):
    df = study.copy()
    gone = df["rho"] == 1e-1
    df.loc[gone, "var"] = np.inf
    df.loc[gone, "diverged"] = True
    plots.sweep_figures(df, tmp_path, dpi=30)
    vs_ts = written[0]
    assert [ax.get_title() for ax in vs_ts.axes] == ["ρ = 0.001", "ρ = 0.01"]  # no empty panel, no blank cell


def test_the_heat_map_panels_share_one_colour_scale_and_one_colour_bar(study, written, tmp_path):
    plots.sweep_figures(study, tmp_path, dpi=30)
    heat = written[-1]
    images = [ax.images[0] for ax in heat.axes if ax.images]
    assert len(images) == 3  # one panel per form
    assert len({im.get_clim() for im in images}) == 1
    s = lqgltr.summarize(study)
    assert images[0].get_clim() == pytest.approx((s["median"].min(), s["median"].max()))
    assert len(heat.axes) == 4  # three panels and one colour bar
    for ax in heat.axes[:3]:
        sizes = [t.get_fontsize() for t in ax.texts] + [t.get_fontsize() for t in ax.get_xticklabels()]
        assert min(sizes) >= 9


# --------------------------------------------------------------------------------------
# the figures of lqgltr reproduce
# --------------------------------------------------------------------------------------


def _run(**kw):
    case = paper.CASES[3]  # delta, Ts = 0.2: large estimates in the first samples
    return case, paper._realisation(case, 0, **kw)


def test_the_case_figure_draws_u_as_a_staircase():
    case, r = _run()
    fig = paper._case_figure(case, r)
    ax_u = fig.axes[1]
    (u_line,) = [ln for ln in ax_u.lines if ln.get_label().startswith("control u")]
    assert u_line.get_drawstyle() == "steps-post"
    np.testing.assert_array_equal(u_line.get_ydata(), r.u)


def test_the_case_figure_says_which_estimates_are_beyond_its_axes():
    case, r = _run()
    fig = paper._case_figure(case, r)
    ax = fig.axes[2]
    lo, hi = ax.get_ylim()
    outside = int(np.sum((r.theta < lo) | (r.theta > hi)))
    assert outside > 0  # the first estimates leave the axes
    notes = [t.get_text() for t in ax.texts]
    assert any(f"{outside} estimates beyond" in t and "not shown" in t for t in notes), notes


def test_the_distribution_draws_every_seed_beyond_the_whiskers():
    rng = np.random.default_rng(0)
    v = np.concatenate([0.1 + 0.01 * rng.random(99), [5.0]])  # one seed far in the tail
    rows = [dict(key="k", form="delta", Ts=0.5, paper_variance=None)]
    fig = paper._distribution_figure(rows, {"k": v})
    ax = fig.axes[0]
    fliers = [ln for ln in ax.lines if ln.get_marker() == "o" and len(ln.get_ydata())]
    assert any(5.0 in np.asarray(ln.get_ydata()) for ln in fliers)
    assert "whiskers: 5th-95th percentile" in ax.get_title() and "points: every seed beyond" in ax.get_title()


def test_reproduce_draws_its_figures_in_worker_processes(tmp_path):
    code = textwrap.dedent(f"""
        import sys
        from lqgltr import paper
        if __name__ == "__main__":
            paper.reproduce(out={str(tmp_path)!r}, seeds=2, sensitivity=False, progress=False, dpi=30,
                            echo=lambda s: None, fast_sampling_seeds=1, robustness_seeds=1)
            assert "matplotlib" not in sys.modules  # every figure was drawn by a worker
    """)
    script = tmp_path / "run.py"
    script.write_text(code)
    r = subprocess.run([sys.executable, str(script)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    names = {p.name for p in tmp_path.glob("*.png")}
    assert {f"case_{c.key}.png" for c in paper.CASES} <= names
    assert {"variance_distribution.png", "ltr_nominal.png", "ltr_convergence.png", "fast_sampling.png",
            "robustness.png"} <= names


def test_reproduce_with_no_figure_workers_draws_here(tmp_path, written):
    paper.reproduce(out=str(tmp_path), seeds=2, sensitivity=False, ltr_figures=False, progress=False, dpi=30,
                    figure_workers=0, echo=lambda s: None, fast_sampling=False, robustness=False)
    assert len(written) == len(paper.CASES) + 1  # the cases and the distribution


@pytest.mark.parametrize("bad", [-1, 1.5, paper.MAX_FIGURE_WORKERS + 1])
def test_reproduce_refuses_a_bad_figure_workers_before_any_run(tmp_path, bad):
    with pytest.raises(lqgltr.InputError, match="figure_workers"):
        paper.reproduce(out=str(tmp_path / "x"), seeds=2, figure_workers=bad, progress=False)
    assert not (tmp_path / "x").exists()


@pytest.mark.skipif(os.name != "posix", reason="SIGINT delivery to a process group")
def test_ctrl_c_during_reproduce_ends_it_without_a_traceback_from_the_figure_workers(tmp_path):
    cmd = [sys.executable, "-m", "lqgltr", "reproduce", "--out", str(tmp_path), "--quiet", "--seeds", "50"]
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and not list(tmp_path.glob("case_*.png")):  # a worker draws
        time.sleep(0.1)
    os.killpg(p.pid, signal.SIGINT)  # as Ctrl-C in a terminal: the whole process group
    _, err = p.communicate(timeout=60)
    assert p.returncode == 130, err
    assert "interrupted" in err and "Traceback" not in err, err
