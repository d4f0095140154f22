"""Command line: ``sph3learn data.csv --x t --y pos`` adds f''' columns to a CSV.

Errors in the input (unreadable file, missing or non-numeric column, NaN,
too few rows, bad options) print one line ``sph3learn: error: ...`` to stderr
and exit with status 1 (2 for bad command-line syntax).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from collections.abc import Sequence
from typing import Any, TextIO

import numpy as np
import pandas as pd

from . import __version__
from . import _validation as V
from .frames import coordinates, derivative_columns

PROG = "sph3learn"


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


def _h(text: str) -> float | str:
    try:
        return V.check_smoothing_length("auto" if text == "auto" else float(text))
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _degree(text: str) -> int | str:
    try:
        return V.check_degree("auto" if text == "auto" else int(text))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"must be an integer 3-15 or 'auto', got {text!r}"
        ) from None


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``sph3learn``.

    Examples
    --------
    >>> args = build_parser().parse_args(["data.csv", "--x", "t", "--h", "0.5"])
    >>> args.x, args.h, args.degree, args.nan_policy
    ('t', 0.5, 'auto', 'raise')
    """
    p = argparse.ArgumentParser(
        prog=PROG,
        description="Estimate third derivatives f''' of columns of a CSV file with SPH kernels.",
    )
    p.add_argument("input", help="input CSV file ('-' for stdin)")
    p.add_argument("--x", required=True, metavar="COL", help="coordinate column (numeric or dates)")
    p.add_argument("--y", nargs="+", metavar="COL", help="signal columns (default: all others)")
    p.add_argument("-o", "--output", metavar="FILE", help="output CSV (default: stdout)")
    p.add_argument("--suffix", default="_d3", help="suffix of the added columns (default: _d3)")
    p.add_argument("--unit", default=None, help="time unit of a date/time x column (default: s)")
    p.add_argument("--scheme", default="corrected", choices=V.SCHEMES)
    p.add_argument("--h", type=_h, default="auto", help="smoothing length or 'auto'")
    p.add_argument("--degree", type=_degree, default="auto", help="3-15 or 'auto'")
    p.add_argument("--window", default="triweight", help="window of the corrected scheme")
    p.add_argument("--nan-policy", default="raise", choices=V.NAN_POLICIES)
    p.add_argument("--plot", metavar="PNG", help="also draw the signals and f''' to this file")
    p.add_argument("-q", "--quiet", action="store_true", help="no summary and no progress bar")
    p.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    return p


def _read(path: str) -> pd.DataFrame:
    try:
        return pd.read_csv(sys.stdin if path == "-" else path)
    except FileNotFoundError:
        raise ValueError(f"cannot read {path!r}: no such file") from None
    except (OSError, UnicodeDecodeError, pd.errors.ParserError, pd.errors.EmptyDataError) as exc:
        reason = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise ValueError(f"cannot read {path!r}: {reason}") from None


def _numeric(frame: pd.DataFrame, col: str) -> np.ndarray:
    values = pd.to_numeric(frame[col], errors="coerce").to_numpy(dtype=np.float64)
    bad = np.isnan(values) & frame[col].notna().to_numpy()
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise ValueError(
            f"column {col!r} has a non-numeric value {frame[col].iloc[i]!r} at row {i}"
        )
    return values


def _x(frame: pd.DataFrame, col: str, unit: str | None) -> np.ndarray:
    s = frame[col]
    if s.dtype == object or pd.api.types.is_string_dtype(s.dtype):
        try:
            s = pd.to_datetime(s, format="ISO8601")
        except (ValueError, TypeError):
            return coordinates(_numeric(frame, col), unit, f"x column {col!r}")
    return coordinates(s, unit, f"x column {col!r}")


def _plot(
    path: str, x: np.ndarray, xlabel: str, frame: pd.DataFrame, ys: list[str], d3: np.ndarray
) -> None:
    try:
        from matplotlib.figure import Figure
    except ImportError:
        raise ValueError(
            "--plot needs matplotlib; install it with: pip install 'sph3learn[plot]'"
        ) from None
    order = np.argsort(x, kind="stable")
    fig = Figure(figsize=(7, 5), layout="constrained")
    top, bottom = fig.subplots(2, 1, sharex=True)
    for j, col in enumerate(ys):
        top.plot(x[order], frame[col].to_numpy(dtype=float)[order], label=col)
        bottom.plot(x[order], d3[order, j], label=f"{col}'''")
    top.set_ylabel("f")
    bottom.set_ylabel("f'''")
    bottom.set_xlabel(xlabel)
    top.legend()
    bottom.legend()
    try:
        fig.savefig(path, dpi=120)
    except (OSError, ValueError) as exc:
        raise ValueError(f"cannot write plot {path!r}: {exc}") from None


def _run(args: argparse.Namespace, stderr: TextIO) -> int:
    """Execute a parsed command line; raise ``ValueError`` on bad input."""
    start = time.perf_counter()
    frame = _read(args.input)
    ys = args.y if args.y else [c for c in frame.columns if c != args.x]
    missing = [c for c in [args.x, *ys] if c not in frame.columns]
    if missing:
        names = ", ".join(map(str, frame.columns))
        raise ValueError(f"no column {missing[0]!r} in {args.input!r}; columns are {names}")
    if not ys:
        raise ValueError("no y column: pass --y COL")
    new = [f"{c}{args.suffix}" for c in ys]
    clash = [c for c in new if c in frame.columns]
    if clash:
        raise ValueError(f"output column {clash[0]!r} already exists; choose another --suffix")
    x = _x(frame, args.x, args.unit)
    Y = np.column_stack([_numeric(frame, c) for c in ys])
    bar = ProgressBar(stderr, enabled=not args.quiet and stderr.isatty())
    params: dict[str, Any] = dict(scheme=args.scheme, h=args.h, degree=args.degree)
    try:
        d3, info = derivative_columns(
            x, Y, ys, args.nan_policy, progress=bar, window=args.window, **params
        )
    finally:
        bar.close()
    out = frame.assign(**{name: d3[:, j] for j, name in enumerate(new)})
    if args.plot:
        _plot(
            args.plot, x, args.x if args.unit is None else f"{args.x} [{args.unit}]", frame, ys, d3
        )
    if args.output:
        try:
            out.to_csv(args.output, index=False)
        except OSError as exc:
            raise ValueError(f"cannot write {args.output!r}: {exc.strerror or exc}") from None
    else:
        out.to_csv(sys.stdout, index=False)
    if not args.quiet:
        for col, d in zip(ys, info):
            noise = "n/a" if d["noise_std"] is None else f"{float(np.max(d['noise_std'])):.3g}"
            degree = "-" if d["degree"] is None else d["degree"]
            stderr.write(f"{PROG}: {col}: h={d['h']:.4g} degree={degree} noise_std={noise}\n")
        elapsed = time.perf_counter() - start
        stderr.write(f"{PROG}: {len(frame)} rows, {len(ys)} column(s) in {elapsed:.2f} s\n")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``sph3learn`` command; returns the exit status.

    Examples
    --------
    >>> main(["--version"])  # doctest: +ELLIPSIS
    sph3learn 0...
    0
    """
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # --help, --version, or a usage error (already printed)
        return int(exc.code or 0)
    try:
        return _run(args, sys.stderr)
    except BrokenPipeError:  # e.g. piped into `head`
        sys.stdout = open(os.devnull, "w")  # noqa: SIM115 - silence the flush at exit
        return 0
    except ValueError as exc:
        sys.stderr.write(f"{PROG}: error: {exc}\n")
        return 1


__all__ = ["main"]
