"""N-D point clouds on Dask: cells in space with halos, one KD-tree per cell.

The particles (rows of a chunked ``(n, d)`` dask array, or columns of a dask
DataFrame) are assigned to the cells of a product grid,
``edges_a[c_a] <= x_a < edges_a[c_a + 1]`` per axis, the edges at quantiles of
each coordinate over a bounded sample (the outer edges at ``-inf``, ``+inf``,
so every row is the core of exactly one cell).  Cell ``c`` also receives its
halo: every particle inside its box widened by ``R`` per axis.  A cell builds
its own KD-tree over core and halo, evaluates the in-memory fitted model
there (:mod:`._partition`) at its core rows, and sends each value back
to its input row, so the output is aligned with the input rows and chunks.

Support radius.  The fit at ``q`` reads the ``K`` nearest particles (or the
ball of radius ``h``): it equals the in-memory fit when its farthest
neighbour is nearer to ``q`` than the halo box's faces.  ``R`` is planned as
``halo_factor`` times the largest ``K``-th-neighbour distance over the sample
(the ball radius for a float ``h``), and every neighbourhood used, widened or
not, is checked: one that reaches past the halo is a ``ValueError``.

How ``h="auto"`` is chosen: by :func:`~sph3learn.schemes.model.fit_model` (the
one fitted model every face obtains) in memory on the sample, *all* rows when
``n <= max_sample``, so the setting and every estimate are the in-memory ones.
Beyond, the sample is every ``ceil(n / max_sample)``-th row: on exact data the
choice (the degree and ``K`` from the dimension) does not depend on it; on
noisy data ``K`` is chosen at the sample's density, a documented
approximation.  Each task receives the model (it pickles) with a few particles
standing in for the sample.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..local.anchored import ANCHOR_SPACING
from ..particles import ParticleSet
from ..schemes.parts import corrected_fits
from ._partition import (
    Coverage,
    Frame,
    Shipped,
    as_estimator,
    estimate_on_partition,
    fit_sample,
    shipped,
)
from .scattered import MAX_SAMPLE, _settings

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]

CELL_ROWS = 250_000
"""Default core rows per cell."""


def cell_counts(n: int, span: FloatArray, rows: int = CELL_ROWS) -> tuple[int, ...]:
    """Cells per axis: double the axis of the widest cells until ``n / cells <= rows``.

    Examples
    --------
    >>> cell_counts(10**6, np.array([1.0, 1.0, 1.0]))
    (2, 2, 1)
    """
    counts = np.ones(len(span), dtype=np.intp)
    while n / np.prod(counts) > rows:
        width = np.where(span > 0, span, 0.0) / counts
        counts[int(np.argmax(width))] *= 2
    return tuple(int(c) for c in counts)


def _edges(sample: FloatArray, counts: tuple[int, ...]) -> list[FloatArray]:
    """Per axis: ``-inf``, the sample's quantiles, ``+inf``."""
    out = []
    for a, c in enumerate(counts):
        inner = np.quantile(sample[:, a], np.arange(1, c) / c) if c > 1 else np.zeros(0)
        out.append(np.concatenate([[-np.inf], np.unique(inner), [np.inf]]))
    return out


def _cell_index(x: FloatArray, edges: list[FloatArray]) -> IntArray:
    """Flat cell of each row (core assignment)."""
    idx = [np.searchsorted(e, x[:, a], side="right") - 1 for a, e in enumerate(edges)]
    return np.ravel_multi_index(tuple(idx), tuple(len(e) - 1 for e in edges))


def _boxes(edges: list[FloatArray]) -> tuple[FloatArray, FloatArray]:
    """Lower and upper corners ``(C, d)`` of every cell, in flat order."""
    grids = np.meshgrid(*[np.arange(len(e) - 1) for e in edges], indexing="ij")
    idx = np.stack([g.ravel() for g in grids], axis=1)
    lower = np.stack([edges[a][idx[:, a]] for a in range(len(edges))], axis=1)
    upper = np.stack([edges[a][idx[:, a] + 1] for a in range(len(edges))], axis=1)
    return lower, upper


def _split(
    x: FloatArray, y: FloatArray, offset: int, edges: list[FloatArray], R: float
) -> tuple[Any, ...]:
    """One input chunk cut into the pieces of every cell: ``(rows, x, y, core)`` each."""
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    if not np.all(np.isfinite(x)):
        raise ValueError("X contains NaN or infinite coordinates")
    if not np.all(np.isfinite(y)):
        raise ValueError("y contains NaN or infinite values (nan_policy='omit' needs memory)")
    core = _cell_index(x, edges)
    lower, upper = _boxes(edges)
    rows = np.arange(offset, offset + len(x))
    out = []
    for c in range(len(lower)):
        inside = np.all((x >= lower[c] - R) & (x <= upper[c] + R), axis=1)
        sel = np.flatnonzero(inside)
        out.append((rows[sel], x[sel], y[sel], core[sel] == c))
    return tuple(out)


def _cell(
    model: Shipped,
    frame: Frame,
    orders: IntArray,
    lower: FloatArray,
    upper: FloatArray,
    R: float,
    bounds: IntArray,
    pieces: list[tuple[Any, ...]],
) -> tuple[Any, ...]:
    """One cell: its core and halo, the model moved onto them, values at its core rows,
    split by the input chunks ``bounds`` (row ranges)."""
    rows = np.concatenate([p[0] for p in pieces])
    x = np.concatenate([p[1] for p in pieces])
    y = np.concatenate([p[2] for p in pieces])
    core = np.concatenate([p[3] for p in pieces])
    k = None if y.ndim == 1 else y.shape[1]
    if not core.any():
        empty = (np.zeros(0, dtype=np.intp), np.zeros((0,) if k is None else (0, k)))
        return tuple(empty for _ in range(len(bounds) - 1))
    local = ParticleSet(x, y)
    coverage = Coverage(lower - R, upper + R)
    values = estimate_on_partition(model, local, frame, coverage, x[core], orders)
    values = values[:, 0] if k is None else values
    core_rows = rows[core]
    which = np.searchsorted(bounds, core_rows, side="right") - 1
    return tuple((core_rows[which == c], values[which == c]) for c in range(len(bounds) - 1))


def _assemble(start: int, size: int, k: int | None, parts: list[tuple[Any, Any]]) -> FloatArray:
    """One input chunk's output from every cell's values for its rows."""
    out = np.full((size,) if k is None else (size, k), np.nan)
    seen = np.zeros(size, dtype=bool)
    for rows, values in parts:
        out[rows - start] = values
        seen[rows - start] = True
    if not seen.all():  # every row is the core of one cell: a missing row is a bug
        raise RuntimeError(f"{int((~seen).sum())} rows of a chunk received no estimate")
    return out


class PointCloudEstimator:
    """f''' (a third partial) of an N-D point cloud held as chunked dask arrays.

    Parameters
    ----------
    cells : tuple of int or None, default=None
        Cells per axis; ``None``: about :data:`CELL_ROWS` core rows per cell
        (:func:`cell_counts`).
    max_sample : int, default=2_000_000
        Rows the automatic choice may gather in memory (all of them below).
    halo_factor : float, default=1.5
        Halo width over the largest ``K``-th-neighbour distance of the sample
        (or the ball radius of a float ``h``), ``>= 1``.
    **params
        :class:`~sph3learn.ThirdDerivativeEstimator` parameters (``h``,
        ``degree``, ``window``, ``derivative``); ``scheme="corrected"`` only.

    Attributes
    ----------
    model_ : Model
        The fitted model of the sample (:func:`sph3learn.schemes.model.fit_model`,
        as every face obtains it; its warnings were issued by ``fit``).
    estimator_ : ThirdDerivativeEstimator
        The in-memory estimator holding ``model_``, as if fitted on the sample
        (``neighbours_``, ``degree_``, ``h_``).
    halo_ : float
        The halo width ``R``.
    cells_ : tuple of int
        Cells per axis.

    Examples
    --------
    >>> import dask.array as da
    >>> X = np.random.default_rng(0).uniform(0, 1, (3000, 2))
    >>> est = PointCloudEstimator(cells=(2, 2)).fit(da.from_array(X, chunks=1000), X[:, 0] ** 3)
    >>> bool(np.allclose(est.predict().compute(), 6.0))
    True
    """

    def __init__(
        self,
        *,
        cells: tuple[int, ...] | None = None,
        max_sample: int = MAX_SAMPLE,
        halo_factor: float = 1.5,
        **params: Any,
    ) -> None:
        if not (isinstance(max_sample, (int, np.integer)) and max_sample >= 2):
            raise ValueError(f"max_sample must be an integer >= 2, got {max_sample!r}")
        if not (np.isfinite(halo_factor) and halo_factor >= 1.0):
            raise ValueError(f"halo_factor must be a finite number >= 1, got {halo_factor!r}")
        if cells is not None and not all(
            isinstance(c, (int, np.integer)) and c >= 1 for c in cells
        ):
            raise ValueError(f"cells must be positive integers per axis, got {cells!r}")
        self.cells = cells
        self.max_sample = int(max_sample)
        self.halo_factor = float(halo_factor)
        self.params = _settings(params)

    def fit(self, X: Any, y: Any) -> PointCloudEstimator:
        """Choose the setting on the sample, place the cells and plan the halos.

        Parameters
        ----------
        X : dask array of shape (n, d)
            Positions, any order.
        y : dask array of shape (n,) or (n, k)
            Samples (rechunked to ``X``'s rows).

        Returns
        -------
        self
        """
        import dask.array as da

        X = X if isinstance(X, da.Array) else da.asarray(np.asarray(X))
        if X.ndim != 2 or X.shape[1] < 2:
            raise ValueError(
                f"X must have shape (n, d) with d >= 2, got {X.shape}; one-dimensional data: "
                "sph3learn.dask.SortedSeriesEstimator"
            )
        X = X.astype(np.float64).rechunk({1: -1})
        y = y if isinstance(y, da.Array) else da.asarray(np.asarray(y))
        y = y.astype(np.float64)
        if y.ndim not in (1, 2) or y.shape[0] != X.shape[0]:
            raise ValueError(
                f"y must have shape ({X.shape[0]},) or ({X.shape[0]}, k), got {y.shape}"
            )
        y = y.rechunk({0: X.chunks[0]} if y.ndim == 1 else {0: X.chunks[0], 1: -1})
        n, d = X.shape
        step = max(1, -(-n // self.max_sample))
        lower, upper, xs, ys = da.compute(X.min(axis=0), X.max(axis=0), X[::step], y[::step])
        if not (np.all(np.isfinite(lower)) and np.all(np.isfinite(upper))):
            raise ValueError("X contains NaN or infinite coordinates")
        model = fit_sample(xs, ys, self.params, stacklevel=2)
        scheme = model.scheme
        particles = model.particles
        if step > 1:
            scale = (particles.n / n) ** (1.0 / d)  # distances at the whole data's density
        else:
            scale = 1.0
        self.halo_ = self.halo_factor * scale * _reach(scheme, particles)
        n_distinct = particles.n if step == 1 else n
        self.frame_ = Frame(np.asarray(lower), np.asarray(upper), int(n_distinct))
        self.orders_ = np.asarray(model.frame.derivative, dtype=np.intp)
        counts = self.cells or cell_counts(n, np.asarray(upper) - np.asarray(lower))
        if len(counts) != d:
            raise ValueError(f"cells must give one count per axis ({d}), got {counts!r}")
        self.cells_ = tuple(int(c) for c in counts)
        self.edges_ = _edges(xs, self.cells_)
        self.model_, self.scheme_, self.X_, self.y_ = model, scheme, X, y
        self.estimator_ = as_estimator(model, self.params)
        return self

    def predict(self) -> Any:
        """The estimate at every row of ``X``, aligned with its rows and chunks.

        Returns
        -------
        dask array of shape (n,) or (n, k)
        """
        import dask
        import dask.array as da

        if not hasattr(self, "scheme_"):
            raise ValueError("this PointCloudEstimator is not fitted yet; call fit(X, y)")
        X, y = self.X_, self.y_
        sizes = np.array(X.chunks[0])
        bounds = np.concatenate([[0], np.cumsum(sizes)])
        xb = X.to_delayed().ravel()
        yb = y.to_delayed().reshape(len(xb), -1)[:, 0]
        lower, upper = _boxes(self.edges_)
        C = len(lower)
        model = shipped(self.model_, self.frame_)
        pieces = [
            dask.delayed(_split, nout=C, pure=True)(
                xb[i], yb[i], int(bounds[i]), self.edges_, self.halo_
            )
            for i in range(len(xb))
        ]
        cells = [
            dask.delayed(_cell, nout=len(xb), pure=True)(
                model, self.frame_, self.orders_, lower[c], upper[c], self.halo_, bounds,
                [pieces[i][c] for i in range(len(xb))],
            )
            for c in range(C)
        ]  # fmt: skip
        k = None if y.ndim == 1 else y.shape[1]
        out = []
        for i in range(len(xb)):
            task = dask.delayed(_assemble, pure=True)(
                int(bounds[i]), int(sizes[i]), k, [cells[c][i] for c in range(C)]
            )
            shape = (int(sizes[i]),) if k is None else (int(sizes[i]), k)
            out.append(da.from_delayed(task, shape=shape, dtype=np.float64))
        return da.concatenate(out, axis=0)


def _reach(scheme: Any, particles: ParticleSet) -> float:
    """Largest neighbourhood radius over the sample: the ``K``-th-neighbour distance at every
    sample particle (the ball radius for a float ``h``), plus an anchor step if anchored."""
    reach = 0.0
    for s in corrected_fits(scheme):
        if s.radius is not None:
            reach = max(reach, float(s.radius))
            continue
        dist, _ = particles.tree.query(particles.x, k=[int(s.neighbours)])
        far = float(np.max(dist))
        if s.anchored:  # an anchor lies within one lattice diagonal delta of its queries;
            # its K nearest then lie within far + delta of it and far + 2 delta of the query
            far += 2 * ANCHOR_SPACING * float(s.h) * np.sqrt(particles.dim)
        reach = max(reach, far)
    return reach


def fit_predict_frame(df: Any, coords: list[str], values: str | list[str], **kwargs: Any) -> Any:
    """f''' of a point cloud stored as a dask DataFrame (e.g. ``dd.read_parquet``).

    Parameters
    ----------
    df : dask DataFrame
        One row per particle.
    coords : list of str
        The coordinate columns (``d >= 2``).
    values : str or list of str
        The sample column(s).
    **kwargs
        :class:`PointCloudEstimator` parameters.

    Returns
    -------
    dask Series or DataFrame
        Aligned with ``df``'s rows and index (named after ``values``).
    """
    import dask.dataframe as dd

    names = [values] if isinstance(values, str) else list(values)
    both = df[list(coords) + names].to_dask_array(lengths=True)
    X = both[:, : len(coords)]
    y = both[:, len(coords)] if isinstance(values, str) else both[:, len(coords) :]
    out = PointCloudEstimator(**kwargs).fit(X, y).predict()
    if out.ndim == 1:
        return dd.from_dask_array(out, columns=str(values), index=df.index)
    return dd.from_dask_array(out, columns=list(values), index=df.index)
