"""Assemble assets/models: copy trained ONNX files, measure them, write manifest.json (training-time tool).

    python -m pointcog.train.release --models DIR [DIR ...] --train-data DIR --held-out DIR --out assets/models

For every model: file, sha256, bytes, its training record (command, seed, epochs, seconds). Then the
figures of ``pointcog eval detect`` and ``pointcog eval gesture`` on the training dataset's test split
(in distribution) and on the whole held-out dataset, with one onnxruntime thread.
"""

from __future__ import annotations

import argparse
import json
import logging
import shutil
import sys
import time
from pathlib import Path
from typing import Any

logger = logging.getLogger(__name__)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m pointcog.train.release")
    ap.add_argument("--models", nargs="+", required=True, help="folders written by pointcog train")
    ap.add_argument("--train-data", required=True)
    ap.add_argument("--held-out", required=True)
    ap.add_argument("--out", default="assets/models")
    ap.add_argument("--datasets-json", default=None, help="a JSON file describing how the datasets were made")
    ap.add_argument("--training-json", default=None, help="a JSON file describing the training runs (warm-start chains)")
    ap.add_argument("--extra-json", default=None, help="a JSON object of further top-level entries (architecture, latency, ...)")
    args = ap.parse_args(argv)

    from pointcog import models
    from pointcog.console import configure_logging, progress_bar
    from pointcog.data import Dataset
    from pointcog.detect import Detector
    from pointcog.detect import evaluate as eval_detect
    from pointcog.gesture import GestureClassifier
    from pointcog.gesture import evaluate as eval_gesture

    configure_logging()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    entries = {}
    for d in map(Path, args.models):
        m = json.loads((d / models.MANIFEST).read_text())
        for name, e in m["models"].items():
            shutil.copy(d / e["file"], out / e["file"])
            entries[name] = {**e, **models.entry(name, out / e["file"])}
    manifest: dict[str, Any] = {"models": entries}
    if args.datasets_json:
        manifest["datasets"] = json.loads(Path(args.datasets_json).read_text())
    if args.training_json:
        manifest["training"] = json.loads(Path(args.training_json).read_text())
    if args.extra_json:
        extra = json.loads(Path(args.extra_json).read_text())
        manifest.update({k: v for k, v in extra.items() if k not in ("models", "metrics", "total_bytes")})
    (out / models.MANIFEST).write_text(json.dumps(manifest, indent=1, sort_keys=True) + "\n")

    det = Detector.load(out, threads=1)
    ges = GestureClassifier.load(out, threads=1)
    metrics: dict[str, dict[str, Any]] = {}
    for key, root, split in (("in_distribution_test_split", args.train_data, "test"), ("held_out", args.held_out, None)):
        t0 = time.perf_counter()
        metrics[key] = {
            "data": str(root),
            "split": split or "all",
            "detect": eval_detect(progress_bar(Dataset(root, split=split), desc=f"detect {key}", unit="frame", leave=False), det),
            "gesture": eval_gesture(progress_bar(Dataset(root), desc=f"gesture {key}", unit="frame", leave=False), ges),
        }
        logger.info(
            "%s: %s gesture %s (%.0f s)",
            key,
            json.dumps(metrics[key]["detect"]["ap50"]),
            json.dumps(metrics[key]["gesture"]["splits"]),
            time.perf_counter() - t0,
        )
    manifest["metrics"] = metrics
    manifest["total_bytes"] = sum(e["bytes"] for e in entries.values())
    (out / models.MANIFEST).write_text(json.dumps(manifest, indent=1, sort_keys=True) + "\n")
    print(json.dumps(metrics, indent=1, sort_keys=True))
    return 0


if __name__ == "__main__":
    sys.exit(main())
