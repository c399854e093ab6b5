"""The human net's group samples (``pointcog train detector --human-groups``): people of several frames side by
side with each person's whole box kept, and the single-person samples unchanged where the share is 0."""

from __future__ import annotations

import numpy as np
import pytest

from pointcog.train.common import Frames
from pointcog.train.detector import group_image, human_sample


def _frames(people):
    """Frames 64 wide whose person box is filled with the frame's own grey level (10, 20, ...)."""
    rgb, human = [], []
    for n, box in enumerate(people):
        img = np.zeros((48, 64, 3), np.uint8)
        if box is not None:
            x0, y0, x1, y1 = box
            img[y0:y1, x0:x1] = 10 * (n + 1)
        rgb.append(img)
        human.append(None if box is None else tuple(float(v) for v in box))
    n = len(people)
    return Frames(rgb, [None] * n, human, [False] * n, ["rest"] * n, [None] * n, ["train"] * n, list(range(n)))


def test_group_keeps_each_whole_person_in_its_strip():
    fr = _frames([(5, 10, 15, 40), (40, 5, 52, 45), (20, 0, 30, 48)])
    for seed in range(20):
        got = group_image(fr, 0, np.random.default_rng(seed), 2)
        assert got is not None
        img, boxes = got
        assert img.shape == (48, 64, 3) and len(boxes) == 2
        for k, (x0, y0, x1, y1) in enumerate(boxes):
            assert k * 32 <= x0 < x1 <= (k + 1) * 32  # inside its own strip
            level = img[int(y0) : int(y1), int(x0) : int(x1)]
            assert level.min() == level.max() > 0  # the whole person, one frame's
        assert img[int(boxes[0][1]), int(boxes[0][0]), 0] == 10  # the first strip is frame 0's


def test_group_gives_up_on_a_frame_without_a_person_or_one_too_wide():
    assert group_image(_frames([(5, 10, 15, 40), None]), 0, np.random.default_rng(0), 2) is None
    assert group_image(_frames([(0, 0, 40, 40), (0, 0, 40, 40)]), 0, np.random.default_rng(0), 2) is None


def test_share_zero_draws_as_before_and_groups_add_people():
    pytest.importorskip("cv2")
    fr = _frames([(5, 10, 15, 40), (40, 5, 52, 45), (20, 0, 30, 48)] * 3)
    a = human_sample(fr, 1, np.random.default_rng(3), True)
    b = human_sample(fr, 1, np.random.default_rng(3), True, groups=0.0)
    assert all(np.array_equal(x, y) for x, y in zip(a, b))
    centres = [int(human_sample(fr, 1, np.random.default_rng(s), True, groups=1.0)[3].sum()) for s in range(12)]
    assert max(centres) >= 2 and min(centres) >= 1  # group samples hold two or three people's centres


def test_bystanders_are_targets_of_the_human_net_and_keep_their_frames_out_of_group_strips():
    pytest.importorskip("cv2")
    fr = _frames([(5, 10, 15, 40), (40, 5, 52, 45)])
    alone = human_sample(fr, 0, np.random.default_rng(3), False)
    fr.others.extend([[(40.0, 5.0, 52.0, 45.0)], []])  # frame 0 also shows a bystander
    with_bystander = human_sample(fr, 0, np.random.default_rng(3), False)
    assert int(alone[3].sum()) == 1 and int(with_bystander[3].sum()) == 2  # one centre per person
    assert np.array_equal(alone[0], with_bystander[0])  # the same image
    assert all(group_image(fr, 0, np.random.default_rng(s), 2) is None for s in range(5))  # frame 0 has a bystander


def test_human_refiner_labels_a_candidate_on_a_bystander_as_a_person():
    pytest.importorskip("cv2")
    from pointcog.train.refine import best_truth, build_samples, truth_boxes

    fr = _frames([(5, 10, 15, 40)])
    fr.others.append([(40.0, 5.0, 52.0, 45.0)])
    truths = truth_boxes(fr, 0, "human")
    assert [t.tolist() for t in truths] == [[5, 10, 15, 40], [40, 5, 52, 45]]
    assert truth_boxes(fr, 0, "hand") == []  # the frames have no hand box
    t, o = best_truth(np.array([41.0, 6.0, 52.0, 44.0]), truths)
    assert t.tolist() == [40, 5, 52, 45] and o == pytest.approx(11 * 38 / (12 * 40))
    assert best_truth(np.array([0.0, 0, 1, 1]), []) == (None, 0.0)
    two = build_samples(fr, [0], None, 0, kind="human", side=32)  # no detector: jittered truth boxes, around both people
    fr.others[0] = []
    one = build_samples(fr, [0], None, 0, kind="human", side=32)
    assert len(two["y"]) == 2 * len(one["y"]) and two["y"].sum() > one["y"].sum() > 0
