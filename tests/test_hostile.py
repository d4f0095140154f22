"""Randomized hostile-input run (seeded, outside hypothesis) and conditioning cases.

:func:`hostile_run` draws 300 cases mixing the layouts of
:mod:`test_properties` (clusters, duplicates, geometric spacing, huge offsets,
scales 1e-8..1e8, float32), the four schemes, fixed ``h`` and ``degree``
(``h="auto"`` only on small sets, where it is fast) and a cubic ``f``.  It
counts crashes (anything but a ValueError/TypeError with a message), non-finite
outputs and returned values within ``1e-4`` of the f''' scale.
"""

from __future__ import annotations

import re

import numpy as np
import pytest
from test_properties import KINDS, layout

from sph3learn import ThirdDerivativeEstimator

SCHEMES = ("corrected", "corrected", "corrected", "trapezoid", "simpson", "cspm")


def hostile_run(n_cases: int = 300, seed: int = 2024) -> dict[str, object]:
    """Counts of crashes, non-finite outputs and cubic-exact returns, and the inexact cases."""
    rng = np.random.default_rng(seed)
    crashes, nonfinite, exact, returned, inexact = [], 0, 0, 0, []
    for case in range(n_cases):
        kind, scheme = KINDS[case % len(KINDS)], SCHEMES[int(rng.integers(len(SCHEMES)))]
        big = rng.random() < 0.04  # rare large sets: corrected scheme, narrow fixed h
        n = int(rng.integers(1000, 10_000)) if big else int(rng.integers(1, 60))
        scheme = "corrected" if big else scheme
        offset = float(rng.choice([0.0, 1.0, -1e3, 1e6, 1e9]))
        scale = 10.0 ** int(rng.integers(-8, 9))
        x = offset + scale * layout(kind, n, rng)
        if rng.random() < 0.15:
            x = x.astype(np.float32)
        xs = np.asarray(x, np.float64)
        span = max(float(np.ptp(xs)), 1e-300)
        t = (xs - xs.min()) / span
        f = 2.0 - t + 0.5 * t**2 + 3.0 * t**3
        auto = n <= 60 and rng.random() < 0.3
        h = "auto" if auto else float(rng.choice([0.05, 0.2, 0.5])) * span / (1 + 9 * big)
        degree = "auto" if auto else int(rng.integers(3, 8))
        boundary = "corrected" if n <= 60 else "raise"  # its fallback runs h="auto"
        params = dict(scheme=scheme, h=h, degree=degree, boundary=boundary)
        q = np.concatenate([[xs.min(), xs.max()], rng.choice(xs, min(n, 12))])
        try:
            out = ThirdDerivativeEstimator(**params).fit(x, f).predict(q)
        except (ValueError, TypeError) as exc:
            if not str(exc).strip():
                crashes.append((case, params, repr(exc)))
            continue
        except Exception as exc:  # noqa: BLE001 - counting crashes is the point
            crashes.append((case, kind, n, params, repr(exc)))
            continue
        returned += 1
        if not np.all(np.isfinite(out)):
            nonfinite += 1
            continue
        target = 18.0 / span**3
        err = float(np.max(np.abs(out - target)) / target)
        if err <= 1e-4:
            exact += 1
        else:
            floor = np.finfo(float).eps * np.abs(xs).max() / (span / max(n, 1))
            inexact.append((case, kind, n, scheme, h, degree, offset, scale, err, floor))
    return dict(crashes=crashes, nonfinite=nonfinite, exact=exact, returned=returned,
                inexact=inexact)  # fmt: skip


@pytest.fixture(scope="module")
def run():
    return hostile_run()


def test_no_crashes(run):
    """Every failure is a ValueError/TypeError with a message: no IndexError, ZeroDivision, ..."""
    assert run["crashes"] == [], run["crashes"][:5]


def test_no_non_finite_output(run):
    """No returned value is NaN or inf."""
    assert run["nonfinite"] == 0


def test_cubics_exact_in_95_percent_of_returns(run):
    """>= 95% of returned cubic estimates are within 1e-4 of the scale; the rest are explained
    by the rounding floor ``eps |x| / spacing`` (huge offsets relative to the spacing)."""
    unexplained = [c for c in run["inexact"] if c[-1] < 1e-6]
    assert run["returned"] >= 100, run["returned"]  # else 95% of the returns proves little
    assert run["exact"] >= 0.95 * run["returned"] and not unexplained, unexplained[:5]


# ---------------------------------------------------------------- conditioning
def finite_exact_or_named(x, h, degree, q=None):
    """A finite answer exact on a cubic (1e-4), or a ValueError naming the problem."""
    x = np.asarray(x, float)
    q = x if q is None else np.asarray(q, float)
    try:
        out = ThirdDerivativeEstimator(h=h, degree=degree).fit(x, x**3 - x).predict(q)
    except ValueError as exc:
        assert any(s in str(exc) for s in ("too few particles", "singular")), str(exc)
        return None
    assert np.all(np.isfinite(out))
    np.testing.assert_allclose(out, 6.0, rtol=1e-4)
    return out


@pytest.mark.parametrize("h", [0.05, 0.2, 0.5, "auto"])
def test_all_neighbours_on_one_side(h):
    """At the ends the window is one-sided; a cubic stays exact (or a named ValueError)."""
    x = np.concatenate([np.linspace(0.0, 1.0, 30), [1.0 + 1e-3]])
    finite_exact_or_named(x, h, 4 if h != "auto" else "auto")


@pytest.mark.parametrize("degree", [3, 5])
def test_two_distinct_values_raise(degree):
    """Many particles on only two distinct x: a named 'too few particles' ValueError."""
    with pytest.raises(ValueError, match="too few particles.*got 2"):
        ThirdDerivativeEstimator(h=0.5, degree=degree).fit([0, 0, 0, 1, 1, 1.0], [0, 0, 0, 1, 1, 1])


@pytest.mark.parametrize(
    ("width", "degree"),
    [(1e-2, 3), (1e-4, 3), (1e-4, 4), (1e-2, 4)],
)
def test_cluster_plus_far_particle_moderate(width, degree):
    """A moderate cluster plus one far particle: exact or named ValueError."""
    x = np.concatenate([np.linspace(0.0, width, 40), [1.0]])
    finite_exact_or_named(x, 0.1, degree)


def test_huge_cluster_plus_far_particle():
    """A huge tight cluster and one far particle: exact or named ValueError, never garbage."""
    x = np.concatenate([1e-6 * np.random.default_rng(0).random(69), [1.0]])
    finite_exact_or_named(x, 0.5, 10, [1.0])
    finite_exact_or_named(x, "auto", "auto", [1.0])


def test_tight_cluster_in_a_wide_window_is_widened():
    """3000 particles within ~1e-4 of one point of [-1000, -990] and the two ends, degree 3,
    h = 2% of the span: the neighbours fill ~1e-3 of the window, whose f''' then sits at its
    rounding floor (measured 4e-4 of the scale before widening); widened, it is exact."""
    rng = np.random.default_rng(3)
    u = np.concatenate([[0.0, 1.0], 0.34 + 1e-4 * rng.standard_normal(3000)])
    f = 2.0 - u + 0.5 * u**2 + 3.0 * u**3
    est = ThirdDerivativeEstimator(h=0.2, degree=3).fit(-1000.0 + 10.0 * u, f)
    out = est.predict(-1000.0 + 10.0 * u[2:40])
    np.testing.assert_allclose(out, 18.0 / 1000.0, rtol=1e-6)


def test_clustered_wide_windows_are_exact_on_cubics():
    """40 clustered particles, degrees 4 and 6, h = half the span (the moment path's wide
    windows, rcond down to ~1e-9): cubic f''' to 1e-4.  Before the direct-path fallback of
    low-rcond moment fits, 15 of these 80 fits were off by more than 1e-6, up to 0.22."""
    worst, fitted = 0.0, 0
    for seed in range(40):
        u = np.sort(layout("clusters", 40, np.random.default_rng(seed)))
        f = 2.0 - u + 0.5 * u**2 + 3.0 * u**3
        for degree in (4, 6):
            try:
                out = ThirdDerivativeEstimator(h=0.5, degree=degree).fit(u, f).predict(u)
            except ValueError as exc:
                assert re.search(r"singular|too few", str(exc)), str(exc)
                continue
            worst, fitted = max(worst, float(np.max(np.abs(out / 18.0 - 1.0)))), fitted + 1
    assert fitted >= 40, f"only {fitted} of 80 fits returned: worst={worst} says little"
    assert worst <= 1e-4, worst


if __name__ == "__main__":
    r = hostile_run()
    print(f"crashes {len(r['crashes'])}, non-finite {r['nonfinite']}, returned {r['returned']}, "
          f"cubic-exact {r['exact']} ({r['exact'] / max(r['returned'], 1):.1%})")  # fmt: skip
    for c in r["crashes"][:10]:
        print("crash", c)
    for c in sorted(r["inexact"], key=lambda c: -c[-2])[:15]:
        print("inexact", c)


# ------------------------------------------------ messages and noise diagnosis
@pytest.mark.parametrize(
    "x, degree",
    [
        (np.linspace(0.0, 1.0, 7), 3),
        (np.concatenate([1e-6 * np.random.default_rng(0).random(69), [1.0]]), "auto"),
    ],
)
def test_auto_h_error_message_is_consistent(x, degree):
    """h='auto' either fits (exact on the cubic) or names the real problem."""
    try:
        est = ThirdDerivativeEstimator(degree=degree).fit(x, x**3)
        np.testing.assert_allclose(est.predict(x[-3:]), 6.0, rtol=1e-6)
    except ValueError as exc:
        assert re.search(r"singular|clustered|too few", str(exc)), str(exc)


def test_exact_cubic_on_few_points_is_not_noisy():
    """Exact data are diagnosed as noise-free, whatever n."""
    x = np.linspace(0.0, 1.0, 8)
    assert ThirdDerivativeEstimator(h=0.5, degree=4).fit(x, x**3).noise_std_ == 0.0
