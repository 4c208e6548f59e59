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


def _pdf_layout(data: bytes):
    """The structure of a tagged PDF (Chromium tags its PDFs): each element's kind and the range
    of its marked-content leaves in document order, and each leaf's page (0-based)."""
    objs = {
        int(m.group(1)): m.group(2) for m in re.finditer(rb"(\d+) 0 obj(.*?)endobj", data, re.S)
    }
    pages = [k for k, v in objs.items() if re.search(rb"/Type\s*/Page\b(?!s)", v)]
    page_no = {k: i for i, k in enumerate(pages)}
    root = next(k for k, v in objs.items() if re.search(rb"/S\s*/Document\b", v))
    leaves: list[int] = []
    spans: list[tuple[str, int, int]] = []

    def walk(k, page):
        v = objs[k]
        kind = re.search(rb"/S\s*/(\w+)", v).group(1).decode()
        pg = re.search(rb"/Pg\s+(\d+)\s+0\s+R", v)
        page = page_no[int(pg.group(1))] if pg else page
        kids = re.search(rb"/K\s*(\[[^\]]*\]|\d+\s+0\s+R|\d+)", v)
        first = len(leaves)
        if kids:
            for ref, _mcid in re.findall(rb"(\d+)\s+0\s+R|(\d+)", kids.group(1)):
                if ref:
                    walk(int(ref), page)
                else:
                    leaves.append(page)
        spans.append((kind, first, len(leaves) - 1))

    walk(root, None)
    return spans, leaves


def test_printed_report_keeps_headings_with_their_content_and_figures_whole(report, tmp_path):
    page, _ = report
    pdf = tmp_path / "report.pdf"
    _chromium(tmp_path, "--no-pdf-header-footer", f"--print-to-pdf={pdf}", page.as_uri())
    spans, leaves = _pdf_layout(pdf.read_bytes())
    assert max(leaves) >= 2  # several pages
    headings = [(a, b) for kind, a, b in spans if kind in ("H1", "H2", "H3") and b >= a]
    figures = [(a, b) for kind, a, b in spans if kind == "Figure" and b >= a]
    assert len(headings) >= 8 and len(figures) >= 3
    for a, b in headings:  # what follows a heading is on the heading's page
        assert b + 1 < len(leaves) and leaves[b + 1] == leaves[b], (a, leaves[a : b + 2])
    for a, b in figures:  # a figure (and its caption) on one page
        assert len(set(leaves[a : b + 1])) == 1, (a, leaves[a : b + 1])


_PHONE = """<script>
window.addEventListener('load', function () {
  var d = document.getElementById('phone').contentDocument, root = d.documentElement;
  var out = {clientWidth: root.clientWidth, scrollWidth: root.scrollWidth, cells: []};
  d.querySelectorAll('#design-table tr').forEach(function (tr) {
    ['orig', 'opt', 'change'].forEach(function (c) {
      var e = tr.querySelector('.' + c);
      var r = e.getBoundingClientRect();
      out.cells.push({left: r.left, right: r.right, scroll: e.scrollWidth, client: e.clientWidth});
    });
  });
  var pre = document.createElement('pre');
  pre.id = 'measure';
  pre.textContent = JSON.stringify(out);
  document.body.appendChild(pre);
});
</script>"""


def test_design_table_values_fit_a_phone(report, tmp_path):
    """At 390 px (the report in an iframe of that width: a browser window is never that narrow)
    original, optimised and change of every parameter are inside the viewport."""
    import html

    page, doc = report
    text = html.escape(page.read_text(encoding="utf-8"), quote=True)
    probe = tmp_path / "phone.html"
    probe.write_text(
        '<!DOCTYPE html><html><body style="margin:0"><iframe id="phone" style="border:0;'
        f'width:390px;height:800px" srcdoc="{text}"></iframe>{_PHONE}</body></html>',
        encoding="utf-8",
    )
    dom = _chromium(
        tmp_path,
        "--window-size=800,900",
        "--virtual-time-budget=5000",
        "--dump-dom",
        probe.as_uri(),
    ).stdout
    m = re.search(r'<pre id="measure">(.*?)</pre>', dom, re.S)
    assert m, "the page's script did not run"
    got = json.loads(m.group(1).replace("&quot;", '"'))
    assert got["clientWidth"] == 390 and got["scrollWidth"] <= 390
    assert len(got["cells"]) == 3 * (len(doc["params"]) + 1)  # the header row too
    for c in got["cells"]:
        assert 0 <= c["left"] < c["right"] <= 390, c
        assert c["scroll"] <= c["client"], c  # nothing cut inside a cell


_TABLE_FIT = """<script>
window.addEventListener('load', function () {
  var out = [];
  document.querySelectorAll('.scroll').forEach(function (s) {
    var t = s.querySelector('table');
    out.push({id: t.id, table: t.getBoundingClientRect().width, box: s.clientWidth,
              scroll: s.scrollWidth});
  });
  var pre = document.createElement('pre');
  pre.id = 'measure';
  pre.textContent = JSON.stringify(out);
  document.body.appendChild(pre);
});
</script>"""


def test_wide_sweep_table_fits_1280(tmp_path):
    """Best designs of a sweep over many keys: the table is no wider than the page at 1280 px."""
    from templatedesign.present.report import sweep_report

    keys = [f"input.constraints.some_rather_long_constraint_name_{i}_mg" for i in range(6)]
    metrics = [f"metric.mean_output_with_a_long_name_{i}" for i in range(8)]
    best = [
        {"case_id": f"{i:016x}", **{k: 1.2345678e-5 * (i + 1) for k in keys + metrics},
         "objective": -123456.789 * i}
        for i in range(5)
    ]  # fmt: skip
    doc = {"path": "wide.parquet", "cases": 5, "by_status": {"Solve_Succeeded": 5}, "best": best}
    page = tmp_path / "wide.html"
    page.write_text(sweep_report(doc, None).replace("</body>", _TABLE_FIT + "</body>"))
    dom = _chromium(
        tmp_path,
        "--window-size=1280,900",
        "--virtual-time-budget=5000",
        "--dump-dom",
        page.as_uri(),
    ).stdout
    m = re.search(r'<pre id="measure">(.*?)</pre>', dom, re.S)
    assert m, "the page's script did not run"
    tables = json.loads(m.group(1).replace("&quot;", '"'))
    assert "best-table" in {t["id"] for t in tables}
    for t in tables:
        assert t["scroll"] <= t["box"] and t["table"] <= t["box"] + 1, t
