"""sph3learn.xarray: DataArray in, the same DataArray out (coords, dims, name, attrs)."""

import warnings

import numpy as np
import pytest

xr = pytest.importorskip("xarray")
import sph3learn.xarray as sx  # noqa: E402  (registers the da.sph3 accessor)
from sph3learn import ThirdDerivativeEstimator  # noqa: E402
from sph3learn.exceptions import Sph3learnWarning  # noqa: E402
from sph3learn.fields import derivative  # noqa: E402


def field():
    t = np.linspace(0.0, 1.0, 5)
    x = np.sort(np.random.default_rng(0).uniform(0.0, 2.0, 40))
    z = np.array([10.0, 20.0, 30.0])
    T, X, Z = np.meshgrid(t, x, z, indexing="ij")
    values = (1 + T) * X**3 - Z * X**2 + T * Z
    da = xr.DataArray(
        values,
        dims=("t", "x", "z"),
        coords={"t": t, "x": x, "z": z, "label": ("z", ["a", "b", "c"])},
        name="height",
        attrs={"units": "m", "long_name": "film height", "source": "test"},
    )
    da["x"].attrs["units"] = "cm"
    return da, (1 + T) * 6.0


def test_round_trip_keeps_coords_dims_name_and_attrs():
    da, truth = field()
    out = sx.third_derivative(da, "x", h=0.6, degree=5)
    assert out.dims == da.dims and out.name == "height"
    for name, coord in da.coords.items():
        np.testing.assert_array_equal(out.coords[name].values, coord.values)
    assert out.coords["x"].attrs == {"units": "cm"}
    assert out.attrs["units"] == "m / cm^3"
    assert out.attrs["long_name"] == "d^3(film height)/dx^3"
    assert out.attrs["source"] == "test"
    assert da.attrs["units"] == "m"  # the input is untouched
    np.testing.assert_allclose(out.values, truth, atol=1e-8)


def test_accessor_and_lower_orders_match_fields():
    da, _ = field()
    first = da.sph3.derivative("x", order=1, h=0.6, degree=5)
    ref = derivative(da.values, axis=1, x=da.x.values, order=1, h=0.6, degree=5)
    np.testing.assert_allclose(first.values, ref, rtol=0, atol=0)
    assert first.attrs["units"] == "m / cm"
    third = da.sph3.third_derivative("x", h=0.6, degree=5)
    np.testing.assert_array_equal(third.values, sx.third_derivative(da, "x", h=0.6, degree=5))


def test_dimension_order_is_kept_when_dim_is_not_last():
    da, truth = field()
    out = sx.third_derivative(da.transpose("x", "z", "t"), "x", h=0.6, degree=5)
    assert out.dims == ("x", "z", "t")
    np.testing.assert_allclose(out.transpose("t", "x", "z").values, truth, atol=1e-8)


def test_dask_backed_array_is_lazy_and_equal():
    pytest.importorskip("dask")
    da, truth = field()
    lazy = da.chunk({"t": 2, "z": 1})
    out = sx.third_derivative(lazy, "x", h=0.6, degree=5)
    assert out.chunks is not None  # nothing computed yet
    np.testing.assert_allclose(out.compute().values, truth, atol=1e-8)
    with pytest.raises(ValueError, match="rechunk"):
        sx.third_derivative(da.chunk({"x": 10}), "x")


def test_no_coordinate_means_unit_spacing_and_units_kept():
    da = xr.DataArray(np.arange(20.0) ** 3, dims="i", attrs={"units": "K"})
    out = sx.third_derivative(da, "i", h=4, degree=5)
    np.testing.assert_allclose(out.values, 6.0, atol=1e-8)
    assert out.attrs["units"] == "K"


def test_datetime_coordinate_is_seconds():
    t = np.datetime64("2024-01-01") + np.arange(30) * np.timedelta64(2, "s")
    secs = 2.0 * np.arange(30)
    da = xr.DataArray(secs**3, dims="time", coords={"time": t}, attrs={"units": "m"})
    out = sx.third_derivative(da, "time", h=10.0, degree=5)
    np.testing.assert_allclose(out.values, 6.0, atol=1e-7)
    assert out.attrs["units"] == "m / s^3"


def test_bad_input():
    da, _ = field()
    with pytest.raises(ValueError, match="not in the DataArray"):
        sx.third_derivative(da, "y")
    with pytest.raises(ValueError, match="numeric or datetime"):
        sx.third_derivative(da.assign_coords(x=[str(v) for v in da.x.values]), "x")
    with pytest.raises(ValueError, match="DataArray"):
        sx.third_derivative(da.values, "x")


@pytest.mark.parametrize("params", [{"h": 0.25, "degree": 5}, {}])
def test_a_line_equals_the_estimator_and_warns_with_its_words(params):
    x = np.r_[np.arange(201) * 0.005, 1.3 + np.arange(201) * 0.005]  # a gap of 60 spacings
    y = np.sin(3 * x)
    da = xr.DataArray(y, dims="x", coords={"x": x})
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        ref = ThirdDerivativeEstimator(**params).fit(x, y).predict(x)
    expected = [str(w.message) for w in caught if issubclass(w.category, Sph3learnWarning)]
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        out = da.sph3.third_derivative("x", sample_lines=None, **params)
    shown = [str(w.message) for w in caught if issubclass(w.category, Sph3learnWarning)]
    assert set(shown) <= set(expected) and (shown or not expected)
    if "h" in params:
        assert any("reach across" in m for m in shown)
    # the fixed setting's weight map and predict sum in different orders: rounding apart
    np.testing.assert_allclose(out.values, ref, rtol=0, atol=1e-12 * np.abs(ref).max())


def test_time_span_h_and_unit_as_on_every_face():
    """A datetime coordinate: h as a time span and ``unit=`` give the numbers of the
    estimator on the same datetimes, the unit in the output's units and report."""
    import pandas as pd

    from sph3learn import third_derivative

    t = pd.date_range("2026-01-01", periods=200, freq="100ms")
    s = 0.1 * np.arange(200)
    da = xr.DataArray(np.sin(s), dims="t", coords={"t": t}, attrs={"units": "m"})
    ref = third_derivative(pd.Series(np.sin(s), index=t), h="2s", degree=5).to_numpy()
    seconds = sx.third_derivative(da, "t", h="2s", degree=5)
    np.testing.assert_allclose(seconds.values, ref, rtol=0, atol=1e-12)
    ms = sx.third_derivative(da, "t", h="2000ms", degree=5, unit="ms")
    np.testing.assert_allclose(ms.values * 1e9, ref, rtol=1e-12, atol=1e-12)
    assert (seconds.attrs["units"], ms.attrs["units"]) == ("m / s^3", "m / ms^3")
    assert (seconds.attrs["sph3learn_unit"], ms.attrs["sph3learn_unit"]) == ("s", "ms")
    assert (seconds.attrs["sph3learn_h"], ms.attrs["sph3learn_h"]) == (2.0, 2000.0)
    with pytest.raises(ValueError, match="h is a time span"):
        sx.third_derivative(da.assign_coords(t=s), "t", h="2s")


def test_the_report_is_in_the_attrs_and_survives_netcdf():
    """The fit's report travels as netCDF-safe attrs: setting, noise, end zone and the
    fit's warnings in the estimator's words."""
    x = np.r_[np.arange(201) * 0.005, 1.3 + np.arange(201) * 0.005]  # a gap of 60 spacings
    noisy = np.sin(3 * x) + 1e-3 * np.random.default_rng(1).standard_normal(x.size)
    da = xr.DataArray(noisy, dims="x", coords={"x": x})
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", Sph3learnWarning)
        fixed = sx.third_derivative(da, "x", h=0.25, degree=5)
        auto = sx.third_derivative(da, "x")
        est = ThirdDerivativeEstimator().fit(x, noisy)
    assert (fixed.attrs["sph3learn_h"], fixed.attrs["sph3learn_degree"]) == (0.25, 5)
    assert "reach across" in fixed.attrs["sph3learn_warnings"]
    h_range = np.asarray(auto.attrs["sph3learn_h"])
    np.testing.assert_allclose(h_range, [np.min(est.h_), np.max(est.h_)], rtol=1e-12)
    np.testing.assert_allclose(auto.attrs["sph3learn_noise_std"], est.noise_std_, rtol=1e-12)
    np.testing.assert_allclose(auto.attrs["sph3learn_end_zone"], est.end_zone_, rtol=1e-12)
    back = xr.open_dataarray(auto.to_netcdf(engine="scipy"), engine="scipy")
    np.testing.assert_allclose(back.attrs["sph3learn_h"], h_range)
    assert back.attrs["sph3learn_scheme"] == "corrected"
    lazy = sx.third_derivative(da.chunk({"x": -1}), "x", h=0.25, degree=5, quiet=True)
    assert "sph3learn_h" not in lazy.attrs  # computed later: no report
