"""The Examples sections of the package's docstrings run and print what they show."""

import doctest
import importlib
import pkgutil

import pytest

import lqgltr

MODULES = sorted(m.name for m in pkgutil.iter_modules(lqgltr.__path__) if m.name != "__main__")


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples(name):
    mod = importlib.import_module(f"lqgltr.{name}")
    failures = []
    runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    for test in doctest.DocTestFinder().find(mod):  # the objects defined in the module
        runner.run(test, out=failures.append)
    assert not failures, "".join(failures)
