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
