"""The delta formulation as ``Ts → 0`` (:mod:`lqgltr.ltr`, ``docs/ltr.md``): the distances
of the delta gains and recovery from the continuous ones, :func:`delta_convergence`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Optional, cast

import numpy as np
from numpy.typing import ArrayLike

from ._ltr_common import _care, _parse, _plant, _rest
from ._ltr_gains import continuous_filter_gain, discrete_filter_gains, lq_gain
from ._ltr_loop import compensator
from ._ltr_recovery import _sv
from ._validate import _as_float_array, _omega, _positive_scalar, _square
from .errors import InvalidParameterError, ShapeError
from .lti import DiscreteStateSpace, StateSpace, zoh

__all__ = ["ConvergenceStudy", "delta_convergence"]


@dataclass(frozen=True)
class ConvergenceStudy:
    """Distances of the delta quantities from the continuous ones against ``Ts``.

    Every entry of ``errors`` is an ``(len(Ts),)`` array of relative
    errors (spectral / max-over-grid norms), ``rates`` the slope of
    ``log error`` against ``log Ts`` fitted by least squares on the smaller
    half of the sampling periods (the asymptotic rate).
    """

    Ts: np.ndarray
    errors: dict
    rates: dict


def delta_convergence(*args: Any, W: Optional[ArrayLike] = None, Ts_values: Optional[ArrayLike] = None,
                      V: Optional[ArrayLike] = None, rho: float = 1e-2,
                      omega: Optional[ArrayLike] = None) -> ConvergenceStudy:
    """How the delta design converges to the continuous one as ``Ts → 0``.

    ``delta_convergence(sys, W, Ts_values, ...)`` — ``sys`` a continuous
    :class:`~lqgltr.StateSpace`; ``delta_convergence(A, B, C, W, Ts_values, ...)``.

    For each ``Ts`` the plant is discretised by ZOH (:func:`~lqgltr.zoh`),
    the discrete noise is ``Σw = Ts W``, ``Σv = V/Ts``, and the following are
    compared with their continuous counterparts (relative errors):

    ``Fdelta`` ``‖Fδ - A‖/‖A‖``; ``Gdelta`` ``‖Gδ - B‖/‖B‖``;
    ``G_gamma`` ``max_ω σ̄(G(γ) - G(jω)) / max σ̄(G(jω))``;
    ``G_z`` ``max σ̄(G(z))`` at the fixed points ``z = ±j, -1`` (→ 0);
    ``X_lq`` ``‖Xδ - P_ρ‖/‖P_ρ‖`` (delta DARE vs (32));
    ``Kc_lq`` ``‖Kc - Kc^c‖/‖Kc^c‖`` (vs (33));
    ``P_kf`` ``‖P - P_μ‖/‖P_μ‖`` (vs (35)); ``Kf`` ``‖Kfδ - K_f^c‖/‖K_f^c‖``
    and ``Kp`` ``‖Kpδ - K_f^c‖/‖K_f^c‖`` (vs (36));
    ``Phi`` ``Φ(γ)`` (19) vs ``C(jωI - A)⁻¹K_f^c``;
    ``K_comp`` the delta filter compensator with the LQ gain vs (31);
    ``loop`` ``G(γ)K(γ)`` vs ``G(jω)K(jω)``.

    Parameters
    ----------
    A, B, C : array_like
        Continuous square plant.
    W : (n, n) array_like
        Process-noise intensity ``LᵀL`` of (35).
    Ts_values : (k,) array_like
        Sampling periods, ``> 0``.
    V : (p, p) array_like, optional
        Measurement-noise intensity (default ``I``, i.e. ``μ = 1``).
    rho : float, optional
        Control weight of the LQ designs, ``> 0``.
    omega : (N,) array_like, optional
        Grid for the frequency responses (default 60 points in
        ``[0.01, 0.5 π / max Ts]`` rad/s, below every Nyquist frequency).

    Returns
    -------
    ConvergenceStudy
        Where a continuous reference is zero (``A = 0``, say) the error is the
        absolute one.

    Raises
    ------
    ShapeError
        Non-square plant (``p != m``) or inconsistent shapes.
    InvalidParameterError, NonFiniteError
        Fewer than two ``Ts``, ``Ts <= 0``, ``rho <= 0``, NaN/inf input.
    NoStabilizingSolutionError
        A Riccati equation of the comparison has no stabilising solution.
    """
    _, (A, B, C), rest = _parse("delta_convergence", args, 3, None, None,
                                allowed=("continuous",), default="continuous")
    kw = _rest("delta_convergence", rest, ("W", "Ts_values"), {"W": W, "Ts_values": Ts_values})
    W, Ts_values = kw["W"], kw["Ts_values"]
    A, B, C = _plant(A, B, C, "continuous")
    n = A.shape[0]
    p = C.shape[0]
    W = _square("W", W)
    V = np.eye(p) if V is None else _square("V", V)
    if W.shape != (n, n) or V.shape != (p, p):
        raise ShapeError(f"W must be ({n}, {n}) and V ({p}, {p})")
    Ts_arr = _as_float_array("Ts_values", Ts_values).reshape(-1)
    if Ts_arr.size < 2 or np.any(Ts_arr <= 0):
        raise InvalidParameterError("Ts_values needs at least two sampling periods, all > 0")
    rho = _positive_scalar("rho", rho)
    if omega is None:
        omega = np.geomspace(0.01, 0.5 * np.pi / Ts_arr.max(), 60)
    w = _omega(omega)
    cont = StateSpace(A, B, C)
    Kcc, Xc = lq_gain(cont, rho)
    kfc = continuous_filter_gain(A, C, W, mu=1.0) if np.allclose(V, np.eye(p)) else None
    if kfc is None:
        Pc = _care(A.T, C.T, W, V)
        Kfcm = np.linalg.solve(V, C @ Pc).T
    else:
        Pc, Kfcm = kfc.P, kfc.Kf
    Gs = cont.freqresp(w)
    Phis = StateSpace(A, Kfcm, C).freqresp(w)
    Ks = compensator(A, B, C, Kcc, Kfcm, form="continuous").freqresp(w)
    Ls = Gs @ Ks
    zpts = np.array([1j, -1j, -1.0])
    keys = ("Fdelta", "Gdelta", "G_gamma", "G_z", "X_lq", "Kc_lq", "P_kf", "Kf", "Kp",
            "Phi", "K_comp", "loop")
    errs = {k: np.empty(Ts_arr.size) for k in keys}
    nrm = lambda X: np.linalg.norm(X, 2)  # noqa: E731

    def rel(err, ref):
        # relative error; absolute where the continuous quantity is zero (e.g. A = 0)
        return err / ref if ref > 0 else err

    fr = lambda X, R: rel(np.max(_sv(X - R)[:, 0]), np.max(_sv(R)[:, 0]))  # noqa: E731
    for i, Ts in enumerate(Ts_arr):
        Fs, Gsh = zoh(A, B, Ts)
        Fd, Gd = (Fs - np.eye(n)) / Ts, Gsh / Ts
        dsys = DiscreteStateSpace(Fd, Gd, C, Ts=Ts, form="delta")
        errs["Fdelta"][i] = rel(nrm(Fd - A), nrm(A))
        errs["Gdelta"][i] = rel(nrm(Gd - B), nrm(B))
        errs["G_gamma"][i] = fr(dsys.freqresp(w), Gs)
        errs["G_z"][i] = np.max(_sv(dsys.to_shift().evalfr(zpts))[:, 0])
        Kcd, Xd = lq_gain(Fd, Gd, C, rho, form="delta", Ts=Ts)
        errs["X_lq"][i] = rel(nrm(Xd - Xc), nrm(Xc))
        errs["Kc_lq"][i] = rel(nrm(Kcd - Kcc), nrm(Kcc))
        fg = discrete_filter_gains(Fd, C, Ts * W, V / Ts, form="delta", Ts=Ts)
        errs["P_kf"][i] = rel(nrm(cast(np.ndarray, fg.P) - Pc), nrm(Pc))  # a designed gain carries P
        errs["Kf"][i] = rel(nrm(fg.Kf - Kfcm), nrm(Kfcm))
        errs["Kp"][i] = rel(nrm(fg.Kp - Kfcm), nrm(Kfcm))
        errs["Phi"][i] = fr(DiscreteStateSpace(Fd, fg.Kp, C, Ts=Ts, form="delta").freqresp(w),
                            Phis)
        Kd = compensator(Fd, Gd, C, Kcd, fg.Kf, form="delta", Ts=Ts).freqresp(w)
        errs["K_comp"][i] = fr(Kd, Ks)
        errs["loop"][i] = fr(dsys.freqresp(w) @ Kd, Ls)
    # asymptotic rates: fit on the smaller half of the sampling periods (at least two)
    order = np.argsort(Ts_arr)[: max(2, (Ts_arr.size + 1) // 2)]
    lt = np.log(Ts_arr[order])
    rates = {k: float(np.polyfit(lt, np.log(np.maximum(v[order], 1e-300)), 1)[0])
             for k, v in errs.items()}
    return ConvergenceStudy(Ts_arr, errs, rates)
