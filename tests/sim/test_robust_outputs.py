"""Faulty outputs and Ctrl-C of issue 21: an ``--out`` that is a file, read-only or on a full disk, and SIGINT
outside ``pointcog run``.

Each command answers with one line naming the path and exit 2 (130 for Ctrl-C), never a traceback, and
leaves nothing half-written that a later run would take for complete."""

from __future__ import annotations

import errno
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from pointcog.files import atomic_write, atomic_write_all, output_folder

ROOT = Path(__file__).resolve().parents[2]
GOOD_SCENE = ROOT / "tests" / "fixtures" / "scenes" / "good.yaml"


def _fail_on(monkeypatch, name: str, err: int = errno.ENOSPC) -> None:
    """Make writing a file whose temporary name contains ``name`` fail with ``err`` (a full disk by default)."""
    import builtins

    real_open = builtins.open

    def fake_open(file, mode="r", *args, **kwargs):
        if "w" in mode and name in os.fspath(file):
            raise OSError(err, os.strerror(err))
        return real_open(file, mode, *args, **kwargs)

    monkeypatch.setattr(builtins, "open", fake_open)


def _temporaries(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.rglob(".*tmp*"))


# --------------------------------------------------------------------------- the helpers
def test_output_folder_refuses_a_file_and_names_it(tmp_path):
    (tmp_path / "f").write_text("x")
    with pytest.raises(NotADirectoryError, match="--out is a file, not a folder") as info:
        output_folder(tmp_path / "f")
    assert info.value.filename == str(tmp_path / "f")
    assert output_folder(tmp_path / "a" / "b").is_dir() and list((tmp_path / "a" / "b").iterdir()) == []


def test_output_folder_writes_a_probe_because_permission_bits_do_not_tell(tmp_path, monkeypatch):
    """As root a read-only folder passes os.access; only a write tells (here: the probe's write fails)."""

    def no_write(fd, data):
        raise OSError(errno.EROFS, os.strerror(errno.EROFS))

    monkeypatch.setattr(os, "write", no_write)
    with pytest.raises(OSError, match="--failures cannot be written: Read-only file system") as info:
        output_folder(tmp_path, "--failures")
    assert info.value.filename == str(tmp_path) and list(tmp_path.iterdir()) == []


def test_a_full_disk_leaves_the_earlier_files_whole_and_no_temporaries(tmp_path, monkeypatch):
    old = {tmp_path / "a.png": b"old a", tmp_path / "b.json": b"old b"}
    atomic_write_all(old)
    _fail_on(monkeypatch, "b.json")
    with pytest.raises(OSError, match="cannot be written: No space left on device") as info:
        atomic_write_all({tmp_path / "a.png": b"new a", tmp_path / "b.json": b"new b"})
    assert info.value.filename == str(tmp_path / "b.json") and info.value.errno == errno.ENOSPC
    assert {p: p.read_bytes() for p in old} == old  # not a new a.png beside the old b.json
    assert _temporaries(tmp_path) == []
    with pytest.raises(OSError, match="cannot be written"):
        atomic_write(tmp_path / "b.json", b"new b")
    assert (tmp_path / "b.json").read_bytes() == b"old b" and _temporaries(tmp_path) == []


def test_a_frame_is_written_whole_or_not_at_all(demo_frame, tmp_path, monkeypatch):
    from sim.sensor.frame_io import write_frame

    _, frame = demo_frame
    paths = write_frame(tmp_path, frame)
    before = {name: p.read_bytes() for name, p in paths.items()}
    (tmp_path / "truth.json").write_text('{"earlier": true}')
    _fail_on(monkeypatch, "overlay.png")
    with pytest.raises(OSError, match="overlay.png: cannot be written|cannot be written"):
        write_frame(tmp_path, frame)
    assert json.loads((tmp_path / "truth.json").read_text()) == {"earlier": True}  # nothing renamed in
    assert (tmp_path / "rgb.png").read_bytes() == before["rgb"] and _temporaries(tmp_path) == []


def test_a_memory_is_saved_whole_or_not_at_all(tmp_path, monkeypatch):
    from pointcog.memory import MemoryConfig, ObjectsMemory

    m = ObjectsMemory(MemoryConfig.ours())
    m.learn(np.random.default_rng(1).random((4, 108)), "ball")
    m.save(tmp_path / "memory")
    m.learn(np.random.default_rng(2).random((4, 108)) + 3.0, "cup")
    _fail_on(monkeypatch, "memory.json")
    with pytest.raises(OSError, match="memory.json: cannot be written|cannot be written") as info:
        m.save(tmp_path / "memory")
    assert info.value.filename == str(tmp_path / "memory.json")
    monkeypatch.undo()
    assert [c.name for c in ObjectsMemory.load(tmp_path / "memory.json").classes] == ["ball"]  # the earlier pair
    assert _temporaries(tmp_path) == []


# --------------------------------------------------------------------------- the commands
def _one_line(capsys, prefix: str) -> str:
    err = capsys.readouterr().err
    assert "Traceback" not in err, err
    lines = [line for line in err.splitlines() if line.startswith(prefix)]
    assert len(lines) == 1, err
    return lines[0]


COMMANDS = {
    "render": ["render", str(ROOT / "scenes" / "far.yaml"), "--out", "OUT"],
    "dataset": ["dataset", "--scenes", "1", "--views", "1", "--sampler", "mannequin", "--quiet", "--out", "OUT"],
    "run": ["run", str(GOOD_SCENE), "--out", "OUT"],
    "eval direction --failures": ["eval", "direction", "--data", "NOWHERE", "--failures", "OUT"],
    "eval target --plots": ["eval", "target", "--data", "NOWHERE", "--plots", "OUT"],
    "eval recognition --out": ["eval", "recognition", "--suite", "1", "--out", "OUT"],
    "perceive": ["perceive", "--bag", "NOWHERE", "--out", "OUT"],
    "train": ["train", "gesture", "--data", "NOWHERE", "--out", "OUT"],
    "export-body": ["export-body", "--out", "OUT"],
}


@pytest.mark.parametrize("what", sorted(COMMANDS))
def test_an_out_that_is_a_file_is_one_line_and_exit_2(what, tmp_path, capsys):
    """Checked before any work: no rendering, no episode, no data read."""
    from sim.cli import main

    target = tmp_path / "a_file"
    target.write_text("mine")
    assert main([str(target) if a == "OUT" else a for a in COMMANDS[what]]) == 2
    line = _one_line(capsys, f"pointcog {what.split()[0]}:")
    assert str(target) in line and "is a file, not a folder" in line
    assert target.read_text() == "mine"


@pytest.fixture
def tmpfs(tmp_path):
    """mount(options) -> a fresh tmpfs folder (read-only or tiny); skips where mounting is not allowed."""
    mounted: list[Path] = []

    def mount(options: str) -> Path:
        folder = tmp_path / f"mnt{len(mounted)}"
        folder.mkdir()
        try:
            done = subprocess.run(
                ["mount", "-t", "tmpfs", "-o", options, "tmpfs", str(folder)], check=False, capture_output=True, text=True
            )
        except FileNotFoundError:
            pytest.skip("no mount command here")
        if done.returncode != 0:
            pytest.skip(f"cannot mount a tmpfs here (needs root): {done.stderr.strip()}")
        mounted.append(folder)
        return folder

    yield mount
    for folder in mounted:
        subprocess.run(["umount", str(folder)], check=False)


@pytest.mark.parametrize("what", sorted(COMMANDS))
def test_an_out_on_a_read_only_file_system_is_one_line_and_exit_2(what, tmpfs, capsys):
    from sim.cli import main

    out = tmpfs("ro,size=64k") / "out"
    assert main([str(out) if a == "OUT" else a for a in COMMANDS[what]]) == 2
    line = _one_line(capsys, f"pointcog {what.split()[0]}:")
    assert str(out) in line and "Read-only file system" in line


def test_render_on_a_full_disk_is_one_line_and_leaves_no_half_frame(tmpfs, capsys):
    from sim.cli import main

    out = tmpfs("size=64k") / "frame"  # the probe fits; the frame's 300 kB do not
    assert main(["render", str(ROOT / "scenes" / "far.yaml"), "--out", str(out)]) == 2
    line = _one_line(capsys, "pointcog render:")
    assert str(out) in line and "No space left on device" in line
    assert sorted(p.name for p in out.iterdir()) == []


def test_a_run_on_a_full_disk_is_one_line_and_its_episode_is_not_half_written(tmp_path, monkeypatch, capsys):
    import sim.loop.episode
    from sim.cli import main
    from tests.sim.test_robust_inputs import _FakeSession

    monkeypatch.setattr(sim.loop.episode, "Session", _FakeSession)
    monkeypatch.setattr(_FakeSession, "interrupt_at", None)
    _fail_on(monkeypatch, "002.json")
    assert main(["run", str(GOOD_SCENE), "--episodes", "3", "--out", str(tmp_path)]) == 2
    line = _one_line(capsys, "pointcog run:")
    assert str(tmp_path / "episodes" / "002.json") in line and "No space left on device" in line
    assert sorted(p.name for p in (tmp_path / "episodes").iterdir()) == ["001.json"]
    assert not (tmp_path / "summary.json").exists()  # no summary that counts a run as done


@pytest.mark.parametrize(
    "argv, patch",
    [
        (["check-scene", str(GOOD_SCENE)], "sim.scene.spec.load_scene"),
        (["render", str(GOOD_SCENE), "--out", "OUT"], "sim.scene.spec.load_scene"),
        (["eval", "direction", "--data", "OUT"], "pointcog.data.Dataset"),
        (["bench", "--only", "render"], "sim.bench.run_bench"),
    ],
)
def test_ctrl_c_outside_run_is_one_line_and_exit_130(argv, patch, tmp_path, monkeypatch, capsys):
    import importlib

    from sim.cli import main

    module, name = patch.rsplit(".", 1)

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(importlib.import_module(module), name, interrupted)
    assert main([str(tmp_path) if a == "OUT" else a for a in argv]) == 130
    assert _one_line(capsys, f"pointcog {argv[0]}:") == f"pointcog {argv[0]}: interrupted"


@pytest.mark.timeout(120)
def test_ctrl_c_during_dataset_keeps_the_finished_shards_for_resume(tmp_path):
    """SIGINT to the process group, as Ctrl-C sends it, once the first shard is written (two forked workers):
    exit 130 with one line, no worker left, and --resume renders only the rest."""
    out = tmp_path / "d"
    # a child of a background job (CI) inherits SIGINT ignored and Python leaves it so; a terminal's is not
    start = "import signal, sys; signal.signal(signal.SIGINT, signal.default_int_handler); from sim.cli import main; sys.exit(main())"
    cmd = [
        sys.executable,
        "-c",
        start,
        "dataset",
        "--scenes",
        "8",
        "--shard-scenes",
        "2",
        "--views",
        "1",
        "--workers",
        "2",
        "--seed",
        "3",
        "--sampler",
        "mannequin",
        "--quiet",
        "--out",
        str(out),
    ]
    driver = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        deadline = time.time() + 90
        while time.time() < deadline and driver.poll() is None and not (out / "shards" / "0000.sha256").exists():
            time.sleep(0.05)
        assert driver.poll() is None, "the run ended before the first shard"
        os.killpg(driver.pid, signal.SIGINT)
        _, err = driver.communicate(timeout=60)
    finally:
        if driver.poll() is None:
            os.killpg(driver.pid, signal.SIGKILL)
    assert driver.returncode == 130 and "Traceback" not in err, err
    lines = [line for line in err.splitlines() if line.startswith("pointcog dataset:")]
    assert len(lines) == 1 and "--resume" in lines[0] and str(out) in lines[0], err
    kept = sorted(p.name for p in (out / "shards").glob("*.sha256"))
    assert 1 <= len(kept) < 4 and not (out / "manifest.sha256").exists()
    from sim.cli import main

    resume = cmd[3:] + ["--resume"]
    resume[resume.index("--workers") + 1] = "1"  # not part of the dataset's definition
    assert main(resume) == 0
    from sim.data.dataset import verify

    report = verify(out)
    assert report.ok and report.frames == 8, report.problems


def test_export_bag_into_a_folder_that_is_a_file_is_one_line_and_exit_2(tmp_path, capsys):
    from sim.cli import main

    target = tmp_path / "a_file"
    target.write_text("mine")
    assert main(["export-bag", "NOWHERE", str(target / "bag")]) == 2
    line = _one_line(capsys, "pointcog export-bag:")
    assert str(target) in line and "the bag's folder is a file, not a folder" in line
    assert target.read_text() == "mine"


def test_ctrl_c_a_library_swallowed_mid_import_is_still_exit_130(monkeypatch, capsys):
    """Found by benchmarks/faulty_inputs.py: Ctrl-C during `pointcog render`'s imports was swallowed by the
    library being imported (scipy.ndimage, networkx), whose half-made module then failed with a NameError
    traceback. The command here swallows the interrupt the same way and fails after it."""
    import sim.cli

    # main watches Ctrl-C only where Python's own handler is in place; a shell that starts the suite in the
    # background without job control leaves SIGINT ignored (SIG_IGN) instead, so the test puts the handler there
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)

    def swallowing(args):  # noqa: ANN001, ANN202
        try:
            signal.raise_signal(signal.SIGINT)  # delivered to this thread, as a terminal's Ctrl-C reaches the main one
            time.sleep(1.0)  # the handler runs by here
        except BaseException:  # noqa: BLE001 - as the library did
            pass
        raise NameError("name '_ndimage_api' is not defined")

    monkeypatch.setattr(sim.cli, "_cmd_render", swallowing)
    try:
        assert sim.cli.main(["render", str(ROOT / "scenes" / "far.yaml"), "--out", "unused"]) == 130
        assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # main put Python's handler back
    finally:
        signal.signal(signal.SIGINT, previous)
    err = capsys.readouterr().err
    assert "pointcog render: interrupted" in err and "Traceback" not in err


def test_other_errors_without_ctrl_c_still_raise(monkeypatch):
    import sim.cli

    monkeypatch.setattr(sim.cli, "_cmd_render", lambda args: 1 / 0)
    with pytest.raises(ZeroDivisionError):
        sim.cli.main(["render", str(ROOT / "scenes" / "far.yaml"), "--out", "unused"])
