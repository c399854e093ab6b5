"""Object learning and recognition figures in the layouts of thesis chapter 4 (Tables 4.1-4.4).

Works on descriptor vectors and labels only (no simulator):

* ``learn``: class name -> (N_s, D) views the robot collected while learning it, in the
  order the classes were taught (thesis 4.4.1: learning mode first, one class after another);
* ``tests``: :class:`TestSample` per recognition frame: the true class name (``None`` for a
  never-learned, "unknown" object), the target's descriptor (``None`` when no target was
  selected), whether the selected target was the pointed object, and the kind of test
  (``"same"``: the learned instance in a new scene; ``"new"``: another instance of a learned
  class; ``"unknown"``).

Scoring follows the thesis: a recognition frame is correct when the pointed object was found
*and* classified correctly (the learned class; "unrecognised" for unknown objects).

* :func:`validation_table` (Table 4.2): the learning views recognised by the memory they built;
* :func:`recognition_table` (Table 4.3, or 4.4 with ``found_only=True``): same-instance frames
  of the learned classes plus the unknown objects, with an "Unknown" and an "Overall" row;
* :func:`cross_validation` (Table 4.1): three sets per class -- the learning views and the
  same-instance test frames split in two halves; train on each set in turn, test on the other two;
* :func:`open_ended` (beyond the thesis, Kasaei et al.'s open-ended protocol): a simulated
  teacher introduces the classes one by one, asks about held-out views and corrects mistakes;
* :func:`evaluate` runs all of them for one memory configuration and returns the figures under
  the keys of docs/design.md (``validation_acc``, ``recognition_acc``, ``unknown_rejection``,
  ``cv3_acc``, ``per_class``) plus the extras.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace

import numpy as np

from pointcog import descriptor as descriptor_stage
from pointcog.descriptor import DescriptorConfig
from pointcog.memory import MemoryConfig, ObjectsMemory

UNKNOWN = "Unknown"
UP = np.array([0.0, 0.0, 1.0])


@dataclass(frozen=True)
class TestSample:
    label: str | None  # true class; None = never learned
    vector: np.ndarray | None  # None = no target found
    target_correct: bool = True
    kind: str = "same"  # "same", "new" (another instance of a learned class) or "unknown"


def describe(clouds: list[np.ndarray], config: DescriptorConfig) -> tuple[list[np.ndarray | None], list[float]]:
    """Descriptor of each cloud (None where it fails) and the milliseconds each took (world frame, up = +z)."""
    out, ms = [], []
    for c in clouds:
        d = descriptor_stage.run(c, config, up=UP)
        ms.append(d.ms)
        out.append(d.vector if d.found else None)
    return out, ms


def _row(n: int, correct: int) -> dict:
    return {"n": int(n), "correct": int(correct), "acc": (correct / n) if n else None}


def learn_all(learn: dict[str, np.ndarray], config: MemoryConfig) -> tuple[ObjectsMemory, dict[str, int], list[float]]:
    """A memory with every class of ``learn`` taught in order; (memory, name -> id, ms per learn)."""
    mem = ObjectsMemory(config)
    ids, ms = {}, []
    for name, X in learn.items():
        t = time.perf_counter()
        ids[name] = mem.learn(np.asarray(X), name=name)
        ms.append((time.perf_counter() - t) * 1e3)
    return mem, ids, ms


def _correct(mem: ObjectsMemory, ids: dict[str, int], s: TestSample, rec_ms: list[float] | None = None) -> bool:
    if s.vector is None or not s.target_correct:
        return False
    r = mem.recognize(s.vector)
    if rec_ms is not None:
        rec_ms.append(r.ms)
    if s.label is None or s.label not in ids:
        return not r.found
    return bool(r.found and r.class_id == ids[s.label])


def validation_table(mem: ObjectsMemory, ids: dict[str, int], learn: dict[str, np.ndarray]) -> dict:
    """Table 4.2: per class the number of learning views and how many the memory recognises."""
    rows = {}
    for name, X in learn.items():
        ok = sum(_correct(mem, ids, TestSample(name, x)) for x in np.asarray(X))
        rows[name] = _row(len(X), ok)
    n = sum(r["n"] for r in rows.values())
    rows["Overall"] = _row(n, sum(r["correct"] for r in rows.values()))
    return rows


def recognition_table(
    mem: ObjectsMemory,
    ids: dict[str, int],
    tests: list[TestSample],
    found_only: bool = False,
    kinds: tuple[str, ...] = ("same", "unknown"),
    rec_ms: list[float] | None = None,
) -> dict:
    """Table 4.3 (or 4.4 with ``found_only``): per learned class, "Unknown" and "Overall"."""
    rows: dict[str, list[int]] = {name: [0, 0] for name in ids}
    rows[UNKNOWN] = [0, 0]
    for s in tests:
        if s.kind not in kinds:
            continue
        if found_only and (s.vector is None or not s.target_correct):
            continue
        key = s.label if s.label in ids else UNKNOWN
        rows[key][0] += 1
        rows[key][1] += int(_correct(mem, ids, s, rec_ms))
    out = {k: _row(*v) for k, v in rows.items() if v[0] or k != UNKNOWN}
    out["Overall"] = _row(sum(v[0] for v in rows.values()), sum(v[1] for v in rows.values()))
    return out


def confusion(mem: ObjectsMemory, ids: dict[str, int], tests: list[TestSample], kinds: tuple[str, ...] = ("same", "unknown")) -> dict:
    """Table 4.3's frames as a confusion matrix: rows the true class ("Unknown": never learned), columns the
    memory's answer ("Unknown": not recognised; "no target": the pointed object was not found correctly)."""
    names = {i: n for n, i in ids.items()}
    truth = list(ids) + [UNKNOWN]
    answers = truth + ["no target"]
    counts = np.zeros((len(truth), len(answers)), dtype=int)
    for s in tests:
        if s.kind not in kinds:
            continue
        row = truth.index(s.label if s.label in ids else UNKNOWN)
        if s.vector is None or not s.target_correct:
            col = len(answers) - 1
        else:
            r = mem.recognize(s.vector)
            col = answers.index(names.get(r.class_id, UNKNOWN) if r.found and r.class_id is not None else UNKNOWN)
        counts[row, col] += 1
    return {"truth": truth, "answers": answers, "counts": counts.tolist()}


def _known_acc(table: dict) -> float | None:
    n = sum(r["n"] for k, r in table.items() if k not in (UNKNOWN, "Overall"))
    c = sum(r["correct"] for k, r in table.items() if k not in (UNKNOWN, "Overall"))
    return c / n if n else None


def cross_validation(learn: dict[str, np.ndarray], tests: list[TestSample], config: MemoryConfig) -> dict:
    """Table 4.1: sets = (learning views, first half, second half of the same-instance test frames
    with a target found correctly); train on one set, test on the other two, average over the 3 folds."""
    sets: dict[str, list[np.ndarray]] = {}
    for name, X in learn.items():
        tv = [s.vector for s in tests if s.kind == "same" and s.label == name and s.vector is not None and s.target_correct]
        h = (len(tv) + 1) // 2
        sets[name] = [np.asarray(X), np.asarray(tv[:h]), np.asarray(tv[h:])]
    per: dict[str, list[float]] = {name: [] for name in learn}
    totals = [0, 0]
    for fold in range(3):
        train = {name: s[fold] for name, s in sets.items() if len(s[fold]) >= 2}
        if not train:
            continue
        mem, ids, _ = learn_all(train, config)
        for name, s in sets.items():
            if name not in ids:
                continue
            test = [x for k in range(3) if k != fold for x in s[k]]
            if not test:
                continue
            ok = sum(_correct(mem, ids, TestSample(name, x)) for x in test)
            per[name].append(ok / len(test))
            totals[0] += len(test)
            totals[1] += ok
    rows = {name: {"acc": float(np.mean(v)) if v else None, "folds": len(v)} for name, v in per.items()}
    accs = [r["acc"] for r in rows.values() if r["acc"] is not None]
    rows["Overall"] = {"acc": float(np.mean(accs)) if accs else None, "pooled": totals[1] / totals[0] if totals[0] else None}
    return rows


def open_ended(
    intro: dict[str, np.ndarray],
    pool: dict[str, np.ndarray],
    config: MemoryConfig,
    threshold: float = 0.67,
    max_questions_per_class: int = 60,
    seed: int = 0,
) -> dict:
    """Kasaei-style open-ended evaluation.

    The teacher introduces class after class (learning it from its ``intro`` views), then asks
    about random held-out views (``pool``) of all classes introduced so far; a wrong answer is
    corrected by adding that view to the right class. A new class comes once the protocol
    accuracy over the last 3 x (classes) answers reaches ``threshold`` (after at least that many
    answers); the protocol stops when that does not happen within ``max_questions_per_class``
    answers (the memory cannot take more classes) or when classes run out.
    Returns classes learned, global accuracy (all answers), questions, per-class step log.
    """
    rng = np.random.default_rng(seed)
    mem = ObjectsMemory(config)
    ids: dict[str, int] = {}
    answers: list[int] = []
    log = []
    stopped = "classes ran out"
    queues: dict[str, list[int]] = {}

    def draw(name: str) -> np.ndarray:
        if not queues.get(name):
            queues[name] = list(rng.permutation(len(pool[name])))
        return pool[name][queues[name].pop()]

    for name in intro:
        ids[name] = mem.learn(np.asarray(intro[name]), name=name)
        learned = list(ids)
        window = 3 * len(learned)
        local: list[int] = []
        passed = False
        candidates = [n for n in learned if len(pool.get(n, ())) > 0]
        if not candidates:
            passed = True
        while not passed and len(local) < max_questions_per_class:
            true = candidates[int(rng.integers(len(candidates)))]
            x = draw(true)
            r = mem.recognize(x)
            ok = int(r.found and r.class_id == ids[true])
            local.append(ok)
            answers.append(ok)
            if not ok:
                mem.add_views(ids[true], x[None])
            if len(local) >= window and np.mean(local[-window:]) >= threshold:
                passed = True
        log.append(
            {"class": name, "questions": len(local), "protocol_acc": float(np.mean(local[-window:])) if local else None, "passed": passed}
        )
        if not passed:
            stopped = f"accuracy stayed below {threshold} after {max_questions_per_class} questions"
            break
    n_learned = sum(1 for e in log if e["passed"])
    return {
        "classes_learned": n_learned,
        "classes_introduced": len(log),
        "global_acc": float(np.mean(answers)) if answers else None,
        "questions": len(answers),
        "threshold": threshold,
        "stopped": stopped,
        "log": log,
    }


def evaluate(
    learn: dict[str, np.ndarray], tests: list[TestSample], config: MemoryConfig, open_ended_threshold: float = 0.67, seed: int = 0
) -> dict:
    """Every table for one memory configuration; keys as in docs/design.md plus extras."""
    mem, ids, learn_ms = learn_all(learn, config)
    rec_ms: list[float] = []
    val = validation_table(mem, ids, learn)
    rec = recognition_table(mem, ids, tests, rec_ms=rec_ms)
    rec_found = recognition_table(mem, ids, tests, found_only=True)
    cross = recognition_table(mem, ids, tests, kinds=("new",))
    cross_found = recognition_table(mem, ids, tests, kinds=("new",), found_only=True)
    cv = cross_validation(learn, tests, config)
    # open-ended: introduce with the learning views, ask about every other frame of that class
    pool = {
        name: np.asarray(
            [s.vector for s in tests if s.label == name and s.vector is not None and s.target_correct]
            or np.zeros((0, np.asarray(X).shape[1]))
        )
        for name, X in learn.items()
    }
    oe = open_ended(learn, pool, config, threshold=open_ended_threshold, seed=seed)
    per_class = {}
    for name in learn:
        per_class[name] = {
            "validation": val[name],
            "recognition": rec[name],
            "recognition_found": rec_found[name],
            "cross_instance": cross.get(name),
            "cv3_acc": cv[name]["acc"],
        }
    unk = rec.get(UNKNOWN, {"acc": None})
    unk_found = rec_found.get(UNKNOWN, {"acc": None})
    return {
        "validation_acc": val["Overall"]["acc"],
        "recognition_acc": _known_acc(rec),
        "recognition_found_acc": _known_acc(rec_found),
        "unknown_rejection": unk["acc"],
        "unknown_rejection_found": unk_found["acc"],
        "overall_acc": rec["Overall"]["acc"],
        "overall_found_acc": rec_found["Overall"]["acc"],
        "cross_instance_acc": _known_acc(cross),
        "cross_instance_found_acc": _known_acc(cross_found),
        "cv3_acc": cv["Overall"]["acc"],
        "open_ended": oe,
        "per_class": per_class,
        "tables": {"4.1": cv, "4.2": val, "4.3": rec, "4.4": rec_found, "cross_instance": cross},
        "confusion": confusion(mem, ids, tests),
        "learn_ms_max": float(max(learn_ms)) if learn_ms else None,
        "recognize_ms_median": float(np.median(rec_ms)) if rec_ms else None,
        "leaves": len(mem.tree["leaves"]),
        "tree_svg": mem.tree_svg(),
    }


def format_tables(res: dict, title: str = "") -> str:
    """The result of :func:`evaluate` as text tables in the thesis layout."""
    lines = [title] if title else []

    def acc(r):
        return "-" if r is None or r.get("acc") is None else f"{100 * r['acc']:.1f}"

    for key, name in (
        ("4.2", "Table 4.2 learning validation"),
        ("4.3", "Table 4.3 recognition in new scenes"),
        ("4.4", "Table 4.4 recognition, pointed object found correctly"),
        ("cross_instance", "extra: new instances of learned classes"),
    ):
        t = res["tables"][key]
        lines.append(f"  {name}")
        lines.append(f"    {'class':14s} {'# scenes':>8s} {'# correct':>9s} {'acc %':>6s}")
        for cls, r in t.items():
            lines.append(f"    {cls:14s} {r['n']:8d} {r['correct']:9d} {acc(r):>6s}")
    lines.append("  Table 4.1 3-fold cross-validation")
    for cls, r in res["tables"]["4.1"].items():
        lines.append(f"    {cls:14s} {acc(r):>6s}")
    oe = res["open_ended"]
    lines.append(
        f"  open-ended: {oe['classes_learned']} classes learned of {oe['classes_introduced']} introduced, "
        f"global accuracy {100 * (oe['global_acc'] or 0):.1f}% over {oe['questions']} questions ({oe['stopped']})"
    )
    return "\n".join(lines)


def with_mode(config: MemoryConfig, mode: str) -> MemoryConfig:
    return replace(config, mode=mode)
