"""sph3learn: third derivatives of sampled functions with SPH kernels.

Implements Yaiche & Zaoui (2021), "New kernel function for the approximation of
third order derivatives" (with its errata), and a moment-corrected scheme that
is accurate on scattered particles and at the ends of the data.
"""

from .estimator import ThirdDerivativeEstimator
from .frames import third_derivative
from .selection.exact import BandwidthChoice, select_bandwidth
from .transformer import ThirdDerivativeTransformer

__all__ = [
    "BandwidthChoice",
    "ThirdDerivativeEstimator",
    "ThirdDerivativeTransformer",
    "select_bandwidth",
    "third_derivative",
]
__version__ = "0.1.0"
