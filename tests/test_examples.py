"""Each example script runs in quick mode and passes its own checks.

The scripts run in a subprocess with ``sys.executable`` (the interpreter
running the tests, not whatever ``python`` is first on PATH); each asserts its
accuracy against the known answer and saves a PNG into examples/output/.  Marked
``examples``: the default ``pytest`` skips them, ``pytest -m "slow or examples"`` (CI's second
step) runs them, with no wall-clock timeout.
"""

import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
SCRIPTS = [
    "kdv_soliton.py",
    "jerk_from_positions.py",
    "beam_shear.py",
    "derivative_spectroscopy.py",
    "groupby_trajectories.py",
    "local_bandwidth.py",
]


@pytest.mark.examples
@pytest.mark.parametrize("script", SCRIPTS)
def test_example_quick(script):
    path = EXAMPLES / script
    png = EXAMPLES / "output" / script.replace(".py", ".png")
    png.unlink(missing_ok=True)
    proc = subprocess.run(
        [sys.executable, str(path), "--quick"],
        capture_output=True,
        text=True,
        check=False,
        cwd=EXAMPLES.parent,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert proc.stdout.strip(), "an example prints its measured numbers"
    assert png.exists() and png.stat().st_size > 1000
