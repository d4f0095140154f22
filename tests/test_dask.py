"""sph3learn.dask on a real cluster: a ``distributed.LocalCluster`` of 2 worker processes.

Every result is compared with the in-memory face it scales out (estimator,
transformer, pandas groupby) at 1e-12 relative to ``max |f'''|``.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

dask = pytest.importorskip("dask")
distributed = pytest.importorskip("distributed")
import dask.array as da  # noqa: E402
import dask.dataframe as dd  # noqa: E402
import pandas as pd  # noqa: E402

from sph3learn import (  # noqa: E402
    ThirdDerivativeEstimator,
    ThirdDerivativeTransformer,
    third_derivative,
)
from sph3learn.dask import (  # noqa: E402
    HaloError,
    ParallelTransformer,
    PointCloudEstimator,
    SortedSeriesEstimator,
    fit_predict_frame,
    groupby_third_derivative,
    third_derivative_grid,
)
from sph3learn.exceptions import Sph3learnWarning  # noqa: E402

RTOL = 1e-12


def rel(a, b):
    return float(np.max(np.abs(np.asarray(a) - np.asarray(b))) / np.max(np.abs(b)))


@pytest.fixture(scope="module")
def client():
    cluster = distributed.LocalCluster(
        n_workers=2, processes=True, threads_per_worker=1, dashboard_address=None
    )
    c = distributed.Client(cluster)
    yield c
    c.close()
    cluster.close()


def test_import_sph3learn_does_not_import_dask():
    code = "import sys, sph3learn, sph3learn.dask; print('dask' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def iid(n, seed=0):
    x = np.sort(np.random.default_rng(seed).uniform(0.0, 1.0, n))
    return x, np.sin(2 * np.pi * x)


# ------------------------------------------------------------------ 1-D sorted series
@pytest.mark.parametrize("params", [{"h": 0.01}, {}], ids=["fixed-h", "defaults"])
def test_series_equals_in_memory(client, params):
    x, y = iid(100_000)
    ref = ThirdDerivativeEstimator(**params).fit(x, y)
    est = SortedSeriesEstimator(**params).fit(da.from_array(x, chunks=12_500), y)
    assert est.sample_step_ == 1  # the choice saw every particle
    assert est.estimator_.h_ == ref.h_ and est.estimator_.degree_ == ref.degree_
    out = est.predict().compute()
    assert out.shape == x.shape
    assert rel(out, ref.predict(x)) <= RTOL
    # queries at the partitions' edges, just inside the halos, and the data's ends
    edges = est.first_[1:]
    q = np.concatenate([edges, np.nextafter(edges, -np.inf), edges + 0.5 * est.halo_,
                        edges - 0.99 * est.halo_, [x[0], x[-1]]])  # fmt: skip
    assert rel(est.predict(q).compute(), ref.predict(q)) <= RTOL


@pytest.mark.filterwarnings("ignore::sph3learn.exceptions.Sph3learnWarning")
def test_series_noisy_defaults_clip(client):
    rng = np.random.default_rng(3)
    x = np.sort(rng.uniform(0.0, 1.0, 10_000))
    y = np.sin(12 * np.pi * x) + 1e-3 * rng.normal(size=x.size)
    y[::997] += 0.05  # outliers: the default clip replaces them, per partition as in memory
    ref = ThirdDerivativeEstimator().fit(x, y)
    assert not np.array_equal(ref.scheme_.particles.f[:, 0], y)  # the in-memory fit clipped
    expect = ref.predict(x)
    est = SortedSeriesEstimator().fit(da.from_array(x, chunks=2500), da.from_array(y, chunks=2500))
    assert est.clip_ is not None and est.halo_ < 0.25  # halos of neighbours, not everything
    assert rel(est.predict().compute(), expect) <= RTOL


def test_series_duplicates_across_chunks(client):
    x, _ = iid(60_000, seed=1)
    x = np.sort(np.r_[x, x[::7]])  # ties, some split by a chunk boundary
    y = np.exp(x)
    ref = ThirdDerivativeEstimator(h=0.02).fit(x, y)
    est = SortedSeriesEstimator(h=0.02).fit(da.from_array(x, chunks=7001), y)
    assert est.n_ == ref.particles_.n
    assert rel(est.predict().compute(), ref.predict(x)) <= RTOL


def test_series_bad_input():
    x, y = iid(1000)
    with pytest.raises(ValueError, match="sorted"):
        SortedSeriesEstimator(h=0.1).fit(da.from_array(x[::-1].copy(), chunks=100), y)
    shuffled = x.copy()
    shuffled[[100, 250]] = shuffled[[250, 100]]  # unsorted across a chunk boundary
    with pytest.raises(ValueError, match="sorted"):
        SortedSeriesEstimator(h=0.1).fit(da.from_array(shuffled, chunks=200), y)
    with pytest.raises(ValueError, match="NaN"):
        SortedSeriesEstimator(h=0.1).fit(da.from_array(x, chunks=100), np.r_[np.nan, y[1:]])
    with pytest.raises(ValueError, match="corrected"):
        SortedSeriesEstimator(scheme="simpson")
    est = SortedSeriesEstimator(h=0.1).fit(da.from_array(x, chunks=100), y)
    with pytest.raises(ValueError, match="extrapolates"):
        est.predict([1.5])


def test_series_halo_too_small_is_an_error_not_a_number():
    x, y = iid(20_000)
    est = SortedSeriesEstimator(h=0.01).fit(da.from_array(x, chunks=2000), y)
    est.halo_ = 0.5 * 0.01  # a third of the window's reach
    with pytest.raises(HaloError, match="halo"):
        est.predict().compute(scheduler="sync")


@pytest.mark.slow
@pytest.mark.parametrize("params", [{"h": 0.002}, {}], ids=["fixed-h", "defaults"])
def test_series_equals_in_memory_1e6(client, params):
    x, y = iid(1_000_000)
    ref = ThirdDerivativeEstimator(**params).fit(x, y)
    est = SortedSeriesEstimator(**params).fit(da.from_array(x, chunks=125_000), y)
    assert rel(est.predict().compute(), ref.predict(x)) <= RTOL
    q = np.concatenate([est.first_[1:], est.first_[1:] - 0.99 * est.halo_])
    assert rel(est.predict(q).compute(), ref.predict(q)) <= RTOL


# ------------------------------------------------------------------ gridded arrays
@pytest.mark.parametrize(
    "params",
    [
        {"h": 0.05},
        {},
        {"scheme": "simpson", "boundary": "corrected"},
        {"scheme": "trapezoid", "boundary": "corrected"},
    ],
    ids=["fixed-h", "defaults", "simpson-corrected-ends", "trapezoid"],
)
def test_grid_along_axis_equals_transformer(client, params):
    x = np.linspace(0.0, 2.0, 3000)
    F = np.sin(3 * x)[:, None] * np.cos(np.arange(12.0))[None, :] + np.exp(x)[:, None]
    A = da.from_array(F, chunks=(500, 6))  # chunked along the derivative axis
    out = third_derivative_grid(A, x, axis=0, **params)
    assert out.chunks == A.chunks
    values = out.compute()
    tr = ThirdDerivativeTransformer(x=x, **params).fit(F.T)
    expect = tr.transform(F.T).T
    finite = np.isfinite(expect)
    assert np.array_equal(np.isfinite(values), finite)
    assert rel(values[finite], expect[finite]) <= RTOL


def test_grid_other_axis_and_nan(client):
    x = np.linspace(0.0, 1.0, 800)
    F = np.outer(np.arange(1.0, 5.0), x**4)
    F[2, 400] = np.nan
    A = da.from_array(F, chunks=(2, 200))
    with pytest.raises(ValueError, match="NaN"):
        third_derivative_grid(A, x, axis=1, h=0.04, degree=6).compute()
    out = third_derivative_grid(A, x, axis=1, h=0.04, degree=6, nan_policy="omit")
    tr = ThirdDerivativeTransformer(x=x, h=0.04, degree=6, nan_policy="omit").fit(F)
    expect = tr.transform(F)
    values = out.compute()
    assert np.array_equal(np.isnan(values), np.isnan(expect)) and np.isnan(values).any()
    ok = ~np.isnan(expect)
    assert rel(values[ok], expect[ok]) <= RTOL
    np.testing.assert_allclose(values[0, 100:700], 24 * x[100:700], rtol=1e-8)


def test_grid_chunks_smaller_than_depth():
    x = np.linspace(0.0, 1.0, 400)
    with pytest.raises(ValueError, match="overlap depth"):
        third_derivative_grid(da.from_array(np.sin(x)[None, :], chunks=(1, 10)), x, h=0.1)
    with pytest.raises(ValueError, match="increasing"):
        third_derivative_grid(da.from_array(np.sin(x)[None, :]), x[::-1], h=0.1)


# ------------------------------------------------------------------ N-D point clouds
def cloud(n, d, seed=0):
    X = np.random.default_rng(seed).uniform(0.0, 1.0, (n, d))
    return X, np.sin(2 * X[:, 0]) * np.cos(3 * X[:, 1]) + X[:, -1] ** 2


@pytest.mark.parametrize(
    "d, params, cells",
    [(2, {}, (2, 2)), (2, {"h": 0.05, "degree": 3}, (3, 1)), (3, {"degree": 3}, (2, 1, 1))],
    ids=["2d-defaults", "2d-ball", "3d-knn"],
)
def test_cloud_equals_in_memory(client, d, params, cells):
    X, y = cloud(12_000 if d == 2 else 6000, d)
    ref = ThirdDerivativeEstimator(**params).fit(X, y)
    est = PointCloudEstimator(cells=cells, **params).fit(
        da.from_array(X, chunks=(2500, d)), da.from_array(y, chunks=2500)
    )
    out = est.predict()
    assert out.chunks[0] == da.from_array(X, chunks=(2500, d)).chunks[0]  # the input's rows
    assert rel(out.compute(), ref.predict(X)) <= RTOL


def test_cloud_from_parquet(client, tmp_path):
    X, y = cloud(12_000, 2, seed=5)
    pdf = pd.DataFrame({"x": X[:, 0], "y": X[:, 1], "f": y})
    dd.from_pandas(pdf, npartitions=4).to_parquet(tmp_path / "cloud")
    df = dd.read_parquet(tmp_path / "cloud")
    out = fit_predict_frame(df, ["x", "y"], "f", cells=(2, 2)).compute()
    ref = ThirdDerivativeEstimator().fit(X, y).predict(X)
    assert rel(out.to_numpy(), ref) <= RTOL
    assert out.index.equals(df.index.compute())


def test_cloud_halo_too_small():
    X, y = cloud(5000, 2)
    est = PointCloudEstimator(cells=(2, 2), degree=3).fit(da.from_array(X, chunks=(1000, 2)), y)
    est.halo_ = 0.2 * est.halo_
    with pytest.raises(HaloError):
        est.predict().compute(scheduler="sync")


@pytest.mark.slow
@pytest.mark.parametrize(
    "params, tol",
    [({}, RTOL), ({"h": 0.05, "degree": 3}, 1e-11)],
    ids=["defaults-knn", "ball"],
)
def test_cloud_3d_2e5_equals_in_memory(client, params, tol):
    # measured: K nearest (defaults, K = 118, degree 5) 0.0; a ball 2.2e-12 at 12 of 2e5
    # points: a cell's KD-tree lists a ball's neighbours in another order (docs/dask.md)
    X, y = cloud(200_000, 3, seed=2)
    ref = ThirdDerivativeEstimator(**params).fit(X, y).predict(X)
    est = PointCloudEstimator(cells=(2, 2, 2), **params).fit(
        da.from_array(X, chunks=(50_000, 3)), da.from_array(y, chunks=50_000)
    )
    assert rel(est.predict().compute(), ref) <= tol


# ------------------------------------------------------------------ many series
def test_groupby_equals_pandas_face(client):
    rng = np.random.default_rng(4)
    frames = []
    for key in range(12):
        t = np.sort(rng.uniform(0.0, 1.0, 80))
        frames.append(pd.DataFrame({"id": key, "t": t, "pos": np.sin((key + 1) * t) + t**3}))
    pdf = pd.concat(frames, ignore_index=True)
    expect = third_derivative(pdf.groupby("id")[["pos"]], x="t")
    ddf = dd.from_pandas(pdf.sample(frac=1.0, random_state=0), npartitions=3)  # series split
    out = groupby_third_derivative(ddf, "id", "t", "pos").compute().sort_index()
    assert out.index.equals(expect.index)
    assert rel(out["pos"], expect["pos"]) <= RTOL


def test_parallel_transformer_rows(client):
    x = np.linspace(0.0, 1.0, 120)
    rng = np.random.default_rng(6)
    rows = np.sin(np.outer(rng.uniform(1, 3, 500), x)) + 1e-4 * rng.normal(size=(500, 120))
    pt = ParallelTransformer(ThirdDerivativeTransformer(x=x, h=0.2, degree=5)).fit(
        da.from_array(rows, chunks=(100, 120))
    )
    out = pt.transform(da.from_array(rows, chunks=(64, 60))).compute()
    expect = ThirdDerivativeTransformer(x=x, h=0.2, degree=5).fit(rows).transform(rows)
    assert np.array_equal(out, expect)


# ------------------------------------------------------------------ a worker killed
def test_worker_killed_mid_computation(client):
    x, y = iid(300_000, seed=9)
    ref = ThirdDerivativeEstimator(h=0.004).fit(x, y).predict(x)
    est = SortedSeriesEstimator(h=0.004).fit(da.from_array(x, chunks=10_000), y)
    pids = client.run(os.getpid)
    future = client.compute(est.predict())
    victim = None
    for _ in range(10_000):  # until a worker is busy with a partition
        busy = [w for w, tasks in client.processing().items() if tasks]
        if busy and not future.done():
            victim = busy[0]
            break
        time.sleep(0.005)
    assert victim is not None
    os.kill(pids[victim], signal.SIGKILL)
    out = future.result()
    assert not np.any(np.isnan(out)) and out.shape == x.shape
    assert rel(out, ref) <= RTOL
    assert victim not in client.scheduler_info()["workers"]  # the killed worker was replaced


# ------------------------------------------------------------------ one model for every face
GAP_X = np.r_[np.arange(201) * 0.005, 1.3 + np.arange(201) * 0.005]  # a gap of 60 spacings


def _sph3_warnings(run):
    with pytest.warns(Sph3learnWarning) as caught:
        run()
    return [w for w in caught if issubclass(w.category, Sph3learnWarning)]


def test_faces_issue_the_models_warnings_at_the_caller():
    y = np.sin(3 * GAP_X)
    with pytest.warns(Sph3learnWarning) as caught:
        ThirdDerivativeEstimator(h=0.25, degree=5).fit(GAP_X, y)
    expect = [str(w.message) for w in caught]
    assert len(expect) == 1 and "gap(s) that the local fits reach across" in expect[0]
    runs = {
        "sorted": lambda: SortedSeriesEstimator(h=0.25, degree=5).fit(
            da.from_array(GAP_X, chunks=200), y
        ),
        "grid": lambda: third_derivative_grid(
            da.from_array(y, chunks=402), GAP_X, h=0.25, degree=5
        ),
    }
    for name, run in runs.items():
        shown = _sph3_warnings(run)
        assert [str(w.message) for w in shown] == expect, name
        assert all(w.filename == __file__ for w in shown), name  # the caller's line


def test_model_is_fitted_as_every_face_fits_it_and_pickles():
    import pickle

    from sph3learn.dask._partition import light, shipped
    from sph3learn.schemes import Model

    x, y = iid(4000, seed=2)
    est = SortedSeriesEstimator(h=0.02, degree=5).fit(da.from_array(x, chunks=1000), y)
    ref = ThirdDerivativeEstimator(h=0.02, degree=5).fit(x, y)
    assert isinstance(est.model_, Model) and est.estimator_.model_ is est.model_
    assert est.model_.report()["h"] == ref.report_["h"] == 0.02
    small = light(est.model_, est.frame_)
    back = pickle.loads(pickle.dumps(small))  # what every task receives
    assert back.particles.n <= 32 and back.params == est.model_.params
    token = dask.base.tokenize(shipped(est.model_, est.frame_))
    assert token == dask.base.tokenize(shipped(est.model_, est.frame_))  # deterministic
    # 1.7e-11 here: in memory predict(x[1000:2000]) itself differs from predict(x) by 1.4e-11
    # (the anchored path's batches of anchors), and each partition asks for its own rows
    assert rel(est.predict().compute(scheduler="sync"), ref.predict(x)) <= 1e-10


def test_grid_refuses_unknown_parameters_and_time_spans():
    x = np.linspace(0.0, 1.0, 100)
    a = da.from_array(np.sin(x)[None, :])
    with pytest.raises(TypeError, match="x_out"):
        third_derivative_grid(a, x, x_out=x)
    with pytest.raises(ValueError, match="time span"):
        third_derivative_grid(a, x, h="300ms", degree=5)
