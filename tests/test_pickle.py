"""State that survives a restart.

A controller or estimator pickled mid-run and restored continues bit for bit as if
it had never stopped; the result objects round-trip; a corrupted or foreign state is
a typed error, never a crash."""

from __future__ import annotations

import copy
import pickle
import struct

import numpy as np
import pytest

import lqgltr
from lqgltr.errors import DivergenceError, InvalidParameterError, LqgltrError

PLANT = lqgltr.ARMAX.from_continuous([1, 5], [1, 6, 11, 6], Ts=0.5, sigma2=0.1)
ARMA = lqgltr.ARMAX([-1.2, 0.5], [0.3, 0.2], [0.4], sigma2=0.05, Ts=0.5)

CONTROLLERS = {
    "shift-umax": dict(form="shift", Ts=0.5, order=2, u_max=0.3),
    "delta-warmup": dict(form="delta", Ts=0.5, order=2, warmup=40, excitation=0.5),
    "continuous-rho": dict(form="continuous", Ts=0.5, order=3, rho=1e-2),
    "continuous-zoh": dict(form="continuous", Ts=0.2, order=2, continuous_impl="zoh"),
    "shift-rpem-armax": dict(form="shift", Ts=0.5, order=2, nc=1, method="rpem", u_max=1.0),
    "delta-rplr-forget": dict(form="delta", Ts=0.5, order=2, nc=1, method="rplr", forgetting=0.99),
}


def _closed_loop(ctl, plant, rng_seed, n, state=None):
    """Drive ``ctl`` with an ARMAX plant, sample by sample; returns u, y and the plant
    state so that the loop can be continued."""
    a, b, c = plant.a, plant.b, plant.c
    rng = np.random.default_rng(rng_seed) if state is None else state["rng"]
    ys = [] if state is None else state["ys"]
    us = [] if state is None else state["us"]
    es = [] if state is None else state["es"]
    out = []
    for _ in range(n):
        e = 0.2 * rng.standard_normal()
        y = e
        for i, ai in enumerate(a):
            y -= ai * (ys[-1 - i] if len(ys) > i else 0.0)
        for i, bi in enumerate(b):
            y += bi * (us[-1 - i] if len(us) > i else 0.0)
        for i, ci in enumerate(c):
            y += ci * (es[-1 - i] if len(es) > i else 0.0)
        u = ctl.step(y)
        ys.append(y)
        us.append(u)
        es.append(e)
        out.append((y, u))
    return out, dict(rng=rng, ys=ys, us=us, es=es)


@pytest.mark.parametrize("name", list(CONTROLLERS))
@pytest.mark.parametrize("stop_at", [5, 150])
def test_controller_restored_mid_run_continues_bit_for_bit(name, stop_at):
    kw = CONTROLLERS[name]
    plant = ARMA if kw.get("nc") else PLANT
    ref = lqgltr.AdaptiveController(seed=7, **kw)
    ref_out, _ = _closed_loop(ref, plant, 1, stop_at + 400)
    ctl = lqgltr.AdaptiveController(seed=7, **kw)
    first, st = _closed_loop(ctl, plant, 1, stop_at)
    blob = pickle.dumps(ctl)
    del ctl
    back = pickle.loads(blob)
    assert back.config == lqgltr.LoopConfig(**{k: v for k, v in kw.items()})
    rest, _ = _closed_loop(back, plant, 1, 400, st)
    got = first + rest
    assert [u for _, u in got] == [u for _, u in ref_out]  # bit for bit
    np.testing.assert_array_equal(back.theta, ref.theta)
    np.testing.assert_array_equal(back.control_gain, ref.control_gain)
    assert back.safeguards == ref.safeguards
    if "u_max" in kw:
        assert ref.safeguards["saturated"] > 0  # saturation was in play
    # copy.deepcopy goes through the same state
    twin = copy.deepcopy(back)
    assert twin.step(0.1) == back.step(0.1)


def test_controller_state_into_another_configuration_is_refused():
    a = lqgltr.AdaptiveController(form="shift", Ts=1.0, order=2)
    b = lqgltr.AdaptiveController(form="shift", Ts=1.0, order=3)
    with pytest.raises(InvalidParameterError, match="configuration"):
        b._setstate(a._getstate())
    e = lqgltr.Estimator(2, 2)
    with pytest.raises(InvalidParameterError, match="kind"):
        a._setstate(e._getstate())


@pytest.mark.parametrize("kw", [
    dict(na=2, nb=2), dict(na=2, nb=1, nc=1, method="rplr"), dict(na=3, nb=3, nc=2, method="rpem"),
    dict(na=2, nb=2, form="delta", Ts=0.5, forgetting=0.98), dict(na=5, nb=4, nc=3, method="rpem", P0=10.0),
], ids=lambda kw: "-".join(f"{k}{v}" for k, v in kw.items()))
def test_estimator_restored_mid_run_continues_bit_for_bit(kw):
    rng = np.random.default_rng(3)
    data = rng.standard_normal((600, 2))
    ref = lqgltr.Estimator(**kw)
    ref_eps = [ref.update(y, u) for y, u in data]
    est = lqgltr.Estimator(**kw)
    eps = [est.update(y, u) for y, u in data[:250]]
    back = pickle.loads(pickle.dumps(est))
    eps += [back.update(y, u) for y, u in data[250:]]
    assert eps == ref_eps
    np.testing.assert_array_equal(back.theta, ref.theta)
    np.testing.assert_array_equal(back.P, ref.P)
    assert (back.n_skipped, back.n_projected) == (ref.n_skipped, ref.n_projected)


def test_corrupted_or_foreign_state_is_a_typed_error():
    ctl = lqgltr.AdaptiveController(form="delta", Ts=1.0, order=2)
    for y in np.linspace(-1, 1, 30):
        ctl.step(y)
    blob = ctl._getstate()
    fresh = lqgltr.AdaptiveController(form="delta", Ts=1.0, order=2)
    before = fresh._getstate()
    rng = np.random.default_rng(0)
    cuts = sorted(set(rng.integers(0, len(blob), 60).tolist()) | {0, 1, 18, 19, len(blob) - 1})
    for cut in cuts:
        with pytest.raises(InvalidParameterError):
            fresh._setstate(blob[:cut])
    for i in rng.integers(0, len(blob), 200):
        bad = bytearray(blob)
        bad[i] ^= 1 << int(rng.integers(0, 8))
        with pytest.raises(InvalidParameterError):
            fresh._setstate(bytes(bad))
    for foreign in (b"", b"\x00" * 64, pickle.dumps({"a": 1}), bytes(rng.integers(0, 256, 4000, dtype=np.uint8))):
        with pytest.raises(InvalidParameterError):
            fresh._setstate(foreign)
    assert fresh._getstate() == before  # a refused state leaves the controller as it was
    fresh._setstate(blob)  # the good one is taken
    assert fresh.step(0.3) == ctl.step(0.3)


def _fnv1a(data: bytes) -> int:
    h = 0xCBF29CE484222325
    for b in data:
        h = ((h ^ b) * 0x100000001B3) & 0xFFFFFFFFFFFFFFFF
    return h


def _framed(version: int, kind: int, payload: bytes) -> bytes:
    """A blob as ``rust/src/state.rs`` frames it: magic, version, kind, length, payload,
    FNV-1a checksum of everything before it."""
    head = b"LQGLTRS\0" + struct.pack("<HBQ", version, kind, len(payload)) + payload
    return head + struct.pack("<Q", _fnv1a(head))


@pytest.mark.parametrize("version", [1, 2, 3, 4, 5, 6, 7, 8, 9, 10])
def test_blob_of_an_earlier_format_version_is_refused_naming_it(version):

    objects = [lqgltr.AdaptiveController(form="shift", Ts=1.0, order=2), lqgltr.Estimator(2, 2),
               lqgltr.AdaptiveController("shift", 5.0, 1, p=2), lqgltr.Estimator(2, 2, p=2)]
    # kinds: controller 1 and estimator 2, for any number of channels
    for kind, obj in zip([1, 2, 1, 2], objects):
        blob = obj._getstate()
        assert blob[8:11] == struct.pack("<HB", 11, kind) and _framed(11, kind, blob[19:-8]) == blob
        old = _framed(version, kind, blob[19:-8])  # a well-formed frame of the earlier version
        with pytest.raises(InvalidParameterError, match=rf"version {version}, this lqgltr reads version 11"):
            obj._setstate(old)
        assert obj._getstate() == blob


def test_result_objects_pickle():
    r = lqgltr.simulate(PLANT, N=120, seed=1)
    mc = lqgltr.monte_carlo(PLANT, seeds=range(4), N=120)
    x, info = lqgltr.dare([[1.1]], [[1.0]], [[1.0]], [[1.0]], return_info=True)
    kg = lqgltr.kalman_gains([[0.5]], [[1.0]], [[1.0]], [[1.0]], Ts=0.5)
    lq = lqgltr.lq_gain([[1.1]], [[1.0]], [[1.0]], 0.1, form="shift")
    fg = lqgltr.discrete_filter_gains([[0.5]], [[1.0]], Sw=[[1.0]], Sv=[[1.0]], form="shift")
    objs = [r, mc, info, kg, lq, fg, r.config, lqgltr.LoopConfig(form="delta", rho=1e-2), PLANT, ARMA,
            lqgltr.StateSpace.from_transfer_function([1, 5], [1, 6, 11, 6]), PLANT.innovation_form(),
            lqgltr.TimeBase("delta", 0.5)]
    for o in objs:
        back = pickle.loads(pickle.dumps(o))
        assert type(back) is type(o)
        assert pickle.dumps(back) == pickle.dumps(o)
    assert pickle.loads(pickle.dumps(mc)).var_median == mc.var_median
    assert pickle.loads(pickle.dumps(r)).var == r.var


def test_divergence_error_pickles_with_its_result():
    plant = lqgltr.ARMAX([-2.5, 1.0], [1.0], sigma2=0.1, Ts=0.5)
    with pytest.raises(DivergenceError) as exc:
        lqgltr.simulate(plant, N=1000, estimate=False, theta0=[0.0] * 4, warmup=0)
    back = pickle.loads(pickle.dumps(exc.value))
    assert isinstance(back, LqgltrError) and back.t == exc.value.t
    assert back.result.var == exc.value.result.var and str(back) == str(exc.value)
