"""sph3learn.third_derivative: pandas Series/DataFrame face."""

import numpy as np
import pandas as pd
import pytest

from sph3learn import ThirdDerivativeEstimator, third_derivative
from sph3learn.frames import weight_matrix


def cubic(x, a3=1.5):
    return a3 * x**3 - 2 * x**2 + x - 4


def test_series_numeric_index_exact_on_cubic_and_name_kept():
    x = np.linspace(-1, 2, 40)
    s = pd.Series(cubic(x), index=pd.Index(x, name="pos"), name="u")
    d3 = third_derivative(s)
    assert isinstance(d3, pd.Series)
    assert d3.name == "u" and d3.index.equals(s.index) and d3.index.name == "pos"
    np.testing.assert_allclose(d3.to_numpy(), 9.0, atol=1e-8)


def test_dataframe_columns_each_fitted_and_names_kept():
    x = np.linspace(0, 1, 30)
    df = pd.DataFrame({"a": cubic(x, 1.0), "b": cubic(x, -2.0), 3: np.sin(x)}, index=x)
    out = third_derivative(df, h=0.3, degree=5)
    assert list(out.columns) == ["a", "b", 3] and out.index.equals(df.index)
    np.testing.assert_allclose(out["a"], 6.0, atol=1e-8)
    np.testing.assert_allclose(out["b"], -12.0, atol=1e-8)
    np.testing.assert_allclose(out[3], -np.cos(x), atol=5e-3)


def test_unsorted_index_aligned_to_rows(rng):
    x = rng.permutation(np.linspace(0, 3, 50))
    s = pd.Series(np.sin(x), index=x)
    d3 = third_derivative(s, h=0.8, degree=7)
    assert np.array_equal(d3.index.to_numpy(), x)
    order = np.argsort(x)
    ref = third_derivative(pd.Series(np.sin(x[order]), index=x[order]), h=0.8, degree=7)
    np.testing.assert_allclose(d3.to_numpy()[order], ref.to_numpy(), rtol=1e-12)
    np.testing.assert_allclose(d3.to_numpy(), -np.cos(x), atol=2e-3)
    auto = third_derivative(s)  # the estimator path (h="auto") aligns rows too
    np.testing.assert_allclose(auto.to_numpy(), -np.cos(x), atol=1e-3)


def test_datetime_index_seconds_and_units():
    t = pd.date_range("2024-03-01", periods=40, freq="2s", tz="UTC")
    sec = np.arange(40) * 2.0
    s = pd.Series(0.5 * sec**3, index=t)
    np.testing.assert_allclose(third_derivative(s).to_numpy(), 3.0, rtol=1e-8)
    # per ms^3 and per min^3: the same slope rescaled by 1e-9 and 60^3
    np.testing.assert_allclose(third_derivative(s, unit="ms").to_numpy(), 3e-9, rtol=1e-6)
    np.testing.assert_allclose(third_derivative(s, unit="min").to_numpy(), 3.0 * 60**3, rtol=1e-6)


def test_timedelta_index_hours():
    td = pd.to_timedelta(np.arange(30), unit="h")
    s = pd.Series(np.arange(30.0) ** 3, index=td)
    np.testing.assert_allclose(third_derivative(s, unit="h").to_numpy(), 6.0, rtol=1e-8)


def test_x_column_label_and_array():
    x = np.linspace(0, 2, 25)
    df = pd.DataFrame({"t": x, "p": cubic(x, 2.0)}, index=np.arange(100, 125))
    out = third_derivative(df, x="t")
    assert list(out.columns) == ["p"] and out.index.equals(df.index)
    np.testing.assert_allclose(out["p"], 12.0, atol=1e-8)
    s = third_derivative(df["p"], x=df["t"].to_numpy())
    np.testing.assert_allclose(s, 12.0, atol=1e-8)


def test_duplicate_x_are_averaged():
    x = np.r_[np.linspace(0, 1, 20), 0.5, 0.5]
    y = np.r_[cubic(np.linspace(0, 1, 20)), cubic(0.5) + 1.0, cubic(0.5) - 1.0]
    # the two samples at x=0.5 average to the cubic, so the fit stays exact
    out = third_derivative(pd.Series(y, index=x), h=0.4, degree=4)
    np.testing.assert_allclose(out.to_numpy(), 9.0, atol=1e-7)
    assert out.iloc[-1] == out.iloc[-2]


def test_fast_path_matches_estimator(rng):
    x = rng.uniform(0, 1, 120)
    y = np.exp(2 * x)
    fast = third_derivative(pd.Series(y, index=x), h=0.15, degree=6).to_numpy()
    ref = ThirdDerivativeEstimator(h=0.15, degree=6).fit(x, y).predict(x)
    np.testing.assert_allclose(fast, ref, rtol=1e-9)
    W = weight_matrix(x, np.array([0.5]), 0.15, 6)
    assert W.shape == (1, 120)
    np.testing.assert_allclose(
        W @ y, ThirdDerivativeEstimator(h=0.15, degree=6).fit(x, y).predict([0.5])
    )
    np.testing.assert_allclose(W @ x**3, [6.0], rtol=1e-8)


def test_nan_raise_names_column_and_omit_gives_nan_rows():
    x = np.linspace(0, 1, 30)
    df = pd.DataFrame({"a": cubic(x), "b": cubic(x, 2.0)}, index=x)
    df.iloc[7, 1] = np.nan
    with pytest.raises(ValueError, match=r"column 'b' contains NaN \(first at row 7\)"):
        third_derivative(df)
    out = third_derivative(df, nan_policy="omit")
    assert np.isnan(out.iloc[7, 1]) and np.isnan(out["b"]).sum() == 1
    np.testing.assert_allclose(out["a"], 9.0, atol=1e-8)  # column a keeps row 7
    np.testing.assert_allclose(out["b"].drop(x[7]), 12.0, atol=1e-8)


def test_groupby_transform_and_apply():
    x = np.linspace(0, 1, 20)
    df = pd.DataFrame(
        {"g": np.repeat([0, 1, 2], 20), "t": np.tile(x, 3), "p": np.r_[x**3, 2 * x**3, -(x**3)]}
    )
    a = df.set_index("t").groupby("g")["p"].transform(third_derivative, h=0.5, degree=4)
    np.testing.assert_allclose(a.to_numpy(), np.repeat([6.0, 12.0, -6.0], 20), atol=1e-8)
    b = df.groupby("g", group_keys=False)[["t", "p"]].apply(
        lambda g: third_derivative(g["p"], x=g["t"])
    )
    assert b.index.equals(df.index)
    np.testing.assert_allclose(b.to_numpy(), np.repeat([6.0, 12.0, -6.0], 20), atol=1e-7)


@pytest.mark.parametrize(
    ("kwargs", "exc", "match"),
    [
        ({"obj": np.arange(10.0)}, TypeError, "Series or DataFrame, got ndarray"),
        ({"unit": "s"}, ValueError, "unit='s' applies to datetime"),
        ({"x": np.arange(5.0)}, ValueError, "obj has 10 rows but x has 5"),
        ({"x": np.r_[np.arange(9.0), np.nan]}, ValueError, "x contains NaN, NaT or inf"),
        ({"nan_policy": "drop"}, ValueError, "unknown nan_policy 'drop'"),
        ({"h": -1.0}, ValueError, "h must be a positive finite number"),
        ({"bogus": 1}, TypeError, "bogus"),
    ],
)
def test_errors(kwargs, exc, match):
    kwargs = {"obj": pd.Series(np.arange(10.0) ** 3), **kwargs}
    with pytest.raises(exc, match=match):
        third_derivative(**kwargs)


def test_error_non_numeric_index_column_and_bad_unit():
    with pytest.raises(ValueError, match="the index must be numeric.*pass x="):
        third_derivative(pd.Series(np.arange(8.0), index=list("abcdefgh")))
    with pytest.raises(ValueError, match="column 'c' must be numeric"):
        third_derivative(pd.DataFrame({"a": np.arange(8.0), "c": list("abcdefgh")}))
    t = pd.date_range("2024", periods=8, freq="s")
    with pytest.raises(ValueError, match="unknown unit 'fortnight'"):
        third_derivative(pd.Series(np.arange(8.0), index=t), unit="fortnight")
    with pytest.raises(ValueError, match="at least 7 distinct x values, got 5"):
        third_derivative(pd.Series(np.arange(5.0)), h=2.0, degree=6)


def test_progress_reports_reach_one():
    from sph3learn.frames import derivative_columns

    x = np.linspace(0, 1, 40)
    seen = []
    derivative_columns(x, np.column_stack([x**3, x**4]), ["a", "b"], progress=seen.append)
    assert seen == sorted(seen) and seen[-1] == 1.0 and len(seen) >= 2
    seen.clear()
    derivative_columns(x, np.column_stack([x**3]), ["a"], h=0.3, degree=4, progress=seen.append)
    assert seen == [1.0]
