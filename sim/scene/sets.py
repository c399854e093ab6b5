"""``pointcog dataset --from-scenes``: curated evaluation sets from hand-written scene files.

The same dataset format as the random sampler's (:mod:`sim.data.dataset` writes both: shards, resume,
workers, verify), so every ``pointcog eval`` command reads it unchanged. What differs:

- **Scenes.** Slot ``i`` is scene file ``i % F`` (``F`` files, in the order given; a folder's
  ``*.yaml`` sorted by name) under seed ``seeds[i // F]``: the set for seeds ``1,2`` is the set for
  seed ``1`` followed by seed ``2``'s frames.
- **Seeds.** A seed re-draws what the file leaves to its ``seed``: the person's body, skin, hair and
  clothes (unless the file sets them), the hand when ``human.hand`` is not set, object shapes and
  materials, textures and the sensor noise. Layout, gesture, target, wrist deviation, robot pose and
  lighting stay as written. The scene's seed becomes ``sha256('pointcog-scene-set:{seed}:{file
  seed}')[:8] >> 2``; with no seeds given, each file keeps its own seed (view 0 is then the scene
  ``pointcog render FILE`` renders, its sensor noise drawn for the frame's index). The seed given is
  recorded in every frame's truth and in dataset.json.
- **Views.** View 0 is the file's own robot pose, as written. Further views keep the case what it is
  (a hand at 4.4 m stays near 4.4 m, a profile view stays side-on): the robot turned about the person
  by up to ``VIEW_BEARING_DEG``, its distance to the person scaled by up to ``1 +- VIEW_DISTANCE``, its
  heading and the camera pitch jittered by ``VIEW_YAW_DEG`` / ``VIEW_PITCH_DEG``; a pose is kept when
  it stands clear of the person and objects, sees the hand in the same band as view 0, and sees the hand
  and the target wherever view 0 does. Seeded by the scene's seed; the first ``K`` views of ``K + 1``
  are the ``K`` views.
- **Records.** Every frame's ``truth["dataset"]`` names its ``scene_file`` (relative to the folder
  given; a file given alone: its name), ``scene_sha256``, ``seed`` (None: the file's own) and
  ``scene_seed``; dataset.json lists the files with their hashes and counts frames per file. Every
  frame is in the ``test`` split: a curated set is for evaluation.
- **Errors.** Bad files (YAML, unknown field, bad value, missing file, a folder with no scene files)
  and scenes whose views cannot be found are reported, every file with its problems, before anything
  is written (:class:`SceneSetError`, a :class:`sim.data.dataset.DatasetSpecError`).
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field, replace
from functools import lru_cache
from pathlib import Path
from typing import Any

from sim.data.dataset import DEPTH_SCALE, GENERATOR, GENERATOR_VERSION, PNG_LEVELS, DatasetSpecError, ShardLayout
from sim.scene.spec import CLEARANCE, HUMAN_RADIUS, ROBOT_RADIUS, RobotSpec, Scene, SceneError, load_scene, loads_scene

SCENE_SUFFIXES = (".yaml", ".yml")
SPLIT = "test"
VIEW_BEARING_DEG = 8.0  # further views: robot turned about the person by up to this
VIEW_DISTANCE = 0.03  # ... its distance from the person scaled by 1 +- this
VIEW_YAW_DEG = 3.0  # ... its heading jittered by up to this
VIEW_PITCH_DEG = 2.0  # ... and the camera pitch
VIEW_TRIES = 200  # poses tried per further view before the scene fails
PITCH_LIMITS = (-30.0, 30.0)  # what a scene file allows (sim.scene.spec)


class SceneSetError(DatasetSpecError):
    """A scene set cannot be made: bad or missing scene files, or a scene whose views are not found."""


@dataclass(frozen=True)
class SceneFile:
    """A scene file as the set records it: its path relative to the folder given, its SHA-256 and text."""

    file: str
    sha256: str
    text: str = field(repr=False)


def _files_of(path: Path) -> list[tuple[str, Path]]:
    """(relative name, path) of the scene files one argument names: a file, or a folder's ``*.yaml``."""
    if path.is_dir():
        found = sorted(p for p in path.iterdir() if p.is_file() and p.suffix in SCENE_SUFFIXES)
        if not found:
            raise SceneSetError(f"{path}: no scene files (*.yaml) in this folder")
        return [(p.relative_to(path).as_posix(), p) for p in found]
    if not path.exists():
        raise SceneSetError(f"{path}: no such scene file or folder")
    return [(path.name, path)]


def read_scene_files(paths: Sequence[str | Path]) -> tuple[SceneFile, ...]:
    """Every scene file the arguments name, each validated by :func:`sim.scene.spec.load_scene`; raises
    :class:`SceneSetError` listing every bad file with its problems (nothing is written before)."""
    if not paths:
        raise SceneSetError("--from-scenes needs at least one scene file or folder")
    named: list[tuple[str, Path]] = []
    for p in paths:
        named += _files_of(Path(p))
    problems: list[str] = []
    seen: dict[str, Path] = {}
    out: list[SceneFile] = []
    for rel, path in named:
        if rel in seen:
            raise SceneSetError(f"two scene files would be recorded as {rel!r}: {seen[rel]} and {path}; rename one")
        seen[rel] = path
        try:
            load_scene(path)
        except SceneError as exc:
            problems += [str(p) for p in exc.problems]
            continue
        data = path.read_bytes()
        out.append(SceneFile(rel, hashlib.sha256(data).hexdigest(), data.decode("utf-8")))
    if problems:
        raise SceneSetError("bad scene file(s):\n  " + "\n  ".join(problems))
    return tuple(out)


def scene_seed_for(seed: int, file_seed: int) -> int:
    """The scene seed of a file whose own seed is ``file_seed``, under set seed ``seed``."""
    digest = hashlib.sha256(f"pointcog-scene-set:{int(seed)}:{int(file_seed)}".encode()).digest()
    return int.from_bytes(digest[:8], "big") >> 2


@dataclass(frozen=True)
class SceneSetSpec(ShardLayout):
    """Everything that determines a scene set's bytes (recorded in shards/run.json and dataset.json)."""

    files: tuple[SceneFile, ...]
    seeds: tuple[int, ...] = ()  # () = each file's own seed
    views: int = 1
    shard_scenes: int = 4
    profile: str | None = None  # None: each scene's own sensor profile

    def __post_init__(self) -> None:
        from sim.sensor.kinect import PROFILES

        if not self.files:
            raise SceneSetError("a scene set needs at least one scene file")
        if any(isinstance(s, bool) or not isinstance(s, int) or s < 0 for s in self.seeds):
            raise SceneSetError(f"seeds must be integers >= 0, got {list(self.seeds)}")
        if len(set(self.seeds)) != len(self.seeds):
            raise SceneSetError(f"seeds must differ (a repeated seed repeats its frames), got {list(self.seeds)}")
        if self.views < 1:
            raise SceneSetError(f"views must be >= 1, got {self.views}")
        if self.shard_scenes < 1:
            raise SceneSetError(f"shard_scenes must be >= 1, got {self.shard_scenes}")
        if self.profile is not None and self.profile not in PROFILES:
            raise SceneSetError(f"unknown sensor profile {self.profile!r} (choose from {', '.join(PROFILES)})")

    @property
    def scenes(self) -> int:  # type: ignore[override]
        return len(self.files) * max(1, len(self.seeds))

    def slot(self, scene_index: int) -> tuple[SceneFile, int | None]:
        """(scene file, set seed or None) of slot ``scene_index``."""
        n = len(self.files)
        return self.files[scene_index % n], (self.seeds[scene_index // n] if self.seeds else None)

    def scene(self, scene_index: int) -> Scene:
        scene_file, seed = self.slot(scene_index)
        return _scene(scene_file, seed, self.profile)

    def scene_and_views(self, scene_index: int) -> tuple[Scene, tuple[RobotSpec, ...], int]:
        scene_file, seed = self.slot(scene_index)
        scene = _scene(scene_file, seed, self.profile)
        return scene, _views(scene_file, seed, self.profile, self.views), 0

    def check_views(self) -> None:
        """Find every scene's views now (cached for the render), so a scene without them fails the run
        before anything is written; raises :class:`SceneSetError` naming each such file and seed."""
        problems = []
        for i in range(self.scenes):
            try:
                self.scene_and_views(i)
            except SceneSetError as exc:
                problems.append(str(exc))
        if problems:
            raise SceneSetError("scene(s) without their views:\n  " + "\n  ".join(problems))

    def dataset_record(self, scene_index: int, view: int, robot: RobotSpec, retry: int = 0) -> dict[str, Any]:
        from pointcog.types import band_of
        from sim.scene.sampler import predicted_hand_distance

        scene_file, seed = self.slot(scene_index)
        scene = self.scene(scene_index)
        return {
            "seed": seed,
            "scene_index": scene_index,
            "view": view,
            "split": SPLIT,
            "robot": asdict(robot),
            "requested_band": band_of(predicted_hand_distance(scene)),
            "scene_file": scene_file.file,
            "scene_sha256": scene_file.sha256,
            "scene_seed": scene.seed,
        }

    def root_meta(self, retries: dict[str, int]) -> dict[str, Any]:
        """dataset.json's set-specific fields: the files and how the seeds and views were drawn."""
        del retries  # scene files are never redrawn
        profiles = sorted({self.scene(i).sensor.profile for i in range(len(self.files))})
        return {
            "seed": None,
            "spec": self.to_dict(),
            "scene_files": [{"file": f.file, "sha256": f.sha256, "name": self.scene(i).name} for i, f in enumerate(self.files)],
            "seeds": {
                "values": list(self.seeds) or None,
                "scene": "slot i: scene_files[i % F] with seed sha256('pointcog-scene-set:{seeds[i // F]}:{file seed}')[:8] >> 2 "
                "(no seeds: the file's own)",
                "views": "view 0 the file's robot pose; then sim.scene.sets.nearby_views(scene, views, scene.seed)",
                "sensor": "sim.rng.stream(scene.seed, 'sensor', frame_index)",
                "split": f"every frame is {SPLIT!r} (a curated evaluation set)",
            },
            "sensor": {
                "profile": profiles[0] if len(profiles) == 1 else profiles,
                "depth_unit": "mm",
                "depth_scale": DEPTH_SCALE,
                "depth_invalid": 0,
            },
        }

    def coco_description(self) -> str:
        return f"pointcog scene set, {len(self.files)} scene files, seeds {list(self.seeds) or 'of the files'}"

    def to_dict(self) -> dict[str, Any]:
        return {
            "source": "scene-files",
            "files": [{"file": f.file, "sha256": f.sha256} for f in self.files],
            "seeds": list(self.seeds),
            "views": self.views,
            "shard_scenes": self.shard_scenes,
            "profile": self.profile,
            "view_jitter": {
                "bearing_deg": VIEW_BEARING_DEG,
                "distance": VIEW_DISTANCE,
                "yaw_deg": VIEW_YAW_DEG,
                "pitch_deg": VIEW_PITCH_DEG,
                "tries": VIEW_TRIES,
            },
            "generator": {"name": GENERATOR, "version": GENERATOR_VERSION},
            "png_compression": {k: {"level": v[0], "strategy": v[1], "filter": v[2]} for k, v in PNG_LEVELS.items()},
        }


@lru_cache(maxsize=256)
def _scene(scene_file: SceneFile, seed: int | None, profile: str | None) -> Scene:
    scene = loads_scene(scene_file.text, scene_file.file)
    if profile is not None:
        scene = replace(scene, sensor=replace(scene.sensor, profile=profile))
    return scene if seed is None else replace(scene, seed=scene_seed_for(seed, scene.seed))


@lru_cache(maxsize=256)
def _views(scene_file: SceneFile, seed: int | None, profile: str | None, k: int) -> tuple[RobotSpec, ...]:
    scene = _scene(scene_file, seed, profile)
    try:
        return nearby_views(scene, k, scene.seed)
    except RuntimeError as exc:
        raise SceneSetError(f"{scene_file.file} (seed {'of the file' if seed is None else seed}): {exc}") from exc


def _clear(scene: Scene, robot: RobotSpec) -> bool:
    """The robot's footprint inside the room and CLEARANCE away from the person's and every object's."""
    from sim.world.objects import max_footprint_radius

    hx, hy = scene.room.size[0] / 2.0, scene.room.size[1] / 2.0
    if abs(robot.x) + ROBOT_RADIUS > hx or abs(robot.y) + ROBOT_RADIUS > hy:
        return False
    discs = [(scene.human.x, scene.human.y, HUMAN_RADIUS)]
    discs += [(o.x, o.y, max_footprint_radius(o.class_name, o.scale)) for o in scene.objects]
    return all(math.hypot(robot.x - x, robot.y - y) - ROBOT_RADIUS - r >= CLEARANCE for x, y, r in discs)


def _what_it_sees(scene: Scene) -> tuple[str | None, bool, bool]:
    """(band of the hand, hand in view, target in view) from the scene's robot pose."""
    from pointcog.types import band_of
    from sim.scene.sampler import hand_in_view, predicted_hand_distance, target_in_view

    return band_of(predicted_hand_distance(scene)), hand_in_view(scene), target_in_view(scene)


def _jittered(rng: Any, scene: Scene) -> RobotSpec:
    """The scene's robot turned about the person, moved nearer or further, heading and pitch jittered."""
    r0 = scene.robot
    phi = math.radians(rng.uniform(-VIEW_BEARING_DEG, VIEW_BEARING_DEG))
    scale = rng.uniform(1.0 - VIEW_DISTANCE, 1.0 + VIEW_DISTANCE)
    dyaw, dpitch = rng.uniform(-VIEW_YAW_DEG, VIEW_YAW_DEG), rng.uniform(-VIEW_PITCH_DEG, VIEW_PITCH_DEG)
    dx, dy = r0.x - scene.human.x, r0.y - scene.human.y
    c, s = math.cos(phi), math.sin(phi)
    x, y = scene.human.x + scale * (c * dx - s * dy), scene.human.y + scale * (s * dx + c * dy)
    yaw = (r0.yaw_deg + math.degrees(phi) + dyaw + 180.0) % 360.0 - 180.0
    pitch = min(max(r0.camera_pitch_deg + dpitch, PITCH_LIMITS[0]), PITCH_LIMITS[1])
    return RobotSpec(x=round(x, 4), y=round(y, 4), yaw_deg=round(yaw, 3), camera_pitch_deg=round(pitch, 3))


def nearby_views(scene: Scene, k: int, seed: int) -> tuple[RobotSpec, ...]:
    """``k`` robot poses: the scene's own, then jittered ones (:func:`_jittered`) that stand clear and see
    what the scene's own pose sees (the hand in the same band; hand and target in view where it does).
    Deterministic in (scene, k, seed); raises RuntimeError when the views are not found."""
    from sim.rng import stream

    if k < 1:
        raise ValueError(f"nearby_views: k must be >= 1, got {k}")
    band, hand, target = _what_it_sees(scene)
    views = [scene.robot]
    rng = stream(seed, "scene-set-views")
    for _ in range(VIEW_TRIES * (k - 1)):
        if len(views) >= k:
            break
        robot = _jittered(rng, scene)
        if robot in views or not _clear(scene, robot):
            continue
        b, h, t = _what_it_sees(replace(scene, robot=robot))
        if b == band and h >= hand and t >= target:
            views.append(robot)
    if len(views) < k:
        raise RuntimeError(
            f"found only {len(views)} of {k} views near the scene's robot pose that see the hand "
            f"(band {band!r}{', hand in view' if hand else ''}{', target in view' if target else ''}) "
            f"in {VIEW_TRIES * (k - 1)} tries; move the robot where the hand is well inside the image, or ask fewer --views"
        )
    return tuple(views)


def generate_scene_set(spec: SceneSetSpec, out: str | Path, **kw: Any) -> Any:
    """:func:`sim.data.dataset.generate` for a scene set, once every scene's views are found (nothing is
    written for a set that would fail on them); keywords as there (workers, resume, backend, progress)."""
    from sim.data.dataset import generate

    spec.check_views()
    return generate(spec, out, **kw)


__all__ = ["SceneFile", "SceneSetError", "SceneSetSpec", "generate_scene_set", "nearby_views", "read_scene_files", "scene_seed_for"]
