"""Cross-validation for ordered samples: :class:`InterleavedKFold`.

scikit-learn's default ``cv=5`` is ``KFold(5)``: contiguous blocks.  On a
sorted series each held-out block is the data's end or a hole in the training
data, so a fold scores extrapolation, never the local fit, and sph3learn (which
never extrapolates) refuses to score it.  :class:`InterleavedKFold` deals the
samples to the folds in turn along x instead: every held-out point lies between
training points, one spacing from each, and the first and last samples are
always trained on, so that every held-out point is inside the fitted range.
"""

from __future__ import annotations

import sys
import weakref
from collections.abc import Iterator
from typing import Any

import numpy as np
from numpy.typing import NDArray
from sklearn.model_selection import BaseCrossValidator

IntArray = NDArray[np.intp]


class InterleavedKFold(BaseCrossValidator):
    """K folds dealt in turn along x: fold ``k`` holds out every ``n_splits``-th sample.

    Samples are ranked by their first coordinate (``X[:, 0]``, or ``X`` when
    1-D; time values by their order).  The first and last ranked samples are
    never held out; the others go to fold ``rank % n_splits``.  Each training
    set then keeps ``(n_splits - 1) / n_splits`` of every stretch of x, and
    each held-out point has training neighbours on both sides.

    Parameters
    ----------
    n_splits : int, default=5
        Number of folds, at least 2.

    Examples
    --------
    >>> import numpy as np
    >>> from sklearn.model_selection import GridSearchCV
    >>> from sph3learn import ThirdDerivativeEstimator, InterleavedKFold
    >>> x = np.linspace(0.0, 1.0, 12)
    >>> [test.tolist() for _, test in InterleavedKFold(3).split(x)]
    [[1, 4, 7, 10], [2, 5, 8], [3, 6, 9]]
    >>> t = np.linspace(0.0, 1.0, 60)
    >>> est = ThirdDerivativeEstimator(degree=4)
    >>> search = GridSearchCV(est, {"h": [0.3, 0.6]}, cv=InterleavedKFold(5)).fit(t, t**3)
    >>> bool(np.all(np.isfinite(search.cv_results_["mean_test_score"])))
    True
    """

    def __init__(self, n_splits: int = 5) -> None:
        self.n_splits = n_splits

    def _check(self, n: int | None = None) -> int:
        k = self.n_splits
        if not isinstance(k, (int, np.integer)) or isinstance(k, bool) or k < 2:
            raise ValueError(f"n_splits must be an integer of at least 2, got {k!r}")
        if n is not None and n - 2 < k:
            raise ValueError(
                f"InterleavedKFold(n_splits={k}) needs at least {k + 2} samples (the first "
                f"and last are always trained on), got {n}"
            )
        return int(k)

    def _iter_test_indices(
        self, X: Any = None, y: Any = None, groups: Any = None
    ) -> Iterator[IntArray]:
        if X is None:
            raise ValueError("InterleavedKFold.split needs X: the folds follow the order of x")
        arr = np.asarray(X)
        key = arr if arr.ndim == 1 else arr.reshape(len(arr), -1)[:, 0]
        k = self._check(len(key))
        order = np.argsort(key, kind="stable")
        inner = order[1:-1]
        for fold in range(k):
            yield np.sort(inner[fold::k])

    def get_n_splits(self, X: Any = None, y: Any = None, groups: Any = None) -> int:
        """The number of folds, ``n_splits``."""
        return self._check()


__all__ = ["InterleavedKFold"]


SEARCH_FRAMES = 40
"""Frames :func:`search_error_score` walks up from its caller."""

_VALIDATION = "sklearn.model_selection._validation"
"""The module whose ``_score`` catches a scorer's exception."""

_WARNED: weakref.WeakKeyDictionary[Any, int | None] = weakref.WeakKeyDictionary()
"""Search -> the ``cv_results_`` it held when warned (a refit of it warns again)."""


def search_error_score() -> tuple[Any, bool]:
    """The ``error_score`` of the scikit-learn search scoring this call, and whether
    that search is yet to be warned.

    scikit-learn's ``model_selection._validation._score`` catches a scorer's
    exception, sets the fold's score to its ``error_score`` and prints the whole
    traceback.  :meth:`ThirdDerivativeEstimator.score` refuses contiguous held-out
    folds (points it would have to extrapolate to); inside such a search it warns
    once per fit of the search (once per fold in worker processes, which do not
    see the search, and in ``cross_val_score``, which is no search) with the fix
    and returns this ``error_score`` itself, so that the one thing the user sees
    is the remedy.  With ``error_score="raise"`` (or called directly) it still
    raises.  Reads the caller's frames; any other layout of
    scikit-learn gives ``None`` (the refusal is raised as before).

    Returns
    -------
    error_score : float or str or None
    first : bool
        No warning was given for this fit of the search yet.
    """
    from sklearn.model_selection._search import BaseSearchCV

    frame = sys._getframe(1)
    error_score: Any = None
    for _ in range(SEARCH_FRAMES):
        frame = frame.f_back
        if frame is None:
            break
        if error_score is None:
            if frame.f_code.co_name == "_score" and frame.f_globals.get("__name__") == _VALIDATION:
                error_score = frame.f_locals.get("error_score")
            continue
        search = frame.f_locals.get("self")
        if isinstance(search, BaseSearchCV):
            previous = getattr(search, "cv_results_", None)  # set once a fit has finished
            key = None if previous is None else id(previous)
            first = search not in _WARNED or _WARNED[search] != key
            _WARNED[search] = key
            return error_score, first
    return error_score, True
