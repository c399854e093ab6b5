"""``pointcog run --bag DIR`` (and ``--live``): what the robot saw and did, as ROS 2 messages.

:class:`RosStream` is a run observer (:class:`sim.loop.episode.Observers`): it turns the run's events into the
standard messages of :mod:`pointcog.bag` and hands them, serialised as CDR, to its sinks: a
:class:`BagSink` (a rosbag2 folder with MCAP storage, written by rosbags) and/or the live view
(:class:`sim.loop.live.LiveSink`). Per episode, on the simulation clock (each control step of the orbit
advances it by its ``dt``; episodes follow one another ``EPISODE_GAP_S`` apart):

* ``/tf_static`` (base_link -> camera_link -> camera_rgb_optical_frame, the scene's camera pitch);
* every rendered frame (the first and each orbit view): colour (``rgb8``), depth (``16UC1`` mm, the
  :func:`sim.sensor.frame_io.depth_to_mm` of the frame, so equal to the frame's depth PNG), both camera infos,
  ``/tf`` (map -> odom: the true pose against odometry; odom -> base_link: odometry) and ``/odom``;
* every control step: ``/cmd_vel`` (``geometry_msgs/Twist``), then ``/odom`` and ``/tf`` after it;
* after the first frame's perception: ``/pointcog/truth`` (map frame: the true ray, the objects' boxes,
  the target's in yellow) and ``/pointcog/perception`` (odom frame: the estimated ray, the candidates'
  boxes, the chosen one in orange with the answer) as ``visualization_msgs/MarkerArray``;
* at the episode's end: ``/pointcog/decision``, a ``std_msgs/String`` holding JSON (episode, the stamp of
  the frame decided on, decision, checks, the true class).
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from pointcog import bag as rb
from sim.sensor.frame_io import depth_to_mm

EPISODE_GAP_S = 1.0
EXPORT_PERIOD_S = 1.0  # export-bag: dataset frame k is stamped k seconds
MARKER_ARRAY = "visualization_msgs/msg/MarkerArray"
RAY_LENGTH = 4.0  # metres drawn of a ray that does not reach the floor
_GREEN, _RED, _YELLOW, _GREY, _CYAN, _ORANGE = (
    (0.2, 0.85, 0.3),
    (0.95, 0.2, 0.2),
    (1.0, 0.85, 0.0),
    (0.6, 0.6, 0.6),
    (0.0, 0.8, 0.9),
    (1.0, 0.55, 0.0),
)


class Sink(Protocol):
    def write(self, topic: str, msgtype: str, data: bytes, t_ns: int) -> None: ...

    def close(self) -> None: ...


def _qos(transient_local: bool) -> list[Any]:
    from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime

    zero = QosTime(0, 0)
    return [
        Qos(
            QosHistory.KEEP_LAST,
            1 if transient_local else 10,
            QosReliability.RELIABLE,
            QosDurability.TRANSIENT_LOCAL if transient_local else QosDurability.VOLATILE,
            zero,
            zero,
            QosLiveliness.AUTOMATIC,
            zero,
            False,
        )
    ]


def _clear_bag_folder(path: Path) -> None:
    """Remove an earlier rosbag2 folder at ``path`` (metadata.yaml and .mcap files only); anything else is an error."""
    if not path.exists():
        return
    from sim.loop.episode import RunError

    if (
        path.is_dir()
        and (path / "metadata.yaml").is_file()
        and all(f.name == "metadata.yaml" or f.suffix == ".mcap" for f in path.iterdir())
    ):
        shutil.rmtree(path)
        return
    raise RunError(f"--bag {path}: exists and is not a bag folder an earlier run wrote; give a new path")


class BagSink:
    """A rosbag2 folder (``metadata.yaml`` + ``<name>.mcap``), one connection per topic on its first message;
    ``compress``: zstd-compressed MCAP chunks (what rosbag2's own MCAP plugin writes with its zstd presets)."""

    def __init__(self, path: str | Path, compress: bool = False) -> None:
        rb._rosbags()
        from rosbags.rosbag2 import CompressionFormat, CompressionMode, StoragePlugin, Writer

        self.path = Path(path)
        _clear_bag_folder(self.path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.writer: Writer | None = Writer(self.path, version=9, storage_plugin=StoragePlugin.MCAP)
        if compress:
            self.writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
        self.writer.open()
        self.connections: dict[str, Any] = {}

    def write(self, topic: str, msgtype: str, data: bytes, t_ns: int) -> None:
        assert self.writer is not None  # not closed
        conn = self.connections.get(topic)
        if conn is None:
            conn = self.writer.add_connection(
                topic, msgtype, typestore=rb.typestore(), offered_qos_profiles=_qos(topic == rb.TF_STATIC_TOPIC)
            )
            self.connections[topic] = conn
        self.writer.write(conn, int(t_ns), data)

    def close(self) -> None:
        if self.writer is not None:
            self.writer.close()
            self.writer = None


def _color(rgb: tuple[float, float, float], a: float = 1.0) -> Any:
    return rb.msg("std_msgs/msg/ColorRGBA", r=float(rgb[0]), g=float(rgb[1]), b=float(rgb[2]), a=float(a))


def _point(p: np.ndarray) -> Any:
    return rb.msg("geometry_msgs/msg/Point", x=float(p[0]), y=float(p[1]), z=float(p[2]))


def _marker(ns: str, mid: int, kind: int, frame: str, t_ns: int, color: Any, **fields: Any) -> Any:
    pose = fields.pop("pose", rb.pose_message(np.eye(4)))
    scale = fields.pop("scale", (1.0, 1.0, 1.0))
    return rb.msg(
        "visualization_msgs/msg/Marker",
        header=rb.header(t_ns, frame),
        ns=ns,
        id=mid,
        type=kind,
        action=0,
        pose=pose,
        scale=rb.msg("geometry_msgs/msg/Vector3", x=float(scale[0]), y=float(scale[1]), z=float(scale[2])),
        color=color,
        **fields,
    )


def ray_points(origin: np.ndarray, direction: np.ndarray, length: float = RAY_LENGTH) -> np.ndarray:
    """The ray from its origin to where it meets the floor (z = 0), at most ``length`` metres."""
    o, d = np.asarray(origin, float), np.asarray(direction, float)
    d = d / max(float(np.linalg.norm(d)), 1e-12)
    s = min(length, -o[2] / d[2]) if d[2] < -1e-6 else length
    return np.stack([o, o + max(s, 0.0) * d])


def _ray_marker(ns: str, ray: dict[str, Any] | None, frame: str, t_ns: int, color: tuple) -> list[Any]:
    if not ray:
        return []
    pts = ray_points(np.asarray(ray["origin"]), np.asarray(ray["direction"]))
    return [_marker(ns, 0, 4, frame, t_ns, _color(color), scale=(0.02, 0.0, 0.0), points=[_point(p) for p in pts])]


def _box_marker(ns: str, mid: int, lo: np.ndarray, hi: np.ndarray, frame: str, t_ns: int, color: tuple, a: float) -> Any:
    T = np.eye(4)
    T[:3, 3] = (np.asarray(lo) + np.asarray(hi)) / 2.0
    size = np.maximum(np.asarray(hi) - np.asarray(lo), 0.01)
    return _marker(ns, mid, 1, frame, t_ns, _color(color, a), pose=rb.pose_message(T), scale=tuple(size))


def _text_marker(ns: str, text: str, at: np.ndarray, frame: str, t_ns: int) -> Any:
    T = np.eye(4)
    T[:3, 3] = at
    return _marker(ns, 0, 9, frame, t_ns, _color((1.0, 1.0, 1.0)), pose=rb.pose_message(T), scale=(0.0, 0.0, 0.15), text=text)


def _clear_all(frame: str, t_ns: int) -> Any:
    m = _marker("", 0, 0, frame, t_ns, _color((0.0, 0.0, 0.0), 0.0))
    m.action = 3  # DELETEALL: the previous episode's markers go
    return m


def truth_markers(truth: Any, t_ns: int) -> Any:
    """The ground truth in the map frame: the true ray (green) and the objects' boxes (the target's yellow)."""
    ms = [_clear_all(rb.MAP, t_ns)]
    if truth.ray_world is not None:
        ms += _ray_marker("true_ray", {"origin": truth.ray_world.origin, "direction": truth.ray_world.direction}, rb.MAP, t_ns, _GREEN)
    for k, o in enumerate(truth.objects):
        target = o.id == truth.target_id
        ms.append(
            _box_marker("objects", k, o.box_min_world, o.box_max_world, rb.MAP, t_ns, _YELLOW if target else _GREY, 0.6 if target else 0.35)
        )
    return rb.msg(MARKER_ARRAY, markers=ms)


def _images(rgb: np.ndarray, depth_mm: np.ndarray, intr: Any, t_ns: int) -> list[tuple[str, str, Any]]:
    info = rb.camera_info_message(intr, t_ns)
    return [
        (rb.COLOR_TOPIC, rb.IMAGE, rb.image_message(rgb, "rgb8", t_ns)),
        (rb.DEPTH_TOPIC, rb.IMAGE, rb.image_message(depth_mm, "16UC1", t_ns)),
        (rb.INFO_TOPIC, rb.CAMERA_INFO, info),
        (rb.DEPTH_INFO_TOPIC, rb.CAMERA_INFO, info),
    ]


class RosStream:
    """The run observer that publishes the episode as ROS 2 messages (module docstring)."""

    def __init__(self, sinks: list[Sink]) -> None:
        self.sinks = sinks
        self.t_ns = 0
        self.sim: Any = None
        self.first_stamp_ns = 0
        self.frames = 0
        self.messages = 0

    # ---- plumbing
    def _send(self, topic: str, msgtype: str, message: Any, t_ns: int | None = None) -> None:
        data = bytes(rb.typestore().serialize_cdr(message, msgtype))
        t = self.t_ns if t_ns is None else t_ns
        for s in self.sinks:
            s.write(topic, msgtype, data, t)
        self.messages += 1

    def _base_poses(self) -> tuple[np.ndarray, np.ndarray]:
        robot = self.sim.robot
        return robot.T_world_base(), robot.T_world_base(odometry=True)

    def _odometry(self) -> None:
        t = self.t_ns
        T_map_base, T_odom_base = self._base_poses()
        T_map_odom = T_map_base @ np.linalg.inv(T_odom_base)
        self._send(
            rb.TF_TOPIC,
            rb.TF_MESSAGE,
            rb.msg(
                rb.TF_MESSAGE,
                transforms=[
                    rb.transform_message(rb.MAP, rb.ODOM, T_map_odom, t),
                    rb.transform_message(rb.ODOM, rb.BASE_LINK, T_odom_base, t),
                ],
            ),
        )
        v, w = self.sim.robot.velocity
        twist = rb.msg(
            "geometry_msgs/msg/Twist",
            linear=rb.msg("geometry_msgs/msg/Vector3", x=float(v)),
            angular=rb.msg("geometry_msgs/msg/Vector3", z=float(w)),
        )
        odom = rb.msg(
            "nav_msgs/msg/Odometry",
            header=rb.header(t, rb.ODOM),
            child_frame_id=rb.BASE_LINK,
            pose=rb.msg("geometry_msgs/msg/PoseWithCovariance", pose=rb.pose_message(T_odom_base)),
            twist=rb.msg("geometry_msgs/msg/TwistWithCovariance", twist=twist),
        )
        self._send(rb.ODOM_TOPIC, "nav_msgs/msg/Odometry", odom)

    def _frame(self, sf: Any) -> None:
        t, f = self.t_ns, sf.frame
        self._odometry()
        for topic, msgtype, m in _images(f.rgb, depth_to_mm(f.depth), f.intrinsics, t):
            self._send(topic, msgtype, m)
        self.frames += 1

    # ---- run events
    def begin(self, index: int, spec: Any, sim: Any) -> None:
        """A new episode: its simulation, the static camera transforms (the scene's camera pitch)."""
        self.sim = sim
        T_base_optical = sim.robot.T_base_camera
        T_base_link = T_base_optical @ np.linalg.inv(rb.T_LINK_OPTICAL)
        t = self.t_ns
        self._send(
            rb.TF_STATIC_TOPIC,
            rb.TF_MESSAGE,
            rb.msg(
                rb.TF_MESSAGE,
                transforms=[
                    rb.transform_message(rb.BASE_LINK, rb.CAMERA_LINK, T_base_link, t),
                    rb.transform_message(rb.CAMERA_LINK, rb.OPTICAL_FRAME, rb.T_LINK_OPTICAL, t),
                ],
            ),
        )

    def perceived(self, index: int, sf: Any, per: Any) -> None:
        """The first frame, with the ground truth and what the pipeline made of it (markers)."""
        self.first_stamp_ns = self.t_ns
        self._frame(sf)
        self._send(rb.TRUTH_TOPIC, MARKER_ARRAY, truth_markers(sf.truth, self.t_ns))
        self._perception_markers(sf, per)

    def command(self, index: int, v: float, omega: float, dt: float, ok: bool) -> None:
        """One control step of the orbit: the command, then the clock and the odometry after it."""
        self._send(
            rb.CMD_VEL_TOPIC,
            "geometry_msgs/msg/Twist",
            rb.msg(
                "geometry_msgs/msg/Twist",
                linear=rb.msg("geometry_msgs/msg/Vector3", x=float(v)),
                angular=rb.msg("geometry_msgs/msg/Vector3", z=float(omega)),
            ),
        )
        self.t_ns += int(round(dt * 1e9))
        self._odometry()

    def view(self, index: int, sf: Any) -> None:
        self._frame(sf)

    def episode(self, index: int, sf: Any, per: Any, record: dict[str, Any]) -> None:
        """The decision (JSON on /pointcog/decision); the clock moves on to the next episode."""
        decision = {
            "episode": index,
            "frame_stamp_ns": self.first_stamp_ns,
            "scene": record["scene"],
            "decision": record["decision"],
            "checks": record["checks"],
            "truth_class": record["truth"]["target_class"],
        }
        self._send(rb.DECISION_TOPIC, "std_msgs/msg/String", rb.msg("std_msgs/msg/String", data=json.dumps(decision, sort_keys=True)))
        self.t_ns += int(EPISODE_GAP_S * 1e9)

    def close(self) -> None:
        for s in self.sinks:
            s.close()

    # ---- markers
    def _perception_markers(self, sf: Any, per: Any) -> None:
        t, T = self.t_ns, sf.frame.T_world_camera
        ms = [_clear_all(rb.ODOM, t)]
        if per.ray is not None and T is not None:
            r = per.ray.transformed(T)
            ms += _ray_marker("estimated_ray", {"origin": r.origin, "direction": r.direction}, rb.ODOM, t, _RED)
        chosen = per.target.index if per.target is not None and per.target.found else None
        if per.objects is not None and T is not None:
            for i, c in enumerate(per.objects.candidates):
                w = np.asarray(c.points, float) @ T[:3, :3].T + T[:3, 3]
                lo, hi = w.min(axis=0), w.max(axis=0)
                ms.append(_box_marker("candidates", i, lo, hi, rb.ODOM, t, _ORANGE if i == chosen else _CYAN, 0.7 if i == chosen else 0.35))
                if i == chosen:
                    ms.append(_text_marker("chosen", f"target {i}", np.r_[(lo[:2] + hi[:2]) / 2, hi[2] + 0.2], rb.ODOM, t))
        self._send(rb.PERCEPTION_TOPIC, MARKER_ARRAY, rb.msg(MARKER_ARRAY, markers=ms))


def ros_observer(
    bag: str | Path | None = None, live_port: int | None = None, log: Any = None, live_wait_s: float = 0.0, compress: bool = False
) -> RosStream | None:
    """The run observer for ``--bag DIR`` and/or ``--live`` (a Foxglove server on ``live_port``, waiting up to
    ``live_wait_s`` for a client to subscribe before the run starts); None for neither.
    A missing extra is a :class:`sim.loop.episode.RunError` naming the pip command."""
    from sim.loop.episode import RunError

    sinks: list[Sink] = []
    try:
        if bag is not None:
            sinks.append(BagSink(bag, compress))
        if live_port is not None:
            from sim.loop.live import LiveSink

            live = LiveSink(port=live_port)
            sinks.append(live)
            if log is not None:
                log(f"live view: open {live.url} in Foxglove (Open connection -> Foxglove WebSocket)")
            if live_wait_s > 0 and not live.wait_for_client(live_wait_s) and log is not None:
                log(f"live view: no client within {live_wait_s:.0f} s; running anyway")
    except rb.BagError as exc:
        for s in sinks:
            s.close()
        raise RunError(f"--bag: {exc}") from None
    except RunError:
        for s in sinks:
            s.close()
        raise
    return RosStream(sinks) if sinks else None


def export_dataset(dataset: str | Path, bag: str | Path, log: Any = None, compress: bool = False) -> dict[str, Any]:
    """``pointcog export-bag DATASET BAG``: a dataset folder's frames as a bag, frame k stamped k seconds: the
    images (the dataset's PNG pixels), camera infos, the truth markers and TF. The camera pitch differs between
    frames, so base_link -> camera_link goes on ``/tf`` here (only camera_link -> the optical frame is static)."""
    from pointcog.data import Dataset, DatasetError
    from sim.loop.episode import RunError
    from sim.world.robot import camera_offset

    try:
        ds = Dataset(dataset)
    except (DatasetError, OSError) as exc:
        raise RunError(f"export-bag: {exc}") from None
    try:
        sink = BagSink(bag, compress)
    except rb.BagError as exc:
        raise RunError(f"export-bag: {exc}") from None
    ts = rb.typestore()

    def send(topic: str, msgtype: str, m: Any, t: int) -> None:
        sink.write(topic, msgtype, bytes(ts.serialize_cdr(m, msgtype)), t)

    try:
        send(
            rb.TF_STATIC_TOPIC,
            rb.TF_MESSAGE,
            rb.msg(rb.TF_MESSAGE, transforms=[rb.transform_message(rb.CAMERA_LINK, rb.OPTICAL_FRAME, rb.T_LINK_OPTICAL, 0)]),
            0,
        )
        for k, sample in enumerate(ds):
            t = int(round(k * EXPORT_PERIOD_S * 1e9))
            f, truth = sample.frame, sample.truth
            pitch = float(((truth.scene or {}).get("robot") or {}).get("camera_pitch_deg", 0.0))
            T_base_optical = camera_offset(pitch)
            T_odom_optical = truth.T_world_camera if f.T_world_camera is None else f.T_world_camera
            T_odom_base = T_odom_optical @ np.linalg.inv(T_base_optical)
            T_map_odom = truth.T_world_camera @ np.linalg.inv(T_odom_optical)
            send(
                rb.TF_TOPIC,
                rb.TF_MESSAGE,
                rb.msg(
                    rb.TF_MESSAGE,
                    transforms=[
                        rb.transform_message(rb.MAP, rb.ODOM, T_map_odom, t),
                        rb.transform_message(rb.ODOM, rb.BASE_LINK, T_odom_base, t),
                        rb.transform_message(rb.BASE_LINK, rb.CAMERA_LINK, T_base_optical @ np.linalg.inv(rb.T_LINK_OPTICAL), t),
                    ],
                ),
                t,
            )
            for topic, msgtype, m in _images(f.rgb, depth_to_mm(f.depth), f.intrinsics, t):
                send(topic, msgtype, m, t)
            send(rb.TRUTH_TOPIC, MARKER_ARRAY, truth_markers(truth, t), t)
            if log is not None and (k + 1) % 100 == 0:
                log(f"  {k + 1}/{len(ds)} frames")
    finally:
        sink.close()
    return {"dataset": str(dataset), "bag": str(bag), "frames": len(ds)}


def frame_count_and_bytes(path: str | Path) -> tuple[int, int]:
    """(number of colour frames, bytes on disk) of a bag folder this module wrote."""
    p = Path(path)
    size = sum(f.stat().st_size for f in p.iterdir()) if p.is_dir() else p.stat().st_size
    with rb.open_bag(p) as r:
        n = sum(c.msgcount for c in r.connections if c.topic == rb.COLOR_TOPIC)
    return n, size


__all__ = [
    "BagSink",
    "RosStream",
    "ros_observer",
    "export_dataset",
    "truth_markers",
    "ray_points",
    "frame_count_and_bytes",
    "EPISODE_GAP_S",
]
