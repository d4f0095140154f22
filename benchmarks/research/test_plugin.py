"""Fan & Gijbels plug-in constants against hand computation (exact rationals)."""

from fractions import Fraction
from math import factorial

import pytest
from plugin import bias_constant, plugin_bandwidth, plugin_constant


def solve(A, b):
    n = len(A)
    M = [row[:] + [b[i]] for i, row in enumerate(A)]
    for c in range(n):
        p = next(r for r in range(c, n) if M[r][c] != 0)
        M[c], M[p] = M[p], M[c]
        for r in range(n):
            if r != c and M[r][c] != 0:
                k = M[r][c] / M[c][c]
                M[r] = [a - k * e for a, e in zip(M[r], M[c])]
    return [M[i][n] / M[i][i] for i in range(n)]


def uniform_constants(p, nu=3):
    mom = lambda k: Fraction(2, k + 1) if k % 2 == 0 else Fraction(0)  # noqa: E731
    S = [[mom(i + j) for j in range(p + 1)] for i in range(p + 1)]
    a = solve(S, [Fraction(int(i == nu)) for i in range(p + 1)])  # K* = sum a_k t^k on [-1, 1]
    l2 = sum(a[k] * a[m] * mom(k + m) for k in range(p + 1) for m in range(p + 1))
    mp1 = sum(a[k] * mom(k + p + 1) for k in range(p + 1))
    c = factorial(p + 1) ** 2 * (2 * nu + 1) * l2 / (2 * (p + 1 - nu) * mp1**2)
    return float(c) ** (1 / (2 * p + 3)), float(factorial(nu) * mp1 / factorial(p + 1))


@pytest.mark.parametrize("p", [4, 6, 8])
def test_constants_for_the_uniform_window(p):
    # window "uniform": K = 1 on [-1, 1] (the taper does not change a flat window)
    c, b = uniform_constants(p)
    assert plugin_constant(p, 3, "uniform") == pytest.approx(c, rel=1e-10)
    assert bias_constant(p, 3, "uniform") == pytest.approx(b, rel=1e-10)


def test_hand_value_p4():
    # uniform, nu = 3, p = 4: K*_3(t) = (175 t^3 - 105 t) / 4 ... C = 3.2630...
    assert plugin_constant(4, 3, "uniform") == pytest.approx(3.263031289562, rel=1e-9)


def test_plugin_bandwidth_scaling():
    h1 = plugin_bandwidth(4, 1e-3, 1.0, 1.0, 1000)
    assert plugin_bandwidth(4, 1e-3, 1.0, 1.0, 1000 * 2**11) == pytest.approx(h1 / 2, rel=1e-12)
    assert plugin_bandwidth(4, 4e-3, 1.0, 1.0, 1000) == pytest.approx(h1 * 4 ** (2 / 11), rel=1e-12)
