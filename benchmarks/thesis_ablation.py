"""The thesis baseline audited: Table 2.7 for every direction method, then one-change ablations of ``thesis``.

On a dataset (``pointcog dataset --sampler thesis ...``, README "Thesis baseline"), ground-truth hand and
human boxes. First Table 2.7 (mean angle error, shares under 10/20/30 deg, overall and by band) for every
direction method, from ``pointcog.evaluation.eval_direction`` (each method on its own segmentation). Then the
``thesis`` method at its defaults and rows that each change one thing and say how far the mean moves:

- the sign of v_pd: each ``ThesisReading.sign``, the truth's sign ("oracle": the axis error alone), the human
  centre as the person's 3D centroid from the true instance mask instead of the box centre;
- the plane searches: each other ``ThesisReading`` reading, Table 2.8's parameter rows (read as Table 2.2's
  order and in its caption's order);
- the hand segment: ours (pointcog.segment.OURS) instead of the thesis's, the true hand pixels (instance mask);
- the depth: the same scenes stored with another sensor profile (``--profile-data NAME=DIR,...``);
- the oracle sign on the true hand pixels: what the geometry can do at best;
- the defaults split by where the finger points (towards the camera or across; steeper than 30 deg down or not),
  and how often the sign rule would turn the TRUE direction backwards (it needs the pointing within 90 deg of
  hand centre - human centre, which points up and out of the torso while a finger at a floor object points down).

Every row also gives the mean over the estimates under 30 deg: Table 2.7's caption says "average accuracy for
30 deg", and its 14.34 deg fits that mean of its own shares (27.8/66.6/87.1 %: 14.2 deg with the errors spread
evenly within each 10 deg bin) and not a mean over all frames (which those shares put at 16.2 deg or more).

    .venv/bin/python benchmarks/thesis_ablation.py --data /tmp/helperB/thesis \\
        [--profile-data kinect=/tmp/helperB/thesis-kinect,clean=/tmp/helperB/thesis-clean] [--limit N] [--json]
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

import numpy as np  # noqa: E402

from pointcog import direction as direction_stage  # noqa: E402
from pointcog import evaluation  # noqa: E402
from pointcog import segment as segment_stage  # noqa: E402
from pointcog.data import Dataset  # noqa: E402
from pointcog.direction import DirectionConfig, ThesisConfig, ThesisReading  # noqa: E402
from pointcog.segment import OURS, THESIS, HandSegment  # noqa: E402
from pointcog.types import BANDS, INSTANCE_IDS  # noqa: E402

THESIS_TABLE_2_7 = {"mean_deg": 14.34, "under_10": 0.278, "under_20": 0.666, "under_30": 0.871}


@dataclass(frozen=True)
class Row:
    """One ablation row: a name, what it changes, and how to get the frame's error."""

    name: str
    change: str
    segment: str = "thesis"  # "thesis", "ours" or "mask"
    human: str = "box"  # "box" (the pipeline's human_center), "points" (box_points_centre) or "mask" (true mask)
    config: DirectionConfig = DirectionConfig(method="thesis")
    oracle_sign: bool = False
    data: str = ""  # "" = the main dataset; else a --profile-data name


def _reading(**kw: str) -> DirectionConfig:
    return DirectionConfig(method="thesis", thesis=ThesisConfig(reading=replace(ThesisReading(), **kw)))


def _params(n1: int, s1: float, n2: int, s2: float) -> DirectionConfig:
    return DirectionConfig(method="thesis", thesis=ThesisConfig(n1=n1, sigma1=s1, n2=n2, sigma2=s2))


def rows(profiles: tuple[str, ...]) -> list[Row]:
    """The thesis method at its defaults, then one change per row."""
    out = [Row("thesis", "defaults: THESIS segment, human-centre sign, Table 2.2 (N1,s1,N2,s2) = (3,2,2,2)")]
    for sign in ("part", "arm", "extent"):
        out.append(Row(f"sign={sign}", f"ThesisReading.sign={sign!r}", config=_reading(sign=sign)))
    out.append(Row("sign=oracle", "the truth's sign (the axis error alone)", oracle_sign=True))
    out.append(
        Row(
            "human=box-points",
            "human centre = the centroid of the human box's points within 0.3 m of its median depth (a human segment), not the box centre",
            human="points",
        )
    )
    out.append(Row("human=mask-centroid", "human centre = the person's 3D centroid (true mask), not the box centre", human="mask"))
    out.append(Row("planes=span", "ThesisReading.planes='span' (end planes included)", config=_reading(planes="span")))
    out.append(Row("width=slab", "ThesisReading.width='slab' (|d| < delta / (2 sigma))", config=_reading(width="slab")))
    out.append(
        Row(
            "search=independent",
            "ThesisReading.search='independent' (H2 = both densest neighbourhoods)",
            config=_reading(search="independent"),
        )
    )
    out.append(Row("axis=offset", "ThesisReading.axis='offset' (hand centre -> H2 centroid)", config=_reading(axis="offset")))
    for (n1, s1), (n2, s2) in evaluation.SWEEP[1:]:
        out.append(Row(f"N1={n1},s1={s1:g};N2={n2},s2={s2:g}", "Table 2.8 row, Table 2.2's order", config=_params(n1, s1, n2, s2)))
    for (a, sa), (b, sb) in evaluation.SWEEP:  # the caption's order: (N2, sigma2), (N1, sigma1)
        out.append(Row(f"N1={b},s1={sb:g};N2={a},s2={sa:g}", "Table 2.8 row, the caption's order", config=_params(b, sb, a, sa)))
    out.append(Row("segment=ours", "pointcog.segment.OURS instead of THESIS", segment="ours"))
    out.append(Row("segment=mask", "the true hand pixels in the box (instance mask) instead of THESIS", segment="mask"))
    out.append(
        Row("segment=mask+oracle", "true hand pixels and the truth's sign: the geometry's own error", segment="mask", oracle_sign=True)
    )
    out.append(Row("planes=span+oracle", "end planes included and the truth's sign", config=_reading(planes="span"), oracle_sign=True))
    for p in profiles:
        out.append(Row(f"depth={p}", f"the same scenes with the {p!r} sensor profile", data=p))
        out.append(Row(f"depth={p}+sign=arm", f"the {p!r} profile and ThesisReading.sign='arm'", data=p, config=_reading(sign="arm")))
        out.append(Row(f"depth={p}+oracle", f"the {p!r} profile and the truth's sign", data=p, oracle_sign=True))
    return out


def mask_segment(s: Any, like: HandSegment) -> HandSegment:
    """The true hand pixels inside the hand box with valid depth, as a HandSegment (arm points: ``like``'s)."""
    x0, y0, x1, y1 = (int(round(v)) for v in s.truth.hand_box)
    h, w = s.mask.shape
    x0, y0, x1, y1 = max(0, x0), max(0, y0), min(w, x1), min(h, y1)
    sub = s.mask[y0:y1, x0:x1] == INSTANCE_IDS["hand"]
    z = s.frame.depth[y0:y1, x0:x1]
    v, u = np.nonzero(sub & np.isfinite(z) & (z > 0))
    if len(v) < 5:
        return HandSegment(found=False, reason="fewer than 5 true hand pixels with depth")
    k = s.frame.intrinsics
    zz = z[v, u].astype(np.float64)
    pts = np.stack([(u + x0 - k.cx) / k.fx * zz, (v + y0 - k.cy) / k.fy * zz, zz], axis=1)
    return HandSegment(
        found=True,
        points=pts,
        pixels=np.stack([u + x0, v + y0], axis=1).astype(np.int32),
        arm_points=like.arm_points,
        rgb=s.frame.rgb,
        depth=s.frame.depth,
        intrinsics=k,
        box=(x0, y0, x1, y1),
    )


def mask_human_centre(s: Any) -> np.ndarray | None:
    """The 3D centroid of the person's pixels with depth (true instance mask)."""
    v, u = np.nonzero((s.mask == INSTANCE_IDS["human"]) & (s.frame.depth > 0))
    if len(v) < 10:
        return None
    k = s.frame.intrinsics
    z = s.frame.depth[v, u].astype(np.float64)
    return np.stack([(u - k.cx) / k.fx * z, (v - k.cy) / k.fy * z, z], axis=1).mean(axis=0)


def box_points_centre(s: Any, slab: float = 0.3) -> np.ndarray | None:
    """The centroid of the human box's 3D points within ``slab`` m of the depth the pipeline's human centre uses
    (the median of the box's central half): the person's points rather than the box's centre pixel."""
    c = direction_stage.human_center(s.frame, s.truth.human_box)
    if c is None:
        return None
    h, w = s.frame.depth.shape
    x0, y0, x1, y1 = segment_stage.box_pixels(s.truth.human_box, h, w)
    z = s.frame.depth[y0:y1, x0:x1]
    v, u = np.nonzero(np.isfinite(z) & (z > 0) & (np.abs(z - c[2]) < slab))
    if len(v) < 10:
        return c
    k = s.frame.intrinsics
    zz = z[v, u].astype(np.float64)
    return np.stack([(u + x0 - k.cx) / k.fx * zz, (v + y0 - k.cy) / k.fy * zz, zz], axis=1).mean(axis=0)


def _frame_errors(s: Any, table: list[Row]) -> dict[str, float | None]:
    """Every row's error on one sample (rows on other data are left out)."""
    t = s.truth
    segs: dict[str, HandSegment] = {"thesis": segment_stage.run(s.frame, t.hand_box, THESIS)}
    centres: dict[str, Callable[[], np.ndarray | None]] = {
        "box": lambda: direction_stage.human_center(s.frame, t.human_box),
        "mask": lambda: mask_human_centre(s),
        "points": lambda: box_points_centre(s),
    }
    got: dict[str, np.ndarray | None] = {}
    out: dict[str, float | None] = {}
    for r in table:
        if r.segment not in segs:
            segs[r.segment] = segment_stage.run(s.frame, t.hand_box, OURS) if r.segment == "ours" else mask_segment(s, segs["thesis"])
        if r.human not in got:
            got[r.human] = centres[r.human]()
        seg = segs[r.segment]
        est = direction_stage.run(seg, got[r.human], r.config) if seg.found else None
        if est is None or est.ray is None:
            out[r.name] = None
            continue
        e = evaluation.angle_deg(est.ray.direction, t.ray_camera.direction)
        out[r.name] = min(e, 180.0 - e) if r.oracle_sign else e
    return out


def _summary(errors: list[float | None], bands: list[str | None]) -> dict[str, Any]:
    out = evaluation.summarize(errors)
    under = [e for e in errors if e is not None and e < 30]
    out["mean_under_30_deg"] = round(float(np.mean(under)), 3) if under else None
    out["backwards"] = round(sum(1 for e in errors if e is not None and e > 90) / max(len(errors), 1), 4)
    out["bands"] = {b: evaluation.summarize([e for e, bb in zip(errors, bands) if bb == b]) for b in BANDS}
    return out


def _towards_camera(s: Any) -> bool:
    """The true direction within 60 deg of the line from the hand to the camera (the thesis's failure case)."""
    r = s.truth.ray_camera
    to_cam = -np.asarray(r.origin, float) / np.linalg.norm(r.origin)
    return float(np.asarray(r.direction, float) @ to_cam) > 0.5


def _depression_deg(s: Any) -> float:
    """How far the true pointing direction points below the horizontal (world frame, z up), degrees."""
    d = np.asarray(s.truth.ray_world.direction, float)
    return math.degrees(math.asin(float(np.clip(-d[2] / np.linalg.norm(d), -1, 1))))


def _rule_wrong(s: Any) -> dict[str, bool | None]:
    """Would the thesis's sign rule turn the TRUE direction backwards? (true direction . (hand centre - human
    centre) < 0), with the box-centre human centre and with the person's centroid (true mask)."""
    t = s.truth
    seg = segment_stage.run(s.frame, t.hand_box, THESIS)
    if not seg.found:
        return {"box": None, "points": None, "mask": None}
    c, d = seg.points.mean(axis=0), np.asarray(t.ray_camera.direction, float)
    out: dict[str, bool | None] = {}
    for name, h in (
        ("box", direction_stage.human_center(s.frame, t.human_box)),
        ("points", box_points_centre(s)),
        ("mask", mask_human_centre(s)),
    ):
        out[name] = None if h is None else bool(float(d @ (c - h)) < 0)
    return out


def _split(name: str, errors: list[float | None], bands: list[str | None], keep: list[bool]) -> tuple[str, dict[str, Any]]:
    return name, _summary([e for e, k in zip(errors, keep) if k], [b for b, k in zip(bands, keep) if k])


def ablate(samples: dict[str, list[Any]], table: list[Row]) -> dict[str, Any]:
    """Each row's summary and its mean's change from the first row (same data), then the first row split by where
    the finger points, and how often the sign rule would turn the true direction backwards."""
    per: dict[str, list[float | None]] = {r.name: [] for r in table}
    bands: dict[str, list[str | None]] = {}
    towards: list[bool] = []
    steep: list[bool] = []
    wrong: list[dict[str, bool | None]] = []
    for name, ss in samples.items():
        mine = [r for r in table if r.data == name]
        bands[name] = [s.truth.band for s in ss]
        for s in ss:
            for k, v in _frame_errors(s, mine).items():
                per[k].append(v)
            if name == "":
                towards.append(_towards_camera(s))
                steep.append(_depression_deg(s) >= 30.0)
                wrong.append(_rule_wrong(s))
    out: dict[str, Any] = {}
    base = None
    for r in table:
        summ = _summary(per[r.name], bands[r.data])
        base = summ["mean_deg"] if base is None else base
        summ["change"] = r.change
        summ["delta_mean_deg"] = None if summ["mean_deg"] is None else round(summ["mean_deg"] - base, 3)
        out[r.name] = summ
    first, b0 = per[table[0].name], bands[""]
    for name, keep in (
        ("thesis, towards the camera", towards),
        ("thesis, across the view", [not t for t in towards]),
        ("thesis, >= 30 deg downwards", steep),
        ("thesis, < 30 deg downwards", [not t for t in steep]),
    ):
        k, v = _split(name, first, b0, keep)
        out[k] = v
    rule: dict[str, Any] = {}
    for centre in ("box", "points", "mask"):
        rule[centre] = {b: _share([w[centre] for w, bb in zip(wrong, b0) if bb == b]) for b in BANDS}
        rule[centre]["all"] = _share([w[centre] for w in wrong])
        rule[centre][">=30deg down"] = _share([w[centre] for w, st in zip(wrong, steep) if st])
        rule[centre]["<30deg down"] = _share([w[centre] for w, st in zip(wrong, steep) if not st])
    return {"rows": out, "sign_rule_on_the_true_direction": rule}


def _share(flags: list[bool | None]) -> float | None:
    got = [f for f in flags if f is not None]
    return round(sum(got) / len(got), 4) if got else None


def _pct(v: float | None) -> str:
    return "  -  " if v is None else f"{100 * v:5.1f}"


def _deg(v: float | None) -> str:
    return "   -  " if v is None else f"{v:6.2f}"


def print_table(table27: dict[str, Any], ablation: dict[str, Any], n: int) -> None:
    print(f"Table 2.7 on {n} pointing frames (ground-truth boxes); thesis, real Kinect data: 14.34 deg, 27.8/66.6/87.1 %")
    print(f"{'method':<10} {'mean':>6} {'<10':>5} {'<20':>5} {'<30':>5} {'fail':>4} | " + " | ".join(f"{b:>4} mean <30" for b in BANDS))
    for m, e in table27["methods"].items():
        bands = " | ".join(f"{_deg(e['bands'][b]['mean_deg'])} {_pct(e['bands'][b]['under_30'])}" for b in BANDS)
        print(
            f"{m:<10} {_deg(e['mean_deg'])} {_pct(e['under_10'])} {_pct(e['under_20'])} {_pct(e['under_30'])} {e['failures']:>4} | {bands}"
        )
    print()
    print(
        "Ablations of 'thesis' (one change per row; mean<30 = mean of the errors under 30 deg, Table 2.7's "
        "'average accuracy for 30 deg'; back = share over 90 deg)"
    )
    print(
        f"{'row':<28} {'mean':>6} {'delta':>6} {'mean<30':>7} {'<10':>5} {'<20':>5} {'<30':>5} {'back':>5} | "
        + " ".join(f"{b:>6}" for b in BANDS)
    )
    for name, e in ablation["rows"].items():
        delta = e.get("delta_mean_deg")
        print(
            f"{name:<28} {_deg(e['mean_deg'])} {_deg(delta) if delta is not None else '      '} "
            f"{_deg(e['mean_under_30_deg']):>7} {_pct(e['under_10'])} {_pct(e['under_20'])} {_pct(e['under_30'])} "
            f"{_pct(e['backwards'])} | " + " ".join(_deg(e["bands"][b]["mean_deg"]) for b in BANDS) + f"  (n={e['n']})"
        )
    print()
    print("The thesis's sign rule applied to the TRUE direction: share of frames it turns backwards")
    for centre, r in ablation["sign_rule_on_the_true_direction"].items():
        what = {
            "box": "human box centre (the pipeline's)",
            "points": "human box's points (0.3 m slab)",
            "mask": "person's centroid (true mask)",
        }[centre]
        print(f"  {what:<34} " + "  ".join(f"{k} {_pct(v)}" for k, v in r.items()))


def _methods() -> tuple[str, ...]:
    """Every direction method that can run here (the learned ones need their shipped model)."""
    ok = []
    for m in direction_stage.METHODS:
        try:
            if m in getattr(direction_stage, "LEARNED", ()):
                from pointcog import direction_net

                direction_net.shared(None)
            ok.append(m)
        except Exception as exc:  # noqa: BLE001 - a missing model or extra: the method is left out, said why
            print(f"thesis_ablation: {m!r} left out ({type(exc).__name__}: {exc})", file=sys.stderr)
    return tuple(ok)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--data", required=True, help="a dataset folder (pointcog dataset --sampler thesis ...)")
    ap.add_argument("--profile-data", default="", help="NAME=DIR,...: the same scenes with other depth profiles")
    ap.add_argument("--limit", type=int, default=None, help="only the first N pointing frames (a quick look)")
    ap.add_argument("--json", action="store_true", help="print the results as JSON")
    args = ap.parse_args(argv)
    extra = dict(kv.split("=", 1) for kv in args.profile_data.split(",") if kv.strip())
    samples = {
        name: [s for s in Dataset(d, is_pointing=True) if s.truth.ray_camera is not None and s.truth.hand_box is not None]
        for name, d in {"": args.data, **extra}.items()
    }
    if args.limit:
        samples = {k: v[: args.limit] for k, v in samples.items()}
    table27, _ = evaluation.eval_direction(samples[""], _methods())
    ablation = ablate(samples, rows(tuple(extra)))
    if args.json:
        print(
            json.dumps(
                {"data": args.data, "profile_data": extra, "table_2_7": table27, "ablation": ablation, "thesis_reported": THESIS_TABLE_2_7},
                indent=1,
            )
        )
    else:
        print_table(table27, ablation, len(samples[""]))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
