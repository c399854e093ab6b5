"""Objects' memory: learning, recognition, unknown rejection, files."""

from __future__ import annotations

import json

import numpy as np
import pytest

from pointcog.memory import MemoryConfig, MemoryFileError, ObjectsMemory

D = 16


def _classes(seed=0, n=20):
    """Three well-separated synthetic classes of non-negative descriptors."""
    rng = np.random.default_rng(seed)
    centres = np.array(
        [np.full(D, 1.0), np.r_[np.full(D // 2, 4.0), np.full(D // 2, 0.5)], np.r_[np.full(D // 2, 0.5), np.full(D // 2, 4.0)]]
    )
    return [np.abs(c + rng.normal(0, 0.1, (n, D))) for c in centres]


@pytest.fixture(scope="module")
def learned():
    train, test = _classes(0), _classes(1, n=10)
    mem = ObjectsMemory()
    ids = [mem.learn(X, name=f"c{i}") for i, X in enumerate(train)]
    return mem, ids, test


def test_recognises_held_out_samples_and_rejects_an_outlier(learned):
    mem, ids, test = learned
    assert mem.n_classes == 3 and [c.name for c in mem.classes] == ["c0", "c1", "c2"]
    for cid, X in zip(ids, test):
        hits = [mem.recognize(x) for x in X]
        assert np.mean([r.found and r.class_id == cid for r in hits]) >= 0.9
        assert all(r.path[0] == mem.tree["root"] for r in hits)
    outlier = mem.recognize(np.full(D, 9.0))
    assert not outlier.found and outlier.class_id is None and "unrecognised" in outlier.reason
    bad = mem.recognize(np.full(D - 1, 1.0))
    assert not bad.found


def test_single_class_rejects_unknowns_and_thesis_rule_cannot():
    train, test = _classes(0), _classes(1, n=10)
    mem = ObjectsMemory()
    cid = mem.learn(train[0])
    assert np.mean([mem.recognize(x).class_id == cid for x in test[0]]) >= 0.9
    assert not any(mem.recognize(x).found for x in test[1])
    thesis = ObjectsMemory(MemoryConfig(novelty="none"))
    thesis.learn(train[0])
    assert all(thesis.recognize(x).found for x in test[1])  # nothing to choose between: no rejection
    assert not ObjectsMemory().recognize(np.ones(D)).found  # empty memory


def test_sub_class_mode_makes_three_leaves():
    """(How long learning takes is `pointcog bench`'s business, not a test's.)"""
    train, test = _classes(0), _classes(1, n=10)
    mem = ObjectsMemory(MemoryConfig(mode="sub-class"))
    ids = [mem.learn(X) for X in train]
    leaves = mem.tree["leaves"]
    assert len(leaves) == 9
    for cid in ids:
        mine = [lf for lf in leaves if lf["class_id"] == cid]
        assert len(mine) == 3 and sorted(v for lf in mine for v in lf["views"]) == list(range(20))
    for cid, X in zip(ids, test):
        assert np.mean([mem.recognize(x).class_id == cid for x in X]) >= 0.8
    svg = mem.tree_svg()
    assert svg.startswith("<svg") and svg.count("<rect") == 9
    assert mem.to_dot().count("->") == 2 * (9 - 1)


def test_only_changed_nodes_are_retrained():
    train = _classes(0)
    mem = ObjectsMemory()
    mem.learn(train[0])
    mem.learn(train[1])
    assert mem.retrained == 1
    mem.learn(train[2])
    assert mem.retrained <= 2


def test_save_load_same_predictions(learned, tmp_path):
    mem, ids, test = learned
    mem.save(tmp_path / "mem")
    assert (tmp_path / "mem.json").exists() and (tmp_path / "mem.npz").exists()
    back = ObjectsMemory.load(tmp_path / "mem.json")
    assert back.tree == mem.tree and [c.name for c in back.classes] == ["c0", "c1", "c2"]
    for X in test + [np.full((1, D), 9.0)]:
        for x in X:
            a, b = mem.recognize(x), back.recognize(x)
            assert (a.found, a.class_id, a.path) == (b.found, b.class_id, b.path)
            assert a.confidence == pytest.approx(b.confidence)
    assert back.learn(test[0]) == 3  # ids continue


def _edit(tmp_path, mem, fn):
    mem.save(tmp_path / "m")
    doc = json.loads((tmp_path / "m.json").read_text())
    fn(doc)
    (tmp_path / "m.json").write_text(json.dumps(doc))


@pytest.mark.parametrize(
    "edit, words",
    [
        (lambda d: d["tree"]["leaves"][1].update(class_id=7), "missing class 7"),
        (lambda d: d.update(version=99), "version"),
        (lambda d: d.update(descriptor_length=D + 1), "descriptor length"),
        (lambda d: d["tree"]["nodes"][0].update(children=[0, 0]), "tree"),
        (lambda d: d["tree"].pop("root"), "malformed"),
    ],
)
def test_hand_edited_file_raises_memory_file_error(learned, tmp_path, edit, words):
    mem = learned[0]
    _edit(tmp_path, mem, edit)
    with pytest.raises(MemoryFileError) as e:
        ObjectsMemory.load(tmp_path / "m")
    assert "m.json" in str(e.value) or "m.npz" in str(e.value)
    assert words in str(e.value)


def test_corrupt_and_truncated_files(learned, tmp_path):
    mem = learned[0]
    mem.save(tmp_path / "m")
    (tmp_path / "m.json").write_text((tmp_path / "m.json").read_text()[:40])
    with pytest.raises(MemoryFileError, match="m.json"):
        ObjectsMemory.load(tmp_path / "m")
    mem.save(tmp_path / "m")
    raw = (tmp_path / "m.npz").read_bytes()
    (tmp_path / "m.npz").write_bytes(raw[: len(raw) // 2])
    with pytest.raises(MemoryFileError, match="m.npz"):
        ObjectsMemory.load(tmp_path / "m")
    with pytest.raises(MemoryFileError, match="nothing.json"):
        ObjectsMemory.load(tmp_path / "nothing")


def test_ours_nearest_class_decision_recognises_rejects_and_survives_a_file(tmp_path):
    train, test = _classes(0), _classes(1, n=10)
    mem = ObjectsMemory(MemoryConfig.ours())
    assert mem.config.decision == "knn"
    ids = [mem.learn(X, name=f"c{i}") for i, X in enumerate(train)]
    for cid, X in zip(ids, test):
        assert np.mean([(r := mem.recognize(x)).found and r.class_id == cid for x in X]) >= 0.9
    out = mem.recognize(np.full(D, 9.0))
    assert not out.found and "novel" in out.reason
    mem.save(tmp_path / "m")
    back = ObjectsMemory.load(tmp_path / "m")
    assert back.config == mem.config
    assert [back.recognize(x).class_id for x in test[1]] == [mem.recognize(x).class_id for x in test[1]]
    with pytest.raises(ValueError):
        MemoryConfig(decision="knn", novelty="none")


def test_two_view_classes_train_without_platt():
    mem = ObjectsMemory()
    a, b = _classes(0, n=2)[:2]
    ia, ib = mem.learn(a, name="a"), mem.learn(b, name="b")
    assert mem.recognize(a[0]).class_id == ia and mem.recognize(b[1]).class_id == ib
