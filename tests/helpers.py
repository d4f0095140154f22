"""Test helpers."""

import numpy as np


def slope(ns, errs):
    """Least-squares slope of log(err) against log(1/n)."""
    return float(np.polyfit(np.log(1.0 / np.asarray(ns, float)), np.log(errs), 1)[0])
