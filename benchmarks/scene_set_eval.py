"""Per-scene-file tables of a ``pointcog dataset --from-scenes`` set (sim.scene.sets).

Each frame's scene file is read from dataset.json's frame index (``scene_file``). Per file: the gesture
classifier's accuracy on the true hand boxes (as ``pointcog eval gesture``) and, for pointing frames, each
direction method's mean error and share under 30 deg (as ``pointcog eval direction``, one segmentation
per frame and method: pointcog.evaluation.direction_records; a frame without an estimate counts in
``fail`` and not in the mean).

    .venv/bin/python benchmarks/scene_set_eval.py --data DIR [--method thesis,finger+] [--boxes truth|detector] [--json]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path
from typing import Any

os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from pointcog import evaluation  # noqa: E402
from pointcog.data import Dataset  # noqa: E402

GEOMETRIC = ("thesis", "pca", "arm-axis", "finger", "finger+")


def scene_files(data: Dataset) -> dict[int, str]:
    """Frame index -> scene file, from dataset.json (a sampler dataset has none: KeyError)."""
    rows = data.meta["frames"]
    if rows and "scene_file" not in rows[0]:
        raise KeyError(f"{data.root}: not a --from-scenes dataset (its frames name no scene_file)")
    return {int(r["index"]): r["scene_file"] for r in rows}


def gesture_by_scene(data: Dataset, files: dict[int, str], models: str | None) -> dict[str, dict[str, Any]]:
    """Per scene file: frames with a true hand box, and the share the classifier gets right (pointing or not)."""
    from pointcog.gesture import GestureClassifier

    model = GestureClassifier.load(models)
    hits: dict[str, list[bool]] = {}
    for s in data:
        if s.truth.hand_box is not None:
            hits.setdefault(files[s.index], []).append(model.run(s.frame, s.truth.hand_box).is_pointing == s.truth.is_pointing)
    return {f: {"n": len(v), "accuracy": round(sum(v) / len(v), 4)} for f, v in hits.items()}


def direction_by_scene(data: Dataset, files: dict[int, str], methods: tuple[str, ...], detector: Any = None) -> dict[str, dict[str, Any]]:
    """Per scene file and method: pointcog.evaluation.summarize of the pointing frames' errors."""
    records = evaluation.direction_records((s for s in data if s.truth.is_pointing), methods, detector=detector)
    out: dict[str, dict[str, Any]] = {}
    for f in sorted({files[r.index] for r in records}):
        mine = [r for r in records if files[r.index] == f]
        out[f] = {m: evaluation.summarize([r.errors[m] for r in mine]) for m in methods}
    return out


def table(gesture: dict[str, dict[str, Any]], direction: dict[str, dict[str, Any]], methods: tuple[str, ...]) -> str:
    head = "| scene file | frames | gesture acc. | " + " | ".join(f"{m} mean (<30)" for m in methods) + " |"
    lines = [head, "|" + "---|" * (3 + len(methods))]
    for f in sorted(set(gesture) | set(direction)):
        g = gesture.get(f)
        cells = [f, str(g["n"]) if g else "-", f"{100 * g['accuracy']:.0f} %" if g else "-"]
        for m in methods:
            e = direction.get(f, {}).get(m)
            cells.append(
                "-"
                if e is None or e["mean_deg"] is None
                else f"{e['mean_deg']:.1f} ({100 * e['under_30']:.0f} %)" + (f" {e['failures']} fail" if e["failures"] else "")
            )
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", required=True, help="a dataset folder from pointcog dataset --from-scenes")
    ap.add_argument("--method", default=",".join(GEOMETRIC), help="direction methods, comma-separated")
    ap.add_argument("--boxes", choices=("truth", "detector"), default="truth", help="direction: true or detected hand boxes")
    ap.add_argument("--models", default=None, help="model folder (default: assets/models)")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    methods = tuple(m for m in args.method.split(",") if m)
    data = Dataset(args.data)
    files = scene_files(data)
    detector = None
    if args.boxes == "detector":
        from pointcog.detect import Detector

        detector = Detector.load(args.models)
    gesture = gesture_by_scene(data, files, args.models)
    direction = direction_by_scene(data, files, methods, detector)
    if args.json:
        print(json.dumps({"gesture": gesture, "direction": direction, "boxes": args.boxes}, indent=1, sort_keys=True))
    else:
        print(f"{args.data}: {len(data)} frames, direction on {args.boxes} boxes")
        print(table(gesture, direction, methods))
    return 0


if __name__ == "__main__":
    sys.exit(main())
