"""Pointing-direction benchmark: every pointcog.direction method against the simulator's truth.

Evaluation set: per distance band, scenes drawn with
``sim.scene.sampler.sample_scene(seed, index, SamplerConfig.thesis_mix(pointing_ratio=1.0), band=band)``
(kinect sensor profile, random person, wrist deviation, lighting, room) until the band holds
its count: 14:56:26 close:mid:far by default, the thesis data set's 41:169:77 (287 frames)
with ``--full``. Each scene is rendered once by sim.world.simulation.Simulation and cached
(frame + truth) as ``<cache>/<seed>_<band>_<index>.npz`` so that re-running the methods is
fast. The hand is segmented inside the TRUE hand box (truth.hand_box), the human centre
comes from the TRUE human box; the error is the angle between each method's direction and
truth.ray_camera (index-finger axis). A frame without an estimate is a failure: 180 deg in
the mean, a miss for every threshold.

    .venv/bin/python benchmarks/direction_eval.py [--full] [--json] [--cache /tmp/dir9/cache]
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

FULL = {"close": 41, "mid": 169, "far": 77}
QUICK = {"close": 14, "mid": 56, "far": 26}
BAND_INDEX = {"close": 0, "mid": 1_000_000, "far": 2_000_000}  # disjoint scene indices per band


def _render_one(seed: int, band: str, index: int, cache: Path | None) -> dict | None:
    path = None if cache is None else cache / f"{seed}_{band}_{index}.npz"
    if path is not None and path.exists():
        d = np.load(path, allow_pickle=False)
        if not bool(d["ok"]):
            return None
        return {k: d[k] for k in d.files}
    from sim.scene.sampler import SamplerConfig, sample_scene
    from sim.world.simulation import Simulation

    try:
        scene = sample_scene(seed, index, SamplerConfig.thesis_mix(pointing_ratio=1.0), band=band)
    except RuntimeError:
        scene = None
    rec = None
    if scene is not None:
        with Simulation(scene) as sim:
            f = sim.render()
        t = f.truth
        if t.ray_camera is not None and t.hand_box is not None and t.human_box is not None:
            rec = {
                "ok": np.bool_(True),
                "rgb": f.frame.rgb,
                "depth": f.frame.depth,
                "mask": f.mask.astype(np.uint16),
                "hand_box": np.asarray(t.hand_box, float),
                "human_box": np.asarray(t.human_box, float),
                "origin": np.asarray(t.ray_camera.origin, float),
                "dir": np.asarray(t.ray_camera.direction, float),
                "band": np.str_(t.band or band),
                "gesture": np.str_(t.gesture or ""),
                "index": np.int64(index),
                "hand_distance": np.float64(t.hand_distance if t.hand_distance is not None else np.nan),
            }
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        np.savez_compressed(path, **(rec if rec is not None else {"ok": np.bool_(False)}))
    return rec


def build_set(counts: dict[str, int], seed: int, cache: Path | None, max_tries: int = 4) -> list[dict]:
    """Frames per band until each band has its count (scenes that render without a pointing ray are skipped)."""
    frames = []
    for band, count in counts.items():
        got = i = 0
        while got < count and i < count * max_tries:
            rec = _render_one(seed, band, BAND_INDEX[band] + i, cache)
            i += 1
            if rec is not None and str(rec["band"]) == band:
                frames.append(rec)
                got += 1
    return frames


def _stats(errors: list[float]) -> dict:
    e = np.asarray(errors, dtype=float)
    n = e.size
    if n == 0:
        return {
            "n": 0,
            "mean_deg": math.nan,
            "median_deg": math.nan,
            "under_10": math.nan,
            "under_20": math.nan,
            "under_30": math.nan,
            "failures": 0,
        }
    filled = np.where(np.isfinite(e), e, 180.0)
    return {
        "n": int(n),
        "mean_deg": float(filled.mean()),
        "median_deg": float(np.median(filled)),
        "under_10": float((filled < 10).mean()),
        "under_20": float((filled < 20).mean()),
        "under_30": float((filled < 30).mean()),
        "failures": int((~np.isfinite(e)).sum()),
    }


def evaluate(frames: list[dict], methods=direction.METHODS, seg_config: segment.SegmentConfig = segment.THESIS) -> dict:
    K = Intrinsics.kinect_v1()
    errs: dict[str, dict[str, list[float]]] = {m: {} for m in methods}
    seg_ms: dict[str, list[float]] = {}
    dir_ms: dict[str, dict[str, list[float]]] = {m: {} for m in methods}
    hand_frac = []
    per_frame = []
    for fr in frames:
        band = str(fr["band"])
        frame = RGBDFrame(fr["rgb"], fr["depth"], K)
        seg = segment.run(frame, tuple(fr["hand_box"]), seg_config)
        seg_ms.setdefault(band, []).append(seg.ms)
        frac = math.nan
        if seg.found:
            lab = fr["mask"][seg.pixels[:, 1], seg.pixels[:, 0]]
            frac = float((lab == 5).mean())
        hand_frac.append(frac)
        centre = direction.human_center(frame, tuple(fr["human_box"]))
        truth = np.asarray(fr["dir"], dtype=float)
        row = {"band": band, "index": int(fr["index"]), "hand_share": frac}
        for m in methods:
            res = direction.run(seg, centre, direction.DirectionConfig(method=m))
            dir_ms[m].setdefault(band, []).append(res.ms)
            err = math.nan
            if res.found and res.ray is not None:
                err = math.degrees(math.acos(float(np.clip(res.ray.direction @ truth, -1, 1))))
            errs[m].setdefault(band, []).append(err)
            row[m] = err
        per_frame.append(row)
    hf = np.asarray(hand_frac, float)
    out = {
        "n": len(frames),
        "methods": {},
        "segment_ms_median": float(np.median([x for v in seg_ms.values() for x in v])) if frames else math.nan,
        "segment_ms_by_band": {b: float(np.median(v)) for b, v in seg_ms.items()},
        "hand_share_mean": float(np.nanmean(hf)) if np.isfinite(hf).any() else math.nan,
        "hand_share_below_half": int((np.nan_to_num(hf, nan=0.0) < 0.5).sum()),
        "frames": per_frame,
    }
    for m in methods:
        allv = [x for v in errs[m].values() for x in v]
        out["methods"][m] = {
            **_stats(allv),
            "direction_ms_median": float(np.median([x for v in dir_ms[m].values() for x in v])),
            "direction_ms_by_band": {b: float(np.median(v)) for b, v in dir_ms[m].items()},
            "bands": {b: _stats(errs[m][b]) for b in ("close", "mid", "far") if b in errs[m]},
        }
    return out


def full_frame_timing(frames: list[dict], repeats: int = 7) -> float:
    K = Intrinsics.kinect_v1()
    if not frames:
        return math.nan
    segment.segment_grid(frames[0]["depth"], frames[0]["rgb"], K)
    ts = []
    for i in range(repeats):
        fr = frames[i % len(frames)]
        t0 = time.perf_counter()
        segment.segment_grid(fr["depth"], fr["rgb"], K)
        ts.append((time.perf_counter() - t0) * 1e3)
    return float(np.median(ts))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--full", action="store_true", help="the thesis mix 41:169:77 (287 frames) instead of 14:56:26")
    ap.add_argument("--seed", type=int, default=2024)
    ap.add_argument("--cache", type=Path, default=Path("/tmp/dir9/cache"), help="folder for rendered frames")
    ap.add_argument("--no-cache", action="store_true")
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--frames-out", type=Path, default=None, help="write per-frame errors (JSON) here")
    args = ap.parse_args(argv)
    counts = FULL if args.full else QUICK
    t0 = time.perf_counter()
    frames = build_set(counts, args.seed, None if args.no_cache else args.cache)
    build_s = time.perf_counter() - t0
    res = evaluate(frames)
    res["full_frame_segment_ms_median"] = full_frame_timing(frames)
    res["build_s"] = build_s
    per_frame = res.pop("frames")
    if args.frames_out is not None:
        args.frames_out.write_text(json.dumps(per_frame, indent=1))
    if args.json:
        print(json.dumps(res, indent=2))
        return 0
    bands = {b: sum(str(f["band"]) == b for f in frames) for b in counts}
    print(f"{res['n']} frames (bands {bands}, seed {args.seed}), built in {build_s:.1f} s")
    print(
        f"hand segment: median {res['segment_ms_median']:.2f} ms "
        f"({', '.join(f'{b} {v:.2f}' for b, v in res['segment_ms_by_band'].items())}); "
        f"mean share of segment points on the true hand {res['hand_share_mean']:.3f}, "
        f"{res['hand_share_below_half']} frames below 0.5; "
        f"full-frame segment_grid median {res['full_frame_segment_ms_median']:.1f} ms"
    )
    print(f"{'method':<10} {'band':<6} {'n':>4} {'mean':>7} {'median':>7} {'<10':>6} {'<20':>6} {'<30':>6} {'fail':>5}")
    for m, r in res["methods"].items():
        for b, s in [("all", r)] + list(r["bands"].items()):
            print(
                f"{m:<10} {b:<6} {s['n']:>4} {s['mean_deg']:>7.2f} {s['median_deg']:>7.2f} "
                f"{s['under_10']:>6.1%} {s['under_20']:>6.1%} {s['under_30']:>6.1%} {s['failures']:>5}"
            )
        print(
            f"{m:<10} direction median {r['direction_ms_median']:.2f} ms "
            f"({', '.join(f'{b} {v:.2f}' for b, v in r['direction_ms_by_band'].items())})"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
