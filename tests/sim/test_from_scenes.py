"""pointcog dataset --from-scenes: the dataset format from scene files (sim.scene.sets), and scenes/benchmarks."""

from __future__ import annotations

import hashlib
import json
import math
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from pointcog.data import Dataset
from sim.data.dataset import verify
from sim.scene.sets import SceneSetError, SceneSetSpec, generate_scene_set, read_scene_files
from sim.scene.spec import load_scene

REPO = Path(__file__).resolve().parents[2]
BENCH = REPO / "scenes" / "benchmarks"
CLI = [sys.executable, "-c", "import sys; from sim.cli import main; sys.exit(main())"]
SMALL = "sensor: {width: 160, height: 120}\n"
POINTING = SMALL + (REPO / "scenes" / "far.yaml").read_text()
WAVING = (
    SMALL
    + """seed: 5
robot: {x: -0.6, y: 0.0, yaw_deg: 0.0, camera_pitch_deg: -10.0}
human: {x: 2.2, y: 0.0, yaw_deg: 180, gesture: wave, hand: left}
objects:
  - {id: can, class: trash_can, x: 1.4, y: -0.8}
"""
)


def _folder(root: Path, **files: str) -> Path:
    root.mkdir(parents=True, exist_ok=True)
    for name, text in files.items():
        (root / name).write_text(text)
    return root


@pytest.fixture(scope="module")
def scenes(tmp_path_factory) -> Path:
    return _folder(tmp_path_factory.mktemp("scenes") / "set", **{"a_point.yaml": POINTING, "b_wave.yaml": WAVING})


@pytest.fixture(scope="module")
def tiny(scenes: Path, tmp_path_factory) -> Path:
    """2 files x seeds 1,2 x 2 views = 8 frames at 160x120, in this process (1 worker)."""
    out = tmp_path_factory.mktemp("ref") / "ds"
    generate_scene_set(SceneSetSpec(read_scene_files([scenes]), seeds=(1, 2), views=2, shard_scenes=2), out, progress=False)
    return out


def _manifest(root: Path) -> bytes:
    return (root / "manifest.sha256").read_bytes()


def test_verify_ok_and_read_by_dataset(tiny: Path, scenes: Path) -> None:
    report = verify(tiny)
    assert report.ok and report.frames == 8, report.problems
    data = Dataset(tiny)
    assert len(data) == 8 and data.counts()["split"] == {"test": 8}
    assert len(Dataset(tiny, is_pointing=True)) == 4 and len(Dataset(tiny, split="test", gesture="wave")) == 4
    meta = json.loads((tiny / "dataset.json").read_text())
    digests = {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in scenes.glob("*.yaml")}
    assert {f["file"]: f["sha256"] for f in meta["scene_files"]} == digests
    assert meta["counts"]["scene_file"] == {"a_point.yaml": 4, "b_wave.yaml": 4}
    assert [f["scene_file"] for f in meta["frames"]] == (["a_point.yaml"] * 2 + ["b_wave.yaml"] * 2) * 2
    for s in data:
        ds = json.loads((tiny / "truth" / f"{s.index:06d}.json").read_text())["dataset"]
        assert ds["scene_sha256"] == digests[ds["scene_file"]] and ds["seed"] == (1 if s.index < 4 else 2)
        assert s.truth.seed == ds["scene_seed"] and s.frame.rgb.shape == (120, 160, 3)
    first, second = (json.loads((tiny / "truth" / f"00000{i}.json").read_text()) for i in (0, 1))
    assert first["dataset"]["robot"] == {"x": -1.0, "y": 0.0, "yaw_deg": 0.0, "camera_pitch_deg": -2.0}  # view 0: the file's pose
    assert first["dataset"]["robot"] != second["dataset"]["robot"] and first["band"] == second["band"] == "far"


def test_same_seeds_same_bytes_in_another_process_with_two_workers(tiny: Path, scenes: Path, tmp_path: Path) -> None:
    out = tmp_path / "w2"
    r = subprocess.run(
        [
            *CLI,
            "dataset",
            "--from-scenes",
            str(scenes),
            "--seeds",
            "1,2",
            "--views",
            "2",
            "--shard-scenes",
            "2",
            "--workers",
            "2",
            "--out",
            str(out),
            "--quiet",
        ],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=240,
    )
    assert r.returncode == 0, r.stderr
    assert _manifest(out) == _manifest(tiny) and verify(out).ok
    r = subprocess.run(
        [
            *CLI,
            "dataset",
            "--from-scenes",
            str(scenes),
            "--seeds",
            "1,2",
            "--views",
            "2",
            "--shard-scenes",
            "2",
            "--out",
            str(out),
            "--resume",
            "--json",
            "--quiet",
        ],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=240,
    )
    assert r.returncode == 0 and json.loads(r.stdout)["rendered_shards"] == 0, r.stderr


def test_spawned_workers_same_bytes(tiny: Path, scenes: Path, tmp_path: Path) -> None:
    """This process has rendered (the reference), so its workers are spawned and get the spec pickled."""
    from sim.data.dataset import _can_fork

    assert not _can_fork()
    out = tmp_path / "spawned"
    generate_scene_set(SceneSetSpec(read_scene_files([scenes]), seeds=(1, 2), views=2, shard_scenes=2), out, workers=2, progress=False)
    assert _manifest(out) == _manifest(tiny)


def test_other_seeds_other_frames(tiny: Path, scenes: Path, tmp_path: Path) -> None:
    out = tmp_path / "s13"
    generate_scene_set(SceneSetSpec(read_scene_files([scenes]), seeds=(1, 3), views=2, shard_scenes=2), out, progress=False)
    for i in range(4):  # seed 1's frames come first, the same bytes
        for kind in ("rgb", "depth", "mask", "truth"):
            ext = "json" if kind == "truth" else "png"
            assert (out / kind / f"00000{i}.{ext}").read_bytes() == (tiny / kind / f"00000{i}.{ext}").read_bytes()
    for i in range(4, 8):  # seed 3 against seed 2: another person, other views, other noise
        for kind, ext in (("rgb", "png"), ("depth", "png"), ("truth", "json")):
            assert (out / kind / f"00000{i}.{ext}").read_bytes() != (tiny / kind / f"00000{i}.{ext}").read_bytes(), (kind, i)
    assert _manifest(out) != _manifest(tiny) and verify(out).ok


BAD_SCENES = {
    "yaml": ("seed: [1, 2\n", "bad.yaml: <yaml>: not valid YAML"),
    "unknown_field": (
        POINTING.replace("camera_pitch_deg: -2.0}", "camera_pitch_deg: -2.0, wheels: 3}"),
        "bad.yaml: robot.wheels: unknown field",
    ),
    "bad_value": (POINTING.replace("x: 3.2,", "x: 99.0,"), "bad.yaml: human.x: 99.0 is out of range"),
}


@pytest.mark.parametrize("case", sorted(BAD_SCENES))
def test_bad_scene_file_is_named_with_its_problem(case: str, tmp_path: Path, capsys) -> None:
    from sim.cli import main

    text, message = BAD_SCENES[case]
    folder = _folder(tmp_path / "scenes", **{"good.yaml": POINTING, "bad.yaml": text})
    out = tmp_path / "out"
    assert main(["dataset", "--from-scenes", str(folder), "--seeds", "1", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert message in err and "good.yaml" not in err, err
    assert not out.exists()


@pytest.mark.parametrize("case", ["missing_file", "empty_folder", "scenes_flag"])
def test_missing_or_empty_scene_source_is_named(case: str, tmp_path: Path, capsys) -> None:
    from sim.cli import main

    (tmp_path / "empty").mkdir()
    args, message = {
        "missing_file": ([str(tmp_path / "nope.yaml")], "nope.yaml: no such scene file or folder"),
        "empty_folder": ([str(tmp_path / "empty")], "empty: no scene files (*.yaml) in this folder"),
        "scenes_flag": ([str(BENCH / "left_hand.yaml"), "--scenes", "4"], "--scenes do(es) not apply"),
    }[case]
    out = tmp_path / "out"
    assert main(["dataset", "--from-scenes", *args, "--out", str(out)]) == 2
    assert message in capsys.readouterr().err
    assert not out.exists()


def test_scene_without_views_fails_before_writing(monkeypatch, scenes: Path, tmp_path: Path) -> None:
    import sim.scene.sets as scene_sets

    monkeypatch.setattr(scene_sets, "VIEW_TRIES", 0)
    scene_sets._views.cache_clear()
    spec = SceneSetSpec(read_scene_files([scenes]), seeds=(7,), views=2)
    with pytest.raises(SceneSetError, match=r"a_point.yaml \(seed 7\): found only 1 of 2 views"):
        generate_scene_set(spec, tmp_path / "out", progress=False)
    assert not (tmp_path / "out").exists()
    scene_sets._views.cache_clear()


def test_spec_refuses_repeated_seeds_and_bad_views(scenes: Path) -> None:
    files = read_scene_files([scenes])
    with pytest.raises(SceneSetError, match="seeds must differ"):
        SceneSetSpec(files, seeds=(1, 1))
    with pytest.raises(SceneSetError, match="views must be >= 1"):
        SceneSetSpec(files, views=0)
    assert SceneSetSpec(files, profile="clean").scene(1).sensor.profile == "clean"
    assert SceneSetSpec(files).scene(1).sensor.profile == "kinect"  # the file's own
    assert SceneSetSpec(files).scene(0).seed == 303 and SceneSetSpec(files, seeds=(4,)).scene(0).seed != 303


def test_eval_commands_run_on_a_scene_set(tiny: Path, capsys) -> None:
    from sim.cli import main

    assert main(["eval", "direction", "--data", str(tiny), "--method", "finger+", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["n"] == 4
    assert main(["eval", "target", "--data", str(tiny), "--ray", "truth", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["ray"] == "truth"
    assert main(["eval", "gesture", "--data", str(tiny), "--json"]) == 0
    assert set(json.loads(capsys.readouterr().out)["splits"]) == {"test"}


# --------------------------------------------------------------------------- scenes/benchmarks

CASES = ("toward_robot", "left_hand", "wrist_30deg", "eight_objects", "hand_4_4m", "profile_near_hand", "profile_far_hand", "hidden_target")


def _truth(scene):
    from sim.world.simulation import Simulation

    small = replace(scene, sensor=replace(scene.sensor, width=160, height=120))
    with Simulation(small, collisions=False) as sim:
        return sim.render().truth


@pytest.fixture(scope="module")
def benchmarks() -> dict[str, tuple]:
    """name -> (scene, truth at 160x120) for every benchmark scene."""
    files = read_scene_files([BENCH])  # every file loads and is validated
    out = {}
    for f in files:
        scene = load_scene(BENCH / f.file)
        out[Path(f.file).stem] = (scene, _truth(scene))
    return out


def test_benchmarks_cover_the_cases(benchmarks: dict) -> None:
    assert set(CASES) <= set(benchmarks)
    gestures = {scene.human.gesture for scene, _ in benchmarks.values() if scene.human.gesture not in ("point", "point-thumb-out")}
    assert len(gestures) >= 4, gestures
    assert len({scene.seed for scene, _ in benchmarks.values()}) == len(benchmarks)


def test_benchmark_rays_pass_through_their_targets(benchmarks: dict) -> None:
    for name, (_scene, t) in benchmarks.items():
        if not t.is_pointing:
            assert t.ray_world is None and t.target_id is None, name
            continue
        target = t.object(t.target_id)
        centre = (target.box_min_world + target.box_max_world) / 2
        assert t.ray_world.distance_to(centre[None])[0] < 0.02, name
        assert np.dot(centre - t.ray_world.origin, t.ray_world.direction) > 0, name
        assert t.hand_box is not None and target.visible_pixels > 0, name


def test_benchmarks_are_the_cases_they_say(benchmarks: dict) -> None:
    def at(name: str):
        return benchmarks[name]

    assert at("toward_robot")[1].ray_camera.direction[2] < -0.7  # the finger points at the camera
    assert at("left_hand")[1].hand_side == "left"
    assert max(abs(v) for v in at("wrist_30deg")[0].human.wrist_deviation_deg) == 30.0
    objects = at("eight_objects")[0].objects
    xy = np.array([(o.x, o.y) for o in objects])
    gaps = np.linalg.norm(xy[:, None] - xy[None], axis=2) + np.eye(len(xy)) * 9
    assert len(objects) == 8 and gaps.min(axis=1).max() <= 0.4
    assert 4.3 <= at("hand_4_4m")[1].hand_distance < 4.5
    for name in ("profile_near_hand", "profile_far_hand"):
        scene, t = at(name)
        to_person = np.array([scene.human.x, scene.human.y]) - t.T_world_camera[:2, 3]
        heading = math.radians(scene.human.yaw_deg)
        cos = abs(np.dot(to_person / np.linalg.norm(to_person), (math.cos(heading), math.sin(heading))))
        assert cos < math.sin(math.radians(20)), (name, cos)  # side-on: within 20 deg of perpendicular
    scene, t = at("hidden_target")
    seen = t.object(t.target_id).visible_pixels
    bare = _truth(replace(scene, objects=tuple(o for o in scene.objects if o.id != "bucket")))
    assert seen < 0.8 * bare.object(t.target_id).visible_pixels
