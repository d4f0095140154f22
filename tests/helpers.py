"""Test helpers."""

import numpy as np


def slope(ns, errs):
    """Least-squares slope of log(err) against log(1/n)."""
    return float(np.polyfit(np.log(1.0 / np.asarray(ns, float)), np.log(errs), 1)[0])


def load_script(relative: str):
    """The module of a script of the repository (``examples/...``, ``benchmarks/...``)."""
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / relative
    spec = importlib.util.spec_from_file_location(path.stem, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module
