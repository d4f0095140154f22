"""sph3learn benchmark harness.

Usage::

    python benchmarks/run.py            # full suite + target ratios (long)
    python benchmarks/run.py --quick    # < 2 min; also rewrites benchmarks/latest_quick.md
    python benchmarks/run.py --targets  # only the target ratios, (a)-(d)
    python benchmarks/run.py --cost     # only group (d), the cost of the automatic choice
                                        # (about 8 min); writes cost_targets.md/.json
    python benchmarks/run.py --matrix   # every problem at n = 1e2 and 1e4 (7 min);
                                        # also rewrites benchmarks/latest_matrix.md
    python benchmarks/run.py --out DIR  # results directory (default benchmarks/results/)

Writes ``results.csv``/``results.json``, ``pareto_n*.png``, ``time_vs_n.png``,
``summary.md`` (and ``targets.json`` for target runs) into the output directory.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import report  # noqa: E402
from evaluate import Scheduler, methods_of  # noqa: E402
from peers import NOTES, UNAVAILABLE, Method, methods_for  # noqa: E402
from problems import Data, Problem, make_data, suite  # noqa: E402

SETTINGS: dict[str, dict[str, float]] = {
    # cap: skip a case predicted above (s); sub_above: subprocess above (s); repeats and their
    # time budget (s); budget: no new case after (s); slow_budget: total for subprocess cases (s);
    # fast_limit: cases predicted above (s) wait until every faster case has run
    "quick": dict(
        cap=20.0,
        sub_above=5.0,
        repeats=3,
        repeat_budget=0.1,
        budget=75.0,
        slow_budget=60.0,
        fast_limit=1.0,
    ),
    "full": dict(
        cap=60.0,
        sub_above=10.0,
        repeats=7,
        repeat_budget=2.0,
        budget=1e9,
        slow_budget=1e9,
        fast_limit=5.0,
    ),
}
SETTINGS["matrix"] = SETTINGS["full"]
MATRIX_N = 1000
"""Cases up to this n run first, in order; larger ones are scheduled cheapest first."""
QUICK_EXACT_ONLY = ("sph trapezoid", "sph simpson", "sph cspm")
"""Families run on exact data only in quick mode (their fit repeats the automatic h search)."""


def quick_keeps(p: Problem, m: Method) -> bool:
    """The quick mode's pruning of the method list (keeps it under 2 minutes)."""
    if p.noise > 0 and m.family in QUICK_EXACT_ONLY:
        return False
    if m.family == "sph corrected fixed" and float(m.params["h"]) * p.n > 500:  # type: ignore[arg-type]
        return False  # windows of more than 1000 particles
    if m.family == "findiff nonuniform" and p.layout == "grid":
        return False
    return not (m.family == "derivative" and p.n > 10_000)


def run_suite(mode: str, out: Path) -> list[report.Row]:
    """Run every (problem, method) case of ``mode``; write tables and figures."""
    cfg = SETTINGS[mode]
    t_start = time.perf_counter()
    sched = Scheduler(
        cfg["cap"],
        cfg["sub_above"],
        int(cfg["repeats"]),
        cfg["repeat_budget"],
        deadline=t_start + cfg["budget"],
        slow_budget=cfg["slow_budget"],
        fast_limit=cfg["fast_limit"],
    )
    rows: list[report.Row] = []
    deferred: list[tuple[int, Problem, Method]] = []
    for p in suite(mode):
        data = make_data(p) if p.n < 1_000_000 else None
        methods = (
            methods_of(p, data)
            if data
            else methods_for(p.n, p.layout, p.noise, p.sigma, 1.0 / (p.n - 1))
        )
        if mode == "quick":
            methods = [m for m in methods if quick_keeps(p, m)]
        t0 = time.perf_counter()
        memory = p.func == "sin" and p.noise == 0 and p.n >= 10_000
        for m in methods:
            row = sched.run(p, data, m, memory=memory, defer=p.n > MATRIX_N)
            if row["status"] == "deferred":
                deferred.append((len(rows), p, m))
            row.update(
                problem=p.key,
                func=p.func,
                noise=p.noise,
                layout=p.layout,
                n=p.n,
                method=m.name,
                family=m.family,
                sph=m.sph,
            )
            rows.append(row)
        done = [r for r in rows if r["n"] == p.n and r["problem"] == p.key]
        skipped = sum(r["status"] != "ok" for r in done)
        print(
            f"[{time.perf_counter() - t_start:6.1f} s] {p.key:28s} n={p.n:<8d} "
            f"{len(done) - skipped} ran, {skipped} skipped/failed "
            f"({time.perf_counter() - t0:.1f} s)",
            flush=True,
        )
    print(f"{len(deferred)} slow cases (subprocess with a time limit where slow):", flush=True)
    cache: dict[Problem, Data] = {}
    # cheapest first (cases deferred behind a smaller deferred case: last, by n)
    order = sorted(deferred, key=lambda c: rows[c[0]].get("pred") or 1e9 + c[1].n)
    for i, p, m in order:
        data = cache.setdefault(p, make_data(p)) if p.n < 1_000_000 else None
        row = sched.run(p, data, m, memory=p.func == "sin" and p.noise == 0 and p.n >= 10_000)
        rows[i].update(row)
        where = f"{row.get('time', float('nan')):.1f} s" if row["status"] == "ok" else row["note"]
        print(f"  {p.key:28s} n={p.n:<8d} {m.name:32s} {row['status']}: {where}", flush=True)
    report.write_tables(rows, out)
    for n in sorted({p.n for p in suite(mode)}):
        if len(report.by_problem(rows, n)) >= 8:
            report.plot_pareto(rows, n, out / f"pareto_n{n}.png")
    report.plot_time_vs_n(rows, out / "time_vs_n.png")
    return rows


def notes_text() -> str:
    """Peer availability and method notes, as markdown bullets."""
    lines = [f"- {k}: {v}" for k, v in NOTES.items()]
    lines += [f"- {k}: skipped ({v})" for k, v in UNAVAILABLE.items()]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point."""
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="reduced suite, < 2 minutes")
    ap.add_argument("--targets", action="store_true", help="only the target ratios")
    ap.add_argument("--cost", action="store_true", help="only target group (d), the cost of auto")
    ap.add_argument("--matrix", action="store_true", help="every problem at n = 1e2, 1e4")
    ap.add_argument("--out", type=Path, default=HERE / "results", help="output directory")
    args = ap.parse_args(argv)
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    if args.cost:
        from cost_targets import cost_markdown, run_cost_targets

        t0 = time.perf_counter()
        res = run_cost_targets()
        (out / "cost_targets.json").write_text(json.dumps(res, indent=1, default=str))
        md = cost_markdown(res)
        md += (
            f"\nRun {time.strftime('%Y-%m-%d %H:%M')}, {time.perf_counter() - t0:.0f} s "
            "(`python benchmarks/run.py --cost`).\n"
        )
        (out / "cost_targets.md").write_text(md)
        print(md)
        return 0
    if args.matrix:
        t0 = time.perf_counter()
        rows = run_suite("matrix", out)
        parts = [
            report.summary_markdown(rows, n, f"sph3learn benchmark (matrix, n = {n})")
            for n in (100, 10_000)
        ]
        md = "\n".join(parts) + "\nNotes:\n\n" + notes_text()
        seconds = time.perf_counter() - t0
        md += f"\nRun time {seconds:.0f} s (`python benchmarks/run.py --matrix`).\n"
        (out / "summary.md").write_text(md)
        (HERE / "latest_matrix.md").write_text(md)
        print(md)
        return 0
    if not args.targets:
        mode = "quick" if args.quick else "full"
        t0 = time.perf_counter()
        rows = run_suite(mode, out)
        n_ref = 1000
        md = report.summary_markdown(rows, n_ref, f"sph3learn benchmark ({mode})")
        md += "\nNotes:\n\n" + notes_text()
        md += f"\nRun time {time.perf_counter() - t0:.0f} s (`python benchmarks/run.py"
        md += " --quick`).\n" if args.quick else "`).\n"
        (out / "summary.md").write_text(md)
        if args.quick:
            (HERE / "latest_quick.md").write_text(md)
        print(md)
    if args.targets or not args.quick:
        from targets import run_targets, targets_markdown

        res = run_targets()
        (out / "targets.json").write_text(json.dumps(res, indent=1, default=str))
        (out / "targets.md").write_text(targets_markdown(res))
        print(targets_markdown(res))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
