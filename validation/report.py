"""Render the validation report (``report/index.html``) from the pipeline's results.

The HTML is self-contained (figures embedded as base64 PNG) and every figure's data sits
beside it as CSV; tables are also written as JSON/CSV. Pure rendering: no computation here.
"""

from __future__ import annotations

import base64
import datetime as _dt
import html
import json
import math
import re
from pathlib import Path
from typing import Any, Mapping, Sequence

from continuum.fileio import atomic_write_text, json_clean

CSS = """
body{font-family:Georgia,serif;max-width:1100px;margin:2em auto;padding:0 1em;color:#222;line-height:1.4}
h1,h2,h3{font-family:Helvetica,Arial,sans-serif} table{border-collapse:collapse;margin:1em 0;font-size:13px}
td,th{border:1px solid #bbb;padding:3px 7px;vertical-align:top} th{background:#eee}
.ok,.reproduced{background:#e3f4e3}.no_steady_state,.not_steady{background:#fff4d6}
.diverged,.failed,.invalid_input,.not-reproduced{background:#fbe1e1}.not-tested,.missing{background:#eee}
figure{margin:1em 0} figcaption{font-size:13px;color:#444} code{font-size:12px}
.tablebox{overflow-x:auto;max-width:100%} ul.glance li{margin:0.2em 0}
.v-reproduced{background:#e3f4e3;padding:0 4px}.v-not-reproduced{background:#fbe1e1;padding:0 4px}
.v-not-tested{background:#eee;padding:0 4px}
"""


def _esc(x: Any) -> str:
    if isinstance(x, float):
        if not math.isfinite(x):
            return "–"
        return f"{x:.4g}"
    return html.escape("–" if x is None else str(x))


def table_html(rows: Sequence[Mapping[str, Any]], cols: Sequence[str], status_col: str | None = None) -> str:
    head = "".join(f"<th>{html.escape(c)}</th>" for c in cols)
    body = []
    for r in rows:
        cls = str(r.get(status_col, "")).replace(" ", "-") if status_col else ""
        body.append(f"<tr class='{html.escape(cls)}'>" + "".join(f"<td>{_esc(r.get(c))}</td>" for c in cols) + "</tr>")
    return f"<div class='tablebox'><table><tr>{head}</tr>{''.join(body)}</table></div>"


#: Whether figures are embedded in ``index.html`` (base64, one file to send: ``--self-contained``)
#: or linked as the PNG files beside it (the default: an unchanged figure is stored once).
EMBED_FIGURES = False


def figure_html(png: Path, caption: str, rel_to: Path) -> str:
    if not png.exists():
        return f"<p><em>figure missing: {html.escape(png.name)}</em></p>"
    csv = png.with_suffix(".csv")
    link = f" Data: <a href='{html.escape(str(csv.relative_to(rel_to)))}'>{html.escape(csv.name)}</a>." if csv.exists() else ""
    if EMBED_FIGURES:
        src = "data:image/png;base64," + base64.b64encode(png.read_bytes()).decode()
    else:
        src = html.escape(str(png.relative_to(rel_to)))
    return (f"<figure><img alt='{html.escape(png.stem)}' style='max-width:100%' src='{src}'/>"
            f"<figcaption>{html.escape(caption)}{link}</figcaption></figure>")


def write_table(out_dir: Path, name: str, rows: Sequence[Mapping[str, Any]]) -> None:
    """``<name>.json`` and ``<name>.csv`` beside the report."""
    import pandas as pd

    rows = [json_clean(dict(r)) for r in rows]
    atomic_write_text(out_dir / f"{name}.json", json.dumps(rows, indent=2) + "\n")
    atomic_write_text(out_dir / f"{name}.csv", pd.DataFrame(rows).to_csv(index=False))


#: The parts of the report's files that change with every build although the content does not:
#: the code version, this build's wall time and its date (index.html), its wall time (summary.json).
STAMPS = (re.compile(r"(<tr><th>(?:code version|wall time of this run \(s\)|generated)</th><td>)[^<]*"),
          re.compile(r'("wall_s": )[^,\n]*'))


def write_unless_only_stamps_changed(path: Path, text: str) -> bool:
    """Write ``text`` to ``path`` (atomically) unless the file there differs from it only in its
    `STAMPS`: an unchanged report keeps its files byte for byte, so a rebuild that changes nothing
    adds nothing to the repository; its stamps are those of the build that last changed the
    content. Returns whether the file was written.

    >>> import tempfile
    >>> p = Path(tempfile.mkdtemp()) / "summary.json"
    >>> write_unless_only_stamps_changed(p, '{"wall_s": 9.5, "claims": []}'), write_unless_only_stamps_changed(p, '{"wall_s": 12.3, "claims": []}')
    (True, False)
    >>> write_unless_only_stamps_changed(p, '{"wall_s": 12.3, "claims": [1]}'), p.read_text()
    (True, '{"wall_s": 12.3, "claims": [1]}')
    """
    path = Path(path)

    def masked(t: str) -> str:
        for rx in STAMPS:
            t = rx.sub(r"\1", t)
        return t

    if path.exists():
        try:
            if masked(path.read_text(encoding="utf-8")) == masked(text):
                return False
        except (OSError, UnicodeDecodeError):
            pass
    atomic_write_text(path, text)
    return True


def render(out_dir: Path, sections: Sequence[tuple[str, str]], meta: Mapping[str, Any]) -> Path:
    """Assemble ``index.html`` from (title, html body) sections."""
    now = _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    toc = "".join(f"<li><a href='#s{i}'>{html.escape(t)}</a></li>" for i, (t, _) in enumerate(sections))
    body = "".join(f"<h2 id='s{i}'>{html.escape(t)}</h2>\n{b}\n" for i, (t, b) in enumerate(sections))
    meta_rows = "".join(f"<tr><th>{html.escape(k)}</th><td>{_esc(v)}</td></tr>" for k, v in meta.items())
    doc = (
        "<!DOCTYPE html>\n<html lang='en'><head><meta charset='utf-8'/>"
        "<title>ekt-harness validation report</title>"
        f"<style>{CSS}</style></head><body>"
        "<h1>EKT vs DEM: validation report</h1>"
        "<p>Steady inclined chute flows of spheres (Gollin, Berzi &amp; Bowman 2017). Units d = ρ<sub>p</sub> = g = 1. "
        "DEM symbols (±1 standard error from block averaging), BVP solid, FiPy dashed, algebraic dotted.</p>"
        f"<table>{meta_rows}<tr><th>generated</th><td>{now}</td></tr></table>"
        f"<ol>{toc}</ol>{body}</body></html>\n"
    )
    out = Path(out_dir) / "index.html"
    write_unless_only_stamps_changed(out, doc)
    return out
