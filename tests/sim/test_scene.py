"""Scene files: every malformed kind is rejected with a message naming file, field and problem."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from sim.scene.spec import SceneError, load_scene, parse_scene

BAD = Path(__file__).resolve().parent.parent / "fixtures" / "scenes"

# fixture file -> (field named in the message, fragment of the message)
EXPECTED = {
    "bad_unknown_key.yaml": ("robot.wheels", "unknown field"),
    "bad_wrong_type.yaml": ("human.x", "must be a number"),
    "bad_nan.yaml": ("objects[1].x", "must be finite"),
    "bad_out_of_range.yaml": ("lighting.ambient", "out of range"),
    "bad_unknown_class.yaml": ("objects[1].class", "unknown class 'unicorn'"),
    "bad_missing_target.yaml": ("human.target", "is required for the pointing gesture"),
    "bad_target_not_found.yaml": ("human.target", "no object with id 'sofa'"),
    "bad_objects_overlap.yaml": ("objects[1]", "overlaps object 'can'"),
    "bad_object_overlaps_human.yaml": ("objects[1]", "overlaps the human"),
    "bad_unknown_gesture.yaml": ("human.gesture", "unknown value 'salute'"),
    "bad_unknown_profile.yaml": ("sensor.profile", "unknown value 'kinect2'"),
    "bad_duplicate_id.yaml": ("objects[1].id", "duplicate object id 'can'"),
    "bad_duplicate_key.yaml": ("<yaml>", "duplicate key 'seed'"),
    "bad_yaml_syntax.yaml": ("<yaml>", "not valid YAML"),
    "bad_outside_room.yaml": ("human.x", "out of range"),
    "bad_missing_seed.yaml": ("seed", "is required"),
}


def test_every_bad_fixture_is_covered():
    assert sorted(p.name for p in BAD.glob("bad_*.yaml")) == sorted(EXPECTED)


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_malformed_scene_is_rejected_with_file_field_and_problem(name):
    field, fragment = EXPECTED[name]
    with pytest.raises(SceneError) as info:
        load_scene(BAD / name)
    problems = info.value.problems
    assert any(p.field == field and fragment in p.message and p.file.endswith(name) for p in problems), str(info.value)
    assert str(BAD / name) in str(info.value)


def test_good_scene_loads_and_round_trips():
    scene = load_scene(BAD / "good.yaml")
    assert scene.seed == 3 and scene.human.target == "can" and [o.id for o in scene.objects] == ["can", "ball"]
    again = parse_scene(scene.to_dict(), source="again")
    assert again.to_dict() == scene.to_dict()
    assert again.human == scene.human and again.objects == scene.objects


def test_all_problems_reported_at_once():
    data = load_scene(BAD / "good.yaml").to_dict()
    data["robot"]["yaw_deg"] = "north"
    data["objects"][0]["class"] = "sofa"
    data["lighting"]["ambient"] = -1
    with pytest.raises(SceneError) as info:
        parse_scene(data, source="many.yaml")
    fields = {p.field for p in info.value.problems}
    assert {"robot.yaw_deg", "objects[0].class", "lighting.ambient"} <= fields


def test_missing_file_is_named(tmp_path):
    with pytest.raises(SceneError, match="nope.yaml"):
        load_scene(tmp_path / "nope.yaml")


def test_shipped_scenes_are_valid(scenes_dir):
    paths = sorted(scenes_dir.glob("*.yaml"))
    assert {"demo.yaml", "close.yaml", "mid.yaml", "far.yaml", "cluttered.yaml"} <= {p.name for p in paths}
    benchmarks = sorted((scenes_dir / "benchmarks").glob("*.yaml"))  # the curated hard cases (tests/test_from_scenes.py)
    assert len(benchmarks) >= 8
    paths += benchmarks
    for path in paths:
        load_scene(path)


def test_check_scene_command_reports_problems(scenes_dir):
    cmd = [sys.executable, "-m", "sim.cli", "check-scene", str(scenes_dir / "demo.yaml"), str(BAD / "bad_nan.yaml")]
    out = subprocess.run(cmd, capture_output=True, text=True)
    assert out.returncode == 1
    assert "ok   " in out.stdout and "objects[1].x: must be finite" in out.stdout
