#!/usr/bin/env bash
# Set up pointcog on a fresh Debian/Ubuntu machine: EGL/Mesa for headless
# rendering, libusb for open3d, a virtual environment in .venv, the package
# (editable) with its test tools and, where they install, the realism, ros, live and rerun extras and headless
# Chromium (the report's browser test). Safe to run again.
set -euo pipefail
cd "$(dirname "$0")/.."

need=()
for pkg in libegl1 libegl-mesa0 libgl1-mesa-dri libgl1 libusb-1.0-0; do
    dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null | grep -q "install ok installed" || need+=("$pkg")
done
if [ ${#need[@]} -gt 0 ]; then
    echo "setup: installing system packages: ${need[*]}"
    SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO="sudo"
    $SUDO apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq "${need[@]}" >/dev/null
fi

PY=${PYTHON:-python3}
if [ ! -x .venv/bin/python ]; then
    echo "setup: creating .venv with $($PY --version)"
    $PY -m venv .venv
fi
.venv/bin/python -m pip install -q --upgrade pip 2>&1 | grep -v "^WARNING: Location" || true
.venv/bin/python -m pip install -q -e ".[dev]" 2>&1 | grep -v "^WARNING: Location" || true
.venv/bin/python -c "import pointcog, sim, pyrender, pybullet, open3d, onnxruntime, gymnasium, sklearn" \
    || { echo "setup: the environment is incomplete (see the pip messages above)"; exit 1; }
# Optional extras whose tests skip without them: hf (Hugging Face datasets reads a dataset folder,
# tests/pointcog/test_data.py) and ray (dataset --backend ray, tests/sim/test_dataset.py); each where it installs.
for extra in hf:datasets ray:ray; do
    .venv/bin/python -m pip install -q -e ".[dev,${extra%%:*}]" 2>&1 | grep -v "^WARNING: Location" || true
    .venv/bin/python -c "import ${extra##*:}" 2>/dev/null || echo "setup: the ${extra%%:*} extra is not installed; its tests will skip"
done
# The realism benchmark's extra (mediapipe, pointcog eval realism); optional: where it cannot be installed
# (no wheel for this Python or machine) setup goes on and its tests skip, saying so. mediapipe 0.10.14 needs
# protobuf < 5 and onnx >= 1.19 (the train extra) needs >= 6: where onnx is installed, its protobuf is held.
hold=$(mktemp)
.venv/bin/python -c "import onnx" 2>/dev/null && .venv/bin/python -m pip freeze 2>/dev/null | grep -i "^protobuf==" > "$hold" || true
.venv/bin/python -m pip install -q -e ".[dev,realism]" -c "$hold" 2>&1 | grep -v "^WARNING: Location" || true
rm -f "$hold"
.venv/bin/python -c "import mediapipe.python.solutions.hands" 2>/dev/null \
    || echo "setup: the realism extra (mediapipe==0.10.14) is not usable (not installed, or its protobuf < 5 clashes with onnx); pointcog eval realism and its tests will skip"
# ROS 2 bags and the live view (extras ros, live: rosbags, mcap, foxglove-sdk; pure Python or abi3 wheels, no
# protobuf); where they cannot be installed setup goes on and their tests skip, saying so
.venv/bin/python -m pip install -q -e ".[dev,ros,live]" 2>&1 | grep -v "^WARNING: Location" || true
.venv/bin/python -c "import rosbags.rosbag2, mcap_ros2, foxglove" 2>/dev/null \
    || echo "setup: the ros/live extras (rosbags, mcap, foxglove-sdk) are not usable; --bag, --live, perceive and their tests will skip"
# The Rerun recording's extra (pointcog run --record); optional: where it cannot be installed its tests skip.
.venv/bin/python -m pip install -q -e ".[dev,rerun]" 2>&1 | grep -v "^WARNING: Location" || true
.venv/bin/python -c "import rerun" 2>/dev/null \
    || echo "setup: the rerun extra (rerun-sdk) is not installed; pointcog run --record and its tests will skip"
# Headless Chromium for the report's browser test (tests/sim/test_report_browser.py); optional as well.
if ! command -v chromium >/dev/null 2>&1 && ! command -v chromium-browser >/dev/null 2>&1; then
    echo "setup: installing chromium (the report's browser test)"
    SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO="sudo"
    { $SUDO apt-get update -qq && DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends chromium >/dev/null; } \
        || echo "setup: chromium could not be installed; the report's browser test will skip"
fi
echo "setup: ready (.venv)"
