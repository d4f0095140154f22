"""The registry of schemes: one line per scheme name, from validated parameters to a fitted scheme.

A new scheme is one module with a ``fit_*`` function returning an object of the
:class:`~sph3learn.schemes.base.Scheme` protocol, plus one line in :data:`BUILDERS`.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from ..particles import ParticleSet
from ..selection.plan import Plan
from .base import Scheme
from .corrected import fit_corrected
from .cspm import fit_cspm
from .gridded import fit_gridded


def _corrected(particles: ParticleSet, params: dict[str, Any], n_jobs: int) -> Scheme:
    return fit_corrected(
        particles, params["h"], params["degree"], params["window"], params["rtol"], n_jobs,
        params["adapt"], params["outliers"],
    )  # fmt: skip


def _no_plan(params: dict[str, Any]) -> None:
    if isinstance(params["h"], Plan):
        raise ValueError(
            f"h=Plan is for scheme='corrected' (its h='auto' fits make plans); "
            f"scheme={params['scheme']!r} takes a number or 'auto'"
        )


def _cspm(particles: ParticleSet, params: dict[str, Any], n_jobs: int) -> Scheme:
    _no_plan(params)
    return fit_cspm(
        particles, params["h"], params["derivative_kernel"], degree=params["degree"],
        window=params["window"], rtol=params["rtol"], n_jobs=n_jobs,
    )  # fmt: skip


def _gridded(particles: ParticleSet, params: dict[str, Any], n_jobs: int) -> Scheme:
    _no_plan(params)
    return fit_gridded(
        particles, params["scheme"], params["h"], params["boundary"], degree=params["degree"],
        window=params["window"], rtol=params["rtol"], n_jobs=n_jobs,
    )  # fmt: skip


BUILDERS: dict[str, Callable[[ParticleSet, dict[str, Any], int], Scheme]] = {
    "corrected": _corrected,
    "cspm": _cspm,
    "trapezoid": _gridded,
    "simpson": _gridded,
}
"""Scheme name -> builder ``(particles, validated params, n_jobs) -> Scheme``."""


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
    return BUILDERS[params["scheme"]](particles, params, n_jobs)
