"""``pointcog/PointAndLearn-v0``: the closed loop of DESIGN.md as an interaction episode.

An episode is a session of ``n_rounds`` rounds in the life of one robot, which starts it
knowing no class. In each round a person points at an object on the floor (a scene of
:func:`sim.scene.recognition.make_scene`: the object, two distractors, the person beside it, the robot
2-2.8 m away seeing both the hand and the object). Round 0 shows a class never seen; each
later round shows, with probability ``p_repeat``, the same instance of a class already
shown (in a new room and layout), else a new class; the last round is a repeat when none
was. The robot may move (to look, or to drive round the object and collect views) and,
when ready, answers once per round; the answer ends the round and the next one begins
(a new scene; the robot stands at its start pose again).

Action: ``MultiDiscrete([5, 5, 2 + max_classes])`` = (v level, omega level, answer).
  * v / omega level k: ``MOTION_LEVELS[k]`` x ``v_max`` (0.4 m/s) / ``omega_max`` (1.2 rad/s),
    held for ``control_period`` (0.5 s); level 2 stands still;
  * answer 0: no answer yet (keep looking / moving); 1: "this is new: learn it";
    2 + j: "this is class j", where class j is the object the robot called new the (j+1)-th
    time in this episode (the labels an open-ended learner gives its classes, in order).
Reward:
  * correct "new" (the class has no label yet): +0.5; wrong "new": -1 (a label is still made);
  * correct recognition (label j names this class): +1, plus +0.5 the first time a label is
    recognised correctly (the class the robot learned is one it then recognises);
  * wrong or unknown label: -1; no answer within ``max_round_steps`` steps: -1, next round;
  * every step -0.005 (time), a bump into an obstacle -0.1.
The episode terminates after the last round. ``info`` carries the ground truth (round, true
class and target id, the labels so far, whether the answer was right) for evaluation;
policies that want to be fair use only the observation, ``info["new_round"]`` (which a
robot would hear as the person's "look at this") and ``info["room"]`` (the round's walls in the
odometry frame, as x_min, y_min, x_max, y_max: the map a robot has of the room it works in).
``n_bystanders`` (default 0) puts that many other people in the robot's view in every round, who never point
(the rest of each round's scene is the one without them).
"""

from __future__ import annotations

from dataclasses import astuple, dataclass
from typing import Any

import numpy as np
from gymnasium import spaces

from pointcog.types import MAX_BYSTANDERS
from sim.envs.base import MOTION_LEVELS, STILL, SimulatedRobotEnv, validate_integer_action
from sim.loop.orbit import RoomBounds
from sim.rng import stream
from sim.scene.recognition import Instance, make_scene
from sim.scene.spec import Scene
from sim.world.objects import CLASSES

NO_ANSWER, NEW = 0, 1
ACTION_NAMES = ("v level", "omega level", "answer")
MAX_DISTRACTORS = 10  # placed 1-2.4 m from the target; more would not fit beside it


@dataclass(frozen=True)
class Round:
    class_name: str
    instance: Instance
    layout_seed: int
    repeat: bool  # the class was shown before in this episode


def plan_rounds(seed: int, n_rounds: int, classes: tuple[str, ...], p_repeat: float) -> tuple[Round, ...]:
    """The episode's rounds, a deterministic function of the seed (see the module docstring)."""
    rng = stream(seed, "point-and-learn")
    order = [str(c) for c in rng.permutation(np.array(classes))]
    shown: list[str] = []
    instances: dict[str, Instance] = {}
    rounds: list[Round] = []
    for r in range(n_rounds):
        repeat = bool(shown) and (
            rng.random() < p_repeat or len(shown) == len(order) or (r == n_rounds - 1 and not any(x.repeat for x in rounds))
        )
        if repeat:
            cls = shown[int(rng.integers(len(shown)))]
        else:
            cls = order[len(shown)]
            shown.append(cls)
            instances[cls] = Instance(cls, int(rng.integers(0, 2**31)), 1.0)
        rounds.append(Round(cls, instances[cls], int(rng.integers(0, 2**31)), repeat))
    return tuple(rounds)


class PointAndLearnEnv(SimulatedRobotEnv):
    """Point, then recognise or learn: see the module docstring for actions and rewards."""

    def __init__(
        self,
        n_rounds: int = 3,
        max_classes: int = 8,
        max_round_steps: int = 200,
        p_repeat: float = 0.5,
        classes: tuple[str, ...] = CLASSES,
        n_distractors: int = 2,
        width: int = 640,
        height: int = 480,
        control_period: float = 0.5,
        render_mode: str | None = None,
        profile: str = "kinect",
        odometry_noise: bool = True,
        depth_format: str = "metres",
        n_bystanders: int = 0,
    ) -> None:
        super().__init__(width, height, control_period, render_mode=render_mode, profile=profile, depth_format=depth_format)
        if not isinstance(n_rounds, int) or n_rounds < 1:
            raise ValueError(f"n_rounds={n_rounds!r}: give an integer >= 1")
        if not isinstance(max_classes, int) or max_classes < 1:
            raise ValueError(f"max_classes={max_classes!r}: give an integer >= 1")
        if not isinstance(max_round_steps, int) or max_round_steps < 1:
            raise ValueError(f"max_round_steps={max_round_steps!r}: give an integer >= 1")
        if isinstance(n_distractors, bool) or not isinstance(n_distractors, (int, np.integer)) or not 0 <= n_distractors <= MAX_DISTRACTORS:
            raise ValueError(
                f"n_distractors={n_distractors!r}: give an integer from 0 to {MAX_DISTRACTORS} "
                "(the objects placed 1-2.4 m from the target besides it)"
            )
        if isinstance(n_bystanders, bool) or not isinstance(n_bystanders, (int, np.integer)) or not 0 <= n_bystanders <= MAX_BYSTANDERS:
            raise ValueError(f"n_bystanders={n_bystanders!r}: give an integer from 0 to {MAX_BYSTANDERS} (other people in view)")
        if not 0.0 <= p_repeat <= 1.0:
            raise ValueError(f"p_repeat={p_repeat!r}: give a probability in [0, 1]")
        unknown = [c for c in classes if c not in CLASSES]
        if unknown or len(set(classes)) < 2:
            raise ValueError(
                f"classes={classes!r}: give at least two of {', '.join(CLASSES)}" + (f" (unknown: {', '.join(unknown)})" if unknown else "")
            )
        self.n_rounds, self.max_classes, self.max_round_steps = n_rounds, max_classes, max_round_steps
        self.p_repeat, self.classes, self.n_distractors = float(p_repeat), tuple(classes), int(n_distractors)
        self.odometry_noise = bool(odometry_noise)
        self.n_bystanders = int(n_bystanders)
        self.action_space: spaces.MultiDiscrete = spaces.MultiDiscrete([len(MOTION_LEVELS), len(MOTION_LEVELS), 2 + max_classes])
        self._rounds: tuple[Round, ...] = ()
        self._labels: list[str] = []
        self._recognised: set[int] = set()
        self._round = 0
        self._round_step = 0
        self._last: dict[str, Any] = {}

    # ------------------------------------------------------------------ episode structure
    def round_scene(self, r: int) -> Scene:
        """The scene of round ``r`` of the current episode."""
        rd = self._rounds[r]
        return make_scene(
            rd.instance,
            rd.layout_seed,
            n_distractors=self.n_distractors,
            profile=self.profile,
            odometry_noise=self.odometry_noise,
            name=f"round{r}-{rd.class_name}",
            n_bystanders=self.n_bystanders,
        )

    def _start_round(self, r: int) -> dict[str, np.ndarray]:
        self._round, self._round_step = r, 0
        self._load(self.round_scene(r))
        return self._observe()

    def _info(self, **extra: Any) -> dict[str, Any]:
        rd = self._rounds[min(self._round, len(self._rounds) - 1)]
        truth = self._frame.truth if self._frame is not None else None
        info = {
            "round": self._round,
            "round_step": self._round_step,
            "new_round": self._round_step == 0,
            "true_class": rd.class_name,
            "true_is_new": rd.class_name not in self._labels,
            "target_id": None if truth is None else truth.target_id,
            "labels": tuple(self._labels),
            "odometry_true": tuple(float(x) for x in self._sim.robot.pose) if self._sim is not None else None,
            "room": self._room(),
        }
        info.update(extra)
        return info

    def _room(self) -> tuple[float, float, float, float] | None:
        """The round's room as the robot's map: its walls' inner faces (x_min, y_min, x_max, y_max) in the odometry
        frame, which starts as the world frame (the room is centred on the origin)."""
        if self._sim is None:
            return None
        return astuple(RoomBounds.from_size(self._sim.scene.room.size))

    # ------------------------------------------------------------------ gymnasium API
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        """A new episode; ``seed`` fixes every random choice (rounds, scenes, sensor noise)."""
        self._check_open()
        super().reset(seed=seed)
        ep_seed = int(self.np_random.integers(0, 2**31)) if seed is None else int(seed)
        self.episode_seed = ep_seed
        self._rounds = plan_rounds(ep_seed, self.n_rounds, self.classes, self.p_repeat)
        self._labels, self._recognised, self._frame_index = [], set(), 0
        self._last = {}
        self._ended = False
        obs = self._start_round(0)
        return obs, self._info(episode_seed=ep_seed, rounds=tuple(r.class_name for r in self._rounds))

    def step(self, action: Any):
        self._check_step()
        v, w, answer = (int(x) for x in validate_integer_action(action, self.action_space.nvec, ACTION_NAMES))
        reward = -0.005
        bumped = False
        if v != STILL or w != STILL:
            bumped = not self._drive(MOTION_LEVELS[v], MOTION_LEVELS[w])
            reward -= 0.1 if bumped else 0.0
        self._round_step += 1
        rd = self._rounds[self._round]
        decision: dict[str, Any] | None = None
        if answer != NO_ANSWER or self._round_step >= self.max_round_steps:
            decision, r = self._judge(answer, rd)
            reward += r
        info_extra: dict[str, Any] = {"bumped": bumped}
        if decision is not None:
            self._last = decision
            info_extra["decision"] = decision
            if self._round + 1 >= self.n_rounds:
                info = self._info(**info_extra)
                self._ended = True
                return self._observe(), float(reward), True, False, info  # the view after the last answer
            obs = self._start_round(self._round + 1)
        else:
            obs = self._observe()
        return obs, float(reward), False, False, self._info(**info_extra)

    def _judge(self, answer: int, rd: Round) -> tuple[dict[str, Any], float]:
        is_new = rd.class_name not in self._labels
        d: dict[str, Any] = {
            "round": self._round,
            "answer": answer,
            "true_class": rd.class_name,
            "true_is_new": is_new,
            "steps": self._round_step,
        }
        if answer == NO_ANSWER:
            d.update(kind="timeout", correct=False)
            return d, -1.0
        if answer == NEW:
            if len(self._labels) < self.max_classes:
                self._labels.append(rd.class_name)
            d.update(kind="new", correct=is_new, label=len(self._labels) - 1)
            return d, 0.5 if is_new else -1.0
        j = answer - 2
        ok = j < len(self._labels) and self._labels[j] == rd.class_name
        d.update(kind="class", label=j, label_class=self._labels[j] if j < len(self._labels) else None, correct=ok)
        if not ok:
            return d, -1.0
        bonus = 0.5 if j not in self._recognised else 0.0
        self._recognised.add(j)
        return d, 1.0 + bonus

    def _status_lines(self) -> list[str]:
        lines = [f"round {self._round + 1}/{self.n_rounds}  step {self._round_step}  labels {len(self._labels)}"]
        if self._last:
            d = self._last
            what = {"new": "new object", "class": f"class {d.get('label')}", "timeout": "no answer"}[d["kind"]]
            lines.append(f"last answer: {what} ({'right' if d['correct'] else 'wrong'}, it was {d['true_class']})")
        return lines
