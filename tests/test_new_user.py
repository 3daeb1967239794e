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
    # the p × p loop reads the count the same way
    plant = lqgltr.quadtank.arx_plant("P-", Ts=5.0, sigma2=0.01)
    c = lqgltr.monte_carlo(plant, seeds=3, N=100, warmup=40)
    d = lqgltr.monte_carlo(plant, seeds=range(3), N=100, warmup=40)
    assert np.array_equal(c.var, d.var) and c.var.shape == (3, 2) and c.seeds.tolist() == [0, 1, 2]


# --------------------------------------------------------------------------------------
# plants as users hold them: python-control and scipy.signal systems, converted once
# --------------------------------------------------------------------------------------

ct = pytest.importorskip("control")


def _same(a, b):
    return np.array_equal(a.y, b.y) and np.array_equal(a.u, b.u) and a.var == b.var


def test_simulate_and_monte_carlo_take_python_control_and_scipy_systems():
    import scipy.signal as sig

    from lqgltr import interop

    G = ct.tf([1, 5], [1, 6, 11, 6])
    Gd = ct.sample_system(G, 0.5)  # dt honoured
    ref_c = lqgltr.simulate(interop.from_control(G), form="continuous", Ts=0.5, N=150, rho=1e-2, seed=3)
    assert _same(lqgltr.simulate(G, form="continuous", Ts=0.5, N=150, rho=1e-2, seed=3), ref_c)
    assert _same(lqgltr.simulate(ct.ss(G), form="continuous", Ts=0.5, N=150, rho=1e-2, seed=3),
                 lqgltr.simulate(interop.from_control(ct.ss(G)), form="continuous", Ts=0.5, N=150, rho=1e-2,
                                 seed=3))
    ref_d = lqgltr.simulate(interop.from_control(Gd), N=150, seed=4)
    assert _same(lqgltr.simulate(Gd, N=150, seed=4), ref_d)
    s = sig.lti([1, 5], [1, 6, 11, 6])
    assert _same(lqgltr.simulate(s, form="continuous", Ts=0.5, N=150, rho=1e-2, seed=3),
                 lqgltr.simulate(interop.from_scipy(s), form="continuous", Ts=0.5, N=150, rho=1e-2, seed=3))
    a = lqgltr.monte_carlo(ct.ss(Gd), seeds=6, N=100)
    b = lqgltr.monte_carlo(interop.from_control(ct.ss(Gd)), seeds=6, N=100)
    assert np.array_equal(a.var, b.var)


def test_sweep_lqg_problem_and_lq_gain_take_python_control_systems():
    from lqgltr import interop

    Gd = ct.sample_system(ct.tf([1, 5], [1, 6, 11, 6]), 0.5)  # callable: not a function of Ts
    df = lqgltr.sweep(Gd, {"form": ["shift", "delta"]}, seeds=3, N=60, progress=False)
    ref = lqgltr.sweep(interop.from_control(Gd), {"form": ["shift", "delta"]}, seeds=3, N=60, progress=False)
    assert df["var"].tolist() == ref["var"].tolist()
    sys_d = ct.ss(Gd)
    ours = lqgltr.lq_gain(sys_d, 1e-2)
    assert np.array_equal(ours.Kc, lqgltr.lq_gain(interop.from_control(sys_d), 1e-2).Kc)
    prob = lqgltr.LQGProblem(sys_d, rho=1e-2, Sw=np.eye(3), Sv=np.eye(1))
    assert isinstance(prob.plant, lqgltr.DiscreteStateSpace) and prob.plant.Ts == 0.5


def test_armax_given_a_system_names_the_conversion():
    G = ct.tf([0.1, 0.07], [1, -1.2, 0.44], 0.5)
    with pytest.raises(lqgltr.InvalidParameterError, match="ARMAX.from_control"):
        lqgltr.ARMAX(G, [1.0])
    m = lqgltr.ARMAX.from_control(G)
    assert m.a.tolist() == [-1.2, 0.44]
