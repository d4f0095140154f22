"""Every invalid input of the public API, its exception type and its message.

:data:`CASES` is the single source of truth: the test below evaluates each
``call`` and checks the exception type and that the message matches ``pattern``
(``re.search``); ``docs/bad_input.md`` is rendered from the same table by

    python tests/test_bad_input_table.py        # rewrites docs/bad_input.md

and :func:`test_docs_table_is_in_sync` fails when the two drift apart.

CLI rows expect an exit status (``exit 1``: bad input, one stderr line
``sph3learn: error: ...``; ``exit 2``: bad command-line syntax, argparse's usage
lines then the error line) and match the pattern against stderr; bare file
names refer to small CSV files written by :func:`make_namespace`
(``good.csv`` holds columns ``t, f, s``; ``bool.csv`` holds ``t, f, b``
with ``b`` boolean; ``dates.csv`` holds ``d, f`` with ISO dates ``d``;
``baddate.csv`` and ``nodate.csv`` are it with one bad or empty date;
``euro.csv`` uses ``;`` and decimal commas; ``dup.csv`` has two ``f`` columns).
"""

from __future__ import annotations

import contextlib
import io
import re
import sys
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from sklearn.exceptions import NotFittedError

from sph3learn import ThirdDerivativeEstimator, ThirdDerivativeTransformer, fields, third_derivative
from sph3learn.cli import main

DOC = Path(__file__).resolve().parents[1] / "docs" / "bad_input.md"
NF = "NotFittedError"

# (face, what is wrong, call, exception, message pattern)
# fmt: off
CASES: list[tuple[str, str, str, str, str]] = [
    ("estimator param", "unknown scheme", "E(scheme='euler').fit(x, y)", "ValueError", r"unknown scheme 'euler'; choose one of corrected, trapezoid, simpson, cspm"),  # noqa: E501
    ("estimator param", "h not a number", "E(h='big').fit(x, y)", "ValueError", r"h must be a positive number or 'auto' .*got 'big'"),  # noqa: E501
    ("estimator param", "h a bool", "E(h=True).fit(x, y)", "ValueError", r"h must be a positive number or 'auto' .*got True"),  # noqa: E501
    ("estimator param", "h a list", "E(h=[0.1]).fit(x, y)", "ValueError", r"h must be a positive number or 'auto' .*got \[0.1\]"),  # noqa: E501
    ("estimator param", "h <= 0", "E(h=-1.0).fit(x, y)", "ValueError", r"h must be a positive finite number, got -1.0"),  # noqa: E501
    ("estimator param", "h = 0", "E(h=0.0).fit(x, y)", "ValueError", r"h must be a positive finite number, got 0.0"),  # noqa: E501
    ("estimator param", "h NaN", "E(h=float('nan')).fit(x, y)", "ValueError", r"h must be a positive finite number, got nan"),  # noqa: E501
    ("estimator param", "h inf", "E(h=float('inf')).fit(x, y)", "ValueError", r"h must be a positive finite number, got inf"),  # noqa: E501
    ("estimator param", "degree < 3", "E(degree=2).fit(x, y)", "ValueError", r"degree must be between 3 and 15 for a third derivative, got 2"),  # noqa: E501
    ("estimator param", "degree > 15", "E(degree=16).fit(x, y)", "ValueError", r"degree must be between 3 and 15 for a third derivative, got 16"),  # noqa: E501
    ("estimator param", "degree a float", "E(degree=4.0).fit(x, y)", "ValueError", r"degree must be an integer or 'auto', got 4.0"),  # noqa: E501
    ("estimator param", "degree a string", "E(degree='high').fit(x, y)", "ValueError", r"degree must be an integer or 'auto', got 'high'"),  # noqa: E501
    ("estimator param", "degree a bool", "E(degree=True).fit(x, y)", "ValueError", r"degree must be an integer or 'auto', got True"),  # noqa: E501
    ("estimator param", "unknown window", "E(window='box').fit(x, y)", "ValueError", r"unknown window 'box'; choose one of"),  # noqa: E501
    ("estimator param", "unknown boundary", "E(boundary='wrap').fit(x, y)", "ValueError", r"unknown boundary 'wrap'; choose one of raise, corrected"),  # noqa: E501
    ("estimator param", "unknown derivative_kernel", "E(derivative_kernel='fd').fit(x, y)", "ValueError", r"unknown derivative_kernel 'fd'; choose one of"),  # noqa: E501
    ("estimator param", "unknown nan_policy", "E(nan_policy='drop').fit(x, y)", "ValueError", r"unknown nan_policy 'drop'; choose one of raise, omit"),  # noqa: E501
    ("estimator param", "n_jobs = 0", "E(n_jobs=0).fit(x, y)", "ValueError", r"n_jobs must be None or a non-zero integer, got 0"),  # noqa: E501
    ("estimator param", "n_jobs a float", "E(n_jobs=2.5).fit(x, y)", "ValueError", r"n_jobs must be None or a non-zero integer, got 2.5"),  # noqa: E501
    ("estimator param", "rtol < 0", "E(rtol=-1).fit(x, y)", "ValueError", r"rtol must be a finite number >= 0, got -1"),  # noqa: E501
    ("estimator param", "rtol NaN", "E(rtol=float('nan')).fit(x, y)", "ValueError", r"rtol must be a finite number >= 0, got nan"),  # noqa: E501
    ("estimator param", "rtol a string", "E(rtol='a').fit(x, y)", "TypeError", r"rtol must be a number, got str 'a'"),  # noqa: E501
    ("estimator param", "derivative not integers", "E(derivative=(3.7, 0)).fit(x, y)", "ValueError", r"derivative must be a tuple of non-negative integers summing to 3 \(a third partial\), got \(3.7, 0\)"),  # noqa: E501
    ("estimator param", "derivative (1, 2) on 1-D data", "E(derivative=(1, 2)).fit(x, y)", "ValueError", r"derivative=\(1, 2\): 1-D data have only d3/dx3, \(3,\)"),  # noqa: E501
    ("estimator fit", "X a scalar", "E().fit(1.0, y)", "ValueError", r"X must be an array of points, got a scalar"),  # noqa: E501
    ("estimator fit", "X 3-D", "E().fit(np.zeros((20, 1, 1)), y)", "ValueError", r"X must have shape \(n,\) or \(n, d\), got shape \(20, 1, 1\)"),  # noqa: E501
    ("estimator fit", "X empty", "E().fit([], [])", "ValueError", r"X is empty: at least one point is needed"),  # noqa: E501
    ("estimator fit", "2-D X, all points equal", "E().fit(np.zeros((20, 2)), y)", "ValueError", r"too few particles: a degree-3 fit in 2 dimensions needs at least 10 distinct points, got 1"),  # noqa: E501
    ("estimator fit", "X with 0 features", "E().fit(np.zeros((20, 0)), y)", "ValueError", r"X has 0 feature"),  # noqa: E501
    ("estimator fit", "X holds NaN", "E().fit(np.where(x > 0.5, np.nan, x), y)", "ValueError", r"X contains NaN \(first at row 10\)"),  # noqa: E501
    ("estimator fit", "X holds inf", "E().fit(np.where(x > 0.5, np.inf, x), y)", "ValueError", r"X contains inf \(first at row 10\)"),  # noqa: E501
    ("estimator fit", "X non-numeric", "E().fit(['a'] * 20, y)", "ValueError", r"X must be numeric; it holds non-numeric values"),  # noqa: E501
    ("estimator fit", "X complex", "E().fit(x + 1j, y)", "ValueError", r"X must be real"),  # noqa: E501
    ("estimator fit", "X masked", "E().fit(np.ma.array(x, mask=x > 0.5), y)", "ValueError", r"X is a masked array with 10 masked entries \(first at row 10\); positions cannot be missing"),  # noqa: E501
    ("estimator fit", "X datetimes of shape (n, 2)", "E().fit(np.stack([pd.date_range('2024', periods=20).to_numpy()] * 2, axis=1), y)", "ValueError", r"datetime or timedelta X must be one-dimensional, got shape \(20, 2\)"),  # noqa: E501
    ("estimator fit", "X integers beyond 2**53 collapse", "E().fit(2**62 + np.arange(20), y)", "ValueError", r"float64 loses the precision of X: its 20 distinct integers become 1 distinct float64 values"),  # noqa: E501
    ("estimator fit", "X span beyond 1e40 (or below 1e-40)", "E().fit(x * 1e60, y)", "ValueError", r"the span of X, 1e\+60, is outside \[1e-40, 1e\+40\]"),  # noqa: E501
    ("estimator fit", "h below 1e-40", "E(h=5e-324, degree=4).fit(x, y)", "ValueError", r"h=5e-324 is below 1e-40, the smallest smoothing length whose kernel powers"),  # noqa: E501
    ("estimator fit", "y beyond 1e150 (or below 1e-150)", "E().fit(x, y * 1e200)", "ValueError", r"the largest \|y\| is 1e\+200, outside \[1e-150, 1e\+150\] \(or 0\)"),  # noqa: E501
    ("estimator fit", "y a scalar", "E().fit(x, 1.0)", "ValueError", r"y must be an array of length 20, got a scalar"),  # noqa: E501
    ("estimator fit", "y of another length", "E().fit(x, y[:-1])", "ValueError", r"length mismatch: X has 20 points but y has 19 values"),  # noqa: E501
    ("estimator fit", "y 3-D", "E().fit(x, np.zeros((20, 1, 1)))", "ValueError", r"y must have shape \(n,\) or \(n, k\), got shape \(20, 1, 1\)"),  # noqa: E501
    ("estimator fit", "y with 0 columns", "E().fit(x, np.zeros((20, 0)))", "ValueError", r"y has 0 columns"),  # noqa: E501
    ("estimator fit", "y holds NaN", "E().fit(x, np.where(x > 0.5, np.nan, y))", "ValueError", r"y contains NaN \(first at row 10\).*nan_policy='omit'"),  # noqa: E501
    ("estimator fit", "y holds inf", "E().fit(x, np.where(x > 0.5, np.inf, y))", "ValueError", r"y contains inf \(first at row 10\)"),  # noqa: E501
    ("estimator fit", "y non-numeric", "E().fit(x, ['a'] * 20)", "ValueError", r"y must be numeric; it holds non-numeric values"),  # noqa: E501
    ("estimator fit", "y complex", "E().fit(x, y + 1j)", "ValueError", r"y must be real"),  # noqa: E501
    ("estimator fit", "y masked (masked = NaN), nan_policy='raise'", "E().fit(x, np.ma.array(y, mask=x > 0.5))", "ValueError", r"y contains NaN \(first at row 10\).*nan_policy='omit'"),  # noqa: E501
    ("estimator fit", "y all NaN, nan_policy='omit'", "E(nan_policy='omit').fit(x, np.full(20, np.nan))", "ValueError", r"y is NaN at every row: nothing left to fit"),  # noqa: E501
    ("estimator fit", "df not shaped like y", "E(scheme='cspm').fit(x, y, df=np.zeros((20, 2)))", "ValueError", r"df must have the shape of y, \(20,\), got \(20, 2\)"),  # noqa: E501
    ("estimator fit", "d2f of another length", "E(scheme='cspm').fit(x, y, d2f=np.zeros(19))", "ValueError", r"length mismatch: X has 20 points but d2f has 19 values"),  # noqa: E501
    ("estimator fit", "fewer than degree+1 distinct x", "E(h=0.5, degree=6).fit(x[:5], y[:5])", "ValueError", r"too few particles: a degree-6 corrected fit needs at least 7 distinct x values, got 5"),  # noqa: E501
    ("estimator fit", "duplicates leave too few distinct x", "E(h=0.5, degree=3).fit([0, 0, 1, 1, 1], [0, 0, 1, 1, 1])", "ValueError", r"a third derivative needs at least 4 distinct x values; got 2 \(5 samples\)"),  # noqa: E501
    ("estimator fit", "three points", "E().fit([0.0, 1.0, 2.0], [0.0, 1.0, 8.0])", "ValueError", r"a third derivative needs at least 4 distinct x values; got 3$"),  # noqa: E501
    ("estimator fit", "h a time span, x numeric", "E(h='300ms').fit(x, y)", "ValueError", r"h is a time span \(0.3 s\), but x is not time"),  # noqa: E501
    ("estimator fit", "unit with numeric X", "E(unit='min').fit(x, y)", "ValueError", r"unit='min' applies to time X .*leave unit=None"),  # noqa: E501
    ("estimator fit", "unknown unit", "E(unit='month').fit(x, y)", "ValueError", r"unknown unit 'month'; use a pandas timedelta unit"),  # noqa: E501
    ("estimator predict", "query inside a gap", "E(h=0.5, degree=4).fit(np.r_[x, x + 10], np.r_[y, y]).predict([5.0])", "ValueError", r"1 of 1 queries lie in a gap of the data: x=5 \(query 0\) has no particle within h=0.5, inside the gap from 1 to 10 \(width 9\)"),  # noqa: E501
    ("estimator fit", "too few particles for h='auto'", "E().fit(x[:3], y[:3])", "ValueError", r"a third derivative needs at least 4 distinct x values; got 3"),  # noqa: E501
    ("estimator fit", "one particle, gridded scheme", "E(scheme='trapezoid', h=0.1).fit([0.0], [1.0])", "ValueError", r"too few particles: (scheme='trapezoid' needs at least 2, got 1|n_samples=1)"),  # noqa: E501
    ("estimator fit", "h='auto' gridded off a grid", "E(scheme='simpson').fit(x**2, y)", "ValueError", r"h='auto' for scheme='simpson' needs particles on a uniform grid"),  # noqa: E501
    ("estimator predict", "not fitted", "E().predict(x)", NF, r"not fitted yet"),
    ("estimator predict", "query outside [min x, max x]", "fitted.predict([1.5])", "ValueError", r"1 query point\(s\) lie outside the fitted data range.*does not extrapolate"),  # noqa: E501
    ("estimator predict", "1-D X after a 2-D fit", "fitted2.predict([0.5, 0.5])", "ValueError", r"X is 1-D \(shape \(2,\)\) but the estimator was fitted with 2 features. Reshape your data"),  # noqa: E501
    ("estimator predict", "2-D query outside the bounding box", "fitted2.predict([[0.5, 1.5]])", "ValueError", r"outside the fitted data range"),  # noqa: E501
    ("estimator fit", "2-D X on a circle", "E().fit(np.c_[np.cos(np.arange(300) / 7), np.sin(np.arange(300) / 7)], np.zeros(300))", "ValueError", r"the 300 distinct particles in 2-D lie on a curve or surface: a cubic in the 2 coordinates vanishes on them"),  # noqa: E501
    ("estimator fit", "3-D X on a plane", "E().fit(np.c_[np.random.default_rng(0).uniform(size=(200, 2)), np.zeros(200)], np.zeros(200))", "ValueError", r"the 200 distinct particles in 3-D all have the same coordinate 2"),  # noqa: E501
    ("fields", "axis not an integer", "fields.derivative(np.zeros((20, 20)), axis=1.0)", "ValueError", r"axis must be an integer, got 1.0 \(float\)"),  # noqa: E501
    ("CLI", "--level without --std", "cli('good.csv', '--x', 't', '--y', 'f', '--level', '0.9')", "exit 1", r"--level 0.9 sets the confidence level of --std's interval; pass --std as well"),  # noqa: E501
    ("estimator predict", "2-D query in a hole of the cloud", "E(h=0.2, degree=3).fit(np.c_[np.cos(np.arange(200) / 32), np.sin(np.arange(200) / 32)] * (1 + 0.05 * (np.arange(200) % 5))[:, None], np.zeros(200)).predict([[0.0, 0.0]])", "ValueError", r"1 query point\(s\) lie farther from every fitted particle than the neighbourhood radius 0.2; first is X\[0\], 1 from the nearest particle. sph3learn does not extrapolate"),  # noqa: E501
    ("estimator predict", "datetime query after a numeric fit", "fitted.predict(pd.date_range('2024', periods=2))", "ValueError", r"X holds datetimes but the estimator was fitted on numbers; pass queries of the same kind"),  # noqa: E501
    ("estimator fit", "2-D X, derivative not a third partial", "E(derivative=(2, 2)).fit(np.random.default_rng(0).uniform(size=(50, 2)), np.zeros(50))", "ValueError", r"derivative must be 2 non-negative integers summing to 3"),  # noqa: E501
    ("estimator predict", "query NaN", "fitted.predict([np.nan])", "ValueError", r"X contains NaN \(first at row 0\)"),  # noqa: E501
    ("estimator predict", "query with 2 features", "fitted.predict(np.zeros((3, 2)))", "ValueError", r"X has 2 features, but the estimator was fitted with 1 features"),  # noqa: E501
    ("estimator predict", "no queries", "fitted.predict([])", "ValueError", r"X is empty"),
    ("estimator predict", "scalar query", "fitted.predict(0.5)", "ValueError", r"X must be an array of points, got a scalar"),  # noqa: E501
    ("estimator predict", "non-numeric query", "fitted.predict(['a'])", "ValueError", r"X must be numeric"),  # noqa: E501
    ("estimator predict", "singular neighbourhood", "E(degree=3, h=0.1).fit([0, 1e-9, 2e-9, 3e-9, 1], [0, 0, 0, 0, 1]).predict([0.0, 1.0])", "ValueError", r"the degree-3 local fit at query \d .* is singular even with all 5 particles"),  # noqa: E501
    ("estimator predict", "return_std with CSPM", "E(scheme='cspm', h=0.2).fit(x, y).predict(x, return_std=True)", "ValueError", r"return_std is not available for scheme='cspm'"),  # noqa: E501
    ("estimator predict", "stencil node not a particle", "E(scheme='trapezoid').fit(x, y).predict([0.5013])", "ValueError", r"scheme='trapezoid' needs f at the stencil nodes of query 0 .* not fitted particles"),  # noqa: E501
    ("estimator predict", "stencil off the data, boundary='raise'", "E(scheme='simpson').fit(x, y).predict([0.0])", "ValueError", r"boundary='corrected' to fall back"),  # noqa: E501
    ("estimator predict", "order above degree", "fitted.predict_derivatives(x, orders=(5,))", "ValueError", r"derivative order 5 exceeds degree 4"),  # noqa: E501
    ("estimator predict", "orders not integers", "fitted.predict_derivatives(x, orders=(1.5,))", "ValueError", r"orders must be non-negative integers, got \(1.5,\)"),  # noqa: E501
    ("estimator predict", "orders negative", "fitted.predict_derivatives(x, orders=(-1,))", "ValueError", r"orders must be non-negative integers, got \(-1,\)"),  # noqa: E501
    ("estimator predict", "orders empty", "fitted.predict_derivatives(x, orders=())", "ValueError", r"orders is empty: pass at least one derivative order"),  # noqa: E501
    ("estimator predict", "predict_derivatives of CSPM", "E(scheme='cspm', h=0.2).fit(x, y, df=3 * x**2, d2f=6 * x).predict_derivatives(x)", "ValueError", r"predict_derivatives needs scheme='corrected'"),  # noqa: E501
    ("estimator score", "no test point inside the range", "fitted.score([2.0], [1.0])", "ValueError", r"score: no point of X lies inside the fitted data range"),  # noqa: E501
    ("third_derivative", "not a Series/DataFrame", "third_derivative(np.zeros(5))", "TypeError", r"obj must be a pandas Series or DataFrame, got ndarray"),  # noqa: E501
    ("third_derivative", "no rows", "third_derivative(pd.Series([], dtype=float))", "ValueError", r"obj has no rows"),  # noqa: E501
    ("third_derivative", "complex samples", "third_derivative(pd.Series(y + 1j, index=x))", "ValueError", r"Complex data not supported: column 0 must be real"),  # noqa: E501
    ("third_derivative", "x names no column", "third_derivative(pd.DataFrame({'a': y}), x='t')", "ValueError", r"no column 't' in obj to use as x; columns are a"),  # noqa: E501
    ("third_derivative", "x a label with a Series", "third_derivative(pd.Series(y), x='t')", "ValueError", r"x='t' is a single value: pass coordinates \(one per row\), or a column label"),  # noqa: E501
    ("third_derivative", "x column name twice", "third_derivative(pd.DataFrame(np.c_[x, x, y], columns=['t', 't', 'f']), x='t')", "ValueError", r"column 't' appears 2 times in obj; rename the copies"),  # noqa: E501
    ("third_derivative", "x masked", "third_derivative(pd.Series(y), x=np.ma.array(x, mask=x > 0.5))", "ValueError", r"x is a masked array with masked entries"),  # noqa: E501
    ("third_derivative", "integer index beyond 2**53", "third_derivative(pd.Series(y, index=2**62 + np.arange(20)))", "ValueError", r"float64 loses the precision of the index: its 20 distinct integers become 1"),  # noqa: E501
    ("third_derivative", "string index", "third_derivative(pd.Series(y, index=[str(i) for i in range(20)]))", "ValueError", r"the index must be numeric, datetime, timedelta or period to serve as x; .*\(pass x=...\)"),  # noqa: E501
    ("third_derivative", "bool index", "third_derivative(pd.Series([1.0, 2.0], index=[True, False]))", "ValueError", r"the index must be numeric, datetime, timedelta or period"),  # noqa: E501
    ("third_derivative", "x of another length", "third_derivative(pd.Series(y), x=x[:5])", "ValueError", r"length mismatch: obj has 20 rows but x has 5"),  # noqa: E501
    ("third_derivative", "x 2-D", "third_derivative(pd.Series(y), x=np.zeros((20, 2)))", "ValueError", r"x must be one-dimensional, got shape \(20, 2\)"),  # noqa: E501
    ("third_derivative", "index holds NaN", "third_derivative(pd.Series(y, index=np.where(x > 0.5, np.nan, x)))", "ValueError", r"the index contains NaN, NaT or inf \(first at row 10\)"),  # noqa: E501
    ("third_derivative", "unit with numeric x", "third_derivative(pd.Series(y, index=x), unit='s')", "ValueError", r"unit='s' applies to datetime, timedelta or period coordinates only"),  # noqa: E501
    ("third_derivative", "unknown unit", "third_derivative(pd.Series(y, index=pd.date_range('2024', periods=20, freq='s')), unit='parsec')", "ValueError", r"unknown unit 'parsec'"),  # noqa: E501
    ("third_derivative", "non-numeric column", "third_derivative(pd.DataFrame({'a': ['q'] * 20}, index=x))", "ValueError", r"column 'a' must be numeric"),  # noqa: E501
    ("third_derivative", "NaN, nan_policy='raise'", "third_derivative(pd.Series(np.where(x > 0.5, np.nan, y), index=x))", "ValueError", r"column 0 contains NaN \(first at row 10\).*nan_policy='omit'"),  # noqa: E501
    ("third_derivative", "all NaN, nan_policy='omit'", "third_derivative(pd.Series(np.full(20, np.nan), index=x), nan_policy='omit')", "ValueError", r"column 0 is NaN at every row: nothing left to fit"),  # noqa: E501
    ("third_derivative", "inf sample", "third_derivative(pd.Series(np.where(x > 0.5, np.inf, y), index=x))", "ValueError", r"column 0 contains inf \(first at row 10\)"),  # noqa: E501
    ("third_derivative", "unknown nan_policy", "third_derivative(pd.Series(y, index=x), nan_policy='x')", "ValueError", r"unknown nan_policy 'x'"),  # noqa: E501
    ("third_derivative", "bad h", "third_derivative(pd.Series(y, index=x), h=-1)", "ValueError", r"h must be a positive finite number, got -1"),  # noqa: E501
    ("third_derivative", "bad degree", "third_derivative(pd.Series(y, index=x), degree=2)", "ValueError", r"degree must be between 3 and 15"),  # noqa: E501
    ("third_derivative", "bad window", "third_derivative(pd.Series(y, index=x), window='box')", "ValueError", r"unknown window 'box'"),  # noqa: E501
    ("third_derivative", "bad scheme (fixed h, degree)", "third_derivative(pd.Series(y, index=x), scheme='box', h=0.3, degree=4)", "ValueError", r"unknown scheme 'box'"),  # noqa: E501
    ("third_derivative", "bad boundary (fixed h, degree)", "third_derivative(pd.Series(y, index=x), boundary='bogus', h=0.3, degree=4)", "ValueError", r"unknown boundary 'bogus'"),  # noqa: E501
    ("third_derivative", "x span beyond 1e40 (fixed h, degree)", "third_derivative(pd.Series(y, index=x * 1e60), h=3e59, degree=4)", "ValueError", r"the span of x, 1e\+60, is outside \[1e-40, 1e\+40\]"),  # noqa: E501
    ("third_derivative", "n_jobs = 0 (fixed h, degree)", "third_derivative(pd.Series(y, index=x), n_jobs=0, h=0.3, degree=4)", "ValueError", r"n_jobs must be None or a non-zero integer, got 0"),  # noqa: E501
    ("third_derivative", "derivative (1, 2) (fixed h, degree)", "third_derivative(pd.Series(y, index=x), derivative=(1, 2), h=0.3, degree=4)", "ValueError", r"derivative=\(1, 2\): 1-D data have only d3/dx3"),  # noqa: E501
    ("third_derivative", "rtol a string", "third_derivative(pd.Series(y, index=x), rtol='a')", "TypeError", r"rtol must be a number, got str 'a'"),  # noqa: E501
    ("third_derivative", "too few rows", "third_derivative(pd.Series(y[:3], index=x[:3]), h=0.3, degree=4)", "ValueError", r"too few particles: a third derivative needs at least 4 distinct x values; got 3"),  # noqa: E501
    ("third_derivative", "unknown estimator keyword", "third_derivative(pd.Series(y, index=x), hh=1)", "TypeError", r"unexpected keyword argument 'hh'"),  # noqa: E501
    ("transformer", "X 1-D", "T().fit(y)", "ValueError", r"Expected 2D array, got 1D array"),  # noqa: E501
    ("transformer", "fewer than 4 columns", "T().fit(np.zeros((2, 3)))", "ValueError", r"too few features: a third derivative needs at least 4 .* got n_features = 3"),  # noqa: E501
    ("transformer", "x of another length", "T(x=x[:5]).fit(np.zeros((2, 20)))", "ValueError", r"x has 5 coordinates but X has n_features = 20 columns"),  # noqa: E501
    ("transformer", "x 2-D", "T(x=np.zeros((20, 2))).fit(np.zeros((2, 20)))", "ValueError", r"x must be one-dimensional, got shape \(20, 2\)"),  # noqa: E501
    ("transformer", "x holds NaN", "T(x=np.where(x > 0.5, np.nan, x)).fit(np.zeros((2, 20)))", "ValueError", r"x contains NaN \(first at row 10\)"),  # noqa: E501
    ("transformer", "x_out outside x", "T(x=x, x_out=[2.0]).fit(np.zeros((2, 20)))", "ValueError", r"1 query point\(s\) lie outside .* x_out\[0\]"),  # noqa: E501
    ("transformer", "x_out empty", "T(x=x, x_out=[]).fit(np.zeros((2, 20)))", "ValueError", r"x_out is empty: pass at least one coordinate"),  # noqa: E501
    ("transformer", "X masked (masked = NaN), nan_policy='raise'", "T().fit(np.ma.array(np.zeros((2, 20)), mask=np.eye(2, 20, dtype=bool)))", "ValueError", r"X contains NaN \(first at row 0, column 0\)"),  # noqa: E501
    ("transformer", "X holds inf", "T().fit(np.where(x > 0.5, np.inf, y)[None, :])", "ValueError", r"(Input X contains infinity|X contains inf)"),  # noqa: E501
    ("transformer", "X holds NaN, nan_policy='raise'", "T().fit(np.where(x > 0.5, np.nan, y)[None, :])", "ValueError", r"X contains NaN \(first at row 0, column 10\).*nan_policy='omit'"),  # noqa: E501
    ("transformer", "every row NaN, 'omit'", "T(nan_policy='omit').fit(np.where(x > 0.5, np.nan, y)[None, :])", "ValueError", r"every row of X contains NaN: no complete row to fit h from"),  # noqa: E501
    ("transformer", "X non-numeric", "T().fit([['a'] * 20])", "ValueError", r"could not convert string to float"),  # noqa: E501
    ("transformer", "unknown nan_policy", "T(nan_policy='x').fit(y[None, :])", "ValueError", r"unknown nan_policy 'x'"),  # noqa: E501
    ("transformer", "bad h", "T(h=-1).fit(y[None, :])", "ValueError", r"h must be a positive finite number"),  # noqa: E501
    ("transformer", "bad degree", "T(degree=1).fit(y[None, :])", "ValueError", r"degree must be between 3 and 15"),  # noqa: E501
    ("transformer", "bad scheme", "T(scheme='q').fit(y[None, :])", "ValueError", r"unknown scheme 'q'"),  # noqa: E501
    ("transformer", "transform before fit", "T().transform(y[None, :])", NF, r"not fitted yet"),
    ("transformer", "transform with other n_features", "T(h=5.0, degree=4).fit(y[None, :]).transform(y[None, :5])", "ValueError", r"X has 5 features, but ThirdDerivativeTransformer is expecting 20"),  # noqa: E501
    ("transformer", "wrong input_features length", "T(h=5.0, degree=4).fit(y[None, :]).get_feature_names_out(['a'])", "ValueError", r"input_features should have length equal to number of features \(20\), got 1"),  # noqa: E501
    ("CLI", "missing input file", "cli('missing.csv', '--x', 't')", "exit 1", r"cannot read '.*missing.csv': no such file"),  # noqa: E501
    ("CLI", "empty file", "cli('empty.csv', '--x', 't')", "exit 1", r"cannot read '.*empty.csv': No columns to parse"),  # noqa: E501
    ("CLI", "not UTF-8 text", "cli('binary.csv', '--x', 't')", "exit 1", r"cannot read '.*binary.csv': 'utf-8' codec can't decode"),  # noqa: E501
    ("CLI", "no --x", "cli('good.csv')", "exit 2", r"the following arguments are required: --x"),  # noqa: E501
    ("CLI", "unknown option", "cli('good.csv', '--x', 't', '--bogus')", "exit 2", r"unrecognized arguments: --bogus"),  # noqa: E501
    ("CLI", "x column missing", "cli('good.csv', '--x', 'zz')", "exit 1", r"no column 'zz' in '.*good.csv'; columns are t, f, s"),  # noqa: E501
    ("CLI", "y column missing", "cli('good.csv', '--x', 't', '--y', 'zz')", "exit 1", r"no column 'zz' in"),  # noqa: E501
    ("CLI", "non-numeric y column", "cli('good.csv', '--x', 't', '--y', 's')", "exit 1", r"column 's' has a non-numeric value 'a' at row 0"),  # noqa: E501
    ("CLI", "non-numeric, non-date x column", "cli('good.csv', '--x', 's', '--y', 'f')", "exit 1", r"column 's' has a non-numeric value 'a' at row 0"),  # noqa: E501
    ("CLI", "output column exists", "cli('good.csv', '--x', 't', '--y', 'f', '--suffix', '')", "exit 1", r"output column 'f' already exists; choose another --suffix"),  # noqa: E501
    ("CLI", "NaN in y", "cli('nan.csv', '--x', 't')", "exit 1", r"column 'f' contains NaN \(first at row 10\)"),  # noqa: E501
    ("CLI", "too few rows", "cli('few.csv', '--x', 't', '--h', '0.3', '--degree', '4')", "exit 1", r"too few particles: a third derivative needs at least 4 distinct x values"),  # noqa: E501
    ("CLI", "bad --h", "cli('good.csv', '--x', 't', '--h', '-1')", "exit 2", r"argument --h: h must be a positive finite number"),  # noqa: E501
    ("CLI", "bad --degree", "cli('good.csv', '--x', 't', '--degree', '2')", "exit 2", r"argument --degree: degree must be between 3 and 15 for a third derivative, got 2"),  # noqa: E501
    ("CLI", "--degree not an integer", "cli('good.csv', '--x', 't', '--degree', '4.5')", "exit 2", r"argument --degree: degree: cannot read '4.5'"),  # noqa: E501
    ("CLI", "bad --scheme", "cli('good.csv', '--x', 't', '--scheme', 'euler')", "exit 2", r"argument --scheme: unknown scheme 'euler'; choose one of corrected, trapezoid, simpson, cspm"),  # noqa: E501
    ("CLI", "bad --nan-policy", "cli('good.csv', '--x', 't', '--nan-policy', 'drop')", "exit 2", r"argument --nan-policy: unknown nan_policy 'drop'; choose one of raise, omit"),  # noqa: E501
    ("CLI", "bad --window", "cli('good.csv', '--x', 't', '--y', 'f', '--window', 'box')", "exit 2", r"argument --window: unknown window 'box'; choose one of"),  # noqa: E501
    ("CLI", "bad --boundary", "cli('good.csv', '--x', 't', '--boundary', 'wrap')", "exit 2", r"argument --boundary: unknown boundary 'wrap'; choose one of raise, corrected"),  # noqa: E501
    ("CLI", "bad --derivative-kernel", "cli('good.csv', '--x', 't', '--derivative-kernel', 'fd')", "exit 2", r"argument --derivative-kernel: unknown derivative_kernel 'fd'; choose one of"),  # noqa: E501
    ("CLI", "bad --rtol", "cli('good.csv', '--x', 't', '--rtol', '-1')", "exit 2", r"argument --rtol: rtol must be a finite number >= 0, got -1.0"),  # noqa: E501
    ("CLI", "--rtol not a number", "cli('good.csv', '--x', 't', '--rtol', 'tight')", "exit 2", r"argument --rtol: rtol: cannot read 'tight'"),  # noqa: E501
    ("CLI", "bad --n-jobs", "cli('good.csv', '--x', 't', '--n-jobs', '0')", "exit 2", r"argument --n-jobs: n_jobs must be None or a non-zero integer, got 0"),  # noqa: E501
    ("CLI", "bad --derivative", "cli('good.csv', '--x', 't', '--derivative=-1,4')", "exit 2", r"argument --derivative: derivative must be .*non-negative integers"),  # noqa: E501
    ("CLI", "--derivative not integers", "cli('good.csv', '--x', 't', '--derivative', 'x')", "exit 2", r"argument --derivative: derivative: cannot read 'x'"),  # noqa: E501
    ("CLI", "--unit with numeric x", "cli('good.csv', '--x', 't', '--y', 'f', '--unit', 's')", "exit 1", r"unit='s' applies to datetime, timedelta or period coordinates only"),  # noqa: E501
    ("CLI", "boolean y column", "cli('bool.csv', '--x', 't', '--y', 'b')", "exit 1", r"column 'b' is boolean \('False' at row 0\), not numeric"),  # noqa: E501
    ("CLI", "--output is the input", "cli('good.csv', '--x', 't', '--y', 'f', '--output', 'good.csv')", "exit 1", r"output file '.*good.csv' is the input file; refusing to overwrite it"),  # noqa: E501
    ("CLI", "--output is the input, --force", "cli('good.csv', '--x', 't', '--y', 'f', '--output', 'good.csv', '--force')", "exit 1", r"output file '.*good.csv' is the input file"),  # noqa: E501
    ("CLI", "--output exists", "cli('good.csv', '--x', 't', '--y', 'f', '--output', 'nan.csv')", "exit 1", r"output file '.*nan.csv' exists; pass --force to overwrite it"),  # noqa: E501
    ("CLI", "--output a directory", "cli('good.csv', '--x', 't', '--y', 'f', '--output', '/')", "exit 1", r"cannot write '/': is a directory"),  # noqa: E501
    ("CLI", "--plot is the input", "cli('good.csv', '--x', 't', '--y', 'f', '--plot', 'good.csv')", "exit 1", r"plot file '.*good.csv' is the input file"),  # noqa: E501
    ("CLI", "--plot is the output", "cli('good.csv', '--x', 't', '--y', 'f', '--output', 'new.csv', '--plot', 'new.csv')", "exit 1", r"--plot '.*new.csv' is the output file"),  # noqa: E501
    ("CLI", "--plot exists", "cli('good.csv', '--x', 't', '--y', 'f', '--plot', 'few.csv')", "exit 1", r"plot file '.*few.csv' exists; pass --force to overwrite it"),  # noqa: E501
    ("CLI", "unwritable --plot (the CSV is written first)", "cli('good.csv', '--x', 't', '--y', 'f', '-q', '--plot', '/nonexistent/p.png')", "exit 1", r"cannot write plot '/nonexistent/p.png'"),  # noqa: E501
    ("CLI", "bad --sep", "cli('good.csv', '--x', 't', '--sep', ';;')", "exit 2", r"argument --sep: must be one character other than a quote or newline"),  # noqa: E501
    ("CLI", "--decimal equal to the delimiter", "cli('good.csv', '--x', 't', '--decimal', ',')", "exit 1", r"--decimal ',' is also the delimiter; pass another --sep"),  # noqa: E501
    ("CLI", "decimal commas without --decimal", "cli('euro.csv', '--x', 't')", "exit 1", r"column 't' has a non-numeric value '0,0' at row 0 \(a decimal comma\? pass --decimal ,\)"),  # noqa: E501
    ("CLI", "dates not in --date-format", "cli('dates.csv', '--x', 'd', '--date-format', '%d.%m.%Y')", "exit 1", r"x column 'd': cannot read dates with --date-format '%d.%m.%Y': time data"),  # noqa: E501
    ("CLI", "unreadable date", "cli('baddate.csv', '--x', 'd')", "exit 1", r"x column 'd': cannot read dates: .*2024-13-45"),  # noqa: E501
    ("CLI", "missing date", "cli('nodate.csv', '--x', 'd')", "exit 1", r"x column 'd' contains NaN, NaT or inf \(first at row 3\)"),  # noqa: E501
    ("CLI", "x column name twice", "cli('dup.csv', '--x', 't', '--y', 'f')", "exit 1", r"column 'f' appears 2 times in '.*dup.csv'; rename the copies"),  # noqa: E501
    ("CLI", "unwritable --output", "cli('good.csv', '--x', 't', '--y', 'f', '--output', '/nonexistent/o.csv')", "exit 1", r"cannot write '/nonexistent/o.csv'"),  # noqa: E501
]
# fmt: on


class CLIExit(Exception):
    """Raised by ``cli`` for a non-zero exit status; ``str()`` is the stderr text."""

    def __init__(self, code: int, stderr: str) -> None:
        super().__init__(stderr)
        self.code = code


def make_namespace(data_dir: Path) -> dict[str, object]:
    """Names the ``call`` strings use, with the CLI's CSV files written to ``data_dir``."""
    x = np.linspace(0.0, 1.0, 20)
    frame = pd.DataFrame({"t": x, "f": x**3, "s": ["a"] * 20})
    frame.to_csv(data_dir / "good.csv", index=False)
    frame.assign(f=np.where(x > 0.5, np.nan, x))[["t", "f"]].to_csv(data_dir / "nan.csv")
    frame[["t", "f"]].iloc[:3].to_csv(data_dir / "few.csv", index=False)
    frame.assign(b=x > 0.5)[["t", "f", "b"]].to_csv(data_dir / "bool.csv", index=False)
    (data_dir / "euro.csv").write_text("t;f\n" + "".join(f"{i},0;{i**3},0\n" for i in range(20)))
    days = [f"2024-01-{i + 1:02d}" for i in range(20)]
    dates = pd.DataFrame({"d": days, "f": x**3})
    dates.to_csv(data_dir / "dates.csv", index=False)
    dates.assign(d=days[:5] + ["2024-13-45"] + days[6:]).to_csv(
        data_dir / "baddate.csv", index=False
    )
    dates.assign(d=days[:3] + [""] + days[4:]).to_csv(data_dir / "nodate.csv", index=False)
    (data_dir / "dup.csv").write_text("t,f,f\n" + "".join(f"{i},{i},{i}\n" for i in range(20)))
    (data_dir / "empty.csv").write_bytes(b"")
    (data_dir / "binary.csv").write_bytes(b"\xff\xfe\x00\x01garbage\x00\xff")

    def cli(*argv: str) -> int:
        args = [str(data_dir / a) if a.endswith(".csv") and "/" not in a else a for a in argv]
        err = io.StringIO()
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
            code = main(args)
        if code:
            raise CLIExit(code, err.getvalue())
        return code

    fitted = ThirdDerivativeEstimator(h=0.3, degree=4).fit(x, x**3)
    grid = np.stack(np.meshgrid(np.linspace(0, 1, 8), np.linspace(0, 1, 8)), -1).reshape(-1, 2)
    fitted2 = ThirdDerivativeEstimator().fit(grid, grid[:, 0] ** 3)
    E, T = ThirdDerivativeEstimator, ThirdDerivativeTransformer
    return dict(np=np, pd=pd, E=E, T=T, third_derivative=third_derivative, x=x, y=x**3,
                fitted=fitted, fitted2=fitted2, cli=cli, fields=fields)  # fmt: skip


@pytest.fixture(scope="module")
def namespace(tmp_path_factory):
    return make_namespace(tmp_path_factory.mktemp("bad_input"))


@pytest.mark.parametrize(
    ("face", "what", "call", "exc", "pattern"), CASES, ids=[c[1] for c in CASES]
)
def test_bad_input(namespace, face, what, call, exc, pattern):
    """The call raises exactly ``exc`` (CLI: exits with that status) with a matching message."""
    expected = {"ValueError": ValueError, "TypeError": TypeError, NF: NotFittedError}
    with pytest.raises(Exception) as info:  # noqa: B017 - the type is checked exactly below
        eval(call, dict(namespace))  # noqa: S307 - the table is ours
    err = info.value
    if exc.startswith("exit"):
        assert isinstance(err, CLIExit) and f"exit {err.code}" == exc, (call, err)
        lines = str(err).strip().splitlines()  # exit 2: argparse's usage lines come first
        assert lines[-1].startswith("sph3learn: error: ") and (err.code == 2 or len(lines) == 1)
    else:
        assert type(err) is expected[exc], (call, type(err), err)
    assert re.search(pattern, str(err)), (call, str(err))


def test_table_has_no_duplicate_rows():
    """Each (face, what) names one case, so the docs table has no ambiguous rows."""
    keys = [(c[0], c[1]) for c in CASES]
    assert len(keys) == len(set(keys))


def render() -> str:
    """The markdown of ``docs/bad_input.md``."""
    cell = lambda s: s.replace("|", "\\|")  # noqa: E731
    lines = [
        "# Invalid input and what the public API raises",
        "",
        "Generated from `tests/test_bad_input_table.py` (`python tests/test_bad_input_table.py`);",
        "the test suite evaluates every row and checks the exception type and that the message",
        "matches the pattern (`re.search`). `E` is `ThirdDerivativeEstimator`, `T` is",
        "`ThirdDerivativeTransformer`, `x = np.linspace(0, 1, 20)`, `y = x**3`, `fitted` is",
        "`E(h=0.3, degree=4).fit(x, y)`; `cli(...)` is `sph3learn.cli.main([...])` (the same as",
        "`python -m sph3learn ...`), whose errors print one line `sph3learn: error: ...` to",
        "stderr with exit status 1 (bad input) or 2 (bad command-line syntax).",
        "",
        "| face | invalid input | call | raises | message pattern |",
        "|---|---|---|---|---|",
    ]
    for face, what, call, exc, pattern in CASES:
        lines.append(f"| {face} | {what} | `{cell(call)}` | {exc} | `{cell(pattern)}` |")
    return "\n".join(lines) + "\n"


def test_docs_table_is_in_sync():
    """docs/bad_input.md is exactly the rendering of :data:`CASES`."""
    assert DOC.read_text() == render(), "regenerate: python tests/test_bad_input_table.py"


if __name__ == "__main__":
    with tempfile.TemporaryDirectory() as tmp:  # check the table before writing it
        ns = make_namespace(Path(tmp))
        for case in CASES:
            try:
                eval(case[2], dict(ns))  # noqa: S307
                sys.exit(f"no error: {case[2]}")
            except Exception as exc:  # noqa: BLE001
                assert re.search(case[4], str(exc)), (case, exc)
    DOC.parent.mkdir(exist_ok=True)
    DOC.write_text(render())
    print(f"wrote {DOC} ({len(CASES)} cases)")
