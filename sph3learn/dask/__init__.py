"""Scale-out on Dask: ``pip install "sph3learn[dask]"``.

The core stays NumPy, SciPy, scikit-learn and pandas: ``import sph3learn``
never imports dask, and this subpackage imports it only inside the functions
that build dask graphs.  Every path evaluates the *in-memory* estimator's
fitted scheme, so the results equal the in-memory ones (docs/dask.md):

* :func:`third_derivative_grid` -- along an axis of a chunked array
  (``map_overlap``, depth = the stencil's or window's half-width);
* :class:`SortedSeriesEstimator` -- one huge sorted 1-D series, partitions
  with halos of the support radius;
* :class:`PointCloudEstimator` and :func:`fit_predict_frame` -- N-D points in
  space cells with halos, one KD-tree per cell (arrays or a DataFrame, e.g.
  from Parquet), the output aligned with the input rows;
* :func:`groupby_third_derivative` and :class:`ParallelTransformer` -- many
  series: a groupby over a dask DataFrame, the transformer over dask rows.

Run on any ``distributed.Client`` (a ``LocalCluster`` or a real cluster): the
graphs are the same.
"""

from __future__ import annotations

from typing import Any

_EXPORTS = {
    "third_derivative_grid": "gridded",
    "SortedSeriesEstimator": "scattered",
    "PointCloudEstimator": "cloud",
    "fit_predict_frame": "cloud",
    "groupby_third_derivative": "series",
    "ParallelTransformer": "series",
    "HaloError": "_partition",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    if name in _EXPORTS:
        from importlib import import_module

        return getattr(import_module(f".{_EXPORTS[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
