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
"""

from __future__ import annotations

import hashlib
import inspect
import itertools
import json
import math
import numbers
import os
import sys
import uuid
import warnings
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Callable, Iterable, Mapping, Optional, Sequence, Union, cast

import numpy as np

from . import _core
from . import adaptive as _adaptive
from ._validate import _index, _positive_scalar, _range_len
from .adaptive import monte_carlo, simulate
from .armax import ARMAX
from .config import LoopConfig, merged, shown
from .errors import (
    InputError,
    InvalidParameterError,
    SweepCorruptError,
    SweepIncompleteError,
    SweepLockedError,
    SweepMismatchError,
    SweepRepairWarning,
    SweepSpecError,
)
from .lti import DiscreteStateSpace, StateSpace

if TYPE_CHECKING:  # pandas is imported on first use: `import lqgltr` stays light
    import pandas as pd

__all__ = ["sweep", "load_sweep", "summarize", "load_study", "run_chunk", "KEYWORDS", "SAFEGUARDS"]

FORMAT = "lqgltr.sweep/2"
SPEC_FILE = "spec.json"
PARTS_DIR = "parts"
LOCK_FILE = ".lock"
#: Key of a part file's manifest in its Parquet schema metadata.
MANIFEST_KEY = b"lqgltr.part"

_SIM_PARAMS = inspect.signature(simulate).parameters
#: Keywords a grid point (or ``fixed``) may set: those :func:`lqgltr.monte_carlo` passes
#: to the loop (the keywords of :func:`lqgltr.simulate` except the per-run ones and
#: ``config``, which is an argument of :func:`sweep` itself).
KEYWORDS = tuple(p for p in _SIM_PARAMS
                 if p not in ("plant", "seed", "noise", "trajectories", "decimate", "substeps", "config"))
_DEFAULTS = {p: shown(_SIM_PARAMS[p].default) for p in KEYWORDS}

#: Safeguard counters, one integer column each (see :mod:`lqgltr.adaptive`).
SAFEGUARDS = ("small_hg", "riccati_failed", "nonfinite_estimate", "unstable_zero", "saturated",
              "nonfinite_control", "unstable_loop")
_RESULTS = ("seed", "var", "ms", "ms_u", "diverged", "diverged_at")

#: Estimated cost of one sample, single core, in seconds (the adaptive loop on the
#: paper's plant, BENCHMARKS.md "Adaptive loop"); only used to cut default chunks.
_COST = {"cheap": 80e-9, "lq": 400e-9, "continuous": 1000e-9}
#: Estimated single-core work of a default chunk, in seconds, at most ...
CHUNK_SECONDS = 1.0
#: ... and at least (a small study is cut into CHUNKS_PER_SLOT chunks per core of the
#: cluster, or 4 locally, but not below this). The per-chunk overhead is a few
#: milliseconds (BENCHMARKS.md, "Studies"), under 5 % of this.
MIN_CHUNK_SECONDS = 0.5
CHUNKS_PER_SLOT = 4
_MAX_SEED = 2**63 - 1
#: The most rows (grid points × seeds) a study has: one float64 column of the table is
#: then at most 1 GiB. Counted before anything of that size is built.
MAX_ROWS = 2**27
_RETRIES = 3


def _pd():
    import pandas

    return pandas


# ---------------------------------------------------------------------------------------
# plants: described as JSON, rebuilt identically wherever a chunk runs


def _floats(x: Any) -> list:
    return np.asarray(x, dtype=float).tolist()


def describe_plant(plant: Any) -> dict:
    """A JSON description of a plant object, from which :func:`build_plant` rebuilds it
    exactly (floats survive JSON unchanged)."""
    from .interop import as_model

    plant = as_model(plant)  # a python-control / scipy.signal system, converted once
    if isinstance(plant, StateSpace):
        return {"kind": "StateSpace", "A": _floats(plant.A), "B": _floats(plant.B), "C": _floats(plant.C),
                "D": _floats(plant.D), "K": None if plant.K is None else _floats(plant.K)}
    if isinstance(plant, DiscreteStateSpace):
        return {"kind": "DiscreteStateSpace", "F": _floats(plant.F), "G": _floats(plant.G),
                "H": _floats(plant.H), "D": _floats(plant.D), "K": None if plant.K is None else _floats(plant.K),
                "Ts": float(plant.Ts), "form": plant.form}
    if all(hasattr(plant, k) for k in ("a", "b", "sigma2")):  # lqgltr.ARMAX, or what monte_carlo accepts as one
        if not isinstance(plant, ARMAX):  # checked as the ARMAX class checks its arguments
            plant = ARMAX(plant.a, plant.b, getattr(plant, "c", ()), sigma2=plant.sigma2, Ts=getattr(plant, "Ts", None))
        return {"kind": "ARMAX", "a": _floats(plant.a), "b": _floats(plant.b), "c": _floats(plant.c),
                "sigma2": float(plant.sigma2), "Ts": None if plant.Ts is None else float(plant.Ts)}
    raise InvalidParameterError(
        "plant must be an lqgltr.ARMAX, lqgltr.DiscreteStateSpace or lqgltr.StateSpace, a function "
        f"Ts -> plant, or a dict name -> plant; got {type(plant).__name__}"
    )


def build_plant(d: Mapping) -> Any:
    """The plant object of a :func:`describe_plant` description."""
    kind = d["kind"]
    if kind == "ARMAX":
        return ARMAX(d["a"], d["b"], d["c"], sigma2=d["sigma2"], Ts=d["Ts"])
    if kind == "StateSpace":
        return StateSpace(d["A"], d["B"], d["C"], d["D"], K=d["K"])
    if kind == "DiscreteStateSpace":
        return DiscreteStateSpace(d["F"], d["G"], d["H"], d["D"], Ts=d["Ts"], form=d["form"], K=d["K"])
    raise InvalidParameterError(f"unknown plant kind {kind!r}")


# ---------------------------------------------------------------------------------------
# validation: the one place that knows what monte_carlo checks before it runs


def _check_point(plant: Any, kw: Mapping) -> None:
    """Raise the typed error :func:`lqgltr.monte_carlo` would raise for ``plant`` and
    keywords ``kw``, without running anything.

    The arguments are prepared by ``monte_carlo``'s own function (the configuration is
    a :class:`~lqgltr.LoopConfig`, validated by the core when it is built) and checked
    by the core's ``check_monte_carlo``, which makes every check ``monte_carlo`` makes
    before it starts its threads.  Defaults are :func:`lqgltr.simulate`'s.
    """
    kw = dict(kw)
    N = kw.pop("N", _DEFAULTS["N"])
    window = kw.pop("window", None)
    _core.check_monte_carlo(*_adaptive._monte_carlo_args(plant, [0], window, N, None, kw))


# ---------------------------------------------------------------------------------------
# the study: grid points, seeds, column schema, chunks


def _canonical(name: str, v: Any) -> Any:
    """A grid or fixed value as JSON-native Python (numpy scalars and arrays, tuples)."""
    if v is None or isinstance(v, (bool, str)):
        return v
    if isinstance(v, np.bool_):
        return bool(v)
    if isinstance(v, numbers.Integral):
        return int(v)
    if isinstance(v, numbers.Real):
        return float(v)
    if isinstance(v, np.ndarray):
        v = v.tolist()
    if isinstance(v, (list, tuple)):
        return [_canonical(name, x) for x in v]
    raise SweepSpecError(
        f"{name} = {v!r}: values of a study must be numbers, strings, booleans, None or lists of "
        f"numbers, got {type(v).__name__}"
    )


def _axis_kind(values: Sequence) -> str:
    """Column type of an axis from all its values (None: the keyword's default)."""
    vals = [v for v in values if v is not None]
    has_none = len(vals) < len(values)
    if not vals:
        return "float64"
    if all(isinstance(v, bool) for v in vals):
        return "boolean" if has_none else "bool"
    if all(isinstance(v, int) and not isinstance(v, bool) for v in vals):
        return "Int64" if has_none else "int64"
    if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in vals):
        return "float64"
    if all(isinstance(v, str) for v in vals):
        return "str"
    return "json"  # lists (window, theta0) or a mixture: the value's JSON text


def _cell(kind: str, v: Any) -> Any:
    if v is None:
        return None
    if kind == "float64":
        return float(v)
    if kind == "json":
        return json.dumps(v)
    return v


def _seed_int(name: str, v: Any) -> int:
    """An integer of a seeds specification: ints only (no bool, float or str)."""
    if isinstance(v, (bool, np.bool_)) or not isinstance(v, numbers.Integral):
        raise SweepSpecError(f"{name} must be an integer, got {type(v).__name__} {v!r}")
    return int(v)


def _seed_list(seeds: Any) -> tuple[Sequence, Any]:
    """(the seeds as a sequence — a range stays a range —, their JSON form: a range as
    {"start", "stop", "step"} or a list). Counted before anything is built: at most
    :data:`MAX_ROWS` seeds."""
    if isinstance(seeds, numbers.Integral) and not isinstance(seeds, (bool, np.bool_)):
        count = int(seeds)
        if not 1 <= count <= MAX_ROWS:
            raise SweepSpecError(f"seeds (a count) must be between 1 and {MAX_ROWS}, got {count}")
        seeds = range(count)
    if isinstance(seeds, Mapping) and set(seeds) <= {"start", "stop", "step"} and "stop" in seeds:
        start, stop = _seed_int("seeds['start']", seeds.get("start", 0)), _seed_int("seeds['stop']", seeds["stop"])
        step = _seed_int("seeds['step']", seeds.get("step", 1))
        if step == 0:
            raise SweepSpecError("seeds['step'] must not be 0")
        seeds = range(start, stop, step)
    if isinstance(seeds, range):
        count = _range_len(seeds)
        if count <= 0:
            raise SweepSpecError(f"seeds is empty ({seeds!r})")
        if count > MAX_ROWS:
            raise SweepSpecError(f"seeds has {count} seeds, more than a study holds ({MAX_ROWS} rows)")
        if seeds.start < 0 or seeds[-1] < 0 or max(seeds[0], seeds[-1]) > _MAX_SEED:
            raise SweepSpecError(f"seeds must be integers in 0 … 2**63 - 1, got {seeds!r}")
        return seeds, {"start": seeds.start, "stop": seeds.stop, "step": seeds.step}
    if isinstance(seeds, (str, bytes)) or not isinstance(seeds, Iterable):
        raise SweepSpecError(f"seeds must be a count, a range or an iterable of integers, got {seeds!r}")
    out = []
    for s in itertools.islice(seeds, MAX_ROWS + 1):
        if isinstance(s, (bool, np.bool_)) or not isinstance(s, numbers.Integral) or not 0 <= int(s) <= _MAX_SEED:
            raise SweepSpecError(f"seeds must be integers in 0 … 2**63 - 1, got {s!r}")
        out.append(int(s))
    if len(out) > MAX_ROWS:
        raise SweepSpecError(f"seeds has more than {MAX_ROWS} seeds, more than a study holds")
    if not out:
        raise SweepSpecError("seeds is empty")
    return out, out


def _seeds_of(js: Any, i0: int, i1: int) -> Any:
    """The seeds at positions i0 … i1-1 of a seeds JSON form, in the same form."""
    if isinstance(js, dict):
        r = range(js["start"], js["stop"], js["step"])[i0:i1]
        return {"start": r.start, "stop": r.stop, "step": r.step}
    return js[i0:i1]


def _expand(js: Any) -> list:
    if isinstance(js, dict):
        return list(range(js["start"], js["stop"], js["step"]))
    return list(js)


def _point_label(point: Mapping) -> str:
    return ", ".join(f"{k}={v!r}" for k, v in point.items()) or "(no grid keywords)"


def _cost(kw: Mapping) -> float:
    """Estimated single-core seconds of one run with keywords ``kw`` (for chunking only)."""
    form = kw.get("form", _DEFAULTS["form"])
    N = kw.get("N", _DEFAULTS["N"])
    rho = kw.get("rho")
    if form == "continuous":
        c = _COST["continuous"]
    elif rho:
        c = _COST["lq"]
    else:
        c = _COST["cheap"]
    order = kw.get("order", _DEFAULTS["order"])
    return float(N) * c * max(1.0, float(order) / 2.0) ** 2


@dataclass(frozen=True)
class _Chunk:
    index: int
    start: int  # first row
    stop: int  # one past the last row
    task: str  # what run_chunk gets: the JSON text of the chunk's spec
    key: str  # Dask key: a hash of the spec (threads left out: they do not change the result)

    @property
    def spec(self) -> dict:
        return json.loads(self.task)

    @property
    def filename(self) -> str:
        return f"part-{self.start:012d}-{self.stop:012d}.parquet"


class _Study:
    """A validated study: points, seeds, schema and the spec document."""

    def __init__(self, plant, grid, seeds, fixed, chunk, config=None):
        from . import __version__

        self.version = __version__
        self.fixed = self._fixed(fixed)
        self.seeds, self.seeds_json = _seed_list(seeds)
        self.n_seeds = len(self.seeds)
        plants, self.multi = self._plants(plant)
        raw_points = self._points(grid)
        if self.multi:
            raw_points = [dict(plant=name, **p) for name in plants for p in raw_points]
        self.axes = list(dict.fromkeys(k for p in raw_points for k in p))
        if config is not None:
            raw_points, self.fixed = self._with_config(config, raw_points)
        self.kinds = {a: _axis_kind([p.get(a) for p in raw_points]) for a in self.axes}
        self.points = raw_points  # values as given: the column type does not change what runs
        self.functions: dict = {}  # plant name -> name of the function Ts -> plant (informative)
        self.resolved = self._resolve(plants)  # plant name -> description (per Ts for functions)
        self.kwargs = [self._kwargs(p) for p in self.points]
        for i, (p, kw) in enumerate(zip(self.points, self.kwargs)):
            self._validate(i, p, kw)
        self.n_rows = len(self.points) * len(self.seeds)
        if self.n_rows > MAX_ROWS:
            raise SweepSpecError(f"{len(self.points)} grid points x {len(self.seeds)} seeds = {self.n_rows} rows, "
                                 f"more than a study holds ({MAX_ROWS})")
        if chunk is not None:
            if isinstance(chunk, (bool, np.bool_)) or not isinstance(chunk, numbers.Integral) or chunk < 1:
                raise SweepSpecError(f"chunk must be a positive integer (runs per chunk) or None, got {chunk!r}")
            chunk = int(chunk)
        self.chunk = chunk
        self.chunk_seconds: Optional[float] = None  # the default's target, set by plan()
        self._digest: Optional[str] = None  # cache of digest()

    # -- parsing
    @staticmethod
    def _fixed(fixed: Mapping) -> dict:
        out = {}
        for k, v in fixed.items():
            if k not in KEYWORDS:
                raise SweepSpecError(f"unknown keyword {k!r}: a study sets keywords of lqgltr.monte_carlo, "
                                     f"one of {', '.join(KEYWORDS)}" + _hint(k))
            out[k] = _canonical(k, v)
        return out

    def _with_config(self, config: Any, points: list) -> tuple[list, dict]:
        """The points and fixed keywords of a study on ``config``: its settings are fixed
        keywords but for those given as fixed keywords and the grid's axes (a point that
        leaves an axis out runs the config's value, which its cell then shows)."""
        own = {k: _canonical(k, v) for k, v in merged(config, {}).to_dict().items() if k not in self.fixed}
        points = [dict(p, **{a: own[a] for a in self.axes if a in own and a not in p}) for p in points]
        return points, {**{k: v for k, v in own.items() if k not in self.axes}, **self.fixed}

    def _plants(self, plant: Any) -> tuple[dict, bool]:
        from .interop import as_model

        # python-control / scipy.signal systems converted once (a ct.TransferFunction is
        # callable: it must not be taken for a function Ts -> plant)
        if isinstance(plant, Mapping):
            plant = {k: as_model(v) for k, v in plant.items()}
        else:
            plant = as_model(plant)
        if isinstance(plant, Mapping):
            if not plant:
                raise SweepSpecError("plant is an empty dict: give one plant or a dict name -> plant")
            for name in plant:
                if not isinstance(name, str) or not name:
                    raise SweepSpecError(f"plant names must be non-empty strings, got {name!r}")
                try:
                    name.encode("utf-8")  # the table and its Parquet parts hold UTF-8
                except UnicodeEncodeError:
                    raise SweepSpecError(f"plant name {name!r} is not valid Unicode text (a lone surrogate)") from None
            return dict(plant), True
        return {"": plant}, False

    def _points(self, grid: Any) -> list[dict]:
        def check_key(k, where):
            if k == "plant":
                raise SweepSpecError(f"{where}: 'plant' is not a grid keyword; pass a dict name -> plant as plant")
            if k not in KEYWORDS:
                raise SweepSpecError(f"{where}: unknown keyword {k!r}; a grid sets keywords of lqgltr.monte_carlo, "
                                     f"one of {', '.join(KEYWORDS)}" + _hint(k))
            if k in self.fixed:
                raise SweepSpecError(f"{where}: {k!r} is both a grid axis and a fixed keyword")

        if isinstance(grid, Mapping):
            axes = {}
            for k, vals in grid.items():
                check_key(k, "grid")
                if isinstance(vals, np.ndarray):
                    vals = vals.tolist()
                if isinstance(vals, (str, bytes, Mapping)) or not isinstance(vals, Iterable):
                    raise SweepSpecError(f"grid[{k!r}] must be a list of values, got {vals!r} (a single value "
                                         "belongs in the fixed keywords)")
                vals = [_canonical(f"grid[{k!r}]", v) for v in vals]
                if not vals:
                    raise SweepSpecError(f"grid[{k!r}] is empty: an axis needs at least one value")
                axes[k] = vals
            n_points = math.prod(len(v) for v in axes.values())
            if n_points * self.n_seeds > MAX_ROWS:
                raise SweepSpecError(f"the grid has {n_points} points x {self.n_seeds} seeds = "
                                     f"{n_points * self.n_seeds} rows, more than a study holds ({MAX_ROWS})")
            return [dict(zip(axes, combo)) for combo in itertools.product(*axes.values())]
        if isinstance(grid, (str, bytes)) or not isinstance(grid, Iterable):
            raise SweepSpecError(f"grid must be a dict of lists (Cartesian product) or a list of dicts, got {grid!r}")
        points = []
        for i, p in enumerate(grid):
            if not isinstance(p, Mapping):
                raise SweepSpecError(f"grid point {i}: expected a dict of keywords, got {p!r}", index=i)
            for k in p:
                check_key(k, f"grid point {i}")
            points.append({k: _canonical(f"grid point {i}: {k}", v) for k, v in p.items()})
        if not points:
            raise SweepSpecError("grid is an empty list: a study needs at least one point")
        return points

    def _kwargs(self, p: Mapping) -> dict:
        kw = dict(self.fixed)
        kw.update({k: v for k, v in p.items() if k != "plant"})
        return kw

    def _resolve(self, plants: dict) -> dict:
        out = {}
        for name, pl in plants.items():
            if callable(pl) and not isinstance(pl, (StateSpace, DiscreteStateSpace, ARMAX)):
                at: dict = {}
                for i, p in enumerate(self.points):
                    if p.get("plant", "") != name:
                        continue
                    Ts = self._kwargs(p).get("Ts")
                    if Ts is None:
                        raise SweepSpecError(
                            f"grid point {i} ({_point_label(p)}): the plant is a function of Ts, and this point "
                            "sets no Ts (put Ts in the grid or the fixed keywords)", index=i, point=p)
                    try:
                        Ts = _positive_scalar("Ts", Ts)  # the check simulate makes of Ts
                        key = repr(float(Ts))
                        if key not in at:
                            at[key] = describe_plant(pl(float(Ts)))
                    except Exception as exc:  # the user's function may raise anything: name the point
                        raise SweepSpecError(f"grid point {i} of {len(self.points)} ({_point_label(p)}): "
                                             f"the plant at Ts = {Ts!r}: {exc}", index=i, point=dict(p)) from exc
                # what runs is the plants it returned; its name is for the reader only
                self.functions[name or "plant"] = _callable_name(pl)
                out[name] = {"kind": "function", "at_Ts": at}
            else:
                try:
                    out[name] = describe_plant(pl)
                except InputError as exc:
                    raise SweepSpecError(f"plant{'' if not self.multi else f' {name!r}'}: {exc}") from exc
        return out

    def plant_of(self, i: int) -> dict:
        """The description of the plant grid point ``i`` runs on."""
        d = self.resolved[self.points[i].get("plant", "")]
        if d["kind"] == "function":
            return d["at_Ts"][repr(float(self.kwargs[i]["Ts"]))]
        return d

    def _validate(self, i: int, p: Mapping, kw: Mapping) -> None:
        try:
            _check_point(build_plant(self.plant_of(i)), kw)
        except (InputError, TypeError) as exc:
            msg = str(exc)
            d = self.plant_of(i)
            if "differs from the plant's sampling period" in msg and "Ts" in self.axes and d["kind"] != "StateSpace":
                msg += (" (a discrete plant has one Ts: to sweep Ts pass the plant as a function Ts -> plant, "
                        "e.g. lqgltr.paper.paper_plant, or as a continuous lqgltr.StateSpace)")
            raise SweepSpecError(f"grid point {i} of {len(self.points)} ({_point_label(p)}): {msg}",
                                 index=i, point=dict(p)) from exc

    # -- derived
    def columns(self) -> dict:
        """Column name -> type of the result table."""
        cols = {a: ("str" if a == "plant" else self.kinds[a]) for a in self.axes}
        cols.update({"seed": "int64", "var": "float64", "ms": "float64", "ms_u": "float64",
                     "diverged": "bool", "diverged_at": "Int64"})
        cols.update({s: "int64" for s in SAFEGUARDS})
        return cols

    def study_document(self) -> dict:
        """What identifies the study: compared when a sweep resumes into a directory."""
        return {
            "grid": self.points,
            "fixed": self.fixed,
            "seeds": self.seeds_json,
            "plant": self.resolved if self.multi else self.resolved[""],
        }

    def spec(self) -> dict:
        spec = {
            "format": FORMAT,
            "lqgltr": self.version,
            "study": self.study_document(),
            "layout": {"chunk": self.chunk, "chunk_seconds": self.chunk_seconds, "rows": self.n_rows,
                       "columns": self.columns()},
            "info": {"plant_functions": self.functions},
        }
        spec["digest"] = _spec_digest(spec)
        return spec

    def work(self) -> float:
        """Estimated single-core seconds of the whole study."""
        return sum(_cost(kw) for kw in self.kwargs) * len(self.seeds)

    def plan(self, slots: int) -> None:
        """Choose the default chunks' target work for ``slots`` chunks running at once."""
        if self.chunk is None and self.chunk_seconds is None:
            target = self.work() / (CHUNKS_PER_SLOT * max(1, slots))
            self.chunk_seconds = float(f"{min(CHUNK_SECONDS, max(MIN_CHUNK_SECONDS, target)):.3g}")

    def chunks(self, threads: Optional[int]) -> list[_Chunk]:
        S = len(self.seeds)
        bounds = []
        if self.chunk is not None:
            bounds = [(r, min(r + self.chunk, self.n_rows)) for r in range(0, self.n_rows, self.chunk)]
        else:  # cut by estimated work, about chunk_seconds of one core each
            target = self.chunk_seconds if self.chunk_seconds is not None else CHUNK_SECONDS
            start, acc = 0, 0.0
            for i, kw in enumerate(self.kwargs):
                c = _cost(kw)
                row, left = i * S, S
                while left:
                    need = max(1, int(math.ceil((target - acc) / c)))  # runs that fill this chunk
                    take = min(left, need)
                    acc += take * c
                    row += take
                    left -= take
                    if acc >= target * (1 - 1e-12):
                        bounds.append((start, row))
                        start, acc = row, 0.0
            if start < self.n_rows:
                bounds.append((start, self.n_rows))
        out = []
        for j, (r0, r1) in enumerate(bounds):
            segments = []
            for i in range(r0 // S, (r1 - 1) // S + 1):
                i0, i1 = max(r0 - i * S, 0), min(r1 - i * S, S)
                segments.append({"point": i, "plant": self.plant_of(i), "kwargs": self.kwargs[i],
                                 "seeds": _seeds_of(self.seeds_json, i0, i1)})
            task = {"lqgltr": self.version, "segments": segments}
            digest = hashlib.sha256(_dumps(task).encode()).hexdigest()[:32]
            out.append(_Chunk(j, r0, r1, _dumps(dict(task, threads=threads)), f"lqgltr-sweep-chunk-{digest}"))
        return out

    def table(self, chunk: _Chunk, result: Mapping) -> Any:
        """The rows of one chunk, from what :func:`run_chunk` returned, as an Arrow table
        of the sweep's schema (what a part file holds)."""
        import pyarrow as pa

        cols: dict[str, Any] = {}
        n = chunk.stop - chunk.start
        segments = chunk.spec["segments"]
        reps = [len(_expand(seg["seeds"])) for seg in segments]
        for a in self.axes:
            kind = "str" if a == "plant" else self.kinds[a]
            vals = []
            for seg, r in zip(segments, reps):
                vals.extend([_cell(kind, self.points[seg["point"]].get(a))] * r)
            cols[a] = vals
        cols["seed"] = np.concatenate([np.asarray(_expand(s["seeds"]), dtype=np.int64) for s in segments])
        for k in ("var", "ms", "ms_u"):
            cols[k] = np.asarray(result[k], dtype=np.float64)
        dat = np.asarray(result["diverged_at"], dtype=np.int64)
        cols["diverged"] = dat > 0
        cols["diverged_at"] = pa.array(dat, mask=dat == 0)
        for s in SAFEGUARDS:
            cols[s] = np.asarray(result["safeguards"][s], dtype=np.int64)
        if any(len(v) != n for v in cols.values()):
            raise RuntimeError("a chunk returned the wrong number of runs")  # pragma: no cover
        return pa.table(cols, schema=_arrow_schema(self.columns()))

    def digest(self) -> str:
        """What ties a part to this study (:func:`_study_digest` of its spec), computed once."""
        if self._digest is None:
            self._digest = _study_digest({"lqgltr": self.version, "study": self.study_document()})
        return self._digest

    def manifest(self, chunk: _Chunk, table: Any) -> bytes:
        """What a part file records about itself (its schema metadata): the study, the
        chunk's rows and identity, the row count, the column types, a content checksum."""
        return _dumps({"study": self.digest(), "start": chunk.start, "stop": chunk.stop,
                       "chunk": chunk.key, "rows": table.num_rows, "columns": self.columns(),
                       "sha256": _table_digest(table)}).encode()


def _hint(k: str) -> str:
    if k in ("seed", "seeds"):
        return " (the seeds are sweep's third argument)"
    if k == "threads":
        return " (threads is an argument of sweep itself, not of the study)"
    if k in ("noise", "trajectories", "decimate", "substeps"):
        return " (monte_carlo does not take it)"
    return ""


def _callable_name(f: Callable) -> str:
    r = getattr(f, "__module__", None), getattr(f, "__qualname__", None)
    return f"{r[0]}.{r[1]}" if all(r) else repr(f)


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


# ---------------------------------------------------------------------------------------
# the unit of work


def run_chunk(task: Union[str, Mapping]) -> dict:
    """Run one chunk of a sweep: :func:`lqgltr.monte_carlo` for each grid point it covers.

    A pure, top-level function of a small JSON-like spec (no data), so that Dask can
    ship it by reference and rerun it anywhere with the same result.

    Parameters
    ----------
    task : str or dict
        The chunk's spec, or its JSON text (what the sweep passes, locally and to Dask
        alike): ``{"lqgltr": version, "threads": int or None, "segments": [{"point": i, "plant":
        description, "kwargs": {...}, "seeds": range or list}, ...]}``.

    Returns
    -------
    dict
        ``var``, ``ms``, ``ms_u``, ``diverged_at`` (0 where the run did not diverge) and
        ``safeguards`` (name → int64 array), one entry per run in row order.

    Raises
    ------
    lqgltr.errors.SweepMismatchError
        This process runs another lqgltr version than the one that planned the sweep.
    """
    from . import __version__

    if isinstance(task, str):
        task = json.loads(task)
    if task["lqgltr"] != __version__:
        raise SweepMismatchError(
            f"this worker runs lqgltr {__version__}, the sweep was planned with lqgltr {task['lqgltr']}: "
            "install the same version on every worker"
        )
    parts = []
    for seg in task["segments"]:
        plant = build_plant(seg["plant"])
        mc = monte_carlo(plant, seeds=_expand(seg["seeds"]), threads=task["threads"], **seg["kwargs"])
        parts.append(mc)
    return {
        "var": np.concatenate([m.var for m in parts]),
        "ms": np.concatenate([m.ms for m in parts]),
        "ms_u": np.concatenate([m.ms_u for m in parts]),
        "diverged_at": np.concatenate([m.diverged_at for m in parts]),
        "safeguards": {s: np.concatenate([np.asarray(m.seed_safeguards[s], dtype=np.int64) for m in parts])
                       for s in SAFEGUARDS},
    }


# ---------------------------------------------------------------------------------------
# the output directory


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


def _prepare_out(out: str, study: _Study, slots: int) -> list:
    """Create ``out`` (spec.json, parts/) or check that it holds this study (and take its
    chunks from it); the names of the part files already written."""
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


def _write_part(out: str, chunk: _Chunk, table: Any, manifest: bytes) -> None:
    """The part file, its manifest in the schema metadata: written atomically together."""
    import pyarrow.parquet as pq

    path = os.path.join(out, PARTS_DIR, chunk.filename)
    if os.path.isdir(path) and not os.path.islink(path):
        raise SweepCorruptError(f"{path} is a directory where the part file belongs; remove it and rerun", path=path)
    table = table.replace_schema_metadata({MANIFEST_KEY: manifest})
    _atomic_write(path, lambda f: pq.write_table(table, f))


def _to_frame(tables: list, columns: Mapping) -> pd.DataFrame:
    """The sweep's table from its parts' Arrow tables, in row order (one function for
    :func:`sweep` and :func:`load_sweep`, so that both return equal frames)."""
    import pyarrow as pa

    schema = _arrow_schema(columns)
    table = pa.concat_tables(tables) if tables else schema.empty_table()
    return _coerce(table.to_pandas(), columns)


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


_KINDS = {"bool", "boolean", "int64", "Int64", "float64", "str", "json"}
_RESULT_COLUMNS = {"seed": "int64", "var": "float64", "ms": "float64", "ms_u": "float64",
                   "diverged": "bool", "diverged_at": "Int64"}


def _check_spec(spec: Any, path: str) -> dict:
    """``spec.json`` validated in full: its checksum, then every field the reader uses."""
    def bad(why):
        return SweepCorruptError(f"{path} is damaged: {why}; it cannot be trusted (use another directory, or "
                                 "restore the file)", path=path)

    if not isinstance(spec, dict) or spec.get("format") != FORMAT:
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
# public API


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
        Show a progress bar on stderr (chunks done, rate, ETA), or call
        ``progress(done, total)`` after each chunk.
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
        (``lqgltr._study.SAFEGUARDS``, explained in :mod:`lqgltr.adaptive`).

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
    (80, 15)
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
    report = _Progress(progress, len(chunks), len(chunks) - len(todo))
    try:
        def finish(c: _Chunk, result: Mapping) -> None:
            table = study.table(c, result)
            if out is not None:
                _write_part(out, c, table, study.manifest(c, table))
            tables[c.index] = table
            report.update()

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
    def __init__(self, progress: Any, total: int, initial: int) -> None:
        self.cb = progress if callable(progress) else None
        self.done, self.total = initial, total
        self.bar = None
        if progress is True:
            from tqdm.auto import tqdm

            self.bar = tqdm(total=total, initial=initial, desc="lqgltr sweep", unit="chunk")

    def update(self) -> None:
        self.done += 1
        if self.bar is not None:
            self.bar.update(1)
        if self.cb is not None:
            self.cb(self.done, self.total)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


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


def _quantiles(x: np.ndarray, qs: Sequence[float]) -> np.ndarray:
    """Linear-interpolation quantiles where diverged runs count as +inf (between two
    infinite order statistics the quantile is +inf, not NaN)."""
    if x.size == 0:
        return np.full(len(qs), np.nan)
    with np.errstate(invalid="ignore"):  # inf - inf between two diverged runs
        v = np.quantile(x, qs)
    return np.where(np.isnan(v) & np.isinf(x).any(), np.inf, v)


def summarize(
    df: pd.DataFrame,
    by: Optional[Union[str, Sequence[str]]] = None,
    quantiles: Sequence[float] = (0.1, 0.9),
    value: str = "var",
) -> pd.DataFrame:
    """Median, IQR, quantiles and share diverged of ``value`` per grid point.

    Parameters
    ----------
    df : pandas.DataFrame
        A table from :func:`sweep` or :func:`load_sweep`.
    by : str or list of str, optional
        Columns to group by; default the grid columns (every column before ``seed``).
    quantiles : sequence of float
        Quantiles in ``[0, 1]`` reported besides the quartiles, as columns ``q10`` etc.
    value : str
        The column summarised: ``"var"`` (default), ``"ms"`` or ``"ms_u"``.

    Returns
    -------
    pandas.DataFrame
        One row per group, in the order of first appearance, with the ``by`` columns,
        ``n`` (runs), ``diverged`` (share of diverged runs), ``median``, ``q25``, ``q75``,
        ``iqr`` and one column per extra quantile. Diverged runs enter as ``+inf``, as in
        :attr:`lqgltr.MonteCarloResult.var_median`, so a median is ``+inf`` when more than
        half the runs diverged.

    Raises
    ------
    lqgltr.InvalidParameterError
        ``df`` not a DataFrame, unknown columns, no ``diverged`` column, NaN in ``value``
        (a sweep's table has none), ``quantiles`` not a sequence of numbers in ``[0, 1]``.
    """
    pd = _pd()
    if not isinstance(df, pd.DataFrame):
        raise InvalidParameterError(f"df must be a pandas.DataFrame from sweep or load_sweep, got {type(df).__name__}")
    if not isinstance(value, str) or value not in df.columns:
        raise InvalidParameterError(f"value {value!r} is not a column of the table")
    if "diverged" not in df.columns:
        raise InvalidParameterError("the table has no 'diverged' column: not a table from sweep or load_sweep")
    x_all = pd.to_numeric(df[value], errors="coerce").to_numpy(dtype=np.float64, na_value=np.nan)
    if np.isnan(x_all).any():
        raise InvalidParameterError(
            f"{value} holds NaN or non-numbers in {int(np.isnan(x_all).sum())} row(s): a sweep's table has none "
            "(a diverged run is +inf); the table is damaged or not from sweep")
    if isinstance(quantiles, (str, bytes, numbers.Number)) or not isinstance(quantiles, Iterable):
        raise InvalidParameterError(f"quantiles must be a sequence of numbers in [0, 1], got {quantiles!r}")
    if by is None:
        cols = list(df.columns)
        by = cols[: cols.index("seed")] if "seed" in cols else []
    elif isinstance(by, str):
        by = [by]
    by = list(by)
    missing = [b for b in by if b not in df.columns]
    if missing:
        raise InvalidParameterError(f"by: {missing} are not columns of the table")
    if not all(isinstance(b, str) for b in by):
        raise InvalidParameterError(f"by must name columns (str), got {by!r}")
    qs = []
    for q in quantiles:
        try:
            ok = not isinstance(q, bool) and isinstance(q, numbers.Real) and 0 <= float(q) <= 1
        except OverflowError:
            ok = False
        if not ok:
            raise InvalidParameterError(f"quantiles must be numbers in [0, 1], got {q!r}")
        qs.append(float(q))
    names = [f"q{100 * q:g}" for q in qs]
    allq = [0.5, 0.25, 0.75] + qs
    rows = []
    groups = df.groupby(by, sort=False, dropna=False) if by else [((), df)]
    for key, g in groups:
        key = key if isinstance(key, tuple) else (key,)
        x = g[value].to_numpy(dtype=np.float64)
        v = _quantiles(x, allq)
        row = dict(zip(by, key))
        row.update(n=len(g), diverged=float(g["diverged"].mean()) if "diverged" in g and len(g) else np.nan,
                   median=v[0], q25=v[1], q75=v[2], iqr=v[2] - v[1] if np.isfinite(v[1]) else np.inf)
        row.update(zip(names, v[3:]))
        rows.append(row)
    res = pd.DataFrame(rows, columns=by + ["n", "diverged", "median", "q25", "q75", "iqr"] + names)
    for b in by:  # keep the grid columns' types
        res[b] = res[b].astype(df[b].dtype)
    return res


# ---------------------------------------------------------------------------------------
# TOML studies (the command line's input)


class TransferFunctionPlant:
    """``Ts -> ARMAX.from_continuous(num, den, Ts, sigma2)``: a continuous transfer
    function sampled by ZOH at each ``Ts`` as an ARX plant (37) (as
    :func:`lqgltr.paper.paper_plant` does for the paper's plant)."""

    def __init__(self, num: Sequence[float], den: Sequence[float], sigma2: float = 0.1) -> None:
        from ._validate import _nonneg_scalar
        from .lti import _tf_coefficients

        _tf_coefficients(num, den)  # numbers, a proper ratio: typed errors now, not at the first Ts
        self.num, self.den, self.sigma2 = list(num), list(den), _nonneg_scalar("sigma2", sigma2)

    def __call__(self, Ts: float) -> ARMAX:
        return ARMAX.from_continuous(self.num, self.den, Ts=Ts, sigma2=self.sigma2)

    def __repr__(self):
        return f"TransferFunctionPlant(num={self.num}, den={self.den}, sigma2={self.sigma2})"


_PLANT_KEYS = {
    "tf": ({"num", "den"}, {"sigma2"}),
    "armax": ({"a", "b"}, {"c", "sigma2", "Ts"}),
    "continuous": ({"A", "B", "C"}, {"D"}),
    "discrete": ({"F", "G", "H", "Ts"}, {"D", "K", "form"}),
}


def _toml_plant(name: str, t: Any) -> Any:
    if not isinstance(t, Mapping):
        raise SweepSpecError(f"{name} must be a table")
    keys = set(t)
    for kind, (need, opt) in _PLANT_KEYS.items():
        if need <= keys:
            extra = keys - need - opt
            if extra:
                raise SweepSpecError(f"{name}: unknown keys {sorted(extra)} for a plant given by "
                                     f"{', '.join(sorted(need))} (allowed: {', '.join(sorted(need | opt))})")
            try:
                if kind == "tf":
                    for key in ("num", "den"):
                        if not isinstance(t[key], list):
                            raise InvalidParameterError(f"{key} must be a list of coefficients, got {t[key]!r}")
                    return TransferFunctionPlant(t["num"], t["den"], t.get("sigma2", 0.1))
                if kind == "armax":
                    return ARMAX(t["a"], t["b"], t.get("c", ()), sigma2=t.get("sigma2", 0.1), Ts=t.get("Ts"))
                if kind == "continuous":
                    return StateSpace(t["A"], t["B"], t["C"], t.get("D"))
                return DiscreteStateSpace(t["F"], t["G"], t["H"], t.get("D"), Ts=t["Ts"],
                                          form=t.get("form", "shift"), K=t.get("K"))
            except InputError as exc:
                raise SweepSpecError(f"{name}: {exc}") from exc
    raise SweepSpecError(
        f"{name}: give num and den (a continuous transfer function, sampled at each Ts as an ARX plant), "
        "a and b (an ARMAX plant), A, B and C (a continuous state space) or F, G, H and Ts (a discrete one)"
    )


def load_study(path: Union[str, os.PathLike]) -> dict:
    """Read a TOML study file into the arguments of :func:`sweep`.

    The schema (``examples/paper_study.toml`` is an example)::

        seeds = 1000                 # a count, a list, or {start = 0, stop = 1000}
        chunk = 2000                 # optional: runs per chunk

        [plant]                      # one plant; or [plants.NAME] tables (a plant column)
        num = [1, 5]                 # continuous G(s) = num/den, sampled by ZOH at each Ts
        den = [1, 6, 11, 6]          #   as an ARX plant (37) with noise variance sigma2
        sigma2 = 0.1                 # (or a, b, c, sigma2, Ts: an ARMAX plant;
                                     #  A, B, C: a continuous state space; F, G, H, Ts, form, K)
        [grid]                       # lists, run as their Cartesian product ...
        Ts = [0.5, 0.2]
        form = ["shift", "delta"]
                                     # ... or [[points]] tables, one per point
        [fixed]                      # keywords of every point
        N = 300

    Parameters
    ----------
    path : path
        The TOML file.

    Returns
    -------
    dict
        ``plant``, ``grid``, ``seeds``, ``fixed`` and ``chunk``.

    Raises
    ------
    lqgltr.errors.SweepSpecError
        Not valid TOML, or not a study (unknown tables or keys, both ``[grid]`` and
        ``[[points]]``, a plant that cannot be built).
    """
    if sys.version_info >= (3, 11):
        import tomllib
    else:  # Python < 3.11: the tomli dependency
        import tomli as tomllib

    try:
        with open(path, "rb") as f:
            doc = tomllib.load(f)
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise SweepSpecError(f"{os.fspath(path)} is not valid TOML: {exc}") from None
    except RecursionError:
        raise SweepSpecError(f"{os.fspath(path)} is not valid TOML: nested too deeply") from None
    except OSError as exc:
        raise SweepSpecError(f"{os.fspath(path)} cannot be read ({type(exc).__name__}: {exc})") from None
    allowed = {"seeds", "chunk", "plant", "plants", "grid", "points", "fixed"}
    extra = set(doc) - allowed
    if extra:
        raise SweepSpecError(f"{os.fspath(path)}: unknown top-level keys {sorted(extra)} "
                             f"(a study has {', '.join(sorted(allowed))})")
    if ("plant" in doc) == ("plants" in doc):
        raise SweepSpecError(f"{os.fspath(path)}: give exactly one of [plant] and [plants.NAME]")
    if "plant" in doc:
        plant = _toml_plant("[plant]", doc["plant"])
    else:
        if not isinstance(doc["plants"], Mapping) or not doc["plants"]:
            raise SweepSpecError("[plants] must hold one table per plant: [plants.NAME]")
        plant = {k: _toml_plant(f"[plants.{k}]", v) for k, v in doc["plants"].items()}
    if "grid" in doc and "points" in doc:
        raise SweepSpecError(f"{os.fspath(path)}: give [grid] (a Cartesian product) or [[points]], not both")
    grid = doc.get("grid", doc.get("points", {}))
    if "seeds" not in doc:
        raise SweepSpecError(f"{os.fspath(path)}: seeds is missing (a count, a list, or {{start, stop}})")
    fixed = doc.get("fixed", {})
    if not isinstance(fixed, Mapping):
        raise SweepSpecError("[fixed] must be a table of keywords")
    own = {"threads": "the --threads option", "plant": "[plant] or [plants.NAME]", "seeds": "the top-level seeds",
           "chunk": "the top-level chunk", "grid": "[grid] or [[points]]", "client": "--scheduler / --workers",
           "out": "--out", "progress": "--quiet"}
    for k in fixed:
        if k in own:
            raise SweepSpecError(
                f"{os.fspath(path)}: [fixed] {k} is not a keyword of the runs; it is given by {own[k]}"
            )
    return {"plant": plant, "grid": grid, "seeds": doc["seeds"], "fixed": dict(fixed), "chunk": doc.get("chunk")}
