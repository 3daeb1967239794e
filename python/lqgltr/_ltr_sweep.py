"""The margins and the recovery error of an LTR design over the control weight ``ρ``
(:func:`lqgltr.ltr_sweep`): the trade-off of loop transfer recovery as a table.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Optional

import numpy as np
from numpy.typing import ArrayLike

from ._ltr_problem import LQGProblem
from ._ltr_report import default_omega
from ._validate import _as_float_array, _omega
from .errors import InvalidParameterError, ShapeError
from .margins import LoopMargins

__all__ = ["LTRSweep", "ltr_sweep"]


@dataclass(frozen=True)
class LTRSweep:
    """Margins and recovery error of one plant and filter over ``ρ`` (returned by
    :func:`ltr_sweep`); ``k`` values of ``ρ``, ``p`` channels.

    Attributes
    ----------
    rho : (k,) ndarray
    stable : (k,) bool ndarray
        Internal stability of each closed loop.
    gain_margin_db, phase_margin, disk_margin : (k, p) ndarray
        Loop-at-a-time margins of the achieved loop (:class:`LoopMargins`).
    multiloop_disk_margin : (k,) ndarray
    max_error : (k,) ndarray
        ``max_ω σ̄(Φ − G·K)``.
    max_relative_error : (k,) ndarray
        ``max_ω σ̄(Φ − G·K)/σ̄(Φ)``.
    target : LoopMargins
        Margins of the Kalman filter loop ``Φ`` (14)/(19), the limit for a minimum-phase
        plant as ``ρ → 0``.
    margins : tuple of LoopMargins
        The full result of each ``ρ``.
    at : str
        Where the achieved loop is broken.
    """

    rho: np.ndarray
    stable: np.ndarray
    gain_margin_db: np.ndarray
    phase_margin: np.ndarray
    disk_margin: np.ndarray
    multiloop_disk_margin: np.ndarray
    max_error: np.ndarray
    max_relative_error: np.ndarray
    target: LoopMargins
    margins: tuple
    at: str

    def __len__(self) -> int:
        return int(self.rho.size)

    def to_pandas(self) -> Any:
        """One row per ``ρ`` as a :class:`pandas.DataFrame` (columns ``rho``, ``stable``,
        ``max_error``, ``max_relative_error``, ``multiloop_disk_margin`` and, per channel
        ``i``, ``gain_margin_db_i``, ``phase_margin_i``, ``disk_margin_i``)."""
        import pandas as pd

        cols: dict = {"rho": self.rho, "stable": self.stable, "max_error": self.max_error,
                      "max_relative_error": self.max_relative_error,
                      "multiloop_disk_margin": self.multiloop_disk_margin}
        for i in range(self.disk_margin.shape[1]):
            cols[f"gain_margin_db_{i + 1}"] = self.gain_margin_db[:, i]
            cols[f"phase_margin_{i + 1}"] = self.phase_margin[:, i]
            cols[f"disk_margin_{i + 1}"] = self.disk_margin[:, i]
        return pd.DataFrame(cols)


def ltr_sweep(sys: Any, rhos: ArrayLike, *, Kf: Optional[ArrayLike] = None, Sw: Optional[ArrayLike] = None,
              Sv: Optional[ArrayLike] = None, W: Optional[ArrayLike] = None, mu: float = 1.0,
              controller: str = "filter", at: str = "output", omega: Optional[ArrayLike] = None) -> LTRSweep:
    """Margins and recovery error of the LQG/LTR design of ``sys`` for each ``ρ``.

    Parameters
    ----------
    sys : DiscreteStateSpace, StateSpace or ARMAX
        The square plant (as for :class:`LQGProblem`).
    rhos : (k,) array_like
        Control weights ``≥ 0`` (``0``: the cheap-control gain (12)/(24), discrete only).
    Kf, Sw, Sv, W, mu
        The filter, as for :class:`LQGProblem`: one filter for every ``ρ``.
    controller : {"filter", "predictor"}
    at : {"input", "output"}
        Where the achieved loop is broken for its margins (default the output, the loop
        that recovers ``Φ``).
    omega : (N,) array_like, optional
        Grid of the recovery error, rad/s (default: :meth:`LQGProblem.recovery_report`'s).

    Returns
    -------
    LTRSweep

    Raises
    ------
    ShapeError
        ``rhos`` empty or not 1-D.
    InvalidParameterError
        ``at`` unknown, a ``ρ < 0``, ``ρ = 0`` in continuous time, a missing filter (as :class:`LQGProblem`).
    """
    if not isinstance(at, str) or at not in ("input", "output"):
        raise InvalidParameterError(f"at must be 'input' or 'output', got {at!r}")
    r = _as_float_array("rhos", rhos)
    if r.ndim == 0:
        r = r.reshape(1)
    if r.ndim != 1 or r.size == 0:
        raise ShapeError(f"rhos must be a non-empty 1-D array, got shape {r.shape}")
    problems = [LQGProblem(sys, rho=float(x), Kf=Kf, Sw=Sw, Sv=Sv, W=W, mu=mu) for x in r]
    w = default_omega(problems[0].plant) if omega is None else _omega(omega)
    margins, err, rel = [], [], []
    target = None
    for prob in problems:
        rep = prob.recovery_report(w, controller=controller)
        target = rep.target_margins
        margins.append(rep.achieved_margins if at == "output" else prob.margins(controller=controller, at=at))
        err.append(rep.max_error)
        rel.append(rep.max_relative_error)
    assert target is not None
    return LTRSweep(
        rho=r, stable=np.array([m.stable for m in margins]),
        gain_margin_db=np.array([m.gain_margin_db for m in margins]),
        phase_margin=np.array([m.phase_margin for m in margins]),
        disk_margin=np.array([m.disk_margin for m in margins]),
        multiloop_disk_margin=np.array([m.multiloop_disk_margin for m in margins]),
        max_error=np.array(err), max_relative_error=np.array(rel), target=target,
        margins=tuple(margins), at=at,
    )
