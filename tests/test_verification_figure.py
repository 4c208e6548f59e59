"""The verification's figure: coordinates by name, in degrees, the prediction beside the simulation."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np

from templatedesign import DesignResult
from templatedesign.present.display import draw_verification


def _lines(v):
    fig, ax = plt.subplots()
    try:
        draw_verification(v, ax)
        return ax, {ln.get_label(): np.asarray(ln.get_ydata()) for ln in ax.get_lines()}
    finally:
        plt.close(fig)


def test_verification_figure_names_degrees_and_prediction(sdab, sdab_result):
    v = sdab_result.verification
    assert v is not None and v.trajectory
    assert v.coordinates == tuple(sdab.coordinate_names)
    ax, lines = _lines(v)
    assert ax.get_ylabel() == "coordinates [deg]"
    assert ax.get_xlabel() == "phase of the cycle [-]"
    for j, name in enumerate(sdab.coordinate_names):
        assert sdab.coordinates[j].unit == "rad"
        # the curves are the stored cycles in degrees (an independent conversion of the arrays)
        np.testing.assert_allclose(
            lines[f"{name}, simulated"], np.degrees(np.asarray(v.trajectory["q"])[:, j])
        )
        np.testing.assert_allclose(
            lines[f"{name}, predicted"], np.degrees(np.asarray(sdab_result.trajectory["q"])[:, j])
        )
    html = v._repr_html_()
    assert all(f"{name}, predicted" in html for name in sdab.coordinate_names)


def test_verification_figure_survives_the_json_round_trip(sdab, sdab_result):
    back = DesignResult.from_json(sdab_result.to_json())
    assert back.verification.coordinates == tuple(sdab.coordinate_names)
    assert back.verification.coordinate_units == ("rad",) * len(sdab.coordinate_names)
    _, lines = _lines(back.verification)
    assert {f"{n}, {k}" for n in sdab.coordinate_names for k in ("predicted", "simulated")} <= set(
        lines
    )
