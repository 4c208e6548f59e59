"""Tests of the measured-data loaders: both tracker layouts, missing cells, malformed files."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from templatedesign.errors import DataFormatError, UserInputError
from templatedesign.models.robobee.data import load_markers, load_poke, load_stroke_frequency

DATA = Path(__file__).parent / "data"


def _write(tmp_path: Path, name: str, text: str) -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


SHARED = """mass_A,,,B,,C,
t,x,y,x,y,x,y
0,1,2,3,4,5,6
0.1,1.1,2.1,3.1,4.1,5.1,6.1
0.2,1.2,2.2,,,5.2,6.2
0.3,1.3,2.3,3.3,4.3,5.3,6.3
"""

PER_POINT = """mass_A,,,mass_B,,,mass_C,,
t,x,y,t,x,y,t,x,y
0,1,2,0,3,4,0,5,6
0.1,1.1,2.1,0.1,3.1,4.1,0.1,5.1,6.1
0.2,1.2,2.2,0.2,,,0.2,5.2,6.2
0.3,1.3,2.3,0.3,3.3,4.3,0.3,5.3,6.3
"""


def test_real_kinematics_file():
    m = load_markers(DATA / "mod1_static_155hz_180v.csv")
    assert m.layout == "shared-time"
    assert m.point_names == ("mass_B", "C", "D", "E")
    assert m.xy.shape == (66, 4, 2) and m.t[0] == 0 and m.t[-1] == pytest.approx(1.3)
    assert m.lines[0] == 3 and m.missing == () and m.report == ()
    np.testing.assert_allclose(m.point(3)[62], [-16.66, 3.302])  # line 65, t = 1.24
    assert m.xy[38, 3, 1] == pytest.approx(-7.80e-02)  # written -7.80E-02 in the file


@pytest.mark.parametrize("text", [SHARED, PER_POINT])
def test_both_layouts_agree_and_interpolate_missing(tmp_path, text):
    m = load_markers(_write(tmp_path, "k.csv", text))
    assert m.n_points == 3 and m.n_frames == 4
    assert m.point_names[0] == "mass_A"
    np.testing.assert_allclose(m.t, [0, 0.1, 0.2, 0.3])
    np.testing.assert_allclose(m.point(1)[2], [3.2, 4.2])  # interpolated
    assert [(c.line, c.point, c.action) for c in m.missing] == [
        (5, m.point_names[1], "interpolated")
    ]
    assert any("missing on lines 5" in r for r in m.report)


def test_missing_policies(tmp_path):
    p = _write(tmp_path, "k.csv", SHARED.replace("0,1,2,3,4", "0,1,2,,"))
    kept = load_markers(p, missing="keep")
    assert np.isnan(kept.xy[0, 1]).all() and np.isnan(kept.xy[2, 1]).all()
    assert {c.action for c in kept.missing} == {"kept as NaN"}
    held = load_markers(p)
    np.testing.assert_allclose(held.point(1)[0], [3.1, 4.1])  # held at the start
    assert [c.action for c in held.missing] == ["held", "interpolated"]
    dropped = load_markers(p, missing="drop")
    assert dropped.n_frames == 2 and list(dropped.lines) == [4, 6]
    with pytest.raises(ValueError):
        load_markers(p, missing="zero")


def test_per_point_times_that_differ_are_interpolated(tmp_path):
    text = PER_POINT.replace("0.1,3.1,4.1", "0.15,3.15,4.15")
    m = load_markers(_write(tmp_path, "k.csv", text))
    assert any("time columns differ" in r for r in m.report)
    np.testing.assert_allclose(m.point(1)[1], [3.1, 4.1], atol=1e-12)


def test_empty_time_row_dropped(tmp_path):
    m = load_markers(_write(tmp_path, "k.csv", SHARED.replace("0.1,1.1", ",1.1")))
    assert m.n_frames == 3 and any("without a time" in r for r in m.report)


@pytest.mark.parametrize(
    ("text", "where", "what"),
    [
        (SHARED.replace("3.1,4.1", "3.1,abc"), "k.csv:4:5", "'abc'"),
        (SHARED.replace("t,x,y,x,y", "t,x,y,x,z"), "k.csv:2:5", "'z'"),
        (SHARED.replace("t,x,y,x,y,x,y", "time,x,y,x,y,x,y"), "k.csv:2:1", "start with t"),
        (SHARED.replace("0.3,1.3", "0.15,1.3"), "k.csv:6:1", "does not increase"),
        (SHARED.replace("0.1,1.1,2.1,3.1,4.1,5.1,6.1", "0.1,1.1,2.1,3.1,4.1,5.1,6.1,7"), "k.csv:4:8", "columns"),
        ("a\nt,x,y\n0,1,2\n", "k.csv:3:1", "only 3 lines"),
    ],
)  # fmt: skip
def test_malformed_marker_files(tmp_path, text, where, what):
    with pytest.raises(DataFormatError, match=what) as info:
        load_markers(_write(tmp_path, "k.csv", text))
    assert info.value.where.endswith(where) and info.value.fix
    assert isinstance(info.value, UserInputError)


def test_point_never_tracked(tmp_path):
    text = "\n".join(
        line if k < 2 else ",".join(line.split(",")[:3] + ["", ""] + line.split(",")[5:])
        for k, line in enumerate(SHARED.splitlines())
    )
    with pytest.raises(DataFormatError, match="fewer than two"):
        load_markers(_write(tmp_path, "k.csv", text))


def test_missing_file():
    with pytest.raises(DataFormatError, match="not found"):
        load_markers(DATA / "nope.csv")


def test_poke_files():
    for k in (1, 2, 3):
        m = load_poke(DATA / f"poke{k}.csv")
        assert m.n_points == 3 and m.n_frames > 20
    with pytest.raises(DataFormatError, match="expected 3 tracked points") as info:
        load_poke(DATA / "mod1_static_155hz_180v.csv")
    assert info.value.where.endswith(":2:1")


def test_stroke_frequency_tables():
    t = load_stroke_frequency(DATA / "mod1_a1_redo.csv")
    assert t.name == "mod1_a1_redo" and len(t.voltage_V) == 61
    np.testing.assert_array_equal(t.voltages, [120, 150, 160, 170, 180, 190, 200])
    v180 = t.at_voltage(180)
    assert np.all(np.diff(v180.frequency_hz) > 0) and v180.stroke_pp_deg.max() == 84.93
    np.testing.assert_allclose(t.normalized_stroke_deg_per_V, t.stroke_pp_deg / t.voltage_V)
    # pitch only where measured (0 in the file -> NaN)
    assert np.isnan(t.pitch1_deg[0]) and t.pitch1_deg[4] == 35.41
    assert np.isfinite(t.pitch1_deg).sum() == 7
    b = load_stroke_frequency(DATA / "bigbee_orig.csv")
    assert b.frequency_hz[0] == 70 and b.pitch2_deg[0] == 30.51


def test_stroke_frequency_empty_and_malformed(tmp_path):
    text = "Voltage,Frequency,Angle,spar1,spar2\n120,100,30,,\n120,,31,0,0\n150,100,40,20,\n"
    t = load_stroke_frequency(_write(tmp_path, "n.csv", text))
    assert len(t.voltage_V) == 2 and list(t.lines) == [2, 4]
    assert t.report == ("line 3: empty frequency; row dropped",)
    assert np.isnan(t.pitch2_deg).all() and t.pitch1_deg[1] == 20
    with pytest.raises(DataFormatError, match="'angle'") as info:
        load_stroke_frequency(_write(tmp_path, "m.csv", "Voltage,Frequency\n1,2\n"))
    assert info.value.where.endswith("m.csv:1:1")
    with pytest.raises(DataFormatError, match="'x'") as info:
        load_stroke_frequency(_write(tmp_path, "m.csv", "Voltage,Frequency,Angle\n1,2,x\n"))
    assert info.value.where.endswith("m.csv:2:3")
    with pytest.raises(DataFormatError, match="positive"):
        load_stroke_frequency(_write(tmp_path, "m.csv", "Voltage,Frequency,Angle\n0,2,3\n"))
