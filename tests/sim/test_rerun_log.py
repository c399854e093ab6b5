"""pointcog run --record: the Rerun recording holds boxes, masks, ground truth, orbit plan and memory, in time order."""

from __future__ import annotations

import json
import os
from pathlib import Path

os.environ.setdefault("PYOPENGL_PLATFORM", "egl")

import pytest

rr = pytest.importorskip("rerun", reason="rerun-sdk is the optional `rerun` extra (pip install 'pointcog[rerun]')")
chunk = pytest.importorskip("rerun.chunk", reason="reading a recording back needs rerun-sdk's rerun.chunk (>= 0.30)")

from sim.cli import main  # noqa: E402
from tests.conftest import SCENES  # noqa: E402


@pytest.fixture(scope="module")
def recording(tmp_path_factory) -> tuple[Path, dict[str, list[tuple[int | None, dict]]]]:
    """Two demo episodes (learn with 4 views, then recognise), read back: entity -> [(frame, columns)]."""
    out = tmp_path_factory.mktemp("rerun")
    assert (
        main(
            [
                "run",
                str(SCENES / "demo.yaml"),
                "--out",
                str(out),
                "--boxes",
                "truth",
                "--views",
                "4",
                "--episodes",
                "2",
                "--record",
                str(out / "run.rrd"),
            ]
        )
        == 0
    )
    entities: dict[str, list[tuple[int | None, dict]]] = {}
    for c in chunk.RrdReader(out / "run.rrd").stream().to_chunks():
        rb = c.to_record_batch()
        names = rb.schema.names
        frames = rb.column("frame").to_pylist() if "frame" in names else [None] * rb.num_rows
        for i, f in enumerate(frames):
            row = {n.split(":")[-2].rsplit("/", 1)[-1] + ":" + n.split(":")[-1]: rb.column(n)[i].as_py() for n in names if ":" in n}
            entities.setdefault(c.entity_path.lstrip("/"), []).append((f, row))
    return out, entities


def _one(entities, path: str) -> dict:
    ((_, row),) = entities[path]
    return row


def test_pointing_frame_comes_before_the_orbit_views(recording):
    _, ent = recording
    first = [f for f, _ in ent["world/ep001/camera/rgb"]]
    orbit = [f for f, _ in ent["world/ep001/orbit/camera/rgb"]]
    assert first == [0] and sorted(orbit) == [1, 2, 3, 4]
    assert [f for f, _ in ent["world/ep002/camera/rgb"]] == [5]


def test_boxes_2d_and_3d_with_labels(recording):
    out, ent = recording
    rec = json.loads((out / "episodes" / "001.json").read_text())
    boxes = _one(ent, "world/ep001/camera/boxes")["Boxes2D:labels"]
    n_cand = len(rec["stages"]["objects"]["candidates"])
    assert boxes[:2] == ["hand", "human"] and len(boxes) == 2 + n_cand
    assert f"candidate {rec['decision']['target_index']} (chosen)" in boxes
    truth2d = _one(ent, "world/ep001/camera/truth_boxes")["Boxes2D:labels"]
    assert len(truth2d) == sum(o["box_2d"] is not None for o in rec["truth"]["objects"])
    objects = _one(ent, "world/ep001/truth/objects")
    assert len(objects["Boxes3D:labels"]) == len(rec["truth"]["objects"]) and "can (trash_can)" in objects["Boxes3D:labels"]
    assert _one(ent, "world/ep001/truth/person")["Boxes3D:labels"] == ["person"]
    assert len(_one(ent, "world/ep001/candidates/boxes")["Boxes3D:labels"]) == n_cand


def test_masks_are_segmentation_images_with_class_labels(recording):
    _, ent = recording
    assert len(ent["world/ep001/camera/mask"]) == 1 and len(ent["world/ep001/orbit/camera/mask"]) == 4
    ((frame, ctx),) = ent["world/ep001"]
    assert frame is None  # static: it labels the pointing frame's and the orbit's masks
    text = json.dumps(ctx)
    for label in ("human", "hand", "floor", "can (trash_can)"):
        assert f'"{label}' in text


def test_orbit_plan_path_and_memory_decisions(recording):
    out, ent = recording
    rec = json.loads((out / "episodes" / "001.json").read_text())
    vp = _one(ent, "world/ep001/orbit_plan/viewpoints")["Points3D:labels"]
    assert len(vp) == len(rec["stages"]["learning"]["plan"]["viewpoints"]) and vp[0].startswith("viewpoint 0 (")
    assert _one(ent, "world/ep001/orbit_plan/circle")["LineStrips3D:labels"] == ["orbit plan"]
    assert _one(ent, "world/ep001/robot_path")["LineStrips3D:labels"] == ["true path", "odometry path"]
    (m1,) = _one(ent, "world/ep001/memory")["TextLog:text"]
    (m2,) = _one(ent, "world/ep002/memory")["TextLog:text"]
    assert m1.startswith("memory before: empty") and "learned 4 views as trash_can" in m1
    assert "recognised trash_can" in m2 and m2.endswith("memory after: trash_can")
    assert "world/ep002/orbit_plan/circle" not in ent  # recognised: no orbit
