"""``pointcog run --record FILE.rrd``: the episodes for the Rerun viewer (rerun-sdk, optional extra).

Per episode ``k`` under ``world/ep{k:03d}/`` (z up), on the ``frame`` timeline (and ``episode``):

* the pointing frame, first on the timeline even though it is logged when the episode ends (a slot is kept
  for it before the orbit's views): the camera (pinhole + pose from odometry) with its RGB and depth, the
  instance mask as a segmentation image labelled by class (``camera/mask``), the 2D boxes (the hand and
  human boxes used, the candidates, the ground-truth objects); the point cloud, the estimated (red) and
  true (green) rays, the candidates (points and 3D boxes, the chosen one orange); the ground-truth objects
  (3D boxes labelled with id and class) and the person; the orbit plan (circle, viewpoints coloured
  planned / skipped / blocked); the memory's decisions as text (``memory``);
* while learning, every orbit view's RGB-D, mask and cloud (``orbit/``), and the robot's path (ground
  truth and odometry, static).

Open it with ``rerun FILE.rrd``.
"""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Any

import numpy as np

from pointcog.pipeline import Perception
from pointcog.types import INSTANCE_IDS, OBJECT_ID_BASE
from sim.world.simulation import SimFrame

INSTALL = "pip install 'pointcog[rerun]'"
# colours, RGB
TRUE, EST, CAND, CHOSEN, TRUTH_BOX, HAND, HUMAN = (
    (40, 200, 60),
    (230, 40, 40),
    (0, 200, 230),
    (255, 150, 0),
    (60, 170, 255),
    (250, 230, 0),
    (250, 120, 0),
)
PLANNED, SKIPPED, BLOCKED = (150, 150, 150), (243, 156, 18), (192, 57, 43)
RESERVED_COLOURS = {
    "none": (0, 0, 0),
    "floor": (90, 90, 90),
    "wall": (140, 140, 160),
    "robot": (60, 60, 60),
    "human": (240, 200, 160),
    "hand": (250, 230, 0),
    "other_hand": (200, 160, 40),
}
PERSON_HEIGHT = 1.75  # m, the drawn box of the person


def _import_rerun() -> Any:
    from sim.loop.episode import RunError

    try:
        import rerun as rr
    except ImportError as exc:
        raise RunError(f"--record needs the Rerun SDK (rerun-sdk), which is not installed: {INSTALL}") from exc
    return rr


def _colour(k: int) -> tuple[int, int, int]:
    """A fixed, distinct colour for object instance ``k`` (golden-angle hues)."""
    h = (k * 137.508) % 360 / 60
    x = int(255 * (1 - abs(h % 2 - 1)))
    return [(255, x, 0), (x, 255, 0), (0, 255, x), (0, x, 255), (x, 0, 255), (255, 0, x)][int(h) % 6]


def _label(o: Any) -> str:
    """An object's id, with its class where they differ."""
    return o.id if o.id == o.class_name else f"{o.id} ({o.class_name})"


def _names(text: str, names: dict[int, str | None]) -> str:
    """``class N`` in a memory message replaced by that class's name."""
    return re.sub(r"class (\d+)", lambda m: f"class {names.get(int(m.group(1))) or m.group(1)}", text)


def memory_text(record: dict[str, Any]) -> str:
    """The memory's part of an episode in words: what it held, what it answered (by class name), what it learned."""
    mem = record["memory"]
    names = dict(enumerate(mem["classes_after"]))
    rec = record["stages"].get("recognition")
    d = record["decision"]
    lines = [f"memory before: {', '.join(str(n) for n in mem['classes_before']) or 'empty'}"]
    if rec is None:
        lines.append(f"not asked ({d['answer']})")
    elif rec["found"]:
        lines.append(f"recognised {rec['name']} (confidence {rec['confidence']})")
    else:
        lines.append(f"not recognised: {_names(rec['reason'] or '', names)}")
    lr = record["stages"].get("learning")
    if lr is not None:
        merged = " (added to the class it already held)" if lr.get("merged") else ""
        lines.append(f"learned {lr['views']['n']} views as {lr['label']}{merged}" if lr["learned"] else f"not learned: {lr['reason']}")
    lines.append(f"memory after: {', '.join(str(n) for n in mem['classes_after']) or 'empty'}")
    return "; ".join(lines)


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
        self._slots: dict[int, int] = {}  # episode -> the frame kept for its pointing frame
        self.rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)

    # ------------------------------------------------------------------ time
    def _set_time(self, frame: int, episode: int) -> None:
        rec = self.rec
        if hasattr(rec, "set_time"):  # rerun >= 0.23
            rec.set_time("frame", sequence=frame)
            rec.set_time("episode", sequence=episode)
        else:
            rec.set_time_sequence("frame", frame)
            rec.set_time_sequence("episode", episode)

    def _next(self) -> int:
        self.frame += 1
        return self.frame - 1

    def _slot(self, index: int) -> int:
        """The pointing frame's place on the timeline: kept before the episode's first orbit view."""
        if index not in self._slots:
            self._slots[index] = self._next()
        return self._slots[index]

    # ------------------------------------------------------------------ the camera
    def _annotations(self, base: str, sf: SimFrame) -> None:
        """Class labels and colours of the instance ids in this frame's mask (static per episode)."""
        rr = self.rr
        infos = [rr.AnnotationInfo(id=v, label=k, color=RESERVED_COLOURS.get(k, (128, 128, 128))) for k, v in INSTANCE_IDS.items()]
        infos += [
            rr.AnnotationInfo(id=o.instance_id, label=_label(o), color=_colour(o.instance_id - OBJECT_ID_BASE)) for o in sf.truth.objects
        ]
        self.rec.log(base, rr.AnnotationContext(infos), static=True)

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
        if sf.mask is not None:
            rec.log(f"{base}/camera/mask", rr.SegmentationImage(np.asarray(sf.mask, dtype=np.uint16)))
        s = self.stride
        pts = f.intrinsics.backproject(f.depth)[::s, ::s].reshape(-1, 3)
        col = f.rgb[::s, ::s].reshape(-1, 3)
        ok = pts[:, 2] > 0
        world = pts[ok] @ T[:3, :3].T + T[:3, 3]
        rec.log(f"{base}/cloud", rr.Points3D(world, colors=col[ok], radii=0.005))

    def _boxes_2d(self, base: str, sf: SimFrame, per: Perception, record: dict[str, Any]) -> None:
        """Boxes in the image: the hand and human boxes used, the candidates (the chosen one orange), the true objects."""
        rr, rec = self.rr, self.rec
        boxes, labels, colours = [], [], []
        for name, b, col in (("hand", per.hand_box, HAND), ("human", per.human_box, HUMAN)):
            if b is not None:
                boxes.append([float(v) for v in b[:4]])
                labels.append(name)
                colours.append(col)
        chosen = record["decision"]["target_index"]
        for c in (record["stages"].get("objects") or {}).get("candidates", []):
            if c["box_2d"] is not None:
                boxes.append(c["box_2d"])
                labels.append(f"candidate {c['index']}" + (" (chosen)" if c["index"] == chosen else ""))
                colours.append(CHOSEN if c["index"] == chosen else CAND)
        if boxes:
            rec.log(
                f"{base}/camera/boxes",
                rr.Boxes2D(array=np.asarray(boxes, float), array_format=rr.Box2DFormat.XYXY, labels=labels, colors=colours),
            )
        truth = [(o.box_2d, _label(o)) for o in sf.truth.objects if o.box_2d is not None]
        if truth:
            rec.log(
                f"{base}/camera/truth_boxes",
                rr.Boxes2D(
                    array=np.asarray([b for b, _ in truth], float),
                    array_format=rr.Box2DFormat.XYXY,
                    labels=[t for _, t in truth],
                    colors=TRUTH_BOX,
                ),
            )

    # ------------------------------------------------------------------ the world
    def _truth_3d(self, base: str, sf: SimFrame, record: dict[str, Any]) -> None:
        """The ground-truth objects as labelled 3D boxes (the target green) and the person as a box of a person's size."""
        rr, rec = self.rr, self.rec
        objs = sf.truth.objects
        if objs:
            lo = np.asarray([o.box_min_world for o in objs], float)
            hi = np.asarray([o.box_max_world for o in objs], float)
            rec.log(
                f"{base}/truth/objects",
                rr.Boxes3D(
                    centers=(lo + hi) / 2,
                    half_sizes=(hi - lo) / 2,
                    labels=[_label(o) for o in objs],
                    colors=[TRUE if o.id == sf.truth.target_id else TRUTH_BOX for o in objs],
                ),
            )
        px, py = record["truth"]["person"]
        rec.log(
            f"{base}/truth/person",
            rr.Boxes3D(
                centers=[[px, py, PERSON_HEIGHT / 2]],
                half_sizes=[[0.25, 0.25, PERSON_HEIGHT / 2]],
                labels=["person"],
                colors=RESERVED_COLOURS["human"],
            ),
        )

    def _candidates(self, base: str, sf: SimFrame, per: Perception) -> None:
        rr, rec = self.rr, self.rec
        if per.objects is None or not per.objects.candidates:
            return
        T = sf.frame.T_world_camera if sf.frame.T_world_camera is not None else np.eye(4)
        centres, halves, labels, cols = [], [], [], []
        for i, c in enumerate(per.objects.candidates):
            chosen = per.target is not None and per.target.index == i
            w = c.points @ T[:3, :3].T + T[:3, 3]
            col = CHOSEN if chosen else CAND
            rec.log(f"{base}/candidates/{i}", rr.Points3D(w, colors=col, radii=0.008))
            if len(w):
                lo, hi = w.min(axis=0), w.max(axis=0)
                centres.append((lo + hi) / 2)
                halves.append((hi - lo) / 2)
                labels.append(f"candidate {i}" + (" (chosen)" if chosen else ""))
                cols.append(col)
        if centres:
            rec.log(f"{base}/candidates/boxes", rr.Boxes3D(centers=centres, half_sizes=halves, labels=labels, colors=cols))

    def _orbit_plan(self, base: str, record: dict[str, Any]) -> None:
        """The orbit circle and its viewpoints: planned (grey), skipped (orange), blocked (red)."""
        rr, rec = self.rr, self.rec
        lr = record["stages"].get("learning") or {}
        plan = lr.get("plan")
        if not plan:
            return
        (cx, cy), r = plan["centre"], plan["radius"]
        a = np.linspace(0.0, 2 * math.pi, 97)
        rec.log(
            f"{base}/orbit_plan/circle",
            rr.LineStrips3D([np.c_[cx + r * np.cos(a), cy + r * np.sin(a), np.full(len(a), 0.02)]], colors=PLANNED, labels=["orbit plan"]),
        )
        skipped, blocked = set(lr.get("skipped", [])), set(lr.get("blocked", []))
        state = ["blocked" if i in blocked else "skipped" if i in skipped else "planned" for i in range(len(plan["viewpoints"]))]
        colours = {"planned": PLANNED, "skipped": SKIPPED, "blocked": BLOCKED}
        if plan["viewpoints"]:
            vp = np.asarray(plan["viewpoints"], float)
            rec.log(
                f"{base}/orbit_plan/viewpoints",
                rr.Points3D(
                    np.c_[vp, np.full(len(vp), 0.02)],
                    radii=0.05,
                    colors=[colours[s] for s in state],
                    labels=[f"viewpoint {i} ({s})" for i, s in enumerate(state)],
                ),
            )
        if lr.get("bump_poses"):
            b = np.asarray(lr["bump_poses"], float)
            rec.log(
                f"{base}/orbit_plan/bumps",
                rr.Points3D(np.c_[b[:, :2], np.full(len(b), 0.05)], radii=0.08, colors=BLOCKED, labels=["bump"] * len(b)),
            )

    def _rays(self, base: str, record: dict[str, Any]) -> None:
        rr, rec = self.rr, self.rec
        strips, cols, labels = [], [], []
        for ray, col, name in (
            (record["truth"]["ray_world"], TRUE, "true ray"),
            ((record["stages"].get("direction") or {}).get("ray_world"), EST, "estimated ray"),
        ):
            if ray:
                o, d = np.asarray(ray["origin"]), np.asarray(ray["direction"])
                strips.append(np.stack([o, o + 4.0 * d]))
                cols.append(col)
                labels.append(name)
        if strips:
            rec.log(f"{base}/rays", rr.LineStrips3D(strips, colors=cols, labels=labels))

    # ------------------------------------------------------------------ the calls of sim.loop.episode
    def episode(self, index: int, sf: SimFrame, per: Perception, record: dict[str, Any]) -> None:
        """The pointing frame and what the robot made of it, at its place before the orbit's views."""
        rr, rec = self.rr, self.rec
        base = f"world/ep{index:03d}"
        self._set_time(self._slot(index), index)
        self._annotations(base, sf)
        self._camera(base, sf)
        self._boxes_2d(base, sf, per, record)
        self._truth_3d(base, sf, record)
        self._rays(base, record)
        self._candidates(base, sf, per)
        self._orbit_plan(base, record)
        d = record["decision"]
        rec.log(
            f"{base}/answer", rr.TextLog(f"episode {index}: {d['answer']} {d['class'] or ''} (truth {record['truth']['target_class']})")
        )
        rec.log(f"{base}/memory", rr.TextLog(memory_text(record)))

    def view(self, index: int, sf: SimFrame) -> None:
        """One orbit view (learning mode), after the episode's pointing frame."""
        self._slot(index)
        self._set_time(self._next(), index)
        self._camera(f"world/ep{index:03d}/orbit", sf)  # its mask labels: the episode's (static) annotation context

    def robot_path(self, index: int, truth: list, odometry: list) -> None:
        rr, rec = self.rr, self.rec
        strips, cols, labels = [], [], []
        for p, col, name in ((truth, (30, 95, 190), "true path"), (odometry, (160, 64, 192), "odometry path")):
            if len(p) > 1:
                a = np.asarray(p, float)
                strips.append(np.c_[a[:, :2], np.full(len(a), 0.01)])
                cols.append(col)
                labels.append(name)
        if strips:
            rec.log(f"world/ep{index:03d}/robot_path", rr.LineStrips3D(strips, colors=cols, labels=labels), static=True)

    def close(self) -> None:
        if self.rec is not None:
            self.rec.flush() if hasattr(self.rec, "flush") else None
            self.rec = None
