"""pointcog.bag: the standard ROS 2 messages, image and TF conversions, and reading RGB-D frames from bags
(synthetic bags written here with rosbags; the round trip through a simulated run is tests/sim/test_bag_writer.py)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rosbags", reason="the ros extra (rosbags) is not installed: pip install 'pointcog[ros]'")

from pointcog import bag as rb  # noqa: E402
from pointcog.types import Intrinsics  # noqa: E402

INTR = Intrinsics(fx=50.0, fy=52.0, cx=15.5, cy=11.5, width=32, height=24)
SEC = 1_000_000_000


def _fields(typename: str) -> list[str]:
    return [name for name, _ in rb.typestore().fielddefs[typename][1]]


def test_message_definitions_are_the_standard_ones():
    assert _fields("sensor_msgs/msg/Image") == ["header", "height", "width", "encoding", "is_bigendian", "step", "data"]
    assert _fields("sensor_msgs/msg/CameraInfo") == [
        "header",
        "height",
        "width",
        "distortion_model",
        "d",
        "k",
        "r",
        "p",
        "binning_x",
        "binning_y",
        "roi",
    ]
    assert _fields("geometry_msgs/msg/TransformStamped") == ["header", "child_frame_id", "transform"]
    assert _fields("tf2_msgs/msg/TFMessage") == ["transforms"]
    assert _fields("nav_msgs/msg/Odometry") == ["header", "child_frame_id", "pose", "twist"]
    assert _fields("geometry_msgs/msg/Twist") == ["linear", "angular"]
    assert _fields("visualization_msgs/msg/MarkerArray") == ["markers"]
    assert _fields("std_msgs/msg/String") == ["data"]
    assert _fields("visualization_msgs/msg/Marker")[:10] == [
        "header",
        "ns",
        "id",
        "type",
        "action",
        "pose",
        "scale",
        "color",
        "lifetime",
        "frame_locked",
    ]
    # the hash ROS 2 (Iron and later) checks a recorded type against
    assert rb.typestore().hash_rihs01("sensor_msgs/msg/Image") == "RIHS01_d31d41a9a4c4bc8eae9be757b0beed306564f7526c88ea6a4588fb9582527d47"


def _cdr_roundtrip(m: object, typename: str) -> object:
    ts = rb.typestore()
    return ts.deserialize_cdr(bytes(ts.serialize_cdr(m, typename)), typename)


def test_colour_and_depth_images_round_trip_through_cdr_exactly():
    rng = np.random.default_rng(0)
    rgb = rng.integers(0, 256, (24, 32, 3), dtype=np.uint8)
    mm = rng.integers(0, 65536, (24, 32), dtype=np.uint16)
    c = _cdr_roundtrip(rb.image_message(rgb, "rgb8", 5 * SEC + 7), rb.IMAGE)
    d = _cdr_roundtrip(rb.image_message(mm, "16UC1", 5 * SEC + 7), rb.IMAGE)
    assert c.encoding == "rgb8" and c.step == 96 and rb.stamp_ns(c.header.stamp) == 5 * SEC + 7
    assert c.header.frame_id == rb.OPTICAL_FRAME
    assert rb.decode_color(c).tobytes() == rgb.tobytes()
    assert d.encoding == "16UC1" and d.step == 64 and d.is_bigendian == 0
    assert rb.decode_depth_raw(d).tobytes() == mm.tobytes()
    np.testing.assert_array_equal(rb.decode_depth(d), mm.astype(np.float32) / np.float32(1000.0))


def _raw_image(data: np.ndarray, encoding: str, step: int | None = None, bigendian: int = 0) -> object:
    h, w = data.shape[:2]
    row = data.reshape(h, -1).view(np.uint8)
    step = row.shape[1] if step is None else step
    padded = np.zeros((h, step), np.uint8)
    padded[:, : row.shape[1]] = row
    return rb.msg(rb.IMAGE, height=h, width=w, encoding=encoding, is_bigendian=bigendian, step=step, data=padded.ravel())


def test_other_encodings_are_converted():
    rng = np.random.default_rng(1)
    rgb = rng.integers(0, 256, (4, 5, 3), dtype=np.uint8)
    assert rb.decode_color(_raw_image(np.ascontiguousarray(rgb[:, :, ::-1]), "bgr8")).tobytes() == rgb.tobytes()
    rgba = np.concatenate([rgb, np.full((4, 5, 1), 7, np.uint8)], axis=2)
    assert rb.decode_color(_raw_image(rgba, "rgba8", step=24)).tobytes() == rgb.tobytes()  # 4 bytes of row padding
    bgra = np.ascontiguousarray(rgba[:, :, [2, 1, 0, 3]])
    assert rb.decode_color(_raw_image(bgra, "bgra8")).tobytes() == rgb.tobytes()
    grey = rgb[:, :, 0].copy()
    np.testing.assert_array_equal(rb.decode_color(_raw_image(grey, "mono8")), np.repeat(grey[:, :, None], 3, axis=2))
    metres = np.array([[1.5, np.nan, -2.0], [np.inf, 0.25, 0.0]], np.float32)
    np.testing.assert_array_equal(rb.decode_depth(_raw_image(metres, "32FC1")), [[1.5, 0, 0], [0, 0.25, 0]])
    mm = np.array([[1000, 2500, 0]], np.uint16)
    big = _raw_image(mm.astype(">u2"), "16UC1", bigendian=1)
    np.testing.assert_array_equal(rb.decode_depth(big), [[1.0, 2.5, 0.0]])


def test_unsupported_or_short_images_are_clear_errors():
    with pytest.raises(rb.BagError, match=r"/cam/color: colour encoding 'yuv422'"):
        rb.decode_color(_raw_image(np.zeros((2, 2, 2), np.uint8), "yuv422"), "/cam/color")
    with pytest.raises(rb.BagError, match=r"/cam/depth: depth encoding '8UC1' is not supported"):
        rb.decode_depth(_raw_image(np.zeros((2, 2), np.uint8), "8UC1"), "/cam/depth")
    short = rb.msg(rb.IMAGE, height=4, width=4, encoding="rgb8", step=12, data=np.zeros(20, np.uint8))
    with pytest.raises(rb.BagError, match=r"image of 4x4, step 12, has 20 bytes"):
        rb.decode_color(short)


def test_quaternions_round_trip_and_compose():
    from scipy.spatial.transform import Rotation

    R = Rotation.random(50, random_state=3).as_matrix()
    for r in R:
        q = rb.quaternion(r)
        assert q[3] >= 0 and abs(np.linalg.norm(q) - 1) < 1e-12
        qm = rb.msg("geometry_msgs/msg/Quaternion", x=q[0], y=q[1], z=q[2], w=q[3])
        np.testing.assert_allclose(rb.rotation(qm), r, atol=1e-12)
    np.testing.assert_allclose(rb.quaternion(np.diag([-1.0, -1.0, 1.0])), [0, 0, 1, 0], atol=1e-12)  # 180 deg yaw


def _T(yaw: float, xyz: tuple[float, float, float]) -> np.ndarray:
    T = np.eye(4)
    c, s = np.cos(yaw), np.sin(yaw)
    T[:2, :2] = [[c, -s], [s, c]]
    T[:3, 3] = xyz
    return T


def test_tf_tree_composes_the_chain_and_takes_the_latest_transform():
    tf = rb.TfTree()
    Tmo, Tcl = _T(0.1, (1.0, 0.0, 0.0)), _T(-0.4, (0.1, 0.0, 0.5))
    tf.add(rb.transform_message("map", "odom", Tmo, 0))
    for k in range(3):
        tf.add(rb.transform_message("odom", "base_link", _T(0.2 * k, (k, 0.0, 0.0)), k * SEC))
    tf.add(rb.transform_message("base_link", "camera_link", Tcl, 0), static=True)
    tf.add(rb.transform_message("camera_link", rb.OPTICAL_FRAME, rb.T_LINK_OPTICAL, 0), static=True)
    want = Tmo @ _T(0.2, (1.0, 0.0, 0.0)) @ Tcl @ rb.T_LINK_OPTICAL
    np.testing.assert_allclose(tf.lookup("map", rb.OPTICAL_FRAME, int(1.5 * SEC)), want, atol=1e-12)
    np.testing.assert_allclose(
        tf.lookup("map", rb.OPTICAL_FRAME, 5 * SEC)[:3, 3], (Tmo @ _T(0.4, (2.0, 0, 0)) @ Tcl @ rb.T_LINK_OPTICAL)[:3, 3], atol=1e-12
    )
    # down the tree and across: base_link seen from the optical frame is the inverse
    np.testing.assert_allclose(tf.lookup(rb.OPTICAL_FRAME, "base_link", 0), np.linalg.inv(Tcl @ rb.T_LINK_OPTICAL), atol=1e-12)
    assert tf.lookup("map", "elsewhere", 0) is None
    assert [p for p, _ in tf.chain(rb.OPTICAL_FRAME, 0)] == ["camera_link", "base_link", "odom", "map"]


# ---------------------------------------------------------------------------- synthetic bags
def _write_bag(
    path: Path,
    color: list[tuple[int, np.ndarray]],
    depth: list[tuple[int, object]],
    info: bool = True,
    info_size: tuple[int, int] | None = None,
) -> Path:
    """A rosbag2 (MCAP) folder: colour (stamp, rgb), depth (stamp, msg or uint16 array) in the order given."""
    from rosbags.rosbag2 import StoragePlugin, Writer

    ts = rb.typestore()
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        cc = w.add_connection(rb.COLOR_TOPIC, rb.IMAGE, typestore=ts)
        dc = w.add_connection(rb.DEPTH_TOPIC, rb.IMAGE, typestore=ts)
        tc = w.add_connection(rb.TF_TOPIC, rb.TF_MESSAGE, typestore=ts)
        sc = w.add_connection(rb.TF_STATIC_TOPIC, rb.TF_MESSAGE, typestore=ts)
        if info:
            ic = w.add_connection(rb.INFO_TOPIC, rb.CAMERA_INFO, typestore=ts)
            intr = INTR if info_size is None else Intrinsics(50.0, 50.0, 1.0, 1.0, *info_size)
            w.write(ic, 0, ts.serialize_cdr(rb.camera_info_message(intr, 0), rb.CAMERA_INFO))
        static = rb.msg(rb.TF_MESSAGE, transforms=[rb.transform_message("base_link", rb.OPTICAL_FRAME, rb.T_LINK_OPTICAL, 0)])
        w.write(sc, 0, ts.serialize_cdr(static, rb.TF_MESSAGE))
        for k in range(4):
            m = rb.msg(rb.TF_MESSAGE, transforms=[rb.transform_message("odom", "base_link", _T(0.0, (k, 0, 0)), k * SEC)])
            w.write(tc, k * SEC, ts.serialize_cdr(m, rb.TF_MESSAGE))
        for t, rgb in color:
            w.write(cc, max(t, 1), ts.serialize_cdr(rb.image_message(rgb, "rgb8", t), rb.IMAGE))
        for i, (t, d) in enumerate(depth):  # logged in the order given, whatever their header stamps
            m = rb.image_message(d, "16UC1", t) if isinstance(d, np.ndarray) else d
            w.write(dc, 10 * SEC + i, ts.serialize_cdr(m, rb.IMAGE))
    return path


def _rgb(k: int) -> np.ndarray:
    return np.full((24, 32, 3), 10 * k, np.uint8)


def _mm(k: int) -> np.ndarray:
    return np.full((24, 32), 1000 + k, np.uint16)


def test_colour_and_depth_pair_by_stamp_whatever_the_order(tmp_path):
    t0 = SEC // 10
    color = [(k * SEC + t0, _rgb(k)) for k in range(4)]
    # depth arrives out of order, 5 ms late, and frame 2 has none
    depth = [(3 * SEC + t0 + 5_000_000, _mm(3)), (t0 + 5_000_000, _mm(0)), (SEC + t0 + 5_000_000, _mm(1))]
    c = rb.scan_bag(_write_bag(tmp_path / "b", color, depth))
    assert (c.color, c.depth, c.info) == (rb.COLOR_TOPIC, rb.DEPTH_TOPIC, rb.INFO_TOPIC)
    assert c.out_of_order == {rb.COLOR_TOPIC: 0, rb.DEPTH_TOPIC: 1}
    assert [c.color_stamps[i] for i in c.unmatched] == [2 * SEC + t0]
    frames = list(rb.read_rgbd(c))
    assert [f.index for f in frames] == [0, 1, 2]
    assert [f.color_stamp_ns for f in frames] == [t0, SEC + t0, 3 * SEC + t0]
    assert [f.depth_stamp_ns - f.color_stamp_ns for f in frames] == [5_000_000] * 3
    for f, k in zip(frames, (0, 1, 3)):
        assert int(f.frame.rgb[0, 0, 0]) == 10 * k
        assert float(f.frame.depth[0, 0]) == pytest.approx((1000 + k) / 1000)
        # the camera pose in odom from TF: odom -> base_link (x = k) -> optical
        np.testing.assert_allclose(f.frame.T_world_camera, _T(0.0, (k, 0, 0)) @ rb.T_LINK_OPTICAL, atol=1e-12)
        assert f.frame.intrinsics == INTR
    # a tighter tolerance pairs nothing: the depth images are 5 ms off
    assert rb.scan_bag(tmp_path / "b", max_dt_s=0.004).pairs == ()


def test_a_bag_without_camera_info_or_of_another_size_is_a_clear_error(tmp_path):
    color, depth = [(0, _rgb(0))], [(0, _mm(0))]
    with pytest.raises(rb.BagError, match=r"no sensor_msgs/CameraInfo topic .*give --info-topic"):
        rb.scan_bag(_write_bag(tmp_path / "a", color, depth, info=False))
    with pytest.raises(rb.BagError, match=r"/camera/rgb/image_raw images are 32x24 \(rgb8\) but /camera/rgb/camera_info says 64x48"):
        rb.scan_bag(_write_bag(tmp_path / "b", color, depth, info_size=(64, 48)))
    with pytest.raises(rb.BagError, match=r"--depth-topic /nope is not a topic of this bag"):
        rb.scan_bag(tmp_path / "b", rb.BagTopics(depth="/nope"))
    with pytest.raises(rb.BagError, match=r"no such bag"):
        rb.scan_bag(tmp_path / "missing")


def test_a_32FC1_depth_in_metres_reads_the_same_as_16UC1(tmp_path):
    metres = _mm(4).astype(np.float32) / 1000
    d32 = _raw_image(metres, "32FC1")
    d32.header = rb.header(SEC, rb.OPTICAL_FRAME)
    f32 = next(rb.read_rgbd(rb.scan_bag(_write_bag(tmp_path / "a", [(SEC, _rgb(0))], [(SEC, d32)]))))
    f16 = next(rb.read_rgbd(rb.scan_bag(_write_bag(tmp_path / "b", [(SEC, _rgb(0))], [(SEC, _mm(4))]))))
    np.testing.assert_array_equal(f32.frame.depth, f16.frame.depth)


def test_a_bgr8_bag_with_a_bad_depth_encoding_names_the_topic(tmp_path):
    bad = _raw_image(np.zeros((24, 32), np.uint8), "8UC1")
    bad.header = rb.header(SEC, rb.OPTICAL_FRAME)
    c = rb.scan_bag(_write_bag(tmp_path / "a", [(SEC, _rgb(0))], [(SEC, bad)]))
    with pytest.raises(rb.BagError, match=r"/camera/depth_registered/image_raw: depth encoding '8UC1'"):
        list(rb.read_rgbd(c))


def test_perceive_needs_no_sim(tmp_path):
    """pointcog perceive --bag runs on a real robot's recording: pointcog.bag imports nothing of sim."""
    bag = _write_bag(tmp_path / "b", [(SEC, _rgb(0)), (2 * SEC, _rgb(1))], [(SEC, _mm(0)), (2 * SEC, _mm(1))])
    code = (
        "import sys, json\n"
        "from pointcog.bag import PerceiveConfig, perceive_bag\n"
        f"s = perceive_bag({str(bag)!r}, {str(tmp_path / 'out')!r}, PerceiveConfig())\n"
        "bad = sorted(m for m in sys.modules if m == 'sim' or m.startswith('sim.'))\n"
        "print(json.dumps({'sim': bad, 'frames': s['frames'], 'answers': s['answers']}))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300, check=True)
    got = json.loads(out.stdout.strip().splitlines()[-1])
    assert got == {"sim": [], "frames": 2, "answers": {"not-pointing": 2}}  # blank frames: no hand, so no pointing
    rec = json.loads((tmp_path / "out" / "frames" / "000001.json").read_text())
    assert rec["stamp_ns"] == 2 * SEC and rec["pose_from_tf"] is True
    assert rec["stages"]["stopped_at"] == "segment"
    assert (tmp_path / "out" / "report.md").read_text().count("| not-pointing |") == 2


def test_a_bag_of_compressed_images_says_so(tmp_path):
    from rosbags.rosbag2 import StoragePlugin, Writer

    ts = rb.typestore()
    with Writer(tmp_path / "c", version=9, storage_plugin=StoragePlugin.MCAP) as w:
        conn = w.add_connection("/camera/rgb/image_raw/compressed", "sensor_msgs/msg/CompressedImage", typestore=ts)
        m = rb.msg("sensor_msgs/msg/CompressedImage", header=rb.header(SEC, rb.OPTICAL_FRAME), format="jpeg", data=np.zeros(4, np.uint8))
        w.write(conn, SEC, ts.serialize_cdr(m, "sensor_msgs/msg/CompressedImage"))
    with pytest.raises(
        rb.BagError,
        match=r"cannot tell the color topic \(no candidates among the image topics none\); "
        r"give --color-topic; perceive reads raw sensor_msgs/Image, not the compressed "
        r"topics /camera/rgb/image_raw/compressed",
    ):
        rb.scan_bag(tmp_path / "c")
    with pytest.raises(rb.BagError, match=r"/camera/rgb/image_raw/compressed is sensor_msgs/msg/CompressedImage"):
        rb.scan_bag(tmp_path / "c", rb.BagTopics(color="/camera/rgb/image_raw/compressed"))


def test_without_rosbags_perceive_says_how_to_install_it(tmp_path):
    code = (
        "import sys; sys.modules['rosbags'] = None\n"
        "from pointcog.bag import BagError, perceive_bag\n"
        "try:\n    perceive_bag('x', 'y')\nexcept BagError as e:\n    print(e)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True)
    assert out.stdout.strip() == "ROS 2 bags need rosbags, which is not installed: pip install 'pointcog[ros]'"
