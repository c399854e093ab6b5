"""Turtlebot 2: geometry, camera frame, drive kinematics and limits, collisions, odometry."""

from __future__ import annotations

import math

import numpy as np
import pybullet as p
import pytest

from sim.rng import stream
from sim.world.physics import World
from sim.world.robot import DriveLimits, OdometryNoise, Turtlebot


def _add_box(world: World, name: str, center, half_extents) -> int:
    shape = p.createCollisionShape(p.GEOM_BOX, halfExtents=half_extents, physicsClientId=world.client)
    body = p.createMultiBody(0, shape, basePosition=center, physicsClientId=world.client)
    return world.add_body(name, body)


def _pybullet_link_pose(world: World, body: int, link: str) -> np.ndarray:
    for j in range(p.getNumJoints(body, physicsClientId=world.client)):
        if p.getJointInfo(body, j, physicsClientId=world.client)[12].decode() == link:
            state = p.getLinkState(body, j, computeForwardKinematics=True, physicsClientId=world.client)
            T = np.eye(4)
            T[:3, :3] = np.array(p.getMatrixFromQuaternion(state[5])).reshape(3, 3)
            T[:3, 3] = state[4]
            return T
    raise KeyError(link)


def test_camera_optical_frame(world):
    robot = Turtlebot(world, 1.0, -2.0, 0.7)
    T_wb, T_wc = robot.T_world_base(), robot.T_world_camera()
    assert 0.45 <= T_wc[2, 3] <= 0.55
    np.testing.assert_allclose(T_wc[:3, 2], T_wb[:3, 0], atol=1e-9)  # z forward
    np.testing.assert_allclose(T_wc[:3, 0], -T_wb[:3, 1], atol=1e-9)  # x right
    np.testing.assert_allclose(T_wc[:3, 1], -T_wb[:3, 2], atol=1e-9)  # y down
    # camera at the front of the robot, ahead of the base centre
    assert 0.1 < (np.linalg.inv(T_wb) @ T_wc)[0, 3] < 0.177
    # the parsed URDF agrees with PyBullet's own forward kinematics
    T_pb = _pybullet_link_pose(world, world.body("robot"), "camera_optical")
    np.testing.assert_allclose(T_pb, T_wc, atol=1e-6)
    for link, T in robot.link_poses().items():
        if link != "base_link":
            np.testing.assert_allclose(_pybullet_link_pose(world, world.body("robot"), link), T, atol=1e-6)


def test_camera_pitch_looks_down(world):
    robot = Turtlebot(world, 0.0, 0.0, 0.0, camera_pitch_deg=15.0)
    T = robot.T_world_camera()
    assert T[2, 2] == pytest.approx(-math.sin(math.radians(15.0)), abs=1e-9)
    np.testing.assert_allclose(T[:3, 0], [0.0, -1.0, 0.0], atol=1e-9)
    assert T[2, 3] == pytest.approx(0.5, abs=1e-9)


def test_drive_straight_moves_one_metre(world):
    yaw = 0.7
    robot = Turtlebot(world, 0.5, 0.5, yaw)
    assert robot.drive(0.2, 0.0, 5.0)
    x, y, yaw_end = robot.pose
    d = np.array([x - 0.5, y - 0.5])
    dist = float(np.linalg.norm(d))
    assert abs(dist - 1.0) < 0.03
    assert dist == pytest.approx(1.0 - 0.2**2 / (2 * robot.limits.max_accel), abs=0.005)  # ramp
    assert math.atan2(d[1], d[0]) == pytest.approx(yaw, abs=1e-9)
    assert yaw_end == pytest.approx(yaw, abs=1e-12)
    np.testing.assert_allclose(world.pose("robot")[:2, 3], [x, y], atol=1e-6)


def test_turn_in_place(world):
    robot = Turtlebot(world, 2.0, 1.0, 0.0)
    assert robot.drive(0.0, 1.0, 2.0)
    x, y, yaw = robot.pose
    assert math.hypot(x - 2.0, y - 1.0) < 1e-3
    expected = 2.0 - 1.0**2 / (2 * robot.limits.max_alpha)  # ramp to 1 rad/s at max_alpha
    assert yaw == pytest.approx(expected, abs=0.02)
    assert robot.velocity == pytest.approx((0.0, 1.0))


def test_arc_integration_is_exact(world):
    """A full circle at constant (v, omega) returns to its start."""
    robot = Turtlebot(world, 0.0, 0.0, 0.0, limits=DriveLimits(max_accel=1e6, max_alpha=1e6))
    omega = 0.5
    assert robot.drive(0.2, omega, 2 * math.pi / omega, dt=0.05)
    x, y, yaw = robot.pose
    assert math.hypot(x, y) < 1e-6 and abs(yaw) < 1e-6


def test_velocity_and_acceleration_limits(world):
    robot = Turtlebot(world, 0.0, 0.0, 0.0)
    lim, dt = robot.limits, 0.02
    speeds = []
    for _ in range(100):
        assert robot.step(5.0, 10.0, dt)
        speeds.append(robot.velocity)
    v = np.array([s[0] for s in speeds])
    w = np.array([s[1] for s in speeds])
    assert v.max() <= lim.max_v + 1e-12 and w.max() <= lim.max_omega + 1e-12
    assert v[-1] == pytest.approx(lim.max_v) and w[-1] == pytest.approx(lim.max_omega)
    assert np.all(np.diff(np.r_[0.0, v]) <= lim.max_accel * dt + 1e-12)
    assert np.all(np.diff(np.r_[0.0, w]) <= lim.max_alpha * dt + 1e-12)
    assert v[0] == pytest.approx(lim.max_accel * dt)
    # reaches max_v after max_v / max_accel seconds, not before
    assert v[int(round(lim.max_v / lim.max_accel / dt)) - 2] < lim.max_v
    # braking ramps down too
    robot.step(0.0, 0.0, dt)
    assert robot.velocity[0] == pytest.approx(lim.max_v - lim.max_accel * dt)


@pytest.mark.parametrize("bad", [float("nan"), float("inf"), "0.2", None])
def test_bad_command_raises(world, bad):
    robot = Turtlebot(world, 0.0, 0.0, 0.0)
    with pytest.raises(ValueError, match="v must be a finite number"):
        robot.step(bad, 0.0, 0.02)
    with pytest.raises(ValueError, match="omega"):
        robot.step(0.1, bad, 0.02)
    with pytest.raises(ValueError, match="dt"):
        robot.step(0.1, 0.0, 0.0)
    assert robot.pose == (0.0, 0.0, 0.0)


def test_collision_stops_before_penetrating(world):
    robot = Turtlebot(world, 0.0, 0.0, 0.0)
    _add_box(world, "box", [1.0, 0.0, 0.2], [0.1, 0.3, 0.2])
    assert not robot.drive(0.5, 0.0, 5.0)
    assert robot.velocity == (0.0, 0.0)
    x = robot.pose[0]
    assert 0.55 < x < 0.9 - 0.177 + 1e-9  # front of the Kobuki never past the box face
    closest = p.getClosestPoints(world.body("robot"), world.body("box"), 0.05, physicsClientId=world.client)
    assert closest and min(c[8] for c in closest) >= 0.0
    assert world.contacts("robot") == []
    # creeping on from rest closes the last gap but never enters the box
    blocked = [robot.step(0.3, 0.0, 0.02) for _ in range(50)]
    assert not all(blocked) and not blocked[-1]
    closest = p.getClosestPoints(world.body("robot"), world.body("box"), 0.05, physicsClientId=world.client)
    assert 0.0 <= min(c[8] for c in closest) < 0.002
    x = robot.pose[0]
    # free to back away
    assert robot.drive(-0.2, 0.0, 1.0)
    assert robot.pose[0] < x


def test_noise_free_odometry_equals_truth(world):
    robot = Turtlebot(world, 0.3, -0.4, 1.0)
    assert robot.odometry == robot.pose
    for v, w in [(0.4, 0.0), (0.3, 0.8), (0.0, -2.0), (-0.2, 0.5), (0.7, 3.0)]:
        assert robot.drive(v, w, 1.3)
    np.testing.assert_allclose(robot.odometry, robot.pose, atol=1e-9)
    np.testing.assert_allclose(robot.T_world_camera(odometry=True), robot.T_world_camera(), atol=1e-9)


def _noisy_run(seed: int) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    with World() as w:
        robot = Turtlebot(w, 0.0, 0.0, 0.0, rng=stream(seed, "odometry"), odometry_noise=OdometryNoise.typical())
        for _ in range(4):  # a 1 m square
            robot.drive(0.3, 0.0, 3.5)
            robot.drive(0.0, 1.0, 1.9)
        return robot.pose, robot.odometry


def test_noisy_odometry_drifts_and_is_reproducible():
    truth_a, odom_a = _noisy_run(7)
    truth_b, odom_b = _noisy_run(7)
    _, odom_c = _noisy_run(8)
    assert truth_a == truth_b and odom_a == odom_b
    assert odom_a != odom_c
    err = math.hypot(odom_a[0] - truth_a[0], odom_a[1] - truth_a[1])
    assert 1e-3 < err < 0.5
    with World() as w, pytest.raises(ValueError, match="rng"):
        Turtlebot(w, 0.0, 0.0, 0.0, odometry_noise=OdometryNoise.typical())


def test_visual_parts_match_urdf(world):
    robot = Turtlebot(world, 0.0, 0.0, 0.0)
    parts = robot.visual_parts()
    assert parts is robot.visual_parts()  # built once
    poses = robot.link_poses()
    assert {link for _, link in parts} <= set(poses)
    assert all(part.instance == "robot" for part, _ in parts)
    kobuki = [part for part, link in parts if link == "base_link"]
    assert len(kobuki) == 1
    lo, hi = kobuki[0].mesh.bounds
    assert hi[0] - lo[0] == pytest.approx(0.354, abs=1e-3)
    assert hi[1] - lo[1] == pytest.approx(0.354, abs=1e-3)
    assert lo[2] == pytest.approx(0.015, abs=1e-6) and hi[2] == pytest.approx(0.105, abs=1e-6)
    world_pts = np.vstack([part.mesh.vertices @ poses[link][:3, :3].T + poses[link][:3, 3] for part, link in parts])
    assert world_pts[:, 2].min() == pytest.approx(0.0, abs=1e-6)  # wheels on the floor
    assert world_pts[:, 2].max() == pytest.approx(0.525, abs=1e-6)  # top of the Kinect
    assert np.abs(world_pts[:, :2]).max() <= 0.177 + 1e-3 + 0.03  # footprint ~ the Kobuki
    wheels = [link for _, link in parts if link.startswith("wheel_")]
    assert len(wheels) == 2
    track = poses["wheel_left_link"][1, 3] - poses["wheel_right_link"][1, 3]
    assert track == pytest.approx(0.23)


def test_reset_and_duplicate_name(world):
    robot = Turtlebot(world, 0.0, 0.0, 0.0)
    robot.drive(0.3, 0.5, 1.0)
    robot.reset(3.0, 4.0, -1.0)
    assert robot.pose == robot.odometry == (3.0, 4.0, -1.0)
    assert robot.velocity == (0.0, 0.0)
    np.testing.assert_allclose(world.pose("robot")[:3, 3], [3.0, 4.0, 0.0], atol=1e-6)
    with pytest.raises(ValueError, match="already exists"):
        Turtlebot(world, 5.0, 5.0, 0.0)


def test_a_placed_only_robot_has_no_body_and_the_same_frames(world):
    placed = Turtlebot(world, 1.0, -0.5, 0.4, camera_pitch_deg=10.0, name="placed", physical=False)
    assert "placed" not in world.bodies
    driven = Turtlebot(world, 1.0, -0.5, 0.4, camera_pitch_deg=10.0)
    assert np.array_equal(placed.T_world_camera(), driven.T_world_camera())
    placed.reset(2.0, 0.5, -1.0)
    driven.reset(2.0, 0.5, -1.0)
    assert all(np.array_equal(a, driven.link_poses()[k]) for k, a in placed.link_poses().items())
    with pytest.raises(RuntimeError, match="physical=False"):
        placed.step(0.1, 0.0, 0.1)
