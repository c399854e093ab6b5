"""report.html of pointcog run: a summary with charts, thumbnails linking to the files, maps, memory tree, one page."""

from __future__ import annotations

import base64
import json
import os
import re
import xml.etree.ElementTree as ET

os.environ.setdefault("PYOPENGL_PLATFORM", "egl")

import cv2
import numpy as np
import pytest

from sim.cli import main
from sim.loop.report import CSS, map_svg, recognition_html
from tests.conftest import SCENES

PHONE_PX = 390


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """Two demo episodes with ground-truth boxes and a short orbit: the first learns, the second recognises."""
    out = tmp_path_factory.mktemp("report")
    assert main(["run", str(SCENES / "demo.yaml"), "--out", str(out), "--boxes", "truth", "--views", "8", "--episodes", "2"]) == 0
    return out


def _svgs(html: str) -> list[str]:
    return re.findall(r"<svg.*?</svg>", html, re.S)


def test_thumbnails_are_small_jpegs_linking_to_the_full_png(run):
    html = (run / "report.html").read_text()
    assert "data:image/png" not in html  # no base64 copy of the overlay PNGs
    thumbs = re.findall(r'<a class="thumb" href="([^"]+)"><img [^>]*src="data:image/jpeg;base64,([A-Za-z0-9+/=]+)"', html)
    assert [h for h, _ in thumbs] == ["episodes/001_overlay.png", "episodes/002_overlay.png"]
    for href, data in thumbs:
        jpg = base64.b64decode(data)
        assert jpg[:3] == b"\xff\xd8\xff"  # JPEG
        img = cv2.imdecode(np.frombuffer(jpg, np.uint8), cv2.IMREAD_COLOR)
        assert img.shape == (240, 320, 3)
        full = (run / href).read_bytes()
        assert full[:8] == b"\x89PNG\r\n\x1a\n" and cv2.imdecode(np.frombuffer(full, np.uint8), cv2.IMREAD_COLOR).shape == (480, 640, 3)
        assert len(jpg) * 10 < len(full)
    assert len(html.encode()) < 250_000


def test_every_link_resolves_to_a_file_or_an_anchor(run):
    html = (run / "report.html").read_text()
    hrefs = re.findall(r'href="([^"]+)"', html)
    files = {h for h in hrefs if not h.startswith("#")}
    assert {"episodes/001.json", "episodes/002.json", "episodes/001_overlay.png", "summary.json"} <= files
    for h in files:
        assert (run / h).is_file(), h
    for h in hrefs:
        if h.startswith("#"):
            assert f'id="{h[1:]}"' in html
    assert "http://" not in html.replace("http://www.w3.org/2000/svg", "")  # nothing fetched from elsewhere


def test_summary_charts_one_bar_per_stage_and_episode(run):
    html = (run / "report.html").read_text()
    summary = json.loads((run / "summary.json").read_text())
    svgs = _svgs(html)
    for s in svgs:
        ET.fromstring(s)  # well-formed
    timing = next(s for s in svgs if "median ms per stage" in s)
    stages = set(re.findall(r'class="bar" data-label="([^"]+)"', timing))
    assert stages == set(summary["timings"]["median_ms"]) - {"episode"}
    assert " cores" in timing  # the machine is named
    rays = next(s for s in svgs if "pointing-ray error" in s)
    assert len(re.findall(r'class="bar"', rays)) == 2 and rays.count("stroke-dasharray") == 3  # 10/20/30 deg marks
    assert "<h2>Summary" in html and html.index("<h2>Summary") < html.index("<h2>Episodes")
    # the confusion of truth (new/known) and answer: episode 1 was new and said new, episode 2 known and recognised
    conf = html[html.index("truth \\ answer") :]
    conf = conf[: conf.index("</table>")]
    assert re.search(r"<b>new object</b></td><td[^>]*>1</td><td[^>]*>0</td>", conf)
    assert re.search(r"<b>known object</b></td><td[^>]*>0</td><td[^>]*>1</td>", conf)


def test_page_fits_a_phone(run):
    html = (run / "report.html").read_text()
    assert re.search(r"<meta name='viewport' content='width=device-width, initial-scale=1'>", html)
    for s in _svgs(html):  # every chart and map scales down: no fixed width above the phone's
        tag = s[: s.index(">")]
        width = re.search(r' width="([^"]+)"', tag).group(1)
        assert width == "100%" and "viewBox" in tag, tag
    for w in re.findall(r'<img [^>]*width="(\d+)"', html):
        assert int(w) <= PHONE_PX
    assert "img,svg{max-width:100%" in CSS and ".scroll{max-width:100%;overflow-x:auto}" in CSS
    assert "@media (max-width:640px){table.cards" in CSS and "td::before{content:attr(data-label)" in CSS
    assert html.count("<table") == html.count('<div class="scroll"><table')  # no table can widen the page
    heads = re.findall(r"<th>([^<]*)</th>", html[html.index("<h2>Episodes") : html.index("<h2>Learned memory")])
    assert len(heads) == len(set(heads)) >= 10  # distinct column headers


def test_recognition_is_shown_by_class_name(run):
    rec = json.loads((run / "episodes" / "002.json").read_text())["stages"]["recognition"]
    assert rec["found"] and rec["name"] == "trash_can"
    html = (run / "report.html").read_text()
    ep2 = html[html.index('id="ep2"') :]
    assert "recognition: <b>trash_can</b>, distance" in ep2
    novel = {"found": False, "reason": "unrecognised: novel (nearest class 0, distance 760.65 > 37.69)", "confidence": 0.0}
    text = recognition_html(novel, {0: "trash_can"}, "knn")
    assert "nearest class trash_can" in text and "class 0" not in text and "20.2 times the threshold" in text


def test_memory_tree_is_labelled(run):
    html = (run / "report.html").read_text()
    mem = html[html.index("<h2>Learned memory") : html.index('id="ep1"')]
    tree = _svgs(mem)[0]
    assert "trash_can (" in tree and " views)</text>" in tree
    assert "split nodes" in mem and "leaves" in mem


def test_map_is_drawn_from_the_json_record_alone(run):
    rec = json.loads((run / "episodes" / "001.json").read_text())
    svg = map_svg(rec)
    root = ET.fromstring(svg)
    assert root.tag.endswith("svg")
    truth = re.search(r'<polyline class="path-truth"[^>]*stroke-width="([0-9.]+)"', svg)
    odo = re.search(r'<polyline class="path-odometry"[^>]*stroke-width="([0-9.]+)" [^>]*stroke-dasharray', svg)
    assert truth and odo and float(truth.group(1)) > 2 * float(odo.group(1))  # the odometry's dashes show on the true path
    assert svg.index("path-truth") < svg.index("path-odometry")  # drawn under it
    lr = rec["stages"]["learning"]
    assert svg.count('class="viewpoint"') + svg.count('class="skipped"') + svg.count('class="blocked"') == len(lr["plan"]["viewpoints"])
    assert svg.count('class="view"') == lr["views"]["n"] and 'class="start"' in svg and 'class="end"' in svg
    # the whole orbit circle is inside the drawing
    vb = [float(v) for v in re.search(r'viewBox="([^"]+)"', svg).group(1).split()]
    c = re.search(r'<circle class="orbit" cx="([0-9.-]+)" cy="([0-9.-]+)" r="([0-9.]+)"', svg)
    cx, cy, r = (float(c.group(k)) for k in (1, 2, 3))
    assert 0 <= cx - r and cx + r <= vb[2] and 0 <= cy - r and cy + r <= vb[3]
    no_orbit = {**rec, "stages": {k: v for k, v in rec["stages"].items() if k != "learning"}}
    assert "<polyline" not in map_svg(no_orbit)


def test_map_marks_skipped_blocked_viewpoints_and_bumps(run):
    rec = json.loads((run / "episodes" / "001.json").read_text())
    lr = rec["stages"]["learning"]
    n = len(lr["plan"]["viewpoints"])
    lr = {**lr, "skipped": [0, 1, 2], "blocked": [2], "bump_poses": [lr["path_truth"][3], lr["path_truth"][5]]}
    svg = map_svg({**rec, "stages": {**rec["stages"], "learning": lr}})
    assert svg.count('class="skipped"') == 2 and svg.count('class="blocked"') == 1 and svg.count('class="viewpoint"') == n - 3
    assert svg.count('class="bump"') == 2


def test_views_learned_are_a_strip_of_small_jpegs(run):
    html = (run / "report.html").read_text()
    rec = json.loads((run / "episodes" / "001.json").read_text())
    ep1 = html[html.index('id="ep1"') : html.index('id="ep2"')]
    views = re.findall(r'<img class="view" [^>]*src="data:image/jpeg;base64,([A-Za-z0-9+/=]+)"', ep1)
    assert len(views) == rec["stages"]["learning"]["views"]["n"] == 8
    assert "the 8 views of the orbit (learned as trash_can)" in ep1
    for v in views:
        img = cv2.imdecode(np.frombuffer(base64.b64decode(v), np.uint8), cv2.IMREAD_COLOR)
        assert img.shape == (96, 96, 3) and len(base64.b64decode(v)) < 6000
    assert '<img class="view"' not in html[html.index('id="ep2"') :]  # recognised: no orbit
