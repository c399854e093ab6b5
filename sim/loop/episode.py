"""Headless scenario runs of the closed loop (DESIGN.md "Closed loop"): ``pointcog run``.

A *session* is a list of episodes that share one objects' memory
(:class:`pointcog.memory.ObjectsMemory` with ``MemoryConfig.ours()``), so an object learned
in one episode can be recognised in a later one. Every episode:

1. builds the scene's :class:`sim.world.simulation.Simulation` afresh (the robot at the scene's
   pose) and renders the first frame (frame index ``frame_stride * (k - 1)`` for episode k,
   so a repeated scene gets fresh sensor noise);
2. perceives it (:class:`pointcog.pipeline.Pipeline`; hand and human boxes from the shipped
   detector, or ``boxes="truth"``), classifies the gesture (:mod:`pointcog.gesture`);
3. not pointing: the answer is ``not-pointing``; no target: ``no-target``;
4. else the selected target's cloud gives a descriptor and the memory is asked:
   recognised: the answer is ``recognised`` with the class name; not recognised: ``new``,
   and the robot collects views by orbit (:func:`sim.loop.learning.learn_by_orbit`) and learns
   them as a class under the name the person gives; a name the memory already holds (a
   wrong "new") adds the views to that class instead (``learning.merged``).

The ground truth is used for two things only: the name the person "says" when the robot
learns (the target's class name, like a teacher naming the object) and the checks of each
decision (pointing, target, new, class), which never feed back into the loop.

Episodes of :func:`episodes_from`: a folder gives its ``*.yaml`` scene files in sorted order;
one scene file is repeated ``--episodes N`` times (default 1), so the second run of the demo
scene recognises what the first learned. With ``n`` for a folder, episode k uses scene
``(k - 1) mod len(files)``. ``seed`` replaces every scene's seed.

Records (:class:`Episode`) are JSON-able dicts; timings are kept apart (``timings_ms``), so the
same scenes and seed give byte-identical records once those are dropped.
"""

from __future__ import annotations

import logging
import math
import re
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from pointcog import descriptor as descriptor_stage
from pointcog.descriptor import DescriptorConfig
from pointcog.memory import MemoryConfig, ObjectsMemory, Recognition
from pointcog.objects import FLOOR_METHODS
from pointcog.pipeline import Perception, Pipeline
from pointcog.records import jsonable, perception_record, ray_record
from sim.errors import SimError
from sim.loop.learning import (
    BOXES,
    UP,
    LearningConfig,
    LearningRecord,
    candidate_purity,
    default_pipeline,
    learn_by_orbit,
    perceive,
    ray_disowns,
    target_cloud,
)
from sim.scene.spec import Scene, SceneError, load_scene
from sim.world.simulation import SimFrame, Simulation

ANSWERS = ("recognised", "new", "no-target", "not-pointing")
PATH_STRIDE = 4  # keep every 4th control step of the orbit path in the records

logger = logging.getLogger(__name__)


class RunError(SimError, ValueError):
    """A scene path or a run option that cannot be used; the message names the file or option."""


@dataclass(frozen=True)
class RunConfig:
    """How a session runs. boxes: "detector" (the shipped models) or "truth" (ground-truth boxes);
    seed: replaces every scene's seed (None keeps them); n_views: N_s views of an orbit;
    frame_stride: frame-index offset between episodes (sensor-noise streams); descriptor: method."""

    boxes: str = "detector"
    seed: int | None = None
    n_views: int = 20
    frame_stride: int = 1000
    descriptor: str = "dsa+d2"
    gesture: bool = True  # classify the gesture; False trusts that the person points
    # floor plane of the objects stage: "odometry" (the robot's pose, checked against the data) is
    # reproducible; Open3D's multi-threaded RANSAC ("ransac") is not bit-for-bit from run to run
    floor: str = "odometry"

    def __post_init__(self) -> None:
        if self.boxes not in BOXES:
            raise RunError(f"--boxes must be one of {', '.join(BOXES)}, got {self.boxes!r}")
        if self.floor not in FLOOR_METHODS:
            raise RunError(f"floor must be one of {', '.join(FLOOR_METHODS)}, got {self.floor!r}")
        if not 2 <= self.n_views <= 200:
            raise RunError(f"n_views must be in [2, 200], got {self.n_views}")

    def to_dict(self) -> dict[str, Any]:
        return {
            "boxes": self.boxes,
            "seed": self.seed,
            "n_views": self.n_views,
            "frame_stride": self.frame_stride,
            "descriptor": self.descriptor,
            "gesture": self.gesture,
            "floor": self.floor,
            "memory": "ours",
        }


@dataclass(frozen=True)
class EpisodeSpec:
    index: int  # from 1
    scene: Scene
    path: str  # the scene file as given


@dataclass(frozen=True)
class Episode:
    """One episode's JSON record (no timings), its timings, the first frame's overlay and the orbit views' crops (RGB)."""

    index: int
    record: dict[str, Any]
    timings_ms: dict[str, float]
    overlay: np.ndarray | None = field(default=None, compare=False, repr=False)
    views: tuple[np.ndarray, ...] = field(default=(), compare=False, repr=False)  # the orbit's views (small RGB crops)

    def to_json(self) -> dict[str, Any]:
        return {**self.record, "timings_ms": {k: round(v, 3) for k, v in self.timings_ms.items()}}


# --------------------------------------------------------------------------- episodes from paths
def episodes_from(path: str | Path, episodes: int | None = None, seed: int | None = None) -> list[EpisodeSpec]:
    """The session's episodes (module docstring); every scene is validated before anything runs."""
    p = Path(path)
    if episodes is not None and episodes < 1:
        raise RunError(f"--episodes must be at least 1, got {episodes}")
    if p.is_dir():
        files = sorted(f for f in p.iterdir() if f.suffix in (".yaml", ".yml") and f.is_file())
        if not files:
            raise RunError(f"{p}: no scene files (*.yaml) in this folder")
    elif p.is_file():
        files = [p]
    else:
        raise RunError(f"{p}: no such scene file or folder")
    scenes = []
    for f in files:
        try:
            scenes.append(load_scene(f))
        except SceneError as exc:
            raise RunError(f"malformed scene {f}:\n" + "\n".join(f"  {q}" for q in exc.problems)) from exc
    if seed is not None:
        scenes = [replace(s, seed=int(seed)) for s in scenes]
    n = episodes if episodes is not None else len(files)
    return [EpisodeSpec(k + 1, scenes[k % len(scenes)], str(files[k % len(files)])) for k in range(n)]


# --------------------------------------------------------------------------- JSON helpers
_r = jsonable  # the records' rounding (pointcog.records), shared with `pointcog perceive`
_ray = ray_record


def angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    c = float(np.dot(a, b) / max(np.linalg.norm(a) * np.linalg.norm(b), 1e-12))
    return math.degrees(math.acos(max(-1.0, min(1.0, c))))


def _recognition(r: Recognition | None) -> dict[str, Any] | None:
    if r is None:
        return None
    return {
        "found": r.found,
        "reason": r.reason,
        "class_id": r.class_id,
        "name": r.name,
        "confidence": _r(r.confidence),
        "path": list(r.path),
    }


def _stages(per: Perception, sf: SimFrame) -> dict[str, Any]:
    """Every perception stage's result, without timings (the record ``pointcog perceive --bag`` writes too)."""
    return perception_record(per, sf.frame.T_world_camera)


def _truth(sf: SimFrame, scene: Scene) -> dict[str, Any]:
    t = sf.truth
    target = next((o for o in t.objects if o.id == t.target_id), None)
    objs = []
    for o in t.objects:
        lo, hi = np.asarray(o.box_min_world), np.asarray(o.box_max_world)
        c = (lo + hi) / 2
        objs.append(
            {
                "id": o.id,
                "class": o.class_name,
                "centre": _r(c, 3),
                "radius": _r(float(max(hi[:2] - lo[:2]) / 2), 3),
                "height": _r(float(hi[2]), 3),
                "visible_pixels": o.visible_pixels,
                "box_2d": _r(o.box_2d, 1),
            }
        )
    return {
        "gesture": t.gesture,
        "is_pointing": t.is_pointing,
        "target_id": t.target_id,
        "target_class": None if target is None else target.class_name,
        "ray_camera": _ray(t.ray_camera),
        "ray_world": _ray(t.ray_world),
        "hand_box": _r(t.hand_box, 1),
        "human_box": _r(t.human_box, 1),
        "hand_distance": _r(t.hand_distance, 3),
        "band": t.band,
        "objects": objs,
        "person": _r([scene.human.x, scene.human.y], 3),
        "robot_start": _r([scene.robot.x, scene.robot.y, math.radians(scene.robot.yaw_deg)], 4),
        "room": _r(scene.room.size, 3),
    }


def _learning(rec: LearningRecord) -> dict[str, Any]:
    plan = None
    if rec.plan is not None:
        p = rec.plan
        plan = {
            "centre": _r(p.centre, 3),
            "radius": _r(p.radius, 3),
            "arc_deg": _r(p.arc_deg, 1),
            "n_viewpoints": len(p.angles),
            "viewpoints": [_r(p.waypoint(i), 3) for i in range(len(p.angles))],
            "object_radius": _r(p.object_radius, 3),
            "object_height": _r(p.object_height, 3),
            "obstacles": [{"x": _r(o.x, 3), "y": _r(o.y, 3), "radius": _r(o.radius, 3), "kind": o.kind} for o in p.obstacles],
        }
    pur = [v.purity for v in rec.views]
    views = {
        "n": len(rec.views),
        "coverage_deg": _r(rec.coverage_deg, 1),
        "angles_deg": _r(rec.angles_deg, 1),
        "odometry": [_r(v.odometry, 3) for v in rec.views],
        "n_points": [v.n_points for v in rec.views],
        "purity_mean": _r(float(np.mean(pur)) if pur else None, 3),
        "purity_min": _r(min(pur) if pur else None, 3),
    }
    return {
        "plan": plan,
        "views": views,
        "skipped": list(rec.skipped),
        "blocked": list(rec.blocked),
        "bumps": rec.bumps,
        "bump_poses": [_r(q, 3) for q in rec.bump_poses],
        "drive_s": _r(rec.drive_s, 2),
        "class_id": rec.class_id,
        "learned": rec.learned,
        "success": rec.success,
        "reason": rec.reason,
        "ray_conflicts": list(rec.ray_conflicts),
        "retargeted": rec.retargeted,
        "first_orbit_conflicts": list(rec.first_orbit_conflicts),
        "path_truth": [_r(q, 3) for q in rec.path[::PATH_STRIDE]],
        "path_odometry": [_r(q, 3) for q in rec.odometry_path[::PATH_STRIDE]],
    }


# --------------------------------------------------------------------------- the session
class Observers:
    """Hands a run's events to its observers (the Rerun recording, a ROS 2 bag, the live view); each observer
    implements the events it wants, all optional: ``begin(index, spec, sim)`` (the episode's simulation is
    built), ``perceived(index, sf, per)`` (the first frame and its perception), ``command(index, v, omega, dt,
    ok)`` (every control step the robot drives), ``view(index, sf)`` (every orbit view), ``robot_path(index,
    truth, odometry)``, ``episode(index, sf, per, record)`` (the episode's record) and ``close()``."""

    def __init__(self, observers: list[Any]) -> None:
        self.observers = [o for o in observers if o is not None]

    def __getattr__(self, event: str) -> Callable[..., None]:
        if event.startswith("_"):
            raise AttributeError(event)
        calls = [getattr(o, event) for o in self.__dict__.get("observers", []) if hasattr(o, event)]

        def fan_out(*args: Any) -> None:
            for call in calls:
                call(*args)

        return fan_out


def _observe_steps(sim: Simulation, on_step: Callable[[float, float, float, bool], None]) -> None:
    """Report every ``sim.step`` (the robot's control steps) to ``on_step(v, omega, dt, ok)``."""
    step = sim.step

    def observed(v: float, omega: float, dt: float = 1.0 / 30.0) -> bool:
        ok = step(v, omega, dt)
        on_step(v, omega, dt, ok)
        return ok

    sim.step = observed  # type: ignore[method-assign]


class Session:
    """Runs episodes one after the other with one memory (see the module docstring)."""

    def __init__(
        self, config: RunConfig = RunConfig(), memory: ObjectsMemory | None = None, recorder: Any = None, overlays: bool = True
    ) -> None:
        self.config = config
        self.memory = memory if memory is not None else ObjectsMemory(MemoryConfig.ours())
        self.recorder = recorder if recorder is None or isinstance(recorder, Observers) else Observers([recorder])
        self.overlays = overlays
        self._gesture = None
        if config.gesture:
            from pointcog.gesture import GestureClassifier

            self._gesture = GestureClassifier.load(threads=1)
        base = default_pipeline(config.boxes)
        objects = replace(base.config.objects, floor_method=config.floor)
        # with the detector's boxes, the gesture classifier also picks the pointing hand among the found ones
        gesture = self._gesture if base.detector is not None else None
        self.pipeline = Pipeline(replace(base.config, objects=objects), detector=base.detector, gesture=gesture)
        self.descriptor_config = DescriptorConfig(method=config.descriptor)
        self.learning_config = LearningConfig(n_views=config.n_views, objects=objects)

    def _learn(self, lr: LearningRecord, label: str | None) -> bool:
        """Put the orbit's views in memory: a new class, or (when the person names a class the memory
        already holds, after a wrong "new") more views of that class; True for the latter."""
        if lr.descriptors is None or len(lr.descriptors) < 2:
            return False
        known = next((c.id for c in self.memory.classes if label is not None and c.name == label), None)
        if known is None:
            lr.class_id = self.memory.learn(lr.descriptors, name=label)
        else:
            self.memory.add_views(known, lr.descriptors)
            lr.class_id = known
        lr.learned = True
        return known is not None

    def run(self, spec: EpisodeSpec) -> Episode:
        """One episode: see, tell whether the person points, then recognise the pointed object or learn it."""
        t_start = time.perf_counter()
        first = self.config.frame_stride * (spec.index - 1)
        known_before = [c.name for c in self.memory.classes]
        timings: dict[str, float] = {}
        with Simulation(spec.scene) as sim:
            timings["build"] = (time.perf_counter() - t_start) * 1e3
            self._begin(spec, sim)
            sf, per, record = self._observe(spec, sim, first, timings)
            truth = _truth(sf, spec.scene)
            pointing = self._is_pointing(sf, per, record, timings)
            cand = per.target_object
            purity = 0.0 if cand is None else candidate_purity(sf, cand, sf.truth.target_id)[0]
            views: tuple[np.ndarray, ...]
            answer, name, learning, views = "no-target", None, None, ()
            if not pointing:
                answer = "not-pointing"
            elif cand is not None:
                rec = self._recognise(sf, per, record, timings)
                if rec.found:
                    answer, name = "recognised", rec.name
                else:
                    answer = "new"
                    learning, views = self._learn_new(spec, sim, sf, per, first, truth["target_class"], record, timings)
                    if ray_disowns(learning["ray_conflicts"], self.learning_config):  # the ray points at another object
                        answer = "no-target"
            target_index = None if cand is None or not pointing or per.target is None else per.target.index
            record["decision"] = {
                "pointing": pointing,
                "target_index": target_index,
                "answer": answer,
                "class": name,
                "learned_as": None if learning is None or not learning["learned"] else learning["label"],
            }
            record["truth"] = truth
            record["checks"] = _checks(record, truth, known_before, purity, per)
            record["memory"] = {"classes_before": known_before, "classes_after": [c.name for c in self.memory.classes]}
            overlay = self._finish(spec, sf, per, record)
        timings["episode"] = (time.perf_counter() - t_start) * 1e3
        return Episode(spec.index, record, timings, overlay, views)

    def _begin(self, spec: EpisodeSpec, sim: Simulation) -> None:
        """Tell the observers an episode starts, and have them see every drive command."""
        recorder = self.recorder
        if recorder is not None:
            recorder.begin(spec.index, spec, sim)
            _observe_steps(sim, lambda v, w, dt, ok: recorder.command(spec.index, v, w, dt, ok))

    def _observe(
        self, spec: EpisodeSpec, sim: Simulation, first: int, timings: dict[str, float]
    ) -> tuple[SimFrame, Perception, dict[str, Any]]:
        """The first frame and what the pipeline makes of it; the episode's record begun."""
        t = time.perf_counter()
        sf = sim.render(first)
        timings["render"] = (time.perf_counter() - t) * 1e3
        per = perceive(self.pipeline, sf, self.config.boxes)
        if self.recorder is not None:
            self.recorder.perceived(spec.index, sf, per)
        timings.update({k: float(v) for k, v in per.timings_ms.items()})
        record: dict[str, Any] = {
            "episode": spec.index,
            "scene": {"file": spec.path, "name": spec.scene.name, "seed": spec.scene.seed},
            "seed": spec.scene.seed,
            "first_frame": first,
            "config": self.config.to_dict(),
            "stages": _stages(per, sf),
        }
        return sf, per, record

    def _is_pointing(self, sf: SimFrame, per: Perception, record: dict[str, Any], timings: dict[str, float]) -> bool:
        """The gesture classifier's verdict on the hand (without the classifier: every found hand points)."""
        if self._gesture is None:
            return True
        g = self._gesture.run(sf.frame, per.hand_box)
        timings["gesture"] = g.ms
        record["stages"]["gesture"] = {"found": g.found, "reason": g.reason, "p_pointing": _r(g.p_pointing), "is_pointing": g.is_pointing}
        return g.is_pointing if g.found else per.hand_box is not None

    def _recognise(self, sf: SimFrame, per: Perception, record: dict[str, Any], timings: dict[str, float]) -> Recognition:
        """The pointed object's descriptor, looked up in the memory."""
        pts, _ = target_cloud(sf, per)
        assert pts is not None  # called with a target object
        d = descriptor_stage.run(pts, self.descriptor_config, up=UP)
        timings["descriptor"] = d.ms
        record["stages"]["descriptor"] = {"found": d.found, "reason": d.reason, "method": d.method, "n_points": int(len(pts))}
        if d.vector is None:
            rec = Recognition(found=False, reason=f"no descriptor: {d.reason}")
        elif self.memory.n_classes:
            rec = self.memory.recognize(d.vector)
            timings["recognize"] = rec.ms
        else:
            rec = Recognition(found=False, reason="memory is empty")
        record["stages"]["recognition"] = _recognition(rec)
        return rec

    def _learn_new(
        self,
        spec: EpisodeSpec,
        sim: Simulation,
        sf: SimFrame,
        per: Perception,
        first: int,
        label: str | None,
        record: dict[str, Any],
        timings: dict[str, float],
    ) -> tuple[dict[str, Any], tuple[np.ndarray, ...]]:
        """A new object: orbit it and learn its views under the name the person gives when asked (the true class);
        its learning record and the views' crops for the report."""
        crops: dict[int, np.ndarray] = {}

        def on_view(v: SimFrame) -> None:
            if self.overlays:
                from sim.loop.report import view_crop

                crops[v.truth.frame_index] = view_crop(v)
            if self.recorder is not None:
                self.recorder.view(spec.index, v)

        t = time.perf_counter()
        lr = learn_by_orbit(
            sim,
            None,
            name=label,
            pipeline=self.pipeline,
            descriptor_config=self.descriptor_config,
            config=self.learning_config,
            first_frame=first,
            boxes=self.config.boxes,
            start=(sf, per),
            on_view=on_view,
        )
        timings.update({f"learn_{k}": float(v) for k, v in lr.ms.items()})
        t_mem = time.perf_counter()
        merged = self._learn(lr, label)
        timings["learn_memory"] = (time.perf_counter() - t_mem) * 1e3
        timings["learn_total"] = (time.perf_counter() - t) * 1e3
        learning = _learning(lr)
        learning["label"], learning["merged"] = label, merged
        record["stages"]["learning"] = learning
        if self.recorder is not None:
            self.recorder.robot_path(spec.index, lr.path, lr.odometry_path)
        return learning, tuple(crops[v.frame_index] for v in lr.views if v.frame_index in crops)

    def _finish(self, spec: EpisodeSpec, sf: SimFrame, per: Perception, record: dict[str, Any]) -> np.ndarray | None:
        """The episode's overlay picture (when asked for) and the observers' last word."""
        overlay = None
        if self.overlays:
            from sim.loop.report import draw_overlay

            overlay = draw_overlay(sf, per, record)
        if self.recorder is not None:
            self.recorder.episode(spec.index, sf, per, record)
        return overlay


def _checks(
    record: dict[str, Any], truth: dict[str, Any], known_before: list[str | None], purity: float, per: Perception
) -> dict[str, Any]:
    """Whether each decision was right (None where the decision was not made)."""
    dec = record["decision"]
    answer = dec["answer"]
    c: dict[str, Any] = {"pointing_correct": dec["pointing"] == truth["is_pointing"]}
    est, tr = per.ray, truth["ray_camera"]
    c["ray_error_deg"] = _r(angle_deg(est.direction, np.asarray(tr["direction"])), 2) if est is not None and tr else None
    c["target_purity"] = _r(purity, 3)
    asked = answer in ("recognised", "new")
    c["target_correct"] = (bool(truth["target_id"]) and purity >= 0.5) if asked else None
    known = truth["target_class"] is not None and truth["target_class"] in known_before
    c["target_known"] = known
    c["new_correct"] = (answer == "new") == (not known) if asked else None
    c["class_correct"] = (dec["class"] == truth["target_class"]) if answer == "recognised" else None
    lr = record["stages"].get("learning")
    # a class learned from another object than the one pointed at poisons the memory: a wrong learn (after a
    # retarget the first frame's pick was the other object, so the orbit's views tell what was learned)
    retargeted = lr is not None and bool(lr.get("retargeted"))
    if lr is None:
        c["learned"] = None
    elif retargeted:
        c["learned"] = bool(lr["success"]) and (lr["views"].get("purity_mean") or 0.0) >= 0.5
    else:
        c["learned"] = bool(lr["success"]) and c["target_correct"] is True
    target = next((o for o in truth["objects"] if o["id"] == truth["target_id"]), None)
    c["target_visible"] = target is not None and target["visible_pixels"] > 0
    if not truth["is_pointing"]:
        ok = answer == "not-pointing"
    elif retargeted and answer == "new":  # found by driving round the object in front: right when it learned the target
        ok = bool(c["pointing_correct"] and c["new_correct"] and c["learned"] is True)
    elif not c["target_visible"]:  # pointed at something out of view: nothing to select
        ok = answer == "no-target"
    else:
        ok = bool(c["pointing_correct"] and c["target_correct"] and c["new_correct"])
        ok = ok and (c["class_correct"] is not False) and (c["learned"] is not False)
    c["episode_correct"] = ok
    return c


# --------------------------------------------------------------------------- summary
DECISIONS = (
    ("pointing", "pointing_correct"),
    ("target", "target_correct"),
    ("new", "new_correct"),
    ("class", "class_correct"),
    ("learned", "learned"),
    ("episode", "episode_correct"),
)


def summarise(episodes: list[Episode], config: RunConfig, memory: ObjectsMemory, source: str) -> dict[str, Any]:
    """summary.json: decision counts, answers, memory; medians of the stage timings under "timings"."""
    dec = {}
    for name, key in DECISIONS:
        vals = [e.record["checks"][key] for e in episodes if e.record["checks"][key] is not None]
        dec[name] = {"right": sum(bool(v) for v in vals), "wrong": sum(not v for v in vals)}
    stages: dict[str, list[float]] = {}
    for e in episodes:
        for k, v in e.timings_ms.items():
            stages.setdefault(k, []).append(v)
    rows = [
        {
            "episode": e.index,
            "scene": e.record["scene"]["file"],
            "answer": e.record["decision"]["answer"],
            "class": e.record["decision"]["class"],
            "learned_as": e.record["decision"]["learned_as"],
            "truth_class": e.record["truth"]["target_class"],
            "correct": e.record["checks"]["episode_correct"],
        }
        for e in episodes
    ]
    return {
        "source": source,
        "config": config.to_dict(),
        "episodes": len(episodes),
        "decisions": dec,
        "answers": rows,
        "memory": {"classes": [{"id": c.id, "name": c.name, "n_views": c.n_views} for c in memory.classes]},
        "timings": {
            "median_ms": {k: round(float(np.median(v)), 3) for k, v in sorted(stages.items())},
            "total_s": round(sum(e.timings_ms.get("episode", 0.0) for e in episodes) / 1e3, 3),
        },
    }


#: What a run writes in its --out (besides memory.json/.npz, rewritten at its end): an earlier run's are removed first.
_EPISODE_FILE = re.compile(r"^\d{3,}(\.json|_overlay\.png)$")
RUN_FILES = ("summary.json", "report.html")


def clear_run_outputs(out: Path) -> list[str]:
    """Remove an earlier run's outputs from ``out`` (its episode records and overlays, summary and report),
    so none of them stands beside this run's; other files are left alone. Returns what was removed."""
    removed = []
    folder = out / "episodes"
    for f in sorted(folder.iterdir()) if folder.is_dir() else ():
        if _EPISODE_FILE.match(f.name) and (f.is_file() or f.is_symlink()):
            f.unlink()
            removed.append(f"episodes/{f.name}")
    for name in RUN_FILES:
        if (out / name).is_file() or (out / name).is_symlink():
            (out / name).unlink()
            removed.append(name)
    return removed


def run_session(
    path: str | Path,
    out: str | Path,
    config: RunConfig = RunConfig(),
    episodes: int | None = None,
    record: str | Path | None = None,
    log: Callable[[str], None] | None = None,
    memory: str | Path | None = None,
    observers: list[Any] | None = None,
    progress: bool = True,
) -> dict[str, Any]:
    """``pointcog run``: every episode, then ``out/episodes/NNN.json``, ``summary.json``, ``report.html``.

    ``memory``: start from a memory a run saved (``<out>/memory.json`` with its ``.npz``) instead of an
    empty one: the robot then recognises what it learned in that run. An earlier run's episode files,
    summary and report in ``out`` are removed first (:func:`clear_run_outputs`). On Ctrl-C
    (KeyboardInterrupt) the summary of the episodes done so far is written with ``"partial": true``,
    with the memory learned so far, and the KeyboardInterrupt is raised again with a one-line message.
    ``observers``: more run observers (:class:`Observers`: a ROS 2 bag, the live view), closed at the end.
    ``log``: where the per-episode lines go (default: this module's logger, INFO); ``progress``: a bar over
    the episodes on stderr (:func:`pointcog.console.progress_bar`, only on a terminal)."""
    import json

    from pointcog.console import progress_bar
    from pointcog.files import atomic_write, output_folder
    from pointcog.memory import MemoryFileError
    from sim.loop.report import write_report

    log = log or logger.info
    specs = episodes_from(path, episodes, config.seed)
    start = None
    if memory is not None:
        try:
            start = ObjectsMemory.load(memory, descriptor_length=DescriptorConfig(method=config.descriptor).length)
        except MemoryFileError as exc:
            raise RunError(f"--memory: {exc} (give the memory.json a previous `pointcog run` wrote)") from None
    recorder: Any = None
    if record is not None:
        from sim.loop.rerun_log import RerunRecorder

        recorder = RerunRecorder(record)
    if observers:
        recorder = Observers([recorder, *observers])
    out = output_folder(out)  # a file there, a read-only or full folder: OSError naming it, before any episode
    (out / "episodes").mkdir(exist_ok=True)
    stale = clear_run_outputs(out)
    if stale:
        log(f"removed {len(stale)} file(s) of an earlier run in {out}")
    session = Session(config, memory=start, recorder=recorder)
    done: list[Episode] = []
    interrupted = False
    bar = progress_bar(total=len(specs), desc="run", unit="episode", enabled=progress)
    try:
        for spec in specs:
            log(f"[{spec.index}/{len(specs)}] {spec.path} (seed {spec.scene.seed}) ...")
            ep = session.run(spec)
            done.append(ep)
            bar.update(1)
            atomic_write(out / "episodes" / f"{spec.index:03d}.json", (json.dumps(ep.to_json(), indent=1, sort_keys=True) + "\n").encode())
            d, c = ep.record["decision"], ep.record["checks"]
            what = {
                "recognised": f"recognised {d['class']}",
                "new": f"new -> learned {d['learned_as']}" if d["learned_as"] else "new, learning failed",
            }.get(d["answer"], d["answer"])
            log(
                f"      {what}; truth {ep.record['truth']['target_class']}; "
                f"{'right' if c['episode_correct'] else 'WRONG'} ({ep.timings_ms['episode'] / 1e3:.1f} s)"
            )
    except KeyboardInterrupt:
        interrupted = True
    finally:
        bar.close()
        if recorder is not None:
            recorder.close()
    summary = summarise(done, config, session.memory, str(path))
    summary["partial"] = interrupted
    atomic_write(out / "summary.json", (json.dumps(summary, indent=1, sort_keys=True) + "\n").encode())
    session.memory.save(out / "memory")
    summary["report"] = str(write_report(out, done, session.memory, summary))
    if interrupted:
        raise KeyboardInterrupt(
            f"interrupted after {len(done)} of {len(specs)} episode(s); the partial summary "
            f'("partial": true), the memory learned so far and the report are in {out}'
        )
    return summary
