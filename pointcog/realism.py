"""Realism benchmark: do detectors trained on real people see the simulated person?

``pointcog eval realism --data DIR [--json]`` runs MediaPipe 0.10.14's bundled Hands, Pose and Holistic models (the
optional extra ``realism``: ``pip install 'pointcog[realism]'``) on a dataset's frames and compares them with
the ground truth. Nothing is downloaded: Hands (``model_complexity=1``) and Pose
(``model_complexity=1``, the "full" landmark model) ship inside the mediapipe wheel; Pose's lite and heavy
models would be fetched from the web at construction, so they are refused.

What it measures, per frame (:class:`FrameRealism`) and summed up (:class:`RealismReport`):

* hands: a true hand is the gesturing hand's truth box (``GroundTruth.hand_box``, frames without one are
  left out); MediaPipe Hands *finds* it when one of its hands' landmark boxes (min/max of the 21 landmarks,
  clipped to the image) has IoU >= :data:`HAND_IOU` with it. Shares per distance band and overall.
* pose: among frames with the head in view (:func:`head_in_view`: the eye of the truth,
  ``head_fingertip_world.origin``, projects inside the image onto a pixel the instance mask gives to the
  person, id 4), the share where MediaPipe Pose finds the person: a pose whose landmark box, clipped to the
  image, has IoU >= :data:`POSE_IOU` with the true human box (``pose_any`` counts any pose at all).
* hands by size: the same shares per size of the true hand box (its longer side, :data:`SIZE_BINS` pixels),
  and MediaPipe's own size response: of the true hands Hands finds at full size (not touching the image
  edge), the share it still finds when the whole frame is shrunk by :data:`SHRINK_SCALES` into the middle of
  a mid-grey 640x480 (the same hand, farther away). Where that response falls as fast as the per-size
  shares, misses come from the palm detector's resolution (its input is 192x192), not from the look.
* zoomed: the share of true hands Hands finds when the frame is magnified :data:`ZOOM` times about the true
  hand (a window of 1/ZOOM of the frame, kept inside it, resampled to the full size): a diagnostic that takes
  the palm detector's resolution out, so what it still misses is down to the look and the pose.
* tiled: what a user without the truth does at range, sliced inference (:func:`tiled_hands`): Hands on the
  full frame and on :data:`TILE_GRID` overlapping tiles (neighbours share :data:`TILE_OVERLAP` of a side), each
  resampled to the frame's size, the landmarks mapped back to frame pixels and one hand kept per place
  (landmark boxes at IoU >= :data:`MERGE_IOU` merge, the higher handedness score kept); a true hand is found by
  the same test as ``hands``. Its cost: false hands, the reported hands whose landmark box matches (IoU >=
  :data:`HAND_IOU`) neither the true hand box nor the other hand's box (instance mask id 6), per frame, for the
  full frame and the tiled run, and the milliseconds of each.
* holistic: MediaPipe Holistic (its pose guides the hand crops, as MediaPipe does for whole bodies): the share
  of true hands that its left or right hand landmarks match at the same IoU, per band.
* direction: on pointing frames whose hand was found, MediaPipe's own landmark pointing direction, the
  index finger's MCP (landmark 5) to its tip (8), each lifted to 3D with the frame's depth (the median of
  the valid readings in a (2 x :data:`LIFT_HALF` + 1)^2 window, :func:`lift`), in the camera frame, against
  the true ray's direction (``ray_camera``): mean and median angle error per band, and how many frames it
  could estimate (a baseline for ``pointcog eval direction``).

JSON (:meth:`RealismReport.to_dict`, ``--json``; also in docs/design.md), keys:

``frames`` frames measured; ``mediapipe`` its version; ``config`` the thresholds (``hand_iou``,
``pose_iou``, ``lift_half``, ``hands_complexity``, ``pose_complexity``, ``min_detection_confidence``,
``max_hands``, ``tile_grid`` [rows, columns], ``tile_overlap``, ``merge_iou``);
``hands`` {band: {``found``, ``n``, ``share``}} for ``all``, ``close``, ``mid``, ``far``; ``pose``
{``found``, ``n``, ``share``, ``any``} over head-in-view frames (``any``: frames with any pose);
``head_in_view`` frames with the head in view; ``hands_by_size`` {bin: {``found``, ``n``, ``share``}};
``size_response`` {scale: {``found``, ``n``, ``share``}} (n: hands found at full size, off the edge);
``zoomed``, ``tiled``, ``holistic`` and ``hands_or_holistic`` {band: {``found``, ``n``, ``share``}};
``false_hands_per_frame`` and ``tiled_false_hands_per_frame`` the mean false hands per frame (all frames) of
full-frame Hands and of the tiled run; ``hands_ms_per_frame`` and ``tiled_ms_per_frame`` their median times;
``pose_whole_head`` {``found``, ``n``, ``share``} over the frames whose whole head is in view
(:func:`whole_head_in_view`); ``direction`` {band: {``n`` pointing frames with a true hand, ``estimated``,
``mean_deg``, ``median_deg``, ``no_hand``, ``no_depth``, ``image_mean_deg``, ``image_median_deg`` (the same
angle in the image plane, without depth)}}; ``ms_per_frame`` median MediaPipe
time (Hands + Pose + Holistic + the shrunk, zoomed and tiled frames). Shares, angles, per-frame means and
times are null where their count is 0.

This module never imports ``sim``; mediapipe is imported only when models are made (:func:`load_mediapipe`).
"""

from __future__ import annotations

import math
import os
import time
import warnings
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from pointcog.detect import iou, mask_box
from pointcog.errors import PointcogError
from pointcog.types import BANDS, INSTANCE_IDS, GroundTruth, Intrinsics

Box = tuple[float, float, float, float]

MEDIAPIPE_VERSION = "0.10.14"
INSTALL_HINT = (
    f"the realism benchmark needs MediaPipe {MEDIAPIPE_VERSION}: pip install 'pointcog[realism]' "
    f"(or pip install mediapipe=={MEDIAPIPE_VERSION}); its Hands, Pose and Holistic models ship inside the wheel"
)
#: A MediaPipe hand matches the true hand at this IoU of its landmark box with the truth box (the
#: landmark box spans joints, not the silhouette, so a looser match than COCO's 0.5).
HAND_IOU = 0.2
#: A MediaPipe pose matches the person at this IoU of its (image-clipped) landmark box with the human box.
POSE_IOU = 0.2
#: Half side of the depth window that lifts a landmark to 3D (5 x 5 pixels).
LIFT_HALF = 2
INDEX_MCP, INDEX_TIP = 5, 8
#: Size bins of the true hand box's longer side, pixels: [lo, hi).
SIZE_BINS: tuple[tuple[int, int], ...] = ((0, 32), (32, 48), (48, 64), (64, 96), (96, 10_000))
#: Scales of the size response (the frame shrunk into the middle of a grey frame of the same size).
SHRINK_SCALES: tuple[float, ...] = (0.75, 0.5)
#: A hand box closer than this to the image edge is left out of the size response (shrinking moves the edge).
EDGE_PX = 3
GREY = 128
#: Magnification of the zoomed diagnostic.
ZOOM = 3.0
PERSON_ID = INSTANCE_IDS["human"]
OTHER_HAND_ID = INSTANCE_IDS["other_hand"]
#: The tiled measure's grid (rows, columns) of overlapping tiles and the share of a tile's side that its
#: neighbour overlaps (chosen on a dev set, seed 21); each tile is resampled to the frame's size.
TILE_GRID: tuple[int, int] = (3, 3)
TILE_OVERLAP = 0.5
#: Two hands (from different tiles, or a tile and the full frame) are one when their landmark boxes overlap
#: at this IoU: the higher handedness score is kept.
MERGE_IOU = 0.3
#: Bundled model files the two solutions load at model_complexity 1 (checked before use, so that a
#: broken install fails with a message instead of mediapipe fetching a file).
BUNDLED_MODELS = (
    "modules/palm_detection/palm_detection_full.tflite",
    "modules/hand_landmark/hand_landmark_full.tflite",
    "modules/pose_detection/pose_detection.tflite",
    "modules/pose_landmark/pose_landmark_full.tflite",
    "modules/holistic_landmark/hand_recrop.tflite",
    "modules/face_landmark/face_landmark.tflite",
)
REPORT_BANDS = ("all", *BANDS)


class RealismUnavailable(PointcogError, RuntimeError):
    """mediapipe is missing (or lacks its bundled models); the message says how to install it."""


def load_mediapipe() -> Any:
    """The mediapipe module, imported now; RealismUnavailable with the install line when it is missing."""
    try:
        os.environ.setdefault("GLOG_minloglevel", "2")  # mediapipe's C++ log lines on every graph start
        warnings.filterwarnings("ignore", message="SymbolDatabase.GetPrototype", category=UserWarning)
        import mediapipe as mp  # noqa: PLC0415 (optional extra, imported lazily)
    except ImportError as exc:
        raise RealismUnavailable(f"{INSTALL_HINT} ({exc})") from exc
    except Exception as exc:  # installed but broken, e.g. protobuf >= 5 (mediapipe 0.10.14 needs < 5; onnx >= 1.19 needs 6)
        raise RealismUnavailable(
            f"mediapipe is installed but does not import ({type(exc).__name__}: {exc}); it needs "
            f"protobuf < 5 (pip check names the conflict); {INSTALL_HINT}"
        ) from exc
    root = Path(mp.__file__).resolve().parent
    missing = [m for m in BUNDLED_MODELS if not (root / m).is_file()]
    if missing:
        raise RealismUnavailable(f"mediapipe at {root} lacks its bundled models {missing}; {INSTALL_HINT}")
    return mp


# --------------------------------------------------------------------------- pure geometry (no mediapipe)


def box_iou(a: Box | None, b: Box | None) -> float:
    """IoU of two xyxy boxes (0 when either is None or empty): :func:`pointcog.detect.iou` on one pair."""
    if a is None or b is None:
        return 0.0
    return float(iou(a, b)[0, 0])


def landmark_box(points_px: np.ndarray, width: int, height: int) -> Box | None:
    """xyxy box of (N,2) pixel landmarks clipped to a width x height image; None when nothing is left."""
    p = np.asarray(points_px, dtype=np.float64).reshape(-1, 2)
    x0, y0 = np.clip(p.min(axis=0), 0, (width, height))
    x1, y1 = np.clip(p.max(axis=0), 0, (width, height))
    if x1 <= x0 or y1 <= y0:
        return None
    return (float(x0), float(y0), float(x1), float(y1))


def camera_point(truth: GroundTruth, world_point: np.ndarray) -> np.ndarray:
    """A world point in the frame's camera frame (through the truth's ``T_world_camera``)."""
    T_camera_world = np.linalg.inv(np.asarray(truth.T_world_camera, dtype=np.float64))
    return T_camera_world[:3, :3] @ np.asarray(world_point, np.float64) + T_camera_world[:3, 3]


def head_pixel(truth: GroundTruth, intrinsics: Intrinsics) -> tuple[int, int] | None:
    """(u, v) pixel of the truth's eye (``head_fingertip_world.origin``), or None if behind or outside the image."""
    ray = truth.head_fingertip_world
    if ray is None:
        return None
    p = camera_point(truth, ray.origin)
    if not p[2] > 1e-6:
        return None
    u, v = intrinsics.project(p)[0]
    iu, iv = int(round(float(u))), int(round(float(v)))  # pixel centres at integers (cx = (W - 1) / 2)
    if not (0 <= iu < intrinsics.width and 0 <= iv < intrinsics.height):
        return None
    return iu, iv


#: The whole head: a ball of this radius (m) around a point this far (m) above the eye, world z up.
HEAD_RADIUS, HEAD_ABOVE_EYE = 0.13, 0.03


def whole_head_in_view(truth: GroundTruth, intrinsics: Intrinsics) -> bool:
    """The whole head (a :data:`HEAD_RADIUS` ball round a point :data:`HEAD_ABOVE_EYE` above the eye) lies in
    front of the camera and inside the image: its projected extreme points, up/down and left/right of the
    view, are all inside. MediaPipe's pose detector finds a person by the face, so a head cut by the image
    edge is a miss a real camera gives too; frames with only the eye in view are counted apart."""
    ray = truth.head_fingertip_world
    if ray is None:
        return False
    centre = camera_point(truth, np.asarray(ray.origin, float) + [0.0, 0.0, HEAD_ABOVE_EYE])
    if not centre[2] > HEAD_RADIUS:
        return False
    offsets = HEAD_RADIUS * np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0]], float)
    uv = intrinsics.project(centre + offsets)
    return bool(np.all((uv[:, 0] >= 0) & (uv[:, 0] <= intrinsics.width - 1) & (uv[:, 1] >= 0) & (uv[:, 1] <= intrinsics.height - 1)))


def head_in_view(truth: GroundTruth, mask: np.ndarray, intrinsics: Intrinsics) -> bool:
    """The eye projects inside the image onto a pixel of the person (instance id 4): not hidden, not cut off."""
    px = head_pixel(truth, intrinsics)
    return px is not None and int(mask[px[1], px[0]]) == PERSON_ID


def lift(points_px: np.ndarray, depth: np.ndarray, intrinsics: Intrinsics, half: int = LIFT_HALF) -> np.ndarray:
    """(N,3) camera-frame points of (N,2) pixel landmarks: depth = median of the valid (> 0) readings in a
    (2 half + 1)^2 window round the nearest pixel, back-projected through the landmark's own sub-pixel
    position; rows are NaN where the window holds no reading or the landmark is outside the image."""
    p = np.asarray(points_px, dtype=np.float64).reshape(-1, 2)
    h, w = depth.shape
    out = np.full((len(p), 3), np.nan)
    for i, (u, v) in enumerate(p):
        iu, iv = int(round(u)), int(round(v))
        if not (0 <= iu < w and 0 <= iv < h):
            continue
        win = depth[max(iv - half, 0) : iv + half + 1, max(iu - half, 0) : iu + half + 1]
        valid = win[win > 0]
        if valid.size == 0:
            continue
        z = float(np.median(valid))
        out[i] = ((u - intrinsics.cx) / intrinsics.fx * z, (v - intrinsics.cy) / intrinsics.fy * z, z)
    return out


def angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    """Angle between two 3-vectors in degrees."""
    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    c = float(a @ b / (np.linalg.norm(a) * np.linalg.norm(b)))
    return math.degrees(math.acos(max(-1.0, min(1.0, c))))


def image_angle_deg(mcp_px: np.ndarray, tip_px: np.ndarray, truth: GroundTruth, intrinsics: Intrinsics) -> float | None:
    """Image-plane angle between MCP -> tip and the true ray projected from its origin (5 cm along it);
    tells landmark errors from depth errors. None when the ray's points are behind the camera or coincide."""
    r = truth.ray_camera
    if r is None:
        return None
    ends = np.stack([r.origin, r.origin + 0.05 * r.direction])
    if not np.all(ends[:, 2] > 1e-6):
        return None
    a, b = intrinsics.project(ends)
    t, m = b - a, np.asarray(tip_px, np.float64) - np.asarray(mcp_px, np.float64)
    if np.linalg.norm(t) < 1e-6 or np.linalg.norm(m) < 1e-6:
        return None
    return angle_deg(np.append(m, 0.0), np.append(t, 0.0))


# --------------------------------------------------------------------------- results


@dataclass(frozen=True)
class FrameRealism:
    """What MediaPipe made of one frame, against its truth."""

    index: int
    band: str | None
    has_hand: bool  # the gesturing hand is visible (a truth box)
    hand_found: bool
    hand_iou: float  # best IoU of a MediaPipe hand with the truth box (0: none)
    head_in_view: bool
    pose_any: bool  # MediaPipe Pose returned a pose
    pose_found: bool  # ... and it lies on the person (IoU >= POSE_IOU)
    is_pointing: bool
    direction_error_deg: float | None  # landmark direction vs the true ray; None when not estimated
    image_error_deg: float | None  # the same in the image plane (MCP -> tip vs the projected true ray): no depth
    direction_reason: str  # "" when estimated, else "not pointing", "no hand" or "no depth"
    ms: float
    hand_side_px: float = 0.0  # the true hand box's longer side (0: no hand)
    whole_head: bool = False  # head_in_view and the whole head inside the image (whole_head_in_view)
    holistic_found: bool = False  # MediaPipe Holistic's hand landmarks match the true hand
    shrunk_found: tuple[bool, ...] = ()  # per SHRINK_SCALES; empty unless found at full size, off the edge
    zoomed_found: bool = False  # Hands finds the true hand in the frame magnified ZOOM times about it
    tiled_found: bool = False  # Hands on the full frame and its tiles (tiled_hands) finds the true hand
    false_hands: int = 0  # full-frame Hands' hands that match neither of the person's hands (false_hands)
    tiled_false_hands: int = 0  # the same for the tiled run's merged hands
    hands_ms: float = 0.0  # full-frame Hands alone
    tiled_ms: float = 0.0  # the tiled run: full-frame Hands, the tiles and the merge


@dataclass(frozen=True)
class Share:
    """``found`` of ``n``."""

    found: int
    n: int

    @property
    def share(self) -> float | None:
        return self.found / self.n if self.n else None

    def to_dict(self) -> dict[str, Any]:
        return {"found": self.found, "n": self.n, "share": self.share}


@dataclass(frozen=True)
class DirectionStats:
    """Landmark pointing direction against the truth on ``n`` pointing frames with a true hand."""

    n: int
    errors_deg: tuple[float, ...]
    no_hand: int
    no_depth: int
    image_errors_deg: tuple[float, ...] = ()

    @property
    def estimated(self) -> int:
        return len(self.errors_deg)

    def to_dict(self) -> dict[str, Any]:
        e, i = np.asarray(self.errors_deg), np.asarray(self.image_errors_deg)
        return {
            "n": self.n,
            "estimated": self.estimated,
            "no_hand": self.no_hand,
            "no_depth": self.no_depth,
            "mean_deg": float(e.mean()) if e.size else None,
            "median_deg": float(np.median(e)) if e.size else None,
            "image_mean_deg": float(i.mean()) if i.size else None,
            "image_median_deg": float(np.median(i)) if i.size else None,
        }


@dataclass(frozen=True)
class RealismReport:
    """The benchmark's figures (see the module docstring for the JSON keys)."""

    frames: int
    hands: dict[str, Share]
    pose: Share
    pose_any: int
    direction: dict[str, DirectionStats]
    ms_per_frame: float | None
    mediapipe: str
    config: dict[str, Any] = field(default_factory=dict)
    hands_by_size: dict[str, Share] = field(default_factory=dict)
    size_response: dict[str, Share] = field(default_factory=dict)
    holistic: dict[str, Share] = field(default_factory=dict)
    either: dict[str, Share] = field(default_factory=dict)  # Hands or Holistic
    pose_whole_head: Share = Share(0, 0)  # pose found, among the frames with the whole head in view
    zoomed: dict[str, Share] = field(default_factory=dict)
    tiled: dict[str, Share] = field(default_factory=dict)
    false_hands_per_frame: float | None = None  # full-frame Hands, mean over frames
    tiled_false_hands_per_frame: float | None = None
    hands_ms_per_frame: float | None = None  # median, full-frame Hands alone
    tiled_ms_per_frame: float | None = None  # median, the tiled run

    def to_dict(self) -> dict[str, Any]:
        return {
            "frames": self.frames,
            "mediapipe": self.mediapipe,
            "config": dict(self.config),
            "hands": {k: v.to_dict() for k, v in self.hands.items()},
            "hands_by_size": {k: v.to_dict() for k, v in self.hands_by_size.items()},
            "size_response": {k: v.to_dict() for k, v in self.size_response.items()},
            "zoomed": {k: v.to_dict() for k, v in self.zoomed.items()},
            "tiled": {k: v.to_dict() for k, v in self.tiled.items()},
            "false_hands_per_frame": self.false_hands_per_frame,
            "tiled_false_hands_per_frame": self.tiled_false_hands_per_frame,
            "hands_ms_per_frame": self.hands_ms_per_frame,
            "tiled_ms_per_frame": self.tiled_ms_per_frame,
            "holistic": {k: v.to_dict() for k, v in self.holistic.items()},
            "hands_or_holistic": {k: v.to_dict() for k, v in self.either.items()},
            "pose": {**self.pose.to_dict(), "any": self.pose_any},
            "head_in_view": self.pose.n,
            "pose_whole_head": self.pose_whole_head.to_dict(),
            "direction": {k: v.to_dict() for k, v in self.direction.items()},
            "ms_per_frame": self.ms_per_frame,
        }


def summarise(frames: Iterable[FrameRealism], mediapipe: str = "", config: dict[str, Any] | None = None) -> RealismReport:
    """Per-band shares and direction errors of measured frames."""
    fr = list(frames)

    def in_band(f: FrameRealism, band: str) -> bool:
        return band == "all" or f.band == band

    with_hand = [f for f in fr if f.has_hand]

    def per_band(hit: Any) -> dict[str, Share]:
        """The share of true hands per band for which ``hit(frame)`` holds."""
        return {
            b: Share(sum(bool(hit(f)) for f in with_hand if in_band(f, b)), sum(in_band(f, b) for f in with_hand)) for b in REPORT_BANDS
        }

    hands = per_band(lambda f: f.hand_found)
    head = [f for f in fr if f.head_in_view]
    direction = {}
    for b in REPORT_BANDS:
        rows = [f for f in fr if f.is_pointing and f.has_hand and in_band(f, b)]
        direction[b] = DirectionStats(
            n=len(rows),
            errors_deg=tuple(f.direction_error_deg for f in rows if f.direction_error_deg is not None),
            no_hand=sum(f.direction_reason == "no hand" for f in rows),
            no_depth=sum(f.direction_reason == "no depth" for f in rows),
            image_errors_deg=tuple(f.image_error_deg for f in rows if f.image_error_deg is not None),
        )
    ms = [f.ms for f in fr]

    def mean(values: list[float]) -> float | None:
        return float(np.mean(values)) if values else None

    def median(values: list[float]) -> float | None:
        return float(np.median(values)) if values else None

    by_size = {
        size_label(lo, hi): Share(
            sum(f.hand_found for f in with_hand if lo <= f.hand_side_px < hi), sum(lo <= f.hand_side_px < hi for f in with_hand)
        )
        for lo, hi in SIZE_BINS
    }
    shrunk = [f for f in with_hand if f.shrunk_found]
    response = {f"{k:g}": Share(sum(f.shrunk_found[i] for f in shrunk), len(shrunk)) for i, k in enumerate(SHRINK_SCALES)}
    return RealismReport(
        frames=len(fr),
        hands=hands,
        pose=Share(sum(f.pose_found for f in head), len(head)),
        pose_any=sum(f.pose_any for f in head),
        direction=direction,
        ms_per_frame=median(ms),
        mediapipe=mediapipe,
        config=dict(config or {}),
        hands_by_size=by_size,
        size_response=response,
        holistic=per_band(lambda f: f.holistic_found),
        either=per_band(lambda f: f.holistic_found or f.hand_found),
        zoomed=per_band(lambda f: f.zoomed_found),
        tiled=per_band(lambda f: f.tiled_found),
        false_hands_per_frame=mean([f.false_hands for f in fr]),
        tiled_false_hands_per_frame=mean([f.tiled_false_hands for f in fr]),
        hands_ms_per_frame=median([f.hands_ms for f in fr]),
        tiled_ms_per_frame=median([f.tiled_ms for f in fr]),
        pose_whole_head=Share(sum(f.pose_found for f in head if f.whole_head), sum(f.whole_head for f in head)),
    )


def size_label(lo: int, hi: int) -> str:
    """A size bin's name: "32-48", or ">=96" for the open top bin."""
    return f">={lo}" if hi >= 10_000 else f"{lo}-{hi}"


def shrink_frame(rgb: np.ndarray, scale: float) -> tuple[np.ndarray, tuple[float, float]]:
    """The frame shrunk by ``scale`` (area interpolation) into the middle of a grey frame of its own size,
    and the (x, y) offset that maps a shrunk pixel: p * scale + offset."""
    import cv2

    h, w = rgb.shape[:2]
    sw, sh = max(1, round(w * scale)), max(1, round(h * scale))
    small = cv2.resize(np.ascontiguousarray(rgb), (sw, sh), interpolation=cv2.INTER_AREA)
    ox, oy = (w - sw) // 2, (h - sh) // 2
    canvas = np.full_like(rgb, GREY)
    canvas[oy : oy + sh, ox : ox + sw] = small
    return canvas, (float(ox), float(oy))


def shrink_box(box: Box, scale: float, offset: tuple[float, float]) -> Box:
    return (box[0] * scale + offset[0], box[1] * scale + offset[1], box[2] * scale + offset[0], box[3] * scale + offset[1])


def zoom_frame(rgb: np.ndarray, box: Box, zoom: float = ZOOM) -> tuple[np.ndarray, tuple[float, float]]:
    """The frame magnified ``zoom`` times about the centre of ``box`` (the window kept inside the frame,
    bilinear), and the window's (x, y) origin: a pixel p of the frame lands at (p - origin) * zoom."""
    import cv2

    h, w = rgb.shape[:2]
    ww, wh = w / zoom, h / zoom
    ox = float(np.clip((box[0] + box[2]) / 2 - ww / 2, 0.0, w - ww))
    oy = float(np.clip((box[1] + box[3]) / 2 - wh / 2, 0.0, h - wh))
    M = np.array([[zoom, 0.0, -ox * zoom], [0.0, zoom, -oy * zoom]], np.float32)
    return cv2.warpAffine(np.ascontiguousarray(rgb), M, (w, h), flags=cv2.INTER_LINEAR), (ox, oy)


def zoom_box(box: Box, origin: tuple[float, float], zoom: float = ZOOM) -> Box:
    return ((box[0] - origin[0]) * zoom, (box[1] - origin[1]) * zoom, (box[2] - origin[0]) * zoom, (box[3] - origin[1]) * zoom)


# --------------------------------------------------------------------------- tiled inference (no truth used)


@dataclass(frozen=True)
class Tile:
    """A window [x0, x1) x [y0, y1) of the frame, in pixels; MediaPipe sees it resampled to a (w, h) size."""

    x0: int
    y0: int
    x1: int
    y1: int

    def cut(self, rgb: np.ndarray, size: tuple[int, int]) -> np.ndarray:
        """The window's pixels resampled (bilinear) to ``size`` (w, h)."""
        import cv2

        window = np.ascontiguousarray(rgb[self.y0 : self.y1, self.x0 : self.x1])
        return cv2.resize(window, size, interpolation=cv2.INTER_LINEAR)

    def to_frame(self, points_px: np.ndarray, size: tuple[int, int]) -> np.ndarray:
        """(N,2) pixels of the resampled tile (edge coordinates, as MediaPipe's normalised ones times the size)
        as frame pixels: scaled by the window over the size, shifted by the window's origin."""
        scale = np.array([(self.x1 - self.x0) / size[0], (self.y1 - self.y0) / size[1]])
        return np.asarray(points_px, np.float64).reshape(-1, 2) * scale + (self.x0, self.y0)


def tile_grid(width: int, height: int, grid: tuple[int, int] = TILE_GRID, overlap: float = TILE_OVERLAP) -> tuple[Tile, ...]:
    """``grid`` (rows, columns) tiles covering a width x height frame, neighbours sharing ``overlap`` of a
    tile's side (so each tile has the frame's aspect ratio), row by row; edges rounded to whole pixels."""
    rows, cols = grid
    if rows < 1 or cols < 1 or not 0.0 <= overlap < 1.0:
        raise ValueError(f"tile grid {grid} with overlap {overlap}: rows and columns must be >= 1, overlap in [0, 1)")

    def edges(n: int, side: int) -> list[tuple[int, int]]:
        size = side / (n - (n - 1) * overlap)
        step = size * (1.0 - overlap)
        return [(round(i * step), min(side, round(i * step + size))) for i in range(n)]

    return tuple(Tile(x0, y0, x1, y1) for y0, y1 in edges(rows, height) for x0, x1 in edges(cols, width))


def merge_hands(
    hands: Sequence[np.ndarray], scores: Sequence[float], width: int, height: int, merge_iou: float = MERGE_IOU
) -> tuple[np.ndarray, ...]:
    """One hand per place: greedy by descending score, a hand is dropped when its landmark box has IoU >=
    ``merge_iou`` with one already kept (a hand seen in several tiles); hands without a box in the frame go."""
    kept: list[tuple[np.ndarray, Box]] = []
    for i in sorted(range(len(hands)), key=lambda k: -scores[k]):
        box = landmark_box(hands[i], width, height)
        if box is not None and all(box_iou(box, b) < merge_iou for _, b in kept):
            kept.append((hands[i], box))
    return tuple(h for h, _ in kept)


ScoredHands = tuple[tuple[np.ndarray, ...], tuple[float, ...]]


def tiled_hands(
    detect: Callable[[np.ndarray], ScoredHands],
    rgb: np.ndarray,
    grid: tuple[int, int] = TILE_GRID,
    overlap: float = TILE_OVERLAP,
    full: ScoredHands | None = None,
) -> tuple[np.ndarray, ...]:
    """Sliced inference: ``detect`` (an image -> its hands' (21,2) pixel landmarks and scores) on the full
    frame (or its result ``full``, already at hand) and on each tile of :func:`tile_grid`, resampled to the
    frame's size; the landmarks mapped back to frame pixels and duplicates merged (:func:`merge_hands`)."""
    h, w = rgb.shape[:2]
    full_hands, full_scores = full if full is not None else detect(rgb)
    hands, scores = list(full_hands), list(full_scores)
    for tile in tile_grid(w, h, grid, overlap):
        found, sc = detect(tile.cut(rgb, (w, h)))
        hands += [tile.to_frame(lm, (w, h)) for lm in found]
        scores += list(sc)
    return merge_hands(hands, scores, w, h)


def false_hands(hands: Iterable[np.ndarray], true_box: Box | None, other_box: Box | None, width: int, height: int) -> int:
    """How many hands match neither of the person's hands: landmark box IoU < :data:`HAND_IOU` with both the
    gesturing hand's truth box and the other hand's box (from the instance mask, :func:`pointcog.detect.mask_box`)."""
    boxes = [landmark_box(lm, width, height) for lm in hands]
    return sum(box_iou(b, true_box) < HAND_IOU and box_iou(b, other_box) < HAND_IOU for b in boxes)


def _pixels(landmarks: Any, scale: np.ndarray) -> np.ndarray:
    """A MediaPipe landmark list (normalised x, y) as (N,2) pixels."""
    return np.array([(p.x, p.y) for p in landmarks.landmark]) * scale


def best_hand_iou(hands: Iterable[np.ndarray], box: Box | None, width: int, height: int) -> float:
    """The best IoU of any hand's landmark box with ``box`` (0 when there is none)."""
    return max((box_iou(landmark_box(lm, width, height), box) for lm in hands), default=0.0)


# --------------------------------------------------------------------------- MediaPipe


@dataclass(frozen=True)
class MediaPipeOutput:
    """Landmarks in pixels: ``hands`` a tuple of (21,2) arrays (``hand_scores``: their handedness scores, the
    solution's own confidence); ``pose`` (33,2) or None."""

    hands: tuple[np.ndarray, ...]
    pose: np.ndarray | None
    ms: float
    hand_scores: tuple[float, ...] = ()
    holistic_hands: tuple[np.ndarray, ...] = ()  # MediaPipe Holistic's left and right hands (those it found)
    hands_ms: float = 0.0  # Hands alone (part of ms)


class MediaPipeModels:
    """MediaPipe Hands, Pose and Holistic in static-image mode (each frame on its own), made once; close() frees them."""

    def __init__(self, min_detection_confidence: float = 0.5, max_hands: int = 2) -> None:
        mp = load_mediapipe()
        self.version = str(getattr(mp, "__version__", "?"))
        self.config = {
            "hand_iou": HAND_IOU,
            "pose_iou": POSE_IOU,
            "lift_half": LIFT_HALF,
            "hands_complexity": 1,
            "pose_complexity": 1,
            "min_detection_confidence": min_detection_confidence,
            "max_hands": max_hands,
            "tile_grid": list(TILE_GRID),
            "tile_overlap": TILE_OVERLAP,
            "merge_iou": MERGE_IOU,
        }
        self._hands = mp.solutions.hands.Hands(
            static_image_mode=True, max_num_hands=max_hands, model_complexity=1, min_detection_confidence=min_detection_confidence
        )
        self._pose = mp.solutions.pose.Pose(
            static_image_mode=True, model_complexity=1, enable_segmentation=False, min_detection_confidence=min_detection_confidence
        )
        self._holistic = mp.solutions.holistic.Holistic(
            static_image_mode=True, model_complexity=1, refine_face_landmarks=False, min_detection_confidence=min_detection_confidence
        )

    def __call__(self, rgb: np.ndarray) -> MediaPipeOutput:
        rgb = np.ascontiguousarray(rgb, dtype=np.uint8)
        h, w = rgb.shape[:2]
        scale = np.array([w, h], np.float64)
        t0 = time.perf_counter()
        hands, scores = self.hands_scored(rgb)
        hands_ms = 1e3 * (time.perf_counter() - t0)
        pr = self._pose.process(rgb)
        hol = self._holistic.process(rgb)
        ms = 1e3 * (time.perf_counter() - t0)
        pose = None if pr.pose_landmarks is None else _pixels(pr.pose_landmarks, scale)
        holistic = tuple(_pixels(lm, scale) for lm in (hol.left_hand_landmarks, hol.right_hand_landmarks) if lm is not None)
        return MediaPipeOutput(hands=hands, pose=pose, ms=ms, hand_scores=scores, holistic_hands=holistic, hands_ms=hands_ms)

    def hands_only(self, rgb: np.ndarray) -> tuple[np.ndarray, ...]:
        """MediaPipe Hands alone: the landmarks of the hands it finds, pixels."""
        return self.hands_scored(rgb)[0]

    def hands_scored(self, rgb: np.ndarray) -> ScoredHands:
        """MediaPipe Hands alone: the landmarks (pixels) of the hands it finds and their handedness scores."""
        rgb = np.ascontiguousarray(rgb, dtype=np.uint8)
        scale = np.array([rgb.shape[1], rgb.shape[0]], np.float64)
        r = self._hands.process(rgb)
        hands = tuple(_pixels(lm, scale) for lm in (r.multi_hand_landmarks or ()))
        return hands, tuple(float(c.classification[0].score) for c in (r.multi_handedness or ()))

    def close(self) -> None:
        self._hands.close()
        self._pose.close()
        self._holistic.close()

    def __enter__(self) -> MediaPipeModels:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class HandLandmarker:
    """MediaPipe Hands alone, static-image mode (the "landmarks" direction method's model), made once."""

    def __init__(self, min_detection_confidence: float = 0.5) -> None:
        mp = load_mediapipe()
        self._hands = mp.solutions.hands.Hands(
            static_image_mode=True, max_num_hands=2, model_complexity=1, min_detection_confidence=min_detection_confidence
        )

    def hands(self, rgb: np.ndarray) -> tuple[np.ndarray, ...]:
        rgb = np.ascontiguousarray(rgb, dtype=np.uint8)
        scale = np.array([rgb.shape[1], rgb.shape[0]], np.float64)
        return tuple(_pixels(lm, scale) for lm in (self._hands.process(rgb).multi_hand_landmarks or ()))


def landmark_direction(
    landmarker: HandLandmarker, rgb: np.ndarray, depth: np.ndarray, intrinsics: Intrinsics, box: Box, zoom: float = ZOOM
) -> tuple[np.ndarray | None, str]:
    """The published-style landmark baseline: MediaPipe Hands on the frame magnified ``zoom`` times about the
    hand box (the box is known, as for every direction method; 1 = the whole frame), the hand whose landmark
    box matches the box best (IoU >= HAND_IOU), its index MCP -> tip lifted with depth (:func:`lift`). Returns
    (unit direction in the camera frame, "") or (None, why not)."""
    if zoom > 1.0:
        big, origin = zoom_frame(rgb, box, zoom)
        hands = [lm / zoom + np.asarray(origin) for lm in landmarker.hands(big)]
    else:
        hands = list(landmarker.hands(rgb))
    w, h = intrinsics.width, intrinsics.height
    ious = [box_iou(landmark_box(lm, w, h), box) for lm in hands]
    if not ious or max(ious) < HAND_IOU:
        return None, "MediaPipe Hands found no hand in the hand box"
    mcp, tip = lift(hands[int(np.argmax(ious))][[INDEX_MCP, INDEX_TIP]], depth, intrinsics)
    d = tip - mcp
    if not np.all(np.isfinite(d)) or np.linalg.norm(d) < 1e-4:
        return None, "no depth under the index finger's landmarks"
    return d / np.linalg.norm(d), ""


_LANDMARKER: HandLandmarker | None = None


def shared_landmarker() -> HandLandmarker:
    """One HandLandmarker per process (RealismUnavailable without mediapipe)."""
    global _LANDMARKER
    if _LANDMARKER is None:
        _LANDMARKER = HandLandmarker()
    return _LANDMARKER


def measure_frame(
    out: MediaPipeOutput, index: int, depth: np.ndarray, intrinsics: Intrinsics, truth: GroundTruth, mask: np.ndarray
) -> FrameRealism:
    """Score MediaPipe's landmarks on one frame against its truth (pure: no mediapipe call; the shrunk and
    zoomed frames' and the tiled run's fields are :func:`evaluate`'s)."""
    w, h = intrinsics.width, intrinsics.height
    true_hand = truth.hand_box
    ious = [box_iou(landmark_box(lm, w, h), true_hand) for lm in out.hands]
    best = int(np.argmax(ious)) if ious else -1
    hand_iou = ious[best] if ious else 0.0
    hand_found = true_hand is not None and hand_iou >= HAND_IOU
    in_view = head_in_view(truth, mask, intrinsics)
    pose_box = None if out.pose is None else landmark_box(out.pose, w, h)
    pose_found = pose_box is not None and box_iou(pose_box, truth.human_box) >= POSE_IOU
    error, image_error, reason = None, None, ""
    if not (truth.is_pointing and truth.ray_camera is not None):
        reason = "not pointing"
    elif not hand_found:
        reason = "no hand"
    else:
        image_error = image_angle_deg(out.hands[best][INDEX_MCP], out.hands[best][INDEX_TIP], truth, intrinsics)
        mcp, tip = lift(out.hands[best][[INDEX_MCP, INDEX_TIP]], depth, intrinsics)
        d = tip - mcp
        if not np.all(np.isfinite(d)) or np.linalg.norm(d) < 1e-4:
            reason = "no depth"
        else:
            error = angle_deg(d, truth.ray_camera.direction)
    return FrameRealism(
        index=index,
        band=truth.band,
        has_hand=true_hand is not None,
        hand_found=hand_found,
        hand_iou=hand_iou,
        head_in_view=in_view,
        pose_any=out.pose is not None,
        pose_found=pose_found,
        is_pointing=truth.is_pointing,
        direction_error_deg=error,
        image_error_deg=image_error,
        direction_reason=reason,
        ms=out.ms,
        hand_side_px=hand_side(true_hand),
        whole_head=in_view and whole_head_in_view(truth, intrinsics),
        holistic_found=true_hand is not None and best_hand_iou(out.holistic_hands, true_hand, w, h) >= HAND_IOU,
        false_hands=false_hands(out.hands, true_hand, mask_box(mask, OTHER_HAND_ID), w, h),
        hands_ms=out.hands_ms,
    )


def hand_side(box: Box | None) -> float:
    return 0.0 if box is None else float(max(box[2] - box[0], box[3] - box[1]))


def off_edge(box: Box, width: int, height: int) -> bool:
    return min(box[0], box[1], width - 1 - box[2], height - 1 - box[3]) >= EDGE_PX


def found_zoomed(models: MediaPipeModels, rgb: np.ndarray, box: Box) -> bool:
    """Whether Hands finds the hand in ``box`` in the frame magnified :data:`ZOOM` times about it."""
    h, w = rgb.shape[:2]
    big, origin = zoom_frame(rgb, box)
    return best_hand_iou(models.hands_only(big), zoom_box(box, origin), w, h) >= HAND_IOU


def size_response(models: MediaPipeModels, rgb: np.ndarray, box: Box) -> tuple[bool, ...]:
    """Whether Hands still finds the hand in ``box`` when the frame is shrunk by each of :data:`SHRINK_SCALES`."""
    h, w = rgb.shape[:2]
    out = []
    for k in SHRINK_SCALES:
        small, offset = shrink_frame(rgb, k)
        out.append(best_hand_iou(models.hands_only(small), shrink_box(box, k, offset), w, h) >= HAND_IOU)
    return tuple(out)


def measure_tiled(models: MediaPipeModels, sample: Any, rec: FrameRealism, out: MediaPipeOutput) -> FrameRealism:
    """``rec`` with the tiled run's fields: :func:`tiled_hands` on the sample's frame (reusing the full-frame
    hands in ``out``), scored like the full frame's hands; its time is added to ``rec.ms``."""
    rgb, truth = sample.frame.rgb, sample.truth
    h, w = rgb.shape[:2]
    t0 = time.perf_counter()
    hands = tiled_hands(models.hands_scored, rgb, full=(out.hands, out.hand_scores))
    ms = 1e3 * (time.perf_counter() - t0)
    return replace(
        rec,
        tiled_found=truth.hand_box is not None and best_hand_iou(hands, truth.hand_box, w, h) >= HAND_IOU,
        tiled_false_hands=false_hands(hands, truth.hand_box, mask_box(sample.mask, OTHER_HAND_ID), w, h),
        tiled_ms=out.hands_ms + ms,
        ms=rec.ms + ms,
    )


def evaluate(samples: Iterable[Any], models: MediaPipeModels | None = None) -> tuple[RealismReport, list[FrameRealism]]:
    """Run the benchmark on samples (``pointcog.data.Sample`` or anything with ``index``, ``frame`` (an
    RGBDFrame), ``truth`` and ``mask``); returns the report and the per-frame records."""
    own = models is None
    m = MediaPipeModels() if models is None else models
    try:
        records = []
        for s in samples:
            out = m(s.frame.rgb)
            rec = measure_tiled(m, s, measure_frame(out, int(s.index), s.frame.depth, s.frame.intrinsics, s.truth, s.mask), out)
            box, (h, w) = s.truth.hand_box, s.frame.rgb.shape[:2]
            if box is not None:
                t0 = time.perf_counter()
                shrunk = size_response(m, s.frame.rgb, box) if rec.hand_found and off_edge(box, w, h) else ()
                rec = replace(
                    rec, shrunk_found=shrunk, zoomed_found=found_zoomed(m, s.frame.rgb, box), ms=rec.ms + 1e3 * (time.perf_counter() - t0)
                )
            records.append(rec)
    finally:
        if own:
            m.close()
    return summarise(records, m.version, m.config), records


def format_report(report: RealismReport, source: str = "") -> str:
    """The report as a few lines of text (what ``pointcog eval realism`` prints)."""
    pct = lambda s: "-" if s is None else f"{100 * s:.1f}%"  # noqa: E731
    deg = lambda v: "-" if v is None else f"{v:.1f}"  # noqa: E731
    lines = [
        f"realism: MediaPipe {report.mediapipe} (bundled Hands, Pose and Holistic) on {report.frames} frames"
        + (f" of {source}" if source else "")
    ]
    lines.append(f"  {'band':6s} {'hands':>16s}   {'landmark direction (pointing frames with a true hand)':s}")
    lines.append(
        f"  {'':6s} {'found / n':>16s}   {'n':>4s} {'estimated':>9s} {'mean':>6s} {'median':>6s} "
        f"{'no hand':>7s} {'no depth':>8s} {'image':>6s}"
    )
    for b in REPORT_BANDS:
        s, d = report.hands[b], report.direction[b].to_dict()
        lines.append(
            f"  {b:6s} {f'{s.found}/{s.n}':>9s} {pct(s.share):>6s}   {d['n']:4d} {d['estimated']:9d} "
            f"{deg(d['mean_deg']):>6s} {deg(d['median_deg']):>6s} {d['no_hand']:7d} {d['no_depth']:8d} "
            f"{deg(d['image_mean_deg']):>6s}"
        )
    if report.hands_by_size:
        lines.append(
            "  hands by size of the true box (px): "
            + ", ".join(f"{k} {v.found}/{v.n} {pct(v.share)}" for k, v in report.hands_by_size.items() if v.n)
        )
    if report.size_response:
        n = next(iter(report.size_response.values())).n
        lines.append(
            f"  size response: of {n} hands found at full size, still found with the frame shrunk to "
            + ", ".join(f"x{k}: {v.found} ({pct(v.share)})" for k, v in report.size_response.items())
        )
    for label, shares in (
        (f"zoomed x{ZOOM:g} about the true hand (no resolution limit; look and pose only)", report.zoomed),
        ("holistic (pose-guided hand crops)", report.holistic),
        ("hands or holistic", report.either),
    ):
        if shares:
            lines.append(f"  {label}: " + ", ".join(f"{b} {v.found}/{v.n} {pct(v.share)}" for b, v in shares.items()))
    if report.tiled:
        lines.append(
            f"  tiled ({TILE_GRID[0]}x{TILE_GRID[1]} tiles, overlap {TILE_OVERLAP:g}, each at the frame's size, and the full frame; "
            "Hands only, no truth): " + ", ".join(f"{b} {v.found}/{v.n} {pct(v.share)}" for b, v in report.tiled.items())
        )
    num = lambda v, f: "-" if v is None else format(v, f)  # noqa: E731
    lines.append(
        f"  false hands per frame (matching neither of the person's hands): full frame {num(report.false_hands_per_frame, '.3f')}, "
        f"tiled {num(report.tiled_false_hands_per_frame, '.3f')}; Hands ms per frame (median): full frame "
        f"{num(report.hands_ms_per_frame, '.1f')}, tiled {num(report.tiled_ms_per_frame, '.1f')}"
    )
    p = report.pose
    lines.append(
        f"  pose: found the person in {p.found}/{p.n} ({pct(p.share)}) frames with the head in view "
        f"(any pose: {report.pose_any}); with the whole head in view {report.pose_whole_head.found}/"
        f"{report.pose_whole_head.n} ({pct(report.pose_whole_head.share)})"
    )
    lines.append(
        f"  a hand is found at IoU >= {HAND_IOU} of its landmark box with the true hand box, the person at IoU >= "
        f"{POSE_IOU}; direction: index MCP -> tip lifted with depth, camera frame, degrees (image: mean angle in the image plane)"
    )
    if report.ms_per_frame is not None:
        lines.append(f"  {report.ms_per_frame:.1f} ms per frame (median, Hands + Pose + Holistic + shrunk, zoomed and tiled frames)")
    return "\n".join(lines)


__all__ = [
    "HAND_IOU",
    "INSTALL_HINT",
    "camera_point",
    "LIFT_HALF",
    "MEDIAPIPE_VERSION",
    "POSE_IOU",
    "SHRINK_SCALES",
    "SIZE_BINS",
    "DirectionStats",
    "FrameRealism",
    "HandLandmarker",
    "landmark_direction",
    "shared_landmarker",
    "best_hand_iou",
    "hand_side",
    "off_edge",
    "shrink_box",
    "shrink_frame",
    "size_label",
    "size_response",
    "whole_head_in_view",
    "ZOOM",
    "MERGE_IOU",
    "TILE_GRID",
    "TILE_OVERLAP",
    "Tile",
    "false_hands",
    "merge_hands",
    "tile_grid",
    "measure_tiled",
    "tiled_hands",
    "found_zoomed",
    "zoom_box",
    "zoom_frame",
    "MediaPipeModels",
    "MediaPipeOutput",
    "RealismReport",
    "RealismUnavailable",
    "Share",
    "angle_deg",
    "box_iou",
    "evaluate",
    "format_report",
    "head_in_view",
    "head_pixel",
    "image_angle_deg",
    "landmark_box",
    "lift",
    "load_mediapipe",
    "measure_frame",
    "summarise",
]
