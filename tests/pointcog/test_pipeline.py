"""The whole geometric chain on rendered frames, degenerate frames, and the evaluation figures."""

from __future__ import annotations

import time
from types import SimpleNamespace

import numpy as np
import pytest

from pointcog import evaluation
from pointcog.pipeline import STAGES, Pipeline, PipelineConfig
from pointcog.types import Intrinsics, RGBDFrame


def _sample(sim, index=0):
    f = sim.render(index)
    return SimpleNamespace(index=index, frame=f.frame, truth=f.truth, mask=f.mask)


@pytest.mark.parametrize("name", ["demo", "cluttered", "far"])
def test_pipeline_with_truth_boxes_finds_the_true_target(make_sim, scenes_dir, name):
    s = _sample(make_sim(scenes_dir / f"{name}.yaml"))
    t = s.truth
    for config in (PipelineConfig(), PipelineConfig.thesis()):  # the thesis chain too (3.6-7.6 deg off here)
        t0 = time.perf_counter()
        p = Pipeline(config).perceive(s.frame, t.hand_box, t.human_box)
        wall_ms = 1e3 * (time.perf_counter() - t0)
        assert p.found, (name, config.direction.method, p.stopped_at, p.reason)
        # every stage timed, in milliseconds, and the parts within the whole (a stage timed in seconds, or twice,
        # or a stage missing from the record would break one of these)
        assert set(p.timings_ms) == set(STAGES) and all(v > 0 for v in p.timings_ms.values())
        assert sum(p.timings_ms.values()) <= wall_ms
        assert evaluation.chose_target(p.target_object, s.mask, t.object(t.target_id).instance_id), name
        assert evaluation.angle_deg(p.ray.direction, t.ray_camera.direction) < 20


def _frame(depth: np.ndarray, size=(64, 48)) -> RGBDFrame:
    w, h = size
    return RGBDFrame(np.zeros((h, w, 3), np.uint8), depth.astype(np.float32), Intrinsics.kinect_v1(w, h))


@pytest.mark.parametrize("fill", [0.0, np.nan, np.inf, -np.inf])
def test_degenerate_frames_stop_with_a_reason(fill):
    frame = _frame(np.full((48, 64), fill))
    p = Pipeline().perceive(frame, (10, 10, 30, 30), (0, 0, 64, 48))
    assert not p.found and p.stopped_at == "segment" and p.reason


def test_tiny_frame_no_box_and_box_outside_the_image():
    one = RGBDFrame(np.zeros((1, 1, 3), np.uint8), np.ones((1, 1), np.float32), Intrinsics.kinect_v1(1, 1))
    assert Pipeline().perceive(one, (0, 0, 1, 1)).stopped_at == "segment"
    frame = _frame(np.full((48, 64), 1.5))
    assert "no hand box" in Pipeline().perceive(frame).reason
    assert Pipeline().perceive(frame, (200, 200, 260, 260)).stopped_at == "segment"
    assert Pipeline().perceive(frame, (np.nan, 0, 5, 5)).stopped_at == "segment"


def test_summary_figures_are_exact():
    s = evaluation.summarize([5.0, 15.0, 25.0, 35.0, None])
    assert s["n"] == 5 and s["failures"] == 1
    assert s["mean_deg"] == pytest.approx(20.0) and s["median_deg"] == pytest.approx(20.0)
    assert (s["under_10"], s["under_20"], s["under_30"]) == (0.2, 0.4, 0.6)
    assert evaluation.angle_deg(np.array([1, 0, 0]), np.array([1, 1, 0])) == pytest.approx(45.0)


def test_eval_direction_and_target_on_rendered_frames(make_sim, scenes_dir):
    samples = [_sample(make_sim(scenes_dir / f"{n}.yaml"), i) for i, n in enumerate(("demo", "mid", "far"))]
    summary, records = evaluation.eval_direction(samples, sweep=True)
    assert summary["n"] == 3 and set(summary["methods"]) == {"thesis", "pca", "arm-axis", "finger", "finger+", "learned", "fused"}
    assert len(summary["sweep"]) == 3
    for m in ("arm-axis", "finger", "finger+", "learned", "fused"):
        ours = summary["methods"][m]
        assert ours["failures"] == 0 and ours["mean_deg"] < 15 and ours["under_30"] == 1.0
        assert sum(b["n"] for b in ours["bands"].values()) == 3
    res = evaluation.eval_target(samples, ray="truth")
    assert res["n"] + res["target_not_visible"] == 3
    assert res["methods"]["thesis"]["success"] == 1.0


def test_each_direction_method_has_its_segmentation():
    from pointcog import segment

    assert evaluation.segment_config_for("thesis") is segment.THESIS
    assert evaluation.segment_config_for("pca") is segment.THESIS
    assert evaluation.segment_config_for("finger") is segment.OURS
    assert evaluation.segment_config_for("arm-axis") is segment.OURS
    from pointcog.pipeline import PipelineConfig

    assert PipelineConfig().segment is segment.OURS and PipelineConfig().direction.method == "fused"
    assert PipelineConfig.thesis().segment is segment.THESIS


def test_eval_with_detected_boxes(make_sim, scenes_dir):
    from pointcog.detect import Detections, Detector

    samples = [_sample(make_sim(scenes_dir / f"{n}.yaml"), i) for i, n in enumerate(("demo", "mid"))]
    truth, _ = evaluation.eval_direction(samples, methods=("finger+",))
    detected, _ = evaluation.eval_direction(samples, methods=("finger+",), detector=Detector.load(threads=1))
    assert truth["boxes"] == "truth" and detected["boxes"] == "detector"
    got = detected["methods"]["finger+"]
    assert got["failures"] == 0 and got["mean_deg"] < 15 and got["under_30"] == 1.0

    class NoHands:
        def run(self, rgb, depth=None):
            return Detections(found=False, reason="no human or hand found")

    blind, _ = evaluation.eval_direction(samples, methods=("finger+",), detector=NoHands())
    assert blind["methods"]["finger+"]["failures"] == 2 and blind["methods"]["finger+"]["under_30"] == 0.0
    res = evaluation.eval_target(samples, ray="estimated", detector=NoHands())
    assert res["boxes"] == "detector" and res["no_ray"] == res["n"] and res["methods"]["ray-likelihood"]["success"] in (0.0, None)


def test_the_pointing_hand_is_chosen_among_several_people():
    """The best hand is kept where it points; else a found hand whose P(pointing) reaches switch_hand_p replaces it,
    with the person whose box holds it."""
    from pointcog.gesture import GestureResult
    from pointcog.pipeline import Pipeline, PipelineConfig
    from tests.conftest import detections_of

    waving, pointing, person, bystander = (420, 200, 440, 226), (100, 100, 120, 124), (40, 20, 340, 460), (400, 30, 560, 450)
    det = detections_of([(waving, 0.9, "hand"), (pointing, 0.8, "hand"), (bystander, 0.97, "human"), (person, 0.95, "human")])

    class FakeGesture:
        def __init__(self, p):
            self.p = p

        def run(self, frame, box):
            p = self.p[tuple(int(v) for v in box)]
            return GestureResult(found=True, p_pointing=p, is_pointing=p >= 0.3)

    frame = None  # the fake classifier does not look at it
    assert Pipeline().pointing_hand(frame, det) == (waving, bystander)  # no classifier: the best hand
    chooser = Pipeline(gesture=FakeGesture({waving: 0.05, pointing: 0.95}))
    assert chooser.pointing_hand(frame, det) == (pointing, person)
    unsure = Pipeline(gesture=FakeGesture({waving: 0.05, pointing: 0.8}))
    assert unsure.pointing_hand(frame, det) == (waving, bystander)  # below switch_hand_p: the best hand stays
    lenient = Pipeline(PipelineConfig(switch_hand_p=0.5), gesture=FakeGesture({waving: 0.05, pointing: 0.8}))
    assert lenient.pointing_hand(frame, det) == (pointing, person)
    both = Pipeline(gesture=FakeGesture({waving: 0.6, pointing: 0.95}))
    assert both.pointing_hand(frame, det) == (waving, bystander)  # the best hand points: kept
