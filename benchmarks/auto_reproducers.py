"""Scoreboard of issue 13's reproducers: the automatic choice against the best fixed setting.

Usage::

    python benchmarks/auto_reproducers.py [--only NAME ...] [--fast]

For every case of ``tests/auto_cases.py`` (``--only`` takes case names or
prefixes, e.g. ``student_t2``) it reports:

- the relative error ``mean |err| / mean |truth|`` over the case's score mask of
  the default ``ThirdDerivativeEstimator()`` (``predict`` at the scored x; with
  ``k`` columns, the median over columns of the per-column error), with the
  ``h_`` and ``degree_`` it chose (a non-scalar ``h_`` is shown as ``min..max``);
- the best fixed setting in hindsight over a grid: ``h`` geometric from 4 median
  spacings of the distinct x to half the span (12 values, 6 with ``--fast``),
  degree 4, 6, 8, 10; one setting for all columns.  It is evaluated with the
  engine's 1-D fit :func:`sph3learn.local.window1d.corrected_1d` (triweight) on
  the sorted, duplicate-merged particles (replicates averaged, with counts), as
  the estimator merges them;
- the ratio auto / best;
- the fit + predict time of the automatic choice and of a fixed fit at the
  setting it chose (``h=float(median(h_))``, ``degree=degree_``; best of 3), and
  their ratio;
- the warnings raised by the automatic fit and predict (categories, first message).

The table is printed and written to ``benchmarks/results/auto_reproducers.md``.
"""

from __future__ import annotations

import argparse
import platform
import subprocess
import sys
import time
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))

from auto_cases import CASES, Case  # noqa: E402

from sph3learn import ThirdDerivativeEstimator  # noqa: E402
from sph3learn.local.estimate import FitSettings  # noqa: E402
from sph3learn.local.window1d import corrected_1d  # noqa: E402

OUT = ROOT / "benchmarks" / "results" / "auto_reproducers.md"
DEGREES = (4, 6, 8, 10)
H_VALUES, H_VALUES_FAST = 12, 6
FIXED_REPEATS = 3


@dataclass
class Row:
    """One line of the scoreboard."""

    name: str
    n: int
    k: int
    auto_err: float = np.nan
    h_auto: str = "-"
    deg_auto: str = "-"
    best_err: float = np.nan
    best_h: float = np.nan
    best_deg: int = 0
    t_auto: float = np.nan
    t_fixed: float = np.nan
    warned: str = ""
    error: str = ""

    @property
    def ratio(self) -> float:
        return self.auto_err / self.best_err if self.best_err > 0 else np.nan


def rel_error(estimate: np.ndarray, truth: np.ndarray) -> float:
    """Median over columns of ``mean |err| / mean |truth|`` (``inf`` if not all finite)."""
    est = np.asarray(estimate, dtype=np.float64).reshape(truth.shape)
    if not np.all(np.isfinite(est)):
        return float("inf")
    err = np.abs(est - truth).mean(axis=0) / np.abs(truth).mean(axis=0)
    return float(np.median(err))


def _columns(a: np.ndarray) -> np.ndarray:
    return a[:, None] if a.ndim == 1 else a


def merge(x: np.ndarray, f: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """Sorted distinct x, the mean ``f (m, k)`` at each, and the counts (``None`` if all 1)."""
    xs, inv, counts = np.unique(x, return_inverse=True, return_counts=True)
    f2 = _columns(f)
    fs = np.zeros((len(xs), f2.shape[1]))
    np.add.at(fs, inv.ravel(), f2)
    fs /= counts[:, None]
    return xs, fs, (counts.astype(np.float64) if np.any(counts > 1) else None)


def best_fixed(case: Case, n_h: int) -> tuple[float, float, int]:
    """Best ``(error, h, degree)`` over the grid, by the engine's 1-D fit."""
    xs, fs, counts = merge(case.x, case.f)
    xq = case.x[case.score_mask]
    truth = _columns(case.truth)[case.score_mask]
    spacing = float(np.median(np.diff(xs)))
    h_grid = np.geomspace(4.0 * spacing, 0.5 * float(xs[-1] - xs[0]), n_h)
    best = (float("inf"), float("nan"), 0)
    for degree in DEGREES:
        fit = FitSettings(degree, "triweight", None, counts)
        for h in h_grid:
            try:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    est = corrected_1d(xs, fs, xq, float(h), fit, need_norm=False)
            except (ValueError, np.linalg.LinAlgError):
                continue
            err = rel_error(est.values[:, 0, :], truth)
            if err < best[0]:
                best = (err, float(h), degree)
    return best


def _describe(values: np.ndarray, fmt: str) -> str:
    if values.size == 1:
        return format(float(values[0]), fmt)
    return f"{format(float(values.min()), fmt)}..{format(float(values.max()), fmt)}"


def _warnings_cell(caught: list[warnings.WarningMessage]) -> str:
    if not caught:
        return ""
    names = sorted({w.category.__name__ for w in caught})
    first = " ".join(str(caught[0].message).split())
    if len(first) > 90:
        first = first[:87] + "..."
    return f"{', '.join(names)}: {first}".replace("|", "/")


def run_case(case: Case, n_h: int) -> Row:
    """Score one case (errors of the estimator are reported in the row, not raised)."""
    k = 1 if case.f.ndim == 1 else case.f.shape[1]
    row = Row(case.name, len(case.x), k)
    xq = case.x[case.score_mask]
    truth = _columns(case.truth)[case.score_mask]
    try:
        row.best_err, row.best_h, row.best_deg = best_fixed(case, n_h)
    except Exception as exc:  # the package may be mid-edit
        row.error = f"grid: {type(exc).__name__}: {exc}"
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            t0 = time.perf_counter()
            est = ThirdDerivativeEstimator().fit(case.x, case.f)
            pred = est.predict(xq)
            row.t_auto = time.perf_counter() - t0
        row.warned = _warnings_cell(caught)
        row.auto_err = rel_error(pred, truth)
        h_ = np.atleast_1d(np.asarray(est.h_, dtype=np.float64)).ravel()
        row.h_auto = _describe(h_, ".3g")
        deg = est.degree_
        deg_ = np.atleast_1d(np.asarray(deg if deg is not None else -1)).ravel()
        row.deg_auto = _describe(deg_, "g")
        h_fixed, deg_fixed = float(np.median(h_)), int(round(float(np.median(deg_))))
        times = []
        for _ in range(FIXED_REPEATS):
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                t0 = time.perf_counter()
                ThirdDerivativeEstimator(h=h_fixed, degree=deg_fixed).fit(case.x, case.f).predict(
                    xq
                )
                times.append(time.perf_counter() - t0)
        row.t_fixed = min(times)
    except Exception as exc:  # the package may be mid-edit
        row.error = (row.error + "; " if row.error else "") + f"auto: {type(exc).__name__}: {exc}"
    return row


def _g(v: float, fmt: str = ".2g") -> str:
    return "-" if not np.isfinite(v) else format(v, fmt)


HEADER = (
    "| case | n | k | auto err | h_ | degree_ | best err | best h | best deg | auto/best "
    "| t auto [s] | t fixed [s] | t ratio | warnings |"
)


def table(rows: list[Row]) -> str:
    """The markdown table."""
    lines = [HEADER, "|" + "---|" * 14]
    for r in rows:
        t_ratio = r.t_auto / r.t_fixed if r.t_fixed > 0 else np.nan
        warn = r.warned if not r.error else f"**{r.error[:120]}** {r.warned}".strip()
        lines.append(
            f"| {r.name} | {r.n} | {r.k} | {_g(r.auto_err)} | {r.h_auto} | {r.deg_auto} "
            f"| {_g(r.best_err)} | {_g(r.best_h, '.3g')} | {r.best_deg or '-'} | {_g(r.ratio)} "
            f"| {_g(r.t_auto, '.3f')} | {_g(r.t_fixed, '.4f')} | {_g(t_ratio, '.0f')} "
            f"| {warn.replace('|', '/')} |"
        )
    return "\n".join(lines)


def _commit() -> str:
    try:
        out = subprocess.run(
            ["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"],
            capture_output=True,
            text=True,
            check=True,
        )
        dirty = subprocess.run(
            ["git", "-C", str(ROOT), "status", "--porcelain", "--", "sph3learn"],
            capture_output=True,
            text=True,
            check=True,
        )
        return out.stdout.strip() + (" (sph3learn/ modified)" if dirty.stdout.strip() else "")
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def select(only: list[str] | None) -> list[str]:
    """Case names matching ``only`` (exact names or prefixes), in :data:`CASES` order."""
    if not only:
        return list(CASES)
    names = [n for n in CASES if any(n == o or n.startswith(o) for o in only)]
    unknown = [o for o in only if not any(n == o or n.startswith(o) for n in CASES)]
    if unknown:
        raise SystemExit(f"unknown case(s) {unknown}; known: {', '.join(CASES)}")
    return names


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", nargs="+", metavar="NAME", help="case names or prefixes")
    parser.add_argument("--fast", action="store_true", help=f"{H_VALUES_FAST} h values, not 12")
    args = parser.parse_args(argv)
    n_h = H_VALUES_FAST if args.fast else H_VALUES
    start = time.perf_counter()
    rows = []
    for name in select(args.only):
        t0 = time.perf_counter()
        row = run_case(CASES[name](), n_h)
        rows.append(row)
        print(
            f"{name}: auto {_g(row.auto_err)} best {_g(row.best_err)} "
            f"({time.perf_counter() - t0:.1f} s){'  ' + row.error if row.error else ''}",
            file=sys.stderr,
            flush=True,
        )
    total = time.perf_counter() - start
    md = table(rows)
    head = (
        "# Issue 13 reproducers: automatic choice vs best fixed setting\n\n"
        f"Commit {_commit()}, Python {platform.python_version()}, numpy {np.__version__}; "
        f"grid {n_h} h x degrees {DEGREES}{' (--fast)' if args.fast else ''}; "
        f"total {total:.0f} s.  Errors are mean |err| / mean |truth| over the score mask "
        "(median over columns); best = best fixed (h, degree) in hindsight by corrected_1d.  "
        "Generated by `python benchmarks/auto_reproducers.py`.\n\n"
    )
    print(md)
    print(f"\ntotal runtime {total:.1f} s")
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(head + md + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
