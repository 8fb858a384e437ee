#!/usr/bin/env bash
# Installs Tessera's Debian 12 packages (needs root: run as root or with sudo available) and builds it
# in ./build (Release). Safe to run again; later runs only rebuild what changed.
# --test: also what the test suite uses beyond the build: chromium (the report is loaded in a headless
# browser), slurm-wlm + munge (tests/slurm/slurm_sweep.sh starts a single-node Slurm on localhost), and
# what the Vulkan capture tests run (lavapipe, vkcube under Xvfb, GFXReconstruct, glslang).
set -euo pipefail
cd "$(dirname "$0")/.."
# --fuzz: also clang and its libFuzzer runtime, for fuzz/ (scripts/fuzz.sh); CI does not need them.
test_packages=()
fuzz=0
for arg in "$@"; do
  case "$arg" in
    --test) test_packages=(chromium slurm-wlm munge
                           mesa-vulkan-drivers vulkan-tools xvfb xauth gfxreconstruct spirv-tools glslang-tools) ;;
    --fuzz) fuzz=1 ;;
    *) echo "setup.sh: unknown option '$arg' (--test, --fuzz)" >&2; exit 2 ;;
  esac
done
packages=(cmake g++ make
  libglm-dev libtinygltf-dev libopenexr-dev libembree-dev libtbb-dev nlohmann-json3-dev libcli11-dev
  libtomlplusplus-dev libstb-dev libgtest-dev libbenchmark-dev zlib1g-dev libopenvdb-dev libboost-dev libboost-iostreams-dev
  libegl-dev libgl-dev libegl-mesa0 libgl1-mesa-dri  # these four build glref, the llvmpipe reference
  libvulkan-dev spirv-headers  # the Vulkan capture layer (capture/) and the SPIR-V interpreter (spirv/)
  ${test_packages[@]+"${test_packages[@]}"})
# libboost-dev, libboost-iostreams-dev: Debian 12's libopenvdb-dev and its FindOpenVDB.cmake need them without
# depending on them (configuring also prints a harmless warning about Imath's missing Python module).
[ $fuzz -eq 1 ] && packages+=(clang-14 libclang-rt-14-dev)
missing=()
for p in "${packages[@]}"; do dpkg -s "$p" >/dev/null 2>&1 || missing+=("$p"); done
if [ ${#missing[@]} -gt 0 ]; then
  sudo_cmd=""
  [ "$(id -u)" -ne 0 ] && sudo_cmd="sudo"
  $sudo_cmd apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo_cmd apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi
cmake -S . -B build -DCMAKE_BUILD_TYPE=Release
cmake --build build -j"$(nproc)"
