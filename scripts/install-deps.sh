#!/usr/bin/env bash
# Installs every Debian 12 package that kincal's build, tests, benchmarks and demo need.
# Non-interactive; does nothing when everything is already installed.
set -euo pipefail

packages=(
  build-essential cmake make pkg-config git
  libeigen3-dev
  libboost-dev libboost-program-options-dev
  nlohmann-json3-dev
  libhdf5-dev hdf5-tools
  libnlopt-dev libnlopt-cxx-dev
  libceres-dev
  libssl-dev
  doctest-dev
  liborocos-kdl-dev
  libbenchmark-dev
  python3-h5py python3-numpy python3-scipy
  python3-jsonschema
  libmatio-dev python3-matplotlib chromium
  octave
)
# --slurm: also a single-node Slurm and munge, for `make test-slurm` (not needed by `make test`).
if [ "${1:-}" = "--slurm" ]; then
  packages+=(slurm-wlm munge)
fi
# `install-deps.sh fuzz` (make fuzz): also clang and its libFuzzer/sanitizer runtime.
if [ "${1:-}" = fuzz ]; then
  packages+=(clang-14 libclang-rt-14-dev)
fi

missing=()
for p in "${packages[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

if [ ${#missing[@]} -eq 0 ]; then
  exit 0
fi

echo "install-deps: installing ${missing[*]}" >&2
sudo=""
if [ "$(id -u)" -ne 0 ]; then
  sudo="sudo"
fi
export DEBIAN_FRONTEND=noninteractive
$sudo apt-get update -q
$sudo apt-get install -y -q --no-install-recommends "${missing[@]}"
