"""The CSV file read as text and written back, and the guards against losing data.

:func:`_peek` finds the header, delimiter and line ending in the first
:data:`SNIFF_CHARS` characters without pandas; :func:`_load` then reads every
cell as its original text.  :func:`_check_targets` refuses an output that is the
input file, or that exists without ``--force``, before anything is computed;
:func:`_write` writes the table back.  :func:`_cannot_read` and :func:`_reason`
turn an exception into the one-line message of ``sph3learn: error:``.
"""

from __future__ import annotations

import argparse
import csv
import io
import os
import sys
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # imported where needed, after the cheap checks (``--help`` answers at once)
    import pandas as pd

SNIFF_CHARS = 8192
"""Characters of the input read to find its delimiter and header."""
DELIMITERS = ",;\t|"
"""Delimiters the sniffer chooses from (``--sep`` takes any one character)."""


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


def _reason(exc: BaseException) -> str:
    """The first line of an exception's message, without pandas' "You might want to try"."""
    text = str(exc).strip()
    line = text.splitlines()[0] if text else type(exc).__name__
    return line.split(" You might want to try")[0].rstrip()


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
    header = [name.strip() for name in next((row for row in rows if row), [])]  # "t, f": f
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
    header = [str(c).strip() for c in raw.iloc[0]]  # names without surrounding blanks
    cells = raw.iloc[1:].reset_index(drop=True)
    cells.columns = range(len(header))
    return Table(header, cells, head.sep, head.lineterminator)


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
