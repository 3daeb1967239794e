"""The time base of a model or a design: shift ``z``, delta ``γ`` or continuous ``s``.

One small value type instead of a ``form`` string passed beside a ``Ts``: every model
object carries its :class:`TimeBase` (``sys.timebase``), and the functions that need a
form read it from the model (``docs/conventions.md``, "Time bases").

* ``TimeBase.shift(Ts)`` — ``x[t+1] = F x[t] + …``, variable ``z``, stability region
  ``|z| < 1`` (eqs (1)-(2));
* ``TimeBase.delta(Ts)`` — ``δx[t] = Fδ x[t] + …`` with ``δ = (q - 1)/Ts``, variable
  ``γ = (z - 1)/Ts``, stability region ``|1 + Ts γ| < 1`` (eq. (18));
* ``TimeBase.continuous()`` — ``ẋ = A x + …``, variable ``s``, stability region
  ``Re s < 0`` (eq. (30)).  A continuous *design* that runs at a sampling rate (the
  adaptive loop's continuous formulation) carries that rate: ``TimeBase.continuous(Ts)``.

The Rust core reads the same value (its ``kind`` and ``Ts`` attributes), so a
``TimeBase`` can be passed wherever a ``form`` string is accepted.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Optional, Union

import numpy as np
import numpy.typing as npt

from ._validate import _positive_scalar, _real
from .errors import InvalidParameterError

__all__ = ["TimeBase", "FORMS"]

#: The three formulations, in the order the paper introduces them (sections 3-5).
FORMS = ("shift", "delta", "continuous")


@dataclass(frozen=True)
class TimeBase:
    """Shift, delta or continuous time, with the sampling period where there is one.

    Parameters
    ----------
    kind : {"shift", "delta", "continuous"}
    Ts : float, optional
        Sampling period ``> 0``.  Required for ``"delta"``; optional for ``"shift"``
        (a shift-form model may leave it unspecified) and for ``"continuous"`` (the
        rate at which a continuous design is run).

    Raises
    ------
    InvalidParameterError, NonFiniteError
        Unknown ``kind``, a delta time base without ``Ts``, ``Ts`` not a real ``> 0``.

    Examples
    --------
    >>> TimeBase.delta(0.5)
    TimeBase(kind='delta', Ts=0.5)
    >>> TimeBase.parse("shift", 0.2) == TimeBase.shift(0.2)
    True
    """

    kind: str
    Ts: Optional[float] = None

    def __post_init__(self) -> None:
        if not isinstance(self.kind, str) or self.kind not in FORMS:
            raise InvalidParameterError(f"form must be one of {FORMS}, got {self.kind!r}")
        if self.Ts is None:
            if self.kind == "delta":
                raise InvalidParameterError("the delta form needs the sampling period Ts")
        else:
            object.__setattr__(self, "Ts", _positive_scalar("Ts", self.Ts))

    # constructors --------------------------------------------------------------
    @classmethod
    def shift(cls, Ts: Optional[float] = None) -> TimeBase:
        """The shift operator ``z`` (section 3)."""
        return cls("shift", Ts)

    @classmethod
    def delta(cls, Ts: float) -> TimeBase:
        """The delta operator ``γ = (z - 1)/Ts`` (section 4)."""
        return cls("delta", Ts)

    @classmethod
    def continuous(cls, Ts: Optional[float] = None) -> TimeBase:
        """Continuous time ``s`` (section 5); ``Ts`` is the rate a design runs at, if any."""
        return cls("continuous", Ts)

    @classmethod
    def parse(cls, form: Union[str, TimeBase], Ts: Optional[float] = None, *,
              allowed: tuple = FORMS) -> TimeBase:
        """The time base named by ``form`` (a string or a :class:`TimeBase`) and ``Ts``.

        This is the adapter for the ``form=..., Ts=...`` spelling of the API.

        Raises
        ------
        InvalidParameterError
            ``form`` not one of ``allowed``, or a :class:`TimeBase` whose ``Ts``
            contradicts the ``Ts`` given beside it.
        """
        if isinstance(form, TimeBase):
            tb = form
            if Ts is not None:
                Ts = _positive_scalar("Ts", Ts)
                if tb.Ts is None:
                    tb = cls(tb.kind, Ts)
                elif tb.Ts != Ts:
                    raise InvalidParameterError(
                        f"Ts = {Ts} contradicts the time base's Ts = {tb.Ts}"
                    )
        else:
            if not isinstance(form, str) or form not in allowed:
                raise InvalidParameterError(f"form must be one of {allowed}, got {form!r}")
            tb = cls(form, Ts)
        if tb.kind not in allowed:
            raise InvalidParameterError(f"form must be one of {allowed}, got {tb.kind!r}")
        return tb

    # queries --------------------------------------------------------------------
    @property
    def is_discrete(self) -> bool:
        """``True`` for shift and delta."""
        return self.kind != "continuous"

    def need_Ts(self, what: str) -> float:
        """``Ts``, or a typed error saying that ``what`` needs it."""
        if self.Ts is None:
            raise InvalidParameterError(f"{what} needs the sampling period Ts")
        return self.Ts

    def inside(self, lam: npt.ArrayLike, tol: float = 0.0) -> np.ndarray:
        """Is each of ``lam`` (values of ``z``, ``γ`` or ``s``) inside the stability
        region by at least ``tol``?  ``|z| < 1 - tol``, ``|1 + Ts γ| < 1 - tol``,
        ``Re s < -tol``."""
        lam = np.asarray(lam, dtype=complex)
        if self.kind == "shift":
            return np.abs(lam) < 1.0 - tol
        if self.kind == "delta":
            return np.abs(1.0 + self.Ts * lam) < 1.0 - tol
        return np.real(lam) < -tol

    def points(self, omega: npt.ArrayLike) -> np.ndarray:
        """The variable at angular frequencies ``omega`` (rad/s): ``z = exp(jωTs)``,
        ``γ = (exp(jωTs) - 1)/Ts`` or ``s = jω``."""
        omega = np.asarray(omega, dtype=float)
        if self.kind == "continuous":
            return 1j * omega
        Ts = self.need_Ts("a discrete frequency response")
        if self.kind == "shift":
            return np.exp(1j * omega * Ts)
        # γ = (z - 1)/Ts, written with expm1 to keep accuracy at small ωTs
        return np.expm1(1j * omega * Ts) / Ts

    def __str__(self) -> str:
        return self.kind


def _resolve_ts(Ts: Optional[float], form: Any, plant_ts: Optional[float]) -> Optional[float]:
    """The sampling period of the run: ``Ts``, the time base's, or the plant's, which
    must agree (converted only; the core checks ``Ts > 0``)."""
    tb_ts = getattr(form, "Ts", None) if isinstance(form, TimeBase) else None
    candidates = [("Ts", None if Ts is None else _real("Ts", Ts)), ("the time base's Ts", tb_ts)]
    given = [(what, v) for what, v in candidates if v is not None]
    if not given:
        if plant_ts is None:
            raise InvalidParameterError("Ts is required: the plant does not carry a sampling period")
        return _real("plant Ts", plant_ts)
    what, ts = given[0]
    if not (np.isfinite(ts) and ts > 0):  # before any comparison: "must be > 0", not "differs"
        raise InvalidParameterError(f"{what} must be a finite number > 0, got {ts}")
    for other, v in given[1:]:
        if v != ts:
            raise InvalidParameterError(f"{what} = {ts} contradicts {other} = {v}")
    if plant_ts is not None and not np.isclose(ts, float(plant_ts), rtol=1e-12, atol=0):
        raise InvalidParameterError(
            f"Ts = {ts} differs from the plant's sampling period {plant_ts}; discretise the plant at Ts"
        )
    return ts
