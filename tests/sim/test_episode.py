"""pointcog run: the closed loop on scene files, its JSON records and their checks against the ground truth."""

from __future__ import annotations

import json
import os

os.environ.setdefault("PYOPENGL_PLATFORM", "egl")

import pytest

from sim.cli import main
from sim.loop.episode import RunError, episodes_from
from tests.conftest import SCENES


def _load(out, name):
    return json.loads((out / name).read_text())


def _no_timings(d: dict) -> str:
    return json.dumps({k: v for k, v in d.items() if k not in ("timings_ms", "timings")}, sort_keys=True)


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    """The demo scene twice: learn the can, then recognise it."""
    out = tmp_path_factory.mktemp("run") / "demo"
    rc = main(["run", str(SCENES / "demo.yaml"), "--episodes", "2", "--out", str(out)])
    assert rc == 0
    return out


def test_demo_writes_the_records_and_the_report(demo):
    for name in ("episodes/001.json", "episodes/002.json", "summary.json", "report.html", "memory.json", "memory.npz"):
        assert (demo / name).is_file(), name
    ep = _load(demo, "episodes/001.json")
    for stage in ("boxes", "segment", "direction", "objects", "target", "gesture", "descriptor", "recognition", "learning"):
        assert stage in ep["stages"], stage
    assert ep["seed"] == 7 and ep["config"]["boxes"] == "detector"
    assert {"detect", "segment", "direction", "objects", "target", "episode"} <= set(ep["timings_ms"])
    assert ep["truth"]["target_id"] == "can" and ep["truth"]["ray_world"] is not None


def test_demo_decisions_match_the_ground_truth(demo):
    first, second = _load(demo, "episodes/001.json"), _load(demo, "episodes/002.json")
    # episode 1: the can is pointed at, chosen, new to the empty memory, learned by orbit under its name
    assert first["truth"]["target_class"] == "trash_can"
    c, d = first["checks"], first["decision"]
    assert d["pointing"] and d["answer"] == "new" and d["learned_as"] == "trash_can"
    assert c["target_correct"] and c["new_correct"] and c["learned"] and c["episode_correct"]
    assert first["stages"]["learning"]["views"]["n"] >= 15
    assert first["memory"] == {"classes_before": [], "classes_after": ["trash_can"]}
    # episode 2 (same scene, fresh sensor noise): recognised as what episode 1 learned
    c, d = second["checks"], second["decision"]
    assert second["first_frame"] == 1000
    assert d["answer"] == "recognised" and d["class"] == "trash_can"
    assert c["target_correct"] and c["new_correct"] and c["class_correct"] and c["episode_correct"]
    assert "learning" not in second["stages"]
    s = _load(demo, "summary.json")
    assert s["episodes"] == 2 and s["decisions"]["episode"] == {"right": 2, "wrong": 0}
    assert [c["name"] for c in s["memory"]["classes"]] == ["trash_can"]


def test_a_saved_memory_starts_the_next_run(demo, tmp_path, capsys):
    # the demo run's memory knows the can: a new run from it recognises the can at once
    assert main(["run", str(SCENES / "demo.yaml"), "--out", str(tmp_path / "a"), "--memory", str(demo / "memory.json")]) == 0
    ep = _load(tmp_path / "a", "episodes/001.json")
    assert ep["decision"]["answer"] == "recognised" and ep["decision"]["class"] == "trash_can"
    assert ep["checks"]["episode_correct"] and ep["memory"]["classes_before"] == ["trash_can"]
    (tmp_path / "bad.json").write_text("{not json")
    assert main(["run", str(SCENES / "demo.yaml"), "--out", str(tmp_path / "b"), "--memory", str(tmp_path / "bad.json")]) == 2
    err = capsys.readouterr().err
    assert "--memory" in err and "bad.json" in err
    assert not (tmp_path / "b").exists()  # nothing written on a bad memory


def test_same_scene_and_seed_give_identical_records_apart_from_timings(demo, tmp_path):
    assert main(["run", str(SCENES / "demo.yaml"), "--out", str(tmp_path)]) == 0
    assert _no_timings(_load(tmp_path, "episodes/001.json")) == _no_timings(_load(demo, "episodes/001.json"))


def test_session_folder_learns_recognises_and_learns_a_new_class(tmp_path):
    assert main(["run", str(SCENES / "session"), "--out", str(tmp_path)]) == 0
    s = _load(tmp_path, "summary.json")
    assert [(a["answer"], a["class"] or a["learned_as"]) for a in s["answers"]] == [
        ("new", "trash_can"),
        ("recognised", "trash_can"),
        ("new", "bucket"),
    ]
    assert s["decisions"]["episode"] == {"right": 3, "wrong": 0}


def test_malformed_or_missing_scene_paths_give_a_clear_error(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text((SCENES / "demo.yaml").read_text().replace("gesture: point ", "gesture: pointy "))
    assert main(["run", str(bad), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "malformed scene" in err and str(bad) in err and "gesture" in err
    assert main(["run", str(tmp_path / "nowhere.yaml")]) == 2
    assert "no such scene file or folder" in capsys.readouterr().err
    (tmp_path / "empty").mkdir()
    assert main(["run", str(tmp_path / "empty")]) == 2
    assert "no scene files" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()  # nothing written when the input is bad


def test_episodes_from_a_folder_cycle_through_its_sorted_files():
    specs = episodes_from(SCENES / "session", episodes=4, seed=3)
    assert [s.index for s in specs] == [1, 2, 3, 4]
    assert [s.path.rsplit("/", 1)[-1] for s in specs] == ["01_learn.yaml", "02_recognise.yaml", "03_new.yaml", "01_learn.yaml"]
    assert {s.scene.seed for s in specs} == {3}
    with pytest.raises(RunError, match="at least 1"):
        episodes_from(SCENES / "demo.yaml", episodes=0)


def test_record_without_rerun_says_how_to_install_it(tmp_path, capsys):
    try:
        import rerun  # noqa: F401
    except ImportError:
        pass
    else:
        pytest.skip("rerun-sdk is installed")
    assert main(["run", str(SCENES / "demo.yaml"), "--out", str(tmp_path), "--record", str(tmp_path / "x.rrd")]) == 2
    err = capsys.readouterr().err
    assert "rerun-sdk" in err and "pip install 'pointcog[rerun]'" in err
    assert not (tmp_path / "episodes").exists()


def test_record_writes_a_rerun_file(tmp_path):
    pytest.importorskip("rerun")
    rrd = tmp_path / "run.rrd"
    assert main(["run", str(SCENES / "demo.yaml"), "--out", str(tmp_path), "--record", str(rrd), "--views", "4"]) == 0
    assert rrd.stat().st_size > 10_000


def test_a_person_who_does_not_point_gets_no_answer(tmp_path):
    from sim.loop.episode import RunConfig, Session

    scene = tmp_path / "wave.yaml"
    scene.write_text(
        "\n".join(
            line.replace("gesture: point ", "gesture: wave ")
            for line in (SCENES / "demo.yaml").read_text().splitlines()
            if not line.strip().startswith("target:")
        )
    )
    ep = Session(RunConfig(), overlays=False).run(episodes_from(scene)[0])
    assert ep.record["stages"]["gesture"]["is_pointing"] is False
    assert ep.record["decision"]["answer"] == "not-pointing" and ep.record["decision"]["target_index"] is None
    assert ep.record["checks"]["episode_correct"] and ep.record["checks"]["target_correct"] is None


def test_a_class_learned_from_another_object_is_a_wrong_learn():
    """The robot drove round the object in front of the pointed one and learned it: the learn succeeded as an
    orbit, but it poisons the memory, so checks.learned is False (the summary counts it wrong)."""
    from types import SimpleNamespace

    from sim.loop.episode import _checks

    truth = {
        "is_pointing": True,
        "ray_camera": None,
        "target_id": "obj1",
        "target_class": "ball",
        "objects": [{"id": "obj1", "visible_pixels": 300}],
    }
    record = {"decision": {"answer": "new", "pointing": True, "class": None}, "stages": {"learning": {"success": True}}}
    per = SimpleNamespace(ray=None)
    wrong = _checks(record, truth, [], purity=0.03, per=per)
    assert wrong["target_correct"] is False and wrong["learned"] is False and not wrong["episode_correct"]
    right = _checks(record, truth, [], purity=0.9, per=per)
    assert right["learned"] is True and right["episode_correct"]
