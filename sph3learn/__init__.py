"""sph3learn: third derivatives of sampled functions with SPH kernels.

Implements Yaiche & Zaoui (2021), "New kernel function for the approximation of
third order derivatives" (with its errata), and a moment-corrected scheme that
is accurate on scattered particles and at the ends of the data.

The public names are imported lazily (PEP 562): ``import sph3learn`` costs no
scikit-learn, SciPy or pandas import, so the command line answers ``--help``
and ``--version`` at once; the first use of a name imports its module.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # what static tools see; at run time see _LAZY
    from .estimator import ThirdDerivativeEstimator
    from .exceptions import Sph3learnWarning
    from .fields import field_derivative as field_derivative
    from .frames import third_derivative
    from .model_selection import InterleavedKFold
    from .selection.exact import BandwidthChoice, select_bandwidth
    from .transformer import ThirdDerivativeTransformer

_LAZY: dict[str, str] = {
    "BandwidthChoice": ".selection.exact",
    "InterleavedKFold": ".model_selection",
    "field_derivative": ".fields",
    "ThirdDerivativeEstimator": ".estimator",
    "ThirdDerivativeTransformer": ".transformer",
    "Sph3learnWarning": ".exceptions",
    "select_bandwidth": ".selection.exact",
    "third_derivative": ".frames",
}
"""Each public name and the module (relative to this package) that defines it."""

__all__ = [
    "BandwidthChoice",
    "InterleavedKFold",
    "Sph3learnWarning",
    "ThirdDerivativeEstimator",
    "ThirdDerivativeTransformer",
    "select_bandwidth",
    "third_derivative",
]
__version__ = "0.1.0"


def __getattr__(name: str) -> Any:
    """Import a public name's module on first use (PEP 562) and cache the name."""
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(module, __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
