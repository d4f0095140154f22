"""The argument parser of ``sph3learn``, built from :data:`sph3learn._params.PARAMETERS`.

Also :data:`PROG`, the program name that starts every message.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from typing import Any

from .. import __version__
from .._params import PARAMETERS, Param

PROG = "sph3learn"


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


def _jobs(text: str) -> int:
    """``--jobs``: a non-zero integer (``-1``: all cores)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a non-zero integer, got {text!r}") from None
    if value == 0:
        raise argparse.ArgumentTypeError("must be a non-zero integer, got 0")
    return value


CLI_OWN = ("unit",)
"""Estimator parameters the CLI declares itself (``--unit`` belongs with the date options)."""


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
    p.add_argument(
        "--thousands",
        metavar="CHAR",
        default=None,
        help="thousands separator of the x and y numbers, removed before reading them, "
        "e.g. --thousands , for 1,234.5 (default: none)",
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
        if name in CLI_OWN:
            continue
        metavar = "{" + ",".join(param.choices) + "}" if param.choices else None
        est.add_argument(
            "--" + name.replace("_", "-"),
            dest=name,
            type=_param_type(param),
            default=param.default,
            metavar=metavar,
            help=f"{param.help} (default: {param.default})",
        )
    p.add_argument(
        "--std",
        action="store_true",
        help="also write each column's standard error (COL{suffix}_std, noise only) and its "
        "bias-corrected confidence interval (COL{suffix}_lower, COL{suffix}_upper); --plot "
        "then draws the interval",
    )
    p.add_argument(
        "--level", type=float, default=None, help="confidence level of --std (default: 0.95)"
    )
    p.add_argument(
        "--jobs",
        type=_jobs,
        default=1,
        metavar="N",
        help="worker processes the y columns are spread over, at most one per column and "
        "per available core (-1: all cores; default: 1); --n-jobs stays the threads "
        "within one column",
    )
    p.add_argument("--plot", metavar="PNG", help="also draw the signals and f''' to this file")
    p.add_argument("-q", "--quiet", action="store_true", help="no summary and no progress bar")
    p.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    return p
