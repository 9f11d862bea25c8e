#!/bin/sh
# run.sh BUILD - run every test program (EMA_TEST_JOBS at a time, default
# the number of cores), keep each one's log, add up the closing
# "N passed, N failed" lines.  A program that crashes or prints no closing
# line counts as one failure.  Last line: "N passed, N failed".
build=${1:-build}
logs="$build/test-logs"
mkdir -p "$logs"
jobs=${EMA_TEST_JOBS:-$(nproc 2>/dev/null || echo 1)}

tests=""
for t in "$build"/tests/test_*; do
    case "$t" in *.o|*.d) continue ;; esac
    [ -x "$t" ] && tests="$tests $t"
done
# the slowest programs first (last run's times; on a fresh build the ones
# tests/slow-first names), so the cores stay busy to the end
order=$(for t in $tests; do
    n=$(basename "$t")
    s=$(cat "$logs/$n.secs" 2>/dev/null || { grep -qx "$n" tests/slow-first && echo 1000 || echo 0; })
    echo "$s $t"
done | sort -rn | cut -d' ' -f2)
rm -f "$logs"/*.rc
for t in $order; do echo "$t"; done | xargs -P "$jobs" -n 1 sh tests/run_one.sh "$logs"

total_pass=0
total_fail=0
for t in $tests; do
    name=$(basename "$t")
    rc=$(cat "$logs/$name.rc" 2>/dev/null || echo 124)
    secs=$(cat "$logs/$name.secs" 2>/dev/null || echo 0)
    last=$(grep -E '^[0-9]+ passed, [0-9]+ failed' "$logs/$name.log" | tail -n 1)
    if [ -n "$last" ]; then
        p=$(echo "$last" | sed 's/ passed.*//')
        f=$(echo "$last" | sed 's/.*passed, //; s/ failed.*//')
    else
        p=0; f=0
    fi
    if [ "$rc" -ne 0 ] && [ "$f" -eq 0 ]; then f=1; echo "CRASH: $name exited $rc without a failed check"; fi
    grep -E '^(FAIL|      expected|# SKIP)' "$logs/$name.log" | head -40
    echo "$name: $p passed, $f failed (${secs}s, log $logs/$name.log)"
    total_pass=$((total_pass + p))
    total_fail=$((total_fail + f))
done
echo "$total_pass passed, $total_fail failed"
[ "$total_fail" -eq 0 ]
