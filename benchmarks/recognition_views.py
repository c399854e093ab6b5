"""Object recognition from simulated Kinect views: descriptor x memory mode (thesis Tables 4.2-4.3).

For each learned class one instance (seed A) is rendered alone from N_s = 20 viewpoints
on a ring (radius 1.2-2.5 m, robot facing the object, camera pitched at its mid-height);
the object's points are the depth pixels under its (1-pixel eroded) instance mask,
back-projected and moved to the world frame (z up). Each class is learned from those
views; validation = recognising the learning views; recognition = new instances (other
seeds and scales 0.85-1.15) from new viewpoints; unknown rejection = instances of classes
never learned, which must come out "unrecognised".

    .venv/bin/python benchmarks/recognition_views.py [--cache /tmp/mem10/views] [--json]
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
import scipy.ndimage  # noqa: E402

from pointcog import descriptor  # noqa: E402

KNOWN = ("chair", "office_chair", "trash_can", "pipe", "demijohn", "bucket", "box", "ball", "stool", "traffic_cone")
UNKNOWN = ("lamp", "bottle", "tire")
N_S = 20
CAM_H = 0.5  # approximate Kinect height on the Turtlebot (m)


def _render_views(cls: str, seed: int, scale: float, n: int, view_seed: int) -> list[np.ndarray]:
    """World-frame object clouds of one instance seen from ``n`` ring viewpoints."""
    from sim.rng import stream
    from sim.scene.spec import parse_scene
    from sim.world.objects import build_object
    from sim.world.simulation import Simulation

    height = build_object(cls, stream(seed, "object", "o"), scale).height
    rng = np.random.default_rng(view_seed)
    phase = rng.uniform(0, 2 * np.pi)
    clouds = []
    for k in range(n):
        theta = (phase + 2 * np.pi * k / n + rng.uniform(-0.1, 0.1)) % (2 * np.pi)
        radius = float(rng.uniform(1.2, 2.5))
        pitch = math.degrees(math.atan2(CAM_H - 0.5 * height, radius))  # positive pitches down
        scene = parse_scene(
            {
                "seed": seed,
                "robot": {
                    "x": radius * math.cos(theta),
                    "y": radius * math.sin(theta),
                    "yaw_deg": math.degrees(theta) % 360.0 - 180.0,
                    "camera_pitch_deg": float(np.clip(pitch, -30, 30)),
                },
                "human": {"x": -4.0, "y": -4.0, "gesture": "relaxed"},
                "objects": [{"id": "o", "class": cls, "x": 0.0, "y": 0.0, "scale": scale}],
            }
        )
        with Simulation(scene) as sim:
            f = sim.render(k)
        iid = f.truth.object("o").instance_id
        mask = scipy.ndimage.binary_erosion(f.mask == iid) & (f.frame.depth > 0)
        pts = f.frame.intrinsics.backproject(f.frame.depth)[mask].astype(np.float64)
        T = f.truth.T_world_camera
        clouds.append((pts @ T[:3, :3].T + T[:3, 3]).astype(np.float32))
    return clouds


def _instances() -> list[tuple[str, str, int, float, int, int]]:
    """(role, class, scene seed, scale, n views, view seed) of every rendered instance."""
    out = []
    for ci, cls in enumerate(KNOWN):
        out.append(("train", cls, 1000 + ci, 1.0, N_S, 1))
        for j, sc in enumerate((0.9, 1.12)):
            out.append(("test", cls, 2000 + 10 * ci + j, sc, 10, 100 + j))
    for ci, cls in enumerate(UNKNOWN):
        for j, sc in enumerate((0.95, 1.08)):
            out.append(("unknown", cls, 3000 + 10 * ci + j, sc, 10, 200 + j))
    return out


def load_views(cache: Path) -> list[tuple[str, str, list[np.ndarray]]]:
    cache.mkdir(parents=True, exist_ok=True)
    out = []
    for role, cls, seed, scale, n, vseed in _instances():
        f = cache / f"{role}_{cls}_{seed}_{scale:.2f}_{n}_{vseed}.npz"
        if f.exists():
            with np.load(f, allow_pickle=False) as z:
                clouds = [z[f"v{k}"] for k in range(n)]
        else:
            t0 = time.perf_counter()
            clouds = _render_views(cls, seed, scale, n, vseed)
            np.savez(f, **{f"v{k}": c for k, c in enumerate(clouds)})
            print(
                f"rendered {f.name}: {n} views, {np.median([len(c) for c in clouds]):.0f} points median, {time.perf_counter() - t0:.1f} s",
                file=sys.stderr,
            )
        out.append((role, cls, clouds))
    return out


def evaluate(views, method: str, mode: str, mem_kw: dict | None = None) -> dict:
    """Learn the train instances, then score validation, recognition and unknown rejection."""
    from pointcog.memory import MemoryConfig, ObjectsMemory

    dcfg = descriptor.DescriptorConfig(method=method)
    up = np.array([0.0, 0.0, 1.0])
    desc_ms: list[float] = []

    def describe(clouds):
        vs = []
        for c in clouds:
            d = descriptor.run(c, dcfg, up=up)
            desc_ms.append(d.ms)
            if d.found:
                vs.append(d.vector)
        return np.array(vs)

    mem = ObjectsMemory(MemoryConfig(mode=mode, **(mem_kw or {})))
    ids: dict[str, int] = {}
    learn_ms = []
    data = [(role, cls, describe(clouds)) for role, cls, clouds in views]
    for role, cls, X in data:
        if role == "train":
            t0 = time.perf_counter()
            ids[cls] = mem.learn(X, name=cls)
            learn_ms.append((time.perf_counter() - t0) * 1e3)
    per_class: dict[str, dict[str, list[int]]] = {}
    rec_ms = []
    for role, cls, X in data:
        for x in X:
            r = mem.recognize(x)
            rec_ms.append(r.ms)
            ok = (not r.found) if role == "unknown" else (r.found and r.class_id == ids[cls])
            per_class.setdefault(cls, {}).setdefault(role, []).append(int(ok))

    def acc(role: str) -> float:
        v = [o for d in per_class.values() for o in d.get(role, [])]
        return float(np.mean(v)) if v else float("nan")

    return {
        "validation_acc": acc("train"),
        "recognition_acc": acc("test"),
        "unknown_rejection": acc("unknown"),
        "per_class": {c: {k: round(float(np.mean(v)), 3) for k, v in d.items()} for c, d in per_class.items()},
        "descriptor_ms_median": float(np.median(desc_ms)),
        "recognize_ms_median": float(np.median(rec_ms)),
        "learn_ms_max": float(np.max(learn_ms)),
        "leaves": len(mem.tree["leaves"]),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--cache", type=Path, default=Path("/tmp/mem10/views"))
    ap.add_argument("--render-only", action="store_true")
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--per-class", action="store_true")
    args = ap.parse_args()
    views = load_views(args.cache)
    if args.render_only:
        return
    results: dict = {"modes": {}, "memories": {}}
    for mem_name, mem_kw in (("thesis", {}), ("ours", {"decision": "knn", "novelty_factor": 3.0})):
        for mode in ("one-leaf", "sub-class"):
            for method in descriptor.DESCRIPTORS:
                res = evaluate(views, method, mode, mem_kw)
                results["memories"].setdefault(mem_name, {}).setdefault(mode, {})[method] = res
                if mem_name == "thesis":
                    results["modes"].setdefault(mode, {})[method] = res
                print(
                    f"{mem_name:6s} {mode:9s} {method:6s}  validation {res['validation_acc']:.3f}  "
                    f"recognition {res['recognition_acc']:.3f}  "
                    f"unknown rejection {res['unknown_rejection']:.3f}  | descriptor {res['descriptor_ms_median']:.2f} ms  "
                    f"recognise {res['recognize_ms_median']:.2f} ms  learn max {res['learn_ms_max']:.0f} ms  "
                    f"leaves {res['leaves']}"
                )
                if args.per_class:
                    for cls, d in res["per_class"].items():
                        print(f"      {cls:13s} " + "  ".join(f"{k} {v:.2f}" for k, v in d.items()))
    if args.json:
        print(json.dumps(results, indent=1))


if __name__ == "__main__":
    main()
