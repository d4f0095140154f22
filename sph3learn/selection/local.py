"""Automatic ``h(x)`` and degree for noisy 1-D data, per column: Lepskii's rule at each probe.

:func:`~sph3learn.selection.lepskii.select_bandwidth_lepskii` takes one global
level, the median of the probes' Lepskii levels, jointly over the columns.
That cannot be right for a soliton (the flat tails outvote the pulse), an end,
a fine-then-coarse grid, or many columns (the first column to disagree stops
them all).  Here each probe ``x_i`` and each column ``c`` keeps its own level

.. math:: k_{ic} = \\max\\{k : |\\hat f^{(3)}_{k} - \\hat f^{(3)}_{j}| \\le \\kappa s_{j}
   \\ \\forall j < k\\},

the levels become a profile ``h_c(x)`` (:class:`~sph3learn.local.profile.HProfile`),
and each column picks the degree whose (lifted, see
:func:`~sph3learn.selection.lepskii.select_bandwidth_lepskii`) estimates have
the smallest median stochastic error over the probes.  Columns whose choices
agree (same degree, same levels) are fitted together
(:func:`group_columns`), so ``k`` identical columns cost one fit.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.ndimage import median_filter

from ..local.binning import BinnedLadder
from ..local.estimate import FitSettings
from ..local.profile import HProfile
from ..local.window1d import corrected_1d, min_particles
from ..local.windows import TAPER
from .ladder import (
    N_PROBES,
    BandwidthChoice,
    LadderSpec,
    noisy_ladder,
    noisy_moment_degree,
    probe_indices,
    stochastic_error,
)
from .lepskii import NOISY_DEGREES
from .noise import NoiseProfile

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]

LEVEL_SMOOTHING = 5
"""Probes in the running median of the Lepskii levels."""

REFERENCE_PARTICLES = 4
"""Windows of fewer than this many particles per basis function are no reference of
the local Lepskii comparisons (their noise excursions persist over nested levels)."""

PICK_TOLERANCE = 4.0
"""A smoothed choice may be at most this much worse at its knot than the knot's best."""

LEPSKII_SPAN = 8
"""Narrower ladder levels each level is compared with (ratio 1.2^8 = 4.3 in h)."""


@dataclass(frozen=True)
class ColumnChoice:
    """One column's automatic choice: a degree and ``h(x)`` per knot.

    Attributes
    ----------
    knots : ndarray (P,)
        The probes, where the choices are made.
    parts : tuple of (int, HProfile)
        The degrees in use, each with its ``h(x)``.
    part_at_knot : ndarray (P,) of int
        Which part each knot uses; between knots the parts are blended linearly
        (:meth:`shares`).
    expected_error : float
        Median over the knots of the chosen estimate's stochastic error, times
        the bias allowance.
    key : tuple
        What two columns must share to be fitted together.
    """

    knots: FloatArray
    parts: tuple[tuple[int, HProfile], ...]
    part_at_knot: IntArray
    expected_error: float
    key: tuple[int, ...]

    def shares(self, points: FloatArray) -> FloatArray:
        """Weight of each part at ``points (Q,)``: ``(Q, D)``, rows summing to 1.

        Examples
        --------
        >>> prof = HProfile(np.array([0.0, 1.0]), np.array([0.1, 0.1]))
        >>> knots, parts = np.array([0.0, 1.0]), ((4, prof), (6, prof))
        >>> c = ColumnChoice(knots, parts, np.array([0, 1]), 1.0, ())
        >>> c.shares(np.array([0.25])).tolist()
        [[0.75, 0.25]]
        """
        one_hot = np.eye(len(self.parts))[self.part_at_knot]  # (P, D)
        return np.stack([np.interp(points, self.knots, col) for col in one_hot.T], axis=1)

    @property
    def h_at_knots(self) -> FloatArray:
        """The ``h`` each knot uses."""
        return np.array(
            [self.parts[d][1].h[i] for i, d in enumerate(self.part_at_knot)], dtype=np.float64
        )

    @property
    def degree(self) -> int:
        """The degree most knots use."""
        counts = np.bincount(self.part_at_knot, minlength=len(self.parts))
        return self.parts[int(np.argmax(counts))][0]

    def as_bandwidth(self) -> BandwidthChoice:
        """As a :class:`~sph3learn.selection.ladder.BandwidthChoice` (typical h, main degree)."""
        profile = HProfile(self.knots, self.h_at_knots)
        return BandwidthChoice(profile.typical, self.degree, self.expected_error, profile=profile)


def local_levels(
    est: FloatArray,
    stoch: FloatArray,
    kappa: float,
    span: int | None = None,
    first: int | IntArray = 0,
) -> IntArray:
    """Per probe and column, the last level that agrees with the narrower ones.

    With ``span`` a level is compared with the ``span`` levels below it only: a
    narrow level whose noise happens to exceed ``kappa s_j`` would otherwise
    reject every later level once they converge, and over a long ladder one of
    many narrow levels nearly always does (at one probe; the global rule's
    median over probes absorbs it).

    Parameters
    ----------
    est, stoch : ndarray (L, P, k)
        Estimates and stochastic errors on a ladder of ``L`` widening windows.
    kappa : float
        Agreement threshold in units of the stochastic error.
    span : int, optional
        Narrower levels each level is compared with (all when ``None``).
    first : int or ndarray (P,) of int
        Levels below ``first`` are no reference (a window of a few particles
        has noise excursions that persist over the next nested levels); per
        probe where given as an array.

    Returns
    -------
    ndarray (P, k) of int

    Examples
    --------
    >>> est = np.array([[0.0, 0.0], [0.1, 3.0], [0.2, 3.0], [5.0, 3.0]])[:, None, :]
    >>> local_levels(est, np.ones_like(est), kappa=1.0).tolist()
    [[2, 0]]
    >>> local_levels(est, np.ones_like(est), kappa=1.0, first=np.array([1])).tolist()
    [[2, 3]]
    """
    L = len(est)
    start = np.minimum(np.broadcast_to(np.asarray(first, dtype=np.intp), est.shape[1:2]), L - 1)
    levels = np.repeat(start[:, None], est.shape[2], axis=1)
    alive = np.ones(est.shape[1:], dtype=bool)
    span = L if span is None else span
    rungs = np.arange(L)[:, None]  # (L, 1) against each probe's first level
    for k in range(int(start.min()) + 1, L):
        j = max(0, k - span)
        reference = (rungs[j:k] >= start[None, :])[:, :, None]  # (k - j, P, 1)
        with np.errstate(invalid="ignore"):  # a level without an estimate (NaN) ends it
            agree = (np.abs(est[k][None] - est[j:k]) <= kappa * stoch[j:k]) | ~reference
        active = (k > start)[:, None]
        alive &= np.all(agree, axis=0) | ~active
        levels[alive & active] = k
    return levels


def reference_levels(
    x: FloatArray,
    f: FloatArray,
    probes: FloatArray,
    hs: FloatArray,
    first: int,
    sigma: FloatArray,
    fit: FitSettings,
    binned: BinnedLadder | None = None,
) -> IntArray:
    """Per probe, the first reference level: ``first``, or 0 where that window misses the data.

    Lepskii's rule trusts its narrowest reference to be nearly unbiased.  Where
    the sampling barely resolves the signal (about 10 samples per oscillation)
    a window of :data:`REFERENCE_PARTICLES` particles per basis function is
    already too wide: every wider level then agrees on a smoothed, wrong value,
    and the widest wins.  Such a reference shows in its own misfit: the value
    fit at the probe misses the sample by many noise levels,

    .. math:: z_i = |f_i - \\hat f_{first}(x_i)| / \\sigma_i,

    median-smoothed over :data:`LEVEL_SMOOTHING` probes; where ``z`` exceeds
    :data:`REFERENCE_MISFIT` (white noise: below 1 nearly always) every level is
    a reference.

    Returns
    -------
    ndarray (P,) of int
    """
    P = len(probes)
    if first == 0:
        return np.zeros(P, dtype=np.intp)
    if noisy_moment_degree(sigma, f) is not None:  # noisy: wide windows on the binned levels
        binned = binned if binned is not None else BinnedLadder(x, f, fit.counts)
        value = binned.fit(probes, hs[first], fit, (0,), need_norm=False, share_grid=True)
    else:
        value = corrected_1d(x, f, probes, hs[first], fit, (0,), need_norm=False, share_grid=True)
    at = f[np.searchsorted(x, probes)]
    with np.errstate(divide="ignore", invalid="ignore"):
        z = np.abs(at - value.values[:, 0, :]) / sigma
    z = np.nan_to_num(z, nan=0.0, posinf=np.inf).max(axis=1)
    z = median_filter(z, size=LEVEL_SMOOTHING, mode="mirror")
    return np.where(z > REFERENCE_MISFIT, 0, first).astype(np.intp)


REFERENCE_MISFIT = 3.0
"""Smoothed misfit of the reference window, in noise levels, above which every level is a
reference (:func:`reference_levels`)."""


def extend_end_levels(
    x: FloatArray,
    probes: FloatArray,
    hs: FloatArray,
    levels: IntArray,
    est: FloatArray,
    stoch: FloatArray,
    kappa: float,
) -> IntArray:
    """End knots take the level of the nearest interior knot where that estimate agrees.

    At a knot within a typical window (the median level's) of an end the narrow
    one-sided estimates are very noisy, and among the many nested comparisons
    one often rejects by chance.  Such a knot takes the level ``L_j`` of the
    nearest knot ``j`` beyond that distance, if ``L_j`` is higher and its
    estimate agrees with the knot's own Lepskii estimate,
    ``|f_{L_j} - f_{L_i}| <= kappa s_{L_i}``.

    Parameters
    ----------
    x : ndarray (n,)
        Sorted positions.
    probes : ndarray (P,)
        Knot positions.
    hs : ndarray (L,)
        The ``h`` ladder.
    levels : ndarray (P, k) of int
        Lepskii levels per knot and column.
    est, stoch : ndarray (L, P, k)
        Ladder estimates and stochastic errors.
    kappa : float
        Agreement threshold.

    Returns
    -------
    ndarray (P, k) of int
    """
    out = levels.copy()
    room = np.minimum(probes - x[0], x[-1] - probes)
    for c in range(levels.shape[1]):
        typical = hs[int(np.median(levels[:, c]))]  # end knots: within a typical window
        inside = room >= TAPER * typical
        if not inside.any():  # windows of half the span: the middle knots are the reference
            inside = room >= room.max() * (1 - 1e-9)
        interior = np.flatnonzero(inside)
        for i in np.flatnonzero(~inside):
            j = interior[np.argmin(np.abs(interior - i))]
            lj, li = levels[j, c], levels[i, c]
            if lj > li and np.abs(est[lj, i, c] - est[li, i, c]) <= kappa * stoch[li, i, c]:
                out[i, c] = lj
    return out


def select_local_lepskii(
    x: FloatArray,
    f: FloatArray,
    sigma: FloatArray,
    degrees: tuple[int, ...] = NOISY_DEGREES,
    window: str = "triweight",
    n_probes: int = N_PROBES,
    kappa: float = 3.0,
    degree_shift: int = 2,
    lift_bias: float = 1.0,
    counts: FloatArray | None = None,
) -> list[ColumnChoice] | None:
    """Choose ``h_c(x)`` and a degree per column by Lepskii's rule at every probe.

    Parameters
    ----------
    x, f : ndarray (n,), (n, k)
        Sorted distinct positions and samples.
    sigma : ndarray (k,) or NoiseProfile
        Noise standard deviation per column, or ``sigma(x)``
        (:class:`~sph3learn.selection.noise.NoiseProfile`), read at the probes.
    degrees : tuple of int
        Candidate (base) degrees.
    window : str
        Window weight.
    n_probes : int
        Number of probe particles (the profile's knots).
    kappa : float
        Agreement threshold in units of the stochastic error.  Above the global
        rule's 2.5: each probe now stands alone, with no median over probes to
        absorb its false rejections (measured: docs/measurements.md).
    degree_shift : int
        Degrees added after the choice of ``h`` (see
        :func:`~sph3learn.selection.lepskii.select_bandwidth_lepskii`).
    lift_bias : float
        Bias allowance of the lifted estimate, in units of its noise.
    counts : ndarray (n,), optional
        Multiplicities of merged duplicates (the fits weight by them).

    Returns
    -------
    list of ColumnChoice, or None
        One choice per column; ``None`` with too few particles for every degree.
    """
    probes = x[probe_indices(len(x), n_probes)]
    k = f.shape[1]
    if isinstance(sigma, NoiseProfile):
        sig = sigma.at(probes)  # (P, k)
    else:
        sig = np.broadcast_to(np.asarray(sigma, dtype=np.float64), (len(probes), k))
    # per candidate degree: (final degree, h per knot, error per knot) for every column
    candidates: list[list[tuple[int, FloatArray, FloatArray]]] = [[] for _ in range(k)]
    binned = BinnedLadder(x, f, counts)  # the binned levels, shared by every degree
    spec = LadderSpec(sig, window, counts=counts, binned=binned)
    for p in degrees:
        ladder = noisy_ladder(x, f, probes, p, spec)
        if ladder is None:
            continue
        hs, est, stoch = ladder
        # a probe alone that stops early is noise (its neighbours' windows see the same
        # function): the running median over LEVEL_SMOOTHING probes keeps features
        # that several adjacent probes see
        windows = 2 * TAPER * hs / (float(x[-1] - x[0]) / (len(x) - 1))
        first = min(int(np.searchsorted(windows, REFERENCE_PARTICLES * (p + 1))), len(hs) - 1)
        # where that reference already misses the data, every level is one
        starts = reference_levels(
            x, f, probes, hs, first, sig, FitSettings(p, window, counts=counts), binned
        )
        levels = median_filter(
            local_levels(est, stoch, kappa, LEPSKII_SPAN, starts),
            size=(LEVEL_SMOOTHING, 1),
            mode="mirror",
        )
        levels = extend_end_levels(x, probes, hs, levels, est, stoch, kappa)
        lift = degree_shift > 0 and len(x) >= 2 * min_particles(p + degree_shift)
        lifted = None
        # _candidates lifts only a column whose median level is below the top
        if lift and np.any(np.median(levels, axis=0) < len(hs) - 1):
            fit = FitSettings(
                p + degree_shift, window, counts=counts, moment_degree=noisy_moment_degree(sig, f)
            )
            lifted = lifted_estimates(x, f, probes, hs, levels, sig, fit, binned)
        for c in range(k):
            candidates[c] += _candidates(
                x, probes, hs, levels[:, c], est[:, :, c], stoch[:, :, c], p,
                degree_shift if lift else 0, lift_bias, kappa,
                None if lifted is None else (lifted[0][:, c], lifted[1][:, c]),
            )  # fmt: skip
    if not candidates[0]:
        return None
    return [_combine(probes, options) for options in candidates]


def lifted_estimates(
    x: FloatArray,
    f: FloatArray,
    probes: FloatArray,
    hs: FloatArray,
    levels: IntArray,
    sigma: FloatArray,
    fit: FitSettings,
    binned: BinnedLadder | None = None,
) -> tuple[FloatArray, FloatArray]:
    """Estimates and stochastic errors ``(P, k)`` at each knot's own level, every column at once.

    Column ``c`` at knot ``i`` is fitted with ``h = hs[levels[i, c]]``.  The
    distinct (knot, level) pairs over all columns are fitted in one batched
    call, each for every column (the fit's weights do not depend on the
    column), and each column reads its own pair: ``k`` columns cost about one
    column's fits when they choose alike.

    Parameters
    ----------
    x, f : ndarray (n,), (n, k)
        Sorted distinct positions and samples.
    probes : ndarray (P,)
        Knot positions.
    hs : ndarray (L,)
        The ``h`` ladder.
    levels : ndarray (P, k) of int
        Level per knot and column.
    sigma : ndarray (P, k)
        Noise level at the knots.
    fit : FitSettings
        The lifted fit (degree, window, counts).
    binned : BinnedLadder, optional
        The binned levels of ``x, f`` (noisy fits only; built when needed).

    Returns
    -------
    values, stoch : ndarray (P, k)
    """
    P, k = levels.shape
    keys = np.arange(P)[:, None] * len(hs) + levels  # (P, k)
    pairs, where = np.unique(keys, return_inverse=True)
    where = where.reshape(P, k)
    if fit.moment_degree is not None:  # noisy: wide windows on the binned levels
        binned = binned if binned is not None else BinnedLadder(x, f, fit.counts)
        r = binned.fit(probes[pairs // len(hs)], hs[pairs % len(hs)], fit)
    else:
        r = corrected_1d(x, f, probes[pairs // len(hs)], hs[pairs % len(hs)], fit)
    assert r.weight_norm is not None and r.rounding is not None
    cols = np.arange(k)[None, :]
    values = r.values[where, 0, cols]
    norm = r.weight_norm[where, 0]
    return values, stochastic_error(sigma, norm, r.rounding[where, 0, cols])


def _candidates(
    x: FloatArray,
    probes: FloatArray,
    hs: FloatArray,
    levels: IntArray,
    est: FloatArray,
    stoch: FloatArray,
    degree: int,
    shift: int,
    lift_bias: float,
    kappa: float,
    lifted: tuple[FloatArray, FloatArray] | None,
) -> list[tuple[int, FloatArray, FloatArray]]:
    """One column at one base degree: ``(degree, h per knot, error per knot)`` options.

    The Lepskii estimate itself (bias allowance ``kappa``) and, where the
    ladder rejected a level, the same ``h`` at ``degree + shift`` (allowance
    ``lift_bias``; ``lifted`` holds its estimates and stochastic errors,
    :func:`lifted_estimates`).  Where both exist the plain estimate competes
    only at knots whose window reaches an end: there the lift's extra variance
    is largest (one-sided fits), in the interior the lift is the better choice
    (measured: docs/measurements.md).  At an end Lepskii's allowance is loose
    (the narrower one-sided windows it compares with are very noisy), so the
    plain estimate's error there is at least its disagreement with the lifted
    one plus its noise.
    """
    rows = np.arange(len(levels))
    h = hs[levels]
    s_plain = stoch[levels, rows]
    plain = s_plain * (1 + kappa)
    out = [(degree, h, plain)]
    if shift and lifted is not None and np.median(levels) < len(hs) - 1:
        at_end = np.minimum(probes - x[0], x[-1] - probes) < TAPER * h
        values, s = lifted
        gap = np.abs(est[levels, rows] - values) + s_plain
        out = [(degree, h, np.where(at_end, np.maximum(plain, gap), np.inf))]
        out.append((degree + shift, h, s * (1 + lift_bias)))
    return out


def _combine(probes: FloatArray, options: list[tuple[int, FloatArray, FloatArray]]) -> ColumnChoice:
    """Per knot, the option of smallest error (median-smoothed along the knots).

    A smoothed pick that is not allowed at its knot (infinite error), or whose
    error there exceeds :data:`PICK_TOLERANCE` times the knot's own best, falls
    back to that knot's own best.  Each part's ``h(x)`` keeps its own ``h`` at the
    knots that use it and takes the used ``h`` at the others: between two knots
    the blend evaluates both parts, and a part's ``h`` from a knot that did not
    choose it (an early Lepskii stop of that degree) must not enter there.
    """
    errors = np.where(np.isfinite(np.stack([err for _, _, err in options])), 0.0, np.inf)
    errors = errors + np.nan_to_num(np.stack([err for _, _, err in options]), posinf=0.0)
    own = np.argmin(errors, axis=0)
    cols = np.arange(len(probes))
    pick = median_filter(own, size=LEVEL_SMOOTHING, mode="mirror")
    # the smoothed pick stands unless it is far worse at its knot than the knot's own best
    worse = errors[pick, cols] > PICK_TOLERANCE * errors[own, cols]
    pick = np.where(np.isfinite(errors[pick, cols]) & ~worse, pick, own)
    used = np.unique(pick)
    remap = np.full(len(options), -1)
    remap[used] = np.arange(len(used))
    h_used = np.array([options[d][1][i] for i, d in enumerate(pick)])
    parts = tuple(
        (options[d][0], HProfile(probes, np.where(pick == d, options[d][1], h_used))) for d in used
    )
    chosen = errors[pick, cols]
    key = tuple(
        [len(used), *pick.tolist()]
        + [int(v) for _, prof in parts for v in np.round(np.log(prof.h) * 1e6)]
    )
    return ColumnChoice(probes, parts, remap[pick], float(np.median(chosen)), key)


def group_columns(choices: list[ColumnChoice]) -> list[tuple[IntArray, ColumnChoice]]:
    """Columns with the same choice, together: ``[(columns, choice), ...]``.

    Parameters
    ----------
    choices : list of ColumnChoice
        One per column.

    Returns
    -------
    list of (ndarray of int, ColumnChoice)
        In order of each group's first column.
    """
    groups: dict[tuple[int, ...], list[int]] = {}
    for c, choice in enumerate(choices):
        groups.setdefault(choice.key, []).append(c)
    return [(np.array(cols, dtype=np.intp), choices[cols[0]]) for cols in groups.values()]
