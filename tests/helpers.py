"""Test helpers."""

import numpy as np


def slope(ns, errs):
    """Least-squares slope of log(err) against log(1/n)."""
    return float(np.polyfit(np.log(1.0 / np.asarray(ns, float)), np.log(errs), 1)[0])


def load_script(relative: str):
    """The module of a script of the repository (``examples/...``, ``benchmarks/...``).

    Registered in ``sys.modules`` under its file's stem (dataclasses read their module
    there), with its own folder importable (its sibling modules).
    """
    import importlib.util
    import sys
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / relative
    if str(path.parent) not in sys.path:
        sys.path.insert(0, str(path.parent))
    spec = importlib.util.spec_from_file_location(path.stem, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[path.stem] = module
    spec.loader.exec_module(module)
    return module
