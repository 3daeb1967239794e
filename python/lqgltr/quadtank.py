"""The quadruple-tank process: a 2 × 2 benchmark with an adjustable multivariable zero.

K. H. Johansson, "The quadruple-tank process: a multivariable laboratory process with an
adjustable zero", *IEEE Transactions on Control Systems Technology* 8(3):456–465, 2000.
Four tanks, two pumps: pump ``i`` (voltage ``v_i``, gain ``k_i``) feeds the lower tank
``i`` with the fraction ``γ_i`` of its flow and the upper tank of the other lower tank
with ``1 - γ_i``; the outputs are the lower levels, ``y_i = kc h_i``.  The linearisation
at an operating point (Johansson, Section II) is

``ẋ = [[-1/T1, 0, A3/(A1 T3), 0], [0, -1/T2, 0, A4/(A2 T4)], [0, 0, -1/T3, 0],
[0, 0, 0, -1/T4]] x + [[γ1 k1/A1, 0], [0, γ2 k2/A2], [0, (1-γ2) k2/A3], [(1-γ1) k1/A4, 0]] u``,
``y = [[kc, 0, 0, 0], [0, kc, 0, 0]] x``

with ``T_i = (A_i/a_i) √(2 h_i⁰/g)``.  Its two transmission zeros are the roots of
``(1 + s T3)(1 + s T4) = (1 - γ1)(1 - γ2)/(γ1 γ2)``: both in the left half-plane for
``1 < γ1 + γ2 ≤ 2`` (minimum phase), one in the right half-plane for
``0 < γ1 + γ2 < 1``.

The numbers are Johansson's Table I (the process) and Table II (the two operating
points):

==================  ==============  ==================
Table I             value           unit
==================  ==============  ==================
``A1, A3``          28              cm²
``A2, A4``          32              cm²
``a1, a3``          0.071           cm²
``a2, a4``          0.057           cm²
``kc``              0.50            V/cm
``g``               981             cm/s²
==================  ==============  ==================

======================  ==============  ==============
Table II                ``P-``          ``P+``
======================  ==============  ==============
``(h1⁰, h2⁰)`` [cm]     (12.4, 12.7)    (12.6, 13.0)
``(h3⁰, h4⁰)`` [cm]     (1.8, 1.4)      (4.8, 4.9)
``(v1⁰, v2⁰)`` [V]      (3.00, 3.00)    (3.15, 3.15)
``(k1, k2)`` [cm³/Vs]   (3.33, 3.35)    (3.14, 3.29)
``(γ1, γ2)``            (0.70, 0.60)    (0.43, 0.34)
======================  ==============  ==============

From these the time constants are ``T = (62.7, 90.3, 23.9, 30.0)`` s at ``P-`` and
``(63.2, 91.4, 39.0, 56.1)`` s at ``P+`` (Johansson prints them truncated to whole
seconds: 62, 90, 23, 30 and 63, 91, 39, 56), and the zeros are ``-0.058`` and ``-0.017``
(``P-``, minimum phase) and ``-0.056`` and ``+0.013`` (``P+``, non-minimum phase) rad/s.
``docs/mimo.md`` uses the plant as the benchmark of the multivariable loop.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ._validate import _positive_scalar
from .errors import InvalidParameterError
from .lti import StateSpace
from .mimo import MimoARMAX

__all__ = ["TABLE_I", "OPERATING_POINTS", "time_constants", "linearized", "zeros_closed_form", "arx_plant"]

#: Johansson (2000), Table I: tank and outlet cross sections [cm²], level sensor gain [V/cm], g [cm/s²].
TABLE_I: dict[str, Any] = dict(A=(28.0, 32.0, 28.0, 32.0), a=(0.071, 0.057, 0.071, 0.057), kc=0.50, g=981.0)

#: Johansson (2000), Table II: the minimum-phase (``"P-"``) and non-minimum-phase
#: (``"P+"``) operating points.
OPERATING_POINTS: dict[str, dict[str, Any]] = {
    "P-": dict(h=(12.4, 12.7, 1.8, 1.4), v=(3.00, 3.00), k=(3.33, 3.35), gamma=(0.70, 0.60)),
    "P+": dict(h=(12.6, 13.0, 4.8, 4.9), v=(3.15, 3.15), k=(3.14, 3.29), gamma=(0.43, 0.34)),
}


def _point(point: str) -> dict[str, Any]:
    if point not in OPERATING_POINTS:
        raise InvalidParameterError(f"point must be 'P-' or 'P+', got {point!r}")
    return OPERATING_POINTS[point]


def time_constants(point: str = "P-") -> np.ndarray:
    """``T_i = (A_i/a_i) √(2 h_i⁰/g)``, ``i = 1 … 4``, in seconds."""
    op = _point(point)
    A, a, g = TABLE_I["A"], TABLE_I["a"], TABLE_I["g"]
    return np.array([A[i] / a[i] * np.sqrt(2.0 * op["h"][i] / g) for i in range(4)])


def linearized(point: str = "P-") -> StateSpace:
    """The linearised process at ``point`` as a continuous :class:`~lqgltr.StateSpace`
    (states: the level deviations ``h1 … h4`` [cm]; inputs: the pump voltages [V];
    outputs: ``kc h1``, ``kc h2`` [V])."""
    op = _point(point)
    T = time_constants(point)
    A, kc = TABLE_I["A"], TABLE_I["kc"]
    (g1, g2), (k1, k2) = op["gamma"], op["k"]
    Ac = np.array([
        [-1 / T[0], 0, A[2] / (A[0] * T[2]), 0],
        [0, -1 / T[1], 0, A[3] / (A[1] * T[3])],
        [0, 0, -1 / T[2], 0],
        [0, 0, 0, -1 / T[3]],
    ])
    Bc = np.array([
        [g1 * k1 / A[0], 0],
        [0, g2 * k2 / A[1]],
        [0, (1 - g2) * k2 / A[2]],
        [(1 - g1) * k1 / A[3], 0],
    ])
    Cc = np.array([[kc, 0, 0, 0], [0, kc, 0, 0]])
    return StateSpace(Ac, Bc, Cc)


def zeros_closed_form(point: str = "P-") -> np.ndarray:
    """Johansson's zero condition: the roots of ``(1 + sT3)(1 + sT4) = (1-γ1)(1-γ2)/(γ1γ2)``, sorted."""
    op = _point(point)
    T = time_constants(point)
    g1, g2 = op["gamma"]
    eta = (1 - g1) * (1 - g2) / (g1 * g2)
    return np.sort(np.roots([T[2] * T[3], T[2] + T[3], 1 - eta]).real)


def arx_plant(point: str = "P-", Ts: float = 5.0, sigma2: float = 0.01) -> MimoARMAX:
    """The process at ``point`` sampled by ZOH at ``Ts`` as a 2 × 2 ARX plant of order 2.

    ``A(q⁻¹) y = B(q⁻¹) u + e``, ``Σe = sigma2 · I``: the minimal left matrix fraction
    of the sampled linearisation (:meth:`~lqgltr.mimo.MimoARMAX.from_state_space`, ``ν = 4/2 = 2``),
    whose transfer matrix it equals; ``e`` is white equation noise, so that a 2nd-order
    ARX model is the true structure and the minimum-variance level of each output is
    ``sigma2`` (cheap control gives ``y[t] = e[t]``).
    """
    Ts = _positive_scalar("Ts", Ts)
    return MimoARMAX.from_state_space(linearized(point), Ts=Ts, Sigma=sigma2, structure="observability")
