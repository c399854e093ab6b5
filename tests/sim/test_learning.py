"""Closed-loop learning by orbit: coverage, the target in every view, recognition afterwards."""

from __future__ import annotations

import math
import os

os.environ.setdefault("PYOPENGL_PLATFORM", "egl")

import numpy as np
import pytest

from pointcog.memory import ObjectsMemory
from pointcog.pipeline import Pipeline
from sim.loop.learning import LearningConfig, Obstacle, angular_coverage_deg, learn_by_orbit, plan_orbit, recognition_episode
from sim.loop.orbit import RoomBounds, clear_path, route
from sim.scene.recognition import Instance, make_scene
from sim.scene.spec import ROBOT_RADIUS, loads_scene
from sim.world.simulation import Simulation

CAN = Instance("trash_can", 123, 1.0)


@pytest.fixture(scope="module")
def learned():
    mem = ObjectsMemory()
    scene = make_scene(CAN, 5)
    with Simulation(scene) as sim:
        rec = learn_by_orbit(sim, mem, name="trash can", config=LearningConfig(n_views=20))
    return mem, rec, scene


def test_orbit_covers_half_the_object_and_every_view_holds_the_target(learned):
    mem, rec, scene = learned
    assert rec.target_found and rec.target_correct and rec.success and rec.learned, rec.reason
    assert len(rec.views) >= 15 and rec.descriptors.shape[0] == len(rec.views)
    assert rec.coverage_deg >= 180.0, rec.coverage_deg
    for v in rec.views:  # the chosen candidate's pixels are mostly the target's instance id
        assert v.purity >= 0.9 and v.coverage >= 0.5 and v.n_points > 500, (v.index, v.purity, v.coverage)
    # viewpoints keep clear of the person and the other objects
    for o in scene.objects[1:] + ():
        for v in rec.views:
            assert math.hypot(v.robot_pose[0] - o.x, v.robot_pose[1] - o.y) > 0.35
    for v in rec.views:
        assert math.hypot(v.robot_pose[0] - scene.human.x, v.robot_pose[1] - scene.human.y) > 0.45
    # driven, not teleported: every control step moves at most v_max * dt (+ rounding)
    P = np.array(rec.path)
    assert len(P) > 100
    assert np.hypot(*np.diff(P[:, :2], axis=0).T).max() <= LearningConfig().v_max * LearningConfig().dt + 1e-6
    assert rec.class_id is not None and mem.n_classes == 1 and mem.classes[0].name == "trash can"


def test_learned_object_is_recognised_from_a_new_viewpoint_in_a_new_scene(learned):
    mem, _, scene = learned
    other = make_scene(CAN, 99)
    assert (other.robot.x, other.robot.y) != (scene.robot.x, scene.robot.y) and other.lighting != scene.lighting
    with Simulation(other) as sim:
        r = recognition_episode(sim, mem)
    assert r.target_found and r.target_correct
    assert r.recognition.found and r.recognition.name == "trash can", r.recognition


def test_never_learned_object_is_unrecognised(learned):
    mem, _, _ = learned
    with Simulation(make_scene(Instance("office_chair", 77, 1.0), 11)) as sim:
        r = recognition_episode(sim, mem)
    assert r.target_found and r.target_correct
    assert not r.recognition.found and "unrecognised" in r.recognition.reason


def test_plan_avoids_a_blocked_sector_and_starts_near_the_robot():
    cfg = LearningConfig(n_views=18)
    person = Obstacle(0.0, 1.4, 0.35, "person")  # due north of the object, on the orbit
    plan = plan_orbit((0.0, 0.0), (2.0, 0.0), (person,), 0.25, 0.6, 0.5, 0.0, 44.3, cfg)
    assert len(plan.angles) == 18 and 1.0 <= plan.radius <= cfg.max_radius
    assert 180.0 <= plan.arc_deg < 360.0
    for i in range(18):
        x, y = plan.waypoint(i)
        assert math.hypot(x - person.x, y - person.y) > person.radius + 0.177 + cfg.clearance - 1e-9
    # the first viewpoint is the free arc's end nearer the robot's bearing (east)
    assert abs(math.degrees(plan.angles[0])) < 120.0
    assert angular_coverage_deg([math.degrees(a) for a in plan.angles]) == pytest.approx(plan.arc_deg, abs=1e-6)
    free = plan_orbit((0.0, 0.0), (2.0, 0.0), (), 0.25, 0.6, 0.5, 0.0, 44.3, cfg)
    assert free.arc_deg == 360.0 and free.angles[0] == pytest.approx(0.0)


def test_eval_recognition_on_a_tiny_saved_suite(tmp_path, capsys):
    import json

    from sim.cli import main
    from sim.scene.recognition import build_suite, load_suite, save_suite

    suite = build_suite(1, seed=3, known=("trash_can", "ball"), unknown=("tire",), n_cross=1)
    assert [e.role for e in suite.episodes] == ["learn", "recognise", "cross"] * 2 + ["unknown"]
    save_suite(suite, tmp_path / "suite")
    back = load_suite(tmp_path / "suite")
    assert [e.scene.to_dict() for e in back.episodes] == [e.scene.to_dict() for e in suite.episodes]
    args = [
        "eval",
        "recognition",
        "--suite",
        str(tmp_path / "suite"),
        "--views",
        "18",
        "--cache",
        str(tmp_path / "cache"),
        "--out",
        str(tmp_path / "out"),
        "--json",
    ]
    assert main(args) == 0
    res = json.loads(capsys.readouterr().out)
    assert set(res["suite"]["learning"]) == {"trash_can", "ball"}
    assert all(v["views"] >= 15 for v in res["suite"]["learning"].values())
    for mem in ("thesis", "ours"):
        for mode in ("one-leaf", "sub-class"):
            for d in ("dsa", "d2", "dsa+d2"):
                r = res["memories"][mem]["modes"][mode][d]
                for key in ("validation_acc", "recognition_acc", "unknown_rejection", "cv3_acc", "per_class"):
                    assert key in r
    r = res["modes"]["one-leaf"]["dsa"]
    assert r["tables"]["4.3"]["Overall"]["n"] == 3 and r["validation_acc"] >= 0.9
    assert (tmp_path / "out" / "memory_tree_one-leaf_dsa.png").stat().st_size > 1000
    assert main(args) == 0  # second run from the cache


def _inside(plan, room, margin):
    return all(room.inside(np.array(plan.waypoint(i)), margin - 1e-3) for i in range(len(plan.angles)))


def test_plan_keeps_every_viewpoint_inside_the_room_near_a_wall():
    """An object 0.8 m from the east wall (x = 5): the free arc is the circle's part at least the robot's
    radius plus the clearance from the wall, cos(a) <= (5 - margin - 4.2) / R, and nothing lies beyond it."""
    cfg = LearningConfig(n_views=18)
    room = RoomBounds.from_size((10.0, 10.0))
    margin = ROBOT_RADIUS + cfg.clearance
    plan = plan_orbit((4.2, 0.0), (3.0, 0.0), (), 0.25, 0.6, 0.5, 0.0, 44.3, cfg, room)
    assert plan.room == room and len(plan.angles) == 18
    assert _inside(plan, room, margin)
    assert max(plan.waypoint(i)[0] for i in range(18)) <= 5.0 - margin + 1e-3
    expect = 360.0 - 2.0 * math.degrees(math.acos((5.0 - margin - 4.2) / plan.radius))
    assert plan.arc_deg == pytest.approx(expect, abs=4.0)  # the 2-degree sampling of the circle
    # reachable: the robot drives from one viewpoint to the next along the arc inside the room
    for i in range(17):
        assert clear_path(plan.waypoint(i), plan.waypoint(i + 1), (), np.array(plan.centre), 0.25, cfg, room)
    assert all(room.inside(np.array(plan.point(a)), margin - 1e-3) for a in plan.approach)
    # without the room the same orbit would run through the wall
    free = plan_orbit((4.2, 0.0), (3.0, 0.0), (), 0.25, 0.6, 0.5, 0.0, 44.3, cfg)
    assert free.arc_deg == 360.0 and not _inside(free, room, margin)


def test_close_scene_orbit_stays_in_the_room():
    """scenes/close.yaml (the target out of view): every candidate is a fragment of the east wall; an
    orbit about any of them keeps to the room's side of the wall, and its first viewpoint is reachable."""
    from pathlib import Path

    from sim.loop.learning import perceive, plan
    from sim.scene.spec import load_scene

    cfg = LearningConfig()
    scene = load_scene(Path(__file__).resolve().parents[2] / "scenes" / "close.yaml")
    room = RoomBounds.from_size(scene.room.size)
    with Simulation(scene) as sim:
        sf = sim.render(0)
        per = perceive(Pipeline(), sf, "truth")
        assert per.target_object is None and "no object near the pointing ray" in per.reason
        assert len(per.objects.candidates) >= 3
        for k in range(len(per.objects.candidates)):
            p = plan(sim, sf, per, cfg, target=k)
            assert p.centre[0] > 4.5 and p.room == room  # at the wall
            assert p.angles and p.arc_deg <= 180.0 and _inside(p, room, ROBOT_RADIUS + cfg.clearance), (k, p.arc_deg)
            path = route(sim.robot.odometry[:2], p.angles[0], p.radius, p, p.obstacles, cfg)
            assert path is not None and all(room.inside(np.array(q), ROBOT_RADIUS) for q in path)


def test_route_goes_round_the_person_between_the_robot_and_its_viewpoint():
    """The person stands on the straight way (and on the radial way onto the circle) from the robot to
    the nearest viewpoint: the route steps round them, every segment clear of their disc."""
    cfg = LearningConfig()
    person = Obstacle(0.9, 0.0, cfg.person_radius, "person")
    plan = plan_orbit((3.0, 0.0), (0.0, 0.0), (person,), 0.25, 0.6, 0.5, 0.0, 44.3, cfg)
    a = math.pi  # the viewpoint due west of the object, (1.8, 0)
    assert not clear_path((0.0, 0.0), plan.point(a), (person,), np.array(plan.centre), 0.25, cfg)
    path = route((0.0, 0.0), a, plan.radius, plan, (person,), cfg)
    assert path is not None and path[-1] == pytest.approx(plan.point(a))
    pts = [(0.0, 0.0)] + path
    need = person.radius + ROBOT_RADIUS + 0.5 * cfg.clearance
    for p, q in zip(pts[:-1], pts[1:]):
        p, q = np.array(p), np.array(q)
        t = np.clip((np.array([0.9, 0.0]) - p) @ (q - p) / max((q - p) @ (q - p), 1e-12), 0.0, 1.0)
        assert np.linalg.norm(p + t * (q - p) - np.array([0.9, 0.0])) >= need - 1e-9


def _disc_cloud(x: float, y: float, r: float, h: float) -> np.ndarray:
    """Points on a vertical cylinder's surface (odometry frame, z up)."""
    a, z = np.meshgrid(np.linspace(0, 2 * math.pi, 24, endpoint=False), np.linspace(0.02, h, 6))
    return np.stack([x + r * np.cos(a).ravel(), y + r * np.sin(a).ravel(), z.ravel()], axis=1)


def test_the_ray_prefers_the_object_it_reaches_over_the_one_it_passes():
    from pointcog.types import Ray
    from sim.loop.orbit import ray_prefers_other

    # from a hand at (3, 1.5, 1.3) the ray passes 0.31 m beside a can at (2, 0) and hits a bottle at (2.5, 0.1)
    hand = np.array([3.0, 1.5, 1.3])
    ray = Ray(hand, np.array([2.5, 0.1, 0.1]) - hand)
    can, bottle = _disc_cloud(2.0, 0.0, 0.18, 0.6), _disc_cloud(2.5, 0.1, 0.04, 0.25)
    clouds = [can, bottle]
    assert ray_prefers_other(clouds, 0, ray, np.array([2.0, 0.0]), gate=0.4) == 1
    assert ray_prefers_other(clouds, 1, ray, np.array([2.5, 0.1]), gate=0.4) is None  # orbiting the right one
    assert ray_prefers_other(clouds, 0, ray, np.array([2.0, 0.0]), gate=0.6) is None  # within the gate: a piece of it


HIDDEN_BOTTLE = """seed: 1003
robot: {x: 0.0, y: 0.0, yaw_deg: 8.9, camera_pitch_deg: -10.0}
human: {x: 2.70, y: 1.32, gesture: point, target: t}
objects:
  - {id: occ, class: trash_can, x: 2.02, y: 0.32, yaw_deg: 158}
  - {id: t, class: bottle, x: 2.39, y: 0.38, scale: 0.8}
"""


def test_a_hidden_target_is_learned_after_driving_round_the_object_in_front_of_it():
    """The bottle is wholly hidden behind the can in the first view, so the first frame selects the can; from the
    orbit's side views the ray selects the bottle, so the robot orbits the bottle instead and learns that."""
    from sim.loop.episode import EpisodeSpec, RunConfig, Session
    from sim.scene.spec import loads_scene

    scene = loads_scene(HIDDEN_BOTTLE)
    episode = Session(RunConfig(boxes="truth", gesture=False, n_views=10), overlays=False).run(EpisodeSpec(1, scene, "hidden.yaml"))
    record = episode.record
    learning = record["stages"]["learning"]
    target = next(o for o in record["truth"]["objects"] if o["id"] == "t")
    assert target["visible_pixels"] == 0 and record["checks"]["target_correct"] is False  # the first frame's pick: the can
    assert len(learning["first_orbit_conflicts"]) >= 2 and learning["retargeted"] and len(learning["ray_conflicts"]) < 2
    assert learning["views"]["purity_mean"] >= 0.8 and learning["learned"]  # the views are the bottle's
    assert record["decision"]["answer"] == "new" and record["decision"]["learned_as"] == "bottle"
    assert record["checks"]["learned"] is True and record["checks"]["episode_correct"] is True


def test_without_retargeting_a_hidden_target_is_not_learned_from_the_object_in_front_of_it():
    from sim.loop.learning import LearningConfig, learn_by_orbit

    with Simulation(loads_scene(HIDDEN_BOTTLE)) as sim:
        rec = learn_by_orbit(sim, config=LearningConfig(n_views=10, retarget=False))
    assert rec.target_found and not rec.target_correct  # the can
    assert len(rec.ray_conflicts) >= 2 and not rec.retargeted and not rec.learned and rec.descriptors is None
    assert "hidden" in rec.reason
