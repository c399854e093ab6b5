"""Property tests of the memory loader (issue 21): random mutations of a valid ``memory.json`` give either a
memory that works (it recognises, saves and loads again) or a :class:`MemoryFileError` naming the file,
within a time bound (Hypothesis's deadline) and a memory bound (tracemalloc's peak)."""

from __future__ import annotations

import json
import math
import shutil
import tempfile
import tracemalloc
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pointcog.memory import MemoryConfig, MemoryFileError, ObjectsMemory
from tests.mutations import mutated_json

PEAK_BYTES = 64 << 20  # the valid memory's load peaks under 1 MB


@pytest.fixture(scope="module")
def saved() -> Iterator[tuple[Path, dict[str, Any]]]:
    """A folder holding a valid memory (three classes, one in sub-classes) and its description."""
    folder = Path(tempfile.mkdtemp(prefix="memory-props-"))
    rng = np.random.default_rng(3)
    m = ObjectsMemory(MemoryConfig(mode="sub-class"))
    for k, name in enumerate(("ball", "cup", None)):
        m.learn(rng.random((9, 6)) + 1.5 * k, name)
    m.save(folder / "memory")
    yield folder, json.loads((folder / "memory.json").read_text())
    shutil.rmtree(folder, ignore_errors=True)


def _load_bounded(path: Path) -> tuple[ObjectsMemory | MemoryFileError, int]:
    tracemalloc.start()
    try:
        try:
            out: ObjectsMemory | MemoryFileError = ObjectsMemory.load(path)
        except MemoryFileError as exc:
            out = exc
        return out, tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


def _works(m: ObjectsMemory, folder: Path) -> None:
    """A loaded memory recognises each of its stored views without raising, and saves and loads the same."""
    for X in m._views.values():
        r = m.recognize(X[0])
        assert r.found in (True, False) and math.isfinite(r.confidence)
    m.save(folder / "again")
    again = ObjectsMemory.load(folder / "again.json")
    assert [c.name for c in again.classes] == [c.name for c in m.classes]


def test_the_unmutated_memory_loads_and_works(saved):
    folder, _ = saved
    m, peak = _load_bounded(folder / "memory.json")
    assert isinstance(m, ObjectsMemory) and [c.name for c in m.classes] == ["ball", "cup", None]
    assert peak < PEAK_BYTES
    _works(m, folder)


@settings(max_examples=50, deadline=3000, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data())
def test_mutated_memory_json_gives_a_working_memory_or_a_memory_file_error(saved, data):
    folder, base = saved
    text = data.draw(mutated_json(base))
    target = folder / "memory.json"
    try:
        target.write_text(text, encoding="utf-8", errors="surrogatepass")
        out, peak = _load_bounded(target)
    finally:
        target.write_text(json.dumps(base, indent=1))
    assert peak < PEAK_BYTES, peak
    if isinstance(out, MemoryFileError):
        assert str(target) in str(out) or str(folder / "memory.npz") in str(out), out
        assert len(str(out)) < 600, str(out)[:600]
    else:
        scratch = Path(tempfile.mkdtemp(dir=folder))
        _works(out, scratch)
