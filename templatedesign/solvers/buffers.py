"""Zero-copy evaluation of CasADi functions from NumPy: one call (:class:`Buffered`) or a batch
of calls mapped over the designs (:class:`Mapped`)."""

from __future__ import annotations

import casadi as ca
import numpy as np

__all__ = ["Buffered", "Mapped", "map_sizes"]


class Buffered:
    """Zero-copy evaluation of a CasADi function into preallocated arrays."""

    def __init__(self, f: ca.Function):
        self.buf, self._eval = f.buffer()
        self.args = [np.zeros(f.nnz_in(i)) for i in range(f.n_in())]
        self.res = [np.zeros(f.nnz_out(i)) for i in range(f.n_out())]
        for i, a in enumerate(self.args):
            self.buf.set_arg(i, memoryview(a))
        for i, r in enumerate(self.res):
            self.buf.set_res(i, memoryview(r))

    def __call__(self, *args) -> list[np.ndarray]:
        for a, v in zip(self.args, args, strict=True):
            a[:] = v
        self._eval()
        return self.res


def map_sizes(k: int) -> tuple[int, ...]:
    """The map sizes that evaluate k designs: k itself up to 8, else the largest multiple of 8
    and the rest (so that at most 16 maps of a function are ever made, none evaluating a design
    that is not asked for)."""
    q = k - k % 8
    return (k,) if k <= 8 or q == k else (q, k - q)


class Mapped:
    """A CasADi function evaluated for k designs per call (``Function.map``, zero-copy).

    Measured against padding k up to a multiple of 8 (one call, copies of a design in the extra
    columns): in a batched solve 2-5 % of the columns evaluated were padding; the split costs
    a second call where k is not a multiple of 8 (``benchmarks/batched.py``).
    """

    def __init__(self, f) -> None:
        self.f = f
        self._maps: dict[int, Buffered] = {}

    def __call__(self, *args: np.ndarray) -> list[np.ndarray]:
        """``args`` [k x nnz_in] (or scalars); the outputs [k x nnz_out] (copies)."""
        k = next(a.shape[0] for a in args if np.ndim(a) == 2)
        sizes = map_sizes(k)
        if len(sizes) == 1:
            return self._eval(k, args)
        q = sizes[0]
        head = self._eval(q, [a[:q] if np.ndim(a) == 2 else a for a in args])
        tail = self._eval(k - q, [a[q:] if np.ndim(a) == 2 else a for a in args])
        return [np.concatenate([h, t]) for h, t in zip(head, tail, strict=True)]

    def _eval(self, size: int, args) -> list[np.ndarray]:
        buf = self._maps.get(size)
        if buf is None:
            buf = self._maps[size] = Buffered(self.f.map(size))
        for a, dst in zip(args, buf.args, strict=True):  # straight into the input buffers
            if np.ndim(a) == 2:
                dst.reshape(size, -1)[:] = a
            else:
                dst[:] = float(a)
        buf._eval()
        return [r.reshape(size, -1).copy() for r in buf.res]
