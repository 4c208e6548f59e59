"""The examples run from the command line, and their designs pass physical checks.

Each script is run as a user runs it (a subprocess, ``--json``), must solve and verify by
simulation (how long it takes is no test's business: ``benchmarks/``). Their numbers are then checked against something independent of
the optimiser: a closed form (resonator), the power a damped motion must dissipate, the phase the
passive elbow must have, and the damping balance of the elbow (two-link arm).
"""

from __future__ import annotations

import importlib.util
import json
import math
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from helpers import HANG_GUARD_S

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"


def _run(script: str, *args: str) -> dict:
    proc = subprocess.run(
        [sys.executable, str(EXAMPLES / script), "--json", *args],
        capture_output=True,
        text=True,
        timeout=HANG_GUARD_S,
        env=dict(os.environ),
        cwd=ROOT,
    )
    assert proc.returncode == 0, f"{script} failed:\n{proc.stdout[-2000:]}\n{proc.stderr[-4000:]}"
    return json.loads(proc.stdout)


def _load(script: str):
    spec = importlib.util.spec_from_file_location(script.removesuffix(".py"), EXAMPLES / script)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


# ---------------------------------------------------------------------------- resonator


def test_resonator_example_matches_closed_form():
    out = _run("resonator.py")
    imp, res = out["impedance_matching"], out["resonance"]
    for case in (imp, res):
        assert case["success"] and case["verification"]["ok"]
    np.testing.assert_allclose(imp["params"]["tau1"], imp["closed_form"]["tau1"], rtol=1e-6)
    np.testing.assert_allclose(res["params"]["k"], res["closed_form"]["k_resonant"], rtol=1e-6)
    # the peak over 80 knots of a sinusoid is within 1 - cos(pi/80) of its amplitude
    np.testing.assert_allclose(
        imp["peak_actuator_force_mN"], imp["closed_form"]["peak_force"], rtol=2e-3
    )
    np.testing.assert_allclose(
        res["peak_actuator_force_mN"], res["closed_form"]["peak_force_resonant"], rtol=2e-3
    )


# ---------------------------------------------------------------------------- two-link arm

A1, A2, LAG = 0.5, 0.6, math.pi / 3  # the swing template
B1, B2 = 2.0, 20.0  # joint damping [mN mm ms/rad]


def _dissipated_power(frequency_hz: float) -> float:
    """Mean power [mW] the joint dampers take from the template motion (closed form)."""
    w = 2 * math.pi * frequency_hz / 1000.0
    return 0.5 * w**2 * (B1 * A1**2 + B2 * A2**2)


@pytest.fixture(scope="module")
def arm_json():
    return _run("arm2link.py", "--sweep")


def test_arm_example_solves_and_verifies(arm_json):
    doc = arm_json
    assert doc["success"], doc["status"]
    assert doc["verification"]["ok"], doc["verification"]["message"]
    assert doc["verification"]["converged"]
    assert max(doc["verification"]["relative_errors"].values()) < 0.01
    # the design follows the template: the passive elbow is hardly perturbed
    assert doc["max_abs_dy_rad"] < 0.01
    np.testing.assert_allclose(doc["metrics"]["amplitude_elbow"], A2, rtol=0.01)


def test_arm_energy_balance(arm_json):
    """In a periodic motion the actuator's net power is what the dampers dissipate."""
    for m in (arm_json["metrics"], arm_json["simulated_metrics"]):
        np.testing.assert_allclose(m["net_mech_power_mW"], m["mean_dissipation"], rtol=2e-3)
    # and that is the damping power of the template motion at the chosen frequency
    f = arm_json["metrics"]["frequency_hz"]
    np.testing.assert_allclose(
        arm_json["metrics"]["mean_dissipation"], _dissipated_power(f), rtol=0.02
    )


def test_arm_optimum_is_resonant(arm_json):
    """At the optimum the actuator does not take power back (force in phase with velocity)."""
    m, m0 = arm_json["metrics"], arm_json["initial_metrics"]
    assert m["mean_mech_power_mW"] <= 1.01 * m["net_mech_power_mW"]
    assert m0["mean_mech_power_mW"] > 1.2 * m0["net_mech_power_mW"]
    assert m["peak_actuator_force_mN"] < 0.5 * m0["peak_actuator_force_mN"]


def test_arm_sweep_power_grows_as_frequency_squared(arm_json):
    rows = arm_json["sweep"]
    assert rows and all(r["success"] for r in rows)
    for r in rows:
        # at fixed kinematics the actuator supplies at least the dissipated power
        assert r["mean_mech_power_mW"] >= 0.98 * _dissipated_power(r["frequency_hz"])
    low = [r for r in rows if r["frequency_hz"] <= 30.0]
    for r in low:  # below the resonance limit it supplies exactly that
        np.testing.assert_allclose(
            r["mean_mech_power_mW"], _dissipated_power(r["frequency_hz"]), rtol=0.03
        )


def test_arm_elbow_phase_and_damping_balance():
    """The simulated elbow lags the shoulder as the template asks, for the physical reason.

    The elbow's first harmonic balances its damper against the coupling to the shoulder:
    b2 w A2 = a w^2 A1 sin(lag), a = m2 (c2^2 + rg2^2 + l1 c2) (linearised elbow equation).
    """
    arm = _load("arm2link.py")
    model, template = arm.arm_model(), arm.swing_template()
    r = arm.design(model, template)
    assert r.ok
    sim = r.verification.trajectory
    Z = np.fft.rfft(np.asarray(sim["q"]), axis=0)[1]
    ratio = abs(Z[1]) / abs(Z[0])
    lag = float(np.angle(Z[0]) - np.angle(Z[1]))
    assert abs(math.degrees(lag) - math.degrees(LAG)) < 1.0
    np.testing.assert_allclose(ratio, A2 / A1, rtol=0.02)
    p = r.params
    consts = model.constant_values()
    m2 = consts["m_total"] * p["mu2"]
    a = m2 * (p["c2"] ** 2 + consts["rg2"] ** 2 + consts["l1"] * p["c2"])
    w = 2 * math.pi * r.metrics["frequency_hz"] / 1000.0
    np.testing.assert_allclose(a * w * math.sin(lag) / ratio, consts["b2"], rtol=0.05)


def test_arm_vertical_plane_verifies():
    doc = _run("arm2link.py", "--vertical")
    assert doc["success"] and doc["verification"]["ok"], doc["verification"]["message"]


# ---------------------------------------------------------------------------- the guide


def _guide_blocks() -> list[str]:
    text = (ROOT / "docs" / "guide.md").read_text()
    return [m.group(1) for m in re.finditer(r"```python\n(.*?)```", text, re.DOTALL)]


def test_guide_runs(tmp_path, monkeypatch, capsys):
    """Every Python block of docs/guide.md runs, in order, in one namespace; its arm verifies."""
    monkeypatch.chdir(tmp_path)
    ns: dict = {"__name__": "guide"}
    blocks = _guide_blocks()
    assert len(blocks) >= 10
    for i, block in enumerate(blocks):
        try:
            exec(compile(block, f"docs/guide.md, python block {i + 1}", "exec"), ns)
        except Exception as exc:  # name the block that failed
            raise AssertionError(f"python block {i + 1} of docs/guide.md failed: {exc}") from exc
    out = capsys.readouterr().out
    assert "not a product of a design factor and a kinematic factor" in out  # section 13
    result = ns["result"]
    assert result.ok and result.verification.ok
    assert (tmp_path / "arm-out" / "cycle.png").exists()
    assert ns["table"]["success"].all()
    # section 16: an output floor met exactly and reported active
    h = ns["h"]
    assert h.ok and "output:dissipation:min_mean" in h.active_constraints
    assert abs(h.metrics["mean_dissipation"] - 0.1) <= 1e-6
    # the guide's model is the example's model, physics and design parameters alike
    arm = _load("arm2link.py").arm_model()
    assert ns["model"].content_hash == arm.content_hash
    assert ns["model"].parameters == arm.parameters
    assert ns["model"].constants == arm.constants
