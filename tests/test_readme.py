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
