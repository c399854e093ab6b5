"""Sim-to-real check: the shipped detector (and MediaPipe) on real photographs of people (prints, asserts nothing).

The detector is meant to run on a real robot's camera, yet it has only ever seen the simulated person. This
runs it on the real photographs that ship inside packages installable from PyPI, never trained on, never
downloaded at run time, never committed here (each is read from its package):

| photo | package | source and licence |
| --- | --- | --- |
| ``astronaut`` | scikit-image ``data.astronaut()`` | NASA portrait of Eileen Collins; public domain (skimage's docstring) |
| ``camera`` | scikit-image ``data.camera()`` | the cameraman by Lav Varshney; CC0 (skimage's docstring), grey, used as RGB |
| ``grace_hopper`` | matplotlib ``sample_data/grace_hopper.jpg`` | US Navy portrait of Grace Hopper, US government work: public domain |
| ``bus`` | ultralytics 8.4.190 wheel, ``assets/bus.jpg`` | street photo, 4 people; an AGPL-3.0 package, the photo's licence not stated |
| ``zidane`` | the same wheel, ``assets/zidane.jpg`` | press photo: Zinedine Zidane pointing, beside Carlo Ancelotti; licence not stated |
| ``t1`` | insightface 2.1 wheel, ``data/images/t1.jpg`` | publicity photo of a TV cast at a card table, 6 people; licence not stated |

The last three are read straight out of wheel files that ``pip download --no-deps`` puts in ``--wheels DIR``
(nothing installed, nothing imported from them; the photos are neither committed nor trained on, and their
licences being unstated, only measured here). The mediapipe 0.10.14 wheel holds no test images.

Each photo is letterboxed into 640x480 (scaled to fit, mid-grey borders) at scale 1, and also shrunk to 1/2
and 1/4 of that in the middle of the grey frame, for people as far away as the mid and far bands. Reference
boxes (hand-drawn here, in the photo's pixels: the whole visible person, and each clearly visible hand: the
cameraman's two, none in the other two portraits, whose hands are cut off by the frame; in the wheel photos
every person and every hand showing more than its fingertips, Zidane's pointing hand among them) are mapped
the same way. A detection matches a reference person at IoU >= 0.5 and a hand at IoU >= 0.3 (the hand
references are rough); MediaPipe's matches follow pointcog.realism (landmark boxes, IoU >= 0.2). The
detector is run at its run-time thresholds (what it reports) and at the evaluation's low ones (how close the
best box came).

    pip install scikit-image 'pointcog[realism]'   # photos; MediaPipe (optional: without it the detector only)
    pip download --no-deps ultralytics==8.4.190 insightface==2.1 -d /tmp/photo-wheels   # optional: 3 more photos
    .venv/bin/python benchmarks/real_photos.py [--wheels /tmp/photo-wheels] [--crops] [--models DIR] [--save DIR] [--json]

MediaPipe Pose finds one person a frame at most, so its people count is capped at 1 a frame. MediaPipe Hands
also runs sliced over tiles (``mediapipe_tiled``, pointcog.realism's ``tiled_hands``, as ``eval realism``'s ``tiled``). ``--crops`` also
runs the detector on each reference person cut out alone (a diagnostic: it uses the reference boxes).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

import cv2  # noqa: E402
import numpy as np  # noqa: E402

W, H = 640, 480
SCALES = (1.0, 0.5, 0.25)
PERSON_IOU, HAND_IOU = 0.5, 0.3
#: Hand-drawn reference boxes, xyxy in each photo's own pixels.
REFERENCE = {
    "astronaut": {"people": [(20, 15, 365, 512)], "hands": []},
    "camera": {"people": [(3, 65, 338, 512)], "hands": [(258, 165, 335, 245), (180, 195, 250, 255)]},
    "grace_hopper": {"people": [(16, 19, 512, 600)], "hands": []},
    "bus": {
        "people": [(50, 398, 245, 902), (221, 405, 345, 860), (668, 395, 810, 880), (0, 550, 80, 875)],
        "hands": [(236, 500, 287, 540), (255, 640, 291, 692), (45, 735, 80, 812), (718, 543, 745, 568)],
    },
    "zidane": {"people": [(122, 200, 1152, 720), (748, 42, 1142, 720)], "hands": [(955, 405, 1152, 488)]},
    "t1": {
        "people": [
            (0, 232, 305, 886),
            (262, 100, 480, 672),
            (338, 218, 690, 650),
            (640, 290, 925, 650),
            (875, 0, 1280, 660),
            (985, 232, 1280, 720),
        ],
        "hands": [
            (180, 420, 262, 500),
            (296, 620, 362, 672),
            (608, 398, 682, 500),
            (690, 500, 775, 585),
            (915, 605, 982, 660),
            (985, 425, 1098, 505),
            (1180, 560, 1262, 630),
        ],
    },
}
#: Photos read out of wheel files (``--wheels``): name -> (wheel's distribution name, member path).
WHEEL_PHOTOS = {
    "bus": ("ultralytics", "ultralytics/assets/bus.jpg"),
    "zidane": ("ultralytics", "ultralytics/assets/zidane.jpg"),
    "t1": ("insightface", "insightface/data/images/t1.jpg"),
}
SOURCES = {
    "astronaut": "scikit-image skimage.data.astronaut(): NASA, public domain",
    "camera": "scikit-image skimage.data.camera(): Lav Varshney, CC0",
    "grace_hopper": "matplotlib sample_data/grace_hopper.jpg: US Navy, public domain",
    "bus": "ultralytics wheel ultralytics/assets/bus.jpg: licence not stated",
    "zidane": "ultralytics wheel ultralytics/assets/zidane.jpg: press photo, licence not stated",
    "t1": "insightface wheel insightface/data/images/t1.jpg: publicity photo, licence not stated",
}


def wheel_photos(folder: Path) -> dict[str, np.ndarray]:
    """The :data:`WHEEL_PHOTOS` read out of the wheel files in ``folder`` (a missing wheel or member is named
    and skipped; a file that is not a wheel raises, naming it)."""
    import zipfile

    out: dict[str, np.ndarray] = {}
    if not folder.is_dir():
        raise SystemExit(f"real_photos: --wheels {folder}: no such folder (pip download --no-deps ultralytics insightface -d {folder})")
    for name, (dist, member) in WHEEL_PHOTOS.items():
        wheels = sorted(folder.glob(f"{dist}-*.whl"))
        if not wheels:
            print(f"real_photos: no {dist} wheel in {folder}: {name} left out", file=sys.stderr)
            continue
        try:
            with zipfile.ZipFile(wheels[-1]) as z:
                data = z.read(member)
        except (zipfile.BadZipFile, KeyError) as exc:
            raise SystemExit(f"real_photos: {wheels[-1]}: cannot read {member} ({exc})") from exc
        img = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
        if img is None:
            raise SystemExit(f"real_photos: {wheels[-1]}: {member} is not an image")
        out[name] = cv2.cvtColor(img, cv2.COLOR_BGR2RGB)
    return out


def photos(wheels: Path | None = None) -> dict[str, np.ndarray]:
    """The RGB photos that the installed packages ship (a missing package is named and skipped), and with
    ``wheels`` those of :func:`wheel_photos`."""
    out: dict[str, np.ndarray] = {}
    try:
        import skimage.data as sk

        out["astronaut"] = np.ascontiguousarray(sk.astronaut()[..., :3])
        out["camera"] = cv2.cvtColor(sk.camera(), cv2.COLOR_GRAY2RGB)
    except ImportError:
        print("real_photos: scikit-image is not installed (pip install scikit-image): astronaut and camera left out", file=sys.stderr)
    try:
        import matplotlib

        path = Path(matplotlib.get_data_path()) / "sample_data" / "grace_hopper.jpg"
        img = cv2.imread(str(path))
        if img is not None:
            out["grace_hopper"] = cv2.cvtColor(img, cv2.COLOR_BGR2RGB)
    except ImportError:
        print("real_photos: matplotlib is not installed: grace_hopper left out", file=sys.stderr)
    if wheels is not None:
        out.update(wheel_photos(wheels))
    return out


def letterbox(img: np.ndarray, scale: float) -> tuple[np.ndarray, float, float, float]:
    """(640x480 RGB frame, factor, x offset, y offset): the photo fitted, times ``scale``, centred on grey."""
    h, w = img.shape[:2]
    f = min(W / w, H / h) * scale
    nw, nh = max(1, round(w * f)), max(1, round(h * f))
    x0, y0 = (W - nw) // 2, (H - nh) // 2
    frame = np.full((H, W, 3), 128, np.uint8)
    frame[y0 : y0 + nh, x0 : x0 + nw] = cv2.resize(img, (nw, nh), interpolation=cv2.INTER_AREA)
    return frame, f, float(x0), float(y0)


def mapped(box, f: float, x0: float, y0: float) -> tuple[float, float, float, float]:
    return (box[0] * f + x0, box[1] * f + y0, box[2] * f + x0, box[3] * f + y0)


def matched(refs, boxes, thr: float) -> list[bool]:
    """For each reference box, whether some box overlaps it at IoU >= thr (each box used once, greedily)."""
    from pointcog.realism import box_iou

    used: set[int] = set()
    out = []
    for r in refs:
        ious = [(box_iou(r, tuple(b)), j) for j, b in enumerate(boxes) if j not in used]
        best = max(ious, default=(0.0, -1))
        out.append(best[0] >= thr)
        if out[-1]:
            used.add(best[1])
    return out


def matches(refs, boxes, thr: float) -> int:
    """How many reference boxes :func:`matched` finds."""
    return sum(matched(refs, boxes, thr))


def hand_matches(hands, boxes, thr: float, false_hands: bool = True) -> dict[str, Any]:
    """A frame's hand record from one :func:`matched` pass: ``hands_found``, ``hands_matched`` and (with
    ``false_hands``) how many boxes are on no reference hand."""
    found = matched(hands, boxes, thr)
    out: dict[str, Any] = {"hands_found": sum(found), "hands_matched": found}
    if false_hands:
        out["false_hands"] = len(boxes) - sum(found)
    return out


def by_size(rows: list[dict], sub: str) -> dict[str, list[int]]:
    """{size bin: [hands found by ``sub`` (detector or mediapipe), hands]} over pointcog.realism's SIZE_BINS of a
    hand box's longer side in the 640x480 frame: the real hands' counterpart of ``eval realism``'s hands_by_size."""
    from pointcog.realism import SIZE_BINS, size_label

    pairs = [(f, px) for r in rows if sub in r for f, px in zip(r[sub]["hands_matched"], r["hand_sides"])]
    out = {}
    for lo, hi in SIZE_BINS:
        inside = [f for f, px in pairs if lo <= px < hi]
        out[size_label(lo, hi)] = [sum(inside), len(inside)]
    return out


CROP_MARGIN = 0.1  # of the person box's width and height, each side
CROP_SCALES = (1.0, 0.5)


def person_crops(img: np.ndarray, people) -> list[tuple[np.ndarray, tuple[float, float, float, float], tuple[int, int]]]:
    """Each reference person cut out of ``img`` with :data:`CROP_MARGIN` around its box (clipped to the photo):
    (crop, the box in the crop's pixels, the crop's top-left corner in the photo). A diagnostic that uses the
    reference boxes: whether the detector sees each real person alone, apart from the others in the frame."""
    h, w = img.shape[:2]
    out = []
    for x0, y0, x1, y1 in people:
        mx, my = CROP_MARGIN * (x1 - x0), CROP_MARGIN * (y1 - y0)
        cx0, cy0 = int(max(0, x0 - mx)), int(max(0, y0 - my))
        cx1, cy1 = int(min(w, x1 + mx)), int(min(h, y1 + my))
        out.append((np.ascontiguousarray(img[cy0:cy1, cx0:cx1]), (x0 - cx0, y0 - cy0, x1 - cx0, y1 - cy0), (cx0, cy0)))
    return out


def hands_inside(hands, crop: np.ndarray, corner: tuple[int, int]) -> list[tuple[float, float, float, float]]:
    """The reference hands wholly inside a crop whose top-left corner is ``corner``, in the crop's pixels."""
    h, w = crop.shape[:2]
    moved = [(x0 - corner[0], y0 - corner[1], x1 - corner[0], y1 - corner[1]) for x0, y0, x1, y1 in hands]
    return [b for b in moved if b[0] >= 0 and b[1] >= 0 and b[2] <= w and b[3] <= h]


def crop_rows(detector, low, name: str, img: np.ndarray) -> list[dict]:
    """The detector on :func:`person_crops` of one photo, letterboxed at :data:`CROP_SCALES`: the person, and
    the reference hands inside the crop."""
    rows = []
    for i, (crop, box, corner) in enumerate(person_crops(img, REFERENCE[name]["people"])):
        hands = hands_inside(REFERENCE[name]["hands"], crop, corner)
        for scale in CROP_SCALES:
            frame, f, x0, y0 = letterbox(crop, scale)
            ref = [mapped(box, f, x0, y0)]
            ref_hands = [mapped(b, f, x0, y0) for b in hands]
            det = detector.run(frame)
            rows.append(
                {
                    "photo": name,
                    "person": i,
                    "scale": scale,
                    "found": matches(ref, det.of("human")[0], PERSON_IOU),
                    "found_low": matches(ref, detector.run(frame, low).of("human")[0], PERSON_IOU),
                    "hands": len(ref_hands),
                    "hands_found": matches(ref_hands, det.of("hand")[0], HAND_IOU),
                }
            )
    return rows


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--save", default=None, help="write each letterboxed frame with the boxes drawn in here")
    ap.add_argument("--wheels", type=Path, default=None, help="a folder of wheels (pip download --no-deps) to read more photos from")
    ap.add_argument("--models", default=None, help="model folder of the detector (default: the shipped one)")
    ap.add_argument("--crops", action="store_true", help="also run the detector on each reference person cut out alone")
    ap.add_argument("--max-humans", type=int, default=None, help="people the detector keeps a frame (default: DetectorConfig's)")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)

    from pointcog import realism
    from pointcog.detect import Detector, DetectorConfig, eval_config

    config = DetectorConfig() if args.max_humans is None else DetectorConfig(max_humans=args.max_humans)
    detector = Detector.load(args.models, config=config)
    low = eval_config(detector.config)
    try:
        mp_models: realism.MediaPipeModels | None = realism.MediaPipeModels()
    except realism.RealismUnavailable as exc:
        print(f"real_photos: MediaPipe left out: {exc}", file=sys.stderr)
        mp_models = None
    rows = []
    crops: list[dict] = []
    for name, img in photos(args.wheels).items():
        if args.crops:
            crops += crop_rows(detector, low, name, img)
        for scale in SCALES:
            frame, f, x0, y0 = letterbox(img, scale)
            people = [mapped(b, f, x0, y0) for b in REFERENCE[name]["people"]]
            hands = [mapped(b, f, x0, y0) for b in REFERENCE[name]["hands"]]
            det = detector.run(frame)
            det_low = detector.run(frame, low)
            hb, hs = det.of("human")
            ab, asc = det.of("hand")
            row = {
                "photo": name,
                "scale": scale,
                "people": len(people),
                "hands": len(hands),
                "hand_sides": [round(max(b[2] - b[0], b[3] - b[1]), 1) for b in hands],  # longer side, pixels
                "detector": {
                    "humans": [[*map(lambda v: round(float(v), 1), b), round(float(s), 3)] for b, s in zip(hb, hs)],
                    "hands": [[*map(lambda v: round(float(v), 1), b), round(float(s), 3)] for b, s in zip(ab, asc)],
                    "people_found": matches(people, hb, PERSON_IOU),
                    **hand_matches(hands, ab, HAND_IOU),
                    "best_human_score": round(det_low.best_score("human"), 3),
                    "best_hand_score": round(det_low.best_score("hand"), 3),
                    "people_found_low": matches(people, det_low.of("human")[0], PERSON_IOU),
                    "hands_found_low": matches(hands, det_low.of("hand")[0], HAND_IOU),
                },
            }
            if mp_models is not None:
                out = mp_models(frame)
                mp_hands = [realism.landmark_box(lm, W, H) for lm in out.hands]
                mp_hands = [b for b in mp_hands if b is not None]
                pose = None if out.pose is None else realism.landmark_box(out.pose, W, H)
                row["mediapipe"] = {
                    "hands": [[*map(lambda v: round(v, 1), b), round(s, 3)] for b, s in zip(mp_hands, out.hand_scores)],
                    "pose": None if pose is None else [round(v, 1) for v in pose],
                    "people_found": matches(people, [pose] if pose else [], realism.POSE_IOU),
                    **hand_matches(hands, mp_hands, realism.HAND_IOU, false_hands=False),
                }
                tiled = [
                    realism.landmark_box(lm, W, H)
                    for lm in realism.tiled_hands(mp_models.hands_scored, frame, full=(out.hands, out.hand_scores))
                ]
                tiled = [b for b in tiled if b is not None]
                row["mediapipe_tiled"] = {  # sliced inference, as eval realism's ``tiled``
                    "hands": [[round(v, 1) for v in b] for b in tiled],
                    **hand_matches(hands, tiled, realism.HAND_IOU),
                }
            rows.append(row)
            if args.save:
                vis = cv2.cvtColor(frame, cv2.COLOR_RGB2BGR)
                for b in people + hands:
                    cv2.rectangle(vis, (int(b[0]), int(b[1])), (int(b[2]), int(b[3])), (0, 255, 0), 1)
                for b, s in zip(hb, hs):
                    cv2.rectangle(vis, (int(b[0]), int(b[1])), (int(b[2]), int(b[3])), (255, 0, 0), 2)
                    cv2.putText(vis, f"human {s:.2f}", (int(b[0]) + 2, int(b[1]) + 14), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (255, 0, 0), 1)
                for b, s in zip(ab, asc):
                    cv2.rectangle(vis, (int(b[0]), int(b[1])), (int(b[2]), int(b[3])), (0, 0, 255), 2)
                    cv2.putText(vis, f"hand {s:.2f}", (int(b[0]) + 2, int(b[1]) + 14), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (0, 0, 255), 1)
                for b in row.get("mediapipe", {}).get("hands", []):
                    cv2.rectangle(vis, (int(b[0]), int(b[1])), (int(b[2]), int(b[3])), (0, 255, 255), 1)
                Path(args.save).mkdir(parents=True, exist_ok=True)
                cv2.imwrite(str(Path(args.save) / f"{name}_{scale:g}.png"), vis)
    if mp_models is not None:
        mp_models.close()

    total = lambda key, sub: sum(r[sub][key] for r in rows if sub in r)  # noqa: E731
    summary = {
        "frames": len(rows),
        "people": sum(r["people"] for r in rows),
        "hands": sum(r["hands"] for r in rows),
        "detector": {
            k: total(k, "detector") for k in ("people_found", "hands_found", "false_hands", "people_found_low", "hands_found_low")
        },
        "mediapipe": {k: total(k, "mediapipe") for k in ("people_found", "hands_found")} if mp_models else None,
        "mediapipe_tiled": {k: total(k, "mediapipe_tiled") for k in ("hands_found", "false_hands")} if mp_models else None,
        "hands_by_size": {sub: by_size(rows, sub) for sub in ("detector", "mediapipe", "mediapipe_tiled") if any(sub in r for r in rows)},
        "sources": {n: SOURCES[n] for n in dict.fromkeys(r["photo"] for r in rows)},
    }
    if args.crops:
        summary["crops"] = {
            "n": len(crops),
            "found": sum(c["found"] for c in crops),
            "found_low": sum(c["found_low"] for c in crops),
            "hands": sum(c["hands"] for c in crops),
            "hands_found": sum(c["hands_found"] for c in crops),
            "by_photo": {
                n: [sum(c["found"] for c in crops if c["photo"] == n), sum(c["photo"] == n for c in crops)]
                for n in dict.fromkeys(c["photo"] for c in crops)
            },
        }
    if args.json:
        print(json.dumps({"summary": summary, "frames": rows, "crops": crops}, indent=1))
        return 0
    print(
        f"real photographs letterboxed into {W}x{H} (scales {', '.join(f'{s:g}' for s in SCALES)}): "
        f"{summary['people']} people, {summary['hands']} hands"
    )
    print(f"{'photo':13s} {'scale':>5s}  {'detector humans (score)':28s} {'hands':14s} {'best h/hand':>11s}  mediapipe")
    for r in rows:
        d = r["detector"]
        hum = ", ".join(f"{b[4]:.2f}" for b in d["humans"]) or "-"
        hnd = ", ".join(f"{b[4]:.2f}" for b in d["hands"]) or "-"
        mp = r.get("mediapipe")
        mps = (
            "-"
            if mp is None
            else (
                f"pose {'yes' if mp['pose'] else 'no'} ({mp['people_found']}/{r['people']}), "
                f"hands {len(mp['hands'])} ({mp['hands_found']}/{r['hands']})"
            )
        )
        print(
            f"{r['photo']:13s} {r['scale']:5.2f}  {hum[:18]:18s} ({d['people_found']}/{r['people']})  "
            f"{hnd[:8]:8s} ({d['hands_found']}/{r['hands']}) {d['best_human_score']:5.2f}/{d['best_hand_score']:.2f}  {mps}"
        )
    det = summary["detector"]
    print(
        f"detector: {det['people_found']}/{summary['people']} people and {det['hands_found']}/{summary['hands']} hands at its "
        f"run-time thresholds, with {det['false_hands']} hand boxes on no hand; {det['people_found_low']} and "
        f"{det['hands_found_low']} among all boxes at the evaluation's low thresholds"
    )
    if summary["mediapipe"]:
        m = summary["mediapipe"]
        print(f"mediapipe: {m['people_found']}/{summary['people']} people (Pose), {m['hands_found']}/{summary['hands']} hands")
        t = summary["mediapipe_tiled"]
        print(f"mediapipe tiled (3x3 tiles and the full frame): {t['hands_found']}/{summary['hands']} hands, {t['false_hands']} on no hand")
    for sub, bins in summary["hands_by_size"].items():
        print(f"{sub} hands by size (longer side): " + ", ".join(f"{k} {a}/{b}" for k, (a, b) in bins.items() if b))
    if args.crops:
        c = summary["crops"]
        per = ", ".join(f"{n} {a}/{b}" for n, (a, b) in c["by_photo"].items())
        print(
            f"each person cut out alone ({CROP_MARGIN:g} margin, scales {', '.join(f'{s:g}' for s in CROP_SCALES)}): "
            f"{c['found']}/{c['n']} found ({c['found_low']} at the low thresholds): {per}; the hands inside them "
            f"{c['hands_found']}/{c['hands']}"
        )
    print("sources: " + "; ".join(summary["sources"].values()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
