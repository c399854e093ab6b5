"""The ``pointcog`` command line.

    pointcog render SCENE.yaml --out DIR     one frame: rgb.png depth.png mask.png truth.json overlay.png
    pointcog check-scene SCENE.yaml ...      validate scene files, report every problem
    pointcog bench [--json]                  rendering figures (medians) for the demo scene

It lives in ``sim`` because it drives the simulator; ``pointcog`` never imports ``sim``.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parent.parent
DEFAULT_SCENE = REPO_ROOT / "scenes" / "demo.yaml"


def _cmd_render(args: argparse.Namespace) -> int:
    from sim.frame_io import write_frame
    from sim.scene import SceneError, load_scene
    from sim.simulation import Simulation

    try:
        scene = load_scene(args.scene)
    except SceneError as exc:
        print(exc, file=sys.stderr)
        return 2
    if args.seed is not None:
        from dataclasses import replace

        scene = replace(scene, seed=args.seed)
    if args.profile is not None:
        from dataclasses import replace

        from sim.scene import SensorSpec

        s = scene.sensor
        scene = replace(scene, sensor=SensorSpec(args.profile, s.width, s.height, s.odometry_noise))
    with Simulation(scene) as sim:
        frame = sim.render()
        paths = write_frame(args.out, frame)
    t = frame.truth
    print(f"rendered {scene.source} (seed {scene.seed}, profile {t.sensor_profile}): gesture {t.gesture}, "
          f"hand at {t.hand_distance:.2f} m ({t.band}), target {t.target_id}")
    for name, path in paths.items():
        print(f"  {name:8s} {path}")
    return 0


def _cmd_check_scene(args: argparse.Namespace) -> int:
    from sim.scene import SceneError, load_scene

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


def _cmd_bench(args: argparse.Namespace) -> int:
    from sim.bench import run_bench

    results = run_bench(scene_path=Path(args.scene), frames=args.frames, cores=args.cores)
    if args.json:
        print(json.dumps(results, indent=1, sort_keys=True))
    else:
        r = results["render"]
        print(f"machine: {results['machine']['cpu']} ({results['machine']['cores_used']} of {results['machine']['cores']} cores)")
        print(f"scene {args.scene}: {r['triangles']} triangles, build {r['build_ms']:.0f} ms")
        print(f"kinect frame (render + sensor + truth): {r['frame_ms']:.1f} ms median -> {r['fps']:.1f} frames/s")
        print(f"our render pass (colour, depth, ids):   {r['pass_ms']:.1f} ms median (sensor + truth add {100 * r['overhead_vs_pass']:.0f}%)")
        print(f"bare stock pyrender colour+depth:       {r['bare_ms']:.1f} ms median")
        print(f"ratio frame / bare: {r['ratio']:.2f}   (stages: " +
              ", ".join(f"{k} {v:.1f} ms" for k, v in r["stage_ms"].items()) + ")")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="pointcog", description="pointcog: a testbed for robots that learn objects from pointing")
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("render", help="render one frame of a scene with its ground truth")
    p.add_argument("scene", help="scene file (YAML)")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--seed", type=int, default=None, help="override the scene's seed")
    p.add_argument("--profile", choices=("clean", "kinect", "kinect-8bit"), default=None, help="override the sensor profile")
    p.set_defaults(func=_cmd_render)

    p = sub.add_parser("check-scene", help="validate scene files")
    p.add_argument("scenes", nargs="+")
    p.set_defaults(func=_cmd_check_scene)

    p = sub.add_parser("bench", help="measure rendering speed (medians)")
    p.add_argument("--json", action="store_true", help="print the figures as JSON")
    p.add_argument("--scene", default=str(DEFAULT_SCENE))
    p.add_argument("--frames", type=int, default=40)
    p.add_argument("--cores", type=int, default=1, help="pin the process (and llvmpipe) to this many cores (0 = all)")
    p.set_defaults(func=_cmd_bench)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    return int(args.func(args) or 0)


if __name__ == "__main__":
    sys.exit(main())
