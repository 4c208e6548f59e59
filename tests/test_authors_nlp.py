"""The parts of the design NLP the authors' formulation needs, against independent computations:
the whole-state perturbation's kinematics, the relaxed passive rows, the objective in the model's
units, the shifted log-sum-exp, pulls towards 0, and limits on a perturbed actuated coordinate."""

from __future__ import annotations

import json

import numpy as np
import pytest

from templatedesign.cli import main
from templatedesign.design.problem import DesignNLP
from templatedesign.design.settings import Structure, Weights
from templatedesign.models import flapping_wing, resonator


def _theta(nlp, Y, weights=None):
    m = nlp.model
    consts = [m.constant_values()[k] for k in m.runtime_constant_names]
    return nlp.theta(Y, constants=consts, weights=weights or Weights(), data={})


def _template(N):
    t = np.arange(N) / N * 2 * np.pi
    return np.column_stack([0.7 * np.cos(t), 0.9 * np.cos(t + 1.3)])


def _swimmer():
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "examples" / "swimmer.py"
    spec = importlib.util.spec_from_file_location("swimmer_state_example", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod.swimmer()


@pytest.mark.parametrize("which", ["sdab", "swimmer"])
def test_state_perturbation_kinematics_by_hand(which):
    """Knot k's force from the state at k-1, k, k+1 of N + 1 non-periodic knots: velocities the
    template's central differences plus delta_0 Delta_v, the acceleration the central difference
    of the velocities (at knot 0 half the forward difference), evaluated here with the model's
    lumped form directly (the wing, and the three-link swimmer of the examples)."""
    N = 16
    model = flapping_wing("sdab") if which == "sdab" else _swimmer()
    n = model.n
    nlp = DesignNLP(model, Structure(knots=N, perturb="state"))
    assert nlp.dy_shape == (N + 1, 2 * n) and nlp.n_dy == 2 * n * (N + 1)
    rng = np.random.default_rng(0)
    t = np.arange(N) / N * 2 * np.pi
    Y = _template(N) if n == 2 else np.column_stack([0.3 * np.cos(t + j) for j in range(n)])
    dy = rng.normal(0, 0.05 if n == 2 else 0.01, nlp.dy_shape)
    p = np.array([par.initial for par in model.parameters])
    th = _theta(nlp, Y)
    out = nlp.evaluate(nlp.x_from(p, dy), th)
    Q, U = np.array(out[1]), np.array(out[2])
    d0 = model.parameter(model.time_scale).initial
    vt = (np.roll(Y, -1, axis=0) - np.roll(Y, 1, axis=0)) / 2
    v = np.vstack([vt, vt[:1]]) + d0 * dy[:, n:]  # N + 1 knots; the last is knot 0's template
    L = nlp.lumped
    f = np.array(L["f_effort"](p, model.constant_vector({}))).ravel()
    act = list(model.actuated_indices)
    for k in range(N):
        q = Y[k] + dy[k, :n]
        prev = v[k] if k == 0 else v[k - 1]
        qpp = (v[k + 1] - prev) / 2
        E = np.array(L["H_effort"](q, v[k], qpp)) @ f
        np.testing.assert_allclose(Q[k], q, rtol=0, atol=1e-14)
        scale = max(1.0, np.abs(E[act]).max())
        np.testing.assert_allclose(U[:, k], E[act], rtol=1e-12, atol=1e-12 * scale)


def test_state_perturbation_rows_steps_and_relaxed_passive_rows():
    N = 12
    nlp = DesignNLP(
        flapping_wing("sdab"), Structure(knots=N, perturb="state", underactuation_tol=0.5)
    )
    names = np.array(nlp.g_names, dtype=object)
    ua = np.flatnonzero(names == "underactuation")
    scale = nlp._passive_scale(1)
    np.testing.assert_allclose(nlp.ubg[ua], 0.5 / scale)
    np.testing.assert_allclose(nlp.lbg[ua], -0.5 / scale)
    rng = np.random.default_rng(1)
    dy = rng.normal(0, 0.05, nlp.dy_shape)
    p = np.array([par.initial for par in nlp.model.parameters])
    g = np.array(nlp.evaluate(nlp.x_from(p, dy), _theta(nlp, _template(N)))[6]).ravel()
    steps = g[names == "dy_step"].reshape(N, 4)  # knot k: Delta_{k+1} - Delta_k, not periodic
    np.testing.assert_allclose(steps, np.diff(dy, axis=0), atol=1e-13)


def test_raw_objective_is_the_authors_terms():
    """objective = raw: w_power mean ramp(P) [mW] with ramp(x) = x/2 (1 + x/sqrt(x^2+eps^2)),
    w_peak LSE(u) [mN] of the signed force, w_dy ||Delta||^2 / N over all N + 1 knots, and a pull
    w delta^2 towards 0."""
    N = 16
    model = flapping_wing("sdab")
    st = Structure(
        knots=N,
        perturb="state",
        objective="raw",
        peak="logsumexp-signed",
        lse_sharpness=1.0,
        power_smoothing=10.0,
    )
    nlp = DesignNLP(model, st)
    w = Weights(power=0.005, peak=0.75, dy=1e4, pulls={"delta": (0.0, 1.5e4)})
    th = _theta(nlp, _template(N), w)
    p = np.array([par.initial for par in model.parameters])
    nlp.set_lse_shift(th, p)
    dy = np.random.default_rng(2).normal(0, 0.01, nlp.dy_shape)
    out = nlp.evaluate(nlp.x_from(p, dy), th)
    U, V, J = np.array(out[2]).ravel(), np.array(out[3]).ravel(), float(out[5])
    P = U * V
    ramp = P / 2 * (1 + P / np.sqrt(P**2 + 10.0**2))
    top = U.max()
    lse = top + np.log(np.exp(U - top).sum())
    delta = p[model.param_names.index("delta")]
    want = 0.005 * ramp.mean() + 0.75 * lse + 1e4 * (dy**2).sum() / N + 1.5e4 * delta**2
    assert J == pytest.approx(want, rel=1e-10)


@pytest.mark.parametrize("beta", [5.0, 75.0, 500.0])
def test_log_sum_exp_peak_is_shifted_and_near_the_maximum(beta):
    """(1/beta) log sum exp(+-beta u_k) lies in [max|u|, max|u| + log(2N)/beta] and stays finite
    where the unshifted sum overflows (exp(500 |u|/u_ref) is inf for |u| > 1.42 u_ref)."""
    N = 40
    model = resonator()
    nlp = DesignNLP(model, Structure(knots=N, peak="logsumexp", lse_sharpness=beta))
    th = _theta(
        nlp,
        np.cos(np.arange(N) / N * 2 * np.pi)[:, None] * 3.0,
        Weights(power=0.0, peak=1.0, dy=0.0),
    )
    p = np.array([par.initial for par in model.parameters]) * 1.7
    nlp.set_lse_shift(th, p)
    out = nlp.evaluate(nlp.x_from(p), th)
    Un = np.array(out[2]).ravel() / nlp.u_ref[0]
    J = float(out[5])
    exact = np.abs(Un).max()
    assert np.isfinite(J)
    assert exact - 1e-12 <= J <= exact + np.log(2 * N) / beta + 1e-12
    if beta == 500.0:
        with np.errstate(over="ignore"):  # the unshifted sum overflows
            assert exact > 1.42 and np.isinf(np.log(np.exp(beta * Un).sum()))


def test_a_perturbed_actuated_coordinate_keeps_its_displacement_limit(capsys):
    """Every coordinate perturbed: the displacement limit holds on the perturbed stroke (it was
    checked on the template's, and this case ended at 0.3054 mm > 0.3 mm)."""
    argv = [
        "optimize",
        "--preset",
        "sdab",
        "--set",
        "solver.perturb=all",
        "--set",
        "weights.power=0.00207",
        "--set",
        "weights.dy=178",
        "--set",
        "weights.frequency_target_hz=300",
        "--set",
        "weights.frequency_weight=1",
        "--json",
        "--no-plots",
    ]
    assert main(argv) == 0
    doc = json.loads(capsys.readouterr().out)
    limit = 0.3
    assert doc["metrics"]["peak_actuator_displacement_mm"] <= limit * (1 + 1e-6)
    assert "actuator_displacement" in doc["active_constraints"]
