"""The demo reproduces the paper's Tables 1 and 2 (schemes 1 and 2 to the printed digits)."""

import importlib.util
from pathlib import Path

import numpy as np

SCRIPT = Path(__file__).resolve().parents[1] / "examples" / "reproduce_paper_tables.py"


def load():
    spec = importlib.util.spec_from_file_location("reproduce_paper_tables", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_eight_printed_numbers_and_scheme3_scale(capsys):
    demo = load()
    demo.main()  # asserts the eight numbers itself
    out = capsys.readouterr().out
    assert "reproduce all eight printed numbers" in out
    results = demo.tables()
    for name, paper in demo.PAPER.items():
        for s in (1, 2):
            np.testing.assert_allclose(results[name][str(s)], paper[s], rtol=6e-3)
        mae3 = results[name]["3"][0]
        assert paper[3][0] / 10 < mae3 < paper[3][0] * 10  # same order of magnitude
        assert results[name]["corrected random"][0] < 1e-8
