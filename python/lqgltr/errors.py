"""The package's exception hierarchy.

Bad input raises a :class:`ValueError` subclass; a linear-algebra failure (no
stabilising Riccati solution, a singular ``HG`` for the cheap-control gain, an
iteration that does not converge) raises a :class:`numpy.linalg.LinAlgError`
subclass.  Every class derives from :class:`LqgltrError` as well, so
``except lqgltr.LqgltrError`` catches anything the package raises on purpose.
"""

from __future__ import annotations

from typing import Any, Optional

import numpy as np

__all__ = [
    "LqgltrError",
    "InputError",
    "ShapeError",
    "NonFiniteError",
    "InvalidParameterError",
    "RiccatiError",
    "NoStabilizingSolutionError",
    "ConvergenceError",
    "SingularMatrixError",
    "DivergenceError",
    "ModelConventionWarning",
    "NonMinimumPhaseWarning",
    "SweepSpecError",
    "SweepMismatchError",
    "SweepIncompleteError",
]


class LqgltrError(Exception):
    """Base class of every exception raised on purpose by :mod:`lqgltr`."""


class InputError(LqgltrError, ValueError):
    """An argument is not acceptable (base of the input errors)."""


class ShapeError(InputError):
    """An argument has the wrong shape, or shapes do not fit together."""


class NonFiniteError(InputError):
    """An argument contains NaN or infinity."""


class InvalidParameterError(InputError):
    """An argument is outside its domain (``Ts <= 0``, ``R`` not positive definite, ...)."""


class RiccatiError(LqgltrError, np.linalg.LinAlgError):
    """A Riccati equation could not be solved (base class)."""


class NoStabilizingSolutionError(RiccatiError):
    """The Riccati equation has no stabilising solution."""


class ConvergenceError(RiccatiError):
    """An iteration did not converge within its budget."""


class SingularMatrixError(LqgltrError, np.linalg.LinAlgError):
    """A matrix that has to be inverted is singular, e.g. ``det(HG) = 0`` in eq. (12)."""


class ModelConventionWarning(UserWarning):
    """An argument looks as if it followed another package's convention: ``ARMAX(a, b)``
    with ``a[0] == 1`` and an unstable result, which is what the full polynomial
    ``(1, a1, …)`` of MATLAB's ``idpoly`` or python-control's ``tf`` gives when it is
    passed where ``(a1, …, a_na)`` is meant (use :meth:`lqgltr.ARMAX.from_polynomials`)."""


class NonMinimumPhaseWarning(UserWarning):
    """The model has a zero outside the stability region: perfect loop transfer recovery
    is impossible, and the cheap-control gain (12)/(24) cancels that zero (the loop is then
    internally unstable)."""


class DivergenceError(LqgltrError, FloatingPointError):
    """A simulated closed loop diverged (``|y|`` or ``|u|`` beyond 1e100): the run was stopped.

    Attributes
    ----------
    t : int
        The 1-based sample at which ``|y|`` left the bound.
    result : lqgltr.SimulationResult or None
        The run up to the sample before (trajectories if they were recorded; the
        statistics cover those samples only).
    """

    def __init__(self, message: str, t: Optional[int] = None, result: Any = None) -> None:
        super().__init__(message)
        self.t = t
        self.result = result

    def __reduce__(self) -> tuple:  # pickle the attributes too, not only the message
        return (type(self), (str(self), self.t, self.result))

    @classmethod
    def of_run(cls, t: int, N: int, result: Any) -> DivergenceError:
        """The error of a run (single- or multi-channel) that diverged at sample ``t`` of
        ``N``; ``result`` is its dataclass result up to ``t - 1``. Statistics of samples
        that never came (a window not reached, no sample at all) become ``+inf`` — the
        diverged runs' value in Monte Carlo — never NaN."""
        import dataclasses

        def inf_if_nonfinite(v: Any) -> Any:
            if np.ndim(v) == 0:
                return float(v) if np.isfinite(v) else float("inf")
            v = np.array(v, dtype=float)
            v[~np.isfinite(v)] = np.inf
            return v

        result = dataclasses.replace(result, **{k: inf_if_nonfinite(getattr(result, k)) for k in ("var", "ms", "ms_u")})
        return cls(
            f"the closed loop diverged: |y| or |u| exceeded 1e100 at sample t = {t} of {N} "
            f"(safeguards so far: {result.safeguards}); the run up to t - 1 is in .result "
            f"(var, ms, ms_u = +inf where no sample of the window, or none at all, was reached)",
            t=t, result=result)


class SweepSpecError(InvalidParameterError):
    """A study given to :func:`lqgltr.sweep` is not acceptable; raised before any run.

    Attributes
    ----------
    index : int or None
        0-based index of the offending grid point in the study's row order, or None
        when the error is not about one point (an empty axis, bad seeds, ...).
    point : dict or None
        That grid point's keywords (with ``"plant"`` for a study of several plants).
    """

    def __init__(self, message: str, index: Optional[int] = None, point: Optional[dict] = None) -> None:
        super().__init__(message)
        self.index = index
        self.point = point

    def __reduce__(self) -> tuple:
        return (type(self), (str(self), self.index, self.point))


class SweepMismatchError(InputError):
    """An output directory of :func:`lqgltr.sweep` holds another study (different grid,
    fixed keywords, seeds, plants, chunk size or lqgltr version), or a cluster worker
    runs another lqgltr version: resuming would mix results that do not belong together."""


class SweepIncompleteError(InputError):
    """:func:`lqgltr.load_sweep` found a directory whose sweep has not finished (rerun the
    same sweep to complete it, or pass ``partial=True``)."""


class SweepCorruptError(SweepMismatchError):
    """A file of a :func:`lqgltr.sweep` directory fails verification: a part whose
    manifest (chunk identity, row count, schema, content checksum) does not match it or
    the study, an unreadable part, or a damaged ``spec.json``.

    Attributes
    ----------
    path : str or None
        The file.
    """

    def __init__(self, message: str, path: Optional[str] = None) -> None:
        super().__init__(message)
        self.path = path

    def __reduce__(self) -> tuple:
        return (type(self), (str(self), self.path))


class SweepLockedError(InputError):
    """Another process is writing into the :func:`lqgltr.sweep` directory (its lock file
    ``.lock`` names a live process); one writer at a time."""


class SweepRepairWarning(UserWarning):
    """A resumed :func:`lqgltr.sweep` found damaged parts and runs their chunks again, or
    :func:`lqgltr.load_sweep` with ``partial=True`` skipped damaged parts; the message
    names them."""
