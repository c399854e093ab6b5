"""The ``pointcog`` command line.

    pointcog render SCENE.yaml --out DIR     one frame: rgb.png depth.png mask.png truth.json overlay.png
    pointcog check-scene SCENE.yaml ...      validate scene files, report every problem
    pointcog bench [--json] [--only render|dataset|pipeline]   rendering, dataset and pipeline figures (medians)
    pointcog dataset --scenes N --seed S --out DIR [--views K] [--workers W] [--resume] [--backend ray]
    pointcog dataset --from-scenes DIR_OR_FILE... [--seeds S1,S2] [--views K] --out DIR   the same format from scene files
    pointcog dataset verify DIR [--json]      hashes, schema and per-frame consistency
    pointcog eval direction|target --data DIR [--boxes truth|detector] [--json]   stages against ground truth (thesis tables)
    pointcog eval recognition [--suite N|DIR] [--json]   learn by orbit, recognise in new scenes (thesis Tables 4.1-4.4)
    pointcog eval realism --data DIR [--json]   MediaPipe Hands/Pose on the frames (extra `realism`)
    pointcog run SCENE.yaml|DIR [--episodes N] [--out DIR]   closed-loop episodes: JSON records and report.html
    pointcog run ... --bag DIR [--live]      also a ROS 2 bag (MCAP) / a live Foxglove view (extras ros, live)
    pointcog perceive --bag DIR --out DIR    the perception pipeline on a recorded ROS 2 bag
    pointcog export-bag DATASET BAG          a dataset folder's frames as a ROS 2 bag
    pointcog demo [--out DIR]                the shipped demo session (learn, recognise, a new object), no checkout needed
    pointcog --version

It lives in ``sim`` because it drives the simulator; ``pointcog`` never imports ``sim``.
"""

from __future__ import annotations

import argparse
import json
import logging
import signal
import sys
import threading
from collections.abc import Callable
from pathlib import Path
from typing import Any

from pointcog.errors import PointcogError
from sim.resources import resource_path

#: Messages of the library's long jobs (bags, the live view) on stderr: through logging, which main() sets up
#: (pointcog.console), so a progress bar being drawn is redrawn below them.
_log = logging.getLogger(__name__).info

#: The shipped files (package data: they are found the same in a checkout and in an installed package).
DEFAULT_SCENE = resource_path("scenes", "demo.yaml")
DEMO_SESSION = resource_path("scenes", "session")


def _cmd_render(args: argparse.Namespace) -> int:
    from pointcog.files import output_folder
    from sim.scene.spec import SceneError, load_scene
    from sim.sensor.frame_io import write_frame
    from sim.world.simulation import Simulation

    try:
        scene = load_scene(args.scene)
    except SceneError as exc:
        print(exc, file=sys.stderr)
        return 2
    output_folder(args.out)  # before rendering: a file, a read-only or full folder is an OSError naming it (main)
    if args.seed is not None:
        from dataclasses import replace

        scene = replace(scene, seed=args.seed)
    if args.profile is not None:
        from dataclasses import replace

        from sim.scene.spec import SensorSpec

        s = scene.sensor
        scene = replace(scene, sensor=SensorSpec(args.profile, s.width, s.height, s.odometry_noise))
    with Simulation(scene) as sim:
        frame = sim.render()
        paths = write_frame(args.out, frame)
    t = frame.truth
    print(
        f"rendered {scene.source} (seed {scene.seed}, profile {t.sensor_profile}): gesture {t.gesture}, "
        f"hand at {t.hand_distance:.2f} m ({t.band}), target {t.target_id}"
    )
    for name, path in paths.items():
        print(f"  {name:8s} {path}")
    return 0


def _cmd_check_scene(args: argparse.Namespace) -> int:
    from sim.scene.spec import SceneError, load_scene

    bad = 0
    for path in args.scenes:
        try:
            scene = load_scene(path)
        except SceneError as exc:
            bad += 1
            print(f"FAIL {path}: {len(exc.problems)} problem(s)")
            for problem in exc.problems:
                print(f"  {problem}")
        else:
            print(f"ok   {path}: {len(scene.objects)} objects, gesture {scene.human.gesture}, target {scene.human.target}")
    return 1 if bad else 0


def _cmd_dataset(args: argparse.Namespace) -> int:
    from sim.data.dataset import DatasetSpec, generate, verify

    if args.action:
        if args.action[0] != "verify" or len(args.action) != 2:
            print("usage: pointcog dataset verify DIR [--json]  |  pointcog dataset --scenes N --seed S --out DIR ...", file=sys.stderr)
            return 2
        report = verify(args.action[1])
        if args.json:
            print(json.dumps(report.to_dict(), indent=1, sort_keys=True))
        else:
            for p in report.problems:
                print(f"{p['file']}: {p['problem']}")
            print(f"{'ok' if report.ok else 'FAIL'}: {report.frames} frames, {len(report.problems)} problem(s)")
        return 0 if report.ok else 1
    if args.from_scenes:
        return _cmd_dataset_from_scenes(args)
    if args.scenes is None or args.out is None:
        print("pointcog dataset: --scenes and --out are required (or: --from-scenes, or: pointcog dataset verify DIR)", file=sys.stderr)
        return 2
    bands = tuple(b.strip() for b in (args.bands or "close,mid,far").split(",") if b.strip())

    def spec() -> DatasetSpec:
        return DatasetSpec(
            scenes=args.scenes,
            seed=args.seed or 0,
            bands=bands,
            views=args.views,
            shard_scenes=args.shard_scenes,
            profile=args.profile or _preset_profile(args.sampler),
            sampler=args.sampler,
        )

    return _generate_and_report(args, "pointcog dataset", spec, generate)


def _generate_and_report(args: argparse.Namespace, name: str, make_spec: Callable[[], Any], generate: Callable[..., Any]) -> int:
    """Build the spec and write the dataset; a bad spec is one line and exit 2, Ctrl-C keeps the finished shards."""
    from sim.data.dataset import DatasetSpecError

    try:
        result = generate(
            make_spec(),
            args.out,
            workers=args.workers,
            resume=args.resume,
            backend=args.backend,
            ray_address=args.ray_address,
            progress=not (args.quiet or args.json),
        )
    except KeyboardInterrupt:
        raise KeyboardInterrupt(_DATASET_KEPT.format(out=args.out)) from None
    except DatasetSpecError as exc:
        print(f"{name}: {exc}", file=sys.stderr)
        return 2
    return _print_dataset_result(args, result)


#: Ctrl-C during `pointcog dataset` (main prints it): every shard written so far is whole (its manifest last).
_DATASET_KEPT = "interrupted; the shards finished so far are kept in {out}: the same command with --resume finishes it"


def _preset_profile(sampler: str) -> str:
    """The sensor profile a sampler preset asks for ("thesis": kinect-8bit; the others: kinect)."""
    from sim.scene.sampler import SAMPLER_PRESETS

    return SAMPLER_PRESETS[sampler].profile


def _cmd_dataset_from_scenes(args: argparse.Namespace) -> int:
    """pointcog dataset --from-scenes: a curated set from scene files (sim.scene.sets), the same format."""
    from sim.scene.sets import SceneSetSpec, generate_scene_set, read_scene_files

    given = [
        flag
        for flag, value, default in (
            ("--scenes", args.scenes, None),
            ("--seed", args.seed, None),
            ("--bands", args.bands, None),
            ("--sampler", args.sampler, "default"),
        )
        if value != default
    ]
    if given or args.out is None:
        why = f"{', '.join(given)} do(es) not apply (the scene files say it; use --seeds)" if given else "--out is required"
        print(f"pointcog dataset --from-scenes: {why}", file=sys.stderr)
        return 2
    try:
        seeds = tuple(int(s) for s in args.seeds.split(",") if s.strip()) if args.seeds else ()
    except ValueError:
        print(f"pointcog dataset --from-scenes: --seeds wants integers separated by commas, got {args.seeds!r}", file=sys.stderr)
        return 2

    def spec() -> SceneSetSpec:
        files = read_scene_files(args.from_scenes)
        return SceneSetSpec(files, seeds=seeds, views=args.views, shard_scenes=args.shard_scenes, profile=args.profile)

    return _generate_and_report(args, "pointcog dataset --from-scenes", spec, generate_scene_set)


def _print_dataset_result(args: argparse.Namespace, result: Any) -> int:
    summary = {
        "out": str(args.out),
        "frames": result.frames,
        "rendered_frames": result.rendered_frames,
        "kept_shards": result.kept_shards,
        "rendered_shards": result.rendered_shards,
        "bytes_written": result.bytes_written,
        "seconds": round(result.seconds, 3),
    }
    if args.json:
        print(json.dumps(summary, indent=1, sort_keys=True))
    else:
        print(
            f"wrote {args.out}: {result.frames} frames ({result.rendered_frames} rendered, {result.kept_shards} shard(s) kept) "
            f"in {result.seconds:.1f} s"
        )
    return 0


def _cmd_run(args: argparse.Namespace) -> int:
    """pointcog run: the closed loop on scene files (sim.loop.episode), report in --out."""
    from sim.loop.episode import RunConfig, RunError, run_session

    try:
        observers = []
        if args.bag is not None or args.live:
            from sim.data.bag import ros_observer

            observers.append(
                ros_observer(
                    args.bag, args.live_port if args.live else None, log=_log, live_wait_s=args.live_wait, compress=args.bag_compress
                )
            )
        summary = run_session(
            args.scenes,
            args.out,
            RunConfig(boxes=args.boxes, seed=args.seed, n_views=args.views),
            episodes=args.episodes,
            record=args.record,
            memory=args.memory,
            observers=observers,
            progress=not args.json,
        )
    except RunError as exc:
        print(f"pointcog run: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as exc:  # run_session wrote the partial summary and the memory
        print(f"pointcog run: {str(exc) or 'interrupted'}", file=sys.stderr)
        return 130
    if args.json:
        print(json.dumps(summary, indent=1, sort_keys=True))
    ep = summary["decisions"]["episode"]
    print(
        f"{summary['episodes']} episode(s), {ep['right']} right, {ep['wrong']} wrong, in {summary['timings']['total_s']:.0f} s; "
        f"report: {summary['report']}"
        + (f"; Rerun recording: {args.record}" if args.record else "")
        + (f"; ROS 2 bag: {args.bag}" if args.bag else ""),
        file=sys.stderr,
    )
    return 0


def _cmd_export_bag(args: argparse.Namespace) -> int:
    """pointcog export-bag DATASET BAG: a dataset folder's frames as a ROS 2 bag (sim.data.bag)."""
    from pointcog.files import output_folder
    from sim.data.bag import export_dataset
    from sim.loop.episode import RunError

    output_folder(Path(args.bag).parent, "the bag's folder")  # the bag itself must not exist yet (rosbag2)
    try:
        result = export_dataset(args.dataset, args.bag, log=_log, compress=args.compress)
    except RunError as exc:
        print(f"pointcog export-bag: {exc}", file=sys.stderr)
        return 2
    print(f"{result['frames']} frame(s) of {args.dataset} in the ROS 2 bag {args.bag}", file=sys.stderr)
    return 0


def _cmd_perceive(args: argparse.Namespace) -> int:
    """pointcog perceive --bag: the perception pipeline on a recorded ROS 2 bag (pointcog.bag; no sim)."""
    from pointcog.bag import BagError, BagTopics, PerceiveConfig, perceive_bag
    from pointcog.files import output_folder

    output_folder(args.out)  # before reading the bag: a file, a read-only or full folder is an OSError naming it (main)
    try:
        config = PerceiveConfig(
            topics=BagTopics(args.color_topic, args.depth_topic, args.info_topic),
            fixed_frame=args.fixed_frame,
            max_dt_s=args.max_dt,
            limit=args.limit,
            gesture=not args.no_gesture,
            memory=args.memory,
        )
        summary = perceive_bag(args.bag, args.out, config, log=_log)
    except BagError as exc:
        print(f"pointcog perceive: {exc}", file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps(summary, indent=1, sort_keys=True))
    print(
        f"{summary['frames']} frame(s) perceived, answers {summary['answers']}, in {summary['timings']['total_s']:.1f} s; "
        f"records in {args.out}/frames, summary {args.out}/summary.json",
        file=sys.stderr,
    )
    return 0


def _cmd_demo(args: argparse.Namespace) -> int:
    """pointcog demo: ``pointcog run`` on the shipped session (scenes/session, installed with the package)."""
    run = build_parser().parse_args(["run", str(DEMO_SESSION), "--out", args.out] + (["--json"] if args.json else []))
    return _cmd_run(run)  # run's own defaults: the shipped detector, 20 views, the scenes' seeds


def _cmd_bench(args: argparse.Namespace) -> int:
    from sim.bench import run_bench

    results = (
        {}
        if args.only == "env"
        else run_bench(
            scene_path=Path(args.scene), frames=args.frames, cores=args.cores, only=args.only, dataset_scenes=args.dataset_scenes
        )
    )
    if args.only in (None, "env"):
        from sim.bench import _pin, machine_info
        from sim.envs.bench_env import env_bench

        if args.only == "env":
            results["machine"] = machine_info(_pin(args.cores))
        results["env"] = env_bench(args.env_resets)
    if args.json:
        print(json.dumps(results, indent=1, sort_keys=True))
        return 0
    if "dataset" in results:
        d = results["dataset"]
        print(
            f"dataset ({d['width']}x{d['height']}, {d['scenes']} scenes, views {d['views']}, PNG writing included, "
            f"median of {d['repeats']}): {d['fps_workers_1']:.1f} frames/s with 1 worker, "
            f"{d['fps_workers_2']:.1f} with 2; {d['bytes_per_frame'] / 1e3:.0f} kB per frame"
        )
        print(
            f"dataset efficiency {d['efficiency']:.3f} (2 workers over twice the one-core Kinect frame rate, "
            f"{d['one_core_frame_fps']:.1f} frames/s, the mean of {' and '.join(f'{f:.1f}' for f in d['one_core_frame_fps_runs'])} "
            f"before and after the worker runs) = one worker's share {d['one_worker_share']:.3f} x scaling {d['scaling']} / 2"
        )
        v4 = d["views4"]
        print(
            f"  with 4 views a scene ({v4['scenes']} scenes): {v4['fps_workers_1']:.1f} frames/s with 1 worker, "
            f"{v4['fps_workers_2']:.1f} with 2, efficiency {v4['efficiency']:.3f}"
        )
        if d.get("cpu_steal_workers_2") is not None:
            print(
                f"hypervisor steal during the runs: {100 * d['cpu_steal_workers_1']:.0f} % of the CPUs' time with 1 worker, "
                f"{100 * d['cpu_steal_workers_2']:.0f} % with 2"
            )
    if "render" in results:
        r = results["render"]
        print(f"machine: {results['machine']['cpu']} ({results['machine']['cores_used']} of {results['machine']['cores']} cores)")
        print(f"scene {args.scene}: {r['triangles']} triangles, build {r['build_ms']:.0f} ms")
        print(f"kinect frame (render + sensor + truth): {r['frame_ms']:.1f} ms median -> {r['fps']:.1f} frames/s")
        print(
            f"our render pass (colour, depth, ids):   {r['pass_ms']:.1f} ms median (sensor + truth add {100 * r['overhead_vs_pass']:.0f}%)"
        )
        print(f"bare stock pyrender colour+depth:       {r['bare_ms']:.1f} ms median")
        print(f"ratio frame / bare: {r['ratio']:.2f}   (stages: " + ", ".join(f"{k} {v:.1f} ms" for k, v in r["stage_ms"].items()) + ")")
    if "pipeline" in results:
        pl = results["pipeline"]
        print(
            f"pipeline on {pl['frames']} scene frames (medians): "
            + ", ".join(f"{k} {v:.1f} ms" for k, v in pl["stage_ms"].items())
            + f"; geometry chain {pl['geometry_ms']:.1f} ms, total {pl['total_ms']:.1f} ms; stock pyrender's render of the "
            f"demo scene {pl['stock_render_ms']:.1f} ms (geometry chain / stock render {pl['geometry_vs_stock_render']:.2f})"
        )
        print(
            "direction stage by method (ms, medians): "
            + ", ".join(f"{k} {v:.2f}" for k, v in pl["direction_ms"].items())
            + " (net: the direction net's two views and its onnxruntime call, one thread)"
        )
    if "env" in results:
        e, m = results["env"], results["env"]["memory"]
        print(
            f"env PointAndLearn-v0 (on {results['machine']['cores_used']} core(s)): {e['steps_per_s_320']:.1f} steps/s at 320x240, "
            f"{e['steps_per_s_640']:.1f} at 640x480; {m['resets']} resets: resident memory +{m['reset_rss_growth_mb']:.1f} MB "
            f"({m['reset_ms_median']:.0f} ms per reset)"
        )
    return 0


def _print_direction_table(summary: dict) -> None:
    boxes = "detected boxes" if summary.get("boxes") == "detector" else "ground-truth boxes"
    print(f"pointing direction on {summary['n']} pointing frames ({boxes}); thesis Table 2.7 layout")
    print(f"{'method':34s} {'band':6s} {'n':>5s} {'mean':>7s} {'<10':>7s} {'<20':>7s} {'<30':>7s} {'fail':>5s}")

    def row(name: str, band: str, e: dict) -> None:
        mean = "-" if e["mean_deg"] is None else f"{e['mean_deg']:.2f}"
        shares = ["-" if e[k] is None else f"{100 * e[k]:.1f}%" for k in ("under_10", "under_20", "under_30")]
        print(f"{name:34s} {band:6s} {e['n']:5d} {mean:>7s} {shares[0]:>7s} {shares[1]:>7s} {shares[2]:>7s} {e['failures']:5d}")

    for name, e in summary["methods"].items():
        row(name, "all", e)
        for band, b in e["bands"].items():
            row("", band, b)
    if "sweep" in summary:
        print("thesis parameter sweep (Table 2.8), (N1, sigma1), (N2, sigma2):")
        for name, e in summary["sweep"].items():
            row(name, "all", e)


def _write_plots(args: argparse.Namespace, draw: Any) -> None:
    """--plots DIR: draw the figures (``draw(folder)``, pointcog.plots) and print their paths (after the tables)."""
    if not args.plots:
        return
    paths = _draw_whole(draw, Path(args.plots))
    stream = sys.stderr if args.json else sys.stdout
    print(f"plots: {len(paths)} file(s) in {args.plots}", file=stream)
    for p in paths:
        print(f"  {p}", file=stream)


def _draw_whole(draw: Any, folder: Path) -> list[Path]:
    """``draw(folder)``'s files, drawn in a temporary folder inside ``folder`` and moved in once all are written: a full
    disk leaves no truncated figure, and the OSError names ``folder``."""
    import shutil
    import tempfile

    tmp = Path(tempfile.mkdtemp(prefix=".plots-", dir=folder))
    try:
        drawn = draw(tmp)
        paths = [folder / p.relative_to(tmp) for p in drawn]
        for src, dst in zip(drawn, paths):
            src.replace(dst)
    except OSError as exc:
        raise OSError(exc.errno, f"--plots cannot be written: {exc.strerror or exc}", str(folder)) from None
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return paths


def _cmd_eval_recognition(args: argparse.Namespace) -> int:
    from pointcog import plots
    from pointcog.recognition_eval import format_tables
    from sim.eval.recognition import collect, evaluate_suite
    from sim.scene.recognition import build_suite, load_suite, save_suite

    spec = str(args.suite)
    if spec.isdigit() and int(spec) < 1:
        print(f"pointcog eval recognition: --suite {spec}: give at least 1 scene per class, or a suite folder", file=sys.stderr)
        return 2
    if spec.isdigit():
        suite = build_suite(int(spec), seed=args.seed)
    elif Path(spec).is_dir():
        try:
            suite = load_suite(spec)
        except (OSError, ValueError, KeyError) as exc:
            print(f"pointcog eval recognition: {exc}", file=sys.stderr)
            return 2
    else:
        print(f"pointcog eval recognition: --suite must be a number of scenes per class or a suite folder, got {spec!r}", file=sys.stderr)
        return 2
    if args.write_suite:
        save_suite(suite, args.write_suite)
    collected = collect(suite, cache=args.cache or None, n_views=args.views, progress=not args.json)
    out = Path(args.out) if args.out else None
    res = evaluate_suite(
        suite,
        collected,
        descriptors=tuple(args.descriptor or ("dsa", "d2", "dsa+d2")),
        modes=tuple(args.mode or ("one-leaf", "sub-class")),
        out=out,
        memories=tuple(args.memory or ("thesis", "ours")),
        open_ended_threshold=args.threshold,
    )
    if out:
        from pointcog.files import atomic_write

        atomic_write(out / "recognition.json", json.dumps(res, indent=1, sort_keys=True, default=float).encode())
    if args.json:
        print(json.dumps(res, indent=1, sort_keys=True, default=float))
        _write_plots(args, lambda d: plots.recognition_figures(res, d))
        return 0
    m = res["suite"]
    print(
        f"recognition suite: {len(m['learned_classes'])} classes learned by orbit ({args.views} views), "
        f"unknown classes {', '.join(m['unknown_classes'])}; episodes {m['episodes']}; "
        f"target found correctly {m['target_found_correct']}"
    )
    pct = lambda v: "-" if v is None else f"{100 * v:.1f}%"  # noqa: E731
    rows = []
    for mem_name, mres in res["memories"].items():
        for mode, by in mres["modes"].items():
            for method, r in by.items():
                print(format_tables(r, f"== memory {mem_name}, {mode}, {method}"))
                oe = r["open_ended"]
                rows.append(
                    f"{mem_name:7s} {mode:9s} {method:7s} {pct(r['validation_acc']):>7s} {pct(r['recognition_acc']):>7s} "
                    f"{pct(r['recognition_found_acc']):>7s} {pct(r['cross_instance_acc']):>7s} "
                    f"{pct(r['unknown_rejection']):>7s} {pct(r['cv3_acc']):>7s} {oe['classes_learned']:>3d}/"
                    f"{pct(oe['global_acc']):<6s} {r['per_object_ms']:6.2f} {r['learn_ms_max']:6.0f}"
                )
    print(
        "\nsummary (recognition: same instance in new scenes; found: the pointed object found correctly; "
        "cross: new instances; open-ended: classes learned / global accuracy)"
    )
    print(
        f"{'memory':7s} {'mode':9s} {'desc':7s} {'valid':>7s} {'recog':>7s} {'found':>7s} {'cross':>7s} {'unknown':>7s} "
        f"{'cv3':>7s} {'open-ended':>10s} {'ms/obj':>6s} {'learn':>6s}"
    )
    print("\n".join(rows))
    if out:
        print(f"memory trees and recognition.json in {out}")
    _write_plots(args, lambda d: plots.recognition_figures(res, d))
    return 0


def _check_eval_outputs(args: argparse.Namespace) -> None:
    """The folders eval writes (--out, --failures, --plots, --write-suite, --cache), checked before the work:
    a file in their place or a read-only folder is an OSError naming it (main prints one line)."""
    from pointcog.files import output_folder

    for option in ("out", "failures", "plots", "write_suite", "cache"):
        if getattr(args, option, None):
            output_folder(getattr(args, option), "--" + option.replace("_", "-"))


def _cmd_eval(args: argparse.Namespace) -> int:
    _check_eval_outputs(args)
    if args.what == "recognition":
        return _cmd_eval_recognition(args)
    if args.data is None:
        print(f"pointcog eval {args.what}: --data is required", file=sys.stderr)
        return 2
    if args.what in ("detect", "gesture"):
        return _cmd_eval_models(args)
    if args.what == "realism":
        return _cmd_eval_realism(args)
    from pointcog import evaluation, plots
    from pointcog.data import Dataset, DatasetError

    try:
        data = Dataset(args.data, is_pointing=True, split=args.split)
        samples = list(_frames_bar(data[: args.limit] if args.limit else data, args, f"reading {args.data}"))
    except (DatasetError, OSError) as exc:
        print(f"pointcog eval: {exc}", file=sys.stderr)
        return 2
    detector = None
    if args.boxes == "detector":
        from pointcog.detect import Detector
        from pointcog.models import ModelError

        try:
            detector = Detector.load(args.models, config=_detector_config(args), threads=args.threads)
        except ModelError as exc:
            print(f"pointcog eval: {exc}", file=sys.stderr)
            return 2
    if args.what == "direction":
        methods = tuple(m for arg in args.method for m in arg.split(",") if m) if args.method else None
        known = evaluation.direction_stage.METHODS + evaluation.direction_stage.EXTRA_METHODS
        unknown = [m for m in methods or () if m not in known]
        if unknown:
            print(f"pointcog eval direction: unknown --method {', '.join(unknown)} (choose from {', '.join(known)})", file=sys.stderr)
            return 2
        from pointcog.models import ModelError

        try:
            summary, records = evaluation.eval_direction(
                _frames_bar(samples, args), methods or evaluation.direction_stage.METHODS, sweep=args.sweep, detector=detector
            )
        except ModelError as exc:
            print(f"pointcog eval direction: {exc} (or leave out --method learned/fused)", file=sys.stderr)
            return 2
        if args.failures:
            by_index = {s.index: s for s in samples}
            for m in summary["methods"]:
                evaluation.write_direction_failures(by_index, records, m, Path(args.failures))
        if args.json:
            print(json.dumps(summary, indent=1, sort_keys=True))
        else:
            _print_direction_table(summary)
        _write_plots(args, lambda d: plots.direction_figures(records, summary, d, evaluation.THRESHOLDS_DEG))
        return 0
    direction_method = args.method[0] if args.method else None
    results = [
        evaluation.eval_target(
            _frames_bar(samples, args, f"eval target ({r} ray)"), ray=r, detector=detector, direction_method=direction_method
        )
        for r in (("estimated", "truth") if args.ray == "both" else (args.ray,))
    ]
    if args.json:
        print(json.dumps(results[0] if len(results) == 1 else {"runs": results}, indent=1, sort_keys=True))
    else:
        for res in results:
            how = f" of {res['direction_method']}" if res["direction_method"] else ""
            print(
                f"target selection with the {res['ray']} ray{how} ({res['boxes']} boxes) on {res['n']} pointing frames "
                "whose target is visible "
                f"({res['target_not_visible']} left out: target under {res['min_target_pixels']} px; "
                f"no ray: {res['no_ray']}, no candidates: {res['no_candidates']}); thesis Tables 3.1-3.2 layout"
            )
            for m, e in res["methods"].items():
                print(f"  {m:10s} success {100 * (e['success'] or 0):.1f}%  (n = {e['n']})")
    _write_plots(args, lambda d: plots.target_figure(results, d))
    return 0


def _frames_bar(frames: Any, args: argparse.Namespace, desc: str | None = None) -> Any:
    """``frames`` (a dataset or a list of its samples) under a progress bar on stderr (a terminal only; none with
    --json), named ``desc`` (default: the command)."""
    from pointcog.console import progress_bar

    return progress_bar(frames, desc=desc or f"eval {args.what}", unit="frame", enabled=not args.json, leave=False)


def _cmd_eval_models(args: argparse.Namespace) -> int:
    """pointcog eval detect|gesture: the ONNX models against a dataset's ground truth."""
    from pointcog.data import Dataset, DatasetError
    from pointcog.models import ModelError

    try:
        data = Dataset(args.data, split=args.split)
        if args.what == "detect":
            from pointcog.detect import Detector, evaluate

            detector = Detector.load(args.models, config=_detector_config(args), threads=args.threads)
        else:
            from pointcog.gesture import GestureClassifier
            from pointcog.gesture import evaluate as evaluate_gesture

            classifier = GestureClassifier.load(args.models, threads=args.threads)
    except (DatasetError, ModelError, OSError) as exc:
        print(f"pointcog eval: {exc}", file=sys.stderr)
        return 2
    samples = _frames_bar(data[: args.limit] if args.limit else data, args)
    if args.what == "detect":
        from pointcog import plots

        res = evaluate(samples, detector, curves=bool(args.plots))
        curves = {**res, "pr50": res.pop("pr50", None)}
        if args.json:
            print(json.dumps(res, indent=1, sort_keys=True))
            _write_plots(args, lambda d: plots.detection_figure(curves, d))
            return 0
        pct = lambda v: "-" if v is None else f"{100 * v:.1f}%"  # noqa: E731
        print(f"detection on {res['n_frames']} frames of {args.data}: COCO AP at IoU 0.5 (pycocotools)")
        ignored = res["ap50_other_hand_ignored"]
        print(f"  {'band':6s} {'n':>5s} {'hand':>7s} {'human':>7s} {'hand*':>7s}")
        print(
            f"  {'all':6s} {res['n_frames']:5d} {pct(res['ap50']['hand']):>7s} {pct(res['ap50']['human']):>7s} {pct(ignored['hand']):>7s}"
        )
        for band, e in res["ap50_by_band"].items():
            print(f"  {band:6s} {e['n']:5d} {pct(e['hand']):>7s} {pct(e['human']):>7s} {pct(ignored.get(band)):>7s}")
        print(
            f"  recall at IoU 0.5 (any box, the ceiling of AP50): hand {pct(res['recall50']['hand'])}, "
            f"human {pct(res['recall50']['human'])}"
        )
        print(
            f"  hand*: the person's other hand (visible in {res['frames_with_other_hand']} frames) is an ignore region, "
            "not a false positive"
        )
        print(f"  {res['ms_per_frame']:.2f} ms per frame (median, p90 {res['ms_p90']:.2f}; {res['threads']} onnxruntime thread(s))")
        _write_plots(args, lambda d: plots.detection_figure(curves, d))
        return 0
    res = evaluate_gesture(samples, classifier)
    if args.json:
        print(json.dumps(res, indent=1, sort_keys=True))
        return 0
    print(f"pointing gesture classification on ground-truth hand boxes of {args.data}; thesis Table 2.5 layout")
    print(f"{'Data':12s} {'# Pointing':>11s} {'Accuracy':>9s} {'# Non-Pointing':>15s} {'Accuracy':>9s} {'# Total':>8s} {'Accuracy':>9s}")
    names = {"train": "Training", "val": "Validation", "test": "Test"}
    f = lambda v: "-" if v is None else f"{100 * v:.1f}%"  # noqa: E731
    for split, e in res["splits"].items():
        print(
            f"{names[split]:12s} {e['n_pointing']:11d} {f(e['pointing_acc']):>9s} {e['n_non_pointing']:15d} "
            f"{f(e['non_pointing_acc']):>9s} {e['n']:8d} {f(e['total_acc']):>9s}"
        )
    print(f"pointing when P(pointing) >= {res['threshold']:g}")
    if res["ms_per_crop"] is not None:
        print(f"{res['ms_per_crop']:.3f} ms per crop (median, crop + onnxruntime, {args.threads} thread(s))")
    return 0


def _cmd_eval_realism(args: argparse.Namespace) -> int:
    """pointcog eval realism: MediaPipe's bundled Hands, Pose and Holistic on a dataset (pointcog.realism; extra `realism`)."""
    from pointcog import realism
    from pointcog.data import Dataset, DatasetError

    try:
        data = Dataset(args.data, split=args.split)
        models = realism.MediaPipeModels()
    except (DatasetError, OSError, realism.RealismUnavailable) as exc:
        print(f"pointcog eval realism: {exc}", file=sys.stderr)
        return 2
    with models:
        report, _ = realism.evaluate(_frames_bar(data[: args.limit] if args.limit else data, args), models)
    print(json.dumps(report.to_dict(), indent=1, sort_keys=True) if args.json else realism.format_report(report, args.data))
    return 0


def _at_least(minimum: int, noun: str, maximum: int | None = None) -> Callable[[str], int]:
    """An argparse type: ``noun`` (a whole number) no smaller than ``minimum`` (and, given, no larger than
    ``maximum``: counts that would otherwise exhaust memory or run for ever before any output)."""
    bounds = f">= {minimum}" if maximum is None else f"from {minimum} to {maximum}"

    def parse(text: str) -> int:
        try:
            n = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"wants {noun} {bounds}, got {text[:40]!r}") from None
        if n < minimum or (maximum is not None and n > maximum):
            raise argparse.ArgumentTypeError(f"wants {noun} {bounds}, got {n}")
        return n

    return parse


_workers = _at_least(1, "a whole number of worker processes")  # --workers
_seed = _at_least(0, "a whole number")  # --seed: every random choice derives from it
_positive = _at_least(1, "a whole number")  # counts such as bench --frames
_scenes = _at_least(1, "a whole number of scenes", 1_000_000)  # dataset --scenes
_views = _at_least(1, "a whole number of views", 1000)  # dataset --views: each scene's views are drawn up front
_orbit_views = _at_least(2, "a whole number of views", 200)  # eval recognition --views (LearningConfig.n_views)


def _share(text: str) -> float:
    """A share in [0, 1] (argparse type)."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"wants a number in [0, 1], got {text!r}") from None
    if not 0.0 <= v <= 1.0:
        raise argparse.ArgumentTypeError(f"wants a number in [0, 1], got {text!r}")
    return v


def _gain_range(text: str) -> tuple[float, float]:
    try:
        lo, hi = (float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"--skin-gain wants LO,HI (two numbers), got {text!r}") from None
    if not (0 < lo <= hi < float("inf")):
        raise argparse.ArgumentTypeError(f"--skin-gain wants 0 < LO <= HI, got {text!r}")
    return lo, hi


def _train_models(args: argparse.Namespace, out: Path) -> dict[str, Any]:
    """Run the training ``args.what`` asks for; {model name: its training record}."""
    if args.what == "detector":
        from pointcog.train.detector import train

        return train(
            args.data,
            str(out),
            epochs=args.epochs or 14,
            seed=args.seed,
            only=args.only,
            threads=args.threads,
            init=args.init,
            lr=args.lr or 4e-3,
            hand_input=args.hand_input,
            hand_window=args.hand_window,
            sat_max=args.sat_max,
            hue_deg=args.hue_deg,
            skin=args.skin_gain,
            hand_head=args.hand_head,
            groups=args.human_groups,
        )
    if args.what == "refiner":
        from pointcog.train.refine import train as train_refiner

        return {
            f"{args.kind}_refine{'_rgbd' if args.depth else ''}": train_refiner(
                args.data,
                str(out),
                epochs=args.epochs or 12,
                seed=args.seed,
                threads=args.threads,
                lr=args.lr or 3e-3,
                models_dir=args.models,
                skin=args.skin_gain,
                kind=args.kind,
                side=args.refine_input,
                init=args.init,
                depth=args.depth,
            )
        }
    if args.what == "direction":
        from pointcog.train.direction import train as train_direction

        return {
            "direction": train_direction(
                args.data,
                str(out),
                epochs=args.epochs or 30,
                seed=args.seed,
                threads=args.threads,
                lr=args.lr or 3e-3,
                variants=args.variants,
                calibration=args.calibration,
            )
        }
    from pointcog.train.gesture import train as train_gesture

    return {
        "gesture": train_gesture(
            args.data,
            str(out),
            epochs=args.epochs or 40,
            seed=args.seed,
            threads=args.threads,
            lr=args.lr or 3e-3,
            init=args.init,
            depth=args.depth,
        )
    }


def _cmd_train(args: argparse.Namespace) -> int:
    """pointcog train detector|refiner|gesture|direction: torch on the CPU, ONNX out, manifest.json updated."""
    import time

    from pointcog.files import output_folder

    output_folder(args.out)  # before loading data or torch (main turns the OSError into one line)
    try:
        import torch  # noqa: F401
    except ImportError:
        print("pointcog train: needs torch: pip install 'pointcog[train]' (torch==2.13.0, onnxscript)", file=sys.stderr)
        return 2
    from pointcog import models

    out = Path(args.out)
    t0 = time.perf_counter()
    from pointcog.data import DatasetError

    try:
        info = _train_models(args, out)
    except (DatasetError, OSError, ValueError) as exc:
        print(f"pointcog train {args.what}: {exc}", file=sys.stderr)
        return 2
    cmd = f"pointcog train {args.what} --data {args.data} --out {args.out} --seed {args.seed}"
    cmd += (f" --epochs {args.epochs}" if args.epochs else "") + (f" --only {args.only}" if args.only else "")
    cmd += (f" --init {args.init}" if args.init else "") + (f" --lr {args.lr}" if args.lr else "")
    cmd += f" --models {args.models}" if args.what == "refiner" and args.models else ""
    cmd += f" --kind {args.kind}" if args.what == "refiner" and args.kind != "hand" else ""
    cmd += f" --refine-input {args.refine_input}" if args.what == "refiner" and args.refine_input != 64 else ""
    cmd += f" --threads {args.threads}" if args.threads != 1 else ""
    if args.what == "direction":
        cmd += (f" --variants {args.variants}" if args.variants != 4 else "") + (
            f" --calibration {args.calibration}" if args.calibration else ""
        )
    if args.what == "detector" and args.only != "human":
        cmd += f" --hand-input {args.hand_input} --hand-window {args.hand_window}"
        cmd += f" --hand-head {args.hand_head}" if args.hand_head != "conv" else ""
    if args.what == "detector":
        cmd += (f" --sat-max {args.sat_max}" if args.sat_max else "") + (f" --hue-deg {args.hue_deg}" if args.hue_deg else "")
        cmd += f" --human-groups {args.human_groups:g}" if args.human_groups and args.only != "hand" else ""
    if args.what in ("detector", "refiner") and args.skin_gain:
        cmd += f" --skin-gain {args.skin_gain[0]:g},{args.skin_gain[1]:g}"
    cmd += " --depth" if args.what in ("gesture", "refiner") and args.depth else ""
    entries = {}
    for name, meta in info.items():
        e = models.entry(name, out / models.MODELS[name][0])
        calibration = meta.pop("calibration", None)
        e["training"] = {**meta, "command": cmd}
        if calibration is not None:
            e["calibration"] = calibration
        entries[name] = e
    models.update_manifest(out, {"models": entries})
    print(
        f"trained {', '.join(info)} in {time.perf_counter() - t0:.0f} s; wrote {', '.join(e['file'] for e in entries.values())} "
        f"and {out / models.MANIFEST}"
    )
    return 0


def _cmd_export_body(args: argparse.Namespace) -> int:
    """pointcog export-body: rebuild the body rig asset from Anny (the bodies extra) and its manifest entry."""
    from pointcog.files import output_folder
    from sim.body import export

    output_folder(args.out)
    try:
        entry = export.export(Path(args.out), args.topology, samples=args.samples, seed=args.seed)
    except ImportError as exc:
        print(f"pointcog export-body: {exc}", file=sys.stderr)
        return 2
    manifest = export.write_manifest(Path(args.out), [entry])
    print(
        f"wrote {Path(args.out) / entry['file']} ({entry['bytes'] / 1e6:.1f} MB, {entry['vertices']} vertices, "
        f"shape rank {entry['shape_rank']}) and {manifest}"
    )
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="pointcog", description="pointcog: a testbed for robots that learn objects from pointing")
    parser.add_argument("--version", action="version", version=f"pointcog {_version()}")
    parser.add_argument(
        "--debug", action="store_true", help="show the traceback of an error on bad input (default: one line naming what to change)"
    )
    sub = parser.add_subparsers(dest="command", required=True)
    _add_render(sub)
    _add_check_scene(sub)
    _add_bench(sub)
    _add_dataset(sub)
    _add_eval(sub)
    _add_run(sub)
    _add_export_bag(sub)
    _add_perceive(sub)
    _add_demo(sub)
    _add_train(sub)
    _add_export_body(sub)
    return parser


def _add_render(sub: Any) -> None:
    """``pointcog render``: its arguments."""
    p = sub.add_parser("render", help="render one frame of a scene with its ground truth")
    p.add_argument("scene", help="scene file (YAML)")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--seed", type=_seed, default=None, help="override the scene's seed")
    p.add_argument("--profile", choices=("clean", "kinect", "kinect-8bit", "kinect-look"), default=None, help="override the sensor profile")
    p.set_defaults(func=_cmd_render)


def _add_check_scene(sub: Any) -> None:
    """``pointcog check-scene``: its arguments."""
    p = sub.add_parser("check-scene", help="validate scene files")
    p.add_argument("scenes", nargs="+")
    p.set_defaults(func=_cmd_check_scene)


def _add_bench(sub: Any) -> None:
    """``pointcog bench``: its arguments."""
    p = sub.add_parser("bench", help="measure rendering speed (medians)")
    p.add_argument("--json", action="store_true", help="print the figures as JSON")
    p.add_argument("--scene", default=str(DEFAULT_SCENE))
    p.add_argument("--frames", type=_positive, default=40)
    p.add_argument(
        "--cores",
        type=_at_least(0, "a whole number of cores"),
        default=1,
        help="pin the process (and llvmpipe) to this many cores (0 = all)",
    )
    p.add_argument("--only", choices=("render", "dataset", "pipeline", "env"), default=None, help="run one part of the bench")
    p.add_argument("--env-resets", type=_positive, default=1000, help="resets in the env memory check")
    p.add_argument("--dataset-scenes", type=_positive, default=24, help="scenes per dataset throughput run")
    p.set_defaults(func=_cmd_bench)


def _add_dataset(sub: Any) -> None:
    """``pointcog dataset``: its arguments."""
    p = sub.add_parser(
        "dataset",
        help="write a labelled dataset (or: dataset verify DIR)",
        description="pointcog dataset --scenes N --seed S --out DIR [...]  |  pointcog dataset --from-scenes "
        "DIR_OR_FILE... --seeds S1,S2 --views K --out DIR [...]  |  pointcog dataset verify DIR [--json]",
    )
    p.add_argument("action", nargs="*", metavar="verify DIR", help="verify an existing dataset")
    p.add_argument("--scenes", type=_scenes, default=None, help="number of sampled scenes")
    p.add_argument("--seed", type=_seed, default=None, help="dataset seed (every random choice derives from it; default 0)")
    p.add_argument(
        "--from-scenes",
        nargs="+",
        default=None,
        metavar="DIR_OR_FILE",
        help="a curated set from scene files (a folder's *.yaml, sorted, or files) instead of the sampler "
        "(sim.scene.sets: view 0 the file's robot pose, further views jittered near it)",
    )
    p.add_argument(
        "--seeds",
        default=None,
        help="--from-scenes: comma-separated seeds, each re-drawing what the files leave "
        "to their seed (person, clothes, object shapes, noise); default: the files' own",
    )
    p.add_argument("--out", default=None, help="output folder")
    p.add_argument("--bands", default=None, help="comma-separated hand-distance bands, used in turn (default close,mid,far)")
    p.add_argument("--views", type=_views, default=1, help="frames per scene, from different robot poses")
    p.add_argument("--workers", type=_workers, default=1, help="local worker processes (spawned), at least 1")
    p.add_argument("--resume", action="store_true", help="finish an interrupted run; shards failing their hashes are regenerated")
    p.add_argument("--backend", choices=("local", "ray"), default="local")
    p.add_argument("--ray-address", default=None, help="address of an existing Ray cluster (default: start a local one)")
    p.add_argument("--shard-scenes", type=int, default=4, help="scenes per shard (part of the dataset's definition)")
    p.add_argument(
        "--profile",
        choices=("clean", "kinect", "kinect-8bit", "kinect-look"),
        default=None,
        help="sensor profile (default: the sampler preset's, kinect but for thesis's kinect-8bit; --from-scenes: each scene's own)",
    )
    p.add_argument(
        "--sampler",
        choices=(
            "default",
            "people",
            "people-train",
            "people-train-clutter",
            "people-train-shades",
            "people-held-out",
            "people-train-groups",
            "people-held-out-groups",
            "mannequin",
            "realistic",
            "train",
            "train-clutter",
            "train-shades",
            "held-out",
            "thesis",
        ),
        default="default",
        help="randomisation preset (sim.scene.sampler.SAMPLER_PRESETS): default (alias people) draws the skinned Anny "
        "person in textured rooms with shadows, lamps and the camera's look; people-train narrows the ranges, "
        "people-train-clutter adds 1-4 tall distractors in view (sim.world.distractors), people-train-shades 1-3 "
        "floor lights, people-held-out covers the rest, people-train-groups and people-held-out-groups add 1-3 "
        "bystanders (other people in view, never pointing); mannequin, train, train-clutter, train-shades and "
        "held-out are the same with the rigid mannequin and no look (the first models' data), realistic "
        "the mannequin with the look",
    )
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--json", action="store_true", help="print the summary (or the verify report) as JSON")
    p.set_defaults(func=_cmd_dataset)


def _add_eval(sub: Any) -> None:
    """``pointcog eval``: its arguments."""
    p = sub.add_parser("eval", help="evaluate a stage on a dataset against its ground truth")
    p.add_argument("what", choices=("direction", "target", "recognition", "detect", "gesture", "realism"))
    p.add_argument("--data", default=None, help="a dataset folder from `pointcog dataset` (direction, target)")
    p.add_argument("--suite", default="6", help="recognition: scenes per class (a generated suite) or a suite folder")
    p.add_argument("--seed", type=_seed, default=0, help="recognition: seed of a generated suite")
    p.add_argument("--views", type=_orbit_views, default=20, help="recognition: N_s views collected by the orbit")
    p.add_argument("--cache", default="/tmp/pointcog-cache/recognition", help="recognition: per-episode cache ('' = none)")
    p.add_argument("--write-suite", default=None, help="recognition: also save the suite's scenes to this folder")
    p.add_argument("--out", default=None, help="recognition: write recognition.json and the memory-tree SVGs here")
    p.add_argument("--mode", action="append", choices=("one-leaf", "sub-class"), help="recognition: memory mode(s)")
    p.add_argument("--descriptor", action="append", choices=("dsa", "d2", "dsa+d2"), help="recognition: descriptor(s)")
    p.add_argument(
        "--memory",
        action="append",
        choices=("thesis", "ours"),
        help="recognition: memory setting(s): the thesis's tree walk, or MemoryConfig.ours()",
    )
    p.add_argument("--threshold", type=float, default=0.67, help="recognition: open-ended protocol threshold")
    p.add_argument("--split", default=None, choices=("train", "val", "test"), help="only this split (default: all)")
    p.add_argument(
        "--boxes",
        default="truth",
        choices=("truth", "detector"),
        help="direction, target: hand/human boxes from the ground truth (isolates the later stages) or from the shipped detector",
    )
    p.add_argument(
        "--method",
        action="append",
        help="direction method(s) to compare, repeated or comma-separated "
        "(default: all but the optional 'landmarks', which needs the realism extra)",
    )
    p.add_argument("--sweep", action="store_true", help="direction: add the thesis parameter sweep (Table 2.8)")
    p.add_argument("--ray", default="both", choices=("estimated", "truth", "both"), help="target: which ray")
    p.add_argument("--failures", default=None, help="direction: write overlays of the worst frames here")
    p.add_argument("--limit", type=int, default=0, help="only the first N pointing frames")
    p.add_argument("--json", action="store_true")
    p.add_argument(
        "--plots",
        default=None,
        metavar="DIR",
        help="direction, target, detect, recognition: also write "
        "PNG and SVG figures (error distributions, success, precision-recall, confusion) to DIR",
    )
    p.set_defaults(func=_cmd_eval)
    p.add_argument("--threads", type=int, default=1, help="detect/gesture (and --boxes detector): onnxruntime intra-op threads")
    p.add_argument("--models", default=None, help="detect/gesture (and --boxes detector): model folder (default: assets/models)")
    p.add_argument(
        "--max-humans",
        type=_positive,
        default=None,
        help="detect (and --boxes detector): people the detector keeps a frame (default: DetectorConfig's, 2); groups need more",
    )


def _detector_config(args: argparse.Namespace) -> Any:
    """The detector's settings of an eval: the defaults, with ``--max-humans`` where given."""
    from pointcog.detect import DetectorConfig

    return DetectorConfig() if args.max_humans is None else DetectorConfig(max_humans=args.max_humans)


def _add_run(sub: Any) -> None:
    """``pointcog run``: its arguments."""
    p = sub.add_parser("run", help="closed-loop episodes from scene files: JSON records and an HTML report")
    p.add_argument("scenes", help="a scene file (repeated --episodes times) or a folder of scene files (a session, sorted)")
    p.add_argument("--episodes", type=int, default=None, help="number of episodes (default: 1 per scene file)")
    p.add_argument("--out", default="out/run", help="output folder (default out/run)")
    p.add_argument("--seed", type=_seed, default=None, help="replace every scene's seed")
    p.add_argument(
        "--boxes",
        choices=("detector", "truth"),
        default="detector",
        help="hand/human boxes: the shipped detector (default) or the ground truth",
    )
    p.add_argument("--views", type=int, default=20, help="N_s views collected by a learning orbit")
    p.add_argument("--record", default=None, metavar="FILE.rrd", help="also write a Rerun recording (pip install 'pointcog[rerun]')")
    p.add_argument(
        "--memory",
        default=None,
        metavar="MEMORY.json",
        help="start from the memory a previous run saved (its out/memory.json) instead of an empty one",
    )
    p.add_argument(
        "--bag", default=None, metavar="DIR", help="also write a ROS 2 bag (rosbag2 folder, MCAP storage; pip install 'pointcog[ros]')"
    )
    p.add_argument("--bag-compress", action="store_true", help="--bag: zstd-compressed MCAP chunks (0.4x the size)")
    p.add_argument(
        "--live", action="store_true", help="serve the bag's topics live over Foxglove's WebSocket (pip install 'pointcog[live]')"
    )
    p.add_argument("--live-port", type=int, default=8765, help="--live: the port (default 8765; 0: a free one)")
    p.add_argument(
        "--live-wait",
        type=float,
        default=0.0,
        metavar="S",
        help="--live: wait up to S seconds for Foxglove to connect before the run starts (default 0)",
    )
    p.add_argument("--json", action="store_true", help="print the summary as JSON on stdout")
    p.set_defaults(func=_cmd_run)


def _add_export_bag(sub: Any) -> None:
    """``pointcog export-bag``: its arguments."""
    p = sub.add_parser("export-bag", help="a dataset folder's frames as a ROS 2 bag (rosbag2, MCAP; extra ros)")
    p.add_argument("dataset", help="a dataset folder (pointcog dataset --out DIR)")
    p.add_argument("bag", help="the bag folder to write (must not exist, or be a bag an earlier export wrote)")
    p.add_argument("--compress", action="store_true", help="zstd-compressed MCAP chunks (0.4x the size)")
    p.set_defaults(func=_cmd_export_bag)


def _add_perceive(sub: Any) -> None:
    """``pointcog perceive``: its arguments."""
    p = sub.add_parser("perceive", help="the perception pipeline on a recorded ROS 2 bag's RGB-D frames (extra ros)")
    p.add_argument("--bag", required=True, help="a rosbag2 folder, or a .mcap / .db3 file")
    p.add_argument("--out", default="out/perceive", help="output folder (default out/perceive)")
    p.add_argument("--color-topic", default=None, help="sensor_msgs/Image colour topic (default: found in the bag)")
    p.add_argument("--depth-topic", default=None, help="sensor_msgs/Image depth topic, 16UC1 mm or 32FC1 m")
    p.add_argument("--info-topic", default=None, help="sensor_msgs/CameraInfo topic of the colour camera")
    p.add_argument("--fixed-frame", default="odom", help="TF frame the camera pose is taken in (default odom)")
    p.add_argument("--max-dt", type=float, default=0.02, help="largest colour/depth stamp gap paired, s (default 0.02)")
    p.add_argument("--limit", type=_at_least(0, "a whole number"), default=0, help="only the first N frames (0: all)")
    p.add_argument("--memory", default=None, metavar="MEMORY.json", help="recognise the targets with a saved memory")
    p.add_argument("--no-gesture", action="store_true", help="trust that the person points (no gesture classifier)")
    p.add_argument("--json", action="store_true", help="print the summary as JSON on stdout")
    p.set_defaults(func=_cmd_perceive)


def _add_demo(sub: Any) -> None:
    """``pointcog demo``: its arguments."""
    p = sub.add_parser("demo", help="run the shipped demo session (as `pointcog run scenes/session`), from any folder")
    p.add_argument("--out", default="out/demo", help="output folder (default out/demo)")
    p.add_argument("--json", action="store_true", help="print the summary as JSON on stdout")
    p.set_defaults(func=_cmd_demo)


def _add_train(sub: Any) -> None:
    """``pointcog train``: its arguments."""
    p = sub.add_parser("train", help="train the detector, its hand box refiner or the gesture classifier (needs the train extra: torch)")
    p.add_argument("what", choices=("detector", "refiner", "gesture", "direction"))
    p.add_argument(
        "--data",
        required=True,
        help="a dataset folder from `pointcog dataset` (its train split is used); direction: several, comma-separated",
    )
    p.add_argument(
        "--calibration",
        default=None,
        help="direction: dataset folder(s) on which the net's and the geometry's "
        "concentrations and the fusion gate are fitted (default: the val split of --data)",
    )
    p.add_argument("--variants", type=int, default=4, help="direction: jittered views per training frame (default 4)")
    p.add_argument("--out", default=str(resource_path("models")), help="model folder (manifest.json is updated)")
    p.add_argument("--epochs", type=int, default=None, help="epochs (default: detector 14, refiner 12, gesture 40, direction 30)")
    p.add_argument("--seed", type=_seed, default=0, help="seed of weights, data order and augmentation")
    p.add_argument("--threads", type=int, default=1, help="torch threads")
    p.add_argument("--only", choices=("human", "hand"), default=None, help="detector: train one of its two nets")
    p.add_argument(
        "--init",
        default=None,
        help="warm start from this folder: its .pt weights (an earlier run) or, for the detector nets, its .onnx "
        "models (e.g. assets/models; BatchNorms then stay frozen)",
    )
    p.add_argument("--lr", type=float, default=None, help="peak learning rate (default: detector 4e-3, gesture 3e-3)")
    p.add_argument(
        "--depth",
        action="store_true",
        help="gesture, refiner: RGB-D input (a fourth channel, the registered depth; from an RGB --init its "
        "weights start at zero); a refiner is written as KIND_refine_rgbd.onnx, used on frames with depth",
    )
    p.add_argument("--hand-input", type=int, default=192, help="detector: side of the hand net's crop in pixels (default 192)")
    p.add_argument("--hand-window", type=int, default=128, help="detector: side of the hand net's training windows (default 128)")
    p.add_argument(
        "--hand-head",
        choices=("conv", "dws"),
        default="conv",
        help="detector: the hand net's head, a full 3x3 conv (default) or depthwise-separable (faster)",
    )
    p.add_argument("--sat-max", type=float, default=None, help="detector: top of the saturation jitter (default 1 + 0.5 x 0.75)")
    p.add_argument("--hue-deg", type=float, default=0.0, help="detector: hue jitter, degrees either way (default 0: none)")
    p.add_argument(
        "--human-groups",
        type=_share,
        default=0.0,
        help="detector: share of the human net's samples that join 2-3 frames' people side by side, as in a photo of a group (default 0)",
    )
    p.add_argument("--models", default=None, help="refiner: the detector whose candidates it learns to correct (default: the shipped one)")
    p.add_argument("--kind", choices=("hand", "human"), default="hand", help="refiner: which boxes it refines (default: hand)")
    p.add_argument(
        "--refine-input", type=int, default=64, help="refiner: side of its square input in pixels, a multiple of 16 (default 64)"
    )
    p.add_argument(
        "--skin-gain",
        type=_gain_range,
        default=None,
        metavar="LO,HI",
        help="detector, refiner: half the samples see the person's skin times a gain in [LO, HI] (reads the masks)",
    )
    p.set_defaults(func=_cmd_train)


def _add_export_body(sub: Any) -> None:
    """``pointcog export-body``: its arguments."""
    p = sub.add_parser("export-body", help="rebuild the body rig asset from Anny (needs the bodies extra: anny, torch)")
    p.add_argument("--topology", default="anny", help="one of Anny's MakeHuman topologies: anny, notoes, notoes_collapse10pc")
    p.add_argument("--samples", type=int, default=1500, help="adults sampled to find the rest-shape basis (default 1500)")
    p.add_argument("--seed", type=_seed, default=0)
    p.add_argument("--out", default="assets/bodies", help="folder of the asset and its manifest.json (default assets/bodies)")
    p.set_defaults(func=_cmd_export_body)


def _version() -> str:
    from sim import __version__

    return __version__


class _CtrlC:
    """Notes every Ctrl-C while a command runs. Some libraries swallow the KeyboardInterrupt when it lands in
    their import (networkx, scipy.ndimage) and fail later on the half-imported module with another error; after
    a Ctrl-C, main answers that error as the interrupt it is. Python's own handler only, main thread only."""

    def __init__(self) -> None:
        self.seen = False
        self._installed = threading.current_thread() is threading.main_thread() and (
            signal.getsignal(signal.SIGINT) is signal.default_int_handler
        )

    def _handler(self, signum: int, frame: Any) -> None:
        self.seen = True
        raise KeyboardInterrupt

    def __enter__(self) -> _CtrlC:
        if self._installed:
            signal.signal(signal.SIGINT, self._handler)
        return self

    def __exit__(self, *exc: object) -> None:
        if self._installed:
            signal.signal(signal.SIGINT, signal.default_int_handler)


def main(argv: list[str] | None = None) -> int:
    """Run one command. Ctrl-C is one line and exit 130; a file that cannot be read or written (an --out that is a
    file, read-only or full) or any PointcogError is one line naming it and exit 2: a traceback only with --debug."""
    args = build_parser().parse_args(argv)
    name = f"pointcog {args.command}" if getattr(args, "command", None) else "pointcog"
    with _CtrlC() as ctrl_c:
        try:
            return _run(args, name)
        except Exception:
            if not ctrl_c.seen or args.debug:
                raise
            print(f"{name}: interrupted", file=sys.stderr)
            return 130


def _run(args: argparse.Namespace, name: str) -> int:
    """The command, with its errors as one line (see main)."""
    try:
        from pointcog.console import configure_logging

        configure_logging(debug=args.debug, quiet=getattr(args, "quiet", False))  # the library's log lines: stderr
        return int(args.func(args) or 0)
    except KeyboardInterrupt as exc:
        print(f"{name}: {str(exc) or 'interrupted'}", file=sys.stderr)
        return 130
    except OSError as exc:
        if args.debug:
            raise
        from pointcog.files import os_error_line

        print(f"{name}: {os_error_line(exc)}", file=sys.stderr)
        return 2
    except PointcogError as exc:  # every error of either package on bad input: one line, what to change
        if args.debug:
            raise
        print(f"{name}: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
