#!/usr/bin/env bash
# Installs every build, test and benchmark dependency of voxlens from Debian 12 packages.
set -euo pipefail
SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends \
  build-essential cmake ninja-build ccache pkg-config git \
  libopenvdb-dev libopenvdb-tools libtbb-dev libblosc-dev libboost-iostreams-dev zlib1g-dev \
  libgdcm-dev libgdcm-tools libvtk9-dev libnifti2-dev libzip-dev \
  libgtest-dev libgmock-dev libbenchmark-dev libcli11-dev nlohmann-json3-dev libpng-dev \
  libembree-dev libhwy-dev libglfw3-dev libimgui-dev libstb-dev libgl-dev xvfb xauth mesa-utils libgl1-mesa-dri \
  clang-14 clang libclang-rt-14-dev llvm-14 \
  python3-dev pybind11-dev python3-pybind11 python3-numpy python3-pytest python3-pil \
  libboost-dev libturbojpeg0-dev chromium python3-websocket \
  libopenmpi-dev openmpi-bin paraview-dev \
  >/dev/null
