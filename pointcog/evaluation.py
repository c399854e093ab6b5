"""Evaluations of the geometric stages against ground truth, in the thesis's table layouts.

``eval_direction`` gives Table 2.7 (mean angle error, shares under 10/20/30 deg)
for every method side by side, overall and per band, and optionally the Table
2.8 parameter sweep; ``eval_target`` gives Tables 3.1-3.2 (success per method)
with the estimated or the true ray. Both take any iterable of samples with
``.frame``, ``.truth`` and ``.mask`` (``pointcog.data.Dataset`` gives these) and
return plain dicts with the keys docs/design.md lists for ``--json``.

Conventions: the error of a direction is the angle between the estimated and
the true unit vectors (camera frame). A frame with no estimate is a failure: it
counts against every "under" share and is left out of the mean (reported in
``failures``). A target choice is right when more than half of the chosen
candidate's pixels belong to the true target in the instance mask.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from pointcog import direction as direction_stage
from pointcog import objects as objects_stage
from pointcog import segment as segment_stage
from pointcog import target as target_stage
from pointcog.direction import DirectionConfig, ThesisConfig
from pointcog.files import atomic_write
from pointcog.objects import ObjectsConfig
from pointcog.pipeline import DEFAULT_DIRECTION
from pointcog.segment import OURS, THESIS, SegmentConfig
from pointcog.target import TargetConfig
from pointcog.types import BANDS, Intrinsics, Ray

THRESHOLDS_DEG = (10, 20, 30)
#: Table 2.8's parameter sets, read as ((N1, sigma1), (N2, sigma2)); the first is Table 2.2's default.
SWEEP = (((3, 2.0), (2, 2.0)), ((4, 3.0), (2, 2.0)), ((4, 3.0), (3, 3.0)))
#: The hand segmentation each direction method runs on by default: the thesis's (Table 2.2, its
#: size + nearness choice) for the thesis method and the PCA baseline, ours for ours.
SEGMENT_FOR_METHOD = {
    "thesis": THESIS,
    "pca": THESIS,
    "tip-line": THESIS,
    "arm-axis": OURS,
    "finger": OURS,
    "finger+": OURS,
    "learned": OURS,
    "fused": OURS,
}


def segment_config_for(method: str) -> SegmentConfig:
    """The default hand segmentation of a direction method (SEGMENT_FOR_METHOD; THESIS if unknown)."""
    return SEGMENT_FOR_METHOD.get(method, THESIS)


def angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    """Angle in degrees between two vectors."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    c = float(a @ b / (np.linalg.norm(a) * np.linalg.norm(b)))
    return math.degrees(math.acos(max(-1.0, min(1.0, c))))


def summarize(errors: Sequence[float | None]) -> dict[str, Any]:
    """Table 2.7 figures for a list of errors (None = no estimate)."""
    n = len(errors)
    got = np.array([e for e in errors if e is not None], dtype=np.float64)
    out: dict[str, Any] = {
        "n": n,
        "failures": n - len(got),
        "mean_deg": round(float(got.mean()), 3) if len(got) else None,
        "median_deg": round(float(np.median(got)), 3) if len(got) else None,
    }
    for t in THRESHOLDS_DEG:
        out[f"under_{t}"] = round(float((got < t).sum()) / n, 4) if n else None
    return out


@dataclass(frozen=True)
class DirectionRecord:
    """One frame's errors per method, for summaries and failure pictures."""

    index: int
    band: str | None
    errors: dict[str, float | None]


def _pointing(samples: Iterable[Any]) -> Iterable[Any]:
    for s in samples:
        t = s.truth
        if t.is_pointing and t.ray_camera is not None and t.hand_box is not None:
            yield s


def sample_boxes(s: Any, detector: Any = None) -> tuple[Any, Any]:
    """(hand box, human box) of a sample: its ground truth, or with ``detector`` (a :class:`pointcog.detect.Detector`)
    the best detected hand and its person's box (:meth:`Detections.hand_and_person`), as the pipeline takes them
    (None: nothing found)."""
    if detector is None:
        return s.truth.hand_box, s.truth.human_box
    det = detector.run(s.frame.rgb, depth=s.frame.depth)
    return det.hand_and_person()


def _segment_with_boxes(s: Any, segment_config: SegmentConfig, boxes: tuple[Any, Any]) -> tuple[Any, np.ndarray | None]:
    """The hand segment and the human centre of a sample, from (hand box, human box)."""
    hand_box, human_box = boxes
    seg = segment_stage.run(s.frame, hand_box, segment_config)
    centre = direction_stage.human_center(s.frame, human_box) if human_box is not None else None
    return seg, centre


def _direction(seg: Any, centre: np.ndarray | None, cfg: DirectionConfig) -> Ray | None:
    """The estimated ray, or None when the segment or the direction found nothing."""
    est = direction_stage.run(seg, centre, cfg) if seg.found else None
    return None if est is None else est.ray


def direction_records(
    samples: Iterable[Any],
    methods: Sequence[str],
    segment_config: SegmentConfig | None = None,
    configs: dict[str, DirectionConfig] | None = None,
    detector: Any = None,
) -> list[DirectionRecord]:
    """Segment each pointing frame once per segmentation in use (ground-truth boxes, or the boxes of
    ``detector``: a frame where it finds no hand has no estimate), then every method's direction error.
    segment_config None: each method's own (:func:`segment_config_for`)."""
    configs = configs if configs is not None else {m: DirectionConfig(method=m) for m in methods}
    seg_cfg = {name: segment_config or segment_config_for(cfg.method) for name, cfg in configs.items()}
    records = []
    for s in _pointing(samples):
        t = s.truth
        done: dict[SegmentConfig, tuple[Any, np.ndarray | None]] = {}
        errors: dict[str, float | None] = {}
        boxes = sample_boxes(s, detector)
        for name, cfg in configs.items():
            if seg_cfg[name] not in done:
                done[seg_cfg[name]] = _segment_with_boxes(s, seg_cfg[name], boxes)
            ray = _direction(*done[seg_cfg[name]], cfg)
            errors[name] = None if ray is None else angle_deg(ray.direction, t.ray_camera.direction)
        records.append(DirectionRecord(int(getattr(s, "index", t.frame_index)), t.band, errors))
    return records


def summarize_directions(records: Sequence[DirectionRecord]) -> dict[str, Any]:
    """The ``eval direction`` JSON: n, methods.<m>.{mean_deg, under_*, failures, bands.<band>...}."""
    methods = list(records[0].errors) if records else []
    out: dict[str, Any] = {"n": len(records), "methods": {}}
    for m in methods:
        entry = summarize([r.errors[m] for r in records])
        entry["bands"] = {b: summarize([r.errors[m] for r in records if r.band == b]) for b in BANDS}
        out["methods"][m] = entry
    return out


def eval_direction(
    samples: Iterable[Any],
    methods: Sequence[str] = direction_stage.METHODS,
    sweep: bool = False,
    segment_config: SegmentConfig | None = None,
    detector: Any = None,
) -> tuple[dict[str, Any], list[DirectionRecord]]:
    """Every method side by side (Table 2.7), plus the thesis parameter sweep (Table 2.8) when asked;
    hand and human boxes from the ground truth, or from ``detector``."""
    configs = {m: DirectionConfig(method=m) for m in methods}
    if sweep:
        for (n1, s1), (n2, s2) in SWEEP:
            configs[f"thesis(N1={n1},s1={s1:g};N2={n2},s2={s2:g})"] = DirectionConfig(
                method="thesis", thesis=ThesisConfig(n1=n1, sigma1=s1, n2=n2, sigma2=s2)
            )
    records = direction_records(samples, methods, segment_config, configs, detector=detector)
    summary = summarize_directions(records)
    summary["boxes"] = "truth" if detector is None else "detector"
    if sweep:
        summary["sweep"] = {k: summary["methods"].pop(k) for k in list(summary["methods"]) if k.startswith("thesis(")}
    return summary, records


# --------------------------------------------------------------------------- target selection


def chose_target(candidate: Any, mask: np.ndarray, target_instance: int) -> bool:
    """More than half of the candidate's pixels are the true target's in the instance mask."""
    px = np.asarray(candidate.pixels, dtype=np.int64)
    if len(px) == 0:
        return False
    return float((mask[px[:, 1], px[:, 0]] == target_instance).mean()) > 0.5


def eval_target(
    samples: Iterable[Any],
    ray: str = "estimated",
    methods: Sequence[str] = target_stage.METHODS,
    direction_method: str | None = None,
    objects_config: ObjectsConfig = ObjectsConfig(),
    segment_config: SegmentConfig | None = None,
    min_target_pixels: int = 200,
    detector: Any = None,
) -> dict[str, Any]:
    """Success per target method (Tables 3.1-3.2) with the ``estimated`` or the ``truth`` ray; the hand and
    human boxes (for the estimated ray and for leaving the person out of the objects) are the ground truth's,
    or with ``detector`` the detected ones (no hand found: counted in ``no_ray``).

    Frames whose target shows fewer than ``min_target_pixels`` pixels cannot be
    judged from the robot's view and are left out (counted in ``target_not_visible``,
    as the thesis left out MHRI frames it could not use). Every other pointing frame
    counts: no ray, no candidate, no choice or the wrong object is a miss.
    """
    if ray not in ("estimated", "truth"):
        raise ValueError(f"ray must be 'estimated' or 'truth', got {ray!r}")
    direction_method = direction_method or DEFAULT_DIRECTION
    segment_config = segment_config or segment_config_for(direction_method)
    wins = {m: 0 for m in methods}
    n = 0
    no_ray = no_candidates = not_visible = 0
    for s in _pointing(samples):
        t = s.truth
        target = t.object(t.target_id)
        if target.visible_pixels < min_target_pixels:
            not_visible += 1
            continue
        n += 1
        target_iid = target.instance_id
        boxes = sample_boxes(s, detector)
        if ray == "truth":
            r, p1, p2 = t.ray_camera, t.ray_camera.origin, None
        else:
            seg, centre = _segment_with_boxes(s, segment_config, boxes)
            est = direction_stage.run(seg, centre, DirectionConfig(method=direction_method)) if seg.found else None
            if est is None or est.ray is None:
                no_ray += 1
                continue
            r, p1, p2 = est.ray, est.p1, est.p2
        exclude = tuple(b for b in (boxes[1], boxes[0]) if b is not None)
        objs = objects_stage.run(s.frame, objects_config, exclude=exclude)
        if not objs.candidates:
            no_candidates += 1
            continue
        floor = target_stage.FloorView(objs.floor_plane, s.frame.depth, s.frame.intrinsics)
        for m in methods:
            sel = target_stage.run(r, objs.candidates, p1, p2, TargetConfig(method=m), floor)
            if sel.found and sel.index is not None and chose_target(objs.candidates[sel.index], s.mask, target_iid):
                wins[m] += 1
    return {
        "ray": ray,
        "boxes": "truth" if detector is None else "detector",
        "direction_method": direction_method if ray == "estimated" else None,
        "n": n,
        "target_not_visible": not_visible,
        "min_target_pixels": min_target_pixels,
        "no_ray": no_ray,
        "no_candidates": no_candidates,
        "methods": {m: {"success": round(wins[m] / n, 4) if n else None, "n": n} for m in methods},
    }


# --------------------------------------------------------------------------- pictures of failures


def draw_ray(image: np.ndarray, ray: Ray, intrinsics: Intrinsics, color: tuple[int, int, int], length: float = 2.0) -> None:
    """Draw a camera-frame ray (its first ``length`` metres in front of the camera) into an RGB image."""
    s = np.linspace(0.0, length, 40)
    pts = ray.origin + s[:, None] * ray.direction
    pts = pts[pts[:, 2] > 0.1]
    if len(pts) < 2:
        return
    uv = np.round(intrinsics.project(pts)).astype(np.int32).reshape(-1, 1, 2)
    cv2.polylines(image, [uv], False, color, 2, cv2.LINE_AA)


def _error_or(error: float | None, missing: float) -> float:
    """``error``, or ``missing`` for a frame the method gave no ray on (so it ranks among the worst)."""
    return missing if error is None else error


def write_direction_failures(
    samples_by_index: dict[int, Any], records: Sequence[DirectionRecord], method: str, out: str | Path, worst: int = 12
) -> list[Path]:
    """Overlays of the ``worst`` frames for ``method``: true ray red, estimated ray blue, hand box green."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    ranked = sorted(records, key=lambda r: -_error_or(r.errors[method], 360.0))[:worst]
    paths = []
    for r in ranked:
        s = samples_by_index[r.index]
        t = s.truth
        img = np.ascontiguousarray(s.frame.rgb.copy())
        x0, y0, x1, y1 = (int(round(v)) for v in t.hand_box)
        cv2.rectangle(img, (x0, y0), (x1 - 1, y1 - 1), (0, 220, 0), 1)
        draw_ray(img, t.ray_camera, s.frame.intrinsics, (255, 40, 40))
        ray = _direction(*_segment_with_boxes(s, segment_config_for(method), sample_boxes(s)), DirectionConfig(method=method))
        if ray is not None:
            draw_ray(img, ray, s.frame.intrinsics, (40, 120, 255))
        err = r.errors[method]
        label = f"{method}: {'no estimate' if err is None else f'{err:.1f} deg'}  band {r.band}"
        cv2.putText(img, label, (8, 20), cv2.FONT_HERSHEY_SIMPLEX, 0.55, (255, 255, 255), 2, cv2.LINE_AA)
        cv2.putText(img, label, (8, 20), cv2.FONT_HERSHEY_SIMPLEX, 0.55, (0, 0, 0), 1, cv2.LINE_AA)
        path = out / f"{method}_{r.index:06d}.png"
        atomic_write(path, cv2.imencode(".png", cv2.cvtColor(img, cv2.COLOR_RGB2BGR))[1].tobytes())  # imwrite fails silently
        paths.append(path)
    return paths


__all__ = [
    "SEGMENT_FOR_METHOD",
    "SWEEP",
    "THRESHOLDS_DEG",
    "segment_config_for",
    "DirectionRecord",
    "angle_deg",
    "chose_target",
    "direction_records",
    "draw_ray",
    "eval_direction",
    "eval_target",
    "summarize",
    "summarize_directions",
    "write_direction_failures",
]
