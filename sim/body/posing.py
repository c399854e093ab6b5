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
from dataclasses import replace

import numpy as np

from sim.body.mannequin import Human, HumanParams, HumanPose
from sim.rng import stream
from sim.scene.spec import HumanSpec


def body_params(seed: int, hs: HumanSpec):  # -> sim.body.person.BodyParams
    """The skinned person's body and looks: drawn from the seed, overridden by what the scene fixes."""
    return _body_params(int(seed), hs.skin_color, hs.shirt_color, hs.trousers_color, hs.build, hs.height, hs.hand)


@functools.lru_cache(maxsize=64)
def _body_params(seed: int, skin_color, shirt_color, trousers_color, build, height, hand):
    """:func:`body_params` on the fields it reads, cached: the sampler poses one body at several places."""
    from sim.body.appearance import Garment, nearest_skin_tone
    from sim.body.person import BodyParams, phenotype_for_stature
    from sim.body.rig import load_rig

    params = BodyParams.sample(stream(seed, "human"))
    look, ph = params.appearance, params.phenotype
    if skin_color is not None:  # the nearest tone on the Fitzpatrick scale
        look = replace(look, skin_tone=nearest_skin_tone(skin_color))
    if shirt_color is not None:
        look = replace(look, top_garment=Garment(tuple(shirt_color)))
    if trousers_color is not None:
        look = replace(look, bottom_garment=Garment(tuple(trousers_color)))
    if build is not None:
        ph = replace(ph, weight=float(np.clip((build - 0.85) / 0.4, 0.0, 1.0)))
    if height is not None:
        ph = phenotype_for_stature(load_rig(params.topology), ph, height, free_gender=True)
    return replace(params, phenotype=ph, appearance=look, hand=hand or params.hand)


def human_params(seed: int, hs: HumanSpec) -> HumanParams:
    """The person's body, skin and clothes: drawn from the seed, overridden by what the scene fixes."""
    overrides = {
        k: v
        for k, v in {
            "height": hs.height,
            "build": hs.build,
            "hand": hs.hand,
            "skin_color": hs.skin_color,
            "shirt_color": hs.shirt_color,
            "trousers_color": hs.trousers_color,
        }.items()
        if v is not None
    }
    return HumanParams.sample(stream(seed, "human"), **overrides)


def bystander_seed(scene_seed: int, k: int) -> int:
    """Bystander ``k``'s own seed: :func:`pose_person` draws its body, looks and pose from it as it does the
    scene's person from the scene seed, so adding a bystander changes nothing else."""
    return int(stream(scene_seed, "bystander", k).integers(2**62))


def human_yaw(hs: HumanSpec, target_point: np.ndarray | None, robot_xy: tuple[float, float]) -> float:
    """Heading (radians): the scene's, else towards the target, else towards the robot."""
    if hs.yaw_deg is not None:
        return math.radians(hs.yaw_deg)
    if target_point is not None:
        return math.atan2(target_point[1] - hs.y, target_point[0] - hs.x)
    return math.atan2(robot_xy[1] - hs.y, robot_xy[0] - hs.x)


def pose_person(seed: int, hs: HumanSpec, target_point: np.ndarray | None, robot_xy: tuple[float, float]) -> tuple[Human, HumanPose, float]:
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
def _pose_person(
    seed: int, hs: HumanSpec, target: tuple[float, ...] | None, robot_xy: tuple[float, float]
) -> tuple[Human, HumanPose, float]:
    target_point = None if target is None else np.array(target)
    if hs.body == "anny":
        return _pose_anny(seed, hs, target_point, robot_xy)
    human = _human(human_params(seed, hs))
    yaw = human_yaw(hs, target_point, robot_xy)
    deviation_x, deviation_y = hs.wrist_deviation_deg
    pose = human.pose(
        hs.x,
        hs.y,
        yaw,
        hs.gesture,
        target=target_point,
        wrist_deviation_deg=(deviation_x, deviation_y),
        elbow_flex_deg=hs.elbow_flex_deg,
        rng=stream(seed, "human-pose"),
    )
    return human, pose, yaw


@functools.lru_cache(maxsize=8)
def _anny_human(params):  # BodyParams -> AnnyHuman
    from sim.body.person import AnnyHuman

    return AnnyHuman(params)


def _pose_anny(seed: int, hs: HumanSpec, target_point: np.ndarray | None, robot_xy: tuple[float, float]):
    human = _anny_human(body_params(seed, hs))
    yaw = human_yaw(hs, target_point, robot_xy)
    robot = np.array([robot_xy[0], robot_xy[1], 0.35])  # the Kinect's height: where a person looks without a target
    pose = human.pose(
        hs.x,
        hs.y,
        yaw,
        hs.gesture,
        target=target_point,
        wrist_deviation_deg=tuple(hs.wrist_deviation_deg),
        elbow_flex_deg=hs.elbow_flex_deg,
        rng=stream(seed, "human-pose"),
        look_at=robot,
    )
    return human, pose, yaw
