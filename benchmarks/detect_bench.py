"""Latency of the shipped detector and gesture classifier on one onnxruntime thread (prints, asserts nothing).

Per 640x480 frame: the whole ``Detector.run`` with the frame's depth, as the pipeline runs it (resize, human
net, crops, hand net, decoding, the box refiners when shipped: the RGB-D hand refiner where there is one), the
same on the bare RGB image (the RGB refiner), without the refiners (one stage), and each net alone; per hand crop:
``GestureClassifier.run``. Frames come from a dataset folder (``--data``) or are rendered from scenes/*.yaml.
Medians over ``--repeats`` passes, pinned to one core where the OS allows.

    .venv/bin/python benchmarks/detect_bench.py [--data DIR] [--frames 50] [--threads 1] [--json]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

import numpy as np  # noqa: E402


def frames_and_boxes(data: str | None, n: int):
    if data:
        from pointcog.data import Dataset

        ds = Dataset(data)
        out = []
        for i in range(min(n, len(ds))):
            s = ds[i]
            out.append((s.frame, s.truth.hand_box))
        return out
    from sim.scene.spec import load_scene
    from sim.world.simulation import Simulation

    out = []
    for p in sorted((REPO / "scenes").glob("*.yaml")):
        with Simulation(load_scene(p)) as sim:
            f = sim.render()
            out.append((f.frame, f.truth.hand_box))
    return out


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--data", default=None)
    ap.add_argument("--frames", type=int, default=50)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    if args.threads == 1 and hasattr(os, "sched_setaffinity"):
        try:
            os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
        except OSError:
            pass
    from pointcog import detect as D
    from pointcog import models
    from pointcog.gesture import GestureClassifier

    det = D.Detector.load(threads=args.threads)
    ges = GestureClassifier.load(threads=args.threads)
    items = frames_and_boxes(args.data, args.frames)
    for frame, _ in items[:3]:
        det.run(frame.rgb, depth=frame.depth)
    rgb_only_ms: list[float] = []
    frame_ms, one_stage_ms, human_ms, hand_ms, refine_ms, human_refine_ms, crop_ms = [], [], [], [], [], [], []
    hx = np.zeros((1, 3, det.hand_size, det.hand_size), np.float32)
    rs = D.input_side(det.refine, D.REFINE_INPUT) if det.refine is not None else D.REFINE_INPUT
    us = D.input_side(det.human_refine, D.REFINE_INPUT) if det.human_refine is not None else D.REFINE_INPUT
    rx = np.zeros((6, 3, rs, rs), np.float32)  # three candidates and their mirror images
    ux = np.zeros((8, 3, us, us), np.float32)  # four human candidates and their mirror images
    from dataclasses import replace

    one_stage = replace(det.config, refine_weight=0.0, human_refine_weight=0.0)
    for _ in range(args.repeats):
        for frame, box in items:
            rgb = frame.rgb
            frame_ms.append(det.run(rgb, depth=frame.depth).ms)  # as the pipeline runs it: the RGB-D refiner, if shipped
            rgb_only_ms.append(det.run(rgb).ms)  # a bare RGB image: the RGB refiner
            one_stage_ms.append(det.run(rgb, one_stage).ms)
            if det.refine is not None:
                t = time.perf_counter()
                det.refine.run(None, {"input": rx})
                refine_ms.append((time.perf_counter() - t) * 1e3)
            if det.human_refine is not None:
                t = time.perf_counter()
                det.human_refine.run(None, {"input": ux})
                human_refine_ms.append((time.perf_counter() - t) * 1e3)
            x = D.human_input(rgb)
            t = time.perf_counter()
            det.human.run(None, {"input": x})
            human_ms.append((time.perf_counter() - t) * 1e3)
            t = time.perf_counter()
            det.hand.run(None, {"input": hx})
            hand_ms.append((time.perf_counter() - t) * 1e3)
            if box is not None:
                t = time.perf_counter()
                ges.run(frame, box)  # the frame: an RGB-D model also reads its depth
                crop_ms.append((time.perf_counter() - t) * 1e3)
    manifest = models.load_manifest()
    res = {
        "threads": args.threads,
        "frames": len(items),
        "repeats": args.repeats,
        "detector_ms_per_frame": float(np.median(frame_ms)),
        "detector_ms_p90": float(np.percentile(frame_ms, 90)),
        "detector_rgb_only_ms_per_frame": float(np.median(rgb_only_ms)),
        "rgbd_hand_refiner": det.refine_rgbd is not None,
        "detector_one_stage_ms_per_frame": float(np.median(one_stage_ms)),
        "human_net_ms": float(np.median(human_ms)),
        "hand_net_ms_per_crop": float(np.median(hand_ms)),
        "refine_net_ms_3_candidates": float(np.median(refine_ms)) if refine_ms else None,
        "refine_passes": det.config.refine_passes,  # a frame runs the hand refiner this many times
        "human_refine_net_ms_4_candidates": float(np.median(human_refine_ms)) if human_refine_ms else None,
        "gesture_ms_per_crop": float(np.median(crop_ms)) if crop_ms else None,
        "model_bytes": {k: v["bytes"] for k, v in manifest["models"].items()},
        "cpu": next(
            (ln.split(":", 1)[1].strip() for ln in Path("/proc/cpuinfo").read_text().splitlines() if ln.startswith("model name")), "?"
        )
        if Path("/proc/cpuinfo").exists()
        else "?",
    }
    if args.json:
        print(json.dumps(res, indent=1, sort_keys=True))
    else:
        print(f"{res['cpu']}, {args.threads} onnxruntime thread(s), {len(items)} frames x {args.repeats}")
        print(
            f"detector: {res['detector_ms_per_frame']:.2f} ms per 640x480 frame (median; p90 {res['detector_ms_p90']:.2f})"
            f"  = human net {res['human_net_ms']:.2f} ms + hand net {res['hand_net_ms_per_crop']:.2f} ms per crop + pre/post"
        )
        print(
            f"  on the bare RGB image: {res['detector_rgb_only_ms_per_frame']:.2f} ms;"
            f" without the box refiners: {res['detector_one_stage_ms_per_frame']:.2f} ms"
            + (
                f"; hand refiner net {res['refine_net_ms_3_candidates']:.2f} ms for 3 candidates (x2 mirrored),"
                f" {res['refine_passes']} pass(es) a frame"
                if res["refine_net_ms_3_candidates"] is not None
                else " (no hand refiner shipped)"
            )
            + (
                f"; human refiner net {res['human_refine_net_ms_4_candidates']:.2f} ms for 4 candidates (x2 mirrored)"
                if res["human_refine_net_ms_4_candidates"] is not None
                else ""
            )
        )
        if res["gesture_ms_per_crop"] is not None:
            print(f"gesture: {res['gesture_ms_per_crop']:.3f} ms per hand crop (median, crop + net)")
        print("models: " + ", ".join(f"{k} {v / 1e3:.0f} kB" for k, v in res["model_bytes"].items()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
