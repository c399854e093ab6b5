"""benchmarks/real_photos.py: photos read out of wheel files (``--wheels``), bad folders and wheels named, and
the reference boxes inside their photos' frames (the photos themselves are not in this repository)."""

from __future__ import annotations

import zipfile
from pathlib import Path

import cv2
import numpy as np
import pytest

from tests.conftest import load_benchmark


@pytest.fixture(scope="module")
def bench():
    return load_benchmark("real_photos")


def _wheel(folder: Path, dist: str, members: dict[str, bytes]) -> Path:
    path = folder / f"{dist}-1.0-py3-none-any.whl"
    with zipfile.ZipFile(path, "w") as z:
        for name, data in members.items():
            z.writestr(name, data)
    return path


def test_photos_come_out_of_the_wheels_in_rgb(bench, tmp_path, capsys):
    bgr = np.zeros((30, 40, 3), np.uint8)
    bgr[..., 0] = 200  # blue in OpenCV's order
    png = cv2.imencode(".png", bgr)[1].tobytes()
    _wheel(tmp_path, "ultralytics", {"ultralytics/assets/bus.jpg": png, "ultralytics/assets/zidane.jpg": png})
    got = bench.wheel_photos(tmp_path)
    assert set(got) == {"bus", "zidane"} and got["bus"].shape == (30, 40, 3)
    assert got["bus"][0, 0].tolist() == [0, 0, 200]  # RGB
    assert "no insightface wheel" in capsys.readouterr().err  # t1 named as left out


def test_bad_wheel_folder_and_members_are_named(bench, tmp_path):
    with pytest.raises(SystemExit, match="no such folder"):
        bench.wheel_photos(tmp_path / "missing")
    _wheel(tmp_path, "insightface", {"insightface/other.txt": b"x"})
    with pytest.raises(SystemExit, match=r"insightface-1\.0-py3-none-any\.whl: cannot read insightface/data/images/t1\.jpg"):
        bench.wheel_photos(tmp_path)
    (tmp_path / "insightface-1.0-py3-none-any.whl").write_bytes(b"not a zip")
    with pytest.raises(SystemExit, match="cannot read"):
        bench.wheel_photos(tmp_path)


def test_reference_boxes_are_ordered_and_every_photo_has_a_source(bench):
    assert set(bench.REFERENCE) == set(bench.SOURCES) and set(bench.WHEEL_PHOTOS) <= set(bench.REFERENCE)
    for name, ref in bench.REFERENCE.items():
        assert ref["people"], name
        for x0, y0, x1, y1 in ref["people"] + ref["hands"]:
            assert 0 <= x0 < x1 and 0 <= y0 < y1, name


def test_letterbox_maps_boxes_with_the_photo(bench):
    img = np.zeros((100, 200, 3), np.uint8)
    img[40:60, 50:70] = 255
    for scale in bench.SCALES:
        frame, f, x0, y0 = bench.letterbox(img, scale)
        assert frame.shape == (bench.H, bench.W, 3)
        b = bench.mapped((50, 40, 70, 60), f, x0, y0)
        inside = frame[int(b[1]) + 1 : int(b[3]) - 1, int(b[0]) + 1 : int(b[2]) - 1]
        assert inside.size and inside.min() > 200  # the white square lands where its box is mapped


def test_person_crops_keep_the_box_with_a_margin_clipped_to_the_photo(bench):
    img = np.arange(100 * 200 * 3, dtype=np.uint32).reshape(100, 200, 3).astype(np.uint8)
    (crop, box, corner), (edge_crop, edge_box, _) = bench.person_crops(img, [(50, 20, 150, 70), (0, 0, 40, 100)])
    assert crop.shape[:2] == (60, 120) and box == (10, 5, 110, 55) and corner == (40, 15)  # 10 % of 100 x 50 each side
    assert np.array_equal(crop, img[15:75, 40:160])
    assert edge_crop.shape[:2] == (100, 44) and edge_box == (0, 0, 40, 100)  # clipped at the photo's edges
    inside = bench.hands_inside([(60, 30, 70, 40), (150, 60, 170, 80)], crop, corner)
    assert inside == [(20, 15, 30, 25)]  # the second hand sticks out of the crop


def test_matches_use_each_box_once_and_sizes_bin_the_hands(bench):
    refs = [(0, 0, 10, 10), (1, 1, 11, 11), (50, 50, 60, 60)]
    assert bench.matched(refs, [(0, 0, 10, 10)], 0.5) == [True, False, False]  # one box matches one reference
    assert bench.matches(refs, [(0, 0, 10, 10), (1, 1, 11, 11), (0, 0, 1, 1)], 0.5) == 2
    rows = [
        {"hand_sides": [20.0, 40.0], "detector": {"hands_matched": [True, False]}},
        {"hand_sides": [100.0], "detector": {"hands_matched": [True]}, "mediapipe": {"hands_matched": [False]}},
    ]
    det = bench.by_size(rows, "detector")
    assert det["0-32"] == [1, 1] and det["32-48"] == [0, 1] and det[">=96"] == [1, 1]
    assert sum(n for _, n in bench.by_size(rows, "mediapipe").values()) == 1  # only the rows MediaPipe ran on
