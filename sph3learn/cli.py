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
import re
import sys
import time
import warnings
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


def _sep(text: str) -> str:
    """``--sep``: one character; ``\\t`` or ``tab`` is a tab."""
    value = "\t" if text in ("\\t", "tab", "TAB") else text
    if len(value) != 1 or value in '\r\n"':
        raise argparse.ArgumentTypeError(
            f"must be one character other than a quote or newline (\\t for tab), got {text!r}"
        )
    return value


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
    p.add_argument(
        "--sep", type=_sep, metavar="CHAR", help="delimiter (default: sniffed among , ; tab |)"
    )
    p.add_argument(
        "--decimal",
        choices=(".", ","),
        metavar="{.|,}",
        default=".",
        help="decimal mark of the x and y numbers and of the added columns (default: .)",
    )
    p.add_argument("--unit", default=None, help="time unit of a date/time x column (default: s)")
    p.add_argument(
        "--date-format",
        metavar="FMT",
        help="strftime format of the x dates, e.g. %%d.%%m.%%Y %%H:%%M "
        "(default: ISO 8601, else inferred)",
    )
    p.add_argument(
        "--dayfirst", action="store_true", help="read ambiguous dates such as 01/02/2024 day first"
    )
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
    r"""``sep`` if given, else the delimiter :class:`csv.Sniffer` finds in ``sample``, else ``,``.

    The sniffer chooses among :data:`DELIMITERS`; a choice that does not occur in
    the header line loses to the delimiter that does (``1,5`` decimal commas in
    a semicolon file).

    Examples
    --------
    >>> _delimiter("t;a;b\n0;1,5;2\n1;2,5;3\n", None)
    ';'
    >>> _delimiter("t,a\n0,1\n1,2\n", None), _delimiter("t\ta\n0\t1\n", None)
    (',', '\t')
    >>> _delimiter("t\n0\n1\n", None), _delimiter("t,a\n", "|")
    (',', '|')
    """
    if sep:
        return sep
    lines = sample.splitlines()
    if len(sample) >= SNIFF_CHARS and len(lines) > 1:
        lines = lines[:-1]  # the sample may end inside a line
    try:
        found = csv.Sniffer().sniff("\n".join(lines), delimiters=DELIMITERS).delimiter
    except csv.Error:
        found = ""
    header = lines[0] if lines else ""
    counts = {d: header.count(d) for d in DELIMITERS if d in header}
    if found and (found in header or not counts):
        return found
    return max(counts, key=counts.__getitem__) if counts else ","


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


def _numeric(text: pd.Series, col: str, decimal: str = ".") -> np.ndarray:
    """Column ``col`` as float64; missing cells (``NA``, empty, ...) are NaN."""
    import numpy as np
    import pandas as pd

    missing = _missing(text)
    stripped = text.str.strip().where(~missing)
    if decimal != ".":
        stripped = stripped.str.replace(decimal, ".", regex=False)
    values = pd.to_numeric(stripped, errors="coerce").to_numpy(dtype=np.float64, na_value=np.nan)
    bad = np.isnan(values) & ~missing
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        value = text.iloc[i]
        if value.strip() in BOOL_TEXT:
            raise ValueError(f"column {col!r} is boolean ({value!r} at row {i}), not numeric")
        hint = ""
        if decimal == "." and re.fullmatch(r"[-+]?\d*,\d+", value.strip()):
            hint = " (a decimal comma? pass --decimal ,)"
        raise ValueError(f"column {col!r} has a non-numeric value {value!r} at row {i}{hint}")
    return values


def _quietly(call: Callable[[], Any]) -> Any:
    with warnings.catch_warnings():  # "could not infer format", "dayfirst with ISO" ...
        warnings.simplefilter("ignore")
        return call()


def _reason(exc: BaseException) -> str:
    """The first line of an exception's message, without pandas' "You might want to try"."""
    text = str(exc).strip()
    line = text.splitlines()[0] if text else type(exc).__name__
    return line.split(" You might want to try")[0].rstrip()


def _dates(text: pd.Series, args: argparse.Namespace) -> tuple[pd.Series, str | None, bool]:
    """``text`` as UTC datetimes (NaT where missing), the format that read them, and dayfirst.

    Tried in turn: ``--date-format``; else ISO 8601, then a format pandas infers
    from the first date (month first unless ``--dayfirst``), then, without
    ``--dayfirst``, the same day first (for dates such as ``13/01/2024``).
    ``ValueError`` with pandas' reason if none reads every cell.
    """
    import pandas as pd

    values = text.str.strip().where(~_missing(text))
    if args.date_format:
        tries = [(args.date_format, args.dayfirst)]
    else:
        tries = [("ISO8601", args.dayfirst), (None, args.dayfirst)]
        if not args.dayfirst:
            tries.append((None, True))
    reason = ""
    for fmt, dayfirst in tries:
        try:
            dates = _quietly(
                lambda fmt=fmt, dayfirst=dayfirst: pd.to_datetime(
                    values, format=fmt, dayfirst=dayfirst, utc=True
                )
            )
        except (ValueError, TypeError, OverflowError) as exc:
            reason = reason or _reason(exc)
            continue
        return dates, fmt, dayfirst
    given = f" with --date-format {args.date_format!r}" if args.date_format else ""
    raise ValueError(
        f"x column {args.x!r}: cannot read dates{given}: {reason} "
        "(see --date-format and --dayfirst)"
    )


def _numeric_text(value: str, decimal: str) -> bool:
    try:
        float(value.replace(decimal, "."))
    except ValueError:
        return False
    return True


def _looks_like_date(value: str, dayfirst: bool) -> bool:
    import pandas as pd

    try:
        _quietly(lambda: pd.to_datetime(value, dayfirst=dayfirst))
    except (ValueError, TypeError, OverflowError):
        return False
    return True


@dataclass
class Coordinates:
    """The x column as floats (for the fit), and as UTC datetimes when it holds dates."""

    x: np.ndarray
    dates: pd.Series | None = None
    note: str | None = None
    """A word on how ambiguous dates were read, for stderr."""


def _x(text: pd.Series, args: argparse.Namespace) -> Coordinates:
    """Parse the x column: numbers, else dates (ISO 8601, ``--date-format``, inferred)."""
    import numpy as np
    import pandas as pd

    from .frames import coordinates

    name = f"x column {args.x!r}"
    if not args.date_format:
        try:
            return Coordinates(coordinates(_numeric(text, args.x, args.decimal), args.unit, name))
        except ValueError as numeric_error:
            present = np.flatnonzero(~_missing(text))
            first = str(text.iloc[present[0]]).strip() if len(present) else ""
            if not first or _numeric_text(first, args.decimal):
                raise  # a numeric column with a bad cell, or a --unit on numbers
            if not _looks_like_date(first, args.dayfirst):
                raise numeric_error from None
    dates, fmt, dayfirst = _dates(text, args)
    note = None
    if fmt is None and not args.dayfirst:  # a format pandas inferred: ambiguous?
        if dayfirst:
            note = f"dates of {args.x!r} are not month first; read them day first"
        else:  # would day first read them otherwise?
            flipped = _quietly(
                lambda: pd.to_datetime(
                    text.str.strip().where(~_missing(text)),
                    dayfirst=True,
                    utc=True,
                    errors="coerce",
                )
            )
            differ = ((flipped != dates) & dates.notna() & flipped.notna()).to_numpy(bool)
            if differ.any():
                i = int(np.flatnonzero(differ)[0])
                note = (
                    f"dates of {args.x!r} read month first ({text.iloc[i].strip()!r} is "
                    f"{dates.iloc[i]:%Y-%m-%d}); pass --dayfirst to read them day first"
                )
    return Coordinates(coordinates(dates, args.unit, name), dates, note)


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
        sep=table.sep,
        header=header,
        index=False,
        lineterminator=table.lineterminator,
        decimal=args.decimal,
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


def robust_limits(
    values: np.ndarray, trim: float = 0.05, q: tuple[float, float] = (1.0, 99.0), pad: float = 0.1
) -> tuple[float, float] | None:
    """y-limits that show the interior of ``values`` (rows in x order), or ``None``.

    The interior leaves out the first and last ``trim`` of the rows, where
    f''' estimates spike; the limits are its ``q`` percentiles widened by
    ``pad`` of their span.  ``None`` when every finite value already fits (the
    axis may then scale itself).

    Examples
    --------
    >>> import numpy as np
    >>> v = np.r_[1e6, np.linspace(-1.0, 1.0, 98), -1e6]
    >>> lo, hi = robust_limits(v)
    >>> bool(-1.3 < lo < -1.0 and 1.0 < hi < 1.3)
    True
    >>> robust_limits(np.linspace(-1.0, 1.0, 100)) is None
    True
    """
    import numpy as np

    v = np.asarray(values, dtype=float)
    cut = int(trim * len(v))
    interior = v[cut : len(v) - cut].ravel()
    interior = interior[np.isfinite(interior)]
    finite = v[np.isfinite(v)]
    if len(interior) < 2:
        return None
    lo, hi = (float(b) for b in np.percentile(interior, q))
    span = hi - lo if hi > lo else max(abs(hi), 1e-300)
    lo, hi = lo - pad * span, hi + pad * span
    if finite.min() >= lo and finite.max() <= hi:
        return None
    return lo, hi


def figure(
    coords: Coordinates, args: argparse.Namespace, Y: np.ndarray, ys: list[str], d3: np.ndarray
) -> Any:
    """The ``--plot`` figure: signals on top, f''' below, against x or the x dates.

    For a date x column the axis shows the parsed datetimes (UTC); the f'''
    panel's y-limits come from :func:`robust_limits` of its interior values, so
    end spikes do not flatten it (the panel's title then says how many values
    are off the scale).
    """
    import numpy as np
    from matplotlib.figure import Figure

    order = np.argsort(coords.x, kind="stable")
    if coords.dates is not None:
        x = coords.dates.dt.tz_convert(None).to_numpy()
        xlabel = f"{args.x} (UTC)"
    else:
        x = coords.x
        xlabel = args.x if args.unit is None else f"{args.x} [{args.unit}]"
    fig = Figure(figsize=(7, 5), layout="constrained")
    top, bottom = fig.subplots(2, 1, sharex=True)
    for j, col in enumerate(ys):
        top.plot(x[order], Y[order, j], label=col)
        bottom.plot(x[order], d3[order, j], label=f"{col}'''")
    top.set_ylabel("f")
    unit = f" [per {args.unit or 's'}\u00b3]" if coords.dates is not None else ""
    bottom.set_ylabel(f"f'''{unit}")
    bottom.set_xlabel(xlabel)
    limits = robust_limits(d3[order])
    if limits is not None:
        bottom.set_ylim(*limits)
        off = int(np.sum((d3 < limits[0]) | (d3 > limits[1])))
        bottom.set_title(
            f"{off} value(s) off the scale (y-limits: 1st-99th percentile)", fontsize=8
        )
    if coords.dates is not None:
        from matplotlib.dates import AutoDateLocator, ConciseDateFormatter

        locator = AutoDateLocator()
        bottom.xaxis.set_major_locator(locator)
        bottom.xaxis.set_major_formatter(ConciseDateFormatter(locator))
    top.legend()
    bottom.legend()
    return fig


def _plot(
    path: str,
    coords: Coordinates,
    args: argparse.Namespace,
    Y: np.ndarray,
    ys: list[str],
    d3: np.ndarray,
) -> None:
    try:
        import matplotlib.figure  # noqa: F401 - only to tell whether matplotlib is there
    except ImportError:
        raise ValueError(
            "--plot needs matplotlib; install it with: pip install 'sph3learn[plot]'"
        ) from None
    fig = figure(coords, args, Y, ys, d3)
    try:
        fig.savefig(path, dpi=120)
    except (OSError, ValueError) as exc:
        raise ValueError(f"cannot write plot {path!r}: {_reason(exc)}") from None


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
        lines.append(f"{col}: h={h:.4g}{unit} degree={degree} noise_std={noise}")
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
    coords = _x(table.column(args.x), args)
    x = coords.x
    Y = np.column_stack([_numeric(table.column(c), c, args.decimal) for c in ys])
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
        stderr.write(_summary(args, coords, ys, info, len(out), time.perf_counter() - start))
    if args.plot:
        _plot(args.plot, coords, args, Y, ys, d3)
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
