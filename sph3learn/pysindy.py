"""PySINDy face: sph3learn's local fits as a PySINDy differentiation method.

:class:`SPHDerivative` subclasses PySINDy's ``BaseDifferentiation``.  It serves
both places PySINDy differentiates:

* the time derivative, ``SINDy(differentiation_method=SPHDerivative())``
  (PySINDy's PDE data are ``(n_x, n_t, n_features)``; the default
  ``axis=-2`` is time, as in PySINDy's own default);
* the spatial derivatives of ``PDELibrary``, which instantiates
  ``differentiation_method(d=order, axis=axis, **diff_kwargs)`` for every
  derivative term: ``PDELibrary(..., differentiation_method=SPHDerivative,
  diff_kwargs={...})``.  The orders d = 1, 2, 3 along one axis come from the
  same fitted model (:func:`sph3learn.fields.derivative`): at a fixed setting
  the model of the grid, with one cached weight map per order; with
  ``h="auto"`` the model of the field, memoised on its bytes
  (:func:`sph3learn.schemes.shared.memoised_model`), and every order evaluated
  in the first call and kept in the model
  (:meth:`sph3learn.schemes.model.Model.remember`), so the library's three
  calls cost one fit and one evaluation; ``d``'s numbers are those of
  ``fields.derivative(..., order=d)`` to rounding.

Two silent bugs of PySINDy 2.1.0 this avoids: ``SINDyDerivative`` inside
``PDELibrary`` ignores the order ``d`` (its ``u_xxx`` is the first
derivative), and ``SmoothedFiniteDifference(axis=-2)`` smooths along the
first axis (x) rather than along ``axis``.  A third: its
``drop_nan_samples`` keeps a sample when *any* entry is finite, so NaN
estimates (``flag_ends``) reach the least squares and fail there;
:func:`drop_nan_rows` wraps an optimizer so that such rows are dropped.

Needs the optional ``pysindy`` extra (``pip install "sph3learn[pysindy]"``).

Examples
--------
KdV by PDE-FIND (``examples/kdv_pysindy.py``), ``u`` of shape ``(n_x, n_t)``::

    import pysindy as ps
    from sph3learn.pysindy import SPHDerivative, drop_nan_rows

    lib = ps.PDELibrary(
        function_library=ps.PolynomialLibrary(degree=2, include_bias=False),
        derivative_order=3, spatial_grid=x, include_bias=True,
        differentiation_method=SPHDerivative, diff_kwargs={"flag_ends": 10},
    )
    model = ps.SINDy(
        feature_library=lib,
        optimizer=drop_nan_rows(ps.STLSQ(threshold=5, alpha=1e-5, normalize_columns=True)),
        differentiation_method=SPHDerivative(axis=-2, flag_ends=10),
    )
    model.fit(u[:, :, None], t=dt)

Or supply the derivatives yourself (any library, e.g. a ``CustomLibrary`` or
your own least squares): ``sph3learn.fields.derivative(u, axis=0, x=x,
order=(1, 2, 3))`` gives u_x, u_xx, u_xxx from one fit, and
``derivative(u, axis=1, x=t, order=1)`` gives u_t; pass u_t to
``SINDy.fit(..., x_dot=u_t[:, :, None])``.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from pysindy.differentiation import BaseDifferentiation

from sph3learn.fields import ALL_ORDERS, _derivative
from sph3learn.schemes.shared import clear_models

__all__ = ["SPHDerivative", "clear_cache", "drop_nan_rows"]


def clear_cache() -> None:
    """Forget the memoised fitted models (:func:`sph3learn.schemes.shared.clear_models`):
    the next call fits again."""
    clear_models()


class SPHDerivative(BaseDifferentiation):
    """d-th derivative (d = 0..3) along one axis with sph3learn's corrected local fits.

    The estimate at node ``x_i`` is ``sum_j w_ij f_j`` with the weights of the
    local polynomial of degree ``p`` fitted in a window of half-width ``h``
    (exact for polynomials of degree ``p``, ends included); with ``h="auto"``
    each line along ``axis`` gets its own choice of noise level, ``h(x)`` and
    degree (:func:`sph3learn.fields.derivative`).

    Parameters
    ----------
    d : int, default=1
        Derivative order, 0 (the smoothed field) to 3.
    axis : int, default=-2
        Axis to differentiate along.  ``-2`` is time in PySINDy's layouts,
        ``(n_t, n_features)`` and ``(n_x, ..., n_t, n_features)``, as for
        SINDy's default ``FiniteDifference(axis=-2)``; ``PDELibrary`` passes
        its own axis.
    h, degree : float or "auto", int or "auto"
        Half-width and degree of the local fits (:func:`sph3learn.fields.derivative`).
    flag_ends : float or None, default=None
        NaN where the estimate's standard error exceeds ``flag_ends`` times its
        line's median: the high-variance ends.  Pair with :func:`drop_nan_rows`.
    sample_lines : int or None, default=16
        ``h="auto"``: lines the choice is made on (``None``: every line).
    window : str, default="triweight"
        Window weight of the local fits.
    save_smooth : bool, default=False
        Keep the order-0 fit as ``smoothed_x_`` (else ``x`` itself).  SINDy
        builds its library from ``smoothed_x_``: with ``True`` the library of
        the time derivative's fit is smoothed along t, which moving
        structures (solitons) turn into a smoothing along x as well; on the
        KdV benchmark at 1% noise that biases the coefficients by 2-5%
        (``docs/pde.md``), so the raw field is the default.

    Attributes
    ----------
    smoothed_x_ : ndarray
        The local fits' f (or ``x``), set by each call.
    """

    def __init__(
        self,
        d: int = 1,
        axis: int = -2,
        h: float | str = "auto",
        degree: int | str = "auto",
        flag_ends: float | None = None,
        sample_lines: int | None = 16,
        window: str = "triweight",
        save_smooth: bool = False,
    ) -> None:
        self.d = d
        self.axis = axis
        self.h = h
        self.degree = degree
        self.flag_ends = flag_ends
        self.sample_lines = sample_lines
        self.window = window
        self.save_smooth = save_smooth

    def _orders(self, x: np.ndarray, t: Any, orders: tuple[int, ...]) -> np.ndarray:
        """The derivatives ``orders`` along ``axis`` (leading axis), from the one model."""
        coords: Any = float(t) if np.ndim(t) == 0 else np.asarray(t, dtype=np.float64).ravel()
        return _derivative(
            x, self.axis, coords, orders, h=self.h, degree=self.degree,
            flag_ends=self.flag_ends, return_std=False, sample_lines=self.sample_lines,
            quiet=True, memo=True, stacklevel=2, window=self.window,
        )  # fmt: skip

    def _differentiate(self, x: Any, t: Any = 1) -> np.ndarray:
        """The ``d``-th derivative of ``x`` along ``axis``.

        Parameters
        ----------
        x : array-like
            Data; lines along ``axis`` (at least 4 samples each).
        t : float or array-like
            The spacing along ``axis``, or the coordinates there (uniform or
            not).

        Returns
        -------
        ndarray like ``x``
            NaN where ``flag_ends`` flags an estimate.
        """
        if isinstance(self.d, bool) or self.d not in ALL_ORDERS:
            raise ValueError(f"SPHDerivative: d must be 0, 1, 2 or 3, got {self.d!r}")
        arr = np.asarray(x, dtype=np.float64)
        if np.ndim(t) == 0 and not float(t) > 0:
            raise ValueError(f"t must be a positive spacing or the coordinates, got {t!r}")
        if not self.save_smooth:
            self.smoothed_x_ = arr
            return self._orders(arr, t, (self.d,))[0]
        out = self._orders(arr, t, (0, self.d))
        self.smoothed_x_ = out[0]
        return out[1]


def drop_nan_rows(optimizer: Any) -> Any:
    """``optimizer`` (any PySINDy optimizer) dropping samples with a NaN anywhere.

    PySINDy 2.1.0 drops a sample only when all its entries are NaN, so rows
    with NaN estimates (the flagged ends) fail its finite check.  The returned
    optimizer, of a subclass of ``type(optimizer)`` with the same parameters,
    fits on the rows of ``x`` and ``y`` that are finite throughout.

    Parameters
    ----------
    optimizer : pysindy.optimizers.BaseOptimizer
        E.g. ``STLSQ(threshold=5, alpha=1e-5, normalize_columns=True)``.

    Returns
    -------
    BaseOptimizer
        ``kept_rows_`` (the number of samples used) is set by ``fit``.
    """
    base = type(optimizer)
    dropping = _DROPPING.get(base)
    if dropping is None:

        def fit(self: Any, x_: Any, y: Any, *args: Any, **kwargs: Any) -> Any:
            xa, ya = np.asarray(x_), np.asarray(y)
            keep = np.isfinite(xa.reshape(len(xa), -1)).all(axis=1)
            keep &= np.isfinite(ya.reshape(len(ya), -1)).all(axis=1)
            if not keep.any():
                raise ValueError("every sample holds a NaN: nothing left to fit")
            self.kept_rows_ = int(keep.sum())
            return base.fit(self, xa[keep], ya[keep], *args, **kwargs)

        dropping = type(f"NaNDropping{base.__name__}", (base,), {"fit": fit})
        dropping.__module__ = __name__
        _DROPPING[base] = dropping
    return dropping(**optimizer.get_params(deep=False))


_DROPPING: dict[type, type] = {}
