"""The recognition evaluation (thesis chapter 4 on our scenes): run a suite's episodes and score the memories.

:func:`collect` runs each episode of a :class:`sim.scene.recognition.Suite` (the learning orbit of
:mod:`sim.loop.learning`, or one recognition view), cached per episode; :func:`evaluate_suite` builds the
memories from the learned views and gives chapter 4's tables per memory, mode and descriptor.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import logging
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from sim.scene.recognition import ROLES, Episode, Suite

COLLECT_VERSION = 4
LEARN_VERSION = 11  # bump when sim.loop.learning changes what an orbit collects

logger = logging.getLogger(__name__)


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
    doc = json.dumps(
        {
            "v": COLLECT_VERSION if e.role != "learn" else LEARN_VERSION,
            "role": e.role,
            "scene": e.scene.to_dict(),
            "settings": hashlib.sha1(settings.encode()).hexdigest(),
            **extra,
        },
        sort_keys=True,
        default=str,
    )
    return hashlib.sha1(doc.encode()).hexdigest()[:16]


def collect_episode(e: Episode, n_views: int = 20) -> Collected:
    from sim.loop.learning import LearningConfig, learn_by_orbit, recognition_episode
    from sim.world.simulation import Simulation

    with Simulation(e.scene) as sim:
        if e.role == "learn":
            r = learn_by_orbit(sim, None, name=e.class_name, config=LearningConfig(n_views=n_views), force=True)
            info = {
                "views": len(r.views),
                "skipped": r.skipped,
                "blocked": r.blocked,
                "bumps": r.bumps,
                "coverage_deg": r.coverage_deg,
                "purity_min": min([v.purity for v in r.views], default=0.0),
                "radius": r.plan.radius if r.plan else None,
                "arc_deg": r.plan.arc_deg if r.plan else None,
                "drive_s": r.drive_s,
                "reason": r.reason,
            }
            return Collected(e, r.clouds, r.target_found, r.target_correct, info)
        rr = recognition_episode(sim)
        return Collected(e, [] if rr.points_world is None else [rr.points_world], rr.target_found, rr.target_correct, {"reason": rr.reason})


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
            views: dict[str, Any] = {f"v{i}": v for i, v in enumerate(c.clouds)}
            np.savez(f, meta=json.dumps(meta, default=float), **views)
    return c


# --------------------------------------------------------------------------- the evaluation
def evaluate_suite(
    suite: Suite,
    collected: list[Collected],
    descriptors: tuple[str, ...] = ("dsa", "d2", "dsa+d2"),
    modes: tuple[str, ...] = ("one-leaf", "sub-class"),
    memories: tuple[str, ...] = ("thesis", "ours"),
    descriptor_configs: dict | None = None,
    out: str | Path | None = None,
    open_ended_threshold: float = 0.67,
) -> dict:
    """Chapter 4's tables per memory, mode and descriptor; trees written to ``out``.

    ``modes.<mode>.<descriptor>.*``: the thesis's memory (``MemoryConfig()``: tree walk with tau_r,
    kNN novelty); ``memories.<name>.modes.<mode>.<descriptor>.*`` for every memory in ``memories``
    (``"ours"``: ``MemoryConfig.ours()``).
    """
    from pointcog.memory import MemoryConfig

    configs = {"thesis": MemoryConfig(), "ours": MemoryConfig.ours()}
    results: dict = {}
    for name in memories:
        r = _evaluate_memory(
            suite,
            collected,
            descriptors,
            modes,
            configs[name],
            descriptor_configs,
            out if name == memories[0] else None,
            open_ended_threshold,
        )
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
    results: dict = {
        "modes": {},
        "suite": {
            "learned_classes": [c.episode.class_name for c in learn_eps],
            "unknown_classes": list(suite.unknown),
            "episodes": {r: sum(1 for c in collected if c.episode.role == r) for r in ROLES},
            "learning": {
                c.episode.class_name: {
                    "views": len(c.clouds),
                    "target_correct": c.target_correct,
                    **{k: v for k, v in c.info.items() if k != "reason"},
                }
                for c in learn_eps
            },
            "target_found_correct": {
                r: float(np.mean([c.target_found and c.target_correct for c in collected if c.episode.role == r] or [np.nan]))
                for r in ROLES
                if r != "learn"
            },
            **suite.meta,
        },
    }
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
            tests.append(
                rev.TestSample(None if kind == "unknown" else c.episode.class_name, v, bool(c.target_found and c.target_correct), kind)
            )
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
