"""Reliability round 3 (issue 28): small and odd inputs get an honest outcome."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from helpers import load_script
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from sph3learn import ThirdDerivativeEstimator, fields
from sph3learn.exceptions import Sph3learnWarning


@pytest.mark.parametrize("n", [4, 5, 6, 10, 13])
def test_intervals_of_a_few_points_hold_the_truth_everywhere(n: int) -> None:
    """Too few distinct x for degree p + 2: the band compares p with p - 2, wide, never wrong."""
    for seed in range(3):
        x = np.sort(np.random.default_rng([n, seed]).uniform(0.0, 1.0, n))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", Sph3learnWarning)  # the few-points warning
            est = ThirdDerivativeEstimator().fit(x, np.exp(x))
        q = np.linspace(x[0], x[-1], 200)
        lo, hi = est.predict_interval(q)
        truth = np.exp(q)
        assert np.all((lo <= truth) & (truth <= hi))
        np.testing.assert_allclose((lo + hi) / 2, est.predict(q), rtol=1e-12)
        if n <= 5:  # degree p - 2 < 3 says nothing: the band holds zero
            assert np.all(lo <= 0.0)


def test_a_few_noisy_points_get_a_band_that_widens_with_the_disagreement() -> None:
    rng = np.random.default_rng(4)
    x = np.sort(rng.uniform(0.0, 1.0, 9))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", Sph3learnWarning)
        est = ThirdDerivativeEstimator().fit(x, np.exp(x) + rng.normal(0, 1e-3, 9))
    lo, hi = est.predict_interval(x)
    error = np.abs(est.predict(x) - np.exp(x))
    assert np.all(np.isfinite(lo) & np.isfinite(hi))
    assert np.all(hi - lo >= 2 * error)  # the band holds the truth


@pytest.mark.parametrize(
    "name, points",
    [
        ("circle", lambda t: np.column_stack([np.cos(t), np.sin(t)])),
        ("line", lambda t: np.column_stack([t, 2 * t + 1])),
        ("cubic curve", lambda t: np.column_stack([t, t**3])),
        ("curve on a sphere", lambda t: np.column_stack([np.cos(t) * np.sin(3 * t),
                                               np.sin(t) * np.sin(3 * t), np.cos(3 * t)])),
        ("curve in a tilted plane", lambda t: np.column_stack([t, np.sin(7 * t),
                                                              t + np.sin(7 * t)])),
    ],
)  # fmt: skip
def test_particles_on_a_curve_or_surface_are_refused_at_fit(name: str, points) -> None:
    t = np.random.default_rng(0).uniform(0.0, 2 * np.pi, 500)
    X = points(t)
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)  # and no NumPy warning leaks
        with pytest.raises(ValueError, match="cannot be identified at any degree"):
            ThirdDerivativeEstimator().fit(X, X[:, 0] ** 3)
        with pytest.raises(ValueError, match="cannot be identified at any degree"):
            ThirdDerivativeEstimator(h=0.5, degree=4).fit(X, X[:, 0] ** 3)


def test_an_annulus_and_a_flat_set_are_told_apart() -> None:
    rng = np.random.default_rng(0)
    t = rng.uniform(0.0, 2 * np.pi, 800)
    r = rng.uniform(0.5, 1.0, 800)
    X = np.column_stack([r * np.cos(t), r * np.sin(t)])
    est = ThirdDerivativeEstimator().fit(X, X[:, 0] ** 3 + X[:, 1])
    np.testing.assert_allclose(est.predict(X[:20]), 6.0, rtol=1e-6)
    flat = np.column_stack([rng.uniform(size=300), rng.uniform(size=300), np.zeros(300)])
    with pytest.raises(ValueError, match="all have the same coordinate 2"):
        ThirdDerivativeEstimator().fit(flat, flat[:, 0] ** 3)


@pytest.mark.parametrize("axis", [1.0, True, "1"])
def test_fields_axis_must_be_an_integer(axis: object) -> None:
    with pytest.raises(ValueError, match="axis must be an integer, got"):
        fields.derivative(np.zeros((20, 20)), axis=axis)  # type: ignore[arg-type]


def test_cli_strips_blanks_around_header_names(tmp_path, capsys) -> None:
    from sph3learn.cli import main

    x = np.linspace(0.0, 1.0, 60)
    src = tmp_path / "spaced.csv"
    src.write_text("t, f\n" + "".join(f"{a!r}, {a**3!r}\n" for a in x.tolist()))
    assert main([str(src), "--x", "t", "--y", "f", "-q"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0] == "t,f,f_d3"
    np.testing.assert_allclose([float(r.split(",")[-1]) for r in out[1:]], 6.0, rtol=1e-8)


def test_cli_refuses_level_without_std(tmp_path, capsys) -> None:
    from sph3learn.cli import main

    src = tmp_path / "a.csv"
    src.write_text("t,f\n" + "".join(f"{a!r},{a**3!r}\n" for a in np.linspace(0, 1, 30).tolist()))
    assert main([str(src), "--x", "t", "--level", "0.9", "-q"]) != 0
    assert "--level 0.9 sets the confidence level of --std's interval" in capsys.readouterr().err


@pytest.mark.parametrize(
    "f, f3",
    [
        (np.exp, np.exp),
        (lambda x: np.sin(3 * x) + x, lambda x: -27 * np.cos(3 * x)),
        (lambda x: 1 / (1 + x), lambda x: -6 / (1 + x) ** 4),
    ],
    ids=["exp", "sin3x+x", "1/(1+x)"],
)
@pytest.mark.parametrize("n", [300, 2000])
def test_exact_data_bands_hold_the_truth_at_95_percent_of_points(f, f3, n: int) -> None:
    """The exact-data bound never falls below twice the fit's measured error: where
    theta_p and theta_{p+2} cross, their gap alone (it missed 5-18%) says nothing."""
    x = np.sort(np.random.default_rng([n, 1]).uniform(0.0, 1.0, n))
    est = ThirdDerivativeEstimator().fit(x, f(x))
    lo, hi = est.predict_interval(x)
    truth = f3(x)
    assert np.mean((lo <= truth) & (truth <= hi)) >= 0.95
    assert np.median(hi - lo) < 1e-7 * np.mean(np.abs(truth))  # still a tight bound


def test_cspm_weights_with_a_blended_derivative_fit_in_bounded_memory() -> None:
    """CSPM's weights() applies its f', f'' fit to the identity: every part of that fit
    (a blend of the interior's and the ends' on exact data) reads it, in chunks whose
    columns count (a 25 GB array once killed the test run)."""
    import tracemalloc

    x = np.sort(np.random.default_rng(0).uniform(0.0, 1.0, 3000))
    f = np.column_stack([np.sin(7 * x), np.ones_like(x)])
    est = ThirdDerivativeEstimator(scheme="cspm", h=0.3).fit(x, f)
    queries = x[[100, 2000]][:, None]
    tracemalloc.start()
    try:
        W = est.model_.weights(queries)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak < 300e6
    np.testing.assert_allclose(W.apply(f), est.predict(queries), rtol=0, atol=1e-9)


def _small_odd_module():
    return load_script("benchmarks/small_odd.py")


@pytest.mark.parametrize(
    "seed",
    [99, 110, 113, 121, 126, 177, 203, 226, 232, 254, 313, 364, 445, 462, 467,
     1058946354, 405673328],
)  # fmt: skip
def test_small_noisy_and_heavy_tailed_sets_are_never_confidently_wrong(seed: int) -> None:
    """The generated inputs of benchmarks/small_odd.py that were confidently wrong (error
    over 20% of the mean |f'''|, the 95% band holding the truth at under 80% of the points,
    no warning but the ends'): few noisy points, a grid plus 3 random points, Student-t(2)
    noise under 128 points, a gap; and three fits whose h reached half the span (a global
    quartic: seed 226, noisy exp with x scaled by 1e6; two of 400 random seeds, x rounded
    to 3 decimals and Student-t(2) noise), whose bias-corrected band missed 23-45% of the
    points: there the band holds predict's estimate as well."""
    module = _small_odd_module()
    assert module.run_case(module.make_case(seed))["outcome"] != "confidently wrong"


def test_cli_reads_thousands_separators_when_told(tmp_path, capsys) -> None:
    from sph3learn.cli import main

    x = np.arange(60) * 10.0
    src = tmp_path / "big.csv"
    src.write_text("t;f\n" + "".join(f"{a:,.1f};{a**3:,.3f}\n" for a in x.tolist()))
    assert main([str(src), "--x", "t", "-q"]) != 0
    assert "(a thousands separator? pass --thousands with it)" in capsys.readouterr().err
    assert main([str(src), "--x", "t", "--thousands", ",", "-q"]) == 0
    rows = capsys.readouterr().out.splitlines()[1:]
    np.testing.assert_allclose([float(r.split(";")[-1]) for r in rows], 6.0, rtol=1e-6)
    assert main([str(src), "--x", "t", "--thousands", ";", "-q"]) != 0
    assert "must be one character, neither the decimal mark" in capsys.readouterr().err


@settings(
    max_examples=40, deadline=None, derandomize=True,
    suppress_health_check=[HealthCheck.too_slow],
)  # fmt: skip
@given(st.integers(0, 2**31 - 1))
def test_generated_small_and_odd_inputs_get_an_honest_outcome(seed: int) -> None:
    """Property test over benchmarks/small_odd.py's generator (the seed picks the kind,
    function, noise and data): a clear refusal, a warning, or a band that holds the truth;
    never a crash, a leaked NumPy/SciPy warning, a non-finite value or a confident error."""
    module = _small_odd_module()
    out = module.run_case(module.make_case(seed))
    assert out["outcome"] in ("ok", "warned", "refused"), (seed, out)


def test_a_user_h_beyond_the_span_warns_of_one_global_polynomial_on_every_face() -> None:
    """Issue 28: h = 100 on [0, 1] and h = "1000D" on a 10-hour record."""
    import pandas as pd

    from sph3learn import third_derivative

    x = np.linspace(0.0, 1.0, 50)
    with pytest.warns(Sph3learnWarning, match=r"h=100 reaches across .* one global polynomial"):
        ThirdDerivativeEstimator(h=100).fit(x, x**3)
    record = pd.Series(
        np.linspace(0, 1, 61) ** 3, index=pd.date_range("2026-01-01", periods=61, freq="10min")
    )
    with pytest.warns(Sph3learnWarning, match=r"one global polynomial"):
        third_derivative(record, h="1000D", degree=4)
    lines = np.tile(x**3, (3, 1))
    with pytest.warns(Sph3learnWarning, match=r"one global polynomial"):
        fields.derivative(lines, axis=1, x=x, h=100, degree=4)
    with warnings.catch_warnings():
        warnings.simplefilter("error", Sph3learnWarning)
        quiet = fields.derivative(lines, axis=1, x=x, h=100, degree=4, quiet=True, return_std=True)
    assert any("one global polynomial" in w for w in quiet.model.report()["warnings"])


@settings(
    max_examples=25, deadline=None, derandomize=True,
    suppress_health_check=[HealthCheck.too_slow],
)  # fmt: skip
@given(st.integers(0, 2**31 - 1))
def test_groupby_with_odd_groups_is_refused_by_name_or_finite(seed: int) -> None:
    """Property test: a groupby of 1-5 groups of odd sizes (2-60 rows), with duplicated
    x, constant or noisy samples: a ValueError that names the group, or finite values at
    every row and no leaked NumPy/SciPy warning."""
    import pandas as pd

    from sph3learn import third_derivative

    rng = np.random.default_rng(seed)
    parts = []
    for g in range(int(rng.integers(1, 6))):
        n = int(rng.integers(2, 61))
        t = np.sort(rng.uniform(0.0, 1.0, n))
        if rng.random() < 0.3:
            t[1::3] = t[::3][: len(t[1::3])]  # duplicated positions
        kind = rng.integers(3)
        y = [np.exp(t), np.full(n, 2.0), np.sin(3 * t) + 1e-2 * rng.normal(size=n)][kind]
        parts.append(pd.DataFrame({"g": f"grp{g}", "t": t, "y": y}))
    df = pd.concat(parts, ignore_index=True).sample(frac=1.0, random_state=seed % 1000)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            out = third_derivative(df.groupby("g")["y"], x="t")
        except ValueError as exc:
            assert "group 'grp" in str(exc), str(exc)
            return
    assert not [w for w in caught if issubclass(w.category, RuntimeWarning)], seed
    assert len(out) == len(df) and np.all(np.isfinite(out.to_numpy())), seed
