"""The LQG compensator and the feedback loop (:mod:`lqgltr.ltr`): the filter- and
predictor-based compensators (11)/(16), (20)/(22) and (31) in the negative-feedback
convention ``u = -K y`` (the module docs of :mod:`lqgltr.ltr` derive them), and the
closed loop of a plant and a compensator.
"""

from __future__ import annotations

import math
from typing import Any, Optional, Union

import numpy as np
from numpy.typing import ArrayLike

from ._ltr_common import _control_gain_matrix, _controller, _filter_gain_matrix, _parse, _rest
from ._validate import _input_matrix, _output_matrix, _square
from .errors import InvalidParameterError, ShapeError, SingularMatrixError
from .lti import DiscreteStateSpace, StateSpace
from .timebase import TimeBase

__all__ = ["compensator", "feedback_loop"]


def compensator(*args: Any, Kc: Optional[ArrayLike] = None, Kf: Optional[ArrayLike] = None,
                form: Optional[Union[str, TimeBase]] = None, Ts: Optional[float] = None,
                controller: str = "filter") -> Union[StateSpace, DiscreteStateSpace]:
    """LQG compensator ``u = -K y`` derived from the filter recursions.

    ``compensator(sys, Kc, Kf, *, controller="filter")`` — ``sys`` a model object;
    ``compensator(F, G, H, Kc, Kf, *, form="shift", Ts=None, controller="filter")``.

    Parameters
    ----------
    F, G, H : array_like
        Plant ``(F, G, H)``, ``(Fδ, Gδ, H)`` or ``(A, B, C)``.
    Kc : (m, n) array_like
        Gain of ``u = Kc x̂``.
    Kf : (n, p) array_like
        Filter gain of the form: ``Kf`` (8), ``Kfδ`` or ``K_f^c`` (36).  The
        predictor gain is formed from it (``Kp = F Kf``,
        ``Kpδ = (I + Ts Fδ) Kfδ``).
    form : {"shift", "delta", "continuous"}
    Ts : float
        Required for the discrete forms.
    controller : {"filter", "predictor"}
        ``u = Kc x̂[t|t]`` ((11), (20)) or ``u = Kc x̂[t|t-1]`` (16).  The
        continuous formulation has one observer and accepts "filter" only.

    Returns
    -------
    DiscreteStateSpace or StateSpace
        ``K`` in the form's own matrices.  Realisations (state ``ξ``):

        * shift, filter: ``ξ = (I - Kf H) x̂[t|t-1] = x̂[t|t] - Kf y[t]``,
          ``M = (I - Kf H)(F + G Kc)``: ``(M, M Kf, -Kc, -Kc Kf)`` — not
          strictly proper;
        * shift, predictor: ``(F + G Kc - Kp H, Kp, -Kc, 0)``;
        * delta, filter: ``ξ = x̂[t|t] - Ts Kfδ y[t]``,
          ``Mδ = Fδ + Gδ Kc - Kfδ H (I + Ts (Fδ + Gδ Kc))``:
          ``(Mδ, (I + Ts Mδ) Kfδ, -Kc, -Ts Kc Kfδ)``;
        * delta, predictor: ``(Fδ + Gδ Kc - Kpδ H, Kpδ, -Kc, 0)``;
        * continuous: ``(A + B Kc - Kf C, Kf, -Kc, 0)``.
    """
    tb, (F, G, H), rest = _parse("compensator", args, 3, form, Ts, need_Ts=True)
    kw = _rest("compensator", rest, ("Kc", "Kf"), {"Kc": Kc, "Kf": Kf})
    Kc, Kf, form, Ts = kw["Kc"], kw["Kf"], tb.kind, tb.Ts
    controller = _controller(controller)
    names = ("A", "B", "C") if form == "continuous" else ("F", "G", "H")
    F = _square(names[0], F)
    n = F.shape[0]
    G = _input_matrix(names[1], G, n)
    H = _output_matrix(names[2], H, n)
    m, p = G.shape[1], H.shape[0]
    Kc = _control_gain_matrix("Kc", Kc, m, n)
    Kf = _filter_gain_matrix("Kf", Kf, n, p)
    I = np.eye(n)
    if form == "continuous":
        if controller != "filter":
            raise InvalidParameterError(
                "the continuous formulation has a single observer; controller must be 'filter'"
            )
        return StateSpace(F + G @ Kc - Kf @ H, Kf, -Kc)  # eq. (31), signs from the recursion
    if form == "shift":
        if controller == "filter":
            M = (I - Kf @ H) @ (F + G @ Kc)  # eq. (7) with (11)
            return DiscreteStateSpace(M, M @ Kf, -Kc, -Kc @ Kf, Ts=Ts, form="shift")
        Kp = F @ Kf  # eq. (4)
        return DiscreteStateSpace(F + G @ Kc - Kp @ H, Kp, -Kc, Ts=Ts, form="shift")  # (3)+(16)
    # delta
    if controller == "filter":
        Fc = F + G @ Kc
        Md = Fc - Kf @ H @ (I + Ts * Fc)  # eq. (21)-(23) with (20)
        return DiscreteStateSpace(
            Md, (I + Ts * Md) @ Kf, -Kc, -Ts * Kc @ Kf, Ts=Ts, form="delta"
        )
    Kp = (I + Ts * F) @ Kf  # after (22): Kpδ = (I + Ts Fδ) Kfδ
    return DiscreteStateSpace(F + G @ Kc - Kp @ H, Kp, -Kc, Ts=Ts, form="delta")  # eq. (22)


def _mats(sys):
    if isinstance(sys, StateSpace):
        return sys.A, sys.B, sys.C, sys.D
    return sys.F, sys.G, sys.H, sys.D


def feedback_loop(plant: Union[StateSpace, DiscreteStateSpace],
                  comp: Union[StateSpace, DiscreteStateSpace]) -> Union[StateSpace, DiscreteStateSpace]:
    """Closed loop of ``plant`` and the compensator ``u = r - K y``.

    Parameters
    ----------
    plant : StateSpace or DiscreteStateSpace
        ``(n, m)`` inputs ``u``, outputs ``y`` (``p``).
    comp : StateSpace or DiscreteStateSpace
        ``K`` with ``p`` inputs and ``m`` outputs, of the same time base (a
        discrete ``comp`` is converted to the plant's form).

    Either may also be a python-control or scipy.signal system, converted by
    :func:`lqgltr.interop.as_model` (continuous, or shift form with ``Ts = dt``).

    Returns
    -------
    StateSpace or DiscreteStateSpace
        ``r → y`` with state ``(x, ξ)``; its :meth:`~StateSpace.poles` are the
        closed-loop poles of the interconnection (in the plant's variable),
        :meth:`~StateSpace.is_stable` tells internal stability.

    Raises
    ------
    InvalidParameterError
        Time bases or sampling periods differ.
    ShapeError
        Dimensions do not fit.
    SingularMatrixError
        ``I + D_K D`` is singular (ill-posed algebraic loop).
    """
    from .interop import as_model

    plant, comp = as_model(plant), as_model(comp)  # python-control / scipy.signal systems, converted once
    if isinstance(plant, StateSpace) != isinstance(comp, StateSpace) or not isinstance(
        plant, (StateSpace, DiscreteStateSpace)
    ) or not isinstance(comp, (StateSpace, DiscreteStateSpace)):
        raise InvalidParameterError(
            "plant and compensator must both be StateSpace or both DiscreteStateSpace (continuous or discrete "
            f"python-control / scipy.signal systems are converted), got {type(plant).__name__} and "
            f"{type(comp).__name__}"
        )
    if isinstance(plant, DiscreteStateSpace) and isinstance(comp, DiscreteStateSpace):  # both, as checked above
        if not math.isclose(plant.Ts, comp.Ts, rel_tol=1e-12):
            raise InvalidParameterError(
                f"sampling periods differ: plant Ts={plant.Ts}, compensator Ts={comp.Ts}"
            )
        comp = comp.to_form(plant.form)
    F, G, H, Dp = _mats(plant)
    Ak, Bk, Ck, Dk = _mats(comp)
    m, p = G.shape[1], H.shape[0]
    if Bk.shape[1] != p or Ck.shape[0] != m:
        raise ShapeError(
            f"compensator must map the plant's {p} output(s) to its {m} input(s), got "
            f"{Bk.shape[1]} input(s) and {Ck.shape[0]} output(s)"
        )
    Iu = np.eye(m) + Dk @ Dp
    try:
        E = np.linalg.inv(Iu)
    except np.linalg.LinAlgError:
        raise SingularMatrixError("I + D_K D is singular: the feedback loop is ill-posed") from None
    # u = E (r - Ck ξ - Dk H x), y = H x + Dp u
    Acl = np.block(
        [
            [F - G @ E @ Dk @ H, -G @ E @ Ck],
            [Bk @ (H - Dp @ E @ Dk @ H), Ak - Bk @ Dp @ E @ Ck],
        ]
    )
    Bcl = np.vstack([G @ E, Bk @ Dp @ E])
    Ccl = np.hstack([H - Dp @ E @ Dk @ H, -Dp @ E @ Ck])
    Dcl = Dp @ E
    if isinstance(plant, StateSpace):
        return StateSpace(Acl, Bcl, Ccl, Dcl)
    return DiscreteStateSpace(Acl, Bcl, Ccl, Dcl, Ts=plant.Ts, form=plant.form)
