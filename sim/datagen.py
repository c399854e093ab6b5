"""Training and held-out datasets for the shipped detector and gesture models (lives in ``sim``: pointcog never imports sim).

    python -m sim.datagen --preset train --scenes 500 --views 3 --seed 1301 --out DIR
    python -m sim.datagen --preset held-out --scenes 200 --views 3 --seed 7707 --out DIR

Writes an ordinary ``pointcog dataset`` folder (sim.dataset.generate, one process),
only with the scene sampler's config replaced by one of :data:`PRESETS`; the config
is recorded in the folder's dataset.json (``sampler_config``). The held-out preset
covers ranges the training one does not: darker and olive skin tones, lighter and
more saturated clothes, dim ambient light with a strong sun, shorter and broader
people, other object classes, and the "ok" gesture (never seen in training).
Once ``sim.sampler.SAMPLER_PRESETS`` exists, ``pointcog dataset --sampler NAME``
does the same.
"""

from __future__ import annotations

import argparse
import sys

from sim.human import _SKIN

TRAIN_SKIN = tuple(tuple(float(v) for v in c) for c in _SKIN[:6])  # very light .. dark, not the darkest
HELD_OUT_SKIN = ((0.29, 0.18, 0.12), (0.45, 0.33, 0.20), (0.70, 0.58, 0.36), (0.80, 0.62, 0.45))  # darkest + olive


def presets() -> dict:
    from sim.sampler import SamplerConfig

    train = SamplerConfig(
        skin_tones=TRAIN_SKIN, height_range=(1.6, 1.95), build_range=(0.85, 1.15),
        clothes_value_range=(0.1, 0.8), clothes_saturation_range=(0.05, 0.6),
        ambient_range=(0.25, 0.6), sun_intensity_range=(1.5, 5.0),
        other_gestures=("open-palm", "fist", "thumbs-up", "wave", "relaxed"),
        classes=("chair", "office_chair", "trash_can", "pipe", "demijohn", "bucket", "box", "ball", "stool"),
    )
    held_out = SamplerConfig(
        skin_tones=HELD_OUT_SKIN, height_range=(1.45, 1.6), build_range=(1.15, 1.3),
        clothes_value_range=(0.8, 0.98), clothes_saturation_range=(0.6, 0.95),
        ambient_range=(0.1, 0.25), sun_intensity_range=(5.0, 8.0),
        other_gestures=("open-palm", "fist", "thumbs-up", "ok", "wave", "relaxed"),
        classes=("traffic_cone", "lamp", "bottle", "tire", "box", "ball"),
    )
    return {"train": train, "held-out": held_out}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m sim.datagen")
    ap.add_argument("--preset", required=True, choices=("train", "held-out"))
    ap.add_argument("--scenes", type=int, required=True)
    ap.add_argument("--seed", type=int, required=True)
    ap.add_argument("--views", type=int, default=1)
    ap.add_argument("--out", required=True)
    ap.add_argument("--resume", action="store_true")
    args = ap.parse_args(argv)

    import sim.dataset as ds

    cfg = presets()[args.preset]
    ds.sampler_config = lambda spec: cfg  # one process: the replacement is seen by every shard
    spec = ds.DatasetSpec(scenes=args.scenes, seed=args.seed, views=args.views)
    res = ds.generate(spec, args.out, workers=1, resume=args.resume, progress=True)
    print(f"wrote {args.out}: {res.frames} frames in {res.seconds:.1f} s (preset {args.preset})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
