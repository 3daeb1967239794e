"""A sweep directory that is never silently wrong.

Each kind of damage is applied to a finished ``lqgltr.sweep(..., out=d)`` directory and
must be detected: a resumed sweep runs the damaged chunks again (and says so) and
returns the same table as an undamaged run; ``load_sweep`` raises a typed error naming
the part (or, with ``partial=True``, skips it and says which); ``lqgltr sweep --plot``
exits 2 with a message. Never a silently different table, never a raw exception.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import warnings

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

import lqgltr
from lqgltr import _study_store
from lqgltr.cli import main as cli_main
from lqgltr.errors import (
    InvalidParameterError,
    SweepCorruptError,
    SweepLockedError,
    SweepMismatchError,
    SweepRepairWarning,
)
from lqgltr.paper import paper_plant

# the module fixture runs a reference sweep: under pytest-xdist
# ("-n auto --dist loadgroup", as CI runs) one worker runs the whole module, so that
# happens once
pytestmark = pytest.mark.xdist_group("sweep_damage")

GRID = {"Ts": [0.5], "form": ["shift", "delta"]}
SEEDS = range(6)
KW = dict(N=60, chunk=3, progress=False)


@pytest.fixture(scope="module")
def reference():
    return lqgltr.sweep(paper_plant, GRID, SEEDS, **KW)


@pytest.fixture
def done(tmp_path, reference):
    out = tmp_path / "study"
    df = lqgltr.sweep(paper_plant, GRID, SEEDS, out=out, **KW)
    pd.testing.assert_frame_equal(df, reference, check_exact=True)
    return out


def _parts(out):
    return sorted((out / "parts").iterdir())


def _rewrite(path, change):
    """Rewrite a part with ``change(table) -> table``, keeping its manifest."""
    t = pq.read_table(path)
    meta = t.schema.metadata
    t = change(t.replace_schema_metadata(None))
    pq.write_table(t.replace_schema_metadata(meta), path)


def _set_column(name, values_of):
    def change(t):
        i = t.column_names.index(name)
        kind = t.schema.field(name).type
        return t.set_column(i, pa.field(name, kind), pa.array(values_of(t.column(name).to_pylist()), type=kind))
    return change


def _damage(kind, out, tmp_path):
    p = _parts(out)
    if kind == "copied-over":
        shutil.copyfile(p[0], p[1])
    elif kind == "truncated":
        p[1].write_bytes(p[1].read_bytes()[:-40])
    elif kind == "lengthened":
        p[1].write_bytes(p[1].read_bytes() + b"\0" * 64)
    elif kind == "garbage":
        p[1].write_bytes(os.urandom(300))
    elif kind == "empty":
        p[1].write_bytes(b"")
    elif kind == "nan-var":
        _rewrite(p[1], _set_column("var", lambda v: [float("nan")] + v[1:]))
    elif kind == "float32-var":
        _rewrite(p[1], lambda t: t.set_column(t.column_names.index("var"), "var", t.column("var").cast(pa.float32())))
    elif kind == "bit-flip":
        _rewrite(p[1], _set_column("unstable_zero", lambda v: [v[0] ^ 1] + v[1:]))
    elif kind == "rows-dropped":
        _rewrite(p[1], lambda t: t.slice(0, t.num_rows - 1))
    elif kind == "no-manifest":
        t = pq.read_table(p[1]).replace_schema_metadata(None)
        pq.write_table(t, p[1])
    elif kind == "foreign":
        other = tmp_path / "other"
        lqgltr.sweep(paper_plant, GRID, SEEDS, out=other, **dict(KW, N=61))
        shutil.copyfile(_parts(other)[1], p[1])
    elif kind == "directory":
        p[1].unlink()
        p[1].mkdir()
    elif kind == "dangling-link":
        p[1].unlink()
        os.symlink(tmp_path / "nowhere.parquet", p[1])
    else:  # pragma: no cover
        raise AssertionError(kind)
    return p[1].name


KINDS = ["copied-over", "truncated", "lengthened", "garbage", "empty", "nan-var", "float32-var", "bit-flip",
         "rows-dropped", "no-manifest", "foreign", "directory", "dangling-link"]


@pytest.mark.parametrize("kind", KINDS)
def test_load_sweep_refuses_a_damaged_part_and_names_it(kind, done, tmp_path):
    name = _damage(kind, done, tmp_path)
    with pytest.raises(SweepCorruptError, match=name) as info:
        lqgltr.load_sweep(done)
    assert info.value.path.endswith(name)


@pytest.mark.parametrize("kind", KINDS)
def test_load_sweep_partial_skips_a_damaged_part_and_says_which(kind, done, tmp_path, reference):
    name = _damage(kind, done, tmp_path)
    with pytest.warns(SweepRepairWarning, match=name):
        df = lqgltr.load_sweep(done, partial=True)
    assert len(df) == len(reference) - 3  # that chunk's 3 rows, no others
    kept = reference.drop(index=range(3, 6)).reset_index(drop=True)
    pd.testing.assert_frame_equal(df, kept, check_exact=True)


@pytest.mark.parametrize("kind", KINDS)
def test_a_resumed_sweep_runs_a_damaged_part_again(kind, done, tmp_path, reference):
    name = _damage(kind, done, tmp_path)
    if kind == "directory":  # a directory is not removed for the user: a typed error says so
        with pytest.warns(SweepRepairWarning), pytest.raises(SweepCorruptError, match="is a directory"):
            lqgltr.sweep(paper_plant, GRID, SEEDS, out=done, **KW)
        shutil.rmtree(done / "parts" / name)
        df = lqgltr.sweep(paper_plant, GRID, SEEDS, out=done, **KW)
    else:
        with pytest.warns(SweepRepairWarning, match=name):
            df = lqgltr.sweep(paper_plant, GRID, SEEDS, out=done, **KW)
    pd.testing.assert_frame_equal(df, reference, check_exact=True)
    pd.testing.assert_frame_equal(lqgltr.load_sweep(done), reference, check_exact=True)


@pytest.mark.parametrize("kind", ["bit-flip", "copied-over", "garbage"])
def test_the_cli_exits_2_on_a_damaged_directory(kind, done, tmp_path, capsys):
    name = _damage(kind, done, tmp_path)
    assert cli_main(["sweep", "--plot", str(done), "--out", str(tmp_path / "figs")]) == 2
    err = capsys.readouterr().err
    assert name in err and "Traceback" not in err


def _edit_spec(out, edit, *, keep_digest=False):
    spec = json.loads((out / "spec.json").read_text())
    edit(spec)
    if keep_digest:  # a hand-made spec with a valid checksum: the fields are checked too
        spec["digest"] = _study_store._spec_digest(spec)
    (out / "spec.json").write_text(json.dumps(spec))


@pytest.mark.parametrize("edit", [
    lambda s: s["layout"].__setitem__("chunk", -1),
    lambda s: s["layout"]["columns"].pop("var"),
    lambda s: s["layout"].__setitem__("rows", 11),
    lambda s: s["study"]["seeds"].__setitem__("stop", 5),
    lambda s: s.pop("digest"),
])
def test_an_edited_spec_is_refused(edit, done):
    _edit_spec(done, edit)
    with pytest.raises(SweepCorruptError, match="spec.json is damaged"):
        lqgltr.load_sweep(done)
    with pytest.raises(SweepCorruptError, match="spec.json is damaged"):
        lqgltr.sweep(paper_plant, GRID, SEEDS, out=done, **KW)


@pytest.mark.parametrize("edit, match", [
    (lambda s: s["layout"].__setitem__("chunk", -1), "layout.chunk"),
    (lambda s: s["layout"]["columns"].pop("var"), "lacks or mistypes"),
    (lambda s: s["layout"].__setitem__("rows", "12"), "layout.rows"),
    (lambda s: s["layout"].__setitem__("columns", []), "layout.columns"),
    (lambda s: s.__setitem__("layout", None), "no layout"),
])
def test_a_spec_with_a_valid_checksum_is_still_checked_field_by_field(edit, match, done):
    _edit_spec(done, edit, keep_digest=True)
    with pytest.raises(SweepCorruptError, match=match):
        lqgltr.load_sweep(done)


@pytest.mark.parametrize("content", [b"\xff\xfe not utf-8", b"[" * 100000, b"{}", b"null", b"12"])
def test_an_unreadable_spec_is_a_typed_error(content, done):
    (done / "spec.json").write_bytes(content)
    with pytest.raises(SweepMismatchError):
        lqgltr.load_sweep(done)
    with pytest.raises(SweepMismatchError):
        lqgltr.sweep(paper_plant, GRID, SEEDS, out=done, **KW)


def test_a_second_writer_is_refused_and_a_stale_lock_is_taken_over(done, reference):
    import socket

    lock = done / _study_store.LOCK_FILE
    assert not lock.exists()  # released after the sweep
    lock.write_text(f"{os.getpid()} {socket.gethostname()}\n")  # a live process: this one
    with pytest.raises(SweepLockedError, match=str(os.getpid())):
        lqgltr.sweep(paper_plant, GRID, SEEDS, out=done, **KW)
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    lock.write_text(f"{int(dead.stdout)} {socket.gethostname()}\n")  # its process has exited: stale
    df = lqgltr.sweep(paper_plant, GRID, SEEDS, out=done, **KW)
    pd.testing.assert_frame_equal(df, reference, check_exact=True)
    assert not lock.exists()


@pytest.mark.parametrize("out, exc", [
    (123, InvalidParameterError), (b"study", InvalidParameterError), ("", InvalidParameterError),
    ("a\0b", InvalidParameterError), (None, InvalidParameterError),
])
def test_bad_paths_are_typed_errors(out, exc):
    if out is not None:
        with pytest.raises(exc):
            lqgltr.sweep(paper_plant, GRID, SEEDS, out=out, **KW)
    with pytest.raises(exc):
        lqgltr.load_sweep(out)


def test_a_file_in_the_way_is_a_typed_error(tmp_path):
    f = tmp_path / "file"
    f.write_text("x")
    with pytest.raises(InvalidParameterError, match="not a directory"):
        lqgltr.sweep(paper_plant, GRID, SEEDS, out=f, **KW)
    with pytest.raises(InvalidParameterError, match="cannot create"):
        lqgltr.sweep(paper_plant, GRID, SEEDS, out=f / "sub", **KW)
    d = tmp_path / "d"
    d.mkdir()
    (d / "parts").write_text("x")
    with pytest.raises(SweepCorruptError, match="not a directory"):
        lqgltr.sweep(paper_plant, GRID, SEEDS, out=d, **KW)


def test_an_undamaged_directory_reads_back_bit_for_bit(done, reference):
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no repair warning on a healthy directory
        pd.testing.assert_frame_equal(lqgltr.load_sweep(done), reference, check_exact=True)
        df = lqgltr.sweep(paper_plant, GRID, SEEDS, out=done, **KW)
    pd.testing.assert_frame_equal(df, reference, check_exact=True)
    assert np.array_equal(df["var"].to_numpy(), reference["var"].to_numpy())


def test_a_store_of_an_earlier_format_is_refused_naming_it(done):
    # studies written before the `fallback` and the `fragile_design` counts joined the
    # safeguard columns
    for old in ("lqgltr.sweep/2", "lqgltr.sweep/3"):
        _edit_spec(done, lambda s, old=old: s.__setitem__("format", old), keep_digest=True)
        with pytest.raises(SweepMismatchError, match=rf"format {old}; this one reads lqgltr.sweep/4"):
            lqgltr.load_sweep(done)


def test_the_table_has_one_column_per_safeguard(done):
    df = lqgltr.load_sweep(done)
    assert set(_study_store.SAFEGUARDS) <= set(df.columns) and "fallback" in df.columns
    assert (df["fallback"] >= 0).all()
