"""pointcog dataset: determinism across workers and backends, crash safety, verify, COCO and Open3D clients."""

from __future__ import annotations

import importlib.util
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from pointcog.types import BANDS
from sim.data.dataset import DatasetSpec, generate, verify

REPO = Path(__file__).resolve().parents[2]
SPEC = DatasetSpec(scenes=6, seed=11, shard_scenes=2)
CLI = [sys.executable, "-c", "import sys; from sim.cli import main; sys.exit(main())"]


def _cli(*args: str, **kw) -> subprocess.CompletedProcess:
    return subprocess.run([*CLI, *args], cwd=REPO, capture_output=True, text=True, timeout=240, **kw)


@pytest.fixture(scope="module")
def reference(tmp_path_factory) -> Path:
    """The uninterrupted, in-process (1 worker) dataset every other run is compared with."""
    out = tmp_path_factory.mktemp("ref") / "ds"
    generate(SPEC, out, workers=1, progress=False)
    return out


def _args(out: Path, *extra: str) -> list[str]:
    return [
        "dataset",
        "--scenes",
        str(SPEC.scenes),
        "--seed",
        str(SPEC.seed),
        "--shard-scenes",
        str(SPEC.shard_scenes),
        "--out",
        str(out),
        *extra,
    ]


def test_layout_and_verify_ok(reference: Path) -> None:
    meta = json.loads((reference / "dataset.json").read_text())
    assert meta["schema_version"] == 1 and meta["seed"] == SPEC.seed
    assert meta["intrinsics"]["width"] == 640 and meta["intrinsics"]["height"] == 480
    assert meta["counts"]["frames"] == 6 and sum(meta["counts"]["band"].values()) == 6
    for kind, ext in (("rgb", "png"), ("depth", "png"), ("mask", "png"), ("truth", "json")):
        assert len(list((reference / kind).glob(f"*.{ext}"))) == 6
    listed = [line.split("  ", 1)[1] for line in (reference / "manifest.sha256").read_text().splitlines()]
    on_disk = sorted(p.relative_to(reference).as_posix() for p in reference.rglob("*") if p.is_file())
    assert sorted(listed) == [p for p in on_disk if p != "manifest.sha256"]
    report = verify(reference)
    assert report.ok and report.frames == 6, report.problems


def test_root_files_use_the_rendered_frames_annotations(reference: Path, tmp_path: Path) -> None:
    """The COCO file takes the annotations the render handed over (the same as decoding the masks again: the
    runs above match byte for byte), and decodes the masks of frames it was not given (kept shards)."""
    from pointcog.data import read_json, read_png
    from sim.data.dataset import _frame_coco, write_root_files

    out = _copy(reference, tmp_path / "c")
    coco_file = out / "annotations.coco.json"
    mask0 = read_png(out / "mask" / "000000.png", 1, np.uint16, (480, 640))
    given = _frame_coco(mask0, read_json(out / "truth" / "000000.json"), 0)
    assert given and given[0]["id"] == 1
    write_root_files(out, SPEC, {0: given})
    assert coco_file.read_bytes() == (reference / "annotations.coco.json").read_bytes()
    doctored = [{**a, "area": a["area"] + 1} for a in given]
    write_root_files(out, SPEC, {0: doctored})
    areas = [a["area"] for a in json.loads(coco_file.read_text())["annotations"] if a["image_id"] == 1]
    assert areas == [a["area"] + 1 for a in given]


def test_two_workers_same_bytes(reference: Path, tmp_path: Path) -> None:
    r = _cli(*_args(tmp_path / "w2", "--workers", "2"))
    assert r.returncode == 0, r.stderr
    assert "frames/s" not in r.stderr and "ETA" not in r.stderr  # no progress bar: stderr is not a terminal
    assert (tmp_path / "w2" / "manifest.sha256").read_bytes() == (reference / "manifest.sha256").read_bytes()


def test_two_spawned_workers_same_bytes(reference: Path, tmp_path: Path) -> None:
    """This process has rendered (the reference), so its workers cannot be forked (the CLI run above forks
    them): they are spawned, and the driver renders too. Same bytes."""
    from sim.data.dataset import _can_fork

    assert not _can_fork()
    generate(SPEC, tmp_path / "spawned", workers=2, progress=False)
    assert (tmp_path / "spawned" / "manifest.sha256").read_bytes() == (reference / "manifest.sha256").read_bytes()


@pytest.mark.skipif(importlib.util.find_spec("ray") is None, reason="ray is not installed (pip install 'pointcog[ray]')")
def test_ray_backend_same_bytes(reference: Path, tmp_path: Path) -> None:
    r = _cli(*_args(tmp_path / "ray", "--workers", "2", "--backend", "ray"))
    assert r.returncode == 0, r.stderr[-3000:]
    assert (tmp_path / "ray" / "manifest.sha256").read_bytes() == (reference / "manifest.sha256").read_bytes()


def test_sigkill_then_resume_and_repair(reference: Path, tmp_path: Path) -> None:
    out = tmp_path / "killed"
    proc = subprocess.Popen([*CLI, *_args(out)], cwd=REPO, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 120
    try:
        while time.time() < deadline and not (out / "shards" / "0000.sha256").exists():
            time.sleep(0.05)
        assert (out / "shards" / "0000.sha256").exists(), "no shard finished in time"
    finally:
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
    assert not (out / "manifest.sha256").exists()
    assert _cli(*_args(out)).returncode == 2  # refuses to overwrite a run without --resume
    r = _cli(*_args(out, "--resume", "--json"))
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["kept_shards"] >= 1
    assert (out / "manifest.sha256").read_bytes() == (reference / "manifest.sha256").read_bytes()

    # Corrupt one file of a finished shard: resume regenerates that shard, and only it.
    victim = out / "depth" / "000003.png"
    data = bytearray(victim.read_bytes())
    data[len(data) // 2] ^= 0xFF
    victim.write_bytes(bytes(data))
    r = _cli(*_args(out, "--resume", "--json"))
    summary = json.loads(r.stdout)
    assert summary["rendered_shards"] == 1 and summary["kept_shards"] == 2
    assert (out / "manifest.sha256").read_bytes() == (reference / "manifest.sha256").read_bytes()


def _copy(src: Path, dst: Path) -> Path:
    import shutil

    shutil.copytree(src, dst)
    return dst


@pytest.mark.parametrize("damage", ["corrupt_png", "truncated_json", "missing_file", "schema_version"])
def test_verify_names_file_and_problem(reference: Path, tmp_path: Path, damage: str) -> None:
    from pointcog.data import Dataset, DatasetError

    ds = _copy(reference, tmp_path / damage)
    if damage == "corrupt_png":
        rel = "rgb/000002.png"
        p = ds / rel
        p.write_bytes(p.read_bytes()[:200] + b"\0" * 5000 + p.read_bytes()[5200:])
        expect = "PNG"
    elif damage == "truncated_json":
        rel = "truth/000004.json"
        p = ds / rel
        p.write_bytes(p.read_bytes()[:300])
        expect = "JSON"
    elif damage == "missing_file":
        rel = "mask/000001.png"
        (ds / rel).unlink()
        expect = "missing"
    else:
        rel = "dataset.json"
        meta = json.loads((ds / rel).read_text())
        meta["schema_version"] = 99
        (ds / rel).write_text(json.dumps(meta))
        expect = "schema_version"
    r = _cli("dataset", "verify", str(ds), "--json")
    assert r.returncode == 1
    report = json.loads(r.stdout)
    assert report["ok"] is False
    mine = [p for p in report["problems"] if p["file"] == rel]
    assert any(expect.lower() in p["problem"].lower() for p in mine), report["problems"]

    with pytest.raises(DatasetError) as err:
        data = Dataset(ds)
        index = int(Path(rel).stem)
        _ = data[index]
    assert rel in str(err.value).replace(os.sep, "/") and expect.lower() in str(err.value).lower()


def test_mask_disagreeing_with_truth_is_reported(reference: Path, tmp_path: Path) -> None:
    import cv2

    ds = _copy(reference, tmp_path / "mask")
    m = cv2.imread(str(ds / "mask/000000.png"), cv2.IMREAD_UNCHANGED)
    m[:10, :10] = 77
    cv2.imwrite(str(ds / "mask/000000.png"), m)
    problems = verify(ds).problems
    assert any(p["file"] == "mask/000000.png" and "77" in p["problem"] for p in problems)
    assert any(p["file"] == "mask/000000.png" and "SHA-256" in p["problem"] for p in problems)


def test_hand_distance_in_requested_band(reference: Path) -> None:
    for t in sorted((reference / "truth").glob("*.json")):
        truth = json.loads(t.read_text())
        band = truth["dataset"]["requested_band"]
        lo, hi = BANDS[band]
        assert truth["band"] == band and lo <= truth["hand_distance"] < hi, t.name


def test_views_are_distinct_poses(tmp_path: Path) -> None:
    spec = DatasetSpec(scenes=1, seed=5, views=2, shard_scenes=1)
    generate(spec, tmp_path / "v", progress=False)
    a, b = (json.loads((tmp_path / "v" / "truth" / f"00000{i}.json").read_text()) for i in (0, 1))
    assert a["dataset"]["scene_index"] == b["dataset"]["scene_index"] == 0
    assert a["dataset"]["split"] == b["dataset"]["split"]
    assert not np.allclose(a["T_world_camera"], b["T_world_camera"])
    assert a["band"] == b["band"] == "close"
    assert verify(tmp_path / "v").ok


def _views_fail_for(monkeypatch, failing) -> None:
    """sample_views raises NoViewsError for scenes whose seed is in ``failing`` (None: for every scene)."""
    import sim.scene.sampler as sampler

    real = sampler.sample_views

    def flaky(scene, k, seed, band=None):
        if failing is None or scene.seed in failing:
            raise sampler.NoViewsError(f"sample_views: found only 1 of {k} views in band {band!r} for scene {scene.name!r}")
        return real(scene, k, seed, band)

    monkeypatch.setattr(sampler, "sample_views", flaky)


def test_scene_without_views_is_redrawn(monkeypatch, tmp_path: Path) -> None:
    from sim.data.dataset import SCENE_RETRIES, scene_and_views, scene_of
    from sim.scene.sampler import scene_seed

    spec = DatasetSpec(scenes=1, seed=5, views=2, shard_scenes=1)
    plain = scene_of(spec, 0)
    assert scene_of(spec, 0, retry=0).to_dict() == plain.to_dict()
    _views_fail_for(monkeypatch, {plain.seed})
    scene, views, retry = scene_and_views(spec, 0)
    assert retry == 1 and len(views) == 2 and scene.seed == scene_seed(5, 0, 1) != plain.seed
    generate(spec, tmp_path / "r", progress=False)
    truths = [json.loads((tmp_path / "r" / "truth" / f"00000{i}.json").read_text()) for i in (0, 1)]
    assert [t["dataset"]["scene_retry"] for t in truths] == [1, 1] and truths[0]["seed"] == scene.seed
    assert [t["band"] for t in truths] == ["close", "close"]
    meta = json.loads((tmp_path / "r" / "dataset.json").read_text())
    assert meta["seeds"]["scene_retries"] == {"0": 1} and "retry=" in meta["seeds"]["scene"]
    assert verify(tmp_path / "r").ok

    _views_fail_for(monkeypatch, None)
    with pytest.raises(RuntimeError, match=rf"seed=5: scene 0 has no 2 views in band 'close' in {SCENE_RETRIES + 1} draws"):
        scene_and_views(spec, 0)


def test_seed_1606_scene_162_gets_its_views_on_a_redraw() -> None:
    """The reported failure (``--sampler train --views 2 --seed 1606``: 1 of 2 close views for scene 162)."""
    from sim.data.dataset import scene_and_views

    scene, views, retry = scene_and_views(DatasetSpec(scenes=400, seed=1606, views=2, sampler="train"), 162)
    assert retry == 1 and len(views) == 2 and scene.name == "scene-000162"


def _coco(reference: Path):
    pytest.importorskip("pycocotools", reason="pycocotools is in the dev extra")
    from pycocotools.coco import COCO

    return COCO(str(reference / "annotations.coco.json"))


@pytest.mark.parametrize("iou_type", ["bbox", "segm"])
def test_coco_loads_and_gt_as_detections_gives_ap_1(reference: Path, iou_type: str) -> None:
    from pycocotools.cocoeval import COCOeval

    gt = _coco(reference)
    dets = [
        {"image_id": a["image_id"], "category_id": a["category_id"], "bbox": a["bbox"], "segmentation": a["segmentation"], "score": 1.0}
        for a in gt.loadAnns(gt.getAnnIds())
    ]
    assert dets
    if iou_type == "bbox":
        for d in dets:
            del d["segmentation"]
    ev = COCOeval(gt, gt.loadRes(dets), iou_type)
    ev.evaluate()
    ev.accumulate()
    ev.summarize()
    assert ev.stats[0] == pytest.approx(1.0) and ev.stats[1] == pytest.approx(1.0)  # AP, AP at IoU 0.5


def test_coco_masks_are_the_instance_masks_bit_for_bit(reference: Path) -> None:
    """annToMask of every annotation is the frame's instance mask of its ids; every visible instance is
    annotated, once, under its class; the pointed target is marked."""
    from pointcog.data import Dataset
    from sim.world.objects import CLASSES

    gt = _coco(reference)
    names = {c["id"]: c["name"] for c in gt.loadCats(gt.getCatIds())}
    assert sorted(names.values()) == sorted(["hand", "human", "other_hand", *CLASSES, "distractor", "other_object"])
    assert [names[i] for i in (1, 2)] == ["hand", "human"]
    data, targets, objects = Dataset(reference), 0, 0
    for sample in data:
        anns = gt.loadAnns(gt.getAnnIds(imgIds=[sample.index + 1]))
        ids = np.unique(sample.mask)
        visible = {o.id: o for o in sample.truth.objects if o.visible_pixels}
        expected = {n for n, i in (("hand", 5), ("other_hand", 6)) if i in ids}
        if np.isin([4, 5, 6], ids).any():  # the human is the body with both hands: a hand alone in view is one too
            expected.add("human")
        assert {a["object_id"] for a in anns} == expected | set(visible)
        for a in anns:
            m = np.isin(sample.mask, a["instance_ids"])
            assert np.array_equal(gt.annToMask(a).astype(bool), m), (sample.index, a["object_id"])
            assert a["area"] == int(m.sum()) and a["iscrowd"] == 0
            ys, xs = np.nonzero(m)
            assert a["bbox"] == [xs.min(), ys.min(), xs.max() + 1 - xs.min(), ys.max() + 1 - ys.min()]
            if a["object_id"] in visible:
                objects += 1
                assert names[a["category_id"]] == a["class"] == visible[a["object_id"]].class_name
                assert a["is_target"] == (a["object_id"] == sample.truth.target_id)
                targets += a["is_target"]
        human = next((a for a in anns if a["object_id"] == "human"), None)
        if human is not None:
            x0, y0, x1, y1 = sample.truth.human_box
            assert human["bbox"] == [x0, y0, x1 - x0, y1 - y0] and set(human["instance_ids"]) == {4, 5, 6}
    assert objects >= 6 and targets >= 1


def test_coco_distractors_have_their_category(tmp_path: Path) -> None:
    spec = DatasetSpec(scenes=2, seed=3, shard_scenes=1, sampler="train-clutter")
    generate(spec, tmp_path / "c", progress=False)
    coco = json.loads((tmp_path / "c" / "annotations.coco.json").read_text())
    distractor = next(c["id"] for c in coco["categories"] if c["name"] == "distractor")
    got = [a for a in coco["annotations"] if a["class"].startswith("distractor_")]
    assert got and all(a["category_id"] == distractor and not a["is_target"] for a in got)


def test_open3d_cloud_matches_backprojection(reference: Path) -> None:
    import open3d as o3d

    from pointcog.data import Dataset

    data = Dataset(reference)
    k = data.intrinsics
    color = o3d.io.read_image(str(reference / "rgb/000000.png"))
    depth = o3d.io.read_image(str(reference / "depth/000000.png"))
    rgbd = o3d.geometry.RGBDImage.create_from_color_and_depth(
        color, depth, depth_scale=1000.0, depth_trunc=100.0, convert_rgb_to_intensity=False
    )
    pin = o3d.camera.PinholeCameraIntrinsic(k.width, k.height, k.fx, k.fy, k.cx, k.cy)
    cloud = np.asarray(o3d.geometry.PointCloud.create_from_rgbd_image(rgbd, pin).points)
    sample = data[0]
    ours = k.backproject(sample.frame.depth)[sample.frame.depth > 0]
    assert len(cloud) == len(ours) > 1000
    assert np.abs(cloud - ours).max() < 1e-3


def test_one_process_world_serves_every_shard_and_keeps_only_its_floor(reference: Path, tmp_path: Path) -> None:
    """The in-process run (the reference fixture) rendered its shards in this process's one World, which
    its collision-free scenes leave holding the floor alone; a second run reuses it, with the same bytes."""
    from sim.data import dataset

    world = dataset._process_world()
    assert not world.closed and set(world.bodies) == {"floor"}
    generate(SPEC, tmp_path / "again", workers=1, progress=False)
    assert dataset._process_world() is world and set(world.bodies) == {"floor"}
    assert (tmp_path / "again" / "manifest.sha256").read_bytes() == (reference / "manifest.sha256").read_bytes()


def test_a_forked_worker_renders_in_the_world_it_inherits() -> None:
    """A forked worker's World is its parent's (a copy of the DIRECT client): it adds and removes bodies
    there without touching the parent's, which keeps its floor alone."""
    import pybullet as p

    from sim.data import dataset

    world = dataset._process_world()
    pid = os.fork()
    if pid == 0:  # the child: report through its exit status only
        ok = False
        try:
            inherited = dataset._process_world()
            shape = p.createCollisionShape(p.GEOM_SPHERE, radius=0.1, physicsClientId=inherited.client)
            inherited.add_body("ball", p.createMultiBody(1.0, shape, physicsClientId=inherited.client))
            ok = inherited is world and p.getNumBodies(physicsClientId=inherited.client) == 2
            inherited.reset()
            ok = ok and set(inherited.bodies) == {"floor"} and p.getNumBodies(physicsClientId=inherited.client) == 1
        finally:
            os._exit(0 if ok else 1)
    _, status = os.waitpid(pid, 0)
    assert os.waitstatus_to_exitcode(status) == 0
    assert dataset._process_world() is world and set(world.bodies) == {"floor"}
    assert p.getNumBodies(physicsClientId=world.client) == 1


def test_preload_fills_the_first_scene_caches() -> None:
    """What a forked worker would otherwise build at its first scene is there before the fork: the robot's
    meshes, the Kinect tables, the EGL bindings (but not pyrender's EGL platform, whose import marks a
    process that cannot fork; the forked CLI run above shows _preload leaves none)."""
    from sim.data.dataset import _preload
    from sim.sensor import kinect
    from sim.world import robot

    robot._cached_meshes.cache_clear()
    kinect._normal_table.cache_clear()
    _preload(DatasetSpec(scenes=1, seed=1, sampler="mannequin"))  # mannequins: no Anny rig to load
    assert robot._cached_meshes.cache_info().currsize == 1 and kinect._normal_table.cache_info().currsize == 1
    assert "OpenGL.EGL" in sys.modules and "OpenGL.arrays.numpymodule" in sys.modules
