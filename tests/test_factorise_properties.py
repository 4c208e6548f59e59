"""Property tests of the factoriser: any sum of (design factor) x (kinematic factor) terms.

For random rows built from a pool of design factors (including numeric and symbolic multiples of
one another, such as m and pi m, and linear combinations such as m + 2 k) and kinematic factors,
:func:`templatedesign.lumped.factorise` must reproduce every row as H(q) f(p) at random points,
and its columns f must be linearly independent (a minimal lumped vector).
"""

from __future__ import annotations

import numpy as np
import sympy as sp
from hypothesis import example, given, settings
from hypothesis import strategies as st

from templatedesign.lumped.form import factorise

m, k, c = sp.symbols("m k c", positive=True)
q, dq = sp.symbols("q dq", real=True)
DESIGN = [m, k, c]
KIN = [q, dq]
DESIGN_POOL = [
    m,
    sp.pi * m,
    3 * m,
    k,
    m * k,
    sp.sqrt(2) * m * k,
    c**2,
    m / c,
    m + 2 * k,  # a combination of two other factors: must fold into them
    sp.sqrt(k),
]
KIN_POOL = [q, dq**2, sp.sin(q), sp.cos(q) * dq, q * dq, sp.Abs(dq) * dq, sp.Integer(1)]

term = st.tuples(
    st.sampled_from(DESIGN_POOL),
    st.sampled_from(KIN_POOL),
    st.floats(-3, 3, allow_nan=False).filter(lambda x: abs(x) > 1e-3),
)
rows = st.lists(st.lists(term, min_size=1, max_size=6), min_size=1, max_size=3)


@settings(max_examples=60, deadline=None)
@given(rows)
# m and pi m before an independent factor sorted after them (m / c): the fold that used to fail
@example([[(m, q, 1.0), (sp.pi * m, dq**2, 1.0), (m / c, sp.sin(q), 2.0)]])
@example([[(m + 2 * k, q, 1.0), (m, dq**2, 1.0), (k, sp.Integer(1), 0.5), (c**2, q * dq, 1.0)]])
def test_factorisation_reproduces_rows_with_independent_columns(spec):
    exprs = [sum(sp.Float(w) * d * kf for d, kf, w in row) for row in spec]
    fac = factorise(exprs, KIN, DESIGN)
    rng = np.random.default_rng(0)
    H = sp.lambdify(KIN, fac.H, "numpy") if fac.f else None
    f = sp.lambdify(DESIGN, fac.f, "numpy") if fac.f else None
    direct = sp.lambdify(KIN + DESIGN, exprs, "numpy")
    F = []
    for _ in range(6):
        qs = rng.uniform(-1.5, 1.5, 2)
        ps = rng.uniform(0.3, 3.0, 3)
        want = np.array(direct(*qs, *ps), float)
        if fac.f:
            fv = np.array(f(*ps), float)
            got = np.array(H(*qs), float).reshape(len(exprs), -1) @ fv
            F.append(fv)
        else:
            got = np.zeros(len(exprs))
        np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-9 * (1 + np.abs(want).max()))
    if fac.f:
        # more random designs than columns: the columns of f are linearly independent
        P = rng.uniform(0.3, 3.0, (3 * len(fac.f) + 4, 3))
        Fm = np.array([np.broadcast_to(np.array(f(*p), float), (len(fac.f),)) for p in P])
        assert np.linalg.matrix_rank(Fm / np.abs(Fm).max(axis=0), tol=1e-8) == len(fac.f)
