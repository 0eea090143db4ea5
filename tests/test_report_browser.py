"""The committed report, opened in a real browser (headless Chromium).

What only a browser can tell: that every figure the page links loads and decodes, that every
in-page link has its target, that no table pushes the page wider than the window (wide tables
scroll in their own box), that the page runs without a script error, and that it opens with the
answer ("At a glance", then the claims). A small script, appended to a copy of the page whose
``<base>`` points at the committed report, reports what the browser laid out through the console.
"""

from __future__ import annotations

import base64
import json
import os
import re
import shutil
import subprocess
from pathlib import Path

import pytest

REPORT = Path(__file__).resolve().parents[1] / "validation" / "results" / "report_paper"
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
browser = pytest.mark.skipif(CHROMIUM is None, reason="needs Chromium (scripts/setup with EKT_WITH_BROWSER=1)")

PROBE = """<script>
window.addEventListener('load', () => {
  const imgs = [...document.images];
  const bad = imgs.filter(i => !(i.complete && i.naturalWidth > 0)).map(i => i.getAttribute('src'));
  const ids = new Set([...document.querySelectorAll('[id]')].map(e => e.id));
  const dead = [...document.querySelectorAll('a[href^="#"]')].map(a => a.getAttribute('href').slice(1))
                 .filter(h => !ids.has(h));
  const h2 = [...document.querySelectorAll('h2')].map(e => e.textContent.trim());
  const rows = document.querySelectorAll('table tr').length;
  const report = {n_img: imgs.length, bad, dead, overflow: document.documentElement.scrollWidth - window.innerWidth,
                  h2, rows};
  console.log('EKT-CHECK ' + btoa(unescape(encodeURIComponent(JSON.stringify(report)))));
});
</script>"""


def _open(page: Path, base: Path, tmp: Path, width: int = 1280) -> tuple[dict, str]:
    """Load a copy of ``page`` (its relative links resolved against ``base``) in headless Chromium;
    return the probe's report and the browser's console log."""
    text = page.read_text()
    text = text.replace("<head>", f'<head><base href="{base.resolve().as_uri()}/">', 1)
    text = text.replace("</body>", PROBE + "</body>", 1) if "</body>" in text else text + PROBE
    probe = tmp / "probe.html"
    probe.write_text(text)
    env = dict(os.environ, HOME=str(tmp))  # the browser's profile and caches stay in tmp
    p = subprocess.run([CHROMIUM, "--headless=new", "--no-sandbox", "--disable-gpu", "--enable-logging=stderr",
                        "--v=0", f"--window-size={width},900", "--virtual-time-budget=8000",
                        f"--user-data-dir={tmp / 'profile'}", "--dump-dom", probe.as_uri()],
                       capture_output=True, text=True, timeout=180, env=env)
    m = re.search(r"EKT-CHECK ([A-Za-z0-9+/=]+)", p.stderr)
    assert m, f"the page's probe did not run (rc {p.returncode}): {p.stderr[-2000:]}"
    console = "\n".join(line for line in p.stderr.splitlines() if "CONSOLE" in line)
    return json.loads(base64.b64decode(m.group(1))), console


@browser
def test_the_committed_report_renders_in_a_browser(tmp_path):
    got, console = _open(REPORT / "index.html", REPORT, tmp_path)
    assert got["h2"][:2] == ["At a glance", "The paper's claims"] or got["h2"][:3] == [
        "This run", "At a glance", "The paper's claims"]
    assert got["n_img"] >= 20 and got["bad"] == []  # every figure loads and decodes
    assert got["dead"] == []  # every in-page link has its target
    assert got["overflow"] <= 0  # wide tables scroll inside their box, the page does not
    assert got["rows"] > 100
    assert "Uncaught" not in console, console


@browser
def test_a_missing_figure_is_seen_by_the_browser(tmp_path):
    """The check can fail: the same page over a copy of the report with one figure removed."""
    copy = tmp_path / "report"
    (copy / "figures").mkdir(parents=True)
    figs = sorted((REPORT / "figures").glob("*.png"))
    assert figs
    gone = figs[0].name
    for f in figs[1:]:
        (copy / "figures" / f.name).symlink_to(f)
    for f in REPORT.iterdir():
        if f.is_file():
            (copy / f.name).symlink_to(f)
    got, _ = _open(REPORT / "index.html", copy, tmp_path)
    assert any(s.endswith(gone) for s in got["bad"]), got["bad"]
