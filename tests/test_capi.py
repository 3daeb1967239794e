"""The C ABI gives Python's numbers: ``examples/c/step_recorded.c``, compiled with ``cc``
against the static library (feature ``capi``), steps a controller on a recorded output
sequence, and its ``u`` equals :class:`lqgltr.AdaptiveController`'s with the same
configuration bit for bit (shift, delta, continuous, p = 2, a set point); a state saved
in Python continues in C bit for bit, and the other way round.

The library is the one ``LQGLTR_CAPI_LIB`` names (``.ci/capi`` builds the release
library), otherwise this test builds it with ``cargo rustc --features capi`` (debug
profile: the same floating-point operations as the release build, docs/conventions.md,
"Reproducibility").
"""

from __future__ import annotations

import os
import pathlib
import shutil
import subprocess

import numpy as np
import pytest

import lqgltr

ROOT = pathlib.Path(__file__).resolve().parent.parent
CC = shutil.which("cc")

# the module fixture builds the C library with cargo: under pytest-xdist
# ("-n auto --dist loadgroup", as CI runs) one worker runs the whole module, so that
# happens once
pytestmark = [pytest.mark.skipif(CC is None, reason="no C compiler: `cc` is not on PATH"),
              pytest.mark.xdist_group("capi")]

# the paper's plant, ZOH of (s+5)/((s+1)(s+2)(s+3)) at Ts = 0.5, eq. (41) (benches/adaptive.rs)
A1 = [-1.1975402594119586, 0.4405504375587183, -0.04978706836786395]
B1 = [0.09771445662008757, 0.0692502435428693, -0.005945432405580457]
# the quadruple-tank plant at Ts = 5, minimum-phase point (benches/mimo.rs), row-major 2 x 2 blocks
A2 = np.array([-1.7345138936739246, 0.0, 0.0, -1.7926032613260354, 0.7489875169353851, 0.0, 0.0,
               0.8008712994753947]).reshape(2, 2, 2)
B2 = np.array([0.20004323804532795, 0.011380753328161531, 0.006044913620474506, 0.15276454274127071,
               -0.1622666674209753, 0.010335507777214929, 0.005613661177008223,
               -0.129307350205795]).reshape(2, 2, 2)

N = 400

# name -> the settings of both controllers (the keys of step_recorded.c are LoopConfig's)
CASES = {
    "shift": dict(form="shift", Ts=0.5, order=2, u_max=20.0, seed=3),
    "delta": dict(form="delta", Ts=0.5, order=2, u_max=20.0, seed=4),
    "continuous": dict(form="continuous", Ts=0.5, order=2, rho=1e-3, u_max=20.0, seed=5),
    "shift LQ, RPLR": dict(form="shift", Ts=0.5, order=2, nc=1, method="rplr", rho=0.01, warmup=20, seed=6),
    "shift, delay 2": dict(form="shift", Ts=0.5, order=2, delay=2, u_max=20.0, seed=9),
    "delta, delay 1": dict(form="delta", Ts=0.5, order=2, delay=1, u_max=20.0, seed=10),
    "delta, directional forgetting": dict(form="delta", Ts=0.5, order=2, forgetting=0.95, directional_forgetting=True,
                                          max_trace=401.0, u_max=20.0, seed=11),
    "shift, covariance resetting": dict(form="shift", Ts=0.5, order=2, covariance_reset=0.5, u_max=20.0, seed=12),
    "delta p = 2": dict(form="delta", Ts=5.0, order=2, p=2, u_max=20.0, seed=7),
    "shift p = 2": dict(form="shift", Ts=5.0, order=2, p=2, u_max=20.0, max_cond=1e3, seed=8),
}


@pytest.fixture(scope="module")
def program(tmp_path_factory) -> pathlib.Path:
    """``step_recorded`` linked against the static library."""
    lib = os.environ.get("LQGLTR_CAPI_LIB")
    if lib is None:
        if shutil.which("cargo") is None:
            pytest.skip("no Rust toolchain (`cargo`) to build the C library, and LQGLTR_CAPI_LIB is not set")
        subprocess.run(["cargo", "rustc", "--quiet", "--lib", "--features", "capi", "--crate-type", "staticlib"],
                       cwd=ROOT, check=True)
        lib = str(ROOT / "target" / "debug" / "liblqgltr.a")
    exe = tmp_path_factory.mktemp("capi") / "step_recorded"
    subprocess.run([CC, "-O2", "-Wall", "-Wextra", "-Werror", "-I", str(ROOT / "include"),
                    str(ROOT / "examples" / "c" / "step_recorded.c"), lib, "-lm", "-lpthread", "-ldl", "-o", str(exe)],
                   check=True)
    return exe


def _controller(settings: dict) -> lqgltr.AdaptiveController:
    return lqgltr.AdaptiveController(**settings)


def _args(settings: dict) -> list[str]:
    # flags as 0 / 1, reals as their exact repr
    return [f"{k}={int(v)}" if isinstance(v, bool) else f"{k}={v!r}" if isinstance(v, float) else f"{k}={v}"
            for k, v in settings.items()]


def _recording(settings: dict, r: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The outputs ``y`` (N, p) of a closed loop of Python's controller on the plant, and
    its inputs ``u`` (N, p): the recording, and what a controller stepped on it returns."""
    p = settings.get("p", 1)
    ctl = _controller(settings)
    rng = np.random.default_rng(settings["seed"])
    y, u = np.zeros((N, p)), np.zeros((N, p))
    for t in range(N):
        e = 0.1 * rng.standard_normal(p)
        if p == 1:
            y[t, 0] = e[0] + sum(-A1[k] * y[t - 1 - k, 0] + B1[k] * u[t - 1 - k, 0] for k in range(3) if t - 1 - k >= 0)
            u[t, 0] = ctl.step(y[t, 0]) if r is None else ctl.step(y[t, 0], r[t, 0])
        else:
            y[t] = e + sum(-A2[k] @ y[t - 1 - k] + B2[k] @ u[t - 1 - k] for k in range(2) if t - 1 - k >= 0)
            u[t] = ctl.step(y[t]) if r is None else ctl.step(y[t], r[t])
    return y, u


def _lines(y: np.ndarray, r: np.ndarray | None = None) -> str:
    rows = y if r is None else np.hstack([y, r])
    return "".join(" ".join(repr(float(v)) for v in row) + "\n" for row in rows)


def _run(program: pathlib.Path, settings: dict, y: np.ndarray, r: np.ndarray | None = None, *extra: str) -> np.ndarray:
    out = subprocess.run([str(program), *_args(settings), *extra], input=_lines(y, r), capture_output=True,
                         text=True, check=True).stdout
    return np.array([[float(v) for v in line.split()] for line in out.splitlines()])


def _same_bits(a: np.ndarray, b: np.ndarray) -> bool:
    return a.shape == b.shape and bool(np.all(a.view(np.uint64) == b.view(np.uint64)))


@pytest.mark.parametrize("name", list(CASES))
def test_c_steps_python_controller_bit_for_bit(program, name):
    settings = CASES[name]
    y, u = _recording(settings)
    assert np.all(np.isfinite(u)) and np.ptp(u) > 0.1  # the loop ran and its controller acted
    u_c = _run(program, settings, y)
    assert _same_bits(u_c, u), f"{name}: first difference at sample {np.argmax(np.any(u_c != u, axis=1))}"


@pytest.mark.parametrize("name", ["shift", "delta p = 2"])
def test_c_tracks_a_set_point_as_python_does(program, name):
    settings = CASES[name]
    p = settings.get("p", 1)
    r = np.zeros((N, p))
    r[N // 2:] = np.linspace(0.5, 1.0, p)  # the regulator first, then a set point
    y, u = _recording(settings, r)
    assert _same_bits(_run(program, settings, y, r), u)


@pytest.mark.parametrize("name", ["delta", "continuous", "delta p = 2"])
def test_a_state_saved_in_python_continues_in_c(program, tmp_path, name):
    settings = CASES[name]
    y, u = _recording(settings)
    half = N // 2
    ctl = _controller(settings)
    for t in range(half):
        ctl.step(y[t] if settings.get("p", 1) > 1 else y[t, 0])
    state = tmp_path / "state.txt"
    state.write_text("".join(f"{v!r}\n" for v in ctl.get_state().tolist()))
    u_c = _run(program, settings, y[half:], None, f"state_in={state}")
    assert _same_bits(u_c, u[half:])


@pytest.mark.parametrize("name", ["shift", "continuous", "shift p = 2"])
def test_a_state_saved_in_c_continues_in_python(program, tmp_path, name):
    settings = CASES[name]
    p = settings.get("p", 1)
    y, u = _recording(settings)
    half = N // 2
    state = tmp_path / "state.txt"
    _run(program, settings, y[:half], None, f"state_out={state}")
    ctl = _controller(settings)
    saved = np.array([float(v) for v in state.read_text().split()])
    assert saved.shape == (ctl.state_size,)
    ctl.set_state(saved)
    u_py = np.array([np.atleast_1d(ctl.step(y[t] if p > 1 else y[t, 0])) for t in range(half, N)])
    assert _same_bits(u_py, u[half:])


def test_c_reports_an_invalid_configuration(program):
    res = subprocess.run([str(program), "Ts=-1"], input="0.1\n", capture_output=True, text=True)
    assert res.returncode == 1
    assert "lqgltr_controller_new" in res.stderr and "Ts must be > 0" in res.stderr
