"""JSON records of what the pipeline made of one frame, shared by ``pointcog run`` and ``pointcog perceive``.

Both write every stage's result with :func:`perception_record`, so a frame perceived in a simulated run
and the same frame read back from a ROS 2 bag give records that compare field by field. Values are
plain, rounded JSON (no timings). Nothing here imports ``sim``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from pointcog.pipeline import Perception
from pointcog.types import Ray


def jsonable(x: Any, nd: int = 4) -> Any:
    """Plain, rounded JSON values from numpy arrays, tuples and floats (NaN and inf become None)."""
    if x is None or isinstance(x, (bool, str, int)):
        return x
    if isinstance(x, (float, np.floating)):
        v = float(x)
        return round(v, nd) if math.isfinite(v) else None
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, np.bool_):
        return bool(x)
    if isinstance(x, dict):
        return {str(k): jsonable(v, nd) for k, v in x.items()}
    return [jsonable(v, nd) for v in (x.tolist() if isinstance(x, np.ndarray) else x)]


def ray_record(ray: Ray | None) -> dict[str, Any] | None:
    return None if ray is None else {"origin": jsonable(ray.origin), "direction": jsonable(ray.direction)}


def _world(points: np.ndarray, T: np.ndarray | None) -> np.ndarray:
    p = np.asarray(points, np.float64)
    return p if T is None else p @ T[:3, :3].T + T[:3, 3]


def perception_record(per: Perception, T_world_camera: np.ndarray | None) -> dict[str, Any]:
    """Every perception stage's result (boxes, segment, direction, objects, target), without timings;
    world coordinates through ``T_world_camera`` (the odometry pose) where it is given."""
    T = T_world_camera
    out: dict[str, Any] = {"boxes": {"hand": jsonable(per.hand_box, 2), "human": jsonable(per.human_box, 2)}}
    if per.segment is not None:
        out["segment"] = {
            "found": per.segment.found,
            "reason": per.segment.reason,
            "n_points": len(per.segment.points),
            "n_segments": per.segment.n_segments,
        }
    if per.direction is not None:
        d = per.direction
        out["direction"] = {
            "found": d.found,
            "reason": d.reason,
            "method": d.method,
            "ray_camera": ray_record(d.ray),
            "ray_world": ray_record(d.ray.transformed(T)) if d.ray is not None and T is not None else None,
        }
    if per.objects is not None:
        cands = []
        for i, c in enumerate(per.objects.candidates):
            w = _world(c.points, T)
            u, v = c.pixels[:, 0], c.pixels[:, 1]
            cands.append(
                {
                    "index": i,
                    "n_points": int(c.n_points),
                    "centroid_world": jsonable(w.mean(axis=0), 3),
                    "height": jsonable(float(w[:, 2].max()), 3),
                    "box_2d": jsonable([u.min(), v.min(), u.max(), v.max()], 1) if len(u) else None,
                }
            )
        out["objects"] = {
            "found": per.objects.found,
            "reason": per.objects.reason,
            "floor_source": per.objects.floor_source,
            "candidates": cands,
        }
    if per.target is not None:
        t = per.target
        out["target"] = {
            "found": t.found,
            "reason": t.reason,
            "method": t.method,
            "index": t.index,
            "cone": t.cone,
            "scores": jsonable(t.scores),
            "min_angle_deg": jsonable(t.min_angle_deg, 2),
        }
    out["stopped_at"], out["reason"] = per.stopped_at, per.reason
    return out
