"""ROS 2 bags: the standard messages, and ``pointcog perceive --bag``, the pipeline on a recording.

Writing (:mod:`sim.data.bag`, the simulator's side) and reading share the message helpers here, all on
`rosbags <https://gitlab.com/ternaris/rosbags>`_' typestore of ROS 2 Humble's message definitions (extra
``ros``); nothing here imports ``sim``, so :func:`perceive_bag` runs unchanged on a real robot's recording.

Topics and frames the project writes (REP 105, the Turtlebot 2 / openni names):

* ``/camera/rgb/image_raw`` (``sensor_msgs/Image``, ``rgb8``), ``/camera/depth_registered/image_raw``
  (``16UC1``, millimetres, 0 = no reading, registered to colour), ``/camera/rgb/camera_info`` and
  ``/camera/depth_registered/camera_info`` (``sensor_msgs/CameraInfo``), all in ``camera_rgb_optical_frame``;
* ``/tf``: ``map -> odom -> base_link``; ``/tf_static``: ``base_link -> camera_link ->
  camera_rgb_optical_frame``.

Reading a bag (:func:`read_rgbd`): colour and depth messages are sorted by their header stamps (a
recording whose messages arrive out of order reads the same as a sorted one) and every colour image takes
the depth image nearest in time, within ``max_dt_s``; a colour image without one is skipped and counted.
Colour may be ``rgb8``, ``bgr8``, ``rgba8``, ``bgra8`` or ``mono8`` (converted to RGB); depth ``16UC1`` /
``mono16`` (millimetres) or ``32FC1`` (metres, NaN = no reading). Any other encoding, a missing topic,
a bag without ``CameraInfo`` or images of another size than the ``CameraInfo`` are a :class:`BagError`
naming the topic and the value. The camera pose comes from ``/tf`` (the latest transform at or before the
image's stamp, no interpolation) from ``fixed_frame`` (default ``odom``) to the image's frame; without a
path it is None and the floor comes from the data alone (RANSAC).
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from functools import cache, lru_cache
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from pointcog.errors import PointcogError
from pointcog.types import Intrinsics, RGBDFrame

if TYPE_CHECKING:
    from pointcog.memory import ObjectsMemory

INSTALL = "pip install 'pointcog[ros]'"

# ---- frames (REP 105) and topics
MAP, ODOM, BASE_LINK, CAMERA_LINK, OPTICAL_FRAME = "map", "odom", "base_link", "camera_link", "camera_rgb_optical_frame"
COLOR_TOPIC = "/camera/rgb/image_raw"
DEPTH_TOPIC = "/camera/depth_registered/image_raw"
INFO_TOPIC = "/camera/rgb/camera_info"
DEPTH_INFO_TOPIC = "/camera/depth_registered/camera_info"
TF_TOPIC, TF_STATIC_TOPIC = "/tf", "/tf_static"
ODOM_TOPIC, CMD_VEL_TOPIC = "/odom", "/cmd_vel"
TRUTH_TOPIC, PERCEPTION_TOPIC, DECISION_TOPIC = "/pointcog/truth", "/pointcog/perception", "/pointcog/decision"

IMAGE = "sensor_msgs/msg/Image"
CAMERA_INFO = "sensor_msgs/msg/CameraInfo"
TF_MESSAGE = "tf2_msgs/msg/TFMessage"
#: Every topic ``pointcog run --bag`` writes (and ``--live`` serves), with its message type.
TOPIC_TYPES = {
    COLOR_TOPIC: IMAGE,
    DEPTH_TOPIC: IMAGE,
    INFO_TOPIC: CAMERA_INFO,
    DEPTH_INFO_TOPIC: CAMERA_INFO,
    TF_TOPIC: TF_MESSAGE,
    TF_STATIC_TOPIC: TF_MESSAGE,
    ODOM_TOPIC: "nav_msgs/msg/Odometry",
    CMD_VEL_TOPIC: "geometry_msgs/msg/Twist",
    TRUTH_TOPIC: "visualization_msgs/msg/MarkerArray",
    PERCEPTION_TOPIC: "visualization_msgs/msg/MarkerArray",
    DECISION_TOPIC: "std_msgs/msg/String",
}
#: camera_link (x forward, y left, z up) -> the optical frame (x right, y down, z forward): REP 103's rotation.
T_LINK_OPTICAL = np.array([[0.0, 0.0, 1.0, 0.0], [-1.0, 0.0, 0.0, 0.0], [0.0, -1.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]])

COLOR_ENCODINGS = {"rgb8": (3, None), "bgr8": (3, [2, 1, 0]), "rgba8": (4, [0, 1, 2]), "bgra8": (4, [2, 1, 0]), "mono8": (1, None)}
DEPTH_ENCODINGS: dict[str, np.dtype] = {"16UC1": np.dtype("<u2"), "mono16": np.dtype("<u2"), "32FC1": np.dtype("<f4")}


class BagError(PointcogError, ValueError):
    """A bag that cannot be read as RGB-D frames; the message names the bag, topic, field and value."""


def _rosbags() -> Any:
    try:
        import rosbags.typesys  # noqa: F401
    except ImportError as exc:
        raise BagError(f"ROS 2 bags need rosbags, which is not installed: {INSTALL}") from exc
    import rosbags

    return rosbags


@lru_cache(maxsize=1)
def typestore() -> Any:
    """rosbags' typestore of ROS 2 Humble's standard message definitions."""
    _rosbags()
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_HUMBLE)


def msg(typename: str, **fields: Any) -> Any:
    """A message of the standard type ``typename``; fields not given take their zero values (shared, read-only)."""
    return typestore().types[typename](**{**_zeros(typename), **fields})


@cache
def _zeros(typename: str) -> dict[str, Any]:
    _, defs = typestore().fielddefs[typename]
    return {name: _zero(kind.name, spec) for name, (kind, spec) in defs}


def _zero(kind: str, spec: Any) -> Any:
    if kind == "NAME":
        return msg(spec)
    if kind == "BASE":
        base = spec[0]
        return "" if base == "string" else False if base == "bool" else 0.0 if base.startswith("float") else 0
    (ekind, espec), n = spec
    if ekind.name == "BASE" and espec[0] not in ("string", "bool"):
        a = np.zeros(n, dtype=np.dtype(_NUMPY.get(espec[0], espec[0])))
        a.flags.writeable = False
        return a
    return () if kind == "SEQUENCE" else tuple(_zero(ekind.name, espec) for _ in range(n))


_NUMPY = {"byte": "uint8", "char": "uint8", "octet": "uint8"}


# ---- building messages
def ros_time(t_ns: int) -> Any:
    return msg("builtin_interfaces/msg/Time", sec=int(t_ns // 1_000_000_000), nanosec=int(t_ns % 1_000_000_000))


def stamp_ns(stamp: Any) -> int:
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def header(t_ns: int, frame_id: str) -> Any:
    return msg("std_msgs/msg/Header", stamp=ros_time(t_ns), frame_id=frame_id)


def image_message(array: np.ndarray, encoding: str, t_ns: int, frame_id: str = OPTICAL_FRAME) -> Any:
    """``sensor_msgs/Image`` of an (H,W,3) uint8 ``rgb8`` image or an (H,W) uint16 ``16UC1`` one (little endian)."""
    a = np.ascontiguousarray(array)
    want = {"rgb8": (np.uint8, 3), "16UC1": (np.uint16, 2)}
    if encoding not in want or a.dtype != want[encoding][0] or a.ndim != want[encoding][1]:
        raise ValueError(f"image_message: {encoding} needs {want.get(encoding)}, got {a.dtype} {a.shape}")
    h, w = a.shape[:2]
    data = np.frombuffer(a.astype(a.dtype.newbyteorder("<"), copy=False).tobytes(), np.uint8)
    return msg(
        IMAGE, header=header(t_ns, frame_id), height=h, width=w, encoding=encoding, is_bigendian=0, step=int(a.strides[0]), data=data
    )


def camera_info_message(intr: Intrinsics, t_ns: int, frame_id: str = OPTICAL_FRAME) -> Any:
    """``sensor_msgs/CameraInfo``: plumb_bob with zero distortion (the simulated Kinect's are rectified)."""
    k = np.array([intr.fx, 0.0, intr.cx, 0.0, intr.fy, intr.cy, 0.0, 0.0, 1.0])
    p = np.array([intr.fx, 0.0, intr.cx, 0.0, 0.0, intr.fy, intr.cy, 0.0, 0.0, 0.0, 1.0, 0.0])
    return msg(
        CAMERA_INFO,
        header=header(t_ns, frame_id),
        height=intr.height,
        width=intr.width,
        distortion_model="plumb_bob",
        d=np.zeros(5),
        k=k,
        r=np.eye(3).ravel(),
        p=p,
    )


def quaternion(R: np.ndarray) -> np.ndarray:
    """(x, y, z, w) of a rotation matrix, w >= 0 (Shepperd's method: the largest of the four as the pivot)."""
    m = np.asarray(R, float)[:3, :3]
    tr = m[0, 0] + m[1, 1] + m[2, 2]
    k = int(np.argmax([tr, m[0, 0], m[1, 1], m[2, 2]]))
    if k == 0:
        s = 2.0 * math.sqrt(max(1.0 + tr, 1e-300))
        q = [(m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s, 0.25 * s]
    elif k == 1:
        s = 2.0 * math.sqrt(max(1.0 + m[0, 0] - m[1, 1] - m[2, 2], 1e-300))
        q = [0.25 * s, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s, (m[2, 1] - m[1, 2]) / s]
    elif k == 2:
        s = 2.0 * math.sqrt(max(1.0 + m[1, 1] - m[0, 0] - m[2, 2], 1e-300))
        q = [(m[0, 1] + m[1, 0]) / s, 0.25 * s, (m[1, 2] + m[2, 1]) / s, (m[0, 2] - m[2, 0]) / s]
    else:
        s = 2.0 * math.sqrt(max(1.0 + m[2, 2] - m[0, 0] - m[1, 1], 1e-300))
        q = [(m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, 0.25 * s, (m[1, 0] - m[0, 1]) / s]
    v = np.asarray(q) / np.linalg.norm(q)
    return -v if v[3] < 0 else v


def rotation(q: Any) -> np.ndarray:
    """3x3 rotation of a ``geometry_msgs/Quaternion`` (normalised first)."""
    x, y, z, w = np.array([q.x, q.y, q.z, q.w], float) / max(math.sqrt(q.x**2 + q.y**2 + q.z**2 + q.w**2), 1e-300)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def pose_message(T: np.ndarray) -> Any:
    q = quaternion(T)
    return msg(
        "geometry_msgs/msg/Pose",
        position=msg("geometry_msgs/msg/Point", x=float(T[0, 3]), y=float(T[1, 3]), z=float(T[2, 3])),
        orientation=msg("geometry_msgs/msg/Quaternion", x=float(q[0]), y=float(q[1]), z=float(q[2]), w=float(q[3])),
    )


def transform_message(parent: str, child: str, T: np.ndarray, t_ns: int) -> Any:
    """``geometry_msgs/TransformStamped``: the pose of ``child`` in ``parent`` (T = T_parent_child)."""
    q = quaternion(T)
    tf = msg(
        "geometry_msgs/msg/Transform",
        translation=msg("geometry_msgs/msg/Vector3", x=float(T[0, 3]), y=float(T[1, 3]), z=float(T[2, 3])),
        rotation=msg("geometry_msgs/msg/Quaternion", x=float(q[0]), y=float(q[1]), z=float(q[2]), w=float(q[3])),
    )
    return msg("geometry_msgs/msg/TransformStamped", header=header(t_ns, parent), child_frame_id=child, transform=tf)


def transform_matrix(ts: Any) -> np.ndarray:
    """4x4 T_parent_child of a ``geometry_msgs/TransformStamped``."""
    T = np.eye(4)
    T[:3, :3] = rotation(ts.transform.rotation)
    t = ts.transform.translation
    T[:3, 3] = (t.x, t.y, t.z)
    return T


# ---- decoding messages
def _rows(m: Any, topic: str, itemsize: int, channels: int) -> np.ndarray:
    """The image's bytes as (H, W*channels*itemsize) rows, the row padding (step) dropped."""
    h, w, step = int(m.height), int(m.width), int(m.step)
    row = w * channels * itemsize
    data = np.asarray(m.data, np.uint8)
    if h < 1 or w < 1 or step < row or len(data) < step * h:
        raise BagError(f"{topic}: image of {h}x{w}, step {step}, has {len(data)} bytes (need step >= {row} and step x height = {step * h})")
    return data[: step * h].reshape(h, step)[:, :row]


def decode_color(m: Any, topic: str = COLOR_TOPIC) -> np.ndarray:
    """(H,W,3) uint8 RGB of a colour ``sensor_msgs/Image`` (see the module docstring for the encodings)."""
    enc = str(m.encoding)
    if enc not in COLOR_ENCODINGS:
        raise BagError(f"{topic}: colour encoding {enc!r} is not supported (use one of {', '.join(COLOR_ENCODINGS)})")
    n, order = COLOR_ENCODINGS[enc]
    px = _rows(m, topic, 1, n).reshape(int(m.height), int(m.width), n)
    if n == 1:
        return np.repeat(px, 3, axis=2)
    return np.ascontiguousarray(px if order is None else px[:, :, order])


def decode_depth_raw(m: Any, topic: str = DEPTH_TOPIC) -> np.ndarray:
    """The depth image as stored: (H,W) uint16 millimetres (16UC1, mono16) or float32 metres (32FC1)."""
    enc = str(m.encoding)
    if enc not in DEPTH_ENCODINGS:
        raise BagError(f"{topic}: depth encoding {enc!r} is not supported (use 16UC1 millimetres or 32FC1 metres)")
    dt = DEPTH_ENCODINGS[enc]
    if int(m.is_bigendian):
        dt = dt.newbyteorder(">")
    rows = np.ascontiguousarray(_rows(m, topic, dt.itemsize, 1))
    return rows.view(dt).reshape(int(m.height), int(m.width)).astype(dt.newbyteorder("="))


def decode_depth(m: Any, topic: str = DEPTH_TOPIC) -> np.ndarray:
    """(H,W) float32 metres, 0 = no reading (NaN, inf and negative readings become 0)."""
    raw = decode_depth_raw(m, topic)
    if raw.dtype == np.uint16:
        return raw.astype(np.float32) / np.float32(1000.0)
    d = np.nan_to_num(raw.astype(np.float32), nan=0.0, posinf=0.0, neginf=0.0)
    return np.where(d > 0, d, np.float32(0.0)).astype(np.float32)


def intrinsics_of(info: Any, topic: str = INFO_TOPIC) -> Intrinsics:
    """Pinhole intrinsics of a ``sensor_msgs/CameraInfo`` (its K; the images are taken as rectified)."""
    k = np.asarray(info.k, float)
    try:
        return Intrinsics(fx=float(k[0]), fy=float(k[4]), cx=float(k[2]), cy=float(k[5]), width=int(info.width), height=int(info.height))
    except (ValueError, IndexError) as exc:
        raise BagError(f"{topic}: CameraInfo K={k.tolist()}, {info.width}x{info.height}: {exc}") from None


# ---- TF
@dataclass
class TfTree:
    """Transforms of ``/tf`` and ``/tf_static``; :meth:`lookup` composes them along the tree. Each edge keeps its
    history: a lookup takes the latest transform at or before the stamp (else the earliest), static ones too, so a
    ``/tf_static`` republished with another value (a run's next episode with another camera pitch) counts from then."""

    edges: dict[str, tuple[str, list[int], list[np.ndarray]]] = field(default_factory=dict)  # child -> parent, stamps, T
    _sorted: dict[str, tuple[np.ndarray, list[np.ndarray]]] = field(default_factory=dict, repr=False)

    def add(self, ts: Any, static: bool = False) -> None:
        parent, child = str(ts.header.frame_id).lstrip("/"), str(ts.child_frame_id).lstrip("/")
        _, stamps, mats = self.edges.setdefault(child, (parent, [], []))
        stamps.append(stamp_ns(ts.header.stamp))
        mats.append(transform_matrix(ts))
        self._sorted.pop(child, None)

    def _parent(self, child: str, t_ns: int) -> tuple[str, np.ndarray] | None:
        if child not in self.edges:
            return None
        parent, stamps, mats = self.edges[child]
        if child not in self._sorted:
            order = np.argsort(np.asarray(stamps, np.int64), kind="stable")
            self._sorted[child] = (np.asarray(stamps, np.int64)[order], [mats[int(i)] for i in order])
        s, ms = self._sorted[child]
        return parent, ms[max(int(np.searchsorted(s, t_ns, side="right")) - 1, 0)]

    def chain(self, frame: str, t_ns: int) -> list[tuple[str, np.ndarray]]:
        """[(parent, T_parent_child), ...] from ``frame`` up to the root of its tree."""
        out, seen = [], {frame}
        while (p := self._parent(frame, t_ns)) is not None and p[0] not in seen:
            out.append(p)
            frame = p[0]
            seen.add(frame)
        return out

    def _ancestors(self, frame: str, t_ns: int) -> tuple[list[str], dict[str, np.ndarray]]:
        """The frame and its ancestors, nearest first, with T_ancestor_frame for each."""
        order, poses, T = [frame], {frame: np.eye(4)}, np.eye(4)
        for parent, Tpc in self.chain(frame, t_ns):
            T = Tpc @ T
            order.append(parent)
            poses[parent] = T
        return order, poses

    def lookup(self, target: str, source: str, t_ns: int) -> np.ndarray | None:
        """T_target_source at ``t_ns`` (the pose of ``source`` in ``target``), or None when they are not connected."""
        order, from_source = self._ancestors(source, t_ns)
        _, from_target = self._ancestors(target, t_ns)
        common = next((a for a in order if a in from_target), None)
        if common is None:
            return None
        return np.linalg.inv(from_target[common]) @ from_source[common]


# ---- reading a bag
@dataclass(frozen=True)
class BagTopics:
    """Which topics hold the colour, depth and camera info; None picks them from the bag (module docstring)."""

    color: str | None = None
    depth: str | None = None
    info: str | None = None


@dataclass(frozen=True)
class BagFrame:
    """One colour image with its nearest depth image: the frame, both stamps, the source frame name."""

    index: int  # in colour-stamp order, from 0
    frame: RGBDFrame
    color_stamp_ns: int
    depth_stamp_ns: int
    frame_id: str


@dataclass(frozen=True)
class BagContents:
    """What :func:`scan_bag` found: the topics used, per-topic types and counts, the pairs, the skipped."""

    path: str
    topics: dict[str, dict[str, Any]]
    color: str
    depth: str
    info: str
    pairs: tuple[tuple[int, int], ...]  # (colour seq, depth seq), seq = position in the topic's log order
    color_stamps: tuple[int, ...]  # header stamps by seq
    depth_stamps: tuple[int, ...]
    unmatched: tuple[int, ...]  # colour seqs without a depth image within max_dt
    out_of_order: dict[str, int]  # messages whose stamp is older than the one logged before them
    intrinsics: Intrinsics
    frame_id: str
    tf: TfTree


def open_bag(path: str | Path) -> Any:
    """rosbags' AnyReader on a bag (a rosbag2 folder, .mcap or .db3), with the standard typestore; use with ``with``."""
    _rosbags()
    path = Path(path)
    from rosbags.highlevel import AnyReader

    if not path.exists():
        raise BagError(f"{path}: no such bag (a rosbag2 folder with metadata.yaml, or a .mcap / .db3 file)")
    try:
        return AnyReader([path], default_typestore=typestore())
    except Exception as exc:  # rosbags raises its own error classes for unreadable bags
        raise BagError(f"{path}: not a readable ROS bag: {exc}") from None


def _pick(kind: str, given: str | None, images: dict[str, str], default: str, path: Path, compressed_topics: tuple[str, ...] = ()) -> str:
    if given is not None:
        if given not in images:
            raise BagError(
                f"{path}: --{kind}-topic {given} is not a topic of this bag (image topics: {', '.join(sorted(images)) or 'none'})"
            )
        return given
    if default in images:
        return default
    want = [t for t in images if ("depth" in t.lower()) == (kind == "depth")]
    if len(want) == 1:
        return want[0]
    compressed = (
        f"; perceive reads raw sensor_msgs/Image, not the compressed topics {', '.join(sorted(compressed_topics))}"
        if compressed_topics
        else ""
    )
    raise BagError(
        f"{path}: cannot tell the {kind} topic ({'several' if want else 'no'} candidates among the image "
        f"topics {', '.join(sorted(images)) or 'none'}); give --{kind}-topic{compressed}"
    )


def _stamp_of(m: Any, log_ns: int) -> int:
    s = stamp_ns(m.header.stamp)
    return s if s > 0 else int(log_ns)


def scan_bag(path: str | Path, topics: BagTopics = BagTopics(), max_dt_s: float = 0.02) -> BagContents:
    """First pass over the bag: topics, stamps, TF and camera info; colour/depth pairs by stamp."""
    path = Path(path)
    with open_bag(path) as r:
        info_by_topic: dict[str, dict[str, Any]] = {}
        for c in r.connections:
            e = info_by_topic.setdefault(c.topic, {"type": c.msgtype, "count": 0})
            e["count"] += c.msgcount
        images = {t: e["type"] for t, e in info_by_topic.items() if e["type"] == IMAGE}
        infos = [t for t, e in info_by_topic.items() if e["type"] == CAMERA_INFO]
        for t, e in info_by_topic.items():
            if e["type"].endswith("/CompressedImage") and t in (topics.color, topics.depth):
                raise BagError(f"{path}: {t} is {e['type']}; perceive reads raw sensor_msgs/Image topics")
        compressed = tuple(t for t, e in info_by_topic.items() if e["type"].endswith("/CompressedImage"))
        color = _pick("color", topics.color, images, COLOR_TOPIC, path, compressed)
        depth = _pick("depth", topics.depth, images, DEPTH_TOPIC, path, compressed)
        if color == depth:
            raise BagError(f"{path}: colour and depth are the same topic ({color})")
        info = topics.info
        if info is None:
            near = [t for t in infos if t.rsplit("/", 1)[0] == color.rsplit("/", 1)[0]]
            info = INFO_TOPIC if INFO_TOPIC in infos else (near[0] if near else (infos[0] if len(infos) == 1 else None))
        if info is None or info not in infos:
            raise BagError(
                f"{path}: no sensor_msgs/CameraInfo {'on ' + info if info else 'topic'} (camera info "
                f"topics: {', '.join(infos) or 'none'}); the intrinsics are needed to perceive, give --info-topic"
            )
        stamps: dict[str, list[int]] = {color: [], depth: []}
        frame_ids: set[str] = set()
        shapes: dict[str, tuple[int, int, str]] = {}
        disorder = {color: 0, depth: 0}
        tf, cam_info = TfTree(), None
        want = [
            c
            for c in r.connections
            if c.topic in (color, depth, info, TF_TOPIC, TF_STATIC_TOPIC) and c.msgtype in (IMAGE, CAMERA_INFO, TF_MESSAGE)
        ]
        for conn, log_ns, raw in r.messages(connections=want):
            m = r.deserialize(raw, conn.msgtype)
            if conn.topic in stamps:
                s = _stamp_of(m, log_ns)
                if stamps[conn.topic] and s < stamps[conn.topic][-1]:
                    disorder[conn.topic] += 1
                stamps[conn.topic].append(s)
                shapes.setdefault(conn.topic, (int(m.height), int(m.width), str(m.encoding)))
                if conn.topic == color:
                    frame_ids.add(str(m.header.frame_id).lstrip("/"))
            elif conn.topic == info and cam_info is None:
                cam_info = m
            elif conn.msgtype == TF_MESSAGE:
                for ts in m.transforms:
                    tf.add(ts, static=conn.topic == TF_STATIC_TOPIC)
    for t in (color, depth):
        if not stamps[t]:
            raise BagError(f"{path}: {t} has no messages")
    if cam_info is None:
        raise BagError(f"{path}: {info} has no messages (the intrinsics are needed to perceive)")
    intr = intrinsics_of(cam_info, info)
    for t in (color, depth):
        h, w, enc = shapes[t]
        if (h, w) != (intr.height, intr.width):
            raise BagError(
                f"{path}: {t} images are {w}x{h} ({enc}) but {info} says {intr.width}x{intr.height}; depth must be registered to colour"
            )
    pairs, unmatched = _pair(stamps[color], stamps[depth], max_dt_s)
    frame_id = sorted(frame_ids)[0] if frame_ids else OPTICAL_FRAME
    return BagContents(
        str(path),
        info_by_topic,
        color,
        depth,
        info,
        pairs,
        tuple(stamps[color]),
        tuple(stamps[depth]),
        unmatched,
        disorder,
        intr,
        frame_id,
        tf,
    )


def _pair(color: list[int], depth: list[int], max_dt_s: float) -> tuple[tuple[tuple[int, int], ...], tuple[int, ...]]:
    """Each colour seq (in stamp order) with the depth seq nearest in stamp, when within max_dt_s."""
    c, d = np.asarray(color, np.int64), np.asarray(depth, np.int64)
    d_order = np.argsort(d, kind="stable")
    ds = d[d_order]
    c_order = np.argsort(c, kind="stable")
    i = np.clip(np.searchsorted(ds, c[c_order]), 1, len(ds) - 1) if len(ds) > 1 else np.zeros(len(c), int)
    lo, hi = ds[np.maximum(i - 1, 0)], ds[i]
    pick = np.where(np.abs(c[c_order] - lo) <= np.abs(hi - c[c_order]), np.maximum(i - 1, 0), i)
    gap = np.abs(ds[pick] - c[c_order])
    ok = gap <= int(round(max_dt_s * 1e9))
    pairs = tuple((int(cs), int(d_order[p])) for cs, p, k in zip(c_order, pick, ok) if k)
    return pairs, tuple(int(cs) for cs, k in zip(c_order, ok) if not k)


def read_rgbd(contents: BagContents, fixed_frame: str = ODOM, limit: int | None = None) -> Iterator[BagFrame]:
    """Second pass: the paired frames as :class:`BagFrame`, in colour-stamp order; the camera pose from TF."""
    pairs = contents.pairs[:limit] if limit else contents.pairs
    want_c = {c: k for k, (c, _) in enumerate(pairs)}
    want_d: dict[int, list[int]] = {}
    for k, (_, d) in enumerate(pairs):
        want_d.setdefault(d, []).append(k)
    got_c: dict[int, np.ndarray] = {}
    got_d: dict[int, np.ndarray] = {}
    seq = {contents.color: 0, contents.depth: 0}
    ready: dict[int, BagFrame] = {}
    nxt = 0
    path = Path(contents.path)
    with open_bag(path) as r:
        conns = [c for c in r.connections if c.topic in seq and c.msgtype == IMAGE]
        for conn, _, raw in r.messages(connections=conns):
            s = seq[conn.topic]
            seq[conn.topic] += 1
            if conn.topic == contents.color and s in want_c:
                got_c[want_c[s]] = decode_color(r.deserialize(raw, IMAGE), contents.color)
                ks = [want_c[s]]
            elif conn.topic == contents.depth and s in want_d:
                dep = decode_depth(r.deserialize(raw, IMAGE), contents.depth)
                for k in want_d[s]:
                    got_d[k] = dep
                ks = want_d[s]
            else:
                continue
            for k in ks:
                if k in got_c and k in got_d:
                    ready[k] = _bag_frame(contents, k, pairs[k], got_c.pop(k), got_d.pop(k), fixed_frame)
            while nxt in ready:
                yield ready.pop(nxt)
                nxt += 1


def _bag_frame(contents: BagContents, k: int, pair: tuple[int, int], rgb: np.ndarray, depth: np.ndarray, fixed_frame: str) -> BagFrame:
    cs, ds = contents.color_stamps[pair[0]], contents.depth_stamps[pair[1]]
    T = contents.tf.lookup(fixed_frame, contents.frame_id, cs)
    frame = RGBDFrame(rgb=rgb, depth=depth, intrinsics=contents.intrinsics, T_world_camera=T, stamp=cs / 1e9)
    return BagFrame(k, frame, cs, ds, contents.frame_id)


# ---- perceive
@dataclass(frozen=True)
class PerceiveConfig:
    """``pointcog perceive --bag``: topics, the TF frame the camera pose is taken in, the colour/depth pairing
    tolerance, at most ``limit`` frames (0: all), gesture classification, and a memory to recognise with."""

    topics: BagTopics = BagTopics()
    fixed_frame: str = ODOM
    max_dt_s: float = 0.02
    limit: int = 0
    gesture: bool = True
    memory: str | None = None
    descriptor: str = "dsa+d2"

    def __post_init__(self) -> None:
        if not (math.isfinite(self.max_dt_s) and self.max_dt_s >= 0):
            raise BagError(f"--max-dt must be a number of seconds >= 0, got {self.max_dt_s}")
        if self.limit < 0:
            raise BagError(f"--limit must be >= 0, got {self.limit}")


class BagPerceiver:
    """The run's perception on bag frames: detector boxes, the pipeline, the gesture, the decision."""

    def __init__(self, config: PerceiveConfig = PerceiveConfig()) -> None:
        from pointcog.detect import Detector
        from pointcog.pipeline import Pipeline

        self.config = config
        self.pipeline = Pipeline(detector=Detector.load(threads=1))
        self.gesture = None
        if config.gesture:
            from pointcog.gesture import GestureClassifier

            self.gesture = GestureClassifier.load(threads=1)
        self.memory = None
        if config.memory is not None:
            from pointcog.descriptor import DescriptorConfig
            from pointcog.memory import MemoryFileError, ObjectsMemory

            self.descriptor_config = DescriptorConfig(method=config.descriptor)
            try:
                self.memory = ObjectsMemory.load(config.memory, descriptor_length=self.descriptor_config.length)
            except MemoryFileError as exc:
                raise BagError(f"--memory: {exc}") from None

    def frame_record(self, bf: BagFrame) -> tuple[dict[str, Any], dict[str, float]]:
        """One frame's JSON record (stages and decision, as ``pointcog run`` writes them) and its timings."""
        from pointcog.records import jsonable, perception_record

        frame = bf.frame
        per = self.pipeline.perceive(frame)
        timings = {k: float(v) for k, v in per.timings_ms.items()}
        stages = perception_record(per, frame.T_world_camera)
        pointing = True
        if self.gesture is not None:
            g = self.gesture.run(frame, per.hand_box)
            timings["gesture"] = g.ms
            stages["gesture"] = {"found": g.found, "reason": g.reason, "p_pointing": jsonable(g.p_pointing), "is_pointing": g.is_pointing}
            pointing = g.is_pointing if g.found else per.hand_box is not None
        cand = per.target_object
        answer, name = ("not-pointing" if not pointing else "no-target" if cand is None else "target"), None
        if answer == "target" and self.memory is not None:
            answer, name = self._recognise(self.memory, per, frame, stages, timings)
        target_index = None if cand is None or not pointing or per.target is None else per.target.index
        decision = {"pointing": pointing, "target_index": target_index, "answer": answer, "class": name}
        record = {
            "index": bf.index,
            "stamp_ns": bf.color_stamp_ns,
            "depth_stamp_ns": bf.depth_stamp_ns,
            "sync_dt_ms": round((bf.depth_stamp_ns - bf.color_stamp_ns) / 1e6, 3),
            "frame_id": bf.frame_id,
            "pose_from_tf": frame.T_world_camera is not None,
            "stages": stages,
            "decision": decision,
        }
        return record, timings

    def _recognise(
        self, memory: ObjectsMemory, per: Any, frame: RGBDFrame, stages: dict[str, Any], timings: dict[str, float]
    ) -> tuple[str, str | None]:
        from pointcog import descriptor as descriptor_stage
        from pointcog.objects import object_cloud

        pts = object_cloud(per.objects.candidates, per.target.index, frame.T_world_camera).astype(np.float32)
        d = descriptor_stage.run(pts, self.descriptor_config, up=np.array([0.0, 0.0, 1.0]))
        timings["descriptor"] = d.ms
        if not d.found or d.vector is None or not memory.n_classes:
            return "new", None
        rec = memory.recognize(d.vector)
        timings["recognize"] = rec.ms
        stages["recognition"] = {"found": rec.found, "reason": rec.reason, "class_id": rec.class_id, "name": rec.name}
        return ("recognised", rec.name) if rec.found else ("new", None)


def perceive_bag(
    path: str | Path, out: str | Path, config: PerceiveConfig = PerceiveConfig(), log: Callable[[str], None] | None = None
) -> dict[str, Any]:
    """``pointcog perceive --bag``: every paired frame's record in ``out/frames/NNNNNN.json``,
    ``out/summary.json`` (topics, pairing, answers, median timings) and ``out/report.md``; returns the summary."""
    log = log or (lambda m: None)
    contents = scan_bag(path, config.topics, config.max_dt_s)
    out = Path(out)
    frames_dir = out / "frames"
    frames_dir.mkdir(parents=True, exist_ok=True)
    for f in frames_dir.glob("[0-9]*.json"):
        f.unlink()
    log(
        f"{path}: {len(contents.pairs)} colour/depth pairs ({contents.color} + {contents.depth}), "
        f"{len(contents.unmatched)} colour images without depth within {config.max_dt_s * 1e3:.0f} ms"
    )
    perceiver = BagPerceiver(config)
    rows: list[dict[str, Any]] = []
    timings: dict[str, list[float]] = {}
    t0 = time.perf_counter()
    for bf in read_rgbd(contents, config.fixed_frame, config.limit or None):
        rec, ms = perceiver.frame_record(bf)
        (frames_dir / f"{bf.index:06d}.json").write_text(json.dumps(rec, indent=1, sort_keys=True) + "\n")
        for k, v in ms.items():
            timings.setdefault(k, []).append(v)
        rows.append({"index": bf.index, "stamp_ns": bf.color_stamp_ns, **rec["decision"]})
    summary = _summary(contents, config, rows, timings, time.perf_counter() - t0)
    (out / "summary.json").write_text(json.dumps(summary, indent=1, sort_keys=True) + "\n")
    (out / "report.md").write_text(_report(summary))
    return summary


def _summary(
    c: BagContents, config: PerceiveConfig, rows: list[dict[str, Any]], timings: dict[str, list[float]], seconds: float
) -> dict[str, Any]:
    answers: dict[str, int] = {}
    for r in rows:
        answers[r["answer"]] = answers.get(r["answer"], 0) + 1
    return {
        "bag": c.path,
        "topics": c.topics,
        "color_topic": c.color,
        "depth_topic": c.depth,
        "info_topic": c.info,
        "frame_id": c.frame_id,
        "fixed_frame": config.fixed_frame,
        "intrinsics": c.intrinsics.to_dict(),
        "pairs": len(c.pairs),
        "frames": len(rows),
        "unmatched_color": len(c.unmatched),
        "max_dt_s": config.max_dt_s,
        "out_of_order": c.out_of_order,
        "answers": answers,
        "decisions": rows,
        "timings": {"median_ms": {k: round(float(np.median(v)), 3) for k, v in sorted(timings.items())}, "total_s": round(seconds, 3)},
    }


def _report(s: dict[str, Any]) -> str:
    lines = [
        f"# pointcog perceive: {s['bag']}",
        "",
        f"{s['frames']} frames ({s['color_topic']} + {s['depth_topic']}, {s['info_topic']}); "
        f"{s['unmatched_color']} colour images without depth within {s['max_dt_s'] * 1e3:.0f} ms; "
        f"camera pose from TF in `{s['fixed_frame']}`; {s['timings']['total_s']:.1f} s",
        "",
        "| frame | stamp (s) | pointing | target | answer | class |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for r in s["decisions"]:
        lines.append(
            f"| {r['index']} | {r['stamp_ns'] / 1e9:.3f} | {r['pointing']} | {r['target_index']} | {r['answer']} | {r['class'] or ''} |"
        )
    return "\n".join(lines) + "\n"
