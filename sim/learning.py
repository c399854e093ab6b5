"""Closed-loop object learning by robot motion, and single-frame recognition episodes.

The thesis's learning mode (section 4.3.4; docs/design.md, "Closed loop"): the person points,
the robot selects the target (:class:`pointcog.pipeline.Pipeline`, hand and human boxes from
the ground truth or the shipped detector, below), asks its memory and, when the object is not recognised, collects
N_s views of it by driving an orbit around it, then learns the class.

:func:`learn_by_orbit` does that in a :class:`sim.simulation.Simulation`:

1. the target candidate's centroid, moved to the odometry frame with ``frame.T_world_camera``,
   is the tracked object position; the other candidates and the person (the human box's
   centre, :func:`pointcog.direction.human_center`) are obstacle discs;
2. :func:`plan_orbit` picks an orbit radius that keeps the whole object in the Kinect's
   vertical field of view (camera height and pitch, object height seen in the first frame)
   and the longest arc of the circle whose viewpoints are clear of every obstacle (robot
   radius + obstacle radius + margin) and whose sightline to the object is not blocked;
   N_s viewpoints are spread evenly along that arc (the whole circle when it is free);
3. the robot drives there with (v, omega) commands through ``Simulation.step`` (rotate
   toward the next waypoint, drive, rotate to face the tracked position), steering on its
   odometry; a bump (``step`` returning False) skips that waypoint after a short reverse;
4. at each viewpoint the frame is segmented (:func:`pointcog.objects.run`) and the target
   is the candidate whose centroid lies nearest the tracked position (within a gate); the
   tracked position is the running mean of the chosen centroids;
5. each view's points, in the odometry frame (up = +z), give a descriptor; the class is
   learned into the :class:`pointcog.memory.ObjectsMemory` when one is given.

:func:`recognition_episode` is the other half of the loop: perceive one frame, take the
selected target's cloud and ask the memory. Both return typed records; the ground truth
is used only to fill the records' check fields (purity, true angles, ``target_correct``).

Hand and human boxes: ``boxes="truth"`` (the default) takes them from the ground truth;
``boxes="detector"`` from the pipeline's detector (``Pipeline(detector=...)``, by default the
shipped :class:`pointcog.detect.Detector`), for the first frame and for the person boxes left
out of every orbit view's segmentation. ``learn_by_orbit(start=(frame, perception))`` reuses a
frame already perceived (the closed loop of :mod:`sim.episode` asks its memory first).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from pointcog import descriptor as descriptor_stage
from pointcog import objects as objects_stage
from pointcog.descriptor import DescriptorConfig
from pointcog.direction import human_center
from pointcog.memory import ObjectsMemory, Recognition
from pointcog.objects import ObjectCandidate, ObjectsConfig
from pointcog.pipeline import Perception, Pipeline
from pointcog.recognition_eval import object_cloud
from sim.scene import HUMAN_RADIUS, ROBOT_RADIUS
from sim.simulation import SimFrame, Simulation

UP = np.array([0.0, 0.0, 1.0])


@dataclass(frozen=True)
class LearningConfig:
    """Orbit planning and driving (metres, seconds, radians unless named _deg).

    n_views: N_s viewpoints (the thesis uses 18-28). min_radius / max_radius: orbit radius
    limits; radius_steps: larger radii tried when the first leaves too short a free arc;
    min_arc_deg: an arc at least this long is accepted at once. clearance: margin between
    the robot's footprint and an obstacle disc; person_radius: the person's disc;
    sight_margin: a sightline closer than this to an obstacle disc counts as blocked.
    gate: largest distance (xy) between a candidate's centroid and the tracked position
    (at least ``gate_factor`` x the object's radius). v_max / omega_max: drive limits;
    dt: control period; reach / face_tol_deg: waypoint and heading tolerances.
    """

    n_views: int = 20
    min_radius: float = 1.0
    max_radius: float = 2.6
    radius_steps: tuple[float, ...] = (0.0, 0.25, 0.5, 0.8)
    min_arc_deg: float = 300.0
    clearance: float = 0.12
    person_radius: float = HUMAN_RADIUS + 0.05
    sight_margin: float = 0.03
    gate: float = 0.4
    merge_pieces: bool = True  # a view's cloud includes the candidates that are pieces of the chosen one
    part_margin: float = 0.25  # a non-target candidate this close to the object's disc is a piece of it
    gate_factor: float = 1.5
    v_max: float = 0.35
    omega_max: float = 1.2
    dt: float = 0.05
    reach: float = 0.03
    face_tol_deg: float = 1.5
    max_steps_per_move: int = 1500
    backoff_s: float = 0.6
    objects: ObjectsConfig = ObjectsConfig()

    def __post_init__(self) -> None:
        if not 2 <= self.n_views <= 200:
            raise ValueError(f"LearningConfig.n_views must be in [2, 200], got {self.n_views}")
        if not 0 < self.min_radius <= self.max_radius:
            raise ValueError("LearningConfig needs 0 < min_radius <= max_radius")


@dataclass(frozen=True)
class Obstacle:
    x: float
    y: float
    radius: float
    kind: str  # "object" or "person"


@dataclass(frozen=True)
class OrbitPlan:
    centre: tuple[float, float]
    radius: float
    angles: tuple[float, ...]  # viewpoint bearings around the centre (rad, odometry frame), in driving order
    arc_deg: float  # length of the free arc the viewpoints span
    obstacles: tuple[Obstacle, ...]
    object_radius: float
    object_height: float
    arc_start: float = 0.0  # the free arc runs counter-clockwise from arc_start over arc_deg
    approach: tuple[float, ...] = ()  # bearings on the circle to drive through before the first viewpoint

    def waypoint(self, i: int) -> tuple[float, float]:
        a = self.angles[i]
        return (self.centre[0] + self.radius * math.cos(a), self.centre[1] + self.radius * math.sin(a))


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


# --------------------------------------------------------------------------- geometry
def _wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


def angular_coverage_deg(angles_deg: list[float]) -> float:
    """360 minus the largest gap between sorted bearings (0 for fewer than two)."""
    if len(angles_deg) < 2:
        return 0.0
    a = np.sort(np.mod(np.asarray(angles_deg, float), 360.0))
    gaps = np.diff(np.r_[a, a[0] + 360.0])
    return float(360.0 - gaps.max())


def to_world(points: np.ndarray, T: np.ndarray) -> np.ndarray:
    return np.asarray(points, np.float64) @ T[:3, :3].T + T[:3, 3]


def _seg_dist(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    d = b - a
    t = float(np.clip((p - a) @ d / max(float(d @ d), 1e-12), 0.0, 1.0))
    return float(np.linalg.norm(p - (a + t * d)))


def _free_mask(centre: np.ndarray, radius: float, angles: np.ndarray, obstacles: tuple[Obstacle, ...],
               object_radius: float, cfg: LearningConfig) -> np.ndarray:
    ok = np.ones(len(angles), bool)
    if radius - object_radius < ROBOT_RADIUS + cfg.clearance:
        ok[:] = False
    for k, a in enumerate(angles):
        p = centre + radius * np.array([math.cos(a), math.sin(a)])
        for o in obstacles:
            q = np.array([o.x, o.y])
            if np.linalg.norm(p - q) < ROBOT_RADIUS + o.radius + cfg.clearance:
                ok[k] = False
                break
            if _seg_dist(q, p, centre) < o.radius + cfg.sight_margin and np.linalg.norm(q - centre) > 1e-6:
                ok[k] = False
                break
    return ok


def _longest_run(ok: np.ndarray) -> tuple[int, int]:
    """(start, length) of the longest circular run of True in ``ok``."""
    n = len(ok)
    if ok.all():
        return 0, n
    if not ok.any():
        return 0, 0
    start = int(np.flatnonzero(~ok)[0]) + 1  # begin right after a blocked sample
    best, run, run_start = (0, 0), 0, 0
    for i in range(n):
        j = (start + i) % n
        if ok[j]:
            if run == 0:
                run_start = j
            run += 1
            if run > best[1]:
                best = (run_start, run)
        else:
            run = 0
    return best


def min_orbit_radius(object_radius: float, object_height: float, camera_height: float, pitch_deg: float,
                     vfov_deg: float, cfg: LearningConfig) -> float:
    """Smallest radius at which the object's near face fits the vertical field of view and the depth range."""
    half = math.radians(vfov_deg / 2.0) * 0.92
    pitch = math.radians(pitch_deg)
    down, up = half + pitch, half - pitch  # angles below / above the horizon the camera sees
    need = [0.6]
    if down > 0.05:
        need.append(max(camera_height - 0.05, 0.0) / math.tan(down))
    if object_height > camera_height and up > 0.05:
        need.append((object_height - camera_height) / math.tan(up))
    return float(np.clip(max(need) + object_radius, cfg.min_radius, cfg.max_radius))


def plan_orbit(centre_xy, robot_xy, obstacles: tuple[Obstacle, ...], object_radius: float, object_height: float,
               camera_height: float, pitch_deg: float, vfov_deg: float, cfg: LearningConfig = LearningConfig()) -> OrbitPlan:
    """Radius and viewpoint bearings of the orbit (see the module docstring); driving order starts near the robot."""
    c = np.asarray(centre_xy, float)
    r0 = min_orbit_radius(object_radius, object_height, camera_height, pitch_deg, vfov_deg, cfg)
    samples = np.radians(np.arange(0.0, 360.0, 2.0))
    best = None
    for dr in cfg.radius_steps:
        R = min(r0 + dr, cfg.max_radius)
        ok = _free_mask(c, R, samples, obstacles, object_radius, cfg)
        start, length = _longest_run(ok)
        if best is None or length > best[2]:
            best = (R, start, length)
        if length * 2.0 >= cfg.min_arc_deg:
            break
    R, start, length = best
    n = cfg.n_views
    theta0 = math.atan2(robot_xy[1] - c[1], robot_xy[0] - c[0])
    approach: list[float] = []
    a0 = theta0
    if length == len(samples):  # the whole circle: start at the robot's bearing, go counter-clockwise
        arc = 360.0
        angles = [theta0 + 2 * math.pi * k / n for k in range(n)]
        approach = [theta0]
    elif length == 0:
        arc, angles = 0.0, []
    else:
        a0 = float(samples[start])
        span = math.radians(2.0 * (length - 1))
        arc = math.degrees(span)
        s0 = (theta0 - a0) % (2 * math.pi)  # the robot's bearing along the arc
        if s0 <= span:  # on the free arc: radially onto the circle, then along the arc to its nearer end
            s_first = 0.0 if s0 <= span / 2 else span
            steps = int(abs(s0 - s_first) / math.radians(15.0))
            approach = [a0 + s0 + (s_first - s0) * k / (steps + 1) for k in range(steps + 1)]
        else:  # in the gap: straight to the nearer end
            s_first = span if (s0 - span) < (2 * math.pi - s0) else 0.0
        sign = 1.0 if s_first == 0.0 else -1.0
        angles = [a0 + s_first + sign * span * k / max(n - 1, 1) for k in range(n)]
    return OrbitPlan(centre=(float(c[0]), float(c[1])), radius=float(R), angles=tuple(_wrap(a) for a in angles),
                     arc_deg=float(arc), obstacles=obstacles, object_radius=float(object_radius),
                     object_height=float(object_height), arc_start=_wrap(a0), approach=tuple(_wrap(a) for a in approach))


def _clear(p, q, obstacles: tuple[Obstacle, ...], centre: np.ndarray, object_radius: float, cfg: LearningConfig) -> bool:
    """The robot can drive straight from p to q: the segment keeps clear of the object and the obstacles."""
    p, q = np.asarray(p, float), np.asarray(q, float)
    if _seg_dist(centre, p, q) < object_radius + ROBOT_RADIUS + cfg.clearance:
        return False
    for o in obstacles:
        c, need = np.array([o.x, o.y]), o.radius + ROBOT_RADIUS + 0.5 * cfg.clearance
        if np.linalg.norm(p - c) < need:  # already that close (a bump marker): moving away must stay possible
            continue
        if _seg_dist(c, p, q) < need:
            return False
    return True


def _route(centre: np.ndarray, start, a: float, R: float, plan: OrbitPlan, obstacles: tuple[Obstacle, ...],
           cfg: LearningConfig) -> list[tuple[float, float]] | None:
    """Waypoints from ``start`` to the viewpoint at bearing ``a``, radius ``R``: straight when clear, else along a
    circle about the object (radius R, then wider, then narrower) in 15-degree steps; None when nothing is clear."""
    goal = (centre[0] + R * math.cos(a), centre[1] + R * math.sin(a))
    if _clear(start, goal, obstacles, centre, plan.object_radius, cfg):
        return [goal]
    b = math.atan2(start[1] - centre[1], start[0] - centre[0])
    for rr in (R, R + 0.5, R + 0.9, R - 0.3):
        if rr - plan.object_radius < ROBOT_RADIUS + cfg.clearance:
            continue
        for sweep in (_wrap(a - b), _wrap(a - b) - math.copysign(2 * math.pi, _wrap(a - b))):  # short way, long way
            n = max(1, int(abs(sweep) / math.radians(15.0)))
            pts = [(centre[0] + rr * math.cos(b + sweep * k / n), centre[1] + rr * math.sin(b + sweep * k / n))
                   for k in range(n + 1)] + [goal]
            path = [tuple(start)] + pts
            if all(_clear(path[k], path[k + 1], obstacles, centre, plan.object_radius, cfg) for k in range(len(path) - 1)):
                return pts
    return None


# --------------------------------------------------------------------------- driving
class _Driver:
    """Differential-drive moves on odometry: rotate in place, drive straight, face a point."""

    def __init__(self, sim: Simulation, cfg: LearningConfig, record: LearningRecord) -> None:
        self.sim, self.cfg, self.rec = sim, cfg, record

    def _step(self, v: float, w: float) -> bool:
        ok = self.sim.step(v, w, self.cfg.dt)
        self.rec.drive_s += self.cfg.dt
        self.rec.path.append(tuple(float(x) for x in self.sim.robot.pose))
        self.rec.odometry_path.append(tuple(float(x) for x in self.sim.robot.odometry))
        if not ok:
            self.rec.bumps += 1
            self.rec.bump_poses.append(tuple(float(x) for x in self.sim.robot.pose))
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
            err = _wrap(yaw - self.sim.robot.odometry[2])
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
            err = _wrap(math.atan2(dy, dx) - yaw)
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
    det = pipeline.detector.run(sf.frame.rgb)
    return tuple(tuple(float(v) for v in b) for b in det.boxes)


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


def target_cloud(sf: SimFrame, perception: Perception, purity_min: float = 0.5,
                 merge: bool = True) -> tuple[np.ndarray | None, bool]:
    """The selected target's points in the odometry frame (with its pieces, see
    :func:`pointcog.recognition_eval.object_cloud`) and whether it is the pointed object (ground truth)."""
    cand = perception.target_object
    if cand is None:
        return None, False
    pur, _ = candidate_purity(sf, cand, sf.truth.target_id)
    pts = object_cloud(perception.objects.candidates, perception.target.index, sf.frame.T_world_camera, merge)
    return pts.astype(np.float32), pur >= purity_min


# --------------------------------------------------------------------------- episodes
def recognition_episode(sim: Simulation, memory: ObjectsMemory | None = None, pipeline: Pipeline | None = None,
                        descriptor_config: DescriptorConfig = DescriptorConfig(), frame_index: int = 0,
                        boxes: str = "truth") -> RecognitionRecord:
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
        rec = memory.recognize(d.vector) if d.found else Recognition(found=False, reason=d.reason)
        ms["recognize"] = rec.ms
    return RecognitionRecord(True, correct, pts, rec, ms=ms)


def learn_by_orbit(sim: Simulation, memory: ObjectsMemory | None = None, name: str | None = None,
                   pipeline: Pipeline | None = None, descriptor_config: DescriptorConfig = DescriptorConfig(),
                   config: LearningConfig = LearningConfig(), force: bool = False, first_frame: int = 0,
                   boxes: str = "truth", start: tuple[SimFrame, Perception] | None = None,
                   on_view: Callable[[SimFrame], None] | None = None) -> LearningRecord:
    """The learning mode of the closed loop (module docstring); ``force`` learns even when recognised;
    ``start``: the first frame (rendered as ``first_frame``) and its perception, when already made;
    ``on_view``: called with every frame rendered at a viewpoint (a recorder, a viewer)."""
    cfg = config
    pipeline = pipeline or default_pipeline(boxes)
    ms: dict[str, float] = {}
    t0 = time.perf_counter()
    if start is None:
        sf = sim.render(first_frame)
        per = perceive(pipeline, sf, boxes)
        ms["perceive"] = (time.perf_counter() - t0) * 1e3
    else:
        sf, per = start
    cand = per.target_object
    if cand is None:
        return LearningRecord(False, False, reason=f"no target: {per.reason}", ms=ms)
    T = sf.frame.T_world_camera
    target_id = sf.truth.target_id
    pts0 = to_world(cand.points, T)
    whole = object_cloud(per.objects.candidates, per.target.index, T) if cfg.merge_pieces else pts0
    pur, _ = candidate_purity(sf, cand, target_id)
    rec = LearningRecord(True, pur >= 0.5, ms=ms)
    if memory is not None and memory.n_classes:
        d = descriptor_stage.run(whole, descriptor_config, up=UP)
        rec.recognised_before = memory.recognize(d.vector) if d.found else None
        if rec.recognised_before is not None and rec.recognised_before.found and not force:
            rec.reason = f"recognised as {rec.recognised_before.name or rec.recognised_before.class_id}: nothing to learn"
            return rec

    # obstacles: the other candidates and the person, in the odometry frame
    def disc(w: np.ndarray) -> tuple[np.ndarray, float]:
        cx = w[:, :2].mean(axis=0)
        return cx, max(0.1, 1.3 * float(np.percentile(np.linalg.norm(w[:, :2] - cx, axis=1), 95)))

    # candidates whose discs overlap the target's are pieces of it (an under-/over-segmented object):
    # they size the orbit but are no obstacles
    parts, others = [pts0], []
    tc, tr = disc(pts0)
    for c in per.objects.candidates:
        if c is cand:
            continue
        w = to_world(c.points, T)
        cx, r = disc(w)
        (parts if np.linalg.norm(cx - tc) < tr + r + cfg.part_margin - 0.15 else others).append((w, cx, r))
    allp = np.vstack([parts[0]] + [w for w, _, _ in parts[1:]])
    track = allp[:, :2].mean(axis=0)
    obj_r = max(0.12, 1.15 * float(np.percentile(np.linalg.norm(allp[:, :2] - track, axis=1), 95)))
    obstacles = [Obstacle(float(cx[0]), float(cx[1]), r, "object") for _, cx, r in others]
    hc = human_center(sf.frame, per.human_box) if per.human_box is not None else None
    if hc is not None:
        h = to_world(hc[None], T)[0]
        obstacles.append(Obstacle(float(h[0]), float(h[1]), cfg.person_radius, "person"))
    obj_h = float(np.percentile(allp[:, 2], 99))
    pose = sim.robot.odometry
    vfov = sim.intrinsics.fov_deg[1]
    plan = plan_orbit(track, pose[:2], tuple(obstacles), obj_r, obj_h, float(T[2, 3]), sim.robot.camera_pitch_deg, vfov, cfg)
    rec.plan = plan
    if not plan.angles:
        rec.reason = "no free orbit around the object"
        return rec

    drv = _Driver(sim, cfg, rec)
    gate = max(cfg.gate, cfg.gate_factor * obj_r)
    chosen: list[np.ndarray] = [track.copy()]
    seg_ms, drive_ms = 0.0, 0.0
    # approach: radially onto the circle at the robot's bearing when that lies on the free arc, then along it
    t = time.perf_counter()
    for a in plan.approach:
        if not drv.drive_to((plan.centre[0] + plan.radius * math.cos(a), plan.centre[1] + plan.radius * math.sin(a))):
            drv.back_off()
    drive_ms += (time.perf_counter() - t) * 1e3

    known = list(obstacles)
    # the sweep, then (when viewpoints were skipped) a way back through the midpoints between them
    n_plan = len(plan.angles)
    mids = [plan.angles[k] + 0.5 * _wrap(plan.angles[k + 1] - plan.angles[k]) for k in range(n_plan - 1)][::-1]
    angles = list(plan.angles) + mids
    for i in range(len(angles)):
        if i >= n_plan and len(rec.views) >= cfg.n_views:
            break
        t = time.perf_counter()
        # an obstacle seen on the way blocks this viewpoint: step out (or in) along the bearing, else skip it
        R = next((plan.radius + dr for dr in (0.0, 0.3, 0.6, -0.2)
                  if plan.radius + dr <= cfg.max_radius + 0.6 and _free_mask(
                      np.asarray(plan.centre), plan.radius + dr, np.array([angles[i]]), tuple(known), plan.object_radius, cfg)[0]),
                 None)
        if R is None:
            rec.skipped.append(i)
            rec.blocked.append(i)
            continue
        a = angles[i]
        ok = True
        # the straight line to the viewpoint must keep clear of the object and of every obstacle seen so
        # far; else go round along a circle (the orbit's, or a wider/narrower one) whose points are free
        route = _route(np.asarray(plan.centre), sim.robot.odometry[:2], a, R, plan, tuple(known), cfg)
        if route is None:
            rec.skipped.append(i)
            rec.blocked.append(i)
            continue
        for via in route:
            if not drv.drive_to(via):
                drv.back_off()
                break
        ok = drv.drive_to((plan.centre[0] + R * math.cos(a), plan.centre[1] + R * math.sin(a)))
        if ok:
            centre = np.mean(chosen, axis=0)
            ok = drv.face(centre)
        drive_ms += (time.perf_counter() - t) * 1e3
        if not ok:
            rec.skipped.append(i)
            bx, by, byaw = sim.robot.odometry  # something unseen is right ahead: remember it as an obstacle
            known.append(Obstacle(bx + (ROBOT_RADIUS + 0.15) * math.cos(byaw), by + (ROBOT_RADIUS + 0.15) * math.sin(byaw),
                                  0.15, "bump"))
            drv.back_off()
            continue
        t = time.perf_counter()
        view = sim.render(first_frame + 1 + i)
        if on_view is not None:
            on_view(view)
        objs = objects_stage.run(view.frame, cfg.objects, exclude=view_boxes(view, pipeline, boxes))
        Tv = view.frame.T_world_camera
        best, best_d, best_w = None, math.inf, None
        centre = np.mean(chosen, axis=0)
        for c in objs.candidates:
            w = to_world(c.points, Tv)
            dd = float(np.linalg.norm(w[:, :2].mean(axis=0) - centre))
            if dd < best_d:
                best, best_d, best_w = c, dd, w
        seg_ms += (time.perf_counter() - t) * 1e3
        for c in objs.candidates:  # obstacles seen from here (new ones only)
            if c is best and best_d <= gate:
                continue
            w = to_world(c.points, Tv)
            cx, r = disc(w)
            if np.linalg.norm(cx - centre) < plan.object_radius + r + cfg.part_margin - 0.15:  # a piece of the target
                continue
            if all(math.hypot(cx[0] - o.x, cx[1] - o.y) > max(0.3, o.radius) for o in known):
                known.append(Obstacle(float(cx[0]), float(cx[1]), r, "object"))
        if best is None or best_d > gate:
            rec.skipped.append(i)
            continue
        if cfg.merge_pieces:
            best_w = object_cloud(objs.candidates, next(k for k, c in enumerate(objs.candidates) if c is best), Tv)
        chosen.append(best_w[:, :2].mean(axis=0))
        pur, cov = candidate_purity(view, best, target_id)
        cam = Tv[:3, 3]
        true_c = _object_centre(view, target_id) if target_id is not None else np.r_[centre, 0.0]
        Ttrue = view.truth.T_world_camera[:3, 3]
        rec.views.append(OrbitView(
            index=i, frame_index=first_frame + 1 + i,
            angle_deg=math.degrees(math.atan2(cam[1] - centre[1], cam[0] - centre[0])),
            true_angle_deg=math.degrees(math.atan2(Ttrue[1] - true_c[1], Ttrue[0] - true_c[0])),
            robot_pose=tuple(float(x) for x in sim.robot.pose), odometry=tuple(float(x) for x in sim.robot.odometry),
            points_world=best_w.astype(np.float32), n_points=len(best_w), distance=best_d, purity=pur, coverage=cov))
    ms["drive"], ms["segment"] = drive_ms, seg_ms
    rec.obstacles_seen = known

    t = time.perf_counter()
    X, _ = _describe(rec.clouds, descriptor_config)
    ms["descriptors"] = (time.perf_counter() - t) * 1e3
    rec.descriptors = X
    if len(X) < 2:
        rec.reason = f"only {len(X)} views collected"
        return rec
    if memory is not None:
        t = time.perf_counter()
        rec.class_id = memory.learn(X, name=name)
        ms["learn"] = (time.perf_counter() - t) * 1e3
        rec.learned = True
    rec.success = len(rec.views) >= max(2, cfg.n_views // 2)
    if not rec.success:
        rec.reason = f"only {len(rec.views)} of {cfg.n_views} views collected"
    return rec
