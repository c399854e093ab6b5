"""Articulated human: adult sizes, exact pointing IK, gestures, determinism, sampling."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from sim.body.hand import FINGERS, Hand
from sim.body.mannequin import GESTURES, POINTING_GESTURES, Human, HumanParams
from sim.rng import stream


@pytest.fixture(scope="module")
def humans() -> dict[str, Human]:
    return {side: Human(HumanParams(hand=side)) for side in ("right", "left")}


def _world_vertices(human: Human, pose) -> np.ndarray:
    return np.vstack(
        [hp.part.mesh.vertices @ pose.transforms[hp.part.name][:3, :3].T + pose.transforms[hp.part.name][:3, 3] for hp in human.parts]
    )


def _floor_target(rng: np.random.Generator, x: float, y: float, yaw: float) -> np.ndarray:
    r, b = rng.uniform(1.0, 4.0), rng.uniform(-1.0, 1.0)
    return np.array([x + r * math.cos(yaw + b), y + r * math.sin(yaw + b), 0.0])


def test_hand_sizes_are_adult(humans):
    h = humans["right"]
    hand = h.hands["right"]
    assert 0.080 <= hand.meshes["palm"].extents[1] <= 0.090  # palm width across the knuckles
    _, pts = hand.fk(hand.shapes["point"])
    assert 0.070 <= np.linalg.norm(pts["index_tip"] - pts["index_base"]) <= 0.080
    assert 0.070 <= sum(hand.lengths["index"]) <= 0.080
    for seg in ("index_1", "index_2"):
        thick = hand.meshes[seg].extents[1:]  # capsule along x: y and z extents are its diameter
        assert np.all((0.0155 <= thick) & (thick <= 0.020)), (seg, thick)


def test_finger_joints_and_parts():
    for side in (+1, -1):
        hand = Hand(side)
        assert len(Hand.JOINTS) >= 15
        assert {f"{f}_{i}" for f in FINGERS + ("thumb",) for i in (1, 2, 3)} | {"palm"} == set(hand.meshes)


@pytest.mark.parametrize("height", [1.55, 1.75, 1.95])
def test_height_and_feet_on_floor(height):
    h = Human(HumanParams(height=height))
    v = _world_vertices(h, h.pose(1.0, -2.0, 0.7, "relaxed"))
    assert abs(v[:, 2].max() - height) < 0.01
    assert abs(v[:, 2].min()) < 1e-3


def test_meshes_closed_and_budget(humans):
    h = humans["right"]
    assert h.triangles() <= 12000
    assert 0.2 <= h.footprint_radius <= 0.4
    for hp in h.parts:
        assert hp.part.mesh.is_watertight, hp.part.name
        assert hp.part.mesh.volume > 0, hp.part.name
    inst = {hp.part.name: hp.part.instance for hp in h.parts}
    assert inst["right_index_3"] == "hand" and inst["right_palm"] == "hand" and inst["right_thumb_1"] == "hand"
    assert inst["left_palm"] == "other_hand" and inst["torso"] == "human" and inst["right_forearm"] == "human"
    assert sum(v == "hand" for v in inst.values()) == 16


@pytest.mark.parametrize("side", ["right", "left"])
def test_pointing_ray_hits_target_exactly(humans, side):
    h = humans[side]
    rng = stream(7, "ik", side)
    for _ in range(60):
        x, y, yaw = rng.uniform(-3, 3), rng.uniform(-3, 3), rng.uniform(-math.pi, math.pi)
        target = _floor_target(rng, x, y, yaw)
        wrist = (float(rng.uniform(-20, 20)), float(rng.uniform(-20, 20)))
        elbow = float(rng.uniform(0, 40))
        gesture = POINTING_GESTURES[int(rng.integers(2))]
        pose = h.pose(x, y, yaw, gesture, target=target, wrist_deviation_deg=wrist, elbow_flex_deg=elbow)
        ray = pose.ray
        assert ray.distance_to(target[None])[0] < 1e-6
        assert ray.direction @ (target - ray.origin) > 0
        np.testing.assert_allclose(ray.origin, pose.keypoints["index_tip"])
        np.testing.assert_allclose(ray.direction, pose.index_direction)
        # Index axis vs forearm axis: the requested wrist flexion/deviation.
        fore = pose.transforms[f"{side}_forearm"][:3, 0]
        want = math.degrees(math.acos(math.cos(math.radians(wrist[0])) * math.cos(math.radians(wrist[1]))))
        got = math.degrees(math.acos(np.clip(fore @ pose.index_direction, -1, 1)))
        assert abs(got - want) < 0.5
        upper = pose.transforms[f"{side}_upper_arm"][:3, 0]
        assert abs(math.degrees(math.acos(np.clip(upper @ fore, -1, 1))) - elbow) < 1e-6
        # Natural pose: hand and forearm stay out of the trunk, fingertip in front of the body.
        R = pose.transforms["torso"][:3, :3]
        local = (pose.hand_points - [x, y, 0]) @ R
        inside = ((local[:, 0] / 0.10) ** 2 + (local[:, 1] / 0.15) ** 2 < 1) & (local[:, 2] > 0.9) & (local[:, 2] < 1.45)
        assert not inside.any()
        assert (pose.keypoints["index_tip"] - [x, y, 0]) @ R[:, 0] > 0.1


def test_pointing_palm_down_or_inward(humans):
    h = humans["right"]
    pose = h.pose(0, 0, 0, "point", target=np.array([2.0, -0.4, 0.0]))
    palm = h.hands["right"]
    T = pose.transforms["right_palm"]
    normal = -T[:3, 2]  # palm normal of the hand frame
    assert normal[2] < -0.3 or normal[1] > 0.5
    _, pts = palm.fk(palm.shapes["point"])
    for f in ("middle", "ring", "little"):  # flexed into the palm
        assert np.linalg.norm(pts[f"{f}_tip"] - pts["palm_center"]) < 0.06


def test_hand_shapes_differ(humans):
    hand = humans["right"].hands["right"]
    pts = {g: hand.fk(hand.shapes[g])[1] for g in GESTURES}
    assert np.linalg.norm(pts["ok"]["thumb_tip"] - pts["ok"]["index_tip"]) < 0.012
    assert np.linalg.norm(pts["point-thumb-out"]["thumb_tip"] - pts["point"]["thumb_tip"]) > 0.04
    for g in ("open-palm", "wave"):
        assert np.linalg.norm(pts[g]["middle_tip"] - pts[g]["palm_center"]) > 0.12
    assert np.linalg.norm(pts["fist"]["index_tip"] - pts["fist"]["palm_center"]) < 0.06
    assert pts["thumbs-up"]["thumb_tip"][1] > 0.09  # thumb sticks out radially


@pytest.mark.parametrize("gesture", GESTURES)
def test_every_gesture_poses(humans, gesture):
    for _side, h in humans.items():
        target = np.array([2.0, 0.3, 0.0])
        pose = h.pose(0.5, 0.5, 0.3, gesture, target=target, rng=stream(1, "jitter"))
        assert (pose.ray is not None) == (gesture in POINTING_GESTURES)
        for k in ("head", "eye", "neck", "pelvis", "shoulder", "elbow", "wrist", "index_tip", "index_base", "palm_center", "other_wrist"):
            assert pose.keypoints[k].shape == (3,) and np.all(np.isfinite(pose.keypoints[k]))
        assert set(pose.transforms) == {hp.part.name for hp in h.parts}
        assert pose.hand_points.shape[1] == 3 and len(pose.hand_points) > 500
        assert np.linalg.norm(pose.hand_points - pose.keypoints["palm_center"], axis=1).max() < 0.2
        assert abs(np.linalg.norm(pose.index_direction) - 1) < 1e-12
    wave = humans["right"].pose(0, 0, 0, "wave")
    assert wave.keypoints["wrist"][2] > wave.keypoints["shoulder"][2]
    relaxed = humans["right"].pose(0, 0, 0, "relaxed")
    assert relaxed.keypoints["wrist"][2] < relaxed.keypoints["pelvis"][2]


def test_bad_gesture_and_missing_target(humans):
    h = humans["right"]
    with pytest.raises(ValueError, match="salute") as e:
        h.pose(0, 0, 0, "salute")
    assert "point-thumb-out" in str(e.value)
    with pytest.raises(ValueError, match="target"):
        h.pose(0, 0, 0, "point")


def test_deterministic():
    p = HumanParams.sample(stream(3, "human"))
    a, b = Human(p), Human(p)
    target = np.array([2.5, 1.0, 0.0])
    pa = a.pose(0.2, 0.1, 0.4, "point", target=target, rng=stream(3, "j"))
    pb = b.pose(0.2, 0.1, 0.4, "point", target=target, rng=stream(3, "j"))
    assert pa.transforms.keys() == pb.transforms.keys()
    for k in pa.transforms:
        assert pa.transforms[k].tobytes() == pb.transforms[k].tobytes()
    assert pa.hand_points.tobytes() == pb.hand_points.tobytes()
    for hp, hq in zip(a.parts, b.parts):
        assert hp.part.mesh.vertices.tobytes() == hq.part.mesh.vertices.tobytes()


def test_sample_ranges_and_overrides():
    samples = [HumanParams.sample(stream(s, "human")) for s in range(40)]
    assert len({(p.height, p.skin_color) for p in samples}) == 40
    for p in samples:
        assert 1.55 <= p.height <= 1.95 and 0.85 <= p.build <= 1.2 and 0.15 <= p.stance <= 0.40
        assert p.hand in ("right", "left")
        for c in (p.skin_color, p.shirt_color, p.trousers_color, p.shoe_color, p.hair_color):
            assert len(c) == 3 and all(0 <= v <= 1 for v in c)
    lum = [sum(p.skin_color) / 3 for p in samples]
    assert min(lum) < 0.45 and max(lum) > 0.7  # light and dark skin both occur
    base = HumanParams.sample(stream(5, "human"))
    fixed = HumanParams.sample(stream(5, "human"), height=1.60, hand="left")
    assert fixed.height == 1.60 and fixed.hand == "left"
    assert replace(fixed, height=base.height, hand=base.hand) == base
    with pytest.raises(TypeError):
        HumanParams.sample(stream(5, "human"), wings=2)
    with pytest.raises(ValueError):
        HumanParams(hand="both")
