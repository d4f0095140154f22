"""Many series on Dask: a groupby over a dask DataFrame, and the transformer over rows.

Many short series (sensor trajectories, spectra) need no halo: each series
is fitted whole, in one task, by the in-memory faces.

* :func:`groupby_third_derivative` -- rows of many series in one dask
  DataFrame (for example ``dd.read_parquet``).  The rows are shuffled so that
  every series lies in one partition (skipped with ``shuffle=False`` when the
  files already hold whole series), then each partition runs
  :func:`sph3learn.third_derivative` on its ``groupby``; every group is fitted
  on its own with its own automatic choice, exactly as in memory, and the
  result keeps the input's index.
* :class:`ParallelTransformer` -- signals sampled at shared ``x`` as the rows
  of a dask array (hyperspectral cubes: pixels x bands).  The wrapped
  :class:`~sph3learn.ThirdDerivativeTransformer` is fitted in memory (``h``
  and ``degree`` from the mean of the rows it is given), and ``transform`` maps
  it over the row blocks, as ``dask_ml.wrappers.ParallelPostFit`` does; the
  one weight map is applied to every row, so each row's output is the
  in-memory one bit for bit.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


def _group_frame(pdf: Any, by: str, x: str, columns: list[str], params: dict[str, Any]) -> Any:
    from ..frames import third_derivative

    if len(pdf) == 0:
        return pdf[columns].astype(np.float64)
    out = third_derivative(pdf.groupby(by)[columns], x=x, **params)
    return out.astype(np.float64)


def groupby_third_derivative(
    df: Any, by: str, x: str, y: str | list[str], *, shuffle: bool = True, **params: Any
) -> Any:
    """f''' of every series (group) of a dask DataFrame, fitted on its own.

    Parameters
    ----------
    df : dask DataFrame
        One row per sample: the key ``by``, the coordinate ``x`` and the samples ``y``.
    by : str
        Column naming the series.
    x : str
        Coordinate column (numbers or datetimes, read as
        :func:`sph3learn.third_derivative` reads them).
    y : str or list of str
        Sample column(s).
    shuffle : bool, default=True
        Move every series into one partition first (``df.shuffle(on=by)``);
        ``False`` when the partitions already hold whole series (checked
        nowhere: a split series would be fitted in pieces).
    **params
        :func:`sph3learn.third_derivative` parameters (``h``, ``degree``, ...;
        ``n_jobs`` stays 1 per task: dask spreads the partitions).

    Returns
    -------
    dask DataFrame
        The f''' of the ``y`` columns, with the input's index (in the shuffled
        row order; ``.loc`` or a join realigns it).

    Examples
    --------
    >>> import pandas as pd, dask.dataframe as dd
    >>> t = np.linspace(0.0, 1.0, 50)
    >>> pdf = pd.DataFrame({"id": np.repeat([0, 1], 50), "t": np.tile(t, 2),
    ...                     "pos": np.r_[t**3, 2 * t**3]})
    >>> out = groupby_third_derivative(dd.from_pandas(pdf, npartitions=2), "id", "t", "pos",
    ...                                h=0.3, degree=5).compute().sort_index()
    >>> np.round(out["pos"].to_numpy()[[0, 49, 50, 99]], 6)
    array([ 6.,  6., 12., 12.])
    """
    columns = [y] if isinstance(y, str) else list(y)
    missing = [c for c in [by, x, *columns] if c not in df.columns]
    if missing:
        raise ValueError(f"columns {missing} are not in the DataFrame ({list(df.columns)})")
    params = {**params, "n_jobs": 1}
    frame = df[[by, x, *columns]]
    if shuffle:
        frame = frame.shuffle(on=by)
    meta = frame._meta[columns].astype(np.float64)
    return frame.map_partitions(_group_frame, by, x, columns, params, meta=meta)


class ParallelTransformer:
    """A :class:`~sph3learn.ThirdDerivativeTransformer` fitted in memory, mapped over dask rows.

    Parameters
    ----------
    transformer : ThirdDerivativeTransformer
        Fitted or not (``fit`` fits it).

    Examples
    --------
    >>> import dask.array as da
    >>> from sph3learn import ThirdDerivativeTransformer
    >>> xg = np.linspace(0.0, 1.0, 101)
    >>> rows = da.from_array(np.outer(np.arange(1.0, 5.0), xg**3), chunks=(2, 101))
    >>> pt = ParallelTransformer(ThirdDerivativeTransformer(x=xg, h=0.2, degree=5)).fit(rows)
    >>> np.round(pt.transform(rows).compute()[:, 50], 6)
    array([ 6., 12., 18., 24.])
    """

    def __init__(self, transformer: Any) -> None:
        self.transformer = transformer

    def fit(self, X: Any, y: Any = None) -> ParallelTransformer:
        """Fit the transformer on ``X`` (a dask array is reduced to its mean row first).

        The transformer chooses ``h`` on the mean of the complete rows; for a
        dask ``X`` that mean is computed by dask (out of core) and the
        transformer is fitted on it alone (the same choice, up to the mean's
        rounding).

        Parameters
        ----------
        X : array-like or dask array of shape (n_samples, n_features)
        y : None
            Ignored.

        Returns
        -------
        self
        """
        import dask.array as da

        if isinstance(X, da.Array):
            complete = ~da.isnan(X).any(axis=1)
            total, count = da.compute(
                da.where(complete[:, None], X, 0.0).sum(axis=0), complete.sum()
            )
            if count == 0:
                raise ValueError("every row of X contains NaN: no complete row to fit h from")
            X = (total / count)[None, :]
        self.transformer.fit(X)
        return self

    def transform(self, X: Any) -> Any:
        """f''' of every row of ``X``, block by block (rows chunked, features in one chunk).

        Parameters
        ----------
        X : dask array of shape (n_samples, n_features)

        Returns
        -------
        dask array of shape (n_samples, n_out), chunked like ``X``'s rows
        """
        import dask.array as da

        X = X if isinstance(X, da.Array) else da.asarray(np.asarray(X))
        if X.ndim != 2:
            raise ValueError(f"X must have shape (n_samples, n_features), got {X.shape}")
        X = X.rechunk({1: -1})
        tr = self.transformer
        if not hasattr(tr, "weight_map_"):
            raise ValueError("the transformer is not fitted yet; call fit first")
        n_out = tr.weight_map_.shape[0]
        return X.map_blocks(tr.transform, dtype=np.float64, chunks=(X.chunks[0], (n_out,)))
