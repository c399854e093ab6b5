"""A scene made real: PyBullet world, Turtlebot, person, floor objects, renderer, Kinect.

``Simulation(scene)`` builds everything from the scene and its seed; ``render()``
gives one Kinect frame with its ground truth. Every random choice comes from a
named stream of the scene seed (``sim.rng.stream``), so the same scene gives the
same bytes. Always ``close()`` (or use ``with``): it disconnects PyBullet and
frees the renderer's GPU buffers.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace
from typing import Any

import cv2
import numpy as np
import pybullet as p
import scipy.ndimage

from pointcog.types import (
    INSTANCE_IDS,
    OBJECT_ID_BASE,
    GroundTruth,
    Intrinsics,
    ObjectTruth,
    PersonTruth,
    Ray,
    RGBDFrame,
    band_of,
    bystander_instance_ids,
)
from sim.body.mannequin import POINTING_GESTURES
from sim.body.posing import bystander_seed, pose_person
from sim.rng import stream
from sim.scene.spec import HumanSpec, RobotSpec, Scene
from sim.sensor.kinect import apply_color_model, apply_depth_model, get_profile
from sim.sensor.looks import add_lights, object_variation, scene_profile, textured_room
from sim.sensor.render import Renderer
from sim.world.object_shapes import fast_box
from sim.world.objects import FloorObject, add_to_world, object_pose, scene_object
from sim.world.parts import VisualPart
from sim.world.physics import World
from sim.world.robot import OdometryNoise, Turtlebot


def _translation(xyz: tuple[float, float, float]) -> np.ndarray:
    T = np.eye(4)
    T[:3, 3] = xyz
    return T


def _label_boxes_and_counts(mask: np.ndarray, first: int) -> tuple[list, np.ndarray]:
    """``scipy.ndimage.find_objects(mask)`` and ``np.bincount(mask.ravel())`` for the labels >= ``first``
    (the person, the hands, the objects), computed on the crop that holds all their pixels: the floor and
    the walls fill most of a frame and need no box. Entries of smaller labels are None / 0."""
    hot = mask >= first
    if not hot.any():
        return [], np.zeros(first, dtype=np.intp)
    x, y, w, h = cv2.boundingRect(hot.view(np.uint8))
    crop = mask[y : y + h, x : x + w]
    slices = [
        None if s is None or i + 1 < first else (slice(s[0].start + y, s[0].stop + y), slice(s[1].start + x, s[1].stop + x))
        for i, s in enumerate(scipy.ndimage.find_objects(crop))
    ]
    counts = np.bincount(crop.ravel())
    counts[:first] = 0
    return slices, counts


WALL_HEIGHT = 2.6
WALL_THICKNESS = 0.1


@dataclass(frozen=True)
class SimFrame:
    """One simulated Kinect frame: what the robot sees, and what is true."""

    frame: RGBDFrame  # noisy, as the pipeline gets it (T_world_camera from odometry)
    truth: GroundTruth
    mask: np.ndarray  # (H,W) uint16 instance ids, see pointcog.types.INSTANCE_IDS
    clean_depth: np.ndarray  # (H,W) float32 exact depth before the sensor model
    timings_ms: dict[str, float]


class Simulation:
    """Owns the world, the bodies and the renderer of one scene."""

    def __init__(self, scene: Scene, world: World | None = None, collisions: bool = True) -> None:
        """``world``: an open World to build in (reset first, and reset again by ``close``, which then
        leaves it connected for its owner to reuse); by default the simulation makes and owns its own.
        ``collisions=False`` leaves out the collision bodies of the objects, the person, the walls and the
        robot (the frames do not depend on them; only driving does): for renderers that never move the robot."""
        self.scene = scene
        self.collisions = collisions
        self.seed = scene.seed
        self.intrinsics = Intrinsics.kinect_v1(scene.sensor.width, scene.sensor.height)
        self.profile = scene_profile(get_profile(scene.sensor.profile), scene.sensor)
        self._owns_world = world is None
        if world is None:
            world = World()
        elif set(world.bodies) != {"floor"}:
            world.reset()
        self.world = world
        self.renderer: Renderer | None = None
        t0 = time.perf_counter()
        try:
            self._build()
        except BaseException:
            self.close()
            raise
        self.build_ms = (time.perf_counter() - t0) * 1e3

    # ------------------------------------------------------------------ building
    def _build(self) -> None:
        sc = self.scene
        self._scene_dict = sc.to_dict()
        self.renderer = Renderer(self.intrinsics, sc.lighting)
        self._add_room()

        noise = OdometryNoise.typical() if sc.sensor.odometry_noise else None
        self.robot = Turtlebot(
            self.world,
            sc.robot.x,
            sc.robot.y,
            math.radians(sc.robot.yaw_deg),
            rng=stream(self.seed, "odometry"),
            odometry_noise=noise,
            camera_pitch_deg=sc.robot.camera_pitch_deg,
            physical=self.collisions,
        )
        # The robot's links are rigidly fixed to its base: one merged group moved by the base pose.
        T_base_world = np.linalg.inv(self.robot.T_world_base())
        links = self.robot.link_poses()
        self.renderer.add_merged(
            "robot", [(part, INSTANCE_IDS["robot"], T_base_world @ links[link]) for part, link in self.robot.visual_parts()]
        )

        self.objects: dict[str, FloorObject] = {}
        self.object_instance: dict[str, int] = {}
        self.object_poses: dict[str, np.ndarray] = {}
        self._object_boxes: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        for k, spec in enumerate(sc.objects):
            obj = scene_object(self.seed, spec.id, spec.class_name, spec.scale, spec.color)
            yaw = math.radians(spec.yaw_deg)
            if self.collisions:
                add_to_world(self.world, spec.id, obj, spec.x, spec.y, yaw)
            pose = object_pose(spec.x, spec.y, yaw)
            iid = OBJECT_ID_BASE + k
            variation = object_variation(self.seed, spec.id, sc.room.object_variation)
            for j, part in enumerate(obj.parts):
                self.renderer.add_part(f"object/{spec.id}/{j}", part, iid, pose, variation=variation)
            verts = np.concatenate([np.asarray(pt.mesh.vertices) for pt in obj.parts]) @ pose[:3, :3].T + pose[:3, 3]
            self.objects[spec.id] = obj
            self.object_instance[spec.id] = iid
            self.object_poses[spec.id] = pose
            self._object_boxes[spec.id] = (verts.min(axis=0), verts.max(axis=0))

        hs = sc.human
        self.target_point: np.ndarray | None = None
        if hs.target is not None:
            lo, hi = self._object_boxes[hs.target]
            self.target_point = (lo + hi) / 2.0
        self.human, self.human_pose, self.human_yaw = pose_person(self.seed, hs, self.target_point, (sc.robot.x, sc.robot.y))
        self.human_params = self.human.params
        self._show_human()
        self.bystanders = [self._pose_bystander(k) for k in range(len(sc.bystanders))]
        for k in range(len(self.bystanders)):
            self._show_bystander(k)
        if not self.collisions:
            return
        # The people are obstacles for the robot: static capsules on their footprints.
        self._add_capsule("human", hs, self.human)
        for k, (human, _, _) in enumerate(self.bystanders):
            self._add_capsule(f"bystander{k}", sc.bystanders[k], human)

    def _add_capsule(self, name: str, hs: HumanSpec, human: Any) -> None:
        height = human.params.height
        col = p.createCollisionShape(p.GEOM_CYLINDER, radius=human.footprint_radius, height=height, physicsClientId=self.world.client)
        body = p.createMultiBody(0, col, basePosition=[hs.x, hs.y, height / 2], physicsClientId=self.world.client)
        self.world.add_body(name, body)

    def _pose_bystander(self, k: int) -> tuple[Any, Any, float]:
        """Bystander ``k`` posed from its own seed (:func:`bystander_seed`), facing the robot unless its yaw is set."""
        sc = self.scene
        return pose_person(bystander_seed(self.seed, k), sc.bystanders[k], None, (sc.robot.x, sc.robot.y))

    def _show_bystander(self, k: int) -> None:
        human, pose, _ = self.bystanders[k]
        self._show_person(f"bystander{k}", human, pose, dict(zip(("human", "hand", "other_hand"), bystander_instance_ids(k), strict=True)))

    def _show_human(self) -> None:
        self._show_person("human", self.human, self.human_pose, INSTANCE_IDS)

    def _show_person(self, key: str, human: Any, pose: Any, ids: dict[str, int]) -> None:
        """(Re)upload a person in its current pose as the group ``key``, merged by material (the pose is static between
        calls); ``ids``: the mask id of each of its parts' instances (body, gesturing hand, other hand)."""
        assert self.renderer is not None
        if self.renderer.has_group(key):
            self.renderer.remove_group(key)
        if pose.meshes:  # a skinned body: its posed meshes, one per instance group
            self.renderer.add_skinned(key, [(part, ids[part.instance]) for part in pose.meshes])
            return
        self.renderer.add_merged(key, [(hp.part, ids[hp.part.instance], pose.transforms[hp.part.name]) for hp in human.parts])

    def _add_room(self) -> None:
        assert self.renderer is not None
        sc, r = self.scene, self.renderer
        sx, sy = sc.room.size
        floor = fast_box((sx, sy, 0.02), _translation((0, 0, -0.01)))
        room = [(VisualPart("floor", floor, sc.room.floor_color, "floor", roughness=0.9), INSTANCE_IDS["floor"], np.eye(4))]
        t, h = WALL_THICKNESS, WALL_HEIGHT
        ceiling = fast_box((sx + 2 * t, sy + 2 * t, t), _translation((0, 0, h + t / 2)))
        room.append((VisualPart("ceiling", ceiling, (0.93, 0.93, 0.92), "wall", roughness=0.95), INSTANCE_IDS["wall"], np.eye(4)))
        walls = [
            ((sx / 2 + t / 2, 0), (t, sy + 2 * t)),
            ((-sx / 2 - t / 2, 0), (t, sy + 2 * t)),
            ((0, sy / 2 + t / 2), (sx, t)),
            ((0, -sy / 2 - t / 2), (sx, t)),
        ]
        for i, ((x, y), (ex, ey)) in enumerate(walls):
            wall = fast_box((ex, ey, h), _translation((x, y, h / 2)))
            room.append((VisualPart(f"wall{i}", wall, sc.room.wall_color, "wall", roughness=0.95), INSTANCE_IDS["wall"], np.eye(4)))
            if not self.collisions:
                continue
            col = p.createCollisionShape(p.GEOM_BOX, halfExtents=[ex / 2, ey / 2, h / 2], physicsClientId=self.world.client)
            self.world.add_body(f"wall{i}", p.createMultiBody(0, col, basePosition=[x, y, h / 2], physicsClientId=self.world.client))
        textured = textured_room(self.seed, sc.room, room)
        if textured:
            room = [item for item in room if item[0].name not in textured.replaced]
            for key, part, iid, uv, texture in textured.parts:
                r.add_part(f"room#{key}", part, iid, uv=uv, texture=texture)
        r.add_merged("room", room)
        add_lights(r, sc.lighting, sc.room.size, WALL_HEIGHT)

    # ------------------------------------------------------------------ frames
    def render(self, frame_index: int = 0, stamp: float | None = None) -> SimFrame:
        """One Kinect frame from the robot's current pose, with its ground truth."""
        assert self.renderer is not None
        timings: dict[str, float] = {}
        t0 = time.perf_counter()
        self.renderer.set_group_pose("robot", self.robot.T_world_base())
        T_true = self.robot.T_world_camera()
        color, clean, mask = self.renderer.render(T_true)
        t1 = time.perf_counter()
        rng = stream(self.seed, "sensor", frame_index)
        depth = apply_depth_model(clean, self.intrinsics, self.profile, rng)
        rgb = apply_color_model(color, self.profile, rng)
        t2 = time.perf_counter()
        truth = self.ground_truth(mask, T_true, frame_index)
        t3 = time.perf_counter()
        timings.update(render=(t1 - t0) * 1e3, sensor=(t2 - t1) * 1e3, truth=(t3 - t2) * 1e3)
        frame = RGBDFrame(
            rgb=rgb,
            depth=depth,
            intrinsics=self.intrinsics,
            T_world_camera=self.robot.T_world_camera(odometry=True),
            stamp=float(frame_index) / 30.0 if stamp is None else stamp,
        )
        return SimFrame(frame=frame, truth=truth, mask=mask, clean_depth=clean, timings_ms=timings)

    def ground_truth(self, mask: np.ndarray, T_world_camera: np.ndarray, frame_index: int) -> GroundTruth:
        """Boxes from the visible instance pixels, rays and poses from the models."""
        slices, counts = _label_boxes_and_counts(mask, INSTANCE_IDS["human"])

        def box(*ids: int) -> tuple[float, float, float, float] | None:
            found = [slices[i - 1] for i in ids if i - 1 < len(slices) and slices[i - 1] is not None]
            if not found:
                return None
            y0 = min(s[0].start for s in found)
            y1 = max(s[0].stop for s in found)
            x0 = min(s[1].start for s in found)
            x1 = max(s[1].stop for s in found)
            return (float(x0), float(y0), float(x1), float(y1))

        hp, hs = self.human_pose, self.scene.human
        T_camera_world = np.linalg.inv(T_world_camera)
        ray_world = hp.ray
        kp = hp.keypoints
        eye, tip = kp["eye"], kp["index_tip"]
        objects = []
        for spec in self.scene.objects:
            iid = self.object_instance[spec.id]
            lo, hi = self._object_boxes[spec.id]
            objects.append(
                ObjectTruth(
                    id=spec.id,
                    class_name=spec.class_name,
                    instance_id=iid,
                    pose_world=self.object_poses[spec.id],
                    box_min_world=lo,
                    box_max_world=hi,
                    box_2d=box(iid),
                    visible_pixels=int(counts[iid]) if iid < len(counts) else 0,
                )
            )
        bystanders = tuple(self._bystander_truth(k, box, counts) for k in range(len(self.bystanders)))
        camera_centre = T_world_camera[:3, 3]
        hand_distance = float(np.linalg.norm(kp["palm_center"] - camera_centre))
        return GroundTruth(
            seed=self.seed,
            frame_index=frame_index,
            gesture=hs.gesture,
            is_pointing=hs.gesture in POINTING_GESTURES,
            hand_side=self.human_params.hand,
            hand_box=box(INSTANCE_IDS["hand"]),
            human_box=box(INSTANCE_IDS["human"], INSTANCE_IDS["hand"], INSTANCE_IDS["other_hand"]),
            ray_camera=None if ray_world is None else ray_world.transformed(T_camera_world),
            ray_world=ray_world,
            head_fingertip_world=Ray(eye, tip - eye),
            elbow_wrist_world=Ray(kp["wrist"], kp["wrist"] - kp["elbow"]),
            fingertip_world=tip,
            target_id=hs.target,
            objects=tuple(objects),
            hand_distance=hand_distance,
            band=band_of(hand_distance),
            T_world_camera=T_world_camera,
            sensor_profile=self.profile.name,
            scene=self._scene_dict,
            bystanders=bystanders,
        )

    def _bystander_truth(self, k: int, box: Any, counts: np.ndarray) -> PersonTruth:
        ids = bystander_instance_ids(k)
        spec = self.scene.bystanders[k]
        return PersonTruth(
            index=k,
            gesture=spec.gesture,
            instance_ids=ids,
            human_box=box(*ids),
            hand_box=box(ids[1]),
            other_hand_box=box(ids[2]),
            visible_pixels=int(sum(int(counts[i]) for i in ids if i < len(counts))),
            position_world=np.array([spec.x, spec.y], dtype=np.float64),
        )

    # ------------------------------------------------------------------ motion and life cycle
    def move_robot(self, robot: RobotSpec) -> None:
        """Put the robot at ``robot`` (pose and camera pitch) as if the scene had been built with it.

        Frames rendered afterwards are byte-identical to those of ``Simulation(replace(scene, robot=robot))``
        (odometry restarts at the new pose with a fresh "odometry" stream; a person who faces the robot
        by default turns to face it again), at the cost of moving bodies instead of rebuilding them.
        """
        if self.renderer is None:
            raise RuntimeError("this Simulation is closed")
        self.scene = replace(self.scene, robot=robot)
        self._scene_dict = self.scene.to_dict()
        self.robot.set_camera_pitch(robot.camera_pitch_deg)
        self.robot.rng = stream(self.seed, "odometry")
        self.robot.reset(robot.x, robot.y, math.radians(robot.yaw_deg))
        hs = self.scene.human
        if hs.yaw_deg is None and hs.target is None:  # the heading follows the robot
            self.human, self.human_pose, self.human_yaw = pose_person(self.seed, hs, None, (robot.x, robot.y))
            self._show_human()
        for k, b in enumerate(self.scene.bystanders):
            if b.yaw_deg is None:  # so do the bystanders' who have none set
                self.bystanders[k] = self._pose_bystander(k)
                self._show_bystander(k)

    def step(self, v: float, omega: float, dt: float = 1.0 / 30.0) -> bool:
        """Drive the robot for one time step; False when it bumped into something."""
        if not self.collisions:
            raise RuntimeError(
                "this Simulation was built with collisions=False (for rendering only); build it with collisions=True to drive the robot"
            )
        return self.robot.step(v, omega, dt)

    @property
    def triangles(self) -> int:
        return 0 if self.renderer is None else self.renderer.triangles

    def close(self) -> None:
        """Free the renderer's buffers and disconnect PyBullet; safe to call twice."""
        if self.renderer is not None:
            self.renderer.close()
            self.renderer = None
        if self._owns_world:
            self.world.close()
        elif not self.world.closed and set(self.world.bodies) != {"floor"}:
            self.world.reset()

    def __enter__(self) -> Simulation:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
