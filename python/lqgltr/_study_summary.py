"""Summaries of a study's table: :func:`summarize`, the median, IQR, quantiles and share
of diverged runs per grid point (diverged runs as ``+inf``, as in
:attr:`lqgltr.MonteCarloResult.var_median`)."""

from __future__ import annotations

import numbers
from typing import TYPE_CHECKING, Iterable, Optional, Sequence, Union

import numpy as np

from ._study_store import _pd
from .errors import InvalidParameterError

if TYPE_CHECKING:  # pandas is imported on first use: `import lqgltr` stays light
    import pandas as pd

__all__ = ["summarize"]

#: Columns of a study with telemetry or switch measures that are NaN where a run has no
#: value.
_OPTIONAL = ("min_disk_margin", "share_below_margin", "peak_after_switch", "recovery_time", "b1_error")


def _quantiles(x: np.ndarray, qs: Sequence[float]) -> np.ndarray:
    """Linear-interpolation quantiles where diverged runs count as +inf (between two
    infinite order statistics the quantile is +inf, not NaN)."""
    if x.size == 0:
        return np.full(len(qs), np.nan)
    with np.errstate(invalid="ignore"):  # inf - inf between two diverged runs
        v = np.quantile(x, qs)
    return np.where(np.isnan(v) & np.isinf(x).any(), np.inf, v)


def summarize(
    df: pd.DataFrame,
    by: Optional[Union[str, Sequence[str]]] = None,
    quantiles: Sequence[float] = (0.1, 0.9),
    value: str = "var",
) -> pd.DataFrame:
    """Median, IQR, quantiles and share diverged of ``value`` per grid point.

    Parameters
    ----------
    df : pandas.DataFrame
        A table from :func:`sweep` or :func:`load_sweep`.
    by : str or list of str, optional
        Columns to group by; default the grid columns (every column before ``seed``).
    quantiles : sequence of float
        Quantiles in ``[0, 1]`` reported besides the quartiles, as columns ``q10`` etc.
    value : str
        The column summarised: ``"var"`` (default), ``"ms"`` or ``"ms_u"``; in a study
        with telemetry also ``"min_disk_margin"`` or ``"share_below_margin"``, whose
        quantiles leave out the runs without a value (NaN: a point without telemetry, or
        no design after the warm-up; ``n`` still counts every run, and a group with no
        value has NaN statistics). A diverged run has the margins of its rows up to the
        divergence. In a study with switch measures also ``"peak_after_switch"``,
        ``"recovery_time"`` or ``"b1_error"``, NaN at the points without them; a run
        that never recovered, and every measure of a diverged run, enter as ``+inf``.

    Returns
    -------
    pandas.DataFrame
        One row per group, in the order of first appearance, with the ``by`` columns,
        ``n`` (runs), ``diverged`` (share of diverged runs), ``median``, ``q25``, ``q75``,
        ``iqr`` and one column per extra quantile. Diverged runs enter as ``+inf``, as in
        :attr:`lqgltr.MonteCarloResult.var_median`, so a median is ``+inf`` when more than
        half the runs diverged.

    Raises
    ------
    lqgltr.InvalidParameterError
        ``df`` not a DataFrame, unknown columns, no ``diverged`` column, NaN in ``value``
        (a sweep's table has none), ``quantiles`` not a sequence of numbers in ``[0, 1]``.
    """
    pd = _pd()
    if not isinstance(df, pd.DataFrame):
        raise InvalidParameterError(f"df must be a pandas.DataFrame from sweep or load_sweep, got {type(df).__name__}")
    if not isinstance(value, str) or value not in df.columns:
        raise InvalidParameterError(f"value {value!r} is not a column of the table")
    if "diverged" not in df.columns:
        raise InvalidParameterError("the table has no 'diverged' column: not a table from sweep or load_sweep")
    x_all = pd.to_numeric(df[value], errors="coerce").to_numpy(dtype=np.float64, na_value=np.nan)
    optional = value in _OPTIONAL
    if np.isnan(x_all).any() and not optional:
        raise InvalidParameterError(
            f"{value} holds NaN or non-numbers in {int(np.isnan(x_all).sum())} row(s): a sweep's table has none "
            "(a diverged run is +inf); the table is damaged or not from sweep")
    if isinstance(quantiles, (str, bytes, numbers.Number)) or not isinstance(quantiles, Iterable):
        raise InvalidParameterError(f"quantiles must be a sequence of numbers in [0, 1], got {quantiles!r}")
    if by is None:
        cols = list(df.columns)
        by = cols[: cols.index("seed")] if "seed" in cols else []
    elif isinstance(by, str):
        by = [by]
    by = list(by)
    missing = [b for b in by if b not in df.columns]
    if missing:
        raise InvalidParameterError(f"by: {missing} are not columns of the table")
    if not all(isinstance(b, str) for b in by):
        raise InvalidParameterError(f"by must name columns (str), got {by!r}")
    qs = []
    for q in quantiles:
        try:
            ok = not isinstance(q, bool) and isinstance(q, numbers.Real) and 0 <= float(q) <= 1
        except OverflowError:
            ok = False
        if not ok:
            raise InvalidParameterError(f"quantiles must be numbers in [0, 1], got {q!r}")
        qs.append(float(q))
    names = [f"q{100 * q:g}" for q in qs]
    allq = [0.5, 0.25, 0.75] + qs
    rows = []
    groups = df.groupby(by, sort=False, dropna=False) if by else [((), df)]
    for key, g in groups:
        key = key if isinstance(key, tuple) else (key,)
        x = pd.to_numeric(g[value], errors="coerce").to_numpy(dtype=np.float64, na_value=np.nan)
        v = _quantiles(x[~np.isnan(x)] if optional else x, allq)
        row = dict(zip(by, key))
        row.update(n=len(g), diverged=float(g["diverged"].mean()) if "diverged" in g and len(g) else np.nan,
                   median=v[0], q25=v[1], q75=v[2],
                   iqr=np.nan if np.isnan(v[1]) else v[2] - v[1] if np.isfinite(v[1]) else np.inf)
        row.update(zip(names, v[3:]))
        rows.append(row)
    res = pd.DataFrame(rows, columns=by + ["n", "diverged", "median", "q25", "q75", "iqr"] + names)
    for b in by:  # keep the grid columns' types
        res[b] = res[b].astype(df[b].dtype)
    return res
