"""The ``transmission`` command: bootstrap over files, per-file fits, slow-poke check."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from test_transmission_data import cubic, sweeps, write_poke

from templatedesign.cli import main
from templatedesign.models.robobee.data import load_poke
from templatedesign.models.robobee.transmission_data import (
    check_poke,
    count_reversals,
    fit_transmission,
)

DATA = Path(__file__).parent / "data"
POKES = [str(DATA / f"poke{k}.csv") for k in (1, 2, 3)]


def run_json(capsys, *argv):
    code = main(["transmission", *argv, "--json"])
    out = capsys.readouterr().out
    return code, (json.loads(out) if out.strip() else None)


def test_reversals_count_cycles_not_noise():
    t = np.linspace(0, 1, 400)
    noise = 0.01 * np.random.default_rng(1).normal(size=t.size)
    assert count_reversals(np.concatenate([np.linspace(0, 0.2, 50), np.linspace(0.2, 0, 50)])) == 1
    assert count_reversals(0.2 * np.sin(2 * np.pi * t) + noise) == 2  # one cycle
    assert count_reversals(0.2 * np.sin(2 * np.pi * 5 * t) + noise) == 10  # five cycles


def test_real_pokes_are_quasi_static_and_tau2_is_not_identified(capsys):
    code, doc = run_json(capsys, *POKES)
    assert code == 0 and doc["bootstrap"] == "files" and doc["excluded"] == []
    files = {Path(f["path"]).name: f for f in doc["files"]}
    assert all(f["quasi_static"] for f in files.values())
    # the three recordings disagree: per-file tau2 of both signs
    tau2 = [files[f"poke{k}.csv"]["tau2"] for k in (1, 2, 3)]
    assert min(tau2) < 0 < max(tau2)
    # the files' own fits bracket the pooled value, and the interval spans them
    lo, hi = doc["tau2_ci"]
    assert lo <= min(tau2) + 1e-9 and hi >= max(tau2) - 1e-9 and lo < 0 < hi
    assert lo < doc["tau2"] < hi and doc["tau1_ci"][0] < doc["tau1"] < doc["tau1_ci"][1]
    # treating correlated frames as independent claims an interval about 9 times narrower
    assert hi - lo > 5 * (2 * 1.96 * doc["tau2_se_frames"])
    # independent recomputation of the pooled fit with one offset per file
    xs, ys, src = [], [], []
    from templatedesign.models.robobee.transmission_data import poke_curve

    for i, p in enumerate(POKES):
        x, a = poke_curve(load_poke(p))
        keep = np.isfinite(a) & (np.abs(x) < 0.2)
        xs.append(x[keep]), ys.append(a[keep]), src.append(np.full(keep.sum(), i))
    x, y, s = map(np.concatenate, (xs, ys, src))
    A = np.column_stack([(s == i).astype(float) for i in range(3)] + [x, x**3 / 3])
    coef = np.linalg.lstsq(A, y, rcond=None)[0]
    assert abs(coef[3]) == pytest.approx(doc["tau1"], rel=1e-9)
    assert abs(coef[4]) == pytest.approx(abs(doc["tau2"]), rel=1e-9)


def test_known_transmission_with_file_to_file_variation_is_covered(tmp_path):
    """Files from tau2 = 25 +- 10 (one per file): the interval covers the truth, the fit is near."""
    rng = np.random.default_rng(3)
    tracks = []
    for i in range(6):
        x = sweeps()[i % 3] * (1 if i < 3 else -1)
        t2 = 25.0 + 10.0 * rng.normal()
        p = write_poke(tmp_path / f"p{i}.csv", x, -cubic(x, 1.7, t2), noise=2e-4, seed=i)
        tracks.append(load_poke(p))
    fit = fit_transmission(tracks, n_boot=500)
    assert fit.bootstrap == "files" and fit.excluded == ()
    assert fit.tau1_ci[0] < 1.7 < fit.tau1_ci[1] and fit.tau2_ci[0] < 25.0 < fit.tau2_ci[1]
    assert fit.tau1 == pytest.approx(1.7, rel=0.05)


def test_a_cycling_recording_is_flagged_and_left_out(tmp_path, capsys):
    t = np.linspace(0, 1, 300)
    x = 0.18 * np.sin(2 * np.pi * 4 * t)  # four cycles of a driven actuator
    dyn = write_poke(tmp_path / "155hz.csv", x, -cubic(x, 1.7, 20.0), digits=9)
    assert check_poke(load_poke(dyn)).quasi_static is False
    code, doc = run_json(capsys, *POKES, str(dyn))
    assert code == 0 and doc["excluded"] == [str(dyn)]
    flagged = [f for f in doc["files"] if not f["quasi_static"]]
    assert len(flagged) == 1 and flagged[0]["reversals"] == 8 and "cycles" in flagged[0]["reason"]
    _, alone = run_json(capsys, *POKES)
    assert doc["tau1"] == alone["tau1"] and doc["tau2"] == alone["tau2"]  # not in the fit
    # only dynamic recordings: refused
    code = main(["transmission", str(dyn), "--json"])
    captured = capsys.readouterr()
    assert code == 2 and captured.out == "" and "no quasi-static poke" in captured.err


def test_bad_input_exit_2(tmp_path, capsys):
    assert main(["transmission", str(DATA / "mod1_static_155hz_180v.csv")]) == 2
    assert "expected 3 tracked points" in capsys.readouterr().err
    assert main(["transmission", str(tmp_path / "none.csv")]) == 2
    assert main(["transmission", POKES[0], "--x-limit", "0"]) == 2
    assert main(["transmission", POKES[0], "--boot", "3"]) == 2


def test_example_fits_the_shipped_pokes_as_their_paths_do(capsys):
    from templatedesign.models.robobee.data import SAMPLE_POKES

    assert [p.name for p in SAMPLE_POKES] == ["poke1.csv", "poke2.csv", "poke3.csv"]
    code, example = run_json(capsys, "--example", "--boot", "50")
    code2, named = run_json(capsys, *map(str, SAMPLE_POKES), "--boot", "50")
    assert code == code2 == 0
    assert example["tau1"] == named["tau1"] and example["tau2"] == named["tau2"]
    assert [Path(f["path"]).name for f in example["files"]] == [
        "poke1.csv",
        "poke2.csv",
        "poke3.csv",
    ]


def test_no_files_and_a_missing_file_name_the_way_out(capsys):
    assert main(["transmission"]) == 2
    assert "--example" in capsys.readouterr().err
    assert main(["transmission", "poke1.csv"]) == 2
    err = capsys.readouterr().err
    assert "poke1.csv: file not found" in err and "--example" in err
