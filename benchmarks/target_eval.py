"""Target-selection benchmark: pointcog.objects + pointcog.target on rendered pointing frames.

Frames: the shipped scenes (demo, close, mid, far, cluttered) plus --frames pointing scenes
drawn by sim.scene.sampler.sample_scene (seeded, all three bands, 1-8 objects, random people,
light and rooms). Per frame: pointcog.objects.run with the TRUE human and hand boxes, then
pointcog.target.run with the TRUE ray (truth.ray_camera; --ray estimated: the hand segment
and pointing direction of pointcog.segment / pointcog.direction from the true hand and human
boxes) for each method. A selection is correct when more than half of the chosen candidate's
pixels carry the true target's instance id in the instance mask. Frames whose target shows
fewer than --min-visible pixels are not scored (they are counted). Timings: wall time of
objects.run and target.run per frame (numpy / OpenCV / Open3D limited to one thread; pin the
process to one core with taskset for the "one core" figure).

    taskset -c 0 .venv/bin/python benchmarks/target_eval.py --frames 60 [--seed 0] [--json]
"""

from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")
os.environ.setdefault("PYOPENGL_PLATFORM", "egl")

import argparse  # noqa: E402
import json  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

import numpy as np  # noqa: E402

from pointcog import objects, target  # noqa: E402

SHIPPED = ("demo", "close", "mid", "far", "cluttered")


def scenes(n: int, seed: int):
    """(name, Scene) pairs: the shipped scenes, then n sampled pointing scenes."""
    from sim.scene.spec import load_scene

    for name in SHIPPED:
        yield name, load_scene(REPO / "scenes" / f"{name}.yaml")
    try:
        from sim.scene.sampler import SamplerConfig, sample_scene

        cfg = SamplerConfig(pointing_ratio=1.0)
        sample_scene(seed, 0, cfg)
    except Exception as e:  # the sampler is missing or broken: perturb the shipped scenes instead
        print(f"  sim.scene.sampler unavailable ({type(e).__name__}: {e}); perturbing shipped scenes", file=sys.stderr)
        yield from perturbed(n, seed)
        return
    for i in range(n):
        try:
            yield f"sampled-{seed}-{i}", sample_scene(seed, i, cfg)
        except RuntimeError as e:  # no valid layout for this index: skip it, say so
            print(f"  skip sampled {i}: {e}", file=sys.stderr)


def perturbed(n: int, seed: int):
    """n copies of the shipped scenes with a new seed, person moved, target and hand redrawn."""
    from sim.scene.spec import SceneError, load_scene, parse_scene

    rng = np.random.default_rng(seed)
    bases = [load_scene(REPO / "scenes" / f"{name}.yaml").to_dict() for name in SHIPPED if name != "close"]
    made = tries = 0
    while made < n and tries < 20 * n:
        tries += 1
        d = json.loads(json.dumps(bases[tries % len(bases)]))
        d["seed"] = int(rng.integers(1, 2**31 - 1))
        h = d["human"]
        h["x"] = float(h["x"] + rng.uniform(-0.3, 0.3))
        h["y"] = float(h["y"] + rng.uniform(-0.4, 0.4))
        h["target"] = str(rng.choice([o["id"] for o in d["objects"]]))
        h["hand"] = str(rng.choice(["left", "right"]))
        h["wrist_deviation_deg"] = [float(rng.uniform(-15, 15)), float(rng.uniform(-15, 15))]
        h.pop("yaw_deg", None)
        try:
            scene = parse_scene(d, source=f"perturbed-{made}")
        except SceneError:
            continue
        made += 1
        yield f"perturbed-{seed}-{made}", scene


def owner(mask: np.ndarray, cand: objects.ObjectCandidate) -> tuple[int, float]:
    """Majority instance id of a candidate's pixels and its share."""
    ids, counts = np.unique(mask[cand.pixels[:, 1], cand.pixels[:, 0]], return_counts=True)
    k = int(np.argmax(counts))
    return int(ids[k]), float(counts[k] / counts.sum())


def estimated_ray(frame, truth):
    """(ray, p1, p2) from pointcog.segment + pointcog.direction on the true boxes, or None."""
    from pointcog import direction, segment

    seg = segment.run(frame, truth.hand_box)
    if not seg.found:
        return None
    d = direction.run(seg, direction.human_center(frame, truth.human_box))
    return (d.ray, d.p1, d.p2) if d.found and d.ray is not None else None


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=60, help="sampled scenes (besides the 5 shipped ones)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--min-visible", type=int, default=100, help="target pixels needed for a frame to be scored")
    ap.add_argument("--ray", choices=("truth", "estimated"), default="truth")
    ap.add_argument("--floor", choices=objects.FLOOR_METHODS, default="ransac")
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--verbose", action="store_true", help="one line per frame")
    args = ap.parse_args(argv)

    from sim.world.simulation import Simulation

    ocfg = objects.ObjectsConfig(floor_method=args.floor)
    wins = {m: 0 for m in target.METHODS}
    n = skipped = no_ray = 0
    obj_ms: list[float] = []
    tgt_ms: list[float] = []
    failures: list[dict] = []
    t_start = time.perf_counter()
    for name, scene in scenes(args.frames, args.seed):
        with Simulation(scene) as sim:
            f = sim.render()
        t = f.truth
        if t.ray_camera is None or t.target_id is None:
            continue
        tid = t.object(t.target_id).instance_id
        if int((f.mask == tid).sum()) < args.min_visible:
            skipped += 1
            continue
        exclude = tuple(b for b in (t.human_box, t.hand_box) if b is not None)
        res = objects.run(f.frame, ocfg, exclude)
        obj_ms.append(res.ms)
        if args.ray == "truth":
            ray, p1, p2 = t.ray_camera, None, None
        else:
            est = estimated_ray(f.frame, t)
            if est is None:
                no_ray += 1
                ray = None
            else:
                ray, p1, p2 = est
        n += 1
        owners = [owner(f.mask, c) for c in res.candidates]
        line = []
        for m in target.METHODS:
            ok = False
            if ray is not None:
                sel = target.run(ray, res.candidates, p1, p2, target.TargetConfig(method=m))
                if m == "thesis":
                    tgt_ms.append(sel.ms)
                if sel.found:
                    oid, share = owners[sel.index]
                    ok = oid == tid and share > 0.5
                    line.append(f"{m}={'ok' if ok else 'WRONG(' + str(oid) + ')'}")
                else:
                    line.append(f"{m}=none")
            wins[m] += ok
            if m == "thesis" and not ok:
                failures.append(
                    {
                        "frame": name,
                        "target": tid,
                        "candidates": len(res.candidates),
                        "reason": res.reason or (sel.reason if ray is not None else "no ray"),
                    }
                )
        if args.verbose:
            print(f"{name:>14} tgt={tid} cands={len(res.candidates):2d} obj={res.ms:5.1f}ms {' '.join(line)}")
    out = {
        "ray": args.ray,
        "n_frames": n,
        "skipped_target_hidden": skipped,
        "no_estimated_ray": no_ray,
        "methods": {m: {"success": wins[m] / max(1, n), "n": n} for m in target.METHODS},
        "ms": {
            "objects_median": float(np.median(obj_ms)) if obj_ms else None,
            "objects_p90": float(np.percentile(obj_ms, 90)) if obj_ms else None,
            "target_median": float(np.median(tgt_ms)) if tgt_ms else None,
        },
        "floor_method": args.floor,
        "failures": failures,
        "wall_s": time.perf_counter() - t_start,
    }
    if args.json:
        print(json.dumps(out, indent=2))
    else:
        print(f"ray={args.ray} frames={n} (target hidden, not scored: {skipped}; no estimated ray: {no_ray})")
        for m in target.METHODS:
            print(f"  {m:>9}: success {100 * out['methods'][m]['success']:5.1f}%")
        ms = out["ms"]
        if obj_ms:
            print(
                f"  objects.run median {ms['objects_median']:.1f} ms (p90 {ms['objects_p90']:.1f}), "
                f"target.run median {ms['target_median'] or 0:.2f} ms per frame"
            )
        for fl in failures:
            print(f"  thesis failure: {fl}")
    return out


if __name__ == "__main__":
    main()
