"""The on-disk store of a study: a directory of Parquet parts that :func:`lqgltr.sweep`
writes and :func:`load_sweep` reads back.

``out/spec.json`` holds the study, the lqgltr version, the chunk layout and the column
types, with a checksum of itself; ``out/parts/part-<first row>-<end row>.parquet`` is one
chunk's rows, written atomically, with a manifest in its Parquet metadata (the study's
digest, its rows and chunk, the column types, a SHA-256 of its content). This module
holds the table's schema, the digests, the checks a resumed sweep and :func:`load_sweep`
make of a directory, and the writer's lock (``docs/`` of :func:`lqgltr.sweep`).
"""

from __future__ import annotations

import hashlib
import json
import os
import uuid
import warnings
from typing import TYPE_CHECKING, Any, Callable, Mapping, Optional, Union

import numpy as np

from . import _core
from .errors import (
    InvalidParameterError,
    SweepCorruptError,
    SweepIncompleteError,
    SweepLockedError,
    SweepMismatchError,
    SweepRepairWarning,
)

if TYPE_CHECKING:  # pandas is imported on first use: `import lqgltr` stays light
    import pandas as pd

__all__ = ["load_sweep", "SAFEGUARDS", "MAX_ROWS"]

FORMAT = "lqgltr.sweep/4"

SPEC_FILE = "spec.json"

PARTS_DIR = "parts"

LOCK_FILE = ".lock"

#: Key of a part file's manifest in its Parquet schema metadata.
MANIFEST_KEY = b"lqgltr.part"

#: Safeguard counters, one integer column each (see :mod:`lqgltr.adaptive`), in the
#: core's order. A new counter is a new column: :data:`FORMAT` changes with it.
SAFEGUARDS: tuple[str, ...] = tuple(_core.SAFEGUARDS)

#: The most rows (grid points × seeds) a study has: one float64 column of the table is
#: then at most 1 GiB. Counted before anything of that size is built.
MAX_ROWS = 2**27

_KINDS = {"bool", "boolean", "int64", "Int64", "float64", "str", "json"}

_RESULT_COLUMNS = {"seed": "int64", "var": "float64", "ms": "float64", "ms_u": "float64",
                   "diverged": "bool", "diverged_at": "Int64"}


def _pd():
    import pandas

    return pandas


# ---------------------------------------------------------------------------------------
# the table: its column types as pandas and Arrow types


def _dumps(obj: Any) -> str:
    return json.dumps(obj, sort_keys=True, separators=(",", ":"))


def _dtype(kind: str) -> Any:
    if kind == "str" or kind == "json":
        return _pd().Series(["x"]).dtype  # the default string dtype (object before pandas 3)
    return kind


def _coerce(df: pd.DataFrame, columns: Mapping) -> pd.DataFrame:
    """The table with the sweep's column order and pandas types."""
    pd = _pd()
    out = {}
    for name, kind in columns.items():
        s = df[name]
        if kind in ("str", "json"):
            s = s.astype(object).where(s.notna(), None).astype(_dtype(kind))
        elif kind == "Int64":
            s = s.astype("Int64")
        else:
            s = s.astype(kind)
        out[name] = s.reset_index(drop=True)
    return pd.DataFrame(out)


def _arrow_schema(columns: Mapping) -> Any:
    import pyarrow as pa

    types = {"bool": pa.bool_(), "boolean": pa.bool_(), "int64": pa.int64(), "Int64": pa.int64(),
             "float64": pa.float64(), "str": pa.string(), "json": pa.string()}
    return pa.schema([(name, types[kind]) for name, kind in columns.items()])


def _to_frame(tables: list, columns: Mapping) -> pd.DataFrame:
    """The sweep's table from its parts' Arrow tables, in row order (one function for
    :func:`sweep` and :func:`load_sweep`, so that both return equal frames)."""
    import pyarrow as pa

    schema = _arrow_schema(columns)
    table = pa.concat_tables(tables) if tables else schema.empty_table()
    return _coerce(table.to_pandas(), columns)


# ---------------------------------------------------------------------------------------
# the output directory: spec.json, parts written atomically, resuming


def _atomic_write(path: str, write: Callable) -> None:
    """``write(file)`` into a temporary file next to ``path``, fsync, then rename."""
    d, base = os.path.split(path)
    tmp = os.path.join(d, f".{base}.tmp-{os.getpid()}-{uuid.uuid4().hex[:8]}")
    try:
        with open(tmp, "wb") as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)


def _read_spec(out: str) -> Optional[dict]:
    """The directory's ``spec.json``, validated in full (:func:`_check_spec`); None if
    there is none."""
    path = os.path.join(out, SPEC_FILE)
    if not os.path.lexists(path):
        return None
    try:
        with open(path, encoding="utf-8") as f:
            spec = json.load(f)
    except ValueError as exc:  # invalid JSON or UTF-8
        raise SweepCorruptError(f"{path} is not a sweep spec (unreadable: {str(exc)[:120]})", path=path) from None
    except RecursionError:
        raise SweepCorruptError(f"{path} is not a sweep spec (nested too deeply)", path=path) from None
    except OSError as exc:
        raise SweepCorruptError(f"{path} cannot be read ({type(exc).__name__}: {exc})", path=path) from None
    return _check_spec(spec, path)


def _differences(a: Any, b: Any, path: str = "") -> list:
    if isinstance(a, dict) and isinstance(b, dict):
        out = []
        for k in list(a) + [k for k in b if k not in a]:
            if k not in a or k not in b:
                out.append(f"{path}{k}")
            else:
                out.extend(_differences(a[k], b[k], f"{path}{k}."))
        return out
    return [] if _dumps(a) == _dumps(b) else [path.rstrip(".") or "(all)"]


def _prepare_out(out: str, study: Any, slots: int) -> list:
    """Create ``out`` (spec.json, parts/) or check that it holds ``study`` (a
    ``lqgltr._study_plan._Study``; and take its chunks from it); the names of the part
    files already written."""
    parts = os.path.join(out, PARTS_DIR)
    if os.path.lexists(parts) and not os.path.isdir(parts):
        raise SweepCorruptError(f"{parts} exists and is not a directory", path=parts)
    old = _read_spec(out)
    if old is None:
        study.plan(slots)
        spec = study.spec()
        if os.path.isdir(parts) and any(n.startswith("part-") for n in os.listdir(parts)):
            raise SweepMismatchError(f"{parts} holds part files but {out} has no {SPEC_FILE}: "
                                     "they cannot be attributed to this study; use another directory")
        os.makedirs(parts, exist_ok=True)
        _atomic_write(os.path.join(out, SPEC_FILE),
                      lambda f: f.write((json.dumps(spec, indent=1) + "\n").encode("utf-8")))
        return []
    spec = study.spec()
    if old.get("lqgltr") != spec["lqgltr"]:
        raise SweepMismatchError(
            f"{out} was written by lqgltr {old.get('lqgltr')}, this is {spec['lqgltr']}: results of two versions "
            "may differ, so they are not mixed; use another directory"
        )
    diff = _differences(old.get("study"), spec["study"])
    if diff:
        raise SweepMismatchError(
            f"{out} holds another study (differs in: {', '.join(diff[:8])}{' …' if len(diff) > 8 else ''}); "
            "rerun it with its own spec (spec.json) to resume it, or use another directory"
        )
    old_chunk = old.get("layout", {}).get("chunk")
    if study.chunk is None:
        study.chunk = old_chunk
        study.chunk_seconds = old.get("layout", {}).get("chunk_seconds")
    elif study.chunk != old_chunk:
        raise SweepMismatchError(
            f"{out} was cut into chunks of {old_chunk if old_chunk is not None else 'the default size'}, "
            f"not chunk={study.chunk}: rerun with chunk={old_chunk!r} (the results do not depend on it)"
        )
    os.makedirs(parts, exist_ok=True)
    for name in os.listdir(parts):  # temporaries of an interrupted write
        if name.startswith(".part-") and ".tmp-" in name:
            try:
                os.remove(os.path.join(parts, name))
            except OSError:  # pragma: no cover
                pass
    return sorted(n for n in os.listdir(parts) if n.startswith("part-") and n.endswith(".parquet"))


def _make_out(out: str) -> None:
    """Create the output directory (typed errors: a file in the way, a parent that is a
    file, no permission)."""
    if os.path.lexists(out) and not os.path.isdir(out):
        raise InvalidParameterError(f"out = {out!r} exists and is not a directory")
    try:
        os.makedirs(out, exist_ok=True)
    except OSError as exc:
        raise InvalidParameterError(f"cannot create out = {out!r} ({type(exc).__name__}: {exc})") from None


def _write_part(out: str, filename: str, table: Any, manifest: bytes) -> None:
    """The part file ``filename`` (a chunk's), its manifest in the schema metadata:
    written atomically together."""
    import pyarrow.parquet as pq

    path = os.path.join(out, PARTS_DIR, filename)
    if os.path.isdir(path) and not os.path.islink(path):
        raise SweepCorruptError(f"{path} is a directory where the part file belongs; remove it and rerun", path=path)
    table = table.replace_schema_metadata({MANIFEST_KEY: manifest})
    _atomic_write(path, lambda f: pq.write_table(table, f))


# ---------------------------------------------------------------------------------------
# integrity: digests, part manifests, spec validation, the writer's lock, paths


def _sha(text: str) -> str:
    return hashlib.sha256(text.encode()).hexdigest()


def _spec_digest(spec: Mapping) -> str:
    """The checksum ``spec.json`` carries of everything else in it."""
    return _sha(_dumps({k: v for k, v in spec.items() if k != "digest"}))


def _study_digest(spec: Mapping) -> str:
    """What ties a part to its study: the study document and the lqgltr version."""
    return _sha(_dumps({"lqgltr": spec.get("lqgltr"), "study": spec.get("study")}))


def _table_digest(table: Any) -> str:
    """SHA-256 of a part's content, column by column in schema order: the name, the null
    mask, and the values (numbers as little-endian bytes, strings UTF-8 with lengths)."""
    import pyarrow as pa

    h = hashlib.sha256()
    for name in table.column_names:
        col = table.column(name).combine_chunks()
        h.update(name.encode() + b"\0")
        h.update(np.asarray(col.is_null(), dtype=np.uint8).tobytes())
        if pa.types.is_string(col.type):
            for v in col.to_pylist():
                b = b"" if v is None else v.encode("utf-8", "surrogatepass")
                h.update(len(b).to_bytes(8, "little") + b)
        else:
            dtype = np.uint8 if pa.types.is_boolean(col.type) else col.type.to_pandas_dtype()
            filled = col.fill_null(False if pa.types.is_boolean(col.type) else 0)
            vals = np.asarray(filled.to_numpy(zero_copy_only=False), dtype=dtype)
            h.update(vals.astype(vals.dtype.newbyteorder("<"), copy=False).tobytes())
    return h.hexdigest()


def _check_spec(spec: Any, path: str) -> dict:
    """``spec.json`` validated in full: its checksum, then every field the reader uses."""
    def bad(why):
        return SweepCorruptError(f"{path} is damaged: {why}; it cannot be trusted (use another directory, or "
                                 "restore the file)", path=path)

    fmt = spec.get("format") if isinstance(spec, dict) else None
    if isinstance(fmt, str) and fmt.startswith("lqgltr.sweep/") and fmt != FORMAT:
        raise SweepMismatchError(f"{path} was written by another lqgltr (format {fmt}; this one reads {FORMAT}): "
                                 "run the study into a new directory")
    if fmt != FORMAT:
        raise SweepMismatchError(f"{path} is not a spec of an lqgltr sweep (format {FORMAT})")
    if spec.get("digest") != _spec_digest(spec):
        raise bad("its checksum does not match its content (edited or corrupted)")
    layout = spec.get("layout")
    if not isinstance(layout, dict):
        raise bad("no layout")
    rows, chunk, secs, cols = (layout.get(k) for k in ("rows", "chunk", "chunk_seconds", "columns"))
    if isinstance(rows, bool) or not isinstance(rows, int) or not 1 <= rows <= MAX_ROWS:
        raise bad(f"layout.rows = {rows!r}")
    if chunk is not None and (isinstance(chunk, bool) or not isinstance(chunk, int) or chunk < 1):
        raise bad(f"layout.chunk = {chunk!r}")
    if secs is not None and (isinstance(secs, bool) or not isinstance(secs, (int, float)) or not secs > 0):
        raise bad(f"layout.chunk_seconds = {secs!r}")
    if not isinstance(cols, dict) or not all(isinstance(k, str) and v in _KINDS for k, v in cols.items()):
        raise bad("layout.columns is not a map of column names to types")
    missing = [k for k, v in {**_RESULT_COLUMNS, **{g: "int64" for g in SAFEGUARDS}}.items() if cols.get(k) != v]
    if missing:
        raise bad(f"layout.columns lacks or mistypes {missing[:4]}")
    if not isinstance(spec.get("study"), dict) or not isinstance(spec.get("lqgltr"), str):
        raise bad("no study document or lqgltr version")
    return spec


def _part_span(name: str) -> Optional[tuple[int, int]]:
    """``(start, stop)`` of a part's file name ``part-<start>-<stop>.parquet``, or None."""
    if not (name.startswith("part-") and name.endswith(".parquet")):
        return None
    try:
        r0, r1 = (int(x) for x in name[len("part-"):-len(".parquet")].split("-"))
    except ValueError:
        return None
    return (r0, r1) if 0 <= r0 < r1 else None


def _verify_part(path: str, columns: Mapping, study: str, key: Optional[str] = None) -> Any:
    """The part's Arrow table (without its manifest) once it is verified, else
    :class:`SweepCorruptError` saying what is wrong: unreadable, no manifest, another
    study or chunk (a part copied over another, a foreign part), a row count, schema or
    content checksum that does not match."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    name = os.path.basename(path)

    def bad(why):
        return SweepCorruptError(f"part {name} in {os.path.dirname(path)}: {why}", path=path)

    span = _part_span(name)
    if span is None:
        raise bad("not a part file name")
    if not os.path.isfile(path):
        raise bad("not a regular file (a directory, or a dangling link)")
    try:
        table = pq.read_table(path)
    except (pa.ArrowException, OSError, ValueError) as exc:
        raise bad(f"unreadable ({type(exc).__name__}: {str(exc)[:120]})") from None
    try:
        m = json.loads((table.schema.metadata or {})[MANIFEST_KEY])
    except (KeyError, ValueError):
        raise bad("no manifest (not written by this sweep)") from None
    if not isinstance(m, dict):
        raise bad("the manifest is not a record")
    if m.get("study") != study:
        raise bad("it belongs to another study")
    if (m.get("start"), m.get("stop")) != span:
        raise bad(f"it holds rows {m.get('start')}…{m.get('stop')}, not those of its name (copied over another part?)")
    if key is not None and m.get("chunk") != key:
        raise bad("it holds another chunk of runs than this study's")
    if table.num_rows != span[1] - span[0] or m.get("rows") != table.num_rows:
        raise bad(f"{table.num_rows} rows where {span[1] - span[0]} are due")
    table = table.replace_schema_metadata(None)
    if not table.schema.equals(_arrow_schema(columns)) or m.get("columns") != dict(columns):
        raise bad("its columns or their types differ from the study's")
    if m.get("sha256") != _table_digest(table):
        raise bad("its content does not match its checksum (changed or corrupted)")
    return table


def _out_path(out: Any, what: str = "out") -> str:
    """An output directory path as ``str``: typed errors for the wrong type, bytes, an
    empty string or a NUL."""
    if isinstance(out, bytes) or not isinstance(out, (str, os.PathLike)):
        raise InvalidParameterError(
            f"{what} must be a path (str or os.PathLike of str), got {type(out).__name__} {out!r}"
        )
    path = os.fspath(out)
    if not isinstance(path, str):
        raise InvalidParameterError(f"{what} must be a str path, got {type(path).__name__} {path!r}")
    if path == "":
        raise InvalidParameterError(f"{what} must not be empty (use '.' for the working directory)")
    if "\0" in path:
        raise InvalidParameterError(f"{what} contains a NUL character: {path!r}")
    return path


class _Lock:
    """``out/.lock`` held by the one process writing into a sweep directory: created
    exclusively with this process's pid and host; a lock whose process is gone (same
    host, no such pid) is stale and taken over."""

    def __init__(self, out: str):
        self.path = os.path.join(out, LOCK_FILE)
        self.held = False

    def _owner(self) -> tuple[Optional[int], str]:
        try:
            with open(self.path, encoding="utf-8") as f:
                pid, _, host = f.read().strip().partition(" ")
            return int(pid), host
        except (OSError, ValueError):
            return None, ""

    def __enter__(self):
        import socket

        me = f"{os.getpid()} {socket.gethostname()}"
        for _ in range(2):
            try:
                fd = os.open(self.path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
            except FileExistsError:
                fd = None
            except OSError as exc:  # a read-only directory, no permission
                raise InvalidParameterError(f"cannot write into out = {os.path.dirname(self.path)!r} "
                                            f"({type(exc).__name__}: {exc})") from None
            if fd is None:
                pid, host = self._owner()
                alive = True
                if pid is not None and host == socket.gethostname():
                    try:
                        os.kill(pid, 0)
                    except ProcessLookupError:
                        alive = False
                    except PermissionError:  # another user's live process
                        alive = True
                if alive:
                    who = f"process {pid} on {host}" if pid is not None else "another process"
                    raise SweepLockedError(
                        f"{os.path.dirname(self.path) or '.'} is being written by {who} ({self.path}); one sweep "
                        "at a time per directory (remove the lock file if that process is gone)") from None
                try:
                    os.remove(self.path)  # stale: its process is gone
                except FileNotFoundError:
                    pass
                continue
            with os.fdopen(fd, "w", encoding="utf-8") as f:
                f.write(me + "\n")
            self.held = True
            return self
        raise SweepLockedError(f"cannot take the lock {self.path}")

    def __exit__(self, *exc):
        if self.held:
            try:
                os.remove(self.path)
            except OSError:  # pragma: no cover
                pass
        return False


# ---------------------------------------------------------------------------------------
# reading a study back


def load_sweep(out: Union[str, os.PathLike], *, partial: bool = False) -> pd.DataFrame:
    """Read back the table a :func:`sweep` with ``out=`` wrote.

    Parameters
    ----------
    out : path
        The sweep's directory (``spec.json`` and ``parts/``).
    partial : bool
        Return the rows of the chunks written so far when the sweep has not finished
        (instead of raising).

    Returns
    -------
    pandas.DataFrame
        Equal, column types included, to what :func:`sweep` returned.

    Raises
    ------
    lqgltr.errors.SweepMismatchError
        ``out`` is not a sweep directory (no or an unreadable ``spec.json``).
    lqgltr.errors.SweepCorruptError
        ``spec.json`` or a part fails verification (the message and ``.path`` name it);
        with ``partial=True`` a damaged part is skipped instead, with a
        :class:`~lqgltr.errors.SweepRepairWarning` naming it.
    lqgltr.errors.InvalidParameterError
        ``out`` is not a path.
    lqgltr.errors.SweepIncompleteError
        Chunks are missing and ``partial`` is False.
    """
    out = _out_path(out)
    spec = _read_spec(out) if os.path.isdir(out) else None
    if spec is None:
        raise SweepMismatchError(f"{out!r} is not the directory of a sweep (no {SPEC_FILE})")
    columns = spec["layout"]["columns"]
    rows = spec["layout"]["rows"]
    digest = _study_digest(spec)
    parts_dir = os.path.join(out, PARTS_DIR)
    if os.path.lexists(parts_dir) and not os.path.isdir(parts_dir):
        raise SweepCorruptError(f"{parts_dir} exists and is not a directory", path=parts_dir)
    names = sorted(n for n in os.listdir(parts_dir) if n.startswith("part-")) if os.path.isdir(parts_dir) else []
    spans, skipped = [], []
    for n in names:
        span = _part_span(n)
        if span is None or span[1] > rows:
            raise SweepMismatchError(f"unexpected file {n} in {parts_dir}")
        try:
            table = _verify_part(os.path.join(parts_dir, n), columns, digest)
        except SweepCorruptError as exc:
            if not partial:
                raise
            skipped.append(str(exc))
            continue
        spans.append((span[0], span[1], table))
    spans.sort(key=lambda t: t[:2])
    pos, covered = 0, 0
    for r0, r1, _ in spans:
        if r0 < pos:
            raise SweepCorruptError(f"part files overlap at row {r0} in {parts_dir}", path=parts_dir)
        pos = r1
        covered += r1 - r0
    if skipped:
        warnings.warn(SweepRepairWarning(f"load_sweep skipped {len(skipped)} damaged part(s): " + "; ".join(skipped[:5])
                                         + (" …" if len(skipped) > 5 else "")), stacklevel=2)
    if covered != rows and not partial:
        raise SweepIncompleteError(
            f"{out} holds {covered} of the study's {rows} runs ({len(spans)} parts): rerun the same sweep "
            "to finish it, or load_sweep(..., partial=True)"
        )
    return _to_frame([t for _, _, t in spans], columns)
