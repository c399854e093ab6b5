"""An older revision's version of one module, imported beside the working tree's (for before/after benchmarks)."""

from __future__ import annotations

import importlib.util
import subprocess
import sys
import tempfile
from pathlib import Path
from types import ModuleType

REPO = Path(__file__).resolve().parent.parent


def module_at(rev: str, relpath: str) -> ModuleType:
    """``relpath`` (e.g. "pointcog/detect.py") as of git revision ``rev``, imported as "<stem>_baseline"."""
    src = subprocess.run(["git", "-C", str(REPO), "show", f"{rev}:{relpath}"], check=True, capture_output=True, text=True).stdout
    name = f"{Path(relpath).stem}_baseline"
    path = Path(tempfile.mkdtemp()) / f"{name}.py"
    path.write_text(src)
    spec = importlib.util.spec_from_file_location(name, path)
    mod = importlib.util.module_from_spec(spec)  # type: ignore[arg-type]
    sys.modules[name] = mod  # dataclasses look their module up there
    spec.loader.exec_module(mod)  # type: ignore[union-attr]
    return mod
