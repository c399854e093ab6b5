"""Segmentation timing: the hand segment per band and the full-frame segment_grid as objects.py calls it.

Frames are rendered from the shipped scenes (close / mid / far / cluttered / demo). Per frame it
reports medians (ms) of: ``segment.run`` on the true hand box; ``objects.run`` (floor removal +
segmentation of the non-floor pixels); and the summed ``segment_grid`` calls inside it. With
``--baseline REV`` the pointcog/segment.py of that git revision is timed alongside (same run, same
frames) and its labels are checked to be identical. Time it on one core:

    taskset -c 0 .venv/bin/python benchmarks/segment_bench.py [--baseline 08c304d] [--repeat 9]
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

import numpy as np  # noqa: E402

from benchmarks.revision import module_at  # noqa: E402
from pointcog import objects, segment  # noqa: E402

SCENES = ("close", "mid", "far", "cluttered", "demo")


def _render(name: str):
    from sim.scene.spec import load_scene
    from sim.world.simulation import Simulation

    with Simulation(load_scene(str(REPO / "scenes" / f"{name}.yaml"))) as s:
        return s.render()


def _median_ms(fn, repeat: int):
    ts, out = [], None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        ts.append((time.perf_counter() - t0) * 1e3)
    return float(np.median(ts)), out


def _objects_timed(frame, exclude, grid_fn, repeat: int):
    """objects.run with segment_grid swapped for grid_fn; (median total ms, median summed segment_grid ms, result)."""
    spent = [0.0]

    def timed(*a, **k):
        t0 = time.perf_counter()
        r = grid_fn(*a, **k)
        spent[0] += (time.perf_counter() - t0) * 1e3
        return r

    saved = objects.segment_grid
    objects.segment_grid = timed
    try:
        tot, grid, res = [], [], None
        for _ in range(repeat):
            spent[0] = 0.0
            t0 = time.perf_counter()
            res = objects.run(frame, exclude=exclude)
            tot.append((time.perf_counter() - t0) * 1e3)
            grid.append(spent[0])
    finally:
        objects.segment_grid = saved
    return float(np.median(tot)), float(np.median(grid)), res


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--baseline", default=None, help="git revision whose segment.py is timed alongside")
    ap.add_argument("--repeat", type=int, default=9)
    ap.add_argument("--scenes", nargs="*", default=list(SCENES))
    args = ap.parse_args()
    base = module_at(args.baseline, "pointcog/segment.py") if args.baseline else None
    impls = [("new", segment)] + ([(f"base {args.baseline}", base)] if base else [])
    print(f"{'scene':10s} {'band':5s} {'box px':>7s} | " + " | ".join(f"{n:>14s}: hand  objects  grid" for n, _ in impls) + " | same")
    for name in args.scenes:
        f = _render(name)
        fr, t = f.frame, f.truth
        hb = t.hand_box
        exclude = tuple(b for b in (t.human_box, hb) if b is not None)
        cells, labs = [], []
        for _, mod in impls:
            hand_ms, hs = _median_ms(lambda mod=mod, fr=fr, hb=hb: mod.run(fr, hb), args.repeat) if hb is not None else (float("nan"), None)
            obj_ms, grid_ms, ob = _objects_timed(fr, exclude, mod.segment_grid, args.repeat)
            cells.append(f"{'':14s}  {hand_ms:5.1f}  {obj_ms:7.1f}  {grid_ms:4.1f}")
            labs.append((None if hs is None else hs.labels, ob.labels))
        same = all(
            (a[0] is None and b[0] is None or np.array_equal(a[0], b[0])) and np.array_equal(a[1], b[1]) for a, b in zip(labs, labs[1:])
        )
        box = "" if hb is None else f"{(hb[2] - hb[0]) * (hb[3] - hb[1]):.0f}"
        print(f"{name:10s} {str(t.band):5s} {box:>7s} | " + " | ".join(cells) + f" | {same if base else '-'}")


if __name__ == "__main__":
    main()
