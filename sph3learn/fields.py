"""Derivatives of gridded N-D fields along one axis: every line one column of one fit.

A field ``values`` of any shape is sampled on a grid; along ``axis`` it holds
``m = values.size / n`` lines of ``n`` samples at the shared coordinates
``x_1 < ... < x_n``.  :func:`derivative` moves ``axis`` to the front, reshapes
the field to an ``(n, m)`` matrix whose columns are the lines, and fits ONE
:class:`~sph3learn.estimator.ThirdDerivativeEstimator` to it:

* at a fixed ``h`` and degree every line shares one set of weights
  ``w_ij`` (on a uniform grid the interior rows are one stencil, applied to all
  lines by one correlation), so ``d^r f / dx^r (x_i) = sum_j w_ij^(r) f_j`` costs
  what a finite-difference stencil costs;
* with ``h="auto"`` every line gets its own automatic choice (noise level,
  ``h(x)`` and degree per column, :mod:`sph3learn.schemes.columns`), and lines
  that choose alike share one fitted scheme and so one set of weights.  It is
  one fit with ``m`` columns, never ``m`` fits.

Mixed partials.  On a tensor-product grid (``values[i, j] = f(x_i, y_j)``) the
estimate along x is a linear operator ``D_x`` acting on each line, and along y
another ``D_y``; the two act on different indices, so they commute and
``D_y D_x f`` is the mixed-partial estimate ``d^(r+s) f / dx^r dy^s``.  It is
exact whenever both one-dimensional estimates are exact on the lines they
see: for a polynomial ``f`` of degree at most the degree of each fit along each
variable separately (``x^a y^b`` with ``a, b <= degree``), at every node, ends
included.  It is not exact (it carries both axes' truncation errors) for
other smooth ``f``; and it is not available this way on scattered N-D points
or on curvilinear / non-tensor grids, where
:meth:`~sph3learn.estimator.ThirdDerivativeEstimator.predict_partials` fits
the partials jointly.  With ``h="auto"`` the second pass chooses its own
setting on the (smoother, noisier) output of the first: exactness on
polynomials still holds, but the noise of ``D_x f`` is correlated along x, so
its noise level is estimated line by line as usual.

References
----------
.. [1] Yaiche & Zaoui (2021), "New kernel function for the approximation of
   third order derivatives": the moment conditions the corrected scheme
   enforces.
.. [2] Rudy, Brunton, Proctor & Kutz (2017), "Data-driven discovery of partial
   differential equations", Sci. Adv. 3, e1602614: derivatives of gridded
   fields line by line for PDE-FIND.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

__all__ = ["FieldDerivative", "coordinates", "derivative", "end_flags", "field_derivative"]


@dataclass(frozen=True)
class FieldDerivative:
    """Derivatives of a field along one axis with their standard errors.

    Attributes
    ----------
    values : ndarray
        ``values.shape`` of the input (one order) or ``(len(orders), *shape)``.
    std : ndarray
        Standard error of each estimate from the noise alone,
        ``sigma(x) sqrt(sum_j w_j^2)`` (0 on data exact to rounding).
    flagged : ndarray of bool
        Estimates flagged by :func:`end_flags` with ``k = flag_ends``
        (all False without ``flag_ends``).
    scheme : CorrectedScheme or DegreeBlend or ColumnGroups
        The fitted scheme (:mod:`sph3learn.schemes`); its columns are the
        lines in C order of the other axes (with ``h="auto"`` and sampling:
        the sampled lines).
    estimator : ThirdDerivativeEstimator or None
        With ``h="auto"``: the fitted estimator (``h_``, ``degree_``,
        ``end_zone_`` per fitted column); ``None`` for a fixed ``h`` or with
        ``quiet=True``, fitted without the estimator's diagnostics.
    """

    values: FloatArray
    std: FloatArray
    flagged: BoolArray
    scheme: Any
    estimator: Any


def coordinates(x: ArrayLike | float | None, n: int) -> tuple[FloatArray, bool]:
    """The coordinates along the axis, increasing, and whether they were reversed.

    Parameters
    ----------
    x : None, float or array-like of shape (n,)
        ``None``: unit spacing (``0, 1, ..., n-1``); a positive number: the
        spacing ``dx`` (``0, dx, ..., (n-1) dx``); a vector: the coordinates,
        strictly increasing or strictly decreasing, uniform or not.
    n : int
        Number of samples along the axis.

    Returns
    -------
    coords : ndarray (n,)
        Strictly increasing coordinates.
    reversed : bool
        ``x`` was decreasing (the field is read back to front).

    Raises
    ------
    ValueError
        For a non-positive or non-finite spacing, a coordinate vector of the
        wrong length, with NaN, repeated values or not monotonic.
    """
    if x is None:
        return np.arange(n, dtype=np.float64), False
    arr = np.asarray(x, dtype=np.float64)
    if arr.ndim == 0:
        dx = float(arr)
        if not np.isfinite(dx) or dx <= 0:
            raise ValueError(f"the spacing must be a positive finite number, got {dx!r}")
        return dx * np.arange(n, dtype=np.float64), False
    if arr.ndim != 1 or len(arr) != n:
        raise ValueError(
            f"the coordinate vector must have one value per sample along the axis ({n}), "
            f"got shape {arr.shape}"
        )
    if not np.all(np.isfinite(arr)):
        raise ValueError("the coordinate vector holds NaN or infinite values")
    step = np.diff(arr)
    if np.all(step > 0):
        return arr.copy(), False
    if np.all(step < 0):
        return arr[::-1].copy(), True
    raise ValueError(
        "the coordinates must be strictly increasing or strictly decreasing "
        "(no repeated values); sort the field along the axis first"
    )


def end_flags(std: FloatArray, k: float, axis: int = 0) -> BoolArray:
    """The ends' high-variance runs: ``std > k * median(std)``, connected to an end.

    Along each line (``axis``) a node is flagged when its standard error
    exceeds ``k`` times the line's median and every node between it and the
    nearer end of the line is flagged too.  Peaks of ``std`` inside the line
    (where ``h(x)`` narrows around a feature) are informative data, not ends,
    and stay.

    Parameters
    ----------
    std : ndarray
        Standard errors, lines along ``axis``.
    k : float
        The factor, > 1.
    axis : int
        The axis the lines run along.

    Returns
    -------
    ndarray of bool, like ``std``
        False wherever the median is 0 (data exact to rounding).

    Examples
    --------
    >>> std = np.array([90.0, 20.0, 1.0, 30.0, 1.0, 1.0, 1.0, 1.0, 40.0])
    >>> end_flags(std, 10).tolist()
    [True, True, False, False, False, False, False, False, True]
    """
    s = np.moveaxis(std, axis, 0)
    med = np.median(s, axis=0, keepdims=True)
    high = (s > k * med) & (med > 0)
    left = np.cumprod(high, axis=0, dtype=np.int8).astype(bool)
    right = np.cumprod(high[::-1], axis=0, dtype=np.int8)[::-1].astype(bool)
    return np.moveaxis(left | right, 0, axis)


def _orders(order: int | Sequence[int]) -> tuple[list[int], bool]:
    single = np.isscalar(order)
    items = [order] if single else list(order)  # type: ignore[list-item]
    if not items:
        raise ValueError("order is empty: pass one derivative order or several")
    for o in items:
        if isinstance(o, bool) or not isinstance(o, (int, np.integer)) or not 0 <= o <= 3:
            raise ValueError(f"derivative orders are integers 0 to 3, got {order!r}")
    return [int(o) for o in items], single


def derivative(
    values: ArrayLike,
    axis: int = -1,
    x: ArrayLike | float | None = None,
    order: int | Sequence[int] = 3,
    *,
    h: float | str = "auto",
    degree: int | str = "auto",
    flag_ends: float | None = None,
    return_std: bool = False,
    sample_lines: int | None = 16,
    quiet: bool = False,
    **params: Any,
) -> FloatArray | FieldDerivative:
    """f''' (or f, f', f'') along one axis of a gridded array of any shape.

    Every line along ``axis`` is a column of one multi-column fit of the
    corrected scheme (see the module docstring): the local polynomial of
    degree ``p`` fitted by weighted least squares in a window of half-width
    ``h`` around each node gives ``d^r f/dx^r`` as ``sum_j w_ij^(r) f_j`` with
    weights exact for polynomials of degree ``p`` (the discrete moment
    conditions ``sum_j w_ij^(r) (x_j - x_i)^q = r! delta_qr``, ``q <= p``),
    ends included.

    Parameters
    ----------
    values : array-like, any shape with ``shape[axis] >= 4``
        The field; finite values only.
    axis : int, default=-1
        The axis to differentiate along.
    x : None, float or array-like of shape (values.shape[axis],), optional
        ``None``: unit spacing; a number: the spacing; a vector: the
        coordinates (uniform or not, increasing or decreasing).
    order : int or sequence of int, default=3
        Derivative order(s), 0 to 3, all from the same local fits.  Several
        orders stack on a new leading axis.
    h : float or "auto", default="auto"
        Half-width of the local fits, in the units of ``x``; ``"auto"``: each
        line's own choice (noise level, ``h(x)`` and degree).
    degree : int or "auto", default="auto"
        Local polynomial degree (3 to 15).
    sample_lines : int or None, default=16
        ``h="auto"`` on more lines than this: the automatic choice (noise,
        ``h(x)``, degree along x) is made on about ``sample_lines`` lines
        spread evenly over the other axes (one multi-column fit), and every
        line is then estimated from its own samples with the choice of its
        nearest sampled line (nearest along every other axis), lines that
        share a choice sharing its weights.  It assumes neighbouring lines of
        the field are alike, as they are in a smooth field.  ``None``: every
        line its own choice (one multi-column fit too, but the choice costs
        about as much per line as a single-series fit).
    flag_ends : float or None, default=None
        ``k``: estimates whose standard error exceeds ``k`` times the median
        standard error of their line (and order), in the runs connected to
        the line's ends (:func:`end_flags`), are returned as NaN (and
        ``flagged`` in the full result): the high-variance end points, which a
        PDE regression should drop rather than fit.  Only noisy lines flag
        anything (exact lines have zero standard error).
    return_std : bool, default=False
        Return a :class:`FieldDerivative` (values, std, flags, estimator)
        instead of the values alone.
    quiet : bool, default=False
        Fit the scheme without the estimator's fit diagnostics and silence its
        :class:`~sph3learn.exceptions.Sph3learnWarning` (per-line notices such
        as an under-resolved line, clipped outliers, the ends' zone); the
        estimates are the same.
    **params
        Other :class:`~sph3learn.estimator.ThirdDerivativeEstimator`
        parameters (``window``, ``rtol``, ``adapt``, ``outliers``, ``n_jobs``).

    Returns
    -------
    ndarray or FieldDerivative
        The derivative(s), shape ``values.shape`` (or ``(len(order), *shape)``).

    Raises
    ------
    ValueError
        For an axis out of range, a coordinate problem (see
        :func:`coordinates`), NaN or infinite values, fewer than 4 samples
        along the axis, or an order outside 0..3.

    Examples
    --------
    >>> import numpy as np
    >>> from sph3learn.fields import derivative
    >>> x = np.linspace(0.0, 1.0, 21)
    >>> field = np.add.outer(np.arange(3.0), x**3)      # three lines along axis 1
    >>> np.round(derivative(field, axis=1, x=x), 8)[:, [0, 10, 20]]
    array([[6., 6., 6.],
           [6., 6., 6.],
           [6., 6., 6.]])
    """
    from .estimator import ThirdDerivativeEstimator
    from .exceptions import Sph3learnWarning

    orders, single = _orders(order)
    arr = np.asarray(values, dtype=np.float64)
    if arr.ndim == 0:
        raise ValueError("values must have at least one axis, got a scalar")
    if not -arr.ndim <= axis < arr.ndim:
        raise ValueError(f"axis {axis} is out of range for an array of {arr.ndim} dimensions")
    axis = axis % arr.ndim
    n = arr.shape[axis]
    if n < 4:
        raise ValueError(
            f"a third derivative needs at least 4 samples along the axis, got {n} (axis {axis})"
        )
    if arr.size == 0:
        raise ValueError(f"values is empty (shape {arr.shape})")
    if not np.all(np.isfinite(arr)):
        bad = int(np.count_nonzero(~np.isfinite(arr)))
        raise ValueError(
            f"values holds {bad} NaN or infinite entries; lines share one fit, so fill or "
            "drop them first (a 1-D series: sph3learn.third_derivative, nan_policy='omit')"
        )
    if flag_ends is not None and not (np.isfinite(flag_ends) and flag_ends > 1):
        raise ValueError(f"flag_ends must be a number > 1 (k x the median std), got {flag_ends!r}")
    coords, flipped = coordinates(x, n)
    moved = np.moveaxis(arr, axis, 0)
    rest = moved.shape[1:]
    columns = moved.reshape(n, -1)
    if flipped:
        columns = columns[::-1]
    est = ThirdDerivativeEstimator(h=h, degree=degree, **params)
    m = columns.shape[1]
    sampled = None
    if h == "auto" and sample_lines is not None and m > sample_lines:
        sampled = _sample_grid(rest, int(sample_lines))
    with warnings.catch_warnings():
        if quiet:
            warnings.simplefilter("ignore", Sph3learnWarning)
        fitted = columns if sampled is None else columns[:, sampled[0]]
        if h == "auto" and not quiet:
            est.fit(coords, fitted)
            scheme = est.scheme_
        else:  # the scheme alone, without the estimator's fit diagnostics (warnings)
            scheme = _fit_fixed(est, coords, fitted)
            est = None
    if not _local(scheme):
        raise ValueError(f"derivative needs scheme='corrected', got {params.get('scheme')!r}")
    q = coords[:, None]
    alphas = np.array(orders, dtype=np.intp)[:, None]
    need = return_std or flag_ends is not None
    if sampled is None:
        out, std = _evaluate(scheme, q, alphas, need, coords)
    else:
        out, std = _evaluate_sampled(scheme, columns, sampled[1], q, alphas, need, return_std)
    flagged = np.zeros(out.shape, dtype=bool)
    if flag_ends is not None:
        flagged = end_flags(std, float(flag_ends), axis=0)
        out = np.where(flagged, np.nan, out)

    def back(a: NDArray[Any]) -> NDArray[Any]:
        if flipped:
            a = a[::-1]
        a = np.moveaxis(a, 1, 0).reshape(len(orders), n, *rest)  # (T, n, ...)
        a = np.moveaxis(a, 1, axis + 1)
        # a reversed axis reads x decreasing: odd derivatives keep their sign in x
        return a[0] if single else a

    values_out = back(out)
    if not return_std:
        return values_out
    return FieldDerivative(values_out, back(std), back(flagged), scheme, est)


def _fit_fixed(est: Any, coords: FloatArray, columns: FloatArray) -> Any:
    """The scheme of a fixed ``h``: parameters checked as the estimator checks them."""
    from ._params import check_params
    from .parallel import resolve_n_jobs
    from .particles import ParticleSet
    from .schemes import fit_scheme

    checked = check_params(est.get_params())
    return fit_scheme(
        ParticleSet(coords[:, None], columns), checked, resolve_n_jobs(checked["n_jobs"])
    )


def _local(scheme: Any) -> bool:
    from .schemes import ColumnGroups, CorrectedScheme, DegreeBlend

    return isinstance(scheme, (CorrectedScheme, DegreeBlend, ColumnGroups))


def _evaluate(
    scheme: Any, q: FloatArray, alphas: NDArray[np.intp], need: bool, coords: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Values ``(n, T, m)`` and their standard errors (zeros unless ``need``)."""
    op = _cached_operator(scheme, coords, [int(a) for a in alphas[:, 0]])
    if op is not None:
        out, norm = _apply_operator(op, scheme.particles.f, need)
    else:
        result = scheme.evaluate(q, alphas, need_norm=need)
        out, norm = result.values, result.weight_norm
    if not need:
        return out, np.zeros_like(out)
    assert norm is not None
    norm = norm if norm.ndim == 3 else norm[:, :, None]
    profile = getattr(scheme, "noise_profile", None)
    sigma = scheme.noise_std()[None, :] if profile is None else profile.at(coords)
    return out, norm * sigma[:, None, :]


def _sample_grid(rest: tuple[int, ...], target: int) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    """Lines to choose on, spread evenly over the other axes, and each line's nearest.

    The other axes ``rest`` hold the lines; about ``target`` of them are
    sampled on a product lattice (per axis ``c_i`` evenly spaced indices,
    ``prod c_i ~ target``, ``c_i`` in proportion to the axis length).  Each
    line's nearest sampled line is nearest along every axis.

    Returns
    -------
    sample : ndarray of int
        Flat (C-order) indices of the sampled lines.
    nearest : ndarray of int, one per line
        Position in ``sample`` of each line's nearest sampled line.
    """
    sizes = np.array(rest if rest else (1,), dtype=np.float64)
    long = sizes > 1  # singleton axes take one sample and leave the budget to the others
    scale = (target / np.prod(sizes[long])) ** (1.0 / max(int(long.sum()), 1))
    counts = np.where(long, np.clip(np.round(sizes * scale), 1, sizes), 1).astype(int)
    picks = [
        np.unique(np.linspace(0, r - 1, c).round().astype(np.intp))
        for r, c in zip(sizes.astype(int), counts)
    ]
    near = [
        np.abs(np.arange(int(r))[:, None] - pk[None, :]).argmin(axis=1)
        for r, pk in zip(sizes, picks)
    ]
    lattice = tuple(len(pk) for pk in picks)
    grids = np.meshgrid(*picks, indexing="ij")
    shape = tuple(int(r) for r in sizes)
    sample = np.ravel_multi_index(tuple(g.ravel() for g in grids), shape)
    nearest_grids = np.meshgrid(*near, indexing="ij")
    nearest = np.ravel_multi_index(tuple(g.ravel() for g in nearest_grids), lattice)
    return sample.astype(np.intp), nearest.astype(np.intp)


def _column_schemes(scheme: Any, k: int) -> list[Any]:
    """The fitted (sub-)scheme serving each of the ``k`` sampled columns."""
    from .schemes import ColumnGroups

    if not isinstance(scheme, ColumnGroups):
        return [scheme] * k
    out: list[Any] = [None] * k
    for cols, sub in scheme.groups:
        for c in cols:
            out[int(c)] = sub
    return out


def _rebind(scheme: Any, f: FloatArray) -> Any:
    """``scheme``'s setting (h(x), degree along x) on other samples ``f (n, k)``."""
    from dataclasses import replace

    from .schemes import DegreeBlend

    if isinstance(scheme, DegreeBlend):
        parts = [replace(part, particles=part.particles.with_samples(f), noise=None)
                 for part in scheme.parts]  # fmt: skip
        return replace(scheme, particles=scheme.particles.with_samples(f), parts=parts)
    return replace(scheme, particles=scheme.particles.with_samples(f), noise=None)


def _evaluate_sampled(
    scheme: Any,
    columns: FloatArray,
    nearest: NDArray[np.intp],
    q: FloatArray,
    alphas: NDArray[np.intp],
    need: bool,
    scaled: bool = True,
) -> tuple[FloatArray, FloatArray]:
    """Every line evaluated with its nearest sampled line's setting, on its own samples.

    Lines whose nearest samples share one fitted scheme are evaluated together
    (one set of weights).  Standard errors use each line's own noise level
    (:func:`sph3learn.schemes.corrected.estimate_noise`), constant along the line;
    without ``scaled`` the weight norms alone (all :func:`end_flags` needs).
    """
    from .particles import ParticleSet
    from .schemes.corrected import estimate_noise

    per_sample = _column_schemes(scheme, int(nearest.max()) + 1)
    owner = np.array([id(s) for s in per_sample])[nearest]
    n, T, m = len(q), len(alphas), columns.shape[1]
    out = np.empty((n, T, m))
    norm = np.empty((n, T, m)) if need else None
    for key in np.unique(owner):
        lines = np.flatnonzero(owner == key)
        sub = per_sample[int(np.flatnonzero(np.array([id(s) for s in per_sample]) == key)[0])]
        res = _rebind(sub, columns[:, lines]).evaluate(q, alphas, need_norm=need)
        out[:, :, lines] = res.values
        if norm is not None:
            w = res.weight_norm
            norm[:, :, lines] = w if w.ndim == 3 else w[:, :, None]
    if norm is None:
        return out, np.zeros_like(out)
    if not scaled:  # flags only: std / median(std) along a line is norm / median(norm)
        return out, norm
    sigma = estimate_noise(ParticleSet(q, columns), scheme.window)
    return out, norm * sigma[None, None, :]


def _uniform_operator(
    scheme: Any, coords: FloatArray, orders: list[int]
) -> tuple[NDArray[np.intp], NDArray[np.intp], FloatArray, list[Any]] | None:
    """One setting on a uniform grid: the interior stencil and the ends' rows, per order.

    At a fixed ``h`` (no ``h(x)``) on a uniform grid every interior node's
    window holds the same relative positions, so its weights are one stencil
    ``w_k`` (offsets ``-r..r``); only the nodes whose window meets an end need
    their own rows.  Both come from the scheme's own weight matrices
    (:meth:`CorrectedScheme.weights`), at one interior node and at the end
    nodes, so the result equals :meth:`CorrectedScheme.evaluate` to rounding.

    Returns
    -------
    None where it does not apply (``h(x)``, thinning, no grid, few interior
    nodes); else ``(interior, ends, stencil (T, 2r + 1), end_rows)``, the
    last T sparse ``(E, n)`` matrices.
    """
    from .local.convolve1d import interior_nodes
    from .schemes import CorrectedScheme

    p = scheme.particles
    if not isinstance(scheme, CorrectedScheme) or scheme.profile is not None:
        return None
    if scheme.max_neighbours is not None or p.counts is not None or p.grid is None:
        return None
    if len(p.x1) != len(coords) or not np.array_equal(p.x1, coords):
        return None  # positions restored or merged: the general path
    n = len(coords)
    rows, nodes, reach = interior_nodes(coords, coords, float(scheme.h))
    if len(rows) < 3 or reach == 0 or not np.array_equal(rows, nodes):
        return None
    if not np.array_equal(rows, np.arange(rows[0], rows[-1] + 1)):
        return None
    inside = np.zeros(n, dtype=bool)
    inside[rows] = True
    ends = np.flatnonzero(~inside)
    centre = int(rows[len(rows) // 2])
    probe = coords[np.concatenate([[centre], ends])][:, None]
    stencil = np.zeros((len(orders), 2 * reach + 1))
    end_rows = []
    for t, order in enumerate(orders):
        W = scheme.weights(probe, np.array([order], dtype=np.intp)).matrix()
        first = W[[0]].toarray()[0]
        stencil[t] = first[centre - reach : centre + reach + 1]
        if np.abs(first).sum() - np.abs(stencil[t]).sum() > 1e-12 * np.abs(first).sum():
            return None  # the window reaches farther than the grid test said
        end_rows.append(W[1:])  # sparse: dense BLAS crawls on subnormal samples
    return rows, ends, stencil, end_rows


_OPERATORS: dict[tuple[Any, ...], Any] = {}
_OPERATOR_CACHE = 8


def _cached_operator(scheme: Any, coords: FloatArray, orders: list[int]) -> Any:
    """:func:`_uniform_operator`, kept for the last few (grid, setting, orders).

    The weights depend on the positions and the setting only, never on the
    samples, so a second field on the same grid at the same setting reuses them.
    """
    from .schemes import CorrectedScheme

    if not isinstance(scheme, CorrectedScheme) or scheme.profile is not None:
        return None
    key = (
        len(coords), float(coords[0]), float(coords[-1]), hash(coords.tobytes()),
        float(scheme.h), int(scheme.degree), scheme.window, scheme.max_neighbours, tuple(orders),
    )  # fmt: skip
    if key not in _OPERATORS:
        while len(_OPERATORS) >= _OPERATOR_CACHE:
            _OPERATORS.pop(next(iter(_OPERATORS)))
        _OPERATORS[key] = _uniform_operator(scheme, coords, orders)
    return _OPERATORS[key]


def _apply_operator(
    op: tuple[NDArray[np.intp], NDArray[np.intp], FloatArray, list[Any]],
    columns: FloatArray,
    need: bool,
) -> tuple[FloatArray, FloatArray]:
    """``sum_k w_k f_{i+k}`` at the interior nodes and the end rows at the ends."""
    from scipy.ndimage import correlate1d

    rows, ends, stencil, end_rows = op
    n, m = columns.shape
    T = stencil.shape[0]
    out = np.empty((n, T, m))
    lo, hi = int(rows[0]), int(rows[-1]) + 1  # the interior nodes are contiguous
    for t in range(T):
        # correlate1d: sum_k w_k f[i + k - r], the stencil's offsets -r..r
        out[lo:hi, t] = correlate1d(columns, stencil[t], axis=0, mode="nearest")[lo:hi]
        out[ends, t] = end_rows[t] @ columns
    if not need:
        return out, np.zeros((n, T, 1))
    norm = np.empty((n, T, 1))
    norm[rows, :, 0] = np.sqrt(np.sum(stencil**2, axis=1))[None, :]
    norm[ends, :, 0] = np.stack([np.sqrt((e.multiply(e)).sum(axis=1)) for e in end_rows], 1)
    return out, norm


field_derivative = derivative
""":func:`derivative` under its top-level name, ``sph3learn.field_derivative``."""
