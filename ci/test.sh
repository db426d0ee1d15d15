#!/usr/bin/env bash
# The project's test command (README): sets up what the tests need on a fresh
# machine, then runs the whole suite.
#  - Mesa lavapipe (software Vulkan) so the GPU tests run headless;
#  - a Python venv (.venv) with meshio and gmsh (independent readers of our
#    files) and warp-lang (reference kernels of the packing model);
#  - HEXPACK_REQUIRE_GPU=1 / HEXPACK_REQUIRE_PYTHON=1 so a missing adapter or
#    reader fails the tests instead of skipping them.
set -euo pipefail
cd "$(dirname "$0")/.."

if ! ls /usr/share/vulkan/icd.d/lvp_icd*.json >/dev/null 2>&1 || ! ldconfig -p | grep -q 'libvulkan.so.1 '; then
    echo "ci/test.sh: installing Mesa lavapipe (mesa-vulkan-drivers, libvulkan1)"
    SUDO=""
    if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
    $SUDO apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq mesa-vulkan-drivers libvulkan1 >/dev/null
fi

# Python venv with independent readers of what we write (meshio, Gmsh) and
# the Warp reference kernels of the packing model (warp-lang, CPU device).
if [ ! -x .venv/bin/python ] || ! .venv/bin/python -c 'import meshio, gmsh, warp' 2>/dev/null; then
    echo "ci/test.sh: creating .venv with meshio, gmsh and warp-lang"
    python3 -m venv .venv
    .venv/bin/pip install -q --disable-pip-version-check meshio gmsh warp-lang
fi
export HEXPACK_PYTHON="$PWD/.venv/bin/python"
export HEXPACK_REQUIRE_PYTHON="${HEXPACK_REQUIRE_PYTHON:-1}"

export HEXPACK_REQUIRE_GPU="${HEXPACK_REQUIRE_GPU:-1}"
# Mesa's window-system probes complain without a runtime dir; give them one.
if [ -z "${XDG_RUNTIME_DIR:-}" ]; then
    XDG_RUNTIME_DIR="$(mktemp -d)"
    export XDG_RUNTIME_DIR
fi

# Formatting (rustfmt.toml) where the toolchain has rustfmt.
if cargo fmt --version >/dev/null 2>&1; then
    cargo fmt --check || { echo "ci/test.sh: run 'cargo fmt' (the diff is above)"; exit 1; }
fi

cargo test --locked "$@"
