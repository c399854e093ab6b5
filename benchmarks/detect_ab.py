"""Before/after latency of ``Detector.run``: the working tree's pointcog/detect.py against another
revision's, on the same onnxruntime sessions and frames, alternating frame by frame so that a noisy
VM slows both alike (prints medians and their ratio; asserts nothing).

    .venv/bin/python benchmarks/detect_ab.py --baseline HEAD [--data DIR] [--frames 60] [--repeats 4]

Also checks that both return the same boxes and scores (prints how many frames differ), since a
speed-up of the pre- and post-processing should not change a single detection.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

import numpy as np  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--baseline", default="HEAD", help="git revision whose pointcog/detect.py is the 'before'")
    ap.add_argument("--data", default=None, help="dataset folder (default: frames rendered from scenes/*.yaml)")
    ap.add_argument("--frames", type=int, default=60)
    ap.add_argument("--repeats", type=int, default=4)
    args = ap.parse_args()
    if hasattr(os, "sched_setaffinity"):
        try:
            os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
        except OSError:
            pass
    from benchmarks.detect_bench import frames_and_boxes
    from benchmarks.revision import module_at
    from pointcog import detect as after

    before = module_at(args.baseline, "pointcog/detect.py")
    new = after.Detector.load(threads=1)
    old = before.Detector(new.human, new.hand, before.DetectorConfig(), new.refine, new.human_refine)
    images = [rgb for rgb, _ in frames_and_boxes(args.data, args.frames)]
    t_old, t_new, differ = [], [], 0
    for rep in range(args.repeats):
        for rgb in images:
            t = time.perf_counter()
            a = old.run(rgb)
            t_old.append(time.perf_counter() - t)
            t = time.perf_counter()
            b = new.run(rgb)
            t_new.append(time.perf_counter() - t)
            if rep == 0:
                differ += not (np.array_equal(a.boxes, b.boxes) and np.array_equal(a.scores, b.scores))
    mo, mn = float(np.median(t_old)) * 1e3, float(np.median(t_new)) * 1e3
    print(
        f"{args.baseline}: {mo:.2f} ms   working tree: {mn:.2f} ms   ratio {mn / mo:.3f}   "
        f"(medians of {len(t_old)} runs each, one thread; {differ} of {len(images)} frames with other detections)"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
