"""The package is typed (``py.typed``): every function and method of the public API
carries annotations for its parameters and its return value, so that a type checker
reads the package's own types instead of treating the calls as ``Any``."""

from __future__ import annotations

import importlib
import inspect
import pathlib

import pytest

import lqgltr

PUBLIC_MODULES = ["lqgltr", "lqgltr.mimo", "lqgltr.interop", "lqgltr.plots", "lqgltr.paper", "lqgltr.quadtank",
                  "lqgltr.cli", "lqgltr.estimation", "lqgltr.config", "lqgltr.timebase"]


def _missing(fn) -> list[str]:
    sig = inspect.signature(fn)
    out = [name for i, (name, p) in enumerate(sig.parameters.items())
           if p.annotation is inspect.Parameter.empty and not (i == 0 and name in ("self", "cls"))]
    if sig.return_annotation is inspect.Signature.empty and fn.__name__ != "__init__":
        out.append("return")
    return out


def _callables():
    for modname in PUBLIC_MODULES:
        mod = importlib.import_module(modname)
        for name in getattr(mod, "__all__", ()):
            obj = getattr(mod, name)
            if inspect.isfunction(obj):
                yield f"{modname}.{name}", obj
            elif inspect.isclass(obj) and obj.__module__.startswith("lqgltr"):
                for klass in obj.__mro__:
                    if not klass.__module__.startswith("lqgltr") or klass.__module__ == "lqgltr._core":
                        continue
                    for attr, member in vars(klass).items():
                        if attr.startswith("_") and attr not in ("__init__", "__new__"):
                            continue
                        if isinstance(member, (classmethod, staticmethod)):
                            member = member.__func__
                        elif isinstance(member, property):
                            member = member.fget
                        if inspect.isfunction(member) and member.__module__.startswith("lqgltr"):
                            # dataclass-generated __init__ (annotated from the fields) and lambdas
                            # of property(lambda self: ...) are not written by hand
                            if member.__name__ == "<lambda>":
                                continue
                            yield f"{modname}.{name}.{attr}", member


def test_py_typed_ships_beside_the_stub():
    pkg = pathlib.Path(lqgltr.__file__).parent
    assert (pkg / "py.typed").is_file() and (pkg / "_core.pyi").is_file()


def test_public_api_is_annotated():
    missing = {name: m for name, fn in _callables() if (m := _missing(fn))}
    assert not missing, missing


@pytest.mark.parametrize("name", ["simulate", "monte_carlo", "kalman_gains", "discrete_filter_gains", "dare"])
def test_annotated_functions_are_found(name):
    assert any(n.endswith(f".{name}") for n, _ in _callables())
