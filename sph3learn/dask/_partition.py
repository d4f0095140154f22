"""A fitted scheme moved onto one partition's particles, with every window checked.

A partition holds its *core* particles and a *halo*: every particle of the
whole data inside the coverage box ``[lower, upper]`` (per axis; ``-inf`` or
``+inf`` where the partition reaches the data's end).  The corrected estimate
at a point ``q`` reads only the particles of its neighbourhood ``N(q)``:

* 1-D: the window ``[c - TAPER h(q), c + TAPER h(q)]`` with the centre
  ``c = clip(q, x_0 + h, x_{n-1} - h)`` (:mod:`sph3learn.local.window1d`);
  anchored fits read the windows of the two anchors of the cell holding
  ``q``, at most one lattice step ``delta`` away;
* N-D: the ``K`` nearest particles, or the ball of radius ``h``.

If ``N(q)`` lies inside the coverage box, the particles it selects from the
partition are exactly those it selects from the whole data, so the partition's
estimate equals the in-memory one: same particles, same settings, same
arithmetic.  Three things would otherwise differ and are taken from the whole
data: the anchor lattice (the data's bounding box and the neighbourhood's
scale), whether anchors pay (the whole data's particle count), and the cap of
``h`` at half the span.  Every window the engine actually used (after any
widening) is checked against the coverage box; a window that reaches past it
raises a ``ValueError`` naming the remedy (a larger halo), never a silently
different number.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..local.anchored import ANCHOR_SPACING
from ..local.estimate import LocalEstimate
from ..local.knn import Store
from ..local.neighbourhoods import Ball, NearestNeighbours, Neighbourhood, SortedWindows
from ..local.windows import TAPER
from ..parallel import one_blas_thread
from ..particles import ParticleSet
from ..schemes.corrected import CorrectedScheme
from ..schemes.model import Model, fit_model
from ..schemes.parts import corrected_fits, rebuild

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]

ROUND = 1e-12
"""Relative slack of the coverage checks (positions compared in float64)."""


class HaloError(ValueError):
    """A neighbourhood reached past a partition's halo: the estimate would differ."""


@dataclass(frozen=True)
class Frame:
    """What the whole data contribute to every partition's fits.

    Attributes
    ----------
    lower, upper : ndarray (d,)
        The whole data's bounding box (sets the anchor lattice and, in 1-D,
        the ends' clipped window centres and the cap ``h <= span / 2``).
    n : int
        Distinct particles of the whole data (decides whether anchors pay).
    """

    lower: FloatArray
    upper: FloatArray
    n: int


@dataclass(frozen=True)
class Coverage:
    """The box ``[lower, upper]`` inside which a partition holds every particle of the data.

    Attributes
    ----------
    lower, upper : ndarray (d,)
        Per axis; ``-inf`` / ``+inf`` where the partition reaches the data's end.
    """

    lower: FloatArray
    upper: FloatArray

    def margin(self, points: FloatArray) -> FloatArray:
        """Distance (max-norm) from ``points (P, d)`` to the box's finite faces.

        Returns
        -------
        ndarray (P,)
            ``min_a min(points_a - lower_a, upper_a - points_a)``; ``inf`` with no
            finite face.
        """
        return np.minimum((points - self.lower).min(axis=1), (self.upper - points).min(axis=1))


def _halo_error(where: str, need: float, have: float) -> HaloError:
    return HaloError(
        f"a neighbourhood at {where} reaches {need:.6g} but the partition's halo covers only "
        f"{have:.6g} there (a window was widened, or h varies more than the halo allowed): "
        "the estimate would differ from the in-memory one; pass a larger halo "
        "(halo_factor=) or fewer, larger partitions"
    )


@dataclass(frozen=True)
class PartitionWindows(SortedWindows):
    """:class:`~sph3learn.local.neighbourhoods.SortedWindows` on a partition of sorted 1-D data.

    The lattice, the anchors' decision and the ends come from ``frame`` (the
    whole data); every window used is checked against ``coverage``.
    """

    frame: Frame | None = None
    coverage: Coverage | None = None

    @property
    def span(self) -> float:
        """The *whole data's* span: ``h`` and the windows are capped as in memory."""
        assert self.frame is not None
        return float(self.frame.upper[0] - self.frame.lower[0])

    @property
    def lower(self) -> FloatArray:
        """The whole data's lower end."""
        assert self.frame is not None
        return self.frame.lower

    @property
    def upper(self) -> FloatArray:
        """The whole data's upper end."""
        assert self.frame is not None
        return self.frame.upper

    def anchors_pay(self, nodes: int) -> bool:
        """As in memory: anchors pay when they do not outnumber the whole data's particles."""
        assert self.frame is not None
        return nodes <= self.frame.n

    def check(self, points: FloatArray, used: FloatArray) -> None:
        """Raise :class:`HaloError` unless every window at ``points`` is the in-memory one.

        Parameters
        ----------
        points : ndarray (P,)
            Fit positions.
        used : ndarray (P,)
            Half-width each fit used (after the cap and any widening).
        """
        assert self.frame is not None and self.coverage is not None
        lo, hi = float(self.frame.lower[0]), float(self.frame.upper[0])
        want = np.minimum(self.half_widths(points), 0.5 * self.span)
        local_cap = 0.5 * float(self.x[-1] - self.x[0])
        # a half-width cut by the partition's own span, not by the data's, differs
        cut = (used < want * (1 - ROUND)) | (
            (used >= local_cap * (1 - ROUND)) & (local_cap < 0.5 * self.span * (1 - ROUND))
        )
        centre = np.clip(points, lo + used, hi - used)
        local_centre = np.clip(points, self.x[0] + used, self.x[-1] - used)
        support = TAPER * used
        slack = ROUND * max(abs(lo), abs(hi), self.span)
        left = centre - support >= self.coverage.lower[0] + slack
        right = centre + support <= self.coverage.upper[0] - slack
        bad = np.flatnonzero(cut | ~left | ~right | (np.abs(centre - local_centre) > slack))
        if len(bad):
            i = int(bad[0])
            have = float(self.coverage.margin(np.array([[centre[i]]]))[0])
            raise _halo_error(f"x={points[i]:.6g}", float(support[i]), have)

    def estimate(
        self, f: FloatArray, queries: FloatArray, orders: IntArray, need_norm: bool
    ) -> LocalEstimate:
        """Direct fits (as the base class), checked."""
        est = super().estimate(f, queries, orders, need_norm)
        assert est.reach is not None
        self.check(queries[:, 0], np.asarray(est.reach, dtype=np.float64))
        return est

    def check_reach(self, points: FloatArray, reach: FloatArray) -> None:
        """The anchors' fits (the base class's, with the whole data's cap): checked."""
        self.check(points, reach)


def _check_nd(
    x: FloatArray, coverage: Coverage, points: FloatArray, index: IntArray, w: FloatArray
) -> None:
    """Raise :class:`HaloError` unless each fit's farthest neighbour is nearer than the halo."""
    used = np.any(w != 0, axis=2)  # (P, m): padding carries zero weight
    dist = np.sqrt(np.sum((x[index] - points[:, None, :]) ** 2, axis=2))
    far = np.max(np.where(used, dist, 0.0), axis=1)
    have = coverage.margin(points)
    bad = np.flatnonzero(far * (1 + ROUND) >= have)
    if len(bad):
        i = int(bad[0])
        raise _halo_error(f"x={points[i].tolist()}", float(far[i]), float(have[i]))


def _checked_store(x: FloatArray, coverage: Coverage, points: FloatArray, store: Store) -> Store:
    def inner(rows: IntArray, index: IntArray, w: FloatArray) -> None:
        _check_nd(x, coverage, points[rows], index, w)
        store(rows, index, w)

    return inner


@dataclass(frozen=True)
class PartitionNeighbours(NearestNeighbours):
    """``K`` nearest on a partition: the whole data's lattice, every neighbourhood checked.

    The ``K`` nearest particles of ``q`` among the partition's are the ``K``
    nearest among all particles when the farthest of them is nearer to ``q``
    than the coverage box's faces (every particle nearer than that is in the
    partition).
    """

    frame: Frame | None = None
    coverage: Coverage | None = None

    @property
    def lower(self) -> FloatArray:
        """The whole data's lower corner."""
        assert self.frame is not None
        return self.frame.lower

    @property
    def upper(self) -> FloatArray:
        """The whole data's upper corner."""
        assert self.frame is not None
        return self.frame.upper

    def anchors_pay(self, nodes: int) -> bool:
        """As in memory, on the whole data's particle count."""
        from ..local.neighbourhoods import MAX_ANCHOR_SHARE_ND

        assert self.frame is not None
        return nodes <= MAX_ANCHOR_SHARE_ND * self.frame.n

    def estimate(
        self, f: FloatArray, queries: FloatArray, orders: IntArray, need_norm: bool
    ) -> LocalEstimate:
        """Direct fits (as the base class), checked: the ``reach``-th neighbour within the halo."""
        est = super().estimate(f, queries, orders, need_norm)
        assert self.coverage is not None
        k = np.asarray(est.reach if est.reach is not None else np.full(len(queries), self.k))
        k = np.minimum(k.astype(np.intp), len(self.x))
        far = np.empty(len(queries))
        for kk in np.unique(k):
            rows = np.flatnonzero(k == kk)
            d, _ = self.tree.query(queries[rows], k=[int(kk)])
            far[rows] = d[:, 0]
        have = self.coverage.margin(queries)
        bad = np.flatnonzero(far * (1 + ROUND) >= have)
        if len(bad):
            i = int(bad[0])
            raise _halo_error(f"x={queries[i].tolist()}", float(far[i]), float(have[i]))
        return est

    def fit_weights(self, points: FloatArray, orders: IntArray, columns: int, store: Store) -> None:
        """The anchors' fits (as the base class), each checked."""
        assert self.coverage is not None
        super().fit_weights(
            points, orders, columns, _checked_store(self.x, self.coverage, points, store)
        )


@dataclass(frozen=True)
class PartitionBall(Ball):
    """The ball of radius ``h`` on a partition, every (widened) ball checked."""

    coverage: Coverage | None = None

    def estimate(
        self, f: FloatArray, queries: FloatArray, orders: IntArray, need_norm: bool
    ) -> LocalEstimate:
        """Direct fits (as the base class), checked: the radius used within the halo."""
        est = super().estimate(f, queries, orders, need_norm)
        assert self.coverage is not None
        reach = np.broadcast_to(
            np.asarray(est.reach if est.reach is not None else self.radius, dtype=np.float64),
            (len(queries),),
        )
        have = self.coverage.margin(queries)
        bad = np.flatnonzero(reach * (1 + ROUND) >= have)
        if len(bad):
            i = int(bad[0])
            raise _halo_error(f"x={queries[i].tolist()}", float(reach[i]), float(have[i]))
        return est

    def fit_weights(self, points: FloatArray, orders: IntArray, columns: int, store: Store) -> None:
        """The fits (as the base class), each checked."""
        assert self.coverage is not None
        super().fit_weights(
            points, orders, columns, _checked_store(self.x, self.coverage, points, store)
        )


@dataclass
class PartitionScheme(CorrectedScheme):
    """A fitted :class:`~sph3learn.schemes.CorrectedScheme` evaluated on one partition.

    Same setting (``h`` or ``h(x)``, degree, window, thinning cap, ``K``);
    :meth:`neighbourhood` returns the partition's checked neighbourhood.
    """

    data_frame: Frame | None = None
    coverage: Coverage | None = None

    def neighbourhood(self) -> Neighbourhood:
        """The in-memory neighbourhood, on the partition's particles, checked."""
        nb = super().neighbourhood()
        extra: dict[str, Any] = {"coverage": self.coverage}
        if isinstance(nb, SortedWindows):
            return PartitionWindows(nb.x, nb.h, nb.fit, nb.profile, frame=self.data_frame, **extra)
        if isinstance(nb, NearestNeighbours):
            return PartitionNeighbours(
                nb.tree, nb.x, nb.k, nb.scale, nb.fit, frame=self.data_frame, **extra
            )
        assert isinstance(nb, Ball)
        return PartitionBall(nb.tree, nb.x, nb.radius, nb.fit, **extra)


def fit_sample(x: Any, y: Any, params: dict[str, Any], stacklevel: int) -> Model:
    """The model of the in-memory sample, obtained as every face obtains it (:func:`fit_model`),
    its warnings issued at ``stacklevel`` (1: the caller of this function).

    Raises
    ------
    ValueError
        Where the fit is not ``scheme="corrected"`` (only the corrected fits scale out).
    """
    with one_blas_thread():  # as the estimator fits
        model = fit_model(x, y, params, n_jobs=1)
    if not model.is_local_fit:
        raise ValueError(
            f"sph3learn.dask scales out scheme='corrected' only, got {params.get('scheme')!r}; "
            "for the gridded schemes on a chunked array use sph3learn.dask.third_derivative_grid"
        )
    model.issue_warnings(stacklevel=stacklevel + 1)
    return model


def as_estimator(model: Model, params: dict[str, Any]) -> Any:
    """A :class:`~sph3learn.ThirdDerivativeEstimator` holding ``model`` (its one fitted state),
    as if fitted on the sample: its ``h_``, ``degree_``, ``report_``, ``predict``."""
    from ..estimator import ThirdDerivativeEstimator

    est = ThirdDerivativeEstimator(**params)
    est.model_ = model
    est.n_features_in_ = model.particles.dim
    return est


def rebase(scheme: Any, local: ParticleSet, frame: Frame, coverage: Coverage) -> Any:
    """The fitted ``scheme`` with its particles replaced by a partition's ``local`` ones.

    Parameters
    ----------
    scheme : a fitted ``scheme="corrected"``
        Fitted in memory (on the whole data or a sample of it).
    local : ParticleSet
        The partition's particles (core and halo), same columns.
    frame : Frame
        The whole data's bounding box and particle count.
    coverage : Coverage
        Where the partition holds every particle of the data.

    Returns
    -------
    A scheme of the same shape that evaluates on ``local``, each corrected fit
    a :class:`PartitionScheme`.

    Raises
    ------
    ValueError
        For the paper's schemes and CSPM (only ``scheme="corrected"`` scales out).
    """

    def move(fit: CorrectedScheme, particles: ParticleSet | None) -> PartitionScheme:
        state = {f.name: getattr(fit, f.name) for f in fields(CorrectedScheme) if f.init}
        state.update(particles=particles, n_jobs=1)
        return PartitionScheme(**state, data_frame=frame, coverage=coverage)

    return rebuild(scheme, move, local)


def on_partition(model: Model, local: ParticleSet, frame: Frame, coverage: Coverage) -> Model:
    """``model`` with its scheme moved onto a partition's ``local`` particles (:func:`rebase`)."""
    return Model(rebase(model.scheme, local, frame, coverage), model.params, model.warnings)


def light(model: Model, frame: Frame) -> Model:
    """``model`` without the sample's particles (a few stand in): what every task receives.

    The partitions replace the particles anyway (:func:`on_partition`); shipping
    the sample (up to ``max_sample`` rows) to every task would only fill the
    graph.  The model pickles (its lock and weight-map cache are left behind).
    """
    p = model.particles
    keep = np.unique(np.linspace(0, p.n - 1, min(p.n, 32)).astype(np.intp))
    tiny = ParticleSet(p.x[keep], p.f[keep])
    inf = np.full(p.dim, np.inf)
    return on_partition(model, tiny, frame, Coverage(-inf, inf))


@dataclass(frozen=True)
class Shipped:
    """A :class:`Model` as the graph holds it, with a deterministic dask token.

    dask tokenizes the objects of a graph (``from_dask_array`` insists on a
    deterministic token) and cannot tokenize a model's lock; the token here is
    that of its scheme, parameters and warnings.
    """

    model: Model
    token: str

    def __dask_tokenize__(self) -> str:
        """The token of the model's scheme, parameters and warnings."""
        return self.token


def shipped(model: Model, frame: Frame) -> Any:
    """:func:`light` ``model`` as one ``dask.delayed`` :class:`Shipped`, shared by the tasks."""
    import dask
    from dask.base import tokenize

    small = light(model, frame)
    token = tokenize(small.scheme, small.params, small.warnings, ensure_deterministic=True)
    return dask.delayed(Shipped(small, token), name=f"sph3learn-model-{token}", pure=True)


def estimate_on_partition(
    model: Shipped,
    local: ParticleSet,
    frame: Frame,
    coverage: Coverage,
    queries: FloatArray,
    orders: IntArray | None = None,
) -> FloatArray:
    """The shipped ``model`` moved onto a partition, evaluated at ``queries (Q, d)``.

    Returns
    -------
    ndarray (Q, k)
        Of the one order ``orders`` (default: the model's ``predict`` order).
    """
    part = on_partition(model.model, local, frame, coverage)
    order = part.frame.derivative if orders is None else orders
    with one_blas_thread():  # as predict runs
        est = part.evaluate(queries, np.asarray(order, dtype=np.intp)[None, :])
    return est.values[:, 0, :]


def support_radius(scheme: Any, upper_h: float | None = None) -> float:
    """Largest 1-D reach of ``scheme``'s fits from a query: ``(TAPER + 1) h_max + 0.2 h_min``.

    The window centre ``c = clip(q, x_0 + h, x_{n-1} - h)`` lies within ``h``
    of ``q`` (shifted inward near the ends), the window reaches ``TAPER h``
    from ``c``, and anchored fits read the windows of the cell's two corners,
    at most one lattice step ``delta <= 0.1 h_min`` from ``q`` (counted twice
    for margin).  With ``h(x)`` the largest ``h`` of the profile counts
    (``upper_h`` overrides it).

    Parameters
    ----------
    scheme : a fitted ``scheme="corrected"``
        A fitted 1-D scheme.
    upper_h : float, optional
        Largest half-width to plan for.

    Returns
    -------
    float
    """
    reach = 0.0
    for s in corrected_fits(scheme):
        h = float(s.h if s.profile is None else np.max(s.profile.h))
        if upper_h is not None:
            h = max(h, upper_h)
        smallest = float(s.h if s.profile is None else s.profile.smallest)
        reach = max(reach, (TAPER + 1) * h + 2 * ANCHOR_SPACING * smallest)
    return reach
