"""``pointcog dataset``: labelled synthetic datasets, sharded, deterministic, resumable, verifiable.

Scenes ``0..N-1`` come from the scene sampler (``sim.scene.sampler.sample_scene(seed, i)``),
each seen from ``views`` robot poses (``sample_views``; a scene without them is redrawn with
``sample_scene(seed, i, retry=r)``, r up to ``SCENE_RETRIES``); frame ``i * views + v`` is
view ``v`` of scene ``i``. Scenes are grouped in shards of ``shard_scenes``; a shard
is a pure function of (spec, shard index), rendered by any worker (in-process,
spawned local processes or Ray tasks) and returned as file bytes, which the
driver writes (temporary name, then rename) followed by the shard's manifest
``shards/NNNN.sha256``, written last. The root files (dataset.json, COCO
annotations, manifest.sha256) are built from the files on disk once every shard
is complete, so an interrupted run resumed with ``resume=True`` (shards whose
files fail their hashes are regenerated) ends with the same bytes as an
uninterrupted one, whatever the worker count or the order shards finish in.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import logging
import math
import os
import sys
import time
from collections.abc import Callable, Iterator
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from pointcog.data import (
    COCO_FILE,
    DATASET_FILE,
    DEPTH_SCALE,
    FORMAT_NAME,
    FRAME_FILES,
    MANIFEST_FILE,
    SCHEMA_VERSION,
    SHARD_DIR,
    SPLITS,
    frame_path,
    split_of,
)
from pointcog.files import output_folder
from pointcog.types import BANDS, INSTANCE_IDS, OBJECT_ID_BASE
from sim.errors import SimError
from sim.sensor.frame_io import atomic_write

GENERATOR = "pointcog-sim-dataset"
#: 2: PNG filters fixed per file kind (PNG_LEVELS); 3: Anny rest shapes summed without BLAS;
#: 4: the sampler's robot aims between the palm and the pointed object (sim.scene.sampler._aim)
GENERATOR_VERSION = "4"
RUN_FILE = f"{SHARD_DIR}/run.json"
WRITER_LOCK = "writer.lock"  # in SHARD_DIR while a run writes the folder (removed when it ends)
#: (zlib level, cv2.IMWRITE_PNG_STRATEGY, cv2.IMWRITE_PNG_FILTER) per file kind, measured on noisy 640x480
#: Kinect frames (one core): rgb level 1 + RLE (3) + Sub filter (16) 7-8 ms / 425 KB (libpng's adaptive choice
#: among all filters, OpenCV's default: 16-26 ms / 408 KB); depth level 1 + default strategy + no filter (8)
#: 3-4 ms / 93-113 KB (adaptive: 11-12 ms / 99-133 KB); mask level 1 + RLE + Up filter (32) 1-1.5 ms / 3-4 KB
#: (adaptive: 3-5 ms / 2-3 KB). Filter values are cv2.IMWRITE_PNG_FILTER_NONE / _SUB / _UP.
PNG_LEVELS: dict[str, tuple[int, int, int]] = {"rgb": (1, 3, 16), "depth": (1, 0, 8), "mask": (1, 3, 32)}

logger = logging.getLogger(__name__)

#: Draws of a scene (``sample_scene(..., retry=0..SCENE_RETRIES)``) tried before a scene whose views cannot be
#: found fails the run; retry 0 is the original scene, so datasets that never retry keep their bytes.
SCENE_RETRIES = 8


class DatasetSpecError(SimError, ValueError):
    """The arguments of a run are invalid, or disagree with the run being resumed."""


class ShardLayout:
    """Frames and shards of a spec with ``scenes``, ``views`` and ``shard_scenes``: frame ``i * views + v`` is
    view ``v`` of scene ``i``; shard ``s`` holds scenes ``s * shard_scenes ..``. Shared by :class:`DatasetSpec`
    and the scene-file sets of :mod:`sim.scene.sets`, which :func:`generate` writes alike through their
    ``scene_and_views``, ``dataset_record``, ``root_meta`` and ``coco_description``."""

    scenes: int
    views: int
    shard_scenes: int

    @property
    def shards(self) -> int:
        return math.ceil(self.scenes / self.shard_scenes)

    @property
    def frames(self) -> int:
        return self.scenes * self.views

    def shard_scene_range(self, shard: int) -> range:
        return range(shard * self.shard_scenes, min((shard + 1) * self.shard_scenes, self.scenes))

    def shard_paths(self, shard: int) -> list[str]:
        return [
            frame_path(kind, i * self.views + v) for i in self.shard_scene_range(shard) for v in range(self.views) for kind in FRAME_FILES
        ]

    # what each spec defines (see the subclasses)
    def to_dict(self) -> dict[str, Any]:
        raise NotImplementedError

    def scene_and_views(self, scene_index: int) -> tuple[Any, tuple[Any, ...], int]:
        raise NotImplementedError

    def dataset_record(self, scene_index: int, view: int, robot: Any, retry: int = 0) -> dict[str, Any]:
        raise NotImplementedError

    def root_meta(self, retries: dict[str, int]) -> dict[str, Any]:
        raise NotImplementedError

    def coco_description(self) -> str:
        raise NotImplementedError


@dataclass(frozen=True)
class DatasetSpec(ShardLayout):
    """Everything that determines a dataset's bytes (recorded in shards/run.json and dataset.json)."""

    scenes: int
    seed: int
    bands: tuple[str, ...] = ("close", "mid", "far")
    views: int = 1
    shard_scenes: int = 4
    profile: str = "kinect"
    sampler: str = "default"  # a name in sim.scene.sampler.SAMPLER_PRESETS

    def __post_init__(self) -> None:
        from sim.scene.sampler import SAMPLER_PRESETS

        if self.sampler not in SAMPLER_PRESETS:
            raise DatasetSpecError(f"unknown sampler preset {self.sampler!r} (choose from {', '.join(SAMPLER_PRESETS)})")
        if self.scenes < 1:
            raise DatasetSpecError(f"scenes must be >= 1, got {self.scenes}")
        if self.seed < 0:
            raise DatasetSpecError(f"seed must be >= 0, got {self.seed}")
        if self.views < 1:
            raise DatasetSpecError(f"views must be >= 1, got {self.views}")
        if self.shard_scenes < 1:
            raise DatasetSpecError(f"shard_scenes must be >= 1, got {self.shard_scenes}")
        if not self.bands:
            raise DatasetSpecError("bands must name at least one band")
        for b in self.bands:
            if b not in BANDS:
                raise DatasetSpecError(f"unknown band {b!r} (choose from {', '.join(BANDS)})")

    def band_of_scene(self, scene_index: int) -> str:
        """Requested band of a scene: the bands in turn, so every band gets its share."""
        return self.bands[scene_index % len(self.bands)]

    def views_seed(self, scene_index: int) -> int:
        """Seed of a scene's extra robot poses, derived from (seed, scene index) only."""
        digest = hashlib.sha256(f"pointcog-views:{self.seed}:{scene_index}".encode()).digest()
        return int.from_bytes(digest[:4], "big")

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["bands"] = list(self.bands)
        d["generator"] = {"name": GENERATOR, "version": GENERATOR_VERSION}
        d["png_compression"] = {k: {"level": v[0], "strategy": v[1], "filter": v[2]} for k, v in PNG_LEVELS.items()}
        return d

    def scene_and_views(self, scene_index: int) -> tuple[Any, tuple[Any, ...], int]:
        return scene_and_views(self, scene_index)

    def dataset_record(self, scene_index: int, view: int, robot: Any, retry: int = 0) -> dict[str, Any]:
        """A frame's ``truth["dataset"]`` (the driver adds ``areas``); a redrawn scene's names its ``scene_retry``
        (absent for retry 0, so those files keep their bytes)."""
        record = {
            "seed": self.seed,
            "scene_index": scene_index,
            "view": view,
            "requested_band": self.band_of_scene(scene_index),
            "split": split_of(self.seed, scene_index),
            "robot": asdict(robot),
        }
        if retry:
            record["scene_retry"] = retry
        return record

    def root_meta(self, retries: dict[str, int]) -> dict[str, Any]:
        """dataset.json's spec-specific fields: seed, seeds, sampler_config, sensor."""
        return {
            "seed": self.seed,
            "spec": self.to_dict(),
            "seeds": {
                "scene": "sim.scene.sampler.sample_scene(seed, scene_index, SAMPLER_PRESETS[sampler] with bands and profile, "
                "band=bands[scene_index % len(bands)]" + (", retry=scene_retries.get(scene_index, 0))" if retries else ")"),
                "views": "sim.scene.sampler.sample_views(scene, views, sha256('pointcog-views:{seed}:{scene_index}')[:4], band)",
                "sensor": "sim.rng.stream(scene.seed, 'sensor', frame_index)",
                "split": "sha256('pointcog-split:{seed}:{scene_index}')[:8] / 2**64 against the split fractions",
                # only where a scene was redrawn, so datasets without redraws keep their bytes
                **({"scene_retries": retries} if retries else {}),
            },
            "sampler_config": _sampler_record(sampler_config(self)),
            "sensor": {"profile": self.profile, "depth_unit": "mm", "depth_scale": DEPTH_SCALE, "depth_invalid": 0},
        }

    def coco_description(self) -> str:
        return f"pointcog synthetic dataset, seed {self.seed}"


def shard_manifest_path(shard: int) -> str:
    return f"{SHARD_DIR}/{shard:04d}.sha256"


def _sampler_record(config: Any) -> dict[str, Any]:
    """The sampler config as dataset.json records it; the distractor fields only where distractors are
    drawn, so data sets without them keep the bytes they had before distractors existed."""
    out = _plain(asdict(config))
    if not config.distractor_range[1]:
        out.pop("distractors", None)
        out.pop("distractor_range", None)
    if config.body_ranges == "body":
        out.pop("body_ranges", None)
    if not config.bystander_range[1]:
        out.pop("bystander_range", None)
    from sim.scene.sampler import FACING_DEG

    if config.facing_deg == FACING_DEG:
        out.pop("facing_deg", None)
    return out


def sampler_config(spec: DatasetSpec) -> Any:
    from sim.scene.sampler import SAMPLER_PRESETS

    preset = SAMPLER_PRESETS[spec.sampler]
    # the scenes' bands come from spec.bands in turn; a preset's band weights only fit its own bands
    weights = preset.band_weights if tuple(spec.bands) == preset.bands else None
    return replace(preset, bands=tuple(spec.bands), band_weights=weights, profile=spec.profile)


def scene_of(spec: DatasetSpec, scene_index: int, retry: int = 0) -> Any:
    """Scene ``scene_index`` of the dataset (deterministic in spec.seed, the index and the retry), in its requested band."""
    from sim.scene.sampler import sample_scene

    return sample_scene(spec.seed, scene_index, sampler_config(spec), band=spec.band_of_scene(scene_index), retry=retry)


def views_of(spec: DatasetSpec, scene: Any, scene_index: int) -> tuple[Any, ...]:
    """The robot poses of a scene's frames; the first is the scene's own."""
    if spec.views == 1:
        return (scene.robot,)
    from sim.scene.sampler import sample_views

    return tuple(sample_views(scene, spec.views, spec.views_seed(scene_index), band=spec.band_of_scene(scene_index)))


def scene_and_views(spec: DatasetSpec, scene_index: int) -> tuple[Any, tuple[Any, ...], int]:
    """(scene, its robot poses, retry) of scene ``scene_index``: the first draw whose views are found,
    retry 0 first, then up to :data:`SCENE_RETRIES` redraws; raises RuntimeError naming the scene if none has them."""
    from sim.scene.sampler import NoViewsError

    for retry in range(SCENE_RETRIES + 1):
        scene = scene_of(spec, scene_index, retry)
        try:
            return scene, views_of(spec, scene, scene_index), retry
        except NoViewsError as err:
            last = err
    raise RuntimeError(
        f"dataset seed={spec.seed}: scene {scene_index} has no {spec.views} views in band "
        f"{spec.band_of_scene(scene_index)!r} in {SCENE_RETRIES + 1} draws (retry 0..{SCENE_RETRIES}); "
        f"last: {last}"
    ) from last


# --------------------------------------------------------------------------- rendering one shard (any process)


def _encode_png(image: np.ndarray, level: tuple[int, int, int]) -> bytes:
    import cv2

    if image.ndim == 3:
        image = cv2.cvtColor(image, cv2.COLOR_RGB2BGR)
    ok, buf = cv2.imencode(
        ".png", image, [cv2.IMWRITE_PNG_COMPRESSION, level[0], cv2.IMWRITE_PNG_STRATEGY, level[1], cv2.IMWRITE_PNG_FILTER, level[2]]
    )
    if not ok:
        raise OSError("could not encode a PNG")
    return buf.tobytes()


def _json_bytes(data: Any) -> bytes:
    return (json.dumps(data, sort_keys=True, indent=1) + "\n").encode()


def _frame_files(
    spec: ShardLayout, sim_frame: Any, index: int, scene_index: int, view: int, robot: Any, encoder: Any = None, retry: int = 0
) -> dict[str, Any]:
    """A frame's files as {relative path: bytes}; with ``encoder`` (a thread pool) the PNGs are futures
    of their bytes, encoded while the caller goes on (OpenCV's encoder releases the GIL). The truth's
    ``dataset`` record comes from ``spec.dataset_record``, plus the instances' pixel areas."""
    from sim.sensor.frame_io import depth_to_mm

    f, mask = sim_frame.frame, sim_frame.mask.astype(np.uint16)
    counts = np.bincount(mask.ravel(), minlength=OBJECT_ID_BASE)
    human_ids = [INSTANCE_IDS["human"], INSTANCE_IDS["hand"], INSTANCE_IDS["other_hand"]]
    truth = sim_frame.truth.to_dict()
    truth["intrinsics"] = f.intrinsics.to_dict()
    truth["T_world_camera_odometry"] = np.round(f.T_world_camera, 6).tolist()
    truth["stamp"] = round(float(f.stamp), 6)
    truth["dataset"] = {
        **spec.dataset_record(scene_index, view, robot, retry),
        "areas": {"hand": int(counts[INSTANCE_IDS["hand"]]), "human": int(sum(int(counts[i]) for i in human_ids))},
    }
    images = {"rgb": f.rgb, "depth": depth_to_mm(f.depth), "mask": mask}
    if encoder is None:
        files: dict[str, Any] = {frame_path(k, index): _encode_png(im, PNG_LEVELS[k]) for k, im in images.items()}
    else:
        files = {frame_path(k, index): encoder.submit(_encode_png, im, PNG_LEVELS[k]) for k, im in images.items()}
    files[frame_path("truth", index)] = _json_bytes(truth)
    files[annotations_key(index)] = _frame_coco(mask, truth, index)
    return files


#: A frame's COCO annotations ride with its files under this key (no file: :func:`take_annotations` removes
#: them before the shard is written), so the root files need not decode the masks again.
ANNOTATIONS_KEY = ":coco-annotations:"


def annotations_key(index: int) -> str:
    return f"{ANNOTATIONS_KEY}{index}"


def _frame_coco(mask: np.ndarray, truth: dict[str, Any], index: int) -> list[dict[str, Any]]:
    """Frame ``index``'s COCO annotations from its instance mask, ids from 1 (:func:`write_root_files` renumbers)."""
    from sim.data import coco

    category_ids = {c["name"]: c["id"] for c in coco.categories()}
    return coco.frame_annotations(mask, truth, index + 1, 1, category_ids)


def take_annotations(files: dict[str, Any]) -> dict[int, list[dict[str, Any]]]:
    """Remove the annotation entries from a shard's ``files``: {frame index: its annotations}."""
    keys = [k for k in files if k.startswith(ANNOTATIONS_KEY)]
    return {int(k[len(ANNOTATIONS_KEY) :]): files.pop(k) for k in keys}


def render_scene(spec: ShardLayout, scene_index: int, world: Any, encoder: Any = None) -> dict[str, Any]:
    """Every file of one scene's frames as {relative path: bytes}, built in the open ``world`` without
    collision bodies (frames do not depend on them and the robot is placed, never driven);
    with ``encoder``, PNGs come as futures (see :func:`_frame_files`)."""
    from sim.world.simulation import Simulation

    files: dict[str, bytes] = {}
    scene, views, retry = spec.scene_and_views(scene_index)
    sim = Simulation(scene, world=world, collisions=False)
    try:
        for v, robot in enumerate(views):
            if v > 0:
                sim.move_robot(robot)  # one build per scene: the same bytes as Simulation(replace(scene, robot=robot))
            index = scene_index * spec.views + v
            files.update(_frame_files(spec, sim.render(index), index, scene_index, v, robot, encoder, retry))
    finally:
        sim.close()
    return files


def render_shard(spec: ShardLayout, shard: int, lp_threads: int | None = None) -> dict[str, Any]:
    """Every file of one shard as {relative path: bytes} (and its frames' annotations, :func:`take_annotations`):
    a pure function of (spec, shard)."""
    return _resolved(_shard_files(spec, shard, lp_threads))


def _shard_files(spec: ShardLayout, shard: int, lp_threads: int | None = None, encoder: Any = None) -> dict[str, Any]:
    """:func:`render_shard` whose PNGs are futures of ``encoder`` where one is given."""
    if lp_threads is not None:  # llvmpipe reads this when the first GL context is made in this process
        os.environ.setdefault("LP_NUM_THREADS", str(lp_threads))
    files: dict[str, Any] = {}
    # This process's PyBullet client for every shard it renders (:func:`_process_world`): a client costs
    # 15-30 ms to connect (with its floor) and disconnect, and a scene leaves it as it found it.
    world = _process_world()
    for scene_index in spec.shard_scene_range(shard):
        files.update(render_scene(spec, scene_index, world, encoder))
    return files


def _resolved(files: dict[str, Any]) -> dict[str, Any]:
    from concurrent.futures import Future

    return {k: v.result() if isinstance(v, Future) else v for k, v in files.items()}


_ENCODER: list[Any] = []  # [(pid, ThreadPoolExecutor)]


def _png_encoder() -> Any:
    """This process's PNG encoding thread (made on first use; a forked child makes its own)."""
    from concurrent.futures import ThreadPoolExecutor

    if not _ENCODER or _ENCODER[0][0] != os.getpid():
        _ENCODER[:] = [(os.getpid(), ThreadPoolExecutor(max_workers=1, thread_name_prefix="pointcog-png"))]
    return _ENCODER[0][1]


_WORKER_WORLD: list[Any] = []  # [World]: this process's PyBullet client, kept for all its scenes


def _process_world() -> Any:
    """This process's World, made on first use and kept open for every scene it renders: each Simulation
    resets it to the bare floor when it added anything. A forked worker inherits its parent's (made
    before the fork, see :func:`_run_forked`): a DIRECT client is plain process memory, copied with it,
    so the worker does not connect one (20-35 ms) of its own."""
    from sim.world.physics import World

    if not _WORKER_WORLD or _WORKER_WORLD[0].closed:
        _WORKER_WORLD[:] = [World()]
    return _WORKER_WORLD[0]


def die_with_parent(parent_pid: int) -> None:
    """Pool initializer: end this worker when the driver ``parent_pid`` dies (kill -9 included), so a killed
    `pointcog dataset` leaves no workers rendering on. Linux: the kernel's parent-death signal (prctl);
    elsewhere, and as a second guard, a daemon thread that checks the parent once a second."""
    import signal
    import threading

    try:
        import ctypes

        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, int(signal.SIGTERM))  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass
    if os.getppid() != parent_pid:  # the driver died before this line
        os._exit(1)
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C reaches the whole group: the driver cancels the work

    def watch() -> None:
        while True:
            time.sleep(1.0)
            if os.getppid() != parent_pid:
                os._exit(1)

    threading.Thread(target=watch, name="pointcog-parent-watch", daemon=True).start()


def _worker_render_scene(spec: ShardLayout, scene_index: int, lp_threads: int) -> tuple[int, dict[str, bytes]]:
    """A forked worker's task: one scene, in this process's own World (made on first use). llvmpipe and
    OpenCV get ``lp_threads`` threads each (the worker's share of the cores), so the workers' thread pools
    do not outnumber the cores; OpenCV's operations here split rows between threads, with the same results."""
    os.environ.setdefault("LP_NUM_THREADS", str(lp_threads))
    if _CV2_THREADS.get(os.getpid()) != lp_threads:
        import cv2

        cv2.setNumThreads(lp_threads)
        _CV2_THREADS[os.getpid()] = lp_threads
    return scene_index, render_scene(spec, scene_index, _process_world())


_CV2_THREADS: dict[int, int] = {}  # {pid: the OpenCV threads a forked worker set}


def _ray_render_shard(spec: ShardLayout, shard: int) -> tuple[int, dict[str, bytes]]:
    return shard, render_shard(spec, shard, lp_threads=1)


# --------------------------------------------------------------------------- writing (driver process)


def sha256_bytes(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def manifest_text(hashes: dict[str, str]) -> bytes:
    return "".join(f"{hashes[p]}  {p}\n" for p in sorted(hashes)).encode()


def write_shard(out: Path, shard: int, files: dict[str, bytes]) -> int:
    """Write a shard's files, then its manifest (last: its presence means the shard is complete)."""
    hashes = {}
    for rel in sorted(files):
        atomic_write(out / rel, files[rel])
        hashes[rel] = sha256_bytes(files[rel])
    atomic_write(out / shard_manifest_path(shard), manifest_text(hashes))
    return sum(len(b) for b in files.values())


def shard_is_complete(out: Path, spec: ShardLayout, shard: int) -> bool:
    """True when the shard's manifest lists exactly its files and every hash matches."""
    from pointcog.data import DatasetError, read_manifest, sha256_file

    try:
        listed = read_manifest(out / shard_manifest_path(shard))
    except DatasetError:
        return False
    if set(listed) != set(spec.shard_paths(shard)):
        return False
    for rel, digest in listed.items():
        try:
            if sha256_file(out / rel) != digest:
                return False
        except OSError:
            return False
    return True


# --------------------------------------------------------------------------- backends


def _preload(spec: ShardLayout | None = None) -> None:
    """Import what rendering a shard needs and fill the pure caches every scene uses (the hands' solved
    gesture shapes; the robot's URDF and meshes; the Kinect model's noise tables; the Anny rig with its
    float64 shape basis and its topology's masks unless ``spec`` is a sampled set of mannequins), so
    forked workers start with them and share their memory. Makes no GL context (pyrender and PyOpenGL
    are imported, EGL is not initialised)."""
    import cv2  # noqa: F401

    import sim.scene.sampler  # noqa: F401
    import sim.sensor.render  # before OpenGL: it sets PYOPENGL_PLATFORM
    import sim.world.physics  # noqa: F401
    import sim.world.simulation  # noqa: F401
    from sim.body.appearance import _labels
    from sim.body.hand import _shapes_for_side
    from sim.body.person import _extreme_vertices, _topology
    from sim.body.rig import load_rig
    from sim.sensor.kinect import _normal_table, _normal_table_8bit, _sigma_of_cos_table
    from sim.world.robot import _cached_meshes

    sim.sensor.render.import_pyrender()
    for side in (1.0, -1.0):
        _shapes_for_side(side)
    _cached_meshes(), _normal_table(), _normal_table_8bit(), _sigma_of_cos_table()
    if isinstance(spec, DatasetSpec) and sampler_config(spec).body != "anny":
        return
    rig = load_rig()
    rig.warm()
    _labels(rig), _topology(rig), _extreme_vertices(rig)


def _can_fork() -> bool:
    """True where workers can be forked: this process has made no EGL context (a context does not
    survive ``fork``), and the platform forks."""
    import multiprocessing

    if "fork" not in multiprocessing.get_all_start_methods():
        return False
    render = sys.modules.get("sim.sensor.render")
    return render is None or not render.has_gl_context()


def _run_forked(spec: ShardLayout, shards: list[int], workers: int) -> Iterator[tuple[int, dict[str, bytes]]]:
    """Render ``shards`` in ``workers`` forked processes while this one writes.

    A forked worker starts with this process's imports, caches (:func:`_preload`; a spawned worker
    spends 1.4 s importing) and World (:func:`_process_world`), and makes its own EGL context; this process makes none, so its next run can
    fork again. Work is handed out one scene at a time, in order (a scene takes 50-400 ms, mostly
    the sampler's layout search, so whole shards would leave one worker finishing alone), and a
    shard is passed on as soon as all its scenes are in.
    """
    import multiprocessing
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

    _preload(spec)
    _process_world()  # inherited by every worker
    missing = {s: len(spec.shard_scene_range(s)) for s in shards}
    got: dict[int, dict[str, bytes]] = {s: {} for s in shards}
    shard_of = {i: s for s in shards for i in spec.shard_scene_range(s)}
    workers = min(workers, len(shard_of))
    lp = max(1, (os.cpu_count() or 1) // workers)
    with ProcessPoolExecutor(
        max_workers=workers, mp_context=multiprocessing.get_context("fork"), initializer=die_with_parent, initargs=(os.getpid(),)
    ) as pool:
        pending = {pool.submit(_worker_render_scene, spec, i, lp) for i in sorted(shard_of)}
        try:
            while pending:
                done, pending = wait(pending, return_when=FIRST_COMPLETED)
                for fut in done:
                    scene_index, files = fut.result()
                    s = shard_of[scene_index]
                    got[s].update(files)
                    missing[s] -= 1
                    if missing[s] == 0:
                        yield s, got.pop(s)
        finally:  # Ctrl-C or a failed write: drop the queued scenes (the pool's exit would render them all first)
            pool.shutdown(cancel_futures=True)


def _run_local(spec: ShardLayout, shards: list[int], workers: int) -> Iterator[tuple[int, dict[str, bytes]]]:
    """Render ``shards`` with ``workers`` processes: forked ones (:func:`_run_forked`) where this process
    has no GL context, else this one plus ``workers - 1`` spawned ones.

    In the spawned case the driver renders too (it would otherwise sit idle waiting for results, and it skips one
    process start-up: interpreter, imports, EGL context, shader compilation, about 1.5 s). Shards
    are handed out on demand: the spawned workers take them from the front of the list, a couple
    ahead each so they never wait, and the driver from the back, so nobody idles while work is left.
    """
    if workers <= 1 or len(shards) <= 1:
        # With a core to spare, PNGs are encoded on a second thread while the next scenes are sampled,
        # built and rendered; a shard is passed on once the next one is rendered.
        encoder = _png_encoder() if (os.cpu_count() or 1) > 1 else None
        previous = None
        for s in shards:
            files = _shard_files(spec, s, encoder=encoder)
            if previous is not None:
                yield previous[0], _resolved(previous[1])
            previous = (s, files)
        if previous is not None:
            yield previous[0], _resolved(previous[1])
        return
    if _can_fork():
        yield from _run_forked(spec, shards, workers)
        return
    import multiprocessing
    from collections import deque
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

    lp = max(1, (os.cpu_count() or 1) // workers)
    todo = deque(shards)
    # spawn: an EGL context does not survive fork; each worker makes its own, once, for all its shards.
    with ProcessPoolExecutor(
        max_workers=workers - 1, mp_context=multiprocessing.get_context("spawn"), initializer=die_with_parent, initargs=(os.getpid(),)
    ) as pool:
        pending: dict[Any, int] = {}

        def top_up() -> None:
            while todo and len(pending) < 2 * (workers - 1):
                s = todo.popleft()
                pending[pool.submit(render_shard, spec, s, lp)] = s

        top_up()
        try:
            while todo or pending:
                for fut in [f for f in pending if f.done()]:
                    s = pending.pop(fut)
                    yield s, fut.result()
                top_up()
                if todo:
                    s = todo.pop()
                    yield s, render_shard(spec, s, lp)
                elif pending:
                    done, _ = wait(pending, return_when=FIRST_COMPLETED)
                    for fut in done:
                        s = pending.pop(fut)
                        yield s, fut.result()
        finally:  # Ctrl-C or a failed write: drop the queued shards
            pool.shutdown(cancel_futures=True)


def _run_ray(spec: ShardLayout, shards: list[int], workers: int, address: str | None) -> Iterator[tuple[int, dict[str, bytes]]]:
    try:
        import ray
    except ImportError as exc:
        raise DatasetSpecError("--backend ray needs the ray extra: pip install 'pointcog[ray]'") from exc
    started = False
    if not ray.is_initialized():
        if address:
            ray.init(address=address, log_to_driver=False)
        else:
            ray.init(num_cpus=max(1, workers), include_dashboard=False, log_to_driver=False)
        started = True
    try:
        task = ray.remote(num_cpus=1, max_retries=2)(_ray_render_shard)
        pending = [task.remote(spec, s) for s in shards]
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            for ref in done:
                yield ray.get(ref)
    finally:
        if started:
            ray.shutdown()


# --------------------------------------------------------------------------- the run


#: the dataset bar: frames done of all, frames/s and the time left
FRAMES_BAR = "{desc}: {percentage:3.0f}%|{bar}| {n_fmt}/{total_fmt} frames  {rate_noinv_fmt}  ETA {remaining}"


def frames_bar(total: int, enabled: bool = True) -> Any:
    """The run's progress bar on stderr (:func:`pointcog.console.progress_bar`: only on a terminal and when
    ``enabled``): frames written of ``total``, frames/s and ETA."""
    from pointcog.console import progress_bar

    return progress_bar(total=total, desc="dataset", unit=" frames", enabled=enabled, bar_format=FRAMES_BAR)


@dataclass(frozen=True)
class RunResult:
    frames: int
    rendered_frames: int
    kept_shards: int
    rendered_shards: int
    bytes_written: int
    seconds: float


def _clean_temporaries(out: Path) -> None:
    for folder in [out, out / SHARD_DIR, *(out / k for k in FRAME_FILES)]:
        if folder.is_dir():
            for tmp in folder.glob(".*.tmp*"):
                tmp.unlink(missing_ok=True)


def generate(
    spec: ShardLayout,
    out: str | Path,
    *,
    workers: int = 1,
    resume: bool = False,
    backend: str = "local",
    ray_address: str | None = None,
    progress: bool = True,
    on_shard: Callable[[int], None] | None = None,
) -> RunResult:
    """Write (or finish, with ``resume``) the dataset of ``spec`` into ``out``."""
    out = Path(out)
    t0 = time.perf_counter()
    run_path = out / RUN_FILE
    wanted = _json_bytes(spec.to_dict())
    if run_path.exists():
        if not resume:
            raise DatasetSpecError(f"{out} already holds a dataset run; pass --resume to finish or check it, or choose another folder")
        try:
            previous = json.loads(run_path.read_text())
        except (OSError, ValueError):
            previous = None
        if previous != spec.to_dict():
            diff = sorted(k for k in spec.to_dict() if not isinstance(previous, dict) or previous.get(k) != spec.to_dict()[k])
            raise DatasetSpecError(
                f"{run_path}: the run being resumed was made with other settings ({', '.join(diff)}); "
                "use the same arguments or another folder"
            )
    elif out.is_dir() and any(out.iterdir()) and not resume:
        raise DatasetSpecError(f"{out} is not empty; choose an empty or new folder")
    output_folder(out)  # a file there, a read-only or full folder: an OSError naming it, before any rendering
    with _writer_lock(out):
        return _generate_locked(spec, out, wanted, workers, resume, backend, ray_address, progress, on_shard, t0)


@contextlib.contextmanager
def _writer_lock(out: Path) -> Iterator[None]:
    """Hold an exclusive lock on ``out`` while writing it: a second `pointcog dataset` on the same folder (two
    --resume runs, say) gets a DatasetSpecError naming the holder instead of writing over it."""
    try:
        import fcntl
    except ImportError:  # no flock (Windows): no lock
        yield
        return
    path = out / SHARD_DIR / WRITER_LOCK
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "a+", encoding="utf-8") as f:
        try:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            f.seek(0)
            holder = f.read().strip() or "another process"
            raise DatasetSpecError(
                f"{out} is being written by another pointcog dataset ({holder}); wait for it to end or choose another folder"
            ) from None
        f.seek(0)
        f.truncate()
        f.write(f"pid {os.getpid()}")
        f.flush()
        try:
            yield
        finally:
            path.unlink(missing_ok=True)


def _generate_locked(
    spec: ShardLayout,
    out: Path,
    wanted: bytes,
    workers: int,
    resume: bool,
    backend: str,
    ray_address: str | None,
    progress: bool,
    on_shard: Callable[[int], None] | None,
    t0: float,
) -> RunResult:
    """generate()'s writing, under the folder's lock."""
    run_path = out / RUN_FILE
    _clean_temporaries(out)
    (out / MANIFEST_FILE).unlink(missing_ok=True)  # the root manifest exists only for a finished dataset
    atomic_write(run_path, wanted)

    todo = [s for s in range(spec.shards) if not (resume and shard_is_complete(out, spec, s))]
    kept = spec.shards - len(todo)
    rendered = sum(len(spec.shard_scene_range(s)) for s in todo) * spec.views
    if kept:
        logger.info("%s: %d of %d shard(s) already complete, kept; rendering %d frame(s)", out, kept, spec.shards, rendered)
    written = 0
    if backend == "local":
        results = _run_local(spec, todo, workers)
    elif backend == "ray":
        results = _run_ray(spec, todo, workers, ray_address)
    else:
        raise DatasetSpecError(f"unknown backend {backend!r} (choose local or ray)")
    known: dict[int, list[dict[str, Any]]] = {}
    with frames_bar(rendered, enabled=progress and bool(todo)) as bar:
        for shard, files in results:
            known.update(take_annotations(files))
            (out / shard_manifest_path(shard)).unlink(missing_ok=True)
            written += write_shard(out, shard, files)
            bar.update(len(spec.shard_scene_range(shard)) * spec.views)
            if on_shard is not None:
                on_shard(shard)
    written += write_root_files(out, spec, known)
    return RunResult(spec.frames, rendered, kept, len(todo), written, time.perf_counter() - t0)


def write_root_files(out: Path, spec: ShardLayout, known: dict[int, list[dict[str, Any]]] | None = None) -> int:
    """dataset.json and annotations.coco.json (:mod:`sim.data.coco`: every visible instance with its RLE mask) from
    the truth and mask files on disk, then manifest.sha256 (last). ``known``: the annotations of frames this run
    rendered (:func:`take_annotations`, ids from 1), used instead of decoding their masks again."""
    from pointcog.data import read_json, read_manifest, read_png
    from sim.data import coco

    categories = coco.categories()
    known = known or {}

    frames: list[dict[str, Any]] = []
    images: list[dict[str, Any]] = []
    annotations: list[dict[str, Any]] = []
    counts: dict[str, dict[str, int]] = {"band": {}, "requested_band": {}, "gesture": {}, "split": {}, "pointing": {}}
    intrinsics = None
    object_classes: set[str] = set()
    retries: dict[str, int] = {}  # scene index -> retry, for redrawn scenes (see scene_and_views)
    for scene_index in range(spec.scenes):
        for v in range(spec.views):
            index = scene_index * spec.views + v
            t = read_json(out / frame_path("truth", index))
            ds = t["dataset"]
            if v == 0 and ds.get("scene_retry"):
                retries[str(scene_index)] = ds["scene_retry"]
            info = {
                "index": index,
                "scene_index": scene_index,
                "view": v,
                "band": t["band"],
                "requested_band": ds["requested_band"],
                "gesture": t["gesture"],
                "is_pointing": t["is_pointing"],
                "split": ds["split"],
            }
            if "scene_file" in ds:  # scene-file sets (sim.scene.sets): the file each frame comes from
                info["scene_file"] = ds["scene_file"]
                counts.setdefault("scene_file", {})
            frames.append(info)
            for key, value in (
                ("band", str(t["band"])),
                ("requested_band", str(ds["requested_band"])),
                ("gesture", t["gesture"]),
                ("split", ds["split"]),
                ("pointing", "pointing" if t["is_pointing"] else "non-pointing"),
                *((("scene_file", ds["scene_file"]),) if "scene_file" in ds else ()),
            ):
                counts[key][value] = counts[key].get(value, 0) + 1
            intrinsics = intrinsics or t["intrinsics"]
            object_classes.update(o["class"] for o in t["objects"])
            image_id = index + 1
            images.append(
                {
                    "id": image_id,
                    "file_name": frame_path("rgb", index),
                    "width": t["intrinsics"]["width"],
                    "height": t["intrinsics"]["height"],
                    "frame_index": index,
                    "band": t["band"],
                    "split": ds["split"],
                    "gesture": t["gesture"],
                    "is_pointing": t["is_pointing"],
                    "target_id": t.get("target_id"),
                }
            )
            if index in known:
                frame_annotations = known[index]
            else:  # a kept shard's frame: decode its mask
                mask = read_png(out / frame_path("mask", index), 1, np.uint16, (images[-1]["height"], images[-1]["width"]))
                frame_annotations = _frame_coco(mask, t, index)
            annotations += [{**a, "id": a["id"] + len(annotations)} for a in frame_annotations]
    from sim.body.mannequin import GESTURES
    from sim.world.objects import CLASSES

    meta = {
        "format": FORMAT_NAME,
        "schema_version": SCHEMA_VERSION,
        "generator": {"name": GENERATOR, "version": GENERATOR_VERSION},
        **spec.root_meta(retries),
        "intrinsics": intrinsics,
        "classes": {
            "coco": [{"id": c["id"], "name": c["name"]} for c in categories],
            "objects": sorted(CLASSES),
            "objects_present": sorted(object_classes),
            "instance_ids": {**INSTANCE_IDS, "object_base": OBJECT_ID_BASE},
            "gestures": list(GESTURES),
        },
        "splits": {name: fraction for name, fraction in SPLITS},
        "counts": {"frames": len(frames), "scenes": spec.scenes, **counts},
        "frames": frames,
    }
    coco_doc = {
        "info": {"description": spec.coco_description(), "version": str(SCHEMA_VERSION)},
        "images": images,
        "annotations": annotations,
        "categories": categories,
    }
    written = 0
    hashes: dict[str, str] = {}
    for s in range(spec.shards):
        hashes.update(read_manifest(out / shard_manifest_path(s)))
        hashes[shard_manifest_path(s)] = sha256_bytes((out / shard_manifest_path(s)).read_bytes())
    hashes[RUN_FILE] = sha256_bytes((out / RUN_FILE).read_bytes())
    for name, data in ((DATASET_FILE, _json_bytes(meta)), (COCO_FILE, _json_bytes(coco_doc))):
        atomic_write(out / name, data)
        hashes[name] = sha256_bytes(data)
        written += len(data)
    text = manifest_text(hashes)
    atomic_write(out / MANIFEST_FILE, text)
    return written + len(text)


def _plain(value: Any) -> Any:
    """JSON-safe copy of a config (tuples -> lists, None stays)."""
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, (str, int, float, bool)) or value is None:
        return value
    return repr(value)


# --------------------------------------------------------------------------- verify


@dataclass(frozen=True)
class VerifyReport:
    """``dataset verify``: ok, number of frames checked, and every (file, problem) found."""

    ok: bool
    frames: int
    problems: tuple[dict[str, str], ...]

    def to_dict(self) -> dict[str, Any]:
        return {"ok": self.ok, "frames": self.frames, "problems": list(self.problems)}


def verify(root: str | Path) -> VerifyReport:
    """Check hashes, schema, and that every frame's files exist and agree with each other."""
    from pointcog.data import DatasetError, check_header, read_json, read_manifest, read_png, sha256_file
    from pointcog.types import GroundTruth

    root = Path(root)
    problems: list[dict[str, str]] = []

    def problem(rel: str, text: str) -> None:
        problems.append({"file": rel, "problem": text})

    try:
        meta = read_json(root / DATASET_FILE)
        check_header(meta, root / DATASET_FILE)
    except DatasetError as exc:
        problem(DATASET_FILE, exc.problem)
        return VerifyReport(False, 0, tuple(problems))
    try:
        listed = read_manifest(root / MANIFEST_FILE)
    except DatasetError as exc:
        problem(MANIFEST_FILE, "missing file" if not (root / MANIFEST_FILE).exists() else exc.problem)
        listed = {}
    for rel in sorted(listed):
        path = root / rel
        if not path.is_file():
            problem(rel, "missing file (listed in manifest.sha256)")
        elif sha256_file(path) != listed[rel]:
            problem(rel, "SHA-256 does not match manifest.sha256")
    on_disk = {p.relative_to(root).as_posix() for p in root.rglob("*") if p.is_file()} - {MANIFEST_FILE}
    for rel in sorted(on_disk - set(listed)) if listed else ():
        problem(rel, "not listed in manifest.sha256")

    ins = meta["intrinsics"]
    shape = (int(ins["height"]), int(ins["width"]))
    reserved = set(INSTANCE_IDS.values())
    frames = meta["frames"]
    for row in frames:
        index = int(row["index"])
        paths = {kind: frame_path(kind, index) for kind in FRAME_FILES}
        got: dict[str, Any] = {}
        for kind, channels, dtype in (("rgb", 3, np.uint8), ("depth", 1, np.uint16), ("mask", 1, np.uint16)):
            try:
                got[kind] = read_png(root / paths[kind], channels, dtype, shape)
            except DatasetError as exc:
                problem(paths[kind], exc.problem)
        try:
            data = read_json(root / paths["truth"])
            truth = GroundTruth.from_dict(data)
        except DatasetError as exc:
            problem(paths["truth"], exc.problem)
            continue
        except (KeyError, TypeError, ValueError, AttributeError) as exc:
            problem(paths["truth"], f"malformed ground truth: {exc!r}")
            continue
        if truth.frame_index != index:
            problem(paths["truth"], f"frame_index {truth.frame_index} does not match the file name ({index})")
        if data.get("intrinsics") != ins:
            problem(paths["truth"], "intrinsics differ from dataset.json")
        for key in ("band", "gesture", "is_pointing"):
            if data.get(key) != row.get(key):
                problem(paths["truth"], f"{key} {data.get(key)!r} differs from the dataset.json index ({row.get(key)!r})")
        mask = got.get("mask")
        if mask is not None:
            counts = np.bincount(mask.ravel())
            objects = {o.instance_id: o for o in truth.objects}
            known = reserved | set(objects) | {i for b in truth.bystanders for i in b.instance_ids}
            unknown = sorted(int(i) for i in np.flatnonzero(counts) if int(i) not in known)
            if unknown:
                problem(paths["mask"], f"instance ids {unknown} are neither reserved nor objects or bystanders of {paths['truth']}")
            for iid, o in objects.items():
                n = int(counts[iid]) if iid < len(counts) else 0
                if n != o.visible_pixels:
                    problem(paths["mask"], f"object {o.id!r} (id {iid}) has {n} pixels, {paths['truth']} says {o.visible_pixels}")
            for b in truth.bystanders:
                n = sum(int(counts[i]) for i in b.instance_ids if i < len(counts))
                if n != b.visible_pixels:
                    said = f"{paths['truth']} says {b.visible_pixels}"
                    problem(paths["mask"], f"bystander {b.index} (ids {list(b.instance_ids)}) has {n} pixels, {said}")
    return VerifyReport(not problems, len(frames), tuple(problems))
