"""pointcog must run on a robot without the simulator: no module of it imports ``sim``."""

from __future__ import annotations

import ast
from pathlib import Path

import pointcog


def test_pointcog_never_imports_sim():
    root = Path(pointcog.__file__).resolve().parent
    offenders = []
    for path in sorted(root.rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                names = [node.module]
            offenders += [f"{path.relative_to(root)}: {n}" for n in names if n == "sim" or n.startswith("sim.")]
    assert not offenders, offenders


def test_assets_resolve_to_a_folder_holding_the_manifest(monkeypatch, tmp_path):
    """The shipped models, rigs and URDFs are package data (``pointcog._assets``): found by one resolver."""
    from pointcog import models
    from pointcog.resources import ASSET_KINDS, asset_path

    for kind in ASSET_KINDS:
        d = asset_path(kind)
        assert d.is_dir() and any(d.iterdir()), f"{kind}: {d}"
    monkeypatch.delenv("POINTCOG_MODELS", raising=False)
    assert models.models_dir() == asset_path("models")
    assert (models.models_dir() / models.MANIFEST).is_file()
    assert set(models.load_manifest()["models"]) >= {"human", "hand", "gesture"}
    monkeypatch.setenv("POINTCOG_MODELS", str(tmp_path))  # POINTCOG_MODELS still wins
    assert models.models_dir() == tmp_path


def test_one_version_read_from_the_metadata():
    from importlib.metadata import version

    assert pointcog.__version__ == version("pointcog")
