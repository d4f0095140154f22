"""The progress bar drawn on stderr while the columns are fitted.

Defined in :mod:`sph3learn.progress` (shared with :func:`sph3learn.third_derivative`);
re-exported here for the command line.
"""

from __future__ import annotations

from ..progress import ProgressBar

__all__ = ["ProgressBar"]
