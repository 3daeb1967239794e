"""The documentation stands on its own and names things that exist.

* ``docs/equations.md`` maps every equation (1)-(42) of the paper to code, and every
  Python and Rust name it gives exists;
* no tracked file refers to a document outside the repository;
* the README's layout section lists every module of the package and of the Rust core.
"""

from __future__ import annotations

import importlib
import pathlib
import re
import subprocess

import pytest

ROOT = pathlib.Path(__file__).resolve().parent.parent
EQUATIONS = (ROOT / "docs" / "equations.md").read_text(encoding="utf-8")


def _rows():
    for line in EQUATIONS.splitlines():
        m = re.match(r"\|\s*\(([\d\-\(\)]+)\)\s*\|", line)
        if m:
            cells = [c.strip() for c in line.strip().strip("|").split("|")]
            yield cells


def test_every_equation_is_mapped():
    seen = set()
    for cells in _rows():
        nums = [int(x) for x in re.findall(r"\d+", cells[0])]
        seen.update(range(nums[0], nums[-1] + 1))
    assert seen == set(range(1, 43)), sorted(set(range(1, 43)) - seen)


def _python_names():
    for cells in _rows():
        yield from re.findall(r"`(lqgltr(?:\.\w+)+)`", cells[2])


def _rust_names():
    for cells in _rows():
        yield from re.findall(r"`([\w/]+\.rs): ([\w:]+)`", cells[3])


@pytest.mark.parametrize("dotted", sorted(set(_python_names())))
def test_python_name_exists(dotted):
    parts = dotted.split(".")
    obj = None
    for i in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:i]))
        except ImportError:
            continue
        for attr in parts[i:]:
            obj = getattr(obj, attr)
        break
    assert obj is not None, dotted


@pytest.mark.parametrize("path, name", sorted(set(_rust_names())))
def test_rust_name_exists(path, name):
    src = (ROOT / "rust" / "src" / path).read_text(encoding="utf-8")
    last = name.split("::")[-1]
    assert re.search(rf"\b(fn|struct|enum|trait)\s+{re.escape(last)}\b", src), f"{path}: {name}"
    if "::" in name:
        assert re.search(rf"\bimpl(<[^>]*>)?\s+{re.escape(name.split('::')[0])}\b", src), f"{path}: {name}"


def _tracked_files():
    try:
        out = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True, check=True).stdout
    except (OSError, subprocess.CalledProcessError):
        pytest.skip("not a git checkout")
    return [ROOT / p for p in out.splitlines()]


def test_no_reference_to_documents_outside_the_repository():
    bad = []
    pattern = re.compile(r"SPEC\s*§|\.\./shared|STYLE\.md")
    for p in _tracked_files():
        if p.suffix not in {".py", ".rs", ".md", ".toml", ".txt", ".pyi", ".cfg", ".rst", ""} or not p.is_file():
            continue
        if p.name == "test_docs.py":
            continue
        for i, line in enumerate(p.read_text(encoding="utf-8", errors="replace").splitlines(), 1):
            if pattern.search(line):
                bad.append(f"{p.relative_to(ROOT)}:{i}: {line.strip()[:80]}")
    assert not bad, "\n".join(bad)


def test_readme_layout_lists_every_module():
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    layout = readme.split("## Layout", 1)[1].split("\n## ", 1)[0]
    py = sorted(p.name for p in (ROOT / "python" / "lqgltr").glob("*.py") if p.name not in ("__main__.py",))
    rs = sorted(str(p.relative_to(ROOT / "rust" / "src")) for p in (ROOT / "rust" / "src").rglob("*.rs"))
    missing = [m for m in py + rs if f"`{m}`" not in layout and f"`{pathlib.PurePath(m).name}`" not in layout]
    assert not missing, f"README layout does not list: {missing}"
