"""Moment conditions of every kernel, by quadrature (section 2, errata)."""

import numpy as np
import pytest
from scipy.special import erf

from sph3learn.kernels import KERNELS, WINDOWS, kernel_moment, psi, window_weight

H = 0.37


@pytest.mark.parametrize("h", [0.1, 0.37, 2.0])
def test_psi_moments_match_errata(h):
    moments = [kernel_moment(KERNELS["psi"], i, h) for i in range(6)]
    np.testing.assert_allclose(moments, [0, 0, 0, 6, 0, 5 * h**2], atol=1e-12 / h**4)


def test_psi_is_the_odd_errata_form():
    h = 1.0
    r = np.array([-1.0, -0.75, -0.5, -0.25, 0.0, 0.25, 0.5, 0.75, 1.0, 1.01, -1.01])
    np.testing.assert_array_equal(psi(r, h), [16, 16, 16, -48, -48, 48, 48, -16, -16, 0, 0])
    assert psi(0.75, h) == -16.0  # the paper's last display prints +16 here: a typo


# kernel: expected moments M0..M2 (None = not constrained)
EXPECTED = {
    "delta": [1.0, 0.0, H**2 / 3],
    "delta1": [0.0, 1.0, 0.0],
    "delta2": [0.0, 0.0, 2.0],
    "cubic_spline": [1.0, 0.0, H**2 / 3],
    "cubic_spline_d1": [0.0, 1.0, 0.0],
    "cubic_spline_d2": [0.0, 0.0, 2.0],
    "gaussian": [erf(2.0), 0.0, None],
    "gaussian_d1": [0.0, None, 0.0],
}


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_kernel_moments(name):
    for i, want in enumerate(EXPECTED[name]):
        if want is not None:
            assert kernel_moment(KERNELS[name], i, H) == pytest.approx(want, abs=1e-12)


def test_gaussian_derivative_moments_are_the_truncated_values():
    # d/dr of the truncated Gaussian: M1 = erf(2) - (4/sqrt(pi)) e^{-4}, the boundary term
    m1 = kernel_moment(KERNELS["gaussian_d1"], 1, H)
    assert m1 == pytest.approx(erf(2.0) - 4.0 / np.sqrt(np.pi) * np.exp(-4.0), rel=1e-12)


@pytest.mark.parametrize("name", sorted(KERNELS))
def test_support_radius(name):
    k = KERNELS[name]
    outside = np.array([-1.0001, 1.0001, 3.0]) * k.support * H
    np.testing.assert_array_equal(k(outside, H), 0.0)
    inside = np.linspace(-0.99, 0.99, 7) * k.support * H
    assert np.any(k(inside, H) != 0.0)


def test_kernels_reject_bad_h():
    with pytest.raises(ValueError, match="smoothing length h must be a positive"):
        psi([0.1], 0.0)
    with pytest.raises(ValueError, match="smoothing length h must be a positive"):
        KERNELS["cubic_spline"]([0.1], np.nan)


def test_windows_are_nonnegative_and_compact():
    q = np.linspace(0, 1.5, 31)
    for name in WINDOWS:
        w = window_weight(q, name)
        assert np.all(w >= 0) and np.all(w[q > 1] == 0) and w[0] > 0
    with pytest.raises(ValueError, match="unknown window"):
        window_weight(q, "bogus")
