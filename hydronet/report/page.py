"""HTML building blocks of the reports: escaping, tables, a plotly figure as a ``<div>``,
the page (its CSS and plotly's JavaScript inlined, so it opens offline) and writing it
whole."""

from __future__ import annotations

import html
import math
from pathlib import Path

import numpy as np
import pandas as pd
import plotly.io as pio
from plotly.offline import get_plotlyjs

from hydronet.errors import OutputError

CSS = """
body { font-family: -apple-system, 'Segoe UI', Helvetica, Arial, sans-serif; margin: 0;
       color: #222; background: #fafafa; }
header { background: #123; color: #fff; padding: 18px 28px; }
header h1 { margin: 0 0 4px 0; font-size: 22px; }
header p { margin: 2px 0; color: #cde; font-size: 13px; }
nav { padding: 8px 28px; background: #e8eef3; font-size: 13px; }
nav a { margin-right: 14px; color: #124; }
section { background: #fff; margin: 16px 28px; padding: 12px 20px 18px 20px;
          border: 1px solid #ddd; border-radius: 6px; }
h2 { font-size: 18px; border-bottom: 1px solid #eee; padding-bottom: 4px; }
table { border-collapse: collapse; font-size: 13px; margin: 6px 0; }
th, td { border: 1px solid #ddd; padding: 3px 8px; text-align: left; vertical-align: top; }
th { background: #f0f3f6; }
td.num { text-align: right; font-variant-numeric: tabular-nums; }
tr.violated td { background: #fde8e8; }
tr.assumed td:first-child::before { content: "\\26A0  "; color: #b60; }
.verdict { font-size: 16px; font-weight: bold; padding: 8px 12px; border-radius: 4px;
           display: inline-block; margin: 4px 0 8px 0; }
.pass { background: #e3f5e6; color: #145c22; } .fail { background: #fde2e2; color: #8a1111; }
.none { background: #eee; color: #444; }
.note { color: #666; font-size: 12px; }
.flag { color: #b60; font-weight: bold; }
"""


def figure_html(fig, div_id: str) -> str:
    return pio.to_html(fig, full_html=False, include_plotlyjs=False, div_id=div_id,
                       default_height=f"{int(fig.layout.height or 450)}px",
                       config=dict(displaylogo=False, responsive=True, scrollZoom=True))


def escape(x) -> str:
    return html.escape(str(x))


def kv_table(rows: list[tuple[str, str]], raw: bool = False) -> str:
    body = "".join(f"<tr><th>{escape(k)}</th><td>{v if raw else escape(v)}</td></tr>"
                   for k, v in rows)
    return f"<table>{body}</table>"


def frame_table(frame: pd.DataFrame, row_class=None, table_id: str = "") -> str:
    """A DataFrame as an HTML table: numbers right-aligned to 4 significant digits."""
    head = "".join(f"<th>{escape(c)}</th>" for c in frame.columns)
    rows = []
    for _, r in frame.iterrows():
        cells = []
        for v in r:
            if isinstance(v, float | np.floating):
                text = "" if not math.isfinite(v) else f"{v:.4g}"
                cells.append(f'<td class="num">{text}</td>')
            else:
                cells.append(f"<td>{escape(v)}</td>")
        cls = f' class="{row_class(r)}"' if row_class and row_class(r) else ""
        rows.append(f"<tr{cls}>{''.join(cells)}</tr>")
    ident = f' id="{table_id}"' if table_id else ""
    return f"<table{ident}><thead><tr>{head}</tr></thead><tbody>{''.join(rows)}</tbody></table>"


def event_text(event) -> str:
    if not isinstance(event, dict):
        return str(event)
    rest = ", ".join(f"{k} = {v}" for k, v in event.items() if k != "event")
    return f"{event.get('event', '?')}: {rest}"


def html_page(title: str, subtitle: str, sections: list[tuple[str, str, str]]) -> str:
    nav = "".join(f'<a href="#{sid}">{escape(name)}</a>' for sid, name, _ in sections)
    body = "".join(f'<section id="{sid}"><h2>{escape(name)}</h2>{content}</section>'
                   for sid, name, content in sections)
    return ("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
            f"<title>{escape(title)}</title><style>{CSS}</style>"
            f"<script>{get_plotlyjs()}</script></head><body>"
            f"<header><h1>{escape(title)}</h1>{subtitle}</header><nav>{nav}</nav>{body}"
            "</body></html>\n")


def write_whole(path: str | Path, text: str) -> Path:
    """Write ``text`` to ``path`` whole (a temporary file beside it, then renamed)."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp")
    try:
        tmp.write_text(text, encoding="utf-8")
        tmp.replace(path)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise OutputError(f"{path}: cannot write the report ({exc.strerror or exc})") \
            from None
    return path


