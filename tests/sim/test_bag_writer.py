"""pointcog run --bag / --live (sim.data.bag, sim.loop.live): a learning episode's ROS 2 bag read back with rosbags
and with the mcap reader, its images against the frames' PNG bytes, its TF chain, and perceive on it."""

from __future__ import annotations

import base64
import json
import os
import shutil
import socket
import struct
from pathlib import Path

import cv2
import numpy as np
import pytest

pytest.importorskip("rosbags", reason="the ros extra (rosbags) is not installed: pip install 'pointcog[ros]'")

from pointcog import bag as rb  # noqa: E402
from pointcog.types import Intrinsics  # noqa: E402
from sim.data.bag import BagSink, RosStream, ros_observer  # noqa: E402
from sim.loop.episode import RunConfig, RunError, run_session  # noqa: E402
from sim.resources import resource_path  # noqa: E402
from sim.sensor.frame_io import depth_from_mm, depth_to_mm, write_png  # noqa: E402

N_VIEWS = 3
DT_NS = 50_000_000  # the orbit's control period (LearningConfig.dt)


class Capture:
    """A second run observer: every frame the stream publishes, by its stamp, and the first frame's perception."""

    def __init__(self, stream: RosStream) -> None:
        self.stream, self.frames, self.first = stream, {}, None

    def perceived(self, index, sf, per):
        self.frames[self.stream.t_ns] = sf
        self.first = (sf, per)

    def view(self, index, sf):
        self.frames[self.stream.t_ns] = sf


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """One learning episode (the demo session's first scene, a 3-view orbit) with its bag."""
    out = tmp_path_factory.mktemp("bagrun")
    scenes = out / "scenes"
    scenes.mkdir()
    shutil.copy(resource_path("scenes", "session", "01_learn.yaml"), scenes)
    stream = RosStream([BagSink(out / "bag")])
    cap = Capture(stream)
    run_session(scenes, out, RunConfig(n_views=N_VIEWS), observers=[stream, cap], log=lambda m: None)
    record = json.loads((out / "episodes" / "001.json").read_text())
    return out, out / "bag", record, cap


def _read_all(bag: Path) -> dict[str, list]:
    from rosbags.highlevel import AnyReader

    msgs: dict[str, list] = {}
    with AnyReader([bag], default_typestore=rb.typestore()) as r:
        for c, t, raw in r.messages():
            msgs.setdefault(c.topic, []).append((t, r.deserialize(raw, c.msgtype)))
    return msgs


def test_the_bag_has_the_topics_types_and_counts_in_both_readers(run):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    from rosbags.highlevel import AnyReader

    _, bag, record, _ = run
    learning = record["stages"]["learning"]
    assert learning["learned"] and learning["views"]["n"] == N_VIEWS
    frames = 1 + N_VIEWS
    steps = int(round(learning["drive_s"] * 1e9 / DT_NS))
    assert steps > 100
    want = {
        rb.COLOR_TOPIC: (rb.IMAGE, frames),
        rb.DEPTH_TOPIC: (rb.IMAGE, frames),
        rb.INFO_TOPIC: (rb.CAMERA_INFO, frames),
        rb.DEPTH_INFO_TOPIC: (rb.CAMERA_INFO, frames),
        rb.TF_TOPIC: (rb.TF_MESSAGE, frames + steps),
        rb.TF_STATIC_TOPIC: (rb.TF_MESSAGE, 1),
        rb.ODOM_TOPIC: ("nav_msgs/msg/Odometry", frames + steps),
        rb.CMD_VEL_TOPIC: ("geometry_msgs/msg/Twist", steps),
        rb.TRUTH_TOPIC: ("visualization_msgs/msg/MarkerArray", 1),
        rb.PERCEPTION_TOPIC: ("visualization_msgs/msg/MarkerArray", 1),
        rb.DECISION_TOPIC: ("std_msgs/msg/String", 1),
    }
    with AnyReader([bag], default_typestore=rb.typestore()) as r:
        got = {c.topic: (c.msgtype, c.msgcount) for c in r.connections}
        # the definitions stored in the bag are the standard ones (rosbags' Humble typestore)
        for c in r.connections:
            assert c.msgdef.data == rb.typestore().generate_msgdef(c.msgtype, ros_version=2)[0], c.topic
        assert r.duration == pytest.approx(steps * DT_NS, abs=1)  # the simulation clock
    assert got == want
    counts: dict[str, int] = {}
    with open(next(bag.glob("*.mcap")), "rb") as f:
        for schema, channel, _, decoded in make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages():
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
            assert schema.name == want[channel.topic][0]
            if channel.topic == rb.COLOR_TOPIC:
                assert (decoded.encoding, decoded.width, decoded.height) == ("rgb8", 640, 480)
    assert counts == {t: n for t, (_, n) in want.items()}


def test_images_equal_the_frames_png_files_byte_for_byte(run, tmp_path):
    _, bag, _, cap = run
    msgs = _read_all(bag)
    assert len(msgs[rb.COLOR_TOPIC]) == len(cap.frames) == 1 + N_VIEWS
    for (_, c), (_, d) in zip(msgs[rb.COLOR_TOPIC], msgs[rb.DEPTH_TOPIC]):
        t = rb.stamp_ns(c.header.stamp)
        assert rb.stamp_ns(d.header.stamp) == t and c.header.frame_id == d.header.frame_id == rb.OPTICAL_FRAME
        sf = cap.frames[t]
        write_png(tmp_path / "rgb.png", sf.frame.rgb)
        write_png(tmp_path / "depth.png", depth_to_mm(sf.frame.depth))
        png_rgb = cv2.cvtColor(cv2.imread(str(tmp_path / "rgb.png"), cv2.IMREAD_UNCHANGED), cv2.COLOR_BGR2RGB)
        png_mm = cv2.imread(str(tmp_path / "depth.png"), cv2.IMREAD_UNCHANGED)
        assert (c.encoding, d.encoding, png_mm.dtype) == ("rgb8", "16UC1", np.uint16)
        assert rb.decode_color(c).tobytes() == png_rgb.tobytes()
        assert rb.decode_depth_raw(d).tobytes() == png_mm.tobytes()
        assert (png_mm == 0).any()  # the Kinect's holes stay 0 = no reading


def test_tf_resolves_map_to_the_optical_frame(run):
    _, bag, _, cap = run
    msgs = _read_all(bag)
    tf = rb.TfTree()
    for topic in (rb.TF_TOPIC, rb.TF_STATIC_TOPIC):
        for _, m in msgs[topic]:
            for ts in m.transforms:
                tf.add(ts, static=topic == rb.TF_STATIC_TOPIC)
    t_last = max(cap.frames)
    assert [p for p, _ in tf.chain(rb.OPTICAL_FRAME, t_last)] == [rb.CAMERA_LINK, rb.BASE_LINK, rb.ODOM, rb.MAP]
    for t, sf in cap.frames.items():
        np.testing.assert_allclose(tf.lookup(rb.MAP, rb.OPTICAL_FRAME, t), sf.truth.T_world_camera, atol=1e-9)
        np.testing.assert_allclose(tf.lookup(rb.ODOM, rb.OPTICAL_FRAME, t), sf.frame.T_world_camera, atol=1e-9)
    # the odometry message says what odom -> base_link says
    _, odom = msgs[rb.ODOM_TOPIC][-1]
    T = tf.lookup(rb.ODOM, rb.BASE_LINK, rb.stamp_ns(odom.header.stamp))
    assert (odom.pose.pose.position.x, odom.pose.pose.position.y) == pytest.approx((T[0, 3], T[1, 3]), abs=1e-12)


def test_markers_and_the_decision_say_what_the_record_says(run):
    _, bag, record, cap = run
    msgs = _read_all(bag)
    ((_, truth),) = msgs[rb.TRUTH_TOPIC]
    ((_, perc),) = msgs[rb.PERCEPTION_TOPIC]
    ((_, dec),) = msgs[rb.DECISION_TOPIC]
    by_ns = lambda arr, ns: [m for m in arr.markers if m.ns == ns]  # noqa: E731
    (ray,) = by_ns(truth, "true_ray")
    assert ray.header.frame_id == rb.MAP and ray.type == 4
    np.testing.assert_allclose([ray.points[0].x, ray.points[0].y, ray.points[0].z], record["truth"]["ray_world"]["origin"], atol=1e-4)
    assert ray.points[1].z == pytest.approx(0.0, abs=1e-9)  # drawn down to the floor
    boxes = by_ns(truth, "objects")
    assert len(boxes) == len(record["truth"]["objects"])
    target = [b for b, o in zip(boxes, record["truth"]["objects"]) if o["id"] == record["truth"]["target_id"]]
    assert len(target) == 1 and (target[0].color.r, target[0].color.g, target[0].color.b) == pytest.approx((1.0, 0.85, 0.0))
    (est,) = by_ns(perc, "estimated_ray")
    assert est.header.frame_id == rb.ODOM
    np.testing.assert_allclose(
        [est.points[0].x, est.points[0].y, est.points[0].z], record["stages"]["direction"]["ray_world"]["origin"], atol=1e-4
    )
    cands = by_ns(perc, "candidates")
    assert len(cands) == len(record["stages"]["objects"]["candidates"])
    chosen = record["decision"]["target_index"]
    assert [m.id for m in cands if m.color.g == pytest.approx(0.55)] == [chosen]  # orange
    d = json.loads(dec.data)
    assert d["decision"] == record["decision"] and d["checks"] == record["checks"]
    assert d["frame_stamp_ns"] == min(cap.frames) == 0


def test_perceive_on_the_bag_gives_the_runs_decision(run, tmp_path):
    from pointcog.pipeline import Pipeline
    from pointcog.records import perception_record
    from pointcog.types import RGBDFrame
    from sim.loop.learning import default_pipeline

    _, bag, record, cap = run
    summary = rb.perceive_bag(bag, tmp_path, rb.PerceiveConfig())
    assert summary["frames"] == 1 + N_VIEWS and summary["unmatched_color"] == 0
    first = json.loads((tmp_path / "frames" / "000000.json").read_text())
    assert first["stamp_ns"] == 0 and first["pose_from_tf"]
    run_dec, bag_dec = record["decision"], first["decision"]
    assert bag_dec["pointing"] == run_dec["pointing"] is True
    assert record["checks"]["episode_correct"] and bag_dec["answer"] == "target"
    run_c = record["stages"]["objects"]["candidates"][run_dec["target_index"]]["centroid_world"]
    bag_c = first["stages"]["objects"]["candidates"][bag_dec["target_index"]]["centroid_world"]
    assert np.linalg.norm(np.subtract(run_c, bag_c)) < 0.02  # the same object
    ray = lambda rec: np.asarray(rec["stages"]["direction"]["ray_world"]["direction"])  # noqa: E731
    # the only difference is the depth's millimetre quantisation (the same boxes; the hand's segment moves the ray by
    # 1.3 deg in this frame with session 24's human box): the run's own frame in millimetres gives perceive's record exactly
    assert np.degrees(np.arccos(np.clip(ray(record) @ ray(first), -1, 1))) < 2.0
    sf, _ = cap.first
    mm = RGBDFrame(
        rgb=sf.frame.rgb,
        depth=depth_from_mm(depth_to_mm(sf.frame.depth)),
        intrinsics=sf.frame.intrinsics,
        T_world_camera=sf.frame.T_world_camera,
    )
    per = Pipeline(detector=default_pipeline("detector").detector).perceive(mm)
    mine = perception_record(per, mm.T_world_camera)
    theirs = {k: v for k, v in first["stages"].items() if k != "gesture"}
    assert mine == theirs


def test_a_bag_path_that_is_not_a_bag_is_refused(tmp_path):
    (tmp_path / "notes").mkdir()
    (tmp_path / "notes" / "keep.txt").write_text("mine")
    with pytest.raises(RunError, match=r"--bag .*notes: exists and is not a bag folder"):
        ros_observer(tmp_path / "notes")
    assert (tmp_path / "notes" / "keep.txt").read_text() == "mine"


class _WsClient:
    """A minimal RFC 6455 client of a Foxglove WebSocket server: text (JSON) and binary frames, masked sends."""

    def __init__(self, port: int) -> None:
        self.s = socket.create_connection(("127.0.0.1", port), timeout=10)
        key = base64.b64encode(os.urandom(16)).decode()
        self.s.sendall(
            (
                f"GET / HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
                f"Sec-WebSocket-Key: {key}\r\nSec-WebSocket-Version: 13\r\n"
                "Sec-WebSocket-Protocol: foxglove.sdk.v1, foxglove.websocket.v1\r\n\r\n"
            ).encode()
        )
        self.buf = b""
        while b"\r\n\r\n" not in self.buf:
            self.buf += self.s.recv(4096)
        head, self.buf = self.buf.split(b"\r\n\r\n", 1)
        assert head.startswith(b"HTTP/1.1 101")

    def _need(self, k: int) -> None:
        while len(self.buf) < k:
            self.buf += self.s.recv(65536)

    def receive(self) -> tuple[int, bytes]:
        """(opcode, payload) of the next frame: 1 text, 2 binary."""
        self._need(2)
        size, off = self.buf[1] & 0x7F, 2
        if size in (126, 127):
            off = 4 if size == 126 else 10
            self._need(off)
            size = struct.unpack(">H" if off == 4 else ">Q", self.buf[2:off])[0]
        self._need(off + size)
        op, data = self.buf[0] & 0x0F, self.buf[off : off + size]
        self.buf = self.buf[off + size :]
        return op, data

    def send_json(self, obj: dict) -> None:
        data, mask = json.dumps(obj).encode(), os.urandom(4)
        assert len(data) < 126
        self.s.sendall(bytes([0x81, 0x80 | len(data)]) + mask + bytes(b ^ mask[i % 4] for i, b in enumerate(data)))

    def close(self) -> None:
        self.s.close()


def test_the_live_view_advertises_the_bags_topics_and_sends_their_cdr_messages():
    pytest.importorskip("foxglove", reason="the live extra (foxglove-sdk) is not installed: pip install 'pointcog[live]'")
    from sim.loop.live import LiveSink

    sink = LiveSink(port=0)  # a free port
    client = None
    try:
        client = _WsClient(sink.port)
        server_info, advertise = (json.loads(client.receive()[1]) for _ in range(2))
        assert server_info["op"] == "serverInfo" and server_info["name"] == "pointcog"
        assert advertise["op"] == "advertise"
        channels = {c["topic"]: c for c in advertise["channels"]}
        assert {t: (c["encoding"], c["schemaName"], c["schemaEncoding"]) for t, c in channels.items()} == {
            t: ("cdr", ty, "ros2msg") for t, ty in rb.TOPIC_TYPES.items()
        }
        info = channels[rb.INFO_TOPIC]
        assert info["schema"] == rb.typestore().generate_msgdef(rb.CAMERA_INFO, ros_version=2)[0]
        assert not sink.wait_for_client(0.01)
        client.send_json({"op": "subscribe", "subscriptions": [{"id": 7, "channelId": info["id"]}]})
        assert sink.wait_for_client(10)
        data = bytes(rb.typestore().serialize_cdr(rb.camera_info_message(Intrinsics.kinect_v1(), 0), rb.CAMERA_INFO))
        sink.write(rb.INFO_TOPIC, rb.CAMERA_INFO, data, 123_456_789)
        op, payload = client.receive()
        while op != 2:
            op, payload = client.receive()
        # message data: opcode 1, subscription id, log time, the CDR bytes as written
        assert payload[0] == 1 and struct.unpack("<IQ", payload[1:13]) == (7, 123_456_789) and payload[13:] == data
    finally:
        if client is not None:
            client.close()
        sink.close()


def test_export_bag_writes_a_dataset_folders_frames_with_their_png_pixels_and_poses(tmp_path, capsys):
    from pointcog.data import Dataset
    from sim.cli import main
    from sim.data.dataset import DatasetSpec, generate

    generate(DatasetSpec(scenes=2, seed=11, shard_scenes=2), tmp_path / "ds", workers=1, progress=False)
    assert main(["export-bag", str(tmp_path / "ds"), str(tmp_path / "bag")]) == 0
    msgs = _read_all(tmp_path / "bag")
    ds = Dataset(tmp_path / "ds")
    assert len(msgs[rb.COLOR_TOPIC]) == len(msgs[rb.DEPTH_TOPIC]) == len(msgs[rb.TRUTH_TOPIC]) == len(ds) == 2
    tf = rb.TfTree()
    for topic in (rb.TF_TOPIC, rb.TF_STATIC_TOPIC):
        for _, m in msgs[topic]:
            for ts in m.transforms:
                tf.add(ts)
    for k, ((_, c), (_, d)) in enumerate(zip(msgs[rb.COLOR_TOPIC], msgs[rb.DEPTH_TOPIC])):
        png_rgb = cv2.cvtColor(cv2.imread(str(ds.path("rgb", k)), cv2.IMREAD_UNCHANGED), cv2.COLOR_BGR2RGB)
        png_mm = cv2.imread(str(ds.path("depth", k)), cv2.IMREAD_UNCHANGED)
        assert rb.decode_color(c).tobytes() == png_rgb.tobytes()
        assert rb.decode_depth_raw(d).tobytes() == png_mm.tobytes()
        t = rb.stamp_ns(c.header.stamp)
        assert t == k * 1_000_000_000
        sample = ds[k]
        # truth.json keeps poses to 6 decimals (not quite orthonormal); a quaternion is a rotation: 1e-6
        np.testing.assert_allclose(tf.lookup(rb.MAP, rb.OPTICAL_FRAME, t), sample.truth.T_world_camera, atol=1e-6)
        np.testing.assert_allclose(tf.lookup(rb.ODOM, rb.OPTICAL_FRAME, t), sample.frame.T_world_camera, atol=1e-6)
        base = tf.lookup(rb.MAP, rb.BASE_LINK, t)
        assert abs(base[2, 3]) < 1e-5 and abs(base[2, 2] - 1.0) < 1e-6  # base_link on the floor, upright
    # a second export over the first replaces it (here compressed: the same messages, fewer bytes); a folder
    # that is not a bag is refused
    size = sum(f.stat().st_size for f in (tmp_path / "bag").iterdir())
    assert main(["export-bag", str(tmp_path / "ds"), str(tmp_path / "bag"), "--compress"]) == 0
    again = _read_all(tmp_path / "bag")
    assert [rb.decode_color(m).tobytes() for _, m in again[rb.COLOR_TOPIC]] == [
        rb.decode_color(m).tobytes() for _, m in msgs[rb.COLOR_TOPIC]
    ]
    assert sum(f.stat().st_size for f in (tmp_path / "bag").iterdir()) < 0.8 * size
    assert main(["export-bag", str(tmp_path / "ds"), str(tmp_path / "ds")]) == 2
    assert "exists and is not a bag folder" in capsys.readouterr().err


def test_perceive_command_line(run, tmp_path, capsys):
    from sim.cli import main

    _, bag, _, _ = run
    assert main(["perceive", "--bag", str(tmp_path / "nothing"), "--out", str(tmp_path / "o")]) == 2
    assert "no such bag" in capsys.readouterr().err
    assert main(["perceive", "--bag", str(bag), "--out", str(tmp_path / "o"), "--limit", "1", "--no-gesture", "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["frames"] == 1 and summary["pairs"] == 1 + N_VIEWS and summary["answers"] == {"target": 1}
    assert sorted(p.name for p in (tmp_path / "o" / "frames").iterdir()) == ["000000.json"]
