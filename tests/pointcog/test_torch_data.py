"""pointcog.torch_data: samples as arrays/tensors that agree with the COCO file, and a DataLoader batch."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from pointcog.data import Dataset
from pointcog.torch_data import category_ids, sample_arrays


@pytest.fixture(scope="module")
def root(tmp_path_factory) -> Path:
    from sim.data.dataset import DatasetSpec, generate

    out = tmp_path_factory.mktemp("torchdata") / "ds"
    generate(DatasetSpec(scenes=4, seed=21, shard_scenes=2), out, progress=False)
    return out


def test_arrays_agree_with_the_coco_annotations(root: Path) -> None:
    data = Dataset(root)
    cats = category_ids(data)
    coco = json.loads((root / "annotations.coco.json").read_text())
    targets = 0
    for sample in data:
        a = sample_arrays(sample, cats)
        anns = [x for x in coco["annotations"] if x["image_id"] == sample.index + 1]
        assert a["labels"].tolist() == [x["category_id"] for x in anns]
        assert a["boxes"].tolist() == [[x0, y0, x0 + w, y0 + h] for x0, y0, w, h in (x["bbox"] for x in anns)]
        assert a["masks"].sum(axis=(1, 2)).tolist() == [x["area"] for x in anns]
        assert a["target"] == next((k for k, x in enumerate(anns) if x["is_target"]), -1)
        targets += a["target"] >= 0
        assert a["rgb"].shape == (3, 480, 640) and a["depth"].shape == (1, 480, 640) and a["mask"].dtype == np.int32
        assert np.array_equal(a["rgb"][:, 5, 7], sample.frame.rgb[5, 7])
        if sample.truth.is_pointing:
            assert np.allclose(a["ray"][3:], sample.truth.ray_camera.direction, atol=1e-6)
        else:
            assert np.isnan(a["ray"]).all()
    assert targets >= 1


def test_dataloader_batches_with_collate(root: Path) -> None:
    torch = pytest.importorskip("torch", reason="PyTorch is in the train extra")
    from torch.utils.data import DataLoader

    from pointcog.torch_data import TorchDataset, collate

    ds = TorchDataset(Dataset(root)[1:])
    assert len(ds) == 3 and repr(ds).startswith("TorchDataset(Dataset(")
    batch = next(iter(DataLoader(ds, batch_size=3, collate_fn=collate)))
    assert batch["rgb"].shape == (3, 3, 480, 640) and batch["rgb"].dtype == torch.uint8
    assert batch["depth"].shape == (3, 1, 480, 640) and batch["depth"].dtype == torch.float32
    assert batch["mask"].shape == (3, 480, 640) and batch["ray"].shape == (3, 6) and batch["camera_pose"].shape == (3, 4, 4)
    assert batch["index"].tolist() == [1, 2, 3] and batch["target"].dtype == torch.int64
    assert len(batch["boxes"]) == 3 and all(b.shape[1] == 4 and b.dtype == torch.float32 for b in batch["boxes"])
    assert [len(m) for m in batch["masks"]] == [len(b) for b in batch["boxes"]] == [len(x) for x in batch["labels"]]
    assert batch["masks"][0].dtype == torch.bool
    with pytest.raises(RuntimeError):  # why collate exists: the default one cannot stack N boxes per frame
        from torch.utils.data import default_collate

        default_collate([ds[0], ds[1], ds[2]])
