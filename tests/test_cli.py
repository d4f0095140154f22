"""The sph3learn command line (sph3learn.cli.main)."""

import io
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
    assert code == 2 and "integer 3-15" in err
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
