"""The schemes behind one protocol (:mod:`.base`): gridded (eqs. 12, 13), CSPM (15), corrected.

:func:`~sph3learn.schemes.registry.fit_scheme` is the one dispatch from validated
parameters to a fitted scheme object; :func:`~sph3learn.schemes.model.fit_model`, the
only way any face obtains a fitted model, calls it.
"""

from __future__ import annotations

from .base import Estimate, Scheme, SparseWeights, rows_weight_matrix
from .columns import ColumnGroups, DegreeBlend
from .corrected import CorrectedScheme, fit_corrected
from .cspm import CSPMScheme, fit_cspm
from .gridded import GriddedScheme, fit_gridded
from .model import Model, fit_model
from .registry import fit_scheme

__all__ = [
    "ColumnGroups",
    "CSPMScheme",
    "CorrectedScheme",
    "DegreeBlend",
    "Estimate",
    "GriddedScheme",
    "Model",
    "Scheme",
    "SparseWeights",
    "fit_corrected",
    "fit_cspm",
    "fit_gridded",
    "fit_model",
    "fit_scheme",
    "rows_weight_matrix",
]
