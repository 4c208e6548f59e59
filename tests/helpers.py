"""Test helpers."""

import numpy as np


def random_designs(model, rng, count):
    """Designs drawn log-uniformly inside the model's bounds (uniform when the bound is 0)."""
    out = []
    for _ in range(count):
        d = {}
        for p in model.parameters:
            lo, hi = p.lower, p.upper
            if lo == hi:  # a parameter fixed by default still varies across designs
                lo, hi = 0.5 * lo, 2.0 * hi
            if lo > 0:
                d[p.name] = float(np.exp(rng.uniform(np.log(lo), np.log(hi))))
            else:
                d[p.name] = float(rng.uniform(lo, hi))
        out.append(d)
    return out
