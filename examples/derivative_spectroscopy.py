"""Derivative spectroscopy: third-derivative spectra + PLS regression, h tuned by CV.

Synthetic absorbance spectra on a non-uniform wavelength grid (denser in the
blue): a narrow analyte band at 550 nm whose height is the concentration to
predict, an overlapping interferent band at 570 nm, a broad background band, a
random offset-and-slope baseline and noise.  The spectra to predict come from
"another instrument" whose baselines also curve (a random quadratic term).
The third derivative removes any quadratic baseline exactly and shrinks broad
bands by the cube of their width, which is why it is used in analytical
chemistry.

:class:`sph3learn.ThirdDerivativeTransformer` (weights built once, applied as a
sparse product) feeds :class:`sklearn.cross_decomposition.PLSRegression` in a
:class:`~sklearn.pipeline.Pipeline`; :class:`~sklearn.model_selection.GridSearchCV`
tunes the smoothing length ``h`` (nm) with the number of PLS components.  The
same search on the raw spectra is the baseline: it fits the training spectra as
well, but the unseen baseline curvature ruins its predictions.  The CV score
rises with ``h`` and flattens above about 16 nm: larger windows smooth the
noise, and PLS, being linear, still separates the bands.  With ``h="auto"`` in
the pipeline, the search over PLS components makes the automatic choice once
per fold: the transformer caches it, since it depends on the training rows only.

Run:  python examples/derivative_spectroscopy.py [--quick]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
from sklearn.cross_decomposition import PLSRegression
from sklearn.model_selection import GridSearchCV
from sklearn.pipeline import Pipeline

from sph3learn import ThirdDerivativeTransformer


def band(wl: np.ndarray, centre: float, width: float) -> np.ndarray:
    return np.exp(-0.5 * ((wl - centre) / width) ** 2)


def make_spectra(
    n: int, rng: np.random.Generator, curvature: float = 0.0
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Wavelengths, spectra (n, 301) and concentrations; baselines curve by ``curvature``."""
    wl = 450.0 + 250.0 * np.linspace(0.0, 1.0, 301) ** 1.4  # nm, spacing 0.2 -> 1.2 nm
    conc = rng.uniform(0.0, 1.0, n)
    s = (wl - 575.0) / 125.0
    X = (
        conc[:, None] * band(wl, 550.0, 6.0)
        + rng.uniform(0.0, 1.0, (n, 1)) * band(wl, 570.0, 12.0)
        + rng.uniform(0.0, 3.0, (n, 1)) * band(wl, 600.0, 60.0)
        + rng.normal(0.0, 1.0, (n, 3)) @ np.stack([np.ones_like(s), s, curvature * s**2])
        + 1e-3 * rng.standard_normal((n, len(wl)))
    )
    return wl, X, conc


def main(quick: bool = False) -> float:
    rng = np.random.default_rng(11)
    wl, X_train, y_train = make_spectra(100 if quick else 300, rng)
    _, X_test, y_test = make_spectra(100, rng, curvature=1.0)
    n_comp = [1, 2, 3, 4, 6]
    pipe = Pipeline([("d3", ThirdDerivativeTransformer(x=wl, degree=4)), ("pls", PLSRegression())])
    grid = {"d3__h": [4.0, 8.0, 16.0] if quick else [2.0, 4.0, 8.0, 16.0, 24.0, 32.0, 48.0]}
    grid["pls__n_components"] = n_comp
    start = time.perf_counter()
    search = GridSearchCV(pipe, grid, cv=3).fit(X_train, y_train)
    elapsed = time.perf_counter() - start
    raw = GridSearchCV(PLSRegression(), {"n_components": n_comp}, cv=3).fit(X_train, y_train)
    r2, r2_raw = search.score(X_test, y_test), raw.score(X_test, y_test)
    cv_raw = raw.best_score_
    best = search.best_params_
    print(
        f"{len(X_train)} + {len(X_test)} spectra x {len(wl)} wavelengths "
        f"(step {np.diff(wl).min():.2f}-{np.diff(wl).max():.2f} nm); grid search {elapsed:.1f} s"
    )
    print(
        f"third derivative + PLS: h = {best['d3__h']} nm, "
        f"{best['pls__n_components']} components, CV R^2 = {search.best_score_:.4f}, "
        f"test R^2 = {r2:.4f}"
    )
    print(
        f"raw spectra + PLS:      {raw.best_params_['n_components']} components, "
        f"CV R^2 = {cv_raw:.4f}, test R^2 = {r2_raw:.4f}"
    )
    res = search.cv_results_
    by_h = {
        h: max(sc for hh, sc in zip(res["param_d3__h"], res["mean_test_score"]) if hh == h)
        for h in grid["d3__h"]
    }
    print("CV R^2 by h (best n_components):", ", ".join(f"{h:g}: {v:.4f}" for h, v in by_h.items()))
    assert r2 > 0.99 and r2_raw < 0.9, (r2, r2_raw)
    # h="auto" inside the search: the transformer's choice depends on the training rows
    # only, so it is made once per fold and reused for every n_components candidate
    auto = Pipeline([("d3", ThirdDerivativeTransformer(x=wl)), ("pls", PLSRegression())])
    start = time.perf_counter()
    one = ThirdDerivativeTransformer(x=wl).fit(X_train)
    single = time.perf_counter() - start
    start = time.perf_counter()
    auto_search = GridSearchCV(auto, {"pls__n_components": n_comp}, cv=3).fit(X_train, y_train)
    auto_elapsed = time.perf_counter() - start
    fits = 3 * len(n_comp) + 1
    print(
        f"h='auto' in the pipeline: {fits} fits in {auto_elapsed:.2f} s, against {single:.2f} s "
        f"for one automatic choice (made once per fold, not per fit); h = {one.h_:.3g} nm, "
        f"test R^2 = {auto_search.score(X_test, y_test):.4f}"
    )
    assert auto_elapsed < 0.5 * fits * single, (auto_elapsed, single)
    save_plot(wl, X_test[:5], search.best_estimator_.named_steps["d3"].transform(X_test[:5]))
    return r2


def save_plot(wl: np.ndarray, X: np.ndarray, D: np.ndarray) -> None:
    from matplotlib.figure import Figure

    fig = Figure(figsize=(7, 5), layout="constrained")
    top, bottom = fig.subplots(2, 1, sharex=True)
    top.plot(wl, X.T)
    top.set_ylabel("absorbance")
    bottom.plot(wl, D.T)
    bottom.set_ylabel("d^3 A / d wl^3")
    bottom.set_xlabel("wavelength [nm]")
    out = Path(__file__).parent / "output"
    out.mkdir(exist_ok=True)
    fig.savefig(out / "derivative_spectroscopy.png", dpi=110)


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer spectra and a smaller grid")
    main(parser.parse_args().quick)
