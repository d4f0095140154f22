"""The KdV must-show: PDE-FIND on the noisy 2-soliton with sph3learn's derivatives.

Marked ``examples`` (the default ``pytest`` skips it; ``pytest -m "slow or
examples"`` runs it), like ``tests/test_examples.py``: the example script in
quick mode (512 x 201, 0.1% noise) in a subprocess, then the 1% case in process.
No wall-clock assertion: the times are in ``docs/pde.md``.
"""

import importlib.util
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("pysindy")
EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "kdv_pysindy.py"


@pytest.mark.examples
def test_kdv_pysindy_quick():
    png = EXAMPLE.parent / "output" / "kdv_pysindy.png"
    png.unlink(missing_ok=True)
    proc = subprocess.run(
        [sys.executable, str(EXAMPLE), "--quick", "--plot"],
        capture_output=True, text=True, check=False, cwd=EXAMPLE.parents[1],
    )  # fmt: skip
    assert proc.returncode == 0, proc.stdout + proc.stderr
    line = next(row for row in proc.stdout.splitlines() if "sph3learn " in row and "%" in row)
    fields = line.split()
    assert abs(float(fields[2]) / -6.0 - 1) < 0.02 and abs(float(fields[3]) / -1.0 - 1) < 0.02
    assert fields[5] == "0", line  # no spurious terms
    assert png.exists() and png.stat().st_size > 1000


@pytest.mark.examples
def test_kdv_one_percent_noise_within_ten_percent():
    spec = importlib.util.spec_from_file_location("kdv_pysindy", EXAMPLE)
    kdv = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(kdv)
    x, t = kdv.grid()
    u = kdv.noisy(kdv.two_soliton(x, t)["u"], 1e-2)
    res = kdv.pde_find(u, x, t, "sph3learn")
    e1, e3, extra = kdv.verdict(res["coef"])
    assert max(e1, e3) < 0.10 and not extra, res["coef"]
    assert res["kept"] < u.size  # the flagged ends were dropped
