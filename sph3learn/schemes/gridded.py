"""The paper's fixed stencils: trapezoid rule, eq. (12), and Simpson's rule, eq. (13).

Both come from eq. (11), ``f'''(x) ~ (16 A - 48 B + 48 C - 16 D) / h^4``, with
the four sub-integrals of ``f`` over ``[x+h/2, x+h]``, ``[x, x+h/2]``,
``[x-h/2, x]``, ``[x-h, x-h/2]`` (errata: the trapezoid sub-integrals are
sums, e.g. ``A = (h/4)(f(x+h) + f(x+h/2))``):

* trapezoid (12): ``(4/h^3) [f(x+h) - 2f(x+h/2) + 2f(x-h/2) - f(x-h)]``;
  with ``h = 2 dx`` it is the standard central difference, error
  ``(h^2/16) f^(5)``;
* Simpson (13): ``(4/(3h^3)) [f(x+h) + 4f(x+3h/4) - 2f(x+h/2) - 12f(x+h/4)
  + 12f(x-h/4) + 2f(x-h/2) - 4f(x-3h/4) - f(x-h)]``, error ``(h^2/24) f^(5)``.

The stencil nodes must be fitted particles (within ``1e-9`` of the spacing):
nothing is interpolated.  On a uniform grid the nodes are found by
arithmetic, elsewhere by ``searchsorted``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray
from scipy import sparse

from ..local.windows import nearest_index
from ..particles import GRID_RTOL, ParticleSet, UniformGrid, grid_deviation
from .base import Estimate, QueryFrame, SparseWeights
from .corrected import CorrectedScheme, estimate_noise, fit_corrected

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]

# Stencils as (offset in units of h, coefficient in units of 1/h^3).
TRAPEZOID: tuple[tuple[float, float], ...] = ((-1.0, -4.0), (-0.5, 8.0), (0.5, -8.0), (1.0, 4.0))
SIMPSON: tuple[tuple[float, float], ...] = tuple(
    (o, 4.0 / 3.0 * c)
    for o, c in (
        (-1.0, -1.0),
        (-0.75, -4.0),
        (-0.5, 2.0),
        (-0.25, 12.0),
        (0.25, -12.0),
        (0.5, -2.0),
        (0.75, 4.0),
        (1.0, 1.0),
    )
)
STENCILS = {"trapezoid": TRAPEZOID, "simpson": SIMPSON}
DEFAULT_H_IN_STEPS = {"trapezoid": 2, "simpson": 4}
"""The paper's choice: ``h = 2 dx`` for scheme 1 and ``h = 4 dx`` for scheme 2."""
STENCIL_BLOCK = 1 << 15
"""Grid nodes per block of :func:`apply_grid_stencil` (two 256 KiB buffers)."""


def locate_nodes(
    x_sorted: FloatArray, nodes: FloatArray, grid: UniformGrid | None
) -> tuple[IntArray, NDArray[np.bool_]]:
    """Indices of the particles at ``nodes`` and a mask of which nodes were found.

    A node matches a particle within ``GRID_RTOL`` times the local spacing
    (plus a few ulps of ``|x|``).

    Parameters
    ----------
    x_sorted : ndarray (n,)
        Sorted particle positions.
    nodes : ndarray
        Positions to find.
    grid : UniformGrid or None
        The particles' grid, if any (arithmetic look-up).

    Returns
    -------
    index : ndarray of int
        Nearest particle of each node.
    found : ndarray of bool
        Whether it matches within the tolerance.
    """
    n = len(x_sorted)
    if grid is not None:
        k = (nodes - grid.start) / grid.step
        idx = np.rint(k)
        found = (
            (np.abs(nodes - (grid.start + idx * grid.step)) <= grid.tolerance(nodes))
            & (idx >= 0)
            & (idx <= n - 1)
        )
        return np.clip(idx, 0, n - 1).astype(np.intp), found
    idx = nearest_index(x_sorted, nodes)
    gaps = np.diff(x_sorted)
    local = np.minimum(gaps[np.clip(idx - 1, 0, n - 2)], gaps[np.clip(idx, 0, n - 2)])
    tol = GRID_RTOL * local + 4 * np.finfo(float).eps * np.abs(nodes)
    found = np.abs(x_sorted[idx] - nodes) <= tol
    return idx, found


def stencil_indices(
    x_sorted: FloatArray,
    queries: FloatArray,
    h: float,
    scheme: str,
    grid: UniformGrid | None,
) -> tuple[IntArray, NDArray[np.bool_], FloatArray]:
    """Particle indices ``(Q, s)`` of each query's stencil nodes, found mask, coefficients.

    Coefficients are already divided by ``h^3``.

    Parameters
    ----------
    x_sorted : ndarray (n,)
        Sorted particle positions.
    queries : ndarray (Q,)
        Query positions.
    h : float
        Stencil support.
    scheme : str
        ``"trapezoid"`` (eq. (12)) or ``"simpson"`` (eq. (13)).
    grid : UniformGrid or None
        The particles' grid, if any.

    Returns
    -------
    index : ndarray (Q, s) of int
    found : ndarray (Q, s) of bool
    coef : ndarray (s,)
    """
    stencil = STENCILS[scheme]
    offsets = np.array([o for o, _ in stencil]) * h
    coef = np.array([c for _, c in stencil]) / h**3
    idx, found = locate_nodes(x_sorted, queries[:, None] + offsets[None, :], grid)
    return idx, found, coef


def stencil_on_grid_slices(
    grid: UniformGrid, h: float, scheme: str
) -> tuple[IntArray, FloatArray] | None:
    """Integer node steps of a stencil on ``grid`` (``None`` if the nodes are off-grid).

    Parameters
    ----------
    grid : UniformGrid
        The particles' grid.
    h : float
        Stencil support.
    scheme : str
        ``"trapezoid"`` or ``"simpson"``.

    Returns
    -------
    (steps, coef) or None
        Node steps (int) and coefficients divided by ``h^3``.
    """
    stencil = STENCILS[scheme]
    steps = np.array([o for o, _ in stencil]) * h / grid.step
    rounded = np.rint(steps)
    if np.any(np.abs(steps - rounded) > GRID_RTOL * np.maximum(1.0, np.abs(steps))):
        return None
    return rounded.astype(np.intp), np.array([c for _, c in stencil]) / h**3


def apply_grid_stencil(
    f: FloatArray, first: int, count: int, steps: IntArray, coef: FloatArray
) -> FloatArray:
    """``sum_s coef_s f[i + steps_s]`` for the ``count`` consecutive grid indices from ``first``.

    Pure slicing, no gather: the fast path for queries at consecutive nodes, in
    blocks of ``STENCIL_BLOCK`` so the temporaries stay in cache.  The
    paper's stencils are odd (``coef(-s) = -coef(s)``), so they are applied as
    ``sum_{s>0} coef_s (f[i+s] - f[i-s])`` with one reused buffer: half the
    multiplications of the plain sum, as a hand-written NumPy stencil does.

    Parameters
    ----------
    f : ndarray (n,) or (n, k)
        Samples on the grid.
    first, count : int
        The grid indices ``first .. first + count - 1``.
    steps : ndarray of int
        Node steps.
    coef : ndarray
        Their coefficients.

    Returns
    -------
    ndarray (count,) or (count, k)

    Examples
    --------
    >>> import numpy as np
    >>> f = np.arange(8.0) ** 3
    >>> apply_grid_stencil(f, 2, 4, np.array([-2, -1, 1, 2]), np.array([-0.5, 1.0, -1.0, 0.5]))
    array([6., 6., 6., 6.])
    """
    pairs = dict(zip(steps.tolist(), coef.tolist()))
    out = np.empty((count, *f.shape[1:]))
    buffer = np.empty((min(count, STENCIL_BLOCK), *f.shape[1:]))
    odd = all(s != 0 and pairs.get(-s) == -c for s, c in pairs.items())
    positive = sorted(s for s in pairs if s > 0)
    for lo in range(0, count, STENCIL_BLOCK):  # cache-sized blocks: one pass over memory
        size = min(STENCIL_BLOCK, count - lo)
        view = lambda s: f[first + lo + s : first + lo + s + size]  # noqa: E731, B023
        acc, tmp = out[lo : lo + size], buffer[:size]
        if odd:
            np.subtract(view(positive[0]), view(-positive[0]), out=acc)
            acc *= pairs[positive[0]]
            for s in positive[1:]:
                np.subtract(view(s), view(-s), out=tmp)
                tmp *= pairs[s]
                acc += tmp
        else:
            np.multiply(view(int(steps[0])), coef[0], out=acc)
            for s, c in zip(steps[1:], coef[1:]):
                np.multiply(view(int(s)), c, out=tmp)
                acc += tmp
    return out


def missing_nodes_message(
    scheme: str, query_index: int, query: float, offsets_missing: FloatArray, h: float
) -> str:
    """The ``ValueError`` text for a query whose stencil nodes are not particles.

    Parameters
    ----------
    scheme : str
        Stencil name.
    query_index : int
        Position of the query.
    query : float
        The query.
    offsets_missing : ndarray
        Missing node offsets, in units of ``h``.
    h : float
        Stencil support.

    Returns
    -------
    str
    """
    names = ", ".join(
        f"x{'+' if o > 0 else '-'}{abs(o):g}h={query + o * h:.12g}" for o in offsets_missing
    )
    return (
        f"scheme={scheme!r} needs f at the stencil nodes of query {query_index} "
        f"(x={query:.12g}, h={h:.6g}), but these nodes are not fitted particles: {names}. "
        "The gridded schemes never interpolate; use scheme='cspm' or 'corrected', "
        "or boundary='corrected' to fall back where the stencil runs off the data"
    )


@dataclass
class GriddedScheme:
    """A fitted gridded scheme: the fixed stencil of eq. (12) or (13) with support ``h``.

    Queries whose stencil nodes are not all particles raise, or with a
    ``fallback`` (``boundary="corrected"``) take the corrected scheme's estimate.

    Parameters
    ----------
    particles : ParticleSet
        The fitted 1-D particles.
    rule : str
        ``"trapezoid"`` or ``"simpson"``.
    h : float
        Stencil support.
    fallback : CorrectedScheme or None
        Fit for queries whose stencil leaves the data.
    noise : ndarray (k,) or None
        Cached noise level.
    degree : None
        No local degree.
    """

    particles: ParticleSet
    rule: str
    h: float
    fallback: CorrectedScheme | None = None
    noise: FloatArray | None = field(default=None, repr=False)
    degree: int | None = None
    frame: QueryFrame | None = field(default=None, repr=False)

    def noise_std(self) -> FloatArray:
        """Noise standard deviation per column (cached).

        Returns
        -------
        ndarray (k,)
        """
        if self.noise is None:
            self.noise = estimate_noise(self.particles, "triweight")
        return self.noise

    def _stencil_norm(self) -> float:
        coef = np.array([c for _, c in STENCILS[self.rule]])
        return float(np.sqrt(np.sum(coef**2))) / self.h**3

    def evaluate(self, queries: FloatArray, orders: IntArray, need_norm: bool) -> Estimate:
        """f''' at ``queries``: grid slices where consecutive, node look-up elsewhere.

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
            For orders other than f''', or stencil nodes that are not particles
            (without ``fallback``).
        """
        _check_third(orders, self.rule)
        p, q = self.particles, queries[:, 0]
        norm = np.broadcast_to(self._stencil_norm(), (len(q), 1))  # constant: a view
        fast = self._consecutive(q) if p.grid is not None and len(q) > 1 else None
        if fast is not None:
            return Estimate(fast[:, None, :], norm if need_norm else None)
        idx, found, coef = stencil_indices(p.x1, q, self.h, self.rule, p.grid)
        ok = self._check_found(q, found)
        out = np.empty((len(q), p.f.shape[1]))
        out[ok] = np.einsum("s,qsk->qk", coef, p.f[idx[ok]])
        if not ok.all():
            assert self.fallback is not None
            est = self.fallback.evaluate(queries[~ok], orders, need_norm)
            out[~ok] = est.values[:, 0, :]
            if need_norm:
                assert est.weight_norm is not None
                norm = norm.copy()
                norm[~ok] = est.weight_norm
        return Estimate(out[:, None, :], norm if need_norm else None)

    def weights(self, queries: FloatArray, order: IntArray) -> SparseWeights:
        """The stencils as a sparse ``(Q, n)`` matrix (fallback rows from the corrected fit).

        Parameters
        ----------
        queries : ndarray (Q, d)
            Query positions.
        order : ndarray (d,) of int
            The one multi-index.

        Returns
        -------
        SparseWeights

        Raises
        ------
        ValueError
            As :meth:`evaluate`.
        """
        _check_third(order[None, :], self.rule)
        p, q = self.particles, queries[:, 0]
        idx, found, coef = stencil_indices(p.x1, q, self.h, self.rule, p.grid)
        ok = self._check_found(q, found)
        rows = np.repeat(np.flatnonzero(ok), len(coef))
        W = sparse.csr_array(
            (np.tile(coef, int(ok.sum())), (rows, idx[ok].ravel())), shape=(len(q), p.n)
        )
        if not ok.all():
            assert self.fallback is not None
            fill = self.fallback.weights(queries[~ok], order).matrix()
            lift = sparse.csr_array(
                (np.ones(len(fill.indptr) - 1), (np.flatnonzero(~ok), np.arange(fill.shape[0]))),
                shape=(len(q), fill.shape[0]),
            )
            W = sparse.csr_array(W + lift @ fill)
        return SparseWeights((W,))

    def _check_found(self, q: FloatArray, found: NDArray[np.bool_]) -> NDArray[np.bool_]:
        ok = found.all(axis=1)
        if not ok.all() and self.fallback is None:
            i = int(np.flatnonzero(~ok)[0])
            offsets = np.array([o for o, _ in STENCILS[self.rule]])
            raise ValueError(
                missing_nodes_message(self.rule, i, float(q[i]), offsets[~found[i]], self.h)
            )
        return ok

    def _consecutive(self, q: FloatArray) -> FloatArray | None:
        """Slicing fast path: queries are consecutive grid nodes, stencils inside."""
        grid = self.particles.grid
        assert grid is not None
        plan = stencil_on_grid_slices(grid, self.h, self.rule)
        if plan is None:
            return None
        steps, coef = plan
        first = int(np.rint((q[0] - grid.start) / grid.step))
        tol = grid.tolerance(max(abs(q[0]), abs(q[-1]), abs(grid.start)))
        if not grid_deviation(q, grid.start, grid.step, first) <= tol:
            return None
        if first + steps.min() < 0 or first + len(q) - 1 + steps.max() > grid.size - 1:
            return None
        return apply_grid_stencil(self.particles.f, first, len(q), steps, coef)


def _check_third(orders: IntArray, rule: str) -> None:
    if orders.shape != (1, 1) or int(orders[0, 0]) != 3:
        raise ValueError(f"scheme={rule!r} estimates f''' only; use scheme='corrected'")


def fit_gridded(
    particles: ParticleSet,
    rule: str,
    h: float | str,
    boundary: str = "raise",
    degree: int | str = "auto",
    window: str = "triweight",
    rtol: float = 1e-8,
    n_jobs: int = 1,
) -> GriddedScheme:
    """The gridded scheme ``rule`` on 1-D ``particles``; ``h="auto"`` is 2 dx or 4 dx.

    With ``boundary="corrected"`` the corrected scheme (automatic ``h``) is
    resolved here for the queries whose stencil leaves the data.

    Parameters
    ----------
    particles : ParticleSet
        The fitted 1-D particles.
    rule : str
        ``"trapezoid"`` (eq. (12)) or ``"simpson"`` (eq. (13)).
    h : float or "auto"
        Stencil support; ``"auto"`` is :data:`DEFAULT_H_IN_STEPS` grid steps.
    boundary : str
        ``"raise"`` or ``"corrected"``.
    degree, window, rtol, n_jobs
        Settings of the fallback (:func:`~sph3learn.schemes.corrected.fit_corrected`).

    Returns
    -------
    GriddedScheme

    Raises
    ------
    ValueError
        For N-D particles, fewer than 2 particles, or ``h="auto"`` off a
        uniform grid.
    """
    p = particles
    if p.dim != 1:
        raise ValueError(
            f"scheme={rule!r} is 1-D only; {p.dim}-D particles need scheme='corrected'"
        )
    if p.n < 2:
        raise ValueError(f"too few particles: scheme={rule!r} needs at least 2, got {p.n}")
    fallback = None
    if boundary == "corrected":
        fallback = fit_corrected(p, "auto", degree, window, rtol, n_jobs)
    if h == "auto":
        if p.grid is None:
            raise ValueError(
                f"h='auto' for scheme={rule!r} needs particles on a uniform grid "
                "(it is 2 dx or 4 dx, as in the paper); pass h explicitly or use "
                "scheme='corrected'"
            )
        h = DEFAULT_H_IN_STEPS[rule] * p.grid.step
    noise = None if fallback is None else fallback.noise
    return GriddedScheme(p, rule, float(h), fallback, noise)
