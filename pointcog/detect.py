"""Hand and human detection from the RGB image (thesis 2.3.1): two small CenterNets and box refiners, run with onnxruntime.

Why not the thesis's YOLOv4 at 416x416: on one CPU core and a budget of about 15 ms it is out of reach,
and at 416 px a hand 4.5 m away (about 12 pixels wide in the 640x480 Kinect image) shrinks to 8 pixels,
too small for a stride-32 head. A person, on the other hand, is large at every distance. So the detector is
a cascade of small fully-convolutional CenterNet-style networks (heatmap of object centres + sub-cell
offset + log box size, 3x3 max-pool peak picking instead of NMS), built from depthwise-separable
convolutions with a small top-down path back to stride 4:

1. ``human`` net: the whole frame downscaled 4x to 160x120 (padded to 160x128), output stride 4, one
   class; stride-32 context for large, often cut-off, bodies.
2. ``hand`` net: for each detected human, a square crop around the human's box (padded, so an extended
   arm stays inside) resampled to the net's input side (read from its ONNX file), output stride 4, one
   class: the gesturing hand; its head is depthwise-separable. The crop is never smaller than 96 source
   pixels, so far people are seen at about native resolution and a 12-pixel hand stays about 3 heatmap
   cells wide. If no human is found, the hand net runs once on the whole frame (a 640x640 square), so a
   hand seen without its body (very close range) is still found.
3. ``hand_refine`` net (optional: used when the models folder lists it): each hand candidate is looked at
   again on a square of twice its longer side (at least 24 px) resampled to the net's input side, so a far
   hand is magnified and a close one is seen whole with its surroundings. It outputs P(this is the
   gesturing hand) and corrections of the four box edges (in crop units), averaged with its mirrored crop;
   the box takes the correction, the score becomes score^(1-w) * P^w (``refine_weight``), and boxes are
   suppressed again. ``refine_passes`` 2 runs it once more around where the first pass moved the box,
   moving it by ``refine_step`` of the new regression (iterative regression for boxes the first pass left
   off by more than it could see); the score keeps the first pass's P. Why: the one-shot hand net finds
   nearly every hand, but most of its remaining errors are boxes in the right place with the wrong extent
   and confident boxes on the other hand or skin-coloured clutter, which a look at the candidate's own
   scale fixes better than a bigger first stage would (Cascade R-CNN's idea on a CPU budget). Trained by
   ``pointcog train refiner`` on the first stage's own candidates (:mod:`pointcog.train.refine`).
4. ``human_refine`` net (optional, when listed; the same net): each of up to ``human_candidates`` human
   candidates is looked at on a square of 1.3x its longer side (at least 48 px), mirrored, before the hand
   crops are cut from the human boxes; score^(1-w) * P(human)^w (``human_refine_weight``), then NMS and
   the best ``max_humans`` kept. Why: at 160x120 a lamp looks like a standing body, and a person cut off
   by the image border (at close range often only the pointing arm is in view) gets a box of the wrong
   extent. The hand crops are cut from the human boxes, so the human stage and the hand refiner are
   trained as a pair.

Decoding: both nets also see their input mirrored, in the same onnxruntime call, and the heatmaps and box
sizes are averaged (``flip_*``); a box's centre and size are the heat-weighted average of the regressions
in the 3x3 cells around its peak (``box_window``), not the peak cell's alone; a hand's score is weighted by
the score of the human whose crop it came from (``hand_human_weight``).

Only the gesturing hand is labelled in training; the other hand is a negative, so when both are visible
the gesturing one scores higher (with the "relaxed" gesture both arms hang alike and the label is a coin
toss). Inputs are normalised through a 256-entry lookup table per channel (``cv2.LUT`` into the batch,
mirrored by ``cv2.flip``), bit-identical to the arithmetic and faster. The ONNX sessions are created once
per :class:`Detector` (``threads`` sets onnxruntime's intra-op thread count). The four nets hold about
0.6 M parameters (about 2.3 MB of ONNX); their held-out figures and latency are in
``assets/models/manifest.json``, how they got there in docs/experiment-log.md. Blank, black, 1x1 or NaN
images give an empty :class:`Detections` with a reason, never an exception.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import cv2
import numpy as np
from numpy.typing import ArrayLike

from pointcog.stage import StageResult, Stopwatch
from pointcog.types import INSTANCE_IDS, RGBDFrame

if TYPE_CHECKING:
    from pointcog.models import OnnxSession

Box = tuple[float, float, float, float]
CLASSES = ("hand", "human")

HUMAN_INPUT = (160, 128)  # (W, H) of the human net; the 640x480 frame is scaled to 160x120 and padded
HUMAN_SCALE = 4.0  # frame pixels per human-net input pixel
HAND_INPUT = 192  # default side of the hand net's square input (a model's own input size, read from its ONNX file, wins)
STRIDE = 4  # output stride of both nets
CROP_PAD = 0.12  # crop margin around a human box, as a fraction of its longer side, each side
MIN_CROP = 96.0  # smallest crop side in frame pixels (never upsample more than 2x)
REFINE_INPUT = 64  # default side of a box refiner's square input (a model's own input size, read from its ONNX file, wins)
REFINE_SCALE = 2.0  # the refiner's crop: this many times a candidate box's longer side, centred on it
REFINE_MIN = 24.0  # smallest refiner crop side in frame pixels
REFINE_GAIN = 4.0  # the refiner regresses (truth - candidate) edges in crop units times this
HUMAN_REFINE_SCALE = 1.3  # the human refiner's crop: this many times a candidate's longer side (a body fills it)
HUMAN_REFINE_MIN = 48.0
#: Each refiner's crop, (scale x a candidate's longer side, smallest side in frame pixels): run time and training
REFINE_SQUARES = {"hand": (REFINE_SCALE, REFINE_MIN), "human": (HUMAN_REFINE_SCALE, HUMAN_REFINE_MIN)}
MEAN = np.array([0.45, 0.45, 0.45], np.float32)
STD = np.array([0.25, 0.25, 0.25], np.float32)


@dataclass(frozen=True)
class DetectorConfig:
    """Thresholds and limits. The thresholds gate what :meth:`Detector.run` returns (evaluations lower
    them to draw the whole precision-recall curve)."""

    human_threshold: float = 0.25
    #: A hand is returned when its final score (after the human weighting and the refiner) is at least this.
    hand_threshold: float = 0.3
    #: Heatmap peaks at least this become the candidates the refiner re-scores (a threshold of the first stage:
    #: a lower ``hand_threshold`` alone returns no weaker peaks), so a foreshortened hand the hand net scores
    #: 0.2-0.3 can pass once the refiner sees it (chosen on dev sets: docs/experiment-log.md, Detector).
    hand_candidate_threshold: float = 0.2
    max_humans: int = 2
    max_hands: int = 3
    #: Boxes of a class overlapping a better one more than this are dropped. Chosen on the dev sets (2,400
    #: frames, session 10's models): 0.5 / 0.6 / 0.7 / 0.8 give human AP50 0.977 / 0.985 / 0.985 / 0.975 and
    #: hand 0.938 / 0.940 / 0.938 / 0.936: at 0.5 a right body box was often suppressed by a wrong-extent one.
    nms_iou: float = 0.6
    #: Test-time mirroring: each net also sees its input flipped left-right (in the same batch), heatmaps and
    #: box sizes are averaged with the mirrored output (both nets were trained with flips).
    flip_human: bool = True
    flip_hand: bool = True
    #: Box decoding: centre and size averaged over the cells within this radius of a peak, weighted by
    #: heat ** box_power (0: the peak cell's own regression, as in CenterNet).
    box_window: int = 1
    box_power: float = 2.0
    #: A hand's score is multiplied by (1 - w + w * the score of the human whose crop it was found in) (0: off).
    hand_human_weight: float = 0.5
    #: Second stage (``hand_refine`` model, when the models folder has one): each hand candidate's box is
    #: replaced by the refiner's regression and its score becomes score ** (1 - w) * P(hand) ** w (0: off).
    refine_weight: float = 0.3  # chosen on validation splits (0.3 > 0.5 > 0.7 > 1; held-out-sampler dev sets agree)
    #: How far the box moves towards the refiner's regression (1: all the way, 0: the box is kept).
    refine_box: float = 1.0
    #: Hand refiner passes: after the first, each box is re-cropped where it moved to and moved again by
    #: ``refine_step`` x the new regression. Chosen on the dev sets (2,400 frames, session 11's models):
    #: hand AP50 one pass 0.9489; two passes at step 0.3 / 0.5 / 0.7 / 1.0: 0.9496 / 0.9509 / 0.9493 / 0.9484;
    #: three at 0.5: 0.9504. One more refiner batch a frame.
    refine_passes: int = 2
    refine_step: float = 0.5
    #: Second stage for humans (``human_refine`` model, when listed): the same on each human candidate, before
    #: the hand crops are cut from the human boxes; ``human_candidates`` are refined, ``max_humans`` kept.
    human_refine_weight: float = 0.5
    human_candidates: int = 4
    threads: int = 1

    def __post_init__(self) -> None:
        if not isinstance(self.refine_passes, int) or self.refine_passes < 1:
            raise ValueError(
                f"DetectorConfig.refine_passes = {self.refine_passes!r}: use a whole number, at least 1 "
                "(1: one refiner pass; turn the refiner off with refine_weight=0)"
            )


@dataclass(frozen=True, kw_only=True)
class Detections(StageResult):
    """Boxes (N,4) xyxy frame pixels, scores (N,) and class names, best first within each class."""

    boxes: np.ndarray = field(default_factory=lambda: np.zeros((0, 4), np.float32))
    scores: np.ndarray = field(default_factory=lambda: np.zeros((0,), np.float32))
    classes: tuple[str, ...] = ()

    def of(self, cls: str) -> tuple[np.ndarray, np.ndarray]:
        """(boxes, scores) of one class, best first."""
        idx = [i for i, c in enumerate(self.classes) if c == cls]
        idx.sort(key=lambda i: -float(self.scores[i]))
        return self.boxes[idx].reshape(-1, 4), self.scores[idx]

    def best(self, cls: str) -> Box | None:
        """The highest-scoring box of ``cls`` ("hand" or "human"), or None."""
        boxes, _ = self.of(cls)
        if len(boxes) == 0:
            return None
        x0, y0, x1, y1 = (float(v) for v in boxes[0])
        return x0, y0, x1, y1

    def best_score(self, cls: str) -> float:
        _, scores = self.of(cls)
        return 0.0 if len(scores) == 0 else float(scores[0])

    def hand_and_person(self, k: int = 0) -> tuple[Box | None, Box | None]:
        """(the ``k``-th best hand, the person it belongs to): the best-scoring human box that holds the hand box's
        centre, else the best human box. With several people in view the best human may be someone else, whose box
        would put the pointing person's centre (the direction stage's) in the wrong place."""
        hands, _ = self.of("hand")
        humans, _ = self.of("human")
        if k >= len(hands):
            return None, self.best("human")
        hx0, hy0, hx1, hy1 = (float(v) for v in hands[k])
        hand = (hx0, hy0, hx1, hy1)
        if len(humans) == 0:
            return hand, None
        cx, cy = (hx0 + hx1) / 2.0, (hy0 + hy1) / 2.0
        holds = (humans[:, 0] <= cx) & (cx <= humans[:, 2]) & (humans[:, 1] <= cy) & (cy <= humans[:, 3])
        x0, y0, x1, y1 = (float(v) for v in humans[int(np.argmax(holds)) if holds.any() else 0])
        return hand, (x0, y0, x1, y1)


def _empty(reason: str, ms: float = 0.0) -> Detections:
    return Detections(found=False, reason=reason, ms=ms)


# --------------------------------------------------------------------------- geometry shared with training


def human_input(rgb: np.ndarray) -> np.ndarray:
    """(1,3,128,160) float32 network input from a 640x480 RGB frame (other sizes are scaled to 640 wide)."""
    return normalise(human_canvas(rgb))[None]


def human_canvas(rgb: np.ndarray) -> np.ndarray:
    """The human net's 160x128 uint8 RGB input: the frame scaled to 160 wide (area filter), padded below."""
    h, w = rgb.shape[:2]
    s = HUMAN_INPUT[0] / w
    small = cv2.resize(rgb, (HUMAN_INPUT[0], max(1, min(HUMAN_INPUT[1], round(h * s)))), interpolation=cv2.INTER_AREA)
    canvas = np.zeros((HUMAN_INPUT[1], HUMAN_INPUT[0], 3), np.uint8)
    canvas[: small.shape[0]] = small
    return canvas


#: per channel, uint8 value -> normalised float32: the same arithmetic as :func:`normalise`'s float path, same bits
_NORMALISED = np.ascontiguousarray(((np.arange(256, dtype=np.float32)[:, None] / 255.0 - MEAN) / STD).T)


def normalise(img: np.ndarray) -> np.ndarray:
    """HxWx3 RGB -> 3xHxW float32, as the nets were trained ((x / 255 - MEAN) / STD)."""
    if img.dtype == np.uint8 and img.ndim == 3:
        return mirrored_batch([img], False)[0]
    x = (img.astype(np.float32) / 255.0 - MEAN) / STD
    return np.ascontiguousarray(x.transpose(2, 0, 1))


def mirrored_batch(crops: list[np.ndarray], flip: bool) -> np.ndarray:
    """Net input (n, 3, H, W) float32 from n uint8 HxWx3 crops of one size, with ``flip`` followed by their
    n mirror images (2n). Each channel plane goes through a 256-entry lookup table (``cv2.LUT``) straight
    into the output and is mirrored there by ``cv2.flip``: the same bits as :func:`normalise`'s arithmetic,
    about 2.5x faster than it plus a numpy flip (Detector.run as a whole: benchmarks/detect_ab.py)."""
    n = len(crops)
    h, w = crops[0].shape[:2]
    out = np.empty((2 * n if flip else n, 3, h, w), np.float32)
    for i, crop in enumerate(crops):
        for ch, plane in enumerate(cv2.split(np.ascontiguousarray(crop))):
            cv2.LUT(plane, _NORMALISED[ch], dst=out[i, ch])
            if flip:
                cv2.flip(out[i, ch], 1, dst=out[n + i, ch])
    return out


def crop_square(box: Box, image_w: int = 640, image_h: int = 480) -> tuple[float, float, float]:
    """The hand net's crop around a human box: (x0, y0, side) in frame pixels."""
    x0, y0, x1, y1 = (float(v) for v in box)
    side = max(x1 - x0, y1 - y0) * (1.0 + 2.0 * CROP_PAD)
    side = max(side, MIN_CROP)
    cx, cy = (x0 + x1) / 2.0, (y0 + y1) / 2.0
    return cx - side / 2.0, cy - side / 2.0, side


def whole_frame_square(image_w: int, image_h: int) -> tuple[float, float, float]:
    side = float(max(image_w, image_h))
    return (image_w - side) / 2.0, (image_h - side) / 2.0, side


def warp_crop(rgb: np.ndarray, x0: float, y0: float, side: float, size: int = HAND_INPUT, nearest: bool = False) -> np.ndarray:
    """The square (x0, y0, side) of ``rgb`` resampled to size x size (black outside the image); ``nearest``
    for label images (masks)."""
    s = size / side
    M = np.array([[s, 0.0, -x0 * s], [0.0, s, -y0 * s]], np.float32)
    interp = cv2.INTER_NEAREST if nearest else (cv2.INTER_AREA if s < 1.0 else cv2.INTER_LINEAR)
    return cv2.warpAffine(rgb, M, (size, size), flags=interp, borderMode=cv2.BORDER_CONSTANT, borderValue=(0, 0, 0))


def refine_square(box: Box, scale: float = REFINE_SCALE, min_side: float = REFINE_MIN) -> tuple[float, float, float]:
    """A box refiner's crop around a candidate box: (x0, y0, side) in frame pixels (defaults: the hand's)."""
    x0, y0, x1, y1 = (float(v) for v in box)
    side = max(min_side, scale * max(x1 - x0, y1 - y0))
    return (x0 + x1) / 2 - side / 2, (y0 + y1) / 2 - side / 2, side


def to_crop(box: Box | np.ndarray, square: tuple[float, float, float]) -> np.ndarray:
    """A frame box in the crop's unit coordinates (0..1 across the square)."""
    x0, y0, side = square
    return (np.asarray(box, np.float64).reshape(4) - np.array([x0, y0, x0, y0])) / side


def mirror_edges(d: np.ndarray) -> np.ndarray:
    """Edge deltas (..., 4) [d_x0, d_y0, d_x1, d_y1] of a left-right mirrored crop, seen in the unmirrored one
    (and back: the map is its own inverse)."""
    d = np.asarray(d)
    return np.stack([-d[..., 2], d[..., 1], -d[..., 0], d[..., 3]], axis=-1)


def refine_outputs(out: np.ndarray, n: int, flip: bool) -> tuple[np.ndarray, np.ndarray]:
    """Refiner outputs (n or 2n, 5) [logit, d_x0, d_y0, d_x1, d_y1] -> (P(hand) (n,), edge deltas (n,4) in
    crop units); with ``flip`` the second n rows are the mirrored crops (their x deltas mirrored back)."""
    out = np.asarray(out, np.float64).reshape(-1, 5)
    logit, d = out[:n, 0], out[:n, 1:] / REFINE_GAIN
    if flip:
        d = (d + mirror_edges(out[n : 2 * n, 1:] / REFINE_GAIN)) / 2
        logit = (logit + out[n : 2 * n, 0]) / 2
    return 1.0 / (1.0 + np.exp(-logit)), d


def input_side(session: OnnxSession, default: int) -> int:
    """Side of a net's square input as its ONNX file declares it (``default`` when the file leaves it open)."""
    side = session.get_inputs()[0].shape[-1]
    return int(side) if isinstance(side, int) and side > 0 else default


def input_channels(session: OnnxSession) -> int:
    """Channels of a net's (N, C, H, W) input as its ONNX file declares them (3: RGB; 4: RGB plus a depth
    plane); 3 when the file leaves them open."""
    shape = list(getattr(session.get_inputs()[0], "shape", []) or [])
    c = shape[1] if len(shape) == 4 else None
    return int(c) if isinstance(c, int) and c > 0 else 3


def refine_depth_plane(depth: np.ndarray, box: Box | np.ndarray, square: tuple[float, float, float], size: int) -> np.ndarray:
    """An RGB-D refiner's depth plane (size x size, float32) for one candidate: the registered depth (metres) on
    the candidate's square, nearest-neighbour, relative to the median depth inside the box
    (:func:`pointcog.gesture.depth_channel`: 0.1 m units, clipped, no reading counted as far)."""
    from pointcog.gesture import depth_channel, hand_depth

    d = warp_crop(np.asarray(depth, np.float32), *square, size=size, nearest=True)
    x0, y0, x1, y1 = (float(v) for v in np.asarray(box).reshape(4))
    return depth_channel(d, hand_depth(depth, (x0, y0, x1, y1)))


def with_depth(batch: np.ndarray, planes: np.ndarray, mirrored: bool = True) -> np.ndarray:
    """An RGB batch (n or, ``mirrored``, 2n of :func:`mirrored_batch`, 3, s, s) with the n depth planes (and
    their mirror images) as a fourth channel."""
    both = np.concatenate([planes, planes[:, :, ::-1]]) if mirrored else planes
    return np.ascontiguousarray(np.concatenate([batch, both[:, None].astype(np.float32)], axis=1))


def refine_boxes(
    session: OnnxSession,
    rgb: np.ndarray,
    boxes: np.ndarray,
    scores: np.ndarray,
    weight: float,
    box_gain: float,
    scale: float,
    min_side: float,
    passes: int = 1,
    step: float = 0.5,
    depth: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """A refiner net on candidate boxes (n,4): each box's square (``scale`` x its longer side, at least
    ``min_side``, resampled to the net's input side) and its mirror image in one batch; boxes moved by
    ``box_gain`` x the regressed edge deltas, scores fused as score ** (1 - weight) * P ** weight.
    A net of four input channels also gets each square's depth plane (:func:`refine_depth_plane`) from
    ``depth`` (metres, registered to ``rgb``), which it then needs.

    ``passes`` > 1: the net runs again on squares re-cut around the moved boxes, and each later pass moves
    them ``step`` x its own deltas (iterative regression: a box that was far off is seen centred the second
    time); the score keeps the first pass's P, the one the weight was chosen for."""
    size = input_side(session, REFINE_INPUT)
    name = session.get_inputs()[0].name
    rgbd = input_channels(session) == 4
    if rgbd and depth is None:
        raise ValueError("this refiner takes RGB-D: pass the frame's depth image")

    def look(b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """P and the edge deltas in frame pixels for boxes ``b``, from the squares cut around them."""
        sq = np.array([refine_square(tuple(x), scale, min_side) for x in b], np.float64).reshape(-1, 3)
        batch = mirrored_batch([warp_crop(rgb, x0, y0, side, size=size) for x0, y0, side in sq], True)
        if rgbd:
            assert depth is not None
            batch = with_depth(batch, np.stack([refine_depth_plane(depth, x, tuple(q), size) for x, q in zip(b, sq)]))
        p, d = refine_outputs(session.run(None, {name: batch})[0], len(b), True)
        return p, d * sq[:, 2:3]

    p, d = look(np.asarray(boxes, np.float64))
    moved = boxes + box_gain * d
    for _ in range(passes - 1):
        moved = moved + step * look(moved)[1]
    fused = np.power(np.maximum(scores, 1e-9), 1.0 - weight) * np.power(np.maximum(p, 1e-9), weight)
    return moved.astype(np.float32), fused.astype(np.float32)


def decode(out: np.ndarray, threshold: float, k: int, window: int = 0, power: float = 2.0) -> tuple[np.ndarray, np.ndarray]:
    """CenterNet output (5,H,W): [heat, off_x, off_y, log_w, log_h] -> boxes (n,4) in input pixels, scores (n,).

    Peaks are the 3x3 local maxima of the heatmap. ``window`` > 0: each peak's centre and log size are
    the average over the (2 window + 1)^2 cells around it, weighted by heat ** ``power`` (each cell
    votes with its own offset and size), instead of the peak cell's alone: less noisy boxes for small hands.
    """
    heat = np.ascontiguousarray(out[0], dtype=np.float32)
    peaks = (heat >= cv2.dilate(heat, np.ones((3, 3), np.uint8))) & (heat >= threshold)
    ys, xs = np.nonzero(peaks)
    if len(ys) == 0:
        return np.zeros((0, 4), np.float32), np.zeros((0,), np.float32)
    scores = heat[ys, xs]
    order = np.argsort(-scores)[:k]
    ys, xs, scores = ys[order], xs[order], scores[order]
    if window > 0:
        H, W = heat.shape
        d = np.arange(-window, window + 1)
        ry, rx = ys[:, None, None] + d[None, :, None], xs[:, None, None] + d[None, None, :]  # (n, 2w+1, 1), (n, 1, 2w+1)
        gy, gx = np.clip(ry, 0, H - 1), np.clip(rx, 0, W - 1)
        patch = out[:, gy, gx].astype(np.float64)  # (5, n, 2w+1, 2w+1): every map at once
        inside = (ry >= 0) & (ry < H) & (rx >= 0) & (rx < W)
        wgt = patch[0] ** power * inside
        wgt /= np.maximum(wgt.sum(axis=(1, 2), keepdims=True), 1e-12)
        patch[1] += gx
        patch[2] += gy
        patch[3:] = np.clip(patch[3:], -3.0, 7.0)
        cx, cy, lw, lh = (patch[1:] * wgt).sum(axis=(2, 3))
        cx, cy, w, h = cx * STRIDE, cy * STRIDE, np.exp(lw), np.exp(lh)
    else:
        cx = (xs + out[1, ys, xs]) * STRIDE
        cy = (ys + out[2, ys, xs]) * STRIDE
        w = np.exp(np.clip(out[3, ys, xs], -3.0, 7.0))
        h = np.exp(np.clip(out[4, ys, xs], -3.0, 7.0))
    boxes = np.stack([cx - w / 2, cy - h / 2, cx + w / 2, cy + h / 2], axis=1).astype(np.float32)
    return boxes, scores.astype(np.float32)


def flip_average(out: np.ndarray, n: int) -> np.ndarray:
    """Outputs (2n,5,H,W) of n inputs followed by their mirror images -> (n,5,H,W): heat and log sizes
    averaged with the mirrored maps flipped back; offsets from the unmirrored pass (the stride grid is
    symmetric when the input width is a multiple of the stride)."""
    a, b = out[:n], out[n:, :, :, ::-1]
    res = a.copy()
    for c in (0, 3, 4):
        res[:, c] = (a[:, c] + b[:, c]) / 2
    return res


def iou(a: ArrayLike, b: ArrayLike) -> np.ndarray:
    """IoU of every box in a (n,4) with every box in b (m,4)."""
    a, b = np.asarray(a, np.float64).reshape(-1, 4), np.asarray(b, np.float64).reshape(-1, 4)
    x0 = np.maximum(a[:, None, 0], b[None, :, 0])
    y0 = np.maximum(a[:, None, 1], b[None, :, 1])
    x1 = np.minimum(a[:, None, 2], b[None, :, 2])
    y1 = np.minimum(a[:, None, 3], b[None, :, 3])
    inter = np.clip(x1 - x0, 0, None) * np.clip(y1 - y0, 0, None)
    area = lambda r: (r[:, 2] - r[:, 0]) * (r[:, 3] - r[:, 1])  # noqa: E731
    return inter / np.maximum(area(a)[:, None] + area(b)[None, :] - inter, 1e-9)


def nms(boxes: np.ndarray, scores: np.ndarray, thr: float) -> list[int]:
    order = list(np.argsort(-scores))
    keep: list[int] = []
    while order:
        i = order.pop(0)
        keep.append(i)
        if order:
            ious = iou(boxes[i], boxes[order])[0]
            order = [j for j, v in zip(order, ious) if v < thr]
    return keep


def _clip(boxes: np.ndarray, w: int, h: int) -> np.ndarray:
    return np.minimum(np.maximum(boxes, 0), np.array([w, h, w, h], boxes.dtype))


def _clip_and_suppress(boxes: np.ndarray, scores: np.ndarray, w: int, h: int, nms_iou: float) -> tuple[np.ndarray, np.ndarray]:
    """Boxes clipped to the image, those under a pixel wide or high dropped, then NMS (best first)."""
    boxes = _clip(boxes.reshape(-1, 4), w, h)
    valid = (boxes[:, 2] - boxes[:, 0] >= 1) & (boxes[:, 3] - boxes[:, 1] >= 1)
    boxes, scores = boxes[valid], scores[valid]
    keep = nms(boxes, scores, nms_iou) if len(boxes) else []
    return boxes[keep].reshape(-1, 4), scores[keep]


def frame_problem(rgb: object) -> str:
    """Why an image cannot be searched ('' when it can)."""
    if not isinstance(rgb, np.ndarray):
        return "no image"
    if rgb.ndim != 3 or rgb.shape[2] != 3:
        return f"not an HxWx3 RGB image (shape {rgb.shape})"
    if rgb.shape[0] < 16 or rgb.shape[1] < 16:
        return f"image too small ({rgb.shape[1]}x{rgb.shape[0]})"
    if rgb.dtype != np.uint8 and not np.all(np.isfinite(rgb)):
        return "image has NaN or infinite values"
    if int(rgb.max()) - int(rgb.min()) < 4 if rgb.dtype == np.uint8 else float(np.ptp(rgb)) < 4:
        return "blank image (no contrast)"
    return ""


def depth_problem(depth: object, rgb: np.ndarray) -> str:
    """Why a depth image cannot go with ``rgb`` ('' when it can, or when there is none)."""
    if depth is None:
        return ""
    if not isinstance(depth, np.ndarray) or depth.shape != rgb.shape[:2]:
        return f"depth image of shape {getattr(depth, 'shape', None)} does not match the RGB image {rgb.shape[:2]}"
    return ""


class Detector:
    """The two ONNX nets with their sessions (created once). ``Detector.load()`` reads the shipped models."""

    def __init__(
        self,
        human_session: OnnxSession,
        hand_session: OnnxSession,
        config: DetectorConfig = DetectorConfig(),
        refine_session: OnnxSession | None = None,
        human_refine_session: OnnxSession | None = None,
        refine_rgbd_session: OnnxSession | None = None,
        human_refine_rgbd_session: OnnxSession | None = None,
    ) -> None:
        self.human = human_session
        self.hand = hand_session
        self.refine = refine_session
        self.human_refine = human_refine_session
        #: the RGB-D refiners, used in place of ``refine`` / ``human_refine`` when a frame comes with its depth
        self.refine_rgbd = refine_rgbd_session
        self.human_refine_rgbd = human_refine_rgbd_session
        self.config = config
        self._human_in = human_session.get_inputs()[0].name
        self._hand_in = hand_session.get_inputs()[0].name
        #: side of the hand net's square input: the crop resolution it was trained for
        self.hand_size = input_side(hand_session, HAND_INPUT)

    @classmethod
    def load(cls, models_dir: str | Path | None = None, config: DetectorConfig = DetectorConfig(), threads: int | None = None) -> Detector:
        from pointcog import models

        n = config.threads if threads is None else int(threads)
        if threads is not None:
            from dataclasses import replace

            config = replace(config, threads=n)
        optional = {
            k: models.session(k, models_dir, threads=n) if models.listed(k, models_dir) else None
            for k in ("hand_refine", "human_refine", "hand_refine_rgbd", "human_refine_rgbd")
        }
        return cls(
            models.session("human", models_dir, threads=n),
            models.session("hand", models_dir, threads=n),
            config,
            optional["hand_refine"],
            optional["human_refine"],
            optional["hand_refine_rgbd"],
            optional["human_refine_rgbd"],
        )

    def hand_refiner(self, depth: np.ndarray | None) -> OnnxSession | None:
        """The hand refiner for a frame: the RGB-D one where the frame has depth and the models have one."""
        if depth is not None and self.refine_rgbd is not None:
            return self.refine_rgbd
        return self.refine

    def human_refiner(self, depth: np.ndarray | None) -> OnnxSession | None:
        """The human refiner for a frame: the RGB-D one where the frame has depth and the models have one."""
        if depth is not None and self.human_refine_rgbd is not None:
            return self.human_refine_rgbd
        return self.human_refine

    def refine_hands(
        self, rgb: np.ndarray, boxes: np.ndarray, scores: np.ndarray, cfg: DetectorConfig, depth: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """The second stage on candidate hand boxes (n,4): regressed boxes and fused scores."""
        session = self.hand_refiner(depth)
        if session is None or cfg.refine_weight <= 0 or len(boxes) == 0:
            return boxes, scores
        return refine_boxes(
            session,
            rgb,
            boxes,
            scores,
            cfg.refine_weight,
            cfg.refine_box,
            *REFINE_SQUARES["hand"],
            passes=cfg.refine_passes,
            step=cfg.refine_step,
            depth=depth if session is self.refine_rgbd else None,
        )

    def refine_humans(
        self, rgb: np.ndarray, boxes: np.ndarray, scores: np.ndarray, cfg: DetectorConfig, depth: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """The second stage on candidate human boxes (n,4): regressed boxes and fused scores."""
        session = self.human_refiner(depth)
        if session is None or cfg.human_refine_weight <= 0 or len(boxes) == 0:
            return boxes, scores
        rgbd = depth if session is self.human_refine_rgbd else None
        return refine_boxes(session, rgb, boxes, scores, cfg.human_refine_weight, 1.0, *REFINE_SQUARES["human"], depth=rgbd)

    def run(self, rgb: np.ndarray, config: DetectorConfig | None = None, depth: np.ndarray | None = None) -> Detections:
        """Humans, then the gesturing hand inside each human's crop; never raises on a bad image. ``depth``
        (metres, registered to ``rgb``; optional) lets an RGB-D hand refiner, where the models have one,
        look at the candidates."""
        cfg = config or self.config
        with Stopwatch() as sw:
            problem = frame_problem(rgb) or depth_problem(depth, rgb)
            if problem:
                return _empty(problem)
            if rgb.dtype != np.uint8:
                rgb = np.clip(rgb, 0, 255).astype(np.uint8)
            rgb = np.ascontiguousarray(rgb)
            H, W = rgb.shape[:2]
            scale = W / HUMAN_INPUT[0]
            x = mirrored_batch([human_canvas(rgb)], cfg.flip_human)
            out = self.human.run(None, {self._human_in: x})[0]
            out = flip_average(out, 1)[0] if cfg.flip_human else out[0]
            two_stage_humans = self.human_refiner(depth) is not None and cfg.human_refine_weight > 0
            k = max(cfg.max_humans, cfg.human_candidates) if two_stage_humans else cfg.max_humans
            hb, hs = decode(out, cfg.human_threshold, k, cfg.box_window, cfg.box_power)
            hb, hs = _clip_and_suppress(hb * scale, hs, W, H, cfg.nms_iou)
            if two_stage_humans and len(hb):
                hb, hs = _clip_and_suppress(*self.refine_humans(rgb, hb, hs, cfg, depth), W, H, cfg.nms_iou)
            hb, hs = hb[: cfg.max_humans], hs[: cfg.max_humans]
            squares = [crop_square(tuple(b), W, H) for b in hb] or [whole_frame_square(W, H)]
            batch = mirrored_batch([warp_crop(rgb, *sq, size=self.hand_size) for sq in squares], cfg.flip_hand)
            hand_out = self.hand.run(None, {self._hand_in: batch})[0]
            if cfg.flip_hand:
                hand_out = flip_average(hand_out, len(squares))
            crop_human = hs.copy() if len(hb) else np.ones(1, np.float32)  # the human score behind each crop
            boxes, scores = [], []
            for sq, o, u in zip(squares, hand_out, crop_human):
                b, s = decode(o, cfg.hand_candidate_threshold, cfg.max_hands, cfg.box_window, cfg.box_power)
                if cfg.hand_human_weight > 0:
                    s = (s * (1.0 - cfg.hand_human_weight + cfg.hand_human_weight * float(u))).astype(np.float32)
                f = sq[2] / self.hand_size
                boxes.append(b * f + np.array([sq[0], sq[1], sq[0], sq[1]], np.float32))
                scores.append(s)
            ab = np.concatenate(boxes) if boxes else np.zeros((0, 4), np.float32)
            asc = np.concatenate(scores) if scores else np.zeros((0,), np.float32)
            ab, asc = _clip_and_suppress(ab, asc, W, H, cfg.nms_iou)
            if self.hand_refiner(depth) is not None and cfg.refine_weight > 0 and len(ab):
                ab, asc = _clip_and_suppress(*self.refine_hands(rgb, ab, asc, cfg, depth), W, H, cfg.nms_iou)
            keep = asc >= cfg.hand_threshold
            ab, asc = ab[keep][: cfg.max_hands], asc[keep][: cfg.max_hands]
        boxes_all = np.concatenate([ab, hb]).astype(np.float32).reshape(-1, 4)
        scores_all = np.concatenate([asc, hs]).astype(np.float32)
        classes = ("hand",) * len(ab) + ("human",) * len(hb)
        reason = "" if len(ab) else ("no hand found" if len(hb) else "no human or hand found")
        return Detections(found=bool(len(ab)), reason=reason, ms=sw.ms, boxes=boxes_all, scores=scores_all, classes=classes)

    __call__ = run


def run(frame: RGBDFrame | np.ndarray, detector: Detector | None = None) -> Detections:
    """Detect on an RGBDFrame (or an RGB array) with ``detector`` (default: the shipped models, loaded once)."""
    global _DEFAULT
    rgb = frame.rgb if isinstance(frame, RGBDFrame) else frame
    depth = frame.depth if isinstance(frame, RGBDFrame) else None
    if detector is None:
        if _DEFAULT is None:
            _DEFAULT = Detector.load()
        detector = _DEFAULT
    return detector.run(rgb, depth=depth)


_DEFAULT: Detector | None = None

__all__ = [
    "CLASSES",
    "Detections",
    "Detector",
    "DetectorConfig",
    "crop_square",
    "decode",
    "human_input",
    "iou",
    "normalise",
    "input_channels",
    "input_side",
    "mirror_edges",
    "refine_depth_plane",
    "refine_outputs",
    "refine_square",
    "run",
    "to_crop",
    "warp_crop",
    "whole_frame_square",
    "with_depth",
]


# --------------------------------------------------------------------------- evaluation (pointcog eval detect)


def mask_box(mask: np.ndarray | None, instance_id: int) -> Box | None:
    """xyxy box (pixel edges, like the truth boxes) of the pixels of ``instance_id`` in an instance mask, or None."""
    if mask is None:
        return None
    rows = np.flatnonzero((mask == instance_id).any(axis=1))
    if len(rows) == 0:
        return None
    cols = np.flatnonzero((mask[rows[0] : rows[-1] + 1] == instance_id).any(axis=0))
    return (float(cols[0]), float(rows[0]), float(cols[-1] + 1), float(rows[-1] + 1))


#: Hand boxes per frame the evaluation keeps (the run-time default keeps 3). COCO's protocol counts up to 100
#: per image; 10 is where the curve stops growing: held-out (seed 9119) hand AP50 0.9284 with 3, 0.9327 with
#: 6 or 10 or 20 (recall at IoU 0.5 0.946 -> 0.952).
EVAL_MAX_HANDS = 10


def eval_config(config: DetectorConfig, max_hands: int = EVAL_MAX_HANDS) -> DetectorConfig:
    """The evaluation's settings: thresholds low enough to draw the whole precision-recall curve, ``max_hands``."""
    from dataclasses import replace

    return replace(config, human_threshold=0.05, hand_threshold=0.02, hand_candidate_threshold=0.02, max_hands=max_hands)


def evaluate(samples, detector: Detector, log=None, max_hands: int = EVAL_MAX_HANDS, curves: bool = False) -> dict:
    """COCO-style AP at IoU 0.5 (pycocotools) per class and, for hands, per distance band; median ms per frame.

    ``samples`` are :class:`pointcog.data.Sample`; ground truth = their truth boxes. The detector runs with
    low thresholds and up to ``max_hands`` hand boxes per frame so that the whole precision-recall curve is
    measured (the time per frame is therefore that of the evaluation settings, above the run-time default's).

    Every visible person is a human, bystanders included (``people`` counts them).

    ``ap50`` is strict: only the gesturing hand is a hand, so a box on the person's other hand (or a bystander's)
    counts as a false positive. ``ap50_other_hand_ignored`` also reads the other hand's visible pixels from the
    instance mask and makes them (and the bystanders' hands) COCO ignore regions (``iscrowd``): a box on one
    counts neither for nor against. That is how COCO
    treats a real object left unlabelled, and it matters most where the "gesturing" hand is a label coin toss
    (the relaxed gesture: both arms hang alike). Both are reported; the issue's targets are read on ``ap50``.
    ``curves``: also ``pr50``, the strict precision at COCO's 101 recall points per class, overall and per band
    (for ``pointcog eval detect --plots``).
    """
    cfg = eval_config(detector.config, max_hands)
    images, anns, others, crowd, dets, ms = [], [], [], [], [], []
    people = 0
    bands: dict[str, list[int]] = {}  # distance band -> its image ids
    cat = {"hand": 1, "human": 2}

    def ann(image_id: int, category: int, box, crowd: int) -> dict:
        x0, y0, x1, y1 = (float(v) for v in box)
        return {
            "image_id": image_id,
            "category_id": category,
            "iscrowd": crowd,
            "bbox": [x0, y0, x1 - x0, y1 - y0],
            "area": (x1 - x0) * (y1 - y0),
        }

    for n, s in enumerate(samples):
        h, w = s.frame.rgb.shape[:2]
        image_id = int(s.index)
        images.append({"id": image_id, "width": int(w), "height": int(h)})
        bands.setdefault(str(s.truth.band), []).append(image_id)
        if s.truth.hand_box is not None:
            anns.append(ann(image_id, cat["hand"], s.truth.hand_box, 0))
        anns += [ann(image_id, cat["human"], box, 0) for box in s.truth.human_boxes]  # the bystanders are people too
        people += len(s.truth.human_boxes)
        other = mask_box(getattr(s, "mask", None), INSTANCE_IDS["other_hand"])
        if other is not None:
            others.append(ann(image_id, cat["hand"], other, 1))
        for b in s.truth.bystanders:  # their hands: not the gesturing hand, so as the other hand's
            crowd += [ann(image_id, cat["hand"], box, 1) for box in (b.hand_box, b.other_hand_box) if box is not None]
        r = detector.run(s.frame.rgb, cfg, depth=getattr(s.frame, "depth", None))
        ms.append(r.ms)
        for b, sc, c in zip(r.boxes, r.scores, r.classes):
            dets.append(
                {
                    "image_id": image_id,
                    "category_id": cat[c],
                    "score": float(sc),
                    "bbox": [float(b[0]), float(b[1]), float(b[2] - b[0]), float(b[3] - b[1])],
                }
            )
        if log is not None and (n + 1) % 100 == 0:
            log(f"  {n + 1} frames")
    strict = _Coco50(images, anns, dets)
    ignored = _Coco50(images, anns + others + crowd, dets)
    all_ids = [im["id"] for im in images]
    (hand_ap, hand_recall), (human_ap, human_recall) = strict.ap_recall50(1, all_ids), strict.ap_recall50(2, all_ids)
    extra = {}
    if curves:
        groups = {"all": all_ids, **dict(sorted(bands.items()))}
        extra["pr50"] = {name: {g: strict.precision50(c, ids) for g, ids in groups.items()} for name, c in cat.items()}
    return {
        **extra,
        "ap50": {"hand": hand_ap, "human": human_ap},
        "ap50_by_band": {
            b: {"hand": strict.ap_recall50(1, ids)[0], "human": strict.ap_recall50(2, ids)[0], "n": len(ids)}
            for b, ids in sorted(bands.items())
        },
        "recall50": {"hand": hand_recall, "human": human_recall},
        "ap50_other_hand_ignored": {
            "hand": ignored.ap_recall50(1, all_ids)[0],
            **{b: ignored.ap_recall50(1, ids)[0] for b, ids in sorted(bands.items())},
        },
        "frames_with_other_hand": len(others),
        "people": people,
        "ms_per_frame": float(np.median(ms)) if ms else None,
        "ms_p90": float(np.percentile(ms, 90)) if ms else None,
        "n_frames": len(images),
        "threads": detector.config.threads,
    }


class _Coco50:
    """pycocotools AP at IoU 0.5 over given images (one area range, 100 detections per image)."""

    def __init__(self, images: list[dict], anns: list[dict], dets: list[dict]) -> None:
        import contextlib
        import io

        from pycocotools.coco import COCO

        self.anns = [{**a, "id": i + 1} for i, a in enumerate(anns)]
        self.gt = COCO()
        self.gt.dataset = {
            "images": images,
            "annotations": self.anns,
            "categories": [{"id": 1, "name": "hand"}, {"id": 2, "name": "human"}],
        }
        with contextlib.redirect_stdout(io.StringIO()):
            self.gt.createIndex()
            self.dt = self.gt.loadRes(dets) if dets else None

    def precision50(self, cat_id: int, img_ids: list[int]) -> list[float] | None:
        """Precision at COCO's 101 recall points (0, 0.01, .., 1; 0 past the highest recall reached) of one
        category over ``img_ids``; None when no non-ignored object of it is there."""
        E = self._evaluated(cat_id, img_ids)
        if E is None:
            return None
        if E == "none detected":
            return [0.0] * 101
        return [round(max(float(v), 0.0), 4) for v in E.eval["precision"][0, :, 0, 0, 0]]

    def _evaluated(self, cat_id: int, img_ids: list[int]):
        """COCOeval at IoU 0.5 of one category over ``img_ids``, accumulated; None when no non-ignored object
        of it is there, "none detected" when nothing was detected at all."""
        import contextlib
        import io

        from pycocotools.cocoeval import COCOeval

        ids = set(img_ids)
        if not any(a["category_id"] == cat_id and not a["iscrowd"] and a["image_id"] in ids for a in self.anns):
            return None
        if self.dt is None:
            return "none detected"
        with contextlib.redirect_stdout(io.StringIO()):
            E = COCOeval(self.gt, self.dt, "bbox")
            E.params.catIds = [cat_id]
            E.params.imgIds = img_ids
            E.params.iouThrs = np.array([0.5])
            E.params.areaRng = [[0, 1e10]]
            E.params.areaRngLbl = ["all"]
            E.params.maxDets = [100]
            E.evaluate()
            E.accumulate()
        return E

    def ap_recall50(self, cat_id: int, img_ids: list[int]) -> tuple[float | None, float | None]:
        """(AP50, recall at IoU 0.5: the share of objects any box matches, the ceiling of AP50) of one category
        over ``img_ids``; (None, None) when no non-ignored object of it is there, (0, 0) when nothing was detected."""
        E = self._evaluated(cat_id, img_ids)
        if E is None:
            return None, None
        if E == "none detected":
            return 0.0, 0.0
        p = E.eval["precision"][0, :, 0, 0, 0]
        p = p[p > -1]
        return (float(p.mean()) if len(p) else 0.0), max(float(E.eval["recall"][0, 0, 0, 0]), 0.0)
