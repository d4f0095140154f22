"""Many series (issue 15, item 5): groupby, n_jobs across series, progress, warnings once;
the worker processes bounded by the series and the cores (issue 25)."""

import io
import sys
import warnings

import numpy as np
import pandas as pd
import pytest

from sph3learn import Sph3learnWarning, batch, third_derivative
from sph3learn import progress as progress_module
from sph3learn.batch import derivative_columns, weight_matrix


def trajectories(groups=8, n=60, seed=0, shuffle=True, shared_x=False, duplicates=False):
    """Noisy sin trajectories with their own irregular x, keys out of order, rows shuffled."""
    rng = np.random.default_rng(seed)
    keys = [f"g{k}" for k in rng.permutation(groups)]  # unsorted group keys
    grid = np.linspace(0.0, 6.0, n)
    parts = []
    for j, key in enumerate(keys):
        t = grid if shared_x else np.sort(rng.uniform(0.0, 6.0, n))
        if duplicates:
            t = np.r_[t[:-2], t[-4:-2]]  # two repeated positions
        pos = (1 + j) * np.sin(t) + 1e-3 * rng.standard_normal(n)
        parts.append(pd.DataFrame({"traj": key, "t": t, "pos": pos, "vel": np.cos(t) * (1 + j)}))
    df = pd.concat(parts, ignore_index=True)
    if shuffle:
        df = df.sample(frac=1.0, random_state=seed)
    return df.set_axis(pd.Index(1000 + np.arange(len(df)) * 3, name="row"))


@pytest.fixture
def pools(monkeypatch):
    """Spread any work over processes: the series here are too small to pay a pool's start-up
    (batch.WORK_PER_WORKER), and the process path is what these tests check."""
    monkeypatch.setattr(batch, "WORK_PER_WORKER", 1e-9)


def quiet(func, *args, **kwargs):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", Sph3learnWarning)
        return func(*args, **kwargs)


def test_groupby_n_jobs_2_equals_serial_and_each_group_alone(pools):
    df = trajectories(groups=6)
    gb = df.groupby("traj")["pos"]
    serial = quiet(third_derivative, gb, x="t")
    parallel = quiet(third_derivative, gb, x="t", n_jobs=2)
    scale = float(np.abs(serial).max())
    assert scale > 0.5  # f''' of k sin(t) is of order k
    np.testing.assert_allclose(parallel.to_numpy(), serial.to_numpy(), rtol=1e-12, atol=1e-12)
    assert parallel.index.equals(df.index) and parallel.name == "pos"
    assert parallel.attrs["sph3learn"] == serial.attrs["sph3learn"]
    for key, part in df.groupby("traj"):  # each group as third_derivative fits it alone
        alone = quiet(third_derivative, pd.Series(part["pos"].to_numpy(), index=part["t"]))
        mine = parallel.loc[part.index].to_numpy()
        np.testing.assert_allclose(mine, alone.to_numpy(), rtol=1e-12)
        assert parallel.attrs["sph3learn"][key]["pos"]["h"] == alone.attrs["sph3learn"][0]["h"]


def test_bands_and_data_frame_columns_with_n_jobs_2(pools):
    df = trajectories(groups=3, n=50)
    gb = df.groupby("traj")[["t", "pos", "vel"]]
    d3, std = quiet(third_derivative, gb, x="t", return_std=True, n_jobs=2)
    ref, ref_std = quiet(third_derivative, gb, x="t", return_std=True)
    assert list(d3.columns) == ["pos", "vel"] and d3.index.equals(df.index)
    np.testing.assert_allclose(d3.to_numpy(), ref.to_numpy(), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(std.to_numpy(), ref_std.to_numpy(), rtol=1e-12)
    assert np.all(std["pos"] > 1e-4) and np.all(std["vel"] < 1e-6)  # vel is noise-free
    wide = pd.DataFrame(np.sin(np.linspace(0, 6, 80))[:, None] * np.arange(1.0, 5.0))
    wide.index = np.linspace(0, 6, 80)
    cols = quiet(third_derivative, wide, n_jobs=2)
    ref = quiet(third_derivative, wide)
    np.testing.assert_allclose(cols.to_numpy(), ref.to_numpy(), rtol=1e-12)
    assert set(cols.attrs["sph3learn"]) == {0, 1, 2, 3}


def test_rows_aligned_with_shuffled_rows_and_unsorted_groups(pools):
    df = trajectories(groups=4, n=40, seed=3)
    keys = df["traj"].unique()
    assert list(keys) != sorted(keys) and not df["t"].is_monotonic_increasing
    # exact cubics of different size per group: f''' = 6 * scale, fixed setting
    scale = {key: float(k + 1) for k, key in enumerate(sorted(keys))}
    df["pos"] = df["traj"].map(scale) * df["t"] ** 3
    out = third_derivative(df.groupby("traj")["pos"], x="t", h=3.0, degree=4, n_jobs=2)
    np.testing.assert_allclose(out.to_numpy(), 6.0 * df["traj"].map(scale).to_numpy(), rtol=1e-8)
    # x as a positional array, and the index as x, give the same
    by_array = third_derivative(df.groupby("traj")["pos"], x=df["t"].to_numpy(), h=3.0, degree=4)
    by_index = third_derivative(df.set_index("t").groupby("traj")["pos"], h=3.0, degree=4)
    np.testing.assert_allclose(by_array.to_numpy(), out.to_numpy(), rtol=1e-12)
    np.testing.assert_allclose(by_index.to_numpy(), out.to_numpy(), rtol=1e-12)


def test_equal_x_groups_share_the_fast_path_weights():
    df = trajectories(groups=5, n=40, shared_x=True, seed=1)
    out = third_derivative(df.groupby("traj")["pos"], x="t", h=1.5, degree=6)
    grid = np.linspace(0.0, 6.0, 40)
    W = weight_matrix(grid, grid, h=1.5, degree=6)
    for key, part in df.groupby("traj"):
        order = np.argsort(part["t"].to_numpy())
        expected = W @ part["pos"].to_numpy()[order]
        np.testing.assert_allclose(out.loc[part.index].to_numpy()[order], expected, rtol=1e-10)
        assert out.attrs["sph3learn"][key]["pos"] == {
            "h": 1.5, "degree": 6, "noise_std": None, "end_zone": None,
        }  # fmt: skip


def test_data_frame_groupby_multi_keys_and_index_levels():
    df = trajectories(groups=4, n=30, seed=4, shared_x=True)
    df["side"] = np.where(df["t"] > 3.0, "late", "early")  # a second key, a string column
    df["pos"] = df["traj"].str[1:].astype(float) * df["t"] ** 3
    with pytest.raises(ValueError, match=r"column 'side' must be numeric.*df.groupby\(key\)\[\["):
        third_derivative(df.groupby("traj"), x="t", h=2.0, degree=4)
    whole = third_derivative(df.drop(columns="side").groupby("traj"), x="t", h=2.0, degree=4)
    assert list(whole.columns) == ["pos", "vel"]  # the key and x are left out
    scale = df["traj"].str[1:].astype(float).to_numpy()
    np.testing.assert_allclose(whole["pos"].to_numpy(), 6.0 * scale, rtol=1e-8)
    two = third_derivative(df.groupby(["traj", "side"])["pos"], x="t", h=1.0, degree=4)
    assert len(two.attrs["sph3learn"]) == 8 and ("g2", "late") in two.attrs["sph3learn"]
    np.testing.assert_allclose(two.to_numpy(), 6.0 * scale, rtol=1e-7)
    indexed = df.set_index(["traj", "t"])["pos"]
    with pytest.raises(ValueError, match=r"the index has levels \['traj', 't'\].*x='t'"):
        third_derivative(indexed.groupby(level="traj"), h=2.0, degree=4)
    by_level = third_derivative(indexed.groupby(level="traj"), x="t", h=2.0, degree=4)
    assert by_level.index.equals(indexed.index)
    np.testing.assert_allclose(by_level.to_numpy(), 6.0 * scale, rtol=1e-8)


def test_nan_key_rows_are_nan_and_nan_policy_names_the_group():
    df = trajectories(groups=3, n=30, seed=2)
    key = df["traj"].where(df["t"] > 0.3)  # NaN key: outside every group, as transform
    out = third_derivative(df.groupby(key)["pos"], x=df["t"], h=3.0, degree=4)
    assert np.isnan(out[key.isna()]).all() and np.isfinite(out[key.notna()]).all()
    assert key.isna().sum() > 0
    df.loc[df.index[5], "pos"] = np.nan
    name = df.loc[df.index[5], "traj"]
    with pytest.raises(ValueError, match=rf"group '{name}' contains NaN \(first at row 5\)"):
        third_derivative(df.groupby("traj")["pos"], x="t", h=3.0, degree=4)
    omit = third_derivative(df.groupby("traj")["pos"], x="t", h=3.0, degree=4, nan_policy="omit")
    assert np.isnan(omit.iloc[5]) and int(np.isnan(omit).sum()) == 1


def test_x_label_errors_and_type_errors():
    df = trajectories(groups=2, n=30)
    series = df.set_index("traj")["pos"]
    no_column = r"x='t' is a single value, but no column 't'.*x=df\['t'\]"
    with pytest.raises(ValueError, match=no_column):
        third_derivative(series.groupby(level=0), x="t")
    with pytest.raises(ValueError, match="the grouped data have 60 rows but x has 5"):
        third_derivative(df.groupby("traj")["pos"], x=np.arange(5.0))
    with pytest.raises(ValueError, match="n_jobs must be None or a non-zero integer, got 0"):
        third_derivative(df.groupby("traj")["pos"], x="t", n_jobs=0)
    with pytest.raises(ValueError, match="progress must be None, True or False"):
        third_derivative(df.groupby("traj")["pos"], x="t", progress="yes")


@pytest.fixture
def no_delay(monkeypatch):
    monkeypatch.setattr(progress_module, "DELAY", 0.0)


class Terminal(io.StringIO):
    def isatty(self):
        return True


@pytest.mark.parametrize("use_tqdm", [False, True])
def test_progress_only_when_enabled_or_on_a_terminal(no_delay, monkeypatch, use_tqdm):
    if use_tqdm:
        pytest.importorskip("tqdm")
    monkeypatch.setattr(progress_module, "USE_TQDM", use_tqdm)
    df = trajectories(groups=4, n=30)
    gb = df.groupby("traj")["pos"]
    shown = {}
    for setting, stream in [(None, io.StringIO()), (False, Terminal()), (None, Terminal())]:
        monkeypatch.setattr(sys, "stderr", stream)
        third_derivative(gb, x="t", h=3.0, degree=4, progress=setting)
        shown[setting, type(stream).__name__] = stream.getvalue()
    for jobs in (1, 2):
        stream = io.StringIO()
        monkeypatch.setattr(sys, "stderr", stream)
        third_derivative(gb, x="t", h=3.0, degree=4, progress=True, n_jobs=jobs)
        shown[True, jobs] = stream.getvalue()
    monkeypatch.undo()
    assert shown[None, "StringIO"] == "" and shown[False, "Terminal"] == ""
    for text in (shown[None, "Terminal"], shown[True, 1], shown[True, 2]):
        assert "100%" in text and "4/4" in text.replace(" ", "")


def test_progress_reaches_one_in_order_for_derivative_columns():
    x = np.linspace(0, 6, 50)
    Y = np.column_stack([np.sin(x) * k for k in range(1, 5)])
    seen = []
    out, info, _ = quiet(derivative_columns, x, Y, list("abcd"), progress=seen.append, workers=2)
    assert seen == sorted(seen) and seen[-1] == 1.0 and 2 <= len(seen) <= 4 * 4
    ref, _, _ = quiet(derivative_columns, x, Y, list("abcd"))
    np.testing.assert_allclose(out, ref, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("jobs", [1, 2])
def test_warnings_from_workers_reach_the_caller_once(jobs):
    df = trajectories(groups=6, n=40, duplicates=True)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        out = third_derivative(df.groupby("traj")["pos"], x="t", n_jobs=jobs)
    assert np.isfinite(out).all()
    messages = [str(w.message) for w in caught if issubclass(w.category, Sph3learnWarning)]
    assert len(messages) == len(set(messages)) and 2 <= len(messages) < 6
    zone = [m for m in messages if "ends' zone" in m]
    # every series' ends are doubtful here (their interval reaches 0.57-8.2 of |f'''|)
    assert len(zone) == 1 and " 6 of 6 series" in zone[0]
    assert "[group][label]['end_zone']" in zone[0]
    alike = [m for m in messages if "and 5 more of 6 series]" in m]
    assert len(alike) == 1  # the duplicated positions of every group, said once
    assert all(w.filename == __file__ for w in caught)  # pointing at the caller's line
    wide = df[df["traj"] == df["traj"].iloc[0]].set_index("t")[["pos", "vel"]]
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        third_derivative(wide + 1e-3 * np.sin(40 * wide.to_numpy()), n_jobs=jobs)
    zone = [str(w.message) for w in caught if "ends' zone" in str(w.message)]
    assert len(zone) == 1 and "of 2 column(s)" in zone[0]
    assert caught and all(w.filename == __file__ for w in caught)


def test_too_few_points_in_a_group_is_a_value_error_naming_it():
    df = trajectories(groups=3, n=40)
    tiny = pd.DataFrame({"traj": "tiny", "t": [0.0, 1.0, 2.0, 2.0], "pos": [0.0, 1.0, 8.0, 8.0]})
    bad = pd.concat([df, tiny], ignore_index=True)
    with pytest.raises(ValueError, match="group 'tiny' has 3 distinct x value"):
        third_derivative(bad.groupby("traj")["pos"], x="t", n_jobs=2)
    five = pd.DataFrame({"traj": "five", "t": np.arange(5.0), "pos": np.arange(5.0) ** 3})
    bad = pd.concat([df, five], ignore_index=True)
    for jobs in (1, 2):  # the estimator's own message, prefixed (last: joblib then restarts)
        with pytest.raises(ValueError, match=r"group 'five': .*7 distinct x values, got 5"):
            third_derivative(bad.groupby("traj")["pos"], x="t", h=2.0, degree=6, n_jobs=jobs)


def loky_workers():
    """The joblib (loky) worker processes this process has now, its resource trackers left out."""
    psutil = pytest.importorskip("psutil")
    found = []
    for child in psutil.Process().children():
        try:
            command = " ".join(child.cmdline())
        except psutil.Error:  # exited meanwhile
            continue
        if "loky" in command and "resource_tracker" not in command:
            found.append(child.pid)
    return found


@pytest.mark.parametrize("face", ["third_derivative", "derivative_columns"])
def test_n_jobs_8_on_4_series_starts_at_most_one_worker_per_series_and_core(face, pools):
    # issue 25: loky starts every worker asked for, so n_jobs=8 started 8 (and 2 trackers)
    x = np.linspace(0.0, 6.0, 300)
    Y = np.column_stack([np.sin(x) * k for k in range(1, 5)])
    ref, _, _ = quiet(batch.derivative_columns, x, Y, list("abcd"))
    if face == "third_derivative":
        out = quiet(third_derivative, pd.DataFrame(Y, index=x), n_jobs=8).to_numpy()
    else:  # the CLI's --jobs 8
        out, _, _ = quiet(batch.derivative_columns, x, Y, list("abcd"), workers=8)
    np.testing.assert_array_equal(out, ref)
    assert len(loky_workers()) <= min(4, batch.available_cores())


def test_work_too_small_for_a_pool_runs_in_this_process(monkeypatch):
    """4 series of 300 points with the defaults (1200 points of work, under
    WORK_PER_WORKER): serially 0.29 s, on a cold pool of 2 workers 1.18 s (measured)."""
    import joblib

    def no_pool(*args, **kwargs):
        raise AssertionError("a process pool was started")

    monkeypatch.setattr(joblib, "Parallel", no_pool)
    x = np.linspace(0.0, 6.0, 300)
    Y = np.column_stack([np.sin(x) * k for k in range(1, 5)])
    out = quiet(third_derivative, pd.DataFrame(Y, index=x), n_jobs=8).to_numpy()
    ref = quiet(third_derivative, pd.DataFrame(Y, index=x)).to_numpy()
    np.testing.assert_array_equal(out, ref)


def test_one_available_core_runs_the_series_in_this_process(monkeypatch):
    import joblib

    def no_pool(*args, **kwargs):
        raise AssertionError("a process pool was started")

    monkeypatch.setattr(batch, "available_cores", lambda: 1)
    monkeypatch.setattr(joblib, "Parallel", no_pool)
    x = np.linspace(0.0, 6.0, 80)
    Y = np.column_stack([x**3, 2 * x**3, 3 * x**3])
    out, _, _ = batch.derivative_columns(x, Y, list("abc"), workers=8, h=2.0, degree=4)
    np.testing.assert_allclose(out, np.array([6.0, 12.0, 18.0]) + 0 * out, rtol=1e-8)
    assert batch.worker_count(8, 3) == 1 and batch.worker_count(8, 3, local=False) == 3


# ------------------------------------------------ the shared-x path is the one model (issue 25)
def _agreement_data():
    rng = np.random.default_rng(25)
    n = 300
    grid = np.linspace(0.0, 2.0, n)
    scattered = rng.uniform(0.0, 2.0, n)
    base = rng.uniform(0.0, 2.0, n - 40)
    duplicated = np.concatenate([base, rng.choice(base, 40, replace=False)])
    return {
        "grid": (grid, np.sin(3 * grid)),
        "scattered": (scattered, np.sin(3 * scattered)),
        "duplicated": (duplicated, np.sin(3 * duplicated)),
        "noisy": (grid, np.sin(3 * grid) + 1e-3 * rng.normal(size=n)),
    }


@pytest.mark.parametrize("data", ["grid", "scattered", "duplicated", "noisy"])
@pytest.mark.parametrize("groups", [3, batch.MODEL_MEMO_SIZE + 2])
def test_shared_x_path_equals_predict(data, groups):
    # 3 groups: one shared model and its map; more distinct x than models are kept:
    # the lone series fit their own model (as the estimator does), the stack shares one
    from sph3learn import ThirdDerivativeEstimator

    x, y = _agreement_data()[data]
    setting = {"h": 0.15, "degree": 5}
    shift = np.repeat(np.arange(groups) * 1e-3, len(x))
    shift[: 2 * len(x)] = 0.0  # the first two groups share x (a stack) whatever ``groups``
    t = np.tile(x, groups) + shift
    scale = np.repeat(np.arange(1.0, groups + 1), len(x))
    df = pd.DataFrame({"g": np.repeat(np.arange(groups), len(x)), "t": t})
    df["y"] = scale * np.sin(3 * t) + np.tile(y - np.sin(3 * x), groups)
    out = quiet(third_derivative, df.groupby("g")["y"], x="t", **setting).to_numpy()
    for g in [0, 1, groups - 1]:
        rows = slice(g * len(x), (g + 1) * len(x))
        xs, ys = t[rows], df["y"].to_numpy()[rows]
        ref = quiet(ThirdDerivativeEstimator(**setting).fit, xs, ys).predict(xs)
        assert np.max(np.abs(out[rows] - ref)) <= 1e-10 * np.max(np.abs(ref))
    series = quiet(third_derivative, pd.Series(y, index=x), **setting).to_numpy()
    ref = quiet(ThirdDerivativeEstimator(**setting).fit, x, y).predict(x)
    assert np.max(np.abs(series - ref)) <= 1e-10 * np.max(np.abs(ref))


def test_the_shared_model_and_its_map_are_reused_across_calls():
    from sph3learn.schemes.shared import shared_model

    x = np.linspace(0.0, 6.0, 120)
    first = third_derivative(pd.Series(np.sin(x), index=x), h=0.8, degree=5)
    params = batch.checked_setting({"h": 0.8, "degree": 5, "n_jobs": None}, False)
    model = shared_model(x, params)
    W = model.operator(x)
    second = third_derivative(pd.Series(np.cos(x), index=x), h=0.8, degree=5)
    assert shared_model(x, params) is model and model.operator(x) is W
    np.testing.assert_array_equal(first.to_numpy(), W.apply(np.sin(x)[:, None])[:, 0])
    np.testing.assert_array_equal(second.to_numpy(), W.apply(np.cos(x)[:, None])[:, 0])


GAP_X = np.r_[np.arange(201) * 0.005, 1.3 + np.arange(201) * 0.005]  # a gap of 60 spacings


@pytest.mark.parametrize("groups", [1, 4, batch.MODEL_MEMO_SIZE + 3])
def test_a_gap_warns_once_per_call_on_the_shared_x_path(groups):
    from sph3learn import ThirdDerivativeEstimator

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        ThirdDerivativeEstimator(h=0.25, degree=5).fit(GAP_X, np.sin(GAP_X))
    (words,) = [str(w.message) for w in caught]
    assert "reaches across" in words or "reach across" in words
    # groups 0 and 1 share x (a stack), the others have their own (stretched) x
    parts = [
        pd.DataFrame({"g": g, "t": (t := GAP_X * (1.0 + 0.01 * max(g - 1, 0))), "y": np.sin(t)})
        for g in range(groups)
    ]
    df = pd.concat(parts, ignore_index=True)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        third_derivative(df.groupby("g")["y"], x="t", h=0.25, degree=5)
    shown = [str(w.message) for w in caught if issubclass(w.category, Sph3learnWarning)]
    gaps = [m for m in shown if "gap(s) that the local fits reach across" in m]
    assert len(gaps) == 1, shown  # one per kind, not one per group
    if groups == 1:
        assert gaps[0] == words  # the estimator's exact words
    else:
        assert gaps[0].startswith(words[:40]) and f"and {groups - 1} more of {groups}" in gaps[0]
    assert all(w.filename == __file__ for w in caught)  # pointed at the user's call


def test_weight_matrix_checks_queries_and_warns_as_the_estimator():
    with pytest.warns(Sph3learnWarning, match="gap\\(s\\) that the local fits reach across"):
        W = weight_matrix(GAP_X, np.array([0.5, 1.5]), h=0.25, degree=5)
    assert W.shape == (2, len(GAP_X))
    with pytest.raises(ValueError, match="outside|range"):
        quiet(weight_matrix, GAP_X, np.array([3.0]), h=0.25, degree=5)
