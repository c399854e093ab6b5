"""``pointcog run --record FILE.rrd``: the episodes for the Rerun viewer (rerun-sdk, optional extra).

Per episode ``k`` under ``world/ep{k:03d}/`` (z up): the first frame's camera (pinhole + pose from odometry)
with its RGB and depth images, the point cloud in the world (odometry) frame, the estimated
ray (red) and the true ray (green), the floor-object candidates and the chosen one, the
robot's path (ground truth and odometry) and, while learning, every orbit view's RGB-D and
cloud on the ``frame`` timeline. Open it with ``rerun FILE.rrd``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from pointcog.pipeline import Perception
from sim.simulation import SimFrame

INSTALL = "pip install 'pointcog[rerun]'"


def _import_rerun() -> Any:
    from sim.episode import RunError

    try:
        import rerun as rr
    except ImportError as exc:
        raise RunError(f"--record needs the Rerun SDK (rerun-sdk), which is not installed: {INSTALL}") from exc
    return rr


class RerunRecorder:
    """Writes one .rrd file (RecordingStream.save), flushed by :meth:`close`."""

    def __init__(self, path: str | Path, stride: int = 4) -> None:
        self.rr = rr = _import_rerun()
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.stride = stride  # point-cloud subsampling (pixels)
        self.rec = rr.RecordingStream("pointcog")
        self.rec.save(str(self.path))
        self.frame = 0
        self.rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)

    def _time(self) -> None:
        rec = self.rec
        if hasattr(rec, "set_time"):  # rerun >= 0.23
            rec.set_time("frame", sequence=self.frame)
        else:
            rec.set_time_sequence("frame", self.frame)
        self.frame += 1

    def _camera(self, base: str, sf: SimFrame) -> None:
        rr, rec, f = self.rr, self.rec, sf.frame
        T = f.T_world_camera if f.T_world_camera is not None else np.eye(4)
        h, w = f.depth.shape
        rec.log(f"{base}/camera", rr.Transform3D(translation=T[:3, 3], mat3x3=T[:3, :3]))
        rec.log(f"{base}/camera", rr.Pinhole(image_from_camera=f.K, width=w, height=h))
        img = rr.Image(f.rgb)
        if hasattr(img, "compress"):  # JPEG: a tenth of the raw bytes
            img = img.compress(jpeg_quality=90)
        rec.log(f"{base}/camera/rgb", img)
        rec.log(f"{base}/camera/depth", rr.DepthImage(np.round(f.depth * 1000.0).astype(np.uint16), meter=1000.0))
        s = self.stride
        pts = f.intrinsics.backproject(f.depth)[::s, ::s].reshape(-1, 3)
        col = f.rgb[::s, ::s].reshape(-1, 3)
        ok = pts[:, 2] > 0
        world = pts[ok] @ T[:3, :3].T + T[:3, 3]
        rec.log(f"{base}/cloud", rr.Points3D(world, colors=col[ok], radii=0.005))

    def episode(self, index: int, sf: SimFrame, per: Perception, record: dict[str, Any]) -> None:
        """The first frame and what the robot made of it."""
        rr, rec = self.rr, self.rec
        base = f"world/ep{index:03d}"
        self._time()
        self._camera(base, sf)
        T = sf.frame.T_world_camera if sf.frame.T_world_camera is not None else np.eye(4)
        rays = []
        for ray, col in ((record["truth"]["ray_world"], (40, 200, 60)),
                         ((record["stages"].get("direction") or {}).get("ray_world"), (230, 40, 40))):
            if ray:
                o, d = np.asarray(ray["origin"]), np.asarray(ray["direction"])
                rays.append((np.stack([o, o + 4.0 * d]), col))
        if rays:
            rec.log(f"{base}/rays", rr.LineStrips3D([r for r, _ in rays], colors=[c for _, c in rays],
                                                     labels=["true ray", "estimated ray"][: len(rays)] if len(rays) == 2 else None))
        if per.objects is not None and per.objects.candidates:
            for i, c in enumerate(per.objects.candidates):
                chosen = per.target is not None and per.target.index == i
                w = c.points @ T[:3, :3].T + T[:3, 3]
                rec.log(f"{base}/candidates/{i}", rr.Points3D(w, colors=(255, 150, 0) if chosen else (0, 200, 230), radii=0.008))
        d = record["decision"]
        rec.log(f"{base}/answer", rr.TextLog(f"episode {index}: {d['answer']} {d['class'] or ''} "
                                             f"(truth {record['truth']['target_class']})"))

    def view(self, index: int, sf: SimFrame) -> None:
        """One orbit view (learning mode)."""
        self._time()
        self._camera(f"world/ep{index:03d}/orbit", sf)

    def robot_path(self, index: int, truth: list, odometry: list) -> None:
        rr, rec = self.rr, self.rec
        strips, cols = [], []
        for p, col in ((truth, (30, 95, 190)), (odometry, (160, 64, 192))):
            if len(p) > 1:
                a = np.asarray(p, float)
                strips.append(np.c_[a[:, :2], np.full(len(a), 0.01)])
                cols.append(col)
        if strips:
            rec.log(f"world/ep{index:03d}/robot_path", rr.LineStrips3D(strips, colors=cols), static=True)

    def close(self) -> None:
        if self.rec is not None:
            self.rec.flush() if hasattr(self.rec, "flush") else None
            self.rec = None
