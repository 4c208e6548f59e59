"""The pivot certificate of a singular band factor, the compiled band solve's pivoting, the batched
band factors' refusals, and the mapped evaluations' split (templatedesign.solvers.banded,
band_kernel, banded_batch, buffers)."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from helpers import cyclic_pattern
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.linalg import lapack

from templatedesign.solvers.banded import (
    RCOND_MIN,
    CyclicBanded,
    SingularBandError,
    pivots_regular,
)
from templatedesign.solvers.banded_batch import BandFactors
from templatedesign.solvers.buffers import Mapped, map_sizes


def _tridiagonal_band(a: np.ndarray) -> np.ndarray:
    """LAPACK band storage (kl = ku = 1, 2 kl + ku + 1 rows) of a tridiagonal matrix."""
    n = a.shape[0]
    ab = np.zeros((4, n))
    for i in range(n):
        for j in range(max(0, i - 1), min(n, i + 2)):
            ab[2 + i - j, j] = a[i, j]
    return ab


@settings(max_examples=80, deadline=None)
@given(
    n=st.integers(2, 12),
    seed=st.integers(0, 2**16),
    shrink=st.floats(-20.0, 0.0),
)
def test_the_pivot_bound_is_an_upper_bound_of_the_reciprocal_condition_number(n, seed, shrink):
    # a random tridiagonal matrix with one row scaled by 10^shrink (down to round-off size)
    rng = np.random.default_rng(seed)
    A = np.diag(rng.normal(size=n)) + np.diag(rng.normal(size=n - 1), 1)
    A += np.diag(rng.normal(size=n - 1), -1)
    A[rng.integers(n)] *= 10.0**shrink
    anorm = np.abs(A).sum(axis=0).max()
    lub, _piv, info = lapack.dgbtrf(_tridiagonal_band(A), 1, 1)
    if info != 0:
        return
    u = lub[2]
    bound = 2 * np.abs(u).min() / anorm  # (kl + 1) min |u_ii| / ||A||_1
    rcond = 1.0 / np.linalg.cond(A, 1)
    assert rcond <= bound * (1 + 1e-8)
    # a matrix the certificate refuses is certainly that ill-conditioned
    if not pivots_regular(u, 1, anorm):
        assert rcond < RCOND_MIN


def test_the_pivot_bound_on_a_dense_lu():
    rng = np.random.default_rng(3)
    for _ in range(50):
        A = rng.normal(size=(4, 4))
        A[:, 2] = A[:, 0] + 1e-17 * rng.normal(size=4)  # singular to working precision
        lu, _piv, _info = lapack.dgetrf(A)
        anorm = np.abs(A).sum(axis=0).max()
        assert not pivots_regular(np.diagonal(lu), 3, anorm)
        assert 1.0 / np.linalg.cond(A, 1) < RCOND_MIN
        B = A + np.eye(4) * 5.0  # well conditioned
        lu, _piv, _info = lapack.dgetrf(B)
        assert pivots_regular(np.diagonal(lu), 3, np.abs(B).sum(axis=0).max())


def _cyclic(N):
    rows = np.repeat(np.arange(N), 3)
    cols = (rows + np.tile([-1, 0, 1], N)) % N
    return rows, cols


def test_batched_band_factors_refuse_what_the_unbatched_factor_refuses():
    N = 12
    rows, cols = _cyclic(N)
    pat = CyclicBanded(rows, cols, N, 1)
    rng = np.random.default_rng(0)
    vals = rng.normal(size=(6, rows.size)) + np.where(rows == cols, 4.0, 0.0)
    second = np.where(rows == cols, 2.0, -1.0)  # periodic second difference: singular corners
    vals[1] = second
    vals[3] = np.where(rows == 5, 0.0, vals[3])  # a zero row: singular band
    vals[4, 0] = np.nan
    vals[5] = np.where(rows == 7, 1e-30 * vals[5], vals[5])  # a round-off row
    bf = BandFactors(pat, 6)
    good = bf.factor(np.arange(6), vals)
    for j in range(6):
        try:
            fac = pat.factor(vals[j])
        except SingularBandError:
            assert not good[j]
            continue
        assert good[j]
        b = rng.normal(size=N)
        x, ok = bf.solve(np.array([j]), b[None])
        assert ok.all()
        assert np.array_equal(x[0], fac.solve(b))  # the same compiled solve: the same bits
    assert list(good) == [True, False, True, False, False, False]


@pytest.mark.parametrize("N, n", [(10, 1), (9, 2), (5, 3)])
def test_band_solves_pivot_where_a_diagonal_entry_vanishes(N, n):
    """A zero diagonal: no pivot-free elimination gets through, partial pivoting does; the
    solves (and transposed solves, several columns) equal dense ones, batched or not."""
    rows = np.repeat(np.arange(N), 3 * n * n)
    blk = np.tile(np.repeat([-1, 0, 1], n * n), N)
    kc = (rows + blk) % N
    i = np.tile(np.repeat(np.arange(n), n), 3 * N)
    j = np.tile(np.arange(n), 3 * n * N)
    r_cm, c_cm = i * N + rows, j * N + kc  # coordinate-major indices
    rng = np.random.default_rng(N + n)
    vals = rng.normal(size=r_cm.size)
    vals[r_cm == c_cm] = 0.0  # the diagonal vanishes
    A = np.zeros((N * n, N * n))
    np.add.at(A, (r_cm, c_cm), vals)
    assert np.linalg.cond(A) < 1e8
    pat = CyclicBanded(r_cm, c_cm, N, n)
    fac = pat.factor(vals)
    b = rng.normal(size=(N * n, 3))
    scale = np.abs(np.linalg.solve(A, b)).max()
    np.testing.assert_allclose(fac.solve(b), np.linalg.solve(A, b), atol=1e-10 * scale)
    np.testing.assert_allclose(fac.solve(b, "T"), np.linalg.solve(A.T, b), atol=1e-10 * scale)
    bf = BandFactors(pat, 3)
    assert bf.factor(np.arange(3), np.tile(vals, (3, 1))).all()
    for trans in ("N", "T"):
        x, ok = bf.solve(np.array([1, 2]), np.stack([b, 2 * b]), trans)
        assert ok.all()
        assert np.array_equal(x[0], fac.solve(b, trans))
        assert np.array_equal(x[1], fac.solve(2 * b, trans))


@pytest.mark.parametrize("k", [1, 7, 8, 9, 15, 16, 17, 63, 64, 65, 130])
def test_map_sizes_cover_the_designs_without_padding(k):
    sizes = map_sizes(k)
    assert sum(sizes) == k
    assert all(s <= 8 or s % 8 == 0 for s in sizes)
    assert len(sizes) <= 2


def test_a_mapped_evaluation_equals_the_unmapped_one_per_design():
    x, p = ca.SX.sym("x", 3), ca.SX.sym("p", 2)
    y = ca.vertcat(ca.sin(x[0] * p[0]) + x[1] ** 3, ca.exp(x[2] - p[1]) * x[0])
    f = ca.Function("f", [x, p, ca.SX.sym("s")], [y, ca.jacobian(y, x)])
    m = Mapped(f)
    rng = np.random.default_rng(1)
    for k in (3, 8, 13, 24, 29):
        X, P = rng.normal(size=(k, 3)), rng.normal(size=(k, 2))
        ys, js = m(X, P, 2.0)
        assert ys.shape == (k, 2) and js.shape[0] == k
        for j in range(k):
            y1, j1 = f(X[j], P[j], 2.0)
            assert np.array_equal(ys[j], np.asarray(y1).ravel())
            assert np.array_equal(js[j], np.asarray(ca.DM(j1).nonzeros()))


_special = st.sampled_from([0.0, -0.0, np.nan, np.inf, -np.inf, 1e-300, RCOND_MIN, 1.0])
_check_value = st.one_of(_special, st.floats(-1e3, 1e3), st.floats(1e-17, 1e-12))


@settings(max_examples=300, deadline=None)
@given(n=st.integers(1, 3), checks=st.lists(_check_value, min_size=4, max_size=4))
def test_one_solves_certificate_is_the_batched_one(n, checks):
    """A single solve's check (scalar arithmetic) answers as the batched check does, for finite,
    zero, non-finite and threshold pivots and norms."""
    N = 6
    pattern = CyclicBanded(*cyclic_pattern(N, n), N, n)
    c = np.array(checks, float)
    assert pattern._regular_one(c) == bool(pattern.regular(c[None])[0])
    near = RCOND_MIN * 10.0 / (pattern.kl + 1)  # the band's pivot bound at its threshold
    for u in (np.nextafter(near, 0.0), near, np.nextafter(near, 1.0)):
        c = np.array([u, 1.0, 1.0, 10.0])
        assert pattern._regular_one(c) == bool(pattern.regular(c[None])[0])
