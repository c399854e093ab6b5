"""Installable anywhere: every shipped file is package data, found by ``sim.resources.resource_path``
(scripts/wheel_demo.sh, run by .ci/run, checks the same from a wheel in a fresh environment)."""

from __future__ import annotations

import fnmatch
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]


def test_the_resolver_finds_every_kind_of_shipped_file():
    from pointcog.models import MANIFEST, MODELS, load_manifest
    from sim.resources import KINDS, resource_path

    assert set(KINDS) == {"scenes", "shaders", "models", "bodies", "robots"}
    for kind in KINDS:
        d = resource_path(kind)
        assert d.is_dir() and any(d.iterdir()), f"{kind}: {d}"
    assert (resource_path("models") / MANIFEST).is_file()
    for name in load_manifest(resource_path("models"))["models"]:
        assert resource_path("models", MODELS[name][0]).is_file(), name
    assert resource_path("bodies", "anny_anny.npz").is_file() and resource_path("bodies", "manifest.json").is_file()
    assert resource_path("robots", "turtlebot2.urdf").is_file()
    assert resource_path("shaders", "mesh.frag").is_file()
    assert resource_path("scenes", "demo.yaml").is_file()
    assert sorted(p.name for p in resource_path("scenes", "session").glob("*.yaml")) == [
        "01_learn.yaml",
        "02_recognise.yaml",
        "03_new.yaml",
    ]
    with pytest.raises(ValueError, match="unknown resource kind"):
        resource_path("textures")


def test_the_modules_use_the_resolver():
    from sim import cli
    from sim.body import rig
    from sim.resources import resource_path
    from sim.sensor import render
    from sim.world import robot

    assert robot.URDF_PATH == resource_path("robots", "turtlebot2.urdf")
    assert rig.ASSET_DIR == resource_path("bodies")
    assert render.SHADER_DIR == resource_path("shaders")
    assert cli.DEFAULT_SCENE == resource_path("scenes", "demo.yaml")
    assert cli.DEMO_SESSION == resource_path("scenes", "session")


def test_pyproject_lists_every_package_and_ships_every_asset():
    """The packages are listed by hand (two are mapped folders): a new subpackage or asset must be added."""
    tomllib = pytest.importorskip("tomllib")
    conf = tomllib.loads((REPO / "pyproject.toml").read_text(encoding="utf-8"))["tool"]["setuptools"]
    mapped = conf["package-dir"]
    assert mapped == {"pointcog._assets": "assets", "sim._scenes": "scenes"}
    found = {
        ".".join(p.parent.relative_to(REPO).parts)
        for top in ("pointcog", "sim")
        for p in (REPO / top).rglob("__init__.py")
        if "__pycache__" not in p.parts
    }
    assert set(conf["packages"]) == found | set(mapped), "pyproject.toml [tool.setuptools] packages"
    for package, folder in mapped.items():
        globs = conf["package-data"][package]
        for f in sorted((REPO / folder).rglob("*")):
            rel = f.relative_to(REPO / folder).as_posix()
            if f.is_file() and f.name != "__init__.py" and "__pycache__" not in f.parts:
                assert any(fnmatch.fnmatch(rel, g) and rel.count("/") == g.count("/") for g in globs), (
                    f"{folder}/{rel} is not package data of {package} (pyproject.toml [tool.setuptools.package-data])"
                )


def test_version_and_demo_commands(monkeypatch, capsys):
    from importlib.metadata import version

    import sim
    from sim import cli

    assert sim.__version__ == version("pointcog")
    with pytest.raises(SystemExit) as exc:
        cli.main(["--version"])
    assert exc.value.code == 0 and capsys.readouterr().out.strip() == f"pointcog {version('pointcog')}"
    seen = {}
    monkeypatch.setattr(cli, "_cmd_run", lambda args: seen.setdefault("args", args) and 0)
    assert cli.main(["demo", "--out", "somewhere"]) == 0
    run = seen["args"]
    assert (run.scenes, run.out, run.episodes, run.boxes) == (str(cli.DEMO_SESSION), "somewhere", None, "detector")
