"""The three-link swimmer of examples/swimmer.py, checked by an independent simulation.

The equations of motion are written here by hand, in numpy, for the planar three-link chain in
absolute link angles phi = S theta (S: lower-triangular ones)::

    M_phi[i, j] = sum_k m_k a_ki a_kj cos(phi_i - phi_j) + I_i delta_ij
    c_phi[i]    = sum_j (sum_k m_k a_ki a_kj) sin(phi_i - phi_j) phi_j'^2

with centre k at p_k = sum_j a_kj e(phi_j), and the quasi-steady normal force of every link
F_k = -1/2 rho C_k A_k |v_n,k| v_n,k at p_k (v_n,k = sum_j a_kj phi_j' cos(phi_j - phi_k)), whose
generalised force is Q_phi[j] = sum_k a_kj cos(phi_j - phi_k) F_k. In the relative angles theta:
M = S' M_phi S, c = S' c_phi, Q = S' Q_phi, plus the joint springs and dampers. Nothing of the
library's simulator or of its sympy model is used.

Each actuator drives its joint through the *exact* cubic transmission theta_a = tau1 x +
tau2 x^3 / 3, as a mass m_act on the actuator coordinate x; the state is (x, passive angles) and
their rates. The optimised actuator force samples of the result drive it (trigonometric
interpolation of the N samples), and scipy integrates it to the periodic steady state (a few
periods, then Newton shooting on the period map).
"""

from __future__ import annotations

import importlib.util
import math
import tomllib
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import fsolve

ROOT = Path(__file__).resolve().parents[1]


def _example():
    spec = importlib.util.spec_from_file_location("swimmer_example", ROOT / "examples/swimmer.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


class Chain:
    """The swimmer's equations of motion, written independently of the library."""

    def __init__(self, params: dict[str, float], constants: dict[str, float], actuated, rho=1.0):
        c = constants
        self.p, self.c, self.rho = params, c, rho
        self.act = list(actuated)
        L1, L2, d = c["L1"], c["L2"], c["d_cp"]
        self.a = np.array([[L1 / 2, 0, 0], [L1, L2 / 2, 0], [L1, L2, d]])
        self.m = np.array([c["m1"], c["m2"], c["sigma_fin"] * params["A_fin"]])
        self.inertia = np.array([c["m1"] * L1**2 / 12, c["m2"] * L2**2 / 12, 0.0])
        self.cA = np.array(
            [c["c_body"] * c["A1"], c["c_body"] * c["A2"], c["c_fin"] * params["A_fin"]]
        )
        self.S = np.tril(np.ones((3, 3)))
        self.K = np.array([0.0, params["k2"], params["k3"]])
        self.B = np.array([c["b1"], c["b2"], c["b3"]])
        self.mass_weights = np.einsum("k,ki,kj->ij", self.m, self.a, self.a)
        tr = [("tau1", "tau2", "m_act", "k_act"), ("tau1_b", "tau2_b", "m_act_b", "k_act_b")]
        self.tr = {i: tr[j] for j, i in enumerate(self.act)}

    # ---------------------------------------------------------------- body, relative angles
    def drag(self, th, dth):
        """Normal force of each link [mN], its normal velocity [mm/ms], link angles."""
        phi, dphi = self.S @ th, self.S @ dth
        cosd = np.cos(phi[:, None] - phi[None, :])  # [j, k]
        vn = np.einsum("kj,j,jk->k", self.a, dphi, cosd)
        F = -0.5 * self.rho * self.cA * np.abs(vn) * vn
        return F, vn, phi

    def body(self, th, dth):
        """M(theta) and the rest r (Coriolis, springs, dampers, minus water) of M th'' + r."""
        phi, dphi = self.S @ th, self.S @ dth
        diff = phi[:, None] - phi[None, :]
        M_phi = self.mass_weights * np.cos(diff) + np.diag(self.inertia)
        c_phi = (self.mass_weights * np.sin(diff)) @ dphi**2
        F, _vn, _ = self.drag(th, dth)
        Q_phi = np.einsum("kj,jk,k->j", self.a, np.cos(diff), F)
        M = self.S.T @ M_phi @ self.S
        r = self.S.T @ (c_phi - Q_phi) + self.K * th + self.B * dth
        return M, r

    def outputs(self, th, dth):
        F, vn, phi = self.drag(th, dth)
        return {"thrust": float(F @ np.sin(phi)), "hydro_power": float(-(F @ vn))}

    def effort(self, th, dth, ddth, series: bool = True):
        """Actuator force (actuated rows) and residual (passive rows) of a motion theta(t)."""
        M, r = self.body(th, dth)
        E = M @ ddth + r
        out = E.copy()
        for i, (t1n, t2n, mn, kn) in self.tr.items():
            t1, t2, ma, ka = self.p[t1n], self.p[t2n], self.c[mn], self.c[kn]
            if series:  # the library's truncated series (paper eq. 11)
                D = t1 + t2 * th[i] ** 2 / t1**2
                Dinv = 1 / t1 - t2 * th[i] ** 2 / t1**4
                xinv = th[i] / t1 - t2 * th[i] ** 3 / (3 * t1**4)
                out[i] = D * E[i] + ma * Dinv * ddth[i] + ka * xinv
            else:
                x = _cubic_inverse(th[i], t1, t2)
                D = t1 + t2 * x**2
                dx = dth[i] / D
                ddx = (ddth[i] - 2 * t2 * x * dx**2) / D
                out[i] = D * E[i] + ma * ddx + ka * x
        return out

    # ---------------------------------------------------------------- forward dynamics
    def to_theta(self, y, dy):
        th, dth = y.copy(), dy.copy()
        J, b = np.ones(3), np.zeros(3)
        for i, (t1n, t2n, _m, _k) in self.tr.items():
            t1, t2 = self.p[t1n], self.p[t2n]
            x, dx = y[i], dy[i]
            th[i] = t1 * x + t2 * x**3 / 3
            J[i] = t1 + t2 * x**2
            dth[i] = J[i] * dx
            b[i] = 2 * t2 * x * dx**2
        return th, dth, J, b

    def rhs(self, t, s, force):
        y, dy = s[:3], s[3:]
        th, dth, J, b = self.to_theta(y, dy)
        M, r = self.body(th, dth)
        A = J[:, None] * M * J[None, :]
        rhs = -J * (M @ b + r)
        u = force(t)
        for j, (i, (_t1, _t2, mn, kn)) in enumerate(self.tr.items()):
            A[i, i] += self.c[mn]
            rhs[i] += u[j] - self.c[kn] * y[i]
        return np.concatenate([dy, np.linalg.solve(A, rhs)])


def _cubic_inverse(qa, t1, t2):
    x = qa / t1
    for _ in range(50):
        x -= (t1 * x + t2 * x**3 / 3 - qa) / (t1 + t2 * x**2)
    return x


def _trig_interpolant(u: np.ndarray, period: float):
    """Trigonometric interpolation of N uniform samples per column (exact at the samples)."""
    N = u.shape[0]
    C = np.fft.rfft(u, axis=0) / N
    k = np.arange(C.shape[0])
    w = np.where((k == 0) | ((N % 2 == 0) & (k == N // 2)), 1.0, 2.0)

    def force(t):
        ph = 2 * np.pi * k * t / period
        return (w[:, None] * (C.real * np.cos(ph)[:, None] - C.imag * np.sin(ph)[:, None])).sum(0)

    return force


def _steady_state(chain: Chain, force, period: float, y0, dy0, knots: int):
    def flow(s, n=1):
        sol = solve_ivp(chain.rhs, (0, n * period), s, args=(force,), method="DOP853",
                        rtol=1e-10, atol=1e-12)  # fmt: skip
        return sol.y[:, -1]

    s = flow(np.concatenate([y0, dy0]), 3)
    s = fsolve(lambda z: flow(z) - z, s, xtol=1e-11, full_output=True)[0]
    t = np.arange(knots) * period / knots
    sol = solve_ivp(chain.rhs, (0, period), s, args=(force,), method="DOP853", t_eval=t,
                    rtol=1e-11, atol=1e-12)  # fmt: skip
    # the period map's fixed point, to well below the 2 % compared (limited by the integration)
    assert np.abs(flow(s) - s).max() < 1e-5 * max(1.0, np.abs(s).max()), "no periodic orbit"
    return sol.y[:3].T, sol.y[3:].T


def _simulate(result, chain: Chain, knots: int):
    """Simulated motion [theta] and mean outputs under the result's actuator forces."""
    traj = result.trajectory
    period = traj["period"]
    force = _trig_interpolant(np.asarray(traj["u"]), period)
    q0, dq0 = np.asarray(traj["q"])[0], np.asarray(traj["dq"])[0]
    y0, dy0 = q0.copy(), dq0.copy()
    for i, (t1n, t2n, _m, _k) in chain.tr.items():
        t1, t2 = chain.p[t1n], chain.p[t2n]
        y0[i] = _cubic_inverse(q0[i], t1, t2)
        dy0[i] = dq0[i] / (t1 + t2 * y0[i] ** 2)
    Y, dY = _steady_state(chain, force, period, y0, dy0, knots)
    th = np.array([chain.to_theta(y, dy)[0] for y, dy in zip(Y, dY, strict=True)])
    dth = np.array([chain.to_theta(y, dy)[1] for y, dy in zip(Y, dY, strict=True)])
    outs = [chain.outputs(a, b) for a, b in zip(th, dth, strict=True)]
    means = {k: float(np.mean([o[k] for o in outs])) for k in outs[0]}
    return th, means


# ---------------------------------------------------------------------------- default run


@pytest.mark.parametrize("actuators", [1, 2])
def test_hand_written_equations_match_the_model(actuators):
    """The library's derivation (direct sympy effort) equals the hand-written chain."""
    ex = _example()
    model = ex.swimmer(actuators=actuators)
    rng = np.random.default_rng(actuators)
    params = {p.name: p.initial for p in model.parameters}
    params.update(tau2=2e-4, k2=1500.0, k3=800.0, A_fin=1200.0)
    if actuators == 2:
        params.update(tau2_b=1e-4)
    chain = Chain(params, ex.SWIMMER_CONSTANTS, model.actuated_indices)
    for _ in range(5):
        q, dq, ddq = rng.normal(0, 0.4, 3), rng.normal(0, 0.1, 3), rng.normal(0, 0.02, 3)
        lib = model.actuator_effort(q, dq, ddq, params)
        mine = chain.effort(q, dq, ddq, series=True)
        np.testing.assert_allclose(lib, mine, rtol=1e-10, atol=1e-9 * np.abs(mine).max())
        for name, value in chain.outputs(q, dq).items():
            np.testing.assert_allclose(model.output(name, q, dq, params), value, rtol=1e-10)
    # the forward dynamics invert the (exact-transmission) inverse dynamics
    y, dy = rng.normal(0, 0.3, 3), rng.normal(0, 0.1, 3)
    u = rng.normal(0, 50.0, len(model.actuated_indices))
    s = np.concatenate([y, dy])
    dds = chain.rhs(0.0, s, lambda t: u)[3:]
    th, dth, J, b = chain.to_theta(y, dy)
    e = chain.effort(th, dth, J * dds + b, series=False)
    np.testing.assert_allclose(e[list(model.actuated_indices)], u, rtol=1e-9)
    np.testing.assert_allclose(e[list(model.passive_indices)], 0.0, atol=1e-9 * np.abs(u).max())


# ---------------------------------------------------------------------------- slow: optimise


@pytest.mark.slow
@pytest.mark.parametrize("actuators", [1, 2])
def test_optimised_swimmer_agrees_with_an_independent_simulation(actuators):
    """Amplitudes and mean thrust of the optimised design, simulated by the chain above.

    Tolerances 1.5 % (amplitudes) and 1 % (mean thrust and power): the prediction differentiates
    the knots by central differences (N = 80: a relative error (pi / N)^2 / 6 ~ 3e-4 in the
    velocities, twice that in the quadratic drag), and the library's model truncates the
    transmission series where this simulation uses the exact cubic; with tau2 x_max^2 / tau1 <=
    0.1 (examples/swimmer.toml) the truncation error of the transmission ratio is of the order of
    that number squared, <= 1 %. Measured: at most 0.6 % on an amplitude (the two-actuator
    design's second joint, whose cubic is used up to that bound, 0.1) and 0.16 % on the mean
    thrust and power.

    The template, weights and bounds are those of examples/swimmer.toml, and its passive joints
    must follow the template: every passive coordinate's departure (``template_deviation``, the
    largest |q - template| over the cycle relative to the template's amplitude) below 0.25.
    Measured: departures 0.056 (theta2) and 0.041 (theta3) with one actuator, 0.090 (theta3) with
    two.
    """
    from templatedesign import (
        DesignProblem,
        DesignSpec,
        OutputBounds,
        Structure,
        Weights,
        sinusoid_template,
    )

    ex = _example()
    cfg = tomllib.loads((ROOT / "examples/swimmer.toml").read_text())
    model = ex.swimmer(actuators=actuators)
    knots = 80
    template = sinusoid_template(
        ["theta1", "theta2", "theta3"],
        cfg["template"]["amplitudes"],
        [math.radians(p) for p in cfg["template"]["phases_deg"]],
        knots=knots,
    )
    thrust_min = cfg["outputs"]["thrust"]["min_mean"]
    spec = DesignSpec(
        template=template,
        weights=Weights(**cfg["weights"]),
        data=cfg["constraints"],
        outputs={"thrust": OutputBounds(min_mean=thrust_min)},
    )
    result = DesignProblem(model, Structure(knots=knots)).solve(spec, verify=False)
    assert result.success, result.message
    np.testing.assert_allclose(result.metrics["mean_thrust"], thrust_min, rtol=1e-6)
    # the passive joints follow the template: departure < 25 %, recomputed here from the cycle
    deviation = result.solver["template_deviation"]
    assert set(deviation) == {model.coordinate_names[i] for i in model.passive_indices}
    q = np.asarray(result.trajectory["q"])
    for i in model.passive_indices:
        name = model.coordinate_names[i]
        mine = np.abs(q[:, i] - template.q[:, i]).max() / (np.ptp(template.q[:, i]) / 2)
        assert deviation[name] < 0.25, (name, deviation[name], result.message)
        np.testing.assert_allclose(mine, deviation[name], rtol=1e-6)
    chain = Chain(result.params, ex.SWIMMER_CONSTANTS, model.actuated_indices)
    th, means = _simulate(result, chain, knots)
    for j, name in enumerate(["theta1", "theta2", "theta3"]):
        sim_amp = (th[:, j].max() - th[:, j].min()) / 2
        np.testing.assert_allclose(sim_amp, result.metrics[f"amplitude_{name}"], rtol=0.015)
    np.testing.assert_allclose(means["thrust"], result.metrics["mean_thrust"], rtol=0.01)
    np.testing.assert_allclose(means["hydro_power"], result.metrics["mean_hydro_power"], rtol=0.01)
