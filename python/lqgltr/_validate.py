"""Argument conversion shared by every public function (private).

One place turns the array_likes and numbers a user passes into float64 arrays and
Python scalars, and names the argument in the typed error when it cannot
(:mod:`lqgltr.errors`).  The numerical core (Rust) checks what the values mean
(finite, symmetric, definite, in range) once more only where Python does not.

Nothing here imports another module of the package except :mod:`lqgltr.errors`, so
every module can use it without an import cycle.
"""

from __future__ import annotations

import itertools
import math
import numbers
import operator
from collections.abc import Iterable, Sized
from numbers import Real
from typing import Any, Optional

import numpy as np

from .errors import InvalidParameterError, NonFiniteError, ShapeError

_U64 = 2**64

# Largest dense matrix (entries) an operation on a model may allocate: 2**27 float64
# entries = 1 GiB, a companion matrix of order 11 585.  Beyond it a typed error says
# so up front instead of a MemoryError (or an allocation of petabytes).
MAX_DENSE_ENTRIES = 2**27
# Longest 1-D coefficient array: 2**31 float64 = 16 GiB.
MAX_VECTOR_ENTRIES = 2**31


def _dense_guard(what: str, rows: int, cols: int) -> None:
    """Refuse an operation that would allocate a ``rows × cols`` float64 matrix larger
    than :data:`MAX_DENSE_ENTRIES` (checked with Python's unbounded integers)."""
    entries = int(rows) * int(cols)
    if entries > MAX_DENSE_ENTRIES:
        raise InvalidParameterError(
            f"{what} needs a {rows} x {cols} matrix ({entries * 8 / 2**30:.3g} GiB), beyond the "
            f"{MAX_DENSE_ENTRIES} entries (1 GiB) this package allocates for one model operation")


def _vector_guard(what: str, length: int) -> None:
    """Refuse a 1-D float64 array longer than :data:`MAX_VECTOR_ENTRIES`."""
    if int(length) > MAX_VECTOR_ENTRIES:
        raise InvalidParameterError(
            f"{what} would have {length} entries ({int(length) * 8 / 2**30:.3g} GiB), beyond the "
            f"{MAX_VECTOR_ENTRIES} this package allocates")



def _index(name: str, v: Any, maximum: int = _U64 - 1) -> int:
    """An integer for the core (``usize``/``u64``): ``operator.index`` semantics, so
    ``bool``, floats and strings are refused; negative or too large values cannot be
    represented."""
    if isinstance(v, (bool, np.bool_)):
        raise InvalidParameterError(f"{name} must be an integer, got a bool ({v!r})")
    try:
        i = operator.index(v)
    except TypeError:
        raise InvalidParameterError(f"{name} must be an integer, got {type(v).__name__} {v!r}") from None
    if not 0 <= i <= maximum:
        raise InvalidParameterError(f"{name} must be a non-negative integer below {maximum + 1}, got {i}")
    return i


def _real(name: str, v: Any) -> float:
    """A real number as ``float`` (``int``, ``float``, numpy scalars, 0-d arrays); bools,
    complex numbers, strings and ``None`` are refused. No range check."""
    if isinstance(v, np.ndarray) and v.ndim == 0:
        v = v.item()
    if isinstance(v, (bool, np.bool_)) or not isinstance(v, numbers.Real):
        raise InvalidParameterError(f"{name} must be a real number, got {type(v).__name__} {v!r}")
    try:
        return float(v)
    except (OverflowError, ValueError) as exc:
        raise InvalidParameterError(f"{name} cannot be represented as a float64: {exc}") from None


def _real_array(name: str, x: Any, ndim: Optional[int] = None) -> np.ndarray:
    """A float64 array (a copy) of real numeric ``x``: typed errors for ``None``, strings,
    ragged or complex input. NaN and infinity pass (the core refuses them where they
    matter, naming the argument). ``ndim``: the required number of dimensions."""
    if x is None:
        raise InvalidParameterError(f"{name} must be an array, got None")
    try:
        raw = np.asarray(x)
    except (TypeError, ValueError) as exc:  # ragged nested sequences
        raise ShapeError(f"{name} is not a rectangular array (ragged nested sequences?): {exc}") from None
    if raw.dtype == object:
        try:
            np.array(raw, dtype=np.float64)
        except OverflowError:
            raise InvalidParameterError(
                f"{name} has an entry that cannot be represented as a float64 (an integer "
                f"beyond 1.8e308)") from None
        except (TypeError, ValueError):
            pass
        raise ShapeError(f"{name} is ragged or not numeric (object array)")
    if np.iscomplexobj(raw):
        raise InvalidParameterError(f"{name} must be real, got a complex array")
    if raw.dtype.kind not in "biuf":
        raise InvalidParameterError(f"{name} must be numeric, got dtype {raw.dtype}")
    if ndim is not None and raw.ndim != ndim:
        raise ShapeError(f"{name} must be {ndim}-dimensional, got shape {raw.shape}")
    return np.array(raw, dtype=np.float64, copy=True, order="C")


def _as_float_array(name, x):
    """:func:`_real_array` (a float64 copy of real numeric input), refusing NaN and
    infinity as well: for the Python-side numerics that use the values themselves."""
    arr = _real_array(name, x)
    if not np.all(np.isfinite(arr)):
        bad = int(np.size(arr) - np.count_nonzero(np.isfinite(arr)))
        raise NonFiniteError(f"{name} contains {bad} non-finite value(s) (NaN or inf)")
    return arr


def _readonly(arr):
    arr.flags.writeable = False
    return arr


def _square(name, x):
    arr = _as_float_array(name, x)
    if arr.ndim != 2 or arr.shape[0] != arr.shape[1] or arr.shape[0] == 0:
        raise ShapeError(f"{name} must be a non-empty square matrix, got shape {arr.shape}")
    return arr


def _input_matrix(name, x, n):
    """(n, m) matrix; a 1-D array of length n is taken as a column."""
    arr = _as_float_array(name, x)
    if arr.ndim == 1:
        arr = arr.reshape(-1, 1)
    if arr.ndim != 2 or arr.shape[0] != n or arr.shape[1] == 0:
        raise ShapeError(
            f"{name} must have shape (n, m) = ({n}, m) with m >= 1 (the state matrix is "
            f"{n}x{n}), got shape {np.shape(x)}"
        )
    return arr


def _output_matrix(name, x, n):
    """(p, n) matrix; a 1-D array of length n is taken as a row."""
    arr = _as_float_array(name, x)
    if arr.ndim == 1:
        arr = arr.reshape(1, -1)
    if arr.ndim != 2 or arr.shape[1] != n or arr.shape[0] == 0:
        raise ShapeError(
            f"{name} must have shape (p, n) = (p, {n}) with p >= 1 (the state matrix is "
            f"{n}x{n}), got shape {np.shape(x)}"
        )
    return arr


def _feedthrough(name, x, p, m):
    if x is None:
        return np.zeros((p, m))
    arr = _as_float_array(name, x)
    if arr.ndim == 0 and p == 1 and m == 1:
        arr = arr.reshape(1, 1)
    if arr.shape != (p, m):
        raise ShapeError(f"{name} must have shape (p, m) = ({p}, {m}), got shape {arr.shape}")
    return arr


def _gain(name, x, n, p):
    if x is None:
        return None
    arr = _as_float_array(name, x)
    if arr.ndim == 1:
        arr = arr.reshape(-1, 1)
    if arr.shape != (n, p):
        raise ShapeError(
            f"{name} (innovation gain) must have shape (n, p) = ({n}, {p}), got shape "
            f"{np.shape(x)}"
        )
    return arr


def _scalar_item(x):
    if isinstance(x, np.ndarray) and x.ndim == 0:
        return x.item()
    return x


def _real_scalar(name, x):
    """A finite real Python float (bools, strings, complex and None rejected)."""
    v = _real(name, x)
    if not math.isfinite(v):
        raise NonFiniteError(f"{name} must be finite, got {v}")
    return v


def _positive_scalar(name, x):
    """A finite real ``> 0``."""
    v = _real_scalar(name, x)
    if v <= 0.0:
        raise InvalidParameterError(f"{name} must be > 0, got {v}")
    return v


def _nonneg_scalar(name, x):
    """A finite real ``>= 0``."""
    v = _real_scalar(name, x)
    if v < 0.0:
        raise InvalidParameterError(f"{name} must be >= 0, got {v}")
    return v


def _vector(name, x, *, allow_empty=True):
    arr = _as_float_array(name, x)
    if arr.ndim == 0:
        arr = arr.reshape(1)
    if arr.ndim != 1:
        raise ShapeError(f"{name} must be a 1-D coefficient sequence, got shape {arr.shape}")
    if not allow_empty and arr.size == 0:
        raise ShapeError(f"{name} must not be empty")
    return arr


def _omega(omega):
    w = _as_float_array("omega", omega)
    if w.ndim == 0:
        w = w.reshape(1)
    if w.ndim != 1:
        raise ShapeError(f"omega must be a scalar or a 1-D array, got shape {w.shape}")
    return w


def _finite_result(name, arr, why):
    """Return ``arr`` if every entry is finite, else raise :class:`NonFiniteError`.

    For results computed from finite, validated input that overflow float64
    (or become 0/0): ``why`` says which input makes them unrepresentable.
    """
    arr = np.asarray(arr)
    if not np.all(np.isfinite(arr)):
        raise NonFiniteError(f"{name} overflows float64 (not finite): {why}")
    return arr


def _order(name, v, *, minimum=0, maximum=1000):
    """An integer order ``minimum <= v <= maximum`` (bools and floats rejected)."""
    v = _scalar_item(v)
    if isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, np.integer)):
        raise InvalidParameterError(f"{name} must be an integer, got {v!r}")
    v = int(v)
    if v < minimum:
        raise InvalidParameterError(f"{name} must be >= {minimum}, got {v}")
    if v > maximum:
        raise InvalidParameterError(f"{name} must be <= {maximum}, got {v}")
    return v


def _tol(tol):
    if isinstance(tol, (bool, np.bool_)) or not isinstance(tol, (Real, np.floating, np.integer)):
        raise InvalidParameterError(f"tol must be a real number, got {tol!r}")
    t = float(tol)
    if not math.isfinite(t) or t < 0.0:
        raise InvalidParameterError(f"tol must be finite and >= 0, got {t}")
    return t


def _as_matrix(x, name, *, vector_as="column"):
    """float64 2-D copy of ``x``; scalars become 1×1, 1-D arrays a column or row
    (``vector_as="column"`` / ``"row"``; ``None`` refuses 1-D input)."""
    arr = _as_float_array(name, x)
    if arr.ndim == 0:
        arr = arr.reshape(1, 1)
    elif arr.ndim == 1:
        if vector_as == "column":
            arr = arr.reshape(-1, 1)
        elif vector_as == "row":
            arr = arr.reshape(1, -1)
        else:
            raise ShapeError(f"{name} must be 2-D (or a scalar), got shape {arr.shape}")
    elif arr.ndim != 2:
        raise ShapeError(f"{name} must be 2-D, got {arr.ndim}-D with shape {arr.shape}")
    return np.ascontiguousarray(arr)


def _window(window: Optional[tuple[int, int]], N: int) -> tuple[int, int]:
    """The variance window of a run: ``(N//3 + 1, N)`` by default, or a pair of indices
    (converted only; the core checks ``1 <= start <= end <= N``)."""
    if window is None:
        return (N // 3 + 1, N)
    if not isinstance(window, (tuple, list)) or len(window) != 2:
        raise InvalidParameterError(f"window must be a pair (start, end) of integer sample indices, got {window!r}")
    return (_index("window[0]", window[0]), _index("window[1]", window[1]))


#: The most seeds one ``monte_carlo`` call runs (16.8 million: about ten minutes of
#: 300-sample runs on two cores); ``lqgltr.sweep`` runs larger studies in chunks.
_MAX_SEEDS = 2**24


def _evaluated(name: str, f: Any, N: int) -> list:
    """The values of a set point or load given as a function of the 1-based sample index,
    ``f(1) … f(N)``; an exception in the user's function is an ``InvalidParameterError``
    that names the argument."""
    try:
        return [f(t) for t in range(1, N + 1)]
    except Exception as exc:  # the user's function: say which argument it was
        raise InvalidParameterError(f"{name}(t) raised {type(exc).__name__}: {exc}") from exc


def _range_len(r: range) -> int:
    """``len(r)`` without its ``sys.maxsize`` limit (``len(range(2**64))`` overflows)."""
    return max(0, (r.stop - r.start + r.step - (1 if r.step > 0 else -1)) // r.step)


def _seed_count(seeds: Any, maximum: int, error: type[Exception] = InvalidParameterError) -> Any:
    """``seeds`` as :func:`lqgltr.monte_carlo` and :func:`lqgltr.sweep` both read a count:
    an integer ``n`` (not a bool) is ``range(n)``, ``1 <= n <= maximum`` (else ``error``);
    anything else is returned as it is."""
    if isinstance(seeds, numbers.Integral) and not isinstance(seeds, (bool, np.bool_)):
        count = int(seeds)
        if not 1 <= count <= maximum:
            raise error(f"seeds (a count) must be between 1 and {maximum}, got {count}")
        return range(count)
    return seeds


def _seed_values(seeds: Any, maximum: int = _MAX_SEEDS) -> list:
    """The seeds of a Monte Carlo call as a list of ints: a count ``n`` is ``range(n)``
    (:func:`_seed_count`), a range or a sized collection is counted before anything is
    built, any other iterable read to at most ``maximum + 1``."""
    seeds = _seed_count(seeds, maximum)
    if isinstance(seeds, (str, bytes)) or not isinstance(seeds, Iterable):
        raise InvalidParameterError(f"seeds must be a count or an iterable of non-negative integers, got {seeds!r}")
    if isinstance(seeds, range):  # len() overflows past 2**63
        count = _range_len(seeds)
    else:
        try:
            count = len(seeds) if isinstance(seeds, Sized) else 0
        except OverflowError:  # a __len__ beyond sys.maxsize
            count = maximum + 1
    if count > maximum:
        raise InvalidParameterError(f"seeds has {count} seeds, more than one monte_carlo call runs ({maximum}); "
                                    "split the seeds, or use lqgltr.sweep")
    out = [_index("seeds[i]", s) for s in itertools.islice(seeds, maximum + 1)]
    if len(out) > maximum:
        raise InvalidParameterError(f"seeds has more than {maximum} seeds, more than one monte_carlo call runs")
    return out


class _Required:
    """The default of a required argument of a model constructor (``ARMAX(a, b)``,
    ``StateSpace(A, B, C)``): given a default only so that a python-control or
    scipy.signal system passed alone reaches the constructor, which names the conversion
    to use, instead of Python's "missing argument". :func:`_required_in_signature` takes
    the default out of the signature that ``help`` and the reference pages show."""

    def __repr__(self) -> str:
        return "<required>"


REQUIRED: Any = _Required()


def _check_given(fname: str, **args: Any) -> None:
    """``TypeError`` as Python raises it for a required argument left at :data:`REQUIRED`."""
    for name, v in args.items():
        if v is REQUIRED:
            raise TypeError(f"{fname}() missing required argument {name!r}")


def _required_in_signature(func: Any, *names: str) -> None:
    """Show the arguments ``names`` of ``func`` without their :data:`REQUIRED` default."""
    import inspect

    sig = inspect.signature(func)
    params = [p.replace(default=inspect.Parameter.empty) if p.name in names else p for p in sig.parameters.values()]
    func.__signature__ = sig.replace(parameters=params)
