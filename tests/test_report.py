"""The HTML report, the animation, notebook display and the terminal table of a design."""

import json
import math
import re
import tomllib
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest

from templatedesign.cli import main
from templatedesign.cycle.metrics import flat_metrics


class _Page(HTMLParser):
    """Collects tags, attributes, numeric cells (by table id and row key) and texts by id."""

    def __init__(self):
        super().__init__(convert_charrefs=True)
        self.tags = []
        self.attrs = []
        self.cells = {}  # (table id, row key) -> [(shown text, data-value)]
        self.text_by_id = {}
        self._table = None
        self._row = None
        self._cell = None
        self._ids = []  # open elements with an id: (tag, id, [text])
        self.text = []

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        self.tags.append(tag)
        self.attrs.extend((tag, k, v) for k, v in attrs)
        if tag == "table":
            self._table = a.get("id")
        elif tag == "tr":
            self._row = a.get("data-key")
        elif tag == "td" and "data-value" in a:
            self._cell = [a["data-value"], ""]
        if "id" in a:
            self._ids.append((tag, a["id"], []))

    def handle_endtag(self, tag):
        if tag == "td" and self._cell is not None:
            key = (self._table, self._row)
            self.cells.setdefault(key, []).append((self._cell[1], float(self._cell[0])))
            self._cell = None
        if self._ids and self._ids[-1][0] == tag:
            _, ident, parts = self._ids.pop()
            self.text_by_id[ident] = "".join(parts)

    def handle_data(self, data):
        self.text.append(data)
        if self._cell is not None:
            self._cell[1] += data
        for _, _, parts in self._ids:
            parts.append(data)


def _parse(text):
    page = _Page()
    page.feed(text)
    page.close()
    return page


def _shown_matches(shown, value):
    """The visible number is the value to the 4 significant figures shown."""
    if value == 0:
        return shown == "0"
    return math.isclose(float(shown), value, rel_tol=1e-3)


@pytest.fixture(scope="module")
def design_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("report")
    import contextlib
    import io

    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        code = main(
            ["optimize", "--preset", "sdab", "--json", "--out", str(out), "--report", "--animate"]
        )
    assert code == 0
    doc = json.loads(buf.getvalue())
    return out, doc, (out / "report.html").read_text(encoding="utf-8")


def test_report_parses_and_holds_the_numbers_of_the_json_document(design_run):
    out, doc, text = design_run
    assert doc["report"] == str(out / "report.html")
    page = _parse(text)
    assert page.tags[0] == "html" and "body" in page.tags and "svg" in page.tags
    for k, v in doc["params"].items():
        (o_shown, o_val), (v_shown, v_val) = page.cells[("design-table", k)]
        assert o_val == doc["initial_params"][k] and v_val == v
        assert _shown_matches(o_shown, o_val) and _shown_matches(v_shown, v_val)
    requested = [
        v for (tid, _), cs in page.cells.items() if tid == "requested-table" for _, v in cs
    ]
    for k, v in doc["requested"].items():
        for x in v.values() if isinstance(v, dict) else [v]:
            for y in x.values() if isinstance(x, dict) else [x]:
                assert y in requested, k
    init = flat_metrics(doc["initial_metrics"])  # per-actuator rows: actuators.NAME.FIELD
    for k, v in flat_metrics(doc["metrics"]).items():
        (_, o_val), (shown, val) = page.cells[("metrics-table", k)]
        assert val == v and o_val == init[k] and _shown_matches(shown, val)
    ver = doc["verification"]
    rows = page.cells
    compared = [c for (tid, _), cs in rows.items() if tid == "verification-table" for c in cs]
    values = [v for _, v in compared]
    for k in ver["predicted"]:
        assert ver["predicted"][k] in values and ver["simulated"][k] in values
        assert ver["relative_errors"][k] in values
    stability = [v for (tid, _), cs in rows.items() if tid == "stability-table" for _, v in cs]
    assert ver["floquet_multiplier"] in stability
    phases = [v for (tid, _), cs in rows.items() if tid == "phase-table" for _, v in cs]
    assert sorted(phases) == sorted(ver.get("phase_errors_deg", {}).values())
    body = "".join(page.text)
    for name in doc["active_constraints"]:
        assert name in page.text_by_id["constraints"]
    versions = doc["solver"]["versions"]
    assert versions["casadi"] in page.text_by_id["versions-table"]
    assert versions["templatedesign"] in page.text_by_id["versions-table"]
    assert "verified by simulation" in body


def test_report_config_reads_back_to_the_run_config(design_run):
    from templatedesign.config.schema import validate

    _, _, text = design_run
    toml = _parse(text).text_by_id["config-toml"]
    assert validate(tomllib.loads(toml)) == validate({"preset": "sdab"})


def test_report_has_no_external_resource(design_run):
    _, _, text = design_run
    page = _parse(text)
    assert not re.search(r"https?:|ftp:|//[a-z0-9]", text, re.I)
    assert "@import" not in text and "@font-face" not in text
    assert not set(page.tags) & {"link", "img", "iframe", "object", "embed", "video", "audio"}
    for tag, key, value in page.attrs:
        if key in ("src", "href", "xlink:href", "action", "poster", "srcset"):
            assert value.startswith(("#", "data:")), (tag, key, value[:80])
    for m in re.finditer(r"url\(([^)]*)\)", text):
        assert m.group(1).strip("'\"").startswith(("#", "data:")), m.group(0)
    # ids stay unique with several inline figures
    ids = [v for _, k, v in page.attrs if k == "id"]
    assert len(ids) == len(set(ids))
    assert len(text) < 2_000_000  # the figures are not rasterised at full resolution


def test_gif_frames_and_size(design_run):
    from PIL import Image

    from templatedesign.present.animate import DEFAULT_FRAMES

    out, doc, _ = design_run
    with Image.open(doc["animation"]) as im:
        assert im.format == "GIF"
        assert im.n_frames == DEFAULT_FRAMES >= 20
        assert im.size[0] == 640 and 250 <= im.size[1] <= 640
        assert im.info.get("loop") == 0 and im.info.get("duration") == 50
        im.seek(0)
        first = np.asarray(im.convert("L"), float)
        im.seek(DEFAULT_FRAMES // 4)
        quarter = np.asarray(im.convert("L"), float)
    # the motion moves: a quarter cycle later some pixels changed, most of the figure did not
    changed = np.mean(np.abs(first - quarter) > 30)
    assert 1e-4 < changed < 0.2
    assert (out / "motion.gif").stat().st_size < 1_500_000


def test_wing_section_is_the_chord_at_the_centre_of_pressure(sdab, sdab_result):
    from templatedesign.models.robobee.draw import WingSection
    from templatedesign.present.animate import draw_hook

    assert draw_hook(sdab) is WingSection
    r = sdab_result
    art = WingSection(sdab, r.params, r.trajectory)
    chord = np.linalg.norm(art.te - art.le, axis=1)
    np.testing.assert_allclose(chord, math.sqrt(r.params["cbar2"]), rtol=1e-12)
    # The leading edge sweeps the arc r1 L_w * (stroke peak to peak) of the result's metrics.
    radius = sdab.constant_values()["r1"] * r.metrics["wing_length_mm"]
    arc = np.ptp(art.le[:, 0])
    np.testing.assert_allclose(arc, radius * 2 * math.radians(r.metrics["stroke_amplitude_deg"]))
    # At the largest stroke speed the chord's pitch from the vertical is the hinge angle.
    psi = np.asarray(r.trajectory["q"])[:, 1]
    d = art.te - art.le
    np.testing.assert_allclose(np.arctan2(d[:, 0], -d[:, 1]), psi, atol=1e-12)


def test_user_model_is_animated_by_its_coordinates(tmp_path):
    """A model whose family draws nothing is drawn coordinate by coordinate; a family's own
    artist: tests/test_model_factory.py::test_a_family_of_ones_own_gives_its_formulation_and_its_drawing."""
    from PIL import Image

    from templatedesign.config.files import build
    from templatedesign.config.schema import validate
    from templatedesign.design.solve import DesignProblem
    from templatedesign.present import animate

    b = build(validate({"preset": "resonator"}))
    r = DesignProblem(b.model, b.structure).solve(b.spec)
    assert animate.draw_hook(b.model) is None
    path = animate.write_gif(b.model, r, tmp_path / "m.gif", frames=20)
    with Image.open(path) as im:
        assert im.n_frames == 20


def test_reprs_are_short_and_html_is_small(sdab_result):
    r = sdab_result
    text = repr(r)
    assert len(text) < 300 and r.status in text and "verified" in text
    assert f"cbar2={r.params['cbar2']:.4g}" in text
    assert len(repr(r.verification)) < 200
    html_text = r._repr_html_()
    assert len(html_text) < 100_000 and "<svg" in html_text
    page = _parse(html_text)
    shown = [v for cs in page.cells.values() for _, v in cs]
    for k in r.params:
        assert r.params[k] in shown
    assert len(r.verification._repr_html_()) < 100_000
    ax = r.plot()
    assert len(ax.lines) == 6  # two coordinates: original, optimised, simulated
    anim = r.animate(frames=20)
    import matplotlib.pyplot as plt

    plt.close("all")
    assert anim is not None


@pytest.fixture(scope="module")
def small_sweep(tmp_path_factory):
    from templatedesign.sweep import run_sweep

    out = tmp_path_factory.mktemp("sweep") / "small.parquet"
    return run_sweep(
        {"preset": "resonator"},
        grid={"weights.power": [1.0, 0.5]},
        # a case refused at build time and one the solver finds infeasible
        explicit=[{}, {"fixed.k": 1e9}, {"constraints.max_force_mN": 0.001}],
        out=out,
        workers=1,
    )


def test_sweep_repr_and_report(small_sweep, capsys):
    res = small_sweep
    assert len(repr(res)) < 200 and "ran=6" in repr(res) and "failed=4" in repr(res)
    assert len(res._repr_html_()) < 100_000
    assert main(["sweep", "--summary", str(res.path), "--json", "--report"]) == 0
    doc = json.loads(capsys.readouterr().out)
    text = Path(doc["report"]).read_text(encoding="utf-8")
    page = _parse(text)
    shown = {tid: [v for _, v in cs] for (tid, _), cs in page.cells.items()}
    assert doc["cases"] == 6 and doc["by_status"]["invalid"] == 2
    assert doc["by_status"]["Infeasible_Problem_Detected"] == 2
    values = [v for (tid, _), cs in page.cells.items() if tid == "status-table" for _, v in cs]
    assert sorted(values) == sorted(doc["by_status"].values())
    best = [v for (tid, _), cs in page.cells.items() if tid == "best-table" for _, v in cs]
    for rec in doc["best"]:
        assert rec["objective"] in best
    failures = page.text_by_id["failures-table"]
    assert "outside its bounds" in failures and "Infeasible_Problem_Detected" in failures
    assert "fig-scatter" in page.text_by_id or "fig-scatter" in text
    assert shown  # some numeric cells
    assert not re.search(r"https?:", text)


def test_terminal_table_lists_parameters_with_units(sdab, sdab_result):
    import io

    from rich.console import Console

    from templatedesign.cli.tables import design_table

    console = Console(width=100, record=True, file=io.StringIO())
    console.print(design_table(sdab, sdab_result))
    text = console.export_text()
    for p in sdab.parameters:
        assert re.search(rf"│ {p.name}\s+│ {re.escape(p.unit)}\s+│", text)
    assert "flapping_wing[sdab]" in text  # markup-like names are shown as they are
    assert f"{sdab_result.metrics['mean_lift_mg']:.2f}" in text


def test_toml_writer_round_trips():
    from templatedesign.config.toml_out import dumps

    doc = {
        "name": 'a "quoted"\nline',
        "n": 3,
        "x": 0.1,
        "big": float("inf"),
        "flag": False,
        "skip": None,
        "list": [1.0, 2.5],
        "table": {"dotted.key": 1, "sub": {"deep": "yes"}, "empty": {}},
        "points": [{"name": "a", "weight": 1.0}],
    }
    back = tomllib.loads(dumps(doc))
    expect = {k: v for k, v in doc.items() if v is not None}
    assert back == expect
    nan = tomllib.loads(dumps({"v": float("nan")}))["v"]
    assert math.isnan(nan)
    with pytest.raises(TypeError):
        dumps({"v": object()})


@pytest.mark.slow
def test_reproduce_report_inlines_the_figure_and_holds_the_summary(tmp_path, capsys):
    assert main(["reproduce", "fig6", "--quick", "--out", str(tmp_path), "--json", "--report"]) == 0
    doc = json.loads(capsys.readouterr().out)
    text = (tmp_path / "report.html").read_text(encoding="utf-8")
    page = _parse(text)
    assert "svg" in page.tags and "fig6.svg" in text
    assert not re.search(r"https?:", text)
    shown = [v for (tid, _), cs in page.cells.items() if tid == "summary-fig6" for _, v in cs]
    assert doc["summary"]["n_points"] in shown
    for rec in doc["summary"]["files"].values():
        assert rec["max_lift_mg"] in shown
