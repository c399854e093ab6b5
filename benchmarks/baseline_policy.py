"""Success of the baseline policy (the pointcog pipeline, sim.envs.policy) on a held-out episode suite.

PointAndLearn-v0 episodes with seeds ``--first`` .. ``--first + --episodes - 1`` (default
5000-5029: the baseline was developed on seeds below 1000, so these are held out). An
episode succeeds when every round's answer is right ("new" for a class without a label,
the right label for one learned earlier in the episode). Prints the episode success rate,
the share of right answers per kind of round, the median episode time and, with
``--json``, every decision. Runs on the cores it is given (pin with ``taskset``).

    .venv/bin/python benchmarks/baseline_policy.py [--episodes 30] [--first 5000] [--width 640] [--bystanders N] [--json]

``--bystanders N`` puts N other people in the robot's view in every round (``n_bystanders``; they never point).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
from pathlib import Path

os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
sys.path.insert(0, str(Path(__file__).resolve().parent.parent))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=30)
    ap.add_argument("--first", type=int, default=5000)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--width", type=int, default=640)
    ap.add_argument("--bystanders", type=int, default=0, help="other people in the robot's view in every round (0-6)")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()

    import gymnasium as gym

    import sim.envs  # noqa: F401
    from sim.envs.policy import run_baseline

    env = gym.make(
        "pointcog/PointAndLearn-v0", n_rounds=args.rounds, width=args.width, height=args.width * 3 // 4, n_bystanders=args.bystanders
    )
    try:
        res = run_baseline(env, list(range(args.first, args.first + args.episodes)), progress=True)
    finally:
        env.close()
    decisions = [d for r in res for d in r.decisions]
    by_kind: dict[str, list[bool]] = {}
    for d in decisions:
        by_kind.setdefault("new" if d["true_is_new"] else "recognise", []).append(bool(d["correct"]))
    summary = {
        "episodes": len(res),
        "seeds": [args.first, args.first + args.episodes - 1],
        "rounds": args.rounds,
        "bystanders": args.bystanders,
        "resolution": [args.width, args.width * 3 // 4],
        "episode_success": round(sum(r.success for r in res) / len(res), 4),
        "round_accuracy": round(sum(d["correct"] for d in decisions) / len(decisions), 4),
        "by_truth": {k: {"n": len(v), "right": round(sum(v) / len(v), 4)} for k, v in sorted(by_kind.items())},
        "mean_reward": round(statistics.mean(r.reward for r in res), 3),
        "median_steps": statistics.median(r.steps for r in res),
        "median_episode_s": round(statistics.median(r.seconds for r in res), 2),
    }
    if args.json:
        summary["decisions"] = {r.seed: r.decisions for r in res}
        print(json.dumps(summary, indent=1, default=str))
    else:
        print(
            f"baseline on {summary['episodes']} held-out episodes (seeds {args.first}-{args.first + args.episodes - 1}, "
            f"{args.rounds} rounds, {args.width}x{args.width * 3 // 4}): episode success {summary['episode_success']:.1%}, "
            f"rounds right {summary['round_accuracy']:.1%} ("
            + ", ".join(f"{k} {v['right']:.1%} of {v['n']}" for k, v in summary["by_truth"].items())
            + f"); median {summary['median_steps']} steps, {summary['median_episode_s']:.1f} s per episode"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
