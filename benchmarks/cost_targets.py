"""Target group (d) of issue 13, item 5: the cost of the automatic choice.

Each comparison runs in one subprocess (``run_worker``), with both sides timed
alternately (``paired_times``) so that they see the same load; the ratio is
the ratio of the medians.

(d1) auto fit + predict at all particles vs a fixed fit + predict with the
     (h, degree) the auto fit chose (``h=float(est.h_)``,
     ``degree=int(np.max(est.degree_))``): n = 1e3, 1e5; grid, i.i.d.;
     exact ``sin 2 pi x`` and noisy (+ 1e-3 normal noise).  Goal <= 4x.
(d2) a fixed setting on a uniform grid (n = 1e5, noisy) vs
     ``scipy.signal.savgol_filter(y, 31, 6, deriv=3, delta=dx)`` at the
     interior points, with the same 31-point window: the corrected scheme's
     support radius is ``TAPER * h = 1.5 h``, so ``h = 15 dx / 1.5``, times
     1.01 so that the end points +-15 dx (at the triweight's zero with 1.0)
     get non-zero weight.  The coverage is checked on the first 20000
     particles of the same grid (``weight_matrix`` thins above that, as for
     exact data).  Goal <= 3x.
(d3) groupby of 1000 series x 300 points with the defaults:
     ``df.groupby("g")[["t", "y"]].apply(third_derivative(g, x="t"))`` vs the
     same groupby with ``savgol_filter`` (w = 31, p = 6).  If 1000 groups
     would not fit in the time limit, 100 groups are timed and scaled
     (``estimated``).  Goal <= 20x.
"""

from __future__ import annotations

import statistics
import time
import warnings
from collections.abc import Callable
from typing import Any

import numpy as np
from problems import Problem, make_data
from timing import run_worker

LIMIT = 300.0
"""Seconds per subprocess."""
SAVGOL_W, SAVGOL_P = 31, 6
GOALS = {"auto_vs_fixed": 4.0, "savgol": 3.0, "groupby": 20.0}


def emit(res: dict[str, Any]) -> None:
    """Print the partial result so far (the parent keeps the last line)."""
    import json

    print(json.dumps(res, default=float), flush=True)


def paired_times(
    fa: Callable[[], object], fb: Callable[[], object], repeats: int, budget: float
) -> tuple[float, float, int]:
    """Medians of ``fa`` and ``fb`` run alternately (a, b, a, b, ...).

    At least one pair; stops after ``repeats`` pairs or once the pairs took
    ``budget`` seconds.  Returns the two medians and the number of pairs.
    """
    ta: list[float] = []
    tb: list[float] = []
    while True:
        for fn, times in ((fa, ta), (fb, tb)):
            t0 = time.perf_counter()
            fn()
            times.append(time.perf_counter() - t0)
        if len(ta) >= repeats or sum(ta) + sum(tb) >= budget:
            break
    return statistics.median(ta), statistics.median(tb), len(ta)


def _warm_up() -> None:
    """Imports and first-call costs of both paths, on a small problem (untimed)."""
    from sph3learn import ThirdDerivativeEstimator

    d = make_data(Problem("sin", 1e-3, "random", 500, seed=99))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ThirdDerivativeEstimator().fit(d.x, d.f).predict(d.x)
        ThirdDerivativeEstimator(h=0.1, degree=6).fit(d.x, d.f).predict(d.x)


def auto_vs_fixed(n: int, layout: str, noise: float, limit: float = LIMIT) -> dict[str, Any]:
    """(d1) at one (n, layout, noise)."""
    from sph3learn import ThirdDerivativeEstimator

    t_end = time.perf_counter() + limit
    _warm_up()
    d = make_data(Problem("sin", noise, layout, n))
    res: dict[str, Any] = {"status": "partial", "n": n, "layout": layout, "noise": noise}
    caught: list[str] = []

    def auto() -> Any:
        with warnings.catch_warnings(record=True) as w:
            warnings.simplefilter("always")
            est = ThirdDerivativeEstimator().fit(d.x, d.f)
            est.predict(d.x)
        caught.extend(str(m.message)[:120] for m in w)
        return est

    t0 = time.perf_counter()
    est = auto()
    first = time.perf_counter() - t0
    h, deg = float(est.h_), int(np.max(est.degree_))
    res.update(
        h=h,
        degree=deg,
        degree_values=sorted({int(v) for v in np.ravel(est.degree_)}),
        h_profile=getattr(est, "h_profile_", None) is not None,
        auto_first_s=first,
    )
    emit(res)

    def fixed() -> None:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            ThirdDerivativeEstimator(h=h, degree=deg).fit(d.x, d.f).predict(d.x)

    # pairs: up to 7, within 120 s and 0.7 of what is left (one pair ~ first + fixed)
    left = t_end - time.perf_counter()
    budget = max(0.0, min(120.0, 0.7 * left - first))
    t_auto, t_fixed, pairs = paired_times(auto, fixed, 7, budget)
    res.update(
        auto_s=t_auto,
        fixed_s=t_fixed,
        pairs=pairs,
        ratio=t_auto / t_fixed,
        warnings=sorted(set(caught))[:3],
        status="ok",
    )
    return res


def savgol_equivalent_h(dx: float, w: int = SAVGOL_W) -> float:
    """h whose support (``TAPER * h``) spans the ``w`` savgol points, end points included."""
    from sph3learn.local.windows import TAPER

    return (w - 1) / 2 * dx / TAPER * 1.01


def savgol(n: int = 100_000, noise: float = 1e-3) -> dict[str, Any]:
    """(d2) fixed setting vs savgol_filter at the interior points of a grid."""
    from scipy.signal import savgol_filter

    from sph3learn import ThirdDerivativeEstimator
    from sph3learn.frames import weight_matrix

    _warm_up()
    d = make_data(Problem("sin", noise, "grid", n))
    k = (SAVGOL_W - 1) // 2
    h = savgol_equivalent_h(d.dx)
    xs = d.x[:20_000]  # same grid step, below the thinning threshold
    W = weight_matrix(xs, xs[k:-k], h, SAVGOL_P)
    W.eliminate_zeros()
    nnz = np.diff(W.indptr)
    res: dict[str, Any] = {
        "status": "partial",
        "n": n,
        "noise": noise,
        "w": SAVGOL_W,
        "degree": SAVGOL_P,
        "h": h,
        "h_over_dx": h / d.dx,
        "nnz_min": int(nnz.min()),
        "nnz_median": float(np.median(nnz)),
        "nnz_max": int(nnz.max()),
        "nnz_frac_w": float(np.mean(nnz == SAVGOL_W)),
    }
    emit(res)
    xq = d.x[k:-k]
    out: dict[str, np.ndarray] = {}

    def sph() -> None:
        est = ThirdDerivativeEstimator(h=h, degree=SAVGOL_P).fit(d.x, d.f)
        out["sph"] = est.predict(xq)

    def sg() -> None:
        out["sg"] = savgol_filter(d.f, SAVGOL_W, SAVGOL_P, deriv=3, delta=d.dx)[k:-k]

    sph(), sg()  # warm-up (first touch)
    t_sph, t_sg, pairs = paired_times(sph, sg, 7, 60.0)
    true = d.true3[k:-k]
    scale = float(np.mean(np.abs(true)))
    res.update(
        sph_s=t_sph,
        savgol_s=t_sg,
        pairs=pairs,
        ratio=t_sph / t_sg,
        sph_mae=float(np.mean(np.abs(out["sph"] - true)) / scale),
        savgol_mae=float(np.mean(np.abs(out["sg"] - true)) / scale),
        status="ok",
    )
    return res


def _group_frame(groups: int, m: int = 300, noise: float = 1e-3, seed: int = 0) -> Any:
    import pandas as pd

    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, 1.0, m)
    phase = rng.uniform(0.0, 2 * np.pi, (groups, 1))
    y = np.sin(2 * np.pi * t[None, :] + phase) + rng.normal(0.0, noise, (groups, m))
    return pd.DataFrame(
        {"g": np.repeat(np.arange(groups), m), "t": np.tile(t, groups), "y": y.ravel()}
    )


def groupby(groups: int = 1000, probe: int = 100, limit: float = LIMIT) -> dict[str, Any]:
    """(d3) ``third_derivative`` per group (defaults) vs ``savgol_filter`` per group."""
    import pandas as pd
    from scipy.signal import savgol_filter

    from sph3learn import third_derivative

    t_end = time.perf_counter() + limit
    _warm_up()

    def sph(df: pd.DataFrame, **kw: Any) -> pd.DataFrame:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return df.groupby("g", group_keys=False)[["t", "y"]].apply(
                lambda g: third_derivative(g, x="t", **kw)
            )

    def sg(df: pd.DataFrame) -> pd.DataFrame:
        def one(g: pd.DataFrame) -> pd.DataFrame:
            t = g["t"].to_numpy()
            dt = float(t[1] - t[0])
            d3 = savgol_filter(g["y"].to_numpy(), SAVGOL_W, SAVGOL_P, deriv=3, delta=dt)
            return pd.DataFrame({"y": d3}, index=g.index)

        return df.groupby("g", group_keys=False)[["t", "y"]].apply(one)

    res: dict[str, Any] = {"status": "partial", "groups": groups, "points": 300}
    small = _group_frame(probe)
    sph(small.iloc[:300]), sg(small.iloc[:300])  # warm-up
    t_sph_p, t_sg_p, _ = paired_times(lambda: sph(small), lambda: sg(small), 3, 0.0)
    res.update(probe_groups=probe, probe_sph_s=t_sph_p, probe_savgol_s=t_sg_p)
    emit(res)
    full = _group_frame(groups)
    est_sph = t_sph_p * groups / probe
    if est_sph < 0.7 * (t_end - time.perf_counter()):
        t_sph, t_sg, pairs = paired_times(lambda: sph(full), lambda: sg(full), 1, 0.0)
        res.update(sph_s=t_sph, savgol_s=t_sg, estimated=False, pairs=pairs)
    else:
        t_sph = est_sph
        t_sg = t_sg_p * groups / probe
        res.update(sph_s=t_sph, savgol_s=t_sg, estimated=True, pairs=1)
    res["ratio"] = t_sph / t_sg
    emit(res)
    # for reference: the fixed setting of (d2) (the pandas face's cached shared-x weights)
    if time.perf_counter() + 0.2 * est_sph < t_end:
        h = savgol_equivalent_h(1.0 / 299)
        t0 = time.perf_counter()
        sph(full, h=h, degree=SAVGOL_P)
        res["fixed_sph_s"] = time.perf_counter() - t0
    res["status"] = "ok"
    return res


TASKS = {"cost_auto_vs_fixed": auto_vs_fixed, "cost_savgol": savgol, "cost_groupby": groupby}


def run_cost_targets() -> dict[str, Any]:
    """Run group (d), each comparison in a time-limited subprocess."""
    out: dict[str, Any] = {}
    jobs: list[tuple[str, str, dict[str, Any]]] = [
        (f"d1_{layout}_{'noisy' if noise else 'exact'}_{n:.0e}", "cost_auto_vs_fixed", kw)
        for n in (1000, 100_000)
        for layout in ("grid", "random")
        for noise in (0.0, 1e-3)
        for kw in [{"n": n, "layout": layout, "noise": noise}]
    ]
    jobs += [("d2_savgol_1e5", "cost_savgol", {}), ("d3_groupby_1000x300", "cost_groupby", {})]
    for key, name, kw in jobs:
        print(f"target {key} ...", flush=True)
        t0 = time.perf_counter()
        out[key] = run_worker({"target": name, "kwargs": kw}, timeout=LIMIT + 60)
        print(f"  {out[key].get('status')} ({time.perf_counter() - t0:.0f} s)", flush=True)
    return out


def _fmt(v: Any) -> str:
    return f"{v:.3g}" if isinstance(v, float) else str(v)


def _verdict(ratio: Any, goal: float) -> str:
    if not isinstance(ratio, float):
        return "-"
    return "met" if ratio <= goal else "**missed**"


def cost_markdown(res: dict[str, Any]) -> str:
    """Group (d) as markdown tables."""
    g1, g2, g3 = GOALS["auto_vs_fixed"], GOALS["savgol"], GOALS["groupby"]
    lines = [
        "## (d) cost of the automatic choice",
        "",
        f"(d1) auto fit + predict at all particles / fixed fit + predict with the auto fit's "
        f"`h=float(est.h_)`, `degree=int(max(est.degree_))`. Goal <= {g1:g}x.",
        "",
        "| n | layout | data | h_ | degree | auto s | fixed s | pairs | ratio | goal |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for key, r in res.items():
        if not key.startswith("d1_"):
            continue
        _, layout, data, n = key.split("_")
        layout = "grid" if layout == "grid" else "iid"
        if r.get("status") != "ok":
            lines.append(
                f"| {n} | {layout} | {data} | {_fmt(r.get('h', '-'))} | - | "
                f"{_fmt(r.get('auto_first_s', '-'))} (one run) | - | - | "
                f"{r.get('status')} {r.get('note', '')} | - |"
            )
            continue
        degs = r.get("degree_values", [r["degree"]])
        deg = str(r["degree"]) if len(degs) == 1 else f"{r['degree']} (of {degs})"
        prof = " (h(x))" if r.get("h_profile") else ""
        lines.append(
            f"| {n} | {layout} | {data} | {_fmt(r['h'])}{prof} | {deg} | {_fmt(r['auto_s'])} | "
            f"{_fmt(r['fixed_s'])} | {r['pairs']} | {_fmt(r['ratio'])} | "
            f"{_verdict(r['ratio'], g1)} |"
        )
    s = res.get("d2_savgol_1e5", {})
    lines += [
        "",
        f"(d2) fixed setting vs `savgol_filter(y, {SAVGOL_W}, {SAVGOL_P}, deriv=3, delta=dx)`, "
        f"uniform grid, noisy sin, interior points. Goal <= {g2:g}x.",
        "",
    ]
    if "ratio" in s:
        lines += [
            "| n | w | degree | h / dx | nnz per row (min / median / max; share = w) "
            "| sph s | savgol s | ratio | rel MAE sph / savgol | goal |",
            "|---|---|---|---|---|---|---|---|---|---|",
            f"| {s['n']:.0e} | {s['w']} | {s['degree']} | {_fmt(s['h_over_dx'])} | "
            f"{s['nnz_min']} / {_fmt(s['nnz_median'])} / {s['nnz_max']}; "
            f"{s['nnz_frac_w']:.0%} | {_fmt(s['sph_s'])} | {_fmt(s['savgol_s'])} | "
            f"{_fmt(s['ratio'])} | {_fmt(s['sph_mae'])} / {_fmt(s['savgol_mae'])} | "
            f"{_verdict(s['ratio'], g2)} |",
        ]
    else:
        lines.append(f"- status {s.get('status')} {s.get('note', '')}")
    g = res.get("d3_groupby_1000x300", {})
    lines += [
        "",
        f"(d3) `groupby('g')[['t', 'y']].apply(third_derivative(g, x='t'))` (defaults) vs "
        f"the same groupby with `savgol_filter` (w = {SAVGOL_W}, p = {SAVGOL_P}); noisy sin "
        f"(random phase, noise 1e-3). Goal <= {g3:g}x.",
        "",
    ]
    if "ratio" in g:
        est = " (estimated from 100 groups)" if g.get("estimated") else ""
        lines += [
            "| groups x points | sph3learn s | savgol s | ratio | goal |",
            "|---|---|---|---|---|",
            f"| {g['groups']} x {g['points']} | {_fmt(g['sph_s'])}{est} | "
            f"{_fmt(g['savgol_s'])}{est} | {_fmt(g['ratio'])}{est} | "
            f"{_verdict(g['ratio'], g3)} |",
            "",
            f"- {g['probe_groups']} groups: sph3learn {_fmt(g['probe_sph_s'])} s, savgol "
            f"{_fmt(g['probe_savgol_s'])} s",
        ]
        if "fixed_sph_s" in g:
            lines.append(
                f"- for reference, a fixed setting (h = {_fmt(15 * 1.01 / 1.5)} dx, degree "
                f"{SAVGOL_P}, the "
                f"pandas face's cached weights): {_fmt(g['fixed_sph_s'])} s "
                f"(ratio {_fmt(g['fixed_sph_s'] / g['savgol_s'])})"
            )
    else:
        lines.append(f"- status {g.get('status')} {g.get('note', '')}")
    return "\n".join(lines) + "\n"
