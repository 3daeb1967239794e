"""A :class:`lqgltr.LoopConfig` as the parameter of the loop functions.

``simulate``, ``monte_carlo``, ``sweep`` and the controllers (single-channel and
``p × p``) take ``config=``; a setting given as a keyword as well replaces the config's
(``dataclasses.replace``, checked as a new :class:`~lqgltr.LoopConfig`). A run on a
config is the run on its fields as keywords, bit for bit, and its result's ``.config``
is the merged configuration.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pandas as pd
import pytest

import lqgltr
from lqgltr import quadtank as qt
from lqgltr.paper import paper_plant

CONFIGS = [
    lqgltr.LoopConfig(form="shift", Ts=0.5, order=2),
    lqgltr.LoopConfig(form="delta", Ts=0.5, order=2, P0=10.0, forgetting=0.99, warmup=5),
    lqgltr.LoopConfig(form="delta", Ts=0.5, order=2, rho=1e-2, theta0=[0.1, 0.0, 0.5, 0.2]),
    lqgltr.LoopConfig(form="continuous", Ts=0.5, order=2, rho=1e-2, u_max=5.0),
    lqgltr.LoopConfig(form="shift", Ts=0.5, order=3, controller="predictor", hg_min=1e-3),
]
SEEDS = [0, 3, 11]


def same_run(a, b):
    for name in ("y", "u", "theta", "theta_final", "control_gain", "filter_gain"):
        assert np.asarray(getattr(a, name)).tobytes() == np.asarray(getattr(b, name)).tobytes(), name
    assert np.asarray(a.var).tobytes() == np.asarray(b.var).tobytes()
    assert a.safeguards == b.safeguards


def same_monte_carlo(a, b):
    for name in ("var", "ms", "ms_u", "diverged_at"):
        assert np.asarray(getattr(a, name)).tobytes() == np.asarray(getattr(b, name)).tobytes(), name
    assert a.safeguards == b.safeguards


# ---------------------------------------------------------------- the single-channel loop

@pytest.mark.parametrize("cfg", CONFIGS, ids=lambda c: f"{c.form}-{c.controller}-rho{c.rho}")
@pytest.mark.parametrize("seed", SEEDS)
def test_simulate_on_a_config_is_the_keyword_run(cfg, seed):
    plant = paper_plant(0.5)
    r = lqgltr.simulate(plant, N=120, seed=seed, config=cfg)
    same_run(r, lqgltr.simulate(plant, N=120, seed=seed, **cfg.to_dict()))
    assert r.config == cfg


@pytest.mark.parametrize("cfg", CONFIGS[:4], ids=lambda c: f"{c.form}-rho{c.rho}")
def test_a_keyword_replaces_the_configs_field(cfg):
    plant = paper_plant(0.5)
    for change in (dict(rho=1e-3), dict(P0=5.0, warmup=3), dict(form="delta", rho=2e-2), dict(u_max=1.0)):
        want = dataclasses.replace(cfg, **change)
        r = lqgltr.simulate(plant, N=100, seed=2, config=cfg, **change)
        same_run(r, lqgltr.simulate(plant, N=100, seed=2, **want.to_dict()))
        assert r.config == want
    # positional settings replace as keywords do
    r = lqgltr.simulate(plant, "shift", 0.5, 100, 2, 1e-3, config=cfg.__class__(form="delta", Ts=0.5))
    assert (r.config.form, r.config.rho) == ("shift", 1e-3)


@pytest.mark.parametrize("cfg", CONFIGS, ids=lambda c: f"{c.form}-{c.controller}-rho{c.rho}")
def test_monte_carlo_on_a_config_is_the_keyword_run(cfg):
    plant = paper_plant(0.5)
    mc = lqgltr.monte_carlo(plant, seeds=range(6), N=120, config=cfg)
    same_monte_carlo(mc, lqgltr.monte_carlo(plant, seeds=range(6), N=120, **cfg.to_dict()))
    assert mc.config == cfg
    mc = lqgltr.monte_carlo(plant, seeds=range(6), N=120, config=cfg, forgetting=0.995)
    want = dataclasses.replace(cfg, forgetting=0.995)
    same_monte_carlo(mc, lqgltr.monte_carlo(plant, seeds=range(6), N=120, **want.to_dict()))
    assert mc.config == want
    # without a config the result carries the configuration the keywords built
    assert lqgltr.monte_carlo(plant, seeds=[0], N=30, form="shift").config == lqgltr.LoopConfig(form="shift", Ts=0.5)


@pytest.mark.parametrize("cfg", CONFIGS, ids=lambda c: f"{c.form}-{c.controller}-rho{c.rho}")
def test_controller_on_a_config_is_the_keyword_controller(cfg):
    for seed in SEEDS:
        a = lqgltr.AdaptiveController(config=cfg, seed=seed)
        b = lqgltr.AdaptiveController(**cfg.to_dict(), seed=seed)
        c = lqgltr.AdaptiveController.from_config(cfg, seed=seed)
        assert a.config == b.config == c.config == cfg
        for y in np.sin(0.3 * np.arange(60.0)):
            ua, ub, uc = a.step(y), b.step(y), c.step(y)
            assert np.float64(ua).tobytes() == np.float64(ub).tobytes() == np.float64(uc).tobytes()
        assert a.get_state().tobytes() == b.get_state().tobytes()
    d = lqgltr.AdaptiveController(config=cfg, warmup=0, Ts=0.25)
    assert d.config == dataclasses.replace(cfg, warmup=0, Ts=0.25)


def test_the_config_is_not_changed_and_a_time_base_override_is_checked():
    cfg = CONFIGS[1]
    before = dataclasses.asdict(cfg)
    lqgltr.simulate(paper_plant(0.5), N=30, config=cfg, rho=1e-3)
    assert dataclasses.asdict(cfg) == before
    # a time base replacing the form must agree with the config's Ts (a new LoopConfig)
    with pytest.raises(lqgltr.InvalidParameterError, match="contradicts"):
        lqgltr.AdaptiveController(config=cfg, form=lqgltr.TimeBase.delta(0.2))
    ok = lqgltr.AdaptiveController(config=cfg, form=lqgltr.TimeBase.delta(0.2), Ts=0.2)
    assert (ok.config.form, ok.config.Ts) == ("delta", 0.2)


# ---------------------------------------------------------------- the study

def test_sweep_on_a_config_is_the_keyword_sweep(tmp_path):
    cfg = lqgltr.LoopConfig(form="delta", Ts=0.5, rho=1e-2, P0=20.0, warmup=5)
    grid = {"Ts": [0.5, 0.2], "rho": [1e-2, 1e-3]}
    fixed = {k: v for k, v in cfg.to_dict().items() if k not in grid}
    a = lqgltr.sweep(paper_plant, grid, 5, config=cfg, N=80, progress=False, out=tmp_path / "a")
    b = lqgltr.sweep(paper_plant, grid, 5, N=80, progress=False, **fixed)
    pd.testing.assert_frame_equal(a, b)
    # the same study: the keyword sweep resumes the config sweep's directory and runs nothing
    ran = []
    c = lqgltr.sweep(paper_plant, grid, 5, N=80, out=tmp_path / "a", progress=lambda d, t: ran.append(d), **fixed)
    assert ran == [] and c.equals(a)
    # a keyword given as well replaces the config's; a grid axis replaces both per point
    d = lqgltr.sweep(paper_plant, {"Ts": [0.5]}, 3, config=cfg, N=60, P0=5.0, progress=False)
    e = lqgltr.sweep(paper_plant, {"Ts": [0.5]}, 3, N=60, progress=False,
                     **dict({k: v for k, v in fixed.items() if k != "rho"}, rho=1e-2, P0=5.0))
    pd.testing.assert_frame_equal(d, e)


def test_sweep_point_that_leaves_an_axis_out_runs_the_configs_value():
    cfg = lqgltr.LoopConfig(form="shift", Ts=0.5, rho=1e-2)
    points = [{"rho": 1e-3}, {"form": "delta"}]
    df = lqgltr.sweep(paper_plant(0.5), points, [0, 1], config=cfg, N=60, progress=False)
    assert df["rho"].tolist() == [1e-3, 1e-3, 1e-2, 1e-2]
    assert df["form"].tolist() == ["shift", "shift", "delta", "delta"]
    for i, p in enumerate(points):
        mc = lqgltr.monte_carlo(paper_plant(0.5), seeds=[0, 1], N=60, config=dataclasses.replace(cfg, **p))
        assert df["var"].to_numpy()[2 * i:2 * i + 2].tobytes() == mc.var.tobytes()


# ---------------------------------------------------------------- the p × p loop

MIMO_CONFIGS = [
    lqgltr.LoopConfig(form="shift", Ts=5.0, order=2),
    lqgltr.LoopConfig(form="delta", Ts=5.0, order=2, rho=1e-2, P0=50.0),
    lqgltr.LoopConfig(form="continuous", Ts=5.0, order=2, rho=1e-2, warmup=5),
]


@pytest.mark.parametrize("cfg", MIMO_CONFIGS, ids=lambda c: c.form)
def test_two_by_two_runs_on_a_config_are_the_keyword_runs(cfg):
    plant = qt.arx_plant("P-", Ts=5.0)
    fields = {k: v for k, v in cfg.to_dict().items() if k not in ("theta0", "controller", "offset")}
    for seed in (0, 4):
        r = lqgltr.simulate(plant, N=80, seed=seed, config=cfg)
        assert isinstance(r, lqgltr.SimulationResult) and r.p == 2 and r.config == cfg
        same_run(r, lqgltr.simulate(plant, N=80, seed=seed, **fields))
        same_run(r, lqgltr.simulate(plant, N=80, seed=seed, config=cfg))
    r = lqgltr.simulate(plant, N=80, config=cfg, P0=7.0)
    same_run(r, lqgltr.simulate(plant, N=80, **dict(fields, P0=7.0)))
    assert r.config == dataclasses.replace(cfg, P0=7.0)
    mc = lqgltr.monte_carlo(plant, seeds=range(4), N=80, config=cfg)
    same_monte_carlo(mc, lqgltr.monte_carlo(plant, seeds=range(4), N=80, **fields))
    assert mc.config == cfg
    mc = lqgltr.monte_carlo(plant, seeds=range(4), N=80, config=cfg, rho=2e-2)
    same_monte_carlo(mc, lqgltr.monte_carlo(plant, seeds=range(4), N=80, **dict(fields, rho=2e-2)))
    assert mc.config == dataclasses.replace(cfg, rho=2e-2)


@pytest.mark.parametrize("cfg", MIMO_CONFIGS, ids=lambda c: c.form)
def test_two_by_two_controller_on_a_config_is_the_keyword_controller(cfg):
    fields = {k: v for k, v in cfg.to_dict().items() if k not in ("theta0", "controller", "offset")}
    a = lqgltr.AdaptiveController(p=2, config=cfg, seed=1)
    b = lqgltr.AdaptiveController(config=cfg, seed=1, p=2)
    c = lqgltr.AdaptiveController(**fields, seed=1, p=2)
    assert isinstance(a, lqgltr.AdaptiveController) and a.config == b.config == c.config == cfg
    for t in range(40):
        y = [np.sin(0.2 * t), np.cos(0.3 * t)]
        ua, ub, uc = a.step(y), b.step(y), c.step(y)
        assert ua.tobytes() == ub.tobytes() == uc.tobytes()
    d = lqgltr.AdaptiveController(config=cfg, forgetting=0.99, p=2)
    assert d.config == dataclasses.replace(cfg, forgetting=0.99)


def test_two_by_two_loop_refuses_a_config_with_theta0():
    cfg = lqgltr.LoopConfig(form="shift", Ts=5.0, order=2, theta0=[0.0] * 4)
    plant = qt.arx_plant("P-", Ts=5.0)
    for call in (lambda: lqgltr.simulate(plant, N=20, config=cfg),
                 lambda: lqgltr.monte_carlo(plant, seeds=[0], N=20, config=cfg),
                 lambda: lqgltr.AdaptiveController(p=2, config=cfg),
                 lambda: lqgltr.AdaptiveController(config=cfg, p=2)):
        with pytest.raises(lqgltr.InvalidParameterError, match="multivariable"):
            call()
    # the p × p initial estimate stays its own (d, p) argument
    theta0 = np.zeros((8, 2))
    r = lqgltr.simulate(plant, N=20, config=MIMO_CONFIGS[0], theta0=theta0)
    same_run(r, lqgltr.simulate(plant, N=20, form="shift", Ts=5.0, theta0=theta0))


@pytest.mark.parametrize("cfg", [lqgltr.LoopConfig(form="shift", Ts=5.0, controller="predictor"),
                                 lqgltr.LoopConfig(form="delta", Ts=5.0, offset=True, rho=1e-2)],
                         ids=["predictor", "offset"])
def test_two_by_two_loop_takes_the_predictor_law_and_the_offset_term_from_a_config(cfg):
    plant = qt.arx_plant("P-", Ts=5.0)
    r = lqgltr.simulate(plant, N=60, config=cfg)
    same_run(r, lqgltr.simulate(plant, N=60, **cfg.to_dict()))
    assert r.config == cfg and r.theta.shape[1] == 8 + cfg.offset
    ctl = lqgltr.AdaptiveController(p=2, config=cfg)
    assert ctl.config == cfg and ctl.tracking == cfg.offset


# ---------------------------------------------------------------- bad input

@pytest.mark.parametrize("bad", [{"form": "delta"}, "delta", 0.5, lqgltr.TimeBase.delta(0.5)],
                         ids=["dict", "str", "float", "TimeBase"])
def test_a_config_that_is_not_a_loop_config_is_refused_naming_its_type(bad):
    plant, plant2 = paper_plant(0.5), qt.arx_plant("P-", Ts=5.0)
    calls = [
        lambda: lqgltr.simulate(plant, N=10, config=bad),
        lambda: lqgltr.simulate(plant, N=10, config=bad, rho=1e-3),
        lambda: lqgltr.monte_carlo(plant, seeds=[0], N=10, config=bad),
        lambda: lqgltr.sweep(plant, {}, 2, N=10, config=bad, progress=False),
        lambda: lqgltr.AdaptiveController(config=bad),
        lambda: lqgltr.AdaptiveController.from_config(bad),
        lambda: lqgltr.simulate(plant2, N=10, config=bad),
        lambda: lqgltr.monte_carlo(plant2, seeds=[0], N=10, config=bad),
        lambda: lqgltr.AdaptiveController(p=2, config=bad),
        lambda: lqgltr.AdaptiveController(config=bad, p=2),
    ]
    for call in calls:
        with pytest.raises(lqgltr.InvalidParameterError, match=f"LoopConfig, got {type(bad).__name__}"):
            call()


def test_an_override_is_checked_as_a_new_loop_config():
    plant, cfg = paper_plant(0.5), CONFIGS[0]
    with pytest.raises(lqgltr.NonFiniteError, match="P0"):
        lqgltr.simulate(plant, N=10, config=cfg, P0=float("nan"))
    with pytest.raises(lqgltr.InvalidParameterError, match="forgetting"):
        lqgltr.monte_carlo(plant, seeds=[0], N=10, config=cfg, forgetting=1.5)
    with pytest.raises(lqgltr.InvalidParameterError, match="rho"):  # the config's rho, 0, with continuous
        lqgltr.AdaptiveController(config=cfg, form="continuous")
    with pytest.raises(lqgltr.errors.SweepSpecError, match="method"):
        lqgltr.sweep(plant, {"method": ["lms"]}, 2, N=10, config=cfg, progress=False)
    with pytest.raises(lqgltr.InvalidParameterError, match="Ts"):
        lqgltr.AdaptiveController(config=cfg, Ts=None)
    # the config's Ts is checked against the plant's, as a keyword Ts is
    with pytest.raises(lqgltr.InvalidParameterError, match="differs from the plant"):
        lqgltr.simulate(paper_plant(0.2), N=10, config=cfg)
    with pytest.raises(lqgltr.InvalidParameterError, match="differs from the plant"):
        lqgltr.monte_carlo(qt.arx_plant("P-", Ts=5.0), seeds=[0], N=10, config=cfg)


def test_keywords_that_are_not_settings_keep_their_behaviour():
    plant, cfg = paper_plant(0.5), CONFIGS[1]
    with pytest.raises(TypeError):
        lqgltr.monte_carlo(plant, seeds=[0], N=10, config=cfg, bogus=1)
    with pytest.raises(TypeError):
        lqgltr.simulate(plant, N=10, config=cfg, bogus=1)
    with pytest.raises(lqgltr.InvalidParameterError, match="noise"):
        lqgltr.monte_carlo(plant, seeds=[0], N=10, config=cfg, noise=np.zeros(10))
    with pytest.raises(lqgltr.errors.SweepSpecError, match="config"):
        lqgltr.sweep(plant, {"config": [cfg]}, 2, N=10, progress=False)
    r = lqgltr.simulate(plant, N=50, seed=1, config=cfg, window=(10, 50), trajectories=False)
    s = lqgltr.simulate(plant, N=50, seed=1, window=(10, 50), trajectories=False, **cfg.to_dict())
    assert r.var == s.var and r.y.size == 0
