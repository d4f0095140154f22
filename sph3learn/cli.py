"""Command line: ``sph3learn data.csv --x t --y pos`` adds f''' columns to a CSV.

Errors in the input (unreadable file, missing or non-numeric column, NaN,
too few rows, bad options) print one line ``sph3learn: error: ...`` to stderr
and exit with status 1 (2 for bad command-line syntax).

The input is never changed: an output that is the input file is refused, an
existing output is kept unless ``--force`` is given, and every column that is
not computed is written back with its original text (IDs such as ``00001``,
``NA`` cells and all digits of floats survive).  The CSV is written before the
optional plot is drawn, so a failing plot does not lose the computed columns.
"""

from __future__ import annotations

import argparse
import csv
import io
import os
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, TextIO

from . import __version__
from ._params import PARAMETERS, Param

if TYPE_CHECKING:  # imported where needed, after the cheap checks (``--help`` answers at once)
    import numpy as np
    import pandas as pd

PROG = "sph3learn"
SNIFF_CHARS = 8192
"""Characters of the input read to find its delimiter and header."""
DELIMITERS = ",;\t|"
"""Delimiters the sniffer chooses from (``--sep`` takes any one character)."""
NA_TEXT = frozenset(
    {"", "#N/A", "#N/A N/A", "#NA", "-1.#IND", "-1.#QNAN", "-NaN", "-nan", "1.#IND", "1.#QNAN",
     "<NA>", "N/A", "NA", "NULL", "NaN", "None", "n/a", "nan", "null"}
)  # fmt: skip
"""Cell texts read as missing in the x and y columns (pandas' default NA strings)."""
BOOL_TEXT = frozenset({"True", "False", "true", "false", "TRUE", "FALSE"})
"""Cell texts of a boolean column (skipped by the default choice of y columns)."""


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


def _param_type(param: Param) -> Callable[[str], Any]:
    """An argparse ``type=`` that reads and checks ``param`` with :meth:`Param.from_text`."""

    def parse(text: str) -> Any:
        try:
            return param.from_text(text)
        except (ValueError, TypeError) as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None

    parse.__name__ = param.name
    return parse


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``sph3learn``.

    Every estimator parameter of :data:`sph3learn._params.PARAMETERS` is an
    option ``--name`` (``_`` written ``-``), read and checked by
    :meth:`~sph3learn._params.Param.from_text`.

    Examples
    --------
    >>> args = build_parser().parse_args(["data.csv", "--x", "t", "--h", "0.5"])
    >>> args.x, args.h, args.degree, args.nan_policy, args.rtol
    ('t', 0.5, 'auto', 'raise', 1e-08)
    >>> build_parser().parse_args(["d.csv", "--x", "t", "--derivative", "3"]).derivative
    (3,)
    """
    p = argparse.ArgumentParser(
        prog=PROG,
        description="Estimate third derivatives f''' of columns of a CSV file with SPH kernels.",
    )
    p.add_argument("input", help="input CSV file ('-' for stdin)")
    p.add_argument("--x", required=True, metavar="COL", help="coordinate column (numeric or dates)")
    p.add_argument(
        "--y", nargs="+", metavar="COL", help="signal columns (default: all others but booleans)"
    )
    p.add_argument("-o", "--output", metavar="FILE", help="output CSV (default: stdout)")
    p.add_argument(
        "--force", action="store_true", help="overwrite an existing output (never the input)"
    )
    p.add_argument("--suffix", default="_d3", help="suffix of the added columns (default: _d3)")
    p.add_argument("--unit", default=None, help="time unit of a date/time x column (default: s)")
    est = p.add_argument_group("estimator parameters (see ThirdDerivativeEstimator)")
    for name, param in PARAMETERS.items():
        metavar = "{" + ",".join(param.choices) + "}" if param.choices else None
        est.add_argument(
            "--" + name.replace("_", "-"),
            dest=name,
            type=_param_type(param),
            default=param.default,
            metavar=metavar,
            help=f"{param.help} (default: {param.default})",
        )
    p.add_argument("--plot", metavar="PNG", help="also draw the signals and f''' to this file")
    p.add_argument("-q", "--quiet", action="store_true", help="no summary and no progress bar")
    p.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    return p


@dataclass
class Head:
    """What the first :data:`SNIFF_CHARS` characters of the input tell, read without pandas."""

    header: list[str]
    sep: str
    lineterminator: str
    text: str | None
    """The whole input when it is stdin (read once), else ``None``."""


def _cannot_read(path: str, exc: BaseException) -> ValueError:
    if isinstance(exc, FileNotFoundError):
        return ValueError(f"cannot read {path!r}: no such file")
    if isinstance(exc, IsADirectoryError):
        return ValueError(f"cannot read {path!r}: is a directory")
    text = str(exc).strip()
    if isinstance(exc, OSError) and exc.strerror:
        text = exc.strerror
    reason = text.splitlines()[0] if text else type(exc).__name__
    return ValueError(f"cannot read {path!r}: {reason}")


def _delimiter(sample: str, sep: str | None) -> str:
    return sep or ","


def _peek(path: str, sep: str | None) -> Head:
    """Header, delimiter and line ending of ``path`` (``-``: stdin) from its first characters."""
    text = None
    try:
        if path == "-":
            text = sys.stdin.read()
            sample = text[:SNIFF_CHARS]
        else:
            with open(path, encoding="utf-8-sig", newline="") as fh:
                sample = fh.read(SNIFF_CHARS)
    except (OSError, ValueError) as exc:  # UnicodeDecodeError is a ValueError
        raise _cannot_read(path, exc) from None
    if not sample.strip():
        raise ValueError(f"cannot read {path!r}: No columns to parse from file")
    delimiter = _delimiter(sample, sep)
    rows = csv.reader(io.StringIO(sample, newline=""), delimiter=delimiter)
    header = next((row for row in rows if row), [])
    terminator = "\r\n" if "\r\n" in sample else "\n"
    return Head(header, delimiter, terminator, text)


@dataclass
class Table:
    """A CSV file read as text: header, cells (``str``), delimiter and line ending."""

    header: list[str]
    cells: pd.DataFrame
    sep: str
    lineterminator: str

    def column(self, name: str) -> pd.Series:
        """The text of column ``name``."""
        return self.cells.iloc[:, self.header.index(name)]


def _load(path: str, head: Head) -> Table:
    """Read ``path`` once with pandas, every cell as its original text."""
    import pandas as pd

    source: Any = path if head.text is None else io.StringIO(head.text)
    try:
        raw = pd.read_csv(
            source,
            sep=head.sep,
            header=None,
            dtype=str,
            keep_default_na=False,
            na_filter=False,
            encoding="utf-8-sig",
        )
    except (OSError, ValueError, pd.errors.ParserError, pd.errors.EmptyDataError) as exc:
        raise _cannot_read(path, exc) from None
    header = [str(c) for c in raw.iloc[0]]
    cells = raw.iloc[1:].reset_index(drop=True)
    cells.columns = range(len(header))
    return Table(header, cells, head.sep, head.lineterminator)


def _missing(text: pd.Series) -> np.ndarray:

    return (text.isna() | text.str.strip().isin(NA_TEXT)).to_numpy(dtype=bool)


def _is_bool(text: pd.Series) -> bool:
    present = text[~_missing(text)].str.strip()
    return len(present) > 0 and bool(present.isin(BOOL_TEXT).all())


def _numeric(text: pd.Series, col: str) -> np.ndarray:
    """Column ``col`` as float64; missing cells (``NA``, empty, ...) are NaN."""
    import numpy as np
    import pandas as pd

    missing = _missing(text)
    stripped = text.str.strip().where(~missing)
    values = pd.to_numeric(stripped, errors="coerce").to_numpy(dtype=np.float64, na_value=np.nan)
    bad = np.isnan(values) & ~missing
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        value = text.iloc[i]
        if value.strip() in BOOL_TEXT:
            raise ValueError(f"column {col!r} is boolean ({value!r} at row {i}), not numeric")
        raise ValueError(f"column {col!r} has a non-numeric value {value!r} at row {i}")
    return values


def _x(text: pd.Series, col: str, unit: str | None) -> np.ndarray:
    import pandas as pd

    from .frames import coordinates

    try:
        values = _numeric(text, col)
    except ValueError as numeric_error:
        missing = _missing(text)
        try:
            dates = pd.to_datetime(text.where(~missing), format="ISO8601", utc=True)
        except (ValueError, TypeError):
            raise numeric_error from None
        return coordinates(dates, unit, f"x column {col!r}")
    return coordinates(values, unit, f"x column {col!r}")


def _same_file(a: str, b: str) -> bool:
    """Whether paths ``a`` and ``b`` name one file (symlinks and hard links included)."""
    if os.path.realpath(a) == os.path.realpath(b):
        return True
    try:
        return os.path.samefile(a, b)
    except OSError:
        return False


def _check_target(path: str, what: str, args: argparse.Namespace, parent: bool = True) -> None:
    """Refuse an output ``path`` that is the input or exists (without ``--force``).

    With ``parent``, also one whose directory does not exist.
    """
    if args.input != "-" and _same_file(path, args.input):
        raise ValueError(
            f"{what} {path!r} is the input file; refusing to overwrite it (choose another name)"
        )
    if os.path.isdir(path):
        raise ValueError(f"cannot write {path!r}: is a directory")
    if os.path.lexists(path) and not args.force:
        raise ValueError(f"{what} {path!r} exists; pass --force to overwrite it")
    folder = os.path.dirname(os.path.abspath(path))
    if parent and not os.path.isdir(folder):
        raise ValueError(f"cannot write {path!r}: no such directory {folder!r}")


def _check_targets(args: argparse.Namespace) -> None:
    if args.output:
        _check_target(args.output, "output file", args)
    if args.plot:
        if args.output and _same_file(args.plot, args.output):
            raise ValueError(f"--plot {args.plot!r} is the output file; choose another name")
        _check_target(args.plot, "plot file", args, parent=False)  # fails after the CSV


def _write(frame: pd.DataFrame, header: list[str], table: Table, args: argparse.Namespace) -> None:
    options: dict[str, Any] = dict(
        sep=table.sep, header=header, index=False, lineterminator=table.lineterminator
    )
    if not args.output:
        frame.to_csv(sys.stdout, **options)
        sys.stdout.flush()
        return
    try:
        with open(args.output, "w" if args.force else "x", encoding="utf-8", newline="") as fh:
            frame.to_csv(fh, **options)
    except FileExistsError:
        raise ValueError(
            f"output file {args.output!r} exists; pass --force to overwrite it"
        ) from None
    except OSError as exc:
        raise ValueError(f"cannot write {args.output!r}: {exc.strerror or exc}") from None


def _plot(
    path: str, x: np.ndarray, xlabel: str, Y: np.ndarray, ys: list[str], d3: np.ndarray
) -> None:
    try:
        from matplotlib.figure import Figure
    except ImportError:
        raise ValueError(
            "--plot needs matplotlib; install it with: pip install 'sph3learn[plot]'"
        ) from None
    import numpy as np

    order = np.argsort(x, kind="stable")
    fig = Figure(figsize=(7, 5), layout="constrained")
    top, bottom = fig.subplots(2, 1, sharex=True)
    for j, col in enumerate(ys):
        top.plot(x[order], Y[order, j], label=col)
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


def _new_columns(args: argparse.Namespace, header: list[str], ys: list[str]) -> list[str]:
    if not ys:
        raise ValueError("no y column: pass --y COL")
    new = [f"{c}{args.suffix}" for c in ys]
    clash = [c for c in new if c in header]
    if clash:
        raise ValueError(f"output column {clash[0]!r} already exists; choose another --suffix")
    return new


def _run(args: argparse.Namespace, stderr: TextIO) -> int:
    """Execute a parsed command line; raise ``ValueError`` on bad input.

    The cheap checks (the file, its header, the output paths) come before
    numpy, pandas and the estimator are imported.
    """
    start = time.perf_counter()
    head = _peek(args.input, None)
    ys = _columns(args, head.header)
    if args.y:
        _new_columns(args, head.header, ys)
    _check_targets(args)

    import numpy as np

    from .frames import derivative_columns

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
    x = _x(table.column(args.x), args.x, args.unit)
    Y = np.column_stack([_numeric(table.column(c), c) for c in ys])
    bar = ProgressBar(stderr, enabled=not args.quiet and stderr.isatty())
    params: dict[str, Any] = {name: getattr(args, name) for name in PARAMETERS}
    nan_policy = params.pop("nan_policy")
    try:
        d3, info = derivative_columns(x, Y, ys, nan_policy, progress=bar, **params)
    finally:
        bar.close()
    out = table.cells.copy()
    for j in range(len(new)):
        out[len(columns) + j] = d3[:, j]
    _write(out, [*columns, *new], table, args)
    if not args.quiet:
        for col, d in zip(ys, info):
            noise = "n/a" if d["noise_std"] is None else f"{float(np.max(d['noise_std'])):.3g}"
            degree = "-" if d["degree"] is None else d["degree"]
            stderr.write(f"{PROG}: {col}: h={d['h']:.4g} degree={degree} noise_std={noise}\n")
        elapsed = time.perf_counter() - start
        stderr.write(f"{PROG}: {len(out)} rows, {len(ys)} column(s) in {elapsed:.2f} s\n")
    if args.plot:
        xlabel = args.x if args.unit is None else f"{args.x} [{args.unit}]"
        _plot(args.plot, x, xlabel, Y, ys, d3)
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
