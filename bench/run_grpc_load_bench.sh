#!/usr/bin/env bash
# gRPC load benchmark (bench/RESULTS.md): serves the default cache on
# loopback and drives GetDMasks and Retrieve at 1, 8 and 64 concurrent
# callers, client and server on the same machine.
#   bash bench/run_grpc_load_bench.sh [SECONDS_PER_RUN] [CALLS_PER_RUN]
#   bash bench/run_grpc_load_bench.sh soak [SECONDS]   (GetDMasks, 8 callers, default 600 s)
set -euo pipefail
cd "$(dirname "$0")/.."
soak=0
if [[ ${1:-} == soak ]]; then
  soak=1
  shift
fi
seconds="${1:-10}"
calls="${2:-1000000}"
bash scripts/setup.sh >/dev/null
mkdir -p bench/out
cache=bench/out/default.dmask
[[ -f $cache ]] || build/cli/dmask precompute --cache "$cache" --jobs 2 >/dev/null
[[ -f $cache.index ]] || build/cli/dmask index build --cache "$cache" >/dev/null
build/cli/dmask serve --cache "$cache" --listen 127.0.0.1:0 --json > bench/out/serve.json &
server=$!
trap 'kill -TERM $server 2>/dev/null || true' EXIT
for _ in $(seq 100); do [[ -s bench/out/serve.json ]] && break; sleep 0.1; done
port=$(/usr/bin/python3 -c 'import json; print(json.load(open("bench/out/serve.json"))["port"])')
if ((soak)); then
  build/bench/dmask_grpc_load_bench --server "127.0.0.1:$port" --server-pid "$server" \
    --rpc get-dmasks --callers 8 --seconds "${1:-600}" --calls 1000000000 \
    --json-out bench/out/grpc_soak.json
  exit 0
fi
for rpc in get-dmasks retrieve; do
  build/bench/dmask_grpc_load_bench --server "127.0.0.1:$port" --server-pid "$server" --rpc "$rpc" \
    --callers 1,8,64 --seconds "$seconds" --calls "$calls" --cache "$cache" \
    --json-out "bench/out/grpc_$rpc.json"
done
