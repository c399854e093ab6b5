"""The docs in the repository say what the code does.

docs/design.md names every key the cheap ``--json`` commands print and every top-level key of the files
they write; README.md's Layout table lists every module and its Python example runs; nothing links the
design notes outside the repository (a clone has no ``../shared``).
"""

from __future__ import annotations

import contextlib
import io
import json
import re
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

REPO = Path(__file__).resolve().parents[2]
DESIGN = REPO / "docs" / "design.md"
README = REPO / "README.md"
#: dicts whose keys are names (methods, bands, splits), documented as ``<method>``, ``<band>``, ``<split>``
NAMED_KEYS = {"methods", "bands", "ap50_by_band", "ap50_other_hand_ignored", "splits", "sweep"}


def _sections(text: str, level: str = "###") -> dict[str, str]:
    """Heading text -> the text under it, up to the next heading of the same or a higher level."""
    out: dict[str, str] = {}
    parts = re.split(rf"^({level} .*)$", text, flags=re.M)
    for heading, body in zip(parts[1::2], parts[2::2]):
        out[heading[len(level) + 1 :].strip()] = re.split(rf"^#{{1,{len(level)}}} ", body, flags=re.M)[0]
    return out


def _section(title: str) -> str:
    sections = _sections(DESIGN.read_text())
    assert title in sections, f"docs/design.md has no section '### {title}' (has: {sorted(sections)})"
    return sections[title]


def _keys(obj: Any, parent: str = "") -> set[str]:
    """Every dict key at any depth, but not the keys of name-keyed dicts (their values' keys are kept)."""
    keys: set[str] = set()
    if isinstance(obj, dict):
        for k, v in obj.items():
            if parent not in NAMED_KEYS:
                keys.add(k)
            keys |= _keys(v, k)
    elif isinstance(obj, list):
        for v in obj:
            keys |= _keys(v, parent)
    return keys


def _undocumented(keys: set[str], section: str) -> list[str]:
    return sorted(k for k in keys if f"`{k}`" not in section)


def _cli_json(*argv: str) -> Any:
    """``pointcog ARGV`` in this process; its stdout parsed as JSON."""
    from sim.cli import main

    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        rc = main(list(argv))
    assert rc == 0, f"pointcog {' '.join(argv)} exited {rc}"
    return json.loads(buf.getvalue())


@pytest.fixture(scope="module")
def dataset(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict]:
    """A 2-frame dataset (seed 1: both frames pointing) and the summary ``pointcog dataset --json`` printed."""
    out = tmp_path_factory.mktemp("docs") / "d"
    summary = _cli_json("dataset", "--scenes", "2", "--views", "1", "--seed", "1", "--out", str(out), "--quiet", "--json")
    return out, summary


def test_dataset_json_keys_are_documented(dataset):
    root, summary = dataset
    assert summary["frames"] == 2
    assert _undocumented(_keys(summary), _section("`pointcog dataset --json`")) == []
    verify = _cli_json("dataset", "verify", str(root), "--json")
    assert verify["ok"] is True and verify["frames"] == 2
    assert _undocumented(_keys(verify), _section("`pointcog dataset verify --json`")) == []


def test_dataset_files_are_documented(dataset):
    """Every entry of the dataset folder, every top-level key of dataset.json and of a frame's truth file."""
    root, _ = dataset
    layout = _section("`pointcog dataset --out DIR`: the dataset layout")
    assert [p.name for p in sorted(root.iterdir()) if p.name not in layout] == []
    assert _undocumented(set(json.loads((root / "dataset.json").read_text())), layout) == []
    truth = json.loads((root / "truth" / "000000.json").read_text())
    render = _section("`pointcog render SCENE --out DIR`")
    assert _undocumented(set(truth) | set(truth["dataset"]), render) == []


def test_eval_json_keys_are_documented(dataset):
    root, _ = dataset
    gesture = _cli_json("eval", "gesture", "--data", str(root), "--json")
    assert gesture["all"]["n"] == 2 and gesture["threshold"] == 0.3  # the shipped manifest's
    assert _undocumented(_keys(gesture), _section("`pointcog eval gesture --json`")) == []
    direction = _cli_json("eval", "direction", "--data", str(root), "--method", "finger+", "--json")
    assert direction["n"] == 2 and set(direction["methods"]) == {"finger+"}
    assert _undocumented(_keys(direction), _section("`pointcog eval direction --json`")) == []
    target = _cli_json("eval", "target", "--data", str(root), "--ray", "both", "--json")
    assert [r["ray"] for r in target["runs"]] == ["estimated", "truth"]
    assert _undocumented(_keys(target), _section("`pointcog eval target --json`")) == []


def test_eval_detect_json_keys_are_documented(dataset):
    pytest.importorskip("pycocotools", reason="eval detect needs pycocotools (the dev extra)")
    root, _ = dataset
    detect = _cli_json("eval", "detect", "--data", str(root), "--json")
    assert detect["n_frames"] == 2
    assert _undocumented(_keys(detect), _section("`pointcog eval detect --json`")) == []


def test_every_json_command_has_a_section():
    """Each ``--json`` of the command line (``sim/cli.py``) has its section in docs/design.md."""
    titles = set(_sections(DESIGN.read_text()))
    for command in (
        "dataset",
        "dataset verify",
        "eval detect",
        "eval gesture",
        "eval direction",
        "eval target",
        "eval recognition",
        "eval realism",
        "bench",
    ):
        assert f"`pointcog {command} --json`" in titles, command
    assert any(t.startswith("`pointcog run --json`") for t in titles)


def _tracked_files() -> list[Path]:
    """The repository's files: git's list in a checkout, else (an sdist) every file but a virtual environment's."""
    try:
        names = subprocess.run(["git", "ls-files", "-z"], cwd=REPO, capture_output=True, text=True, check=True).stdout
        return [REPO / n for n in names.split("\0") if n]
    except (OSError, subprocess.CalledProcessError):
        return [p for p in REPO.rglob("*") if p.is_file() and ".venv" not in p.parts and ".git" not in p.parts]


def _tracked_text_files() -> list[Path]:
    return [p for p in _tracked_files() if p.suffix in (".py", ".md", ".sh", ".yaml", ".toml", ".txt", ".cfg", "")]


def test_nothing_links_the_design_notes_outside_the_repository():
    outside = "/".join(("..", "shared", "DESIGN.md"))  # spelt in pieces, so that this file is no offender
    offenders = [str(p.relative_to(REPO)) for p in _tracked_text_files() if p.is_file() and outside[3:] in p.read_text(errors="replace")]
    assert offenders == [], f"these files cite {outside}, which a clone lacks (use docs/design.md): {offenders}"


def test_readme_layout_lists_every_module():
    layout = _sections(README.read_text(), "##").get("Layout")
    assert layout is not None, "README.md has no '## Layout' section"
    listed = set(re.findall(r"`((?:pointcog|sim)/[\w/]+\.py)`", layout))
    modules = {str(p.relative_to(REPO)) for p in _tracked_files() if p.suffix == ".py" and p.parts[len(REPO.parts)] in ("pointcog", "sim")}
    assert sorted(modules - listed) == [], "modules missing from README.md's Layout table"
    assert sorted(m for m in listed if not (REPO / m).is_file()) == [], "README.md's Layout table lists modules that do not exist"


def test_readme_python_example_runs(tmp_path):
    """The README's ten-line example, run as a user would, from an empty folder."""
    section = _sections(README.read_text(), "##").get("Python in ten lines")
    assert section is not None, "README.md has no '## Python in ten lines' section"
    code = re.search(r"```python\n(.*?)```", section, flags=re.S)
    assert code is not None
    done = subprocess.run([sys.executable, "-c", code.group(1)], cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]
    lines = done.stdout.strip().splitlines()
    samples = [line.split() for line in lines[1:]]
    assert len(samples) == 2 and all(s[1] in ("close", "mid", "far") for s in samples), done.stdout
    assert (tmp_path / "data" / "dataset.json").is_file()
