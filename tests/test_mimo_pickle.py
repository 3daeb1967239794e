"""Pickling of the multivariable loop (README, "Guarantees", "Pickling").

A ``p``-channel ``AdaptiveController`` or ``Estimator`` pickled mid-run and restored
continues bit for bit as the uninterrupted run (the reference is that run itself, so
any state the blob loses — the estimator's history, the warm starts, the probing
generator — shows up as a difference); a corrupted, foreign or misfitting state is an
``InvalidParameterError``, never a crash, and leaves the target as it was."""

from __future__ import annotations

import copy
import pickle

import numpy as np
import pytest

import lqgltr
from lqgltr import mimo
from lqgltr import quadtank as qt
from lqgltr.errors import InvalidParameterError

ARX = qt.arx_plant("P-", Ts=5.0, sigma2=0.01)
ARMAX = mimo.MimoARMAX(np.array([[[-0.5, 0.1], [0.0, -0.4]]]), np.array([[[1.0, 0.2], [0.1, 0.8]]]),
                       np.array([[[0.5, 0.0], [0.1, 0.3]]]), Sigma=0.01, Ts=1.0)

CONTROLLERS = {
    "shift-umax": dict(form="shift", Ts=5.0, order=2, u_max=0.3),
    "delta-warmup-maxcond": dict(form="delta", Ts=5.0, order=2, warmup=40, excitation=0.5, max_cond=50.0),
    "continuous-rho": dict(form="continuous", Ts=5.0, order=2, rho=1e-2, warmup=20),
    "shift-rpem-armax-theta0": dict(form="shift", Ts=1.0, order=1, nc=1, method="rpem",
                                    theta0=0.1 * np.ones((6, 2))),
    "delta-rplr-forget": dict(form="delta", Ts=1.0, order=1, nc=1, method="rplr", forgetting=0.99),
}


class _Loop:
    """The plant ``A(q⁻¹) y = B(q⁻¹) u + C(q⁻¹) e`` in closed loop with a controller,
    sample by sample, so that the run can be continued with another controller."""

    def __init__(self, plant, seed):
        self.A, self.B, self.C = plant.A, plant.B, plant.C
        self.rng = np.random.default_rng(seed)
        self.ys, self.us, self.es = [], [], []

    def run(self, ctl, n):
        out = []
        for _ in range(n):
            e = 0.1 * self.rng.standard_normal(2)
            y = e.copy()
            for k, M in enumerate(self.A):
                y -= M @ self.ys[-1 - k] if len(self.ys) > k else 0.0
            for k, M in enumerate(self.B):
                y += M @ self.us[-1 - k] if len(self.us) > k else 0.0
            for k, M in enumerate(self.C):
                y += M @ self.es[-1 - k] if len(self.es) > k else 0.0
            u = ctl.step(y)
            self.ys.append(y)
            self.us.append(u)
            self.es.append(e)
            out.append(u.tobytes())
        return out


def _controller(kw, seed=7):
    return lqgltr.AdaptiveController(seed=seed, **kw, p=2)


@pytest.mark.parametrize("name", list(CONTROLLERS))
@pytest.mark.parametrize("stop_at", [5, 120])
def test_controller_restored_mid_run_continues_bit_for_bit(name, stop_at):
    kw = CONTROLLERS[name]
    plant = ARMAX if kw.get("nc") else ARX
    n2 = 150
    ref = _controller(kw)
    want = _Loop(plant, 1).run(ref, stop_at + n2)
    ctl = _controller(kw)
    loop = _Loop(plant, 1)
    got = loop.run(ctl, stop_at)
    blob = pickle.dumps(ctl)
    del ctl
    back = pickle.loads(blob)
    assert type(back) is lqgltr.AdaptiveController
    assert back.config == ref.config and back.p == 2
    got += loop.run(back, n2)
    assert got == want  # bit for bit
    assert back.theta.tobytes() == ref.theta.tobytes()
    assert back.control_gain.tobytes() == ref.control_gain.tobytes()
    assert back.filter_gain.tobytes() == ref.filter_gain.tobytes()
    assert back.safeguards == ref.safeguards and back.has_design == ref.has_design
    if "u_max" in kw:
        assert ref.safeguards["saturated"] > 0  # saturation was in play
    # copy.deepcopy and copy.copy go through the same state and are independent
    twin = copy.deepcopy(back)
    y = np.array([0.1, -0.2])
    assert twin.step(y).tobytes() == back.step(y).tobytes()
    assert copy.copy(back).step(y).tobytes() == back.step(y).tobytes()


def test_controller_from_the_dispatching_constructor_pickles():
    ctl = lqgltr.AdaptiveController("delta", 5.0, 2, p=2, seed=3, warmup=10)
    loop = _Loop(ARX, 2)
    loop.run(ctl, 30)
    back = pickle.loads(pickle.dumps(ctl))
    assert isinstance(back, lqgltr.AdaptiveController)
    y = np.array([0.05, 0.02])
    assert back.step(y).tobytes() == ctl.step(y).tobytes()


ESTIMATORS = [
    dict(na=2, nb=2),
    dict(na=2, nb=2, form="delta", Ts=0.5, forgetting=0.98),
    dict(na=2, nb=1, nc=1, method="rplr", max_trace=50.0),
    dict(na=2, nb=2, nc=2, method="rpem", P0=10.0),
    dict(na=1, nb=1, nc=1, method="rpem", form="delta", Ts=0.5, theta0=0.05),  # θ0 = 0.05 everywhere
]


@pytest.mark.parametrize("p", [2, 3])
@pytest.mark.parametrize("kw", ESTIMATORS, ids=lambda kw: "-".join(f"{k}{v if np.ndim(v) == 0 else ''}"
                                                                 for k, v in kw.items()))
def test_estimator_restored_mid_run_continues_bit_for_bit(kw, p):
    if "theta0" in kw:
        kw = dict(kw, theta0=np.full((p * (kw["na"] + kw["nb"] + kw["nc"]), p), kw["theta0"]))
    rng = np.random.default_rng(3)
    data = rng.standard_normal((500, 2, p))
    data[77, 0, 1] = np.nan  # a dropped sample before the stop
    ref = lqgltr.Estimator(**kw, p=p)
    want = [ref.update(y, u).tobytes() for y, u in data]
    est = lqgltr.Estimator(**kw, p=p)
    got = [est.update(y, u).tobytes() for y, u in data[:200]]
    back = pickle.loads(pickle.dumps(est))
    assert type(back) is lqgltr.Estimator
    got += [back.update(y, u).tobytes() for y, u in data[200:]]
    assert got == want
    assert back.theta.tobytes() == ref.theta.tobytes()
    assert back.P.tobytes() == ref.P.tobytes()
    assert (back.n_skipped, back.n_projected) == (ref.n_skipped, ref.n_projected) and ref.n_skipped >= 1
    assert back.orders == ref.orders and back.p == p
    # a batch run after the restore is the batch run of the uninterrupted estimator too
    more = rng.standard_normal((50, 2, p))
    assert (back.run(more[:, 0], more[:, 1]).tobytes() == ref.run(more[:, 0], more[:, 1]).tobytes())


def _stepped_controller():
    """A controller after 30 samples, one of its configuration at rest, and a probe."""
    make = lambda: _controller(CONTROLLERS["delta-warmup-maxcond"])  # noqa: E731
    ctl = make()
    _Loop(ARX, 0).run(ctl, 30)
    return ctl, make(), lambda obj: obj.step(np.array([0.3, -0.1])).tobytes()


def _stepped_estimator():
    """An estimator after 40 samples, one of its layout at rest, and a probe."""
    make = lambda: lqgltr.Estimator(2, 2, 1, method="rpem", form="delta", Ts=0.5, p=2)  # noqa: E731
    est = make()
    est.run(*np.random.default_rng(4).standard_normal((2, 40, 2)))
    return est, make(), lambda obj: obj.update([0.3, -0.1], [0.2, 0.0]).tobytes()


@pytest.mark.parametrize("stepped", [_stepped_controller, _stepped_estimator], ids=["controller", "estimator"])
def test_corrupted_or_foreign_state_is_a_typed_error(stepped):
    obj, fresh, probe = stepped()
    blob = obj._getstate()
    before = fresh._getstate()
    rng = np.random.default_rng(0)
    bad_blobs = [blob[:cut] for cut in {0, 1, 18, 19, len(blob) - 1, *rng.integers(0, len(blob), 60).tolist()}]
    for i, bit in zip(rng.integers(0, len(blob), 200), rng.integers(0, 8, 200)):
        flipped = bytearray(blob)
        flipped[i] ^= 1 << int(bit)
        bad_blobs.append(bytes(flipped))
    bad_blobs += [b"", b"\x00" * 64, pickle.dumps({"a": 1}), bytes(rng.integers(0, 256, 4000, dtype=np.uint8))]
    for bad in bad_blobs:
        with pytest.raises(InvalidParameterError):
            fresh._setstate(bad)
    assert fresh._getstate() == before  # a refused state leaves the object as it was
    fresh._setstate(blob)  # the good one is taken
    assert probe(fresh) == probe(obj)


def test_state_of_another_kind_or_configuration_is_refused():
    a = _controller(dict(form="shift", Ts=5.0, order=2))
    blob = a._getstate()
    misfits = {
        "configuration": [_controller(dict(form="shift", Ts=5.0, order=1)),
                          _controller(dict(form="delta", Ts=5.0, order=2)),
                          _controller(dict(form="shift", Ts=5.0, order=2, max_cond=10.0)),
                          _controller(dict(form="shift", Ts=5.0, order=2, theta0=np.ones((8, 2)))),
                          lqgltr.AdaptiveController("shift", 5.0, 1, p=3),
                          # one controller type for every p: a single channel's is another configuration
                          lqgltr.AdaptiveController(form="shift", Ts=5.0, order=2)],
        "kind": [lqgltr.Estimator(2, 2), lqgltr.Estimator(2, 2, p=2)],
    }
    for why, targets in misfits.items():
        for target in targets:
            before = target._getstate()
            with pytest.raises(InvalidParameterError, match=why):
                target._setstate(blob)
            assert target._getstate() == before
    # a single channel's controller is another configuration; the estimators' blobs are another kind
    with pytest.raises(InvalidParameterError, match="configuration"):
        a._setstate(lqgltr.AdaptiveController(form="shift", Ts=5.0, order=2)._getstate())
    for other in (lqgltr.Estimator(2, 2), lqgltr.Estimator(2, 2, p=2)):
        with pytest.raises(InvalidParameterError, match="kind"):
            a._setstate(other._getstate())
    # an estimator of other channels, orders, method or form
    e = lqgltr.Estimator(2, 2, 1, method="rplr", p=2)
    eb = e._getstate()
    for target in (lqgltr.Estimator(2, 2, 1, method="rplr", p=3), lqgltr.Estimator(2, 1, 1, method="rplr", p=2),
                   lqgltr.Estimator(2, 2, 1, method="rpem", p=2),
                   lqgltr.Estimator(2, 2, 1, method="rplr", form="delta", Ts=0.5, p=2)):
        before = target._getstate()
        with pytest.raises(InvalidParameterError):
            target._setstate(eb)
        assert target._getstate() == before
    # one estimator type for every p: a single-channel one refuses it for its channels
    with pytest.raises(InvalidParameterError, match="channels"):
        lqgltr.Estimator(2, 2, 1, method="rplr")._setstate(eb)
