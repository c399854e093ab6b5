"""sim.data.coco: the numpy COCO RLE encoder gives pycocotools' bytes, and the categories are fixed."""

from __future__ import annotations

import numpy as np
import pytest

from sim.data.coco import categories, category_name, encode, label_runs, rle_counts


def test_rle_equals_pycocotools_bit_for_bit() -> None:
    mask_api = pytest.importorskip("pycocotools.mask", reason="pycocotools is in the dev extra")
    rng = np.random.default_rng(0)
    shapes = [(1, 1), (3, 1), (1, 5), (17, 23), (48, 64), (480, 640)]
    for k, (h, w) in enumerate(shapes * 8):
        kind = k % 4
        if kind == 0:
            b = rng.random((h, w)) < rng.uniform()
        elif kind == 1:  # blobs: long runs, large counts (several 5-bit groups)
            b = np.zeros((h, w), bool)
            b[rng.integers(h) :, rng.integers(w) :] = True
        else:
            b = np.full((h, w), kind == 2)
        ours = encode(b)
        theirs = mask_api.encode(np.asfortranarray(b.astype(np.uint8)))
        assert ours["counts"] == theirs["counts"].decode() and ours["size"] == [int(x) for x in theirs["size"]], (h, w, kind)
        assert np.array_equal(mask_api.decode({"size": ours["size"], "counts": ours["counts"].encode()}).astype(bool), b)


def test_union_of_ids_is_one_mask() -> None:
    """The human (ids 4, 5, 6) is one region: runs of touching ids merge, as in the mask of their union."""
    mask = np.array([[4, 5, 0], [6, 6, 0], [0, 4, 5]], dtype=np.uint16)
    runs = label_runs(mask)
    union = rle_counts(*runs, (4, 5, 6), mask.size)
    flat = np.isin(mask, (4, 5, 6)).ravel(order="F")  # 1 1 0 | 1 1 1 | 0 0 1
    assert union.tolist() == [0, 2, 1, 3, 2, 1] and union.sum() == flat.size
    assert rle_counts(*runs, (5,), mask.size).tolist() == [3, 1, 4, 1]
    assert rle_counts(*runs, (9,), mask.size).tolist() == [9]


def test_categories_are_fixed_and_cover_every_class() -> None:
    from sim.world.objects import CLASSES, DISTRACTORS

    cats = categories()
    assert [c["id"] for c in cats] == list(range(1, len(cats) + 1))
    assert [c["name"] for c in cats[:3]] == ["hand", "human", "other_hand"]
    assert {c["name"] for c in cats} == {"hand", "human", "other_hand", *CLASSES, "distractor", "other_object"}
    assert all(category_name(d) == "distractor" for d in DISTRACTORS)
    assert category_name("pybullet:duck_vhacd.urdf") == "other_object" and category_name("ball") == "ball"


def test_boxes_and_areas_from_runs_that_wrap_columns() -> None:
    """A run that goes on from one column's bottom into the next one's top spans every row of the box."""
    from sim.data.coco import categories, frame_annotations

    mask = np.zeros((5, 4), np.uint16)
    mask[3:, 0] = 5  # the hand: rows 3-4 of column 0, then rows 0-1 of column 1 (one column-major run)
    mask[:2, 1] = 5
    mask[4, 3] = 4  # the body, bottom right
    mask[2, 2] = 12
    truth = {"objects": [{"id": "obj2", "class": "ball", "instance_id": 12}], "target_id": "obj2"}
    cats = {c["name"]: c["id"] for c in categories()}
    got = {a["object_id"]: a for a in frame_annotations(mask, truth, 7, 40, cats)}
    assert {k: (a["bbox"], a["area"]) for k, a in got.items()} == {
        "hand": ([0.0, 0.0, 2.0, 5.0], 4),
        "human": ([0.0, 0.0, 4.0, 5.0], 5),
        "obj2": ([2.0, 2.0, 1.0, 1.0], 1),
    }
    assert [a["id"] for a in got.values()] == [40, 41, 42] and got["obj2"]["is_target"] and not got["hand"]["is_target"]
    assert got["obj2"]["category_id"] == cats["ball"] and got["human"]["instance_ids"] == [4, 5, 6]
