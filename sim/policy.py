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
2. otherwise: plan an orbit around the object (:func:`sim.learning.plan_orbit`: the
   other objects and the person are obstacles), drive the viewpoints with the env's discrete
   (v, omega) levels, face the object at each, segment it (:func:`pointcog.objects.run`, the
   candidate nearest the tracked position). After 4 views (the first frame's included), when 3
   are recognised as one class, answer that class; else drive on, learn the views as a new
   class and answer "new" (the env's labels count the "new" answers; memory class ids map to them).

:class:`PointingDirectionBaseline` answers ``pointcog/PointingDirection-v0`` with the
pipeline's ray. :func:`run_baseline` runs either on a list of episode seeds.
"""

from __future__ import annotations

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
from pointcog.pipeline import Pipeline
from pointcog.recognition_eval import object_cloud
from pointcog.types import Intrinsics, RGBDFrame
from sim.envs.base import MOTION_LEVELS, STILL, frame_from_observation
from sim.envs.point_and_learn import NEW, NO_ANSWER
from sim.learning import LearningConfig, Obstacle, OrbitPlan, plan_orbit
from sim.scene import ROBOT_RADIUS

UP = np.array([0.0, 0.0, 1.0])


def _wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


def _level(fraction: float) -> int:
    """Index of the motion level nearest ``fraction`` (clipped to [-1, 1])."""
    return int(np.argmin(np.abs(MOTION_LEVELS - float(np.clip(fraction, -1.0, 1.0)))))


def _disc(w: np.ndarray) -> tuple[np.ndarray, float]:
    cx = w[:, :2].mean(axis=0)
    return cx, max(0.1, 1.3 * float(np.percentile(np.linalg.norm(w[:, :2] - cx, axis=1), 95)))


@dataclass(frozen=True)
class BaselineConfig:
    """n_views: viewpoints of the orbit (the thesis uses 18-28; fewer keep episodes short).
    perceive_tries: frames to try when nothing is found before answering "new" anyway; every other
    try the robot turns to the detected person or steps towards them (until ``approach_until`` m).
    reach: waypoint tolerance (m); face_tol_deg: heading tolerance when facing the object;
    turn_first_deg: a waypoint further off the heading than this is turned to before driving.
    gate: largest distance (m) between a view's candidate and the tracked position.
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
    learning: LearningConfig = LearningConfig(n_views=10)
    memory: MemoryConfig = field(default_factory=MemoryConfig.ours)
    descriptor: DescriptorConfig = DescriptorConfig(method="dsa+d2")


@dataclass
class _Orbit:
    plan: OrbitPlan
    waypoints: list[tuple[float, float, bool]]  # (x, y, capture a view here)
    track: np.ndarray  # tracked object position (xy, odometry frame)
    clouds: list[np.ndarray]
    gate: float
    k: int = 0
    back_off: int = 0
    bumps: int = 0
    tries: int = 0
    detours: int = 0
    last_v: float = 0.0
    verified: int | None = None  # a class most early views are recognised as
    known: list[Obstacle] = field(default_factory=list)


class PointAndLearnBaseline:
    """The pointcog pipeline as a policy for PointAndLearn-v0 (module docstring)."""

    def __init__(self, intrinsics: Intrinsics, config: BaselineConfig = BaselineConfig(), detector: Any = None,
                 pipeline: Pipeline | None = None, control_period: float = 0.5, v_max: float = 0.4,
                 omega_max: float = 1.2, max_round_steps: int = 200) -> None:
        self.intrinsics, self.config = intrinsics, config
        pipeline = pipeline or Pipeline()
        if pipeline.detector is None:  # the pipeline's own detector path gives the hand and human boxes
            if detector is None:
                from pointcog.detect import Detector

                detector = Detector.load(threads=1)
            pipeline = Pipeline(pipeline.config, detector)
        self.pipeline = pipeline
        self.period, self.v_max, self.omega_max = control_period, v_max, omega_max
        self.max_round_steps = max_round_steps
        self.reset()

    @classmethod
    def for_env(cls, env: Any, **kw: Any) -> "PointAndLearnBaseline":
        u = env.unwrapped
        return cls(u.intrinsics, control_period=u.control_period, v_max=u.v_max, omega_max=u.omega_max,
                   max_round_steps=u.max_round_steps, **kw)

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
        T = frame.T_world_camera
        whole = object_cloud(per.objects.candidates, per.target.index, T)
        t0 = time.perf_counter()
        d = descriptor_stage.run(whole, cfg.descriptor, up=UP)
        rec = self.memory.recognize(d.vector) if d.found and self.memory.n_classes else None
        self._time("recognize", t0)
        if rec is not None and rec.found and rec.confidence >= cfg.accept_confidence:
            return self._answer_class(int(rec.class_id), f"recognised ({rec.confidence:.2f})")
        # learning mode: plan the orbit
        others = []
        tc, tr = _disc(whole)
        for c in per.objects.candidates:
            if c is cand:
                continue
            w = np.asarray(c.points, np.float64) @ T[:3, :3].T + T[:3, 3]
            cx, r = _disc(w)
            if np.linalg.norm(cx - tc) > tr + r + 0.1:
                others.append(Obstacle(float(cx[0]), float(cx[1]), r, "object"))
        hc = human_center(frame, per.human_box) if per.human_box is not None else None
        if hc is not None:
            h = T[:3, :3] @ hc + T[:3, 3]
            others.append(Obstacle(float(h[0]), float(h[1]), cfg.learning.person_radius, "person"))
        obj_r = max(0.12, 1.15 * float(np.percentile(np.linalg.norm(whole[:, :2] - tc, axis=1), 95)))
        obj_h = float(np.percentile(whole[:, 2], 99))
        pitch = -math.degrees(math.asin(float(np.clip(T[2, 2], -1.0, 1.0))))  # camera z axis below the horizon
        plan = plan_orbit(tc, obs["odometry"][:2], tuple(others), obj_r, obj_h, float(T[2, 3]), pitch,
                          self.intrinsics.fov_deg[1], cfg.learning)
        wps = [(plan.centre[0] + plan.radius * math.cos(a), plan.centre[1] + plan.radius * math.sin(a), False)
               for a in plan.approach]
        wps += [(*plan.waypoint(i), True) for i in range(len(plan.angles))]
        self._orbit = _Orbit(plan, wps, tc.copy(), [whole.astype(np.float32)], max(cfg.gate, 1.5 * obj_r), known=list(others))
        self.log.append({"decision": "learn", "why": (rec.reason if rec is not None else "memory is empty"),
                         "orbit_radius": plan.radius, "arc_deg": plan.arc_deg, "viewpoints": len(plan.angles)})
        return self._drive(obs, False)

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
        votes: dict[int, int] = {}
        for c in o.clouds:
            d = descriptor_stage.run(c, cfg.descriptor, up=UP)
            r = self.memory.recognize(d.vector) if d.found else None
            if r is not None and r.found:
                votes[int(r.class_id)] = votes.get(int(r.class_id), 0) + 1
        if not votes:
            return None
        cid, n = max(votes.items(), key=lambda kv: kv[1])
        return cid if n >= cfg.verify_votes else None

    def _finish(self) -> np.ndarray:
        """Learn the collected views as a new class and say so."""
        o = self._orbit
        assert o is not None
        X = [descriptor_stage.run(c, self.config.descriptor, up=UP) for c in o.clouds]
        X = np.array([d.vector for d in X if d.found])
        if len(X) >= 1:
            cid = self.memory.learn(X if len(X) >= 2 else np.vstack([X, X]))
            self._label_of[int(cid)] = self._labels
        self.log[-1].update(views=len(o.clouds), bumps=o.bumps, waypoints_done=o.k)
        self._orbit = None
        return self._answer_new()

    def _drive(self, obs: dict[str, np.ndarray], bumped: bool) -> np.ndarray:
        cfg, o = self.config, self._orbit
        assert o is not None
        x, y, yaw = (float(v) for v in obs["odometry"])
        if bumped:  # something unseen right ahead (or behind): remember it, back off, try again
            o.bumps += 1
            o.tries += 1
            ahead = 1.0 if o.last_v >= 0 else -1.0
            o.known.append(Obstacle(x + ahead * (ROBOT_RADIUS + 0.15) * math.cos(yaw),
                                    y + ahead * (ROBOT_RADIUS + 0.15) * math.sin(yaw), 0.15, "bump"))
            o.back_off = 2
            if o.tries > 2:
                o.k, o.tries = o.k + 1, 0
        if o.back_off:
            o.back_off -= 1
            return self._command(v=_level(-0.5 if o.last_v >= 0 else 0.5), reverse=True)
        for _ in range(len(o.waypoints)):
            if self._round_steps >= self.max_round_steps - cfg.step_reserve or o.k >= len(o.waypoints):
                return self._finish()
            wx, wy, capture = o.waypoints[o.k]
            if self._blocked(wx, wy, o):
                o.k, o.tries = o.k + 1, 0
                continue
            detour = self._detour(x, y, wx, wy, o)
            if detour is not None and o.detours < 3:
                o.waypoints.insert(o.k, (*detour, False))
                o.detours += 1
                continue
            dist = math.hypot(wx - x, wy - y)
            if dist > cfg.reach:
                e = _wrap(math.atan2(wy - y, wx - x) - yaw)
                w = _level(e / (self.omega_max * self.period))
                if abs(e) > math.radians(cfg.turn_first_deg):
                    return self._command(w=w)
                return self._command(v=_level(dist / (self.v_max * self.period)), w=w)
            if capture:
                e = _wrap(math.atan2(o.track[1] - y, o.track[0] - x) - yaw)
                if abs(e) > math.radians(cfg.face_tol_deg):
                    return self._command(w=_level(e / (self.omega_max * self.period)))
                self._capture(obs)
                if o.verified is not None:
                    return self._answer_class(o.verified, f"{self.config.verify_votes}+ of {self.config.verify_views} views recognised")
            o.k, o.tries, o.detours = o.k + 1, 0, 0
        return self._finish()

    def _command(self, v: int = STILL, w: int = STILL, reverse: bool = False) -> np.ndarray:
        o = self._orbit
        if o is not None and not reverse:
            o.last_v = float(MOTION_LEVELS[v])
        return self._action(v, w)

    @staticmethod
    def _clearance(ob: Obstacle) -> float:
        return ROBOT_RADIUS + ob.radius + 0.08

    def _blocked(self, wx: float, wy: float, o: "_Orbit") -> bool:
        return any(math.hypot(wx - ob.x, wy - ob.y) < self._clearance(ob) for ob in o.known)

    def _detour(self, x: float, y: float, wx: float, wy: float, o: "_Orbit") -> tuple[float, float] | None:
        """A point beside the first obstacle that the straight path to (wx, wy) would touch, or None."""
        a, b = np.array([x, y]), np.array([wx, wy])
        ab = b - a
        L2 = float(ab @ ab)
        if L2 < 1e-9:
            return None
        hits = []
        for ob in o.known + [Obstacle(float(o.track[0]), float(o.track[1]), o.plan.object_radius, "target")]:
            c = np.array([ob.x, ob.y])
            t = float(np.clip((c - a) @ ab / L2, 0.0, 1.0))
            q = a + t * ab
            if np.linalg.norm(c - q) < self._clearance(ob) - 0.02 and np.linalg.norm(c - a) > self._clearance(ob) - 0.02:
                hits.append((t, ob, q, c))
        if not hits:
            return None
        t, ob, q, c = min(hits, key=lambda h: h[0])
        n = q - c
        if np.linalg.norm(n) < 1e-6:
            n = np.array([-ab[1], ab[0]])
        n = n / np.linalg.norm(n)
        p = c + n * (self._clearance(ob) + 0.15)
        return float(p[0]), float(p[1])

    def _capture(self, obs: dict[str, np.ndarray]) -> None:
        """Segment the object from here and keep its cloud (the candidate nearest the tracked position)."""
        o = self._orbit
        assert o is not None
        frame = self._frame(obs)
        t0 = time.perf_counter()
        # no box exclusion here: from the far side the person stands behind the object, and a human
        # box would hide it; the person's own segments lie far from the tracked position anyway
        objs = objects_stage.run(frame, self.pipeline.config.objects)
        self._time("view", t0)
        if not objs.found or not objs.candidates:
            return
        T = frame.T_world_camera
        best, best_d = None, math.inf
        for k, c in enumerate(objs.candidates):
            w = np.asarray(c.points, np.float64) @ T[:3, :3].T + T[:3, 3]
            dd = float(np.linalg.norm(w[:, :2].mean(axis=0) - o.track))
            if dd < best_d:
                best, best_d = k, dd
        for k, c in enumerate(objs.candidates):  # obstacles seen from here (new ones only)
            if k == best and best_d <= o.gate:
                continue
            cx, r = _disc(np.asarray(c.points, np.float64) @ T[:3, :3].T + T[:3, 3])
            if np.linalg.norm(cx - o.track) > o.plan.object_radius + r + 0.1 and \
                    all(math.hypot(cx[0] - ob.x, cx[1] - ob.y) > max(0.3, ob.radius) for ob in o.known):
                o.known.append(Obstacle(float(cx[0]), float(cx[1]), r, "object"))
        if best is None or best_d > o.gate:
            return
        cloud = object_cloud(objs.candidates, best, T)
        o.clouds.append(cloud.astype(np.float32))
        if self.memory.n_classes and len(o.clouds) == self.config.verify_views:
            o.verified = self._verify()
        o.track = 0.7 * o.track + 0.3 * cloud[:, :2].mean(axis=0)


class PointingDirectionBaseline:
    """Answers PointingDirection-v0 with the pipeline's ray (detector boxes); moves never."""

    def __init__(self, intrinsics: Intrinsics, detector: Any = None, pipeline: Pipeline | None = None) -> None:
        if detector is None:
            from pointcog.detect import Detector

            detector = Detector.load(threads=1)
        self.intrinsics, self.detector, self.pipeline = intrinsics, detector, pipeline or Pipeline()
        self._tries = 0

    @classmethod
    def for_env(cls, env: Any, **kw: Any) -> "PointingDirectionBaseline":
        return cls(env.unwrapped.intrinsics, **kw)

    def reset(self) -> None:
        self._tries = 0

    def act(self, obs: dict[str, np.ndarray], info: dict[str, Any]) -> np.ndarray:
        from pointcog import direction as direction_stage
        from pointcog import segment as segment_stage

        frame = replace(frame_from_observation(obs, self.intrinsics), T_world_camera=None)
        det = self.detector.run(frame.rgb)
        hand, human = det.best("hand"), det.best("human")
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
    """Run the baseline policy for the env's id on one episode per seed."""
    from sim.envs.point_and_learn import PointAndLearnEnv

    u = env.unwrapped
    if policy is None:
        policy = (PointAndLearnBaseline if isinstance(u, PointAndLearnEnv) else PointingDirectionBaseline).for_env(env)
    out = []
    for i, seed in enumerate(seeds):
        t0 = time.perf_counter()
        obs, info = env.reset(seed=int(seed))
        policy.reset()
        total, steps, decisions = 0.0, 0, []
        while True:
            obs, r, term, trunc, info = env.step(policy.act(obs, info))
            total += r
            steps += 1
            if "decision" in info:
                decisions.append(info["decision"])
            if "angle_error_deg" in info:
                decisions.append({"angle_error_deg": info["angle_error_deg"], "correct": info["angle_error_deg"] < 30.0,
                                  "band": info["band"]})
            if term or trunc:
                break
        res = EpisodeResult(int(seed), total, steps, decisions, time.perf_counter() - t0, list(getattr(policy, "log", [])))
        out.append(res)
        if progress:
            import sys

            ok = sum(r.success for r in out)
            print(f"\r  episode {i + 1}/{len(seeds)}  success {ok}/{len(out)}  ({res.seconds:.1f} s, {steps} steps)",
                  end="", file=sys.stderr, flush=True)
    if progress:
        import sys

        print(file=sys.stderr)
    return out
