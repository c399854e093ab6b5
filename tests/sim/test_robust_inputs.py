"""Faulty inputs of issue 21 at the simulator's boundaries: scene files, the envs, `pointcog run`
and `pointcog dataset` options.

Each test reproduces one input that once hung, raised a traceback, was accepted or left a run's
output dishonest, and checks that it is now refused with the project's own message (or handled)."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from sim.scene.spec import MAX_YAML_NODES, Scene, SceneError, load_scene, loads_scene

FIXTURES = Path(__file__).resolve().parent.parent / "fixtures" / "scenes"
GOOD = (FIXTURES / "good.yaml").read_text()


def _with(text: str, key: str, value: str) -> str:
    return re.sub(rf"(?m)^{key}:.*$", f"{key}: {value}", text)


# --------------------------------------------------------------------------- scene files
def alias_bomb(levels: int = 12) -> str:
    lines = ['a0: &a0 ["lolololololololololololololol"]']
    lines += [f"a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * 9) + "]" for i in range(1, levels)]
    return "\n".join(lines) + f"\nseed: *a{levels - 1}\n"


@pytest.mark.timeout(30)
def test_a_yaml_alias_bomb_is_refused_quickly_with_a_short_message(tmp_path, capsys):
    from sim.cli import main

    text = alias_bomb()
    assert len(text) < 3000  # 9**11 strings once expanded
    (tmp_path / "bomb.yaml").write_text(text)
    t = time.perf_counter()
    assert main(["check-scene", str(tmp_path / "bomb.yaml")]) == 1
    out = capsys.readouterr().out
    assert time.perf_counter() - t < 5 and len(out) < 1000
    assert f"more than {MAX_YAML_NODES} values" in out


def test_unbounded_values_are_cut_short_in_messages():
    # a few aliases short of a bomb (under the node limit) and a 100 kB string: messages stay short
    small = alias_bomb(4) + "human: {x: 0, y: 0, gesture: idle}\n"
    with pytest.raises(SceneError) as exc:
        loads_scene(small)
    seed = next(str(p) for p in exc.value.problems if p.field == "seed")
    assert "must be an integer" in seed and len(seed) < 300
    assert all(len(str(p)) < 300 for p in exc.value.problems)
    with pytest.raises(SceneError) as exc:
        loads_scene(_with(GOOD, "seed", "x" * 100_000))
    assert len(str(exc.value)) < 300


def test_recursive_anchors_and_deep_nesting_are_scene_errors():
    with pytest.raises(SceneError, match="recursive anchor"):
        loads_scene("seed: &a [1, *a]\n")
    with pytest.raises(SceneError, match="nested"):
        loads_scene("seed: " + "[" * 1000 + "]" * 1000)
    with pytest.raises(SceneError, match="nested"):
        loads_scene("seed: " + "[" * 100_000)


def test_seed_1_30_is_not_read_as_base_60():
    with pytest.raises(SceneError, match=r"seed: must be an integer, got '1:30'"):
        loads_scene(_with(GOOD, "seed", "1:30"))
    with pytest.raises(SceneError, match=r"robot.x: must be a number, got '1:30.5'"):
        loads_scene(GOOD.replace("x: 0.0", "x: 1:30.5", 1))
    assert loads_scene(_with(GOOD, "seed", "0x1F")).seed == 31  # the other YAML 1.1 integers stay


@pytest.mark.parametrize(
    "text, match",
    [
        ("? [1, 2]\n: 3\nseed: 1\n", "a mapping key must be a plain value"),
        (_with(GOOD, "seed", "9" * 400), r"seed: 9999.*is out of range"),
        (GOOD + 'name: "\\udc80"\n', "must be printable Unicode text"),
        (GOOD.replace("class: ball", 'class: "pybullet:/etc/passwd"'), "give a .urdf path inside it"),
        (GOOD.replace("class: ball", 'class: "pybullet:a\\0.urdf"'), "must be printable Unicode text"),
    ],
)
def test_odd_values_are_problems_not_tracebacks(text, match):
    with pytest.raises(SceneError, match=match):
        loads_scene(text)


def test_a_flat_pybullet_mesh_is_a_scene_error_not_a_qhull_traceback():
    with pytest.raises(SceneError, match=r"objects\[\d\]\.class: 'plane.urdf' is flat \(200.000 x 200.000 x 0.000 m\)"):
        loads_scene(GOOD.replace("class: ball", 'class: "pybullet:plane.urdf"'))


def test_a_pybullet_mesh_is_placed_with_its_own_footprint():
    """r2d2 (footprint radius 0.447 m) 0.65 m from the can (0.236 m) overlaps it; the 0.3 m once assumed for
    every pybullet_data mesh would have let it through."""
    from sim.world.objects import max_footprint_radius

    assert max_footprint_radius("pybullet:r2d2.urdf") == pytest.approx(0.447, abs=0.002)
    r2d2 = GOOD.replace("{id: ball, class: ball, x: 2.2, y: 0.8}", '{id: ball, class: "pybullet:r2d2.urdf", x: 2.0, y: 0.05}')
    with pytest.raises(SceneError, match=r"object 'ball' overlaps object 'can': footprints 0.24 m and 0.45 m"):
        loads_scene(r2d2)
    assert loads_scene(r2d2.replace("y: 0.05}", "y: 0.2}")).objects[1].class_name == "pybullet:r2d2.urdf"


def test_more_objects_than_instance_ids_is_a_scene_error():
    from sim.scene.spec import MAX_OBJECTS

    assert MAX_OBJECTS == 246  # object ids 10..255 of the 8-bit instance mask
    rows = [
        f"  - {{id: o{i}, class: ball, x: {-19 + (i % 30) * 1.25:.2f}, y: {-19 + (i // 30) * 1.25:.2f}}}" for i in range(MAX_OBJECTS + 1)
    ]
    text = (
        "seed: 1\nroom: {size: [40.0, 40.0]}\nrobot: {x: 0.0, y: 0.0}\n"
        "human: {x: 0.6, y: 0.6, gesture: wave}\nobjects:\n" + "\n".join(rows) + "\n"
    )
    with pytest.raises(SceneError, match=r"objects: 247 objects; at most 246 fit the instance mask"):
        loads_scene(text)


def test_merge_keys_are_read():
    text = "base: &b {x: 3.0, y: 0.3}\n"
    scene_text = GOOD.replace("human: {x: 3.0, y: 0.3, gesture: point, target: can}", "human: {<<: *b, gesture: point, target: can}")
    with pytest.raises(SceneError, match=r"base: unknown field"):  # merged, and the anchor's own key is still a field
        loads_scene(text + scene_text)
    assert loads_scene(GOOD.replace("human: {x: 3.0, y: 0.3,", "human: {<<: {x: 3.0, y: 0.3},")).human.x == 3.0


@pytest.mark.timeout(30)
def test_a_scene_that_is_a_fifo_or_dev_zero_does_not_block(tmp_path):
    os.mkfifo(tmp_path / "fifo.yaml")
    os.symlink("/dev/zero", tmp_path / "zero.yaml")
    for name in ("fifo.yaml", "zero.yaml"):
        with pytest.raises(SceneError, match="not a regular file"):
            load_scene(tmp_path / name)


_YAML_BITS = st.sampled_from(
    [
        "&a ",
        "*a",
        "<<: *a",
        ": ",
        "- ",
        "[",
        "]",
        "{",
        "}",
        ",",
        "\n",
        "  ",
        "!!str ",
        "!!float ",
        "!!binary ",
        "? ",
        "'",
        '"',
        "#",
        "1:30",
        "0x",
        "9" * 30,
        ".nan",
        "-.inf",
        "~",
        "null",
        "\\udc80",
        "\udc80",
        "\x00",
        "pybullet:",
        "class",
        "id",
        "ball",
        "target",
        "x",
        "seed",
        "%YAML 1.1\n---\n",
        "|",
        ">",
        "é",
    ]
)


@st.composite
def mutated_scene(draw) -> str:
    text = GOOD
    for _ in range(draw(st.integers(1, 4))):
        i = draw(st.integers(0, len(text)))
        j = min(len(text), i + draw(st.integers(0, 12)))
        text = text[:i] + draw(st.one_of(_YAML_BITS, st.text(max_size=4))) + text[j:]
    return text


@settings(max_examples=50, deadline=2000, suppress_health_check=[HealthCheck.too_slow])
@given(mutated_scene())
def test_mutated_scenes_give_a_scene_or_a_scene_error(text):
    try:
        scene = loads_scene(text)
    except SceneError as exc:
        assert exc.problems and all(len(str(p)) < 1500 for p in exc.problems)
    else:
        assert isinstance(scene, Scene)


# --------------------------------------------------------------------------- the envs
SMALL = {"width": 64, "height": 48}


@pytest.mark.parametrize("n", [10**6, -3, 2.5, True, "2"])
def test_point_and_learn_refuses_distractor_counts_out_of_bounds(n):
    from sim.envs.point_and_learn import MAX_DISTRACTORS, PointAndLearnEnv

    with pytest.raises(ValueError, match=f"n_distractors=.*give an integer from 0 to {MAX_DISTRACTORS}"):
        PointAndLearnEnv(n_distractors=n, **SMALL)


@pytest.fixture(scope="module")
def envs():
    import gymnasium as gym

    import sim.envs  # noqa: F401

    made = {
        "learn": gym.make("pointcog/PointAndLearn-v0", n_rounds=1, **SMALL).unwrapped,
        "direction": gym.make("pointcog/PointingDirection-v0", max_steps=2, **SMALL).unwrapped,
    }
    yield made
    for env in made.values():
        env.close()


BAD_ACTIONS = {
    "learn": [
        ["2", "2", "0"],
        [True, True, False],
        np.array([True, False, True]),
        np.array([2 + 1j, 2, 0]),
        [2, 2j, 0],
        "220",
        np.array(["2", "2", "0"]),
    ],
    "direction": [
        ["0", "0", "0", "0", "1"],
        [False, True, False, False, True],
        np.zeros(5, dtype=bool),
        np.array([0, 0, 0, 0, 1j]),
        "00001",
        [0, 0, 0, 0, np.bool_(True)],
    ],
}


@pytest.mark.parametrize("which", ["learn", "direction"])
def test_string_boolean_and_complex_actions_are_refused(envs, which):
    env = envs[which]
    env.reset(seed=3)
    for action in BAD_ACTIONS[which]:
        with pytest.raises(ValueError, match=r"entries must be (integers|numbers)"):
            env.step(action)


@pytest.mark.parametrize("which, answer", [("learn", [2, 2, 1]), ("direction", [0, 0, 0, 0, 1.0])])
def test_a_step_after_the_episode_ended_is_refused_until_reset(envs, which, answer):
    env = envs[which]
    env.reset(seed=3)
    _, _, terminated, truncated, _ = env.step(np.array(answer))
    assert terminated and not truncated
    with pytest.raises(RuntimeError, match="the episode has ended .* call reset"):
        env.step(np.array(answer))
    env.reset(seed=3)
    env.step(np.array(answer))  # a new episode steps again


def test_a_step_after_truncation_is_refused(envs):
    env = envs["direction"]
    env.reset(seed=3)
    still = np.zeros(5)
    assert not env.step(still)[3] and env.step(still)[3]  # max_steps=2
    with pytest.raises(RuntimeError, match="the episode has ended"):
        env.step(still)


# --------------------------------------------------------------------------- pointcog run
class _FakeSession:
    """Stands in for sim.loop.episode.Session: episodes without rendering; Ctrl-C at ``interrupt_at``."""

    interrupt_at: int | None = None

    def __init__(self, config, memory=None, recorder=None):
        from pointcog.memory import MemoryConfig, ObjectsMemory

        self.memory = memory if memory is not None else ObjectsMemory(MemoryConfig.ours())

    def run(self, spec):
        from sim.loop.episode import DECISIONS, Episode

        if spec.index == self.interrupt_at:
            raise KeyboardInterrupt
        if spec.index == 1:  # something learned before the interrupt
            self.memory.learn(np.random.default_rng(0).random((4, 108)), "ball")
        record = {
            "decision": {"answer": "no-target", "class": None, "learned_as": None},
            "checks": {k: True for _, k in DECISIONS},
            "truth": {"target_class": None},
            "scene": {"file": spec.path},
        }
        return Episode(spec.index, record, {"episode": 1.0})


@pytest.fixture
def fake_run(monkeypatch):
    import sim.loop.episode
    import sim.loop.report

    monkeypatch.setattr(sim.loop.episode, "Session", _FakeSession)
    monkeypatch.setattr(sim.loop.report, "write_report", lambda out, *a: Path(out) / "report.html")
    monkeypatch.setattr(_FakeSession, "interrupt_at", None)
    return sim.loop.episode.run_session


def test_a_run_into_an_earlier_longer_runs_folder_leaves_no_stale_episodes(fake_run, tmp_path):
    scene = str(FIXTURES / "good.yaml")
    fake_run(scene, tmp_path, episodes=5, log=lambda m: None)
    (tmp_path / "episodes" / "004_overlay.png").write_bytes(b"png")
    (tmp_path / "notes.txt").write_text("mine")
    fake_run(scene, tmp_path, episodes=2, log=lambda m: None)
    assert sorted(p.name for p in (tmp_path / "episodes").iterdir()) == ["001.json", "002.json"]
    assert json.loads((tmp_path / "summary.json").read_text())["episodes"] == 2
    assert (tmp_path / "notes.txt").read_text() == "mine"  # not the run's: left alone


def test_ctrl_c_writes_a_partial_summary_and_the_memory_learned_so_far(fake_run, tmp_path):
    from pointcog.memory import ObjectsMemory

    _FakeSession.interrupt_at = 3
    with pytest.raises(KeyboardInterrupt, match="interrupted after 2 of 5 episode"):
        fake_run(str(FIXTURES / "good.yaml"), tmp_path, episodes=5, log=lambda m: None)
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["partial"] is True and summary["episodes"] == 2
    assert [c.name for c in ObjectsMemory.load(tmp_path / "memory").classes] == ["ball"]
    _FakeSession.interrupt_at = None
    assert fake_run(str(FIXTURES / "good.yaml"), tmp_path, episodes=1, log=lambda m: None)["partial"] is False


def test_pointcog_run_exits_130_with_one_line_on_ctrl_c(fake_run, tmp_path, capsys):
    from sim.cli import main

    _FakeSession.interrupt_at = 2
    assert main(["run", str(FIXTURES / "good.yaml"), "--episodes", "3", "--out", str(tmp_path)]) == 130
    err = [line for line in capsys.readouterr().err.splitlines() if line.startswith("pointcog run:")]
    assert len(err) == 1 and "partial" in err[0] and str(tmp_path) in err[0]


def test_a_memory_of_another_descriptor_length_is_a_run_error(fake_run, tmp_path):
    from pointcog.memory import MemoryConfig, ObjectsMemory
    from sim.loop.episode import RunError

    m = ObjectsMemory(MemoryConfig.ours())
    m.learn(np.random.default_rng(0).random((4, 5)), "a")
    m.save(tmp_path / "m")
    with pytest.raises(RunError, match="--memory: .*descriptors of length 5, this pipeline's are 108 long"):
        fake_run(str(FIXTURES / "good.yaml"), tmp_path / "out", memory=tmp_path / "m.json", log=lambda m: None)


# --------------------------------------------------------------------------- pointcog dataset
@pytest.mark.parametrize("workers", ["0", "-4", "two"])
def test_dataset_refuses_fewer_than_one_worker(workers, tmp_path, capsys):
    from sim.cli import main

    with pytest.raises(SystemExit) as exc:
        main(["dataset", "--scenes", "1", "--out", str(tmp_path / "d"), "--workers", workers])
    assert exc.value.code == 2
    assert "--workers" in capsys.readouterr().err
    assert not (tmp_path / "d").exists()


def _children(pid: int) -> list[int]:
    """PIDs whose parent is ``pid`` (from /proc)."""
    out = []
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                stat = open(f"/proc/{d}/stat").read()
            except OSError:
                continue
            if int(stat.rsplit(")", 1)[1].split()[1]) == pid:
                out.append(int(d))
    return out


def _alive(pid: int) -> bool:
    try:
        state = open(f"/proc/{pid}/stat").read().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


@pytest.mark.skipif(not os.path.isdir("/proc"), reason="reads /proc")
@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGTERM])
def test_dataset_workers_die_with_their_driver(tmp_path, sig):
    """kill -9 or SIGTERM of `pointcog dataset --workers 2` leaves no worker rendering on (issue 21, orphans)."""
    cmd = [
        sys.executable,
        "-c",
        "import sys; from sim.cli import main; sys.exit(main())",
        "dataset",
        "--scenes",
        "60",
        "--views",
        "1",
        "--workers",
        "2",
        "--seed",
        "3",
        "--quiet",
        "--out",
        str(tmp_path / "d"),
    ]
    driver = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.time() + 60
        workers: list[int] = []
        while time.time() < deadline and len(workers) < 2:
            time.sleep(0.3)
            workers = [p for p in _children(driver.pid) if _alive(p)]
        assert len(workers) >= 2, "the driver never started its two workers"
        os.kill(driver.pid, sig)
        driver.wait(timeout=30)
        deadline = time.time() + 15
        while time.time() < deadline and any(_alive(p) for p in workers):
            time.sleep(0.3)
        assert not any(_alive(p) for p in workers), [p for p in workers if _alive(p)]
    finally:
        if driver.poll() is None:
            driver.kill()


def _render_in_child(queue) -> None:  # noqa: ANN001
    from sim.sensor import render

    try:
        render._offscreen(64, 48)
        queue.put("rendered")
    except render.RendererError as exc:
        queue.put(str(exc))


def test_a_process_forked_after_rendering_is_told_to_use_spawn(make_sim, scenes_dir):
    """Forked after the parent rendered (the default start method of async vector envs on Linux), a worker used
    to block in glReadPixels forever; now it gets a RendererError that says to use spawn or forkserver."""
    import multiprocessing

    make_sim(scenes_dir / "far.yaml").render()
    ctx = multiprocessing.get_context("fork")
    queue = ctx.Queue()
    child = ctx.Process(target=_render_in_child, args=(queue,))
    child.start()
    try:
        message = queue.get(timeout=60)
    finally:
        child.join(timeout=10)
        if child.is_alive():
            child.kill()
    assert "forked from one that had already rendered" in message and "spawn" in message, message


def test_a_dataset_folder_being_written_is_locked(tmp_path):
    """A second `pointcog dataset --resume` on a folder another run is writing gets a clear error and changes
    nothing; the lock is gone when a run ends (verify passes)."""
    from sim.data.dataset import DatasetSpec, DatasetSpecError, _writer_lock, generate, verify

    out = tmp_path / "d"
    spec = DatasetSpec(seed=4, scenes=1, views=1, sampler="mannequin")
    generate(spec, out, progress=False)
    assert not (out / "shards" / "writer.lock").exists() and verify(out).ok
    before = (out / "manifest.sha256").read_bytes()
    with _writer_lock(out):  # as a run in progress holds it
        with pytest.raises(DatasetSpecError, match=r"being written by another pointcog dataset \(pid \d+\)"):
            generate(spec, out, resume=True, progress=False)
        assert (out / "manifest.sha256").read_bytes() == before
    generate(spec, out, resume=True, progress=False)
    assert not (out / "shards" / "writer.lock").exists() and verify(out).ok


@pytest.mark.parametrize(
    "argv",
    [
        ["render", "scenes/far.yaml", "--out", "OUT", "--seed", "-1"],
        ["run", "scenes/far.yaml", "--out", "OUT", "--seed", "-1"],
        ["bench", "--frames", "0"],
    ],
)
def test_negative_seeds_and_zero_frames_are_argument_errors(argv, tmp_path, capsys):
    from sim.cli import main

    with pytest.raises(SystemExit) as exc:
        main([str(tmp_path / "o") if a == "OUT" else a for a in argv])
    assert exc.value.code == 2 and "wants a whole number" in capsys.readouterr().err


def test_eval_direction_names_a_missing_truth_file(tmp_path, capsys):
    from sim.cli import main
    from sim.data.dataset import DatasetSpec, generate

    out = tmp_path / "d"
    generate(DatasetSpec(seed=4, scenes=2, views=1, sampler="mannequin"), out, progress=False)
    meta = json.loads((out / "dataset.json").read_text())
    first = next(f for f in meta["frames"] if f["is_pointing"])
    (out / "truth" / f"{first['index']:06d}.json").unlink()
    assert main(["eval", "direction", "--data", str(out), "--method", "finger+"]) == 2
    err = capsys.readouterr().err
    assert f"truth/{first['index']:06d}.json" in err and "missing" in err


@pytest.mark.parametrize(
    "text",
    [
        "seed: 3\nobjects:\n  - {id: can, class: trash_can,!!float : 2.0}\n",
        "seed: !!float seed\n",
        "seed: !!int ''\n",
        "seed: !!timestamp x\n",
    ],
)
def test_a_tagged_value_yaml_cannot_build_is_a_scene_error(text):
    """Explicit YAML tags on values they cannot build (found by the property test) are scene errors."""
    with pytest.raises(SceneError, match="tagged value cannot be read"):
        loads_scene(text)


def test_a_distractor_named_as_the_pointing_target_is_refused():
    """Distractors are clutter, never pointed at or learned; a scene that named one as the target was accepted."""
    from sim.world.objects import DISTRACTORS

    assert "target: can" in GOOD
    text = GOOD + f"  - {{id: clutter, class: {DISTRACTORS[0]}, x: 2.5, y: 1.5}}\n"
    with pytest.raises(SceneError, match=rf"human.target: 'clutter' is a distractor \({DISTRACTORS[0]}\)"):
        loads_scene(text.replace("target: can", "target: clutter"))
    assert loads_scene(text).human.target == "can"  # clutter beside the target is fine


def test_close_scene_with_its_target_out_of_view_answers_no_target(tmp_path):
    """scenes/close.yaml points at a box the robot cannot see: once a wall fragment 76.7 deg off the ray was
    chosen and learned; the robot now answers no-target and learns nothing. The gesture is taken as given
    (``gesture=False``): this checks the target stage's answer, not the gesture classifier's."""
    from sim.loop.episode import RunConfig, run_session

    scene = Path(__file__).resolve().parents[2] / "scenes" / "close.yaml"
    summary = run_session(scene, tmp_path, RunConfig(boxes="truth", gesture=False), log=lambda m: None)
    record = json.loads((tmp_path / "episodes" / "001.json").read_text())
    assert record["truth"]["objects"][0]["visible_pixels"] == 0 and record["truth"]["target_id"] == "box"
    assert record["decision"]["answer"] == "no-target" and record["checks"]["episode_correct"] is True
    assert "no object near the pointing ray" in record["stages"]["reason"]
    assert summary["memory"]["classes"] == []


@pytest.mark.parametrize(
    "argv, match",
    [
        (["dataset", "--scenes", "1000000000000", "--out", "OUT"], "--scenes: wants a whole number of scenes from 1 to 1000000"),
        (["dataset", "--scenes", "1", "--views", "1000000000", "--out", "OUT"], "--views: wants a whole number of views from 1 to 1000"),
        (["bench", "--only", "render", "--cores", "-1"], "--cores: wants a whole number of cores >= 0"),
        (["bench", "--only", "env", "--env-resets", "-1"], "--env-resets: wants a whole number >= 1"),
        (["bench", "--only", "dataset", "--dataset-scenes", "0"], "--dataset-scenes: wants a whole number >= 1"),
        (["eval", "recognition", "--suite", "1", "--views", "0"], "--views: wants a whole number of views from 2 to 200"),
    ],
)
def test_counts_that_would_exhaust_memory_or_crash_later_are_argument_errors(argv, match, tmp_path, capsys):
    """Found by benchmarks/faulty_inputs.py: --scenes 10**12 was a MemoryError, --views 10**9 drew views for ever,
    bench --env-resets -1 and --dataset-scenes 0 and eval recognition --views 0 were tracebacks, --cores -1 passed."""
    from sim.cli import main

    with pytest.raises(SystemExit) as exc:
        main([str(tmp_path / "o") if a == "OUT" else a for a in argv])
    assert exc.value.code == 2 and match in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_eval_recognition_refuses_a_suite_of_no_scenes(capsys):
    """--suite 0 once evaluated an empty suite and printed figures of nothing."""
    from sim.cli import main

    assert main(["eval", "recognition", "--suite", "0", "--cache", ""]) == 2
    assert "--suite 0: give at least 1 scene per class" in capsys.readouterr().err
