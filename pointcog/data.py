"""Reading pointcog datasets: frames with their ground truth, filtered and split.

A dataset folder (written by ``pointcog dataset``) holds, per frame ``NNNNNN``:
``rgb/NNNNNN.png`` (8-bit RGB), ``depth/NNNNNN.png`` (16-bit millimetres, 0 = no
reading), ``mask/NNNNNN.png`` (16-bit instance ids) and ``truth/NNNNNN.json``;
at the root ``dataset.json`` (schema, seeds, sensor, classes, counts and a frame
index), ``annotations.coco.json`` (COCO instances: boxes and RLE masks) and ``manifest.sha256``.

This module owns the file-format constants so that the writer (``sim.data.dataset``)
imports them from here; it never imports ``sim``: a user with real Kinect data
in the same layout can read it with this module alone.

Every file is read within bounds (:func:`pointcog.files.read_limited`): regular files only (a
FIFO or a link to ``/dev/zero`` is a DatasetError, not a hang) and at most :func:`size_limit`
bytes for its kind; a PNG's declared size is checked before it is decoded.
"""

from __future__ import annotations

import hashlib
import json
import struct
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any, overload

import cv2
import numpy as np

from pointcog.errors import PointcogError
from pointcog.files import MiB, check_regular, read_limited
from pointcog.types import BANDS, INSTANCE_IDS, GroundTruth, Intrinsics, RGBDFrame

#: Version of the on-disk layout; readers refuse other versions.
SCHEMA_VERSION = 1
FORMAT_NAME = "pointcog-dataset"
DATASET_FILE = "dataset.json"
COCO_FILE = "annotations.coco.json"
MANIFEST_FILE = "manifest.sha256"
SHARD_DIR = "shards"
#: Folder and file extension of each per-frame file.
FRAME_FILES: dict[str, str] = {"rgb": ".png", "depth": ".png", "mask": ".png", "truth": ".json"}
#: The first COCO categories (id, name): the person's parts. The floor-object classes, ``distractor`` and
#: ``other_object`` follow them; a dataset lists all of its categories in annotations.coco.json and in
#: dataset.json's ``classes.coco``.
COCO_CATEGORIES: tuple[tuple[int, str], ...] = ((1, "hand"), (2, "human"), (3, "other_hand"))
#: Instance ids each person part's COCO mask is made of (the human is the body with both hands, as COCO's person).
PART_IDS: dict[str, tuple[int, ...]] = {
    "hand": (INSTANCE_IDS["hand"],),
    "human": (INSTANCE_IDS["human"], INSTANCE_IDS["hand"], INSTANCE_IDS["other_hand"]),
    "other_hand": (INSTANCE_IDS["other_hand"],),
}
#: Class-name prefix of distractors (clutter, never a target), all under one COCO category.
DISTRACTOR_PREFIX = "distractor_"
DISTRACTOR_CATEGORY = "distractor"
OTHER_CATEGORY = "other_object"  # an object of no known class (a scene file's pybullet: object)
#: Scene-level split fractions (train, val, test).
SPLITS: tuple[tuple[str, float], ...] = (("train", 0.70), ("val", 0.15), ("test", 0.15))
DEPTH_SCALE = 1000.0  # depth PNG units per metre
#: Size limits (bytes) by file name, then by suffix: a frame PNG at the largest sensor (1920x1440,
#: 16-bit) is under 17 MB; the index files grow with the frames (a few hundred bytes each).
SIZE_LIMITS_BY_NAME: dict[str, int] = {DATASET_FILE: 1024 * MiB, COCO_FILE: 2048 * MiB, MANIFEST_FILE: 512 * MiB}
SIZE_LIMITS_BY_SUFFIX: dict[str, int] = {".png": 64 * MiB, ".json": 64 * MiB}
OTHER_FILE_LIMIT = 64 * MiB
MAX_PNG_PIXELS = 1920 * 1440  # the largest sensor a scene may have


class DatasetError(PointcogError, ValueError):
    """A dataset file is missing, corrupt or of the wrong schema; names the file and the problem."""

    def __init__(self, file: str | Path, problem: str) -> None:
        self.file = str(file)
        self.problem = problem
        super().__init__(f"{self.file}: {problem}")


def frame_name(index: int) -> str:
    return f"{index:06d}"


def frame_path(kind: str, index: int) -> str:
    """Path of one frame file relative to the dataset root, e.g. ``rgb/000012.png``."""
    return f"{kind}/{frame_name(index)}{FRAME_FILES[kind]}"


def split_of(seed: int, scene_index: int) -> str:
    """Split of a scene: a hash of (dataset seed, scene index), so all views of a scene share it."""
    digest = hashlib.sha256(f"pointcog-split:{int(seed)}:{int(scene_index)}".encode()).digest()
    u = int.from_bytes(digest[:8], "big") / 2.0**64
    acc = 0.0
    for name, fraction in SPLITS:
        acc += fraction
        if u < acc:
            return name
    return SPLITS[-1][0]


def size_limit(path: str | Path) -> int:
    """The most bytes a dataset file of this name may have."""
    p = Path(path)
    return SIZE_LIMITS_BY_NAME.get(p.name, SIZE_LIMITS_BY_SUFFIX.get(p.suffix, OTHER_FILE_LIMIT))


def sha256_file(path: str | Path) -> str:
    """SHA-256 of a regular file (OSError for a FIFO or a device: it would never end)."""
    check_regular(path)
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def read_manifest(path: str | Path) -> dict[str, str]:
    """``sha256sum``-style lines (``HASH  relative/path``) -> {path: hash}."""
    entries: dict[str, str] = {}
    try:
        text = read_limited(path, size_limit(path)).decode("utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise DatasetError(path, f"cannot read manifest: {_reason(exc)}") from exc
    for n, line in enumerate(text.splitlines(), 1):
        if not line.strip():
            continue
        digest, sep, name = line.partition("  ")
        if not sep or len(digest) != 64 or not name:
            raise DatasetError(path, f"line {n} is not 'SHA256  path'")
        entries[name] = digest
    return entries


def _reason(exc: Exception) -> str:
    return exc.strerror if isinstance(exc, OSError) and exc.strerror else str(exc)


def read_json(path: str | Path) -> Any:
    try:
        text = read_limited(path, size_limit(path)).decode("utf-8")
    except FileNotFoundError as exc:
        raise DatasetError(path, "missing file") from exc
    except (OSError, UnicodeDecodeError) as exc:
        raise DatasetError(path, f"cannot read: {_reason(exc)}") from exc
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise DatasetError(path, f"not valid JSON (truncated or corrupt): {exc}") from exc
    except RecursionError as exc:
        raise DatasetError(path, "not valid JSON for a dataset: nested too deeply") from exc


def _png_size(data: np.ndarray) -> tuple[int, int] | None:
    """(width, height) a PNG's IHDR declares, or None when the bytes do not start like a PNG."""
    head = data[:24].tobytes()
    if len(head) < 24 or head[:8] != b"\x89PNG\r\n\x1a\n" or head[12:16] != b"IHDR":
        return None
    return struct.unpack(">II", head[16:24])


def read_png(path: str | Path, channels: int, dtype: type, shape: tuple[int, int] | None = None) -> np.ndarray:
    """A PNG as stored (RGB order for 3 channels), checked for channels, dtype and (H, W)."""
    path = Path(path)
    try:
        data = np.frombuffer(read_limited(path, size_limit(path)), dtype=np.uint8)
    except FileNotFoundError as exc:
        raise DatasetError(path, "missing file") from exc
    except OSError as exc:
        raise DatasetError(path, f"cannot read: {_reason(exc)}") from exc
    declared = _png_size(data)
    if declared is not None:  # refuse a decompression bomb before decoding it
        w, h = declared
        if shape is not None and (h, w) != tuple(shape):
            raise DatasetError(path, f"expected {shape[1]}x{shape[0]} pixels, got {w}x{h}")
        if w * h > MAX_PNG_PIXELS:
            raise DatasetError(path, f"declares {w}x{h} pixels, more than the largest sensor's {MAX_PNG_PIXELS}")
    try:
        image = cv2.imdecode(data, cv2.IMREAD_UNCHANGED) if data.size else None
    except cv2.error:
        image = None
    if image is None:
        raise DatasetError(path, "not a readable PNG (corrupt or truncated)")
    got_channels = 1 if image.ndim == 2 else image.shape[2]
    if got_channels != channels or image.dtype != np.dtype(dtype):
        raise DatasetError(path, f"expected {channels} channel(s) of {np.dtype(dtype).name}, got {got_channels} of {image.dtype.name}")
    if shape is not None and image.shape[:2] != tuple(shape):
        raise DatasetError(path, f"expected {shape[1]}x{shape[0]} pixels, got {image.shape[1]}x{image.shape[0]}")
    if channels == 3:
        image = cv2.cvtColor(image, cv2.COLOR_BGR2RGB)
    return image


def check_header(meta: Any, path: str | Path) -> None:
    """Raise DatasetError unless ``meta`` is a dataset.json of this schema version."""
    if not isinstance(meta, dict) or meta.get("format") != FORMAT_NAME:
        raise DatasetError(path, f"not a {FORMAT_NAME} description (field 'format')")
    if meta.get("schema_version") != SCHEMA_VERSION:
        raise DatasetError(path, f"schema_version {meta.get('schema_version')!r} is not supported (this reader reads {SCHEMA_VERSION})")
    for key in ("frames", "intrinsics", "seed"):
        if key not in meta:
            raise DatasetError(path, f"missing field {key!r}")
    ins = meta["intrinsics"]
    try:
        Intrinsics.from_dict(ins)
        size_ok = all(isinstance(ins[k], int) and not isinstance(ins[k], bool) and 1 <= ins[k] <= 1 << 16 for k in ("width", "height"))
    except (KeyError, TypeError, ValueError, OverflowError) as exc:
        raise DatasetError(
            path, f"field 'intrinsics' must hold fx, fy, cx, cy, width, height (got {str(ins)[:120]}): {type(exc).__name__}: {exc}"
        ) from exc
    if not size_ok:
        raise DatasetError(path, f"intrinsics width and height must be whole numbers of pixels, got {str(ins)[:120]}")
    frames = meta["frames"]
    if not isinstance(frames, list) or not all(isinstance(f, dict) and "index" in f for f in frames):
        raise DatasetError(path, f"field 'frames' must be a list of frame rows with an 'index', got {type(frames).__name__}")
    for f in frames:
        if isinstance(f["index"], bool) or not isinstance(f["index"], int) or not 0 <= f["index"] < 10**9:
            raise DatasetError(path, f"frame index {str(f['index'])[:40]} must be an integer in [0, 10**9)")


def coco_category(class_name: str, object_classes: Any) -> str:
    """The COCO category of an object's class: the class itself where it is one of ``object_classes``,
    else ``distractor`` for a distractor and ``other_object`` for anything else."""
    if class_name in object_classes:
        return class_name
    return DISTRACTOR_CATEGORY if class_name.startswith(DISTRACTOR_PREFIX) else OTHER_CATEGORY


@dataclass(frozen=True)
class Instance:
    """One instance a frame may show: its COCO category, the mask ids it is made of, its id and class."""

    category: str
    instance_ids: tuple[int, ...]
    object_id: str
    class_name: str
    is_target: bool


def frame_instances(objects: Any, target_id: str | None, object_classes: Any, bystanders: Any = ()) -> list[Instance]:
    """The person's parts, then each bystander's (``(index, (body, hand, other hand) ids)`` each: a ``human``
    and two ``other_hand``s, as only the person's gesture is for the robot), then ``objects`` (``(id, class,
    instance id)`` each) in order: every instance a frame can have, visible or not (COCO annotations and
    :mod:`pointcog.torch_data` keep the visible ones)."""
    out = [Instance(name, ids, name, name, False) for name, ids in PART_IDS.items()]
    for k, (body, hand, other) in bystanders:
        who = f"bystander{int(k)}"
        out.append(Instance("human", (int(body), int(hand), int(other)), who, "human", False))
        out.append(Instance("other_hand", (int(hand),), f"{who}/hand", "other_hand", False))
        out.append(Instance("other_hand", (int(other),), f"{who}/other_hand", "other_hand", False))
    out += [Instance(coco_category(cls, object_classes), (int(iid),), oid, cls, oid == target_id) for oid, cls, iid in objects]
    return out


@dataclass(frozen=True)
class FrameInfo:
    """One row of the frame index in dataset.json: enough to filter without opening files."""

    index: int
    scene_index: int
    view: int
    band: str | None
    requested_band: str | None
    gesture: str
    is_pointing: bool
    split: str

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> FrameInfo:
        return cls(
            int(d["index"]),
            int(d["scene_index"]),
            int(d["view"]),
            d["band"],
            d.get("requested_band"),
            d["gesture"],
            bool(d["is_pointing"]),
            d["split"],
        )


@dataclass(frozen=True)
class Sample:
    """One frame of a dataset: what the robot saw, the truth, the instance mask."""

    index: int
    info: FrameInfo
    frame: RGBDFrame
    truth: GroundTruth
    mask: np.ndarray  # (H,W) uint16 instance ids


class Dataset:
    """A dataset folder, optionally filtered: ``len()``, indexing, slicing and iteration give Samples.

    Filters: ``band`` and ``gesture`` (a name or a collection of names), ``is_pointing``
    and ``split`` ("train", "val", "test"; scene-level, see :func:`split_of`). A name no
    frame of this kind can have is a ValueError listing the valid ones (bands: :data:`BANDS`;
    gestures: dataset.json's ``classes.gestures``, else those of the frames). ``data[a:b]``
    and :meth:`filter` give views of the same folder with fewer frames.
    """

    def __init__(
        self,
        root: str | Path,
        *,
        band: str | tuple[str, ...] | None = None,
        gesture: str | tuple[str, ...] | None = None,
        is_pointing: bool | None = None,
        split: str | tuple[str, ...] | None = None,
    ) -> None:
        self.root = Path(root)
        path = self.root / DATASET_FILE
        self.meta = read_json(path)
        check_header(self.meta, path)
        self.intrinsics = Intrinsics.from_dict(self.meta["intrinsics"])
        try:
            frames = tuple(FrameInfo.from_dict(f) for f in self.meta["frames"])
        except (KeyError, TypeError, ValueError) as exc:
            raise DatasetError(path, f"malformed frame index: {exc!r}") from exc
        self.frames: tuple[FrameInfo, ...] = frames
        self._filters: dict[str, Any] = {}
        view = self.filter(band=band, gesture=gesture, is_pointing=is_pointing, split=split)
        self.frames, self._filters = view.frames, view._filters

    @staticmethod
    def _chosen(**filters: Any) -> dict[str, Any]:
        return {k: v for k, v in filters.items() if v is not None}

    def valid_names(self, field: str) -> tuple[str, ...]:
        """The names the ``band``, ``gesture`` or ``split`` filter accepts."""
        if field == "band":
            return tuple(BANDS)
        if field == "split":
            return tuple(name for name, _ in SPLITS)
        if field == "gesture":
            listed = (self.meta.get("classes") or {}).get("gestures") if isinstance(self.meta.get("classes"), dict) else None
            return tuple(listed) if listed else tuple(sorted({f.gesture for f in self.frames}))
        raise ValueError(f"no names for field {field!r} (choose from band, gesture, split)")

    def _names(self, field: str, value: str | tuple[str, ...] | list[str] | set[str]) -> tuple[str, ...]:
        """A filter's names as a tuple, each checked against :meth:`valid_names`."""
        names = (value,) if isinstance(value, str) else tuple(value)
        valid = self.valid_names(field)
        for name in names:
            if name not in valid:
                raise ValueError(f"unknown {field} {name!r} (choose from {', '.join(valid)})")
        return names

    def filter(
        self,
        *,
        band: str | tuple[str, ...] | None = None,
        gesture: str | tuple[str, ...] | None = None,
        is_pointing: bool | None = None,
        split: str | tuple[str, ...] | None = None,
    ) -> Dataset:
        """A view of the frames of this one that pass every given filter (names checked, see the class)."""
        if is_pointing is not None and not isinstance(is_pointing, (bool, np.bool_)):
            raise ValueError(f"is_pointing must be True, False or None, got {is_pointing!r}")
        checks = (("band", band), ("gesture", gesture), ("split", split))
        wanted = {field: self._names(field, value) for field, value in checks if value is not None}
        frames = tuple(
            f
            for f in self.frames
            if all(getattr(f, field) in names for field, names in wanted.items())
            and (is_pointing is None or f.is_pointing == bool(is_pointing))
        )
        return self._view(frames, self._chosen(band=band, gesture=gesture, is_pointing=is_pointing, split=split))

    def _view(self, frames: tuple[FrameInfo, ...], filters: dict[str, Any]) -> Dataset:
        """This dataset (same folder, meta and intrinsics) restricted to ``frames``."""
        view = object.__new__(type(self))
        view.root, view.meta, view.intrinsics, view.frames = self.root, self.meta, self.intrinsics, frames
        view._filters = {**self._filters, **filters}
        return view

    def __repr__(self) -> str:
        chosen = "".join(f", {k}={v!r}" if k != "slice" else f", slice={v}" for k, v in self._filters.items())
        return f"Dataset({str(self.root)!r}, frames={len(self.frames)}{chosen})"

    def __len__(self) -> int:
        return len(self.frames)

    @overload
    def __getitem__(self, i: int) -> Sample: ...

    @overload
    def __getitem__(self, i: slice) -> Dataset: ...

    def __getitem__(self, i: int | slice) -> Sample | Dataset:
        """Frame ``i`` of this view (negative counts from the end), or for a slice a view of those frames."""
        if isinstance(i, slice):
            return self._view(self.frames[i], {"slice": f"{self._filters.get('slice', '')}[{_slice_text(i)}]"})
        if isinstance(i, (bool, np.bool_)) or not isinstance(i, (int, np.integer)):
            raise TypeError(f"dataset indices are integers or slices, not {type(i).__name__}")
        if not -len(self.frames) <= i < len(self.frames):
            raise IndexError(f"frame {i} out of range for a dataset of {len(self.frames)} frames")
        return self.load(self.frames[i])

    def __iter__(self) -> Iterator[Sample]:
        for info in self.frames:
            yield self.load(info)

    def path(self, kind: str, index: int) -> Path:
        return self.root / frame_path(kind, index)

    def load(self, info: FrameInfo) -> Sample:
        """Read and check one frame's four files; DatasetError names the file at fault."""
        shape = (self.intrinsics.height, self.intrinsics.width)
        rgb = read_png(self.path("rgb", info.index), 3, np.uint8, shape)
        depth_mm = read_png(self.path("depth", info.index), 1, np.uint16, shape)
        mask = read_png(self.path("mask", info.index), 1, np.uint16, shape)
        tpath = self.path("truth", info.index)
        data = read_json(tpath)
        try:
            truth = GroundTruth.from_dict(data)
            T_odom = _pose_or_none(data.get("T_world_camera_odometry"))
            stamp = float(data.get("stamp", 0.0))
        except (KeyError, TypeError, ValueError, AttributeError, OverflowError) as exc:
            raise DatasetError(tpath, f"malformed ground truth: {str(exc)[:200]}") from exc
        if truth.frame_index != info.index:
            raise DatasetError(tpath, f"frame_index {truth.frame_index} does not match the file name ({info.index})")
        frame = RGBDFrame(
            rgb=rgb,
            depth=depth_mm.astype(np.float32) / np.float32(DEPTH_SCALE),
            intrinsics=self.intrinsics,
            T_world_camera=T_odom,
            stamp=stamp,
        )
        return Sample(info.index, info, frame, truth, mask)

    def columns(self) -> dict[str, list[Any]]:
        """This view as columns (one list per field, a row per frame): the frame index's fields and each
        frame file's path, for column-oriented loaders (``datasets.Dataset.from_dict``, ``pandas.DataFrame``)."""
        cols: dict[str, list[Any]] = {name: [getattr(f, name) for f in self.frames] for name in FrameInfo.__dataclass_fields__}
        for kind in FRAME_FILES:
            cols[kind] = [str(self.path(kind, f.index)) for f in self.frames]
        return cols

    def counts(self) -> dict[str, dict[str, int]]:
        """Frames per band, gesture and split in this (filtered) view."""
        out: dict[str, dict[str, int]] = {"band": {}, "gesture": {}, "split": {}}
        for f in self.frames:
            for key, value in (("band", str(f.band)), ("gesture", f.gesture), ("split", f.split)):
                out[key][value] = out[key].get(value, 0) + 1
        return out


def _pose_or_none(value: Any) -> np.ndarray | None:
    """A truth file's odometry pose as a finite 4x4 array (None stays None); ValueError otherwise."""
    if value is None:
        return None
    try:
        T = np.array(value, dtype=np.float64)
    except (TypeError, ValueError, OverflowError):
        T = np.zeros(0)
    if T.shape != (4, 4) or not np.isfinite(T).all():
        raise ValueError(f"T_world_camera_odometry must be a finite 4x4 matrix, got {str(value)[:80]}")
    return T


def _slice_text(s: slice) -> str:
    """``a:b`` or ``a:b:c`` as written in Python."""
    text = f"{'' if s.start is None else s.start}:{'' if s.stop is None else s.stop}"
    return text if s.step is None else f"{text}:{s.step}"


__all__ = [
    "COCO_CATEGORIES",
    "COCO_FILE",
    "DATASET_FILE",
    "DEPTH_SCALE",
    "FRAME_FILES",
    "MANIFEST_FILE",
    "SCHEMA_VERSION",
    "SHARD_DIR",
    "SPLITS",
    "Dataset",
    "DatasetError",
    "FrameInfo",
    "Instance",
    "Sample",
    "coco_category",
    "frame_instances",
    "frame_path",
    "read_json",
    "read_manifest",
    "read_png",
    "sha256_file",
    "split_of",
]
