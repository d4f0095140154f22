"""Property tests over hostile particle sets (hypothesis).

Particle sets range from the minimum a fit needs (``p + 1`` distinct x for
degree ``p``) to 10^4 (rarely), laid out uniformly, i.i.d., in tight clusters,
with exact or near duplicates, geometrically uneven, or as a huge cluster plus
one far particle; then scaled by 1e-8..1e8, offset by up to 1e9 and optionally
rounded to float32.

Tolerances are the rounding floor of the estimate itself, not guesses: the
corrected scheme is linear, ``f'''(q) = sum_j w_qj f_j``, and
``ThirdDerivativeTransformer(x=x, x_out=q, h=h, degree=p).weights_`` holds
exactly those ``w``.  The floor of a sum is ``eps * sum_j |w_qj f_j|``; moving
``x`` by ``dx`` (the digits a translation costs) adds ``sum_j |w_qj f'_j| dx``.

Profiles: ``ci`` (default, a few dozen examples per property, < 60 s in all)
and ``slow`` (many more examples):

    HYPOTHESIS_PROFILE=slow pytest tests/test_properties.py
"""

from __future__ import annotations

import math
import os
import re

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from sph3learn import ThirdDerivativeEstimator, ThirdDerivativeTransformer

settings.register_profile(  # derandomized: the same draws every run (CI stays reproducible)
    "ci", max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow],
    derandomize=True,
)  # fmt: skip
settings.register_profile(
    "slow", max_examples=600, deadline=None, suppress_health_check=[HealthCheck.too_slow]
)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))

EPS = np.finfo(np.float64).eps
SAFETY = 64.0
"""Rounding bounds are multiplied by this (the floor is an estimate of size, not a bound)."""
PROBLEMS = re.compile(
    r"too few particles|is singular even with all|outside the fitted data range"
    r"|lie in a gap of the data"
    r"|stencil nodes|uniform grid|discrete moment M3 vanishes"
    r"|float64's range"  # scales a fit cannot carry (issue 18): refused with the remedy
)
"""Every ValueError of a valid call on hostile particles names one of these problems."""
KINDS = ("uniform", "iid", "clusters", "duplicates", "near_duplicates", "geometric", "cluster_far")
WELL = ("uniform", "iid", "near_duplicates")
"""Layouts whose local fits are well enough conditioned for digit-level checks.  On the
others (clusters, sparse duplicates, geometric spacing) cubics stay exact to 1e-4 (see
:func:`test_ill_conditioned_windows_are_refused_or_exact` and ``test_hostile.py``), but
their rounding floor can exceed this module's digit-level ``RTOL``."""
RTOL = 1e-6
"""Conditioning allowance, relative to the size of the terms ``sum_j |w_j f_j|``."""


def layout(kind: str, n: int, rng: np.random.Generator) -> np.ndarray:
    """``n`` positions in ``[0, 1]`` (both ends included) of the given hostile kind."""
    if kind == "uniform":
        return np.linspace(0.0, 1.0, n)
    if kind == "iid":
        u = rng.random(n)
    elif kind == "clusters":
        centres = rng.random(rng.integers(1, 4))
        u = centres[rng.integers(0, len(centres), n)] + 10.0 ** rng.uniform(-5, -2) * (
            rng.standard_normal(n)
        )
    elif kind == "duplicates":
        base = rng.random(max(2, n // 3))
        u = base[rng.integers(0, len(base), n)]
    elif kind == "near_duplicates":
        base = rng.random(max(2, (n + 1) // 2))
        u = np.concatenate([base, base + 10.0 ** rng.uniform(-15, -9, len(base))])[:n]
    elif kind == "geometric":
        u = np.exp(rng.uniform(-25.0, 0.0, n))
    else:  # cluster_far: a tight cluster at 0 and one far particle
        u = np.concatenate([10.0 ** rng.uniform(-9, -3) * rng.random(n - 1), [1.0]])
    u = np.clip(u, 0.0, 1.0)
    u[: min(n, 2)] = (0.0, 1.0)[: min(n, 2)]
    return rng.permutation(u)


@st.composite
def hostile_x(draw, min_n=4, max_small=80, allow_big=True, kinds=KINDS):
    """A hostile particle set: positions as the user passes them (unsorted, maybe float32)."""
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    big = allow_big and draw(st.integers(0, 24)) == 0
    n = draw(st.integers(1000, 10_000)) if big else draw(st.integers(min_n, max_small))
    u = layout(draw(st.sampled_from(kinds)), n, rng)
    offset = draw(st.sampled_from([0.0, 0.0, 1.0, -1e3, 1e6, -1e9, 1e9]))
    scale = 10.0 ** draw(st.integers(-8, 8))
    x = offset + scale * u
    return x.astype(np.float32) if draw(st.integers(0, 5)) == 0 else x


def queries_for(x: np.ndarray, rng: np.random.Generator, count: int = 40) -> np.ndarray:
    """The ends, some particles and some points between them."""
    xs = np.asarray(x, dtype=np.float64)
    lo, hi = xs.min(), xs.max()
    picks = rng.choice(xs, size=min(count, len(xs)), replace=False)
    return np.concatenate([[lo, hi], picks, lo + (hi - lo) * rng.random(count // 4)]).clip(lo, hi)


def weights(x, q, h, degree):
    """The corrected scheme's weight matrix ``W`` (``f'''(q) = W @ f``), shape (len(q), n)."""
    t = ThirdDerivativeTransformer(x=x, x_out=q, h=h, degree=degree)
    return t.fit(np.zeros((1, len(x)))).weights_.toarray()


def poly(coef: np.ndarray, t: np.ndarray, order: int) -> np.ndarray:
    """``d^order/dt^order sum_k coef_k t^k``."""
    return np.polynomial.polynomial.polyval(t, np.polynomial.polynomial.polyder(coef, order))


def fit_or_problem(params, x, f, q):
    """``predict`` or ``None`` when a ValueError names a known problem."""
    try:
        return ThirdDerivativeEstimator(**params).fit(x, f).predict(q)
    except ValueError as exc:
        assert PROBLEMS.search(str(exc)), f"ValueError does not name the problem: {exc}"
        return None


@given(
    hostile_x(min_n=1),
    st.sampled_from(["corrected", "trapezoid", "simpson", "cspm"]),
    st.sampled_from([0.02, 0.1, 0.3, "auto"]),
    st.integers(0, 2**31),
)
def test_finite_or_named_valueerror(x, scheme, h_frac, seed):
    """Every call returns finite values of the right shape or raises a ValueError naming why."""
    xs = np.asarray(x, np.float64)
    span = np.ptp(xs)
    assume(h_frac != "auto" or len(x) <= 400)  # h="auto" costs seconds at 10^4 particles
    h = h_frac if h_frac == "auto" or span == 0 else h_frac * span
    f = np.column_stack([np.sin(7 * (xs - xs.min()) / max(span, 1e-300)), np.ones(len(x))])
    q = queries_for(x, np.random.default_rng(seed), 10)
    params = dict(scheme=scheme, h=h, boundary="corrected", degree=4 if h != "auto" else "auto")
    out = fit_or_problem(params, x, f, q)
    if out is not None:
        assert out.shape == (len(q), 2) and np.all(np.isfinite(out))


@given(hostile_x(kinds=WELL), st.integers(3, 6), st.sampled_from([0.1, 0.25, 0.5]), st.data())
def test_polynomials_up_to_the_degree_are_reproduced(x, degree, h_frac, data):
    """A polynomial of degree <= ``degree`` is reproduced to its rounding floor, or ValueError."""
    xs = np.asarray(x, np.float64)
    span = np.ptp(xs)
    assume(span > 0)
    rng = np.random.default_rng(data.draw(st.integers(0, 2**31)))
    coef = rng.standard_normal(degree + 1) * 10.0 ** data.draw(st.integers(-12, 12))
    t = (xs - xs.min()) / span
    f, h = poly(coef, t, 0), h_frac * span
    q = queries_for(x, rng)
    out = fit_or_problem(dict(h=h, degree=degree), x, f, q)
    if out is None:
        return
    exact = poly(coef, (q - xs.min()) / span, 3) / span**3
    W = weights(x, q, h, degree)
    terms = np.abs(W) @ np.abs(f)
    slope = np.abs(W) @ np.abs(poly(coef, t, 1) / span) * 4 * EPS * np.abs(xs).max()
    tol = RTOL * terms + SAFETY * slope + 1e-12 * np.abs(exact).max()
    assert np.all(np.abs(out - exact) <= tol), np.max(np.abs(out - exact) / tol)


@given(hostile_x(min_n=14, max_small=300, allow_big=False, kinds=WELL), st.integers(0, 2**31))
def test_defaults_reproduce_cubics(x, seed):
    """``h="auto"``, ``degree="auto"``: a cubic gives f''' = 6 c3 wherever a value is returned."""
    xs = np.asarray(x, np.float64)
    span = np.ptp(xs)
    assume(span > 0)
    t = (xs - xs.min()) / span
    f = 1.0 + t - 2 * t**2 + 3 * t**3
    q = queries_for(x, np.random.default_rng(seed))
    out = fit_or_problem({}, x, f, q)
    if out is not None:
        scale = 18.0 / span**3
        tol = 1e-4 * scale * (1 + 1e4 * EPS * np.abs(xs).max() / (span / len(xs)))
        assert np.all(np.abs(out - scale) <= tol), np.abs(out - scale).max() / scale


def _pair(x, h, degree, f, q, x2, q2):
    """Fits on ``x`` and ``x2`` at fixed ``h``, ``degree``; ``None`` if the first fails."""
    h1, h2 = h if isinstance(h, tuple) else (h, h)
    a = fit_or_problem(dict(h=h1, degree=degree), x, f, q)
    if a is None:
        return None, None
    b = ThirdDerivativeEstimator(h=h2, degree=degree)
    return a, b.fit(x2, f).predict(q2)


@st.composite
def smooth_case(draw, kinds=WELL):
    """Moderate positions in [0, 1] (hostile layout, no offset), h, degree, a smooth f."""
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    x = layout(draw(st.sampled_from(kinds)), draw(st.integers(8, 120)), rng)
    degree, h = draw(st.integers(3, 6)), draw(st.sampled_from([0.1, 0.25, 0.5]))
    k = draw(st.floats(0.5, 6.0))
    return x, h, degree, k, rng


@given(smooth_case(), st.floats(-1e12, 1e12), st.floats(-1e12, 1e12))
def test_linear_in_f(case, a, b):
    """``est(a f + b g) = a est(f) + b est(g)`` to the rounding floor, for |a|, |b| up to 1e12."""
    x, h, degree, k, rng = case
    f, g = np.sin(k * x), np.cos(3 * x) + x**2
    q = queries_for(x, rng)
    whole = fit_or_problem(dict(h=h, degree=degree), x, a * f + b * g, q)
    if whole is None:
        return
    est = lambda v: ThirdDerivativeEstimator(h=h, degree=degree).fit(x, v).predict(q)  # noqa: E731
    W = np.abs(weights(x, q, h, degree))
    tol = RTOL * (W @ (np.abs(a * f) + np.abs(b * g)))
    assert np.all(np.abs(whole - (a * est(f) + b * est(g))) <= tol + 1e-300)


@given(smooth_case(("uniform", "iid")), st.sampled_from([1e-3, 1.0, -7.5, 1e3, 1e6, -1e9, 1e9]))
def test_translation_costs_only_its_digits(case, offset):
    """``x -> x + c`` changes f''' by at most the floor plus ``|c| eps`` times ``sum |w f'|``.

    Near duplicates: see :func:`test_translation_with_near_duplicates`."""
    x, h, degree, k, rng = case
    f = np.sin(k * x)
    q = queries_for(x, rng)
    a, b = _pair(x, h, degree, f, q, x + offset, q + offset)
    if a is None:
        return
    W = np.abs(weights(x, q, h, degree))
    moved = 4 * EPS * (abs(offset) + 1) * (W @ np.abs(k * np.cos(k * x)))
    assert np.all(np.abs(a - b) <= RTOL * (W @ np.abs(f)) + SAFETY * moved)


@given(smooth_case(), st.integers(-8, 8))
def test_scaling_x_scales_f3_by_s_minus_3(case, power):
    """``x -> s x`` (with ``h -> s h``) gives ``s**-3`` times f''', for s = 10^-8..10^8."""
    x, h, degree, k, rng = case
    s = 10.0**power
    f = np.sin(k * x)
    q = queries_for(x, rng)
    a, b = _pair(x, (h, h * s), degree, f, q, x * s, q * s)
    if a is None:
        return
    W = np.abs(weights(x, q, h, degree))
    assert np.all(np.abs(a - b * s**3) <= RTOL * (W @ (np.abs(f) + np.abs(k * np.cos(k * x)))))


@given(smooth_case())
def test_reflection_flips_the_sign(case):
    """``x -> -x`` flips the sign of f'''."""
    x, h, degree, k, rng = case
    f = np.sin(k * x)
    q = queries_for(x, rng)
    a, b = _pair(x, h, degree, f, q, -x, -q)
    if a is None:
        return
    assert np.all(np.abs(a + b) <= RTOL * (np.abs(weights(x, q, h, degree)) @ np.abs(f)))


@given(smooth_case(), st.sampled_from(["corrected", "auto", "cspm"]))
def test_permuting_the_input_changes_nothing(case, which):
    """The order of the particles (duplicates included) does not change a single bit."""
    x, h, degree, k, rng = case
    f = np.sin(k * x)
    params = {"auto": {}, "cspm": dict(scheme="cspm", h=h)}.get(which, dict(h=h, degree=degree))
    q = queries_for(x, rng)
    perm = rng.permutation(len(x))
    a = fit_or_problem(params, x, f, q)
    if a is not None:
        b = ThirdDerivativeEstimator(**params).fit(x[perm], f[perm]).predict(q)
        np.testing.assert_array_equal(a, b)


@given(hostile_x(min_n=8, max_small=200, allow_big=False, kinds=WELL), st.integers(0, 2**31))
def test_constant_and_float32_samples(x, seed):
    """Constant f gives f''' = 0 to its floor; float32 f is reproduced to float32 rounding."""
    xs = np.asarray(x, np.float64)
    span = np.ptp(xs)
    assume(span > 0)
    q, h = queries_for(x, np.random.default_rng(seed)), 0.3 * span
    t = ((xs - xs.min()) / span).astype(np.float32)
    for f, eps in ((np.full(len(x), 3.7e12), EPS), (t**3, np.finfo(np.float32).eps)):
        out = fit_or_problem(dict(h=h, degree=4), x, f, q)
        if out is None:
            continue  # a refused constant must not skip the float32 case
        exact = 0.0 if f[0] == 3.7e12 else 6.0 / span**3
        W = np.abs(weights(x, q, h, 4))
        slope = 4 * EPS * np.abs(xs).max() * (W @ np.full(len(x), 3.0 / span))
        tol = (RTOL + SAFETY * eps) * (W @ np.abs(f)) + SAFETY * slope * (eps != EPS)
        assert np.all(np.abs(out - exact) <= tol)


@pytest.mark.parametrize("n", [4, 5, 6, 7, 10])
def test_minimum_particles_degree_3(n):
    """The documented minimum holds: degree 3 with a fixed h needs (and works with) 4 distinct x."""
    x = np.linspace(0.0, 1.0, n)
    est = ThirdDerivativeEstimator(h=0.5, degree=3).fit(x, 2 * x**3 - x)
    np.testing.assert_allclose(est.predict(x), 12.0, rtol=1e-9)
    assert math.isfinite(est.h_)


CLUSTERED = np.array([0.0, 1e-6, 2e-6, 4e-6, 8e-6, 1.6e-5, 0.03, 0.11, 0.29, 1.0])


def test_ill_conditioned_windows_are_refused_or_exact():
    """A clustered set must give 6 for x**3 (to 1e-4) or raise a ValueError naming the problem."""
    out = fit_or_problem(dict(h=0.3, degree=5), CLUSTERED, CLUSTERED**3, CLUSTERED)
    assert out is None or np.allclose(out, 6.0, rtol=1e-4), out


def test_translation_with_near_duplicates():
    """Translating x by 1e6 may cost ~1e-8 relative, not a different answer: 59 sets of 30
    particles, each doubled by a near duplicate 1e-15..1e-9 away (measured: at most 4e-8)."""
    rng = np.random.default_rng(0)
    q = np.array([0.0, 0.5, 1.0])
    for case in range(59):
        base = np.sort(rng.random(30))
        base[[0, -1]] = 0.0, 1.0
        x = np.concatenate([base, base + 10.0 ** rng.uniform(-15, -9, 30)])
        est = ThirdDerivativeEstimator(h=0.5, degree=3)
        a = est.fit(x, np.sin(3 * x)).predict(q)
        b = est.fit(x + 1e6, np.sin(3 * x)).predict(q + 1e6)
        np.testing.assert_allclose(a, b, rtol=1e-6, err_msg=f"case {case}")
