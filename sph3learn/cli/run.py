"""The orchestration: :func:`main` parses the command line, :func:`_run` does the rest.

In order: the cheap checks (the file's header, the columns, the output paths),
then reading, the fit, writing the CSV, the stderr summary and the plot.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from collections.abc import Sequence
from typing import Any, TextIO

from .._params import PARAMETERS
from .args import PROG, build_parser
from .cells import _is_bool, _numeric
from .coords import Coordinates, _x
from .csvio import _check_targets, _load, _peek, _write
from .plot import _plot
from .progress import ProgressBar


def _columns(args: argparse.Namespace, header: list[str]) -> list[str]:
    """The y columns asked for (default: all but x); refuse names not in ``header``."""
    ys = args.y if args.y else [c for c in header if c != args.x]
    missing = [c for c in [args.x, *ys] if c not in header]
    if missing:
        names = ", ".join(header)
        raise ValueError(f"no column {missing[0]!r} in {args.input!r}; columns are {names}")
    twice = [c for c in [args.x, *ys] if header.count(c) > 1]
    if twice:
        raise ValueError(
            f"column {twice[0]!r} appears {header.count(twice[0])} times in {args.input!r}; "
            "rename the copies"
        )
    return ys


BAND_SUFFIXES = ("_std", "_lower", "_upper")
"""Columns ``--std`` adds after each f''' column's name."""


def _new_columns(args: argparse.Namespace, header: list[str], ys: list[str]) -> list[str]:
    """The added columns' names: the f''' columns, then (``--std``) their bands per column."""
    if not ys:
        raise ValueError("no y column: pass --y COL")
    new = [f"{c}{args.suffix}" for c in ys]
    if getattr(args, "std", False):
        new += [f"{c}{args.suffix}{b}" for c in ys for b in BAND_SUFFIXES]
    clash = [c for c in new if c in header]
    if clash:
        raise ValueError(f"output column {clash[0]!r} already exists; choose another --suffix")
    return new


def _summary(
    args: argparse.Namespace,
    coords: Coordinates,
    ys: list[str],
    info: list[dict[str, Any]],
    rows: int,
    elapsed: float,
) -> str:
    """The stderr report: how x was read, each column's h and degree, rows and time.

    Examples
    --------
    >>> import argparse
    >>> import argparse, pandas as pd
    >>> args = argparse.Namespace(x="t", unit=None)
    >>> info = [{"h": 1.2375e6, "degree": 5, "noise_std": None}]
    >>> dates = pd.Series(pd.to_datetime(["2024-03-01T12:00+01:00"], utc=True))
    >>> print(_summary(args, Coordinates(None, dates), ["a"], info, 40, 0.5), end="")
    sph3learn: x 't': dates, in s since 2024-03-01 11:00:00 UTC
    sph3learn: a: h=1.238e+06 s degree=5 noise_std=n/a
    sph3learn: 40 rows, 1 column(s) in 0.50 s
    """
    import numpy as np

    lines = []
    unit = ""
    if coords.dates is not None:
        unit = f" {args.unit or 's'}"
        lines.append(
            f"x {args.x!r}: dates, in{unit} since {coords.dates.min():%Y-%m-%d %H:%M:%S} UTC"
        )
        if coords.note:
            lines.append(f"note: {coords.note}")
    for col, d in zip(ys, info):
        noise = "n/a" if d["noise_std"] is None else f"{float(np.max(d['noise_std'])):.3g}"
        degree = "-" if d["degree"] is None else d["degree"]
        h = float(np.max(d["h"]))
        zone = d.get("end_zone")
        ends = "" if zone is None else f" ends' zone: x < {zone[0]:.4g} or x > {zone[1]:.4g}"
        lines.append(f"{col}: h={h:.4g}{unit} degree={degree} noise_std={noise}{ends}")
    lines.append(f"{rows} rows, {len(ys)} column(s) in {elapsed:.2f} s")
    return "".join(f"{PROG}: {line}\n" for line in lines)


def _run(args: argparse.Namespace, stderr: TextIO) -> int:
    """Execute a parsed command line; raise ``ValueError`` on bad input.

    The cheap checks (the file, its header, the output paths) come before
    numpy, pandas and the estimator are imported.
    """
    start = time.perf_counter()
    head = _peek(args.input, args.sep)
    if args.decimal == head.sep:
        raise ValueError(f"--decimal {args.decimal!r} is also the delimiter; pass another --sep")
    if args.thousands is not None and (
        len(args.thousands) != 1 or args.thousands in (args.decimal, head.sep)
    ):
        raise ValueError(
            f"--thousands {args.thousands!r} must be one character, neither the decimal mark "
            f"{args.decimal!r} nor the delimiter {head.sep!r}"
        )
    ys = _columns(args, head.header)
    if args.y:
        _new_columns(args, head.header, ys)
    _check_targets(args)
    if args.level is not None and not args.std:
        raise ValueError(
            f"--level {args.level:g} sets the confidence level of --std's interval; pass --std "
            "as well, or drop --level"
        )
    args.level = 0.95 if args.level is None else args.level
    if not 0.0 < args.level < 1.0:
        raise ValueError(f"--level must lie strictly between 0 and 1, got {args.level}")

    import numpy as np

    from ..batch import derivative_columns

    table = _load(args.input, head)
    columns = table.header
    ys = _columns(args, columns)  # pandas' reading of the header is the one written back
    if not args.y:
        flags = [c for c in ys if _is_bool(table.column(c))]
        ys = [c for c in ys if c not in flags]
        if flags and not args.quiet:
            stderr.write(
                f"{PROG}: skipping boolean column(s) {', '.join(map(repr, flags))} "
                "(choose columns with --y)\n"
            )
    new = _new_columns(args, columns, ys)
    coords = _x(table.column(args.x), args)
    x = coords.x
    Y = np.column_stack([_numeric(table.column(c), c, args.decimal, args.thousands) for c in ys])
    bar = ProgressBar(stderr, enabled=not args.quiet and stderr.isatty())
    params: dict[str, Any] = {name: getattr(args, name) for name in PARAMETERS}
    nan_policy = params.pop("nan_policy")
    bands = ("std", "lower", "upper") if args.std else ()
    import warnings

    from ..exceptions import Sph3learnWarning

    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", Sph3learnWarning)
            d3, info, extra = derivative_columns(
                x, Y, ys, nan_policy, progress=bar, bands=bands, level=args.level,
                time_x=coords.dates is not None, workers=args.jobs, **params,
            )  # fmt: skip
    finally:
        bar.close()
    for w in caught:  # the library's warnings as CLI lines (even with -q); others unchanged
        if issubclass(w.category, Sph3learnWarning):
            stderr.write(f"{PROG}: warning: {w.message}\n")
        else:
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    out = table.cells.copy()
    added = [d3[:, j] for j in range(len(ys))]
    added += [extra[b][:, j] for j in range(len(ys)) for b in bands]
    for j, values in enumerate(added):
        out[len(columns) + j] = values
    _write(out, [*columns, *new], table, args)
    if not args.quiet:
        stderr.write(_summary(args, coords, ys, info, len(out), time.perf_counter() - start))
    if args.plot:
        band = (extra["lower"], extra["upper"]) if args.std else None
        _plot(args.plot, coords, args, Y, ys, d3, band)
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
