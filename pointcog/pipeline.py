"""The perception chain: from one RGB-D frame to the pointed object.

    (detect) hand/human boxes -> segment (2.3.3) -> direction (2.3.4) -> floor objects (3.3) -> target (Algorithm 1)

``Pipeline(config, detector).perceive(frame, hand_box, human_box)`` runs every stage and
returns a :class:`Perception` holding each stage's result, the stage where
nothing was found (if any) and the stage timings. The hand and human boxes come
from the caller (the ground truth in the evaluations, ``--boxes truth``) or, when
no hand box is given, from the pipeline's detector (``Pipeline(detector=Detector.load())``,
the shipped :class:`pointcog.detect.Detector`), timed as stage ``detect``. The
gesture, descriptor and memory stages are separate calls (the closed loop in
``sim.loop.episode`` makes them). Runs unchanged on frames from a real Kinect:
nothing here imports ``sim``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any, TypeGuard

import numpy as np

from pointcog import direction as direction_stage
from pointcog import objects as objects_stage
from pointcog import segment as segment_stage
from pointcog import target as target_stage
from pointcog.direction import DirectionConfig, PointingDirection
from pointcog.objects import FloorObjects, ObjectCandidate, ObjectsConfig
from pointcog.segment import OURS, THESIS, HandSegment, SegmentConfig
from pointcog.target import TargetConfig, TargetSelection
from pointcog.types import Ray, RGBDFrame

Box = tuple[float, float, float, float]

#: The direction method of the default pipeline (and of ``eval target``'s estimated ray).
DEFAULT_DIRECTION = "fused"
#: Stage names in order; keys of ``Perception.timings_ms``.
STAGES = ("segment", "direction", "objects", "target")


@dataclass(frozen=True)
class PipelineConfig:
    """One config per stage. The default uses our best methods (hand segment choice "ours",
    direction "fused", target "ray-likelihood"); ``thesis()`` the thesis's."""

    segment: SegmentConfig = OURS
    direction: DirectionConfig = DirectionConfig(method=DEFAULT_DIRECTION)
    objects: ObjectsConfig = ObjectsConfig()
    target: TargetConfig = TargetConfig(method="ray-likelihood")
    #: With a gesture classifier (``Pipeline(gesture=...)``) and several hands found: when the best hand is not
    #: classified as pointing, the found hand with the highest P(pointing) replaces it where that is at least this
    #: (someone else may be the one who points; chosen on the dev sets: docs/experiment-log.md, Detector).
    switch_hand_p: float = 0.9

    @classmethod
    def thesis(cls) -> PipelineConfig:
        """Every stage exactly as the thesis describes it (Table 2.2, Algorithm 1)."""
        return cls(segment=THESIS, direction=DirectionConfig(method="thesis"), target=TargetConfig(method="thesis"))


@dataclass(frozen=True)
class Perception:
    """What the pipeline made of one frame. ``stopped_at`` is None when a target was chosen."""

    hand_box: Box | None
    human_box: Box | None
    segment: HandSegment | None = None
    direction: PointingDirection | None = None
    objects: FloorObjects | None = None
    target: TargetSelection | None = None
    stopped_at: str | None = None
    reason: str = ""
    timings_ms: dict[str, float] = field(default_factory=dict)

    @property
    def found(self) -> bool:
        return self.stopped_at is None

    @property
    def ray(self) -> Ray | None:
        return None if self.direction is None else self.direction.ray

    @property
    def target_object(self) -> ObjectCandidate | None:
        if self.target is None or not self.target.found or self.objects is None or self.target.index is None:
            return None
        return self.objects.candidates[self.target.index]

    @property
    def total_ms(self) -> float:
        return float(sum(self.timings_ms.values()))


def _valid_box(box: Box | None) -> TypeGuard[Box]:
    """Four finite numbers (a box a stage can use)."""
    return box is not None and len(box) == 4 and bool(np.all(np.isfinite(np.asarray(box, dtype=np.float64))))


class Pipeline:
    """Runs the stages of :data:`STAGES` with one :class:`PipelineConfig`."""

    def __init__(self, config: PipelineConfig = PipelineConfig(), detector: Any = None, gesture: Any = None) -> None:
        self.config = config
        #: Optional hand/human detector (``pointcog.detect.Detector``), used when perceive() gets no hand box.
        self.detector = detector
        #: Optional gesture classifier (``pointcog.gesture.GestureClassifier``): picks the pointing hand among the
        #: detector's (``PipelineConfig.switch_hand_p``).
        self.gesture = gesture

    def pointing_hand(self, frame: RGBDFrame, det: Any) -> tuple[Box | None, Box | None]:
        """(hand, its person) from the detections ``det``: the best hand, or with a gesture classifier another found
        hand that points where the best one does not (``PipelineConfig.switch_hand_p``)."""
        hand, person = det.hand_and_person()
        hands, _ = det.of("hand")
        if self.gesture is None or len(hands) < 2 or self.gesture.run(frame, hand).is_pointing:
            return hand, person
        results = [self.gesture.run(frame, tuple(float(v) for v in b)) for b in hands[1:]]
        p = [r.p_pointing if r.found else 0.0 for r in results]
        k = int(np.argmax(p))
        return det.hand_and_person(k + 1) if p[k] >= self.config.switch_hand_p else (hand, person)

    def perceive(self, frame: RGBDFrame, hand_box: Box | None = None, human_box: Box | None = None) -> Perception:
        """All stages on one frame; never raises on an empty, blank, NaN or tiny frame."""
        cfg = self.config
        timings: dict[str, float] = {}
        if hand_box is None and self.detector is not None:
            det = self.detector.run(frame.rgb, depth=frame.depth)
            timings["detect"] = det.ms
            t0 = time.perf_counter()
            hand_box, person = self.pointing_hand(frame, det)
            if self.gesture is not None:
                timings["hand_choice"] = (time.perf_counter() - t0) * 1e3
            if human_box is None:
                human_box = person
        if not _valid_box(hand_box):
            return Perception(
                hand_box,
                human_box,
                timings_ms=timings,
                stopped_at="segment",
                reason="no hand box: pass hand_box (and human_box), e.g. from a detector or ground truth",
            )

        seg = segment_stage.run(frame, hand_box, cfg.segment)
        timings["segment"] = seg.ms
        if not seg.found:
            return Perception(hand_box, human_box, timings_ms=timings, segment=seg, stopped_at="segment", reason=seg.reason)

        centre = direction_stage.human_center(frame, human_box) if _valid_box(human_box) else None
        ray = direction_stage.run(seg, centre, cfg.direction)
        timings["direction"] = ray.ms
        if not ray.found or ray.ray is None:
            return Perception(
                hand_box, human_box, timings_ms=timings, segment=seg, direction=ray, stopped_at="direction", reason=ray.reason
            )

        exclude = tuple(b for b in (human_box, hand_box) if _valid_box(b))
        objs = objects_stage.run(frame, cfg.objects, exclude=exclude)
        timings["objects"] = objs.ms
        if not objs.found or not objs.candidates:
            return Perception(
                hand_box,
                human_box,
                timings_ms=timings,
                segment=seg,
                direction=ray,
                objects=objs,
                stopped_at="objects",
                reason=objs.reason or "no candidate objects",
            )

        floor = target_stage.FloorView(objs.floor_plane, frame.depth, frame.intrinsics)
        sel = target_stage.run(ray.ray, objs.candidates, ray.p1, ray.p2, cfg.target, floor)
        timings["target"] = sel.ms
        if not sel.found:
            return Perception(
                hand_box,
                human_box,
                timings_ms=timings,
                segment=seg,
                direction=ray,
                objects=objs,
                target=sel,
                stopped_at="target",
                reason=sel.reason,
            )
        return Perception(hand_box, human_box, timings_ms=timings, segment=seg, direction=ray, objects=objs, target=sel)
