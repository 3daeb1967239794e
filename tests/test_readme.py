"""The README's example and commands stay true."""

import pathlib
import re

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[1]


def test_readme_example_runs_and_is_ten_lines():
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    code = re.search(r"## Ten lines\n\n```python\n(.*?)```", text, re.S).group(1)
    assert len(code.strip().splitlines()) == 10
    ns: dict = {}
    exec(compile(code, "README.md", "exec"), ns)
    assert np.isfinite(ns["r"].var) and ns["r"].var > 0
    assert ns["mc"].var.shape == (200,)
    X = ns["X"]
    np.testing.assert_allclose(X, X.T, atol=1e-12)
    assert np.all(np.linalg.eigvalsh(X) > 0)


def test_readme_starts_with_the_two_commands_ci_runs():
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    blocks = re.findall(r"```sh\n(.*?)\n```", text, re.S)
    assert "lqgltr reproduce" in blocks[0]
    test_cmd = blocks[1].strip()
    assert "cargo test" in test_cmd and "pytest" in test_cmd
    ci = (ROOT / ".ci" / "run").read_text(encoding="utf-8")
    assert test_cmd in ci.splitlines()


def test_readme_says_when_a_local_dask_cluster_pays_off():
    # the measured comparison of threads and --workers on one machine, with its figures
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    para = re.search(r"\*\*Threads or `--workers`\.\*\*(.*?)\n\n", text, re.S)
    assert para is not None
    body = " ".join(para.group(1).split())
    assert "slower" in body or "faster" in body
    assert "--workers 2" in body and "36 000 runs" in body and "pays off" in body
    assert len(re.findall(r"\d+\.\d s", body)) >= 2  # the seconds measured, both ways
