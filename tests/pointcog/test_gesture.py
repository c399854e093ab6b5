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
