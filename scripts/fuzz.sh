#!/usr/bin/env bash
# Builds the libFuzzer targets with clang and runs each for SECONDS (default 20) from its seed
# corpus in fuzz/corpus. Nightly-length runs: scripts/fuzz.sh 3600.
set -euo pipefail
cd "$(dirname "$0")/.."
seconds="${1:-20}"

# clang 14 with its runtime libraries (libFuzzer) from Debian.
for p in clang-14 libclang-rt-14-dev; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    as_root=()
    if [ "$(id -u)" -ne 0 ]; then as_root=(sudo); fi
    "${as_root[@]}" apt-get update -qq  # a fresh machine may have no package lists yet
    "${as_root[@]}" env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq clang-14 libclang-rt-14-dev
    break
  fi
done

CC=clang-14 CXX=clang++-14 cmake -S . -B build-fuzz -G Ninja -DFCMI_FUZZ=ON \
  -DFCMI_BUILD_TESTS=OFF -DFCMI_BUILD_BENCH=OFF -DCMAKE_BUILD_TYPE=RelWithDebInfo >/dev/null
cmake --build build-fuzz -j2 --target npy_fuzz map_image_fuzz map_yaml_fuzz requests_fuzz \
  write_ahead_log_fuzz

for target in npy map_image map_yaml requests write_ahead_log; do
  # New inputs go to a scratch copy; the checked-in corpus stays small.
  work=$(mktemp -d)
  cp -r "fuzz/corpus/${target}/." "$work/"
  echo "fuzzing ${target} for ${seconds} s"
  log=$(mktemp)
  status=0
  build-fuzz/bin/${target}_fuzz "$work" -max_total_time="$seconds" -rss_limit_mb=2048 \
    -print_final_stats=1 >"$log" 2>&1 || status=$?
  grep -E "^(stat::number_of_executed_units|stat::new_units_added|==|SUMMARY)" "$log" || true
  rm -rf "$work" "$log"
  if [ "$status" -ne 0 ]; then
    echo "fuzz target ${target} failed (status ${status})"
    exit 1
  fi
done
