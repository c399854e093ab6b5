"""Closed-loop episodes on generated hidden-target scenes: what the robot learns when the pointed object hides.

Each scene has an occluder (trash can, bucket, box or chair) 1.6-2.4 m in front of the robot and a small
target (ball, bottle or box) that stands either right behind it on the robot's line of sight, 0.1-0.3 m
clear of it (hidden), or beside it (visible), with the person 0.9-1.5 m to the side pointing at the target.
Every episode runs with a fresh memory (``pointcog run``'s Session, one episode each), so the answer is
"new" and the robot learns by orbit: an episode is right when it learns the pointed object (after
retargeting, when the orbit's views show the ray passes the first choice), or, where the target is out of
view, answers no-target; a learned occluder is a wrong learn. ``--write DIR`` also saves the scene files,
so any scene can be rerun with ``pointcog run DIR/NN.yaml``.

    .venv/bin/python benchmarks/hidden_targets.py [--scenes 40] [--seed 6] [--boxes truth,detector] [--views 10] [--json]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

OCCLUDERS = ("trash_can", "bucket", "box", "chair")
TARGETS = ("ball", "bottle", "box")
HIDDEN_SHARE = 0.55
PERSON_RADIUS = 0.35


def scene_dict(seed: int, index: int) -> dict[str, Any]:
    """Scene ``index`` of the set ``seed`` as a scene-file mapping (robot at the origin, facing the group)."""
    from sim.world.objects import max_footprint_radius

    rng = np.random.default_rng([seed, index])
    hidden = bool(rng.random() < HIDDEN_SHARE)
    occ, tgt = str(rng.choice(OCCLUDERS)), str(rng.choice(TARGETS))
    r_occ, r_tgt = max_footprint_radius(occ), max_footprint_radius(tgt)
    d, lateral = float(rng.uniform(1.6, 2.4)), float(rng.uniform(-0.4, 0.4))
    bearing = math.atan2(lateral, d)
    ox, oy = d * math.cos(bearing), d * math.sin(bearing)
    if hidden:  # on the line of sight, past the occluder
        gap = r_occ + r_tgt + float(rng.uniform(0.1, 0.3))
        tx, ty = ox + gap * math.cos(bearing), oy + gap * math.sin(bearing)
    else:  # beside it, at the same range
        side = 1.0 if rng.random() < 0.5 else -1.0
        off = side * (r_occ + r_tgt + float(rng.uniform(0.35, 0.6)))
        tx, ty = ox - off * math.sin(bearing), oy + off * math.cos(bearing)
    side = 1.0 if rng.random() < 0.5 else -1.0
    if not hidden:  # the person on the target's far side from the occluder
        side = math.copysign(1.0, off)
    for _ in range(100):  # beside the target, clear of both objects (the person's footprint is 0.35 m)
        reach = float(rng.uniform(0.9, 1.5))
        hx, hy = tx + float(rng.uniform(-0.2, 0.4)), ty + side * reach
        if all(math.hypot(hx - x, hy - y) > r + PERSON_RADIUS + 0.1 for x, y, r in ((tx, ty, r_tgt), (ox, oy, r_occ))):
            break
    else:
        raise RuntimeError(f"hidden-targets seed {seed} scene {index}: no place for the person")
    yaw = math.degrees(math.atan2((ty + oy + hy) / 3.0, (tx + ox + hx) / 3.0))  # the camera on the group
    return {
        "version": 1,
        "name": f"hidden-targets-{seed}-{index:02d}",
        "seed": int(seed) * 1000 + index,
        "robot": {"x": 0.0, "y": 0.0, "yaw_deg": round(yaw, 1), "camera_pitch_deg": -10.0},
        "human": {"x": round(hx, 3), "y": round(hy, 3), "gesture": "point", "target": "target", "hand": "right" if side > 0 else "left"},
        "objects": [
            {"id": "target", "class": tgt, "x": round(tx, 3), "y": round(ty, 3), "yaw_deg": round(float(rng.uniform(0, 360)), 1)},
            {"id": "occluder", "class": occ, "x": round(ox, 3), "y": round(oy, 3), "yaw_deg": round(float(rng.uniform(0, 360)), 1)},
        ],
        "_hidden": hidden,
    }


def scene_file(raw: dict[str, Any]) -> dict[str, Any]:
    """A :func:`scene_dict` without its private keys (``_hidden``): what a scene file holds."""
    return {k: v for k, v in raw.items() if not k.startswith("_")}


def outcome(record: dict[str, Any]) -> str:
    """One episode's outcome: learned-right, learned-wrong (the orbit learned another object than the pointed
    one), or the answer given without learning (no-target, not-pointing, new when the orbit failed)."""
    learning = record["stages"].get("learning") or {}
    if learning.get("success"):
        return "learned-right" if record["checks"]["learned"] else "learned-wrong"
    return str(record["decision"]["answer"])


def run(scenes: list[dict[str, Any]], boxes: str, views: int) -> list[dict[str, Any]]:
    from sim.loop.episode import EpisodeSpec, RunConfig, Session
    from sim.scene.spec import parse_scene

    config = RunConfig(boxes=boxes, n_views=views)
    rows = []
    for i, raw in enumerate(scenes):
        scene = parse_scene(scene_file(raw), source=raw["name"])
        t = time.perf_counter()
        ep = Session(config, overlays=False).run(EpisodeSpec(1, scene, raw["name"]))  # a fresh memory each
        target = next(o for o in ep.record["truth"]["objects"] if o["id"] == "target")
        rows.append(
            {
                "scene": i,
                "hidden": raw["_hidden"],
                "target_visible_pixels": target["visible_pixels"],
                "outcome": outcome(ep.record),
                "retargeted": bool((ep.record["stages"].get("learning") or {}).get("retargeted")),
                "correct": bool(ep.record["checks"]["episode_correct"]),
                "seconds": round(time.perf_counter() - t, 1),
            }
        )
        kind, verdict = "hidden " if raw["_hidden"] else "visible", "right" if rows[-1]["correct"] else "WRONG"
        print(f"[{boxes}] {i:02d} {kind} {rows[-1]['outcome']} {verdict}", file=sys.stderr, flush=True)
    return rows


def tally(rows: list[dict[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for kind, hidden in (("hidden", True), ("visible", False)):
        sel = [r for r in rows if r["hidden"] == hidden]
        counts: dict[str, int] = {}
        for r in sel:
            counts[r["outcome"]] = counts.get(r["outcome"], 0) + 1
        out[kind] = {
            "n": len(sel),
            "right": sum(r["correct"] for r in sel),
            "outcomes": dict(sorted(counts.items())),
            "retargeted_right": sum(r["retargeted"] and r["outcome"] == "learned-right" for r in sel),
        }
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", type=int, default=40)
    ap.add_argument("--seed", type=int, default=6, help="the set's seed (6, the default: the figures in the README; 5: a second set)")
    ap.add_argument("--boxes", default="truth,detector", help="comma-separated: truth, detector")
    ap.add_argument("--views", type=int, default=10)
    ap.add_argument("--write", type=Path, default=None, help="also save the scene files here")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    box_sources = [b.strip() for b in args.boxes.split(",") if b.strip()]
    if args.scenes < 1:
        ap.error(f"--scenes must be at least 1, got {args.scenes}")
    if not box_sources or any(b not in ("truth", "detector") for b in box_sources):
        ap.error(f"--boxes takes truth and/or detector, comma-separated; got {args.boxes!r}")
    if not 2 <= args.views <= 200:
        ap.error(f"--views must be in [2, 200] (an orbit's views), got {args.views}")
    scenes = [scene_dict(args.seed, i) for i in range(args.scenes)]
    if args.write is not None:
        import yaml

        args.write.mkdir(parents=True, exist_ok=True)
        for i, s in enumerate(scenes):
            (args.write / f"{i:02d}.yaml").write_text(yaml.safe_dump(scene_file(s), sort_keys=False))
    summary: dict[str, Any] = {"scenes": args.scenes, "seed": args.seed, "views": args.views, "results": {}}
    for boxes in box_sources:
        rows = run(scenes, boxes, args.views)
        summary["results"][boxes] = {**tally(rows), "episodes": rows}
    if args.json:
        print(json.dumps(summary, indent=1))
    else:
        for boxes, res in summary["results"].items():
            for kind in ("hidden", "visible"):
                r = res[kind]
                n_re = r["retargeted_right"]
                print(f"{boxes:8s} {kind:7s} {r['right']}/{r['n']} right; {r['outcomes']}; learned right after a retarget {n_re}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
