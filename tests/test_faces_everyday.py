"""Issue 15's reproducers, each fixed: time axes, few points, gaps, duplicates, CV."""

import warnings

import numpy as np
import pandas as pd
import pytest
from sklearn.base import clone
from sklearn.model_selection import GridSearchCV, KFold

from sph3learn import (
    InterleavedKFold,
    Sph3learnWarning,
    ThirdDerivativeEstimator,
    ThirdDerivativeTransformer,
    third_derivative,
)
from sph3learn.cli import main


def quiet(fn, *args, **kwargs):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", Sph3learnWarning)
        return fn(*args, **kwargs)


# ---------------------------------------------------------------- one time convention
def test_estimator_and_frame_agree_on_datetimes_in_seconds():
    t = pd.date_range("2024", periods=50, freq="min")
    y = (np.arange(50.0) * 60) ** 3
    est = ThirdDerivativeEstimator().fit(t, y)
    d3 = third_derivative(pd.Series(y, index=t))
    np.testing.assert_allclose(est.predict(t), 6.0, rtol=1e-8)
    np.testing.assert_allclose(est.predict(t), d3.to_numpy(), rtol=1e-10)
    assert est.h_ == d3.attrs["sph3learn"][0]["h"]


def test_unit_scales_h_and_f3_alike_on_every_face():
    t = pd.date_range("2024-03-30", periods=80, freq="h", tz="Europe/Paris")  # across a DST change
    y = np.arange(80.0) ** 3  # cubic in hours
    est = ThirdDerivativeEstimator(unit="h").fit(t, y)
    np.testing.assert_allclose(est.predict(t[[0, 40, 79]]), 6.0, rtol=1e-8)
    d3 = third_derivative(pd.Series(y, index=t), unit="h")
    np.testing.assert_allclose(d3.to_numpy(), est.predict(t), rtol=1e-10)
    in_seconds = ThirdDerivativeEstimator(h=10 * 3600.0, degree=4).fit(t, y)
    in_hours = ThirdDerivativeEstimator(h="10h", degree=4, unit="h").fit(t, y)
    np.testing.assert_allclose(in_seconds.predict(t[:3]), 6.0 / 3600.0**3, rtol=1e-8)
    np.testing.assert_allclose(in_hours.predict(t), in_seconds.predict(t) * 3600.0**3, rtol=1e-9)


def test_periods_are_read_at_their_start():
    p = pd.period_range("2020-01", periods=40, freq="M")
    days = (p.start_time - p.start_time[0]).days.to_numpy(dtype=float)
    y = days**3
    est = ThirdDerivativeEstimator(unit="D").fit(p, y)
    np.testing.assert_allclose(est.predict(p), 6.0, rtol=1e-7)
    d3 = third_derivative(pd.Series(y, index=p), unit="D")
    np.testing.assert_allclose(d3.to_numpy(), est.predict(p), rtol=1e-10)


def test_timedeltas_and_time_span_h():
    td = pd.to_timedelta(np.arange(100) * 0.2, unit="s")
    s = np.arange(100) * 0.2
    y = s**3 - s
    numeric = ThirdDerivativeEstimator(h=3.0, degree=4).fit(s, y).predict(s)
    for h in ("3s", "3000ms", pd.Timedelta(seconds=3), np.timedelta64(3, "s")):
        got = ThirdDerivativeEstimator(h=h, degree=4).fit(td, y).predict(td)
        # the timedelta x differ from s by 3.6e-15 (rounding); the direct fits at the
        # right end (x^3 ~ 8e3) carry 3-4e-11 of rounding either way: 1.8e-12 apart
        np.testing.assert_allclose(got, numeric, rtol=1e-11)
    frame = third_derivative(pd.Series(y, index=td), h="3s", degree=4)
    np.testing.assert_allclose(frame.to_numpy(), numeric, rtol=1e-9)


def test_time_span_h_refused_for_numeric_x():
    x = np.linspace(0, 1, 30)
    with pytest.raises(ValueError, match=r"h is a time span \(0.3 s\), but x is not time"):
        ThirdDerivativeEstimator(h="300ms").fit(x, x**3)
    with pytest.raises(ValueError, match="h is a time span"):
        third_derivative(pd.Series(x**3, index=x), h=pd.Timedelta("1s"))


def test_cli_reads_h_as_a_time_span(tmp_path, capsys):
    t = pd.date_range("2024-01-01", periods=120, freq="min")
    path = tmp_path / "log.csv"
    pd.DataFrame({"t": t.strftime("%Y-%m-%d %H:%M"), "p": (np.arange(120.0)) ** 3}).to_csv(
        path, index=False
    )
    out = tmp_path / "out.csv"
    code = main([str(path), "--x", "t", "--unit", "min", "--h", "20min", "--degree", "4",
                 "-o", str(out)])  # fmt: skip
    assert code == 0, capsys.readouterr().err
    err = capsys.readouterr().err
    assert "h=20 min" in err
    np.testing.assert_allclose(pd.read_csv(out)["p_d3"], 6.0, rtol=1e-8)


# ---------------------------------------------------------------- few points
@pytest.mark.parametrize("n", [4, 5, 6, 9, 13])
def test_few_points_fit_the_polynomial_through_them(n):
    x = np.sort(np.random.default_rng(n).uniform(0, 1, n))
    coeffs = np.random.default_rng(1).normal(size=n)
    y = np.polyval(coeffs, x)  # degree n - 1: the highest the points determine
    with pytest.warns(Sph3learnWarning, match=f"only {n} distinct x values"):
        est = ThirdDerivativeEstimator().fit(x, y)
    assert est.degree_ == min(n - 1, 12)
    exact = np.polyval(np.polyder(coeffs, 3), x)
    if n - 1 <= 12:
        np.testing.assert_allclose(
            est.predict(x), exact, rtol=1e-6, atol=1e-6 * np.abs(exact).max()
        )


def test_clustered_few_points_step_down_to_a_solvable_degree():
    x = np.r_[0.0, 0.001, 0.002, 0.003, 0.3, 0.6, 0.8, 1.0]
    with pytest.warns(Sph3learnWarning, match="clustered x allow no more"):
        est = ThirdDerivativeEstimator().fit(x, x**3)
    assert 3 <= est.degree_ < 7
    np.testing.assert_allclose(est.predict(x), 6.0, rtol=1e-7)


def test_three_points_name_the_minimum():
    with pytest.raises(
        ValueError, match=r"a third derivative needs at least 4 distinct x values; got 3$"
    ):
        ThirdDerivativeEstimator().fit([0.0, 1.0, 2.0], [0.0, 1.0, 8.0])


# ---------------------------------------------------------------- gaps
def gap_log():
    t = np.r_[np.arange(0, 1800, 5.0), np.arange(5400, 7200, 5.0)]  # 5 s log, a 1 h gap
    return t, np.sin(t / 60)


def test_a_query_in_a_gap_names_the_gap():
    t, y = gap_log()
    for est in (ThirdDerivativeEstimator(h=50.0, degree=4), ThirdDerivativeEstimator()):
        quiet(est.fit, t, y)
        with pytest.raises(ValueError, match=r"1 of 2 queries lie in a gap of the data: x=3000 .*"
                           r"inside the gap from 1795 to 5400 \(width 3605\)"):  # fmt: skip
            est.predict([100.0, 3000.0])
        exact = -np.cos(t[100:110] / 60) / 60**3
        np.testing.assert_allclose(est.predict(t[100:110]), exact, rtol=0.1)  # h=50: bias 5%


def test_windows_across_a_wide_gap_warn():
    t = np.r_[np.arange(0, 100, 5.0), np.arange(3700, 3800, 5.0)]  # two bursts an hour apart
    with pytest.warns(Sph3learnWarning, match=r"gap\(s\) that the local fits reach across: the "
                      r"widest from 95 to 3700 \(width 3605"):  # fmt: skip
        ThirdDerivativeEstimator().fit(t, np.sin(t / 60))


def test_ordinary_random_spacing_is_no_gap():
    x = np.sort(np.random.default_rng(3).uniform(0, 1, 20000))
    with warnings.catch_warnings():
        warnings.simplefilter("error", Sph3learnWarning)
        est = ThirdDerivativeEstimator(h=0.02, degree=4).fit(x, x**3)
    q = np.linspace(x[0], x[-1], 1001)
    np.testing.assert_allclose(est.predict(q), 6.0, rtol=1e-6)


# ---------------------------------------------------------------- duplicates
def test_duplicates_warn_with_the_count():
    x = np.r_[np.arange(31) / 30, 0.5, 0.5, 0.2]
    with pytest.warns(
        Sph3learnWarning, match=r"3 of 34 samples repeat the position of another \(2 "
    ):
        est = ThirdDerivativeEstimator(h=0.3, degree=4).fit(x, x**3)
    np.testing.assert_allclose(est.predict([0.5]), 6.0, rtol=1e-8)


# ---------------------------------------------------------------- cross-validation
def test_interleaved_folds_keep_the_ends_and_cover_the_rest():
    x = np.random.default_rng(0).permutation(np.linspace(0, 1, 103))
    folds = [test for _, test in InterleavedKFold(5).split(x)]
    held = np.concatenate(folds)
    assert len(held) == len(set(held)) == 101
    assert np.argmin(x) not in held and np.argmax(x) not in held
    assert max(map(len, folds)) - min(map(len, folds)) <= 1


def test_default_cv_names_the_fix_and_interleaved_cv_scores():
    rng = np.random.default_rng(0)
    x = np.linspace(0, 1, 500)
    y = np.sin(2 * np.pi * x) + 1e-3 * rng.normal(size=500)
    grid = {"h": [0.05, 0.1, 0.2, 0.4]}
    search = GridSearchCV(ThirdDerivativeEstimator(degree=6), grid, cv=5, error_score="raise")
    with pytest.raises(ValueError, match=r"held-out points lie outside the fitted data .*"
                       r"cv=sph3learn.InterleavedKFold\(5\)"):  # fmt: skip
        quiet(search.fit, x, y)
    good = quiet(
        GridSearchCV(ThirdDerivativeEstimator(degree=6), grid, cv=InterleavedKFold(5)).fit, x, y
    )
    assert np.all(np.isfinite(good.cv_results_["mean_test_score"]))
    errors = {
        h: np.median(np.abs(ThirdDerivativeEstimator(degree=6, h=h).fit(x, y).predict(x[50:-50])
                            + (2 * np.pi) ** 3 * np.cos(2 * np.pi * x[50:-50])))
        for h in grid["h"]
    }  # fmt: skip
    best = min(errors, key=errors.get)
    assert 0.5 <= good.best_params_["h"] / best <= 2.0
    shuffled = quiet(GridSearchCV(ThirdDerivativeEstimator(degree=6), grid,
                                  cv=KFold(5, shuffle=True, random_state=0)).fit, x, y)  # fmt: skip
    assert np.all(np.isfinite(shuffled.cv_results_["mean_test_score"]))


def test_default_cv_shows_one_warning_with_the_fix_and_no_traceback():
    """GridSearchCV(cv=5) on sorted x: the two end folds of every candidate would each print
    a traceback; inside a search the refusal is one warning per search that names the fix."""
    x = np.linspace(0, 1, 200)
    y = np.sin(3 * x) + 1e-3 * np.random.default_rng(0).normal(size=200)
    grid = {"h": [0.1, 0.2, 0.3]}
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        search = GridSearchCV(ThirdDerivativeEstimator(degree=6), grid, cv=5).fit(x, y)
    ours = [w for w in caught if issubclass(w.category, Sph3learnWarning)
            and "InterleavedKFold(5)" in str(w.message)]  # fmt: skip
    assert len(ours) == 1
    assert "best_params_ is not to be trusted" in str(ours[0].message)
    assert not [w for w in caught if "Scoring failed" in str(w.message)]
    assert np.all(np.isnan(search.cv_results_["split0_test_score"]))
    assert np.all(np.isfinite(search.cv_results_["split2_test_score"]))
    # a second fit of the same search warns again
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        search.fit(x, y)
    assert sum("InterleavedKFold(5)" in str(w.message) for w in caught) == 1
    # the user's own error_score is what the fold gets
    search = quiet(GridSearchCV(ThirdDerivativeEstimator(degree=6), grid, cv=5,
                                error_score=-7.0).fit, x, y)  # fmt: skip
    assert np.all(search.cv_results_["split4_test_score"] == -7.0)
    # outside a search the refusal stays a ValueError
    est = quiet(ThirdDerivativeEstimator(degree=6, h=0.1).fit, x[:100], y[:100])
    with pytest.raises(ValueError, match=r"cv=sph3learn.InterleavedKFold\(5\)"):
        est.score(x[100:], y[100:])


def test_transformer_reuses_its_automatic_choice_for_the_same_rows():
    x = np.linspace(0, 1, 120)
    X = np.sin(4 * x)[None, :] * np.linspace(1, 2, 30)[:, None]
    X = X + 1e-4 * np.random.default_rng(0).normal(size=X.shape)
    a = quiet(ThirdDerivativeTransformer(x=x).fit, X)
    b = quiet(clone(a).fit, X)
    assert b.weight_map_ is a.weight_map_ and b.h_ == a.h_
    c = quiet(ThirdDerivativeTransformer(x=x).fit, X[:20])
    assert c.weight_map_ is not a.weight_map_


def test_a_gridded_log_with_a_gap_is_not_read_as_rounded():
    t, y = gap_log()
    y = y + 1e-3 * np.random.default_rng(4).normal(size=t.size)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        est = ThirdDerivativeEstimator().fit(t, y)
    assert not [w for w in caught if "rounded" in str(w.message)]
    assert est.noise_std_ == pytest.approx(1e-3, rel=0.2)


@pytest.mark.parametrize("setting", [{}, {"h": 10.0, "degree": 4}])
def test_duplicated_timestamps_warn_on_the_pandas_face(setting):
    t = pd.to_datetime(
        ["2024-01-01"] * 2 + list(pd.date_range("2024-01-01 00:00:01", periods=40, freq="s"))
    )
    s = pd.Series(np.arange(42.0) ** 3, index=t)
    with pytest.warns(Sph3learnWarning, match=r"1 of 42 samples repeat the position of another"):
        d3 = third_derivative(s, **setting)
    assert d3.iloc[0] == d3.iloc[1]  # the two rows at one time get one value


@pytest.mark.parametrize(
    "as_given",
    [
        lambda t: t.to_numpy(),  # a tz-aware column's to_numpy(): Timestamp objects
        list,  # a list of Timestamps
        lambda t: [ts.to_pydatetime() for ts in t],  # aware datetime.datetime objects
    ],
    ids=["to_numpy", "list", "pydatetime"],
)
def test_datetime_objects_are_time_like_a_datetime_index(as_given):
    """Datetime objects (aware ones in UTC) are read as the DatetimeIndex they came from."""
    # across the change to summer time at 2:00: a naive local clock would jump by an hour
    t = pd.date_range("2026-03-29 00:30", periods=240, freq="1min", tz="Europe/Paris")
    y = np.sin(np.arange(240) / 20.0)
    ref = ThirdDerivativeEstimator(h=900, degree=5).fit(t, y).predict(t)
    x = as_given(t)
    got = ThirdDerivativeEstimator(h=900, degree=5).fit(x, y).predict(x)
    trans = ThirdDerivativeTransformer(x=x, h=900, degree=5).fit(y[None])
    assert np.max(np.abs(got - ref)) <= 1e-12 * np.max(np.abs(ref))
    assert np.max(np.abs(trans.transform(y[None])[0] - ref)) <= 1e-10 * np.max(np.abs(ref))
    assert trans.unit_ == "s"


def test_the_ends_warning_points_at_the_callers_line():
    x = np.linspace(0.0, 1.0, 400)
    y = np.sin(10 * x) + 1e-3 * np.random.default_rng(0).normal(size=400)  # ends' std 0.49
    est = ThirdDerivativeEstimator().fit(x, y)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        est.predict(x)
    ends = [w for w in caught if "ends' zone" in str(w.message)]
    assert len(ends) == 1 and ends[0].filename == __file__
