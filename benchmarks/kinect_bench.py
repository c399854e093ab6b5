"""Time the Kinect v1 sensor model per 640x480 frame, one core (prints, asserts nothing).

Run: .venv/bin/python benchmarks/kinect_bench.py
"""

from __future__ import annotations

import os
import time

import cv2
import numpy as np

from pointcog.types import Intrinsics
from sim.rng import stream
from sim.sensor.kinect import PROFILES, apply_color_model, apply_depth_model


def scene(intr: Intrinsics) -> tuple[np.ndarray, np.ndarray]:
    """A tilted floor, a back wall and a box with holes: edges, shadows and slopes."""
    h, w = intr.height, intr.width
    v, u = np.mgrid[0:h, 0:w].astype(np.float32)
    ray_y = (v - intr.cy) / intr.fy
    depth = np.full((h, w), 3.5, np.float32)
    floor = ray_y > 0.05
    depth[floor] = np.minimum(0.6 / ray_y[floor], 3.5)  # camera 0.6 m above a floor
    depth[150:330, 250:400] = 1.2
    depth[:40, :80] = 0.0
    rng = np.random.default_rng(0)
    rgb = rng.integers(0, 256, (h, w, 3), dtype=np.uint8)
    return depth, rgb


def median_ms(fn, n: int = 30) -> float:
    times = []
    for _ in range(n):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times) * 1e3)


def main() -> None:
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    cv2.setNumThreads(1)
    intr = Intrinsics.kinect_v1()
    depth, rgb = scene(intr)
    for name, profile in PROFILES.items():
        rng = stream(0, "bench", name)
        apply_depth_model(depth, intr, profile, rng)  # warm caches
        d = median_ms(lambda profile=profile, rng=rng: apply_depth_model(depth, intr, profile, rng))
        c = median_ms(lambda profile=profile, rng=rng: apply_color_model(rgb, profile, rng))
        both = median_ms(
            lambda profile=profile, rng=rng: (apply_depth_model(depth, intr, profile, rng), apply_color_model(rgb, profile, rng))
        )
        print(f"{name:12s} depth {d:6.2f} ms  colour {c:6.2f} ms  depth+colour {both:6.2f} ms  (median of 30, 640x480, 1 core)")


if __name__ == "__main__":
    main()
