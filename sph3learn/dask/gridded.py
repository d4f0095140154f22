"""f''' along one axis of a chunked dask array, with ``map_overlap``.

Every line of the array along ``axis`` is a signal sampled at the shared
coordinates ``x``, so the in-memory reference is
:class:`~sph3learn.ThirdDerivativeTransformer` applied to the lines.  The
model is obtained as the transformer obtains it (:mod:`sph3learn.schemes.model`:
``shared_model(x)`` at a fixed setting, the fit of the mean line otherwise),
its warnings are issued at the caller, and its weight map
(``Model.operator(x, chosen=True)``: the model's one choice for every line,
cached in the model) is one linear map ``W = F_0 F_1 ... F_m`` (sparse
factors; the anchored corrected scheme is ``C A``, the paper's stencils one
``W``), with ``f'''(x_i) = sum_j W_ij f_j``.  Row ``i`` of ``W`` reaches the
samples ``j`` in ``[lo_i, hi_i]`` only, so the overlap depth is

.. math:: D = \\max_i \\max(i - lo_i,\\ hi_i - i)

grid points: the stencil's or window's half-width, with the one-sided
windows or stencils of the ends (``boundary=``) exactly as in memory.  Each
block applies the rows of its own points, restricted to the columns it holds,
factor by factor as :meth:`~sph3learn.schemes.SparseWeights.apply` does: the
same non-zeros summed in the same order, so the result equals the in-memory
transform bit for bit.

``h="auto"`` is chosen as the transformer chooses it: on the mean of the
complete lines, a reduction over the whole array that dask computes out of
core (its rounding may differ from NumPy's mean in the last bits; the chosen
``h`` then agrees unless two candidates tie to rounding).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy import sparse

FloatArray = NDArray[np.float64]


def _reach(factors: tuple[sparse.csr_array, ...]) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    """First and last sample column each output row of ``F_0 ... F_m`` reaches."""
    pattern = None
    for factor in reversed(factors):
        f = sparse.csr_array(factor, copy=True)
        f.data = np.ones_like(f.data)
        pattern = f if pattern is None else sparse.csr_array(f @ pattern)
    assert pattern is not None
    pattern.sort_indices()
    lengths = np.diff(pattern.indptr)
    if np.any(lengths == 0):
        raise ValueError("a row of the weight map is empty: no sample reaches that point")
    first = pattern.indices[pattern.indptr[:-1]]
    last = pattern.indices[pattern.indptr[1:] - 1]
    return first.astype(np.intp), last.astype(np.intp)


def _apply_rows(
    factors: tuple[sparse.csr_array, ...], rows: slice, cols: slice, values: FloatArray
) -> FloatArray:
    """``(F_0 ... F_m)[rows] @ f`` for ``values = f[cols]`` (the only samples those rows reach).

    The rows of ``F_0`` are taken, then for each next factor the rows the
    previous one reaches; each product sums the same non-zeros in the same
    order as the whole-array product.
    """
    sub = factors[0][rows]
    chain = []
    for factor in factors[1:]:
        used = np.unique(sub.indices) if sub.nnz else np.zeros(0, dtype=np.intp)
        chain.append(sub[:, used])
        sub = factor[used]
    sub = sub[:, cols]
    out = sub @ values
    for factor in reversed(chain):
        out = factor @ out
    return np.asarray(out)


def third_derivative_grid(array: Any, x: Any = None, axis: int = -1, **params: Any) -> Any:
    """f''' along ``axis`` of a chunked dask array sampled at the coordinates ``x``.

    Parameters
    ----------
    array : dask array (or array-like)
        Samples; every line along ``axis`` is one signal.  NaN samples are an
        error (raised at compute), or with ``nan_policy="omit"`` make the
        outputs they reach NaN, as :meth:`ThirdDerivativeTransformer.transform`.
    x : array-like of shape (array.shape[axis],), optional
        Strictly increasing coordinates along ``axis`` (default ``0, 1, 2, ...``).
    axis : int, default=-1
        The derivative axis.
    **params
        :class:`~sph3learn.ThirdDerivativeTransformer` parameters (``scheme``,
        ``h``, ``degree``, ``window``, ``boundary``, ``nan_policy``, ...; not
        ``x_out`` or ``unit``).

    Returns
    -------
    dask array
        Same shape and chunks as ``array``, float64.

    Raises
    ------
    ValueError
        When a chunk along ``axis`` is shorter than the overlap depth (with more
        than one chunk), or for bad ``x`` or parameters (the model's checks).
    TypeError
        For a parameter the transformer does not take.

    Warns
    -----
    Sph3learnWarning
        The model's warnings (a fit across a gap, merged or widened windows), in
        the estimator's words.

    Examples
    --------
    >>> import dask.array as da
    >>> xg = np.linspace(0.0, 1.0, 201)
    >>> a = da.from_array(np.outer([1.0, 2.0], xg**3), chunks=(1, 67))
    >>> np.round(third_derivative_grid(a, xg, h=0.05, degree=6).compute()[:, [0, 100, 200]], 6)
    array([[ 6.,  6.,  6.],
           [12., 12., 12.]])
    """
    import dask.array as da

    from ..schemes.shared import signals_model

    arr = array if isinstance(array, da.Array) else da.asarray(np.asarray(array))
    arr = arr.astype(np.float64)
    if not -arr.ndim <= axis < arr.ndim:
        raise ValueError(f"axis {axis} is out of bounds for an array of {arr.ndim} dimensions")
    axis = axis % arr.ndim
    n = arr.shape[axis]
    coords = np.arange(n, dtype=np.float64) if x is None else np.asarray(x, dtype=np.float64)
    if coords.shape != (n,):
        raise ValueError(f"x must have {n} coordinates (array.shape[{axis}]), got {coords.shape}")
    if not np.all(np.diff(coords) > 0):
        raise ValueError("x must be strictly increasing along the derivative axis")
    settings, omit = _settings(params)
    if _needs_signal(settings):
        lines = da.moveaxis(arr, axis, -1).reshape(-1, n)
        complete = ~da.isnan(lines).any(axis=1)
        total = da.where(complete[:, None], lines, 0.0).sum(axis=0)
        count = complete.sum()
        total, count = da.compute(total, count)
        if count == 0:
            raise ValueError("every line of the array contains NaN: no complete line to fit h from")
        signal = total / count
    else:
        signal = np.zeros(n)  # the stencils read only x
    model = signals_model(coords, signal, settings)
    model.issue_warnings(stacklevel=2)
    factors = model.operator(coords, chosen=True).factors  # one choice for every line
    first, last = _reach(factors)
    rows = np.arange(n)
    depth = int(max(np.max(rows - first), np.max(last - rows), 0))
    sizes = arr.chunks[axis]
    if depth and len(sizes) > 1 and min(sizes) < depth:
        raise ValueError(
            f"chunks along axis {axis} must hold at least the overlap depth, {depth} points "
            f"(the stencil or window half-width), got {min(sizes)}; rechunk the array, e.g. "
            f"array.rechunk({{{axis}: {max(depth, 1)}}}) or larger"
        )
    starts = np.concatenate([[0], np.cumsum(sizes)])

    def block(values: FloatArray, block_info: Any = None) -> FloatArray:
        i = block_info[0]["chunk-location"][axis]
        r0, r1 = int(starts[i]), int(starts[i + 1])
        g0 = max(r0 - depth, 0)
        g1 = g0 + values.shape[axis]
        lines = np.moveaxis(values, axis, 0).reshape(g1 - g0, -1)
        nan = np.isnan(lines)
        if nan.any() and not omit:
            raise ValueError(
                "the array contains NaN; fill it, or pass nan_policy='omit' to mark the "
                "outputs that depend on it as NaN"
            )
        clean = np.where(nan, 0.0, lines) if nan.any() else lines
        out = _apply_rows(factors, slice(r0, r1), slice(g0, g1), clean)
        if nan.any():
            touched = _apply_rows(
                tuple(_pattern(f) for f in factors), slice(r0, r1), slice(g0, g1),
                nan.astype(np.float64),
            )  # fmt: skip
            out = np.where(touched > 0, np.nan, out)
        shape = (r1 - r0,) + tuple(np.delete(values.shape, axis))
        return np.moveaxis(out.reshape(shape), 0, axis)

    if depth == 0:
        return arr.map_blocks(block, dtype=np.float64)
    return arr.map_overlap(
        block, depth={axis: depth}, boundary="none", trim=False, dtype=np.float64,
        chunks=arr.chunks,
    )  # fmt: skip


def _pattern(factor: sparse.csr_array) -> sparse.csr_array:
    out = sparse.csr_array(factor, copy=True)
    out.data = (out.data != 0).astype(np.float64)
    return out


def _settings(params: dict[str, Any]) -> tuple[dict[str, Any], bool]:
    """The model's parameters (the transformer's, validated) and whether NaN is omitted."""
    from .. import _validation as V
    from .._params import check_params
    from ..transformer import ESTIMATOR_PARAMETERS

    names = (*ESTIMATOR_PARAMETERS, "nan_policy")
    unknown = sorted(set(params) - set(names))
    if unknown:
        raise TypeError(
            f"third_derivative_grid() got an unexpected keyword argument {unknown[0]!r}; "
            f"valid ones are {', '.join(names)}"
        )
    checked = check_params(params, where="third_derivative_grid")
    settings = {name: checked[name] for name in ESTIMATOR_PARAMETERS}
    settings["h"] = V.resolve_h(checked["h"], None, False)  # a time span needs time x
    return settings, checked["nan_policy"] == "omit"


def _needs_signal(settings: dict[str, Any]) -> bool:
    """Whether the setting may depend on the samples: always for the corrected scheme
    (``h="auto"``, and a fixed ``h`` thins exact data only), never for the paper's
    stencils with ``boundary="raise"`` (they read only ``x``)."""
    return not (settings["scheme"] in ("trapezoid", "simpson") and settings["boundary"] == "raise")
