"""Studies at scale: :func:`sweep` runs a grid of loop configurations × seeds as a table.

The paper's own question (section 7: how the output variance of the adaptive LQG/LTR
loop depends on ``Ts``, ``ρ`` and the formulation) is a grid; an answer worth quoting
is hundreds or thousands of seeds per point. :func:`sweep` runs such a study on the
cores of this machine or on a Dask distributed cluster, writes it as a Parquet dataset
it can resume, and returns one row per (grid point, seed). :func:`summarize` reduces it
to medians, IQRs and quantiles per grid point; :func:`load_sweep` reads a written one
back.

How a study is cut into work
----------------------------
The result table has one row per (grid point, seed): the points in grid order, the seeds
in the order given, seeds fastest. A *chunk* is a block of consecutive rows: a block of
seeds of one point, or several whole points when they are cheap. Each chunk is one call
of :func:`run_chunk` — a pure, top-level function of a small spec (plant description,
keywords, seed range), never of data — which runs :func:`lqgltr.monte_carlo` once per
grid point it covers. Locally the chunks run one after another, each on all cores;
with ``client=`` they are Dask tasks, one core each, and a task lost with its worker is
rerun by the scheduler. With ``out=`` each finished chunk is one Parquet part, written
atomically, so a stopped sweep resumes where it stopped.

Every run depends on its grid point and seed only (``lqgltr.monte_carlo`` seeds the
plant noise and the probing input from the seed, and starts every run from a fresh plant
and controller), so the table is the same, bit for bit, for any chunk size, thread or
worker count, locally or on a cluster, in one go or resumed.

Where each part lives
---------------------
This module runs a study (:func:`sweep`, locally or on Dask). The study's plan — plants,
grid points, seeds, schema, chunks — and the unit of work :func:`run_chunk` are in
``lqgltr._study_plan``; the Parquet store (spec, parts, manifests, digests, the lock,
resuming, :func:`load_sweep`) in ``lqgltr._study_store``; :func:`summarize` in
``lqgltr._study_summary``; the TOML study files (:func:`load_study`) in
``lqgltr._study_toml``. Their public names are imported here as well.
"""

from __future__ import annotations

import os
import warnings
from typing import TYPE_CHECKING, Any, Callable, Iterable, Mapping, Optional, Sequence, Union, cast

from ._study_plan import (
    CHUNK_SECONDS,
    KEYWORDS,
    MIN_CHUNK_SECONDS,
    _Chunk,
    _Study,
    build_plant,
    describe_plant,
    run_chunk,
)
from ._study_store import (
    MAX_ROWS,
    PARTS_DIR,
    SAFEGUARDS,
    _Lock,
    _make_out,
    _out_path,
    _prepare_out,
    _to_frame,
    _verify_part,
    _write_part,
    load_sweep,
)
from ._study_summary import summarize
from ._study_toml import TransferFunctionPlant, load_study
from ._validate import _index
from .config import LoopConfig
from .errors import InvalidParameterError, SweepCorruptError, SweepMismatchError, SweepRepairWarning

if TYPE_CHECKING:  # pandas is imported on first use: `import lqgltr` stays light
    import pandas as pd

__all__ = ["sweep", "load_sweep", "summarize", "load_study", "run_chunk", "KEYWORDS", "SAFEGUARDS", "MAX_ROWS",
           "CHUNK_SECONDS", "MIN_CHUNK_SECONDS", "describe_plant", "build_plant", "TransferFunctionPlant"]

_RETRIES = 3


def sweep(
    plant: Any,
    grid: Union[Mapping[str, Sequence], Sequence[Mapping]],
    seeds: Union[int, range, Iterable[int]],
    *,
    client: Any = None,
    out: Optional[Union[str, os.PathLike]] = None,
    chunk: Optional[int] = None,
    progress: Union[bool, Callable[[int, int], None]] = True,
    threads: Optional[int] = None,
    config: Optional[LoopConfig] = None,
    **fixed: Any,
) -> pd.DataFrame:
    """Run the adaptive loop over a grid of configurations × seeds; one row per run.

    Each (grid point, seed) is one run of :func:`lqgltr.monte_carlo` (the paper's
    simulation study of section 7 is one such grid: ``Ts × ρ × form``). The runs are
    cut into chunks that run on this machine's cores or, with ``client``, as tasks of a
    Dask distributed cluster; with ``out`` they are written as they finish, and a
    stopped sweep resumes. The numbers depend on (grid point, seed) only: identical, bit
    for bit, for any ``chunk``, ``threads``, cluster or interruption.

    Parameters
    ----------
    plant : plant, callable or dict
        The true system, as :func:`lqgltr.simulate` takes it: an :class:`lqgltr.ARMAX`,
        an :class:`lqgltr.DiscreteStateSpace` (one ``Ts``: they cannot follow a ``Ts``
        axis), or a continuous :class:`lqgltr.StateSpace`, which is discretised by ZOH at
        each point's ``Ts`` (with white measurement noise, variance ``sigma2``). A
        function ``Ts -> plant`` is called once per ``Ts`` of the grid (on this machine:
        the workers get the resulting plant): :func:`lqgltr.paper.paper_plant` is the
        paper's ARX plant (41) at any ``Ts``, the ZOH of
        ``G(s) = (s+5)/((s+1)(s+2)(s+3))`` with equation noise ``σe² = 0.1``. A dict
        ``name -> plant`` runs the grid on each and adds a ``plant`` column (outermost).
    grid : dict of lists, or list of dicts
        Keywords of :func:`lqgltr.monte_carlo` (``form``, ``Ts``, ``rho``, ``order``,
        ``forgetting``, ``P0``, ``method``, ``nc``, ``N``, ``window``, ``sigma2``, ...; see
        ``lqgltr._study.KEYWORDS``). A dict runs the Cartesian product of its lists, the last key
        fastest; a list of dicts runs exactly those points (a keyword a point leaves out
        takes the default, and its cell is missing). ``{}`` is one point.
    seeds : int, range, dict or iterable of int
        The seeds of every point (``n`` means ``range(n)``, ``{"start", "stop", "step"}``
        a range, each an ``int``); integers in ``0 … 2**63-1``. Points × seeds is at most
        ``lqgltr._study.MAX_ROWS`` (``2**27`` rows, 1 GiB a column), counted before the grid or
        the seeds are built.
        The same seeds at every point: differences between points are not seed noise.
    client : dask.distributed.Client, optional
        Run the chunks as tasks on this client's cluster (lqgltr, the same version,
        installed on the workers; ``pip install 'lqgltr[dask]'``). Each task runs on one
        core (``threads=1``) unless ``threads`` says otherwise. Without it the sweep runs
        here, chunk after chunk, each on all cores, and Dask is not imported.
    out : path, optional
        Directory of the results: ``spec.json`` (the study, the lqgltr version, the chunk
        size and the column types) and ``parts/part-<first row>-<end row>.parquet``, one
        Parquet file per chunk, each written to a temporary file and renamed when
        complete, with a manifest in its Parquet metadata (the study's checksum, its rows
        and chunk, the column types and a SHA-256 of its content); ``spec.json`` carries a
        checksum of itself. Running the same study into the same directory again runs
        only the chunks not yet written (after Ctrl-C, a crash or a lost cluster) and
        those whose part fails verification (warning
        :class:`~lqgltr.errors.SweepRepairWarning`); another study is refused. Read it
        with :func:`load_sweep` or any Parquet reader
        (``pandas.read_parquet(out + "/parts")``). One writer at a time: ``out/.lock``
        names it (a lock whose process is gone is taken over).
    chunk : int, optional
        Runs per chunk (a chunk is a block of consecutive rows: seeds of one point, or
        several whole points). Default: cut by estimated cost (a table of the loop's
        cost per sample by formulation), ``CHUNK_SECONDS`` (1 s) of single-core work
        per chunk, or less for a small study so that there are 4 chunks per worker
        thread (4 locally), but not less than ``MIN_CHUNK_SECONDS`` (0.5 s). The
        scheduling overhead is then a few per cent at most (BENCHMARKS.md, "Studies"). A
        resumed sweep keeps the chunks it was started with.
    progress : bool or callable
        Show a progress bar on stderr (runs done of all the study's runs, the rate in
        runs per second, ETA), or call ``progress(done, total)`` after each chunk, in
        chunks.
    threads : int, optional
        Rust threads per chunk (default: all cores locally, 1 per Dask task).
    config : lqgltr.LoopConfig, optional
        The loop's settings at every point: a fixed keyword replaces the config's field,
        and a grid axis replaces it at each point (``dataclasses.replace``: the merged
        settings are checked as a new :class:`~lqgltr.LoopConfig`). A point of a list
        that leaves an axis out runs the config's value, which its cell shows. The study
        is the one of the config's fields as fixed keywords (the same table, and either
        resumes the other's ``out``).
    **fixed
        Keywords applied at every point (not columns of the result).

    Returns
    -------
    pandas.DataFrame
        One row per (grid point, seed), points in grid order. Columns: ``plant`` (for a
        dict of plants), one per grid keyword (numbers as ``float64``, integers as
        ``int64``, strings, booleans; lists such as ``window`` as their JSON text), then
        ``seed`` (int64), ``var`` (variance of ``y`` over the window), ``ms``, ``ms_u``
        (mean squares of ``y`` and ``u``; all three ``+inf`` for a diverged run),
        ``diverged`` (bool), ``diverged_at`` (Int64, the sample at which ``|y|`` left
        1e100, missing otherwise) and one int64 column per safeguard counter
        (``lqgltr._study.SAFEGUARDS``, explained in :mod:`lqgltr.adaptive`). A study with
        ``telemetry=k`` (fixed, or on some of the points) adds ``min_disk_margin`` and
        ``share_below_margin`` (float64; NaN at the points without telemetry), each
        run's robustness summary of :func:`lqgltr.monte_carlo`. A study with
        ``switch_measures`` (``True``, an :class:`lqgltr.SwitchMeasures` or a dict
        ``{"band": ..., "window": ...}``, fixed or per point, on a
        :class:`~lqgltr.PlantSchedule` that switches) adds ``peak_after_switch``,
        ``recovery_time`` and ``b1_error`` (float64; NaN at the points without them):
        each run's largest peak, longest recovery and last ``b1_error``, as in
        :meth:`lqgltr.MonteCarloResult.to_pandas`.

    Raises
    ------
    lqgltr.errors.SweepSpecError
        Before any run: an unknown keyword, an empty axis, a value of the wrong type, no
        seeds, or a point :func:`lqgltr.monte_carlo` would refuse
        (``form="continuous"`` with ``rho=0``, ``Ts`` against a discrete plant's, ...);
        the message names the grid point, ``.index`` and ``.point`` hold it.
    lqgltr.errors.SweepMismatchError
        ``out`` holds another study, chunk size or lqgltr version; or a worker runs
        another lqgltr version.
    lqgltr.errors.SweepCorruptError
        ``spec.json`` is damaged (its checksum or a field), or a directory stands where a
        part file belongs.
    lqgltr.errors.SweepLockedError
        Another live process is writing into ``out``.
    lqgltr.errors.InvalidParameterError
        ``out`` is not a path (a number, bytes, empty, a NUL), is a file, or cannot be
        created.
    KeyboardInterrupt
        Ctrl-C: the running chunk stops within a fraction of a second (Dask: the
        outstanding tasks are cancelled); every chunk already written stays.

    Examples
    --------
    >>> import lqgltr
    >>> from lqgltr.paper import paper_plant
    >>> df = lqgltr.sweep(paper_plant, {"Ts": [0.5, 0.2], "form": ["shift", "delta"]}, seeds=20,
    ...                   progress=False)
    >>> df.shape
    (80, 20)
    """
    study = _Study(plant, grid, seeds, fixed, chunk, config)
    if threads is not None:
        threads = _index("threads", threads)  # its range is checked by the core
    if client is not None:
        if not all(callable(getattr(client, m, None)) for m in ("map", "cancel", "nthreads")):
            raise InvalidParameterError(f"client must be a dask.distributed.Client, got {type(client).__name__}")
        if threads is None:
            threads = 1
    out = None if out is None else _out_path(out)
    slots = 1 if client is None else max(1, _client_threads(client) // cast(int, threads))  # set above
    if out is None:
        study.plan(slots)
        return _run_study(study, None, [], client, threads, progress)
    _make_out(out)
    with _Lock(out):  # one writer per directory
        done_names = _prepare_out(out, study, slots)
        return _run_study(study, out, done_names, client, threads, progress)


def _client_threads(client: Any) -> int:
    """The worker threads of a Dask client's cluster (typed error for anything else)."""
    try:
        n = sum(int(v) for v in client.nthreads().values())
    except Exception as exc:  # not a dask client after all: say so, not its internals
        raise InvalidParameterError(f"client must be a dask.distributed.Client; nthreads() gave "
                                    f"{type(exc).__name__}: {exc}") from None
    return n


def _run_study(study: _Study, out: Optional[str], done_names: list, client: Any, threads: Optional[int],
               progress: Any) -> pd.DataFrame:
    """Run the chunks not yet written (and those whose part fails verification) and
    return the table, the verified parts read back."""
    chunks = study.chunks(threads)
    expected = {c.filename: c for c in chunks}
    stray = [n for n in done_names if n not in expected]
    if stray:
        raise SweepMismatchError(f"{out}/{PARTS_DIR} holds part files this study does not make: {stray[:3]}")
    columns = study.columns()
    tables: dict = {}
    damaged = []
    if out is not None and done_names:
        digest = study.digest()
        for n in done_names:
            c = expected[n]
            try:
                tables[c.index] = _verify_part(os.path.join(out, PARTS_DIR, n), columns, digest, c.key)
            except SweepCorruptError as exc:
                damaged.append(str(exc))
    if damaged:
        warnings.warn(SweepRepairWarning(
            f"{len(damaged)} part(s) failed verification and are run again: " + "; ".join(damaged[:5])
            + (" …" if len(damaged) > 5 else "")), stacklevel=3)
    todo = [c for c in chunks if c.index not in tables]
    report = _Progress(progress, chunks, todo)
    try:
        def finish(c: _Chunk, result: Mapping) -> None:
            table = study.table(c, result)
            if out is not None:
                _write_part(out, c.filename, table, study.manifest(c, table))
            tables[c.index] = table
            report.update(c)

        if client is None:
            for c in todo:
                finish(c, run_chunk(c.task))
        else:
            _run_distributed(client, todo, finish)
    finally:
        report.close()
    return _to_frame([tables[c.index] for c in chunks], columns)


def _run_distributed(client: Any, todo: list, finish: Callable) -> None:
    from distributed import as_completed

    by_key = {c.key: c for c in todo}
    futures = client.map(run_chunk, [c.task for c in todo], key=[c.key for c in todo], pure=True,
                         retries=_RETRIES)
    try:
        for fut in as_completed(futures):
            finish(by_key[fut.key], fut.result())
    except BaseException:
        client.cancel(futures)
        raise


class _Progress:
    """The sweep's progress: the bar counts runs (rows), what a user asked for and what
    the rate and ETA are about; the callback ``progress(done, total)`` counts chunks, one
    call per chunk written."""

    def __init__(self, progress: Any, chunks: Sequence[_Chunk], todo: Sequence[_Chunk]) -> None:
        self.cb = progress if callable(progress) else None
        self.done, self.total = len(chunks) - len(todo), len(chunks)
        self.bar = None
        if progress is True:
            from tqdm.auto import tqdm

            runs = sum(c.stop - c.start for c in chunks)
            self.bar = tqdm(total=runs, initial=runs - sum(c.stop - c.start for c in todo), desc="lqgltr sweep",
                            unit="run", unit_scale=True)

    def update(self, chunk: _Chunk) -> None:
        self.done += 1
        if self.bar is not None:
            self.bar.update(chunk.stop - chunk.start)
        if self.cb is not None:
            self.cb(self.done, self.total)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
