"""sph3learn.fields.derivative: derivatives along one axis of gridded N-D arrays."""

import warnings

import numpy as np
import pytest

from sph3learn import ThirdDerivativeEstimator
from sph3learn.exceptions import Sph3learnWarning
from sph3learn.fields import _sample_grid, coordinates, derivative, end_flags
from sph3learn.schemes import model as model_module
from sph3learn.schemes import shared as shared_module


def cubic_field(x, shape_before=(3,), shape_after=(2,)):
    """f = a x^3 + b x^2 + c, with a, b, c varying over the other axes."""
    rng = np.random.default_rng(0)
    a = rng.uniform(-2, 2, shape_before + shape_after)
    b = rng.uniform(-2, 2, shape_before + shape_after)
    xs = x.reshape((1,) * len(shape_before) + (-1,) + (1,) * len(shape_after))
    A = np.expand_dims(a, len(shape_before))
    B = np.expand_dims(b, len(shape_before))
    return A * xs**3 + B * xs**2 + 1.0, A, B, xs


@pytest.mark.parametrize("h", [0.35, "auto"])
def test_exact_on_cubics_along_a_middle_axis_with_nonuniform_x(h):
    x = np.sort(np.random.default_rng(1).uniform(0.0, 2.0, 60))
    f, A, B, xs = cubic_field(x)
    d = derivative(f, axis=1, x=x, order=(0, 1, 2, 3), h=h, degree=6)
    assert d.shape == (4,) + f.shape
    scale = np.abs(6 * A).max()
    np.testing.assert_allclose(d[0], f, atol=1e-9 * scale)
    np.testing.assert_allclose(d[1], 3 * A * xs**2 + 2 * B * xs, atol=1e-8 * scale)
    np.testing.assert_allclose(d[2], 6 * A * xs + 2 * B, atol=1e-8 * scale)
    np.testing.assert_allclose(d[3], np.broadcast_to(6 * A, f.shape), atol=1e-7 * scale)


def test_fixed_setting_shared_weights_equal_the_estimator_column_by_column():
    x = np.linspace(0.0, 3.0, 120)
    rng = np.random.default_rng(2)
    field = np.sin(np.outer(rng.uniform(1, 3, 7), x)) + 1e-3 * rng.standard_normal((7, 120))
    got = derivative(field, axis=1, x=x, h=0.4, degree=6, order=(1, 3), return_std=True)
    for i, line in enumerate(field):
        est = ThirdDerivativeEstimator(h=0.4, degree=6).fit(x, line)
        ref = est.predict_derivatives(x, [1, 3])
        np.testing.assert_allclose(got.values[:, i].T, ref, rtol=0, atol=1e-10 * np.abs(ref).max())
        _, std = est.predict(x, return_std=True)
        np.testing.assert_allclose(got.std[1, i], std, rtol=1e-8)


def test_auto_every_line_equals_the_multicolumn_estimator():
    x = np.linspace(-3.0, 3.0, 150)
    rng = np.random.default_rng(3)
    lines = np.stack([np.exp(-(x**2)), np.tanh(2 * x), np.sin(3 * x)])
    noisy = lines + 1e-3 * rng.standard_normal(lines.shape)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", Sph3learnWarning)
        got = derivative(noisy.T, axis=0, x=x, sample_lines=None)
        ref = ThirdDerivativeEstimator().fit(x, noisy.T).predict(x)
    np.testing.assert_array_equal(got, ref)  # one model, evaluated as predict evaluates
    assert got.shape == (150, 3)


def test_sampled_lines_get_their_own_fit_and_the_rest_their_nearest_sampled_setting():
    x = np.linspace(-3.0, 3.0, 150)
    rng = np.random.default_rng(4)
    shift = np.linspace(0, 1, 9)
    field = np.exp(-((x[None, :] - shift[:, None]) ** 2)) + 1e-3 * rng.standard_normal((9, 150))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", Sph3learnWarning)
        out = derivative(field, axis=1, x=x, sample_lines=3, return_std=True)
        sample, nearest = _sample_grid((9,), 3)
        alone = ThirdDerivativeEstimator().fit(x, field[sample].T).predict(x)
    assert sample.tolist() == [0, 4, 8]
    np.testing.assert_allclose(out.values[sample].T, alone, rtol=1e-10, atol=1e-10)
    assert out.estimator is not None and out.estimator.n_features_in_ == 1
    truth = -2 * (x - shift[:, None]) * (2 * (x - shift[:, None]) ** 2 - 3)
    truth *= np.exp(-((x - shift[:, None]) ** 2))
    truth = 2 * truth  # d3/dx3 exp(-x^2) = -4x(2x^2 - 3) exp(-x^2)
    middle = slice(20, 130)
    err = np.abs(out.values[:, middle] - truth[:, middle]).mean() / np.abs(truth).mean()
    assert err < 0.1, err


def test_decreasing_coordinates_read_the_field_back_to_front():
    x = np.linspace(0.0, 2.0, 40)
    f = np.stack([x**3, x**4])
    up = derivative(f, axis=1, x=x, order=(1, 3), h=0.5, degree=6)
    down = derivative(f[:, ::-1], axis=1, x=x[::-1], order=(1, 3), h=0.5, degree=6)
    np.testing.assert_allclose(down[:, :, ::-1], up, atol=1e-9)
    np.testing.assert_allclose(up[1, 0], 6.0, atol=1e-9)


def test_spacing_and_unit_spacing():
    x = 0.1 * np.arange(30)
    f = x**3
    np.testing.assert_allclose(derivative(f, x=0.1, h=0.5, degree=5), 6.0, atol=1e-8)
    np.testing.assert_allclose(derivative(np.arange(30.0) ** 3, h=5, degree=5), 6.0, atol=1e-8)


def test_mixed_partial_by_axis_is_exact_on_tensor_polynomials():
    x = np.linspace(-1.0, 1.0, 31)
    y = np.linspace(0.0, 2.0, 25)
    X, Y = np.meshgrid(x, y, indexing="ij")
    f = X**2 * Y + 3 * X * Y**2 - X**3 * Y**2
    fxx = derivative(f, axis=0, x=x, order=2, h=0.4, degree=5)
    fxxy = derivative(fxx, axis=1, x=y, order=1, h=0.5, degree=5)
    np.testing.assert_allclose(fxxy, 2.0 - 12 * X * Y, atol=1e-9)


def test_flag_ends_marks_runs_at_the_ends_only():
    x = np.linspace(0.0, 1.0, 200)
    rng = np.random.default_rng(5)
    field = np.sin(2 * np.pi * x) + 1e-3 * rng.standard_normal((4, 200))
    plain = derivative(field, axis=1, x=x, h=0.12, degree=5, return_std=True)
    flagged = derivative(field, axis=1, x=x, h=0.12, degree=5, flag_ends=10, return_std=True)
    mask = flagged.flagged
    assert mask.any() and not mask[:, 60:140].any()
    assert np.all(np.isnan(flagged.values[mask]))
    np.testing.assert_array_equal(flagged.values[~mask], plain.values[~mask])
    # every flagged node is connected to an end through flagged nodes
    for row in mask:
        left = np.argmin(row) if not row.all() else len(row)
        right = np.argmin(row[::-1])
        assert row.sum() == left + right
    ratio = plain.std / np.median(plain.std, axis=1, keepdims=True)
    assert np.all(ratio[mask] > 10)


def test_end_flags_ignore_exact_lines():
    std = np.zeros((5, 3))
    assert not end_flags(std, 10).any()


def test_coordinates():
    c, flipped = coordinates([3.0, 2.0, 1.0], 3)
    assert c.tolist() == [1.0, 2.0, 3.0] and flipped
    assert coordinates(None, 3)[0].tolist() == [0.0, 1.0, 2.0]
    assert coordinates(0.5, 3)[0].tolist() == [0.0, 0.5, 1.0]


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(axis=2), "out of range"),
        (dict(x=np.linspace(0, 1, 9)), "one value per sample"),
        (dict(x=np.array([0, 1, 3, 2, 4, 5, 6, 7, 8, 9.0])), "strictly increasing"),
        (dict(x=np.array([0, 1, 1, 2, 4, 5, 6, 7, 8, 9.0])), "strictly increasing"),
        (dict(x=-0.1), "positive"),
        (dict(order=4), "orders are integers 0 to 3"),
        (dict(order=[]), "order is empty"),
        (dict(flag_ends=0.5), "flag_ends"),
    ],
)
def test_bad_input(kwargs, match):
    f = np.ones((3, 10))
    with pytest.raises(ValueError, match=match):
        derivative(f, **{"axis": 1, **kwargs})


def test_bad_values():
    with pytest.raises(ValueError, match="NaN"):
        derivative(np.array([[1.0, np.nan, 2.0, 3.0, 4.0]]), axis=1)
    with pytest.raises(ValueError, match="at least 4 samples"):
        derivative(np.ones((5, 3)), axis=1)
    with pytest.raises(ValueError, match="scalar"):
        derivative(np.float64(1.0))


def test_sampled_lines_on_a_product_lattice_of_two_other_axes():
    x = np.linspace(-3.0, 3.0, 150)
    a, b = np.meshgrid(np.linspace(0, 0.6, 4), np.linspace(0, 0.8, 5), indexing="ij")
    shift = (a + b)[:, None, :]  # (4, 1, 5): lines along axis 1
    xs = x[None, :, None]
    rng = np.random.default_rng(6)
    field = np.exp(-((xs - shift) ** 2)) + 1e-3 * rng.standard_normal((4, 150, 5))
    sample, nearest = _sample_grid((4, 5), 6)
    assert len(sample) == 6 and nearest.shape == (20,)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", Sph3learnWarning)
        out = derivative(field, axis=1, x=x, sample_lines=6)
        lines = np.moveaxis(field, 1, 0).reshape(150, -1)
        alone = ThirdDerivativeEstimator().fit(x, lines[:, sample]).predict(x)
    got = np.moveaxis(out, 1, 0).reshape(150, -1)
    np.testing.assert_allclose(got[:, sample], alone, rtol=1e-10, atol=1e-10)
    s = xs - shift
    truth = -4 * s * (2 * s**2 - 3) * np.exp(-(s**2))
    err = np.abs(out - truth)[:, 20:130].mean() / np.abs(truth).mean()
    assert err < 0.1, err


def test_an_order_does_not_depend_on_the_others_beyond_rounding():
    """Several orders come from one evaluation; each equals it alone to its rounding.

    The defaults on exact data (degree 8, a small h) make the rounding large:
    the orders are solved and summed together, another order of the same sums
    (measured at df2ae5e: orders 0-2 identical, order 3 2.6e-15 of scale, 1.2e-4 of
    eps sum_j |w_j||f_j|; up to 1.3e-8 of scale at bea37f5).
    """
    x = np.sort(np.random.default_rng(8).uniform(0.0, 2.0, 300))
    lines = np.stack([np.sin(3 * x), np.cos(2 * x)], axis=1)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", Sph3learnWarning)
        together = derivative(lines, axis=0, x=x, order=(0, 1, 2, 3), sample_lines=None)
        est = ThirdDerivativeEstimator().fit(x, lines)
        for o in range(4):
            alone = derivative(lines, axis=0, x=x, order=o, sample_lines=None)
            W = est.model_.weights(x[:, None], order=[o]).matrix()
            bound = np.finfo(float).eps * (abs(W) @ np.abs(lines))
            allowed = np.maximum(1e-10 * np.max(np.abs(alone)), bound)
            assert np.all(np.abs(together[o] - alone) <= allowed), o
        np.testing.assert_array_equal(
            derivative(lines, axis=0, x=x, order=3, sample_lines=None), est.predict(x)
        )


GAP_X = np.r_[np.arange(201) * 0.005, 1.3 + np.arange(201) * 0.005]  # a gap of 60 spacings


def _sph3_messages(caught):
    return [str(w.message) for w in caught if issubclass(w.category, Sph3learnWarning)]


@pytest.mark.parametrize("h", [0.25, "auto"])
def test_the_model_warnings_are_the_estimators_and_quiet_keeps_them_in_the_report(h):
    y = np.sin(3 * GAP_X)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        ThirdDerivativeEstimator(h=h, degree=5).fit(GAP_X, y)
    expected = _sph3_messages(caught)
    assert any("reach across" in m for m in expected) or h == "auto"
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        out = derivative(y, x=GAP_X, h=h, degree=5, return_std=True, sample_lines=None)
    assert _sph3_messages(caught) == expected
    assert all(w.filename == __file__ for w in caught)  # issued at the caller's line
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        quiet = derivative(y, x=GAP_X, h=h, degree=5, return_std=True, quiet=True)
    assert not _sph3_messages(caught)
    assert quiet.report()["warnings"] == expected
    np.testing.assert_array_equal(quiet.values, out.values)


def test_fields_on_one_grid_share_one_model_and_its_weight_maps(monkeypatch):
    x = np.linspace(0.0, 1.0, 101)
    calls = []
    fit = model_module.fit_model

    def counting(*args, **kwargs):
        calls.append(1)
        return fit(*args, **kwargs)

    monkeypatch.setattr(model_module, "fit_model", counting)
    monkeypatch.setattr(shared_module, "fit_model", counting)
    shared_module.clear_models()
    rng = np.random.default_rng(9)
    first = derivative(rng.normal(size=(3, 101)), axis=1, x=x, h=0.1, degree=5, return_std=True)
    second = derivative(rng.normal(size=(101, 4)), axis=0, x=x, h=0.1, degree=5, return_std=True)
    assert len(calls) == 1 and first.model is second.model
    assert first.model.report()["linear"] is None
    # the report: the model's setting, the fitted lines' noise
    assert first.report()["h"] == 0.1 and first.report()["noise_std"].shape == (3,)


def test_beyond_the_thinning_threshold_the_model_is_fitted_on_the_lines():
    # exact lines of more than THIN_MIN_PARTICLES scattered nodes are thinned, which the
    # samples decide: fields fits them as the estimator does and gives its numbers (on a
    # grid, windows up to MAX_FILTER_TAPS are not thinned: the filter serves them)
    from sph3learn.local.window1d import THIN_MIN_PARTICLES

    n = THIN_MIN_PARTICLES + 5001
    x = np.sort(np.random.default_rng(4).uniform(0.0, 1.0, n))
    y = np.sin(2 * np.pi * x)
    h = 20 / n
    out = derivative(y, x=x, h=h, degree=5, return_std=True)
    assert out.model.report()["linear"] is not None  # thinned
    ref = ThirdDerivativeEstimator(h=h, degree=5).fit(x, y).predict(x)
    np.testing.assert_array_equal(out.values, ref)


def test_datetime_coordinates_read_as_elapsed_time_in_unit():
    """fields.derivative takes datetimes as every face does: elapsed seconds (or ``unit``),
    ``h`` a time span; the unit is in the report; spans for numeric x are refused."""
    import pandas as pd

    from sph3learn import third_derivative

    t = pd.date_range("2026-01-01", periods=120, freq="250ms")
    s = 0.25 * np.arange(120)
    lines = np.stack([np.sin(0.3 * s), np.cos(0.2 * s)], axis=1)
    ref = third_derivative(pd.DataFrame(lines, index=t), h="3s", degree=5).to_numpy()
    out = derivative(lines, axis=0, x=t.to_numpy(), h="3s", degree=5, return_std=True)
    np.testing.assert_allclose(out.values, ref, rtol=0, atol=1e-13)
    assert out.report()["unit"] == "s" and out.report()["h"] == 3.0
    minutes = derivative(lines, axis=0, x=t.to_numpy(), h="3s", degree=5, unit="min")
    np.testing.assert_allclose(minutes, ref * 60.0**3, rtol=1e-11)
    with pytest.raises(ValueError, match="h is a time span"):
        derivative(lines, axis=0, x=s, h="3s")
    with pytest.raises(ValueError, match="unit='min' applies to time"):
        derivative(lines, axis=0, x=s, h=3.0, unit="min")
