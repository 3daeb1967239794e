"""TOML study files, the command line's input: :func:`load_study` reads one into the
arguments of :func:`lqgltr.sweep` (``examples/paper_study.toml`` is an example)."""

from __future__ import annotations

import os
import sys
from typing import Any, Mapping, Sequence, Union

from .armax import ARMAX
from .errors import InputError, InvalidParameterError, SweepSpecError
from .lti import DiscreteStateSpace, StateSpace

__all__ = ["load_study", "TransferFunctionPlant"]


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
