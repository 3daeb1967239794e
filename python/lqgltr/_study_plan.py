"""The plan of a study: its plants, grid points, seeds and column schema, cut into chunks,
and the unit of work, :func:`run_chunk` (how :func:`lqgltr.sweep` cuts a study into
work is in :mod:`lqgltr._study`).

A chunk is a block of consecutive rows of the result table; :func:`run_chunk` runs it
from a small JSON spec (plant description, keywords, seed range), never from data, so
that it runs anywhere with the same result.
"""

from __future__ import annotations

import hashlib
import inspect
import itertools
import json
import math
import numbers
from dataclasses import dataclass
from typing import Any, Callable, Iterable, Mapping, Optional, Sequence, Union

import numpy as np

from . import _core
from ._run_args import _monte_carlo_args
from ._study_store import (
    _RESULT_COLUMNS,
    FORMAT,
    MAX_ROWS,
    SAFEGUARDS,
    _arrow_schema,
    _dumps,
    _spec_digest,
    _study_digest,
    _table_digest,
)
from ._validate import _positive_scalar, _range_len, _seed_count
from .adaptive import monte_carlo, simulate
from .armax import ARMAX
from .config import merged, shown
from .errors import InputError, InvalidParameterError, ShapeError, SweepMismatchError, SweepSpecError
from .lti import DiscreteStateSpace, StateSpace
from .mimo import is_mimo
from .noise import NoisyPlant
from .schedule import PlantSchedule
from .switches import SwitchMeasures

__all__ = ["run_chunk", "describe_plant", "build_plant", "KEYWORDS"]

_SIM_PARAMS = inspect.signature(simulate).parameters
_MC_PARAMS = inspect.signature(monte_carlo).parameters

#: Keywords a grid point (or ``fixed``) may set: those :func:`lqgltr.monte_carlo` passes
#: to the loop (the keywords of :func:`lqgltr.simulate` except the per-run ones, what a
#: single run records, and ``config``, which is an argument of :func:`sweep` itself),
#: its ``telemetry`` and ``margin_threshold``, which add the columns ``min_disk_margin``
#: and ``share_below_margin``, and its ``switch_measures``, which adds
#: ``peak_after_switch``, ``recovery_time`` and ``b1_error``.
KEYWORDS = tuple(p for p in _SIM_PARAMS
                 if p not in ("plant", "seed", "noise", "trajectories", "decimate", "substeps", "config",
                              "alarms", "max_events")) + ("margin_threshold", "switch_measures")

_DEFAULTS = {p: shown((_SIM_PARAMS[p] if p in _SIM_PARAMS else _MC_PARAMS[p]).default) for p in KEYWORDS}

#: The table's columns of a study whose runs record telemetry.
MARGIN_COLUMNS = {"min_disk_margin": "float64", "share_below_margin": "float64"}

#: The table's columns of a study whose runs measure the plant's switches
#: (:meth:`lqgltr.MonteCarloResult.to_pandas`' summary of each run).
SWITCH_COLUMNS = {"peak_after_switch": "float64", "recovery_time": "float64", "b1_error": "float64"}

#: Estimated cost of one sample, single core, in seconds (the adaptive loop on the
#: paper's plant, BENCHMARKS.md "Adaptive loop"); only used to cut default chunks.
_COST = {"cheap": 80e-9, "lq": 400e-9, "continuous": 1000e-9}

#: Estimated cost of one telemetry row's disk margin, in seconds (BENCHMARKS.md,
#: "Telemetry and events").
_MARGIN_ROW_SECONDS = 8e-3

#: Estimated single-core work of a default chunk, in seconds, at most ...
CHUNK_SECONDS = 1.0

#: ... and at least (a small study is cut into CHUNKS_PER_SLOT chunks per core of the
#: cluster, or 4 locally, but not below this). The per-chunk overhead is a few
#: milliseconds (BENCHMARKS.md, "Studies"), under 5 % of this.
MIN_CHUNK_SECONDS = 0.5

CHUNKS_PER_SLOT = 4

_MAX_SEED = 2**63 - 1


# ---------------------------------------------------------------------------------------
# plants: described as JSON, rebuilt identically wherever a chunk runs


def _floats(x: Any) -> list:
    return np.asarray(x, dtype=float).tolist()


def describe_plant(plant: Any) -> dict:
    """A JSON description of a plant object, from which :func:`build_plant` rebuilds it
    exactly (floats survive JSON unchanged)."""
    from .interop import as_model

    plant = as_model(plant)  # a python-control / scipy.signal system, converted once
    if isinstance(plant, PlantSchedule):
        if plant.p != 1 or plant._is_mimo_schedule():
            raise ShapeError(f"a sweep runs single-channel plants; this schedule has p = {plant.p} channels "
                             "(lqgltr.monte_carlo runs it)")
        return {"kind": "PlantSchedule", "keyframes": [[t, describe_plant(pl)] for t, pl in plant.keyframes],
                "interpolation": plant.interpolation, "drift": plant.drift, "drift_seed": plant.drift_seed,
                "keep_stable": plant.keep_stable, "keep_minimum_phase": plant.keep_minimum_phase}
    if isinstance(plant, StateSpace):
        return {"kind": "StateSpace", "A": _floats(plant.A), "B": _floats(plant.B), "C": _floats(plant.C),
                "D": _floats(plant.D), "K": None if plant.K is None else _floats(plant.K)}
    if isinstance(plant, NoisyPlant):
        meas = ("V", plant.V) if plant.V is not None else ("measurement_variance", plant.measurement_covariance(1.0))
        return {"kind": "NoisyPlant", "A": _floats(plant.A), "B": _floats(plant.B), "C": _floats(plant.C),
                "E": _floats(plant.E), "W": _floats(plant.W), meas[0]: _floats(meas[1])}
    if isinstance(plant, DiscreteStateSpace):
        return {"kind": "DiscreteStateSpace", "F": _floats(plant.F), "G": _floats(plant.G),
                "H": _floats(plant.H), "D": _floats(plant.D), "K": None if plant.K is None else _floats(plant.K),
                "Ts": float(plant.Ts), "form": plant.form}
    if all(hasattr(plant, k) for k in ("a", "b", "sigma2")):  # lqgltr.ARMAX, or what monte_carlo accepts as one
        if not isinstance(plant, ARMAX):  # checked as the ARMAX class checks its arguments
            plant = ARMAX(plant.a, plant.b, getattr(plant, "c", ()), sigma2=plant.sigma2, Ts=getattr(plant, "Ts", None))
        out = {"kind": "ARMAX", "a": _floats(plant.a), "b": _floats(plant.b), "c": _floats(plant.c),
               "sigma2": float(plant.sigma2), "Ts": None if plant.Ts is None else float(plant.Ts)}
        if plant.delay:  # only then: the description of a plant without one is unchanged
            out["delay"] = plant.delay
        return out
    raise InvalidParameterError(
        "plant must be an lqgltr.ARMAX, lqgltr.DiscreteStateSpace, lqgltr.StateSpace, lqgltr.NoisyPlant or "
        "lqgltr.PlantSchedule, a function "
        f"Ts -> plant, or a dict name -> plant; got {type(plant).__name__}"
    )


def build_plant(d: Mapping) -> Any:
    """The plant object of a :func:`describe_plant` description."""
    kind = d["kind"]
    if kind == "ARMAX":
        return ARMAX(d["a"], d["b"], d["c"], sigma2=d["sigma2"], Ts=d["Ts"], delay=d.get("delay", 0))
    if kind == "StateSpace":
        return StateSpace(d["A"], d["B"], d["C"], d["D"], K=d["K"])
    if kind == "DiscreteStateSpace":
        return DiscreteStateSpace(d["F"], d["G"], d["H"], d["D"], Ts=d["Ts"], form=d["form"], K=d["K"])
    if kind == "PlantSchedule":
        return PlantSchedule([(t, build_plant(pl)) for t, pl in d["keyframes"]], interpolation=d["interpolation"],
                             drift=d["drift"], drift_seed=d["drift_seed"], keep_stable=d["keep_stable"],
                             keep_minimum_phase=d["keep_minimum_phase"])
    if kind == "NoisyPlant":
        return NoisyPlant(d["A"], d["B"], d["C"], E=d["E"], W=d["W"], V=d.get("V"),
                          measurement_variance=d.get("measurement_variance"))
    raise InvalidParameterError(f"unknown plant kind {kind!r}")


# ---------------------------------------------------------------------------------------
# validation: the one place that knows what monte_carlo checks before it runs


def _check_point(plant: Any, kw: Mapping) -> None:
    """Raise the typed error :func:`lqgltr.monte_carlo` would raise for ``plant`` and
    keywords ``kw``, without running anything.

    The arguments are prepared by ``monte_carlo``'s own function (the configuration is
    a :class:`~lqgltr.LoopConfig`, validated by the core when it is built) and checked
    by the core's ``check_monte_carlo``, which makes every check ``monte_carlo`` makes
    before it starts its threads.  Defaults are :func:`lqgltr.simulate`'s.  A ``p × p``
    plant, which ``monte_carlo`` runs, is refused: the table holds one channel's
    statistics.
    """
    if is_mimo(plant):
        raise ShapeError(f"a sweep runs single-channel plants; this one is {plant.shape[0]}x{plant.shape[1]} "
                         "(lqgltr.monte_carlo runs a square p x p plant)")
    kw = _monte_carlo_kwargs(kw)
    N = kw.pop("N", _DEFAULTS["N"])
    window = kw.pop("window", None)
    args = _monte_carlo_args(plant, [0], window, N, None, kw)
    _core.check_monte_carlo(args.runs, args.seeds, args.threads)


def _monte_carlo_kwargs(kw: Mapping) -> dict:
    """A point's keywords as :func:`lqgltr.monte_carlo` takes them: the JSON form of the
    switch measures' settings (see :func:`_switch_value`) as a :class:`~lqgltr.SwitchMeasures`."""
    kw = dict(kw)
    if isinstance(kw.get("switch_measures"), Mapping):
        kw["switch_measures"] = SwitchMeasures(**kw["switch_measures"])
    return kw


def _switch_value(where: str, v: Any) -> Any:
    """``switch_measures`` as a study holds it: ``True``, ``False``, ``None`` or the JSON
    dict ``{"band": float, "window": int}`` of an :class:`~lqgltr.SwitchMeasures` (given
    as one or as that dict)."""
    if v is None or isinstance(v, (bool, np.bool_)):
        return None if v is None else bool(v)
    if isinstance(v, Mapping):
        if not set(v) <= {"band", "window"}:
            raise SweepSpecError(f"{where}: switch_measures takes the keys 'band' and 'window', got {sorted(v)}")
        try:
            v = SwitchMeasures(**v)
        except InputError as exc:
            raise SweepSpecError(f"{where}: switch_measures: {exc}") from exc
    if isinstance(v, SwitchMeasures):
        return {"band": float(v.band), "window": int(v.window)}
    raise SweepSpecError(f"{where}: switch_measures must be True, False, an lqgltr.SwitchMeasures or a dict "
                         f"{{'band': ..., 'window': ...}}, got {type(v).__name__}")


def _value(k: str, where: str, v: Any) -> Any:
    """A grid or fixed value of keyword ``k`` as the study holds it."""
    return _switch_value(where, v) if k == "switch_measures" else _canonical(where, v)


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
    seeds = _seed_count(seeds, MAX_ROWS, SweepSpecError)  # a count n is range(n), as in monte_carlo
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
    every = kw.get("telemetry")
    margins = float(N // every) * _MARGIN_ROW_SECONDS if isinstance(every, int) and every > 0 else 0.0
    return float(N) * c * max(1.0, float(order) / 2.0) ** 2 + margins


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
        if ("margin_threshold" in self.fixed or any("margin_threshold" in p for p in self.points)) and not any(
                kw.get("telemetry") is not None for kw in self.kwargs):
            raise SweepSpecError("margin_threshold needs telemetry=k at some point: the disk margins are those of "
                                 "the telemetry rows")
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
            out[k] = _value(k, k, v)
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
                vals = [_value(k, f"grid[{k!r}]", v) for v in vals]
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
            points.append({k: _value(k, f"grid point {i}: {k}", v) for k, v in p.items()})
        if not points:
            raise SweepSpecError("grid is an empty list: a study needs at least one point")
        return points

    def _kwargs(self, p: Mapping) -> dict:
        kw = dict(self.fixed)
        kw.update({k: v for k, v in p.items() if k != "plant"})
        if kw.get("telemetry") is None:  # a point without telemetry has no margins to threshold
            kw.pop("margin_threshold", None)
        if not kw.get("switch_measures"):  # False or None: the point runs without the measures
            kw.pop("switch_measures", None)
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
                    try:  # the check simulate makes of Ts, before the user's function sees it
                        Ts = _positive_scalar("Ts", Ts)
                    except InputError as exc:
                        raise SweepSpecError(f"grid point {i} of {len(self.points)} ({_point_label(p)}): {exc}",
                                             index=i, point=dict(p)) from exc
                    try:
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
        cols.update(_RESULT_COLUMNS)
        cols.update({s: "int64" for s in SAFEGUARDS})
        if any(kw.get("telemetry") is not None for kw in self.kwargs):
            cols.update(MARGIN_COLUMNS)
        if any("switch_measures" in kw for kw in self.kwargs):
            cols.update(SWITCH_COLUMNS)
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
        schema = self.columns()
        for name in (*MARGIN_COLUMNS, *SWITCH_COLUMNS):
            if name in schema:
                cols[name] = np.asarray(result[name], dtype=np.float64)
        if any(len(v) != n for v in cols.values()):
            raise RuntimeError("a chunk returned the wrong number of runs")  # pragma: no cover
        return pa.table(cols, schema=_arrow_schema(schema))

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
        ``var``, ``ms``, ``ms_u``, ``diverged_at`` (0 where the run did not diverge),
        ``safeguards`` (name → int64 array), ``min_disk_margin`` and
        ``share_below_margin`` (NaN for a point without telemetry), ``peak_after_switch``,
        ``recovery_time`` and ``b1_error`` (NaN for a point without switch measures), one
        entry per run in row order.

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
        mc = monte_carlo(plant, seeds=_expand(seg["seeds"]), threads=task["threads"], progress=False,
                         **_monte_carlo_kwargs(seg["kwargs"]))
        parts.append(mc)
    switches = [m._switch_summary() for m in parts]
    return {
        "var": np.concatenate([m.var for m in parts]),
        "ms": np.concatenate([m.ms for m in parts]),
        "ms_u": np.concatenate([m.ms_u for m in parts]),
        "diverged_at": np.concatenate([m.diverged_at for m in parts]),
        "safeguards": {s: np.concatenate([np.asarray(m.seed_safeguards[s], dtype=np.int64) for m in parts])
                       for s in SAFEGUARDS},
        **{name: np.concatenate([np.full(len(m.seeds), np.nan) if getattr(m, name) is None
                                 else np.asarray(getattr(m, name), dtype=np.float64) for m in parts])
           for name in MARGIN_COLUMNS},
        **{name: np.concatenate([sw.get(name, np.full(len(m.seeds), np.nan)) for m, sw in zip(parts, switches)])
           for name in SWITCH_COLUMNS},
    }
