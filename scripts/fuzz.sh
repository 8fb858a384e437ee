#!/usr/bin/env bash
# Builds the libFuzzer targets with clang in build-fuzz (ASan + UBSan + coverage) and fuzzes one target,
# one process in fork mode (it goes on after a crash, timeout or OOM), from its seed corpus
# (fuzz/corpus/TARGET) into a scratch corpus, for SECONDS (default 600), as the recorded runs did.
# Needs `bash scripts/setup.sh --fuzz`. Crashes land in build-fuzz/artifacts/TARGET/; add each one to
# fuzz/corpus/TARGET/ (named bad_* once it is refused cleanly) with the fix.
#   bash scripts/fuzz.sh gltf|arch_toml|media_toml|cube_lut|trace|tsev [SECONDS]
set -euo pipefail
cd "$(dirname "$0")/.."
target=${1:?target: gltf, arch_toml, media_toml, cube_lut, trace or tsev}
seconds=${2:-600}
if [ ! -f build-fuzz/CMakeCache.txt ]; then
  cmake -S . -B build-fuzz -DCMAKE_BUILD_TYPE=Debug -DCMAKE_CXX_COMPILER=clang++-14 -DCMAKE_C_COMPILER=clang-14 \
        -DTESSERA_SANITIZE=ON -DTESSERA_FUZZ=ON >/dev/null
fi
cmake --build build-fuzz -j2 --target "fuzz_$target"
mkdir -p "build-fuzz/corpus/$target" "build-fuzz/artifacts/$target"
# Small inputs keep the executions fast; the parsers' limits are exercised by the seeds.
"build-fuzz/fuzz/fuzz_$target" "build-fuzz/corpus/$target" "fuzz/corpus/$target" -fork=1 -ignore_crashes=1 \
  -ignore_timeouts=1 -ignore_ooms=1 -max_total_time="$seconds" -max_len=65536 -rss_limit_mb=2048 -timeout=20 -print_final_stats=1 \
  -artifact_prefix="build-fuzz/artifacts/$target/" 2>&1 | tee "build-fuzz/fuzz_$target.log" | grep -E "^#[0-9]+: cov|stat::|ERROR|SUMMARY|CRASH" || true
