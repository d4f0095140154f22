"""The moment-corrected scheme as a scheme object: setting resolved at fit, any d.

The corrected scheme enforces the paper's moment conditions (eqs. (5)-(6))
discretely: at every query the weights ``w_j`` satisfy
``sum_j w_j (x_j - x)^alpha = alpha! delta_{alpha, 3}`` for every ``|alpha| <= p``,
so the estimate is exact for polynomials of degree ``p``
(:mod:`sph3learn.local.basis`).  :func:`fit_corrected` resolves everything a
query can need -- the smoothing length ``h`` (1-D half-width) or the
neighbourhood (``K`` nearest or radius ``h`` in N-D), the degree, the thinning
of exact data, whether anchored evaluation pays -- and returns a
:class:`CorrectedScheme` that only evaluates.

Meaning of ``h`` (one per dimension, reported as ``h``):

* 1-D: the window half-width; the support radius is ``TAPER * h``;
* N-D with a float ``h``: the ball radius;
* N-D with ``h="auto"``: the median distance to the ``K``-th neighbour (the
  neighbourhood itself is the ``K`` nearest particles).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy import sparse

from ..exceptions import Sph3learnWarning
from ..local.anchored import Lattice, anchored_estimate, anchored_weights, direct_weights
from ..local.basis import RCOND_FLOOR, basis_matrix, batched_cholesky
from ..local.estimate import FitSettings
from ..local.grid_filter import MAX_FILTER_TAPS, GridFilter, grid_filter
from ..local.knn import basis_size, default_neighbours
from ..local.neighbourhoods import Ball, NearestNeighbours, Neighbourhood, SortedWindows
from ..local.profile import HProfile
from ..local.window1d import exact_data_neighbours, min_particles
from ..local.windows import TAPER
from ..parallel import map_queries
from ..particles import ParticleSet
from ..selection.exact import DEGREES, BandwidthChoice
from ..selection.lepskii_nd import NOISY_DEGREES_ND, NeighbourChoice, select_neighbours_lepskii
from ..selection.noise import NoiseProfile, looks_exact, noise_std, noise_std_nd
from ..selection.plan import Plan, choose, few_points_plan, read_samples
from .base import Estimate, QueryFrame, SparseWeights
from .columns import ColumnGroups, DegreeBlend

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]

DEFAULT_DEGREE = 6
"""Degree of a fixed ``h`` with ``degree="auto"`` in 1-D."""
FEW_POINTS = 13
"""With at most this many distinct x, ``h="auto"`` (1-D) fits the polynomial of degree
``n - 1`` through all points (:func:`_fit_few_points`): too few to choose an h from."""
MAX_AUTO_DEGREE = max(DEGREES)
"""The highest degree the few-points fit uses (the top of the automatic choice's degrees)."""

QUERY_FLOPS = 2e8
"""``degree="auto"`` in N-D is lowered while one fit costs more than this (about 0.1 s):
in 10-D degree 4 needs 2022 neighbours and 1001 basis functions (2e9 flops a query)."""

MAX_ND_COLUMNS = 16
"""Noisy N-D data: columns up to which each column chooses its own ``(K, degree)``
(each choice climbs its own ``K`` ladder)."""

DEFAULT_DEGREE_ND = {2: 6, 3: 5}
"""Default total degree per dimension on exact N-D data (4 beyond 3-D)."""


def auto_degree_nd(dim: int, n: int) -> int:
    """``degree="auto"`` on exact N-D data: the default, lowered while it needs more than ``n``.

    Never below 3 (a third derivative); a degree-``p`` fit needs ``C(p + d, d)``
    distinct points.

    Parameters
    ----------
    dim : int
        Dimension ``d``.
    n : int
        Number of distinct particles.

    Returns
    -------
    int

    Examples
    --------
    >>> auto_degree_nd(2, 4000), auto_degree_nd(2, 20), auto_degree_nd(3, 30)
    (6, 4, 3)
    """
    degree = DEFAULT_DEGREE_ND.get(dim, 4)
    while degree > 3 and (basis_size(dim, degree) > n or query_cost(dim, degree) > QUERY_FLOPS):
        degree -= 1
    return degree


def query_cost(dim: int, degree: int) -> int:
    """Flops of one default fit, ``K C(p+d, d)^2`` (the Gram matrix of ``K`` neighbours).

    Examples
    --------
    >>> query_cost(2, 6), query_cost(10, 3)
    (47040, 48423232)
    """
    nb = basis_size(dim, degree)
    return default_neighbours(dim, degree) * nb * nb


def _check_cost(dim: int, degree: int) -> None:
    """Refuse a default setting whose one fit costs more than :data:`QUERY_FLOPS` x 10."""
    cost = query_cost(dim, degree)
    if cost > 10 * QUERY_FLOPS:
        raise ValueError(
            f"a degree-{degree} fit in {dim} dimensions has {basis_size(dim, degree)} basis "
            f"functions and {default_neighbours(dim, degree)} neighbours: about {cost:.1e} "
            "flops per query point; reduce the dimension, or pass degree=3 and a fixed h "
            "to accept the cost"
        )


@dataclass
class CorrectedScheme:
    """A fitted corrected scheme (see the module docstring for ``h``).

    Attributes
    ----------
    particles : ParticleSet
        The fitted particles.
    h : float
        1-D half-width, N-D ball radius, or N-D median ``K``-th-neighbour distance.
    degree : int
        Local polynomial degree ``p``.
    window : str
        Window weight of the local fits.
    neighbours : int or None
        N-D ``K`` (``None`` for a ball or in 1-D).
    radius : float or None
        N-D ball radius (a float ``h``).
    max_neighbours : int or None
        1-D thinning cap of exact data (``None``: every particle counts).
    anchored : bool
        N-D ``K`` nearest: whether fits run on the anchor lattice (reported; the
        neighbourhood decides it the same way at every evaluation).
    choice : BandwidthChoice or NeighbourChoice or None
        Diagnostics of the automatic choice.
    noise : ndarray (k,) or None
        Noise standard deviation per column, once estimated.
    n_jobs : int
        Threads for :meth:`evaluate`.
    frame : QueryFrame or None
        How the estimator reads queries (set by the estimator).
    user_h : bool
        ``h`` was given by the user: :meth:`evaluate` warns
        (:class:`~sph3learn.exceptions.Sph3learnWarning`) where it had to widen it.
    profile : HProfile or None
        1-D: a half-width ``h(x)`` that varies along x (``h`` is its typical value).
    noise_profile : NoiseProfile or None
        1-D noisy data: ``sigma(x)`` per column, used by ``return_std``.
    moment_degree : int or None
        1-D: highest degree of the moment path of direct fits
        (:class:`~sph3learn.local.estimate.FitSettings`; ``None``: the default).
        The fit's probes on noisy data raise it, whose noise lies far above the
        digits the monomial moments lose; ``predict`` keeps the default.
    plan : Plan or None
        ``h="auto"`` in 1-D: the choice this scheme applies
        (:mod:`sph3learn.selection.plan`).
    """

    particles: ParticleSet
    h: float
    degree: int
    window: str
    neighbours: int | None = None
    radius: float | None = None
    max_neighbours: int | None = None
    anchored: bool = False
    choice: BandwidthChoice | NeighbourChoice | None = None
    noise: FloatArray | None = field(default=None, repr=False)
    n_jobs: int = 1
    frame: QueryFrame | None = field(default=None, repr=False)
    user_h: bool = False
    profile: HProfile | None = field(default=None, repr=False)
    noise_profile: NoiseProfile | None = field(default=None, repr=False)
    moment_degree: int | None = None
    plan: Plan | None = field(default=None, repr=False, compare=False)
    _filters: dict[None, GridFilter | None] = field(
        default_factory=dict, init=False, repr=False, compare=False
    )

    def noise_std(self) -> FloatArray:
        """Noise standard deviation per column, from pilot residuals (cached).

        Returns
        -------
        ndarray (k,)
        """
        if self.noise is None:
            self.noise = estimate_noise(self.particles, self.window)
        return self.noise

    def neighbourhood(self) -> Neighbourhood:
        """The engine's neighbourhood of this setting (1-D window, ``K`` nearest or ball).

        Returns
        -------
        Neighbourhood
        """
        p = self.particles
        fit = FitSettings(
            self.degree, self.window, self.max_neighbours, p.counts,
            moment_degree=self.moment_degree,
        )  # fmt: skip
        if p.dim == 1:
            return SortedWindows(p.x1, self.h, fit, self.profile)
        if self.radius is not None:
            return Ball(p.tree, p.x, self.radius, fit)
        assert self.neighbours is not None
        return NearestNeighbours(p.tree, p.x, self.neighbours, self.h, fit)

    def evaluate(
        self, queries: FloatArray, orders: IntArray, need_norm: bool, direct: bool = False
    ) -> Estimate:
        """Estimates of the multi-indices ``orders (T, d)`` at ``queries (Q, d)``.

        Anchored fits where they pay (:mod:`sph3learn.local.anchored`), else one
        fit per query; split over ``n_jobs`` threads.  ``direct`` asks for one
        fit per query (no anchors, no grid filter): a few scattered probes,
        whose anchors would each fit an explicit weight vector.

        Parameters
        ----------
        queries : ndarray (Q, d)
            Query positions.
        orders : ndarray (T, d) of int
            Derivative multi-indices.
        need_norm : bool
            Also return the weight norms.

        Returns
        -------
        Estimate

        Raises
        ------
        ValueError
            If an order exceeds the degree.
        """
        top = int(orders.sum(axis=1).max())
        if top > self.degree:
            raise ValueError(f"derivative order {top} exceeds degree {self.degree}")
        nb, f = self.neighbourhood(), self.particles.f
        if direct:
            est = nb.estimate(f, queries, orders, need_norm)
            return Estimate(est.values, est.weight_norm if need_norm else None, reach=est.reach)
        if self.fits_at_queries:
            est = map_queries(
                lambda chunk: self._direct_estimate(nb, chunk, orders, need_norm),
                queries,
                self.n_jobs,
            )
        else:
            est = map_queries(
                lambda chunk: anchored_estimate(nb, f, chunk, orders, need_norm),
                queries,
                self.n_jobs,
            )
        if self.user_h and est.reach is not None and not self.neighbours:
            _warn_widened(est.reach, self.h, self.particles.dim)
        return est

    @property
    def fits_at_queries(self) -> bool:
        """Whether queries take the grid path: a 1-D uniform grid at one h (no anchor lattice).

        There every interior node is one correlation with the model's filter
        (:meth:`grid_filter`), a query between two such nodes the blend of their
        Taylor polynomials (steps under one spacing), and every other query one
        fit where it is.  Which path a query takes depends on the fitted model
        and its own window only, never on the other queries asked with it.
        """
        p = self.particles
        return (
            p.dim == 1
            and self.profile is None
            and p.counts is None
            and self.max_neighbours is None
            and p.grid is not None
        )

    def grid_filter(self) -> GridFilter | None:
        """The filters of every interior node of the grid at this setting (cached).

        A fit at an interior node of a uniform grid is one correlation: the same
        weights at every node (:mod:`sph3learn.local.grid_filter`), taken once
        per model for every order up to the degree, so that :meth:`evaluate` and
        :meth:`weights` apply the same taps.  ``None`` off a grid or where the
        filter cannot serve (the queries are then fitted one by one).
        """
        if not self.fits_at_queries:
            return None
        if None not in self._filters:
            fit = FitSettings(self.degree, self.window)
            span = self.neighbourhood().span  # h is capped at half the whole data's span
            self._filters[None] = grid_filter(self.particles.x1, self.h, fit, span)
        return self._filters[None]

    def _grid_paths(
        self, queries: FloatArray
    ) -> tuple[GridFilter | None, list[IntArray], IntArray, IntArray]:
        """Rows of ``queries`` at served nodes, in served cells, and the rest; the nodes."""
        filt = self.grid_filter()
        empty = np.zeros(0, dtype=np.intp)
        if filt is None:
            return None, [empty, empty, np.arange(len(queries))], empty, empty
        x, q = self.particles.x1, queries[:, 0]
        node_rows, nodes = filt.nodes(x, q)
        cell_rows, left = filt.cells(x, q, node_rows)
        rest = np.ones(len(queries), dtype=bool)
        rest[node_rows] = rest[cell_rows] = False
        return filt, [node_rows, cell_rows, np.flatnonzero(rest)], nodes, left

    def _direct_estimate(
        self, nb: Neighbourhood, queries: FloatArray, orders: IntArray, need_norm: bool
    ) -> Estimate:
        """The grid path (:attr:`fits_at_queries`): nodes, cells, then one fit per query."""
        f, x = self.particles.f, self.particles.x1
        filt, (node_rows, cell_rows, rest), nodes, left = self._grid_paths(queries)
        parts = []
        if filt is not None:
            alpha = orders[:, 0]
            if len(node_rows):
                parts.append((node_rows, filt.estimate(f, nodes, alpha, need_norm)))
            if len(cell_rows):
                est = filt.blend(f, x, queries[cell_rows, 0], left, alpha, need_norm)
                parts.append((cell_rows, est))
        if len(rest) or not parts:  # explicit weights: the numbers weights() gives
            assert isinstance(nb, SortedWindows)
            parts.append((rest, nb.estimate_by_weights(f, queries[rest], orders, need_norm)))
        if len(parts) == 1 and len(parts[0][0]) == len(queries):
            est = parts[0][1]
            return Estimate(est.values, est.weight_norm if need_norm else None, reach=est.reach)
        return _merge(len(queries), parts, need_norm)

    def weights(self, queries: FloatArray, order: IntArray) -> SparseWeights:
        """``W (Q, n)`` with ``W.apply(particles.f)`` equal to :meth:`evaluate`.

        Anchored: the Taylor blend ``C`` after the anchors' weights ``A``; on the
        grid path the filter's rows, the cells' blended rows and one fit's
        weights per other query.

        Parameters
        ----------
        queries : ndarray (Q, d)
            Query positions.
        order : ndarray (d,) of int
            The one multi-index.

        Returns
        -------
        SparseWeights
        """
        nb, n = self.neighbourhood(), self.particles.n
        if not self.fits_at_queries:
            return SparseWeights(anchored_weights(nb, queries, order, n))
        filt, (node_rows, cell_rows, rest), nodes, left = self._grid_paths(queries)
        if filt is None:
            return SparseWeights((direct_weights(nb, queries, order, n),))
        alpha, x = int(order[0]), self.particles.x1
        blocks = [
            filt.matrix(nodes, alpha, n),
            filt.blend_matrix(x, queries[cell_rows, 0], left, alpha, n),
        ]
        if len(rest):
            blocks.append(direct_weights(nb, queries[rest], order, n))
        stacked = sparse.vstack(blocks, format="csr")
        position = np.concatenate([node_rows, cell_rows, rest])  # stacked row -> query
        back = np.empty(len(queries), dtype=np.intp)
        back[position] = np.arange(len(queries))
        return SparseWeights((sparse.csr_array(stacked[back]),))


def _merge(total: int, parts: list[tuple[IntArray, Any]], need_norm: bool) -> Estimate:
    """One estimate from the paths' estimates at their rows (every row in one part)."""
    first = parts[0][1]
    values = np.empty((total, *first.values.shape[1:]))
    has_norm = need_norm and all(est.weight_norm is not None for _, est in parts)
    norm = np.empty((total, first.values.shape[1])) if has_norm else None
    has_reach = all(est.reach is not None for _, est in parts)
    reach = np.empty(total) if has_reach else None
    for rows, est in parts:
        values[rows] = est.values
        if norm is not None:
            norm[rows] = est.weight_norm
        if reach is not None:
            reach[rows] = est.reach
    return Estimate(values, norm, reach=reach)


def _warn_widened(reach: FloatArray, h: float, dim: int) -> None:
    """Warn (once per call) where a user's ``h`` had to be widened to make the fit solvable."""
    wider = reach > h * (1 + 1e-9)
    if wider.any():
        what = "half-width" if dim == 1 else "ball radius"
        warnings.warn(
            f"h={h:.4g} was widened at {int(wider.sum())} of {len(reach)} queries (to "
            f"{reach[wider].min():.4g} .. {reach[wider].max():.4g}): the {what} must hold "
            "enough particles for a solvable degree-p fit; pass a larger h",
            Sph3learnWarning,
            stacklevel=4,
        )


def estimate_noise(particles: ParticleSet, window: str) -> FloatArray:
    """Noise standard deviation per column (:mod:`sph3learn.selection.noise`).

    Parameters
    ----------
    particles : ParticleSet
        The fitted particles.
    window : str
        Window of the pilot fits.

    Returns
    -------
    ndarray (k,)
    """
    p = particles
    if p.dim == 1:
        return noise_std(p.x1, p.f, window=window, counts=p.counts)
    return noise_std_nd(p.tree, p.x, p.f, window=window, counts=p.counts)


def fit_corrected(
    particles: ParticleSet,
    h: float | str,
    degree: int | str,
    window: str = "triweight",
    rtol: float = 1e-8,
    n_jobs: int = 1,
    adapt: str = "local",
    outliers: str = "clip",
) -> CorrectedScheme | DegreeBlend | ColumnGroups:
    """Resolve the corrected scheme's setting on ``particles``.

    Parameters
    ----------
    particles : ParticleSet
        The fitted particles.
    h : float or "auto"
        See the module docstring.  ``"auto"`` balances truncation and rounding
        on exact data (:func:`sph3learn.selection.exact.select_bandwidth`) and
        truncation and noise on noisy data (Lepskii,
        :mod:`sph3learn.selection.lepskii`).
    degree : int or "auto"
        Local polynomial degree ``p``.
    window : str
        Window weight of the local fits.
    rtol : float
        Accuracy goal of ``h="auto"`` on exact data.
    n_jobs : int
        Resolved thread count for evaluations.
    adapt : {"local", "global"}
        ``h="auto"`` on noisy 1-D data: ``"local"`` chooses ``h(x)`` and the
        degree per column (:mod:`sph3learn.selection.local`; columns that
        choose differently give a :class:`ColumnGroups`), ``"global"`` one
        ``h`` and degree for every point and column.
    outliers : {"clip", "keep"}
        ``h="auto"`` on noisy 1-D data: clip gross outliers before the choice
        and the fit (:mod:`sph3learn.selection.robust`; a
        :class:`~sph3learn.exceptions.Sph3learnWarning` says when more samples
        moved than Gaussian noise would explain), or keep every sample.

    Returns
    -------
    CorrectedScheme or ColumnGroups

    Raises
    ------
    ValueError
        With too few (distinct) particles for the degree.
    """
    if particles.dim > 1:
        if isinstance(h, Plan):
            raise ValueError(f"h=Plan is for 1-D data; got {particles.dim}-D X")
        return _fit_nd(particles, h, degree, window, n_jobs)
    p = particles
    if isinstance(h, Plan):  # another series fitted the same way: its own noise, the choice
        if degree != "auto":
            raise ValueError(f"h=Plan carries its degrees: leave degree='auto', got {degree!r}")
        if h.groups[0].kind == "few":
            h.check(p)
            return _fit_few_points(p, h.groups[0].choice.parts[0][0], window, n_jobs)
        reading = read_samples(p, window, outliers)
        return apply_plan(reading.particles, h.for_data(p, reading), window, n_jobs)
    if h == "auto" and p.n <= FEW_POINTS:
        return _fit_few_points(p, degree, window, n_jobs)
    if h == "auto":
        reading = read_samples(p, window, outliers)
        plan = choose(reading, degree, window, rtol, adapt)
        return apply_plan(reading.particles, plan, window, n_jobs)
    degree_used = DEFAULT_DEGREE if degree == "auto" else int(degree)
    return _part(p, float(h), degree_used, window, None, n_jobs, None, True)


def apply_plan(
    p: ParticleSet, plan: Plan, window: str, n_jobs: int
) -> CorrectedScheme | DegreeBlend | ColumnGroups:
    """The fitted model of a :class:`~sph3learn.selection.plan.Plan` on ``p``.

    Per group: one scheme per part (degree, ``h(x)``), blended by the group's
    knots where there are several (:class:`DegreeBlend`); groups of columns that
    chose differently in a :class:`ColumnGroups`.  Exact data's parts at one ``h``
    are thinned where that pays (:func:`_part`).

    Parameters
    ----------
    p : ParticleSet
        The particles as read (:func:`~sph3learn.selection.plan.read_samples`).
    plan : Plan
        The choice.
    window : str
        Window of the fits.
    n_jobs : int
        Threads for evaluations.

    Returns
    -------
    CorrectedScheme, DegreeBlend or ColumnGroups
    """
    noise, profile = plan.noise, plan.noise_profile
    schemes: list[tuple[IntArray, CorrectedScheme | DegreeBlend]] = []
    for g in plan.groups:
        cols, choice = g.columns, g.choice
        whole = len(plan.groups) == 1
        sub = p if whole else p.with_columns(cols)
        sub_noise = None if profile is None else (profile if whole else profile.columns(cols))
        one: CorrectedScheme | DegreeBlend
        if g.kind == "local":
            parts = [
                CorrectedScheme(
                    sub, prof.typical, deg, window, choice=choice.as_bandwidth(),
                    noise=noise[cols], n_jobs=n_jobs, profile=None if prof.constant else prof,
                    noise_profile=sub_noise,
                )
                for deg, prof in choice.parts
            ]  # fmt: skip
            one = (
                parts[0] if len(parts) == 1
                else DegreeBlend(sub, parts, choice, noise[cols], noise_profile=sub_noise)
            )  # fmt: skip
        elif g.kind == "regions":  # exact data: parts[0] the interior's, parts[1] the ends'
            parts = [
                _part(sub, prof.typical, deg, window, noise[cols], n_jobs, None, False)
                for deg, prof in choice.parts
            ]
            one = DegreeBlend(sub, parts, choice, noise[cols])
        else:
            ((deg, prof),) = choice.parts
            one = _part(sub, prof.typical, deg, window, noise[cols], n_jobs, g.bandwidth, False)
        schemes.append((cols, one))
    if len(schemes) == 1:
        return replace(schemes[0][1], plan=plan)
    return ColumnGroups(p, schemes, noise, noise_profile=profile, plan=plan)


def _part(
    p: ParticleSet,
    h_used: float,
    degree_used: int,
    window: str,
    noise: FloatArray | None,
    n_jobs: int,
    choice: BandwidthChoice | None,
    user_h: bool,
) -> CorrectedScheme:
    """One corrected scheme at ``(h, degree)``, thinned where exact data allow it."""
    if p.n < min_particles(degree_used):
        raise ValueError(
            f"too few particles: a degree-{degree_used} corrected fit needs at least "
            f"{min_particles(degree_used)} distinct x values, got {p.n}"
        )
    cap = exact_data_neighbours(degree_used, p.n)
    window_size = 2 * TAPER * h_used / p.mean_spacing
    if cap is not None and (
        window_size <= cap or (window_size <= MAX_FILTER_TAPS and p.grid is not None)
    ):
        # windows within the cap hold nothing to thin; on a grid the model's filter
        # serves a window of up to MAX_FILTER_TAPS for less than the thinned fits cost
        cap = None
    if cap is not None:
        # noisy data are never thinned: every sample lowers the variance
        exact = noise == 0 if noise is not None else looks_exact(p.x1, p.f, window, p.counts)
        if not np.all(exact):
            cap = None
    return CorrectedScheme(
        p, float(h_used), int(degree_used), window, max_neighbours=cap, choice=choice,
        noise=noise, n_jobs=n_jobs, user_h=user_h,
    )  # fmt: skip


def _fit_few_points(p: ParticleSet, degree: int | str, window: str, n_jobs: int) -> CorrectedScheme:
    """``h="auto"`` with at most :data:`FEW_POINTS` distinct x: one window over all of them.

    The window reaches every particle from every query (``h`` is the span), and
    the degree is the highest the points determine, ``n - 1`` (an ``"auto"``
    degree; a given one is kept): f''' is then that of the polynomial through
    all the points, exact for polynomials of that degree.  Noise cannot be told
    from signal with so few points; the fit warns so.
    """
    span = float(p.upper[0] - p.lower[0])
    h_used = span * (1.0 + 1e-6)  # the farthest particle lies inside the reach
    degree_used = min(p.n - 1, MAX_AUTO_DEGREE) if degree == "auto" else int(degree)
    if p.n < min_particles(degree_used):
        raise ValueError(
            f"too few particles: a degree-{degree_used} corrected fit needs at least "
            f"{min_particles(degree_used)} distinct x values, got {p.n}"
        )
    auto_degree = degree == "auto"
    while True:  # clustered points: step down to the highest degree that is solvable
        choice = BandwidthChoice(h_used, degree_used, float("nan"))
        scheme = CorrectedScheme(
            p, h_used, int(degree_used), window, choice=choice, noise=np.zeros(p.f.shape[1]),
            n_jobs=n_jobs, user_h=False,
        )  # fmt: skip
        try:  # the particles are the extreme queries; the fits are tiny
            scheme.evaluate(p.x, np.array([[3]]), need_norm=False, direct=True)
        except ValueError:
            if not auto_degree or degree_used <= 3:
                raise
            degree_used -= 1
            continue
        warnings.warn(
            f"only {p.n} distinct x values: h='auto' fits the degree-{degree_used} polynomial "
            f"{'through' if degree_used == p.n - 1 else 'nearest to (clustered x allow no more)'} "
            f"all of them (h = the span, {span:.4g}); f''' is exact for polynomials of "
            "that degree, but noise cannot be told from signal with so few points (on noisy data "
            "pass a lower degree)",
            Sph3learnWarning,
            stacklevel=4,
        )
        return replace(scheme, plan=few_points_plan(p, h_used, degree_used))


def _check_enough(n: int, dim: int, degree: int) -> None:
    need = basis_size(dim, degree)
    if n < need:
        raise ValueError(
            f"too few particles: a degree-{degree} fit in {dim} dimensions needs at "
            f"least {need} distinct points, got {n}"
        )


def _fit_nd(
    p: ParticleSet, h: float | str, degree: int | str, window: str, n_jobs: int
) -> CorrectedScheme | ColumnGroups:
    """N-D: a ball of radius ``h``, or ``K`` nearest (Lepskii's ``K`` on noisy data).

    Noisy data with several columns: each column chooses its own ``(K, degree)``
    (up to :data:`MAX_ND_COLUMNS` columns; beyond, one joint choice and a warning).
    """
    dim = p.dim
    if p.n >= basis_size(dim, 3):  # fewer: the count checks below say so
        _check_full_dimension(p)
    noise = estimate_noise(p, window) if h == "auto" else None
    choice: NeighbourChoice | None = None
    if noise is not None and np.any(noise > 0):
        degrees = NOISY_DEGREES_ND if degree == "auto" else (int(degree),)
        if degree == "auto":  # the noisy candidates the dimension can afford
            degrees = tuple(d for d in degrees if query_cost(dim, d) <= QUERY_FLOPS) or (3,)
        _check_enough(p.n, dim, min(degrees))
        k = p.f.shape[1]
        if 1 < k <= MAX_ND_COLUMNS:
            return _per_column_nd(p, noise, degrees, window, n_jobs)
        if k > MAX_ND_COLUMNS:
            warnings.warn(
                f"{k} columns of noisy {dim}-D data share one choice of K and degree (each "
                f"column chooses its own up to {MAX_ND_COLUMNS} columns): a column that needs "
                "a smaller K than the others is over-smoothed; fit such columns separately",
                Sph3learnWarning,
                stacklevel=5,
            )
        choice = select_neighbours_lepskii(p.tree, p.x, p.f, noise, degrees, window)
        degree_used, neighbours = choice.degree, choice.neighbours
    else:
        degree_used = int(degree) if degree != "auto" else auto_degree_nd(dim, p.n)
        _check_enough(p.n, dim, degree_used)
        if degree == "auto":
            _check_cost(dim, degree_used)
        neighbours = min(p.n, default_neighbours(dim, degree_used))
    if h != "auto":
        return CorrectedScheme(
            p, float(h), degree_used, window, radius=float(h), noise=noise, n_jobs=n_jobs,
            user_h=True,
        )  # fmt: skip
    return _knn_scheme(p, degree_used, neighbours, choice, noise, window, n_jobs)


FULL_DIMENSION_SAMPLE = 20_000
"""Particles (every k-th beyond) on which :func:`_check_full_dimension` tests the set."""


def _check_full_dimension(p: ParticleSet) -> None:
    """Refuse N-D particles that lie on a curve or surface (a lower-dimensional set).

    A local fit of degree ``p >= 3`` in ``d`` dimensions is determined only if
    no polynomial of degree ``p`` vanishes on the particles in its window.  On a
    set that some cubic vanishes on (a line or a plane, a circle or sphere,
    ``y = x^3``) every window is such a set, so the third partials across it
    cannot be identified at any degree.  The test: the Gram matrix of the
    degree-3 Legendre basis over the particles (scaled to their box,
    equilibrated) has a pivot ratio below
    :data:`~sph3learn.local.basis.RCOND_FLOOR`.

    Raises
    ------
    ValueError
        Naming the defect and the remedy.
    """
    x = p.x if p.n <= FULL_DIMENSION_SAMPLE else p.x[:: -(-p.n // FULL_DIMENSION_SAMPLE)]
    lower, upper = p.lower, p.upper
    half = 0.5 * (upper - lower)
    rcond = 0.0
    if np.all(half > 0):
        phi = basis_matrix((x - 0.5 * (lower + upper)) / half, 3)
        G = phi.T @ phi
        scale = 1.0 / np.sqrt(np.diag(G))
        _, ratio = batched_cholesky((G * scale[:, None] * scale[None, :])[None])
        rcond = float(ratio[0])
    if rcond >= RCOND_FLOOR:
        return
    flat = np.flatnonzero(half <= 0)
    where = (
        f"all have the same coordinate {int(flat[0])}" if len(flat)
        else f"lie on a curve or surface: a cubic in the {p.dim} coordinates vanishes on "
        f"them (the degree-3 moment matrix has rcond {rcond:.1e})"
    )  # fmt: skip
    raise ValueError(
        f"the {p.n} distinct particles in {p.dim}-D {where}, so a third partial across that "
        "set cannot be identified at any degree; fit the coordinate along the set in fewer "
        "dimensions (e.g. the angle on a circle), or sample the full region"
    )


def _knn_scheme(
    p: ParticleSet,
    degree: int,
    neighbours: int,
    choice: NeighbourChoice | None,
    noise: FloatArray | None,
    window: str,
    n_jobs: int,
) -> CorrectedScheme:
    """The ``K``-nearest scheme; ``h`` is the median ``K``-th-neighbour distance."""
    sample = p.x[np.linspace(0, p.n - 1, min(p.n, 256)).astype(np.intp)]
    radius, _ = p.tree.query(sample, k=[neighbours])
    typical = float(np.median(radius))
    scheme = CorrectedScheme(
        p, typical, degree, window, neighbours=neighbours, choice=choice, noise=noise,
        n_jobs=n_jobs,
    )  # fmt: skip
    lattice = Lattice.for_box(p.lower, p.upper, typical)
    scheme.anchored = scheme.neighbourhood().anchors_pay(lattice.nodes)
    return scheme


def _per_column_nd(
    p: ParticleSet, noise: FloatArray, degrees: tuple[int, ...], window: str, n_jobs: int
) -> CorrectedScheme | ColumnGroups:
    """Noisy N-D columns: ``(K, degree)`` per column; columns that agree share a scheme."""
    choices = [
        select_neighbours_lepskii(p.tree, p.x, p.f[:, c : c + 1], noise[c : c + 1], degrees, window)
        for c in range(p.f.shape[1])
    ]
    groups: dict[tuple[int, int], list[int]] = {}
    for c, ch in enumerate(choices):
        groups.setdefault((ch.degree, ch.neighbours), []).append(c)
    schemes = []
    for (deg, k), cols in groups.items():
        idx = np.array(cols, dtype=np.intp)
        sub = p if len(groups) == 1 else p.with_columns(idx)
        schemes.append(
            (idx, _knn_scheme(sub, deg, k, choices[cols[0]], noise[idx], window, n_jobs))
        )
    if len(schemes) == 1:
        return schemes[0][1]
    return ColumnGroups(p, schemes, noise)
