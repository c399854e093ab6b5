"""What the detector's top hand box does on each frame with a hand, by gesture, band and shirt colour (prints figures).

Why: hand AP50 mixes several kinds of error that call for different fixes. For each frame whose truth has
a hand, the highest-scoring hand box is one of
  hit        IoU >= 0.5 with the gesturing hand;
  ranked     another box is a hit but scores lower (often the other hand: the "relaxed" gesture's two
             hands hang alike, so which is labelled is a coin toss);
  extent     IoU in [0.1, 0.5): the right place, the wrong size;
  elsewhere  IoU < 0.1 (the other hand, skin-coloured clutter), with no hit below it;
  none       no hand box at all.
Groups: all, per gesture, per band, and whether the shirt's hue is within 0.06 of the skin's (a hand held
in front of a shirt of its own colour), read from each frame's truth scene.

    .venv/bin/python benchmarks/hand_errors.py --data DIR[,DIR...] [--models DIR] [--json]
"""

from __future__ import annotations

import argparse
import colorsys
import json
import os
import sys
from collections import Counter, defaultdict
from pathlib import Path

os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import numpy as np  # noqa: E402

OUTCOMES = ("hit", "ranked", "extent", "elsewhere", "none")
NEAR_HUE = 0.06  # shirt and skin hues (0-1 turn) closer than this count as "the same colour"


def top_box_outcome(boxes: np.ndarray, scores: np.ndarray, truth: tuple[float, float, float, float]) -> str:
    """One of OUTCOMES for hand boxes (N,4 xyxy) with their scores against the truth hand box."""
    from pointcog.detect import iou

    if len(boxes) == 0:
        return "none"
    order = np.argsort(-np.asarray(scores), kind="stable")
    ious = iou(np.asarray(truth, np.float64), np.asarray(boxes, np.float64)[order])[0]
    if ious[0] >= 0.5:
        return "hit"
    if (ious >= 0.5).any():
        return "ranked"
    return "extent" if ious[0] >= 0.1 else "elsewhere"


def shirt_group(scene_human: dict) -> str:
    """The Anny person's clothes and skin come from the seed (the scene names no colours unless it sets them)."""
    if scene_human.get("shirt_color") is None or scene_human.get("skin_color") is None:
        return "shirt=from the seed"
    a = colorsys.rgb_to_hsv(*scene_human["shirt_color"])[0]
    b = colorsys.rgb_to_hsv(*scene_human["skin_color"])[0]
    return "shirt=skin hue" if min(abs(a - b), 1 - abs(a - b)) < NEAR_HUE else "shirt=other hue"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--data", required=True, help="dataset folders, comma-separated")
    ap.add_argument("--models", default=None, help="models folder (default: the shipped one)")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)

    from pointcog.data import Dataset
    from pointcog.detect import Detector, eval_config

    det = Detector.load(args.models, threads=1)
    cfg = eval_config(det.config)  # as pointcog eval detect
    table: dict[str, Counter] = defaultdict(Counter)
    dirs = [d for d in args.data.split(",") if d]
    for d in dirs:
        for s in Dataset(d):
            t = s.truth
            if t.hand_box is None:
                continue
            boxes, scores = det.run(s.frame.rgb, cfg, depth=s.frame.depth).of("hand")
            o = top_box_outcome(boxes, scores, t.hand_box)
            for group in ("all", f"gesture={t.gesture}", f"band={t.band}", shirt_group(t.scene["human"])):
                table[group][o] += 1
    out = {g: {"frames": sum(c.values()), **{o: round(c[o] / sum(c.values()), 4) for o in OUTCOMES}} for g, c in sorted(table.items())}
    if args.json:
        print(json.dumps({"data": dirs, "models": args.models, "groups": out}, indent=1))
        return 0
    print(f"{'group':>24} {'frames':>6}  " + "  ".join(f"{o:>9}" for o in OUTCOMES))
    for g, r in out.items():
        print(f"{g:>24} {r['frames']:6d}  " + "  ".join(f"{100 * r[o]:8.1f}%" for o in OUTCOMES))
    return 0


if __name__ == "__main__":
    sys.exit(main())
