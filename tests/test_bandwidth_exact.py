"""The exact-data h selector: the staged ladder climb."""

import numpy as np


def test_staged_exact_ladder_stops_early_with_the_same_choice(monkeypatch):
    """The exact-data ladder stops once every degree's error has clearly risen, and
    picks what climbing the whole ladder picks (bump, n = 1e4: 1.4 s -> 0.2 s)."""
    from sph3learn.selection import exact as bandwidth

    x = np.linspace(0.0, 1.0, 10_000)
    f = np.exp(-(((x - 0.5) / 0.1) ** 2))[:, None]
    staged = bandwidth.select_bandwidth(x, f, rtol=1e-8)
    monkeypatch.setattr(bandwidth, "FIRST_STAGE_WINDOW", 1e12)  # one stage: every level
    full = bandwidth.select_bandwidth(x, f, rtol=1e-8)
    levels = {p: len(v["h"]) for p, v in staged.ladders.items()}
    assert max(levels.values()) < min(len(v["h"]) for v in full.ladders.values())
    assert (staged.h, staged.degree) == (full.h, full.degree)
