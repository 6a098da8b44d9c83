#!/usr/bin/env bash
# Builds the libFuzzer targets of tests/fuzz with clang into build-fuzz/ and runs each one for
# FUZZ_SECONDS (default 20) from a fresh seed corpus. Exits non-zero on any crash, sanitizer
# report (ASan, UBSan), leak, or input that runs out of memory; the input is kept as
# build-fuzz/crash-<target>-* to replay with `build-fuzz/<target> FILE`.
set -euo pipefail
cd "$(dirname "$0")/.."
secs="${FUZZ_SECONDS:-20}"
launcher=()
if command -v ccache > /dev/null 2>&1; then launcher=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache); fi
cmake -S tests/fuzz -B build-fuzz -DCMAKE_CXX_COMPILER=clang++ "${launcher[@]}" > /dev/null
cmake --build build-fuzz -j "${MACMAPPO_JOBS:-$(nproc)}"
rm -rf build-fuzz/corpus
build-fuzz/fuzz_seeds build-fuzz/corpus
for t in fuzz_worker_message fuzz_request fuzz_reply fuzz_broadcast fuzz_weights_blob; do
  mkdir -p "build-fuzz/corpus/$t"
  echo "fuzz: $t for ${secs} s"
  rc=0
  build-fuzz/$t -max_total_time="$secs" -rss_limit_mb=2048 -malloc_limit_mb=1024 -max_len=65536 \
    -print_final_stats=1 -artifact_prefix="build-fuzz/crash-$t-" "build-fuzz/corpus/$t" \
    > "build-fuzz/$t.log" 2>&1 || rc=$?
  grep -E "^(stat::number_of_executed_units|stat::peak_rss_mb|SUMMARY|==[0-9]+==ERROR)" "build-fuzz/$t.log" || true
  if [ "$rc" -ne 0 ]; then
    tail -40 "build-fuzz/$t.log" >&2
    echo "fuzz: $t FAILED (exit $rc; input kept as build-fuzz/crash-$t-*, log build-fuzz/$t.log)" >&2
    exit 1
  fi
done
echo "fuzz: all targets clean"
