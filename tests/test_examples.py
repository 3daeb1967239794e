"""The scripts in examples/ run and produce what they say."""

import importlib.util
import pathlib

import numpy as np

EXAMPLES = pathlib.Path(__file__).resolve().parents[1] / "examples"


def _load(name):
    spec = importlib.util.spec_from_file_location(name, EXAMPLES / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_adaptive_own_plant(tmp_path, capsys):
    r = _load("adaptive_own_plant").main(["--out", str(tmp_path), "--seeds", "20"])
    assert (tmp_path / "adaptive_own_plant.png").stat().st_size > 10_000
    out = capsys.readouterr().out
    assert "minimum phase: True" in out
    # delta-model cheap control on a correctly-ordered plant: near the noise level 0.05
    assert 0.03 < r.var < 0.1
    assert np.all(np.isfinite(r.theta))


def test_ltr_own_model(tmp_path):
    res_f, res_p, res_c = _load("ltr_own_model").main(["--out", str(tmp_path)])
    assert (tmp_path / "ltr_own_model.png").stat().st_size > 10_000
    assert res_f.max_ratio < 1e-9        # perfect recovery with (12), minimum-phase model
    assert res_p.max_ratio > 1e-2        # the predictor-based controller does not recover
    assert res_c.max_ratio < 0.2         # continuous: recovery improves as rho -> 0


def test_tracking(tmp_path, capsys):
    runs, errors = _load("tracking").main(["--out", str(tmp_path)])
    assert (tmp_path / "tracking.png").stat().st_size > 10_000
    assert "mean error" in capsys.readouterr().out
    for label in ("shift", "delta", "continuous"):  # the offset term: no steady-state error at either set point
        for m, se in errors[label]:
            assert abs(m) < 4 * se and se < 0.05, (label, m, se)
    # without it the model fitted at the first set point is off at the second one
    m, se = errors["delta, no offset term"][1]
    assert abs(m) > 4 * se, (m, se)
