"""What a new user trips over, each seen as a new user would: a polynomial written with
its leading 1, submodules after ``import lqgltr``, ``--version``, the message for a bad
``Ts``, results and controllers that say what they hold, ``seeds=200``."""

from __future__ import annotations

import subprocess
import sys
import warnings

import numpy as np
import pytest

import lqgltr
from lqgltr.paper import paper_plant


def test_a_polynomial_with_its_leading_one_warns_and_names_from_polynomials():
    with pytest.warns(lqgltr.ModelConventionWarning, match="from_polynomials") as rec:
        m = lqgltr.ARMAX([1, -1.2, 0.44], [0.1, 0.07], Ts=0.5)  # MATLAB idpoly / ct.tf style
    assert "-1.802" in str(rec[0].message)  # the pole the leading 1 made
    assert m.na == 3  # still the model as written: a warning, not a silent fix
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        full = lqgltr.ARMAX.from_polynomials([1, -1.2, 0.44], [0, 0.1, 0.07], Ts=0.5)
        assert full.a.tolist() == [-1.2, 0.44]
        lqgltr.ARMAX([1.0, 0.5], [1.0], Ts=1.0)  # a1 = 1 and stable: a legitimate model
        lqgltr.ARMAX([-1.2, 0.44], [0.1, 0.07], Ts=0.5)


def test_submodules_load_on_first_use_without_matplotlib_at_import():
    code = (
        "import sys, lqgltr\n"
        "assert 'matplotlib' not in sys.modules\n"
        "assert lqgltr.paper.paper_plant(0.5).n == 3\n"
        "assert lqgltr.interop.__name__ == 'lqgltr.interop'\n"
        "assert callable(lqgltr.plots.sweep_figures)\n"
        "assert 'paper' in dir(lqgltr)\n"
        "try:\n    lqgltr.no_such_thing\nexcept AttributeError:\n    pass\nelse:\n    raise SystemExit(1)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr


def test_the_command_line_has_a_version():
    out = subprocess.run([sys.executable, "-m", "lqgltr", "--version"], capture_output=True, text=True)
    assert out.returncode == 0 and out.stdout.strip() == f"lqgltr {lqgltr.__version__}"


@pytest.mark.parametrize("Ts", [-1.0, 0.0, float("inf")])
def test_a_bad_sampling_period_is_named_as_such(Ts):
    with pytest.raises(lqgltr.InvalidParameterError, match="must be a finite number > 0"):
        lqgltr.simulate(paper_plant(0.5), Ts=Ts, N=20)


def test_results_and_controllers_say_what_they_hold_in_one_line():
    r = lqgltr.simulate(paper_plant(0.5), N=200, seed=1)
    text = repr(r)
    assert text.startswith("SimulationResult(N=200") and "var=" in text and "\n" not in text and len(text) < 400
    mc = lqgltr.monte_carlo(paper_plant(0.5), seeds=8, N=100)
    text = repr(mc)
    assert text.startswith("MonteCarloResult(8 seeds") and "median" in text and len(text) < 400
    ctl = lqgltr.AdaptiveController(form="delta", Ts=0.2, u_max=2.0)
    text = repr(ctl)
    assert "Ts=0.2" in text and "first 10 outputs are N(0, 1²) noise" in text and "u_max=2" in text
    assert "object at 0x" not in text


def test_monte_carlo_takes_a_seed_count_as_sweep_does():
    a = lqgltr.monte_carlo(paper_plant(0.5), seeds=12, N=100)
    b = lqgltr.monte_carlo(paper_plant(0.5), seeds=range(12), N=100)
    assert np.array_equal(a.var, b.var) and a.seeds.tolist() == list(range(12))
