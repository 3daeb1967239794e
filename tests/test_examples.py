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
    assert (tmp_path / "ltr_own_model_report.png").stat().st_size > 10_000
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


def test_mimo_quadruple_tank(tmp_path, capsys, monkeypatch):
    import matplotlib.figure

    figs = []
    save = matplotlib.figure.Figure.savefig
    monkeypatch.setattr(matplotlib.figure.Figure, "savefig",
                        lambda self, *a, **k: figs.append(self) or save(self, *a, **k))
    out, rec = _load("mimo_quadruple_tank").main(["--out", str(tmp_path), "--seeds", "8"])
    for name in ("mimo_quadruple_tank.png", "mimo_quadruple_tank_recovery.png"):
        assert (tmp_path / name).stat().st_size > 10_000
    # the trajectories name each channel, and u is drawn as the staircase it is
    top_y, top_u = figs[0].axes[0], figs[0].axes[1]
    assert [t.get_text() for t in top_y.get_legend().get_texts()] == ["y1: level of tank 1", "y2: level of tank 2"]
    assert [t.get_text() for t in top_u.get_legend().get_texts()] == ["u1: pump 1", "u2: pump 2"]
    assert {ln.get_drawstyle() for ln in top_u.lines} == {"steps-post"}
    text = capsys.readouterr().out
    assert "P-" in text and "P+" in text and "MV level 0.01" in text
    for form in ("shift", "delta"):  # cheap control at the minimum-variance level σe² = 0.01 per channel
        r, mc = out[("P-", form)]
        assert r.y.shape == (1500, 2) and mc.var.shape == (8, 2)
        assert np.all((0.009 < mc.var_median) & (mc.var_median < 0.0115))
        assert rec[("P-", form)].max_ratio < 1e-8
    assert np.all(out[("P-", "continuous")][1].var_median < 0.025)
    for form in ("shift", "delta", "continuous"):  # P+: the safeguard keeps the loop stable
        r, mc = out[("P+", form)]
        assert not mc.diverged.any() and np.all(np.isfinite(mc.var))
        assert mc.safeguards["unstable_zero"] > 0
        assert rec[("P+", form)].closed_loop_stable and rec[("P-", form)].closed_loop_stable


def test_high_rate(tmp_path, capsys):
    rows = _load("high_rate").main(["--out", str(tmp_path), "--seeds", "3", "--seconds", "150",
                                    "--rates", "0.5,0.02"])
    assert (tmp_path / "high_rate.png").stat().st_size > 10_000
    assert "open-loop variance" in capsys.readouterr().out
    assert len(rows) == 4 and all(r["diverged"] == 0 for r in rows)
    for r in rows:
        if r["Ts"] == 0.5:  # both forms near the least achievable variance at the paper's rate
            assert 0.8 * r["S"] < r["median"] < 1.5 * r["S"], r


def test_time_varying(tmp_path, capsys):
    table, runs = _load("time_varying").main(["--out", str(tmp_path), "--seeds", "8"])
    assert (tmp_path / "time_varying.png").stat().st_size > 10_000
    assert "minimum variance 0.1" in capsys.readouterr().out
    for (name, lam), (before, _, settled) in table.items():
        assert before < 0.13 and settled < 0.13, (name, lam)  # near σe² = 0.1 before and after
    # forgetting shortens the burst after the switch to four times the gain
    assert table["switch", 0.99][1] < table["switch", 1.0][1]
    assert all(r.plant_theta.shape == (6000, 6) for r in runs[1.0])


def test_forgetting_schemes(tmp_path, capsys):
    table, drift = _load("forgetting_schemes").main(["--out", str(tmp_path), "--seeds", "8"])
    assert (tmp_path / "forgetting_schemes.png").stat().st_size > 10_000
    assert (tmp_path / "forgetting_schemes_drift.png").stat().st_size > 10_000
    assert "minimum variance 0.1" in capsys.readouterr().out
    peak = {name: row[0] for name, row in table.items()}
    # directional forgetting has the lowest burst after the switch, the constant λ = 0.99
    # a lower one than no forgetting
    assert peak["directional, λ = 0.95"] == min(peak.values())
    assert peak["λ = 0.99"] < peak["λ = 1"]
    # after the quiet stretch, the constant factor bursts and directional forgetting does not
    after = {name: row[4] for name, row in table.items()}
    assert after["directional, λ = 0.95"] < 2.5 < after["λ = 0.99"]
    # on the drifting plant the constant factors stay bounded and near the minimum variance
    # before the quiet stretch; forgetting tracks b1 better than λ = 1 by the run's end
    for name in ("λ = 1", "λ = 0.99", "directional, λ = 0.95"):
        nd, v0, v1 = drift[name][:3]
        assert nd == 0 and v0 < 0.13 and v1 < 0.13, name
    assert drift["λ = 0.99"][-1] < drift["λ = 1"][-1]


def test_robustness(tmp_path, capsys):
    rows, r, mc = _load("robustness").main(["--out", str(tmp_path), "--seeds", "8"])
    assert (tmp_path / "robustness.png").stat().st_size > 10_000
    assert (tmp_path / "robustness_seeds.png").stat().st_size > 10_000
    # the per-seed minimum after the warm-up is at most what the seed's rows share below 0.5 allows
    assert mc.min_disk_margin.shape == (8,) and np.all((mc.min_disk_margin >= 0) & (mc.share_below_margin <= 1))
    assert np.all((mc.share_below_margin > 0) == (mc.min_disk_margin < 0.5))
    out = capsys.readouterr().out
    assert "events after the warm-up" in out
    before, after, last = (part for _, part in rows)
    # the design held at the switch has less margin with the new plant than before;
    # the loop then recovers margins like those it had
    assert after["disk_margin"].min() < 0.5 * before["disk_margin"].median()
    assert last["disk_margin"].median() > 0.8 * before["disk_margin"].median()
    assert r.event_counts.loc["burst", "after"] >= 1


def test_dead_time(tmp_path, capsys):
    table, mv = _load("dead_time").main(["--out", str(tmp_path), "--seeds", "8"])
    assert (tmp_path / "dead_time.png").stat().st_size > 10_000
    assert "MV level" in capsys.readouterr().out
    for d, level in mv.items():
        for form in ("shift", "delta"):  # cheap control at the minimum-variance level with delay
            assert abs(table[form, d] / level - 1.0) < 0.10, (form, d)
        assert table["continuous", d] < 2.0 * level  # the continuous design stays stable
