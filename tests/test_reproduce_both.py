"""``reproduce --formulation both`` and Fig. 2's slices with the optimum's perturbation held."""

import contextlib
import io
import json

import matplotlib
import numpy as np
import pandas as pd
import pytest

from templatedesign.reproduce import FigureOutput, reproduce
from templatedesign.reproduce.both import compose_outputs

matplotlib.use("Agg")


def _png(path, width, height, value):
    import matplotlib.pyplot as plt

    plt.imsave(path, np.full((height, width, 3), value, dtype=float))
    return path


def test_composed_png_puts_each_run_in_its_own_column(tmp_path):
    for f in ("ours", "authors"):
        (tmp_path / f).mkdir()
    a = _png(tmp_path / "ours" / "f.png", 120, 80, 0.0)  # black
    b = _png(tmp_path / "authors" / "f.png", 90, 100, 1.0)  # white
    only = _png(tmp_path / "ours" / "g.png", 10, 10, 0.5)  # in one run only: not composed
    outputs = {
        "ours": FigureOutput("f", {"formulation": "ours", "x": 1}, [a, only], ["n1"]),
        "authors": FigureOutput("f", {"formulation": "authors", "x": 2}, [b], []),
    }
    out = compose_outputs("f", outputs, tmp_path)
    assert out.summary == {
        "formulation": "both",
        "ours": {"formulation": "ours", "x": 1},
        "authors": {"formulation": "authors", "x": 2},
    }
    composed = tmp_path / "f_both.png"
    assert out.files == [a, only, b, composed] and not (tmp_path / "g_both.png").exists()
    img = matplotlib.image.imread(composed)[..., :3]
    assert img.shape[1] == 120 + 90 and img.shape[0] > 100  # each at its own size, titles above
    # the left column shows the first run's image, the right the second's
    assert img[-40, 60].max() < 0.05 and img[-40, 120 + 45].min() > 0.95
    assert out.notes == ["ours: n1"]


@pytest.fixture(scope="module")
def fig2_runs(tmp_path_factory):
    from templatedesign.cli import main

    tmp = tmp_path_factory.mktemp("both")
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        code = main(["reproduce", "fig2", "--quick", "--formulation", "both", "--json",
                     "--out", str(tmp / "both")])  # fmt: skip
    assert code == 0
    doc = json.loads(buf.getvalue())
    # the separate run of ours (the authors' takes long: its equality with a separate run is
    # the same code path, checked on ours)
    ours = reproduce("fig2", tmp / "ours", quick=True)
    return tmp, doc, ours


@pytest.mark.slow
def test_fig2_under_both_formulations_is_the_two_runs_side_by_side(fig2_runs):
    tmp, doc, ours = fig2_runs
    assert doc["figure"] == "fig2" and doc["formulation"] == "both"
    s = doc["summary"]
    assert set(s) == {"formulation", "ours", "authors"} and s["formulation"] == "both"
    assert s["ours"] == json.loads(json.dumps(ours.summary))  # as the separate run gives it
    assert s["authors"]["formulation"] == "authors"
    assert s["ours"]["optimum"] != s["authors"]["optimum"]
    for f in ("ours", "authors"):  # each run's files in its own folder, nothing overwritten
        for ext in ("csv", "png", "svg"):
            assert (tmp / "both" / f / f"fig2.{ext}").stat().st_size > 0
    one = matplotlib.image.imread(tmp / "both" / "ours" / "fig2.png")
    both = matplotlib.image.imread(tmp / "both" / "fig2_both.png")
    assert both.shape[1] > one.shape[1] and both.shape[0] > one.shape[0]
    a = pd.read_csv(tmp / "both" / "ours" / "fig2.csv")
    b = pd.read_csv(tmp / "ours" / "fig2.csv")
    pd.testing.assert_frame_equal(a, b)


@pytest.mark.slow
@pytest.mark.parametrize("form", ["ours", "authors"])
def test_fig2_dy_fixed_slices_lie_above_the_reoptimised_ones(fig2_runs, form):
    """At the optimum the two evaluations agree; wherever the held perturbation still satisfies
    every row the re-optimisation keeps, re-optimising can only lower the objective."""
    tmp, doc, *_ = fig2_runs
    s = doc["summary"][form]
    J = s["objective"]
    assert s["objective_at_optimum_dy_fixed"] == pytest.approx(J, rel=1e-6)
    if form == "ours":
        # (under the authors' formulation the fixed-design re-optimisation, limited-memory
        # Hessian and the slices' 200 iterations, does not converge at the optimum: left blank)
        assert s["objective_at_optimum_reoptimised"] == pytest.approx(J, rel=1e-6)
    df = pd.read_csv(tmp / "both" / form / "fig2.csv")
    assert df["objective_dy_fixed"].notna().all() and s["evaluated_dy_fixed"] == len(df)
    held = df["objective"].notna() & (df["inner_violation_dy_fixed"] <= 1e-6)
    assert held.sum() == s["inner_feasible_dy_fixed"] >= 40
    excess = (df.loc[held, "objective_dy_fixed"] - df.loc[held, "objective"]) / J
    assert excess.min() >= -1e-6
    assert s["objective_excess_dy_fixed_inner_feasible"] == pytest.approx(
        [excess.min(), excess.max()], rel=1e-12
    )
    # away from the optimum in (A_w, m_w) the held perturbation leaves the passive dynamics
    aw = df[df["slice"] == "Aw-mw"]
    assert aw["underactuation_residual_dy_fixed"].max() > 1e-2
    # the grid point at the optimum's (A_w, m_w): both evaluations there agree
    k = (
        (aw["x"] / s["optimum"]["Aw"] - 1).abs() + (aw["y"] / s["optimum"]["mw"] - 1).abs()
    ).idxmin()
    assert aw.loc[k, "x"] == pytest.approx(s["optimum"]["Aw"], rel=1e-12)
    assert aw.loc[k, "y"] == pytest.approx(s["optimum"]["mw"], rel=1e-12)
    assert aw.loc[k, "objective_dy_fixed"] == pytest.approx(J, rel=1e-6)
    if form == "ours":
        assert aw.loc[k, "objective"] == pytest.approx(J, rel=1e-6)


def test_reproduce_all_under_both_formulations(tmp_path, monkeypatch, capsys):
    import templatedesign.reproduce as rep
    from templatedesign.cli import main

    monkeypatch.setattr(rep, "FIGURES", {"table1": "table1"})
    argv = [
        "reproduce",
        "all",
        "--quick",
        "--formulation",
        "both",
        "--json",
        "--out",
        str(tmp_path),
    ]
    assert main(argv) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["figure"] == "all" and doc["formulation"] == "both"
    s = doc["summary"]["table1"]
    assert s["formulation"] == "both"
    assert s["ours"]["formulation"] == "ours" and s["authors"]["formulation"] == "authors"
    assert s["ours"]["sdab"]["optimised"] != s["authors"]["sdab"]["optimised"]
    for f in ("ours", "authors"):
        assert (tmp_path / "table1" / f / "table1.csv").stat().st_size > 0
