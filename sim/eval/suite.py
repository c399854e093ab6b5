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
scenes per never-learned class. :func:`collect` runs them (cached per episode).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import logging
import math
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from sim.rng import stream
from sim.scene.spec import CLEARANCE, HUMAN_RADIUS, ROBOT_RADIUS, Scene, load_scene, parse_scene, save_scene
from sim.world.objects import CLASSES, max_footprint_radius

KNOWN: tuple[str, ...] = CLASSES[:10]
UNKNOWN: tuple[str, ...] = CLASSES[10:]
ROLES = ("learn", "recognise", "cross", "unknown")
COLLECT_VERSION = 4
LEARN_VERSION = 11  # bump when sim.loop.learning changes what an orbit collects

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


def make_scene(inst: Instance, layout_seed: int, n_distractors: int = 2, distractor_classes: tuple[str, ...] = CLASSES,
               profile: str = "kinect", odometry_noise: bool = True, name: str = "scene") -> Scene:
    """A pointing scene showing ``inst`` as ``"target"`` (module docstring); deterministic in its arguments."""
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
        human = {"x": round(hx, 4), "y": round(hy, 4), "gesture": str(rng.choice(["point", "point-thumb-out"])),
                 "target": "target", "hand": str(rng.choice(["right", "left"], p=[0.8, 0.2])),
                 "wrist_deviation_deg": [round(float(v), 2) for v in rng.uniform(-8, 8, 2)],
                 "elbow_flex_deg": round(float(rng.uniform(0, 25)), 2), "height": round(float(hp.height), 3),
                 "build": round(float(hp.build), 3), "skin_color": [round(float(v), 4) for v in hp.skin_color],
                 "shirt_color": [round(float(v), 4) for v in rng.uniform(0.1, 0.9, 3)],
                 "trousers_color": [round(float(v), 4) for v in rng.uniform(0.05, 0.6, 3)]}
        # aim between the target and the hand; pitch from a few options
        mid = np.array([0.6 * tx + 0.4 * hx, 0.6 * ty + 0.4 * hy])
        yaw_r = math.degrees(math.atan2(mid[1] - ry, mid[0] - rx)) + rng.uniform(-4, 4)
        objects = [{"id": "target", "class": inst.class_name, "x": tx, "y": ty, "yaw_deg": yaw_o, "scale": inst.scale}]
        base = {"seed": int(inst.seed), "name": name,
                "sensor": {"profile": profile, "odometry_noise": bool(odometry_noise)},
                "lighting": {"ambient": round(float(rng.uniform(0.25, 0.55)), 3),
                             "sun_intensity": round(float(rng.uniform(1.5, 4.5)), 3),
                             "sun_azimuth_deg": round(float(rng.uniform(-180, 180)), 2),
                             "sun_elevation_deg": round(float(rng.uniform(25, 80)), 2)},
                "room": {"size": size, "floor_color": [round(float(v), 3) for v in rng.uniform(0.3, 0.7, 3)],
                         "wall_color": [round(float(v), 3) for v in rng.uniform(0.7, 0.92, 3)]},
                "human": human}
        ok_scene = None
        corners = np.array([[tx + sx * r_t * 0.8, ty + sy * r_t * 0.8, z] for sx in (-1, 1) for sy in (-1, 1)
                            for z in (0.03, h_t)])
        for pitch in (0.0, -4.0, 4.0, -8.0):
            d = dict(base, robot={"x": round(rx, 4), "y": round(ry, 4), "yaw_deg": round(yaw_r, 3), "camera_pitch_deg": pitch},
                     objects=objects)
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
        discs = [(tx, ty, max(r_t, max_footprint_radius(inst.class_name, inst.scale))), (hx, hy, HUMAN_RADIUS),
                 (rx, ry, ROBOT_RADIUS + 0.1)]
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
                objs.append({"id": f"d{layout_seed % 100000}_{k}", "class": cls, "x": round(ox, 4), "y": round(oy, 4),
                             "yaw_deg": round(float(rng.uniform(-180, 180)), 2), "scale": sc_})
                discs.append((ox, oy, rad))
                break
        ok_scene["objects"] = objs
        try:
            return parse_scene(ok_scene)
        except ValueError:
            continue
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


def build_suite(n: int = 4, seed: int = 0, known: tuple[str, ...] = KNOWN, unknown: tuple[str, ...] = UNKNOWN,
                n_cross: int | None = None, profile: str = "kinect") -> Suite:
    """Per learned class: 1 learning scene, ``n`` recognition scenes (same instance), ``n_cross`` (default n // 2)
    new-instance scenes; per never-learned class ``n`` scenes (two instances in turn)."""
    n_cross = max(1, n // 2) if n_cross is None else n_cross
    eps: list[Episode] = []
    for cls in known:
        inst = Instance(cls, _seed(seed, "instance", cls, 0), 1.0)
        eps.append(Episode("learn", cls, inst.key, make_scene(inst, _seed(seed, "layout", cls, "learn"), profile=profile,
                                                              name=f"learn-{cls}")))
        for j in range(n):
            eps.append(Episode("recognise", cls, inst.key, make_scene(inst, _seed(seed, "layout", cls, "rec", j), profile=profile,
                                                                      name=f"rec-{cls}-{j}")))
        for j in range(n_cross):
            other = Instance(cls, _seed(seed, "instance", cls, 1 + j), round(float(0.9 + 0.2 * ((j * 0.618) % 1.0)), 3))
            eps.append(Episode("cross", cls, other.key, make_scene(other, _seed(seed, "layout", cls, "cross", j), profile=profile,
                                                                   name=f"cross-{cls}-{j}")))
    for cls in unknown:
        for j in range(n):
            inst = Instance(cls, _seed(seed, "instance", cls, j % 2), 1.0)
            eps.append(Episode("unknown", cls, inst.key, make_scene(inst, _seed(seed, "layout", cls, "unknown", j), profile=profile,
                                                                    name=f"unknown-{cls}-{j}")))
    return Suite(eps, tuple(known), tuple(unknown), {"n": n, "seed": seed, "n_cross": n_cross, "profile": profile})


def save_suite(suite: Suite, out: str | Path) -> Path:
    out = Path(out)
    (out / "scenes").mkdir(parents=True, exist_ok=True)
    rows = []
    for k, e in enumerate(suite.episodes):
        f = f"scenes/{k:04d}-{e.scene.name}.yaml"
        save_scene(e.scene, out / f)
        rows.append({"role": e.role, "class": e.class_name, "instance": e.instance, "scene": f})
    (out / "suite.json").write_text(json.dumps({"known": suite.known, "unknown": suite.unknown, "meta": suite.meta,
                                                "episodes": rows}, indent=1))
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


# --------------------------------------------------------------------------- collection
@dataclass
class Collected:
    """One episode's outcome: the clouds it yields (learn: orbit views; others: the target) and flags."""

    episode: Episode
    clouds: list[np.ndarray]
    target_found: bool
    target_correct: bool
    info: dict = field(default_factory=dict)


def _key(e: Episode, extra: dict) -> str:
    """Cache key: the episode's scene and role, the collector versions and the perception settings used."""
    from pointcog.pipeline import PipelineConfig
    from sim.loop.learning import LearningConfig

    settings = repr(PipelineConfig()) + (repr(LearningConfig()) if e.role == "learn" else "")
    doc = json.dumps({"v": COLLECT_VERSION if e.role != "learn" else LEARN_VERSION, "role": e.role, "scene": e.scene.to_dict(),
                      "settings": hashlib.sha1(settings.encode()).hexdigest(), **extra}, sort_keys=True, default=str)
    return hashlib.sha1(doc.encode()).hexdigest()[:16]


def collect_episode(e: Episode, n_views: int = 20) -> Collected:
    from sim.loop.learning import LearningConfig, learn_by_orbit, recognition_episode
    from sim.world.simulation import Simulation

    with Simulation(e.scene) as sim:
        if e.role == "learn":
            r = learn_by_orbit(sim, None, name=e.class_name, config=LearningConfig(n_views=n_views), force=True)
            info = {"views": len(r.views), "skipped": r.skipped, "blocked": r.blocked, "bumps": r.bumps, "coverage_deg": r.coverage_deg,
                    "purity_min": min([v.purity for v in r.views], default=0.0),
                    "radius": r.plan.radius if r.plan else None, "arc_deg": r.plan.arc_deg if r.plan else None,
                    "drive_s": r.drive_s, "reason": r.reason}
            return Collected(e, r.clouds, r.target_found, r.target_correct, info)
        r = recognition_episode(sim)
        return Collected(e, [] if r.points_world is None else [r.points_world], r.target_found, r.target_correct,
                         {"reason": r.reason})


def collect(suite: Suite, cache: str | Path | None = None, n_views: int = 20, progress: bool = True) -> list[Collected]:
    """Run every episode (cached per episode as .npz under ``cache``); ``progress``: a bar over the episodes on
    stderr (:func:`pointcog.console.progress_bar`, only on a terminal)."""
    from pointcog.console import progress_bar

    out = []
    t0 = time.perf_counter()
    cache = Path(cache) if cache else None
    if cache:
        cache.mkdir(parents=True, exist_ok=True)
    with progress_bar(suite.episodes, desc="collect", unit="episode", enabled=progress) as episodes:
        for e in episodes:
            episodes.set_postfix_str(f"{e.role} {e.class_name}", refresh=False)
            out.append(_collect_cached(e, cache, n_views))
    logger.info("collected %d episode(s) in %.1f s%s", len(out), time.perf_counter() - t0, f" (cache {cache})" if cache else "")
    return out


def _collect_cached(e: Episode, cache: Path | None, n_views: int) -> Collected:
    """One episode's collection, read from ``cache`` when an earlier run left it there, else run and stored."""
    f = cache / f"{_key(e, {'n_views': n_views if e.role == 'learn' else 0})}.npz" if cache else None
    c = None
    if f is not None and f.exists():
        try:
            with np.load(f, allow_pickle=False) as z:
                meta = json.loads(str(z["meta"]))
                c = Collected(e, [z[f"v{i}"] for i in range(meta["n"])], meta["found"], meta["correct"], meta["info"])
        except (OSError, ValueError, KeyError):
            c = None
    if c is None:
        c = collect_episode(e, n_views)
        if f is not None:
            meta = {"n": len(c.clouds), "found": c.target_found, "correct": c.target_correct, "info": c.info}
            np.savez(f, meta=json.dumps(meta, default=float), **{f"v{i}": v for i, v in enumerate(c.clouds)})
    return c


def suite_dict(suite: Suite) -> dict:
    return {"known": list(suite.known), "unknown": list(suite.unknown), "meta": suite.meta,
            "episodes": [{**asdict(e), "scene": e.scene.name} for e in suite.episodes]}


# --------------------------------------------------------------------------- the evaluation
def evaluate_suite(suite: Suite, collected: list[Collected], descriptors: tuple[str, ...] = ("dsa", "d2", "dsa+d2"),
                   modes: tuple[str, ...] = ("one-leaf", "sub-class"), memories: tuple[str, ...] = ("thesis", "ours"),
                   descriptor_configs: dict | None = None, out: str | Path | None = None,
                   open_ended_threshold: float = 0.67) -> dict:
    """Chapter 4's tables per memory, mode and descriptor; trees written to ``out``.

    ``modes.<mode>.<descriptor>.*``: the thesis's memory (``MemoryConfig()``: tree walk with tau_r,
    kNN novelty); ``memories.<name>.modes.<mode>.<descriptor>.*`` for every memory in ``memories``
    (``"ours"``: ``MemoryConfig.ours()``).
    """
    from pointcog.memory import MemoryConfig

    configs = {"thesis": MemoryConfig(), "ours": MemoryConfig.ours()}
    results: dict = {}
    for name in memories:
        r = _evaluate_memory(suite, collected, descriptors, modes, configs[name], descriptor_configs,
                             out if name == memories[0] else None, open_ended_threshold)
        if not results:
            results = {"suite": r["suite"], "modes": {}, "memories": {}}
        results["memories"][name] = {"modes": r["modes"], "config": dataclasses.asdict(configs[name])}
        if name == "thesis":
            results["modes"] = r["modes"]
    if not results["modes"] and results["memories"]:
        results["modes"] = next(iter(results["memories"].values()))["modes"]
    return results


def _evaluate_memory(suite, collected, descriptors, modes, base, descriptor_configs, out, open_ended_threshold) -> dict:
    from pointcog import recognition_eval as rev
    from pointcog.descriptor import DescriptorConfig

    learn_eps = [c for c in collected if c.episode.role == "learn"]
    results: dict = {"modes": {}, "suite": {
        "learned_classes": [c.episode.class_name for c in learn_eps], "unknown_classes": list(suite.unknown),
        "episodes": {r: sum(1 for c in collected if c.episode.role == r) for r in ROLES},
        "learning": {c.episode.class_name: {"views": len(c.clouds), "target_correct": c.target_correct,
                                            **{k: v for k, v in c.info.items() if k != "reason"}} for c in learn_eps},
        "target_found_correct": {r: float(np.mean([c.target_found and c.target_correct for c in collected
                                                   if c.episode.role == r] or [np.nan])) for r in ROLES if r != "learn"},
        **suite.meta}}
    out = Path(out) if out else None
    if out:
        out.mkdir(parents=True, exist_ok=True)
    for method in descriptors:
        dcfg = (descriptor_configs or {}).get(method, DescriptorConfig(method=method))
        desc_ms: list[float] = []
        learn: dict[str, np.ndarray] = {}
        for c in learn_eps:
            vs, ms = rev.describe(c.clouds, dcfg)
            desc_ms += ms
            vs = [v for v in vs if v is not None]
            if len(vs) >= 2 and c.target_correct:
                learn[c.episode.class_name] = np.array(vs)
        tests = []
        for c in collected:
            if c.episode.role == "learn":
                continue
            v = None
            if c.clouds:
                vv, ms = rev.describe(c.clouds[:1], dcfg)
                desc_ms += ms
                v = vv[0]
            kind = {"recognise": "same", "cross": "new", "unknown": "unknown"}[c.episode.role]
            tests.append(rev.TestSample(None if kind == "unknown" else c.episode.class_name, v,
                                        bool(c.target_found and c.target_correct), kind))
        for mode in modes:
            res = rev.evaluate(learn, tests, rev.with_mode(base, mode), open_ended_threshold=open_ended_threshold)
            res["descriptor_ms_median"] = float(np.median(desc_ms)) if desc_ms else None
            res["per_object_ms"] = (res["descriptor_ms_median"] or 0.0) + (res["recognize_ms_median"] or 0.0)
            svg = res.pop("tree_svg")
            if out:
                f = out / f"memory_tree_{mode}_{method}.svg"
                f.write_text(svg)
                res["tree_file"] = str(f)
                res["tree_png"] = str(svg_to_png(svg, f.with_suffix(".png")))
            results["modes"].setdefault(mode, {})[method] = res
    return results


def svg_to_png(svg: str, path: str | Path, scale: float = 1.5) -> Path:
    """Draw the simple SVG of :meth:`ObjectsMemory.tree_svg` (lines, circles, rects, text) with cv2."""
    import re

    import cv2

    m = re.search(r'width="(\d+)" height="(\d+)"', svg)
    w, h = (int(m.group(1)), int(m.group(2))) if m else (640, 320)
    img = np.full((int(h * scale), int(w * scale), 3), 255, np.uint8)
    S = lambda v: int(round(float(v) * scale))  # noqa: E731
    for x1, y1, x2, y2 in re.findall(r'<line x1="([\d.]+)" y1="([\d.]+)" x2="([\d.]+)" y2="([\d.]+)"', svg):
        cv2.line(img, (S(x1), S(y1)), (S(x2), S(y2)), (0, 0, 0), 1, cv2.LINE_AA)
    for cx, cy in re.findall(r'<circle cx="([\d.]+)" cy="([\d.]+)"', svg):
        cv2.circle(img, (S(cx), S(cy)), S(4), (128, 128, 128), -1, cv2.LINE_AA)
    for x, y, rw, rh in re.findall(r'<rect x="([\d.-]+)" y="([\d.-]+)" width="([\d.]+)" height="([\d.]+)"', svg):
        cv2.rectangle(img, (S(x), S(y)), (S(float(x) + float(rw)), S(float(y) + float(rh))), (180, 130, 70), -1)
    for k, (x, y, text) in enumerate(re.findall(r'<text x="([\d.]+)" y="([\d.]+)"[^>]*>([^<]*)</text>', svg)):
        text = text.replace("&lt;", "<").replace("&amp;", "&")
        (tw, th), _ = cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, 0.35 * scale, 1)
        yy = S(y) + (k % 2) * S(11)  # alternate rows so neighbouring labels do not overlap
        cv2.putText(img, text, (S(x) - tw // 2, yy), cv2.FONT_HERSHEY_SIMPLEX, 0.35 * scale, (0, 0, 0), 1, cv2.LINE_AA)
    path = Path(path)
    cv2.imwrite(str(path), img)
    return path
