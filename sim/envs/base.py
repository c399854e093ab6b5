"""What both pointcog environments share: the simulation they own, observations, actions, rendering.

An environment owns at most one :class:`sim.world.simulation.Simulation` at a time (the scene of
the current episode or round) and closes it on ``reset``, on a new round and on ``close``.
Observations are the robot's sensors only (``rgb``, ``depth``, ``odometry``, ``camera_pose``);
ground truth goes into ``info`` for evaluation and never into the observation. Their layout
fits the RL libraries: images are (H, W, C) (``depth`` has its channel axis, (H, W, 1)),
poses are flat vectors (``camera_pose`` is the 4x4 matrix row by row, 16 numbers). ``depth``
is float32 metres by default (``depth_format="metres"``: what a Kinect driver gives and
:func:`frame_from_observation` turns back into an RGBDFrame); ``depth_format="uint8"`` makes it
an 8-bit image (0 = no reading, 1..255 = 0..DEPTH_MAX metres) that Stable-Baselines3's image
check accepts and its CnnPolicy normalises. ``metadata["render_fps"]`` is the control rate
(1 / ``control_period``), so recorded videos play in real time.

:class:`LevelCache` keeps the first view of a scene (its observation and SimFrame) by seed, bounded in
bytes, for envs whose training episodes repeat a fixed set of scenes (Procgen's ``num_levels``): a reset
to a cached scene renders nothing and builds no simulation until the robot first moves.

Base motion is a discrete (v, omega) command held for one control period (``control_period``
seconds, the robot's kinematic model stepped at 30 Hz with its velocity and acceleration
limits): level k of ``MOTION_LEVELS`` times ``v_max`` / ``omega_max``. Discrete levels, like
Habitat's move/turn actions, keep the action space one that every RL library accepts
(MultiDiscrete), and a base that is commanded in steps is what a turtlebot's teleop does.
"""

from __future__ import annotations

import math
import reprlib
from collections import OrderedDict
from collections.abc import Iterator
from dataclasses import dataclass, replace
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from pointcog.types import Intrinsics, RGBDFrame
from sim.scene.spec import Scene
from sim.sensor.frame_io import overlay
from sim.world.simulation import SimFrame, Simulation

#: Command levels as fractions of v_max / omega_max; index 2 is "stand still".
MOTION_LEVELS = np.array([-1.0, -0.5, 0.0, 0.5, 1.0])
STILL = 2
PHYSICS_DT = 1.0 / 30.0
#: Depth observations are clipped to this range (metres); 0 = no reading, as in RGBDFrame.
DEPTH_MAX = 10.0
#: Bound of the pose observations (metres): far larger than any room.
POSE_MAX = 1.0e4
#: ``depth`` observation formats: float32 metres, or an 8-bit image of 0..DEPTH_MAX (0 = no reading).
DEPTH_FORMATS: tuple[str, ...] = ("metres", "uint8")


#: Default bound of a LevelCache (bytes of the arrays it holds).
LEVEL_CACHE_BYTES = 512 * 2**20


@dataclass(frozen=True)
class CachedLevel:
    """A scene's first view: what reset returns (the observation) and what the env keeps (scene, SimFrame)."""

    scene: Scene
    frame: SimFrame
    obs: dict[str, np.ndarray]

    @property
    def nbytes(self) -> int:
        f = self.frame
        arrays = [*self.obs.values(), f.frame.rgb, f.frame.depth, f.mask, f.clean_depth]
        return int(sum(np.asarray(a).nbytes for a in arrays))


class LevelCache:
    """First views of scenes by seed, least recently used dropped first beyond ``max_bytes``.

    The arrays are stored read-only and handed out as copies, so a caller that writes into an
    observation cannot change what a later reset of the same scene returns.
    """

    def __init__(self, max_bytes: int = LEVEL_CACHE_BYTES) -> None:
        if not isinstance(max_bytes, int) or max_bytes < 0:
            raise ValueError(f"max_bytes={max_bytes!r}: give an integer >= 0")
        self.max_bytes = max_bytes
        self._entries: OrderedDict[int, CachedLevel] = OrderedDict()
        self.nbytes = 0

    def __len__(self) -> int:
        return len(self._entries)

    def __contains__(self, seed: object) -> bool:
        return seed in self._entries

    def get(self, seed: int) -> CachedLevel | None:
        entry = self._entries.get(seed)
        if entry is not None:
            self._entries.move_to_end(seed)
        return entry

    def put(self, seed: int, entry: CachedLevel) -> None:
        """Keep ``entry`` for ``seed`` (an entry larger than the whole bound is not kept)."""
        for a in entry.obs.values():
            a.flags.writeable = False
        if seed in self._entries:
            self.nbytes -= self._entries.pop(seed).nbytes
        size = entry.nbytes
        if size > self.max_bytes:
            return
        self._entries[seed] = entry
        self.nbytes += size
        while self.nbytes > self.max_bytes:
            _, old = self._entries.popitem(last=False)
            self.nbytes -= old.nbytes


def depth_to_uint8(depth: np.ndarray) -> np.ndarray:
    """Metres (0 = no reading) as 8-bit levels of DEPTH_MAX / 255 m; a reading never becomes 0 (no reading)."""
    d = np.clip(np.nan_to_num(depth, nan=0.0, posinf=0.0, neginf=0.0), 0.0, DEPTH_MAX)
    levels = np.rint(d * (255.0 / DEPTH_MAX))
    return np.where(d > 0, np.maximum(levels, 1), 0).astype(np.uint8)


def frame_from_observation(obs: dict[str, np.ndarray], intrinsics: Intrinsics) -> RGBDFrame:
    """The RGBDFrame an observation holds (depth in metres, whichever its format; the camera pose as 4x4)."""
    depth = np.asarray(obs["depth"])
    depth = depth.reshape(depth.shape[:2])
    if depth.dtype == np.uint8:
        depth = depth.astype(np.float32) * np.float32(DEPTH_MAX / 255.0)
    return RGBDFrame(
        rgb=obs["rgb"], depth=depth, intrinsics=intrinsics, T_world_camera=np.asarray(obs["camera_pose"], dtype=np.float64).reshape(4, 4)
    )


def check_resolution(width: int, height: int) -> tuple[int, int]:
    for name, v, lo in (("width", width, 32), ("height", height, 24)):
        if not isinstance(v, (int, np.integer)) or isinstance(v, bool) or not lo <= v <= 1280:
            raise ValueError(f"{name}={v!r}: give an integer from {lo} to 1280 (e.g. 320x240 or 640x480)")
    return int(width), int(height)


_NOT_NUMBERS = (str, bytes, bool, complex, np.bool_, np.complexfloating, np.str_, np.bytes_)


def _entries(action: Any, limit: int = 64) -> Iterator[Any]:
    """The action's entries at any depth of nested lists and tuples (``[[2], [2], [True]]`` holds a boolean
    NumPy would read as 1), the first ``limit`` of them (an action that long is refused for its size)."""
    stack, seen = [action], 0
    while stack and seen < limit:
        x = stack.pop()
        if isinstance(x, (list, tuple)):
            stack.extend(reversed(x))
        else:
            seen += 1
            yield x


def numeric_action(action: Any, n: int, names: tuple[str, ...], what: str) -> np.ndarray:
    """The action's entries as float64, or a ValueError: strings, booleans and complex numbers are
    refused (NumPy would turn "1", True and 1+0j into 1.0 without a word)."""
    shown = reprlib.repr(action)
    bad = next((x for x in _entries(action) if isinstance(x, _NOT_NUMBERS)), None)
    if bad is not None:
        raise ValueError(
            f"action {shown}: entries must be {what}, got a {type(bad).__name__} ({reprlib.repr(bad)}); give {n}: {', '.join(names)}"
        )
    try:
        arr = np.asarray(action)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"action {shown} is not a sequence of {n} {what} ({', '.join(names)})") from exc
    if arr.dtype.kind not in "iuf":
        raise ValueError(f"action {shown}: entries must be {what}, got an array of {arr.dtype}; give {n}: {', '.join(names)}")
    return arr.astype(np.float64).reshape(-1)


def validate_integer_action(action: Any, nvec: np.ndarray, names: tuple[str, ...]) -> np.ndarray:
    """The action as int64 entries, or a ValueError naming the entry and the allowed range."""
    a = numeric_action(action, len(nvec), names, "integers")
    if a.shape != (len(nvec),):
        raise ValueError(f"action has {a.size} entries; give {len(nvec)}: {', '.join(names)}")
    for k, (v, n, name) in enumerate(zip(a, nvec, names)):
        if not math.isfinite(v):
            raise ValueError(f"action[{k}] ({name}) is {v}; give an integer in [0, {n - 1}]")
        if v != round(v) or not 0 <= v < n:
            raise ValueError(f"action[{k}] ({name}) = {v:g} is out of range; give an integer in [0, {n - 1}]")
    return a.astype(np.int64)


class SimulatedRobotEnv(gym.Env):
    """Base class: owns the simulation, builds observations, renders overlays, validates settings."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 2.0}  # an instance's: 1 / its control_period

    def __init__(
        self,
        width: int = 640,
        height: int = 480,
        control_period: float = 0.5,
        v_max: float = 0.4,
        omega_max: float = 1.2,
        render_mode: str | None = None,
        profile: str = "kinect",
        depth_format: str = "metres",
    ) -> None:
        self.width, self.height = check_resolution(width, height)
        if depth_format not in DEPTH_FORMATS:
            raise ValueError(f"depth_format={depth_format!r}: use one of {', '.join(DEPTH_FORMATS)}")
        self.depth_format = depth_format
        for name, v in (("control_period", control_period), ("v_max", v_max), ("omega_max", omega_max)):
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"{name}={v!r}: give a positive number")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode={render_mode!r}: use None or one of {self.metadata['render_modes']}")
        self.control_period = float(control_period)
        self.metadata = {**type(self).metadata, "render_fps": 1.0 / self.control_period}
        self.substeps = max(1, int(round(control_period / PHYSICS_DT)))
        self.v_max, self.omega_max = float(v_max), float(omega_max)
        self.render_mode = render_mode
        self.profile = profile
        self.intrinsics = Intrinsics.kinect_v1(self.width, self.height)
        self.observation_space = spaces.Dict(
            {
                "rgb": spaces.Box(0, 255, (self.height, self.width, 3), np.uint8),
                "depth": (
                    spaces.Box(0.0, DEPTH_MAX, (self.height, self.width, 1), np.float32)
                    if depth_format == "metres"
                    else spaces.Box(0, 255, (self.height, self.width, 1), np.uint8)
                ),
                # (x, y, yaw) the robot believes it is at (wheel odometry; metres, radians)
                "odometry": spaces.Box(-POSE_MAX, POSE_MAX, (3,), np.float32),
                # camera pose in the odometry frame (the 4x4 of pointcog.RGBDFrame.T_world_camera, row by row)
                "camera_pose": spaces.Box(-POSE_MAX, POSE_MAX, (16,), np.float32),
            }
        )
        self._sim: Simulation | None = None
        self._frame: SimFrame | None = None
        self._frame_index = 0
        self._closed = False
        self._ended = False  # the episode terminated or was truncated: step() waits for reset()

    # ------------------------------------------------------------------ simulation
    def _scene_for_env(self, scene: Scene) -> Scene:
        """The scene at this env's resolution and sensor profile."""
        return replace(scene, sensor=replace(scene.sensor, width=self.width, height=self.height, profile=self.profile))

    def _load(self, scene: Scene) -> None:
        """Close the current simulation and build ``scene``'s."""
        self._close_sim()
        self._sim = Simulation(self._scene_for_env(scene))

    def _close_sim(self) -> None:
        if self._sim is not None:
            self._sim.close()
            self._sim = None
        self._frame = None

    def _drive(self, v_fraction: float, w_fraction: float) -> bool:
        """Hold (v, omega) = fractions of (v_max, omega_max) for a control period; False when the
        robot bumped into something."""
        assert self._sim is not None
        v, w = float(v_fraction) * self.v_max, float(w_fraction) * self.omega_max
        ok = True
        for _ in range(self.substeps):
            ok = self._sim.step(v, w, PHYSICS_DT) and ok
        return ok

    def _observe(self) -> dict[str, np.ndarray]:
        assert self._sim is not None
        self._frame = self._sim.render(self._frame_index)
        self._frame_index += 1
        f = self._frame.frame
        if self.depth_format == "uint8":
            depth = depth_to_uint8(f.depth)
        else:
            depth = np.clip(np.nan_to_num(f.depth, nan=0.0, posinf=0.0, neginf=0.0), 0.0, DEPTH_MAX).astype(np.float32)
        return {
            "rgb": np.ascontiguousarray(f.rgb, dtype=np.uint8),
            "depth": depth[:, :, None],
            "odometry": np.asarray(self._sim.robot.odometry, dtype=np.float32),
            "camera_pose": np.asarray(f.T_world_camera, dtype=np.float32).reshape(16),
        }

    @property
    def sim_frame(self) -> SimFrame | None:
        """The last rendered frame with its ground truth (for evaluation and reports, not for policies)."""
        return self._frame

    def _check_open(self) -> None:
        if self._closed:
            raise RuntimeError(f"{type(self).__name__} is closed; make a new one with gymnasium.make")

    def _check_step(self) -> None:
        """Before a step: the env is open, reset, and its episode has not ended."""
        self._check_open()
        if self._frame is None:
            raise RuntimeError("call reset() before step()")
        if self._ended:
            raise RuntimeError(f"{type(self).__name__}: the episode has ended (terminated or truncated); call reset() before step()")

    # ------------------------------------------------------------------ gymnasium API
    def render(self) -> np.ndarray | None:
        """The robot's view with the ground-truth boxes, ray and target outline, and the episode status."""
        if self.render_mode is None:
            return None
        if self._frame is None:
            return np.zeros((self.height, self.width, 3), dtype=np.uint8)
        sf = self._frame
        img = overlay(sf.frame.rgb, sf.truth, sf.mask, sf.frame.intrinsics)
        import cv2

        for k, line in enumerate(self._status_lines()):
            y = 18 + 18 * k
            cv2.putText(img, line, (8, y), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (255, 255, 255), 2, cv2.LINE_AA)
            cv2.putText(img, line, (8, y), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 0, 0), 1, cv2.LINE_AA)
        return img

    def _status_lines(self) -> list[str]:
        return []

    def close(self) -> None:
        """Free the simulation (PyBullet client, renderer); safe to call twice."""
        self._close_sim()
        self._closed = True
        super().close()
