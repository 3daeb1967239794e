"""``lqgltr sweep``: a TOML study end to end (run, Ctrl-C, resume, figures), and usage
errors that exit with status 2 and a message, without a traceback."""

from __future__ import annotations

import os
import pathlib
import signal
import subprocess
import sys
import time

import pandas as pd
import pytest

import lqgltr
from lqgltr import _study, _study_plan
from lqgltr.cli import main
from lqgltr.paper import paper_plant

ROOT = pathlib.Path(__file__).resolve().parents[1]
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"

SMALL = """
seeds = 40
chunk = 60

[plant]
num = [1, 5]
den = [1, 6, 11, 6]
sigma2 = 0.1

[grid]
Ts = [0.5, 0.2]
rho = [0.001, 0.01, 0.1]
form = ["delta", "continuous"]

[fixed]
N = 300
window = [101, 300]
"""

# 10 chunks of 40 runs of N = 10 000 samples (about 1 s each on 2 cores): the first is
# written well before the last, so SIGINT after it interrupts the sweep even when the
# polling test is descheduled for a second on a loaded machine
SLOW = """
seeds = 100
chunk = 40

[plants.paper]
num = [1, 5]
den = [1, 6, 11, 6]

[grid]
Ts = [0.5, 0.2]
rho = [0.001, 0.01]
form = ["continuous"]

[fixed]
N = 10000
"""


def _write(tmp_path, text, name="study.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_small_study_end_to_end_with_figures(tmp_path, capsys):
    study = _write(tmp_path, SMALL)
    out = tmp_path / "out"
    assert main(["sweep", str(study), "--out", str(out), "--quiet"]) == 0
    printed = capsys.readouterr().out
    assert "480 runs in" in printed and "median" in printed
    df = lqgltr.load_sweep(out)
    ref = lqgltr.sweep(paper_plant, {"Ts": [0.5, 0.2], "rho": [0.001, 0.01, 0.1], "form": ["delta", "continuous"]},
                       range(40), progress=False, N=300, window=(101, 300))
    pd.testing.assert_frame_equal(df, ref, check_exact=True)
    assert main(["sweep", "--plot", str(out), "--dpi", "60"]) == 0
    printed = capsys.readouterr().out.split()
    figs = out / "figures"
    names = sorted(p.name for p in figs.iterdir())
    assert names == ["summary.csv", "var_heatmap_Ts_rho.png", "var_vs_Ts.png", "var_vs_rho.png"]
    for n in names[1:]:
        data = (figs / n).read_bytes()
        assert data[:8] == PNG_MAGIC and len(data) > 5000 and str(figs / n) in printed
    s = pd.read_csv(figs / "summary.csv")
    assert len(s) == 12 and {"median", "iqr", "q10", "q90", "diverged"} <= set(s.columns)


@pytest.mark.skipif(os.name != "posix", reason="SIGINT delivery")
def test_ctrl_c_keeps_the_written_chunks_and_a_rerun_completes(tmp_path):
    study = _write(tmp_path, SLOW)
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "lqgltr", "sweep", str(study), "--out", str(out)]
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    parts = out / "parts"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and p.poll() is None:
        if parts.is_dir() and any(n.startswith("part-") for n in os.listdir(parts)):
            break
        time.sleep(0.005)
    sent = time.monotonic()
    p.send_signal(signal.SIGINT)
    stdout, stderr = p.communicate(timeout=60)
    assert time.monotonic() - sent < 10  # promptly
    assert p.returncode == 130, stderr
    assert "interrupted:" in stderr and "run the same command again to resume" in stderr
    assert "Traceback" not in stderr
    n_parts = len(os.listdir(parts))
    assert 1 <= n_parts < 10  # 10 chunks in all: it really stopped early
    with pytest.raises(lqgltr.errors.SweepIncompleteError):
        lqgltr.load_sweep(out)
    r = subprocess.run(cmd + ["--quiet"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert len(os.listdir(parts)) == 10
    s = _study.load_study(study)
    ref = lqgltr.sweep(s["plant"], s["grid"], s["seeds"], chunk=200, progress=False, **s["fixed"])
    pd.testing.assert_frame_equal(lqgltr.load_sweep(out), ref, check_exact=True)


def test_the_example_study_is_valid_and_runs(tmp_path):
    s = _study.load_study(ROOT / "examples" / "paper_study.toml")
    assert s["grid"] == {"Ts": [0.5, 0.2, 0.1], "rho": [0.0001, 0.001, 0.01, 0.1],
                         "form": ["shift", "delta", "continuous"]}
    study = _study_plan._Study(s["plant"], s["grid"], s["seeds"], s["fixed"], s["chunk"])  # validates all 36 points
    assert study.n_rows == 36_000
    df = lqgltr.sweep(s["plant"], s["grid"], range(3), progress=False, **s["fixed"])
    assert len(df) == 108 and not df["diverged"].any()


@pytest.mark.parametrize("argv,message", [
    (["sweep"], "give STUDY.toml and --out DIR"),
    (["sweep", "{study}"], "--out DIR is required"),
    (["sweep", "{tmp}/missing.toml", "--out", "{tmp}/o"], "is not a file"),
    (["sweep", "{study}", "--out", "{tmp}/o", "--scheduler", "tcp://127.0.0.1:1", "--workers", "2"],
     "exclude each other"),
    (["sweep", "--plot", "{tmp}"], "is not the directory of a sweep"),
    (["sweep", "{study}", "--plot", "{tmp}"], "--plot DIR takes no STUDY"),
])
def test_usage_errors_exit_2_with_a_message(tmp_path, capsys, argv, message):
    study = _write(tmp_path, SMALL)
    argv = [a.format(study=study, tmp=tmp_path) for a in argv]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert message in err and err.startswith("lqgltr sweep: error:")


@pytest.mark.parametrize("text,message", [
    ("seeds = [\n", "is not valid TOML"),
    ("seeds = 3\n[grid]\nTs = [0.5]\n", "exactly one of [plant] and [plants.NAME]"),
    ("seeds = 3\n[plant]\nnum = [1]\nden = [1, 1]\nfoo = 1\n[grid]\nTs = [0.5]\n", "unknown keys ['foo']"),
    ("seeds = 3\n[plant]\nnum = [1]\nden = [1, 1]\n[grid]\nTs = [0.5]\nform = ['continuous']\nrho = [0.0]\n",
     "grid point 0 of 1 (Ts=0.5, form='continuous', rho=0.0)"),
    ("seeds = 3\n[plant]\nnum = [1]\nden = [1, 1]\n[grid]\nTs = [0.5]\nrhoo = [0.1]\n", "unknown keyword 'rhoo'"),
    ("[plant]\nnum = [1]\nden = [1, 1]\n[grid]\nTs = [0.5]\n", "seeds is missing"),
    ("seeds = 3\ncolour = 1\n[plant]\nnum = [1]\nden = [1, 1]\n", "unknown top-level keys ['colour']"),
    ("seeds = 3\n[plant]\nnum = [1, 2]\nden = [1, 1]\n[grid]\nTs = [0.5]\n",
     "grid point 0 of 1 (Ts=0.5): the plant at Ts = 0.5: num/den must be strictly"),
])
def test_bad_study_files_exit_2_before_any_run(tmp_path, capsys, text, message):
    study = _write(tmp_path, text)
    out = tmp_path / "o"
    assert main(["sweep", str(study), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err
    assert not out.exists()


def test_another_study_into_the_same_out_exits_2(tmp_path, capsys):
    out = tmp_path / "o"
    assert main(["sweep", str(_write(tmp_path, SMALL)), "--out", str(out), "--quiet"]) == 0
    capsys.readouterr()
    other = _write(tmp_path, SMALL.replace("seeds = 40", "seeds = 41"), "other.toml")
    assert main(["sweep", str(other), "--out", str(out), "--quiet"]) == 2
    assert "differs in: seeds" in capsys.readouterr().err


def test_help_lists_sweep():
    r = subprocess.run([sys.executable, "-m", "lqgltr", "sweep", "--help"], capture_output=True, text=True,
                       timeout=60)
    assert r.returncode == 0 and "--scheduler" in r.stdout and "--plot" in r.stdout


def test_toml_points_plants_and_seed_ranges(tmp_path):
    study = _write(tmp_path, """
seeds = {start = 5, stop = 9}

[plants.arx]
a = [-1.5, 0.7]
b = [1.0, 0.5]
sigma2 = 0.05
Ts = 0.5

[plants.continuous]
A = [[-1.0, 0.0], [1.0, -2.0]]
B = [[1.0], [0.0]]
C = [[0.0, 1.0]]

[[points]]
form = "shift"

[[points]]
form = "delta"
rho = 0.01

[fixed]
Ts = 0.5
N = 200
sigma2 = 0.1
""")
    s = _study.load_study(study)
    assert s["seeds"] == {"start": 5, "stop": 9} and s["grid"] == [{"form": "shift"}, {"form": "delta", "rho": 0.01}]
    df = lqgltr.sweep(s["plant"], s["grid"], s["seeds"], progress=False, **s["fixed"])
    plants = {"arx": lqgltr.ARMAX([-1.5, 0.7], [1.0, 0.5], sigma2=0.05, Ts=0.5),
              "continuous": lqgltr.StateSpace([[-1.0, 0.0], [1.0, -2.0]], [[1.0], [0.0]], [[0.0, 1.0]])}
    ref = lqgltr.sweep(plants, [{"form": "shift"}, {"form": "delta", "rho": 0.01}], range(5, 9), progress=False,
                       Ts=0.5, N=200, sigma2=0.1)
    pd.testing.assert_frame_equal(df, ref, check_exact=True)
    assert df["seed"].tolist()[:4] == [5, 6, 7, 8] and df["plant"].unique().tolist() == ["arx", "continuous"]
