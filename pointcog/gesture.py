"""Pointing / non-pointing classification of the hand crop (thesis 2.3.2), a small CNN run with onnxruntime.

The thesis classifies the detected hand region with a small CNN with a normalisation
layer (Figure 2.3), trained with cross-entropy (Eq. 2.1). Ours: a square crop centred
on the hand box (side 1.6x its longer edge, at least 16 pixels, so the wrist is in view) resampled to 64x64,
a 3x3 conv stem and four depthwise-separable stages with batch normalisation, global
average pooling and one logistic output = P(pointing), averaged over the crop and its
mirror image (trained with flips). About 60 k parameters,
about a millisecond per crop on one thread.

A model with a 4-channel input (``pointcog train gesture --depth``; the shipped one) also takes the registered depth on the
same square (:func:`depth_crop`): metres relative to the hand box's median depth, in units of
:data:`DEPTH_UNIT`, so that a finger aimed at the camera stands out from the fist it resembles in colour.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from pointcog.detect import depth_problem, input_channels, mirrored_batch, refine_depth_plane, warp_crop, with_depth
from pointcog.stage import StageResult, Stopwatch

if TYPE_CHECKING:
    from pointcog.models import OnnxSession

Box = tuple[float, float, float, float]
INPUT = 64
CROP_SCALE = 1.6
MIN_SIDE = 16.0
DEPTH_UNIT = 0.1  # metres per unit of the depth channel
DEPTH_CLIP = 3.0  # the channel is clipped to +-this; no reading counts as far (+DEPTH_CLIP)


@dataclass(frozen=True, kw_only=True)
class GestureResult(StageResult):
    """``p_pointing`` in [0, 1]; ``is_pointing`` is p_pointing >= the classifier's threshold."""

    p_pointing: float = 0.0
    is_pointing: bool = False


def hand_square(hand_box: Box) -> tuple[float, float, float]:
    x0, y0, x1, y1 = (float(v) for v in hand_box)
    side = max(MIN_SIDE, CROP_SCALE * max(x1 - x0, y1 - y0))
    return (x0 + x1) / 2 - side / 2, (y0 + y1) / 2 - side / 2, side


def hand_crop(rgb: np.ndarray, hand_box: Box) -> np.ndarray:
    """The classifier's 64x64 RGB input for one hand box."""
    return warp_crop(rgb, *hand_square(hand_box), size=INPUT)


def hand_depth(depth: np.ndarray, hand_box: Box) -> float:
    """Median depth (metres) of the valid readings inside ``hand_box``; 0.0 when it has none."""
    x0, y0, x1, y1 = (int(round(float(v))) for v in hand_box)
    v = depth[max(0, y0) : max(0, y1 + 1), max(0, x0) : max(0, x1 + 1)]
    v = v[(v > 0) & np.isfinite(v)]
    return float(np.median(v)) if v.size else 0.0


def depth_channel(depth_crop_m: np.ndarray, reference_m: float) -> np.ndarray:
    """Depth crop (metres, 0 = no reading) -> the net's depth plane: (d - reference) / DEPTH_UNIT, clipped."""
    d = np.asarray(depth_crop_m, np.float32)
    with np.errstate(invalid="ignore"):
        out = np.clip((d - np.float32(reference_m)) / np.float32(DEPTH_UNIT), -DEPTH_CLIP, DEPTH_CLIP)
        out[~((d > 0) & np.isfinite(d))] = DEPTH_CLIP  # no reading (0, NaN or infinite) counts as far
    return out.astype(np.float32)


def depth_crop(depth: np.ndarray, hand_box: Box) -> np.ndarray:
    """The classifier's 64x64 depth plane for one hand box (nearest-neighbour, the square of :func:`hand_crop`)."""
    return refine_depth_plane(depth, hand_box, hand_square(hand_box), INPUT)


def _depth_problem(depth: object, rgb: np.ndarray) -> str:
    if depth is None:
        return "no depth image: this gesture model takes RGB-D (pass an RGBDFrame, not a bare RGB array)"
    return depth_problem(depth, rgb)


def _box_problem(rgb: object, hand_box: object) -> str:
    if not isinstance(rgb, np.ndarray) or rgb.ndim != 3 or rgb.shape[2] != 3 or min(rgb.shape[:2]) < 2:
        return "no usable RGB image"
    if hand_box is None:
        return "no hand box"
    try:
        b = np.asarray(hand_box, dtype=np.float64).reshape(4)
    except (TypeError, ValueError):
        return "hand box is not 4 numbers"
    if not np.all(np.isfinite(b)) or b[2] - b[0] < 1 or b[3] - b[1] < 1:
        return "hand box is empty or not finite"
    if b[2] <= 0 or b[3] <= 0 or b[0] >= rgb.shape[1] or b[1] >= rgb.shape[0]:
        return "hand box lies outside the image"
    if rgb.dtype != np.uint8 and not np.all(np.isfinite(rgb)):
        return "image has NaN or infinite values"
    return ""


def manifest_threshold(models_dir: str | Path | None = None) -> float:
    """The decision threshold on P(pointing) that the models folder's manifest lists with ``gesture`` (0.5 where
    it lists none, as for a freshly trained model); a listed value outside (0, 1) is a ModelError."""
    from pointcog import models

    value = models.load_manifest(models_dir).get("models", {}).get("gesture", {}).get("threshold", 0.5)
    if not isinstance(value, (int, float)) or isinstance(value, bool) or not 0.0 < float(value) < 1.0:
        path = models.models_dir(models_dir) / models.MANIFEST
        raise models.ModelError(path, f"models.gesture.threshold = {value!r}: use a number between 0 and 1")
    return float(value)


class GestureClassifier:
    """The ONNX classifier with its session (created once); ``GestureClassifier.load()`` reads the shipped model."""

    def __init__(self, session: OnnxSession, threshold: float = 0.5, flip: bool = True) -> None:
        self.session = session
        self.threshold = float(threshold)
        self.flip = bool(flip)  # average P(pointing) over the crop and its mirror image (training used both)
        self._in = session.get_inputs()[0].name
        #: input channels: 3 (RGB) or 4 (RGB plus the depth plane of :func:`depth_crop`)
        self.channels = input_channels(session)
        if self.channels not in (3, 4):
            raise ValueError(f"gesture model input has {self.channels} channels; expected 3 (RGB) or 4 (RGB-D)")

    @classmethod
    def load(
        cls, models_dir: str | Path | None = None, threads: int = 1, threshold: float | None = None, flip: bool = True
    ) -> GestureClassifier:
        """``threshold`` None: the one the manifest lists with the model (chosen on dev sets), else 0.5."""
        from pointcog import models

        session = models.session("gesture", models_dir, threads=threads)
        return cls(session, manifest_threshold(models_dir) if threshold is None else threshold, flip)

    @property
    def needs_depth(self) -> bool:
        """The model takes the depth plane as its fourth input channel."""
        return self.channels == 4

    def probabilities(self, rgb: np.ndarray, boxes: list[Box], depth: np.ndarray | None = None) -> np.ndarray:
        """P(pointing) for several hand boxes of one image, in one batch (``depth``, metres: for an RGB-D model)."""
        if not boxes:
            return np.zeros((0,), np.float32)
        batch = mirrored_batch([hand_crop(rgb, b) for b in boxes], self.flip)
        if self.needs_depth:
            if depth is None:
                raise ValueError("GestureClassifier.probabilities: this RGB-D gesture model needs the frame's depth image")
            batch = with_depth(batch, np.stack([depth_crop(depth, b) for b in boxes]), self.flip)
        p = self.session.run(None, {self._in: batch})[0].reshape(-1)
        return (p[: len(boxes)] + p[len(boxes) :]) / 2 if self.flip else p

    def run(self, frame: object, hand_box: Box | None) -> GestureResult:
        rgb = getattr(frame, "rgb", frame)
        with Stopwatch() as sw:
            problem = _box_problem(rgb, hand_box)
            # (an empty problem means an RGB array and a box: the last two tests only say so to the type checker)
            if problem or not isinstance(rgb, np.ndarray) or hand_box is None:
                return GestureResult(found=False, reason=problem)
            depth = getattr(frame, "depth", None) if self.needs_depth else None
            if self.needs_depth and (problem := _depth_problem(depth, rgb)):
                return GestureResult(found=False, reason=problem)
            if rgb.dtype != np.uint8:
                rgb = np.clip(rgb, 0, 255).astype(np.uint8)
            p = float(self.probabilities(rgb, [hand_box], depth)[0])
        return GestureResult(found=True, ms=sw.ms, p_pointing=p, is_pointing=p >= self.threshold)


_DEFAULT: GestureClassifier | None = None


def run(frame: object, hand_box: Box | None, classifier: GestureClassifier | None = None) -> GestureResult:
    """Classify the hand in ``hand_box`` of ``frame`` (an RGBDFrame, or an RGB array for an RGB model); default: the
    shipped model."""
    global _DEFAULT
    if classifier is None:
        if _DEFAULT is None:
            _DEFAULT = GestureClassifier.load()
        classifier = _DEFAULT
    return classifier.run(frame, hand_box)


__all__ = ["GestureClassifier", "GestureResult", "depth_crop", "hand_crop", "hand_square", "run"]


def evaluate(samples, classifier: GestureClassifier) -> dict:
    """Thesis Table 2.5: pointing / non-pointing / total accuracy per split, on ground-truth hand boxes."""
    import time

    acc: dict[str, dict[str, list[bool]]] = {}
    ms: list[float] = []
    for s in samples:
        if s.truth.hand_box is None:
            continue
        t0 = time.perf_counter()
        r = classifier.run(s.frame, s.truth.hand_box)
        ms.append((time.perf_counter() - t0) * 1e3)
        d = acc.setdefault(s.info.split, {"p": [], "n": []})
        d["p" if s.truth.is_pointing else "n"].append(r.is_pointing == s.truth.is_pointing)

    def frac(v: list[bool]) -> float | None:
        return None if not v else float(np.mean(v))

    splits = {}
    for name in ("train", "val", "test"):
        if name in acc:
            d = acc[name]
            splits[name] = {
                "pointing_acc": frac(d["p"]),
                "n_pointing": len(d["p"]),
                "non_pointing_acc": frac(d["n"]),
                "n_non_pointing": len(d["n"]),
                "total_acc": frac(d["p"] + d["n"]),
                "n": len(d["p"]) + len(d["n"]),
            }
    allv = [v for d in acc.values() for v in d["p"] + d["n"]]
    return {
        "splits": splits,
        "all": {"total_acc": frac(allv), "n": len(allv)},
        "threshold": classifier.threshold,  # the decision threshold these accuracies are at
        "ms_per_crop": float(np.median(ms)) if ms else None,
    }
