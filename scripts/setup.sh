#!/usr/bin/env bash
# Installs the Debian packages dmask needs (only those missing, so it is quick
# when all are there) and builds it in build/ (Release).
# Usage: bash scripts/setup.sh [--bench]   (--bench adds what benchmarks compare against)
set -euo pipefail
cd "$(dirname "$0")/.."

# libopenblas0-openmp: Debian's libtorch calls whichever BLAS the libblas.so.3 alternative names;
# without it that is the reference BLAS, 10-70x slower for the pose networks' layers
# (bench/RESULTS.md, "BLAS").
packages=(
  build-essential cmake ninja-build pkg-config git
  libembree-dev libassimp-dev libopencv-dev libflann-dev libfaiss-dev liblz4-dev libeigen3-dev
  libgrpc++-dev protobuf-compiler-grpc libprotobuf-dev protobuf-compiler
  libtorch-dev libopenblas0-openmp libzip-dev libxxhash-dev libabsl-dev nlohmann-json3-dev
  libgtest-dev libgmock-dev libbenchmark-dev
  clang libclang-rt-14-dev clang-format clang-tidy
  sweethome3d-furniture assimp-testmodels
  python3 python3-numpy python3-grpcio python3-protobuf
)
if [[ "${1:-}" == "--bench" ]]; then
  packages+=(python3-open3d hyperfine)
fi

missing=()
for package in "${packages[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$package" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$package")
  fi
done
if ((${#missing[@]} > 0)); then
  echo "setup: installing ${missing[*]}" >&2
  sudo=""
  if [[ $(id -u) -ne 0 ]]; then sudo="sudo"; fi
  $sudo apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -q --no-install-recommends "${missing[@]}"
fi

cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build build -j"$(nproc)"
