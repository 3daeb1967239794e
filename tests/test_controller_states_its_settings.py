"""The adaptive controller has no silent defaults where they can hurt: no sampling period
taken for granted, and the probing input it starts with (how long, how large) and the
saturation a real plant wants stated where a user reads them."""

from __future__ import annotations

import inspect
import re

import numpy as np
import pytest

import lqgltr
from lqgltr.config import DEFAULTS


@pytest.mark.parametrize("kw", [dict(), dict(form="shift"), dict(form="delta", order=3), dict(form="shift", p=2),
                                dict(form=lqgltr.TimeBase.shift())])  # a time base without a Ts
def test_a_controller_without_a_sampling_period_is_refused_and_told_what_to_pass(kw):
    with pytest.raises(lqgltr.InvalidParameterError) as info:
        lqgltr.AdaptiveController(**kw)
    text = str(info.value)
    assert "sampling period" in text and "no default" in text
    for way in ("Ts=", "TimeBase", "config=lqgltr.LoopConfig(Ts="):
        assert way in text, way


@pytest.mark.parametrize("p", [1, 2])
def test_the_sampling_period_comes_from_ts_a_time_base_or_a_config(p):
    by_ts = lqgltr.AdaptiveController(form="delta", Ts=0.25, p=p)
    by_time_base = lqgltr.AdaptiveController(form=lqgltr.TimeBase.delta(0.25), p=p)
    by_config = lqgltr.AdaptiveController(config=lqgltr.LoopConfig(form="delta", Ts=0.25), p=p)
    assert by_ts.config.Ts == by_time_base.config.Ts == by_config.config.Ts == 0.25
    y = np.full(p, 0.1) if p > 1 else 0.1
    outs = [np.asarray([c.step(y) for _ in range(15)]) for c in (by_ts, by_time_base, by_config)]
    assert outs[0].tobytes() == outs[1].tobytes() == outs[2].tobytes()


def test_the_signature_shows_ts_as_required():
    assert repr(inspect.signature(lqgltr.AdaptiveController).parameters["Ts"].default) == "<required>"


def test_the_docstring_opens_with_the_probing_input_and_u_max():
    doc = inspect.getdoc(lqgltr.AdaptiveController)
    opening = doc.split("\n\n")[1]  # the paragraph after the one-line summary
    assert "Ts" in opening and "no default" in opening
    assert "warmup" in opening and "excitation" in opening and "u_max" in opening and "real plant" in opening
    # the defaults it states are the core's
    assert f"(default {DEFAULTS.warmup})" in opening
    assert re.search(rf"excitation = {DEFAULTS.excitation:g}\b", opening)


def test_repr_states_the_probing_input_and_recommends_u_max():
    text = repr(lqgltr.AdaptiveController(form="shift", Ts=0.5, warmup=25, excitation=0.2))
    assert "first 25 outputs are N(0, 0.2²) noise" in text and "warmup=25" in text and "excitation=0.2" in text
    assert "set u_max for a real plant" in text
    bounded = repr(lqgltr.AdaptiveController(form="shift", Ts=0.5, u_max=3.0, warmup=0, theta0=[0.1, 0, 1, 0]))
    assert "u_max=3" in bounded and "real plant" not in bounded and "no probing (warmup=0)" in bounded
    assert repr(lqgltr.AdaptiveController(form="shift", Ts=0.5, p=2)).startswith("AdaptiveController(p=2, ")


def test_the_probing_input_is_clipped_by_u_max():
    # what the docstring promises when it recommends u_max: the probing input obeys it too
    ctl = lqgltr.AdaptiveController(form="shift", Ts=0.5, warmup=50, excitation=10.0, u_max=0.5, seed=3)
    u = np.array([ctl.step(0.0) for _ in range(50)])
    assert np.max(np.abs(u)) == 0.5 and ctl.safeguards["saturated"] > 0
