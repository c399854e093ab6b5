"""The shipped ONNX models: where they are, their manifest, checks, and onnxruntime sessions.

``assets/models/manifest.json`` lists every model with its file, sha256 and size,
and records the dataset and training commands, seeds, training time and the figures
measured on the held-out set. :func:`session` checks a model against the manifest
before it opens it: a missing, truncated or altered file raises :class:`ModelError`
naming the file and the command that rebuilds it. Set ``POINTCOG_MODELS`` to use
another folder of models (with its own manifest).
"""

from __future__ import annotations

import json
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from pointcog.data import sha256_file
from pointcog.errors import PointcogError
from pointcog.resources import asset_path

MANIFEST = "manifest.json"
#: Model name -> (file, the command that rebuilds it).
MODELS: dict[str, tuple[str, str]] = {
    "human": ("human.onnx", "pointcog train detector --data DIR --out assets/models"),
    "hand": ("hand.onnx", "pointcog train detector --data DIR --out assets/models"),
    "gesture": ("gesture.onnx", "pointcog train gesture --data DIR --out assets/models"),
    "direction": ("direction.onnx", "pointcog train direction --data DIR[,DIR...] --out assets/models"),
    "hand_refine": ("hand_refine.onnx", "pointcog train refiner --data DIR --out assets/models"),
    "human_refine": ("human_refine.onnx", "pointcog train refiner --kind human --data DIR --out assets/models"),
    "hand_refine_rgbd": ("hand_refine_rgbd.onnx", "pointcog train refiner --depth --data DIR --out assets/models"),
    "human_refine_rgbd": ("human_refine_rgbd.onnx", "pointcog train refiner --kind human --depth --data DIR --out assets/models"),
}


class ModelError(PointcogError, RuntimeError):
    """A model file is missing, corrupt or does not match the manifest; names the file and how to rebuild it."""

    def __init__(self, file: str | Path, problem: str, rebuild: str = "") -> None:
        self.file = str(file)
        self.problem = problem
        hint = f"; rebuild it with `{rebuild}` (see {MANIFEST} for the exact commands)" if rebuild else ""
        super().__init__(f"{self.file}: {problem}{hint}")


def models_dir(path: str | Path | None = None) -> Path:
    if path is not None:
        return Path(path)
    env = os.environ.get("POINTCOG_MODELS")
    if env:
        return Path(env)
    return asset_path("models")


def load_manifest(path: str | Path | None = None) -> dict[str, Any]:
    p = models_dir(path) / MANIFEST
    try:
        data = json.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError as exc:
        raise ModelError(p, "missing model manifest", "pointcog train detector|gesture --data DIR --out assets/models") from exc
    except (OSError, ValueError) as exc:
        raise ModelError(p, f"unreadable model manifest: {exc}") from exc
    if not isinstance(data, dict) or not isinstance(data.get("models"), dict):
        raise ModelError(p, "not a model manifest (no 'models' table)")
    return data


def check(name: str, path: str | Path | None = None) -> Path:
    """Path of model ``name`` after checking it exists and matches the manifest's size and sha256."""
    if name not in MODELS:
        raise KeyError(f"unknown model {name!r} (known: {', '.join(MODELS)})")
    d = models_dir(path)
    fname, rebuild = MODELS[name]
    manifest = load_manifest(d)
    entry = manifest["models"].get(name)
    file = d / (entry.get("file", fname) if isinstance(entry, dict) else fname)
    if not file.is_file():
        raise ModelError(file, "missing model file", rebuild)
    if not isinstance(entry, dict):
        raise ModelError(d / MANIFEST, f"no entry for model {name!r}", rebuild)
    size = file.stat().st_size
    if "bytes" in entry and size != int(entry["bytes"]):
        raise ModelError(file, f"size {size} bytes differs from the manifest's {entry['bytes']} (truncated or replaced)", rebuild)
    digest = sha256_file(file)
    if digest != entry.get("sha256"):
        raise ModelError(
            file, f"sha256 {digest[:12]}... does not match the manifest's {str(entry.get('sha256'))[:12]}... (corrupt or replaced)", rebuild
        )
    return file


def listed(name: str, path: str | Path | None = None) -> bool:
    """Whether the manifest of the models folder lists model ``name`` (optional models, e.g. the hand refiner)."""
    try:
        return name in load_manifest(path)["models"]
    except ModelError:
        return False


class OnnxInput(Protocol):
    """One input of an ONNX session: its name and declared shape (a dimension left open is a name or None)."""

    @property
    def name(self) -> str: ...

    @property
    def shape(self) -> Sequence[int | str | None]: ...


class OnnxSession(Protocol):
    """What the stages use of an ``onnxruntime.InferenceSession`` (onnxruntime ships no type information)."""

    def get_inputs(self) -> Sequence[OnnxInput]: ...

    def run(self, output_names: list[str] | None, input_feed: dict[str, np.ndarray]) -> list[np.ndarray]: ...


def session(name: str, path: str | Path | None = None, threads: int = 1) -> OnnxSession:
    """An onnxruntime CPU session for model ``name`` (checked first), with ``threads`` intra-op threads."""
    import onnxruntime as ort

    file = check(name, path)
    opts = ort.SessionOptions()
    opts.intra_op_num_threads = max(1, int(threads))
    opts.inter_op_num_threads = 1
    opts.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
    opts.log_severity_level = 3
    try:
        return ort.InferenceSession(str(file), opts, providers=["CPUExecutionProvider"])
    except Exception as exc:  # onnxruntime raises its own exception types
        raise ModelError(file, f"onnxruntime cannot load it: {exc}", MODELS[name][1]) from exc


def entry(name: str, file: str | Path) -> dict[str, Any]:
    """A manifest entry (file name, sha256, size) for a freshly written model file."""
    p = Path(file)
    return {"file": p.name, "sha256": sha256_file(p), "bytes": p.stat().st_size}


def update_manifest(path: str | Path, updates: dict[str, Any]) -> Path:
    """Merge ``updates`` into manifest.json of folder ``path`` (created if missing); ``models`` is merged per model."""
    d = Path(path)
    p = d / MANIFEST
    data: dict[str, Any] = {"models": {}}
    if p.exists():
        try:
            data = json.loads(p.read_text(encoding="utf-8"))
        except ValueError:
            data = {"models": {}}
    for k, v in updates.items():
        if isinstance(v, dict) and isinstance(data.get(k), dict):
            data[k].update(v)
        else:
            data[k] = v
    d.mkdir(parents=True, exist_ok=True)
    p.write_text(json.dumps(data, indent=1, sort_keys=True) + "\n", encoding="utf-8")
    return p


__all__ = [
    "MANIFEST",
    "MODELS",
    "ModelError",
    "check",
    "listed",
    "entry",
    "load_manifest",
    "models_dir",
    "OnnxInput",
    "OnnxSession",
    "session",
    "update_manifest",
]
