"""Where the shipped files are: :func:`asset_path`, the one place that finds them.

The repository's top-level ``assets/`` folder (``models/``, ``bodies/``, ``robots/``) is installed as the
package ``pointcog._assets`` (``package-dir`` in ``pyproject.toml``), so the same lookup works in a checkout
with an editable install, after ``pip install .`` and from a wheel: :mod:`importlib.resources` finds the
package wherever it lies. Where the package cannot be imported (a checkout on ``sys.path`` with no install
at all) the ``assets/`` folder beside the ``pointcog`` folder is used.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

#: The kinds of asset under ``assets/``.
ASSET_KINDS = ("models", "bodies", "robots")
_PACKAGE = "pointcog._assets"


def asset_root() -> Path:
    """The folder that holds ``models/``, ``bodies/`` and ``robots/`` (a real folder: onnxruntime and
    pybullet open its files by name)."""
    try:
        root = resources.files(_PACKAGE)
    except ModuleNotFoundError:  # a bare checkout on sys.path, never installed
        return Path(__file__).resolve().parent.parent / "assets"
    if not isinstance(root, Path):
        raise RuntimeError(f"{_PACKAGE} is not a folder on disk ({root!r}); install pointcog unzipped")
    return root


def asset_path(kind: str, *parts: str) -> Path:
    """``asset_path("models", "manifest.json")``: a shipped file or folder (it need not exist)."""
    if kind not in ASSET_KINDS:
        raise ValueError(f"unknown asset kind {kind!r} (one of {', '.join(ASSET_KINDS)})")
    return asset_root().joinpath(kind, *parts)


__all__ = ["ASSET_KINDS", "asset_path", "asset_root"]
