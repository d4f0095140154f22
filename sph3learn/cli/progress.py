"""The progress bar drawn on stderr while the columns are fitted."""

from __future__ import annotations

import time
from typing import TextIO


class ProgressBar:
    """A minimal stderr progress bar, drawn only after ``delay`` seconds.

    Examples
    --------
    >>> import io
    >>> out = io.StringIO()
    >>> bar = ProgressBar(out, enabled=True, delay=0.0, width=10)
    >>> bar(0.5); bar(1.0); bar.close()
    >>> out.getvalue().splitlines()[-1].strip()
    '[##########] 100%'
    """

    def __init__(self, stream: TextIO, enabled: bool, delay: float = 0.5, width: int = 30) -> None:
        self.stream, self.enabled, self.delay, self.width = stream, enabled, delay, width
        self.start = time.perf_counter()
        self.drawn = False

    def __call__(self, fraction: float) -> None:
        if not self.enabled or time.perf_counter() - self.start < self.delay:
            return
        done = int(round(self.width * fraction))
        bar = "#" * done + "-" * (self.width - done)
        self.stream.write(f"\r[{bar}] {100 * fraction:3.0f}%")
        self.stream.flush()
        self.drawn = True

    def close(self) -> None:
        """End the bar's line if one was drawn."""
        if self.drawn:
            self.stream.write("\n")
            self.stream.flush()
