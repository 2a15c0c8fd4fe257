#!/usr/bin/env bash
# Builds the libFuzzer targets with clang (ASan + UBSan) in build-fuzz/ and runs
# each for a bounded time (default 120 s), seeded from assimp-testmodels, a
# small generated cache and small generated PNGs. Crashes land in
# build-fuzz/findings/.
#   bash scripts/run_fuzzers.sh [SECONDS_PER_TARGET]
set -euo pipefail
cd "$(dirname "$0")/.."
seconds="${1:-120}"
bash scripts/setup.sh >/dev/null
CC=clang CXX=clang++ cmake -S . -B build-fuzz -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
  -DDMASK_BUILD_FUZZERS=ON -DDMASK_BUILD_TESTS=OFF -DDMASK_BUILD_BENCH=OFF >/dev/null
cmake --build build-fuzz --target mesh_import_fuzzer cache_reader_fuzzer mask_decode_fuzzer dmask

seeds=build-fuzz/seeds
rm -rf "$seeds"
mkdir -p "$seeds/mesh" "$seeds/cache" "$seeds/mask" build-fuzz/findings
# Mesh seeds: the format byte (index into the fuzzer's list) then the file.
index=0
for extension in obj ply stl off gltf glb fbx dae 3ds; do
  find /usr/share/assimp/models -iname "*.${extension}" -size -64k 2>/dev/null | head -n 20 |
    while read -r file; do
      { printf "\\x$(printf %02x $index)"; cat "$file"; } > "$seeds/mesh/$(basename "$file").seed"
    done
  index=$((index + 1))
done
# Cache seeds: a small real cache.
tmp=$(mktemp -d)
printf 'v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\nf 1 2 4\nf 1 3 4\nf 2 3 4\n' > "$tmp/t.obj"
build-fuzz/cli/dmask precompute "$tmp/t.obj" --cache "$seeds/cache/small.dmask" --size 8 \
  --azimuth-bins 3 --elevation-bins 2 >/dev/null
rm -rf "$tmp"
# Mask seeds: small grey PNGs, one per row filter, and a colour one.
python3 - "$seeds/mask" <<'PYTHON'
import struct, sys, zlib
def chunk(kind, data):
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))
def png(width, height, colour, rows):
    header = struct.pack(">IIBBBBB", width, height, 8, colour, 0, 0, 0)
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", header) +
            chunk(b"IDAT", zlib.compress(rows)) + chunk(b"IEND", b""))
for f in range(5):
    rows = b"".join(bytes([f]) + bytes((x * y * 37) % 256 for x in range(17)) for y in range(9))
    open(f"{sys.argv[1]}/grey_filter{f}.png", "wb").write(png(17, 9, 0, rows))
rows = b"".join(b"\0" + bytes(3 * 12) for y in range(5))
open(f"{sys.argv[1]}/colour.png", "wb").write(png(12, 5, 2, rows))
PYTHON

export ASAN_OPTIONS=detect_leaks=0:allocator_may_return_null=1
for target in mesh_import_fuzzer cache_reader_fuzzer mask_decode_fuzzer; do
  corpus="build-fuzz/corpus/$target"
  mkdir -p "$corpus"
  seed_dir="$seeds/mesh"
  [[ $target == cache_reader_fuzzer ]] && seed_dir="$seeds/cache"
  [[ $target == mask_decode_fuzzer ]] && seed_dir="$seeds/mask"
  echo "== $target for ${seconds}s"
  build-fuzz/tests/fuzz/$target "$corpus" "$seed_dir" -max_total_time="$seconds" -timeout=10 \
    -fork=1 -ignore_ooms=1 -ignore_crashes=1 -ignore_timeouts=1 \
    -rss_limit_mb=4096 -artifact_prefix="build-fuzz/findings/$target-" -print_final_stats=1 \
    2>&1 | grep -E "^(stat::|==[0-9]+==ERROR|SUMMARY|Done|INFO: fuzzed for)|crash-|timeout-|oom-|#[0-9]+: cov" | tail -n 12 || true
done
echo "findings:"; ls build-fuzz/findings || true
