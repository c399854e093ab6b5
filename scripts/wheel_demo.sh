#!/usr/bin/env bash
# Installable anywhere: build the sdist and the wheel (`python -m build`, the wheel from the sdist), install
# the wheel into a fresh virtual environment and run `pointcog demo` from an empty temporary folder, far from
# the checkout. The fresh environment reuses .venv's dependencies (a .pth line, no download) but not its
# editable pointcog: the wheel's own pointcog, models, body rig, URDF, shaders and scenes must do. Run after
# scripts/setup.sh (.ci/run does); fails if any step fails. KEEP=1 keeps the temporary folder.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=.venv/bin/python
tmp=$(mktemp -d "${TMPDIR:-/tmp}/pointcog-wheel.XXXXXX")
[ "${KEEP:-0}" = 1 ] && echo "wheel: keeping $tmp" || trap 'rm -rf "$tmp"' EXIT

t0=$(date +%s)
# Isolated, as a user's `python -m build` (it fetches pyproject's build requirements: .venv's setuptools may be older)
"$PY" -m build --outdir "$tmp/dist" . >"$tmp/build.log" 2>&1 \
    || { tail -40 "$tmp/build.log"; echo "wheel: python -m build failed"; exit 1; }
wheel=$(ls "$tmp"/dist/pointcog-*.whl)

"$PY" -m venv "$tmp/venv"
site=$("$tmp/venv/bin/python" -c "import sysconfig; print(sysconfig.get_path('purelib'))")
"$PY" -c "import sysconfig; print(sysconfig.get_path('purelib'))" > "$site/_pointcog_ci_deps.pth"
# The installed package, not the checkout: no PYTHONPATH, no POINTCOG_MODELS, run from an empty folder.
unset PYTHONPATH POINTCOG_MODELS
mkdir "$tmp/run" && cd "$tmp/run"
# pip checks the wheel's requirements against .venv's packages (it leaves .venv's own pointcog alone: outside this environment)
"$tmp/venv/bin/python" -m pip install -q "$wheel" > "$tmp/pip.log" 2>&1 || { grep -v "^WARNING: Location" "$tmp/pip.log"; exit 1; }
"$tmp/venv/bin/python" - "$tmp/venv" <<'PY'
import importlib.metadata as md
import sys
from pathlib import Path

import pointcog
import sim
from pointcog.models import load_manifest
from sim.resources import KINDS, resource_path

venv = Path(sys.argv[1]).resolve()
for mod in (pointcog, sim):
    assert venv in Path(mod.__file__).resolve().parents, f"{mod.__name__} comes from {mod.__file__}, not the wheel"
for kind in KINDS:
    p = resource_path(kind)
    assert venv in p.resolve().parents and p.is_dir() and any(p.iterdir()), f"{kind}: {p}"
assert pointcog.__version__ == sim.__version__ == md.version("pointcog"), (pointcog.__version__, md.version("pointcog"))
print(f"wheel: pointcog {pointcog.__version__} from {Path(pointcog.__file__).parent}, "
      f"{len(load_manifest()['models'])} models in its manifest")
PY
"$tmp/venv/bin/pointcog" --version
t1=$(date +%s)
"$tmp/venv/bin/pointcog" demo --out "$tmp/demo"
test -s "$tmp/demo/report.html" && test -s "$tmp/demo/summary.json"
echo "wheel: built, installed and ran the demo in $((t1 - t0)) s + $(( $(date +%s) - t1 )) s"
