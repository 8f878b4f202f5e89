#!/usr/bin/env bash
# Builds the libFuzzer targets (preset `fuzz`: clang, ASan + UBSan, into
# build-fuzz/) and runs each for SECONDS (default 20) from its seed corpus
# (tests/fuzz/corpus/<target>/, copied: the checked-in seeds are not
# changed) with its dictionary (tests/fuzz/dict/<target>.dict) where there
# is one. Prints executions, coverage and findings per target; a crash, a
# leak, a timeout or an out-of-memory is saved under
# build-fuzz/fuzz/findings/<target>/ and makes the script exit 1.
#
#   scripts/fuzz.sh [SECONDS] [TARGET...]     e.g. scripts/fuzz.sh 300 hosts
#
# Limits per input: MARTHS_FUZZ_TIMEOUT s (10), MARTHS_FUZZ_RSS_MB (1024) for
# the process, MARTHS_FUZZ_MALLOC_MB (512) for one allocation, inputs of at
# most MARTHS_FUZZ_MAX_LEN bytes (16384); MARTHS_FUZZ_SEED (0: random) seeds the
# mutations. MARTHS_FUZZ_NO_BUILD=1 runs the
# targets build-fuzz/ has without building. docs/fuzzing.md.
set -uo pipefail
cd "$(dirname "$0")/.."
seconds=${1:-20}
shift || true
timeout_s=${MARTHS_FUZZ_TIMEOUT:-10}
rss_mb=${MARTHS_FUZZ_RSS_MB:-1024}
malloc_mb=${MARTHS_FUZZ_MALLOC_MB:-512}
max_len=${MARTHS_FUZZ_MAX_LEN:-16384}
seed=${MARTHS_FUZZ_SEED:-0}  # 0: libFuzzer draws one; CI fixes it, so that a finding there is rerun alike

if [ -z "${MARTHS_FUZZ_NO_BUILD:-}" ]; then  # set: run what build-fuzz/ has
  cmake --preset fuzz >/dev/null || exit 2
  cmake --build build-fuzz --target marths_fuzz_targets -j"$(nproc)" || exit 2
fi

bin=build-fuzz/fuzz
targets=("$@")
if ((${#targets[@]} == 0)); then
  mapfile -t targets <"$bin/targets.txt"
fi

# Leaks are findings; ASan's own limits make an abort, not a hang.
export ASAN_OPTIONS="${ASAN_OPTIONS:-detect_leaks=1:allocator_may_return_null=0:abort_on_error=1}"
export UBSAN_OPTIONS="${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}"

failed=0
summary=()
for t in "${targets[@]}"; do
  [ -n "$t" ] || continue
  exe="$bin/fuzz_$t"
  if [ ! -x "$exe" ]; then
    echo "fuzz: no target $t ($exe)"
    failed=1
    continue
  fi
  work="$bin/work/$t"
  findings="$bin/findings/$t"
  mkdir -p "$work" "$findings"
  if [ -d "tests/fuzz/corpus/$t" ]; then
    cp -n tests/fuzz/corpus/"$t"/* "$work"/ 2>/dev/null || true
  fi
  dict=()
  [ -f "tests/fuzz/dict/$t.dict" ] && dict=(-dict="tests/fuzz/dict/$t.dict")
  log="$bin/$t.log"
  before=$(ls "$findings" | wc -l)
  "$exe" "$work" "${dict[@]}" -max_total_time="$seconds" -timeout="$timeout_s" -rss_limit_mb="$rss_mb" \
    -malloc_limit_mb="$malloc_mb" -max_len="$max_len" -seed="$seed" -artifact_prefix="$findings/" -print_final_stats=1 \
    -close_fd_mask=1 >"$log" 2>&1
  rc=$?
  execs=$(grep -o 'stat::number_of_executed_units: [0-9]*' "$log" | tail -1 | awk '{print $2}')
  cov=$(grep -o 'cov: [0-9]*' "$log" | tail -1 | awk '{print $2}')
  corpus=$(ls "$work" | wc -l)
  after=$(ls "$findings" | grep -Ev '^slow-unit-' | wc -l)
  new=$((after - before))
  if ((rc != 0 || new > 0)); then
    failed=1
    echo "fuzz: $t FAILED (exit $rc); the log: $log"
    grep -E '^==[0-9]+==ERROR|^==marths-fuzz==|runtime error|SUMMARY|Test unit written|uncaught exception|deadly signal|out-of-memory|timeout' "$log" | head -12
    for f in "$findings"/*; do
      case "$(basename "$f")" in slow-unit-*) continue ;; esac
      echo "  reproduce: $exe $f"
    done
  fi
  summary+=("$(printf '%-20s %10s execs  cov %6s  corpus %5s  findings %s' "$t" "${execs:-?}" "${cov:-?}" \
    "$corpus" "$new")")
done
echo
echo "fuzz: ${seconds} s per target"
printf '%s\n' "${summary[@]}"
if ((failed)); then
  echo "fuzz: FINDINGS (inputs under $bin/findings/)"
  exit 1
fi
echo "fuzz: no findings"
