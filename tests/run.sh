#!/bin/sh
# run.sh BUILD - run every test program (EMA_TEST_JOBS at a time, default
# the number of cores), keep each one's log, add up the closing
# "N passed, N failed, N skipped" lines.  A program that exits non-zero
# without a failed check, or whose log does not end with its closing line
# (even with exit status 0: it stopped early, or printed after it), counts
# as one failure.  Under CI=true every skipped check also counts as a
# failure: CI has what every test needs.  Last line: "N passed, N failed,
# N skipped".
build=${1:-build}
logs="$build/test-logs"
mkdir -p "$logs"
jobs=${EMA_TEST_JOBS:-$(nproc 2>/dev/null || echo 1)}
# the test programs already share the cores: each `ema` they start gets
# cores / jobs threads for its fits (results do not depend on it)
if [ -z "${EMA_THREADS:-}" ]; then
    per=$(( $(nproc 2>/dev/null || echo 1) / jobs ))
    [ "$per" -ge 1 ] || per=1
    export EMA_THREADS=$per
fi

# long_* programs (check-long sweeps) run only when EMA_LONG asks for them:
# 1 for all, or a comma list naming them; make check does not claim them
long_wanted() {
    case ",${EMA_LONG:-}," in ,1,|*",$1,"*) return 0 ;; esac
    return 1
}
tests=""
for t in "$build"/tests/test_* "$build"/tests/long_*; do
    case "$t" in *.o|*.d) continue ;; esac
    case "$(basename "$t")" in
    long_*) long_wanted "$(basename "$t")" || { [ -x "$t" ] && echo "$(basename "$t"): not run (make check-long runs it)"; continue; } ;;
    esac
    [ -x "$t" ] && tests="$tests $t"
done
# the slowest programs first (last run's times; on a fresh build the ones
# tests/slow-first names, in its order), so the cores stay busy to the end
order=$(for t in $tests; do
    n=$(basename "$t")
    s=$(cat "$logs/$n.secs" 2>/dev/null || {
        k=$(grep -nx "$n" tests/slow-first | cut -d: -f1)
        [ -n "$k" ] && echo $((1000 - k)) || echo 0; })
    echo "$s $t"
done | sort -rn | cut -d' ' -f2)
rm -f "$logs"/*.rc
for t in $order; do echo "$t"; done | xargs -P "$jobs" -n 1 sh tests/run_one.sh "$logs"

total_pass=0
total_fail=0
total_skip=0
for t in $tests; do
    name=$(basename "$t")
    rc=$(cat "$logs/$name.rc" 2>/dev/null || echo 124)
    secs=$(cat "$logs/$name.secs" 2>/dev/null || echo 0)
    closing='^[0-9]+ passed, [0-9]+ failed(, [0-9]+ skipped)?$'
    last=$(grep -E "$closing" "$logs/$name.log" | tail -n 1)
    if [ -n "$last" ]; then
        p=$(echo "$last" | sed 's/ passed.*//')
        f=$(echo "$last" | sed 's/.*passed, //; s/ failed.*//')
        case "$last" in *skipped) s=$(echo "$last" | sed 's/.*failed, //; s/ skipped//') ;; *) s=0 ;; esac
    else
        p=0; f=0; s=0
    fi
    if [ "$rc" -ne 0 ] && [ "$f" -eq 0 ]; then f=1; echo "CRASH: $name exited $rc without a failed check"; fi
    if [ "$rc" -eq 0 ] && ! tail -n 1 "$logs/$name.log" | grep -Eq "$closing"; then
        f=$((f + 1)); echo "INCOMPLETE: $name exited 0 but its log does not end with its closing line"
    fi
    grep -E '^(FAIL|      expected|SKIP|# SKIP)' "$logs/$name.log" | head -40
    if [ "${CI:-}" = true ] && [ "$s" -gt 0 ]; then
        f=$((f + s)); echo "SKIPPED IN CI: $name skipped $s checks (CI must run every check)"
    fi
    echo "$name: $p passed, $f failed, $s skipped (${secs}s, log $logs/$name.log)"
    total_pass=$((total_pass + p))
    total_fail=$((total_fail + f))
    total_skip=$((total_skip + s))
done
echo "$total_pass passed, $total_fail failed, $total_skip skipped"
[ "$total_fail" -eq 0 ]
