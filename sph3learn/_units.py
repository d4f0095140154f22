"""Time units: the default unit of time coordinates and the length of one unit.

Shared by the parameter checks (:func:`sph3learn._params.check_unit`) and the
data checks (:mod:`sph3learn._validation`, which reads time coordinates as
elapsed time), below both so that neither imports the other to reach it.
Pandas is imported only when a unit is measured.
"""

from __future__ import annotations

import numpy as np

DEFAULT_TIME_UNIT = "s"
"""Time coordinates are elapsed time in seconds unless a ``unit`` is given."""


def time_step(unit: str | None, name: str = "unit") -> np.timedelta64:
    """One ``unit`` (a pandas timedelta unit: ``"ns"`` ... ``"s"``, ``"min"``, ``"h"``, ``"D"``).

    Parameters
    ----------
    unit : str or None
        A pandas timedelta unit; ``None`` is :data:`DEFAULT_TIME_UNIT`.
    name : str
        How ``unit`` is named in the message.

    Returns
    -------
    numpy.timedelta64
        The unit's length in ns.

    Raises
    ------
    ValueError
        For anything pandas does not read as a fixed-length unit.

    Examples
    --------
    >>> time_step("min")
    np.timedelta64(60000000000,'ns')
    """
    if unit is not None and not isinstance(unit, str):
        raise ValueError(f"{name} must be a time unit such as 's' or 'min', got {unit!r}")
    import pandas as pd  # only for time coordinates

    try:
        step = pd.Timedelta(1, unit=unit or DEFAULT_TIME_UNIT).to_timedelta64()
    except (ValueError, TypeError):
        raise ValueError(
            f"unknown {name} {unit!r}; use a pandas timedelta unit such as 'ms', 's', 'min', "
            "'h' or 'D' (months and years have no fixed length)"
        ) from None
    return step.astype("timedelta64[ns]")
