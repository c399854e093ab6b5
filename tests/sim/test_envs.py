"""The gymnasium environments: API conformance, action checks, rewards, determinism, vector envs, SB3."""

from __future__ import annotations

import hashlib
import json
import subprocess
import sys
import textwrap

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import sim.envs
from sim.envs.base import STILL
from sim.envs.point_and_learn import NEW, NO_ANSWER, plan_rounds
from sim.world.objects import CLASSES

SMALL = {"width": 64, "height": 48}
IDS = sorted(sim.envs.ENV_IDS)


def still(env_id: str) -> np.ndarray:
    return np.array([STILL, STILL, NO_ANSWER]) if "Learn" in env_id else np.zeros(5, dtype=np.float32)


@pytest.mark.parametrize("env_id", IDS)
def test_check_env_and_render(env_id):
    env = gym.make(env_id, render_mode="rgb_array", **SMALL)
    try:
        check_env(env.unwrapped)
        env.reset(seed=0)
        img = env.render()
        assert img.shape == (48, 64, 3) and img.dtype == np.uint8
    finally:
        env.close()
    env.close()  # closing twice is fine
    with pytest.raises(RuntimeError, match="closed"):
        env.unwrapped.reset(seed=0)


@pytest.mark.parametrize("env_id", IDS)
@pytest.mark.parametrize("depth_format", ["metres", "uint8"])
def test_observations_fit_the_rl_stack(env_id, depth_format, make_env):
    """Images (H, W, C) with depth's channel axis, flat poses, render_fps = the control rate, a TimeLimit."""
    from sim.envs.base import DEPTH_MAX, frame_from_observation

    env = make_env(env_id, depth_format=depth_format, **SMALL)
    space = env.observation_space
    assert space["depth"].shape == (48, 64, 1) and space["camera_pose"].shape == (16,) and space["odometry"].shape == (3,)
    assert space["depth"].dtype == (np.float32 if depth_format == "metres" else np.uint8)
    assert env.metadata["render_fps"] == 2.0 and env.spec.max_episode_steps == sim.envs.MAX_EPISODE_STEPS[env_id]
    obs, _ = env.reset(seed=3)
    assert space.contains(obs)
    truth = env.unwrapped.sim_frame
    frame = frame_from_observation(obs, env.unwrapped.intrinsics)
    assert np.allclose(frame.T_world_camera, truth.frame.T_world_camera, atol=1e-4)
    valid = truth.frame.depth > 0
    step = 0.0 if depth_format == "metres" else DEPTH_MAX / 255 / 2 + 1e-6
    assert np.abs(frame.depth - np.where(valid, np.minimum(truth.frame.depth, DEPTH_MAX), 0))[valid].max() <= step + 1e-6
    assert np.array_equal(frame.depth > 0, valid)
    slow = make_env(env_id, control_period=0.25, **SMALL)
    assert slow.metadata["render_fps"] == 4.0
    with pytest.raises(ValueError, match="depth_format='mm': use one of metres, uint8"):
        gym.make(env_id, depth_format="mm", **SMALL)


@pytest.mark.parametrize("env_id", IDS)
def test_stable_baselines3_check_env_has_no_warnings(env_id, make_env):
    """SB3's checker on the uint8-depth observation: every entry an image or a flat vector, no warning."""
    pytest.importorskip("stable_baselines3", reason="Stable-Baselines3 is an optional extra (pip install .[rl])")
    import warnings

    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    env = make_env(env_id, depth_format="uint8", **SMALL)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        sb3_check_env(env, warn=True)
    assert [str(w.message) for w in caught if "stable_baselines3" in w.filename] == []


@pytest.mark.parametrize("env_id", IDS)
def test_bad_actions_raise_value_error(env_id, make_env):
    env = make_env(env_id, **SMALL)
    env.reset(seed=1)
    n = env.action_space.shape[0]
    bad = [np.full(n, np.nan), np.full(n, 99), np.zeros(n + 1), "forward"]
    for a in bad:
        with pytest.raises(ValueError, match="action"):
            env.unwrapped.step(a)
    env.unwrapped.step(still(env_id))  # still usable afterwards


def test_bad_settings_name_the_setting():
    with pytest.raises(ValueError, match="width"):
        gym.make("pointcog/PointAndLearn-v0", width=3, height=48)
    with pytest.raises(ValueError, match="classes"):
        gym.make("pointcog/PointAndLearn-v0", classes=("ball", "unicorn"), **SMALL)
    with pytest.raises(ValueError, match="sampler"):
        gym.make("pointcog/PointingDirection-v0", sampler="nope", **SMALL)


def test_rounds_plan_learn_then_recognise():
    for seed in range(20):
        rounds = plan_rounds(seed, 3, CLASSES, 0.5)
        assert not rounds[0].repeat and any(r.repeat for r in rounds)
        seen = set()
        for r in rounds:
            assert r.repeat == (r.class_name in seen)
            seen.add(r.class_name)
        repeats = [r for r in rounds if r.repeat]
        first = {r.class_name: r for r in rounds if not r.repeat}
        assert all(r.instance == first[r.class_name].instance for r in repeats)  # the same object, new layout


def oracle_answer(info: dict) -> int:
    """The right answer from the ground truth."""
    if info["true_is_new"]:
        return NEW
    return 2 + list(info["labels"]).index(info["true_class"])


def test_point_and_learn_rewards_follow_the_documented_design(make_env):
    env = make_env("pointcog/PointAndLearn-v0", n_rounds=3, **SMALL)
    obs, info = env.reset(seed=4)
    rounds = info["rounds"]
    total, decisions = 0.0, []
    for r in range(3):
        assert info["round"] == r and info["new_round"]
        obs, rew, term, trunc, info = env.step([STILL, STILL, oracle_answer(info)])
        decisions.append(info["decision"])
        total += rew
    assert term and not trunc
    assert all(d["correct"] for d in decisions)
    n_new = len(set(rounds))
    n_rec = 3 - n_new
    first_recs = len({c for i, c in enumerate(rounds) if c in rounds[:i]})
    assert total == pytest.approx(0.5 * n_new + 1.0 * n_rec + 0.5 * first_recs - 3 * 0.005)
    # wrong answers: "class 5" that does not exist, "new" for a class that has a label
    env.reset(seed=4)
    _, r0, *_ = env.step([STILL, STILL, 2 + 5])
    assert r0 == pytest.approx(-1.005)


def test_point_and_learn_round_times_out(make_env):
    env = make_env("pointcog/PointAndLearn-v0", n_rounds=1, max_round_steps=2, **SMALL)
    env.reset(seed=2)
    _, r1, t1, *_ = env.step([STILL, STILL, NO_ANSWER])
    _, r2, t2, _, info = env.step([STILL, STILL, NO_ANSWER])
    assert (t1, t2) == (False, True) and r1 == pytest.approx(-0.005) and r2 == pytest.approx(-1.005)
    assert info["decision"]["kind"] == "timeout" and not info["decision"]["correct"]


def test_motion_levels_move_the_robot_by_the_kinematic_model(make_env):
    env = make_env("pointcog/PointAndLearn-v0", **SMALL)
    obs, info = env.reset(seed=5)
    x0, y0, yaw0 = info["odometry_true"]
    obs, *_, info = env.step([4, STILL, NO_ANSWER])  # full speed ahead for 0.5 s
    x1, y1, yaw1 = info["odometry_true"]
    d = np.hypot(x1 - x0, y1 - y0)
    # 0.4 m/s reached after 0.4 s at 1 m/s^2: 0.08 m, then 0.1 s at 0.4 m/s: 0.12 m in all
    assert d == pytest.approx(0.12, abs=0.01) and abs(yaw1 - yaw0) < 1e-6
    obs, *_, info = env.step([STILL, 0, NO_ANSWER])  # turn right at full rate; the robot still rolls
    assert info["odometry_true"][2] < yaw1 - 0.2


def test_pointing_direction_reward_is_the_cosine_of_the_error(make_env):
    env = make_env("pointcog/PointingDirection-v0", **SMALL)
    _, info = env.reset(seed=3)
    true = np.array(info["true_direction_camera"])
    _, r, term, trunc, info = env.step(np.r_[0.0, 0.0, true])
    assert term and not trunc and r == pytest.approx(0.99) and info["angle_error_deg"] < 1e-3
    _, info = env.reset(seed=3)
    _, r, *_ = env.step(np.r_[0.0, 0.0, -true])
    assert r == pytest.approx(-1.01)
    # a small answer vector means "not yet"; max_steps of them truncate
    env2 = make_env("pointcog/PointingDirection-v0", max_steps=2, **SMALL)
    env2.reset(seed=3)
    _, _, t1, tr1, _ = env2.step(np.array([0, 0, 0.1, 0, 0], dtype=np.float32))
    _, r2, t2, tr2, _ = env2.step(np.zeros(5, dtype=np.float32))
    assert (t1, tr1, t2, tr2) == (False, False, False, True) and r2 == pytest.approx(-1.01)


ACTIONS = [[4, 3, 0], [3, 1, 0], [2, 2, 1], [4, 2, 0], [1, 4, 2], [2, 2, 0]]


def rollout_digest(env, seed: int) -> str:
    h = hashlib.sha256()
    obs, info = env.reset(seed=seed)
    for a in ACTIONS:
        for k in sorted(obs):
            h.update(obs[k].tobytes())
        h.update(json.dumps(info, sort_keys=True, default=str).encode())
        obs, r, term, trunc, info = env.step(a)
        h.update(repr((r, term, trunc)).encode())
        if term:
            break
    return h.hexdigest()


def test_same_seed_same_actions_same_bytes_also_after_another_episode_and_in_another_process(make_env):
    a = make_env("pointcog/PointAndLearn-v0", **SMALL)
    b = make_env("pointcog/PointAndLearn-v0", **SMALL)
    d1 = rollout_digest(a, 11)
    rollout_digest(b, 99)  # an intervening episode
    assert rollout_digest(b, 11) == d1
    assert rollout_digest(a, 12) != d1
    code = textwrap.dedent("""
        import gymnasium as gym, sim.envs
        from tests.sim.test_envs import rollout_digest
        env = gym.make("pointcog/PointAndLearn-v0", width=64, height=48)
        print(rollout_digest(env, 11)); env.close()
    """)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip().splitlines()[-1] == d1


@pytest.mark.parametrize("mode", ["sync", "async"])
def test_vector_envs(mode):
    # async workers are spawned: an EGL context (this process has one from the tests before) does not survive fork
    kw = {"vector_kwargs": {"context": "spawn"}} if mode == "async" else {}
    envs = gym.make_vec("pointcog/PointAndLearn-v0", num_envs=2, vectorization_mode=mode, **kw, **SMALL)
    try:
        obs, info = envs.reset(seed=[1, 2])
        assert obs["rgb"].shape == (2, 48, 64, 3) and obs["depth"].dtype == np.float32
        assert not np.array_equal(obs["rgb"][0], obs["rgb"][1])
        for _ in range(3):
            obs, rew, term, trunc, info = envs.step(np.array([[4, 2, 0], [2, 3, 0]]))
        assert rew.shape == (2,) and np.all(rew < 0)
    finally:
        envs.close()


def test_stable_baselines3_ppo_trains_on_both_envs():
    sb3 = pytest.importorskip("stable_baselines3", reason="Stable-Baselines3 is an optional extra (pip install .[rl])")
    for env_id in IDS:
        env = gym.make(env_id, depth_format="uint8", **SMALL)
        try:
            model = sb3.PPO("MultiInputPolicy", env, n_steps=16, batch_size=8, n_epochs=1, seed=0, verbose=0)
            assert {k for k, v in model.policy.features_extractor.extractors.items() if type(v).__name__ == "NatureCNN"} == {
                "rgb",
                "depth",
            }  # both images go to CNNs
            model.learn(total_timesteps=32)
            obs, _ = env.reset(seed=0)
            action, _ = model.predict(obs, deterministic=True)
            assert env.action_space.contains(action.astype(env.action_space.dtype))
        finally:
            env.close()


@pytest.mark.slow
def test_baseline_policy_learns_then_recognises(make_env):
    from sim.envs.policy import run_baseline

    env = make_env("pointcog/PointAndLearn-v0", n_rounds=2, p_repeat=1.0)
    (res,) = run_baseline(env, [0])
    kinds = [(d["kind"], d["correct"]) for d in res.decisions]
    assert kinds == [("new", True), ("class", True)], res.decisions
    assert res.log[0]["views"] >= 8


PD = "pointcog/PointingDirection-v0"
#: move, wait ("not yet"), turn, then answer: every path of a PointingDirection step
PD_ACTIONS = [[1.0, 0.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.1, 0.0, 0.0], [0.0, -1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.6, 0.8]]


def pd_digest(env, seed: int, actions=PD_ACTIONS) -> str:
    """Hash of a PointingDirection episode's observations, rewards and info (``level`` left out)."""
    h = hashlib.sha256()
    obs, info = env.reset(seed=seed)
    for a in actions:
        for k in sorted(obs):
            h.update(obs[k].tobytes())
        h.update(json.dumps({k: v for k, v in info.items() if k != "level"}, sort_keys=True, default=str).encode())
        obs, r, term, trunc, info = env.step(np.asarray(a, dtype=np.float32))
        h.update(repr((r, term, trunc)).encode())
        if term or trunc:
            break
    return h.hexdigest()


def test_levels_repeat_a_fixed_set_of_scenes_with_the_same_bytes(make_env):
    """Unseeded resets draw from the N training seeds; a cached first view (then moving, waiting, answering)
    gives the bytes a freshly built scene gives; explicit held-out seeds play their own scene."""
    plain = make_env(PD, **SMALL)
    env = make_env(PD, levels=2, start_level=10, **SMALL)
    check_env(env.unwrapped)
    _, info = env.reset(seed=900000)
    assert info["episode_seed"] == 900000 and info["level"] is None
    seeds = []
    for _ in range(6):
        _, info = env.reset()
        seeds.append(info["episode_seed"])
        assert info["level"] == info["episode_seed"] - 10
    assert set(seeds) == {10, 11}
    cache = env.unwrapped._cache
    assert 10 in cache and 11 in cache and 900000 in cache
    for s in (10, 11, 900000):  # every one a cached reset now
        assert pd_digest(env, s) == pd_digest(plain, s)
    obs, _ = env.reset(seed=10)
    obs["rgb"][:] = 0  # the caller's copy: the cache keeps its own
    assert env.reset(seed=10)[0]["rgb"].any()
    assert np.array_equal(env.reset(seed=11)[0]["depth"], plain.reset(seed=11)[0]["depth"])
    # the cache without levels (an evaluation that replays its seeds), and no cache
    replay = make_env(PD, level_cache_bytes=2**20, **SMALL)
    replay.reset(seed=11)
    assert 11 in replay.unwrapped._cache and pd_digest(replay, 11) == pd_digest(plain, 11)
    assert plain.unwrapped._cache is None and make_env(PD, levels=2, level_cache_bytes=0, **SMALL).unwrapped._cache is None


def test_level_settings_are_checked():
    for kw, name in (
        ({"levels": 0}, "levels"),
        ({"levels": 2.5}, "levels"),
        ({"levels": 3, "start_level": -1}, "start_level"),
        ({"levels": 3, "level_cache_bytes": -1}, "level_cache_bytes"),
    ):
        with pytest.raises(ValueError, match=name):
            gym.make(PD, **kw, **SMALL)


def test_level_cache_drops_the_least_recently_used_beyond_its_bound():
    from types import SimpleNamespace

    from sim.envs.base import CachedLevel, LevelCache

    def entry(n: int) -> CachedLevel:
        arrays = SimpleNamespace(rgb=np.zeros(0), depth=np.zeros(0))
        frame = SimpleNamespace(frame=arrays, mask=np.zeros(0), clean_depth=np.zeros(0))
        return CachedLevel(scene=None, frame=frame, obs={"rgb": np.zeros(n, np.uint8)})

    cache = LevelCache(max_bytes=250)
    for seed in (1, 2):
        cache.put(seed, entry(100))
    cache.get(1)  # 1 is now the most recently used
    cache.put(3, entry(100))
    assert 1 in cache and 3 in cache and 2 not in cache and cache.nbytes == 200
    cache.put(4, entry(300))  # larger than the bound: not kept, nothing dropped
    assert len(cache) == 2 and 4 not in cache
    assert not cache.get(1).obs["rgb"].flags.writeable


def test_ppo_benchmark_writes_its_figures_seeds_and_curve(tmp_path, monkeypatch):
    """benchmarks/ppo_pointing.py end to end on a tiny budget: result.json names every seed, the curve is an SVG."""
    pytest.importorskip("stable_baselines3", reason="Stable-Baselines3 is an optional extra (pip install .[rl])")
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[2] / "benchmarks" / "ppo_pointing.py"
    spec = importlib.util.spec_from_file_location("ppo_pointing", path)
    bench = importlib.util.module_from_spec(spec)
    monkeypatch.setitem(sys.modules, "ppo_pointing", bench)  # dataclasses look their module up there
    spec.loader.exec_module(bench)
    assert (
        bench.main(
            [
                "--out",
                str(tmp_path),
                "--steps",
                "32",
                "--levels",
                "2",
                "--eval",
                "1",
                "--eval-large",
                "0",
                "--const",
                "1",
                "--eval-every",
                "16",
                "--n-steps",
                "16",
                "--batch-size",
                "8",
            ]
        )
        == 0
    )
    out = json.loads((tmp_path / "result.json").read_text())
    assert out["seeds"]["train_levels"] == [0, 1] and out["seeds"]["heldout"] == [900000, 900000]
    assert out["steps"] == 32 and [p["steps"] for p in out["curve"]] == [1, 16, 32]
    assert {k: v["episodes"] for k, v in out["heldout"].items()} == {"ppo": 1, "random": 1, "blind_constant": 1}
    assert (tmp_path / "learning_curve.svg").read_text().lstrip().startswith("<?xml")
