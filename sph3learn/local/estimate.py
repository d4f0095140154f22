"""The engine's settings and its one result type.

:class:`FitSettings` replaces the positional tuples the local fits used to pass
along; :class:`LocalEstimate` is what every fit, anchored evaluation and scheme
returns (``None`` for the fields a caller did not ask for).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .windows import DEFAULT_BLOCK

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class FitSettings:
    """How a local fit is made, whatever its neighbourhood.

    Attributes
    ----------
    degree : int
        Total polynomial degree ``p``.
    window : str
        Window weight, see :data:`sph3learn.kernels.WINDOWS`.
    max_neighbours : int or None
        1-D: thin windows holding more particles than this to every ``k``-th one
        (exact data only).
    counts : ndarray (n,) or None
        Multiplicity of each particle (merged duplicates): it counts ``c_j``
        times in the fit and has variance ``sigma^2 / c_j``.
    block : int
        Target (point, neighbour) pairs per chunk (bounds memory).
    unit : float or None
        Length in which weights are expressed: a weight of order ``alpha``
        estimates ``unit^|alpha| d^alpha f`` (``None``: x units).  The anchored
        evaluation asks for its lattice scale, so that no ``h^-p`` is formed
        (no overflow at extreme scales: work in local, scaled coordinates).
    moment_degree : int or None
        1-D: highest degree of the moment path for wide windows (``None``:
        :data:`sph3learn.local.moments1d.MAX_DEGREE`).  The noisy selectors
        raise it: the digits the monomial moments lose lie far below the noise.
    """

    degree: int
    window: str = "triweight"
    max_neighbours: int | None = None
    counts: FloatArray | None = None
    block: int = DEFAULT_BLOCK
    unit: float | None = None
    moment_degree: int | None = None

    @classmethod
    def of(cls, fit: FitSettings | int) -> FitSettings:
        """``fit`` itself, or the default settings of degree ``fit``.

        Parameters
        ----------
        fit : FitSettings or int
            Settings, or a degree.

        Returns
        -------
        FitSettings
        """
        return fit if isinstance(fit, FitSettings) else cls(int(fit))


@dataclass(frozen=True)
class LocalEstimate:
    """Derivative estimates of a batch of queries.

    Attributes
    ----------
    values : ndarray (Q, T, k)
        ``d^alpha f`` for each requested order and output column.
    weight_norm : ndarray (Q, T) or None
        ``sqrt(sum_j w_j^2 / c_j)`` in x units: the standard error per unit noise.
    rounding : ndarray (Q, T, k) or None
        ``eps ||w||_2 ||f_window||_2``: a bound on the rounding error of the sum.
    reach : ndarray (Q,) or None
        Neighbourhood reach used after any widening (1-D ``h``, ``K`` or radius).
    rcond : ndarray (Q,) or None
        Pivot ratio of each local Gram matrix.
    """

    values: FloatArray
    weight_norm: FloatArray | None = None
    rounding: FloatArray | None = None
    reach: FloatArray | None = None
    rcond: FloatArray | None = None
