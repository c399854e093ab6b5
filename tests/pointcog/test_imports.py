"""No import cycles between the modules of pointcog and sim (module-level imports: those inside functions are
deliberate lazy imports), and pointcog never imports sim."""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _modules() -> dict[str, Path]:
    return {_module_name(p): p for pkg in ("pointcog", "sim") for p in (ROOT / pkg).rglob("*.py")}


def _top_level_imports(path: Path) -> set[str]:
    deps: set[str] = set()
    for node in ast.parse(path.read_text()).body:
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            continue  # annotations only
        nodes = [node, *ast.walk(node)] if isinstance(node, (ast.Try, ast.If)) else [node]
        for n in nodes:
            if isinstance(n, ast.Import):
                deps |= {a.name for a in n.names}
            elif isinstance(n, ast.ImportFrom) and n.module and n.level == 0:
                deps |= {n.module} | {f"{n.module}.{a.name}" for a in n.names}
    return deps


def import_graph() -> dict[str, set[str]]:
    mods = _modules()
    return {name: {d for d in _top_level_imports(p) if d in mods and d != name} for name, p in mods.items()}


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components with more than one module (Tarjan, iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []
    for root in sorted(graph):
        if root in index:
            continue
        work = [(root, iter(sorted(graph[root])))]
        index[root] = low[root] = len(index)
        stack.append(root)
        on_stack.add(root)
        while work:
            v, children = work[-1]
            w = next(children, None)
            if w is not None:
                if w not in index:
                    index[w] = low[w] = len(index)
                    stack.append(w)
                    on_stack.add(w)
                    work.append((w, iter(sorted(graph[w]))))
                elif w in on_stack:
                    low[v] = min(low[v], index[w])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[v])
            if low[v] == index[v]:
                comp = []
                while True:
                    x = stack.pop()
                    on_stack.discard(x)
                    comp.append(x)
                    if x == v:
                        break
                if len(comp) > 1:
                    found.append(sorted(comp))
    return found


def test_the_cycle_finder_finds_a_cycle() -> None:
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert cycles({"a": {"b"}, "b": set()}) == []


def test_no_import_cycles() -> None:
    graph = import_graph()
    assert len(graph) > 60 and "sim.loop.episode" in graph
    assert cycles(graph) == []


def test_pointcog_never_imports_sim_at_module_level() -> None:
    graph = import_graph()
    assert {
        m: sorted(d for d in deps if d.split(".")[0] == "sim")
        for m, deps in graph.items()
        if m.split(".")[0] == "pointcog" and any(d.split(".")[0] == "sim" for d in deps)
    } == {}


def test_the_command_line_starts_without_heavy_imports() -> None:
    """``pointcog`` imports sim.cli before its main() can catch Ctrl-C: that import loads no numpy (nor
    package metadata), so a Ctrl-C during start-up falls in the commands' own imports, inside main()'s handler,
    and prints one line instead of a traceback."""
    import subprocess
    import sys

    code = (
        "import sys, sim.cli; heavy = ('numpy', 'importlib.metadata', 'open3d', 'cv2', 'pybullet', 'onnxruntime'); "
        "print(','.join(m for m in heavy if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""
    import pointcog
    import sim

    assert pointcog.Ray.__module__ == "pointcog.types" and sim.__version__ == pointcog.__version__
