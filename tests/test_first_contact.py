"""A new user's first calls: the plants they hold (python-control, scipy.signal) taken by
every function that takes a plant, and messages that name the conversion to use."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.signal as sig

import lqgltr
from lqgltr import interop

ct = pytest.importorskip("control")

OMEGA = np.geomspace(1e-2, 6.0, 40)


def _plant_ct():
    return ct.tf([1, 5], [1, 6, 11, 6])  # (s + 5)/((s + 1)(s + 2)(s + 3)), section 7


# --------------------------------------------------------------------------------------
# plants as users hold them
# --------------------------------------------------------------------------------------


def test_recovery_for_takes_python_control_and_scipy_systems():
    Gd = ct.ss(ct.sample_system(_plant_ct(), 0.5))
    ours = interop.from_control(Gd)
    assert isinstance(ours, lqgltr.DiscreteStateSpace) and ours.Ts == 0.5
    Kf = lqgltr.discrete_filter_gains(ours, Sw=np.eye(3), Sv=np.eye(1)).Kf
    ref = lqgltr.recovery_for(ours, Kf, OMEGA, rho=1e-2)
    got = lqgltr.recovery_for(Gd, Kf, OMEGA, rho=1e-2)
    assert got.Ts == 0.5 and got.form == "shift"
    np.testing.assert_array_equal(got.ratio, ref.ratio)
    s = sig.dlti(ours.F, ours.G, ours.H, ours.D, dt=0.5)
    got_s = lqgltr.recovery_for(s, lqgltr.discrete_filter_gains(interop.from_scipy(s), Sw=np.eye(3), Sv=np.eye(1)).Kf,
                                OMEGA, rho=1e-2)
    assert got_s.Ts == 0.5 and np.all(np.isfinite(got_s.ratio))


def test_recovery_for_refuses_other_objects_naming_what_it_takes():
    with pytest.raises(lqgltr.InvalidParameterError, match="python-control / scipy.signal"):
        lqgltr.recovery_for(object(), np.ones((3, 1)), OMEGA)


def test_feedback_loop_takes_python_control_systems():
    Gd = ct.ss(ct.sample_system(_plant_ct(), 0.5))
    plant = interop.from_control(Gd)
    Kf = lqgltr.discrete_filter_gains(plant, Sw=np.eye(3), Sv=np.eye(1)).Kf
    comp = lqgltr.compensator(plant, Kc=lqgltr.lq_gain(plant, rho=1e-2).Kc, Kf=Kf)
    ref = lqgltr.feedback_loop(plant, comp)
    for p, k in ((Gd, comp), (plant, comp.to_control()), (Gd, comp.to_control())):
        got = lqgltr.feedback_loop(p, k)
        assert isinstance(got, lqgltr.DiscreteStateSpace) and got.Ts == 0.5
        np.testing.assert_allclose(np.sort_complex(got.poles()), np.sort_complex(ref.poles()), atol=1e-9)


def test_feedback_loop_of_continuous_and_discrete_names_both():
    with pytest.raises(lqgltr.InvalidParameterError, match="StateSpace and DiscreteStateSpace"):
        lqgltr.feedback_loop(ct.ss(_plant_ct()), ct.ss(ct.sample_system(_plant_ct(), 0.5)))


def test_recovery_panels_take_a_continuous_python_control_system():
    from lqgltr.plots import recovery_panels

    ref = recovery_panels(interop.from_control(_plant_ct()), 0.5, n_freq=30)
    got = recovery_panels(_plant_ct(), 0.5, n_freq=30)
    assert [t for t, _ in got] == [t for t, _ in ref] and len(got) == 4
    for (_, a), (_, b) in zip(got, ref):
        np.testing.assert_allclose(a.ratio, b.ratio, rtol=1e-9)
    with pytest.raises(lqgltr.InvalidParameterError, match="continuous"):
        recovery_panels(ct.sample_system(_plant_ct(), 0.5), 0.5)


def test_mimo_armax_from_state_space_takes_python_control_systems():
    A, B, C = np.diag([-1.0, -2.0]), np.eye(2), np.array([[1.0, 0.5], [0.0, 1.0]])
    sys = ct.ss(A, B, C, np.zeros((2, 2)))
    got = lqgltr.MimoARMAX.from_state_space(sys, Ts=0.5)
    ref = lqgltr.MimoARMAX.from_state_space(lqgltr.StateSpace(A, B, C), Ts=0.5)
    np.testing.assert_array_equal(got.A, ref.A)
    np.testing.assert_array_equal(got.B, ref.B)
    assert got.Ts == 0.5
    got_d = lqgltr.MimoARMAX.from_state_space(ct.sample_system(sys, 0.5))  # dt honoured: no Ts needed
    assert got_d.Ts == 0.5
    np.testing.assert_allclose(got_d.A, ref.A, atol=1e-12)


@pytest.mark.parametrize("make, conversion", [
    (lambda: ct.sample_system(_plant_ct(), 0.5), "ARMAX.from_control(sys"),
    (lambda: ct.ss(ct.sample_system(_plant_ct(), 0.5)), "ARMAX.from_control(sys"),
    (lambda: _plant_ct(), "ARMAX.from_continuous(sys.num[0][0], sys.den[0][0], Ts="),
    (lambda: sig.dlti([0.1, 0.07], [1, -1.2, 0.44], dt=0.5), "ARMAX.from_scipy(sys"),
    (lambda: sig.lti([1, 5], [1, 6, 11, 6]), "ARMAX.from_continuous(sys.to_tf().num, sys.to_tf().den, Ts="),
])
def test_armax_of_a_system_alone_names_the_conversion(make, conversion):
    with pytest.raises(lqgltr.InvalidParameterError) as info:
        lqgltr.ARMAX(make())  # the system as the only argument, as a new user tries first
    assert conversion in str(info.value)


def test_the_conversions_armax_names_work_as_written():
    G = _plant_ct()
    s = sig.lti([1, 5], [1, 6, 11, 6])
    from_ct = lqgltr.ARMAX.from_continuous(G.num[0][0], G.den[0][0], Ts=0.5)
    from_sp = lqgltr.ARMAX.from_continuous(s.to_tf().num, s.to_tf().den, Ts=0.5)
    # eq. (41): the poles of the sampled plant are exp(-Ts), exp(-2 Ts), exp(-3 Ts)
    expected = np.sort(np.exp(-0.5 * np.array([1.0, 2.0, 3.0])))
    for m in (from_ct, from_sp):
        np.testing.assert_allclose(np.sort(np.roots(np.r_[1.0, m.a])), expected, rtol=1e-10)


def test_armax_without_b_is_still_a_type_error():
    with pytest.raises(TypeError, match="'b'"):
        lqgltr.ARMAX([0.5])


def test_the_full_polynomial_of_a_model_without_poles_warns_too():
    # A(q⁻¹) = 1 written as MATLAB's idpoly writes it: a1 = 1, a pole at -1 (not stable)
    with pytest.warns(lqgltr.ModelConventionWarning, match="ARMAX.from_polynomials"):
        m = lqgltr.ARMAX([1.0], [0.5], Ts=1.0)
    assert not m.is_stable()
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        lqgltr.ARMAX.from_polynomials([1.0], [0.0, 0.5], Ts=1.0)  # the same polynomials, meant so


# --------------------------------------------------------------------------------------
# submodules after ``import lqgltr``
# --------------------------------------------------------------------------------------


def test_every_public_submodule_is_an_attribute_and_listed_after_import_lqgltr():
    import pkgutil
    import subprocess
    import sys

    names = sorted(m.name for m in pkgutil.iter_modules(lqgltr.__path__) if not m.name.startswith("_"))
    assert {"interop", "plots", "paper", "cli", "mimo"} <= set(names)
    code = (
        "import sys, lqgltr\n"
        f"names = {names!r}\n"
        "listed = dir(lqgltr)\n"
        "assert all(n in listed for n in names), [n for n in names if n not in listed]\n"
        "assert 'matplotlib' not in sys.modules\n"
        "for n in names:\n"
        "    assert getattr(lqgltr, n).__name__ == 'lqgltr.' + n\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr


# --------------------------------------------------------------------------------------
# the command line
# --------------------------------------------------------------------------------------


def _png_size(path):
    import struct

    head = path.read_bytes()[:24]
    assert head[:8] == b"\x89PNG\r\n\x1a\n"
    return struct.unpack(">II", head[16:24])


def test_reproduce_writes_its_figures_at_dpi(tmp_path):
    from lqgltr import cli

    rc = cli.main(["reproduce", "--out", str(tmp_path), "--seeds", "2", "--no-sensitivity", "--quiet",
                   "--no-fast-sampling", "--no-robustness", "--dpi", "40"])
    assert rc == 0
    # the LTR pictures get the resolution too: 13 x 8 inches, the convergence 11 x 5.5 inches
    assert _png_size(tmp_path / "ltr_nominal.png") == (520, 320)
    assert _png_size(tmp_path / "ltr_convergence.png") == (440, 220)
    # the case figures are 8 x 8 inches, the distribution 9 x 4.5 inches
    assert _png_size(tmp_path / "case_shift_Ts0.5.png") == (320, 320)
    assert _png_size(tmp_path / "variance_distribution.png") == (360, 180)


def test_reproduce_refuses_a_bad_dpi_before_any_run(tmp_path, capsys):
    from lqgltr import cli, paper

    with pytest.raises(SystemExit) as info:
        cli.main(["reproduce", "--out", str(tmp_path / "a"), "--dpi", "0"])
    assert info.value.code == 2 and "--dpi" in capsys.readouterr().err
    for bad in (0, -5, float("nan"), 10**6):
        with pytest.raises(lqgltr.InputError, match="dpi"):  # NonFiniteError for NaN
            paper.reproduce(out=str(tmp_path / "b"), seeds=2, dpi=bad, progress=False)
    assert not (tmp_path / "b").exists()


def test_every_subcommand_that_writes_figures_takes_dpi():
    from lqgltr import cli

    parser = cli.build_parser()
    sub = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    for name in ("reproduce", "ltr", "sweep"):
        opts = {o for a in sub.choices[name]._actions for o in a.option_strings}
        assert "--dpi" in opts, name


# --------------------------------------------------------------------------------------
# messages: the sampling period, seed counts
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize("Ts", [-1.0, 0.0, float("nan")])
def test_sweep_checks_a_grid_ts_before_calling_the_plant_function(Ts):
    from lqgltr.errors import SweepSpecError

    calls = []

    def plant(Ts):
        calls.append(Ts)
        return ct.sample_system(_plant_ct(), Ts)

    with pytest.raises(SweepSpecError) as info:
        lqgltr.sweep(plant, {"Ts": [0.5, Ts]}, seeds=2, N=20, progress=False)
    text = str(info.value)
    assert text.startswith("grid point 1 of 2") and "Ts must be" in text
    assert "the plant at Ts" not in text  # the plant function is not what refused it
    assert info.value.index == 1 and calls == [0.5]


def test_monte_carlo_and_sweep_read_a_seed_count_alike():
    from lqgltr.paper import paper_plant

    plant = paper_plant(0.5)
    mc = lqgltr.monte_carlo(plant, seeds=5, form="shift", N=60)
    df = lqgltr.sweep(plant, {"form": ["shift"]}, seeds=5, N=60, progress=False)
    assert mc.seeds.tolist() == sorted(df["seed"].tolist()) == [0, 1, 2, 3, 4]
    np.testing.assert_array_equal(np.sort(mc.var), np.sort(df["var"].to_numpy()))
    count_error = r"seeds \(a count\) must be between 1 and"
    for bad in (0, -3):
        with pytest.raises(lqgltr.InvalidParameterError, match=count_error):
            lqgltr.monte_carlo(plant, seeds=bad, N=60)
        with pytest.raises(lqgltr.InvalidParameterError, match=count_error):
            lqgltr.sweep(plant, {"form": ["shift"]}, seeds=bad, N=60, progress=False)


@pytest.mark.parametrize("call", [
    lambda sys: lqgltr.simulate(sys, Ts=0.5, N=40),  # Ts given to simulate: still not the system's
    lambda sys: lqgltr.monte_carlo(sys, seeds=2, Ts=0.5, N=40),
    lambda sys: lqgltr.lq_gain(sys, rho=1e-2),
    lambda sys: lqgltr.LQGProblem(sys, rho=1e-2, Sw=np.eye(1), Sv=np.eye(1)),
])
def test_a_system_without_its_period_names_the_conversion_that_takes_one(call):
    sys = ct.tf([0.5], [1, -0.8], True)  # discrete, dt unspecified
    with pytest.raises(lqgltr.InvalidParameterError, match=r"lqgltr\.interop\.from_control\(sys, Ts="):
        call(sys)
    r = lqgltr.simulate(interop.from_control(sys, Ts=0.5), N=40, seed=1)  # the conversion named, as written
    assert r.config.Ts == 0.5 and np.isfinite(r.var)


@pytest.mark.parametrize("cls, make", [
    (lqgltr.StateSpace, lambda: ct.ss(_plant_ct())),
    (lqgltr.StateSpace, _plant_ct),
    (lqgltr.DiscreteStateSpace, lambda: ct.ss(ct.sample_system(_plant_ct(), 0.5))),
    (lqgltr.DiscreteStateSpace, lambda: sig.dlti([0.1, 0.07], [1, -1.2, 0.44], dt=0.5)),
    (lqgltr.StateSpace, lambda: sig.lti([1, 5], [1, 6, 11, 6])),
])
def test_a_state_space_made_of_a_system_names_as_model(cls, make):
    with pytest.raises(lqgltr.InvalidParameterError, match=r"lqgltr\.interop\.as_model\(sys\)"):
        cls(make())  # the system where the matrices go, as a new user tries first


def test_state_spaces_without_their_matrices_are_still_type_errors_and_show_them_required():
    import inspect

    with pytest.raises(TypeError, match="'B'"):
        lqgltr.StateSpace([[0.0]])
    with pytest.raises(TypeError, match="'H'"):
        lqgltr.DiscreteStateSpace([[0.5]], [[1.0]], Ts=1.0)
    for cls, names in ((lqgltr.StateSpace, "ABC"), (lqgltr.DiscreteStateSpace, "FGH"), (lqgltr.ARMAX, "ab")):
        params = inspect.signature(cls).parameters
        assert all(params[n].default is inspect.Parameter.empty for n in names), cls


def test_the_mimo_recovery_of_a_state_space_names_from_state_space():
    sys = ct.ss(np.diag([-1.0, -2.0]), np.eye(2), np.eye(2), np.zeros((2, 2)))
    with pytest.raises(lqgltr.InvalidParameterError, match=r"MimoARMAX\.from_state_space\(sys, Ts="):
        lqgltr.mimo.recovery_of_model(sys, OMEGA)
    r = lqgltr.mimo.recovery_of_model(lqgltr.MimoARMAX.from_state_space(sys, Ts=0.5), OMEGA)  # as named
    assert r.sv_loop.shape == (OMEGA.size, 2)
