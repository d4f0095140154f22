"""The schemes behind one protocol (:mod:`.base`): gridded (eqs. 12, 13), CSPM (15), corrected.

:func:`fit_scheme` is the one dispatch from validated parameters to a fitted
scheme object; the estimator and every face call it.
"""

from __future__ import annotations

from typing import Any

from ..particles import ParticleSet
from .base import Estimate, Scheme, SparseWeights, rows_weight_matrix
from .columns import ColumnGroups, DegreeBlend
from .corrected import CorrectedScheme, fit_corrected
from .cspm import CSPMScheme, fit_cspm
from .gridded import GriddedScheme, fit_gridded


def fit_scheme(particles: ParticleSet, params: dict[str, Any], n_jobs: int = 1) -> Scheme:
    """Build the scheme ``params["scheme"]`` on ``particles`` (parameters already validated).

    Parameters
    ----------
    particles : ParticleSet
        The fitted particles.
    params : dict
        Validated estimator parameters (``scheme``, ``h``, ``degree``, ...).
    n_jobs : int
        Resolved thread count.

    Returns
    -------
    Scheme
    """
    name = params["scheme"]
    common = dict(degree=params["degree"], window=params["window"], rtol=params["rtol"])
    if name == "corrected":
        return fit_corrected(
            particles, params["h"], n_jobs=n_jobs, adapt=params["adapt"],
            outliers=params["outliers"], **common,
        )  # fmt: skip
    if name == "cspm":
        return fit_cspm(
            particles, params["h"], params["derivative_kernel"], n_jobs=n_jobs, **common
        )
    return fit_gridded(particles, name, params["h"], params["boundary"], n_jobs=n_jobs, **common)


__all__ = [
    "ColumnGroups",
    "CSPMScheme",
    "CorrectedScheme",
    "DegreeBlend",
    "Estimate",
    "GriddedScheme",
    "Scheme",
    "SparseWeights",
    "fit_scheme",
    "rows_weight_matrix",
]
