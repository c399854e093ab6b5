"""The assembled simulator against geometry and ground truth: depth, masks, boxes, rays, determinism."""

from __future__ import annotations

import gc
import hashlib
import resource
from dataclasses import replace
from pathlib import Path

import numpy as np
import pybullet as p
import pytest

from pointcog.types import INSTANCE_IDS
from sim.scene.spec import HumanSpec, RobotSpec, RoomSpec, Scene, SensorSpec, load_scene
from sim.sensor.frame_io import write_frame
from sim.sensor.kinect import axial_sigma


def _world_points(frame_depth, mask_sel, intrinsics, T):
    pts = intrinsics.backproject(frame_depth)[mask_sel].astype(np.float64)
    return pts @ T[:3, :3].T + T[:3, 3]


def _camera_forward_offset() -> float:
    from sim.world.physics import World
    from sim.world.robot import Turtlebot

    with World() as world:
        return float(Turtlebot(world, 0.0, 0.0, 0.0).T_base_camera[0, 3])


def _wall_scene(distance: float, profile: str) -> Scene:
    """The robot faces the +x wall from `distance` metres (camera to wall); the person stands behind it."""
    half = 5.0
    return Scene(
        seed=11,
        human=HumanSpec(x=-3.0, y=0.0, gesture="relaxed", yaw_deg=0.0),
        objects=(),
        robot=RobotSpec(x=half - distance - _camera_forward_offset(), y=0.0, yaw_deg=0.0),
        sensor=SensorSpec(profile=profile),
        room=RoomSpec(size=(2 * half, 2 * half)),
    )


@pytest.mark.parametrize("pitch", [0.0, 12.0])
def test_clean_floor_depth_matches_camera_height_and_pitch(make_sim, scenes_dir, pitch):
    scene = load_scene(scenes_dir / "demo.yaml")
    scene = replace(scene, sensor=replace(scene.sensor, profile="clean"), robot=replace(scene.robot, camera_pitch_deg=pitch))
    sim = make_sim(scene)
    f = sim.render()
    floor = (f.mask == INSTANCE_IDS["floor"]) & (f.clean_depth > 0)
    assert floor.sum() > 20000
    T = f.truth.T_world_camera
    pts = _world_points(f.frame.depth, floor, sim.intrinsics, T)
    assert np.abs(pts[:, 2]).max() < 1e-3  # every floor pixel lands on z = 0 within 1 mm
    # analytic: at the image centre column, depth of the floor at row v is h / (sin(pitch) + ... ) -> compare one row
    h = T[2, 3]
    assert 0.45 < h < 0.55
    optical_axis = T[:3, 2]
    assert np.degrees(np.arcsin(-optical_axis[2])) == pytest.approx(pitch, abs=1e-6)


@pytest.mark.parametrize("distance", [1.0, 2.0, 3.0])
def test_kinect_noise_on_a_flat_wall_matches_sigma(make_sim, distance):
    sim = make_sim(_wall_scene(distance, "kinect"))
    f = sim.render()
    wall = f.mask == INSTANCE_IDS["wall"]
    h, w = wall.shape
    centre = np.zeros_like(wall)
    centre[h // 2 - 60 : h // 2 + 60, w // 2 - 80 : w // 2 + 80] = True
    sel = wall & centre & (f.frame.depth > 0)
    assert sel.sum() > 15000
    clean = f.clean_depth[sel]
    assert np.ptp(clean) < 1e-4 and clean.mean() == pytest.approx(distance, abs=0.01)
    err = f.frame.depth[sel] - clean
    sigma = float(axial_sigma(np.array([distance]))[0])
    assert np.std(err) == pytest.approx(sigma, rel=0.2)
    assert abs(np.mean(err)) < max(0.5 * sigma, 0.002)


def test_instance_masks_cover_each_visible_object(demo_frame):
    sim, f = demo_frame
    truth = f.truth
    seen = [o for o in truth.objects if o.visible_pixels > 0]
    assert len(seen) >= 3
    for o in seen:
        sel = (f.mask == o.instance_id) & (f.clean_depth > 0)
        assert sel.sum() == o.visible_pixels
        pts = _world_points(f.clean_depth, sel, sim.intrinsics, truth.T_world_camera)
        assert np.all(pts >= o.box_min_world - 0.01) and np.all(pts <= o.box_max_world + 0.01), o.id
        x0, y0, x1, y1 = o.box_2d
        vs, us = np.nonzero(sel)
        assert (us.min(), vs.min(), us.max() + 1, vs.max() + 1) == (x0, y0, x1, y1)


def test_hand_box_contains_projected_fingertip_and_ray_hits_target(demo_frame):
    sim, f = demo_frame
    t = f.truth
    assert t.is_pointing and t.hand_box is not None and t.human_box is not None
    T_cw = np.linalg.inv(t.T_world_camera)
    tip_cam = T_cw[:3, :3] @ t.fingertip_world + T_cw[:3, 3]
    u, v = sim.intrinsics.project(tip_cam[None])[0]
    x0, y0, x1, y1 = t.hand_box
    assert x0 - 1 <= u <= x1 + 1 and y0 - 1 <= v <= y1 + 1
    hx0, hy0, hx1, hy1 = t.human_box
    assert hx0 <= x0 and hy0 <= y0 and hx1 >= x1 and hy1 >= y1
    target = t.object(t.target_id)
    centre = (target.box_min_world + target.box_max_world) / 2
    assert t.ray_world.distance_to(centre[None])[0] < 0.02
    # the camera-frame ray is the same line
    assert np.allclose(t.ray_camera.transformed(t.T_world_camera).origin, t.ray_world.origin, atol=1e-9)
    assert t.band in ("close", "mid", "far")


def test_shipped_band_scenes_land_in_their_band(make_sim, scenes_dir):
    for band in ("close", "mid", "far"):
        sim = make_sim(scenes_dir / f"{band}.yaml")
        f = sim.render()
        assert f.truth.band == band, (band, f.truth.hand_distance)
        assert f.truth.hand_box is not None


def _digest(folder: Path) -> dict[str, str]:
    return {n: hashlib.sha256((folder / n).read_bytes()).hexdigest() for n in ("rgb.png", "depth.png", "mask.png", "truth.json")}


def test_same_seed_same_bytes_different_seed_differs(tmp_path, make_sim, scenes_dir):
    scene = load_scene(scenes_dir / "demo.yaml")
    digests = []
    for i, seed in enumerate((scene.seed, scene.seed, scene.seed + 1)):
        sim = make_sim(replace(scene, seed=seed))
        write_frame(tmp_path / str(i), sim.render(), with_overlay=False)
        sim.close()
        digests.append(_digest(tmp_path / str(i)))
    assert digests[0] == digests[1]
    for name in ("rgb.png", "depth.png", "truth.json"):
        assert digests[0][name] != digests[2][name], name


def _rss_mb() -> float:
    with open("/proc/self/statm") as fh:
        return int(fh.read().split()[1]) * resource.getpagesize() / 2**20


@pytest.mark.slow
def test_create_render_close_cycles_do_not_leak(scenes_dir):
    from sim.world.simulation import Simulation

    scene = load_scene(scenes_dir / "demo.yaml")
    clients = []
    rss = []
    for i in range(200):
        sim = Simulation(scene)
        sim.render()
        clients.append(sim.world.client)
        sim.close()
        sim.close()  # idempotent
        if i in (20, 199):
            gc.collect()
            rss.append(_rss_mb())
    assert rss[1] - rss[0] < 100, rss
    assert not any(p.isConnected(c) for c in clients)


@pytest.mark.parametrize("name", ["demo", "close", "mid", "far", "cluttered"])
def test_true_ray_passes_through_target_in_every_shipped_scene(make_sim, scenes_dir, name):
    sim = make_sim(scenes_dir / f"{name}.yaml")
    t = sim.render().truth
    assert t.is_pointing and t.ray_world is not None
    target = t.object(t.target_id)
    centre = (target.box_min_world + target.box_max_world) / 2
    assert t.ray_world.distance_to(centre[None])[0] < 0.02
    # the ray leaves the fingertip towards the target, and the fingertip is on the hand
    assert np.dot(centre - t.ray_world.origin, t.ray_world.direction) > 0
    assert np.allclose(t.ray_world.origin, t.fingertip_world)


def test_render_command_in_another_process_gives_the_same_bytes(tmp_path, make_sim, scenes_dir):
    import subprocess
    import sys

    out = tmp_path / "cli"
    subprocess.run(
        [sys.executable, "-m", "sim.cli", "render", str(scenes_dir / "demo.yaml"), "--out", str(out)], check=True, capture_output=True
    )
    assert {p.name for p in out.iterdir()} == {"rgb.png", "depth.png", "mask.png", "truth.json", "overlay.png"}
    sim = make_sim(scenes_dir / "demo.yaml")
    write_frame(tmp_path / "here", sim.render(), with_overlay=False)
    assert _digest(out) == _digest(tmp_path / "here")


def test_pybullet_data_object_in_a_scene_is_rendered_and_masked(make_sim, scenes_dir):
    scene = load_scene(scenes_dir / "demo.yaml").to_dict()
    scene["objects"].append({"id": "duck", "class": "pybullet:duck_vhacd.urdf", "x": 2.0, "y": 0.05, "scale": 1.0})
    from sim.scene.spec import parse_scene

    sim = make_sim(parse_scene(scene, source="duck-scene"))
    f = sim.render()
    duck = f.truth.object("duck")
    assert duck.visible_pixels > 200 and duck.box_max_world[2] > 0.05
    assert abs(duck.box_min_world[2]) < 1e-6


def test_missing_egl_gives_an_install_hint(monkeypatch):
    import pyrender

    from sim.sensor import render

    def broken(*args, **kwargs):
        raise RuntimeError("eglInitialize failed")

    monkeypatch.setattr(pyrender, "OffscreenRenderer", broken)
    monkeypatch.setattr(render, "_OFFSCREEN", {})
    with pytest.raises(render.RendererError, match="apt-get install -y libegl1 libegl-mesa0"):
        render._offscreen(64, 48)


def _frame_bytes(sim_frame) -> list[bytes]:
    import json

    f = sim_frame.frame
    return [
        f.rgb.tobytes(),
        f.depth.tobytes(),
        sim_frame.mask.tobytes(),
        sim_frame.clean_depth.tobytes(),
        np.asarray(f.T_world_camera).tobytes(),
        json.dumps(sim_frame.truth.to_dict(), sort_keys=True).encode(),
    ]


@pytest.mark.parametrize("facing_robot", [False, True])
def test_moved_robot_renders_the_same_bytes_as_a_fresh_simulation(make_sim, scenes_dir, facing_robot):
    """Simulation.move_robot (views sharing one build) gives what a fresh Simulation at that pose gives."""
    scene = load_scene(scenes_dir / "demo.yaml")
    if facing_robot:  # a person with no target and no heading turns to the robot: must follow the move
        scene = replace(scene, human=replace(scene.human, gesture="wave", target=None, yaw_deg=None))
    r = scene.robot
    others = [
        RobotSpec(x=r.x + 0.4, y=r.y - 0.3, yaw_deg=r.yaw_deg + 8.0, camera_pitch_deg=r.camera_pitch_deg),
        RobotSpec(x=r.x - 0.3, y=r.y + 0.2, yaw_deg=r.yaw_deg - 5.0, camera_pitch_deg=r.camera_pitch_deg + 7.0),
    ]
    moved = make_sim(scene)
    moved.step(0.2, 0.3)  # odometry state that move_robot must reset
    for k, robot in enumerate(others):
        moved.move_robot(robot)
        got = _frame_bytes(moved.render(k + 1))
        fresh = make_sim(replace(scene, robot=robot))
        want = _frame_bytes(fresh.render(k + 1))
        fresh.close()
        assert got == want, k
    moved.move_robot(r)  # and back
    fresh = make_sim(scene)
    assert _frame_bytes(moved.render(3)) == _frame_bytes(fresh.render(3))


def test_simulations_in_a_shared_world_match_fresh_ones(make_sim, scenes_dir):
    """A World reused across scenes (as dataset shards do) is reset between them and changes no byte."""
    from sim.world.physics import World
    from sim.world.simulation import Simulation

    with World() as world:
        for name in ("demo", "cluttered", "demo"):
            scene = load_scene(scenes_dir / f"{name}.yaml")
            sim = Simulation(scene, world=world)
            got = _frame_bytes(sim.render(2))
            assert sim.world is world and "robot" in world.bodies
            sim.close()
            sim.close()
            assert not world.closed and set(world.bodies) == {"floor"}
            assert got == _frame_bytes(make_sim(scene).render(2)), name


def test_label_boxes_on_the_crop_equal_find_objects_and_bincount_for_the_person_and_objects():
    import scipy.ndimage

    from sim.world.simulation import _label_boxes_and_counts

    rng = np.random.default_rng(0)
    for _ in range(200):
        mask = np.where(rng.random((48, 64)) < 0.5, 1, 2).astype(np.uint16)  # floor and wall everywhere
        for _ in range(int(rng.integers(0, 6))):
            label = int(rng.choice([3, 4, 5, 6, 10, 11, 40]))
            y, x = int(rng.integers(0, 48)), int(rng.integers(0, 64))
            mask[y : y + int(rng.integers(1, 10)), x : x + int(rng.integers(1, 10))] = label
        want_slices, want_counts = scipy.ndimage.find_objects(mask), np.bincount(mask.ravel())
        slices, counts = _label_boxes_and_counts(mask, 4)
        for label in range(4, 48):
            assert (slices[label - 1] if label <= len(slices) else None) == (want_slices[label - 1] if label <= len(want_slices) else None)
            assert (counts[label] if label < len(counts) else 0) == (want_counts[label] if label < len(want_counts) else 0)
    assert _label_boxes_and_counts(np.ones((4, 4), dtype=np.uint16), 4)[0] == []
