"""The noisy 1-D (h, degree) rule: Lepskii, undersmoothed by degree."""

import numpy as np

from sph3learn import ThirdDerivativeEstimator
from sph3learn.local.window1d import corrected_1d


def _sin(n=1000, rel=1e-3, seed=1):
    rng = np.random.default_rng(seed)
    x = np.linspace(0, 1, n)
    f = np.sin(2 * np.pi * x)
    sigma = rel * np.std(f)
    return x, (f + sigma * rng.normal(size=n))[:, None], np.array([sigma])


def test_wide_window_coverage_is_one_noise_draw():
    # Why "every case's +-2 std coverage in [0.80, 0.995]" cannot be met: even
    # with the true sigma and a (nearly) unbiased fit, on a wide window the error
    # over all query points is one low-dimensional noise draw, so one case's
    # coverage is often 1.0 or far below 0.8.  Measured (exp, n = 1000,
    # sigma = 1e-3 mean|f|, 200 draws): degree 4 at h = 0.5 (the study's best
    # setting) P(cov > 0.995) = 0.46, P(in range) = 0.40, mean 0.90; degree 6
    # at h = 0.1: P(in range) = 0.70, mean 0.95.
    rng = np.random.default_rng(7)
    x = np.linspace(0, 1, 1000)
    sig = 1e-3 * np.mean(np.exp(np.linspace(0, 1, 10001)))
    q = x[(x >= 0.05) & (x <= 0.95)]
    fractions = {}
    for h, p in ((0.5, 4), (0.1, 6)):
        noise = rng.standard_normal((1000, 200)) * sig
        r = corrected_1d(x, np.exp(x)[:, None] + noise, q, h, p)
        err = r.values[:, 0, :] - np.exp(q)[:, None]
        cov = np.mean(np.abs(err) <= 2 * sig * r.weight_norm[:, 0, None], axis=0)
        fractions[h] = np.mean((cov >= 0.8) & (cov <= 0.995))
        assert 0.85 <= cov.mean() <= 0.97
    assert fractions[0.5] < 0.55  # wide: most single cases fall outside the range
    assert fractions[0.1] > 0.6  # narrower: more independent windows, closer to nominal


def test_study_worst_case_is_one_unlucky_draw():
    # The study's worst auto/best ratio (14.8: exp, uniform x, n = 1000,
    # sigma = 1e-3 mean|f|, its one fixed seed) is not typical of that case: on
    # other noise draws the default rule takes (h, degree) = (0.5, 4), the best
    # fixed setting.  Measured over 12 draws against the study's full scan:
    # ratio median 1.00, max 1.85.  Here 8 draws, a coarser scan.
    n = 1000
    x = np.linspace(0, 1, n)
    sig = 1e-3 * np.mean(np.exp(np.linspace(0, 1, 10001)))
    q = x[(x >= 0.05) & (x <= 0.95)]
    ratios = []
    for seed in range(8):
        y = np.exp(x) + sig * np.random.default_rng(100 + seed).standard_normal(n)
        est = ThirdDerivativeEstimator().fit(x, y)
        auto = np.mean(np.abs(est.predict(q) - np.exp(q)))
        scan = [
            np.mean(np.abs(corrected_1d(x, y[:, None], q, h, p).values[:, 0, 0] - np.exp(q)))
            for h in np.geomspace(0.1, 0.5, 6)
            for p in (4, 6)
        ]
        ratios.append(auto / min(scan))
    assert np.median(ratios) <= 1.2
    assert max(ratios) <= 2.5
