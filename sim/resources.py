"""Every shipped file the simulator reads, found in one place: :func:`resource_path`.

``scenes`` (the repository's ``scenes/`` folder, installed as the package ``sim._scenes``) and ``shaders``
(``sim/shaders``) belong to ``sim``; ``models``, ``bodies`` and ``robots`` are the repository's ``assets/``
(``pointcog._assets``, :func:`pointcog.resources.asset_path`). Found with :mod:`importlib.resources`, so the
same call works in a checkout (editable install), after ``pip install .`` and from a wheel.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

from pointcog.resources import ASSET_KINDS, asset_path

#: Every kind of shipped file.
KINDS = ("scenes", "shaders", *ASSET_KINDS)


def _package_dir(package: str, fallback: Path) -> Path:
    try:
        root = resources.files(package)
    except ModuleNotFoundError:  # a bare checkout on sys.path, never installed
        return fallback
    if not isinstance(root, Path):
        raise RuntimeError(f"{package} is not a folder on disk ({root!r}); install pointcog unzipped")
    return root


def resource_path(kind: str, *parts: str) -> Path:
    """``resource_path("scenes", "demo.yaml")``, ``resource_path("robots", "turtlebot2.urdf")``: a shipped
    file or folder of one of :data:`KINDS` (it need not exist)."""
    if kind in ASSET_KINDS:
        return asset_path(kind, *parts)
    here = Path(__file__).resolve().parent
    if kind == "scenes":
        return _package_dir("sim._scenes", here.parent / "scenes").joinpath(*parts)
    if kind == "shaders":
        return here.joinpath("shaders", *parts)
    raise ValueError(f"unknown resource kind {kind!r} (one of {', '.join(KINDS)})")


__all__ = ["KINDS", "resource_path"]
