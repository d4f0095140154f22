"""The noisy-data study runs in quick mode and passes its own checks.

Marked ``examples`` and ``slow`` (12 s on an idle 2-core machine, over 120 s on a loaded one),
so the default ``pytest`` skips it; CI runs it with ``pytest -m "slow or examples"``.  No
wall-clock timeout: a slow machine is not a failure.
"""

import subprocess
import sys
from pathlib import Path

import pytest

SCRIPT = Path(__file__).resolve().parents[1] / "examples" / "noisy_study.py"


@pytest.mark.examples
@pytest.mark.slow
def test_noisy_study_quick():
    """``noisy_study.py --quick`` exits 0 and prints its table and summary."""
    proc = subprocess.run(
        [sys.executable, str(SCRIPT), "--quick"],
        capture_output=True,
        text=True,
        check=False,
        cwd=SCRIPT.parents[1],
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "auto/best-fixed ratio" in proc.stdout
    assert "lost by the best fixed (h, degree) in hindsight too" in proc.stdout
    assert "median" in proc.stdout.split("coverage of +-2 std")[1]
    assert "coverage of predict_interval" in proc.stdout
