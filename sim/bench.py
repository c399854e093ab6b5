"""``pointcog bench``: speed figures, every timing a median over repeated runs.

``render.bare_ms`` is a stock pyrender render (its default 4x MSAA, colour and
depth) of a copy of the same scene; ``render.pass_ms`` is our own single pass
(no MSAA, instance ids in alpha); ``render.frame_ms`` adds the Kinect model and
the ground truth to that pass. By default the process and Mesa's llvmpipe rasteriser are pinned to one core
(``--cores 1``), the setting the rendering target is stated for. ``render.*_cpu*`` are the same medians
in process CPU time (every thread of the process): the figures to compare on a core that other work shares.
"""

from __future__ import annotations

import os
import platform
import statistics
import time
from pathlib import Path
from typing import Any


def machine_info(cores_used: int) -> dict[str, Any]:
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {"cores": os.cpu_count(), "cores_used": cores_used, "cpu": cpu, "python": platform.python_version()}


def _pin(cores: int) -> int:
    """Pin this process and llvmpipe to ``cores`` cores (before any GL context exists)."""
    available = sorted(os.sched_getaffinity(0))
    if cores <= 0 or cores >= len(available):
        return len(available)
    os.environ["LP_NUM_THREADS"] = str(cores)
    os.sched_setaffinity(0, set(available[:cores]))
    return cores


def _dataset_runs(spec_kwargs: dict[str, Any], workers: int, repeats: int) -> dict[str, list[float]]:
    """``repeats`` whole ``generate`` runs of one spec into fresh temporary folders: frames/s and bytes/frame."""
    import shutil
    import tempfile

    from sim.data.dataset import DatasetSpec, generate

    spec = DatasetSpec(**spec_kwargs)
    fps, sizes = [], []
    for _ in range(repeats):
        tmp = Path(tempfile.mkdtemp(prefix="pointcog-bench-"))
        try:
            r = generate(spec, tmp / "ds", workers=workers, progress=False)
            fps.append(r.frames / r.seconds)
            sizes.append(sum(p.stat().st_size for p in (tmp / "ds").rglob("*") if p.is_file()) / r.frames)
        finally:
            shutil.rmtree(tmp, ignore_errors=True)
    return {"fps": fps, "sizes": sizes}


def _in_child(code: str, what: str) -> Any:
    """Run ``code`` in a fresh interpreter (in the repository root) and return the JSON it prints after "@@"."""
    import json
    import subprocess
    import sys

    root = Path(__file__).resolve().parent.parent
    done = subprocess.run([sys.executable, "-c", code], cwd=root, capture_output=True, text=True, check=False)
    lines = [ln for ln in done.stdout.splitlines() if ln.startswith("@@")]
    if done.returncode != 0 or not lines:
        raise RuntimeError(f"{what} child failed ({done.returncode}): {done.stderr[-2000:]}")
    return json.loads(lines[-1][2:])


def _cpu_times() -> tuple[int, int] | None:
    """(busy + idle + steal, steal) jiffies of all CPUs since boot from /proc/stat, or None where it is unreadable."""
    try:
        fields = [int(v) for v in Path("/proc/stat").read_text().split("\n", 1)[0].split()[1:9]]
    except (OSError, ValueError, IndexError):
        return None
    return (sum(fields), fields[7]) if len(fields) == 8 else None


def _steal_share(before: tuple[int, int] | None, after: tuple[int, int] | None) -> float | None:
    """The share of the CPUs' time that the hypervisor took (steal) between two :func:`_cpu_times` readings."""
    if before is None or after is None or after[0] <= before[0]:
        return None
    return round((after[1] - before[1]) / (after[0] - before[0]), 3)


def _dataset_runs_in_child(spec_kwargs: dict[str, Any], workers: int, repeats: int) -> dict[str, list[float]]:
    """:func:`_dataset_runs` in a fresh interpreter, as ``pointcog dataset`` runs: a process that has
    rendered nothing yet (so its workers can be forked) and whose core pinning is its own."""
    code = (
        "import json, sys; from sim.bench import _dataset_runs; "
        f"print('@@' + json.dumps(_dataset_runs({spec_kwargs!r}, {workers}, {repeats})))"
    )
    return _in_child(code, "dataset bench")


def _one_core_frame_fps(scene_path: Path, frames: int = 40) -> float:
    """The Kinect frame rate on one core (``render.fps`` of ``pointcog bench --only render``), measured in a
    fresh interpreter (the render bench pins its process to the core)."""
    code = (
        "import json; from pathlib import Path; from sim.bench import _render_bench; "
        f"print('@@' + json.dumps(_render_bench(Path({str(scene_path)!r}), {frames}, 1)['render']['fps']))"
    )
    return float(_in_child(code, "render bench"))


def dataset_bench(scenes: int = 24, repeats: int = 3, seed: int = 12345, scene_path: Path | None = None) -> dict[str, Any]:
    """Dataset throughput at 640x480 with 1 and 2 workers, PNG writing included (median of ``repeats`` runs).

    Each run is a whole ``generate`` (workers' start-up included) into a fresh temporary folder. Each
    worker count runs in its own fresh interpreter (imports done, nothing rendered yet: as
    ``pointcog dataset`` starts), whose first run also pays the driver's EGL context; the median of the
    repeats is reported, every run listed. ``efficiency`` is the frame rate with 2 workers over twice the
    one-core Kinect frame rate of ``scene_path`` (default: the bench's scene, scenes/demo.yaml): the share
    of two cores' rendering rate that a data set gets. The one-core rate is measured right before and right
    after the worker runs and averaged, so a machine whose speed drifts during the bench (by 1.5x here)
    shifts both sides of the ratio alike. ``cpu_steal_workers_N`` is the share of all CPUs' time that a
    virtual machine's hypervisor took during the N-worker runs (/proc/stat; None elsewhere): time no worker got.
    """
    spec = {"scenes": scenes, "seed": seed, "shard_scenes": 2}
    out: dict[str, Any] = {
        "scenes": scenes,
        "views": 1,
        "repeats": repeats,
        "width": 640,
        "height": 480,
        "method": "each worker count in a fresh process, median of the repeats",
    }
    sizes: list[float] = []
    scene = scene_path or Path(__file__).resolve().parent.parent / "scenes" / "demo.yaml"
    one_core_runs = [_one_core_frame_fps(scene)]
    for workers in (1, 2):
        before = _cpu_times()
        r = _dataset_runs_in_child(spec, workers, repeats)
        out[f"cpu_steal_workers_{workers}"] = _steal_share(before, _cpu_times())
        out[f"fps_workers_{workers}"] = round(statistics.median(r["fps"]), 2)
        out[f"fps_workers_{workers}_runs"] = [round(f, 2) for f in r["fps"]]
        sizes += r["sizes"]
    one_core_runs.append(_one_core_frame_fps(scene))
    out["bytes_per_frame"] = int(statistics.median(sizes))
    # The same number of frames as four views of a quarter of the scenes (one build per scene).
    spec4 = {"scenes": max(1, scenes // 4), "seed": seed, "shard_scenes": 1, "views": 4}
    out["views4"] = {"scenes": spec4["scenes"], "views": 4}
    for workers in (1, 2):
        r = _dataset_runs_in_child(spec4, workers, repeats)
        out["views4"][f"fps_workers_{workers}"] = round(statistics.median(r["fps"]), 2)
        out["views4"][f"fps_workers_{workers}_runs"] = [round(f, 2) for f in r["fps"]]
    one_core = statistics.mean(one_core_runs)
    out["one_core_frame_fps"] = round(one_core, 2)
    out["one_core_frame_fps_runs"] = [round(f, 2) for f in one_core_runs]  # before and after the worker runs
    out["efficiency"] = round(out["fps_workers_2"] / (2.0 * one_core), 3)
    out["views4"]["efficiency"] = round(out["views4"]["fps_workers_2"] / (2.0 * one_core), 3)  # one build per 4 frames
    # efficiency = one_worker_share * scaling / 2: what a frame costs beyond the Kinect frame, and how two
    # workers share the machine (2.0 when they do not slow each other down)
    out["one_worker_share"] = round(out["fps_workers_1"] / one_core, 3)
    out["scaling"] = round(out["fps_workers_2"] / out["fps_workers_1"], 3) if out["fps_workers_1"] > 0 else None
    return out


def run_bench(scene_path: Path, frames: int = 40, cores: int = 1, only: str | None = None, dataset_scenes: int = 24) -> dict[str, Any]:
    results: dict[str, Any] = {}
    if only in (None, "dataset"):
        results["dataset"] = dataset_bench(dataset_scenes)
        results["machine"] = machine_info(len(os.sched_getaffinity(0)))
    if only in (None, "render"):
        results.update(_render_bench(scene_path, frames, cores))
    if only in (None, "pipeline"):
        if only == "pipeline":
            results["machine"] = machine_info(_pin(cores))
        results["pipeline"] = _pipeline_bench(scene_path.parent)
    return results


def _pipeline_bench(scenes_dir: Path, repeats: int = 7) -> dict[str, Any]:
    """Median stage times of the perception chain on one Kinect frame of each shipped scene.

    detect/gesture run the shipped ONNX models; segment .. target run ``Pipeline`` with
    ground-truth boxes (so a detector miss does not skip the later stages); descriptor is the
    DSA descriptor of the chosen target's points. ``total_ms`` is the sum of the stage medians.
    """
    import numpy as np

    from pointcog import descriptor
    from pointcog.detect import Detector
    from pointcog.gesture import GestureClassifier
    from pointcog.pipeline import Pipeline
    from sim.scene.spec import load_scene
    from sim.world.simulation import Simulation

    frames = []
    stock_ms: list[float] = []
    for name in ("demo", "close", "mid", "far", "cluttered"):
        with Simulation(load_scene(scenes_dir / f"{name}.yaml")) as sim:
            frames.append(sim.render())
            if name == "demo":
                stock_ms = _stock_render_ms(sim, repeats)
    detector, gesture, pipeline = Detector.load(threads=1), GestureClassifier.load(threads=1), Pipeline()
    stages: dict[str, list[float]] = {}
    for f in frames:
        t = f.truth
        for _ in range(repeats):
            stages.setdefault("detect", []).append(detector.run(f.frame.rgb).ms)
            stages.setdefault("gesture", []).append(gesture.run(f.frame, t.hand_box).ms)
            p = pipeline.perceive(f.frame, t.hand_box, t.human_box)
            for k, v in p.timings_ms.items():
                stages.setdefault(k, []).append(v)
            if p.target_object is not None:
                T = f.frame.T_world_camera
                assert T is not None  # simulated frames carry the odometry pose
                pts = np.asarray(p.target_object.points) @ T[:3, :3].T + T[:3, 3]
                stages.setdefault("descriptor", []).append(descriptor.run(pts, up=np.array([0.0, 0.0, 1.0])).ms)
    stage_ms = {k: round(statistics.median(v), 3) for k, v in stages.items()}
    geometry = round(sum(stage_ms.get(k, 0.0) for k in ("segment", "direction", "objects", "target")), 3)
    stock = statistics.median(stock_ms)
    return {
        "frames": len(frames),
        "repeats": repeats,
        "stage_ms": stage_ms,
        "total_ms": round(sum(stage_ms.values()), 3),
        "geometry_ms": geometry,
        "stock_render_ms": round(stock, 3),
        "geometry_vs_stock_render": round(geometry / stock, 3),
        "direction_ms": _direction_method_ms(frames, repeats),
    }


def _stock_render_ms(sim: Any, repeats: int) -> list[float]:
    """Stock pyrender's render of the simulation's scene from its camera (the bench's reference)."""
    from sim.sensor.render import reference_pyrender

    stock = reference_pyrender(sim.scene.sensor.width, sim.scene.sensor.height)
    stock_scene = sim.renderer.copy_scene(sim.robot.T_world_camera())
    out = []
    for i in range(repeats + 2):
        t0 = time.perf_counter()
        stock.render(stock_scene)
        if i >= 2:  # two warm-up renders
            out.append((time.perf_counter() - t0) * 1e3)
    return out


def _direction_method_ms(frames: list[Any], repeats: int) -> dict[str, float]:
    """Median direction-stage time of each method on the frames' hand segments (true boxes), and of the
    direction net alone (its two views and the onnxruntime call, one thread)."""
    import numpy as np

    from pointcog import direction, direction_net, segment

    out: dict[str, list[float]] = {}
    net = direction_net.shared()
    for f in frames:
        seg = segment.run(f.frame, f.truth.hand_box)
        if not seg.found:
            continue
        assert seg.box is not None  # a found segment has its box
        centre = direction.human_center(f.frame, f.truth.human_box)
        z = float(np.median(seg.points[:, 2]))
        for _ in range(repeats):
            for m in ("finger+", "learned", "fused"):
                out.setdefault(m, []).append(direction.run(seg, centre, direction.DirectionConfig(method=m)).ms)
            t0 = time.perf_counter()
            net.predict(f.frame.rgb, f.frame.depth, f.frame.intrinsics, seg.box, z)
            out.setdefault("net", []).append((time.perf_counter() - t0) * 1e3)
    return {k: round(statistics.median(v), 3) for k, v in out.items()}


def _render_bench(scene_path: Path, frames: int = 40, cores: int = 1) -> dict[str, Any]:
    cores_used = _pin(cores)
    from sim.scene.spec import load_scene
    from sim.sensor.render import reference_pyrender
    from sim.world.simulation import Simulation

    scene = load_scene(scene_path)
    build_ms = []
    # Build twice: the first build pays for the EGL context and shader compilation.
    for _ in range(3):
        t0 = time.perf_counter()
        sim = Simulation(scene)
        build_ms.append((time.perf_counter() - t0) * 1e3)
        if _ < 2:
            sim.render()
            sim.close()
    try:
        for _ in range(3):  # warm-up
            sim.render(0)
        frame_ms, pass_ms, bare_ms, frame_cpu_ms, bare_cpu_ms = [], [], [], [], []
        stages: dict[str, list[float]] = {}
        T = sim.robot.T_world_camera()
        stock = reference_pyrender(scene.sensor.width, scene.sensor.height)
        assert sim.renderer is not None  # open until the finally below
        stock_scene = sim.renderer.copy_scene(T)
        for _ in range(3):
            stock.render(stock_scene)
        for i in range(frames):
            c0, t0 = time.process_time(), time.perf_counter()
            f = sim.render(i)
            frame_ms.append((time.perf_counter() - t0) * 1e3)
            frame_cpu_ms.append((time.process_time() - c0) * 1e3)
            for k, v in f.timings_ms.items():
                stages.setdefault(k, []).append(v)
            t0 = time.perf_counter()
            sim.renderer.render(T)
            pass_ms.append((time.perf_counter() - t0) * 1e3)
            c0, t0 = time.process_time(), time.perf_counter()
            stock.render(stock_scene)
            bare_ms.append((time.perf_counter() - t0) * 1e3)
            bare_cpu_ms.append((time.process_time() - c0) * 1e3)
        triangles = sim.triangles
    finally:
        sim.close()
    frame, bare, one_pass = statistics.median(frame_ms), statistics.median(bare_ms), statistics.median(pass_ms)
    frame_cpu, bare_cpu = statistics.median(frame_cpu_ms), statistics.median(bare_cpu_ms)
    return {
        "machine": machine_info(cores_used),
        "render": {
            "scene": str(scene_path),
            "frames": frames,
            "width": scene.sensor.width,
            "height": scene.sensor.height,
            "frame_ms": round(frame, 3),
            "bare_ms": round(bare, 3),
            "ratio": round(frame / bare, 3),
            "pass_ms": round(one_pass, 3),
            "overhead_vs_pass": round(frame / one_pass - 1.0, 3),
            "fps": round(1000.0 / frame, 2),
            # CPU time of this process (all its threads, llvmpipe's included): on a core shared with other
            # work the wall-clock figures above include the waits, these do not
            "frame_cpu_ms": round(frame_cpu, 3),
            "bare_cpu_ms": round(bare_cpu, 3),
            "ratio_cpu": round(frame_cpu / bare_cpu, 3),
            "fps_cpu": round(1000.0 / frame_cpu, 2),
            "triangles": triangles,
            "build_ms": round(statistics.median(build_ms[1:]), 1),
            "stage_ms": {k: round(statistics.median(v), 3) for k, v in stages.items()},
        },
    }
