"""Input checks shared by every face (estimator, transformer, pandas, CLI).

Each check either returns a clean float64 array or raises ``ValueError`` (or
``TypeError`` for a wrong type of argument) whose message names the argument
and the problem.  Nothing here imports scikit-learn or pandas.
"""

from __future__ import annotations

import numbers
from typing import Any

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

SCHEMES = ("corrected", "trapezoid", "simpson", "cspm")
NAN_POLICIES = ("raise", "omit")


def _to_float_array(values: Any, name: str) -> FloatArray:
    if values is None:
        raise ValueError(f"{name} is None: requires y to be passed, but the target y is None")
    if hasattr(values, "tocsr") or hasattr(values, "toarray"):
        raise TypeError(
            f"Sparse data was passed for {name}, but dense data is required; use .toarray()"
        )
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
    return np.asarray(arr, dtype=np.float64)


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


def check_smoothing_length(h: Any, allow_auto: bool = True) -> float | str:
    """Validate ``h``: a positive finite number, or ``"auto"``."""
    if isinstance(h, str):
        if allow_auto and h == "auto":
            return "auto"
        raise ValueError(f"h must be a positive number or 'auto', got {h!r}")
    if isinstance(h, bool) or not isinstance(h, numbers.Real):
        raise ValueError(f"h must be a positive number or 'auto', got {h!r}")
    hf = float(h)
    if not np.isfinite(hf) or hf <= 0:
        raise ValueError(f"h must be a positive finite number, got {h!r}")
    return hf


def check_degree(degree: Any, minimum: int = 3, maximum: int = 15) -> int | str:
    """Validate the local polynomial degree: an int in ``[minimum, maximum]`` or ``"auto"``."""
    if isinstance(degree, str):
        if degree == "auto":
            return "auto"
        raise ValueError(f"degree must be an integer or 'auto', got {degree!r}")
    if isinstance(degree, bool) or not isinstance(degree, numbers.Integral):
        raise ValueError(f"degree must be an integer or 'auto', got {degree!r}")
    if not minimum <= int(degree) <= maximum:
        raise ValueError(
            f"degree must be between {minimum} and {maximum} for a third derivative, got {degree}"
        )
    return int(degree)


def check_choice(value: Any, name: str, choices: tuple[str, ...]) -> str:
    """Validate that ``value`` is one of ``choices``."""
    if not isinstance(value, str) or value not in choices:
        raise ValueError(f"unknown {name} {value!r}; choose one of {', '.join(choices)}")
    return value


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
