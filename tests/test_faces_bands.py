"""The faces carry the uncertainty (issue 14): std, intervals and the choice per column."""

import io
import warnings

import numpy as np
import pandas as pd
import pytest

from sph3learn import Sph3learnWarning, ThirdDerivativeEstimator, third_derivative
from sph3learn.cli import main


def noisy_frame(k=3, n=300, seed=0):
    rng = np.random.default_rng(seed)
    x = np.linspace(0, 1, n)
    cols = {f"s{c}": np.sin(2 * np.pi * x + c) + 1e-3 * rng.standard_normal(n) for c in range(k)}
    return pd.DataFrame(cols, index=pd.Index(x, name="x"))


def test_series_std_and_interval_match_the_estimator():
    df = noisy_frame(1)
    s = df["s0"]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", Sph3learnWarning)
        d3, std, lower, upper = third_derivative(s, return_std=True, level=0.9)
        est = ThirdDerivativeEstimator().fit(s.index.to_numpy(), s.to_numpy())
        value, ref_std = est.predict(s.index.to_numpy(), return_std=True)
        lo, hi = est.predict_interval(s.index.to_numpy(), level=0.9)
    for res in (d3, std, lower, upper):
        assert isinstance(res, pd.Series) and res.name == "s0" and res.index.equals(s.index)
    np.testing.assert_allclose(d3, value, rtol=1e-12)
    np.testing.assert_allclose(std, ref_std, rtol=1e-12)
    np.testing.assert_allclose(lower, lo, rtol=1e-12)
    np.testing.assert_allclose(upper, hi, rtol=1e-12)
    assert np.all(lower < upper)


def test_attrs_give_each_columns_choice_and_one_warning_for_all():
    df = noisy_frame(3)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        d3, std = third_derivative(df, return_std=True)
    zone_warnings = [w for w in caught if "ends' zone" in str(w.message)]
    assert len(zone_warnings) == 1 and "3 of 3 column(s)" in str(zone_warnings[0].message)
    info = d3.attrs["sph3learn"]
    assert set(info) == {"s0", "s1", "s2"} and std.attrs["sph3learn"] == info
    for entry in info.values():
        assert entry["degree"] in (4, 6, 8, 10) and 0 < entry["h"] <= 0.5
        assert entry["noise_std"] == pytest.approx(1e-3, rel=0.3)
        left, right = entry["end_zone"]
        assert 0 < left < right < 1


def test_plain_call_is_unchanged_and_fixed_settings_keep_the_fast_path():
    df = noisy_frame(2)
    out = third_derivative(df, h=0.2, degree=6)
    assert isinstance(out, pd.DataFrame) and out.attrs["sph3learn"]["s0"]["noise_std"] is None
    d3, std = third_derivative(df, h=0.2, degree=6, return_std=True)  # needs the noise level
    # the fast path's direct weights against predict's anchored fits: 1e-4 of scale apart
    np.testing.assert_allclose(d3, out, atol=1e-3 * float(np.abs(out).to_numpy().max()))
    assert np.all(std > 0)


@pytest.mark.parametrize("bad", [{"return_std": "yes"}, {"level": 2.0}, {"level": 0}])
def test_bad_band_arguments_are_named(bad):
    with pytest.raises(ValueError, match="return_std|level"):
        third_derivative(noisy_frame(1)["s0"], **bad)


def test_cli_std_columns_and_band_plot(tmp_path, capsys):
    df = noisy_frame(1).reset_index()
    path = tmp_path / "in.csv"
    df.to_csv(path, index=False)
    png = tmp_path / "band.png"
    code = main([str(path), "--x", "x", "--std", "--level", "0.9", "--plot", str(png)])
    out, err = capsys.readouterr()
    assert code == 0
    got = pd.read_csv(io.StringIO(out))
    assert list(got.columns)[-4:] == ["s0_d3", "s0_d3_std", "s0_d3_lower", "s0_d3_upper"]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", Sph3learnWarning)
        _, std, lower, upper = third_derivative(df.set_index("x")["s0"], return_std=True, level=0.9)
    np.testing.assert_allclose(got["s0_d3_std"], std, rtol=1e-9)
    np.testing.assert_allclose(got["s0_d3_lower"], lower, rtol=1e-9)
    assert "sph3learn: warning: " in err and "ends' zone: x <" in err
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_cli_bad_level_fails_before_reading(tmp_path, capsys):
    path = tmp_path / "in.csv"
    noisy_frame(1).reset_index().to_csv(path, index=False)
    assert main([str(path), "--x", "x", "--std", "--level", "1.5"]) == 1
    assert "--level must lie strictly between 0 and 1" in capsys.readouterr().err
