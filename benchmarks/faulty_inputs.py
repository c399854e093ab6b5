"""Faulty inputs at every boundary (issue 21): a catalogue of bad inputs, each run and classified (prints a table).

Why: the issue asks how each kind of faulty input ends, before and after the fixes, with the target of no
traceback, no hang and no silent loss. The catalogue groups the inputs by the issue's categories (scene files,
dataset files and `verify`, memory files, command-line options, envs and actions, run outputs and
interruption, signals and workers); most are generated from the shipped scenes, a small dataset and a small
memory made with the code under test. Each case runs in a child process of its own (forked from a warm
interpreter that has the code under test imported; `--fresh` starts a new interpreter per case instead), in a
fresh temporary folder, under a wall-clock timeout and an address-space limit, and ends as one of

  clean error   non-zero exit with a message and no traceback (for a Python snippet: the project's own
                error class, or a ValueError/TypeError/RuntimeError raised by the project's own code)
  worked        exit 0 and the case's own check of the result passes
  traceback     a Python traceback, a crash, or a non-zero exit with no message
  hang          no answer within the timeout
  silent loss   exit 0 but the check fails: a bad input accepted, a stale file left, a summary that
                miscounts, a memory of the wrong shape saved, a worker that outlived its driver

Every case accepts only clean error or worked. `--root DIR` runs the same catalogue against another checkout
(its code first on PYTHONPATH, the same interpreter): that is how "before" is measured on an old commit.

    taskset -c 1 .venv/bin/python benchmarks/faulty_inputs.py [--root DIR] [--only CATEGORY] [--json FILE]
        [--jobs N] [--fresh] [--timeout S] [--list]
"""

from __future__ import annotations

import argparse
import hashlib
import io
import json
import os
import resource
import shutil
import signal
import stat
import subprocess
import sys
import tempfile
import threading
import time
import traceback
import zipfile
from collections import Counter
from collections.abc import Callable, Iterator
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import yaml

HERE = Path(__file__).resolve()
OUTCOMES = ("clean error", "worked", "traceback", "hang", "silent loss")
ACCEPTABLE = frozenset({"clean error", "worked"})
CATEGORIES = ("scene", "dataset", "memory", "cli", "env", "run", "signals")
TIMEOUT_S = 30.0
MEMORY_LIMIT = 3 * 1024**3  # RLIMIT_AS of every case
DEFAULT_CHILD_ERRORS = ("ValueError", "TypeError", "RuntimeError")
TAIL = 4000  # characters of stdout/stderr kept per case

Check = Callable[[Path, str, str], str | None]  # (work folder, stdout, stderr) -> why it is a silent loss, or None
Setup = Callable[[Path, Path], None]  # (work folder, fixtures folder)


# --------------------------------------------------------------------------- cases
@dataclass(frozen=True)
class Case:
    """One faulty input: a `pointcog` command line (``argv``) or a Python snippet (``code``) run in ``work``.

    ``setup`` prepares the work folder in the driver; ``check`` judges an exit 0 (None: it worked) and
    ``after_error`` judges what a refusal left behind. ``WORK`` and ``FIX`` in argv are replaced by the
    work and fixtures folders; snippets see them as variables, with ``ROOT`` (the checkout under test)."""

    category: str
    name: str
    argv: tuple[str, ...] = ()
    code: str = ""
    setup: Setup | None = None
    check: Check | None = None
    after_error: Check | None = None
    timeout: float = TIMEOUT_S
    needs: str = ""  # a fixture the case needs ("data", "memory", "mount")
    worker_traceback_ok: bool = False  # a library's worker logs its traceback; the exit is what counts


@dataclass(frozen=True)
class Outcome:
    """What one case did."""

    category: str
    name: str
    outcome: str
    detail: str
    rc: int | None
    seconds: float


@dataclass(frozen=True)
class Reply:
    """A child's end: exit status (or the signal that killed it), whether it timed out, its output."""

    rc: int | None
    signal: int | None
    timed_out: bool
    seconds: float
    stdout: str = ""
    stderr: str = ""


def refused(what: str = "a bad input") -> Check:
    """A check for inputs that must be refused: an exit 0 accepted them."""

    def check(work: Path, out: str, err: str) -> str | None:
        return f"accepted {what}"

    return check


def printed(token: str) -> Check:
    """A check that stdout holds ``token``."""

    def check(work: Path, out: str, err: str) -> str | None:
        return None if token in out else f"no {token!r} in the output"

    return check


def files_whole(*names: str) -> Check:
    """A check that each named output file exists and is not empty."""

    def check(work: Path, out: str, err: str) -> str | None:
        missing = [n for n in names if not (work / n).is_file() or (work / n).stat().st_size == 0]
        return f"missing or empty: {', '.join(missing)}" if missing else None

    return check


def facts(out: str) -> dict[str, Any]:
    """The last JSON object a snippet printed on stdout ({} if none)."""
    for line in reversed(out.splitlines()):
        if line.startswith("{"):
            try:
                return dict(json.loads(line))
            except ValueError:
                continue
    return {}


def fact_true(*keys: str) -> Check:
    """A check that the snippet's facts hold each key as true."""

    def check(work: Path, out: str, err: str) -> str | None:
        got = facts(out)
        bad = [k for k in keys if not got.get(k)]
        return f"{', '.join(bad)} not true: {got}" if bad else None

    return check


# --------------------------------------------------------------------------- file helpers (driver side)
def write(path: Path, data: bytes | str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(data.encode("utf-8", "surrogatepass") if isinstance(data, str) else data)


def replace_with_fifo(path: Path) -> None:
    if path.exists() or path.is_symlink():
        path.unlink()
    os.mkfifo(path)


def replace_with_link(path: Path, target: str) -> None:
    if path.exists() or path.is_symlink():
        if path.is_dir() and not path.is_symlink():
            shutil.rmtree(path)
        else:
            path.unlink()
    os.symlink(target, path)


def truncate(path: Path, keep: float = 0.5) -> None:
    data = path.read_bytes()
    path.write_bytes(data[: int(len(data) * keep)])


def rehash(folder: Path) -> None:
    """Rewrite manifest.sha256 for the files as they are now (an edit that also fixed the hashes)."""
    manifest = folder / "manifest.sha256"
    lines = []
    for line in manifest.read_text().splitlines():
        digest, _, name = line.partition("  ")
        p = folder / name
        if p.is_file() and not p.is_symlink():
            digest = hashlib.sha256(p.read_bytes()).hexdigest()
        lines.append(f"{digest}  {name}")
    manifest.write_text("\n".join(lines) + "\n")


def png_header(width: int, height: int, depth: int = 8, colour: int = 2) -> bytes:
    """A PNG signature and IHDR declaring a size, with one empty IDAT and IEND (a decompression-bomb stand-in)."""
    import struct
    import zlib

    def chunk(kind: bytes, body: bytes) -> bytes:
        return struct.pack(">I", len(body)) + kind + body + struct.pack(">I", zlib.crc32(kind + body) & 0xFFFFFFFF)

    ihdr = struct.pack(">IIBBBBB", width, height, depth, colour, 0, 0, 0)
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", zlib.compress(b"\0" * 64)) + chunk(b"IEND", b"")


def npy_header(shape: tuple[int, ...], descr: str = "<f8") -> bytes:
    import numpy as np

    buf = io.BytesIO()
    np.lib.format.write_array_header_1_0(buf, {"descr": descr, "fortran_order": False, "shape": shape})
    return buf.getvalue()


def npz_with(path: Path, members: dict[str, bytes], compress: bool = True) -> None:
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED if compress else zipfile.ZIP_STORED) as z:
        for name, data in members.items():
            z.writestr(name, data)


# --------------------------------------------------------------------------- scene files
def scene_text(root: Path, name: str) -> str:
    return (root / "scenes" / name).read_text()


def _leaves(doc: Any, path: tuple[Any, ...] = ()) -> Iterator[tuple[tuple[Any, ...], Any]]:
    if isinstance(doc, dict):
        for k, v in doc.items():
            yield from _leaves(v, (*path, k))
    elif isinstance(doc, list) and doc and isinstance(doc[0], dict):
        for i, v in enumerate(doc):
            yield from _leaves(v, (*path, i))
    else:
        yield path, doc


def _set(doc: Any, path: tuple[Any, ...], value: Any, delete: bool = False) -> Any:
    import copy

    doc = copy.deepcopy(doc)
    node = doc
    for k in path[:-1]:
        node = node[k]
    if delete:
        del node[path[-1]]
    else:
        node[path[-1]] = value
    return doc


def _dump(doc: Any) -> str:
    return yaml.safe_dump(doc, sort_keys=False, allow_unicode=False, width=1000)


FREE_TEXT = {"name", "id"}  # leaves where any string is a valid value


def _wrong_values(path: tuple[Any, ...], value: Any) -> list[tuple[str, Any, bool]]:
    """(label, value, must be refused) for one leaf of a scene."""
    key = str(path[-1])
    out: list[tuple[str, Any, bool]] = []
    if isinstance(value, bool):
        out += [("a string", "maybe", True)]
    elif isinstance(value, (int, float)):
        out += [("a string", "near", True), ("1e308", 1e308, True), ("nan", float("nan"), True)]
    elif isinstance(value, str):
        out += [("a number", 12.5, key not in FREE_TEXT), ("an unknown word", "zzz-unknown", key not in FREE_TEXT)]
    elif isinstance(value, list):
        out += [("a short list", value[:1], True)]
    return out


def scene_field_cases(root: Path) -> list[Case]:
    """Every leaf of scenes/demo.yaml given wrong types and extremes, and every field removed."""
    doc = yaml.safe_load(scene_text(root, "demo.yaml"))
    cases = []
    for path, value in _leaves(doc):
        if path[0] == "objects" and path[1] != 0:
            continue  # the other objects' fields are the same kind
        where = ".".join(str(p) for p in path)
        for label, bad, must in _wrong_values(path, value):
            text = _dump(_set(doc, path, bad))
            cases.append(_check_scene(f"{where} = {label}", text, refuse=must))
        cases.append(_check_scene(f"{where} removed", _dump(_set(doc, path, None, delete=True)), refuse=False))
    for section in ("robot", "human", "objects", "seed"):
        cases.append(_check_scene(f"section {section} removed", _dump(_set(doc, (section,), None, delete=True)), refuse=False))
    return cases


def _check_scene(name: str, text: str | bytes, refuse: bool, file: str = "scene.yaml") -> Case:
    def setup(work: Path, fix: Path) -> None:
        write(work / file, text)

    return Case("scene", name, argv=("check-scene", f"WORK/{file}"), setup=setup, check=refused() if refuse else printed("ok"))


def alias_bomb(levels: int = 12) -> str:
    lines = ['a0: &a0 ["lolololololololololololololol"]']
    lines += [f"a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * 9) + "]" for i in range(1, levels)]
    return "\n".join(lines) + f"\nseed: *a{levels - 1}\n"


def _objects_rows(n: int) -> str:
    rows = [f"  - {{id: o{i}, class: ball, x: {-19 + (i % 30) * 1.25:.2f}, y: {-19 + (i // 30) * 1.25:.2f}}}" for i in range(n)]
    return (
        "seed: 1\nroom: {size: [40.0, 40.0]}\nrobot: {x: 0.0, y: 0.0}\nhuman: {x: 0.6, y: 0.6, gesture: wave}\nobjects:\n"
        + "\n".join(rows)
        + "\n"
    )


def scene_text_cases(root: Path) -> list[Case]:
    """Whole-file faults: encodings, YAML features, sizes, odd values, each through check-scene."""
    far = scene_text(root, "far.yaml")
    close = scene_text(root, "close.yaml")

    def seed(value: str) -> str:
        return far.replace("seed: 303", f"seed: {value}")

    def obj(value: str) -> str:
        return far.replace("class: pipe,", f"class: {value},", 1)

    bad: list[tuple[str, str | bytes, bool]] = [
        ("empty file", "", True),
        ("only a document marker", "---\n", True),
        ("a list at the top", "[1, 2, 3]\n", True),
        ("a number at the top", "42\n", True),
        ("null at the top", "null\n", True),
        ("binary garbage", bytes(range(256)) * 4, True),
        ("latin-1 bytes", far.encode() + "  # caf\xe9\n".encode("latin-1"), True),
        ("utf-16 with BOM", far.encode("utf-16"), True),
        ("utf-8 BOM", b"\xef\xbb\xbf" + far.encode(), False),
        ("CRLF line ends", far.replace("\n", "\r\n"), False),
        ("truncated in the middle", far[: len(far) // 2 + 7], True),
        ("tabs as indentation", far.replace("  - ", "\t- "), True),
        ("a duplicated key", far + "seed: 4\n", True),
        ("an unknown top-level field", far + "colour_of_sky: blue\n", True),
        ("nesting 1000 deep", "seed: " + "[" * 1000 + "]" * 1000 + "\n", True),
        ("nesting 100000 deep, unclosed", "seed: " + "[" * 100_000, True),
        ("alias bomb (12 levels of 9)", alias_bomb(), True),
        ("alias bomb inside objects", alias_bomb(9).replace("seed:", "objects:") + "seed: 1\n", True),
        ("recursive anchor", "seed: &a [1, *a]\n", True),
        ("merge key", far.replace("human: {x: 3.2, y: -0.3,", "human: {<<: {x: 3.2, y: -0.3},"), False),
        ("!!python/object tag", "seed: !!python/object/apply:os.system ['true']\n", True),
        ("!!python/name tag", far.replace("seed: 303", "seed: !!python/name:os.system"), True),
        ("!!binary value", far.replace("seed: 303", "seed: !!binary aGVsbG8="), True),
        ("!!float on a word", far.replace("seed: 303", "seed: !!float seed"), True),
        ("!!timestamp on a word", far.replace("seed: 303", "seed: !!timestamp x"), True),
        ("a list as a mapping key", "? [1, 2]\n: 3\n" + far, True),
        ("seed 1:30 (YAML 1.1 base 60)", seed("1:30"), True),
        ("seed of 400 digits", seed("9" * 400), True),
        ("seed -1", seed("-1"), True),
        ("seed 2**64", seed(str(2**64)), True),
        ("seed .inf", seed(".inf"), True),
        ("seed true", seed("true"), True),
        ("seed a 100 kB string", seed("x" * 100_000), True),
        ("seed 0x1F (hex, valid)", seed("0x1F"), False),
        ("a lone surrogate in the name", far + 'name: "\\udc80"\n', True),
        ("a NUL in the name", far + 'name: "a\\0b"\n', True),
        ("a 1 MB name", far + "name: " + "n" * 1_000_000 + "\n", False),
        ("pybullet:plane.urdf (flat)", obj('"pybullet:plane.urdf"'), True),
        ("pybullet:/etc/passwd", obj('"pybullet:/etc/passwd"'), True),
        ("pybullet:../../../etc/passwd", obj('"pybullet:../../../etc/passwd"'), True),
        ("pybullet: a missing urdf", obj('"pybullet:no_such_thing.urdf"'), True),
        ("pybullet: a NUL in the path", obj('"pybullet:a\\0.urdf"'), True),
        ("247 objects (more than instance ids)", _objects_rows(247), True),
        ("246 objects (the most that fit)", _objects_rows(246), False),
        ("target a distractor", far.replace("class: lamp", "class: floor_lamp_tall").replace("target: pipe", "target: lamp"), True),
        ("target missing", far.replace("target: pipe", "target: nothing_here"), True),
        ("two objects with one id", far.replace("id: lamp", "id: pipe"), True),
        ("objects overlapping", far.replace("x: 3.6, y: 1.2", "x: 2.0, y: 0.6"), True),
        ("the person on the robot", far.replace("human: {x: 3.2, y: -0.3", "human: {x: -1.0, y: 0.0"), True),
        ("room of size 0", far + "room: {size: [0, 0]}\n", True),
        ("room of negative size", far + "room: {size: [-10, 10]}\n", True),
        ("room of size 1e12", far + "room: {size: [1e12, 1e12]}\n", True),
        ("sensor of width 0", far + "sensor: {width: 0, height: 480}\n", True),
        ("sensor of 100000 x 100000", far + "sensor: {width: 100000, height: 100000}\n", True),
        ("sensor of width 1.5", far + "sensor: {width: 1.5, height: 480}\n", True),
        ("version 99", far + "version: 99\n", True),
        ("wrist deviation of 3 values", far.replace("[10.0, -12.0]", "[10.0, -12.0, 3.0]"), True),
        ("objects a mapping", far.split("objects:")[0] + "objects: {a: 1}\n", True),
        ("an object a string", far.split("objects:")[0] + "objects:\n  - pipe\n", True),
        ("close.yaml as shipped", close, False),
        ("far.yaml as shipped", far, False),
    ]
    return [_check_scene(name, text, refuse) for name, text, refuse in bad]


def scene_path_cases(root: Path) -> list[Case]:
    """Scene paths that are not regular files: FIFOs, devices, folders, links, missing, unreadable."""
    far = scene_text(root, "far.yaml")

    def make(action: Callable[[Path], None]) -> Setup:
        def setup(work: Path, fix: Path) -> None:
            action(work / "scene.yaml")

        return setup

    def big(p: Path) -> None:
        write(p, far + "#" + "x" * (20 * 1024 * 1024) + "\n")

    specs: list[tuple[str, Setup]] = [
        ("a FIFO", make(os.mkfifo)),
        ("a symlink to /dev/zero", make(lambda p: os.symlink("/dev/zero", p))),
        ("a symlink to /dev/urandom", make(lambda p: os.symlink("/dev/urandom", p))),
        ("a folder", make(lambda p: p.mkdir())),
        ("missing", make(lambda p: None)),
        ("a symlink loop", make(lambda p: os.symlink(p, p))),
        ("a dangling symlink", make(lambda p: os.symlink(p.parent / "nowhere.yaml", p))),
        ("a 20 MB file", make(big)),
    ]
    cases = [Case("scene", f"scene path: {n}", argv=("check-scene", "WORK/scene.yaml"), setup=s, timeout=20) for n, s in specs]
    cases.append(
        Case(
            "scene",
            "render of a FIFO scene",
            argv=("render", "WORK/scene.yaml", "--out", "WORK/out"),
            setup=make(os.mkfifo),
            timeout=20,
        )
    )
    return cases


SMALL_SENSOR = "sensor: {width: 160, height: 120}\n"


def scene_render_cases(root: Path) -> list[Case]:
    """Scenes check-scene may pass that render once crashed on; each rendered small."""
    far = scene_text(root, "far.yaml") + SMALL_SENSOR

    def obj(value: str) -> str:
        return far.replace("class: pipe,", f"class: {value},", 1)

    specs: list[tuple[str, str, bool]] = [
        ("render far.yaml small", far, False),
        ("render pybullet:plane.urdf", obj('"pybullet:plane.urdf"'), True),
        ("render pybullet:/etc/passwd", obj('"pybullet:/etc/passwd"'), True),
        ("render pybullet:r2d2.urdf", far.replace("class: lamp", 'class: "pybullet:r2d2.urdf"'), False),
        ("render 247 objects", _objects_rows(247).replace("seed: 1\n", "seed: 1\n" + SMALL_SENSOR), True),
        ("render a 4 x 3 sensor", far.replace(SMALL_SENSOR, "sensor: {width: 4, height: 3}\n"), False),
        ("render a 2 m room", far + "room: {size: [2.0, 2.0]}\n", True),
        ("render a target behind the robot", far.replace("x: 2.0, y: 0.6, yaw_deg: 70", "x: -2.5, y: 0.0, yaw_deg: 70"), False),
    ]
    cases = []
    for name, text, must in specs:

        def setup(work: Path, fix: Path, text: str = text) -> None:
            write(work / "scene.yaml", text)

        check = refused() if must else files_whole("out/rgb.png", "out/depth.png", "out/mask.png", "out/truth.json")
        cases.append(Case("scene", name, argv=("render", "WORK/scene.yaml", "--out", "WORK/out"), setup=setup, check=check, timeout=60))
    return cases


# --------------------------------------------------------------------------- dataset files and verify
def _dataset_setup(edit: Callable[[Path], None], fix_hashes: bool = False) -> Setup:
    def setup(work: Path, fix: Path) -> None:
        shutil.copytree(fix / "data", work / "d", symlinks=True)
        edit(work / "d")
        if fix_hashes:
            rehash(work / "d")

    return setup


def _edit_json(name: str, edit: Callable[[Any], Any]) -> Callable[[Path], None]:
    def go(d: Path) -> None:
        doc = json.loads((d / name).read_text())
        doc = edit(doc) or doc
        (d / name).write_text(json.dumps(doc))

    return go


def _set_key(key: str, value: Any) -> Callable[[Any], None]:
    return lambda doc: doc.__setitem__(key, value)


def _swap_png(d: Path) -> None:
    """rgb/000000.png replaced by a valid PNG of another size (4 x 3)."""
    import numpy as np
    from PIL import Image

    Image.fromarray(np.zeros((3, 4, 3), dtype=np.uint8)).save(d / "rgb" / "000000.png")


def _depth_as_8bit(d: Path) -> None:
    import numpy as np
    from PIL import Image

    Image.fromarray(np.zeros((480, 640), dtype=np.uint8)).save(d / "depth" / "000000.png")


DATASET_EDITS: list[tuple[str, Callable[[Path], None]]] = [
    ("dataset.json truncated", lambda d: truncate(d / "dataset.json")),
    ("dataset.json empty", lambda d: write(d / "dataset.json", b"")),
    ("dataset.json not JSON", lambda d: write(d / "dataset.json", b"frames: [1, 2]\n")),
    ("dataset.json a list", lambda d: write(d / "dataset.json", b"[1, 2, 3]")),
    ("dataset.json latin-1 bytes", lambda d: write(d / "dataset.json", b'{"format": "caf\xe9"}')),
    ("dataset.json nested 100000 deep", lambda d: write(d / "dataset.json", "[" * 100_000 + "]" * 100_000)),
    ("dataset.json a FIFO", lambda d: replace_with_fifo(d / "dataset.json")),
    ("dataset.json a link to /dev/zero", lambda d: replace_with_link(d / "dataset.json", "/dev/zero")),
    ("dataset.json a folder", lambda d: ((d / "dataset.json").unlink(), (d / "dataset.json").mkdir())),
    ("dataset.json missing", lambda d: (d / "dataset.json").unlink()),
    ("frames not a list", _edit_json("dataset.json", _set_key("frames", {"0": 1}))),
    ("frames missing", _edit_json("dataset.json", lambda doc: doc.pop("frames"))),
    ("frames empty", _edit_json("dataset.json", _set_key("frames", []))),
    ("a frame a string", _edit_json("dataset.json", lambda doc: doc["frames"].__setitem__(0, "frame"))),
    ("a frame index 10**30", _edit_json("dataset.json", lambda doc: doc["frames"][0].__setitem__("index", 10**30))),
    ("a frame index -1", _edit_json("dataset.json", lambda doc: doc["frames"][0].__setitem__("index", -1))),
    ("a frame index a string", _edit_json("dataset.json", lambda doc: doc["frames"][0].__setitem__("index", "0"))),
    ("two frames of one index", _edit_json("dataset.json", lambda doc: doc["frames"][1].__setitem__("index", 0))),
    ("a frame of an unknown band", _edit_json("dataset.json", lambda doc: doc["frames"][0].__setitem__("band", "very-far"))),
    ("intrinsics empty", _edit_json("dataset.json", _set_key("intrinsics", {}))),
    ("intrinsics a list", _edit_json("dataset.json", _set_key("intrinsics", [1, 2]))),
    ("intrinsics of width 0", _edit_json("dataset.json", lambda doc: doc["intrinsics"].__setitem__("width", 0))),
    ("intrinsics fx a string", _edit_json("dataset.json", lambda doc: doc["intrinsics"].__setitem__("fx", "x"))),
    ("schema_version 99", _edit_json("dataset.json", _set_key("schema_version", 99))),
    ("format another", _edit_json("dataset.json", _set_key("format", "something-else"))),
    ("rgb png truncated", lambda d: truncate(d / "rgb" / "000000.png")),
    ("rgb png garbage", lambda d: write(d / "rgb" / "000000.png", os.urandom(4096))),
    ("rgb png empty", lambda d: write(d / "rgb" / "000000.png", b"")),
    ("rgb png of another size", _swap_png),
    ("rgb png declaring 100000 x 100000", lambda d: write(d / "rgb" / "000000.png", png_header(100_000, 100_000))),
    ("rgb png a FIFO", lambda d: replace_with_fifo(d / "rgb" / "000000.png")),
    ("rgb png a link to /dev/zero", lambda d: replace_with_link(d / "rgb" / "000000.png", "/dev/zero")),
    ("rgb png missing", lambda d: (d / "rgb" / "000000.png").unlink()),
    ("depth png 8-bit", _depth_as_8bit),
    ("mask png missing", lambda d: (d / "mask" / "000001.png").unlink()),
    ("truth json truncated", lambda d: truncate(d / "truth" / "000000.json")),
    ("truth json missing", lambda d: (d / "truth" / "000000.json").unlink()),
    ("truth json a list", lambda d: write(d / "truth" / "000000.json", b"[]")),
    ("truth json a FIFO", lambda d: replace_with_fifo(d / "truth" / "000000.json")),
    ("truth ray of NaNs", _edit_json("truth/000000.json", lambda doc: doc["ray_world"].__setitem__("direction", [float("nan")] * 3))),
    ("manifest missing", lambda d: (d / "manifest.sha256").unlink()),
    ("manifest garbled", lambda d: write(d / "manifest.sha256", b"not a manifest\n\x00\xff\n")),
    ("manifest a FIFO", lambda d: replace_with_fifo(d / "manifest.sha256")),
    (
        "manifest listing ../../etc/passwd",
        lambda d: write(d / "manifest.sha256", (d / "manifest.sha256").read_bytes() + b"0" * 64 + b"  ../../etc/passwd\n"),
    ),
    ("shards/run.json garbled", lambda d: write(d / "shards" / "run.json", b"{")),
    ("shard hash file removed", lambda d: (d / "shards" / "0000.sha256").unlink()),
]

# edits the manifest's hashes alone would catch; re-hashed, verify must still see the damage
REHASHED = {
    "frames not a list",
    "a frame a string",
    "a frame index 10**30",
    "two frames of one index",
    "intrinsics empty",
    "intrinsics a list",
    "intrinsics of width 0",
    "rgb png truncated",
    "rgb png garbage",
    "rgb png of another size",
    "rgb png declaring 100000 x 100000",
    "depth png 8-bit",
    "truth json truncated",
    "truth json a list",
    "truth ray of NaNs",
}
READER_CODE = """
import json
from pointcog.data import Dataset
ds = Dataset(WORK + "/d")
n = 0
for s in ds:
    n += 1
print(json.dumps({"frames": n}))
"""


def _reader_check(work: Path, out: str, err: str) -> str | None:
    """The reader's exit 0 is right only if it read every frame dataset.json lists, each as its intrinsics say."""
    got = facts(out).get("frames")
    try:
        listed = len(json.loads((work / "d" / "dataset.json").read_text())["frames"])
    except (OSError, ValueError, KeyError, TypeError):
        return f"read {got} frames from a dataset.json that cannot be read"
    return None if got == listed else f"read {got} of {listed} frames"


READER_EDITS = {
    "dataset.json truncated",
    "dataset.json nested 100000 deep",
    "dataset.json a FIFO",
    "dataset.json a link to /dev/zero",
    "frames not a list",
    "a frame index 10**30",
    "intrinsics empty",
    "rgb png truncated",
    "rgb png garbage",
    "rgb png of another size",
    "rgb png declaring 100000 x 100000",
    "rgb png a FIFO",
    "rgb png a link to /dev/zero",
    "depth png 8-bit",
    "truth json truncated",
    "truth json a FIFO",
}


def _not_passed(work: Path, out: str, err: str) -> str | None:
    return "verify passed a damaged dataset"


def dataset_cases() -> list[Case]:
    """verify on every edit (and on the structural ones re-hashed), the reader on some, eval on a few."""
    cases = []
    for name, edit in DATASET_EDITS:
        cases.append(
            Case(
                "dataset",
                f"verify: {name}",
                argv=("dataset", "verify", "WORK/d"),
                setup=_dataset_setup(edit),
                check=_not_passed,
                needs="data",
            )
        )
        if name in REHASHED:
            cases.append(
                Case(
                    "dataset",
                    f"verify: {name}, re-hashed",
                    argv=("dataset", "verify", "WORK/d"),
                    setup=_dataset_setup(edit, fix_hashes=True),
                    check=_not_passed,
                    needs="data",
                )
            )
        if name in READER_EDITS:
            cases.append(
                Case("dataset", f"reader: {name}", code=READER_CODE, setup=_dataset_setup(edit), check=_reader_check, needs="data")
            )
    ok = _dataset_setup(lambda d: None)
    cases += [
        Case("dataset", "verify: the dataset as made", argv=("dataset", "verify", "WORK/d"), setup=ok, check=printed("ok"), needs="data"),
        Case("dataset", "verify: a folder that is not a dataset", argv=("dataset", "verify", "WORK"), check=_not_passed),
        Case("dataset", "verify: a file", argv=("dataset", "verify", "WORK/f"), setup=lambda w, f: write(w / "f", "x"), check=_not_passed),
        Case("dataset", "reader: the dataset as made", code=READER_CODE, setup=ok, check=_reader_check, needs="data"),
    ]
    for name, edit in [
        ("truth json missing", lambda d: (d / "truth" / "000000.json").unlink()),
        ("truth json truncated", lambda d: truncate(d / "truth" / "000000.json")),
        ("rgb png garbage", lambda d: write(d / "rgb" / "000000.png", os.urandom(4096))),
        ("intrinsics empty", _edit_json("dataset.json", _set_key("intrinsics", {}))),
    ]:
        for what in ("direction", "target"):
            argv = ("eval", what, "--data", "WORK/d", "--json") + (("--method", "finger+") if what == "direction" else ("--ray", "truth"))
            cases.append(Case("dataset", f"eval {what}: {name}", argv=argv, setup=_dataset_setup(edit), timeout=60, needs="data"))
    return cases


# --------------------------------------------------------------------------- memory files
LOAD_CODE = """
import json
from pointcog.memory import ObjectsMemory
m = ObjectsMemory.load(WORK + "/m")
print(json.dumps({"classes": [c.name for c in m.classes], "dim": m.dim}))
"""
ADD_CODE = """
import json
import numpy as np
from pointcog.memory import ObjectsMemory
m = ObjectsMemory.load(WORK + "/m")
m.add_views(0, np.random.default_rng(1).random((20, 108)))
m.save(WORK + "/m2")
z = np.load(WORK + "/m2.npz")
print(json.dumps({"shapes": {k: list(z[k].shape) for k in z.files}}))
"""


def _memory_setup(edit: Callable[[Path], None] | None = None) -> Setup:
    def setup(work: Path, fix: Path) -> None:
        for suffix in (".json", ".npz"):
            shutil.copy(fix / "mem" / f"m{suffix}", work / f"m{suffix}")
        if edit is not None:
            edit(work)

    return setup


def _edit_memory(edit: Callable[[dict[str, Any]], Any]) -> Callable[[Path], None]:
    return _edit_json("m.json", edit)


def _loaded_whole(work: Path, out: str, err: str) -> str | None:
    got = facts(out)
    return None if got.get("classes") == ["a", "b"] and got.get("dim") == 108 else f"loaded {got}, not the two classes of 108"


def _short_views(w: Path) -> None:
    """A memory whose views are 5 long (descriptor_length 5) where the pipeline's are 108."""
    import numpy as np

    doc = json.loads((w / "m.json").read_text())
    doc["descriptor_length"] = 5
    (w / "m.json").write_text(json.dumps(doc))
    z = dict(np.load(w / "m.npz"))
    np.savez(w / "m.npz", **{k: v[:, :5] if v.ndim == 2 else v for k, v in z.items()})


def _cycle(doc: dict[str, Any]) -> None:
    doc["tree"].update(root=2, nodes=[{"id": 2, "children": [0, 3]}, {"id": 3, "children": [1, 2]}])


def _bomb(w: Path) -> None:
    good = io.BytesIO()
    import numpy as np

    np.lib.format.write_array(good, np.ones((20, 108)))
    npz_with(w / "m.npz", {"class_0.npy": npy_header((300_000_000,)) + bytes(40_000_000), "class_1.npy": good.getvalue()})


MEMORY_EDITS: list[tuple[str, Callable[[Path], None]]] = [
    ("memory.json truncated", lambda w: truncate(w / "m.json")),
    ("memory.json empty", lambda w: write(w / "m.json", b"")),
    ("memory.json a list", lambda w: write(w / "m.json", b"[]")),
    ("memory.json latin-1 bytes", lambda w: write(w / "m.json", b'{"classes": "caf\xe9"}')),
    ("memory.json nested 100000 deep", lambda w: write(w / "m.json", "[" * 100_000 + "]" * 100_000)),
    ("memory.json a FIFO", lambda w: replace_with_fifo(w / "m.json")),
    ("memory.json a link to /dev/zero", lambda w: replace_with_link(w / "m.json", "/dev/zero")),
    ("memory.json missing", lambda w: (w / "m.json").unlink()),
    ("tree with a cycle", _edit_memory(_cycle)),
    ("tree root missing", _edit_memory(lambda d: d["tree"].pop("root"))),
    ("tree a string", _edit_memory(_set_key("tree", "tree"))),
    ("a view index 10**30", _edit_memory(lambda d: d["tree"]["leaves"][0]["views"].__setitem__(0, 10**30))),
    ("a view index -1", _edit_memory(lambda d: d["tree"]["leaves"][0]["views"].__setitem__(0, -1))),
    ("a class name a list", _edit_memory(lambda d: d["classes"][0].__setitem__("name", ["a", "b"]))),
    ("a class name a number", _edit_memory(lambda d: d["classes"][0].__setitem__("name", 5))),
    ("a class id a string", _edit_memory(lambda d: d["classes"][0].__setitem__("id", "0"))),
    ("two classes of one id", _edit_memory(lambda d: d["classes"][1].__setitem__("id", d["classes"][0]["id"]))),
    ("classes a mapping", _edit_memory(_set_key("classes", {"0": 1}))),
    ("config a list", _edit_memory(_set_key("config", [1]))),
    ("config novelty_k 0", _edit_memory(lambda d: d["config"].__setitem__("novelty_k", 0))),
    ("config novelty_factor -1", _edit_memory(lambda d: d["config"].__setitem__("novelty_factor", -1))),
    ("config mode unknown", _edit_memory(lambda d: d["config"].__setitem__("mode", "zzz"))),
    ("descriptor_length 2.5", _edit_memory(_set_key("descriptor_length", 2.5))),
    ("descriptor_length 10**30", _edit_memory(_set_key("descriptor_length", 10**30))),
    ("descriptor_length -5", _edit_memory(_set_key("descriptor_length", -5))),
    ("npz missing", lambda w: (w / "m.npz").unlink()),
    ("npz truncated", lambda w: truncate(w / "m.npz")),
    ("npz not a zip", lambda w: write(w / "m.npz", b"PK\x03\x04 not really")),
    ("npz a FIFO", lambda w: replace_with_fifo(w / "m.npz")),
    ("npz a link to /dev/zero", lambda w: replace_with_link(w / "m.npz", "/dev/zero")),
    ("npz zip bomb (40 MB in)", _bomb),
    (
        "npy header of 300000000 values",
        lambda w: npz_with(w / "m.npz", {"class_0.npy": npy_header((300_000_000,)), "class_1.npy": npy_header((20, 108))}, False),
    ),
    (
        "npy of pickled objects",
        lambda w: npz_with(w / "m.npz", {"class_0.npy": npy_header((20, 108), "|O") + b"\x80\x04N.", "class_1.npy": b""}),
    ),
    ("npz with no members", lambda w: npz_with(w / "m.npz", {})),
    ("npz views of NaN", lambda w: _nan_views(w)),
]


def _nan_views(w: Path) -> None:
    import numpy as np

    z = dict(np.load(w / "m.npz"))
    np.savez(w / "m.npz", **{k: np.full_like(v, np.nan) if v.dtype.kind == "f" else v for k, v in z.items()})


def _views_shape_kept(work: Path, out: str, err: str) -> str | None:
    shapes = facts(out).get("shapes", {})
    bad = {k: s for k, s in shapes.items() if len(s) != 2 or s[1] != 108}
    return f"saved views of the wrong shape: {bad}" if bad else None


CONFIG_CODE = """
from pointcog.memory import MemoryConfig
MemoryConfig({kw})
print("accepted")
"""


def memory_cases() -> list[Case]:
    """load on every edit; add_views of 108-long views to a memory of another length; MemoryConfig values."""
    cases = [
        Case("memory", f"load: {n}", code=LOAD_CODE, setup=_memory_setup(e), check=refused("a damaged memory"), needs="memory")
        for n, e in MEMORY_EDITS
    ]
    cases += [
        Case("memory", "load: as saved", code=LOAD_CODE, setup=_memory_setup(), check=_loaded_whole, needs="memory"),
        Case(
            "memory",
            "load: views 5 long, descriptor_length 5 (consistent)",
            code=LOAD_CODE,
            setup=_memory_setup(_short_views),
            check=printed('"dim": 5'),
            needs="memory",
        ),
        Case(
            "memory",
            "add 108-long views to a memory of 5",
            code=ADD_CODE,
            setup=_memory_setup(_short_views),
            check=_views_shape_kept,
            needs="memory",
        ),
        Case(
            "memory", "add 108-long views to a memory of 108", code=ADD_CODE, setup=_memory_setup(), check=_views_shape_kept, needs="memory"
        ),
    ]
    for kw in (
        "novelty_k=0",
        "novelty_k=-1",
        "novelty_k=2.5",
        "novelty_k=True",
        "novelty_factor=-1",
        "novelty_factor=0",
        "novelty_factor=float('nan')",
        "novelty_quantile=1.5",
        "novelty_quantile=-0.5",
        "nu=0",
        "nu=1.5",
        "mode='zzz'",
        "transform='zzz'",
        "tau_r=float('inf')",
    ):
        cases.append(Case("memory", f"MemoryConfig({kw})", code=CONFIG_CODE.format(kw=kw), check=refused(kw)))
    return cases


# --------------------------------------------------------------------------- command-line options
def cli_cases(root: Path) -> list[Case]:
    """Bad option values; an --out that is a file, under a file, in /proc, read-only or full."""
    far = str(root / "scenes" / "far.yaml")
    ds = ("dataset", "--scenes", "1", "--views", "1", "--sampler", "mannequin", "--quiet", "--out", "WORK/o")
    run = ("run", far, "--boxes", "truth", "--views", "4", "--out", "WORK/o")
    bad: list[tuple[str, tuple[str, ...]]] = [
        ("render --seed -1", ("render", far, "--out", "WORK/o", "--seed", "-1")),
        ("render --seed abc", ("render", far, "--out", "WORK/o", "--seed", "abc")),
        ("render --seed 10**30", ("render", far, "--out", "WORK/o", "--seed", "1" + "0" * 30)),
        ("render --profile bogus", ("render", far, "--out", "WORK/o", "--profile", "bogus")),
        ("render a missing scene", ("render", "WORK/none.yaml", "--out", "WORK/o")),
        ("render without --out", ("render", far)),
        ("dataset --workers 0", (*ds, "--workers", "0")),
        ("dataset --workers -4", (*ds, "--workers", "-4")),
        ("dataset --workers two", (*ds, "--workers", "two")),
        ("dataset --scenes 0", (*ds[:2], "0", *ds[3:])),
        ("dataset --scenes -1", (*ds[:2], "-1", *ds[3:])),
        ("dataset --scenes 10**12", (*ds[:2], "1000000000000", *ds[3:])),
        ("dataset --views 0", (*ds[:3], "--views", "0", *ds[5:])),
        ("dataset --views -2", (*ds[:3], "--views", "-2", *ds[5:])),
        ("dataset --views 10**9", (*ds[:3], "--views", "1000000000", *ds[5:])),
        ("dataset --shard-scenes 0", (*ds, "--shard-scenes", "0")),
        ("dataset --shard-scenes -1", (*ds, "--shard-scenes", "-1")),
        ("dataset --seed -1", (*ds, "--seed", "-1")),
        ("dataset --seed 2**70", (*ds, "--seed", str(2**70))),
        ("dataset --bands bogus", (*ds, "--bands", "bogus")),
        ("dataset --bands empty", (*ds, "--bands", "")),
        ("dataset --bands ,,", (*ds, "--bands", ",,")),
        ("dataset --from-scenes missing", ("dataset", "--from-scenes", "WORK/none", "--out", "WORK/o", "--quiet")),
        ("dataset --from-scenes --seeds a,b", ("dataset", "--from-scenes", far, "--seeds", "a,b", "--out", "WORK/o", "--quiet")),
        ("dataset --from-scenes --seeds -1", ("dataset", "--from-scenes", far, "--seeds", "-1", "--out", "WORK/o", "--quiet")),
        ("dataset --scenes and --from-scenes", (*ds, "--from-scenes", far)),
        ("dataset without --out", ("dataset", "--scenes", "1")),
        ("dataset --resume of nothing", (*ds, "--resume")),
        ("dataset verify without a folder", ("dataset", "verify")),
        ("dataset verify two folders", ("dataset", "verify", "WORK", "WORK")),
        ("dataset bogus action", ("dataset", "bogus", "WORK")),
        ("run --episodes 0", (*run, "--episodes", "0")),
        ("run --episodes -1", (*run, "--episodes", "-1")),
        ("run --views 0", (*run[:5], "0", *run[6:])),
        ("run --views -3", (*run[:5], "-3", *run[6:])),
        ("run --seed -1", (*run, "--seed", "-1")),
        ("run --memory missing", (*run, "--memory", "WORK/none.json")),
        ("run --memory a folder", (*run, "--memory", "WORK")),
        ("run an empty folder of scenes", ("run", "WORK/empty", "--out", "WORK/o")),
        ("run a missing scene", ("run", "WORK/none.yaml", "--out", "WORK/o")),
        ("bench --frames 0", ("bench", "--only", "render", "--frames", "0")),
        ("bench --frames -5", ("bench", "--only", "render", "--frames", "-5")),
        ("bench --cores -1", ("bench", "--only", "render", "--frames", "1", "--cores", "-1")),
        ("bench --env-resets -1", ("bench", "--only", "env", "--env-resets", "-1")),
        ("bench --dataset-scenes 0", ("bench", "--only", "dataset", "--dataset-scenes", "0")),
        ("eval direction --data missing", ("eval", "direction", "--data", "WORK/none")),
        ("eval direction without --data", ("eval", "direction")),
        ("eval direction --method bogus", ("eval", "direction", "--data", "WORK/none", "--method", "bogus")),
        ("eval direction --limit -1", ("eval", "direction", "--data", "WORK/none", "--limit", "-1")),
        ("eval recognition --suite -1", ("eval", "recognition", "--suite", "-1", "--cache", "")),
        ("eval recognition --suite 0", ("eval", "recognition", "--suite", "0", "--cache", "")),
        ("eval recognition --views 0", ("eval", "recognition", "--suite", "1", "--views", "0", "--cache", "")),
        ("an unknown command", ("frobnicate",)),
        ("no command", ()),
        ("check-scene with no file", ("check-scene",)),
    ]
    cases = []
    for name, argv in bad:

        def setup(work: Path, fix: Path) -> None:
            (work / "empty").mkdir()

        check = VALID_OPTIONS.get(name, refused())
        cases.append(Case("cli", name, argv=argv, setup=setup, check=check, after_error=_no_partial_out, timeout=60))
    for what, argv in (("render", ("render", far, "--out", "WORK/o")), ("dataset", ds), ("run", run)):
        cases += _out_cases(what, argv)
    return cases


# odd but valid: a seed of any size seeds NumPy; an empty --bands is the default; --resume of nothing starts afresh
VALID_OPTIONS: dict[str, Check] = {
    "render --seed 10**30": files_whole("o/rgb.png", "o/truth.json"),
    "dataset --seed 2**70": files_whole("o/dataset.json", "o/manifest.sha256"),
    "dataset --bands empty": files_whole("o/dataset.json", "o/manifest.sha256"),
    "dataset --resume of nothing": files_whole("o/dataset.json", "o/manifest.sha256"),
}


def _no_partial_out(work: Path, out: str, err: str) -> str | None:
    """After a refused command line, the output folder holds no half-written frame or temporary."""
    o = work / "o"
    if not o.is_dir():
        return None
    temps = [p.name for p in o.rglob("*") if ".tmp" in p.name]
    return f"temporaries left: {temps}" if temps else None


def _mount(options: str) -> Setup:
    def setup(work: Path, fix: Path) -> None:
        mnt = work / "mnt"
        mnt.mkdir()
        done = subprocess.run(["mount", "-t", "tmpfs", "-o", options, "tmpfs", str(mnt)], capture_output=True, text=True, check=False)
        if done.returncode != 0:
            raise Skip(f"cannot mount a tmpfs: {done.stderr.strip()}")

    return setup


class Skip(Exception):
    """A case that cannot be set up here (no mount); not counted."""


def _out_cases(what: str, argv: tuple[str, ...]) -> list[Case]:
    def at(target: str) -> tuple[str, ...]:
        return tuple(target if a == "WORK/o" else a for a in argv)

    def file_kept(work: Path, out: str, err: str) -> str | None:
        return None if (work / "f").read_text() == "mine" else "the file given as --out was changed"

    make_file: Setup = lambda w, f: write(w / "f", "mine")  # noqa: E731
    return [
        Case("cli", f"{what} --out a file", argv=at("WORK/f"), setup=make_file, check=refused(), after_error=file_kept, timeout=60),
        Case(
            "cli", f"{what} --out under a file", argv=at("WORK/f/sub"), setup=make_file, check=refused(), after_error=file_kept, timeout=60
        ),
        Case("cli", f"{what} --out in /proc", argv=at("/proc/pointcog-out"), check=refused(), timeout=60),
        Case(
            "cli",
            f"{what} --out on a read-only file system",
            argv=at("WORK/mnt/o"),
            setup=_mount("ro,size=64k"),
            check=refused(),
            timeout=60,
            needs="mount",
        ),
        Case(
            "cli",
            f"{what} --out on a full disk",
            argv=at("WORK/mnt/o"),
            setup=_mount("size=64k"),
            check=refused("a full disk as if the output were written"),
            after_error=_no_half_files("mnt/o"),
            timeout=60,
            needs="mount",
        ),
    ]


def _no_half_files(folder: str) -> Check:
    def check(work: Path, out: str, err: str) -> str | None:
        o = work / folder
        if not o.is_dir():
            return None
        temps = [p.name for p in o.rglob("*") if ".tmp" in p.name or p.name.startswith(".")]
        return f"temporaries left: {temps}" if temps else None

    return check


# --------------------------------------------------------------------------- envs and actions
ENV_HEAD = """
import json, sys
import numpy as np
import gymnasium as gym
import sim.envs  # noqa
ids = {{"learn": "pointcog/PointAndLearn-v0", "direction": "pointcog/PointingDirection-v0"}}
kw = {{"learn": {{"n_rounds": 1}}, "direction": {{"max_steps": 2}}}}
env = gym.make(ids["{which}"], width=64, height=48, **kw["{which}"]).unwrapped
"""
STEP_CODE = (
    ENV_HEAD
    + """
env.reset(seed=3)
obs, reward, terminated, truncated, info = env.step({action})
print(json.dumps({{"stepped": True, "reward": float(reward)}}))
"""
)
BEFORE_RESET_CODE = (
    ENV_HEAD
    + """
obs, reward, terminated, truncated, info = env.step({action})
print(json.dumps({{"stepped": True, "reward": float(reward)}}))
"""
)
AFTER_END_CODE = (
    ENV_HEAD
    + """
env.reset(seed=3)
_, _, terminated, _, _ = env.step(np.array({action}))
assert terminated
_, reward, _, _, _ = env.step(np.array({action}))
print(json.dumps({{"stepped_after_end": True, "reward": float(reward)}}))
"""
)
MAKE_CODE = """
import json
import gymnasium as gym
import sim.envs  # noqa
env = gym.make("{env_id}", {kw})
env.reset(seed=1)
print(json.dumps({{"made": True}}))
"""
RESET_CODE = (
    ENV_HEAD
    + """
env.reset(seed={seed})
print(json.dumps({{"reset": True}}))
"""
)
FORK_CODE = """
import json
import numpy as np
import gymnasium as gym
import sim.envs  # noqa
first = gym.make("pointcog/PointingDirection-v0", width=64, height=48)
first.reset(seed=1)  # the parent renders
venv = gym.vector.AsyncVectorEnv([lambda: gym.make("pointcog/PointingDirection-v0", width=64, height=48)] * 2, context="fork")
venv.reset(seed=1)
print(json.dumps({"vector_reset": True}))
"""
GOOD_ACTIONS = {"learn": "[2, 2, 1]", "direction": "[0, 0, 0, 0, 1.0]"}
BAD_ACTIONS = {
    "learn": [
        '["2", "2", "0"]',
        "[True, True, False]",
        "np.array([True, False, True])",
        "np.array([2 + 1j, 2, 0])",
        "[2, 2j, 0]",
        '"220"',
        'np.array(["2", "2", "0"])',
        "[2, 2]",
        "[2, 2, 0, 0]",
        "[9, 9, 9]",
        "[-1, 0, 0]",
        "[float('nan'), 0, 0]",
        "None",
        "{'a': 1}",
        "[2.5, 2, 0]",
        "[10**30, 0, 0]",
    ],
    "direction": [
        '["0", "0", "0", "0", "1"]',
        "[False, True, False, False, True]",
        "np.zeros(5, dtype=bool)",
        "np.array([0, 0, 0, 0, 1j])",
        '"00001"',
        "[0, 0, 0, 0, np.bool_(True)]",
        "[0, 0, 0, 1]",
        "[0] * 6",
        "[float('nan')] * 5",
        "[float('inf'), 0, 0, 0, 1]",
        "None",
        "[1e300, 0, 0, 0, 1]",
    ],
}


def _stepped_ok(action_is_bad: bool) -> Check:
    def check(work: Path, out: str, err: str) -> str | None:
        if not facts(out).get("stepped"):
            return "no step taken"
        return f"accepted the action (reward {facts(out).get('reward')})" if action_is_bad else None

    return check


ENV_ERRORS = ("ValueError", "TypeError", "RuntimeError", "gymnasium.error.Error")


def env_cases() -> list[Case]:
    """Actions of wrong types and shapes, a step before reset and after the end, bad constructor values."""
    cases = []
    for which in ("learn", "direction"):
        for action in BAD_ACTIONS[which]:
            code = STEP_CODE.format(which=which, action=action)
            cases.append(Case("env", f"{which}: step({action})", code=code, check=_stepped_ok(True)))
        good = GOOD_ACTIONS[which]
        cases.append(
            Case("env", f"{which}: step({good}) (valid)", code=STEP_CODE.format(which=which, action=good), check=_stepped_ok(False))
        )
        cases.append(
            Case("env", f"{which}: step before reset", code=BEFORE_RESET_CODE.format(which=which, action=good), check=_stepped_ok(True))
        )
        cases.append(
            Case(
                "env",
                f"{which}: step after terminated",
                code=AFTER_END_CODE.format(which=which, action=good),
                check=refused("a step after the end"),
            )
        )
        for seed in ("-1", "'a'", "1.5"):
            code = RESET_CODE.format(which=which, seed=seed)
            cases.append(Case("env", f"{which}: reset(seed={seed})", code=code, check=refused(f"seed {seed}")))
        big = RESET_CODE.format(which=which, seed="2**70")  # any whole number >= 0 seeds NumPy
        cases.append(Case("env", f"{which}: reset(seed=2**70)", code=big, check=fact_true("reset")))
        nested = f"[{good}]"  # flattened by design (sim.envs.base.numeric_action)
        code = STEP_CODE.format(which=which, action=nested)
        cases.append(Case("env", f"{which}: step({nested}) (nested)", code=code, check=_stepped_ok(False)))
    for env_id, kw, must in [
        ("pointcog/PointAndLearn-v0", "n_distractors=10**6", True),
        ("pointcog/PointAndLearn-v0", "n_distractors=-3", True),
        ("pointcog/PointAndLearn-v0", "n_distractors=2.5", True),
        ("pointcog/PointAndLearn-v0", "n_distractors='2'", True),
        ("pointcog/PointAndLearn-v0", "n_distractors=True", True),
        ("pointcog/PointAndLearn-v0", "n_distractors=2, width=64, height=48", False),
        ("pointcog/PointAndLearn-v0", "n_rounds=0", True),
        ("pointcog/PointAndLearn-v0", "n_rounds=-1", True),
        ("pointcog/PointAndLearn-v0", "width=0, height=48", True),
        ("pointcog/PointAndLearn-v0", "width=100000, height=100000", True),
        ("pointcog/PointingDirection-v0", "max_steps=0", True),
        ("pointcog/PointingDirection-v0", "max_steps=-1", True),
        ("pointcog/PointingDirection-v0", "width=-64, height=48", True),
        ("pointcog/PointingDirection-v0", "width=64.5, height=48", True),
        ("pointcog/PointingDirection-v0", "render_mode='bogus'", True),
        ("pointcog/PointingDirection-v0", "levels=0", True),
        ("pointcog/PointingDirection-v0", "levels=-5", True),
        ("pointcog/PointingDirection-v0", "width=64, height=48", False),
    ]:
        code = MAKE_CODE.format(env_id=env_id, kw=kw)
        check = refused(kw) if must else fact_true("made")
        cases.append(Case("env", f"make {env_id.split('/')[1]}({kw})", code=code, check=check, timeout=60))
    cases.append(
        Case(
            "env",
            "async vector env, fork after rendering",
            code=FORK_CODE,
            check=fact_true("vector_reset"),
            timeout=60,
            worker_traceback_ok=True,
        )
    )
    return cases


# --------------------------------------------------------------------------- run outputs and interruption
RUN_ARGS = "'--boxes', 'truth', '--views', '4'"
SIGINT_RUN_CODE = """
import json, os, signal, subprocess, sys, time
from pathlib import Path
out = Path(WORK) / "o"
cmd = [sys.executable, "-m", "sim.cli", "run", ROOT + "/scenes/far.yaml", "--episodes", "6", {args}, "--out", str(out)]
log = open(Path(WORK) / "driver.err", "w+")
p = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=log, text=True)
deadline = time.time() + 40
while time.time() < deadline and not (out / "episodes" / "001.json").exists() and p.poll() is None:
    time.sleep(0.1)
time.sleep(0.3)
p.send_signal(signal.{sig})
p.wait(timeout=40)
log.seek(0)
sys.stderr.write(log.read())
print(json.dumps({{"rc": p.returncode}}))
"""


def _partial_summary(work: Path, out: str, err: str) -> str | None:
    """After Ctrl-C, summary.json says partial and counts the episode files there are."""
    o = work / "o"
    if not (o / "summary.json").is_file():
        return "no summary.json after Ctrl-C"
    summary = json.loads((o / "summary.json").read_text())
    episodes = sorted((o / "episodes").glob("*.json"))
    if summary.get("partial") is not True:
        return f"summary.json has partial={summary.get('partial')!r}"
    if summary.get("episodes") != len(episodes):
        return f"summary counts {summary.get('episodes')} episodes, {len(episodes)} files"
    if not (o / "memory.json").is_file():
        return "no memory.json after Ctrl-C"
    return None


def _run_consistent(work: Path, out: str, err: str) -> str | None:
    """summary.json counts exactly the episode files beside it and is not partial."""
    o = work / "o"
    try:
        summary = json.loads((o / "summary.json").read_text())
    except (OSError, ValueError):
        return "no readable summary.json"
    episodes = sorted(p.name for p in (o / "episodes").glob("*.json"))
    if summary.get("episodes") != len(episodes):
        return f"summary counts {summary.get('episodes')} episodes beside {len(episodes)} episode files ({', '.join(episodes)})"
    if summary.get("partial"):
        return "a finished run marked partial"
    return None


def _learned_nothing(work: Path, out: str, err: str) -> str | None:
    """The target is out of view: nothing may be learned from another object."""
    why = _run_consistent(work, out, err)
    if why:
        return why
    summary = json.loads((work / "o" / "summary.json").read_text())
    classes = summary.get("memory", {}).get("classes", [])
    record = json.loads((work / "o" / "episodes" / "001.json").read_text())
    learned = record.get("decision", {}).get("learned_as")
    return f"learned {learned!r} from an object that was not pointed at (memory {classes})" if learned or classes else None


def _stale_run(work: Path, fix: Path) -> None:
    """An earlier, longer run's files in the --out folder."""
    o = work / "o"
    (o / "episodes").mkdir(parents=True)
    for i in range(1, 6):
        write(o / "episodes" / f"{i:03d}.json", json.dumps({"episode": i, "stale": True}))
    write(o / "episodes" / "005_overlay.png", b"png")
    write(o / "summary.json", json.dumps({"episodes": 5, "stale": True}))


def run_cases(root: Path) -> list[Case]:
    far = str(root / "scenes" / "far.yaml")
    base = ("run", far, "--boxes", "truth", "--views", "4", "--out", "WORK/o")
    short_mem = _memory_setup(_short_views)
    return [
        Case("run", "run far.yaml", argv=base, check=_run_consistent, timeout=90),
        Case("run", "run into an earlier, longer run's folder", argv=base, setup=_stale_run, check=_run_consistent, timeout=90),
        Case(
            "run",
            "run --episodes 2 --json: stdout is the summary",
            argv=(*base, "--episodes", "2", "--json"),
            check=_json_stdout,
            timeout=120,
        ),
        Case(
            "run",
            "run close.yaml (target out of view)",
            argv=("run", str(root / "scenes" / "close.yaml"), *base[2:]),
            check=_learned_nothing,
            timeout=90,
        ),
        Case(
            "run",
            "run --memory of another descriptor length",
            argv=(*base, "--memory", "WORK/m.json"),
            setup=short_mem,
            check=refused(),
            timeout=90,
            needs="memory",
        ),
        Case(
            "run",
            "run --memory truncated",
            argv=(*base, "--memory", "WORK/m.json"),
            setup=_memory_setup(lambda w: truncate(w / "m.json")),
            check=refused(),
            timeout=90,
            needs="memory",
        ),
        Case(
            "run",
            "run --memory a FIFO",
            argv=(*base, "--memory", "WORK/m.json"),
            setup=lambda w, f: os.mkfifo(w / "m.json"),
            check=refused(),
            timeout=90,
        ),
        Case(
            "run",
            "run --memory as saved",
            argv=(*base, "--memory", "WORK/m.json"),
            setup=_memory_setup(),
            check=_run_consistent,
            timeout=90,
            needs="memory",
        ),
        Case(
            "run",
            "run a folder with one bad scene",
            argv=("run", "WORK/s", *base[2:]),
            setup=_session_with_bad,
            check=refused(),
            timeout=90,
        ),
        Case(
            "run",
            "Ctrl-C during run",
            code=SIGINT_RUN_CODE.format(args=RUN_ARGS, sig="SIGINT"),
            check=_partial_summary,
            after_error=_partial_summary,
            timeout=120,
        ),
    ]


def _json_stdout(work: Path, out: str, err: str) -> str | None:
    try:
        summary = json.loads(out)
    except ValueError:
        return "--json printed something that is not one JSON document"
    return None if summary.get("episodes") == 2 else f"summary counts {summary.get('episodes')} episodes, not 2"


def _session_with_bad(work: Path, fix: Path) -> None:
    s = work / "s"
    s.mkdir()
    shutil.copy(fix.parent / "root_scenes" / "far.yaml", s / "a.yaml")
    write(s / "b.yaml", "seed: [\n")


# --------------------------------------------------------------------------- signals and workers
DATASET_SIGNAL_CODE = """
import json, os, signal, subprocess, sys, time
from pathlib import Path

def children(pid):
    out = []
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                st = open(f"/proc/{{d}}/stat").read()
            except OSError:
                continue
            if int(st.rsplit(")", 1)[1].split()[1]) == pid:
                out.append(int(d))
    return out

def alive(pid):
    try:
        return open(f"/proc/{{pid}}/stat").read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False

out = Path(WORK) / "d"
cmd = [sys.executable, "-m", "sim.cli", "dataset", "--scenes", "{scenes}", "--views", "1", "--workers", "2", "--seed", "3",
       "--sampler", "mannequin", "--shard-scenes", "2", "--quiet", "--out", str(out)]
log = open(Path(WORK) / "driver.err", "w+")
p = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=log, text=True)
workers = []
deadline = time.time() + 60
while time.time() < deadline and len(workers) < 2 and p.poll() is None:
    time.sleep(0.2)
    workers = [c for c in children(p.pid) if alive(c)]
time.sleep({delay})
p.send_signal(signal.{sig})
p.wait(timeout=60)
deadline = time.time() + 15
while time.time() < deadline and any(alive(w) for w in workers):
    time.sleep(0.2)
orphans = [w for w in workers if alive(w)]
for w in orphans:
    os.kill(w, signal.SIGKILL)
log.seek(0)
sys.stderr.write(log.read())
facts = {{"rc": p.returncode, "workers": len(workers), "orphans": len(orphans)}}
if {resume}:
    v = subprocess.run([sys.executable, "-m", "sim.cli", "dataset", "verify", str(out)], capture_output=True, text=True)
    facts["verify_after_kill"] = v.returncode
    r = subprocess.run(cmd + ["--resume"], capture_output=True, text=True, timeout=240)
    sys.stderr.write(r.stderr)
    v = subprocess.run([sys.executable, "-m", "sim.cli", "dataset", "verify", str(out)], capture_output=True, text=True)
    facts["resumed"] = r.returncode
    facts["verify_after_resume"] = v.returncode
print(json.dumps(facts))
"""


def _no_orphans(resume: bool) -> Check:
    def check(work: Path, out: str, err: str) -> str | None:
        got = facts(out)
        if got.get("workers", 0) < 2:
            return f"the driver never had two live workers: {got}"
        if got.get("orphans"):
            return f"{got['orphans']} worker(s) outlived the driver"
        if resume and got.get("verify_after_kill") == 0 and got.get("rc") not in (0, None):
            return "verify passed a half-written dataset"
        if resume and (got.get("resumed") != 0 or got.get("verify_after_resume") != 0):
            return f"--resume did not give a dataset that verifies: {got}"
        return None

    return check


LOCK_CODE = """
import json, subprocess, sys, time
from pathlib import Path
out = Path(WORK) / "d"
cmd = [sys.executable, "-m", "sim.cli", "dataset", "--scenes", "8", "--views", "1", "--seed", "3", "--sampler", "mannequin",
       "--shard-scenes", "2", "--quiet", "--out", str(out)]
log = open(Path(WORK) / "first.err", "w+")
first = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=log, text=True)
deadline = time.time() + 60
while time.time() < deadline and not (out / "shards").is_dir():
    time.sleep(0.05)
second = subprocess.run(cmd + ["--resume"], capture_output=True, text=True, timeout=120)
sys.stderr.write(second.stderr)
first.wait(timeout=120)
log.seek(0)
sys.stderr.write(log.read())
v = subprocess.run([sys.executable, "-m", "sim.cli", "dataset", "verify", str(out)], capture_output=True, text=True)
print(json.dumps({"second": second.returncode, "first": first.returncode, "verify": v.returncode}))
"""


def _second_refused(work: Path, out: str, err: str) -> str | None:
    got = facts(out)
    if got.get("first") == 0 and got.get("second") == 0:
        return "two writers on one dataset folder were both let through"
    return None if got.get("verify") == 0 else f"the dataset does not verify after two writers: {got}"


SIGINT_CMD_CODE = """
import json, signal, subprocess, sys, time
cmd = [sys.executable, "-m", "sim.cli", {argv}]
log = open(WORK + "/command.err", "w+")
p = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=log, text=True, cwd=WORK)
time.sleep({delay})
p.send_signal(signal.SIGINT)
p.wait(timeout=60)
log.seek(0)
se = log.read()
sys.stderr.write(se)
print(json.dumps({{"rc": p.returncode, "stderr": se[-300:]}}))
"""


def _interrupted_cleanly(work: Path, out: str, err: str) -> str | None:
    got = facts(out)
    # 130 (or death by SIGINT once the interpreter is shutting down) after Ctrl-C; 0-2 if it had already finished
    return None if got.get("rc") in (0, 1, 2, 130, -2) else f"exit {got.get('rc')} after Ctrl-C"


def signal_cases(root: Path) -> list[Case]:
    cases = []
    for sig, resume in (("SIGKILL", False), ("SIGTERM", False), ("SIGINT", False), ("SIGKILL", True)):
        scenes = 12 if resume else 60
        code = DATASET_SIGNAL_CODE.format(scenes=scenes, sig=sig, delay=1.5, resume=resume)
        name = f"{sig} of dataset --workers 2" + (", then verify and --resume" if resume else "")
        cases.append(Case("signals", name, code=code, check=_no_orphans(resume), timeout=300 if resume else 120))
    cases.append(Case("signals", "two dataset writers on one folder", code=LOCK_CODE, check=_second_refused, timeout=240))
    far = str(root / "scenes" / "far.yaml")
    for what, argv, delay in [
        ("render", f"'render', {far!r}, '--out', 'o'", 1.0),
        ("check-scene of an alias bomb", "'check-scene', 'bomb.yaml'", 1.0),
        ("dataset verify", "'dataset', 'verify', 'd'", 1.2),
        ("eval direction", "'eval', 'direction', '--data', 'd', '--method', 'finger+'", 2.0),
    ]:
        code = SIGINT_CMD_CODE.format(argv=argv, delay=delay)

        def setup(work: Path, fix: Path) -> None:
            write(work / "bomb.yaml", alias_bomb(14))
            if (fix / "data").is_dir():
                shutil.copytree(fix / "data", work / "d")

        cases.append(
            Case(
                "signals",
                f"Ctrl-C of {what}",
                code=code,
                setup=setup,
                check=_interrupted_cleanly,
                after_error=_interrupted_cleanly,
                timeout=90,
            )
        )
    return cases


# --------------------------------------------------------------------------- the catalogue
def catalogue(root: Path) -> list[Case]:
    """Every case, in category order."""
    cases = scene_field_cases(root) + scene_text_cases(root) + scene_path_cases(root) + scene_render_cases(root)
    cases += dataset_cases() + memory_cases() + cli_cases(root) + env_cases() + run_cases(root) + signal_cases(root)
    return cases


FIXTURE_DATA = ("dataset", "--scenes", "2", "--views", "1", "--sampler", "mannequin", "--seed", "4", "--quiet", "--out", "FIX/data")
FIXTURE_MEMORY = """
import numpy as np
from pointcog.memory import MemoryConfig, ObjectsMemory
rng = np.random.default_rng(0)
m = ObjectsMemory(MemoryConfig.ours())
m.learn(rng.random((20, 108)), "a")
m.learn(rng.random((20, 108)) + 2.0, "b")
m.save(FIX + "/mem/m")
"""


# --------------------------------------------------------------------------- the child side
def child_main(spec: dict[str, Any]) -> int:
    """Run one case in this (child) process and return its exit status. A snippet's exception of the
    project's own error class, or a ValueError/TypeError/RuntimeError the project's code raised itself, is a
    clean error (one line, exit 2); any other exception is a traceback (exit 1)."""
    root = spec["root"]
    if spec["argv"] is not None:
        from sim.cli import main

        sys.argv = ["pointcog", *spec["argv"]]
        try:
            return int(main(list(spec["argv"])) or 0)
        except SystemExit as exc:
            return exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
    ns = {"ROOT": root, "WORK": spec["work"], "FIX": spec["fix"], "__name__": "__case__"}
    try:
        exec(compile(spec["code"], "<case>", "exec"), ns)
    except SystemExit as exc:
        return exc.code if isinstance(exc.code, int) else 0
    except BaseException as exc:  # noqa: BLE001 - the classification itself
        if _deliberate(exc, root, tuple(spec["errors"])):
            print(f"error: {type(exc).__name__}: {str(exc)[:500]}", file=sys.stderr)
            return 2
        traceback.print_exc()
        return 1
    return 0


def _deliberate(exc: BaseException, root: str, builtin: tuple[str, ...]) -> bool:
    """The project's own error class, or a builtin error named in ``builtin`` raised by a raise statement in the
    project's code (not by numpy or the interpreter deep inside a call)."""
    if not isinstance(exc, Exception):
        return False
    for klass in type(exc).__mro__:
        mod = klass.__module__ or ""
        if mod.split(".")[0] in ("sim", "pointcog") and klass.__name__.endswith("Error"):
            return True
    name = type(exc).__name__
    qual = f"{type(exc).__module__}.{name}"
    if name not in builtin and qual not in builtin and not any(f"{k.__module__}.{k.__name__}" in builtin for k in type(exc).__mro__):
        return False
    tb = exc.__traceback__
    last = None
    while tb is not None:
        last = tb
        tb = tb.tb_next
    if last is None:
        return False
    filename = last.tb_frame.f_code.co_filename
    if not filename.startswith(os.path.join(root, "")) and "/site-packages/gymnasium/" not in filename:
        return False
    import linecache

    return linecache.getline(filename, last.tb_lineno).strip().startswith("raise")


def _enter_child(spec: dict[str, Any], out_path: str, err_path: str) -> None:
    """In the freshly forked child: own process group, memory limit, work folder, output files."""
    os.setsid()
    resource.setrlimit(resource.RLIMIT_AS, (spec["mem"], spec["mem"]))
    os.chdir(spec["work"])
    fd_in = os.open(os.devnull, os.O_RDONLY)
    fd_out = os.open(out_path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
    fd_err = os.open(err_path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
    for fd, target in ((fd_in, 0), (fd_out, 1), (fd_err, 2)):
        os.dup2(fd, target)
        os.close(fd)
    signal.signal(signal.SIGINT, signal.default_int_handler)


def _wait(pid: int, timeout: float) -> tuple[int | None, int | None, bool, float]:
    """Wait for a forked child up to ``timeout``; kill its process group on timeout. (rc, signal, timed out, s)."""
    t0 = time.monotonic()
    timed_out = False
    while True:
        done, status = os.waitpid(pid, os.WNOHANG)
        if done:
            break
        if time.monotonic() - t0 > timeout:
            timed_out = True
            _kill_group(pid)
            _, status = os.waitpid(pid, 0)
            break
        time.sleep(0.01)
    seconds = time.monotonic() - t0
    _kill_group(pid)  # whatever the case left running
    if os.WIFSIGNALED(status):
        return None, os.WTERMSIG(status), timed_out, seconds
    return os.WEXITSTATUS(status), None, timed_out, seconds


def _kill_group(pgid: int) -> None:
    try:
        os.killpg(pgid, signal.SIGKILL)
    except (ProcessLookupError, PermissionError):
        pass


def serve() -> None:
    """The warm interpreter: import the code under test once, then fork one child per case read from stdin."""
    for name in ("numpy", "yaml", "sim.cli", "pointcog.memory", "pointcog.data", "gymnasium"):
        try:
            __import__(name)
        except Exception:  # noqa: BLE001 - an old checkout may lack one
            pass
    for line in sys.stdin:
        spec = json.loads(line)
        out_path, err_path = spec["work"] + ".out", spec["work"] + ".err"
        sys.stdout.flush()
        sys.stderr.flush()
        pid = os.fork()
        if pid == 0:
            code = 1
            try:
                _enter_child(spec, out_path, err_path)
                code = child_main(spec)
            except BaseException:  # noqa: BLE001 - never return into the server loop
                traceback.print_exc()
            finally:
                try:
                    sys.stdout.flush()
                    sys.stderr.flush()
                finally:
                    os._exit(code if isinstance(code, int) and 0 <= code < 256 else 1)
        rc, sig, timed_out, seconds = _wait(pid, spec["timeout"])
        print(json.dumps({"rc": rc, "signal": sig, "timed_out": timed_out, "seconds": seconds}), flush=True)


# --------------------------------------------------------------------------- the driver side
@dataclass
class Runner:
    """Runs case specs in children of a warm interpreter (or, ``fresh``, a new interpreter each) for one root."""

    root: Path
    fresh: bool = False
    proc: subprocess.Popen[str] | None = None
    lock: threading.Lock = field(default_factory=threading.Lock)

    def env(self) -> dict[str, str]:
        env = dict(os.environ)
        env["PYTHONPATH"] = str(self.root) + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
        env.setdefault("PYOPENGL_PLATFORM", "egl")
        env["PYTHONDONTWRITEBYTECODE"] = "1"
        return env

    def start(self) -> None:
        if not self.fresh:
            cmd = [sys.executable, str(HERE), "--serve"]
            self.proc = subprocess.Popen(cmd, stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, env=self.env(), cwd=str(self.root))

    def stop(self) -> None:
        if self.proc is not None:
            assert self.proc.stdin is not None
            self.proc.stdin.close()
            self.proc.wait(timeout=30)
            self.proc = None

    def run(self, spec: dict[str, Any]) -> Reply:
        if self.fresh:
            return self._run_fresh(spec)
        assert self.proc is not None and self.proc.stdin is not None and self.proc.stdout is not None
        self.proc.stdin.write(json.dumps(spec) + "\n")
        self.proc.stdin.flush()
        line = self.proc.stdout.readline()
        if not line:  # the warm interpreter itself died: start a new one, count the case as a crash
            self.proc.wait()
            self.start()
            return Reply(None, signal.SIGKILL, False, 0.0, "", "the harness's warm interpreter died")
        got = json.loads(line)
        return self._with_output(spec, Reply(got["rc"], got["signal"], got["timed_out"], got["seconds"]))

    def _run_fresh(self, spec: dict[str, Any]) -> Reply:
        out_path, err_path = spec["work"] + ".out", spec["work"] + ".err"
        t0 = time.monotonic()
        with open(out_path, "w") as out, open(err_path, "w") as err:
            p = subprocess.Popen(
                [sys.executable, str(HERE), "--child", json.dumps(spec)],
                stdout=out,
                stderr=err,
                stdin=subprocess.DEVNULL,
                cwd=spec["work"],
                env=self.env(),
                start_new_session=True,
                preexec_fn=lambda: resource.setrlimit(resource.RLIMIT_AS, (spec["mem"], spec["mem"])),
            )
            timed_out = False
            try:
                p.wait(timeout=spec["timeout"])
            except subprocess.TimeoutExpired:
                timed_out = True
                _kill_group(p.pid)
                p.wait()
            _kill_group(p.pid)
        rc, sig = (p.returncode, None) if p.returncode >= 0 else (None, -p.returncode)
        return self._with_output(spec, Reply(rc, sig, timed_out, time.monotonic() - t0))

    @staticmethod
    def _with_output(spec: dict[str, Any], reply: Reply) -> Reply:
        def tail(path: str) -> str:
            try:
                data = Path(path).read_bytes()
            except OSError:
                return ""
            return data[-200_000:].decode("utf-8", "replace")

        return replace(reply, stdout=tail(spec["work"] + ".out"), stderr=tail(spec["work"] + ".err"))


def classify(case: Case, reply: Reply, work: Path) -> tuple[str, str]:
    """(outcome, detail) of one case's end."""
    out, err = reply.stdout, reply.stderr
    if reply.timed_out:
        return "hang", f"no answer in {case.timeout:.0f} s"
    deliberate = reply.rc == 2 and err.rstrip().splitlines()[-1:] and err.rstrip().splitlines()[-1].startswith("error: ")
    last = [line for line in err.strip().splitlines() if line.strip()][-1:]
    if last and last[0].startswith("subprocess.TimeoutExpired"):
        return "hang", "a command the case started did not end: " + last[0][:240]
    if "Traceback (most recent call last)" in err and not (case.worker_traceback_ok and deliberate):
        return "traceback", (last[0] if last else "")[:300]
    if reply.signal is not None:
        return "traceback", f"killed by signal {reply.signal} ({signal.Signals(reply.signal).name})"
    if reply.rc != 0:
        message = next((line for line in (err + "\n" + out).splitlines() if line.strip()), "")
        if not message:
            return "traceback", f"exit {reply.rc} with no message"
        why = case.after_error(work, out, err) if case.after_error else None
        return ("silent loss", why) if why else ("clean error", message.strip()[:300])
    why = case.check(work, out, err) if case.check else None
    return ("silent loss", why) if why else ("worked", "")


def spec_of(case: Case, root: Path, work: Path, fix: Path, timeout_scale: float) -> dict[str, Any]:
    def sub(a: str) -> str:
        return a.replace("WORK", str(work)).replace("FIX", str(fix))

    errors = ENV_ERRORS if case.category == "env" else DEFAULT_CHILD_ERRORS
    return {
        "root": str(root),
        "work": str(work),
        "fix": str(fix),
        "argv": [sub(a) for a in case.argv] if case.code == "" else None,
        "code": case.code,
        "errors": list(errors),
        "timeout": case.timeout * timeout_scale,
        "mem": MEMORY_LIMIT,
    }


def _unmount(work: Path) -> None:
    mnt = work / "mnt"
    if mnt.is_dir():
        subprocess.run(["umount", str(mnt)], capture_output=True, check=False)


def _rmtree(path: Path) -> None:
    def onerror(func: Any, p: str, exc: Any) -> None:
        try:
            os.chmod(p, stat.S_IRWXU)
            func(p)
        except OSError:
            pass

    shutil.rmtree(path, onerror=onerror)


def run_case(case: Case, runner: Runner, scratch: Path, fix: Path, index: int, timeout_scale: float) -> Outcome | None:
    """Set up, run and classify one case in a fresh folder (None: skipped here)."""
    work = scratch / f"case{index:04d}"
    work.mkdir()
    try:
        if case.needs in ("data", "memory") and not (fix / ("data" if case.needs == "data" else "mem/m.json")).exists():
            pass  # the fixture could not be made with this code: the case runs against what is there
        if case.setup is not None:
            try:
                case.setup(work, fix)
            except Skip:
                return None
        reply = runner.run(spec_of(case, runner.root, work, fix, timeout_scale))
        outcome, detail = classify(case, reply, work)
        return Outcome(case.category, case.name, outcome, detail, reply.rc, round(reply.seconds, 2))
    finally:
        _unmount(work)
        _rmtree(work)
        for suffix in (".out", ".err"):
            Path(str(work) + suffix).unlink(missing_ok=True)


def make_fixtures(runner: Runner, fix: Path, root: Path) -> dict[str, str]:
    """A small dataset and a small memory made by the code under test; scenes copied for the run cases."""
    (fix / "mem").mkdir(parents=True)
    shutil.copytree(root / "scenes", fix.parent / "root_scenes")
    made = {}
    for name, case in (
        ("data", Case("fixture", "data", argv=FIXTURE_DATA, timeout=120)),
        ("memory", Case("fixture", "memory", code=FIXTURE_MEMORY, timeout=60)),
    ):
        work = fix.parent / f"fixture_{name}"
        work.mkdir()
        reply = runner.run(spec_of(case, root, work, fix, 1.0))
        made[name] = "made" if reply.rc == 0 else f"failed: {reply.stderr.strip()[-300:]}"
    return made


def table(outcomes: list[Outcome]) -> str:
    """Per category: cases tried and how many ended each way."""
    head = f"| category | tried | {' | '.join(OUTCOMES)} |"
    rows = [head, "| --- " * (len(OUTCOMES) + 2) + "|"]
    for category in (*CATEGORIES, "all"):
        got = [o for o in outcomes if category in ("all", o.category)]
        if not got:
            continue
        counts = Counter(o.outcome for o in got)
        name = f"**{category}**" if category == "all" else category
        rows.append(f"| {name} | {len(got)} | " + " | ".join(str(counts.get(k, 0)) for k in OUTCOMES) + " |")
    return "\n".join(rows)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--root", default=str(HERE.parent.parent), help="the checkout whose code is tried (default: this one)")
    ap.add_argument("--only", action="append", choices=CATEGORIES, help="only these categories (repeatable)")
    ap.add_argument("--name", default=None, help="only cases whose name contains this text")
    ap.add_argument("--json", default=None, metavar="FILE", help="write every case's outcome here ('-': stdout)")
    ap.add_argument("--jobs", type=int, default=1, help="cases run at once (default 1)")
    ap.add_argument("--fresh", action="store_true", help="a new interpreter per case instead of a fork of a warm one")
    ap.add_argument("--timeout-scale", type=float, default=1.0, help="multiply every case's timeout (a slow machine)")
    ap.add_argument("--list", action="store_true", help="list the cases and exit")
    ap.add_argument("--serve", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--child", default=None, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.serve:
        serve()
        return 0
    if args.child is not None:
        spec = json.loads(args.child)
        os.chdir(spec["work"])
        return child_main(spec)
    if args.jobs < 1:
        ap.error(f"--jobs {args.jobs}: give at least 1")
    root = Path(args.root).resolve()
    cases = [c for c in catalogue(root) if (not args.only or c.category in args.only) and (args.name is None or args.name in c.name)]
    if args.list:
        for c in cases:
            print(f"{c.category:8s} {c.name}")
        print(f"{len(cases)} cases")
        return 0
    outcomes = run_all(cases, root, args.jobs, args.fresh, args.timeout_scale)
    print(table(outcomes))
    bad = [o for o in outcomes if o.outcome not in ACCEPTABLE]
    for o in bad:
        print(f"  {o.outcome:11s} {o.category:8s} {o.name}: {o.detail}", file=sys.stderr)
    if args.json:
        doc = {"root": str(root), "cases": [o.__dict__ for o in outcomes], "table": table(outcomes)}
        text = json.dumps(doc, indent=1)
        if args.json == "-":
            print(text)
        else:
            Path(args.json).write_text(text + "\n")
    return 1 if bad else 0


def run_all(cases: list[Case], root: Path, jobs: int, fresh: bool, timeout_scale: float) -> list[Outcome]:
    """Run the cases with ``jobs`` runners, each with its own warm interpreter; outcomes in catalogue order."""
    scratch = Path(tempfile.mkdtemp(prefix="pointcog-faulty-"))
    runners = [Runner(root, fresh) for _ in range(jobs)]
    for r in runners:
        r.start()
    fix = scratch / "fixtures"
    try:
        made = make_fixtures(runners[0], fix, root)
        for name, state in made.items():
            if state != "made":
                print(f"fixture {name} {state}", file=sys.stderr)
        free: list[Runner] = list(runners)
        lock = threading.Lock()

        def one(item: tuple[int, Case]) -> Outcome | None:
            with lock:
                runner = free.pop()
            try:
                result = run_case(item[1], runner, scratch, fix, item[0], timeout_scale)
            finally:
                with lock:
                    free.append(runner)
            if result is not None:
                print(f"[{item[0] + 1}/{len(cases)}] {result.outcome:11s} {result.category}: {result.name}", file=sys.stderr, flush=True)
            return result

        with ThreadPoolExecutor(max_workers=jobs) as pool:
            results = list(pool.map(one, enumerate(cases)))
    finally:
        for r in runners:
            r.stop()
        _rmtree(scratch)
    return [r for r in results if r is not None]


if __name__ == "__main__":
    sys.exit(main())
