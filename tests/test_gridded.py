"""Schemes 1 and 2 (eqs. 12-13): exactness, convergence, missing nodes."""

import numpy as np
import pytest
from helpers import slope

from sph3learn import ThirdDerivativeEstimator
from sph3learn.particles import ParticleSet
from sph3learn.schemes import gridded

CUBIC = (lambda x: 0.3 - 1.2 * x + 0.7 * x**2 + 2.5 * x**3, 15.0)


@pytest.mark.parametrize("scheme", ["trapezoid", "simpson"])
def test_exact_on_cubics_on_a_grid(scheme):
    f, f3 = CUBIC
    x = np.linspace(-1.0, 2.0, 121)
    est = ThirdDerivativeEstimator(scheme=scheme).fit(x, f(x))
    interior = x[8:-8]
    np.testing.assert_allclose(est.predict(interior), f3, rtol=1e-9)


@pytest.mark.parametrize("scheme", ["trapezoid", "simpson"])
def test_exact_on_cubics_on_scattered_particles_holding_the_nodes(scheme, rng):
    # random queries, with the stencil nodes added as particles: the general
    # (searchsorted) node lookup
    f, f3 = CUBIC
    h = 0.08
    q = rng.uniform(0.2, 0.8, 30)
    offsets = np.array([o for o, _ in gridded.STENCILS[scheme]])
    x = np.concatenate([q, (q[:, None] + h * offsets).ravel(), rng.uniform(0, 1, 50)])
    est = ThirdDerivativeEstimator(scheme=scheme, h=h).fit(x, f(x))
    assert est.particles_.grid is None
    np.testing.assert_allclose(est.predict(q), f3, rtol=1e-9)


@pytest.mark.parametrize("scheme", ["trapezoid", "simpson"])
@pytest.mark.parametrize("name", ["exp", "sin"])
def test_second_order_convergence(scheme, name):
    f, f3 = {"exp": (np.exp, np.exp), "sin": (np.sin, lambda x: -np.cos(x))}[name]
    ns, errs = [], []
    for n in (41, 81, 161, 321):
        x = np.linspace(0, 1, n)
        est = ThirdDerivativeEstimator(scheme=scheme).fit(x, f(x))
        q = x[(x >= 0.25) & (x <= 0.75)]
        ns.append(n)
        errs.append(np.abs(est.predict(q) - f3(q)).max())
    assert slope(ns, errs) == pytest.approx(2.0, abs=0.2)


def test_leading_error_constants_match_errata():
    # trapezoid: (h^2/16) f^(5); Simpson: (h^2/24) f^(5)
    x = np.linspace(0, 1, 201)
    dx = x[1] - x[0]
    q = np.array([0.5])
    for scheme, h, c in (("trapezoid", 2 * dx, 1 / 16), ("simpson", 4 * dx, 1 / 24)):
        est = ThirdDerivativeEstimator(scheme=scheme).fit(x, np.exp(x))
        err = est.predict(q)[0] - np.exp(0.5)
        assert err / (h**2 * np.exp(0.5)) == pytest.approx(c, rel=1e-2)


def test_missing_nodes_raise_and_name_them():
    x = np.linspace(0, 1, 51)
    est = ThirdDerivativeEstimator(scheme="trapezoid").fit(x, np.sin(x))
    with pytest.raises(ValueError, match=r"query 0 \(x=0\.01.*x-1h=-0\.03.*x-0\.5h=-0\.01.*cspm"):
        est.predict([0.01, 0.5])
    with pytest.raises(ValueError, match="not fitted particles"):
        ThirdDerivativeEstimator(scheme="simpson", h=0.05).fit(x, np.sin(x)).predict([0.5])


def test_boundary_corrected_fills_the_ends():
    x = np.linspace(0, 1, 51)
    est = ThirdDerivativeEstimator(scheme="trapezoid", boundary="corrected").fit(x, np.exp(x))
    pred = est.predict(x)
    assert np.all(np.isfinite(pred))
    assert np.abs(pred[:2] - np.exp(x[:2])).max() < 1e-6
    # interior keeps the paper's stencil exactly
    inner = (np.exp(x[4:]) - 2 * np.exp(x[3:-1]) + 2 * np.exp(x[1:-3]) - np.exp(x[:-4])) / (
        2 * 0.02**3
    )
    np.testing.assert_allclose(pred[2:-2], inner, rtol=1e-9)


def test_uniform_grid_detection():
    assert ParticleSet(
        np.linspace(3, 4, 11)[:, None], np.zeros((11, 1))
    ).grid.step == pytest.approx(0.1)
    jitter = np.linspace(0, 1, 11)
    jitter[3] += 1e-6
    assert ParticleSet(jitter[:, None], np.zeros((11, 1))).grid is None


def test_fast_slicing_path_equals_gather_path():
    x = np.linspace(0, 2, 401)
    f = np.cos(3 * x)
    est = ThirdDerivativeEstimator(scheme="simpson").fit(x, f)
    q = x[10:-10]
    fast = est.predict(q)
    gathered = est.predict(q[::-1])[::-1]  # not consecutive: the gather path
    np.testing.assert_allclose(fast, gathered, rtol=1e-13, atol=1e-9)


def test_a_uniform_grid_skips_the_gap_pass_with_the_same_result():
    """model._gaps: on a uniform grid (ParticleSet.grid) no spacing can be a wide gap, so the
    pass over the spacings is skipped; it equals wide_gaps wherever it applies."""
    from sph3learn.local.gaps import wide_gaps
    from sph3learn.particles import ParticleSet
    from sph3learn.schemes.model import _gaps

    for x in (np.linspace(0.0, 1.0, 1001), 1e6 + np.arange(5000) * 1e-3,
              np.linspace(-3.0, 7.0, 17)):  # fmt: skip
        p = ParticleSet(x[:, None], np.sin(x))
        assert p.grid is not None
        assert _gaps(p).tolist() == wide_gaps(p.x1).tolist() == []
    holed = np.r_[np.linspace(0.0, 1.0, 200), np.linspace(100.0, 101.0, 200)]
    p = ParticleSet(holed[:, None], np.sin(holed))
    assert p.grid is None and _gaps(p).tolist() == wide_gaps(p.x1).tolist() == [199]
