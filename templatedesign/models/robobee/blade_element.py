"""The blade-element aerodynamics of Whitney & Wood (2010, J. Fluid Mech. 660:197) for the wing.

The wing is cut into span strips ``(r_mid, c/cbar, dr)`` (dimensionless: r in L_w, dr in L_w;
:func:`beta_chord_strips` by default, Ellington's beta-distribution chord, or the planform's). A
strip at span r = r_hat L_w with chord c = c_hat cbar, the spar (the hinge axis) x0 c behind the
leading edge (``aero_x0``, default 0: the spar is the leading edge), carries (each term a switch):

- **translational** force (always): lift ``(1/2) rho (r dphi)^2 c dr C_L(alpha)`` along +z and
  drag ``(1/2) rho (r dphi)^2 c dr C_D(alpha)`` against the stroke, the coefficients of
  :class:`~templatedesign.models.robobee.aero.Dickinson1999Coefficients` at
  ``alpha = pi/2 + sign(dphi) psi`` (:mod:`~templatedesign.models.robobee.aero`), acting at the
  chordwise centre of pressure: fixed at ``r_cp c`` below the spar, or (``aero_moving_cop = 1``)
  at ``x_cp = 0.82 alpha_e / pi + 0.05`` chords behind the leading edge, alpha_e = pi/2 - |psi|
  the acute angle between chord and stroke (0.46 at alpha_e = 90 deg, 0.05 edgewise);
- **rotational** lift (``aero_rotational``), Sane & Dickinson 2002:
  ``C_rot rho |r dphi| dpsi c^2 dr`` normal to the chord, ``C_rot = pi (0.75 - x0)``, at mid-chord
  (the circulation of the rotation, the three-quarter-chord theorem: it adds to the normal force
  as the rotation adds to the normal velocity of the three-quarter chord point);
- **added mass** (``aero_added_mass``): the fluid's kinetic energy of a flat plate (Kirchhoff),
  ``T_a = (pi/8) rho c^2 [v_n^2 + c^2 dpsi^2 / 32] dr`` with the normal velocity of the mid-chord
  ``v_n = -(r dphi cos psi + dpsi (1/2 - x0) c)``, added to the model's kinetic energy: Lagrange's
  equations give the stroke and pitch acceleration terms (Whitney & Wood's normal force
  ``-(pi/4) rho c^2 dv_n/dt``, its pitch moment, and the chordwise force and Munk moment they leave
  out), and the energy balance holds exactly (the fluid's energy returns each cycle);
- **rotational damping** (``aero_rotational_damping``): the drag of the pitching plate, a hinge
  torque ``-(1/2) rho C_rd dpsi |dpsi| c^4 dr [x0^4 + (1 - x0)^4] / 4`` (each chord element at
  distance x from the axis moves at x dpsi, drag ``(1/2) rho C_rd (x dpsi)^2``), C_rd = C_D(90 deg)
  of the translational curves unless given.

Every strip's alpha is the same (no induced velocity), so each sum over the strips is a moment of
the chord distribution, ``S(a, b) = sum c_hat^a r_hat^b dr_hat``, times powers of cbar and L_w:
the expressions do not grow with the number of strips (which sets how well the moments, and so
the forces, are integrated; docs/models.md shows the convergence).

The ``lift`` output is the vertical translational and rotational force. The added mass's vertical
force is ``-d/dt(m_a w sin psi)`` per strip (w = -v_n, normal plus chordwise Kirchhoff force), a
time derivative: its mean over a periodic cycle is zero, and the output (a function of the state)
leaves it out. The ``drag`` output is the translational drag magnitude.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
import sympy as sp

from ...errors import ModelError
from .aero import AeroModel, Dickinson1999Coefficients, WingGeometry, stroke_coefficients

if TYPE_CHECKING:
    from ...model.builder import ModelBuilder

__all__ = [
    "BLADE_ELEMENT_KEYS",
    "DEFAULT_STRIPS",
    "BladeElement",
    "beta_chord_strips",
    "strip_moment",
]

#: Span strips of the blade-element model unless ``aero_strips`` says otherwise: the SDAB's mean
#: lift and peak actuator force within 0.1 % of the converged values (docs/models.md).
DEFAULT_STRIPS = 40

#: The model keys of the blade-element model and the :class:`BladeElement` field each sets.
BLADE_ELEMENT_KEYS: dict[str, str] = {
    "aero_strips": "strips",
    "aero_rotational": "rotational",
    "aero_added_mass": "added_mass",
    "aero_rotational_damping": "rotational_damping",
    "aero_moving_cop": "moving_cop",
    "aero_x0": "x0",
}

ChordStrips = tuple[tuple[Any, Any, Any], ...]


def beta_chord_strips(n: int, r1: float, r2: float) -> ChordStrips:
    """Midpoint strips of Ellington's beta-distribution chord, ``c/cbar ~ r^(p-1) (1-r)^(q-1)``.

    ``p = r1 [r1 (1 - r1) / (r2^2 - r1^2) - 1]``, ``q = (1 - r1) [same bracket]`` (the beta
    distribution whose first moment is r1 and whose second is r2^2), normalised so that the
    strips' mean chord is cbar (``sum c_hat dr = 1``).

    Parameters
    ----------
    n : int
        Number of equal strips over the span.
    r1, r2 : float
        Dimensionless radii of the first and second moments of area [-].

    Returns
    -------
    tuple of (r_mid, c/cbar, dr)
        Dimensionless strip centres, chords and widths.
    """
    if not (isinstance(n, int | np.integer) and n >= 1):
        raise ModelError(f"aero_strips = {n} is not a whole number >= 1", where="model.aero_strips")
    bracket = r1 * (1 - r1) / (r2**2 - r1**2) - 1
    if not (0 < r1 < 1 and r2 > r1 and bracket > 0):
        raise ModelError(
            f"r1 = {r1}, r2 = {r2} give no beta-distribution chord",
            where="model.r2",
            fix="give 0 < r1 < r2 < sqrt(r1) (r2^2 < r1)",
        )
    p, q = r1 * bracket, (1 - r1) * bracket
    dr = 1.0 / n
    mid = (np.arange(n) + 0.5) * dr
    shape = mid ** (p - 1) * (1 - mid) ** (q - 1)
    shape = shape / float(np.sum(shape * dr))
    return tuple((float(m), float(c), dr) for m, c in zip(mid, shape, strict=True))


def strip_moment(strips: Sequence[tuple[Any, Any, Any]], a: int, b: int) -> Any:
    """``S(a, b) = sum c_hat^a r_hat^b dr_hat`` over the strips (numbers or SymPy expressions).

    Parameters
    ----------
    strips : sequence of (r_mid, c/cbar, dr)
        The strips.
    a, b : int
        Powers of the chord and of the span position.
    """
    terms = [c**a * r**b * dr for r, c, dr in strips]
    if any(isinstance(t, sp.Basic) for t in terms):
        return sp.Add(*terms)
    return float(math.fsum(terms))


#: The strip moments S(a, b) the forces use: (power of the chord, power of the span position).
_MOMENT_POWERS = ((1, 2), (1, 3), (2, 2), (2, 1), (3, 1), (4, 0))


@dataclass(frozen=True)
class BladeElement(AeroModel):
    """Whitney & Wood's blade-element model with switchable terms (module docstring).

    Parameters
    ----------
    strips : int
        Span strips N of the default chord distribution (:func:`beta_chord_strips` of the wing's
        r1, r2).
    rotational, added_mass, rotational_damping, moving_cop : bool
        The terms beside the translational force.
    x0 : float
        The hinge axis behind the leading edge [chords].
    translational : AeroModel
        The translational coefficient curves (Dickinson 1999).
    chord_strips : tuple of (r_mid, c/cbar, dr), optional
        The strips themselves (e.g. of a planform, possibly symbolic in its shape parameters),
        in place of the default distribution; ``strips`` is then ignored.
    rotational_damping_coefficient : float, optional
        C_rd [-] (default C_D at 90 deg of ``translational``).
    """

    strips: int = DEFAULT_STRIPS
    rotational: bool = True
    added_mass: bool = True
    rotational_damping: bool = True
    moving_cop: bool = True
    x0: float = 0.0
    translational: AeroModel = field(default_factory=Dickinson1999Coefficients)
    chord_strips: ChordStrips | None = None
    rotational_damping_coefficient: float | None = None

    @classmethod
    def from_keys(cls, **keys: float) -> BladeElement:
        """The model of the config keys :data:`BLADE_ELEMENT_KEYS` (switches 0 or 1).

        Raises
        ------
        ModelError
            An unknown key, a switch neither 0 nor 1, or a strip count that is not whole.
        """
        kw: dict[str, Any] = {}
        for key, value in keys.items():
            if key not in BLADE_ELEMENT_KEYS:
                raise ModelError(
                    f"unknown blade-element key {key!r}",
                    where=f"model.{key}",
                    fix=f"use one of {list(BLADE_ELEMENT_KEYS)}",
                )
            name = BLADE_ELEMENT_KEYS[key]
            if name == "strips":
                if not (float(value) == int(value) and value >= 1):
                    raise ModelError(
                        f"{key} = {value} is not a whole number >= 1", where=f"model.{key}"
                    )
                kw[name] = int(value)
            elif name == "x0":
                if not 0 <= float(value) < 1:
                    raise ModelError(
                        f"{key} = {value} is not in [0, 1)", where=f"model.{key}",
                        fix="give the hinge axis behind the leading edge in chords",
                    )  # fmt: skip
                kw[name] = float(value)
            else:
                if value not in (0, 1):
                    raise ModelError(
                        f"{key} = {value} is neither 0 nor 1", where=f"model.{key}",
                        fix="give 1 (the term on) or 0 (off)",
                    )  # fmt: skip
                kw[name] = bool(value)
        return cls(**kw)

    def coefficients(self, alpha: sp.Expr) -> tuple[sp.Expr, sp.Expr]:
        return self.translational.coefficients(alpha)

    def describe(self) -> str:
        on = [n for n in ("rotational", "added_mass", "rotational_damping", "moving_cop")
              if getattr(self, n)]  # fmt: skip
        n = len(self.chord_strips) if self.chord_strips is not None else self.strips
        return (
            f"blade element (Whitney & Wood 2010), {n} strips, x0 = {self.x0:g}, terms: "
            f"translational{''.join(', ' + t for t in on)}; {self.translational.describe()}"
        )

    def strips_of(self, r1: float, r2: float) -> ChordStrips:
        """The chord strips: :attr:`chord_strips`, else the beta distribution of r1, r2."""
        if self.chord_strips is not None:
            return tuple(self.chord_strips)
        return beta_chord_strips(self.strips, r1, r2)

    def _crd(self) -> float:
        if self.rotational_damping_coefficient is not None:
            return float(self.rotational_damping_coefficient)
        return float(self.translational.evaluate(np.pi / 2)[1])

    def _moments(self, strips: ChordStrips) -> dict[tuple[int, int], Any]:
        return {ab: strip_moment(strips, *ab) for ab in _MOMENT_POWERS}

    def declare(self, b: ModelBuilder, wing: WingGeometry) -> tuple[sp.Expr, sp.Expr]:
        """Add the strip forces (generalised forces) and the added mass to a wing model."""
        if wing.frozen_point is not None:
            raise ModelError(
                "frozen_aero_arms = 1 is the lumped force of the authors' code; the blade-element "
                "model integrates over the strips of the design",
                where="model.frozen_aero_arms",
                fix="set model.frozen_aero_arms = 0 (--formulation authors sets 1), or choose "
                'model.aero = "sinusoidal"',
            )
        C, v = wing.constants, wing.values
        phi, psi = wing.phi, wing.psi
        if self.chord_strips is None and wing.planform is not None:  # the planform's moments
            shape = dataclasses.replace(wing.planform, strips=self.strips)
            S = {(a, k): shape.strip_moment(k, a) for a, k in _MOMENT_POWERS}
        else:
            S = self._moments(self.strips_of(v["r1"], v["r2"]))
        rho, cb, L = C["rho_air"], wing.cbar, wing.wing_length
        x0 = sp.Float(self.x0) if self.x0 else sp.Integer(0)
        s = sp.sign(phi.dq)
        n_dir = _rotz(phi.q) * sp.Matrix([sp.cos(psi.q), 0, -sp.sin(psi.q)])  # chord normal
        Q = sp.zeros(2, 1)
        # translational: the force of all strips at the equivalent point of application
        CL, CD = stroke_coefficients(self.translational, psi.q, s)
        k = rho * phi.dq**2 / 2 * cb * L**3  # times S(1, 2): sum (1/2) rho (r dphi)^2 c dr
        lift = k * S[(1, 2)] * CL
        drag = k * S[(1, 2)] * CD
        drag_dir = sp.Matrix([sp.cos(phi.q), sp.sin(phi.q), 0])
        force = drag * s * drag_dir + sp.Matrix([0, 0, lift])
        if self.moving_cop:
            alpha_e = sp.pi / 2 - sp.Abs(psi.q)
            chord_arm = sp.Float(0.82) * alpha_e / sp.pi + sp.Float(0.05) - x0
        else:
            chord_arm = C["r_cp"]
        d_eq = chord_arm * cb * S[(2, 2)] / S[(1, 2)]
        Q += _generalised(wing, d_eq, L * S[(1, 3)] / S[(1, 2)], force)
        if self.rotational:
            c_rot = sp.pi * (sp.Rational(3, 4) - x0)
            f_rot = c_rot * rho * sp.Abs(phi.dq) * psi.dq * cb**2 * L**2 * S[(2, 1)]
            d_mid = (sp.Rational(1, 2) - x0) * cb * S[(3, 1)] / S[(2, 1)]
            Q += _generalised(wing, d_mid, L * S[(2, 2)] / S[(2, 1)], f_rot * n_dir)
            lift = lift + f_rot * n_dir[2]
        if self.rotational_damping:
            arm4 = (x0**4 + (1 - x0) ** 4) / 4
            tau = -rho * self._crd() / 2 * psi.dq * sp.Abs(psi.dq) * cb**4 * L * S[(4, 0)] * arm4
            Q += sp.Matrix([0, tau])
        b.generalised_force(list(Q))
        if self.added_mass:
            b.add_kinetic_energy(added_mass_energy(phi, psi, rho, cb, L, S, x0))
        return lift, drag

    def cycle_lift(self, dphi, psi, dpsi, *, wing_area, wing_length, air_density, r2, r1=0.49):
        """The ``lift`` output's strip sum along sampled kinematics [mN] (numerically).

        The same terms as the model's ``lift`` output; the added mass has no mean vertical force
        (module docstring) and is not part of it. The chord strips are :attr:`chord_strips` or
        those of ``r1`` and ``r2``.
        """
        strips = self.strips_of(r1, r2)
        S = self._moments(strips)
        dphi, psi, dpsi = (np.asarray(a, dtype=float) for a in (dphi, psi, dpsi))
        cbar = wing_area / wing_length
        CL, _ = self.translational.evaluate(np.pi / 2 + np.sign(dphi) * psi)
        lift = air_density * dphi**2 / 2 * cbar * wing_length**3 * S[(1, 2)] * CL
        if self.rotational:
            c_rot = np.pi * (0.75 - self.x0)
            f_rot = c_rot * air_density * np.abs(dphi) * dpsi * cbar**2 * wing_length**2 * S[(2, 1)]
            lift = lift - f_rot * np.sin(psi)
        return lift


def added_mass_energy(phi, psi, rho, cbar, L, S: Mapping, x0) -> sp.Expr:
    """The fluid's kinetic energy [mN mm] summed over the strips (module docstring).

    ``(pi/8) rho [dphi^2 cos^2 psi cbar^2 L^3 S(2,2) + 2 (1/2 - x0) dphi dpsi cos psi cbar^3 L^2
    S(3,1) + ((1/2 - x0)^2 + 1/32) dpsi^2 cbar^4 L S(4,0)]``.
    """
    m = sp.Rational(1, 2) - x0
    return (
        sp.pi / 8 * rho * (
            phi.dq**2 * sp.cos(psi.q) ** 2 * cbar**2 * L**3 * S[(2, 2)]
            + 2 * m * phi.dq * psi.dq * sp.cos(psi.q) * cbar**3 * L**2 * S[(3, 1)]
            + (m**2 + sp.Rational(1, 32)) * psi.dq**2 * cbar**4 * L * S[(4, 0)]
        )
    )  # fmt: skip


def _rotz(a: sp.Expr) -> sp.Matrix:
    return sp.Matrix([[sp.cos(a), -sp.sin(a), 0], [sp.sin(a), sp.cos(a), 0], [0, 0, 1]])


def _generalised(wing: WingGeometry, d: sp.Expr, span: sp.Expr, force: sp.Matrix) -> sp.Matrix:
    """J^T F of a force at the material point d below the spar at ``span`` (J with d held fixed,
    so that a centre of pressure moving along the chord does no spurious work)."""
    dd, rr = sp.Dummy("d"), sp.Dummy("r")
    q = sp.Matrix([wing.phi.q, wing.psi.q])
    J = wing.point(dd, rr).jacobian(q)
    return (J.T * force).subs({dd: d, rr: span})
