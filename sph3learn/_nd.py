"""The N-D face of ``ThirdDerivativeEstimator``: scattered particles in 2-D, 3-D, ...

Kept apart from :mod:`sph3learn.estimator` so that each file reads in one go;
the numerics are in :mod:`sph3learn.schemes.localnd`.
"""

from __future__ import annotations

from math import factorial
from typing import Any

import numpy as np
from numpy.typing import NDArray
from sklearn.utils.validation import check_is_fitted

from . import _validation as V
from .local.anchored1d import AnchoredEstimate
from .local.anchorednd import anchored_nd, lattice_pays
from .local.knn import (
    LocalEstimateND,
    basis_size,
    corrected_nd,
    default_neighbours,
    third_order_indices,
)
from .parallel import map_queries
from .particles import ParticleSet
from .selection.lepskii_nd import NOISY_DEGREES_ND, select_neighbours_lepskii
from .selection.noise import noise_std_nd

FloatArray = NDArray[np.float64]

DEFAULT_DEGREE_ND = {2: 6, 3: 5}
"""Default total degree per dimension (4 beyond 3-D).  Measured on 4000 i.i.d.
points in the unit square, sin(2x) cos(3y), interior: max error of the four
third partials 8.9e-5 (degree 5, 60 neighbours), 4.9e-6 (degree 6, 60),
8.4e-8 (degree 7, 80) relative to the largest partial; 0.2-0.3 s each."""


def auto_degree_nd(dim: int, n: int) -> int:
    """``degree="auto"`` on exact N-D data: the default, lowered while it needs more than ``n``.

    Never below 3 (a third derivative); a degree-``p`` fit needs
    ``C(p + d, d)`` distinct points.

    Examples
    --------
    >>> auto_degree_nd(2, 4000), auto_degree_nd(2, 20), auto_degree_nd(3, 30)
    (6, 4, 3)
    """
    degree = DEFAULT_DEGREE_ND.get(dim, 4)
    while degree > 3 and basis_size(dim, degree) > n:
        degree -= 1
    return degree


def check_multi_index(derivative: Any, dim: int) -> NDArray[np.intp]:
    """Validate a third-order multi-index such as ``(2, 1)``; ``None`` is ``(3, 0, ...)``."""
    if derivative is None:
        alpha = np.zeros(dim, dtype=np.intp)
        alpha[0] = 3
        return alpha
    try:
        alpha = np.array(derivative, dtype=np.intp).reshape(-1)
    except (TypeError, ValueError):
        raise ValueError(
            f"derivative must be a tuple of {dim} integers, got {derivative!r}"
        ) from None
    if len(alpha) != dim or np.any(alpha < 0) or alpha.sum() != 3:
        raise ValueError(
            f"derivative must be {dim} non-negative integers summing to 3 (a third partial), "
            f"got {derivative!r}"
        )
    return alpha


class NDMixin:
    """Methods of ``ThirdDerivativeEstimator`` for ``n_features_in_ > 1``."""

    def _fit_nd(self, x: FloatArray, values: FloatArray, degree: int | str, h: Any) -> None:
        if self.scheme != "corrected":  # type: ignore[attr-defined]
            raise ValueError(
                f"scheme={self.scheme!r} is 1-D only; {x.shape[1]}-D particles need "  # type: ignore[attr-defined]
                "scheme='corrected'"
            )
        dim = x.shape[1]
        self._alpha = check_multi_index(self.derivative, dim)  # type: ignore[attr-defined]
        self._single_output = values.ndim == 1
        self.particles_ = ParticleSet(x, values.reshape(len(x), -1))
        p = self.particles_
        self._noise = None
        self._radius = None
        self.bandwidth_ = None
        window = self.window  # type: ignore[attr-defined]
        sigma = self._noise_nd() if h == "auto" else np.zeros(p.f.shape[1])
        if np.any(sigma > 0):
            degrees = NOISY_DEGREES_ND if degree == "auto" else (int(degree),)
            self._check_enough(p.n, dim, min(degrees))
            choice = select_neighbours_lepskii(p.tree, p.x, p.f, sigma, degrees, window)
            self.degree_, self.neighbours_ = choice.degree, choice.neighbours
            self.bandwidth_ = choice
        else:
            self.degree_ = int(degree) if degree != "auto" else auto_degree_nd(dim, p.n)
            self._check_enough(p.n, dim, self.degree_)
            self.neighbours_ = min(p.n, default_neighbours(dim, self.degree_))
        self._anchored = False
        if h != "auto":
            self._radius = self.h_ = float(h)
            self.neighbours_ = None
            return
        sample = p.x[np.linspace(0, p.n - 1, min(p.n, 256)).astype(np.intp)]
        radius, _ = p.tree.query(sample, k=[self.neighbours_])
        self.h_ = float(np.median(radius))
        # wide neighbourhoods (noisy data): fit on a lattice of anchors, not per query
        self._anchored = lattice_pays(p.x, self.h_)

    @staticmethod
    def _check_enough(n: int, dim: int, degree: int) -> None:
        need = basis_size(dim, degree)
        if n < need:
            raise ValueError(
                f"too few particles: a degree-{degree} fit in {dim} dimensions needs at "
                f"least {need} distinct points, got {n}"
            )

    def _noise_nd(self) -> FloatArray:
        if self._noise is None:
            p = self.particles_
            self._noise = noise_std_nd(p.tree, p.x, p.f, window=self.window)  # type: ignore[attr-defined]
        return self._noise

    def _queries_nd(self, X: Any) -> FloatArray:
        check_is_fitted(self, "particles_")
        q = V.check_points(X, "X", n_features=self.particles_.dim)
        V.check_in_range(q, self.particles_.lower, self.particles_.upper)
        return q

    def _partials(
        self, q: FloatArray, orders: NDArray[np.intp]
    ) -> AnchoredEstimate | LocalEstimateND:
        p = self.particles_

        def evaluate(chunk: FloatArray) -> AnchoredEstimate | LocalEstimateND:
            if self._anchored:
                return anchored_nd(
                    p.tree, p.x, p.f, chunk, self.degree_, orders, self.neighbours_, self.h_,
                    window=self.window, need_norm=True,  # type: ignore[attr-defined]
                )  # fmt: skip
            return corrected_nd(
                p.tree,
                p.x,
                p.f,
                chunk,
                self.degree_,
                orders,
                self.neighbours_,
                window=self.window,  # type: ignore[attr-defined]
                radius=self._radius,
            )

        return map_queries(evaluate, q, self._jobs())  # type: ignore[attr-defined]

    def _out(self, values: FloatArray) -> FloatArray:
        return values[..., 0] if self._single_output else values

    def predict_partials(self, X: Any) -> FloatArray:
        """All third partials at once, shape ``(n_queries, C(d+2, 3))`` (``(.., k)`` for k outputs).

        Columns follow :func:`sph3learn.schemes.localnd.third_order_indices`:
        for 2-D ``[f_xxx, f_xxy, f_xyy, f_yyy]``, for 3-D the 10 partials
        ``(3,0,0), (2,1,0), (2,0,1), (1,2,0), (1,1,1), (1,0,2), (0,3,0), ...``.
        One local solve per query gives them all.
        """
        q = self._queries_nd(X)
        return self._out(self._partials(q, third_order_indices(q.shape[1])).values)

    def predict_gradient_laplacian(self, X: Any) -> FloatArray:
        """``grad(laplacian f)``, shape ``(n_queries, d)``: ``sum_j d_i d_j^2 f``."""
        q = self._queries_nd(X)
        dim = q.shape[1]
        orders = np.array(
            [
                np.eye(dim, dtype=np.intp)[i] + 2 * np.eye(dim, dtype=np.intp)[j]
                for i in range(dim)
                for j in range(dim)
            ]
        )
        vals = self._partials(q, orders).values.reshape(len(q), dim, dim, -1).sum(axis=2)
        return self._out(vals)

    def predict_directional(self, X: Any, direction: Any) -> FloatArray:
        """Third directional derivative ``(v . grad)^3 f = sum_|a|=3 (3!/a!) v^a d^a f``.

        ``direction`` is normalised to a unit vector.
        """
        q = self._queries_nd(X)
        v = np.asarray(direction, dtype=np.float64).reshape(-1)
        if v.shape != (q.shape[1],) or not np.all(np.isfinite(v)) or not np.any(v):
            raise ValueError(f"direction must be a non-zero finite vector of length {q.shape[1]}")
        v = v / np.linalg.norm(v)
        orders = third_order_indices(q.shape[1])
        coef = np.array(
            [6.0 / np.prod([factorial(int(a)) for a in row]) * np.prod(v**row) for row in orders]
        )
        vals = np.einsum("t,qtk->qk", coef, self._partials(q, orders).values)
        return self._out(vals)

    def _predict_nd(self, X: Any, return_std: bool):  # type: ignore[no-untyped-def]
        q = self._queries_nd(X)
        est = self._partials(q, self._alpha[None, :])
        values = self._out(est.values[:, 0, :])
        if not return_std:
            return values
        std = est.weight_norm[:, 0, None] * self._noise_nd()[None, :]
        return values, self._out(std)
