"""``pointcog/PointingDirection-v0``: say where the person points.

Each episode is one scene of :func:`sim.scene.sampler.sample_scene` (the thesis's distance bands,
any heading of the person, 1-8 floor objects), always with a pointing gesture. The robot
may move for up to ``max_steps`` steps to get a better view, then answers with the 3D
pointing direction in its current camera frame (OpenCV optical frame: x right, y down,
z forward).

Action: ``Box(-1, 1, (5,))`` = (v, omega, dx, dy, dz).
  * v, omega: base command as fractions of ``v_max`` (0.4 m/s) and ``omega_max`` (1.2 rad/s),
    held for ``control_period`` (0.5 s);
  * (dx, dy, dz): the answer. While its norm is below ``answer_norm`` (0.5) it means "no
    answer yet" and the robot only moves; at or above, it is the answer (normalised) and
    the episode terminates.
Reward on the answer: cos of the angle between the answer and the true pointing
direction (1 is exact, 0 is 90 degrees off); -0.01 per step; -0.1 per bump; no answer
within ``max_steps`` truncates the episode with -1. ``info["angle_error_deg"]`` holds the
answer's error.

Scenes: ``reset(seed=s)`` plays the scene of seed ``s``; a reset without a seed draws one from the
env's generator (seeded by the first ``reset(seed=...)``). With ``levels=N`` (Procgen's
``num_levels``/``start_level``) those unseeded resets draw only from the N fixed seeds
``start_level .. start_level + N - 1``, the training set, while an explicit seed still plays its
own scene (evaluate on seeds outside the set to measure generalisation). The env keeps each
scene's first view (:class:`sim.envs.base.LevelCache`, at most ``level_cache_bytes`` of arrays;
by default 512 MiB with ``levels``, none without; give a number to cache repeated explicit seeds,
as an evaluation that replays them does), so a reset to a scene it has seen renders and builds
nothing until the robot first moves; observations, rewards and info are the same bytes as
without it. Reset's ``info["episode_seed"]`` is the scene's seed, ``info["level"]`` its index in
the training set (None outside it or without ``levels``).
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any

import numpy as np
from gymnasium import spaces

from sim.envs.base import LEVEL_CACHE_BYTES, CachedLevel, LevelCache, SimulatedRobotEnv, numeric_action
from sim.scene.sampler import SAMPLER_PRESETS, SamplerConfig, sample_scene

ACTION_NAMES = ("v", "omega", "dx", "dy", "dz")


class PointingDirectionEnv(SimulatedRobotEnv):
    """Estimate the pointing ray from the robot's view: see the module docstring."""

    def __init__(
        self,
        max_steps: int = 10,
        answer_norm: float = 0.5,
        sampler: str = "default",
        width: int = 640,
        height: int = 480,
        control_period: float = 0.5,
        render_mode: str | None = None,
        profile: str = "kinect",
        depth_format: str = "metres",
        levels: int | None = None,
        start_level: int = 0,
        level_cache_bytes: int | None = None,
    ) -> None:
        super().__init__(width, height, control_period, render_mode=render_mode, profile=profile, depth_format=depth_format)
        if not isinstance(max_steps, int) or max_steps < 1:
            raise ValueError(f"max_steps={max_steps!r}: give an integer >= 1")
        if not 0.0 < answer_norm <= 1.0:
            raise ValueError(f"answer_norm={answer_norm!r}: give a number in (0, 1]")
        if sampler not in SAMPLER_PRESETS:
            raise ValueError(f"sampler={sampler!r}: use one of {', '.join(SAMPLER_PRESETS)}")
        base: SamplerConfig = SAMPLER_PRESETS[sampler]
        # pointing scenes only, in the thesis's band mix
        self.sampler = replace(base, pointing_ratio=1.0, band_weights=(41.0, 169.0, 77.0), profile=profile)
        self.max_steps, self.answer_norm = max_steps, float(answer_norm)
        self.levels, self.start_level = check_levels(levels, start_level)
        if level_cache_bytes is None:
            level_cache_bytes = LEVEL_CACHE_BYTES if self.levels is not None else 0
        if not isinstance(level_cache_bytes, int) or isinstance(level_cache_bytes, bool) or level_cache_bytes < 0:
            raise ValueError(f"level_cache_bytes={level_cache_bytes!r}: give None or an integer >= 0")
        self._cache = LevelCache(level_cache_bytes) if level_cache_bytes > 0 else None
        self.action_space = spaces.Box(-1.0, 1.0, (5,), np.float32)
        self._steps = 0
        self._last_error: float | None = None

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        self._check_open()
        super().reset(seed=seed)
        self.episode_seed = self._draw_seed() if seed is None else int(seed)
        self._steps, self._last_error = 0, None
        self._ended = False
        cached = self._cache.get(self.episode_seed) if self._cache is not None else None
        if cached is None:
            obs = self._first_view(self.episode_seed)
        else:  # the scene's first view without building it: the simulation waits for the first move
            self._close_sim()
            self.scene, self._frame, self._last_obs = cached.scene, cached.frame, cached.obs
            self._frame_index = 1
            obs = cached.obs
        return {k: v.copy() for k, v in obs.items()}, self._info(episode_seed=self.episode_seed, level=self._level_of(self.episode_seed))

    def _draw_seed(self) -> int:
        """An unseeded reset's scene: any seed, or one of the training levels."""
        if self.levels is None:
            return int(self.np_random.integers(0, 2**31))
        return self.start_level + int(self.np_random.integers(0, self.levels))

    def _level_of(self, seed: int) -> int | None:
        if self.levels is None or not 0 <= seed - self.start_level < self.levels:
            return None
        return seed - self.start_level

    def _first_view(self, seed: int) -> dict[str, np.ndarray]:
        """Build ``seed``'s scene and observe it (kept in the level cache when there is one)."""
        self.scene = sample_scene(seed, 0, self.sampler)
        self._load(self.scene)
        self._frame_index = 0
        obs = self._observe()
        if self._cache is not None:
            assert self._frame is not None
            self._cache.put(seed, CachedLevel(self.scene, self._frame, obs))
        return obs

    def _info(self, **extra: Any) -> dict[str, Any]:
        assert self._frame is not None, "reset() first"
        t = self._frame.truth
        info = {
            "step": self._steps,
            "band": t.band,
            "hand_distance": t.hand_distance,
            "target_id": t.target_id,
            "true_direction_camera": None if t.ray_camera is None else tuple(float(x) for x in t.ray_camera.direction),
        }
        info.update(extra)
        return info

    def step(self, action: Any):
        self._check_step()
        a = numeric_action(action, 5, ACTION_NAMES, "numbers")
        if a.shape != (5,):
            raise ValueError(f"action has {a.size} entries; give 5: {', '.join(ACTION_NAMES)}")
        for k, v in enumerate(a):
            if not math.isfinite(v):
                raise ValueError(f"action[{k}] ({ACTION_NAMES[k]}) is {v}; give a number in [-1, 1]")
            if abs(v) > 1.0 + 1e-6:
                raise ValueError(f"action[{k}] ({ACTION_NAMES[k]}) = {v:g} is out of range [-1, 1]")
        assert self._frame is not None  # _check_step: reset() has observed a frame
        truth_before = self._frame.truth
        d = a[2:]
        n = float(np.linalg.norm(d))
        self._steps += 1
        if n >= self.answer_norm:
            assert truth_before.ray_camera is not None  # every episode's person points
            true = truth_before.ray_camera.direction
            cos = float(np.clip(np.dot(d / n, true), -1.0, 1.0))
            self._last_error = math.degrees(math.acos(cos))
            info = self._info(angle_error_deg=self._last_error, answered=True, bumped=False)
            self._ended = True
            return {k: v.copy() for k, v in self._last_obs.items()}, cos - 0.01, True, False, info
        reward = -0.01
        bumped = False
        if a[0] != 0.0 or a[1] != 0.0:
            if self._sim is None:  # a cached first view: build the scene now (render is a function of the state)
                self._load(self.scene)
            bumped = not self._drive(a[0], a[1])
            reward -= 0.1 if bumped else 0.0
        obs = self._observe()
        truncated = self._steps >= self.max_steps
        if truncated:
            reward -= 1.0
            self._ended = True
        return obs, reward, False, truncated, self._info(answered=False, bumped=bumped)

    def _observe(self) -> dict[str, np.ndarray]:
        if self._sim is None:  # a cached first view and the robot did not move: build the scene to render again
            self._load(self.scene)
        self._last_obs = super()._observe()
        return self._last_obs

    def _status_lines(self) -> list[str]:
        assert self._frame is not None, "reset() first"
        t = self._frame.truth
        line = f"step {self._steps}/{self.max_steps}  hand {t.hand_distance:.2f} m ({t.band})"
        if self._last_error is not None:
            line += f"  answer off by {self._last_error:.1f} deg"
        return [line]


def check_levels(levels: int | None, start_level: int) -> tuple[int | None, int]:
    """(levels, start_level), or a ValueError naming the bad one."""
    if levels is not None and (not isinstance(levels, int) or isinstance(levels, bool) or levels < 1):
        raise ValueError(f"levels={levels!r}: give None (any scene) or an integer >= 1")
    if not isinstance(start_level, int) or isinstance(start_level, bool) or start_level < 0:
        raise ValueError(f"start_level={start_level!r}: give an integer >= 0")
    return levels, start_level
