"""The shipped pointing-gesture classifier: rendered hands, bad boxes, the ONNX export."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from pointcog import models
from pointcog.gesture import GestureClassifier, GestureResult, hand_crop


@pytest.fixture(scope="module")
def classifier() -> GestureClassifier:
    return GestureClassifier.load(threads=1)


def test_shipped_gesture_model_matches_the_manifest():
    path = models.check("gesture")
    assert models.sha256_file(path) == models.load_manifest()["models"]["gesture"]["sha256"]


def test_the_decision_threshold_comes_with_the_model_in_its_manifest(tmp_path, classifier):
    import json
    import shutil

    from pointcog.gesture import manifest_threshold

    shipped = models.load_manifest()["models"]["gesture"]
    assert classifier.threshold == shipped["threshold"] == 0.3 and manifest_threshold() == 0.3
    assert GestureClassifier.load(threshold=0.6).threshold == 0.6  # an explicit threshold wins
    shutil.copy(models.check("gesture"), tmp_path / "gesture.onnx")
    bare = {k: v for k, v in shipped.items() if k not in ("threshold", "threshold_selection")}  # as a fresh training writes it
    (tmp_path / models.MANIFEST).write_text(json.dumps({"models": {"gesture": bare}}))
    fresh = GestureClassifier.load(tmp_path)
    assert fresh.threshold == 0.5
    box = (300.0, 200.0, 340.0, 240.0)
    rgb = np.random.default_rng(2).integers(0, 256, (480, 640, 3), dtype=np.uint8)
    frame = type("F", (), {"rgb": rgb, "depth": np.full((480, 640), 1.5, np.float32)})()
    p = fresh.run(frame, box).p_pointing
    for t in (0.05, 0.95):  # the decision follows the threshold, the probability does not move
        r = GestureClassifier.load(tmp_path, threshold=t).run(frame, box)
        assert r.p_pointing == pytest.approx(p) and r.is_pointing == (p >= t)
    (tmp_path / models.MANIFEST).write_text(json.dumps({"models": {"gesture": {**bare, "threshold": 1.5}}}))
    with pytest.raises(models.ModelError, match=r"manifest.json: models.gesture.threshold = 1.5"):
        GestureClassifier.load(tmp_path)


@pytest.mark.parametrize(
    "name,gesture", [("demo", None), ("mid", None), ("close", None), ("demo", "fist"), ("mid", "open-palm"), ("close", "relaxed")]
)
def test_classifier_on_rendered_hands(make_sim, scenes_dir, classifier, name, gesture):
    from sim.scene.spec import load_scene

    scene = load_scene(scenes_dir / f"{name}.yaml")
    if gesture is not None:
        scene = replace(scene, human=replace(scene.human, gesture=gesture))
    f = make_sim(scene).render()
    t = f.truth
    if t.hand_box is None:
        pytest.skip(f"{name} with {gesture}: the hand is out of view")
    r = classifier.run(f.frame, t.hand_box)
    assert isinstance(r, GestureResult) and r.found and 0.0 <= r.p_pointing <= 1.0
    assert r.is_pointing == t.is_pointing, (name, t.gesture, r.p_pointing)


@pytest.mark.parametrize("box", [None, (np.nan, 0, 10, 10), (10, 10, 10, 10), (-50, -50, -10, -10), (0, 0, 1)])
def test_bad_boxes_and_images_give_no_result(classifier, box):
    r = classifier.run(np.zeros((480, 640, 3), np.uint8), box)
    assert not r.found and r.reason and not r.is_pointing
    assert not classifier.run(np.zeros((1, 1, 3), np.uint8), (0, 0, 1, 1)).found
    assert not classifier.run(None, (0, 0, 10, 10)).found


def test_hand_crop_is_fixed_size():
    img = np.random.default_rng(0).integers(0, 255, (480, 640, 3), dtype=np.uint8)
    for box in ((630, 470, 642, 482), (0, 0, 300, 300), (100, 100, 112, 112)):
        assert hand_crop(img, box).shape == (64, 64, 3)


def test_gesture_export_round_trip(tmp_path):
    torch = pytest.importorskip("torch")
    import onnxruntime as ort

    from pointcog.train.gesture import WIDTHS
    from pointcog.train.nets import GestureNet, export_onnx

    torch.manual_seed(0)
    net = GestureNet(WIDTHS).eval()
    x = torch.from_numpy(np.random.default_rng(2).normal(size=(3, 3, 64, 64)).astype(np.float32))
    export_onnx(net, x[:1], str(tmp_path / "g.onnx"))
    with torch.no_grad():
        want = net(x).numpy()
    got = ort.InferenceSession(str(tmp_path / "g.onnx"), providers=["CPUExecutionProvider"]).run(None, {"input": x.numpy()})[0]
    np.testing.assert_allclose(got, want, atol=1e-4, rtol=0)


class _RecordingSession:
    """An ONNX session stand-in of ``channels`` input channels that records its input and answers P = 0.25."""

    def __init__(self, channels: int) -> None:
        self.channels = channels
        self.fed: list[np.ndarray] = []

    def get_inputs(self) -> list:
        from types import SimpleNamespace

        return [SimpleNamespace(name="input", shape=["batch", self.channels, 64, 64])]

    def run(self, output_names, input_feed: dict[str, np.ndarray]) -> list[np.ndarray]:
        x = input_feed["input"]
        self.fed.append(x)
        return [np.full((x.shape[0], 1), 0.25, np.float32)]


def _rgbd_frame():
    from pointcog.types import Intrinsics, RGBDFrame

    rng = np.random.default_rng(4)
    rgb = rng.integers(0, 255, (120, 160, 3), dtype=np.uint8)
    depth = np.full((120, 160), 2.0, np.float32)  # a wall 2 m away
    depth[40:80, 60:100] = 1.0  # the hand, 1 m away
    depth[50:60, 80:100] = 0.8  # a finger aimed at the camera, 20 cm nearer, on the hand's right
    depth[70:80, 60:70] = 0.0  # no reading
    return RGBDFrame(rgb=rgb, depth=depth, intrinsics=Intrinsics(200.0, 200.0, 79.5, 59.5, 160, 120))


def test_rgbd_model_needs_the_depth_image():
    frame = _rgbd_frame()
    box = (60.0, 40.0, 100.0, 80.0)
    clf = GestureClassifier(_RecordingSession(4))
    assert clf.channels == 4 and clf.needs_depth
    r = clf.run(frame.rgb, box)  # a bare RGB array has no depth
    assert not r.found and "depth" in r.reason and not r.is_pointing
    with pytest.raises(ValueError, match="depth image"):
        clf.probabilities(frame.rgb, [box])
    r = clf.run(frame, box)
    assert r.found and r.p_pointing == pytest.approx(0.25)
    rgb_only = GestureClassifier(_RecordingSession(3))
    assert not rgb_only.needs_depth and rgb_only.run(frame.rgb, box).found  # 3-channel models take bare arrays
    assert rgb_only.session.fed[0].shape == (2, 3, 64, 64)


def test_depth_crop_is_relative_to_the_hand_and_mirrored_with_the_rgb():
    from pointcog.gesture import DEPTH_CLIP, depth_crop

    frame = _rgbd_frame()
    box = (60.0, 40.0, 100.0, 80.0)
    plane = depth_crop(frame.depth, box)
    assert plane.shape == (64, 64) and plane.dtype == np.float32
    # the square is 64 px of frame (1.6 x 40): 1 frame pixel per crop pixel, frame x = crop x + 48, y = crop y + 28
    assert plane[30, 30] == pytest.approx(0.0)  # the hand, at its own median depth
    assert plane[27, 45] == pytest.approx(-2.0)  # the finger: 0.2 m nearer / 0.1 m
    assert plane[5, 5] == DEPTH_CLIP and plane[47, 15] == DEPTH_CLIP  # the wall (+10, clipped) and no reading
    session = _RecordingSession(4)
    GestureClassifier(session).run(frame, box)
    x = session.fed[0]
    assert x.shape == (2, 4, 64, 64)
    np.testing.assert_array_equal(x[0, 3], plane)
    np.testing.assert_array_equal(x[1, 3], plane[:, ::-1])  # the mirror image's depth is mirrored too
    np.testing.assert_array_equal(x[1, :3], x[0, :3, :, ::-1])
    assert not np.array_equal(x[1, 3], x[0, 3])


@pytest.mark.parametrize("kind,side,seed,atol", [("gesture", 64, 3, 1e-6), ("refiner", 96, 4, 1e-5)])
def test_widened_stem_starts_as_the_rgb_net(kind, side, seed, atol):
    """widen_stem gives the gesture net and the box refiner a depth channel without changing what they compute."""
    torch = pytest.importorskip("torch")

    from pointcog.train import gesture, refine
    from pointcog.train.nets import GestureNet, RefineNet, widen_stem

    torch.manual_seed(0)
    net = (GestureNet(gesture.WIDTHS) if kind == "gesture" else RefineNet(refine.WIDTHS, side=side)).eval()
    x = torch.from_numpy(np.random.default_rng(seed).normal(size=(2, 4, side, side)).astype(np.float32))
    with torch.no_grad():
        want = net(x[:, :3]).numpy()
        widen_stem(net, 4)
        got = net(x).numpy()
    assert net.cin == 4 and net.features[0][0].in_channels == 4
    np.testing.assert_allclose(got, want, atol=atol, rtol=0)  # the depth weights start at zero
