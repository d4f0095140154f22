"""The rejected estimated-MSE rule (research): ``python -m pytest benchmarks/research``."""

import numpy as np
import pytest
from mse_rule import select_bandwidth_mse

from sph3learn.local.window1d import corrected_1d


def _sin(n=1000, rel=1e-3, seed=1):
    rng = np.random.default_rng(seed)
    x = np.linspace(0, 1, n)
    f = np.sin(2 * np.pi * x)
    sigma = rel * np.std(f)
    return x, (f + sigma * rng.normal(size=n))[:, None], np.array([sigma])


def test_mse_rule_on_sin_is_near_the_best_fixed_setting():
    # measured: h = 0.29, degree 8, rel. MAE 5.4e-3 (the default Lepskii rule: 5.4e-3 too)
    x, y, s = _sin()
    choice = select_bandwidth_mse(x, y, s)
    assert choice.degree in (4, 6, 8) and 0.1 < choice.h <= 0.5
    inner = (x >= 0.05) & (x <= 0.95)
    est = corrected_1d(x, y, x[inner], choice.h, choice.degree).values[:, 0, 0]
    f3 = -((2 * np.pi) ** 3) * np.cos(2 * np.pi * x[inner])
    assert np.mean(np.abs(est - f3)) / np.mean(np.abs(f3)) < 1e-2
    # the estimated error is of the size of the real one (within 3x)
    rmse = np.sqrt(np.mean((est - f3) ** 2))
    assert rmse / 3 < choice.expected_error < 3 * rmse


def test_mse_rule_takes_the_widest_window_when_degree_4_is_unbiased():
    # f''' of a quartic is exact at degree 4: no bias, so the widest window wins
    rng = np.random.default_rng(3)
    x = np.linspace(0, 1, 500)
    y = (x**4 - x**3 + 1e-3 * rng.normal(size=500))[:, None]
    choice = select_bandwidth_mse(x, y, np.array([1e-3]), degrees=(4,))
    assert choice is not None and choice.degree == 4 and choice.h == pytest.approx(0.5)


def test_mse_rule_needs_its_reference_degree():
    x = np.linspace(0, 1, 12)
    assert select_bandwidth_mse(x, np.sin(x)[:, None], np.array([1e-3]), degrees=(8,)) is None
