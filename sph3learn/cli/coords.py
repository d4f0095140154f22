"""The x column: numbers, else dates (``--date-format``, ISO 8601, inferred), in ``--unit``."""

from __future__ import annotations

import argparse
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from .cells import _missing, _numeric
from .csvio import _reason

if TYPE_CHECKING:  # imported where needed, after the cheap checks (``--help`` answers at once)
    import numpy as np
    import pandas as pd


def _quietly(call: Callable[[], Any]) -> Any:
    with warnings.catch_warnings():  # "could not infer format", "dayfirst with ISO" ...
        warnings.simplefilter("ignore")
        return call()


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


def _numeric_text(value: str, decimal: str, thousands: str | None = None) -> bool:
    try:
        float((value.replace(thousands, "") if thousands else value).replace(decimal, "."))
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

    from ..frames import coordinates

    name = f"x column {args.x!r}"
    if not args.date_format:
        try:
            values = _numeric(text, args.x, args.decimal, args.thousands)
            return Coordinates(coordinates(values, args.unit, name))
        except ValueError as numeric_error:
            present = np.flatnonzero(~_missing(text))
            first = str(text.iloc[present[0]]).strip() if len(present) else ""
            if not first or _numeric_text(first, args.decimal, args.thousands):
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
