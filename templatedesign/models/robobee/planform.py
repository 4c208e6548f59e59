"""The wing's planform: its chord distribution and the moments that follow from it.

Span r in [0, L_w] from the stroke axis, chord c(r) hanging below the spar (leading edge on the
spar), in non-dimensional form r^ = r / L_w and c^ = c / cbar with mean chord cbar = A_w / L_w, so
that int_0^1 c^ dr^ = 1. The moments of area (Ellington 1984) are
r^_k^k = int r^^k c^ dr^. Three planforms (``model.planform``):

- ``"lumped"`` (default): the paper's model; no chord distribution enters the equations: the
  wing is a point mass at (r1 L_w, r_m cbar) with constants r1 = 0.49, r2 = 0.551, and the force
  acts at (r1 L_w, r_cp cbar). Its strips (:meth:`Planform.chord_strips`, for blade-element
  forces) and its outline are those of the beta planform at r^1 = 0.49, whose r^2 is 0.551.
- ``"beta"``: Ellington's beta-distributed chord. r^1 is a design parameter ``rhat1``; r^2 =
  0.929 r^1^0.732; c^(r^) proportional to r^^(p-1) (1 - r^)^(q-1) with
  p = r^1 [r^1 (1 - r^1) / (r^2^2 - r^1^2) - 1] and q = (1 - r^1) [same bracket], so that
  r^k^k is the k-th moment of the beta distribution B(p, q) (r^3^3 = p (p+1) (p+2) /
  ((p+q) (p+q+1) (p+q+2))).
- ``"rectangle"``: uniform chord, r^1 = 1/2, r^2 = 1/sqrt 3, r^3 = (1/4)^(1/3).

What the wing model takes from a (non-lumped) planform:

- the quasi-steady force magnitude (1/2) rho dphi^2 A_w L_w^2 r^2^2 C(alpha) with the planform's
  r^2 (symbolic in ``rhat1``);
- the point where the force acts: spanwise at int r^3 c / int r^2 c = (r^3^3 / r^2^2) L_w
  (:meth:`Planform.span_cp`), chordwise at r_cp times the force-weighted chord,
  r_cp cbar int r^2 c^2 / int r^2 c (:meth:`Planform.chord_cp`): with a chordwise centre of
  pressure at the fraction r_cp of the local chord, this one point force has the stroke and hinge
  torques of the strip-distributed quasi-steady force exactly;
- the mass distribution: areal density m_w / A_w times the shape, a flat plate below the spar.
  A point at chordwise depth d and span r moves with |v|^2 = dphi^2 (r^2 + d^2 sin^2 psi) +
  dpsi^2 d^2 + 2 dphi dpsi r d cos psi, so the kinetic energy needs
  int r^2 c dr = A_w L_w^2 r^2^2, int c^3 / 3 dr = cbar^3 L_w J_3 / 3 and
  int r c^2 / 2 dr = cbar^2 L_w^2 J_21 / 2 with J_3 = int c^^3 dr^, J_21 = int r^ c^^2 dr^
  (:meth:`Planform.inertia_moments`); the pitch inertia about the spar is m_w cbar^2 J_3 / 3.

The moments of area are closed forms (beta moments are ratios of rising factorials, no gamma
function). Integrals of the chord squared or cubed are span-strip sums (:meth:`chord_strips`):
``STRIPS`` strips, their edges cosine-spaced (finer at root and tip, where the beta chord has
its square-root-like ends), each strip's chord the shape at its midpoint normalised numerically so
that the strips' mean chord is cbar. With a symbolic ``rhat1`` every strip quantity is an opaque
SymPy function of ``rhat1`` (:class:`BetaStripChord`, :class:`BetaStripMoment`,
:class:`BetaSpanCP`) that evaluates numerically with NumPy (``lambdify``) and translates to CasADi
(:func:`~templatedesign.model.symbolic.to_casadi`), so that the model's equations stay compact
and separable (lumped factorisation) in ``rhat1``. Their names and integer arguments (strip count)
enter the model's content hash, their formulas do not: a change of the formulas here must come
with a new ``MODEL_FORMAT_VERSION`` (:mod:`templatedesign.model.model`), so that compiled models
cached on disk are rebuilt.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import sympy as sp

from ...errors import ModelError

__all__ = [
    "PLANFORMS",
    "STRIPS",
    "ELLINGTON_A",
    "ELLINGTON_B",
    "RHAT1_BOUNDS",
    "RHAT1_INITIAL",
    "Planform",
    "LumpedPlanform",
    "BetaPlanform",
    "RectanglePlanform",
    "BetaStripChord",
    "BetaStripMoment",
    "BetaSpanCP",
    "make_planform",
    "model_planform",
    "strip_edges",
]

#: The planforms of ``model.planform`` (the first is the default).
PLANFORMS = ("lumped", "beta", "rectangle")
#: Span strips of the strip sums (J_3 and J_21 within 0.04 % of the closed forms for r^1 in
#: [0.4, 0.6], tests/test_planform.py).
STRIPS = 64
#: Ellington's fit r^2 = ELLINGTON_A r^1^ELLINGTON_B (insect wings, 1984).
ELLINGTON_A, ELLINGTON_B = 0.929, 0.732
#: Bounds and initial value of the design parameter ``rhat1`` (beta planform).
RHAT1_BOUNDS = (0.4, 0.6)
RHAT1_INITIAL = 0.49


# ------------------------------------------------------------------ the beta shape, any backend
def _beta_pq(x: Any) -> tuple[Any, Any, Any]:
    """(p, q, r^2^2) of Ellington's beta planform at r^1 = x (floats, NumPy, CasADi or SymPy)."""
    r2sq = (ELLINGTON_A * x**ELLINGTON_B) ** 2
    k = x * (1 - x) / (r2sq - x**2) - 1
    return x * k, (1 - x) * k, r2sq


def _beta_span_cp(x: Any) -> Any:
    """r^3^3 / r^2^2 of the beta planform at r^1 = x (any backend)."""
    p, q, r2sq = _beta_pq(x)
    s = p + q
    return p * (p + 1) * (p + 2) / (s * (s + 1) * (s + 2)) / r2sq


def strip_edges(n: int) -> np.ndarray:
    """Edges of ``n`` span strips in r^, cosine-spaced from 0 to 1 (finer at root and tip)."""
    if n < 1:
        raise ModelError(f"{n} span strips", fix="give at least one strip")
    return (1.0 - np.cos(np.pi * np.arange(n + 1) / n)) / 2.0


def _strips(n: int) -> tuple[np.ndarray, np.ndarray]:
    e = strip_edges(n)
    return (e[1:] + e[:-1]) / 2.0, np.diff(e)


def _strip_chords(n: int, x: Any) -> list[Any]:
    """Normalised strip chords c^_i (sum c^_i dr^_i = 1) at r^1 = x, any backend."""
    mid, width = _strips(n)
    p, q, _ = _beta_pq(x)
    f = [float(r) ** (p - 1) * float(1 - r) ** (q - 1) for r in mid]
    total = sum(fi * float(w) for fi, w in zip(f, width, strict=True))
    return [fi / total for fi in f]


def _strip_moment(k: int, m: int, n: int, x: Any) -> Any:
    """sum_i r^_i^k c^_i^m dr^_i at r^1 = x, any backend."""
    mid, width = _strips(n)
    c = _strip_chords(n, x)
    return sum(float(r) ** k * ci**m * float(w) for r, ci, w in zip(mid, c, width, strict=True))


def _numeric(fn, *ints: int):
    """``fn(*ints, x)`` for a float or an array ``x`` (elementwise)."""

    def call(x):
        if np.ndim(x) == 0:
            return float(fn(*ints, float(x)))
        return np.vectorize(lambda v: float(fn(*ints, float(v))))(np.asarray(x, float))

    return call


# ------------------------------------------------------------------ opaque SymPy functions
class _Opaque(sp.Function):
    """A function of ``rhat1`` the lumped factorisation keeps as one design factor.

    Subclasses give ``_value(*ints, x)`` (any backend); integer leading arguments select the
    quantity. Evaluates to a Float for a numeric ``rhat1``, to NumPy through ``lambdify``
    (``_imp_``) and to CasADi through ``_casadi_``.
    """

    is_real = True
    is_positive = True

    @classmethod
    def _split(cls, args):
        *ints, x = args
        return [int(a) for a in ints], x

    @classmethod
    def eval(cls, *args):
        if all(a.is_Number for a in args):
            ints, x = cls._split(args)
            return sp.Float(float(cls._value(*ints, float(x))))
        return None

    @classmethod
    def _casadi_(cls, *args):
        ints, x = cls._split(args)
        return cls._value(*ints, x)

    def fdiff(self, argindex=1):
        raise ModelError(
            f"{type(self).__name__} has no symbolic derivative",
            fix="differentiate the CasADi translation (exact) instead",
        )


class BetaStripChord(_Opaque):
    """``BetaStripChord(i, n, rhat1)``: c^ of strip ``i`` of ``n`` of the beta planform [-]."""

    nargs = 3

    @staticmethod
    def _value(i, n, x):
        return _strip_chords(n, x)[i]

    @staticmethod
    def _imp_(i, n, x):
        return _numeric(lambda i_, n_, v: _strip_chords(n_, v)[i_], int(i), int(n))(x)


class BetaStripMoment(_Opaque):
    """``BetaStripMoment(k, m, n, rhat1)``: sum over ``n`` strips of r^^k c^^m dr^ [-]."""

    nargs = 4

    @staticmethod
    def _value(k, m, n, x):
        return _strip_moment(k, m, n, x)

    @staticmethod
    def _imp_(k, m, n, x):
        return _numeric(_strip_moment, int(k), int(m), int(n))(x)


class BetaSpanCP(_Opaque):
    """``BetaSpanCP(rhat1)``: r^3^3 / r^2^2 of the beta planform (closed form) [-]."""

    nargs = 1

    @staticmethod
    def _value(x):
        return _beta_span_cp(x)

    @staticmethod
    def _imp_(x):
        return _numeric(_beta_span_cp)(x)


# ------------------------------------------------------------------ planforms
class Planform:
    """A wing planform and the non-dimensional moments of its chord distribution.

    Every quantity is a float, or a SymPy expression of ``rhat1`` where the planform has it as a
    symbol (beta planform inside a model). Subclasses are frozen dataclasses with a field
    ``strips`` (span strips of the strip sums: J_3, J_21, the chordwise centre of pressure).
    """

    strips: int
    name = ""
    #: whether the model keeps the paper's point mass and centre of pressure (no distribution)
    lumped = False

    # --- moments of area
    def r1(self) -> Any:
        """r^1 = int r^ c^ dr^ [-]."""
        raise NotImplementedError

    def r2(self) -> Any:
        """r^2 = (int r^^2 c^ dr^)^(1/2) [-]."""
        raise NotImplementedError

    def r3(self) -> Any:
        """r^3 = (int r^^3 c^ dr^)^(1/3) [-]."""
        raise NotImplementedError

    def span_cp(self) -> Any:
        """Spanwise centre of pressure of the quasi-steady force / L_w: r^3^3 / r^2^2 [-]."""
        return self.r3() ** 3 / self.r2() ** 2

    def chord_cp(self) -> Any:
        """Force-weighted chord / cbar: int r^^2 c^^2 dr^ / r^2^2 [-] (the chordwise arm of
        the force is r_cp cbar times this)."""
        return self.strip_moment(2, 2) / self.r2() ** 2

    def inertia_moments(self) -> tuple[Any, Any, Any]:
        """(r^2^2, J_21, J_3) = (int r^^2 c^, int r^ c^^2, int c^^3) over dr^ [-]."""
        return self.r2() ** 2, self.strip_moment(1, 2), self.strip_moment(0, 3)

    # --- strips and outline
    def strip_moment(self, k: int, m: int) -> Any:
        """sum_i r^_i^k c^_i^m dr^_i over :meth:`chord_strips` [-]."""
        return sum(r**k * c**m * w for r, c, w in self.chord_strips(self.strips))

    def chord_strips(self, n: int | None = None) -> list[tuple[float, Any, float]]:
        """Span strips ``(r^_mid, c / cbar, dr^)``, cosine-spaced edges, sum c dr^ = 1.

        Parameters
        ----------
        n : int, optional
            Strips (default :attr:`strips`).

        Returns
        -------
        list of (float, float or sympy.Expr, float)
            Midpoint radius / L_w, chord / cbar (a SymPy expression of ``rhat1`` for a symbolic
            beta planform) and strip width / L_w.
        """
        raise NotImplementedError

    def outline(self, n: int = 80) -> tuple[np.ndarray, np.ndarray]:
        """(r^, c^) at ``n`` + 1 span stations for drawing (numeric planforms only)."""
        raise NotImplementedError

    def at(self, rhat1: float) -> Planform:
        """The same planform with a numeric ``rhat1`` (itself where it has none)."""
        return self


@dataclass(frozen=True)
class RectanglePlanform(Planform):
    """Uniform chord: r^1 = 1/2, r^2 = 1/sqrt 3, r^3 = (1/4)^(1/3), J_3 = 1, J_21 = 1/2."""

    strips: int = STRIPS
    name = "rectangle"

    def r1(self) -> float:
        return 0.5

    def r2(self) -> float:
        return math.sqrt(1.0 / 3.0)

    def r3(self) -> float:
        return 0.25 ** (1.0 / 3.0)

    def strip_moment(self, k: int, m: int) -> float:
        """int r^^k dr^ = 1 / (k + 1) (exact: the chord is uniform)."""
        return 1.0 / (k + 1)

    def chord_strips(self, n=None):
        mid, width = _strips(n or self.strips)
        return [(float(r), 1.0, float(w)) for r, w in zip(mid, width, strict=True)]

    def outline(self, n: int = 80):
        r = np.linspace(0.0, 1.0, n + 1)
        return r, np.ones_like(r)


@dataclass(frozen=True)
class BetaPlanform(Planform):
    """Ellington's beta-distributed chord with r^1 = ``rhat1`` and r^2 = 0.929 r^1^0.732.

    Parameters
    ----------
    rhat1 : float or sympy.Symbol
        Non-dimensional radius of the first moment of area [-].
    strips : int
        Span strips of the strip sums.
    """

    rhat1: Any = RHAT1_INITIAL
    strips: int = STRIPS
    name = "beta"

    @property
    def symbolic(self) -> bool:
        """Whether ``rhat1`` is a SymPy expression."""
        return isinstance(self.rhat1, sp.Basic) and not self.rhat1.is_Number

    def _x(self):
        return self.rhat1 if self.symbolic else float(self.rhat1)

    def pq(self) -> tuple[Any, Any]:
        """The beta exponents (p, q) [-]."""
        p, q, _ = _beta_pq(self._x())
        return p, q

    def r1(self):
        return self._x()

    def r2(self):
        return ELLINGTON_A * self._x() ** ELLINGTON_B

    def r3(self):
        p, q = self.pq()
        s = p + q
        return (p * (p + 1) * (p + 2) / (s * (s + 1) * (s + 2))) ** (1.0 / 3.0)

    def span_cp(self):
        return BetaSpanCP(self.rhat1) if self.symbolic else float(_beta_span_cp(self._x()))

    def strip_moment(self, k: int, m: int):
        if self.symbolic:
            return BetaStripMoment(k, m, self.strips, self.rhat1)
        return float(_strip_moment(k, m, self.strips, self._x()))

    def chord_strips(self, n=None):
        n = n or self.strips
        mid, width = _strips(n)
        if self.symbolic:
            chords = [BetaStripChord(i, n, self.rhat1) for i in range(n)]
        else:
            chords = [float(c) for c in _strip_chords(n, self._x())]
        return [(float(r), c, float(w)) for r, c, w in zip(mid, chords, width, strict=True)]

    def outline(self, n: int = 80):
        p, q = (float(v) for v in self.pq())
        r = np.linspace(0.0, 1.0, n + 1)
        log_b = math.lgamma(p) + math.lgamma(q) - math.lgamma(p + q)
        with np.errstate(divide="ignore"):
            c = np.exp((p - 1) * np.log(r) + (q - 1) * np.log1p(-r) - log_b)
        return r, np.nan_to_num(c, posinf=0.0)

    def at(self, rhat1: float) -> BetaPlanform:
        return BetaPlanform(float(rhat1), self.strips)


@dataclass(frozen=True)
class LumpedPlanform(Planform):
    """The paper's lumped wing (constants r1, r2; no distribution in the equations).

    Its moments are the constants (r^1 = ``r1``, r^2 = ``r2``); its strips and outline, for
    blade-element forces and drawings, are the beta planform's at r^1 = 0.49.
    """

    r1_value: float = 0.49
    r2_value: float = 0.551
    strips: int = STRIPS
    name = "lumped"
    lumped = True

    def r1(self) -> float:
        return self.r1_value

    def r2(self) -> float:
        return self.r2_value

    def r3(self) -> float:
        return float(BetaPlanform(RHAT1_INITIAL).r3())

    def span_cp(self) -> float:
        """The paper's: the force acts at r1 L_w."""
        return self.r1_value

    def chord_cp(self) -> float:
        """The paper's: the force acts at r_cp cbar."""
        return 1.0

    def chord_strips(self, n=None):
        return BetaPlanform(RHAT1_INITIAL, strips=self.strips).chord_strips(n)

    def outline(self, n: int = 80):
        return BetaPlanform(RHAT1_INITIAL).outline(n)


def make_planform(name: str, *, rhat1: Any = None, strips: int = STRIPS) -> Planform:
    """The planform called ``name`` (one of :data:`PLANFORMS`).

    Parameters
    ----------
    name : str
    rhat1 : float or sympy.Symbol, optional
        r^1 of the beta planform (default :data:`RHAT1_INITIAL`).
    strips : int
        Span strips of the strip sums.
    """
    if name == "lumped":
        return LumpedPlanform(strips=strips)
    if name == "beta":
        return BetaPlanform(RHAT1_INITIAL if rhat1 is None else rhat1, strips)
    if name == "rectangle":
        return RectanglePlanform(strips=strips)
    raise ModelError(
        f"unknown planform {name!r}",
        where="model.planform",
        fix=f"use one of {list(PLANFORMS)}",
    )


def model_planform(model: Any, params: Any = None) -> Planform:
    """The planform of a flapping-wing model, read from its declarations.

    ``"beta"`` if the model has the design parameter ``rhat1`` (at ``params["rhat1"]``, else its
    initial value), ``"lumped"`` if it has the constant ``r1``, else ``"rectangle"``.

    Parameters
    ----------
    model : Model
        A flapping-wing model.
    params : mapping, optional
        A design [unit].
    """
    if "rhat1" in model.param_names:
        value = (params or {}).get("rhat1", model.parameter("rhat1").initial)
        return BetaPlanform(float(value))
    if "r1" in model.constant_values():
        return LumpedPlanform(float(model.constant_values()["r1"]), model.constant_values()["r2"])
    return RectanglePlanform()
