"""Inputs are checked before any work, with typed errors: a study that cannot fit, a seed
count beyond what one call runs, a seeds dict with a float, a string or a bool in it, a
table summarize cannot trust, a sampling period that is not a number, a plant name that
is not text, a duck-typed plant with strings for numbers, a client that is not one —
never a MemoryError after minutes, a raw exception, or a value silently coerced."""

from __future__ import annotations

import time

import numpy as np
import pytest

import lqgltr
import lqgltr.adaptive
import lqgltr.quadtank
from lqgltr import _study
from lqgltr.errors import InvalidParameterError, SweepSpecError
from lqgltr.paper import paper_plant

PLANT = paper_plant(0.5)


class _HugeLen:
    """An iterable that claims more entries than sys.maxsize."""

    def __iter__(self):
        return iter(range(3))

    def __len__(self):
        return 2**70


@pytest.mark.parametrize("seeds", [range(10**12), range(2**64), range(0, 2**70, 3),
                                   np.arange(lqgltr.adaptive.MAX_SEEDS + 1)])
def test_monte_carlo_counts_the_seeds_before_building_them(seeds):
    t0 = time.perf_counter()
    with pytest.raises(InvalidParameterError, match="more than one monte_carlo call runs"):
        lqgltr.monte_carlo(PLANT, seeds=seeds, N=10)
    assert time.perf_counter() - t0 < 5.0  # refused, not run or built


def test_monte_carlo_refuses_a_len_beyond_sys_maxsize_and_an_endless_iterator():
    with pytest.raises(InvalidParameterError, match="more than one monte_carlo call runs"):
        lqgltr.monte_carlo(PLANT, seeds=_HugeLen(), N=10)
    with pytest.raises(InvalidParameterError, match="more than"):
        lqgltr.monte_carlo(PLANT, seeds=iter(range(lqgltr.adaptive.MAX_SEEDS + 5)), N=10)


def test_multivariable_monte_carlo_counts_its_seeds_the_same_way():
    plant = lqgltr.quadtank.arx_plant("P-", Ts=5.0, sigma2=0.01)
    with pytest.raises(InvalidParameterError, match="more than one monte_carlo call runs"):
        lqgltr.monte_carlo(plant, seeds=range(10**12), N=10)


@pytest.mark.parametrize("seeds", [2**63, 10**12, _study.MAX_ROWS + 1, range(10**12), {"stop": 10**12}])
def test_sweep_refuses_more_rows_than_a_study_holds(seeds):
    t0 = time.perf_counter()
    with pytest.raises(SweepSpecError, match="134217728|more than a study holds"):
        lqgltr.sweep(PLANT, {"form": ["shift"]}, seeds=seeds, N=20, progress=False)
    assert time.perf_counter() - t0 < 5.0


def test_sweep_counts_the_grid_before_building_it():
    t0 = time.perf_counter()
    with pytest.raises(SweepSpecError, match="rows, more than a study holds"):
        lqgltr.sweep(PLANT, {"N": list(range(20, 10**4 + 20)), "rho": [0.0] * 10**4}, seeds=10, progress=False)
    assert time.perf_counter() - t0 < 5.0


@pytest.mark.parametrize("seeds, match", [
    ({"stop": 5.7}, "must be an integer, got float"),
    ({"stop": "5"}, "must be an integer, got str"),
    ({"stop": True}, "must be an integer, got bool"),
    ({"stop": float("nan")}, "must be an integer"),
    ({"stop": float("inf")}, "must be an integer"),
    ({"start": 1, "stop": 5, "step": 0}, "must not be 0"),
    ({"start": 0.5, "stop": 5}, "must be an integer"),
    (0, "between 1 and"),
    ({"stop": 0}, "empty"),
])
def test_seeds_dicts_are_not_coerced(seeds, match):
    with pytest.raises(SweepSpecError, match=match):
        lqgltr.sweep(PLANT, {"form": ["shift"]}, seeds=seeds, N=20, progress=False)


def test_a_seeds_dict_and_a_descending_range_run_the_seeds_they_name():
    df = lqgltr.sweep(PLANT, {"form": ["shift"]}, seeds={"start": 2, "stop": 11, "step": 4}, N=30, progress=False)
    assert df["seed"].tolist() == [2, 6, 10]
    df = lqgltr.sweep(PLANT, {"form": ["shift"]}, seeds=range(5, 0, -2), N=30, progress=False)
    assert df["seed"].tolist() == [5, 3, 1]


# --------------------------------------------------------------------------------------
# summarize checks what it is given
# --------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def table():
    return lqgltr.sweep(PLANT, {"form": ["shift", "delta"]}, seeds=4, N=60, progress=False)


@pytest.mark.parametrize("kw, match", [
    (dict(df=None), "DataFrame"),
    (dict(quantiles=0.5), "sequence"),
    (dict(quantiles="0.5"), "sequence"),
    (dict(quantiles=[10**400]), r"\[0, 1\]"),
    (dict(quantiles=[1.5]), r"\[0, 1\]"),
    (dict(quantiles=[True]), r"\[0, 1\]"),
    (dict(value="nope"), "not a column"),
    (dict(by=["nope"]), "not columns"),
])
def test_summarize_refuses_what_is_not_a_sweep_summary(table, kw, match):
    kw = dict(kw)
    df = kw.pop("df", table)
    with pytest.raises(InvalidParameterError, match=match):
        lqgltr.summarize(df, **kw)


def test_summarize_refuses_a_table_without_diverged_or_with_nan(table):
    with pytest.raises(InvalidParameterError, match="diverged"):
        lqgltr.summarize(table.drop(columns="diverged"))
    bad = table.copy()
    bad.loc[2, "var"] = np.nan
    with pytest.raises(InvalidParameterError, match="NaN"):
        lqgltr.summarize(bad)
    # a diverged run (+inf) is a value, not damage
    ok = table.copy()
    ok.loc[0, "var"] = np.inf
    assert lqgltr.summarize(ok)["n"].tolist() == [4, 4]


# --------------------------------------------------------------------------------------
# interop, plants, clients
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize("Ts", ["0.5", True, "abc", [0.5], 10**400, -1.0, 0.0, float("nan")])
def test_from_control_takes_a_real_positive_sampling_period_only(Ts):
    import control as ct

    from lqgltr import interop

    sys = ct.tf([0.1, 0.07], [1, -1.2, 0.44], True)
    with pytest.raises((InvalidParameterError, lqgltr.NonFiniteError)):
        interop.from_control(sys, Ts=Ts)
    assert interop.from_control(sys, Ts=0.5).Ts == 0.5


def test_a_plant_name_that_is_not_text_is_refused_before_any_run(tmp_path):
    with pytest.raises(SweepSpecError, match="surrogate"):
        lqgltr.sweep({"\ud800": PLANT}, {"form": ["shift"]}, seeds=2, N=20, out=tmp_path / "s", progress=False)
    assert not (tmp_path / "s" / "parts").exists() or not list((tmp_path / "s" / "parts").iterdir())


@pytest.mark.parametrize("field, value, match", [("a", "x", "numeric"), ("sigma2", "0.1", "real number"),
                                                 ("Ts", "0.5", "real number"), ("b", [], "at least one")])
def test_a_duck_typed_plant_is_checked_as_the_armax_class_checks(field, value, match):
    import types

    kw = dict(a=list(PLANT.a), b=list(PLANT.b), c=[], sigma2=0.1, Ts=0.5)
    kw[field] = value
    plant = types.SimpleNamespace(**kw)
    with pytest.raises(InvalidParameterError, match=match):
        lqgltr.sweep(plant, {"form": ["shift"]}, seeds=2, N=20, progress=False)


def test_an_object_that_is_not_a_dask_client_is_refused():
    class NotAClient:
        def map(self):
            pass

        def cancel(self):
            pass

        def nthreads(self):
            return 5  # not a mapping worker -> threads

    for client in (object(), NotAClient()):
        with pytest.raises(InvalidParameterError, match="dask.distributed.Client"):
            lqgltr.sweep(PLANT, {"form": ["shift"]}, seeds=2, N=20, client=client, progress=False)


# --------------------------------------------------------------------------------------
# the command line: exit 2 with a message, never a traceback or a silent 0
# --------------------------------------------------------------------------------------

_TF = "seeds = 3\n[plant]\nnum = [1, 5]\nden = [1, 6, 11, 6]\n[grid]\nTs = [0.5]\n"


@pytest.mark.parametrize("text, match", [
    (b"\xff\xfe not utf-8", "not valid TOML"),
    (("a = " + "[" * 3000 + "]" * 3000).encode(), "not valid TOML"),
    (_TF.replace("num = [1, 5]", "num = 5").encode(), "num must be a list"),
    (_TF.replace("den = [1, 6, 11, 6]", "den = 1.5").encode(), "den must be a list"),
    (_TF.replace("num = [1, 5]", 'num = ["a"]').encode(), "plant"),
    ((_TF + "[fixed]\nthreads = 2\n").encode(), "--threads option"),
    ((_TF + "[fixed]\nplant = 2\n").encode(), r"\[plant\]"),
    (_TF.replace("seeds = 3", "seeds = 1000000000000000").encode(), "seeds"),
])
def test_a_bad_study_file_exits_2_with_a_message(tmp_path, capsys, text, match):
    from lqgltr.cli import main as cli_main

    study = tmp_path / "study.toml"
    study.write_bytes(text)
    assert cli_main(["sweep", str(study), "--out", str(tmp_path / "out"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    assert __import__("re").search(match, err), err


def test_a_scheduler_that_is_not_an_address_exits_2(tmp_path, capsys):
    from lqgltr.cli import main as cli_main

    study = tmp_path / "study.toml"
    study.write_text(_TF)
    assert cli_main(["sweep", str(study), "--out", str(tmp_path / "o"), "--scheduler", "garbage://x",
                     "--timeout", "2"]) == 2
    assert "cannot reach the scheduler" in capsys.readouterr().err


@pytest.mark.parametrize("args, match", [(["--threads", "100000"], "threads must be between"),
                                         (["--seeds", "100000000000"], "seeds must be between")])
def test_reproduce_checks_threads_and_seeds_before_any_run(tmp_path, capsys, args, match):
    from lqgltr.cli import main as cli_main

    t0 = time.perf_counter()
    assert cli_main(["reproduce", "--out", str(tmp_path / "r"), "--quiet", *args]) == 2
    assert match in capsys.readouterr().err
    assert time.perf_counter() - t0 < 5.0


def test_reproduce_passes_its_threads_to_the_monte_carlo_runs(monkeypatch, tmp_path):
    from lqgltr import paper

    seen = []
    real = paper.monte_carlo

    def spy(*a, **kw):
        seen.append(kw.get("threads"))
        return real(*a, **kw)

    monkeypatch.setattr(paper, "monte_carlo", spy)
    paper.reproduce(out=str(tmp_path / "r"), seeds=2, sensitivity=False, ltr_figures=False, progress=False,
                    threads=1, fast_sampling_seeds=1, robustness=False)
    assert seen and set(seen) == {1}
