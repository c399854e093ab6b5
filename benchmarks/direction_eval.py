"""Pointing-direction benchmark: every pointcog.direction method against the simulator's truth.

Renders pointing frames across the three distance bands (band mix close:mid:far =
41:169:77 as in the thesis data set, scaled to --frames) by re-seeding and moving/
re-aiming the person of scenes/{close,mid,far}.yaml, segments the hand inside the TRUE
hand box (truth.hand_box), takes the human centre from the TRUE human box, and prints
each method's mean angle error and share under 10/20/30 degrees against
truth.ray_camera, overall and per band, plus stage timings.

    .venv/bin/python benchmarks/direction_eval.py --frames 90 [--json] [--cache /tmp/direval]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

import numpy as np  # noqa: E402

from pointcog import direction, segment  # noqa: E402
from pointcog.types import Intrinsics, RGBDFrame  # noqa: E402

MIX = {"close": 41, "mid": 169, "far": 77}
GESTURES = ("point", "point-thumb-out")


def _scenes(n: int, seed: int):
    """Yield (band, scene) pairs: perturbed copies of the shipped band scenes."""
    from sim.scene import SceneError, load_scene, parse_scene

    rng = np.random.default_rng(seed)
    total = sum(MIX.values())
    counts = {b: max(1, round(n * k / total)) for b, k in MIX.items()}
    for band, count in counts.items():
        base = load_scene(REPO / "scenes" / f"{band}.yaml").to_dict()
        made = tries = 0
        while made < count and tries < count * 20:
            tries += 1
            d = json.loads(json.dumps(base))
            d["seed"] = int(rng.integers(1, 2**31 - 1))
            h = d["human"]
            h["x"] = float(h["x"] + rng.uniform(-0.15, 0.15))
            h["y"] = float(h["y"] + rng.uniform(-0.3, 0.3))
            h["gesture"] = str(rng.choice(GESTURES))
            h["target"] = str(rng.choice([o["id"] for o in d["objects"]]))
            h["hand"] = str(rng.choice(["left", "right"]))
            h["wrist_deviation_deg"] = [float(rng.uniform(-15, 15)), float(rng.uniform(-15, 15))]
            h.pop("yaw_deg", None) if rng.random() < 0.5 else None
            try:
                scene = parse_scene(d, source=f"{band}-{made}")
            except SceneError:
                continue
            made += 1
            yield band, scene


def render_frames(n: int, seed: int, cache: Path | None) -> list[dict]:
    """Rendered frames as dicts (rgb, depth, mask, boxes, truth ray, band), cached as .npz."""
    if cache is not None and (cache / f"frames_{n}_{seed}.npz").exists():
        data = np.load(cache / f"frames_{n}_{seed}.npz", allow_pickle=True)
        return list(data["frames"])
    from sim.simulation import Simulation

    frames = []
    for band, scene in _scenes(n, seed):
        with Simulation(scene) as sim:
            f = sim.render()
        t = f.truth
        if t.ray_camera is None or t.hand_box is None or t.human_box is None:
            continue
        frames.append({
            "rgb": f.frame.rgb, "depth": f.frame.depth, "mask": f.mask,
            "hand_box": t.hand_box, "human_box": t.human_box,
            "origin": t.ray_camera.origin, "dir": t.ray_camera.direction,
            "band": t.band or band, "scene_band": band, "gesture": t.gesture,
        })
    if cache is not None:
        cache.mkdir(parents=True, exist_ok=True)
        np.savez(cache / f"frames_{n}_{seed}.npz", frames=np.array(frames, dtype=object))
    return frames


def _stats(errors: list[float]) -> dict:
    e = np.array([x for x in errors], dtype=float)
    ok = e[np.isfinite(e)]
    n = e.size
    if n == 0:
        return {"n": 0}
    # A failure (no estimate) counts as 180 deg in the mean and as a miss for every threshold.
    filled = np.where(np.isfinite(e), e, 180.0)
    return {
        "n": int(n), "mean_deg": float(filled.mean()), "median_deg": float(np.median(filled)),
        "under_10": float((filled < 10).mean()), "under_20": float((filled < 20).mean()),
        "under_30": float((filled < 30).mean()), "failures": int(n - ok.size),
    }


def evaluate(frames: list[dict], methods=direction.METHODS) -> dict:
    K = Intrinsics.kinect_v1()
    errs: dict[str, dict[str, list[float]]] = {m: {} for m in methods}
    seg_ms, dir_ms, hand_frac = [], {m: [] for m in methods}, []
    for fr in frames:
        frame = RGBDFrame(fr["rgb"], fr["depth"], K)
        seg = segment.run(frame, fr["hand_box"])
        seg_ms.append(seg.ms)
        if seg.found:
            lab = fr["mask"][seg.pixels[:, 1], seg.pixels[:, 0]]
            hand_frac.append(float((lab == 5).mean()))
        centre = direction.human_center(frame, fr["human_box"])
        truth = np.asarray(fr["dir"], dtype=float)
        for m in methods:
            res = direction.run(seg, centre, direction.DirectionConfig(method=m))
            dir_ms[m].append(res.ms)
            err = math.nan
            if res.found and res.ray is not None:
                err = math.degrees(math.acos(float(np.clip(res.ray.direction @ truth, -1, 1))))
            errs[m].setdefault(fr["band"], []).append(err)
    out = {"n": len(frames), "methods": {}, "segment_ms_median": float(np.median(seg_ms)),
           "hand_fraction_mean": float(np.mean(hand_frac)) if hand_frac else math.nan}
    for m in methods:
        allv = [x for v in errs[m].values() for x in v]
        out["methods"][m] = {**_stats(allv), "direction_ms_median": float(np.median(dir_ms[m])),
                             "bands": {b: _stats(v) for b, v in sorted(errs[m].items())}}
    return out


def full_frame_timing(frames: list[dict], repeats: int = 5) -> float:
    K = Intrinsics.kinect_v1()
    fr = frames[0]
    segment.segment_grid(fr["depth"], fr["rgb"], K)
    ts = []
    for fr in frames[:repeats]:
        t0 = time.perf_counter()
        segment.segment_grid(fr["depth"], fr["rgb"], K)
        ts.append((time.perf_counter() - t0) * 1e3)
    return float(np.median(ts))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=90)
    ap.add_argument("--seed", type=int, default=2024)
    ap.add_argument("--cache", type=Path, default=None, help="folder to keep rendered frames in between runs")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    frames = render_frames(args.frames, args.seed, args.cache)
    render_s = time.perf_counter() - t0
    res = evaluate(frames)
    res["full_frame_segment_ms_median"] = full_frame_timing(frames)
    res["render_s"] = render_s
    if args.json:
        print(json.dumps(res, indent=2))
        return 0
    bands = {b: sum(f["band"] == b for f in frames) for b in ("close", "mid", "far", None)}
    print(f"{res['n']} frames (bands {bands}), rendered in {render_s:.1f} s")
    print(f"hand segment: median {res['segment_ms_median']:.2f} ms, mean share of points on the true hand "
          f"{res['hand_fraction_mean']:.3f}; full-frame segment_grid median {res['full_frame_segment_ms_median']:.1f} ms")
    hdr = f"{'method':<10} {'band':<6} {'n':>4} {'mean':>7} {'median':>7} {'<10':>6} {'<20':>6} {'<30':>6} {'fail':>5}"
    print(hdr)
    for m, r in res["methods"].items():
        rows = [("all", r)] + list(r["bands"].items())
        for b, s in rows:
            print(f"{m:<10} {str(b):<6} {s['n']:>4} {s['mean_deg']:>7.2f} {s['median_deg']:>7.2f} "
                  f"{s['under_10']:>6.1%} {s['under_20']:>6.1%} {s['under_30']:>6.1%} {s['failures']:>5}")
        print(f"{m:<10} direction median {r['direction_ms_median']:.2f} ms")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
