"""Progress on long work: ``tqdm`` when it is installed, else one stderr line.

Shown only where someone watches: by default (``enabled=None``) when the
stream is a terminal, and only after :data:`DELAY` seconds, so that short calls
and non-interactive output (logs, pipes, notebooks' captured stderr) stay
clean.  ``enabled=True`` forces it at once (tests, or a log that wants it),
``False`` silences it.  No numerical import: the command line imports this at start.
"""

from __future__ import annotations

import sys
import time
from types import TracebackType
from typing import Any, TextIO

DELAY = 0.5
"""Seconds of work before a progress display appears."""
USE_TQDM = True
"""Draw with ``tqdm`` when it is importable; ``False`` always uses :class:`ProgressBar`."""


class ProgressBar:
    """A minimal stderr progress bar, drawn only after ``delay`` seconds.

    Parameters
    ----------
    stream : file-like
        Where the bar is drawn (a terminal's stderr).
    enabled : bool
        Draw at all.
    delay : float, default=0.5
        Seconds before the first draw.
    width : int, default=30
        Characters of the bar.
    total : int, optional
        Items of work; when given, the line also shows ``done/total``.
    desc : str, default=""
        Text before the bar.

    Examples
    --------
    >>> import io
    >>> out = io.StringIO()
    >>> bar = ProgressBar(out, enabled=True, delay=0.0, width=10)
    >>> bar(0.5); bar(1.0); bar.close()
    >>> out.getvalue().splitlines()[-1].strip()
    '[##########] 100%'
    >>> out = io.StringIO()
    >>> bar = ProgressBar(out, True, delay=0.0, width=4, total=8, desc="third_derivative")
    >>> bar(0.25); bar.close()
    >>> out.getvalue().strip()
    'third_derivative [#---]  25% 2/8'
    """

    def __init__(
        self,
        stream: TextIO,
        enabled: bool,
        delay: float = 0.5,
        width: int = 30,
        total: int | None = None,
        desc: str = "",
    ) -> None:
        self.stream, self.enabled, self.delay, self.width = stream, enabled, delay, width
        self.total, self.desc = total, desc
        self.start = time.perf_counter()
        self.drawn = False

    def __call__(self, fraction: float) -> None:
        """Show ``fraction`` (0 to 1) of the work done."""
        if not self.enabled or time.perf_counter() - self.start < self.delay:
            return
        done = int(round(self.width * fraction))
        bar = "#" * done + "-" * (self.width - done)
        head = f"{self.desc} " if self.desc else ""
        count = "" if self.total is None else f" {int(round(fraction * self.total))}/{self.total}"
        self.stream.write(f"\r{head}[{bar}] {100 * fraction:3.0f}%{count}")
        self.stream.flush()
        self.drawn = True

    def close(self) -> None:
        """End the bar's line if one was drawn."""
        if self.drawn:
            self.stream.write("\n")
            self.stream.flush()
            self.drawn = False

    def __enter__(self) -> ProgressBar:
        return self

    def __exit__(
        self,
        kind: type[BaseException] | None,
        value: BaseException | None,
        trace: TracebackType | None,
    ) -> None:
        self.close()


class TqdmBar:
    """:class:`ProgressBar`'s interface drawn by ``tqdm`` (``total`` items, after ``delay``).

    Parameters
    ----------
    stream : file-like
        Where ``tqdm`` draws.
    enabled : bool
        Draw at all.
    delay : float
        Seconds before the first draw (``tqdm``'s ``delay``).
    total : int
        Items of work.
    desc : str
        ``tqdm``'s description.
    unit : str
        ``tqdm``'s unit (``"series"``).
    """

    def __init__(
        self, stream: TextIO, enabled: bool, delay: float, total: int, desc: str, unit: str
    ) -> None:
        from tqdm.auto import tqdm

        self.total = max(int(total), 1)
        self.bar: Any = tqdm(
            total=self.total, file=stream, disable=not enabled, delay=delay, desc=desc or None,
            unit=unit, dynamic_ncols=True, leave=True,
        )  # fmt: skip

    def __call__(self, fraction: float) -> None:
        """Show ``fraction`` (0 to 1) of the work done."""
        done = min(self.total, int(round(fraction * self.total)))
        if done > self.bar.n:
            self.bar.update(done - self.bar.n)

    def close(self) -> None:
        """Finish the bar."""
        self.bar.close()

    def __enter__(self) -> TqdmBar:
        return self

    def __exit__(
        self,
        kind: type[BaseException] | None,
        value: BaseException | None,
        trace: TracebackType | None,
    ) -> None:
        self.close()


def _has_tqdm() -> bool:
    if not USE_TQDM:
        return False
    try:
        import tqdm  # noqa: F401
    except ImportError:
        return False
    return True


def is_interactive(stream: Any) -> bool:
    """Whether ``stream`` is a terminal (``False`` for anything without ``isatty``).

    Examples
    --------
    >>> import io
    >>> is_interactive(io.StringIO())
    False
    """
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):  # no isatty, or a closed stream
        return False


def progress_bar(
    total: int,
    enabled: bool | None = None,
    desc: str = "",
    unit: str = "series",
    stream: TextIO | None = None,
    delay: float | None = None,
) -> ProgressBar | TqdmBar:
    """A progress display for ``total`` items: call it with the fraction done, then ``close``.

    Parameters
    ----------
    total : int
        Items of work (the count shown).
    enabled : bool or None, default=None
        ``None``: only when ``stream`` is a terminal; ``True``: always;
        ``False``: never.
    desc : str, default=""
        Text before the bar.
    unit : str, default="series"
        What an item is (shown by ``tqdm``).
    stream : file-like, optional
        Default: ``sys.stderr`` at the time of the call.
    delay : float, optional
        Seconds of work before it appears; default :data:`DELAY`, or none
        with ``enabled=True``.

    Returns
    -------
    ProgressBar or TqdmBar
        ``tqdm`` (:class:`TqdmBar`) when installed and :data:`USE_TQDM`, else
        :class:`ProgressBar`; both are context managers.

    Examples
    --------
    >>> import io
    >>> out = io.StringIO()
    >>> with progress_bar(4, stream=out, delay=0.0) as bar:  # not a terminal: silent
    ...     bar(1.0)
    >>> out.getvalue()
    ''
    """
    stream = sys.stderr if stream is None else stream
    show = is_interactive(stream) if enabled is None else bool(enabled)
    wait = (0.0 if enabled else DELAY) if delay is None else delay  # asked for: at once
    if show and _has_tqdm():
        return TqdmBar(stream, True, wait, total, desc, unit)
    return ProgressBar(stream, show, delay=wait, total=total, desc=desc)


__all__ = ["DELAY", "ProgressBar", "TqdmBar", "is_interactive", "progress_bar"]
