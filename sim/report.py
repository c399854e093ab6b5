"""The HTML report of a ``pointcog run`` session: one self-contained file a person can look at.

``report.html`` holds the summary tables (decisions right/wrong, answers per episode, median
stage timings), the learned memory tree (:meth:`pointcog.memory.ObjectsMemory.tree_svg`) and,
per episode, the first frame's overlay (:func:`draw_overlay`, embedded as a base64 PNG and
also written as ``episodes/NNN_overlay.png``) beside a top-down map (:func:`map_svg`, drawn
from the episode's JSON record alone: room, objects, person, rays, orbit plan, the robot's
path from odometry and from the ground truth).
"""

from __future__ import annotations

import base64
import html
import json
import math
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from pointcog.pipeline import Perception
from sim.simulation import SimFrame

# colours, RGB
EST = (230, 40, 40)
TRUE = (40, 200, 60)
CHOSEN = (230, 0, 200)
CAND = (0, 200, 230)
BOX = (250, 230, 0)


def _project(ray: dict[str, Any] | None, K: np.ndarray, length: float = 6.0) -> np.ndarray | None:
    """Pixel polyline of a camera-frame ray (the part in front of the camera)."""
    if ray is None:
        return None
    o, d = np.asarray(ray["origin"], float), np.asarray(ray["direction"], float)
    p = o[None] + np.linspace(0.0, length, 120)[:, None] * d[None]
    p = p[p[:, 2] > 0.15]
    if len(p) < 2:
        return None
    uv = (K @ (p / p[:, 2:3]).T).T[:, :2]
    return np.clip(uv, -4000, 4000).round().astype(np.int32)


def _outline(img: np.ndarray, mask: np.ndarray, colour: tuple[int, int, int], thick: int = 2) -> None:
    cs, _ = cv2.findContours(mask.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    cv2.drawContours(img, cs, -1, colour, thick, cv2.LINE_AA)


def draw_overlay(sf: SimFrame, per: Perception, record: dict[str, Any]) -> np.ndarray:
    """The first frame (RGB) with the boxes used, the candidates, the chosen object, the true target's
    outline, the estimated (red) and true (green) rays, and the answer."""
    img = np.ascontiguousarray(sf.frame.rgb.copy())
    h, w = img.shape[:2]
    K = sf.frame.K
    if per.objects is not None:
        for i, c in enumerate(per.objects.candidates):
            m = np.zeros((h, w), np.uint8)
            m[np.clip(c.pixels[:, 1], 0, h - 1), np.clip(c.pixels[:, 0], 0, w - 1)] = 1
            m = cv2.dilate(m, np.ones((7, 7), np.uint8))
            if per.target is not None and per.target.index == i:
                tint = img.copy()
                tint[m > 0] = CHOSEN
                img = cv2.addWeighted(img, 0.55, tint, 0.45, 0)
                _outline(img, m, CHOSEN, 2)
            else:
                _outline(img, m, CAND, 1)
    tid = sf.truth.target_id
    if tid is not None:
        iid = next((o.instance_id for o in sf.truth.objects if o.id == tid), None)
        if iid is not None:
            _outline(img, sf.mask == iid, TRUE, 1)
    for b in (per.hand_box, per.human_box):
        if b is not None:
            cv2.rectangle(img, (int(b[0]), int(b[1])), (int(b[2]), int(b[3])), BOX, 1, cv2.LINE_AA)
    st = record["stages"].get("direction") or {}
    for ray, col in ((record["truth"]["ray_camera"], TRUE), (st.get("ray_camera"), EST)):
        uv = _project(ray, K)
        if uv is not None:
            cv2.polylines(img, [uv], False, col, 2, cv2.LINE_AA)
    d, c = record["decision"], record["checks"]
    text = f"ep {record['episode']}: {d['answer']}" + (f" {d['class']}" if d["class"] else "") + \
        f" | truth {record['truth']['target_class']} | {'right' if c['episode_correct'] else 'WRONG'}"
    cv2.rectangle(img, (0, 0), (w, 22), (0, 0, 0), -1)
    cv2.putText(img, text, (6, 16), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (255, 255, 255), 1, cv2.LINE_AA)
    return img


def png_bytes(rgb: np.ndarray) -> bytes:
    ok, buf = cv2.imencode(".png", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
    if not ok:
        raise RuntimeError("PNG encoding failed")
    return buf.tobytes()


# --------------------------------------------------------------------------- top-down map
def map_svg(record: dict[str, Any], size: int = 420) -> str:
    """Top-down map (x right, y up) of one episode from its JSON record."""
    t = record["truth"]
    lr = record["stages"].get("learning") or {}
    plan = lr.get("plan")
    pts = [t["person"], t["robot_start"][:2]] + [o["centre"][:2] for o in t["objects"]]
    pts += [q[:2] for q in lr.get("path_truth", [])]
    if plan:
        cx, cy = plan["centre"]
        pts += [[cx - plan["radius"], cy - plan["radius"]], [cx + plan["radius"], cy + plan["radius"]]]
    P = np.asarray(pts, float)
    lo, hi = P.min(axis=0) - 0.8, P.max(axis=0) + 0.8
    half = np.asarray(t["room"], float) / 2
    lo, hi = np.maximum(lo, -half - 0.1), np.minimum(hi, half + 0.1)
    span = float(max(hi - lo))
    s = size / span

    def xy(p) -> tuple[float, float]:
        return ((p[0] - lo[0]) * s, (hi[1] - p[1]) * s)

    def line(p, q, col, width=2.0, dash="") -> str:
        (x0, y0), (x1, y1) = xy(p), xy(q)
        da = f' stroke-dasharray="{dash}"' if dash else ""
        return f'<line x1="{x0:.1f}" y1="{y0:.1f}" x2="{x1:.1f}" y2="{y1:.1f}" stroke="{col}" stroke-width="{width}"{da}/>'

    def poly(path, col, width=1.5, dash="") -> str:
        if len(path) < 2:
            return ""
        da = f' stroke-dasharray="{dash}"' if dash else ""
        d = " ".join(f"{a:.1f},{b:.1f}" for a, b in (xy(q) for q in path))
        return f'<polyline points="{d}" fill="none" stroke="{col}" stroke-width="{width}"{da}/>'

    def circle(p, r, fill, stroke="#333", width=1.0, dash="") -> str:
        x, y = xy(p)
        da = f' stroke-dasharray="{dash}"' if dash else ""
        return f'<circle cx="{x:.1f}" cy="{y:.1f}" r="{max(r * s, 2):.1f}" fill="{fill}" stroke="{stroke}" stroke-width="{width}"{da}/>'

    def label(p, text, dy=-4.0) -> str:
        x, y = xy(p)
        return f'<text x="{x:.1f}" y="{y + dy:.1f}" font-size="11" text-anchor="middle">{html.escape(text)}</text>'

    el = [f'<rect x="0" y="0" width="{size}" height="{size}" fill="#fafafa"/>']
    (rx0, ry0), (rx1, ry1) = xy((-half[0], half[1])), xy((half[0], -half[1]))
    el.append(f'<rect x="{rx0:.1f}" y="{ry0:.1f}" width="{rx1 - rx0:.1f}" height="{ry1 - ry0:.1f}" fill="none" '
              f'stroke="#888" stroke-width="4"/>')
    for o in t["objects"]:
        target = o["id"] == t["target_id"]
        el.append(circle(o["centre"], o["radius"], "#cfe8ff" if not target else "#d9f7d9",
                         stroke="#2a2" if target else "#557", width=2.5 if target else 1.0))
        name = o["id"] if o["id"] == o["class"] else f"{o['id']} ({o['class']})"
        el.append(label(o["centre"], name, dy=-o["radius"] * s - 3))
    if plan:
        el.append(circle(plan["centre"], plan["radius"], "none", stroke="#999", dash="4 3"))
        for ob in plan["obstacles"]:
            el.append(circle((ob["x"], ob["y"]), ob["radius"], "none", stroke="#c66", width=0.8, dash="2 2"))
        for vp in plan["viewpoints"]:
            el.append(circle(vp, 0.025, "#bbb", stroke="none"))
    el.append(poly(lr.get("path_truth", []), "#1f5fbf", 1.8))
    el.append(poly(lr.get("path_odometry", []), "#a040c0", 1.2, "5 3"))
    for q in (lr.get("views") or {}).get("odometry", []):
        el.append(circle(q, 0.04, "#1f5fbf", stroke="none"))
    el.append(circle(t["person"], 0.3, "#f0d0b0", stroke="#864"))
    el.append(label(t["person"], "person", dy=4))
    rs = t["robot_start"]
    el.append(circle(rs, 0.177, "#ddd", stroke="#222", width=1.5))
    el.append(line(rs, (rs[0] + 0.3 * math.cos(rs[2]), rs[1] + 0.3 * math.sin(rs[2])), "#222", 2))
    el.append(label(rs, "robot", dy=-0.2 * s - 3))
    est = (record["stages"].get("direction") or {}).get("ray_world")
    for ray, col, dash in ((t["ray_world"], "#2a2", "6 3"), (est, "#e22", "")):
        if ray:
            o, d = np.asarray(ray["origin"]), np.asarray(ray["direction"])
            n = math.hypot(d[0], d[1])
            if n > 1e-6:  # to where it meets the floor (at most 6 m along the floor)
                reach = min(6.0, -o[2] / d[2] * n) if d[2] < -1e-6 else 6.0
                end = o[:2] + reach * d[:2] / n
                el.append(line(o, end, col, 2, dash))
                el.append(circle(end, 0.03, col, stroke="none"))
    ti = record["decision"]["target_index"]
    cands = (record["stages"].get("objects") or {}).get("candidates", [])
    if ti is not None and ti < len(cands):
        c = cands[ti]["centroid_world"]
        x, y = xy(c)
        el.append(f'<path d="M{x - 6:.1f},{y - 6:.1f} L{x + 6:.1f},{y + 6:.1f} M{x - 6:.1f},{y + 6:.1f} L{x + 6:.1f},{y - 6:.1f}" '
                  f'stroke="#e0c" stroke-width="3"/>')
    bar = 1.0 * s
    el.append(f'<line x1="10" y1="{size - 10}" x2="{10 + bar:.1f}" y2="{size - 10}" stroke="#000" stroke-width="2"/>'
              f'<text x="12" y="{size - 14}" font-size="10">1 m</text>')
    return f'<svg xmlns="http://www.w3.org/2000/svg" width="{size}" height="{size}" viewBox="0 0 {size} {size}">' + \
        "".join(el) + "</svg>"


# --------------------------------------------------------------------------- the page
CSS = """body{font-family:system-ui,sans-serif;margin:20px;color:#222;max-width:1200px}
table{border-collapse:collapse;margin:8px 0}td,th{border:1px solid #ccc;padding:3px 8px;text-align:left;font-size:13px}
th{background:#eee}.ok{color:#080}.bad{color:#c00;font-weight:bold}.ep{border-top:2px solid #ccc;margin-top:18px;padding-top:8px}
.row{display:flex;gap:12px;flex-wrap:wrap;align-items:flex-start}img{max-width:640px;border:1px solid #ccc}
pre{font-size:11px;max-height:400px;overflow:auto;background:#f6f6f6;padding:6px}.legend{font-size:12px;color:#555}"""


STAGE_ORDER = ("build", "render", "detect", "gesture", "segment", "direction", "objects", "target", "descriptor", "recognize")


def _mark(v: Any) -> str:
    if v is None:
        return "-"
    return '<span class="ok">right</span>' if v else '<span class="bad">wrong</span>'


def _table(head: list[str], rows: list[list[Any]]) -> str:
    h = "".join(f"<th>{html.escape(str(x))}</th>" for x in head)
    b = "".join("<tr>" + "".join(f"<td>{x}</td>" for x in r) + "</tr>" for r in rows)
    return f"<table><tr>{h}</tr>{b}</table>"


def write_report(out: str | Path, episodes: list, memory: Any, summary: dict[str, Any]) -> Path:
    """Write ``out/report.html`` (and the overlay PNGs); return its path."""
    out = Path(out)
    esc = html.escape
    parts = [f"<!doctype html><html><head><meta charset='utf-8'><title>pointcog run</title><style>{CSS}</style></head><body>",
             f"<h1>pointcog run: {esc(summary['source'])}</h1>",
             f"<p>{summary['episodes']} episode(s); boxes: {esc(summary['config']['boxes'])}; seed: "
             f"{summary['config']['seed'] if summary['config']['seed'] is not None else 'from the scenes'}; memory: "
             f"MemoryConfig.ours(), descriptor {esc(summary['config']['descriptor'])}; total {summary['timings']['total_s']:.1f} s</p>",
             "<h2>Decisions</h2>",
             _table(["decision", "right", "wrong"], [[k, v["right"], v["wrong"]] for k, v in summary["decisions"].items()])]
    rows = []
    for e in episodes:
        r = e.record
        c, d = r["checks"], r["decision"]
        lr = r["stages"].get("learning")
        rows.append([f'<a href="#ep{e.index}">{e.index}</a>', esc(r["scene"]["file"]), esc(d["answer"]), esc(str(d["class"] or "")),
                     esc(str(d["learned_as"] or "")), esc(str(r["truth"]["target_class"])), _mark(c["pointing_correct"]),
                     _mark(c["target_correct"]), _mark(c["new_correct"]), _mark(c["class_correct"]),
                     "-" if lr is None else f"{lr['views']['n']} ({lr['views']['coverage_deg']:.0f} deg)",
                     "-" if c["ray_error_deg"] is None else f"{c['ray_error_deg']:.1f}", _mark(c["episode_correct"]),
                     f"{e.timings_ms.get('episode', 0) / 1e3:.1f}"])
    parts += ["<h2>Episodes</h2>", _table(["#", "scene", "answer", "class", "learned as", "true class", "pointing", "target",
                                           "new", "class", "orbit views", "ray error (deg)", "episode", "s"], rows)]
    med = summary["timings"]["median_ms"]
    order = {k: i for i, k in enumerate(STAGE_ORDER)}
    keys = sorted(med, key=lambda k: (order.get(k, len(order) if k.startswith("learn_") else len(order) + 1), k))
    parts += ["<h2>Stage timings (ms, median over the episodes that ran the stage)</h2>",
              _table(["stage", "ms"], [[esc(k), f"{med[k]:.1f}"] for k in keys])]
    parts += ["<h2>Learned memory</h2>",
              _table(["class id", "name", "views"], [[c.id, esc(str(c.name)), c.n_views] for c in memory.classes]),
              memory.tree_svg()]
    parts.append('<p class="legend">Overlays: boxes used (yellow), floor-object candidates (cyan), the chosen object '
                 '(magenta), the true target (green outline), estimated ray (red), true ray (green). Maps: objects (the '
                 'target in green), person, robot start, true ray (green dashes), estimated ray (red), chosen object '
                 '(magenta cross), orbit circle and planned viewpoints (grey), obstacles (red dashes), path from the '
                 'ground truth (blue) and from odometry (purple dashes), views taken (blue dots).</p>')
    for e in episodes:
        r = e.record
        img = ""
        if e.overlay is not None:
            data = png_bytes(e.overlay)
            (out / "episodes" / f"{e.index:03d}_overlay.png").write_bytes(data)
            img = f'<img alt="overlay" src="data:image/png;base64,{base64.b64encode(data).decode()}"/>'
        rec = r["stages"].get("recognition") or {}
        lr = r["stages"].get("learning")
        info = [f"answer <b>{esc(r['decision']['answer'])}</b>" + (f" {esc(str(r['decision']['class']))}" if r["decision"]["class"] else ""),
                f"recognition: {esc(str(rec.get('reason') or ('class ' + str(rec.get('name')))))}"
                f" (confidence {rec.get('confidence')})" if rec else "recognition: not asked",
                f"stopped at: {esc(str(r['stages']['stopped_at']))} {esc(r['stages']['reason'])}" if r["stages"]["stopped_at"] else "",
                "" if lr is None else f"orbit: radius {lr['plan']['radius'] if lr['plan'] else '-'} m, {lr['views']['n']} views, "
                f"coverage {lr['views']['coverage_deg']} deg, {lr['bumps']} bumps, {lr['drive_s']} s driving; "
                f"{'learned as ' + esc(str(lr['label'])) if lr['learned'] else 'not learned: ' + esc(lr['reason'])}"]
        detail = json.dumps({k: v for k, v in r.items() if k != "stages"} | {"stages": {k: v for k, v in r["stages"].items()
                                                                                       if k != "learning"}},
                            indent=1, sort_keys=True)
        parts.append(f'<div class="ep" id="ep{e.index}"><h3>Episode {e.index}: {esc(r["scene"]["file"])} (seed {r["seed"]})</h3>'
                     f'<p>{"<br>".join(x for x in info if x)}</p><div class="row">{img}{map_svg(r)}</div>'
                     f"<details><summary>record (without the orbit path; see episodes/{e.index:03d}.json)</summary>"
                     f"<pre>{esc(detail)}</pre></details></div>")
    parts.append("</body></html>")
    path = out / "report.html"
    path.write_text("\n".join(parts))
    return path
