"""Frame and ground-truth types shared by the simulator and the pipeline.

Conventions (docs/design.md, "Frames and conventions"): metres, world z up, camera in the OpenCV optical
frame (x right, y down, z forward), angles in radians. These types never import
``sim``: a real Kinect driver can build an :class:`RGBDFrame` just as well.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

#: Hand-distance bands of the thesis's Table 2.6 (metres, [low, high)).
BANDS: dict[str, tuple[float, float]] = {
    "close": (0.5, 1.0),
    "mid": (1.0, 1.7),
    "far": (1.7, 4.5),
}

#: Reserved instance ids in instance masks; floor objects use OBJECT_ID_BASE + k.
INSTANCE_IDS: dict[str, int] = {
    "none": 0,
    "floor": 1,
    "wall": 2,
    "robot": 3,
    "human": 4,
    "hand": 5,  # the gesturing hand
    "other_hand": 6,
}
OBJECT_ID_BASE = 10
#: People besides the one who gestures to the robot (a scene's ``bystanders``) at most, and where their ids
#: start: bystander k's body and hands take the three ids :func:`bystander_instance_ids` gives, from the top
#: of the mask's 8 bits down, so objects keep OBJECT_ID_BASE + k.
MAX_BYSTANDERS = 6


def bystander_instance_ids(k: int) -> tuple[int, int, int]:
    """(body, gesturing hand, other hand) instance ids of bystander ``k`` (0-based): 253-255 for the first."""
    if not 0 <= k < MAX_BYSTANDERS:
        raise ValueError(f"bystander index {k} must be in 0..{MAX_BYSTANDERS - 1}")
    top = 255 - 3 * k
    return (top - 2, top - 1, top)


def band_of(distance: float) -> str | None:
    """Name of the Table 2.6 band that ``distance`` (metres) falls in, or None."""
    if not math.isfinite(distance):
        return None
    for name, (low, high) in BANDS.items():
        if low <= distance < high:
            return name
    return None


@dataclass(frozen=True)
class Intrinsics:
    """Pinhole intrinsics of a camera whose depth is registered to colour."""

    fx: float
    fy: float
    cx: float
    cy: float
    width: int
    height: int

    def __post_init__(self) -> None:
        for name in ("fx", "fy", "cx", "cy"):
            value = getattr(self, name)
            if not math.isfinite(value):
                raise ValueError(f"Intrinsics.{name} must be finite, got {value!r}")
        if self.fx <= 0 or self.fy <= 0:
            raise ValueError(f"Intrinsics focal lengths must be positive, got fx={self.fx}, fy={self.fy}")
        if self.width < 1 or self.height < 1:
            raise ValueError(f"Intrinsics size must be positive, got {self.width}x{self.height}")

    @classmethod
    def kinect_v1(cls, width: int = 640, height: int = 480) -> Intrinsics:
        """Kinect v1 colour camera: about 57 x 43 degrees field of view at 640x480.

        Square pixels with f = 589.3 px at 640 wide (57.0 deg horizontal, 44.3 vertical);
        scaled linearly for other resolutions.
        """
        s = width / 640.0
        f = 589.3 * s
        return cls(fx=f, fy=f, cx=(width - 1) / 2.0, cy=(height - 1) / 2.0, width=width, height=height)

    @property
    def K(self) -> np.ndarray:
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    @property
    def fov_deg(self) -> tuple[float, float]:
        return (
            math.degrees(2 * math.atan(self.width / (2 * self.fx))),
            math.degrees(2 * math.atan(self.height / (2 * self.fy))),
        )

    def project(self, points_camera: np.ndarray) -> np.ndarray:
        """Project (N,3) camera-frame points to (N,2) pixel coordinates (u, v)."""
        p = np.asarray(points_camera, dtype=np.float64).reshape(-1, 3)
        z = p[:, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            u = self.fx * p[:, 0] / z + self.cx
            v = self.fy * p[:, 1] / z + self.cy
        return np.stack([u, v], axis=1)

    def backproject(self, depth: np.ndarray) -> np.ndarray:
        """Organised (H,W,3) camera-frame points from a metric depth image (0 = invalid -> 0)."""
        depth = np.asarray(depth, dtype=np.float32)
        h, w = depth.shape
        u = np.arange(w, dtype=np.float32)[None, :]
        v = np.arange(h, dtype=np.float32)[:, None]
        x = (u - np.float32(self.cx)) / np.float32(self.fx) * depth
        y = (v - np.float32(self.cy)) / np.float32(self.fy) * depth
        return np.stack([x, y, depth], axis=-1)

    def to_dict(self) -> dict[str, Any]:
        return {"fx": self.fx, "fy": self.fy, "cx": self.cx, "cy": self.cy, "width": self.width, "height": self.height}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Intrinsics:
        return cls(float(d["fx"]), float(d["fy"]), float(d["cx"]), float(d["cy"]), int(d["width"]), int(d["height"]))


@dataclass(frozen=True)
class RGBDFrame:
    """One registered RGB-D frame, as a real or simulated Kinect gives it.

    ``depth`` is float32 metres with 0 meaning "no reading"; ``T_world_camera``
    (4x4, optical frame) comes from odometry when the robot knows it.
    """

    rgb: np.ndarray
    depth: np.ndarray
    intrinsics: Intrinsics
    T_world_camera: np.ndarray | None = None
    stamp: float = 0.0

    def __post_init__(self) -> None:
        rgb, depth = self.rgb, self.depth
        if not isinstance(rgb, np.ndarray) or rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8:
            raise ValueError(
                f"RGBDFrame.rgb must be an (H,W,3) uint8 array, got {getattr(rgb, 'shape', None)} {getattr(rgb, 'dtype', type(rgb))}"
            )
        if not isinstance(depth, np.ndarray) or depth.ndim != 2 or depth.dtype != np.float32:
            raise ValueError(
                f"RGBDFrame.depth must be an (H,W) float32 array in metres, "
                f"got {getattr(depth, 'shape', None)} {getattr(depth, 'dtype', type(depth))}"
            )
        if depth.shape != rgb.shape[:2]:
            raise ValueError(f"RGBDFrame.depth {depth.shape} is not registered to rgb {rgb.shape[:2]}")
        if (self.intrinsics.height, self.intrinsics.width) != depth.shape:
            raise ValueError(
                f"RGBDFrame.intrinsics are for {self.intrinsics.width}x{self.intrinsics.height}, "
                f"the images are {depth.shape[1]}x{depth.shape[0]}"
            )
        if self.T_world_camera is not None:
            T = np.asarray(self.T_world_camera, dtype=np.float64)
            if T.shape != (4, 4) or not np.all(np.isfinite(T)):
                raise ValueError("RGBDFrame.T_world_camera must be a finite 4x4 matrix")

    @property
    def K(self) -> np.ndarray:
        return self.intrinsics.K

    @property
    def shape(self) -> tuple[int, int]:
        h, w = self.depth.shape  # (H,W): checked on construction
        return h, w


@dataclass(frozen=True)
class Ray:
    """A half-line ``origin + s * direction`` (s >= 0), direction of unit length."""

    origin: np.ndarray
    direction: np.ndarray

    def __post_init__(self) -> None:
        o = np.asarray(self.origin, dtype=np.float64).reshape(3)
        d = np.asarray(self.direction, dtype=np.float64).reshape(3)
        n = float(np.linalg.norm(d))
        if not (np.all(np.isfinite(o)) and math.isfinite(n) and n > 0):
            raise ValueError(f"Ray needs a finite origin and a non-zero direction, got {o}, {d}")
        object.__setattr__(self, "origin", o)
        object.__setattr__(self, "direction", d / n)

    def transformed(self, T: np.ndarray) -> Ray:
        """This ray expressed in another frame: T maps this frame's points to the other's."""
        T = np.asarray(T, dtype=np.float64)
        return Ray(T[:3, :3] @ self.origin + T[:3, 3], T[:3, :3] @ self.direction)

    def distance_to(self, points: np.ndarray) -> np.ndarray:
        """Distance from each (N,3) point to the half-line."""
        p = np.asarray(points, dtype=np.float64).reshape(-1, 3) - self.origin
        s = np.clip(p @ self.direction, 0.0, None)
        return np.linalg.norm(p - s[:, None] * self.direction, axis=1)

    def to_dict(self) -> dict[str, list[float]]:
        return {"origin": _round(self.origin), "direction": _round(self.direction)}

    @classmethod
    def from_dict(cls, d: dict[str, Any] | None) -> Ray | None:
        return None if d is None else cls(np.array(d["origin"]), np.array(d["direction"]))


@dataclass(frozen=True)
class ObjectTruth:
    """Ground truth of one floor object."""

    id: str
    class_name: str
    instance_id: int
    pose_world: np.ndarray  # 4x4
    box_min_world: np.ndarray  # axis-aligned 3D box, world frame
    box_max_world: np.ndarray
    box_2d: tuple[float, float, float, float] | None  # visible pixels, xyxy
    visible_pixels: int

    def to_dict(self) -> dict[str, Any]:
        return {
            "id": self.id,
            "class": self.class_name,
            "instance_id": self.instance_id,
            "pose_world": _round(self.pose_world),
            "box_min_world": _round(self.box_min_world),
            "box_max_world": _round(self.box_max_world),
            "box_2d": None if self.box_2d is None else _round(self.box_2d),
            "visible_pixels": self.visible_pixels,
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> ObjectTruth:
        return cls(
            id=d["id"],
            class_name=d["class"],
            instance_id=int(d["instance_id"]),
            pose_world=np.array(d["pose_world"], dtype=np.float64),
            box_min_world=np.array(d["box_min_world"], dtype=np.float64),
            box_max_world=np.array(d["box_max_world"], dtype=np.float64),
            box_2d=None if d["box_2d"] is None else tuple(d["box_2d"]),
            visible_pixels=int(d["visible_pixels"]),
        )


@dataclass(frozen=True)
class PersonTruth:
    """Ground truth of a bystander: someone in the scene who is not gesturing to the robot.

    Boxes are pixels, xyxy, of the visible pixels (None when not visible): ``human_box`` the body with both
    hands, as the gesturing person's; ``instance_ids`` (body, gesturing hand, other hand) in the mask."""

    index: int
    gesture: str
    instance_ids: tuple[int, int, int]
    human_box: tuple[float, float, float, float] | None
    hand_box: tuple[float, float, float, float] | None
    other_hand_box: tuple[float, float, float, float] | None
    visible_pixels: int
    position_world: np.ndarray  # (x, y) of the footprint's centre on the floor

    def to_dict(self) -> dict[str, Any]:
        def box(b: Any) -> Any:
            return None if b is None else _round(b)

        return {
            "index": self.index,
            "gesture": self.gesture,
            "instance_ids": list(self.instance_ids),
            "human_box": box(self.human_box),
            "hand_box": box(self.hand_box),
            "other_hand_box": box(self.other_hand_box),
            "visible_pixels": self.visible_pixels,
            "position_world": _round(self.position_world),
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> PersonTruth:
        def box(b: Any) -> Any:
            return None if b is None else tuple(float(v) for v in b)

        body, hand, other = (int(v) for v in d["instance_ids"])
        return cls(
            index=int(d["index"]),
            gesture=d["gesture"],
            instance_ids=(body, hand, other),
            human_box=box(d["human_box"]),
            hand_box=box(d["hand_box"]),
            other_hand_box=box(d["other_hand_box"]),
            visible_pixels=int(d["visible_pixels"]),
            position_world=np.array(d["position_world"], dtype=np.float64),
        )


@dataclass(frozen=True)
class GroundTruth:
    """Everything the simulator knows about one frame (docs/design.md, "Frames and conventions").

    Boxes are pixels, xyxy, of the visible pixels; None when not visible. Rays
    are None for non-pointing gestures. ``scene`` holds the scene parameters
    that made the frame, so the frame can be re-rendered from its truth alone. ``bystanders``: the other
    people in view or not (written only when a scene has some, so one-person frames keep their bytes).
    """

    seed: int
    frame_index: int
    gesture: str
    is_pointing: bool
    hand_side: str
    hand_box: tuple[float, float, float, float] | None
    human_box: tuple[float, float, float, float] | None
    ray_camera: Ray | None
    ray_world: Ray | None
    head_fingertip_world: Ray | None
    elbow_wrist_world: Ray | None
    fingertip_world: np.ndarray
    target_id: str | None
    objects: tuple[ObjectTruth, ...]
    hand_distance: float
    band: str | None
    T_world_camera: np.ndarray  # true pose (odometry may differ)
    sensor_profile: str
    scene: dict[str, Any] = field(default_factory=dict)
    bystanders: tuple[PersonTruth, ...] = ()

    @property
    def human_boxes(self) -> list[tuple[float, float, float, float]]:
        """Every visible person's box: the gesturing person's first, then the bystanders' in order."""
        boxes = [self.human_box] + [b.human_box for b in self.bystanders]
        return [b for b in boxes if b is not None]

    def object(self, object_id: str) -> ObjectTruth:
        for o in self.objects:
            if o.id == object_id:
                return o
        raise KeyError(f"no object with id {object_id!r} in this frame (ids: {[o.id for o in self.objects]})")

    def to_dict(self) -> dict[str, Any]:
        def ray(r: Ray | None) -> Any:
            return None if r is None else r.to_dict()

        out = {
            "seed": self.seed,
            "frame_index": self.frame_index,
            "gesture": self.gesture,
            "is_pointing": self.is_pointing,
            "hand_side": self.hand_side,
            "hand_box": None if self.hand_box is None else _round(self.hand_box),
            "human_box": None if self.human_box is None else _round(self.human_box),
            "ray_camera": ray(self.ray_camera),
            "ray_world": ray(self.ray_world),
            "head_fingertip_world": ray(self.head_fingertip_world),
            "elbow_wrist_world": ray(self.elbow_wrist_world),
            "fingertip_world": _round(self.fingertip_world),
            "target_id": self.target_id,
            "objects": [o.to_dict() for o in self.objects],
            "hand_distance": round(float(self.hand_distance), 6),
            "band": self.band,
            "T_world_camera": _round(self.T_world_camera),
            "sensor_profile": self.sensor_profile,
            "instance_ids": {**INSTANCE_IDS, "object_base": OBJECT_ID_BASE},
            "scene": self.scene,
        }
        if self.bystanders:
            out["bystanders"] = [b.to_dict() for b in self.bystanders]
        return out

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> GroundTruth:
        return cls(
            seed=int(d["seed"]),
            frame_index=int(d["frame_index"]),
            gesture=d["gesture"],
            is_pointing=bool(d["is_pointing"]),
            hand_side=d["hand_side"],
            hand_box=None if d["hand_box"] is None else tuple(d["hand_box"]),
            human_box=None if d["human_box"] is None else tuple(d["human_box"]),
            ray_camera=Ray.from_dict(d["ray_camera"]),
            ray_world=Ray.from_dict(d["ray_world"]),
            head_fingertip_world=Ray.from_dict(d["head_fingertip_world"]),
            elbow_wrist_world=Ray.from_dict(d["elbow_wrist_world"]),
            fingertip_world=np.array(d["fingertip_world"], dtype=np.float64),
            target_id=d["target_id"],
            objects=tuple(ObjectTruth.from_dict(o) for o in d["objects"]),
            hand_distance=float(d["hand_distance"]),
            band=d["band"],
            T_world_camera=np.array(d["T_world_camera"], dtype=np.float64),
            sensor_profile=d["sensor_profile"],
            scene=d.get("scene", {}),
            bystanders=tuple(PersonTruth.from_dict(b) for b in d.get("bystanders", ())),
        )


def _round(values: Any, digits: int = 6) -> Any:
    """Nested lists of floats rounded for stable, readable JSON."""
    arr = np.asarray(values, dtype=np.float64)
    return np.round(arr, digits).tolist()
