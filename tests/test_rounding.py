"""Rounded data (issue 13's hostile review: x written with 6 decimals, float32 x).

``x = round(linspace(0, 1, 5000), 6)`` with ``f = exp`` at the unrounded positions
gave a relative MAE of 214 with no warning; the rounding of x is a structured
error in f of size ``|f'| q / sqrt(12)`` that a third derivative amplifies.
"""

import warnings

import numpy as np
import pytest
from auto_cases import CASES

from sph3learn import ThirdDerivativeEstimator
from sph3learn.exceptions import Sph3learnWarning
from sph3learn.selection.noise import NoiseProfile
from sph3learn.selection.rounding import (
    apply_position_floor,
    lattice_quantum,
    position_noise,
    position_quantum,
    restore_positions,
)


def _rel(est, truth):
    return float(np.mean(np.abs(est - truth)) / np.mean(np.abs(truth)))


def test_quantum_of_decimals_float32_and_designs():
    t = np.linspace(0.0, 1.0, 5000)
    assert position_quantum(np.round(t, 6))[0] == pytest.approx(1e-6)
    rng = np.random.default_rng(0)
    scattered = np.sort(rng.uniform(0.0, 1.0, 2000))
    assert position_quantum(np.round(scattered, 7))[0] == pytest.approx(1e-7)
    single = np.sort(rng.uniform(1.0, 2.0, 2000).astype(np.float32)).astype(np.float64)
    q = position_quantum(single)
    assert q is not None and np.all(q == np.spacing(np.float32(1.5)))  # float32 ulp on [1, 2)
    assert position_quantum(t) is None  # a uniform grid is a design
    assert position_quantum(scattered) is None  # full precision
    assert position_quantum(np.array([0.0, 1, 2, 4, 5, 7, 8, 9])) is None  # integer days


def test_restore_recovers_a_rounded_linspace_and_refuses_a_random_design():
    t = np.linspace(0.0, 1.0, 5000)
    x = np.round(t, 6)
    restored = restore_positions(x, position_quantum(x))
    assert np.abs(x - t).max() > 4e-7  # the rounding (up to 5e-7)
    assert np.abs(restored - t).max() < 5e-8  # measured 1.1e-8: a smooth (linear) offset only
    rng = np.random.default_rng(1)
    y = np.round(np.sort(rng.uniform(0.0, 1.0, 800)), 6)
    assert restore_positions(y, position_quantum(y)) is None


def test_floor_is_the_slope_times_the_quantum_and_raises_sigma_only_where_it_dominates():
    x = np.sort(np.random.default_rng(2).uniform(0.0, 1.0, 400))
    x = np.unique(np.round(x, 5))
    f = np.column_stack([3.0 * x, 3.0 * x])
    q = position_quantum(x)
    rows = np.arange(0, len(x), 10)
    np.testing.assert_allclose(position_noise(x, f, q, rows), 3.0 * 1e-5 / np.sqrt(12), rtol=1e-6)
    knots = x[rows]
    floor = 3.0 * 1e-5 / np.sqrt(12)
    sigma = np.column_stack([np.full(len(rows), 0.1 * floor), np.full(len(rows), 10 * floor)])
    noise, prof, ratio = apply_position_floor(x, f, sigma[0].copy(), NoiseProfile(knots, sigma))
    np.testing.assert_allclose(ratio, [10.0, 0.1], rtol=1e-6)
    np.testing.assert_allclose(prof.sigma[:, 0], floor, rtol=1e-6)  # raised to the floor
    np.testing.assert_array_equal(prof.sigma[:, 1], sigma[:, 1])  # noise dominates: kept
    assert noise[0] == pytest.approx(floor) and noise[1] == sigma[0, 1]


def test_rounded_x_reproducer_is_accurate_and_says_why():
    case = CASES["rounded_x"]()
    with pytest.warns(Sph3learnWarning, match="regular design rounded to 1e-06"):
        est = ThirdDerivativeEstimator().fit(case.x, case.f)
    assert _rel(est.predict(case.x), case.truth) < 1e-6  # measured 6.9e-8 (was 214)
    assert est.noise_std_ == 0.0  # exact at the restored design


def test_samples_computed_at_the_rounded_x_are_left_alone():
    x = np.round(np.linspace(0.0, 1.0, 5000), 6)
    with warnings.catch_warnings():
        warnings.simplefilter("error", Sph3learnWarning)  # exact as given: no warning
        est = ThirdDerivativeEstimator().fit(x, np.exp(x))
    assert _rel(est.predict(x), np.exp(x)) < 1e-7


def test_lattice_quantum_of_samples():
    assert lattice_quantum(np.array([3.0, 0.0, 12.0])).tolist() == [1.0, 1.0, 1.0]  # counts
    f32 = np.array([0.1, 0.7, 1.3], dtype=np.float32).astype(np.float64)
    np.testing.assert_array_equal(lattice_quantum(f32), np.spacing(np.float32([0.1, 0.7, 1.3])))
    assert lattice_quantum(np.sqrt(np.arange(2.0, 9.0))) is None
    assert lattice_quantum(np.zeros(4)) is None


def test_float32_samples_on_a_uniform_grid_keep_their_rounding_as_noise():
    # the noisy study's worst interior case (issue 13): x^3 + 0.01 sin 20x computed in
    # float32 on a 1e4-point grid; the rounding pattern is not white there, the pilots
    # read 2.4e-9 and the choice was 57x the best fixed setting (now about 1.2x)
    x = np.linspace(0.0, 1.0, 10_000)
    f = (x**3 + 0.01 * np.sin(20 * x)).astype(np.float32).astype(np.float64)
    inner = (x >= 0.05) & (x <= 0.95)
    truth = 6.0 - 80.0 * np.cos(20 * x[inner])
    scale = np.mean(np.abs(6.0 - 80.0 * np.cos(20 * np.linspace(0.05, 0.95, 20001))))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", Sph3learnWarning)
        est = ThirdDerivativeEstimator().fit(x, f)
    value, std = est.predict(x[inner], return_std=True)
    assert np.mean(np.abs(value - truth)) / scale < 1.5e-5  # measured 5.7e-6 (was 2.7e-4)
    assert np.mean(np.abs(value - truth) <= 1.96 * std) > 0.9  # measured 0.96
