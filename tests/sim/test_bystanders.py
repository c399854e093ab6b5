"""Bystanders: other people in a scene, who never point. Scene files, frames, truth, COCO, verify, sampler."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

from pointcog.types import INSTANCE_IDS, MAX_BYSTANDERS, GroundTruth, bystander_instance_ids
from sim.scene.spec import HumanSpec, SceneError, load_scene, parse_scene

from .test_simulation import _frame_bytes


def _group(scenes_dir):
    return load_scene(scenes_dir / "group.yaml")


def _problems(data) -> dict[str, str]:
    with pytest.raises(SceneError) as info:
        parse_scene(data, source="bad.yaml")
    return {p.field: p.message for p in info.value.problems}


def test_instance_ids_run_down_from_the_top_of_the_mask_and_never_meet_the_objects():
    ids = [i for k in range(MAX_BYSTANDERS) for i in bystander_instance_ids(k)]
    assert bystander_instance_ids(0) == (253, 254, 255)
    assert len(set(ids)) == 3 * MAX_BYSTANDERS and min(ids) > max(INSTANCE_IDS.values())
    with pytest.raises(ValueError, match="bystander index 6"):
        bystander_instance_ids(MAX_BYSTANDERS)


def test_scene_file_round_trips_and_one_person_scenes_keep_their_dicts(scenes_dir):
    scene = _group(scenes_dir)
    assert [b.gesture for b in scene.bystanders] == ["wave", "relaxed"]
    assert scene.bystanders[0].yaw_deg == -160.0 and scene.bystanders[1].yaw_deg is None
    assert parse_scene(scene.to_dict()) == replace(scene, source="<dict>")
    assert "bystanders" not in load_scene(scenes_dir / "demo.yaml").to_dict()


def test_bad_bystanders_are_named(scenes_dir):
    data = _group(scenes_dir).to_dict()
    data["bystanders"][0]["gesture"] = "point"
    data["bystanders"][1]["target"] = "ball"
    data["bystanders"].append({"x": 2.9, "y": 0.4})  # on the person's feet
    data["bystanders"].append({"y": 1.0})
    problems = _problems(data)
    assert "bystanders do not point" in problems["bystanders[0].gesture"]
    assert "no target" in problems["bystanders[1].target"]
    assert "overlaps the human" in problems["bystanders[2]"]
    assert problems["bystanders[3].x"] == "is required"
    data = _group(scenes_dir).to_dict()
    data["bystanders"] = {"x": 1.0}
    assert "must be a list of people" in _problems(data)["bystanders"]
    data["bystanders"] = [{"x": 0.5 * k - 4.0, "y": 4.0} for k in range(MAX_BYSTANDERS + 1)]
    assert "at most 6 fit" in _problems(data)["bystanders"]


def test_frame_truth_boxes_and_pixels_come_from_the_bystanders_mask_ids(make_sim, scenes_dir):
    scene = _group(scenes_dir)
    f = make_sim(scene).render()
    assert len(f.truth.bystanders) == 2
    for b in f.truth.bystanders:
        assert b.instance_ids == bystander_instance_ids(b.index)
        body = np.isin(f.mask, b.instance_ids)
        ys, xs = np.nonzero(body)
        assert b.visible_pixels == body.sum() > 3000
        assert b.human_box == (xs.min(), ys.min(), xs.max() + 1.0, ys.max() + 1.0)
        np.testing.assert_array_equal(b.position_world, [scene.bystanders[b.index].x, scene.bystanders[b.index].y])
    assert f.truth.bystanders[0].gesture == "wave"
    assert len(f.truth.human_boxes) == 3 and f.truth.human_boxes[0] == f.truth.human_box
    back = GroundTruth.from_dict(json.loads(json.dumps(f.truth.to_dict())))
    assert back.bystanders[1].to_dict() == f.truth.bystanders[1].to_dict()


def test_bystanders_change_nothing_of_the_person_they_do_not_hide(make_sim, scenes_dir):
    """Each bystander draws from its own seed: the person's mask, boxes and ray are those of the scene without them."""
    scene = _group(scenes_dir)
    with_them = make_sim(scene).render()
    alone = make_sim(replace(scene, bystanders=())).render()
    person = [INSTANCE_IDS["human"], INSTANCE_IDS["hand"], INSTANCE_IDS["other_hand"]]
    np.testing.assert_array_equal(np.isin(with_them.mask, person), np.isin(alone.mask, person))
    assert (with_them.truth.human_box, with_them.truth.hand_box) == (alone.truth.human_box, alone.truth.hand_box)
    assert with_them.truth.ray_world.to_dict() == alone.truth.ray_world.to_dict()
    assert "bystanders" not in alone.truth.to_dict()


def test_moved_robot_with_bystanders_renders_the_same_bytes_as_a_fresh_simulation(make_sim, scenes_dir):
    """move_robot turns the bystanders without a heading to the new robot pose, as a fresh build does."""
    scene = _group(scenes_dir)
    robot = replace(scene.robot, x=0.5, y=-0.8, yaw_deg=12.0)
    moved = make_sim(scene)
    before = moved.bystanders[1][2]
    moved.move_robot(robot)
    assert moved.bystanders[1][2] != before and moved.bystanders[0][2] == pytest.approx(np.radians(-160.0))
    fresh = make_sim(replace(scene, robot=robot))
    assert _frame_bytes(moved.render(1)) == _frame_bytes(fresh.render(1))


def test_coco_annotates_each_bystander_as_a_human_with_two_other_hands(make_sim, scenes_dir):
    from sim.data import coco

    f = make_sim(_group(scenes_dir)).render()
    truth = f.truth.to_dict()
    ids = {c["name"]: c["id"] for c in coco.categories()}
    anns = coco.frame_annotations(f.mask.astype(np.uint16), truth, 1, 1, ids)
    by_id = {a["object_id"]: a for a in anns}
    for b in f.truth.bystanders:
        a = by_id[f"bystander{b.index}"]
        x0, y0, x1, y1 = b.human_box
        assert a["category_id"] == ids["human"] and a["bbox"] == [x0, y0, x1 - x0, y1 - y0] and a["area"] == b.visible_pixels
        hand = by_id.get(f"bystander{b.index}/other_hand")
        assert hand is None or hand["category_id"] == ids["other_hand"]
    assert sum(a["category_id"] == ids["human"] for a in anns) == 3


def test_group_dataset_verifies_and_a_wrong_pixel_count_is_named(tmp_path):
    from sim.data.dataset import DatasetSpec, generate, verify

    out = tmp_path / "ds"
    generate(DatasetSpec(scenes=2, seed=5, sampler="people-train-groups"), out, progress=False)
    assert verify(out).ok
    meta = json.loads((out / "dataset.json").read_text())
    assert meta["sampler_config"]["bystander_range"] == [1, 3]
    truth_path = out / "truth" / "000000.json"
    truth = json.loads(truth_path.read_text())
    assert 1 <= len(truth["bystanders"]) <= 3
    truth["bystanders"][0]["visible_pixels"] += 1
    truth_path.write_text(json.dumps(truth))
    report = verify(out)
    assert any("bystander 0" in p["problem"] and p["file"] == "mask/000000.png" for p in report.problems)


def test_sampler_groups_are_valid_clear_of_sightlines_and_never_point():
    from sim.body.mannequin import POINTING_GESTURES
    from sim.scene.sampler import SAMPLER_PRESETS, hand_in_view, sample_scene

    cfg = SAMPLER_PRESETS["people-train-groups"]
    counts = []
    for i in range(6):
        scene = sample_scene(44, i, cfg)
        counts.append(len(scene.bystanders))
        parse_scene(scene.to_dict())  # footprints clear of each other, inside the room
        assert all(b.gesture not in POINTING_GESTURES and b.target is None for b in scene.bystanders)
        assert hand_in_view(scene)  # the bystanders are blockers, and they were placed off the sightline
        lo, hi = cfg.height_range
        assert all(lo <= b.height <= hi for b in scene.bystanders)  # body_ranges "config": the preset's statures
    assert min(counts) >= 1 and max(counts) <= 3 and len(set(counts)) > 1
    assert sample_scene(44, 0, SAMPLER_PRESETS["people-train"]).bystanders == ()


def test_bystander_range_is_checked():
    from sim.scene.sampler import SamplerConfig

    for bad in ((2, 1), (0, MAX_BYSTANDERS + 1), (-1, 1), (True, 2)):
        with pytest.raises(ValueError, match="bystander_range"):
            SamplerConfig(bystander_range=bad)


def test_spec_accepts_a_bystander_as_the_person_spec_less_target():
    scene = parse_scene(
        {
            "seed": 3,
            "human": {"x": 2.0, "y": 0.0, "gesture": "wave"},
            "bystanders": [{"x": 2.5, "y": 1.5, "height": 1.62, "body": "mannequin", "shirt_color": [0.2, 0.3, 0.9]}],
        }
    )
    assert scene.bystanders == (HumanSpec(x=2.5, y=1.5, gesture="relaxed", height=1.62, shirt_color=(0.2, 0.3, 0.9), body="mannequin"),)


def test_bystanders_share_the_mask_ids_with_the_objects():
    rows = [f"  - {{id: o{i}, class: ball, x: {-19 + (i % 30) * 1.25:.2f}, y: {-19 + (i // 30) * 1.25:.2f}}}" for i in range(240)]
    people = "bystanders:\n" + "".join(f"  - {{x: {x}, y: 19.0}}\n" for x in (-10.0, -5.0, 0.0))
    text = "seed: 1\nroom: {size: [40.0, 40.0]}\nrobot: {x: 0.0, y: 0.0}\nhuman: {x: 0.6, y: 0.6, gesture: wave}\nobjects:\n"
    from sim.scene.spec import loads_scene

    with pytest.raises(SceneError, match=r"bystanders: 3 bystanders; at most 2 fit beside 240 objects"):
        loads_scene(text + "\n".join(rows) + "\n" + people)


def test_eval_max_humans_must_be_positive(tmp_path):
    import subprocess
    import sys

    done = subprocess.run(
        [sys.executable, "-m", "sim.cli", "eval", "detect", "--data", str(tmp_path), "--max-humans", "0"], capture_output=True, text=True
    )
    assert done.returncode == 2 and "--max-humans" in done.stderr


def test_group_frames_are_the_same_bytes_in_another_process(make_sim, scenes_dir):
    import hashlib
    import subprocess
    import sys

    f = make_sim(_group(scenes_dir)).render()
    here = hashlib.sha256(f.frame.rgb.tobytes() + f.frame.depth.tobytes() + f.mask.tobytes()).hexdigest()
    code = (
        "import hashlib; from sim.scene.spec import load_scene; from sim.world.simulation import Simulation\n"
        f"s = Simulation(load_scene({str(scenes_dir / 'group.yaml')!r})); f = s.render(); s.close()\n"
        "print(hashlib.sha256(f.frame.rgb.tobytes() + f.frame.depth.tobytes() + f.mask.tobytes()).hexdigest())\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert done.stdout.split()[-1] == here


def test_point_and_learn_rounds_can_have_bystanders_and_keep_their_scene_otherwise(make_env):
    import gymnasium as gym
    from gymnasium.utils.env_checker import check_env

    with pytest.raises(ValueError, match="n_bystanders"):
        gym.make("pointcog/PointAndLearn-v0", n_bystanders=MAX_BYSTANDERS + 1, width=160, height=120)
    env = make_env("pointcog/PointAndLearn-v0", n_bystanders=2, width=160, height=120)
    plain = make_env("pointcog/PointAndLearn-v0", width=160, height=120)
    env.reset(seed=9)
    plain.reset(seed=9)
    for r in range(2):
        crowded, alone = env.unwrapped.round_scene(r), plain.unwrapped.round_scene(r)
        assert len(crowded.bystanders) == 2 and alone.bystanders == ()
        assert replace(crowded, bystanders=()) == alone  # the rest of the round is the scene without them
        assert all(b.gesture != "point" and b.target is None for b in crowded.bystanders)
    check_env(env.unwrapped, skip_render_check=True)
