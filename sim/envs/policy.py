"""Baseline policies: the full pointcog pipeline acting through the gymnasium envs' actions.

:class:`PointAndLearnBaseline` plays ``pointcog/PointAndLearn-v0`` as the thesis's robot
would, from the observation alone (``info["new_round"]`` tells it the person started
pointing; it reads ``info["bumped"]`` as its bumper):

1. perceive: the shipped detector gives the hand and human boxes, :class:`pointcog.Pipeline`
   the pointing ray and the selected floor object; its cloud (with its pieces, in the
   odometry frame) gives a descriptor that the robot's :class:`pointcog.memory.ObjectsMemory`
   (empty at the start of an episode) recognises with confidence >= 0.45: answer that label.
   Nothing found: look again, turning to the detected person and stepping closer every other
   frame, for up to 8 frames;
2. otherwise: plan an orbit around the object and follow it with the closed loop's geometry
   (:mod:`sim.loop.orbit`: :func:`sim.loop.orbit.object_layout`, :func:`sim.loop.orbit.plan_orbit` and the legs
   of :class:`sim.loop.orbit.OrbitFollower`, the other objects, the person, bumps and the walls (the
   env's ``info["room"]``, or the room the policy is given) as obstacles), driving each leg with the env's discrete (v, omega)
   levels; face the object at each viewpoint, segment it (:func:`pointcog.objects.run`, the
   candidate nearest the tracked position). After 4 views (the first frame's included), when 3
   are recognised as one class, answer that class; else drive on, learn the views as a new
   class and answer "new" (the env's labels count the "new" answers; memory class ids map to them).

:class:`PointingDirectionBaseline` answers ``pointcog/PointingDirection-v0`` with the
pipeline's ray. :func:`run_baseline` runs either on a list of episode seeds.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from pointcog import descriptor as descriptor_stage
from pointcog import objects as objects_stage
from pointcog.descriptor import DescriptorConfig
from pointcog.direction import human_center
from pointcog.memory import MemoryConfig, ObjectsMemory
from pointcog.objects import object_cloud
from pointcog.pipeline import Pipeline
from pointcog.types import Intrinsics, RGBDFrame
from sim.envs.base import MOTION_LEVELS, STILL, frame_from_observation
from sim.envs.point_and_learn import NEW, NO_ANSWER
from sim.loop.orbit import (
    UP,
    LearningConfig,
    Leg,
    OrbitFollower,
    RoomBounds,
    camera_pitch_deg,
    nearest_candidate,
    object_layout,
    plan_orbit,
    to_world,
    tracking_gate,
    wrap,
)

logger = logging.getLogger(__name__)


def _level(fraction: float) -> int:
    """Index of the motion level nearest ``fraction`` (clipped to [-1, 1])."""
    return int(np.argmin(np.abs(MOTION_LEVELS - float(np.clip(fraction, -1.0, 1.0)))))


@dataclass(frozen=True)
class BaselineConfig:
    """n_views: viewpoints of the orbit (the thesis uses 18-28; fewer keep episodes short).
    perceive_tries: frames to try when nothing is found before answering "new" anyway; every other
    try the robot turns to the detected person or steps towards them (until ``approach_until`` m).
    reach: waypoint tolerance (m); face_tol_deg: heading tolerance when facing the object;
    turn_first_deg: a waypoint further off the heading than this is turned to before driving.
    gate: largest distance (m) between a view's candidate and the tracked position; track_weight: the
    weight of each new view's centroid in the tracked position (:class:`sim.loop.orbit.OrbitFollower`).
    step_reserve: steps kept back from the round's limit to answer in time.
    accept_confidence: a first-frame recognition at least this confident is answered at once; a
    weaker one (or none) starts the orbit, and after ``verify_views`` views (the first frame's
    included) a label that ``verify_votes`` of them recognise is answered instead of learning on."""

    n_views: int = 10
    perceive_tries: int = 8
    approach_until: float = 1.8
    reach: float = 0.15
    face_tol_deg: float = 9.0
    turn_first_deg: float = 25.0
    gate: float = 0.45
    step_reserve: int = 3
    accept_confidence: float = 0.45
    verify_views: int = 4
    verify_votes: int = 3
    track_weight: float = 0.3
    learning: LearningConfig = LearningConfig(n_views=10, step_out=(0.0,))  # a blocked viewpoint is skipped
    memory: MemoryConfig = field(default_factory=MemoryConfig.ours)
    descriptor: DescriptorConfig = DescriptorConfig(method="dsa+d2")


@dataclass
class _Orbit:
    """The orbit in progress: the shared follower's legs, driven one discrete action at a time."""

    follower: OrbitFollower
    clouds: list[np.ndarray]  # the first frame's target, then one per view
    gate: float
    leg: Leg | None = None  # the leg being driven
    at: int = 0  # index of the point of ``leg.path`` driven to
    legs: int = 0  # legs done
    replan: bool = False  # a bump: find a new path for the leg once backed off
    back_off: int = 0
    bumps: int = 0
    tries: int = 0
    last_v: float = 0.0
    verified: int | None = None  # a class most early views are recognised as


class PointAndLearnBaseline:
    """The pointcog pipeline as a policy for PointAndLearn-v0 (module docstring)."""

    def __init__(
        self,
        intrinsics: Intrinsics,
        config: BaselineConfig = BaselineConfig(),
        detector: Any = None,
        pipeline: Pipeline | None = None,
        control_period: float = 0.5,
        v_max: float = 0.4,
        omega_max: float = 1.2,
        max_round_steps: int = 200,
        room: RoomBounds | None = None,
        use_env_room: bool = True,
    ) -> None:
        """``room``: the walls in the odometry frame, when the robot has that map (None: no walls known);
        ``use_env_room``: take each round's walls from the env's ``info["room"]`` (the robot's map of the room)."""
        self.intrinsics, self.config, self.room = intrinsics, config, room
        self.use_env_room = use_env_room
        pipeline = pipeline or Pipeline()
        if pipeline.detector is None:  # the pipeline's own detector path gives the hand and human boxes
            from pointcog.gesture import GestureClassifier

            if detector is None:
                from pointcog.detect import Detector

                detector = Detector.load(threads=1)
            # the gesture classifier picks the pointing hand where several people are in view (Pipeline.pointing_hand)
            pipeline = Pipeline(pipeline.config, detector, gesture=GestureClassifier.load(threads=1))
        self.pipeline = pipeline
        self.period, self.v_max, self.omega_max = control_period, v_max, omega_max
        self.max_round_steps = max_round_steps
        self.reset()

    @classmethod
    def for_env(cls, env: Any, **kw: Any) -> PointAndLearnBaseline:
        u = env.unwrapped
        return cls(
            u.intrinsics, control_period=u.control_period, v_max=u.v_max, omega_max=u.omega_max, max_round_steps=u.max_round_steps, **kw
        )

    def reset(self) -> None:
        """A new episode: the robot forgets everything."""
        self.memory = ObjectsMemory(self.config.memory)
        self._labels = 0  # "new" answers so far: the env's labels
        self._label_of: dict[int, int] = {}  # memory class id -> label
        self._orbit: _Orbit | None = None
        self._tries = 0
        self._round_steps = 0
        self.log: list[dict[str, Any]] = []  # one entry per round: what the robot perceived and decided
        self.ms: dict[str, list[float]] = {}

    def _time(self, name: str, t0: float) -> None:
        self.ms.setdefault(name, []).append((time.perf_counter() - t0) * 1e3)

    def _frame(self, obs: dict[str, np.ndarray]) -> RGBDFrame:
        return frame_from_observation(obs, self.intrinsics)

    # ------------------------------------------------------------------ acting
    def act(self, obs: dict[str, np.ndarray], info: dict[str, Any]) -> np.ndarray:
        if info.get("new_round", False):
            self._orbit, self._tries, self._round_steps = None, 0, 0
            if self.use_env_room and info.get("room") is not None:
                self.room = RoomBounds(*(float(v) for v in info["room"]))
        self._round_steps += 1
        if self._orbit is None:
            return self._perceive(obs)
        return self._drive(obs, bool(info.get("bumped", False)))

    @staticmethod
    def _action(v: int = STILL, w: int = STILL, answer: int = NO_ANSWER) -> np.ndarray:
        return np.array([v, w, answer], dtype=np.int64)

    def _perceive(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        cfg = self.config
        frame = self._frame(obs)
        t0 = time.perf_counter()
        per = self.pipeline.perceive(frame)
        self._time("perceive", t0)
        if "detect" in per.timings_ms:
            self.ms.setdefault("detect", []).append(per.timings_ms["detect"])
        cand = per.target_object
        if cand is None:
            self._tries += 1
            if self._tries < cfg.perceive_tries:
                return self._look_again(frame, per.human_box)
            self.log.append({"decision": "new", "why": f"nothing found ({per.stopped_at}: {per.reason})"})
            return self._answer_new()
        T, objs, sel = frame.T_world_camera, per.objects, per.target
        assert objs is not None and sel is not None and sel.index is not None  # a target object was selected
        whole = object_cloud(objs.candidates, sel.index, T)
        t0 = time.perf_counter()
        d = descriptor_stage.run(whole, cfg.descriptor, up=UP)
        rec = self.memory.recognize(d.vector) if d.vector is not None and self.memory.n_classes else None
        self._time("recognize", t0)
        if rec is not None and rec.found and rec.confidence >= cfg.accept_confidence:
            assert rec.class_id is not None  # a found recognition names its class
            return self._answer_class(int(rec.class_id), f"recognised ({rec.confidence:.2f})")
        plan = self._plan(frame, per, obs["odometry"][:2])
        gate = tracking_gate(plan, cfg.learning, gate=cfg.gate)
        # a round has a step budget: no way back for skipped viewpoints; the track follows the latest views
        follower = OrbitFollower(plan, cfg.learning, way_back=False, track_weight=cfg.track_weight)
        self._orbit = _Orbit(follower, [whole.astype(np.float32)], gate)
        self.log.append(
            {
                "decision": "learn",
                "why": (rec.reason if rec is not None else "memory is empty"),
                "orbit_radius": plan.radius,
                "arc_deg": plan.arc_deg,
                "viewpoints": len(plan.angles),
            }
        )
        return self._drive(obs, False)

    def _plan(self, frame: RGBDFrame, per: Any, robot_xy: np.ndarray) -> Any:
        """The orbit around the perceived target (:func:`sim.loop.orbit.plan_orbit`, the closed loop's planner)."""
        T = frame.T_world_camera
        assert T is not None  # an observation's frame carries the camera pose
        cand = per.target_object
        others = [to_world(c.points, T) for c in per.objects.candidates if c is not cand]
        hc = human_center(frame, per.human_box) if per.human_box is not None else None
        person = to_world(hc[None], T)[0, :2] if hc is not None else None
        layout = object_layout(to_world(cand.points, T), others, person, self.config.learning)
        return plan_orbit(
            layout.track,
            robot_xy,
            layout.obstacles,
            layout.radius,
            layout.height,
            float(T[2, 3]),
            camera_pitch_deg(T),
            self.intrinsics.fov_deg[1],
            self.config.learning,
            self.room,
        )

    def _look_again(self, frame: RGBDFrame, human_box) -> np.ndarray:
        """Nothing found: every other try, turn to the person (when detected) or step closer, for a bigger hand."""
        if self._tries % 2 == 1 or human_box is None:
            return self._action()  # a new frame, new sensor noise
        u = 0.5 * (human_box[0] + human_box[2])
        e = -math.atan((u - self.intrinsics.cx) / self.intrinsics.fx)  # pixels right of centre: turn right
        if abs(e) > math.radians(8.0):
            return self._action(w=_level(e / (self.omega_max * self.period)))
        c = human_center(frame, human_box)
        if c is not None and c[2] > self.config.approach_until:
            return self._action(v=_level(0.5))
        return self._action()

    def _answer_class(self, class_id: int, why: str) -> np.ndarray:
        label = self._label_of[class_id]
        if self.log and self.log[-1]["decision"] == "learn" and self._orbit is not None:
            self.log[-1].update(decision="class", label=label, why=why, views=len(self._orbit.clouds))
        else:
            self.log.append({"decision": "class", "label": label, "why": why})
        self._orbit = None
        return self._action(answer=2 + label)

    def _answer_new(self) -> np.ndarray:
        self._labels += 1
        return self._action(answer=NEW)

    def _verify(self) -> int | None:
        """The class that most of the views so far are recognised as, when enough agree."""
        o, cfg = self._orbit, self.config
        assert o is not None  # called while orbiting
        votes: dict[int, int] = {}
        for c in o.clouds:
            d = descriptor_stage.run(c, cfg.descriptor, up=UP)
            r = self.memory.recognize(d.vector) if d.vector is not None else None
            if r is not None and r.found:
                assert r.class_id is not None  # a found recognition names its class
                votes[int(r.class_id)] = votes.get(int(r.class_id), 0) + 1
        if not votes:
            return None
        cid, n = max(votes.items(), key=lambda kv: kv[1])
        return cid if n >= cfg.verify_votes else None

    def _finish(self) -> np.ndarray:
        """Learn the collected views as a new class and say so."""
        o = self._orbit
        assert o is not None
        ds = [descriptor_stage.run(c, self.config.descriptor, up=UP) for c in o.clouds]
        X = np.array([d.vector for d in ds if d.found])
        if len(X) >= 1:
            cid = self.memory.learn(X if len(X) >= 2 else np.vstack([X, X]))
            self._label_of[int(cid)] = self._labels
        self.log[-1].update(views=len(o.clouds), bumps=o.bumps, waypoints_done=o.legs)
        self._orbit = None
        return self._answer_new()

    def _drive(self, obs: dict[str, np.ndarray], bumped: bool) -> np.ndarray:
        cfg, o = self.config, self._orbit
        assert o is not None
        x, y, yaw = (float(v) for v in obs["odometry"])
        if bumped:
            self._bumped(o, x, y, yaw)
        if o.back_off:
            o.back_off -= 1
            return self._command(v=_level(-0.5 if o.last_v >= 0 else 0.5), reverse=True)
        f = o.follower
        for _ in range(4 * len(f.plan.angles) + len(f.plan.approach) + 8):
            if self._round_steps >= self.max_round_steps - cfg.step_reserve:
                return self._finish()
            if o.leg is None:
                o.leg, o.at, o.tries, o.replan = f.next_leg((x, y), len(o.clouds) - 1), 0, 0, False
                if o.leg is None:
                    return self._finish()
            if o.replan:
                self._replan(o, x, y)
                continue
            wx, wy = o.leg.path[o.at]
            dist = math.hypot(wx - x, wy - y)
            if dist > cfg.reach:
                return self._toward(wx - x, wy - y, yaw, dist)
            if o.at < len(o.leg.path) - 1:
                o.at += 1
                continue
            if o.leg.capture:
                track = f.track
                e = wrap(math.atan2(track[1] - y, track[0] - x) - yaw)
                if abs(e) > math.radians(cfg.face_tol_deg):
                    return self._command(w=_level(e / (self.omega_max * self.period)))
                if not self._capture(obs):
                    f.skip(o.leg)
                if o.verified is not None:
                    return self._answer_class(o.verified, f"{cfg.verify_votes}+ of {cfg.verify_views} views recognised")
            o.leg, o.legs = None, o.legs + 1
        return self._finish()

    def _bumped(self, o: _Orbit, x: float, y: float, yaw: float) -> None:
        """Something unseen right ahead (or behind): remember it, back off, then find a new path; the third
        bump on one leg gives it up."""
        o.bumps += 1
        o.tries += 1
        o.follower.bumped(x, y, yaw, 1.0 if o.last_v >= 0 else -1.0)
        o.back_off = 2
        if o.leg is not None and o.tries > 2:
            o.follower.skip(o.leg)
            o.leg, o.legs = None, o.legs + 1
        else:
            o.replan = o.leg is not None and o.leg.capture

    def _replan(self, o: _Orbit, x: float, y: float) -> None:
        """A new path from here to the leg's viewpoint past the obstacles known now (none: the leg is dropped)."""
        assert o.leg is not None
        o.replan = False
        path = o.follower.reroute(o.leg.index, (x, y))
        o.leg, o.at = (None, 0) if path is None else (Leg(o.leg.index, path, True), 0)

    def _toward(self, dx: float, dy: float, yaw: float, dist: float) -> np.ndarray:
        """The discrete command toward a point ``dist`` away: turn first when it lies far off the heading."""
        e = wrap(math.atan2(dy, dx) - yaw)
        w = _level(e / (self.omega_max * self.period))
        if abs(e) > math.radians(self.config.turn_first_deg):
            return self._command(w=w)
        return self._command(v=_level(dist / (self.v_max * self.period)), w=w)

    def _command(self, v: int = STILL, w: int = STILL, reverse: bool = False) -> np.ndarray:
        o = self._orbit
        if o is not None and not reverse:
            o.last_v = float(MOTION_LEVELS[v])
        return self._action(v, w)

    def _capture(self, obs: dict[str, np.ndarray]) -> bool:
        """Segment the object from here and keep its cloud (the candidate nearest the tracked position,
        within the gate); the other candidates become obstacles. False when the view missed it."""
        o = self._orbit
        assert o is not None
        frame = self._frame(obs)
        t0 = time.perf_counter()
        # no box exclusion here: from the far side the person stands behind the object, and a human
        # box would hide it; the person's own segments lie far from the tracked position anyway
        objs = objects_stage.run(frame, self.pipeline.config.objects)
        self._time("view", t0)
        if not objs.found or not objs.candidates:
            return False
        T = frame.T_world_camera
        assert T is not None  # an observation's frame carries the camera pose
        clouds = [to_world(c.points, T) for c in objs.candidates]
        best, best_d = nearest_candidate(clouds, o.follower.track)
        if best is not None and best_d > o.gate:
            best = None
        o.follower.saw(clouds, best)
        if best is None:
            return False
        cloud = object_cloud(objs.candidates, best, T)
        o.clouds.append(cloud.astype(np.float32))
        o.follower.chose(cloud[:, :2].mean(axis=0))
        if self.memory.n_classes and len(o.clouds) == self.config.verify_views:
            o.verified = self._verify()
        return True


class PointingDirectionBaseline:
    """Answers PointingDirection-v0 with the pipeline's ray (detector boxes); moves never."""

    def __init__(self, intrinsics: Intrinsics, detector: Any = None, pipeline: Pipeline | None = None) -> None:
        if detector is None:
            from pointcog.detect import Detector

            detector = Detector.load(threads=1)
        self.intrinsics, self.detector, self.pipeline = intrinsics, detector, pipeline or Pipeline()
        self._tries = 0

    @classmethod
    def for_env(cls, env: Any, **kw: Any) -> PointingDirectionBaseline:
        return cls(env.unwrapped.intrinsics, **kw)

    def reset(self) -> None:
        self._tries = 0

    def act(self, obs: dict[str, np.ndarray], info: dict[str, Any]) -> np.ndarray:
        from pointcog import direction as direction_stage
        from pointcog import segment as segment_stage

        frame = replace(frame_from_observation(obs, self.intrinsics), T_world_camera=None)
        det = self.detector.run(frame.rgb, depth=frame.depth)
        hand, human = det.hand_and_person()
        self._tries += 1
        if hand is not None:
            cfg = self.pipeline.config
            seg = segment_stage.run(frame, hand, cfg.segment)
            if seg.found:
                centre = direction_stage.human_center(frame, human) if human is not None else None
                ray = direction_stage.run(seg, centre, cfg.direction)
                if ray.found and ray.ray is not None:
                    return np.r_[0.0, 0.0, ray.ray.direction].astype(np.float32)
        if self._tries < 3:
            return np.zeros(5, dtype=np.float32)  # look again
        return np.array([0.0, 0.0, 0.0, 0.0, 1.0], dtype=np.float32)  # a guess: straight ahead


@dataclass
class EpisodeResult:
    seed: int
    reward: float
    steps: int
    decisions: list[dict[str, Any]]
    seconds: float
    log: list[dict[str, Any]] = field(default_factory=list)

    @property
    def success(self) -> bool:
        """Every round answered right (PointAndLearn) / the answer within 30 degrees (PointingDirection)."""
        return bool(self.decisions) and all(d["correct"] for d in self.decisions)


def run_baseline(env: Any, seeds: list[int], policy: Any = None, progress: bool = False) -> list[EpisodeResult]:
    """Run the baseline policy for the env's id on one episode per seed; ``progress``: a bar over the episodes
    with the successes so far on stderr (:func:`pointcog.console.progress_bar`, only on a terminal)."""
    from pointcog.console import progress_bar
    from sim.envs.point_and_learn import PointAndLearnEnv

    u = env.unwrapped
    if policy is None:
        policy = (PointAndLearnBaseline if isinstance(u, PointAndLearnEnv) else PointingDirectionBaseline).for_env(env)
    out: list[EpisodeResult] = []
    with progress_bar(seeds, desc="episodes", unit="episode", enabled=progress) as bar:
        for seed in bar:
            out.append(run_episode(env, policy, int(seed)))
            bar.set_postfix_str(f"success {sum(r.success for r in out)}/{len(out)}", refresh=False)
            logger.debug("episode seed %d: reward %.2f, %d steps, %.1f s", seed, out[-1].reward, out[-1].steps, out[-1].seconds)
    return out


def run_episode(env: Any, policy: Any, seed: int) -> EpisodeResult:
    """One episode of ``policy`` on ``env`` from ``env.reset(seed=seed)``."""
    t0 = time.perf_counter()
    obs, info = env.reset(seed=seed)
    policy.reset()
    total, steps, decisions = 0.0, 0, []
    while True:
        obs, r, term, trunc, info = env.step(policy.act(obs, info))
        total += r
        steps += 1
        if "decision" in info:
            decisions.append(info["decision"])
        if "angle_error_deg" in info:
            decisions.append({"angle_error_deg": info["angle_error_deg"], "correct": info["angle_error_deg"] < 30.0, "band": info["band"]})
        if term or trunc:
            break
    return EpisodeResult(seed, total, steps, decisions, time.perf_counter() - t0, list(getattr(policy, "log", [])))
