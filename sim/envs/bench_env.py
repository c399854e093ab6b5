"""``pointcog bench --only env``: env steps per second and resident memory over many resets.

``steps_per_s_<W>``: ``PointAndLearn-v0`` steps (one 0.5 s motion command: the kinematic
model at 30 Hz, then one Kinect frame: render, sensor model, ground truth) per second at
W x (3/4 W) observations, on the cores the bench is pinned to; median over ``runs`` runs
of ``steps`` steps each, after a warm-up. ``reset_rss_growth_mb``: resident memory after
``resets`` resets (each builds a new round scene and simulation) minus after the first 20.
"""

from __future__ import annotations

import resource
import statistics
import time
from typing import Any

#: A fixed motion cycle without answers (v level, omega level, answer).
CYCLE = ((4, 2, 0), (4, 3, 0), (3, 1, 0), (2, 4, 0), (4, 2, 0), (1, 2, 0))


def _rss_mb() -> float:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def steps_per_second(width: int, height: int, steps: int = 30, runs: int = 3, seed: int = 0) -> dict[str, Any]:
    from sim.envs.point_and_learn import PointAndLearnEnv

    env = PointAndLearnEnv(width=width, height=height, max_round_steps=10_000)
    try:
        env.reset(seed=seed)
        for a in CYCLE:
            env.step(a)
        rates, step_ms = [], []
        for r in range(runs):
            env.reset(seed=seed + 1 + r)
            t0 = time.perf_counter()
            for i in range(steps):
                t = time.perf_counter()
                env.step(CYCLE[i % len(CYCLE)])
                step_ms.append((time.perf_counter() - t) * 1e3)
            rates.append(steps / (time.perf_counter() - t0))
    finally:
        env.close()
    return {
        "steps_per_s": round(statistics.median(rates), 2),
        "runs": [round(x, 2) for x in rates],
        "step_ms_median": round(statistics.median(step_ms), 2),
    }


def reset_memory(resets: int = 1000, width: int = 64, height: int = 48) -> dict[str, Any]:
    from sim.envs.point_and_learn import PointAndLearnEnv

    env = PointAndLearnEnv(width=width, height=height)
    try:
        for s in range(20):
            env.reset(seed=s)
        rss0 = _rss_mb()
        ms = []
        for s in range(20, resets):
            t = time.perf_counter()
            env.reset(seed=s)
            ms.append((time.perf_counter() - t) * 1e3)
        rss1 = _rss_mb()
    finally:
        env.close()
    return {
        "resets": resets,
        "width": width,
        "height": height,
        "rss_after_20_mb": round(rss0, 1),
        "rss_after_all_mb": round(rss1, 1),
        "reset_rss_growth_mb": round(rss1 - rss0, 1),
        "reset_ms_median": round(statistics.median(ms), 2),
    }


def env_bench(resets: int = 1000) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for w, h in ((320, 240), (640, 480)):
        r = steps_per_second(w, h)
        out[f"steps_per_s_{w}"] = r["steps_per_s"]
        out[f"detail_{w}"] = r
    out["memory"] = reset_memory(resets)
    out["reset_rss_growth_mb"] = out["memory"]["reset_rss_growth_mb"]
    return out
