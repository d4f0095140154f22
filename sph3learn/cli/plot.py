"""The ``--plot`` figure: the signals and their third derivatives, with robust y-limits."""

from __future__ import annotations

import argparse
from typing import TYPE_CHECKING, Any

from .csvio import _reason

if TYPE_CHECKING:  # matplotlib and numpy are imported only when a plot is drawn
    import numpy as np

    from .coords import Coordinates


MIN_RELATIVE_SPAN = 1e-3
"""The y-range spans at least this share of the interior's magnitude, so that an
f''' constant up to rounding is drawn flat instead of zoomed into its rounding."""


def robust_limits(
    values: np.ndarray, trim: float = 0.05, q: tuple[float, float] = (1.0, 99.0), pad: float = 0.1
) -> tuple[float, float] | None:
    """y-limits that show the interior of ``values`` (rows in x order), or ``None``.

    The interior leaves out the first and last ``trim`` of the rows, where
    f''' estimates spike; the limits are its ``q`` percentiles widened by
    ``pad`` of their span, and at least :data:`MIN_RELATIVE_SPAN` of the
    interior's magnitude.  ``None`` when every finite value already fits a
    span that is not that floor (the axis may then scale itself).

    Examples
    --------
    >>> import numpy as np
    >>> v = np.r_[1e6, np.linspace(-1.0, 1.0, 98), -1e6]
    >>> lo, hi = robust_limits(v)
    >>> bool(-1.3 < lo < -1.0 and 1.0 < hi < 1.3)
    True
    >>> robust_limits(np.linspace(-1.0, 1.0, 100)) is None
    True
    >>> [round(b, 4) for b in robust_limits(6.0 + 1e-13 * np.sin(np.arange(100.0)))]
    [5.9964, 6.0036]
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
    floor = MIN_RELATIVE_SPAN * float(np.max(np.abs(interior)))
    forced = hi - lo < floor  # constant up to rounding: never zoom into the rounding
    if forced:
        lo, hi = (lo + hi - floor) / 2, (lo + hi + floor) / 2
    span = hi - lo if hi > lo else max(abs(hi), 1e-300)
    lo, hi = lo - pad * span, hi + pad * span
    if not forced and finite.min() >= lo and finite.max() <= hi:
        return None
    return lo, hi


def figure(
    coords: Coordinates,
    args: argparse.Namespace,
    Y: np.ndarray,
    ys: list[str],
    d3: np.ndarray,
    band: tuple[np.ndarray, np.ndarray] | None = None,
) -> Any:
    """The ``--plot`` figure: signals on top, f''' below, against x or the x dates.

    With ``band`` (``--std``: the bias-corrected interval's lower and upper
    bounds, each like ``d3``) each f''' is drawn inside its shaded interval.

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
        line = bottom.plot(x[order], d3[order, j], label=f"{col}'''")[0]
        if band is not None:
            bottom.fill_between(
                x[order], band[0][order, j], band[1][order, j], color=line.get_color(),
                alpha=0.25, linewidth=0, label=f"{args.level:.0%} interval",
            )  # fmt: skip
    top.set_ylabel("f")
    unit = f" [per {args.unit or 's'}\u00b3]" if coords.dates is not None else ""
    bottom.set_ylabel(f"f'''{unit}")
    bottom.set_xlabel(xlabel)
    limits = robust_limits(d3[order])
    if limits is not None:
        bottom.set_ylim(*limits)
        off = int(np.sum((d3 < limits[0]) | (d3 > limits[1])))
        if off:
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
    band: tuple[np.ndarray, np.ndarray] | None = None,
) -> None:
    try:
        import matplotlib.figure  # noqa: F401 - only to tell whether matplotlib is there
    except ImportError:
        raise ValueError(
            "--plot needs matplotlib; install it with: pip install 'sph3learn[plot]'"
        ) from None
    fig = figure(coords, args, Y, ys, d3, band)
    try:
        fig.savefig(path, dpi=120)
    except (OSError, ValueError) as exc:
        raise ValueError(f"cannot write plot {path!r}: {_reason(exc)}") from None
