"""Chapter-4 tables on tiny synthetic descriptor sets: every figure is exact."""

from __future__ import annotations

import numpy as np
import pytest

from pointcog.memory import MemoryConfig, ObjectsMemory
from pointcog.recognition_eval import (
    UNKNOWN,
    cross_validation,
    evaluate,
    format_tables,
    learn_all,
    open_ended,
    recognition_table,
    validation_table,
)
from pointcog.recognition_eval import TestSample as Sample

D = 12


def _cls(centre, n, seed):
    rng = np.random.default_rng(seed)
    return np.abs(np.asarray(centre, float) + rng.normal(0, 0.05, (n, D)))


A_C = np.r_[np.full(D // 2, 4.0), np.full(D // 2, 0.5)]
B_C = np.r_[np.full(D // 2, 0.5), np.full(D // 2, 4.0)]
FAR = np.full(D, 30.0)


@pytest.fixture(scope="module")
def data():
    learn = {"A": _cls(A_C, 8, 0), "B": _cls(B_C, 8, 1)}
    a, b = _cls(A_C, 4, 2), _cls(B_C, 4, 3)
    tests = [
        Sample("A", a[0], True, "same"),  # right
        Sample("A", a[1], False, "same"),  # wrong object selected: counts as a failure, left out of 4.4
        Sample("B", None, False, "same"),  # no target at all
        Sample("B", b[0], True, "same"),  # right
        Sample(None, FAR, True, "unknown"),  # rejected: right
        Sample(None, a[2], True, "unknown"),  # looks like A: recognised, wrong
        Sample("A", a[3], True, "new"),  # another instance, right
        Sample("B", a[2], True, "new"),  # another instance that looks like A: wrong
    ]
    return learn, tests


def test_validation_and_recognition_tables_are_exact(data):
    learn, tests = data
    mem, ids, _ = learn_all(learn, MemoryConfig())
    val = validation_table(mem, ids, learn)
    assert val["A"] == {"n": 8, "correct": 8, "acc": 1.0} and val["Overall"] == {"n": 16, "correct": 16, "acc": 1.0}
    t3 = recognition_table(mem, ids, tests)
    assert t3["A"] == {"n": 2, "correct": 1, "acc": 0.5}
    assert t3["B"] == {"n": 2, "correct": 1, "acc": 0.5}
    assert t3[UNKNOWN] == {"n": 2, "correct": 1, "acc": 0.5}
    assert t3["Overall"] == {"n": 6, "correct": 3, "acc": 0.5}
    t4 = recognition_table(mem, ids, tests, found_only=True)
    assert t4["A"] == {"n": 1, "correct": 1, "acc": 1.0} and t4["B"] == {"n": 1, "correct": 1, "acc": 1.0}
    assert t4["Overall"] == {"n": 4, "correct": 3, "acc": 0.75}
    cross = recognition_table(mem, ids, tests, kinds=("new",))
    assert cross["A"]["acc"] == 1.0 and cross["B"]["acc"] == 0.0 and UNKNOWN not in cross


def test_evaluate_keys_and_figures(data):
    learn, tests = data
    for mode in ("one-leaf", "sub-class"):
        r = evaluate(learn, tests, MemoryConfig(mode=mode))
        assert r["validation_acc"] == 1.0
        assert r["recognition_acc"] == 0.5 and r["recognition_found_acc"] == 1.0
        assert r["unknown_rejection"] == 0.5 and r["overall_acc"] == 0.5 and r["overall_found_acc"] == 0.75
        assert r["cross_instance_acc"] == 0.5
        assert set(r["per_class"]) == {"A", "B"} and r["per_class"]["A"]["recognition"]["correct"] == 1
        assert "Table 4.3" in format_tables(r)
        assert r["tree_svg"].startswith("<svg")


def test_cross_validation_three_folds_exact():
    learn = {"A": _cls(A_C, 6, 10), "B": _cls(B_C, 6, 11)}
    tests = [Sample("A", x) for x in _cls(A_C, 4, 12)] + [Sample("B", x) for x in _cls(B_C, 4, 13)]
    tests.append(Sample("A", None, False))  # never in a fold
    cv = cross_validation(learn, tests, MemoryConfig(novelty="none"))  # the table mechanics, not the novelty rule
    assert cv["A"] == {"acc": 1.0, "folds": 3} and cv["B"] == {"acc": 1.0, "folds": 3}
    # fold sizes: train 6 -> test 4, train 2 -> test 8 (twice): 4 + 8 + 8 answers per class
    assert cv["Overall"] == {"acc": 1.0, "pooled": 1.0}


def test_open_ended_learns_all_separable_classes_with_the_minimum_questions():
    C_C = np.r_[np.full(D // 3, 4.0), np.full(D - D // 3, 0.3)]
    intro = {"A": _cls(A_C, 6, 20), "B": _cls(B_C, 6, 21), "C": _cls(C_C, 6, 22)}
    pool = {"A": _cls(A_C, 10, 23), "B": _cls(B_C, 10, 24), "C": _cls(C_C, 10, 25)}
    r = open_ended(intro, pool, MemoryConfig(), threshold=0.67)
    assert r["classes_learned"] == 3 and r["stopped"] == "classes ran out"
    assert r["questions"] == 3 + 6 + 9 and r["global_acc"] == 1.0


def test_open_ended_stops_when_two_classes_cannot_be_told_apart():
    X = _cls(A_C, 6, 30)
    intro = {"A": X, "B": X.copy(), "C": _cls(B_C, 6, 31)}
    pool = {"A": X.copy(), "B": X.copy(), "C": _cls(B_C, 6, 32)}
    r = open_ended(intro, pool, MemoryConfig(), threshold=0.67, max_questions_per_class=20)
    assert r["classes_learned"] == 1 and r["classes_introduced"] == 2
    assert r["questions"] == 3 + 20 and "below" in r["stopped"]
    assert r["global_acc"] == pytest.approx(3 / 23)


def test_add_views_retrains_the_changed_nodes():
    mem = ObjectsMemory()
    a = mem.learn(_cls(A_C, 6, 40), name="A")
    mem.learn(_cls(B_C, 6, 41), name="B")
    x = np.abs(A_C * 0.5 + B_C * 0.5)
    mem.add_views(a, np.repeat(x[None], 4, axis=0) + np.random.default_rng(0).normal(0, 0.02, (4, D)))
    assert mem.classes[0].n_views == 10 and mem.retrained == 1
    r = mem.recognize(x)
    assert r.found and r.class_id == a
