"""Scheme 3 (eqs. 15-17): exactness with exact lower derivatives, volumes, estimates."""

import numpy as np
import pytest

from sph3learn import ThirdDerivativeEstimator
from sph3learn.kernels import KERNELS
from sph3learn.particles import ParticleSet
from sph3learn.schemes.cspm import cspm_derivative


def cubic(x):
    return 1.0 + 2.0 * x - 3.0 * x**2 + 4.0 * x**3, 2.0 - 6.0 * x + 12.0 * x**2, -6.0 + 24.0 * x


@pytest.mark.parametrize("derivative_kernel", ["corrected", "cubic_spline"])
def test_exact_on_cubics_with_supplied_derivatives(rng, derivative_kernel):
    x = np.sort(rng.uniform(0, 1, 80))
    f, df, d2f = cubic(x)
    est = ThirdDerivativeEstimator(scheme="cspm", h=0.1, derivative_kernel=derivative_kernel)
    est.fit(x, f, df=df, d2f=d2f)
    np.testing.assert_allclose(est.predict(x), 24.0, rtol=1e-9)


def test_exact_on_cubics_with_corrected_estimates(rng):
    x = np.sort(rng.uniform(0, 1, 80))
    f, _, _ = cubic(x)
    est = ThirdDerivativeEstimator(scheme="cspm", h=0.1).fit(x, f)
    np.testing.assert_allclose(est.predict(x), 24.0, rtol=1e-8)


def test_supplied_derivatives_are_used_as_given(rng):
    x = np.sort(rng.uniform(0, 1, 60))
    f, df, d2f = cubic(x)
    a = ThirdDerivativeEstimator(scheme="cspm", h=0.1).fit(x, f, df=df, d2f=d2f).predict(x[5:8])
    b = (
        ThirdDerivativeEstimator(scheme="cspm", h=0.1)
        .fit(x, f, df=df + 1.0, d2f=d2f)
        .predict(x[5:8])
    )
    assert np.all(np.abs(a - b) > 1e-6)  # a wrong df changes the answer: it is not re-estimated


@pytest.mark.parametrize("name", ["cubic_spline", "gaussian", "delta"])
def test_first_derivative_exact_on_lines_second_on_quadratics(rng, name):
    # CSPM of order k removes the Taylor terms below k, so it is exact for
    # polynomials of degree k (Chen et al. 1999), not beyond
    x = np.sort(rng.uniform(0, 1, 100))
    q = x[20:80]
    p = ParticleSet(x[:, None], np.zeros((100, 1)))
    k1, k2, h = (
        (KERNELS["delta1"], KERNELS["delta2"], 0.1)
        if name == "delta"
        else (KERNELS[name + "_d1"], KERNELS[name + "_d2"], 0.05)
    )
    line = (1 + 3 * x)[:, None]
    d1 = cspm_derivative(1, k1, h, x, line, p.volumes, q, [line[20:80]])
    np.testing.assert_allclose(d1[:, 0], 3.0, rtol=1e-10)
    quad = (1 + x - 2 * x**2)[:, None]
    d2 = cspm_derivative(2, k2, h, x, quad, p.volumes, q, [quad[20:80], (1 - 4 * q)[:, None]])
    np.testing.assert_allclose(d2[:, 0], -4.0, rtol=1e-10)


def test_voronoi_volumes_tile_the_range(rng):
    x = np.sort(rng.uniform(0, 1, 30))
    vol = ParticleSet(x[:, None], np.zeros((30, 1))).volumes
    assert vol.sum() == pytest.approx(x[-1] - x[0], rel=1e-14)
    assert vol[0] == pytest.approx((x[1] - x[0]) / 2)
    assert vol[5] == pytest.approx((x[6] - x[4]) / 2)


def test_vanishing_moment_is_reported():
    x = np.array([0.0, 1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match="discrete moment M3 vanishes"):
        ThirdDerivativeEstimator(scheme="cspm", h=0.5).fit(x, x**3, df=3 * x**2, d2f=6 * x).predict(
            [1.0]
        )


def test_paper_scale_of_scheme3_error():
    # Table 1's order of magnitude (2.4e-2) on a typical draw, exact f', f''
    maes = []
    for seed in range(20):
        x = np.sort(np.random.default_rng(seed).uniform(0, 1, 51))
        est = ThirdDerivativeEstimator(scheme="cspm", h=0.1).fit(
            x, np.exp(x), df=np.exp(x), d2f=np.exp(x)
        )
        maes.append(np.abs(est.predict(x) - np.exp(x)).mean())
    assert 5e-3 < np.median(maes) < 1e-1


def test_off_particle_queries_do_not_change_the_fitted_h(rng):
    # f, f', f'' at an off-particle query come from the corrected fit, which is
    # resolved lazily; it must not overwrite the CSPM h_ of psi
    x = np.sort(rng.uniform(0, 1, 80))
    f, df, d2f = cubic(x)
    est = ThirdDerivativeEstimator(scheme="cspm", h=0.1).fit(x, f, df=df, d2f=d2f)
    np.testing.assert_allclose(est.predict([0.5 * (x[40] + x[41])]), 24.0, rtol=1e-8)
    assert est.h_ == 0.1 and est.degree_ is None
    np.testing.assert_allclose(est.predict(x[10:20]), 24.0, rtol=1e-9)
