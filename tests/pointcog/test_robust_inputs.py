"""Faulty inputs of issue 21 at pointcog's boundaries: the objects' memory and the dataset reader.

Each test reproduces one input that once corrupted a memory silently, hung or raised a traceback,
and checks that it is now the project's own error naming the problem."""

from __future__ import annotations

import io
import json
import os
import shutil
import tracemalloc
import zipfile
from pathlib import Path

import numpy as np
import pytest

from pointcog.data import Dataset, DatasetError, read_json, read_png
from pointcog.files import read_limited
from pointcog.memory import MemoryConfig, MemoryFileError, ObjectsMemory


@pytest.fixture
def mem5() -> ObjectsMemory:
    """A memory of two classes of 5-long descriptors."""
    rng = np.random.default_rng(0)
    m = ObjectsMemory(MemoryConfig.ours())
    m.learn(rng.random((20, 5)), "a")
    m.learn(rng.random((20, 5)) + 2.0, "b")
    return m


# --------------------------------------------------------------------------- silent corruption
def test_views_of_another_length_are_refused_before_any_reshape(mem5, tmp_path):
    # 20 views of 108 values were once reshaped into 432 rows of 5 and saved
    with pytest.raises(MemoryFileError, match=r"descriptor length 108 does not match the memory's 5"):
        mem5.add_views(0, np.random.default_rng(1).random((20, 108)))
    with pytest.raises(MemoryFileError, match=r"descriptor length 7 does not match the memory's 5"):
        mem5.add_views(0, np.ones(7))
    with pytest.raises(MemoryFileError, match=r"learn: descriptor length 3"):
        mem5.learn(np.ones((4, 3)))
    assert [c.n_views for c in mem5.classes] == [20, 20]  # nothing stored
    mem5.add_views(0, np.full(5, 0.5))  # one view of the right length still joins
    assert mem5.classes[0].n_views == 21


def test_a_loaded_memory_names_its_file_when_views_do_not_fit(mem5, tmp_path):
    mem5.save(tmp_path / "m")
    loaded = ObjectsMemory.load(tmp_path / "m")
    with pytest.raises(MemoryFileError) as exc:
        loaded.add_views(1, np.ones((3, 108)))
    assert exc.value.file == str(tmp_path / "m.json") and "108" in exc.value.problem and "5" in exc.value.problem


def test_loading_a_memory_of_another_descriptor_length_says_so(mem5, tmp_path):
    mem5.save(tmp_path / "m")
    with pytest.raises(MemoryFileError, match=r"descriptors of length 5, this pipeline's are 108 long"):
        ObjectsMemory.load(tmp_path / "m", descriptor_length=108)
    assert ObjectsMemory.load(tmp_path / "m", descriptor_length=5).dim == 5


# --------------------------------------------------------------------------- hangs and bombs
def _edit_doc(tmp_path: Path, edit) -> None:
    doc = json.loads((tmp_path / "m.json").read_text())
    edit(doc)
    (tmp_path / "m.json").write_text(json.dumps(doc))


@pytest.mark.timeout(30)
def test_a_tree_with_a_cycle_is_refused_not_walked_for_ever(mem5, tmp_path):
    mem5.save(tmp_path / "m")
    _edit_doc(tmp_path, lambda d: d["tree"].update(root=2, nodes=[{"id": 2, "children": [0, 3]}, {"id": 3, "children": [1, 2]}]))
    with pytest.raises(MemoryFileError, match="reached twice"):
        ObjectsMemory.load(tmp_path / "m")


@pytest.mark.timeout(30)
def test_a_fifo_in_place_of_memory_json_does_not_block(tmp_path):
    os.mkfifo(tmp_path / "m.json")
    with pytest.raises(MemoryFileError, match="not a regular file"):
        ObjectsMemory.load(tmp_path / "m")


def _npz_with(tmp_path: Path, arrays: dict[str, bytes], compress: bool = True) -> None:
    with zipfile.ZipFile(tmp_path / "m.npz", "w", zipfile.ZIP_DEFLATED if compress else zipfile.ZIP_STORED) as z:
        for name, data in arrays.items():
            z.writestr(name, data)


def _npy_header(shape: tuple[int, ...], descr: str = "<f8") -> bytes:
    buf = io.BytesIO()
    np.lib.format.write_array_header_1_0(buf, {"descr": descr, "fortran_order": False, "shape": shape})
    return buf.getvalue()


def test_an_npz_zip_bomb_is_refused_before_it_is_inflated(mem5, tmp_path):
    # a member that inflates to 20 MB where (20, 5) float64 views take 800 bytes (the took 2.4 GB)
    mem5.save(tmp_path / "m")
    ok = np.lib.format  # class_1 stays valid
    good = io.BytesIO()
    ok.write_array(good, np.ones((20, 5)))
    _npz_with(tmp_path, {"class_0.npy": _npy_header((2_500_000,)) + bytes(20_000_000), "class_1.npy": good.getvalue()})
    assert (tmp_path / "m.npz").stat().st_size < 100_000
    tracemalloc.start()
    try:
        with pytest.raises(MemoryFileError, match=r"class_0 inflates to \d+ bytes; \(20, 5\) float64 views take 800"):
            ObjectsMemory.load(tmp_path / "m")
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 5_000_000


def test_an_npy_header_of_the_wrong_shape_is_refused_unread(mem5, tmp_path):
    mem5.save(tmp_path / "m")
    _npz_with(tmp_path, {"class_0.npy": _npy_header((300_000_000,)), "class_1.npy": _npy_header((20, 5))}, compress=False)
    with pytest.raises(MemoryFileError, match=r"class_0 has shape \(300000000,\), expected \(20, 5\)"):
        ObjectsMemory.load(tmp_path / "m")
    _npz_with(tmp_path, {"class_0.npy": _npy_header((20, 5), "|O"), "class_1.npy": b""})
    with pytest.raises(MemoryFileError, match="cannot read the stored views|pickles are refused"):
        ObjectsMemory.load(tmp_path / "m")


@pytest.mark.parametrize(
    "edit, match",
    [
        (lambda d: d["tree"]["leaves"][0]["views"].__setitem__(0, 10**30), "malformed memory description"),
        (lambda d: d["classes"][0].__setitem__("name", ["a", "b"]), "name must be a string or null"),
        (lambda d: d["classes"][0].__setitem__("id", "0"), "class id must be an integer"),
        (lambda d: d.__setitem__("descriptor_length", 2.5), "descriptor_length must be a positive integer"),
        (lambda d: d.__setitem__("classes", {"0": 1}), "'classes' must be a list"),
        (lambda d: d.__setitem__("config", [1]), "'config' must be a mapping"),
    ],
)
def test_malformed_descriptions_are_clean_errors(mem5, tmp_path, edit, match):
    mem5.save(tmp_path / "m")
    _edit_doc(tmp_path, edit)
    with pytest.raises(MemoryFileError, match=match):
        ObjectsMemory.load(tmp_path / "m")


def test_deeply_nested_memory_json_is_a_clean_error(tmp_path):
    (tmp_path / "m.json").write_text("[" * 100_000 + "]" * 100_000)
    with pytest.raises(MemoryFileError, match="nested too deeply"):
        ObjectsMemory.load(tmp_path / "m")


# --------------------------------------------------------------------------- loose validation
@pytest.mark.parametrize(
    "kw, match",
    [
        ({"novelty_factor": -1}, "novelty_factor must be > 0"),
        ({"novelty_factor": 0}, "novelty_factor must be > 0"),
        ({"novelty_factor": float("nan")}, "novelty_factor must be a finite number"),
        ({"novelty_k": 0}, "novelty_k must be an integer >= 1"),
        ({"novelty_k": 2.5}, "novelty_k must be an integer"),
        ({"novelty_k": True}, "novelty_k must be an integer"),
        ({"novelty_quantile": 1.5}, r"novelty_quantile must be in \[0, 1\]"),
    ],
)
def test_memory_config_refuses_out_of_range_novelty_settings(kw, match):
    with pytest.raises(ValueError, match=match):
        MemoryConfig(**kw)


# --------------------------------------------------------------------------- the dataset reader
@pytest.mark.timeout(30)
def test_read_limited_refuses_fifos_devices_and_large_files(tmp_path):
    os.mkfifo(tmp_path / "fifo")
    os.symlink("/dev/zero", tmp_path / "zero")
    (tmp_path / "big").write_bytes(bytes(1001))
    for name, why in (("fifo", "a FIFO"), ("zero", "a character device")):
        with pytest.raises(OSError, match=why):
            read_limited(tmp_path / name, 1000)
    with pytest.raises(OSError, match="1001 bytes, over the 1000"):
        read_limited(tmp_path / "big", 1000)
    assert read_limited(tmp_path / "big", 1001) == bytes(1001)


@pytest.mark.timeout(30)
def test_the_reader_refuses_a_fifo_or_dev_zero_in_a_dataset(tmp_path):
    os.mkfifo(tmp_path / "truth.json")
    os.symlink("/dev/zero", tmp_path / "rgb.png")
    with pytest.raises(DatasetError, match="not a regular file"):
        read_json(tmp_path / "truth.json")
    with pytest.raises(DatasetError, match="not a regular file"):
        read_png(tmp_path / "rgb.png", 3, np.uint8)
    (tmp_path / "ds").mkdir()
    os.mkfifo(tmp_path / "ds" / "dataset.json")
    with pytest.raises(DatasetError, match="not a regular file"):
        Dataset(tmp_path / "ds")


def test_a_png_declaring_a_huge_image_is_refused_before_decoding(tmp_path):
    import struct
    import zlib

    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))

    png = (
        b"\x89PNG\r\n\x1a\n"
        + chunk(b"IHDR", struct.pack(">IIBBBBB", 100_000, 100_000, 8, 2, 0, 0, 0))
        + chunk(b"IDAT", zlib.compress(bytes(1000)))
        + chunk(b"IEND", b"")
    )
    (tmp_path / "a.png").write_bytes(png)
    with pytest.raises(DatasetError, match="expected 640x480 pixels, got 100000x100000"):
        read_png(tmp_path / "a.png", 3, np.uint8, (480, 640))
    with pytest.raises(DatasetError, match="more than the largest sensor"):
        read_png(tmp_path / "a.png", 3, np.uint8)


@pytest.mark.parametrize(
    "edit, match",
    [
        (lambda d: d.__setitem__("intrinsics", {}), "field 'intrinsics' must hold"),
        (lambda d: d["intrinsics"].__setitem__("width", 64.5), "width and height must be whole numbers"),
        (lambda d: d.__setitem__("frames", 7), "field 'frames' must be a list"),
        (lambda d: d.__setitem__("frames", [{"index": 10**30}]), "frame index"),
    ],
)
def test_a_malformed_dataset_json_is_a_dataset_error(tmp_path, edit, match):
    meta = {
        "format": "pointcog-dataset",
        "schema_version": 1,
        "seed": 0,
        "frames": [],
        "intrinsics": {"fx": 1.0, "fy": 1.0, "cx": 1.0, "cy": 1.0, "width": 64, "height": 48},
    }
    edit(meta)
    (tmp_path / "dataset.json").write_text(json.dumps(meta))
    with pytest.raises(DatasetError, match=match):
        Dataset(tmp_path)


def test_a_copied_dataset_with_a_fifo_frame_fails_verify_cleanly(tmp_path):
    """verify (sim.data.dataset) reads through pointcog.data: a FIFO frame is a problem, not a hang."""
    pytest.importorskip("pyrender")
    from sim.data.dataset import verify

    meta = {
        "format": "pointcog-dataset",
        "schema_version": 1,
        "seed": 0,
        "frames": [{"index": 0}],
        "intrinsics": {"fx": 1.0, "fy": 1.0, "cx": 1.0, "cy": 1.0, "width": 64, "height": 48},
    }
    (tmp_path / "dataset.json").write_text(json.dumps(meta))
    for kind in ("rgb", "depth", "mask", "truth"):
        (tmp_path / kind).mkdir()
    os.mkfifo(tmp_path / "rgb" / "000000.png")
    os.symlink("/dev/zero", tmp_path / "depth" / "000000.png")
    shutil.copy(tmp_path / "dataset.json", tmp_path / "truth" / "000000.json")
    report = verify(tmp_path)
    problems = {p["file"]: p["problem"] for p in report.problems}
    assert not report.ok
    assert "not a regular file (a FIFO)" in problems["rgb/000000.png"]
    assert "not a regular file (a character device)" in problems["depth/000000.png"]


# --------------------------------------------------------------------------- absurd recognition distances
def _box_cloud(rng: np.random.Generator, size: tuple[float, float, float], n: int = 600) -> np.ndarray:
    """Seeded points on the sides and top of an axis-aligned box standing on the floor, 3 mm noise."""
    sx, sy, sz = size
    u = rng.random((n, 3))
    side = rng.integers(0, 5, n)
    p = np.c_[(u[:, 0] - 0.5) * sx, (u[:, 1] - 0.5) * sy, u[:, 2] * sz]
    p[side == 0, 0], p[side == 1, 0] = -sx / 2, sx / 2
    p[side == 2, 1], p[side == 3, 1] = -sy / 2, sy / 2
    p[side == 4, 2] = sz
    return p + rng.normal(0.0, 0.003, p.shape)


@pytest.fixture(scope="module")
def box_memory():
    """A memory of two small box classes learned from real dsa+d2 descriptors (108 values)."""
    from pointcog import descriptor

    cfg = descriptor.DescriptorConfig(method="dsa+d2")
    up = np.array([0.0, 0.0, 1.0])
    rng = np.random.default_rng(7)

    def describe(points: np.ndarray) -> np.ndarray:
        return descriptor.run(points, cfg, up=up).vector

    m = ObjectsMemory(MemoryConfig.ours())
    m.learn(np.array([describe(_box_cloud(rng, (0.3, 0.3, 0.45))) for _ in range(12)]), "tall box")
    m.learn(np.array([describe(_box_cloud(rng, (0.4, 0.25, 0.2))) for _ in range(12)]), "flat box")
    return m, describe, rng


def _distance(reason: str) -> float:
    return float(reason.split("distance ")[1].split(" ")[0])


def test_a_feature_no_stored_view_varied_in_does_not_give_absurd_distances(box_memory):
    """A larger object has pair distances and heights in bins every learned view left empty; with those
    features divided by 1e-9 it lay ~1e9 away (a recognition line once printed 679337912.97 against a
    threshold of 28.76). Now it is novel at a distance of the order of the thresholds."""
    m, describe, rng = box_memory
    big = describe(_box_cloud(rng, (0.5, 0.5, 1.4)))
    r = m.recognize(big)
    assert not r.found and "novel" in r.reason
    assert 30.0 < _distance(r.reason) < 2000.0, r.reason


def test_one_pair_in_a_bin_no_stored_view_had_does_not_make_a_known_object_novel(box_memory):
    """A new view of the tall box with one of its 4000 d2 pairs moved to a far distance bin that every stored
    view left empty (a stray point's pair): that share alone once put the box ~1.6e7 away, novel."""
    m, describe, rng = box_memory
    view = describe(_box_cloud(rng, (0.3, 0.3, 0.45)))
    assert m.recognize(view).name == "tall box"
    stored = np.vstack([m._views[c] for c in m._views])
    far_bin = 64 + 24  # pairs 1.2-1.25 m apart: beyond both boxes
    assert not stored[:, far_bin].any()
    view[far_bin] += 1 / 4000
    view[far_bin - 20] -= 1 / 4000
    r = m.recognize(view)
    assert r.found and r.name == "tall box", r.reason
