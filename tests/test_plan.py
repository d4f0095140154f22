"""The automatic choice as a plan (sph3learn.selection.plan): in the report, and passed back."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from sklearn.base import clone

import sph3learn.selection.plan as plan_module
from sph3learn import ThirdDerivativeEstimator, third_derivative
from sph3learn.selection.plan import Plan

pytestmark = pytest.mark.filterwarnings("ignore::sph3learn.exceptions.Sph3learnWarning")

X = np.linspace(0.0, 2.0, 600)
RNG = np.random.default_rng(7)


def _noisy(phase: float, sigma: float = 1e-3) -> np.ndarray:
    return np.sin(3 * X + phase) + RNG.normal(0.0, sigma, len(X))


@pytest.mark.parametrize(
    "y",
    [
        np.sin(3 * X),  # exact: one setting
        np.exp(X) * np.sin(9 * X),  # exact: the ends apart
        _noisy(0.3),  # noisy: h(x) and degree per knot
        np.column_stack([_noisy(0.1), _noisy(1.0, 1e-2)]),  # columns that choose apart
    ],
    ids=["exact", "exact-ends", "noisy", "columns"],
)
def test_a_plan_refits_its_own_data_to_the_same_bits(y: np.ndarray) -> None:
    auto = ThirdDerivativeEstimator().fit(X, y)
    plan = auto.plan_
    assert isinstance(plan, Plan)
    again = ThirdDerivativeEstimator(h=plan).fit(X, y)
    q = np.linspace(0.0, 2.0, 137)
    np.testing.assert_array_equal(again.predict(q), auto.predict(q))
    np.testing.assert_array_equal(again.degree_, auto.degree_)
    np.testing.assert_array_equal(again.h_, auto.h_)


def test_the_plan_is_in_the_report_with_its_reasons() -> None:
    y = _noisy(0.5)
    y[[100, 300]] += 0.5  # two gross outliers
    est = ThirdDerivativeEstimator().fit(X, y)
    summary = est.report_["plan"]
    assert summary["groups"][0]["kind"] == "local"
    assert summary["span"] == [0.0, 2.0]
    assert any(r.startswith("outliers: 2 samples clipped") for r in summary["reasons"])
    assert summary["noise_std"][0] == pytest.approx(1e-3, rel=0.2)
    h = est.plan_.h_at([0.5, 1.0])
    assert h.shape == (2, 1) and np.all(h > 0)
    exact = ThirdDerivativeEstimator().fit(X, np.sin(3 * X))  # the ends chose apart
    ends = exact.bandwidth_.ends
    h_at = exact.plan_.h_at([0.0, 1.0, 2.0])[:, 0]
    np.testing.assert_allclose(h_at, [ends.h, exact.h_, ends.h], rtol=1e-14)
    np.testing.assert_array_equal(exact.plan_.degree_at([0.0, 1.0])[:, 0], [ends.degree, 8])
    assert "regions" in repr(exact.plan_) and exact.report_["plan"]["noise_std"] == [0.0]
    assert ThirdDerivativeEstimator(h=0.2).fit(X, np.sin(3 * X)).plan_ is None


def test_another_series_reads_its_own_noise_and_skips_the_choice(monkeypatch) -> None:
    first = ThirdDerivativeEstimator().fit(X, _noisy(0.2))

    def refuse(*args: object, **kwargs: object) -> None:
        raise AssertionError("the choice ran again")

    monkeypatch.setattr(plan_module, "select_local_lepskii", refuse)
    monkeypatch.setattr(plan_module, "_select_1d", refuse)
    other = ThirdDerivativeEstimator(h=first.plan_).fit(X, _noisy(1.4, 3e-3))
    assert other.noise_std_ == pytest.approx(3e-3, rel=0.2)  # its own noise, not the plan's
    assert other.report_["plan"]["reasons"][-1] == "choice: from the plan passed as h"
    truth = -27 * np.cos(3 * X + 1.4)
    inner = slice(60, -60)
    error = np.mean(np.abs(other.predict(X)[inner] - truth[inner])) / np.mean(np.abs(truth))
    assert error < 0.05


def test_one_choice_serves_any_number_of_columns_and_the_pandas_face() -> None:
    exact = ThirdDerivativeEstimator().fit(X, np.sin(3 * X))
    y = np.column_stack([np.sin(3 * X), np.cos(3 * X), X**3])
    est = ThirdDerivativeEstimator(h=exact.plan_).fit(X, y)
    out = est.predict(np.array([1.0]))
    np.testing.assert_allclose(out[0], [-27 * np.cos(3.0), 27 * np.sin(3.0), 6.0], rtol=1e-7)
    frame = pd.DataFrame({"t": X, "y": np.sin(3 * X)})
    d3 = third_derivative(frame, x="t", h=exact.plan_)
    np.testing.assert_allclose(d3.to_numpy()[300], -27 * np.cos(3 * X[300]), rtol=1e-7)
    assert clone(ThirdDerivativeEstimator(h=exact.plan_)).get_params()["h"].groups


def test_a_plan_refuses_what_it_cannot_serve() -> None:
    noisy = ThirdDerivativeEstimator().fit(X, np.column_stack([_noisy(0.1), _noisy(1.0, 1e-2)]))
    plan = noisy.plan_
    assert len(plan.groups) == 2
    with pytest.raises(ValueError, match=r"made on x in \[0, 2\]; these data span \[0, 3\]"):
        ThirdDerivativeEstimator(h=plan).fit(np.linspace(0, 3, 600), np.zeros((600, 2)))
    with pytest.raises(ValueError, match="made for 2 columns that chose differently; y has 1"):
        ThirdDerivativeEstimator(h=plan).fit(X, _noisy(0.0))
    with pytest.raises(ValueError, match="leave degree='auto', got 6"):
        ThirdDerivativeEstimator(h=plan, degree=6).fit(X, np.zeros((600, 2)))
    with pytest.raises(ValueError, match="h=Plan is for scheme='corrected'"):
        ThirdDerivativeEstimator(h=plan, scheme="trapezoid").fit(X, _noisy(0.0))
    with pytest.raises(ValueError, match="h=Plan is for 1-D data; got 2-D X"):
        ThirdDerivativeEstimator(h=plan).fit(RNG.uniform(size=(400, 2)), np.zeros(400))


def test_a_few_points_plan_is_the_polynomial_through_them() -> None:
    x = np.linspace(0.0, 1.0, 9)
    est = ThirdDerivativeEstimator().fit(x, x**4)
    assert est.plan_.groups[0].kind == "few"
    again = ThirdDerivativeEstimator(h=est.plan_).fit(x, x**5)
    np.testing.assert_allclose(again.predict(np.array([0.5])), [60 * 0.25], rtol=1e-8)
    with pytest.raises(ValueError, match=r"made on x in \[0, 1\]; these data span \[0, 5\]"):
        ThirdDerivativeEstimator(h=est.plan_).fit(5 * x, x**5)
