"""report.html in a real browser (headless Chromium): no errors, every image decodes, no sideways scroll on a phone."""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess

os.environ.setdefault("PYOPENGL_PLATFORM", "egl")

import pytest

from sim.cli import main
from tests.conftest import SCENES

BROWSER = next((b for b in ("chromium", "chromium-browser", "google-chrome") if shutil.which(b)), None)
pytestmark = pytest.mark.skipif(BROWSER is None, reason="no headless Chromium (scripts/setup.sh installs Debian's chromium)")

# Put in the page's <head>: records errors (scripts, and images or other resources that fail to load).
CATCH = (
    "<script>window.__errors=[];addEventListener('error',e=>__errors.push(String(e.message||"
    "(e.target&&(e.target.src||e.target.href))||'error')),true);</script>"
)
# Put before </body>: once every image has decoded (or failed), writes what it measured into the DOM.
PROBE = """<script>Promise.all([...document.images].map(i=>i.decode().then(()=>i.naturalWidth>0,()=>false))).then(ok=>{
const p=document.createElement('pre');p.id='probe';p.textContent=JSON.stringify({errors:__errors,images:ok,
scroll:document.documentElement.scrollWidth,width:innerWidth,charts:document.querySelectorAll('.charts svg').length,
bars:document.querySelectorAll('.charts rect.bar').length,maps:document.querySelectorAll('section.ep svg').length});
document.body.appendChild(p);parent.postMessage(p.textContent,'*');});</script>"""
# Headless Chromium's window is at least 500 px wide: a phone's width is a frame of that width around the page.
FRAME = """<!doctype html><html><body style="margin:0"><iframe src="probe.html" style="width:{w}px;height:880px;border:0">
</iframe><script>addEventListener('message',e=>{{const p=document.createElement('pre');p.id='probe';
p.textContent=e.data;document.body.appendChild(p);}});</script></body></html>"""


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    out = tmp_path_factory.mktemp("browser")
    assert main(["run", str(SCENES / "demo.yaml"), "--out", str(out), "--boxes", "truth", "--views", "8", "--episodes", "2"]) == 0
    html = (out / "report.html").read_text()
    (out / "probe.html").write_text(html.replace("<head>", "<head>" + CATCH, 1).replace("</body>", PROBE + "</body>", 1))
    for w in (390, 1280):
        (out / f"frame{w}.html").write_text(FRAME.format(w=w))
    return out


def _load(out, width: int, tries: int = 2) -> tuple[dict, str]:
    """The probe's measurements of the page at ``width`` CSS pixels, and the browser's log. A headless browser
    that dumps no probe at all is run once more (seen once in CI on an idle machine, never twice running)."""
    for _ in range(tries):
        m, stderr = _dump_probe(out, width)
        if m:
            break
    assert m, stderr[-2000:]
    return json.loads(m.group(1).replace("&quot;", '"')), stderr


def _dump_probe(out, width: int) -> tuple[re.Match | None, str]:
    """One headless browser run of the page at ``width``: the probe's <pre> in the DOM it dumps (or None) and its log."""
    p = subprocess.run(
        [
            BROWSER,
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--hide-scrollbars",
            "--enable-logging=stderr",
            "--v=0",
            f"--window-size={max(width, 500) + 40},900",
            "--virtual-time-budget=10000",
            "--dump-dom",
            (out / f"frame{width}.html").as_uri(),
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    return re.search(r'<pre id="probe">(.*?)</pre>', p.stdout.split("<iframe")[-1], re.S), p.stderr


@pytest.mark.parametrize("width", [390, 1280])
def test_report_loads_without_errors_and_fits_the_window(run, width):
    got, log = _load(run, width)
    assert got["width"] == width
    assert got["errors"] == [] and "Uncaught" not in log and ":CONSOLE(" not in log
    n_img = (run / "report.html").read_text().count("<img ")
    assert len(got["images"]) == n_img >= 2 + 8 and all(got["images"])  # the thumbnails and the orbit's views decode
    assert got["scroll"] <= width  # no sideways scrolling
    assert got["charts"] == 3 and got["bars"] > 10  # timing, ray-error and target-angle charts with their bars
    assert got["maps"] >= 2  # a map per episode (and the distance bar of the recognition)
