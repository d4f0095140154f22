"""The many-series engine: f''' of many series, each fitted on its own, in one or more processes.

Face-neutral: NumPy arrays in (the coordinates ``x``, a 2-D ``Y`` whose
columns hold the series, the estimator's parameters), NumPy arrays out, no
pandas.  The pandas face (:func:`sph3learn.third_derivative`, its groupby
included), the CLI and any other face that fits many series call
:func:`series_derivatives`, or :func:`derivative_columns` for one series per
column.  Each series gets its own fit, so with ``h="auto"`` each gets its own
smoothing length.  At a fixed numeric ``h`` and ``degree``
(``scheme="corrected"``) the weights depend on ``x`` only: the series sampled
at the same ``x`` share one fitted model of those positions
(:func:`~sph3learn.schemes.shared.shared_model`), whose linear map
(:meth:`~sph3learn.schemes.model.Model.operator`, cached in the model) is
applied as one sparse product to all of them.  Its f''' is the estimator's,
and its warnings (duplicates, gaps, span, widened ``h``) are the estimator's
words, shown once per kind for all the series.  With ``n_jobs`` the work is
spread over :func:`worker_count` worker processes: no more than there are
batches of series or cores to run them.
"""

from __future__ import annotations

import functools
import re
import warnings
from collections.abc import Callable, Hashable, Iterator
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy import sparse

from . import _validation as V
from ._params import check_params
from .exceptions import Sph3learnWarning
from .local.windows import TAPER
from .parallel import available_cores, one_blas_thread, resolve_n_jobs
from .schemes.diagnostics import END_DOUBT, END_VARIANCE
from .schemes.model import Model, default_order, fit_model
from .schemes.shared import MODEL_MEMO_SIZE, shared_model, shares_weights

FloatArray = NDArray[np.float64]
Series = tuple[str, NDArray[np.intp], int]
"""One series: its name (for messages), its rows of ``Y`` and ``x``, its column of ``Y``."""
Member = tuple[int, NDArray[np.intp], int]
"""A series in a unit: its index in the series, its rows (as fitted), its column of ``Y``."""

PREDICT_CHUNK = 20_000
"""Queries per ``predict`` call between progress reports."""
MAX_WEIGHT_ENTRIES = 20_000_000
"""Largest weight matrix (non-zeros) built for the shared-x path; wider
windows of long series are predicted directly, never as a dense-in-effect matrix."""
BANDS = ("std", "lower", "upper")
"""What :func:`derivative_columns` can add: the standard error of ``predict``
(``return_std=True``) and the bounds of ``predict_interval``."""
WORK_PER_WORKER = 10_000
"""Points of automatically chosen series per worker process (a point at a fixed setting
counts :data:`FIXED_POINT_WORK`): below it a cold pool's start-up (about a second,
each worker importing NumPy and SciPy) costs more than the fits it would share
(measured: benchmarks/pool_startup.py)."""

FIXED_POINT_WORK = 0.1
"""The work of a point fitted at a fixed setting, in points of the automatic choice."""

CHUNKS_PER_WORKER = 8
"""Batches of series per worker process when the series are spread over processes:
few enough that dispatch and pickling stay small beside the fits, enough to even
out series of unequal cost and a core shared with other work, and to report
progress."""
_NUMBER = re.compile(r"[-+]?\d+(?:\.\d*)?(?:[eE][-+]?\d+)?")


def weight_matrix(
    x: FloatArray, queries: FloatArray, h: float, degree: int, window: str = "triweight"
) -> sparse.csr_array:
    """Sparse ``W`` with ``W @ f`` the corrected scheme's f''' at ``queries`` (fixed setting).

    ``x`` may be unsorted and hold duplicates, merged as
    :class:`~sph3learn.ThirdDerivativeEstimator` merges them.  Shape ``(Q, n)``.
    It is the linear map of the fitted model of ``x`` alone
    (:func:`~sph3learn.schemes.shared.shared_model`,
    :meth:`~sph3learn.schemes.model.Model.operator`), whose warnings are issued
    here; ``queries`` are checked as ``predict`` checks them.  With at most
    :data:`~sph3learn.local.window1d.THIN_MIN_PARTICLES` distinct ``x`` the
    weights do not depend on ``f``; above it exact data are thinned, which only
    a fit on ``f`` can decide (a ``ValueError`` here).

    Examples
    --------
    >>> import numpy as np
    >>> x = np.linspace(0.0, 1.0, 11)
    >>> W = weight_matrix(x, np.array([0.0, 0.5]), h=0.3, degree=4)
    >>> W.shape, np.round(W @ x**3, 8) + 0.0
    ((2, 11), array([6., 6.]))
    """
    model = shared_model(x, {"h": h, "degree": degree, "window": window})
    model.issue_warnings(stacklevel=2)
    return model.operator(model.queries(queries)).matrix()


def _shares_weights(params: dict[str, Any], x: FloatArray) -> bool:
    """Whether a series at ``x`` takes the shared-x path: one model of ``x`` alone, and
    its linear map (:meth:`~sph3learn.schemes.model.Model.operator`) for every series there.

    Decided before any fit, from the setting and ``x`` only, so that the units
    are formed here and fitted in workers: a fixed ``(h, degree)`` of the
    corrected scheme (a model linear in ``y``,
    :meth:`~sph3learn.schemes.model.Model.linear_reason`), at most
    :data:`~sph3learn.local.window1d.THIN_MIN_PARTICLES` samples (above it
    exact data are thinned, which the samples decide) and a sparse-enough map
    (:data:`MAX_WEIGHT_ENTRIES`).
    """
    if not shares_weights(params, len(x)) or len(x) < 2:
        return False
    span = float(x.max() - x.min())
    width = min(len(x), 2 * TAPER * params["h"] / span * len(x)) if span > 0 else len(x)
    return len(x) * width <= MAX_WEIGHT_ENTRIES


def _kept(positions: int) -> bool:
    """Whether the shared-x models of a call's ``positions`` distinct ``x`` are worth keeping.

    :func:`~sph3learn.schemes.shared.shared_model` keeps the last
    :data:`~sph3learn.schemes.shared.MODEL_MEMO_SIZE` models: beyond that a call's
    lone series (one per ``x``, such as trajectories each sampled at its own
    times) would only push each other out, and a repeated call would find none
    of them.  Those series are fitted as the estimator fits them
    (:func:`~sph3learn.schemes.model.fit_model` on their samples, then
    :meth:`~sph3learn.schemes.model.Model.evaluate`): the same checks and
    warnings, ``predict``'s own numbers, and no reusable map built.
    """
    return positions <= MODEL_MEMO_SIZE


def _entry(model: Model) -> dict[str, Any]:
    """A shared-x series' ``h``, ``degree``, ``noise_std`` and ``end_zone``, as its
    estimator reports them (no noise level: the shared map never reads the samples)."""
    degree = model.scheme.degree
    return {
        "h": model.h_used(),
        "degree": degree if degree is None else int(degree),
        "noise_std": None,
        "end_zone": model.end_zone(),
    }


@dataclass(frozen=True)
class _Unit:
    """One piece of work: a series fitted on its own, or equal-x series stacked.

    ``fast``: the shared-x path (:func:`_shares_weights`), ``y`` of shape ``(n, m)``
    for ``m`` series at the same sorted ``x``; else one series, ``y`` of shape ``(n,)``.
    """

    x: FloatArray
    y: FloatArray
    fast: bool
    names: tuple[str, ...] = ()
    """How an error names each member (empty: a lone series, not named)."""
    keep: bool = True
    """On the shared-x path: the model of ``x`` alone and its map, kept for reuse
    (:func:`~sph3learn.schemes.shared.shared_model`); ``False`` for a lone series
    among more distinct ``x`` than are kept (:func:`_kept`): its own model, evaluated."""


@dataclass
class _Done:
    """What a worker returns for one :class:`_Unit`."""

    values: FloatArray | None = None
    extra: dict[str, FloatArray] = field(default_factory=dict)
    info: list[dict[str, Any]] = field(default_factory=list)
    in_zone: int = 0
    zoned: int = 0
    warned: list[tuple[type[Warning], str]] = field(default_factory=list)


class _MemberError(Exception):
    """A ``ValueError`` of one member of a unit, carried to the caller to be named."""

    def __init__(self, member: int, exc: ValueError) -> None:
        super().__init__(str(exc))
        self.member = member


def _shared_x(unit: _Unit, params: dict[str, Any]) -> _Done:
    """f''' of the series of a shared-x unit: one model's map, or a lone series' own model.

    Either way the model is :func:`~sph3learn.schemes.model.fit_model`'s, with
    the estimator's fit-time checks, and its warnings are issued here (for
    :func:`_fit_units` to record and show once for all series).
    """
    m = unit.y.shape[1]
    try:
        if unit.keep:
            h, degree = float(params["h"]), int(params["degree"])
            for j in range(m):
                try:  # the samples' checks, as fit makes them (the model saw x alone)
                    V.check_scales(unit.x[:, None], unit.y[:, j], h, degree, "x")
                except ValueError as exc:
                    raise _MemberError(j, exc) from exc
            model = shared_model(unit.x, params)
            values = model.operator(unit.x).apply(unit.y)  # every row, duplicates included
        else:
            model = fit_model(unit.x, unit.y[:, 0], params)
            values = model.evaluate(model.queries(unit.x)).values[:, 0, :]
    except ValueError as exc:  # of the shared x: named by the first series at it
        raise _MemberError(0, exc) from exc
    model.issue_warnings()
    entry = _entry(model)
    doubtful = model.ends_doubtful()  # per column of the model: one, or one per series
    zone = entry["end_zone"] if doubtful.any() else None
    in_zone = 0 if zone is None else int(np.sum((unit.x < zone[0]) | (unit.x > zone[1])))
    zoned = 0 if not in_zone else (m if len(doubtful) == 1 else int(doubtful.sum()))
    return _Done(
        values=values, info=[dict(entry) for _ in range(m)], in_zone=zoned * in_zone, zoned=zoned
    )


def _noise(model: Model) -> float:
    """The series' noise level, as the estimator's ``noise_std_`` reports it."""
    return float(model.noise_std()[0])


def _fit_unit(
    unit: _Unit,
    params: dict[str, Any],
    bands: tuple[str, ...],
    level: float,
    report: Callable[[float], None] | None,
) -> _Done:
    """f''' (and the ``bands``) of one unit at its own ``x``: the model's own numbers."""
    if unit.fast:
        return _shared_x(unit, params)
    x, n = unit.x, len(unit.x)
    try:
        with one_blas_thread():
            model = fit_model(x, unit.y, params)
        model.issue_warnings()  # recorded by the caller, shown once for all series
        model.frame.warned["ends"] = True  # one ends warning for all series, by the caller
        q = model.queries(x)
        values = np.empty(n)
        extra = {b: np.empty(n) for b in bands}
        for lo in range(0, n, PREDICT_CHUNK):
            part = slice(lo, lo + PREDICT_CHUNK)
            with one_blas_thread():
                f3, std = model.predict(q[part], return_std="std" in bands)
                values[part] = f3[:, 0]
                if std is not None:
                    extra["std"][part] = std[:, 0]
                if "lower" in bands or "upper" in bands:
                    lower, upper = model.interval(q[part], level)
                    for name, bound in (("lower", lower), ("upper", upper)):
                        if name in extra:
                            extra[name][part] = bound[:, 0]
            if report is not None:
                report(min(n, lo + PREDICT_CHUNK) / n)
    except ValueError as exc:
        raise _MemberError(0, exc) from exc
    info = {**_entry(model), "noise_std": _noise(model)}
    zone = info["end_zone"] if model.ends_doubtful().any() else None
    in_zone = 0 if zone is None else int(np.sum((x < zone[0]) | (x > zone[1])))
    return _Done(values=values, extra=extra, info=[info], in_zone=in_zone, zoned=int(in_zone > 0))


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
    done: list[_Done] = []
    for i, unit in enumerate(units):
        step = None if report is None else functools.partial(report, i)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", Sph3learnWarning)  # others: the usual filters
            try:
                res = _fit_unit(unit, params, bands, level, step)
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


def worker_count(n_jobs: int, tasks: int, local: bool = True) -> int:
    """Worker processes for ``tasks`` pieces of work: ``min(n_jobs, tasks, cores)``.

    loky starts every worker it is asked for at once, with or without work for
    it, and each one imports sph3learn (seconds); workers beyond the tasks sit
    idle and workers beyond the cores only share them, so neither is started.

    Parameters
    ----------
    n_jobs : int
        Resolved ``n_jobs`` (:func:`~sph3learn.parallel.resolve_n_jobs`), at least 1.
    tasks : int
        Independent pieces of work (here: units of series, batched in order).
    local : bool, default=True
        Whether the workers run on this machine (loky, multiprocessing), and
        so are bounded by :func:`available_cores`; a distributed joblib backend
        (Dask) is bounded by ``n_jobs`` and ``tasks`` only.

    Returns
    -------
    int
        At least 1; 1 means in this process, without a pool.

    Examples
    --------
    >>> worker_count(8, 1), worker_count(8, 4, local=False)
    (1, 4)
    >>> worker_count(8, 4) == min(4, available_cores())
    True
    """
    bound = min(n_jobs, tasks)
    if local:
        bound = min(bound, available_cores())
    return max(1, bound)


def _process_pool(n_jobs: int, tasks: int) -> tuple[int, str | None]:
    """Workers for ``tasks`` units and the joblib backend to run them on (``None``: the active one).

    The active backend is a ``joblib.parallel_config``'s, else loky.  A
    threading one is replaced by loky: threads would hold the GIL in the fits
    and share the warnings filters.
    """
    from joblib.parallel import BACKENDS, get_active_backend

    backend = get_active_backend(prefer="processes")[0]
    threads = bool(getattr(backend, "uses_threads", False))
    local = threads or isinstance(backend, (BACKENDS["loky"], BACKENDS["multiprocessing"]))
    return worker_count(n_jobs, tasks, local), "loky" if threads else None


def _fit_all(
    units: list[_Unit],
    params: dict[str, Any],
    bands: tuple[str, ...],
    level: float,
    n_jobs: int,
    progress: Callable[[float], None] | None,
) -> Iterator[tuple[int, _Done]]:
    """Each unit's index and result, in order: in worker processes, or in this one.

    With more than one worker (:func:`worker_count`) the units are split into
    contiguous batches (:data:`CHUNKS_PER_WORKER` per worker) fitted in joblib
    worker processes; the result is the serial one.  ``progress(fraction)`` of
    the points done, per unit serially and per batch in workers.
    """
    costs = [len(unit.x) for unit in units]
    starts = np.cumsum([0, *costs])
    total = max(int(starts[-1]), 1)
    per_point = 1.0 if "auto" in (params["h"], params["degree"]) else FIXED_POINT_WORK
    work = per_point * sum(len(unit.x) for unit in units if not unit.fast)
    tasks = min(len(units), int(work // WORK_PER_WORKER))  # a pool must pay its start-up
    workers, backend = _process_pool(n_jobs, tasks) if n_jobs > 1 else (1, None)
    if workers > 1:
        from joblib import Parallel, delayed

        batches = _split(costs, min(len(units), workers * CHUNKS_PER_WORKER))
        run = Parallel(n_jobs=workers, backend=backend, prefer="processes", return_as="generator")
        results = run(delayed(_fit_units)(units[lo:hi], params, bands, level) for lo, hi in batches)
        for (lo, hi), part in zip(batches, results):
            yield from enumerate(part, start=lo)
            if progress is not None:
                progress(float(starts[hi]) / total)
        return

    def report(u: int, fraction: float) -> None:
        assert progress is not None
        progress((float(starts[u]) + fraction * costs[u]) / total)

    yield from enumerate(
        _fit_units(units, params, bands, level, None if progress is None else report)
    )


def _finite_samples(
    name: str, rows: NDArray[np.intp], y: FloatArray, nan_policy: str
) -> tuple[NDArray[np.intp], FloatArray]:
    """A series' rows and samples without its NaN (``nan_policy="omit"``), checked finite."""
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
            f"{name} contains inf (first at row {rows[inf][0]}); remove or fill non-finite values"
        )
    return rows, y


def _units(
    x: FloatArray,
    Y: FloatArray,
    series: list[Series],
    nan_policy: str,
    params: dict[str, Any],
    bands: tuple[str, ...],
    min_distinct: int,
) -> tuple[list[_Unit], list[list[Member]]]:
    """The units of work and the series each one holds, every series checked before any fit.

    Series on the shared-x path (:func:`_shares_weights`) are stacked by their
    sorted ``x`` (one model, one map, one product for all of them); the others
    are a unit each.
    """
    units: list[_Unit] = []
    members: list[list[Member]] = []
    stacks: dict[bytes, tuple[int, FloatArray, list[FloatArray]]] = {}
    for s, (name, rows, col) in enumerate(series):
        rows, y = _finite_samples(name, rows, Y[rows, col], nan_policy)
        xs = x[rows]
        if min_distinct and len(xs) and (distinct := len(np.unique(xs))) < min_distinct:
            raise ValueError(
                f"{name} has {distinct} distinct x value(s): a third derivative needs at least "
                f"{min_distinct}; drop that group or merge it with another"
            )
        if not bands and _shares_weights(params, xs):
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
    keep = _kept(len(stacks))
    for u, xs, ys in stacks.values():
        units[u] = _Unit(xs, np.column_stack(ys), True, keep=keep or len(ys) > 1)
    if len(series) > 1:
        units = [
            replace(unit, names=tuple(series[s][0] for s, _, _ in members[u]))
            for u, unit in enumerate(units)
        ]
    return units, members


def series_derivatives(
    x: FloatArray,
    Y: FloatArray,
    series: list[Series],
    nan_policy: str,
    params: dict[str, Any],
    bands: tuple[str, ...],
    level: float,
    n_jobs: int,
    progress: Callable[[float], None] | None,
    noun: str = "column(s)",
    zone_attrs: str = "[label]",
    min_distinct: int = 0,
    stacklevel: int = 2,
) -> tuple[FloatArray, list[dict[str, Any]], dict[str, FloatArray]]:
    """f''' of each series ``(name, rows, col)``: ``Y[rows, col]`` at ``x[rows]``.

    Parameters
    ----------
    x : ndarray (n,)
        Coordinates of the rows of ``Y`` (finite floats, in any order).
    Y : ndarray (n, k)
        Samples; each series takes some rows of one column.
    series : list of (str, ndarray of int, int)
        Each series' name (messages and warnings name it), rows and column.
    nan_policy : {"raise", "omit"}
        What a NaN sample of a series means.
    params : dict
        The estimator's parameters, checked (:func:`checked_setting`).
    bands : tuple of str
        Of :data:`BANDS`: also the standard error and/or the interval bounds.
    level : float
        The intervals' confidence level.
    n_jobs : int
        Resolved ``n_jobs``: the series are fitted in at most this many worker
        processes, and in no more than :func:`worker_count` allows (``1``: in
        this process).
    progress : callable, optional
        ``progress(fraction)`` as the work advances.
    noun, zone_attrs, min_distinct, stacklevel
        How warnings name the series and their end zones; the fewest distinct
        ``x`` a series may have (``0``: not checked here); the warnings'
        ``stacklevel`` from this function.

    Returns
    -------
    values : ndarray (n, k)
        ``Y``'s shape, NaN where no series (or a NaN sample) fills it.
    info : list of dict
        Per series, the ``h``, ``degree``, ``noise_std`` and ``end_zone`` used.
    extra : dict of str to ndarray (n, k)
        The requested ``bands``.
    """
    n, k = Y.shape
    out = np.full((n, k), np.nan)
    extra = {b: np.full((n, k), np.nan) for b in bands}
    units, members = _units(x, Y, series, nan_policy, params, bands, min_distinct)
    info: list[dict[str, Any]] = [{} for _ in series]
    records: list[tuple[int, type[Warning], str]] = []
    in_zone = zoned = 0
    for u, res in _fit_all(units, params, bands, level, n_jobs, progress):
        records.extend(  # the series of a stack warned alike: each is counted
            (s, category, message) for category, message in res.warned for s, _, _ in members[u]
        )
        assert res.values is not None
        for i, (s, rows, col) in enumerate(members[u]):
            out[rows, col] = res.values[:, i] if units[u].fast else res.values
            for b in bands:
                extra[b][rows, col] = res.extra[b]
            info[s] = res.info[i]
        in_zone += res.in_zone
        zoned += res.zoned
    _show_warnings(records, [entry[0] for entry in series], noun, stacklevel + 1)
    if in_zone:
        one = noun.removesuffix("(s)")
        whose = one + ("'" if one.endswith("s") else "'s")
        warnings.warn(
            f"{in_zone} estimates in {zoned} of {len(series)} {noun} lie within their ends' "
            f"zone, where the variance is over {END_VARIANCE:g}x the interior's and the 95% "
            f"interval reaches over {END_DOUBT:.0%} of the typical |f'''| from the estimate "
            f"(each {whose} zone: the "
            f"result's attrs['sph3learn']{zone_attrs}['end_zone'], or the CLI's summary); weigh "
            "them with return_std=True or level=0.95 (CLI: --std), or drop them",
            Sph3learnWarning,
            stacklevel=stacklevel,
        )
    return out, info, extra


def checked_setting(estimator_params: dict[str, Any], time_x: bool) -> dict[str, Any]:
    """The estimator's checked parameters for coordinates already in the time unit.

    ``time_x``: the coordinates are elapsed time, so that ``h`` may be a time
    span, read in ``estimator_params["unit"]`` (:func:`sph3learn._validation.resolve_h`).
    """
    params = check_params(estimator_params, where="third_derivative")
    params["h"] = V.resolve_h(params["h"], params["unit"], time_x)
    params["unit"] = None  # x is already in the time unit
    default_order(params["derivative"], 1)  # 1-D: None or (3,), on the fast path too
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
    Bands need the noise level, so they bypass the shared-x path.
    ``time_x``: ``x`` is elapsed time in ``estimator_params["unit"]`` (seconds by
    default), so that ``h`` may be a time span (:func:`sph3learn._params.check_h`).
    ``workers``: processes the columns are spread over (scikit-learn's reading
    of ``n_jobs``; ``1``: in this process), at most one per column and per
    available core (:func:`worker_count`), while ``estimator_params["n_jobs"]``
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
    params = checked_setting(estimator_params, time_x)
    rows = np.arange(Y.shape[0])
    series = [(f"column {label!r}", rows, j) for j, label in enumerate(labels)]
    return series_derivatives(
        x, Y, series, nan_policy, params, bands, level, resolve_n_jobs(workers), progress,
        stacklevel=3,
    )  # fmt: skip
