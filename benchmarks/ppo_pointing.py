"""PPO (Stable-Baselines3) on PointingDirection-v0 against a random policy and the blind constant answer.

Trains ``PPO("MultiInputPolicy")`` for ``--steps`` env steps on the SB3-ready observation (``rgb`` and
8-bit ``depth`` through CNNs, ``odometry`` and ``camera_pose`` through an MLP) at ``--width`` x
``--height``, then answers ``--eval`` held-out episodes (seeds 900000..; training episodes draw their
seeds from the env's generator) with the trained policy (its mean action), a random policy (uniform
actions until it answers) and the blind constant answer (the mean true direction over ``--const``
other episodes, seeds 800000..: the best answer that ignores the image). Prints mean reward and mean
angle error of each, the training steps and the wall time. Needs the rl extra (torch, SB3).

    /tmp/trainenv/bin/python benchmarks/ppo_pointing.py [--steps 2000] [--width 64] [--height 48] [--json]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

EVAL_FIRST, CONST_FIRST = 900_000, 800_000


def _make(width: int, height: int) -> Any:
    import gymnasium as gym

    import sim.envs  # noqa: F401

    return gym.make("pointcog/PointingDirection-v0", width=width, height=height, depth_format="uint8")


def episode(env: Any, seed: int, act: Callable[[Any], np.ndarray]) -> tuple[float, float | None]:
    """(return, angle error in degrees or None when it never answered) of one episode."""
    obs, _ = env.reset(seed=seed)
    total = 0.0
    while True:
        obs, r, term, trunc, info = env.step(np.asarray(act(obs), dtype=np.float32))
        total += float(r)
        if term or trunc:
            return total, info.get("angle_error_deg")


def constant_direction(env: Any, seeds: range) -> np.ndarray:
    """The mean true pointing direction (camera frame) over ``seeds``' first views, normalised."""
    dirs = [np.array(env.reset(seed=s)[1]["true_direction_camera"]) for s in seeds]
    mean = np.mean(dirs, axis=0)
    return mean / np.linalg.norm(mean)


def summary(results: list[tuple[float, float | None]]) -> dict[str, Any]:
    errors = [e for _, e in results if e is not None]
    return {"mean_reward": round(statistics.mean(r for r, _ in results), 4),
            "mean_angle_error_deg": round(statistics.mean(errors), 2) if errors else None,
            "answered": len(errors), "episodes": len(results)}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--width", type=int, default=64)
    ap.add_argument("--height", type=int, default=48)
    ap.add_argument("--eval", type=int, default=20)
    ap.add_argument("--const", type=int, default=100)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()

    import torch
    from stable_baselines3 import PPO

    torch.set_num_threads(1)
    env = _make(args.width, args.height)
    t0 = time.perf_counter()
    model = PPO("MultiInputPolicy", env, n_steps=256, batch_size=64, n_epochs=4, seed=args.seed, verbose=0)
    model.learn(total_timesteps=args.steps)
    train_s = time.perf_counter() - t0
    seeds = range(EVAL_FIRST, EVAL_FIRST + args.eval)
    rng = np.random.default_rng(args.seed)
    const = np.r_[0.0, 0.0, constant_direction(env, range(CONST_FIRST, CONST_FIRST + args.const))]
    out = {
        "steps": args.steps, "resolution": [args.width, args.height], "train_s": round(train_s, 1),
        "eval_seeds": [seeds[0], seeds[-1]],
        "ppo": summary([episode(env, s, lambda o: model.predict(o, deterministic=True)[0]) for s in seeds]),
        "random": summary([episode(env, s, lambda o: rng.uniform(-1, 1, 5)) for s in seeds]),
        "blind_constant": summary([episode(env, s, lambda o: const) for s in seeds]),
    }
    env.close()
    if args.json:
        print(json.dumps(out, indent=1))
    else:
        print(f"PPO {args.steps} steps at {args.width}x{args.height} ({train_s:.0f} s); {args.eval} held-out episodes:")
        for name in ("ppo", "random", "blind_constant"):
            r = out[name]
            print(f"  {name:15s} mean reward {r['mean_reward']:+.3f}  mean angle error {r['mean_angle_error_deg']} deg "
                  f"({r['answered']}/{r['episodes']} answered)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
