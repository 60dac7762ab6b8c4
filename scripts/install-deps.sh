#!/usr/bin/env bash
# Installs every Debian 12 package rubble needs to build, test, render and benchmark.
# Idempotent; run as root (or with sudo available).
set -euo pipefail
SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
PKGS=(
  build-essential cmake pkg-config git
  libeigen3-dev libhdf5-dev hdf5-tools libboost-graph-dev libdeflate-dev
  libvtk9-dev libosmesa6-dev
  libtomlplusplus-dev libcli11-dev nlohmann-json3-dev
  libopenmpi-dev openmpi-bin
  libgtest-dev libgmock-dev libbenchmark-dev
  libxdmf-dev
  ffmpeg python3 python3-h5py python3-numpy
  python3-dev pybind11-dev python3-pytest python3-meshio python3-pandas python3-matplotlib
  # The instrumented tree of the sanitize and fuzz checks (docs/RELIABILITY.md 7): clang with
  # its sanitizer and libFuzzer runtimes and its OpenMP library.
  clang-14 libclang-rt-14-dev libomp-14-dev
)
missing=()
for p in "${PKGS[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ "${#missing[@]}" -gt 0 ]; then
  echo "install-deps: installing ${missing[*]}"
  export DEBIAN_FRONTEND=noninteractive
  $SUDO apt-get update -qq
  $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
else
  echo "install-deps: all packages present"
fi
