"""Cases of the bit-for-bit regression test (``tests/test_golden.py``).

``python tests/golden_cases.py`` writes ``tests/data/golden.json``: for each case the
SHA-256 of the recorded ``y``, ``u`` and ``θ̂`` arrays and the exact statistics.  The
file was written once, before the code was reorganised, and is committed; the test
checks that every later version reproduces it to the last bit.  Regenerate it only
for a change that is meant to alter the numbers, and say so in the commit.
"""

from __future__ import annotations

import hashlib
import json
import pathlib

import numpy as np

import lqgltr
import lqgltr.quadtank

PLANT = lqgltr.ARMAX.from_continuous([1, 5], [1, 6, 11, 6], Ts=0.5, sigma2=0.1)
PLANT02 = lqgltr.ARMAX.from_continuous([1, 5], [1, 6, 11, 6], Ts=0.2, sigma2=0.1)
ARMA = lqgltr.ARMAX([-1.2, 0.5], [0.3, 0.2], [0.4], sigma2=0.05, Ts=0.5)
SS = lqgltr.StateSpace.from_transfer_function([1, 5], [1, 6, 11, 6])
DSS = SS.to_discrete(0.5).to_delta()
QUADTANK = lqgltr.quadtank.arx_plant("P-", Ts=5.0, sigma2=0.01)  # sampled from the continuous linearisation
# a given noise sequence, built without the platform's libm (numpy's normals call log/exp,
# whose glibc variant depends on the CPU): Irwin-Hall sums of 12 uniforms, summed in order
NOISE = np.sqrt(0.1) * np.array([sum(row.tolist()) - 6.0 for row in np.random.default_rng(25).random((200, 12))])

SIM = {
    "shift": dict(plant=PLANT, form="shift", N=400, seed=1),
    "delta": dict(plant=PLANT, form="delta", N=400, seed=2),
    "continuous": dict(plant=PLANT, form="continuous", N=400, seed=3),
    "delta-Ts0.2": dict(plant=PLANT02, form="delta", N=400, seed=4),
    "continuous-Ts0.2": dict(plant=PLANT02, form="continuous", N=400, seed=5),
    "shift-lq": dict(plant=PLANT, form="shift", rho=1e-2, N=300, seed=6),
    "delta-lq": dict(plant=PLANT, form="delta", rho=1e-2, N=300, seed=7),
    "shift-order3": dict(plant=PLANT, form="shift", order=3, N=300, seed=8),
    "delta-order1": dict(plant=PLANT, form="delta", order=1, N=300, seed=9),
    "continuous-order3": dict(plant=PLANT, form="continuous", order=3, N=300, seed=10),
    "shift-order5": dict(plant=PLANT, form="shift", order=5, N=300, seed=11),
    "shift-rplr": dict(plant=ARMA, form="shift", method="rplr", nc=1, N=400, seed=12),
    "delta-rpem": dict(plant=ARMA, form="delta", method="rpem", nc=1, N=400, seed=13),
    "continuous-rplr": dict(plant=ARMA, form="continuous", method="rplr", nc=1, N=300, seed=14),
    "shift-forget": dict(plant=PLANT, form="shift", forgetting=0.98, N=400, seed=15),
    "delta-umax": dict(plant=PLANT, form="delta", u_max=0.5, N=300, seed=16),
    "continuous-zoh": dict(plant=PLANT, form="continuous", continuous_impl="zoh", N=200, seed=17),
    "shift-fixed": dict(plant=PLANT, form="shift", estimate=False, theta0=[-0.97, 0.22, 0.1, 0.07], N=200, seed=18),
    "delta-P0": dict(plant=PLANT, form="delta", P0=10.0, warmup=3, excitation=0.5, N=300, seed=19),
    "shift-nmp-hold": dict(plant=PLANT, form="shift", nmp_rho=0.0, N=300, seed=20),
    "shift-ss": dict(plant=DSS, form="shift", N=300, seed=21),
    "continuous-ss": dict(plant=SS, form="continuous", Ts=0.5, N=300, seed=22),
    "hybrid": dict(plant=SS, form="continuous", Ts=0.5, continuous_impl="hybrid", substeps=8, N=150, seed=23),
    "delta-decimate": dict(plant=PLANT, form="delta", N=1000, decimate=7, seed=24),
    "shift-noise": dict(plant=PLANT, form="shift", N=200, noise=NOISE),
    # state dimensions above 5: products of dynamic matrices that a CPU-dispatched
    # matrix kernel would take (the core has none), and the sampled p x p plant
    "continuous-order6": dict(plant=PLANT, form="continuous", order=6, rho=1e-2, N=200, seed=26),
    "shift-lq-order7": dict(plant=PLANT, form="shift", order=7, rho=1e-2, N=200, seed=27),
    "mimo-quadtank-delta": dict(plant=QUADTANK, form="delta", N=300, warmup=40, seed=28),
    "mimo-quadtank-shift-lq-order3": dict(plant=QUADTANK, form="shift", order=3, rho=1e-2, N=200, warmup=40, seed=29),
}

MC = {
    "mc-delta": dict(plant=PLANT, form="delta", seeds=range(40), N=300),
    "mc-shift-lq": dict(plant=PLANT, form="shift", rho=1e-3, seeds=range(10, 30), N=300),
    "mc-continuous": dict(plant=PLANT02, form="continuous", seeds=range(20), N=300),
    "mc-rpem": dict(plant=ARMA, form="shift", method="rpem", nc=1, seeds=range(15), N=300),
}


def _h(a) -> str:
    return hashlib.sha256(np.ascontiguousarray(a).tobytes()).hexdigest()


def run_sim(kw: dict) -> dict:
    kw = dict(kw)
    plant = kw.pop("plant")
    try:
        r = lqgltr.simulate(plant, **kw)
    except lqgltr.DivergenceError as e:  # a diverged run is a result too
        r = e.result
    def stat(v):  # a float, or one per channel for a p x p plant
        return v.hex() if isinstance(v, float) else [float(x).hex() for x in np.ravel(v)]

    return dict(y=_h(r.y), u=_h(r.u), theta=_h(r.theta), var=stat(r.var), ms=stat(r.ms),
                ms_u=stat(r.ms_u), safeguards=r.safeguards, n=int(r.t.size),
                control_gain=_h(r.control_gain), filter_gain=_h(r.filter_gain))


def run_mc(kw: dict) -> dict:
    kw = dict(kw)
    plant = kw.pop("plant")
    r = lqgltr.monte_carlo(plant, **kw)
    return dict(var=_h(r.var), ms=_h(r.ms), ms_u=_h(r.ms_u), diverged_at=_h(r.diverged_at),
                safeguards=r.safeguards)


def compute() -> dict:
    out = {name: run_sim(kw) for name, kw in SIM.items()}
    out.update({name: run_mc(kw) for name, kw in MC.items()})
    return out


if __name__ == "__main__":
    path = pathlib.Path(__file__).parent / "data" / "golden.json"
    path.write_text(json.dumps(compute(), indent=1, sort_keys=True) + "\n")
    print(f"wrote {path}")
