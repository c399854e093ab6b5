"""Closed-loop object learning by robot motion, and single-frame recognition episodes.

The thesis's learning mode (section 4.3.4; docs/design.md, "Closed loop"): the person points,
the robot selects the target (:class:`pointcog.pipeline.Pipeline`, hand and human boxes from
the ground truth or the shipped detector, below), asks its memory and, when the object is not recognised, collects
N_s views of it by driving an orbit around it, then learns the class.

:func:`learn_by_orbit` does that in a :class:`sim.world.simulation.Simulation`, in named steps:

1. :func:`plan`: the target candidate (moved to the odometry frame with ``frame.T_world_camera``),
   its pieces, the other candidates and the person (the human box's centre,
   :func:`pointcog.direction.human_center`) give the object's disc and the obstacles
   (:func:`sim.loop.orbit.object_layout`); :func:`sim.loop.orbit.plan_orbit` plans the viewpoints inside the
   room's walls (the geometry is :mod:`sim.loop.orbit`'s, shared with the env policy of :mod:`sim.envs.policy`);
2. :func:`drive_leg`: the robot drives each leg of the :class:`sim.loop.orbit.OrbitFollower` with
   (v, omega) commands through ``Simulation.step`` (rotate toward the next waypoint, drive, rotate
   to face the tracked position), steering on its odometry; a bump (``step`` returning False)
   skips that viewpoint after a short reverse and is remembered as an obstacle;
3. :func:`capture_view`: at each viewpoint the frame is segmented (:func:`pointcog.objects.run`)
   and the target is the candidate whose centroid lies nearest the tracked position (within a
   gate); the tracked position is the running mean of the chosen centroids;
4. :func:`describe_and_learn`: each view's points, in the odometry frame (up = +z), give a
   descriptor; the class is learned into the :class:`pointcog.memory.ObjectsMemory` when one is
   given, and :func:`check_views` says whether enough views were collected.

:func:`recognition_episode` is the other half of the loop: perceive one frame, take the
selected target's cloud and ask the memory. Both return typed records; the ground truth
is used only to fill the records' check fields (purity, true angles, ``target_correct``).

Hand and human boxes: ``boxes="truth"`` (the default) takes them from the ground truth;
``boxes="detector"`` from the pipeline's detector (``Pipeline(detector=...)``, by default the
shipped :class:`pointcog.detect.Detector`), for the first frame and for the person boxes left
out of every orbit view's segmentation. ``learn_by_orbit(start=(frame, perception))`` reuses a
frame already perceived (the closed loop of :mod:`sim.loop.episode` asks its memory first).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING

import numpy as np

from pointcog import descriptor as descriptor_stage
from pointcog import objects as objects_stage
from pointcog.descriptor import DescriptorConfig
from pointcog.direction import human_center
from pointcog.memory import ObjectsMemory, Recognition
from pointcog.objects import ObjectCandidate, object_cloud
from pointcog.pipeline import Perception, Pipeline
from pointcog.types import Ray
from sim.loop.orbit import (
    PIECE_SLACK,
    UP,
    LearningConfig,
    Leg,
    Obstacle,
    OrbitFollower,
    OrbitPlan,
    RoomBounds,
    angular_coverage_deg,
    camera_pitch_deg,
    min_orbit_radius,
    nearest_candidate,
    object_layout,
    plan_orbit,
    ray_prefers_other,
    to_world,
    tracking_gate,
    wrap,
)
from sim.world.simulation import SimFrame, Simulation

if TYPE_CHECKING:
    from pointcog.detect import DetectorConfig

__all__ = [
    "BOXES",
    "UP",
    "LearningConfig",
    "LearningRecord",
    "Obstacle",
    "OrbitPlan",
    "OrbitView",
    "RecognitionRecord",
    "angular_coverage_deg",
    "candidate_purity",
    "default_pipeline",
    "learn_by_orbit",
    "min_orbit_radius",
    "perceive",
    "plan",
    "plan_orbit",
    "ray_disowns",
    "recognition_episode",
    "target_cloud",
    "to_world",
    "view_boxes",
]


@dataclass(frozen=True)
class OrbitView:
    index: int  # viewpoint index in the plan
    frame_index: int
    angle_deg: float  # bearing of the camera around the tracked position (odometry frame)
    true_angle_deg: float  # bearing of the camera around the true object centre (ground truth)
    robot_pose: tuple[float, float, float]  # true (x, y, yaw)
    odometry: tuple[float, float, float]
    points_world: np.ndarray  # (N,3) float32, odometry frame, z up
    n_points: int
    distance: float  # candidate centroid to the tracked position before this view (xy, m)
    purity: float  # share of the candidate's pixels that are the target's instance (ground truth)
    coverage: float  # share of the target's visible pixels inside the candidate (ground truth)
    # (M,3) float32 odometry-frame points of the object the first frame's pointing ray selects from this view,
    # where that is another object than the one orbited
    ray_choice: np.ndarray | None = None

    @property
    def ray_prefers_other(self) -> bool:
        return self.ray_choice is not None


@dataclass
class LearningRecord:
    """What one learning episode did. ``success``: enough views collected and learned."""

    target_found: bool
    target_correct: bool  # ground truth: the selected candidate is mostly the pointed object
    recognised_before: Recognition | None = None
    plan: OrbitPlan | None = None
    views: list[OrbitView] = field(default_factory=list)
    skipped: list[int] = field(default_factory=list)  # viewpoints skipped (bump, nothing in the gate)
    blocked: list[int] = field(default_factory=list)  # of those, viewpoints blocked by obstacles seen on the way
    obstacles_seen: list[Obstacle] = field(default_factory=list)
    bumps: int = 0
    bump_poses: list[tuple[float, float, float]] = field(default_factory=list)
    path: list[tuple[float, float, float]] = field(default_factory=list)  # true poses, every control step
    odometry_path: list[tuple[float, float, float]] = field(default_factory=list)
    descriptors: np.ndarray | None = None  # (n, D)
    class_id: int | None = None
    learned: bool = False
    success: bool = False
    reason: str = ""
    ray_conflicts: list[int] = field(default_factory=list)  # viewpoints where the ray selects another object
    retargeted: bool = False  # the orbit moved to the object the ray selected from the first orbit's views
    first_orbit_conflicts: list[int] = field(default_factory=list)  # the first orbit's ray conflicts, when retargeted
    drive_s: float = 0.0  # simulated driving time
    ms: dict[str, float] = field(default_factory=dict)

    @property
    def angles_deg(self) -> list[float]:
        return [v.angle_deg for v in self.views]

    @property
    def coverage_deg(self) -> float:
        """Angle covered by the collected views around the true object centre (360 minus the largest gap)."""
        return angular_coverage_deg([v.true_angle_deg for v in self.views])

    @property
    def clouds(self) -> list[np.ndarray]:
        return [v.points_world for v in self.views]


@dataclass(frozen=True)
class RecognitionRecord:
    target_found: bool
    target_correct: bool
    points_world: np.ndarray | None
    recognition: Recognition | None
    reason: str = ""
    ms: dict[str, float] = field(default_factory=dict)


# --------------------------------------------------------------------------- driving
def _floats(pose: tuple[float, float, float]) -> tuple[float, float, float]:
    """(x, y, yaw) as plain floats."""
    return float(pose[0]), float(pose[1]), float(pose[2])


class _Driver:
    """Differential-drive moves on odometry: rotate in place, drive straight, face a point."""

    def __init__(self, sim: Simulation, cfg: LearningConfig, record: LearningRecord) -> None:
        self.sim, self.cfg, self.rec = sim, cfg, record

    def _step(self, v: float, w: float) -> bool:
        ok = self.sim.step(v, w, self.cfg.dt)
        self.rec.drive_s += self.cfg.dt
        self.rec.path.append(_floats(self.sim.robot.pose))
        self.rec.odometry_path.append(_floats(self.sim.robot.odometry))
        if not ok:
            self.rec.bumps += 1
            self.rec.bump_poses.append(_floats(self.sim.robot.pose))
        return ok

    def stop(self) -> None:
        for _ in range(40):
            v, w = self.sim.robot.velocity
            if abs(v) < 1e-3 and abs(w) < 1e-3:
                return
            self._step(0.0, 0.0)

    def rotate_to(self, yaw: float) -> bool:
        """Turn in place the short way; when that bumps (the Kinect is not round), the long way round."""
        if self._rotate(yaw, long_way=False):
            return True
        return self._rotate(yaw, long_way=True)

    def _rotate(self, yaw: float, long_way: bool) -> bool:
        cfg = self.cfg
        for _ in range(cfg.max_steps_per_move):
            err = wrap(yaw - self.sim.robot.odometry[2])
            if abs(err) < math.radians(cfg.face_tol_deg) and abs(self.sim.robot.velocity[1]) < 0.3:
                break
            if long_way and abs(err) > math.radians(20.0):
                err = err - math.copysign(2 * math.pi, err)
            w = float(np.clip(2.5 * err, -cfg.omega_max, cfg.omega_max))
            if abs(w) < 0.15:
                w = math.copysign(0.15, err)
            if not self._step(0.0, w):
                self.stop()
                return False
        self.stop()
        return True

    def drive_to(self, xy) -> bool:
        cfg = self.cfg
        x, y, yaw = self.sim.robot.odometry
        if math.hypot(xy[0] - x, xy[1] - y) < cfg.reach:
            return True
        if not self.rotate_to(math.atan2(xy[1] - y, xy[0] - x)):
            return False
        for _ in range(cfg.max_steps_per_move):
            x, y, yaw = self.sim.robot.odometry
            dx, dy = xy[0] - x, xy[1] - y
            dist = math.hypot(dx, dy)
            if dist < cfg.reach:
                break
            err = wrap(math.atan2(dy, dx) - yaw)
            along = dist * math.cos(err)
            if along < 0 and dist < 0.1:  # overshot: close enough
                break
            v = float(np.clip(1.2 * along, -0.1, cfg.v_max)) if abs(err) < 0.6 else 0.0
            w = float(np.clip(2.5 * err, -cfg.omega_max, cfg.omega_max)) if dist > 0.05 else 0.0
            if not self._step(v, w):
                return False
        self.stop()
        return True

    def face(self, xy) -> bool:
        x, y, _ = self.sim.robot.odometry
        return self.rotate_to(math.atan2(xy[1] - y, xy[0] - x))

    def back_off(self) -> None:
        for _ in range(int(self.cfg.backoff_s / self.cfg.dt)):
            if not self._step(-0.12, 0.0):
                break
        self.stop()


# --------------------------------------------------------------------------- perception helpers
BOXES = ("truth", "detector")


def _boxes(sf: SimFrame) -> tuple:
    return tuple(b for b in (sf.truth.human_box, sf.truth.hand_box) if b is not None)


_DETECTOR_PIPELINE: Pipeline | None = None


def default_pipeline(boxes: str = "truth") -> Pipeline:
    """``Pipeline()``; for ``boxes="detector"`` one with the shipped detector (loaded once per process)."""
    global _DETECTOR_PIPELINE
    if boxes not in BOXES:
        raise ValueError(f"boxes must be one of {BOXES}, got {boxes!r}")
    if boxes == "truth":
        return Pipeline()
    if _DETECTOR_PIPELINE is None:
        from pointcog.detect import Detector

        _DETECTOR_PIPELINE = Pipeline(detector=Detector.load(threads=1))
    return _DETECTOR_PIPELINE


def perceive(pipeline: Pipeline, sf: SimFrame, boxes: str = "truth") -> Perception:
    """The pipeline on one frame, with ground-truth boxes or with the pipeline's detector."""
    if boxes == "truth":
        return pipeline.perceive(sf.frame, sf.truth.hand_box, sf.truth.human_box)
    if boxes != "detector":
        raise ValueError(f"boxes must be one of {BOXES}, got {boxes!r}")
    if pipeline.detector is None:
        raise ValueError("boxes='detector' needs a Pipeline with a detector (Pipeline(detector=Detector.load()))")
    return pipeline.perceive(sf.frame)


def view_boxes(sf: SimFrame, pipeline: Pipeline, boxes: str = "truth") -> tuple:
    """Person and hand boxes to leave out of a view's floor-object segmentation."""
    if boxes == "truth" or pipeline.detector is None:
        return _boxes(sf)
    det = pipeline.detector.run(sf.frame.rgb, exclusion_config(pipeline.detector.config), depth=sf.frame.depth)
    return tuple(tuple(float(v) for v in b) for b in det.boxes)


def exclusion_config(config: DetectorConfig) -> DetectorConfig:
    """The detector settings for what to leave out of a view's objects: every hand candidate of the first stage
    at the run-time threshold, whatever the refiner makes of it (an arm left in becomes a false object in the
    orbit's views, where a box too many costs a few floor pixels)."""
    return replace(config, hand_candidate_threshold=config.hand_threshold, hand_threshold=0.0)


def candidate_purity(sf: SimFrame, cand: ObjectCandidate, object_id: str | None) -> tuple[float, float]:
    """(share of the candidate's pixels on the object's instance, share of the object's visible pixels covered)."""
    if object_id is None or cand is None or len(cand.pixels) == 0:
        return 0.0, 0.0
    iid = next(o.instance_id for o in sf.truth.objects if o.id == object_id)
    ids = sf.mask[cand.pixels[:, 1], cand.pixels[:, 0]]
    hit = int((ids == iid).sum())
    vis = int((sf.mask == iid).sum())
    return hit / len(ids), (hit / vis if vis else 0.0)


def _object_centre(sf: SimFrame, object_id: str) -> np.ndarray:
    o = next(o for o in sf.truth.objects if o.id == object_id)
    return (np.asarray(o.box_min_world) + np.asarray(o.box_max_world)) / 2.0


def _describe(clouds: list[np.ndarray], dcfg: DescriptorConfig) -> tuple[np.ndarray, list[float]]:
    vs, ms = [], []
    for c in clouds:
        d = descriptor_stage.run(c, dcfg, up=UP)
        ms.append(d.ms)
        if d.found:
            vs.append(d.vector)
    return (np.array(vs) if vs else np.zeros((0, dcfg.length))), ms


def target_cloud(sf: SimFrame, perception: Perception, purity_min: float = 0.5, merge: bool = True) -> tuple[np.ndarray | None, bool]:
    """The selected target's points in the odometry frame (with its pieces, see
    :func:`pointcog.objects.object_cloud`) and whether it is the pointed object (ground truth)."""
    cand, objs, sel = perception.target_object, perception.objects, perception.target
    if cand is None:
        return None, False
    assert objs is not None and sel is not None and sel.index is not None  # a target object was selected
    pur, _ = candidate_purity(sf, cand, sf.truth.target_id)
    pts = object_cloud(objs.candidates, sel.index, sf.frame.T_world_camera, merge)
    return pts.astype(np.float32), pur >= purity_min


# --------------------------------------------------------------------------- episodes
def recognition_episode(
    sim: Simulation,
    memory: ObjectsMemory | None = None,
    pipeline: Pipeline | None = None,
    descriptor_config: DescriptorConfig = DescriptorConfig(),
    frame_index: int = 0,
    boxes: str = "truth",
) -> RecognitionRecord:
    """One frame: perceive, take the target's cloud, ask the memory (when given)."""
    pipeline = pipeline or default_pipeline(boxes)
    t0 = time.perf_counter()
    sf = sim.render(frame_index)
    t1 = time.perf_counter()
    per = perceive(pipeline, sf, boxes)
    t2 = time.perf_counter()
    pts, correct = target_cloud(sf, per)
    ms = {"render": (t1 - t0) * 1e3, "perceive": (t2 - t1) * 1e3}
    if pts is None:
        return RecognitionRecord(False, False, None, None, reason=f"no target: {per.reason}", ms=ms)
    rec = None
    if memory is not None and memory.n_classes:
        d = descriptor_stage.run(pts, descriptor_config, up=UP)
        ms["descriptor"] = d.ms
        rec = memory.recognize(d.vector) if d.vector is not None else Recognition(found=False, reason=d.reason)
        ms["recognize"] = rec.ms
    return RecognitionRecord(True, correct, pts, rec, ms=ms)


# --------------------------------------------------------------------------- learning by orbit, step by step
def first_look(sim: Simulation, pipeline: Pipeline, boxes: str, frame_index: int, ms: dict[str, float]) -> tuple[SimFrame, Perception]:
    """Render the first frame and perceive it."""
    t0 = time.perf_counter()
    sf = sim.render(frame_index)
    per = perceive(pipeline, sf, boxes)
    ms["perceive"] = (time.perf_counter() - t0) * 1e3
    return sf, per


def recognise_first(
    memory: ObjectsMemory | None, sf: SimFrame, per: Perception, dcfg: DescriptorConfig, cfg: LearningConfig
) -> Recognition | None:
    """The memory's answer for the first frame's target (its pieces merged), None without one."""
    if memory is None or not memory.n_classes:
        return None
    T, cand, objs, sel = sf.frame.T_world_camera, per.target_object, per.objects, per.target
    assert T is not None  # simulated frames carry the odometry pose
    if cfg.merge_pieces:
        assert objs is not None and sel is not None and sel.index is not None  # a target was selected
        whole = object_cloud(objs.candidates, sel.index, T)
    else:
        assert cand is not None
        whole = to_world(cand.points, T)
    d = descriptor_stage.run(whole, dcfg, up=UP)
    return memory.recognize(d.vector) if d.vector is not None else None


def plan(sim: Simulation, sf: SimFrame, per: Perception, cfg: LearningConfig, target: int | None = None) -> OrbitPlan:
    """The orbit around the first frame's target (or candidate ``target``): its disc and obstacles from
    the perception, the camera's height, pitch and field of view, the room's walls (the robot's map)."""
    T, objs = sf.frame.T_world_camera, per.objects
    assert T is not None  # simulated frames carry the odometry pose
    assert objs is not None  # the objects stage ran (a target was selected)
    cand = per.target_object if target is None else objs.candidates[target]
    assert cand is not None
    others = [to_world(c.points, T) for c in objs.candidates if c is not cand]
    return plan_around(sim, to_world(cand.points, T), others, _person_xy(sf, per), T, cfg)


def _person_xy(sf: SimFrame, per: Perception) -> np.ndarray | None:
    """The person's floor position (odometry frame) from the first frame's human box, or None."""
    T = sf.frame.T_world_camera
    hc = human_center(sf.frame, per.human_box) if per.human_box is not None and T is not None else None
    return to_world(hc[None], T)[0, :2] if hc is not None and T is not None else None


def plan_around(
    sim: Simulation, target: np.ndarray, others: list[np.ndarray], person: np.ndarray | None, T: np.ndarray, cfg: LearningConfig
) -> OrbitPlan:
    """The orbit around the ``target`` cloud (odometry frame) among ``others`` and the person, for the camera
    of pose ``T`` (its height and pitch), from where the robot is now, inside the room's walls."""
    layout = object_layout(target, others, person, cfg)
    return plan_orbit(
        layout.track,
        sim.robot.odometry[:2],
        layout.obstacles,
        layout.radius,
        layout.height,
        float(T[2, 3]),
        camera_pitch_deg(T),
        sim.intrinsics.fov_deg[1],
        cfg,
        RoomBounds.from_size(sim.scene.room.size),
    )


def drive_leg(drv: _Driver, leg: Leg, track: np.ndarray) -> bool:
    """Drive the leg's path (a bump on the way: reverse and head for the goal), then face ``track``;
    an approach leg stops at its first bump."""
    if not leg.capture:
        return all(drv.drive_to(via) for via in leg.path)
    for via in leg.path:
        if not drv.drive_to(via):
            drv.back_off()
            break
    return drv.drive_to(leg.goal) and drv.face(track)


def capture_view(
    sim: Simulation,
    follower: OrbitFollower,
    leg: Leg,
    frame_index: int,
    pipeline: Pipeline,
    boxes: str,
    gate: float,
    cfg: LearningConfig,
    on_view: Callable[[SimFrame], None] | None,
    ray: Ray | None = None,
) -> OrbitView | None:
    """Render and segment the view at the leg's viewpoint and pick the target (the candidate nearest the
    tracked position, within ``gate``); the other candidates become obstacles. None when none is in the gate.
    With ``ray`` (the pointing ray, odometry frame) the view also records whether the ray selects another object."""
    view = sim.render(frame_index)
    if on_view is not None:
        on_view(view)
    objs = objects_stage.run(view.frame, cfg.objects, exclude=view_boxes(view, pipeline, boxes))
    Tv = view.frame.T_world_camera
    assert Tv is not None  # simulated frames carry the odometry pose
    clouds = [to_world(c.points, Tv) for c in objs.candidates]
    track = follower.track
    best, best_d = nearest_candidate(clouds, track)
    if best is not None and best_d > gate:
        best = None
    follower.saw(clouds, best)
    if best is None:
        return None
    other = None if ray is None else ray_prefers_other(clouds, best, ray, track, gate)
    cloud = object_cloud(objs.candidates, best, Tv) if cfg.merge_pieces else clouds[best]
    follower.chose(cloud[:, :2].mean(axis=0))
    record = _orbit_view(sim, view, leg.index, frame_index, objs.candidates[best], cloud, best_d, track)
    if other is None:
        return record
    return replace(record, ray_choice=clouds[other].astype(np.float32))


def _orbit_view(
    sim: Simulation,
    view: SimFrame,
    index: int,
    frame_index: int,
    cand: ObjectCandidate,
    cloud: np.ndarray,
    distance: float,
    track: np.ndarray,
) -> OrbitView:
    """The view's record: bearings around the tracked and the true centre, poses, the cloud, the checks."""
    target_id = view.truth.target_id
    pur, cov = candidate_purity(view, cand, target_id)
    T = view.frame.T_world_camera
    assert T is not None  # simulated frames carry the odometry pose
    cam = T[:3, 3]
    true_c = _object_centre(view, target_id) if target_id is not None else np.r_[track, 0.0]
    cam_true = view.truth.T_world_camera[:3, 3]
    return OrbitView(
        index=index,
        frame_index=frame_index,
        angle_deg=math.degrees(math.atan2(cam[1] - track[1], cam[0] - track[0])),
        true_angle_deg=math.degrees(math.atan2(cam_true[1] - true_c[1], cam_true[0] - true_c[0])),
        robot_pose=_floats(sim.robot.pose),
        odometry=_floats(sim.robot.odometry),
        points_world=cloud.astype(np.float32),
        n_points=len(cloud),
        distance=distance,
        purity=pur,
        coverage=cov,
    )


def orbit(
    sim: Simulation,
    follower: OrbitFollower,
    rec: LearningRecord,
    pipeline: Pipeline,
    boxes: str,
    first_frame: int,
    cfg: LearningConfig,
    on_view: Callable[[SimFrame], None] | None,
    ray: Ray | None = None,
) -> None:
    """Drive the follower's legs and collect a view at each viewpoint reached; fills ``rec`` (with ``ray``,
    the pointing ray in the odometry frame, the viewpoints where it selects another object)."""
    drv = _Driver(sim, cfg, rec)
    gate = tracking_gate(follower.plan, cfg)
    ms = {"drive": 0.0, "segment": 0.0}
    while (leg := follower.next_leg(sim.robot.odometry[:2], len(rec.views))) is not None:
        t = time.perf_counter()
        reached = drive_leg(drv, leg, follower.track)
        ms["drive"] += (time.perf_counter() - t) * 1e3
        if not leg.capture:  # the approach: on to the next leg whatever happened
            if not reached:
                drv.back_off()
            continue
        if not reached:  # something unseen is right ahead: remember it as an obstacle
            follower.skip(leg)
            follower.bumped(*sim.robot.odometry)
            drv.back_off()
            continue
        t = time.perf_counter()
        view = capture_view(sim, follower, leg, first_frame + 1 + leg.index, pipeline, boxes, gate, cfg, on_view, ray)
        ms["segment"] += (time.perf_counter() - t) * 1e3
        if view is None:
            follower.skip(leg)
        else:
            rec.views.append(view)
    rec.skipped, rec.blocked, rec.obstacles_seen = follower.skipped, follower.blocked, follower.known
    rec.ray_conflicts = [v.index for v in rec.views if v.ray_prefers_other]
    rec.ms.update(ms)


def describe_and_learn(rec: LearningRecord, memory: ObjectsMemory | None, name: str | None, dcfg: DescriptorConfig) -> None:
    """The views' descriptors and, with a memory and two of them at least, the class learned from them."""
    t = time.perf_counter()
    rec.descriptors, _ = _describe(rec.clouds, dcfg)
    rec.ms["descriptors"] = (time.perf_counter() - t) * 1e3
    if memory is not None and len(rec.descriptors) >= 2:
        t = time.perf_counter()
        rec.class_id = memory.learn(rec.descriptors, name=name)
        rec.ms["learn"] = (time.perf_counter() - t) * 1e3
        rec.learned = True


def check_views(rec: LearningRecord, cfg: LearningConfig) -> None:
    """Success: at least half of the N_s views (two at least) collected and described."""
    n_desc = 0 if rec.descriptors is None else len(rec.descriptors)
    if n_desc < 2:
        rec.reason = f"only {n_desc} views collected"
        return
    rec.success = len(rec.views) >= max(2, cfg.n_views // 2)
    if not rec.success:
        rec.reason = f"only {len(rec.views)} of {cfg.n_views} views collected"


def learn_by_orbit(
    sim: Simulation,
    memory: ObjectsMemory | None = None,
    name: str | None = None,
    pipeline: Pipeline | None = None,
    descriptor_config: DescriptorConfig = DescriptorConfig(),
    config: LearningConfig = LearningConfig(),
    force: bool = False,
    first_frame: int = 0,
    boxes: str = "truth",
    start: tuple[SimFrame, Perception] | None = None,
    on_view: Callable[[SimFrame], None] | None = None,
) -> LearningRecord:
    """The learning mode of the closed loop (module docstring); ``force`` learns even when recognised;
    ``start``: the first frame (rendered as ``first_frame``) and its perception, when already made;
    ``on_view``: called with every frame rendered at a viewpoint (a recorder, a viewer)."""
    pipeline = pipeline or default_pipeline(boxes)
    ms: dict[str, float] = {}
    sf, per = start if start is not None else first_look(sim, pipeline, boxes, first_frame, ms)
    cand = per.target_object
    if cand is None:
        return LearningRecord(False, False, reason=f"no target: {per.reason}", ms=ms)
    pur, _ = candidate_purity(sf, cand, sf.truth.target_id)
    rec = LearningRecord(True, pur >= 0.5, ms=ms)
    rec.recognised_before = recognise_first(memory, sf, per, descriptor_config, config)
    if rec.recognised_before is not None and rec.recognised_before.found and not force:
        rec.reason = f"recognised as {rec.recognised_before.name or rec.recognised_before.class_id}: nothing to learn"
        return rec
    rec.plan = plan(sim, sf, per, config)
    if not rec.plan.angles:
        rec.reason = "no free orbit around the object"
        return rec
    ray = _odometry_ray(sf, per)
    orbit(sim, OrbitFollower(rec.plan, config), rec, pipeline, boxes, first_frame, config, on_view, ray)
    if ray_disowns(rec.ray_conflicts, config) and config.retarget:
        _retarget(sim, sf, per, rec, pipeline, boxes, first_frame, config, on_view, ray)
    if ray_disowns(rec.ray_conflicts, config):
        rec.reason = (
            f"the pointing ray selects another object from viewpoints {rec.ray_conflicts}: the pointed object was "
            "hidden behind this one in the first view; not learned"
        )
        return rec
    describe_and_learn(rec, memory, name, descriptor_config)
    check_views(rec, config)
    return rec


def ray_disowns(conflicts: list[int], cfg: LearningConfig) -> bool:
    """The orbit's views (``conflicts``: those where the pointing ray selects another object than the one
    orbited) are enough to say the orbited object is not the one pointed at."""
    return cfg.ray_check_views is not None and len(conflicts) >= cfg.ray_check_views


def _retarget(
    sim: Simulation,
    sf: SimFrame,
    per: Perception,
    rec: LearningRecord,
    pipeline: Pipeline,
    boxes: str,
    first_frame: int,
    cfg: LearningConfig,
    on_view: Callable[[SimFrame], None] | None,
    ray: Ray | None,
) -> None:
    """Orbit, in place of the first orbit's views, the object the ray selected from them (the fullest of its
    views' clouds), with the orbited object and the first frame's other candidates as obstacles."""
    choices = [v.ray_choice for v in rec.views if v.ray_choice is not None]
    T, objs = sf.frame.T_world_camera, per.objects
    if not choices or T is None or objs is None or rec.plan is None:
        return
    target = max(choices, key=len)
    centre = target[:, :2].mean(axis=0)
    gate = tracking_gate(rec.plan, cfg)
    others = [rec.views[0].points_world.astype(np.float64)]
    others += [w for w in (to_world(c.points, T) for c in objs.candidates) if np.linalg.norm(w[:, :2].mean(axis=0) - centre) > gate]
    # the object seen from the side is whole: the others (the one in front of it above all) are obstacles, not pieces
    whole = replace(cfg, part_margin=PIECE_SLACK - 1.0)
    new_plan = plan_around(sim, target.astype(np.float64), others, _person_xy(sf, per), T, whole)
    if not new_plan.angles:
        return
    rec.first_orbit_conflicts, rec.retargeted = rec.ray_conflicts, True
    rec.plan, rec.views, rec.ray_conflicts = new_plan, [], []
    orbit(sim, OrbitFollower(new_plan, cfg), rec, pipeline, boxes, first_frame + cfg.n_views + 1, cfg, on_view, ray)


def _odometry_ray(sf: SimFrame, per: Perception) -> Ray | None:
    """The first frame's pointing ray in the odometry frame (None without one)."""
    ray, T = per.ray, sf.frame.T_world_camera
    if ray is None or T is None:
        return None
    return Ray(T[:3, :3] @ ray.origin + T[:3, 3], T[:3, :3] @ ray.direction)
