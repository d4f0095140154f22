"""The corrected fits inside a fitted ``scheme="corrected"``, and the scheme rebuilt around them.

``scheme="corrected"`` fits to one of three shapes (:data:`~sph3learn.schemes.model.LOCAL_FITS`):
one :class:`~sph3learn.schemes.corrected.CorrectedScheme`, a
:class:`~sph3learn.schemes.columns.DegreeBlend` of them (degrees blended along
x), or :class:`~sph3learn.schemes.columns.ColumnGroups` (a choice per column,
each group either of the first two).  A face that works on the corrected fits
themselves (:mod:`sph3learn.dask` moves them onto partitions, plans halos from
their reach, and sets their thinning cap for the whole data) reaches them only
through :func:`corrected_fits` and :func:`rebuild`, so that a new shape, or a
change to one, touches this file and not the faces.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace
from typing import Any

from ..particles import ParticleSet
from .columns import ColumnGroups, DegreeBlend
from .corrected import CorrectedScheme

Fit = Callable[[CorrectedScheme, ParticleSet | None], Any]
"""``(fit, its particles or None) -> the fit that replaces it``."""


def _not_local(scheme: Any) -> ValueError:
    return ValueError(
        f"not a fit of scheme='corrected': {type(scheme).__name__} (the paper's schemes and "
        "CSPM hold no corrected fits to move)"
    )


def corrected_fits(scheme: Any) -> list[CorrectedScheme]:
    """Every :class:`~sph3learn.schemes.corrected.CorrectedScheme` inside ``scheme``, in order.

    Parameters
    ----------
    scheme : CorrectedScheme or DegreeBlend or ColumnGroups
        A fitted ``scheme="corrected"``.

    Returns
    -------
    list of CorrectedScheme
        The scheme itself; a blend's parts; each group's fits, group by group.

    Raises
    ------
    ValueError
        For the paper's schemes and CSPM.
    """
    if isinstance(scheme, CorrectedScheme):
        return [scheme]
    if isinstance(scheme, DegreeBlend):
        return [fit for part in scheme.parts for fit in corrected_fits(part)]
    if isinstance(scheme, ColumnGroups):
        return [fit for _, sub in scheme.groups for fit in corrected_fits(sub)]
    raise _not_local(scheme)


def rebuild(scheme: Any, fit: Fit, particles: ParticleSet | None = None) -> Any:
    """``scheme`` with each of its corrected fits ``s`` replaced by ``fit(s, particles_s)``.

    The containers keep their choice, noise and frame.  With ``particles``
    given they hold these instead of their own, and ``particles_s`` is what
    each fit reads: ``particles`` itself, or a group's columns of it
    (:meth:`~sph3learn.particles.ParticleSet.with_columns`) where the columns
    chose in several groups; without, ``particles_s`` is ``None``.

    Parameters
    ----------
    scheme : CorrectedScheme or DegreeBlend or ColumnGroups
        A fitted ``scheme="corrected"``.
    fit : callable
        ``(CorrectedScheme, ParticleSet or None) -> CorrectedScheme``.
    particles : ParticleSet, optional
        Particles (same columns as ``scheme``'s) for the rebuilt scheme.

    Returns
    -------
    A scheme of the same shape.

    Raises
    ------
    ValueError
        For the paper's schemes and CSPM.
    """
    moved = {} if particles is None else {"particles": particles}
    if isinstance(scheme, CorrectedScheme):
        return fit(scheme, particles)
    if isinstance(scheme, DegreeBlend):
        parts = [rebuild(part, fit, particles) for part in scheme.parts]
        return replace(scheme, parts=parts, **moved)
    if isinstance(scheme, ColumnGroups):
        several = particles is not None and len(scheme.groups) > 1
        groups = [
            (cols, rebuild(sub, fit, particles.with_columns(cols) if several else particles))
            for cols, sub in scheme.groups
        ]
        return replace(scheme, groups=groups, **moved)
    raise _not_local(scheme)
