#!/usr/bin/env bash
# The test suite under AddressSanitizer + UndefinedBehaviorSanitizer, and the concurrency tests
# under ThreadSanitizer (CMakePresets.json: asan, tsan; both -O1, which halves the build time
# of -O3 and is what the sanitizers are designed for). Run from the repository root.
set -euo pipefail
cd "$(dirname "$0")/.."

cmake --preset asan >/dev/null
cmake --build build-asan -j2
# Sanitized code runs several times slower (the incremental engine about ten times), so the
# load test runs shorter, and the long numerical checks, which repeat on big maps what the
# shorter engine tests already take through every code path, are left to the normal build.
long_numerical='ThousandRandomPatches|ReplayedLidarScans|ShippedMapAccuracy|RandomMapAccuracy'
long_numerical+='|FloatAgreesWithDouble|SimulatedGain'
# ASan keeps freed memory resident in a quarantine of 256 MB by default, which the load test's
# check that a warm server's memory stays put would read as growth: 64 MB keeps it below the
# check's 200 MB and still catches uses of recently freed memory.
FCMI_LOAD_SECONDS=10 FCMI_LOAD_CLIENTS=8 FCMI_LOAD_SIDE=400 \
  ASAN_OPTIONS=detect_leaks=1:quarantine_size_mb=64 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
  ctest --test-dir build-asan --output-on-failure -j2 -E "bench_smoke|${long_numerical}"

# gRPC from Debian is not built with TSan, and handing calls between its threads looks like
# races to TSan, so the thread checks leave the network out: the engine's concurrency (the
# thread pool, determinism across thread counts, updates queued while a pass runs) and the
# server's own (writers, readers, creations and deletions racing the compute thread on the
# real registry, scheduler and store).
cmake --preset tsan >/dev/null
cmake --build build-tsan -j2 --target core_tests registry_tests
TSAN_OPTIONS=halt_on_error=1 ctest --test-dir build-tsan --output-on-failure -j2 \
  -R 'ThreadPool|MapState\.UpdatesSubmitted|IdenticalForAnyThreadCount|RegistryConcurrency|ComputeScheduler'
