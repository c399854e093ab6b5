"""pointcog.data: the dataset reader (filters, splits, indexing) and its errors."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from pointcog.data import SPLITS, Dataset, DatasetError, split_of
from pointcog.types import GroundTruth, RGBDFrame


@pytest.fixture(scope="module")
def root(tmp_path_factory) -> Path:
    from sim.data.dataset import DatasetSpec, generate  # writing needs the simulator; reading does not

    out = tmp_path_factory.mktemp("data") / "ds"
    generate(DatasetSpec(scenes=4, seed=21, views=2, shard_scenes=2), out, progress=False)
    return out


def test_samples_are_frames_with_truth(root: Path) -> None:
    data = Dataset(root)
    assert len(data) == 8
    s = data[3]
    assert isinstance(s.frame, RGBDFrame) and isinstance(s.truth, GroundTruth)
    assert s.frame.rgb.shape == (480, 640, 3) and s.frame.depth.dtype == np.float32
    assert s.mask.dtype == np.uint16 and s.truth.frame_index == s.index == 3
    assert s.frame.T_world_camera is not None and data[-1].index == 7
    assert [x.index for x in data] == list(range(8))
    with pytest.raises(IndexError):
        data[8]


def test_filters(root: Path) -> None:
    data = Dataset(root)
    for band in ("close", "mid", "far"):
        assert all(s.truth.band == band for s in Dataset(root, band=band))
    pointing = Dataset(root, is_pointing=True)
    assert all(s.truth.is_pointing for s in pointing)
    assert len(pointing) + len(Dataset(root, is_pointing=False)) == len(data)
    g = data.frames[0].gesture
    assert {f.gesture for f in Dataset(root, gesture=g).frames} == {g}
    assert sum(len(Dataset(root, split=name)) for name, _ in SPLITS) == len(data)
    with pytest.raises(ValueError, match="unknown split"):
        Dataset(root, split="training")


@pytest.mark.parametrize(
    "field, bad, valid",
    [("band", "near", "close, mid, far"), ("gesture", "pointing", "point, "), ("split", "training", "train, val, test")],
)
def test_unknown_names_are_errors_listing_the_valid_ones(root: Path, field: str, bad: str, valid: str) -> None:
    with pytest.raises(ValueError, match=f"unknown {field} '{bad}' \\(choose from {valid}"):
        Dataset(root, **{field: bad})
    with pytest.raises(ValueError, match=f"unknown {field} '{bad}'"):
        Dataset(root).filter(**{field: (bad,)})
    with pytest.raises(ValueError, match="is_pointing must be True, False or None"):
        Dataset(root, is_pointing="yes")


def test_a_valid_gesture_no_frame_has_gives_an_empty_view(root: Path) -> None:
    data = Dataset(root)
    assert "ok" in data.valid_names("gesture") and "ok" not in {f.gesture for f in data.frames}
    assert len(Dataset(root, gesture="ok")) == 0


def test_slices_are_views_with_the_right_frames(root: Path) -> None:
    data = Dataset(root)
    part = data[2:7:2]
    assert isinstance(part, Dataset) and [f.index for f in part.frames] == [2, 4, 6]
    assert [s.index for s in part] == [2, 4, 6] and part[-1].index == 6 and len(data[5:]) == 3
    assert [f.index for f in part[1:].frames] == [4, 6] and len(data[8:]) == 0
    pointing = data.filter(is_pointing=True)
    assert [f.index for f in pointing[:2].frames] == [f.index for f in data.frames if f.is_pointing][:2]
    assert repr(part[1:]) == f"Dataset({str(root)!r}, frames=2, slice=[2:7:2][1:])"
    assert repr(Dataset(root, band="close")) == f"Dataset({str(root)!r}, frames={len(Dataset(root, band='close'))}, band='close')"
    with pytest.raises(TypeError, match="integers or slices"):
        data["3"]


def test_splits_by_scene() -> None:
    names = [split_of(7, i) for i in range(3000)]
    shares = {n: names.count(n) / len(names) for n, _ in SPLITS}
    for name, fraction in SPLITS:
        assert abs(shares[name] - fraction) < 0.03
    assert names == [split_of(7, i) for i in range(3000)]


def test_views_of_a_scene_share_a_split(root: Path) -> None:
    by_scene: dict[int, set[str]] = {}
    for f in Dataset(root).frames:
        by_scene.setdefault(f.scene_index, set()).add(f.split)
    assert all(len(s) == 1 for s in by_scene.values())


def test_not_a_dataset(tmp_path: Path) -> None:
    with pytest.raises(DatasetError, match="dataset.json: missing file"):
        Dataset(tmp_path)
    (tmp_path / "dataset.json").write_text(json.dumps({"format": "pointcog-dataset", "schema_version": 2}))
    with pytest.raises(DatasetError, match="schema_version 2 is not supported"):
        Dataset(tmp_path)


def test_columns_load_in_hugging_face_datasets(root: Path) -> None:
    """The README's recipe: columns of paths and fields, the PNGs read by datasets' Image feature."""
    data = Dataset(root, split="train")
    cols = data.columns()
    assert cols["index"] == [f.index for f in data.frames] and cols["split"] == ["train"] * len(data)
    assert cols["depth"][0] == str(root / "depth" / f"{data.frames[0].index:06d}.png")
    hf_datasets = pytest.importorskip("datasets", reason="Hugging Face datasets is not installed (pip install datasets)")
    hf = hf_datasets.Dataset.from_dict(cols)
    for name in ("rgb", "depth", "mask"):
        hf = hf.cast_column(name, hf_datasets.Image())
    row, sample = hf[0], data[0]
    assert np.array_equal(np.asarray(row["rgb"]), sample.frame.rgb)
    assert np.array_equal(np.asarray(row["mask"]), sample.mask)
    assert np.array_equal(np.asarray(row["depth"]).astype(np.float32) / 1000.0, sample.frame.depth)
    assert row["gesture"] == sample.info.gesture and row["is_pointing"] == sample.info.is_pointing
