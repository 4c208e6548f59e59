"""Building blocks of the self-contained HTML reports: page, CSS, tables, inline SVG figures.

Everything a report needs is inside the one file: the CSS is inline, figures are inline SVG
(matplotlib's SVG backend, text drawn as paths, so no font is loaded), and nothing refers to a
network address. Numeric table cells carry the exact value they show in ``data-value`` (the
value of the ``--json`` document the report was made from).
"""

from __future__ import annotations

import html
import io
import math
import re
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

__all__ = [
    "METRIC_LABELS",
    "fmt",
    "metric_label",
    "num_cell",
    "page",
    "section",
    "svg_of",
    "clean_svg",
    "table",
    "value_table",
]

#: Labels (with units) of the DESIGN §5 metrics and the generic cycle metrics.
METRIC_LABELS = {
    "frequency_hz": "frequency [Hz]",
    "mean_lift_mg": "mean lift [mg]",
    "peak_actuator_force_mN": "peak actuator force [mN]",
    "peak_actuator_displacement_mm": "peak actuator displacement [mm]",
    "peak_actuator_displacement_series_mm": "peak actuator displacement, series [mm]",
    "mean_mech_power_mW": "mean positive mech. power [mW]",
    "net_mech_power_mW": "net mech. power [mW]",
    "specific_lift": "specific lift [mg/mN]",
    "aspect_ratio": "aspect ratio [-]",
    "wing_length_mm": "wing length L_w [mm]",
    "stroke_amplitude_deg": "stroke amplitude [deg]",
    "hinge_amplitude_deg": "hinge amplitude [deg]",
}

_CSS = """
:root { --fg: #1d232b; --muted: #5b6573; --line: #d5dae1; --ok: #1e7b34; --bad: #b42318;
  --bg-alt: #f5f7fa; }
* { box-sizing: border-box; }
html { -webkit-text-size-adjust: 100%; }
body { margin: 0 auto; max-width: 1100px; padding: 16px 20px 40px; color: var(--fg);
  font: 14px/1.45 system-ui, -apple-system, "Segoe UI", Roboto, "DejaVu Sans", Arial,
  sans-serif; }
p, h1, h2, h3, figcaption, code { overflow-wrap: anywhere; }
h1 { font-size: 22px; margin: 8px 0 4px; }
h2 { font-size: 17px; margin: 26px 0 8px; border-bottom: 1px solid var(--line);
  padding-bottom: 3px; }
h3 { font-size: 14px; margin: 14px 0 6px; }
p.meta, .muted { color: var(--muted); }
.badge { display: inline-block; padding: 1px 8px; border-radius: 9px; font-weight: 600;
  font-size: 12px; color: #fff; background: var(--muted); }
.badge.ok { background: var(--ok); } .badge.bad { background: var(--bad); }
.scroll { max-width: 100%; overflow-x: auto; }
table { border-collapse: collapse; margin: 4px 0 10px; font-size: 13px; }
th, td { border-bottom: 1px solid var(--line); padding: 3px 10px; text-align: left;
  vertical-align: top; }
th { background: var(--bg-alt); font-weight: 600; }
/* the sweep's wide tables: long column names break anywhere, numbers never */
table.wide th, table.wide td { overflow-wrap: anywhere; }
tr.group th { text-align: left; background: none; padding-top: 8px; }
td.num { text-align: right; font-variant-numeric: tabular-nums; white-space: nowrap; }
tr.active td { font-weight: 600; }
figure { margin: 10px 0 18px; }
figure svg { display: block; width: 100%; height: auto; }
figcaption { color: var(--muted); font-size: 12px; margin-top: 4px; }
pre { background: var(--bg-alt); border: 1px solid var(--line); padding: 10px; font-size: 12px;
  white-space: pre-wrap; overflow-wrap: anywhere; max-width: 100%; user-select: all; }
button.copy { font: inherit; font-size: 12px; padding: 2px 10px; cursor: pointer; }
.grid { display: flex; flex-wrap: wrap; gap: 8px 28px; }
.grid > div { min-width: 0; max-width: 100%; }
.message { padding: 8px 12px; border-left: 4px solid var(--muted); background: var(--bg-alt); }
.message.ok { border-color: var(--ok); } .message.bad { border-color: var(--bad); }
#warnings li { color: var(--bad); }
/* A phone: the design table puts unit and meaning on a line of their own below each
   parameter, so that original, optimised and change fit the screen's width. */
@media (max-width: 600px) {
  body { padding: 10px 10px 30px; }
  table { font-size: 12px; }
  th, td { padding: 3px 5px; }
  #design-table, #design-table thead, #design-table tbody { display: block; }
  #design-table tr { display: grid; grid-template-columns: minmax(4em, 1fr) 6.2em 6.2em 4.8em;
    border-bottom: 1px solid var(--line); }
  #design-table th, #design-table td { border-bottom: none; min-width: 0; }
  #design-table .key { grid-column: 1; grid-row: 1; font-weight: 600; }
  #design-table .orig { grid-column: 2; grid-row: 1; }
  #design-table .opt { grid-column: 3; grid-row: 1; }
  #design-table .change { grid-column: 4; grid-row: 1; }
  #design-table .unit { grid-column: 1; grid-row: 2; color: var(--muted); }
  #design-table .desc { grid-column: 2 / -1; grid-row: 2; color: var(--muted); }
  #design-table thead .unit, #design-table thead .desc { display: none; }
}
@page { size: A4; margin: 14mm; }
@media print {
  body { max-width: none; padding: 0; font-size: 11px; }
  .noprint { display: none !important; }
  /* a heading stays with what follows it; a figure, a table, a caption are never split */
  h1, h2, h3 { break-after: avoid; page-break-after: avoid; break-inside: avoid; }
  figure, table, tr, figcaption { break-inside: avoid; page-break-inside: avoid; }
  figure svg { max-height: 240mm; }
  .scroll { overflow: visible; }
  th, td, td.num { white-space: normal; overflow-wrap: anywhere; }
  pre { user-select: text; }
}
"""

_COPY_JS = """
function copyText(id) {
  var text = document.getElementById(id).textContent;
  if (navigator.clipboard) { navigator.clipboard.writeText(text); }
}
"""


def esc(text: Any) -> str:
    """HTML-escaped text of any value."""
    return html.escape(str(text), quote=True)


def fmt(v: Any) -> str:
    """A number for a table: 4 significant figures; None and NaN as a dash."""
    if v is None:
        return "–"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if not isinstance(v, (int, float)):
        return str(v)
    if isinstance(v, int):
        return str(v)
    if not math.isfinite(v):
        return "–" if math.isnan(v) else ("∞" if v > 0 else "−∞")
    if v == 0:
        return "0"
    a = abs(v)
    if a >= 1e5 or a < 1e-3:
        return f"{v:.3e}"
    return f"{v:.4g}"


def num_cell(v: Any, tag: str = "td", *, cls: str = "") -> str:
    """A table cell showing ``v``; numeric cells keep the exact value in ``data-value``.

    ``cls`` adds CSS classes to the cell.
    """
    if isinstance(v, (int, float)) and not isinstance(v, bool):
        exact = repr(int(v)) if isinstance(v, int) else repr(float(v))
        return f'<{tag} class="{esc(("num " + cls).strip())}" data-value="{exact}">{esc(fmt(v))}</{tag}>'
    extra = f' class="{esc(cls)}"' if cls else ""
    return f"<{tag}{extra}>{esc(fmt(v))}</{tag}>"


def metric_label(key: str, model: Any = None) -> str:
    """The label (with unit) of a metric name (the model family's label when it has one)."""
    if model is not None:
        from ..cycle.metrics import metric_rows

        label = dict(metric_rows(model)).get(key)
        if label:
            return label
    if key in METRIC_LABELS:
        return METRIC_LABELS[key]
    if key.startswith("actuators.") and key.count(".") == 2:  # a flat per-actuator key
        from ..cycle.metrics import ACTUATOR_FIELDS

        _, name, field = key.split(".")
        if field in ACTUATOR_FIELDS:
            return f"actuator {name}: {ACTUATOR_FIELDS[field]}"
    if model is not None and key.startswith("amplitude_"):
        name = key.removeprefix("amplitude_")
        if name in model.coordinate_names:
            unit = model.coordinates[model.coordinate_names.index(name)].unit
            return f"amplitude of {name} [{unit or '-'}]"
    return key


def table(
    header: Sequence[str],
    rows: Iterable[Sequence[Any]],
    *,
    css_id: str | None = None,
    row_classes: Sequence[str] | None = None,
    css_class: str | None = None,
) -> str:
    """An HTML table; the first column is text, the others are values (see :func:`num_cell`).

    ``css_class`` ``"wide"``: a table of many columns, whose headings break anywhere.
    """
    ident = f' id="{esc(css_id)}"' if css_id else ""
    if css_class:
        ident += f' class="{esc(css_class)}"'
    out = [f'<div class="scroll"><table{ident}>']
    out.append("<thead><tr>" + "".join(f"<th>{esc(h)}</th>" for h in header) + "</tr></thead>")
    out.append("<tbody>")
    for i, row in enumerate(rows):
        cls = row_classes[i] if row_classes and row_classes[i] else ""
        cells = [f"<td>{esc(row[0])}</td>", *(num_cell(v) for v in row[1:])]
        out.append((f'<tr class="{cls}">' if cls else "<tr>") + "".join(cells) + "</tr>")
    out.append("</tbody></table></div>")
    return "".join(out)


def value_table(doc: Mapping[str, Any], *, css_id: str | None = None, key_header="quantity"):
    """A two-column table of a flat mapping; nested values are written compactly."""
    rows = []
    for k, v in doc.items():
        rows.append((k, _compact(v)))
    return table([key_header, "value"], rows, css_id=css_id)


def _compact(v: Any) -> Any:
    if isinstance(v, (list, tuple)):
        if len(v) > 8:
            return f"[{len(v)} values]"
        return "[" + ", ".join(fmt(x) for x in v) + "]"
    if isinstance(v, Mapping):
        return ", ".join(f"{k}: {fmt(x)}" for k, x in v.items())
    return v


def section(title: str, body: str, css_id: str) -> str:
    """A titled section."""
    return f'<section id="{esc(css_id)}"><h2>{esc(title)}</h2>{body}</section>'


def page(title: str, body: str, *, script: bool = False) -> str:
    """The whole HTML document."""
    js = f"<script>{_COPY_JS}</script>" if script else ""
    return (
        "<!DOCTYPE html>\n"
        '<html lang="en"><head><meta charset="utf-8">'
        '<meta name="viewport" content="width=device-width, initial-scale=1">'
        f"<title>{esc(title)}</title><style>{_CSS}</style>{js}</head>"
        f"<body>{body}</body></html>\n"
    )


_counter = [0]


def svg_of(fig, *, close: bool = True) -> str:
    """A matplotlib figure as inline SVG markup (responsive, ids unique in the page)."""
    import matplotlib.pyplot as plt

    buf = io.StringIO()
    fig.savefig(buf, format="svg", bbox_inches="tight", metadata={"Date": None})
    if close:
        plt.close(fig)
    _counter[0] += 1
    return clean_svg(buf.getvalue(), prefix=f"f{_counter[0]}-")


_ID = re.compile(r'\bid="([^"]+)"')
_REF = re.compile(r'(href="#|url\(#)([^")]+)')


def clean_svg(text: str, *, prefix: str) -> str:
    """SVG file text as markup to inline in HTML.

    Drops the XML declaration, DOCTYPE, metadata and namespace declarations (HTML's parser
    puts ``<svg>`` into the SVG namespace itself), prefixes every id and reference to it with
    ``prefix`` (several figures in one page), and makes the figure scale with the page while
    never growing beyond its natural width.
    """
    text = re.sub(r"<\?xml[^>]*\?>", "", text)
    text = re.sub(r"<!DOCTYPE[^>]*>", "", text, flags=re.S)
    text = re.sub(r"<metadata>.*?</metadata>", "", text, flags=re.S)
    text = re.sub(r'\s+xmlns(:\w+)?="[^"]*"', "", text)
    text = _ID.sub(lambda m: f'id="{prefix}{m.group(1)}"', text)
    text = _REF.sub(lambda m: f"{m.group(1)}{prefix}{m.group(2)}", text)

    def root(m: re.Match) -> str:
        attrs = m.group(1)
        w = re.search(r'\bwidth="([\d.]+)pt"', attrs)
        attrs = re.sub(r'\s(width|height)="[^"]*"', "", attrs)
        style = f' style="max-width: {w.group(1)}pt"' if w else ""
        return f'<svg{attrs} width="100%"{style} role="img">'

    text = re.sub(r"<svg\b([^>]*)>", root, text, count=1)
    return text.strip()
