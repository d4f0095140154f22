"""One huge sorted 1-D series on Dask: partitions with halos, the in-memory setting.

The particles ``x`` (sorted, a chunked dask array) and samples ``y`` (1-D or
``(n, k)``, chunked like ``x`` along the rows) are cut at ``x``'s chunks.
Partition ``i`` (the chunk's particles ``[a_i, b_i]``) receives a halo from
its neighbours: every particle in ``[a_i - R, a_i)`` and ``(b_i, b_i + R]``,
however many chunks that takes.  It predicts f''' at its own particles (or at
the queries falling in ``[a_i, a_{i+1})``) with the in-memory fitted model
moved onto its particles (:mod:`._partition`).

Support radius.  With ``h`` the half-width (the largest of ``h(x)`` with a
profile) the estimate at ``q`` reads the particles within ``TAPER h`` of its
window centre ``c``, which lies within ``h`` of ``q`` (shifted inward within
``h`` of an end), and anchored fits those of the two anchors of ``q``'s cell,
at most one lattice step ``delta <= 0.1 h`` away; so

.. math:: R = \\mathrm{halo\\_factor} \\cdot ((\\mathrm{TAPER} + 1)\\, h_{max} + 0.2\\, h_{min})

suffices unless a window had to be widened (a gap in ``x``).  Every window
the engine used is checked against the halo, and one that reaches past it is a
``ValueError`` (raise ``halo_factor``), never a different number.

How ``h="auto"`` is chosen.  The automatic choice (noise level, ``h`` or
``h(x)``, degree) is made once, in memory, by
:func:`~sph3learn.schemes.model.fit_model` (the one fitted model every face
obtains, its checks and warnings the estimator's), on a bounded sample: *all*
particles when ``n <= max_sample`` (default ``2e6``, 32 MB of float64 ``x``
and ``y``); the model is then the in-memory estimator's and every estimate
equals its ``predict`` to rounding (the same particles, weights and
arithmetic).  Each task receives the model (it pickles) with a few particles
standing in for the sample, and evaluates it moved onto its partition.  Beyond ``max_sample`` the
sample is every ``k``-th particle (``k = ceil(n / max_sample)``, both ends
kept), so the probes, the ladder and ``h(x)`` span the whole range.  On exact
data the choice balances truncation (a function of ``h``) against rounding
over windows thinned to a few dozen particles anyway, so it barely depends on
the density; the thinning cap is recomputed for the whole ``n``.  On noisy
data the sample carries ``1/k`` of the information, ``h`` comes out larger
than in memory, and a warning says so.  (A contiguous run of partitions was
tried first and rejected: on ``sin 2 pi x`` a run over a fifth of the range
chose ``h`` 50x too small, error 4.8e-6 instead of 3e-12.)  A fixed ``h``
involves no choice and is exact at any ``n``.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._params import PARAMETERS
from ..exceptions import Sph3learnWarning
from ..local.estimate import FitSettings
from ..local.window1d import corrected_1d, exact_data_neighbours
from ..local.windows import TAPER
from ..particles import ParticleSet
from ..schemes.model import Model
from ..schemes.parts import rebuild
from ..selection.ladder import noisy_moment_degree
from ..selection.robust import (
    CLIP,
    NEIGHBOURHOOD,
    PILOT_DEGREE,
    SCALE_WINDOW,
    clip_residuals,
    pilot_particles,
)
from ._partition import (
    Coverage,
    Frame,
    Shipped,
    as_estimator,
    estimate_on_partition,
    fit_sample,
    shipped,
    support_radius,
)

FloatArray = NDArray[np.float64]

MAX_SAMPLE = 2_000_000
"""Particles the automatic choice may gather in memory (all of them up to this many)."""

ESTIMATOR_PARAMETERS = tuple(PARAMETERS)


def _chunk_pass(
    x: FloatArray, y: FloatArray, start: int, step: int, total: int
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """A chunk's :func:`_chunk_stats` and its rows of the sample: global rows ``0, step,
    2 step, ...`` and the last row."""
    x, y = np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64)
    rows = np.arange((-start) % step, len(x), step)
    if start + len(x) == total and (total - 1) % step:
        rows = np.r_[rows, len(x) - 1]
    return _chunk_stats(x, y), x[rows], y[rows]


def _chunk_stats(x: FloatArray, y: FloatArray) -> FloatArray:
    """``[first, last, distinct, sorted, finite x, finite y, rows]`` of one chunk."""
    x = np.asarray(x, dtype=np.float64)
    if len(x) == 0:
        return np.array([np.nan, np.nan, 0, 1, 1, 1, 0], dtype=np.float64)
    step = np.diff(x)
    return np.array(
        [
            x[0],
            x[-1],
            1 + np.count_nonzero(step > 0),
            float(np.all(step >= 0)),
            float(np.all(np.isfinite(x))),
            float(np.all(np.isfinite(y))),
            len(x),
        ]
    )


def _as_dask(values: Any, name: str, chunks: Any = None) -> Any:
    import dask.array as da

    arr = values if isinstance(values, da.Array) else da.asarray(np.asarray(values))
    if arr.dtype.kind not in "fiu":
        raise ValueError(f"{name} must be a numeric dask array, got dtype {arr.dtype}")
    arr = arr.astype(np.float64)
    if chunks is not None and arr.chunks[0] != chunks:
        arr = arr.rechunk({0: chunks})
    return arr


def _settings(params: dict[str, Any]) -> dict[str, Any]:
    unknown = set(params) - set(ESTIMATOR_PARAMETERS)
    if unknown:
        raise TypeError(f"unknown parameter(s) {sorted(unknown)}; choose from the estimator's")
    if params.get("scheme", "corrected") != "corrected":
        raise ValueError(
            "the scattered dask path scales out scheme='corrected' only; the gridded schemes "
            "on a chunked array: sph3learn.dask.third_derivative_grid"
        )
    if params.get("nan_policy", "raise") != "raise":
        raise ValueError("nan_policy='omit' is not supported on dask input; drop NaN first")
    return {**params, "n_jobs": 1}


class SortedSeriesEstimator:
    """f''' of one huge sorted 1-D series held as chunked dask arrays.

    Parameters
    ----------
    max_sample : int, default=2_000_000
        Particles the automatic choice may gather in memory (see the module
        docstring: all of them below this many, then the choice equals the
        in-memory one).
    halo_factor : float, default=1.0
        Halo width over the support radius ``(TAPER + 1) h_max + 0.2 h_min`` (>= 1).
    **params
        :class:`~sph3learn.ThirdDerivativeEstimator` parameters (``h``,
        ``degree``, ``window``, ``rtol``, ``adapt``, ``outliers``); only
        ``scheme="corrected"`` and ``nan_policy="raise"``.

    Attributes
    ----------
    model_ : Model
        The fitted model of the sample (:func:`sph3learn.schemes.model.fit_model`,
        as every face obtains it; its warnings were issued by ``fit``); its
        ``report()`` holds the setting, noise and warnings.
    estimator_ : ThirdDerivativeEstimator
        The in-memory estimator holding ``model_``, as if fitted on the sample:
        ``h_``, ``degree_``, ``h_profile_``.
    n_ : int
        Distinct particles of the whole series.
    halo_ : float
        The halo width ``R``.
    sample_step_ : int
        The choice was made on every ``sample_step_``-th particle (1: all of them).

    Examples
    --------
    >>> import dask.array as da
    >>> x = da.linspace(0.0, 1.0, 4001, chunks=1000)
    >>> est = SortedSeriesEstimator(h=0.05, degree=6).fit(x, x**3)
    >>> np.round(est.predict().compute()[[0, 2000, 4000]], 6)
    array([6., 6., 6.])
    """

    def __init__(self, *, max_sample: int = MAX_SAMPLE, halo_factor: float = 1.0, **params: Any):
        if not (isinstance(max_sample, (int, np.integer)) and max_sample >= 2):
            raise ValueError(f"max_sample must be an integer >= 2, got {max_sample!r}")
        if not (np.isfinite(halo_factor) and halo_factor >= 1.0):
            raise ValueError(f"halo_factor must be a finite number >= 1, got {halo_factor!r}")
        self.max_sample = int(max_sample)
        self.halo_factor = float(halo_factor)
        self.params = _settings(params)

    # ------------------------------------------------------------------ fit
    def fit(self, x: Any, y: Any) -> SortedSeriesEstimator:
        """Check ``x`` (sorted, finite), choose the setting on the sample, plan the halos.

        Parameters
        ----------
        x : dask array of shape (n,)
            Sorted positions (ties allowed: duplicates are merged as in memory).
        y : dask array of shape (n,) or (n, k)
            Samples, chunked like ``x`` along the rows (rechunked otherwise).

        Returns
        -------
        self

        Raises
        ------
        ValueError
            For unsorted or non-finite ``x``, non-finite ``y``, mismatched lengths.
        """
        import dask

        x = _as_dask(x, "x")
        if x.ndim != 1:
            raise ValueError(f"x must be one-dimensional (sorted positions), got shape {x.shape}")
        y = _as_dask(y, "y", x.chunks[0])
        if y.ndim not in (1, 2) or y.shape[0] != x.shape[0]:
            raise ValueError(
                f"y must have shape ({x.shape[0]},) or ({x.shape[0]}, k), got {y.shape}"
            )
        xb, yb = x.to_delayed().ravel(), y.to_delayed().reshape(len(x.chunks[0]), -1)[:, 0]
        if y.ndim == 2 and len(y.chunks[1]) > 1:
            y = y.rechunk({1: -1})
            yb = y.to_delayed().reshape(len(x.chunks[0]), -1)[:, 0]
        total = x.shape[0]
        step = max(1, -(-total // self.max_sample))  # the choice's sample: every step-th row
        starts = np.concatenate([[0], np.cumsum(x.chunks[0])])
        # one pass over the data: each chunk's checks and its rows of the sample
        parts = dask.compute(*[
            dask.delayed(_chunk_pass)(a, b, int(starts[i]), step, total)
            for i, (a, b) in enumerate(zip(xb, yb))
        ])  # fmt: skip
        stats = np.array([p[0] for p in parts])
        keep = stats[:, 6] > 0
        if not keep.all():  # empty chunks carry nothing: drop them
            x = _drop_empty(x, keep)
            y = _drop_empty(y, keep)
            stats = stats[keep]
        if not np.all(stats[:, 4]):
            raise ValueError("x contains NaN or infinite values")
        if not np.all(stats[:, 5]):
            raise ValueError("y contains NaN or infinite values (nan_policy='omit' needs memory)")
        first, last = stats[:, 0], stats[:, 1]
        if not np.all(stats[:, 3]) or np.any(first[1:] < last[:-1]):
            bad = int(np.flatnonzero((stats[:, 3] == 0) | np.r_[False, first[1:] < last[:-1]])[0])
            raise ValueError(
                f"x must be sorted in ascending order (chunk {bad} is not, or starts below the "
                "previous chunk's end); sort it first, e.g. with dask.dataframe set_index"
            )
        n = int(stats[:, 2].sum() - np.count_nonzero(first[1:] == last[:-1]))
        if n < 2:
            raise ValueError("too few particles: a third derivative needs several")
        self.x_, self.y_, self.n_ = x, y, n
        self.first_, self.last_ = first, last
        self.rows_ = stats[:, 6].astype(np.intp)
        self.frame_ = Frame(np.array([first[0]]), np.array([last[-1]]), n)
        xs = np.concatenate([p[1] for p in parts])
        ys = np.concatenate([p[2] for p in parts])
        self._choose(xs, ys, step)
        self.halo_ = self.halo_factor * support_radius(self.model_.scheme)
        self._shipped = None
        if self.clip_ is not None and np.any(self.rows_ < CLIP_RANKS):
            raise ValueError(
                f"chunks of x must hold at least {CLIP_RANKS} particles for the outlier clip "
                f"of noisy data (smallest: {int(self.rows_.min())}); rechunk x and y"
            )
        return self

    def _choose(self, xs: FloatArray, ys: FloatArray, step: int) -> None:
        """Fit the model on the sample (issuing its warnings at the caller of ``fit``) and
        keep it, made the whole data's, for the partitions."""
        model = fit_sample(xs, ys, self.params, stacklevel=3)
        _check_unmoved(model.scheme, xs, ys)
        self.clip_ = _clip_plan(self.params, model, self.n_, self.frame_)
        scheme = model.scheme
        if step > 1:
            scheme = _for_whole_data(model, self.n_, self.frame_, step)
        self.model_, self.sample_step_, self.scheme_ = model, step, scheme
        self.estimator_ = as_estimator(model, self.params)
        self._whole = Model(scheme, model.params, model.warnings)  # what the partitions use

    # -------------------------------------------------------------- predict
    def predict(self, queries: Any = None) -> Any:
        """f''' at every particle (aligned with ``x``'s rows and chunks) or at ``queries``.

        Parameters
        ----------
        queries : array-like of shape (Q,), optional
            Positions inside ``[x.min(), x.max()]``, any order, gathered in memory
            (a dask array is computed first).  ``None``: the particles themselves.

        Returns
        -------
        dask array of shape (n,) or (n, k); (Q,) or (Q, k) with ``queries``
        """
        import dask
        import dask.array as da

        if not hasattr(self, "scheme_"):
            raise ValueError("this SortedSeriesEstimator is not fitted yet; call fit(x, y)")
        xb = self.x_.to_delayed().ravel()
        yb = self.y_.to_delayed().reshape(len(xb), -1)[:, 0]
        k = None if self.y_.ndim == 1 else self.y_.shape[1]
        if queries is not None:
            return self._predict_queries(queries, xb, yb, k)
        parts = []
        for i in range(len(xb)):
            task = self._task(i, xb, yb, None)
            shape = (int(self.rows_[i]),) if k is None else (int(self.rows_[i]), k)
            parts.append(da.from_delayed(task, shape=shape, dtype=np.float64))
        del dask
        return da.concatenate(parts, axis=0)

    def _neighbours(self, i: int) -> tuple[list[int], list[int]]:
        """Chunks holding particles of partition ``i``'s left and right halos (with the clip's
        margin: one more chunk each side for its rank margin)."""
        R = self.halo_ + (0.0 if self.clip_ is None else self.clip_.margin)
        left = [j for j in range(i) if self.last_[j] >= self.first_[i] - R]
        right = [j for j in range(i + 1, len(self.first_)) if self.first_[j] <= self.last_[i] + R]
        if self.clip_ is not None:
            left = sorted(set(left) | ({min(left, default=i) - 1} - {-1}))
            after = max(right, default=i) + 1
            right = right + ([after] if after < len(self.first_) else [])
        return left, right

    def _task(self, i: int, xb: Any, yb: Any, queries: FloatArray | None) -> Any:
        import dask

        left, right = self._neighbours(i)
        R = self.halo_
        lower = -np.inf if i == 0 else self.first_[i] - R
        upper = np.inf if i == len(self.first_) - 1 else self.last_[i] + R
        if getattr(self, "_shipped", None) is None:  # one copy in the graph, shared by the tasks
            self._shipped = shipped(self._whole, self.frame_)
        return dask.delayed(_predict_partition, pure=True)(
            self._shipped, self.frame_, self.clip_, lower, upper,
            [xb[j] for j in left], [yb[j] for j in left], xb[i], yb[i],
            [xb[j] for j in right], [yb[j] for j in right], queries,
        )  # fmt: skip

    def _predict_queries(self, queries: Any, xb: Any, yb: Any, k: int | None) -> Any:
        import dask
        import dask.array as da

        q = np.asarray(queries.compute() if hasattr(queries, "compute") else queries, float)
        if q.ndim != 1:
            raise ValueError(f"queries must be one-dimensional, got shape {q.shape}")
        lo, hi = float(self.first_[0]), float(self.last_[-1])
        if not np.all(np.isfinite(q)) or np.any((q < lo) | (q > hi)):
            raise ValueError(
                f"queries must lie inside the data's range [{lo:.6g}, {hi:.6g}]: sph3learn "
                "never extrapolates"
            )
        owner = np.clip(np.searchsorted(self.first_, q, side="right") - 1, 0, len(xb) - 1)
        tasks, rows = [], []
        for i in np.unique(owner):
            sel = np.flatnonzero(owner == i)
            tasks.append(self._task(int(i), xb, yb, q[sel]))
            rows.append(sel)
        out = dask.delayed(_scatter, pure=True)(tasks, rows, len(q), k)
        shape = (len(q),) if k is None else (len(q), k)
        return da.from_delayed(out, shape=shape, dtype=np.float64)


def _within(
    local: ParticleSet, x: FloatArray, y: FloatArray, lower: float, upper: float
) -> ParticleSet:
    """The particles inside the coverage ``[lower, upper]`` (all of them when already so)."""
    if local.x1[0] >= lower and local.x1[-1] <= upper:
        return local
    sel = (x >= lower) & (x <= upper)
    return ParticleSet(x[sel][:, None], y[sel])


CLIP_RANKS = 2 * (SCALE_WINDOW // 2 + NEIGHBOURHOOD // 2) + 8
"""Particles beyond the clip's position margin on each side: the running medians of the
two clip passes (:mod:`sph3learn.selection.robust`) reach this many ranks."""


@dataclass(frozen=True)
class ClipPlan:
    """The outlier clip of noisy data with ``outliers="clip"``, as in memory, per partition.

    In memory :func:`sph3learn.selection.robust.prefit_clip` replaces a sample
    by its pilot fit where the residual stands out; the pilot's half-width is
    ``h_p = 16 span / (n - 1)`` of the *whole* data.  A clipped value at ``x_i``
    depends on the samples within two pilot windows and two running medians:
    within ``margin = 3 TAPER h_p`` (three windows, with the ends' shift) and
    :data:`CLIP_RANKS` ranks of ``x_i``.  Each partition clips its particles
    with the whole data's ``h_p`` over its halo extended by that much, and keeps
    the halo's values: those of the in-memory clip.

    Attributes
    ----------
    h : float
        Pilot half-width of the whole data.
    window : str
        Window of the pilot fits.
    share_grid : bool
        As in memory (every column noisy far above rounding).
    """

    h: float
    window: str
    share_grid: bool

    @property
    def margin(self) -> float:
        """Position margin of the clip's dependence."""
        return 3 * TAPER * self.h

    def apply(
        self, ext: ParticleSet, x_rows: FloatArray, y_rows: FloatArray, lower: float, upper: float
    ) -> ParticleSet:
        """The particles of ``ext`` (built from the rows ``x_rows``, ``y_rows``) inside
        ``[lower, upper]``, with clipped samples."""
        fit = FitSettings(PILOT_DEGREE, self.window, counts=ext.counts)
        x, f, out = ext.x1, ext.f, ext.f
        for _ in range(2):
            pilot = corrected_1d(
                x, out, x, self.h, fit, (0,), need_norm=False, share_grid=self.share_grid
            )
            cleaned = clip_residuals(f, pilot.values[:, 0, :], CLIP, ext.counts)
            if cleaned.moved == 0:
                break
            out = cleaned.f
        inside = (x >= lower) & (x <= upper)
        sel = (x_rows >= lower) & (x_rows <= upper)
        cut = ParticleSet(x_rows[sel][:, None], y_rows[sel])
        assert cut.n == int(inside.sum())
        return cut.with_samples(cleaned.f[inside])


def _clip_plan(params: dict[str, Any], model: Model, n: int, frame: Frame) -> ClipPlan | None:
    """The clip the in-memory fit applied (noisy 1-D data, ``h="auto"``, ``outliers="clip"``)."""
    if params.get("h", "auto") != "auto" or params.get("outliers", "clip") != "clip":
        return None
    noise = model.noise_std()
    if not np.any(noise > 0):
        return None
    span = float(frame.upper[0] - frame.lower[0])
    count = pilot_particles(n)
    if count is None:
        return None
    h = 0.5 * count * span / (n - 1)
    share = noisy_moment_degree(noise, model.particles.f) is not None
    return ClipPlan(h, params.get("window", "triweight"), share)


def _scatter(values: list[FloatArray], rows: list[Any], total: int, k: int | None) -> FloatArray:
    out = np.empty((total,) if k is None else (total, k))
    for v, r in zip(values, rows):
        out[r] = v
    return out


def _drop_empty(arr: Any, keep: Any) -> Any:
    import dask.array as da

    blocks = [arr.blocks[i] for i in np.flatnonzero(keep)]
    return da.concatenate(blocks, axis=0)


def _check_unmoved(scheme: Any, x: FloatArray, y: FloatArray) -> None:
    """Refuse a fit that moved positions (a rounded design restored) or samples (outliers
    clipped): the partitions read the raw data, so their estimates would differ."""
    raw = ParticleSet(x[:, None], y)
    p = scheme.particles
    if p.n != raw.n or not np.array_equal(p.x1, raw.x1):
        raise ValueError(
            "the automatic choice restored a rounded regular design (x moved): the dask path "
            "reads x as stored and would differ; pass x at full precision or a fixed h"
        )


def _for_whole_data(model: Model, n: int, frame: Frame, step: int) -> Any:
    """A setting chosen on every ``step``-th particle, made the whole data's: the thinning cap
    for ``n``, and a warning on noisy data (chosen at ``1/step`` of the density)."""
    if np.any(model.noise_std() > 0):
        warnings.warn(
            f"h was chosen on every {step}-th particle (max_sample): on noisy data that "
            f"sample holds 1/{step} of the information, so h is larger than the in-memory "
            f"choice (by about {step}^(1/(2p+3))) and the estimate smoother; raise "
            "max_sample, or pass a fixed h",
            Sph3learnWarning,
            stacklevel=4,
        )
    mean_spacing = float(frame.upper[0] - frame.lower[0]) / max(n - 1, 1)

    def recap(fit: Any, _: Any) -> Any:
        cap = fit.max_neighbours
        if cap is not None:
            cap = exact_data_neighbours(fit.degree, n)
        if cap is not None and 2 * TAPER * fit.h / mean_spacing <= cap:
            cap = None
        return replace(fit, max_neighbours=cap)

    return rebuild(model.scheme, recap)


def _predict_partition(
    model: Shipped,
    frame: Frame,
    clip: ClipPlan | None,
    lower: float,
    upper: float,
    left_x: list[FloatArray],
    left_y: list[FloatArray],
    core_x: FloatArray,
    core_y: FloatArray,
    right_x: list[FloatArray],
    right_y: list[FloatArray],
    queries: FloatArray | None,
) -> FloatArray:
    """One partition: gather its halo, move the model onto it, predict its own queries."""
    lx = np.concatenate([np.asarray(b, dtype=np.float64) for b in left_x] or [np.zeros(0)])
    ly = np.concatenate(
        [np.asarray(b, dtype=np.float64) for b in left_y] or [np.zeros((0,) + np.shape(core_y)[1:])]
    )
    rx = np.concatenate([np.asarray(b, dtype=np.float64) for b in right_x] or [np.zeros(0)])
    ry = np.concatenate(
        [np.asarray(b, dtype=np.float64) for b in right_y]
        or [np.zeros((0,) + np.shape(core_y)[1:])]
    )
    margin = 0.0 if clip is None else clip.margin
    ranks = 0 if clip is None else CLIP_RANKS
    i0 = max(int(np.searchsorted(lx, lower - margin)) - ranks, 0)
    i1 = min(int(np.searchsorted(rx, upper + margin, side="right")) + ranks, len(rx))
    x = np.concatenate([lx[i0:], np.asarray(core_x, dtype=np.float64), rx[:i1]])
    y = np.concatenate([ly[i0:], np.asarray(core_y, dtype=np.float64), ry[:i1]])
    local = ParticleSet(x[:, None], y)
    if clip is not None:
        local = clip.apply(local, x, y, lower, upper)
    else:
        local = _within(local, x, y, lower, upper)
    coverage = Coverage(np.array([lower]), np.array([upper]))
    q = np.asarray(core_x if queries is None else queries, dtype=np.float64)
    out = estimate_on_partition(model, local, frame, coverage, q[:, None])
    return out[:, 0] if np.ndim(core_y) == 1 else out
