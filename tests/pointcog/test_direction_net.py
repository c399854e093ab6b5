"""The learned direction: the hand views' geometry against analytic answers, the fusion rule, the shipped net."""

from __future__ import annotations

import importlib.util
import math

import numpy as np
import pytest

from pointcog import direction, segment
from pointcog import direction_net as N
from pointcog.direction import DirectionConfig, LearnedConfig
from pointcog.types import Intrinsics

K = Intrinsics(fx=589.3, fy=589.3, cx=319.5, cy=239.5, width=640, height=480)


def _deg(a: np.ndarray, b: np.ndarray) -> float:
    return math.degrees(math.acos(float(np.clip(a @ b / np.linalg.norm(a) / np.linalg.norm(b), -1, 1))))


@pytest.mark.parametrize("uv", [(319.5, 239.5), (40.0, 400.0), (600.0, 20.0)])
def test_view_rotation_looks_along_the_pixel_ray_and_keeps_up(uv):
    R = N.view_rotation(K, *uv)
    ray = np.array([(uv[0] - K.cx) / K.fx, (uv[1] - K.cy) / K.fy, 1.0])
    assert np.allclose(R @ R.T, np.eye(3), atol=1e-12) and np.linalg.det(R) > 0
    assert np.allclose(R @ (ray / np.linalg.norm(ray)), [0, 0, 1], atol=1e-12)
    assert abs(R[0, 1]) < 1e-12  # the view's x axis is level: no component along the camera's y


def _plane_frame(z: float, spot: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """A fronto-parallel wall at depth z (grey), with a 3x3 white spot where 3D point ``spot`` projects."""
    rgb = np.full((K.height, K.width, 3), 100, np.uint8)
    depth = np.full((K.height, K.width), z, np.float32)
    if spot is not None:
        u, v = K.fx * spot[0] / spot[2] + K.cx, K.fy * spot[1] / spot[2] + K.cy
        rgb[int(round(v)) - 1 : int(round(v)) + 2, int(round(u)) - 1 : int(round(u)) + 2] = 255
    return rgb, depth


@pytest.mark.parametrize("centre", [(320.0, 240.0), (120.0, 380.0)])
def test_view_crop_puts_a_3d_point_where_the_view_projects_it_with_its_view_depth(centre):
    z = 2.0
    box = (centre[0] - 20, centre[1] - 20, centre[0] + 20, centre[1] + 20)
    view = N.hand_view(K, box, z)
    # a point 5 cm right of and 4 cm below the view's axis, on the wall
    axis = view.R[2] / view.R[2][2] * z
    p_view = view.R @ axis + np.array([0.05, 0.04, 0.0])
    p_cam = view.R.T @ p_view
    p_cam = p_cam * (z / p_cam[2])  # back onto the wall
    rgb, depth = _plane_frame(z, p_cam)
    colour, zv = N.view_crop(rgb, depth, K, view, N.FINE_M)
    q = view.R @ p_cam
    f = N.CROP * z / N.FINE_M
    c = (N.CROP - 1) / 2
    u, v = q[0] / q[2] * f + c, q[1] / q[2] * f + c
    bright = np.argwhere(colour[:, :, 0] > 150)
    assert len(bright) > 0
    assert np.allclose(bright.mean(axis=0), [v, u], atol=1.0)
    # depth along the view's axis at that pixel is the point's view-frame z
    assert zv[int(round(v)), int(round(u))] == pytest.approx(q[2], abs=2e-3)


def test_roll_by_a_quarter_turn_rotates_the_crop_and_the_direction():
    rgb = (np.random.default_rng(0).integers(0, 255, (K.height, K.width, 3))).astype(np.uint8)
    depth = np.full((K.height, K.width), 1.5, np.float32)
    view = N.hand_view(K, (300, 220, 340, 260), 1.5)
    a, _ = N.view_crop(rgb, depth, K, view, N.CONTEXT_M)
    b, _ = N.view_crop(rgb, depth, K, view, N.CONTEXT_M, roll=math.pi / 2)
    # crop pixel (x, y) of the rolled view sees view ray roll @ (x, y): a quarter turn of the image
    assert np.abs(b.astype(int) - np.rot90(a, k=1).astype(int)).mean() < 2.0


def test_directions_turn_between_camera_and_view_frames():
    view = N.hand_view(K, (10, 10, 50, 60), 2.0)
    d = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])
    assert np.allclose(N.to_camera(view, N.to_view(view, d)), d, atol=1e-12)


def test_net_input_channels():
    rgb, depth = _plane_frame(2.0)
    depth[230:250, 310:330] = 0.0  # no reading in the middle
    x = N.net_input(rgb, depth, K, N.hand_view(K, (300, 220, 340, 260), 2.0))
    assert x.shape == (2 * N.CHANNELS, N.CROP, N.CROP) and x.dtype == np.float32
    assert np.allclose(x[:3], (100 / 255 - 0.45) / 0.25, atol=1e-5)  # grey, normalised (the fine view)
    assert set(np.unique(x[4])) <= {0.0, 1.0} and (x[4] == 0).any()  # validity marks the missing rows
    assert np.all(x[3][x[4] == 0] == 0) and np.abs(x[3][x[4] == 1]).max() < 0.05  # a wall at the hand's depth


def test_unit_and_kappa():
    d, k = N.unit_and_kappa(np.array([[3.0, 0, 4.0, 2.0], [0, 0, 1.0, 50.0]]))
    assert np.allclose(d, [[0.6, 0, 0.8], [0, 0, 1]]) and np.allclose(k, [math.exp(2), math.exp(10)])


def test_fuse_is_the_product_of_two_von_mises_fisher_densities():
    a = np.array([0.0, 0.0, 1.0])
    b = np.array([math.sin(math.radians(10)), 0.0, math.cos(math.radians(10))])
    assert _deg(N.fuse(a, 100.0, b, 100.0, 30.0), a) == pytest.approx(5.0, abs=1e-6)
    # three times as concentrated: a quarter of the way (tan(x) = sin(10) / (3 + cos(10)))
    x = math.degrees(math.atan2(math.sin(math.radians(10)), 3 + math.cos(math.radians(10))))
    assert _deg(N.fuse(a, 300.0, b, 100.0, 30.0), a) == pytest.approx(x, abs=1e-6)
    assert np.allclose(N.fuse(a, 100.0, b, 1e6, 5.0), a)  # past the gate the net stands alone
    assert np.allclose(N.fuse(a, 100.0, None, 1e6, 30.0), a)


def test_band_kappa():
    t = {"edges_m": [1.75, 3.0], "kappa": [300.0, 200.0, 50.0]}
    assert [N.band_kappa(t, z) for z in (0.9, 2.0, 4.4)] == [300.0, 200.0, 50.0]


def _scene_frames():
    from sim.scene.spec import load_scene
    from sim.world.simulation import Simulation

    out = []
    for name in ("close", "mid", "far"):
        with Simulation(load_scene(f"scenes/{name}.yaml")) as s:
            out.append(s.render())
    return out


@pytest.fixture(scope="module")
def scene_frames():
    return _scene_frames()


def _error(f, method: str, models: str | None = None) -> float:
    seg = segment.run(f.frame, f.truth.hand_box)
    config = DirectionConfig(method=method, learned=LearnedConfig(models=models))
    r = direction.run(seg, direction.human_center(f.frame, f.truth.human_box), config)
    assert r.found, r.reason
    assert np.linalg.norm(r.ray.direction) == pytest.approx(1.0, abs=1e-9)
    return _deg(r.ray.direction, f.truth.ray_camera.direction)


def test_shipped_net_is_unit_deterministic_and_beats_the_arm_axis(scene_frames):
    f = scene_frames[0]
    seg = segment.run(f.frame, f.truth.hand_box)
    net = N.shared()
    z = float(np.median(seg.points[:, 2]))
    a = net.predict(f.frame.rgb, f.frame.depth, f.frame.intrinsics, seg.box, z)
    b = net.predict(f.frame.rgb, f.frame.depth, f.frame.intrinsics, seg.box, z)
    assert np.array_equal(a[0], b[0]) and a[1] == b[1] and a[1] > 0
    learned = [_error(fr, "learned") for fr in scene_frames]
    fused = [_error(fr, "fused") for fr in scene_frames]
    arm = [_error(fr, "arm-axis") for fr in scene_frames]
    assert np.mean(learned) < np.mean(arm), (learned, arm)
    assert max(learned) < 15.0 and max(fused) < 15.0, (learned, fused)


def test_learned_without_images_says_why():
    rng = np.random.default_rng(0)
    pts = rng.normal(0, 0.03, (200, 3)) + [0, 0, 1.5]
    seg = segment.HandSegment(found=True, points=pts, pixels=np.zeros((200, 2), np.int32))
    r = direction.run(seg, None, DirectionConfig(method="learned"))
    assert not r.found and "colour and depth" in r.reason


@pytest.mark.skipif(importlib.util.find_spec("torch") is None, reason="training needs torch (the train extra)")
def test_one_epoch_on_a_tiny_set_loads_and_runs_through_the_pipeline(tmp_path, scene_frames):
    from pointcog.pipeline import Pipeline, PipelineConfig
    from pointcog.train.direction import train
    from sim.data.dataset import DatasetSpec, generate

    data = tmp_path / "data"
    generate(DatasetSpec(seed=5, scenes=8, views=1), data)
    info = train(str(data), str(tmp_path / "models"), epochs=1, variants=1, calibration=str(data))
    assert info["views"] > 0 and info["calibration"]["geometry_kappa"]["kappa"]
    f = scene_frames[1]
    for method in ("learned", "fused"):
        cfg = PipelineConfig(direction=DirectionConfig(method=method, learned=LearnedConfig(models=str(tmp_path / "models"))))
        p = Pipeline(cfg).perceive(f.frame, f.truth.hand_box, f.truth.human_box)
        assert p.direction is not None and p.direction.found and p.direction.method == method
        assert np.linalg.norm(p.ray.direction) == pytest.approx(1.0, abs=1e-9)
