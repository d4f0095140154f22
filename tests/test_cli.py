"""The sph3learn command line (sph3learn.cli.main)."""

import io
import re
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest

from sph3learn.cli import ProgressBar, main


@pytest.fixture
def csv(tmp_path):
    x = np.linspace(0, 2, 50)
    path = tmp_path / "in.csv"
    pd.DataFrame({"t": x, "a": 0.5 * x**3, "b": -(x**3) + x, "label": "k"}).to_csv(
        path, index=False
    )
    return path


def run(argv, capsys):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def test_writes_derivative_columns(csv, tmp_path, capsys):
    out_path = tmp_path / "out.csv"
    code, out, err = run([csv, "--x", "t", "--y", "a", "b", "--output", out_path], capsys)
    assert code == 0 and out == ""
    df = pd.read_csv(out_path)
    assert list(df.columns) == ["t", "a", "b", "label", "a_d3", "b_d3"]
    np.testing.assert_allclose(df["a_d3"], 3.0, atol=1e-7)
    np.testing.assert_allclose(df["b_d3"], -6.0, atol=1e-7)
    assert "a: h=" in err and "degree=" in err and "50 rows, 2 column(s)" in err


def test_stdout_options_pass_through_and_quiet(csv, capsys):
    code, out, err = run(
        [csv, "--x", "t", "--y", "a", "--h", "0.5", "--degree", "4", "--suffix", "_j", "-q"],
        capsys,
    )
    assert code == 0 and err == ""
    df = pd.read_csv(io.StringIO(out))
    assert "a_j" in df.columns and "b_j" not in df.columns
    np.testing.assert_allclose(df["a_j"], 3.0, atol=1e-8)


def test_nan_policy_and_datetime_x(tmp_path, capsys):
    t = pd.date_range("2024-01-01", periods=30, freq="s")
    y = np.arange(30.0) ** 3
    y[4] = np.nan
    path = tmp_path / "d.csv"
    pd.DataFrame({"time": t.astype(str), "y": y}).to_csv(path, index=False)
    code, _, err = run([path, "--x", "time", "--y", "y"], capsys)
    assert code == 1 and "column 'y' contains NaN (first at row 4)" in err
    code, out, _ = run([path, "--x", "time", "--nan-policy", "omit", "-q"], capsys)
    df = pd.read_csv(io.StringIO(out))
    assert code == 0 and np.isnan(df["y_d3"][4])
    np.testing.assert_allclose(df["y_d3"].drop(4), 6.0, rtol=1e-6)
    code, out, _ = run([path, "--x", "time", "--unit", "min", "--nan-policy", "omit", "-q"], capsys)
    np.testing.assert_allclose(
        pd.read_csv(io.StringIO(out))["y_d3"].drop(4), 6.0 * 60**3, rtol=1e-6
    )


def test_plot(csv, tmp_path, capsys):
    png = tmp_path / "p.png"
    code, _, _ = run([csv, "--x", "t", "--y", "a", "--plot", png, "-q"], capsys)
    assert code == 0 and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_plot_without_matplotlib(csv, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "matplotlib.figure", None)
    code, _, err = run([csv, "--x", "t", "--y", "a", "--plot", "x.png", "-q"], capsys)
    assert code == 1 and "--plot needs matplotlib" in err


def _write(tmp_path, text):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    return path


@pytest.mark.parametrize(
    ("text", "argv", "message"),
    [
        (
            "t,y\n0,1\n1,oops\n2,3\n",
            ["--y", "y"],
            "column 'y' has a non-numeric value 'oops' at row 1",
        ),
        ("t,y\n0,1\n1,2\n", ["--y", "z"], "no column 'z' in"),
        ("t,y\n0,1\n1,2\n2,3\n", ["--y", "y"], "too few particles"),
        ("", ["--y", "y"], "cannot read"),
        ("t,y\n0,1\n1,2\n", ["--y", "label"], "no column 'label'"),
        ("t,y,y_d3\n" + "".join(f"{i},{i},0\n" for i in range(20)), ["--y", "y"], "already exists"),
        ("t,y\na,1\nb,2\n", ["--y", "y"], "column 't' has a non-numeric value 'a' at row 0"),
    ],
)
def test_bad_input_one_line_error(tmp_path, capsys, text, argv, message):
    code, out, err = run([_write(tmp_path, text), "--x", "t", *argv], capsys)
    assert code == 1 and out == ""
    assert err.startswith("sph3learn: error: ") and message in err
    assert err.count("\n") == 1 and "Traceback" not in err


def test_missing_file_and_directory(tmp_path, capsys):
    code, _, err = run([tmp_path / "nope.csv", "--x", "t"], capsys)
    assert (
        code == 1
        and err == f"sph3learn: error: cannot read '{tmp_path / 'nope.csv'}': no such file\n"
    )
    code, _, err = run([tmp_path, "--x", "t"], capsys)
    assert code == 1 and err.startswith("sph3learn: error: cannot read")


def test_usage_errors_exit_2(csv, capsys):
    code, _, err = run([csv, "--x", "t", "--h", "-1"], capsys)
    assert code == 2 and "h must be a positive finite number" in err
    code, _, err = run([csv, "--x", "t", "--degree", "20"], capsys)
    assert code == 2 and "degree must be between 3 and 15" in err
    code, _, err = run([csv], capsys)
    assert code == 2 and "--x" in err


def test_progress_bar_drawn_only_when_enabled():
    stream = io.StringIO()
    bar = ProgressBar(stream, enabled=True, delay=0.0, width=4)
    bar(0.5)
    bar(1.0)
    bar.close()
    assert stream.getvalue() == "\r[##--]  50%\r[####] 100%\n"
    quiet = io.StringIO()
    off = ProgressBar(quiet, enabled=False, delay=0.0)
    off(1.0)
    off.close()
    assert quiet.getvalue() == ""


def test_python_dash_m(csv):
    proc = subprocess.run(
        [sys.executable, "-m", "sph3learn", str(csv), "--x", "t", "--y", "a", "-q"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    np.testing.assert_allclose(pd.read_csv(io.StringIO(proc.stdout))["a_d3"], 3.0, atol=1e-7)


def test_every_estimator_parameter_is_an_option():
    from sph3learn._params import PARAMETERS
    from sph3learn.cli import build_parser

    parser = build_parser()
    flags = {o for a in parser._actions for o in a.option_strings}
    for name, param in PARAMETERS.items():
        assert "--" + name.replace("_", "-") in flags
        assert getattr(parser.parse_args(["d.csv", "--x", "t"]), name) == param.default
    args = parser.parse_args(
        ["d.csv", "--x", "t", "--rtol", "1e-6", "--n-jobs", "2", "--boundary", "corrected"]
        + ["--derivative-kernel", "gaussian", "--derivative", "3", "--window", "biweight"]
    )
    assert (args.rtol, args.n_jobs, args.boundary) == (1e-6, 2, "corrected")
    assert (args.derivative_kernel, args.derivative, args.window) == ("gaussian", (3,), "biweight")


def test_new_parameters_reach_the_estimator(csv, capsys):
    code, out, err = run(
        [csv, "--x", "t", "--y", "a", "--n-jobs", "2", "--rtol", "1e-6", "-q"], capsys
    )
    assert code == 0, err
    np.testing.assert_allclose(pd.read_csv(io.StringIO(out))["a_d3"], 3.0, atol=1e-6)
    code, _, err = run([csv, "--x", "t", "--n-jobs", "0"], capsys)
    assert code == 2 and "argument --n-jobs: n_jobs must be None or a non-zero integer" in err


ROUND_TRIP = "id,t,flag,note,a,exact\n" + "".join(
    f"{i:05d},{i / 10},{'True' if i % 2 else 'False'},{'NA' if i % 3 == 0 else ''},"
    f"{(i / 10) ** 3!r},1.10000000000000009\n"
    for i in range(1, 41)
)


def test_untouched_columns_keep_their_text(tmp_path, capsys):
    src = tmp_path / "data.csv"
    src.write_text(ROUND_TRIP)
    out_path = tmp_path / "out.csv"
    code, _, err = run([src, "--x", "t", "--y", "a", "-o", out_path], capsys)
    assert code == 0, err
    lines_in = ROUND_TRIP.splitlines()
    lines_out = out_path.read_text().splitlines()
    assert lines_out[0] == lines_in[0] + ",a_d3"
    for before, after in zip(lines_in[1:], lines_out[1:]):
        assert after.rsplit(",", 1)[0] == before  # 00001, NA, '' and 17 digits unchanged
    assert lines_out[1].startswith("00001,") and ",NA," in lines_out[3]
    assert lines_out[1].split(",")[5] == "1.10000000000000009"
    np.testing.assert_allclose(pd.read_csv(out_path)["a_d3"], 6.0, atol=1e-6)
    assert src.read_text() == ROUND_TRIP


def test_refuses_to_overwrite_the_input(tmp_path, capsys):
    src = tmp_path / "data.csv"
    src.write_text(ROUND_TRIP)
    link = tmp_path / "link.csv"
    link.symlink_to(src)
    for target in (src, tmp_path / "." / "data.csv", link):
        for extra in ([], ["--force"]):
            code, out, err = run([src, "--x", "t", "--y", "a", "-o", target, *extra], capsys)
            assert code == 1 and out == "" and err.count("\n") == 1
            assert err.startswith("sph3learn: error: output file") and "is the input file" in err
    code, _, err = run([src, "--x", "t", "--y", "a", "--plot", src], capsys)
    assert code == 1 and "is the input file" in err
    assert src.read_text() == ROUND_TRIP


def test_existing_output_needs_force(csv, tmp_path, capsys):
    out_path = tmp_path / "out.csv"
    out_path.write_text("precious\n")
    code, out, err = run([csv, "--x", "t", "--y", "a", "-o", out_path], capsys)
    assert code == 1 and out == ""
    message = f"output file '{out_path}' exists; pass --force to overwrite it"
    assert err == f"sph3learn: error: {message}\n"
    assert out_path.read_text() == "precious\n"
    code, _, err = run([csv, "--x", "t", "--y", "a", "-o", out_path, "--force", "-q"], capsys)
    assert code == 0 and "a_d3" in out_path.read_text()


def test_csv_is_written_before_a_failing_plot(csv, tmp_path, capsys):
    out_path = tmp_path / "out.csv"
    png = tmp_path / "no" / "such" / "dir" / "p.png"
    code, _, err = run([csv, "--x", "t", "--y", "a", "-o", out_path, "--plot", png, "-q"], capsys)
    assert code == 1 and err.startswith("sph3learn: error: ") and err.count("\n") == 1
    assert str(png) in err
    np.testing.assert_allclose(pd.read_csv(out_path)["a_d3"], 3.0, atol=1e-7)


def test_csv_is_written_when_matplotlib_is_missing(csv, tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "matplotlib.figure", None)
    out_path = tmp_path / "out.csv"
    png = tmp_path / "p.png"
    code, _, err = run([csv, "--x", "t", "--y", "a", "-o", out_path, "--plot", png], capsys)
    assert code == 1 and "sph3learn: error: --plot needs matplotlib" in err.splitlines()[-1]
    assert "a_d3" in pd.read_csv(out_path).columns


def test_default_columns_skip_booleans(tmp_path, capsys):
    src = tmp_path / "data.csv"
    x = np.linspace(0, 1, 30)
    pd.DataFrame({"t": x, "ok": x > 0.5, "a": x**3, "b": x**4}).to_csv(src, index=False)
    code, out, err = run([src, "--x", "t"], capsys)
    assert code == 0, err
    assert "sph3learn: skipping boolean column(s) 'ok' (choose columns with --y)\n" in err
    df = pd.read_csv(io.StringIO(out))
    assert list(df.columns) == ["t", "ok", "a", "b", "a_d3", "b_d3"]
    assert df["ok"].dtype == bool
    code, out, err = run([src, "--x", "t", "-q"], capsys)
    assert code == 0 and err == ""
    code, _, err = run([src, "--x", "t", "--y", "ok"], capsys)
    assert code == 1 and "column 'ok' is boolean ('False' at row 0), not numeric" in err


def _modules_after(code: str) -> set[str]:
    """Heavy modules imported by running ``code`` in a fresh interpreter."""
    heavy = ("sklearn", "scipy", "pandas", "numpy", "matplotlib")
    probe = f"{code}\nimport sys\nprint(' '.join(m for m in {heavy!r} if m in sys.modules))"
    proc = subprocess.run(
        [sys.executable, "-c", probe], capture_output=True, text=True, check=False
    )
    assert proc.returncode == 0, proc.stderr
    return set(proc.stdout.split())


def test_import_is_lazy():
    assert _modules_after("import sph3learn.cli") == set()
    assert _modules_after("import sph3learn; sph3learn.__version__") == set()
    assert "sklearn" in _modules_after("import sph3learn; sph3learn.ThirdDerivativeEstimator")


@pytest.mark.parametrize(
    "argv",
    [
        ["--version"],
        ["--help"],
        ["missing.csv", "--x", "t"],
        ["{csv}", "--x", "zz"],
        ["{csv}", "--x", "t", "--y", "a", "-o", "{csv}"],
        ["{csv}", "--x", "t", "--h", "-1"],
    ],
)
def test_cheap_answers_import_no_numerics(csv, argv):
    argv = [a.format(csv=csv) for a in argv]
    code = (
        "import contextlib, io\nfrom sph3learn.cli import main\n"
        "with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):"
        f"\n    assert main({argv!r}) in (0, 1, 2)"
    )
    assert _modules_after(code) == set()


def test_package_names_resolve_lazily():
    import sph3learn

    assert set(sph3learn.__all__) <= set(dir(sph3learn))
    for name in sph3learn.__all__:
        assert getattr(sph3learn, name).__name__ == name
    assert sph3learn.third_derivative is sph3learn.frames.third_derivative
    with pytest.raises(AttributeError, match="has no attribute 'nope'"):
        sph3learn.nope  # noqa: B018


def test_semicolon_csv_is_sniffed_and_kept(tmp_path, capsys):
    x = np.linspace(0, 2, 40)
    text = "t;a;note\r\n" + "".join(f"{v!r};{0.5 * v**3!r};x,y\r\n" for v in x.tolist())
    src = tmp_path / "semi.csv"
    src.write_bytes(text.encode())
    code, out, err = run([src, "--x", "t", "--y", "a", "-q"], capsys)
    assert code == 0, err
    df = pd.read_csv(io.StringIO(out), sep=";")
    assert list(df.columns) == ["t", "a", "note", "a_d3"] and (df["note"] == "x,y").all()
    np.testing.assert_allclose(df["a_d3"], 3.0, atol=1e-7)
    out_path = tmp_path / "out.csv"
    assert run([src, "--x", "t", "--y", "a", "-q", "-o", out_path], capsys)[0] == 0
    lines = out_path.read_bytes().decode().split("\r\n")  # the line ending is kept too
    assert lines[0] == "t;a;note;a_d3" and lines[1].startswith(text.split("\r\n")[1] + ";")


def test_sep_option_and_decimal_comma(tmp_path, capsys):
    x = np.linspace(0, 2, 40)
    src = tmp_path / "tab.txt"
    src.write_text("t\ta\n" + "".join(f"{v!r}\t{0.5 * v**3!r}\n" for v in x.tolist()))
    code, out, _ = run([src, "--x", "t", "--sep", "\\t", "-q"], capsys)
    assert code == 0 and out.splitlines()[0] == "t\ta\ta_d3"
    euro = tmp_path / "euro.csv"
    euro.write_text(
        "t;a\n" + "".join(f"{v!r};{0.5 * v**3!r}\n".replace(".", ",") for v in x.tolist())
    )
    code, _, err = run([euro, "--x", "t", "-q"], capsys)
    assert code == 1 and "(a decimal comma? pass --decimal ,)" in err
    code, out, err = run([euro, "--x", "t", "-q", "--decimal", ","], capsys)
    assert code == 0, err
    d3 = [float(v.split(";")[2].replace(",", ".")) for v in out.splitlines()[1:]]
    np.testing.assert_allclose(d3, 3.0, atol=1e-6)
    code, _, err = run([euro, "--x", "t", "--sep", ",", "--decimal", ","], capsys)
    assert code == 1 and "is also the delimiter" in err
    code, _, err = run([euro, "--x", "t", "--sep", ";;"], capsys)
    assert code == 2 and "argument --sep: must be one character" in err


def _dated(tmp_path, stamps, name="d.csv"):
    path = tmp_path / name
    seconds = pd.to_datetime(pd.Series(stamps), utc=True, format="mixed", dayfirst=True)
    s = (seconds - seconds.min()).dt.total_seconds().to_numpy() / 1e5
    pd.DataFrame({"when": stamps, "p": s**3}).to_csv(path, index=False)
    return path


def test_dates_with_mixed_utc_offsets(tmp_path, capsys):
    t = pd.date_range("2024-03-20", periods=40, freq="6h", tz="UTC")
    stamps = [
        ts.tz_convert("Europe/Paris" if i % 2 else "America/New_York").isoformat()
        for i, ts in enumerate(t)
    ]
    code, out, err = run([_dated(tmp_path, stamps), "--x", "when"], capsys)
    assert code == 0, err
    np.testing.assert_allclose(pd.read_csv(io.StringIO(out))["p_d3"], 6e-15, rtol=1e-6)
    assert "x 'when': dates, in s since 2024-03-20 00:00:00 UTC" in err
    assert "note" not in err  # ISO 8601 dates are never ambiguous
    assert re.search(r"p: h=[0-9.e+]+ s degree=\d+ ", err)


def test_slash_dates_day_first_and_formats(tmp_path, capsys):
    t = pd.date_range("2024-01-01", periods=40, freq="D")
    dayfirst = [f"{ts:%d/%m/%Y}" for ts in t]  # 13/01/2024 cannot be month first
    code, out, err = run([_dated(tmp_path, dayfirst), "--x", "when", "--unit", "D"], capsys)
    assert code == 0, err
    assert "read them day first" in err and "h=" in err and " D degree=" in err
    np.testing.assert_allclose(pd.read_csv(io.StringIO(out))["p_d3"], 6 * 0.864**3, rtol=1e-6)
    ambiguous = [f"{ts:%d/%m/%Y}" for ts in t[:12]]  # 01/02/2024: 1 Feb or 2 Jan?
    path = tmp_path / "amb.csv"
    pd.DataFrame({"when": ambiguous, "p": np.arange(12.0) ** 3}).to_csv(path, index=False)
    code, _, err = run([path, "--x", "when", "--h", "4", "--degree", "3", "--unit", "D"], capsys)
    assert code == 0 and "read month first ('02/01/2024' is 2024-02-01)" in err
    code, out, err = run([path, "--x", "when", "--h", "4", "--degree", "3", "--unit", "D",
                          "--dayfirst"], capsys)  # fmt: skip
    assert code == 0 and "month first" not in err
    np.testing.assert_allclose(pd.read_csv(io.StringIO(out))["p_d3"], 6.0, atol=1e-6)
    dotted = [f"{ts:%d.%m.%Y %H:%M}" for ts in t]
    path = tmp_path / "dot.csv"
    pd.DataFrame({"when": dotted, "p": np.arange(40.0) ** 3}).to_csv(path, index=False)
    argv = [path, "--x", "when", "--unit", "D", "-q"]
    code, out, err = run([*argv, "--date-format", "%d.%m.%Y %H:%M"], capsys)
    assert code == 0, err
    np.testing.assert_allclose(pd.read_csv(io.StringIO(out))["p_d3"], 6.0, atol=1e-6)
    code, _, err = run([*argv, "--date-format", "%Y-%m-%d"], capsys)
    assert code == 1 and err.count("\n") == 1
    assert err.startswith("sph3learn: error: x column 'when': cannot read dates with --date-format")


def test_plot_of_dates_has_a_date_axis_and_robust_limits(tmp_path, capsys):
    import argparse

    from matplotlib.dates import ConciseDateFormatter

    from sph3learn.cli import Coordinates, figure, robust_limits

    t = pd.date_range("2024-01-01", periods=60, freq="h", tz="UTC")
    x = np.arange(60.0) * 3600
    d3 = np.full((60, 1), 2.0)
    d3[0], d3[-1] = 1e9, -1e9  # end spikes
    args = argparse.Namespace(x="when", unit=None)
    fig = figure(Coordinates(x, pd.Series(t)), args, x[:, None] ** 3, ["p"], d3)
    top, bottom = fig.axes
    assert isinstance(bottom.xaxis.get_major_formatter(), ConciseDateFormatter)
    lo, hi = bottom.get_ylim()
    assert lo < 2.0 < hi and hi - lo < 1.0 and "2 value(s) off the scale" in bottom.get_title()
    assert robust_limits(d3) == (lo, hi)
    fig = figure(Coordinates(x), args, x[:, None] ** 3, ["p"], np.full((60, 1), 2.0))
    assert fig.axes[1].get_title() == ""  # nothing off the scale: autoscaled
    stamps = [f"{ts:%Y-%m-%dT%H:%M:%S%z}" for ts in t]
    path = tmp_path / "d.csv"
    pd.DataFrame({"when": stamps, "p": (x / 1e4) ** 3}).to_csv(path, index=False)
    png = tmp_path / "d.png"
    code, _, err = run([path, "--x", "when", "--plot", png, "-q"], capsys)
    assert code == 0, err
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_jobs_spread_columns_over_processes_with_equal_output(tmp_path, capsys):
    x = np.sort(np.random.default_rng(0).uniform(0, 1, 300))
    cols = {f"c{k}": np.sin((k + 1) * x) + 1e-4 * np.random.default_rng(k).normal(size=300)
            for k in range(3)}  # fmt: skip
    src = tmp_path / "many.csv"
    pd.DataFrame({"t": x, **cols}).to_csv(src, index=False)
    outs = []
    for jobs in ("1", "2"):
        out = tmp_path / f"out{jobs}.csv"
        code, _, err = run([src, "--x", "t", "--jobs", jobs, "-o", out, "-q"], capsys)
        assert code == 0, err
        outs.append(out.read_text())
    assert outs[0] == outs[1]
    code, _, err = run([src, "--x", "t", "--jobs", "0"], capsys)
    assert code == 2 and "--jobs: must be a non-zero integer, got 0" in err


def test_a_fit_across_a_gap_is_a_warning_line_once(tmp_path, capsys):
    # issue 25: the CLI's fixed-h path runs the estimator's checks, in its words
    import warnings

    from sph3learn import ThirdDerivativeEstimator

    x = np.r_[np.arange(201) * 0.005, 1.3 + np.arange(201) * 0.005]  # a gap of 60 spacings
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        ThirdDerivativeEstimator(h=0.25, degree=5).fit(x, np.sin(x))
    (words,) = [str(w.message) for w in caught]
    path = tmp_path / "gap.csv"
    pd.DataFrame({"t": x, "a": np.sin(x), "b": np.cos(x)}).to_csv(path, index=False)
    for ys, quiet in ((["--y", "a"], ["-q"]), ([], [])):
        code, out, err = run(
            [path, "--x", "t", *ys, "--h", "0.25", "--degree", "5", *quiet], capsys
        )
        assert code == 0 and out
        lines = [line for line in err.splitlines() if "reach across" in line]
        assert len(lines) == 1, err  # once for all columns
        assert lines[0].startswith(f"sph3learn: warning: {words}")
