"""A fitted model read line by line: what the gridded-field faces ask of a scheme.

:func:`sph3learn.fields.derivative` fits one model whose columns are the lines
of a field.  With ``h="auto"`` on many lines it makes the choice on a sample
of them and evaluates every line with the setting of its nearest sampled line
on its own samples.  That needs, of the fitted scheme, which (sub-)scheme
serves each column (:func:`column_schemes`), the same setting on other samples
(:func:`with_samples`) and the noise level at the nodes (:func:`noise_at`);
the answers depend on the scheme's form (one setting, degrees blended along x,
a choice per column), so they live here, beside those forms, and the faces
never look at a concrete scheme class.  Whether a setting's weights depend on
the positions alone is :func:`sph3learn.schemes.shared.shares_weights`.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .columns import ColumnGroups, DegreeBlend

FloatArray = NDArray[np.float64]


def column_schemes(scheme: Any, k: int) -> list[Any]:
    """The fitted (sub-)scheme serving each of the ``k`` columns of ``scheme``.

    Parameters
    ----------
    scheme : Scheme
        A fitted corrected scheme (one setting, a blend of degrees, or a choice
        per column).
    k : int
        Number of columns.

    Returns
    -------
    list
        One scheme per column; columns of one group share the same object.
    """
    if not isinstance(scheme, ColumnGroups):
        return [scheme] * k
    out: list[Any] = [None] * k
    for cols, sub in scheme.groups:
        for c in cols:
            out[int(c)] = sub
    return out


def with_samples(scheme: Any, f: FloatArray) -> Any:
    """``scheme``'s setting (``h(x)``, degree along x) on other samples ``f (n, k)``.

    The noise level is left to be estimated from ``f`` on first use.

    Parameters
    ----------
    scheme : Scheme
        A fitted corrected scheme of one setting or a blend of degrees (a part of
        :func:`column_schemes`).
    f : ndarray (n, k)
        Samples at the scheme's particles.

    Returns
    -------
    Scheme
    """
    if isinstance(scheme, DegreeBlend):
        parts = [replace(part, particles=part.particles.with_samples(f), noise=None)
                 for part in scheme.parts]  # fmt: skip
        return replace(scheme, particles=scheme.particles.with_samples(f), parts=parts)
    return replace(scheme, particles=scheme.particles.with_samples(f), noise=None)


def noise_at(scheme: Any, x: FloatArray, sigma: FloatArray) -> FloatArray:
    """The noise standard deviation at 1-D positions ``x``, per column, ``(len(x), k)``.

    ``sigma(x)`` where the fit estimated one (noisy 1-D data with ``h="auto"``),
    else the constant ``sigma`` per column.

    Parameters
    ----------
    scheme : Scheme
        The fitted scheme.
    x : ndarray (Q,)
        Positions.
    sigma : ndarray (k,)
        The scheme's noise level per column (:meth:`Model.noise_std`).

    Returns
    -------
    ndarray (Q, k)
    """
    profile = getattr(scheme, "noise_profile", None)
    if profile is None:
        return np.broadcast_to(np.asarray(sigma, dtype=np.float64)[None, :], (len(x), len(sigma)))
    return np.asarray(profile.at(x), dtype=np.float64)
