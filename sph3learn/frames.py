"""pandas face: :func:`third_derivative` of a Series, of DataFrame columns, or of each group.

The coordinate is the index (numeric, or datetime/timedelta converted to a time
unit) or an explicit ``x``.  Each column (and each group of a groupby) is
fitted on its own, so with ``h="auto"`` every signal gets its own smoothing
length; with ``n_jobs`` the series are spread over worker processes, with a
progress display on a terminal (:mod:`sph3learn.progress`).  With a fixed
numeric ``h`` and ``degree`` (``scheme="corrected"``) the weights depend on
``x`` only; they are cached and applied as one sparse product to all the series
sampled at the same ``x``, which makes many trajectories on one grid cheap.
"""

from __future__ import annotations

import functools
import re
import warnings
from collections import OrderedDict
from collections.abc import Callable, Hashable
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import NDArray
from scipy import sparse

from . import _validation as V
from ._params import check_n_jobs, check_params
from .estimator import (
    MIN_DISTINCT,
    ThirdDerivativeEstimator,
    _default_order,
    warn_duplicates,
)
from .exceptions import Sph3learnWarning
from .local.window1d import THIN_MIN_PARTICLES
from .local.windows import TAPER
from .parallel import resolve_n_jobs
from .particles import ParticleSet
from .progress import progress_bar
from .schemes import SparseWeights, fit_corrected, rows_weight_matrix

try:  # pandas >= 2.1
    from pandas.api.typing import DataFrameGroupBy, SeriesGroupBy
except ImportError:  # pragma: no cover - older pandas
    from pandas.core.groupby import DataFrameGroupBy, SeriesGroupBy

FloatArray = NDArray[np.float64]

_CACHE: OrderedDict[tuple[Any, ...], SparseWeights] = OrderedDict()
CACHE_SIZE = 8
"""Weight matrices kept for reuse (about ``n * width`` floats each)."""
PREDICT_CHUNK = 20_000
"""Queries per ``predict`` call between progress reports."""
MAX_WEIGHT_ENTRIES = 20_000_000
"""Largest weight matrix (non-zeros) built for the shared-x fast path; wider
windows of long series are predicted directly, never as a dense-in-effect matrix."""


def weight_matrix(
    x: FloatArray, queries: FloatArray, h: float, degree: int, window: str = "triweight"
) -> sparse.csr_array:
    """Sparse ``W`` with ``W @ f`` the corrected scheme's f''' at ``queries`` (fixed setting).

    ``x`` may be unsorted and hold duplicates, merged as
    :class:`~sph3learn.ThirdDerivativeEstimator` merges them.  Shape ``(Q, n)``.
    With at most :data:`~sph3learn.local.window1d.THIN_MIN_PARTICLES` distinct
    ``x`` the weights do not depend on ``f``; above it exact data are thinned,
    which only a fit on ``f`` can decide.

    Examples
    --------
    >>> import numpy as np
    >>> x = np.linspace(0.0, 1.0, 11)
    >>> W = weight_matrix(x, np.array([0.0, 0.5]), h=0.3, degree=4)
    >>> W.shape, np.round(W @ x**3, 8) + 0.0
    ((2, 11), array([6., 6.]))
    """
    return weight_map(x, queries, h, degree, window).matrix()


def weight_map(
    x: FloatArray, queries: FloatArray, h: float, degree: int, window: str = "triweight"
) -> SparseWeights:
    """:func:`weight_matrix` as its factors, applied in ``predict``'s order."""
    particles = ParticleSet(x[:, None], np.zeros(len(x)))
    return rows_weight_matrix(fit_corrected(particles, h, degree, window), queries)


def _cached_weights(x: FloatArray, h: float, degree: int, window: str) -> SparseWeights:
    key = (x.tobytes(), h, degree, window)
    W = _CACHE.get(key)
    if W is None:
        W = weight_map(x, x, h, degree, window)
        _CACHE[key] = W
        while len(_CACHE) > CACHE_SIZE:
            _CACHE.popitem(last=False)
    else:
        _CACHE.move_to_end(key)
    return W


def is_time(values: Any) -> bool:
    """Whether ``values`` are time: datetimes (tz-aware included), timedeltas or periods."""
    if isinstance(values, np.ma.MaskedArray):
        values = np.ma.getdata(values)
    if isinstance(values, (list, tuple)):
        values = pd.Index(values)
    return V.time_array(values) is not None


def coordinates(values: Any, unit: str | None = None, name: str = "the index") -> FloatArray:
    """Float coordinates from numeric, datetime, timedelta or period values.

    Datetimes (tz-aware ones in UTC) and periods (at their start) become time
    since the earliest one, timedeltas their length, all in ``unit`` (a pandas
    timedelta unit; default seconds), as :class:`~sph3learn.ThirdDerivativeEstimator`
    reads them (:func:`sph3learn._validation.time_to_units`).

    Examples
    --------
    >>> import pandas as pd
    >>> coordinates(pd.date_range("2024", periods=3, freq="90s"), unit="min")
    array([0. , 1.5, 3. ])
    >>> coordinates(pd.period_range("2024-01", periods=3, freq="M"), unit="D")
    array([ 0., 31., 60.])
    """
    if isinstance(values, pd.Index):
        idx = values
    elif isinstance(values, pd.Series):
        idx = pd.Index(values.array)
    else:
        if isinstance(values, np.ma.MaskedArray) and np.ma.is_masked(values):
            raise ValueError(
                f"{name} is a masked array with masked entries; coordinates cannot be missing "
                "(drop those rows, or pass the mask as NaN in the samples)"
            )
        arr = np.asarray(values)
        if arr.ndim != 1:
            raise ValueError(f"{name} must be one-dimensional, got shape {arr.shape}")
        idx = pd.Index(arr)
    times = V.time_array(idx)
    if times is not None:
        step_unit = unit  # checked by time_to_units: a clear error for an unknown unit
        x = V.time_to_units(times, V.time_origin(times), step_unit)
    else:
        if unit is not None:
            raise ValueError(
                f"unit={unit!r} applies to datetime, timedelta or period coordinates only; "
                f"{name} has dtype {idx.dtype}"
            )
        kind = idx.dtype.kind
        if not (pd.api.types.is_numeric_dtype(idx.dtype) and kind != "b"):
            raise ValueError(
                f"{name} must be numeric, datetime, timedelta or period to serve as x; "
                f"it has dtype {idx.dtype}" + (" (pass x=...)" if name == "the index" else "")
            )
        x = idx.to_numpy(dtype=np.float64, na_value=np.nan)
        if kind in "iu":
            V.check_int_precision(idx.to_numpy(), x, name)
    bad = ~np.isfinite(x)
    if bad.any():
        raise ValueError(f"{name} contains NaN, NaT or inf (first at row {np.flatnonzero(bad)[0]})")
    return x


def _fast_path(params: dict[str, Any], x: FloatArray) -> bool:
    """Whether a column's f''' can come from the cached shared-x weights.

    Only for the corrected scheme at a fixed ``(h, degree)``, with at most
    :data:`~sph3learn.local.window1d.THIN_MIN_PARTICLES` samples (so that the
    weights do not depend on ``f``) and a sparse-enough matrix.
    """
    if params["scheme"] != "corrected" or params["h"] == "auto" or params["degree"] == "auto":
        return False
    if len(x) > THIN_MIN_PARTICLES or len(x) < 2:
        return False
    span = float(x.max() - x.min())
    width = min(len(x), 2 * TAPER * params["h"] / span * len(x)) if span > 0 else len(x)
    return len(x) * width <= MAX_WEIGHT_ENTRIES


BANDS = ("std", "lower", "upper")
"""What :func:`derivative_columns` can add: the standard error of ``predict``
(``return_std=True``) and the bounds of ``predict_interval``."""
CHUNKS_PER_WORKER = 8
"""Batches of series per worker process when the series are spread over processes:
few enough that dispatch and pickling stay small beside the fits, enough to even
out series of unequal cost and a core shared with other work, and to report
progress."""
_NUMBER = re.compile(r"[-+]?\d+(?:\.\d*)?(?:[eE][-+]?\d+)?")


@dataclass(frozen=True)
class _Unit:
    """One piece of work: a series fitted on its own, or equal-x series stacked.

    ``fast``: the shared-x fast path, ``y`` of shape ``(n, m)`` for ``m`` series
    at the same sorted ``x``; else one series, ``y`` of shape ``(n,)``.
    """

    x: FloatArray
    y: FloatArray
    fast: bool
    names: tuple[str, ...] = ()
    """How an error names each member (empty: a lone series, not named)."""


@dataclass
class _Done:
    """What a worker returns for one :class:`_Unit`."""

    values: FloatArray | None = None
    extra: dict[str, FloatArray] = field(default_factory=dict)
    info: list[dict[str, Any]] = field(default_factory=list)
    in_zone: int = 0
    warned: list[tuple[type[Warning], str]] = field(default_factory=list)


class _MemberError(Exception):
    """A ``ValueError`` of one member of a unit, carried to the caller to be named."""

    def __init__(self, member: int, exc: ValueError) -> None:
        super().__init__(str(exc))
        self.member = member


def _fit_unit(
    unit: _Unit,
    est: ThirdDerivativeEstimator,
    params: dict[str, Any],
    bands: tuple[str, ...],
    level: float,
    report: Callable[[float], None] | None,
) -> _Done:
    """f''' (and the ``bands``) of one unit at its own ``x``."""
    if unit.fast:
        h, degree = float(params["h"]), int(params["degree"])
        for m in range(unit.y.shape[1]):
            try:
                V.check_scales(unit.x[:, None], unit.y[:, m], h, degree, "x")  # as fit does
            except ValueError as exc:
                raise _MemberError(m, exc) from exc
        try:
            W = _cached_weights(unit.x, h, degree, params["window"])
        except ValueError as exc:  # of the shared x: named by the first series at it
            raise _MemberError(0, exc) from exc
        _, counts = np.unique(unit.x, return_counts=True)
        if len(counts) < len(unit.x):  # as the estimator's fit warns
            warn_duplicates(len(unit.x) - len(counts), len(unit.x), int(np.sum(counts > 1)))
        entry = {"h": h, "degree": degree, "noise_std": None, "end_zone": None}
        return _Done(values=W.apply(unit.y), info=[dict(entry) for _ in range(unit.y.shape[1])])
    x, n = unit.x, len(unit.x)
    try:
        est.fit(x, unit.y)
        est.scheme_.frame.warned["ends"] = True  # one warning for all series, by the caller
        values = np.empty(n)
        extra = {b: np.empty(n) for b in bands}
        for lo in range(0, n, PREDICT_CHUNK):
            part = slice(lo, lo + PREDICT_CHUNK)
            if "std" in bands:
                values[part], extra["std"][part] = est.predict(x[part], return_std=True)
            else:
                values[part] = est.predict(x[part])
            if "lower" in bands or "upper" in bands:
                lower, upper = est.predict_interval(x[part], level=level)
                for name, bound in (("lower", lower), ("upper", upper)):
                    if name in extra:
                        extra[name][part] = bound
            if report is not None:
                report(min(n, lo + PREDICT_CHUNK) / n)
    except ValueError as exc:
        raise _MemberError(0, exc) from exc
    noise = getattr(est, "noise_std_", None)
    zone = getattr(est, "end_zone_", None)
    in_zone = 0 if zone is None else int(np.sum((x < zone[0]) | (x > zone[1])))
    info = {"h": est.h_, "degree": est.degree_, "noise_std": noise, "end_zone": zone}
    return _Done(values=values, extra=extra, info=[info], in_zone=in_zone)


def _fit_units(
    units: list[_Unit],
    params: dict[str, Any],
    bands: tuple[str, ...],
    level: float,
    report: Callable[[int, float], None] | None = None,
) -> list[_Done]:
    """Fit ``units`` one after another (in a worker process, or in the caller's).

    Each unit's warnings are recorded, not shown, for the caller to show once
    for all series.  A ``ValueError`` of a series is raised with the series'
    name in front (in a worker, joblib raises it in the caller and stops the
    other batches).  ``report(i, fraction)``: progress within unit ``i``.
    """
    est = ThirdDerivativeEstimator(**params)
    done: list[_Done] = []
    for i, unit in enumerate(units):
        step = None if report is None else functools.partial(report, i)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", Sph3learnWarning)  # others: the usual filters
            try:
                res = _fit_unit(unit, est, params, bands, level, step)
            except _MemberError as err:
                message = str(err)
                if unit.names:
                    message = f"{unit.names[err.member]}: {message}"
                raise ValueError(message) from err.__cause__
        res.warned = [(w.category, str(w.message)) for w in caught]
        done.append(res)
        if step is not None:
            step(1.0)
    return done


def _split(costs: list[int], parts: int) -> list[tuple[int, int]]:
    """Contiguous ``(lo, hi)`` ranges of ``costs`` with roughly equal sums.

    Examples
    --------
    >>> _split([1, 1, 1, 1, 4], 2)
    [(0, 4), (4, 5)]
    """
    total = float(sum(costs))
    bounds, lo, acc = [], 0, 0.0
    for i, cost in enumerate(costs):
        acc += cost
        if acc >= total * (len(bounds) + 1) / parts and i + 1 < len(costs):
            bounds.append((lo, i + 1))
            lo = i + 1
    bounds.append((lo, len(costs)))
    return bounds


def _show_warnings(
    records: list[tuple[int, type[Warning], str]], names: list[str], noun: str, stacklevel: int
) -> None:
    """Show each kind of recorded warning once, naming the series it came from.

    Messages that differ only in their numbers are one kind; the first one is
    shown, with how many series warned alike.
    """
    kinds: dict[tuple[type[Warning], str], list[tuple[int, str]]] = {}
    for s, category, message in records:
        kinds.setdefault((category, _NUMBER.sub("#", message)), []).append((s, message))
    for (category, _), hits in kinds.items():
        s, message = hits[0]
        if len(names) > 1:
            count = len({hit[0] for hit in hits})
            more = f" and {count - 1} more of {len(names)} {noun}" if count > 1 else ""
            message = f"{message} [{names[s]}{more}]"
        warnings.warn(message, category, stacklevel=stacklevel)


def _derivatives(
    x: FloatArray,
    Y: FloatArray,
    series: list[tuple[str, NDArray[np.intp], int]],
    nan_policy: str,
    params: dict[str, Any],
    bands: tuple[str, ...],
    level: float,
    workers: int,
    progress: Callable[[float], None] | None,
    noun: str = "column(s)",
    zone_attrs: str = "[label]",
    min_distinct: int = 0,
    stacklevel: int = 2,
) -> tuple[FloatArray, list[dict[str, Any]], dict[str, FloatArray]]:
    """f''' of each series ``(name, rows, col)``: ``Y[rows, col]`` at ``x[rows]``.

    The output is ``Y``'s shape, NaN where no series (or a NaN sample) fills
    it.  Series at a fixed setting on the shared-x fast path are stacked by
    their sorted ``x`` (one weight matrix, one product for all of them); the
    others are fitted one by one.  With ``workers > 1`` the units are split
    into contiguous batches (:data:`CHUNKS_PER_WORKER` per worker) fitted in
    joblib worker processes; the result is the serial one.
    """
    n, k = Y.shape
    out = np.full((n, k), np.nan)
    extra = {b: np.full((n, k), np.nan) for b in bands}
    fixed = not bands and params["scheme"] == "corrected" and "auto" not in (
        params["h"], params["degree"]
    )  # fmt: skip
    units: list[_Unit] = []
    members: list[list[tuple[int, NDArray[np.intp], int]]] = []
    stacks: dict[bytes, tuple[int, FloatArray, list[FloatArray]]] = {}
    for s, (name, rows, col) in enumerate(series):
        y = Y[rows, col]
        nan = np.isnan(y)
        if nan.any():
            if nan_policy == "raise":
                raise ValueError(
                    f"{name} contains NaN (first at row {rows[nan][0]}); fill it, or pass "
                    "nan_policy='omit' to leave NaN samples out"
                )
            if nan.all():
                raise ValueError(f"{name} is NaN at every row: nothing left to fit")
            rows, y = rows[~nan], y[~nan]
        inf = np.isinf(y)
        if inf.any():
            raise ValueError(
                f"{name} contains inf (first at row {rows[inf][0]}); remove or fill "
                "non-finite values"
            )
        xs = x[rows]
        if min_distinct and len(xs) and (distinct := len(np.unique(xs))) < min_distinct:
            raise ValueError(
                f"{name} has {distinct} distinct x value(s): a third derivative needs at least "
                f"{min_distinct}; drop that group or merge it with another"
            )
        if fixed and _fast_path(params, xs):
            order = np.argsort(xs, kind="stable")
            xs, y, rows = xs[order], y[order], rows[order]
            key = xs.tobytes()
            if key not in stacks:
                stacks[key] = (len(units), xs, [])
                units.append(_Unit(xs, np.empty((0, 0)), True))  # its y stacked below
                members.append([])
            u, _, ys = stacks[key]
            ys.append(y)
            members[u].append((s, rows, col))
        else:
            units.append(_Unit(xs, y, False))
            members.append([(s, rows, col)])
    for u, xs, ys in stacks.values():
        units[u] = _Unit(xs, np.column_stack(ys), True)
    if len(series) > 1:
        units = [
            replace(unit, names=tuple(series[s][0] for s, _, _ in members[u]))
            for u, unit in enumerate(units)
        ]
    costs = [len(unit.x) for unit in units]
    starts = np.cumsum([0, *costs])
    total = max(int(starts[-1]), 1)
    info: list[dict[str, Any]] = [{} for _ in series]
    records: list[tuple[int, type[Warning], str]] = []
    names = [entry[0] for entry in series]
    in_zone = 0

    def take(u: int, res: _Done) -> None:
        nonlocal in_zone
        first = members[u][0][0]
        records.extend((first, category, message) for category, message in res.warned)
        assert res.values is not None
        for i, (s, rows, col) in enumerate(members[u]):
            out[rows, col] = res.values[:, i] if units[u].fast else res.values
            for b in bands:
                extra[b][rows, col] = res.extra[b]
            info[s] = res.info[i]
        in_zone += res.in_zone

    if workers > 1 and len(units) > 1:
        from joblib import Parallel, delayed
        from joblib.parallel import get_active_backend

        batches = _split(costs, min(len(units), workers * CHUNKS_PER_WORKER))
        backend = get_active_backend(prefer="processes")[0]  # a parallel_config's, or loky
        # threads would hold the GIL in the fits and share the warnings filters: processes
        chosen = "loky" if getattr(backend, "uses_threads", False) else None
        run = Parallel(n_jobs=workers, backend=chosen, prefer="processes", return_as="generator")
        results = run(delayed(_fit_units)(units[lo:hi], params, bands, level) for lo, hi in batches)
        for (lo, hi), part in zip(batches, results):
            for u, res in enumerate(part, start=lo):
                take(u, res)
            if progress is not None:
                progress(float(starts[hi]) / total)
    else:

        def report(u: int, fraction: float) -> None:
            assert progress is not None
            progress((float(starts[u]) + fraction * costs[u]) / total)

        for u, res in enumerate(
            _fit_units(units, params, bands, level, None if progress is None else report)
        ):
            take(u, res)
    _show_warnings(records, names, noun, stacklevel + 1)
    if in_zone:
        zoned = sum(1 for entry in info if entry.get("end_zone") is not None)
        one = noun.removesuffix("(s)")
        whose = one + ("'" if one.endswith("s") else "'s")
        warnings.warn(
            f"{in_zone} estimates in {zoned} of {len(series)} {noun} lie within their ends' "
            f"zone, where the variance is over 10x the interior's (each {whose} zone: the "
            f"result's attrs['sph3learn']{zone_attrs}['end_zone'], or the CLI's summary); weigh "
            "them with return_std=True or level=0.95 (CLI: --std), or drop them",
            Sph3learnWarning,
            stacklevel=stacklevel,
        )
    return out, info, extra


def _setting(estimator_params: dict[str, Any], time_x: bool) -> dict[str, Any]:
    """The estimator's checked parameters for coordinates already in the time unit."""
    params = check_params(estimator_params, where="third_derivative")
    params["h"] = V.resolve_h(params["h"], params["unit"], time_x)
    params["unit"] = None  # x is already in the time unit
    _default_order(params["derivative"], 1)  # 1-D: None or (3,), on the fast path too
    params["nan_policy"] = "raise"
    return params


def derivative_columns(
    x: FloatArray,
    Y: FloatArray,
    labels: list[Hashable],
    nan_policy: str = "raise",
    progress: Callable[[float], None] | None = None,
    bands: tuple[str, ...] = (),
    level: float = 0.95,
    time_x: bool = False,
    workers: int | None = 1,
    **estimator_params: Any,
) -> tuple[FloatArray, list[dict[str, Any]], dict[str, FloatArray]]:
    """f''' of each column of ``Y`` (n, k) at the rows' ``x``; NaN where omitted.

    Returns the ``(n, k)`` estimates; per column, a dict with the ``h``,
    ``degree``, ``noise_std`` and ``end_zone`` used (``None`` where the
    estimator does not provide one); and the requested ``bands`` (of
    :data:`BANDS`), each ``(n, k)``: ``"std"`` the standard error of the
    estimate (noise only), ``"lower"``/``"upper"`` the bias-corrected interval
    at ``level`` (:meth:`~sph3learn.ThirdDerivativeEstimator.predict_interval`).
    Bands need the noise level, so they bypass the shared-x fast path.
    ``time_x``: ``x`` is elapsed time in ``estimator_params["unit"]`` (seconds by
    default), so that ``h`` may be a time span (:func:`sph3learn._params.check_h`).
    ``workers``: processes the columns are spread over (scikit-learn's reading
    of ``n_jobs``; ``1``: in this process), while ``estimator_params["n_jobs"]``
    stays the estimator's threads over the queries of one column.
    ``progress(fraction)`` is called as the work advances, last with ``1.0``.
    Warnings are shown once for all columns.

    Examples
    --------
    >>> import numpy as np
    >>> x = np.linspace(0.0, 1.0, 20)
    >>> Y = np.column_stack([x**3, np.where(x > 0.9, np.nan, 2 * x**3)])
    >>> d3, info, _ = derivative_columns(x, Y, ["a", "b"], "omit", h=0.5, degree=4)
    >>> np.round(d3[[0, -1]], 6) + 0.0
    array([[ 6., 12.],
           [ 6., nan]])
    >>> info[0]
    {'h': 0.5, 'degree': 4, 'noise_std': None, 'end_zone': None}
    """
    unknown = [b for b in bands if b not in BANDS]
    if unknown:
        raise ValueError(f"unknown band {unknown[0]!r}; choose from {', '.join(BANDS)}")
    V.check_choice(nan_policy, "nan_policy", V.NAN_POLICIES)
    params = _setting(estimator_params, time_x)
    rows = np.arange(Y.shape[0])
    series = [(f"column {label!r}", rows, j) for j, label in enumerate(labels)]
    return _derivatives(
        x, Y, series, nan_policy, params, bands, level, resolve_n_jobs(workers), progress,
        stacklevel=3,
    )  # fmt: skip


def third_derivative(
    obj: pd.Series | pd.DataFrame | SeriesGroupBy | DataFrameGroupBy,
    x: Any = None,
    unit: str | None = None,
    nan_policy: str = "raise",
    return_std: bool = False,
    level: float | None = None,
    n_jobs: int | None = None,
    progress: bool | None = None,
    **estimator_params: Any,
) -> Any:
    """Third derivative of a Series, of every column of a DataFrame, or of every group.

    Parameters
    ----------
    obj : pandas.Series, pandas.DataFrame or a groupby of either
        Samples; each DataFrame column is a signal, fitted on its own.  A
        groupby (``df.groupby("traj")["pos"]``, ``df.groupby("traj")``)
        fits every group of every column on its own, as
        ``groupby(...).transform(third_derivative)`` would, and returns one
        object aligned with the rows of the grouped data.
    x : array-like or column label, optional
        Coordinates, used positionally (an index on ``x`` is ignored).  A
        column label of a DataFrame ``obj`` uses that column, which is then
        left out of the result; for a groupby, a column of the grouped frame
        (also with ``df.groupby(key)[col]``) or a level of its index (with
        ``s.groupby(level="traj")`` on a ``(traj, t)`` index).  Default: the
        index.  Numeric
        values are used as they are; datetimes become time since the earliest
        sample and timedeltas their length, in ``unit``.
    unit : str, optional
        Time unit of datetime, timedelta or period coordinates (periods are
        read at their start): ``"ms"``, ``"s"`` (default), ``"min"``, ``"h"``,
        ``"D"``, ... ``h`` is then in ``unit`` or a time span (``"300ms"``, a
        ``pandas.Timedelta``), and the result is per ``unit**3``, as
        :class:`~sph3learn.ThirdDerivativeEstimator` reads the same data.
    nan_policy : {"raise", "omit"}, default="raise"
        ``"raise"``: NaN in ``obj`` is a ``ValueError``.  ``"omit"``: each
        column is fitted without its NaN samples and is NaN at those rows.
    return_std : bool, default=False
        Also return the standard error of each estimate (noise only, as
        ``predict(return_std=True)``; it ignores the bias).
    level : float, optional
        Also return the bounds of the bias-corrected confidence interval at
        this level (:meth:`~sph3learn.ThirdDerivativeEstimator.predict_interval`),
        the band to trust.
    n_jobs : int, optional
        Cores, read as scikit-learn reads ``n_jobs`` (``None``: 1 unless in a
        ``joblib.parallel_config`` context; ``-1``: all).  With several series
        (columns, groups) the series are spread over ``n_jobs`` worker
        processes (joblib's loky, or the process backend of a
        ``joblib.parallel_config``; never threads, which the fits' GIL would
        serialise), in a few contiguous batches per worker, each fit on one
        thread; the result is the serial one.  The workers start (and import
        sph3learn) once per session and are reused, so processes pay for
        work well beyond that start-up (docs/many_series.md).  With a single series it
        is the estimator's ``n_jobs``: threads over the queries of that one
        fit, which pays only for long series
        (:class:`~sph3learn.ThirdDerivativeEstimator`).
    progress : bool, optional
        Show progress on stderr (``tqdm`` if installed, else a one-line bar).
        ``None`` (default): only when stderr is a terminal and the work lasts
        over half a second, never in non-interactive output; ``True``: always;
        ``False``: never.
    **estimator_params
        Passed to :class:`~sph3learn.ThirdDerivativeEstimator` (``scheme``,
        ``h``, ``degree``, ``window``, ...).

    Returns
    -------
    pandas.Series or pandas.DataFrame
        f''' at every row, float64, same type, index, ``name`` and column
        names as ``obj`` (names are not changed: use ``.add_suffix("_d3")`` or
        ``.rename(...)`` for a new name).  Rows keep their order, sorted or
        not; rows with equal ``x`` get the same value (their samples are
        averaged).  A groupby gives a Series (of a ``SeriesGroupBy``) or a
        DataFrame of the grouped columns other than the keys and ``x``, in the
        rows' order, as ``transform`` does; rows outside every group (a NaN
        key) are NaN.  With ``return_std`` and/or ``level`` a tuple
        ``(d3, std)``, ``(d3, lower, upper)`` or ``(d3, std, lower, upper)``
        of such objects.  Every returned object's ``attrs["sph3learn"]``
        maps each column label to the ``h``, ``degree``, ``noise_std`` and
        ``end_zone`` its fit used; for a groupby it maps each group key to
        such a mapping of that group's columns.

    Raises
    ------
    TypeError
        If ``obj`` is not a Series, DataFrame or a groupby of one.
    ValueError
        On non-numeric data or coordinates, NaN with ``nan_policy="raise"``,
        too few rows (for a groupby: a group with fewer than 4 distinct
        ``x``), or invalid estimator parameters.  With several series the
        message names the column or group.

    Notes
    -----
    Warnings are shown once for all series, naming the first series that
    raised each and how many others did alike.  At a fixed numeric ``h`` and
    ``degree`` (``scheme="corrected"``, no bands) the series sampled at the
    same ``x`` share one cached weight matrix, applied to all of them at once.

    Examples
    --------
    >>> import numpy as np, pandas as pd
    >>> from sph3learn import third_derivative
    >>> s = pd.Series(np.linspace(0, 1, 21) ** 3, index=np.linspace(0, 1, 21), name="u")
    >>> d3 = third_derivative(s)
    >>> d3.name, round(float(d3.iloc[10]), 8)
    ('u', 6.0)
    >>> t = pd.date_range("2024-01-01", periods=30, freq="min")
    >>> pos = pd.DataFrame({"p": (np.arange(30) * 60.0) ** 3}, index=t)
    >>> round(float(third_derivative(pos).iloc[0, 0]), 6)
    6.0
    >>> round(float(third_derivative(pos, unit="min").iloc[0, 0]), 3)
    1296000.0
    >>> d3, lower, upper = third_derivative(s, level=0.95)
    >>> bool(lower.iloc[10] <= 6.0 <= upper.iloc[10]), d3.attrs["sph3learn"]["u"]["degree"]
    (True, 6)

    Many trajectories at once, aligned with the rows (``n_jobs=2``: two processes):

    >>> df = pd.DataFrame({"traj": np.repeat(["a", "b"], 20), "t": np.tile(np.arange(20.0), 2)})
    >>> df["pos"] = np.where(df["traj"] == "a", 1.0, 2.0) * df["t"] ** 3
    >>> jerk = third_derivative(df.groupby("traj")["pos"], x="t", h=8.0, degree=4)
    >>> jerk.name, jerk.index.equals(df.index), np.round(jerk.iloc[[0, 39]].to_numpy(), 8)
    ('pos', True, array([ 6., 12.]))
    >>> jerk.attrs["sph3learn"]["b"]["pos"]["h"]
    8.0
    """
    if not isinstance(return_std, (bool, np.bool_)):
        raise ValueError(f"return_std must be True or False, got {return_std!r}")
    if level is not None:
        level = V.check_level(level)
    if progress is not None and not isinstance(progress, (bool, np.bool_)):
        raise ValueError(f"progress must be None, True or False, got {progress!r}")
    V.check_choice(nan_policy, "nan_policy", V.NAN_POLICIES)
    bands = (("std",) if return_std else ()) + (("lower", "upper") if level is not None else ())
    if isinstance(obj, (SeriesGroupBy, DataFrameGroupBy)):
        return _grouped(obj, x, unit, nan_policy, bands, level, n_jobs, progress, estimator_params)
    if not isinstance(obj, (pd.Series, pd.DataFrame)):
        raise TypeError(
            f"obj must be a pandas Series or DataFrame, got {type(obj).__name__} "
            "(a groupby of either works too)"
        )
    if len(obj) == 0:
        raise ValueError(f"obj has no rows: a third derivative needs samples (shape {obj.shape})")
    frame = obj.to_frame() if isinstance(obj, pd.Series) else obj
    if x is None:
        coord, time_x = coordinates(obj.index, unit, "the index"), is_time(obj.index)
    elif np.ndim(x) == 0 or _is_column(obj, x):
        coord, frame = _column_coordinates(obj, x, unit)
        time_x = is_time(obj[x])
    else:
        coord, time_x = coordinates(x, unit, "x"), is_time(x)
        if len(coord) != len(obj):
            raise ValueError(f"length mismatch: obj has {len(obj)} rows but x has {len(coord)}")
    labels = list(frame.columns)
    Y = _samples(frame)
    rows = np.arange(len(frame))
    series = [(f"column {label!r}", rows, j) for j, label in enumerate(labels)]
    values, info, extra = _run(
        coord, Y, series, nan_policy, bands, level, time_x, unit, n_jobs, progress,
        estimator_params, noun="column(s)", zone_attrs="[label]",
    )  # fmt: skip
    attrs = {label: dict(entry) for label, entry in zip(labels, info)}

    def wrap(arr: FloatArray) -> pd.Series | pd.DataFrame:
        if isinstance(obj, pd.Series):
            res: pd.Series | pd.DataFrame = pd.Series(arr[:, 0], index=obj.index, name=obj.name)
        else:
            res = pd.DataFrame(arr, index=frame.index, columns=frame.columns)
        res.attrs["sph3learn"] = attrs
        return res

    if not bands:
        return wrap(values)
    return (wrap(values), *(wrap(extra[b]) for b in bands))


def _samples(frame: pd.DataFrame) -> FloatArray:
    """The frame's columns as float64 ``(n, k)``, after checking that they are real numbers."""
    for j, label in enumerate(frame.columns):
        dtype = frame.dtypes.iloc[j]
        if pd.api.types.is_complex_dtype(dtype):
            raise ValueError(f"Complex data not supported: column {label!r} must be real")
        if not pd.api.types.is_numeric_dtype(dtype):
            raise ValueError(f"column {label!r} must be numeric; it has dtype {dtype}")
    return frame.to_numpy(dtype=np.float64, na_value=np.nan)


def _run(
    coord: FloatArray,
    Y: FloatArray,
    series: list[tuple[str, NDArray[np.intp], int]],
    nan_policy: str,
    bands: tuple[str, ...],
    level: float | None,
    time_x: bool,
    unit: str | None,
    n_jobs: int | None,
    progress: bool | None,
    estimator_params: dict[str, Any],
    noun: str,
    zone_attrs: str,
    min_distinct: int = 0,
    stacklevel: int = 4,
) -> tuple[FloatArray, list[dict[str, Any]], dict[str, FloatArray]]:
    """:func:`_derivatives` with ``n_jobs`` read as :func:`third_derivative` documents it.

    ``stacklevel``: that of a warning issued in :func:`_derivatives` to point at
    the user's call (4 from :func:`third_derivative`, 5 through :func:`_grouped`).
    """
    if len(series) > 1:
        workers = resolve_n_jobs(check_n_jobs(n_jobs))
    else:  # one series: the estimator's threads over its queries
        workers = 1
        estimator_params = {**estimator_params, "n_jobs": n_jobs}
    params = _setting({**estimator_params, "unit": unit}, time_x)
    bar = None if progress is False else progress_bar(len(series), progress, "third_derivative")
    try:
        return _derivatives(
            coord, Y, series, nan_policy, params, bands, 0.95 if level is None else level,
            workers, bar, noun=noun, zone_attrs=zone_attrs, min_distinct=min_distinct,
            stacklevel=stacklevel,
        )  # fmt: skip
    finally:
        if bar is not None:
            bar.close()


def _grouped(
    gb: SeriesGroupBy | DataFrameGroupBy,
    x: Any,
    unit: str | None,
    nan_policy: str,
    bands: tuple[str, ...],
    level: float | None,
    n_jobs: int | None,
    progress: bool | None,
    estimator_params: dict[str, Any],
) -> Any:
    """:func:`third_derivative` of a groupby: every group of every column on its own."""
    data = gb.obj
    single = isinstance(gb, SeriesGroupBy)
    frame = data.to_frame() if single else _selected(gb)
    if len(data) == 0:
        raise ValueError("the grouped data have no rows: a third derivative needs samples")
    levels = [name for name in data.index.names if name is not None]
    if x is None:
        if isinstance(data.index, pd.MultiIndex):
            raise ValueError(
                f"the index has levels {data.index.names}: name the one that holds the "
                f"coordinates, e.g. x={levels[-1] if levels else 'df[...]'!r}"
            )
        coord, time_x = coordinates(data.index, unit, "the index"), is_time(data.index)
    elif np.ndim(x) == 0 and _is_level(data, x) and (single or not _is_column(data, x)):
        values = data.index.get_level_values(x)
        coord, time_x = coordinates(values, unit, f"index level {x!r}"), is_time(values)
    elif np.ndim(x) == 0 or (not single and _is_column(data, x)):
        parent = _parent_frame(gb) if single else data
        if parent is None or not _is_column(parent, x):
            where = f"in {list(parent.columns)[:10]}" if parent is not None else "with it"
            raise ValueError(
                f"x={x!r} is a single value, but no column {x!r} of the grouped frame comes "
                f"{where}; pass the coordinates (x=df[{x!r}]), or group a frame that holds "
                f"that column: df.groupby(key)[[{x!r}, ...]]"
            )
        coord = _column_coordinates(parent, x, unit)[0]
        time_x = is_time(parent[x])
        if not single:
            frame = frame.loc[:, [not _same_label(c, x) for c in frame.columns]]
    else:
        coord, time_x = coordinates(x, unit, "x"), is_time(x)
        if len(coord) != len(data):
            raise ValueError(
                f"length mismatch: the grouped data have {len(data)} rows but x has {len(coord)}"
            )
    if frame.shape[1] == 0:
        raise ValueError("the groupby selects no column to differentiate (besides keys and x)")
    labels = list(frame.columns)
    try:
        Y = _samples(frame)
    except ValueError as exc:
        hint = "select the columns to differentiate: df.groupby(key)[[...]]"
        raise ValueError(f"{exc}; {hint}") from None
    groups = [(key, np.asarray(pos, dtype=np.intp)) for key, pos in gb.indices.items()]
    groups = [(key, pos) for key, pos in groups if len(pos)]
    if not groups:
        raise ValueError("the groupby has no group with rows (are all keys NaN?)")
    series = [
        (f"group {key!r}" + ("" if len(labels) == 1 else f", column {label!r}"), pos, j)
        for key, pos in groups
        for j, label in enumerate(labels)
    ]
    values, info, extra = _run(
        coord, Y, series, nan_policy, bands, level, time_x, unit, n_jobs, progress,
        estimator_params, noun="series", zone_attrs="[group][label]", min_distinct=MIN_DISTINCT,
        stacklevel=5,
    )  # fmt: skip
    attrs = {
        key: {label: dict(info[g * len(labels) + j]) for j, label in enumerate(labels)}
        for g, (key, _) in enumerate(groups)
    }

    def wrap(arr: FloatArray) -> pd.Series | pd.DataFrame:
        if single:
            res: pd.Series | pd.DataFrame = pd.Series(arr[:, 0], index=data.index, name=data.name)
        else:
            res = pd.DataFrame(arr, index=data.index, columns=frame.columns)
        res.attrs["sph3learn"] = attrs
        return res

    if not bands:
        return wrap(values)
    return (wrap(values), *(wrap(extra[b]) for b in bands))


def _is_level(data: pd.Series | pd.DataFrame, x: Any) -> bool:
    """Whether ``x`` names a level of ``data``'s index."""
    try:
        return x is not None and x in [name for name in data.index.names if name is not None]
    except (TypeError, ValueError):
        return False


def _selected(gb: DataFrameGroupBy) -> pd.DataFrame:
    """The grouped columns without the keys, as ``transform`` sees them."""
    selected = getattr(gb, "_obj_with_exclusions", None)  # pandas' own view
    if isinstance(selected, pd.DataFrame):
        return selected
    exclusions = getattr(gb, "exclusions", frozenset())
    return gb.obj.loc[:, [c not in exclusions for c in gb.obj.columns]]


def _parent_frame(gb: SeriesGroupBy) -> pd.DataFrame | None:
    """The frame a ``df.groupby(key)[col]`` was taken from, if pandas keeps it, else ``None``.

    Only a frame with the column's rows (same length and index) is returned, so
    that its columns are row-aligned with the grouped column.
    """
    grouper = getattr(gb, "_grouper", None)
    for grouping in getattr(grouper, "groupings", ()):
        parent = getattr(grouping, "obj", None)
        if (
            isinstance(parent, pd.DataFrame)
            and len(parent) == len(gb.obj)
            and parent.index.equals(gb.obj.index)
        ):
            return parent
    return None


def _same_label(label: Any, x: Any) -> bool:
    try:
        return bool(label == x)
    except (TypeError, ValueError):
        return False


def _is_column(obj: pd.Series | pd.DataFrame, x: Any) -> bool:
    """Whether ``x`` is a column label of a DataFrame ``obj`` (a tuple label included)."""
    if not isinstance(obj, pd.DataFrame) or not isinstance(x, Hashable):
        return False
    try:
        return x in obj.columns
    except (TypeError, ValueError):
        return False


def _column_coordinates(
    obj: pd.Series | pd.DataFrame, x: Any, unit: str | None
) -> tuple[FloatArray, pd.DataFrame]:
    """``x`` a column label: that column's coordinates and the frame without it."""
    if not isinstance(obj, pd.DataFrame):
        raise ValueError(
            f"x={x!r} is a single value: pass coordinates (one per row), or a column label "
            "with a DataFrame obj"
        )
    hits = [j for j, label in enumerate(obj.columns) if _same_label(label, x)]
    if len(hits) == 0:
        shown = ", ".join(map(str, obj.columns[:10])) + (", ..." if obj.shape[1] > 10 else "")
        raise ValueError(f"no column {x!r} in obj to use as x; columns are {shown}")
    if len(hits) > 1:
        raise ValueError(
            f"column {x!r} appears {len(hits)} times in obj; rename the copies to use it as x"
        )
    rest = np.ones(obj.shape[1], dtype=bool)
    rest[hits[0]] = False
    return coordinates(obj.iloc[:, hits[0]], unit, f"column {x!r}"), obj.iloc[:, rest]


__all__ = ["third_derivative"]
