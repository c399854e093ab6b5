"""The shipped hand/human detector: manifest checks, rendered frames, empty rooms, degenerate images, ONNX export."""

from __future__ import annotations

import shutil
from dataclasses import replace

import numpy as np
import pytest

from pointcog import models
from pointcog.detect import Detections, Detector, crop_square, eval_config, iou
from pointcog.models import ModelError
from tests.conftest import detections_of


@pytest.fixture(scope="module")
def detector() -> Detector:
    return Detector.load(threads=1)


def test_shipped_models_match_the_manifest():
    manifest = models.load_manifest()
    for name in ("human", "hand", "hand_refine", "hand_refine_rgbd", "gesture"):
        path = models.check(name)
        entry = manifest["models"][name]
        assert models.sha256_file(path) == entry["sha256"]
        assert path.stat().st_size == entry["bytes"]
    total = sum(e["bytes"] for e in manifest["models"].values())
    assert total <= 10 * 1024 * 1024


def test_missing_or_corrupt_model_names_the_file_and_the_rebuild(tmp_path):
    src = models.models_dir()
    for f in src.glob("*.onnx"):
        shutil.copy(f, tmp_path / f.name)
    shutil.copy(src / models.MANIFEST, tmp_path / models.MANIFEST)
    Detector.load(tmp_path)  # a faithful copy loads
    hand = tmp_path / "hand.onnx"
    data = bytearray(hand.read_bytes())
    data[len(data) // 2] ^= 0xFF
    hand.write_bytes(bytes(data))
    with pytest.raises(ModelError) as err:
        Detector.load(tmp_path)
    assert "hand.onnx" in str(err.value) and "pointcog train detector" in str(err.value)
    hand.unlink()
    with pytest.raises(ModelError) as err:
        Detector.load(tmp_path)
    assert "hand.onnx" in str(err.value) and "missing" in str(err.value) and "pointcog train detector" in str(err.value)
    (tmp_path / "gesture.onnx").write_bytes(b"not a model")
    with pytest.raises(ModelError, match="gesture.onnx"):
        models.session("gesture", tmp_path)


@pytest.mark.parametrize("name", ["close", "mid", "far", "demo"])
def test_detector_finds_the_hand_on_rendered_frames(make_sim, scenes_dir, detector, name):
    f = make_sim(scenes_dir / f"{name}.yaml").render()
    t = f.truth
    assert t.hand_box is not None
    det = detector.run(f.frame.rgb)
    assert det.found and det.ms > 0, det.reason
    hand = det.best("hand")
    assert hand is not None and iou(np.array(hand), np.array(t.hand_box))[0, 0] >= 0.5, (name, hand, t.hand_box)
    human = det.best("human")
    assert human is not None and iou(np.array(human), np.array(t.human_box))[0, 0] >= 0.5, (name, human, t.human_box)
    assert det.boxes.shape == (len(det.classes), 4) and det.scores.shape == (len(det.classes),)
    assert set(det.classes) <= {"hand", "human"}


def test_empty_room_gives_no_hand(make_sim, scenes_dir, detector):
    from sim.scene.spec import load_scene

    for name in ("demo", "mid"):
        scene = load_scene(scenes_dir / f"{name}.yaml")
        scene = replace(scene, robot=replace(scene.robot, yaw_deg=scene.robot.yaw_deg + 180.0))  # the person is behind
        f = make_sim(scene).render()
        assert f.truth.hand_box is None and f.truth.human_box is None
        det = detector.run(f.frame.rgb)
        assert det.best("hand") is None and not det.found, (name, det.boxes, det.scores)


@pytest.mark.parametrize(
    "image",
    [
        np.zeros((480, 640, 3), np.uint8),
        np.full((480, 640, 3), 255, np.uint8),
        np.full((480, 640, 3), 128, np.uint8),
        np.zeros((1, 1, 3), np.uint8),
        np.zeros((0, 0, 3), np.uint8),
        np.full((480, 640, 3), np.nan, np.float32),
        np.zeros((480, 640), np.uint8),
        None,
    ],
)
def test_degenerate_images_give_an_empty_result(detector, image):
    det = detector.run(image)
    assert isinstance(det, Detections)
    assert not det.found and det.reason and len(det.boxes) == 0 and det.best("hand") is None and det.best("human") is None


def test_detections_best_and_crop_geometry():
    d = Detections(
        found=True,
        boxes=np.array([[0, 0, 10, 10], [5, 5, 20, 20], [0, 0, 100, 200]], np.float32),
        scores=np.array([0.4, 0.9, 0.8], np.float32),
        classes=("hand", "hand", "human"),
    )
    assert d.best("hand") == (5.0, 5.0, 20.0, 20.0) and d.best("human") == (0.0, 0.0, 100.0, 200.0)
    assert d.best_score("hand") == pytest.approx(0.9)
    x0, y0, side = crop_square((300, 200, 340, 300))
    assert side >= 96 and x0 <= 300 and y0 <= 200 and x0 + side >= 340 and y0 + side >= 300


def test_mask_box_is_the_visible_pixels_edges():
    from pointcog.detect import mask_box

    mask = np.zeros((48, 64), np.uint16)
    mask[10:20, 30:34] = 6
    mask[5, 2] = 5
    assert mask_box(mask, 6) == (30.0, 10.0, 34.0, 20.0)
    assert mask_box(mask, 5) == (2.0, 5.0, 3.0, 6.0)
    assert mask_box(mask, 7) is None and mask_box(None, 6) is None


def test_evaluation_counts_the_other_hand_as_false_positive_or_ignores_it():
    """Analytic AP: frame 0 has the gesturing hand at H and the other hand at O; the detector puts its best box on O.

    Ranked hand boxes: O (0.9), H (0.8), H2 (0.7, frame 1), clutter C (0.6, frame 1). Strict: FP, TP, TP, FP, so
    the interpolated precision is 2/3 at every recall level: AP 0.667. With O an ignore region: TP, TP, FP: AP 1.
    """
    pytest.importorskip("pycocotools", reason="pycocotools is in the dev extra")
    from types import SimpleNamespace

    from pointcog.detect import DetectorConfig, evaluate
    from pointcog.types import INSTANCE_IDS

    H, O, H2, C, P = (100, 100, 120, 124), (300, 200, 318, 222), (50, 60, 62, 74), (500, 400, 520, 420), (40, 20, 340, 460)
    masks = [np.zeros((480, 640), np.uint16) for _ in range(2)]
    masks[0][O[1] : O[3], O[0] : O[2]] = INSTANCE_IDS["other_hand"]
    outputs = {0: [(O, 0.9, "hand"), (H, 0.8, "hand"), (P, 0.95, "human")], 1: [(H2, 0.7, "hand"), (C, 0.6, "hand")]}

    class FakeDetector:
        config = DetectorConfig()

        def run(self, rgb, cfg, depth=None):
            return detections_of(outputs[int(rgb[0, 0, 0])])

    samples = []
    for i, (hand, human) in enumerate(((H, P), (H2, None))):
        rgb = np.full((480, 640, 3), i, np.uint8)
        truth = SimpleNamespace(
            hand_box=hand, human_box=human, human_boxes=[human] if human else [], bystanders=(), band="far" if i else "close"
        )
        samples.append(SimpleNamespace(index=i, frame=SimpleNamespace(rgb=rgb), truth=truth, mask=masks[i]))
    res = evaluate(samples, FakeDetector())
    assert res["ap50"]["hand"] == pytest.approx(2 / 3, abs=1e-6)
    assert res["ap50_other_hand_ignored"]["hand"] == pytest.approx(1.0)
    assert res["ap50"]["human"] == pytest.approx(1.0)
    assert res["ap50_by_band"]["close"]["hand"] == pytest.approx(0.5, abs=0.01)  # FP first, then the TP
    assert res["ap50_other_hand_ignored"]["close"] == pytest.approx(1.0)
    assert res["ap50_other_hand_ignored"]["far"] == pytest.approx(1.0)  # no other hand there: the same as strict
    assert res["ap50_by_band"]["far"]["human"] is None and res["frames_with_other_hand"] == 1
    assert res["recall50"] == {"hand": 1.0, "human": 1.0}
    outputs[1] = [(C, 0.6, "hand")]  # frame 1's hand is never found: recall 1/2 caps AP (FP O, TP H; then nothing)
    res = evaluate(samples, FakeDetector())
    assert res["recall50"]["hand"] == pytest.approx(0.5)
    assert res["ap50"]["hand"] == pytest.approx(51 / 101 * 0.5, abs=1e-6)
    assert res["ap50_other_hand_ignored"]["hand"] == pytest.approx(51 / 101, abs=1e-6)


def test_evaluation_counts_bystanders_as_people_and_their_hands_as_not_the_gesturing_one():
    """Analytic AP: the person P with hand H and a bystander B with hand BH; the detector's best human box is on B
    and its best hand box on BH. Humans: B (0.97) and P (0.95) both true: AP 1 (were B not a person: FP first, 0.5).
    Hands: BH (0.85) then H (0.8): strict FP, TP: AP 0.5; with the bystander's hand an ignore region: AP 1."""
    pytest.importorskip("pycocotools", reason="pycocotools is in the dev extra")
    from types import SimpleNamespace

    from pointcog.detect import DetectorConfig, evaluate

    H, P, B, BH = (100, 100, 120, 124), (40, 20, 340, 460), (400, 30, 560, 450), (420, 200, 440, 226)
    rows = [(BH, 0.85, "hand"), (H, 0.8, "hand"), (B, 0.97, "human"), (P, 0.95, "human")]

    class FakeDetector:
        config = DetectorConfig()

        def run(self, rgb, cfg, depth=None):
            return detections_of(rows)

    bystander = SimpleNamespace(human_box=B, hand_box=BH, other_hand_box=None)
    truth = SimpleNamespace(hand_box=H, human_box=P, human_boxes=[P, B], bystanders=(bystander,), band="mid")
    sample = SimpleNamespace(index=0, frame=SimpleNamespace(rgb=np.zeros((480, 640, 3), np.uint8)), truth=truth, mask=None)
    res = evaluate([sample], FakeDetector())
    assert res["ap50"]["human"] == pytest.approx(1.0) and res["people"] == 2
    assert res["ap50"]["hand"] == pytest.approx(0.5, abs=0.01)
    assert res["ap50_other_hand_ignored"]["hand"] == pytest.approx(1.0)
    truth.human_boxes, truth.bystanders = [P], ()  # the same detections on a one-person truth
    res = evaluate([sample], FakeDetector())
    assert res["ap50"]["human"] == pytest.approx(0.5, abs=0.01) and res["people"] == 1


def test_pipeline_takes_the_boxes_from_the_detector(make_sim, scenes_dir, detector):
    from pointcog.pipeline import Pipeline

    f = make_sim(scenes_dir / "demo.yaml").render()
    p = Pipeline(detector=detector).perceive(f.frame)
    assert "detect" in p.timings_ms and p.hand_box is not None
    assert iou(np.array(p.hand_box), np.array(f.truth.hand_box))[0, 0] >= 0.5
    assert p.segment is not None and p.segment.found


def test_onnx_export_round_trip(tmp_path):
    torch = pytest.importorskip("torch")
    import onnxruntime as ort

    from pointcog.train.detector import HAND_WIDTHS, HUMAN_WIDTHS
    from pointcog.train.nets import CenterNet, export_onnx

    torch.manual_seed(0)
    for net, shape in ((CenterNet(HUMAN_WIDTHS, deep=True), (1, 3, 128, 160)), (CenterNet(HAND_WIDTHS), (2, 3, 192, 192))):
        for m in net.modules():  # non-trivial batch-norm statistics
            if isinstance(m, torch.nn.BatchNorm2d):
                m.running_mean.uniform_(-0.2, 0.2)
                m.running_var.uniform_(0.5, 1.5)
        net.eval()
        x = torch.from_numpy(np.random.default_rng(1).normal(size=shape).astype(np.float32))
        path = tmp_path / "net.onnx"
        export_onnx(net, x[:1], str(path))
        assert not list(tmp_path.glob("*.data"))  # one self-contained file
        with torch.no_grad():
            want = net(x).numpy()
        got = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"]).run(None, {"input": x.numpy()})[0]
        np.testing.assert_allclose(got, want, atol=1e-4, rtol=0)


def test_warm_start_from_onnx_reproduces_the_export(tmp_path):
    """A net exported with folded BatchNorms, imported into a fresh net, gives the export's output; with its
    BatchNorms frozen a training-mode forward pass still does (batch statistics would undo the folding)."""
    torch = pytest.importorskip("torch")
    pytest.importorskip("onnx")

    from pointcog.train.detector import HAND_WIDTHS
    from pointcog.train.nets import CenterNet, RefineNet, export_onnx, freeze_batchnorm, warm_start

    torch.manual_seed(3)
    for make, shape in ((lambda: CenterNet(HAND_WIDTHS), (2, 3, 96, 96)), (RefineNet, (3, 3, 64, 64))):
        src = make()
        for m in src.modules():
            if isinstance(m, torch.nn.BatchNorm2d):
                m.running_mean.uniform_(-0.2, 0.2)
                m.running_var.uniform_(0.5, 1.5)
                m.weight.data.uniform_(0.5, 1.5)
                m.bias.data.uniform_(-0.1, 0.1)
        src.eval()
        x = torch.from_numpy(np.random.default_rng(4).normal(size=shape).astype(np.float32))
        export_onnx(src, x[:1], str(tmp_path / "net.onnx"))
        with torch.no_grad():
            want = src(x).numpy()
        dst = make()
        assert warm_start(dst, str(tmp_path), "net", x, log=lambda _: None) is True
        dst.train()
        freeze_batchnorm(dst)
        with torch.no_grad():
            np.testing.assert_allclose(dst(x).numpy(), want, atol=1e-4, rtol=0)
        torch.save(dst.state_dict(), str(tmp_path / "tuned.pt"))  # a fine-tuned run's weights stay folded
        assert warm_start(make(), str(tmp_path), "tuned", x, log=lambda _: None) is True
    torch.save(src.state_dict(), str(tmp_path / "plain.pt"))  # an ordinary run's weights train as usual
    assert warm_start(RefineNet(), str(tmp_path), "plain", x, log=lambda _: None) is False
    with pytest.raises(ValueError, match="net.onnx"):  # another architecture's export is refused by name
        warm_start(CenterNet((8, 16, 32, 48)), str(tmp_path), "net", torch.zeros(1, 3, 64, 64), log=lambda _: None)
    with pytest.raises(FileNotFoundError, match="missing.pt"):
        warm_start(RefineNet(), str(tmp_path), "missing", torch.zeros(1, 3, 64, 64), log=lambda _: None)


def _exported_hand_net(tmp_path, seed: int, head: str):
    """A hand CenterNet with trained-like BatchNorm statistics (so the export folds real numbers into each
    conv), exported to tmp_path/hand.onnx; returns it and a (2,3,96,96) input."""
    import torch

    from pointcog.train.detector import HAND_WIDTHS
    from pointcog.train.nets import CenterNet, export_onnx

    torch.manual_seed(seed)
    src = CenterNet(HAND_WIDTHS, head=head)
    for m in src.modules():
        if isinstance(m, torch.nn.BatchNorm2d):
            m.running_mean.uniform_(-0.2, 0.2)
            m.running_var.uniform_(0.5, 1.5)
            m.bias.data.uniform_(-0.1, 0.1)
    src.eval()
    x = torch.from_numpy(np.random.default_rng(seed + 1).normal(size=(2, 3, 96, 96)).astype(np.float32))
    export_onnx(src, x[:1], str(tmp_path / "hand.onnx"))
    return src, x


def test_light_head_starts_from_a_full_head_export_but_its_head(tmp_path):
    """A "dws"-head hand net warm-started from a "conv"-head export: the encoder and top-down path are the
    export's (same features), the output 1x1 layer is the old one's, the new depthwise and pointwise layers
    are fresh; it exports and round-trips like the other nets and costs a fraction of the full head."""
    torch = pytest.importorskip("torch")
    pytest.importorskip("onnx")
    import onnxruntime as ort

    from pointcog.train.detector import HAND_WIDTHS
    from pointcog.train.nets import CenterNet, export_onnx, warm_start

    src, x = _exported_hand_net(tmp_path, seed=5, head="conv")
    dst = CenterNet(HAND_WIDTHS, head="dws")
    fresh = [p.detach().clone() for p in dst.head[0].parameters()]
    assert warm_start(dst, str(tmp_path), "hand", x, log=lambda _: None) is True
    dst.eval()
    with torch.no_grad():

        def feats(n):
            s4 = n.s4(n.stem(x))
            s8 = n.s8(s4)
            return n.fuse4(s4 + n.up(n.lat8(n.fuse8(s8 + n.up(n.lat16(n.s16(s8)))))))

        np.testing.assert_allclose(feats(dst).numpy(), feats(src).numpy(), atol=1e-4, rtol=0)
    np.testing.assert_array_equal(dst.head[4].weight.detach().numpy(), src.head[2].weight.detach().numpy())
    assert all(torch.equal(a, b) for a, b in zip(fresh, dst.head[0].parameters()))  # untouched by the import
    macs = lambda n: sum(m.weight.numel() for m in n.head if isinstance(m, torch.nn.Conv2d))  # noqa: E731
    assert macs(dst) < macs(src) / 5
    export_onnx(dst, x[:1], str(tmp_path / "light.onnx"))
    got = ort.InferenceSession(str(tmp_path / "light.onnx"), providers=["CPUExecutionProvider"]).run(None, {"input": x.numpy()})[0]
    with torch.no_grad():
        np.testing.assert_allclose(got, dst(x).numpy(), atol=1e-4, rtol=0)
    with pytest.raises(ValueError, match="'conv' or 'dws'"):
        CenterNet(HAND_WIDTHS, head="wide")


def test_hand_crop_size_comes_from_the_model(detector):
    side = detector.hand.get_inputs()[0].shape[-1]
    assert detector.hand_size == side and models.load_manifest()["models"]["hand"]["training"].get("input", 192) == side


def test_decoding_window_and_mirror_average():
    from pointcog.detect import decode, flip_average

    out = np.zeros((5, 16, 16), np.float32)
    out[0, 6, 5], out[0, 6, 4], out[0, 5, 5] = 0.9, 0.5, 0.4  # one peak with a shoulder
    out[1:3] = 0.5
    out[3], out[4] = np.log(12.0), np.log(20.0)  # every cell votes for the same box
    b0, s0 = decode(out, 0.3, 3, window=0)
    b1, s1 = decode(out, 0.3, 3, window=1, power=2.0)
    assert len(b0) == len(b1) == 1 and s0[0] == s1[0] == pytest.approx(0.9)
    np.testing.assert_allclose(b0[0], [(5.5) * 4 - 6, 6.5 * 4 - 10, 5.5 * 4 + 6, 6.5 * 4 + 10], atol=1e-5)
    assert b1[0, 2] - b1[0, 0] == pytest.approx(12.0, abs=1e-4) and b1[0, 3] - b1[0, 1] == pytest.approx(20.0, abs=1e-4)
    assert b1[0, 0] < b0[0, 0] and b1[0, 1] < b0[0, 1]  # pulled towards the shoulder cells (left, above)
    assert decode(out, 0.95, 3, window=1)[0].shape == (0, 4)
    pair = np.stack([out, out[:, :, ::-1]])  # an input and its mirror image give the same maps back
    np.testing.assert_allclose(flip_average(pair, 1)[0], out, atol=1e-6)


def test_lookup_table_input_has_the_bits_of_the_arithmetic_and_mirrors_exactly():
    from pointcog.detect import MEAN, STD, mirrored_batch, normalise

    rng = np.random.default_rng(3)
    crops = [rng.integers(0, 256, (24, 20, 3), dtype=np.uint8) for _ in range(2)]
    crops[0][0, 0] = (0, 128, 255)  # both ends of the table and the middle
    arithmetic = [((c.astype(np.float32) / 255.0 - MEAN) / STD).transpose(2, 0, 1) for c in crops]
    batch = mirrored_batch(crops, True)
    assert batch.shape == (4, 3, 24, 20) and batch.dtype == np.float32 and batch.flags.c_contiguous
    for i, a in enumerate(arithmetic):
        np.testing.assert_array_equal(batch[i], a)  # the same bits, not just close
        np.testing.assert_array_equal(batch[2 + i], a[:, :, ::-1])  # crop i mirrored left-right
    np.testing.assert_array_equal(mirrored_batch(crops, False), batch[:2])
    np.testing.assert_array_equal(normalise(crops[1]), arithmetic[1])
    np.testing.assert_array_equal(normalise(crops[1].astype(np.float32)), arithmetic[1])  # the float path
    np.testing.assert_allclose(normalise(crops[0])[:, 0, 0], [-0.45 / 0.25, (128 / 255 - 0.45) / 0.25, 0.55 / 0.25], rtol=1e-6)


class _FixedSession:
    """An onnxruntime-like session that returns fixed refiner outputs (one row per input crop)."""

    def __init__(self, rows: np.ndarray, side: int = 64) -> None:
        self.rows = np.asarray(rows, np.float32)
        self.side = side
        self.seen: list[tuple[int, ...]] = []

    def get_inputs(self):
        return [type("I", (), {"name": "input", "shape": ["batch", 3, self.side, self.side]})()]

    def run(self, _names, feeds):
        self.seen.append(feeds["input"].shape)
        return [self.rows[: feeds["input"].shape[0]]]


def test_refiner_moves_boxes_in_crop_units_and_fuses_scores():
    from pointcog.detect import REFINE_GAIN, DetectorConfig, refine_outputs, refine_square, to_crop

    box = (100.0, 50.0, 120.0, 90.0)  # 20 x 40: crop side 2 x 40 = 80, centred on the box
    sq = refine_square(box)
    assert sq == (70.0, 30.0, 80.0)
    np.testing.assert_allclose(to_crop(box, sq), [0.375, 0.25, 0.625, 0.75])
    assert refine_square((10, 10, 12, 13))[2] == 24.0  # never below REFINE_MIN
    truth = np.array([96.0, 46.0, 124.0, 86.0])
    d = (to_crop(truth, sq) - to_crop(box, sq)) * REFINE_GAIN
    mirrored = [-d[2], d[1], -d[0], d[3]]  # what a mirror-consistent net says about the mirrored crop
    rows = np.array([[2.0, *d], [0.0, *mirrored]])
    p, delta = refine_outputs(rows, 1, flip=True)
    assert p[0] == pytest.approx(1 / (1 + np.exp(-1.0)))  # logits averaged: (2 + 0) / 2
    np.testing.assert_allclose(np.array(box) + delta[0] * sq[2], truth, atol=1e-9)
    det = Detector.__new__(Detector)
    det.refine_rgbd = None
    det.refine = _FixedSession(rows[[0, 0, 1, 1]])
    boxes = np.array([box, (300.0, 200.0, 310.0, 212.0)], np.float32)
    # rows for crops [a, b, mirror a, mirror b]: both candidates get the same correction in crop units
    moved, fused = det.refine_hands(
        np.zeros((480, 640, 3), np.uint8), boxes, np.array([0.64, 0.25], np.float32), DetectorConfig(refine_weight=0.5, refine_passes=1)
    )
    assert det.refine.seen == [(4, 3, 64, 64)]  # one batch: the crops and their mirror images
    np.testing.assert_allclose(moved[0], truth, atol=1e-4)
    assert fused[0] == pytest.approx(np.sqrt(0.64 * p[0]), rel=1e-5) and fused[1] == pytest.approx(np.sqrt(0.25 * p[0]), rel=1e-5)
    same, kept = det.refine_hands(
        np.zeros((480, 640, 3), np.uint8), boxes, np.array([0.64, 0.25], np.float32), DetectorConfig(refine_weight=0.0)
    )
    assert same is boxes and kept[0] == pytest.approx(0.64)


class _MapSession:
    """An onnxruntime-like CenterNet session that answers the same (5,H,W) map for every input."""

    def __init__(self, out: np.ndarray, shape: list) -> None:
        self.out, self.shape = out.astype(np.float32), shape

    def get_inputs(self):  # noqa: ANN201
        return [type("I", (), {"name": "input", "shape": self.shape})()]

    def run(self, _names, feeds):  # noqa: ANN001, ANN201
        return [np.repeat(self.out[None], len(feeds["input"]), axis=0)]


def test_hand_candidates_below_the_final_threshold_pass_when_the_refiner_vouches_for_them():
    from pointcog.detect import STRIDE, DetectorConfig, decode, whole_frame_square

    side = 64
    hand_map = np.zeros((5, side // STRIDE, side // STRIDE))
    hand_map[0, 4, 4], hand_map[0, 11, 11] = 0.26, 0.25  # two candidates under the final threshold (0.3)
    hand_map[3:] = np.log(8.0)
    humans = _MapSession(np.zeros((5, 32, 40)), ["batch", 3, 128, 160])  # no human: the hand net sees the whole frame
    # the refiner's logits for the crops [first, second, first mirrored, second mirrored]: sure of the first only
    refiner = _FixedSession(np.array([[5.0, 0, 0, 0, 0], [-5.0, 0, 0, 0, 0], [5.0, 0, 0, 0, 0], [-5.0, 0, 0, 0, 0]]))
    cfg = DetectorConfig(flip_human=False, flip_hand=False, refine_passes=1)
    det = Detector(humans, _MapSession(hand_map, ["batch", 3, side, side]), cfg, refiner)  # type: ignore[arg-type]
    rgb = np.random.default_rng(3).integers(0, 256, (480, 640, 3), dtype=np.uint8)  # any image with contrast
    r = det.run(rgb)
    boxes, scores = r.of("hand")
    x0, y0, f = whole_frame_square(640, 480)
    want = decode(hand_map, 0.2, 2)[0][0] * (f / side) + np.array([x0, y0, x0, y0])
    assert r.found and len(boxes) == 1
    np.testing.assert_allclose(boxes[0], want, atol=1e-3)  # the first candidate, its box unmoved (zero edits)
    assert scores[0] == pytest.approx(0.26**0.7 * (1 / (1 + np.exp(-5.0))) ** 0.3, rel=1e-4)
    assert not det.run(rgb, replace(cfg, hand_candidate_threshold=0.3)).found  # neither is a candidate at 0.3
    low = det.run(rgb, replace(cfg, hand_threshold=0.02))  # a final threshold under both refined scores
    assert len(low.of("hand")[0]) == 2 and low.of("hand")[1][1] == pytest.approx(0.25**0.7 * (1 / (1 + np.exp(5.0))) ** 0.3, rel=1e-4)
    assert len(det.run(rgb, eval_config(cfg)).of("hand")[0]) == 2


def test_orbit_views_leave_out_every_first_stage_hand_candidate():
    """What a view leaves out of its objects is every peak at the run-time threshold, whatever its refined score."""
    from pointcog.detect import STRIDE, DetectorConfig
    from sim.loop.learning import exclusion_config

    hand_map = np.zeros((5, 16, 16))
    hand_map[0, 4, 4], hand_map[0, 11, 11], hand_map[0, 8, 2] = 0.35, 0.32, 0.25  # the refiner disowns the second
    hand_map[3:] = np.log(8.0)
    humans = _MapSession(np.zeros((5, 32, 40)), ["batch", 3, 128, 160])
    rows = np.array([[5.0, 0, 0, 0, 0], [-5.0, 0, 0, 0, 0], [-5.0, 0, 0, 0, 0]])
    refiner = _FixedSession(np.concatenate([rows, rows]))  # the crops, then their mirror images
    cfg = DetectorConfig(flip_human=False, flip_hand=False, refine_passes=1)
    det = Detector(humans, _MapSession(hand_map, ["batch", 3, 16 * STRIDE, 16 * STRIDE]), cfg, refiner)  # type: ignore[arg-type]
    rgb = np.random.default_rng(3).integers(0, 256, (480, 640, 3), dtype=np.uint8)
    assert len(det.run(rgb).of("hand")[0]) == 1  # the run-time answer: the hand the refiner vouches for
    left_out = det.run(rgb, exclusion_config(cfg)).of("hand")[0]
    assert len(left_out) == 2  # both peaks at 0.3 or more, not the 0.25 one


def test_refiner_crops_at_the_input_side_its_model_declares():
    from pointcog.detect import DetectorConfig, input_side

    box = np.array([[100.0, 50.0, 120.0, 90.0]], np.float32)
    rows = np.zeros((2, 5), np.float32)  # no correction, P = 0.5
    for side in (64, 96):
        det = Detector.__new__(Detector)
        det.refine_rgbd = None
        det.refine = _FixedSession(rows, side)
        moved, _ = det.refine_hands(np.zeros((480, 640, 3), np.uint8), box, np.array([0.5], np.float32), DetectorConfig(refine_passes=1))
        assert det.refine.seen == [(2, 3, side, side)] and input_side(det.refine, 64) == side
        np.testing.assert_allclose(moved, box)
    open_side = _FixedSession(rows, 64)
    open_side.get_inputs = lambda: [type("I", (), {"name": "input", "shape": ["batch", 3, "h", "w"]})()]
    assert input_side(open_side, 64) == 64  # a file that leaves the side open: the default


class _PassSession(_FixedSession):
    """A refiner stand-in whose k-th call returns the k-th set of rows."""

    def __init__(self, passes: list[np.ndarray]) -> None:
        super().__init__(passes[0])
        self.passes = [np.asarray(r, np.float32) for r in passes]

    def run(self, _names, feeds):
        self.seen.append(feeds["input"].shape)
        return [self.passes[len(self.seen) - 1]]


def test_a_second_refiner_pass_recrops_at_the_moved_box_and_takes_half_its_step():
    from pointcog.detect import REFINE_GAIN, DetectorConfig, refine_outputs, refine_square

    box = np.array([[100.0, 50.0, 120.0, 90.0]], np.float32)  # crop side 80
    first = np.array([[2.0, -0.2, -0.2, 0.2, 0.2]] * 2)  # each edge 0.05 crop units out: 4 px -> 28 x 48, side 96
    first[1, 1:] = [-0.2, -0.2, 0.2, 0.2]  # the mirrored crop agrees (symmetric growth)
    second = np.array([[-3.0, 0.4, 0.0, 0.0, 0.0]] * 2)  # the re-cut crop says: left edge 0.1 crop units in
    second[1, 1:] = [0.0, 0.0, -0.4, 0.0]  # mirrored: the right edge of the mirror image, 0.1 in
    det = Detector.__new__(Detector)
    det.refine_rgbd = None
    det.refine = _PassSession([first, second])
    moved, fused = det.refine_hands(
        np.zeros((480, 640, 3), np.uint8),
        box,
        np.array([0.64], np.float32),
        DetectorConfig(refine_weight=0.5, refine_passes=2, refine_step=0.5),
    )
    assert det.refine.seen == [(2, 3, 64, 64), (2, 3, 64, 64)]
    after_one = np.array([96.0, 46.0, 124.0, 94.0])
    side_two = refine_square(tuple(after_one))[2]
    assert side_two == 96.0  # the second crop is cut around the moved box, not the first one
    np.testing.assert_allclose(moved[0], after_one + 0.5 * np.array([0.1, 0, 0, 0]) * side_two, atol=1e-4)
    p_first, _ = refine_outputs(first, 1, True)
    assert fused[0] == pytest.approx(np.sqrt(0.64 * p_first[0]), rel=1e-5)  # the score keeps the first pass's P
    assert REFINE_GAIN == 4.0  # the rows above are written in crop units x 4
    with pytest.raises(ValueError, match="refine_passes = 0"):
        DetectorConfig(refine_passes=0)


def test_refiner_training_refuses_an_input_side_it_cannot_use():
    from pointcog.train.refine import train

    for side in (40, 16):
        with pytest.raises(ValueError, match=f"refiner input side {side}: use a multiple of 16"):
            train("/nonexistent", "/nonexistent", side=side)


def test_refiner_training_names_a_missing_warm_start(tmp_path):
    from pointcog.train.refine import train

    with pytest.raises(FileNotFoundError, match=f"--init {tmp_path}: no human_refine.pt or human_refine.onnx there"):
        train("/nonexistent", "/nonexistent", kind="human", init=str(tmp_path))


def test_human_refiner_crops_the_body_and_moves_its_box():
    from pointcog.detect import HUMAN_REFINE_SCALE, REFINE_GAIN, DetectorConfig, refine_square, to_crop

    box = np.array([100.0, 50.0, 200.0, 350.0])  # 100 x 300: crop side 1.3 x 300 = 390, centred on the box
    sq = refine_square(tuple(box), HUMAN_REFINE_SCALE, 48.0)
    np.testing.assert_allclose(sq, (-45.0, 5.0, 390.0))
    truth = np.array([90.0, 40.0, 215.0, 380.0])
    d = (to_crop(truth, sq) - to_crop(box, sq)) * REFINE_GAIN
    rows = np.array([[-1.0, *d], [-1.0, -d[2], d[1], -d[0], d[3]]])  # P = sigmoid(-1) from both crops
    det = Detector.__new__(Detector)
    det.human_refine_rgbd = None
    det.human_refine = _FixedSession(rows)
    moved, fused = det.refine_humans(
        np.zeros((480, 640, 3), np.uint8),
        box[None].astype(np.float32),
        np.array([0.81], np.float32),
        DetectorConfig(human_refine_weight=0.5),
    )
    assert det.human_refine.seen == [(2, 3, 64, 64)]
    np.testing.assert_allclose(moved[0], truth, atol=1e-3)
    assert fused[0] == pytest.approx(np.sqrt(0.81 / (1 + np.e)), rel=1e-5)  # a low P pulls the score down
    same, kept = det.refine_humans(
        np.zeros((480, 640, 3), np.uint8),
        box[None].astype(np.float32),
        np.array([0.81], np.float32),
        DetectorConfig(human_refine_weight=0.0),
    )
    assert kept[0] == pytest.approx(0.81) and np.array_equal(same[0], box)


def test_a_models_folder_without_the_refiner_runs_one_stage(tmp_path, make_sim, scenes_dir, detector):
    import json

    src = models.models_dir()
    for f in src.glob("*.onnx"):
        shutil.copy(f, tmp_path / f.name)
    manifest = json.loads((src / models.MANIFEST).read_text())
    manifest["models"].pop("hand_refine", None)
    manifest["models"].pop("human_refine", None)
    (tmp_path / models.MANIFEST).write_text(json.dumps(manifest))
    one_stage = Detector.load(tmp_path)
    assert one_stage.refine is None and one_stage.human_refine is None
    f = make_sim(scenes_dir / "mid.yaml").render()
    a = one_stage.run(f.frame.rgb)
    b = detector.run(f.frame.rgb, replace(detector.config, refine_weight=0.0, human_refine_weight=0.0))
    np.testing.assert_array_equal(a.boxes, b.boxes)
    np.testing.assert_array_equal(a.scores, b.scores)


def test_refiner_export_round_trip(tmp_path):
    torch = pytest.importorskip("torch")
    import onnxruntime as ort

    from pointcog.train.nets import RefineNet, export_onnx
    from pointcog.train.refine import WIDTHS

    torch.manual_seed(0)
    net = RefineNet(WIDTHS)
    for m in net.modules():
        if isinstance(m, torch.nn.BatchNorm2d):
            m.running_mean.uniform_(-0.2, 0.2)
            m.running_var.uniform_(0.5, 1.5)
    net.eval()
    x = torch.from_numpy(np.random.default_rng(2).normal(size=(3, 3, 64, 64)).astype(np.float32))
    export_onnx(net, x[:1], str(tmp_path / "r.onnx"))
    with torch.no_grad():
        want = net(x).numpy()
    got = ort.InferenceSession(str(tmp_path / "r.onnx"), providers=["CPUExecutionProvider"]).run(None, {"input": x.numpy()})[0]
    assert got.shape == (3, 5)
    np.testing.assert_allclose(got, want, atol=1e-4, rtol=0)


def test_skin_augmentation_changes_only_the_persons_skin():
    from pointcog.train.common import skin_gain, skin_pixels

    rgb = np.zeros((40, 60, 3), np.uint8)
    ids = np.zeros((40, 60), np.uint16)
    rgb[:] = (90, 90, 90)  # grey floor
    ids[:, 30:] = 4
    rgb[:, 30:45] = (200, 150, 110)  # bare arm: skin-coloured part of the person
    rgb[:, 45:] = (40, 90, 200)  # blue shirt
    ids[10:20, 20:30], rgb[10:20, 20:30] = 5, (180, 135, 99)  # the hand: same chromaticity, darker (shading)
    ids[30:35, 0:5], rgb[30:35, 0:5] = 6, (200, 150, 110)  # the other hand
    skin = skin_pixels(rgb, ids)
    assert skin[10:20, 20:30].all() and skin[30:35, 0:5].all() and skin[:, 30:45].all()
    assert not skin[:, 45:].any() and not skin[:10, :30].any()  # shirt and floor are not skin
    rng = np.random.default_rng(3)
    out = skin_gain(rgb, skin, rng, (0.5, 0.5), p=1.0)
    assert np.array_equal(out[~skin], rgb[~skin])
    ratio = out[skin].astype(float) / rgb[skin]
    assert 0.45 <= ratio.min() and ratio.max() <= 0.55
    assert skin_gain(rgb, skin, rng, None) is rgb  # off: nothing drawn, nothing changed
    assert not skin_pixels(rgb, np.zeros_like(ids)).any()  # no hands, no skin reference


def test_deep_hand_net_grows_from_a_shallow_export_with_the_same_output(tmp_path):
    """A hand net given the stride-32 context branch, warm-started from the export of one without it: every
    shared layer is imported and the new branch enters at zero, so before training it computes what the
    export does (checked against onnxruntime); the branch's own layers are there to train."""
    torch = pytest.importorskip("torch")
    pytest.importorskip("onnx")

    from pointcog.train.detector import HAND_WIDTHS
    from pointcog.train.nets import CenterNet, freeze_batchnorm, warm_start

    src, x = _exported_hand_net(tmp_path, seed=7, head="dws")
    with torch.no_grad():
        want = src(x).numpy()
    dst = CenterNet(HAND_WIDTHS, deep=True, head="dws")
    logs = []
    assert warm_start(dst, str(tmp_path), "hand", x, log=logs.append) is True
    assert "fresh" in logs[0] and "s32" in logs[0] and "lat32" in logs[0]
    dst.train()
    freeze_batchnorm(dst)
    with torch.no_grad():
        np.testing.assert_allclose(dst(x).numpy(), want, atol=1e-4, rtol=0)
        assert float(dst.lat32.weight.abs().sum()) == 0.0
    out = dst(x)  # the zero lateral still passes gradient to itself, so the branch can learn
    out[:, 0].sum().backward()
    assert float(dst.lat32.weight.grad.abs().sum()) > 0
    torch.save(dst.state_dict(), str(tmp_path / "grown.pt"))  # its weights stay folded for the next fine-tune
    assert warm_start(CenterNet(HAND_WIDTHS, deep=True, head="dws"), str(tmp_path), "grown", x, log=lambda _: None) is True
    with pytest.raises(ValueError, match="hand.onnx"):  # other widths cannot grow from it
        warm_start(CenterNet((8, 16, 32, 48), deep=True), str(tmp_path), "hand", torch.zeros(1, 3, 64, 64), log=lambda _: None)


class _StubRefiner:
    """An onnxruntime-like session of a 4-channel refiner that records its input and answers zero edits."""

    def __init__(self, channels: int, side: int = 32) -> None:
        self.shape = [None, channels, side, side]
        self.batches: list[np.ndarray] = []

    def get_inputs(self):  # noqa: ANN201
        from types import SimpleNamespace

        return [SimpleNamespace(name="input", shape=self.shape)]

    def run(self, _outputs, feeds):  # noqa: ANN001, ANN201
        x = feeds["input"]
        self.batches.append(x)
        return [np.zeros((len(x), 5), np.float32)]


def _hand_depth_frame() -> np.ndarray:
    depth = np.full((120, 160), 2.0, np.float32)  # a wall 2 m away
    depth[40:80, 60:100] = 1.0  # the hand, 1 m away
    depth[40:50, 90:100] = 0.8  # a finger 20 cm nearer, on the hand's right
    depth[70:80, 60:70] = 0.0  # no reading
    return depth


def test_refine_depth_plane_is_relative_to_the_box_median():
    from pointcog.detect import refine_depth_plane
    from pointcog.gesture import DEPTH_CLIP

    depth = _hand_depth_frame()
    plane = refine_depth_plane(depth, (60, 40, 100, 80), (40.0, 20.0, 80.0), 80)  # 1 crop pixel a frame pixel
    assert plane.shape == (80, 80) and plane.dtype == np.float32
    assert plane[40, 30] == pytest.approx(0.0)  # the hand, at its own median
    assert plane[25, 55] == pytest.approx(-2.0)  # the finger: 0.2 m nearer in 0.1 m units
    assert plane[5, 5] == pytest.approx(DEPTH_CLIP)  # the wall, 1 m behind: clipped
    assert plane[55, 25] == pytest.approx(DEPTH_CLIP)  # no reading counts as far
    depth[70:80, 60:70] = np.nan  # a NaN or infinite reading is no reading too, and leaves the median alone
    depth[40:45, 60:70] = np.inf
    bad = refine_depth_plane(depth, (60, 40, 100, 80), (40.0, 20.0, 80.0), 80)
    assert np.isfinite(bad).all() and bad[55, 25] == pytest.approx(DEPTH_CLIP) and bad[22, 25] == pytest.approx(DEPTH_CLIP)
    assert bad[40, 30] == pytest.approx(0.0)


def test_rgbd_refiner_gets_the_depth_planes_mirrored_with_the_rgb():
    from pointcog.detect import refine_boxes, refine_depth_plane, refine_square

    rng = np.random.default_rng(5)
    rgb = rng.integers(0, 255, (120, 160, 3), dtype=np.uint8)
    depth = _hand_depth_frame()
    boxes = np.array([[60, 40, 100, 80], [10, 10, 30, 40]], np.float32)
    stub = _StubRefiner(4)
    out, _ = refine_boxes(stub, rgb, boxes, np.ones(2, np.float32), 0.3, 1.0, 2.0, 24.0, depth=depth)  # type: ignore[arg-type]
    x = stub.batches[0]
    assert x.shape == (4, 4, 32, 32)  # two boxes and their mirror images, RGB + depth
    want = refine_depth_plane(depth, boxes[0], refine_square(tuple(boxes[0])), 32)
    np.testing.assert_array_equal(x[0, 3], want)
    np.testing.assert_array_equal(x[2, 3], want[:, ::-1])  # the mirrored crop's depth is mirrored
    np.testing.assert_array_equal(x[2, :3], x[0, :3, :, ::-1])
    np.testing.assert_allclose(out, boxes)  # zero edits leave the boxes where they were
    with pytest.raises(ValueError, match="RGB-D"):
        refine_boxes(stub, rgb, boxes, np.ones(2, np.float32), 0.3, 1.0, 2.0, 24.0)  # type: ignore[arg-type]


def test_detector_uses_the_rgbd_refiners_only_with_depth(detector):
    stub = _StubRefiner(4, side=96)
    det = Detector(detector.human, detector.hand, detector.config, detector.refine, detector.human_refine, stub)  # type: ignore[arg-type]
    depth = _hand_depth_frame()
    assert det.hand_refiner(None) is detector.refine and det.hand_refiner(depth) is stub
    assert Detector(detector.human, detector.hand, detector.config, detector.refine).hand_refiner(depth) is detector.refine
    humans = Detector(detector.human, detector.hand, detector.config, None, detector.human_refine, None, stub)  # type: ignore[arg-type]
    assert humans.human_refiner(None) is detector.human_refine and humans.human_refiner(depth) is stub
    assert humans.hand_refiner(depth) is None
    rgb = np.random.default_rng(1).integers(0, 255, (480, 640, 3), dtype=np.uint8)
    r = det.run(rgb, depth=depth)  # depth of the wrong size
    assert not r.found and "depth image of shape (120, 160)" in r.reason


def test_the_hand_goes_with_the_person_whose_box_holds_it():
    """A bystander's box scores best; the pipeline's person is the one around the hand (else the best one)."""
    hand, person, bystander = (100, 100, 120, 124), (40, 20, 340, 460), (400, 30, 560, 450)
    det = Detections(
        found=True,
        boxes=np.array([hand, bystander, person], np.float32),
        scores=np.array([0.8, 0.97, 0.9], np.float32),
        classes=("hand", "human", "human"),
    )
    assert det.best("human") == bystander and det.hand_and_person() == (hand, person)
    far = Detections(found=True, boxes=np.array([(600, 5, 610, 15), *det.boxes[1:]]), scores=det.scores, classes=det.classes)
    assert far.hand_and_person() == ((600, 5, 610, 15), bystander)  # no box holds it: the best one
    alone = Detections(found=False, boxes=det.boxes[1:], scores=det.scores[1:], classes=det.classes[1:])
    assert alone.hand_and_person() == (None, bystander)
