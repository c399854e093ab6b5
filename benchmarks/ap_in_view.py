"""Detector AP50 split by whether an object class is in view (prints figures, asserts nothing).

Why: 41 % of the held-out sampler's frames show a floor lamp, a held-out class that the human net took for
a person; the overall AP50 mixes those frames with the rest. This prints ``pointcog eval detect``'s AP50
(hand, human, per band) on the frames where ``--class`` has at least ``--min-pixels`` visible pixels and on
the others, over one or more dataset folders taken together (frame ids offset by 100000 per folder).

    .venv/bin/python benchmarks/ap_in_view.py --data DIR[,DIR...] [--class lamp] [--min-pixels 50] [--models DIR] [--json]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import types
from pathlib import Path

os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
sys.path.insert(0, str(Path(__file__).resolve().parent.parent))


def samples(dirs: list[str], cls: str, min_pixels: int, in_view: bool):
    """The frames of ``dirs`` where ``cls`` is (or is not) in view, with ids unique across folders. Which side a
    frame is on comes from its truth file alone, so each pass decodes only its own frames' images."""
    from pointcog.data import Dataset, read_json
    from pointcog.types import GroundTruth

    for k, d in enumerate(dirs):
        ds = Dataset(d)
        for info in ds.frames:
            objects = GroundTruth.from_dict(read_json(ds.path("truth", info.index))).objects
            if any(o.class_name == cls and o.visible_pixels >= min_pixels for o in objects) == in_view:
                s = ds.load(info)
                yield types.SimpleNamespace(index=k * 100000 + int(s.index), frame=s.frame, truth=s.truth)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--data", required=True, help="dataset folders, comma-separated")
    ap.add_argument("--class", dest="cls", default="lamp", help="object class name (sim.world.objects.CLASSES or a distractor)")
    ap.add_argument("--min-pixels", type=int, default=50, help="visible pixels for the class to count as in view")
    ap.add_argument("--models", default=None, help="models folder (default: the shipped one)")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)

    from pointcog.detect import Detector, evaluate

    det = Detector.load(args.models, threads=1)
    dirs = [d for d in args.data.split(",") if d]
    out = {}
    for in_view in (True, False):
        r = evaluate(samples(dirs, args.cls, args.min_pixels, in_view), det)
        key = f"{args.cls}_in_view" if in_view else f"no_{args.cls}"
        out[key] = {"frames": r["n_frames"], "ap50": r["ap50"], "ap50_by_band": r["ap50_by_band"]}
        if not args.json:
            bands = " ".join(f"{b} {v['hand']:.3f}/{v['human']:.3f}" for b, v in r["ap50_by_band"].items())
            print(
                f"{key:>16}: {r['n_frames']:5d} frames  hand {r['ap50']['hand']:.4f}  human {r['ap50']['human']:.4f}  "
                f"| hand/human by band: {bands}",
                flush=True,
            )
    if args.json:
        print(json.dumps({"data": dirs, "class": args.cls, "min_pixels": args.min_pixels, **out}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
