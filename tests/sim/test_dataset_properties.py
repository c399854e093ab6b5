"""Property tests of the dataset reader (issue 21): random mutations of one file of a valid dataset
(dataset.json, a truth file, an RGB, depth or mask PNG) make reading it give the frames or a DatasetError
naming the file, never another exception, within a time and memory bound; and ``verify`` never passes a
dataset whose bytes changed."""

from __future__ import annotations

import json
import shutil
import tempfile
import tracemalloc
from collections.abc import Iterator
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pointcog.data import Dataset, DatasetError
from tests.mutations import mutated_bytes, mutated_json

PEAK_BYTES = 64 << 20  # reading the two 640x480 frames peaks near 8 MB
FILES = ("dataset.json", "truth/000000.json", "rgb/000000.png", "depth/000001.png", "mask/000000.png")


@pytest.fixture(scope="module")
def dataset() -> Iterator[tuple[Path, dict[str, bytes]]]:
    """A valid two-frame dataset (one mannequin scene, two views) and the bytes of the files mutated."""
    from sim.data.dataset import DatasetSpec, generate

    root = Path(tempfile.mkdtemp(prefix="dataset-props-")) / "d"
    generate(DatasetSpec(seed=4, scenes=1, views=2, sampler="mannequin"), root, progress=False)
    yield root, {rel: (root / rel).read_bytes() for rel in FILES}
    shutil.rmtree(root.parent, ignore_errors=True)


def _read_bounded(root: Path) -> tuple[int | DatasetError, int]:
    """The number of frames read, or the DatasetError, and tracemalloc's peak while reading."""
    tracemalloc.start()
    try:
        try:
            out: int | DatasetError = len(list(Dataset(root)))
        except DatasetError as exc:
            out = exc
        return out, tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


@st.composite
def mutation(draw, originals: dict[str, bytes]) -> tuple[str, bytes]:
    rel = draw(st.sampled_from(FILES))
    if rel.endswith(".json"):
        return rel, draw(mutated_json(json.loads(originals[rel]))).encode("utf-8", "surrogatepass")
    return rel, draw(mutated_bytes(originals[rel]))


@settings(max_examples=50, deadline=5000, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data())
def test_a_mutated_dataset_file_gives_the_frames_or_a_dataset_error_and_fails_verify(dataset, data):
    from sim.data.dataset import verify

    root, originals = dataset
    rel, new = data.draw(mutation(originals))
    try:
        (root / rel).write_bytes(new)
        out, peak = _read_bounded(root)
        report = verify(root)
    finally:
        (root / rel).write_bytes(originals[rel])
    assert peak < PEAK_BYTES, peak
    if isinstance(out, DatasetError):
        assert rel in str(out) or "dataset.json" in str(out), str(out)[:300]
        assert len(str(out)) < 800, str(out)[:800]
    else:
        assert out == 2
    if new != originals[rel]:
        assert not report.ok, rel


def test_a_truth_file_with_a_malformed_pose_or_stamp_is_a_dataset_error(dataset):
    """Found by the property test: the odometry pose and the stamp were converted outside the truth's checks."""
    root, originals = dataset
    truth = json.loads(originals["truth/000000.json"])
    for edit, match in (
        (("T_world_camera_odometry", [[1, 2], [3]]), "finite 4x4 matrix"),
        (("T_world_camera_odometry", [[0.0] * 3] * 3), "finite 4x4 matrix"),
        (("stamp", {"a": 1}), "float"),
    ):
        try:
            (root / "truth/000000.json").write_text(json.dumps({**truth, edit[0]: edit[1]}))
            with pytest.raises(DatasetError, match=rf"truth/000000.json: malformed ground truth: .*{match}"):
                list(Dataset(root))
        finally:
            (root / "truth/000000.json").write_bytes(originals["truth/000000.json"])
    assert len(list(Dataset(root))) == 2
