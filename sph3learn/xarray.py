"""xarray face: derivatives of a ``DataArray`` along a named dimension.

``third_derivative(da, dim="x")`` (or the accessor ``da.sph3.third_derivative("x")``,
registered when this module is imported) returns a ``DataArray`` with the same
dims (in the same order), coords and name, and the attrs carried over with the
``units`` divided by the coordinate's units cubed.  The work is
:func:`sph3learn.fields.derivative` along ``dim`` through ``xr.apply_ufunc``:
every line along ``dim`` is a column of one fitted model
(:mod:`sph3learn.schemes.model`), with the estimator's numbers, checks and
warnings (a fit that reaches across a gap warns in the estimator's words;
``quiet=True`` silences them).

Dask-backed arrays go through ``xr.apply_ufunc(..., dask="parallelized")``:
``dim`` is a core dimension and must be a single chunk (rechunk with
``da.chunk({dim: -1})``); every chunk of the other dimensions is one fit of
its own lines, computed lazily (at a fixed setting every chunk applies the
weight maps of the one model of the coordinate, fitted once per process).

Needs the optional ``xarray`` extra (``pip install "sph3learn[xarray]"``).
This module is named ``sph3learn.xarray``; with absolute imports its own
``import xarray`` is the real xarray.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import xarray as xr

from sph3learn.fields import _derivative as _field_derivative

__all__ = ["Sph3Accessor", "derivative", "report_attrs", "third_derivative"]


def _coordinate(
    da: xr.DataArray, dim: str, unit: str | None
) -> tuple[np.ndarray | None, str | None]:
    """The coordinate along ``dim`` (``None``: unit spacing) and its units.

    Datetimes and timedeltas are passed on as they are: :func:`sph3learn.fields.derivative`
    reads them as elapsed time in ``unit`` (seconds by default), the convention
    of every face.
    """
    if dim not in da.coords:
        return None, None
    coord = da.coords[dim]
    values = np.asarray(coord.values)
    units = coord.attrs.get("units")
    if values.dtype.kind in "Mm":
        return values, unit or "s"
    if values.dtype.kind not in "fiu":
        raise ValueError(
            f"the coordinate {dim!r} must be numeric or datetime to differentiate along it, "
            f"got dtype {values.dtype}"
        )
    return values.astype(np.float64), None if units is None else str(units)


def report_attrs(report: dict[str, Any]) -> dict[str, Any]:
    """The fit's report as netCDF-safe attrs (numbers, number pairs and strings).

    ``sph3learn_scheme``; ``sph3learn_h`` and ``sph3learn_degree`` (one number, or a
    ``[min, max]`` pair where they vary along the axis or between lines);
    ``sph3learn_noise_std`` (the largest over the fitted lines);
    ``sph3learn_end_zone`` (``[left, right]``, where there is one);
    ``sph3learn_unit`` (a time coordinate's unit) and ``sph3learn_warnings`` (the
    fit's messages, one per line), where there are any.

    Examples
    --------
    >>> report_attrs({"scheme": "corrected", "h": 0.2, "degree": 5,
    ...               "noise_std": np.zeros(3), "end_zone": None, "unit": None,
    ...               "warnings": []})
    {'sph3learn_scheme': 'corrected', 'sph3learn_h': 0.2, 'sph3learn_degree': 5, \
'sph3learn_noise_std': 0.0}
    """

    def number_or_range(value: Any) -> Any:
        arr = np.asarray(value, dtype=np.float64)
        lo, hi = float(arr.min()), float(arr.max())
        if lo == hi:
            return int(lo) if np.asarray(value).dtype.kind in "iu" else lo
        return np.array([lo, hi])

    out: dict[str, Any] = {"sph3learn_scheme": str(report["scheme"])}
    out["sph3learn_h"] = number_or_range(report["h"])
    if report.get("degree") is not None:
        out["sph3learn_degree"] = number_or_range(report["degree"])
    out["sph3learn_noise_std"] = float(np.max(report["noise_std"], initial=0.0))
    if report.get("end_zone") is not None:
        out["sph3learn_end_zone"] = np.asarray(report["end_zone"], dtype=np.float64)
    if report.get("unit") is not None:
        out["sph3learn_unit"] = str(report["unit"])
    if report.get("warnings"):
        out["sph3learn_warnings"] = "\n".join(str(w) for w in report["warnings"])
    return out


def _power(units: str, order: int) -> str:
    wrapped = f"({units})" if any(c in units for c in " /*") else units
    return wrapped if order == 1 else f"{wrapped}^{order}"


def derivative_attrs(attrs: dict[str, Any], dim: str, x_units: str | None, order: int) -> dict:
    """The attrs of ``d^order f / d dim^order``: ``units`` divided by ``x_units^order``.

    Parameters
    ----------
    attrs : dict
        The input's attrs (copied, never modified).
    dim : str
        The dimension differentiated along.
    x_units : str or None
        Units of its coordinate (``None``: unknown, ``units`` left as they were).
    order : int
        The derivative order.

    Returns
    -------
    dict
        The same keys; ``units`` (when both units are known) and ``long_name``
        (when present) updated, and ``sph3learn`` recording the operation.
    """
    out = dict(attrs)
    if order == 0:
        return out
    units = attrs.get("units")
    if x_units is not None:
        base = "1" if units in (None, "", "1") else str(units)
        out["units"] = f"{_power(base, 1)} / {_power(x_units, order)}"
    if "long_name" in attrs:
        out["long_name"] = f"d^{order}({attrs['long_name']})/d{dim}^{order}"
    out["sph3learn"] = f"derivative of order {order} along {dim}"
    return out


def derivative(da: xr.DataArray, dim: str, order: int = 3, **kwargs: Any) -> xr.DataArray:
    """``d^order f / d dim^order`` of a DataArray (order 0 to 3).

    Parameters
    ----------
    da : xarray.DataArray
        The field; NumPy- or Dask-backed.  Along ``dim`` at least 4 samples,
        all finite.
    dim : str
        The dimension to differentiate along.  Its coordinate (numeric, uniform
        or not, or datetimes / timedeltas: elapsed time in ``unit``, default
        seconds, with ``h`` a number in it or a time span such as ``"2s"``)
        gives the positions; without one the spacing is 1.
    order : int, default=3
        0 (the local fit's smoothed f), 1, 2 or 3.
    **kwargs
        Passed to :func:`sph3learn.fields.derivative` (``h``, ``degree``,
        ``flag_ends``, ``sample_lines``, ``quiet``, ...).

    Returns
    -------
    xarray.DataArray
        Same dims (same order), coords and name; attrs carried over with
        ``units`` divided by the coordinate's units to the ``order``, and, for a
        NumPy-backed ``da``, the fit's report (:func:`report_attrs`:
        ``sph3learn_h``, ``sph3learn_degree``, ``sph3learn_noise_std``, the end
        zone, a time unit, the warnings).  A Dask-backed result is computed
        lazily, chunk by chunk, and carries no report
        (``sph3learn.fields.derivative(..., return_std=True).report()`` on one
        chunk gives it).

    Raises
    ------
    ValueError
        For an unknown ``dim``, a chunked core dimension, or any
        :func:`sph3learn.fields.derivative` error.
    """
    if not isinstance(da, xr.DataArray):
        raise ValueError(f"expected an xarray.DataArray, got {type(da).__name__}")
    if dim not in da.dims:
        raise ValueError(f"dimension {dim!r} not in the DataArray's dims {tuple(da.dims)}")
    if not isinstance(order, (int, np.integer)) or isinstance(order, bool):
        raise ValueError(f"order must be one integer 0 to 3, got {order!r}")
    if kwargs.get("return_std"):
        raise ValueError("return_std is not available here; use sph3learn.fields.derivative")
    chunks = da.chunksizes.get(dim) if da.chunks is not None else None
    if chunks is not None and len(chunks) > 1:
        raise ValueError(
            f"dimension {dim!r} is split into {len(chunks)} dask chunks; the derivative needs "
            f"the whole line: rechunk with da.chunk({{{dim!r}: -1}})"
        )
    x, x_units = _coordinate(da, dim, kwargs.get("unit"))
    reports: list[dict[str, Any]] = []

    def apply(values: np.ndarray) -> np.ndarray:
        return _field_derivative(values, -1, x, int(order), reports=reports, **kwargs)

    out = xr.apply_ufunc(
        apply,
        da,
        input_core_dims=[[dim]],
        output_core_dims=[[dim]],
        dask="parallelized",
        output_dtypes=[np.float64],
        keep_attrs=True,
    ).transpose(*da.dims)
    out.attrs = derivative_attrs(da.attrs, dim, x_units, int(order))
    if len(reports) == 1:  # computed now (NumPy-backed); a Dask-backed one is lazy
        out.attrs.update(report_attrs(reports[0]))
    out.name = da.name
    return out


def third_derivative(da: xr.DataArray, dim: str = "x", **kwargs: Any) -> xr.DataArray:
    """f''' of a DataArray along ``dim`` (:func:`derivative` with ``order=3``).

    Parameters
    ----------
    da : xarray.DataArray
        The field.
    dim : str, default="x"
        The dimension to differentiate along.
    **kwargs
        See :func:`derivative`.

    Returns
    -------
    xarray.DataArray

    Examples
    --------
    >>> import numpy as np, xarray as xr
    >>> from sph3learn.xarray import third_derivative
    >>> x = np.linspace(0.0, 1.0, 21)
    >>> da = xr.DataArray(x**3, dims="x", coords={"x": x}, attrs={"units": "m"})
    >>> out = third_derivative(da, "x")
    >>> float(out[10].round(8)), out.attrs["units"]
    (6.0, 'm')
    """
    return derivative(da, dim, 3, **kwargs)


@xr.register_dataarray_accessor("sph3")
class Sph3Accessor:
    """``da.sph3``: :func:`derivative` and :func:`third_derivative` as methods."""

    def __init__(self, da: xr.DataArray) -> None:
        self._da = da

    def derivative(self, dim: str, order: int = 3, **kwargs: Any) -> xr.DataArray:
        """See :func:`sph3learn.xarray.derivative`."""
        return derivative(self._da, dim, order, **kwargs)

    def third_derivative(self, dim: str = "x", **kwargs: Any) -> xr.DataArray:
        """See :func:`sph3learn.xarray.third_derivative`."""
        return derivative(self._da, dim, 3, **kwargs)
