"""Small and odd inputs (issue 28): how many get an honest outcome.

Usage::

    python benchmarks/small_odd.py [--count 600] [--out benchmarks/results/small_odd.md]

Generates ``--count`` inputs with fixed seeds (recorded per case): few points
(4-40), a grid with a few random points added, clustered x, a gap, x rounded to
3 decimals, Student-t(2) noise, huge and tiny scales, duplicated x, and in 2-D
particles on a circle, an annulus and a filled square.  Each is fitted with the
defaults, predicted at 60 points inside the data and given its 95% interval.
Outcomes:

* ``refused``: a ``ValueError`` (a clear refusal);
* ``crash``: any other exception (a bare traceback);
* ``leak``: a NumPy or SciPy ``RuntimeWarning`` reached the caller;
* ``nonfinite``: a NaN or inf in the estimate or the band;
* ``confidently wrong``: relative mean error over 20% of the mean ``|f'''|``,
  the band holding the truth at fewer than 80% of the points, and no warning
  but the ends' zone;
* ``warned``: a warning other than the ends' (a doubt, a fact);
* ``ok``: the rest.
"""

from __future__ import annotations

import argparse
import json
import time
import warnings
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np

FUNCS = {
    "exp": (np.exp, np.exp),
    "sin3x+x": (lambda x: np.sin(3 * x) + x, lambda x: -27 * np.cos(3 * x)),
    "1/(1+x)": (lambda x: 1 / (1 + x), lambda x: -6 / (1 + x) ** 4),
    "x^4": (lambda x: x**4, lambda x: 24 * x),
}
KINDS = (
    "few", "grid+random", "clustered", "gap", "rounded", "heavy tails", "scale",
    "duplicates", "circle", "annulus", "square",
)  # fmt: skip


def make_case(i: int) -> dict[str, Any]:
    """Case ``i``: its kind, function, noise, data and truth (seed ``i``)."""
    rng = np.random.default_rng(i)
    kind = KINDS[i % len(KINDS)]
    name = list(FUNCS)[(i // len(KINDS)) % len(FUNCS)]
    f, f3 = FUNCS[name]
    sigma = [0.0, 1e-4, 1e-2][(i // (len(KINDS) * len(FUNCS))) % 3]
    scale = 1.0
    if kind in ("circle", "annulus", "square"):
        n = int(rng.integers(60, 400))
        t = rng.uniform(0, 2 * np.pi, n)
        r = {"circle": np.ones(n), "annulus": rng.uniform(0.5, 1.0, n)}.get(kind)
        X = (
            rng.uniform(-1, 1, (n, 2))
            if r is None
            else np.column_stack([r * np.cos(t), r * np.sin(t)])
        )
        y = X[:, 0] ** 3 + X[:, 1] + sigma * rng.normal(size=n)
        return {"kind": kind, "func": "x^3 + y", "sigma": sigma, "x": X, "y": y,
                "truth": lambda q: np.full(len(q), 6.0), "dim": 2}  # fmt: skip
    if kind == "few":
        x = np.sort(rng.uniform(0, 1, int(rng.integers(4, 41))))
    elif kind == "grid+random":
        x = np.sort(np.r_[np.linspace(0, 1, int(rng.integers(8, 30))), rng.uniform(0, 1, 3)])
    elif kind == "clustered":
        x = np.sort(np.r_[rng.normal(0.3, 0.02, 20), rng.normal(0.7, 0.02, 20), [0.0, 1.0]])
    elif kind == "gap":
        x = np.sort(np.r_[rng.uniform(0, 0.4, 40), rng.uniform(0.6, 1.0, 40)])
    elif kind == "rounded":
        x = np.unique(np.round(np.sort(rng.uniform(0, 1, int(rng.integers(30, 300)))), 3))
    elif kind == "duplicates":
        base = np.sort(rng.uniform(0, 1, int(rng.integers(20, 100))))
        x = np.sort(np.r_[base, base[::3]])
    else:
        x = np.sort(rng.uniform(0, 1, int(rng.integers(30, 300))))
    y = f(x)
    if kind == "heavy tails":
        y = y + max(sigma, 1e-4) * rng.standard_t(2, len(x))
    else:
        y = y + sigma * rng.normal(size=len(x))
    if kind == "scale":
        scale = float(10.0 ** rng.choice([-6, 6]))
    xs = x * scale
    return {"kind": kind, "func": name, "sigma": sigma, "x": xs, "y": y, "dim": 1,
            "truth": lambda q: f3(q / scale) / scale**3}  # fmt: skip


def run_case(case: dict[str, Any]) -> dict[str, Any]:
    """Fit, predict and interval of one case; its outcome."""
    from sph3learn import ThirdDerivativeEstimator

    x, y = case["x"], case["y"]
    out: dict[str, Any] = {k: case[k] for k in ("kind", "func", "sigma", "dim")}
    out["n"] = len(x)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            est = ThirdDerivativeEstimator().fit(x, y)
            if case["dim"] == 1:
                q = np.linspace(x.min(), x.max(), 60)
                Q = q
            else:
                Q = x[:: max(1, len(x) // 60)]
                q = Q
            p = est.predict(Q)
            lo, hi = est.predict_interval(Q)
        except ValueError as exc:
            out.update(outcome="refused", message=str(exc)[:160])
            return out
        except Exception as exc:  # noqa: BLE001 - counted
            out.update(outcome="crash", message=f"{type(exc).__name__}: {str(exc)[:140]}")
            return out
    leaks = [w for w in caught if issubclass(w.category, RuntimeWarning)]
    ours = [str(w.message)[:120] for w in caught if not issubclass(w.category, RuntimeWarning)]
    truth = case["truth"](q)
    scale = float(np.mean(np.abs(truth)))
    err = float(np.mean(np.abs(p - truth)) / scale)
    cover = float(np.mean((lo <= truth) & (truth <= hi)))
    doubts = [m for m in ours if "ends' zone" not in m]
    out.update(error=err, cover=cover, warnings=ours)
    if leaks:
        out.update(outcome="leak", message=str(leaks[0].message)[:120])
    elif not (np.all(np.isfinite(p)) and np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
        out.update(outcome="nonfinite")
    elif err > 0.2 and cover < 0.8 and not doubts:
        out.update(outcome="confidently wrong")
    elif doubts:
        out.update(outcome="warned")
    else:
        out.update(outcome="ok")
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--count", type=int, default=600)
    ap.add_argument("--out", default=str(Path(__file__).parent / "results" / "small_odd.md"))
    args = ap.parse_args()
    t0 = time.perf_counter()
    rows = []
    for i in range(args.count):
        row = run_case(make_case(i))
        row["seed"] = i
        rows.append(row)
    counts = Counter(r["outcome"] for r in rows)
    lines = [
        "# Small and odd inputs (issue 28): `python benchmarks/small_odd.py`",
        "",
        f"{len(rows)} generated inputs (seed = case number), {time.perf_counter() - t0:.0f} s.",
        "",
        "| outcome | count |",
        "|---|---|",
        *[f"| {k} | {counts.get(k, 0)} |" for k in (
            "ok", "warned", "refused", "confidently wrong", "crash", "leak", "nonfinite")],
        "",
        "| kind | ok | warned | refused | confidently wrong | crash / leak / nonfinite |",
        "|---|---|---|---|---|---|",
    ]  # fmt: skip
    for kind in KINDS:
        c = Counter(r["outcome"] for r in rows if r["kind"] == kind)
        bad = c["crash"] + c["leak"] + c["nonfinite"]
        lines.append(
            f"| {kind} | {c['ok']} | {c['warned']} | {c['refused']} | "
            f"{c['confidently wrong']} | {bad} |"
        )
    lines += ["", "## Cases not ok or warned or refused", ""]
    for r in rows:
        if r["outcome"] in ("confidently wrong", "crash", "leak", "nonfinite"):
            detail = r.get(
                "message", f"error {r.get('error', 0):.3g}, cover {r.get('cover', 0):.2f}"
            )
            lines.append(
                f"- seed {r['seed']}: {r['kind']}, {r['func']}, sigma {r['sigma']:g}, "
                f"n {r['n']}: {r['outcome']} ({detail})"
            )
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text("\n".join(lines) + "\n")
    Path(args.out).with_suffix(".json").write_text(json.dumps(rows, default=str, indent=1))
    print("\n".join(lines[:14]))
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
