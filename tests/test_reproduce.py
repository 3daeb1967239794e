"""`lqgltr reproduce` end to end with few seeds, and the eq. (41) check."""

import json
import subprocess
import sys

import numpy as np
import pytest

from lqgltr import cli, paper

FIELDS = ("form", "Ts", "paper_variance", "var_median", "var_iqr", "ms_median", "ms_iqr",
          "realisation_var", "seeds")


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    out = tmp_path_factory.mktemp("report")
    rc = cli.main(["reproduce", "--out", str(out), "--seeds", "6", "--sensitivity-seeds", "3", "--quiet"])
    assert rc == 0
    return out


def test_writes_every_file(report):
    names = {p.name for p in report.iterdir()}
    assert {"results.json", "report.md", "variance_distribution.png"} <= names
    for case in paper.CASES:
        assert f"case_{case.key}.png" in names
    assert any(n.startswith("ltr_") for n in names)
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
    cli.main(["reproduce", "--out", str(tmp_path), "--seeds", "2", "--no-sensitivity", "--no-ltr", "--quiet"])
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
