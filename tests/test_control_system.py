"""The adaptive controller as a python-control system (``AdaptiveController.to_control``):
closed with a python-control model of the paper's plant it gives the trajectory of
``lqgltr.simulate`` on the same noise; its state is the controller's complete state."""

from __future__ import annotations

import numpy as np
import pytest

import lqgltr
from lqgltr.interop import adaptive_controller_to_control
from lqgltr.paper import paper_plant

control = pytest.importorskip("control")


def _plant_system(plant):
    """The ARX plant (37) as python-control state space with inputs (u, e): the
    observer-canonical innovation form x+ = F x + b u - a e, y = x1 + e, written here."""
    a, b = np.asarray(plant.a, float), np.asarray(plant.b, float)
    n = a.size
    F = np.zeros((n, n))
    F[:, 0] = -a
    F[: n - 1, 1:] = np.eye(n - 1)
    B = np.column_stack([b, -a])
    C = np.eye(1, n)
    D = np.array([[0.0, 1.0]])
    return control.ss(F, B, C, D, dt=plant.Ts, inputs=["u", "e"], outputs=["y"], name="plant")


def _closed_loop(plant, ctl, e, r):
    sys = control.interconnect([_plant_system(plant), ctl.to_control(name="ctl")], inputs=["e", "r"],
                               outputs=["y", "u"])
    N = e.size
    T = np.arange(N) * plant.Ts
    X0 = np.concatenate([np.zeros(len(plant.a)), ctl.get_state()])
    resp = control.input_output_response(sys, T, np.vstack([e, r]), X0)
    return resp.outputs[0], resp.outputs[1], resp.states


@pytest.mark.parametrize("form, kw", [
    ("shift", {}),
    ("delta", {"controller": "predictor"}),
    ("continuous", {}),
    ("shift", {"offset": True, "rho": 1e-2}),
    ("delta", {"offset": True}),
])
def test_python_control_closed_loop_equals_simulate(form, kw):
    plant = paper_plant(0.5)
    N = 300
    e = np.random.default_rng(4).normal(0.0, np.sqrt(0.1), N)
    r = np.where(np.arange(1, N + 1) > 100, 1.0, 0.0) if kw.get("offset") else np.zeros(N)
    ctl = lqgltr.AdaptiveController(form=form, Ts=0.5, seed=6, **kw)
    state0 = ctl.get_state()
    y, u, states = _closed_loop(plant, ctl, e, r)
    sim = lqgltr.simulate(plant, form=form, N=N, noise=e, seed=6, r=r, **kw)
    # the same loop, one plant in state-space form and one as a difference equation:
    # equal to roundoff
    scale = max(1.0, np.max(np.abs(sim.u)))
    np.testing.assert_allclose(y, sim.y, rtol=0, atol=1e-9 * scale)
    np.testing.assert_allclose(u, sim.u, rtol=0, atol=1e-9 * scale)
    assert np.max(np.abs(sim.u)) > 0.1
    # the system's state is the controller's (the last one recorded is before sample N's
    # update: the estimate after sample N - 1), and ctl itself was not advanced
    np.testing.assert_array_equal(ctl.get_state(), state0)
    last = lqgltr.AdaptiveController(form=form, Ts=0.5, seed=6, **kw)
    last.set_state(states[len(plant.a):, -1])
    np.testing.assert_allclose(last.theta, sim.theta[-2], rtol=0, atol=1e-9 * max(1, np.max(np.abs(sim.theta))))


def test_control_system_shape_and_purity():
    ctl = lqgltr.AdaptiveController(form="shift", Ts=0.5, warmup=0, theta0=[-1.2, 0.4, 0.1, 0.07], seed=1)
    sys = ctl.to_control(name="ctl")
    assert (sys.ninputs, sys.noutputs, sys.nstates, sys.dt) == (2, 1, ctl.state_size, 0.5)
    assert sys.input_labels == ["y", "r"] and sys.output_labels == ["u"]
    x0 = ctl.get_state()
    u1 = sys.output(0.0, x0, [0.3, 0.0])
    x1 = sys.dynamics(0.0, x0, [0.3, 0.0])
    assert np.array_equal(sys.output(0.0, x0, [0.3, 0.0]), u1)  # a function of (x, y, r) only
    u_direct = ctl.step(0.3)
    assert u1[0] == u_direct
    np.testing.assert_array_equal(x1, ctl.get_state())
    with pytest.raises(lqgltr.InvalidParameterError):
        adaptive_controller_to_control("not a controller")


def test_state_round_trip_and_typed_errors():
    cfg = lqgltr.LoopConfig(form="delta", Ts=0.5, rho=1e-2)
    a = lqgltr.AdaptiveController.from_config(cfg, seed=3)
    for y in np.sin(np.arange(30.0)):
        a.step(y)
    s = a.get_state()
    assert s.shape == (a.state_size,) and s.dtype == np.float64
    b = a.copy()
    c = lqgltr.AdaptiveController.from_config(cfg, seed=11)
    c.set_state(list(s))  # any real sequence
    for y in np.cos(np.arange(40.0)):
        assert a.step(y) == b.step(y) == c.step(y)
    with pytest.raises(lqgltr.ShapeError):
        c.set_state(s[:-1])
    with pytest.raises(lqgltr.NonFiniteError):
        c.set_state(np.where(np.arange(s.size) == 6, np.nan, s))
    other = lqgltr.AdaptiveController(form="delta", Ts=0.5, rho=2e-2)
    with pytest.raises(lqgltr.InvalidParameterError, match="not one of this controller"):
        other.set_state(s)
    with pytest.raises(lqgltr.InvalidParameterError):
        c.set_state("state")


def test_state_size_is_fixed_for_the_whole_run():
    # python-control's nstates is taken once: the warm-up (the probing generator's cached
    # deviate), a pending fault injection, a refused design and a measurement out of range
    # leave the length of the state as it was
    for kw in [dict(form="shift", warmup=20), dict(form="continuous", rho=1e-2), dict(form="delta", offset=True)]:
        ctl = lqgltr.AdaptiveController(Ts=0.5, seed=2, **kw)
        n = ctl.state_size
        assert ctl.to_control().nstates == n
        for k, y in enumerate(np.sin(0.3 * np.arange(120.0))):
            if k == 60:
                ctl._inject_theta(np.full(len(ctl.theta), np.nan))
                assert ctl.get_state().size == n
            ctl.step(1e300 if k == 90 else y)
            assert ctl.get_state().size == n == ctl.state_size
        assert ctl.safeguards["nonfinite_estimate"] == 1
        twin = lqgltr.AdaptiveController(Ts=0.5, seed=9, **kw)
        twin.set_state(ctl.get_state())
        assert twin.step(0.2) == ctl.step(0.2)


def test_altered_state_is_a_typed_error_naming_what():
    ctl = lqgltr.AdaptiveController(form="shift", Ts=0.5, seed=2)
    for y in np.sin(np.arange(20.0)):
        ctl.step(y)
    s = ctl.get_state()
    before = ctl.get_state()
    bad = s.copy()
    bad[1] = 2.0  # the format version
    with pytest.raises(lqgltr.InvalidParameterError, match="version 2, this lqgltr reads version 11"):
        ctl.set_state(bad)
    bad = s.copy()
    bad[0] = 0.0
    with pytest.raises(lqgltr.InvalidParameterError, match="not one of this controller"):
        ctl.set_state(bad)
    for v, err in [(0.5, lqgltr.InvalidParameterError), (-1.0, lqgltr.InvalidParameterError),
                   (np.inf, lqgltr.NonFiniteError)]:
        bad = s.copy()
        bad[3] = v  # the formulation's variant index
        with pytest.raises(err, match="entry 3"):
            ctl.set_state(bad)
    with pytest.raises(lqgltr.ShapeError):
        ctl.set_state(np.concatenate([s, [0.0]]))
    np.testing.assert_array_equal(ctl.get_state(), before)


# ---------------------------------------------------------------- the p x p controller


def _mimo_plant_system(plant):
    """A p x p ARX plant as python-control state space with inputs (u, e): its block
    observer-canonical innovation form x+ = F x + G u + K e, y = H x + e."""
    ss = plant.innovation_form()
    p = plant.p
    B = np.hstack([ss.G, ss.K])
    D = np.hstack([np.zeros((p, p)), np.eye(p)])
    return control.ss(ss.F, B, ss.H, D, dt=plant.Ts, name="plant",
                      inputs=[f"u[{i}]" for i in range(p)] + [f"e[{i}]" for i in range(p)],
                      outputs=[f"y[{i}]" for i in range(p)])


@pytest.mark.parametrize("form, kw", [
    ("shift", {}),
    ("delta", {"rho": 1e-2}),
    ("continuous", {"rho": 1e-2}),
    ("shift", {"controller": "predictor", "offset": True}),
    ("delta", {"offset": True, "rho": 1e-2}),
    ("continuous", {"rho": 1e-2, "offset": True}),
])
def test_python_control_closed_loop_equals_simulate_for_a_2x2_plant(form, kw):
    from lqgltr import quadtank

    plant = quadtank.arx_plant("P-", Ts=5.0, sigma2=0.01)
    p, N = plant.p, 200
    e = np.random.default_rng(8).normal(0.0, 0.1, (N, p))
    # a set point step on each channel with the offset term, else the regulator
    r = np.zeros((N, p))
    if kw.get("offset"):
        r[80:, 0], r[120:, 1] = 1.0, -0.5
    ctl = lqgltr.AdaptiveController(form=form, Ts=5.0, p=p, seed=3, warmup=40, **kw)
    state0 = ctl.get_state()
    sys = control.interconnect([_mimo_plant_system(plant), ctl.to_control(name="ctl")],
                               inputs=[f"e[{i}]" for i in range(p)] + [f"r[{i}]" for i in range(p)],
                               outputs=[f"y[{i}]" for i in range(p)] + [f"u[{i}]" for i in range(p)])
    n = plant.innovation_form().nstates
    X0 = np.concatenate([np.zeros(n), state0])
    resp = control.input_output_response(sys, np.arange(N) * plant.Ts, np.vstack([e.T, r.T]), X0)
    y, u = resp.outputs[:p].T, resp.outputs[p:].T
    sim = lqgltr.simulate(plant, form=form, N=N, noise=e, seed=3, warmup=40, r=r, **kw)
    scale = max(1.0, np.max(np.abs(sim.u)))
    np.testing.assert_allclose(y, sim.y, rtol=0, atol=1e-9 * scale)
    np.testing.assert_allclose(u, sim.u, rtol=0, atol=1e-9 * scale)
    assert np.max(np.abs(sim.u[50:])) > 0.01  # the controller acts after the warm-up
    if kw.get("offset"):  # and follows the set point
        np.testing.assert_allclose(np.mean(sim.y[150:] - r[150:], axis=0), 0.0, atol=0.1)
    np.testing.assert_array_equal(ctl.get_state(), state0)  # ctl itself was not advanced
    sys_c = ctl.to_control()
    assert (sys_c.ninputs, sys_c.noutputs, sys_c.nstates) == (2 * p, p, ctl.state_size)
    assert sys_c.input_labels == ["y[0]", "y[1]", "r[0]", "r[1]"] and sys_c.output_labels == ["u[0]", "u[1]"]


def test_2x2_controller_state_copy_and_typed_errors():
    rng = np.random.default_rng(2)
    ctl = lqgltr.AdaptiveController(form="delta", Ts=5.0, p=2, seed=1, warmup=10)
    for _ in range(30):
        ctl.step(rng.normal(0.0, 0.1, 2))
    twin, saved = ctl.copy(), ctl.get_state()
    assert saved.shape == (ctl.state_size,)
    later = lqgltr.AdaptiveController(form="delta", Ts=5.0, p=2, seed=99, warmup=10)
    later.set_state(saved)  # another seed: the probing generator is in the state
    ys = rng.normal(0.0, 0.1, (40, 2))
    a = np.array([ctl.step(y) for y in ys])
    b = np.array([twin.step(y) for y in ys])
    c = np.array([later.step(y) for y in ys])
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(a, c)
    with pytest.raises(lqgltr.ShapeError):
        later.set_state(saved[:-1])
    other = lqgltr.AdaptiveController(form="shift", Ts=5.0, p=2)
    with pytest.raises((lqgltr.InvalidParameterError, lqgltr.ShapeError)):
        other.set_state(saved)
    bad = saved.copy()
    bad[0] = np.nan
    with pytest.raises((lqgltr.NonFiniteError, lqgltr.InvalidParameterError)):
        later.set_state(bad)
    with pytest.raises(lqgltr.InvalidParameterError):
        adaptive_controller_to_control(object())
