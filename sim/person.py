"""The person of a scene, posed: one function that the simulator and the scene sampler share.

Appearance comes from the scene seed's "human" stream plus the scene's
overrides; the heading defaults to facing the target (or the robot when there
is none); the pose uses the "human-pose" stream. Anything that predicts what
the simulator will show (the sampler's band and visibility checks) must pose
the person through here, so the two can never disagree.
"""

from __future__ import annotations

import functools
import math

import numpy as np

from sim.human import Human, HumanParams, HumanPose
from sim.rng import stream
from sim.scene import HumanSpec


def human_params(seed: int, hs: HumanSpec) -> HumanParams:
    """The person's body, skin and clothes: drawn from the seed, overridden by what the scene fixes."""
    overrides = {
        k: v for k, v in {
            "height": hs.height, "build": hs.build, "hand": hs.hand, "skin_color": hs.skin_color,
            "shirt_color": hs.shirt_color, "trousers_color": hs.trousers_color,
        }.items() if v is not None
    }
    return HumanParams.sample(stream(seed, "human"), **overrides)


def human_yaw(hs: HumanSpec, target_point: np.ndarray | None, robot_xy: tuple[float, float]) -> float:
    """Heading (radians): the scene's, else towards the target, else towards the robot."""
    if hs.yaw_deg is not None:
        return math.radians(hs.yaw_deg)
    if target_point is not None:
        return math.atan2(target_point[1] - hs.y, target_point[0] - hs.x)
    return math.atan2(robot_xy[1] - hs.y, robot_xy[0] - hs.x)


def pose_person(seed: int, hs: HumanSpec, target_point: np.ndarray | None,
                robot_xy: tuple[float, float]) -> tuple[Human, HumanPose, float]:
    """Build and pose the scene's person: (human, pose, yaw).

    The last few results are kept: the sampler poses a scene's person to check the
    band and visibility, and the simulator then asks for the very same person.
    Callers must not modify what they get.
    """
    key = None if target_point is None else tuple(float(v) for v in target_point)
    if hs.yaw_deg is not None or target_point is not None:
        robot_xy = (0.0, 0.0)  # the robot's position only sets a default heading
    return _pose_person(int(seed), hs, key, (float(robot_xy[0]), float(robot_xy[1])))


@functools.lru_cache(maxsize=8)
def _human(params: HumanParams) -> Human:
    """The person's meshes depend on the parameters only: the sampler's layout attempts for one scene
    (a different place, heading, gesture each) and the simulator then share one build (6-9 ms)."""
    return Human(params)


@functools.lru_cache(maxsize=8)
def _pose_person(seed: int, hs: HumanSpec, target: tuple[float, ...] | None,
                 robot_xy: tuple[float, float]) -> tuple[Human, HumanPose, float]:
    target_point = None if target is None else np.array(target)
    human = _human(human_params(seed, hs))
    yaw = human_yaw(hs, target_point, robot_xy)
    pose = human.pose(
        hs.x, hs.y, yaw, hs.gesture, target=target_point,
        wrist_deviation_deg=tuple(hs.wrist_deviation_deg), elbow_flex_deg=hs.elbow_flex_deg,
        rng=stream(seed, "human-pose"),
    )
    return human, pose, yaw
