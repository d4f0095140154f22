"""Derivatives of gridded N-D fields along one axis: every line one column of one model.

A field ``values`` of any shape is sampled on a grid; along ``axis`` it holds
``m = values.size / n`` lines of ``n`` samples at the shared coordinates
``x_1 < ... < x_n``.  :func:`derivative` moves ``axis`` to the front, reshapes
the field to an ``(n, m)`` matrix whose columns are the lines, and obtains ONE
fitted model (:mod:`sph3learn.schemes.model`), with the estimator's checks and
warnings:

* at a fixed ``h`` and degree every line shares one set of weights ``w_ij``:
  the model of the positions alone
  (:func:`~sph3learn.schemes.shared.shared_model`, memoised), whose
  :meth:`~sph3learn.schemes.model.Model.operator` is one sparse map per order,
  built once per grid and setting and applied to all lines, so
  ``d^r f / dx^r (x_i) = sum_j w_ij^(r) f_j`` costs what a finite-difference
  stencil costs.  Above :data:`~sph3learn.local.window1d.THIN_MIN_PARTICLES`
  nodes exact lines may be thinned, which the samples decide: there the model
  is fitted on the lines and evaluated;
* with ``h="auto"`` every line gets its own automatic choice (noise level,
  ``h(x)`` and degree per column, :mod:`sph3learn.schemes.columns`), and lines
  that choose alike share one fitted scheme and so one set of weights.  It is
  one fit with ``m`` columns, never ``m`` fits.

Each order is evaluated on its own, as ``predict`` evaluates the third
derivative, so an order's numbers do not depend on the other orders asked
for.  With every line fitted (a fixed setting, or ``sample_lines=None``) they
are ``ThirdDerivativeEstimator(...).fit(x, lines)``'s at every node.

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
    scheme : Scheme
        The fitted scheme (:mod:`sph3learn.schemes`) on the field's samples; its
        columns are the lines in C order of the other axes (with ``h="auto"``
        and sampling: the sampled lines).
    estimator : ThirdDerivativeEstimator or None
        With ``h="auto"``: the fitted estimator (``h_``, ``degree_``,
        ``end_zone_`` per fitted column); ``None`` for a fixed ``h`` or with
        ``quiet=True``.
    model : Model or None
        The fitted model (:mod:`sph3learn.schemes.model`); at a fixed setting
        the model of the positions alone, shared by every field on the grid.
    unit : str or None
        The unit of a time coordinate (datetimes or timedeltas read as elapsed
        time in it); ``None`` for numeric coordinates.
    """

    values: FloatArray
    std: FloatArray
    flagged: BoolArray
    scheme: Any
    estimator: Any
    model: Any = None
    unit: str | None = None

    def report(self) -> dict[str, Any]:
        """The model's :meth:`~sph3learn.schemes.model.Model.report`, with the noise
        level of the fitted lines (``noise_std`` per column of :attr:`scheme`) and
        the time coordinate's ``unit``."""
        if self.model is None:
            raise ValueError("no model: this result was built without one")
        return {**_report(self.model, self.unit), "noise_std": self.scheme.noise_std().copy()}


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


ALL_ORDERS = (0, 1, 2, 3)
"""The derivative orders a field's fit gives: the fit itself and its first three."""


def _orders(order: int | Sequence[int]) -> tuple[list[int], bool]:
    single = np.isscalar(order)
    items = [order] if single else list(order)  # type: ignore[list-item]
    if not items:
        raise ValueError("order is empty: pass one derivative order or several")
    for o in items:
        if isinstance(o, bool) or not isinstance(o, (int, np.integer)) or o not in ALL_ORDERS:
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

    Every line along ``axis`` is a column of one fitted model of the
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
        coordinates (uniform or not, increasing or decreasing).  Datetimes or
        timedeltas are time: the elapsed time in ``unit`` (one of ``**params``;
        default seconds), as on every face, and ``h`` may be a time span
        (``"300ms"``).
    order : int or sequence of int, default=3
        Derivative order(s), 0 to 3, all from the same model (each order
        evaluated on its own).  Several orders stack on a new leading axis.
    h : float, str or "auto", default="auto"
        Half-width of the local fits, in the units of ``x`` (for time ``x``
        also a time span such as ``"2s"``); ``"auto"``: each line's own choice
        (noise level, ``h(x)`` and degree).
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
        Return a :class:`FieldDerivative` (values, std, flags, scheme,
        estimator, model and its report) instead of the values alone.
    quiet : bool, default=False
        Keep the model's warnings (the estimator's fit-time checks: a fit that
        reaches across a gap, an under-resolved line, clipped outliers, a
        widened ``h``) in its report instead of issuing them, and silence the
        :class:`~sph3learn.exceptions.Sph3learnWarning` of the evaluation; the
        estimates are the same.
    **params
        Other :class:`~sph3learn.estimator.ThirdDerivativeEstimator`
        parameters (``window``, ``rtol``, ``adapt``, ``outliers``, ``n_jobs``,
        ``unit``).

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
    return _derivative(
        values, axis, x, order, h=h, degree=degree, flag_ends=flag_ends, return_std=return_std,
        sample_lines=sample_lines, quiet=quiet, memo=False, stacklevel=3, **params,
    )  # fmt: skip


def _derivative(
    values: ArrayLike,
    axis: int,
    x: ArrayLike | float | None,
    order: int | Sequence[int],
    *,
    h: float | str = "auto",
    degree: int | str = "auto",
    flag_ends: float | None = None,
    return_std: bool = False,
    sample_lines: int | None = 16,
    quiet: bool = False,
    memo: bool = False,
    stacklevel: int = 3,
    reports: list[dict[str, Any]] | None = None,
    **params: Any,
) -> FloatArray | FieldDerivative:
    """:func:`derivative`; ``memo``: for faces that ask several orders of one field in
    several calls, the automatic choice memoised on the data
    (:func:`~sph3learn.schemes.shared.memoised_model`) and every order evaluated at
    once and kept in the model (:meth:`~sph3learn.schemes.model.Model.remember`), to
    rounding the numbers of each order evaluated alone; ``stacklevel`` of the model's
    warnings, from here; ``reports``: a list the model's
    :meth:`~sph3learn.schemes.model.Model.report` is appended to (for faces that
    return the values alone)."""
    from . import _validation as V
    from ._params import check_params
    from .exceptions import Sph3learnWarning

    orders, single = _orders(order)
    arr = np.asarray(values, dtype=np.float64)
    if arr.ndim == 0:
        raise ValueError("values must have at least one axis, got a scalar")
    if isinstance(axis, (bool, np.bool_)) or not isinstance(axis, (int, np.integer)):
        raise ValueError(f"axis must be an integer, got {axis!r} ({type(axis).__name__})")
    if not -arr.ndim <= axis < arr.ndim:
        raise ValueError(f"axis {axis} is out of range for an array of {arr.ndim} dimensions")
    axis = int(axis) % arr.ndim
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
    given = {"h": h, "degree": degree, **params}
    checked = check_params(given, where="derivative")  # names and values, before any work
    unit = checked["unit"]
    positions, times, _ = V.time_coordinates(x, unit, "x")  # time x: elapsed time in unit
    x_unit = None if times is None else unit or V.DEFAULT_TIME_UNIT
    if times is not None:
        h_in_x = V.resolve_h(checked["h"], unit, True)  # a time span in unit
        given = {**{k: v for k, v in given.items() if k != "unit"}, "h": h_in_x}
        checked = {**checked, "h": h_in_x, "unit": None}
    coords, flipped = coordinates(positions, n)
    moved = np.moveaxis(arr, axis, 0)
    rest = moved.shape[1:]
    columns = moved.reshape(n, -1)
    if flipped:
        columns = columns[::-1]
    m = columns.shape[1]
    sampled = None
    if h == "auto" and sample_lines is not None and m > sample_lines:
        sampled = _sample_grid(rest, int(sample_lines))
    fitted = columns if sampled is None else columns[:, sampled[0]]
    need = return_std or flag_ends is not None
    alphas = [np.array([[o]], dtype=np.intp) for o in orders]
    with warnings.catch_warnings():
        if quiet:
            warnings.simplefilter("ignore", Sph3learnWarning)
        model, est, shared = _fit_lines(coords, fitted, given, checked, quiet, memo)
        if not quiet:
            model.issue_warnings(stacklevel=stacklevel)
        if reports is not None:
            reports.append(_report(model, x_unit))
        if not model.is_local_fit:
            raise ValueError(f"derivative needs scheme='corrected', got {params.get('scheme')!r}")
        if shared:
            out, std, scheme = _apply_shared(model, columns, orders, need)
        else:
            scheme = model.scheme

            def evaluate(alphas: list[NDArray[np.intp]]) -> tuple[FloatArray, FloatArray]:
                if sampled is None:
                    return _evaluate(model, coords, alphas, need)
                return _evaluate_sampled(
                    model, columns, sampled[1], coords, alphas, need, return_std
                )

            if memo:  # every order in one evaluation, kept for the next calls' orders
                from .schemes.shared import fingerprint

                every = [np.array([[o]], dtype=np.intp) for o in ALL_ORDERS]
                key = ("field", fingerprint(columns), need, return_std)
                out, std = model.remember(key, lambda: evaluate(every))
                pick = [ALL_ORDERS.index(o) for o in orders]
                out, std = out[:, pick], std[:, pick]
            else:
                out, std = evaluate(alphas)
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
    return FieldDerivative(values_out, back(std), back(flagged), scheme, est, model, x_unit)


def _report(model: Any, x_unit: str | None) -> dict[str, Any]:
    """The model's report with the unit of the field's time coordinate (the model is
    fitted on the elapsed time as numbers)."""
    report = model.report()
    return report if x_unit is None else {**report, "unit": x_unit}


def _fit_lines(
    coords: FloatArray,
    columns: FloatArray,
    params: dict[str, Any],
    checked: dict[str, Any],
    quiet: bool,
    memo: bool,
) -> tuple[Any, Any, bool]:
    """The one model of the lines: ``(model, estimator or None, shared)``.

    ``shared``: the model of the positions alone (a fixed setting whose weights no
    sample decides), memoised for every field on the grid.  Else the model fitted
    on the lines, through the estimator (``h="auto"``, to return it), or memoised
    on the data (``memo``).  Its warnings are collected, not issued.  ``params`` as
    given, ``checked`` validated.
    """
    from .estimator import ThirdDerivativeEstimator
    from .parallel import resolve_n_jobs
    from .schemes.model import fit_model
    from .schemes.shared import memoised_model, shared_model, shares_weights

    if shares_weights(checked, len(coords)):
        return shared_model(coords, params), None, True
    if memo:
        return memoised_model(coords, columns, params), None, False
    if checked["h"] == "auto" and not quiet:
        est = ThirdDerivativeEstimator(**params)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # the model keeps them: issued by the caller
            est.fit(coords, columns)
        return est.model_, est, False
    n_jobs = resolve_n_jobs(checked["n_jobs"])
    return fit_model(coords, columns, params, n_jobs=n_jobs), None, False


def _apply_shared(
    model: Any, columns: FloatArray, orders: list[int], need: bool
) -> tuple[FloatArray, FloatArray, Any]:
    """Values ``(n, T, m)``, standard errors and the scheme on the lines, by the model's
    cached weight maps (one per order) applied to every line."""
    from . import _validation as V
    from .schemes.lines import noise_at, with_samples

    p = model.particles
    V.check_scales(np.stack([p.lower, p.upper]), columns, model.params["h"])  # the samples' scale
    n, m = columns.shape
    out = np.empty((n, len(orders), m))
    norm = np.empty((n, len(orders), 1))
    for t, o in enumerate(orders):
        W = model.operator(None, (o,))
        out[:, t] = W.apply(columns)
        if need:
            M = W.matrix()
            norm[:, t, 0] = np.sqrt(np.asarray(M.multiply(M).sum(axis=1)).ravel())
    scheme = with_samples(model.scheme, columns)  # the setting on the field's samples
    if not need:
        return out, np.zeros_like(out), scheme
    sigma = noise_at(scheme, p.x1, scheme.noise_std())
    return out, norm * sigma[:, None, :], scheme


def _evaluate(
    model: Any, coords: FloatArray, alphas: list[NDArray[np.intp]], need: bool
) -> tuple[FloatArray, FloatArray]:
    """Values ``(n, T, m)`` and their standard errors (zeros unless ``need``) of every order,
    from one evaluation at the nodes (each order equals ``predict``'s to rounding)."""
    from .schemes.lines import noise_at

    q = coords[:, None]
    est = model.evaluate(q, np.concatenate(alphas), need_norm=need)
    out = est.values
    if not need:
        return out, np.zeros_like(out)
    norm = _norms(est.weight_norm)
    sigma = noise_at(model.scheme, coords, model.noise_std())
    return out, norm * sigma[:, None, :]


def _norms(norm: Any) -> FloatArray:
    """Weight norms ``(Q, T)`` (shared by the columns) or ``(Q, T, k)`` as ``(Q, T, k or 1)``."""
    assert norm is not None
    return norm if norm.ndim == 3 else norm[:, :, None]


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


def _evaluate_sampled(
    model: Any,
    columns: FloatArray,
    nearest: NDArray[np.intp],
    coords: FloatArray,
    alphas: list[NDArray[np.intp]],
    need: bool,
    scaled: bool = True,
) -> tuple[FloatArray, FloatArray]:
    """Every line evaluated with its nearest sampled line's setting, on its own samples.

    Lines whose nearest samples share one fitted scheme are evaluated together
    (one set of weights), every order in one evaluation.  Standard errors use each
    line's own noise level (:func:`sph3learn.schemes.corrected.estimate_noise`),
    constant along the line; without ``scaled`` the weight norms alone (all
    :func:`end_flags` needs).
    """
    from .particles import ParticleSet
    from .schemes.corrected import estimate_noise
    from .schemes.lines import column_schemes, with_samples

    scheme = model.scheme
    per_sample = column_schemes(scheme, int(nearest.max()) + 1)
    ids = np.array([id(s) for s in per_sample])
    owner = ids[nearest]
    q = coords[:, None]
    n, T, m = len(q), len(alphas), columns.shape[1]
    out = np.empty((n, T, m))
    norm = np.empty((n, T, m)) if need else None
    for key in np.unique(owner):
        lines = np.flatnonzero(owner == key)
        sub = with_samples(per_sample[int(np.flatnonzero(ids == key)[0])], columns[:, lines])
        res = sub.evaluate(q, np.concatenate(alphas), need_norm=need)
        out[:, :, lines] = res.values
        if norm is not None:
            norm[:, :, lines] = _norms(res.weight_norm)
    if norm is None:
        return out, np.zeros_like(out)
    if not scaled:  # flags only: std / median(std) along a line is norm / median(norm)
        return out, norm
    sigma = estimate_noise(ParticleSet(q, columns), scheme.window)
    return out, norm * sigma[None, None, :]


field_derivative = derivative
""":func:`derivative` under its top-level name, ``sph3learn.field_derivative``."""
