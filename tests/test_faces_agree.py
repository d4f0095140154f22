"""One model for every face (issue 25): the same data give the same f''' everywhere.

The acceptance test of issue 25's must-shows.  Every face of sph3learn is
compared with ``ThirdDerivativeEstimator(...).fit(x, y).predict(x)`` on the
same data, to ``1e-10`` of the scale ``max |f'''|``:

* the estimator itself at other query sets (``predict(x[100:150])``, a
  10-point subset), against ``predict(x)`` at those points;
* ``third_derivative`` on a Series (its fast path at a fixed setting), on a
  DataFrame of two columns and on a groupby of two groups;
* ``ThirdDerivativeTransformer``, the CLI (``sph3learn.cli.main`` on a CSV),
  ``sph3learn.fields.derivative`` (one line and two lines), the xarray
  accessor, the PySINDy adapter, and Dask (``SortedSeriesEstimator`` at every
  particle and at queries, ``third_derivative_grid``) in memory; on a
  ``LocalCluster`` under ``@pytest.mark.slow``;

on four data sets, sin(3x) on [0, 2] with n = 400: a uniform grid, scattered
x (unsorted), duplicated x (60 repeated positions, unsorted) and a noisy grid
(noise 1e-3), at a fixed setting (h = 0.15, degree 5) and with the defaults.
With the defaults the second column / group / line (``2 y + 1``) is left out:
there each series makes its own choice (and ``fields`` one choice for the
lines of exact data), so only one series is compared.  ``fields`` runs with
``sample_lines=None`` (every line fitted) and Dask below its sampling
threshold (n = 400).

The faces that need sorted coordinates are given the data sorted by x (as
their docs ask) and their output is put back in the data's order; the
gridded faces (``fields``, xarray, PySINDy, ``third_derivative_grid``) need
strictly monotonic coordinates and are not run on duplicated x.

Each face's output is computed once per data set and setting (module-scoped
cache), so the comparisons are cheap.  A combination that misses the target
today is ``xfail(strict=True)`` with the difference measured when this was
written; when the code is fixed the marker must go (the project's
``xfail_strict``).

Also here: a fit that reaches across a gap warns on every face that shows
warnings with the estimator's words, and the transformer on datetime x agrees
with ``third_derivative`` and states its unit.
"""

from __future__ import annotations

import contextlib
import io
import warnings
from collections.abc import Callable
from typing import Any

import numpy as np
import pandas as pd
import pytest

from sph3learn import ThirdDerivativeEstimator, ThirdDerivativeTransformer, third_derivative
from sph3learn.cli import main as cli_main
from sph3learn.exceptions import Sph3learnWarning
from sph3learn.fields import derivative as field_derivative

N = 400
FIXED = {"h": 0.15, "degree": 5}
SETTINGS = {"fixed": FIXED, "defaults": {}}
TARGET = 1e-10
"""Issue 25: faces agree to rounding, at most this fraction of max |f'''|."""
SUBSET = slice(100, 150)
TEN = np.arange(5, N, 40)  # 10 queries spread over the range, fewer than the grid filter's 64


def _datasets() -> dict[str, tuple[np.ndarray, np.ndarray]]:
    rng = np.random.default_rng(25)
    grid = np.linspace(0.0, 2.0, N)
    scattered = rng.uniform(0.0, 2.0, N)
    scattered[:2] = 0.0, 2.0
    rng.shuffle(scattered)
    base = np.sort(rng.uniform(0.0, 2.0, N - 60))
    base[[0, -1]] = 0.0, 2.0
    duplicated = np.concatenate([base, rng.choice(base[1:-1], 60, replace=False)])
    rng.shuffle(duplicated)
    noisy = np.sin(3 * grid) + 1e-3 * rng.normal(size=N)
    return {
        "grid": (grid, np.sin(3 * grid)),
        "scattered": (scattered, np.sin(3 * scattered)),
        "duplicated": (duplicated, np.sin(3 * duplicated)),
        "noisy": (grid, noisy),
    }


DATA = _datasets()


# ------------------------------------------------------------------------------ the faces
# Each face maps (x, y, params, tmp_dir) to (values, rows): f''' at x[rows], in the data's order.
Face = Callable[[np.ndarray, np.ndarray, dict[str, Any], Any], tuple[np.ndarray, Any]]
ALL = slice(None)


def _sorted(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    order = np.argsort(x, kind="stable")
    back = np.empty_like(order)
    back[order] = np.arange(len(x))
    return order, back


def _line_params(params: dict[str, Any]) -> dict[str, Any]:
    return dict(params) if params else {"sample_lines": None}  # defaults: every line fitted


def est_subset(x, y, params, tmp):
    return ThirdDerivativeEstimator(**params).fit(x, y).predict(x[SUBSET]), SUBSET


def est_ten(x, y, params, tmp):
    return ThirdDerivativeEstimator(**params).fit(x, y).predict(x[TEN]), TEN


def frame_series(x, y, params, tmp):
    return third_derivative(pd.Series(y, index=x, name="y"), **params).to_numpy(), ALL


def frame_columns(x, y, params, tmp):
    out = third_derivative(pd.DataFrame({"a": y, "b": 2 * y + 1}, index=x), **params)
    if not params:
        return out["a"].to_numpy(), ALL
    return np.concatenate([out["a"], out["b"] / 2]), np.r_[: len(x), : len(x)]


def frame_groupby(x, y, params, tmp):
    n = len(x)
    df = pd.DataFrame({"g": np.repeat([0, 1], n), "t": np.r_[x, x], "y": np.r_[y, 2 * y + 1]})
    out = third_derivative(df.groupby("g")["y"], x="t", **params).to_numpy()
    if not params:
        return out[:n], ALL
    return np.concatenate([out[:n], out[n:] / 2]), np.r_[:n, :n]


def transformer(x, y, params, tmp):
    return ThirdDerivativeTransformer(x=x, **params).fit(y[None]).transform(y[None])[0], ALL


def cli(x, y, params, tmp):
    src, dst = tmp / "in.csv", tmp / "out.csv"
    pd.DataFrame({"x": x, "y": y}).to_csv(src, index=False)  # shortest repr: exact round trip
    argv = [str(src), "--x", "x", "--y", "y", "-o", str(dst), "--force", "-q"]
    for name, value in params.items():
        argv += [f"--{name}", str(value)]
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        status = cli_main(argv)
    assert status == 0, err.getvalue()
    return pd.read_csv(dst)["y_d3"].to_numpy(), ALL


def fields_line(x, y, params, tmp):
    order, back = _sorted(x)
    out = field_derivative(y[order], axis=0, x=x[order], **_line_params(params))
    return out[back], ALL


def fields_lines(x, y, params, tmp):
    order, back = _sorted(x)
    lines = np.stack([y[order], 2 * y[order] + 1])
    out = field_derivative(lines, axis=1, x=x[order], **params)
    return np.concatenate([out[0][back], out[1][back] / 2]), np.r_[: len(x), : len(x)]


def xarray_accessor(x, y, params, tmp):
    xr = pytest.importorskip("xarray")
    pytest.importorskip("sph3learn.xarray")
    order, back = _sorted(x)
    da = xr.DataArray(y[order], dims="x", coords={"x": x[order]})
    return da.sph3.third_derivative("x", **_line_params(params)).values[back], ALL


def pysindy(x, y, params, tmp):
    adapter = pytest.importorskip("sph3learn.pysindy")
    order, back = _sorted(x)
    method = adapter.SPHDerivative(d=3, axis=0, **_line_params(params))
    return method(y[order][:, None], x[order])[:, 0][back], ALL


def _dask_sorted(x, y, params, queries=None, scheduler="synchronous"):
    dask = pytest.importorskip("dask")
    da = pytest.importorskip("dask.array")
    from sph3learn.dask import SortedSeriesEstimator

    order, back = _sorted(x)
    with dask.config.set(scheduler=scheduler):
        est = SortedSeriesEstimator(**params).fit(
            da.from_array(x[order], chunks=200), da.from_array(y[order], chunks=200)
        )
        if queries is not None:
            return est.predict(queries).compute()
        return est.predict().compute()[back]


def _dask_grid(x, y, params, scheduler="synchronous"):
    dask = pytest.importorskip("dask")
    da = pytest.importorskip("dask.array")
    from sph3learn.dask import third_derivative_grid

    order, back = _sorted(x)
    # with the defaults the choice is made on the mean line: one line, so that it is y's
    lines = np.stack([y[order], 2 * y[order] + 1] if params else [y[order]])
    # at a fixed h: 2 chunks along x, overlapped; the defaults' weights may reach every sample
    chunks = (1, -(-len(x) // 2)) if params else (1, -1)
    with dask.config.set(scheduler=scheduler):
        out = third_derivative_grid(
            da.from_array(lines, chunks=chunks), x[order], axis=1, **params
        ).compute()
    if not params:
        return out[0][back], ALL
    return np.concatenate([out[0][back], out[1][back] / 2]), np.r_[: len(x), : len(x)]


def dask_sorted(x, y, params, tmp):
    return _dask_sorted(x, y, params), ALL


def dask_sorted_queries(x, y, params, tmp):
    return _dask_sorted(x, y, params, queries=x[SUBSET]), SUBSET


def dask_grid(x, y, params, tmp):
    return _dask_grid(x, y, params)


FACES: dict[str, Face] = {
    "estimator[100:150]": est_subset,
    "estimator-10-points": est_ten,
    "series": frame_series,
    "dataframe": frame_columns,
    "groupby": frame_groupby,
    "transformer": transformer,
    "cli": cli,
    "fields": fields_line,
    "fields-2-lines": fields_lines,
    "xarray": xarray_accessor,
    "pysindy": pysindy,
    "dask-sorted": dask_sorted,
    "dask-sorted-queries": dask_sorted_queries,
    "dask-grid": dask_grid,
}
GRIDDED = {"fields", "fields-2-lines", "xarray", "pysindy", "dask-grid"}
"""Faces that need strictly monotonic coordinates: no duplicated x."""
FIXED_ONLY = {"fields-2-lines"}
"""With the defaults the lines of exact data share one choice: not one series."""

# Cases that miss today, as max |face - predict(x)| / max |predict(x)|: none since 810b7c5.
# (Before 9a71fb8 the grid filter made predict(x) differ from other query sets by 2.8e-6
# exact, 3.9e-3 noisy; before 810b7c5 the transformer, fields, xarray, PySINDy and the Dask
# grid differed at the defaults on exact data by 2.8e-10 (grid) to 4.9e-9 (scattered) of
# scale, the grid's interior 30x over its rounding bound: its filter came from the queried
# nodes.)  Add an entry with its measured difference to mark a known miss.
KNOWN: dict[tuple[str, str, str], str] = {}


def _valid(setting: str, data: str, face: str) -> bool:
    if face in GRIDDED and data == "duplicated":
        return False  # repeated coordinates: refused by the gridded faces
    return not (face in FIXED_ONLY and setting == "defaults")


def _cases(faces: dict[str, Any], known: Callable[[tuple[str, str, str]], str | None]) -> list:
    cases = []
    for setting in SETTINGS:
        for data in DATA:
            for face in faces:
                if not _valid(setting, data, face.removeprefix("cluster-")):
                    continue
                reason = known((setting, data, face))
                marks = [pytest.mark.xfail(strict=True, reason=reason)] if reason else []
                cases.append(
                    pytest.param(setting, data, face, marks=marks, id=f"{setting}-{data}-{face}")
                )
    return cases


@pytest.fixture(scope="module")
def outputs(tmp_path_factory):
    """``get(setting, data, face)``: ``(predict(x), the face's values, their rows)``, once each."""
    cache: dict[tuple[str, ...], Any] = {}
    tmp = tmp_path_factory.mktemp("faces")

    def compute(key: tuple[str, ...], run: Callable[[], Any]) -> Any:
        if key not in cache:
            with warnings.catch_warnings():  # the warnings are tested below, not here
                warnings.simplefilter("ignore", Sph3learnWarning)
                cache[key] = run()
        return cache[key]

    def get(setting: str, data: str, face: str) -> tuple[np.ndarray, np.ndarray, Any]:
        x, y = DATA[data]
        params = SETTINGS[setting]
        ref, bound = compute((setting, data), lambda: _reference(x, y, params))
        values, rows = compute((setting, data, face), lambda: FACES[face](x, y, params, tmp))
        return ref, values, rows, bound

    return get


def _reference(x: np.ndarray, y: np.ndarray, params: dict[str, Any]) -> tuple[np.ndarray, Any]:
    """``predict(x)`` and its rounding bound ``eps sum_j |w_j| |f_j|`` per query."""
    est = ThirdDerivativeEstimator(**params).fit(x, y)
    weights = est.model_.weights(x[:, None]).matrix()  # over the rows of (x, y)
    return est.predict(x), np.finfo(float).eps * (abs(weights) @ np.abs(y))


def _relative(ref: np.ndarray, values: np.ndarray, rows: Any) -> float:
    assert np.all(np.isfinite(values))
    return float(np.max(np.abs(values - ref[rows])) / np.max(np.abs(ref)))


@pytest.mark.parametrize("setting, data, face", _cases(FACES, KNOWN.get))
def test_face_agrees_with_the_estimator(outputs, setting, data, face):
    """To ``TARGET`` of scale, or within the estimate's own rounding where that is larger.

    The defaults on exact data choose (h, degree) where rounding is as large as
    truncation (:mod:`sph3learn.selection.exact`), so two routes to the same
    numbers (moments or explicit weights, another summation order) differ by up
    to that rounding, ``eps sum_j |w_j||f_j|``: 2.6e-9 of scale at the grid's
    ends, 8.8e-8 on scattered x (measured at 810b7c5; the faces' differences
    were at most 0.49 of it; 1.03 since issue 26, :data:`ROUTES`).  Everywhere
    else the bound lies far below ``TARGET``.
    """
    ref, values, rows, bound = outputs(setting, data, face)
    assert values.shape == ref[rows].shape
    _assert_within(ref, values, rows, bound)


ROUTES = 2.0
"""Routes that compute the weights apart (moments, explicit weights, another summation
order) differ by their solves' rounding too: the bound ``eps sum_j |w_j||f_j|`` covers the
sum's alone, so two routes may differ by a small multiple of it (measured up to 1.03, the
PySINDy face on scattered defaults since issue 26's ends split)."""


def _assert_within(ref: np.ndarray, values: np.ndarray, rows: Any, bound: np.ndarray) -> None:
    allowed = np.maximum(TARGET * np.max(np.abs(ref)), ROUTES * bound[rows])
    assert np.all(np.abs(values - ref[rows]) <= allowed), _relative(ref, values, rows)


@pytest.mark.parametrize("setting", SETTINGS)
@pytest.mark.parametrize("data", ["grid", "scattered", "duplicated"])
def test_the_reference_is_near_the_truth(outputs, setting, data):
    """The faces are compared with an estimate that is itself right (exact data)."""
    ref, _, _, _ = outputs(setting, data, "estimator[100:150]")
    x, _ = DATA[data]
    truth = -27 * np.cos(3 * x)
    error = np.max(np.abs(ref - truth)) / 27
    # measured: 9.9e-3 / 9.7e-3 / 1.0e-2 at h = 0.15, degree 5 (grid / scattered /
    # duplicated; the ends dominate), 2.4e-10 / 7.2e-9 / 1.4e-10 with the defaults
    assert error < {"fixed": 2e-2, "defaults": 1e-7}[setting]


# ------------------------------------------------------------------ the gap warning
GAP_X = np.r_[np.arange(201) * 0.005, 1.3 + np.arange(201) * 0.005]  # a gap of 60 spacings
GAP_Y = np.sin(3 * GAP_X)
GAP_H = 0.25  # the fits next to the gap reach its other side


def _gap_message() -> str:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        ThirdDerivativeEstimator(h=GAP_H, degree=5).fit(GAP_X, GAP_Y)
    messages = [str(w.message) for w in caught if issubclass(w.category, Sph3learnWarning)]
    assert len(messages) == 1, messages
    return messages[0]


def _gap_cli(tmp) -> list[str]:
    src, dst = tmp / "gap.csv", tmp / "gap_out.csv"
    pd.DataFrame({"x": GAP_X, "y": GAP_Y}).to_csv(src, index=False)
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        status = cli_main([str(src), "--x", "x", "-o", str(dst), "--force", "-q",
                           "--h", str(GAP_H), "--degree", "5"])  # fmt: skip
    assert status == 0, err.getvalue()
    prefix = "sph3learn: warning: "
    return [line[len(prefix) :] for line in err.getvalue().splitlines() if line.startswith(prefix)]


def _gap_xarray(tmp) -> None:
    xr = pytest.importorskip("xarray")
    pytest.importorskip("sph3learn.xarray")
    da = xr.DataArray(GAP_Y, dims="x", coords={"x": GAP_X})
    da.sph3.third_derivative("x", h=GAP_H, degree=5)


def _gap_dask_sorted(tmp) -> None:
    _dask_sorted(GAP_X, GAP_Y, {"h": GAP_H, "degree": 5})


def _gap_dask_grid(tmp) -> None:
    _dask_grid(GAP_X, GAP_Y, {"h": GAP_H, "degree": 5})


GAP_FACES: dict[str, Callable[[Any], Any]] = {
    "series": lambda tmp: third_derivative(pd.Series(GAP_Y, index=GAP_X), h=GAP_H, degree=5),
    "series-return-std": lambda tmp: third_derivative(
        pd.Series(GAP_Y, index=GAP_X), h=GAP_H, degree=5, return_std=True
    ),
    "groupby": lambda tmp: third_derivative(
        pd.DataFrame({"g": 0, "t": GAP_X, "y": GAP_Y}).groupby("g")["y"], x="t", h=GAP_H, degree=5
    ),
    "transformer": lambda tmp: ThirdDerivativeTransformer(x=GAP_X, h=GAP_H, degree=5).fit(
        GAP_Y[None]
    ),
    "fields": lambda tmp: field_derivative(GAP_Y, x=GAP_X, h=GAP_H, degree=5),
    "xarray": _gap_xarray,
    "cli": _gap_cli,
    "dask-sorted": _gap_dask_sorted,
    "dask-grid": _gap_dask_grid,
}
GAP_KNOWN: dict[str, str] = {}
"""Faces that miss the gap warning, with why: none since the faces fit through the model
(before: the Series and groupby fast path, fields and xarray at a fixed h, and the CLI were
silent, measured at 75546d7 and c9df6f0)."""


@pytest.mark.parametrize(
    "face",
    [
        pytest.param(
            face,
            marks=[pytest.mark.xfail(strict=True, reason=GAP_KNOWN[face])]
            if face in GAP_KNOWN
            else [],
        )
        for face in GAP_FACES
    ],
)
def test_a_fit_across_a_gap_warns_with_the_estimator_words(face, tmp_path):
    message = _gap_message()
    assert "gap(s) that the local fits reach across" in message and "60x the median" in message
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        printed = GAP_FACES[face](tmp_path)
    if face == "cli":
        shown = printed
    else:
        shown = [str(w.message) for w in caught if issubclass(w.category, Sph3learnWarning)]
    assert message in shown


# ------------------------------------------------------------------ time on the transformer
T = pd.date_range("2024-05-01", periods=N, freq="200ms", tz="UTC")
SECONDS = np.arange(N) * 0.2
T_Y = np.sin(SECONDS / 10)


@pytest.mark.parametrize(
    "unit, params",
    [
        (None, {"h": 6.0, "degree": 5}),
        (None, {"h": "6s", "degree": 5}),
        ("ms", {"h": 6000.0, "degree": 5}),
        (None, {}),
    ],
    ids=["h-in-seconds", "h-a-time-span", "unit-ms", "defaults"],
)
def test_transformer_on_datetime_x_agrees_with_third_derivative(unit, params):
    tr = ThirdDerivativeTransformer(x=T, unit=unit, **params).fit(T_Y[None])
    out = tr.transform(T_Y[None])[0]
    ref = third_derivative(pd.Series(T_Y, index=T), unit=unit, **params).to_numpy()
    scale = np.max(np.abs(ref))
    assert np.max(np.abs(out - ref)) <= 1e-8 * scale
    assert tr.unit_ == (unit or "s")  # the transformer states its unit: f''' per unit_**3
    per = {None: 1.0, "ms": 1e-9}[unit]  # (1 ms)^3 = 1e-9 s^3
    truth = -np.cos(SECONDS / 10) / 1000 * per
    # and in the right unit (a wrong one is off by powers of 1e3); measured 3.3e-2 at the ends
    assert np.max(np.abs(ref - truth)) < 0.1 * np.max(np.abs(truth))


# ------------------------------------------------------------------ Dask on a LocalCluster
CLUSTER_FACES = {"cluster-dask-sorted": "dask-sorted", "cluster-dask-grid": "dask-grid"}


@pytest.fixture(scope="module")
def client():
    distributed = pytest.importorskip("distributed")
    cluster = distributed.LocalCluster(
        n_workers=2, processes=True, threads_per_worker=1, dashboard_address=None
    )
    c = distributed.Client(cluster)
    yield c
    c.close()
    cluster.close()


@pytest.mark.slow
@pytest.mark.parametrize(
    "setting, data, face",
    _cases(CLUSTER_FACES, lambda key: KNOWN.get((key[0], key[1], CLUSTER_FACES[key[2]]))),
)
def test_dask_on_a_local_cluster_agrees_with_the_estimator(client, outputs, setting, data, face):
    ref, _, _, bound = outputs(setting, data, "estimator[100:150]")
    x, y = DATA[data]
    params = SETTINGS[setting]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", Sph3learnWarning)
        if face == "cluster-dask-sorted":
            values, rows = _dask_sorted(x, y, params, scheduler=None), ALL
        else:
            values, rows = _dask_grid(x, y, params, scheduler=None)
    _assert_within(ref, values, rows, bound)


# ------------------------------------------------------------------ earlier cases
def _three_faces(x, y, **params):
    est = ThirdDerivativeEstimator(**params).fit(x, y).predict(x)
    frame = third_derivative(pd.Series(y, index=x), **params).to_numpy()
    trans = ThirdDerivativeTransformer(x=x, **params).fit(y[None, :]).transform(y[None, :])[0]
    return est, frame, trans


def _assert_agree(est, frame, trans, floor=0.0):
    scale = np.max(np.abs(est))
    assert np.max(np.abs(frame - est)) <= max(1e-10 * scale, floor)
    assert np.max(np.abs(trans - est)) <= max(1e-10 * scale, floor)


def test_duplicated_noisy_x():
    rng = np.random.default_rng(7)
    base = rng.uniform(0, 1, 60)
    x = np.concatenate([base, rng.choice(base, 20)])  # 20 repeated positions
    y = np.sin(2 * np.pi * x) + 1e-2 * rng.normal(size=len(x))
    est, frame, trans = _three_faces(x, y, h=0.2, degree=4)
    _assert_agree(est, frame, trans)
    # the estimator weights merged duplicates by their counts: the face must too
    # (the review measured a 10% difference when the faces averaged with equal weights)
    assert np.max(np.abs(est)) > 10


def test_thinned_exact_windows_n_3e4():
    rng = np.random.default_rng(3)
    x = np.sort(rng.uniform(0, 1, 30_000))
    y = np.sin(2 * np.pi * x)
    model = ThirdDerivativeEstimator().fit(x, y)
    parts = getattr(model.scheme_, "parts", [model.scheme_])  # the ends may have their own
    assert all(part.max_neighbours is not None for part in parts)  # windows are thinned here
    est, frame, trans = _three_faces(x, y)
    # the ends' own part (a one-sided degree-8 window of 36 particles at the last x) has a
    # rounding bound eps sum|w||f| of 2.5e-7 there (1e-9 of scale); its weights and its
    # fit differ by 1.5e-7
    _assert_agree(est, frame, trans, floor=1e-9 * np.max(np.abs(est)))
    truth = -((2 * np.pi) ** 3) * np.cos(2 * np.pi * x)
    assert np.max(np.abs(est - truth)) < 1e-6 * np.max(np.abs(truth))


def test_defaults_on_noisy_data():
    rng = np.random.default_rng(11)
    x = np.sort(rng.uniform(0, 1, 400))
    y = np.sin(2 * np.pi * x) + 1e-3 * rng.normal(size=len(x))
    est, frame, trans = _three_faces(x, y)
    _assert_agree(est, frame, trans)


@pytest.mark.parametrize("scheme", ["trapezoid", "simpson"])
def test_gridded_weights_equal_predict(scheme):
    x = np.linspace(0, 1, 101)
    y = np.exp(x)
    est, frame, trans = _three_faces(x, y, scheme=scheme, boundary="corrected")
    # a fixed stencil's own rounding floor, eps sum|c_s| max|f| (about 1e-9 here):
    # the slicing fast path and the sparse product sum in different orders
    h = {"trapezoid": 2, "simpson": 4}[scheme] * 0.01
    coef = {"trapezoid": 24.0, "simpson": 4.0 / 3.0 * 38.0}[scheme] / h**3
    floor = 4 * np.finfo(float).eps * coef * np.max(np.abs(y))
    assert floor < 1e-8
    _assert_agree(est, frame, trans, floor)


def test_failed_refit_keeps_the_fitted_model():
    x = np.linspace(0, 1, 50)
    est = ThirdDerivativeEstimator(scheme="simpson").fit(x, x**3)
    before = est.predict(x[10:20])
    with pytest.raises(ValueError, match="needs particles on a uniform grid"):
        est.fit(x + 0.001 * np.sin(40 * x), x**3)  # off-grid: no 4 dx to take
    np.testing.assert_array_equal(est.predict(x[10:20]), before)
    assert est.h_ == pytest.approx(4 / 49)


def test_set_params_after_fit_needs_a_refit():
    x = np.linspace(0, 1, 50)
    est = ThirdDerivativeEstimator(scheme="trapezoid").fit(x, np.exp(x))
    before = est.predict(x[5:-5])
    est.set_params(scheme="cspm")  # read from scheme_, not from the parameters
    np.testing.assert_array_equal(est.predict(x[5:-5]), before)
