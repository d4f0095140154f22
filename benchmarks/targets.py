"""The issue's target ratios, each measured inside one subprocess (same load for both sides).

(a) gridded 1e7 points: sph3learn trapezoid / Simpson fit+predict at the
    interior particles vs the bare NumPy slicing stencil;
(b) 1e5 and 1e6 i.i.d. particles, exact data, sph3learn defaults: fit+predict
    at all particles vs ``make_interp_spline(k=5)`` and findiff's non-uniform
    path; relative MAE of each; sph3learn's time ratio 1e5 -> 1e6;
(c) 1e7 particles: predict 10 queries vs predict all (after one fit);
(d) the cost of the automatic choice (auto vs fixed, fixed vs savgol_filter,
    a groupby of 1000 series): see :mod:`cost_targets`.

Stages that would exceed the time limit are estimated from a subset of
queries (marked ``estimated``); a subprocess killed at its limit still reports
the stages it finished.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np
from cost_targets import TASKS as COST_TASKS
from cost_targets import cost_markdown, run_cost_targets
from problems import Problem, make_data
from timing import median_time, run_worker

LIMIT = 300.0
"""Seconds per subprocess (per size in (b))."""


def emit(res: dict[str, Any]) -> None:
    """Print the partial result so far (the parent keeps the last line)."""
    import json

    print(json.dumps(res, default=float), flush=True)


def bare_stencil(f: np.ndarray, dx: float, scheme: str) -> np.ndarray:
    """The hand-written NumPy slicing stencils (interior nodes only)."""
    if scheme == "trapezoid":  # h = 2 dx, 5 points
        return (f[4:] - 2 * f[3:-1] + 2 * f[1:-3] - f[:-4]) / (2 * dx**3)
    # Simpson, h = 4 dx, 9 points (centre weight 0)
    return (
        f[8:]
        + 4 * f[7:-1]
        - 2 * f[6:-2]
        - 12 * f[5:-3]
        + 12 * f[3:-5]
        + 2 * f[2:-6]
        - 4 * f[1:-7]
        - f[:-8]
    ) / (48 * dx**3)


def gridded(n: int = 10_000_000) -> dict[str, Any]:
    """Target (a), both schemes."""
    from sph3learn import ThirdDerivativeEstimator

    d = make_data(Problem("sin", 0.0, "grid", n))
    res: dict[str, Any] = {"status": "ok", "n": n}
    for scheme, k in (("trapezoid", 2), ("simpson", 4)):
        xq = d.x[k:-k]

        def sph(s: str = scheme, q: np.ndarray = xq) -> np.ndarray:
            return ThirdDerivativeEstimator(scheme=s).fit(d.x, d.f).predict(q)

        def bare_fn(s: str = scheme) -> np.ndarray:
            return bare_stencil(d.f, d.dx, s)

        sph(), bare_fn()  # one untimed warm-up each: first-touch page faults hit both alike
        t_sph, _, est = median_time(sph, 7, 20)
        t_bare, _, bare = median_time(bare_fn, 7, 5)
        res[scheme] = {
            "sph_s": t_sph,
            "bare_s": t_bare,
            "ratio": t_sph / t_bare,
            "max_rel_diff": float(np.max(np.abs(est - bare)) / np.max(np.abs(bare))),
        }
        emit(res)
    return res


def _mae(est: np.ndarray, true: np.ndarray) -> float:
    return float(np.mean(np.abs(est - true)) / np.mean(np.abs(true)))


def scattered(n: int, limit: float = LIMIT) -> dict[str, Any]:
    """Target (b) at one size: peers first, then sph3learn stage by stage."""
    from findiff import Diff
    from scipy.interpolate import make_interp_spline

    from sph3learn import ThirdDerivativeEstimator

    t_end = time.perf_counter() + limit
    d = make_data(Problem("sin", 0.0, "random", n))
    res: dict[str, Any] = {"status": "partial", "n": n}
    t, _, est = median_time(lambda: make_interp_spline(d.x, d.f, k=5)(d.x, nu=3), 3, 10)
    res["spline"] = {"s": t, "mae_all": _mae(est, d.true3)}
    for acc in (2, 4):
        t, _, est = median_time(lambda a=acc: (Diff(0, d.x, acc=a) ** 3)(d.f), 3, 10)
        res[f"findiff_nonuniform_acc{acc}"] = {"s": t, "mae_all": _mae(est, d.true3)}
    emit(res)
    t0 = time.perf_counter()
    model = ThirdDerivativeEstimator().fit(d.x, d.f)
    sph: dict[str, Any] = {
        "fit_s": time.perf_counter() - t0,
        "h": model.h_,
        "degree": model.degree_,
    }
    res["sph"] = sph
    emit(res)
    sub = np.sort(np.random.default_rng(1).choice(n, size=min(n, 1000), replace=False))
    t0 = time.perf_counter()
    est = model.predict(d.x[sub])
    per_query = (time.perf_counter() - t0) / len(sub)
    sph.update(predict_per_query_s=per_query, mae_subset=_mae(est, d.true3[sub]))
    sph["predict_all_s"] = per_query * n
    sph["predict_all_estimated"] = True
    emit(res)
    if per_query * n < 0.9 * (t_end - time.perf_counter()):
        t0 = time.perf_counter()
        est = model.predict(d.x)
        sph.update(
            predict_all_s=time.perf_counter() - t0,
            predict_all_estimated=False,
            mae_all=_mae(est, d.true3),
        )
        # predictions over all cores: n_jobs is resolved at fit (set_params needs a refit),
        # so the same data are fitted again with n_jobs=-1 (the fit itself is serial)
        model = ThirdDerivativeEstimator(n_jobs=-1).fit(d.x, d.f)
        t0 = time.perf_counter()
        model.predict(d.x)
        sph["predict_all_n_jobs_-1_s"] = time.perf_counter() - t0
    sph["total_s"] = sph["fit_s"] + sph["predict_all_s"]
    res["status"] = "ok"
    return res


def few_queries(n: int = 10_000_000, limit: float = LIMIT) -> dict[str, Any]:
    """Target (c): one fit of n particles, predict 10 queries vs all of them."""
    from sph3learn import ThirdDerivativeEstimator

    t_end = time.perf_counter() + limit
    d = make_data(Problem("sin", 0.0, "random", n))
    q10 = np.sort(np.random.default_rng(2).uniform(0.1, 0.9, 10))
    res: dict[str, Any] = {"status": "partial", "n": n, "setting": "defaults (corrected, auto h)"}
    t0 = time.perf_counter()
    model = ThirdDerivativeEstimator().fit(d.x, d.f)
    res["fit_s"] = time.perf_counter() - t0
    res["predict10_s"], _, _ = median_time(lambda: model.predict(q10), 5, 5)
    emit(res)
    m = 100_000
    t0 = time.perf_counter()
    model.predict(d.x[:m])
    res["predict_all_s"] = (time.perf_counter() - t0) * n / m
    res["predict_all_estimated"] = True
    emit(res)
    if res["predict_all_s"] < 0.9 * (t_end - time.perf_counter()):
        t0 = time.perf_counter()
        model.predict(d.x)
        res.update(predict_all_s=time.perf_counter() - t0, predict_all_estimated=False)
    res["ratio_predict10_vs_all"] = res["predict10_s"] / res["predict_all_s"]
    res["status"] = "ok"
    return res


TASKS = {"gridded": gridded, "scattered": scattered, "few_queries": few_queries, **COST_TASKS}


def run_targets(cost: bool = True) -> dict[str, Any]:
    """Run (a), (b) at 1e5 and 1e6, (c) and (with ``cost``) (d), each in a time-limited
    subprocess."""
    out: dict[str, Any] = {}
    jobs = [
        ("a_gridded_1e7", "gridded", {}),
        ("b_scattered_1e5", "scattered", {"n": 100_000}),
        ("b_scattered_1e6", "scattered", {"n": 1_000_000}),
        ("c_few_queries_1e7", "few_queries", {}),
    ]
    for key, name, kw in jobs:
        print(f"target {key} ...", flush=True)
        out[key] = run_worker({"target": name, "kwargs": kw}, timeout=LIMIT + 60)
    b5, b6 = out["b_scattered_1e5"].get("sph", {}), out["b_scattered_1e6"].get("sph", {})
    if "total_s" in b5 and "total_s" in b6:
        out["b_sph_ratio_1e5_to_1e6"] = b6["total_s"] / b5["total_s"]
    if cost:
        out.update(run_cost_targets())
    return out


def _fmt(v: Any) -> str:
    return f"{v:.3g}" if isinstance(v, float) else str(v)


def targets_markdown(res: dict[str, Any]) -> str:
    """A readable summary of :func:`run_targets` output."""
    lines = ["# Target ratios", ""]
    a = res.get("a_gridded_1e7", {})
    for scheme in ("trapezoid", "simpson"):
        r = a.get(scheme)
        if r:
            lines.append(
                f"- (a) {scheme}, grid 1e7, interior: sph3learn fit+predict {_fmt(r['sph_s'])} s"
                f" vs bare NumPy stencil {_fmt(r['bare_s'])} s -> ratio {_fmt(r['ratio'])}"
                f" (max rel. difference {_fmt(r['max_rel_diff'])})"
            )
        else:
            lines.append(f"- (a) {scheme}: {a.get('status')} {a.get('note', '')}")
    for key in ("b_scattered_1e5", "b_scattered_1e6"):
        b = res.get(key, {})
        sph = b.get("sph", {})
        spl = b.get("spline", {})
        lines.append(f"- (b) {key[-3:]} iid, exact: status {b.get('status')} {b.get('note', '')}")
        if spl:
            fd = {k: v for k, v in b.items() if k.startswith("findiff")}
            lines.append(
                f"  - make_interp_spline(k=5): {_fmt(spl['s'])} s, rel MAE {_fmt(spl['mae_all'])}"
            )
            for k, v in fd.items():
                lines.append(f"  - {k}: {_fmt(v['s'])} s, rel MAE {_fmt(v['mae_all'])}")
        if sph:
            est = " (estimated from 1000 queries)" if sph.get("predict_all_estimated") else ""
            lines.append(
                f"  - sph3learn defaults: fit {_fmt(sph.get('fit_s'))} s "
                f"(h={_fmt(sph.get('h'))}, degree={sph.get('degree')}), "
                f"predict all {_fmt(sph.get('predict_all_s'))} s{est}, "
                f"rel MAE {_fmt(sph.get('mae_all', sph.get('mae_subset')))}"
            )
            if "total_s" in sph and spl:
                lines.append(
                    f"  - time ratio sph/spline {_fmt(sph['total_s'] / spl['s'])}, "
                    f"sph/findiff(acc=2) {_fmt(sph['total_s'] / b['findiff_nonuniform_acc2']['s'])}"
                )
            if "predict_all_n_jobs_-1_s" in sph:
                lines.append(
                    f"  - with n_jobs=-1: predict all {_fmt(sph['predict_all_n_jobs_-1_s'])} s"
                )
        else:
            lines.append("  - sph3learn defaults: fit did not finish within the limit")
    if "b_sph_ratio_1e5_to_1e6" in res:
        lines.append(
            f"- (b) sph3learn time ratio 1e5 -> 1e6: {_fmt(res['b_sph_ratio_1e5_to_1e6'])}"
        )
    c = res.get("c_few_queries_1e7", {})
    lines.append(
        f"- (c) 1e7 iid, {c.get('setting')}: status {c.get('status')} {c.get('note', '')}; "
        f"fit {_fmt(c.get('fit_s'))} s, predict 10 {_fmt(c.get('predict10_s'))} s, predict all "
        f"{_fmt(c.get('predict_all_s'))} s{' (estimated)' * bool(c.get('predict_all_estimated'))}"
        f", ratio {_fmt(c.get('ratio_predict10_vs_all'))}"
    )
    if any(k.startswith(("d1_", "d2_", "d3_")) for k in res):
        lines += ["", cost_markdown(res)]
    return "\n".join(lines) + "\n"


def print_targets(res: dict[str, Any]) -> None:
    """Print the target summary."""
    print(targets_markdown(res))
