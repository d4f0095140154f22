"""The automatic choice's outcome as a plan: read the data, choose, hand over.

``h="auto"`` on 1-D data runs in two steps, and this module holds both:

1. :func:`read_samples` reads what the data are: the noise level per column
   (pilot fits, capped by divided differences,
   :mod:`~sph3learn.selection.differences`), gross outliers clipped, ``sigma(x)``,
   the floors that rounded x or y set, x restored where it is a rounded regular
   design.  These are facts about one series; they warn as they are found.
2. :func:`choose` turns them into a :class:`Plan`: per group of columns a
   :class:`~sph3learn.selection.local.ColumnChoice` (knots, degrees, ``h(x)``,
   which part each knot uses) and the selector's report.

The one fitted model applies a plan (:func:`sph3learn.schemes.corrected.apply_plan`)
and holds no selection policy of its own.  A plan passed back as ``h`` fits another
series the same way: its own noise is read (step 1), the choice (step 2) is reused.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.stats import norm

from ..exceptions import Sph3learnWarning
from ..local.profile import HProfile
from ..particles import ParticleSet
from .differences import cap_pilot_noise, difference_noise
from .exact import DEGREES, BandwidthChoice, near_ends, select_bandwidth
from .ladder import N_PROBES, noisy_moment_degree, probe_indices
from .lepskii import NOISY_DEGREES, select_bandwidth_lepskii
from .local import ColumnChoice, group_columns, select_local_lepskii
from .noise import NoiseProfile, looks_exact, noise_std, residual_correlation
from .robust import CLIP, prefit_clip
from .rounding import (
    FLOOR_MATTERS,
    apply_position_floor,
    apply_sample_floor,
    lattice_quantum,
    position_quantum,
    restore_positions,
)

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]

CLIP_WARN_COUNT = 5
"""Clipped samples that always pass without a warning (more are warned about when they
are also over 4x what Gaussian noise puts beyond the clip level)."""

UNRESOLVED_CORRELATION = 0.0
"""Lag-1 correlation of pilot residuals above which the noise estimate is warned about
(:func:`sph3learn.selection.noise.residual_correlation`; white noise: about -0.3)."""

SPAN_MATCH = 0.01
"""A plan fits another series whose ends lie within this share of the plan's span of its own."""

KINDS = ("local", "regions", "global", "few")
"""How a group's choice was made: ``h(x)`` and degree per knot (noisy, Lepskii at each
probe), the interior and the ends apart (exact data), one ``(h, degree)``, or one
window over a few points."""


@dataclass(frozen=True)
class PlanGroup:
    """Columns that share one choice.

    Attributes
    ----------
    columns : ndarray of int
        The columns of ``y``.
    choice : ColumnChoice
        Knots, the parts (degree, ``h(x)``) and which part each knot uses.
    kind : str
        One of :data:`KINDS`.
    bandwidth : BandwidthChoice or None
        The selector's report (``ladders``, ``expected_error``) for ``"global"``.
    """

    columns: IntArray
    choice: ColumnChoice
    kind: str
    bandwidth: BandwidthChoice | None = field(default=None, repr=False)


@dataclass(frozen=True)
class Plan:
    """What ``h="auto"`` decided for one 1-D data set, for the fitted model to apply.

    Attributes
    ----------
    groups : tuple of PlanGroup
        The choice per group of columns.
    noise : ndarray (k,)
        Noise standard deviation per column of the planned data (0: exact).
    noise_profile : NoiseProfile or None
        ``sigma(x)`` per column, where it was read.
    span : tuple of float
        ``(x_min, x_max)`` of the planned data.
    reasons : tuple of str
        What the reading and the choice found, in order.
    """

    groups: tuple[PlanGroup, ...]
    noise: FloatArray = field(repr=False)
    noise_profile: NoiseProfile | None = field(default=None, repr=False)
    span: tuple[float, float] = (0.0, 1.0)
    reasons: tuple[str, ...] = ()

    def __repr__(self) -> str:
        parts = []
        for g in self.groups:
            hs = np.concatenate([prof.h for _, prof in g.choice.parts])
            degrees = sorted({int(d) for d, _ in g.choice.parts})
            parts.append(f"{g.kind} degrees {degrees} h {hs.min():.4g}..{hs.max():.4g}")
        noise = ", ".join(f"{s:.3g}" for s in self.noise)
        return f"Plan({'; '.join(parts)}; noise {noise})"

    @property
    def columns(self) -> int:
        """Number of columns of ``y`` the plan was made for."""
        return len(self.noise)

    def h_at(self, points: Any) -> FloatArray:
        """The ``h`` each column uses at ``points``: ``(Q, k)`` (the main part's, per knot share).

        Where two parts blend, the share-weighted ``h``.

        Parameters
        ----------
        points : array-like (Q,)
            Positions.

        Returns
        -------
        ndarray (Q, k)
        """
        q = np.asarray(points, dtype=np.float64).ravel()
        out = np.empty((len(q), self.columns))
        for g in self.groups:
            share = g.choice.shares(q)
            h = sum(share[:, d] * prof.at(q) for d, (_, prof) in enumerate(g.choice.parts))
            out[:, g.columns] = np.asarray(h)[:, None]
        return out

    def degree_at(self, points: Any) -> NDArray[np.int64]:
        """The degree of the part with the largest share at ``points``: ``(Q, k)``."""
        q = np.asarray(points, dtype=np.float64).ravel()
        out = np.empty((len(q), self.columns), dtype=np.int64)
        for g in self.groups:
            degrees = np.array([d for d, _ in g.choice.parts])
            out[:, g.columns] = degrees[np.argmax(g.choice.shares(q), axis=1)][:, None]
        return out

    def summary(self) -> dict[str, Any]:
        """A plain description: per group its columns, kind, degrees, ``h`` range; the
        noise and the reasons."""
        groups = []
        for g in self.groups:
            hs = np.concatenate([prof.h for _, prof in g.choice.parts])
            groups.append({
                "columns": [int(c) for c in g.columns],
                "kind": g.kind,
                "degrees": [int(d) for d, _ in g.choice.parts],
                "h_min": float(hs.min()),
                "h_max": float(hs.max()),
            })  # fmt: skip
        return {
            "groups": groups,
            "noise_std": [float(s) for s in self.noise],
            "span": [float(v) for v in self.span],
            "reasons": list(self.reasons),
        }

    def check(self, particles: ParticleSet) -> None:
        """Refuse 1-D ``particles`` this plan cannot fit the same way.

        Raises
        ------
        ValueError
            If they span other x than the plan (beyond :data:`SPAN_MATCH` of its
            span at either end), or have another number of columns while the plan's
            columns chose differently.
        """
        lo, hi = float(particles.lower[0]), float(particles.upper[0])
        a, b = self.span
        tol = SPAN_MATCH * (b - a)
        if abs(lo - a) > tol or abs(hi - b) > tol:
            raise ValueError(
                f"h=Plan was made on x in [{a:.6g}, {b:.6g}]; these data span "
                f"[{lo:.6g}, {hi:.6g}]: a plan fits series on the same span (fit "
                "with h='auto' to plan these)"
            )
        k = particles.f.shape[1]
        if k != self.columns and len(self.groups) != 1:
            raise ValueError(
                f"h=Plan was made for {self.columns} columns that chose differently; "
                f"y has {k}: pass y with {self.columns} columns, or a plan of one choice"
            )

    def for_data(self, particles: ParticleSet, read: Reading) -> Plan:
        """This plan's choice with another 1-D series' own noise (``h=plan`` at ``fit``),
        after :meth:`check`."""
        self.check(particles)
        k = particles.f.shape[1]
        groups = self.groups
        if k != self.columns:  # one choice for every column
            groups = (replace(groups[0], columns=np.arange(k)),)
        lo, hi = float(particles.lower[0]), float(particles.upper[0])
        reasons = (*read.reasons, "choice: from the plan passed as h")
        return Plan(groups, read.noise, read.profile, (lo, hi), reasons)


@dataclass(frozen=True)
class Reading:
    """What :func:`read_samples` found in one series.

    Attributes
    ----------
    particles : ParticleSet
        The particles to fit: x restored where it was a rounded design, outliers
        replaced by the pilot.
    noise : ndarray (k,)
        Noise standard deviation per column (heavy tails and floors included).
    profile : NoiseProfile or None
        ``sigma(x)`` (``None`` for exact data or where a column's signal leaked
        into the pilots).
    reasons : tuple of str
    """

    particles: ParticleSet
    noise: FloatArray
    profile: NoiseProfile | None
    reasons: tuple[str, ...]


def read_samples(particles: ParticleSet, window: str, outliers: str) -> Reading:
    """Step 1 of ``h="auto"`` in 1-D: the noise, outliers and rounding of one series.

    Parameters
    ----------
    particles : ParticleSet
        1-D particles.
    window : str
        Window of the pilot fits.
    outliers : {"clip", "keep"}
        Clip gross outliers (:mod:`sph3learn.selection.robust`) or keep every sample.

    Returns
    -------
    Reading
    """
    reasons: list[str] = []
    p = _restore_rounded_positions(particles, window)
    if p is not particles:
        reasons.append("x: a rounded regular design, fitted at the restored positions")
    noise = noise_std(p.x1, p.f, window=window, counts=p.counts)
    leaked = np.zeros(len(noise), dtype=bool)
    if np.any(noise > 0):  # a barely resolved signal leaks into the pilots' residuals
        pilot = noise
        noise, leaked = cap_pilot_noise(noise, difference_noise(p.x1, p.f, p.counts))
        for c in np.flatnonzero(leaked):
            reasons.append(
                f"noise, column {c}: the pilots read {pilot[c]:.3g}, the divided differences "
                f"{noise[c]:.3g} (signal leaked into the pilots)"
            )
    profile = None
    cleaned = None
    quanta: list[FloatArray | None] = []
    if np.any(noise > 0):
        if not np.all(leaked):  # a leaked column's residuals are read already
            correlation = residual_correlation(p.x1, p.f, window, p.counts)
            _warn_unresolved(np.where(leaked, np.nan, correlation), noise)
        quanta = [lattice_quantum(col) for col in p.f.T]  # float32, counts, decimals
        noisy_all = noisy_moment_degree(noise, p.f) is not None  # every column far above eps
        cleaned = prefit_clip(
            p.x1, p.f, window, p.counts, clip=outliers == "clip", share_grid=noisy_all
        )
    if cleaned is not None:
        if cleaned.moved:  # outliers would collapse h
            p = p.with_samples(cleaned.f)
            reasons.append(f"outliers: {cleaned.moved} samples clipped")
            _warn_clipped(cleaned.moved, p.f.size)
        # heavy tails: the median-based sigma is too small; the pilot's residuals of a
        # column whose signal leaked into them tell neither tails nor sigma(x)
        noise = noise * np.where(leaked, 1.0, cleaned.tails)
        profile = None if np.any(leaked) else cleaned.noise
        if profile is not None:  # x or f written with few decimals or in float32
            noise, profile, ratio = apply_position_floor(p.x1, p.f, noise, profile)
            _warn_rounded_positions(ratio)
            noise, profile = apply_sample_floor(quanta, noise, profile, p.x1)
    levels = ", ".join("exact" if s == 0 else f"{s:.3g}" for s in noise)
    reasons.append(f"noise per column: {levels}")
    return Reading(p, noise, profile, tuple(reasons))


def choose(reading: Reading, degree: int | str, window: str, rtol: float, adapt: str) -> Plan:
    """Step 2 of ``h="auto"`` in 1-D: the choice on the samples :func:`read_samples` read.

    Noisy data with ``adapt="local"``: ``h(x)`` and a degree per knot and column
    (:func:`~sph3learn.selection.local.select_local_lepskii`), columns that chose
    alike in one group.  Otherwise one choice for every column: Lepskii's rule on
    noisy data, truncation against rounding on exact data, with the interior and
    the ends apart where they differ.

    Parameters
    ----------
    reading : Reading
        The series as read.
    degree : int or "auto"
        A fixed degree, or the candidates'.
    window : str
        Window of the fits.
    rtol : float
        Accuracy goal on exact data.
    adapt : {"local", "global"}
        Noisy data: ``h(x)`` per knot, or one ``h``.

    Returns
    -------
    Plan
    """
    p, noise, profile = reading.particles, reading.noise, reading.profile
    span = (float(p.x1[0]), float(p.x1[-1]))
    k = p.f.shape[1]
    if adapt == "local" and np.any(noise > 0):
        degrees = NOISY_DEGREES if degree == "auto" else (int(degree),)
        sigma = noise if profile is None else profile
        choices = select_local_lepskii(p.x1, p.f, sigma, degrees, window, counts=p.counts)
        if choices is not None:
            groups = tuple(
                PlanGroup(cols, choice, "local") for cols, choice in group_columns(choices)
            )
            why = f"choice: h(x) and degree per knot by Lepskii's rule, {len(groups)} group(s)"
            return Plan(groups, noise, profile, span, (*reading.reasons, why))
    choice = _select_1d(p, noise, degree, window, rtol)
    knots = p.x1[probe_indices(p.n, N_PROBES)]  # the selectors' probes
    if choice.ends is not None:  # exact data: the interior's and the ends' settings
        at_end = near_ends(p.x1, knots, choice.h).astype(np.intp)
        parts = tuple(
            (deg, HProfile(knots, np.full(len(knots), h)))
            for h, deg in ((choice.h, choice.degree), (choice.ends.h, choice.ends.degree))
        )
        blend = ColumnChoice(knots, parts, at_end, choice.expected_error, (2, *at_end.tolist()))
        why = (
            f"choice: exact data, interior (h={choice.h:.4g}, degree {choice.degree}), "
            f"ends (h={choice.ends.h:.4g}, degree {choice.ends.degree})"
        )
        group = PlanGroup(np.arange(k), blend, "regions", choice)
        return Plan((group,), noise, profile, span, (*reading.reasons, why))
    single = ColumnChoice(
        knots, ((choice.degree, HProfile(knots, np.full(len(knots), choice.h))),),
        np.zeros(len(knots), dtype=np.intp), choice.expected_error, (1,),
    )  # fmt: skip
    what = "noisy data, Lepskii's rule" if np.any(noise > 0) else "exact data"
    why = f"choice: {what}, h={choice.h:.4g}, degree {choice.degree}"
    group = PlanGroup(np.arange(k), single, "global", choice)
    return Plan((group,), noise, profile, span, (*reading.reasons, why))


def few_points_plan(particles: ParticleSet, h: float, degree: int) -> Plan:
    """The plan of one window over all of a few points (``kind="few"``)."""
    x = particles.x1
    knots = np.array([x[0], x[-1]])
    choice = ColumnChoice(
        knots, ((degree, HProfile(knots, np.full(2, h))),), np.zeros(2, dtype=np.intp),
        float("nan"), (0,),
    )  # fmt: skip
    k = particles.f.shape[1]
    why = f"choice: {particles.n} points, the degree-{degree} polynomial through them (h = span)"
    group = PlanGroup(np.arange(k), choice, "few")
    return Plan((group,), np.zeros(k), None, (float(x[0]), float(x[-1])), (why,))


def _select_1d(
    p: ParticleSet, noise: FloatArray, degree: int | str, window: str, rtol: float
) -> BandwidthChoice:
    """One ``(h, degree)``: Lepskii on noisy data, truncation against rounding on exact data."""
    if np.any(noise > 0):
        degrees = NOISY_DEGREES if degree == "auto" else (int(degree),)
        return select_bandwidth_lepskii(p.x1, p.f, noise, degrees, window=window, counts=p.counts)
    degrees = DEGREES if degree == "auto" else (int(degree),)
    try:
        return select_bandwidth(
            p.x1, p.f, degrees, window=window, fixed_degree=degree != "auto", rtol=rtol,
            regions=True,
        )  # fmt: skip
    except ValueError:
        if degree != "auto" or p.n < 4:
            raise
        # too few (or too clustered) particles to compare degrees: the lowest
        # candidate degree that fits, on the widest window
        fallback = (max(3, min(DEGREES[0], p.n - 1)),)
        return select_bandwidth(p.x1, p.f, fallback, window=window, fixed_degree=True)


def _restore_rounded_positions(p: ParticleSet, window: str) -> ParticleSet:
    """``p`` at its design's positions when x is a rounded regular design and ``f`` fits them.

    :func:`~sph3learn.selection.rounding.restore_positions` proposes the
    design; it is used when the samples look exact there but not at the
    rounded x (``f`` was computed before x was rounded), or, with noise either
    way, when the residual noise level at least halves.  Otherwise ``p`` is
    returned (``f`` computed at the rounded x is exact as given).
    """
    quantum = position_quantum(p.x1)
    if quantum is None:
        return p
    restored = restore_positions(p.x1, quantum)
    if restored is None or np.all(looks_exact(p.x1, p.f, window, p.counts)):
        return p
    moved = p.with_positions(restored)
    if not np.all(looks_exact(moved.x1, moved.f, window, p.counts)):
        before = noise_std(p.x1, p.f, window=window, counts=p.counts)
        after = noise_std(moved.x1, moved.f, window=window, counts=p.counts)
        if not np.all(after <= 0.5 * before):
            return p
    warnings.warn(
        f"x is a regular design rounded to {float(np.median(quantum)):.3g}: the samples fit "
        f"the unrounded design (moved by up to {float(np.abs(restored - p.x1).max()):.3g}) "
        "far better than the rounded x, so h was chosen and the fit made there. Pass x at "
        "full precision to silence this",
        Sph3learnWarning,
        stacklevel=6,
    )
    return moved


def _warn_rounded_positions(ratio: FloatArray) -> None:
    """Warn when the rounding of x dominates the noise (:mod:`sph3learn.selection.rounding`)."""
    raised = ratio > FLOOR_MATTERS
    if not np.any(raised):
        return
    warnings.warn(
        f"x is rounded (a few decimals, or float32): the rounding of x acts as noise "
        f"|f'| q / sqrt(12) in f, {float(np.max(ratio[raised])):.3g}x the noise the residuals "
        f"show, in {int(raised.sum())} of {len(ratio)} column(s); h was chosen for it. Pass x "
        "at full precision for a more accurate third derivative",
        Sph3learnWarning,
        stacklevel=6,
    )


def _warn_unresolved(correlation: FloatArray, noise: FloatArray) -> None:
    """Warn when the noise pilots' residuals follow each other (signal read as noise)."""
    bad = np.flatnonzero((correlation > UNRESOLVED_CORRELATION) & (noise > 0))
    if len(bad):
        c = int(bad[0])
        which = "" if len(noise) == 1 else f" in {len(bad)} of {len(noise)} columns"
        warnings.warn(
            f"the residuals of the noise estimate are correlated{which} (lag-1 correlation "
            f"{correlation[c]:.2f}; white noise gives about -0.3): the data vary faster than a "
            "local fit resolves (fewer than about 10 samples per oscillation) or carry a "
            f"structured error such as rounded x, so noise_std_ = {noise[c]:.3g} reads signal "
            "as noise and the third derivative may be smoothed away; sample more densely, "
            "or pass a fixed h",
            Sph3learnWarning,
            stacklevel=6,
        )


def _warn_clipped(moved: int, samples: int) -> None:
    """Warn when more samples were clipped than Gaussian noise puts beyond :data:`CLIP`."""
    expected = samples * 2 * norm.sf(CLIP)
    if moved > max(CLIP_WARN_COUNT, 4 * expected):
        warnings.warn(
            f"{moved} of {samples} samples lay beyond {CLIP} robust standard deviations of a "
            f"local fit (Gaussian noise puts about {expected:.1f} there) and were clipped as "
            "outliers before h was chosen; pass outliers='keep' if they are signal",
            Sph3learnWarning,
            stacklevel=6,
        )
