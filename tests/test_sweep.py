"""lqgltr.sweep: one row per (grid point, seed), bit for bit the same however it is run
(chunk size, threads, locally or on a real Dask LocalCluster, with a worker killed, after
an interruption), refused before any work when the study is bad, resumable from disk."""

from __future__ import annotations

import json
import os
import pathlib
import re
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pandas as pd
import pytest

import lqgltr
from lqgltr import _study, _study_plan, _study_store
from lqgltr.errors import InputError, SweepIncompleteError, SweepMismatchError, SweepSpecError
from lqgltr.paper import paper_plant

# the module fixtures run reference sweeps and start a Dask cluster: under pytest-xdist
# ("-n auto --dist loadgroup", as CI runs) one worker runs the whole module, so that
# happens once
pytestmark = pytest.mark.xdist_group("sweep")

ROOT = pathlib.Path(__file__).resolve().parents[1]

# a small study: 12 points x 30 seeds, about 0.1 s
GRID = {"Ts": [0.5, 0.2], "form": ["shift", "delta", "continuous"], "rho": [1e-3, 1e-2]}
SEEDS = range(30)
FIXED = dict(N=300, window=(101, 300))

# a slower one for the cluster: 4 points x 100 seeds of 3000 continuous samples, chunks of
# ~0.3 s, so that a worker can be killed while it runs one
SLOW_GRID = {"Ts": [0.5, 0.2], "rho": [1e-3, 1e-2]}
SLOW_SEEDS = range(100)
SLOW_FIXED = dict(form="continuous", N=3000)
SLOW_CHUNK = 25


def assert_same(a: pd.DataFrame, b: pd.DataFrame) -> None:
    """Equal row for row, column types included, floats bit for bit."""
    pd.testing.assert_frame_equal(a, b, check_exact=True)
    for c in ("var", "ms", "ms_u"):
        assert a[c].to_numpy().tobytes() == b[c].to_numpy().tobytes(), c


@pytest.fixture(scope="module")
def reference():
    return lqgltr.sweep(paper_plant, GRID, SEEDS, progress=False, **FIXED)


# ---------------------------------------------------------------------------------------
# the table


def test_rows_columns_and_values_are_monte_carlos(reference):
    df = reference
    axes = ["Ts", "form", "rho"]
    assert list(df.columns) == axes + ["seed", "var", "ms", "ms_u", "diverged", "diverged_at"] + list(_study.SAFEGUARDS)
    assert len(df) == 12 * 30
    assert str(df["Ts"].dtype) == "float64" and str(df["rho"].dtype) == "float64"
    assert pd.api.types.is_string_dtype(df["form"])
    assert df["seed"].dtype == np.int64 and df["diverged"].dtype == bool
    assert str(df["diverged_at"].dtype) == "Int64"
    assert all(df[s].dtype == np.int64 for s in _study.SAFEGUARDS)
    # points in grid order (last key fastest), seeds fastest
    assert df["seed"].tolist()[:31] == list(range(30)) + [0]
    assert df[axes].drop_duplicates().to_dict("records")[:3] == [
        {"Ts": 0.5, "form": "shift", "rho": 1e-3}, {"Ts": 0.5, "form": "shift", "rho": 1e-2},
        {"Ts": 0.5, "form": "delta", "rho": 1e-3}]
    for (Ts, form, rho), g in df.groupby(axes, sort=False):
        mc = lqgltr.monte_carlo(paper_plant(Ts), seeds=SEEDS, form=form, rho=rho, Ts=Ts, **FIXED)
        np.testing.assert_array_equal(g["var"].to_numpy(), mc.var)
        np.testing.assert_array_equal(g["ms_u"].to_numpy(), mc.ms_u)
        for s in _study.SAFEGUARDS:
            np.testing.assert_array_equal(g[s].to_numpy(), mc.seed_safeguards[s].astype(np.int64))
        assert not g["diverged"].any() and g["diverged_at"].isna().all()


def test_diverged_runs_are_flagged_with_the_sample():
    # an unstable plant (a double pole at 2) with a non-minimum-phase zero and the zero
    # safeguard off: the refused designs open the loop, and the plant diverges
    plant = lqgltr.ARMAX([-4.0, 4.0], [1.0, 2.0], sigma2=0.1, Ts=1.0)
    df = lqgltr.sweep(plant, {"nmp_rho": [0.0]}, range(4), form="shift", N=400, progress=False)
    mc = lqgltr.monte_carlo(plant, seeds=range(4), form="shift", N=400, nmp_rho=0.0)
    assert mc.diverged.any()
    np.testing.assert_array_equal(df["diverged"].to_numpy(), mc.diverged)
    assert df["diverged_at"].isna().tolist() == (~mc.diverged).tolist()
    assert df.loc[df["diverged"], "diverged_at"].tolist() == mc.diverged_at[mc.diverged].tolist()
    assert np.isinf(df.loc[df["diverged"], "var"]).all()
    s = lqgltr.summarize(df)
    assert s["diverged"].iloc[0] == pytest.approx(mc.diverged.mean())


def test_chunk_size_and_thread_count_do_not_change_a_bit(reference):
    for chunk, threads in [(1, 1), (7, 2), (45, None), (10_000, 1)]:
        df = lqgltr.sweep(paper_plant, GRID, SEEDS, chunk=chunk, threads=threads, progress=False, **FIXED)
        assert_same(df, reference)


def test_default_chunks_follow_the_estimated_cost():
    study = _study_plan._Study(paper_plant, {"Ts": [0.5], "form": ["shift", "continuous"]}, range(20_000), {}, None)
    study.plan(1)
    assert study.chunk_seconds == _study.CHUNK_SECONDS  # 6.5 s of work: 1 s chunks
    chunks = study.chunks(None)
    spans = [(c.start, c.stop) for c in chunks]
    assert spans[0][0] == 0 and spans[-1][1] == 40_000
    assert all(a[1] == b[0] for a, b in zip(spans, spans[1:]))
    cost = {"shift": 300 * _study_plan._COST["cheap"], "continuous": 300 * _study_plan._COST["continuous"]}
    for c in chunks[:-1]:  # about CHUNK_SECONDS of estimated work each
        work = sum(cost[s["kwargs"]["form"]] * len(_study_plan._expand(s["seeds"])) for s in c.spec["segments"])
        assert _study.CHUNK_SECONDS <= work < _study.CHUNK_SECONDS + cost["continuous"]
    # several cheap points share a chunk, an expensive point is split
    assert len(chunks[0].spec["segments"]) == 2 and len(chunks) > 2
    assert len({c.key for c in chunks}) == len(chunks)
    # a small study gets 4 chunks per worker thread, down to MIN_CHUNK_SECONDS
    small = _study_plan._Study(paper_plant, {"Ts": [0.5], "form": ["continuous"]}, range(16_000), {}, None)
    small.plan(2)
    assert small.chunk_seconds == pytest.approx(16_000 * 300e-6 / 8, rel=1e-3) and len(small.chunks(1)) == 8
    tiny = _study_plan._Study(paper_plant, {"Ts": [0.5]}, range(10), {}, None)
    tiny.plan(64)
    assert tiny.chunk_seconds == _study.MIN_CHUNK_SECONDS and len(tiny.chunks(1)) == 1


def test_explicit_points_several_plants_and_plant_forms(tmp_path):
    sys_c = lqgltr.StateSpace.from_transfer_function([1, 5], [1, 6, 11, 6])
    plants = {"arx": paper_plant, "continuous": sys_c}
    points = [{"Ts": 0.5, "form": "delta"}, {"Ts": 0.2, "form": "shift", "rho": 0.01}]
    df = lqgltr.sweep(plants, points, [3, 1, 4], progress=False, N=200, out=tmp_path / "o", chunk=4)
    assert_same(lqgltr.load_sweep(tmp_path / "o"), df)
    assert list(df.columns[:4]) == ["plant", "Ts", "form", "rho"]
    assert df["plant"].tolist() == ["arx"] * 6 + ["continuous"] * 6
    assert df["rho"].isna().tolist() == [True, True, True, False, False, False] * 2
    g = df[(df["plant"] == "continuous") & (df["Ts"] == 0.2)]
    # a continuous StateSpace is sampled by ZOH at each point's Ts (as monte_carlo does)
    mc = lqgltr.monte_carlo(sys_c, seeds=[3, 1, 4], Ts=0.2, form="shift", rho=0.01, N=200)
    np.testing.assert_array_equal(g["var"].to_numpy(), mc.var)
    g = df[(df["plant"] == "arx") & (df["Ts"] == 0.5)]
    mc = lqgltr.monte_carlo(paper_plant(0.5), seeds=[3, 1, 4], form="delta", N=200)
    np.testing.assert_array_equal(g["var"].to_numpy(), mc.var)


def test_list_values_and_integer_axes_have_stable_types(tmp_path):
    df = lqgltr.sweep(paper_plant(0.5), {"window": [[50, 100], [1, 100]], "order": [2, 3], "estimate": [True]},
                      range(2), form="shift", N=100, progress=False, out=tmp_path / "a")
    assert df["window"].tolist()[:2] == ["[50, 100]"] * 2
    assert df["order"].dtype == np.int64 and df["estimate"].dtype == bool
    assert_same(lqgltr.load_sweep(tmp_path / "a"), df)
    # a keyword some points leave out: nullable integer and boolean columns
    points = [{"order": 2, "estimate": True}, {"u_max": 5.0}]
    df = lqgltr.sweep(paper_plant(0.5), points, range(2), form="shift", N=100, progress=False, out=tmp_path / "b")
    assert [str(df[c].dtype) for c in ("order", "estimate", "u_max")] == ["Int64", "boolean", "float64"]
    assert df["order"].isna().tolist() == [False, False, True, True]
    assert_same(lqgltr.load_sweep(tmp_path / "b"), df)


def test_plant_description_round_trips_exactly():
    for p in (paper_plant(0.2), lqgltr.StateSpace.from_transfer_function([1, 5], [1, 6, 11, 6]),
              paper_plant(0.5).innovation_form(), lqgltr.ARMAX([-0.5], [1.0], [0.3], sigma2=0.2, Ts=0.1)):
        d = _study.describe_plant(p)
        assert json.loads(json.dumps(d)) == d
        assert _study.describe_plant(_study.build_plant(json.loads(json.dumps(d)))) == d


# ---------------------------------------------------------------------------------------
# validation before any work

BAD = [
    (dict(grid={"Ts": [0.5], "rhoo": [0.1]}), r"unknown keyword 'rhoo'"),
    (dict(grid={"Ts": [0.5], "rho": []}), r"grid\['rho'\] is empty"),
    (dict(grid={"Ts": [0.5], "form": ["shift", "continuous"], "rho": [0.01, 0.0]}),
     r"grid point 3 of 4 \(Ts=0.5, form='continuous', rho=0.0\): the continuous formulation .* rho > 0"),
    (dict(grid=[{"Ts": 0.5}, {"Ts": 0.2, "form": "continuous", "rho": 0}]), r"grid point 1 of 2 .*rho > 0"),
    (dict(grid={"Ts": [0.5, "fast"]}), r"grid point 1 of 2 \(Ts='fast'\)"),
    (dict(grid={"Ts": [0.5], "order": [2, 2.5]}), r"grid point 1 of 2 .*order must be an integer"),
    (dict(grid={"Ts": [0.5], "form": "shift"}), r"grid\['form'\] must be a list"),
    (dict(grid={"Ts": [0.5], "form": ["shfit"]}), r"grid point 0 of 1 .*unknown form .shfit."),
    (dict(grid={"Ts": [0.5], "N": [300, 50]}, fixed=dict(window=[101, 300])), r"grid point 1 of 2 .*window"),
    (dict(grid={"Ts": [0.5]}, fixed=dict(continuous_impl="hybrid")), r"grid point 0 .*hybrid"),
    (dict(grid={"Ts": [0.5], "threads": [1, 2]}), r"unknown keyword 'threads'.*argument of sweep"),
    (dict(grid={"Ts": [0.5], "rho": [0.1]}, fixed=dict(rho=0.1)), r"both a grid axis and a fixed keyword"),
    (dict(grid={"Ts": [0.5]}, fixed=dict(nosie=0.1)), r"unknown keyword 'nosie'"),
    (dict(grid={"Ts": [0.5]}, seeds=[]), r"seeds is empty"),
    (dict(grid={"Ts": [0.5]}, seeds=[1, -1]), r"seeds must be integers"),
    (dict(grid={"Ts": [0.5]}, chunk=0), r"chunk must be a positive integer"),
    (dict(grid=[{"Ts": 0.5}, 3]), r"grid point 1: expected a dict"),
    (dict(grid={"Ts": [0.5]}, fixed=dict(P0={"a": 1})), r"P0 = \{'a': 1\}: values of a study"),
    (dict(grid={"form": ["shift"]}), r"grid point 0 .*function of Ts, and this point sets no Ts"),
    (dict(grid={"Ts": [0.5]}, plant="paper"), r"plant must be an lqgltr.ARMAX"),
    (dict(grid={"Ts": [0.5, 0.2]}, plant=lambda Ts: paper_plant(Ts + 0 / (Ts - 0.2))),
     r"grid point 1 of 2 \(Ts=0.2\): the plant at Ts = 0.2: float division by zero"),
    (dict(grid={"Ts": [0.5, -0.2]}), r"grid point 1 of 2 \(Ts=-0.2\): .*Ts must be"),
    (dict(grid={"Ts": [0.5, 0.2]}, plant=paper_plant(0.5)),
     r"grid point 1 of 2 \(Ts=0.2\): Ts = 0.2 differs .*function Ts -> plant"),
]


@pytest.mark.parametrize("case,pattern", BAD, ids=[p for _, p in BAD])
def test_bad_studies_raise_before_any_work(tmp_path, case, pattern):
    calls = []
    case = dict(case)
    out = tmp_path / "out"
    with pytest.raises(SweepSpecError, match=pattern) as e:
        lqgltr.sweep(case.pop("plant", paper_plant), case.pop("grid"), case.pop("seeds", range(3)),
                     out=out, progress=lambda d, t: calls.append(d), chunk=case.pop("chunk", None),
                     **case.pop("fixed", {}))
    assert isinstance(e.value, InputError) and isinstance(e.value, lqgltr.InvalidParameterError)
    assert not out.exists() and not calls  # nothing written, no chunk run
    if "grid point" in pattern and re.search(r"grid point (\d+) of", str(e.value)):
        assert e.value.index == int(re.search(r"grid point (\d+) of", str(e.value)).group(1))
        assert isinstance(e.value.point, dict)


CHECKS = [
    {}, dict(form="continuous", rho=0.0), dict(form="continuous"), dict(forgetting=1.5), dict(order=0),
    dict(nc=1), dict(nc=1, method="rplr"), dict(method="foo"), dict(P0=-1.0), dict(theta0=[0.0, 0.0]),
    dict(hg_min=-1.0), dict(u_max=0.0), dict(warmup=-1), dict(Ts=-0.1), dict(sigma2=-1.0),
    dict(window=(0, 5)), dict(N=0), dict(continuous_impl="hybrid"), dict(continuous_impl="zoh"),
    dict(excitation=float("nan")), dict(mu=0.0), dict(nmp_rho=-1.0), dict(estimate=False), dict(Ts=0.2),
]


@pytest.mark.parametrize("kw", CHECKS, ids=[repr(k) for k in CHECKS])
def test_the_point_check_agrees_with_monte_carlo(kw):
    """_check_point raises exactly when monte_carlo does, with the same error type."""
    plant = paper_plant(0.5)
    kw = dict(kw)
    kw.setdefault("N", 20)
    kw.setdefault("Ts", 0.5)

    def outcome(f):
        try:
            f()
        except Exception as exc:  # noqa: BLE001 - compared below
            return type(exc)
        return None

    mine = outcome(lambda: _study_plan._check_point(plant, kw))
    theirs = outcome(lambda: lqgltr.monte_carlo(plant, seeds=[0], **kw))
    assert mine is theirs


def test_study_keywords_are_monte_carlos():
    sig = __import__("inspect").signature
    # monte_carlo's own keywords and those of simulate it passes on
    params = set(sig(lqgltr.simulate).parameters) | set(sig(lqgltr.monte_carlo).parameters)
    assert set(_study.KEYWORDS) <= params and {"telemetry", "margin_threshold"} <= set(_study.KEYWORDS)
    lqgltr.monte_carlo(paper_plant(0.5), seeds=[0], **{k: _study_plan._DEFAULTS[k] for k in _study.KEYWORDS
                                                       if k not in ("Ts", "N")}, N=20)


# ---------------------------------------------------------------------------------------
# the output directory: written atomically, resumable, refused for another study


def test_out_round_trip_and_a_rerun_runs_nothing(tmp_path, reference):
    out = tmp_path / "study"
    df = lqgltr.sweep(paper_plant, GRID, SEEDS, out=out, chunk=50, progress=False, **FIXED)
    assert_same(df, reference)
    assert_same(lqgltr.load_sweep(out), reference)
    parts = sorted(os.listdir(out / "parts"))
    assert len(parts) == 8 and parts[0] == "part-000000000000-000000000050.parquet"
    spec = json.loads((out / "spec.json").read_text())
    assert spec["lqgltr"] == lqgltr.__version__ and spec["study"]["seeds"] == {"start": 0, "stop": 30, "step": 1}
    assert spec["study"]["fixed"] == {"N": 300, "window": [101, 300]}
    assert len(spec["study"]["grid"]) == 12 and spec["study"]["plant"]["kind"] == "function"
    assert spec["info"]["plant_functions"] == {"plant": "lqgltr.paper.paper_plant"}
    assert set(spec["study"]["plant"]["at_Ts"]) == {"0.5", "0.2"}
    # any Parquet reader sees the dataset
    assert len(pd.read_parquet(out / "parts")) == len(reference)
    calls = []
    again = lqgltr.sweep(paper_plant, GRID, SEEDS, out=out, progress=lambda d, t: calls.append(d), **FIXED)
    assert calls == [] and sorted(os.listdir(out / "parts")) == parts  # chunk size taken from spec.json
    assert_same(again, reference)


def test_interrupted_then_rerun_equals_uninterrupted(tmp_path, reference):
    out = tmp_path / "study"

    def stop_after_three(done, total):
        if done == 3:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        lqgltr.sweep(paper_plant, GRID, SEEDS, out=out, chunk=40, progress=stop_after_three, **FIXED)
    names = sorted(os.listdir(out / "parts"))
    assert len(names) == 3 and all(n.startswith("part-") for n in names)  # no temporary left
    with pytest.raises(SweepIncompleteError, match="120 of the study's 360 runs"):
        lqgltr.load_sweep(out)
    assert_same(lqgltr.load_sweep(out, partial=True), reference.iloc[:120].reset_index(drop=True))
    calls = []
    df = lqgltr.sweep(paper_plant, GRID, SEEDS, out=out, progress=lambda d, t: calls.append((d, t)), **FIXED)
    assert calls[0] == (4, 9) and calls[-1] == (9, 9)  # only the 6 missing chunks ran
    assert_same(df, reference)
    assert_same(lqgltr.load_sweep(out), reference)


@pytest.mark.parametrize("change", ["grid", "seeds", "fixed", "plant", "chunk", "version"])
def test_another_study_into_the_same_out_is_refused(tmp_path, change):
    out = tmp_path / "study"
    args = dict(plant=paper_plant, grid={"Ts": [0.5], "form": ["shift", "delta"]}, seeds=range(4))
    lqgltr.sweep(**args, out=out, chunk=4, progress=False, N=100)
    before = {p: p.read_bytes() for p in out.rglob("*") if p.is_file()}
    kw = dict(args, N=100, chunk=4)
    if change == "grid":
        kw["grid"] = {"Ts": [0.5], "form": ["shift", "continuous"]}
    elif change == "seeds":
        kw["seeds"] = range(5)
    elif change == "fixed":
        kw["N"] = 101
    elif change == "plant":
        kw["plant"] = lambda Ts: lqgltr.ARMAX.from_continuous([1, 5], [1, 6, 11, 6], Ts=Ts, sigma2=0.2)
    elif change == "chunk":
        kw["chunk"] = 3
    else:
        spec = json.loads((out / "spec.json").read_text())
        spec["lqgltr"] = "0.0.1"  # as another version writes it: with its own checksum
        spec["digest"] = _study_store._spec_digest(spec)
        (out / "spec.json").write_text(json.dumps(spec))
        before[out / "spec.json"] = (out / "spec.json").read_bytes()
    with pytest.raises(SweepMismatchError, match={"grid": r"another study \(differs in: grid",
                                                   "seeds": r"differs in: seeds", "fixed": r"differs in: fixed",
                                                   "plant": r"differs in: plant", "chunk": r"chunk=4",
                                                   "version": r"written by lqgltr 0.0.1"}[change]):
        lqgltr.sweep(**{k: v for k, v in kw.items() if k not in ("plant", "grid", "seeds")},
                     plant=kw["plant"], grid=kw["grid"], seeds=kw["seeds"], out=out, progress=False)
    assert {p: p.read_bytes() for p in out.rglob("*") if p.is_file()} == before  # nothing touched


def test_out_without_spec_but_with_parts_is_refused(tmp_path):
    out = tmp_path / "study"
    lqgltr.sweep(paper_plant, {"Ts": [0.5]}, range(2), out=out, progress=False, N=50)
    (out / "spec.json").unlink()
    with pytest.raises(SweepMismatchError, match="no spec.json"):
        lqgltr.sweep(paper_plant, {"Ts": [0.5]}, range(2), out=out, progress=False, N=50)
    with pytest.raises(SweepMismatchError, match="not the directory of a sweep"):
        lqgltr.load_sweep(out)


# ---------------------------------------------------------------------------------------
# summaries


def test_summarize_reports_quantiles_per_point(reference):
    s = lqgltr.summarize(reference, quantiles=(0.1, 0.9, 0.025))
    assert list(s.columns) == ["Ts", "form", "rho", "n", "diverged", "median", "q25", "q75", "iqr",
                               "q10", "q90", "q2.5"]
    assert len(s) == 12 and (s["n"] == 30).all()
    g = reference[(reference["Ts"] == 0.2) & (reference["form"] == "delta") & (reference["rho"] == 1e-2)]
    row = s[(s["Ts"] == 0.2) & (s["form"] == "delta") & (s["rho"] == 1e-2)].iloc[0]
    q = np.quantile(g["var"], [0.5, 0.25, 0.75, 0.1, 0.9, 0.025])
    np.testing.assert_allclose(row[["median", "q25", "q75", "q10", "q90", "q2.5"]].to_numpy(float), q, rtol=0)
    assert row["iqr"] == q[2] - q[1] and row["diverged"] == 0.0
    by_form = lqgltr.summarize(reference, by="form")
    assert by_form["form"].tolist() == ["shift", "delta", "continuous"] and (by_form["n"] == 120).all()
    with pytest.raises(lqgltr.InvalidParameterError):
        lqgltr.summarize(reference, quantiles=(1.5,))


def test_summarize_counts_diverged_runs_as_infinite():
    df = pd.DataFrame({"rho": [0.1] * 4, "seed": range(4), "var": [1.0, 2.0, np.inf, np.inf],
                       "diverged": [False, False, True, True]})
    s = lqgltr.summarize(df).iloc[0]
    assert s["diverged"] == 0.5 and s["q75"] == np.inf and s["iqr"] == np.inf and s["median"] == np.inf
    df["var"] = [1.0, np.inf, np.inf, np.inf]
    s = lqgltr.summarize(df).iloc[0]
    assert s["median"] == np.inf and s["q75"] == np.inf and not np.isnan(s["iqr"])


# ---------------------------------------------------------------------------------------
# no Dask unless asked for; the README's example


def test_the_local_sweep_does_not_import_dask(tmp_path):
    code = textwrap.dedent("""
        import sys, lqgltr
        from lqgltr.paper import paper_plant
        lqgltr.sweep(paper_plant, {"Ts": [0.5]}, 3, out=sys.argv[1], progress=False, N=50)
        bad = sorted(m for m in sys.modules if m.split(".")[0] in ("dask", "distributed"))
        print(bad)
        sys.exit(1 if bad else 0)
    """)
    r = subprocess.run([sys.executable, "-c", code, str(tmp_path / "o")], capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 0, r.stdout + r.stderr


def test_readme_studies_example_runs(tmp_path, monkeypatch):
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    code = re.search(r"## Studies\n.*?```python\n(.*?)```", text, re.S).group(1)
    assert len(code.strip().splitlines()) == 10
    monkeypatch.chdir(tmp_path)
    ns: dict = {}
    exec(compile(code, "README.md", "exec"), ns)
    df, s = ns["df"], ns["s"]
    assert len(df) == 12 * 200 and len(s) == 12 and np.isfinite(s["median"]).all()
    assert_same(ns["same"], df)
    assert sorted(p.name for p in (tmp_path / "study" / "figures").iterdir()) == [
        "var_heatmap_Ts_rho.png", "var_vs_Ts.png", "var_vs_rho.png"]


# ---------------------------------------------------------------------------------------
# on a real Dask cluster: two worker processes on loopback


@pytest.fixture(scope="module")
def cluster():
    distributed = pytest.importorskip("distributed")
    cl = distributed.LocalCluster(n_workers=2, processes=True, threads_per_worker=1, host="127.0.0.1",
                                  dashboard_address=None)
    client = distributed.Client(cl)
    yield cl, client
    client.close()
    cl.close()


@pytest.fixture(scope="module")
def slow_reference():
    return lqgltr.sweep(paper_plant, SLOW_GRID, SLOW_SEEDS, progress=False, chunk=40, **SLOW_FIXED)


def _sweep_tasks_on_scheduler(client):
    return client.run_on_scheduler(
        lambda dask_scheduler: [str(k) for k in dask_scheduler.tasks if str(k).startswith("lqgltr-sweep-chunk-")])


def test_distributed_equals_local(cluster, reference, tmp_path):
    _, client = cluster
    out = tmp_path / "study"
    df = lqgltr.sweep(paper_plant, GRID, SEEDS, client=client, out=out, chunk=25, progress=False, **FIXED)
    assert_same(df, reference)
    assert_same(lqgltr.load_sweep(out), reference)
    assert len(os.listdir(out / "parts")) == 15
    assert_same(lqgltr.sweep(paper_plant, GRID, SEEDS, client=client, threads=2, progress=False, **FIXED),
                reference)


def test_distributed_interrupt_cancels_and_resumes_locally(cluster, reference, tmp_path):
    _, client = cluster
    out = tmp_path / "study"

    def stop(done, total):
        if done == 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        lqgltr.sweep(paper_plant, GRID, SEEDS, client=client, out=out, chunk=20, progress=stop, **FIXED)
    deadline = time.monotonic() + 20
    while _sweep_tasks_on_scheduler(client) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert _sweep_tasks_on_scheduler(client) == []  # the outstanding tasks were cancelled
    assert 2 <= len(os.listdir(out / "parts")) < 18
    assert_same(lqgltr.sweep(paper_plant, GRID, SEEDS, out=out, progress=False, **FIXED), reference)


def test_cli_runs_on_a_scheduler(cluster, tmp_path, capsys):
    cl, _ = cluster
    study = tmp_path / "s.toml"
    study.write_text('seeds = 30\nchunk = 45\n[plant]\nnum = [1, 5]\nden = [1, 6, 11, 6]\nsigma2 = 0.1\n'
                     '[grid]\nTs = [0.5, 0.2]\nform = ["shift", "delta", "continuous"]\nrho = [0.001, 0.01]\n'
                     '[fixed]\nN = 300\nwindow = [101, 300]\n')
    from lqgltr.cli import main

    assert main(["sweep", str(study), "--out", str(tmp_path / "o"), "--scheduler", cl.scheduler_address,
                 "--quiet"]) == 0
    assert "360 runs in" in capsys.readouterr().out
    df = lqgltr.load_sweep(tmp_path / "o")
    ref = lqgltr.sweep(paper_plant, GRID, SEEDS, progress=False, **FIXED)
    assert_same(df, ref)


def test_a_worker_killed_mid_sweep_loses_and_duplicates_nothing(cluster, slow_reference, tmp_path):
    """SIGKILL the process of a worker while it runs a chunk: the scheduler reruns what it
    held elsewhere (its nanny restarts it), and the table is the same, row for row."""
    _, client = cluster
    out = tmp_path / "study"
    pids = client.run(os.getpid)
    killed: dict = {}

    def executing(dask_worker):
        return [str(ts.key) for ts in dask_worker.state.executing]

    def kill_one(done, total):
        if killed:
            return
        deadline = time.monotonic() + 20
        while time.monotonic() < deadline:
            running = client.run(executing)
            busy = [a for a, keys in running.items() if any(k.startswith("lqgltr-sweep-chunk-") for k in keys)]
            if busy:
                break
            time.sleep(0.005)
        addr = busy[0]
        os.kill(pids[addr], signal.SIGKILL)
        killed.update(addr=addr, keys=running[addr], done=done, total=total)

    df = lqgltr.sweep(paper_plant, SLOW_GRID, SLOW_SEEDS, client=client, out=out, chunk=SLOW_CHUNK,
                      progress=kill_one, **SLOW_FIXED)
    assert killed and killed["done"] < killed["total"] - 1, killed  # killed with work left
    assert_same(df, slow_reference)
    assert_same(lqgltr.load_sweep(out), slow_reference)
    assert len(os.listdir(out / "parts")) == killed["total"]
    # the chunk the killed worker was running went to "processing" again: it was rerun
    story = client.run_on_scheduler(lambda dask_scheduler, key: [t[2] for t in dask_scheduler.story(key)],
                                    key=killed["keys"][0])
    assert story.count("processing") >= 2, story
    client.wait_for_workers(2, timeout=60)
    assert pids[killed["addr"]] not in client.run(os.getpid).values()


def test_the_controller_law_is_a_sweep_axis():
    # the predictor-based law (16) next to the filter-based one: each row is monte_carlo's,
    # which is simulate's per seed, and the two laws give different runs
    df = lqgltr.sweep(paper_plant, {"form": ["shift", "delta"], "controller": ["filter", "predictor"]}, 4, Ts=0.5,
                      progress=False, **FIXED)
    assert len(df) == 4 * 4
    for (form, law), g in df.groupby(["form", "controller"], sort=False):
        mc = lqgltr.monte_carlo(paper_plant(0.5), seeds=range(4), form=form, controller=law, **FIXED)
        np.testing.assert_array_equal(g["var"].to_numpy(), mc.var)
        s = lqgltr.simulate(paper_plant(0.5), form=form, controller=law, seed=3, trajectories=False, **FIXED)
        assert mc.var[3] == s.var
    v = df.groupby("controller")["var"].median()
    assert v["predictor"] > 1.5 * v["filter"]  # (16) leaves the one-step prediction in y
