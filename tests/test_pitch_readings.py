"""The two readings of the tables' pitch columns (projected spar angles) against hand-computed cases."""

from __future__ import annotations

import math

import numpy as np
import pytest

from templatedesign.errors import ConfigError
from templatedesign.models.robobee.kinematics.pitch import (
    DEFAULT_PITCH_READING,
    PITCH_READINGS,
    pitch_as_projected,
    pitch_from_spar_projection,
    table_pitch_amplitude,
)
from templatedesign.reproduce.manifest import load_manifest


def test_authors_conversion_known_cases():
    # a = 0: the spar is seen at zero angle, no pitch; a = a0: the true angle, 90 deg of pitch
    assert pitch_from_spar_projection(0.0, 45.0) == pytest.approx(0.0, abs=1e-12)
    for a0 in (30.0, 45.0, 45.45, 60.0):
        assert pitch_from_spar_projection(a0, a0) == pytest.approx(90.0, abs=1e-9)
    # a0 = 45 deg (tan a0 = 1): tan a = 1/2 -> cos psi = 1/2 -> psi = 60 deg
    assert pitch_from_spar_projection(math.degrees(math.atan(0.5)), 45.0) == pytest.approx(60.0)
    # a0 = 60, a = 30: tan a / tan a0 = 1/3 -> psi = acos(2/3) = 48.19 deg
    assert pitch_from_spar_projection(30.0, 60.0) == pytest.approx(48.1896851, abs=1e-6)
    # the default a0 is the authors' 45 deg
    assert pitch_from_spar_projection(20.0) == pytest.approx(pitch_from_spar_projection(20.0, 45.0))


def test_authors_conversion_inverts_its_projection():
    """tan a = tan a0 (1 - cos psi) forwards, the conversion backwards: psi comes back."""
    psi = np.linspace(0.0, 170.0, 35)
    for a0 in (36.18, 45.8, 47.0):
        a = np.degrees(np.arctan(np.tan(np.radians(a0)) * (1 - np.cos(np.radians(psi)))))
        np.testing.assert_allclose(pitch_from_spar_projection(a, a0), psi, atol=1e-9)


def test_authors_conversion_rejects_impossible_projections():
    with pytest.raises(ValueError, match="rest angle"):
        pitch_from_spar_projection(10.0, 90.0)
    with pytest.raises(ValueError, match=r"\[0, 2\]"):
        pitch_from_spar_projection(70.0, 45.0)  # tan 70 / tan 45 = 2.75
    with pytest.raises(ValueError, match=r"\[0, 2\]"):
        pitch_from_spar_projection(-5.0, 45.0)


def test_projected_reading_is_the_angle_itself():
    assert pitch_as_projected(39.43) == 39.43
    np.testing.assert_array_equal(pitch_as_projected([10.0, 40.0]), [10.0, 40.0])


def test_table_pitch_converts_each_column_then_averages():
    a, a0 = [39.43, 39.16], [45.45, 45.8]  # sdab1 at 170 Hz, 180 V; wing 1A's spars
    each = [math.degrees(math.acos(1 - math.tan(math.radians(x)) / math.tan(math.radians(y))))
            for x, y in zip(a, a0)]  # fmt: skip
    assert table_pitch_amplitude(a, a0, "authors") == pytest.approx(np.mean(each), rel=1e-12)
    assert table_pitch_amplitude(a, a0, "projected") == pytest.approx(39.295)
    # the authors' reading gives a larger pitch (a < a0 is near 90 deg) than the projected one
    assert table_pitch_amplitude(a, a0, "authors") > 75.0
    # an unrecorded column (NaN) drops out; nothing recorded gives NaN
    assert table_pitch_amplitude([39.43, np.nan], a0, "authors") == pytest.approx(each[0])
    assert math.isnan(table_pitch_amplitude([np.nan, np.nan], a0, "authors"))
    # without rest angles the authors' default of 45 deg is used
    assert table_pitch_amplitude([30.0, 30.0]) == pytest.approx(
        pitch_from_spar_projection(30.0, 45.0)
    )
    with pytest.raises(ValueError, match="unknown pitch reading"):
        table_pitch_amplitude(a, a0, "mean")
    assert DEFAULT_PITCH_READING == "authors" and set(PITCH_READINGS) == {"authors", "projected"}


def test_manifest_spar_rest_angles_and_authors_wing_length(tmp_path):
    man = load_manifest()
    assert man.tables["sdab1"].spar_rest_angles_deg == (45.45, 45.8)
    assert man.tables["mod4_b_h2"].spar_rest_angles_deg == (45.0, 46.0)
    assert man.tables["sdab1"].authors_wing_length_mm == pytest.approx(12.42 + 2.3 + 3.28)
    assert man.tables["mod4_b_h2"].authors_wing_length_mm == pytest.approx(13.8 + 2.3 + 3.28)
    bad = tmp_path / "m.toml"
    bad.write_text('[tables.t]\nfiles = ["t.csv"]\nspar_rest_angles_deg = [45.0, 95.0]\n')
    with pytest.raises(ConfigError, match="two angles"):
        load_manifest(bad)
    bad.write_text('[tables.t]\nfiles = ["t.csv"]\nauthors_wing_length_mm = -1\n')
    with pytest.raises(ConfigError, match="positive"):
        load_manifest(bad)
