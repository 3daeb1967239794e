"""`lqgltr reproduce` end to end with few seeds, and the eq. (41) check."""

import json
import subprocess
import sys

import numpy as np
import pytest

from lqgltr import cli, paper

# the module fixture runs the paper's study: under pytest-xdist
# ("-n auto --dist loadgroup", as CI runs) one worker runs the whole module, so that
# happens once
pytestmark = pytest.mark.xdist_group("reproduce")

FIELDS = ("form", "Ts", "paper_variance", "var_median", "var_iqr", "ms_median", "ms_iqr",
          "realisation_var", "seeds")


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    out = tmp_path_factory.mktemp("report")
    rc = cli.main(["reproduce", "--out", str(out), "--seeds", "6", "--sensitivity-seeds", "3", "--quiet",
                   "--robustness-seeds", "2", "--fast-sampling-seeds", "1"])
    assert rc == 0
    return out


def test_writes_every_file(report):
    names = {p.name for p in report.iterdir()}
    assert {"results.json", "report.md", "variance_distribution.png"} <= names
    for case in paper.CASES:
        assert f"case_{case.key}.png" in names
    assert any(n.startswith("ltr_") for n in names)
    assert {"fast_sampling.png", "robustness.png"} <= names
    assert "## Fast sampling: the case for δ and the continuous design, measured" in (report / "report.md").read_text()
    for p in report.glob("*.png"):
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and p.stat().st_size > 10_000


def test_results_json_has_the_fields_with_finite_values(report):
    rows = json.loads((report / "results.json").read_text())
    assert [r["key"] for r in rows] == [c.key for c in paper.CASES]
    for r in rows:
        for f in FIELDS:
            assert f in r
        for f in ("var_median", "var_iqr", "ms_median", "ms_iqr", "realisation_var"):
            assert np.isfinite(r[f]) and r[f] >= 0, (r["key"], f, r[f])
        assert r["seeds"] == 6
        assert (r["paper_variance"] is None) == (r["form"] == "shift")


def test_report_table_shows_the_papers_four_values(report):
    text = (report / "report.md").read_text()
    for v in ("0.2090", "0.6051", "0.2956", "0.5584"):
        assert v in text
    assert "## Sensitivity" in text and "## Differences from the paper" in text
    for case in paper.CASES:
        assert f"case_{case.key}.png" in text


def test_table_printed_in_the_terminal(tmp_path, capsys):
    cli.main(["reproduce", "--out", str(tmp_path), "--seeds", "2", "--no-sensitivity", "--no-ltr", "--quiet",
              "--no-robustness", "--no-fast-sampling"])
    out = capsys.readouterr().out
    assert "| case |" in out and "0.2956 (Fig. 3)" in out


def test_eq41_reproduced_to_printed_digits():
    chk = paper.check_eq41()
    assert chk["ok"], chk
    # and against the paper's numbers directly (independent of check_eq41's rounding logic)
    np.testing.assert_allclose(chk["b"], [0.097714, 0.06925, -0.005945], atol=5e-6)
    np.testing.assert_allclose(chk["a"], [-1.19754, 0.44055, -0.04979], atol=5e-6)


def test_bad_arguments_exit_with_usage_error(tmp_path):
    with pytest.raises(SystemExit) as exc:
        cli.main(["reproduce", "--seeds", "0", "--out", str(tmp_path)])
    assert exc.value.code == 2


def test_python_dash_m_entry_point():
    r = subprocess.run([sys.executable, "-m", "lqgltr", "--help"], capture_output=True, text=True)
    assert r.returncode == 0 and "reproduce" in r.stdout


def test_predictor_rows_in_the_sensitivity_table_and_the_discussion(report):
    rows = {r["key"]: r for r in json.loads((report / "results.json").read_text())}
    for r in rows.values():
        if r["form"] == "continuous":
            assert "predictor" not in r  # (16) is a discrete-time law
            continue
        p = r["predictor"]
        assert p["seeds"] == 3 and np.isfinite(p["var_median"]) and p["var_iqr"] >= 0
        assert (p["frac_var_at_least_paper"] is None) == (r["paper_variance"] is None)
    text = (report / "report.md").read_text()
    line = next(ln for ln in text.splitlines() if ln.startswith(f"| {paper.PREDICTOR} "))
    assert line.count("| — ") == 2  # the two continuous cases
    discussion = text.split("## Differences from the paper", 1)[1]
    assert "**Predictor-based controller (16).**" in discussion
    assert f"{rows['delta_Ts0.5']['predictor']['var_median']:.3f}" in discussion


def test_the_robustness_section_is_the_telemetry_of_the_cases(report):
    import control

    import lqgltr
    from lqgltr import _paper_robustness as pr

    rows = json.loads((report / "results.json").read_text())
    text = (report / "report.md").read_text()
    assert "## Robustness of the adaptive loop" in text and "robustness.png" in text
    assert (report / "robustness.png").stat().st_size > 10_000
    by = {r["key"]: r["robustness"] for r in rows}
    for case in paper.CASES:
        s = by[case.key]
        assert s["seeds"] == 2
        # the true plant's filter loop Φ = H (zI − F)⁻¹ Kp, Kp = −a: python-control's disk margin
        a = np.asarray(paper.paper_plant(case.Ts).a)
        phi = control.tf(np.r_[0.0, -a], np.r_[1.0, a], case.Ts)  # H(zI−F)⁻¹Kp of the companion form
        dm = control.disk_margins(phi, np.linspace(1e-4, np.pi / case.Ts, 20000))[0]
        assert s["alpha_true_filter_loop"] == pytest.approx(dm, rel=1e-3) and s["alpha_true_filter_loop"] <= dm
        # the run's median after the warm-up, recomputed from simulate's telemetry of each seed
        per_seed = []
        for seed in range(2):
            try:
                r = lqgltr.simulate(paper.paper_plant(case.Ts), form=case.form, N=paper.N_SAMPLES, order=2,
                                    rho=case.rho, seed=seed, window=paper.WINDOW, telemetry=10,
                                    **paper.DEFAULT_CHOICES)
            except lqgltr.DivergenceError as e:
                r = e.result
            tel = r.telemetry
            per_seed.append(np.nanmedian(tel[tel["t"] >= 101]["disk_margin"]))
        assert s["alpha"] == pytest.approx(np.median(per_seed), rel=1e-12)
        if case.form != "continuous":
            assert s["agree"] < 1e-9  # exact recovery: the model's loop is its filter loop
        assert s["alpha"] > 0
    assert pr.EVERY == 10
