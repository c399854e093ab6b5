"""Scenes and episodes for the recognition evaluation (thesis chapter 4 on our scenes).

A learned object is one instance: (class, object seed, scale). The simulator draws an
object's shape and colour from the scene seed and the object's id, so every scene that
shows the same instance uses its seed as the scene seed and ``"target"`` as its id;
everything else (room, light, person, where the robot stands, distractors, the object's
yaw) is drawn from the layout seed and written into the scene, so the scenes differ.

:func:`make_scene` lays out one pointing scene: the target, the person beside it
pointing at it, the robot 2-2.8 m away seeing both the hand and the whole target, and a
few distractor objects clear of both sightlines. :func:`build_suite` makes the episode
list: per learned class one learning scene (the orbit of :mod:`sim.loop.learning`) and
``n`` recognition scenes of the same instance, ``n_cross`` of new instances, and ``n``
scenes per never-learned class. :func:`sim.eval.recognition.collect` runs them (cached per episode).
"""

from __future__ import annotations

import json
import logging
import math
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from sim.rng import stream
from sim.scene.spec import CLEARANCE, HUMAN_RADIUS, ROBOT_RADIUS, Scene, load_scene, parse_scene, save_scene
from sim.world.objects import CLASSES, max_footprint_radius

KNOWN: tuple[str, ...] = CLASSES[:10]
UNKNOWN: tuple[str, ...] = CLASSES[10:]
ROLES = ("learn", "recognise", "cross", "unknown")

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class Instance:
    class_name: str
    seed: int
    scale: float = 1.0

    @property
    def key(self) -> str:
        return f"{self.class_name}-{self.seed}-{self.scale:.3f}"


def _target_geometry(inst: Instance, yaw_deg: float) -> tuple[float, float, float]:
    """(footprint radius, height, box centre height) of the instance as built."""
    from sim.scene.sampler import _target_cylinder
    from sim.scene.spec import ObjectSpec

    c, r, h = _target_cylinder(inst.seed, ObjectSpec("target", inst.class_name, 0.0, 0.0, yaw_deg, inst.scale))
    return r, h, float(c[2])


def _in_view(T_wc: np.ndarray, pts: np.ndarray, margin: float = 12.0) -> bool:
    from pointcog.types import Intrinsics

    k = Intrinsics.kinect_v1()
    pc = (pts - T_wc[:3, 3]) @ T_wc[:3, :3]
    if (pc[:, 2] < 0.6).any() or (pc[:, 2] > 4.3).any():
        return False
    u = k.fx * pc[:, 0] / pc[:, 2] + k.cx
    v = k.fy * pc[:, 1] / pc[:, 2] + k.cy
    return bool((u > margin).all() and (u < k.width - margin).all() and (v > margin).all() and (v < k.height - margin).all())


def _seg_dist(p, a, b) -> float:
    p, a, b = (np.asarray(x, float) for x in (p, a, b))
    d = b - a
    t = float(np.clip((p - a) @ d / max(float(d @ d), 1e-12), 0.0, 1.0))
    return float(np.linalg.norm(p - (a + t * d)))


def _with_bystanders(scene: Scene, n: int, layout_seed: int, sightlines: list[np.ndarray], discs: list) -> Scene:
    """``scene`` with ``n`` bystanders placed as the sampler places them (clear of ``discs`` and the sightlines)."""
    from dataclasses import replace

    from sim.scene.sampler import SamplerConfig, _place_bystanders

    half = (scene.room.size[0] / 2.0, scene.room.size[1] / 2.0)
    cfg = SamplerConfig(bystander_range=(n, n))
    rng = stream(layout_seed, "recognition-bystanders")
    people = _place_bystanders(rng, cfg, scene.robot, scene.human, sightlines, list(discs), half, "mid")
    return parse_scene(replace(scene, bystanders=people).to_dict())


def make_scene(
    inst: Instance,
    layout_seed: int,
    n_distractors: int = 2,
    distractor_classes: tuple[str, ...] = CLASSES,
    profile: str = "kinect",
    odometry_noise: bool = True,
    name: str = "scene",
    n_bystanders: int = 0,
) -> Scene:
    """A pointing scene showing ``inst`` as ``"target"`` (module docstring); deterministic in its arguments.
    ``n_bystanders`` other people stand in the robot's view (:func:`sim.scene.sampler._place_bystanders`, from
    their own stream: the rest of the scene is the one without them; one may be left out where there is no room)."""
    from sim.body.mannequin import HumanParams
    from sim.scene.sampler import _person_of, camera_pose, hand_in_view

    rng = stream(layout_seed, "recognition-scene")
    for attempt in range(200):
        size = [round(float(rng.uniform(8.0, 11.0)), 3) for _ in range(2)]
        yaw_o = round(float(rng.uniform(-180, 180)), 2)
        r_t, h_t, _ = _target_geometry(inst, yaw_o)
        tx, ty = (round(float(rng.uniform(-1.0, 1.0)), 3) for _ in range(2))
        phi = rng.uniform(-math.pi, math.pi)  # robot bearing from the target
        d_r = rng.uniform(2.0, 2.8)
        rx, ry = tx + d_r * math.cos(phi), ty + d_r * math.sin(phi)
        side = rng.choice([-1.0, 1.0])
        psi = phi + side * math.radians(rng.uniform(70.0, 150.0))  # the person beside or behind the target
        d_p = rng.uniform(max(1.0, r_t + HUMAN_RADIUS + 0.4), max(1.0, r_t + HUMAN_RADIUS + 0.4) + 0.6)
        hx, hy = tx + d_p * math.cos(psi), ty + d_p * math.sin(psi)
        half = (size[0] / 2 - 0.6, size[1] / 2 - 0.6)
        if max(abs(rx), abs(hx)) > half[0] or max(abs(ry), abs(hy)) > half[1]:
            continue
        hp = HumanParams.sample(stream(layout_seed, "recognition-human", attempt))
        human = {
            "x": round(hx, 4),
            "y": round(hy, 4),
            "gesture": str(rng.choice(["point", "point-thumb-out"])),
            "target": "target",
            "hand": str(rng.choice(["right", "left"], p=[0.8, 0.2])),
            "wrist_deviation_deg": [round(float(v), 2) for v in rng.uniform(-8, 8, 2)],
            "elbow_flex_deg": round(float(rng.uniform(0, 25)), 2),
            "height": round(float(hp.height), 3),
            "build": round(float(hp.build), 3),
            "skin_color": [round(float(v), 4) for v in hp.skin_color],
            "shirt_color": [round(float(v), 4) for v in rng.uniform(0.1, 0.9, 3)],
            "trousers_color": [round(float(v), 4) for v in rng.uniform(0.05, 0.6, 3)],
        }
        # aim between the target and the hand; pitch from a few options
        mid = np.array([0.6 * tx + 0.4 * hx, 0.6 * ty + 0.4 * hy])
        yaw_r = math.degrees(math.atan2(mid[1] - ry, mid[0] - rx)) + rng.uniform(-4, 4)
        objects = [{"id": "target", "class": inst.class_name, "x": tx, "y": ty, "yaw_deg": yaw_o, "scale": inst.scale}]
        base = {
            "seed": int(inst.seed),
            "name": name,
            "sensor": {"profile": profile, "odometry_noise": bool(odometry_noise)},
            "lighting": {
                "ambient": round(float(rng.uniform(0.25, 0.55)), 3),
                "sun_intensity": round(float(rng.uniform(1.5, 4.5)), 3),
                "sun_azimuth_deg": round(float(rng.uniform(-180, 180)), 2),
                "sun_elevation_deg": round(float(rng.uniform(25, 80)), 2),
            },
            "room": {
                "size": size,
                "floor_color": [round(float(v), 3) for v in rng.uniform(0.3, 0.7, 3)],
                "wall_color": [round(float(v), 3) for v in rng.uniform(0.7, 0.92, 3)],
            },
            "human": human,
        }
        ok_scene = None
        corners = np.array([[tx + sx * r_t * 0.8, ty + sy * r_t * 0.8, z] for sx in (-1, 1) for sy in (-1, 1) for z in (0.03, h_t)])
        for pitch in (0.0, -4.0, 4.0, -8.0):
            d = dict(
                base, robot={"x": round(rx, 4), "y": round(ry, 4), "yaw_deg": round(yaw_r, 3), "camera_pitch_deg": pitch}, objects=objects
            )
            try:
                sc = parse_scene(d)
            except ValueError:
                break
            T = camera_pose(sc.robot)
            if _in_view(T, corners) and hand_in_view(sc):
                ok_scene = d
                break
        if ok_scene is None:
            continue
        # the target must not hide behind the person
        if _seg_dist((hx, hy), (rx, ry), (tx, ty)) < HUMAN_RADIUS + r_t:
            continue
        palm = _person_of(parse_scene(ok_scene)).palm
        discs = [
            (tx, ty, max(r_t, max_footprint_radius(inst.class_name, inst.scale))),
            (hx, hy, HUMAN_RADIUS),
            (rx, ry, ROBOT_RADIUS + 0.1),
        ]
        objs = list(objects)
        for k in range(n_distractors):
            cls = str(rng.choice(distractor_classes))
            sc_ = round(float(rng.uniform(0.9, 1.1)), 3)
            rad = max_footprint_radius(cls, sc_)
            for _ in range(40):
                a, dist = rng.uniform(-math.pi, math.pi), rng.uniform(1.0, 2.4)
                ox, oy = tx + dist * math.cos(a), ty + dist * math.sin(a)
                if abs(ox) + rad > size[0] / 2 - 0.1 or abs(oy) + rad > size[1] / 2 - 0.1:
                    continue
                if any(math.hypot(ox - x, oy - y) < rad + r + CLEARANCE + 0.1 for x, y, r in discs):
                    continue
                if _seg_dist((ox, oy), (rx, ry), (tx, ty)) < rad + r_t + 0.1 or _seg_dist((ox, oy), (rx, ry), palm[:2]) < rad + 0.15:
                    continue
                objs.append(
                    {
                        "id": f"d{layout_seed % 100000}_{k}",
                        "class": cls,
                        "x": round(ox, 4),
                        "y": round(oy, 4),
                        "yaw_deg": round(float(rng.uniform(-180, 180)), 2),
                        "scale": sc_,
                    }
                )
                discs.append((ox, oy, rad))
                break
        ok_scene["objects"] = objs
        try:
            scene = parse_scene(ok_scene)
        except ValueError:
            continue
        return _with_bystanders(scene, n_bystanders, layout_seed, [palm, np.array([tx, ty])], discs) if n_bystanders else scene
    raise RuntimeError(f"make_scene: no layout for {inst.key} with layout seed {layout_seed}")


# --------------------------------------------------------------------------- suites
@dataclass(frozen=True)
class Episode:
    role: str  # "learn", "recognise" (same instance, new scene), "cross" (new instance), "unknown"
    class_name: str
    instance: str  # Instance.key
    scene: Scene


@dataclass
class Suite:
    episodes: list[Episode]
    known: tuple[str, ...]
    unknown: tuple[str, ...]
    meta: dict = field(default_factory=dict)


def _seed(*parts) -> int:
    return int(stream(*parts).integers(0, 2**62))


def build_suite(
    n: int = 4,
    seed: int = 0,
    known: tuple[str, ...] = KNOWN,
    unknown: tuple[str, ...] = UNKNOWN,
    n_cross: int | None = None,
    profile: str = "kinect",
) -> Suite:
    """Per learned class: 1 learning scene, ``n`` recognition scenes (same instance), ``n_cross`` (default n // 2)
    new-instance scenes; per never-learned class ``n`` scenes (two instances in turn)."""
    n_cross = max(1, n // 2) if n_cross is None else n_cross
    eps: list[Episode] = []
    for cls in known:
        inst = Instance(cls, _seed(seed, "instance", cls, 0), 1.0)
        eps.append(
            Episode("learn", cls, inst.key, make_scene(inst, _seed(seed, "layout", cls, "learn"), profile=profile, name=f"learn-{cls}"))
        )
        for j in range(n):
            eps.append(
                Episode(
                    "recognise",
                    cls,
                    inst.key,
                    make_scene(inst, _seed(seed, "layout", cls, "rec", j), profile=profile, name=f"rec-{cls}-{j}"),
                )
            )
        for j in range(n_cross):
            other = Instance(cls, _seed(seed, "instance", cls, 1 + j), round(float(0.9 + 0.2 * ((j * 0.618) % 1.0)), 3))
            eps.append(
                Episode(
                    "cross",
                    cls,
                    other.key,
                    make_scene(other, _seed(seed, "layout", cls, "cross", j), profile=profile, name=f"cross-{cls}-{j}"),
                )
            )
    for cls in unknown:
        for j in range(n):
            inst = Instance(cls, _seed(seed, "instance", cls, j % 2), 1.0)
            eps.append(
                Episode(
                    "unknown",
                    cls,
                    inst.key,
                    make_scene(inst, _seed(seed, "layout", cls, "unknown", j), profile=profile, name=f"unknown-{cls}-{j}"),
                )
            )
    return Suite(eps, tuple(known), tuple(unknown), {"n": n, "seed": seed, "n_cross": n_cross, "profile": profile})


def save_suite(suite: Suite, out: str | Path) -> Path:
    out = Path(out)
    (out / "scenes").mkdir(parents=True, exist_ok=True)
    rows = []
    for k, e in enumerate(suite.episodes):
        f = f"scenes/{k:04d}-{e.scene.name}.yaml"
        save_scene(e.scene, out / f)
        rows.append({"role": e.role, "class": e.class_name, "instance": e.instance, "scene": f})
    (out / "suite.json").write_text(
        json.dumps({"known": suite.known, "unknown": suite.unknown, "meta": suite.meta, "episodes": rows}, indent=1)
    )
    return out


def load_suite(path: str | Path) -> Suite:
    path = Path(path)
    doc = json.loads((path / "suite.json").read_text())
    eps = []
    for r in doc["episodes"]:
        if r["role"] not in ROLES:
            raise ValueError(f"{path / 'suite.json'}: unknown role {r['role']!r}")
        eps.append(Episode(r["role"], r["class"], r["instance"], load_scene(path / r["scene"])))
    return Suite(eps, tuple(doc["known"]), tuple(doc["unknown"]), doc.get("meta", {}))


def suite_dict(suite: Suite) -> dict:
    return {
        "known": list(suite.known),
        "unknown": list(suite.unknown),
        "meta": suite.meta,
        "episodes": [{**asdict(e), "scene": e.scene.name} for e in suite.episodes],
    }
