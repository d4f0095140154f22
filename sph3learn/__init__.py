"""sph3learn: third derivatives of sampled functions with SPH kernels.

Implements Yaiche & Zaoui (2021), "New kernel function for the approximation of
third order derivatives" (with its errata), and a moment-corrected scheme that
is accurate on scattered particles and at the ends of the data.
"""

from .bandwidth import BandwidthChoice, select_bandwidth
from .estimator import ThirdDerivativeEstimator

__all__ = ["BandwidthChoice", "ThirdDerivativeEstimator", "select_bandwidth"]
__version__ = "0.1.0"
