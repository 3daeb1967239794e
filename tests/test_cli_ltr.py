"""The ``lqgltr ltr`` command writes non-empty PNG figures."""

from __future__ import annotations

import subprocess
import sys

import pytest

from lqgltr.cli import build_parser, main

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
EXPECTED = ["ltr_nominal.png", "ltr_full.png", "ltr_mimo.png", "ltr_convergence.png"]


def test_ltr_command_writes_pngs(tmp_path, capsys):
    out = tmp_path / "figs"
    assert main(["ltr", "--out", str(out), "--dpi", "60"]) == 0
    printed = capsys.readouterr().out.split()
    for name in EXPECTED:
        f = out / name
        assert f.is_file(), name
        data = f.read_bytes()
        assert data[:8] == PNG_MAGIC and len(data) > 5000, name
        assert str(f) in printed


def test_parser_requires_command_and_out():
    with pytest.raises(SystemExit) as e:
        build_parser().parse_args([])
    assert e.value.code == 2
    with pytest.raises(SystemExit) as e:
        build_parser().parse_args(["ltr"])
    assert e.value.code == 2


def test_python_m_lqgltr_help():
    r = subprocess.run([sys.executable, "-m", "lqgltr", "--help"], capture_output=True,
                       text=True, timeout=60)
    assert r.returncode == 0 and "ltr" in r.stdout


@pytest.mark.parametrize(
    "argv, msg",
    [
        (["ltr", "--out", "OUT", "--dpi", "0"], "positive integer"),
        (["ltr", "--out", "OUT", "--dpi", "100000"], "at most"),
        (["ltr", "--out", "FILE"], "not a directory"),
        (["ltr", "--out", "FILE/sub"], "not a directory"),
        (["reproduce", "--out", "FILE"], "not a directory"),
    ],
)
def test_bad_out_and_dpi_are_usage_errors(argv, msg, tmp_path, capsys):
    f = tmp_path / "a_file"
    f.write_text("x")
    argv = [a.replace("OUT", str(tmp_path / "o")).replace("FILE", str(f)) for a in argv]
    with pytest.raises(SystemExit) as e:
        build_parser().parse_args(argv)
    assert e.value.code == 2
    assert msg in capsys.readouterr().err
    assert not (tmp_path / "o").exists()
