"""Input checks shared by every face (estimator, transformer, pandas, CLI).

Each check either returns a clean float64 array or raises ``ValueError`` (or
``TypeError`` for a wrong type of argument) whose message names the argument
and the problem.  Nothing here imports scikit-learn or pandas.
"""

from __future__ import annotations

import datetime as dt
import numbers
from typing import Any

import numpy as np
from numpy.typing import NDArray

# Parameter checks live in _params, time units in _units; these three are re-exported
# until batch.py, frames.py and transformer.py import them from there (issue 25).
from ._params import NAN_POLICIES as NAN_POLICIES
from ._params import check_choice as check_choice
from ._units import DEFAULT_TIME_UNIT as DEFAULT_TIME_UNIT
from ._units import time_step

FloatArray = NDArray[np.float64]

MASKED_AS_NAN = ("y", "df", "d2f")
"""Arguments whose masked entries are missing samples (NaN, so ``nan_policy`` applies)."""


def _to_float_array(values: Any, name: str) -> FloatArray:
    if values is None:
        raise ValueError(f"{name} is None: requires y to be passed, but the target y is None")
    if hasattr(values, "tocsr") or hasattr(values, "toarray"):
        raise TypeError(
            f"Sparse data was passed for {name}, but dense data is required; use .toarray()"
        )
    if isinstance(values, np.ma.MaskedArray):
        return _masked_to_float(values, name)
    if hasattr(values, "to_numpy") and not isinstance(values, np.ndarray):
        values = values.to_numpy()
    arr = np.asarray(values)
    if arr.dtype == object or arr.dtype.kind in "USVMmb":
        if arr.dtype.kind == "b":
            return arr.astype(np.float64)
        try:
            arr = arr.astype(np.float64)
        except (TypeError, ValueError):
            raise ValueError(f"{name} must be numeric; it holds non-numeric values") from None
    if arr.dtype.kind == "c":
        raise ValueError(f"Complex data not supported: {name} must be real")
    out = np.asarray(arr, dtype=np.float64)
    if arr.dtype.kind in "iu" and name not in MASKED_AS_NAN:
        check_int_precision(arr, out, name)
    return out


def _masked_to_float(values: np.ma.MaskedArray, name: str) -> FloatArray:
    """A masked array: masked samples become NaN; masked positions are refused."""
    mask = np.ma.getmaskarray(values)
    data = _to_float_array(np.ma.getdata(values), name)
    if not mask.any():
        return data
    if name not in MASKED_AS_NAN:
        first = int(np.argwhere(mask)[0][0])
        raise ValueError(
            f"{name} is a masked array with {int(mask.sum())} masked entries (first at row "
            f"{first}); positions cannot be missing: drop those rows (e.g. {name}[~mask])"
        )
    out = np.array(data, dtype=np.float64, copy=True)
    out[mask] = np.nan
    return out


def _offset_hint(name: str) -> str:
    return f", e.g. {name} - {name}.min()" if name.isidentifier() else " (e.g. the smallest value)"


def check_int_precision(ints: NDArray[Any], floats: FloatArray, name: str) -> None:
    """Refuse integer positions that collapse to fewer distinct values in float64.

    Only integers beyond ``2**53`` can collapse; below that the check is one
    reduction.

    Examples
    --------
    >>> check_int_precision(np.arange(3), np.arange(3.0), "x")
    >>> big = 2**62 + np.arange(3)
    >>> check_int_precision(big, big.astype(float), "x")
    Traceback (most recent call last):
    ...
    ValueError: float64 loses the precision of x: its 3 distinct integers become 1 distinct \
float64 values (integers beyond 2**53 = 9.0e+15 are rounded); subtract an offset first, \
e.g. x - x.min()
    """
    if ints.size == 0 or float(np.max(np.abs(floats))) <= 2.0**53:
        return
    exact, rounded = len(np.unique(ints)), len(np.unique(floats))
    if rounded < exact:
        raise ValueError(
            f"float64 loses the precision of {name}: its {exact} distinct integers become "
            f"{rounded} distinct float64 values (integers beyond 2**53 = {2.0**53:.1e} are "
            f"rounded); subtract an offset first{_offset_hint(name)}"
        )


def _periods_as_times(values: Any) -> Any:
    """pandas periods (a ``PeriodIndex``, a period Series or array) as their start times."""
    if hasattr(values, "dt") and hasattr(values.dt, "to_timestamp"):
        return values.dt.to_timestamp(how="start")
    return values.to_timestamp(how="start")


def _is_period(values: Any) -> bool:
    return type(getattr(values, "dtype", None)).__name__ == "PeriodDtype"


def time_array(values: Any) -> NDArray[Any] | None:
    """``values`` as a datetime64 or timedelta64 array, or ``None`` when not temporal.

    pandas datetimes with a time zone become UTC (``datetime64[ns]``); pandas
    periods (a ``PeriodIndex``, e.g. monthly data) become their start times,
    so that a monthly series is spaced by the months' true lengths.
    """
    if _is_period(values):
        values = _periods_as_times(values)
    kind = getattr(getattr(values, "dtype", None), "kind", None)
    if kind is None and isinstance(values, (list, tuple)):
        kind = np.asarray(values).dtype.kind
    if kind == "O" or (kind is None and isinstance(values, (list, tuple))):
        return _object_times(np.asarray(values, dtype=object))
    if kind not in ("M", "m"):
        return None
    arr = np.asarray(values.to_numpy() if hasattr(values, "to_numpy") else values)
    if arr.dtype.kind not in "Mm":  # tz-aware pandas datetimes come as Timestamp objects
        arr = np.asarray(values, dtype="datetime64[ns]")
    return arr


def _object_times(values: NDArray[Any]) -> NDArray[Any] | None:
    """Objects that are all datetimes (aware ones in UTC) or all timedeltas, as an array.

    A list of ``pandas.Timestamp`` or ``datetime.datetime`` (what a tz-aware
    column's ``to_numpy()`` gives), of ``datetime.timedelta``, with ``None`` or
    NaT for missing entries; ``None`` when the objects are not all of one of
    these kinds (numbers, strings: checked as numbers later).

    Examples
    --------
    >>> import datetime as dt
    >>> utc2 = dt.timezone(dt.timedelta(hours=2))
    >>> t = [dt.datetime(2024, 1, 1, 2, tzinfo=utc2), dt.datetime(2024, 1, 1, 1)]
    >>> _object_times(np.array(t, dtype=object))
    array(['2024-01-01T00:00:00.000000000', '2024-01-01T01:00:00.000000000'],
          dtype='datetime64[ns]')
    """
    flat = values.ravel()
    first = next((v for v in flat if v is not None and not _is_nat(v)), None)
    if not isinstance(first, (dt.datetime, dt.timedelta, np.datetime64, np.timedelta64)):
        return None  # numbers or strings: checked as numbers later, without a second pass
    present = [v for v in flat if v is not None and not _is_nat(v)]
    if all(isinstance(v, (dt.datetime, np.datetime64)) for v in present):
        convert, missing = _datetime_ns, np.datetime64("NaT", "ns")
    elif all(isinstance(v, (dt.timedelta, np.timedelta64)) for v in present):
        convert, missing = _timedelta_ns, np.timedelta64("NaT", "ns")
    else:
        return None
    out = np.array([missing if v is None or _is_nat(v) else convert(v) for v in flat])
    return out.reshape(values.shape)


def _datetime_ns(value: Any) -> np.datetime64:
    """A datetime as ``datetime64[ns]`` in UTC (pandas' ``value`` keeps its nanoseconds)."""
    if isinstance(value, np.datetime64):
        return value.astype("datetime64[ns]")
    ns = getattr(value, "value", None)  # pandas.Timestamp: ns since the epoch, UTC
    if isinstance(ns, int):
        return np.datetime64(ns, "ns")
    if value.tzinfo is not None:
        value = value.astimezone(dt.timezone.utc).replace(tzinfo=None)
    return np.datetime64(value, "us").astype("datetime64[ns]")


def _timedelta_ns(value: Any) -> np.timedelta64:
    """A timedelta as ``timedelta64[ns]``."""
    if isinstance(value, np.timedelta64):
        return value.astype("timedelta64[ns]")
    ns = getattr(value, "value", None)  # pandas.Timedelta
    if isinstance(ns, int):
        return np.timedelta64(ns, "ns")
    return np.timedelta64(value, "us").astype("timedelta64[ns]")


def _is_nat(value: Any) -> bool:
    """NaT of numpy or pandas (``pandas.NaT`` compares unequal to itself)."""
    try:
        return bool(value != value)
    except (TypeError, ValueError):
        return False


def _naive_utc(value: Any) -> Any:
    """An aware datetime as naive UTC; naive ones and ``numpy.datetime64`` unchanged."""
    if isinstance(value, dt.datetime) and value.tzinfo is not None:
        return value.astimezone(dt.timezone.utc).replace(tzinfo=None)
    return value


def time_origin(times: NDArray[Any]) -> Any:
    """The earliest non-NaT datetime (``None`` for timedeltas, or when every entry is NaT)."""
    if times.dtype.kind != "M":
        return None
    valid = times[~np.isnat(times)]
    return valid.min() if valid.size else None


def time_to_units(times: NDArray[Any], origin: Any, unit: str | None = None) -> FloatArray:
    """Datetimes as time since ``origin``, timedeltas as their length, in ``unit``; NaT is NaN.

    Examples
    --------
    >>> t = np.array(["2024-01-01T00:00", "2024-01-01T00:02"], dtype="datetime64[s]")
    >>> time_to_units(t, time_origin(t)), time_to_units(t, time_origin(t), "min")
    (array([  0., 120.]), array([0., 2.]))
    """
    delta = times - origin if times.dtype.kind == "M" else times
    return np.asarray(delta / time_step(unit), dtype=np.float64)


TIME_KINDS = {"M": "datetimes", "m": "timedeltas", None: "numbers"}
"""How a kind of coordinates is named in a message, on every face."""


def time_coordinates(
    X: Any, unit: str | None, name: str = "X"
) -> tuple[Any, NDArray[Any] | None, Any]:
    """Time ``X`` (datetimes, timedeltas, periods) as numbers in ``unit``; other ``X`` unchanged.

    The one time convention of every face: datetimes are the time elapsed since
    the earliest of them, timedeltas their length, both in ``unit`` (``None``:
    seconds).

    Returns
    -------
    positions : ndarray or the input
        Float time (NaT as NaN), or ``X`` itself when it is not time.
    times : ndarray or None
        The datetime64 / timedelta64 values (``None`` when ``X`` is not time).
    origin : numpy.datetime64 or None
        The earliest datetime (``None`` for timedeltas and numbers).

    Raises
    ------
    ValueError
        For a ``unit`` with numeric ``X`` (called ``name`` in the message).

    Examples
    --------
    >>> t = np.array(["2024-01-01T00:00", "2024-01-01T00:02"], dtype="datetime64[s]")
    >>> time_coordinates(t, "min")[0]
    array([0., 2.])
    """
    times = time_array(X)
    if times is None:
        if unit is not None:
            raise ValueError(
                f"unit={unit!r} applies to time {name} (datetimes, timedeltas or periods); "
                f"{name} is numeric: leave unit=None"
            )
        return X, None, None
    origin = time_origin(times)
    return time_to_units(times, origin, unit), times, origin


def resolve_h(h: Any, unit: str | None, is_time: bool, name: str = "h") -> Any:
    """``h`` in the coordinates' units: a time span (``np.timedelta64``) divided by ``unit``.

    A time span is refused for coordinates that are not time; numbers and
    ``"auto"`` pass unchanged.

    Examples
    --------
    >>> resolve_h(np.timedelta64(300, "ms"), None, True), resolve_h(0.5, None, False)
    (0.3, 0.5)
    """
    if not isinstance(h, np.timedelta64):
        return h
    if not is_time:
        raise ValueError(
            f"{name} is a time span ({h / np.timedelta64(1, 's'):g} s), but x is not time "
            "(datetimes, timedeltas or "
            f"periods); pass {name} as a number in x's units"
        )
    return float(h / time_step(unit))


def check_finite(arr: FloatArray, name: str) -> None:
    """Raise ``ValueError`` naming the first non-finite entry of ``arr``.

    One allocation-free pass first: a finite sum implies every entry is finite
    (NaN and inf propagate).  Only when the sum is not finite (a bad entry, or an
    overflow of huge finite values) is the elementwise test run.
    """
    if np.isfinite(np.add.reduce(arr, axis=None)):
        return
    bad = ~np.isfinite(arr)
    if bad.any():
        idx = np.argwhere(bad)[0]
        where = int(idx[0]) if arr.ndim else 0
        kind = "NaN" if np.isnan(arr[tuple(idx)]) else "inf"
        hint = (
            "; or pass nan_policy='omit' to leave NaN samples out"
            if name in ("y", "df", "d2f") and kind == "NaN"
            else ""
        )
        raise ValueError(
            f"{name} contains {kind} (first at row {where}); remove or fill non-finite values{hint}"
        )


def check_points(X: Any, name: str = "X", n_features: int | None = None) -> FloatArray:
    """Return ``X`` as a finite ``(n, d)`` float64 array.

    A 1-D input of length ``n`` is one feature: ``(n, 1)``.
    """
    arr = _to_float_array(X, name)
    if arr.ndim == 0:
        raise ValueError(f"{name} must be an array of points, got a scalar")
    if arr.ndim == 1 and n_features is not None and n_features > 1:
        raise ValueError(
            f"{name} is 1-D (shape {arr.shape}) but the estimator was fitted with "
            f"{n_features} features. Reshape your data: array.reshape(1, -1) for a single "
            "point"
        )
    if arr.ndim == 1:
        arr = arr[:, None]
    elif arr.ndim != 2:
        raise ValueError(f"{name} must have shape (n,) or (n, d), got shape {arr.shape}")
    if arr.shape[0] == 0:
        raise ValueError(f"{name} is empty: at least one point is needed")
    if arr.shape[1] == 0:
        raise ValueError(
            f"{name} has 0 feature(s) (shape={arr.shape}) while a minimum of 1 is required."
        )
    check_finite(arr, name)
    if n_features is not None and arr.shape[1] != n_features:
        raise ValueError(
            f"{name} has {arr.shape[1]} features, but the estimator was fitted with "
            f"{n_features} features"
        )
    return arr


def check_values(y: Any, n: int, name: str = "y") -> FloatArray:
    """Return ``y`` as a finite ``(n,)`` or ``(n, k)`` float64 array of length ``n``."""
    arr = _to_float_array(y, name)
    if arr.ndim == 0:
        raise ValueError(f"{name} must be an array of length {n}, got a scalar")
    if arr.ndim == 2 and arr.shape[1] == 0:
        raise ValueError(f"{name} has 0 columns")
    if arr.ndim > 2:
        raise ValueError(f"{name} must have shape (n,) or (n, k), got shape {arr.shape}")
    if arr.shape[0] != n:
        raise ValueError(f"length mismatch: X has {n} points but {name} has {arr.shape[0]} values")
    check_finite(arr, name)
    return arr


def check_level(level: Any) -> float:
    """Validate a confidence level: a real number strictly between 0 and 1.

    >>> check_level(0.9)
    0.9
    """
    if isinstance(level, bool) or not isinstance(level, numbers.Real):
        raise ValueError(f"level must be a number in (0, 1), got {level!r}")
    if not 0.0 < float(level) < 1.0:
        raise ValueError(f"level must lie strictly between 0 and 1, got {level}")
    return float(level)


def check_in_range(
    queries: FloatArray, lower: FloatArray, upper: FloatArray, name: str = "X"
) -> None:
    """Refuse queries outside the fitted bounding box (no silent extrapolation).

    A relative slack of ``1e-12`` of the data span (plus ``4 eps |x|``) absorbs
    round-off in queries that were computed to lie on the ends.
    """
    span = upper - lower
    slack = 1e-12 * np.where(span > 0, span, 1.0) + 4 * np.finfo(float).eps * np.maximum(
        np.abs(lower), np.abs(upper)
    )
    low, high = lower - slack, upper + slack
    if queries.size == 0:
        return
    if np.all(queries.min(axis=0) >= low) and np.all(queries.max(axis=0) <= high):
        return  # two reductions, no (n, d) temporaries
    outside = (queries < low) | (queries > high)
    if outside.any():
        row, col = np.argwhere(outside)[0]
        count = int(outside.any(axis=1).sum())
        raise ValueError(
            f"{count} query point(s) lie outside the fitted data range; first is {name}[{row}] "
            f"= {queries[row, col]!r} on feature {col}, range [{lower[col]!r}, {upper[col]!r}]. "
            "sph3learn does not extrapolate"
        )


def check_near_particles(distances: FloatArray, radius: float, name: str = "X") -> None:
    """Refuse N-D queries farther from every particle than the neighbourhood ``radius``.

    The bounding box of a cloud can hold large empty regions (a ring, an L-shape);
    a query there is an extrapolation from particles at least ``distances`` away.
    A relative slack of ``1e-9`` absorbs round-off.

    Examples
    --------
    >>> check_near_particles(np.array([0.01, 0.02]), 0.1)
    >>> check_near_particles(np.array([0.01, 0.4]), 0.1)
    Traceback (most recent call last):
    ...
    ValueError: 1 query point(s) lie farther from every fitted particle than the \
neighbourhood radius 0.1; first is X[1], 0.4 from the nearest particle. sph3learn does not \
extrapolate
    """
    far = distances > radius * (1 + 1e-9)
    if far.any():
        row = int(np.flatnonzero(far)[0])
        raise ValueError(
            f"{int(far.sum())} query point(s) lie farther from every fitted particle than the "
            f"neighbourhood radius {radius:.6g}; first is {name}[{row}], "
            f"{distances[row]:.6g} from the nearest particle. sph3learn does not extrapolate"
        )


SPAN_RANGE = (1e-40, 1e40)
"""Spans of the positions (per feature) the schemes keep in float64's range."""
VALUE_RANGE = (1e-150, 1e150)
"""Largest ``|y|`` allowed (squares of residuals must not over- or underflow); ``y``
identically 0 is allowed."""


def check_scales(
    x: FloatArray, y: FloatArray | None, h: Any, degree: Any = "auto", name: str = "X"
) -> None:
    """Refuse positions, samples or a fixed ``h`` at scales float64 cannot carry through a fit.

    Measured (issue 18): beyond these limits the estimates were NaN, an
    ``OverflowError``, or silently wrong (``|y| > 1e154`` lost 10 %; tiny noisy
    ``y`` lost its noise estimate to underflow).  The remedy is a rescaling:
    the third derivative scales as ``y_scale / x_scale**3``.

    Parameters
    ----------
    x : ndarray of shape (n, d)
    y : ndarray or None
        Finite samples (not checked when ``None``).
    h : float or str
        A fixed smoothing length must be at least ``SPAN_RANGE[0]`` (``h = 5e-324``
        was a ``ZeroDivisionError``, ``1e-320`` an ``OverflowError``).  An ``h``
        below the spacing of ``x`` is widened to enough particles by the schemes.
    degree : int or str
        Unused: the local fits work in scaled coordinates (weights in units of
        the lattice scale), so a fixed high degree no longer overflows.
    name : str
        How ``x`` is named in the message.

    Examples
    --------
    >>> check_scales(np.linspace(0, 1, 5)[:, None], np.ones(5), 0.5)
    >>> check_scales(np.linspace(0, 1e60, 5)[:, None], None, "auto")
    Traceback (most recent call last):
    ...
    ValueError: the span of X, 1e+60, is outside [1e-40, 1e+40], where the kernel powers \
stay in float64's range; rescale X (f''' scales as 1 / scale**3)
    """
    lower, upper = x.min(axis=0), x.max(axis=0)
    span = upper - lower
    lo, hi = SPAN_RANGE
    bad = (span > 0) & ((span < lo) | (span > hi))
    if bad.any():
        k = int(np.flatnonzero(bad)[0])
        where = "" if x.shape[1] == 1 else f" (feature {k})"
        raise ValueError(
            f"the span of {name}{where}, {span[k]:.3g}, is outside [{lo:g}, {hi:g}], where the "
            f"kernel powers stay in float64's range; rescale {name} (f''' scales as "
            "1 / scale**3)"
        )
    if isinstance(h, float) and h < lo:
        raise ValueError(
            f"h={h!r} is below {lo:g}, the smallest smoothing length whose kernel powers "
            f"(h**-3 and beyond) stay in float64's range; rescale {name} (f''' scales as "
            "1 / scale**3)"
        )
    if y is not None and y.size:
        big = max(abs(float(y.max())), abs(float(y.min())))  # two reductions, no temporary
        low, high = VALUE_RANGE
        if big > high or 0 < big < low:
            raise ValueError(
                f"the largest |y| is {big:.3g}, outside [{low:g}, {high:g}] (or 0), where sums "
                "of squares of the samples stay in float64's range; rescale y (f''' scales "
                "with it)"
            )


def apply_nan_policy(
    x: FloatArray, y: Any, df: Any, d2f: Any, policy: str
) -> tuple[FloatArray, Any, Any, Any]:
    """Drop the rows where ``y`` (or ``df``, ``d2f``) is NaN when ``policy == "omit"``.

    With ``"raise"`` nothing is dropped and :func:`check_values` reports the
    NaN.  The rows kept must still number at least one.
    """
    if policy != "omit":
        return x, y, df, d2f
    arrays = [
        None if v is None else _to_float_array(v, name)
        for v, name in ((y, "y"), (df, "df"), (d2f, "d2f"))
    ]
    keep = np.ones(len(x), dtype=bool)
    for v in arrays:
        if v is not None and v.shape[:1] == (len(x),):
            keep &= ~np.isnan(v.reshape(len(x), -1)).any(axis=1)
    if keep.all():
        return x, y, df, d2f
    if not keep.any():
        raise ValueError("y is NaN at every row: nothing left to fit with nan_policy='omit'")
    out = [None if v is None else v[keep] for v in arrays]
    return x[keep], out[0], out[1], out[2]
