"""Reliability, round 2 (issue 18): each input that used to give a silent wrong answer.

Every case either gives the correct answer, or a ``ValueError``/``TypeError``
naming the problem (the refusals also have rows in ``test_bad_input_table.py``).
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from sph3learn import ThirdDerivativeEstimator, ThirdDerivativeTransformer, third_derivative

E = ThirdDerivativeEstimator


def ring(n: int = 3000, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Particles on the ring 0.9 < r < 1 and f = x^4 + x y (f_xxx = 24 x)."""
    rng = np.random.default_rng(seed)
    r = np.sqrt(rng.uniform(0.81, 1.0, n))
    theta = rng.uniform(0.0, 2 * np.pi, n)
    X = np.column_stack([r * np.cos(theta), r * np.sin(theta)])
    return X, X[:, 0] ** 4 + X[:, 0] * X[:, 1]


# ----------------------------------------------------------- 1. N-D extrapolation
@pytest.mark.parametrize("h", ["auto", 0.08])
def test_nd_query_in_a_hole_of_the_cloud_is_refused(h):
    """The ring's centre is inside the bounding box but 0.4 from every particle."""
    X, y = ring()
    est = E(h=h).fit(X, y)
    with pytest.raises(ValueError, match=r"farther from every fitted particle") as info:
        est.predict([[0.5, 0.0]], return_std=True)
    msg = str(info.value)
    assert f"radius {est.h_:.6g}" in msg and "0.4" in msg and "X[0]" in msg
    with pytest.raises(ValueError, match=r"farther from every fitted particle"):
        est.predict_partials([[0.95, 0.0], [0.0, 0.0]])


def test_nd_queries_on_the_ring_still_work():
    X, y = ring()
    est = E().fit(X, y)
    q = np.array([[0.95, 0.0], [0.0, -0.95], [-0.6, 0.7]])
    np.testing.assert_allclose(est.predict(q), 24 * q[:, 0], atol=1e-5)
    np.testing.assert_allclose(est.predict(X[:50]), 24 * X[:50, 0], atol=1e-4)


def test_nd_score_leaves_out_the_far_points():
    X, y = ring()
    est = E().fit(X, y)
    far = np.array([[0.0, 0.0], [0.3, 0.1]])
    q = np.vstack([X[:20], far])
    target = np.concatenate([y[:20], [1e6, -1e6]])
    assert est.score(q, target) == pytest.approx(est.score(X[:20], y[:20]))


# -------------------------------------------------------------- 2. masked arrays
def test_masked_y_is_nan():
    x = np.linspace(0.0, 1.0, 50)
    y = np.ma.array(x**3, mask=x > 0.9)
    y.data[x > 0.9] = 1e6  # garbage under the mask
    with pytest.raises(ValueError, match=r"y contains NaN \(first at row 45\)"):
        E(h=0.3, degree=4).fit(x, y)
    est = E(h=0.3, degree=4, nan_policy="omit").fit(x, y)
    assert est.particles_.n == 45
    np.testing.assert_allclose(est.predict([0.2, 0.5]), 6.0, rtol=1e-9)


def test_masked_x_is_refused_unless_nothing_is_masked():
    x = np.linspace(0.0, 1.0, 50)
    with pytest.raises(ValueError, match=r"X is a masked array with 5 masked entries"):
        E(h=0.3, degree=4).fit(np.ma.array(x, mask=x > 0.9), x**3)
    est = E(h=0.3, degree=4).fit(np.ma.array(x, mask=False), np.ma.array(x**3))
    assert est.predict([0.5])[0] == pytest.approx(6.0)
    with pytest.raises(ValueError, match=r"X is a masked array"):
        est.predict(np.ma.array([0.5, 0.6], mask=[False, True]))


def test_transformer_masked_entries_are_nan():
    x = np.linspace(0.0, 1.0, 40)
    X = np.ma.array(np.stack([x**3, 2 * x**3]), mask=False)
    X.mask[1, 20] = True
    t = ThirdDerivativeTransformer(x=x, h=0.2, degree=4, nan_policy="omit").fit(X)
    out = t.transform(X)
    np.testing.assert_allclose(out[0], 6.0, rtol=1e-8)
    assert np.isnan(out[1]).any() and np.allclose(out[1][~np.isnan(out[1])], 12.0)
    with pytest.raises(ValueError, match=r"X contains NaN \(first at row 1, column 20\)"):
        ThirdDerivativeTransformer(x=x, h=0.2, degree=4).fit(X)


# ------------------------------------------------------------------- 3. datetimes
def times(n: int = 60, freq: str = "7s", tz: str | None = None) -> pd.DatetimeIndex:
    return pd.date_range("2024-03-01 12:00", periods=n, freq=freq, tz=tz)


@pytest.mark.parametrize("kind", ["index", "numpy", "series", "tz"])
def test_estimator_reads_datetimes_as_seconds_like_third_derivative(kind):
    t = times(tz="Europe/Paris" if kind == "tz" else None)
    s = (t - t[0]).total_seconds().to_numpy()
    y = np.sin(s / 60.0)
    X = {"index": t, "numpy": t.to_numpy(), "series": pd.Series(t), "tz": t}[kind]
    est = E().fit(X, y)
    pandas = third_derivative(pd.Series(y, index=t))
    np.testing.assert_allclose(est.predict(X), pandas.to_numpy(), rtol=1e-12, atol=1e-18)
    np.testing.assert_allclose(est.particles_.x1, s)
    truth = -np.cos(s[30] / 60.0) / 60.0**3
    assert est.predict(t[30:31])[0] == pytest.approx(truth, rel=1e-6)
    assert est.predict([s[30]])[0] == pytest.approx(est.predict(t[30:31])[0])  # seconds too


def test_predict_datetimes_uses_the_fit_origin():
    t = times()
    s = (t - t[0]).total_seconds().to_numpy()
    est = E(h=120.0, degree=5).fit(t, s**3)
    q = pd.DatetimeIndex(["2024-03-01 12:03:00", "2024-03-01 12:05:30"])
    np.testing.assert_allclose(est.predict(q), 6.0, rtol=1e-8)
    np.testing.assert_allclose(est.predict_derivatives(q, orders=(0,))[:, 0], [180.0**3, 330.0**3])


def test_timedeltas_are_seconds():
    d = pd.to_timedelta(np.arange(40) * 3, unit="s")
    est = E(h=30.0, degree=4).fit(d, (np.arange(40) * 3.0) ** 3)
    np.testing.assert_allclose(est.predict(pd.to_timedelta([30, 60], unit="s")), 6.0, rtol=1e-9)
    out = third_derivative(pd.Series((np.arange(40) * 3.0) ** 3, index=d), h=30.0, degree=4)
    np.testing.assert_allclose(est.predict(d), out.to_numpy(), rtol=1e-12)


def test_datetime_queries_need_a_datetime_fit():
    x = np.linspace(0.0, 1.0, 20)
    with pytest.raises(
        ValueError, match=r"X holds datetimes but the estimator was fitted on numbers"
    ):
        E(h=0.3, degree=4).fit(x, x**3).predict(times(2))
    d = pd.to_timedelta(np.arange(20), unit="s")
    with pytest.raises(ValueError, match=r"X holds datetimes but .* fitted on timedeltas"):
        E(h=5.0, degree=4).fit(d, x**3).predict(times(2))
    with pytest.raises(ValueError, match=r"datetime or timedelta X must be one-dimensional"):
        E().fit(np.stack([times(20).to_numpy()] * 2, axis=1), x)


def test_nat_in_datetime_x_is_named():
    t = times(20).to_numpy().copy()
    t[4] = np.datetime64("NaT")
    with pytest.raises(ValueError, match=r"X contains NaN \(first at row 4\)"):
        E().fit(t, np.arange(20.0))


# --------------------------------------------------------------- 4. caller buffers
@pytest.mark.parametrize("layout", ["sorted", "unsorted", "duplicates", "2-D"])
def test_overwriting_the_inputs_after_fit_changes_nothing(layout):
    rng = np.random.default_rng(3)
    if layout == "2-D":
        x = rng.uniform(0.0, 1.0, (400, 2))
        y = np.sin(x[:, 0]) * np.cos(x[:, 1])
        q = np.array([[0.5, 0.5], [0.3, 0.6]])
    else:
        x = np.linspace(0.0, 1.0, 60)
        if layout == "unsorted":
            x = rng.permutation(x)
        if layout == "duplicates":
            x = np.concatenate([x, x[:10]])
        y = np.sin(3 * x)
        q = np.array([0.2, 0.5])
    est = E().fit(x, y)
    before, h = est.predict(q), est.h_
    x[...] = 0.5
    y[...] = 7.0
    np.testing.assert_array_equal(est.predict(q), before)
    assert est.h_ == h


def test_overwriting_the_transformer_coordinates_after_fit_changes_nothing():
    x = np.linspace(0.0, 1.0, 30)
    x_out = np.array([0.25, 0.5])
    X = np.stack([x**3, np.sin(x)])
    t = ThirdDerivativeTransformer(x=x, x_out=x_out, h=0.3, degree=5).fit(X)
    before, names = t.transform(X), t.get_feature_names_out()
    x[...] = 2.0
    x_out[...] = 3.0
    np.testing.assert_array_equal(t.transform(X), before)
    np.testing.assert_array_equal(t.get_feature_names_out(), names)
    assert t.x_out_.tolist() == [0.25, 0.5]


# ----------------------------------------------------------------- 6. parameters
@pytest.mark.parametrize(
    ("params", "exc", "pattern"),
    [
        ({"rtol": -1}, ValueError, r"rtol must be a finite number >= 0, got -1"),
        ({"rtol": float("nan")}, ValueError, r"rtol must be a finite number >= 0, got nan"),
        ({"rtol": "a"}, TypeError, r"rtol must be a number, got str 'a'"),
        ({"derivative": (3.7, 0)}, ValueError, r"derivative must be a tuple of non-negative"),
        ({"derivative": (1, 2)}, ValueError, r"1-D data have only d3/dx3"),
    ],
)
def test_bad_parameters_are_refused_by_every_face(params, exc, pattern):
    x = np.linspace(0.0, 1.0, 20)
    with pytest.raises(exc, match=pattern):
        E(**params).fit(x, x**3)
    with pytest.raises(exc, match=pattern):  # the fast path (fixed h and degree) too
        third_derivative(pd.Series(x**3, index=x), h=0.3, degree=4, **params)


@pytest.mark.parametrize(
    ("params", "pattern"),
    [
        ({"boundary": "bogus"}, r"unknown boundary 'bogus'"),
        ({"n_jobs": 0}, r"n_jobs must be None or a non-zero integer, got 0"),
        ({"derivative": (1, 2)}, r"derivative=\(1, 2\): 1-D data have only d3/dx3"),
    ],
)
def test_third_derivative_fast_path_validates(params, pattern):
    x = np.linspace(0.0, 1.0, 20)
    with pytest.raises(ValueError, match=pattern):
        third_derivative(pd.Series(x**3, index=x), h=0.3, degree=4, **params)


@pytest.mark.parametrize("orders", [(1.5,), (-1,), ((1,), (2.0,)), (True,)])
def test_bad_orders_are_refused(orders):
    x = np.linspace(0.0, 1.0, 20)
    est = E(h=0.3, degree=4).fit(x, x**3)
    with pytest.raises(ValueError, match=r"orders must be non-negative integers"):
        est.predict_derivatives(x, orders=orders)


def test_third_derivative_accepts_derivative_3():
    x = np.linspace(0.0, 1.0, 20)
    out = third_derivative(pd.Series(x**3, index=x), h=0.3, degree=4, derivative=(3,))
    np.testing.assert_allclose(out, 6.0, rtol=1e-8)


# ---------------------------------------------------------- 7. complex samples
def test_complex_samples_are_refused_like_the_estimator():
    x = np.linspace(0.0, 1.0, 20)
    with pytest.raises(ValueError, match=r"Complex data not supported: column 0 must be real"):
        third_derivative(pd.Series(x**3 + 1j, index=x))
    frame = pd.DataFrame({"a": x**3, "z": x + 1j * x}, index=x)
    with pytest.raises(ValueError, match=r"Complex data not supported: column 'z' must be real"):
        third_derivative(frame, h=0.3, degree=4)
    with pytest.raises(ValueError, match=r"Complex data not supported: y must be real"):
        E().fit(x, x + 1j)


# ---------------------------------------------------- 8. duplicate column names
def test_duplicate_column_names_are_positional():
    x = np.linspace(0.0, 1.0, 30)
    frame = pd.DataFrame(np.column_stack([x**3, 2 * x**3, x**4]), index=x, columns=["a", "a", "b"])
    out = third_derivative(frame, h=0.3, degree=5)
    assert list(out.columns) == ["a", "a", "b"]
    np.testing.assert_allclose(out.iloc[:, 0], 6.0, rtol=1e-8)
    np.testing.assert_allclose(out.iloc[:, 1], 12.0, rtol=1e-8)
    np.testing.assert_allclose(out.iloc[:, 2], 24 * x, rtol=1e-8, atol=1e-9)


def test_duplicate_column_as_x_is_refused():
    x = np.linspace(0.0, 1.0, 30)
    frame = pd.DataFrame(np.column_stack([x, x, x**3]), columns=["t", "t", "f"])
    with pytest.raises(ValueError, match=r"column 't' appears 2 times in obj"):
        third_derivative(frame, x="t")
    out = third_derivative(frame.set_axis(["t", "u", "f"], axis=1), x="t", h=0.3, degree=4)
    assert list(out.columns) == ["u", "f"]
    np.testing.assert_allclose(out["f"], 6.0, rtol=1e-8)


def test_tuple_column_label_as_x():
    x = np.linspace(0.0, 1.0, 30)
    frame = pd.DataFrame({("c", "t"): x, ("c", "f"): x**3})
    out = third_derivative(frame, x=("c", "t"), h=0.3, degree=4)
    np.testing.assert_allclose(out[("c", "f")], 6.0, rtol=1e-8)


# ------------------------------------------------------------ 9. precision loss
def test_integer_coordinates_beyond_2_53_are_refused():
    y = np.arange(50.0) ** 3
    with pytest.raises(ValueError, match=r"float64 loses the precision of the index"):
        third_derivative(pd.Series(y, index=2**62 + np.arange(50)))
    with pytest.raises(ValueError, match=r"float64 loses the precision of X"):
        E().fit(2**62 + np.arange(50), y)
    # large integers that float64 keeps apart are fine
    est = E(h=20 * 2.0**50, degree=4).fit(2**60 + 2**50 * np.arange(50), y * 2.0**150)
    assert est.predict([2**60 + 2**50 * 25.0])[0] == pytest.approx(6.0, rel=1e-6)


# --------------------------------------------------------- 10. the weights matrix
def test_transformer_keeps_only_the_factored_weights():
    x = np.linspace(0.0, 1.0, 200)
    X = np.stack([np.sin(3 * x), x**3])
    t = ThirdDerivativeTransformer(x=x, h=0.4, degree=6).fit(X)
    assert "weights_" not in vars(t) and "weight_map_" in vars(t)
    out = t.transform(X)
    np.testing.assert_allclose(out, X @ t.weights_.T, rtol=1e-9, atol=1e-9)
    Xn = X.copy()
    Xn[1, 0] = np.nan
    tn = ThirdDerivativeTransformer(x=x, h=0.02, degree=4, nan_policy="omit").fit(X)
    out = tn.transform(Xn)
    touched = np.asarray(abs(tn.weights_[:, [0]]).todense()).ravel() > 0
    assert np.array_equal(np.isnan(out[1]), touched) and not np.isnan(out[0]).any()


# ------------------------------------------------------------- 5. extreme scales
@pytest.mark.parametrize("scale", [1e-30, 1e-12, 1e12, 1e35])
def test_scaled_x_inside_the_range_gives_the_scaled_answer(scale):
    x = np.linspace(0.0, 1.0, 80)
    truth = -27 * np.cos(1.5) / scale**3
    for est in (E(), E(h=0.3 * scale, degree=6)):
        got = est.fit(x * scale, np.sin(3 * x)).predict([0.5 * scale])[0]
        assert got == pytest.approx(truth, rel=2e-3)


@pytest.mark.parametrize("scale", [1e-60, 1e-50, 1e50, 1e60, 1e150, 1e200])
def test_x_span_outside_the_range_is_refused(scale):
    x = np.linspace(0.0, 1.0, 50) * scale
    for est in (E(), E(h=0.3 * scale, degree=6)):
        with pytest.raises(ValueError, match=r"the span of X, .* is outside \[1e-40, 1e\+40\]"):
            est.fit(x, np.sin(x / scale))
    with pytest.raises(ValueError, match=r"the span of x, .* is outside"):
        third_derivative(pd.Series(np.sin(x / scale), index=x), h=0.3 * scale, degree=6)


@pytest.mark.parametrize("h", [5e-324, 1e-320, 1e-100, 1e-41])
def test_h_below_the_float_range_is_refused(h):
    x = np.linspace(0.0, 1.0, 20)
    with pytest.raises(ValueError, match=r"h=.* is below 1e-40, the smallest smoothing"):
        E(h=h, degree=4).fit(x, x**3)
    with pytest.raises(ValueError, match=r"is below 1e-40"):
        third_derivative(pd.Series(x**3, index=x), h=h, degree=4)


@pytest.mark.parametrize("h", [1e-14, 1e250])
def test_narrow_or_wide_h_is_fine(h):
    """A narrow h is widened to enough particles; a wide one takes them all."""
    x = np.linspace(0.0, 1.0, 20)
    assert E(h=h, degree=4).fit(x, x**3).predict([0.5])[0] == pytest.approx(6.0)


@pytest.mark.parametrize(("scale", "degree"), [(1e-25, 12), (1e30, 12), (1e-20, 15), (1e25, 15)])
def test_high_degree_at_extreme_scales_is_accurate(scale, degree):
    """Measured NaN once (weights formed as h**-p); the anchored fits now work in units of
    the lattice scale, so these are within 1e-8 of the third derivative of exp."""
    t = np.linspace(0.0, 1.0, 400)
    est = E(h=0.2 * scale, degree=degree).fit(t * scale, np.exp(t))
    got = est.predict(t[10:-10:10] * scale) * scale**3
    assert np.max(np.abs(got / np.exp(t[10:-10:10]) - 1)) < 1e-8


@pytest.mark.parametrize("scale", [1e-200, 1e-160, 1e154, 1e200, 1e300])
def test_y_outside_the_range_is_refused(scale):
    x = np.linspace(0.0, 1.0, 50)
    y = (np.sin(3 * x) + 1e-3 * np.random.default_rng(0).normal(size=50)) * scale
    with pytest.raises(ValueError, match=r"the largest \|y\| is .* outside \[1e-150, 1e\+150\]"):
        E().fit(x, y)
    with pytest.raises(ValueError, match=r"the largest \|y\| is"):
        third_derivative(pd.Series(y, index=x), h=0.3, degree=6)


@pytest.mark.parametrize("scale", [1e-140, 1e140])
def test_y_inside_the_range_scales(scale):
    x = np.linspace(0.0, 1.0, 50)
    y = np.sin(3 * x) + 1e-3 * np.random.default_rng(0).normal(size=50)
    ref = E().fit(x, y).predict([0.5], return_std=True)
    got = E().fit(x, y * scale).predict([0.5], return_std=True)
    np.testing.assert_allclose(np.ravel(got) / scale, np.ravel(ref), rtol=1e-10)
    assert E().fit(x, np.zeros(50)).predict([0.5])[0] == 0.0
