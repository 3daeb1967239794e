"""Events, alarms and the telemetry of the adaptive loop (lqgltr.telemetry).

The references are independent of the core: the compensator's ``u`` is a NumPy state
recursion of the recorded matrices, the margins are python-control's
``stability_margins`` / ``disk_margins`` of the recorded loop, the estimator's covariance
is a covariance-form RLS written here, saturation events are the samples where the
recorded ``|u|`` is ``u_max``.
"""

import logging

import control
import numpy as np
import pytest

import lqgltr
from lqgltr import ARMAX, ltr
from lqgltr.mimo import MimoARMAX
from lqgltr.paper import paper_plant

TS = 0.5
SAFEGUARDS = ("small_hg", "riccati_failed", "nonfinite_estimate", "unstable_zero", "ringing_zero",
              "unstable_noise_model", "saturated", "nonfinite_control", "unstable_loop", "fallback", "open_loop",
              "fragile_design")


def random_plant(rng, n=2, Ts=TS):
    """A stable, minimum-phase ARX plant of order n."""
    poles = rng.uniform(0.2, 0.9, n) * np.exp(1j * rng.uniform(0, np.pi, n))
    poles = np.where(rng.random(n) < 0.5, poles.real, poles)
    a = np.real(np.poly(np.concatenate([poles[:1], poles[1:].real])))[1:]
    zeros = rng.uniform(-0.6, 0.6, n - 1)
    b = rng.uniform(0.3, 1.0) * np.real(np.poly(zeros))
    return ARMAX(a, b, sigma2=0.1, Ts=Ts)


def run_compensator(A, B, C, D, ys):
    """u of ξ⁺ = A ξ + B y, u = C ξ + D y from ξ = 0 (ys: (N, p))."""
    xi = np.zeros(A.shape[0])
    us = []
    for y in ys:
        us.append(C @ xi + D @ y)
        xi = A @ xi + B @ y
    return np.array(us)


# ---------------------------------------------------------------- the frozen loop

@pytest.mark.parametrize("form, law, rho, delay", [
    ("shift", "filter", 0.0, 0), ("shift", "predictor", 0.0, 0), ("shift", "filter", 0.05, 0),
    ("delta", "filter", 0.0, 0), ("delta", "predictor", 0.05, 0), ("delta", "filter", 0.0, 2),
    ("continuous", "filter", 1e-2, 0), ("shift", "filter", 0.0, 1)])
def test_the_frozen_compensator_is_what_the_controller_applies(form, law, rho, delay):
    a, b = [-1.2, 0.4], [0.1, 0.07]
    th = list(a) + list(b) if form == "shift" else list(np.concatenate(lqgltr.shift_to_delta(a, b, (), TS)[:2]))
    ctl = lqgltr.AdaptiveController(form=form, Ts=TS, order=2, estimate=False, theta0=th, warmup=0, rho=rho,
                                    controller=law, delay=delay)
    ctl.step(0.0)
    model, K = ctl.frozen_loop()
    assert model.nstates == 2 + delay
    ys = np.random.default_rng(4).normal(size=(80, 1))
    want = run_compensator(K.F, K.G, -K.H, -K.D, ys)[:, 0]  # u = -K y
    got = np.array([ctl.step(float(y)) for y in ys[:, 0]])
    np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-12)


def test_the_frozen_compensator_of_a_known_model_is_the_ltr_compensator():
    # shift, cheap control, ARX: (7) + (11) with Kc of (12) and Kf = (1, 0) (kp = −a)
    a, b = np.array([-1.2, 0.4]), np.array([0.1, 0.07])
    ctl = lqgltr.AdaptiveController(form="shift", Ts=TS, order=2, estimate=False, theta0=list(a) + list(b), warmup=0)
    ctl.step(0.0)
    model, K = ctl.frozen_loop()
    F, G, H = np.array([[-a[0], 1.0], [-a[1], 0.0]]), b.reshape(2, 1), np.array([[1.0, 0.0]])
    ref = ltr.compensator(F, G, H, ltr.ltr_gain(F, G, H), np.array([[1.0], [0.0]]), form="shift", Ts=TS)
    z = np.exp(1j * np.linspace(0.01, np.pi, 50))
    np.testing.assert_allclose(K.evalfr(z).ravel(), ref.evalfr(z).ravel(), rtol=1e-10)
    np.testing.assert_allclose(model.F, F)
    np.testing.assert_allclose(model.G, G)


def test_a_two_channel_frozen_compensator_is_what_the_controller_applies():
    A1 = np.array([[-0.5, 0.1], [0.0, -0.4]])
    B1 = np.array([[1.0, 0.2], [0.1, 0.8]])
    theta0 = np.vstack([A1.T, B1.T])  # Θ (d, p): column i the model of output i
    ctl = lqgltr.AdaptiveController(form="delta", Ts=TS, order=1, p=2, estimate=False, theta0=theta0, warmup=0)
    ctl.step([0.0, 0.0])
    model, K = ctl.frozen_loop()
    ys = np.random.default_rng(5).normal(size=(50, 2))
    want = run_compensator(K.F, K.G, -K.H, -K.D, ys)
    got = np.array([ctl.step(y) for y in ys])
    np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-12)


def test_no_design_no_frozen_loop():
    ctl = lqgltr.AdaptiveController(form="shift", Ts=TS, order=2)
    assert ctl.frozen_loop() is None


# ---------------------------------------------------------------- telemetry

def _python_control_margins(plant, K_rows, t, Ts):
    """gm (dB), pm of the loop K·G at the plant input, by python-control."""
    A, B, C, D = K_rows
    Kss = control.ss(A, B, -C, -D, Ts)
    G = control.tf(np.r_[0.0, plant.b], np.r_[1.0, plant.a], Ts) if not plant.delay else None
    L = Kss * G
    gm, pm = control.stability_margins(L)[:2]
    return 20 * np.log10(gm), pm, L


@pytest.mark.parametrize("form", ["shift", "delta", "continuous"])
def test_telemetry_margins_equal_python_controls_of_the_recorded_loop(form):
    plant = paper_plant(TS)
    r = lqgltr.simulate(plant, form=form, N=2000, seed=2, telemetry=250)
    tel = r.telemetry
    raw = r._telemetry
    assert list(tel["t"]) == list(range(250, 2001, 250))
    np.testing.assert_allclose(tel["time"], tel["t"] * TS)
    omega = np.linspace(1e-3, np.pi / TS, 4000)
    for k in range(len(tel)):
        assert tel["has_design"][k]
        rows = tuple(raw[m][k] for m in "ABCD")
        gm_db, pm, L = _python_control_margins(plant, rows, int(tel["t"][k]), TS)
        if np.isfinite(gm_db):
            assert tel["gain_margin_db"][k] == pytest.approx(gm_db, rel=2e-3, abs=1e-3)
        assert tel["phase_margin"][k] == pytest.approx(pm, rel=2e-3, abs=1e-2)
        dm = control.disk_margins(L, omega)[0]
        # python-control's grid misses the peak by its spacing: ours is at most its value
        assert tel["disk_margin"][k] <= dm * (1 + 1e-9) and tel["disk_margin"][k] == pytest.approx(dm, rel=1e-3)
        # the model's margins: the same loop with the design's own (F, G, H)
        model = control.ss(raw["F"][k], raw["G"][k], np.eye(1, raw["F"][k].shape[0]), 0, TS)
        Lm = control.ss(rows[0], rows[1], -rows[2], -rows[3], TS) * model
        assert tel["model_phase_margin"][k] == pytest.approx(control.stability_margins(Lm)[1], rel=2e-3, abs=1e-2)
    assert tel["stable"].all()
    if form == "continuous":
        # the continuous design's recovery error against ltr.recovery of the recorded model
        # and filter gain, whose LQ gain (32)-(33) scipy's CARE computes afresh
        omega = np.pi / TS * np.logspace(-3, 0, 128)
        rho = r.config.rho
        for k in range(len(tel)):
            Fc, Gc, Kf = (raw[m][k] for m in ("Fc", "Gc", "Kf"))
            rec = ltr.recovery(Fc, Gc, np.eye(1, Fc.shape[0]), Kf, omega, form="continuous", rho=rho)
            assert tel["recovery_error"][k] == pytest.approx(float(np.max(rec.sv_delta[:, 0])), rel=1e-6)
            assert 0 < tel["recovery_error"][k]
    else:
        # cheap control recovers the filter loop of its own model exactly (15)/(25)
        assert (tel["recovery_error"] < 1e-8).all()


def test_lq_designs_do_not_recover_exactly_and_the_error_shrinks_with_rho():
    plant = paper_plant(TS)
    errs = [lqgltr.simulate(plant, form="shift", N=1500, seed=1, rho=rho, telemetry=500).telemetry["recovery_error"]
            for rho in (1.0, 1e-2, 1e-4)]
    assert (errs[0] > errs[1]).all() and (errs[1] > errs[2]).all() and (errs[2] > 0).all()


def test_the_continuous_designs_recovery_error_shrinks_with_rho():
    # Doyle–Stein: G·K → Φ = H (sI − Fc)⁻¹ Kf as ρ → 0 (33); one held model, so the
    # rows differ only in ρ
    a, b = [-1.2, 0.4], [0.1, 0.07]
    th = list(np.concatenate(lqgltr.shift_to_delta(a, b, (), TS)[:2]))
    errs = []
    for rho in (1.0, 1e-2, 1e-4, 1e-6):
        r = lqgltr.simulate(paper_plant(TS), form="continuous", N=200, rho=rho, estimate=False, theta0=th,
                            warmup=0, telemetry=100)
        e = r.telemetry["recovery_error"].to_numpy()
        assert e[0] == pytest.approx(e[1], rel=1e-9)  # the same design in both rows (redone each sample)
        errs.append(e[0])
    assert errs[0] > errs[1] > errs[2] > errs[3] > 0 and errs[3] < 0.05 * errs[0]


def rls(y, u, n, lam=1.0, P0=100.0):
    """Shift-form ARX RLS in covariance form: P after each sample."""
    d = 2 * n
    theta, P = np.zeros(d), P0 * np.eye(d)
    Ps = []
    for t in range(len(y)):
        phi = np.array([-y[t - k] if t - k >= 0 else 0.0 for k in range(1, n + 1)]
                       + [u[t - k] if t - k >= 0 else 0.0 for k in range(1, n + 1)])
        q = phi @ P @ phi
        k = P @ phi / (lam + q)
        theta = theta + k * (y[t] - phi @ theta)
        P = (P - np.outer(k, phi @ P)) / lam
        Ps.append(P)
    return Ps


@pytest.mark.parametrize("lam", [1.0, 0.98])
def test_telemetry_covariance_columns_equal_a_numpy_rls(lam):
    r = lqgltr.simulate(paper_plant(TS), form="shift", N=1200, seed=6, forgetting=lam, telemetry=100)
    Ps = rls(r.y, r.u, 2, lam)
    tel = r.telemetry
    for k, t in enumerate(tel["t"]):
        P = Ps[t - 1]
        ev = np.linalg.eigvalsh(P)
        memory = t if lam == 1.0 else min(t, 1 / (1 - lam))
        assert tel["trace_P"][k] == pytest.approx(np.trace(P), rel=1e-8)
        assert tel["cond_P"][k] == pytest.approx(ev[-1] / ev[0], rel=1e-5)
        assert tel["excitation"][k] == pytest.approx(1 / ev[-1] / memory, rel=1e-6)
    # ε[t] = y[t] − φᵀθ̂[t-1], from the recorded estimates
    t = np.asarray(tel["t"])
    phi = np.column_stack([-r.y[t - 2], -r.y[t - 3], r.u[t - 2], r.u[t - 3]])
    eps = r.y[t - 1] - np.einsum("ij,ij->i", phi, r.theta[t - 2])
    np.testing.assert_allclose(tel["eps"], np.abs(eps), rtol=1e-8, atol=1e-12)


def test_telemetry_of_a_two_channel_loop_has_the_multiloop_disk_margin():
    A1 = np.array([[[-0.5, 0.1], [0.0, -0.4]]])
    B1 = np.array([[[1.0, 0.2], [0.1, 0.8]]])
    plant = MimoARMAX(A1, B1, Sigma=0.1, Ts=TS)
    r = lqgltr.simulate(plant, form="shift", N=1500, order=1, telemetry=300)
    tel = r.telemetry
    for k in range(len(tel)):
        model, K = lqgltr.telemetry.frozen_systems({m: r._telemetry[m][k] for m in ("F", "G", "A", "B", "C", "D")}, TS)
        m = lqgltr.loop_margins(plant, K)
        assert tel["disk_margin"][k] == pytest.approx(m.multiloop_disk_margin, rel=1e-12)
        assert tel["phase_margin"][k] == pytest.approx(m.phase_margin.min(), rel=1e-12)
    assert (tel["disk_margin"] > 0.3).all()


def test_a_scheduled_plants_true_margins_follow_the_switch():
    a = paper_plant(TS)
    b = ARMAX(a.a, 3.0 * np.asarray(a.b), sigma2=a.sigma2, Ts=TS)
    sched = lqgltr.PlantSchedule([(0, a), (200, b)])
    r = lqgltr.simulate(sched, form="delta", N=204, seed=1, forgetting=0.99, telemetry=1)
    tel = r.telemetry.set_index("t")
    # just after the switch the controller still holds the design of plant a: with
    # three times the gain its loop has less margin than it believes
    # (the row of sample t: the design after it, which drives the plant of y[t+1])
    just = tel.loc[200]
    assert just["disk_margin"] < just["model_disk_margin"] - 0.05
    for t, plant in ((198, a), (199, b), (203, b)):
        K = lqgltr.telemetry.frozen_systems({m: r._telemetry[m][t - 1] for m in ("F", "G", "A", "B", "C", "D")}, TS)[1]
        assert tel.loc[t, "disk_margin"] == pytest.approx(lqgltr.loop_margins(plant, K).disk_margin[0], rel=1e-12)


def test_telemetry_is_off_by_default_and_leaves_the_run_alone():
    plant = paper_plant(TS)
    off = lqgltr.simulate(plant, form="shift", N=800, seed=3)
    on = lqgltr.simulate(plant, form="shift", N=800, seed=3, telemetry=70, alarms=True)
    assert off.telemetry is None
    assert on.y.tobytes() == off.y.tobytes() and on.theta.tobytes() == off.theta.tobytes()
    assert len(on.telemetry) == 800 // 70


# ---------------------------------------------------------------- events

@pytest.mark.parametrize("form", ["shift", "delta", "continuous"])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_events_are_the_safeguard_counts_kind_by_kind(form, seed):
    rng = np.random.default_rng(seed)
    plant = random_plant(rng)
    r = lqgltr.simulate(plant, form=form, N=1500, seed=seed, u_max=1.0, order=3)
    counts = r.event_counts
    for name in SAFEGUARDS:
        assert counts.loc[name, "total"] == r.safeguards[name], name
    assert (counts["warmup"] + counts["after"] == counts["total"]).all()
    assert counts.loc[["burst", "covariance_windup"], "total"].sum() == 0  # no alarms asked for
    ev = r.events
    assert ev["t"].is_monotonic_increasing
    assert ((ev["t"] <= r.config.warmup) == ev["warmup"]).all()


def test_saturation_events_are_the_samples_at_the_limit():
    r = lqgltr.simulate(paper_plant(TS), form="shift", N=2000, seed=4, u_max=0.4)
    sat = r.events[r.events["kind"] == "saturated"]
    at_limit = r.t[np.abs(r.u) == 0.4]
    np.testing.assert_array_equal(sat["t"].to_numpy(), at_limit)
    assert (sat["value"] > 0.4).all()


def test_unstable_zero_events_carry_the_estimated_zero():
    # a non-minimum-phase plant: the zero of B̂ = b1 + b2 q⁻¹ is −b2/b1
    plant = ARMAX([-1.2, 0.4], [0.1, -0.15], sigma2=0.1, Ts=TS)
    for form in ("shift", "delta"):
        r = lqgltr.simulate(plant, form=form, N=1500, seed=1)
        ev = r.events[r.events["kind"] == "unstable_zero"]
        assert len(ev) > 100
        th = r.theta[ev["t"].to_numpy() - 1]
        if form == "shift":
            zero = -th[:, 3] / th[:, 2]
        else:  # β1 γ + β2 = 0, z = 1 + Ts γ
            zero = 1 - TS * th[:, 3] / th[:, 2]
        np.testing.assert_allclose(ev["value"].to_numpy(), np.abs(zero), rtol=1e-9)


def test_the_event_cap_keeps_the_first_and_counts_the_rest():
    plant = ARMAX([-1.2, 0.4], [0.1, -0.15], sigma2=0.1, Ts=TS)
    full = lqgltr.simulate(plant, form="shift", N=1000, seed=1)
    capped = lqgltr.simulate(plant, form="shift", N=1000, seed=1, max_events=10)
    assert len(capped.events) == 10
    assert capped.events_dropped == len(full.events) - 10
    assert capped.events.equals(full.events.iloc[:10])
    assert capped.safeguards == full.safeguards


def test_a_controller_keeps_its_last_events():
    plant = ARMAX([-1.2, 0.4], [0.1, -0.15], sigma2=0.1, Ts=TS)
    r = lqgltr.simulate(plant, form="shift", N=500, seed=2)
    ctl = lqgltr.AdaptiveController(form="shift", Ts=TS, order=2, seed=2)
    # the same loop stepped by hand on the recorded y: the controller's u is the run's
    u = [ctl.step(float(y)) for y in r.y]
    assert np.asarray(u).tobytes() == r.u.tobytes()
    ev = ctl.events
    assert len(ev) == 64
    np.testing.assert_array_equal(ev["t"].to_numpy(), r.events["t"].to_numpy()[-64:])
    assert list(ev["kind"]) == list(r.events["kind"])[-64:]


# ---------------------------------------------------------------- alarms

def test_windup_is_reported_when_the_excitation_stops_under_forgetting():
    N, quiet = 6000, 2000
    e = np.sqrt(0.1) * np.random.default_rng(3).normal(size=N)
    e[quiet:] = 0.0
    plant = paper_plant(TS)
    for lam, expect in ((0.98, True), (1.0, False)):
        r = lqgltr.simulate(plant, form="shift", N=N, noise=e, forgetting=lam, alarms=lqgltr.Alarms(windup=100.0))
        w = r.events[r.events["kind"] == "covariance_windup"]
        assert (len(w) > 0) == expect, (lam, len(w))
        if expect:
            assert w["t"].iloc[0] > quiet and w["value"].iloc[0] > 100.0
            # the ratio of tr P to its running geometric mean (Alarms), from a NumPy RLS
            Ps = rls(r.y, r.u, 2, lam)
            tr = np.array([np.trace(P) for P in Ps])
            m, ratios = 0.0, []
            for k, v in enumerate(tr[r.config.warmup:]):
                ratios.append(1.0 if k == 0 else np.exp(np.log(v) - m))
                m += (np.log(v) - m) / min(k + 1, 10 / (1 - lam))
            ratios = np.array(ratios)
            first = int(np.argmax(ratios > 100.0))
            assert w["t"].iloc[0] == r.config.warmup + first + 1
            assert w["value"].iloc[0] == pytest.approx(ratios[first], rel=1e-6)


def test_a_burst_after_a_gain_switch_is_reported_and_a_steady_loop_has_none():
    a = paper_plant(TS)
    b = ARMAX(a.a, -4.0 * np.asarray(a.b), sigma2=a.sigma2, Ts=TS)  # the sign flips: the loop bursts
    sched = lqgltr.PlantSchedule([(0, a), (3000, b)])
    r = lqgltr.simulate(sched, form="delta", N=4000, seed=1, forgetting=0.99, alarms=True,
                        window=(1001, 4000))
    bursts = r.events[r.events["kind"] == "burst"]
    assert len(bursts) >= 1 and 3000 < bursts["t"].iloc[0] < 3100
    assert (bursts["value"] > 6.0).all()
    steady = lqgltr.simulate(a, form="delta", N=4000, seed=1, alarms=True)
    assert (steady.events["kind"] == "burst").sum() == 0


# ---------------------------------------------------------------- the logger

def test_late_safeguards_are_logged_once_per_kind_and_the_library_is_silent_by_default(caplog):
    assert any(isinstance(h, logging.NullHandler) for h in logging.getLogger("lqgltr").handlers)
    plant = ARMAX([-1.2, 0.4], [0.1, -0.15], sigma2=0.1, Ts=TS)
    with caplog.at_level(logging.WARNING, logger="lqgltr"):
        r = lqgltr.simulate(plant, form="shift", N=1000, seed=1)
    late = r.event_counts
    kinds = set(late.index[late["after"] > 0])
    msgs = [rec.getMessage() for rec in caplog.records if rec.name == "lqgltr"]
    assert len(msgs) == len(kinds) and kinds
    for k in kinds:
        assert any(m.startswith(f"safeguard {k} fired {late.loc[k, 'after']} times") for m in msgs)
    caplog.clear()
    with caplog.at_level(logging.WARNING, logger="lqgltr"):
        lqgltr.simulate(paper_plant(TS), form="shift", N=300, seed=1, estimate=False,
                        theta0=[-1.2, 0.4, 0.1, 0.07], warmup=0)
    assert not caplog.records


# ---------------------------------------------------------------- bad input

@pytest.mark.parametrize("kw", [
    dict(telemetry=0), dict(telemetry=-3), dict(telemetry=2.5), dict(telemetry=True),
    dict(max_events=0), dict(max_events="many"), dict(max_events=None), dict(alarms="yes"), dict(alarms=3),
])
def test_bad_telemetry_and_alarm_arguments_are_typed_errors(kw):
    with pytest.raises(lqgltr.InvalidParameterError):
        lqgltr.simulate(paper_plant(TS), form="shift", N=100, **kw)


@pytest.mark.parametrize("kw", [dict(windup=0.5), dict(windup=1.0), dict(burst=-1.0), dict(burst=float("nan")),
                                dict(windup=float("inf")), dict(burst=True), dict(burst="6")])
def test_bad_alarm_thresholds_are_typed_errors(kw):
    with pytest.raises(lqgltr.InvalidParameterError):
        lqgltr.Alarms(**kw)


def test_hybrid_telemetry_is_the_continuous_loop_it_runs():
    """The hybrid simulation runs the continuous compensator on the continuous plant:
    its telemetry's margins are python-control's of that loop, built here from the
    recorded design (ẋ̂ = (Fc + Gc Kc − Kf H) x̂ + Kf y, u = Kc x̂), and its recovery
    error is ltr.recovery's of the recorded model."""
    plant = lqgltr.StateSpace.from_transfer_function([1, 5], [1, 6, 11, 6])
    r = lqgltr.simulate(plant, form="continuous", Ts=TS, N=600, seed=3, continuous_impl="hybrid", substeps=8,
                        telemetry=100)
    tel, raw = r.telemetry, r._telemetry
    # the last row (t = N) holds the gains the run ends with, those the hybrid integrates
    assert tel["t"].iloc[-1] == 600 and not raw["fallback"][-1]
    np.testing.assert_array_equal(raw["Kc"][-1].ravel(), np.asarray(r.control_gain).ravel())
    np.testing.assert_array_equal(raw["Kf"][-1].ravel(), np.asarray(r.filter_gain).ravel())
    G = control.ss(plant.A, plant.B, plant.C, plant.D)
    omega = np.logspace(-3, 3, 4000)
    stable_rows = 0
    for k in np.flatnonzero(raw["has_design"]):
        Fc, Gc, Kc, Kf = (raw[m][k] for m in ("Fc", "Gc", "Kc", "Kf"))
        H = np.eye(1, Fc.shape[0])
        comp = control.ss(Fc + Gc @ Kc - Kf @ H, Kf, Kc, 0)  # u = comp · y
        L = -comp * G
        cl = control.feedback(G, comp, sign=+1)
        stable = bool(np.all(cl.poles().real < 0))
        assert bool(tel["stable"][k]) == stable
        if stable:
            stable_rows += 1
            dm = control.disk_margins(L, omega)[0]
            assert tel["disk_margin"][k] <= dm * (1 + 1e-9) and tel["disk_margin"][k] == pytest.approx(dm, rel=1e-3)
            assert tel["phase_margin"][k] == pytest.approx(control.stability_margins(L)[1], rel=2e-3, abs=1e-2)
        Lm = -comp * control.ss(Fc, Gc, H, 0)  # the loop with the design's own model
        assert tel["model_phase_margin"][k] == pytest.approx(control.stability_margins(Lm)[1], rel=2e-3, abs=1e-2)
        rec = ltr.recovery(Fc, Gc, H, Kf, np.pi / TS * np.logspace(-3, 0, 128), form="continuous", rho=r.config.rho)
        assert tel["recovery_error"][k] == pytest.approx(float(np.max(rec.sv_delta[:, 0])), rel=1e-6)
    assert tel["has_design"].sum() >= 5 and stable_rows >= 3


def test_a_row_holding_the_continuous_fallback_has_no_continuous_recovery_error():
    """The fallback that replaces a refused continuous design is the discrete LQ
    compensator: its rows are marked, and their recovery error is NaN."""
    plant = paper_plant(TS)
    seen = 0
    for seed in range(4):
        r = lqgltr.simulate(plant, form="continuous", N=40, seed=seed, telemetry=1)
        raw, tel = r._telemetry, r.telemetry
        fb = np.asarray(raw["fallback"], dtype=bool)
        assert np.isnan(tel["recovery_error"][fb]).all()
        assert np.isfinite(tel["recovery_error"][~fb & raw["has_design"]]).all()
        seen += int(fb.sum())
        fired = r.events[r.events["kind"] == "fallback"]["t"].to_numpy()
        if fired.size:  # the first fallback's own row is marked
            assert fb[fired[0] - 1]
    assert seen > 0


def test_telemetry_that_does_not_fit_in_memory_is_refused():
    with pytest.raises(lqgltr.InvalidParameterError, match="telemetry"):
        lqgltr.simulate(paper_plant(TS), form="shift", N=2**62, telemetry=1, trajectories=False)


def test_a_plant_without_ts_run_with_ts_has_telemetry():
    plant = ARMAX([-1.2, 0.4], [0.1, 0.07], sigma2=0.1)  # no Ts: the run's
    r = lqgltr.simulate(plant, form="delta", Ts=TS, N=400, telemetry=100)
    with_ts = lqgltr.simulate(ARMAX([-1.2, 0.4], [0.1, 0.07], sigma2=0.1, Ts=TS), form="delta", N=400, telemetry=100)
    np.testing.assert_array_equal(r.telemetry["disk_margin"], with_ts.telemetry["disk_margin"])


def test_a_restored_controller_keeps_its_event_log():
    plant = ARMAX([-1.2, 0.4], [0.1, -0.15], sigma2=0.1, Ts=TS)
    r = lqgltr.simulate(plant, form="shift", N=300, seed=2)
    ctl = lqgltr.AdaptiveController(form="shift", Ts=TS, order=2, seed=2)
    for y in r.y[:200]:
        ctl.step(float(y))
    before = ctl.events
    other = lqgltr.AdaptiveController(form="shift", Ts=TS, order=2, seed=2)
    other.set_state(ctl.get_state())
    assert len(other.events) == 0  # a state is the loop's, not its history
    for y in r.y[200:]:
        assert other.step(float(y)) == ctl.step(float(y))
    assert list(other.events["t"]) == [t for t in ctl.events["t"] if t > 200]
    assert len(before) > 0


def test_the_core_names_the_safeguards_and_event_kinds_the_package_uses():
    # one list in the core; the sweep columns, the events' categories and the typing stub
    # follow it, and every run reports exactly those counters
    import pathlib
    import re

    from lqgltr import _core, _study_store, telemetry

    assert _core.SAFEGUARDS == SAFEGUARDS
    assert _core.EVENT_KINDS == SAFEGUARDS + ("burst", "covariance_windup")
    assert _study_store.SAFEGUARDS == _core.SAFEGUARDS and telemetry.EVENT_KINDS == _core.EVENT_KINDS
    r = lqgltr.simulate(paper_plant(TS), N=50, seed=1)
    assert tuple(r.safeguards) == _core.SAFEGUARDS
    stub = (pathlib.Path(lqgltr.__file__).parent / "_core.pyi").read_text()
    typed = re.search(r"class _Safeguards\(TypedDict\):\n((?:    .*\n)+)", stub).group(1)
    assert tuple(re.findall(r"^    (\w+): int$", typed, re.M)) == _core.SAFEGUARDS
    assert list(r.events["kind"].cat.categories) == list(_core.EVENT_KINDS)
