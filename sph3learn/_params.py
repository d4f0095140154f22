"""The estimator's parameters, declared once for every face.

:data:`PARAMETERS` lists each parameter of
:class:`~sph3learn.ThirdDerivativeEstimator` with its default, its check and a
one-line help text.  The estimator validates ``get_params()`` with
:func:`check_params` at ``fit``; the transformer, the pandas face and the CLI
take the same names, the same defaults and the same checks from here (the CLI
builds its options from :data:`PARAMETERS` and parses text with
:meth:`Param.parse`).  Importing this module costs no scikit-learn or pandas
import, so the CLI answers ``--help`` at once.
"""

from __future__ import annotations

import math
import numbers
import re
import sys
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

SCHEMES = ("corrected", "trapezoid", "simpson", "cspm")
WINDOWS = ("triweight", "biweight", "epanechnikov", "uniform", "cubic_spline", "gaussian")
"""The corrected fit's window weights, the keys of :data:`sph3learn.kernels.WINDOWS`."""
BOUNDARIES = ("raise", "corrected")
DERIVATIVE_KERNELS = ("corrected", "cubic_spline", "gaussian", "delta")
NAN_POLICIES = ("raise", "omit")
ADAPT = ("local", "global")
OUTLIERS = ("clip", "keep")
MIN_DEGREE, MAX_DEGREE = 3, 15


def _is_real(value: Any) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


def _is_int(value: Any) -> bool:
    return isinstance(value, numbers.Integral) and not isinstance(value, bool)


def check_choice(value: Any, name: str, choices: tuple[str, ...]) -> str:
    """``value`` if it is one of ``choices``, else a ``ValueError`` that lists them."""
    if not isinstance(value, str) or value not in choices:
        raise ValueError(f"unknown {name} {value!r}; choose one of {', '.join(choices)}")
    return value


SPAN_UNITS: dict[str, tuple[str, int]] = {
    **dict.fromkeys(("ns", "nanosecond", "nanoseconds"), ("ns", 1)),
    **dict.fromkeys(("us", "µs", "microsecond", "microseconds"), ("us", 1)),
    **dict.fromkeys(("ms", "millisecond", "milliseconds"), ("ms", 1)),
    **dict.fromkeys(("s", "sec", "secs", "second", "seconds"), ("s", 1)),
    **dict.fromkeys(("min", "mins", "minute", "minutes", "t"), ("m", 1)),
    **dict.fromkeys(("h", "hr", "hrs", "hour", "hours"), ("h", 1)),
    **dict.fromkeys(("d", "day", "days"), ("D", 1)),
    **dict.fromkeys(("w", "week", "weeks"), ("D", 7)),
}
"""Units of a time span's text (case-insensitive), as NumPy units and a multiple."""

_SPAN_PART = re.compile(r"\s*(\d+(?:\.\d*)?|\.\d+)(?:e([+-]?\d+))?\s*([a-zµ]+)", re.I)


def parse_time_span(text: str) -> Any:
    """A time span's text (``"300ms"``, ``"5 min"``, ``"1h30min"``, ``"2.5s"``) as
    ``numpy.timedelta64`` in ns, or ``None`` when ``text`` is not one.

    Examples
    --------
    >>> parse_time_span("1h30min"), parse_time_span("300ms"), parse_time_span("big")
    (np.timedelta64(5400000000000,'ns'), np.timedelta64(300000000,'ns'), None)
    """
    import numpy as np

    total, pos, body = 0.0, 0, text.strip()
    while pos < len(body):
        match = _SPAN_PART.match(body, pos)
        if match is None or match.group(3).lower() not in SPAN_UNITS:
            return None
        number = float(match.group(1)) * 10.0 ** int(match.group(2) or 0)
        unit, multiple = SPAN_UNITS[match.group(3).lower()]
        total += number * multiple * float(np.timedelta64(1, unit) / np.timedelta64(1, "ns"))
        pos = match.end()
    if pos == 0:
        return None
    return np.timedelta64(int(round(total)), "ns")


def _time_span(h: Any, name: str) -> Any:
    """``h`` as a positive ``numpy.timedelta64`` (ns), or ``None`` when it is not a time span.

    Numbers, and strings that cannot start a time span, are answered without
    importing NumPy.
    """
    if type(h).__name__ == "timedelta64":  # a NumPy integer, so test it first
        pass
    elif _is_real(h) or (isinstance(h, str) and not re.match(r"\s*(\d|\.\d)", h)):
        return None
    import datetime

    import numpy as np

    if isinstance(h, str):
        h = parse_time_span(h)
    elif isinstance(h, datetime.timedelta):  # pandas.Timedelta included
        h = np.timedelta64(h)
    if not isinstance(h, np.timedelta64):
        return None
    if np.isnat(h) or h <= np.timedelta64(0, "ns"):
        raise ValueError(f"{name} must be a positive time span, got {h!r}")
    return h.astype("timedelta64[ns]")


def check_h(h: Any, name: str = "h") -> Any:
    """``"auto"``, a positive finite number (a float), a positive time span, or a Plan.

    A time span (``pandas.Timedelta``, ``datetime.timedelta``,
    ``numpy.timedelta64`` or a string such as ``"300ms"``) is kept as a
    ``numpy.timedelta64`` and converted to the time coordinates' unit at fit.
    """
    if isinstance(h, str) and h == "auto":
        return "auto"
    plans = sys.modules.get("sph3learn.selection.plan")  # a Plan exists only once it is imported
    if plans is not None and isinstance(h, plans.Plan):  # an earlier h="auto" fit's choice
        return h
    span = _time_span(h, name)
    if span is not None:
        return span
    if isinstance(h, str) or not _is_real(h):
        raise ValueError(
            f"{name} must be a positive number or 'auto' (for time x also a time span such as "
            f"'300ms' or a pandas.Timedelta), got {h!r}"
        )
    value = float(h)
    if not math.isfinite(value) or value <= 0:
        raise ValueError(f"{name} must be a positive finite number, got {h!r}")
    return value


def check_degree(degree: Any, name: str = "degree") -> int | str:
    """``"auto"`` or an integer in ``[3, 15]``."""
    if isinstance(degree, str):
        if degree == "auto":
            return "auto"
        raise ValueError(f"{name} must be an integer or 'auto', got {degree!r}")
    if not _is_int(degree):
        raise ValueError(f"{name} must be an integer or 'auto', got {degree!r}")
    if not MIN_DEGREE <= int(degree) <= MAX_DEGREE:
        raise ValueError(
            f"{name} must be between {MIN_DEGREE} and {MAX_DEGREE} for a third derivative, "
            f"got {degree}"
        )
    return int(degree)


def check_rtol(rtol: Any, name: str = "rtol") -> float:
    """A finite number ``>= 0``."""
    if not _is_real(rtol):
        raise TypeError(f"{name} must be a number, got {type(rtol).__name__} {rtol!r}")
    value = float(rtol)
    if not math.isfinite(value) or value < 0:
        raise ValueError(f"{name} must be a finite number >= 0, got {rtol!r}")
    return value


def check_derivative(derivative: Any, name: str = "derivative") -> tuple[int, ...] | None:
    """``None`` or a tuple of non-negative integers (its length and sum are checked at fit)."""
    if derivative is None:
        return None
    try:
        items = tuple(derivative)
    except TypeError:
        raise ValueError(
            f"{name} must be None or a tuple of integers such as (2, 1), got {derivative!r}"
        ) from None
    if not items or not all(_is_int(a) and a >= 0 for a in items):
        raise ValueError(
            f"{name} must be a tuple of non-negative integers summing to 3 (a third "
            f"partial), got {derivative!r}"
        )
    return tuple(int(a) for a in items)


def check_n_jobs(n_jobs: Any, name: str = "n_jobs") -> int | None:
    """``None`` or a non-zero integer (scikit-learn's convention: ``-1`` is all cores)."""
    if n_jobs is None:
        return None
    if not _is_int(n_jobs) or n_jobs == 0:
        raise ValueError(f"{name} must be None or a non-zero integer, got {n_jobs!r}")
    return int(n_jobs)


def check_unit(unit: Any, name: str = "unit") -> str | None:
    """``None`` (seconds) or a pandas timedelta unit such as ``"ms"``, ``"min"``, ``"D"``."""
    if unit is None:
        return None
    from ._units import time_step

    time_step(unit, name)  # a clear ValueError for an unknown unit
    return str(unit)


def _parse_auto_float(text: str) -> Any:
    return "auto" if text == "auto" else float(text)


def _parse_h(text: str) -> Any:
    """``auto``, a number, or a time span's text (``300ms``, ``5min``), read by :func:`check_h`."""
    try:
        return _parse_auto_float(text)
    except ValueError:
        return text


def _parse_auto_int(text: str) -> Any:
    return "auto" if text == "auto" else int(text)


def _parse_tuple(text: str) -> Any:
    if text.lower() == "none":
        return None
    return tuple(int(part) for part in text.split(","))


def _parse_jobs(text: str) -> Any:
    return None if text.lower() == "none" else int(text)


@dataclass(frozen=True)
class Param:
    """One parameter: its default, its check, how to read it from text, and its help."""

    name: str
    default: Any
    check: Callable[[Any, str], Any]
    help: str
    parse: Callable[[str], Any] = str
    choices: tuple[str, ...] | None = None

    def validate(self, value: Any) -> Any:
        """The checked (normalised) value, or ``ValueError``/``TypeError`` naming it."""
        return self.check(value, self.name)

    def from_text(self, text: str) -> Any:
        """Parse command-line text, then validate it."""
        try:
            value = self.parse(text)
        except ValueError:
            raise ValueError(f"{self.name}: cannot read {text!r}") from None
        return self.validate(value)


def choice_param(name: str, default: str, choices: tuple[str, ...], help: str) -> Param:
    """A parameter that takes one of ``choices``, checked by :func:`check_choice`."""
    return Param(
        name, default, lambda value, label: check_choice(value, label, choices), help,
        choices=choices,
    )  # fmt: skip


PARAMETERS: dict[str, Param] = {
    p.name: p
    for p in (
        choice_param(
            "scheme", "corrected", SCHEMES,
            "corrected (default), trapezoid (eq. 12), simpson (eq. 13) or cspm (eq. 15)",
        ),
        Param(
            "h", "auto", check_h,
            "smoothing length, 'auto', or a time span such as 300ms (time x)", _parse_h,
        ),
        Param("degree", "auto", check_degree, "local degree 3-15, or 'auto'", _parse_auto_int),
        choice_param("window", "triweight", WINDOWS, "window of the corrected fit"),
        choice_param(
            "boundary", "raise", BOUNDARIES,
            "gridded schemes: raise where a stencil leaves the data, or use the corrected fit",
        ),
        choice_param(
            "derivative_kernel", "corrected", DERIVATIVE_KERNELS,
            "cspm: how f' and f'' are estimated when not supplied",
        ),
        choice_param("nan_policy", "raise", NAN_POLICIES, "raise on NaN samples, or omit them"),
        Param("rtol", 1e-8, check_rtol, "accuracy goal of h='auto' on exact data", float),
        choice_param(
            "adapt", "local", ADAPT,
            "h='auto' on noisy 1-D data: h(x) and degree per column (local) or one (global)",
        ),
        choice_param(
            "outliers", "clip", OUTLIERS,
            "h='auto' on noisy 1-D data: clip gross outliers before the choice, or keep them",
        ),
        Param(
            "derivative", None, check_derivative,
            "N-D: the third partial, e.g. 2,1 for d3f/dx0^2dx1", _parse_tuple,
        ),
        Param("n_jobs", None, check_n_jobs, "threads for predictions (-1: all cores)", _parse_jobs),
        Param(
            "unit", None, check_unit,
            "time x (datetimes, timedeltas, periods): elapsed time in this unit (default s)",
        ),
    )
}  # fmt: skip
"""Every parameter of ``ThirdDerivativeEstimator``, in signature order."""


def defaults() -> dict[str, Any]:
    """``{name: default}`` for every parameter."""
    return {name: p.default for name, p in PARAMETERS.items()}


def check_params(
    params: Mapping[str, Any], where: str = "ThirdDerivativeEstimator"
) -> dict[str, Any]:
    """Validate estimator parameters; return them normalised, defaults filled in.

    Unknown names are a ``TypeError`` that names them (as a bad keyword
    argument would be).

    Examples
    --------
    >>> check_params({"h": 1, "degree": 6})["h"]
    1.0
    >>> check_params({"rtol": -1})
    Traceback (most recent call last):
    ...
    ValueError: rtol must be a finite number >= 0, got -1
    """
    unknown = sorted(set(params) - set(PARAMETERS))
    if unknown:
        raise TypeError(
            f"{where}() got an unexpected keyword argument {unknown[0]!r}; "
            f"valid ones are {', '.join(PARAMETERS)}"
        )
    out = defaults()
    for name, value in params.items():
        out[name] = PARAMETERS[name].validate(value)
    return out
