"""Bit-for-bit regression: the adaptive loop reproduces the stored trajectories.

``tests/data/golden.json`` holds SHA-256 digests of ``y``, ``u``, ``θ̂`` and the exact
statistics of the cases in ``tests/golden_cases.py``, written before the package was
reorganised; reorganising (and speeding up) the code must not move a single bit.
Independent correctness is checked elsewhere (``tests/test_adaptive.py`` against the
NumPy reference loop); this test only pins the numbers down.
"""

from __future__ import annotations

import json
import pathlib

import golden_cases as gc
import pytest

GOLDEN = json.loads((pathlib.Path(__file__).parent / "data" / "golden.json").read_text())


@pytest.mark.parametrize("name", sorted(gc.SIM))
def test_simulate_bit_identical(name):
    assert gc.run_sim(gc.SIM[name]) == GOLDEN[name]


@pytest.mark.parametrize("name", sorted(gc.MC))
def test_monte_carlo_bit_identical(name):
    assert gc.run_mc(gc.MC[name]) == GOLDEN[name]


def test_every_case_is_stored():
    assert set(GOLDEN) == set(gc.SIM) | set(gc.MC)
