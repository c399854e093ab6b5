"""The HTML report of a ``pointcog run`` session: one self-contained page, readable on a phone.

``report.html`` opens with a summary: what the robot answered against what the object was (new or
known) with right/wrong counts, the decision counts, and inline-SVG charts of the median stage
timings (the machine named), the pointing-ray error per episode (the thesis's 10/20/30 deg marked)
and the angles from the ray to the chosen and the next candidate. Then the episodes table, the
learned memory (classes and the labelled tree) and, per episode, a JPEG thumbnail of the first
frame's overlay (:func:`draw_overlay`) linking to the full PNG ``episodes/NNN_overlay.png``, the
rays and their angle, the candidates, the recognition by class name against its threshold, the
orbit, links to the episode's JSON and image, and a top-down map (:func:`map_svg`, drawn from the
episode's JSON record alone). Nothing is fetched from elsewhere; tables become cards on a phone.
"""

from __future__ import annotations

import base64
import html
import math
import re
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from pointcog.pipeline import Perception
from sim.world.simulation import SimFrame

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
            m: np.ndarray = np.zeros((h, w), np.uint8)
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
    text = (
        f"ep {record['episode']}: {d['answer']}"
        + (f" {d['class']}" if d["class"] else "")
        + f" | truth {record['truth']['target_class']} | {'right' if c['episode_correct'] else 'WRONG'}"
    )
    cv2.rectangle(img, (0, 0), (w, 22), (0, 0, 0), -1)
    cv2.putText(img, text, (6, 16), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (255, 255, 255), 1, cv2.LINE_AA)
    return img


def png_bytes(rgb: np.ndarray) -> bytes:
    ok, buf = cv2.imencode(".png", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
    if not ok:
        raise RuntimeError("PNG encoding failed")
    return buf.tobytes()


def view_crop(sf: SimFrame, size: int = 96) -> np.ndarray:
    """A ``size`` x ``size`` RGB crop of an orbit view around the pointed object (the whole frame where it is
    out of view), for the report's strip of the views learned."""
    rgb = sf.frame.rgb
    h, w = rgb.shape[:2]
    box = next((o.box_2d for o in sf.truth.objects if o.id == sf.truth.target_id and o.box_2d is not None), None)
    if box is not None:
        cx, cy = (box[0] + box[2]) / 2, (box[1] + box[3]) / 2
        half = min(max(box[2] - box[0], box[3] - box[1]) * 0.65 + 8, min(h, w) / 2)
        x0, y0 = int(np.clip(cx - half, 0, w - 2 * half)), int(np.clip(cy - half, 0, h - 2 * half))
        rgb = rgb[y0 : y0 + int(2 * half), x0 : x0 + int(2 * half)]
    return cv2.resize(rgb, (size, size), interpolation=cv2.INTER_AREA)


def jpeg_thumbnail(rgb: np.ndarray, width: int = 320, quality: int = 75) -> bytes:
    """A small JPEG of an RGB image (``width`` pixels wide), for the page; the full image stays a PNG file."""
    h, w = rgb.shape[:2]
    small = cv2.resize(rgb, (width, max(1, round(h * width / w))), interpolation=cv2.INTER_AREA)
    ok, buf = cv2.imencode(".jpg", cv2.cvtColor(small, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, quality])
    if not ok:
        raise RuntimeError("JPEG encoding failed")
    return buf.tobytes()


# --------------------------------------------------------------------------- charts (inline SVG)
def _svg_open(width: float, height: float, label: str, max_px: int | None = None) -> str:
    """An SVG that scales to its container's width (never wider than the phone) and keeps its aspect."""
    style = f' style="max-width:{max_px}px"' if max_px else ""
    return (
        f'<svg xmlns="http://www.w3.org/2000/svg" width="100%" viewBox="0 0 {width:.0f} {height:.0f}" '
        f'role="img" aria-label="{html.escape(label)}"{style} font-family="system-ui,sans-serif">'
    )


def _num(v: float) -> str:
    """A chart value: three significant digits, whole numbers from 100 up."""
    return f"{v:.0f}" if abs(v) >= 100 else f"{v:.3g}"


def bar_chart(
    rows: list[tuple[str, float | None, str]], unit: str, title: str, marks: tuple[float, ...] = (), label_w: int = 124, width: int = 440
) -> str:
    """Horizontal bars, one per ``(label, value, colour)`` row (``None``: no bar, written "-"),
    with dotted vertical lines at ``marks`` (e.g. the thesis's error thresholds); the title is the
    figure's caption (it wraps on a phone) and the SVG's label."""
    row_h, top, plot_w = 20, 4, width - label_w - 60
    height = top + row_h * max(len(rows), 1) + 18
    vals = [v for _, v, _ in rows if v is not None]
    vmax = max(vals + list(marks) + [1e-9]) * 1.05
    x = lambda v: label_w + plot_w * v / vmax  # noqa: E731
    el = [f'<figure class="chart"><figcaption>{html.escape(title)}</figcaption>', _svg_open(width, height, title, max_px=560)]
    for k, (name, v, col) in enumerate(rows):
        y = top + k * row_h
        el.append(f'<text x="{label_w - 6}" y="{y + 14}" font-size="12" text-anchor="end">{html.escape(name)}</text>')
        if v is None:
            el.append(f'<text x="{label_w + 4}" y="{y + 14}" font-size="12">-</text>')
            continue
        el.append(
            f'<rect class="bar" data-label="{html.escape(name)}" x="{label_w}" y="{y + 3}" width="{max(x(v) - label_w, 1):.1f}" '
            f'height="{row_h - 6}" fill="{col}"/>'
        )
        el.append(f'<text x="{x(v) + 4:.1f}" y="{y + 14}" font-size="11">{_num(v)} {html.escape(unit)}</text>')
    bottom = top + row_h * max(len(rows), 1)
    for m in marks:
        el.append(
            f'<line x1="{x(m):.1f}" y1="{top}" x2="{x(m):.1f}" y2="{bottom}" stroke="#666" stroke-dasharray="2 3"/>'
            f'<text x="{x(m):.1f}" y="{bottom + 13}" font-size="10" text-anchor="middle">{m:g}</text>'
        )
    el.append(f'<line x1="{label_w}" y1="{top}" x2="{label_w}" y2="{bottom}" stroke="#333"/>')
    return "".join(el) + "</svg></figure>"


def timing_chart(median_ms: dict[str, float], machine: str) -> str:
    """Median time of every stage (one bar each; the whole episode is the title's total)."""
    order = {k: i for i, k in enumerate(STAGE_ORDER)}
    keys = sorted(
        (k for k in median_ms if k != "episode"), key=lambda k: (order.get(k, len(order) if k.startswith("learn_") else len(order) + 1), k)
    )
    rows: list[tuple[str, float | None, str]] = [(k, median_ms[k], "#b46ad1" if k.startswith("learn_") else "#4a7fc1") for k in keys]
    total = median_ms.get("episode")
    title = "median ms per stage" + (f" (episode {total / 1e3:.1f} s)" if total is not None else "") + f" on {machine}"
    return bar_chart(rows, "ms", title)


def ray_error_chart(episodes: list) -> str:
    """Angle between the estimated and the true ray per episode, with the thesis's 10/20/30 deg thresholds."""
    rows = []
    for e in episodes:
        v = e.record["checks"]["ray_error_deg"]
        colour = "#c0392b" if v is not None and v >= 20 else "#e67e22" if v is not None and v >= 10 else "#27ae60"
        rows.append((f"episode {e.index}", v, colour))
    return bar_chart(rows, "deg", "pointing-ray error (deg; thesis Table 2.7 thresholds 10/20/30)", marks=(10.0, 20.0, 30.0))


def target_angle_chart(episodes: list) -> str:
    """Per episode, the angle from the estimated ray to the chosen candidate and to the next nearest one."""
    rows = []
    for e in episodes:
        t = e.record["stages"].get("target") or {}
        ang = [a for a in (t.get("min_angle_deg") or []) if a is not None]
        idx = t.get("index")
        chosen = t["min_angle_deg"][idx] if idx is not None and idx < len(t.get("min_angle_deg") or []) else None
        others = sorted(a for i, a in enumerate(t.get("min_angle_deg") or []) if a is not None and i != idx)
        rows.append((f"ep {e.index} chosen", chosen, "#d400b0"))
        rows.append((f"ep {e.index} next", others[0] if others else None, "#17a2b8"))
        if not ang:
            rows[-2:] = [(f"ep {e.index}", None, "#999")]
    return bar_chart(rows, "deg", "angle from the ray to the chosen and the next candidate (deg)")


def ratio_bar(ratio: float, width: int = 220) -> str:
    """Recognition distance over its class's novelty threshold: 1 is the threshold (a tick), above it is new."""
    scale = max(2.0, min(ratio * 1.1, 10.0))
    x = lambda v: 4 + (width - 8) * min(v, scale) / scale  # noqa: E731
    col = "#27ae60" if ratio <= 1 else "#c0392b"
    return (
        _svg_open(width, 18, f"distance / threshold {ratio:.2f}", max_px=width)
        + f'<rect x="4" y="4" width="{width - 8}" height="10" fill="#eee"/>'
        f'<rect class="ratio" x="4" y="4" width="{x(ratio) - 4:.1f}" height="10" fill="{col}"/>'
        f'<line x1="{x(1.0):.1f}" y1="0" x2="{x(1.0):.1f}" y2="18" stroke="#000" stroke-width="2"/></svg>'
    )


# --------------------------------------------------------------------------- top-down map
MAP_COLOURS = {
    "path_truth": "#9cc3f0",
    "path_odometry": "#6a1b9a",
    "plan": "#999",
    "skipped": "#f39c12",
    "blocked": "#c0392b",
    "bump": "#c0392b",
    "view": "#1f5fbf",
    "start": "#222",
    "end": "#16a085",
}


def _map_bounds(record: dict[str, Any]) -> tuple[np.ndarray, np.ndarray]:
    """Lower-left and upper-right corners that hold the room, everything drawn and the whole orbit circle."""
    t = record["truth"]
    lr = record["stages"].get("learning") or {}
    half = np.asarray(t["room"], float) / 2
    pts = [t["person"], t["robot_start"][:2], -half, half] + [o["centre"][:2] for o in t["objects"]]
    pts += [q[:2] for q in lr.get("path_truth", []) + lr.get("path_odometry", [])]
    plan = lr.get("plan")
    if plan:
        (cx, cy), r = plan["centre"], plan["radius"]
        pts += [[cx - r, cy - r], [cx + r, cy + r]]
    P = np.asarray(pts, float)
    return P.min(axis=0) - 0.4, P.max(axis=0) + 0.4


def map_svg(record: dict[str, Any], size: int = 420) -> str:
    """Top-down map (x right, y up) of one episode from its JSON record: room, objects (the target
    green), person, robot start and end, true (green dashes) and estimated (red) rays, the chosen
    candidate (magenta cross), the orbit circle with its planned, skipped and blocked viewpoints,
    obstacles, bumps, views taken, and the path from the ground truth (wide, light) under the path
    from odometry (thin, dashed), so both show where they agree."""
    t = record["truth"]
    lr = record["stages"].get("learning") or {}
    plan = lr.get("plan")
    lo, hi = _map_bounds(record)
    s = size / float(max(hi - lo))
    W, H = (hi - lo) * s
    half = np.asarray(t["room"], float) / 2

    def xy(p) -> tuple[float, float]:
        return ((p[0] - lo[0]) * s, (hi[1] - p[1]) * s)

    def line(p, q, col, width=2.0, dash="") -> str:
        (x0, y0), (x1, y1) = xy(p), xy(q)
        da = f' stroke-dasharray="{dash}"' if dash else ""
        return f'<line x1="{x0:.1f}" y1="{y0:.1f}" x2="{x1:.1f}" y2="{y1:.1f}" stroke="{col}" stroke-width="{width}"{da}/>'

    def poly(path, col, width=1.5, dash="", cls="") -> str:
        if len(path) < 2:
            return ""
        da = f' stroke-dasharray="{dash}"' if dash else ""
        d = " ".join(f"{a:.1f},{b:.1f}" for a, b in (xy(q) for q in path))
        return (
            f'<polyline class="{cls}" points="{d}" fill="none" stroke="{col}" stroke-width="{width}" '
            f'stroke-linejoin="round" stroke-linecap="round"{da}/>'
        )

    def circle(p, r, fill, stroke="#333", width=1.0, dash="", cls="") -> str:
        x, y = xy(p)
        da = f' stroke-dasharray="{dash}"' if dash else ""
        c = f' class="{cls}"' if cls else ""
        return f'<circle{c} cx="{x:.1f}" cy="{y:.1f}" r="{max(r * s, 2):.1f}" fill="{fill}" stroke="{stroke}" stroke-width="{width}"{da}/>'

    def cross(p, col, r=5.0, width=2.5, cls="") -> str:
        x, y = xy(p)
        return (
            f'<path class="{cls}" d="M{x - r:.1f},{y - r:.1f} L{x + r:.1f},{y + r:.1f} M{x - r:.1f},{y + r:.1f} '
            f'L{x + r:.1f},{y - r:.1f}" stroke="{col}" stroke-width="{width}"/>'
        )

    def label(p, text, dy=-4.0) -> str:
        x, y = xy(p)
        return (
            f'<text x="{x:.1f}" y="{y + dy:.1f}" font-size="11" text-anchor="middle" paint-order="stroke" '
            f'stroke="#fafafa" stroke-width="3">{html.escape(text)}</text>'
        )

    el = [f'<rect x="0" y="0" width="{W:.1f}" height="{H:.1f}" fill="#fafafa"/>']
    (rx0, ry0), (rx1, ry1) = xy((-half[0], half[1])), xy((half[0], -half[1]))
    el.append(
        f'<rect x="{rx0:.1f}" y="{ry0:.1f}" width="{rx1 - rx0:.1f}" height="{ry1 - ry0:.1f}" fill="none" stroke="#888" stroke-width="4"/>'
    )
    for o in t["objects"]:
        target = o["id"] == t["target_id"]
        el.append(
            circle(
                o["centre"],
                o["radius"],
                "#cfe8ff" if not target else "#d9f7d9",
                stroke="#2a2" if target else "#557",
                width=2.5 if target else 1.0,
            )
        )
        name = o["id"] if o["id"] == o["class"] else f"{o['id']} ({o['class']})"
        el.append(label(o["centre"], name, dy=-o["radius"] * s - 3))
    if plan:
        C = MAP_COLOURS
        el.append(circle(plan["centre"], plan["radius"], "none", stroke=C["plan"], dash="4 3", cls="orbit"))
        for ob in plan["obstacles"]:
            el.append(circle((ob["x"], ob["y"]), ob["radius"], "none", stroke="#c66", width=0.8, dash="2 2"))
        skipped, blocked = set(lr.get("skipped", [])), set(lr.get("blocked", []))
        for i, vp in enumerate(plan["viewpoints"]):
            if i in blocked:
                el.append(cross(vp, C["blocked"], 4.0, 2.0, cls="blocked"))
            elif i in skipped:
                el.append(circle(vp, 0.06, "none", stroke=C["skipped"], width=2.0, cls="skipped"))
            else:
                el.append(circle(vp, 0.03, C["plan"], stroke="none", cls="viewpoint"))
    el.append(poly(lr.get("path_truth", []), MAP_COLOURS["path_truth"], 5.0, cls="path-truth"))
    el.append(poly(lr.get("path_odometry", []), MAP_COLOURS["path_odometry"], 1.4, "5 3", cls="path-odometry"))
    for q in (lr.get("views") or {}).get("odometry", []):
        el.append(circle(q, 0.04, MAP_COLOURS["view"], stroke="none", cls="view"))
    for q in lr.get("bump_poses", []):
        x, y = xy(q)
        el.append(
            f'<path class="bump" d="M{x:.1f},{y - 7:.1f} L{x + 6:.1f},{y + 5:.1f} L{x - 6:.1f},{y + 5:.1f} Z" '
            f'fill="{MAP_COLOURS["bump"]}"/>'
        )
    el.append(circle(t["person"], 0.3, "#f0d0b0", stroke="#864"))
    el.append(label(t["person"], "person", dy=4))
    rs = t["robot_start"]
    el.append(circle(rs, 0.177, "#ddd", stroke=MAP_COLOURS["start"], width=1.5, cls="start"))
    el.append(line(rs, (rs[0] + 0.3 * math.cos(rs[2]), rs[1] + 0.3 * math.sin(rs[2])), MAP_COLOURS["start"], 2))
    el.append(label(rs, "start", dy=-0.2 * s - 3))
    if lr.get("path_truth"):
        end = lr["path_truth"][-1]
        x, y = xy(end)
        el.append(f'<rect class="end" x="{x - 5:.1f}" y="{y - 5:.1f}" width="10" height="10" fill="{MAP_COLOURS["end"]}"/>')
        el.append(label(end, "end", dy=-8))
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
        el.append(cross(cands[ti]["centroid_world"], "#e0c", 6.0, 3.0, cls="chosen"))
    bar = 1.0 * s
    el.append(
        f'<line x1="10" y1="{H - 10:.1f}" x2="{10 + bar:.1f}" y2="{H - 10:.1f}" stroke="#000" stroke-width="2"/>'
        f'<text x="12" y="{H - 14:.1f}" font-size="10">1 m</text>'
    )
    return _svg_open(W, H, f"map of episode {record['episode']}", max_px=size) + "".join(el) + "</svg>"


MAP_LEGEND = [
    ("#2a2", "true ray (dashes)"),
    ("#e22", "estimated ray"),
    ("#e0c", "chosen object (x)"),
    (MAP_COLOURS["path_truth"], "true path (wide)"),
    (MAP_COLOURS["path_odometry"], "odometry path (dashes)"),
    (MAP_COLOURS["plan"], "orbit plan and viewpoints"),
    (MAP_COLOURS["view"], "views taken"),
    (MAP_COLOURS["skipped"], "skipped viewpoint (ring)"),
    (MAP_COLOURS["blocked"], "blocked viewpoint (x), bump (triangle)"),
    (MAP_COLOURS["start"], "robot start"),
    (MAP_COLOURS["end"], "end of the orbit (square)"),
]


# --------------------------------------------------------------------------- the page
CSS = """*{box-sizing:border-box}
body{font-family:system-ui,sans-serif;margin:0 auto;padding:12px;color:#222;max-width:1100px;overflow-wrap:anywhere}
h1{font-size:1.4em}h2{font-size:1.2em;margin-top:1.4em}h3{font-size:1.05em}
table{border-collapse:collapse;margin:8px 0}td,th{border:1px solid #ccc;padding:3px 8px;text-align:left;font-size:13px;overflow-wrap:normal}
th{background:#eee}.ok{color:#080}.bad{color:#c00;font-weight:bold}.ep{border-top:2px solid #ccc;margin-top:18px;padding-top:8px}
.scroll{max-width:100%;overflow-x:auto}.row{display:flex;gap:12px;flex-wrap:wrap;align-items:flex-start}
.row>*{flex:1 1 300px;min-width:0;max-width:100%}
.charts{display:grid;grid-template-columns:repeat(auto-fit,minmax(min(100%,440px),1fr));gap:12px}
img,svg{max-width:100%;height:auto}a.thumb img{border:1px solid #ccc;display:block}
.legend{font-size:12px;color:#555}figure.chart{margin:0}.views{display:flex;flex-wrap:wrap;gap:3px}.views img{border:1px solid #ccc}
figcaption{font-weight:600;font-size:14px;margin:4px 0}
.sw{display:inline-block;width:12px;height:12px;margin:0 4px 0 10px;vertical-align:middle}
@media (max-width:640px){table.cards thead{display:none}
table.cards,table.cards tbody,table.cards tr,table.cards td{display:block;width:100%}
table.cards tr{border:1px solid #ccc;margin:8px 0}
table.cards td{border:none;border-bottom:1px solid #eee;display:flex;justify-content:space-between;gap:8px}
table.cards td::before{content:attr(data-label);font-weight:600;color:#555}}"""

STAGE_ORDER = ("build", "render", "detect", "gesture", "segment", "direction", "objects", "target", "descriptor", "recognize")


def _mark(v: Any) -> str:
    if v is None:
        return "-"
    return '<span class="ok">right</span>' if v else '<span class="bad">wrong</span>'


def _table(head: list[str], rows: list[list[Any]], cards: bool = False) -> str:
    """A table in a sideways-scrolling box; ``cards``: on a phone every row becomes a card of label: value lines."""
    h = "".join(f"<th>{html.escape(str(x))}</th>" for x in head)
    b = "".join("<tr>" + "".join(f'<td data-label="{html.escape(str(k))}">{x}</td>' for k, x in zip(head, r)) + "</tr>" for r in rows)
    cls = ' class="cards"' if cards else ""
    return f'<div class="scroll"><table{cls}><thead><tr>{h}</tr></thead><tbody>{b}</tbody></table></div>'


def machine_name() -> str:
    """The CPU model and the cores this process may use (the timings' machine)."""
    import os

    from sim.bench import machine_info

    m = machine_info(len(os.sched_getaffinity(0)))
    return f"{m['cpu']}, {m['cores_used']} of {m['cores']} cores"


def confusion_table(episodes: list) -> str:
    """What the robot answered against what the object was (new to the memory, or known), with how many
    of those episodes were right in the end."""
    cols = ("new", "recognised", "no-target", "not-pointing")
    rows: dict[str, dict[str, int]] = {}
    for e in episodes:
        r = e.record
        if not r["truth"]["is_pointing"]:
            truth = "not pointing"
        elif r["truth"]["target_class"] is None or not r["checks"]["target_visible"]:
            truth = "target out of view"
        else:
            truth = "known object" if r["checks"]["target_known"] else "new object"
        row = rows.setdefault(truth, {k: 0 for k in cols + ("right", "wrong")})
        row[r["decision"]["answer"]] += 1
        row["right" if r["checks"]["episode_correct"] else "wrong"] += 1
    order = ("new object", "known object", "target out of view", "not pointing")

    def counts(k: str) -> list[str]:
        wrong = rows[k]["wrong"]
        return [f'<span class="ok">{rows[k]["right"]}</span>', f'<span class="{"bad" if wrong else "ok"}">{wrong}</span>']

    body = [[f"<b>{k}</b>"] + [str(rows[k][c]) for c in cols] + counts(k) for k in order if k in rows]
    return _table(
        ["truth \\ answer", "said new", "said recognised", "said no target", "said not pointing", "right", "wrong"], body, cards=True
    )


_CLASS_REF = re.compile(r"class (\d+)")
_NOVEL = re.compile(r"distance ([0-9.]+) > ([0-9.]+)")


def _names(reason: str, names: dict[int, str | None]) -> str:
    """A recognition reason with class ids replaced by the classes' names."""
    return _CLASS_REF.sub(lambda m: f"class {names.get(int(m.group(1))) or m.group(1)}", reason)


def recognition_html(rec: dict[str, Any] | None, names: dict[int, str | None], decision: str) -> str:
    """The recognition's answer by class name, with its distance against the class's threshold as a bar."""
    if not rec:
        return "recognition: not asked"
    if rec["found"]:
        ratio = max(0.0, 1.0 - float(rec["confidence"] or 0.0))  # knn decision: confidence = 1 - distance / threshold
        return (
            f"recognition: <b>{html.escape(str(rec['name']))}</b>, distance {ratio:.2f} of its threshold {ratio_bar(ratio)}"
            if decision == "knn"
            else f"recognition: <b>{html.escape(str(rec['name']))}</b>"
        )
    text = f"recognition: {html.escape(_names(rec['reason'] or 'not recognised', names))}"
    m = _NOVEL.search(rec["reason"] or "")
    if m and float(m.group(2)) > 0:
        text += f" ({float(m.group(1)) / float(m.group(2)):.1f} times the threshold) {ratio_bar(float(m.group(1)) / float(m.group(2)))}"
    return text


def candidates_html(r: dict[str, Any]) -> str:
    """The floor-object candidates with their angle to the ray and score; the chosen one marked."""
    cands = (r["stages"].get("objects") or {}).get("candidates", [])
    if not cands:
        return ""
    t = r["stages"].get("target") or {}
    ang, sc = t.get("min_angle_deg") or [], t.get("scores") or []
    rows = []
    for c in cands:
        i = c["index"]
        chosen = i == t.get("index")
        a = ang[i] if i < len(ang) and ang[i] is not None else None
        v = sc[i] if i < len(sc) and sc[i] is not None else None
        rows.append(
            [
                f"<b>{i} (chosen)</b>" if chosen else str(i),
                str(c["n_points"]),
                f"{c['height']:.2f}",
                "-" if a is None else f"{a:.1f}",
                "-" if v is None else f"{v:.2f}",
            ]
        )
    return _table(["candidate", "points", "height (m)", "angle to ray (deg)", f"score ({t.get('method', '')})"], rows)


def _episode_html(e: Any, out: Path, names: dict[int, str | None], decision: str) -> str:
    """One episode: its thumbnail (linking to the full overlay PNG), rays, candidates, recognition, orbit and map."""
    esc, r = html.escape, e.record
    stem = f"episodes/{e.index:03d}"
    img, links = "", [f'<a href="{stem}.json">record {stem}.json</a>']
    if e.overlay is not None:
        (out / f"{stem}_overlay.png").write_bytes(png_bytes(e.overlay))
        thumb = base64.b64encode(jpeg_thumbnail(e.overlay)).decode()
        img = (
            f'<a class="thumb" href="{stem}_overlay.png"><img alt="overlay of episode {e.index}" width="320" '
            f'src="data:image/jpeg;base64,{thumb}"/></a>'
        )
        links.append(f'<a href="{stem}_overlay.png">overlay {stem}_overlay.png</a>')
    d, c = r["decision"], r["checks"]
    est = (r["stages"].get("direction") or {}).get("ray_world")
    tr = r["truth"]["ray_world"]
    fmt = lambda ray: "none" if not ray else "direction (" + ", ".join(f"{v:.2f}" for v in ray["direction"]) + ")"  # noqa: E731
    lr = r["stages"].get("learning")
    info = [
        f"answer <b>{esc(d['answer'])}</b>"
        + (f" {esc(str(d['class']))}" if d["class"] else "")
        + f"; truth {esc(str(r['truth']['target_class']))}: {_mark(c['episode_correct'])}",
        f"estimated ray {fmt(est)}, true ray {fmt(tr)}: "
        + ("no estimate" if c["ray_error_deg"] is None else f"<b>{c['ray_error_deg']:.1f} deg</b> apart"),
        recognition_html(r["stages"].get("recognition"), names, decision),
        f"stopped at: {esc(str(r['stages']['stopped_at']))} {esc(r['stages']['reason'])}" if r["stages"]["stopped_at"] else "",
        ""
        if lr is None
        else f"orbit: radius {lr['plan']['radius'] if lr['plan'] else '-'} m, {lr['views']['n']} views, "
        f"coverage {lr['views']['coverage_deg']} deg, {len(lr['skipped'])} skipped, {len(lr['blocked'])} blocked, "
        f"{lr['bumps']} bumps, {lr['drive_s']} s driving; "
        f"{'learned as ' + esc(str(lr['label'])) if lr['learned'] else 'not learned: ' + esc(lr['reason'])}",
        " · ".join(links),
    ]
    strip = ""
    if getattr(e, "views", ()):
        imgs = "".join(
            f'<img class="view" alt="view {k + 1}" width="64" height="64" '
            f'src="data:image/jpeg;base64,{base64.b64encode(jpeg_thumbnail(v, 96, 70)).decode()}"/>'
            for k, v in enumerate(e.views)
        )
        learned = f"learned as {esc(str(lr['label']))}" if lr is not None and lr["learned"] else "not learned"
        strip = f'<p class="legend">the {len(e.views)} views of the orbit ({learned}):</p><div class="views">{imgs}</div>'
    return (
        f'<section class="ep" id="ep{e.index}"><h3>Episode {e.index}: {esc(r["scene"]["file"])} (seed {r["seed"]})</h3>'
        f'<p>{"<br>".join(x for x in info if x)}</p><div class="row"><div>{img}{candidates_html(r)}</div>'
        f"<div>{map_svg(r)}</div></div>{strip}</section>"
    )


def _memory_html(memory: Any) -> str:
    """The learned classes and the memory tree, drawn to the page's width, its leaves labelled with view counts."""
    classes = list(memory.classes)
    tree = memory.tree_svg()
    for c in classes:
        name = html.escape(str(c.name if c.name is not None else f"class {c.id}"))
        tree = tree.replace(f">{name}</text>", f">{name} ({c.n_views} views)</text>", 1)
    tree = re.sub(
        r'<svg xmlns="http://www.w3.org/2000/svg" width="(\d+)" height="(\d+)"',
        r'<svg xmlns="http://www.w3.org/2000/svg" width="100%" viewBox="0 0 \1 \2" role="img" aria-label="memory tree" '
        r'style="max-width:\1px"',
        tree,
        count=1,
    )
    return (
        _table(["class id", "class name", "views learned"], [[c.id, html.escape(str(c.name)), c.n_views] for c in classes])
        + '<p class="legend">The memory tree: grey circles are the tree\'s split nodes (each a classifier between its two '
        "subtrees), blue squares its leaves, one per learned class, labelled with the class name and its views.</p>" + tree
    )


def write_report(out: str | Path, episodes: list, memory: Any, summary: dict[str, Any]) -> Path:
    """Write ``out/report.html`` (and the overlay PNGs it links to); return its path."""
    out = Path(out)
    esc = html.escape
    names = {c.id: c.name for c in memory.classes}
    decision = getattr(getattr(memory, "config", None), "decision", "knn")
    cfg = summary["config"]
    parts = [
        "<!doctype html><html lang='en'><head><meta charset='utf-8'>"
        "<meta name='viewport' content='width=device-width, initial-scale=1'>"
        f"<title>pointcog run: {esc(summary['source'])}</title><style>{CSS}</style></head><body>",
        f"<h1>pointcog run: {esc(summary['source'])}</h1>",
        f"<p>{summary['episodes']} episode(s); boxes: {esc(cfg['boxes'])}; seed: "
        f"{cfg['seed'] if cfg['seed'] is not None else 'from the scenes'}; memory: MemoryConfig.ours(), descriptor "
        f"{esc(cfg['descriptor'])}; total {summary['timings']['total_s']:.1f} s"
        + ("; <b>partial run (interrupted)</b>" if summary.get("partial") else "")
        + "</p>",
        "<h2>Summary</h2>",
        confusion_table(episodes),
        _table(["decision", "right", "wrong"], [[k, v["right"], v["wrong"]] for k, v in summary["decisions"].items()]),
        '<div class="charts">',
        timing_chart(summary["timings"]["median_ms"], machine_name()),
        ray_error_chart(episodes),
        target_angle_chart(episodes),
        "</div>",
    ]
    rows = []
    for e in episodes:
        r = e.record
        c, d = r["checks"], r["decision"]
        lr = r["stages"].get("learning")
        rows.append(
            [
                f'<a href="#ep{e.index}">{e.index}</a>',
                esc(r["scene"]["file"].rsplit("/", 1)[-1]),
                esc(d["answer"]),
                esc(str(d["class"] or "")),
                esc(str(d["learned_as"] or "")),
                esc(str(r["truth"]["target_class"])),
                _mark(c["pointing_correct"]),
                _mark(c["target_correct"]),
                _mark(c["new_correct"]),
                _mark(c["class_correct"]),
                "-" if lr is None else f"{lr['views']['n']} ({lr['views']['coverage_deg']:.0f} deg)",
                "-" if c["ray_error_deg"] is None else f"{c['ray_error_deg']:.1f}",
                _mark(c["episode_correct"]),
                f"{e.timings_ms.get('episode', 0) / 1e3:.1f}",
                f'<a href="episodes/{e.index:03d}.json">json</a>',
            ]
        )
    parts += [
        "<h2>Episodes</h2>",
        _table(
            [
                "#",
                "scene",
                "answer",
                "answered class",
                "learned as",
                "true class",
                "pointing ok",
                "target ok",
                "new/known ok",
                "class ok",
                "orbit views",
                "ray error (deg)",
                "episode",
                "time (s)",
                "record",
            ],
            rows,
            cards=True,
        ),
    ]
    parts += ["<h2>Learned memory</h2>", _memory_html(memory)]
    legend = "".join(f'<span class="sw" style="background:{c}"></span>{esc(t)}' for c, t in MAP_LEGEND)
    parts.append(
        '<p class="legend">Overlays (click for the full image): boxes used (yellow), floor-object candidates (cyan), '
        "the chosen object (magenta), the true target (green outline), estimated ray (red), true ray (green).</p>"
        f'<p class="legend">Maps: objects (the target in green), person, {legend}.</p>'
    )
    parts += [_episode_html(e, out, names, decision) for e in episodes]
    parts.append('<p class="legend"><a href="summary.json">summary.json</a> · <a href="memory.json">memory.json</a></p></body></html>')
    path = out / "report.html"
    path.write_text("\n".join(parts))
    return path
