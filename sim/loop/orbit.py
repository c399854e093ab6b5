"""The orbit around a pointed object: planning its viewpoints and following them.

One geometry for both robots that learn by orbit, the closed loop (:func:`sim.loop.learning.learn_by_orbit`,
continuous (v, omega) on :class:`sim.world.simulation.Simulation`) and the env policy
(:class:`sim.envs.policy.PointAndLearnBaseline`, the env's discrete actions):

* :func:`object_layout`: the target's floor disc, its pieces (candidates whose discs overlap it) and
  the obstacle discs (the other candidates, the person), in the odometry frame;
* :func:`plan_orbit`: the radius that keeps the whole object in the camera's vertical field of view
  (:func:`min_orbit_radius`) and the longest arc of that circle (or a wider one) whose viewpoints
  keep clear of every obstacle and of the room's walls and see the object unblocked; N_s
  viewpoints spread along it, in driving order from the robot's side;
* :class:`OrbitFollower`: the legs to drive, one per viewpoint (the approach onto the circle, the
  sweep, then a way back through the midpoints when viewpoints were skipped): a viewpoint that an
  obstacle seen on the way blocks moves out (or in) along its bearing, or is skipped; the path to it
  goes straight when clear, else round the object on a circle, else first beside the obstacle in
  the way (:func:`route`; the approach too); bumps and objects seen
  from the viewpoints become obstacles; the tracked object position is the mean of the chosen views'
  centroids.

The robot knows the room it stands in (its walls are a map, :class:`RoomBounds`); everything else
comes from perception. Lengths in metres, angles in radians unless named ``_deg``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from pointcog.objects import ObjectsConfig
from pointcog.types import Ray
from sim.scene.spec import HUMAN_RADIUS, ROBOT_RADIUS

UP = np.array([0.0, 0.0, 1.0])
BUMP_RADIUS = 0.15  # the disc an unseen obstacle met by the bumper is remembered as
PIECE_SLACK = 0.15  # part_margin minus this is the gap under which two discs are one object's pieces


@dataclass(frozen=True)
class LearningConfig:
    """Orbit planning and driving (metres, seconds, radians unless named _deg).

    n_views: N_s viewpoints (the thesis uses 18-28). min_radius / max_radius: orbit radius
    limits; radius_steps: larger radii tried when the first leaves too short a free arc;
    min_arc_deg: an arc at least this long is accepted at once. clearance: margin between
    the robot's footprint and an obstacle disc or a wall; person_radius: the person's disc;
    sight_margin: a sightline closer than this to an obstacle disc counts as blocked.
    gate: largest distance (xy) between a candidate's centroid and the tracked position
    (at least ``gate_factor`` x the object's radius). v_max / omega_max: drive limits;
    dt: control period; reach / face_tol_deg: waypoint and heading tolerances. step_out: radius
    offsets tried, in order, for a viewpoint that an obstacle seen on the way blocks.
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
    step_out: tuple[float, ...] = (0.0, 0.3, 0.6, -0.2)
    objects: ObjectsConfig = ObjectsConfig()
    ray_check_views: int | None = 2  # views whose ray choice is another object that stop the learning (None: never)
    retarget: bool = True  # then orbit the object the ray chose instead (once), rather than learn nothing

    def __post_init__(self) -> None:
        if self.ray_check_views is not None and self.ray_check_views < 1:
            raise ValueError(f"LearningConfig.ray_check_views must be >= 1 or None, got {self.ray_check_views!r}")
        if not 2 <= self.n_views <= 200:
            raise ValueError(f"LearningConfig.n_views must be in [2, 200], got {self.n_views}")
        if not 0 < self.min_radius <= self.max_radius:
            raise ValueError("LearningConfig needs 0 < min_radius <= max_radius")


@dataclass(frozen=True)
class Obstacle:
    x: float
    y: float
    radius: float
    kind: str  # "object", "person" or "bump"


@dataclass(frozen=True)
class RoomBounds:
    """The room's floor as an axis-aligned rectangle in the odometry frame (the walls' inner faces)."""

    x_min: float
    y_min: float
    x_max: float
    y_max: float

    @classmethod
    def from_size(cls, size: tuple[float, float]) -> RoomBounds:
        """A room of ``size`` (x, y) centred on the origin, as :class:`sim.world.simulation.Simulation` builds it."""
        sx, sy = float(size[0]), float(size[1])
        if not (sx > 0 and sy > 0):
            raise ValueError(f"room size must be positive, got {size}")
        return cls(-sx / 2, -sy / 2, sx / 2, sy / 2)

    def inside(self, xy: np.ndarray, margin: float) -> np.ndarray:
        """Which of the points (..., 2) lie at least ``margin`` from every wall."""
        p = np.asarray(xy, float)
        return (
            (p[..., 0] >= self.x_min + margin)
            & (p[..., 0] <= self.x_max - margin)
            & (p[..., 1] >= self.y_min + margin)
            & (p[..., 1] <= self.y_max - margin)
        )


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
    room: RoomBounds | None = None  # the walls the viewpoints keep clear of

    def point(self, angle: float, radius: float | None = None) -> tuple[float, float]:
        """The point at ``angle`` on the orbit circle (or on the circle of ``radius`` about the same centre)."""
        r = self.radius if radius is None else radius
        return (self.centre[0] + r * math.cos(angle), self.centre[1] + r * math.sin(angle))

    def waypoint(self, i: int) -> tuple[float, float]:
        return self.point(self.angles[i])


@dataclass(frozen=True)
class ObjectLayout:
    """The pointed object and its surroundings on the floor (odometry frame)."""

    track: tuple[float, float]  # the object's floor centroid, its pieces included
    radius: float  # its floor disc
    height: float  # its top (99th percentile of z)
    obstacles: tuple[Obstacle, ...]


# --------------------------------------------------------------------------- small geometry
def wrap(a: float) -> float:
    """The angle in [-pi, pi)."""
    return (a + math.pi) % (2 * math.pi) - math.pi


def angular_coverage_deg(angles_deg: list[float]) -> float:
    """360 minus the largest gap between sorted bearings (0 for fewer than two)."""
    if len(angles_deg) < 2:
        return 0.0
    a = np.sort(np.mod(np.asarray(angles_deg, float), 360.0))
    gaps = np.diff(np.r_[a, a[0] + 360.0])
    return float(360.0 - gaps.max())


def to_world(points: np.ndarray, T: np.ndarray) -> np.ndarray:
    """Camera-frame points (N, 3) in the frame of the 4x4 pose ``T``."""
    return np.asarray(points, np.float64) @ T[:3, :3].T + T[:3, 3]


def camera_pitch_deg(T_world_camera: np.ndarray) -> float:
    """How far the camera's optical axis points below the horizon (degrees, positive = down)."""
    return -math.degrees(math.asin(float(np.clip(T_world_camera[2, 2], -1.0, 1.0))))


def disc(points: np.ndarray) -> tuple[np.ndarray, float]:
    """Floor centre and radius (1.3 x the 95th-percentile distance, at least 0.1 m) of a cloud."""
    cx = points[:, :2].mean(axis=0)
    return cx, max(0.1, 1.3 * float(np.percentile(np.linalg.norm(points[:, :2] - cx, axis=1), 95)))


def is_piece(distance: float, object_radius: float, radius: float, cfg: LearningConfig) -> bool:
    """A disc of ``radius`` whose centre lies ``distance`` from the object's is a piece of the object."""
    return distance < object_radius + radius + cfg.part_margin - PIECE_SLACK


def _seg_dist(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    d = b - a
    t = float(np.clip((p - a) @ d / max(float(d @ d), 1e-12), 0.0, 1.0))
    return float(np.linalg.norm(p - (a + t * d)))


def wall_margin(cfg: LearningConfig) -> float:
    """How far the robot's centre keeps from a wall."""
    return ROBOT_RADIUS + cfg.clearance


# --------------------------------------------------------------------------- the object and its surroundings
def object_layout(target: np.ndarray, others: list[np.ndarray], person_xy: np.ndarray | None, cfg: LearningConfig) -> ObjectLayout:
    """The target's disc and obstacles from the target candidate's cloud, the other candidates' clouds
    (odometry frame) and the person's floor position: a candidate whose disc overlaps the target's is
    a piece of it (an over-segmented object), which sizes the orbit and is no obstacle."""
    tc, tr = disc(target)
    parts, obstacles = [target], []
    for w in others:
        cx, r = disc(w)
        if is_piece(float(np.linalg.norm(cx - tc)), tr, r, cfg):
            parts.append(w)
        else:
            obstacles.append(Obstacle(float(cx[0]), float(cx[1]), r, "object"))
    allp = np.vstack(parts)
    track = allp[:, :2].mean(axis=0)
    radius = max(0.12, 1.15 * float(np.percentile(np.linalg.norm(allp[:, :2] - track, axis=1), 95)))
    if person_xy is not None:
        obstacles.append(Obstacle(float(person_xy[0]), float(person_xy[1]), cfg.person_radius, "person"))
    return ObjectLayout((float(track[0]), float(track[1])), radius, float(np.percentile(allp[:, 2], 99)), tuple(obstacles))


def tracking_gate(plan: OrbitPlan, cfg: LearningConfig, gate: float | None = None) -> float:
    """Largest distance (xy) between a view's candidate and the tracked position that still counts as the
    object: ``gate`` (default ``cfg.gate``), at least ``cfg.gate_factor`` x the planned object's radius."""
    return max(cfg.gate if gate is None else gate, cfg.gate_factor * plan.object_radius)


def nearest_candidate(clouds: list[np.ndarray], track: np.ndarray) -> tuple[int | None, float]:
    """Index of the cloud (odometry frame) whose floor centroid lies nearest ``track``, and that distance."""
    if not clouds:
        return None, math.inf
    d = [float(np.linalg.norm(w[:, :2].mean(axis=0) - track)) for w in clouds]
    k = int(np.argmin(d))
    return k, d[k]


@dataclass(frozen=True)
class _Cloud:
    points: np.ndarray


def ray_prefers_other(clouds: list[np.ndarray], best: int, ray: Ray, track: np.ndarray, gate: float) -> int | None:
    """The cloud (odometry frame) that the first frame's pointing ray (``ray``, odometry frame) selects from
    this view by ray likelihood, where that is not ``best`` and lies farther than ``gate`` from the tracked
    position (another object, not a piece of this one), else None. An object the ray passed over to a spot
    hidden behind it in the first view is seen for what it is from the side: the hidden one is on the ray."""
    from pointcog import target as target_stage

    sel = target_stage.run(ray, [_Cloud(c) for c in clouds], config=target_stage.TargetConfig(method="ray-likelihood"))
    if not sel.found or sel.index is None or sel.index == best:
        return None
    if float(np.linalg.norm(clouds[sel.index][:, :2].mean(axis=0) - track)) <= gate:
        return None
    return sel.index


def seen_obstacles(
    clouds: list[np.ndarray], target: int | None, track: np.ndarray, object_radius: float, known: list[Obstacle], cfg: LearningConfig
) -> list[Obstacle]:
    """Obstacles seen in a view that are new: every cloud but the target's (``target``, None when the
    view missed it) and the object's pieces, farther than 0.3 m (or its radius) from a known obstacle."""
    new: list[Obstacle] = []
    for k, w in enumerate(clouds):
        if k == target:
            continue
        cx, r = disc(w)
        if is_piece(float(np.linalg.norm(cx - track)), object_radius, r, cfg):
            continue
        if all(math.hypot(cx[0] - o.x, cx[1] - o.y) > max(0.3, o.radius) for o in known + new):
            new.append(Obstacle(float(cx[0]), float(cx[1]), r, "object"))
    return new


def bump_obstacle(x: float, y: float, yaw: float, ahead: float = 1.0) -> Obstacle:
    """Something unseen right ahead (``ahead`` = 1) or behind (-1) of the robot at (x, y, yaw)."""
    d = ahead * (ROBOT_RADIUS + BUMP_RADIUS)
    return Obstacle(x + d * math.cos(yaw), y + d * math.sin(yaw), BUMP_RADIUS, "bump")


# --------------------------------------------------------------------------- planning
def free_mask(
    centre: np.ndarray,
    radius: float,
    angles: np.ndarray,
    obstacles: tuple[Obstacle, ...],
    object_radius: float,
    cfg: LearningConfig,
    room: RoomBounds | None = None,
) -> np.ndarray:
    """Which viewpoints (bearings ``angles`` on the circle) keep clear of the object, the obstacles and
    the walls, with an unblocked sightline to the centre."""
    a = np.asarray(angles, float)
    pts = np.asarray(centre, float) + radius * np.stack([np.cos(a), np.sin(a)], axis=-1)
    ok = np.full(len(a), radius - object_radius >= ROBOT_RADIUS + cfg.clearance)
    if room is not None:
        ok &= room.inside(pts, wall_margin(cfg))
    c = np.asarray(centre, float)
    for o in obstacles:
        q = np.array([o.x, o.y])
        near = np.linalg.norm(pts - q, axis=1) < ROBOT_RADIUS + o.radius + cfg.clearance
        ok &= ~near
        if np.linalg.norm(q - c) > 1e-6:  # the obstacle between the viewpoint and the object
            d = c - pts
            t = np.clip(((q - pts) * d).sum(axis=1) / np.maximum((d * d).sum(axis=1), 1e-12), 0.0, 1.0)
            ok &= np.linalg.norm(pts + t[:, None] * d - q, axis=1) >= o.radius + cfg.sight_margin
    return ok


def longest_run(ok: np.ndarray) -> tuple[int, int]:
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


def min_orbit_radius(
    object_radius: float, object_height: float, camera_height: float, pitch_deg: float, vfov_deg: float, cfg: LearningConfig
) -> float:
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


def _choose_arc(
    c: np.ndarray,
    r0: float,
    obstacles: tuple[Obstacle, ...],
    object_radius: float,
    cfg: LearningConfig,
    room: RoomBounds | None,
    samples: np.ndarray,
) -> tuple[float, int, int]:
    """(radius, first sample, number of samples) of the longest free arc over the radii tried."""
    best = None
    for dr in cfg.radius_steps:
        R = min(r0 + dr, cfg.max_radius)
        start, length = longest_run(free_mask(c, R, samples, obstacles, object_radius, cfg, room))
        if best is None or length > best[2]:
            best = (R, start, length)
        if length * 2.0 >= cfg.min_arc_deg:
            break
    assert best is not None
    return best


def plan_orbit(
    centre_xy,
    robot_xy,
    obstacles: tuple[Obstacle, ...],
    object_radius: float,
    object_height: float,
    camera_height: float,
    pitch_deg: float,
    vfov_deg: float,
    cfg: LearningConfig = LearningConfig(),
    room: RoomBounds | None = None,
) -> OrbitPlan:
    """Radius and viewpoint bearings of the orbit (module docstring); driving order starts near the robot.
    With ``room`` every viewpoint keeps the robot's radius plus ``cfg.clearance`` from the walls."""
    c = np.asarray(centre_xy, float)
    r0 = min_orbit_radius(object_radius, object_height, camera_height, pitch_deg, vfov_deg, cfg)
    samples = np.radians(np.arange(0.0, 360.0, 2.0))
    R, start, length = _choose_arc(c, r0, obstacles, object_radius, cfg, room, samples)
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
    return OrbitPlan(
        centre=(float(c[0]), float(c[1])),
        radius=float(R),
        angles=tuple(wrap(a) for a in angles),
        arc_deg=float(arc),
        obstacles=obstacles,
        object_radius=float(object_radius),
        object_height=float(object_height),
        arc_start=wrap(a0),
        approach=tuple(wrap(a) for a in approach),
        room=room,
    )


# --------------------------------------------------------------------------- following
def clear_path(
    p, q, obstacles: tuple[Obstacle, ...], centre: np.ndarray, object_radius: float, cfg: LearningConfig, room: RoomBounds | None = None
) -> bool:
    """The robot can drive straight from p to q: the segment keeps clear of the object, the obstacles and
    (its end inside the room) the walls."""
    p, q = np.asarray(p, float), np.asarray(q, float)
    if room is not None and not room.inside(q, ROBOT_RADIUS):
        return False
    if _seg_dist(centre, p, q) < object_radius + ROBOT_RADIUS + cfg.clearance:
        return False
    for o in obstacles:
        c, need = np.array([o.x, o.y]), o.radius + ROBOT_RADIUS + 0.5 * cfg.clearance
        if np.linalg.norm(p - c) < need:  # already that close (a bump marker): moving away must stay possible
            continue
        if _seg_dist(c, p, q) < need:
            return False
    return True


def _around(
    start, a: float, R: float, plan: OrbitPlan, obstacles: tuple[Obstacle, ...], cfg: LearningConfig, long_way: bool
) -> list[tuple[float, float]] | None:
    """Straight to the viewpoint, else along a circle about the object (radius R, wider, narrower), the
    short way round (or with ``long_way`` the long way)."""
    centre = np.asarray(plan.centre, float)
    goal = plan.point(a, R)
    if clear_path(start, goal, obstacles, centre, plan.object_radius, cfg, plan.room):
        return [goal]
    b = math.atan2(start[1] - centre[1], start[0] - centre[0])
    short = wrap(a - b)
    for rr in (R, R + 0.5, R + 0.9, R - 0.3):
        if rr - plan.object_radius < ROBOT_RADIUS + cfg.clearance:
            continue
        for sweep in (short - math.copysign(2 * math.pi, short),) if long_way else (short,):
            n = max(1, int(abs(sweep) / math.radians(15.0)))
            pts = [plan.point(b + sweep * k / n, rr) for k in range(n + 1)] + [goal]
            path = [tuple(start)] + pts
            if all(clear_path(path[k], path[k + 1], obstacles, centre, plan.object_radius, cfg, plan.room) for k in range(len(path) - 1)):
                return pts
    return None


def _first_in_way(start, goal, obstacles: tuple[Obstacle, ...], plan: OrbitPlan, cfg: LearningConfig) -> tuple[np.ndarray, float] | None:
    """Centre and needed clearance of the first disc (an obstacle or the object) that the straight way
    from ``start`` to ``goal`` touches; None when nothing is in the way."""
    a, b = np.asarray(start, float), np.asarray(goal, float)
    ab = b - a
    L2 = max(float(ab @ ab), 1e-12)
    discs = [(np.array([o.x, o.y]), o.radius + ROBOT_RADIUS + 0.5 * cfg.clearance) for o in obstacles]
    discs.append((np.asarray(plan.centre, float), plan.object_radius + ROBOT_RADIUS + cfg.clearance))
    hits = []
    for c, need in discs:
        t = float(np.clip((c - a) @ ab / L2, 0.0, 1.0))
        if np.linalg.norm(c - (a + t * ab)) < need <= np.linalg.norm(c - a):
            hits.append((t, c, need))
    if not hits:
        return None
    _, c, need = min(hits, key=lambda h: h[0])
    return c, need


def sidesteps(start, goal, obstacles: tuple[Obstacle, ...], plan: OrbitPlan, cfg: LearningConfig) -> list[list[tuple[float, float]]]:
    """Ways round the first disc in the way from ``start`` to ``goal``, one per side (the side away from
    the disc's centre first): the tangent point of a circle 0.15 m outside the needed clearance, then
    points 30 degrees apart on it."""
    hit = _first_in_way(start, goal, obstacles, plan, cfg)
    if hit is None:
        return []
    c, need = hit
    a, b = np.asarray(start, float), np.asarray(goal, float)
    r = need + 0.15
    d = float(np.linalg.norm(a - c))
    base = math.atan2(a[1] - c[1], a[0] - c[0])
    tangent = math.acos(min(1.0, r / max(d, r)))
    ab, ac = b - a, c - a
    first = -1.0 if ab[0] * ac[1] - ab[1] * ac[0] > 0 else 1.0  # the disc left of the way: pass it on the right
    return [
        [
            (
                float(c[0] + r * math.cos(base + side * (tangent + k * math.radians(30.0)))),
                float(c[1] + r * math.sin(base + side * (tangent + k * math.radians(30.0)))),
            )
            for k in range(4)
        ]
        for side in (first, -first)
    ]


def route(
    start, a: float, R: float, plan: OrbitPlan, obstacles: tuple[Obstacle, ...], cfg: LearningConfig
) -> list[tuple[float, float]] | None:
    """Waypoints from ``start`` to the viewpoint at bearing ``a``, radius ``R`` (the last one): straight when
    clear, else the short way along a circle about the object (radius R, then wider, then narrower) in
    15-degree steps, else first round the obstacle in the way (:func:`sidesteps`), else the long way
    round; None when nothing is clear."""
    path = _around(start, a, R, plan, obstacles, cfg, long_way=False)
    if path is not None:
        return path
    centre = np.asarray(plan.centre, float)
    for way in sidesteps(start, plan.point(a, R), obstacles, plan, cfg):
        prev: tuple[float, float] = (float(start[0]), float(start[1]))
        for k, p in enumerate(way):
            if not clear_path(prev, p, obstacles, centre, plan.object_radius, cfg, plan.room):
                break
            rest = _around(p, a, R, plan, obstacles, cfg, long_way=False)
            if rest is not None:
                return way[: k + 1] + rest
            prev = p
    return _around(start, a, R, plan, obstacles, cfg, long_way=True)


def viewpoint_radius(plan: OrbitPlan, a: float, known: tuple[Obstacle, ...], cfg: LearningConfig) -> float | None:
    """The radius to take the viewpoint at bearing ``a`` from: the orbit's, else stepped out (or in) along the
    bearing when an obstacle seen on the way blocks it; None when every step is blocked."""
    centre = np.asarray(plan.centre, float)
    for dr in cfg.step_out:
        R = plan.radius + dr
        if R <= cfg.max_radius + 0.6 and free_mask(centre, R, np.array([a]), known, plan.object_radius, cfg, plan.room)[0]:
            return R
    return None


@dataclass(frozen=True)
class Leg:
    """One move of the orbit: drive through ``path`` (its last point the goal), then take a view there
    when ``capture``. ``index``: the viewpoint (plan order, then the way back); -1 on the approach."""

    index: int
    path: tuple[tuple[float, float], ...]
    capture: bool

    @property
    def goal(self) -> tuple[float, float]:
        return self.path[-1]


@dataclass
class OrbitFollower:
    """The legs of an orbit, planned one at a time from where the robot stands (module docstring).

    ``way_back``: after the sweep, go back through the midpoints between the viewpoints until
    ``plan``'s N_s views are collected. ``track_weight``: None tracks the object at the mean of the
    chosen centroids, a weight w at their running blend (each new one weighs w). ``known``: the
    obstacles so far; ``chosen``: the floor centroids of the views' target (the first one the plan's centre)."""

    plan: OrbitPlan
    cfg: LearningConfig
    way_back: bool = True
    track_weight: float | None = None
    known: list[Obstacle] = field(default_factory=list)
    chosen: list[np.ndarray] = field(default_factory=list)
    skipped: list[int] = field(default_factory=list)
    blocked: list[int] = field(default_factory=list)
    _approach: list[float] = field(default_factory=list, init=False, repr=False)
    _angles: list[float] = field(default_factory=list, init=False, repr=False)
    _next: int = field(default=0, init=False, repr=False)

    def __post_init__(self) -> None:
        p = self.plan
        if not self.known:
            self.known = list(p.obstacles)
        if not self.chosen:
            self.chosen = [np.asarray(p.centre, float)]
        self._approach = list(p.approach)
        n = len(p.angles)
        mids = [p.angles[k] + 0.5 * wrap(p.angles[k + 1] - p.angles[k]) for k in range(n - 1)][::-1]
        self._angles = list(p.angles) + (mids if self.way_back else [])

    @property
    def track(self) -> np.ndarray:
        """The tracked object position (xy): the mean (or the running blend) of the chosen centroids."""
        if self.track_weight is None:
            return np.mean(self.chosen, axis=0)
        t = self.chosen[0]
        for c in self.chosen[1:]:
            t = (1.0 - self.track_weight) * t + self.track_weight * c
        return t

    def next_leg(self, start: tuple[float, float], views: int) -> Leg | None:
        """The next move from ``start`` with ``views`` views collected so far; None when the orbit is done."""
        if self._approach:  # onto the circle: routed when the straight way is blocked, else driven as it is
            a = self._approach.pop(0)
            path = route(start, a, self.plan.radius, self.plan, tuple(self.known), self.cfg)
            return Leg(-1, tuple(path) if path is not None else (self.plan.point(a),), False)
        while self._next < len(self._angles):
            i = self._next
            self._next += 1
            if i >= len(self.plan.angles) and views >= self.cfg.n_views:
                return None
            legpath = self.reroute(i, start)
            if legpath is not None:
                return Leg(i, legpath, True)
        return None

    def reroute(self, i: int, start: tuple[float, float]) -> tuple[tuple[float, float], ...] | None:
        """The path from ``start`` to viewpoint ``i`` past the obstacles known now; None (and the
        viewpoint skipped as blocked) when there is none."""
        a = self._angles[i]
        R = viewpoint_radius(self.plan, a, tuple(self.known), self.cfg)
        path = None if R is None else route(start, a, R, self.plan, tuple(self.known), self.cfg)
        if path is None:
            self.skipped.append(i)
            self.blocked.append(i)
            return None
        return tuple(path)

    def skip(self, leg: Leg) -> None:
        """The leg's viewpoint was not reached, or showed no target."""
        if leg.capture:
            self.skipped.append(leg.index)

    def bumped(self, x: float, y: float, yaw: float, ahead: float = 1.0) -> None:
        """The bumper hit something unseen ahead (or behind): remember it as an obstacle."""
        self.known.append(bump_obstacle(x, y, yaw, ahead))

    def saw(self, clouds: list[np.ndarray], target: int | None) -> None:
        """A view's clouds (odometry frame): the new obstacles among them join the known ones."""
        self.known += seen_obstacles(clouds, target, self.track, self.plan.object_radius, self.known, self.cfg)

    def chose(self, centroid: np.ndarray) -> None:
        """A view's target lies at ``centroid`` (xy): it moves the tracked position."""
        self.chosen.append(np.asarray(centroid, float)[:2])
