"""The Monte Carlo lane engine at the Python level: ``monte_carlo`` returns the same
arrays, bit for bit, whether the seeds run in SIMD lanes or on the scalar engine
(``LQGLTR_LANES=1``), and the override is checked."""

import numpy as np
import pytest

import lqgltr
from lqgltr import _core
from lqgltr.config import LoopConfig
from lqgltr.errors import InvalidParameterError
from lqgltr.paper import paper_plant


def _run(monkeypatch, lanes, **kw):
    monkeypatch.setenv("LQGLTR_LANES", lanes)
    return lqgltr.monte_carlo(paper_plant(0.5), seeds=range(150), N=400, threads=2, **kw)


def _same(a, b):
    for name in ("var", "ms", "ms_u", "diverged_at", "diverged", "seeds"):
        x, y = np.asarray(getattr(a, name)), np.asarray(getattr(b, name))
        # bit for bit, NaN and inf included
        assert x.dtype == y.dtype and x.tobytes() == y.tobytes(), name
    assert a.safeguards == b.safeguards
    assert a.seed_safeguards.keys() == b.seed_safeguards.keys()
    for k in a.seed_safeguards:
        assert np.array_equal(a.seed_safeguards[k], b.seed_safeguards[k]), k


@pytest.mark.parametrize("form", ["shift", "delta"])
@pytest.mark.parametrize("kw", [{}, {"forgetting": 0.98, "u_max": 0.8}, {"nmp_rho": 0.0, "order": 3},
                                {"ringing_limit": 0.6, "order": 3}])
def test_lanes_and_scalar_engine_return_the_same_arrays(monkeypatch, form, kw):
    scalar = _run(monkeypatch, "1", form=form, **kw)
    monkeypatch.setenv("LQGLTR_LANES", "auto")
    if _core.lane_width(LoopConfig(form=form, Ts=0.5, **kw)) == 1:
        pytest.skip("this CPU has no AVX2: only the scalar engine runs")
    for lanes in ("auto", "4"):
        _same(scalar, _run(monkeypatch, lanes, form=form, **kw))
    # the statistics are those of real runs (the safeguards acted, values are finite)
    assert np.isfinite(scalar.var[~scalar.diverged]).all()
    assert scalar.safeguards["small_hg"] > 0
    if "ringing_limit" in kw:
        assert scalar.safeguards["ringing_zero"] > 0


def test_lane_width_reports_the_engine(monkeypatch):
    monkeypatch.setenv("LQGLTR_LANES", "1")
    assert _core.lane_width(LoopConfig(form="shift", Ts=0.5)) == 1
    monkeypatch.setenv("LQGLTR_LANES", "auto")
    # configurations the lanes do not cover run on the scalar engine
    assert _core.lane_width(LoopConfig(form="continuous", Ts=0.5)) == 1
    assert _core.lane_width(LoopConfig(form="shift", Ts=0.5, rho=0.01)) == 1
    assert _core.lane_width(LoopConfig(form="shift", Ts=0.5)) in (1, 4, 8)


def test_bad_lanes_override_is_a_typed_error(monkeypatch):
    monkeypatch.setenv("LQGLTR_LANES", "16")
    with pytest.raises(InvalidParameterError, match="LQGLTR_LANES"):
        lqgltr.monte_carlo(paper_plant(0.5), seeds=range(3), N=50)


@pytest.mark.parametrize("form, kw", [("continuous", {"rho": 1e-3}), ("shift", {"rho": 1e-2}),
                                      ("delta", {"rho": 1e-2})])
def test_forms_without_lanes_run_the_scalar_engine(monkeypatch, form, kw):
    """The continuous form and the LQ designs (ρ > 0) have no lane engine (a warm
    Riccati solve per sample; the ``monte_carlo`` docstring, BENCHMARKS.md "Monte
    Carlo in SIMD lanes"): with lanes requested they run on the scalar engine, so the arrays are those of
    ``LQGLTR_LANES=1`` bit for bit, on any CPU."""
    monkeypatch.setenv("LQGLTR_LANES", "auto")
    assert _core.lane_width(LoopConfig(form=form, Ts=0.5, **kw)) == 1
    scalar = _run(monkeypatch, "1", form=form, **kw)
    for lanes in ("auto", "4"):
        _same(scalar, _run(monkeypatch, lanes, form=form, **kw))
    assert np.isfinite(scalar.var[~scalar.diverged]).all()
