"""sph3learn.pysindy against the installed PySINDy (no mocks)."""

import importlib.util
import warnings
from pathlib import Path

import numpy as np
import pytest

ps = pytest.importorskip("pysindy")
from sph3learn.fields import derivative  # noqa: E402
from sph3learn.pysindy import SPHDerivative, clear_cache, drop_nan_rows  # noqa: E402
from sph3learn.schemes import model as model_module  # noqa: E402
from sph3learn.schemes import shared as shared_module  # noqa: E402

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "kdv_pysindy.py"


def kdv_example():
    spec = importlib.util.spec_from_file_location("kdv_pysindy", EXAMPLE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_is_a_pysindy_differentiation_method_for_an_ode():
    t = np.linspace(0.0, 10.0, 400)
    X = np.stack([np.sin(t), np.cos(t)], axis=1)
    diff = SPHDerivative()  # h="auto": exact data, one h
    assert isinstance(diff, ps.differentiation.BaseDifferentiation)
    np.testing.assert_allclose(diff(X, t=t), np.stack([np.cos(t), -np.sin(t)], 1), atol=1e-7)
    model = ps.SINDy(
        differentiation_method=diff,
        feature_library=ps.PolynomialLibrary(degree=1),
        optimizer=ps.STLSQ(threshold=0.1),
    )
    model.fit(X, t=t[1] - t[0])
    np.testing.assert_allclose(model.coefficients(), [[0, 0, 1], [0, -1, 0]], atol=1e-6)


def _count_fits(monkeypatch):
    calls = []
    fit = model_module.fit_model

    def counting(*args, **kwargs):
        calls.append(1)
        return fit(*args, **kwargs)

    monkeypatch.setattr(model_module, "fit_model", counting)
    monkeypatch.setattr(shared_module, "fit_model", counting)
    return calls


def test_pde_library_gets_the_right_orders_from_one_fit(monkeypatch):
    calls = _count_fits(monkeypatch)
    x = np.linspace(-1.0, 1.0, 60)
    t = np.linspace(0.0, 1.0, 8)
    X, T = np.meshgrid(x, t, indexing="ij")
    u = (1 + T) * (X**3 - 2 * X)
    lib = ps.PDELibrary(
        function_library=ps.PolynomialLibrary(degree=1, include_bias=False),
        derivative_order=3, spatial_grid=x, include_bias=False,
        differentiation_method=SPHDerivative, diff_kwargs={"h": 0.3, "degree": 5},
    )  # fmt: skip
    clear_cache()
    theta = np.asarray(lib.fit_transform(u[:, :, None]))
    names = lib.get_feature_names()
    assert names[:4] == ["x0", "x0_1", "x0_11", "x0_111"]
    np.testing.assert_allclose(theta[..., 1], (1 + T) * (3 * X**2 - 2), atol=1e-9)
    np.testing.assert_allclose(theta[..., 2], (1 + T) * 6 * X, atol=1e-9)
    np.testing.assert_allclose(theta[..., 3], (1 + T) * 6.0, atol=1e-8)
    assert len(calls) == 1  # d = 1, 2, 3 along x: one model (of the grid)


@pytest.mark.parametrize("params", [{"h": 0.3, "degree": 5}, {"sample_lines": None}])
def test_each_order_equals_fields_and_the_model_is_fitted_once(monkeypatch, params):
    rng = np.random.default_rng(1)
    x = np.linspace(-1.0, 1.0, 80)
    u = np.sin(3 * x)[:, None] * np.linspace(1, 2, 5)[None, :] + 1e-3 * rng.normal(size=(80, 5))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ref = derivative(u, axis=0, x=x, order=(1, 2, 3), **params)
    clear_cache()
    calls = _count_fits(monkeypatch)
    import sph3learn.fields as fields_module

    evaluations = []
    evaluate = fields_module._evaluate
    monkeypatch.setattr(
        fields_module, "_evaluate", lambda *a, **k: evaluations.append(1) or evaluate(*a, **k)
    )
    for d in (1, 2, 3):  # one order alone against three together: rounding apart
        got = SPHDerivative(d=d, axis=0, **params)(u, x)
        assert np.max(np.abs(got - ref[d - 1])) <= 1e-12 * np.max(np.abs(ref[d - 1]))
    assert len(calls) == 1  # three calls, one model (of the grid, or memoised on the field)
    # the automatic choice: one evaluation of every order, kept in the model for d = 2, 3
    assert len(evaluations) == (0 if "h" in params else 1)


@pytest.mark.skipif(ps.__version__ != "2.1.0", reason="documents a PySINDy 2.1.0 bug")
def test_pysindy_2_1_0_sindyderivative_ignores_the_order_in_pde_library():
    pytest.importorskip("derivative")
    x = np.linspace(-1.0, 1.0, 60)
    u = np.repeat((x**3)[:, None], 4, axis=1)
    lib = ps.PDELibrary(
        function_library=ps.PolynomialLibrary(degree=1, include_bias=False),
        derivative_order=3, spatial_grid=x, include_bias=False,
        differentiation_method=ps.SINDyDerivative,
        diff_kwargs={"kind": "finite_difference", "k": 1},
    )  # fmt: skip
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        theta = np.asarray(lib.fit_transform(u[:, :, None]))
    # its "u_xxx" is u_x: the reason to use SPHDerivative there
    np.testing.assert_allclose(theta[5:-5, 0, 3], theta[5:-5, 0, 1])
    assert np.abs(theta[5:-5, 0, 3] - 6.0).max() > 1.0


def test_kdv_exact_two_soliton_coefficients():
    kdv = kdv_example()
    x = np.linspace(-30.0, 30.0, 256, endpoint=False)
    t = np.linspace(0.0, 20.0, 201)
    exact = kdv.two_soliton(x, t)
    # the exact solution satisfies KdV (u_t from the formula's time derivative)
    u_t = derivative(exact["u"], axis=1, x=t, order=1)
    scale = np.abs(exact["u_xxx"]).max()
    assert np.abs(u_t - exact["u_t"]).max() < 1e-7 * scale
    res = kdv.pde_find(exact["u"], x, t, "sph3learn")
    e1, e3, extra = kdv.verdict(res["coef"])
    assert max(e1, e3) < 1e-4 and not extra, res["coef"]


def test_flags_are_dropped_by_the_wrapped_optimizer():
    rng = np.random.default_rng(0)
    x = np.linspace(0.0, 1.0, 120)
    t = np.linspace(0.0, 1.0, 10)
    X, T = np.meshgrid(x, t, indexing="ij")
    u = np.sin(2 * np.pi * X) * (1 + T) + 1e-3 * rng.standard_normal(X.shape)
    diff = SPHDerivative(d=3, h=0.15, degree=5, flag_ends=10)
    u_xxx = diff(u, t=x)
    nan = np.isnan(u_xxx)
    assert nan.any() and not nan[40:80].any()
    assert np.all(nan[:1]) and np.all(nan[-1:])
    opt = drop_nan_rows(ps.STLSQ(threshold=0.1))
    assert isinstance(opt, ps.STLSQ) and opt.threshold == 0.1
    target = -((2 * np.pi) ** 2) * np.sin(2 * np.pi * X) * (1 + T)  # u_xx = -(2 pi)^2 u
    feats = np.stack([u.ravel(), u_xxx.ravel()], axis=1)
    opt.fit(feats, np.where(nan, np.nan, target).ravel())
    assert opt.kept_rows_ == int((~nan).sum())
    np.testing.assert_allclose(opt.coef_[0, 0], -((2 * np.pi) ** 2), rtol=1e-2)


def test_bad_order_and_spacing():
    with pytest.raises(ValueError, match="d must be"):
        SPHDerivative(d=4)(np.ones((10, 2)), t=0.1)
    with pytest.raises(ValueError, match="positive spacing"):
        SPHDerivative()(np.ones((10, 2)), t=0.0)
