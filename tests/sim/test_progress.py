"""Progress bars and log lines (pointcog.console): on stderr, a bar only on a terminal and never with --json or
--quiet, stdout of a --json command exactly one JSON document."""

from __future__ import annotations

import io
import json
import logging
import os
import subprocess
import sys
import threading
from collections.abc import Iterator
from pathlib import Path

import pytest

from pointcog.console import PACKAGES, ConsoleHandler, configure_logging, progress_bar

REPO = Path(__file__).resolve().parents[2]
CLI = [sys.executable, "-c", "import sys; from sim.cli import main; sys.exit(main())"]
TINY = ["dataset", "--scenes", "1", "--seed", "3", "--sampler", "mannequin", "--shard-scenes", "1"]


class _Terminal(io.StringIO):
    """A stderr that says it is a terminal."""

    def isatty(self) -> bool:
        return True


@pytest.fixture
def package_loggers() -> Iterator[None]:
    """Leave the pointcog and sim loggers as the test found them."""
    saved = {name: (logging.getLogger(name).level, list(logging.getLogger(name).handlers)) for name in PACKAGES}
    yield
    for name, (level, handlers) in saved.items():
        logger = logging.getLogger(name)
        logger.setLevel(level)
        logger.handlers[:] = handlers


def test_bar_only_on_a_terminal_and_when_enabled(monkeypatch: pytest.MonkeyPatch) -> None:
    for stream, enabled, drawn in ((_Terminal(), True, True), (io.StringIO(), True, False), (_Terminal(), False, False)):
        monkeypatch.setattr(sys, "stderr", stream)
        assert list(progress_bar(range(7), desc="work", unit=" frames", enabled=enabled)) == list(range(7))
        text = stream.getvalue()
        assert ("work: 100%" in text and "7/7" in text) == drawn, (enabled, text)
        assert drawn or text == ""


def test_dataset_bar_shows_frames_rate_and_eta(monkeypatch: pytest.MonkeyPatch) -> None:
    from sim.data.dataset import frames_bar

    monkeypatch.setattr(sys, "stderr", _Terminal())
    with frames_bar(12) as bar:
        bar.update(4)
        bar.update(8)
    text = sys.stderr.getvalue()
    assert "dataset: 100%" in text and "12/12 frames" in text and "frames/s" in text and "ETA" in text, text


def test_log_lines_on_stderr_at_the_level_asked(capsys: pytest.CaptureFixture[str], package_loggers: None) -> None:
    log = logging.getLogger("sim.some_module")
    configure_logging()
    configure_logging()  # a second call replaces the handler: no line twice
    log.debug("hidden detail")
    log.info("kept 3 shards")
    log.warning("odd input")
    out, err = capsys.readouterr()
    assert out == "" and err == "kept 3 shards\nWARNING: odd input\n"
    assert sum(isinstance(h, ConsoleHandler) for h in logging.getLogger("sim").handlers) == 1
    configure_logging(debug=True)
    log.debug("detail")
    assert capsys.readouterr().err == "DEBUG sim.some_module: detail\n"
    configure_logging(quiet=True)
    log.info("progress note")
    log.warning("still shown")
    assert capsys.readouterr().err == "WARNING: still shown\n"


def _with_terminal_stderr(argv: list[str]) -> tuple[int, str, str]:
    """``pointcog ARGV`` in a child process whose stderr is a pseudo-terminal (opened without a size, as some
    containers' are: the bar falls back to 80 columns): exit status, stdout, stderr."""
    import pty

    master, slave = pty.openpty()
    chunks: list[bytes] = []

    def drain() -> None:
        while True:
            try:
                data = os.read(master, 4096)
            except OSError:  # EIO: the child's side is closed
                return
            if not data:
                return
            chunks.append(data)

    reader = threading.Thread(target=drain, daemon=True)
    reader.start()
    try:
        r = subprocess.run([*CLI, *argv], cwd=REPO, stdout=subprocess.PIPE, stderr=slave, text=True, timeout=240)
    finally:
        os.close(slave)
    reader.join(10)
    os.close(master)
    return r.returncode, r.stdout, b"".join(chunks).decode("utf-8", "replace")


@pytest.fixture(scope="module")
def terminal_runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, tuple[int, str, str]]:
    """A one-frame dataset written twice with stderr a terminal: with --json (folder j) and without (folder t)."""
    if not sys.platform.startswith("linux"):
        pytest.skip("a pseudo-terminal for the child's stderr (pty)")
    root = tmp_path_factory.mktemp("progress")
    return {
        name: (*_with_terminal_stderr([*TINY, "--out", str(root / name), *extra]), root / name)
        for name, extra in (("j", ["--json"]), ("t", []))
    }


def test_json_stdout_stays_json_and_no_bar(terminal_runs: dict) -> None:
    """With stderr a terminal, `dataset --json` prints one JSON document on stdout and no bar."""
    rc, out, err, _ = terminal_runs["j"]
    assert rc == 0, err
    summary = json.loads(out)
    assert summary["frames"] == 1 and summary["rendered_frames"] == 1 and summary["kept_shards"] == 0
    assert "frames/s" not in err and "ETA" not in err, err


def test_bar_on_a_terminal_and_not_on_stdout(terminal_runs: dict) -> None:
    """Without --json the bar is on stderr (frames, rate, ETA), stdout only the summary line; the bytes written
    are the same either way."""
    rc, out, err, folder = terminal_runs["t"]
    assert rc == 0, err
    assert "1/1 frames" in err and "frames/s" in err and "ETA" in err, err
    assert out.startswith(f"wrote {folder}: 1 frames") and "frames/s" not in out
    assert (folder / "manifest.sha256").read_bytes() == (terminal_runs["j"][3] / "manifest.sha256").read_bytes()


def test_resume_logs_kept_shards_on_stderr_json_on_stdout(
    terminal_runs: dict, capsys: pytest.CaptureFixture[str], package_loggers: None
) -> None:
    """A finished dataset resumed: nothing rendered, the log line says so on stderr, stdout parses as JSON."""
    from sim.cli import main

    folder = terminal_runs["j"][3]
    assert main([*TINY, "--out", str(folder), "--resume", "--json"]) == 0
    stdout, stderr = capsys.readouterr()
    summary = json.loads(stdout)
    assert summary["kept_shards"] == 1 and summary["rendered_frames"] == 0
    assert f"{folder}: 1 of 1 shard(s) already complete, kept; rendering 0 frame(s)" in stderr, stderr


def test_logging_set_up_without_importing_tqdm() -> None:
    """A command's start-up (sim.cli, configure_logging, a log line) does not import tqdm: its import reads
    package metadata; the first bar imports it."""
    code = (
        "import sys, logging, sim.cli; from pointcog.console import configure_logging; configure_logging(); "
        "logging.getLogger('sim.x').info('a line'); print('tqdm' in sys.modules)"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=60)
    assert r.stdout.strip() == "False" and r.stderr.endswith("a line\n"), (r.stdout, r.stderr)
