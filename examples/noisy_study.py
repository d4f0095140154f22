"""Noisy-data study: sph3learn's automatic f''' against tuned settings and tuned peers.

Four smooth problems on [0, 1] (sin(2 pi x), exp(x), a Gaussian bump and
x^3 + 0.01 sin(20 x)) are sampled on uniform and on i.i.d. uniform x with
Gaussian noise of relative size 1e-5, 1e-3 and 1e-2 (relative to the std of f
over [0, 1]; for exp to mean |f|).  The score is the relative MAE of f''' on
interior points, 0.05 <= x <= 0.95, mean |err| / mean |f'''|: all of them up
to n = 1000, else a fixed random subsample of 500 (200 with ``--quick``, which
also runs only sigma = 1e-3 and n = 200, 2000).

Compared, each tuned in hindsight against the truth (so the peers are given an
advantage the automatic choice does not have):

* ``ThirdDerivativeEstimator()`` with its defaults (noise-aware auto h, degree);
* the corrected scheme at the best fixed (h, degree): h on a geometric grid from
  8/n to 0.5, degree in {4, 6, 8, 10};
* ``scipy.signal.savgol_filter(deriv=3)`` (uniform x only), odd windows and
  polyorder 3..7;
* a quintic ``scipy.interpolate.UnivariateSpline`` with s = n sigma^2 * factor;
* ``derivative.dxdt`` -- first derivatives only, so chained three times: a
  quintic smoothing spline (s scanned as above) and then two interpolating
  quintic-spline passes (n <= 1000 only: it evaluates point by point);
* ``pynumdiff.polynomial_fit.savgoldiff`` -- also first derivatives only, chained
  three times, window and degree scanned (uniform x only; pynumdiff's
  ``splinediff`` works on any x but its knot search takes seconds per fit).

Coverage is the fraction of scored points with |err| <= 2 std, std from
``predict(return_std=True)``.  The full grid is n = 200, 1000, 1e4; n = 1e5
(``--big``) is left out by default because the auto fit and predict there take
about a minute each per case.  Cases run in ``--jobs`` processes (default 2).

Run:  python examples/noisy_study.py [--quick] [--big] [--jobs N]
"""

from __future__ import annotations

import argparse
import time
import warnings
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
from scipy.interpolate import UnivariateSpline
from scipy.signal import savgol_filter

from sph3learn import ThirdDerivativeEstimator
from sph3learn.local.window1d import corrected_1d

OUT = Path(__file__).resolve().parent / "output"
TWO_PI = 2 * np.pi
U = lambda x: (x - 0.5) / 0.1  # noqa: E731
PROBLEMS = {  # name: (f, f''')
    "sin": (lambda x: np.sin(TWO_PI * x), lambda x: -(TWO_PI**3) * np.cos(TWO_PI * x)),
    "exp": (np.exp, np.exp),
    "bump": (
        lambda x: np.exp(-(U(x) ** 2)),
        lambda x: 1e3 * (12 * U(x) - 8 * U(x) ** 3) * np.exp(-(U(x) ** 2)),
    ),
    "cubic+osc": (
        lambda x: x**3 + 0.01 * np.sin(20 * x),
        lambda x: 6.0 - 80.0 * np.cos(20 * x),
    ),
}
SIGMAS = (1e-5, 1e-3, 1e-2)
DEGREES = (4, 6, 8, 10)
SPLINE_FACTORS = np.geomspace(0.25, 4.0, 9)
PEERS = ("savgol", "spline", "derivative", "pynumdiff")
REP = ("sin", "iid", 1000, 1e-3)  # the plotted case


def scale(name: str) -> float:
    """Noise scale of a problem: std of f over [0, 1] (mean |f| for exp)."""
    f = PROBLEMS[name][0](np.linspace(0.0, 1.0, 10001))
    return float(np.mean(np.abs(f)) if name == "exp" else np.std(f))


def rel_mae(est: np.ndarray, true: np.ndarray) -> float:
    """Relative mean absolute error; inf for a non-finite estimate."""
    est = np.asarray(est, dtype=float)
    if not np.all(np.isfinite(est)):
        return float("inf")
    return float(np.mean(np.abs(est - true)) / np.mean(np.abs(true)))


def chain3(first, again, y: np.ndarray) -> np.ndarray:
    """Third derivative by three first-derivative passes: ``first`` smooths, ``again`` repeats."""
    return again(again(first(y)))


def peer_scans(x, y, idx, true, sigma, uniform):
    """Best relMAE of each peer over its scan, or a string saying why it was skipped."""
    n = len(x)
    res: dict[str, float | str] = {}

    def best(fn, grid):
        errs = []
        for g in grid:
            try:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    errs.append(rel_mae(fn(g)[idx], true))
            except Exception:  # noqa: BLE001 - a failing setting is just not a candidate
                errs.append(float("inf"))
        return min(errs) if np.isfinite(min(errs)) else "failed"

    wins = np.unique(np.geomspace(9, max(11, n // 2), 16).astype(int) | 1)
    if uniform:
        dx = x[1] - x[0]
        grid = [(w, p) for w in wins for p in range(3, 8) if w > p + 1]
        res["savgol"] = best(lambda g: savgol_filter(y, g[0], g[1], deriv=3, delta=dx), grid)
    else:
        res["savgol"] = "skip: uniform x only"
    s0 = n * sigma**2
    res["spline"] = best(
        lambda s: UnivariateSpline(x, y, k=5, s=s * s0).derivative(3)(x), SPLINE_FACTORS
    )
    try:
        from derivative import dxdt

        if n > 1000:
            res["derivative"] = "skip: n > 1000 (evaluates point by point, slow)"
        else:
            d = lambda v, s: np.asarray(dxdt(v, x, kind="spline", s=s, order=5, axis=0))  # noqa: E731
            res["derivative"] = best(
                lambda s: chain3(lambda v: d(v, s * s0), lambda v: d(v, 0.0), y),
                SPLINE_FACTORS[::2],
            )
    except ImportError as exc:
        res["derivative"] = f"skip: {exc}"
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # its CVXPY notice
            from pynumdiff.polynomial_fit import savgoldiff
        if not uniform:
            res["pynumdiff"] = "skip: savgoldiff needs uniform x (splinediff: seconds per fit)"
        else:
            p = lambda v, g: savgoldiff(v, x[1] - x[0], g[1], g[0], g[0])[1]  # noqa: E731
            grid = [(w, deg) for w in wins[::2] for deg in (3, 5)]
            res["pynumdiff"] = best(lambda g: chain3(lambda v: p(v, g), lambda v: p(v, g), y), grid)
    except ImportError as exc:
        res["pynumdiff"] = f"skip: {exc}"
    return res


def run_case(name: str, layout: str, n: int, rel: float, q_max: int, keep: bool = False) -> dict:
    """Score auto, the best fixed (h, degree) and the peers on one noisy sample."""
    f, f3 = PROBLEMS[name]
    key = [list(PROBLEMS).index(name), layout == "iid", n, SIGMAS.index(rel)]
    rng = np.random.default_rng([20240501, *key])
    x = np.linspace(0.0, 1.0, n) if layout == "uniform" else np.sort(rng.uniform(0.0, 1.0, n))
    sigma = rel * scale(name)
    y = f(x) + sigma * rng.standard_normal(n)
    idx = np.flatnonzero((x >= 0.05) & (x <= 0.95))
    if n > 1000 and len(idx) > q_max:
        idx = np.sort(rng.choice(idx, q_max, replace=False))
    q, true = x[idx], f3(x[idx])

    est = ThirdDerivativeEstimator().fit(x, y)
    auto, std = est.predict(q, return_std=True)
    hs = np.geomspace(8.0 / n, 0.5, 14)
    scan = np.array(
        [[rel_mae(corrected_1d(x, y[:, None], q, h, d).values[:, 0, 0], true) for h in hs]
         for d in DEGREES]
    )  # fmt: skip
    i, j = np.unravel_index(np.argmin(scan), scan.shape)
    row = dict(
        problem=name, layout=layout, n=n, sigma=rel, auto=rel_mae(auto, true),
        best=scan[i, j], best_h=hs[j], best_deg=DEGREES[i], h_auto=est.h_, deg_auto=est.degree_,
        noise_ratio=est.noise_std_ / sigma,
        coverage=float(np.mean(np.abs(auto - true) <= 2 * std)),
    )  # fmt: skip
    row["ratio"] = row["auto"] / row["best"]
    row.update(peer_scans(x, y, idx, true, sigma, layout == "uniform"))
    if keep:
        row.update(hs=hs, scan=scan, q=q, true=true, est=auto, std=std)
    return row


def fmt(v) -> str:
    """A relMAE (or a skip note) as a short table cell."""
    return f"{v:.2e}" if isinstance(v, float) else "-"


HEAD = ["problem", "x", "n", "sigma", "auto", "best fixed", "(h, deg)", "ratio", *PEERS, "cov"]


def cells(r: dict) -> list[str]:
    """One table row."""
    hd = f"({r['best_h']:.3g}, {r['best_deg']})"
    peers = [fmt(r[p]) for p in PEERS]
    return [r["problem"], r["layout"], str(r["n"]), f"{r['sigma']:.0e}", fmt(r["auto"]),
            fmt(r["best"]), hd, f"{r['ratio']:.2f}", *peers, f"{r['coverage']:.2f}"]  # fmt: skip


def summary(rows: list[dict]) -> list[str]:
    """Summary lines: ratio median and worst, uniform-x wins against peers, coverage range."""
    ratios = np.array([r["ratio"] for r in rows])
    worst = rows[int(np.argmax(ratios))]
    lines = [
        f"auto/best-fixed ratio: median {np.median(ratios):.2f} (target <= 1.5), worst "
        f"{ratios.max():.2f} (target <= 3) at {worst['problem']} {worst['layout']} "
        f"n={worst['n']} sigma={worst['sigma']:.0e}"
    ]
    wins = unbeatable = 0
    uni = [r for r in rows if r["layout"] == "uniform"]
    for r in uni:
        peers = {p: r[p] for p in PEERS if isinstance(r[p], float)}
        bp = min(peers, key=peers.get)
        ok = r["auto"] <= peers[bp]
        wins += ok
        # not even the best fixed (h, degree) in hindsight matches the peer there
        hopeless = not ok and r["best"] > peers[bp]
        unbeatable += hopeless
        lines.append(
            f"  uniform {r['problem']:9s} n={r['n']:<6d} sigma={r['sigma']:.0e}: auto "
            f"{r['auto']:.2e} vs best peer {bp} {peers[bp]:.2e} -> {'OK' if ok else 'LOSES'}"
            + (f" (best fixed {r['best']:.2e} loses too)" if hopeless else "")
        )
    lines.insert(1, f"auto at least as good as the best peer on {wins}/{len(uni)} uniform cases:")
    lines.append(
        f"of the {len(uni) - wins} lost, {unbeatable} are lost by the best fixed (h, degree) "
        "in hindsight too: no global setting of the scheme wins there"
    )
    cov = np.array([r["coverage"] for r in rows])
    lines.append(
        f"coverage of +-2 std (all four problems are smooth): {cov.min():.3f} .. {cov.max():.3f}"
        f", {np.mean((cov >= 0.8) & (cov <= 0.995)):.0%} of cases in [0.80, 0.995]; "
        f"mean {cov.mean():.3f}, median {np.median(cov):.3f} (nominal 0.954; on wide windows "
        "one case's coverage is one noise draw, see tests/test_bandwidth_noisy.py)"
    )
    return lines


def plots(r: dict) -> None:
    """Error versus h per degree (auto h marked) and the estimate with its 2 std band."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4))
    for d, errs in zip(DEGREES, r["scan"]):
        ax.loglog(r["hs"], errs, "o-", ms=3, label=f"degree {d}")
    ax.axvline(r["h_auto"], color="k", ls="--", label=f"auto h (degree {r['deg_auto']})")
    ax.plot(r["h_auto"], r["auto"], "k*", ms=10)
    ax.set(xlabel="h", ylabel="relative MAE of f'''", ylim=(r["best"] / 3, 1e2))
    ax.set_title("sin(2 pi x), i.i.d. x, n=1000, sigma=1e-3")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(OUT / "noisy_study_error_vs_h.png", dpi=120)
    fig, (ax, bx) = plt.subplots(2, 1, figsize=(6, 6), sharex=True)
    q, est, band = r["q"], r["est"], 2 * r["std"]
    ax.fill_between(q, est - band, est + band, alpha=0.3, label="auto +- 2 std")
    ax.plot(q, est, lw=1, label="auto estimate")
    ax.plot(q, r["true"], "k--", lw=1, label="true f'''")
    ax.set(ylabel="f'''", title=f"sin(2 pi x), i.i.d. x, n=1000: coverage {r['coverage']:.2f}")
    ax.legend(fontsize=8)
    bx.fill_between(q, -band, band, alpha=0.3, label="+- 2 std")
    bx.plot(q, est - r["true"], lw=1, label="error")
    bx.set(xlabel="x", ylabel="estimate - truth")
    bx.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(OUT / "noisy_study_band.png", dpi=120)
    plt.close("all")


def main(quick: bool = False, big: bool = False, jobs: int = 2) -> list[dict]:
    """Run the grid, print the table and summary, save the PNGs and the markdown table."""
    OUT.mkdir(exist_ok=True)
    ns = (200, 2000) if quick else (200, 1000, 10_000) + ((100_000,) if big else ())
    q_max, sigmas = (200, (1e-3,)) if quick else (500, SIGMAS)
    cases = [(p, lay, n, rel, q_max) for p in PROBLEMS for lay in ("uniform", "iid")
             for n in ns for rel in sigmas]  # fmt: skip
    t0 = time.time()
    with ProcessPoolExecutor(jobs) as pool:
        rep_job = pool.submit(run_case, *REP, q_max, True)
        rows = list(pool.map(run_case, *zip(*cases)))
        rep_full = rep_job.result()
    if REP not in [(r["problem"], r["layout"], r["n"], r["sigma"]) for r in rows]:
        rows.append({k: v for k, v in rep_full.items() if k not in ("hs", "scan", "q", "true")})
    table = [HEAD, *(cells(r) for r in rows)]
    widths = [max(len(row[c]) for row in table) for c in range(len(HEAD))]
    for row in table:
        print("  ".join(c.rjust(w) for c, w in zip(row, widths)))
    lines = summary(rows)
    print("\n".join(lines))
    skips = {f"{p}: {r[p]}" for r in rows for p in PEERS if isinstance(r[p], str)}
    print("peers skipped / failed:", "; ".join(sorted(skips)) or "none")
    plots(rep_full)
    md = ["| " + " | ".join(HEAD) + " |", "|" + "---|" * len(HEAD)]
    md += ["| " + " | ".join(c) + " |" for c in table[1:]]
    md += ["", *(f"- {ln.strip()}" for ln in lines)]
    (OUT / "noisy_study.md").write_text("# Noisy-data study\n\n" + "\n".join(md) + "\n")
    print(f"[{time.time() - t0:.0f} s]")

    for r in rows:  # checks on what must hold, not on the targets
        assert np.isfinite(r["auto"]), r
        assert 0.0 <= r["coverage"] <= 1.0, r
        if r["n"] >= 1000:
            assert abs(r["noise_ratio"] - 1) <= 0.3, (r["problem"], r["n"], r["noise_ratio"])
    return rows


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="n = 200, 2000; sigma = 1e-3")
    parser.add_argument("--big", action="store_true", help="also n = 1e5 (slow)")
    parser.add_argument("--jobs", type=int, default=2, help="worker processes")
    args = parser.parse_args()
    main(quick=args.quick, big=args.big, jobs=args.jobs)
