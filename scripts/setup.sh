#!/usr/bin/env bash
# Installs the Debian packages dmask needs (only those missing, so it is quick
# when all are there) and builds it in build/ (Release).
# Usage: bash scripts/setup.sh [--bench] [--photos] [TARGET...]
#   --bench   also what the benchmarks compare against
#   --photos  also the desktop backgrounds whose photographs some datasets' walls show
#             (scripts/make_datasets.sh train-photos)
#   TARGET    build only these targets and what they need (the main job:
#             dmask dmask-client); default: everything, tests and benchmarks too
set -euo pipefail
cd "$(dirname "$0")/.."
bench=0
photos=0
targets=()
for arg in "$@"; do
  case "$arg" in
    --bench) bench=1 ;;
    --photos) photos=1 ;;
    -*) echo "setup: unknown option $arg (usage: setup.sh [--bench] [--photos] [TARGET...])" >&2; exit 2 ;;
    *) targets+=("$arg") ;;
  esac
done

# libopenblas0-openmp: the BLAS dmask runs with (below).
packages=(
  build-essential cmake ninja-build pkg-config git
  libembree-dev libassimp-dev libopencv-dev libflann-dev libfaiss-dev liblz4-dev libeigen3-dev
  libgrpc++-dev protobuf-compiler-grpc libprotobuf-dev protobuf-compiler
  libtorch-dev libopenblas0-openmp libzip-dev libxxhash-dev libdeflate-dev libabsl-dev nlohmann-json3-dev
  libgtest-dev libgmock-dev libbenchmark-dev
  clang libclang-rt-14-dev clang-format clang-tidy
  sweethome3d-furniture assimp-testmodels
  python3 python3-numpy python3-grpcio python3-protobuf
)
if ((bench)); then
  packages+=(python3-open3d hyperfine)
fi
if ((photos)); then  # CC-BY-4.0, CC-BY-SA-4.0, CC0-1.0 and GPL-2+ (each package's copyright file)
  packages+=(lomiri-wallpapers-16.04 lomiri-wallpapers-20.04 mate-backgrounds plasma-workspace-wallpapers)
fi

sudo=""
if [[ $(id -u) -ne 0 ]]; then sudo="sudo"; fi
missing=()
for package in "${packages[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$package" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$package")
  fi
done
if ((${#missing[@]} > 0)); then
  echo "setup: installing ${missing[*]}" >&2
  $sudo apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -q --no-install-recommends "${missing[@]}"
fi

# The BLAS: Debian's libtorch calls whichever library the libblas.so.3 and
# liblapack.so.3 alternatives name. dmask runs with OpenBLAS's OpenMP build:
# the reference BLAS is 10-70x slower for the pose networks' layers
# (bench/RESULTS.md, "BLAS"), and libtorch's threads are OpenMP threads, so
# its thread count bounds the BLAS's too. Set explicitly, since in auto mode
# another BLAS installed first (OpenBLAS's pthread build, BLIS, ATLAS) would
# win by priority; the tests hold with others too (bench/RESULTS.md, "Tests on
# any machine"), the figures in bench/RESULTS.md were measured with this one.
multiarch=$(gcc -print-multiarch)
blas_dir="/usr/lib/$multiarch/openblas-openmp"
for library in libblas.so.3 liblapack.so.3; do
  if [[ $(readlink -f "/usr/lib/$multiarch/$library") != "$blas_dir/$library" ]]; then
    echo "setup: $library: $blas_dir/$library (was $(readlink -f "/usr/lib/$multiarch/$library"))" >&2
    $sudo update-alternatives --set "$library-$multiarch" "$blas_dir/$library" >/dev/null
  fi
done

cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build build -j"$(nproc)" ${targets[@]:+--target "${targets[@]}"}

# What the binaries load, as the dynamic loader resolves it here (with this
# environment's LD_LIBRARY_PATH and LD_PRELOAD).
loaded=$(ldd build/cli/dmask | awk '$1 == "libblas.so.3" { print $3 }')
if [[ $(readlink -f "$loaded") != "$blas_dir/libblas.so.3" ]]; then
  echo "setup: build/cli/dmask loads libblas.so.3 from ${loaded:-nowhere}" \
    "($(readlink -f "$loaded")), not $blas_dir/libblas.so.3" >&2
  exit 1
fi
