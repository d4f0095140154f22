"""Benchmark of the automatic choice of ``h`` and degree (issue 26).

Usage::

    python benchmarks/auto_choice.py --quick      # about 3-5 min on 2 cores
    python benchmarks/auto_choice.py --full       # seeds 0-2, n up to 1e5 (hours)
    python benchmarks/auto_choice.py --quick --only ks   # cases whose name holds "ks"

Writes ``benchmarks/results/auto_choice.md`` and ``.json``.  Per case (records of
:mod:`choice_cases`), errors are mean |error| over the interior (x within 10%-90%
of the span) and over the ends, divided by the mean |f'''| of the truth over the
interior.  Methods (:mod:`choice_peers`): the defaults; the best fixed
``(h, degree)`` in hindsight (12 h from 4 spacings to span/4 x degrees 4-10),
chosen separately for the interior and for the ends; nprobust at 60 points only
(36 interior, 12 per end; the defaults are scored there too for the comparison);
the quintic P-spline with GCV; Savitzky-Golay with (window, order) tuned in
hindsight per region, on grids only (skipped on i.i.d. layouts).  Above
n = 5000 every method is scored at about 4100 samples (a fixed fit of the ladder
predicts there only).  Ratios to the best setting floor both errors at 1e-8
(the defaults' ``rtol``), so rounding-level differences do not count.  Cases run
in parallel processes (``--jobs``, default 2), so times include the other
worker's load; the defaults/fixed ratio is measured within one process.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import subprocess  # noqa: E402
import time  # noqa: E402
from concurrent.futures import ProcessPoolExecutor  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any  # noqa: E402

import choice_cases as cases  # noqa: E402
import choice_peers as peers  # noqa: E402
import numpy as np  # noqa: E402

HERE = Path(__file__).resolve().parent
FLOOR = 1e-8
SCORE_MAX = 5000
NP_MAX_N = 10_000
Spec = tuple[str, dict]
Result = dict[str, Any]


def _sm(kind: str, n: int = 1000, layout: str = "grid", level: float = 0.0, **kw: Any) -> Spec:
    return ("smooth", {"kind": kind, "n": n, "layout": layout, "level": level, **kw})


def quick_specs() -> list[Spec]:
    """The ``--quick`` cases: n = 1e3 plus a few 300 / 3000, seed 0.

    Returns
    -------
    list of spec
    """
    s = [_sm(k, level=e) for k in cases.SMOOTH for e in (0, 1e-6, 1e-4, 1e-3, 1e-2)]
    s += [_sm(k, layout="iid", level=e) for k in cases.SMOOTH for e in (0, 1e-3)]
    s += [
        _sm(k, layout=g, level=1e-3, tails="t3")
        for k, g in (("sinpoly", "grid"), ("runge", "grid"), ("sinpoly", "iid"))
    ]
    s += [_sm("sinpoly", n, level=e) for n in (300, 3000) for e in (0, 1e-3)]
    s += [_sm("runge", 3000, "iid", 1e-3)] + [("oscillation", {"level": e}) for e in (0, 1e-3)]
    s += [("kuramoto", {"modes": m, "level": e}) for m, e in ((128, 0), (256, 0), (128, 1e-3))]
    return s + [("pulses", {"level": e}) for e in (0, 1e-3)] + [("sunspots", {})]


def full_specs() -> list[Spec]:
    """The ``--full`` cases: seeds 0-2, n = 300 .. 1e4 (1e5 seed 0); 1e6 for the time only.

    Returns
    -------
    list of spec
    """
    s: list[Spec] = []
    for seed in range(3):
        for k in cases.SMOOTH:
            for g in ("grid", "iid"):
                s += [
                    _sm(k, n, g, e, seed=seed)
                    for n in (300, 1000, 10_000)
                    for e in (0, 1e-6, 1e-4, 1e-3, 1e-2)
                ]
                s.append(_sm(k, 1000, g, 1e-3, tails="t3", seed=seed))
        for g in ("grid", "iid"):
            s += [
                (name, {"layout": g, "level": e, "seed": seed})
                for name in ("oscillation", "pulses")
                for e in (0, 1e-3)
            ]
        s += [
            ("kuramoto", {"modes": m, "level": e, "seed": seed})
            for m in (128, 256)
            for e in (0, 1e-3)
        ]
    s += [
        _sm(k, 100_000, g, e)
        for k in ("sinpoly", "runge")
        for g in ("grid", "iid")
        for e in (0, 1e-3)
    ]
    s += [
        _sm("sinpoly", 1_000_000, g, e, timing_only=True)
        for g in ("grid", "iid")
        for e in (0, 1e-3)
    ]
    return s + [("sunspots", {})]


def _err(d3: np.ndarray, truth: np.ndarray, mask: np.ndarray, scale: float) -> float:
    return float(np.mean(np.abs(d3[mask] - truth[mask])) / scale) if mask.any() else np.nan


def _ratio(a: float, b: float) -> float:
    return float(max(a, FLOOR) / max(b, FLOOR))


def _rms(v: np.ndarray) -> float:
    return float(np.sqrt(np.mean(v**2)))


def _np_positions(case: cases.Case, idx: np.ndarray) -> np.ndarray:
    """Positions (into ``idx``) of nprobust's 60 points: 36 interior, 12 per end, extremes in."""
    mid, x = case.x[0] + 0.5 * (case.x[-1] - case.x[0]), case.x[idx]
    parts = []
    for mask, k in (
        (case.interior[idx], 36),
        (case.ends[idx] & (x < mid), 12),
        (case.ends[idx] & (x > mid), 12),
    ):
        where = np.flatnonzero(mask)
        parts.append(where[np.round(np.linspace(0, len(where) - 1, k)).astype(int)])
    return np.unique(np.concatenate(parts))


def _defaults_record(run: peers.DefaultsRun) -> Result:
    keys = (
        "seconds",
        "fixed_seconds",
        "fixed_extrapolated",
        "h",
        "degree",
        "noise_std",
        "end_zone",
        "warnings",
    )
    return {"time_ratio": run.seconds / run.fixed_seconds, **{k: getattr(run, k) for k in keys}}


def _ladders(case: cases.Case, idx: np.ndarray, truth: np.ndarray, scale: float) -> tuple:
    """Best settings in hindsight per region: ``(predictions, settings, full grid of errors)``."""
    x, f, inner, outer = case.x, case.f, case.interior[idx], case.ends[idx]
    ladders = {"sph": peers.sph_ladder(x, f, x[idx])}
    if case.layout == "grid":  # savgol needs a uniform grid: skipped on i.i.d. layouts
        ladders["savgol"] = ((k, d[idx]) for k, d in peers.savgol_ladder(x, f))
    preds, settings, grid = {}, {}, {}
    for name, ladder in ladders.items():
        rows = [
            (k, d, _err(d, truth, inner, scale), _err(d, truth, outer, scale)) for k, d in ladder
        ]
        grid[name] = [[*k, ei, ee] for k, _, ei, ee in rows]
        for region, col in (("interior", 2), ("ends", 3)):
            (a, b), d = min(rows, key=lambda r, c=col: np.inf if np.isnan(r[c]) else r[c])[:2]
            preds[f"{name} best {region}"] = d
            settings[f"{name} best {region}"] = (
                f"h={a:.3g}, p={b}" if name == "sph" else f"window={a}, order={b}"
            )
    return preds, settings, grid


def run_case(spec: Spec) -> Result:
    """Every method on one case, scored per region.

    Parameters
    ----------
    spec : tuple of (str, dict)
        A case spec for :func:`choice_cases.build`; ``timing_only`` in its
        keyword arguments times the defaults alone.

    Returns
    -------
    dict
        JSON-ready record of the case.
    """
    start = time.perf_counter()
    kwargs = dict(spec[1])
    timing_only = bool(kwargs.pop("timing_only", False))
    case = cases.build((spec[0], kwargs))
    x, f, n = case.x, case.f, len(case.x)
    record: Result = {
        "name": case.name,
        "family": case.family,
        "layout": case.layout,
        "n": n,
        "sigma": case.sigma,
    }
    if timing_only:
        return {**record, "defaults": _defaults_record(peers.run_defaults(x, f))}
    run = peers.run_defaults(x, f, repeats=3 if n <= 3000 else 1)
    idx = np.arange(n)
    if n > SCORE_MAX:
        ends = [np.arange(50), np.arange(n - 50, n)]
        idx = np.unique(np.concatenate([np.linspace(0, n - 1, 4000).astype(int), *ends]))
    pos = _np_positions(case, idx)
    fit = peers.pspline_fit(x, f)
    preds = {"defaults": run.d3[idx], "P-spline GCV": fit.d3[idx]}
    settings = {
        "defaults": f"h={run.h:.3g}, p={run.degree:g}",
        "P-spline GCV": f"{fit.segments} segs, edf={fit.edf:.1f}",
    }
    np60: dict[str, np.ndarray] = {}
    if n <= NP_MAX_N:
        try:
            np60 = dict(zip(("nprobust", "nprobust (bc)"), peers.nprobust_d3(x, f, x[idx][pos])))
        except Exception as exc:  # noqa: BLE001 - a peer's failure is a result
            settings["nprobust"] = f"failed: {type(exc).__name__}"
    record.update(scored=len(idx), defaults=_defaults_record(run))
    if case.truth is None:
        base = peers.savgol_d3(x, f, 9, 4)
        rms = {k: _rms(v) for k, v in {**preds, **np60}.items()}
        rms.update({"savgol(9,4)": _rms(base), "savgol(9,4)@60": _rms(base[idx][pos])})
        return {
            **record,
            "rms": rms,
            "rms_ratio": rms["defaults"] / rms["savgol(9,4)"],
            "settings": settings,
            "seconds": time.perf_counter() - start,
        }
    truth, inner, outer = case.truth[idx], case.interior[idx], case.ends[idx]
    scale = float(np.mean(np.abs(case.truth[case.interior])))
    more, more_settings, grid = _ladders(case, idx, truth, scale)
    preds.update(more)
    settings.update(more_settings)
    methods: Result = {}
    for name, d in {**preds, **np60}.items():
        full = name not in np60
        methods[name] = {
            "interior": _err(d, truth, inner, scale) if full else np.nan,
            "ends": _err(d, truth, outer, scale) if full else np.nan,
            "interior60": _err(d[pos] if full else d, truth[pos], inner[pos], scale),
            "ends60": _err(d[pos] if full else d, truth[pos], outer[pos], scale),
            "setting": settings.get(name, "60 points"),
        }
    dm, bi, be = methods["defaults"], methods["sph best interior"], methods["sph best ends"]
    return {
        **record,
        "scale": scale,
        "methods": methods,
        "ladder": grid,
        "ratio_interior": _ratio(dm["interior"], bi["interior"]),
        "ratio_ends": _ratio(dm["ends"], be["ends"]),
        "note": settings.get("nprobust"),
        "seconds": time.perf_counter() - start,
    }


def _warm_up() -> None:
    """Exercise the defaults once per worker, so the first timed case pays no imports."""
    x = np.linspace(0, 1, 200)
    peers.run_defaults(x, np.sin(3 * x) + 1e-3 * np.cos(91 * x))


def _pr(warned: list[bool], bad: list[bool], good: list[bool]) -> Result:
    tp = sum(w and b for w, b in zip(warned, bad))
    fp = sum(w and g for w, g in zip(warned, good))
    return {
        "warned": sum(warned),
        "tp": tp,
        "fp": fp,
        "precision": tp / (tp + fp) if tp + fp else np.nan,
        "recall": tp / sum(bad) if sum(bad) else np.nan,
    }


def precision_recall(scored: list[Result]) -> dict[str, Result]:
    """Per warning key: precision and recall for "bad" fits among bad-or-good ones.

    Bad: the defaults' interior or ends error over 3x the best fixed setting's for
    that region; good: both within 1.5x; cases in between are left out.

    Parameters
    ----------
    scored : list of dict
        Case records with truth.

    Returns
    -------
    dict
        ``key -> {warned, tp, fp, precision, recall}``.
    """
    worst = [max(r["ratio_interior"], r["ratio_ends"]) for r in scored]
    bad, good = [w > 3 for w in worst], [w <= 1.5 for w in worst]
    keys = [[w["key"] for w in r["defaults"]["warnings"]] for r in scored]
    out = {k: _pr([k in ks for ks in keys], bad, good) for k in sorted({*sum(keys, [])})}
    out["any but ends zone"] = _pr([any(k != "ends zone" for k in ks) for ks in keys], bad, good)
    return out


def summarise(results: list[Result]) -> Result:
    """Summary lines (a)-(d), the worst cases and the timing ratios.

    Parameters
    ----------
    results : list of dict
        All case records.

    Returns
    -------
    dict
    """
    scored = [r for r in results if "methods" in r]
    m = [r["methods"] for r in scored]
    with_np = [x for x in m if "nprobust" in x]
    np_ok = [x["defaults"]["ends60"] <= x["nprobust"]["ends60"] for x in with_np]
    sp_ok = [x["defaults"]["ends"] <= x["P-spline GCV"]["ends"] for x in m]
    both = [
        a and x["defaults"]["ends"] <= x["P-spline GCV"]["ends"] for a, x in zip(np_ok, with_np)
    ]
    ri, re_ = (np.array([r[k] for r in scored]) for k in ("ratio_interior", "ratio_ends"))
    times = [r["defaults"]["time_ratio"] for r in results]
    worst = {
        k: sorted(scored, key=lambda r, k=k: -r[k])[:6] for k in ("ratio_interior", "ratio_ends")
    }
    mean = lambda v: float(np.mean(v)) if v else np.nan  # noqa: E731
    stat = lambda fn, v: float(fn(v)) if len(v) else np.nan  # noqa: E731
    return {
        "cases": len(results),
        "scored": len(scored),
        "bad": int(np.sum(np.maximum(ri, re_) > 3)),
        "good": int(np.sum(np.maximum(ri, re_) <= 1.5)),
        "a_count_np": len(with_np),
        "a_ends_le_nprobust": mean(np_ok),
        "a_ends_le_spline": mean(sp_ok),
        "a_ends_le_both": mean(both),
        "b_ends_ratio_median": stat(np.median, re_),
        "b_ends_ratio_worst": stat(np.max, re_),
        "c_interior_ratio_median": stat(np.median, ri),
        "c_interior_ratio_worst": stat(np.max, ri),
        "d_warnings": precision_recall(scored),
        "worst_interior": [(r["name"], r["ratio_interior"]) for r in worst["ratio_interior"]],
        "worst_ends": [(r["name"], r["ratio_ends"]) for r in worst["ratio_ends"]],
        "time_ratio_median": float(np.median(times)),
        "time_ratio_min": float(np.min(times)),
        "time_ratio_max": float(np.max(times)),
        "real": [(r["name"], r["rms_ratio"]) for r in results if "rms_ratio" in r],
    }


def _g(v: float | None) -> str:
    return "-" if v is None or not np.isfinite(v) else f"{v:.2g}"


def _summary_lines(s: Result) -> list[str]:
    out = [
        f"- (a) defaults' ends error <= nprobust's (both at its 60 points): "
        f"{_g(s['a_ends_le_nprobust'])} of {s['a_count_np']} cases; <= the P-spline's: "
        f"{_g(s['a_ends_le_spline'])}; <= both: {_g(s['a_ends_le_both'])}",
        f"- (b) defaults' ends / best end setting: median {_g(s['b_ends_ratio_median'])}, "
        f"worst {_g(s['b_ends_ratio_worst'])}",
        f"- (c) defaults' interior / best fixed: median {_g(s['c_interior_ratio_median'])}, "
        f"worst {_g(s['c_interior_ratio_worst'])}",
        f"- time defaults / one fixed fit at their setting: median {_g(s['time_ratio_median'])}"
        f" (range {_g(s['time_ratio_min'])} .. {_g(s['time_ratio_max'])})",
        "- worst interior: " + ", ".join(f"{a} {_g(b)}x" for a, b in s["worst_interior"]),
        "- worst ends: " + ", ".join(f"{a} {_g(b)}x" for a, b in s["worst_ends"]),
        "- real records, rms f''' defaults / savgol(9,4) (target 1/3 .. 3): "
        + ", ".join(f"{a} {_g(b)}" for a, b in s["real"]),
        "",
        f"(d) warnings: {s['bad']} bad cases (interior or ends > 3x best fixed), {s['good']} "
        f"good (both <= 1.5x), {s['scored'] - s['bad'] - s['good']} in between (left out)",
        "",
        "| warning | cases warned | bad warned (tp) | good warned (fp) | precision | recall |",
        "|---|---|---|---|---|---|",
    ]
    return out + [
        f"| {k} | {v['warned']} | {v['tp']} | {v['fp']} | {_g(v['precision'])} | "
        f"{_g(v['recall'])} |"
        for k, v in s["d_warnings"].items()
    ]


def _overview_row(r: Result) -> str:
    d = r["defaults"]
    t = f"{d['seconds']:.2f} ({d['time_ratio']:.2g}{'*' if d['fixed_extrapolated'] else ''})"
    tail = f"{_g(d['h'])}, {_g(d['degree'])} | {t} | {', '.join(w['key'] for w in d['warnings'])}"
    if "methods" not in r:
        what = f"rms / savgol(9,4): {_g(r['rms_ratio'])}" if "rms_ratio" in r else "time only"
        return f"| {r['name']} | {what} | | | | | | {tail} |"
    m = r["methods"]

    def two(a: str, b: str, ka: str = "interior", kb: str = "ends") -> str:
        return "-" if a not in m else f"{_g(m[a][ka])} / {_g(m[b][kb])}"

    cells = [
        two("defaults", "defaults"),
        two("sph best interior", "sph best ends"),
        f"{_g(r['ratio_interior'])} / {_g(r['ratio_ends'])}",
        two("nprobust", "defaults", "ends60", "ends60"),
        two("P-spline GCV", "P-spline GCV"),
        two("savgol best interior", "savgol best ends"),
    ]
    return f"| {r['name']} | {' | '.join(cells)} | {tail} |"


def markdown(results: list[Result], summary: Result, meta: Result) -> str:
    """The report: summary lines, one overview table, then a table per case.

    Parameters
    ----------
    results : list of dict
        Case records.
    summary : dict
        From :func:`summarise`.
    meta : dict
        Command, commit, date, wall time.

    Returns
    -------
    str
    """
    out = [
        f"# Automatic choice benchmark (issue 26): `{meta['command']}`",
        "",
        f"Commit {meta['commit']} ({meta['dirty']}), {meta['date']}, wall {meta['wall']:.0f} s, "
        f"{summary['cases']} cases ({summary['scored']} with truth). Errors: mean |err| over "
        "the region / mean |f'''| of the truth over the interior (x in 10%-90% of the span); "
        "ratios floor both errors at 1e-8. nprobust is scored at 60 points only (36 interior, "
        "12 per end), the defaults there too; savgol on grids only; best fixed / savgol: "
        "tuned in hindsight per region.",
        "",
        "## Summary",
        "",
        *_summary_lines(summary),
        "",
        "## Overview",
        "",
        "| case | defaults int / ends | best fixed int / ends | "
        "ratio int / ends | nprobust / defaults ends@60 | P-spline int / ends | "
        "savgol int / ends | h_, degree_ | time s (x fixed) | warnings |",
        "|---" * 10 + "|",
    ]
    out += [_overview_row(r) for r in results]
    out += [
        "",
        "`*`: the fixed fit timed on 2000 queries, its predict time scaled to n.",
        "",
        "## Cases",
        "",
    ]
    for r in (r for r in results if "methods" in r):
        d = r["defaults"]
        out += [
            f"### {r['name']}",
            "",
            "| method | interior | ends | interior@60 | ends@60 | setting |",
            "|---|---|---|---|---|---|",
        ]
        out += [
            f"| {k} | {_g(v['interior'])} | {_g(v['ends'])} | {_g(v['interior60'])} | "
            f"{_g(v['ends60'])} | {v['setting']} |"
            for k, v in r["methods"].items()
        ]
        out += [
            "",
            f"defaults {d['seconds']:.3f} s, fixed {d['fixed_seconds']:.3f} s; noise_std_ "
            f"{_g(d['noise_std'])} (sigma {_g(r['sigma'])}); end_zone_ {d['end_zone']}",
        ]
        out += [f"- {w['category']}: {w['message']}" for w in d["warnings"]] + [""]
    return "\n".join(out) + "\n"


def _json_ready(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {k: _json_ready(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_json_ready(v) for v in obj]
    if isinstance(obj, (float, np.floating)):
        return float(obj) if np.isfinite(obj) else None
    return int(obj) if isinstance(obj, np.integer) else obj


def _git(*args: str) -> str:
    return subprocess.run(
        ["git", "-C", str(HERE.parent), *args], capture_output=True, text=True
    ).stdout.strip()


def main() -> None:
    """Parse the command line, run the cases in parallel, write the report."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    mode = ap.add_mutually_exclusive_group(required=True)
    mode.add_argument("--quick", action="store_true", help="n = 1e3 (a few 300 / 3000), seed 0")
    mode.add_argument("--full", action="store_true", help="seeds 0-2, n up to 1e5 (1e6 timed)")
    ap.add_argument("--jobs", type=int, default=2, help="worker processes (default 2)")
    ap.add_argument("--only", default=None, help="run the cases whose name holds this text")
    ap.add_argument("--out", default=str(HERE / "results" / "auto_choice"), help="path stem")
    args = ap.parse_args()
    specs = quick_specs() if args.quick else full_specs()
    if args.only:
        specs = [
            sp
            for sp in specs
            if args.only
            in cases.build((sp[0], {k: v for k, v in sp[1].items() if k != "timing_only"})).name
        ]
    order = sorted(range(len(specs)), key=lambda i: -specs[i][1].get("n", 1000))
    start = time.perf_counter()
    with ProcessPoolExecutor(max(1, args.jobs), initializer=_warm_up) as pool:
        done = dict(zip(order, pool.map(run_case, [specs[i] for i in order])))
    results = [done[i] for i in range(len(specs))]
    summary = summarise(results)
    command = "python benchmarks/auto_choice.py " + ("--quick" if args.quick else "--full")
    dirty = _git("status", "--porcelain", "sph3learn")
    meta = {
        "command": command + (f" --only {args.only}" if args.only else ""),
        "commit": _git("rev-parse", "--short", "HEAD"),
        "dirty": "sph3learn/ has uncommitted changes" if dirty else "clean",
        "date": time.strftime("%Y-%m-%d %H:%M"),
        "wall": time.perf_counter() - start,
    }
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    text = markdown(results, summary, meta)
    out.with_suffix(".md").write_text(text)
    payload = {"meta": meta, "summary": summary, "cases": results}
    out.with_suffix(".json").write_text(json.dumps(_json_ready(payload), indent=1))
    print(text.split("## Overview")[0] + f"wrote {out}.md and .json in {meta['wall']:.0f} s")


if __name__ == "__main__":
    main()
