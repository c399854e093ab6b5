"""Rebuild the README's pictures: ``python docs/images/make_images.py`` from the repository root.

``frame.jpg``: the rgb, depth and instance mask ``pointcog render scenes/demo.yaml`` writes, side by side.
``report.jpg``: episode 1 of ``pointcog run scenes/session`` as its ``report.html`` shows it (the frame's
overlay and the top-down map), photographed with headless Chromium (skipped where there is none).
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import cv2
import numpy as np

HERE = Path(__file__).resolve().parent
REPO = HERE.parent.parent
POINTCOG = [sys.executable, "-m", "sim.cli"]


def frame_picture(out: Path, work: Path) -> None:
    """rgb | depth (colour-mapped, 0.5-4.5 m) | mask (one colour per instance id), each 320x240."""
    subprocess.run(POINTCOG + ["render", "scenes/demo.yaml", "--out", str(work)], cwd=REPO, check=True)
    rgb = cv2.imread(str(work / "rgb.png"))
    depth = cv2.imread(str(work / "depth.png"), cv2.IMREAD_UNCHANGED).astype(np.float32) / 1000.0
    mask = cv2.imread(str(work / "mask.png"), cv2.IMREAD_UNCHANGED)
    scaled = np.clip((depth - 0.5) / 4.0, 0.0, 1.0)
    depth_img = cv2.applyColorMap((255 * (1.0 - scaled)).astype(np.uint8), cv2.COLORMAP_TURBO)
    depth_img[depth == 0] = 0
    palette = np.random.default_rng(7).integers(40, 256, (65536, 3), dtype=np.uint8)
    palette[0] = 0
    mask_img = palette[mask]
    panels = [cv2.resize(p, (320, 240), interpolation=cv2.INTER_AREA) for p in (rgb, depth_img, mask_img)]
    cv2.imwrite(str(out), np.hstack(panels), [cv2.IMWRITE_JPEG_QUALITY, 85])


def report_picture(out: Path, work: Path) -> None:
    """Episode 1's section of the demo session's report, cut from a headless-Chromium screenshot."""
    browser = shutil.which("chromium") or shutil.which("chromium-browser") or shutil.which("google-chrome")
    if browser is None:
        print("no chromium: report.jpg left as it is", file=sys.stderr)
        return
    subprocess.run(POINTCOG + ["run", "scenes/session", "--out", str(work)], cwd=REPO, check=True)
    shot = work / "report.png"
    subprocess.run(
        [
            browser,
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--hide-scrollbars",
            f"--screenshot={shot}",
            "--window-size=1280,2400",
            (work / "report.html").as_uri(),
        ],
        check=True,
        capture_output=True,
    )
    page = cv2.imread(str(shot))
    top = _episode_top(page)
    crop = page[top : top + 565, 92:1075]
    crop = cv2.resize(crop, (int(crop.shape[1] * 0.85), int(crop.shape[0] * 0.85)), interpolation=cv2.INTER_AREA)
    cv2.imwrite(str(out), crop, [cv2.IMWRITE_JPEG_QUALITY, 82])


def _episode_top(page: np.ndarray) -> int:
    """The row just above episode 1's heading: the last horizontal rule of the page's first screen."""
    dark = (page < 210).all(axis=2).mean(axis=1)
    rules = np.flatnonzero(dark > 0.7)
    return int(rules[-1]) + 20 if rules.size else 1730


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        frame_picture(HERE / "frame.jpg", Path(tmp) / "render")
        report_picture(HERE / "report.jpg", Path(tmp) / "run")


if __name__ == "__main__":
    main()
