"""The design report in a real browser (headless Chromium): drawn, figures sized, no overflow,
printable to PDF."""

import contextlib
import io
import json
import re
import shutil
import subprocess

import numpy as np
import pytest
from helpers import HANG_GUARD_S

from templatedesign.cli import main

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")

pytestmark = [
    pytest.mark.slow,
    pytest.mark.skipif(
        CHROMIUM is None,
        reason="headless Chromium is not installed (Debian: apt-get install -y chromium)",
    ),
]

#: A4 less the report's 14 mm print margins, in CSS pixels (96 per inch).
PRINT_WIDTH_PX = round((210 - 2 * 14) / 25.4 * 96)

_MEASURE = """<script>
window.addEventListener('load', function () {
  var root = document.documentElement;
  var out = {scrollWidth: root.scrollWidth, clientWidth: root.clientWidth,
             text: document.body.innerText.length, figures: [], wide: []};
  document.querySelectorAll('figure svg').forEach(function (s) {
    var r = s.getBoundingClientRect();
    out.figures.push({width: r.width, height: r.height, right: r.right});
  });
  document.querySelectorAll('body *').forEach(function (e) {
    var r = e.getBoundingClientRect();
    if (r.right > root.clientWidth + 1) out.wide.push(e.tagName + '#' + e.id);
  });
  var pre = document.createElement('pre');
  pre.id = 'measure';
  pre.textContent = JSON.stringify(out);
  document.body.appendChild(pre);
});
</script>"""


def _chromium(tmp_path, *args):
    profile = tmp_path / f"profile-{len(list(tmp_path.iterdir()))}"
    cmd = [
        CHROMIUM,
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-quic",
        "--no-first-run",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--hide-scrollbars",
        f"--user-data-dir={profile}",
        *args,
    ]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=HANG_GUARD_S, check=True)


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    out = tmp_path_factory.mktemp("browser")
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        assert main(["optimize", "--preset", "sdab", "--json", "--out", str(out), "--report"]) == 0
    doc = json.loads(buf.getvalue())
    return out / "report.html", doc


def _measure(tmp_path, page, width, *, print_rules=False):
    text = page.read_text(encoding="utf-8")
    if print_rules:  # lay the page out with its print rules, at the printed width
        text = text.replace("@media print", "@media all")
    probe = tmp_path / f"probe-{width}-{int(print_rules)}.html"
    probe.write_text(text.replace("</body>", _MEASURE + "</body>"), encoding="utf-8")
    dom = _chromium(
        tmp_path,
        f"--window-size={width},900",
        "--virtual-time-budget=5000",
        "--dump-dom",
        probe.as_uri(),
    ).stdout
    m = re.search(r'<pre id="measure">(.*?)</pre>', dom, re.S)
    assert m, "the page's script did not run"
    return json.loads(m.group(1).replace("&quot;", '"'))


@pytest.fixture(scope="module")
def sweep_report(tmp_path_factory):
    from templatedesign.sweep import run_sweep

    out = tmp_path_factory.mktemp("browser-sweep") / "small.parquet"
    run_sweep(
        {"preset": "resonator"},
        grid={"weights.power": [1.0, 0.5, 0.25]},
        explicit=[{}, {"fixed.k": 1e9}, {"constraints.max_force_mN": 0.001}],
        out=out,
        workers=1,
    )
    with contextlib.redirect_stdout(io.StringIO()):
        assert main(["sweep", "--summary", str(out), "--report"]) == 0
    return out.with_suffix(".html")


@pytest.mark.parametrize("width,print_rules", [(1280, False), (PRINT_WIDTH_PX, True)])
@pytest.mark.parametrize("which", ["design", "sweep"])
def test_report_lays_out_without_overflow(
    report, sweep_report, tmp_path, width, print_rules, which
):
    page = report[0] if which == "design" else sweep_report
    m = _measure(tmp_path, page, width, print_rules=print_rules)
    assert m["text"] > (2000 if which == "design" else 300)
    assert m["scrollWidth"] <= m["clientWidth"], m["wide"]
    assert not m["wide"], m["wide"]
    assert len(m["figures"]) == page.read_text(encoding="utf-8").count("<figure") >= 1
    for fig in m["figures"]:
        assert fig["width"] > 200 and fig["height"] > 100
        assert fig["right"] <= m["clientWidth"] + 1


def test_report_screenshot_is_not_blank(report, tmp_path):
    from PIL import Image

    page, _ = report
    shot = tmp_path / "shot.png"
    _chromium(tmp_path, "--window-size=1280,3000", f"--screenshot={shot}", page.as_uri())
    with Image.open(shot) as im:
        assert im.size == (1280, 3000)
        grey = np.asarray(im.convert("L"), float)
    inked = grey < 200
    assert 0.01 < inked.mean() < 0.5  # text, tables and figures, on a white page
    rows = inked.any(axis=1)
    assert rows[:300].any() and rows[1500:].any()  # drawn from the top to far down
    # The figures are drawn (dark pixels in the lower part, where the figures are).
    assert inked[1500:].mean() > 0.005


def test_report_prints_to_pdf(report, tmp_path):
    page, _ = report
    pdf = tmp_path / "report.pdf"
    _chromium(tmp_path, "--no-pdf-header-footer", f"--print-to-pdf={pdf}", page.as_uri())
    data = pdf.read_bytes()
    assert data.startswith(b"%PDF")
    pages = len(re.findall(rb"/Type\s*/Page\b(?!s)", data))
    assert 3 <= pages <= 20
    boxes = re.findall(rb"/MediaBox\s*\[\s*0\s+0\s+([\d.]+)\s+([\d.]+)\s*\]", data)
    assert boxes and all(abs(float(w) - 595) < 1 and abs(float(h) - 842) < 1 for w, h in boxes)
