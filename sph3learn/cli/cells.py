"""A column's cell texts as values: missing cells, boolean columns, numbers."""

from __future__ import annotations

import re
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # imported where needed, after the cheap checks (``--help`` answers at once)
    import numpy as np
    import pandas as pd

NA_TEXT = frozenset(
    {"", "#N/A", "#N/A N/A", "#NA", "-1.#IND", "-1.#QNAN", "-NaN", "-nan", "1.#IND", "1.#QNAN",
     "<NA>", "N/A", "NA", "NULL", "NaN", "None", "n/a", "nan", "null"}
)  # fmt: skip
"""Cell texts read as missing in the x and y columns (pandas' default NA strings)."""
BOOL_TEXT = frozenset({"True", "False", "true", "false", "TRUE", "FALSE"})
"""Cell texts of a boolean column (skipped by the default choice of y columns)."""


def _missing(text: pd.Series) -> np.ndarray:
    """Which cells are missing: NaN, or one of :data:`NA_TEXT` once stripped."""
    return (text.isna() | text.str.strip().isin(NA_TEXT)).to_numpy(dtype=bool)


def _is_bool(text: pd.Series) -> bool:
    present = text[~_missing(text)].str.strip()
    return len(present) > 0 and bool(present.isin(BOOL_TEXT).all())


def _numeric(
    text: pd.Series, col: str, decimal: str = ".", thousands: str | None = None
) -> np.ndarray:
    """Column ``col`` as float64; missing cells (``NA``, empty, ...) are NaN.

    ``thousands`` (a separator such as ``,`` in ``1,234.5``) is removed first, then
    ``decimal`` read as the decimal mark.
    """
    import numpy as np
    import pandas as pd

    missing = _missing(text)
    stripped = text.str.strip().where(~missing)
    if thousands:
        stripped = stripped.str.replace(thousands, "", regex=False)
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
        elif not thousands and re.fullmatch(r"[-+]?\d{1,3}([,. '_]\d{3})+(\.\d*)?", value.strip()):
            hint = " (a thousands separator? pass --thousands with it)"
        raise ValueError(f"column {col!r} has a non-numeric value {value!r} at row {i}{hint}")
    return values
