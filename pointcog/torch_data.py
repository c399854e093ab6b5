"""A pointcog dataset as a PyTorch map-style dataset, and the collate function its samples need.

    from torch.utils.data import DataLoader
    from pointcog.data import Dataset
    from pointcog.torch_data import TorchDataset, collate

    loader = DataLoader(TorchDataset(Dataset("data/ds", split="train")), batch_size=8, shuffle=True,
                        num_workers=2, collate_fn=collate)

A sample is a dict (torchvision's conventions: channels first, boxes ``xyxy`` in pixels):

==================  ==============  ======================================================================
key                 dtype, shape    what
==================  ==============  ======================================================================
``index``           int64, ()       the frame's index in the dataset folder
``rgb``             uint8, (3,H,W)  the colour image
``depth``           float32,(1,H,W) metres, 0 = no reading
``mask``            int32, (H,W)    instance ids (pointcog.types.INSTANCE_IDS; objects from 10)
``boxes``           float32, (N,4)  the visible instances, in the order of annotations.coco.json
``labels``          int64, (N,)     their COCO category ids (dataset.json ``classes.coco``)
``masks``           bool, (N,H,W)   their pixels (the human's includes both hands)
``target``          int64, ()       the row of the pointed object in ``boxes``; -1 when none is in view
``ray``             float32, (6,)   the pointing ray in the camera frame (origin, unit direction); NaN
                                    for a gesture that does not point
``is_pointing``     bool, ()        the gesture points
``camera_pose``     float32, (4,4)  T_world_camera as odometry has it (NaN where the frame has none)
==================  ==============  ======================================================================

:func:`collate` stacks the fixed-size entries into batch tensors and gives ``boxes``, ``labels`` and
``masks`` as lists (one tensor per sample; their N differ, so PyTorch's default collate cannot stack
them). torch is imported when a sample is made, not with this module: :func:`sample_arrays` gives the
same entries as NumPy arrays without it.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from pointcog.data import Dataset, Sample, frame_instances

#: Entries :func:`collate` stacks; the others (one tensor per sample of varying length) stay lists.
STACKED: tuple[str, ...] = ("index", "rgb", "depth", "mask", "target", "ray", "is_pointing", "camera_pose")
LISTED: tuple[str, ...] = ("boxes", "labels", "masks")


def _torch() -> Any:
    try:
        import torch
    except ImportError as exc:
        raise ImportError("pointcog.torch_data needs PyTorch: pip install 'pointcog[train]' (torch==2.13.0)") from exc
    return torch


def category_ids(dataset: Dataset) -> dict[str, int]:
    """COCO category name -> id, from dataset.json's ``classes.coco``."""
    listed = (dataset.meta.get("classes") or {}).get("coco") or []
    return {str(c["name"]): int(c["id"]) for c in listed}


def sample_arrays(sample: Sample, categories: dict[str, int]) -> dict[str, np.ndarray]:
    """A sample's entries (see the module docstring) as NumPy arrays; an instance whose category is not
    in ``categories`` (a dataset written before objects were annotated) is left out."""
    mask = sample.mask
    h, w = mask.shape
    counts = np.bincount(mask.ravel())
    objects = [(o.id, o.class_name, o.instance_id) for o in sample.truth.objects]
    bystanders = [(b.index, b.instance_ids) for b in sample.truth.bystanders]
    kept = [
        inst
        for inst in frame_instances(objects, sample.truth.target_id, _object_classes(categories), bystanders)
        if inst.category in categories and sum(int(counts[i]) for i in inst.instance_ids if i < len(counts)) > 0
    ]
    masks = np.stack([np.isin(mask, inst.instance_ids) for inst in kept]) if kept else np.zeros((0, h, w), bool)
    boxes = np.array([_xyxy(m) for m in masks], dtype=np.float32).reshape(-1, 4)
    ray = sample.truth.ray_camera
    pose = sample.frame.T_world_camera
    return {
        "index": np.int64(sample.index),
        "rgb": np.ascontiguousarray(sample.frame.rgb.transpose(2, 0, 1)),
        "depth": sample.frame.depth[None].astype(np.float32),
        "mask": mask.astype(np.int32),
        "boxes": boxes,
        "labels": np.array([categories[inst.category] for inst in kept], dtype=np.int64),
        "masks": masks,
        "target": np.int64(next((k for k, inst in enumerate(kept) if inst.is_target), -1)),
        "ray": (np.full(6, np.nan, np.float32) if ray is None else np.concatenate([ray.origin, ray.direction]).astype(np.float32)),
        "is_pointing": np.bool_(sample.truth.is_pointing),
        "camera_pose": np.full((4, 4), np.nan, np.float32) if pose is None else np.asarray(pose, np.float32),
    }


def _object_classes(categories: dict[str, int]) -> set[str]:
    from pointcog.data import COCO_CATEGORIES, DISTRACTOR_CATEGORY, OTHER_CATEGORY

    return set(categories) - {n for _, n in COCO_CATEGORIES} - {DISTRACTOR_CATEGORY, OTHER_CATEGORY}


def _xyxy(m: np.ndarray) -> tuple[float, float, float, float]:
    """Box of a non-empty boolean mask: first pixel to one past the last, as COCO's bbox."""
    ys, xs = np.any(m, axis=1), np.any(m, axis=0)
    y0, y1 = int(np.argmax(ys)), len(ys) - int(np.argmax(ys[::-1]))
    x0, x1 = int(np.argmax(xs)), len(xs) - int(np.argmax(xs[::-1]))
    return float(x0), float(y0), float(x1), float(y1)


class TorchDataset:
    """A :class:`pointcog.data.Dataset` (or a folder) for ``torch.utils.data.DataLoader``: ``len()`` and
    ``[i]`` give dicts of tensors (module docstring); ``transform``, where given, maps each dict."""

    def __init__(self, dataset: Dataset | str | Path, transform: Callable[[dict[str, Any]], Any] | None = None) -> None:
        self.dataset = dataset if isinstance(dataset, Dataset) else Dataset(dataset)
        self.categories = category_ids(self.dataset)
        self.transform = transform

    def __len__(self) -> int:
        return len(self.dataset)

    def __getitem__(self, i: int) -> Any:
        if isinstance(i, slice):
            raise TypeError("TorchDataset indices are integers (slice the pointcog Dataset instead)")
        torch = _torch()
        arrays = sample_arrays(self.dataset[i], self.categories)
        item = {k: torch.as_tensor(v) for k, v in arrays.items()}
        return item if self.transform is None else self.transform(item)

    def __repr__(self) -> str:
        return f"TorchDataset({self.dataset!r})"


def collate(samples: list[dict[str, Any]]) -> dict[str, Any]:
    """A batch: :data:`STACKED` entries stacked (batch first), :data:`LISTED` entries as lists."""
    torch = _torch()
    if not samples:
        raise ValueError("collate needs at least one sample")
    out: dict[str, Any] = {k: torch.stack([s[k] for s in samples]) for k in STACKED}
    out.update({k: [s[k] for s in samples] for k in LISTED})
    return out


__all__ = ["LISTED", "STACKED", "TorchDataset", "category_ids", "collate", "sample_arrays"]
