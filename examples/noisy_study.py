"""Noisy-data study: sph3learn's automatic f''' against tuned settings and peers, interior and ends.

Problems on [0, 1]:

* white Gaussian noise of relative size 1e-5, 1e-3 and 1e-2 (relative to the std of
  f over [0, 1]; for exp to mean |f|) on uniform and on i.i.d. uniform x, for
  sin(2 pi x), exp(x), a Gaussian bump, x^3 + 0.01 sin(20 x) and a localized pulse,
  the KdV soliton 0.5 sech^2(0.5 (x - 0.5) / w) with w = 1/60 (the issue's soliton
  on [-30, 30] mapped to [0, 1]);
* a fine-then-coarse grid: 2/3 of the points on [0, 0.2), 1/3 on [0.2, 1] (spacing
  8x coarser), exp(-(x / 0.2)^2) (findiff's exp(-x^2) grid, scaled);
* heteroscedastic noise: sin(2 pi x), sd 1e-3 * 10^(x - 0.5) (rising 10x across);
* float32 data: x^3 + 0.01 sin(20 x) rounded to float32, no added noise;
* 1% gross outliers: sin(2 pi x), sd 1e-3, and 1% of the points moved by +-50 sd;
* many columns: k = 100 columns of sin(2 pi x), independent noise 1e-3, n <= 1000;
  every score is the median over the columns of the per-column score.

Each case is scored separately in the interior, 0.05 <= x <= 0.95, and at the
ends, x < 0.05 or x > 0.95: mean |err| over the region's points divided by mean
|f'''| over the interior (one scale for both regions: f''' of the bump and the
pulse is ~0 at the ends).  All points up to n = 1000 are scored, else a fixed
random subsample of 500 per region (200 with ``--quick``, which also runs only
sigma = 1e-3 and n = 200, 2000, the last with i.i.d. x only for the noise kinds of
the issue).

Compared (the tuned ones in hindsight against the truth, per region, so they are
given an advantage the automatic choice does not have):

* ``ThirdDerivativeEstimator()`` with its defaults (noise-aware auto h, degree);
* the corrected scheme at the best fixed global (h, degree): h on a geometric grid
  from 8/n to 0.5, degree in {4, 6, 8, 10};
* ``scipy.signal.savgol_filter(deriv=3)`` (uniform x only), odd windows and
  polyorder 3..7;
* a quintic ``scipy.interpolate.UnivariateSpline`` with s = n sigma^2 * factor;
* ``derivative.dxdt`` -- first derivatives only, so chained three times: a
  quintic smoothing spline (s scanned as above) and then two interpolating
  quintic-spline passes (n <= 1000 only: it evaluates point by point);
* ``pynumdiff.polynomial_fit.savgoldiff`` -- also first derivatives only, chained
  three times, window and degree scanned (uniform x only; pynumdiff's
  ``splinediff`` works on any x but its knot search takes seconds per fit);
* nprobust's ``lprobust`` (Calonico, Cattaneo and Farrell; PyPI ``nprobust``), NOT
  tuned: ``lprobust(y, x, eval=points, p=4, deriv=3, bwselect="mse-dpi")``, its own
  MSE-optimal bandwidth at each point, and its plain p = 4 estimate (``tau.us``).
  It costs ~25 ms per point at n = 1e3 and ~0.25 s at n = 1e4, so it is evaluated
  at 42 of the scored points (30 interior, 12 at the ends; 10 + 6 with
  ``--quick``), and at most 9 columns of the k = 100 case.  ``auto@np`` is auto's
  score at the same points and columns: the comparison with nprobust uses that.
  Without nprobust installed the peer is skipped with a note.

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
G = lambda x: x / 0.2  # noqa: E731
A_PULSE = 0.5 * 60.0  # 0.5 / w, w = 1/60


def pulse_f3(x):
    """f''' of 0.5 sech^2(a (x - 0.5)): 4 a^3 sech^2 tanh (2 - 3 tanh^2)."""
    t = np.tanh(A_PULSE * (x - 0.5))
    return 4.0 * A_PULSE**3 * (1 - t**2) * t * (2 - 3 * t**2)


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
    "pulse": (lambda x: 0.5 / np.cosh(A_PULSE * (x - 0.5)) ** 2, pulse_f3),
    "gauss": (
        lambda x: np.exp(-(G(x) ** 2)),
        lambda x: 125.0 * (12 * G(x) - 8 * G(x) ** 3) * np.exp(-(G(x) ** 2)),
    ),
}
BASE = ("sin", "exp", "bump", "cubic+osc", "pulse")  # white noise on uniform and i.i.d. x
SMOOTH = ("sin", "exp", "bump", "cubic+osc")  # the noise-estimate check
LAYOUTS = ("uniform", "iid", "fine-coarse")
KINDS = ("white", "hetero", "outliers", "float32", "k100")
SIGMAS = (1e-5, 1e-3, 1e-2)
DEGREES = (4, 6, 8, 10)
SPLINE_FACTORS = np.geomspace(0.25, 4.0, 9)
PEERS = ("savgol", "spline", "derivative", "pynumdiff", "nprobust")
TUNED = PEERS[:4]
REGIONS = ("interior", "ends")
K_COLS, PEER_COLS = 100, 9  # the many-columns case; peers and nprobust run on PEER_COLS
NP_MAX_N = 20_000  # nprobust's duplicate count is O(n^2) in Python: skipped above
Z95 = 1.959963984540054  # the two-sided 95% normal quantile
REP = ("sin", "iid", 1000, 1e-3, "white")  # the plotted case


def scale(name: str) -> float:
    """Noise scale of a problem: std of f over [0, 1] (mean |f| for exp)."""
    f = PROBLEMS[name][0](np.linspace(0.0, 1.0, 10001))
    return float(np.mean(np.abs(f)) if name == "exp" else np.std(f))


def f3_scale(name: str) -> float:
    """Error scale of a problem, for both regions: mean |f'''| over the interior."""
    return float(np.mean(np.abs(PROBLEMS[name][1](np.linspace(0.05, 0.95, 20001)))))


def rel_err(est, true: np.ndarray, denom: float) -> float:
    """Median over columns of mean |err| / denom; inf for a non-finite estimate."""
    est = np.asarray(est, dtype=float)
    est = est[:, None] if est.ndim == 1 else est
    if est.size == 0 or not np.all(np.isfinite(est)):
        return float("inf")
    return float(np.median(np.mean(np.abs(est - true[:, None]), axis=0)) / denom)


def chain3(first, again, y: np.ndarray) -> np.ndarray:
    """Third derivative by three first-derivative passes: ``first`` smooths, ``again`` repeats."""
    return again(again(first(y)))


def nprobust_f3(x: np.ndarray, y: np.ndarray, points: np.ndarray) -> tuple[np.ndarray, ...]:
    """nprobust's plain p = 4 estimate of f''' at ``points``, its own MSE-optimal h at each,
    and its robust bias-corrected interval (centre ``tau.bc``, half-width ``1.96 se.rb``).

    ``Estimate`` is an ndarray (``nprobust`` 0.5.0) or a DataFrame (``nprobust-pkg``);
    its columns are eval, h, b, N, tau.us, tau.bc, se.us, se.rb.
    """
    from nprobust import lprobust

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = lprobust(y, x, eval=points, p=4, deriv=3, bwselect="mse-dpi")
    table = np.asarray(res.Estimate, dtype=float)
    return table[:, 4], table[:, 1], table[:, 5], Z95 * table[:, 7]


def pick(ix: np.ndarray, m: int) -> np.ndarray:
    """``m`` evenly spread entries of ``ix`` (its first and last included), or all of it."""
    if len(ix) <= m:
        return ix
    return ix[np.unique(np.linspace(0, len(ix) - 1, m).round().astype(int))]


def peer_scans(x, y, q_idx, truth, denom, sigma, uniform, np_pos, np_points):
    """Per region: best score of each tuned peer over its scan, nprobust's score, or a skip note.

    ``y`` is (n, c); ``q_idx[reg]`` the scored sample indices, ``np_pos[reg]`` the
    positions (within the region) at which nprobust is evaluated.
    """
    n, ncol = y.shape
    res: dict[str, dict] = {reg: {} for reg in REGIONS}

    def put(peer, value):
        for reg in REGIONS:
            res[reg][peer] = value if isinstance(value, str) else value[reg]

    def best(fn, grid):
        errs = {reg: [] for reg in REGIONS}
        for g in grid:
            try:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    est = np.column_stack([fn(g, y[:, c]) for c in range(ncol)])
                for reg in REGIONS:
                    errs[reg].append(rel_err(est[q_idx[reg]], truth[reg], denom))
            except Exception:  # noqa: BLE001 - a failing setting is just not a candidate
                for reg in REGIONS:
                    errs[reg].append(float("inf"))
        return {reg: min(e) if np.isfinite(min(e)) else "failed" for reg, e in errs.items()}

    wins = np.unique(np.geomspace(9, max(11, n // 2), 16).astype(int) | 1)
    if uniform:
        dx = x[1] - x[0]
        grid = [(w, p) for w in wins for p in range(3, 8) if w > p + 1]
        put("savgol", best(lambda g, v: savgol_filter(v, g[0], g[1], deriv=3, delta=dx), grid))
    else:
        put("savgol", "skip: uniform x only")
    s0 = n * sigma**2
    put(
        "spline",
        best(lambda s, v: UnivariateSpline(x, v, k=5, s=s * s0).derivative(3)(x), SPLINE_FACTORS),
    )
    try:
        from derivative import dxdt

        if n > 1000:
            put("derivative", "skip: n > 1000 (evaluates point by point, slow)")
        else:
            d = lambda v, s: np.asarray(dxdt(v, x, kind="spline", s=s, order=5, axis=0))  # noqa: E731
            put(
                "derivative",
                best(
                    lambda s, v: chain3(lambda u: d(u, s * s0), lambda u: d(u, 0.0), v),
                    SPLINE_FACTORS[::2],
                ),
            )
    except ImportError as exc:
        put("derivative", f"skip: {exc}")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # its CVXPY notice
            from pynumdiff.polynomial_fit import savgoldiff
        if not uniform:
            put("pynumdiff", "skip: savgoldiff needs uniform x (splinediff: seconds per fit)")
        else:
            p = lambda v, g: savgoldiff(v, x[1] - x[0], g[1], g[0], g[0])[1]  # noqa: E731
            grid = [(w, deg) for w in wins[::2] for deg in (3, 5)]
            put(
                "pynumdiff",
                best(lambda g, v: chain3(lambda u: p(u, g), lambda u: p(u, g), v), grid),
            )
    except ImportError as exc:
        put("pynumdiff", f"skip: {exc}")
    np_seconds, np_h = 0.0, np.array([])
    try:
        import nprobust  # noqa: F401
    except ImportError as exc:
        put("nprobust", f"skip: not installed ({exc}); pip install nprobust")
    else:
        if n > NP_MAX_N:
            put("nprobust", f"skip: n > {NP_MAX_N} (O(n^2) duplicate count, minutes per fit)")
        else:
            t0 = time.perf_counter()
            try:
                cols = [nprobust_f3(x, y[:, c], np_points) for c in range(ncol)]
                est = np.column_stack([c[0] for c in cols])
                np_h = np.concatenate([c[1] for c in cols])
                centre = np.column_stack([c[2] for c in cols])
                half = np.column_stack([c[3] for c in cols])
                split = len(np_pos["interior"])
                for reg, sl in zip(REGIONS, (slice(0, split), slice(split, None))):
                    tr = truth[reg][np_pos[reg]][:, None]
                    res[reg]["nprobust"] = rel_err(est[sl], tr[:, 0], denom)
                    res[reg]["np_rbc_cov"] = float(np.mean(np.abs(centre[sl] - tr) <= half[sl]))
                    res[reg]["np_rbc_half"] = half[sl]
            except Exception as exc:  # noqa: BLE001 - a failing peer is reported, not fatal
                put("nprobust", f"failed: {type(exc).__name__}: {exc}")
            np_seconds = time.perf_counter() - t0
    return res, np_seconds, np_h


def sample(name, layout, n, rel, kind, rng):
    """x, y (n, c) and the nominal noise sd of one case."""
    f = PROBLEMS[name][0]
    if layout == "uniform":
        x = np.linspace(0.0, 1.0, n)
    elif layout == "iid":
        x = np.sort(rng.uniform(0.0, 1.0, n))
    else:  # fine-coarse: 2/3 of the points on [0, 0.2), the rest on [0.2, 1]
        nf = 2 * n // 3
        fine = np.linspace(0.0, 0.2, nf, endpoint=False)
        x = np.concatenate([fine, np.linspace(0.2, 1.0, n - nf)])
    sigma = rel * scale(name)
    clean = f(x)
    if kind == "float32":
        y = clean.astype(np.float32).astype(np.float64)
        sigma = float(np.std(y - clean)) or 1e-12
    elif kind == "k100":
        y = clean[:, None] + sigma * rng.standard_normal((n, K_COLS))
    else:
        sd = sigma * 10.0 ** (x - 0.5) if kind == "hetero" else sigma
        y = clean + sd * rng.standard_normal(n)
        if kind == "outliers":
            j = rng.choice(n, n // 100, replace=False)
            y[j] += 50.0 * sigma * rng.choice([-1.0, 1.0], len(j))
    return x, y.reshape(n, -1), sigma


def fitted_h(est) -> float:
    """The fitted h as one number (the median of a profile or of per-column choices)."""
    try:
        return float(est.h_)
    except (TypeError, ValueError):
        return float(np.median(np.asarray(est.scheme_.h, dtype=float)))


def run_case(name, layout, n, rel, kind, q_max, np_counts, keep=False) -> dict:
    """Score auto, the best fixed (h, degree) and the peers on one case, per region."""
    f3 = PROBLEMS[name][1]
    key = [list(PROBLEMS).index(name), LAYOUTS.index(layout), n]
    key += [SIGMAS.index(rel) if rel in SIGMAS else len(SIGMAS)]
    key += [KINDS.index(kind)] if kind != "white" else []  # the first study's draws unchanged
    rng = np.random.default_rng([20240501, *key])
    x, y, sigma = sample(name, layout, n, rel, kind, rng)
    ends = (x < 0.05) | (x > 0.95)
    q_idx = {"interior": np.flatnonzero(~ends), "ends": np.flatnonzero(ends)}
    for reg, ix in q_idx.items():
        if n > 1000 and len(ix) > q_max:
            q_idx[reg] = np.sort(rng.choice(ix, q_max, replace=False))
    order = np.concatenate([q_idx[reg] for reg in REGIONS])
    at = {"interior": slice(0, len(q_idx["interior"])), "ends": slice(len(q_idx["interior"]), None)}
    q = x[order]
    truth = {reg: f3(x[q_idx[reg]]) for reg in REGIONS}
    denom = f3_scale(name)

    t0 = time.perf_counter()
    est = ThirdDerivativeEstimator().fit(x, y if kind == "k100" else y[:, 0])
    auto, std = est.predict(q, return_std=True)
    t_auto = time.perf_counter() - t0
    auto, std = auto.reshape(len(q), -1), std.reshape(len(q), -1)
    lower, upper = (b.reshape(len(q), -1) for b in est.predict_interval(q))
    hs = np.geomspace(8.0 / n, 0.5, 14)
    scan = np.full((2, len(DEGREES), len(hs)), np.inf)
    for i, d in enumerate(DEGREES):
        for j, h in enumerate(hs):
            try:
                vals = corrected_1d(x, y, q, h, d).values[:, 0, :]
            except Exception:  # noqa: BLE001 - e.g. too few points in a window: not a candidate
                continue
            for r, reg in enumerate(REGIONS):
                scan[r, i, j] = rel_err(vals[at[reg]], truth[reg], denom)
    # nprobust's points: spread over each region (the ends: half on each side)
    pos_end = np.arange(len(q_idx["ends"]))
    left = pos_end[x[q_idx["ends"]] < 0.5]
    right = pos_end[x[q_idx["ends"]] >= 0.5]
    m_int, m_end = np_counts
    np_pos = {
        "interior": pick(np.arange(len(q_idx["interior"])), m_int),
        "ends": np.concatenate([pick(left, m_end // 2), pick(right, m_end - m_end // 2)]),
    }
    np_points = np.concatenate([x[q_idx[reg]][np_pos[reg]] for reg in REGIONS])
    ycols = y[:, :PEER_COLS]
    peers, np_seconds, np_h = peer_scans(
        x, ycols, q_idx, truth, denom, sigma, layout == "uniform", np_pos, np_points
    )
    noise = np.median(np.atleast_1d(est.noise_std_))
    label = "f32" if kind == "float32" else f"{rel:.0e}"
    label += {"hetero": " het", "outliers": " out", "k100": f" k{K_COLS}"}.get(kind, "")
    row = dict(
        problem=name, layout=layout, n=n, sigma=rel, kind=kind, label=label, h_auto=fitted_h(est),
        deg_auto=est.degree_, noise_ratio=noise / sigma, t_auto=t_auto, np_seconds=np_seconds,
        np_calls=len(np_points) * ycols.shape[1], np_h=np_h,
    )  # fmt: skip
    for r, reg in enumerate(REGIONS):
        i, j = np.unravel_index(np.argmin(scan[r]), scan[r].shape)
        a, s, tr = auto[at[reg]], std[at[reg]], truth[reg]
        lo, hi = lower[at[reg]], upper[at[reg]]
        half = {"np_rbc_half": None, "np_rbc_cov": None} | peers[reg]
        np_half = half.pop("np_rbc_half")
        ours = 0.5 * (hi - lo)[np_pos[reg], :PEER_COLS]
        row[reg] = dict(
            auto=rel_err(a, tr, denom), best=scan[r, i, j], best_h=hs[j], best_deg=DEGREES[i],
            auto_np=rel_err(a[np_pos[reg], :PEER_COLS], tr[np_pos[reg]], denom),
            coverage=float(np.mean(np.abs(a - tr[:, None]) <= 2 * s)),
            int_cov=float(np.mean((tr[:, None] >= lo) & (tr[:, None] <= hi))),
            int_len=None if np_half is None else float(np.median(ours / np_half)), **half,
        )  # fmt: skip
        row[reg]["ratio"] = row[reg]["auto"] / row[reg]["best"]
    if keep:
        sl = at["interior"]
        row.update(hs=hs, scan=scan[0], q=q[sl], true=truth["interior"], est=auto[sl, 0],
                   std=std[sl, 0], lower=lower[sl, 0], upper=upper[sl, 0])  # fmt: skip
    return row


def fmt(v) -> str:
    """A score (or a skip note) as a short table cell."""
    return f"{v:.2e}" if isinstance(v, float) else "-"


HEAD = ["problem", "x", "n", "noise", "auto", "best fixed", "(h, deg)", "ratio", *PEERS]
HEAD += ["auto@np", "cov", "int cov"]


def cells(r: dict, reg: str) -> list[str]:
    """One table row for one region."""
    s = r[reg]
    hd = f"({s['best_h']:.3g}, {s['best_deg']})"
    return [r["problem"], r["layout"], str(r["n"]), r["label"], fmt(s["auto"]), fmt(s["best"]),
            hd, f"{s['ratio']:.2f}", *(fmt(s[p]) for p in PEERS), fmt(s["auto_np"]),
            f"{s['coverage']:.2f}", f"{s['int_cov']:.2f}"]  # fmt: skip


def case_name(r: dict) -> str:
    return f"{r['problem']} {r['layout']} n={r['n']} {r['label']}"


def region_summary(rows: list[dict], reg: str) -> list[str]:
    """Ratio median and worst, wins against nprobust and against the tuned peers."""
    ratios = np.array([r[reg]["ratio"] for r in rows])
    worst = rows[int(np.argmax(ratios))]
    lines = [
        f"{reg}: auto/best-fixed ratio: median {np.median(ratios):.2f} (target <= 1.2), worst "
        f"{ratios.max():.2f} (target <= 3) at {case_name(worst)}"
    ]
    with_np = [r for r in rows if isinstance(r[reg]["nprobust"], float)]
    if with_np:
        beat = [r for r in with_np if r[reg]["auto_np"] <= r[reg]["nprobust"]]
        lost = [r for r in with_np if r[reg]["auto_np"] > r[reg]["nprobust"]]
        q = np.array([r[reg]["auto_np"] / r[reg]["nprobust"] for r in with_np])
        lines.append(
            f"{reg}: auto at least as accurate as nprobust (its own mse-dpi h, p=4) on "
            f"{len(beat)}/{len(with_np)} cases (target: all in the interior, 90% at the ends); "
            f"auto/nprobust median {np.median(q):.2f}, range {q.min():.2g} .. {q.max():.2g}"
        )
        lines += [
            f"  {reg} lost to nprobust: {case_name(r)}: auto {r[reg]['auto_np']:.2e} vs "
            f"nprobust {r[reg]['nprobust']:.2e}"
            for r in lost
        ]
    else:
        lines.append(f"{reg}: nprobust not run (see the skip notes)")
    wins = unbeatable = 0
    uni = [r for r in rows if r["layout"] == "uniform"]
    losses = []
    for r in uni:
        s = r[reg]
        peers = {p: s[p] for p in TUNED if isinstance(s[p], float)}
        bp = min(peers, key=peers.get)
        ok = s["auto"] <= peers[bp]
        wins += ok
        # not even the best fixed (h, degree) in hindsight matches the peer there
        hopeless = not ok and s["best"] > peers[bp]
        unbeatable += hopeless
        if not ok:
            losses.append(
                f"  {reg} uniform {r['problem']:9s} n={r['n']:<6d} {r['label']:10s}: auto "
                f"{s['auto']:.2e} vs best tuned peer {bp} {peers[bp]:.2e} -> LOSES"
                + (f" (best fixed {s['best']:.2e} loses too)" if hopeless else "")
            )
    lines.append(
        f"{reg}: auto at least as good as the best tuned peer on {wins}/{len(uni)} uniform cases; "
        f"of the {len(uni) - wins} lost, {unbeatable} are lost by the best fixed (h, degree) "
        "in hindsight too: no global setting of the scheme wins there"
    )
    return lines + losses


def summary(rows: list[dict]) -> list[str]:
    """Summary lines per region, then coverage and nprobust's cost."""
    lines = region_summary(rows, "interior") + region_summary(rows, "ends")
    white = [r for r in rows if r["kind"] == "white" and r["problem"] in SMOOTH]
    cov = {reg: np.array([r[reg]["coverage"] for r in white]) for reg in REGIONS}
    lines.append(
        "coverage of +-2 std (white noise, the four smooth problems; nominal 0.954; on wide "
        "windows one case's coverage is one noise draw, see tests/test_bandwidth_noisy.py): "
        + "; ".join(
            f"{reg} {c.min():.3f} .. {c.max():.3f}, {np.mean((c >= 0.8) & (c <= 0.995)):.0%} "
            f"of cases in [0.80, 0.995], mean {c.mean():.3f}, median {np.median(c):.3f}"
            for reg, c in cov.items()
        )
    )
    icov = {reg: np.array([r[reg]["int_cov"] for r in white]) for reg in REGIONS}
    lines.append(
        "coverage of predict_interval (95%, bias-corrected; one draw per case, see "
        "benchmarks/coverage_quick.py for pooled draws): "
        + "; ".join(
            f"{reg} median {np.median(c):.3f}, {np.mean((c >= 0.9) & (c <= 0.98)):.0%} of cases "
            f"in [0.90, 0.98], min {c.min():.3f}"
            for reg, c in icov.items()
        )
    )
    for reg in REGIONS:
        with_np = [r for r in rows if r[reg].get("int_len") is not None]
        if with_np:
            ln = np.array([r[reg]["int_len"] for r in with_np])
            nc = np.array([r[reg]["np_rbc_cov"] for r in with_np])
            lines.append(
                f"{reg}: interval length / nprobust's RBC interval at its points: median "
                f"{np.median(ln):.2f}, max {ln.max():.2f} (target <= 1.5); nprobust RBC "
                f"coverage there: median {np.median(nc):.2f}"
            )
    timed = [r for r in rows if r["np_seconds"] > 0]
    if timed:
        per = {}
        for r in timed:
            per.setdefault(r["n"], []).append(r["np_seconds"] / r["np_calls"])
        lines.append(
            f"nprobust cost: {sum(r['np_seconds'] for r in timed):.0f} s in total; per evaluation "
            "point (median): "
            + ", ".join(f"n={n}: {1e3 * np.median(v):.0f} ms" for n, v in sorted(per.items()))
            + f"; its h ranges {min(r['np_h'].min() for r in timed):.3g} .. "
            f"{max(r['np_h'].max() for r in timed):.3g}"
        )
    lines.append(
        "auto fit + predict (median s): "
        + ", ".join(
            f"n={n}: {np.median([r['t_auto'] for r in rows if r['n'] == n]):.2f}"
            for n in sorted({r["n"] for r in rows})
        )
    )
    return lines


def plots(r: dict) -> None:
    """Error versus h per degree (auto h marked) and the estimate with its 2 std band."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    s = r["interior"]
    fig, ax = plt.subplots(figsize=(6, 4))
    for d, errs in zip(DEGREES, r["scan"]):
        ax.loglog(r["hs"], errs, "o-", ms=3, label=f"degree {d}")
    ax.axvline(r["h_auto"], color="k", ls="--", label=f"auto h (degree {r['deg_auto']})")
    ax.plot(r["h_auto"], s["auto"], "k*", ms=10)
    ax.set(xlabel="h", ylabel="relative MAE of f''' (interior)", ylim=(s["best"] / 3, 1e2))
    ax.set_title("sin(2 pi x), i.i.d. x, n=1000, sigma=1e-3")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(OUT / "noisy_study_error_vs_h.png", dpi=120)
    fig, (ax, bx) = plt.subplots(2, 1, figsize=(6, 6), sharex=True)
    q, est, band = r["q"], r["est"], 2 * r["std"]
    ax.fill_between(q, r["lower"], r["upper"], alpha=0.2, color="C2",
                    label="predict_interval (95%)")  # fmt: skip
    ax.fill_between(q, est - band, est + band, alpha=0.3, label="auto +- 2 std")
    ax.plot(q, est, lw=1, label="auto estimate")
    ax.plot(q, r["true"], "k--", lw=1, label="true f'''")
    ax.set(ylabel="f'''", title=f"sin(2 pi x), i.i.d. x, n=1000: coverage {s['coverage']:.2f} "
           f"(+-2 std), {s['int_cov']:.2f} (interval)")  # fmt: skip
    ax.legend(fontsize=8)
    bx.fill_between(q, -band, band, alpha=0.3, label="+- 2 std")
    bx.plot(q, est - r["true"], lw=1, label="error")
    bx.set(xlabel="x", ylabel="estimate - truth")
    bx.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(OUT / "noisy_study_band.png", dpi=120)
    plt.close("all")


def case_list(quick: bool, big: bool) -> list[tuple]:
    """(problem, layout, n, sigma, kind) of every case."""
    ns = (200, 2000) if quick else (200, 1000, 10_000) + ((100_000,) if big else ())
    sigmas = (1e-3,) if quick else SIGMAS
    lays = ("uniform", "iid")
    cases = [(p, lay, n, s, "white") for p in BASE for lay in lays for n in ns for s in sigmas]
    cases += [("gauss", "fine-coarse", n, s, "white") for n in ns for s in sigmas]
    extra = [(lay, n) for lay in lays for n in ns if not quick or n < 1000 or lay == "iid"]
    cases += [("sin", lay, n, 1e-3, k) for k in ("hetero", "outliers") for lay, n in extra]
    cases += [("cubic+osc", lay, n, 0.0, "float32") for lay, n in extra]
    cases += [("sin", "uniform", n, 1e-3, "k100") for n in ns if n <= 1000]
    return cases


def main(quick: bool = False, big: bool = False, jobs: int = 2) -> list[dict]:
    """Run the grid, print the tables and summary, save the PNGs and the markdown tables."""
    OUT.mkdir(exist_ok=True)
    q_max, np_counts = (200, (10, 6)) if quick else (500, (30, 12))
    cases = [(*c, q_max, np_counts) for c in case_list(quick, big)]
    cases.sort(key=lambda c: -c[2] * (K_COLS if c[4] == "k100" else 1))  # longest first
    t0 = time.time()
    with ProcessPoolExecutor(jobs) as pool:
        rep_job = pool.submit(run_case, *REP, q_max, np_counts, True)
        rows = list(pool.map(run_case, *zip(*cases)))
        rep_full = rep_job.result()
    key = lambda r: (r["problem"], r["layout"], r["n"], r["sigma"], r["kind"])  # noqa: E731
    if REP not in [key(r) for r in rows]:
        rows.append({k: v for k, v in rep_full.items() if k not in ("hs", "scan", "q", "true")})
    order = [(p, lay, k) for k in KINDS for p in PROBLEMS for lay in LAYOUTS]
    rows.sort(key=lambda r: (order.index(key(r)[:2] + key(r)[4:]), r["n"], r["sigma"]))
    md = ["# Noisy-data study", ""]
    for reg in REGIONS:
        table = [HEAD, *(cells(r, reg) for r in rows)]
        widths = [max(len(row[c]) for row in table) for c in range(len(HEAD))]
        print(f"\n{reg} ({'0.05 <= x <= 0.95' if reg == 'interior' else 'x < 0.05 or x > 0.95'}):")
        for row in table:
            print("  ".join(c.rjust(w) for c, w in zip(row, widths)))
        md += [f"## {reg}", "", "| " + " | ".join(HEAD) + " |", "|" + "---|" * len(HEAD)]
        md += ["| " + " | ".join(c) + " |" for c in table[1:]] + [""]
    lines = summary(rows)
    print()
    print("\n".join(lines))
    skips = {f"{p}: {r[reg][p]}" for r in rows for reg in REGIONS for p in PEERS
             if isinstance(r[reg][p], str)}  # fmt: skip
    print("peers skipped / failed:", "; ".join(sorted(skips)) or "none")
    plots(rep_full)
    md += ["## summary", "", *(f"- {ln.strip()}" for ln in lines)]
    (OUT / "noisy_study.md").write_text("\n".join(md) + "\n")
    print(f"[{time.time() - t0:.0f} s]")

    for r in rows:  # checks on what must hold, not on the targets
        for reg in REGIONS:
            assert np.isfinite(r[reg]["auto"]), (case_name(r), reg, r[reg])
            assert 0.0 <= r[reg]["coverage"] <= 1.0, r
        if r["n"] >= 1000 and r["kind"] == "white" and r["problem"] in SMOOTH:
            assert abs(r["noise_ratio"] - 1) <= 0.3, (case_name(r), r["noise_ratio"])
    return rows


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="n = 200, 2000; sigma = 1e-3")
    parser.add_argument("--big", action="store_true", help="also n = 1e5 (slow)")
    parser.add_argument("--jobs", type=int, default=2, help="worker processes")
    args = parser.parse_args()
    main(quick=args.quick, big=args.big, jobs=args.jobs)
