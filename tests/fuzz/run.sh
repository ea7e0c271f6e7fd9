#!/usr/bin/env bash
# Fuzzes the case reader for a bounded time: tests/fuzz/run.sh [SECONDS (60)] [BUILD_DIR (build-fuzz)].
# libFuzzer with Debian's clang (packages clang, libclang-rt-14-dev), AddressSanitizer and UBSan, linked against
# Debian's libtomlplusplus as kmps is. KMPS_FUZZ_TOML_HEADER_ONLY=1 compiles toml++ in instead, instrumented and
# with its debug assertions (one of which toml++ 3.3.0 fails on '[[' then a newline; the shipped library reports a
# parse error there). Seeds: cases/ and the malformed corpus. A crash, a sanitizer report, a leak or an input taking
# over 5 s fails (exit non-zero); the reproducer is left in BUILD_DIR.
set -euo pipefail
top=$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)
seconds=${1:-60}
out=${2:-$top/build-fuzz}
cxx=$(command -v clang++ || command -v clang++-14 || true)
[ -n "$cxx" ] || { echo "fuzz: clang++ not found (Debian: clang libclang-rt-14-dev)" >&2; exit 2; }
mkdir -p "$out/corpus" "$out/seeds"
out=$(cd "$out" && pwd)
bin=$out/fuzz_case
srcs=("$top/tests/fuzz/fuzz_case.cpp" "$top/src/kmps/io/Case.cpp")
if [ ! -x "$bin" ] || [ -n "${KMPS_FUZZ_TOML_HEADER_ONLY:-}" ] || [ -n "$(find "${srcs[@]}" "$top/src/kmps/io/Case.hpp" "$top/src/kmps/io/Format.hpp" -newer "$bin")" ]; then
  echo "fuzz: building $bin"
  if [ "${KMPS_FUZZ_TOML_HEADER_ONLY:-0}" = 1 ]; then toml=(-DTOML_HEADER_ONLY=1); else toml=(-DTOML_HEADER_ONLY=0 -DTOML_SHARED_LIB=1 -ltomlplusplus); fi
  nice -n 19 "$cxx" -std=c++17 -O1 -g -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=undefined \
    -I"$top/src" "${srcs[@]}" "${toml[@]}" -o "$bin"
fi
cp "$top"/cases/*.toml "$top"/tests/data/malformed/*.toml "$out/seeds/"
cd "$out"
echo "fuzz: $seconds s"
status=0
UBSAN_OPTIONS=halt_on_error=1:print_stacktrace=1 nice -n 19 "$bin" -max_total_time="$seconds" -timeout=5 \
  -rss_limit_mb=2048 -max_len=16384 -dict="$top/tests/fuzz/case.dict" -print_final_stats=1 \
  corpus seeds >fuzz.log 2>&1 || status=$?
grep -E "^#[0-9]+[[:space:]]+(INITED|DONE)|ERROR|SUMMARY|Test unit written|stat::number_of_executed_units|stat::peak_rss_mb" fuzz.log || true
if [ "$status" -eq 0 ]; then
  echo "fuzz: no crash, no hang in $seconds s"
else
  # What the target said (a refused round trip names the key; a sanitizer names the line) and the reproducer, so
  # that a CI log alone is enough to reproduce it: tests/fuzz/run.sh builds the binary; run it on that file.
  grep -v -E "^#[0-9]+|^INFO:|^[[:space:]]+NEW_FUNC|^Dictionary:|^MS:|^base64:|^0x" fuzz.log | head -n 60 >&2 || true
  for crash in crash-* leak-* timeout-* oom-*; do
    [ -f "$crash" ] || continue
    echo "fuzz: reproducer $out/$crash, as base64:" >&2
    base64 -w 0 "$crash" | head -c 20000 >&2
    echo >&2
  done
  echo "fuzz: FAILED (exit $status), see $out/fuzz.log" >&2
fi
exit "$status"
