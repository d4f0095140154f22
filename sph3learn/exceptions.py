"""The one warning class of sph3learn, so that users can filter its warnings.

>>> import warnings
>>> from sph3learn.exceptions import Sph3learnWarning
>>> warnings.simplefilter("ignore", Sph3learnWarning)  # silence them all
"""

from __future__ import annotations


class Sph3learnWarning(UserWarning):
    """A choice was made for the user (a widened ``h``, ...), or a result deserves doubt."""
