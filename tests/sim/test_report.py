"""report.html of pointcog run: overlays, maps, memory tree and summary tables, all in one file."""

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
from sim.report import map_svg
from tests.conftest import SCENES


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """One demo episode with ground-truth boxes and a short orbit."""
    out = tmp_path_factory.mktemp("report")
    assert main(["run", str(SCENES / "demo.yaml"), "--out", str(out), "--boxes", "truth", "--views", "8"]) == 0
    return out


def test_report_is_self_contained_with_overlay_map_tree_and_tables(run):
    html = (run / "report.html").read_text()
    pngs = re.findall(r'src="data:image/png;base64,([A-Za-z0-9+/=]+)"', html)
    assert len(pngs) == 1
    img = cv2.imdecode(np.frombuffer(base64.b64decode(pngs[0]), np.uint8), cv2.IMREAD_COLOR)
    assert img.shape == (480, 640, 3)
    assert (run / "episodes" / "001_overlay.png").is_file()
    svgs = re.findall(r"<svg.*?</svg>", html, re.S)
    assert len(svgs) == 2  # the memory tree and the episode's map
    for s in svgs:
        ET.fromstring(s)  # well-formed
    assert "trash_can" in svgs[0]  # the learned class in the tree
    assert "<polyline" in svgs[1] and "person" in svgs[1]  # the orbit path on the map
    for heading in ("Decisions", "Episodes", "Stage timings", "Learned memory"):
        assert f"<h2>{heading}" in html
    assert "http://" not in html.replace("http://www.w3.org/2000/svg", "")  # nothing fetched from elsewhere


def test_map_is_drawn_from_the_json_record_alone(run):
    rec = json.loads((run / "episodes" / "001.json").read_text())
    svg = map_svg(rec)
    root = ET.fromstring(svg)
    assert root.tag.endswith("svg")
    assert svg.count("<polyline") == 2  # path from the ground truth and from odometry
    no_orbit = {**rec, "stages": {k: v for k, v in rec["stages"].items() if k != "learning"}}
    assert "<polyline" not in map_svg(no_orbit)
