"""Fitted models shared across calls: one model of positions for many signals (issue 25).

Faces that apply one fit to many signals (a groupby's series at one x, a
transformer's rows, a field's lines, PySINDy's library terms, a Dask array's
lines) obtain their :class:`~sph3learn.schemes.model.Model` here:
:func:`shared_model` where the weights depend on the positions alone
(:func:`shares_weights`), :func:`memoised_model` where the choice reads a
signal, :func:`signals_model` choosing between them.  Models are kept in one
memo (:data:`MODEL_MEMO_SIZE`, least recently used first out, under a lock);
each holds its own byte-bounded cache of weight maps
(:meth:`~sph3learn.schemes.model.Model.operator`).
"""

from __future__ import annotations

import hashlib
import threading
from collections import OrderedDict
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .. import _validation as V
from .._params import check_params
from ..local.window1d import THIN_MIN_PARTICLES
from .model import Model, fit_model

FloatArray = NDArray[np.float64]

MODEL_MEMO_SIZE = 16
"""Models kept by :func:`shared_model` and :func:`memoised_model` (each holds its own
weight maps, bounded by :data:`OPERATOR_CACHE_BYTES`)."""
_MEMO: OrderedDict[Any, Model] = OrderedDict()
_MEMO_LOCK = threading.Lock()


def fingerprint(*arrays: NDArray[Any]) -> str:
    """A digest of the arrays' shapes, dtypes and bytes (keys of the memos)."""
    digest = hashlib.sha1()
    for arr in arrays:
        digest.update(repr((arr.shape, arr.dtype.str)).encode())
        digest.update(np.ascontiguousarray(arr).tobytes())
    return digest.hexdigest()


def _memo_key(arrays: tuple[FloatArray, ...], params: dict[str, Any]) -> Any:
    return fingerprint(*arrays), tuple(sorted((k, repr(v)) for k, v in params.items()))


def _memoised(key: Any, build: Any) -> Model:
    with _MEMO_LOCK:
        model = _MEMO.get(key)
        if model is not None:
            _MEMO.move_to_end(key)
            return model
    model = build()
    with _MEMO_LOCK:
        _MEMO[key] = model
        while len(_MEMO) > MODEL_MEMO_SIZE:
            _MEMO.popitem(last=False)
    return model


def memoised_model(x: Any, y: Any, params: dict[str, Any]) -> Model:
    """:func:`fit_model` of numeric ``x`` and ``y``, memoised on their bytes (thread-safe).

    For faces that refit on the same data many times (a pipeline's transformer
    under a grid search refits once per candidate on the same training rows).

    Parameters
    ----------
    x : array-like (n,) or (n, d)
        Numeric positions.
    y : array-like (n,) or (n, k)
        Samples.
    params : dict
        Estimator parameters.

    Returns
    -------
    Model
    """
    checked = check_params(params)
    points = V.check_points(x, "x")
    values = np.asarray(y, dtype=np.float64)
    key = _memo_key((points, values), checked)
    return _memoised(key, lambda: fit_model(points, values, checked))


def shared_model(x: Any, params: dict[str, Any]) -> Model:
    """The fitted model of positions ``x`` alone at a fixed setting, memoised (thread-safe).

    Faces that apply one linear map to many signals sampled at the same ``x``
    (the many-series fast path, the transformer, fields, PySINDy) fit it once
    here, on zero samples, and ask it for :meth:`Model.operator`.  Only fits
    whose weights do not read the samples qualify (:meth:`Model.linear_reason`);
    the checks on the samples themselves (scales) stay with the face.  Its
    warnings (duplicates, gaps, span, widened ``h``) are x-only and are issued
    by the face with :meth:`Model.issue_warnings`.

    Parameters
    ----------
    x : array-like (n,) or (n, d)
        Positions (numbers, in the face's units).
    params : dict
        Estimator parameters with a fixed ``h`` (and ``degree``).

    Returns
    -------
    Model

    Raises
    ------
    ValueError
        From :func:`fit_model`, or where the fit would not be linear in ``y``.
    """
    checked = check_params(params)
    points = V.check_points(x, "x")

    def build() -> Model:
        model = fit_model(points, np.zeros(len(points)), checked)
        why = model.linear_reason()
        if why is not None:
            raise ValueError(f"no shared weight map at these settings: {why}")
        return model

    return _memoised(_memo_key((points,), checked), build)


def clear_models() -> None:
    """Forget the models kept by :func:`shared_model` and :func:`memoised_model`."""
    with _MEMO_LOCK:
        _MEMO.clear()


def shares_weights(params: dict[str, Any], n: int) -> bool:
    """Whether a fit of ``n`` distinct positions at ``params`` is one linear map of ``y``
    that no sample decides, so that :func:`shared_model` serves every signal there.

    The corrected scheme at a fixed ``h`` and degree with at most
    :data:`~sph3learn.local.window1d.THIN_MIN_PARTICLES` positions (above it exact
    data may be thinned, which the samples decide).  Decided before any fit.

    Parameters
    ----------
    params : dict
        Estimator parameters (``scheme``, ``h``, ``degree``).
    n : int
        Number of positions.

    Returns
    -------
    bool

    Examples
    --------
    >>> shares_weights({"scheme": "corrected", "h": 0.1, "degree": 5}, 400)
    True
    >>> shares_weights({"scheme": "corrected", "h": 0.1, "degree": "auto"}, 400)
    False
    """
    return (
        params.get("scheme", "corrected") == "corrected"
        and "auto" not in (params.get("h"), params.get("degree"))
        and n <= THIN_MIN_PARTICLES
    )


def signals_model(x: Any, representative: Any, params: dict[str, Any]) -> Model:
    """The model of positions ``x`` for many signals at once (a transformer's rows, an
    array's lines): :func:`shared_model` where the weights depend on ``x`` alone
    (:func:`shares_weights`), else the choice made on one ``representative`` signal
    (their mean), memoised (:func:`memoised_model`), which every signal then shares.

    Parameters
    ----------
    x : array-like (n,)
        Positions.
    representative : array-like (n,)
        The signal the automatic choice is made on.
    params : dict
        Estimator parameters.

    Returns
    -------
    Model
    """
    settings = {**params, "nan_policy": "raise"}
    if shares_weights(settings, len(np.asarray(x))):
        return shared_model(x, settings)
    return memoised_model(x, representative, settings)
