"""COCO instance annotations of a dataset's frames: every visible instance with its box, area and mask.

Each frame's instance mask (``mask/NNNNNN.png``) gives one annotation per visible instance: the
gesturing ``hand``, the ``other_hand``, the ``human`` (the body with both hands, as COCO's
"person"), each floor object under its class, distractors under ``distractor`` and
``pybullet:`` objects under ``other_object``. An annotation carries COCO's ``bbox`` (x, y, w, h
of the visible pixels), ``area`` (their count), ``iscrowd`` 0 and a compressed RLE
``segmentation`` (pycocotools' format: column-major run lengths as its LEB128-like string, so
``pycocotools.mask.decode`` gives the mask back bit for bit), plus the dataset's own fields:
``instance_ids`` (the mask values it is made of), ``object_id`` (the truth's id, or the part's name), ``class``
and ``is_target`` (the object the person points at). The category list is fixed (it does not
depend on which classes a dataset happens to hold), so category ids mean the same in every
dataset. The encoder is numpy (no pycocotools at run time).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from pointcog.data import COCO_CATEGORIES, DISTRACTOR_CATEGORY, OTHER_CATEGORY, coco_category, frame_instances


def categories() -> list[dict[str, Any]]:
    """The COCO category list: the person's parts, every floor-object class (sorted), distractor, other_object."""
    from sim.world.objects import CLASSES

    cats = [{"id": i, "name": n, "supercategory": "person"} for i, n in COCO_CATEGORIES]
    for name in sorted(CLASSES):
        cats.append({"id": len(cats) + 1, "name": name, "supercategory": "object"})
    cats.append({"id": len(cats) + 1, "name": DISTRACTOR_CATEGORY, "supercategory": "clutter"})
    cats.append({"id": len(cats) + 1, "name": OTHER_CATEGORY, "supercategory": "object"})
    return cats


def category_name(class_name: str) -> str:
    """The category of a truth object's class: the class itself, ``distractor`` or ``other_object``."""
    from sim.world.objects import CLASSES

    return coco_category(class_name, CLASSES)


# --------------------------------------------------------------------------- RLE


def label_runs(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(label, start, end) of every run of equal values of ``mask`` in column-major order (COCO's)."""
    flat = np.asarray(mask).ravel(order="F")
    change = np.flatnonzero(flat[1:] != flat[:-1]) + 1
    starts = np.concatenate(([0], change))
    ends = np.concatenate((change, [flat.size]))
    return flat[starts], starts, ends


def rle_counts(labels: np.ndarray, starts: np.ndarray, ends: np.ndarray, ids: tuple[int, ...], size: int) -> np.ndarray:
    """COCO's uncompressed run lengths of the pixels whose label is in ``ids``: zeros first (possibly
    0 of them), alternating, no empty run at the end; touching runs of different ids are one run."""
    sel = np.isin(labels, ids)
    s, e = starts[sel], ends[sel]
    if s.size:
        first = np.concatenate(([True], s[1:] != e[:-1]))  # a run that does not continue the previous one
        last = np.concatenate((first[1:], [True]))
        s, e = s[first], e[last]
    bounds = np.empty(2 * s.size + 2, dtype=np.int64)
    bounds[0], bounds[-1] = 0, size
    bounds[1:-1:2], bounds[2:-1:2] = s, e
    counts = np.diff(bounds)
    if counts.size > 1 and counts[-1] == 0:
        counts = counts[:-1]
    return counts


def rle_string(counts: np.ndarray) -> str:
    """pycocotools' ``rleToString``: each count (minus the one two before it, from the fourth on) as
    5-bit groups, low first, in ASCII 48..111 with bit 0x20 set while more groups follow."""
    x = np.asarray(counts, dtype=np.int64).copy()
    if x.size > 2:
        x[3:] -= np.asarray(counts, dtype=np.int64)[1:-2]
    chars, active = [], np.ones(x.size, dtype=bool)
    while active.any():
        c = x & 0x1F
        x = x >> 5  # arithmetic shift, as C's on a long
        more = np.where(c & 0x10, x != -1, x != 0) & active
        chars.append(np.where(active, (c | np.where(more, 0x20, 0)) + 48, 0))
        active = more
    grid = np.stack(chars, axis=1)  # (count, group): read row by row, empty groups are 0
    return grid[grid > 0].astype(np.uint8).tobytes().decode("ascii")


def encode(binary: np.ndarray) -> dict[str, Any]:
    """A boolean (H, W) mask as COCO compressed RLE ``{"size": [H, W], "counts": str}``."""
    b = np.asarray(binary, dtype=bool)
    labels, starts, ends = label_runs(b)
    return {"size": [int(b.shape[0]), int(b.shape[1])], "counts": rle_string(rle_counts(labels, starts, ends, (1,), b.size))}


# --------------------------------------------------------------------------- a frame's annotations


def run_extents(starts: np.ndarray, ends: np.ndarray, height: int) -> tuple[np.ndarray, ...]:
    """(x0, y0, x1, y1) of each column-major run's pixels, inclusive: a run that goes on into the next
    column covers that column's top and the previous one's bottom, so it spans every row."""
    c0, r0 = np.divmod(starts, height)
    c1, r1 = np.divmod(ends - 1, height)
    wraps = c1 > c0
    return c0, np.where(wraps, 0, r0), c1, np.where(wraps, height - 1, r1)


def frame_annotations(
    mask: np.ndarray, truth: dict[str, Any], image_id: int, first_id: int, category_ids: dict[str, int]
) -> list[dict[str, Any]]:
    """The COCO annotations of one frame (ids from ``first_id``): its visible person parts, its bystanders'
    (:func:`pointcog.data.frame_instances`), then its visible objects in the truth's order."""
    from sim.world.objects import CLASSES

    mask = np.asarray(mask)
    height, size = int(mask.shape[0]), int(mask.size)
    labels, starts, ends = label_runs(mask)
    x0, y0, x1, y1 = run_extents(starts, ends, height)
    lengths = ends - starts
    objects = [(o["id"], o["class"], o["instance_id"]) for o in truth["objects"]]
    out: list[dict[str, Any]] = []
    bystanders = [(b["index"], b["instance_ids"]) for b in truth.get("bystanders", ())]
    for inst in frame_instances(objects, truth.get("target_id"), CLASSES, bystanders):
        ids = inst.instance_ids
        sel = np.isin(labels, ids)
        if not sel.any():
            continue
        bx0, by0 = int(x0[sel].min()), int(y0[sel].min())
        bbox = [float(bx0), float(by0), float(int(x1[sel].max()) + 1 - bx0), float(int(y1[sel].max()) + 1 - by0)]
        out.append(
            {
                "id": first_id + len(out),
                "image_id": image_id,
                "category_id": category_ids[inst.category],
                "bbox": bbox,
                "area": int(lengths[sel].sum()),
                "iscrowd": 0,
                "segmentation": {"size": [height, int(mask.shape[1])], "counts": rle_string(rle_counts(labels, starts, ends, ids, size))},
                "instance_ids": list(ids),
                "object_id": inst.object_id,
                "class": inst.class_name,
                "is_target": inst.is_target,
            }
        )
    return out
