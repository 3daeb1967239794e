"""Ctrl-C during a long run raises KeyboardInterrupt promptly (the GIL is released
and signals are checked every 65 536 samples)."""

import os
import signal
import subprocess
import sys
import textwrap
import time

import pytest

SCRIPT = textwrap.dedent(
    """
    import sys, time
    import lqgltr
    plant = lqgltr.ARMAX([-1.5, 0.7], [1.0, 0.5], sigma2=0.1, Ts=0.5)
    print("ready", flush=True)
    t0 = time.perf_counter()
    try:
        if sys.argv[1] == "simulate":
            lqgltr.simulate(plant, form="shift", N=10**10, trajectories=False)
        elif sys.argv[1] == "hybrid-substeps":
            # one sample of 10**12 Runge-Kutta steps is interruptible too
            ss = lqgltr.StateSpace.from_transfer_function([1, 5], [1, 6, 11, 6])
            lqgltr.simulate(ss, form="continuous", Ts=0.5, continuous_impl="hybrid", N=10, substeps=10**12)
        else:
            lqgltr.monte_carlo(plant, seeds=range(4), N=10**9, form="shift")
    except KeyboardInterrupt:
        print("interrupted after %.3f s" % (time.perf_counter() - t0), flush=True)
        sys.exit(0)
    print("finished?!", flush=True)
    sys.exit(1)
    """
)


@pytest.mark.skipif(os.name != "posix", reason="SIGINT delivery")
@pytest.mark.parametrize("what", ["simulate", "monte_carlo", "hybrid-substeps"])
def test_ctrl_c_interrupts_long_runs(what):
    p = subprocess.Popen([sys.executable, "-c", SCRIPT, what], stdout=subprocess.PIPE, text=True)
    assert p.stdout.readline().strip() == "ready"
    time.sleep(1.0)
    sent = time.perf_counter()
    p.send_signal(signal.SIGINT)
    out, _ = p.communicate(timeout=60)
    elapsed = time.perf_counter() - sent
    assert p.returncode == 0, out
    assert "interrupted" in out
    # 10^10 samples would take many minutes: the run really was cut short
    assert elapsed < 30, elapsed
