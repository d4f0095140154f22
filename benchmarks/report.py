"""Results output: CSV/JSON, Pareto fronts, PNG figures and the markdown summary."""

from __future__ import annotations

import csv
import json
import math
from collections import defaultdict
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

Row = dict[str, Any]
COLUMNS = (
    "problem func noise layout n method family sph status note where time runs err_interior "
    "err_all coverage mem_bytes mem_before_bytes mem_kind"
).split()
MAIN_METHODS = (
    "sph corrected auto",
    "sph corrected h=10dx p=6",
    "sph trapezoid+corrected ends",
    "findiff acc=4",
    "findiff nonuniform acc=4",
    "make_interp_spline k=5",
    "np.gradient x3",
)


def ok(rows: list[Row]) -> list[Row]:
    """Rows that ran and produced a finite interior error."""
    return [
        r for r in rows if r["status"] == "ok" and math.isfinite(r.get("err_interior", math.nan))
    ]


def write_tables(rows: list[Row], out: Path) -> None:
    """``results.csv`` and ``results.json`` in ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    with open(out / "results.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, COLUMNS, extrasaction="ignore")
        w.writeheader()
        w.writerows(rows)
    (out / "results.json").write_text(json.dumps(rows, indent=1, default=str))


def pareto(rows: list[Row]) -> set[int]:
    """Indices of rows not dominated in (time, interior error)."""
    front: set[int] = set()
    for i, a in enumerate(rows):
        if not any(
            b["time"] <= a["time"]
            and b["err_interior"] <= a["err_interior"]
            and (b["time"] < a["time"] or b["err_interior"] < a["err_interior"])
            for b in rows
        ):
            front.add(i)
    return front


def by_problem(rows: list[Row], n: int) -> dict[str, list[Row]]:
    """OK rows at size ``n`` grouped by problem key."""
    groups: dict[str, list[Row]] = defaultdict(list)
    for r in ok(rows):
        if r["n"] == n:
            groups[r["problem"]].append(r)
    return dict(sorted(groups.items()))


def plot_pareto(rows: list[Row], n: int, path: Path) -> None:
    """Time vs interior error, one panel per problem; Pareto points ringed."""
    groups = by_problem(rows, n)
    if not groups:
        return
    cols = 6
    nrow = math.ceil(len(groups) / cols)
    fig, axes = plt.subplots(nrow, cols, figsize=(4 * cols, 3.4 * nrow), squeeze=False)
    colours = {"sph": "tab:red", "findiff": "tab:blue", "savgol": "tab:green"}
    for ax, (key, grp) in zip(axes.flat, groups.items()):
        front = pareto(grp)
        for i, r in enumerate(grp):
            fam = r["family"]
            c = next((v for k, v in colours.items() if fam.startswith(k)), "tab:gray")
            ax.scatter(r["time"], max(r["err_interior"], 1e-16), s=12, color=c, alpha=0.7)
            if i in front:
                ax.scatter(
                    r["time"],
                    max(r["err_interior"], 1e-16),
                    s=60,
                    facecolors="none",
                    edgecolors="k",
                )
                ax.annotate(r["method"], (r["time"], max(r["err_interior"], 1e-16)), fontsize=5)
        ax.set(xscale="log", yscale="log", title=key, xlabel="time [s]", ylabel="rel. MAE")
        ax.title.set_fontsize(8)
    for ax in list(axes.flat)[len(groups) :]:
        ax.axis("off")
    fig.suptitle(
        f"n = {n}: red sph3learn, blue findiff, green savgol, grey others; ringed = Pareto"
    )
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def plot_time_vs_n(rows: list[Row], path: Path) -> None:
    """Time vs n of the main methods on ``sin``, one panel per layout x noise."""
    sel = [r for r in ok(rows) if r["func"] == "sin" and r["method"] in MAIN_METHODS]
    panels = sorted({(r["layout"], r["noise"]) for r in sel})
    if not panels:
        return
    fig, axes = plt.subplots(1, len(panels), figsize=(4.5 * len(panels), 3.8), squeeze=False)
    for ax, (layout, noise) in zip(axes.flat, panels):
        for j, m in enumerate(MAIN_METHODS):
            pts = sorted(
                (r["n"], r["time"])
                for r in sel
                if r["method"] == m and r["layout"] == layout and r["noise"] == noise
            )
            if pts:
                ax.plot(*zip(*pts), marker="o", label=m, color=f"C{j}")
        ax.set(
            xscale="log",
            yscale="log",
            xlabel="n",
            ylabel="fit+predict time [s]",
            title=f"sin, {layout}, noise={noise:g}",
        )
    axes.flat[0].legend(fontsize=6)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def best(rows: list[Row]) -> Row | None:
    """The row with the smallest interior error."""
    return min(rows, key=lambda r: r["err_interior"], default=None)


def dominating(grp: list[Row]) -> tuple[Row | None, list[Row]]:
    """sph3learn's most accurate row, and peers both faster and more accurate."""
    b = best([r for r in grp if r["sph"]])
    if b is None:
        return None, []
    dom = [
        r
        for r in grp
        if not r["sph"] and r["time"] < b["time"] and r["err_interior"] < b["err_interior"]
    ]
    return b, sorted(dom, key=lambda r: r["err_interior"])


def _cell(r: Row | None) -> str:
    return "-" if r is None else f"{r['err_interior']:.1e} / {r['time'] * 1e3:.3g} ms"


def summary_markdown(rows: list[Row], n: int, title: str) -> str:
    """Markdown tables: per-problem comparison at ``n`` and the sin scaling."""
    lines = [
        f"# {title}",
        "",
        f"Relative MAE of f''' on interior points / fit+predict time, "
        f"n = {n}. 'best' = lowest interior error among the settings tried (chosen "
        "in hindsight, i.e. with the true f''' known).",
        "",
        "| problem | sph auto | best sph (setting) | best peer (method) | faster & more "
        "accurate peer |",
        "|---|---|---|---|---|",
    ]
    for key, grp in by_problem(rows, n).items():
        auto = next((r for r in grp if r["method"] == "sph corrected auto"), None)
        bs, dom = dominating(grp)
        bp = best([r for r in grp if not r["sph"]])
        name = lambda r: "" if r is None else f" ({r['method']})"  # noqa: E731
        d = f"{_cell(dom[0])}{name(dom[0])}" if dom else "none"
        lines.append(
            f"| {key} | {_cell(auto)} | {_cell(bs)}{name(bs)} | {_cell(bp)}{name(bp)} | {d} |"
        )
    sizes = sorted({r["n"] for r in rows if r["func"] == "sin"})
    lines += ["", "Time (error) vs n, sin, exact data ('skip'/'timeout' see results.csv):", ""]
    lines += ["| method | layout | " + " | ".join(f"n={s:.0e}" for s in sizes) + " |"]
    lines += ["|---|---|" + "---|" * len(sizes)]
    for m in MAIN_METHODS:
        for layout in ("grid", "random"):
            cells = []
            for s in sizes:
                r = next(
                    (
                        r
                        for r in rows
                        if r["method"] == m
                        and r["func"] == "sin"
                        and r["noise"] == 0
                        and r["layout"] == layout
                        and r["n"] == s
                    ),
                    None,
                )
                if r is None:
                    cells.append("")
                elif r["status"] == "ok":
                    cells.append(f"{r['time']:.2g} s ({r['err_interior']:.0e})")
                else:
                    cells.append(r["status"])
            if any(cells):
                lines.append(f"| {m} | {layout} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"
