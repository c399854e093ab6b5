"""The realism benchmark's pure parts (no mediapipe needed): IoU, the head-in-view check, lifting with depth,
scoring a frame, the summary and its JSON, the message when mediapipe is missing."""

from __future__ import annotations

import json
import sys

import numpy as np
import pytest

from pointcog import realism as R
from pointcog.types import INSTANCE_IDS, GroundTruth, Intrinsics, Ray

K = Intrinsics.kinect_v1()


def _truth(
    *,
    eye=(0.0, 0.0, 2.0),
    hand_box=(300.0, 200.0, 340.0, 240.0),
    human_box=(250.0, 50.0, 400.0, 470.0),
    ray: Ray | None = None,
    band: str | None = "mid",
    pointing: bool = True,
) -> GroundTruth:
    """A camera at the world origin (world = camera frame) looking at an eye at ``eye``."""
    eye = np.asarray(eye, float)
    return GroundTruth(
        seed=0,
        frame_index=0,
        gesture="point" if pointing else "fist",
        is_pointing=pointing,
        hand_side="right",
        hand_box=hand_box,
        human_box=human_box,
        ray_camera=ray,
        ray_world=ray,
        head_fingertip_world=Ray(eye, np.array([0.0, 0.3, -0.5])),
        elbow_wrist_world=None,
        fingertip_world=np.zeros(3),
        target_id=None,
        objects=(),
        hand_distance=1.2,
        band=band,
        T_world_camera=np.eye(4),
        sensor_profile="clean",
    )


def _pixel(p) -> tuple[float, float]:
    u, v = K.project(np.asarray(p, float))[0]
    return float(u), float(v)


def test_box_iou():
    assert R.box_iou((0, 0, 10, 10), (0, 0, 10, 10)) == pytest.approx(1.0)
    assert R.box_iou((0, 0, 10, 10), (5, 0, 15, 10)) == pytest.approx(50 / 150)
    assert R.box_iou((0, 0, 10, 10), (10, 0, 20, 10)) == 0.0
    assert R.box_iou((0, 0, 10, 10), None) == 0.0
    assert R.box_iou((0, 0, 0, 10), (0, 0, 0, 10)) == 0.0


def test_landmark_box_is_clipped_to_the_image():
    pts = np.array([[-20.0, 100.0], [50.0, 600.0], [30.0, 120.0]])
    assert R.landmark_box(pts, 640, 480) == (0.0, 100.0, 50.0, 480.0)
    assert R.landmark_box(np.array([[700.0, 10.0], [800.0, 20.0]]), 640, 480) is None


def test_head_in_view_needs_the_person_at_the_eye_pixel():
    truth = _truth(eye=(0.1, -0.2, 2.0))
    u, v = _pixel((0.1, -0.2, 2.0))
    assert R.head_pixel(truth, K) == (round(u), round(v))
    mask = np.full((480, 640), INSTANCE_IDS["wall"], np.uint16)
    assert not R.head_in_view(truth, mask, K)  # hidden behind something else
    mask[round(v), round(u)] = INSTANCE_IDS["human"]
    assert R.head_in_view(truth, mask, K)
    mask[:] = INSTANCE_IDS["human"]
    assert not R.head_in_view(_truth(eye=(0.0, 0.0, -1.0)), mask, K)  # behind the camera
    assert not R.head_in_view(_truth(eye=(3.0, 0.0, 2.0)), mask, K)  # outside the frame


def test_head_in_view_goes_through_T_world_camera():
    T = np.eye(4)
    T[:3, 3] = (1.0, 2.0, 0.0)  # the camera sits at (1, 2, 0) in the world, axes aligned
    truth = GroundTruth(
        **{**_truth().__dict__, "T_world_camera": T, "head_fingertip_world": Ray(np.array([1.0, 2.0, 2.0]), np.array([0.0, 0.0, 1.0]))}
    )
    assert R.head_pixel(truth, K) == (round(K.cx), round(K.cy))


def _plane_depth(normal, d) -> np.ndarray:
    """Depth image of the plane n . p = d seen by K (every pixel's ray hits it)."""
    u, v = np.meshgrid(np.arange(K.width), np.arange(K.height))
    rays = np.stack([(u - K.cx) / K.fx, (v - K.cy) / K.fy, np.ones_like(u, float)], axis=-1)
    return (d / (rays @ np.asarray(normal, float))).astype(np.float32)


def test_lift_puts_landmarks_on_an_analytic_plane():
    n = np.array([0.2, -0.5, 1.0])
    n /= np.linalg.norm(n)
    depth = _plane_depth(n, 1.5)
    px = np.array([[100.0, 80.0], [320.0, 240.0], [600.0, 400.0]])
    pts = R.lift(px, depth, K)
    assert np.allclose(pts @ n, 1.5, atol=2e-3)  # on the plane (the window median is the centre's depth to < 1 mm)
    assert np.allclose(K.project(pts), px, atol=1e-6)  # on each landmark's own line of sight
    # two points along a direction in the plane: the lifted direction is that direction
    a, b = pts[0], pts[2]
    d = R.lift(np.stack([_pixel(a), _pixel(b)]), depth, K)
    assert R.angle_deg(d[1] - d[0], b - a) < 0.5


def test_lift_takes_the_median_of_the_valid_readings_and_reports_holes():
    depth = np.zeros((480, 640), np.float32)
    depth[98:103, 198:203] = 2.0
    depth[100, 200] = 9.0  # one outlier in the window
    depth[98, 198] = 0.0  # and a hole: ignored
    pts = R.lift(np.array([[200.0, 100.0], [400.0, 300.0], [-5.0, 10.0]]), depth, K)
    assert pts[0, 2] == pytest.approx(2.0)
    assert np.all(np.isnan(pts[1])) and np.all(np.isnan(pts[2]))


def _hand(box) -> np.ndarray:
    """21 landmarks spread over a box (index MCP and tip set by the caller)."""
    x0, y0, x1, y1 = box
    t = np.linspace(0, 1, 21)
    return np.stack([x0 + (x1 - x0) * t, y0 + (y1 - y0) * t[::-1]], axis=1)


def test_measure_frame_scores_hand_pose_and_direction():
    depth = np.full((480, 640), 1.0, np.float32)  # a wall 1 m ahead: the finger lies in it
    ray = Ray(np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0]))
    truth = _truth(eye=(0.0, -0.3, 1.0), ray=ray)
    mask = np.full((480, 640), INSTANCE_IDS["human"], np.uint16)
    hand = _hand((305.0, 205.0, 335.0, 235.0))  # IoU with the truth box 900 / 1600
    hand[R.INDEX_MCP] = _pixel((0.0, 0.0, 1.0))
    hand[R.INDEX_TIP] = _pixel((0.06, 0.0, 1.0))
    far_hand = _hand((10.0, 10.0, 40.0, 40.0))
    pose = np.array([[260.0, 60.0], [390.0, 460.0], [300.0, 700.0]])  # clipped at the bottom
    out = R.MediaPipeOutput(hands=(far_hand, hand), pose=pose, ms=12.0)
    f = R.measure_frame(out, 7, depth, K, truth, mask)
    assert f.has_hand and f.hand_found and f.hand_iou == pytest.approx(900 / 1600, abs=0.02)
    assert f.head_in_view and f.pose_any and f.pose_found
    assert f.direction_reason == "" and f.direction_error_deg == pytest.approx(0.0, abs=0.5)
    assert f.image_error_deg == pytest.approx(0.0, abs=0.5)

    none = R.measure_frame(R.MediaPipeOutput(hands=(far_hand,), pose=None, ms=1.0), 8, depth, K, truth, mask)
    assert not none.hand_found and not none.pose_found and none.direction_reason == "no hand"
    holes = R.measure_frame(out, 9, np.zeros_like(depth), K, truth, mask)
    assert holes.hand_found and holes.direction_reason == "no depth" and holes.direction_error_deg is None
    still = R.measure_frame(out, 10, depth, K, _truth(pointing=False), mask)
    assert still.direction_reason == "not pointing"
    no_truth_hand = R.measure_frame(out, 11, depth, K, _truth(hand_box=None, ray=ray), mask)
    assert not no_truth_hand.has_hand and not no_truth_hand.hand_found


def _frame(
    band,
    found,
    head=True,
    pose=True,
    err=None,
    reason="not pointing",
    pointing=False,
    has_hand=True,
    side=50.0,
    holistic=False,
    shrunk=(),
    tiled=False,
    false=0,
    tiled_false=0,
):
    return R.FrameRealism(
        index=0,
        band=band,
        has_hand=has_hand,
        hand_found=found,
        hand_iou=0.5 if found else 0.0,
        head_in_view=head,
        pose_any=pose,
        pose_found=pose,
        is_pointing=pointing,
        direction_error_deg=err,
        image_error_deg=err,
        direction_reason=reason,
        ms=10.0,
        hand_side_px=side if has_hand else 0.0,
        holistic_found=holistic,
        shrunk_found=shrunk,
        tiled_found=tiled,
        false_hands=false,
        tiled_false_hands=tiled_false,
        hands_ms=4.0,
        tiled_ms=40.0 if has_hand else 30.0,
    )


def test_summary_shares_per_band_and_json_keys():
    frames = [
        _frame("close", True, err=10.0, reason="", pointing=True, side=120.0, shrunk=(True, False)),
        _frame("close", False, reason="no hand", pointing=True, side=100.0),
        _frame("mid", True, pose=False, side=60.0, shrunk=(False, False), tiled=True, tiled_false=2),
        _frame("far", False, head=False, side=20.0, holistic=True, tiled=True, false=1, tiled_false=1),
        _frame("far", False, has_hand=False, tiled=True),
        _frame(None, True, err=30.0, reason="", pointing=True, side=33.0),
    ]
    rep = R.summarise(frames, "0.10.14", {"hand_iou": R.HAND_IOU})
    assert rep.hands["all"].found == 3 and rep.hands["all"].n == 5
    assert rep.hands["close"].share == pytest.approx(0.5) and rep.hands["far"].n == 1 and rep.hands["far"].share == 0.0
    assert rep.pose.n == 5 and rep.pose.found == 4
    d = rep.to_dict()
    assert set(d) == {
        "frames",
        "mediapipe",
        "config",
        "hands",
        "pose",
        "head_in_view",
        "direction",
        "ms_per_frame",
        "hands_by_size",
        "size_response",
        "holistic",
        "hands_or_holistic",
        "pose_whole_head",
        "zoomed",
        "tiled",
        "false_hands_per_frame",
        "tiled_false_hands_per_frame",
        "hands_ms_per_frame",
        "tiled_ms_per_frame",
    }
    # tiled: only frames with a true hand count (the far frame without one is left out); false hands over all 6 frames
    assert d["tiled"]["far"] == {"found": 1, "n": 1, "share": 1.0} and d["tiled"]["all"]["found"] == 2
    assert d["false_hands_per_frame"] == pytest.approx(1 / 6) and d["tiled_false_hands_per_frame"] == pytest.approx(3 / 6)
    assert d["hands_ms_per_frame"] == 4.0 and d["tiled_ms_per_frame"] == 40.0
    assert list(d["hands_by_size"]) == ["0-32", "32-48", "48-64", "64-96", ">=96"]
    assert {k: (v["found"], v["n"]) for k, v in d["hands_by_size"].items()} == {
        "0-32": (0, 1),
        "32-48": (1, 1),
        "48-64": (1, 1),
        "64-96": (0, 0),
        ">=96": (1, 2),
    }
    assert d["size_response"] == {"0.75": {"found": 1, "n": 2, "share": 0.5}, "0.5": {"found": 0, "n": 2, "share": 0.0}}
    assert d["holistic"]["far"] == {"found": 1, "n": 1, "share": 1.0} and d["holistic"]["all"]["found"] == 1
    assert d["hands_or_holistic"]["all"] == {"found": 4, "n": 5, "share": 0.8}
    assert set(d["hands"]) == {"all", "close", "mid", "far"}
    assert d["direction"]["all"] == {
        "n": 3,
        "estimated": 2,
        "no_hand": 1,
        "no_depth": 0,
        "mean_deg": 20.0,
        "median_deg": 20.0,
        "image_mean_deg": 20.0,
        "image_median_deg": 20.0,
    }
    assert d["direction"]["mid"]["mean_deg"] is None and d["pose"]["any"] == 4
    json.dumps(d)  # plain JSON
    text = R.format_report(rep, "somewhere")
    assert "close" in text and "4/5" in text
    tiled_line = next(line for line in text.splitlines() if "tiled (3x3 tiles, overlap 0.5" in line)
    assert "close 0/2 0.0%, mid 1/1 100.0%, far 1/1 100.0%" in tiled_line and "full frame 0.167, tiled 0.500" in text
    empty = R.summarise([]).to_dict()
    assert empty["frames"] == 0 and empty["hands"]["all"]["share"] is None and empty["ms_per_frame"] is None
    assert empty["tiled_false_hands_per_frame"] is None and empty["tiled_ms_per_frame"] is None


def test_whole_head_in_view_needs_the_head_ball_inside_the_image():
    """World = camera frame here, so 'up' (world z) moves the head ball's centre away from the camera."""
    assert R.whole_head_in_view(_truth(eye=(0.0, 0.0, 2.0)), K)
    z = 2.0 + R.HEAD_ABOVE_EYE
    # the ball's centre 20 px below the top edge: its top (0.13 m at 2 m is ~34 px) is cut off
    y = (20.0 - K.cy) * z / K.fy
    edge = _truth(eye=(0.0, y, 2.0))
    assert not R.whole_head_in_view(edge, K)
    mask = np.full((480, 640), INSTANCE_IDS["human"], np.uint16)
    assert R.head_in_view(edge, mask, K)  # the eye alone is in view
    y_in = (60.0 - K.cy) * z / K.fy  # 60 px from the top: the whole ball fits
    assert R.whole_head_in_view(_truth(eye=(0.0, y_in, 2.0)), K)
    assert not R.whole_head_in_view(_truth(eye=(0.0, 0.0, 0.05)), K)  # the camera inside the head


def test_shrunk_frame_and_box_map_the_same_pixels():
    """The size response shrinks the frame into a grey one: a box drawn in the frame lands on the box the
    mapping gives, at every scale, and the rest of the new frame is the grey border."""
    rgb = np.zeros((480, 640, 3), np.uint8)
    box = (200.0, 120.0, 280.0, 200.0)  # 80 px square, white
    rgb[120:200, 200:280] = 255
    for k in R.SHRINK_SCALES:
        small, offset = R.shrink_frame(rgb, k)
        assert small.shape == rgb.shape and small.dtype == np.uint8
        x0, y0, x1, y1 = R.shrink_box(box, k, offset)
        white = np.argwhere(small[..., 0] > 128)
        assert white[:, 1].min() == pytest.approx(x0, abs=1) and white[:, 1].max() + 1 == pytest.approx(x1, abs=1)
        assert white[:, 0].min() == pytest.approx(y0, abs=1) and white[:, 0].max() + 1 == pytest.approx(y1, abs=1)
        assert (x1 - x0) == pytest.approx(80 * k)
        assert np.all(small[0, 0] == R.GREY) and np.all(small[-1, -1] == R.GREY)
    big, origin = R.zoom_frame(rgb, box)
    zx0, zy0, zx1, zy1 = R.zoom_box(box, origin)
    white = np.argwhere(big[..., 0] > 128)
    assert (zx1 - zx0) == pytest.approx(80 * R.ZOOM) and white[:, 1].min() == pytest.approx(zx0, abs=1.5)
    assert white[:, 0].min() == pytest.approx(zy0, abs=1.5) and white[:, 0].max() + 1 == pytest.approx(zy1, abs=1.5)
    corner, origin = R.zoom_frame(rgb, (0.0, 0.0, 20.0, 20.0))  # the window stays inside the frame
    assert origin == (0.0, 0.0)
    assert R.off_edge(box, 640, 480) and not R.off_edge((0.0, 10.0, 50.0, 60.0), 640, 480)
    assert R.hand_side((10.0, 20.0, 40.0, 70.0)) == 50.0 and R.hand_side(None) == 0.0


def test_missing_mediapipe_says_how_to_install(monkeypatch):
    monkeypatch.setitem(sys.modules, "mediapipe", None)  # import mediapipe -> ImportError
    with pytest.raises(R.RealismUnavailable, match=r"pip install 'pointcog\[realism\]'"):
        R.load_mediapipe()
    with pytest.raises(R.RealismUnavailable):
        R.MediaPipeModels()


def test_broken_mediapipe_is_reported_not_raised(monkeypatch):
    import builtins

    real_import = builtins.__import__

    def fake(name, *a, **k):
        if name == "mediapipe":
            raise AttributeError("'FieldDescriptor' object has no attribute 'label'")  # protobuf 7 under mediapipe 0.10.14
        return real_import(name, *a, **k)

    monkeypatch.delitem(sys.modules, "mediapipe", raising=False)
    monkeypatch.setattr(builtins, "__import__", fake)
    with pytest.raises(R.RealismUnavailable, match="protobuf < 5"):
        R.load_mediapipe()


def test_module_does_not_import_mediapipe_or_sim():
    import subprocess

    code = "import sys, pointcog.realism; bad = [m for m in ('mediapipe', 'sim') if m in sys.modules]; sys.exit(1 if bad else 0)"
    assert subprocess.run([sys.executable, "-c", code]).returncode == 0


def test_eval_realism_command_names_the_extra_when_mediapipe_is_missing(monkeypatch, capsys):
    import pointcog.data
    from sim.cli import main

    monkeypatch.setitem(sys.modules, "mediapipe", None)
    monkeypatch.setattr(pointcog.data, "Dataset", lambda *a, **k: [])
    assert main(["eval", "realism", "--data", "anywhere"]) == 2
    assert "pip install 'pointcog[realism]'" in capsys.readouterr().err


def test_tile_grid_edges_are_the_analytic_ones():
    """3 x 3 tiles overlapping 1/4 of a side on 640 x 480: a tile is 640 / 2.5 = 256 by 480 / 2.5 = 192 px,
    a step 3/4 of that; 2 x 2 overlapping 1/2: 426.7 by 320, step 213.3 by 160 (rounded)."""
    tiles = R.tile_grid(640, 480, (3, 3), 0.25)
    xs = [(0, 256), (192, 448), (384, 640)]
    ys = [(0, 192), (144, 336), (288, 480)]
    assert tiles == tuple(R.Tile(x0, y0, x1, y1) for y0, y1 in ys for x0, x1 in xs)
    assert R.tile_grid(640, 480, (2, 2), 0.5) == (
        R.Tile(0, 0, 427, 320),
        R.Tile(213, 0, 640, 320),
        R.Tile(0, 160, 427, 480),
        R.Tile(213, 160, 640, 480),
    )
    assert R.tile_grid(640, 480, (1, 1), 0.0) == (R.Tile(0, 0, 640, 480),)
    for grid, overlap in (((0, 3), 0.25), ((3, 3), 1.0), ((3, 3), -0.1)):
        with pytest.raises(ValueError, match="tile grid"):
            R.tile_grid(640, 480, grid, overlap)


def test_tile_to_frame_is_scale_then_shift():
    tile = R.Tile(192, 144, 448, 336)  # 256 x 192, seen at 640 x 480: 2.5 times magnified
    pts = np.array([[0.0, 0.0], [640.0, 480.0], [320.0, 240.0], [100.0, 50.0]])
    assert np.allclose(tile.to_frame(pts, (640, 480)), [[192, 144], [448, 336], [320, 240], [192 + 40, 144 + 20]])


def _square_frame(*boxes) -> np.ndarray:
    rgb = np.zeros((480, 640, 3), np.uint8)
    for x0, y0, x1, y1 in boxes:
        rgb[y0:y1, x0:x1] = 255
    return rgb


def _blob_detector(min_side: float):
    """A stand-in for MediaPipe Hands with a resolution limit: a 'hand' (21 landmarks over its box, score its
    area) on every white blob whose sides are both >= ``min_side`` pixels of the image it is given."""
    import cv2

    def detect(img: np.ndarray):
        n, _, stats, _ = cv2.connectedComponentsWithStats((img[..., 0] > 128).astype(np.uint8))
        hands, scores = [], []
        for x, y, w, h, area in stats[1:n]:
            if min(w, h) >= min_side:
                hands.append(_hand((float(x), float(y), float(x + w), float(y + h))))
                scores.append(float(area))
        return tuple(hands), tuple(scores)

    return detect


def test_a_hand_found_in_tiles_lands_on_its_frame_box():
    """A 40 px square, too small for the stand-in detector on the full frame (it needs 60 px), is whole in
    four 3 x 3 tiles, where it is 100 px: each finds it, and the four merge into one hand on the frame box."""
    box = (200, 150, 240, 190)
    rgb = _square_frame(box)
    detect = _blob_detector(60.0)
    assert detect(rgb) == ((), ())
    tiles = R.tile_grid(640, 480)
    holding = [t for t in tiles if t.x0 <= box[0] and box[2] <= t.x1 and t.y0 <= box[1] and box[3] <= t.y1]
    assert len(holding) == 4
    for t in holding:  # each tile's own find, mapped back, is the frame box
        (lm,), _ = detect(t.cut(rgb, (640, 480)))
        assert np.allclose(R.landmark_box(t.to_frame(lm, (640, 480)), 640, 480), box, atol=0.5)
    hands = R.tiled_hands(detect, rgb)
    assert len(hands) == 1
    assert np.allclose(R.landmark_box(hands[0], 640, 480), box, atol=0.5)
    assert R.best_hand_iou(hands, box, 640, 480) > 0.95
    # a second, big square: found on the full frame too, kept once; it is a false hand unless it is the other hand
    other = (500, 250, 590, 340)  # whole in every tile it meets (no tile edge cuts it)
    hands = R.tiled_hands(detect, _square_frame(box, other))
    assert sorted(R.landmark_box(h, 640, 480) for h in hands) == sorted([tuple(map(float, box)), tuple(map(float, other))])
    assert R.false_hands(hands, box, other, 640, 480) == 0
    assert R.false_hands(hands, box, None, 640, 480) == 1
    assert R.false_hands(hands, None, None, 640, 480) == 2


def test_merge_hands_keeps_the_higher_score_once_per_place():
    a, a2, b = _hand((100.0, 100.0, 140.0, 140.0)), _hand((102.0, 101.0, 141.0, 142.0)), _hand((300.0, 100.0, 340.0, 140.0))
    out = R.merge_hands([a, b, a2], [0.6, 0.7, 0.9], 640, 480)
    assert len(out) == 2 and out[0] is a2 and out[1] is b
    assert len(R.merge_hands([a, b], [0.5, 0.5], 640, 480)) == 2
    assert R.merge_hands([_hand((700.0, 10.0, 720.0, 30.0))], [1.0], 640, 480) == ()  # outside the frame


def test_measure_tiled_scores_the_tiled_run_against_both_hands():
    """measure_tiled with the stand-in detector: the small true hand is found only in the tiles; a blob on the
    other hand (instance mask id 6) is no false hand, a third blob is one; the full frame's false hands come
    from measure_frame the same way."""
    from types import SimpleNamespace

    hand, other, stray = (200, 150, 240, 190), (500, 250, 590, 340), (40, 380, 120, 460)
    rgb = _square_frame(hand, other, stray)
    mask = np.zeros((480, 640), np.uint16)
    mask[other[1] : other[3], other[0] : other[2]] = INSTANCE_IDS["other_hand"]
    truth = _truth(hand_box=tuple(map(float, hand)))
    detect = _blob_detector(60.0)
    full_hands, full_scores = detect(rgb)
    out = R.MediaPipeOutput(hands=full_hands, pose=None, ms=5.0, hand_scores=full_scores, hands_ms=2.0)
    depth = np.ones((480, 640), np.float32)
    rec = R.measure_frame(out, 0, depth, K, truth, mask)
    assert not rec.hand_found and rec.false_hands == 1 and rec.hands_ms == 2.0
    sample = SimpleNamespace(frame=SimpleNamespace(rgb=rgb), truth=truth, mask=mask)
    t = R.measure_tiled(SimpleNamespace(hands_scored=detect), sample, rec, out)
    assert t.tiled_found and t.tiled_false_hands == 1 and t.tiled_ms >= 2.0 and t.ms >= rec.ms
