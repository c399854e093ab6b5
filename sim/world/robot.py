"""The simulated Turtlebot 2: a kinematic differential-drive base carrying a Kinect.

The robot is a fixed-base PyBullet body that is teleported each step (no
dynamics): unicycle kinematics with velocity and acceleration limits, arc
integration, and collision checks against every other body in the world.
Odometry integrates the measured velocities with optional, seeded noise, so the
pipeline can be given the pose the robot believes in while ground truth keeps
the true one. Geometry lives in ``assets/robots/turtlebot2.urdf`` only: PyBullet
loads it for collisions and :func:`load_urdf_model` parses its ``<visual>``
elements for the renderer's meshes and the fixed link offsets.
"""

from __future__ import annotations

import math
import numbers
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import pybullet as p
import trimesh

from sim.resources import resource_path
from sim.world.parts import VisualPart
from sim.world.physics import World

URDF_PATH = resource_path("robots", "turtlebot2.urdf")
CAMERA_LINK = "camera_optical"

# Renderer surface properties by URDF material name (everything else: matte plastic).
_SURFACE: dict[str, tuple[float, float]] = {"aluminium": (0.35, 0.9)}


@dataclass(frozen=True)
class DriveLimits:
    """Kobuki drive limits: speeds in m/s and rad/s, accelerations in m/s^2 and rad/s^2."""

    max_v: float = 0.7
    max_omega: float = 3.14
    max_accel: float = 1.0
    max_alpha: float = 3.0

    def __post_init__(self) -> None:
        for name in ("max_v", "max_omega", "max_accel", "max_alpha"):
            value = getattr(self, name)
            if not (isinstance(value, numbers.Real) and math.isfinite(value) and float(value) > 0):
                raise ValueError(f"DriveLimits.{name} must be a positive finite number, got {value!r}")


@dataclass(frozen=True)
class OdometryNoise:
    """Wheel-odometry error model; the default is noise-free.

    Each step the measured velocities are ``v * (1 + v_sigma * n1)`` and
    ``omega + omega_sigma * |omega| * n2 + drift_per_m * v`` with n1, n2 standard
    normal: ``v_sigma`` and ``omega_sigma`` are fractional, ``drift_per_m`` is a
    systematic heading drift in radians per metre driven (wheel-radius mismatch).
    """

    v_sigma: float = 0.0
    omega_sigma: float = 0.0
    drift_per_m: float = 0.0

    def __post_init__(self) -> None:
        for name in ("v_sigma", "omega_sigma", "drift_per_m"):
            value = getattr(self, name)
            if not (isinstance(value, numbers.Real) and math.isfinite(value)):
                raise ValueError(f"OdometryNoise.{name} must be a finite number, got {value!r}")
        if self.v_sigma < 0 or self.omega_sigma < 0:
            raise ValueError(f"OdometryNoise sigmas must be >= 0, got {self.v_sigma}, {self.omega_sigma}")

    @classmethod
    def typical(cls) -> OdometryNoise:
        """A Kobuki-like error: 2 % speed, 5 % turn rate, 0.01 rad (0.6 deg) heading drift per metre."""
        return cls(v_sigma=0.02, omega_sigma=0.05, drift_per_m=0.01)

    @property
    def random(self) -> bool:
        return self.v_sigma > 0 or self.omega_sigma > 0


@dataclass(frozen=True)
class VisualSpec:
    """One URDF ``<visual>``: primitive geometry in its link's frame."""

    link: str
    kind: str  # "cylinder" | "box" | "sphere"
    size: tuple[float, ...]  # (radius, length) | (x, y, z) | (radius,)
    T_link_visual: np.ndarray
    material: str
    rgba: tuple[float, float, float, float]


@dataclass(frozen=True)
class UrdfModel:
    """The parts of a fixed-joint URDF that the simulator needs."""

    root: str
    T_root_link: dict[str, np.ndarray]
    visuals: tuple[VisualSpec, ...]


def _origin(elem: ET.Element | None) -> np.ndarray:
    """4x4 transform of a URDF ``<origin xyz rpy>`` (rpy: fixed-axis roll, pitch, yaw)."""
    T = np.eye(4)
    if elem is None:
        return T
    xyz = [float(v) for v in elem.get("xyz", "0 0 0").split()]
    r, pch, y = (float(v) for v in elem.get("rpy", "0 0 0").split())
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(pch), math.sin(pch), math.cos(y), math.sin(y)
    T[:3, :3] = np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )
    T[:3, 3] = xyz
    return T


def _rgba(color: ET.Element, path: str) -> tuple[float, float, float, float]:
    """A URDF ``<color rgba="r g b a">`` as four floats; ValueError naming the file when it is not four numbers."""
    values = color.get("rgba", "").split()
    try:
        r, g, b, a = (float(v) for v in values)
    except ValueError:
        raise ValueError(f"{path}: <color rgba={' '.join(values)!r}> is not four numbers") from None
    return r, g, b, a


def _joint_link(joint: ET.Element, end: str, path: str) -> str:
    """The link named by a joint's ``<child link=...>`` or ``<parent link=...>``; ValueError naming the file without."""
    elem = joint.find(end)
    link = None if elem is None else elem.get("link")
    if not link:
        raise ValueError(f"{path}: joint {joint.get('name')!r} has no <{end} link=...>")
    return link


@lru_cache(maxsize=8)
def load_urdf_model(path: str = str(URDF_PATH)) -> UrdfModel:
    """Parse link offsets and visuals of a URDF whose joints are all fixed."""
    robot = ET.parse(path).getroot()
    colors = {m.get("name", ""): _rgba(c, path) for m in robot.findall("material") if (c := m.find("color")) is not None}
    links = [link.get("name", "") for link in robot.findall("link")]
    parent_of: dict[str, tuple[str, np.ndarray]] = {}
    for joint in robot.findall("joint"):
        if joint.get("type") != "fixed":
            raise ValueError(f"{path}: joint {joint.get('name')!r} is {joint.get('type')!r}; only fixed joints are supported")
        child, parent = _joint_link(joint, "child", path), _joint_link(joint, "parent", path)
        parent_of[child] = (parent, _origin(joint.find("origin")))
    roots = [name for name in links if name not in parent_of]
    if len(roots) != 1:
        raise ValueError(f"{path}: expected one root link, found {roots}")

    T_root_link: dict[str, np.ndarray] = {roots[0]: np.eye(4)}

    def resolve(name: str) -> np.ndarray:
        if name not in T_root_link:
            parent, T_parent_child = parent_of[name]
            T_root_link[name] = resolve(parent) @ T_parent_child
        return T_root_link[name]

    for name in links:
        resolve(name)

    visuals = []
    for link in robot.findall("link"):
        for vis in link.findall("visual"):
            geom = vis.find("geometry")
            shape = geom[0] if geom is not None and len(geom) else None
            if shape is None or shape.tag not in ("cylinder", "box", "sphere"):
                raise ValueError(f"{path}: link {link.get('name')!r} has an unsupported visual geometry")
            if shape.tag == "cylinder":
                size: tuple[float, ...] = (float(shape.get("radius", "")), float(shape.get("length", "")))
            elif shape.tag == "box":
                size = tuple(float(v) for v in shape.get("size", "").split())
            else:
                size = (float(shape.get("radius", "")),)
            mat = vis.find("material")
            mat_name = "" if mat is None else mat.get("name", "")
            inline = None if mat is None else mat.find("color")
            rgba = _rgba(inline, path) if inline is not None else colors.get(mat_name, (0.5, 0.5, 0.5, 1.0))
            visuals.append(VisualSpec(link.get("name", ""), shape.tag, size, _origin(vis.find("origin")), mat_name, rgba))
    return UrdfModel(roots[0], T_root_link, tuple(visuals))


def _mesh(spec: VisualSpec) -> trimesh.Trimesh:
    """A trimesh of one URDF visual, in its link's frame."""
    if spec.kind == "cylinder":
        mesh = trimesh.creation.cylinder(radius=spec.size[0], height=spec.size[1], sections=64)
    elif spec.kind == "box":
        mesh = trimesh.creation.box(extents=spec.size)
    else:
        mesh = trimesh.creation.icosphere(subdivisions=2, radius=spec.size[0])
    mesh.apply_transform(spec.T_link_visual)
    return mesh


@lru_cache(maxsize=8)
def _cached_meshes(path: str = str(URDF_PATH)) -> tuple[trimesh.Trimesh, ...]:
    """Visual meshes of a URDF (its model is cached too): built once per process, shared read-only."""
    return tuple(_mesh(spec) for spec in load_urdf_model(path).visuals)


def camera_offset(camera_pitch_deg: float, model: UrdfModel | None = None) -> np.ndarray:
    """Base -> Kinect optical frame (4x4): the URDF's camera link tilted ``camera_pitch_deg`` about the
    optical x axis (= base -y; + looks down). The one place this offset is computed."""
    model = load_urdf_model() if model is None else model
    pitch = math.radians(camera_pitch_deg)
    c, s = math.cos(-pitch), math.sin(-pitch)
    R_pitch = np.eye(4)
    R_pitch[1:3, 1:3] = [[c, -s], [s, c]]
    return model.T_root_link[CAMERA_LINK] @ R_pitch


def _pose_matrix(x: float, y: float, yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    T = np.eye(4)
    T[:2, :2] = [[c, -s], [s, c]]
    T[0, 3], T[1, 3] = x, y
    return T


def _wrap(angle: float) -> float:
    return math.atan2(math.sin(angle), math.cos(angle))


def _real(name: str, value: object) -> float:
    """``value`` as a finite float, else ValueError naming it."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not math.isfinite(float(value)):
        raise ValueError(f"{name} must be a finite number, got {value!r}")
    return float(value)


def _arc(x: float, y: float, yaw: float, v: float, omega: float, dt: float) -> tuple[float, float, float]:
    """Exact unicycle motion at constant (v, omega) for dt: the chord of the arc."""
    half = 0.5 * omega * dt
    chord = v * dt * (math.sin(half) / half if abs(half) > 1e-12 else 1.0 - half * half / 6.0)
    heading = yaw + half
    return x + chord * math.cos(heading), y + chord * math.sin(heading), _wrap(yaw + omega * dt)


class Turtlebot:
    """A kinematic Turtlebot 2 in a :class:`World`, with odometry and a Kinect camera frame.

    ``camera_pitch_deg`` tilts the optical frame nose-down (positive = looking
    down) about the camera's own x axis; the Kinect's meshes do not tilt.
    ``physical=False`` adds no PyBullet body (nothing to collide with): for a robot that is only placed
    (:meth:`reset`), never driven; its poses, links and camera are the same.
    """

    def __init__(
        self,
        world: World,
        x: float,
        y: float,
        yaw: float,
        rng: np.random.Generator | None = None,
        odometry_noise: OdometryNoise | None = None,
        limits: DriveLimits = DriveLimits(),
        camera_pitch_deg: float = 0.0,
        name: str = "robot",
        physical: bool = True,
    ) -> None:
        self.noise = odometry_noise if odometry_noise is not None else OdometryNoise()
        if self.noise.random and rng is None:
            raise ValueError("noisy odometry needs an rng, e.g. sim.rng.stream(seed, 'odometry')")
        if name in world.bodies:
            raise ValueError(f"a body named {name!r} already exists in this world")
        self.world, self.name, self.limits, self.rng = world, name, limits, rng
        self.model = load_urdf_model()
        self._T_base_link = {k: v.copy() for k, v in self.model.T_root_link.items()}
        self.set_camera_pitch(camera_pitch_deg)
        self._parts: tuple[tuple[VisualPart, str], ...] | None = None
        # Visual shapes are skipped: the renderer draws the robot from load_urdf_model (PyBullet's
        # copies would only cost 6 ms per robot); collision shapes and links are unchanged.
        self.physical = physical
        if physical:
            body = p.loadURDF(str(URDF_PATH), [0, 0, 0], useFixedBase=True, flags=p.URDF_IGNORE_VISUAL_SHAPES, physicsClientId=world.client)
            world.add_body(name, body)
        self.reset(x, y, yaw)

    # ---- state -------------------------------------------------------------------
    def set_camera_pitch(self, camera_pitch_deg: float) -> None:
        """Tilt the optical frame ``camera_pitch_deg`` nose-down from the URDF's camera link (the meshes stay)."""
        pitch_deg = _real("camera_pitch_deg", camera_pitch_deg)
        self.camera_pitch_deg = pitch_deg
        self._T_base_link[CAMERA_LINK] = camera_offset(pitch_deg, self.model)
        self.T_base_camera: np.ndarray = self._T_base_link[CAMERA_LINK]

    def reset(self, x: float, y: float, yaw: float) -> None:
        """Teleport to (x, y, yaw) at rest; odometry restarts at the true pose (no collision check)."""
        x, y, yaw = _real("x", x), _real("y", y), _wrap(_real("yaw", yaw))
        self._pose = (x, y, yaw)
        self._odom = (x, y, yaw)
        self._vel = (0.0, 0.0)
        if self.physical:
            self.world.set_pose(self.name, np.array([x, y, 0.0]), yaw)

    @property
    def pose(self) -> tuple[float, float, float]:
        """True (x, y, yaw) of the base footprint."""
        return self._pose

    @property
    def odometry(self) -> tuple[float, float, float]:
        """(x, y, yaw) the robot believes it is at."""
        return self._odom

    @property
    def velocity(self) -> tuple[float, float]:
        """Actual (v, omega) after the last step."""
        return self._vel

    # ---- motion ------------------------------------------------------------------
    def step(self, v: float, omega: float, dt: float) -> bool:
        """Drive (v, omega) for dt seconds; False (and stopped, not moved) if that would collide."""
        if not self.physical:
            raise RuntimeError(f"robot {self.name!r} was made with physical=False (placed only): it has no body to drive")
        v_cmd, w_cmd, dt = _real("v", v), _real("omega", omega), _real("dt", dt)
        if dt <= 0:
            raise ValueError(f"dt must be positive, got {dt!r}")
        lim = self.limits
        v_cmd = min(max(v_cmd, -lim.max_v), lim.max_v)
        w_cmd = min(max(w_cmd, -lim.max_omega), lim.max_omega)
        v0, w0 = self._vel
        dv, dw = lim.max_accel * dt, lim.max_alpha * dt
        v1 = v0 + min(max(v_cmd - v0, -dv), dv)
        w1 = w0 + min(max(w_cmd - w0, -dw), dw)

        new_pose = _arc(*self._pose, v1, w1, dt)
        self.world.set_pose(self.name, np.array([new_pose[0], new_pose[1], 0.0]), new_pose[2])
        if self.world.contacts(self.name):
            x, y, yaw = self._pose
            self.world.set_pose(self.name, np.array([x, y, 0.0]), yaw)
            self._vel = (0.0, 0.0)
            return False
        self._pose, self._vel = new_pose, (v1, w1)

        v_m, w_m = v1, w1
        n = self.noise
        if n.random and self.rng is not None:  # (a random noise always has its rng: __init__ checks)
            n1, n2 = (float(z) for z in self.rng.standard_normal(2))
            v_m = v1 * (1.0 + n.v_sigma * n1)
            w_m = w1 + n.omega_sigma * abs(w1) * n2
        if n.drift_per_m:
            w_m += n.drift_per_m * v1
        self._odom = _arc(*self._odom, v_m, w_m, dt)
        return True

    def drive(self, v: float, omega: float, duration: float, dt: float = 0.02) -> bool:
        """Hold the command (v, omega) for ``duration`` seconds; False as soon as a step collides."""
        duration, dt = _real("duration", duration), _real("dt", dt)
        if duration < 0 or dt <= 0:
            raise ValueError(f"duration must be >= 0 and dt > 0, got {duration!r}, {dt!r}")
        n_full = int(math.floor(duration / dt + 1e-9))
        rest = duration - n_full * dt
        for _ in range(n_full):
            if not self.step(v, omega, dt):
                return False
        if rest > 1e-9:
            return self.step(v, omega, rest)
        return True

    # ---- frames and meshes -------------------------------------------------------
    def T_world_base(self, odometry: bool = False) -> np.ndarray:
        """4x4 pose of the base footprint (true, or as odometry has it)."""
        return _pose_matrix(*(self._odom if odometry else self._pose))

    def T_world_camera(self, odometry: bool = False) -> np.ndarray:
        """4x4 pose of the Kinect colour camera, OpenCV optical frame."""
        return self.T_world_base(odometry) @ self.T_base_camera

    def link_poses(self) -> dict[str, np.ndarray]:
        """World pose of every URDF link at the true pose (fixed offsets, no PyBullet calls)."""
        T = self.T_world_base()
        return {name: T @ T_bl for name, T_bl in self._T_base_link.items()}

    def visual_parts(self) -> tuple[tuple[VisualPart, str], ...]:
        """(part, link name) for every URDF visual; meshes are in the link frame, built once."""
        if self._parts is None:
            parts = []
            default = self.model is load_urdf_model()
            meshes = _cached_meshes() if default else tuple(_mesh(spec) for spec in self.model.visuals)
            for i, spec in enumerate(self.model.visuals):
                roughness, metallic = _SURFACE.get(spec.material, (0.8, 0.0))
                part = VisualPart(
                    name=f"{self.name}/{spec.link}/{i}",
                    mesh=meshes[i],
                    color=(float(spec.rgba[0]), float(spec.rgba[1]), float(spec.rgba[2])),
                    instance="robot",
                    roughness=roughness,
                    metallic=metallic,
                )
                parts.append((part, spec.link))
            self._parts = tuple(parts)
        return self._parts
