"""PPO (Stable-Baselines3) learns PointingDirection-v0 from the observation: trained on a fixed set of scenes,
scored on held-out seeds against a random policy and the blind constant answer.

Training episodes draw their scene from ``--levels`` fixed seeds (``--start-level`` ..; the env's ``levels``
option, like Procgen's ``num_levels``, whose cache makes a repeated scene's reset cheap). The policy is a small
CNN on rgb and 8-bit depth stacked (4 channels) plus the flat odometry and camera pose (``SmallCnn``). Every
``--eval-every`` steps the deterministic policy (its mean action) answers the held-out episodes (seeds
900000 .. 900000 + ``--eval`` - 1, never trained on) and as many training scenes: the learning curve. At the end
PPO, a random policy (uniform actions until it answers) and the blind constant answer (the mean true direction
over ``--const`` other episodes, seeds 800000 ..: the best answer that ignores the image) answer the same
held-out episodes, and also ``--eval-large`` held-out episodes for a less noisy figure. Writes ``result.json``
(figures, seeds, settings, the curve) and ``learning_curve.svg`` to ``--out``. Needs torch, SB3 and matplotlib.

    taskset -c 1 /tmp/trainenv/bin/python benchmarks/ppo_pointing.py --out /tmp/ppo [--steps 200000] [--levels 1000]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

EVAL_FIRST, CONST_FIRST = 900_000, 800_000
#: bytes of first views the evaluation env keeps (the held-out and training scenes it replays)
EVAL_CACHE_BYTES = 256 * 2**20

Policy = Callable[[dict[str, np.ndarray]], np.ndarray]


@dataclass(frozen=True)
class Score:
    """One policy on a list of episodes."""

    mean_reward: float
    mean_angle_error_deg: float | None
    answered: int
    episodes: int


@dataclass(frozen=True)
class CurvePoint:
    """The deterministic policy's mean angle error after ``steps`` training steps."""

    steps: int
    train_s: float
    heldout_deg: float | None
    train_levels_deg: float | None


def make_env(width: int, height: int, **kw: Any) -> Any:
    import gymnasium as gym

    import sim.envs  # noqa: F401  (registers the ids)

    return gym.make("pointcog/PointingDirection-v0", width=width, height=height, depth_format="uint8", **kw)


def episode(env: Any, seed: int, act: Policy) -> tuple[float, float | None]:
    """(return, angle error in degrees or None when it never answered) of one episode."""
    obs, _ = env.reset(seed=seed)
    total = 0.0
    while True:
        obs, r, term, trunc, info = env.step(np.asarray(act(obs), dtype=np.float32))
        total += float(r)
        if term or trunc:
            return total, info.get("angle_error_deg")


def score(env: Any, seeds: list[int], act: Policy) -> Score:
    results = [episode(env, s, act) for s in seeds]
    errors = [e for _, e in results if e is not None]
    return Score(
        mean_reward=round(statistics.mean(r for r, _ in results), 4),
        mean_angle_error_deg=round(statistics.mean(errors), 2) if errors else None,
        answered=len(errors),
        episodes=len(results),
    )


def constant_direction(env: Any, seeds: list[int]) -> np.ndarray:
    """The mean true pointing direction (camera frame) over ``seeds``' first views, normalised."""
    dirs = [np.array(env.reset(seed=s)[1]["true_direction_camera"]) for s in seeds]
    mean = np.mean(dirs, axis=0)
    return mean / np.linalg.norm(mean)


def small_cnn_class() -> type:
    """``SmallCnn``, SB3's features extractor for this observation (made here so torch is imported only when used)."""
    import torch
    from stable_baselines3.common.torch_layers import BaseFeaturesExtractor

    class SmallCnn(BaseFeaturesExtractor):
        """rgb and depth stacked through 3 strided convolutions, concatenated with odometry and camera pose."""

        def __init__(self, observation_space: Any, features_dim: int = 128) -> None:
            super().__init__(observation_space, features_dim)
            rgb = observation_space["rgb"]  # SB3 hands images channel first
            channels = rgb.shape[0] + observation_space["depth"].shape[0]
            nn = torch.nn
            self.cnn = nn.Sequential(
                nn.Conv2d(channels, 16, 5, stride=2, padding=2),
                nn.ReLU(),
                nn.Conv2d(16, 32, 3, stride=2, padding=1),
                nn.ReLU(),
                nn.Conv2d(32, 32, 3, stride=2, padding=1),
                nn.ReLU(),
                nn.Flatten(),
            )
            with torch.no_grad():
                n = self.cnn(torch.zeros(1, channels, *rgb.shape[1:])).shape[1]
            poses = observation_space["odometry"].shape[0] + observation_space["camera_pose"].shape[0]
            self.head = nn.Sequential(nn.Linear(n + poses, features_dim), nn.ReLU())

        def forward(self, obs: dict[str, Any]) -> Any:
            image = torch.cat([obs["rgb"], obs["depth"]], dim=1)
            return self.head(torch.cat([self.cnn(image), obs["odometry"], obs["camera_pose"]], dim=1))

    return SmallCnn


def predictor(model: Any) -> Policy:
    return lambda obs: model.predict(obs, deterministic=True)[0]


def curve_callback(model_eval: Callable[[], tuple[float | None, float | None]], every: int) -> Any:
    """An SB3 callback that scores the policy every ``every`` steps; ``.points`` holds the curve, ``.eval_s``
    the time it took (left out of the training time)."""
    from stable_baselines3.common.callbacks import BaseCallback

    class Curve(BaseCallback):
        def __init__(self) -> None:
            super().__init__()
            self.points: list[CurvePoint] = []
            self.eval_s = 0.0
            self.next = 0
            self.t0 = time.perf_counter()

        def _on_step(self) -> bool:
            if self.num_timesteps >= self.next:
                self.record()
                self.next += every
            return True

        def record(self) -> None:
            t = time.perf_counter()
            held, train = model_eval()
            self.eval_s += time.perf_counter() - t
            self.points.append(
                CurvePoint(
                    steps=int(self.num_timesteps),
                    train_s=round(time.perf_counter() - self.t0 - self.eval_s, 1),
                    heldout_deg=held,
                    train_levels_deg=train,
                )
            )
            print(f"  {self.num_timesteps:7d} steps: held-out {held} deg, training levels {train} deg", flush=True)

    return Curve()


def plot(points: list[CurvePoint], const_deg: float | None, random_deg: float | None, n_eval: int, path: Path) -> None:
    """The learning curve as a small SVG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    plt.rcParams.update({"svg.fonttype": "none", "svg.hashsalt": "pointcog"})  # text as text (small), stable ids

    fig, ax = plt.subplots(figsize=(6, 3.4))
    x = [p.steps / 1000 for p in points]
    nan = float("nan")  # a point where the policy never answered is left out
    ax.plot(x, [nan if p.heldout_deg is None else p.heldout_deg for p in points], "o-", ms=3, label=f"PPO, {n_eval} held-out seeds")
    ax.plot(
        x,
        [nan if p.train_levels_deg is None else p.train_levels_deg for p in points],
        "s--",
        ms=3,
        alpha=0.7,
        label=f"PPO, {n_eval} training levels",
    )
    for value, name, style in ((const_deg, "blind constant", ":"), (random_deg, "random policy", "-.")):
        if value is not None:
            ax.axhline(value, color="grey", ls=style, label=f"{name} (held-out)")
    ax.set_xlabel("training steps (thousands)")
    ax.set_ylabel("mean angle error (deg)")
    ax.set_title("PPO on pointcog/PointingDirection-v0")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, metadata={"Date": None})
    plt.close(fig)


def parse(argv: list[str] | None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, required=True, help="folder for result.json and learning_curve.svg")
    ap.add_argument("--steps", type=int, default=200_000)
    ap.add_argument("--levels", type=int, default=1000, help="training scenes (seeds start-level ..)")
    ap.add_argument("--start-level", type=int, default=0)
    ap.add_argument("--width", type=int, default=64)
    ap.add_argument("--height", type=int, default=48)
    ap.add_argument("--eval", type=int, default=20, help="held-out episodes (seeds 900000 ..)")
    ap.add_argument("--eval-large", type=int, default=200, help="held-out episodes of the final, larger score (0: none)")
    ap.add_argument("--eval-every", type=int, default=10_000)
    ap.add_argument("--const", type=int, default=100, help="episodes the blind constant is the mean of (seeds 800000 ..)")
    ap.add_argument("--seed", type=int, default=0, help="PPO's seed and the random policy's")
    ap.add_argument("--n-steps", type=int, default=1024)
    ap.add_argument("--batch-size", type=int, default=128)
    ap.add_argument("--n-epochs", type=int, default=4)
    ap.add_argument("--lr", type=float, default=3e-4)
    ap.add_argument("--log-std-init", type=float, default=-0.5)
    args = ap.parse_args(argv)
    if args.out.exists() and not args.out.is_dir():
        ap.error(f"--out {args.out}: a file is there; give a folder")
    if args.start_level + args.levels > CONST_FIRST:
        ap.error(f"--start-level {args.start_level} --levels {args.levels}: training seeds must stay below {CONST_FIRST}")
    return args


def train(args: argparse.Namespace, env: Any, eval_env: Any) -> tuple[Any, Any, float]:
    """The trained model, its curve callback and the training time (learn's wall time less the curve's scoring)."""
    from stable_baselines3 import PPO

    held = list(range(EVAL_FIRST, EVAL_FIRST + args.eval))
    levels = list(range(args.start_level, args.start_level + min(args.eval, args.levels)))
    model = PPO(
        "MultiInputPolicy",
        env,
        n_steps=args.n_steps,
        batch_size=args.batch_size,
        n_epochs=args.n_epochs,
        learning_rate=args.lr,
        seed=args.seed,
        verbose=0,
        policy_kwargs={"features_extractor_class": small_cnn_class(), "log_std_init": args.log_std_init, "net_arch": [64]},
    )

    def now() -> tuple[float | None, float | None]:
        act = predictor(model)
        return (score(eval_env, held, act).mean_angle_error_deg, score(eval_env, levels, act).mean_angle_error_deg)

    curve = curve_callback(now, args.eval_every)
    t0 = time.perf_counter()
    model.learn(total_timesteps=args.steps, callback=curve)
    if curve.points[-1].steps != model.num_timesteps:
        curve.record()
    return model, curve, time.perf_counter() - t0 - curve.eval_s


def main(argv: list[str] | None = None) -> int:
    args = parse(argv)
    import torch

    torch.set_num_threads(1)
    args.out.mkdir(parents=True, exist_ok=True)
    env = make_env(args.width, args.height, levels=args.levels, start_level=args.start_level)
    eval_env = make_env(args.width, args.height, level_cache_bytes=EVAL_CACHE_BYTES)
    model, curve, train_s = train(args, env, eval_env)
    held = list(range(EVAL_FIRST, EVAL_FIRST + args.eval))
    large = list(range(EVAL_FIRST, EVAL_FIRST + args.eval_large))
    const_seeds = list(range(CONST_FIRST, CONST_FIRST + args.const))
    t0 = time.perf_counter()
    const = np.r_[0.0, 0.0, constant_direction(eval_env, const_seeds)]
    rng = np.random.default_rng(args.seed)
    policies: dict[str, Policy] = {"ppo": predictor(model), "random": lambda o: rng.uniform(-1, 1, 5), "blind_constant": lambda o: const}
    scores = {name: asdict(score(eval_env, held, act)) for name, act in policies.items()}
    large_scores = {name: asdict(score(eval_env, large, act)) for name, act in policies.items()} if large else None
    out = {
        "env": "pointcog/PointingDirection-v0",
        "resolution": [args.width, args.height],
        "depth_format": "uint8",
        "algorithm": "SB3 PPO MultiInputPolicy, SmallCnn features (rgb+depth 4 channels)",
        "settings": {k: str(v) if isinstance(v, Path) else v for k, v in vars(args).items()},
        "steps": int(model.num_timesteps),
        "train_s": round(train_s, 1),
        "steps_per_s": round(model.num_timesteps / train_s, 1),
        "torch_threads": torch.get_num_threads(),
        "seeds": {
            "ppo": args.seed,
            "random_policy": args.seed,
            "train_levels": [args.start_level, args.start_level + args.levels - 1],
            "heldout": [held[0], held[-1]],
            "heldout_large": [large[0], large[-1]] if large else None,
            "blind_constant_from": [const_seeds[0], const_seeds[-1]],
        },
        "blind_constant_direction": [round(float(x), 4) for x in const[2:]],
        "heldout": scores,
        "heldout_large": large_scores,
        "final_eval_s": round(time.perf_counter() - t0, 1),
        "curve": [asdict(p) for p in curve.points],
    }
    env.close()
    eval_env.close()
    (args.out / "result.json").write_text(json.dumps(out, indent=1) + "\n")
    plot(
        curve.points,
        scores["blind_constant"]["mean_angle_error_deg"],
        scores["random"]["mean_angle_error_deg"],
        args.eval,
        args.out / "learning_curve.svg",
    )
    print(json.dumps({k: out[k] for k in ("steps", "train_s", "steps_per_s", "heldout", "heldout_large")}, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
