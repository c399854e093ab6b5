"""Seeded random scenes: a person gesturing at floor objects, seen by the robot from a chosen distance band.

``sample_scene(seed, index, config)`` draws one valid :class:`~sim.scene.spec.Scene`
(room, light, person, objects, robot) from ``sim.rng.stream(seed, "scene", index, ...)``
only, so a data set is reproducible scene by scene and in any order. The hand is
placed in the requested distance band (Table 2.6) and in view *without
rendering*: the person is posed exactly as :class:`sim.world.simulation.Simulation`
poses them (same streams, same target point), the robot is put at the drawn
distance from the palm and the palm is projected into the Kinect image.
Everything the sampler draws is written into the scene, so its YAML file
reproduces it.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from functools import lru_cache

import numpy as np

from pointcog.types import BANDS, MAX_BYSTANDERS, Intrinsics, band_of
from sim.body.mannequin import _SKIN as _HUMAN_SKIN
from sim.body.mannequin import GESTURES, POINTING_GESTURES, HumanParams
from sim.body.posing import pose_person
from sim.errors import SimError
from sim.rng import stream
from sim.scene.spec import CLEARANCE, HUMAN_RADIUS, ROBOT_RADIUS, HumanSpec, ObjectSpec, RobotSpec, RoomSpec, Scene, SensorSpec
from sim.sensor.render import Lamp, Lighting
from sim.world.distractors import CLUTTER_KINDS, SHADE
from sim.world.objects import CLASSES, DISTRACTORS, max_footprint_radius, object_pose, scene_object
from sim.world.parts import hsv_to_rgb
from sim.world.robot import camera_offset

Color = tuple[float, float, float]
KINECT_RANGE = (0.5, 4.5)  # m, depth along the optical axis
PITCH_RANGE = (-25.0, 5.0)  # deg, positive = looking down
FACING_SHARE = 0.15  # scenes where the person faces the robot (and points towards it), on top of chance
FACING_DEG = 25.0
_LAYOUT_TRIES = 40  # person + target layouts per scene (each poses the person: ~20-30 ms)
_ROBOT_TRIES = 80  # robot placements per layout (cheap)
_BAND_MARGIN = 0.03  # m kept from the band edges
_HIGH_HAND = ("open-palm", "wave", "ok")


def _ordered(name: str, r: tuple[float, float], lo: float, hi: float) -> None:
    if len(r) != 2 or not all(isinstance(v, (int, float)) and math.isfinite(v) for v in r):
        raise ValueError(f"SamplerConfig.{name} must be two finite numbers, got {r!r}")
    if not (lo <= r[0] <= r[1] <= hi):
        raise ValueError(f"SamplerConfig.{name} must be an ordered range within [{lo}, {hi}], got {r!r}")


def _colors(name: str, cs: tuple[Color, ...] | None) -> None:
    if cs is None:
        return
    if len(cs) == 0:
        raise ValueError(f"SamplerConfig.{name} must be None or a non-empty tuple of RGB colours")
    for c in cs:
        if len(c) != 3 or not all(isinstance(v, (int, float)) and 0.0 <= v <= 1.0 for v in c):
            raise ValueError(f"SamplerConfig.{name}: colour {c!r} is not 3 values in [0, 1]")


@dataclass(frozen=True)
class SamplerConfig:
    """What to randomise and within which ranges (a held-out set may use ranges training did not cover)."""

    bands: tuple[str, ...] = ("close", "mid", "far")
    band_weights: tuple[float, ...] | None = None  # None = equal; the thesis mix is (41, 169, 77)
    pointing_ratio: float = 0.7
    pointing_gestures: tuple[str, ...] = POINTING_GESTURES
    other_gestures: tuple[str, ...] = ("open-palm", "fist", "thumbs-up", "ok", "wave", "relaxed")
    min_objects: int = 1
    max_objects: int = 8
    classes: tuple[str, ...] = CLASSES
    profile: str = "kinect"
    skin_tones: tuple[Color, ...] | None = None  # None = the human model's own range
    height_range: tuple[float, float] = (1.55, 1.95)
    build_range: tuple[float, float] = (0.85, 1.2)
    clothes_value_range: tuple[float, float] = (0.1, 0.95)  # HSV value of shirt and trousers
    clothes_saturation_range: tuple[float, float] = (0.05, 0.8)
    ambient_range: tuple[float, float] = (0.2, 0.6)
    sun_intensity_range: tuple[float, float] = (1.5, 5.0)
    wrist_deviation_max_deg: float = 20.0
    elbow_flex_range: tuple[float, float] = (0.0, 30.0)
    room_size_range: tuple[float, float] = (8.0, 12.0)
    object_scale_range: tuple[float, float] = (0.85, 1.15)
    target_distance_range: tuple[float, float] = (0.8, 2.5)  # person centre to target centre, m
    floor_colors: tuple[Color, ...] | None = None  # None = random muted colours
    wall_colors: tuple[Color, ...] | None = None
    facing_share: float = FACING_SHARE
    facing_deg: float = FACING_DEG  # a facing scene puts the robot within this angle of the person's heading
    target_in_view: bool = True  # pointing scenes: the robot also sees the pointed object (where it can)
    distractors: tuple[str, ...] = ()  # clutter kinds (sim.world.objects.DISTRACTORS) to place in the robot's view
    distractor_range: tuple[int, int] = (0, 0)  # how many per scene (never targets; drawn from their own stream)
    # other people in the robot's view (never pointing; their own streams), how many per scene: see _place_bystanders
    bystander_range: tuple[int, int] = (0, 0)
    look: bool = True  # the realistic look (textures, shadows, lamps, window, camera look): see _draw_look
    body: str = "anny"  # the skinned Anny person, whose shape, skin and clothes its own stream draws; or "mannequin"
    # with body "anny": "body" lets the body's own sampler draw stature, build and skin tone; "config" applies
    # this config's height_range, build_range and skin_tones (nearest Fitzpatrick tone), as the train/held-out split needs
    body_ranges: str = "body"

    def __post_init__(self) -> None:
        from sim.sensor.kinect import PROFILES

        for f in ("bands", "pointing_gestures", "other_gestures", "classes", "distractors"):
            object.__setattr__(self, f, tuple(getattr(self, f)))
        if not self.bands:
            raise ValueError("SamplerConfig.bands must name at least one band")
        for b in self.bands:
            if b not in BANDS:
                raise ValueError(f"SamplerConfig.bands: unknown band {b!r} (known: {', '.join(BANDS)})")
        if self.band_weights is not None:
            w = tuple(float(v) for v in self.band_weights)
            if len(w) != len(self.bands) or any(not math.isfinite(v) or v < 0 for v in w) or sum(w) <= 0:
                raise ValueError(
                    f"SamplerConfig.band_weights {self.band_weights!r} must be {len(self.bands)} "
                    f"non-negative weights with a positive sum, one per band {self.bands}"
                )
            object.__setattr__(self, "band_weights", w)
        for name in ("pointing_ratio", "facing_share"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and 0.0 <= v <= 1.0):
                raise ValueError(f"SamplerConfig.{name} must be in [0, 1], got {v!r}")
        for g in self.pointing_gestures:
            if g not in POINTING_GESTURES:
                raise ValueError(f"SamplerConfig.pointing_gestures: {g!r} is not a pointing gesture ({', '.join(POINTING_GESTURES)})")
        for g in self.other_gestures:
            if g not in GESTURES or g in POINTING_GESTURES:
                raise ValueError(
                    f"SamplerConfig.other_gestures: unknown non-pointing gesture {g!r} "
                    f"(known: {', '.join(g for g in GESTURES if g not in POINTING_GESTURES)})"
                )
        if self.pointing_ratio > 0 and not self.pointing_gestures:
            raise ValueError("SamplerConfig.pointing_gestures is empty but pointing_ratio > 0")
        if self.pointing_ratio < 1 and not self.other_gestures:
            raise ValueError("SamplerConfig.other_gestures is empty but pointing_ratio < 1")
        if not self.classes:
            raise ValueError("SamplerConfig.classes must name at least one class")
        for c in self.classes:
            if c not in CLASSES:
                raise ValueError(f"SamplerConfig.classes: unknown class {c!r} (known: {', '.join(CLASSES)})")
        for c in self.distractors:
            if c not in DISTRACTORS:
                raise ValueError(f"SamplerConfig.distractors: unknown distractor {c!r} (known: {', '.join(DISTRACTORS)})")
        dr = self.distractor_range
        if not (len(dr) == 2 and all(isinstance(v, int) and not isinstance(v, bool) for v in dr) and 0 <= dr[0] <= dr[1] <= 10):
            raise ValueError(f"SamplerConfig.distractor_range must be two integers 0 <= lo <= hi <= 10, got {dr!r}")
        object.__setattr__(self, "distractor_range", (int(dr[0]), int(dr[1])))
        if dr[1] > 0 and not self.distractors:
            raise ValueError("SamplerConfig.distractor_range asks for distractors but SamplerConfig.distractors is empty")
        br = self.bystander_range
        if not (len(br) == 2 and all(isinstance(v, int) and not isinstance(v, bool) for v in br) and 0 <= br[0] <= br[1] <= MAX_BYSTANDERS):
            raise ValueError(f"SamplerConfig.bystander_range must be two integers 0 <= lo <= hi <= {MAX_BYSTANDERS}, got {br!r}")
        object.__setattr__(self, "bystander_range", (int(br[0]), int(br[1])))
        if not (
            isinstance(self.min_objects, int) and isinstance(self.max_objects, int) and 0 <= self.min_objects <= self.max_objects <= 20
        ):
            raise ValueError(f"SamplerConfig needs 0 <= min_objects <= max_objects <= 20, got {self.min_objects}, {self.max_objects}")
        if self.pointing_ratio > 0 and self.max_objects < 1:
            raise ValueError("SamplerConfig.max_objects must be >= 1 when pointing gestures are drawn (they need a target)")
        if self.profile not in PROFILES:
            raise ValueError(f"SamplerConfig.profile: unknown profile {self.profile!r} (known: {', '.join(PROFILES)})")
        _colors("skin_tones", self.skin_tones)
        _colors("floor_colors", self.floor_colors)
        _colors("wall_colors", self.wall_colors)
        _ordered("height_range", self.height_range, 1.4, 2.1)
        _ordered("build_range", self.build_range, 0.75, 1.35)
        _ordered("clothes_value_range", self.clothes_value_range, 0.0, 1.0)
        _ordered("clothes_saturation_range", self.clothes_saturation_range, 0.0, 1.0)
        _ordered("ambient_range", self.ambient_range, 0.0, 2.0)
        _ordered("sun_intensity_range", self.sun_intensity_range, 0.0, 20.0)
        _ordered("elbow_flex_range", self.elbow_flex_range, 0.0, 120.0)
        _ordered("room_size_range", self.room_size_range, 4.0, 40.0)
        _ordered("object_scale_range", self.object_scale_range, 0.3, 3.0)
        _ordered("target_distance_range", self.target_distance_range, 0.3, 10.0)
        if self.body not in ("mannequin", "anny"):
            raise ValueError(f"SamplerConfig.body must be 'mannequin' or 'anny', got {self.body!r}")
        if self.body_ranges not in ("body", "config"):
            raise ValueError(f"SamplerConfig.body_ranges must be 'body' or 'config', got {self.body_ranges!r}")
        if not isinstance(self.look, bool):
            raise ValueError(f"SamplerConfig.look must be True or False, got {self.look!r}")
        if not (isinstance(self.facing_deg, (int, float)) and 0.0 < self.facing_deg <= 180.0):
            raise ValueError(f"SamplerConfig.facing_deg must be in (0, 180], got {self.facing_deg!r}")
        if not (isinstance(self.wrist_deviation_max_deg, (int, float)) and 0.0 <= self.wrist_deviation_max_deg <= 45.0):
            raise ValueError(f"SamplerConfig.wrist_deviation_max_deg must be in [0, 45], got {self.wrist_deviation_max_deg!r}")

    @classmethod
    def thesis_mix(cls, **kw) -> SamplerConfig:
        """The thesis data set's band mix: 41 close, 169 mid, 77 far."""
        kw.setdefault("bands", ("close", "mid", "far"))
        kw.setdefault("band_weights", (41.0, 169.0, 77.0))
        return cls(**kw)


# --------------------------------------------------------------------------- geometry without rendering


@lru_cache(maxsize=4096)
def _T_base_camera(pitch_deg: float) -> np.ndarray:
    """Base -> optical frame, as :class:`sim.world.robot.Turtlebot` builds it (pitch about optical x, + = down);
    kept per pitch (read-only): the robot placement asks for the same few pitches many times."""
    T = camera_offset(pitch_deg)
    T.setflags(write=False)
    return T


def camera_pose(robot: RobotSpec) -> np.ndarray:
    """World pose (4x4, OpenCV optical frame) of the Kinect of a robot standing at ``robot``."""
    return object_pose(robot.x, robot.y, math.radians(robot.yaw_deg)) @ _T_base_camera(robot.camera_pitch_deg)


@dataclass(frozen=True)
class _Person:
    """What the visibility test needs of a posed person: palm, body frame, torso and head sizes."""

    palm: np.ndarray
    T_body_world: np.ndarray
    height: float
    width: float  # k * build
    head: np.ndarray
    head_radius: float


@lru_cache(maxsize=1024)
def _target_cylinder(seed: int, spec: ObjectSpec) -> tuple[np.ndarray, float, float]:
    """(3D box centre, footprint radius, height) of an object, as the simulator builds it."""
    obj = scene_object(seed, spec.id, spec.class_name, spec.scale, spec.color)
    pose = object_pose(spec.x, spec.y, math.radians(spec.yaw_deg))
    verts = np.concatenate([np.asarray(pt.mesh.vertices) for pt in obj.parts]) @ pose[:3, :3].T + pose[:3, 3]
    return (verts.min(axis=0) + verts.max(axis=0)) / 2.0, obj.footprint_radius, obj.height


@lru_cache(maxsize=1024)
def _person(seed: int, hs: HumanSpec, target: ObjectSpec | None, robot_xy: tuple[float, float]) -> _Person:
    """Pose the person through :func:`sim.body.posing.pose_person`, as the simulator does (same target point)."""
    tp = None if target is None else _target_cylinder(seed, target)[0]
    human, pose, yaw = pose_person(seed, hs, tp, robot_xy)
    T = np.linalg.inv(object_pose(hs.x, hs.y, yaw))
    head = pose.keypoints["head"]
    return _Person(pose.keypoints["palm_center"].copy(), T, human.params.height, human.k * human.params.build, head, 0.13 * human.k)


def _person_of(scene: Scene) -> _Person:
    hs = scene.human
    target = None if hs.target is None else scene.object(hs.target)
    # the robot's position only matters when the person faces it by default (no yaw, no target)
    robot_xy = (scene.robot.x, scene.robot.y) if hs.yaw_deg is None and target is None else (0.0, 0.0)
    return _person(scene.seed, hs, target, robot_xy)


def _blockers(scene: Scene) -> np.ndarray:
    """(N, 4) vertical cylinders (x, y, radius, height) that may hide the hand: the target as built, the
    other objects conservatively (their class's largest footprint, unbounded height), the bystanders' footprints."""
    rows = []
    for o in scene.objects:
        if o.id == scene.human.target:
            _, r, h = _target_cylinder(scene.seed, o)
            rows.append((o.x, o.y, r, h))
        else:
            rows.append((o.x, o.y, max_footprint_radius(o.class_name, o.scale) + 0.02, np.inf))
    rows += [(b.x, b.y, HUMAN_RADIUS, np.inf) for b in scene.bystanders]
    return np.array(rows, dtype=float).reshape(-1, 4)


_STEPS48 = np.arange(48, dtype=np.float64)[:, None]
_STEPS48.setflags(write=False)


def _visible(
    T_wc: np.ndarray,
    person: _Person,
    blockers: np.ndarray,
    intr: Intrinsics,
    margin_px: float,
    point: np.ndarray | None = None,
    short: float = 0.09,
) -> bool:
    """A point (default: the palm) projects into the image (with a margin), lies within the Kinect range
    and is not hidden behind the person's torso/head or an object (sightline tested at 48 points,
    stopping ``short`` metres before the point itself)."""
    P = person.palm if point is None else point
    pc = T_wc[:3, :3].T @ (P - T_wc[:3, 3])
    if not KINECT_RANGE[0] <= pc[2] <= KINECT_RANGE[1]:
        return False
    u = intr.fx * pc[0] / pc[2] + intr.cx
    v = intr.fy * pc[1] / pc[2] + intr.cy
    if not (margin_px <= u <= intr.width - 1 - margin_px and margin_px <= v <= intr.height - 1 - margin_px):
        return False
    C = T_wc[:3, 3]
    seg = float(np.linalg.norm(P - C))
    # np.linspace(0, stop, 48)[:, None] (its arithmetic: arange * (stop / 47), the last one exactly stop)
    stop = 1.0 - min(0.5, short / max(seg, 1e-6))  # stop short of the point itself
    t = _STEPS48 * (stop / 47)
    t[-1] = stop
    pts = C + t * (P - C)
    b = pts @ person.T_body_world[:3, :3].T + person.T_body_world[:3, 3]
    w, H = person.width, person.height
    torso = ((b[:, 0] / (0.13 * w)) ** 2 + (b[:, 1] / (0.21 * w)) ** 2 < 1.0) & (b[:, 2] < 0.87 * H)
    head = np.linalg.norm(pts - person.head, axis=1) < person.head_radius
    if torso.any() or head.any():
        return False
    if len(blockers):
        d = np.hypot(pts[:, None, 0] - blockers[None, :, 0], pts[:, None, 1] - blockers[None, :, 1])
        if ((d < blockers[None, :, 2]) & (pts[:, None, 2] < blockers[None, :, 3])).any():
            return False
    return True


def target_in_view(scene: Scene, robot: RobotSpec | None = None, margin_px: int = 16) -> bool:
    """Whether the pointed object's 3D box centre is in the image, in range and not hidden by the
    person or another object (True when the scene has no target)."""
    return _target_view_test(scene, margin_px)(scene.robot if robot is None else robot)


def _target_view_test(scene: Scene, margin_px: int = 16) -> Callable[[RobotSpec], bool]:
    """``lambda robot: target_in_view(scene, robot, margin_px)``, with what does not depend on the
    robot (target, blockers, person, intrinsics) worked out once: the robot placement asks per try."""
    if scene.human.target is None:
        return lambda robot: True
    k = [o.id for o in scene.objects].index(scene.human.target)
    centre, radius, _ = _target_cylinder(scene.seed, scene.objects[k])
    blockers = np.delete(_blockers(scene), k, axis=0)
    intr = Intrinsics.kinect_v1(scene.sensor.width, scene.sensor.height)
    person = _person_of(scene)
    return lambda robot: _visible(camera_pose(robot), person, blockers, intr, margin_px, point=centre, short=radius)


def predicted_hand_distance(scene: Scene) -> float:
    """|palm centre - camera centre| in metres: what the simulator records as ``truth.hand_distance``."""
    return float(np.linalg.norm(_person_of(scene).palm - camera_pose(scene.robot)[:3, 3]))


def hand_in_view(scene: Scene, margin_px: int = 8) -> bool:
    """Whether the gesturing palm is in the image (``margin_px`` inside), in range and not hidden."""
    intr = Intrinsics.kinect_v1(scene.sensor.width, scene.sensor.height)
    return _visible(camera_pose(scene.robot), _person_of(scene), _blockers(scene), intr, margin_px)


# --------------------------------------------------------------------------- layout helpers


def _free(x: float, y: float, r: float, discs: list[tuple[float, float, float]], half: tuple[float, float]) -> bool:
    """Disc (x, y, r) inside the room and CLEARANCE (plus 1 cm for rounding) away from every disc."""
    if abs(x) + r > half[0] - 0.01 or abs(y) + r > half[1] - 0.01:
        return False
    return all(math.hypot(x - a, y - b) - r - c >= CLEARANCE + 0.01 for a, b, c in discs)


def _r(c, nd: int = 4) -> tuple[float, ...]:
    return tuple(round(float(v), nd) for v in c)


def _rgb(c, nd: int = 4) -> Color:
    r, g, b = _r(c, nd)
    return r, g, b


def _mix(rng: np.random.Generator, palette: tuple[Color, ...]) -> Color:
    """A colour between two neighbours of ``palette`` (the human model's own skin-tone scheme)."""
    pal = np.asarray(palette, float)
    if len(pal) == 1:
        return tuple(pal[0])
    t = rng.uniform(0, len(pal) - 1)
    i = min(int(t), len(pal) - 2)
    return tuple(np.clip(pal[i] + (t - i) * (pal[i + 1] - pal[i]), 0, 1))


def _place_robot(
    rng: np.random.Generator,
    scene: Scene,
    person: _Person,
    band: str,
    facing: bool,
    discs: list[tuple[float, float, float]],
    blockers: np.ndarray,
    tries: int,
    margin_px: float = 8.0,
    also: Callable[[RobotSpec], bool] | None = None,
    facing_deg: float = FACING_DEG,
    second: np.ndarray | None = None,
) -> RobotSpec | None:
    """A robot pose whose camera sees the palm at a distance in ``band``: draw the distance and the robot's
    bearing around the person (within ``facing_deg`` of their heading when ``facing``), solve for the camera
    position on that bearing, aim at the palm. ``also``: a further test the pose must pass (e.g. the target in view).
    ``second``: a point to frame with the palm (the target's centre): the camera aims between the two, with
    the jitter the field of view leaves, and a position from which they cannot both fit is skipped untested."""
    lo, hi = BANDS[band]
    lo, hi = lo + _BAND_MARGIN, min(hi, KINECT_RANGE[1]) - _BAND_MARGIN
    P = person.palm
    T0 = _T_base_camera(0.0)
    cam_z, cam_off = T0[2, 3], T0[:2, 3]
    dz = P[2] - cam_z
    hx, hy = scene.human.x, scene.human.y
    heading = math.radians(scene.human.yaw_deg if scene.human.yaw_deg is not None else 0.0)
    half = (scene.room.size[0] / 2, scene.room.size[1] / 2)
    intr = Intrinsics.kinect_v1(scene.sensor.width, scene.sensor.height)
    fov = _half_fov_deg(intr, 16.0)
    D = P[:2] - (hx, hy)
    DD, H0 = float(D @ D), np.array([hx, hy])  # the same for every try
    for _ in range(tries):
        d = rng.uniform(lo, hi)
        phi = math.radians(rng.uniform(-facing_deg, facing_deg) if facing else rng.uniform(-180.0, 180.0))
        jitter_yaw, jitter_pitch = rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0)
        r2 = d * d - dz * dz
        if r2 < 0.01:
            continue
        u = np.array([math.cos(heading + phi), math.sin(heading + phi)])
        bu = float(u @ D)
        disc = bu * bu - DD + r2
        if disc < 0:
            continue
        C = H0 + (bu + math.sqrt(disc)) * u
        aim = _aim(C, P, dz, cam_z, jitter_yaw, jitter_pitch, second, fov)
        if aim is None:
            continue
        yaw, pitch = aim
        c, s = math.cos(yaw), math.sin(yaw)
        bx, by = C[0] - (c * cam_off[0] - s * cam_off[1]), C[1] - (s * cam_off[0] + c * cam_off[1])
        robot = RobotSpec(
            x=round(float(bx), 4),
            y=round(float(by), 4),
            yaw_deg=round(math.degrees(math.atan2(s, c)), 3),
            camera_pitch_deg=round(float(pitch), 3),
        )
        if not _free(robot.x, robot.y, ROBOT_RADIUS, discs, half):
            continue
        T = camera_pose(robot)
        if band_of(float(np.linalg.norm(P - T[:3, 3]))) != band:
            continue
        if _visible(T, person, blockers, intr, margin_px) and (also is None or also(robot)):
            return robot
    return None


def _half_fov_deg(intr: Intrinsics, margin_px: float) -> tuple[float, float]:
    """Half the field of view (horizontal, vertical) in degrees, less ``margin_px`` at each edge."""
    return (
        math.degrees(math.atan((intr.width / 2 - margin_px) / intr.fx)),
        math.degrees(math.atan((intr.height / 2 - margin_px) / intr.fy)),
    )


def _pitch_window(centre_elev: float, windows: tuple[float, ...]) -> tuple[float, float] | None:
    """The camera pitches (deg, positive down) within the first of ``windows`` of looking at elevation
    ``centre_elev`` that the pitch limits allow, or None."""
    for window in windows:
        p_lo, p_hi = max(PITCH_RANGE[0], -centre_elev - window), min(PITCH_RANGE[1], -centre_elev + window)
        if p_lo <= p_hi:
            return p_lo, p_hi
    return None


def _offsets(other: float, half: float, limits: tuple[float, float], jitter_max: float) -> tuple[float, float] | None:
    """Aim offsets (deg) from the palm's direction, within ``limits``, that keep the palm and a point ``other``
    deg away within ``half`` of the aim: those within ``jitter_max`` of the palm, else the nearest one."""
    lo, hi = max(-half, other - half, limits[0]), min(half, other + half, limits[1])
    if lo > hi:
        return None
    a, b = max(lo, -jitter_max), min(hi, jitter_max)
    if a > b:  # the point needs a larger offset than the jitter: the smallest that frames it
        a = b = lo if lo > jitter_max else hi
    return a, b


def _aim(
    C: np.ndarray,
    P: np.ndarray,
    dz: float,
    cam_z: float,
    jitter_yaw: float,
    jitter_pitch: float,
    second: np.ndarray | None,
    half_fov: tuple[float, float],
) -> tuple[float, float] | None:
    """(yaw in radians, pitch in degrees) of a camera at floor position ``C`` looking at the palm ``P``
    (``dz`` above the camera), jittered by ``jitter_*`` in [-1, 1]; None where no pitch is allowed.

    Palm alone: up to 14 deg off in yaw, pitch within +-12 deg of the palm's elevation (+-19 deg where the
    pitch limits leave nothing closer: a high hand seen from close by). With ``second``: the same jitter
    where it keeps ``second`` inside ``half_fov`` too, else the smallest offset from the palm that does;
    None where the two cannot share the view."""
    look = P[:2] - C
    yaw_p = math.atan2(look[1], look[0])
    elev_p = math.degrees(math.atan2(dz, float(np.hypot(*look))))
    if second is None:
        window = _pitch_window(elev_p, (12.0, 19.0))
        if window is None:
            return None
        return yaw_p + math.radians(14.0 * jitter_yaw), window[0] + (window[1] - window[0]) * (jitter_pitch + 1) / 2
    q = second[:2] - C
    d_yaw = math.degrees((math.atan2(q[1], q[0]) - yaw_p + math.pi) % (2 * math.pi) - math.pi)
    d_elev = math.degrees(math.atan2(float(second[2]) - cam_z, float(np.hypot(*q)))) - elev_p
    yaws = _offsets(d_yaw, half_fov[0], (-180.0, 180.0), 14.0)
    # pitch = -(elev_p + offset) within PITCH_RANGE
    elevs = _offsets(d_elev, half_fov[1], (-PITCH_RANGE[1] - elev_p, -PITCH_RANGE[0] - elev_p), 12.0)
    if yaws is None or elevs is None:
        return None
    yaw = yaw_p + math.radians(yaws[0] + (yaws[1] - yaws[0]) * (jitter_yaw + 1) / 2)
    p_lo, p_hi = -(elev_p + elevs[1]), -(elev_p + elevs[0])
    return yaw, p_lo + (p_hi - p_lo) * (jitter_pitch + 1) / 2


def _sight_distance(C: np.ndarray, Q: np.ndarray, x: float, y: float) -> float:
    """Floor-plane distance of (x, y) from the sightline segment camera C -> point Q."""
    dx, dy = Q[0] - C[0], Q[1] - C[1]
    t = np.clip(((x - C[0]) * dx + (y - C[1]) * dy) / max(1e-9, dx * dx + dy * dy), 0.0, 1.0)
    return math.hypot(x - C[0] - t * dx, y - C[1] - t * dy)


# --------------------------------------------------------------------------- presets

#: The human model's skin tones, light to dark (samples mix two neighbours).
SKIN_TONES: tuple[Color, ...] = tuple(tuple(float(v) for v in row) for row in _HUMAN_SKIN)  # type: ignore[misc]
#: What the "train" preset keeps out and the "held-out" preset has: the darkest and olive skin
#: tones, four object classes and the "ok" gesture.
HELD_OUT_SKIN: tuple[Color, ...] = ((0.29, 0.18, 0.12), (0.45, 0.33, 0.20), (0.70, 0.58, 0.36), (0.80, 0.62, 0.45))
HELD_OUT_CLASSES = ("traffic_cone", "lamp", "bottle", "tire")
HELD_OUT_GESTURES = ("ok",)


def _presets() -> dict[str, SamplerConfig]:
    """The first models were trained on "train" (the mannequin, no look) and measured on "held-out"; the
    shipped ones on the "people-" presets (assets/models/manifest.json). Keep these definitions, or those
    figures stop being reproducible."""
    mannequin = SamplerConfig(body="mannequin", look=False)  # the default until the Anny body landed
    train = replace(
        mannequin,
        skin_tones=SKIN_TONES[:6],
        height_range=(1.6, 1.95),
        build_range=(0.85, 1.15),
        clothes_value_range=(0.1, 0.8),
        clothes_saturation_range=(0.05, 0.6),
        ambient_range=(0.25, 0.6),
        sun_intensity_range=(1.5, 5.0),
        other_gestures=("open-palm", "fist", "thumbs-up", "wave", "relaxed"),
        classes=("chair", "office_chair", "trash_can", "pipe", "demijohn", "bucket", "box", "ball", "stool"),
    )
    held_out = replace(
        mannequin,
        skin_tones=HELD_OUT_SKIN,
        height_range=(1.45, 1.6),
        build_range=(1.15, 1.3),
        clothes_value_range=(0.8, 0.98),
        clothes_saturation_range=(0.6, 0.95),
        ambient_range=(0.1, 0.25),
        sun_intensity_range=(5.0, 8.0),
        other_gestures=("open-palm", "fist", "thumbs-up", "ok", "wave", "relaxed"),
        classes=HELD_OUT_CLASSES + ("box", "ball"),
    )
    # "train" with 1-4 distractors in view: tall clutter (no held-out class) as negatives for the detector
    train_clutter = replace(train, distractors=CLUTTER_KINDS, distractor_range=(1, 4))
    # "train" with 1-3 floor lights (a pole and a shade in any colour: sim.world.distractors.shade) in view: the
    # shape family of the held-out lamp, which the human net took for a person (the lamp class stays held out)
    train_shades = replace(train, distractors=(SHADE,), distractor_range=(1, 3))
    # the mannequin with the realistic look: textured floors and walls, mottled objects, sun shadows, lamps,
    # window light, colour temperatures and the Kinect colour camera's look
    realistic = replace(mannequin, look=True)
    # the skinned, dressed Anny person in the realistic look: the default
    people = SamplerConfig()

    # the train/held-out split on the new people: the same ranges (stature, build, skin tone; the body's own
    # clothes) with the realistic look and the Anny body
    def dressed(c: SamplerConfig) -> SamplerConfig:
        return replace(c, look=True, body="anny", body_ranges="config")

    # what the thesis recorded (section 2.4.3, Table 2.6): every frame a pointing hand ("point": a fist and the
    # index finger; "point-thumb-out": the thumb to the side, section 2.3.4), the bands' ranges in the mix
    # 41:169:77, users in front of the robot as in section 2.3.2's recordings (facing it within 60 deg), the finger not always
    # parallel to the arm (the default wrist deviation, up to 20 deg each way), the depth stored through 8-bit
    # JPEGs ("kinect-8bit"); the skinned Anny person (the thesis's users were people) in the realistic look.
    # `pointcog dataset` takes the profile and the band order from its own --profile and --bands (README).
    thesis = SamplerConfig.thesis_mix(pointing_ratio=1.0, facing_share=1.0, facing_deg=60.0, profile="kinect-8bit")

    return {
        "default": people,
        "thesis": thesis,
        "mannequin": mannequin,
        "train": train,
        "train-clutter": train_clutter,
        "train-shades": train_shades,
        "held-out": held_out,
        "realistic": realistic,
        "people": people,
        "people-train": dressed(train),
        "people-train-clutter": dressed(train_clutter),
        "people-train-shades": dressed(train_shades),
        "people-held-out": dressed(held_out),
        # 1-3 bystanders (other people in view, standing, talking or gesturing but not pointing) on the train and
        # held-out people: real scenes hold groups, and a net trained on one person a frame misses people in them
        "people-train-groups": replace(dressed(train), bystander_range=(1, 3)),
        "people-held-out-groups": replace(dressed(held_out), bystander_range=(1, 3)),
    }


#: Named sampler settings for ``pointcog dataset --sampler NAME``. "train" narrows the
#: randomisation and keeps out 4 object classes, the darkest/olive skin tones and the "ok"
#: gesture; "held-out" draws from outside the train ranges (skin, body size, clothes, light) and
#: has the kept-out classes and gesture, to measure generalisation rather than memorisation.
#: "default" (and its alias "people") draws the skinned Anny person in the realistic look; "mannequin" is the
#: default before the Anny body (the rigid mannequin, no look) and "realistic" the mannequin with the look.
#: "train", "train-clutter", "train-shades" and "held-out" are the mannequin presets of the first models;
#: "people-train", "people-train-clutter", "people-train-shades" and "people-held-out" the same with the Anny
#: body and the look (the shipped models' data). "thesis" follows the thesis's data set (section 2.4.3: bands and
#: mix of Table 2.6, people facing the robot, wrist deviation, 8-bit depth; see _presets).
SAMPLER_PRESETS: dict[str, SamplerConfig] = _presets()


# --------------------------------------------------------------------------- the sampler


class NoViewsError(SimError, RuntimeError):
    """:func:`sample_views` found fewer poses than asked for (a redrawn scene may have them)."""


def _scene_key(index: int, retry: int) -> tuple[str | int, ...]:
    """Stream names of scene ``index``, draw ``retry``: retry 0 keeps the original names (and so its scenes)."""
    if retry < 0:
        raise ValueError(f"retry must be >= 0, got {retry}")
    return ("scene", index) if retry == 0 else ("scene", index, "retry", retry)


def scene_seed(seed: int, index: int, retry: int = 0) -> int:
    """The ``seed`` field of scene ``index`` of data set ``seed`` (human, object shapes, noise differ per scene)."""
    return int(stream(seed, *_scene_key(index, retry), "seed").integers(0, 2**62))


def draw_band(rng: np.random.Generator, cfg: SamplerConfig) -> str:
    """One band of ``cfg.bands`` by ``cfg.band_weights`` (None: equal), one draw of ``rng``."""
    weights = np.ones(len(cfg.bands)) if cfg.band_weights is None else np.asarray(cfg.band_weights, float)
    return cfg.bands[int(rng.choice(len(cfg.bands), p=weights / weights.sum()))]


def sample_scene(seed: int, index: int, config: SamplerConfig = SamplerConfig(), band: str | None = None, retry: int = 0) -> Scene:
    """Scene ``index`` of data set ``seed``: valid, the hand in ``band`` (None: drawn from ``config``) and in view.

    ``retry`` > 0 draws a different scene for the same slot (its own streams and ``seed`` field), for
    callers whose scene was unusable; retry 0 is the original scene. Deterministic in (seed, index,
    config, band, retry); raises RuntimeError naming them if no layout is found.
    """
    cfg = config
    key = _scene_key(index, retry)
    rng = stream(seed, *key, "draws")
    drawn_band = draw_band(rng, cfg)
    if band is None:
        band = drawn_band
    elif band not in BANDS:
        raise ValueError(f"sample_scene: unknown band {band!r} (known: {', '.join(BANDS)})")
    pointing = bool(rng.uniform() < cfg.pointing_ratio)
    facing = bool(rng.uniform() < cfg.facing_share)
    sseed = scene_seed(seed, index, retry)

    # Appearance, light, room: drawn once, independent of the layout attempts.
    height = round(float(rng.uniform(*cfg.height_range)), 4)
    build = round(float(rng.uniform(*cfg.build_range)), 4)
    hand = "right" if rng.uniform() < 0.8 else "left"
    if cfg.skin_tones is None:
        skin = _rgb(HumanParams.sample(stream(sseed, "human")).skin_color)
    else:
        skin = _rgb(_mix(rng, cfg.skin_tones))
    shirt, trousers = (
        _rgb(hsv_to_rgb(rng.uniform(), rng.uniform(*cfg.clothes_saturation_range), rng.uniform(*cfg.clothes_value_range))) for _ in range(2)
    )
    lighting = Lighting(
        ambient=round(float(rng.uniform(*cfg.ambient_range)), 4),
        sun_intensity=round(float(rng.uniform(*cfg.sun_intensity_range)), 4),
        sun_azimuth_deg=round(float(rng.uniform(-180, 180)), 3),
        sun_elevation_deg=round(float(rng.uniform(20, 80)), 3),
    )
    size = _r(rng.uniform(*cfg.room_size_range, size=2), 3)
    floor = _r(
        cfg.floor_colors[rng.integers(len(cfg.floor_colors))]
        if cfg.floor_colors
        else hsv_to_rgb(rng.uniform(), rng.uniform(0.05, 0.4), rng.uniform(0.3, 0.75))
    )
    wall = _r(
        cfg.wall_colors[rng.integers(len(cfg.wall_colors))]
        if cfg.wall_colors
        else hsv_to_rgb(rng.uniform(), rng.uniform(0.0, 0.15), rng.uniform(0.65, 0.95))
    )
    room = RoomSpec(size=size, floor_color=floor, wall_color=wall)  # type: ignore[arg-type]
    sensor = SensorSpec(profile=cfg.profile)
    if cfg.look:
        room, lighting, sensor = _draw_look(stream(seed, *key, "look"), room, lighting, sensor)
    n_objects = int(rng.integers(cfg.min_objects, cfg.max_objects + 1))
    if pointing:
        n_objects = max(1, n_objects)
    half = (size[0] / 2, size[1] / 2)

    # From 0.5-1 m a hand held high (open palm, wave, OK sign) is above the view of a camera 0.5 m up that
    # tilts at most 25 deg up: the close band draws the other non-pointing gestures and nearer targets.
    others = cfg.other_gestures
    t_range = cfg.target_distance_range
    if band == "close":
        others = tuple(g for g in others if g not in _HIGH_HAND) or others
        t_range = (t_range[0], max(t_range[0], min(t_range[1], 1.8)))
    for attempt in range(_LAYOUT_TRIES):
        lr = stream(seed, *key, "layout", attempt)
        gesture = str(lr.choice(cfg.pointing_gestures if pointing else others))
        m = HUMAN_RADIUS + 0.3
        hx, hy = lr.uniform(-half[0] + m, half[0] - m), lr.uniform(-half[1] + m, half[1] - m)
        heading = lr.uniform(-180.0, 180.0)
        classes = [str(lr.choice(cfg.classes)) for _ in range(n_objects)]
        scales = [round(float(lr.uniform(*cfg.object_scale_range)), 3) for _ in range(n_objects)]
        discs = [(round(float(hx), 4), round(float(hy), 4), HUMAN_RADIUS)]
        objects: list[ObjectSpec] = []
        target = None
        if pointing:  # the target stands in front of the person, within +-45 deg of their heading
            rad = max_footprint_radius(classes[0], scales[0])
            for _ in range(30):
                dist = lr.uniform(*t_range)
                bearing = math.radians(heading + lr.uniform(-45.0, 45.0))
                tx, ty = round(float(hx + dist * math.cos(bearing)), 4), round(float(hy + dist * math.sin(bearing)), 4)
                if _free(tx, ty, rad, discs, half):
                    objects.append(ObjectSpec("obj0", classes[0], tx, ty, round(float(lr.uniform(-180, 180)), 3), scales[0]))
                    discs.append((tx, ty, rad))
                    target = "obj0"
                    break
            else:
                continue
        human = HumanSpec(
            x=discs[0][0],
            y=discs[0][1],
            gesture=gesture,
            target=target,
            yaw_deg=round(float(heading), 3),
            hand=hand,
            wrist_deviation_deg=_r(lr.uniform(-cfg.wrist_deviation_max_deg, cfg.wrist_deviation_max_deg, size=2), 3),  # type: ignore[arg-type]
            elbow_flex_deg=round(float(lr.uniform(*cfg.elbow_flex_range)), 3),
            height=height,
            build=build,
            skin_color=skin,
            shirt_color=shirt,
            trousers_color=trousers,
            body=cfg.body,
        )
        if cfg.body == "anny":  # the body's own sampler draws its clothes (patterns included), and its shape and skin too
            keep = cfg.body_ranges == "config"
            human = replace(
                human,
                height=height if keep else None,
                build=build if keep else None,
                skin_color=skin if keep else None,
                shirt_color=None,
                trousers_color=None,
            )
        scene = Scene(
            seed=sseed,
            human=human,
            objects=tuple(objects),
            robot=RobotSpec(),
            sensor=sensor,
            lighting=lighting,
            room=room,
            name=f"scene-{index:06d}",
        )
        person = _person_of(scene)
        # The target in view too, where the geometry allows: a close-band hand is high in a view tilted
        # up, where the floor is mostly out of sight, so after half the tries the hand alone will do.
        need_target = target is not None and cfg.target_in_view and attempt < _LAYOUT_TRIES // 2
        also = _target_view_test(scene) if need_target else None
        second = _target_cylinder(sseed, objects[0])[0] if need_target else None
        robot = _place_robot(
            lr, scene, person, band, facing, discs, _blockers(scene), _ROBOT_TRIES, also=also, facing_deg=cfg.facing_deg, second=second
        )
        if robot is None:
            continue
        # The other objects: near the target (or the person), clear of everyone and of the camera's sightline.
        discs.append((robot.x, robot.y, ROBOT_RADIUS))
        C, P = camera_pose(robot)[:3, 3], person.palm
        sightlines = [P] + ([np.array([objects[0].x, objects[0].y])] if target is not None else [])
        centre = (objects[0].x, objects[0].y) if objects else (hx, hy)
        for k in range(len(objects), n_objects):
            rad = max_footprint_radius(classes[k], scales[k])
            for _ in range(40):
                ox = round(float(centre[0] + lr.uniform(-2.5, 2.5)), 4)
                oy = round(float(centre[1] + lr.uniform(-2.5, 2.5)), 4)
                sight = min(_sight_distance(C, Q, ox, oy) for Q in sightlines)
                if sight > rad + 0.05 and _free(ox, oy, rad, discs, half):
                    objects.append(ObjectSpec(f"obj{k}", classes[k], ox, oy, round(float(lr.uniform(-180, 180)), 3), scales[k]))
                    discs.append((ox, oy, rad))
                    break
        if len(objects) < cfg.min_objects:
            continue
        if cfg.distractor_range[1] > 0:
            objects += _place_distractors(stream(seed, *key, "distractors", attempt), cfg, robot, sightlines, discs, half)
        bystanders: tuple[HumanSpec, ...] = ()
        if cfg.bystander_range[1] > 0:
            bystanders = _place_bystanders(stream(seed, *key, "bystanders", attempt), cfg, robot, human, sightlines, discs, half, band)
        return Scene(
            seed=sseed,
            human=human,
            objects=tuple(objects),
            robot=robot,
            sensor=sensor,
            lighting=lighting,
            room=room,
            name=f"scene-{index:06d}",
            bystanders=bystanders,
        )
    raise RuntimeError(
        f"sample_scene: no valid layout for seed={seed} index={index} band={band!r} retry={retry} "
        f"gesture={'pointing' if pointing else 'non-pointing'} after {_LAYOUT_TRIES} tries"
    )


# HSV ranges (hue as a share of the circle, saturation, value) of a textured floor's base colour, per kind
_FLOOR_HSV = {
    "wood": ((0.05, 0.11), (0.35, 0.65), (0.3, 0.75)),
    "carpet": ((0.0, 1.0), (0.1, 0.45), (0.25, 0.65)),
    "tiles": ((0.0, 1.0), (0.0, 0.2), (0.55, 0.92)),
    "concrete": ((0.05, 0.15), (0.0, 0.08), (0.45, 0.72)),
}


def _draw_look(rng: np.random.Generator, room: RoomSpec, lighting: Lighting, sensor: SensorSpec) -> tuple[RoomSpec, Lighting, SensorSpec]:
    """The realistic look from its own stream: a floor texture (its colour from the kind's palette) and
    a wall texture, the objects' material variation, sun shadows (85 % of scenes) and colour temperature,
    0-2 ceiling lamps (point or spot), a window where there is at most one lamp (half of those scenes)
    and the colour camera's white balance, exposure, blur, vignetting and noise. At most two lights besides
    the sun, for the frame time."""
    from sim.sensor.textures import FLOOR_TEXTURES, WALL_TEXTURES

    def u(lo: float, hi: float, nd: int = 3) -> float:
        return round(float(rng.uniform(lo, hi)), nd)

    kind = str(rng.choice(FLOOR_TEXTURES))
    hue, sat, val = _FLOOR_HSV[kind]
    floor = _rgb(hsv_to_rgb(rng.uniform(*hue), rng.uniform(*sat), rng.uniform(*val)))
    room = replace(room, floor_color=floor, floor_texture=kind, wall_texture=str(rng.choice(WALL_TEXTURES)), object_variation=u(0.05, 0.25))
    half = (room.size[0] / 2 - 0.5, room.size[1] / 2 - 0.5)
    lamps = []
    for _ in range(int(rng.integers(0, 3))):
        spot = bool(rng.uniform() < 0.5)
        lamps.append(
            Lamp(
                x=u(-half[0], half[0]),
                y=u(-half[1], half[1]),
                intensity=u(0.3, 1.5),
                kelvin=u(2700, 4000, 1),
                cone_deg=u(40, 70) if spot else None,
                drop=u(0.0, 0.6),
            )
        )
    window = len(lamps) <= 1 and bool(rng.uniform() < 0.5)
    lighting = replace(
        lighting,
        shadows=bool(rng.uniform() < 0.85),
        sun_kelvin=u(4500, 6500, 1),
        window_intensity=u(0.3, 1.5) if window else 0.0,
        window_azimuth_deg=u(-180, 180) if window else 0.0,
        window_kelvin=u(6500, 9000, 1) if window else Lighting.window_kelvin,
        lamps=tuple(lamps),
    )
    sensor = replace(
        sensor,
        white_balance=_rgb(rng.uniform(0.88, 1.12, size=3)),
        exposure_ev=u(-0.5, 0.5),
        blur_sigma=u(0.3, 1.0),
        vignette=u(0.05, 0.35),
        rgb_noise_sigma=u(1.5, 4.0),
    )
    return room, lighting, sensor


_DISTRACTOR_FOV_DEG = 28.0  # half the Kinect's horizontal field of view, less a little
_DISTRACTOR_DISTANCE = (0.7, 4.5)  # m from the camera, along the floor


def _place_distractors(
    rng: np.random.Generator,
    cfg: SamplerConfig,
    robot: RobotSpec,
    sightlines: list[np.ndarray],
    discs: list[tuple[float, float, float]],
    half: tuple[float, float],
) -> list[ObjectSpec]:
    """``cfg.distractor_range`` clutter objects on the floor in the robot's field of view, clear of
    everyone, of the other objects and of the sightlines to the palm (and the target); one may be
    left out where no free spot is found in 40 tries. ``discs`` is extended."""
    T = camera_pose(robot)
    C = T[:3, 3]
    heading = math.atan2(T[1, 2], T[0, 2])  # the optical axis on the floor
    out: list[ObjectSpec] = []
    n = int(rng.integers(cfg.distractor_range[0], cfg.distractor_range[1] + 1))
    for j in range(n):
        cls = str(rng.choice(cfg.distractors))
        scale = round(float(rng.uniform(*cfg.object_scale_range)), 3)
        rad = max_footprint_radius(cls, scale)
        for _ in range(40):
            d = rng.uniform(*_DISTRACTOR_DISTANCE)
            a = heading + math.radians(rng.uniform(-_DISTRACTOR_FOV_DEG, _DISTRACTOR_FOV_DEG))
            ox, oy = round(float(C[0] + d * math.cos(a)), 4), round(float(C[1] + d * math.sin(a)), 4)
            if min(_sight_distance(C, Q, ox, oy) for Q in sightlines) > rad + 0.05 and _free(ox, oy, rad, discs, half):
                out.append(ObjectSpec(f"clutter{j}", cls, ox, oy, round(float(rng.uniform(-180, 180)), 3), scale))
                discs.append((ox, oy, rad))
                break
    return out


_BYSTANDER_DISTANCE = (1.2, 4.5)  # m from the camera, along the floor
_BYSTANDER_FACING = (("person", 0.5), ("robot", 0.25), ("any", 0.25))  # whom a bystander faces, and how often


def _place_bystanders(
    rng: np.random.Generator,
    cfg: SamplerConfig,
    robot: RobotSpec,
    human: HumanSpec,
    sightlines: list[np.ndarray],
    discs: list[tuple[float, float, float]],
    half: tuple[float, float],
    band: str,
) -> tuple[HumanSpec, ...]:
    """``cfg.bystander_range`` other people standing in the robot's field of view, clear of everyone and of
    the sightlines to the palm, the target and the person (by a body's width from the person's, so the
    gesturing person stays in full view), each facing the person, the robot or anywhere (_BYSTANDER_FACING), with
    a non-pointing gesture of the config (the close band's, as the person's), the config's body and, with
    ``body_ranges`` "config", its stature, build and skin ranges. One may be left out where no free spot is
    found in 40 tries. ``discs`` is extended."""
    T = camera_pose(robot)
    C = T[:3, 3]
    heading = math.atan2(T[1, 2], T[0, 2])
    person = np.array([human.x, human.y])
    gestures = cfg.other_gestures
    if band == "close":
        gestures = tuple(g for g in gestures if g not in _HIGH_HAND) or gestures
    keep = cfg.body_ranges == "config" or cfg.body != "anny"
    out: list[HumanSpec] = []
    n = int(rng.integers(cfg.bystander_range[0], cfg.bystander_range[1] + 1))
    for _ in range(n):
        gesture = str(rng.choice(gestures))
        facing = _BYSTANDER_FACING[int(rng.choice(len(_BYSTANDER_FACING), p=[w for _, w in _BYSTANDER_FACING]))][0]
        height = round(float(rng.uniform(*cfg.height_range)), 4)
        build = round(float(rng.uniform(*cfg.build_range)), 4)
        skin = _rgb(_mix(rng, cfg.skin_tones)) if cfg.skin_tones is not None else None
        turn = rng.uniform(-25.0, 25.0)
        for _ in range(40):
            d = rng.uniform(*_BYSTANDER_DISTANCE)
            a = heading + math.radians(rng.uniform(-_DISTRACTOR_FOV_DEG, _DISTRACTOR_FOV_DEG))
            bx, by = round(float(C[0] + d * math.cos(a)), 4), round(float(C[1] + d * math.sin(a)), 4)
            clear = min(_sight_distance(C, Q, bx, by) for Q in sightlines) > HUMAN_RADIUS + 0.1
            if clear and _sight_distance(C, person, bx, by) > 2 * HUMAN_RADIUS + 0.1 and _free(bx, by, HUMAN_RADIUS, discs, half):
                break
        else:
            continue
        if facing == "person":
            yaw = math.degrees(math.atan2(person[1] - by, person[0] - bx)) + turn
        elif facing == "robot":
            yaw = math.degrees(math.atan2(C[1] - by, C[0] - bx)) + turn
        else:
            yaw = rng.uniform(-180.0, 180.0)
        out.append(
            HumanSpec(
                x=bx,
                y=by,
                gesture=gesture,
                yaw_deg=round(float((yaw + 180.0) % 360.0 - 180.0), 3),
                height=height if keep else None,
                build=build if keep else None,
                skin_color=skin if keep else None,
                body=cfg.body,
            )
        )
        discs.append((bx, by, HUMAN_RADIUS))
    return tuple(out)


def sample_views(scene: Scene, k: int, seed: int, band: str | None = None) -> tuple[RobotSpec, ...]:
    """``k`` robot poses from which the hand is in ``band`` (None: the scene's own band) and in view.

    The first is the scene's own robot pose when that qualifies (it does for sampled scenes and their
    own band); the rest are drawn around the person, clear of the person and the objects. Deterministic;
    raises :class:`NoViewsError` if fewer than ``k`` are found.
    """
    if k < 1:
        raise ValueError(f"sample_views: k must be >= 1, got {k}")
    own = band_of(predicted_hand_distance(scene))
    band = own if band is None else band
    if band not in BANDS:
        raise ValueError(f"sample_views: unknown band {band!r} (the scene's own hand distance is in no band)")
    person = _person_of(scene)
    blockers = _blockers(scene)
    views: list[RobotSpec] = []
    if own == band and hand_in_view(scene):
        views.append(scene.robot)
    discs = [(scene.human.x, scene.human.y, HUMAN_RADIUS)]
    discs += [(o.x, o.y, max_footprint_radius(o.class_name, o.scale)) for o in scene.objects]
    discs += [(b.x, b.y, HUMAN_RADIUS) for b in scene.bystanders]
    rng = stream(seed, "views", scene.seed, band)
    # Poses that also see the pointed object first (half the tries), then any pose that sees the hand.
    target_id = scene.human.target
    also = _target_view_test(scene) if target_id is not None else None
    second = None if target_id is None else _target_cylinder(scene.seed, scene.object(target_id))[0]
    for attempt in range(200 * k):
        if len(views) >= k:
            break
        framing = attempt < 100 * k
        robot = _place_robot(
            rng, scene, person, band, False, discs, blockers, 1, also=also if framing else None, second=second if framing else None
        )
        if robot is not None:
            views.append(robot)
    if len(views) < k:
        raise NoViewsError(f"sample_views: found only {len(views)} of {k} views in band {band!r} for scene {scene.name!r}")
    return tuple(views)
