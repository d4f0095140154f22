"""Command line: ``sph3learn data.csv --x t --y pos`` adds f''' columns to a CSV.

Errors in the input (unreadable file, missing or non-numeric column, NaN,
too few rows, bad options) print one line ``sph3learn: error: ...`` to stderr
and exit with status 1 (2 for bad command-line syntax).

The input is never changed: an output that is the input file is refused, an
existing output is kept unless ``--force`` is given, and every column that is
not computed is written back with its original text (IDs such as ``00001``,
``NA`` cells and all digits of floats survive).  The CSV is written before the
optional plot is drawn, so a failing plot does not lose the computed columns.

One module per step: :mod:`~sph3learn.cli.args` (the parser),
:mod:`~sph3learn.cli.csvio` (reading the CSV as text, writing it, the guards
against overwriting), :mod:`~sph3learn.cli.cells` (cell texts as numbers),
:mod:`~sph3learn.cli.coords` (the x column: numbers or dates),
:mod:`~sph3learn.cli.progress` (the progress bar), :mod:`~sph3learn.cli.plot`
(``--plot``) and :mod:`~sph3learn.cli.run` (:func:`main`, which ties them
together).  None imports numpy, pandas or matplotlib at import time, so
``--help``, ``--version`` and input errors answer at once.
"""

from .args import PROG, build_parser
from .cells import BOOL_TEXT, NA_TEXT
from .coords import Coordinates
from .csvio import DELIMITERS, SNIFF_CHARS, Head, Table
from .plot import figure, robust_limits
from .progress import ProgressBar
from .run import main

__all__ = [
    "BOOL_TEXT",
    "DELIMITERS",
    "NA_TEXT",
    "PROG",
    "SNIFF_CHARS",
    "Coordinates",
    "Head",
    "ProgressBar",
    "Table",
    "build_parser",
    "figure",
    "main",
    "robust_limits",
]
