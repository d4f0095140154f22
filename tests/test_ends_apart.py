"""Exact data: the interior and the ends chosen apart (issue 26), and the engine's
conditioning floor that keeps a window of a few scattered particles from a silent error."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from sph3learn import ThirdDerivativeEstimator
from sph3learn.exceptions import Sph3learnWarning
from sph3learn.local.estimate import FitSettings
from sph3learn.local.window1d import corrected_1d
from sph3learn.selection.exact import DEGREES, select_bandwidth

SCALE = (2 * np.pi) ** 3


def test_the_ends_get_their_own_setting_and_the_interior_gains():
    x = np.sort(np.random.default_rng(0).uniform(0, 1, 1000))
    truth = -SCALE * np.cos(2 * np.pi * x)
    est = ThirdDerivativeEstimator().fit(x, np.sin(2 * np.pi * x))
    choice = est.bandwidth_
    assert choice.ends is not None and choice.ends.h < choice.h  # one-sided: narrower
    error = np.abs(est.predict(x) - truth) / SCALE
    inner = (x > 0.1) & (x < 0.9)
    # one setting for both, scored by the worst probe (the ends'): 7.7e-11 inside
    assert error[inner].max() < 6e-11  # measured 5.0e-11
    assert error[~inner].max() < 3e-9  # measured 2.1e-9, the ends' setting as before
    direct = select_bandwidth(x, np.sin(2 * np.pi * x)[:, None], DEGREES, rtol=1e-8, regions=True)
    assert (direct.h, direct.degree) == (choice.h, choice.degree)


def test_a_two_tone_record_near_its_sampling_limit_is_followed():
    # 256 points over 16 periods of sin x and 37 of the fast tone (7 samples per period):
    # the pilots read leaked signal as noise, and f''' was smoothed away (error 0.995)
    x = np.linspace(0, 32 * np.pi, 256)
    f = np.sin(x) + 0.5 * np.sin(2.3 * x + 1)
    truth = -np.cos(x) - 0.5 * 2.3**3 * np.cos(2.3 * x + 1)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # and no doubt warning: the fit resolves it
        est = ThirdDerivativeEstimator().fit(x, f)
    inner = slice(26, 230)
    error = np.mean(np.abs(est.predict(x) - truth)[inner]) / np.mean(np.abs(truth[inner]))
    assert est.noise_std_ == 0.0 and error < 5e-3  # measured 1.5e-3


def test_a_window_of_a_few_scattered_particles_is_widened():
    # |x - 0.5|^4.5 on 1600 i.i.d. points: at x = 0.103 a degree-10 window of half-width
    # 0.0041 holds 11 particles; its Gram matrix has rcond below 1e-6 and its f''' was
    # -11.37 for -9.84 (weight norm 1.8e14); below RCOND_MIN the engine widens it
    x = np.sort(np.random.default_rng(0).uniform(0, 1, 1600))
    f = np.abs(x - 0.5) ** 4.5
    q = np.array([0.10318288831478728])
    truth = -4.5 * 3.5 * 2.5 * np.abs(q - 0.5) ** 1.5
    r = corrected_1d(x, f[:, None], q, 0.0041191126404828415, FitSettings(10), (3,))
    assert r.reach[0] > 0.0041191126404828415  # widened
    assert abs(r.values[0, 0, 0] - truth[0]) < 1e-4 * abs(truth[0])


def test_x_rounded_to_float32_is_not_silent():
    # a grid stored in float32, y computed at the true x: the position errors are a
    # sawtooth (piecewise linear in the index), which no noise estimate sees; the fit is
    # off by up to 8.7x |f'''| at the wraps (mean 0.12), and its measured error says so
    x = np.linspace(0.0, 1.0, 1000)
    y = 2 * x**3 - x**2 + 0.5 * x
    rounded = x.astype(np.float32).astype(np.float64)
    with pytest.warns(Sph3learnWarning, match="pass x at full precision if it was rounded"):
        ThirdDerivativeEstimator().fit(rounded, y)


@pytest.mark.parametrize("layout", ["grid", "iid"])
def test_no_doubt_where_the_third_derivative_is_zero(layout):
    # f''' = 0: the estimates and their degree p + 2 disagreement are rounding (1e-11),
    # which a share of the mean |f'''| (itself rounding) must not read as doubt; before
    # the rounding bound and the range floor, every one of these warned
    x = (
        np.linspace(0, 1, 500)
        if layout == "grid"
        else np.sort(np.random.default_rng(0).uniform(0, 1, 500))
    )
    for y in (0 * x + 2, 3 * x + 1, x**2, x**2 + 1e6):
        with warnings.catch_warnings():
            warnings.simplefilter("error", Sph3learnWarning)
            ThirdDerivativeEstimator().fit(x, y)
