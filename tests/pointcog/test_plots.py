"""pointcog.plots and ``pointcog eval ... --plots``: PNG and SVG files with one series per method, band or class."""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

pytest.importorskip("matplotlib", reason="matplotlib is a core dependency (pyproject.toml)")

from pointcog import plots  # noqa: E402
from pointcog.evaluation import DirectionRecord, summarize_directions  # noqa: E402
from tests.conftest import detections_of

REPO = Path(__file__).resolve().parents[2]
PNG = b"\x89PNG\r\n\x1a\n"


def _series(svg: Path) -> list[str]:
    """The gids of the figure's series, in drawing order (ET: the SVG is well-formed)."""
    root = ET.parse(svg).getroot()
    return [e.get("id")[len("series-") :] for e in root.iter() if (e.get("id") or "").startswith("series-")]


def _check(paths: list[Path], names: list[str]) -> None:
    assert [p.name for p in paths] == [f"{n}.{fmt}" for n in names for fmt in ("png", "svg")]
    for p in paths:
        if p.suffix == ".png":
            assert p.read_bytes()[:8] == PNG and p.stat().st_size > 5000
        else:
            assert ET.parse(p).getroot().tag.endswith("svg")


def _records() -> list[DirectionRecord]:
    rng = np.random.default_rng(3)
    recs = []
    for i in range(30):
        band = ("close", "mid", "far")[i % 3]
        recs.append(
            DirectionRecord(
                i,
                band,
                {
                    "thesis": float(rng.uniform(0, 40)),
                    "finger+": float(rng.uniform(0, 12)),
                    "pca": None if i % 5 == 0 else float(rng.uniform(5, 60)),
                },
            )
        )
    return recs


def test_direction_histograms_and_cumulative_curves_per_band_and_method(tmp_path):
    recs = _records()
    summary = summarize_directions(recs)
    paths = plots.direction_figures(recs, summary, tmp_path, (10, 20, 30))
    _check(paths, ["direction_hist", "direction_cumulative"])
    for name in ("direction_hist", "direction_cumulative"):
        series = _series(tmp_path / f"{name}.svg")
        assert series == ["thesis", "finger+", "pca"] * 4  # 3 methods in each of all, close, mid, far
    svg = (tmp_path / "direction_cumulative.svg").read_text()
    assert "thesis Table 2.7 thresholds dotted" in svg  # the title (a comment beside its glyphs)
    assert "<dc:date>" not in svg  # no date: the same figures give the same bytes
    again = plots.direction_figures(recs, summary, tmp_path / "again", (10, 20, 30))
    assert [p.read_bytes() for p in again] == [p.read_bytes() for p in paths]


def test_cumulative_curve_tops_out_at_the_share_that_answered(tmp_path):
    recs = _records()
    plots.direction_figures(recs, summarize_directions(recs), tmp_path)
    root = ET.parse(tmp_path / "direction_cumulative.svg").getroot()
    g = next(e for e in root.iter() if e.get("id") == "series-pca")  # the "all" panel's pca curve: 24 of 30 answered
    d = " ".join(p.get("d") for p in g.iter() if p.get("d"))
    ys = [float(v) for v in re.findall(r"[ML]\s*[-0-9.]+\s+([-0-9.]+)", d)]
    top, bottom = min(ys), max(ys)  # SVG y grows downwards
    g1 = next(e for e in root.iter() if e.get("id") == "series-finger+")  # all 30 answered: reaches 1
    ys1 = [float(v) for v in re.findall(r"[ML]\s*[-0-9.]+\s+([-0-9.]+)", " ".join(p.get("d") for p in g1.iter() if p.get("d")))]
    assert (bottom - top) / (max(ys1) - min(ys1)) == pytest.approx(24 / 30, abs=0.01)


def test_sweep_and_target_figures(tmp_path):
    recs = _records()
    summary = summarize_directions(recs)
    summary["sweep"] = {
        "thesis(N1=3,s1=2;N2=2,s2=2)": summary["methods"]["thesis"],
        "thesis(N1=4,s1=3;N2=2,s2=2)": summary["methods"]["pca"],
    }
    paths = plots.direction_figures(recs, summary, tmp_path)
    assert (tmp_path / "direction_sweep.svg") in paths
    assert _series(tmp_path / "direction_sweep.svg") == ["mean", "under_10", "under_20", "under_30"]
    runs = [
        {
            "ray": ray,
            "n": 9,
            "methods": {"ray-likelihood": {"success": 0.9, "n": 9}, "cone": {"success": 0.5, "n": 9}, "nearest": {"success": None, "n": 9}},
        }
        for ray in ("estimated", "truth")
    ]
    _check(plots.target_figure(runs, tmp_path), ["target_success"])
    assert _series(tmp_path / "target_success.svg") == ["estimated", "truth"]
    root = ET.parse(tmp_path / "target_success.svg").getroot()
    assert len([e for e in root.iter() if (e.get("id") or "").startswith("bar-estimated-")]) == 2  # 3 methods, 3 bars


class _FakeDetector:
    """Hand boxes O (other hand, 0.9), H (0.8) in frame 0 and H2 (0.7), clutter C (0.6) in frame 1, as in test_detect."""

    H, O, H2, C, P = (100, 100, 120, 124), (300, 200, 318, 222), (50, 60, 62, 74), (500, 400, 520, 420), (40, 20, 340, 460)

    def __init__(self):
        from pointcog.detect import DetectorConfig

        self.config = DetectorConfig()
        self.outputs = {
            0: [(self.O, 0.9, "hand"), (self.H, 0.8, "hand"), (self.P, 0.95, "human")],
            1: [(self.H2, 0.7, "hand"), (self.C, 0.6, "hand")],
        }

    def run(self, rgb, cfg, depth=None):
        return detections_of(self.outputs[int(rgb[0, 0, 0])])


def test_detector_precision_recall_curves_per_class_and_band(tmp_path):
    pytest.importorskip("pycocotools", reason="pycocotools is in the dev extra")
    from pointcog.detect import evaluate

    det = _FakeDetector()
    samples = []
    for i, (hand, human) in enumerate(((det.H, det.P), (det.H2, None))):
        truth = SimpleNamespace(
            hand_box=hand, human_box=human, human_boxes=[human] if human else [], bystanders=(), band="far" if i else "close"
        )
        samples.append(
            SimpleNamespace(
                index=i, frame=SimpleNamespace(rgb=np.full((480, 640, 3), i, np.uint8)), truth=truth, mask=np.zeros((480, 640), np.uint16)
            )
        )
    assert "pr50" not in evaluate(samples, det)
    res = evaluate(samples, det, curves=True)
    pr = res["pr50"]
    # strict ranking FP, TP, TP, FP: interpolated precision 2/3 up to recall 1; close: FP then TP, 1/2
    assert pr["hand"]["all"] == [pytest.approx(0.6667, abs=1e-4)] * 101
    assert pr["hand"]["close"] == [0.5] * 101 and pr["hand"]["far"] == [1.0] * 101
    assert pr["human"]["far"] is None and np.mean(pr["hand"]["all"]) == pytest.approx(res["ap50"]["hand"], abs=1e-4)
    _check(plots.detection_figure(res, tmp_path), ["detect_pr"])
    assert _series(tmp_path / "detect_pr.svg") == ["hand-all", "hand-close", "hand-far", "human-all", "human-close"]
    with pytest.raises(ValueError, match="curves=True"):
        plots.detection_figure({k: v for k, v in res.items() if k != "pr50"}, tmp_path)


def test_recognition_confusion_matrix_counts_and_figure(tmp_path):
    from pointcog.memory import MemoryConfig
    from pointcog.recognition_eval import TestSample, evaluate

    d = 12
    rng = np.random.default_rng(0)
    a_c, b_c = np.r_[np.full(d // 2, 4.0), np.full(d // 2, 0.5)], np.r_[np.full(d // 2, 0.5), np.full(d // 2, 4.0)]
    cls = lambda c, n: np.abs(c + rng.normal(0, 0.05, (n, d)))  # noqa: E731
    learn = {"A": cls(a_c, 8), "B": cls(b_c, 8)}
    a, b = cls(a_c, 3), cls(b_c, 1)
    tests = [
        TestSample("A", a[0], True, "same"),
        TestSample("A", a[1], False, "same"),
        TestSample("B", None, False, "same"),
        TestSample("B", b[0], True, "same"),
        TestSample(None, np.full(d, 30.0), True, "unknown"),
        TestSample(None, a[2], True, "unknown"),
        TestSample("B", a[2], True, "new"),
    ]
    r = evaluate(learn, tests, MemoryConfig())
    conf = r["confusion"]
    assert conf["truth"] == ["A", "B", "Unknown"] and conf["answers"] == ["A", "B", "Unknown", "no target"]
    assert conf["counts"] == [[1, 0, 0, 1], [0, 1, 0, 1], [1, 0, 1, 0]]  # the "new" kind is not in Table 4.3
    res = {"memories": {"thesis": {"modes": {"one-leaf": {"dsa": r, "d2": r}}}}}
    paths = plots.recognition_figures(res, tmp_path)
    _check(paths, ["recognition_confusion_thesis_one-leaf_dsa", "recognition_confusion_thesis_one-leaf_d2"])
    svg = (tmp_path / "recognition_confusion_thesis_one-leaf_dsa.svg").read_text()
    assert _series(tmp_path / "recognition_confusion_thesis_one-leaf_dsa.svg") == ["confusion"]
    assert "no target" in svg and "true class" in svg


@pytest.fixture(scope="module")
def tiny(tmp_path_factory) -> Path:
    """The close, mid and far scenes at 160x120, one seed, two views: 6 pointing frames, one band each pair."""
    from sim.scene.sets import SceneSetSpec, generate_scene_set, read_scene_files

    src = tmp_path_factory.mktemp("scenes")
    for name in ("close", "mid", "far"):
        (src / f"{name}.yaml").write_text("sensor: {width: 160, height: 120}\n" + (REPO / "scenes" / f"{name}.yaml").read_text())
    out = tmp_path_factory.mktemp("ds") / "ds"
    generate_scene_set(SceneSetSpec(read_scene_files([src]), seeds=(1,), views=2, shard_scenes=3), out, progress=False)
    return out


def test_eval_commands_write_the_plots_and_print_their_paths(tiny, tmp_path, capsys):
    from sim.cli import main

    d = tmp_path / "plots"
    assert main(["eval", "direction", "--data", str(tiny), "--method", "finger+,pca", "--plots", str(d)]) == 0
    out = capsys.readouterr().out
    assert out.rstrip().endswith(str(d / "direction_cumulative.svg"))  # the paths come last
    bands = len(_series(d / "direction_hist.svg")) // 2
    assert _series(d / "direction_hist.svg") == ["finger+", "pca"] * bands and bands >= 2
    assert main(["eval", "target", "--data", str(tiny), "--ray", "both", "--plots", str(d), "--json"]) == 0
    cap = capsys.readouterr()
    assert '"runs"' in cap.out and str(d / "target_success.png") in cap.err  # --json: stdout stays JSON
    assert _series(d / "target_success.svg") == ["estimated", "truth"]
    pytest.importorskip("pycocotools", reason="pycocotools is in the dev extra")
    assert main(["eval", "detect", "--data", str(tiny), "--plots", str(d)]) == 0
    out = capsys.readouterr().out
    assert "AP at IoU 0.5" in out and out.rstrip().endswith(str(d / "detect_pr.svg"))
    assert [s.split("-")[0] for s in _series(d / "detect_pr.svg")].count("hand") >= 2  # all frames and a band at least
