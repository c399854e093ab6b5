"""Frame and ground-truth types: geometry against analytic answers, validation, JSON round trip."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from pointcog.types import BANDS, Intrinsics, Ray, RGBDFrame, band_of


def test_kinect_intrinsics_field_of_view():
    k = Intrinsics.kinect_v1()
    h, v = k.fov_deg
    assert abs(h - 57.0) < 0.5 and abs(v - 43.0) < 1.5
    assert (k.width, k.height) == (640, 480)
    assert Intrinsics.kinect_v1(320, 240).fov_deg == pytest.approx(k.fov_deg, abs=0.2)


def test_project_backproject_round_trip():
    k = Intrinsics.kinect_v1()
    depth = np.full((480, 640), 2.0, dtype=np.float32)
    pts = k.backproject(depth)
    # the principal point sees straight ahead; the right edge is at tan(fov/2) * z
    assert pts[240, 320, 0] == pytest.approx(2.0 * (320 - k.cx) / k.fx, abs=1e-6)
    assert pts[0, 639, 0] == pytest.approx(2.0 * (639 - k.cx) / k.fx, abs=1e-5)
    uv = k.project(pts.reshape(-1, 3))
    u, v = np.meshgrid(np.arange(640), np.arange(480))
    assert np.allclose(uv[:, 0], u.ravel(), atol=1e-3) and np.allclose(uv[:, 1], v.ravel(), atol=1e-3)


def test_ray_distance_and_transform():
    r = Ray(np.zeros(3), np.array([0.0, 0.0, 2.0]))
    assert np.allclose(r.direction, [0, 0, 1])
    d = r.distance_to(np.array([[1.0, 0, 5], [0, 0, -3], [0, 2, 1]]))
    assert d == pytest.approx([1.0, 3.0, 2.0])  # behind the origin: distance to the origin
    c, s = math.cos(0.3), math.sin(0.3)
    T = np.array([[c, -s, 0, 1], [s, c, 0, 2], [0, 0, 1, 3], [0, 0, 0, 1.0]])
    rt = r.transformed(T)
    assert np.allclose(rt.origin, [1, 2, 3]) and np.allclose(rt.direction, [0, 0, 1])
    with pytest.raises(ValueError, match="non-zero direction"):
        Ray(np.zeros(3), np.zeros(3))
    with pytest.raises(ValueError):
        Ray(np.array([np.nan, 0, 0]), np.array([1.0, 0, 0]))


def test_bands_follow_table_2_6():
    assert BANDS == {"close": (0.5, 1.0), "mid": (1.0, 1.7), "far": (1.7, 4.5)}
    assert [band_of(x) for x in (0.4, 0.5, 0.99, 1.0, 1.69, 1.7, 4.49, 4.5, float("nan"))] == [
        None,
        "close",
        "close",
        "mid",
        "mid",
        "far",
        "far",
        None,
        None,
    ]


def test_rgbd_frame_rejects_bad_arrays():
    k = Intrinsics.kinect_v1(64, 48)
    rgb = np.zeros((48, 64, 3), np.uint8)
    depth = np.zeros((48, 64), np.float32)
    RGBDFrame(rgb, depth, k)
    with pytest.raises(ValueError, match="uint8"):
        RGBDFrame(rgb.astype(np.float32), depth, k)
    with pytest.raises(ValueError, match="float32"):
        RGBDFrame(rgb, depth.astype(np.float64), k)
    with pytest.raises(ValueError, match="registered"):
        RGBDFrame(rgb, np.zeros((47, 64), np.float32), k)
    with pytest.raises(ValueError, match="intrinsics"):
        RGBDFrame(rgb, depth, Intrinsics.kinect_v1())
    with pytest.raises(ValueError, match="T_world_camera"):
        RGBDFrame(rgb, depth, k, T_world_camera=np.full((4, 4), np.nan))


def test_intrinsics_reject_nonsense():
    with pytest.raises(ValueError, match="fx"):
        Intrinsics(float("nan"), 1, 0, 0, 10, 10)
    with pytest.raises(ValueError, match="positive"):
        Intrinsics(-1, 1, 0, 0, 10, 10)
    k = Intrinsics.kinect_v1()
    assert Intrinsics.from_dict(json.loads(json.dumps(k.to_dict()))) == k
